//! Validation of a [`Model`]: every number finite, every mass, length and inertia positive,
//! geometric consistency of the foot, run defaults in range, and a four-bar knee that
//! assembles over the knee's whole range of motion.

use super::Model;
use crate::error::{Error, Result};
use crate::kinematics::fourbar::FourBar;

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

fn non_negative(field: &str, x: f64) -> Result<()> {
    finite(field, x)?;
    if x >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, x, "must be zero or positive"))
    }
}

impl Model {
    /// Checks the model. The first problem found is returned as a typed error naming the
    /// field by its dotted path in the model file.
    pub fn validate(&self) -> Result<()> {
        positive("gravity", self.gravity)?;
        let f = &self.foot;
        positive("foot.mass", f.mass)?;
        positive("foot.inertia", f.inertia)?;
        positive("foot.length", f.length)?;
        positive("foot.heel_to_ankle", f.heel_to_ankle)?;
        positive("foot.ankle_height", f.ankle_height)?;
        finite("foot.com_forward", f.com_forward)?;
        finite("foot.com_below", f.com_below)?;
        if f.heel_to_ankle >= f.length {
            return Err(Error::invalid(
                "foot.heel_to_ankle",
                f.heel_to_ankle,
                format!("must be shorter than foot.length = {}", f.length),
            ));
        }
        // The foot's centre of mass lies within its outline (heel to toe, sole to ankle).
        let (back, front) = (-f.heel_to_ankle, f.length - f.heel_to_ankle);
        if !(back..=front).contains(&f.com_forward) {
            return Err(Error::invalid(
                "foot.com_forward",
                f.com_forward,
                format!("must lie between the heel and the toe: in [{back}, {front}] m"),
            ));
        }
        if !(0.0..=f.ankle_height).contains(&f.com_below) {
            return Err(Error::invalid(
                "foot.com_below",
                f.com_below,
                format!(
                    "must lie between the ankle and the sole: in [0, {}] m",
                    f.ankle_height
                ),
            ));
        }
        for (name, s) in [
            ("shin", &self.shin),
            ("thigh", &self.thigh),
            ("trunk", &self.trunk),
        ] {
            positive(&format!("{name}.mass"), s.mass)?;
            positive(&format!("{name}.inertia"), s.inertia)?;
            positive(&format!("{name}.length"), s.length)?;
            finite(&format!("{name}.com"), s.com)?;
            if !(0.0..=s.length).contains(&s.com) {
                return Err(Error::invalid(
                    format!("{name}.com"),
                    s.com,
                    format!(
                        "the centre of mass of a straight segment lies on it: in [0, {}] m \
                         ({name}.length)",
                        s.length
                    ),
                ));
            }
        }
        let k = &self.knee;
        non_negative("knee.revolute_point_mass", k.revolute_point_mass)?;
        if k.kind.is_four_bar() {
            positive("knee.a", k.a)?;
            positive("knee.b", k.b)?;
            positive("knee.c", k.c)?;
            positive("knee.d", k.d)?;
            positive("knee.mass_b", k.mass_b)?;
            positive("knee.mass_d", k.mass_d)?;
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
        positive("run.friction", r.friction)?;
        non_negative("run.clearance", r.clearance)?;
        finite("run.mu_min", r.mu_min)?;
        if !(0.0..1.0).contains(&r.mu_min) {
            return Err(Error::invalid("run.mu_min", r.mu_min, "must lie in [0, 1)"));
        }
        let max = crate::gait::MAX_SAMPLES;
        let ss = r.samples_single_support;
        if ss < 4 || !ss.is_multiple_of(4) || ss > max {
            return Err(Error::invalid(
                "run.samples_single_support",
                ss as f64,
                format!(
                    "must be a positive multiple of 4 (Simpson panels with the mid-phase knot \
                     on a panel boundary), at most {max}"
                ),
            ));
        }
        let ds = r.samples_double_support;
        if ds < 2 || !ds.is_multiple_of(2) || ds > max {
            return Err(Error::invalid(
                "run.samples_double_support",
                ds as f64,
                format!("must be a positive even number (Simpson panels), at most {max}"),
            ));
        }
        let l = &r.limits;
        positive("run.limits.ankle_deg", l.ankle_deg)?;
        finite("run.limits.knee_min_deg", l.knee_min_deg)?;
        finite("run.limits.knee_max_deg", l.knee_max_deg)?;
        finite("run.limits.hip_min_deg", l.hip_min_deg)?;
        finite("run.limits.hip_max_deg", l.hip_max_deg)?;
        if l.knee_max_deg <= l.knee_min_deg {
            return Err(Error::invalid(
                "run.limits.knee_max_deg",
                l.knee_max_deg,
                format!("must exceed run.limits.knee_min_deg = {}", l.knee_min_deg),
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
                format!("must exceed run.limits.hip_min_deg = {}", l.hip_min_deg),
            ));
        }
        positive("run.torque.gamma_max", r.torque.gamma_max)?;
        non_negative("run.torque.k_w", r.torque.k_w)?;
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
        Ok(())
    }
}
