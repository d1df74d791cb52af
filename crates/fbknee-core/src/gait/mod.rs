//! Cyclic gaits (SPEC §9–§10): cubic splines ([`spline`]), gait 1 (single support and a
//! flat-foot impact, [`gait1`]) and gait 2 (double support with both feet rotating, toe
//! impact, single support, heel impact, [`gait2`]), their criterion `C_W` (paper Eq. (40))
//! and every constraint of SPEC §10 as one named vector `g(P) <= 0`.
//!
//! A [`Gait`] is built once (model, kind, speed); [`Gait::evaluate`] maps a parameter
//! vector to the criterion, the constraint values and, on request, the full record (time
//! series, impacts, constraint names). Parameters that cannot be assembled are an `Err`.

pub mod gait1;
pub mod gait2;
pub mod initial;
pub mod optimize;
pub mod paper;
pub mod physics;
pub mod problem;
pub mod search;
pub mod siblings;
pub mod spline;

use serde::{Deserialize, Serialize};

use crate::dynamics::{Biped, BipedData, State};
use crate::error::{check_finite, check_len, Error, Result};
use crate::impact::Impact;
use crate::kinematics::leg::LegGeometry;
use crate::model::Model;
use crate::scalar::{re_vec, Real};

/// Which gait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GaitKind {
    /// Gait 1: single support on a flat foot, flat-foot impact, the stance foot taking off.
    #[serde(rename = "1")]
    One,
    /// Gait 2: double support (front heel, rear toe), toe impact, single support, heel
    /// impact with both feet staying.
    #[serde(rename = "2")]
    Two,
}

impl GaitKind {
    /// 1 or 2.
    pub fn number(self) -> u8 {
        match self {
            GaitKind::One => 1,
            GaitKind::Two => 2,
        }
    }

    /// From 1 or 2.
    pub fn from_number(n: u8) -> Result<Self> {
        match n {
            1 => Ok(GaitKind::One),
            2 => Ok(GaitKind::Two),
            _ => Err(Error::UnknownOption {
                what: "gait".into(),
                value: n.to_string(),
                expected: "1, 2".into(),
            }),
        }
    }
}

/// Where a constraint applies.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintInfo {
    /// Name, e.g. `ss.friction+[12]`, `impact.cop_toe`.
    pub name: String,
    /// `ds`, `ss`, `toe_impact`, `heel_impact`, `impact`, `gait`.
    pub phase: &'static str,
    /// Time within the step (s).
    pub time: f64,
}

/// Collects constraint values, and their names when asked to (generic over the kernel's
/// scalar; names and times are recorded from real parts).
#[derive(Debug, Default)]
pub struct ConstraintSink<T: Real = f64> {
    /// Values (`<= 0` is feasible).
    pub values: Vec<T>,
    /// Names, times, phases (only when built with names).
    pub info: Option<Vec<ConstraintInfo>>,
}

impl<T: Real> ConstraintSink<T> {
    /// A sink that records names too when `named`.
    pub fn new(named: bool) -> Self {
        ConstraintSink {
            values: Vec::with_capacity(2048),
            info: named.then(Vec::new),
        }
    }

    /// Adds one constraint `value <= 0`.
    #[inline]
    pub fn push(&mut self, value: T, phase: &'static str, time: T, name: impl FnOnce() -> String) {
        self.values.push(value);
        if let Some(info) = &mut self.info {
            info.push(ConstraintInfo {
                name: name(),
                phase,
                time: time.re(),
            });
        }
    }
}

/// Gait 2's heel strike as a cone of landing velocities (docs/MODEL.md, "Gait 2's heel
/// strike"): its seven impact rows are half-planes `b_k . v <= 0` of the landing heel's
/// pre-impact velocity `v`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeelStrikeCone {
    /// The landing heel's pre-impact velocity `v` (m/s).
    pub heel_velocity: [f64; 2],
    /// Directions (deg, in (-180, 180]) of the normals `b_k` of the rows
    /// `flat1_friction+`, `flat1_friction-`, `flat1_cop_toe`, `flat1_cop_heel`,
    /// `heel2_friction+`, `heel2_friction-`, `heel2_approaches`.
    pub normal_directions_deg: [f64; 7],
    /// The largest angle (deg) between neighbouring normal directions around the circle.
    pub largest_gap_deg: f64,
    /// No nonzero `v` satisfies the seven rows (`largest_gap_deg < 180`): near this gait the
    /// impact rows mean `v = 0`, and `run.heel_strike = "at_rest"` describes the same gaits.
    pub only_at_rest: bool,
}

/// One sample of a gait's time series.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Time in the step (s).
    pub t: f64,
    /// `ds` or `ss`.
    pub phase: &'static str,
    /// State.
    pub x: Vec<f64>,
    /// Velocities.
    pub xd: Vec<f64>,
    /// Accelerations.
    pub xdd: Vec<f64>,
    /// Torques (SPEC §5 order).
    pub torques: [f64; 6],
    /// Joint speeds (SPEC §5 order).
    pub joint_speeds: [f64; 6],
    /// Ground reactions: single support `[fx, fy, m]` of the flat stance foot; double
    /// support `[fx_heel1, fy_heel1, fx_toe2, fy_toe2]`.
    pub reaction: Vec<f64>,
    /// Centre of pressure of the flat stance foot relative to its ankle (single support).
    pub zmp_x: Option<f64>,
    /// Robot CoM.
    pub com: [f64; 2],
    /// Hip position.
    pub hip: [f64; 2],
    /// Kinetic energy.
    pub kinetic: f64,
    /// Potential energy.
    pub potential: f64,
}

/// An impact of a gait.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaitImpact {
    /// `flat`, `toe` or `heel`.
    pub name: &'static str,
    /// Time (s).
    pub t: f64,
    /// State before.
    pub x: Vec<f64>,
    /// Velocities before.
    pub xd_minus: Vec<f64>,
    /// The impact's outcome.
    pub impact: Impact,
}

/// A gait's full evaluation record (JSON through serde, both ways:
/// [`crate::report::record`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaitRecord {
    /// 1 or 2.
    pub gait: u8,
    /// Knee kind.
    pub knee: String,
    /// Speed (m/s).
    pub speed: f64,
    /// Step length (m), ankle to ankle.
    pub step_length: f64,
    /// Step duration (s).
    pub duration: f64,
    /// Double-support duration (s; 0 for gait 1).
    pub duration_ds: f64,
    /// Single-support duration (s).
    pub duration_ss: f64,
    /// The criterion `C_W` (N² m s... per m: (N m)² s / m).
    pub criterion: f64,
    /// Double-support part of `C_W`.
    pub criterion_ds: f64,
    /// Single-support part of `C_W`.
    pub criterion_ss: f64,
    /// The parameters.
    pub params: Vec<f64>,
    /// Parameter names.
    pub param_names: Vec<String>,
    /// Samples of every phase in time order.
    pub samples: Vec<Sample>,
    /// The impacts in time order.
    pub impacts: Vec<GaitImpact>,
    /// Constraint values (`<= 0` feasible).
    pub constraints: Vec<f64>,
    /// Constraint names.
    pub constraint_info: Vec<ConstraintInfo>,
    /// Largest constraint value (> 0 means infeasible).
    pub max_violation: f64,
    /// Largest constraint value on a grid four times finer (the constraints hold at the
    /// samples; this shows what happens between them, SPEC §9).
    /// `+inf` (JSON `null`) when the step cannot be assembled on the finer grid (a double
    /// support whose rear leg leaves its reach between two samples), with the reason in
    /// `fine_grid_error`.
    #[serde(deserialize_with = "crate::report::record::number_or_infinity")]
    pub max_violation_fine: f64,
    /// Why the finer grid could not be evaluated, if it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fine_grid_error: Option<String>,
    /// Gait 2: its heel strike as a cone of landing velocities (whatever `run.heel_strike`;
    /// `None` for gait 1, or if its impact system could not be solved).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heel_strike_cone: Option<HeelStrikeCone>,
    /// What the record proves of its physics: continuity at every phase boundary and the
    /// step's energy balance ([`physics::StepPhysics`]). `None` only in files written before
    /// it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<physics::StepPhysics>,
}

impl GaitRecord {
    /// The `k` largest constraint values with their names, largest first.
    pub fn worst_constraints(&self, k: usize) -> Vec<(ConstraintInfo, f64)> {
        let mut idx: Vec<usize> = (0..self.constraints.len()).collect();
        idx.sort_by(|&a, &b| self.constraints[b].total_cmp(&self.constraints[a]));
        idx.into_iter()
            .take(k)
            .map(|i| (self.constraint_info[i].clone(), self.constraints[i]))
            .collect()
    }
}

/// The outcome of [`Gait::evaluate`].
#[derive(Debug, Clone, PartialEq)]
pub struct GaitEvaluation {
    /// `C_W`.
    pub criterion: f64,
    /// Constraint values `g(P)` (`<= 0` feasible).
    pub constraints: Vec<f64>,
    /// Least-squares residuals `sqrt(w_k / d) Gamma_i(t_k)`: `C_W` is their squared norm.
    pub residuals: Vec<f64>,
    /// The public parameters of the evaluated step.
    pub params: Vec<f64>,
    /// The record, when asked for.
    pub record: Option<GaitRecord>,
}

/// The kernel's outcome of one evaluation, on its scalar (no record): `C_W`, the
/// constraint values and the least-squares residuals, as in [`GaitEvaluation`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct KernelValues<T: Real> {
    /// `C_W`.
    pub criterion: T,
    /// Constraint values.
    pub constraints: Vec<T>,
    /// Residuals `sqrt(w_k / d) Gamma_i(t_k)`.
    pub residuals: Vec<T>,
}

/// Run settings of a gait, resolved from the model's run defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaitSettings {
    /// Walking speed (m/s).
    pub speed: f64,
    /// Intervals per single-support phase (multiple of 4).
    pub samples_ss: usize,
    /// Intervals per double-support phase (even).
    pub samples_ds: usize,
    /// Points between the single-support samples (fractions of the phase in (0, 1)) where
    /// the per-sample constraint rows are imposed too: added by the refinement between
    /// the samples ([`optimize::Refinement`]); none by default.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub between_ss: Vec<f64>,
    /// The same for the double support (gait 2).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub between_ds: Vec<f64>,
    /// The swing foot keeps the model's clearance over the single support's fraction
    /// `[edge, 1 - edge]` and the ground (clearance 0) before and after it (`None`: `edge`
    /// is one interval, `1 / samples_ss`, SPEC §10's interior samples). A finer grid
    /// ([`Gait::refined`]) keeps its gait's edge: the clearance is a margin of the step's
    /// interior, the ground is never to be crossed (docs/MODEL.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance_edge: Option<f64>,
}

/// Where a per-sample constraint row applies: at sample `k`, or between samples (the
/// position in sample units, e.g. `12.25`), as its name shows (`ss.friction+[12]`,
/// `ss.friction+[12.250]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum At {
    /// Sample `k`.
    Sample(usize),
    /// Between samples, at this position in sample units.
    Between(f64),
}

impl At {
    /// Neither the phase's first nor its last sample.
    pub fn interior(self, n: usize) -> bool {
        !self.is_first() && !self.is_last(n)
    }

    /// The phase's first sample.
    pub fn is_first(self) -> bool {
        self == At::Sample(0)
    }

    /// The phase's last sample (of `n` intervals).
    pub fn is_last(self, n: usize) -> bool {
        self == At::Sample(n)
    }

    /// The position in sample units.
    pub fn position(self) -> f64 {
        match self {
            At::Sample(k) => k as f64,
            At::Between(x) => x,
        }
    }
}

impl std::fmt::Display for At {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            At::Sample(k) => write!(f, "{k}"),
            At::Between(x) => write!(f, "{x:.3}"),
        }
    }
}

/// A gait problem: model, kind, speed. Evaluate parameter vectors with [`Gait::evaluate`].
#[derive(Debug, Clone)]
pub struct Gait {
    kind: GaitKind,
    biped: Biped,
    leg: LegGeometry,
    settings: GaitSettings,
}

/// Converts km/h to m/s.
pub fn kmh_to_mps(v: f64) -> f64 {
    v / 3.6
}

/// Least walking speed (m/s) a [`Gait`] accepts.
pub const MIN_SPEED: f64 = 1e-3;

/// A gait is feasible when its largest constraint value is at most this (the default of
/// [`optimize::OptimizeSettings::feasibility_tolerance`], and what every report, the CLI's
/// and Python's, calls feasible).
pub const FEASIBILITY_TOLERANCE: f64 = 1e-6;

/// Most sample intervals per phase a [`Gait`] or a model accepts (the default is 32; a
/// gait's arrays and its constraint count grow with it).
pub const MAX_SAMPLES: usize = 4096;

impl Gait {
    /// A gait at `speed` (m/s) on a model; samples per phase from the model's run defaults.
    /// The speed must lie in `[MIN_SPEED, 2 l / MIN_T_SS]` (`l` the leg's reach, gait 2's
    /// least single support `MIN_T_SS`: no faster step exists).
    pub fn new(model: &Model, kind: GaitKind, speed: f64) -> Result<Gait> {
        if !speed.is_finite() || speed <= 0.0 {
            return Err(Error::invalid(
                "speed",
                speed,
                "the walking speed must be positive",
            ));
        }
        if speed < MIN_SPEED {
            return Err(Error::invalid(
                "speed",
                speed,
                format!(
                    "below {MIN_SPEED} m/s ({} km/h) a step lasts tens of minutes and C_W, \
                     an integral over it, overflows",
                    MIN_SPEED * 3.6
                ),
            ));
        }
        let biped = Biped::new(model)?;
        let leg = LegGeometry::new(model)?;
        // A step is at most twice the leg's reach (both ankles within reach of the hip) and
        // its single support lasts at least gait 2's least T_SS: faster, no step exists.
        let max_speed = 2.0 * leg.max_reach().1 / gait2::MIN_T_SS;
        if speed > max_speed {
            return Err(Error::invalid(
                "speed",
                speed,
                format!(
                    "no step of at most twice the leg's reach lasts {} s at this speed: \
                     at most {max_speed:.4} m/s ({:.3} km/h)",
                    gait2::MIN_T_SS,
                    max_speed * 3.6
                ),
            ));
        }
        Ok(Gait {
            kind,
            biped,
            leg,
            settings: GaitSettings {
                speed,
                samples_ss: model.run.samples_single_support,
                samples_ds: model.run.samples_double_support,
                between_ss: Vec::new(),
                between_ds: Vec::new(),
                clearance_edge: None,
            },
        })
    }

    /// Changes the samples per phase (validated as the model's are:
    /// [`crate::model::check_samples`], at most `MAX_SAMPLES / 4` so that the
    /// record's 4x finer check grid fits).
    pub fn with_samples(mut self, ss: usize, ds: usize) -> Result<Self> {
        crate::model::check_samples("samples_ss", ss, "samples_ds", ds)?;
        self.settings.samples_ss = ss;
        self.settings.samples_ds = ds;
        Ok(self)
    }

    /// The gait's kind.
    pub fn kind(&self) -> GaitKind {
        self.kind
    }

    /// The biped.
    pub fn biped(&self) -> &Biped {
        &self.biped
    }

    /// The leg geometry.
    pub fn leg(&self) -> &LegGeometry {
        &self.leg
    }

    /// The same gait (speed, samples) with gait 2's heel strike constrained by `h`.
    pub fn with_heel_strike(&self, h: crate::model::HeelStrike) -> Result<Gait> {
        let mut model = self.biped.model().clone();
        model.run.heel_strike = h;
        Gait::new(&model, self.kind, self.settings.speed)?
            .with_samples(self.settings.samples_ss, self.settings.samples_ds)
    }

    /// The same gait with the per-sample constraint rows imposed at these points between
    /// the samples too (fractions of the single and double support in (0, 1), sorted and
    /// without repeats; at most [`MAX_SAMPLES`] each).
    pub fn with_points_between(mut self, ss: &[f64], ds: &[f64]) -> Result<Self> {
        let clean = |v: &[f64], what: &str| -> Result<Vec<f64>> {
            if v.len() > MAX_SAMPLES {
                return Err(Error::invalid(
                    what,
                    v.len() as f64,
                    format!("at most {MAX_SAMPLES} points"),
                ));
            }
            if let Some(&u) = v.iter().find(|u| !(**u > 0.0 && **u < 1.0)) {
                return Err(Error::invalid(
                    what,
                    u,
                    "a point between the samples is in (0, 1)",
                ));
            }
            let mut w = v.to_vec();
            w.sort_by(f64::total_cmp);
            w.dedup();
            Ok(w)
        };
        self.settings.between_ss = clean(ss, "between_ss")?;
        self.settings.between_ds = clean(ds, "between_ds")?;
        Ok(self)
    }

    /// The same gait on a grid `factor` times finer (no points between the samples: the
    /// finer grid is the check of the samples' rows).
    pub fn refined(&self, factor: usize) -> Result<Gait> {
        let (ss, ds) = (
            self.settings.samples_ss.saturating_mul(factor),
            self.settings.samples_ds.saturating_mul(factor),
        );
        if ss > MAX_SAMPLES || ds > MAX_SAMPLES {
            return Err(Error::invalid(
                "samples",
                ss.max(ds) as f64,
                format!("a grid {factor} times finer exceeds {MAX_SAMPLES} intervals a phase"),
            ));
        }
        let mut g = self.clone();
        g.settings.samples_ss = ss;
        g.settings.samples_ds = ds;
        g.settings.between_ss.clear();
        g.settings.between_ds.clear();
        g.settings.clearance_edge = Some(self.clearance_edge());
        Ok(g)
    }

    /// The fraction of the single support at each end where the swing foot need only stay
    /// above the ground, not at the model's clearance ([`GaitSettings::clearance_edge`]).
    pub fn clearance_edge(&self) -> f64 {
        self.settings
            .clearance_edge
            .unwrap_or(1.0 / self.settings.samples_ss as f64)
    }

    /// The settings.
    pub fn settings(&self) -> &GaitSettings {
        &self.settings
    }

    /// Number of parameters (16 or 30).
    pub fn n_params(&self) -> usize {
        match self.kind {
            GaitKind::One => gait1::PARAM_NAMES.len(),
            GaitKind::Two => gait2::PARAM_NAMES.len(),
        }
    }

    /// Parameter names (the public, paper-like parameterisation of SPEC §9).
    pub fn parameter_names(&self) -> &'static [&'static str] {
        match self.kind {
            GaitKind::One => &gait1::PARAM_NAMES,
            GaitKind::Two => &gait2::PARAM_NAMES,
        }
    }

    /// Evaluates a parameter vector: criterion, constraints, and the record if `record`.
    pub fn evaluate(&self, params: &[f64], record: bool) -> Result<GaitEvaluation> {
        check_len("params", params, self.n_params())?;
        check_finite("params", params)?;
        match self.kind {
            GaitKind::One => gait1::evaluate(self, params, record),
            GaitKind::Two => gait2::evaluate(self, params, record),
        }
    }

    /// Constraint names and phases (times of a given evaluation are in its record).
    pub fn constraint_names(&self, params: &[f64]) -> Result<Vec<ConstraintInfo>> {
        Ok(self
            .evaluate(params, true)?
            .record
            .map(|r| r.constraint_info)
            .unwrap_or_default())
    }
}

/// Context shared by the phases of one evaluation (generic over the kernel's scalar: the
/// record, when asked for, holds real parts).
pub(crate) struct Ctx<'a, T: Real = f64> {
    pub gait: &'a Gait,
    /// The gait's biped on the kernel's scalar (`gait.biped()` itself for `f64`).
    pub biped: &'a Biped<T>,
    pub data: BipedData<T>,
    pub sink: ConstraintSink<T>,
    pub samples: Option<Vec<Sample>>,
    /// Quadrature weights of every sample, in order.
    pub weights: Vec<T>,
    /// Torques of every sample, 6 per sample.
    pub torques: Vec<T>,
}

impl<'a, T: Real> Ctx<'a, T> {
    pub fn new(gait: &'a Gait, biped: &'a Biped<T>, record: bool) -> Self {
        Ctx {
            gait,
            biped,
            data: biped.data(),
            sink: ConstraintSink::new(record),
            samples: record.then(Vec::new),
            weights: Vec::with_capacity(64),
            torques: Vec::with_capacity(6 * 64),
        }
    }

    /// A sample's share of `∫ Σ Γ² dt` (its quadrature weight `w` times `Σ Γ²`), with its
    /// weight and torques kept for the residuals.
    pub fn quadrature(&mut self, w: T, torques: &[T; 6]) -> T {
        let mut sq = T::zero();
        for g in torques {
            sq += *g * *g;
        }
        self.weights.push(w);
        self.torques.extend_from_slice(torques);
        w * sq
    }

    /// The least-squares residuals `sqrt(w_k / d) Gamma` of the samples so far.
    pub fn residuals(&self, d: T) -> Vec<T> {
        let mut r = Vec::with_capacity(self.torques.len());
        for (k, w) in self.weights.iter().enumerate() {
            let s = (*w / d).sqrt();
            r.extend(self.torques[6 * k..6 * k + 6].iter().map(|g| s * *g));
        }
        r
    }

    /// Joint speeds `D_Gamma^T ẋ` (`D_Gamma` is constant: its entries are -1, 0, 1).
    pub fn joint_speeds(&self, xd: &[T]) -> [T; 6] {
        let d = &self.data.actuation;
        let mut w = [T::zero(); 6];
        for (i, wi) in w.iter_mut().enumerate() {
            // The same sum, in the same order, as the f64 kernel always computed.
            let mut acc = T::zero();
            for (j, x) in xd.iter().enumerate() {
                acc += d[(j, i)] * *x;
            }
            *wi = acc;
        }
        w
    }

    /// The constraints every sample carries: joint stops, transmission factor, motor
    /// template (SPEC §10).
    pub fn joint_constraints(
        &mut self,
        phase: &'static str,
        t: T,
        k: At,
        x: &[T],
        torques: &[T; 6],
        speeds: &[T; 6],
    ) -> Result<()> {
        let c = T::cst;
        let b = &self.gait.biped;
        let m = b.model();
        let lim = &m.run.limits;
        let lay = b.layout();
        let sink = &mut self.sink;
        for (i, lc) in lay.legs.iter().enumerate() {
            let s = i + 1;
            let ankle = x[lc.foot] - x[lc.shin];
            let a = lim.ankle_deg.to_radians();
            sink.push(ankle - c(a), phase, t, || {
                format!("{phase}.ankle{s}_max[{k}]")
            });
            sink.push(c(-a) - ankle, phase, t, || {
                format!("{phase}.ankle{s}_min[{k}]")
            });
            let th = x[lc.thigh] - x[lc.shin];
            sink.push(th - c(lim.knee_max_deg.to_radians()), phase, t, || {
                format!("{phase}.knee{s}_max[{k}]")
            });
            sink.push(c(lim.knee_min_deg.to_radians()) - th, phase, t, || {
                format!("{phase}.knee{s}_min[{k}]")
            });
            let hip = x[lc.thigh] - x[lay.trunk];
            sink.push(hip - c(lim.hip_max_deg.to_radians()), phase, t, || {
                format!("{phase}.hip{s}_max[{k}]")
            });
            sink.push(c(lim.hip_min_deg.to_radians()) - hip, phase, t, || {
                format!("{phase}.hip{s}_min[{k}]")
            });
            if let Some([_, ad]) = lc.bars {
                // The bars are on the state: mu = |cos(q_thigh - q_ad)| (no pose solve).
                let mu = crate::kinematics::fourbar::transmission_factor(x[lc.thigh], x[ad]);
                sink.push(c(m.run.mu_min) - mu, phase, t, || {
                    format!("{phase}.mu{s}[{k}]")
                });
            }
        }
        let tq = &m.run.torque;
        for j in 0..6 {
            let name = crate::dynamics::TORQUE_NAMES[j];
            for (sg, sw, tag) in [
                (1.0, 1.0, "++"),
                (1.0, -1.0, "+-"),
                (-1.0, 1.0, "-+"),
                (-1.0, -1.0, "--"),
            ] {
                let v = (c(sg) * torques[j] + c(sw * tq.k_w) * speeds[j] - c(tq.gamma_max))
                    / c(tq.gamma_max);
                sink.push(v, phase, t, || format!("{phase}.torque_{name}{tag}[{k}]"));
            }
        }
        Ok(())
    }

    /// Records a sample (when recording).
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &mut self,
        t: T,
        phase: &'static str,
        s: &State<T>,
        torques: [T; 6],
        speeds: [T; 6],
        reaction: &[T],
        zmp_x: Option<T>,
    ) {
        if let Some(samples) = &mut self.samples {
            let b = &self.gait.biped;
            let (x, xd) = (re_vec(&s.x), re_vec(&s.xd));
            let com = b.com(&x);
            let lay = b.layout();
            samples.push(Sample {
                t: t.re(),
                phase,
                hip: [x[lay.hip_x], x[lay.hip_y]],
                kinetic: b.kinetic_energy(&x, &xd),
                potential: b.potential_energy(&x),
                x,
                xd,
                xdd: re_vec(&s.xdd),
                torques: torques.map(|v| v.re()),
                joint_speeds: speeds.map(|v| v.re()),
                reaction: re_vec(reaction),
                zmp_x: zmp_x.map(|v| v.re()),
                com: [com.x, com.y],
            });
        }
    }
}

/// The largest entry (`-inf` for none): the worst constraint value.
pub(crate) fn max_value(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// The record's check between the samples: the largest constraint value of `gait`'s
/// configuration on a grid [`physics::CHECK_FACTOR`] times finer (evaluated with its
/// record, no check of its own), or `+inf` and the reason when it cannot be assembled
/// there; and that finer record, for the energy balance.
pub(crate) fn fine_grid(fine: Result<GaitEvaluation>) -> (f64, Option<String>, Option<GaitRecord>) {
    match fine {
        Ok(f) => (max_value(&f.constraints), None, f.record),
        Err(e) => (f64::INFINITY, Some(e.to_string()), None),
    }
}

/// Completes a record with its checks (when `check`): the largest constraint value on the
/// grid [`physics::CHECK_FACTOR`] times finer (`max_violation_fine`, or `+inf` and the
/// reason where the step cannot be assembled there) and its physics. `eval` evaluates the
/// record's configuration, with its record and without checks, on a given gait.
pub(crate) fn check_record(
    gait: &Gait,
    r: &mut GaitRecord,
    eval: impl Fn(&Gait) -> Result<GaitEvaluation>,
) -> Result<()> {
    let (max_violation_fine, fine_grid_error, fine) =
        fine_grid(eval(&gait.refined(physics::CHECK_FACTOR)?));
    r.max_violation_fine = max_violation_fine;
    r.fine_grid_error = fine_grid_error;
    r.physics = Some(step_physics(gait.biped(), r, fine.as_ref(), || {
        let g = gait.refined(physics::ENERGY_REFINE_FACTOR).ok()?;
        eval(&g).ok()?.record
    }));
    Ok(())
}

/// The physics of `record` ([`physics::StepPhysics::of`]) with its work on `fine` (the
/// [`physics::CHECK_FACTOR`] grid's record), integrated again on `finer()` (the
/// [`physics::ENERGY_REFINE_FACTOR`] grid's) where only the balance fails.
pub(crate) fn step_physics(
    b: &Biped,
    record: &GaitRecord,
    fine: Option<&GaitRecord>,
    finer: impl FnOnce() -> Option<GaitRecord>,
) -> physics::StepPhysics {
    let p = physics::StepPhysics::of(b, record, fine.map(|f| (f, physics::CHECK_FACTOR)));
    if fine.is_some() && p.only_energy_fails() {
        if let Some(f) = finer() {
            return physics::StepPhysics::of(b, record, Some((&f, physics::ENERGY_REFINE_FACTOR)));
        }
    }
    p
}

impl GaitRecord {
    /// Whether the record proves its physics ([`physics::StepPhysics::physical`]; a record
    /// without the proof, from an old file, does not).
    pub fn is_physical(&self) -> bool {
        self.physics.as_ref().is_some_and(|p| p.physical)
    }
}

/// The independent single-support coordinates `[q_foot2, q_shin1, q_thigh1, q_thigh2,
/// q_shin2, q_trunk]` of a full vector.
pub(crate) fn ss_coords<T: Real, B: Real>(b: &Biped<B>, x: &[T]) -> [T; 6] {
    let l = b.layout();
    let [l1, l2] = l.legs;
    [
        x[l2.foot],
        x[l1.shin],
        x[l1.thigh],
        x[l2.thigh],
        x[l2.shin],
        x[l.trunk],
    ]
}

/// The independent double-support coordinates `[q_foot1, q_foot2, q_shin1, q_thigh1,
/// q_trunk]` of a full vector.
pub(crate) fn ds_coords<T: Real, B: Real>(b: &Biped<B>, x: &[T]) -> [T; 5] {
    let l = b.layout();
    let [l1, l2] = l.legs;
    [x[l1.foot], x[l2.foot], x[l1.shin], x[l1.thigh], x[l.trunk]]
}

/// Relabels a state at the end of a step (legs swap, paper Eq. (33)) and shifts the world
/// by `-shift` in x (positions only: pass `0` for velocities).
pub fn relabel<T: Real, B: Real>(b: &Biped<B>, x: &[T], shift: T) -> Vec<T> {
    let perm = b.layout().swap_permutation();
    let mut y: Vec<T> = perm.iter().map(|&i| x[i]).collect();
    y[b.layout().hip_x] -= shift;
    y
}
