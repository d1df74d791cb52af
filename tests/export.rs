//! MJCF and URDF export (`fbknee_core::export`) checked against the kernel: the files parse,
//! every body's mass, CoM and planar inertia is the model's, the sites sit where the
//! kernel's points are at assembled states (forward kinematics read from the XML alone),
//! the loop closures coincide as MuJoCo would compute them, the motors act on SPEC §5's
//! joint variables, the URDF tree has the right links and axes, and bad input is a typed
//! error.

use std::collections::HashMap;

use fbknee_core::dynamics::Biped;
use fbknee_core::export::{mjcf, urdf, Tree};
use fbknee_core::gait::{initial::initial_guess, kmh_to_mps, Gait, GaitKind};
use fbknee_core::{Error, KneeKind, Model, MotorPlace};

/// Every knee kind, the four-bar's motor places, and a mass-matched revolute knee.
fn models() -> Vec<Model> {
    let mut out = Vec::new();
    for kind in KneeKind::ALL {
        out.push(Model::with_knee(kind));
    }
    for motor in MotorPlace::ALL {
        for kind in [KneeKind::Crossed, KneeKind::Open] {
            let mut m = Model::with_knee(kind);
            m.knee.motor = motor;
            out.push(m);
        }
    }
    let mut m = Model::with_knee(KneeKind::Revolute);
    m.knee.revolute_point_mass = 0.6;
    out.push(m);
    out
}

/// A planar pose: position and angle.
#[derive(Debug, Clone, Copy)]
struct Pose {
    p: [f64; 2],
    q: f64,
}

impl Pose {
    /// A point given in this frame, in the world.
    fn apply(&self, r: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.q.sin_cos();
        [
            self.p[0] + c * r[0] - s * r[1],
            self.p[1] + s * r[0] + c * r[1],
        ]
    }

    /// A world point in this frame.
    fn inverse(&self, w: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.q.sin_cos();
        let d = [w[0] - self.p[0], w[1] - self.p[1]];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }
}

/// Three numbers of an attribute.
fn vec3(node: roxmltree::Node, name: &str) -> [f64; 3] {
    let v: Vec<f64> = node
        .attribute(name)
        .unwrap_or_else(|| panic!("no {name}"))
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    [v[0], v[1], v[2]]
}

/// A 3-D point of the x-z plane as our planar point (y must be 0).
fn planar(v: [f64; 3]) -> [f64; 2] {
    assert_eq!(v[1], 0.0, "a point off the plane");
    [v[0], v[2]]
}

/// The MJCF read back: body poses by forward kinematics from the XML's own `pos`,
/// `axisangle`, joint `ref`s, and a qpos vector (by joint name).
struct Mjcf<'a> {
    doc: &'a roxmltree::Document<'a>,
}

impl<'a> Mjcf<'a> {
    fn bodies(&self) -> impl Iterator<Item = roxmltree::Node<'a, 'a>> + '_ {
        self.doc.descendants().filter(|n| n.has_tag_name("body"))
    }

    /// World poses of every body and world positions of every site, at joint positions
    /// `qpos` (by name).
    fn kinematics(
        &self,
        qpos: &HashMap<String, f64>,
    ) -> (HashMap<String, Pose>, HashMap<String, [f64; 2]>) {
        let mut poses = HashMap::new();
        let mut sites = HashMap::new();
        for b in self.bodies() {
            let parent = b
                .parent_element()
                .filter(|p| p.has_tag_name("body"))
                .map(|p| poses[p.attribute("name").unwrap()])
                .unwrap_or(Pose {
                    p: [0.0, 0.0],
                    q: 0.0,
                });
            let pos = planar(vec3(b, "pos"));
            let rot = b
                .attribute("axisangle")
                .map(|a| {
                    let v: Vec<f64> = a.split_whitespace().map(|t| t.parse().unwrap()).collect();
                    assert_eq!(&v[..3], &[0.0, -1.0, 0.0]);
                    v[3]
                })
                .unwrap_or(0.0);
            let mut pose = Pose {
                p: parent.apply(pos),
                q: parent.q + rot,
            };
            for j in b.children().filter(|n| n.has_tag_name("joint")) {
                let name = j.attribute("name").unwrap();
                let r: f64 = j.attribute("ref").map_or(0.0, |r| r.parse().unwrap());
                let delta = qpos[name] - r;
                match j.attribute("type").unwrap_or("hinge") {
                    "slide" => {
                        let axis = vec3(j, "axis");
                        pose.p[0] += axis[0] * delta;
                        pose.p[1] += axis[2] * delta;
                    }
                    _ => pose.q += delta,
                }
            }
            for s in b.children().filter(|n| n.has_tag_name("site")) {
                sites.insert(
                    s.attribute("name").unwrap().to_string(),
                    pose.apply(planar(vec3(s, "pos"))),
                );
            }
            poses.insert(b.attribute("name").unwrap().to_string(), pose);
        }
        (poses, sites)
    }

    /// The written posture's joint positions: every joint at its `ref`.
    fn qpos0(&self) -> HashMap<String, f64> {
        self.doc
            .descendants()
            .filter(|n| n.has_tag_name("joint") && n.attribute("name").is_some())
            .map(|j| {
                (
                    j.attribute("name").unwrap().to_string(),
                    j.attribute("ref").map_or(0.0, |r| r.parse().unwrap()),
                )
            })
            .collect()
    }
}

/// Assembled states: shin angles and flexions, the bars from the four-bar's pose, the hip
/// anywhere.
fn states(biped: &Biped) -> Vec<Vec<f64>> {
    let l = *biped.layout();
    let mut out = Vec::new();
    for (k, &(q_shin1, th1, q_shin2, th2, q_trunk, q_f1, q_f2)) in [
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (0.1, 0.3, -0.3, 0.9, 0.05, -0.2, 0.3),
        (-0.25, 1.2, 0.4, 0.05, -0.1, 0.1, -0.4),
    ]
    .iter()
    .enumerate()
    {
        let mut x = vec![0.0; biped.n()];
        for (leg, (q_shin, theta, q_foot)) in [(q_shin1, th1, q_f1), (q_shin2, th2, q_f2)]
            .into_iter()
            .enumerate()
        {
            let lc = l.legs[leg];
            x[lc.shin] = q_shin;
            x[lc.thigh] = q_shin + theta;
            x[lc.foot] = q_foot;
            if let (Some(fb), Some([ib, id])) = (biped.knee().four_bar(), lc.bars) {
                let pose = fb.pose(theta).unwrap();
                x[ib] = q_shin + pose.phi_b;
                x[id] = q_shin + pose.phi_d;
            }
        }
        x[l.trunk] = q_trunk;
        x[l.hip_x] = 0.3 * k as f64 - 0.2;
        x[l.hip_y] = 0.8 + 0.01 * k as f64;
        assert!(biped.loop_residual(&x).iter().all(|r| r.abs() < 1e-12));
        out.push(x);
    }
    out
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn mjcf_bodies_sites_loops_and_motors_are_the_models() {
    for model in models() {
        let what = format!("{} / {}", model.knee.kind, model.knee.motor.name());
        let tree = Tree::new(&model).unwrap();
        let biped = Biped::new(&model).unwrap();
        let text = mjcf::mjcf_string(&model, None).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let xml = Mjcf { doc: &doc };

        // masses: total and body by body (the kernel's body names)
        let mut masses = HashMap::new();
        let mut total = 0.0;
        for b in xml.bodies() {
            let inertial = b.children().find(|n| n.has_tag_name("inertial")).unwrap();
            let m: f64 = inertial.attribute("mass").unwrap().parse().unwrap();
            total += m;
            masses.insert(b.attribute("name").unwrap().to_string(), (m, inertial));
        }
        assert!(close(total, model.total_mass(), 1e-14), "{what}: {total}");
        assert_eq!(masses.len(), biped.bodies().len(), "{what}");
        for body in biped.bodies() {
            let (m, inertial) = masses[body.name];
            assert_eq!(m, body.mass, "{what}: {}", body.name);
            let [ix, iy, iz] = vec3(inertial, "diaginertia");
            if body.inertia > 0.0 {
                assert_eq!(iy, body.inertia, "{what}: {}", body.name);
                // a valid inertia: the triangle inequality, every moment positive
                assert!(ix + iz >= iy && iy + iz >= ix && ix + iy >= iz && iz > 0.0);
            } else {
                // a point mass: tiny moments
                assert!(
                    iy > 0.0 && iy <= 1.001e-8 * body.mass,
                    "{what}: {}",
                    body.name
                );
            }
        }

        let qpos0 = xml.qpos0();
        let (poses0, _) = xml.kinematics(&qpos0);
        for x in states(&biped) {
            let names = tree.qpos_names();
            let qpos: HashMap<String, f64> =
                names.iter().cloned().zip(tree.qpos(&x).unwrap()).collect();
            let (poses, sites) = xml.kinematics(&qpos);
            // every site where the kernel's point of that name is
            let points: HashMap<String, _> = biped.points(&x).into_iter().collect();
            let mut compared = 0;
            for (name, p) in &sites {
                if let Some(ours) = points.get(name) {
                    assert!(
                        (p[0] - ours.x).abs() < 1e-12 && (p[1] - ours.y).abs() < 1e-12,
                        "{what}: site {name} at {p:?}, ours {ours:?}"
                    );
                    compared += 1;
                }
            }
            assert!(
                compared
                    >= if model.knee.kind.is_four_bar() {
                        21
                    } else {
                        13
                    }
            );
            // every body's CoM and angle
            for body in biped.bodies() {
                let pose = poses[body.name];
                let (_, inertial) = masses[body.name];
                let com = pose.apply(planar(vec3(inertial, "pos")));
                let ours = body.com.position(&x);
                assert!((com[0] - ours.x).abs() < 1e-12 && (com[1] - ours.y).abs() < 1e-12);
                if let Some(k) = body.angle {
                    assert!((pose.q - x[k]).abs() < 1e-12, "{what}: {}", body.name);
                }
            }
            // loop closures: MuJoCo finds body2's point in the written posture
            let eq: Vec<_> = doc
                .descendants()
                .filter(|n| n.has_tag_name("connect"))
                .collect();
            assert_eq!(eq.len(), tree.loops.len(), "{what}");
            assert_eq!(eq.len(), if model.knee.kind.is_four_bar() { 2 } else { 0 });
            for c in eq {
                let (b1, b2) = (c.attribute("body1").unwrap(), c.attribute("body2").unwrap());
                let anchor = planar(vec3(c, "anchor"));
                let in_b2 = poses0[b2].inverse(poses0[b1].apply(anchor));
                let p1 = poses[b1].apply(anchor);
                let p2 = poses[b2].apply(in_b2);
                assert!((p1[0] - p2[0]).abs() < 1e-12 && (p1[1] - p2[1]).abs() < 1e-12);
            }
            // motors: gear times the joint, or the tendon's sum, is SPEC §5's variable
            let tendons: HashMap<&str, Vec<(&str, f64)>> = doc
                .descendants()
                .filter(|n| n.has_tag_name("fixed"))
                .map(|t| {
                    let terms = t
                        .children()
                        .filter(|n| n.has_tag_name("joint"))
                        .map(|j| {
                            (
                                j.attribute("joint").unwrap(),
                                j.attribute("coef").unwrap().parse().unwrap(),
                            )
                        })
                        .collect();
                    (t.attribute("name").unwrap(), terms)
                })
                .collect();
            let motors: Vec<_> = doc
                .descendants()
                .filter(|n| n.has_tag_name("motor"))
                .collect();
            assert_eq!(motors.len(), 6);
            let ours = biped.joint_variables(&x);
            for (i, m) in motors.iter().enumerate() {
                assert_eq!(
                    m.attribute("name"),
                    Some(fbknee_core::dynamics::TORQUE_NAMES[i])
                );
                let gear: f64 = m.attribute("gear").unwrap().parse().unwrap();
                let value = match (m.attribute("joint"), m.attribute("tendon")) {
                    (Some(j), None) => gear * qpos[j],
                    (None, Some(t)) => {
                        gear * tendons[t].iter().map(|(j, c)| c * qpos[*j]).sum::<f64>()
                    }
                    _ => panic!("a motor on neither a joint nor a tendon"),
                };
                // joint variables are relative angles: compare modulo nothing (no wrap)
                assert!((value - ours[i]).abs() < 1e-12, "{what}: motor {i}");
                let range = m.attribute("ctrlrange").unwrap();
                let g = model.run.torque.gamma_max;
                assert_eq!(range, format!("{} {g}", -g));
            }
        }
    }
}

#[test]
fn urdf_tree_links_axes_and_loop_pairs() {
    for model in models() {
        let tree = Tree::new(&model).unwrap();
        let biped = Biped::new(&model).unwrap();
        let (text, json) = urdf::urdf_strings(&model).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let links: Vec<_> = doc
            .descendants()
            .filter(|n| n.has_tag_name("link"))
            .collect();
        let joints: Vec<_> = doc
            .descendants()
            .filter(|n| {
                n.has_tag_name("joint") && n.parent_element().unwrap().has_tag_name("robot")
            })
            .collect();
        // base, two slide links, then the bodies: a tree has one joint fewer than links
        assert_eq!(links.len(), biped.bodies().len() + 3);
        assert_eq!(joints.len(), links.len() - 1);
        let mass: f64 = doc
            .descendants()
            .filter(|n| n.has_tag_name("mass"))
            .map(|m| m.attribute("value").unwrap().parse::<f64>().unwrap())
            .sum();
        assert!(close(mass, model.total_mass(), 1e-14));
        // every rotation is about -y; the slides along x and z
        let mut children = std::collections::HashSet::new();
        for j in &joints {
            let kind = j.attribute("type").unwrap();
            let child = j
                .children()
                .find(|n| n.has_tag_name("child"))
                .unwrap()
                .attribute("link")
                .unwrap();
            assert!(children.insert(child), "link {child} has two parents");
            match kind {
                "fixed" => {}
                "prismatic" => {}
                _ => {
                    let axis = j.children().find(|n| n.has_tag_name("axis")).unwrap();
                    assert_eq!(axis.attribute("xyz"), Some("0 -1 0"));
                }
            }
        }
        let hinges = joints
            .iter()
            .filter(|j| matches!(j.attribute("type"), Some("revolute")))
            .count();
        assert_eq!(hinges, tree.joints.len() + 1);

        // loop pairs: as many as the kernel's loops; their points coincide under the
        // URDF's own kinematics (no rotation in the origins: joint = relative angle)
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let loops = v["loops"].as_array().unwrap();
        assert_eq!(loops.len(), biped.n_loop() / 2);
        let origin: HashMap<&str, ([f64; 2], &str, &str)> = joints
            .iter()
            .filter_map(|j| {
                let parent = j.children().find(|n| n.has_tag_name("parent"))?;
                let child = j.children().find(|n| n.has_tag_name("child"))?;
                let o = j
                    .children()
                    .find(|n| n.has_tag_name("origin"))
                    .map_or([0.0, 0.0], |o| planar(vec3(o, "xyz")));
                Some((
                    child.attribute("link")?,
                    (o, parent.attribute("link")?, j.attribute("name")?),
                ))
            })
            .collect();
        for x in states(&biped) {
            let qpos: HashMap<String, f64> = tree
                .qpos_names()
                .into_iter()
                .zip(tree.qpos(&x).unwrap())
                .collect();
            let pose_of = |link: &str| -> Pose {
                let mut chain = vec![];
                let mut l = link;
                while let Some(&(o, parent, joint)) = origin.get(l) {
                    chain.push((o, joint));
                    l = parent;
                }
                let mut pose = Pose {
                    p: [0.0, 0.0],
                    q: 0.0,
                };
                for (o, joint) in chain.into_iter().rev() {
                    pose.p = pose.apply(o);
                    let q = qpos.get(joint).copied().unwrap_or(0.0);
                    match joint {
                        "root_x" => pose.p[0] += q,
                        "root_z" => pose.p[1] += q,
                        _ => pose.q += q,
                    }
                }
                pose
            };
            for l in loops {
                let p = |k: &str| {
                    let a: Vec<f64> = l[k]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap())
                        .collect();
                    [a[0], a[2]]
                };
                let p1 = pose_of(l["link1"].as_str().unwrap()).apply(p("point1"));
                let p2 = pose_of(l["link2"].as_str().unwrap()).apply(p("point2"));
                assert!((p1[0] - p2[0]).abs() < 1e-12 && (p1[1] - p2[1]).abs() < 1e-12);
            }
            // and the feet where the kernel's are
            let points: HashMap<String, _> = biped.points(&x).into_iter().collect();
            for s in ["1", "2"] {
                let ankle = pose_of(&format!("foot{s}")).apply([0.0, 0.0]);
                let ours = points[&format!("ankle{s}")];
                assert!((ankle[0] - ours.x).abs() < 1e-12 && (ankle[1] - ours.y).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn mjcf_with_a_record_writes_keyframe_and_trajectory() {
    let model = Model::default();
    let gait = Gait::new(&model, GaitKind::One, kmh_to_mps(2.2)).unwrap();
    let p = initial_guess(&gait).unwrap();
    let record = gait.evaluate(&p, true).unwrap().record.unwrap();
    let dir = std::env::temp_dir().join(format!("fbknee_export_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("biped.xml");
    let written = mjcf::write_mjcf(&path, &model, Some(&record)).unwrap();
    assert_eq!(written.beside, vec![dir.join("biped.trajectory.csv")]);
    let text = std::fs::read_to_string(&path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let key = doc.descendants().find(|n| n.has_tag_name("key")).unwrap();
    let tree = Tree::new(&model).unwrap();
    let q: Vec<f64> = key
        .attribute("qpos")
        .unwrap()
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(q, tree.qpos(&record.samples[0].x).unwrap());
    let csv = std::fs::read_to_string(&written.beside[0]).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 2 + 2 * tree.qpos_names().len() + 6);
    assert_eq!(lines.count(), record.samples.len());
    // the torques are the record's, the motors in SPEC order
    let first: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let torques: Vec<f64> = first[first.len() - 6..]
        .iter()
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(torques, record.samples[0].torques.to_vec());
    std::fs::remove_dir_all(&dir).unwrap();

    // a record of another knee does not fit this model
    let revolute = Model::with_knee(KneeKind::Revolute);
    let e = mjcf::mjcf_string(&revolute, Some(&record)).unwrap_err();
    assert!(matches!(e, Error::BadFile { .. }), "{e}");
}

#[test]
fn bad_models_are_typed_errors() {
    let mut m = Model::default();
    m.shin.mass = -1.0;
    assert!(matches!(
        mjcf::mjcf_string(&m, None),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        urdf::urdf_strings(&m),
        Err(Error::InvalidParameter { .. })
    ));
    let mut m = Model::default();
    m.knee.b = f64::NAN;
    assert!(mjcf::mjcf_string(&m, None).is_err());
}
