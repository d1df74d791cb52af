//! Gait records read back: the serde helpers that let
//! [`GaitRecord`](crate::gait::GaitRecord) (its samples, impacts and constraint names)
//! deserialise from the JSON it serialises to, and [`result_from_json`], the one reader of
//! the result files of `fbknee evaluate --out` (record in `record`) and `fbknee optimize
//! --out` (record in `result.record`), with their model, checked against each other.
//!
//! The record holds names as `&'static str` (phases, impact and contact kinds): reading
//! one back maps it onto the known names, and an unknown name is an error. A float that
//! JSON wrote as `null` (serde's NaN or infinity) reads back as the record means it
//! (`max_violation_fine`: `+inf`, the finer grid could not be assembled).

use serde::{Deserialize, Deserializer};

use crate::dynamics::Biped;
use crate::error::{Error, Result};
use crate::gait::{ConstraintInfo, GaitImpact, GaitRecord, Sample};
use crate::impact::{ContactImpulse, Impact, ImpactValidity};
use crate::model::Model;

/// The phases a constraint may belong to (`ConstraintInfo::phase`).
pub const CONSTRAINT_PHASES: [&str; 6] =
    ["ds", "ss", "toe_impact", "heel_impact", "impact", "gait"];

/// The phases of a sample (`Sample::phase`).
pub const SAMPLE_PHASES: [&str; 2] = ["ds", "ss"];

/// The impacts of a gait (`GaitImpact::name`).
pub const IMPACT_NAMES: [&str; 3] = ["flat", "toe", "heel"];

/// The kinds of a contact (`ContactImpulse::kind`).
pub const CONTACT_KINDS: [&str; 3] = ["flat", "heel", "toe"];

/// The one of `known` that equals `s` (an error naming them otherwise).
fn known_str(
    what: &str,
    s: &str,
    known: &'static [&'static str],
) -> std::result::Result<&'static str, String> {
    known.iter().copied().find(|k| *k == s).ok_or_else(|| {
        format!(
            "unknown {what} {:?}, expected one of: {}",
            crate::error::Cut(s),
            known.join(", ")
        )
    })
}

/// A number, or `null` (how JSON writes infinity) read back as `+inf`.
pub fn number_or_infinity<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

// The record's types hold their names as `&'static str`, which serde's derive can only
// borrow from the input (its `Deserialize` would then exist for `'static` input only);
// so each implements `Deserialize` here, through a twin with owned names (private to this
// reader) whose names are mapped onto the known ones. The twins follow the record's fields
// one for one.

/// `Deserialize` for a record type `$t` through its twin `$twin` (`TryFrom<$twin>`).
macro_rules! deserialize_through {
    ($t:ty, $twin:ty) => {
        impl<'de> Deserialize<'de> for $t {
            fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
                <$t>::try_from(<$twin>::deserialize(d)?).map_err(serde::de::Error::custom)
            }
        }
    };
}

deserialize_through!(ConstraintInfo, ConstraintInfoIn);
deserialize_through!(Sample, SampleIn);
deserialize_through!(GaitImpact, GaitImpactIn);

/// [`ConstraintInfo`] as read.
#[derive(Deserialize)]
struct ConstraintInfoIn {
    name: String,
    phase: String,
    time: f64,
}

impl TryFrom<ConstraintInfoIn> for ConstraintInfo {
    type Error = String;

    fn try_from(c: ConstraintInfoIn) -> std::result::Result<Self, String> {
        Ok(ConstraintInfo {
            name: c.name,
            phase: known_str("constraint phase", &c.phase, &CONSTRAINT_PHASES)?,
            time: c.time,
        })
    }
}

/// [`Sample`] as read.
#[derive(Deserialize)]
struct SampleIn {
    t: f64,
    phase: String,
    x: Vec<f64>,
    xd: Vec<f64>,
    xdd: Vec<f64>,
    torques: [f64; 6],
    joint_speeds: [f64; 6],
    reaction: Vec<f64>,
    zmp_x: Option<f64>,
    com: [f64; 2],
    hip: [f64; 2],
    kinetic: f64,
    potential: f64,
}

impl TryFrom<SampleIn> for Sample {
    type Error = String;

    fn try_from(s: SampleIn) -> std::result::Result<Self, String> {
        Ok(Sample {
            t: s.t,
            phase: known_str("sample phase", &s.phase, &SAMPLE_PHASES)?,
            x: s.x,
            xd: s.xd,
            xdd: s.xdd,
            torques: s.torques,
            joint_speeds: s.joint_speeds,
            reaction: s.reaction,
            zmp_x: s.zmp_x,
            com: s.com,
            hip: s.hip,
            kinetic: s.kinetic,
            potential: s.potential,
        })
    }
}

/// [`ContactImpulse`] as read.
#[derive(Deserialize)]
struct ContactImpulseIn {
    kind: String,
    leg: usize,
    impulse: Vec<f64>,
    cop_x: Option<f64>,
}

/// [`ImpactValidity`] as read.
#[derive(Deserialize)]
struct ImpactValidityIn {
    normal_impulse_positive: bool,
    friction_cone: bool,
    cop_inside_foot: bool,
    leaving_upwards: bool,
}

/// [`Impact`] as read.
#[derive(Deserialize)]
struct ImpactIn {
    xd_plus: Vec<f64>,
    loop_impulses: Vec<f64>,
    contacts: Vec<ContactImpulseIn>,
    kinetic: [f64; 2],
    foot_vy_plus: [[f64; 2]; 2],
    validity: ImpactValidityIn,
}

/// [`GaitImpact`] as read.
#[derive(Deserialize)]
struct GaitImpactIn {
    name: String,
    t: f64,
    x: Vec<f64>,
    xd_minus: Vec<f64>,
    impact: ImpactIn,
}

impl TryFrom<GaitImpactIn> for GaitImpact {
    type Error = String;

    fn try_from(g: GaitImpactIn) -> std::result::Result<Self, String> {
        let i = g.impact;
        let contacts = i
            .contacts
            .into_iter()
            .map(|c| {
                Ok(ContactImpulse {
                    kind: known_str("contact kind", &c.kind, &CONTACT_KINDS)?,
                    leg: c.leg,
                    impulse: c.impulse,
                    cop_x: c.cop_x,
                })
            })
            .collect::<std::result::Result<Vec<_>, String>>()?;
        let v = i.validity;
        Ok(GaitImpact {
            name: known_str("impact", &g.name, &IMPACT_NAMES)?,
            t: g.t,
            x: g.x,
            xd_minus: g.xd_minus,
            impact: Impact {
                xd_plus: i.xd_plus,
                loop_impulses: i.loop_impulses,
                contacts,
                kinetic: i.kinetic,
                foot_vy_plus: i.foot_vy_plus,
                validity: ImpactValidity {
                    normal_impulse_positive: v.normal_impulse_positive,
                    friction_cone: v.friction_cone,
                    cop_inside_foot: v.cop_inside_foot,
                    leaving_upwards: v.leaving_upwards,
                },
            },
        })
    }
}

/// A gait read from a result file: its model and its full record.
#[derive(Debug, Clone)]
pub struct GaitResult {
    /// 1 or 2.
    pub gait: u8,
    /// Knee kind's name.
    pub knee: String,
    /// Walking speed (km/h).
    pub speed_kmh: f64,
    /// The model the gait was computed with (validated).
    pub model: Model,
    /// The record.
    pub record: GaitRecord,
}

impl GaitRecord {
    /// Checks a record read back against the model it claims, field by field (the message
    /// names the field's path): gait 1 or 2 and its knee the model's; a finite positive
    /// speed; a finite positive step length, the step's duration that length over the
    /// speed; at least two samples, each of a known phase with `x`, `xd` and `xdd` of the
    /// model's size and finite, times finite, in order and within the step; the impacts of
    /// the gait (one for gait 1, two for gait 2) with states of the model's size.
    pub fn check_against(&self, biped: &Biped) -> std::result::Result<(), String> {
        let n = biped.n();
        let model_knee = biped.model().knee.kind;
        if self.gait != 1 && self.gait != 2 {
            return Err(format!("gait = {}: a gait is 1 or 2", self.gait));
        }
        if self.knee != model_knee.name() {
            return Err(format!(
                "knee = {:?}: the file's model has a {} knee",
                crate::error::Cut(&self.knee),
                model_knee.name()
            ));
        }
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return Err(format!("speed = {}: not a walking speed", self.speed));
        }
        biped
            .model()
            .check_speed_kmh("speed", self.speed * 3.6)
            .map_err(|e| e.to_string())?;
        if !(self.step_length.is_finite() && self.step_length > 0.0) {
            return Err(format!("step_length {} is not a length", self.step_length));
        }
        let dur = self.step_length / self.speed;
        if !(self.duration.is_finite() && (self.duration - dur).abs() <= 1e-9 * dur.max(1.0)) {
            return Err(format!(
                "duration = {}: a step of {} m at {} m/s lasts {dur} s",
                self.duration, self.step_length, self.speed
            ));
        }
        if self.samples.len() < 2 {
            return Err("the record has fewer than two samples".into());
        }
        let mut last_t = f64::NEG_INFINITY;
        for (i, s) in self.samples.iter().enumerate() {
            for (field, v) in [("x", &s.x), ("xd", &s.xd), ("xdd", &s.xdd)] {
                if v.len() != n {
                    return Err(format!(
                        "samples[{i}].{field} has {} values, the model's {} knee has {n} coordinates",
                        v.len(),
                        model_knee
                    ));
                }
                if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                    return Err(format!("samples[{i}].{field}[{j}] is not finite"));
                }
            }
            if !s.t.is_finite() || s.t < last_t {
                return Err(format!(
                    "samples[{i}].t = {}: times must be finite and in order",
                    s.t
                ));
            }
            if s.t < -1e-9 * dur || s.t > dur * (1.0 + 1e-9) {
                return Err(format!(
                    "samples[{i}].t = {}: outside the step [0, {dur}] s",
                    s.t
                ));
            }
            if self.gait == 1 && s.phase != "ss" {
                return Err(format!(
                    "samples[{i}].phase = {:?}: gait 1 has single support only",
                    s.phase
                ));
            }
            last_t = s.t;
        }
        let (t0, t1) = (self.samples[0].t, last_t);
        if t0.abs() > 1e-9 * dur || (t1 - dur).abs() > 1e-9 * dur.max(1.0) {
            return Err(format!(
                "samples: times from {t0} to {t1} s, the step lasts from 0 to {dur} s"
            ));
        }
        if self.gait == 2 && !self.samples.iter().any(|s| s.phase == "ds") {
            return Err("gait 2's record has no double-support sample".into());
        }
        let want = if self.gait == 1 { 1 } else { 2 };
        if self.impacts.len() != want {
            return Err(format!(
                "impacts: {} of them, gait {} has {want}",
                self.impacts.len(),
                self.gait
            ));
        }
        for (i, imp) in self.impacts.iter().enumerate() {
            for (field, v) in [
                ("x", &imp.x),
                ("xd_minus", &imp.xd_minus),
                ("impact.xd_plus", &imp.impact.xd_plus),
            ] {
                if v.len() != n {
                    return Err(format!(
                        "impacts[{i}].{field} has {} values, the model has {n} coordinates",
                        v.len()
                    ));
                }
                if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                    return Err(format!("impacts[{i}].{field}[{j}] is not finite"));
                }
            }
        }
        Ok(())
    }
}

/// Reads the text of a result file named `name` (`evaluate --out`: the record in
/// `record`; `optimize --out`: in `result.record`; both with `model`). A file that is not
/// such a result, or whose record does not fit its model, is an [`Error::BadFile`]; a
/// model that does not validate is the model's own error (the caller names the file).
pub fn result_from_json(name: &str, text: &str) -> Result<GaitResult> {
    let bad = |msg: String| Error::BadFile {
        path: name.to_string(),
        message: msg,
    };
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let not_result = || {
        bad(
            "not a result file of `fbknee optimize` or `fbknee evaluate --out` (it needs \
             `model` and `result.record` or `record`)"
                .into(),
        )
    };
    let obj = value.as_object().ok_or_else(not_result)?;
    let record_value = obj
        .get("result")
        .and_then(|r| r.get("record"))
        .or_else(|| obj.get("record"))
        .ok_or_else(not_result)?;
    let model_value = obj.get("model").ok_or_else(not_result)?;
    let model: Model = crate::model::parse_json_value(model_value)
        .map_err(|e| bad(format!("`model` is not a model: {e}")))?;
    model.validate()?;
    let record: GaitRecord = crate::model::parse_json_value(record_value)
        .map_err(|e| bad(format!("the record cannot be read: {e}")))?;
    let biped = Biped::new(&model)?;
    record.check_against(&biped).map_err(bad)?;
    Ok(GaitResult {
        gait: record.gait,
        knee: record.knee.clone(),
        speed_kmh: record.speed * 3.6,
        model,
        record,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{initial::initial_guess, Gait, GaitKind};

    #[test]
    fn records_of_both_gaits_read_back_as_written() {
        for kind in [GaitKind::One, GaitKind::Two] {
            let g = Gait::new(&Model::default(), kind, 0.6)
                .unwrap()
                .with_ss_samples(8)
                .unwrap();
            let r = g.evaluate(&initial_guess(&g).unwrap(), true).unwrap();
            let rec = r.record.unwrap();
            let text = serde_json::to_string(&rec).unwrap();
            let back: GaitRecord = serde_json::from_str(&text).unwrap();
            assert_eq!(serde_json::to_string(&back).unwrap(), text);
            assert_eq!(back.constraints, rec.constraints);
            assert_eq!(back.impacts.len(), rec.impacts.len());
        }
    }

    #[test]
    fn unknown_names_are_refused() {
        let e = serde_json::from_str::<crate::gait::ConstraintInfo>(
            r#"{"name": "x", "phase": "flight", "time": 0.0}"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("flight"), "{e}");
    }
}
