//! The robot model as data: every parameter of paper Table 1 (with SPEC §2's reading), the
//! knee's kind and motor place, and the run defaults of SPEC §10. Loaded from TOML or JSON
//! ([`Model::from_file`]), validated ([`Model::validate`]), built in ([`Model::default`]).

mod file;
pub use file::{
    not_replaceable, parse_json, parse_json_value, read_input, temp_path, write_atomic, Format,
    MAX_INPUT_BYTES,
};
mod param;
pub use param::ModelParam;
mod validate;
pub use validate::{
    check_jobs, check_samples, MAX_FRICTION, MAX_GRAVITY, MAX_INERTIA, MAX_JOBS, MAX_JOINT_DEG,
    MAX_LENGTH, MAX_MASS, MAX_SAMPLES, MAX_TORQUE,
};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The kind of knee joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KneeKind {
    /// Crossed four-bar (the paper's design; bars cross like the cruciate ligaments).
    Crossed,
    /// Open (non-crossed) four-bar with the same four lengths.
    Open,
    /// A plain revolute knee (the paper's baseline): no bars, `K_t = K_s`.
    Revolute,
}

impl KneeKind {
    /// All kinds, in a fixed order.
    pub const ALL: [KneeKind; 3] = [KneeKind::Crossed, KneeKind::Open, KneeKind::Revolute];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            KneeKind::Crossed => "crossed",
            KneeKind::Open => "open",
            KneeKind::Revolute => "revolute",
        }
    }

    /// Whether this kind has a four-bar linkage.
    pub fn is_four_bar(self) -> bool {
        !matches!(self, KneeKind::Revolute)
    }
}

impl std::fmt::Display for KneeKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for KneeKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        KneeKind::ALL
            .into_iter()
            .find(|k| k.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| Error::UnknownOption {
                what: "knee kind".into(),
                value: s.into(),
                expected: "crossed, open, revolute".into(),
            })
    }
}

/// Where the four-bar knee's motor sits (SPEC §3). Its joint variable is the angle of a
/// moving bar relative to the body it is mounted on (`q_bar - q_body`), or the flexion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotorPlace {
    /// At B, between the shin and the 0.035 bar: `alpha = q_bc - q_shin` (default).
    ShinB,
    /// At A, between the shin and the 0.025 bar: `q_ad - q_shin`.
    ShinA,
    /// At C, between the thigh and the bar ending at C: `q_bar(C) - q_thigh`.
    ThighC,
    /// At D, between the thigh and the bar ending at D: `q_bar(D) - q_thigh`.
    ThighD,
    /// An ideal torque on the flexion `theta` itself (for studies).
    Flexion,
}

impl MotorPlace {
    /// All places, in a fixed order.
    pub const ALL: [MotorPlace; 5] = [
        MotorPlace::ShinB,
        MotorPlace::ShinA,
        MotorPlace::ThighC,
        MotorPlace::ThighD,
        MotorPlace::Flexion,
    ];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            MotorPlace::ShinB => "shin_b",
            MotorPlace::ShinA => "shin_a",
            MotorPlace::ThighC => "thigh_c",
            MotorPlace::ThighD => "thigh_d",
            MotorPlace::Flexion => "flexion",
        }
    }
}

impl std::fmt::Display for MotorPlace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for MotorPlace {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        MotorPlace::ALL
            .into_iter()
            .find(|k| k.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| Error::UnknownOption {
                what: "motor place".into(),
                value: s.into(),
                expected: "shin_b, shin_a, thigh_c, thigh_d, flexion".into(),
            })
    }
}

/// The foot (SPEC §2): a rigid body whose frame has its origin at the ankle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Foot {
    /// Mass (kg). Table 1: 0.678.
    pub mass: f64,
    /// Inertia about the CoM (kg m²). Table 1: 0.002.
    pub inertia: f64,
    /// `L_p`, heel to toe (m). Table 1: 0.207.
    pub length: f64,
    /// `l_p`, heel to ankle, horizontal (m). Table 1: 0.072.
    pub heel_to_ankle: f64,
    /// `H_p`, ankle height above the sole (m). Table 1: 0.059.
    pub ankle_height: f64,
    /// `s_px`, CoM ahead of the ankle (m). Table 1: 0.0135.
    pub com_forward: f64,
    /// `s_py`, CoM below the ankle (m). Table 1: 0.0321.
    pub com_below: f64,
}

/// A leg segment or the trunk: mass, length, inertia and where its CoM sits on its axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Mass (kg).
    pub mass: f64,
    /// Inertia about the CoM (kg m²).
    pub inertia: f64,
    /// Length (m): shin ankle→K_s, thigh K_t→hip, trunk hip→top (drawing only).
    pub length: f64,
    /// CoM distance on the segment axis (m): shin below K_s, thigh below the hip, trunk
    /// above the hip.
    pub com: f64,
}

/// The knee: kind, motor place, four-bar lengths and bar masses (SPEC §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KneeParams {
    /// `crossed` (default), `open` or `revolute`.
    pub kind: KneeKind,
    /// Motor place, see [`MotorPlace`] (default `shin_b`). Ignored for revolute knees.
    pub motor: MotorPlace,
    /// Shin bar AB (m), perpendicular to the shin, midpoint K_s. Table 1: 0.029.
    pub a: f64,
    /// Moving bar at B (m). Table 1: 0.035.
    pub b: f64,
    /// Thigh bar CD (m), perpendicular to the thigh, midpoint K_t. Table 1: 0.015.
    pub c: f64,
    /// Moving bar at A (m). Table 1: 0.025.
    pub d: f64,
    /// Mass of the bar of length `b` (kg), a uniform rod. Table 1: 0.3.
    pub mass_b: f64,
    /// Mass of the bar of length `d` (kg), a uniform rod. Table 1: 0.3.
    pub mass_d: f64,
    /// Point mass added at a revolute knee, for a mass-matched comparison (kg). Default 0.
    #[serde(default)]
    pub revolute_point_mass: f64,
}

/// Joint stops (degrees), SPEC §10.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Ankle `|q_foot - q_shin|` limit (deg). Default 45.
    pub ankle_deg: f64,
    /// Minimum knee flexion (deg). Default 0.
    pub knee_min_deg: f64,
    /// Maximum knee flexion (deg). Default 100.
    pub knee_max_deg: f64,
    /// Minimum hip angle `q_thigh - q_trunk` (deg). Default -60.
    pub hip_min_deg: f64,
    /// Maximum hip angle (deg). Default 90.
    pub hip_max_deg: f64,
}

/// Motor torque–speed template `|Gamma| <= gamma_max - k_w |omega|`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueTemplate {
    /// Stall torque (N m). Default 150.
    pub gamma_max: f64,
    /// Speed slope (N m s / rad). Default 10.
    pub k_w: f64,
}

/// How gait 2's heel strike enters the constraints (docs/MODEL.md, "Gait 2's heel strike").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HeelStrike {
    /// SPEC §10's seven rows: the stance foot's flat impulse in its friction cone with its
    /// CoP under the foot, the landing heel's impulse in its cone, the heel approaching the
    /// ground (`heel_impact.*`). The default.
    #[default]
    Impact,
    /// The landing heel at rest instead: its pre-impact velocity `v` (m/s) held at zero by
    /// the four rows `±v_x <= 0`, `±v_y <= 0` (`heel_impact.heel2_v{x,y}{+,-}`). A
    /// restriction of `Impact` (at `v = 0` every impulse is zero and its seven rows hold
    /// with equality), equivalent to it near any gait where they admit no other landing
    /// velocity, as at every default-model optimum we checked; there the seven rows are a
    /// degenerate description of `v = 0` (unbounded multipliers) and this one is not.
    AtRest,
}

impl HeelStrike {
    /// Both kinds, in a fixed order.
    pub const ALL: [HeelStrike; 2] = [HeelStrike::Impact, HeelStrike::AtRest];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            HeelStrike::Impact => "impact",
            HeelStrike::AtRest => "at_rest",
        }
    }
}

impl std::fmt::Display for HeelStrike {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for HeelStrike {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase().replace('-', "_");
        HeelStrike::ALL
            .into_iter()
            .find(|k| k.name() == t)
            .ok_or_else(|| Error::UnknownOption {
                what: "heel strike".into(),
                value: s.into(),
                expected: "impact, at_rest".into(),
            })
    }
}

/// Run defaults (SPEC §9–§10): everything a gait evaluation or optimisation needs besides
/// the robot itself. Every field is printed with results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunDefaults {
    /// Walking speed (km/h). Default 2.2.
    pub speed_kmh: f64,
    /// Coulomb friction coefficient `f`. Default 0.7.
    pub friction: f64,
    /// Swing-foot clearance (m) on interior single-support samples. Default 0.
    pub clearance: f64,
    /// Minimum transmission factor `mu` of a four-bar knee. Default 0.3.
    pub mu_min: f64,
    /// Intervals per single-support phase (multiple of 4). Default 32.
    pub samples_single_support: usize,
    /// Intervals per double-support phase (even). Default 8.
    pub samples_double_support: usize,
    /// Joint stops.
    pub limits: JointLimits,
    /// Motor template.
    pub torque: TorqueTemplate,
    /// Gait 2's heel-strike constraints. Default `impact` (SPEC §10); optional in files.
    #[serde(default)]
    pub heel_strike: HeelStrike,
}

/// The whole model: gravity, bodies, knee, run defaults. See the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Gravity (m/s²), acting along -y. Default 9.81.
    pub gravity: f64,
    /// The feet.
    pub foot: Foot,
    /// The shins.
    pub shin: Segment,
    /// The thighs.
    pub thigh: Segment,
    /// The trunk.
    pub trunk: Segment,
    /// The knees.
    pub knee: KneeParams,
    /// Run defaults.
    pub run: RunDefaults,
    /// The co-design's rules for this robot (`[codesign]`: length bounds, bar mass per
    /// metre); absent: the defaults of [`CodesignTable`]. Not written when absent, so
    /// model files and result files without it read and write as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub codesign: Option<CodesignTable>,
}

/// The `[codesign]` table of a model (`fbknee codesign`, [`crate::codesign`]): bounds on
/// the four-bar's lengths and the rule by which its bars' masses follow their lengths.
/// Every field is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CodesignTable {
    /// Least bar length (m) of every bar without its own bounds. Default 0.010.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_length: Option<f64>,
    /// Largest bar length (m) of every bar without its own bounds. Default 0.060.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_length: Option<f64>,
    /// Bounds `[lo, hi]` (m) of `knee.a` (equal bounds pin it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a: Option<[f64; 2]>,
    /// Bounds of `knee.b`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub b: Option<[f64; 2]>,
    /// Bounds of `knee.c`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c: Option<[f64; 2]>,
    /// Bounds of `knee.d`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub d: Option<[f64; 2]>,
    /// Mass per metre (kg/m) of the `b` bar. Default: the model's `knee.mass_b / knee.b`
    /// (Table 1: 0.3 kg / 0.035 m), so the model's own lengths keep its masses.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_per_metre_b: Option<f64>,
    /// Mass per metre (kg/m) of the `d` bar. Default: `knee.mass_d / knee.d` (0.3 / 0.025).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass_per_metre_d: Option<f64>,
}

/// Default least bar length of the co-design (m).
pub const CODESIGN_MIN_LENGTH: f64 = 0.010;
/// Default largest bar length of the co-design (m).
pub const CODESIGN_MAX_LENGTH: f64 = 0.060;

impl CodesignTable {
    /// The bounds `[lo, hi]` (m) of `a, b, c, d`.
    pub fn bounds(&self) -> [[f64; 2]; 4] {
        let lo = self.min_length.unwrap_or(CODESIGN_MIN_LENGTH);
        let hi = self.max_length.unwrap_or(CODESIGN_MAX_LENGTH);
        [self.a, self.b, self.c, self.d].map(|x| x.unwrap_or([lo, hi]))
    }

    /// The bars' masses per metre `[b, d]` (kg/m) for the model `knee`.
    pub fn mass_per_metre(&self, knee: &KneeParams) -> [f64; 2] {
        [
            self.mass_per_metre_b.unwrap_or(knee.mass_b / knee.b),
            self.mass_per_metre_d.unwrap_or(knee.mass_d / knee.d),
        ]
    }

    /// Refuses bounds and masses per metre that no co-design can use (typed errors naming
    /// the field: `codesign.b`, `codesign.mass_per_metre_d`, ...).
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("codesign.min_length", self.min_length),
            ("codesign.max_length", self.max_length),
            ("codesign.mass_per_metre_b", self.mass_per_metre_b),
            ("codesign.mass_per_metre_d", self.mass_per_metre_d),
        ] {
            if let Some(x) = v {
                if !x.is_finite() || x <= 0.0 || x > MAX_LENGTH.max(MAX_MASS) {
                    return Err(Error::invalid(name, x, "must be positive and finite"));
                }
            }
        }
        for (name, [lo, hi]) in ["codesign.a", "codesign.b", "codesign.c", "codesign.d"]
            .into_iter()
            .zip(self.bounds())
        {
            for x in [lo, hi] {
                if !x.is_finite() || x <= 0.0 || x > MAX_LENGTH {
                    return Err(Error::invalid(
                        name,
                        x,
                        format!("bar length bounds must lie in (0, {MAX_LENGTH}] m"),
                    ));
                }
            }
            if lo > hi {
                return Err(Error::invalid(
                    name,
                    lo,
                    format!("the lower bound exceeds the upper one ({hi} m)"),
                ));
            }
        }
        Ok(())
    }
}

impl Default for Model {
    /// Paper Table 1 with crossed knees and the SPEC §10 defaults.
    fn default() -> Self {
        Model {
            gravity: 9.81,
            foot: Foot {
                mass: 0.678,
                inertia: 0.002,
                length: 0.207,
                heel_to_ankle: 0.072,
                ankle_height: 0.059,
                com_forward: 0.0135,
                com_below: 0.0321,
            },
            shin: Segment {
                mass: 2.188,
                inertia: 0.027,
                length: 0.392,
                com: 0.169,
            },
            thigh: Segment {
                mass: 5.025,
                inertia: 0.066,
                length: 0.392,
                com: 0.169,
            },
            trunk: Segment {
                mass: 24.97,
                inertia: 1.036,
                length: 0.403,
                com: 0.192,
            },
            knee: KneeParams {
                kind: KneeKind::Crossed,
                motor: MotorPlace::ShinB,
                a: 0.029,
                b: 0.035,
                c: 0.015,
                d: 0.025,
                mass_b: 0.3,
                mass_d: 0.3,
                revolute_point_mass: 0.0,
            },
            run: RunDefaults {
                speed_kmh: 2.2,
                friction: 0.7,
                clearance: 0.0,
                mu_min: 0.3,
                samples_single_support: 32,
                samples_double_support: 8,
                limits: JointLimits {
                    ankle_deg: 45.0,
                    knee_min_deg: 0.0,
                    knee_max_deg: 100.0,
                    hip_min_deg: -60.0,
                    hip_max_deg: 90.0,
                },
                torque: TorqueTemplate {
                    gamma_max: 150.0,
                    k_w: 10.0,
                },
                heel_strike: HeelStrike::Impact,
            },
            codesign: None,
        }
    }
}

impl Model {
    /// The built-in model with the given knee kind (Table 1, SPEC defaults).
    pub fn with_knee(kind: KneeKind) -> Self {
        let mut m = Model::default();
        m.knee.kind = kind;
        m
    }

    /// Total mass (kg): two feet, shins, thighs, the trunk, and the bars of four-bar knees
    /// (or the optional point masses of revolute knees).
    pub fn total_mass(&self) -> f64 {
        let legs = self.foot.mass + self.shin.mass + self.thigh.mass;
        let knee = if self.knee.kind.is_four_bar() {
            self.knee.mass_b + self.knee.mass_d
        } else {
            self.knee.revolute_point_mass
        };
        2.0 * (legs + knee) + self.trunk.mass
    }
}
