//! Inverse dynamics along a prescribed motion (SPEC §7): single support on a flat foot
//! through the full model (torques, loop forces and the flat foot's reaction at once) and
//! through the reduced model of paper Eq. (22) (the stance foot's three constraints
//! eliminated); double support on the front heel and the rear toe with the rear toe's
//! horizontal reaction prescribed (paper Eq. (36)).

use nalgebra::{DMatrix, DVector};

use super::biped::{Biped, BipedData, Contact};
use super::small_lu::SmallLu;
use crate::error::{Error, Result};
use crate::scalar::{LinearSystem, Real};

/// Forces of single support on the flat foot of leg 1.
#[derive(Debug, Clone, PartialEq)]
pub struct SingleSupportForces<T: Real = f64> {
    /// The six torques (SPEC §5 order).
    pub torques: [T; 6],
    /// Loop multipliers (force on the `d` bar's free end, x and y, per knee).
    pub loop_forces: Vec<T>,
    /// Ground reaction `(fx, fy, m)`: world force and couple about the sole point below
    /// the stance ankle.
    pub reaction: [T; 3],
    /// Centre of pressure relative to the stance ankle, `m / fy`.
    pub zmp_x: T,
}

/// Forces of double support on the front heel (leg 1) and the rear toe (leg 2).
#[derive(Debug, Clone, PartialEq)]
pub struct DoubleSupportForces<T: Real = f64> {
    /// The six torques.
    pub torques: [T; 6],
    /// Loop multipliers.
    pub loop_forces: Vec<T>,
    /// Front heel reaction `(fx, fy)`.
    pub front_heel: [T; 2],
    /// Rear toe reaction `(fx, fy)`; `fx` is the prescribed one.
    pub rear_toe: [T; 2],
}

/// The reduced single-support model (paper Eq. (22)) at one state: coordinates `x` without
/// `q_foot1, x_hip, y_hip`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedModel {
    /// Indices of the reduced coordinates in `x`.
    pub coords: Vec<usize>,
    /// `M_r = Phi^T A Phi`.
    pub mass_matrix: DMatrix<f64>,
    /// `h_r = Phi^T (A Phi_dot qd + h)`.
    pub bias: DVector<f64>,
    /// `Phi^T D_Gamma`.
    pub actuation: DMatrix<f64>,
    /// `J_loop Phi`.
    pub loop_jacobian: DMatrix<f64>,
    /// `Phi = dx/dq`.
    pub phi: DMatrix<f64>,
}

/// Solves the `n x n` system whose entries `fill` sets, for `rhs`, on the stack
/// ([`SmallLu`]: the same factors and rounding as nalgebra's `lu().solve()`, without
/// its allocations).
fn solve_square(
    n: usize,
    fill: impl FnOnce(&mut SmallLu),
    mut rhs: DVector<f64>,
    what: &str,
) -> Result<DVector<f64>> {
    let mut lu = SmallLu::for_system(n, what)?;
    fill(&mut lu);
    lu.factor();
    if !lu.solve(rhs.as_mut_slice()) || rhs.iter().any(|v| !v.is_finite()) {
        return Err(Error::Singular { what: what.into() });
    }
    Ok(rhs)
}

/// Columns `c0..` of the system are the columns of `m` (all its rows).
fn set_columns(lu: &mut SmallLu, c0: usize, m: &DMatrix<f64>) {
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            lu.set(r, c0 + c, m[(r, c)]);
        }
    }
}

/// Columns `c0..` of the system are the rows of `m` (`m^T`).
fn set_columns_t(lu: &mut SmallLu, c0: usize, m: &DMatrix<f64>) {
    for k in 0..m.nrows() {
        for r in 0..m.ncols() {
            lu.set(r, c0 + k, m[(k, r)]);
        }
    }
}

/// Solves the `n x n` system whose column `c` is `col(c)` (a slice of `n` rows) for `rhs`
/// ([`LinearSystem`]: the stack LU for `f64`, tangents by the implicit rule otherwise).
fn solve_columns<T: Real>(
    n: usize,
    col: impl Fn(usize, usize) -> T,
    mut rhs: DVector<T>,
    what: &str,
) -> Result<DVector<T>> {
    if n > super::small_lu::SMALL {
        return Err(Error::DimensionMismatch {
            what: format!("{what} (at most {} unknowns)", super::small_lu::SMALL),
            expected: super::small_lu::SMALL,
            got: n,
        });
    }
    let lu = LinearSystem::new(n, col);
    if !lu.solve(rhs.as_mut_slice()) {
        return Err(Error::Singular { what: what.into() });
    }
    Ok(rhs)
}

/// Entry `(r, c)` of the inverse-dynamics matrix `[D_Gamma | J_loop^T | J_1^T | J_2^T ...]`
/// (the contact blocks' rows, transposed, in order).
fn system_entry<T: Real>(
    d: &BipedData<T>,
    contacts: &[nalgebra::DMatrixView<'_, T>],
    r: usize,
    c: usize,
) -> T {
    let nl = d.loop_jacobian.nrows();
    if c < 6 {
        return d.actuation[(r, c)];
    }
    if c < 6 + nl {
        return d.loop_jacobian[(c - 6, r)];
    }
    let mut k = c - 6 - nl;
    for j in contacts {
        if k < j.nrows() {
            return j[(k, r)];
        }
        k -= j.nrows();
    }
    T::zero()
}

impl Biped {
    /// The reduced single-support model at `(x, ẋ)` (stance foot 1 flat).
    pub fn reduced_model(
        &self,
        x: &[f64],
        xd: &[f64],
        data: &mut BipedData,
    ) -> Result<ReducedModel> {
        self.compute(x, xd, data)?;
        let lay = *self.layout();
        let n = self.n();
        let coords: Vec<usize> = (0..n)
            .filter(|&i| i != lay.legs[0].foot && i != lay.hip_x && i != lay.hip_y)
            .collect();
        let nr = coords.len();
        // Hip = (0, H_p) - ankle1_rel(q): dHip/dq_k = -d ankle1/dq_k.
        let ankle = &self.leg_points(0).ankle;
        let mut ja = DMatrix::zeros(2, n);
        ankle.jacobian_into(&data.trig, &mut ja, 0);
        let mut phi = DMatrix::zeros(n, nr);
        for (c, &k) in coords.iter().enumerate() {
            phi[(k, c)] = 1.0;
            phi[(lay.hip_x, c)] = -ja[(0, k)];
            phi[(lay.hip_y, c)] = -ja[(1, k)];
        }
        // Phi_dot qd: only the hip rows, -(J̇ ẋ) of the ankle chain with the foot's rate zero
        // (the stance foot does not move; its angle is not in the chain anyway).
        let jd = ankle.jdot_xd(&data.trig, xd);
        let mut phid_qd = DVector::zeros(n);
        phid_qd[lay.hip_x] = -jd.x;
        phid_qd[lay.hip_y] = -jd.y;
        let pt = phi.transpose();
        let mass_matrix = &pt * &data.mass_matrix * &phi;
        let bias = &pt * (&data.mass_matrix * phid_qd + &data.bias);
        Ok(ReducedModel {
            coords,
            mass_matrix,
            bias,
            actuation: &pt * &data.actuation,
            loop_jacobian: &data.loop_jacobian * &phi,
            phi,
        })
    }

    /// Reduced-model single-support inverse dynamics (paper Eq. (22)): torques and loop
    /// forces from `[Phi^T D | (J_loop Phi)^T] [Gamma; f] = M_r q̈ + h_r`; the reaction
    /// force from Newton's law on the whole robot (Eq. (24)) and its couple from the stance
    /// foot's equilibrium (Eq. (26) with SPEC §6's sign).
    pub fn inverse_dynamics_single_support_reduced(
        &self,
        x: &[f64],
        xd: &[f64],
        xdd: &[f64],
        data: &mut BipedData,
    ) -> Result<SingleSupportForces> {
        self.check_state("xdd", xdd)?;
        let red = self.reduced_model(x, xd, data)?;
        let nr = red.coords.len();
        let nl = self.n_loop();
        let fill = |lu: &mut SmallLu| {
            set_columns(lu, 0, &red.actuation);
            set_columns_t(lu, 6, &red.loop_jacobian);
        };
        let qdd = DVector::from_iterator(nr, red.coords.iter().map(|&i| xdd[i]));
        let rhs = &red.mass_matrix * qdd + &red.bias;
        let z = solve_square(nr, fill, rhs, "reduced single-support inverse dynamics")?;
        let torques = [z[0], z[1], z[2], z[3], z[4], z[5]];
        let mass = self.total_mass();
        let g = self.model().gravity;
        let acc = self.com_acceleration(x, xd, xdd);
        let (fx, fy) = (mass * acc.x, mass * (acc.y + g));
        let f = &self.model().foot;
        let couple = f.com_forward * f.mass * g - f.ankle_height * fx - torques[0];
        Ok(SingleSupportForces {
            torques,
            loop_forces: z.rows(6, nl).iter().copied().collect(),
            reaction: [fx, fy, couple],
            zmp_x: couple / fy,
        })
    }
}

impl<T: Real> Biped<T> {
    /// Checks a motion's sizes and finiteness and fills the loop and actuation parts of
    /// `data` and its sin/cos table (the inverse dynamics' common start; the mass matrix is
    /// not formed: [`Biped::generalized_forces`] gives `A ẍ + h`).
    fn start_inverse(&self, x: &[T], xd: &[T], xdd: &[T], data: &mut BipedData<T>) -> Result<()> {
        self.check_state("xdd", xdd)?;
        self.compute_constraints(x, xd, data)
    }

    /// Full-model single-support inverse dynamics: solves
    /// `[D_Gamma | J_loop^T | J_c1^T] [Gamma; f_loop; r1] = A ẍ + h` (n×n). Fills `data`'s
    /// loop and actuation parts; `A ẍ + h` comes from [`Biped::generalized_forces`].
    pub fn inverse_dynamics_single_support(
        &self,
        x: &[T],
        xd: &[T],
        xdd: &[T],
        data: &mut BipedData<T>,
    ) -> Result<SingleSupportForces<T>> {
        self.start_inverse(x, xd, xdd, data)?;
        let n = self.n();
        let nl = self.n_loop();
        let d = &*data;
        let (jc, _) = self.contact_rows(Contact::Flat(0), &d.trig, xd);
        let col = |r: usize, c: usize| system_entry(d, &[jc.rows(0, 3)], r, c);
        let rhs = self.generalized_forces(d, xd, xdd);
        let z = solve_columns(n, col, rhs, "single-support inverse dynamics")?;
        let torques = [z[0], z[1], z[2], z[3], z[4], z[5]];
        let reaction = [z[6 + nl], z[7 + nl], z[8 + nl]];
        Ok(SingleSupportForces {
            torques,
            loop_forces: z.rows(6, nl).iter().copied().collect(),
            reaction,
            zmp_x: reaction[2] / reaction[1],
        })
    }

    /// Double-support inverse dynamics (front heel of leg 1, rear toe of leg 2) with the
    /// rear toe's horizontal reaction `rear_toe_fx` prescribed (paper Eq. (36)). Fills
    /// `data` as [`Biped::inverse_dynamics_single_support`] does.
    pub fn inverse_dynamics_double_support(
        &self,
        x: &[T],
        xd: &[T],
        xdd: &[T],
        rear_toe_fx: T,
        data: &mut BipedData<T>,
    ) -> Result<DoubleSupportForces<T>> {
        self.start_inverse(x, xd, xdd, data)?;
        if !rear_toe_fx.re().is_finite() {
            return Err(Error::NotFinite {
                what: "rear_toe_fx".into(),
            });
        }
        let n = self.n();
        let nl = self.n_loop();
        let d = &*data;
        let (jh, _) = self.contact_rows(Contact::Heel(0), &d.trig, xd);
        let (jt, _) = self.contact_rows(Contact::Toe(1), &d.trig, xd);
        // The rear toe's horizontal reaction is prescribed: only its vertical row is unknown.
        let col = |r: usize, c: usize| system_entry(d, &[jh.rows(0, 2), jt.rows(1, 1)], r, c);
        let rhs = self.generalized_forces(d, xd, xdd) - jt.row(0).transpose() * rear_toe_fx;
        let z = solve_columns(n, col, rhs, "double-support inverse dynamics")?;
        Ok(DoubleSupportForces {
            torques: [z[0], z[1], z[2], z[3], z[4], z[5]],
            loop_forces: z.rows(6, nl).iter().copied().collect(),
            front_heel: [z[6 + nl], z[7 + nl]],
            rear_toe: [rear_toe_fx, z[8 + nl]],
        })
    }
}
