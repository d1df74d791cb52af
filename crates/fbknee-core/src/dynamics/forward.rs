//! Constrained forward dynamics for any contact set (SPEC §7), for simulation and tests:
//! `[[A, -J^T], [J, 0]] [ẍ; λ] = [D_Gamma Gamma - h; -J̇ ẋ]`, `J` stacking the loop rows
//! and the contacts' rows.

use nalgebra::{DMatrix, DVector};

use super::biped::{Biped, BipedData, Contact};
use crate::error::{check_finite, check_len, Error, Result};
use crate::scalar::Real;

/// Result of [`Biped::forward_dynamics`].
#[derive(Debug, Clone, PartialEq)]
pub struct ForwardDynamics {
    /// Accelerations `ẍ`.
    pub xdd: Vec<f64>,
    /// Multipliers: loop forces first, then each contact's reaction in order.
    pub multipliers: Vec<f64>,
}

impl Biped {
    /// Accelerations and constraint forces under `torques` with `contacts` active.
    pub fn forward_dynamics(
        &self,
        x: &[f64],
        xd: &[f64],
        torques: &[f64],
        contacts: &[Contact],
        data: &mut BipedData,
    ) -> Result<ForwardDynamics> {
        check_len("torques", torques, 6)?;
        check_finite("torques", torques)?;
        let (k, jd) = self.kkt_matrix(x, xd, contacts, data)?;
        let n = self.n();
        let m = jd.len();
        let mut rhs = DVector::zeros(n + m);
        let tau = &data.actuation * DVector::from_column_slice(torques) - &data.bias;
        rhs.rows_mut(0, n).copy_from(&tau);
        rhs.rows_mut(n, m).copy_from(&(-jd));
        let sol = k.lu().solve(&rhs).ok_or_else(|| Error::Singular {
            what: "forward-dynamics KKT matrix (redundant constraints)".into(),
        })?;
        Ok(ForwardDynamics {
            xdd: sol.rows(0, n).iter().copied().collect(),
            multipliers: sol.rows(n, m).iter().copied().collect(),
        })
    }
}

impl<T: Real> Biped<T> {
    /// The constrained system's KKT matrix `[A -J^T; J 0]` at `(x, ẋ)` (`J` the loops' and
    /// `contacts`' rows; `data` filled at `(x, ẋ)`) and `J̇ ẋ`, shared by the forward
    /// dynamics and the impacts (whose matrix does not depend on `ẋ`).
    pub(crate) fn kkt_matrix(
        &self,
        x: &[T],
        xd: &[T],
        contacts: &[Contact],
        data: &mut BipedData<T>,
    ) -> Result<(DMatrix<T>, DVector<T>)> {
        self.compute(x, xd, data)?;
        let n = self.n();
        let (j, jd) = self.constraint_jacobian(x, xd, contacts);
        let m = j.nrows();
        let mut k = DMatrix::zeros(n + m, n + m);
        k.view_mut((0, 0), (n, n)).copy_from(&data.mass_matrix);
        k.view_mut((0, n), (n, m)).copy_from(&(-j.transpose()));
        k.view_mut((n, 0), (m, n)).copy_from(&j);
        Ok((k, jd))
    }
}
