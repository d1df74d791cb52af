//! Completion of a consistent state `(x, ẋ, ẍ)` from a phase's independent coordinates
//! (SPEC §7, §9): single support on the flat foot of leg 1 (6 independent coordinates) and
//! double support on the front heel and the rear toe (5). Positions in closed form (the
//! four-bar's closed-form branch, the stance chain, and the rear leg's inverse kinematics);
//! velocities and accelerations by linear solves on the constraint Jacobians.

use nalgebra::{DMatrix, DVector};

use super::biped::{Biped, Contact};
use super::chain::Trig;
use crate::error::{check_finite, check_len, Error, Result};
use crate::kinematics::leg::FlexionBranch;
use crate::math::{lift2, Vec2, V2};
use crate::scalar::{LinearSystem, Real};

/// A full state (generic over the kernel's scalar).
#[derive(Debug, Clone, PartialEq)]
pub struct State<T: Real = f64> {
    /// Positions `x` (SPEC order).
    pub x: Vec<T>,
    /// Velocities `ẋ`.
    pub xd: Vec<T>,
    /// Accelerations `ẍ`.
    pub xdd: Vec<T>,
}

/// Names of the single-support independent coordinates.
pub const SINGLE_SUPPORT_COORDS: [&str; 6] = [
    "q_foot2", "q_shin1", "q_thigh1", "q_thigh2", "q_shin2", "q_trunk",
];
/// Names of the double-support independent coordinates.
pub const DOUBLE_SUPPORT_COORDS: [&str; 5] =
    ["q_foot1", "q_foot2", "q_shin1", "q_thigh1", "q_trunk"];

fn check3<T: Real>(what: &str, q: &[T], qd: &[T], qdd: &[T], n: usize) -> Result<()> {
    for (suffix, a) in [("", q), ("d", qd), ("dd", qdd)] {
        // The name is only built for an error: this runs for every gait sample.
        if a.len() != n || a.iter().any(|v| !v.re().is_finite()) {
            let name = format!("{what}{suffix}");
            check_len(&name, a, n)?;
            check_finite(&name, &crate::scalar::re_vec(a))?;
        }
    }
    Ok(())
}

impl<T: Real> Biped<T> {
    /// Sets the bar angles of `leg` (and their rates) from its shin and thigh.
    fn fill_bars(&self, leg: usize, x: &mut [T], xd: &mut [T], xdd: &mut [T]) -> Result<()> {
        let lc = self.layout().legs[leg];
        let Some([ib, id]) = lc.bars else {
            return Ok(());
        };
        let th = x[lc.thigh] - x[lc.shin];
        let thd = xd[lc.thigh] - xd[lc.shin];
        let thdd = xdd[lc.thigh] - xdd[lc.shin];
        let k = self.knee().state(th)?;
        for (j, i) in [ib, id].into_iter().enumerate() {
            x[i] = x[lc.shin] + k.phi[j];
            xd[i] = xd[lc.shin] + k.dphi[j] * thd;
            xdd[i] = xdd[lc.shin] + k.ddphi[j] * thd * thd + k.dphi[j] * thdd;
        }
        Ok(())
    }

    /// Places the hip so that the chain `anchor` sits at `target` (position only).
    fn place_hip(&self, anchor: &super::chain::Chain<T>, target: V2<T>, x: &mut [T]) {
        let (ix, iy) = (self.layout().hip_x, self.layout().hip_y);
        x[ix] = T::zero();
        x[iy] = T::zero();
        let p0 = anchor.position(x);
        x[ix] = target.x - p0.x;
        x[iy] = target.y - p0.y;
    }

    /// Stacks the loop rows and the contacts' rows: `(J, J̇ ẋ)`.
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn constraint_jacobian(
        &self,
        x: &[T],
        xd: &[T],
        contacts: &[Contact],
    ) -> (DMatrix<T>, DVector<T>) {
        self.assert_len("x", x);
        self.constraint_jacobian_at(&Trig::new(x), xd, contacts)
    }

    /// [`Biped::constraint_jacobian`] from the [`Trig`] table of `x`.
    fn constraint_jacobian_at(
        &self,
        t: &Trig<T>,
        xd: &[T],
        contacts: &[Contact],
    ) -> (DMatrix<T>, DVector<T>) {
        let nl = self.n_loop();
        let m = nl + contacts.iter().map(|c| c.rows()).sum::<usize>();
        let mut j = DMatrix::zeros(m, self.n());
        let mut jd = DVector::zeros(m);
        self.loops_into(t, xd, &mut j, &mut jd);
        let mut row = nl;
        for &c in contacts {
            self.contact_into(c, t, xd, &mut j, &mut jd, row);
            row += c.rows();
        }
        (j, jd)
    }

    /// One value per constraint row (loops, then `contacts` in order): `point(chain)` for
    /// each constrained point, `angle(foot)` for a flat foot's angle row. With the chains'
    /// velocities, `J ẋ`; with their accelerations, `J ẍ + J̇ ẋ`.
    fn constraint_rows(
        &self,
        contacts: &[Contact],
        point: impl Fn(&super::chain::Chain<T>) -> V2<T>,
        angle: impl Fn(usize) -> T,
    ) -> Vec<T> {
        let mut rows = Vec::with_capacity(self.n_loop() + 3 * contacts.len());
        for l in self.loop_chains() {
            let v = point(l);
            rows.extend([v.x, v.y]);
        }
        for &c in contacts {
            let (chain, flat) = self.contact_chain(c);
            let v = point(chain);
            rows.extend([v.x, v.y]);
            if flat {
                rows.push(angle(self.layout().legs[c.leg()].foot));
            }
        }
        rows
    }

    /// Given `x` and the independent entries of `ẋ`, `ẍ`, solves the constraints of
    /// `contacts` (and the loops) for the dependent entries `dep`.
    ///
    /// Panics unless `x` has [`Biped::n`] entries (check with [`Biped::check_state`]).
    pub fn complete_rates(
        &self,
        x: &[T],
        contacts: &[Contact],
        dep: &[usize],
        xd: &mut [T],
        xdd: &mut [T],
    ) -> Result<()> {
        self.assert_len("x", x);
        let n = self.n();
        for &i in dep {
            xd[i] = T::zero();
            xdd[i] = T::zero();
        }
        // One trig table for both passes (J does not depend on ẋ; J̇ ẋ needs the full ẋ).
        let t = Trig::new(x);
        let (j, _) = self.constraint_jacobian_at(&t, xd, contacts);
        if j.nrows() != dep.len() {
            return Err(Error::DimensionMismatch {
                what: "dependent coordinates".into(),
                expected: j.nrows(),
                got: dep.len(),
            });
        }
        let nd = dep.len();
        let lu = LinearSystem::new(nd, |r, c| j[(r, dep[c])]);
        let singular = || Error::Singular {
            what:
                "constraint Jacobian of the dependent coordinates (a straight leg or aligned bars)"
                    .into(),
        };
        // Velocity: J ẋ = 0 with the dependent part zero so far.
        let vel = self.constraint_rows(contacts, |c| c.velocity(&t, xd), |f| xd[f]);
        let mut sol: Vec<T> = vel.iter().map(|v| -*v).collect();
        if !lu.solve(&mut sol) {
            return Err(singular());
        }
        for (k, &i) in dep.iter().enumerate() {
            xd[i] = sol[k];
        }
        // Acceleration: J ẍ = -J̇ ẋ with the full ẋ (the dependent part of ẍ zero so far).
        let acc = self.constraint_rows(contacts, |c| c.acceleration(&t, xd, xdd), |f| xdd[f]);
        let mut sol: Vec<T> = acc.iter().map(|v| -*v).collect();
        if !lu.solve(&mut sol) {
            return Err(singular());
        }
        for (k, &i) in dep.iter().enumerate() {
            xdd[i] = sol[k];
        }
        debug_assert_eq!(x.len(), n);
        Ok(())
    }

    /// Single support on the flat foot of leg 1, its ankle at `(0, H_p)` (SPEC §1):
    /// `q = [q_foot2, q_shin1, q_thigh1, q_thigh2, q_shin2, q_trunk]` and rates.
    pub fn complete_single_support(&self, q: &[T], qd: &[T], qdd: &[T]) -> Result<State<T>> {
        check3("q", q, qd, qdd, 6)?;
        let n = self.n();
        let lay = *self.layout();
        let [l1, l2] = lay.legs;
        let idx = [l2.foot, l1.shin, l1.thigh, l2.thigh, l2.shin, lay.trunk];
        let z = T::zero();
        let (mut x, mut xd, mut xdd) = (vec![z; n], vec![z; n], vec![z; n]);
        for (k, &i) in idx.iter().enumerate() {
            x[i] = q[k];
            xd[i] = qd[k];
            xdd[i] = qdd[k];
        }
        self.fill_bars(0, &mut x, &mut xd, &mut xdd)?;
        self.fill_bars(1, &mut x, &mut xd, &mut xdd)?;
        let hp = self.model().foot.ankle_height;
        self.place_hip(
            &self.leg_points(0).ankle,
            lift2(&Vec2::new(0.0, hp)),
            &mut x,
        );
        let mut dep = vec![l1.foot, lay.hip_x, lay.hip_y];
        for l in [l1, l2] {
            if let Some(b) = l.bars {
                dep.extend_from_slice(&b);
            }
        }
        self.complete_rates(&x, &[Contact::Flat(0)], &dep, &mut xd, &mut xdd)?;
        Ok(State { x, xd, xdd })
    }

    /// Double support (SPEC §9): the front foot (leg 1) pivots on its heel at `(-l_p, 0)`,
    /// the rear foot (leg 2) on its toe at `(L_p - l_p - step, 0)`;
    /// `q = [q_foot1, q_foot2, q_shin1, q_thigh1, q_trunk]` and rates. The rear leg closes
    /// by inverse kinematics with its knee flexion on `rear_branch`.
    pub fn complete_double_support(
        &self,
        q: &[T],
        qd: &[T],
        qdd: &[T],
        step: T,
        rear_branch: FlexionBranch,
    ) -> Result<State<T>> {
        check3("q", q, qd, qdd, 5)?;
        if !step.re().is_finite() {
            return Err(Error::NotFinite {
                what: "step".into(),
            });
        }
        let n = self.n();
        let lay = *self.layout();
        let [l1, l2] = lay.legs;
        let f = &self.model().foot;
        let idx = [l1.foot, l2.foot, l1.shin, l1.thigh, lay.trunk];
        let z = T::zero();
        let (mut x, mut xd, mut xdd) = (vec![z; n], vec![z; n], vec![z; n]);
        for (k, &i) in idx.iter().enumerate() {
            x[i] = q[k];
            xd[i] = qd[k];
            xdd[i] = qdd[k];
        }
        self.fill_bars(0, &mut x, &mut xd, &mut xdd)?;
        self.place_hip(
            &self.leg_points(0).heel,
            lift2(&Vec2::new(-f.heel_to_ankle, 0.0)),
            &mut x,
        );
        // Rear leg: toe fixed, foot angle given, so the ankle is known.
        let toe = V2::new(T::cst(f.length - f.heel_to_ankle) - step, T::zero());
        let ankle2 = toe
            - super::chain::rot(
                x[l2.foot],
                &Vec2::new(f.length - f.heel_to_ankle, -f.ankle_height),
            );
        let hip = V2::new(x[lay.hip_x], x[lay.hip_y]);
        let (qs2, qt2) = self.leg().inverse(hip, ankle2, rear_branch)?;
        x[l2.shin] = qs2;
        x[l2.thigh] = qt2;
        // Bars of leg 2 (positions only: rates come from the linear solve).
        let mut zero = vec![z; n];
        let mut zero2 = vec![z; n];
        self.fill_bars(1, &mut x, &mut zero, &mut zero2)?;
        let mut dep = vec![l2.shin, l2.thigh, lay.hip_x, lay.hip_y];
        for l in [l1, l2] {
            if let Some(b) = l.bars {
                dep.extend_from_slice(&b);
            }
        }
        self.complete_rates(
            &x,
            &[Contact::Heel(0), Contact::Toe(1)],
            &dep,
            &mut xd,
            &mut xdd,
        )?;
        Ok(State { x, xd, xdd })
    }
}
