//! `fbknee simulate`: the hybrid simulation of a result file's optimised gait under the
//! core's controller (feed-forward + PD or computed torque, motor saturation), with the
//! Poincaré analysis (`--stability`) and the push test (`--push`); prints the core's
//! numbers and writes them, with the trajectory, as JSON (`--out`, atomically).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use fbknee_core::model::write_atomic;
use fbknee_core::simulate::{simulate, Integrator, SimRequest, SimulationReport};

use super::animate::read_result;
use super::check_output_file;
use crate::output::{cell, write_summary, write_table};

/// Flags of `fbknee simulate`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The robot starts in the optimum's post-impact state; each step \
    starts right after the impact that ends the previous one, legs relabelled; a fall or a \
    slip ends the run and is reported with its time and cause (docs/SIMULATE.md). Exit code \
    0 when the simulation ran (fallen or not: the summary says), 2 for bad input.\n\n\
    Examples:\n  fbknee optimize --gait 1 --local --out g1.json\n  fbknee simulate --result \
    g1.json --steps 20 --stability --push\n  fbknee simulate --result g1.json --kp 0 --kd 0 \
    --steps 1 --out open_loop.json\n  fbknee simulate --result g1.json --computed-torque \
    --integrator adaptive"
)]
pub struct SimulateArgs {
    /// Result file: `fbknee optimize`'s, or `fbknee evaluate --out`'s (JSON).
    #[arg(long, value_name = "FILE")]
    pub result: PathBuf,

    /// Steps to walk.
    #[arg(long, value_name = "N", default_value_t = 20,
          value_parser = clap::value_parser!(u32).range(1..=fbknee_core::simulate::MAX_STEPS as i64))]
    pub steps: u32,

    /// Proportional gain (N m/rad; with --computed-torque 1/s²).
    #[arg(
        long,
        value_name = "KP",
        default_value_t = 200.0,
        allow_negative_numbers = true
    )]
    pub kp: f64,

    /// Derivative gain (N m s/rad; with --computed-torque 1/s).
    #[arg(
        long,
        value_name = "KD",
        default_value_t = 20.0,
        allow_negative_numbers = true
    )]
    pub kd: f64,

    /// Computed torque on the phase's independent coordinates instead of feed-forward + PD.
    #[arg(long)]
    pub computed_torque: bool,

    /// Without the motor template's saturation (SPEC §10).
    #[arg(long)]
    pub no_motor_limits: bool,

    /// Integrator: `rk4` (fixed step --dt) or `adaptive` (Dormand-Prince 5(4), --tol).
    #[arg(long, value_name = "KIND", default_value = "rk4",
          value_parser = ["rk4", "adaptive"])]
    pub integrator: String,

    /// RK4's step, or the adaptive integrator's largest step (s) [default: 2.5e-4 for rk4,
    /// 5e-3 for adaptive].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub dt: Option<f64>,

    /// The adaptive integrator's tolerance [default: 1e-8].
    #[arg(long, value_name = "TOL", allow_negative_numbers = true)]
    pub tol: Option<f64>,

    /// Also the Poincaré map's fixed point and Floquet multipliers.
    #[arg(long)]
    pub stability: bool,

    /// Also the push test (largest hip impulse at mid single support survived for 10 steps).
    #[arg(long)]
    pub push: bool,

    /// Write the report and trajectory as JSON (atomically).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

impl SimulateArgs {
    /// The request these flags make (validated by the core).
    fn request(&self) -> fbknee_core::Result<SimRequest> {
        let mut r = SimRequest {
            steps: self.steps as usize,
            stability: self.stability,
            push: self.push,
            ..SimRequest::default()
        };
        let c = &mut r.settings.controller;
        c.kp = self.kp;
        c.kd = self.kd;
        c.computed_torque = self.computed_torque;
        c.motor_limits = !self.no_motor_limits;
        r.settings.integrator = Integrator::from_name(&self.integrator, self.dt, self.tol)?;
        Ok(r)
    }

    /// Runs the simulation and prints its summary.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        if let Some(path) = &self.out {
            check_output_file("--out", path)?;
        }
        let result = read_result(&self.result)?;
        let request = self.request()?;
        let start = std::time::Instant::now();
        let report = simulate(&result, &request)
            .with_context(|| format!("cannot simulate {}", self.result.display()))?;
        let elapsed = start.elapsed().as_secs_f64();
        print_summary(out, &report, elapsed)?;
        if let Some(path) = &self.out {
            let text = serde_json::to_string(&report)?;
            write_atomic(path, text.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
            writeln!(out, "written to {}", path.display())?;
        }
        Ok(())
    }
}

/// The summary and the per-step table.
fn print_summary(out: &mut dyn Write, r: &SimulationReport, elapsed: f64) -> anyhow::Result<()> {
    let q = &r.request;
    let c = &q.settings.controller;
    let integ = match q.settings.integrator {
        Integrator::Rk4 { dt } => format!("rk4, dt {dt:e} s"),
        Integrator::Adaptive { tol, dt_max, .. } => {
            format!("adaptive (Dormand-Prince 5(4)), tol {tol:e}, dt_max {dt_max:e} s")
        }
    };
    let mut lines = vec![
        (
            "gait".to_string(),
            format!("{} ({} knee), {:.3} km/h", r.gait, r.knee, r.speed_kmh),
        ),
        (
            "controller".into(),
            format!(
                "{}, Kp {} , Kd {}, motor limits {}",
                if c.computed_torque {
                    "computed torque"
                } else {
                    "feed-forward + PD"
                },
                c.kp,
                c.kd,
                if c.motor_limits { "on" } else { "off" }
            ),
        ),
        (
            "integrator".into(),
            format!("{integ} ({} accepted steps)", r.integrator_steps),
        ),
        (
            "steps walked".into(),
            format!("{} of {}", r.steps_walked, q.steps),
        ),
        (
            "fall".into(),
            match &r.fall {
                None => "none".into(),
                Some(f) => format!(
                    "step {} at t = {:.4} s ({}): {}",
                    f.step + 1,
                    f.time,
                    f.phase,
                    f.cause
                ),
            },
        ),
        (
            "tracking error".into(),
            format!(
                "RMS {:.3e} rad, max {:.3e} rad",
                r.tracking_rms, r.tracking_max
            ),
        ),
        (
            "C_W".into(),
            format!(
                "{:.4} measured (mean of the steps) vs {:.4} at the optimum",
                r.criterion_measured, r.criterion_optimum
            ),
        ),
        (
            "energy".into(),
            format!(
                "largest step balance error {:.3e} J; constraint drift before projection {:.3e}",
                r.max_energy_balance_error, r.max_drift
            ),
        ),
    ];
    if let Some(s) = &r.stability {
        let mods: Vec<String> = s.moduli.iter().map(|m| format!("{m:.4}")).collect();
        lines.push((
            "Floquet multipliers".into(),
            format!("|lambda| = {}", mods.join(", ")),
        ));
        lines.push((
            "stability".into(),
            format!(
                "{} (spectral radius {:.4}; {} trivial; fixed point {:.2e} from the optimum's, \
                 residual {:.2e} after {} Newton steps)",
                if s.stable { "stable" } else { "unstable" },
                s.spectral_radius,
                s.trivial,
                s.distance_from_optimum,
                s.residual,
                s.newton_iterations
            ),
        ));
    }
    if let Some(p) = &r.push {
        let show = |v: f64| {
            if v >= p.cap {
                format!(">= {} N s", p.cap)
            } else {
                format!("{v:.2} N s")
            }
        };
        lines.push((
            "push survived".into(),
            format!(
                "forward {}, backward {} (hip force over {} s at mid single support, then {} steps)",
                show(p.forward),
                show(p.backward),
                p.duration,
                p.steps_after
            ),
        ));
    }
    lines.push(("time".into(), format!("{elapsed:.2} s")));
    write_summary(out, &lines)?;
    writeln!(out)?;
    let rows: Vec<Vec<String>> = r
        .steps
        .iter()
        .map(|s| {
            vec![
                (s.index + 1).to_string(),
                cell(Some(s.duration), 4),
                cell(Some(s.length), 4),
                cell(Some(s.criterion), 3),
                cell(Some(s.energy_start), 3),
                cell(Some(s.actuator_work), 3),
                cell(Some(s.impact_loss), 3),
                format!("{:.1e}", s.energy_balance_error),
                format!("{:.1e}", s.tracking_max),
            ]
        })
        .collect();
    write_table(
        out,
        &[
            "step",
            "T[s]",
            "d[m]",
            "C_W",
            "E[J]",
            "work[J]",
            "impact[J]",
            "balance[J]",
            "err max",
        ],
        &rows,
    )?;
    Ok(())
}
