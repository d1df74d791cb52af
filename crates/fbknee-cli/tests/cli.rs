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
    // A bad output path is bad input, refused before anything is done.
    let dir = scratch("write_fail");
    let path = dir.join("no").join("such").join("m.toml");
    let o = fbknee(&["model", "--write", path_str(&path)]);
    assert_clean_error(&o, 2, &["--write", "m.toml", "does not exist"]);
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

// ---- dynamics -----------------------------------------------------------------------

/// The independent reference data of `tests/data/reference_states.json`.
fn reference_states() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/reference_states.json");
    let text = std::fs::read_to_string(&path).expect("reference states");
    serde_json::from_str(&text).expect("reference states parse")
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// Runs `fbknee dynamics --format json` on `state` (written to `dir/name`), expecting
/// success, and returns the parsed output.
fn dynamics_json(
    dir: &Path,
    name: &str,
    state: &serde_json::Value,
    knee: &str,
) -> serde_json::Value {
    let path = dir.join(name);
    std::fs::write(&path, state.to_string()).unwrap();
    let o = fbknee(&[
        "dynamics",
        "--state",
        path_str(&path),
        "--knee",
        knee,
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{name}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("dynamics JSON parses")
}

fn named_values(v: &serde_json::Value, names: &[&str]) -> Vec<f64> {
    names
        .iter()
        .map(|n| {
            v[n].as_f64()
                .unwrap_or_else(|| panic!("{n} missing in {v}"))
        })
        .collect()
}

const TORQUES: [&str; 6] = ["ankle1", "ankle2", "knee1", "hip1", "hip2", "knee2"];

#[test]
fn dynamics_reproduces_the_reference_single_support_torques() {
    let dir = scratch("dynamics_reference");
    let refs = reference_states();
    let cases = refs["single_support_cases"].as_array().unwrap();
    for (i, case) in cases.iter().enumerate() {
        let knee = case["knee"].as_str().unwrap();
        let independent = serde_json::json!({
            "phase": "single_support",
            "q": case["q6"], "qd": case["qd6"], "qdd": case["qdd6"],
        });
        let full = serde_json::json!({"x": case["x"], "xd": case["xd"], "xdd": case["xdd"]});
        let gamma = floats(&case["Gamma"]);
        let r1 = floats(&case["r1"]);
        for (tag, state) in [("q", &independent), ("x", &full)] {
            let v = dynamics_json(&dir, &format!("case{i}_{tag}.json"), state, knee);
            assert_eq!(v["phase"], "single_support");
            assert_eq!(v["knee"], knee);
            let torques = named_values(&v["torques"], &TORQUES);
            for (a, b) in torques.iter().zip(&gamma) {
                assert!(
                    (a - b).abs() < 1e-9,
                    "case {i} ({tag}): {torques:?} vs {gamma:?}"
                );
            }
            let r = named_values(&v["reaction"], &["fx", "fy", "couple"]);
            for (a, b) in r.iter().zip(&r1) {
                assert!((a - b).abs() < 1e-9, "case {i}: reaction {r:?} vs {r1:?}");
            }
            let zmp = case["zmp_x_rel_ankle1"].as_f64().unwrap();
            assert!((v["zmp_x"].as_f64().unwrap() - zmp).abs() < 1e-9);
            assert!(v["reduced"]["max_difference"].as_f64().unwrap() < 1e-8);
            let kinetic = case["kinetic"].as_f64().unwrap();
            assert!((v["kinetic_energy"].as_f64().unwrap() - kinetic).abs() < 1e-9);
            // The completed state is the reference's full state.
            let x = floats(&case["x"]);
            let names: Vec<&String> = v["coordinates"].as_object().unwrap().keys().collect();
            assert_eq!(names.len(), x.len());
            for res in v["residuals"].as_object().unwrap().values() {
                assert!(res.as_f64().unwrap() < 1e-8, "{}", v["residuals"]);
            }
        }
    }
}

#[test]
fn dynamics_table_names_every_quantity() {
    let dir = scratch("dynamics_table");
    let case = &reference_states()["single_support_cases"][0];
    let path = dir.join("ss.json");
    let state = serde_json::json!({
        "phase": "single_support", "q": case["q6"], "qd": case["qd6"], "qdd": case["qdd6"],
    });
    std::fs::write(&path, state.to_string()).unwrap();
    let o = fbknee(&["dynamics", "--state", path_str(&path)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for s in [
        "q_thigh2",
        "y_hip",
        "torque knee1",
        "force loop2_y",
        "couple",
        "ZMP",
        "reduced model",
        "CoM",
        "kinetic",
        "residuals",
    ] {
        assert!(text.contains(s), "{s:?} missing from:\n{text}");
    }
    assert!(!text.contains("warning"), "{text}");
}

#[test]
fn dynamics_of_a_double_support_sample_gives_the_gaits_torques() {
    let dir = scratch("dynamics_ds");
    let out = dir.join("g2.json");
    let o = fbknee(&["evaluate", "--gait", "2", "--out", path_str(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let record = &file["record"];
    let step = record["step_length"].as_f64().unwrap();
    let samples = record["samples"].as_array().unwrap();
    let ds: Vec<&serde_json::Value> = samples.iter().filter(|s| s["phase"] == "ds").collect();
    assert!(ds.len() >= 3);
    for (k, s) in ds.iter().enumerate().skip(1).take(2) {
        // [q_foot1, q_foot2, q_shin1, q_thigh1, q_trunk] of the full state.
        let pick = |key: &str| -> Vec<f64> {
            let v = floats(&s[key]);
            [0, 1, 2, 3, 6].iter().map(|&i| v[i]).collect()
        };
        let reaction = floats(&s["reaction"]);
        let state = serde_json::json!({
            "phase": "double_support",
            "q": pick("x"), "qd": pick("xd"), "qdd": pick("xdd"),
            "step": step, "rear_toe_fx": reaction[2],
        });
        let v = dynamics_json(&dir, &format!("ds{k}.json"), &state, "crossed");
        assert_eq!(v["phase"], "double_support");
        let torques = named_values(&v["torques"], &TORQUES);
        let expected = floats(&s["torques"]);
        for (a, b) in torques.iter().zip(&expected) {
            assert!(
                (a - b).abs() < 1e-9 * (1.0 + b.abs()),
                "{torques:?} vs {expected:?}"
            );
        }
        let heel = named_values(&v["front_heel"], &["fx", "fy"]);
        let toe = named_values(&v["rear_toe"], &["fx", "fy"]);
        for (a, b) in heel.iter().chain(&toe).zip(&reaction) {
            assert!(
                (a - b).abs() < 1e-8 * (1.0 + b.abs()),
                "{heel:?} {toe:?} vs {reaction:?}"
            );
        }
        for res in v["residuals"].as_object().unwrap().values() {
            assert!(res.as_f64().unwrap() < 1e-8, "{}", v["residuals"]);
        }
    }
    // The table form.
    let path = dir.join("ds1.json");
    let o = fbknee(&["dynamics", "--state", path_str(&path)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("front heel") && text.contains("rear toe") && text.contains("step"));
}

#[test]
fn bad_state_files_are_one_line_input_errors() {
    let dir = scratch("dynamics_bad");
    let case = &reference_states()["single_support_cases"][0];
    let good = serde_json::json!({
        "phase": "single_support", "q": case["q6"], "qd": case["qd6"], "qdd": case["qdd6"],
    });
    let edit = |f: &dyn Fn(&mut serde_json::Map<String, serde_json::Value>)| {
        let mut v = good.clone();
        f(v.as_object_mut().unwrap());
        v.to_string()
    };
    let (zeros5, zeros9) = (vec![0.0; 5], vec![0.0; 9]);
    let ds = serde_json::json!({
        "phase": "double_support", "q": [0.0, 0.0, 0.0, 0.1, 0.0], "qd": zeros5,
        "qdd": zeros5, "step": 5.0, "rear_toe_fx": 0.0,
    });
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "syntax.json",
            "{\"phase\": \"single_support\", \"q\": [1,".into(),
            vec!["JSON", "line"],
        ),
        (
            "short.json",
            edit(&|m| {
                m["q"].as_array_mut().unwrap().pop();
            }),
            vec!["`q`", "5 entries", "expected 6", "q_foot2"],
        ),
        (
            "type.json",
            edit(&|m| {
                m["qd"][2] = serde_json::json!("nan");
            }),
            vec!["invalid type", "nan"],
        ),
        (
            "unknown.json",
            edit(&|m| {
                m.insert("qddd".into(), serde_json::json!([0.0]));
            }),
            vec!["unknown field", "qddd"],
        ),
        (
            "missing.json",
            edit(&|m| {
                m.remove("qdd");
            }),
            vec!["missing field", "qdd"],
        ),
        (
            "phase.json",
            edit(&|m| {
                m["phase"] = serde_json::json!("flight");
            }),
            vec!["unknown phase", "flight"],
        ),
        ("array.json", "[1, 2, 3]".into(), vec!["object"]),
        (
            "full_len.json",
            serde_json::json!({"x": zeros9, "xd": zeros9, "xdd": zeros9}).to_string(),
            vec!["`x`", "expected 13", "q_bc1"],
        ),
        (
            "reach.json",
            ds.to_string(),
            vec!["cannot complete", "double-support"],
        ),
    ];
    for (name, text, mentions) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let o = fbknee(&["dynamics", "--state", path_str(&path)]);
        let mut m = vec![name];
        m.extend(mentions);
        assert_clean_error(&o, 2, &m);
    }
    let o = fbknee(&["dynamics", "--state", path_str(&dir.join("absent.json"))]);
    assert_clean_error(&o, 2, &["absent.json"]);
}

// ---- evaluate -----------------------------------------------------------------------

/// The value of the `C_W:` line of an `evaluate` report.
fn printed_cw(text: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.starts_with("C_W:"))
        .unwrap_or_else(|| panic!("no C_W line in:\n{text}"));
    line["C_W:".len()..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .expect("C_W is a number")
}

#[test]
fn evaluate_runs_both_gaits_with_every_knee_from_the_built_in_start() {
    for gait in ["1", "2"] {
        for knee in ["crossed", "open", "revolute"] {
            let o = fbknee(&["evaluate", "--gait", gait, "--knee", knee]);
            assert!(o.status.success(), "gait {gait}, {knee}: {}", stderr(&o));
            let text = stdout(&o);
            let cw = printed_cw(&text);
            assert!(cw.is_finite() && cw > 0.0, "{text}");
            for s in [
                &format!("gait:         {gait}")[..],
                &format!("knee:         {knee}"),
                "2.200 km/h (0.6111 m/s)",
                "built-in starting point",
                "step length:",
                "duration:",
                "feasibility:",
                "worst constraints (10 of",
                "impacts:",
            ] {
                assert!(text.contains(s), "{s:?} missing from:\n{text}");
            }
            assert!(text.contains("feasible when <= 1e-6"));
            let impacts = if gait == "1" {
                &["flat"][..]
            } else {
                &["toe", "heel"]
            };
            for i in impacts {
                assert!(
                    text.lines().any(|l| l.trim_start().starts_with(i)),
                    "{text}"
                );
            }
        }
    }
}

#[test]
fn evaluate_paper_vectors() {
    // Gait 1 as published: C_W and the step length of the paper's Eq. (44).
    let o = fbknee(&["evaluate", "--gait", "1", "--paper"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("the paper's gait-1 vector"), "{text}");
    assert!(text.contains("step length:  0.2485 m"), "{text}");
    assert!((printed_cw(&text) - 3618.2).abs() < 0.1, "{text}");
    // Gait 2 repaired (docs/MODEL.md); on the revolute knee the finer grid cannot be
    // assembled, which the report says instead of failing.
    for knee in ["crossed", "revolute"] {
        let o = fbknee(&["evaluate", "--gait", "2", "--paper", "--knee", knee]);
        assert!(o.status.success(), "{knee}: {}", stderr(&o));
        let text = stdout(&o);
        assert!(text.contains("repaired"), "{text}");
        assert!(text.contains("DS 0.1306 s"), "{text}");
        assert!(printed_cw(&text).is_finite());
    }
    // At another speed: a warning, still evaluated.
    let o = fbknee(&["evaluate", "--gait", "1", "--paper", "--speed", "3km/h"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("recorded at 2.2 km/h"),
        "{}",
        stderr(&o)
    );
    // With --params: a usage error.
    let o = fbknee(&["evaluate", "--gait", "1", "--paper", "--params", "x.json"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn evaluate_out_feeds_back_through_params_with_the_same_criterion() {
    let dir = scratch("evaluate_out");
    for gait in ["1", "2"] {
        let first = dir.join(format!("g{gait}.json"));
        let o = fbknee(&[
            "evaluate",
            "--gait",
            gait,
            "--knee",
            "open",
            "--out",
            path_str(&first),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let cw = printed_cw(&stdout(&o));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&first).unwrap()).expect("valid JSON");
        for key in [
            "fbknee_version",
            "gait",
            "knee",
            "speed_kmh",
            "params",
            "param_names",
            "model",
            "record",
        ] {
            assert!(v.get(key).is_some(), "{key} missing");
        }
        assert_eq!(v["gait"].as_u64(), Some(gait.parse().unwrap()));
        assert_eq!(v["knee"], "open");
        assert_eq!(v["model"]["knee"]["kind"], "open");
        assert!((v["speed_kmh"].as_f64().unwrap() - 2.2).abs() < 1e-12);
        let n = if gait == "1" { 16 } else { 30 };
        assert_eq!(v["params"].as_array().unwrap().len(), n);
        assert_eq!(v["param_names"].as_array().unwrap().len(), n);
        let criterion = v["record"]["criterion"].as_f64().unwrap();
        assert!((criterion - cw).abs() <= 1e-3 * cw.max(1.0));
        // The whole file, and its bare parameter array, give the same criterion.
        let bare = dir.join(format!("bare{gait}.json"));
        std::fs::write(&bare, v["params"].to_string()).unwrap();
        for (i, input) in [&first, &bare].into_iter().enumerate() {
            let again = dir.join(format!("again{gait}_{i}.json"));
            let o = fbknee(&[
                "evaluate",
                "--gait",
                gait,
                "--knee",
                "open",
                "--params",
                path_str(input),
                "--out",
                path_str(&again),
            ]);
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(stdout(&o).contains(path_str(input)));
            let w: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&again).unwrap()).unwrap();
            assert_eq!(w["record"]["criterion"].as_f64(), Some(criterion));
            assert_eq!(w["params"], v["params"]);
        }
    }
    // Nothing but the files written (no temporary files left).
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 8);
}

#[test]
fn evaluate_samples_set_the_grid() {
    let dir = scratch("evaluate_samples");
    let out = dir.join("g2.json");
    let o = fbknee(&[
        "evaluate",
        "--gait",
        "2",
        "--samples",
        "8",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("8 intervals per single support, 2 per double support"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let samples = v["record"]["samples"].as_array().unwrap();
    let count = |p: &str| samples.iter().filter(|s| s["phase"] == p).count();
    assert_eq!((count("ss"), count("ds")), (9, 3));
    for bad in ["30", "0", "2"] {
        assert_clean_error(
            &fbknee(&["evaluate", "--gait", "1", "--samples", bad]),
            2,
            &["--samples"],
        );
    }
    assert_usage_error(
        &fbknee(&["evaluate", "--gait", "1", "--samples", "four"]),
        &["--samples"],
    );
}

#[test]
fn evaluate_refuses_bad_parameter_files() {
    let dir = scratch("evaluate_bad");
    let start = dir.join("g1.json");
    let o = fbknee(&["evaluate", "--gait", "1", "--out", path_str(&start)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&start).unwrap()).unwrap();
    let params = floats(&v["params"]);

    // Wrong length: exit 2, the expected names listed.
    let short = dir.join("short.json");
    std::fs::write(&short, serde_json::json!(params[..15]).to_string()).unwrap();
    let o = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&short)]);
    assert_clean_error(
        &o,
        2,
        &[
            "short.json",
            "15 parameters",
            "takes 16",
            "x_h(T)",
            "qd_trunk(T)",
        ],
    );
    // A gait-1 file for gait 2.
    let o = fbknee(&["evaluate", "--gait", "2", "--params", path_str(&start)]);
    assert_clean_error(&o, 2, &["g1.json", "gait 1"]);
    // Not numbers, not an array.
    for (name, text, mention) in [
        ("type.json", "[1.0, \"x\"]", "params[1]"),
        ("object.json", "{\"p\": [1.0]}", "params"),
        ("syntax.json", "[1.0,", "JSON"),
        ("scalar.json", "3.0", "array"),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let o = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&path)]);
        assert_clean_error(&o, 2, &[name, mention]);
    }
    // Parameters that cannot be assembled (the hip 2 m above the ankle).
    let mut far = params.clone();
    far[1] = 2.0;
    let path = dir.join("far.json");
    std::fs::write(&path, serde_json::json!(far).to_string()).unwrap();
    let o = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&path)]);
    // bad input (exit code 2, as `optimize --start` of the same file): the step, then
    // the core's reason
    assert_clean_error(&o, 2, &["cannot be assembled", "gait 1"]);
    assert!(stderr(&o).contains("out of reach"), "{}", stderr(&o));
    assert_eq!(stderr(&o).lines().count(), 2, "{}", stderr(&o));
}

#[test]
fn speeds_need_a_unit_and_a_positive_value() {
    for bad in [
        "2.2", "-1km/h", "fastkm/h", "2.2mph", "0m/s", "nankm/h", "km/h",
    ] {
        let o = fbknee(&["evaluate", "--gait", "1", "--speed", bad]);
        assert_usage_error(&o, &["--speed", bad]);
        assert!(o.stdout.is_empty());
    }
    assert_usage_error(
        &fbknee(&["evaluate", "--gait", "1", "--speed", "2.2"]),
        &["unit", "km/h"],
    );
    assert_usage_error(
        &fbknee(&["evaluate", "--gait", "1", "--speed", "-1km/h"]),
        &["positive"],
    );
    assert_usage_error(
        &fbknee(&["evaluate", "--gait", "1", "--speed", "2.2mph"]),
        &["mph"],
    );
    // Both units, the same speed.
    let a = fbknee(&[
        "evaluate", "--gait", "1", "--speed", "3.6km/h", "--worst", "0",
    ]);
    let b = fbknee(&["evaluate", "--gait", "1", "--speed", "1m/s", "--worst", "0"]);
    assert!(
        a.status.success() && b.status.success(),
        "{}{}",
        stderr(&a),
        stderr(&b)
    );
    assert!(stdout(&a).contains("3.600 km/h (1.0000 m/s)"));
    assert_eq!(printed_cw(&stdout(&a)), printed_cw(&stdout(&b)));
    assert!(!stdout(&a).contains("worst constraints"));
    // And other bad flags.
    assert_usage_error(&fbknee(&["evaluate", "--gait", "3"]), &["1, 2"]);
    assert_usage_error(&fbknee(&["evaluate"]), &["--gait"]);
}

#[test]
fn help_of_the_new_commands_succeeds() {
    for cmd in ["dynamics", "evaluate"] {
        let o = fbknee(&[cmd, "--help"]);
        assert!(o.status.success(), "{cmd}: {}", stderr(&o));
        assert!(!o.stdout.is_empty());
    }
    assert!(stdout(&fbknee(&["evaluate", "--help"])).contains("0.61m/s"));
    assert!(stdout(&fbknee(&["dynamics", "--help"])).contains("rear_toe_fx"));
}

#[test]
fn optimize_gait1_converges_and_writes_a_result_that_evaluate_reads_back() {
    let dir = scratch("optimize_ok");
    let out = dir.join("g1.json");
    let o = fbknee(&[
        "optimize",
        "--local",
        "--gait",
        "1",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}\n{}", stdout(&o), stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("converged, feasible"), "{s}");
    assert!(s.contains("tightest constraints"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["result"]["status"], "converged");
    assert_eq!(v["params"].as_array().unwrap().len(), 16);
    assert!(v["model"]["knee"]["kind"] == "crossed");
    let cw = v["result"]["criterion"].as_f64().unwrap();
    // The saved parameters evaluate to the same C_W and are feasible.
    let e = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&out)]);
    assert!(e.status.success(), "{}", stderr(&e));
    let es = stdout(&e);
    assert!(es.contains("feasible: max violation"), "{es}");
    let want = format!("{cw:.3}");
    assert!(es.contains(&want[..want.len() - 1]), "C_W {want} in {es}");
    // A result file's chart carries the gait (public parameters may mean the mirror knee
    // flexion, SPEC §9): with other `params` beside it, evaluate still reads the chart.
    let start = dir.join("start.json");
    let o = fbknee(&["evaluate", "--gait", "1", "--out", path_str(&start)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sv: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&start).unwrap()).unwrap();
    let mut mixed = v.clone();
    mixed["params"] = sv["params"].clone();
    assert_ne!(mixed["params"], v["params"]);
    let mixed_path = dir.join("mixed.json");
    std::fs::write(&mixed_path, mixed.to_string()).unwrap();
    let e = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&mixed_path)]);
    assert!(e.status.success(), "{}", stderr(&e));
    assert!(
        stdout(&e).contains(&want[..want.len() - 1]),
        "{}",
        stdout(&e)
    );
    // ... and a malformed chart is an input error naming it.
    mixed["result"]["chart"] = serde_json::json!([1.0, "x"]);
    std::fs::write(&mixed_path, mixed.to_string()).unwrap();
    let e = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&mixed_path)]);
    assert_eq!(e.status.code(), Some(2), "{}", stderr(&e));
    assert!(stderr(&e).contains("result.chart"), "{}", stderr(&e));
}

#[test]
fn optimize_that_fails_still_saves_its_best_point() {
    let dir = scratch("optimize_fail");
    let out = dir.join("g1.json");
    let o = fbknee(&[
        "optimize",
        "--local",
        "--gait",
        "1",
        "--max-iterations",
        "2",
        "--out",
        path_str(&out),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    let err = stderr(&o);
    assert!(
        err.contains("did not converge") && !err.contains("panicked"),
        "{err}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["result"]["status"], "max_iterations");
    assert!(
        v["result"]["record"]["constraints"]
            .as_array()
            .unwrap()
            .len()
            > 100
    );
}

#[test]
fn optimize_gait2_reports_how_at_rest_first_ended() {
    // cut short, the at-rest run's point violates the impact rows: continued on them; the
    // summary says so and the file records it; --no-at-rest-first leaves it out
    let dir = scratch("optimize_at_rest_first");
    for (flag, want) in [(None, "continued"), (Some("--no-at-rest-first"), "")] {
        let out = dir.join("g2.json");
        let mut args = vec![
            "optimize",
            "--local",
            "--gait",
            "2",
            "--starts",
            "1",
            "--max-iterations",
            "1",
            "--out",
            path_str(&out),
        ];
        args.extend(flag);
        let o = fbknee(&args);
        assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
        let text = stdout(&o);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        if want.is_empty() {
            assert!(!text.contains("at rest first:"), "{text}");
            assert!(v["result"]["at_rest_first"].is_null());
            assert_eq!(v["settings"]["at_rest_first"], false);
        } else {
            assert!(
                text.contains("at rest first:") && text.contains("continued"),
                "{text}"
            );
            assert_eq!(v["result"]["at_rest_first"], want);
            assert_eq!(v["settings"]["at_rest_first"], true);
        }
    }
}

#[test]
fn optimize_bad_flags_are_usage_errors() {
    assert_usage_error(&fbknee(&["optimize", "--gait", "3"]), &["gait"]);
    let o = fbknee(&["optimize", "--gait", "1", "--starts", "0"]);
    assert_clean_error(&o, 2, &["starts"]);
    let o = fbknee(&["optimize", "--gait", "1", "--speed", "-1km/h"]);
    assert_eq!(o.status.code(), Some(2));
    for bad in ["0", "-0.5", "NaN"] {
        let o = fbknee(&["optimize", "--gait", "1", "--screening", bad]);
        assert_clean_error(&o, 2, &["screening"]);
    }
    let o = fbknee(&["optimize", "--gait", "1", "--screening", "lots"]);
    assert_eq!(o.status.code(), Some(2));
}

// ------------------------------------------------------------------ sweep

/// The rows of a sweep folder's `results.jsonl`, each parsed.
fn sweep_rows(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("results.jsonl"))
        .expect("results.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("every line is one JSON row"))
        .collect()
}

/// `(gait, knee, speed in km/h × 1000)` of every row, sorted.
fn sweep_cases(rows: &[serde_json::Value]) -> Vec<(u64, String, i64)> {
    let mut c: Vec<_> = rows
        .iter()
        .map(|r| {
            (
                r["gait"].as_u64().unwrap(),
                r["knee"].as_str().unwrap().to_string(),
                (r["speed_kmh"].as_f64().unwrap() * 1000.0).round() as i64,
            )
        })
        .collect();
    c.sort();
    c
}

const SWEEP: [&str; 9] = [
    "sweep",
    "--gait",
    "1",
    "--knee",
    "crossed,revolute",
    "--speeds",
    "2.0:2.2:0.2km/h",
    "--jobs",
    "2",
];

#[test]
fn sweep_killed_midway_resumes_with_every_case_exactly_once() {
    let dir = scratch("sweep_resume");
    let out = path_str(&dir);
    let o = fbknee(&[&SWEEP[..], &["--out", out]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let expected: Vec<(u64, String, i64)> = ["crossed", "revolute"]
        .iter()
        .flat_map(|k| [2000, 2200].map(|v| (1, k.to_string(), v)))
        .collect();
    let full = sweep_rows(&dir);
    assert_eq!(sweep_cases(&full), expected);
    let text = stdout(&o);
    assert!(text.contains("revolute") && text.contains("C_W"), "{text}");
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(spec["cases"].as_array().unwrap().len(), 4);
    assert!(spec["model"].is_object() && spec["settings"].is_object());

    // A kill mid-way: the first row complete, the second cut in the middle of its line.
    let jsonl = dir.join("results.jsonl");
    let bytes = std::fs::read(&jsonl).unwrap();
    let first = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
    let second = bytes[first..].iter().position(|&b| b == b'\n').unwrap();
    std::fs::write(&jsonl, &bytes[..first + second / 2]).unwrap();
    let o = fbknee(&[&SWEEP[..], &["--out", out, "--resume"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("truncated"), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("1 already done, 3 run now"),
        "{}",
        stdout(&o)
    );
    let rows = sweep_rows(&dir);
    assert_eq!(sweep_cases(&rows), expected, "every case exactly once");
    // The recomputed cases agree with the uninterrupted run.
    for r in &rows {
        let twin = full
            .iter()
            .find(|f| f["knee"] == r["knee"] && f["speed_kmh"] == r["speed_kmh"])
            .unwrap();
        let (a, b) = (
            r["criterion"].as_f64().unwrap(),
            twin["criterion"].as_f64().unwrap(),
        );
        assert!((a - b).abs() <= 1e-6 * b, "{a} vs {b}");
        assert_eq!(r["success"], true);
    }
    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");

    // Resuming a complete sweep runs nothing and changes nothing.
    let before = std::fs::read(&jsonl).unwrap();
    let o = fbknee(&[&SWEEP[..], &["--out", out, "--resume", "--quiet"]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("4 already done, 0 run now"));
    assert_eq!(std::fs::read(&jsonl).unwrap(), before);
    // Without --resume, an existing sweep is not overwritten.
    let o = fbknee(&[&SWEEP[..], &["--out", out]].concat());
    assert_clean_error(&o, 2, &["--resume"]);
    assert_eq!(std::fs::read(&jsonl).unwrap(), before);
    // Nor resumed with other settings.
    let o = fbknee(
        &[
            &SWEEP[..],
            &["--out", out, "--resume", "--max-iterations", "5"],
        ]
        .concat(),
    );
    assert_clean_error(&o, 2, &["settings"]);
}

/// A row as `results.jsonl` holds it.
fn fake_row(knee: &str, speed_kmh: f64, success: bool) -> String {
    serde_json::json!({
        "gait": 1, "knee": knee, "speed_kmh": speed_kmh,
        "status": if success { "converged" } else { "max_iterations" },
        "success": success, "feasible": success,
        "criterion": 70.0, "criterion_ds": 0.0, "criterion_ss": 70.0,
        "step_length": 0.3, "duration": 0.55, "duration_ds": 0.0,
        "max_violation": 0.0, "iterations": 30, "warm": false, "elapsed_s": 1.0,
        "params": vec![0.0; 16]
    })
    .to_string()
}

#[test]
fn sweep_folders_of_earlier_versions_resume_with_the_flags_they_ran_with() {
    // A sweep.json written before `at_rest_first`, `sqp.least_norm_multipliers` and
    // `run.heel_strike` existed: those fields read as their serde defaults, which describe
    // how it ran (SPEC's heel-strike rows throughout), so `--no-at-rest-first` resumes it
    // and the new default does not.
    let dir = scratch("sweep_old_folder");
    let out = path_str(&dir);
    let args = [
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "2.2km/h",
        "--max-iterations",
        "1",
        "--quiet",
        "--out",
        out,
    ];
    let o = fbknee(&args);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    let spec_path = dir.join("sweep.json");
    let mut spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&spec_path).unwrap()).unwrap();
    assert_eq!(spec["settings"]["at_rest_first"], true);
    let settings = spec["settings"].as_object_mut().unwrap();
    settings.remove("at_rest_first");
    settings["sqp"]
        .as_object_mut()
        .unwrap()
        .remove("least_norm_multipliers");
    spec["model"]["run"]
        .as_object_mut()
        .unwrap()
        .remove("heel_strike");
    std::fs::write(&spec_path, serde_json::to_string(&spec).unwrap()).unwrap();
    let resume = |extra: &[&str]| fbknee(&[&args[..], &["--resume"], extra].concat());
    let o = resume(&["--no-at-rest-first"]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("1 already done, 0 run now"),
        "{}",
        stdout(&o)
    );
    let o = resume(&[]);
    assert_clean_error(&o, 2, &["settings"]);
}

/// Writes the `sweep.json` that `fbknee sweep --gait 1 --knee crossed --speeds SPEEDS`
/// (default flags otherwise) writes in `dir`, so that `--resume` finds its sweep.
fn write_sweep_json(dir: &Path, speeds_kmh: &[f64]) {
    use fbknee_core::gait::optimize::OptimizeSettings;
    use fbknee_core::sweep::SweepSpec;
    let mut settings = OptimizeSettings {
        starts: 1,
        ..OptimizeSettings::default()
    };
    settings.sqp.max_iterations = 300;
    settings.at_rest_first = true;
    let spec = SweepSpec {
        gaits: vec![fbknee_core::gait::GaitKind::One],
        knees: vec![fbknee_core::KneeKind::Crossed],
        speeds_kmh: speeds_kmh.to_vec(),
        model: Model::default(),
        settings,
        starts_gait2: Some(4),
        warm_start: true,
        share_basins: true,
        share_rounds: fbknee_core::sweep::DEFAULT_SHARE_ROUNDS,
        search: false,
    };
    std::fs::write(
        dir.join("sweep.json"),
        serde_json::to_string_pretty(&spec).unwrap(),
    )
    .unwrap();
}

#[test]
fn sweep_resume_of_a_complete_folder_does_nothing() {
    let dir = scratch("sweep_complete");
    write_sweep_json(&dir, &[2.0, 2.2]);
    let jsonl = dir.join("results.jsonl");
    // A complete sweep whose last line lost only its newline.
    let text = format!(
        "{}\n{}",
        fake_row("crossed", 2.0, true),
        fake_row("crossed", 2.2, true)
    );
    std::fs::write(&jsonl, &text).unwrap();
    let args = [
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "2.0,2.2km/h",
        "--out",
        path_str(&dir),
        "--resume",
    ];
    let o = fbknee(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("2 already done, 0 run now"),
        "{}",
        stdout(&o)
    );
    assert_eq!(
        std::fs::read_to_string(&jsonl).unwrap(),
        format!("{text}\n")
    );
    assert_eq!(sweep_rows(&dir).len(), 2);
    let o = fbknee(&args);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        std::fs::read_to_string(&jsonl).unwrap(),
        format!("{text}\n")
    );
    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(dir.join("sweep.json").exists());

    // A complete sweep with a failed case: nothing is rerun, exit code 1.
    let resume_2_speeds = |dir: &Path| {
        fbknee(&[
            "sweep",
            "--gait",
            "1",
            "--knee",
            "crossed",
            "--speeds",
            "2.0,2.2km/h",
            "--out",
            path_str(dir),
            "--resume",
        ])
    };
    let dir = scratch("sweep_complete_failed");
    write_sweep_json(&dir, &[2.0, 2.2]);
    let text = format!(
        "{}\n{}\n",
        fake_row("crossed", 2.0, true),
        fake_row("crossed", 2.2, false)
    );
    std::fs::write(dir.join("results.jsonl"), &text).unwrap();
    let o = resume_2_speeds(&dir);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 2 cases did not converge"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("results.jsonl")).unwrap(),
        text
    );
    // The same with the failed case feasible: the message says so (as optimize's does).
    let dir = scratch("sweep_complete_feasible");
    write_sweep_json(&dir, &[2.0, 2.2]);
    let feasible =
        fake_row("crossed", 2.2, false).replace("\"feasible\":false", "\"feasible\":true");
    assert!(feasible.contains("\"feasible\":true"));
    let text = format!("{}\n{feasible}\n", fake_row("crossed", 2.0, true));
    std::fs::write(dir.join("results.jsonl"), &text).unwrap();
    let o = resume_2_speeds(&dir);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 2 cases are feasible but the SQP did not converge")
            && stderr(&o).contains("(max_iterations, feasible)"),
        "{}",
        stderr(&o)
    );

    // A corrupt complete line is refused, not silently dropped.
    let dir = scratch("sweep_corrupt");
    write_sweep_json(&dir, &[2.2]);
    let text = format!("{{\"gait\": 1,\n{}\n", fake_row("crossed", 2.2, true));
    std::fs::write(dir.join("results.jsonl"), &text).unwrap();
    let o = fbknee(&[
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "2.2km/h",
        "--out",
        path_str(&dir),
        "--resume",
    ]);
    assert_clean_error(&o, 2, &["results.jsonl:1"]);
}

#[test]
fn sweep_shares_basins_unless_told_not_to() {
    // Gait 1's open knee at 1.5 km/h reaches its lower basin from the revolute knee's
    // optimum (docs/SEARCH.md): a further journal line, the table's origin, the summary.
    let args = |out: &str, extra: &[&str]| {
        let mut a = vec![
            "sweep",
            "--gait",
            "1",
            "--knee",
            "open,revolute",
            "--speeds",
            "1.5km/h",
            "--quiet",
            "--out",
        ];
        a.push(out);
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let run = |a: Vec<String>| fbknee(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let dir = scratch("sweep_share");
    let o = run(args(path_str(&dir), &[]));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("from revolute 1.5 km/h") && text.contains("1 case lowered"),
        "{text}"
    );
    let rounds: Vec<u64> = sweep_rows(&dir)
        .iter()
        .map(|r| r["round"].as_u64().unwrap())
        .collect();
    assert_eq!(rounds, [0, 0, 1]);
    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .ends_with(",origin,round,physical,max_violation_fine"),
        "{csv}"
    );
    assert!(csv.contains(",from revolute 1.5 km/h,1,true,"), "{csv}");
    // Resumed: nothing runs, nothing is written.
    let before = std::fs::read(dir.join("results.jsonl")).unwrap();
    let o = run(args(path_str(&dir), &["--resume"]));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("2 already done, 0 run now"),
        "{}",
        stdout(&o)
    );
    assert_eq!(std::fs::read(dir.join("results.jsonl")).unwrap(), before);

    let dir = scratch("sweep_no_share");
    let o = run(args(path_str(&dir), &["--no-share-basins"]));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("off (--no-share-basins)"),
        "{}",
        stdout(&o)
    );
    assert!(!stdout(&o).contains("from revolute"), "{}", stdout(&o));
    assert_eq!(sweep_rows(&dir).len(), 2);
    // The pass only adds rows on top of the series': resuming with it finishes the job.
    let o = run(args(path_str(&dir), &["--resume"]));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("1 case lowered"), "{}", stdout(&o));
    assert_eq!(sweep_rows(&dir).len(), 3);
    // The search changes the series' rows: resuming with it is refused.
    let o = run(args(path_str(&dir), &["--resume", "--search"]));
    assert_clean_error(&o, 2, &["search"]);
    let o = run(args(
        path_str(&scratch("sweep_rounds")),
        &["--share-rounds", "0"],
    ));
    assert_clean_error(&o, 2, &["--share-rounds 0"]);
}

#[test]
fn sweep_bad_input_is_a_usage_error() {
    let dir = scratch("sweep_bad");
    let out = path_str(&dir);
    let run = |gait: &str, knee: &str, speeds: &str, extra: &[&str]| {
        let args = [
            &[
                "sweep", "--gait", gait, "--knee", knee, "--speeds", speeds, "--out", out,
            ][..],
            extra,
        ]
        .concat();
        fbknee(&args)
    };
    for speeds in [
        "1.0:4.0:0.2",
        "2.2",
        "4.0:1.0:0.2km/h",
        "1.0:4.0:0km/h",
        "1.0:4.0:-0.2km/h",
        "1.0:4.0km/h",
        "1:2:3:4km/h",
        "0:4:0.2km/h",
        "2.2mph",
        "2.2,2.2km/h",
        "",
    ] {
        assert_usage_error(&run("1", "crossed", speeds, &[]), &["speeds"]);
    }
    assert_usage_error(&run("3", "crossed", "2km/h", &[]), &["gait"]);
    assert_usage_error(&run("", "crossed", "2km/h", &[]), &["gait"]);
    assert_usage_error(&run("1", "hinge", "2km/h", &[]), &["knee"]);
    assert_usage_error(&run("1", "", "2km/h", &[]), &["knee"]);
    assert_usage_error(&run("1", "crossed,", "2km/h", &[]), &["knee"]);
    assert_clean_error(
        &run("1", "crossed", "2km/h", &["--jobs", "0"]),
        2,
        &["jobs"],
    );
    assert_clean_error(
        &run("1", "crossed", "2km/h", &["--starts", "0"]),
        2,
        &["starts"],
    );
    assert_clean_error(&run("1", "crossed,crossed", "2km/h", &[]), 2, &["twice"]);
    assert_clean_error(&run("1,1", "crossed", "2km/h", &[]), 2, &["twice"]);
    let o = fbknee(&[
        "sweep", "--gait", "1", "--knee", "crossed", "--speeds", "2km/h",
    ]);
    assert_usage_error(&o, &["--out"]);
    assert!(!dir.join("results.jsonl").exists(), "nothing ran");
}

#[test]
fn reproduce_quick_writes_the_report_and_every_figure() {
    let dir = scratch("reproduce_quick");
    // One speed keeps the debug run short; the knee variants still run at 2.2 km/h.
    let o = fbknee(&[
        "reproduce",
        "--quick",
        "--speeds",
        "2.2km/h",
        "--out",
        path_str(&dir),
    ]);
    let code = o.status.code();
    assert!(
        code == Some(0) || code == Some(1),
        "exit {code:?}: {}",
        stderr(&o)
    );
    let report = std::fs::read_to_string(dir.join("REPORT.md")).expect("REPORT.md written");
    for claim in [
        "**(a)**", "**(b)**", "**(c)**", "**(d)**", "**(e)**", "**(f)**",
    ] {
        assert!(report.contains(claim), "REPORT.md lacks claim {claim}");
    }
    assert!(report.contains("HOLD"), "{report}");
    assert!(report.contains("Three-way comparison"), "{report}");
    for row in [
        "crossed / shin_b",
        "open / flexion",
        "revolute / plain",
        "mass-matched",
    ] {
        assert!(report.contains(row), "REPORT.md lacks {row}");
    }
    if code == Some(1) {
        assert!(stderr(&o).contains("did not converge"), "{}", stderr(&o));
        assert!(!report.contains("None: every optimisation converged"));
    }
    for fig in [
        "fig04_06_08",
        "fig07",
        "fig13",
        "fig14",
        "fig15",
        "fig16",
        "fig17",
        "fig18",
        "fig19",
        "fig20",
        "fig21",
    ] {
        for ext in ["svg", "png"] {
            let p = dir.join(format!("{fig}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 0, "{} missing or empty", p.display());
            assert!(
                report.contains(&format!("{fig}.{ext}")),
                "REPORT.md lacks {fig}.{ext}"
            );
        }
    }
}

#[test]
fn reproduce_refuses_zero_jobs() {
    let dir = scratch("reproduce_jobs");
    let o = fbknee(&[
        "reproduce",
        "--quick",
        "--jobs",
        "0",
        "--out",
        path_str(&dir),
    ]);
    assert_clean_error(&o, 2, &["jobs"]);
    assert!(!dir.join("REPORT.md").exists());
}

// ------------------------------------------------------------------ review fixes

/// A cut-short `optimize --gait 1` result file (fast; converged or not).
fn quick_result(dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    let o = fbknee(&[
        "optimize",
        "--local",
        "--gait",
        "1",
        "--max-iterations",
        "1",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    assert!(out.exists(), "{}", stderr(&o));
    out
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

/// The help of a subcommand with its line breaks squeezed out.
fn help_text(command: &str) -> String {
    let o = fbknee(&[command, "--help"]);
    assert!(o.status.success(), "{}", stderr(&o));
    stdout(&o).split_whitespace().collect::<Vec<_>>().join(" ")
}

#[test]
fn bad_output_paths_are_refused_before_any_work() {
    let dir = scratch("bad_out");
    let result = quick_result(&dir, "r.json");
    let missing = dir.join("no").join("such");
    let folder = dir.join("folder.json");
    std::fs::create_dir_all(&folder).unwrap();
    let plain = dir.join("plain.txt");
    std::fs::write(&plain, "x").unwrap();
    let gone = |name: &str| path_str(&missing.join(name)).to_string();
    // optimize and evaluate: refused before the optimisation (nothing on stdout: no
    // summary of a run); the folder named exactly, the message saying what is wrong.
    for cmd in ["optimize", "evaluate"] {
        let o = fbknee(&[cmd, "--gait", "1", "--out", &gone("g.json")]);
        assert_clean_error(&o, 2, &["--out", "does not exist"]);
        let o = fbknee(&[cmd, "--gait", "1", "--out", path_str(&folder)]);
        assert_clean_error(&o, 2, &["--out", "is a folder"]);
        let o = fbknee(&[cmd, "--gait", "1", "--out", path_str(&plain.join("g.json"))]);
        assert_clean_error(&o, 2, &["--out", "is not a folder"]);
    }
    // animate, whatever the frame
    let r = path_str(&result);
    let o = fbknee(&["animate", "--result", r, "--out", &gone("a.svg")]);
    assert_clean_error(&o, 2, &["--out", "does not exist"]);
    let svg_folder = dir.join("folder.svg");
    std::fs::create_dir_all(&svg_folder).unwrap();
    let o = fbknee(&["animate", "--result", r, "--out", path_str(&svg_folder)]);
    assert_clean_error(&o, 2, &["--out", "is a folder"]);
    let o = fbknee(&[
        "animate",
        "--result",
        r,
        "--frame",
        "1",
        "--out",
        &gone("a.png"),
    ]);
    assert_clean_error(&o, 2, &["--out"]);
    // fourbar: refused before the table is printed
    let o = fbknee(&["fourbar", "--plot", &gone("p.svg")]);
    assert_clean_error(&o, 2, &["--plot", "does not exist"]);
    let o = fbknee(&["fourbar", "--postures", path_str(&svg_folder)]);
    assert_clean_error(&o, 2, &["--postures", "is a folder"]);
    // sweep and reproduce: a file where the folder should be
    let sweep = |out: &str| {
        fbknee(&[
            "sweep", "--gait", "1", "--knee", "crossed", "--speeds", "2km/h", "--quiet", "--out",
            out,
        ])
    };
    assert_clean_error(&sweep(path_str(&plain)), 2, &["--out", "not a folder"]);
    assert_clean_error(
        &sweep(path_str(&plain.join("sub"))),
        2,
        &["--out", "cannot create"],
    );
    let o = fbknee(&["reproduce", "--quick", "--out", path_str(&plain)]);
    assert_clean_error(&o, 2, &["--out", "not a folder"]);
    assert_eq!(std::fs::read_to_string(&plain).unwrap(), "x");
}

#[test]
fn animate_bounds_its_frames_and_builds_only_the_frame_asked_for() {
    let dir = scratch("animate_frames");
    let result = quick_result(&dir, "r.json");
    let mut v = read_json(&result);
    let samples = v["result"]["record"]["samples"].as_array_mut().unwrap();
    let last = samples.len() - 1;
    samples[last]["t"] = serde_json::json!(1e6);
    let huge = dir.join("huge.json");
    write_json(&huge, &v);
    for (out, frame) in [("a.svg", None), ("a.gif", None), ("a.png", Some("3"))] {
        let out = dir.join(out);
        let mut args = vec![
            "animate",
            "--result",
            path_str(&huge),
            "--out",
            path_str(&out),
        ];
        if let Some(k) = frame {
            args.extend(["--frame", k]);
        }
        let o = fbknee(&args);
        // refused on reading: a sample time outside the step (the record's own duration)
        assert_clean_error(&o, 2, &["samples[", "outside the step"]);
        assert!(!out.exists());
    }
    // Sample times out of order are refused on reading.
    let samples = v["result"]["record"]["samples"].as_array_mut().unwrap();
    samples[last]["t"] = serde_json::json!(-1.0);
    let backwards = dir.join("backwards.json");
    write_json(&backwards, &v);
    let o = fbknee(&[
        "animate",
        "--result",
        path_str(&backwards),
        "--out",
        path_str(&dir.join("b.svg")),
    ]);
    assert_clean_error(&o, 2, &["in order"]);
    // --frame K is checked against the count (2 steps of about 0.55 s at 25 fps), and a
    // frame inside it is written.
    let r = path_str(&result);
    let png = dir.join("f.png");
    let o = fbknee(&[
        "animate",
        "--result",
        r,
        "--frame",
        "100000",
        "--out",
        path_str(&png),
    ]);
    assert_clean_error(&o, 2, &["--frame 100000", "frames"]);
    let o = fbknee(&[
        "animate",
        "--result",
        r,
        "--frame",
        "3",
        "--out",
        path_str(&png),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let count: usize = text
        .strip_prefix("frame 3 of ")
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!((20..100).contains(&count), "{text}");
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    // The last frame is there, the one after it is not.
    let last = (count - 1).to_string();
    let o = fbknee(&[
        "animate",
        "--result",
        r,
        "--frame",
        &last,
        "--out",
        path_str(&png),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let after = count.to_string();
    let o = fbknee(&[
        "animate",
        "--result",
        r,
        "--frame",
        &after,
        "--out",
        path_str(&png),
    ]);
    assert_clean_error(&o, 2, &["--frame"]);
}

/// A gait-1 parameter file (evaluate --out of the built-in start) with the hip 5 m high:
/// a leg out of reach.
fn out_of_reach_params(dir: &Path) -> PathBuf {
    let start = dir.join("start.json");
    let o = fbknee(&["evaluate", "--gait", "1", "--out", path_str(&start)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut v = read_json(&start);
    let i = v["param_names"]
        .as_array()
        .unwrap()
        .iter()
        .position(|n| n == "y_h(T)")
        .unwrap();
    v["params"][i] = serde_json::json!(5.0);
    let bad = dir.join("bad.json");
    write_json(&bad, &v);
    bad
}

#[test]
fn optimize_refuses_a_start_out_of_reach_as_bad_input() {
    let dir = scratch("optimize_bad_start");
    let bad = out_of_reach_params(&dir);
    let out = dir.join("o.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--start",
        path_str(&bad),
        "--out",
        path_str(&out),
    ]);
    assert_clean_error(&o, 2, &["could not start"]);
    assert!(stderr(&o).contains("out of reach"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn sweep_speeds_stop_at_their_stop_and_bare_speeds_need_one_unit() {
    let dir = scratch("sweep_speeds");
    let out = dir.join("s");
    let o = fbknee(&[
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "2.0:2.2:0.3km/h",
        "--max-iterations",
        "1",
        "--quiet",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    assert_eq!(
        sweep_cases(&sweep_rows(&out)),
        vec![(1, "crossed".to_string(), 2000)],
        "2.3 is past the stop"
    );
    let run = |speeds: &str| {
        fbknee(&[
            "sweep",
            "--gait",
            "1",
            "--knee",
            "crossed",
            "--speeds",
            speeds,
            "--out",
            path_str(&dir.join("never")),
        ])
    };
    assert_usage_error(&run("2.0,2.2km/h,3m/s"), &["give every speed its unit"]);
    assert_usage_error(&run("2:3:0.1mph"), &["unknown speed unit `mph`"]);
    assert!(!dir.join("never").exists());
}

#[test]
fn jobs_are_bounded() {
    let dir = scratch("jobs_bound");
    let sweep = |jobs: &str| {
        fbknee(&[
            "sweep",
            "--gait",
            "1",
            "--knee",
            "crossed",
            "--speeds",
            "2.2km/h",
            "--max-iterations",
            "1",
            "--quiet",
            "--jobs",
            jobs,
            "--out",
            path_str(&dir.join(format!("s{jobs}"))),
        ])
    };
    for jobs in ["1025", "2000", "100000"] {
        assert_clean_error(&sweep(jobs), 2, &["--jobs", "1024"]);
        let o = fbknee(&[
            "reproduce",
            "--quick",
            "--jobs",
            jobs,
            "--out",
            path_str(&dir),
        ]);
        assert_clean_error(&o, 2, &["--jobs", "1024"]);
    }
    assert!(!dir.join("REPORT.md").exists());
    // The largest allowed starts no more threads than one gait-1 series can use.
    let o = sweep("1024");
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("run now) on ") && !text.contains("1024 threads"),
        "{text}"
    );
}

#[test]
fn sweep_resume_needs_a_sweep_to_resume() {
    let dir = scratch("sweep_resume_nothing");
    let resume = |out: &Path| {
        fbknee(&[
            "sweep",
            "--gait",
            "1",
            "--knee",
            "crossed",
            "--speeds",
            "2.2km/h",
            "--quiet",
            "--resume",
            "--out",
            path_str(out),
        ])
    };
    let missing = dir.join("missing");
    assert_clean_error(
        &resume(&missing),
        2,
        &["nothing to resume", "no sweep.json"],
    );
    assert!(!missing.exists(), "no folder is created");
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    assert_clean_error(
        &resume(&other),
        2,
        &["nothing to resume", "without --resume"],
    );
    assert!(!other.join("results.jsonl").exists());
    let corrupt = dir.join("corrupt");
    std::fs::create_dir_all(&corrupt).unwrap();
    std::fs::write(corrupt.join("sweep.json"), "{}").unwrap();
    assert_clean_error(&resume(&corrupt), 2, &["sweep.json", "missing field"]);
    std::fs::write(corrupt.join("sweep.json"), "{ not json").unwrap();
    assert_clean_error(&resume(&corrupt), 2, &["sweep.json", "not valid JSON"]);
    assert!(!corrupt.join("results.jsonl").exists());
}

#[test]
fn help_states_the_limits() {
    let optimize = help_text("optimize");
    assert!(
        optimize.contains("up to about twice N iterations"),
        "{optimize}"
    );
    assert!(
        optimize.contains("a multiple of 4, at most 1024"),
        "{optimize}"
    );
    assert!(optimize.contains("wins over its `params`"), "{optimize}");
    let sweep = help_text("sweep");
    assert!(sweep.contains("up to about twice N iterations"), "{sweep}");
    assert!(sweep.contains("1 to 1024"), "{sweep}");
    let evaluate = help_text("evaluate");
    assert!(
        evaluate.contains("a multiple of 4, at most 1024"),
        "{evaluate}"
    );
    assert!(evaluate.contains("wins over its `params`"), "{evaluate}");
    // The limits stated are the ones applied.
    let o = fbknee(&["optimize", "--gait", "1", "--samples", "1028"]);
    assert_clean_error(&o, 2, &["--samples 1028", "1024"]);
    let o = fbknee(&["evaluate", "--gait", "1", "--samples", "1028"]);
    assert_clean_error(&o, 2, &["--samples 1028", "1024"]);
}

#[test]
fn negative_numbers_reach_the_range_checks() {
    let o = fbknee(&["fourbar", "--step-deg", "-1"]);
    assert_clean_error(&o, 2, &["--step-deg -1", "[0.001, 90]"]);
    // Integer flags: clap's own message about the value, not "unexpected argument".
    let o = fbknee(&["optimize", "--gait", "1", "--samples", "-4"]);
    assert_usage_error(&o, &["'-4'", "--samples"]);
    assert!(
        !stderr(&o).contains("unexpected argument"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn gait2_only_flags_warn_with_gait1() {
    let dir = scratch("gait2_only");
    let o = fbknee(&["evaluate", "--gait", "1", "--heel-strike", "at-rest"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: --heel-strike applies to gait 2 only"),
        "{}",
        stderr(&o)
    );
    let o = fbknee(&["evaluate", "--gait", "2", "--heel-strike", "at-rest"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let o = fbknee(&[
        "optimize",
        "--local",
        "--gait",
        "1",
        "--heel-strike",
        "impact",
        "--no-at-rest-first",
        "--max-iterations",
        "1",
        "--out",
        path_str(&dir.join("o.json")),
    ]);
    let err = stderr(&o);
    assert!(
        err.contains("warning: --heel-strike applies to gait 2 only")
            && err.contains("warning: --no-at-rest-first applies to gait 2 only"),
        "{err}"
    );
    let o = fbknee(&[
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "2.2km/h",
        "--max-iterations",
        "1",
        "--no-at-rest-first",
        "--quiet",
        "--out",
        path_str(&dir.join("s")),
    ]);
    assert!(
        stderr(&o).contains("warning: --no-at-rest-first applies to gait 2 only"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn edited_params_beside_a_chart_are_flagged_and_the_chart_wins() {
    let dir = scratch("params_vs_chart");
    let result = quick_result(&dir, "r.json");
    let eval = |path: &Path| fbknee(&["evaluate", "--gait", "1", "--params", path_str(path)]);
    let o = eval(&result);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let cw = printed_cw(&stdout(&o));
    // Edit `d` in the file: the chart is still evaluated, and the warning says so.
    let mut v = read_json(&result);
    let d = v["param_names"]
        .as_array()
        .unwrap()
        .iter()
        .position(|n| n == "d")
        .unwrap();
    v["params"][d] = serde_json::json!(v["params"][d].as_f64().unwrap() + 0.02);
    let edited = dir.join("edited.json");
    write_json(&edited, &v);
    let o = eval(&edited);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("params in")
            && err.contains("differ from its chart (d)")
            && err.contains("using the chart")
            && err.contains("delete `result.chart`"),
        "{err}"
    );
    assert_eq!(printed_cw(&stdout(&o)), cw, "the chart wins");
    let o = fbknee(&[
        "optimize",
        "--local",
        "--gait",
        "1",
        "--start",
        path_str(&edited),
        "--max-iterations",
        "1",
        "--out",
        path_str(&dir.join("o.json")),
    ]);
    assert!(
        stderr(&o).contains("differ from its chart (d)"),
        "{}",
        stderr(&o)
    );
    // Without the chart the edited params are evaluated, with no warning.
    v["result"]
        .as_object_mut()
        .unwrap()
        .remove("chart")
        .unwrap();
    let no_chart = dir.join("no_chart.json");
    write_json(&no_chart, &v);
    let o = eval(&no_chart);
    assert!(
        o.status.success() || stderr(&o).contains("cannot be assembled"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("differ"), "{}", stderr(&o));
    // evaluate --out keeps the chart as `chart`, named as such.
    let e = dir.join("e.json");
    let o = fbknee(&[
        "evaluate",
        "--gait",
        "1",
        "--params",
        path_str(&result),
        "--out",
        path_str(&e),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut w = read_json(&e);
    assert!(w["chart"].is_array());
    w["params"][d] = serde_json::json!(w["params"][d].as_f64().unwrap() - 0.02);
    write_json(&e, &w);
    let err = stderr(&eval(&e));
    assert!(err.contains("delete `chart`"), "{err}");
}

#[test]
fn optimize_start_recorded_for_another_knee_or_speed_warns() {
    let dir = scratch("optimize_start_mismatch");
    let result = quick_result(&dir, "r.json");
    let run = |extra: &[&str]| {
        let out = dir.join("o.json");
        let args = [
            &[
                "optimize",
                "--local",
                "--gait",
                "1",
                "--max-iterations",
                "1",
                "--start",
                path_str(&result),
                "--out",
                path_str(&out),
            ][..],
            extra,
        ]
        .concat();
        stderr(&fbknee(&args))
    };
    let err = run(&["--knee", "open"]);
    assert!(
        err.contains("warning: the parameters were recorded for the crossed knee, optimised with the open knee"),
        "{err}"
    );
    let err = run(&["--speed", "3km/h"]);
    assert!(
        err.contains("warning: the parameters were recorded at 2.2 km/h"),
        "{err}"
    );
    let err = run(&[]);
    assert!(!err.contains("warning"), "{err}");
}

#[test]
fn a_four_bar_with_parallel_bars_names_its_lengths() {
    let dir = scratch("parallel_bars");
    let o = fbknee(&["model", "--print"]);
    let text = stdout(&o);
    let mut in_knee = false;
    let edited: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with('[') {
                in_knee = l == "[knee]";
            }
            match l.split(" = ").next() {
                Some("a" | "b" | "c" | "d") if in_knee => format!("{} = 1.0", &l[..1]),
                _ => l.to_string(),
            }
        })
        .collect();
    let path = dir.join("parallel.toml");
    std::fs::write(&path, edited.join("\n") + "\n").unwrap();
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["parallel", "knee.a", "knee.b", "knee.c", "knee.d"]);
}

/// Ctrl-C (SIGINT) during an optimisation (the default search): the SQP stops within one
/// iteration, the best point so far is written to --out with status `interrupted`, and
/// the exit code is 130.
#[cfg(unix)]
#[test]
fn ctrl_c_stops_an_optimisation_and_writes_its_best_point() {
    let dir = scratch("ctrl_c_optimize");
    let out = dir.join("g2.json");
    let child = Command::new(env!("CARGO_BIN_EXE_fbknee"))
        .args([
            "optimize",
            "--gait",
            "2",
            "--no-at-rest-first",
            "--out",
            path_str(&out),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the fbknee binary runs");
    // gait-2 starts take seconds: interrupt them under way
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let o = child.wait_with_output().expect("fbknee ends");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("interrupted (Ctrl-C)"),
        "{}",
        stderr(&o)
    );
    assert!(
        stdout(&o)
            .lines()
            .any(|l| l.starts_with("status:") && l[7..].trim_start().starts_with("interrupted")),
        "{}",
        stdout(&o)
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("result written")).unwrap();
    assert_eq!(file["result"]["status"], "interrupted");
    // the default search stopped: every start where it was, none cut or continued after
    assert_eq!(file["search"]["interrupted"], true);
    let params = file["params"].as_array().expect("params");
    assert_eq!(params.len(), 30);
    assert!(params
        .iter()
        .all(|v| v.as_f64().is_some_and(f64::is_finite)));
}

// ---- hardening (issue #22) ------------------------------------------------------------

/// `status` and `C_W` of an optimize result file.
fn status_and_criterion(path: &Path) -> (String, f64) {
    let v = read_json(path);
    let r = &v["result"];
    let status = r["status"].as_str().expect("status").to_string();
    let cw = r["criterion"]
        .as_f64()
        .or_else(|| r["evaluation"]["criterion"].as_f64())
        .expect("criterion");
    (status, cw)
}

#[test]
fn an_iteration_limit_near_the_integer_range_is_no_limit() {
    // `4 * max_iterations + 20` used to wrap: the run stopped with `max_iterations` after 16
    // iterations. The largest limit must behave like the default one (which is not hit).
    let dir = scratch("huge_max_iterations");
    let (big, default) = (dir.join("big.json"), dir.join("default.json"));
    let max = i64::MAX.to_string();
    let o = fbknee(&[
        "optimize",
        "--local",
        "--gait",
        "1",
        "--max-iterations",
        &max,
        "--out",
        path_str(&big),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fbknee(&[
        "optimize",
        "--local",
        "--gait",
        "1",
        "--out",
        path_str(&default),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (s_big, cw_big) = status_and_criterion(&big);
    let (s_def, cw_def) = status_and_criterion(&default);
    assert_ne!(s_big, "max_iterations", "{s_big}");
    assert_eq!(s_big, s_def);
    assert_eq!(cw_big, cw_def);
    // A limit beyond 64 bits is a usage error, not a wrap.
    let o = fbknee(&["optimize", "--gait", "1", "--max-iterations", "1e30"]);
    assert_usage_error(&o, &["--max-iterations"]);
}

#[test]
fn model_check_refuses_what_every_evaluation_refuses() {
    let dir = scratch("check_limits");
    for (name, from, to, field) in [
        (
            "speed.toml",
            "speed_kmh = 2.2",
            "speed_kmh = 1e300",
            "run.speed_kmh",
        ),
        (
            "slow.toml",
            "speed_kmh = 2.2",
            "speed_kmh = 1e-9",
            "run.speed_kmh",
        ),
        ("a.toml", "a = 0.029", "a = 1e300", "knee.a"),
        ("g.toml", "gravity = 9.81", "gravity = 1e300", "gravity"),
    ] {
        let path = edited_model(&dir, name, from, to);
        let o = fbknee(&["model", "--check", path_str(&path)]);
        assert_clean_error(&o, 2, &[name, field]);
        // the same refusal from a command that works on the model
        let o = fbknee(&["evaluate", "--gait", "1", "--model", path_str(&path)]);
        assert_clean_error(&o, 2, &[field]);
    }
    // the shin's length: the first `length = 0.392` line after `[shin]`
    let o = fbknee(&["model", "--print"]);
    let text = stdout(&o);
    let at = text.find("[shin]").unwrap();
    let shin = text[at..].replacen("length = 0.392", "length = 1e300", 1);
    let path = dir.join("shin.toml");
    std::fs::write(&path, format!("{}{shin}", &text[..at])).unwrap();
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["shin.length", "1e300"]);
    // samples: the limit stated is the one that works, 4x finer check grid included
    let path = edited_model(
        &dir,
        "samples.toml",
        "samples_single_support = 32",
        "samples_single_support = 1028",
    );
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["run.samples_single_support", "1024"]);
    let o = fbknee(&["evaluate", "--gait", "1", "--samples", "1024"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn outputs_that_are_not_regular_files_are_refused_before_any_work() {
    let dir = scratch("special_outputs");
    let target = dir.join("target.json");
    std::fs::write(&target, "keep").unwrap();
    let link = dir.join("link.json");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let fifo = dir.join("fifo.json");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let long = dir.join(format!("{}.json", "n".repeat(300)));
    for cmd in ["evaluate", "optimize"] {
        let o = fbknee(&[cmd, "--gait", "1", "--out", path_str(&link)]);
        assert_clean_error(&o, 2, &["--out", "symbolic link"]);
        let o = fbknee(&[cmd, "--gait", "1", "--out", path_str(&fifo)]);
        assert_clean_error(&o, 2, &["--out", "FIFO"]);
        let o = fbknee(&[cmd, "--gait", "1", "--out", "/dev/null"]);
        assert_clean_error(&o, 2, &["--out", "character device"]);
        let o = fbknee(&[cmd, "--gait", "1", "--out", path_str(&long)]);
        assert_clean_error(&o, 2, &["--out", "File name too long"]);
    }
    let o = fbknee(&["model", "--write", path_str(&link)]);
    assert_clean_error(&o, 2, &["--write", "symbolic link"]);
    let o = fbknee(&["fourbar", "--plot", path_str(&dir.join("fifo.json"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // nothing was replaced, and the longest name that fits still works
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
    let fits = dir.join(format!("{}.json", "f".repeat(250)));
    let o = fbknee(&["evaluate", "--gait", "1", "--out", path_str(&fits)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(fits.is_file());
}

/// Runs `fbknee` with `args`, killed after 60 s (a read without end fails the test rather
/// than hanging it).
fn fbknee_bounded(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fbknee"))
        .args(args)
        .env_remove("FBKNEE_INTERNAL_TEST_PANIC")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the fbknee binary runs");
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(60) {
            let _ = child.kill();
            panic!("fbknee {args:?} still running after 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn input_files_are_read_with_a_size_cap() {
    let dir = scratch("input_cap");
    let out = dir.join("o.json");
    let big = dir.join("big.json");
    std::fs::write(&big, vec![b' '; (16 << 20) + 1]).unwrap();
    for input in ["/dev/zero", path_str(&big)] {
        for args in [
            vec!["model", "--check", input],
            vec!["evaluate", "--gait", "1", "--model", input],
            vec!["evaluate", "--gait", "1", "--params", input],
            vec![
                "optimize",
                "--gait",
                "1",
                "--start",
                input,
                "--out",
                path_str(&out),
            ],
            vec!["dynamics", "--state", input],
            vec![
                "animate",
                "--result",
                input,
                "--out",
                path_str(&dir.join("a.svg")),
            ],
        ] {
            let o = fbknee_bounded(&args);
            assert_clean_error(&o, 2, &[input, "16 MiB"]);
        }
    }
    // a sweep folder's sweep.json (a copy: a symbolic link is refused before it is read)
    let sweep = dir.join("sweep");
    std::fs::create_dir_all(&sweep).unwrap();
    std::fs::copy(&big, sweep.join("sweep.json")).unwrap();
    let o = fbknee_bounded(&[
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "2km/h",
        "--quiet",
        "--resume",
        "--out",
        path_str(&sweep),
    ]);
    assert_clean_error(&o, 2, &["sweep.json", "16 MiB"]);
    assert!(!out.exists());
}

#[test]
fn sweep_speeds_are_checked_before_any_work() {
    let dir = scratch("sweep_speed_range");
    let out = dir.join("s");
    let o = fbknee(&[
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "2.2,1e300km/h",
        "--quiet",
        "--out",
        path_str(&out),
    ]);
    assert_clean_error(&o, 2, &["speeds_kmh[1]", "1e300"]);
    let rows = std::fs::read_to_string(out.join("results.jsonl")).unwrap_or_default();
    assert!(rows.trim().is_empty(), "work was done: {rows}");
    // below the least speed: that reason, not "listed twice"
    let o = fbknee(&[
        "sweep",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speeds",
        "1e-10:2e-10:1e-11km/h",
        "--quiet",
        "--out",
        path_str(&out),
    ]);
    assert_clean_error(&o, 2, &["speeds_kmh[0]", "least walking speed"]);
    assert!(!stderr(&o).contains("twice"), "{}", stderr(&o));
}

#[test]
fn messages_name_the_field_print_numbers_short_and_cut_long_values() {
    let dir = scratch("messages");
    let o = fbknee(&["model", "--print", "--format", "json"]);
    let json: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    // a JSON type error names its field path, as TOML's do
    let mut v = json.clone();
    v["shin"]["mass"] = serde_json::json!("heavy");
    let path = dir.join("type.json");
    write_json(&path, &v);
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["shin.mass"]);
    // a huge value is cut
    let mut v = json.clone();
    v["knee"]["kind"] = serde_json::json!("k".repeat(5000));
    let path = dir.join("long.json");
    write_json(&path, &v);
    let o = fbknee(&["model", "--check", path_str(&path)]);
    assert_clean_error(&o, 2, &["knee.kind", "characters)"]);
    assert!(stderr(&o).len() < 600, "{}", stderr(&o));
    // a byte-order mark is read alike in JSON and TOML
    let bom_json = dir.join("bom.json");
    std::fs::write(
        &bom_json,
        format!("\u{feff}{}", serde_json::to_string(&json).unwrap()),
    )
    .unwrap();
    let toml = stdout(&fbknee(&["model", "--print"]));
    let bom_toml = dir.join("bom.toml");
    std::fs::write(&bom_toml, format!("\u{feff}{toml}")).unwrap();
    for p in [&bom_json, &bom_toml] {
        let o = fbknee(&["model", "--check", path_str(p)]);
        assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
    }
    // tiny and huge numbers in exponent form
    let o = fbknee(&["fourbar", "--step-deg", "1e-300"]);
    assert_clean_error(&o, 2, &["--step-deg 1e-300"]);
    assert!(stderr(&o).len() < 200, "{}", stderr(&o));
    let o = fbknee(&["optimize", "--gait", "1", "--screening", "-1e300"]);
    assert_clean_error(&o, 2, &["--screening -1e300"]);
    assert!(stderr(&o).len() < 200, "{}", stderr(&o));
    // a JSON state file's type error names its field
    let state = dir.join("state.json");
    std::fs::write(
        &state,
        r#"{"phase": "single_support", "q": [0, 0, 0, 0, 0, "x"]}"#,
    )
    .unwrap();
    let o = fbknee(&["dynamics", "--state", path_str(&state)]);
    assert_clean_error(&o, 2, &["q[5]"]);
    // a chart or params entry that is not a number is named, its value cut
    let e = dir.join("e.json");
    let o = fbknee(&["optimize", "--local", "--gait", "1", "--out", path_str(&e)]);
    assert!(o.status.success(), "{}", stderr(&o));
    for key in ["result.chart", "params"] {
        let mut v = read_json(&e);
        let entry = match key {
            "params" => &mut v["params"][3],
            _ => &mut v["result"]["chart"][3],
        };
        *entry = serde_json::json!("k".repeat(1000));
        let bad = dir.join(format!("bad-{key}.json"));
        write_json(&bad, &v);
        let o = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&bad)]);
        assert_clean_error(&o, 2, &[&format!("`{key}[3]`"), "characters)"]);
        assert!(stderr(&o).len() < 400, "{}", stderr(&o));
    }
}

#[test]
fn parameters_out_of_reach_are_bad_input_for_evaluate_as_for_optimize() {
    let dir = scratch("reach_exit_codes");
    let bad = out_of_reach_params(&dir);
    let o = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&bad)]);
    assert_clean_error(&o, 2, &["cannot be assembled"]);
    let out = dir.join("o.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--start",
        path_str(&bad),
        "--out",
        path_str(&out),
    ]);
    assert_clean_error(&o, 2, &["could not start"]);
    // a file that cannot be read is bad input for both
    let missing = dir.join("missing.json");
    let o = fbknee(&["evaluate", "--gait", "1", "--params", path_str(&missing)]);
    assert_clean_error(&o, 2, &["missing.json"]);
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--start",
        path_str(&missing),
        "--out",
        path_str(&out),
    ]);
    assert_clean_error(&o, 2, &["missing.json"]);
}

// ---- the search as the default of `optimize` (issue 19) --------------------------------

/// The f64 at `v` (a JSON number).
fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("a number: {v}"))
}

#[test]
fn optimize_searches_by_default_and_reports_its_basins() {
    let dir = scratch("optimize_search");
    let out = dir.join("s.json");
    let o = fbknee(&["optimize", "--gait", "1", "--out", path_str(&out)]);
    assert!(o.status.success(), "{}\n{}", stdout(&o), stderr(&o));
    let text = stdout(&o);
    for want in [
        "(search start ",
        "search:",
        "distinct optima; the best reached by",
        "basins (best ",
        "knee sides of theta1(T)/theta2(T)",
        "T_DS [s]",
        "reached",
        "tightest constraints",
    ] {
        assert!(text.contains(want), "{want} in {text}");
    }
    let v = read_json(&out);
    let s = &v["search"];
    let c = &s["certificate"];
    let starts = s["starts"].as_array().expect("starts");
    let basins = s["basins"].as_array().expect("basins");
    assert_eq!(c["starts_run"].as_u64().unwrap() as usize, starts.len());
    assert_eq!(
        c["distinct_optima"].as_u64().unwrap() as usize,
        basins.len()
    );
    assert!(!basins.is_empty());
    // the best basin is the result, and the file's parameters are its
    let best = &basins[0];
    if best["refined_criterion"].is_null() {
        assert_eq!(num(&best["criterion"]), num(&v["result"]["criterion"]));
        assert_eq!(best["params"], v["params"]);
        assert_eq!(best["chart"], v["result"]["chart"]);
    } else {
        // refined between the samples: the result is the refined optimum
        assert_eq!(
            num(&best["refined_criterion"]),
            num(&v["result"]["criterion"])
        );
        assert_eq!(
            num(&v["result"]["refinement"]["criterion_before"]),
            num(&best["criterion"])
        );
        assert_eq!(v["result"]["record"]["physics"]["physical"], true);
    }
    assert_eq!(best["best_start"], s["best_start"]);
    for b in basins {
        for key in [
            "feasible",
            "max_violation",
            "status",
            "step_length",
            "reached",
        ] {
            assert!(!b[key].is_null(), "{key} in {b}");
        }
        assert_eq!(b["branches"].as_array().unwrap().len(), 2);
        assert!(b["t_ds"].is_null(), "gait 1 has no T_DS");
    }
    assert_eq!(
        text.contains("WARNING: the best optimum was reached by one start only"),
        c["best_reached_once"] == true
    );
    assert_eq!(starts[0]["origin"], "builtin");
    assert_eq!(starts[0]["origin_text"], "built-in");
    assert!(starts.iter().all(|st| st["outcome"].is_string()));
    assert_eq!(s["interrupted"], false);
    // the search never ends above its start 0 (both at the samples only) ...
    let start0 = num(&starts[0]["criterion"]);
    assert!(num(&best["criterion"]) <= start0);
    // ... which is `--local --no-refine`'s run, bit for bit
    let local = dir.join("l.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--local",
        "--no-refine",
        "--out",
        path_str(&local),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains("basins"), "{}", stdout(&o));
    let l = read_json(&local);
    assert!(l.get("search").is_none());
    assert_eq!(num(&l["result"]["criterion"]).to_bits(), start0.to_bits());
    assert_eq!(
        num(&l["result"]["record"]["max_violation"]).to_bits(),
        num(&starts[0]["max_violation"]).to_bits()
    );
    assert_eq!(l["result"]["iterations"], starts[0]["iterations"]);
    // the written result as a pool (after --start, the first entry): its chart is a start
    let quick = quick_result(&dir, "q.json");
    let pooled = dir.join("p.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--max-iterations",
        "3",
        "--start",
        path_str(&quick),
        "--pool",
        path_str(&out),
        "--out",
        path_str(&pooled),
    ]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    let p = read_json(&pooled);
    let entries = p["search"]["pool"]["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 2);
    assert_eq!(entries[0]["source"], path_str(&quick));
    assert_eq!(entries[1]["source"], path_str(&out));
    assert!(entries.iter().all(|e| e["kind"] == "chart"));
    let from_pool: Vec<&serde_json::Value> = p["search"]["starts"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|st| st["pool_source"] == path_str(&out))
        .collect();
    assert_eq!(from_pool.len(), 1, "{}", p["search"]["starts"]);
    assert_eq!(from_pool[0]["origin"]["pool_chart"], 1);
    // nothing finished ends above its basin, and the result is the leading basin's
    // (refined between the samples where the search refined it)
    let basins = p["search"]["basins"].as_array().unwrap();
    if from_pool[0]["outcome"] == "finished" && from_pool[0]["feasible"] == true {
        let b = &basins[from_pool[0]["basin"].as_u64().unwrap() as usize];
        assert!(num(&b["criterion"]) <= num(&from_pool[0]["criterion"]));
    }
    let lead = &basins[0];
    let lead_cw = if lead["refined_criterion"].is_null() {
        num(&lead["criterion"])
    } else {
        num(&lead["refined_criterion"])
    };
    assert_eq!(num(&p["result"]["criterion"]), lead_cw);
}

#[test]
fn a_pool_of_another_knees_optimum_reaches_the_lower_basin_and_warns() {
    // issue 19's case: gait 1, open knee, 2.2 km/h: the search alone ends at 77.28; from
    // the revolute knee's optimum as a chart it reaches 67.37, from that one start only
    let dir = scratch("optimize_pool_other_knee");
    let rev = dir.join("rev.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--knee",
        "revolute",
        "--local",
        "--out",
        path_str(&rev),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("open.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--knee",
        "open",
        "--pool",
        path_str(&rev),
        // The siblings would reach the same basin (see the next test).
        "--no-siblings",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("pool chart 0")
            && text.contains("WARNING: the best optimum was reached by one start only"),
        "{text}"
    );
    let v = read_json(&out);
    let s = &v["search"];
    let best = s["best_start"].as_u64().unwrap() as usize;
    assert_eq!(s["starts"][best]["pool_source"], path_str(&rev));
    assert_eq!(s["certificate"]["best_reached_once"], true);
    let basins = s["basins"].as_array().unwrap();
    assert!(basins.len() >= 2);
    let (low, next) = (num(&basins[0]["criterion"]), num(&basins[1]["criterion"]));
    assert!(low < 0.9 * next, "{low} vs {next}");
    assert!((low - 67.37).abs() < 0.01, "{low}");
}

#[test]
fn the_default_search_reaches_the_lower_basin_from_the_other_knees_optima() {
    // The same case without a pool: the sibling starts (the other knee variants' optima)
    // take the open knee to 67.37; --no-siblings leaves it at 77.28.
    let dir = scratch("optimize_siblings");
    let out = dir.join("open.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--knee",
        "open",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("optimum of revolute"), "{}", stdout(&o));
    let v = read_json(&out);
    assert!((num(&v["result"]["criterion"]) - 67.37).abs() < 0.01);
    let starts = v["search"]["starts"].as_array().unwrap();
    let siblings: Vec<&str> = starts
        .iter()
        .filter_map(|s| s["origin_text"].as_str())
        .filter(|t| t.starts_with("optimum of "))
        .collect();
    assert!(siblings.len() >= 4, "{siblings:?}");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--knee",
        "open",
        "--no-siblings",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = read_json(&out);
    assert!(num(&v["result"]["criterion"]) > 77.0);
}

#[test]
fn optimize_pool_refusals_are_bad_input_and_misfits_warn() {
    let dir = scratch("optimize_pool_bad");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--pool",
        path_str(&dir.join("missing.json")),
    ]);
    assert_clean_error(&o, 2, &["--pool", "missing.json"]);
    let o = fbknee(&["optimize", "--gait", "1", "--local", "--pool", "x.json"]);
    assert_usage_error(&o, &["--pool", "--local"]);
    // a file of the other gait is left out with a warning, and the search runs
    let g2 = dir.join("g2.json");
    std::fs::write(&g2, r#"{"gait": 2, "params": [1, 2]}"#).unwrap();
    let out = dir.join("o.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--max-iterations",
        "1",
        "--pool",
        path_str(&dir),
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: --pool: left out") && stderr(&o).contains("for gait 2"),
        "{}",
        stderr(&o)
    );
    let v = read_json(&out);
    assert_eq!(v["search"]["pool"]["skipped"].as_array().unwrap().len(), 1);
}

// ---- codesign -----------------------------------------------------------------------

#[test]
fn codesign_quick_writes_a_winner_every_command_takes() {
    let dir = scratch("codesign-quick");
    let out = dir.join("cd");
    let o = fbknee(&[
        "codesign",
        "--gait",
        "1",
        "--quick",
        "--samples",
        "12",
        "--no-references",
        "--out",
        path_str(&out),
    ]);
    let text = stdout(&o);
    assert!(o.status.success(), "{}\n{text}", stderr(&o));
    for f in [
        "winner.toml",
        "codesign.json",
        "linkage.svg",
        "cost_vs_speed.svg",
        "transmission.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing:\n{text}");
    }
    assert!(text.contains("verdict:"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("codesign.json")).unwrap()).unwrap();
    let w = &report["motors"][report["best"].as_u64().unwrap() as usize];
    let c = w["criterion"].as_f64().unwrap();
    let start = w["start_criterion"].as_f64().unwrap();
    assert!(c <= start * (1.0 + 1e-9), "{c} above Table 1's {start}");
    assert!(w["feasible"].as_bool().unwrap());
    // The winner is a model file like any other: it checks, and optimises to its C_W.
    let winner = out.join("winner.toml");
    let o = fbknee(&["model", "--check", path_str(&winner)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let res = dir.join("reopt.json");
    let o = fbknee(&[
        "optimize",
        "--gait",
        "1",
        "--samples",
        "12",
        "--model",
        path_str(&winner),
        "--out",
        path_str(&res),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&res).unwrap()).unwrap();
    let again = r["result"]["criterion"].as_f64().unwrap();
    assert!(
        (again / c - 1.0).abs() < 5e-3,
        "optimize --model winner.toml: {again} against the co-design's {c}"
    );
}

#[test]
fn codesign_refuses_bad_input_before_any_work() {
    let dir = scratch("codesign-bad");
    // A revolute knee has no linkage.
    let o = fbknee(&[
        "codesign",
        "--knee",
        "revolute",
        "--out",
        path_str(&dir.join("a")),
    ]);
    assert_usage_error(&o, &["revolute"]);
    // One weight per speed.
    let o = fbknee(&[
        "codesign",
        "--speeds",
        "1.5,2.2km/h",
        "--weights",
        "1",
        "--out",
        path_str(&dir.join("b")),
    ]);
    assert_clean_error(&o, 2, &["--weights"]);
    assert!(!dir.join("b").exists());
    // An unknown motor place.
    let o = fbknee(&[
        "codesign",
        "--motor",
        "elbow",
        "--out",
        path_str(&dir.join("c")),
    ]);
    assert_usage_error(&o, &["elbow"]);
    // Design points beyond their bound (issue 28: 2^64-1 panicked, 1e12 aborted): refused
    // before any allocation or work.
    for n in ["18446744073709551615", "1000000000000", "10001"] {
        let out = dir.join(format!("dp{}", n.len()));
        let o = fbknee(&["codesign", "--design-points", n, "--out", path_str(&out)]);
        assert_clean_error(&o, 2, &["design_points", "at most 10000"]);
        assert!(!out.exists());
    }
    // Bounds that admit no linkage: a clear error naming them, no optimisation run.
    let o = fbknee(&["model", "--print"]);
    let model = dir.join("tight.toml");
    std::fs::write(
        &model,
        stdout(&o)
            + "\n[codesign]\na = [0.010, 0.011]\nb = [0.050, 0.060]\nc = [0.010, 0.011]\nd = [0.010, 0.011]\n",
    )
    .unwrap();
    let t0 = std::time::Instant::now();
    let o = fbknee(&[
        "codesign",
        "--model",
        path_str(&model),
        "--out",
        path_str(&dir.join("d")),
    ]);
    assert_clean_error(&o, 2, &["codesign bounds"]);
    assert!(t0.elapsed().as_secs_f64() < 60.0);
    assert!(!dir.join("d").join("winner.toml").exists());
    // Bounds upside down are refused by the model check.
    let bad = dir.join("upside.toml");
    std::fs::write(
        &bad,
        stdout(&fbknee(&["model", "--print"])) + "\n[codesign]\nb = [0.05, 0.02]\n",
    )
    .unwrap();
    let o = fbknee(&["model", "--check", path_str(&bad)]);
    assert_clean_error(&o, 2, &["codesign.b"]);
}
