//! End-to-end tests of the `fbknee` binary: every command runs as a subprocess, and every
//! failure must be a clean message (`error: ...` plus `  caused by: ...` lines, or clap's
//! usage text), a non-zero exit code and no panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use fbknee_core::{FourBar, Model};

/// Runs `fbknee` with `args`.
fn fbknee(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fbknee"))
        .args(args)
        .env_remove("FBKNEE_INTERNAL_TEST_PANIC")
        .output()
        .expect("the fbknee binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).expect("stdout is UTF-8")
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).expect("stderr is UTF-8")
}

/// A fresh folder for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("fbknee-cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Asserts a clean runtime failure: exit code `code`, nothing on stdout, and stderr one
/// `error:` line (containing every string of `mentions`) followed only by `caused by` lines.
fn assert_clean_error(o: &Output, code: i32, mentions: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "exit code; stderr:\n{err}");
    assert!(
        !err.contains("panicked"),
        "a panic reached the user:\n{err}"
    );
    let lines: Vec<&str> = err.lines().collect();
    assert!(!lines.is_empty(), "no error message");
    assert!(
        lines[0].starts_with("error: "),
        "first line: {:?}",
        lines[0]
    );
    for l in &lines[1..] {
        assert!(
            l.starts_with("  caused by: "),
            "extra line: {l:?}\nin:\n{err}"
        );
    }
    for m in mentions {
        assert!(
            lines[0].contains(m),
            "the error does not name {m:?}:\n{err}"
        );
    }
    assert!(o.stdout.is_empty(), "stdout on failure: {}", stdout(o));
}

/// Asserts a clap usage error: exit code 2, `error:` first, no panic.
fn assert_usage_error(o: &Output, mentions: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit code; stderr:\n{err}");
    assert!(
        !err.contains("panicked"),
        "a panic reached the user:\n{err}"
    );
    assert!(err.starts_with("error: "), "stderr:\n{err}");
    for m in mentions {
        assert!(
            err.contains(m),
            "the usage error does not mention {m:?}:\n{err}"
        );
    }
}

/// The built-in model as TOML, with `from` replaced by `to` on its first line that equals
/// `from` (so the edit lands in the intended table).
fn edited_model(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let o = fbknee(&["model", "--print"]);
    assert!(o.status.success());
    let text = stdout(&o);
    let mut done = false;
    let edited: Vec<String> = text
        .lines()
        .map(|l| {
            if !done && l == from {
                done = true;
                to.to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(done, "line {from:?} not in the model");
    let path = dir.join(name);
    std::fs::write(&path, edited.join("\n") + "\n").unwrap();
    path
}

// ---- model --------------------------------------------------------------------------

#[test]
fn model_print_round_trips_through_check_in_both_formats() {
    let dir = scratch("round_trip");
    for (format, file) in [("toml", "m.toml"), ("json", "m.json")] {
        let o = fbknee(&["model", "--print", "--format", format]);
        assert!(o.status.success(), "{}", stderr(&o));
        let path = dir.join(file);
        std::fs::write(&path, &o.stdout).unwrap();
        let c = fbknee(&["model", "--check", path_str(&path)]);
        assert!(c.status.success(), "{}", stderr(&c));
        assert_eq!(stdout(&c).trim(), "ok");
        // The file is the built-in model, exactly.
        assert_eq!(Model::from_file(&path).unwrap(), Model::default());
        // And printing it back gives the same text.
        let again = fbknee(&[
            "model",
            "--print",
            "--format",
            format,
            "--model",
            path_str(&path),
        ]);
        assert_eq!(again.stdout, o.stdout);
    }
}

#[test]
fn model_print_defaults_to_toml_and_knee_overrides_the_kind() {
    let o = fbknee(&["model", "--print"]);
    assert!(stdout(&o).contains("[knee]"));
    for kind in ["crossed", "open", "revolute"] {
        let o = fbknee(&["model", "--print", "--format", "json", "--knee", kind]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["knee"]["kind"], kind);
    }
}

#[test]
fn model_write_is_checked_and_follows_the_extension() {
    let dir = scratch("write");
    let json = dir.join("robot.json");
    let o = fbknee(&["model", "--write", path_str(&json), "--knee", "open"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&json).unwrap();
    assert!(text.trim_start().starts_with('{'));
    assert_eq!(
        Model::from_file(&json).unwrap(),
        Model::with_knee(fbknee_core::KneeKind::Open)
    );
    let toml = dir.join("robot.toml");
    let o = fbknee(&[
        "model",
        "--write",
        path_str(&toml),
        "--model",
        path_str(&json),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fbknee(&["model", "--check", path_str(&toml)])
        .status
        .success());
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().collect();
    assert_eq!(names.len(), 2);
}

#[test]
fn a_syntax_error_is_a_one_line_error() {
    let dir = scratch("syntax");
    let path = edited_model(&dir, "m.toml", "mass = 2.188", "mass = = 2.188");
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["m.toml", "line", "mass"]);
}

#[test]
fn an_unknown_field_is_named() {
    let dir = scratch("unknown_field");
    let path = edited_model(&dir, "m.toml", "mass = 2.188", "mass = 2.188\nmasss = 1.0");
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["unknown field", "masss"]);
}

#[test]
fn a_negative_mass_is_named() {
    let dir = scratch("negative_mass");
    let path = edited_model(&dir, "m.toml", "mass = 2.188", "mass = -2.188");
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["shin.mass", "positive"]);
}

#[test]
fn a_nan_is_named() {
    let dir = scratch("nan");
    let path = edited_model(&dir, "m.toml", "inertia = 0.066", "inertia = nan");
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["thigh.inertia", "finite"]);
}

#[test]
fn an_impossible_four_bar_is_refused_by_every_command() {
    let dir = scratch("impossible");
    let path = edited_model(&dir, "m.toml", "d = 0.025", "d = 0.2");
    let p = path_str(&path);
    for args in [
        vec!["model", "--check", p],
        vec!["model", "--print", "--model", p],
        vec!["fourbar", "--model", p],
    ] {
        assert_clean_error(&fbknee(&args), 2, &["knee.d", "assembled"]);
    }
}

#[test]
fn a_missing_model_file_is_an_input_error() {
    let dir = scratch("missing");
    let path = dir.join("nowhere.toml");
    let o = fbknee(&["fourbar", "--model", path_str(&path)]);
    assert_clean_error(&o, 2, &["nowhere.toml"]);
}

#[test]
fn writing_into_a_missing_folder_fails_cleanly() {
    let dir = scratch("write_fail");
    let path = dir.join("no").join("such").join("m.toml");
    let o = fbknee(&["model", "--write", path_str(&path)]);
    assert_clean_error(&o, 1, &["m.toml"]);
}

// ---- fourbar ------------------------------------------------------------------------

#[test]
fn fourbar_json_parses_and_its_singular_angles_are_the_cores() {
    for kind in [fbknee_core::KneeKind::Crossed, fbknee_core::KneeKind::Open] {
        let o = fbknee(&["fourbar", "--format", "json", "--knee", kind.name()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("valid JSON");
        let fb = FourBar::from_params(&Model::with_knee(kind).knee).unwrap();
        let core = fb.singularities();
        let ours = v["summary"]["singularities"].as_array().unwrap();
        assert_eq!(ours.len(), core.len());
        for (a, b) in ours.iter().zip(&core) {
            let t = a["theta_rad"].as_f64().unwrap();
            assert!((t - b.theta).abs() < 1e-12, "{t} vs {}", b.theta);
            let d = a["theta_deg"].as_f64().unwrap();
            assert!((d - b.theta.to_degrees()).abs() < 1e-9);
            let kind = serde_json::to_value(b.kind).unwrap();
            assert_eq!(a["kind"], kind);
        }
        let (lo, hi) = fb.usable_range();
        assert!((v["summary"]["usable_range"]["lo_rad"].as_f64().unwrap() - lo).abs() < 1e-12);
        assert!((v["summary"]["usable_range"]["hi_rad"].as_f64().unwrap() - hi).abs() < 1e-12);
        // The curve: every 1° strictly inside the usable range, with the core's values.
        let curve = v["curve"].as_array().unwrap();
        assert!(!curve.is_empty());
        for p in curve {
            let theta = p["theta_rad"].as_f64().unwrap();
            assert!(theta > lo && theta < hi);
            let deg = p["theta_deg"].as_f64().unwrap();
            assert!(
                (deg - deg.round()).abs() < 1e-9,
                "not on the 1° grid: {deg}"
            );
            let pose = fb.pose(theta).unwrap();
            let m = fb.motor(theta).unwrap();
            assert!((p["mu"].as_f64().unwrap() - pose.mu()).abs() < 1e-12);
            assert!((p["dalpha_dtheta"].as_f64().unwrap() - m.d1).abs() < 1e-12);
            assert!((p["k_t_x_m"].as_f64().unwrap() - pose.k_t.x).abs() < 1e-15);
            let icr = pose.icr_rel_a().unwrap();
            assert!((p["icr_y_m"].as_f64().unwrap() - icr.y).abs() < 1e-15);
        }
    }
}

#[test]
fn fourbar_json_reports_the_torque_ratio_at_extension() {
    let o = fbknee(&["fourbar", "--format", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = v["summary"]["dalpha_dtheta_at_extension"].as_f64().unwrap();
    // SPEC §3: about 0.34 for the crossed knee with the motor at B.
    assert!((r - 0.34).abs() < 0.01, "{r}");
}

#[test]
fn fourbar_csv_has_comments_then_a_header_then_rows() {
    let o = fbknee(&[
        "fourbar",
        "--format",
        "csv",
        "--step-deg",
        "5",
        "--range",
        "full",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mut lines = text.lines().skip_while(|l| l.starts_with('#'));
    let header = lines.next().expect("a header");
    let columns: Vec<&str> = header.split(',').collect();
    assert_eq!(columns[0], "theta_deg");
    assert!(columns.contains(&"dtheta_dalpha") && columns.contains(&"icr_x_m"));
    let rows: Vec<&str> = lines.collect();
    // The crossed knee assembles over the whole turn: -180..180 every 5°.
    assert_eq!(rows.len(), 73);
    for r in &rows {
        assert_eq!(r.split(',').count(), columns.len());
        let theta: f64 = r.split(',').next().unwrap().parse().unwrap();
        assert!((-180.0..=180.0).contains(&theta));
    }
    assert!(text.starts_with("# knee: crossed"));
    assert!(text.contains("# singular angle 1: theta ="));
}

#[test]
fn fourbar_table_is_readable() {
    let o = fbknee(&["fourbar", "--knee", "open", "--motor", "flexion"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for s in [
        "open four-bar",
        "Grashof",
        "usable flexion range",
        "theta[deg]",
        "ICR_x[mm]",
    ] {
        assert!(text.contains(s), "{s:?} missing from:\n{text}");
    }
}

#[test]
fn fourbar_plots_and_postures_are_written_as_svg_and_png() {
    let dir = scratch("plots");
    let (svg, png) = (dir.join("k.svg"), dir.join("k.png"));
    let (psvg, ppng) = (dir.join("p.svg"), dir.join("p.png"));
    for (plot, postures, knee) in [(&svg, &psvg, "crossed"), (&png, &ppng, "open")] {
        let o = fbknee(&[
            "fourbar",
            "--knee",
            knee,
            "--plot",
            path_str(plot),
            "--postures",
            path_str(postures),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for p in [&svg, &psvg] {
        let text = std::fs::read_to_string(p).unwrap();
        assert!(text.starts_with("<svg"), "{}", p.display());
        assert!(text.contains("<text"), "no text in {}", p.display());
        assert!(text.len() > 10_000);
    }
    for p in [&png, &ppng] {
        let bytes = std::fs::read(p).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", p.display());
        assert!(bytes.len() > 10_000);
    }
    // Nothing but the four figures (no temporary files left).
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 4);
}

#[test]
fn an_unknown_image_type_is_refused_before_any_work() {
    let dir = scratch("pdf");
    let path = dir.join("k.pdf");
    let o = fbknee(&["fourbar", "--plot", path_str(&path)]);
    assert_clean_error(&o, 2, &["--plot", ".svg or .png"]);
    assert!(!path.exists());
}

#[test]
fn a_revolute_model_has_no_four_bar() {
    let dir = scratch("revolute");
    let path = dir.join("r.toml");
    let o = fbknee(&["model", "--write", path_str(&path), "--knee", "revolute"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_clean_error(
        &fbknee(&["fourbar", "--model", path_str(&path)]),
        2,
        &["revolute"],
    );
    // An explicit --knee makes it one.
    let o = fbknee(&["fourbar", "--model", path_str(&path), "--knee", "crossed"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_bad_step_is_an_input_error() {
    assert_clean_error(&fbknee(&["fourbar", "--step-deg", "0"]), 2, &["--step-deg"]);
    assert_clean_error(
        &fbknee(&["fourbar", "--step-deg", "nan"]),
        2,
        &["--step-deg"],
    );
    assert_usage_error(&fbknee(&["fourbar", "--step-deg", "abc"]), &["--step-deg"]);
}

// ---- usage --------------------------------------------------------------------------

#[test]
fn unknown_options_and_values_are_usage_errors() {
    assert_usage_error(&fbknee(&["fourbar", "--frobnicate"]), &["--frobnicate"]);
    assert_usage_error(&fbknee(&["frobnicate"]), &["frobnicate"]);
    assert_usage_error(
        &fbknee(&["model", "--print", "--knee", "hinge"]),
        &["hinge", "crossed, open, revolute"],
    );
    assert_usage_error(
        &fbknee(&["fourbar", "--knee", "revolute"]),
        &["crossed, open"],
    );
    assert_usage_error(&fbknee(&["fourbar", "--motor", "hip"]), &["shin_b"]);
    assert_usage_error(
        &fbknee(&["fourbar", "--format", "xml"]),
        &["table, json, csv"],
    );
    assert_usage_error(
        &fbknee(&["model", "--print", "--format", "yaml"]),
        &["yaml"],
    );
    // Exactly one action.
    assert_usage_error(&fbknee(&["model"]), &["--print"]);
    assert_usage_error(
        &fbknee(&["model", "--print", "--check", "x.toml"]),
        &["--check"],
    );
    // No subcommand: clap shows the help on stderr, as a usage error.
    let o = fbknee(&[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("Usage: fbknee <COMMAND>"));
}

#[test]
fn help_and_version_succeed() {
    for args in [
        &["--help"][..],
        &["--version"],
        &["model", "--help"],
        &["fourbar", "--help"],
    ] {
        let o = fbknee(args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(!o.stdout.is_empty());
    }
    let help = stdout(&fbknee(&["fourbar", "--help"]));
    assert!(help.contains("--postures") && help.contains("shin_b"));
}

#[test]
fn a_panic_is_reported_as_an_internal_error() {
    let o = Command::new(env!("CARGO_BIN_EXE_fbknee"))
        .args(["model", "--print"])
        .env("FBKNEE_INTERNAL_TEST_PANIC", "1")
        .output()
        .unwrap();
    assert_clean_error(&o, 1, &["internal error"]);
}
