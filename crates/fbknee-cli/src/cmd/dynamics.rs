//! `fbknee dynamics`: the inverse dynamics of one state (SPEC §4–§7). The state file holds
//! a phase's independent coordinates (single or double support), which the core completes
//! to a full consistent state, or a full state `(x, ẋ, ẍ)` on the flat foot of leg 1; the
//! command prints the coordinates, the six torques, the loop forces, the ground reactions
//! (and ZMP), the CoM and energies, and the constraint residuals as a sanity check. In
//! single support the reduced model (paper Eq. (22)) is solved too and its largest
//! difference from the full model printed.

use std::io::Write;
use std::path::{Path, PathBuf};

use fbknee_core::dynamics::{
    Biped, Contact, State, DOUBLE_SUPPORT_COORDS, SINGLE_SUPPORT_COORDS, TORQUE_NAMES,
};
use fbknee_core::kinematics::leg::FlexionBranch;
use fbknee_core::report::residuals::{max_abs, state_residuals, StateResiduals};
use fbknee_core::KneeKind;
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};

use super::{knee_parser, override_knee, InputError, ModelFlag};
use crate::output::{self, cell};

/// Flags of `fbknee dynamics`.
#[derive(Debug, clap::Args)]
#[command(after_help = "State files (JSON, SI units, angles in rad):\n  \
    {\"phase\": \"single_support\", \"q\": [6], \"qd\": [6], \"qdd\": [6]}\n    \
    q = q_foot2, q_shin1, q_thigh1, q_thigh2, q_shin2, q_trunk; flat foot 1, its ankle at (0, H_p)\n  \
    {\"x\": [n], \"xd\": [n], \"xdd\": [n]}\n    \
    a full state (n = 13, or 9 for a revolute knee), single support on flat foot 1 assumed\n  \
    {\"phase\": \"double_support\", \"q\": [5], \"qd\": [5], \"qdd\": [5], \"step\": 0.4, \"rear_toe_fx\": 20.0}\n    \
    q = q_foot1, q_foot2, q_shin1, q_thigh1, q_trunk; front heel at (-l_p, 0), rear toe at\n    \
    (L_p - l_p - step, 0), the rear toe's horizontal reaction prescribed (N)\n\n\
    Examples:\n  \
    fbknee dynamics --state ss.json\n  \
    fbknee dynamics --state ds.json --knee open --format json")]
pub struct DynamicsArgs {
    /// The state file (JSON; see below).
    #[arg(long, value_name = "FILE")]
    pub state: PathBuf,

    /// Knee kind, overriding the model's.
    #[arg(long, value_parser = knee_parser(&KneeKind::ALL))]
    pub knee: Option<KneeKind>,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,

    /// Output format.
    #[arg(long, value_enum, default_value_t = ReportFormat::Table)]
    pub format: ReportFormat,
}

/// How a one-object report is printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ReportFormat {
    /// Readable summary lines and small aligned tables.
    Table,
    /// One JSON object, full precision.
    Json,
}

/// A single-support state file: the six independent coordinates and their rates.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SingleSupportFile {
    #[serde(rename = "phase")]
    _phase: serde::de::IgnoredAny,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

/// A full-state file (single support on flat foot 1).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FullStateFile {
    x: Vec<f64>,
    xd: Vec<f64>,
    xdd: Vec<f64>,
}

/// A double-support state file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DoubleSupportFile {
    #[serde(rename = "phase")]
    _phase: serde::de::IgnoredAny,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    step: f64,
    rear_toe_fx: f64,
}

/// What a state file asks for.
#[derive(Debug)]
enum StateInput {
    /// Single support from the six independent coordinates.
    Single(SingleSupportFile),
    /// Single support, full state given.
    Full(FullStateFile),
    /// Double support from the five independent coordinates.
    Double(DoubleSupportFile),
}

/// Reads and checks a state file; every failure is an [`InputError`] that starts with the
/// file's name.
fn read_state(path: &Path, biped: &Biped) -> anyhow::Result<StateInput> {
    let name = path.display().to_string();
    let bad = |msg: String| InputError::new(format!("{name}: {msg}"));
    let text = super::read_input_file(path)?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let Some(object) = value.as_object() else {
        return Err(bad("a state file holds one JSON object".into()).into());
    };
    let input = match object.get("phase") {
        None => StateInput::Full(super::parse_json(&text).map_err(bad)?),
        Some(p) if p == "single_support" => {
            StateInput::Single(super::parse_json(&text).map_err(bad)?)
        }
        Some(p) if p == "double_support" => {
            StateInput::Double(super::parse_json(&text).map_err(bad)?)
        }
        Some(p) => {
            return Err(bad(format!(
                "unknown phase {p} (expected \"single_support\" or \"double_support\", or no \
                 phase and a full state x, xd, xdd)"
            ))
            .into())
        }
    };
    let check = |key: &str, v: &[f64], names: &[&str]| -> Result<(), InputError> {
        if v.len() == names.len() {
            Ok(())
        } else {
            Err(bad(format!(
                "`{key}` has {} entries, expected {} ({})",
                v.len(),
                names.len(),
                names.join(", ")
            )))
        }
    };
    match &input {
        StateInput::Single(s) => {
            for (key, v) in [("q", &s.q), ("qd", &s.qd), ("qdd", &s.qdd)] {
                check(key, v, &SINGLE_SUPPORT_COORDS)?;
            }
        }
        StateInput::Double(s) => {
            for (key, v) in [("q", &s.q), ("qd", &s.qd), ("qdd", &s.qdd)] {
                check(key, v, &DOUBLE_SUPPORT_COORDS)?;
            }
            if !(s.step.is_finite() && s.step > 0.0) {
                return Err(bad(format!("`step` = {}: must be positive", s.step)).into());
            }
        }
        StateInput::Full(s) => {
            for (key, v) in [("x", &s.x), ("xd", &s.xd), ("xdd", &s.xdd)] {
                check(key, v, biped.coordinate_names())?;
            }
        }
    }
    Ok(input)
}

/// Serialises `(name, value)` pairs as a JSON object, in their order.
#[derive(Debug)]
struct Named<'a, T>(Vec<(&'a str, T)>);

impl<T: Serialize> Serialize for Named<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

fn named<'a>(names: &[&'a str], values: &[f64]) -> Named<'a, f64> {
    Named(names.iter().copied().zip(values.iter().copied()).collect())
}

/// One coordinate's position, velocity and acceleration.
#[derive(Debug, Serialize)]
struct CoordRow {
    x: f64,
    xd: f64,
    xdd: f64,
}

/// The centre of mass.
#[derive(Debug, Serialize)]
struct ComReport {
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    ax: f64,
    ay: f64,
}

/// The single-support reduced model's results and their largest difference from the full
/// model's.
#[derive(Debug, Serialize)]
struct ReducedReport<'a> {
    torques: Named<'a, f64>,
    loop_forces: Named<'a, f64>,
    reaction: Named<'a, f64>,
    /// Largest `|full - reduced|` over torques, loop forces and reaction.
    max_difference: f64,
}

/// What the phase adds: reaction and ZMP (single support), or heel and toe reactions.
#[derive(Debug, Serialize)]
#[serde(untagged)]
enum Contacts<'a> {
    Single {
        /// `fx, fy, couple` about the sole point below the stance ankle.
        reaction: Named<'a, f64>,
        /// Centre of pressure relative to the stance ankle (m).
        zmp_x: f64,
        reduced: ReducedReport<'a>,
    },
    Double {
        step: f64,
        front_heel: Named<'a, f64>,
        rear_toe: Named<'a, f64>,
    },
}

/// The whole report (the JSON object; the table is printed from it).
#[derive(Debug, Serialize)]
struct Report<'a> {
    phase: &'static str,
    /// `independent` (completed by the core) or `full` (as given).
    input: &'static str,
    knee: &'static str,
    coordinates: Named<'a, CoordRow>,
    torques: Named<'a, f64>,
    loop_forces: Named<'a, f64>,
    #[serde(flatten)]
    contacts: Contacts<'a>,
    com: ComReport,
    kinetic_energy: f64,
    potential_energy: f64,
    residuals: StateResiduals,
}

const LOOP_FORCE_NAMES: [&str; 4] = ["loop1_x", "loop1_y", "loop2_x", "loop2_y"];
const FLAT_REACTION: [&str; 3] = ["fx", "fy", "couple"];
const PIVOT_REACTION: [&str; 2] = ["fx", "fy"];

impl DynamicsArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        let model = override_knee(self.model.load()?, self.knee)?;
        let biped = Biped::new(&model)?;
        let input = read_state(&self.state, &biped)?;
        let file = self.state.display().to_string();
        let nl = biped.n_loop();
        let mut data = biped.data();
        let f = &model.foot;

        let (state, phase, kind) = match &input {
            StateInput::Single(s) => (
                biped
                    .complete_single_support(&s.q, &s.qd, &s.qdd)
                    .map_err(|e| {
                        anyhow::Error::new(e)
                            .context(format!("{file}: cannot complete the single-support state"))
                    })?,
                "single_support",
                "independent",
            ),
            StateInput::Full(s) => (
                State {
                    x: s.x.clone(),
                    xd: s.xd.clone(),
                    xdd: s.xdd.clone(),
                },
                "single_support",
                "full",
            ),
            StateInput::Double(s) => (
                biped
                    .complete_double_support(&s.q, &s.qd, &s.qdd, s.step, FlexionBranch::Flexed)
                    .map_err(|e| {
                        anyhow::Error::new(e)
                            .context(format!("{file}: cannot complete the double-support state"))
                    })?,
                "double_support",
                "independent",
            ),
        };
        let (x, xd, xdd) = (&state.x, &state.xd, &state.xdd);
        let id_err = |e: fbknee_core::Error| {
            anyhow::Error::new(e).context(format!("{file}: the inverse dynamics failed"))
        };

        let (torques, loop_forces, contacts, res) = match &input {
            StateInput::Single(_) | StateInput::Full(_) => {
                let full = biped
                    .inverse_dynamics_single_support(x, xd, xdd, &mut data)
                    .map_err(id_err)?;
                let red = biped
                    .inverse_dynamics_single_support_reduced(x, xd, xdd, &mut data)
                    .map_err(id_err)?;
                let diff = max_abs(
                    full.torques
                        .iter()
                        .zip(&red.torques)
                        .chain(full.loop_forces.iter().zip(&red.loop_forces))
                        .chain(full.reaction.iter().zip(&red.reaction))
                        .map(|(a, b)| a - b),
                );
                let res = state_residuals(
                    &biped,
                    &state,
                    &[Contact::Flat(0)],
                    &[0.0, 0.0, 0.0],
                    [full.reaction[0], full.reaction[1]],
                );
                let contacts = Contacts::Single {
                    reaction: named(&FLAT_REACTION, &full.reaction),
                    zmp_x: full.zmp_x,
                    reduced: ReducedReport {
                        torques: named(&TORQUE_NAMES, &red.torques),
                        loop_forces: named(&LOOP_FORCE_NAMES[..nl], &red.loop_forces),
                        reaction: named(&FLAT_REACTION, &red.reaction),
                        max_difference: diff,
                    },
                };
                (full.torques, full.loop_forces, contacts, res)
            }
            StateInput::Double(s) => {
                let ds = biped
                    .inverse_dynamics_double_support(x, xd, xdd, s.rear_toe_fx, &mut data)
                    .map_err(id_err)?;
                let targets = [
                    -f.heel_to_ankle,
                    0.0,
                    f.length - f.heel_to_ankle - s.step,
                    0.0,
                ];
                let sum = [
                    ds.front_heel[0] + ds.rear_toe[0],
                    ds.front_heel[1] + ds.rear_toe[1],
                ];
                let res = state_residuals(
                    &biped,
                    &state,
                    &[Contact::Heel(0), Contact::Toe(1)],
                    &targets,
                    sum,
                );
                let contacts = Contacts::Double {
                    step: s.step,
                    front_heel: named(&PIVOT_REACTION, &ds.front_heel),
                    rear_toe: named(&PIVOT_REACTION, &ds.rear_toe),
                };
                (ds.torques, ds.loop_forces, contacts, res)
            }
        };

        let com = biped.com(x);
        let vcom = biped.com_velocity(x, xd);
        let acom = biped.com_acceleration(x, xd, xdd);
        let names = biped.coordinate_names();
        let report = Report {
            phase,
            input: kind,
            knee: model.knee.kind.name(),
            coordinates: Named(
                names
                    .iter()
                    .enumerate()
                    .map(|(i, &n)| {
                        (
                            n,
                            CoordRow {
                                x: x[i],
                                xd: xd[i],
                                xdd: xdd[i],
                            },
                        )
                    })
                    .collect(),
            ),
            torques: named(&TORQUE_NAMES, &torques),
            loop_forces: named(&LOOP_FORCE_NAMES[..nl], &loop_forces),
            contacts,
            com: ComReport {
                x: com.x,
                y: com.y,
                vx: vcom.x,
                vy: vcom.y,
                ax: acom.x,
                ay: acom.y,
            },
            kinetic_energy: biped.kinetic_energy(x, xd),
            potential_energy: biped.potential_energy(x),
            residuals: res,
        };
        match self.format {
            ReportFormat::Json => output::write_json(out, &report),
            ReportFormat::Table => write_table(out, &report, &file),
        }
    }
}

/// A residual for the sanity line.
fn sci(v: f64) -> String {
    format!("{v:.1e}")
}

fn write_table(out: &mut dyn Write, r: &Report, file: &str) -> anyhow::Result<()> {
    let what = match (r.phase, r.input) {
        ("double_support", _) => {
            "double support on the front heel (leg 1) and the rear toe (leg 2)"
        }
        (_, "full") => "single support on the flat foot of leg 1 (full state as given)",
        _ => "single support on the flat foot of leg 1 (completed, its ankle at (0, H_p))",
    };
    let mut summary = vec![
        ("state".to_string(), format!("{file}: {what}")),
        (
            "knee".to_string(),
            format!("{} ({} coordinates)", r.knee, r.coordinates.0.len()),
        ),
    ];
    if let Contacts::Double { step, .. } = &r.contacts {
        summary.push(("step".into(), format!("{:.4} m (ankle to ankle)", step)));
    }
    output::write_summary(out, &summary)?;
    writeln!(out)?;
    let rows: Vec<Vec<String>> = r
        .coordinates
        .0
        .iter()
        .map(|(n, c)| {
            vec![
                n.to_string(),
                cell(Some(c.x), 6),
                cell(Some(c.xd), 6),
                cell(Some(c.xdd), 6),
            ]
        })
        .collect();
    output::write_table(out, &["coordinate", "x", "xd", "xdd"], &rows)?;
    writeln!(out)?;
    let mut rows: Vec<Vec<String>> = r
        .torques
        .0
        .iter()
        .map(|(n, v)| vec![format!("torque {n}"), cell(Some(*v), 6), "N m".into()])
        .collect();
    rows.extend(
        r.loop_forces
            .0
            .iter()
            .map(|(n, v)| vec![format!("force {n}"), cell(Some(*v), 6), "N".into()]),
    );
    output::write_table(out, &["actuator / loop", "value", "unit"], &rows)?;
    writeln!(out)?;
    let forces = |n: &Named<f64>| -> String {
        n.0.iter()
            .map(|(k, v)| {
                let unit = if *k == "couple" { "N m" } else { "N" };
                format!("{k} = {} {unit}", cell(Some(*v), 4))
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut lines = Vec::new();
    match &r.contacts {
        Contacts::Single {
            reaction,
            zmp_x,
            reduced,
        } => {
            lines.push((
                "reaction".to_string(),
                format!(
                    "{} (about the sole point below the ankle)",
                    forces(reaction)
                ),
            ));
            lines.push((
                "ZMP".to_string(),
                format!(
                    "{} mm from the stance ankle (positive ahead)",
                    cell(Some(zmp_x * 1e3), 3)
                ),
            ));
            lines.push((
                "reduced model".to_string(),
                format!(
                    "largest difference from the full model {} (torques, loop forces, reaction)",
                    sci(reduced.max_difference)
                ),
            ));
        }
        Contacts::Double {
            front_heel,
            rear_toe,
            ..
        } => {
            lines.push(("front heel".to_string(), forces(front_heel)));
            lines.push((
                "rear toe".to_string(),
                format!("{} (fx prescribed)", forces(rear_toe)),
            ));
        }
    }
    let c = &r.com;
    lines.push((
        "CoM".to_string(),
        format!(
            "({}, {}) m, velocity ({}, {}) m/s, acceleration ({}, {}) m/s²",
            cell(Some(c.x), 4),
            cell(Some(c.y), 4),
            cell(Some(c.vx), 4),
            cell(Some(c.vy), 4),
            cell(Some(c.ax), 4),
            cell(Some(c.ay), 4)
        ),
    ));
    lines.push((
        "energy".to_string(),
        format!(
            "kinetic {} J, potential {} J",
            cell(Some(r.kinetic_energy), 4),
            cell(Some(r.potential_energy), 4)
        ),
    ));
    let s = &r.residuals;
    let loops = if r.loop_forces.0.is_empty() {
        "none (revolute knees)".to_string()
    } else {
        format!(
            "{} / {} / {}",
            sci(s.loop_position),
            sci(s.loop_velocity),
            sci(s.loop_acceleration)
        )
    };
    lines.push((
        "residuals".to_string(),
        format!(
            "loops {loops}, contacts {} / {} / {} (position / velocity / acceleration), \
             balance {} N",
            sci(s.contact_position),
            sci(s.contact_velocity),
            sci(s.contact_acceleration),
            sci(s.momentum_balance)
        ),
    ));
    output::write_summary(out, &lines)?;
    let worst = [
        s.loop_position,
        s.loop_velocity,
        s.loop_acceleration,
        s.contact_position,
        s.contact_velocity,
        s.contact_acceleration,
    ]
    .into_iter()
    .fold(0.0, f64::max);
    if worst > 1e-6 {
        writeln!(
            out,
            "warning: the state does not satisfy its constraints (largest residual {}): \
             the forces are those of an inconsistent motion",
            sci(worst)
        )?;
    }
    Ok(())
}
