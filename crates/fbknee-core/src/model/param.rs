//! The model parameters the kernel differentiates with respect to ([`ModelParam`]): the
//! four-bar's lengths and bar masses, and the segments' masses. Each is one field of a
//! [`Model`]; a derivative with respect to it holds every other field fixed (a segment's
//! inertia stays as given when its mass moves; a bar's inertia `m l² / 12` follows both
//! its mass and its length, as it is derived from them, docs/MODEL.md).

use serde::{Deserialize, Serialize};

use super::Model;
use crate::error::{Error, Result};

/// A differentiable model parameter (a field of [`Model`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelParam {
    /// `knee.a`, the shin bar AB (m).
    #[serde(rename = "knee.a")]
    KneeA,
    /// `knee.b`, the moving bar at B (m).
    #[serde(rename = "knee.b")]
    KneeB,
    /// `knee.c`, the thigh bar CD (m).
    #[serde(rename = "knee.c")]
    KneeC,
    /// `knee.d`, the moving bar at A (m).
    #[serde(rename = "knee.d")]
    KneeD,
    /// `knee.mass_b`, the `b` bar's mass (kg).
    #[serde(rename = "knee.mass_b")]
    BarMassB,
    /// `knee.mass_d`, the `d` bar's mass (kg).
    #[serde(rename = "knee.mass_d")]
    BarMassD,
    /// `foot.mass` (kg).
    #[serde(rename = "foot.mass")]
    FootMass,
    /// `shin.mass` (kg).
    #[serde(rename = "shin.mass")]
    ShinMass,
    /// `thigh.mass` (kg).
    #[serde(rename = "thigh.mass")]
    ThighMass,
    /// `trunk.mass` (kg).
    #[serde(rename = "trunk.mass")]
    TrunkMass,
}

impl ModelParam {
    /// Every parameter, in a fixed order.
    pub const ALL: [ModelParam; 10] = [
        ModelParam::KneeA,
        ModelParam::KneeB,
        ModelParam::KneeC,
        ModelParam::KneeD,
        ModelParam::BarMassB,
        ModelParam::BarMassD,
        ModelParam::FootMass,
        ModelParam::ShinMass,
        ModelParam::ThighMass,
        ModelParam::TrunkMass,
    ];

    /// The four-bar's lengths `a, b, c, d`.
    pub const LENGTHS: [ModelParam; 4] = [
        ModelParam::KneeA,
        ModelParam::KneeB,
        ModelParam::KneeC,
        ModelParam::KneeD,
    ];

    /// The field's path in a model file (`knee.a`, `shin.mass`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ModelParam::KneeA => "knee.a",
            ModelParam::KneeB => "knee.b",
            ModelParam::KneeC => "knee.c",
            ModelParam::KneeD => "knee.d",
            ModelParam::BarMassB => "knee.mass_b",
            ModelParam::BarMassD => "knee.mass_d",
            ModelParam::FootMass => "foot.mass",
            ModelParam::ShinMass => "shin.mass",
            ModelParam::ThighMass => "thigh.mass",
            ModelParam::TrunkMass => "trunk.mass",
        }
    }

    /// Whether the parameter belongs to the four-bar (meaningless for a revolute knee).
    pub fn is_four_bar(self) -> bool {
        matches!(
            self,
            ModelParam::KneeA
                | ModelParam::KneeB
                | ModelParam::KneeC
                | ModelParam::KneeD
                | ModelParam::BarMassB
                | ModelParam::BarMassD
        )
    }

    fn field(self, m: &mut Model) -> &mut f64 {
        match self {
            ModelParam::KneeA => &mut m.knee.a,
            ModelParam::KneeB => &mut m.knee.b,
            ModelParam::KneeC => &mut m.knee.c,
            ModelParam::KneeD => &mut m.knee.d,
            ModelParam::BarMassB => &mut m.knee.mass_b,
            ModelParam::BarMassD => &mut m.knee.mass_d,
            ModelParam::FootMass => &mut m.foot.mass,
            ModelParam::ShinMass => &mut m.shin.mass,
            ModelParam::ThighMass => &mut m.thigh.mass,
            ModelParam::TrunkMass => &mut m.trunk.mass,
        }
    }

    /// The parameter's value in `m`.
    pub fn value(self, m: &Model) -> f64 {
        match self {
            ModelParam::KneeA => m.knee.a,
            ModelParam::KneeB => m.knee.b,
            ModelParam::KneeC => m.knee.c,
            ModelParam::KneeD => m.knee.d,
            ModelParam::BarMassB => m.knee.mass_b,
            ModelParam::BarMassD => m.knee.mass_d,
            ModelParam::FootMass => m.foot.mass,
            ModelParam::ShinMass => m.shin.mass,
            ModelParam::ThighMass => m.thigh.mass,
            ModelParam::TrunkMass => m.trunk.mass,
        }
    }

    /// `m` with this parameter set to `v` (not validated: see [`Model::validate`]).
    pub fn set(self, m: &mut Model, v: f64) {
        *self.field(m) = v;
    }

    /// The direction of this parameter among `seeds` (its index), if it is seeded.
    pub fn direction(self, seeds: &[ModelParam]) -> Option<usize> {
        seeds.iter().position(|s| *s == self)
    }
}

impl std::fmt::Display for ModelParam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ModelParam {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        ModelParam::ALL
            .into_iter()
            .find(|p| p.name() == t)
            .ok_or_else(|| Error::UnknownOption {
                what: "model parameter".into(),
                value: s.into(),
                expected: ModelParam::ALL.map(|p| p.name()).join(", "),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_set_reads_back() {
        let mut m = Model::default();
        for p in ModelParam::ALL {
            assert_eq!(p.name().parse::<ModelParam>().unwrap(), p);
            let v = p.value(&m) * 1.25;
            p.set(&mut m, v);
            assert_eq!(p.value(&m), v);
        }
        assert!("knee.e".parse::<ModelParam>().is_err());
    }
}
