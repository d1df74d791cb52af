//! MuJoCo's MJCF from the spanning tree ([`super::Tree`]): the planar root, the bodies
//! with the model's masses, CoMs and inertias, hinges with the model's joint stops, the
//! four-bar loops as `<equality><connect>`, the feet's soles as contact boxes from heel
//! to toe, the six motors of SPEC §5 at the model's motor place (a hinge, or a fixed
//! tendon when the joint variable is a sum of hinges), and, with a gait record, the
//! initial state as a keyframe and the reference trajectory and torques as a CSV beside
//! the XML. See `docs/EXPORT.md`.

use std::fmt::Write as _;
use std::path::Path;

use super::{beside, check_record, p3, Tree, Written, ROOT_JOINTS};
use crate::error::Result;
use crate::gait::GaitRecord;
use crate::model::{write_atomic, Model};

/// Half the width (3-D `y`) of a foot's contact box, as a fraction of the foot's length.
pub const SOLE_HALF_WIDTH: f64 = 0.25;
/// Half the thickness of a foot's contact box, as a fraction of the ankle height: its
/// bottom face is the sole (`H_p` below the ankle), so contact happens at the heel and toe
/// edges as in SPEC §6.
pub const SOLE_HALF_THICKNESS: f64 = 0.25;

/// The MJCF text of a model, with the record's initial state as a keyframe if given.
pub fn mjcf_string(model: &Model, record: Option<&GaitRecord>) -> Result<String> {
    let tree = Tree::new(model)?;
    if let Some(r) = record {
        check_record(&tree, r)?;
    }
    Ok(write_xml(&tree, record))
}

/// Writes the MJCF of a model to `path` (atomically) and, with a record, its trajectory
/// to `<stem>.trajectory.csv` beside it ([`trajectory_csv`]).
pub fn write_mjcf(path: &Path, model: &Model, record: Option<&GaitRecord>) -> Result<Written> {
    let tree = Tree::new(model)?;
    let mut written = Written {
        main: path.to_path_buf(),
        beside: Vec::new(),
    };
    if let Some(r) = record {
        check_record(&tree, r)?;
        let csv = trajectory_csv(&tree, r)?;
        let csv_path = beside(path, "trajectory.csv");
        write_atomic(&csv_path, csv.as_bytes())?;
        written.beside.push(csv_path);
    }
    write_atomic(path, write_xml(&tree, record).as_bytes())?;
    Ok(written)
}

/// The record's samples as CSV: `t`, `phase`, the joint positions (`qpos:<joint>`, root
/// first, [`Tree::qpos`]), the joint velocities (`qvel:<joint>`) and the six torques in
/// actuator (SPEC §5) order (`ctrl:<actuator>`), one row per sample. Impacts show as two
/// rows at the same time (the velocities before and after).
pub fn trajectory_csv(tree: &Tree, record: &GaitRecord) -> Result<String> {
    let names = tree.qpos_names();
    let mut out = String::from("t,phase");
    for n in &names {
        let _ = write!(out, ",qpos:{n}");
    }
    for n in &names {
        let _ = write!(out, ",qvel:{n}");
    }
    for a in &tree.actuators {
        let _ = write!(out, ",ctrl:{}", a.name);
    }
    out.push('\n');
    for s in &record.samples {
        let _ = write!(out, "{},{}", s.t, s.phase);
        for v in tree.qpos(&s.x)? {
            let _ = write!(out, ",{v}");
        }
        for v in velocity(tree, &s.xd)? {
            let _ = write!(out, ",{v}");
        }
        for v in s.torques {
            let _ = write!(out, ",{v}");
        }
        out.push('\n');
    }
    Ok(out)
}

/// Joint velocities of coordinate velocities `xd` (the root's `[ẋ_hip, ẏ_hip, q̇_trunk]`,
/// then the hinges' relative rates): [`Tree::qpos`] is linear in the angles and the hip.
fn velocity(tree: &Tree, xd: &[f64]) -> Result<Vec<f64>> {
    tree.qpos(xd)
}

/// `name="value"` with the value's shortest round-trip text.
fn attr(name: &str, v: f64) -> String {
    format!("{name}=\"{v}\"")
}

fn write_xml(tree: &Tree, record: Option<&GaitRecord>) -> String {
    let m = &tree.model;
    let f = &m.foot;
    let kind = m.knee.kind;
    let mut x = String::new();
    let _ = writeln!(x, "<mujoco model=\"fbknee_{}\">", kind.name());
    let _ = writeln!(
        x,
        "  <!-- Written by `fbknee export` from the model (docs/EXPORT.md). Frames: our \
         planar (x forward, y up) is MuJoCo's x-z plane, a point (x, y) is written (x, 0, y); \
         our counter-clockwise angles are rotations about -y (every hinge: axis 0 -1 0), so \
         a hinge's position is the relative angle q_child - q_parent of SPEC §1. Root: \
         root_x = x_hip, root_z = y_hip, root_q = q_trunk. Inertias: the planar moment \
         about y, the same about x, a tiny one about z (planar motion never feels them). \
         Knee: {} (motor {}). -->",
        kind.name(),
        if kind.is_four_bar() {
            m.knee.motor.name()
        } else {
            "flexion"
        }
    );
    let _ = writeln!(
        x,
        "  <compiler angle=\"radian\" inertiafromgeom=\"false\" autolimits=\"true\"/>"
    );
    let _ = writeln!(x, "  <option gravity=\"0 0 {}\"/>", -m.gravity);
    let _ = writeln!(x, "  <default>");
    let _ = writeln!(
        x,
        "    <joint type=\"hinge\" axis=\"0 -1 0\" damping=\"0\" armature=\"0\"/>"
    );
    let _ = writeln!(
        x,
        "    <geom contype=\"0\" conaffinity=\"0\" group=\"1\" rgba=\"0.5 0.6 0.8 1\"/>"
    );
    let _ = writeln!(x, "  </default>");
    let _ = writeln!(x, "  <worldbody>");
    let _ = writeln!(
        x,
        "    <geom name=\"floor\" type=\"plane\" size=\"0 0 1\" contype=\"1\" \
         conaffinity=\"1\" group=\"0\" {} rgba=\"0.8 0.8 0.8 1\"/>",
        friction(m.run.friction)
    );
    let radius = 0.05 * f.length;
    write_body(&mut x, tree, 0, 2, radius);
    let _ = writeln!(x, "  </worldbody>");
    if !tree.loops.is_empty() {
        let _ = writeln!(
            x,
            "  <!-- The four-bar loops: the d bar's free end (point `anchor` of body1) \
             meets the thigh point it joins (D crossed, C open), SPEC §3; MuJoCo finds \
             that point in body2 in the written posture, where the loop is closed. -->"
        );
        let _ = writeln!(x, "  <equality>");
        for l in &tree.loops {
            let _ = writeln!(
                x,
                "    <connect name=\"{}\" body1=\"{}\" body2=\"{}\" anchor=\"{}\"/>",
                l.name,
                tree.bodies[l.body1].name,
                tree.bodies[l.body2].name,
                p3(l.point1)
            );
        }
        let _ = writeln!(x, "  </equality>");
    }
    let tendons: Vec<_> = tree
        .actuators
        .iter()
        .filter(|a| !(a.terms.len() == 1 && a.terms[0].1.abs() == 1.0))
        .collect();
    if !tendons.is_empty() {
        let _ = writeln!(x, "  <tendon>");
        for a in &tendons {
            let _ = writeln!(x, "    <fixed name=\"{}_motor\">", a.name);
            for &(j, c) in &a.terms {
                let _ = writeln!(
                    x,
                    "      <joint joint=\"{}\" {}/>",
                    tree.joints[j].0,
                    attr("coef", c)
                );
            }
            let _ = writeln!(x, "    </fixed>");
        }
        let _ = writeln!(x, "  </tendon>");
    }
    let g = m.run.torque.gamma_max;
    let _ = writeln!(
        x,
        "  <!-- Motors in SPEC §5 order, ctrl = torque (N m) on the joint variable; \
         ctrlrange is the stall torque of SPEC §10 (its speed slope k_w = {} N m s/rad is \
         not a MuJoCo actuator property). -->",
        m.run.torque.k_w
    );
    let _ = writeln!(x, "  <actuator>");
    for a in &tree.actuators {
        let target = if a.terms.len() == 1 && a.terms[0].1.abs() == 1.0 {
            format!(
                "joint=\"{}\" {}",
                tree.joints[a.terms[0].0].0,
                attr("gear", a.terms[0].1)
            )
        } else {
            format!("tendon=\"{}_motor\" gear=\"1\"", a.name)
        };
        let _ = writeln!(
            x,
            "    <motor name=\"{}\" {target} ctrlrange=\"{} {g}\"/>",
            a.name, -g
        );
    }
    let _ = writeln!(x, "  </actuator>");
    if let Some(r) = record {
        if let Some(s) = r.samples.first() {
            let join = |v: Vec<f64>| {
                v.iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            // check_record ran: the sizes fit
            let (Ok(q), Ok(qd)) = (tree.qpos(&s.x), velocity(tree, &s.xd)) else {
                return x;
            };
            let _ = writeln!(
                x,
                "  <!-- The gait's initial state (gait {}, {} m/s, t = {} s); the whole \
                 reference trajectory and torques are in the .trajectory.csv beside this \
                 file. -->",
                r.gait, r.speed, s.t
            );
            let _ = writeln!(x, "  <keyframe>");
            let _ = writeln!(
                x,
                "    <key name=\"initial\" time=\"{}\" qpos=\"{}\" qvel=\"{}\" ctrl=\"{}\"/>",
                s.t,
                join(q),
                join(qd),
                join(s.torques.to_vec())
            );
            let _ = writeln!(x, "  </keyframe>");
        }
    }
    let _ = writeln!(x, "</mujoco>");
    x
}

fn friction(f: f64) -> String {
    format!("friction=\"{f} 0.005 0.0001\"")
}

fn write_body(x: &mut String, tree: &Tree, b: usize, depth: usize, radius: f64) {
    let body = &tree.bodies[b];
    let pad = " ".repeat(depth * 2);
    if body.parent.is_none() {
        let _ = writeln!(
            x,
            "{pad}<body name=\"{}\" pos=\"0 0 {}\">",
            body.name, tree.root_height
        );
        let _ = writeln!(
            x,
            "{pad}  <joint name=\"{}\" type=\"slide\" axis=\"1 0 0\"/>",
            ROOT_JOINTS[0]
        );
        let _ = writeln!(
            x,
            "{pad}  <joint name=\"{}\" type=\"slide\" axis=\"0 0 1\" {}/>",
            ROOT_JOINTS[1],
            attr("ref", tree.root_height)
        );
        let _ = writeln!(x, "{pad}  <joint name=\"{}\"/>", ROOT_JOINTS[2]);
    } else {
        let _ = writeln!(
            x,
            "{pad}<body name=\"{}\" pos=\"{}\" axisangle=\"0 -1 0 {}\">",
            body.name,
            p3(body.pos),
            body.rotation
        );
        if let Some(j) = &body.joint {
            let range = body
                .range
                .map(|(lo, hi)| format!(" range=\"{lo} {hi}\""))
                .unwrap_or_default();
            let _ = writeln!(
                x,
                "{pad}  <joint name=\"{j}\" {}{range}/>",
                attr("ref", body.rotation)
            );
        }
    }
    let [ix, iy, iz] = tree.principal_moments(b);
    let _ = writeln!(
        x,
        "{pad}  <inertial pos=\"{}\" {} diaginertia=\"{ix} {iy} {iz}\"/>",
        p3(body.com),
        attr("mass", body.mass)
    );
    if let Some((from, to)) = body.segment {
        let _ = writeln!(
            x,
            "{pad}  <geom type=\"capsule\" fromto=\"{} {}\" size=\"{}\"/>",
            p3(from),
            p3(to),
            if body.name.starts_with("bar") {
                radius / 4.0
            } else {
                radius
            }
        );
    }
    if body.name.starts_with("foot") {
        let f = &tree.model.foot;
        let hz = SOLE_HALF_THICKNESS * f.ankle_height;
        let centre = [0.5 * f.length - f.heel_to_ankle, -f.ankle_height + hz];
        let _ = writeln!(
            x,
            "{pad}  <geom name=\"{}_sole\" type=\"box\" pos=\"{}\" size=\"{} {} {hz}\" \
             contype=\"1\" conaffinity=\"0\" group=\"0\" {}/>",
            body.name,
            p3(centre),
            0.5 * f.length,
            SOLE_HALF_WIDTH * f.length,
            friction(tree.model.run.friction)
        );
    }
    for (name, p) in &body.sites {
        let _ = writeln!(
            x,
            "{pad}  <site name=\"{name}\" pos=\"{}\" size=\"{}\"/>",
            p3(*p),
            radius / 2.0
        );
    }
    for c in (0..tree.bodies.len()).filter(|&c| tree.bodies[c].parent == Some(b)) {
        write_body(x, tree, c, depth + 1, radius);
    }
    let _ = writeln!(x, "{pad}</body>");
}
