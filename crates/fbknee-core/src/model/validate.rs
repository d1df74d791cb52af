//! Validation of a [`Model`]: every number finite, every mass, length and inertia positive
//! and within the bounds below, geometric consistency of the foot, run defaults in range, a
//! four-bar knee that assembles over the knee's whole range of motion, and a walking speed
//! that a gait on this leg accepts.
//!
//! The bounds are stated once, here, and used by `Model::validate` (hence by `fbknee model
//! --check`, by every command and by Python's `Model`), so a model that validates is one
//! that every evaluation takes. They lie far beyond any walking robot; they exist so that no
//! product in the dynamics (masses times squared lengths times squared rates) overflows.

use super::Model;
use crate::error::{Error, Num, Result};
use crate::kinematics::fourbar::FourBar;

/// Largest length of a model (m): segments, foot dimensions, four-bar bars.
pub const MAX_LENGTH: f64 = 100.0;
/// Largest mass of a model (kg).
pub const MAX_MASS: f64 = 1e6;
/// Largest inertia of a model (kg m²).
pub const MAX_INERTIA: f64 = 1e6;
/// Largest gravity (m/s²).
pub const MAX_GRAVITY: f64 = 1e3;
/// Largest friction coefficient.
pub const MAX_FRICTION: f64 = 100.0;
/// Largest torque-template value (`gamma_max` in N m, `k_w` in N m s / rad).
pub const MAX_TORQUE: f64 = 1e9;
/// Largest magnitude of a joint stop (deg).
pub const MAX_JOINT_DEG: f64 = 360.0;
/// Most sample intervals per phase of a model or of a `--samples`/`samples=` choice: the
/// gait's check on a grid four times finer (`GaitEvaluation::fine_max_violation`) must
/// still fit [`crate::gait::MAX_SAMPLES`].
pub const MAX_SAMPLES: usize = crate::gait::MAX_SAMPLES / FINE_GRID_FACTOR;
/// How many times finer the gaits' check grid is ([`crate::gait::physics::CHECK_FACTOR`]).
const FINE_GRID_FACTOR: usize = crate::gait::physics::CHECK_FACTOR;
/// Most worker threads a `--jobs`/`jobs=` may ask for (every command and Python function
/// that takes one).
pub const MAX_JOBS: usize = 1024;

/// A thread count as given (`None`: one per core): 1 to [`MAX_JOBS`], the error naming
/// `field`. The one rule of the CLI's `--jobs` and Python's `jobs=`.
pub fn check_jobs(field: &str, jobs: Option<usize>) -> Result<usize> {
    match jobs {
        Some(0) => Err(Error::invalid(field, 0.0, "at least one thread")),
        Some(n) if n > MAX_JOBS => Err(Error::invalid(
            field,
            n as f64,
            format!("at most {MAX_JOBS} threads"),
        )),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// Checks sample counts per phase (`ss` single support, `ds` double support) against the
/// model's rules: `ss` a positive multiple of 4, `ds` a positive even number, both at most
/// [`MAX_SAMPLES`]. Errors name `ss_field` or `ds_field`.
pub fn check_samples(ss_field: &str, ss: usize, ds_field: &str, ds: usize) -> Result<()> {
    let max = MAX_SAMPLES;
    if ss < 4 || !ss.is_multiple_of(4) || ss > max {
        return Err(Error::invalid(
            ss_field,
            ss as f64,
            format!(
                "must be a positive multiple of 4 (Simpson panels with the mid-phase knot \
                 on a panel boundary), at most {max} (the check grid is 4 times finer)"
            ),
        ));
    }
    if ds < 2 || !ds.is_multiple_of(2) || ds > max {
        return Err(Error::invalid(
            ds_field,
            ds as f64,
            format!(
                "must be a positive even number (Simpson panels), at most {max} (the check \
                 grid is 4 times finer)"
            ),
        ));
    }
    Ok(())
}

/// `x` finite and in `[lo, hi]` (`lo_open`: `(lo, hi]`), `unit` for the message.
fn within(field: &str, x: f64, lo: f64, lo_open: bool, hi: f64, unit: &str) -> Result<()> {
    finite(field, x)?;
    let above = if lo_open { x > lo } else { x >= lo };
    let reason = if !above && lo == 0.0 {
        let what = if lo_open {
            "positive"
        } else {
            "zero or positive"
        };
        format!("must be {what} (and at most {}{unit})", Num(hi))
    } else if !above {
        format!("must be at least {}{unit}", Num(lo))
    } else if x > hi {
        format!("must be at most {}{unit}", Num(hi))
    } else {
        return Ok(());
    };
    Err(Error::invalid(field, x, reason))
}

/// `x` in `(0, hi]`.
fn positive_at_most(field: &str, x: f64, hi: f64, unit: &str) -> Result<()> {
    within(field, x, 0.0, true, hi, unit)
}

fn finite(field: &str, x: f64) -> Result<()> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(field, x, "must be a finite number"))
    }
}

fn positive(field: &str, x: f64) -> Result<()> {
    finite(field, x)?;
    if x > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, x, "must be positive"))
    }
}

impl Model {
    /// The fastest walking speed (m/s) a gait on this model accepts (`Gait::new`'s
    /// bound): a step of twice the leg's reach in gait 2's least single-support time.
    /// Fails only for a knee that cannot be built.
    fn max_speed_mps(&self) -> Result<f64> {
        let reach = crate::kinematics::leg::LegGeometry::new(self)?
            .max_reach()
            .1;
        Ok(2.0 * reach / crate::gait::gait2::MIN_T_SS)
    }

    /// Checks a walking speed (km/h) for this model against the bounds `Gait::new`
    /// applies (compared in m/s as it does): at least [`crate::gait::MIN_SPEED`], at most
    /// a step of twice the leg's reach in gait 2's least single support. The error names
    /// `field`.
    pub fn check_speed_kmh(&self, field: &str, kmh: f64) -> Result<()> {
        positive(field, kmh)?;
        let mps = crate::gait::kmh_to_mps(kmh);
        if mps < crate::gait::MIN_SPEED {
            return Err(Error::invalid(
                field,
                kmh,
                format!(
                    "below the least walking speed, {} m/s ({:.4} km/h)",
                    Num(crate::gait::MIN_SPEED),
                    crate::gait::MIN_SPEED * 3.6
                ),
            ));
        }
        let max = self.max_speed_mps()?;
        if mps > max {
            return Err(Error::invalid(
                field,
                kmh,
                format!(
                    "no step of at most twice the leg's reach ({} knee) lasts {} s at this \
                     speed: at most {:.3} km/h",
                    self.knee.kind,
                    crate::gait::gait2::MIN_T_SS,
                    max * 3.6
                ),
            ));
        }
        Ok(())
    }

    /// Checks the model. The first problem found is returned as a typed error naming the
    /// field by its dotted path in the model file.
    pub fn validate(&self) -> Result<()> {
        positive_at_most("gravity", self.gravity, MAX_GRAVITY, " m/s²")?;
        let f = &self.foot;
        positive_at_most("foot.mass", f.mass, MAX_MASS, " kg")?;
        positive_at_most("foot.inertia", f.inertia, MAX_INERTIA, " kg m²")?;
        positive_at_most("foot.length", f.length, MAX_LENGTH, " m")?;
        positive_at_most("foot.heel_to_ankle", f.heel_to_ankle, MAX_LENGTH, " m")?;
        positive_at_most("foot.ankle_height", f.ankle_height, MAX_LENGTH, " m")?;
        finite("foot.com_forward", f.com_forward)?;
        finite("foot.com_below", f.com_below)?;
        if f.heel_to_ankle >= f.length {
            return Err(Error::invalid(
                "foot.heel_to_ankle",
                f.heel_to_ankle,
                format!("must be shorter than foot.length = {}", Num(f.length)),
            ));
        }
        // The foot's centre of mass lies within its outline (heel to toe, sole to ankle).
        let (back, front) = (-f.heel_to_ankle, f.length - f.heel_to_ankle);
        if !(back..=front).contains(&f.com_forward) {
            return Err(Error::invalid(
                "foot.com_forward",
                f.com_forward,
                format!(
                    "must lie between the heel and the toe: in [{}, {}] m",
                    Num(back),
                    Num(front)
                ),
            ));
        }
        if !(0.0..=f.ankle_height).contains(&f.com_below) {
            return Err(Error::invalid(
                "foot.com_below",
                f.com_below,
                format!(
                    "must lie between the ankle and the sole: in [0, {}] m",
                    Num(f.ankle_height)
                ),
            ));
        }
        for (name, s) in [
            ("shin", &self.shin),
            ("thigh", &self.thigh),
            ("trunk", &self.trunk),
        ] {
            positive_at_most(&format!("{name}.mass"), s.mass, MAX_MASS, " kg")?;
            positive_at_most(&format!("{name}.inertia"), s.inertia, MAX_INERTIA, " kg m²")?;
            positive_at_most(&format!("{name}.length"), s.length, MAX_LENGTH, " m")?;
            finite(&format!("{name}.com"), s.com)?;
            if !(0.0..=s.length).contains(&s.com) {
                return Err(Error::invalid(
                    format!("{name}.com"),
                    s.com,
                    format!(
                        "the centre of mass of a straight segment lies on it: in [0, {}] m \
                         ({name}.length)",
                        Num(s.length)
                    ),
                ));
            }
        }
        let k = &self.knee;
        within(
            "knee.revolute_point_mass",
            k.revolute_point_mass,
            0.0,
            false,
            MAX_MASS,
            " kg",
        )?;
        if k.kind.is_four_bar() {
            for (n, x) in [
                ("knee.a", k.a),
                ("knee.b", k.b),
                ("knee.c", k.c),
                ("knee.d", k.d),
            ] {
                positive_at_most(n, x, MAX_LENGTH, " m")?;
            }
            positive_at_most("knee.mass_b", k.mass_b, MAX_MASS, " kg")?;
            positive_at_most("knee.mass_d", k.mass_d, MAX_MASS, " kg")?;
        } else {
            // Revolute models ignore the bars, but a file must still hold numbers.
            for (n, x) in [
                ("knee.a", k.a),
                ("knee.b", k.b),
                ("knee.c", k.c),
                ("knee.d", k.d),
                ("knee.mass_b", k.mass_b),
                ("knee.mass_d", k.mass_d),
            ] {
                finite(n, x)?;
            }
        }
        let r = &self.run;
        positive("run.speed_kmh", r.speed_kmh)?;
        positive_at_most("run.friction", r.friction, MAX_FRICTION, "")?;
        within("run.clearance", r.clearance, 0.0, false, MAX_LENGTH, " m")?;
        finite("run.mu_min", r.mu_min)?;
        if !(0.0..1.0).contains(&r.mu_min) {
            return Err(Error::invalid("run.mu_min", r.mu_min, "must lie in [0, 1)"));
        }
        check_samples(
            "run.samples_single_support",
            r.samples_single_support,
            "run.samples_double_support",
            r.samples_double_support,
        )?;
        let l = &r.limits;
        positive_at_most("run.limits.ankle_deg", l.ankle_deg, MAX_JOINT_DEG, "°")?;
        for (n, x) in [
            ("run.limits.knee_min_deg", l.knee_min_deg),
            ("run.limits.knee_max_deg", l.knee_max_deg),
            ("run.limits.hip_min_deg", l.hip_min_deg),
            ("run.limits.hip_max_deg", l.hip_max_deg),
        ] {
            within(n, x, -MAX_JOINT_DEG, false, MAX_JOINT_DEG, "°")?;
        }
        if l.knee_max_deg <= l.knee_min_deg {
            return Err(Error::invalid(
                "run.limits.knee_max_deg",
                l.knee_max_deg,
                format!(
                    "must exceed run.limits.knee_min_deg = {}",
                    Num(l.knee_min_deg)
                ),
            ));
        }
        if l.knee_max_deg - l.knee_min_deg >= 360.0 {
            return Err(Error::invalid(
                "run.limits.knee_max_deg",
                l.knee_max_deg,
                "the knee range must be shorter than a full turn",
            ));
        }
        if l.hip_max_deg <= l.hip_min_deg {
            return Err(Error::invalid(
                "run.limits.hip_max_deg",
                l.hip_max_deg,
                format!(
                    "must exceed run.limits.hip_min_deg = {}",
                    Num(l.hip_min_deg)
                ),
            ));
        }
        positive_at_most(
            "run.torque.gamma_max",
            r.torque.gamma_max,
            MAX_TORQUE,
            " N m",
        )?;
        within(
            "run.torque.k_w",
            r.torque.k_w,
            0.0,
            false,
            MAX_TORQUE,
            " N m s/rad",
        )?;
        if k.kind.is_four_bar() {
            let name = |e: Error| match e {
                Error::CannotAssemble {
                    theta, theta_deg, ..
                } => Error::CannotAssemble {
                    what: format!(
                        "the {} four-bar knee (knee.a = {}, knee.b = {}, knee.c = {}, knee.d = {})",
                        k.kind, k.a, k.b, k.c, k.d
                    ),
                    theta,
                    theta_deg,
                },
                other => other,
            };
            let fb = FourBar::from_params(k).map_err(name)?;
            fb.check_range(l.knee_min_deg.to_radians(), l.knee_max_deg.to_radians())
                .map_err(name)?;
        }
        self.check_speed_kmh("run.speed_kmh", r.speed_kmh)?;
        if let Some(c) = &self.codesign {
            c.validate()?;
        }
        Ok(())
    }
}
