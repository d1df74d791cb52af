//! The standing property suite of issue #22 (a proptest suite: `cargo fuzz` needs a nightly
//! toolchain and libFuzzer, which CI does not have). Inputs are mutations of the checked-in
//! seed corpus `tests/corpus/` (model files in both formats, a parameter file, a state
//! file) and random command lines over the CLI's flags; the invariants:
//!
//! - nothing panics (in-process: no unwinding; the binary: no "internal error");
//! - a model that loads is one that every evaluation takes (the gait is built at its
//!   speed), and a successful evaluation's `C_W` is finite;
//! - every refusal is typed (a core `Error`, or exit code 2 with one `error:` line naming
//!   the input), and the binary's exit code is 0, 1 or 2.
//!
//! CI runs the default case counts (seconds in a debug build); `scripts/fuzz` runs
//! many more (`PROPTEST_CASES`), and failures found are kept by proptest in
//! `tests/props.proptest-regressions` to be checked in.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use fbknee_core::gait::{kmh_to_mps, Gait, GaitKind};
use fbknee_core::model::Format;
use fbknee_core::Model;
use proptest::prelude::*;

/// Cases per property: `PROPTEST_CASES` (scripts/fuzz) or the suite's default, sized for
/// CI (the whole suite in seconds, a debug build).
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Counts a property's executions and, at the last of `total`, reports them on the
/// process's stderr directly (not through `eprintln!`, which the test harness captures), so
/// that every run's output says how many cases each property ran.
fn tally(name: &str, counter: &std::sync::atomic::AtomicUsize, total: u32) {
    let k = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    if k == total as usize {
        use std::io::Write;
        let _ = writeln!(std::io::stderr(), "props: {name}: {total} cases ran");
    }
}

/// The seed corpus: (file name, text).
fn corpus() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut files: Vec<(String, String)> = std::fs::read_dir(&dir)
        .expect("tests/corpus")
        .map(|e| {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    files.sort();
    files
}

fn corpus_of(prefix: &str) -> Vec<(String, String)> {
    corpus()
        .into_iter()
        .filter(|(n, _)| n.starts_with(prefix))
        .collect()
}

/// Values that break things: extremes, non-numbers, wrong types, huge integers.
fn nasty_value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("1e300".to_string()),
        Just("-1e300".to_string()),
        Just("1e-300".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("\"x\"".to_string()),
        Just("true".to_string()),
        Just("[]".to_string()),
        Just("18446744073709551616".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-1".to_string()),
        Just("1028".to_string()),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        any::<i64>().prop_map(|i| i.to_string()),
        (0.0f64..2.0).prop_map(|x| format!("{x}")),
    ]
}

/// Byte ranges of the numeric literals of `text`.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let inside_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !inside_word {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b"eE.+-".contains(&b[i])) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// One edit of a text.
#[derive(Debug, Clone)]
enum Edit {
    /// Replace the k-th number (mod their count) by a value.
    Number(usize, String),
    /// Drop the k-th line.
    DropLine(usize),
    /// Repeat the k-th line.
    RepeatLine(usize),
    /// Cut the text after k bytes (mod its length).
    Truncate(usize),
    /// Put a byte-order mark in front.
    Bom,
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        6 => (any::<usize>(), nasty_value()).prop_map(|(k, v)| Edit::Number(k, v)),
        1 => any::<usize>().prop_map(Edit::DropLine),
        1 => any::<usize>().prop_map(Edit::RepeatLine),
        1 => any::<usize>().prop_map(Edit::Truncate),
        1 => Just(Edit::Bom),
    ]
}

fn apply(text: &str, e: &Edit) -> String {
    let lines: Vec<&str> = text.lines().collect();
    match e {
        Edit::Number(k, v) => {
            let nums = numbers(text);
            if nums.is_empty() {
                return text.to_string();
            }
            let (s, t) = nums[k % nums.len()];
            format!("{}{v}{}", &text[..s], &text[t..])
        }
        Edit::DropLine(k) if !lines.is_empty() => {
            let k = k % lines.len();
            let mut l = lines.clone();
            l.remove(k);
            l.join("\n")
        }
        Edit::RepeatLine(k) if !lines.is_empty() => {
            let k = k % lines.len();
            let mut l = lines.clone();
            l.insert(k, lines[k]);
            l.join("\n")
        }
        Edit::Truncate(k) if !text.is_empty() => {
            let mut k = k % text.len();
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            text[..k].to_string()
        }
        Edit::Bom => format!("\u{feff}{text}"),
        _ => text.to_string(),
    }
}

/// A corpus file of `prefix` with 1 to 3 edits.
fn mutated(prefix: &'static str) -> impl Strategy<Value = (String, String)> {
    let files = corpus_of(prefix);
    assert!(!files.is_empty(), "no corpus file {prefix}*");
    (0..files.len(), prop::collection::vec(edit(), 1..4)).prop_map(move |(i, edits)| {
        let (name, text) = &files[i];
        let text = edits.iter().fold(text.clone(), |t, e| apply(&t, e));
        (name.clone(), text)
    })
}

fn format_of(name: &str) -> Format {
    if name.ends_with(".json") {
        Format::Json
    } else {
        Format::Toml
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(128)))]

    /// A model text either loads into a model every gait takes, or is refused with a typed
    /// error; nothing panics.
    #[test]
    fn model_files_load_into_usable_models_or_are_refused((name, text) in mutated("model-")) {
        static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        tally("model_files_load_into_usable_models_or_are_refused", &RUNS, cases(128));
        let loaded = std::panic::catch_unwind(|| Model::from_str_format(&text, format_of(&name)));
        let loaded = loaded.map_err(|_| TestCaseError::fail(format!("panic on {text:?}")))?;
        if let Ok(m) = loaded {
            prop_assert!(m.validate().is_ok());
            fbknee_core::dynamics::biped::Biped::new(&m)
                .map_err(|e| TestCaseError::fail(format!("validated but Biped::new: {e}")))?;
            for kind in [GaitKind::One, GaitKind::Two] {
                Gait::new(&m, kind, kmh_to_mps(m.run.speed_kmh))
                    .map_err(|e| TestCaseError::fail(format!("validated but Gait::new: {e}")))?;
            }
        }
    }
}

// ---- the binary -------------------------------------------------------------------------

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("fbknee-props")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[String]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fbknee"))
        .args(args)
        .env_remove("FBKNEE_INTERNAL_TEST_PANIC")
        .output()
        .expect("the fbknee binary runs")
}

/// The binary's invariants for one run: exit code 0, 1 or 2; no panic; a failure is one
/// `error:` line and `caused by:` lines; a success prints no NaN.
fn check_run(args: &[String], o: &Output) -> Result<(), TestCaseError> {
    let err = String::from_utf8_lossy(&o.stderr);
    let out = String::from_utf8_lossy(&o.stdout);
    let code = o.status.code();
    prop_assert!(
        matches!(code, Some(0..=2)),
        "exit {code:?} for {args:?}: {err}"
    );
    prop_assert!(
        !err.contains("internal error") && !err.contains("panicked"),
        "{args:?}: {err}"
    );
    if code != Some(0) {
        // clap's usage errors are several lines; ours are one `error:` line plus causes.
        prop_assert!(err.starts_with("error"), "{args:?}: {err}");
    } else {
        prop_assert!(!out.contains("NaN"), "{args:?} printed NaN:\n{out}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(24)))]

    /// Mutated parameter files for `evaluate --params` and model files for `model --check`.
    #[test]
    fn mutated_files_never_break_the_binary(
        (pname, ptext) in mutated("params-"),
        (mname, mtext) in mutated("model-"),
        (sname, stext) in mutated("state-"),
    ) {
        static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        tally("mutated_files_never_break_the_binary", &RUNS, cases(24));
        let dir = scratch("files");
        let p = dir.join(&pname);
        let m = dir.join(&mname);
        let s = dir.join(&sname);
        std::fs::write(&p, &ptext).unwrap();
        std::fs::write(&m, &mtext).unwrap();
        std::fs::write(&s, &stext).unwrap();
        let path = |p: &Path| p.to_string_lossy().into_owned();
        for args in [
            vec!["model".into(), "--check".into(), path(&m)],
            vec!["evaluate".into(), "--gait".into(), "1".into(), "--params".into(), path(&p)],
            vec!["dynamics".into(), "--state".into(), path(&s), "--model".into(), path(&m)],
        ] {
            let o = run(&args);
            check_run(&args, &o)?;
            if o.status.code() == Some(2) {
                let err = String::from_utf8_lossy(&o.stderr);
                // a refusal of a file names it (clap's usage errors name the flag)
                prop_assert!(
                    err.contains(&pname) || err.contains(&mname) || err.contains(&sname)
                        || err.contains("--"),
                    "{args:?}: {err}"
                );
            }
        }
    }

    /// Random command lines of the cheap commands over their flags and nasty values.
    #[test]
    fn random_command_lines_never_break_the_binary(
        cmd in prop::sample::select(vec!["model", "fourbar", "evaluate", "dynamics"]),
        flags in prop::collection::vec(
            (
                prop::sample::select(vec![
                    "--knee", "--step-deg", "--speed", "--samples", "--worst", "--gait",
                    "--format", "--range", "--motor", "--print", "--check", "--paper",
                ]),
                prop_oneof![
                    nasty_value(),
                    Just("crossed".to_string()),
                    Just("1".to_string()),
                    Just("2.2km/h".to_string()),
                    Just("1e300km/h".to_string()),
                    Just("json".to_string()),
                    Just("usable".to_string()),
                ],
            ),
            0..4,
        ),
    ) {
        static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        tally("random_command_lines_never_break_the_binary", &RUNS, cases(24));
        let mut args = vec![cmd.to_string()];
        if cmd == "evaluate" {
            args.extend(["--gait".to_string(), "1".to_string()]);
        }
        for (f, v) in flags {
            args.push(f.to_string());
            if !matches!(f, "--print" | "--paper") {
                args.push(v);
            }
        }
        let o = run(&args);
        check_run(&args, &o)?;
    }
}
