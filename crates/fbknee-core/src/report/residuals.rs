//! The residual check of a state (`fbknee dynamics`): how far a completed or given state
//! is from satisfying the knee loops and the active contacts (positions, velocities,
//! accelerations) and the global momentum balance (paper Eq. (24)), each as its largest
//! absolute residual.

use serde::Serialize;

use crate::dynamics::{Biped, Contact, State};

/// Largest absolute constraint residuals of the state (and of the global balance).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StateResiduals {
    /// Loop closure, positions (m).
    pub loop_position: f64,
    /// Loop closure, velocities.
    pub loop_velocity: f64,
    /// Loop closure, accelerations.
    pub loop_acceleration: f64,
    /// Contacts, positions (m, rad) against their ground targets.
    pub contact_position: f64,
    /// Contacts, velocities.
    pub contact_velocity: f64,
    /// Contacts, accelerations.
    pub contact_acceleration: f64,
    /// `|m a_CoM - sum r - m g|` (N), paper Eq. (24).
    pub momentum_balance: f64,
}

/// The largest absolute value (0 for none).
pub fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m: f64, x| m.max(x.abs()))
}

/// The residuals of the state `s` under the loops and `contacts`, whose constrained values
/// should equal `targets` (stacked in the contacts' order); `reaction` is the sum of the
/// contacts' forces.
pub fn state_residuals(
    biped: &Biped,
    s: &State,
    contacts: &[Contact],
    targets: &[f64],
    reaction: [f64; 2],
) -> StateResiduals {
    let nl = biped.n_loop();
    let (j, jd) = biped.constraint_jacobian(&s.x, &s.xd, contacts);
    let times = |v: &[f64], r: usize| -> f64 { (0..j.ncols()).map(|c| j[(r, c)] * v[c]).sum() };
    let vel: Vec<f64> = (0..j.nrows()).map(|r| times(&s.xd, r)).collect();
    let acc: Vec<f64> = (0..j.nrows()).map(|r| times(&s.xdd, r) + jd[r]).collect();
    let pos: Vec<f64> = contacts
        .iter()
        .flat_map(|&c| biped.contact_position(c, &s.x))
        .zip(targets)
        .map(|(p, t)| p - t)
        .collect();
    let m = biped.total_mass();
    let a = biped.com_acceleration(&s.x, &s.xd, &s.xdd);
    let g = biped.model().gravity;
    let balance = [m * a.x - reaction[0], m * a.y - reaction[1] + m * g];
    StateResiduals {
        loop_position: max_abs(biped.loop_residual(&s.x)),
        loop_velocity: max_abs(vel[..nl].iter().copied()),
        loop_acceleration: max_abs(acc[..nl].iter().copied()),
        contact_position: max_abs(pos),
        contact_velocity: max_abs(vel[nl..].iter().copied()),
        contact_acceleration: max_abs(acc[nl..].iter().copied()),
        momentum_balance: max_abs(balance),
    }
}
