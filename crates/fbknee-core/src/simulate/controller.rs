//! The controller that follows the optimised gait: the reference's inverse-dynamics torques
//! as feed-forward plus joint-space PD on the six actuated joint variables (SPEC §5), or
//! computed torque on the phase's independent coordinates; then the motor template of
//! SPEC §10, `|Gamma_i| <= Gamma_max - k_w |omega_i|`, as saturation.

// Index loops over state components mirror the equations (tableaux, Hermite sums).
#![allow(clippy::needless_range_loop)]

use serde::Serialize;

use super::reference::{PhaseKind, Reference, ReferencePoint};
use crate::dynamics::{Biped, BipedData, Contact, State};
use crate::error::{Error, Result};

/// Controller settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControllerSettings {
    /// Proportional gain: N m/rad on the joint variables (PD), or 1/s² on the independent
    /// coordinates' error dynamics (computed torque). Default 200.
    pub kp: f64,
    /// Derivative gain: N m s/rad (PD) or 1/s (computed torque). Default 20.
    pub kd: f64,
    /// Computed torque instead of feed-forward + PD. Default false.
    pub computed_torque: bool,
    /// Saturate at the motor template (SPEC §10). Default true.
    pub motor_limits: bool,
    /// Add the reference's torques (PD mode; off with zero gains: a passive robot).
    /// Default true.
    pub feed_forward: bool,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        ControllerSettings {
            kp: 200.0,
            kd: 20.0,
            computed_torque: false,
            motor_limits: true,
            feed_forward: true,
        }
    }
}

impl ControllerSettings {
    /// Checks the gains: finite, non-negative, at most 1e6.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("kp", self.kp), ("kd", self.kd)] {
            if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
                return Err(Error::invalid(
                    name,
                    v,
                    "a gain must be finite, non-negative and at most 1e6",
                ));
            }
        }
        Ok(())
    }
}

/// The contacts of a phase in its own frame (the completion's and the inverse dynamics').
pub fn phase_contacts(kind: PhaseKind) -> &'static [Contact] {
    match kind {
        PhaseKind::Ss => &[Contact::Flat(0)],
        PhaseKind::Ds => &[Contact::Heel(0), Contact::Toe(1)],
    }
}

/// The dependent coordinates of a phase (completed from the independent ones).
fn dependent(b: &Biped, kind: PhaseKind) -> Vec<usize> {
    let lay = b.layout();
    let [l1, l2] = lay.legs;
    let mut dep = match kind {
        PhaseKind::Ss => vec![l1.foot, lay.hip_x, lay.hip_y],
        PhaseKind::Ds => vec![l2.shin, l2.thigh, lay.hip_x, lay.hip_y],
    };
    for l in [l1, l2] {
        if let Some(bars) = l.bars {
            dep.extend_from_slice(&bars);
        }
    }
    dep
}

/// The controller's output at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Torques applied (after saturation).
    pub torques: [f64; 6],
    /// Joint-variable tracking errors `reference - actual` (rad).
    pub errors: [f64; 6],
    /// Joint speeds of the actual state.
    pub speeds: [f64; 6],
}

/// The torques at state `(x, ẋ)` in phase `phase` at phase time `tau`, against the
/// reference point `r` there.
#[allow(clippy::too_many_arguments)]
pub fn command(
    settings: &ControllerSettings,
    b: &Biped,
    reference: &Reference,
    phase: usize,
    tau: f64,
    r: &ReferencePoint,
    x: &[f64],
    xd: &[f64],
    data: &mut BipedData,
) -> Result<Command> {
    let joints = reference.joints(x);
    let speeds = reference.joints(xd);
    let mut errors = [0.0; 6];
    for i in 0..6 {
        errors[i] = r.joints[i] - joints[i];
    }
    let mut torques = if settings.computed_torque {
        let kind = reference.phases[phase].kind;
        let q = super::reference::phase_coords(b, kind, x);
        let qd = super::reference::phase_coords(b, kind, xd);
        let mut xdd = vec![0.0; b.n()];
        let idx = independent(b, kind);
        for (k, &i) in idx.iter().enumerate() {
            xdd[i] =
                r.q[2][k] + settings.kp * (r.q[0][k] - q[k]) + settings.kd * (r.q[1][k] - qd[k]);
        }
        let mut xd_full = xd.to_vec();
        b.complete_rates(
            x,
            phase_contacts(kind),
            &dependent(b, kind),
            &mut xd_full,
            &mut xdd,
        )?;
        let s = State {
            x: x.to_vec(),
            xd: xd_full,
            xdd,
        };
        reference.inverse_dynamics(b, phase, tau, &s, data)?
    } else {
        let mut t = if settings.feed_forward {
            r.torques
        } else {
            [0.0; 6]
        };
        for i in 0..6 {
            t[i] += settings.kp * errors[i] + settings.kd * (r.joint_speeds[i] - speeds[i]);
        }
        t
    };
    if settings.motor_limits {
        let tq = &b.model().run.torque;
        for i in 0..6 {
            let lim = (tq.gamma_max - tq.k_w * speeds[i].abs()).max(0.0);
            torques[i] = torques[i].clamp(-lim, lim);
        }
    }
    Ok(Command {
        torques,
        errors,
        speeds,
    })
}

/// Indices of a phase's independent coordinates in the full vector (the order of
/// [`super::reference::phase_coords`]).
pub fn independent(b: &Biped, kind: PhaseKind) -> Vec<usize> {
    let lay = b.layout();
    let [l1, l2] = lay.legs;
    match kind {
        PhaseKind::Ss => vec![l2.foot, l1.shin, l1.thigh, l2.thigh, l2.shin, lay.trunk],
        PhaseKind::Ds => vec![l1.foot, l2.foot, l1.shin, l1.thigh, lay.trunk],
    }
}
