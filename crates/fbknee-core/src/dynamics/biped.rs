//! The biped as a model / data pair (SPEC §2–§7): [`Biped`] holds the constants (bodies as
//! chains from the hip, named points, loop and contact definitions); [`BipedData`] holds
//! every buffer, allocated once, that [`Biped::compute`] fills: `A(x)`, `h(x, ẋ)`, gravity,
//! `D_Gamma`, `J_loop` and `J̇_loop ẋ`.
//!
//! Coordinates (SPEC §4): four-bar `[q_foot1, q_foot2, q_shin1, q_thigh1, q_thigh2,
//! q_shin2, q_trunk, q_bc1, q_ad1, q_bc2, q_ad2, x_hip, y_hip]`, revolute the same without
//! the four bar angles. The tree runs from the hip down each leg: thigh, the `b` bar (hung
//! from the thigh point it joins: C crossed, D open), shin (from B), foot (from the ankle);
//! the `d` bar hangs from A, and its free end meeting the thigh (D crossed, C open) is the
//! loop constraint `A + d v(q_ad) - X_d = 0` (2 rows per knee).

use nalgebra::{DMatrix, DVector};

use super::chain::{Chain, Trig};
use crate::error::{check_finite, check_len, Result};
use crate::kinematics::knee::Knee;
use crate::kinematics::leg::LegGeometry;
use crate::math::{Vec2, V2};
use crate::model::{Model, ModelParam};
use crate::scalar::Real;

/// Which leg: 0 is leg 1 (stance or front), 1 is leg 2.
pub type Leg = usize;

/// Coordinate indices of one leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LegCoords {
    /// Foot angle.
    pub foot: usize,
    /// Shin angle.
    pub shin: usize,
    /// Thigh angle.
    pub thigh: usize,
    /// `[q_bc, q_ad]` if the knee has bars.
    pub bars: Option<[usize; 2]>,
}

/// Where every coordinate sits in `x`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Number of coordinates (13 or 9).
    pub n: usize,
    /// The two legs.
    pub legs: [LegCoords; 2],
    /// Trunk angle.
    pub trunk: usize,
    /// Hip x.
    pub hip_x: usize,
    /// Hip y.
    pub hip_y: usize,
}

impl Layout {
    fn new(four_bar: bool) -> Self {
        let n = if four_bar { 13 } else { 9 };
        Layout {
            n,
            legs: [
                LegCoords {
                    foot: 0,
                    shin: 2,
                    thigh: 3,
                    bars: four_bar.then_some([7, 8]),
                },
                LegCoords {
                    foot: 1,
                    shin: 5,
                    thigh: 4,
                    bars: four_bar.then_some([9, 10]),
                },
            ],
            trunk: 6,
            hip_x: n - 2,
            hip_y: n - 1,
        }
    }

    /// The permutation of coordinates that swaps the legs' names (SPEC §4, paper Eq. (33)):
    /// `x_swapped[i] = x[perm[i]]`.
    pub fn swap_permutation(&self) -> Vec<usize> {
        let mut p: Vec<usize> = (0..self.n).collect();
        let [l1, l2] = self.legs;
        p[l1.foot] = l2.foot;
        p[l2.foot] = l1.foot;
        p[l1.shin] = l2.shin;
        p[l2.shin] = l1.shin;
        p[l1.thigh] = l2.thigh;
        p[l2.thigh] = l1.thigh;
        if let (Some(b1), Some(b2)) = (l1.bars, l2.bars) {
            for k in 0..2 {
                p[b1[k]] = b2[k];
                p[b2[k]] = b1[k];
            }
        }
        p
    }
}

/// Names of the coordinates in SPEC order.
pub fn coordinate_names(four_bar: bool) -> &'static [&'static str] {
    if four_bar {
        &[
            "q_foot1", "q_foot2", "q_shin1", "q_thigh1", "q_thigh2", "q_shin2", "q_trunk", "q_bc1",
            "q_ad1", "q_bc2", "q_ad2", "x_hip", "y_hip",
        ]
    } else {
        &[
            "q_foot1", "q_foot2", "q_shin1", "q_thigh1", "q_thigh2", "q_shin2", "q_trunk", "x_hip",
            "y_hip",
        ]
    }
}

/// Names of the six torques, in SPEC §5 order.
pub const TORQUE_NAMES: [&str; 6] = ["ankle1", "ankle2", "knee1", "hip1", "hip2", "knee2"];

/// A rigid body: mass, inertia about its CoM, the coordinate holding its absolute angle
/// (`None` for a point mass) and its CoM as a chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body<T: Real = f64> {
    /// Name (`foot1`, `bar_b2`, ...).
    pub name: &'static str,
    /// Mass (kg).
    pub mass: T,
    /// Inertia about the CoM (kg m²).
    pub inertia: T,
    /// Coordinate of the body's absolute angle.
    pub angle: Option<usize>,
    /// The CoM.
    pub com: Chain<T>,
}

/// The named points of one leg, as chains from the hip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegPoints<T: Real = f64> {
    /// K_t, the thigh's bottom point.
    pub k_t: Chain<T>,
    /// K_s, the shin's top point.
    pub k_s: Chain<T>,
    /// A, B (shin bar), C, D (thigh bar); for a revolute knee all equal K_s.
    pub a: Chain<T>,
    /// B.
    pub b: Chain<T>,
    /// C.
    pub c: Chain<T>,
    /// D.
    pub d: Chain<T>,
    /// The ankle O.
    pub ankle: Chain<T>,
    /// The heel.
    pub heel: Chain<T>,
    /// The toe.
    pub toe: Chain<T>,
    /// The sole point directly below the ankle (flat-contact point).
    pub sole: Chain<T>,
}

/// The biped's constants, built once from a [`Model`]: in `f64` ([`Biped::new`]), or cast
/// to the kernel's scalar ([`Biped::cast`], Pinocchio's `model.cast<T>()`), some of its
/// parameters seeded as variables for derivatives with respect to them ([`ModelParam`]).
#[derive(Debug, Clone)]
pub struct Biped<T: Real = f64> {
    model: Model,
    knee: Knee<T>,
    layout: Layout,
    bodies: Vec<Body<T>>,
    legs: [LegPoints<T>; 2],
    /// Loop residual chains, one per knee (empty for revolute knees).
    loops: Vec<Chain<T>>,
    /// Trunk top (drawing).
    trunk_top: Chain<T>,
    total_mass: T,
    leg: LegGeometry<T>,
    seeds: Vec<ModelParam>,
}

/// Buffers and results of [`Biped::compute`], allocated once per biped.
///
/// Generic over the kernel's scalar (`f64` for values, a dual number for derivatives).
#[derive(Debug, Clone)]
pub struct BipedData<T: Real = f64> {
    /// Mass matrix `A(x)`, n×n, symmetric positive definite.
    pub mass_matrix: DMatrix<T>,
    /// Bias `h(x, ẋ)`: Coriolis, centrifugal and gravity terms, n.
    pub bias: DVector<T>,
    /// The gravity part of the bias, n.
    pub gravity: DVector<T>,
    /// `D_Gamma`, n×6: column i is the gradient of joint variable i (constant).
    pub actuation: DMatrix<T>,
    /// Loop-closure Jacobian, (2 × knees with bars)×n.
    pub loop_jacobian: DMatrix<T>,
    /// `J̇_loop ẋ`.
    pub loop_bias: DVector<T>,
    /// The sin/cos table of the positions last computed ([`Biped::compute`],
    /// [`Biped::compute_constraints`]): the chains of that state read it.
    pub trig: Trig<T>,
}

/// A ground contact of one foot (SPEC §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Contact {
    /// Flat foot: x and y of the sole point below the ankle, and the foot angle (3 rows).
    Flat(Leg),
    /// Heel pivot (2 rows).
    Heel(Leg),
    /// Toe pivot (2 rows).
    Toe(Leg),
}

impl Contact {
    /// Number of constraint rows.
    pub fn rows(self) -> usize {
        match self {
            Contact::Flat(_) => 3,
            _ => 2,
        }
    }

    /// The leg.
    pub fn leg(self) -> Leg {
        match self {
            Contact::Flat(l) | Contact::Heel(l) | Contact::Toe(l) => l,
        }
    }
}

impl Biped {
    /// Builds the biped of a model (validated first).
    pub fn new(model: &Model) -> Result<Biped> {
        model.validate()?;
        let knee = Knee::from_params(&model.knee)?;
        let leg = LegGeometry::new(model)?;
        Ok(Biped::build(model, &knee, &leg, &[]))
    }

    /// This biped on the scalar `T` (Pinocchio's `model.cast<T>()`): every constant cast,
    /// and `seeds[k]` seeded as the variable of tangent direction `k` (none: derivatives
    /// with respect to the state only). The real parts are this biped's, bit for bit.
    pub fn cast<T: Real>(&self, seeds: &[ModelParam]) -> Biped<T> {
        let knee = self.knee;
        Biped::build(&self.model, &knee, &self.leg, seeds)
    }

    /// The built-in model with the given knee kind.
    pub fn default_with(kind: crate::model::KneeKind) -> Biped {
        Biped::new(&Model::with_knee(kind))
            .unwrap_or_else(|_| unreachable!("built-in model is valid"))
    }

    /// A contact's Jacobian and `J̇ ẋ` (allocating).
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn contact_jacobian(
        &self,
        c: Contact,
        x: &[f64],
        xd: &[f64],
    ) -> (DMatrix<f64>, DVector<f64>) {
        self.assert_len("x", x);
        self.contact_rows(c, &Trig::new(x), xd)
    }

    /// A contact's constraint value: the constrained point's world position (and foot angle).
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn contact_position(&self, c: Contact, x: &[f64]) -> Vec<f64> {
        self.assert_len("x", x);
        let (chain, flat) = self.contact_chain(c);
        let p = chain.position(x);
        let mut out = vec![p.x, p.y];
        if flat {
            out.push(x[self.layout.legs[c.leg()].foot]);
        }
        out
    }

    /// Loop residuals (4 or 0): `A + d v(q_ad) - X_d` per knee.
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn loop_residual(&self, x: &[f64]) -> Vec<f64> {
        self.assert_len("x", x);
        self.loops
            .iter()
            .flat_map(|l| {
                let p = l.position(x);
                [p.x, p.y]
            })
            .collect()
    }

    /// The robot's centre of mass.
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn com(&self, x: &[f64]) -> Vec2 {
        self.assert_len("x", x);
        let mut s = Vec2::zeros();
        for b in &self.bodies {
            s += b.com.position(x) * b.mass;
        }
        s / self.total_mass
    }

    /// Velocity of the robot's centre of mass.
    ///
    /// Panics unless `x`, `xd` have [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn com_velocity(&self, x: &[f64], xd: &[f64]) -> Vec2 {
        self.assert_len("x", x);
        self.assert_len("xd", xd);
        let t = Trig::new(x);
        let mut s = Vec2::zeros();
        for b in &self.bodies {
            s += b.com.velocity(&t, xd) * b.mass;
        }
        s / self.total_mass
    }

    /// Potential energy `sum m g y` (ground at y = 0).
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn potential_energy(&self, x: &[f64]) -> f64 {
        self.assert_len("x", x);
        self.total_mass * self.model.gravity * self.com(x).y
    }

    /// Linear momentum.
    ///
    /// Panics unless `x`, `xd` have [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn linear_momentum(&self, x: &[f64], xd: &[f64]) -> Vec2 {
        self.assert_len("x", x);
        self.assert_len("xd", xd);
        self.com_velocity(x, xd) * self.total_mass
    }

    /// Angular momentum (z) about the fixed world point `p`.
    ///
    /// Panics unless `x`, `xd` have [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn angular_momentum(&self, x: &[f64], xd: &[f64], p: Vec2) -> f64 {
        self.assert_len("x", x);
        self.assert_len("xd", xd);
        let t = Trig::new(x);
        let mut l = 0.0;
        for b in &self.bodies {
            let r = b.com.position(x) - p;
            let vc = b.com.velocity(&t, xd);
            l += b.mass * crate::math::cross(&r, &vc);
            if let Some(k) = b.angle {
                l += b.inertia * xd[k];
            }
        }
        l
    }

    /// Every named point at `x`: hip, trunk top, CoM, and per leg (suffix 1 or 2) K_t, K_s,
    /// A, B, C, D, ankle, heel, toe, sole.
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn points(&self, x: &[f64]) -> Vec<(String, Vec2)> {
        self.assert_len("x", x);
        let mut out = vec![
            (
                "hip".to_string(),
                Vec2::new(x[self.layout.hip_x], x[self.layout.hip_y]),
            ),
            ("trunk_top".to_string(), self.trunk_top.position(x)),
            ("com".to_string(), self.com(x)),
        ];
        for (i, lp) in self.legs.iter().enumerate() {
            let s = i + 1;
            for (name, c) in [
                ("K_t", &lp.k_t),
                ("K_s", &lp.k_s),
                ("A", &lp.a),
                ("B", &lp.b),
                ("C", &lp.c),
                ("D", &lp.d),
                ("ankle", &lp.ankle),
                ("heel", &lp.heel),
                ("toe", &lp.toe),
                ("sole", &lp.sole),
            ] {
                out.push((format!("{name}{s}"), c.position(x)));
            }
        }
        out
    }

    /// The legs' knee flexions `theta_i = q_thigh_i - q_shin_i`.
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn flexions(&self, x: &[f64]) -> [f64; 2] {
        self.assert_len("x", x);
        let l = &self.layout.legs;
        [x[l[0].thigh] - x[l[0].shin], x[l[1].thigh] - x[l[1].shin]]
    }

    /// The six joint variables (SPEC §5 order) at `x`.
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn joint_variables(&self, x: &[f64]) -> [f64; 6] {
        self.assert_len("x", x);
        let mut d = DMatrix::<f64>::zeros(self.n(), 6);
        self.actuation_into(&mut d);
        let mut out = [0.0; 6];
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..self.n()).map(|j| d[(j, i)] * x[j]).sum();
        }
        out
    }
}

impl<T: Real> Biped<T> {
    /// The biped of a (validated) model on the scalar `T`, with `seeds[k]` the variable of
    /// tangent direction `k` and every other constant without tangent.
    fn build(
        model: &Model,
        knee_f64: &Knee,
        leg_f64: &LegGeometry,
        seeds: &[ModelParam],
    ) -> Biped<T> {
        let p = |param: ModelParam| -> T {
            let v = param.value(model);
            param
                .direction(seeds)
                .map_or(T::cst(v), |k| T::variable(v, k))
        };
        let cst = |v: f64| T::cst(v);
        let knee: Knee<T> = match knee_f64 {
            Knee::FourBar(fb) => {
                let mut fb = fb.map(cst);
                fb.a = p(ModelParam::KneeA);
                fb.b = p(ModelParam::KneeB);
                fb.c = p(ModelParam::KneeC);
                fb.d = p(ModelParam::KneeD);
                Knee::FourBar(fb)
            }
            Knee::Revolute => Knee::Revolute,
        };
        let mut leg = leg_f64.map(cst);
        leg.knee = knee;
        // theta* with its tangents in the four-bar's lengths (a model that assembled once
        // assembles at its theta* again: the lift cannot fail there).
        let leg = leg.with_lifted_reach().unwrap_or(leg);
        let four_bar = knee.n_bars() == 2;
        let layout = Layout::new(four_bar);
        let (f, sh, th, tr) = (&model.foot, &model.shin, &model.thigh, &model.trunk);
        let k = &model.knee;
        let sc = match &knee {
            Knee::FourBar(fb) => fb.kind.sign(),
            Knee::Revolute => 1.0,
        };
        let (ka, kb, kc, kd) = (
            p(ModelParam::KneeA),
            p(ModelParam::KneeB),
            p(ModelParam::KneeC),
            p(ModelParam::KneeD),
        );
        let (mb, md) = (p(ModelParam::BarMassB), p(ModelParam::BarMassD));
        let half = cst(0.5);
        let v2 = |x: T, y: T| V2::new(x, y);
        let zero = T::zero();
        let mut bodies = Vec::new();
        let mut loops = Vec::new();
        let names = [
            ["foot1", "shin1", "thigh1", "bar_b1", "bar_d1", "knee_mass1"],
            ["foot2", "shin2", "thigh2", "bar_b2", "bar_d2", "knee_mass2"],
        ];
        let mut legs = Vec::new();
        let hip = Chain::from_hip(layout.hip_x, layout.hip_y);
        for (leg, lc) in layout.legs.iter().enumerate() {
            let [n_foot, n_shin, n_thigh, n_bb, n_bd, n_km] = names[leg];
            let k_t = hip.then(lc.thigh, v2(zero, cst(-th.length)));
            bodies.push(Body {
                name: n_thigh,
                mass: p(ModelParam::ThighMass),
                inertia: cst(th.inertia),
                angle: Some(lc.thigh),
                com: hip.then(lc.thigh, v2(zero, cst(-th.com))),
            });
            let (pa, pb, pc, pd, k_s) = if let Some([ib, id]) = lc.bars {
                // X_b: where the `b` bar meets the thigh (C crossed, D open); X_d the other.
                let x_b = hip.then(lc.thigh, v2(cst(-sc * 0.5) * kc, cst(-th.length)));
                let x_d = hip.then(lc.thigh, v2(cst(sc * 0.5) * kc, cst(-th.length)));
                let pb = x_b.then(ib, v2(zero, -kb));
                let pa = pb.then(lc.shin, v2(-ka, zero));
                let k_s = pb.then(lc.shin, v2(cst(-0.5) * ka, zero));
                bodies.push(Body {
                    name: n_bb,
                    mass: mb,
                    inertia: mb * kb * kb / cst(12.0),
                    angle: Some(ib),
                    com: x_b.then(ib, v2(zero, cst(-0.5) * kb)),
                });
                bodies.push(Body {
                    name: n_bd,
                    mass: md,
                    inertia: md * kd * kd / cst(12.0),
                    angle: Some(id),
                    com: pa.then(id, v2(zero, half * kd)),
                });
                loops.push(pa.then(id, v2(zero, kd)).minus(&x_d));
                let (pc, pd) = if sc > 0.0 { (x_b, x_d) } else { (x_d, x_b) };
                (pa, pb, pc, pd, k_s)
            } else {
                if k.revolute_point_mass > 0.0 {
                    bodies.push(Body {
                        name: n_km,
                        mass: cst(k.revolute_point_mass),
                        inertia: zero,
                        angle: None,
                        com: k_t,
                    });
                }
                (k_t, k_t, k_t, k_t, k_t)
            };
            bodies.push(Body {
                name: n_shin,
                mass: p(ModelParam::ShinMass),
                inertia: cst(sh.inertia),
                angle: Some(lc.shin),
                com: k_s.then(lc.shin, v2(zero, cst(-sh.com))),
            });
            let ankle = k_s.then(lc.shin, v2(zero, cst(-sh.length)));
            bodies.push(Body {
                name: n_foot,
                mass: p(ModelParam::FootMass),
                inertia: cst(f.inertia),
                angle: Some(lc.foot),
                com: ankle.then(lc.foot, v2(cst(f.com_forward), cst(-f.com_below))),
            });
            legs.push(LegPoints {
                k_t,
                k_s,
                a: pa,
                b: pb,
                c: pc,
                d: pd,
                ankle,
                heel: ankle.then(lc.foot, v2(cst(-f.heel_to_ankle), cst(-f.ankle_height))),
                toe: ankle.then(
                    lc.foot,
                    v2(cst(f.length - f.heel_to_ankle), cst(-f.ankle_height)),
                ),
                sole: ankle.then(lc.foot, v2(zero, cst(-f.ankle_height))),
            });
        }
        bodies.push(Body {
            name: "trunk",
            mass: p(ModelParam::TrunkMass),
            inertia: cst(tr.inertia),
            angle: Some(layout.trunk),
            com: hip.then(layout.trunk, v2(zero, cst(tr.com))),
        });
        let total_mass = bodies.iter().fold(T::zero(), |s, b| s + b.mass);
        Biped {
            model: model.clone(),
            knee,
            layout,
            bodies,
            legs: [legs[0], legs[1]],
            loops,
            trunk_top: hip.then(layout.trunk, v2(zero, cst(tr.length))),
            total_mass,
            leg,
            seeds: seeds.to_vec(),
        }
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The knee.
    pub fn knee(&self) -> &Knee<T> {
        &self.knee
    }

    /// The leg geometry (length against flexion, inverse kinematics).
    pub fn leg(&self) -> &LegGeometry<T> {
        &self.leg
    }

    /// The coordinate layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Number of coordinates.
    pub fn n(&self) -> usize {
        self.layout.n
    }

    /// Number of loop-closure rows (4 or 0).
    pub fn n_loop(&self) -> usize {
        2 * self.loops.len()
    }

    /// Coordinate names in SPEC order.
    pub fn coordinate_names(&self) -> &'static [&'static str] {
        coordinate_names(self.knee.n_bars() == 2)
    }

    /// The bodies.
    pub fn bodies(&self) -> &[Body<T>] {
        &self.bodies
    }

    /// The named points of a leg.
    pub fn leg_points(&self, leg: Leg) -> &LegPoints<T> {
        &self.legs[leg]
    }

    /// The trunk's top point (drawing only).
    pub fn trunk_top(&self) -> &Chain<T> {
        &self.trunk_top
    }

    /// The model parameters seeded as variables by [`Biped::cast`] (direction `k` is
    /// `seeds()[k]`); empty for a biped built from a model.
    pub fn seeds(&self) -> &[ModelParam] {
        &self.seeds
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> T {
        self.total_mass
    }

    /// Fresh buffers for [`Biped::compute`].
    pub fn data<S: Real>(&self) -> BipedData<S> {
        let n = self.n();
        BipedData {
            mass_matrix: DMatrix::zeros(n, n),
            bias: DVector::zeros(n),
            gravity: DVector::zeros(n),
            actuation: DMatrix::zeros(n, 6),
            loop_jacobian: DMatrix::zeros(self.n_loop(), n),
            loop_bias: DVector::zeros(self.n_loop()),
            trig: Trig::new(&[]),
        }
    }

    /// Checks the length and finiteness of a state vector.
    pub fn check_state<S: Real>(&self, what: &str, x: &[S]) -> Result<()> {
        check_len(what, x, self.n())?;
        if x.iter().any(|v| !v.re().is_finite()) {
            check_finite(what, &crate::scalar::re_vec(x))?;
        }
        Ok(())
    }

    /// The accessors' precondition: `v` has [`Biped::n`] entries (a clear panic instead of
    /// an index out of bounds deep inside, or a silently ignored tail).
    #[track_caller]
    pub(crate) fn assert_len<S>(&self, what: &str, v: &[S]) {
        assert!(
            v.len() == self.n(),
            "Biped: `{what}` has {} entries, expected {}",
            v.len(),
            self.n()
        );
    }

    /// Fills `data` with `A(x)`, `h(x, ẋ)`, gravity, `D_Gamma`, `J_loop`, `J̇_loop ẋ` and
    /// the sin/cos table of `x`.
    pub fn compute(&self, x: &[T], xd: &[T], data: &mut BipedData<T>) -> Result<()> {
        self.check_state("x", x)?;
        self.check_state("xd", xd)?;
        self.compute_unchecked(x, xd, data);
        Ok(())
    }

    /// [`Biped::compute`] without argument checks (sizes are `debug_assert`ed).
    pub fn compute_unchecked(&self, x: &[T], xd: &[T], data: &mut BipedData<T>) {
        debug_assert_eq!(x.len(), self.n());
        data.trig = Trig::new(x);
        self.fill(xd, data);
    }

    /// The mass matrix, bias, loops and actuation of `data` at the positions of its table.
    fn fill(&self, xd: &[T], data: &mut BipedData<T>) {
        debug_assert_eq!(xd.len(), self.n());
        let t = &data.trig;
        let g = self.model.gravity;
        data.mass_matrix.fill(T::zero());
        data.bias.fill(T::zero());
        data.gravity.fill(T::zero());
        for b in &self.bodies {
            b.com.add_point_mass(
                b.mass,
                g,
                t,
                xd,
                &mut data.mass_matrix,
                &mut data.bias,
                &mut data.gravity,
            );
            if let Some(k) = b.angle {
                data.mass_matrix[(k, k)] += b.inertia;
            }
        }
        self.loops_into(t, xd, &mut data.loop_jacobian, &mut data.loop_bias);
        self.actuation_into(&mut data.actuation);
    }

    /// `A(x) ẍ + h(x, ẋ)` (n), the generalised forces of the unconstrained tree along a
    /// motion, at the positions of `data`'s table ([`Biped::compute`] or
    /// [`Biped::compute_constraints`] at `x`), without forming `A`: per body, its mass
    /// times `J^T` of its CoM's acceleration plus gravity, and its inertia times its angular
    /// acceleration (the right-hand side of every inverse dynamics; `O(terms)` per body
    /// instead of the mass matrix's `O(terms²)`).
    ///
    /// Panics unless `xd`, `xdd` have [`Biped::n`] entries.
    pub fn generalized_forces(&self, data: &BipedData<T>, xd: &[T], xdd: &[T]) -> DVector<T> {
        self.assert_len("xd", xd);
        self.assert_len("xdd", xdd);
        let g = self.model.gravity;
        let mut f = DVector::zeros(self.n());
        for b in &self.bodies {
            b.com
                .add_point_force(b.mass, g, &data.trig, xd, xdd, f.as_mut_slice());
            if let Some(k) = b.angle {
                f[k] += b.inertia * xdd[k];
            }
        }
        f
    }

    /// The loop and actuation parts of [`Biped::compute`] (`J_loop`, `J̇_loop ẋ`,
    /// `D_Gamma`) and the sin/cos table of `x`: what the inverse dynamics need besides
    /// [`Biped::generalized_forces`].
    pub fn compute_constraints(&self, x: &[T], xd: &[T], data: &mut BipedData<T>) -> Result<()> {
        self.check_state("x", x)?;
        self.check_state("xd", xd)?;
        data.trig = Trig::new(x);
        self.loops_into(&data.trig, xd, &mut data.loop_jacobian, &mut data.loop_bias);
        self.actuation_into(&mut data.actuation);
        Ok(())
    }

    /// Writes the loop Jacobian rows (from row 0) and `J̇_loop ẋ` into `jac`, `jdxd`, from
    /// the sin/cos table of the positions.
    pub fn loops_into(&self, t: &Trig<T>, xd: &[T], jac: &mut DMatrix<T>, jdxd: &mut DVector<T>) {
        for (i, l) in self.loops.iter().enumerate() {
            l.jacobian_into(t, jac, 2 * i);
            let jd = l.jdot_xd(t, xd);
            jdxd[2 * i] = jd.x;
            jdxd[2 * i + 1] = jd.y;
        }
    }

    /// `D_Gamma` (n×6): column i holds the coefficients of joint variable i (SPEC §5).
    pub fn actuation_into<S: Real>(&self, d: &mut DMatrix<S>) {
        d.fill(S::zero());
        let one = S::one();
        let form = self.knee.motor_form();
        let [l1, l2] = self.layout.legs;
        // ankle: q_foot - q_shin
        for (col, lc) in [(0, l1), (1, l2)] {
            d[(lc.foot, col)] += one;
            d[(lc.shin, col)] -= one;
        }
        // hip: q_thigh - q_trunk
        for (col, lc) in [(3, l1), (4, l2)] {
            d[(lc.thigh, col)] += one;
            d[(self.layout.trunk, col)] -= one;
        }
        // knee: the motor's linear form in (q_shin, q_thigh, q_b, q_d)
        for (col, lc) in [(2, l1), (5, l2)] {
            d[(lc.shin, col)] += S::cst(form[0]);
            d[(lc.thigh, col)] += S::cst(form[1]);
            if let Some([ib, id]) = lc.bars {
                d[(ib, col)] += S::cst(form[2]);
                d[(id, col)] += S::cst(form[3]);
            }
        }
    }

    /// The 2-D chains of a contact's constrained points, and whether the foot angle is
    /// constrained too.
    pub(crate) fn contact_chain(&self, c: Contact) -> (&Chain<T>, bool) {
        let lp = &self.legs[c.leg()];
        match c {
            Contact::Flat(_) => (&lp.sole, true),
            Contact::Heel(_) => (&lp.heel, false),
            Contact::Toe(_) => (&lp.toe, false),
        }
    }

    /// Writes a contact's Jacobian rows (from `row`) and `J̇ ẋ` entries, from the sin/cos
    /// table of the positions.
    pub fn contact_into(
        &self,
        c: Contact,
        t: &Trig<T>,
        xd: &[T],
        jac: &mut DMatrix<T>,
        jdxd: &mut DVector<T>,
        row: usize,
    ) {
        let (chain, flat) = self.contact_chain(c);
        chain.jacobian_into(t, jac, row);
        let jd = chain.jdot_xd(t, xd);
        jdxd[row] = jd.x;
        jdxd[row + 1] = jd.y;
        if flat {
            for j in 0..jac.ncols() {
                jac[(row + 2, j)] = T::zero();
            }
            jac[(row + 2, self.layout.legs[c.leg()].foot)] = T::one();
            jdxd[row + 2] = T::zero();
        }
    }

    /// A contact's Jacobian and `J̇ ẋ` from the sin/cos table of the positions (the
    /// kernel's; [`Biped::contact_jacobian`] is its `f64` form at a state).
    pub fn contact_rows(&self, c: Contact, t: &Trig<T>, xd: &[T]) -> (DMatrix<T>, DVector<T>) {
        let mut j = DMatrix::zeros(c.rows(), self.n());
        let mut jd = DVector::zeros(c.rows());
        self.contact_into(c, t, xd, &mut j, &mut jd, 0);
        (j, jd)
    }

    /// The loop residual chains (one per knee with bars).
    pub(crate) fn loop_chains(&self) -> &[Chain<T>] {
        &self.loops
    }

    /// Acceleration of the robot's centre of mass.
    ///
    /// Panics unless `x`, `xd`, `xdd` have [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn com_acceleration(&self, x: &[T], xd: &[T], xdd: &[T]) -> V2<T> {
        self.assert_len("x", x);
        self.assert_len("xd", xd);
        self.assert_len("xdd", xdd);
        let t = Trig::new(x);
        let mut s = V2::zeros();
        for b in &self.bodies {
            s += b.com.acceleration(&t, xd, xdd) * b.mass;
        }
        s / self.total_mass
    }

    /// Kinetic energy `1/2 sum (m |v|² + I ω²)`.
    ///
    /// Panics unless `x`, `xd` have [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn kinetic_energy(&self, x: &[T], xd: &[T]) -> T {
        self.assert_len("x", x);
        self.assert_len("xd", xd);
        let tr = Trig::new(x);
        let mut t = T::zero();
        for b in &self.bodies {
            let vc = b.com.velocity(&tr, xd);
            t += b.mass * T::cst(0.5) * vc.norm_squared();
            if let Some(k) = b.angle {
                t += b.inertia * T::cst(0.5) * xd[k] * xd[k];
            }
        }
        t
    }
}
