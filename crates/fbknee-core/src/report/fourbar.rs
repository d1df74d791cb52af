//! The four-bar knee's analysis tables (SPEC §3, paper §3), the one home of what `fbknee
//! fourbar` prints and `fbknee.fourbar_report` returns: lengths, Grashof class, singular
//! angles (with the motor angle there), usable flexion range, the interval where
//! `mu >= mu_min`, and the curves `alpha(theta)`, `d alpha / d theta`, `mu`, `beta`, ICR
//! and `K_t` along the flexion ([`Analysis`], [`Summary`], [`COLUMNS`], [`report_json`]).
//! Along a sweep the motor angle is unwrapped continuously from full extension.

use std::f64::consts::PI;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::kinematics::fourbar::FourBarPose;
use crate::math::{wrap_angle, Vec2};
use crate::{FourBar, KneeKind, Model, MotorPlace, Singularity, SingularityKind};

/// The flexion interval of the printed curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CurveRange {
    /// Between the singular angles nearest full extension.
    Usable,
    /// -180°..180°, where the knee assembles.
    Full,
}

impl CurveRange {
    /// The names, in order (`usable`, `full`).
    pub const NAMES: [&'static str; 2] = ["usable", "full"];
}

impl std::str::FromStr for CurveRange {
    type Err = Error;

    /// `usable` or `full` (else an [`Error::UnknownOption`]).
    fn from_str(s: &str) -> Result<CurveRange> {
        match s {
            "usable" => Ok(CurveRange::Usable),
            "full" => Ok(CurveRange::Full),
            _ => Err(Error::UnknownOption {
                what: "curve range".into(),
                value: s.into(),
                expected: CurveRange::NAMES.join(", "),
            }),
        }
    }
}

/// Least and largest flexion step of a curve (degrees).
pub const STEP_DEG_RANGE: (f64, f64) = (0.001, 90.0);

/// Checks a curve's flexion step (degrees, in [`STEP_DEG_RANGE`]): an
/// [`Error::InvalidParameter`] on `step_deg` otherwise.
pub fn check_step_deg(step_deg: f64) -> Result<()> {
    let (lo, hi) = STEP_DEG_RANGE;
    if step_deg.is_finite() && (lo..=hi).contains(&step_deg) {
        Ok(())
    } else {
        Err(Error::invalid(
            "step_deg",
            step_deg,
            format!("must be a number of degrees in [{lo}, {hi}]"),
        ))
    }
}

/// One solved point of the knee's curves.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Flexion `theta` (rad).
    pub theta: f64,
    /// Motor angle `alpha` (rad), unwrapped along a sweep (see [`sweep`]).
    pub alpha: f64,
    /// `d alpha / d theta`.
    pub dalpha: f64,
    /// Transmission factor `mu = |sin beta|`.
    pub mu: f64,
    /// Transmission angle `beta` (rad).
    pub beta: f64,
    /// ICR relative to A, shin frame (m); `None` when the bars are parallel.
    pub icr: Option<Vec2>,
    /// The solved linkage.
    pub pose: FourBarPose,
}

impl Sample {
    /// `d theta / d alpha`, `None` at a motor dead point.
    pub fn dtheta(&self) -> Option<f64> {
        (self.dalpha != 0.0).then(|| 1.0 / self.dalpha)
    }
}

/// Solves the knee at `theta`; `None` where it does not assemble (or its bars are
/// parallel). The motor angle is wrapped to `(-pi, pi]`.
pub fn sample(fb: &FourBar, theta: f64) -> Option<Sample> {
    let pose = fb.pose(theta).ok()?;
    let m = fb.motor_of_pose(&pose);
    Some(Sample {
        theta,
        alpha: wrap_angle(m.angle),
        dalpha: m.d1,
        mu: pose.mu(),
        beta: pose.beta(),
        icr: pose.icr_rel_a(),
        pose,
    })
}

/// Samples at each flexion of `thetas` (increasing), split into runs where the knee
/// assembles. In each run the motor angle is unwrapped continuously from the sample
/// nearest full extension, whose angle stays in `(-pi, pi]`.
pub fn sweep(fb: &FourBar, thetas: &[f64]) -> Vec<Vec<Sample>> {
    let mut runs: Vec<Vec<Sample>> = Vec::new();
    let mut current = Vec::new();
    for &t in thetas {
        match sample(fb, t) {
            Some(s) => current.push(s),
            None if !current.is_empty() => runs.push(std::mem::take(&mut current)),
            None => {}
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    for run in &mut runs {
        let r = (0..run.len())
            .min_by(|&i, &j| run[i].theta.abs().total_cmp(&run[j].theta.abs()))
            .unwrap_or(0);
        for i in r + 1..run.len() {
            run[i].alpha = nearest_turn(run[i].alpha, run[i - 1].alpha);
        }
        for i in (0..r).rev() {
            run[i].alpha = nearest_turn(run[i].alpha, run[i + 1].alpha);
        }
    }
    runs
}

/// `angle + 2 pi k` closest to `reference`.
pub fn nearest_turn(angle: f64, reference: f64) -> f64 {
    reference + wrap_angle(angle - reference)
}

/// Flexions `k step` (degrees in, radians out) inside `[lo, hi]` (radians), or strictly
/// inside when `open`.
pub fn grid(lo: f64, hi: f64, step_deg: f64, open: bool) -> Vec<f64> {
    let (lo_d, hi_d) = (lo.to_degrees(), hi.to_degrees());
    let eps = if open { 1e-9 } else { -1e-9 };
    let k0 = ((lo_d + eps) / step_deg).ceil() as i64;
    let k1 = ((hi_d - eps) / step_deg).floor() as i64;
    (k0..=k1)
        .map(|k| (k as f64 * step_deg).to_radians())
        .filter(|&t| {
            if open {
                t > lo && t < hi
            } else {
                t >= lo - 1e-12 && t <= hi + 1e-12
            }
        })
        .collect()
}

/// Everything `fbknee fourbar` reports about one knee, computed once.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Knee kind.
    pub kind: KneeKind,
    /// The linkage (with its motor place).
    pub fb: FourBar,
    /// Singular flexions over the turn, each with the knee solved at (or just beside) it.
    pub singular: Vec<(Singularity, Option<Sample>)>,
    /// Usable flexion range around full extension (rad).
    pub usable: (f64, f64),
    /// The model's knee joint range `run.limits` (rad).
    pub joint: (f64, f64),
    /// The model's `run.mu_min`.
    pub mu_min: f64,
    /// The flexion interval around full extension where `mu >= mu_min` (rad), if
    /// `mu(0) >= mu_min`.
    pub mu_ok: Option<(f64, f64)>,
}

impl Analysis {
    /// Analyses the four-bar knee of a (validated) model (an error for a revolute knee,
    /// which has no four-bar).
    pub fn new(model: &Model) -> Result<Analysis> {
        let fb = FourBar::from_params(&model.knee)?;
        let singular = fb
            .singularities()
            .into_iter()
            .map(|s| (s, sample_near(&fb, s.theta)))
            .collect();
        let lim = &model.run.limits;
        Ok(Analysis {
            kind: model.knee.kind,
            fb,
            singular,
            usable: fb.usable_range(),
            joint: (lim.knee_min_deg.to_radians(), lim.knee_max_deg.to_radians()),
            mu_min: model.run.mu_min,
            mu_ok: mu_interval(&fb, model.run.mu_min),
        })
    }

    /// The flexions of the printed curve.
    pub fn thetas(&self, range: CurveRange, step_deg: f64) -> Vec<f64> {
        match range {
            CurveRange::Usable => grid(self.usable.0, self.usable.1, step_deg, true),
            CurveRange::Full => grid(-PI, PI, step_deg, false),
        }
    }

    /// The printed curve: the samples of [`Analysis::thetas`], in order.
    pub fn curve(&self, range: CurveRange, step_deg: f64) -> Vec<Sample> {
        sweep(&self.fb, &self.thetas(range, step_deg))
            .into_iter()
            .flatten()
            .collect()
    }

    /// The summary part of the report.
    pub fn summary(&self, range: CurveRange, step_deg: f64) -> Summary {
        let fb = &self.fb;
        Summary {
            knee: self.kind.name(),
            motor: fb.motor.name(),
            motor_angle: motor_angle_doc(fb.motor),
            lengths_m: Lengths {
                a: fb.a,
                b: fb.b,
                c: fb.c,
                d: fb.d,
            },
            grashof: fb.grashof().describe(),
            singularities: self
                .singular
                .iter()
                .map(|(s, near)| SingularOut {
                    theta_deg: s.theta.to_degrees(),
                    theta_rad: s.theta,
                    kind: s.kind,
                    alpha_deg: near.map(|n| n.alpha.to_degrees()),
                    alpha_rad: near.map(|n| n.alpha),
                })
                .collect(),
            usable_range: Interval::new(self.usable),
            dalpha_dtheta_at_extension: sample(fb, 0.0).map(|s| s.dalpha),
            mu_min: self.mu_min,
            mu_at_least_mu_min: self.mu_ok.map(Interval::new),
            joint_range: Interval::new(self.joint),
            joint_range_is_usable: self.joint.0 > self.usable.0 && self.joint.1 < self.usable.1,
            curve_range: range,
            step_deg,
        }
    }
}

/// Solves the knee at `theta` or, at an assembly limit where it cannot, as close beside it
/// as it assembles.
pub fn sample_near(fb: &FourBar, theta: f64) -> Option<Sample> {
    std::iter::once(0.0)
        .chain([1e-9, 1e-7, 1e-5, 1e-3].into_iter().flat_map(|h| [h, -h]))
        .find_map(|h| sample(fb, theta + h))
}

/// The flexion interval around `theta = 0` where `mu >= mu_min`: a 0.25° scan outward
/// from 0, refined by bisection to 1e-10 rad. `None` if `mu(0) < mu_min`.
pub fn mu_interval(fb: &FourBar, mu_min: f64) -> Option<(f64, f64)> {
    let ok = |t: f64| sample(fb, t).is_some_and(|s| s.mu >= mu_min);
    if !ok(0.0) {
        return None;
    }
    let edge = |dir: f64| -> f64 {
        let h = 0.25f64.to_radians();
        let mut t = 0.0;
        while t + h <= PI {
            if !ok(dir * (t + h)) {
                let (mut a, mut b) = (t, t + h);
                while b - a > 1e-10 {
                    let m = 0.5 * (a + b);
                    if ok(dir * m) {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                return dir * a;
            }
            t += h;
        }
        dir * PI
    };
    Some((edge(-1.0), edge(1.0)))
}

/// What the motor angle is, for the given place (SPEC §3).
pub fn motor_angle_doc(m: MotorPlace) -> &'static str {
    match m {
        MotorPlace::ShinB => {
            "alpha = q_bc - q_shin (motor at B, on the shin, driving the 0.035 bar)"
        }
        MotorPlace::ShinA => {
            "alpha = q_ad - q_shin (motor at A, on the shin, driving the 0.025 bar)"
        }
        MotorPlace::ThighC => "alpha = q_bar(C) - q_thigh (motor at C, on the thigh)",
        MotorPlace::ThighD => "alpha = q_bar(D) - q_thigh (motor at D, on the thigh)",
        MotorPlace::Flexion => "alpha = theta (an ideal motor on the flexion)",
    }
}

/// The four lengths (m).
#[derive(Debug, Clone, Serialize)]
pub struct Lengths {
    /// Shin bar AB.
    pub a: f64,
    /// Moving bar at B.
    pub b: f64,
    /// Thigh bar CD.
    pub c: f64,
    /// Moving bar at A.
    pub d: f64,
}

/// A flexion interval in degrees and radians.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Interval {
    /// Lower end (deg).
    pub lo_deg: f64,
    /// Upper end (deg).
    pub hi_deg: f64,
    /// Lower end (rad).
    pub lo_rad: f64,
    /// Upper end (rad).
    pub hi_rad: f64,
}

impl Interval {
    /// From radians.
    pub fn new((lo, hi): (f64, f64)) -> Interval {
        Interval {
            lo_deg: lo.to_degrees(),
            hi_deg: hi.to_degrees(),
            lo_rad: lo,
            hi_rad: hi,
        }
    }
}

/// A singular flexion, for output.
#[derive(Debug, Clone, Serialize)]
pub struct SingularOut {
    /// Flexion (deg).
    pub theta_deg: f64,
    /// Flexion (rad), as the core computes it.
    pub theta_rad: f64,
    /// Motor dead point or assembly limit.
    pub kind: SingularityKind,
    /// Motor angle there (deg, in (-180, 180]).
    pub alpha_deg: Option<f64>,
    /// Motor angle there (rad).
    pub alpha_rad: Option<f64>,
}

/// The summary of `fbknee fourbar` (the `summary` object of its JSON).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Knee kind.
    pub knee: &'static str,
    /// Motor place.
    pub motor: &'static str,
    /// What the motor angle alpha is.
    pub motor_angle: &'static str,
    /// The four lengths.
    pub lengths_m: Lengths,
    /// Grashof class.
    pub grashof: &'static str,
    /// Singular flexions over the turn.
    pub singularities: Vec<SingularOut>,
    /// Usable flexion range around full extension.
    pub usable_range: Interval,
    /// `d alpha / d theta` at full extension (the motor's torque ratio).
    pub dalpha_dtheta_at_extension: Option<f64>,
    /// The model's `run.mu_min`.
    pub mu_min: f64,
    /// Where `mu >= mu_min` around full extension.
    pub mu_at_least_mu_min: Option<Interval>,
    /// The model's knee joint range.
    pub joint_range: Interval,
    /// Whether the joint range lies inside the usable range.
    pub joint_range_is_usable: bool,
    /// Flexion interval of the curve.
    pub curve_range: CurveRange,
    /// Flexion step of the curve (deg).
    pub step_deg: f64,
}

/// Column names of the curve (JSON keys and CSV header), units in the suffix.
pub const COLUMNS: [&str; 13] = [
    "theta_deg",
    "theta_rad",
    "alpha_deg",
    "alpha_rad",
    "dalpha_dtheta",
    "dtheta_dalpha",
    "mu",
    "beta_deg",
    "beta_rad",
    "icr_x_m",
    "icr_y_m",
    "k_t_x_m",
    "k_t_y_m",
];

/// A sample's values in the order of [`COLUMNS`].
pub fn row(s: &Sample) -> Vec<Option<f64>> {
    vec![
        Some(s.theta.to_degrees()),
        Some(s.theta),
        Some(s.alpha.to_degrees()),
        Some(s.alpha),
        Some(s.dalpha),
        s.dtheta(),
        Some(s.mu),
        Some(s.beta.to_degrees()),
        Some(s.beta),
        s.icr.map(|p| p.x),
        s.icr.map(|p| p.y),
        Some(s.pose.k_t.x),
        Some(s.pose.k_t.y),
    ]
}

/// The report as one JSON value: `summary` and `curve` (one object a sample, keyed by
/// [`COLUMNS`], `null` where a value does not exist or is not finite), as `fbknee fourbar
/// --format json` prints it.
pub fn report_json(summary: &Summary, curve: &[Sample]) -> serde_json::Value {
    let rows: Vec<serde_json::Map<String, serde_json::Value>> = curve
        .iter()
        .map(|s| {
            COLUMNS
                .iter()
                .zip(row(s))
                .map(|(k, v)| {
                    let v = v
                        .filter(|x| x.is_finite())
                        .map_or(serde_json::Value::Null, |x| x.into());
                    (k.to_string(), v)
                })
                .collect()
        })
        .collect();
    serde_json::json!({ "summary": summary, "curve": rows })
}

/// The whole report of the four-bar knee of `model` (`fbknee fourbar --format json`):
/// [`report_json`] of its [`Analysis`] over `range` every `step_deg` degrees.
pub fn fourbar_report(
    model: &Model,
    range: CurveRange,
    step_deg: f64,
) -> Result<serde_json::Value> {
    check_step_deg(step_deg)?;
    let analysis = Analysis::new(model)?;
    Ok(report_json(
        &analysis.summary(range, step_deg),
        &analysis.curve(range, step_deg),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_holds_the_multiples_of_the_step() {
        let g = grid(-0.1, 0.1, 2.0, true);
        let d: Vec<f64> = g.iter().map(|t| t.to_degrees().round()).collect();
        assert_eq!(d, vec![-4.0, -2.0, 0.0, 2.0, 4.0]);
        assert_eq!(grid(-PI, PI, 90.0, false).len(), 5);
    }

    #[test]
    fn the_motor_angle_is_continuous_along_a_sweep() {
        let fb = FourBar::table1(crate::FourBarKind::Crossed);
        let thetas = grid(-PI, PI, 1.0, false);
        for run in sweep(&fb, &thetas) {
            for w in run.windows(2) {
                assert!((w[1].alpha - w[0].alpha).abs() < 0.2);
            }
        }
    }

    #[test]
    fn rows_match_the_columns() {
        let fb = FourBar::table1(crate::FourBarKind::Crossed);
        let s = sample(&fb, 0.1).unwrap();
        assert_eq!(row(&s).len(), COLUMNS.len());
    }

    #[test]
    fn the_report_has_a_summary_and_a_curve_and_checks_its_step() {
        let m = Model::default();
        let r = fourbar_report(&m, CurveRange::Usable, 5.0).unwrap();
        assert!(r["summary"]["usable_range"]["lo_deg"].is_number());
        assert!(!r["curve"].as_array().unwrap().is_empty());
        assert!(fourbar_report(&m, CurveRange::Full, 0.0).is_err());
        assert!(
            fourbar_report(&Model::with_knee(KneeKind::Revolute), CurveRange::Full, 1.0).is_err()
        );
        assert!("half".parse::<CurveRange>().is_err());
    }
}
