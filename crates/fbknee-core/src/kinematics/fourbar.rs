//! The four-bar knee of SPEC §3, crossed and open, in closed form.
//!
//! Everything here is computed in the **shin frame** (axes `u(q_shin)`, `v(q_shin)`, origin
//! at the shin's top point K_s): because the whole linkage turns with the shin, the bar
//! angles relative to the shin, `phi_b = q_bc - q_shin` and `phi_d = q_ad - q_shin`, depend
//! on the flexion `theta = q_thigh - q_shin` alone.
//!
//! With `s_c = +1` for the crossed knee and `-1` for the open one, the loop reads
//! (paper Eq. (12), in the shin frame)
//!
//! ```text
//! G(phi_b, phi_d, theta) = a u(0) + b v(phi_b) + s_c c u(theta) - d v(phi_d) = 0
//! ```
//!
//! and eliminating `phi_d` gives our Freudenstein relation (derived, not paper Eq. (4))
//!
//! ```text
//! F(phi_b, theta) = a² + b² + c² - d² - 2ab sin(phi_b) + 2 s_c ac cos(theta)
//!                   + 2 s_c bc sin(theta - phi_b) = 0.
//! ```
//!
//! Position: the free end X of the bar at B (C for crossed, D for open) lies on the circle
//! of radius `b` about B and on the circle of radius `d` about `A' = A - s_c c u(theta)`;
//! the assembly branch is the sign `s` of `cross(v(phi_b), v(phi_d))`, fixed along the
//! branch, chosen at `theta = 0` so that the thigh bar lies above AB.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::math::{angle_of_v, cross, perp, u, v, Vec2, V2};
use crate::model::{KneeKind, KneeParams, MotorPlace};
use crate::scalar::Real;

/// The topology of a four-bar knee.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FourBarKind {
    /// Bars cross: the `b` bar joins B to C, the `d` bar joins A to D.
    Crossed,
    /// Bars do not cross: the `b` bar joins B to D, the `d` bar joins A to C.
    Open,
}

impl FourBarKind {
    /// `s_c`: +1 for crossed, -1 for open.
    #[inline]
    pub fn sign(self) -> f64 {
        match self {
            FourBarKind::Crossed => 1.0,
            FourBarKind::Open => -1.0,
        }
    }
}

/// Grashof classification of the linkage with AB as the ground (shin), the `b` bar as the
/// input at B, CD as the coupler (thigh) and the `d` bar as the follower.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Grashof {
    /// Grashof, ground shortest: both moving bars turn fully (drag link).
    DoubleCrank,
    /// Grashof, input bar shortest: it turns fully, the follower rocks.
    CrankRocker,
    /// Grashof, follower shortest: it turns fully, the input rocks.
    RockerCrank,
    /// Grashof, coupler shortest: both bars rock, the coupler (the thigh) turns fully
    /// relative to the shin, so the knee assembles at every flexion.
    DoubleRocker,
    /// `s + l = p + q`: the linkage can fold flat (change point).
    ChangePoint,
    /// Non-Grashof: no link turns fully.
    TripleRocker,
}

impl Grashof {
    /// A short human-readable name.
    pub fn describe(self) -> &'static str {
        match self {
            Grashof::DoubleCrank => "Grashof double-crank (ground link shortest)",
            Grashof::CrankRocker => "Grashof crank-rocker (input bar shortest)",
            Grashof::RockerCrank => "Grashof rocker-crank (follower bar shortest)",
            Grashof::DoubleRocker => {
                "Grashof double-rocker (coupler shortest: the thigh turns fully about the shin)"
            }
            Grashof::ChangePoint => "change point (s + l = p + q)",
            Grashof::TripleRocker => "non-Grashof triple rocker",
        }
    }
}

/// The kind of a singular configuration of the input–output function `theta(alpha)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SingularityKind {
    /// `d alpha / d theta = 0`: a dead point of the motor, `d theta / d alpha` diverges
    /// (for the default motor: coupler and follower aligned, `mu = 0`).
    MotorDeadPoint,
    /// The two moving bars are parallel: the branch ends (the circles are tangent),
    /// `d alpha / d theta` diverges and `d theta / d alpha` vanishes.
    AssemblyLimit,
}

/// A singular flexion angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Singularity {
    /// Flexion angle (rad), in `(-pi, pi]`.
    pub theta: f64,
    /// Its kind.
    pub kind: SingularityKind,
}

/// A solved knee at one flexion: bar angles, points and their derivatives with respect to
/// `theta`, all in the shin frame (positions relative to K_s). Generic over the kernel's
/// scalar ([`Real`]; `f64` by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourBarPose<T: Real = f64> {
    /// Flexion `theta = q_thigh - q_shin` (rad).
    pub theta: T,
    /// Angle of the `b` bar relative to the shin, `q_bc - q_shin`.
    pub phi_b: T,
    /// Angle of the `d` bar relative to the shin, `q_ad - q_shin`.
    pub phi_d: T,
    /// `[d phi_b / d theta, d phi_d / d theta]`.
    pub dphi: [T; 2],
    /// `[d² phi_b / d theta², d² phi_d / d theta²]`.
    pub ddphi: [T; 2],
    /// Point A (posterior end of the shin bar).
    pub a_point: V2<T>,
    /// Point B (anterior end of the shin bar).
    pub b_point: V2<T>,
    /// Point C (posterior end of the thigh bar).
    pub c_point: V2<T>,
    /// Point D (anterior end of the thigh bar).
    pub d_point: V2<T>,
    /// K_t, the midpoint of CD, where the thigh starts.
    pub k_t: V2<T>,
    /// `d K_t / d theta`.
    pub dk_t: V2<T>,
    /// `d² K_t / d theta²`.
    pub ddk_t: V2<T>,
    kind: FourBarKind,
}

impl<T: Real> FourBarPose<T> {
    /// Transmission angle `beta` (rad, in `(-pi, pi]`): the angle at the follower joint from
    /// the coupler direction `s_c u(theta)` to the follower `v(phi_d)` (SPEC §3).
    pub fn beta(&self) -> T {
        let e_c = u(self.theta) * T::cst(self.kind.sign());
        let e_f = v(self.phi_d);
        cross(&e_c, &e_f).atan2(e_c.dot(&e_f))
    }

    /// Transmission factor `mu = |sin beta|` (paper Eq. (11)).
    pub fn mu(&self) -> T {
        self.beta().sin().abs()
    }
}

/// The transmission factor `mu = |sin beta| = |cos(theta - phi_d)|` from the flexion and the
/// `d` bar's angle relative to the shin (the angle between `s_c u(theta)` and `v(phi_d)`:
/// its sine is their cross product, `s_c cos(theta - phi_d)`); with absolute angles,
/// `|cos(q_thigh - q_ad)|`. The same value as [`FourBarPose::mu`] without solving a pose.
pub fn transmission_factor<T: Real>(theta: T, phi_d: T) -> T {
    (theta - phi_d).cos().abs()
}

impl FourBarPose<crate::scalar::Dual<1>> {
    /// This pose, solved on a one-direction dual flexion (tangents `d/d theta`), as a pose
    /// of a flexion `theta` of any scalar: every value with tangents `d value/d theta *
    /// theta'` (the chain rule for a function of one variable, far cheaper than solving the
    /// pose on many directions).
    pub fn lift<T: Real>(&self, theta: &T) -> FourBarPose<T> {
        let l = |x: &crate::scalar::Dual<1>| lift1(x, theta);
        let l2 = |v: &V2<crate::scalar::Dual<1>>| V2::new(l(&v.x), l(&v.y));
        FourBarPose {
            theta: *theta,
            phi_b: l(&self.phi_b),
            phi_d: l(&self.phi_d),
            dphi: [l(&self.dphi[0]), l(&self.dphi[1])],
            ddphi: [l(&self.ddphi[0]), l(&self.ddphi[1])],
            a_point: l2(&self.a_point),
            b_point: l2(&self.b_point),
            c_point: l2(&self.c_point),
            d_point: l2(&self.d_point),
            k_t: l2(&self.k_t),
            dk_t: l2(&self.dk_t),
            ddk_t: l2(&self.ddk_t),
            kind: self.kind,
        }
    }
}

/// `x(theta)` computed on a one-direction dual flexion, lifted to a flexion of any scalar.
pub(crate) fn lift1<T: Real>(x: &crate::scalar::Dual<1>, theta: &T) -> T {
    T::with_tangents_of(x.re, theta, x.tangent(0))
}

impl FourBarPose {
    /// The instantaneous centre of rotation of the thigh relative to the shin, relative to A
    /// in the shin frame (paper Fig. 4): the intersection of the two moving bars' lines.
    /// `None` when the bars are parallel (the ICR is at infinity).
    pub fn icr_rel_a(&self) -> Option<Vec2> {
        let vb = v(self.phi_b);
        let vd = v(self.phi_d);
        let den = cross(&vd, &vb);
        if den.abs() < 1e-14 {
            return None;
        }
        let w = self.b_point - self.a_point;
        let s = cross(&w, &vb) / den;
        Some(vd * s)
    }
}

/// The motor's joint variable at one flexion and its derivatives with respect to `theta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorState<T: Real = f64> {
    /// Motor angle (rad): `q_bar - q_body`, or `theta` for the `flexion` place.
    pub angle: T,
    /// `d angle / d theta`: the torque ratio (motor torque = flexion torque / this).
    pub d1: T,
    /// `d² angle / d theta²`.
    pub d2: T,
}

impl<T: Real> MotorState<T> {
    /// `d theta / d angle`.
    pub fn dtheta(&self) -> T {
        T::one() / self.d1
    }

    /// `d² theta / d angle²`.
    pub fn ddtheta(&self) -> T {
        -self.d2 / (self.d1 * self.d1 * self.d1)
    }
}

/// Coefficients of a motor's joint variable as a linear form in the absolute angles
/// `(q_shin, q_thigh, q_b, q_d)` (SPEC §5: its column of `D_Gamma`).
pub type MotorForm = [f64; 4];

/// A four-bar knee: lengths, topology, assembly branch and motor place.
///
/// The lengths are of the kernel's scalar: `f64` (built from a model, where every analysis
/// lives), or cast to a dual number ([`FourBar::cast`]) for derivatives with respect to the
/// lengths themselves; topology, branch and motor place are discrete.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FourBar<T: Real = f64> {
    /// Shin bar AB (m).
    pub a: T,
    /// Moving bar at B (m).
    pub b: T,
    /// Thigh bar CD (m).
    pub c: T,
    /// Moving bar at A (m).
    pub d: T,
    /// Topology.
    pub kind: FourBarKind,
    /// Motor place.
    pub motor: MotorPlace,
    /// Assembly branch `s = sign cross(v(phi_b), v(phi_d))`, fixed along the branch.
    pub branch: f64,
    /// The usable range of `cached_motor`, computed once at construction.
    #[serde(skip)]
    cached_range: Option<(MotorPlace, f64, f64)>,
}

impl<T: Real> FourBar<T> {
    /// Normalised discriminant `h² / b²` of the circle intersection: positive where the
    /// knee assembles, zero at an assembly limit (on any scalar: with dual lengths, its
    /// derivatives with respect to them; the co-design's assembly margin).
    pub fn discriminant(&self, theta: T) -> T {
        let p1 = self.point_b();
        let delta = self.a_prime(theta) - p1;
        let l = delta.norm();
        if l.re() < 1e-300 {
            return T::cst(-1.0);
        }
        let x = (l * l + self.b * self.b - self.d * self.d) / (T::cst(2.0) * l);
        (self.b * self.b - x * x) / (self.b * self.b)
    }

    /// The same linkage (kind, motor place, assembly branch) with lengths `[a, b, c, d]` on
    /// another scalar: with dual lengths, every pose carries its derivatives with respect
    /// to them. The branch is kept as it is, not chosen anew (see [`FourBar::new`]).
    pub fn with_lengths<U: Real>(&self, l: [U; 4]) -> FourBar<U> {
        let [a, b, c, d] = l;
        FourBar {
            a,
            b,
            c,
            d,
            kind: self.kind,
            motor: self.motor,
            branch: self.branch,
            cached_range: None,
        }
    }

    /// This four-bar with its lengths cast by `f` (to a dual number: constants, or seeded as
    /// variables for derivatives with respect to the lengths).
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> FourBar<U> {
        FourBar {
            a: f(self.a),
            b: f(self.b),
            c: f(self.c),
            d: f(self.d),
            kind: self.kind,
            motor: self.motor,
            branch: self.branch,
            cached_range: self.cached_range,
        }
    }

    /// Whether no length carries a tangent (always for `f64`).
    pub fn lengths_constant(&self) -> bool {
        [self.a, self.b, self.c, self.d]
            .iter()
            .all(Real::is_constant)
    }

    fn point_a(&self) -> V2<T> {
        V2::new(self.a * T::cst(-0.5), T::zero())
    }

    fn point_b(&self) -> V2<T> {
        V2::new(self.a * T::cst(0.5), T::zero())
    }

    /// `A' = A - s_c c u(theta)`: the centre of the second circle.
    fn a_prime(&self, theta: T) -> V2<T> {
        self.point_a() - u(theta) * (self.c * T::cst(self.kind.sign()))
    }

    /// The linear form of the motor's joint variable in `(q_shin, q_thigh, q_b, q_d)`.
    pub fn motor_form(&self) -> MotorForm {
        let crossed = self.kind == FourBarKind::Crossed;
        match self.motor {
            MotorPlace::ShinB => [-1.0, 0.0, 1.0, 0.0],
            MotorPlace::ShinA => [-1.0, 0.0, 0.0, 1.0],
            // The bar ending at C is the `b` bar when crossed, the `d` bar when open.
            MotorPlace::ThighC if crossed => [0.0, -1.0, 1.0, 0.0],
            MotorPlace::ThighC => [0.0, -1.0, 0.0, 1.0],
            MotorPlace::ThighD if crossed => [0.0, -1.0, 0.0, 1.0],
            MotorPlace::ThighD => [0.0, -1.0, 1.0, 0.0],
            MotorPlace::Flexion => [-1.0, 1.0, 0.0, 0.0],
        }
    }

    /// The lengths' real parts: the `f64` four-bar every analysis and iteration runs on.
    pub fn re(&self) -> FourBar {
        self.map(|x| x.re())
    }

    /// The free end of the `b` bar on branch `s`, or `None` where the circles do not meet.
    fn free_end(&self, theta: T, s: f64) -> Option<V2<T>> {
        let p1 = self.point_b();
        let delta = self.a_prime(theta) - p1;
        let l = delta.norm();
        if l.re() < 1e-300 {
            return None;
        }
        let e = delta / l;
        let x = (l * l + self.b * self.b - self.d * self.d) / (T::cst(2.0) * l);
        let h2 = self.b * self.b - x * x;
        if h2.re() < 0.0 {
            return None;
        }
        Some(p1 + e * x + perp(&e) * (T::cst(s) * h2.sqrt()))
    }

    /// Solves the knee at flexion `theta` on its branch: bar angles, points, and first and
    /// second derivatives with respect to `theta`.
    pub fn pose(&self, theta: T) -> Result<FourBarPose<T>> {
        if !theta.re().is_finite() {
            return Err(Error::NotFinite {
                what: "theta".into(),
            });
        }
        let x = self
            .free_end(theta, self.branch)
            .ok_or_else(|| Error::cannot_assemble(theta.re()))?;
        let pa = self.point_a();
        let pb = self.point_b();
        let phi_b = angle_of_v(&(x - pb));
        let phi_d = angle_of_v(&(x - self.a_prime(theta)));
        let (ub, ud) = (u(phi_b), u(phi_d));
        let (vb, vd) = (v(phi_b), v(phi_d));
        let sc = self.kind.sign();
        let (b, d) = (self.b, self.d);
        // dG/dphi = [-b u_b | d u_d];  dG/dtheta = s_c c v(theta).
        let det = cross(&(ub * -b), &(ud * d));
        if det.re().abs() < 1e-14 * self.b.re() * self.d.re() {
            return Err(Error::Singular {
                what: format!("four-bar bars parallel at theta = {}", theta.re()),
            });
        }
        let solve = |rhs: V2<T>| -> [T; 2] {
            let c0 = ub * -b;
            let c1 = ud * d;
            [cross(&rhs, &c1) / det, cross(&c0, &rhs) / det]
        };
        let dphi = solve(v(theta) * (self.c * T::cst(-sc)));
        // Second derivative: [-b u_b | d u_d] phi'' = b v_b phi_b'² - d v_d phi_d'² + s_c c u(theta).
        let ddphi = solve(
            vb * (b * dphi[0] * dphi[0]) - vd * (d * dphi[1] * dphi[1])
                + u(theta) * (self.c * T::cst(sc)),
        );
        let half_c = self.c * T::cst(0.5);
        let sc_half_c = half_c * T::cst(sc);
        let k_t = pb + vb * b + u(theta) * sc_half_c;
        let dk_t = ub * (-b * dphi[0]) + v(theta) * sc_half_c;
        let ddk_t = vb * (-b * dphi[0] * dphi[0]) + ub * (-b * ddphi[0]) - u(theta) * sc_half_c;
        Ok(FourBarPose {
            theta,
            phi_b,
            phi_d,
            dphi,
            ddphi,
            a_point: pa,
            b_point: pb,
            c_point: k_t - u(theta) * half_c,
            d_point: k_t + u(theta) * half_c,
            k_t,
            dk_t,
            ddk_t,
            kind: self.kind,
        })
    }

    /// The motor's joint variable and its `theta`-derivatives at a solved pose.
    pub fn motor_of_pose(&self, p: &FourBarPose<T>) -> MotorState<T> {
        // In the shin frame q_shin = 0, q_thigh = theta, q_b = phi_b, q_d = phi_d.
        let f = self.motor_form().map(T::cst);
        MotorState {
            angle: f[1] * p.theta + f[2] * p.phi_b + f[3] * p.phi_d,
            d1: f[1] + f[2] * p.dphi[0] + f[3] * p.dphi[1],
            d2: f[2] * p.ddphi[0] + f[3] * p.ddphi[1],
        }
    }
}

impl FourBar {
    /// A four-bar from lengths; the branch is the one with the thigh bar above AB at full
    /// extension. Errors if a length is not positive and finite or if the knee cannot be
    /// assembled at `theta = 0`.
    pub fn new(
        a: f64,
        b: f64,
        c: f64,
        d: f64,
        kind: FourBarKind,
        motor: MotorPlace,
    ) -> Result<Self> {
        for (name, x) in [("knee.a", a), ("knee.b", b), ("knee.c", c), ("knee.d", d)] {
            if !x.is_finite() || x <= 0.0 {
                return Err(Error::invalid(
                    name,
                    x,
                    "four-bar lengths must be positive and finite",
                ));
            }
        }
        let mut fb = FourBar {
            a,
            b,
            c,
            d,
            kind,
            motor,
            branch: 1.0,
            cached_range: None,
        };
        let up = fb.free_end(0.0, 1.0);
        let down = fb.free_end(0.0, -1.0);
        fb.branch = match (up, down) {
            (Some(p), Some(q)) => {
                if p.y >= q.y {
                    1.0
                } else {
                    -1.0
                }
            }
            _ => return Err(Error::cannot_assemble(0.0)),
        };
        let (lo, hi) = fb.usable_range();
        fb.cached_range = Some((motor, lo, hi));
        Ok(fb)
    }

    /// The four-bar of a model's knee parameters (`kind` must be crossed or open).
    pub fn from_params(k: &KneeParams) -> Result<Self> {
        let kind = match k.kind {
            KneeKind::Crossed => FourBarKind::Crossed,
            KneeKind::Open => FourBarKind::Open,
            KneeKind::Revolute => {
                return Err(Error::UnknownOption {
                    what: "four-bar kind".into(),
                    value: "revolute".into(),
                    expected: "crossed, open".into(),
                })
            }
        };
        FourBar::new(k.a, k.b, k.c, k.d, kind, k.motor)
    }

    /// The built-in Table 1 linkage of the given kind with the default motor.
    pub fn table1(kind: FourBarKind) -> Self {
        // Table 1 assembles at full extension, so this cannot fail.
        FourBar::new(0.029, 0.035, 0.015, 0.025, kind, MotorPlace::ShinB)
            .unwrap_or_else(|_| unreachable!("Table 1 four-bar assembles"))
    }

    /// The loop residual `G` of a pose (shin frame); zero up to round-off.
    pub fn loop_residual(&self, pose: &FourBarPose) -> Vec2 {
        u(0.0) * self.a + v(pose.phi_b) * self.b + u(pose.theta) * (self.kind.sign() * self.c)
            - v(pose.phi_d) * self.d
    }

    /// Absolute bar angles `(q_bc, q_ad)` from the shin and thigh angles.
    pub fn bar_angles(&self, q_shin: f64, q_thigh: f64) -> Result<(f64, f64)> {
        let p = self.pose(q_thigh - q_shin)?;
        Ok((q_shin + p.phi_b, q_shin + p.phi_d))
    }

    /// Our Freudenstein relation `F(phi_b, theta)` (see the module docs), zero on the loop.
    pub fn freudenstein(&self, phi_b: f64, theta: f64) -> f64 {
        let (a, b, c, d) = (self.a, self.b, self.c, self.d);
        let sc = self.kind.sign();
        a * a + b * b + c * c - d * d - 2.0 * a * b * phi_b.sin()
            + 2.0 * sc * a * c * theta.cos()
            + 2.0 * sc * b * c * (theta - phi_b).sin()
    }

    /// Partial derivatives `(dF/dphi_b, dF/dtheta)` of [`FourBar::freudenstein`]; the
    /// input–output derivative is `d theta / d phi_b = -F_phi / F_theta` (paper Eq. (8)).
    pub fn freudenstein_partials(&self, phi_b: f64, theta: f64) -> (f64, f64) {
        let (a, b, c) = (self.a, self.b, self.c);
        let sc = self.kind.sign();
        let f_phi = -2.0 * a * b * phi_b.cos() - 2.0 * sc * b * c * (theta - phi_b).cos();
        let f_theta = -2.0 * sc * a * c * theta.sin() + 2.0 * sc * b * c * (theta - phi_b).cos();
        (f_phi, f_theta)
    }

    /// Grashof class (ground AB, input `b`, coupler `c`, follower `d`).
    pub fn grashof(&self) -> Grashof {
        let links = [self.a, self.b, self.c, self.d];
        let (mut imin, mut imax) = (0, 0);
        for i in 1..4 {
            if links[i] < links[imin] {
                imin = i;
            }
            if links[i] > links[imax] {
                imax = i;
            }
        }
        let total: f64 = links.iter().sum();
        let s_l = links[imin] + links[imax];
        let p_q = total - s_l;
        let tol = 1e-12 * total;
        if (s_l - p_q).abs() <= tol {
            Grashof::ChangePoint
        } else if s_l > p_q {
            Grashof::TripleRocker
        } else {
            match imin {
                0 => Grashof::DoubleCrank,
                1 => Grashof::CrankRocker,
                2 => Grashof::DoubleRocker,
                _ => Grashof::RockerCrank,
            }
        }
    }

    /// The motor's joint variable at flexion `theta`.
    pub fn motor(&self, theta: f64) -> Result<MotorState> {
        Ok(self.motor_of_pose(&self.pose(theta)?))
    }

    /// Singular flexion angles over a full turn `(-pi, pi]`, each located by bisection to
    /// 1e-12 rad: motor dead points (`d angle/d theta = 0`) and assembly limits.
    pub fn singularities(&self) -> Vec<Singularity> {
        use std::f64::consts::PI;
        const N: usize = 7200;
        let h = 2.0 * PI / N as f64;
        let mut out = Vec::new();
        let motor_d1 = |t: f64| self.motor(t).ok().map(|m| m.d1);
        let mut prev_t = -PI;
        let mut prev_disc = self.discriminant(prev_t);
        let mut prev_d1 = motor_d1(prev_t);
        for i in 1..=N {
            let t = -PI + h * i as f64;
            let disc = self.discriminant(t);
            let d1 = motor_d1(t);
            if (prev_disc > 0.0) != (disc > 0.0) {
                let r = bisect(|x| self.discriminant(x), prev_t, t);
                out.push(Singularity {
                    theta: r,
                    kind: SingularityKind::AssemblyLimit,
                });
            } else if let (Some(p), Some(q)) = (prev_d1, d1) {
                if p != 0.0 && (p > 0.0) != (q > 0.0) {
                    let f = |x: f64| self.motor(x).map(|m| m.d1).unwrap_or(f64::NAN);
                    let r = bisect(f, prev_t, t);
                    // A sign change through a pole (det -> 0) is not a dead point.
                    if self.motor(r).map(|m| m.d1.abs() < 1e-6).unwrap_or(false) {
                        out.push(Singularity {
                            theta: r,
                            kind: SingularityKind::MotorDeadPoint,
                        });
                    }
                }
            }
            prev_t = t;
            prev_disc = disc;
            prev_d1 = d1;
        }
        out.sort_by(|x, y| x.theta.total_cmp(&y.theta));
        out.dedup_by(|x, y| (x.theta - y.theta).abs() < 1e-9);
        out
    }

    /// The usable flexion range around full extension: the open interval between the
    /// nearest singular angles below and above `theta = 0` (`(-pi, pi)` if none).
    pub fn usable_range(&self) -> (f64, f64) {
        use std::f64::consts::PI;
        if let Some((m, lo, hi)) = self.cached_range {
            if m == self.motor {
                return (lo, hi);
            }
        }
        let s = self.singularities();
        let lo = s
            .iter()
            .map(|x| x.theta)
            .filter(|&t| t < 0.0)
            .fold(-PI, f64::max);
        let hi = s
            .iter()
            .map(|x| x.theta)
            .filter(|&t| t > 0.0)
            .fold(PI, f64::min);
        (lo, hi)
    }

    /// Checks that the knee assembles on its branch over `[lo, hi]` (rad).
    pub fn check_range(&self, lo: f64, hi: f64) -> Result<()> {
        let n = (((hi - lo).to_degrees() * 4.0).ceil() as usize).max(2);
        for i in 0..=n {
            let t = lo + (hi - lo) * i as f64 / n as f64;
            self.pose(t)?;
        }
        Ok(())
    }

    /// The flexion at which the motor angle equals `angle`, inside the usable range where
    /// the motor angle is monotone (the assembly mode of the default knee). Safeguarded
    /// Newton on a bracket, to 1e-14 rad.
    pub fn theta_from_motor(&self, angle: f64) -> Result<f64> {
        if !angle.is_finite() {
            return Err(Error::NotFinite {
                what: "motor angle".into(),
            });
        }
        let (lo, hi) = self.usable_range();
        let margin = 1e-9;
        let (mut a, mut b) = (lo + margin, hi - margin);
        let g = |t: f64| self.motor(t).map(|m| m.angle - angle);
        let (mut ga, gb) = (g(a)?, g(b)?);
        if ga * gb > 0.0 {
            let (ma, mb) = (ga + angle, gb + angle);
            return Err(Error::OutOfReach {
                what: "motor angle".into(),
                value: angle,
                lo: ma.min(mb),
                hi: ma.max(mb),
            });
        }
        let mut t = 0.5 * (a + b);
        for _ in 0..200 {
            let m = self.motor(t)?;
            let gt = m.angle - angle;
            if gt == 0.0 {
                return Ok(t);
            }
            if (gt > 0.0) == (ga > 0.0) {
                a = t;
                ga = gt;
            } else {
                b = t;
            }
            let newton = t - gt / m.d1;
            t = if newton > a.min(b) && newton < a.max(b) {
                newton
            } else {
                0.5 * (a + b)
            };
            if (b - a).abs() < 1e-14 || gt.abs() < 1e-15 {
                return Ok(t);
            }
        }
        Ok(t)
    }
}

/// Bisection for a sign change of `f` on `[a, b]`, to 1e-13.
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let mut fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if (b - a).abs() < 1e-13 {
            return m;
        }
        let fm = f(m);
        if fm == 0.0 {
            return m;
        }
        if (fm > 0.0) == (fa > 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transmission_factor_from_angles_is_the_pose_s() {
        for kind in [FourBarKind::Crossed, FourBarKind::Open] {
            let fb = FourBar::table1(kind);
            for k in 0..=50 {
                let theta = (2.0 * k as f64).to_radians();
                let p = fb.pose(theta).unwrap();
                let mu = transmission_factor(p.theta, p.phi_d);
                assert!(
                    (mu - p.mu()).abs() < 1e-14,
                    "{kind:?} {theta}: {mu} {}",
                    p.mu()
                );
            }
        }
    }
}
