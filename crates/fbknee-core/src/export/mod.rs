//! Export of the biped to other simulators and rigid-body libraries (report layer, `f64`):
//! MuJoCo's MJCF ([`mjcf`]) and URDF ([`urdf`]), both written from one spanning tree
//! ([`Tree`]) derived from a validated [`Model`]; `docs/EXPORT.md` says what is exact and
//! what is approximated.
//!
//! **Frames.** Our plane is `(x forward, y up)` with angles counter-clockwise from the upward
//! vertical (SPEC §1). The exported files use the usual 3-D convention of MuJoCo and most
//! walking-robot URDFs: `x` forward, `z` up, the sagittal plane `x-z`. A planar point
//! `(x, y)` is written `(x, 0, y)`; our counter-clockwise rotation (about our `z`, out of
//! the page) is a rotation about the 3-D axis `-y`, so every hinge has `axis = 0 -1 0` and
//! its positive angle is ours.
//!
//! **The tree** runs as the kernel's ([`crate::dynamics::Biped`]): the trunk is the root
//! (planar root: slide `x` = `x_hip`, slide `z` = `y_hip`, hinge = `q_trunk`, its frame's
//! origin at the hip), the thighs hang from the hip; a four-bar knee hangs the `b` bar from
//! the thigh point it joins (C crossed, D open), the shin from B and the `d` bar from A; the
//! loop is closed by the `d` bar's free end meeting the thigh ([`LoopClosure`]); a revolute
//! knee hangs the shin from K_t directly. The feet hang from the ankles. Every body frame
//! is parallel to the body's own axes (`u`, `v` of SPEC §1), so body-fixed offsets are the
//! model's numbers as SPEC §2–§3 state them.
//!
//! The files are written in a reference posture: every body upright (absolute angle 0)
//! except the four-bar's bars, at their angles for the flexion 0 on the model's branch, the
//! hip at the height of flat feet on the ground. Each hinge's `ref` is its angle in that
//! posture, so a joint's position is exactly the relative angle `q_child - q_parent`
//! ([`Tree::qpos`]), and a loop closure's second point, which MuJoCo computes in that
//! posture, is where the loop closes.

pub mod mjcf;
pub mod urdf;

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;

use crate::dynamics::{Biped, TORQUE_NAMES};
use crate::error::{Error, Result};
use crate::gait::GaitRecord;
use crate::kinematics::knee::Knee;
use crate::model::Model;

/// Ratio of the out-of-plane principal moment about a body's own axis (3-D `z`) to its
/// planar moment. A planar model has one moment per body (about the 3-D `y` axis); the
/// files need three that satisfy the triangle inequality. We write `(I, I, I * ratio)`:
/// the tiny third one is valid because the first equals the planar one. Motion in the plane
/// never feels the other two.
pub const MINOR_INERTIA_RATIO: f64 = 1e-6;

/// Radius (m) whose `m r²` gives a point mass (the revolute knee's optional mass) the
/// positive moments the files need; `m r²` is below `1e-8 m` kg m².
pub const POINT_MASS_RADIUS: f64 = 1e-4;

/// One body of the spanning tree.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeBody {
    /// Name: the kernel's body name (`trunk`, `thigh1`, `bar_b1`, `shin1`, `foot1`, `bar_d1`,
    /// `knee_mass1`, ...).
    pub name: String,
    /// Parent body (index in [`Tree::bodies`]); `None` for the root (the trunk).
    pub parent: Option<usize>,
    /// Origin of the body frame in the parent frame, planar `(x, y)` (m).
    pub pos: [f64; 2],
    /// Rotation relative to the parent in the reference posture (rad, counter-clockwise).
    pub rotation: f64,
    /// The hinge joining it to its parent (`None`: the root, or a body welded to its
    /// parent).
    pub joint: Option<String>,
    /// Range of the hinge (rad, of its joint value) where the model has a joint stop on it.
    pub range: Option<(f64, f64)>,
    /// The coordinate (SPEC §4) holding the body's absolute angle; `None` for a welded body.
    pub angle: Option<usize>,
    /// Mass (kg).
    pub mass: f64,
    /// Moment of inertia about the CoM, normal to the plane (kg m²).
    pub inertia: f64,
    /// CoM in the body frame (m).
    pub com: [f64; 2],
    /// Named points in the body frame (the kernel's point names: `hip`, `K_t1`, `A1`,
    /// `ankle1`, `heel1`, ...).
    pub sites: Vec<(String, [f64; 2])>,
    /// A segment to draw, from and to (body frame), drawing only.
    pub segment: Option<([f64; 2], [f64; 2])>,
}

/// A loop closure the tree cuts: `point1` of `body1` coincides with `point2` of `body2`
/// (body frames, m). For a four-bar knee: the `d` bar's free end and the thigh point it
/// joins (D crossed, C open), SPEC §3.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopClosure {
    /// Name (`loop1`, `loop2`).
    pub name: String,
    /// First body (index in [`Tree::bodies`]), the `d` bar.
    pub body1: usize,
    /// Its point.
    pub point1: [f64; 2],
    /// Second body, the thigh.
    pub body2: usize,
    /// Its point.
    pub point2: [f64; 2],
}

/// An actuator: SPEC §5's torque `name` acting on its joint variable, written as a linear
/// combination of the tree's hinges (`sum coef_j * qpos_j`).
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// SPEC §5's name (`ankle1`, `ankle2`, `knee1`, `hip1`, `hip2`, `knee2`).
    pub name: &'static str,
    /// Pairs (hinge index in [`Tree::joints`], coefficient), non-zero coefficients only.
    pub terms: Vec<(usize, f64)>,
}

/// The biped as a spanning tree with its loop closures and actuators, derived from a
/// validated model; both writers read it.
#[derive(Debug, Clone)]
pub struct Tree {
    /// The model.
    pub model: Model,
    /// Bodies, parents before children, in depth-first order (the order of the files).
    pub bodies: Vec<TreeBody>,
    /// The hinges below the root, in file order: `(name, body index)`.
    pub joints: Vec<(String, usize)>,
    /// Loop closures (two for four-bar knees, none for revolute ones).
    pub loops: Vec<LoopClosure>,
    /// The six actuators, in SPEC §5 order.
    pub actuators: Vec<Actuator>,
    /// Hip height of the reference posture (flat feet on the ground), m.
    pub root_height: f64,
    /// The reference posture as a state (SPEC §4 coordinates).
    pub reference: Vec<f64>,
    biped: Biped,
}

/// Names of the root's three joints, in file order: `x_hip`, `y_hip`, `q_trunk`.
pub const ROOT_JOINTS: [&str; 3] = ["root_x", "root_z", "root_q"];

impl Tree {
    /// The tree of a model (validated here: an invalid model, or a four-bar that cannot be
    /// assembled at flexion 0, is the model's typed error).
    pub fn new(model: &Model) -> Result<Tree> {
        let biped = Biped::new(model)?;
        let layout = *biped.layout();
        let (f, sh, th, tr) = (&model.foot, &model.shin, &model.thigh, &model.trunk);
        let k = &model.knee;
        let lim = &model.run.limits;
        let rad = f64::to_radians;
        let mut x = vec![0.0; biped.n()];
        let bars = match biped.knee() {
            Knee::FourBar(fb) => {
                let pose = fb.pose(0.0)?;
                Some((pose.phi_b, pose.phi_d, fb.kind.sign()))
            }
            Knee::Revolute => None,
        };
        let mut bodies = vec![TreeBody {
            name: "trunk".into(),
            parent: None,
            pos: [0.0, 0.0],
            rotation: 0.0,
            joint: None,
            range: None,
            angle: Some(layout.trunk),
            mass: tr.mass,
            inertia: tr.inertia,
            com: [0.0, tr.com],
            sites: vec![
                ("hip".into(), [0.0, 0.0]),
                ("trunk_top".into(), [0.0, tr.length]),
            ],
            segment: Some(([0.0, 0.0], [0.0, tr.length])),
        }];
        let mut loops = Vec::new();
        for (leg, lc) in layout.legs.iter().enumerate() {
            // the d bar (A on the shin, its angle's coordinate, X_d on the thigh), written
            // after the foot in the shin's children
            let mut d_bar: Option<([f64; 2], f64, usize, [f64; 2])> = None;
            let s = leg + 1;
            let thigh = bodies.len();
            let mut thigh_sites = vec![(format!("K_t{s}"), [0.0, -th.length])];
            if bars.is_some() {
                thigh_sites.push((format!("C{s}"), [-0.5 * k.c, -th.length]));
                thigh_sites.push((format!("D{s}"), [0.5 * k.c, -th.length]));
            }
            bodies.push(TreeBody {
                name: format!("thigh{s}"),
                parent: Some(0),
                pos: [0.0, 0.0],
                rotation: 0.0,
                joint: Some(format!("hip{s}")),
                range: Some((rad(lim.hip_min_deg), rad(lim.hip_max_deg))),
                angle: Some(lc.thigh),
                mass: th.mass,
                inertia: th.inertia,
                com: [0.0, -th.com],
                sites: thigh_sites,
                segment: Some(([0.0, 0.0], [0.0, -th.length])),
            });
            let shin_top: [f64; 2];
            if let (Some((phi_b, phi_d, sc)), Some([ib, id])) = (bars, lc.bars) {
                x[ib] = phi_b;
                x[id] = phi_d;
                // the b bar from X_b (C crossed, D open) to B
                let x_b = [-sc * 0.5 * k.c, -th.length];
                let x_d = [sc * 0.5 * k.c, -th.length];
                bodies.push(TreeBody {
                    name: format!("bar_b{s}"),
                    parent: Some(thigh),
                    pos: x_b,
                    rotation: phi_b,
                    joint: Some(format!("thigh_bar_b{s}")),
                    range: None,
                    angle: Some(ib),
                    mass: k.mass_b,
                    inertia: k.mass_b * k.b * k.b / 12.0,
                    com: [0.0, -0.5 * k.b],
                    sites: vec![],
                    segment: Some(([0.0, 0.0], [0.0, -k.b])),
                });
                // the shin from B (its frame's origin), A and K_s behind it
                bodies.push(TreeBody {
                    name: format!("shin{s}"),
                    parent: Some(bodies.len() - 1),
                    pos: [0.0, -k.b],
                    rotation: -phi_b,
                    joint: Some(format!("bar_b_shin{s}")),
                    range: None,
                    angle: Some(lc.shin),
                    mass: sh.mass,
                    inertia: sh.inertia,
                    com: [-0.5 * k.a, -sh.com],
                    sites: vec![
                        (format!("K_s{s}"), [-0.5 * k.a, 0.0]),
                        (format!("A{s}"), [-k.a, 0.0]),
                        (format!("B{s}"), [0.0, 0.0]),
                    ],
                    segment: Some(([-0.5 * k.a, 0.0], [-0.5 * k.a, -sh.length])),
                });
                shin_top = [-0.5 * k.a, 0.0];
                d_bar = Some(([-k.a, 0.0], phi_d, id, x_d));
            } else {
                if k.revolute_point_mass > 0.0 {
                    let m = k.revolute_point_mass;
                    bodies.push(TreeBody {
                        name: format!("knee_mass{s}"),
                        parent: Some(thigh),
                        pos: [0.0, -th.length],
                        rotation: 0.0,
                        joint: None,
                        range: None,
                        angle: None,
                        mass: m,
                        inertia: 0.0,
                        com: [0.0, 0.0],
                        sites: vec![],
                        segment: None,
                    });
                }
                bodies.push(TreeBody {
                    name: format!("shin{s}"),
                    parent: Some(thigh),
                    pos: [0.0, -th.length],
                    rotation: 0.0,
                    joint: Some(format!("knee{s}")),
                    // the hinge is q_shin - q_thigh = -theta
                    range: Some((-rad(lim.knee_max_deg), -rad(lim.knee_min_deg))),
                    angle: Some(lc.shin),
                    mass: sh.mass,
                    inertia: sh.inertia,
                    com: [0.0, -sh.com],
                    sites: vec![(format!("K_s{s}"), [0.0, 0.0])],
                    segment: Some(([0.0, 0.0], [0.0, -sh.length])),
                });
                shin_top = [0.0, 0.0];
            }
            let shin = bodies.len() - 1;
            let ankle = [shin_top[0], shin_top[1] - sh.length];
            bodies[shin].sites.push((format!("ankle{s}"), ankle));
            let toe_x = f.length - f.heel_to_ankle;
            bodies.push(TreeBody {
                name: format!("foot{s}"),
                parent: Some(shin),
                pos: ankle,
                rotation: 0.0,
                joint: Some(format!("ankle{s}")),
                range: Some((-rad(lim.ankle_deg), rad(lim.ankle_deg))),
                angle: Some(lc.foot),
                mass: f.mass,
                inertia: f.inertia,
                com: [f.com_forward, -f.com_below],
                sites: vec![
                    (format!("heel{s}"), [-f.heel_to_ankle, -f.ankle_height]),
                    (format!("toe{s}"), [toe_x, -f.ankle_height]),
                    (format!("sole{s}"), [0.0, -f.ankle_height]),
                ],
                segment: None,
            });
            if let Some((a_point, phi_d, id, x_d)) = d_bar {
                let bar = bodies.len();
                bodies.push(TreeBody {
                    name: format!("bar_d{s}"),
                    parent: Some(shin),
                    pos: a_point,
                    rotation: phi_d,
                    joint: Some(format!("shin_bar_d{s}")),
                    range: None,
                    angle: Some(id),
                    mass: k.mass_d,
                    inertia: k.mass_d * k.d * k.d / 12.0,
                    com: [0.0, 0.5 * k.d],
                    sites: vec![(format!("bar_d{s}_end"), [0.0, k.d])],
                    segment: Some(([0.0, 0.0], [0.0, k.d])),
                });
                loops.push(LoopClosure {
                    name: format!("loop{s}"),
                    body1: bar,
                    point1: [0.0, k.d],
                    body2: thigh,
                    point2: x_d,
                });
            }
        }
        // the reference posture's hip height: flat soles on the ground
        let sole = biped
            .points(&x)
            .into_iter()
            .find(|(n, _)| n == "sole1")
            .map(|(_, p)| p.y)
            .ok_or_else(|| Error::Singular {
                what: "the biped has no sole point".into(),
            })?;
        let root_height = -sole;
        x[layout.hip_y] = root_height;
        let joints: Vec<(String, usize)> = bodies
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.joint.clone().map(|j| (j, i)))
            .collect();
        let mut tree = Tree {
            model: model.clone(),
            bodies,
            joints,
            loops,
            actuators: Vec::new(),
            root_height,
            reference: x,
            biped,
        };
        tree.actuators = tree.actuators_from_biped();
        Ok(tree)
    }

    /// The kernel's biped of the model.
    pub fn biped(&self) -> &Biped {
        &self.biped
    }

    /// Whether body `b` lies in the subtree of body `root` (itself included).
    fn in_subtree(&self, mut b: usize, root: usize) -> bool {
        loop {
            if b == root {
                return true;
            }
            match self.bodies[b].parent {
                Some(p) => b = p,
                None => return false,
            }
        }
    }

    /// SPEC §5's joint variables over the hinges: a body's absolute angle is the sum of the
    /// hinges from the root to it, so hinge `j`'s coefficient in joint variable `i` is the
    /// sum of `D_Gamma[k, i]` over the bodies `k` below it.
    fn actuators_from_biped(&self) -> Vec<Actuator> {
        let mut d = DMatrix::<f64>::zeros(self.biped.n(), 6);
        self.biped.actuation_into(&mut d);
        TORQUE_NAMES
            .iter()
            .enumerate()
            .map(|(i, &name)| {
                let terms = self
                    .joints
                    .iter()
                    .enumerate()
                    .filter_map(|(j, &(_, body))| {
                        let coef: f64 = (0..self.bodies.len())
                            .filter(|&b| self.in_subtree(b, body))
                            .filter_map(|b| self.bodies[b].angle)
                            .map(|k| d[(k, i)])
                            .sum();
                        (coef != 0.0).then_some((j, coef))
                    })
                    .collect();
                Actuator { name, terms }
            })
            .collect()
    }

    /// The absolute angle of body `b` at `x` (a welded body: its parent's).
    fn absolute_angle(&self, b: usize, x: &[f64]) -> f64 {
        let mut b = b;
        loop {
            if let Some(k) = self.bodies[b].angle {
                return x[k];
            }
            match self.bodies[b].parent {
                Some(p) => b = p,
                None => return 0.0,
            }
        }
    }

    /// The files' joint positions of a state `x` (SPEC §4): `[x_hip, y_hip, q_trunk]` for
    /// the root, then each hinge's relative angle `q_child - q_parent` in [`Tree::joints`]
    /// order. The same linear map turns velocities into joint velocities.
    pub fn qpos(&self, x: &[f64]) -> Result<Vec<f64>> {
        self.biped.check_state("x", x)?;
        let l = self.biped.layout();
        let mut out = vec![x[l.hip_x], x[l.hip_y], x[l.trunk]];
        for &(_, b) in &self.joints {
            let parent = self.bodies[b].parent.unwrap_or(0);
            out.push(self.absolute_angle(b, x) - self.absolute_angle(parent, x));
        }
        Ok(out)
    }

    /// Names of the files' joints in [`Tree::qpos`] order (root first).
    pub fn qpos_names(&self) -> Vec<String> {
        ROOT_JOINTS
            .iter()
            .map(|s| s.to_string())
            .chain(self.joints.iter().map(|(n, _)| n.clone()))
            .collect()
    }

    /// Total mass of the tree's bodies (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// The three principal moments written for body `b` (about 3-D `x`, `y`, `z`):
    /// `(I, I, I * MINOR_INERTIA_RATIO)`, or a point mass's `m r²` each.
    pub fn principal_moments(&self, b: usize) -> [f64; 3] {
        let body = &self.bodies[b];
        if body.inertia > 0.0 {
            [
                body.inertia,
                body.inertia,
                body.inertia * MINOR_INERTIA_RATIO,
            ]
        } else {
            let i = body.mass * POINT_MASS_RADIUS * POINT_MASS_RADIUS;
            [i, i, i]
        }
    }
}

/// The files an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// The main file (the XML or the URDF).
    pub main: PathBuf,
    /// The files beside it (trajectory CSV, loop-closure JSON).
    pub beside: Vec<PathBuf>,
}

/// The path beside `path` with its extension replaced by `suffix` (`biped.xml` ->
/// `biped.trajectory.csv`).
pub fn beside(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "biped".into());
    path.with_file_name(format!("{stem}.{suffix}"))
}

/// Checks a gait record against the tree's model: its states must be the model's size.
pub(crate) fn check_record(tree: &Tree, record: &GaitRecord) -> Result<()> {
    record
        .check_against(&tree.biped)
        .map_err(|message| Error::BadFile {
            path: "result".into(),
            message,
        })
}

/// A planar point `(x, y)` as 3-D text `x 0 y`.
pub(crate) fn p3(p: [f64; 2]) -> String {
    format!("{} 0 {}", p[0], p[1])
}
