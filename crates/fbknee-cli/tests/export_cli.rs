//! `fbknee export` end to end, as a subprocess (the pattern of `tests/cli.rs`): MJCF and
//! URDF are written for every knee, are well-formed XML with the bodies, joints, loops and
//! motors the model has, `--result` adds the keyframe and the trajectory CSV (one row per
//! sample of the result), and bad input (an unknown format, a result of another model
//! with `--model`, an unwritable path) is a clean error with exit code 2 and no file
//! written. The XML is checked textually (this crate has no XML parser; the root package's
//! `tests/export.rs` parses it with roxmltree and checks the numbers).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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
        .join("fbknee-export-cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Runs `fbknee export --format <format> --out <out>` with `extra` flags.
fn export(format: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["export", "--format", format, "--out", path_str(out)];
    args.extend_from_slice(extra);
    fbknee(&args)
}

/// The names in a folder, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Asserts a failure with exit code 2: nothing on stdout, `error:` first on stderr, every
/// string of `mentions` on stderr, no panic.
fn assert_input_error(o: &Output, mentions: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit code; stderr:\n{err}");
    assert!(
        !err.contains("panicked"),
        "a panic reached the user:\n{err}"
    );
    assert!(err.starts_with("error: "), "stderr:\n{err}");
    for m in mentions {
        assert!(err.contains(m), "the error does not mention {m:?}:\n{err}");
    }
    assert!(o.stdout.is_empty(), "stdout on failure: {}", stdout(o));
}

/// One element of the XML: its name and attributes (in order).
#[derive(Debug)]
struct Element {
    name: String,
    attrs: Vec<(String, String)>,
}

impl Element {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// A minimal well-formedness check of the XML the exporter writes (elements, attributes in
/// double quotes, comments; no text content, CDATA or entities other than the five
/// predefined): every tag is closed in order, one root element, attribute names unique per
/// element. Returns the elements in document order with their depth, and the root's name.
fn parse_xml(text: &str) -> (Vec<(usize, Element)>, String) {
    let mut out = Vec::new();
    let mut stack: Vec<String> = Vec::new();
    let mut roots = Vec::new();
    let mut rest = text;
    while let Some(open) = rest.find('<') {
        let before = &rest[..open];
        assert!(
            before.trim().is_empty(),
            "text outside tags: {:?}",
            before.trim()
        );
        rest = &rest[open..];
        if let Some(body) = rest.strip_prefix("<!--") {
            let end = body.find("-->").expect("an unclosed comment");
            assert!(!body[..end].contains("--"), "'--' inside a comment");
            rest = &body[end + 3..];
            continue;
        }
        if let Some(body) = rest.strip_prefix("<?") {
            let end = body.find("?>").expect("an unclosed declaration");
            rest = &body[end + 2..];
            continue;
        }
        let end = rest.find('>').expect("an unclosed tag");
        let tag = &rest[1..end];
        rest = &rest[end + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            let name = name.trim();
            assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
            continue;
        }
        let (tag, self_closing) = match tag.strip_suffix('/') {
            Some(t) => (t, true),
            None => (tag, false),
        };
        let name_end = tag.find(char::is_whitespace).unwrap_or(tag.len());
        let name = tag[..name_end].to_string();
        assert!(
            !name.is_empty()
                && name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'),
            "element name {name:?}"
        );
        let mut attrs = Vec::new();
        let mut a = tag[name_end..].trim_start();
        while !a.is_empty() {
            let eq = a
                .find('=')
                .unwrap_or_else(|| panic!("attribute without '=': {a:?}"));
            let key = a[..eq].trim().to_string();
            let v = a[eq + 1..]
                .strip_prefix('"')
                .unwrap_or_else(|| panic!("unquoted value of {key} in <{name}>"));
            let close = v.find('"').expect("an unclosed attribute value");
            let value = &v[..close];
            assert!(!value.contains('<'), "'<' in the value of {key}");
            let mut amp = value;
            while let Some(i) = amp.find('&') {
                let entity = &amp[i..];
                assert!(
                    ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                        .iter()
                        .any(|e| entity.starts_with(e)),
                    "a bare '&' in the value of {key}"
                );
                amp = &amp[i + 1..];
            }
            assert!(
                attrs.iter().all(|(k, _): &(String, String)| *k != key),
                "attribute {key} twice in <{name}>"
            );
            attrs.push((key, value.to_string()));
            a = v[close + 1..].trim_start();
        }
        if stack.is_empty() {
            roots.push(name.clone());
        }
        out.push((
            stack.len(),
            Element {
                name: name.clone(),
                attrs,
            },
        ));
        if !self_closing {
            stack.push(name);
        }
    }
    assert!(rest.trim().is_empty(), "text after the root: {rest:?}");
    assert!(stack.is_empty(), "unclosed elements: {stack:?}");
    assert_eq!(roots.len(), 1, "root elements: {roots:?}");
    (out, roots.remove(0))
}

/// The elements named `name`.
fn named<'a>(elements: &'a [(usize, Element)], name: &str) -> Vec<&'a Element> {
    elements
        .iter()
        .filter(|(_, e)| e.name == name)
        .map(|(_, e)| e)
        .collect()
}

/// A model file of knee `knee` (the built-in model otherwise), written by `fbknee model`.
fn model_file(dir: &Path, knee: &str) -> PathBuf {
    let path = dir.join(format!("{knee}.toml"));
    let o = fbknee(&["model", "--write", path_str(&path), "--knee", knee]);
    assert!(o.status.success(), "{}", stderr(&o));
    path
}

/// The joints of the MJCF of a knee, in file order.
fn mjcf_joints(knee: &str) -> Vec<String> {
    let mut v: Vec<String> = ["root_x", "root_z", "root_q"].map(String::from).to_vec();
    for s in ["1", "2"] {
        v.push(format!("hip{s}"));
        if knee == "revolute" {
            v.push(format!("knee{s}"));
            v.push(format!("ankle{s}"));
        } else {
            v.push(format!("thigh_bar_b{s}"));
            v.push(format!("bar_b_shin{s}"));
            v.push(format!("ankle{s}"));
            v.push(format!("shin_bar_d{s}"));
        }
    }
    v
}

#[test]
fn mjcf_and_urdf_are_written_for_every_knee() {
    let dir = scratch("every_knee");
    for knee in ["crossed", "open", "revolute"] {
        let model = model_file(&dir, knee);
        let xml = dir.join(format!("{knee}.xml"));
        let o = export("mjcf", &xml, &["--model", path_str(&model)]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(stdout(&o), format!("{} written\n", xml.display()));
        let (elements, root) = parse_xml(&std::fs::read_to_string(&xml).unwrap());
        assert_eq!(root, "mujoco");
        let joints: Vec<String> = named(&elements, "joint")
            .iter()
            .filter(|e| e.attr("name").is_some())
            .map(|e| e.attr("name").unwrap().to_string())
            .collect();
        let mut want = mjcf_joints(knee);
        // file order is depth first: the shin's children (foot, then the d bar) after it
        if knee != "revolute" {
            want.sort();
            let mut got = joints.clone();
            got.sort();
            assert_eq!(got, want, "{knee}");
        } else {
            assert_eq!(joints, want, "{knee}");
        }
        let bodies = named(&elements, "body");
        let n_bodies = if knee == "revolute" { 7 } else { 11 };
        assert_eq!(bodies.len(), n_bodies, "{knee}");
        for b in &bodies {
            assert!(b.attr("name").is_some(), "a body without a name");
        }
        assert_eq!(
            named(&elements, "inertial").len(),
            n_bodies,
            "{knee}: one <inertial> per body"
        );
        let connects = named(&elements, "connect");
        assert_eq!(connects.len(), if knee == "revolute" { 0 } else { 2 });
        for c in &connects {
            assert!(c.attr("body1").unwrap().starts_with("bar_d"));
            assert!(c.attr("body2").unwrap().starts_with("thigh"));
        }
        let motors: Vec<&str> = named(&elements, "motor")
            .iter()
            .map(|e| e.attr("name").unwrap())
            .collect();
        assert_eq!(
            motors,
            ["ankle1", "ankle2", "knee1", "hip1", "hip2", "knee2"],
            "SPEC §5's order"
        );
        for m in named(&elements, "motor") {
            assert_eq!(m.attr("ctrlrange"), Some("-150 150"));
        }
        let soles = named(&elements, "geom")
            .into_iter()
            .filter(|g| g.attr("name").is_some_and(|n| n.ends_with("_sole")))
            .count();
        assert_eq!(soles, 2);
        assert!(
            named(&elements, "key").is_empty(),
            "no keyframe without --result"
        );

        let urdf = dir.join(format!("{knee}.urdf"));
        let o = export("urdf", &urdf, &["--model", path_str(&model)]);
        assert!(o.status.success(), "{}", stderr(&o));
        let loops_path = dir.join(format!("{knee}.loops.json"));
        assert_eq!(
            stdout(&o),
            format!(
                "{} written\n{} written\n",
                urdf.display(),
                loops_path.display()
            )
        );
        let (elements, root) = parse_xml(&std::fs::read_to_string(&urdf).unwrap());
        assert_eq!(root, "robot");
        // the bodies, plus the fixed base and the planar root's two slide links
        assert_eq!(
            elements
                .iter()
                .filter(|(d, e)| *d == 1 && e.name == "link")
                .count(),
            n_bodies + 3
        );
        let urdf_joints: Vec<&Element> = elements
            .iter()
            .filter(|(d, e)| *d == 1 && e.name == "joint")
            .map(|(_, e)| e)
            .collect();
        assert_eq!(urdf_joints.len(), n_bodies + 2, "{knee}: a tree's joints");
        let loops: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&loops_path).unwrap()).unwrap();
        let loops = loops["loops"].as_array().expect("a loops array");
        assert_eq!(loops.len(), if knee == "revolute" { 0 } else { 2 });
        for l in loops {
            for key in ["name", "link1", "point1", "link2", "point2"] {
                assert!(l.get(key).is_some(), "{key} missing from {l}");
            }
        }
    }
    // Without --model: the built-in (crossed) model, the same file as its model file's.
    let xml = dir.join("default.xml");
    let o = export("mjcf", &xml, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&xml).unwrap(),
        std::fs::read(dir.join("crossed.xml")).unwrap()
    );
}

/// The numbers of one CSV row.
fn row(line: &str) -> Vec<String> {
    line.split(',').map(str::to_string).collect()
}

#[test]
fn result_gives_the_keyframe_and_the_trajectory_csv() {
    let dir = scratch("with_result");
    for (gait, knee) in [("1", "crossed"), ("2", "revolute")] {
        let result = dir.join(format!("g{gait}{knee}.json"));
        let o = fbknee(&[
            "evaluate",
            "--gait",
            gait,
            "--knee",
            knee,
            "--out",
            path_str(&result),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let file: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
        let samples = file["record"]["samples"].as_array().unwrap();
        let xml = dir.join(format!("g{gait}{knee}.xml"));
        let csv = dir.join(format!("g{gait}{knee}.trajectory.csv"));
        let o = fbknee(&[
            "export",
            "--format",
            "mjcf",
            "--result",
            path_str(&result),
            "--out",
            path_str(&xml),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            stdout(&o),
            format!("{} written\n{} written\n", xml.display(), csv.display())
        );
        let (elements, _) = parse_xml(&std::fs::read_to_string(&xml).unwrap());
        let keys = named(&elements, "key");
        assert_eq!(keys.len(), 1);
        let key = keys[0];
        assert_eq!(key.attr("name"), Some("initial"));
        let words = |k: &str| -> Vec<String> {
            key.attr(k)
                .unwrap()
                .split_whitespace()
                .map(str::to_string)
                .collect()
        };
        let joints = mjcf_joints(knee);
        let nq = joints.len();

        let text = std::fs::read_to_string(&csv).unwrap();
        let mut lines = text.lines();
        let header = row(lines.next().unwrap());
        let mut want = vec!["t".to_string(), "phase".to_string()];
        want.extend(joints.iter().map(|j| format!("qpos:{j}")));
        want.extend(joints.iter().map(|j| format!("qvel:{j}")));
        want.extend(
            ["ankle1", "ankle2", "knee1", "hip1", "hip2", "knee2"].map(|a| format!("ctrl:{a}")),
        );
        assert_eq!(header, want, "gait {gait} {knee}");
        let rows: Vec<Vec<String>> = lines.map(row).collect();
        assert_eq!(rows.len(), samples.len(), "one row per sample");
        for (r, s) in rows.iter().zip(samples) {
            assert_eq!(r.len(), header.len());
            assert_eq!(r[0].parse::<f64>().unwrap(), s["t"].as_f64().unwrap());
            assert_eq!(r[1], s["phase"].as_str().unwrap());
            for v in &r[2..] {
                assert!(v.parse::<f64>().unwrap().is_finite(), "{v}");
            }
            let torques: Vec<f64> = s["torques"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let ctrl: Vec<f64> = r[2 + 2 * nq..].iter().map(|v| v.parse().unwrap()).collect();
            assert_eq!(ctrl, torques, "ctrl is the result's torques");
            // root_z is y_hip, root_x is x_hip
            let hip = s["hip"].as_array().unwrap();
            assert_eq!(r[2].parse::<f64>().unwrap(), hip[0].as_f64().unwrap());
            assert_eq!(r[3].parse::<f64>().unwrap(), hip[1].as_f64().unwrap());
        }
        // the keyframe is the first row
        let first = &rows[0];
        assert_eq!(key.attr("time").unwrap().parse::<f64>().unwrap(), 0.0);
        assert_eq!(words("qpos"), first[2..2 + nq].to_vec());
        assert_eq!(words("qvel"), first[2 + nq..2 + 2 * nq].to_vec());
        assert_eq!(words("ctrl"), first[2 + 2 * nq..].to_vec());
        // gait 2 starts in double support, gait 1 has none
        let phases: Vec<&str> = rows.iter().map(|r| r[1].as_str()).collect();
        assert_eq!(phases.contains(&"ds"), gait == "2");
        assert_eq!(phases.last(), Some(&"ss"));
    }
}

#[test]
fn bad_input_is_exit_code_2_and_writes_nothing() {
    let dir = scratch("bad_input");
    let revolute = model_file(&dir, "revolute");
    let result = dir.join("g1.json");
    let o = fbknee(&["evaluate", "--gait", "1", "--out", path_str(&result)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let inputs = listing(&dir);
    let out = dir.join("biped.xml");

    // an unknown format: clap's usage error names the possible values
    let o = export("sdf", &out, &[]);
    assert_input_error(&o, &["sdf", "mjcf", "urdf"]);
    // a missing --out or --format
    assert_input_error(&fbknee(&["export", "--format", "mjcf"]), &["--out"]);
    assert_input_error(&fbknee(&["export", "--out", path_str(&out)]), &["--format"]);
    // a result of the crossed model with the revolute model
    let o = export(
        "mjcf",
        &out,
        &[
            "--result",
            path_str(&result),
            "--model",
            path_str(&revolute),
        ],
    );
    assert_input_error(
        &o,
        &["--model", "revolute.toml", "not the model of the result"],
    );
    // a result file that is not there, or not a result
    let o = export(
        "mjcf",
        &out,
        &["--result", path_str(&dir.join("none.json"))],
    );
    assert_input_error(&o, &["none.json"]);
    let o = export("mjcf", &out, &["--result", path_str(&revolute)]);
    assert_input_error(&o, &["revolute.toml"]);
    // URDF holds no trajectory
    let o = export(
        "urdf",
        &dir.join("biped.urdf"),
        &["--result", path_str(&result)],
    );
    assert_input_error(&o, &["--result", "URDF"]);
    // unwritable places: a folder that does not exist, a parent that is a file, a folder
    // as --out
    let missing = dir.join("no_such_folder").join("biped.xml");
    for format in ["mjcf", "urdf"] {
        let o = export(format, &missing, &[]);
        assert_input_error(&o, &["--out", "does not exist"]);
    }
    let under_file = result.join("biped.xml");
    let o = export("mjcf", &under_file, &[]);
    assert_input_error(&o, &["--out", "not a folder"]);
    let o = export("mjcf", &dir, &[]);
    assert_input_error(&o, &["--out", "folder"]);
    assert_eq!(listing(&dir), inputs, "a failed export wrote a file");

    // the file beside --out cannot be written (a folder of that name): refused before
    // either file is written
    let blocked = dir.join("biped.trajectory.csv");
    std::fs::create_dir(&blocked).unwrap();
    let o = export("mjcf", &out, &["--result", path_str(&result)]);
    assert_input_error(&o, &["biped.trajectory.csv"]);
    assert!(
        !out.exists(),
        "the XML was written although the CSV cannot be"
    );
    std::fs::remove_dir(&blocked).unwrap();
    let blocked = dir.join("biped.loops.json");
    std::fs::create_dir(&blocked).unwrap();
    let o = export("urdf", &dir.join("biped.urdf"), &[]);
    assert_input_error(&o, &["biped.loops.json"]);
    std::fs::remove_dir(&blocked).unwrap();
    assert_eq!(listing(&dir), inputs, "a failed export wrote a file");
}

#[test]
fn the_xml_check_refuses_malformed_text() {
    let good = "<a x=\"1\"><!-- c --><b y=\"2 3\"/></a>\n";
    let (elements, root) = parse_xml(good);
    assert_eq!(root, "a");
    assert_eq!(elements.len(), 2);
    assert_eq!(elements[1].0, 1);
    assert_eq!(elements[1].1.attr("y"), Some("2 3"));
    for bad in [
        "<a><b></a>",
        "<a></a><a/>",
        "<a x=1/>",
        "<a x=\"1\" x=\"2\"/>",
        "<a>text</a>",
        "<a x=\"&\"/>",
        "<a><!-- -- --></a>",
        "<a>",
    ] {
        let caught = std::panic::catch_unwind(|| parse_xml(bad));
        assert!(caught.is_err(), "accepted {bad:?}");
    }
}
