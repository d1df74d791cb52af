//! URDF of the spanning tree ([`super::Tree`]). URDF describes trees only: the four-bar
//! knees' loop closures cannot be written in it, so they are listed in a comment block in
//! the file and in `<stem>.loops.json` beside it, as (link, point, link, point) pairs in
//! the links' frames; a loop-aware loader (Pinocchio's `RigidConstraintModel`, Drake's
//! distance or ball constraints) closes them. The planar root is two massless links and
//! three joints (`root_x`, `root_z` prismatic, `root_q` revolute) from a massless `base`.
//! See `docs/EXPORT.md`.

use std::fmt::Write as _;
use std::path::Path;

use super::{beside, p3, Tree, Written, ROOT_JOINTS};
use crate::error::Result;
use crate::model::{write_atomic, Model};

/// The URDF text of a model and its loop-closure JSON.
pub fn urdf_strings(model: &Model) -> Result<(String, String)> {
    let tree = Tree::new(model)?;
    Ok((write_urdf_text(&tree), loops_json(&tree)))
}

/// Writes the URDF of a model to `path` and its loop closures to `<stem>.loops.json`
/// beside it (both atomically; the JSON is written even when it lists no loop).
pub fn write_urdf(path: &Path, model: &Model) -> Result<Written> {
    let tree = Tree::new(model)?;
    let json_path = beside(path, "loops.json");
    write_atomic(&json_path, loops_json(&tree).as_bytes())?;
    write_atomic(path, write_urdf_text(&tree).as_bytes())?;
    Ok(Written {
        main: path.to_path_buf(),
        beside: vec![json_path],
    })
}

/// The loop closures as JSON: `{"frames": ..., "loops": [{"name", "link1", "point1",
/// "link2", "point2"}]}`, points as 3-D `[x, 0, y]` in the links' frames.
pub fn loops_json(tree: &Tree) -> String {
    let loops: Vec<serde_json::Value> = tree
        .loops
        .iter()
        .map(|l| {
            serde_json::json!({
                "name": l.name,
                "link1": tree.bodies[l.body1].name,
                "point1": [l.point1[0], 0.0, l.point1[1]],
                "link2": tree.bodies[l.body2].name,
                "point2": [l.point2[0], 0.0, l.point2[1]],
            })
        })
        .collect();
    let v = serde_json::json!({
        "frames": "x forward, z up; our planar (x, y) is (x, 0, y); hinges about -y",
        "kind": "point coincidence (a revolute joint about y in the plane: 2 planar rows)",
        "loops": loops,
    });
    serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
}

/// The range (rad) written for joints the model does not limit (the bars' relative angles):
/// URDF's `continuous` joints are two position coordinates (cos, sin) in Pinocchio, so they
/// are revolute joints with a range no motion of the knee reaches.
pub const UNLIMITED_ANGLE: f64 = 2.0 * std::f64::consts::TAU;

fn write_urdf_text(tree: &Tree) -> String {
    let m = &tree.model;
    let t = &m.run.torque;
    // a motor's speed where the SPEC §10 template leaves no torque
    let velocity = if t.k_w > 0.0 {
        t.gamma_max / t.k_w
    } else {
        f64::MAX
    };
    let mut x = String::new();
    let _ = writeln!(x, "<?xml version=\"1.0\"?>");
    let _ = writeln!(x, "<robot name=\"fbknee_{}\">", m.knee.kind.name());
    let _ = writeln!(
        x,
        "  <!-- Written by fbknee export (format urdf, docs/EXPORT.md). Frames: our planar \
         (x forward, y up) is the x-z plane, a point (x, y) is (x, 0, y); hinges turn about \
         -y, so their angles are SPEC's relative angles. Inertias: the planar moment about \
         y, the same about x, a tiny one about z. At zero joint positions every link is \
         upright: a joint's position is the relative angle q_child - q_parent (root_x = x_hip, \
         root_z = y_hip, root_q = q_trunk; the loops are open there). -->"
    );
    if !tree.loops.is_empty() {
        let _ = writeln!(
            x,
            "  <!-- LOOP CLOSURES (URDF cannot hold closed loops; also in the .loops.json \
             beside this file): each pair of points, in its link's frame, must coincide."
        );
        for l in &tree.loops {
            let _ = writeln!(
                x,
                "       {}: link {} point ({}) == link {} point ({})",
                l.name,
                tree.bodies[l.body1].name,
                p3(l.point1),
                tree.bodies[l.body2].name,
                p3(l.point2)
            );
        }
        let _ = writeln!(x, "  -->");
    }
    let _ = writeln!(x, "  <link name=\"base\"/>");
    let _ = writeln!(x, "  <link name=\"root_slide_x\"/>");
    let _ = writeln!(x, "  <link name=\"root_slide_z\"/>");
    let big = 1e3 * tree.root_height.max(1.0);
    let _ = writeln!(
        x,
        "  <joint name=\"{}\" type=\"prismatic\"><parent link=\"base\"/><child \
         link=\"root_slide_x\"/><axis xyz=\"1 0 0\"/><limit lower=\"{}\" upper=\"{big}\" \
         effort=\"0\" velocity=\"{big}\"/></joint>",
        ROOT_JOINTS[0], -big
    );
    let _ = writeln!(
        x,
        "  <joint name=\"{}\" type=\"prismatic\"><parent link=\"root_slide_x\"/><child \
         link=\"root_slide_z\"/><axis xyz=\"0 0 1\"/><limit lower=\"{}\" upper=\"{big}\" \
         effort=\"0\" velocity=\"{big}\"/></joint>",
        ROOT_JOINTS[1], -big
    );
    let _ = writeln!(
        x,
        "  <joint name=\"{}\" type=\"revolute\"><parent link=\"root_slide_z\"/><child \
         link=\"{}\"/><axis xyz=\"0 -1 0\"/><limit lower=\"{}\" upper=\"{big}\" \
         effort=\"0\" velocity=\"{big}\"/></joint>",
        ROOT_JOINTS[2], tree.bodies[0].name, -big
    );
    for (b, body) in tree.bodies.iter().enumerate() {
        let [ix, iy, iz] = tree.principal_moments(b);
        let _ = writeln!(x, "  <link name=\"{}\">", body.name);
        let _ = writeln!(
            x,
            "    <inertial><origin xyz=\"{}\"/><mass value=\"{}\"/><inertia ixx=\"{ix}\" \
             ixy=\"0\" ixz=\"0\" iyy=\"{iy}\" iyz=\"0\" izz=\"{iz}\"/></inertial>",
            p3(body.com),
            body.mass
        );
        let _ = writeln!(x, "  </link>");
        let Some(parent) = body.parent else { continue };
        let parent_name = &tree.bodies[parent].name;
        // no rotation: at zero joint angles every link is upright, so a joint's angle is
        // SPEC's relative angle q_child - q_parent (URDF needs no assembled posture)
        let origin = format!("<origin xyz=\"{}\"/>", p3(body.pos));
        match &body.joint {
            None => {
                let _ = writeln!(
                    x,
                    "  <joint name=\"{}_weld\" type=\"fixed\"><parent link=\"{parent_name}\"/>\
                     <child link=\"{}\"/>{origin}</joint>",
                    body.name, body.name
                );
            }
            Some(j) => {
                let (kind, limit) = match body.range {
                    Some((lo, hi)) => (
                        "revolute",
                        format!(
                            "<limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{velocity}\"/>",
                            lo,
                            hi,
                            t.gamma_max
                        ),
                    ),
                    // a bar's relative angle: unlimited in the model; a revolute joint
                    // with a range no motion reaches keeps nq = nv in loaders
                    None => (
                        "revolute",
                        format!(
                            "<limit lower=\"{}\" upper=\"{}\" effort=\"0\" velocity=\"{big}\"/>",
                            -UNLIMITED_ANGLE, UNLIMITED_ANGLE
                        ),
                    ),
                };
                let _ = writeln!(
                    x,
                    "  <joint name=\"{j}\" type=\"{kind}\"><parent link=\"{parent_name}\"/>\
                     <child link=\"{}\"/>{origin}<axis xyz=\"0 -1 0\"/>{limit}</joint>",
                    body.name
                );
            }
        }
    }
    let _ = writeln!(x, "</robot>");
    x
}
