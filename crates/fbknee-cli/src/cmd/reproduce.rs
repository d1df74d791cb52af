//! `fbknee reproduce`: runs the sweeps behind the paper's figures (SPEC §11), draws
//! Figs. 4, 6–8 and 13–21, and writes `REPORT.md`, which checks each claim of SPEC §11
//! against our numbers (HOLDS / DOES NOT HOLD, with the figure that shows it) and gives
//! the three-way comparison of the knees at 2.2 km/h.
//!
//! The plan, `results.json`, the claims and the comparisons are the core's
//! ([`fbknee_core::report::claims`]; `fbknee.paper_claims` reads the same file); here are
//! the sweeps' threads, the figures and the Markdown. Exit code 0
//! when every optimisation converged to a feasible gait (whatever the claims say), 1
//! otherwise (everything is still written), 2 for bad input.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use fbknee_core::codesign::{codesign_threads, write_outputs, CodesignReport};
use fbknee_core::gait::GaitKind;
use fbknee_core::model::write_atomic;
use fbknee_core::report::claims::{
    same_speed, Assessment, ReproductionPlan, ReproductionResults, MAIN_RUN, REFERENCE_KMH,
};
use fbknee_core::sweep::{run_sweep, SweepRow, OWN_ORIGIN};
use fbknee_core::{KneeKind, Model};

use super::fourbar::figures::{KinematicsFigure, PosturesFigure};
use super::fourbar::Analysis;
use super::sweep::{speeds_parser, SpeedList};
use super::{jobs_flag, prepare_output_dir, InputError, ModelFlag};
use crate::figures::{self, Labelled};
use crate::plot;

/// Flags of `fbknee reproduce`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Full run: gaits 1 and 2, crossed, open and revolute knees, 1.0:4.0:0.2 km/h \
    (gait 2 with 4 starts; every row then re-optimised from its neighbours' optima, other \
    speeds and knees, until none improves), plus the knee variants at 2.2 km/h (crossed and open knees with \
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

impl ReproduceArgs {
    /// Runs the subcommand.
    pub fn run(self, out: &mut dyn Write) -> anyhow::Result<()> {
        let jobs = jobs_flag(self.jobs)?;
        let base = self.model.load()?;
        let plan = ReproductionPlan::new(
            &base,
            self.quick,
            self.speeds.as_ref().map(|s| s.0.as_slice()),
        )
        .map_err(|e| InputError::new(e.to_string()))?;
        let dir = &self.out;
        prepare_output_dir("--out", dir)?;
        let specs = plan.specs();
        writeln!(
            out,
            "reproduce: {} sweeps ({} optimisations) on {jobs} thread{} each",
            specs.len(),
            plan.n_cases(),
            if jobs == 1 { "" } else { "s" }
        )?;
        let t0 = std::time::Instant::now();
        let results: Vec<anyhow::Result<Vec<SweepRow>>> = std::thread::scope(|scope| {
            let handles: Vec<_> = specs
                .iter()
                .map(|&spec| scope.spawn(move || Ok(run_sweep(spec, jobs, &[], |_| {})?)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err(anyhow!("a sweep panicked")))
                })
                .collect()
        });
        let rows = results.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
        let elapsed = t0.elapsed().as_secs_f64();
        writeln!(out, "optimisations done in {elapsed:.1} s")?;

        let results = ReproductionResults::new(&plan, rows, elapsed);
        write_atomic(&dir.join("results.json"), &results.to_json())?;
        let assessment = Assessment::new(&results)?;
        let report = Report {
            plan: &plan,
            results: &results,
            a: &assessment,
        };
        let figs = report.write_figures(dir, &base)?;
        // The best four-bar knee for this robot (issue 20): the co-designs, each folder
        // as `fbknee codesign` writes it; a failure is reported, not fatal.
        let mut codesigns = Vec::new();
        for spec in plan.codesign_specs() {
            let sub = dir.join(format!("codesign-{}", spec.model.knee.kind));
            let r = codesign_threads(&spec, jobs, None).and_then(|r| {
                write_outputs(&r, &sub)?;
                Ok(r)
            });
            writeln!(
                out,
                "co-design {}: {}",
                spec.model.knee.kind,
                match &r {
                    Ok(r) => format!("C_W {:.3} ({})", r.winner().criterion, sub.display()),
                    Err(e) => format!("failed: {e}"),
                }
            )?;
            codesigns.push((spec.model.knee.kind, r.map_err(|e| e.to_string())));
        }
        let text = report.markdown(&figs) + &codesign_section(&results, &codesigns);
        write_atomic(&dir.join("REPORT.md"), text.as_bytes())?;
        writeln!(out, "figures: {}", figs.files.join(", "))?;
        writeln!(out, "report written to {}", dir.join("REPORT.md").display())?;
        for c in &assessment.claims {
            writeln!(out, "  {}", c.short())?;
        }

        let failed: Vec<String> = results
            .failed()
            .iter()
            .map(|rr| {
                let r = &rr.row;
                format!(
                    "{}: gait {} {} {} km/h ({})",
                    rr.run,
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
                results.runs.len(),
                failed.join(", ")
            ))
        }
    }
}

/// The figures written, by claim.
struct Figures {
    /// Every file name written.
    files: Vec<String>,
}

/// What the report is made of: the plan, its rows and the core's assessment of them.
struct Report<'a> {
    plan: &'a ReproductionPlan,
    results: &'a ReproductionResults,
    a: &'a Assessment,
}

fn fmt_cw(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.2}"),
        _ => "—".into(),
    }
}

impl Report<'_> {
    /// Draws every figure, SVG and PNG.
    fn write_figures(&self, dir: &Path, base: &Model) -> anyhow::Result<Figures> {
        let mut files = Vec::new();
        let mut crossed = base.clone();
        crossed.knee.kind = KneeKind::Crossed;
        crossed.validate()?;
        let analysis = Analysis::new(&crossed)?;
        let (c, o, r) = (KneeKind::Crossed, KneeKind::Open, KneeKind::Revolute);
        let labels: Vec<String> = self
            .a
            .records
            .iter()
            .map(|r| {
                format!(
                    "gait {} {} {} km/h{}",
                    r.gait.number(),
                    r.knee,
                    r.speed_kmh,
                    if r.success { "" } else { " (not converged)" }
                )
            })
            .collect();
        let labelled = |pick: &dyn Fn(GaitKind, KneeKind, f64) -> bool| -> Vec<Labelled> {
            self.a
                .records
                .iter()
                .zip(&labels)
                .filter(|(r, _)| pick(r.gait, r.knee, r.speed_kmh))
                .map(|(r, l)| (l.as_str(), &r.record))
                .collect()
        };
        let reference = self.a.reference_kmh;
        let at_series = |s: f64| self.a.series_speeds.iter().any(|&x| same_speed(x, s));
        let g1_series = labelled(&|g, _, s| g == GaitKind::One && at_series(s));
        let g12_ref = labelled(&|_, k, s| k == c && same_speed(s, reference));
        let g2_ref = labelled(&|g, _, s| g == GaitKind::Two && same_speed(s, reference));
        let costs = |gait: GaitKind, prefix: &str| -> Vec<(String, Vec<(f64, f64)>)> {
            [c, o, r]
                .iter()
                .map(|&k| {
                    let pts = self
                        .results
                        .rows_of(MAIN_RUN)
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
        let parts: Vec<OwnedParts> = [c, o, r]
            .iter()
            .map(|&k| {
                let pts = self
                    .results
                    .rows_of(MAIN_RUN)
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
        let a = self.a;
        let speeds = &self.plan.main.speeds_kmh;
        let list = |v: &[f64]| {
            v.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(s, "# fbknee reproduce: the claims of SPEC §11\n");
        let _ = writeln!(
            s,
            "Run: {} ({} speeds: {} km/h; gait 2 with {} start(s)); knee variants at {} km/h \
             for gait{}. fbknee {}; optimisations took {:.0} s.\n",
            if self.plan.quick { "--quick" } else { "full" },
            speeds.len(),
            list(speeds),
            self.plan.main.settings_for(GaitKind::Two).starts,
            REFERENCE_KMH,
            if self
                .plan
                .variants
                .first()
                .is_some_and(|(_, spec)| spec.gaits.len() > 1)
            {
                "s 1 and 2"
            } else {
                " 1 only"
            },
            self.results.fbknee_version,
            self.results.elapsed_s
        );
        let _ = writeln!(
            s,
            "Only optimisations that converged to a feasible gait are compared; the others \
             are listed under *Failed cases*. Time-series figures (14–17) are at {} km/h; \
             Figs. 19–20 at {} km/h. The crossed knee is the four-bar of the main sweep.\n",
            list(&a.series_speeds),
            a.reference_kmh
        );
        let _ = writeln!(s, "## Claims\n");
        for c in &a.claims {
            let _ = writeln!(
                s,
                "- **({})** {} — **{}**. {}. Figure: {}.",
                c.id,
                c.text,
                c.verdict(),
                c.numbers,
                c.figures
                    .iter()
                    .map(|f| format!("`{f}.svg`/`{f}.png`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            if !c.basins.is_empty() {
                let _ = writeln!(s, "  - Decided by: {}.", c.basins.join("; "));
            }
        }
        let _ = writeln!(
            s,
            "\nFigs. 4, 6 and 8 (ICR path, theta(alpha), mu(theta), singular configurations) \
             of the crossed knee are `fig04_06_08.svg`/`.png`; Fig. 7 (postures) is \
             `fig07.svg`/`.png`.\n"
        );

        let _ = writeln!(
            s,
            "## Four-bar cheaper than revolute? Per knee, gait and speed\n"
        );
        let _ = writeln!(
            s,
            "On the best optimum found for each case (a case run by the main sweep and by a \
             knee variant counts once, with its lower C_W). C_W in (N m)² s / m; the \
             difference is relative to the revolute knee.\n"
        );
        let _ = writeln!(
            s,
            "| gait | km/h | four-bar | C_W | revolute plain | vs plain | revolute \
             mass-matched | vs mass-matched |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        let vs = |x: f64, y: Option<f64>| match y {
            Some(y) => format!(
                "{} ({:+.1} %)",
                if x < y { "cheaper" } else { "dearer" },
                100.0 * (x - y) / y
            ),
            None => "—".into(),
        };
        for v in &a.knee_verdicts {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.2} | {} | {} | {} | {} |",
                v.gait.number(),
                v.speed_kmh,
                v.variant,
                v.criterion,
                fmt_cw(v.plain),
                vs(v.criterion, v.plain),
                fmt_cw(v.matched),
                vs(v.criterion, v.matched)
            );
        }
        if a.knee_verdicts.is_empty() {
            let _ = writeln!(s, "| — | — | no four-bar case converged | | | | | |");
        }

        let _ = writeln!(s, "\n## Three-way comparison at {REFERENCE_KMH} km/h\n");
        let _ = writeln!(
            s,
            "C_W in (N m)² s / m; — where the case did not converge (or was not run).\n"
        );
        let _ = writeln!(
            s,
            "| knee / motor or mass | gait 1 C_W | gait 2 C_W | status |"
        );
        let _ = writeln!(s, "|---|---|---|---|");
        for row in &a.comparison {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                row.variant,
                fmt_cw(row.gait1),
                if row.gait2_run {
                    fmt_cw(row.gait2)
                } else {
                    "not run".into()
                },
                row.status
            );
        }
        let _ = writeln!(s, "\n{}\n", a.comparison_sentence);

        let _ = writeln!(s, "## Main sweep (C_W)\n");
        let _ = writeln!(
            s,
            "Each row's optimum after the sharing pass; `*` marks a row whose optimum came \
             from a neighbour's (another speed or knee; `results.json` says which).\n"
        );
        let series: Vec<(GaitKind, KneeKind)> = self
            .plan
            .main
            .gaits
            .iter()
            .flat_map(|&g| self.plan.main.knees.iter().map(move |&k| (g, k)))
            .collect();
        let _ = writeln!(
            s,
            "| speed (km/h) | {} |",
            series
                .iter()
                .map(|(g, k)| format!("gait {} {k}", g.number()))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(s, "|---|{}", "---|".repeat(series.len()));
        for &v in speeds {
            let cells: Vec<String> = series
                .iter()
                .map(|&(g, k)| match self.results.main_row(g, k, v) {
                    Some(r) => format!(
                        "{}{}",
                        fmt_cw(Some(r.criterion)),
                        if r.origin == OWN_ORIGIN { "" } else { " *" }
                    ),
                    None => fmt_cw(None),
                })
                .collect();
            let _ = writeln!(s, "| {v} | {} |", cells.join(" | "));
        }

        // Every row's proof of its physics and its check between the samples.
        let rows: Vec<&SweepRow> = self.results.runs.iter().map(|r| &r.row).collect();
        let physical = rows.iter().filter(|r| r.physical).count();
        let fine = rows
            .iter()
            .filter(|r| r.max_violation_fine.is_some_and(|v| v <= 1e-6))
            .count();
        let _ = writeln!(s, "\n## Physics of every row\n");
        let _ = writeln!(
            s,
            "{physical} of {} rows prove their physics (the state continuous at every phase \
             boundary, the step's energy balanced: docs/MODEL.md, \"Physical answers\"); {fine} \
             hold their constraints on the grid 4 times finer than the samples (to 1e-6). An \
             unphysical row is not feasible: it is listed among the failed cases below \
             (`physical false`) and no claim rests on it.",
            rows.len()
        );
        let _ = writeln!(s, "\n## Failed cases\n");
        let failed = self.results.failed();
        if failed.is_empty() {
            let _ = writeln!(s, "None: every optimisation converged to a feasible gait.");
        }
        for rr in failed {
            let r = &rr.row;
            let _ = writeln!(
                s,
                "- {}: gait {} {} {} km/h: status {}, feasible {}, physical {}, C_W {}{}",
                rr.run,
                r.gait.number(),
                r.knee,
                r.speed_kmh,
                r.status.name(),
                r.feasible,
                r.physical,
                fmt_cw(Some(r.criterion)),
                r.error
                    .as_deref()
                    .map(|e| format!(", error: {e}"))
                    .unwrap_or_default()
            );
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
            "\nEvery optimisation's row (parameters, status) is in `results.json` \
             (`fbknee.paper_claims(\"results.json\")` assesses it again in Python)."
        );
        s
    }
}

/// REPORT.md's section "The best four-bar knee for this robot": the co-designs' table and
/// verdicts, and the paper's claim judged on the best linkage against the revolute knee
/// (the co-design's own reference, else the main sweep's row at the same speed).
fn codesign_section(
    results: &ReproductionResults,
    codesigns: &[(KneeKind, Result<CodesignReport, String>)],
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## The best four-bar knee for this robot\n\nGait 1 at {REFERENCE_KMH} km/h: the four-bar's \
         lengths a, b, c, d optimised together with the gait (`fbknee codesign`, \
         docs/CODESIGN.md), bar masses by Table 1's mass per metre, lengths 10-60 mm, no dead \
         point over 0-100 deg, mu >= mu_min at every sample; the model's motor place. Folders \
         `codesign-crossed/`, `codesign-open/` (winner.toml, codesign.json).\n"
    );
    let mut best: Option<(f64, String)> = None;
    for (k, r) in codesigns {
        match r {
            Ok(r) => {
                let _ = writeln!(
                    s,
                    "### {k} ({} single-support samples{})\n\n```\n{}```\n\n{}\n",
                    r.samples_ss,
                    if r.references.is_empty() {
                        "; --quick: no references of its own, the revolute knee below is the \
                         main sweep's row on its grid"
                    } else {
                        ""
                    },
                    r.table(),
                    r.verdict
                );
                let w = r.winner();
                if w.feasible && best.as_ref().is_none_or(|b| w.criterion < b.0) {
                    best = Some((w.criterion, format!("{k} / {}", w.motor.name())));
                }
            }
            Err(e) => {
                let _ = writeln!(s, "### {k}\n\nthe co-design failed: {e}\n");
            }
        }
    }
    let revolute = codesigns
        .iter()
        .filter_map(|(_, r)| r.as_ref().ok())
        .flat_map(|r| r.references.iter())
        .find(|x| x.name == "revolute / plain")
        .and_then(|x| x.criterion)
        .or_else(|| {
            results
                .main_row(GaitKind::One, KneeKind::Revolute, REFERENCE_KMH)
                .map(|r| r.criterion)
        });
    let verdict = match (&best, revolute) {
        (Some((c, name)), Some(rv)) => format!(
            "**{}**: the best co-designed four-bar ({name}) costs C_W {c:.3} against the plain \
             revolute knee's {rv:.3} ({:+.1}%).",
            if *c < rv { "HOLDS" } else { "DOES NOT HOLD" },
            100.0 * (c / rv - 1.0)
        ),
        _ => "CANNOT BE CHECKED (no feasible co-design or no revolute optimum)".into(),
    };
    let _ = writeln!(
        s,
        "The paper's claim (a four-bar knee makes walking cheaper) on the best linkage: {verdict}"
    );
    s
}

fn as_ref2(v: &[(String, Vec<(f64, f64)>)]) -> Vec<(&str, Vec<(f64, f64)>)> {
    v.iter().map(|(l, p)| (l.as_str(), p.clone())).collect()
}
