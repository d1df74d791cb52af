//! The optimised gait as a reference the controller follows: each phase's independent
//! coordinates read from the record's samples and interpolated between them by cubic
//! Hermite pieces on the samples' positions and velocities. The gait's splines are cubic
//! between the samples (their knots, `T/2` included, are samples: SPEC §9), so the pieces
//! *are* the splines, accelerations included, to rounding. A reference point is completed to
//! a full state by the core's completion and its feed-forward torques are the core's inverse
//! dynamics of the phase (gait 2's double support with the optimum's rear-toe reaction
//! polynomial), exactly as the optimiser computed them at the samples.

// Index loops over state components mirror the equations (tableaux, Hermite sums).
#![allow(clippy::needless_range_loop)]

use nalgebra::DMatrix;

use crate::dynamics::{Biped, BipedData, State};
use crate::error::{Error, Result};
use crate::gait::{ds_coords, ss_coords, GaitKind, GaitRecord};
use crate::kinematics::leg::FlexionBranch;

/// A phase of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseKind {
    /// Double support: front heel (leg 1) and rear toe (leg 2) pivots.
    Ds,
    /// Single support on the flat foot of leg 1.
    Ss,
}

impl PhaseKind {
    /// `ds` or `ss` (the record's phase names).
    pub fn name(self) -> &'static str {
        match self {
            PhaseKind::Ds => "ds",
            PhaseKind::Ss => "ss",
        }
    }

    /// Number of independent coordinates (5 or 6).
    pub fn dof(self) -> usize {
        match self {
            PhaseKind::Ds => 5,
            PhaseKind::Ss => 6,
        }
    }
}

/// One phase of the reference: sample times (from the phase's start) and the
/// independent coordinates and their rates there.
#[derive(Debug, Clone)]
pub struct ReferencePhase {
    /// The phase.
    pub kind: PhaseKind,
    /// Its duration (s).
    pub duration: f64,
    times: Vec<f64>,
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
}

/// A reference point: the full state, the feed-forward torques, the joint variables and
/// their speeds (SPEC §5), and the independent coordinates with their rates.
#[derive(Debug, Clone)]
pub struct ReferencePoint {
    /// Full state (positions, velocities, accelerations).
    pub state: State,
    /// Independent coordinates `q`, `q̇`, `q̈` of the phase.
    pub q: [Vec<f64>; 3],
    /// Inverse-dynamics torques (SPEC §5 order).
    pub torques: [f64; 6],
    /// Joint variables.
    pub joints: [f64; 6],
    /// Joint speeds.
    pub joint_speeds: [f64; 6],
}

/// The optimised gait, phase by phase.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Which gait.
    pub gait: GaitKind,
    /// Gait 1: `[ss]`; gait 2: `[ds, ss]`.
    pub phases: Vec<ReferencePhase>,
    /// The optimum's step length (m).
    pub step_length: f64,
    /// The optimum's `C_W`.
    pub criterion: f64,
    /// Gait 2's rear-toe horizontal reaction `d0 + d1 t + d2 t²` in double support.
    pub rear_toe_fx: [f64; 3],
    /// Gait 2's rear knee branch in double support.
    pub rear_branch: FlexionBranch,
    /// `D_Gamma` (n×6), constant: joint variables are `D^T x`.
    pub actuation: DMatrix<f64>,
}

/// The independent coordinates of a phase from a full vector.
pub fn phase_coords(b: &Biped, kind: PhaseKind, x: &[f64]) -> Vec<f64> {
    match kind {
        PhaseKind::Ds => ds_coords(b, x).to_vec(),
        PhaseKind::Ss => ss_coords(b, x).to_vec(),
    }
}

/// The rear knee's branch of a flexion (its side of the flexion of maximum reach).
pub fn branch_of(b: &Biped, flexion: f64) -> FlexionBranch {
    if flexion >= b.leg().max_reach().0 {
        FlexionBranch::Flexed
    } else {
        FlexionBranch::Extended
    }
}

/// Cubic Hermite piece on `[0, h]` at `s = t / h`: value, first and second derivative.
fn hermite(s: f64, h: f64, q0: f64, v0: f64, q1: f64, v1: f64) -> [f64; 3] {
    let (s2, s3) = (s * s, s * s * s);
    let q = (2.0 * s3 - 3.0 * s2 + 1.0) * q0
        + (s3 - 2.0 * s2 + s) * h * v0
        + (-2.0 * s3 + 3.0 * s2) * q1
        + (s3 - s2) * h * v1;
    let d = ((6.0 * s2 - 6.0 * s) * q0
        + (3.0 * s2 - 4.0 * s + 1.0) * h * v0
        + (-6.0 * s2 + 6.0 * s) * q1
        + (3.0 * s2 - 2.0 * s) * h * v1)
        / h;
    let dd = ((12.0 * s - 6.0) * q0
        + (6.0 * s - 4.0) * h * v0
        + (-12.0 * s + 6.0) * q1
        + (6.0 * s - 2.0) * h * v1)
        / (h * h);
    [q, d, dd]
}

impl ReferencePhase {
    /// `q`, `q̇`, `q̈` at phase time `tau`; beyond the phase's end the end state is
    /// extrapolated with its end acceleration held (a late landing keeps moving, and the
    /// feed-forward torques stay continuous through the reference's end), before its start
    /// the start is held.
    pub fn eval(&self, tau: f64) -> [Vec<f64>; 3] {
        let m = self.kind.dof();
        let last = self.times.len() - 1;
        if tau >= self.times[last] {
            let end = self.piece(last - 1, 1.0);
            let dt = tau - self.times[last];
            let q = (0..m)
                .map(|i| end[0][i] + end[1][i] * dt + 0.5 * end[2][i] * dt * dt)
                .collect();
            let qd = (0..m).map(|i| end[1][i] + end[2][i] * dt).collect();
            return [q, qd, end[2].clone()];
        }
        let tau = tau.max(self.times[0]);
        let k = self.times.partition_point(|&t| t <= tau).clamp(1, last) - 1;
        self.piece(
            k,
            (tau - self.times[k]) / (self.times[k + 1] - self.times[k]),
        )
    }

    /// The Hermite piece between samples `k` and `k + 1` at `s` in `[0, 1]`.
    fn piece(&self, k: usize, s: f64) -> [Vec<f64>; 3] {
        let m = self.kind.dof();
        let h = self.times[k + 1] - self.times[k];
        let mut out = [vec![0.0; m], vec![0.0; m], vec![0.0; m]];
        for i in 0..m {
            let e = hermite(
                s,
                h,
                self.q[k][i],
                self.qd[k][i],
                self.q[k + 1][i],
                self.qd[k + 1][i],
            );
            for j in 0..3 {
                out[j][i] = e[j];
            }
        }
        out
    }
}

impl Reference {
    /// The reference of a gait record on its biped. Every sample is completed again and its
    /// state and torques compared with the record's: a record that does not fit the biped
    /// (another model, an edited file) is an `InvalidParameter` naming the worst deviation.
    pub fn new(b: &Biped, record: &GaitRecord) -> Result<Reference> {
        let gait = GaitKind::from_number(record.gait)?;
        record
            .check_against(b)
            .map_err(|m| Error::invalid("result", f64::NAN, m))?;
        let mut actuation = DMatrix::zeros(b.n(), 6);
        b.actuation_into(&mut actuation);
        let kinds: &[PhaseKind] = match gait {
            GaitKind::One => &[PhaseKind::Ss],
            GaitKind::Two => &[PhaseKind::Ds, PhaseKind::Ss],
        };
        let mut phases = Vec::new();
        let mut t0 = 0.0;
        for &kind in kinds {
            let samples: Vec<_> = record
                .samples
                .iter()
                .filter(|s| s.phase == kind.name())
                .collect();
            if samples.len() < 2 {
                return Err(Error::invalid(
                    "result",
                    samples.len() as f64,
                    format!("the record has fewer than two `{}` samples", kind.name()),
                ));
            }
            let times: Vec<f64> = samples.iter().map(|s| s.t - t0).collect();
            if times.windows(2).any(|w| w[1] <= w[0]) {
                return Err(Error::invalid(
                    "result",
                    f64::NAN,
                    format!("the `{}` samples' times are not increasing", kind.name()),
                ));
            }
            let duration = times[times.len() - 1];
            phases.push(ReferencePhase {
                kind,
                duration,
                q: samples
                    .iter()
                    .map(|s| phase_coords(b, kind, &s.x))
                    .collect(),
                qd: samples
                    .iter()
                    .map(|s| phase_coords(b, kind, &s.xd))
                    .collect(),
                times,
            });
            t0 += duration;
        }
        let (rear_toe_fx, rear_branch) = match gait {
            GaitKind::One => ([0.0; 3], FlexionBranch::Extended),
            GaitKind::Two => {
                let p = &record.params;
                if p.len() != crate::gait::gait2::PARAM_NAMES.len() {
                    return Err(Error::DimensionMismatch {
                        what: "result: gait-2 params".into(),
                        expected: crate::gait::gait2::PARAM_NAMES.len(),
                        got: p.len(),
                    });
                }
                let x0 = &record.samples[0].x;
                let l2 = b.layout().legs[1];
                (
                    [p[10], p[11], p[12]],
                    branch_of(b, x0[l2.thigh] - x0[l2.shin]),
                )
            }
        };
        let r = Reference {
            gait,
            phases,
            step_length: record.step_length,
            criterion: record.criterion,
            rear_toe_fx,
            rear_branch,
            actuation,
        };
        r.check_samples(b, record)?;
        Ok(r)
    }

    /// Completes every sample from its independent coordinates and compares the state and
    /// torques with the record's.
    fn check_samples(&self, b: &Biped, record: &GaitRecord) -> Result<()> {
        let mut data = b.data();
        let mut worst: (f64, String) = (0.0, String::new());
        let mut t0 = 0.0;
        for (pi, ph) in self.phases.iter().enumerate() {
            for s in record.samples.iter().filter(|s| s.phase == ph.kind.name()) {
                let q = phase_coords(b, ph.kind, &s.x);
                let qd = phase_coords(b, ph.kind, &s.xd);
                let qdd = phase_coords(b, ph.kind, &s.xdd);
                let st = self.complete(b, ph.kind, &q, &qd, &qdd)?;
                let tq = self.inverse_dynamics(b, pi, s.t - t0, &st, &mut data)?;
                let dx =
                    st.x.iter()
                        .zip(&s.x)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                let dtq = tq
                    .iter()
                    .zip(&s.torques)
                    .map(|(a, b)| (a - b).abs() / (1.0 + b.abs()))
                    .fold(0.0, f64::max);
                if dx.max(dtq) > worst.0 {
                    worst = (dx.max(dtq), format!("sample at t = {} s", s.t));
                }
            }
            t0 += ph.duration;
        }
        if worst.0 > 1e-6 {
            return Err(Error::invalid(
                "result",
                worst.0,
                format!(
                    "the record does not fit its model: its {} completes or its inverse \
                     dynamics differ by this much (a result of another model or an edited \
                     file)",
                    worst.1
                ),
            ));
        }
        Ok(())
    }

    /// The full state of a phase's independent coordinates (the core's completion: gait 2's
    /// double support with the optimum's step length and rear branch).
    pub fn complete(
        &self,
        b: &Biped,
        kind: PhaseKind,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> Result<State> {
        match kind {
            PhaseKind::Ss => b.complete_single_support(q, qd, qdd),
            PhaseKind::Ds => {
                b.complete_double_support(q, qd, qdd, self.step_length, self.rear_branch)
            }
        }
    }

    /// The phase's inverse-dynamics torques at a state (`tau`: time in phase `phase`, for
    /// gait 2's rear-toe reaction polynomial).
    pub fn inverse_dynamics(
        &self,
        b: &Biped,
        phase: usize,
        tau: f64,
        s: &State,
        data: &mut BipedData,
    ) -> Result<[f64; 6]> {
        Ok(match self.phases[phase].kind {
            PhaseKind::Ss => {
                b.inverse_dynamics_single_support(&s.x, &s.xd, &s.xdd, data)?
                    .torques
            }
            PhaseKind::Ds => {
                let [d0, d1, d2] = self.rear_toe_fx;
                let fx = d0 + d1 * tau + d2 * tau * tau;
                b.inverse_dynamics_double_support(&s.x, &s.xd, &s.xdd, fx, data)?
                    .torques
            }
        })
    }

    /// Joint variables `D^T v` of a state vector (positions or velocities).
    pub fn joints(&self, v: &[f64]) -> [f64; 6] {
        let mut out = [0.0; 6];
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..v.len()).map(|j| self.actuation[(j, i)] * v[j]).sum();
        }
        out
    }

    /// The reference point at time `tau` of phase `phase`.
    pub fn at(
        &self,
        b: &Biped,
        phase: usize,
        tau: f64,
        data: &mut BipedData,
    ) -> Result<ReferencePoint> {
        let ph = &self.phases[phase];
        let q = ph.eval(tau);
        let state = self.complete(b, ph.kind, &q[0], &q[1], &q[2])?;
        let torques = self.inverse_dynamics(b, phase, tau, &state, data)?;
        Ok(ReferencePoint {
            joints: self.joints(&state.x),
            joint_speeds: self.joints(&state.xd),
            state,
            q,
            torques,
        })
    }
}
