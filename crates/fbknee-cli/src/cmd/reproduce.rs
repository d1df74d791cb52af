//! `fbknee reproduce`: runs the sweeps behind the paper's figures (SPEC §11), draws
//! Figs. 4, 6–8 and 13–21, and writes `REPORT.md`, which checks each claim of SPEC §11
//! against our numbers (HOLDS / DOES NOT HOLD, with the figure that shows it) and gives
//! the three-way comparison of the knees at 2.2 km/h.
//!
//! The sweeps go through [`fbknee_core::sweep::run_sweep`]; the time-series figures
//! re-evaluate the optimal parameters of the sweep rows with a full record. Exit code 0
//! when every optimisation converged to a feasible gait (whatever the claims say), 1
//! otherwise (everything is still written), 2 for bad input.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use fbknee_core::gait::optimize::OptimizeSettings;
use fbknee_core::gait::{kmh_to_mps, Gait, GaitKind, GaitRecord};
use fbknee_core::model::write_atomic;
use fbknee_core::sweep::{run_sweep, SweepRow, SweepSpec};
use fbknee_core::{KneeKind, Model, MotorPlace};

use super::fourbar::figures::{KinematicsFigure, PosturesFigure};
use super::fourbar::Analysis;
use super::sweep::{speeds_parser, SpeedList};
use super::{jobs_flag, prepare_output_dir, InputError, ModelFlag};
use crate::figures::{self, Labelled};
use crate::plot;

/// The speed of the time-series figures and of the three-way comparison (km/h).
const REFERENCE_KMH: f64 = 2.2;
/// Claim (a) holds for speeds below this (km/h).
const CLAIM_A_LIMIT_KMH: f64 = 2.9;

/// Flags of `fbknee reproduce`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Full run: gaits 1 and 2, crossed and revolute knees, 1.0:4.0:0.2 km/h \
    (gait 2 with 4 starts), plus the knee variants at 2.2 km/h (crossed and open knees with \
    the shin_b and the flexion motor, the revolute knee plain and mass-matched). --quick: \
    2.0, 2.2 and 2.6 km/h, one start, the variants for gait 1 only.\n\nExit code 0 when \
    every optimisation converged to a feasible gait (claims may still fail); 1 otherwise \
    (REPORT.md and the figures are still written); 2 for bad input.\n\nExamples:\n  fbknee \
    reproduce --out repro --quick\n  fbknee reproduce --out repro --jobs 8"
)]
pub struct ReproduceArgs {
    /// Output folder (created if needed): REPORT.md, figNN.svg and figNN.png, and the
    /// rows of every optimisation in results.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// A short run: 2.0, 2.2 and 2.6 km/h, one start per case, the knee variants for
    /// gait 1 only.
    #[arg(long)]
    pub quick: bool,

    /// Threads of each sweep, 1 to 1024 (no more than a sweep can use) [default: the
    /// number of cores].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub jobs: Option<usize>,

    /// `--model FILE`.
    #[command(flatten)]
    pub model: ModelFlag,

    /// Override of the speeds of the main sweep (for tests).
    #[arg(long, hide = true, value_parser = speeds_parser(), allow_hyphen_values = true)]
    pub speeds: Option<SpeedList>,
}

/// A labelled table of `(speed, C_W in double support, C_W in single support)`.
type OwnedParts = (String, Vec<(f64, f64, f64)>);

/// One knee variant of the three-way comparison.
#[derive(Debug, Clone)]
struct Variant {
    /// Its name in the report.
    name: String,
    /// The knee kind.
    knee: KneeKind,
    /// The model (knee kind set by the sweep).
    model: Model,
}

/// One sweep of the run and its rows.
struct Job {
    spec: SweepSpec,
    rows: Vec<SweepRow>,
}

impl ReproduceArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        let jobs = jobs_flag(self.jobs)?;
        let base = self.model.load()?;
        let speeds: Vec<f64> = match &self.speeds {
            Some(s) => s.0.clone(),
            None if self.quick => vec![2.0, 2.2, 2.6],
            None => (0..=15).map(|i| snap(1.0 + 0.2 * i as f64)).collect(),
        };
        let settings = OptimizeSettings {
            starts: 1,
            ..OptimizeSettings::default()
        };
        let starts_gait2 = if self.quick { None } else { Some(4) };
        let both = vec![GaitKind::One, GaitKind::Two];
        let variant_gaits = if self.quick {
            vec![GaitKind::One]
        } else {
            both.clone()
        };

        let dir = &self.out;
        prepare_output_dir("--out", dir)?;

        // The main sweep, then the variants at the reference speed.
        let main_spec = SweepSpec {
            gaits: both.clone(),
            knees: vec![KneeKind::Crossed, KneeKind::Revolute],
            speeds_kmh: speeds.clone(),
            model: base.clone(),
            settings: settings.clone(),
            starts_gait2,
            warm_start: true,
            // compile fix only (the sharing pass is wired by reproduce's owner)
            share_basins: false,
            share_rounds: fbknee_core::sweep::DEFAULT_SHARE_ROUNDS,
            search: false,
        };
        main_spec
            .validate()
            .map_err(|e| InputError::new(format!("the sweep: {e}")))?;
        let variants = variants(&base);
        let mut specs = vec![main_spec];
        for v in &variants {
            specs.push(SweepSpec {
                gaits: variant_gaits.clone(),
                knees: vec![v.knee],
                speeds_kmh: vec![REFERENCE_KMH],
                model: v.model.clone(),
                settings: settings.clone(),
                starts_gait2,
                warm_start: false,
                // compile fix only (the sharing pass is wired by reproduce's owner)
                share_basins: false,
                share_rounds: fbknee_core::sweep::DEFAULT_SHARE_ROUNDS,
                search: false,
            });
        }
        for s in &specs[1..] {
            s.validate()
                .map_err(|e| InputError::new(format!("a knee variant: {e}")))?;
        }
        writeln!(
            out,
            "reproduce: {} sweeps ({} optimisations) on {jobs} thread{} each",
            specs.len(),
            specs.iter().map(|s| s.cases().len()).sum::<usize>(),
            if jobs == 1 { "" } else { "s" }
        )?;
        let t0 = std::time::Instant::now();
        let results: Vec<anyhow::Result<Vec<SweepRow>>> = std::thread::scope(|scope| {
            let handles: Vec<_> = specs
                .iter()
                .map(|spec| scope.spawn(move || Ok(run_sweep(spec, jobs, &[], |_| {})?)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err(anyhow!("a sweep panicked")))
                })
                .collect()
        });
        let mut runs = Vec::with_capacity(specs.len());
        for (spec, rows) in specs.into_iter().zip(results) {
            runs.push(Job { spec, rows: rows? });
        }
        let elapsed = t0.elapsed().as_secs_f64();
        writeln!(out, "optimisations done in {elapsed:.1} s")?;

        let all: Vec<(&str, &SweepRow)> = runs[0]
            .rows
            .iter()
            .map(|r| ("main sweep", r))
            .chain(
                runs[1..]
                    .iter()
                    .zip(&variants)
                    .flat_map(|(j, v)| j.rows.iter().map(move |r| (v.name.as_str(), r))),
            )
            .collect();
        let mut json = serde_json::to_vec_pretty(
            &all.iter()
                .map(|(name, r)| serde_json::json!({ "run": name, "row": r }))
                .collect::<Vec<_>>(),
        )?;
        json.push(b'\n');
        write_atomic(&dir.join("results.json"), &json)?;

        let report = Report::new(&runs[0], &runs[1..], &variants, self.quick, elapsed);
        let figs = report.write_figures(dir, &base)?;
        let text = report.markdown(&figs);
        write_atomic(&dir.join("REPORT.md"), text.as_bytes())?;
        writeln!(out, "figures: {}", figs.files.join(", "))?;
        writeln!(out, "report written to {}", dir.join("REPORT.md").display())?;
        for line in &report.verdict_lines {
            writeln!(out, "  {line}")?;
        }

        let failed: Vec<String> = all
            .iter()
            .filter(|(_, r)| !r.success)
            .map(|(name, r)| {
                format!(
                    "{name}: gait {} {} {} km/h ({})",
                    r.gait.number(),
                    r.knee,
                    r.speed_kmh,
                    r.status.name()
                )
            })
            .collect();
        if failed.is_empty() {
            Ok(())
        } else {
            Err(anyhow!(
                "{} of {} optimisations did not converge to a feasible gait: {}; REPORT.md \
                 lists them",
                failed.len(),
                all.len(),
                failed.join(", ")
            ))
        }
    }
}

/// Rounds to 12 significant digits.
fn snap(v: f64) -> f64 {
    format!("{v:.11e}").parse().unwrap_or(v)
}

/// The six knees of the three-way comparison.
fn variants(base: &Model) -> Vec<Variant> {
    let mut out = Vec::new();
    for knee in [KneeKind::Crossed, KneeKind::Open] {
        for motor in [MotorPlace::ShinB, MotorPlace::Flexion] {
            let mut m = base.clone();
            m.knee.kind = knee;
            m.knee.motor = motor;
            out.push(Variant {
                name: format!("{knee} / {}", motor.name()),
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
    out.push(Variant {
        name: "revolute / plain".into(),
        knee: KneeKind::Revolute,
        model: plain,
    });
    out.push(Variant {
        name: format!(
            "revolute / mass-matched ({:.2} kg per knee)",
            matched.knee.revolute_point_mass
        ),
        knee: KneeKind::Revolute,
        model: matched,
    });
    out
}

/// The figures written, by claim.
struct Figures {
    /// Every file name written.
    files: Vec<String>,
}

/// What the report is made of.
struct Report<'a> {
    main: &'a Job,
    variants: Vec<(&'a Variant, &'a Job)>,
    quick: bool,
    elapsed: f64,
    /// The speeds of the time-series figures.
    series_speeds: Vec<f64>,
    /// The reference speed of Figs. 19 and 20 (the sweep's nearest to 2.2 km/h).
    reference: f64,
    /// Full records of the main sweep's rows: (gait, knee, speed) -> record.
    records: Vec<(GaitKind, KneeKind, f64, GaitRecord, bool)>,
    /// One line per claim, for stdout.
    verdict_lines: Vec<String>,
}

fn same_speed(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

fn fmt_cw(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.2}"),
        _ => "—".into(),
    }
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

fn verdict(holds: Option<bool>) -> &'static str {
    match holds {
        Some(true) => "HOLDS",
        Some(false) => "DOES NOT HOLD",
        None => "CANNOT BE CHECKED (no converged pair)",
    }
}

impl<'a> Report<'a> {
    fn new(
        main: &'a Job,
        variant_jobs: &'a [Job],
        variants: &'a [Variant],
        quick: bool,
        elapsed: f64,
    ) -> Self {
        let speeds = &main.spec.speeds_kmh;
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
        for r in &main.rows {
            let wanted = series_speeds.iter().any(|&s| same_speed(s, r.speed_kmh))
                || same_speed(r.speed_kmh, reference);
            if !wanted || r.params.is_empty() {
                continue;
            }
            let Ok(model) = main.spec.model_for(r.knee) else {
                continue;
            };
            let rec = Gait::new(&model, r.gait, kmh_to_mps(r.speed_kmh))
                .and_then(|g| g.evaluate(&r.params, true))
                .ok()
                .and_then(|e| e.record);
            if let Some(rec) = rec {
                records.push((r.gait, r.knee, r.speed_kmh, rec, r.success));
            }
        }
        let mut report = Report {
            main,
            variants: variants.iter().zip(variant_jobs).collect(),
            quick,
            elapsed,
            series_speeds,
            reference,
            records,
            verdict_lines: Vec::new(),
        };
        report.verdict_lines = report.claims().iter().map(|c| c.short()).collect();
        report
    }

    /// The converged row of the main sweep.
    fn row(&self, gait: GaitKind, knee: KneeKind, speed: f64) -> Option<&SweepRow> {
        self.main
            .rows
            .iter()
            .find(|r| r.gait == gait && r.knee == knee && same_speed(r.speed_kmh, speed))
            .filter(|r| r.success)
    }

    fn record(&self, gait: GaitKind, knee: KneeKind, speed: f64) -> Option<&GaitRecord> {
        self.records
            .iter()
            .find(|(g, k, s, _, ok)| *g == gait && *k == knee && same_speed(*s, speed) && *ok)
            .map(|(_, _, _, r, _)| r)
    }

    /// The claims of SPEC §11, checked.
    fn claims(&self) -> Vec<Claim> {
        let speeds = &self.main.spec.speeds_kmh;
        let (c, r) = (KneeKind::Crossed, KneeKind::Revolute);
        let pairs = |gait: GaitKind, filter: &dyn Fn(f64) -> bool| -> Vec<(f64, f64, f64)> {
            speeds
                .iter()
                .filter(|&&s| filter(s))
                .filter_map(|&s| {
                    Some((
                        s,
                        self.row(gait, c, s)?.criterion,
                        self.row(gait, r, s)?.criterion,
                    ))
                })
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
            figure: "fig13",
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
        let range_claim = |p: &[(f64, f64, f64)], unit_mm: bool| -> (Option<bool>, String) {
            if p.is_empty() {
                return (None, "no speed where both knees converged".into());
            }
            let less = p.iter().filter(|(_, a, b)| a < b).count();
            let f = if unit_mm { 1000.0 } else { 1.0 };
            let detail = p
                .iter()
                .map(|(s, a, b)| format!("{s} km/h: {:.1} vs {:.1} mm", a * f, b * f))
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
        let (h, d) = range_claim(&zmp, true);
        out.push(Claim {
            id: "b",
            text: "the four-bar biped's ZMP varies less (range of zmp_x over single support, \
                   gait 1)",
            holds: h,
            numbers: d,
            figure: "fig15",
        });
        let com = ranges(&|rec| range(rec.samples.iter().map(|s| s.com[1])));
        let hip = ranges(&|rec| range(rec.samples.iter().map(|s| s.hip[1])));
        let (hc, dc) = range_claim(&com, true);
        let (hh, dh) = range_claim(&hip, true);
        out.push(Claim {
            id: "c",
            text: "the four-bar biped's CoM and hip heights vary less (range over the step, \
                   gait 1)",
            holds: match (hc, hh) {
                (Some(a), Some(b)) => Some(a && b),
                _ => None,
            },
            numbers: format!("CoM height: {dc}. Hip height: {dh}"),
            figure: "fig17, fig16",
        });

        let pd = pairs(GaitKind::Two, &|_| true);
        let (h, d) = compare(&pd);
        out.push(Claim {
            id: "d",
            text: "gait 2: C_W of the four-bar (crossed) knee below the revolute knee's",
            holds: h,
            numbers: d,
            figure: "fig18",
        });

        let pe: Vec<(f64, KneeKind, f64, f64)> = speeds
            .iter()
            .flat_map(|&s| [c, r].map(|k| (s, k)))
            .filter_map(|(s, k)| {
                Some((
                    s,
                    k,
                    self.row(GaitKind::One, k, s)?.criterion,
                    self.row(GaitKind::Two, k, s)?.criterion,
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
            figure: "fig18",
        });

        let pf: Vec<&SweepRow> = self
            .main
            .rows
            .iter()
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
            figure: "fig21, fig19",
        });
        out
    }

    /// Draws every figure, SVG and PNG.
    fn write_figures(&self, dir: &Path, base: &Model) -> anyhow::Result<Figures> {
        let mut files = Vec::new();
        let mut crossed = base.clone();
        crossed.knee.kind = KneeKind::Crossed;
        crossed.validate()?;
        let analysis = Analysis::new(&crossed)?;
        let (c, r) = (KneeKind::Crossed, KneeKind::Revolute);
        let labels: Vec<(GaitKind, KneeKind, f64, String)> = self
            .records
            .iter()
            .map(|(g, k, s, _, ok)| {
                (
                    *g,
                    *k,
                    *s,
                    format!(
                        "gait {} {k} {s} km/h{}",
                        g.number(),
                        if *ok { "" } else { " (not converged)" }
                    ),
                )
            })
            .collect();
        let labelled = |pick: &dyn Fn(GaitKind, KneeKind, f64) -> bool| -> Vec<Labelled> {
            self.records
                .iter()
                .zip(&labels)
                .filter(|((g, k, s, _, _), _)| pick(*g, *k, *s))
                .map(|((_, _, _, rec, _), (_, _, _, l))| (l.as_str(), rec))
                .collect()
        };
        let at_series = |s: f64| self.series_speeds.iter().any(|&x| same_speed(x, s));
        let g1_series = labelled(&|g, _, s| g == GaitKind::One && at_series(s));
        let g12_ref = labelled(&|_, k, s| k == c && same_speed(s, self.reference));
        let g2_ref = labelled(&|g, _, s| g == GaitKind::Two && same_speed(s, self.reference));
        let costs = |gait: GaitKind, prefix: &str| -> Vec<(String, Vec<(f64, f64)>)> {
            [c, r]
                .iter()
                .map(|&k| {
                    let pts = self
                        .main
                        .rows
                        .iter()
                        .filter(|x| x.gait == gait && x.knee == k && x.success)
                        .map(|x| (x.speed_kmh, x.criterion))
                        .collect();
                    (format!("{prefix}{k}"), pts)
                })
                .collect()
        };
        let fig13 = costs(GaitKind::One, "");
        let mut fig18 = costs(GaitKind::Two, "gait 2 ");
        fig18.extend(costs(GaitKind::One, "gait 1 "));
        let parts: Vec<OwnedParts> = [c, r]
            .iter()
            .map(|&k| {
                let pts = self
                    .main
                    .rows
                    .iter()
                    .filter(|x| x.gait == GaitKind::Two && x.knee == k && x.success)
                    .map(|x| (x.speed_kmh, x.criterion_ds, x.criterion_ss))
                    .collect();
                (format!("gait 2 {k}"), pts)
            })
            .collect();
        let parts_ref: Vec<figures::PartsSeries> =
            parts.iter().map(|(l, p)| (l.as_str(), p.clone())).collect();

        for ext in ["svg", "png"] {
            let p = |name: &str| dir.join(format!("{name}.{ext}"));
            let mut done = |name: &str, r: anyhow::Result<()>| -> anyhow::Result<()> {
                r.with_context(|| format!("drawing {name}.{ext}"))?;
                files.push(format!("{name}.{ext}"));
                Ok(())
            };
            done(
                "fig04_06_08",
                plot::render_to_file(
                    &p("fig04_06_08"),
                    "--out",
                    &KinematicsFigure::new(&analysis),
                ),
            )?;
            done(
                "fig07",
                plot::render_to_file(&p("fig07"), "--out", &PosturesFigure::new(&analysis)),
            )?;
            done(
                "fig13",
                figures::cost_vs_speed(
                    &p("fig13"),
                    "Gait 1: C_W against speed (cf. paper Fig. 13)",
                    &as_ref2(&fig13),
                ),
            )?;
            done(
                "fig18",
                figures::cost_vs_speed(
                    &p("fig18"),
                    "Gait 2 (and gait 1 for comparison): C_W against speed (cf. paper Fig. 18)",
                    &as_ref2(&fig18),
                ),
            )?;
            done("fig21", figures::ds_vs_ss(&p("fig21"), &parts_ref))?;
            let series: [(&str, &[Labelled]); 6] = [
                ("fig14", &g1_series),
                ("fig15", &g1_series),
                ("fig16", &g1_series),
                ("fig17", &g1_series),
                ("fig19", &g12_ref),
                ("fig20", &g2_ref),
            ];
            for (name, s) in series {
                if s.is_empty() {
                    continue;
                }
                let path = p(name);
                let r = match name {
                    "fig14" => figures::vertical_reaction(&path, s),
                    "fig15" => figures::zmp(&path, s, &base.foot),
                    "fig16" => figures::hip_height(&path, s),
                    "fig17" => figures::com_height(&path, s),
                    "fig19" => figures::potential_energy(&path, s),
                    _ => figures::com_position(&path, s),
                };
                done(name, r)?;
            }
        }
        Ok(Figures { files })
    }

    /// `REPORT.md`.
    fn markdown(&self, figs: &Figures) -> String {
        let mut s = String::new();
        let speeds = &self.main.spec.speeds_kmh;
        let _ = writeln!(s, "# fbknee reproduce: the claims of SPEC §11\n");
        let _ = writeln!(
            s,
            "Run: {} ({} speeds: {} km/h; gait 2 with {} start(s)); knee variants at {} km/h \
             for gait{}. fbknee {}; optimisations took {:.0} s.\n",
            if self.quick { "--quick" } else { "full" },
            speeds.len(),
            speeds
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            self.main.spec.settings_for(GaitKind::Two).starts,
            REFERENCE_KMH,
            if self
                .variants
                .first()
                .is_some_and(|(_, j)| j.spec.gaits.len() > 1)
            {
                "s 1 and 2"
            } else {
                " 1 only"
            },
            env!("CARGO_PKG_VERSION"),
            self.elapsed
        );
        let _ = writeln!(
            s,
            "Only optimisations that converged to a feasible gait are compared; the others \
             are listed under *Failed cases*. Time-series figures (14–17) are at {} km/h; \
             Figs. 19–20 at {} km/h. The crossed knee is the four-bar of the main sweep.\n",
            self.series_speeds
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            self.reference
        );
        let _ = writeln!(s, "## Claims\n");
        for c in self.claims() {
            let _ = writeln!(
                s,
                "- **({})** {} — **{}**. {}. Figure: {}.",
                c.id,
                c.text,
                verdict(c.holds),
                c.numbers,
                c.figure
                    .split(", ")
                    .map(|f| format!("`{f}.svg`/`{f}.png`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        let _ = writeln!(
            s,
            "\nFigs. 4, 6 and 8 (ICR path, theta(alpha), mu(theta), singular configurations) \
             of the crossed knee are `fig04_06_08.svg`/`.png`; Fig. 7 (postures) is \
             `fig07.svg`/`.png`.\n"
        );

        let _ = writeln!(s, "## Three-way comparison at {REFERENCE_KMH} km/h\n");
        let _ = writeln!(
            s,
            "C_W in (N m)² s / m; — where the case did not converge (or was not run).\n"
        );
        let _ = writeln!(
            s,
            "| knee / motor or mass | gait 1 C_W | gait 2 C_W | status |"
        );
        let _ = writeln!(s, "|---|---|---|---|");
        let mut table: Vec<(&str, Option<f64>, Option<f64>)> = Vec::new();
        for (v, j) in &self.variants {
            let (a, ra) = cw(j, GaitKind::One);
            let (b, rb) = cw(j, GaitKind::Two);
            let status = [ra, rb]
                .iter()
                .flatten()
                .map(|r| format!("gait {}: {}", r.gait.number(), r.status.name()))
                .collect::<Vec<_>>()
                .join(", ");
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                v.name,
                fmt_cw(a),
                if rb.is_none() {
                    "not run".into()
                } else {
                    fmt_cw(b)
                },
                status
            );
            table.push((v.name.as_str(), a, b));
        }
        let _ = writeln!(s, "\n{}\n", self.comparison_sentence(&table));

        let _ = writeln!(s, "## Main sweep (C_W)\n");
        let _ = writeln!(s, "| speed (km/h) | gait 1 crossed | gait 1 revolute | gait 2 crossed | gait 2 revolute |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for &v in speeds {
            let cell = |g, k| fmt_cw(self.row(g, k, v).map(|r| r.criterion));
            let _ = writeln!(
                s,
                "| {v} | {} | {} | {} | {} |",
                cell(GaitKind::One, KneeKind::Crossed),
                cell(GaitKind::One, KneeKind::Revolute),
                cell(GaitKind::Two, KneeKind::Crossed),
                cell(GaitKind::Two, KneeKind::Revolute)
            );
        }

        let _ = writeln!(s, "\n## Failed cases\n");
        let failed: Vec<String> = self
            .main
            .rows
            .iter()
            .map(|r| ("main sweep", r))
            .chain(
                self.variants
                    .iter()
                    .flat_map(|(v, j)| j.rows.iter().map(move |r| (v.name.as_str(), r))),
            )
            .filter(|(_, r)| !r.success)
            .map(|(name, r)| {
                format!(
                    "- {name}: gait {} {} {} km/h: status {}, feasible {}, C_W {}{}",
                    r.gait.number(),
                    r.knee,
                    r.speed_kmh,
                    r.status.name(),
                    r.feasible,
                    fmt_cw(Some(r.criterion)),
                    r.error
                        .as_deref()
                        .map(|e| format!(", error: {e}"))
                        .unwrap_or_default()
                )
            })
            .collect();
        if failed.is_empty() {
            let _ = writeln!(s, "None: every optimisation converged to a feasible gait.");
        } else {
            for f in failed {
                let _ = writeln!(s, "{f}");
            }
        }
        let _ = writeln!(s, "\n## Files\n");
        let _ = writeln!(
            s,
            "{}",
            figs.files
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(
            s,
            "\nEvery optimisation's row (parameters, status) is in `results.json`."
        );
        s
    }

    /// What the four-bar vs revolute comparison depends on, in our numbers.
    fn comparison_sentence(&self, table: &[(&str, Option<f64>, Option<f64>)]) -> String {
        let get = |prefix: &str, gait: usize| {
            table
                .iter()
                .find(|(n, _, _)| n.starts_with(prefix))
                .and_then(|(_, a, b)| if gait == 1 { *a } else { *b })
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
}

fn as_ref2(v: &[(String, Vec<(f64, f64)>)]) -> Vec<(&str, Vec<(f64, f64)>)> {
    v.iter().map(|(l, p)| (l.as_str(), p.clone())).collect()
}

/// C_W of a variant's gait (when it converged) and its row (when it ran).
fn cw(j: &Job, g: GaitKind) -> (Option<f64>, Option<&SweepRow>) {
    let row = j.rows.iter().find(|r| r.gait == g);
    (row.filter(|r| r.success).map(|r| r.criterion), row)
}

/// One checked claim.
struct Claim {
    id: &'static str,
    text: &'static str,
    holds: Option<bool>,
    numbers: String,
    figure: &'static str,
}

impl Claim {
    fn short(&self) -> String {
        format!("({}) {}: {}", self.id, verdict(self.holds), self.figure)
    }
}
