//! Hybrid simulation of an optimised gait (docs/SIMULATE.md): the constrained forward
//! dynamics of each phase under a controller that follows the optimum, the impact maps at
//! touchdown, the unilateral conditions watched (a fall or a slip is typed data with its
//! time and cause), the step-to-step Poincaré map's fixed point and Floquet multipliers, and
//! the push test.
//!
//! - [`integrator`]: RK4 and Dormand-Prince 5(4) steps;
//! - [`reference`]: the optimum's phases as the controller's reference (feed-forward torques
//!   from the core's inverse dynamics);
//! - [`controller`]: feed-forward + PD or computed torque, motor saturation (SPEC §10);
//! - [`hybrid`]: phases, projection, events, impacts, steps;
//! - [`stability`]: Poincaré map, fixed point, multipliers, push test.
//!
//! [`simulate`] is the one entry of both front ends: it checks the request, runs the steps
//! and, when asked, the stability analysis and the push test, and returns every number the
//! front ends print.

pub mod controller;
pub mod hybrid;
pub mod integrator;
pub mod reference;
pub mod stability;

use serde::Serialize;

pub use controller::ControllerSettings;
pub use hybrid::{
    Fall, FallCause, Flow, Push, Run, SimSettings, Simulator, StepReport, Trajectory,
};
pub use integrator::Integrator;
pub use stability::{PushTest, Stability};

use crate::dynamics::Biped;
use crate::error::{Error, Result};
use crate::report::record::GaitResult;

/// Most steps one request simulates.
pub const MAX_STEPS: usize = 10_000;

/// Steps walked after the push in the push test.
pub const PUSH_STEPS_AFTER: usize = 10;

/// The push test's resolution (N s).
pub const PUSH_RESOLUTION: f64 = 0.1;

/// What to simulate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimRequest {
    /// Steps to walk (1 to [`MAX_STEPS`]). Default 20.
    pub steps: usize,
    /// Settings.
    pub settings: SimSettings,
    /// Also the Poincaré analysis. Default false.
    pub stability: bool,
    /// Also the push test. Default false.
    pub push: bool,
}

impl Default for SimRequest {
    fn default() -> Self {
        SimRequest {
            steps: 20,
            settings: SimSettings::default(),
            stability: false,
            push: false,
        }
    }
}

/// Everything a simulation reports (the front ends print it and write it as JSON).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulationReport {
    /// 1 or 2.
    pub gait: u8,
    /// Knee kind.
    pub knee: String,
    /// Speed (km/h) of the optimum.
    pub speed_kmh: f64,
    /// The request.
    pub request: SimRequest,
    /// Steps walked.
    pub steps_walked: usize,
    /// The fall, if the robot fell.
    pub fall: Option<Fall>,
    /// Per-step numbers.
    pub steps: Vec<StepReport>,
    /// RMS joint tracking error over the walked steps (rad).
    pub tracking_rms: f64,
    /// Largest joint tracking error (rad).
    pub tracking_max: f64,
    /// Mean `C_W` of the walked steps.
    pub criterion_measured: f64,
    /// The optimum's `C_W`.
    pub criterion_optimum: f64,
    /// Largest constraint drift found before a projection.
    pub max_drift: f64,
    /// Largest `|energy_balance_error|` of a step (J).
    pub max_energy_balance_error: f64,
    /// Accepted integrator steps.
    pub integrator_steps: usize,
    /// The Poincaré analysis, if asked.
    pub stability: Option<Stability>,
    /// The push test, if asked.
    pub push: Option<PushTest>,
    /// The trajectory.
    pub trajectory: Trajectory,
}

/// Simulates a result file's gait (its own model) as `request` asks.
pub fn simulate(result: &GaitResult, request: &SimRequest) -> Result<SimulationReport> {
    if request.steps == 0 || request.steps > MAX_STEPS {
        return Err(Error::invalid(
            "steps",
            request.steps as f64,
            format!("must lie in 1..={MAX_STEPS}"),
        ));
    }
    let biped = Biped::new(&result.model)?;
    let sim = Simulator::new(biped, &result.record, request.settings)?;
    let run = sim.run(request.steps, None)?;
    let n = run.steps.len();
    let total_time: f64 = run.steps.iter().map(|s| s.duration).sum();
    let err2: f64 = run
        .steps
        .iter()
        .map(|s| s.tracking_rms * s.tracking_rms * s.duration)
        .sum();
    let stability = if request.stability {
        Some(sim.stability()?)
    } else {
        None
    };
    let push = if request.push {
        Some(sim.push_test(PUSH_STEPS_AFTER, PUSH_RESOLUTION)?)
    } else {
        None
    };
    Ok(SimulationReport {
        gait: result.gait,
        knee: result.knee.clone(),
        speed_kmh: result.speed_kmh,
        request: *request,
        steps_walked: n,
        fall: run.fall.clone(),
        tracking_rms: if total_time > 0.0 {
            (err2 / total_time).sqrt()
        } else {
            0.0
        },
        tracking_max: run.steps.iter().map(|s| s.tracking_max).fold(0.0, f64::max),
        criterion_measured: if n > 0 {
            run.steps.iter().map(|s| s.criterion).sum::<f64>() / n as f64
        } else {
            f64::NAN
        },
        criterion_optimum: result.record.criterion,
        max_drift: run.steps.iter().map(|s| s.max_drift).fold(0.0, f64::max),
        max_energy_balance_error: run
            .steps
            .iter()
            .map(|s| s.energy_balance_error.abs())
            .fold(0.0, f64::max),
        integrator_steps: run.integrator_steps,
        stability,
        push,
        steps: run.steps,
        trajectory: run.trajectory,
    })
}
