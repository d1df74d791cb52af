//! End-to-end tests of `fbknee simulate`: a result written by `fbknee evaluate --out` (the
//! gait-1 optimum of the suite's fixture) simulated for a step with its exact feed-forward
//! and zero gains, the JSON written atomically; bad input is exit code 2 with a clean
//! message, before any work.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fbknee(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fbknee"))
        .args(args)
        .output()
        .expect("the fbknee binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("fbknee-simulate-cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// The gait-1 crossed-knee optimum at 2.2 km/h of the suite's fixture, as a result file.
fn result_file(dir: &Path) -> PathBuf {
    let fixture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/optima_fc96b3f.json"
    );
    let all: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture).unwrap()).unwrap();
    let row = all
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["gait"] == 1 && r["knee"] == "crossed")
        .unwrap();
    let params = dir.join("params.json");
    std::fs::write(&params, row["params"].to_string()).unwrap();
    let out = dir.join("g1.json");
    let o = fbknee(&[
        "evaluate",
        "--gait",
        "1",
        "--knee",
        "crossed",
        "--speed",
        "2.2km/h",
        "--params",
        params.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn one_open_loop_step_follows_the_optimum_and_writes_json() {
    let dir = scratch("open_loop");
    let result = result_file(&dir);
    let json = dir.join("sim.json");
    let o = fbknee(&[
        "simulate",
        "--result",
        result.to_str().unwrap(),
        "--steps",
        "1",
        "--kp",
        "0",
        "--kd",
        "0",
        "--no-motor-limits",
        "--out",
        json.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        text.contains("steps walked:") && text.contains("1 of 1"),
        "{text}"
    );
    assert!(text.contains("fall:") && text.contains("none"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["steps_walked"], 1);
    assert!(v["fall"].is_null());
    assert!(v["tracking_max"].as_f64().unwrap() < 3e-6);
    let t = v["trajectory"]["t"].as_array().unwrap();
    assert!(t.len() > 50);
}

#[test]
fn bad_input_exits_2_before_any_work() {
    let dir = scratch("bad");
    let result = result_file(&dir);
    let r = result.to_str().unwrap();
    for (args, mention) in [
        (vec!["--kp", "nan"], "kp"),
        (vec!["--kd", "-1"], "kd"),
        (vec!["--dt", "0"], "dt"),
        // a step that never ends a simulated second (t + dt == t), issue 28
        (vec!["--dt", "1e-300", "--steps", "1"], "at least 1e-6"),
        (vec!["--dt", "1e-20", "--steps", "1"], "dt"),
        (vec!["--integrator", "euler"], "euler"),
        (vec!["--steps", "0"], "steps"),
        (vec!["--out", dir.to_str().unwrap()], "folder"),
    ] {
        let mut a = vec!["simulate", "--result", r];
        a.extend(args.iter().copied());
        let o = fbknee(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains(mention), "{a:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let o = fbknee(&[
        "simulate",
        "--result",
        dir.join("missing.json").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    // A record whose velocities are shorter than its states (issue 28: a panic before):
    // refused on reading, naming the field.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    let xd = v["record"]["samples"][3]["xd"].as_array_mut().unwrap();
    xd.truncate(2);
    let short = dir.join("short.json");
    std::fs::write(&short, v.to_string()).unwrap();
    let xml = dir.join("x.xml");
    for cmd in [
        vec!["simulate", "--result"],
        vec!["export", "--format", "mjcf", "--result"],
    ] {
        let mut a = cmd.clone();
        a.push(short.to_str().unwrap());
        if cmd[0] == "export" {
            a.extend(["--out", xml.to_str().unwrap()]);
        }
        let o = fbknee(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains("samples[3].xd"), "{a:?}: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("internal error"),
            "{err}"
        );
    }
    // A file that is not a result.
    let params = dir.join("params.json");
    let o = fbknee(&["simulate", "--result", params.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
