//! The reproduction of the paper's claims (SPEC §11), as `fbknee reproduce` runs it and
//! `fbknee.paper_claims` reads it back: the plan of sweeps ([`ReproductionPlan`]: the main
//! sweep and the knee variants at the reference speed), the file of their rows
//! ([`ReproductionResults`], `results.json`), and what the rows say ([`Assessment`]): the
//! six claims checked (HOLDS / DOES NOT HOLD), the four-bar against the revolute knee per
//! knee variant, gait and speed on the best optimum found for each, and the three-way
//! comparison at the reference speed.
//!
//! Everything here is a rule or an analysis; the front ends run the sweeps, draw the
//! figures and print. The same `results.json` gives the same assessment, bit for bit,
//! whichever front end reads it.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::gait::optimize::OptimizeSettings;
pub use crate::gait::siblings::variant_name;
use crate::gait::{kmh_to_mps, Gait, GaitKind, GaitRecord};
use crate::model::{KneeKind, Model, MotorPlace};
use crate::sweep::{SweepRow, SweepSpec, DEFAULT_SHARE_ROUNDS};

/// The speed of the time-series figures and of the three-way comparison (km/h).
pub const REFERENCE_KMH: f64 = 2.2;

/// Claim (a) holds for speeds below this (km/h).
pub const CLAIM_A_LIMIT_KMH: f64 = 2.9;

/// The run name of the main sweep's rows in [`ReproductionResults`].
pub const MAIN_RUN: &str = "main sweep";

/// Starts per gait-2 case of a full reproduction (`--quick` runs one).
pub const FULL_STARTS_GAIT2: usize = 4;

/// The speeds of a reproduction (km/h): 1.0 to 4.0 every 0.2, or 2.0, 2.2 and 2.6 for
/// `quick`.
pub fn default_speeds(quick: bool) -> Vec<f64> {
    if quick {
        vec![2.0, 2.2, 2.6]
    } else {
        (0..=15).map(|i| snap(1.0 + 0.2 * i as f64)).collect()
    }
}

/// Rounds to 12 significant digits (so that 1.0 + 0.2 * 6 is 2.2).
fn snap(v: f64) -> f64 {
    format!("{v:.11e}").parse().unwrap_or(v)
}

/// Two speeds that name the same case ([`crate::sweep::speed_key`]).
pub fn same_speed(a: f64, b: f64) -> bool {
    crate::sweep::speed_key(a) == crate::sweep::speed_key(b)
}

/// One knee of the comparison: kind, motor place or mass rule, and the model that has it.
#[derive(Debug, Clone, PartialEq)]
pub struct KneeVariant {
    /// Its name in the report (`crossed / shin_b`, `revolute / plain`, ...).
    pub name: String,
    /// The knee kind.
    pub knee: KneeKind,
    /// The model with that knee (kind, motor place, point mass).
    pub model: Model,
}

/// The six knees of the three-way comparison: crossed and open four-bars with the shin_b
/// and the flexion motor, the revolute knee plain and mass-matched (the bars' masses as a
/// point mass at the knee).
pub fn knee_variants(base: &Model) -> Vec<KneeVariant> {
    let mut out = Vec::new();
    for knee in [KneeKind::Crossed, KneeKind::Open] {
        for motor in [MotorPlace::ShinB, MotorPlace::Flexion] {
            let mut m = base.clone();
            m.knee.kind = knee;
            m.knee.motor = motor;
            out.push(KneeVariant {
                name: variant_name(&m),
                knee,
                model: m,
            });
        }
    }
    let mut plain = base.clone();
    plain.knee.kind = KneeKind::Revolute;
    plain.knee.revolute_point_mass = 0.0;
    let mut matched = plain.clone();
    matched.knee.revolute_point_mass = base.knee.mass_b + base.knee.mass_d;
    for m in [plain, matched] {
        out.push(KneeVariant {
            name: variant_name(&m),
            knee: KneeKind::Revolute,
            model: m,
        });
    }
    out
}

/// The sweeps of a reproduction: the main sweep (gaits 1 and 2, crossed, open and
/// revolute knees, warm-started along the speeds, then the sweep's sharing pass: every
/// row re-optimised from its neighbours' optima, the other knees' at the same speed
/// among them, which is how the open knee reaches its lower gait-1 basins) and one sweep
/// per knee variant at the reference speed (gait 1 only with `quick`). The claims compare
/// the crossed knee (the paper's) with the revolute one.
#[derive(Debug, Clone)]
pub struct ReproductionPlan {
    /// The model the run started from.
    pub base: Model,
    /// A short run (one start per case, the variants for gait 1 only).
    pub quick: bool,
    /// The main sweep.
    pub main: SweepSpec,
    /// The knee variants and their sweeps.
    pub variants: Vec<(KneeVariant, SweepSpec)>,
}

impl ReproductionPlan {
    /// The co-designs of REPORT.md's "best four-bar knee for this robot" (issue 20): gait
    /// 1 at [`REFERENCE_KMH`], the crossed and the open assembly with the model's motor
    /// place, each with its reference knees; `quick`: the quick settings on 12 samples
    /// without references (the main sweep's revolute row is the comparison then).
    pub fn codesign_specs(&self) -> Vec<crate::codesign::CodesignSpec> {
        use crate::codesign::{CodesignSettings, CodesignSpec};
        [KneeKind::Crossed, KneeKind::Open]
            .into_iter()
            .map(|k| {
                let mut model = self.base.clone();
                model.knee.kind = k;
                let settings = if self.quick {
                    CodesignSettings {
                        references: false,
                        ..CodesignSettings::quick()
                    }
                } else {
                    CodesignSettings::default()
                };
                CodesignSpec {
                    model,
                    gait: GaitKind::One,
                    motors: Vec::new(),
                    speeds_kmh: vec![REFERENCE_KMH],
                    weights: Vec::new(),
                    samples: self.quick.then_some(12),
                    settings,
                }
            })
            .collect()
    }

    /// The plan for `base`, `quick` or full, over `speeds_kmh` (default
    /// [`default_speeds`]); every sweep validated (a refusal names the sweep).
    pub fn new(base: &Model, quick: bool, speeds_kmh: Option<&[f64]>) -> Result<Self> {
        let speeds = speeds_kmh.map_or_else(|| default_speeds(quick), <[f64]>::to_vec);
        let settings = OptimizeSettings {
            starts: 1,
            ..OptimizeSettings::default()
        };
        let starts_gait2 = (!quick).then_some(FULL_STARTS_GAIT2);
        let variant_gaits = if quick {
            vec![GaitKind::One]
        } else {
            vec![GaitKind::One, GaitKind::Two]
        };
        let main = SweepSpec {
            gaits: vec![GaitKind::One, GaitKind::Two],
            knees: vec![KneeKind::Crossed, KneeKind::Open, KneeKind::Revolute],
            speeds_kmh: speeds,
            model: base.clone(),
            settings: settings.clone(),
            starts_gait2,
            warm_start: true,
            share_basins: true,
            share_rounds: DEFAULT_SHARE_ROUNDS,
            search: false,
        };
        main.validate().map_err(|e| named("the sweep", e))?;
        let mut variants = Vec::new();
        for v in knee_variants(base) {
            let spec = SweepSpec {
                gaits: variant_gaits.clone(),
                knees: vec![v.knee],
                speeds_kmh: vec![REFERENCE_KMH],
                model: v.model.clone(),
                settings: settings.clone(),
                starts_gait2,
                warm_start: false,
                share_basins: true,
                share_rounds: DEFAULT_SHARE_ROUNDS,
                search: false,
            };
            spec.validate().map_err(|e| named("a knee variant", e))?;
            variants.push((v, spec));
        }
        Ok(ReproductionPlan {
            base: base.clone(),
            quick,
            main,
            variants,
        })
    }

    /// Every sweep, the main one first.
    pub fn specs(&self) -> Vec<&SweepSpec> {
        std::iter::once(&self.main)
            .chain(self.variants.iter().map(|(_, s)| s))
            .collect()
    }

    /// The number of optimisations of the run.
    pub fn n_cases(&self) -> usize {
        self.specs().iter().map(|s| s.cases().len()).sum()
    }
}

/// An error of a sweep of the plan, with the sweep named in its reason.
fn named(what: &str, e: Error) -> Error {
    match e {
        Error::InvalidParameter {
            field,
            value,
            reason,
        } => Error::InvalidParameter {
            field: format!("{what}: {field}"),
            value,
            reason,
        },
        e => e,
    }
}

/// One row of a reproduction: the run it belongs to ([`MAIN_RUN`] or a variant's name)
/// and the sweep row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// [`MAIN_RUN`] or the knee variant's name.
    pub run: String,
    /// The optimisation's row.
    pub row: SweepRow,
}

/// `results.json` of `fbknee reproduce`: what the run was and every optimisation's row;
/// enough to rebuild the plan and the [`Assessment`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReproductionResults {
    /// Version of the tool that ran it.
    pub fbknee_version: String,
    /// `--quick` or full.
    pub quick: bool,
    /// The main sweep's speeds (km/h).
    pub speeds_kmh: Vec<f64>,
    /// The model the run started from.
    pub model: Model,
    /// Wall time of the optimisations (s).
    pub elapsed_s: f64,
    /// Every row, the main sweep's first, then each variant's.
    pub runs: Vec<RunRow>,
}

impl ReproductionResults {
    /// The results of `plan` from its sweeps' rows (`rows[0]` the main sweep's, then one
    /// list per variant in the plan's order).
    pub fn new(plan: &ReproductionPlan, rows: Vec<Vec<SweepRow>>, elapsed_s: f64) -> Self {
        let names = std::iter::once(MAIN_RUN.to_string())
            .chain(plan.variants.iter().map(|(v, _)| v.name.clone()));
        let runs = names
            .zip(rows)
            .flat_map(|(run, rows)| {
                rows.into_iter().map(move |row| RunRow {
                    run: run.clone(),
                    row,
                })
            })
            .collect();
        ReproductionResults {
            fbknee_version: env!("CARGO_PKG_VERSION").into(),
            quick: plan.quick,
            speeds_kmh: plan.main.speeds_kmh.clone(),
            model: plan.base.clone(),
            elapsed_s,
            runs,
        }
    }

    /// The file's text (pretty JSON, one trailing newline; NaN numbers as `null`).
    pub fn to_json(&self) -> Vec<u8> {
        // Plain data with string keys: serialisation cannot fail.
        let mut v = serde_json::to_vec_pretty(self).unwrap_or_default();
        v.push(b'\n');
        v
    }

    /// Reads `results.json` back ([`Error::BadFile`] when it is not one).
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
        let r: ReproductionResults = serde_json::from_str(&text).map_err(|e| {
            Error::bad_file(
                path,
                format!("not the results.json of `fbknee reproduce`: {e}"),
            )
        })?;
        r.plan()
            .map_err(|e| Error::bad_file(path, format!("its run cannot be rebuilt: {e}")))?;
        Ok(r)
    }

    /// The plan that produced the rows.
    pub fn plan(&self) -> Result<ReproductionPlan> {
        ReproductionPlan::new(&self.model, self.quick, Some(&self.speeds_kmh))
    }

    /// The rows of run `name`.
    pub fn rows_of<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a SweepRow> + 'a {
        self.runs
            .iter()
            .filter(move |r| r.run == name)
            .map(|r| &r.row)
    }

    /// The main sweep's row of (gait, knee, speed) if it converged to a feasible gait.
    pub fn main_row(&self, gait: GaitKind, knee: KneeKind, speed: f64) -> Option<&SweepRow> {
        self.rows_of(MAIN_RUN)
            .find(|r| r.gait == gait && r.knee == knee && same_speed(r.speed_kmh, speed))
            .filter(|r| r.success)
    }

    /// The failed rows (not converged to a feasible gait), with their run.
    pub fn failed(&self) -> Vec<&RunRow> {
        self.runs.iter().filter(|r| !r.row.success).collect()
    }
}

/// One checked claim of SPEC §11.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    /// `a` to `f`, the letters of SPEC §11.
    pub id: &'static str,
    /// The claim.
    pub text: &'static str,
    /// Whether it holds on our numbers (`None`: no converged pair to judge it on).
    pub holds: Option<bool>,
    /// The numbers that decide it.
    pub numbers: String,
    /// The figures that show it (`fig13`, ...).
    pub figures: Vec<&'static str>,
    /// The optima that decide it: `gait 1 crossed 2.2 km/h: 102.05 (own)`, with where
    /// each row's optimum came from (its own run, or the sweep's sharing pass: `from
    /// open 2.2 km/h`, `from 2.4 km/h`), in the main sweep's row order.
    pub basins: Vec<String>,
}

impl Claim {
    /// `HOLDS`, `DOES NOT HOLD` or `CANNOT BE CHECKED (no converged pair)`.
    pub fn verdict(&self) -> &'static str {
        verdict(self.holds)
    }

    /// `(a) HOLDS: fig13`, the line printed per claim.
    pub fn short(&self) -> String {
        format!(
            "({}) {}: {}",
            self.id,
            self.verdict(),
            self.figures.join(", ")
        )
    }
}

fn verdict(holds: Option<bool>) -> &'static str {
    match holds {
        Some(true) => "HOLDS",
        Some(false) => "DOES NOT HOLD",
        None => "CANNOT BE CHECKED (no converged pair)",
    }
}

/// A full record of one main-sweep row, for the time-series figures and claims (b), (c).
#[derive(Debug, Clone)]
pub struct SeriesRecord {
    /// The gait.
    pub gait: GaitKind,
    /// The knee kind.
    pub knee: KneeKind,
    /// Speed (km/h).
    pub speed_kmh: f64,
    /// The record of the row's optimum, re-evaluated.
    pub record: GaitRecord,
    /// Whether the row converged to a feasible gait.
    pub success: bool,
}

/// The four-bar against the revolute knee at one (knee variant, gait, speed), on the best
/// optimum found for each (the lowest feasible converged `C_W` among the run's rows of the
/// same case).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KneeVerdict {
    /// The gait.
    #[serde(serialize_with = "gait_number")]
    pub gait: GaitKind,
    /// Speed (km/h).
    pub speed_kmh: f64,
    /// The four-bar variant's name (`crossed / shin_b`, ...).
    pub variant: String,
    /// Its `C_W`.
    pub criterion: f64,
    /// The plain revolute knee's `C_W` at the same gait and speed, when it converged.
    pub plain: Option<f64>,
    /// The mass-matched revolute knee's `C_W`, when it ran and converged.
    pub matched: Option<f64>,
}

fn gait_number<S: serde::Serializer>(g: &GaitKind, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_u8(g.number())
}

impl KneeVerdict {
    /// Whether the four-bar is cheaper than the plain revolute knee (`None`: not run or
    /// not converged).
    pub fn cheaper_than_plain(&self) -> Option<bool> {
        self.plain.map(|p| self.criterion < p)
    }

    /// Whether the four-bar is cheaper than the mass-matched revolute knee.
    pub fn cheaper_than_matched(&self) -> Option<bool> {
        self.matched.map(|p| self.criterion < p)
    }
}

/// One knee variant's costs at the reference speed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComparisonRow {
    /// The variant's name.
    pub variant: String,
    /// Gait 1's `C_W` when it converged.
    pub gait1: Option<f64>,
    /// Gait 2's `C_W` when it converged.
    pub gait2: Option<f64>,
    /// Whether gait 2 ran for the variant.
    pub gait2_run: bool,
    /// `gait N: STATUS` for each gait run.
    pub status: String,
}

/// What a reproduction's rows say.
#[derive(Debug, Clone)]
pub struct Assessment {
    /// The reference speed of Figs. 19 and 20 (the main sweep's nearest to 2.2 km/h).
    pub reference_kmh: f64,
    /// The speeds of the time-series figures (Figs. 14-17).
    pub series_speeds: Vec<f64>,
    /// Full records of the main sweep's rows at those speeds (and the reference one).
    pub records: Vec<SeriesRecord>,
    /// The six claims, checked.
    pub claims: Vec<Claim>,
    /// The four-bar against the revolute knee, per knee variant, gait and speed.
    pub knee_verdicts: Vec<KneeVerdict>,
    /// The three-way comparison at [`REFERENCE_KMH`], one row per knee variant.
    pub comparison: Vec<ComparisonRow>,
    /// What the comparison depends on, in words and numbers.
    pub comparison_sentence: String,
}

fn range(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (hi >= lo).then_some(hi - lo)
}

impl Assessment {
    /// Assesses `results`: re-evaluates the main sweep's optima at the figure speeds,
    /// checks the claims and compares the knees.
    pub fn new(results: &ReproductionResults) -> Result<Self> {
        let plan = results.plan()?;
        let speeds = &plan.main.speeds_kmh;
        let reference = speeds
            .iter()
            .copied()
            .min_by(|a, b| {
                (a - REFERENCE_KMH)
                    .abs()
                    .total_cmp(&(b - REFERENCE_KMH).abs())
            })
            .unwrap_or(REFERENCE_KMH);
        let series_speeds: Vec<f64> = if speeds.len() <= 3 {
            speeds.clone()
        } else {
            let mut v: Vec<f64> = [1.4, reference, 3.0]
                .iter()
                .filter_map(|&s| {
                    speeds
                        .iter()
                        .copied()
                        .min_by(|a, b| (a - s).abs().total_cmp(&(b - s).abs()))
                })
                .collect();
            v.dedup_by(|a, b| same_speed(*a, *b));
            v
        };
        let mut records = Vec::new();
        for r in results.rows_of(MAIN_RUN) {
            let wanted = series_speeds.iter().any(|&s| same_speed(s, r.speed_kmh))
                || same_speed(r.speed_kmh, reference);
            if !wanted || r.params.is_empty() {
                continue;
            }
            let Ok(model) = plan.main.model_for(r.knee) else {
                continue;
            };
            let rec = Gait::new(&model, r.gait, kmh_to_mps(r.speed_kmh))
                .and_then(|g| g.evaluate(&r.params, true))
                .ok()
                .and_then(|e| e.record);
            if let Some(record) = rec {
                records.push(SeriesRecord {
                    gait: r.gait,
                    knee: r.knee,
                    speed_kmh: r.speed_kmh,
                    record,
                    success: r.success,
                });
            }
        }
        let mut a = Assessment {
            reference_kmh: reference,
            series_speeds,
            records,
            claims: Vec::new(),
            knee_verdicts: knee_verdicts(results, &plan),
            comparison: comparison(results, &plan),
            comparison_sentence: String::new(),
        };
        a.claims = a.check_claims(results, speeds);
        a.comparison_sentence = comparison_sentence(&a.comparison);
        Ok(a)
    }

    /// Everything but the records as JSON: `reference_kmh`, `series_speeds`, `claims`
    /// (each with `verdict` and the printed `line`), `knee_verdicts` (each with
    /// `cheaper_than_plain` / `cheaper_than_matched`), `comparison`,
    /// `comparison_sentence`. What `fbknee.paper_claims` returns.
    pub fn summary(&self) -> serde_json::Value {
        use serde_json::json;
        json!({
            "reference_kmh": self.reference_kmh,
            "series_speeds": self.series_speeds,
            "claims": self.claims.iter().map(|c| json!({
                "id": c.id,
                "text": c.text,
                "holds": c.holds,
                "verdict": c.verdict(),
                "numbers": c.numbers,
                "figures": c.figures,
                "basins": c.basins,
                "line": c.short(),
            })).collect::<Vec<_>>(),
            "knee_verdicts": self.knee_verdicts.iter().map(|v| json!({
                "gait": v.gait.number(),
                "speed_kmh": v.speed_kmh,
                "variant": v.variant,
                "criterion": v.criterion,
                "plain": v.plain,
                "matched": v.matched,
                "cheaper_than_plain": v.cheaper_than_plain(),
                "cheaper_than_matched": v.cheaper_than_matched(),
            })).collect::<Vec<_>>(),
            "comparison": self.comparison,
            "comparison_sentence": self.comparison_sentence,
        })
    }

    /// The record of a converged main-sweep row.
    pub fn record(&self, gait: GaitKind, knee: KneeKind, speed: f64) -> Option<&GaitRecord> {
        self.records
            .iter()
            .find(|r| {
                r.gait == gait && r.knee == knee && same_speed(r.speed_kmh, speed) && r.success
            })
            .map(|r| &r.record)
    }

    /// The claims of SPEC §11 on the main sweep's rows.
    fn check_claims(&self, results: &ReproductionResults, speeds: &[f64]) -> Vec<Claim> {
        let main: Vec<&SweepRow> = results.rows_of(MAIN_RUN).collect();
        let row = |gait, knee, speed| results.main_row(gait, knee, speed);
        let (c, r) = (KneeKind::Crossed, KneeKind::Revolute);
        // The converged rows of `gaits` x `knees` at the speeds `at` keeps.
        let deciding = |gaits: &[GaitKind], knees: &[KneeKind], at: &dyn Fn(f64) -> bool| {
            main.iter()
                .filter(|x| {
                    x.success
                        && gaits.contains(&x.gait)
                        && knees.contains(&x.knee)
                        && at(x.speed_kmh)
                })
                .map(|x| {
                    format!(
                        "gait {} {} {} km/h: {:.2} ({})",
                        x.gait.number(),
                        x.knee,
                        x.speed_kmh,
                        x.criterion,
                        x.origin
                    )
                })
                .collect::<Vec<_>>()
        };
        let pairs = |gait: GaitKind, filter: &dyn Fn(f64) -> bool| -> Vec<(f64, f64, f64)> {
            speeds
                .iter()
                .filter(|&&s| filter(s))
                .filter_map(|&s| Some((s, row(gait, c, s)?.criterion, row(gait, r, s)?.criterion)))
                .collect()
        };
        let compare = |p: &[(f64, f64, f64)]| -> (Option<bool>, String) {
            if p.is_empty() {
                return (None, "no speed where both knees converged".into());
            }
            let below = p.iter().filter(|(_, a, b)| a < b).count();
            let detail = p
                .iter()
                .map(|(s, a, b)| format!("{s} km/h: {a:.2} vs {b:.2}"))
                .collect::<Vec<_>>()
                .join("; ");
            (
                Some(below == p.len()),
                format!(
                    "crossed below revolute at {below} of {} speeds ({detail})",
                    p.len()
                ),
            )
        };
        let mut out = Vec::new();

        let pa = pairs(GaitKind::One, &|s| s < CLAIM_A_LIMIT_KMH);
        let (h, d) = compare(&pa);
        let above = pairs(GaitKind::One, &|s| s >= CLAIM_A_LIMIT_KMH);
        let above_text = if above.is_empty() {
            String::new()
        } else {
            let b = above.iter().filter(|(_, a, b)| a < b).count();
            format!(
                "; at and above {CLAIM_A_LIMIT_KMH} km/h crossed is below at {b} of {}",
                above.len()
            )
        };
        out.push(Claim {
            id: "a",
            text: "gait 1: C_W of the four-bar (crossed) knee below the revolute knee's for \
                   speeds under ~2.9 km/h",
            holds: h,
            numbers: format!("{d}{above_text}"),
            figures: vec!["fig13"],
            basins: deciding(&[GaitKind::One], &[c, r], &|_| true),
        });

        // (b), (c): ranges over the step at the figure speeds (gait 1).
        let ranges = |get: &dyn Fn(&GaitRecord) -> Option<f64>| -> Vec<(f64, f64, f64)> {
            self.series_speeds
                .iter()
                .filter_map(|&s| {
                    Some((
                        s,
                        get(self.record(GaitKind::One, c, s)?)?,
                        get(self.record(GaitKind::One, r, s)?)?,
                    ))
                })
                .collect()
        };
        let range_claim = |p: &[(f64, f64, f64)]| -> (Option<bool>, String) {
            if p.is_empty() {
                return (None, "no speed where both knees converged".into());
            }
            let less = p.iter().filter(|(_, a, b)| a < b).count();
            let detail = p
                .iter()
                .map(|(s, a, b)| format!("{s} km/h: {:.1} vs {:.1} mm", a * 1e3, b * 1e3))
                .collect::<Vec<_>>()
                .join("; ");
            (
                Some(less == p.len()),
                format!(
                    "range crossed vs revolute, smaller for crossed at {less} of {} ({detail})",
                    p.len()
                ),
            )
        };
        let zmp = ranges(&|rec| range(rec.samples.iter().filter_map(|s| s.zmp_x)));
        let (h, d) = range_claim(&zmp);
        out.push(Claim {
            id: "b",
            text: "the four-bar biped's ZMP varies less (range of zmp_x over single support, \
                   gait 1)",
            holds: h,
            numbers: d,
            figures: vec!["fig15"],
            basins: deciding(&[GaitKind::One], &[c, r], &|sp| {
                self.series_speeds.iter().any(|&x| same_speed(x, sp))
            }),
        });
        let com = ranges(&|rec| range(rec.samples.iter().map(|s| s.com[1])));
        let hip = ranges(&|rec| range(rec.samples.iter().map(|s| s.hip[1])));
        let (hc, dc) = range_claim(&com);
        let (hh, dh) = range_claim(&hip);
        out.push(Claim {
            id: "c",
            text: "the four-bar biped's CoM and hip heights vary less (range over the step, \
                   gait 1)",
            holds: match (hc, hh) {
                (Some(a), Some(b)) => Some(a && b),
                _ => None,
            },
            numbers: format!("CoM height: {dc}. Hip height: {dh}"),
            figures: vec!["fig17", "fig16"],
            basins: deciding(&[GaitKind::One], &[c, r], &|sp| {
                self.series_speeds.iter().any(|&x| same_speed(x, sp))
            }),
        });

        let pd = pairs(GaitKind::Two, &|_| true);
        let (h, d) = compare(&pd);
        out.push(Claim {
            id: "d",
            text: "gait 2: C_W of the four-bar (crossed) knee below the revolute knee's",
            holds: h,
            numbers: d,
            figures: vec!["fig18"],
            basins: deciding(&[GaitKind::Two], &[c, r], &|_| true),
        });

        let pe: Vec<(f64, KneeKind, f64, f64)> = speeds
            .iter()
            .flat_map(|&s| [c, r].map(|k| (s, k)))
            .filter_map(|(s, k)| {
                Some((
                    s,
                    k,
                    row(GaitKind::One, k, s)?.criterion,
                    row(GaitKind::Two, k, s)?.criterion,
                ))
            })
            .collect();
        let more = pe.iter().filter(|(_, _, g1, g2)| g2 > g1).count();
        out.push(Claim {
            id: "e",
            text: "gait 2 costs more than gait 1",
            holds: (!pe.is_empty()).then_some(more == pe.len()),
            numbers: if pe.is_empty() {
                "no (knee, speed) where both gaits converged".into()
            } else {
                format!(
                    "gait 2 above gait 1 in {more} of {} (knee, speed) pairs ({})",
                    pe.len(),
                    pe.iter()
                        .map(|(s, k, a, b)| format!("{k} {s} km/h: {b:.2} vs {a:.2}"))
                        .collect::<Vec<_>>()
                        .join("; ")
                )
            },
            figures: vec!["fig18"],
            basins: deciding(&[GaitKind::One, GaitKind::Two], &[c, r], &|_| true),
        });

        let pf: Vec<&SweepRow> = main
            .iter()
            .copied()
            .filter(|r| r.gait == GaitKind::Two && r.success)
            .collect();
        let larger = pf
            .iter()
            .filter(|r| r.criterion_ds > r.criterion_ss)
            .count();
        out.push(Claim {
            id: "f",
            text: "gait 2: double support takes the larger part of the energy (C_W,DS > \
                   C_W,SS)",
            holds: (!pf.is_empty()).then_some(larger == pf.len()),
            numbers: if pf.is_empty() {
                "no converged gait-2 case".into()
            } else {
                format!(
                    "DS part larger in {larger} of {} gait-2 cases ({})",
                    pf.len(),
                    pf.iter()
                        .map(|r| format!(
                            "{} {} km/h: DS {:.2} / SS {:.2}",
                            r.knee, r.speed_kmh, r.criterion_ds, r.criterion_ss
                        ))
                        .collect::<Vec<_>>()
                        .join("; ")
                )
            },
            figures: vec!["fig21", "fig19"],
            basins: deciding(&[GaitKind::Two], &[c, r, KneeKind::Open], &|_| true),
        });
        out
    }
}

/// The best converged, feasible `C_W` of every (variant, gait, speed) among all rows: the
/// main sweep's rows count as the variant of the base model's knee (its motor place, its
/// point mass), so a case run twice keeps the lower optimum.
fn best_costs(
    results: &ReproductionResults,
    plan: &ReproductionPlan,
) -> Vec<(String, GaitKind, f64, f64)> {
    let mut best: Vec<(String, GaitKind, f64, f64)> = Vec::new();
    for rr in &results.runs {
        let r = &rr.row;
        if !(r.success && r.criterion.is_finite()) {
            continue;
        }
        let name = if rr.run == MAIN_RUN {
            match plan.main.model_for(r.knee) {
                Ok(m) => variant_name(&m),
                Err(_) => continue,
            }
        } else {
            rr.run.clone()
        };
        match best
            .iter_mut()
            .find(|(n, g, s, _)| *n == name && *g == r.gait && same_speed(*s, r.speed_kmh))
        {
            Some(e) => e.3 = e.3.min(r.criterion),
            None => best.push((name, r.gait, r.speed_kmh, r.criterion)),
        }
    }
    best
}

/// The four-bar against the revolute knee per (four-bar variant, gait, speed), sorted by
/// gait, speed, then variant name.
fn knee_verdicts(results: &ReproductionResults, plan: &ReproductionPlan) -> Vec<KneeVerdict> {
    let best = best_costs(results, plan);
    let find = |prefix: &str, g: GaitKind, s: f64| {
        best.iter()
            .find(|(n, bg, bs, _)| n.starts_with(prefix) && *bg == g && same_speed(*bs, s))
            .map(|e| e.3)
    };
    let mut out: Vec<KneeVerdict> = best
        .iter()
        .filter(|(n, ..)| !n.starts_with("revolute"))
        .map(|(n, g, s, c)| KneeVerdict {
            gait: *g,
            speed_kmh: *s,
            variant: n.clone(),
            criterion: *c,
            plain: find("revolute / plain", *g, *s),
            matched: find("revolute / mass-matched", *g, *s),
        })
        .collect();
    out.sort_by(|a, b| {
        (a.gait.number(), a.speed_kmh)
            .partial_cmp(&(b.gait.number(), b.speed_kmh))
            .unwrap_or(std::cmp::Ordering::Equal)
            .then_with(|| a.variant.cmp(&b.variant))
    });
    out
}

/// The three-way comparison: each variant's rows at the reference speed.
fn comparison(results: &ReproductionResults, plan: &ReproductionPlan) -> Vec<ComparisonRow> {
    plan.variants
        .iter()
        .map(|(v, _)| {
            let rows: Vec<&SweepRow> = results.rows_of(&v.name).collect();
            let get = |g: GaitKind| rows.iter().copied().find(|r| r.gait == g);
            let cw = |g| get(g).filter(|r| r.success).map(|r| r.criterion);
            ComparisonRow {
                variant: v.name.clone(),
                gait1: cw(GaitKind::One),
                gait2: cw(GaitKind::Two),
                gait2_run: get(GaitKind::Two).is_some(),
                status: [get(GaitKind::One), get(GaitKind::Two)]
                    .iter()
                    .flatten()
                    .map(|r| format!("gait {}: {}", r.gait.number(), r.status.name()))
                    .collect::<Vec<_>>()
                    .join(", "),
            }
        })
        .collect()
}

/// What the four-bar vs revolute comparison depends on, in our numbers.
fn comparison_sentence(table: &[ComparisonRow]) -> String {
    let get = |prefix: &str, gait: usize| {
        table
            .iter()
            .find(|r| r.variant.starts_with(prefix))
            .and_then(|r| if gait == 1 { r.gait1 } else { r.gait2 })
    };
    let mut parts = Vec::new();
    for gait in [1, 2] {
        let plain = get("revolute / plain", gait);
        let matched = get("revolute / mass", gait);
        let mut cmp = Vec::new();
        for fb in [
            "crossed / shin_b",
            "crossed / flexion",
            "open / shin_b",
            "open / flexion",
        ] {
            let Some(x) = get(fb, gait) else { continue };
            let vs = |name: &str, y: Option<f64>| {
                y.map(|y| {
                    format!(
                        "{} than the {name} revolute knee ({:+.0} %)",
                        if x < y { "lower" } else { "higher" },
                        100.0 * (x - y) / y
                    )
                })
            };
            let v: Vec<String> = [vs("plain", plain), vs("mass-matched", matched)]
                .into_iter()
                .flatten()
                .collect();
            if !v.is_empty() {
                cmp.push(format!("{fb}: {}", v.join(", ")));
            }
        }
        if !cmp.is_empty() {
            parts.push(format!("Gait {gait}: {}.", cmp.join("; ")));
        }
    }
    let mut out = String::from(
        "Whether the four-bar knee beats the revolute one depends on where the knee motor \
         sits (its torque ratio mu: shin_b vs the ideal flexion motor), on the assembly \
         (crossed vs open) and on the bars' extra mass (plain vs mass-matched revolute \
         knee), as the table shows. ",
    );
    if parts.is_empty() {
        out.push_str("No four-bar/revolute pair converged, so nothing can be said here.");
    } else {
        out.push_str(&parts.join(" "));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::Status;

    fn row(gait: GaitKind, knee: KneeKind, speed: f64, cw: f64, ok: bool) -> SweepRow {
        // Through the file format, so that fields added later take their defaults.
        serde_json::from_value(serde_json::json!({
            "gait": gait.number(), "knee": knee, "speed_kmh": speed,
            "status": if ok { Status::Converged } else { Status::MaxIterations },
            "success": ok, "feasible": ok, "criterion": cw, "criterion_ds": cw * 0.6,
            "criterion_ss": cw * 0.4, "step_length": 0.5, "duration": 0.8,
            "duration_ds": 0.0, "max_violation": -1e-3, "iterations": 10, "warm": false,
            "elapsed_s": 0.0, "params": [],
        }))
        .unwrap()
    }

    fn results(rows: Vec<(String, SweepRow)>, speeds: Vec<f64>) -> ReproductionResults {
        ReproductionResults {
            fbknee_version: "test".into(),
            quick: true,
            speeds_kmh: speeds,
            model: Model::default(),
            elapsed_s: 1.0,
            runs: rows
                .into_iter()
                .map(|(run, row)| RunRow { run, row })
                .collect(),
        }
    }

    #[test]
    fn the_variants_are_named_by_their_knee_and_the_base_revolute_is_plain() {
        let v = knee_variants(&Model::default());
        let names: Vec<&str> = v.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            &names[..5],
            &[
                "crossed / shin_b",
                "crossed / flexion",
                "open / shin_b",
                "open / flexion",
                "revolute / plain"
            ]
        );
        assert!(
            names[5].starts_with("revolute / mass-matched ("),
            "{}",
            names[5]
        );
        let mut m = Model::default();
        m.knee.kind = KneeKind::Revolute;
        assert_eq!(variant_name(&m), "revolute / plain");
    }

    #[test]
    fn claim_a_holds_only_when_crossed_is_below_at_every_speed_under_the_limit() {
        let (g1, c, r) = (GaitKind::One, KneeKind::Crossed, KneeKind::Revolute);
        let main = |cw_c: f64| {
            vec![
                (MAIN_RUN.into(), row(g1, c, 2.0, cw_c, true)),
                (MAIN_RUN.into(), row(g1, r, 2.0, 50.0, true)),
                (MAIN_RUN.into(), row(g1, c, 2.2, 40.0, true)),
                (MAIN_RUN.into(), row(g1, r, 2.2, 50.0, true)),
            ]
        };
        let a = Assessment::new(&results(main(45.0), vec![2.0, 2.2])).unwrap();
        assert_eq!(a.claims[0].id, "a");
        assert_eq!(a.claims[0].holds, Some(true), "{}", a.claims[0].numbers);
        let a = Assessment::new(&results(main(55.0), vec![2.0, 2.2])).unwrap();
        assert_eq!(a.claims[0].holds, Some(false));
        assert!(
            a.claims[0].numbers.contains("1 of 2"),
            "{}",
            a.claims[0].numbers
        );
        // Nothing converged: the claim cannot be judged.
        let none = vec![(MAIN_RUN.to_string(), row(g1, c, 2.0, 45.0, false))];
        let a = Assessment::new(&results(none, vec![2.0, 2.2])).unwrap();
        assert_eq!(a.claims[0].holds, None);
        assert_eq!(a.claims.len(), 6);
    }

    #[test]
    fn knee_verdicts_take_the_best_optimum_of_a_case_run_twice() {
        let (g1, c, r) = (GaitKind::One, KneeKind::Crossed, KneeKind::Revolute);
        let rows = vec![
            // The main sweep's crossed knee is the crossed / shin_b variant.
            (MAIN_RUN.into(), row(g1, c, 2.2, 60.0, true)),
            (MAIN_RUN.into(), row(g1, r, 2.2, 50.0, true)),
            ("crossed / shin_b".into(), row(g1, c, 2.2, 45.0, true)),
            (
                "open / shin_b".into(),
                row(g1, KneeKind::Open, 2.2, 55.0, true),
            ),
            // Not converged: never compared.
            (
                "open / flexion".into(),
                row(g1, KneeKind::Open, 2.2, 1.0, false),
            ),
        ];
        let a = Assessment::new(&results(rows, vec![2.2])).unwrap();
        let v = &a.knee_verdicts;
        assert_eq!(v.len(), 2, "{v:?}");
        assert_eq!(v[0].variant, "crossed / shin_b");
        assert_eq!(v[0].criterion, 45.0);
        assert_eq!(v[0].plain, Some(50.0));
        assert_eq!(v[0].cheaper_than_plain(), Some(true));
        assert_eq!(v[0].matched, None);
        assert_eq!(v[1].variant, "open / shin_b");
        assert_eq!(v[1].cheaper_than_plain(), Some(false));
    }

    #[test]
    fn results_round_trip_through_their_file_and_a_foreign_file_is_refused() {
        let rows = vec![(
            MAIN_RUN.to_string(),
            row(GaitKind::One, KneeKind::Crossed, 2.2, 45.0, true),
        )];
        let r = results(rows, vec![2.2]);
        let dir = std::env::temp_dir().join(format!("fbknee-claims-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("results.json");
        std::fs::write(&p, r.to_json()).unwrap();
        assert_eq!(ReproductionResults::read(&p).unwrap(), r);
        std::fs::write(&p, b"[1, 2]").unwrap();
        let e = ReproductionResults::read(&p).unwrap_err();
        assert!(matches!(e, Error::BadFile { .. }), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_plan_refuses_a_bad_speed_naming_the_sweep() {
        let e = ReproductionPlan::new(&Model::default(), true, Some(&[-1.0])).unwrap_err();
        assert!(e.to_string().contains("the sweep"), "{e}");
        let p = ReproductionPlan::new(&Model::default(), true, Some(&[2.2])).unwrap();
        assert_eq!(p.variants.len(), 6);
        assert_eq!(p.n_cases(), 6 + 6);
    }
}
