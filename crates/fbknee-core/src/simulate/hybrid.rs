//! The hybrid simulation: each phase's constrained forward dynamics under the controller,
//! integrated by RK4 or Dormand-Prince with a projection onto the constraints after every
//! accepted step; event functions checked at every step's end and their roots located by
//! re-stepping (Illinois); the impact maps at touchdown; the phase sequence of each gait.
//!
//! **Drift.** Positions are projected onto the loop and contact constraints by Gauss-Newton
//! (`x -= J^T (J J^T)^-1 phi`, until `|phi| < 1e-13`) and velocities onto their tangent
//! space (`ẋ -= J^T (J J^T)^-1 J ẋ`) after each accepted step. We project rather than use
//! Baumgarte's feedback: Baumgarte changes the equations of motion off the manifold and
//! needs gains tuned to the step, while the projection leaves the dynamics on the manifold
//! untouched (so the energy check measures the integrator alone) and keeps the state on the
//! manifold to rounding, which the Poincaré map's chart needs.
//!
//! **Sections.** A step starts right after the impact that ends the previous one, legs
//! relabelled (SPEC §4). Its state is charted by the phase's independent coordinates and
//! completed by the core's completion (gait 1: single support, stance ankle at `(0, H_p)`;
//! gait 2: double support with the front heel at `(-l_p, 0)` and the simulated step
//! length), so each step starts in the frame the optimiser used. A gait-1 foot lands flat
//! when the point of its sole below the ankle reaches the ground; the small angle it has
//! then (reported per step) is dropped by the chart: the foot settles flat.
//!
//! **Landing.** The point whose touchdown ends a phase (gait 1: the swing sole point; gait
//! 2: the front toe in double support, the swing heel in single support) lands when its
//! height crosses zero downwards, or when it comes to rest within `rest_landing_height` of
//! the ground (an optimum that lands at rest touches the ground tangentially). In single
//! support it is armed only after `landing_window` of the reference phase: the optima graze
//! the ground mid-swing (SPEC's clearance is 0 m), and until then the swing foot may dip
//! `graze_depth` below it without contact; deeper is a scuff (a fall).

// Index loops over state components mirror the equations (tableaux, Hermite sums).
#![allow(clippy::needless_range_loop)]

use nalgebra::DVector;
use serde::Serialize;

use super::controller::{self, ControllerSettings};
use super::integrator::{next_step, Integrator, Rhs, Stepper};
use super::reference::{branch_of, PhaseKind, Reference};
use crate::dynamics::{Biped, BipedData, Contact};
use crate::error::{Error, Result};
use crate::gait::{relabel, GaitKind, FEASIBILITY_TOLERANCE};
use crate::impact::Impact;

/// The simulation's settings (every field documented with its default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimSettings {
    /// The controller. Default: PD, `Kp = 200`, `Kd = 20`, motor limits on.
    pub controller: ControllerSettings,
    /// The integrator. Default: RK4 at `Integrator::RK4_DEFAULT_DT`.
    pub integrator: Integrator,
    /// Fraction of the reference single support after which the swing foot's landing is
    /// armed. Default 0.9.
    pub landing_window: f64,
    /// Depth (m) the swing foot may dip below the ground before its landing is armed
    /// (grazing), and a double support's rear heel at any time. Default 3e-3.
    pub graze_depth: f64,
    /// A landing point that comes to rest within this height (m) of the ground lands.
    /// Default 1e-4.
    pub rest_landing_height: f64,
    /// Project onto the constraints after each step. Default true.
    pub projection: bool,
    /// Trajectory samples at least this far apart (s; 0: every step). Default 5e-3.
    pub record_dt: f64,
    /// A push is a constant horizontal hip force over this long (s), centred at mid single
    /// support. Default 0.05.
    pub push_duration: f64,
    /// A phase lasting longer than this many times its reference (plus 0.2 s) never
    /// lands: a fall. Default 2.
    pub max_phase_factor: f64,
    /// Tolerance of the unilateral conditions, on the optimiser's scaled rows (forces by
    /// the robot's weight, impulses by its mass times 1 m/s, CoP rows also by the foot's
    /// length). Default 1e-3: the optima ride the friction cone and the CoP limits at their
    /// samples and exceed them between samples by up to a few 1e-4 (their finer-grid
    /// violation), which this tolerance admits.
    pub force_tolerance: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            controller: ControllerSettings::default(),
            integrator: Integrator::rk4(),
            landing_window: 0.9,
            graze_depth: 3e-3,
            rest_landing_height: 1e-4,
            projection: true,
            record_dt: 5e-3,
            push_duration: 0.05,
            max_phase_factor: 2.0,
            force_tolerance: 1e-3,
        }
    }
}

impl SimSettings {
    /// Checks every field (typed errors naming it).
    pub fn validate(&self) -> Result<()> {
        self.controller.validate()?;
        self.integrator.validate()?;
        let check = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(Error::invalid(name, v, format!("must lie in [{lo}, {hi}]")))
            }
        };
        check("landing_window", self.landing_window, 0.0, 1.0)?;
        check("graze_depth", self.graze_depth, 0.0, 0.1)?;
        check("rest_landing_height", self.rest_landing_height, 0.0, 0.01)?;
        check("record_dt", self.record_dt, 0.0, 1.0)?;
        check("push_duration", self.push_duration, 1e-4, 0.2)?;
        check("max_phase_factor", self.max_phase_factor, 1.0, 10.0)?;
        check("force_tolerance", self.force_tolerance, 0.0, 1.0)
    }
}

/// Why a simulation ended before its steps (typed; serialised with its kind).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FallCause {
    /// A contact's normal force would turn negative: the foot lifts off.
    LiftOff {
        /// `flat1`, `heel1`, `toe2`, ... (legs as labelled in the step).
        contact: String,
    },
    /// A contact force leaves the friction cone: the foot slips.
    Slip {
        /// The contact.
        contact: String,
    },
    /// The flat stance foot's centre of pressure leaves the sole: it tips over an edge.
    CopOutside {
        /// The contact.
        contact: String,
        /// `toe` or `heel`.
        edge: String,
    },
    /// A foot point went deeper than `graze_depth` below the ground where it may not
    /// touch it (the swing foot before its landing window, a double support's rear heel).
    Scuff {
        /// `heel2`, `toe2`, ...
        point: String,
    },
    /// The phase's landing point did not land within its time limit.
    NoTouchdown {
        /// The point.
        point: String,
    },
    /// An impact's impulses or take-off violate SPEC §8's validity (with
    /// `FEASIBILITY_TOLERANCE`).
    ImpactInvalid {
        /// `flat`, `toe` or `heel`.
        impact: String,
        /// Which check failed.
        check: String,
    },
    /// The dynamics could not be solved (a singular configuration, a leg out of reach).
    Dynamics {
        /// The core's message.
        message: String,
    },
}

impl std::fmt::Display for FallCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FallCause::LiftOff { contact } => write!(f, "{contact} lifts off (normal force < 0)"),
            FallCause::Slip { contact } => write!(f, "{contact} slips (friction cone)"),
            FallCause::CopOutside { contact, edge } => {
                write!(f, "{contact} tips over its {edge} (CoP outside the foot)")
            }
            FallCause::Scuff { point } => write!(f, "{point} strikes the ground (scuff)"),
            FallCause::NoTouchdown { point } => write!(f, "{point} never lands"),
            FallCause::ImpactInvalid { impact, check } => {
                write!(f, "{impact} impact invalid: {check}")
            }
            FallCause::Dynamics { message } => write!(f, "dynamics failed: {message}"),
        }
    }
}

/// A fall: when, in which step and phase, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fall {
    /// Simulated time (s).
    pub time: f64,
    /// Step index (0-based).
    pub step: usize,
    /// `ds`, `ss` or the impact's name.
    pub phase: String,
    /// The cause.
    pub cause: FallCause,
}

/// One walked step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepReport {
    /// Step index.
    pub index: usize,
    /// Start time (s).
    pub t_start: f64,
    /// Duration (s).
    pub duration: f64,
    /// Double-support duration (s; 0 for gait 1).
    pub duration_ds: f64,
    /// Step length (m), successive stance ankles.
    pub length: f64,
    /// `C_W` of the step, `(1/d) int sum Gamma² dt`.
    pub criterion: f64,
    /// Mechanical energy (kinetic + potential, J) at the step's start.
    pub energy_start: f64,
    /// Energy just after the step's last impact (J).
    pub energy_end: f64,
    /// Actuator work `int Gamma . omega dt` (J).
    pub actuator_work: f64,
    /// Work of the push force (J).
    pub push_work: f64,
    /// Kinetic energy lost in the step's impacts (J).
    pub impact_loss: f64,
    /// `energy_end - energy_start - actuator_work - push_work + impact_loss` (J): zero up
    /// to the integration error.
    pub energy_balance_error: f64,
    /// Gait 1: the landing foot's angle when its sole point touched (rad), dropped at the
    /// section.
    pub landing_foot_angle: f64,
    /// RMS joint tracking error over the step (rad).
    pub tracking_rms: f64,
    /// Largest joint tracking error (rad).
    pub tracking_max: f64,
    /// Largest constraint residual found after a step before its projection (drift).
    pub max_drift: f64,
}

/// The recorded trajectory (every `record_dt`, phase starts and events); positions in the
/// step's frame, `offset` the distance walked before that step.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Trajectory {
    /// Time (s).
    pub t: Vec<f64>,
    /// Step index.
    pub step: Vec<usize>,
    /// `ds` or `ss`.
    pub phase: Vec<&'static str>,
    /// Distance walked before the step (m).
    pub offset: Vec<f64>,
    /// Positions (SPEC order).
    pub x: Vec<Vec<f64>>,
    /// Velocities.
    pub xd: Vec<Vec<f64>>,
    /// Torques applied.
    pub torques: Vec<[f64; 6]>,
    /// Joint tracking errors (rad).
    pub errors: Vec<[f64; 6]>,
}

impl Trajectory {
    /// Appends a sample: `y` holds positions then velocities (`n` each).
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        t: f64,
        step: usize,
        phase: &'static str,
        offset: f64,
        y: &[f64],
        n: usize,
        e: &Eval,
    ) {
        self.t.push(t);
        self.step.push(step);
        self.phase.push(phase);
        self.offset.push(offset);
        self.x.push(y[..n].to_vec());
        self.xd.push(y[n..2 * n].to_vec());
        self.torques.push(e.torques);
        self.errors.push(e.errors);
    }
}

/// The outcome of [`Simulator::run`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Run {
    /// The walked steps.
    pub steps: Vec<StepReport>,
    /// The fall, if one ended the run.
    pub fall: Option<Fall>,
    /// The recorded trajectory.
    pub trajectory: Trajectory,
    /// Integrator steps taken (accepted).
    pub integrator_steps: usize,
    /// Section states at each step's start (the Poincaré chart, see [`Simulator::section`]).
    pub sections: Vec<Vec<f64>>,
}

impl Run {
    /// Steps walked.
    pub fn steps_walked(&self) -> usize {
        self.steps.len()
    }
}

/// The outcome of [`Simulator::flow`].
#[derive(Debug, Clone, PartialEq)]
pub struct Flow {
    /// Final positions.
    pub x: Vec<f64>,
    /// Final velocities.
    pub xd: Vec<f64>,
    /// Largest `|E(t) - E(0)| / E(0)` (kinetic + potential).
    pub max_energy_change: f64,
    /// Largest constraint residual before a projection.
    pub max_drift: f64,
    /// Constraint residual at the end.
    pub constraint_residual: f64,
}

/// A push: a horizontal hip impulse (N s) in a step, spread over `push_duration`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Push {
    /// Step index.
    pub step: usize,
    /// Impulse (N s, +x forward).
    pub impulse: f64,
}

/// The simulator of one optimised gait: its biped, reference and settings.
#[derive(Debug, Clone)]
pub struct Simulator {
    pub(crate) biped: Biped,
    pub(crate) reference: Reference,
    pub(crate) settings: SimSettings,
}

/// A point of a foot.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Point {
    Heel(usize),
    Toe(usize),
    Sole(usize),
}

impl Point {
    fn name(self) -> String {
        match self {
            Point::Heel(l) => format!("heel{}", l + 1),
            Point::Toe(l) => format!("toe{}", l + 1),
            Point::Sole(l) => format!("sole{}", l + 1),
        }
    }
}

fn contact_name(c: Contact) -> String {
    match c {
        Contact::Flat(l) => format!("flat{}", l + 1),
        Contact::Heel(l) => format!("heel{}", l + 1),
        Contact::Toe(l) => format!("toe{}", l + 1),
    }
}

/// One phase being integrated.
struct Phase {
    /// Index into the reference's phases.
    index: usize,
    kind: PhaseKind,
    contacts: Vec<Contact>,
    /// Contact positions held (stacked, as `Biped::contact_position`).
    anchors: Vec<f64>,
    /// Global time of the phase's start.
    t0: f64,
    /// The landing point and its arming time (phase time).
    landing: Point,
    armed_after: f64,
    /// Points that must stay above `-graze_depth`.
    graze: Vec<Point>,
    /// Push force window (global times) and force.
    push: Option<(f64, f64, f64)>,
    /// Time limit (phase time).
    limit: f64,
}

/// What an event does.
#[derive(Debug, Clone, PartialEq)]
enum EventKind {
    Land,
    /// Landing at rest: guarded by the point's height.
    LandAtRest,
    Fail(FallCause),
}

struct Eval {
    torques: [f64; 6],
    errors: [f64; 6],
    multipliers: Vec<f64>,
}

struct PhaseRhs<'a> {
    sim: &'a Simulator,
    phase: &'a Phase,
    data: BipedData,
}

impl PhaseRhs<'_> {
    fn force(&self, t: f64) -> f64 {
        match self.phase.push {
            Some((a, b, f)) if t >= a && t < b => f,
            _ => 0.0,
        }
    }

    /// Controller and forward dynamics at `(t, x, ẋ)`: `(ẍ, evaluation)`.
    fn point(&mut self, t: f64, x: &[f64], xd: &[f64]) -> Result<(Vec<f64>, Eval)> {
        let s = self.sim;
        let b = &s.biped;
        let tau = t - self.phase.t0;
        let r = s.reference.at(b, self.phase.index, tau, &mut self.data)?;
        let cmd = controller::command(
            &s.settings.controller,
            b,
            &s.reference,
            self.phase.index,
            tau,
            &r,
            x,
            xd,
            &mut self.data,
        )?;
        let f = self.force(t);
        let (xdd, multipliers) = if f == 0.0 {
            let fd =
                b.forward_dynamics(x, xd, &cmd.torques, &self.phase.contacts, &mut self.data)?;
            (fd.xdd, fd.multipliers)
        } else {
            forward_with_hip_force(
                b,
                x,
                xd,
                &cmd.torques,
                f,
                &self.phase.contacts,
                &mut self.data,
            )?
        };
        Ok((
            xdd,
            Eval {
                torques: cmd.torques,
                errors: cmd.errors,
                multipliers,
            },
        ))
    }
}

impl Rhs for PhaseRhs<'_> {
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
        let n = self.sim.biped.n();
        let (x, xd) = (&y[..n], &y[n..2 * n]);
        let (xdd, e) = self.point(t, x, xd)?;
        dy[..n].copy_from_slice(xd);
        dy[n..2 * n].copy_from_slice(&xdd);
        let speeds = self.sim.reference.joints(xd);
        dy[2 * n] = e.torques.iter().map(|g| g * g).sum();
        dy[2 * n + 1] = e.torques.iter().zip(&speeds).map(|(g, w)| g * w).sum();
        dy[2 * n + 2] = self.force(t) * xd[self.sim.biped.layout().hip_x];
        Ok(())
    }
}

/// `Biped::forward_dynamics` with a horizontal force `f` at the hip added (the push).
fn forward_with_hip_force(
    b: &Biped,
    x: &[f64],
    xd: &[f64],
    torques: &[f64; 6],
    f: f64,
    contacts: &[Contact],
    data: &mut BipedData,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let (k, jd) = b.kkt_matrix(x, xd, contacts, data)?;
    let n = b.n();
    let m = jd.len();
    let mut rhs = DVector::zeros(n + m);
    let tau = &data.actuation * DVector::from_column_slice(torques) - &data.bias;
    rhs.rows_mut(0, n).copy_from(&tau);
    rhs[b.layout().hip_x] += f;
    rhs.rows_mut(n, m).copy_from(&(-jd));
    let sol = k.lu().solve(&rhs).ok_or_else(|| Error::Singular {
        what: "forward-dynamics KKT matrix".into(),
    })?;
    Ok((
        sol.rows(0, n).iter().copied().collect(),
        sol.rows(n, m).iter().copied().collect(),
    ))
}

/// Per-step accumulators.
#[derive(Default)]
struct Acc {
    err2: f64,
    err_max: f64,
    time: f64,
    drift: f64,
}

/// Where a phase ended.
enum PhaseEnd {
    Landed { t: f64, y: Vec<f64> },
    Fell(Fall),
}

/// The result of one step from a section state.
pub(crate) enum StepEnd {
    Walked { next: Vec<f64>, report: StepReport },
    Fell(Fall),
}

impl Simulator {
    /// The simulator of a gait record on its biped (the reference checked against it).
    pub fn new(
        biped: Biped,
        record: &crate::gait::GaitRecord,
        settings: SimSettings,
    ) -> Result<Self> {
        settings.validate()?;
        let reference = Reference::new(&biped, record)?;
        Ok(Simulator {
            biped,
            reference,
            settings,
        })
    }

    /// The biped.
    pub fn biped(&self) -> &Biped {
        &self.biped
    }

    /// The reference.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The settings.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// The section chart (the Poincaré map's coordinates) of a state at a step's start:
    /// gait 1 `[q (6), q̇ (6)]` of single support; gait 2 `[q (5), d, q̇ (5)]` of double
    /// support with `d` the step length its feet span.
    pub fn section(&self, x: &[f64], xd: &[f64]) -> Vec<f64> {
        let b = &self.biped;
        match self.reference.gait {
            GaitKind::One => {
                let mut z = super::reference::phase_coords(b, PhaseKind::Ss, x);
                z.extend(super::reference::phase_coords(b, PhaseKind::Ss, xd));
                z
            }
            GaitKind::Two => {
                let f = &b.model().foot;
                let toe2 = b.leg_points(1).toe.position(x).x;
                let heel1 = b.leg_points(0).heel.position(x).x;
                let mut z = super::reference::phase_coords(b, PhaseKind::Ds, x);
                z.push(f.length - (toe2 - heel1));
                z.extend(super::reference::phase_coords(b, PhaseKind::Ds, xd));
                z
            }
        }
    }

    /// The state of a section point (the core's completion).
    pub fn state_of_section(&self, z: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let b = &self.biped;
        let s = match self.reference.gait {
            GaitKind::One => {
                crate::error::check_len("section", z, 12)?;
                b.complete_single_support(&z[..6], &z[6..], &[0.0; 6])?
            }
            GaitKind::Two => {
                crate::error::check_len("section", z, 11)?;
                // The rear knee's branch from its flexion (legs 2's shin and thigh are
                // completed, so take the side the optimum's double support starts on).
                let branch = self.reference.rear_branch;
                b.complete_double_support(&z[..5], &z[6..], &[0.0; 5], z[5], branch)?
            }
        };
        Ok((s.x, s.xd))
    }

    /// The optimum's section point (its post-impact start).
    pub fn optimum_section(&self) -> Result<Vec<f64>> {
        let mut data = self.biped.data();
        let r = self.reference.at(&self.biped, 0, 0.0, &mut data)?;
        Ok(self.section(&r.state.x, &r.state.xd))
    }

    /// Walks `steps` steps from the optimum's start (a push if given).
    pub fn run(&self, steps: usize, push: Option<Push>) -> Result<Run> {
        let z0 = self.optimum_section()?;
        self.run_from(&z0, steps, push, true)
    }

    /// Walks `steps` steps from section point `z` (recording the trajectory if `record`).
    pub fn run_from(
        &self,
        z: &[f64],
        steps: usize,
        push: Option<Push>,
        record: bool,
    ) -> Result<Run> {
        let mut run = Run {
            steps: Vec::new(),
            fall: None,
            trajectory: Trajectory::default(),
            integrator_steps: 0,
            sections: vec![z.to_vec()],
        };
        let mut z = z.to_vec();
        let mut t = 0.0;
        let mut offset = 0.0;
        for k in 0..steps {
            let p = push.filter(|p| p.step == k);
            match self.step(&z, k, t, offset, p, &mut run, record)? {
                StepEnd::Walked { next, report } => {
                    t += report.duration;
                    offset += report.length;
                    run.steps.push(report);
                    run.sections.push(next.clone());
                    z = next;
                }
                StepEnd::Fell(f) => {
                    run.fall = Some(f);
                    break;
                }
            }
        }
        Ok(run)
    }

    /// The phases of a step: `(reference index, kind, contacts, landing point, arming)`.
    fn phase_plan(&self) -> Vec<(usize, PhaseKind, Point, f64, Vec<Point>)> {
        let w = self.settings.landing_window;
        match self.reference.gait {
            GaitKind::One => vec![(
                0,
                PhaseKind::Ss,
                Point::Sole(1),
                w,
                vec![Point::Heel(1), Point::Toe(1)],
            )],
            GaitKind::Two => vec![
                (0, PhaseKind::Ds, Point::Toe(0), 0.0, vec![Point::Heel(1)]),
                (
                    1,
                    PhaseKind::Ss,
                    Point::Heel(1),
                    w,
                    vec![Point::Heel(1), Point::Toe(1)],
                ),
            ],
        }
    }

    /// One step from section point `z` at global time `t0`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step(
        &self,
        z: &[f64],
        index: usize,
        t0: f64,
        offset: f64,
        push: Option<Push>,
        run: &mut Run,
        record: bool,
    ) -> Result<StepEnd> {
        let b = &self.biped;
        let n = b.n();
        let fall = |time: f64, phase: &str, cause: FallCause| {
            StepEnd::Fell(Fall {
                time,
                step: index,
                phase: phase.to_string(),
                cause,
            })
        };
        let (x, xd) = match self.state_of_section(z) {
            Ok(s) => s,
            Err(e) => {
                return Ok(fall(
                    t0,
                    "section",
                    FallCause::Dynamics {
                        message: e.to_string(),
                    },
                ))
            }
        };
        let energy = |x: &[f64], xd: &[f64]| b.kinetic_energy(x, xd) + b.potential_energy(x);
        let energy_start = energy(&x, &xd);
        let mut y = [x, xd, vec![0.0; 3]].concat();
        let mut t = t0;
        let mut acc = Acc::default();
        let mut impact_loss = 0.0;
        let mut duration_ds = 0.0;
        let mut landing_foot_angle = 0.0;
        let mut data = b.data();
        let plan = self.phase_plan();
        let (mut cw, mut work, mut push_work) = (0.0, 0.0, 0.0);
        for (pi, &(ri, kind, landing, window, ref graze)) in plan.iter().enumerate() {
            let contacts = controller::phase_contacts(kind).to_vec();
            let anchors = contacts
                .iter()
                .flat_map(|&c| b.contact_position(c, &y[..n]))
                .collect();
            let tref = self.reference.phases[ri].duration;
            let push_window = push.filter(|_| kind == PhaseKind::Ss).map(|p| {
                let mid = t + 0.5 * tref;
                let w = self.settings.push_duration;
                (mid - 0.5 * w, mid + 0.5 * w, p.impulse / w)
            });
            let phase = Phase {
                index: ri,
                kind,
                contacts,
                anchors,
                t0: t,
                landing,
                armed_after: window * tref,
                graze: graze.clone(),
                push: push_window,
                limit: self.settings.max_phase_factor * tref + 0.2,
            };
            let end = self.integrate_phase(&phase, &mut y, index, offset, &mut acc, run, record)?;
            let (te, ye) = match end {
                PhaseEnd::Fell(f) => return Ok(StepEnd::Fell(f)),
                PhaseEnd::Landed { t, y } => (t, y),
            };
            cw += ye[2 * n];
            work += ye[2 * n + 1];
            push_work += ye[2 * n + 2];
            if kind == PhaseKind::Ds {
                duration_ds = te - t;
            }
            t = te;
            // The impact that ends the phase.
            let (xm, xdm) = (&ye[..n], &ye[n..2 * n]);
            let (name, after, leaving): (&str, Vec<Contact>, Vec<Contact>) =
                match (self.reference.gait, pi) {
                    (GaitKind::One, _) => ("flat", vec![Contact::Flat(1)], vec![Contact::Flat(0)]),
                    (GaitKind::Two, 0) => ("toe", vec![Contact::Flat(0)], vec![Contact::Toe(1)]),
                    _ => ("heel", vec![Contact::Flat(0), Contact::Heel(1)], vec![]),
                };
            if name == "flat" {
                landing_foot_angle = xm[b.layout().legs[1].foot];
            }
            let imp = match b.impact(xm, xdm, &after, &leaving, &mut data) {
                Ok(i) => i,
                Err(e) => {
                    return Ok(fall(
                        t,
                        name,
                        FallCause::Dynamics {
                            message: e.to_string(),
                        },
                    ))
                }
            };
            if let Some(check) =
                impact_check(b, &imp, &after, &leaving, self.settings.force_tolerance)
            {
                return Ok(fall(
                    t,
                    name,
                    FallCause::ImpactInvalid {
                        impact: name.into(),
                        check,
                    },
                ));
            }
            impact_loss += imp.kinetic[0] - imp.kinetic[1];
            y = [xm.to_vec(), imp.xd_plus.clone(), vec![0.0; 3]].concat();
        }
        // The step's end: relabel, measure, chart.
        let (xe, xde) = (&y[..n], &y[n..2 * n]);
        let energy_end = energy(xe, xde);
        let lp = |leg: usize| b.leg_points(leg);
        let length = match self.reference.gait {
            GaitKind::One => lp(1).ankle.position(xe).x - lp(0).ankle.position(xe).x,
            GaitKind::Two => {
                lp(1).heel.position(xe).x + b.model().foot.heel_to_ankle
                    - lp(0).ankle.position(xe).x
            }
        };
        let xr = relabel(b, xe, 0.0);
        let xdr = relabel(b, xde, 0.0);
        let next = self.section(&xr, &xdr);
        if self.reference.gait == GaitKind::Two {
            // The double support's chart needs the rear knee on the reference's side.
            let l2 = b.layout().legs[1];
            if branch_of(b, xr[l2.thigh] - xr[l2.shin]) != self.reference.rear_branch {
                return Ok(fall(
                    t,
                    "heel",
                    FallCause::Dynamics {
                        message: "the rear knee crossed its flexion of maximum reach".into(),
                    },
                ));
            }
        }
        let duration = t - t0;
        Ok(StepEnd::Walked {
            next,
            report: StepReport {
                index,
                t_start: t0,
                duration,
                duration_ds,
                length,
                criterion: cw / length,
                energy_start,
                energy_end,
                actuator_work: work,
                push_work,
                impact_loss,
                energy_balance_error: energy_end - energy_start - work - push_work + impact_loss,
                landing_foot_angle,
                tracking_rms: (acc.err2 / (6.0 * acc.time.max(1e-300))).sqrt(),
                tracking_max: acc.err_max,
                max_drift: acc.drift,
            },
        })
    }

    /// The first phase's dynamics from `(x, ẋ)` for `duration` seconds without events (no
    /// landing, no unilateral checks), the phase's contacts held where they are: for the
    /// invariants (energy, drift). Returns the final state, the largest relative change of
    /// the mechanical energy met and the largest drift before a projection.
    pub fn flow(&self, x: &[f64], xd: &[f64], duration: f64) -> Result<Flow> {
        let b = &self.biped;
        let n = b.n();
        b.check_state("x", x)?;
        b.check_state("xd", xd)?;
        let kind = self.reference.phases[0].kind;
        let contacts = controller::phase_contacts(kind).to_vec();
        let anchors = contacts
            .iter()
            .flat_map(|&c| b.contact_position(c, x))
            .collect();
        let phase = Phase {
            index: 0,
            kind,
            contacts,
            anchors,
            t0: 0.0,
            landing: Point::Sole(1),
            armed_after: f64::INFINITY,
            graze: Vec::new(),
            push: None,
            limit: f64::INFINITY,
        };
        let mut rhs = PhaseRhs {
            sim: self,
            phase: &phase,
            data: b.data(),
        };
        let energy =
            |y: &[f64]| b.kinetic_energy(&y[..n], &y[n..2 * n]) + b.potential_energy(&y[..n]);
        let mut y = [x.to_vec(), xd.to_vec(), vec![0.0; 3]].concat();
        let e0 = energy(&y);
        let mut stepper = Stepper::new(y.len());
        let mut new = vec![0.0; y.len()];
        let (mut t, mut h) = (0.0, self.settings.integrator.initial_step());
        let (mut worst, mut drift) = (0.0f64, 0.0f64);
        while t < duration - 1e-12 {
            let hh = h.min(duration - t);
            let mut h_next = h;
            if !self.try_step(
                &mut stepper,
                &mut rhs,
                t,
                &y,
                hh,
                &mut new,
                true,
                &mut h_next,
            )? {
                h = h_next;
                continue;
            }
            drift = drift.max(self.project(&phase, &mut new)?);
            t += hh;
            std::mem::swap(&mut y, &mut new);
            worst = worst.max(((energy(&y) - e0) / e0).abs());
            h = h_next;
        }
        Ok(Flow {
            x: y[..n].to_vec(),
            xd: y[n..2 * n].to_vec(),
            max_energy_change: worst,
            max_drift: drift,
            constraint_residual: self
                .residual(&phase, &y[..n])
                .iter()
                .fold(0.0, |m, v| m.max(v.abs())),
        })
    }

    /// The constraint residuals of a phase at `x`: loops, then contacts minus anchors.
    fn residual(&self, phase: &Phase, x: &[f64]) -> Vec<f64> {
        let b = &self.biped;
        let mut r = b.loop_residual(x);
        let mut k = 0;
        for &c in &phase.contacts {
            for v in b.contact_position(c, x) {
                r.push(v - phase.anchors[k]);
                k += 1;
            }
        }
        r
    }

    /// Projects `y`'s positions and velocities onto the phase's constraints; returns the
    /// residual found before.
    fn project(&self, phase: &Phase, y: &mut [f64]) -> Result<f64> {
        let b = &self.biped;
        let n = b.n();
        let mut r = self.residual(phase, &y[..n]);
        let drift = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if !self.settings.projection {
            return Ok(drift);
        }
        let singular = || Error::Singular {
            what: "constraint Jacobian in the projection".into(),
        };
        for _ in 0..5 {
            if r.iter().all(|v| v.abs() < 1e-13) {
                break;
            }
            let (j, _) = b.constraint_jacobian(&y[..n], &y[n..2 * n], &phase.contacts);
            let jjt = (&j * j.transpose()).lu();
            let w = jjt
                .solve(&DVector::from_vec(r.clone()))
                .ok_or_else(singular)?;
            let dx = j.transpose() * w;
            for i in 0..n {
                y[i] -= dx[i];
            }
            r = self.residual(phase, &y[..n]);
        }
        let (j, _) = b.constraint_jacobian(&y[..n], &y[n..2 * n], &phase.contacts);
        let v = &j * DVector::from_column_slice(&y[n..2 * n]);
        let w = (&j * j.transpose()).lu().solve(&v).ok_or_else(singular)?;
        let dv = j.transpose() * w;
        for i in 0..n {
            y[n + i] -= dv[i];
        }
        Ok(drift)
    }

    /// The event functions at a state (`<= 0` triggers), in a fixed order per phase.
    fn events(&self, phase: &Phase, y: &[f64], e: &Eval, armed: bool) -> Vec<(f64, EventKind)> {
        let b = &self.biped;
        let n = b.n();
        let (x, xd) = (&y[..n], &y[n..2 * n]);
        let m = b.model();
        let weight = b.total_mass() * m.gravity;
        let mu = m.run.friction;
        let tol = self.settings.force_tolerance;
        let mut out = Vec::new();
        let mut row = b.n_loop();
        for &c in &phase.contacts {
            let r = &e.multipliers[row..row + c.rows()];
            row += c.rows();
            let name = contact_name(c);
            out.push((
                tol + r[1] / weight,
                EventKind::Fail(FallCause::LiftOff {
                    contact: name.clone(),
                }),
            ));
            let (fp, fm) = ((r[0] - mu * r[1]) / weight, (-r[0] - mu * r[1]) / weight);
            out.push((
                tol - fp.max(fm),
                EventKind::Fail(FallCause::Slip {
                    contact: name.clone(),
                }),
            ));
            if let Contact::Flat(_) = c {
                let rows = crate::gait::gait1::flat_impulse_rows(b, r);
                for (v, edge) in [(rows[2], "toe"), (rows[3], "heel")] {
                    out.push((
                        tol - v / m.gravity,
                        EventKind::Fail(FallCause::CopOutside {
                            contact: name.clone(),
                            edge: edge.into(),
                        }),
                    ));
                }
            }
        }
        let pos = |p: Point| -> (f64, f64) {
            let lp = b.leg_points(match p {
                Point::Heel(l) | Point::Toe(l) | Point::Sole(l) => l,
            });
            let ch = match p {
                Point::Heel(_) => &lp.heel,
                Point::Toe(_) => &lp.toe,
                Point::Sole(_) => &lp.sole,
            };
            let t = crate::dynamics::chain::Trig::new(x);
            (ch.position(x).y, ch.velocity(&t, xd).y)
        };
        for &p in &phase.graze {
            out.push((
                pos(p).0 + self.settings.graze_depth,
                EventKind::Fail(FallCause::Scuff { point: p.name() }),
            ));
        }
        let (h, vy) = pos(phase.landing);
        if armed {
            out.push((h, EventKind::Land));
            let at_rest = if h < self.settings.rest_landing_height {
                -vy
            } else {
                1.0
            };
            out.push((at_rest, EventKind::LandAtRest));
        } else {
            out.push((1.0, EventKind::Land));
            out.push((1.0, EventKind::LandAtRest));
        }
        out
    }

    /// One integrator step of size `h` from `(t, y)`; `Ok(None)` if the adaptive step was
    /// rejected (with the step to try next in `h_next`).
    #[allow(clippy::too_many_arguments)]
    fn try_step(
        &self,
        stepper: &mut Stepper,
        rhs: &mut PhaseRhs,
        t: f64,
        y: &[f64],
        h: f64,
        out: &mut [f64],
        controlled: bool,
        h_next: &mut f64,
    ) -> Result<bool> {
        match self.settings.integrator {
            Integrator::Rk4 { dt } => {
                stepper.rk4(rhs, t, y, h, out)?;
                *h_next = dt;
                Ok(true)
            }
            Integrator::Adaptive { tol, dt_max, .. } => {
                let nc = 2 * self.biped.n();
                let err = stepper.dopri(rhs, t, y, h, tol, nc, out)?;
                if !controlled {
                    return Ok(true);
                }
                *h_next = next_step(h, err).min(dt_max);
                Ok(err <= 1.0)
            }
        }
    }

    /// Integrates one phase from `y` (at the phase's `t0`) until it lands or falls.
    #[allow(clippy::too_many_arguments)]
    fn integrate_phase(
        &self,
        phase: &Phase,
        y: &mut Vec<f64>,
        step: usize,
        offset: f64,
        acc: &mut Acc,
        run: &mut Run,
        record: bool,
    ) -> Result<PhaseEnd> {
        let b = &self.biped;
        let n = b.n();
        let fell = |t: f64, cause: FallCause| {
            PhaseEnd::Fell(Fall {
                time: t,
                step,
                phase: phase.kind.name().into(),
                cause,
            })
        };
        let dyn_fail = |t: f64, e: Error| {
            fell(
                t,
                FallCause::Dynamics {
                    message: e.to_string(),
                },
            )
        };
        let mut rhs = PhaseRhs {
            sim: self,
            phase,
            data: b.data(),
        };
        let mut stepper = Stepper::new(y.len());
        let mut t = phase.t0;
        let mut h = self.settings.integrator.initial_step();
        let dt_min = match self.settings.integrator {
            Integrator::Adaptive { dt_min, .. } => dt_min,
            Integrator::Rk4 { .. } => 0.0,
        };
        let mut barriers = vec![phase.t0 + phase.armed_after, phase.t0 + phase.limit];
        if let Some((a, c, _)) = phase.push {
            barriers.extend([a, c]);
        }
        let armed_at = |t: f64| t >= phase.t0 + phase.armed_after - 1e-12;
        let eval = |rhs: &mut PhaseRhs, t: f64, y: &[f64]| rhs.point(t, &y[..n], &y[n..2 * n]);
        let mut cur = match eval(&mut rhs, t, y) {
            Ok((_, e)) => e,
            Err(e) => return Ok(dyn_fail(t, e)),
        };
        let mut last_record = f64::NEG_INFINITY;
        let mut new = vec![0.0; y.len()];
        loop {
            let armed = armed_at(t);
            let g0 = self.events(phase, y, &cur, armed);
            // Events already violated at the start.
            for (v, k) in &g0 {
                match k {
                    EventKind::Fail(c) if *v <= 0.0 => return Ok(fell(t, c.clone())),
                    EventKind::Land | EventKind::LandAtRest if *v <= 0.0 && armed => {
                        return Ok(PhaseEnd::Landed { t, y: y.clone() })
                    }
                    _ => {}
                }
            }
            if record && (t - last_record >= self.settings.record_dt || t == phase.t0) {
                run.trajectory
                    .push(t, step, phase.kind.name(), offset, &y[..2 * n], n, &cur);
                last_record = t;
            }
            if t - phase.t0 >= phase.limit - 1e-12 {
                return Ok(fell(
                    t,
                    FallCause::NoTouchdown {
                        point: phase.landing.name(),
                    },
                ));
            }
            // The step, clipped at the next barrier.
            let next_barrier = barriers
                .iter()
                .copied()
                .filter(|&bt| bt > t + 1e-12)
                .fold(f64::INFINITY, f64::min);
            let mut hh = h.min(next_barrier - t);
            let mut h_next = h;
            loop {
                match self.try_step(
                    &mut stepper,
                    &mut rhs,
                    t,
                    y,
                    hh,
                    &mut new,
                    true,
                    &mut h_next,
                ) {
                    Ok(true) => break,
                    Ok(false) => {
                        hh = h_next;
                        if hh < dt_min {
                            return Ok(dyn_fail(
                                t,
                                Error::NotConverged {
                                    what: "adaptive step (step size below dt_min)".into(),
                                    iterations: 0,
                                    residual: hh,
                                },
                            ));
                        }
                    }
                    Err(e) => return Ok(dyn_fail(t, e)),
                }
            }
            if new.iter().any(|v| !v.is_finite()) {
                return Ok(dyn_fail(
                    t,
                    Error::NotFinite {
                        what: "state".into(),
                    },
                ));
            }
            let e1 = match eval(&mut rhs, t + hh, &new) {
                Ok((_, e)) => e,
                Err(e) => return Ok(dyn_fail(t + hh, e)),
            };
            let g1 = self.events(phase, &new, &e1, armed);
            // The earliest triggered event, located by re-stepping.
            let mut first: Option<(f64, Vec<f64>, EventKind)> = None;
            for (i, ((v0, k), (v1, _))) in g0.iter().zip(&g1).enumerate() {
                if !(*v1 <= 0.0 && *v0 > 0.0) {
                    continue;
                }
                let (te, ye) = match self.locate(
                    &mut stepper,
                    &mut rhs,
                    phase,
                    t,
                    y,
                    hh,
                    i,
                    *v0,
                    *v1,
                    armed,
                ) {
                    Ok(r) => r,
                    Err(e) => return Ok(dyn_fail(t, e)),
                };
                if first.as_ref().is_none_or(|f| te < f.0) {
                    first = Some((te, ye, k.clone()));
                }
            }
            if let Some((te, mut ye, k)) = first {
                if let Err(e) = self.project(phase, &mut ye) {
                    return Ok(dyn_fail(te, e));
                }
                if record {
                    run.trajectory
                        .push(te, step, phase.kind.name(), offset, &ye[..2 * n], n, &e1);
                }
                return Ok(match k {
                    EventKind::Fail(c) => fell(te, c),
                    _ => PhaseEnd::Landed { t: te, y: ye },
                });
            }
            match self.project(phase, &mut new) {
                Ok(d) => acc.drift = acc.drift.max(d),
                Err(e) => return Ok(dyn_fail(t + hh, e)),
            }
            t += hh;
            std::mem::swap(y, &mut new);
            cur = match eval(&mut rhs, t, y) {
                Ok((_, e)) => e,
                Err(e) => return Ok(dyn_fail(t, e)),
            };
            for v in cur.errors {
                acc.err2 += v * v * hh;
                acc.err_max = acc.err_max.max(v.abs());
            }
            acc.time += hh;
            run.integrator_steps += 1;
            h = h_next;
        }
    }

    /// The root of event `i` in `(t, t + h]` by the Illinois method on re-steps from `y`
    /// (to 1e-12 s): the time and the state on the triggered side.
    #[allow(clippy::too_many_arguments)]
    fn locate(
        &self,
        stepper: &mut Stepper,
        rhs: &mut PhaseRhs,
        phase: &Phase,
        t: f64,
        y: &[f64],
        h: f64,
        i: usize,
        g0: f64,
        g1: f64,
        armed: bool,
    ) -> Result<(f64, Vec<f64>)> {
        let n = self.biped.n();
        let mut out = vec![0.0; y.len()];
        let (mut a, mut ga, mut bb, mut gb) = (0.0, g0, h, g1);
        let mut yb: Option<Vec<f64>> = None;
        let mut side = 0i8;
        let mut dummy = h;
        for it in 0..200 {
            if bb - a <= 1e-12 * (1.0 + t.abs()) {
                break;
            }
            // Illinois, with a bisection every third iteration (a root next to an end of
            // the bracket makes the secant crawl).
            let mut c = bb - gb * (bb - a) / (gb - ga);
            if it % 3 == 2 || !(c > a && c < bb) {
                c = 0.5 * (a + bb);
            }
            self.try_step(stepper, rhs, t, y, c, &mut out, false, &mut dummy)?;
            let (_, e) = rhs.point(t + c, &out[..n], &out[n..2 * n])?;
            let gc = self.events(phase, &out, &e, armed)[i].0;
            if gc <= 0.0 || gc.abs() < 1e-15 {
                bb = c;
                gb = gc;
                yb = Some(out.clone());
                if side == -1 {
                    ga *= 0.5;
                }
                side = -1;
            } else {
                a = c;
                ga = gc;
                if side == 1 {
                    gb *= 0.5;
                }
                side = 1;
            }
            if gc.abs() < 1e-15 {
                // At the root to rounding (on either side).
                break;
            }
        }
        let yb = match yb {
            Some(v) => v,
            None => {
                self.try_step(stepper, rhs, t, y, bb, &mut out, false, &mut dummy)?;
                out
            }
        };
        Ok((t + bb, yb))
    }
}

/// The first failed validity check of an impact (SPEC §8, on the optimiser's scaled rows
/// within `tol`; take-off velocities within `FEASIBILITY_TOLERANCE` m/s), or `None`.
fn impact_check(
    b: &Biped,
    imp: &Impact,
    after: &[Contact],
    leaving: &[Contact],
    tol: f64,
) -> Option<String> {
    let mu = b.model().run.friction;
    let mass = b.total_mass();
    for (c, ci) in after.iter().zip(&imp.contacts) {
        let i = &ci.impulse;
        let name = contact_name(*c);
        if -i[1] / mass > tol {
            return Some(format!("{name} normal impulse negative"));
        }
        if (i[0].abs() - mu * i[1]) / mass > tol {
            return Some(format!("{name} impulse outside the friction cone"));
        }
        if let Contact::Flat(_) = c {
            let rows = crate::gait::gait1::flat_impulse_rows(b, i);
            if rows[2] > tol || rows[3] > tol {
                return Some(format!("{name} impulse's CoP outside the foot"));
            }
        }
    }
    for &c in leaving {
        let [h, t] = imp.foot_vy_plus[c.leg()];
        let up = match c {
            Contact::Flat(_) => h.min(t),
            Contact::Heel(_) => h,
            Contact::Toe(_) => t,
        };
        if up < -FEASIBILITY_TOLERANCE {
            return Some(format!("{} does not leave upwards", contact_name(c)));
        }
    }
    None
}
