//! Built-in starting points for both gaits and every knee at a given speed: a documented
//! posture heuristic (see `docs/MODEL.md`, "Starting points"), cyclic by construction and
//! assemblable, meant for the optimiser to start from rather than to be feasible.
//!
//! Gait 1: step length `d = 0.20 + 0.10 v` (m, v in m/s); at the end of the step both feet
//! are flat, the hip midway (`x_h = d/2`) at the height where both legs are at 99.5 % of
//! full reach, the trunk upright. Mid-step: stance leg near vertical, swing thigh 0.25 rad
//! forward with the knee bent 0.6 rad and the foot level. End velocities: the chord slopes
//! from the mid-step posture.
//!
//! Gait 2: step length `d = 0.30 + 0.10 v`, `T_DS = 0.05 s`; heel strike with the hip at
//! `x_h = 0.45 d`, stance leg at 99.5 % reach, swing foot 0.05 rad toe-up; double support
//! ends with the hip moved forward by `v T_DS`, the front knee slightly bent and the rear
//! heel lifted (rear knee flexion 0.1 rad); the rear toe's horizontal reaction starts at
//! zero.

use super::gait1::end_configuration_flat;
use super::gait2::{ds_end_from_chart, end_configuration_heel, rear_branch};
use super::{relabel, ss_coords, Gait, GaitKind};
use crate::error::{Error, Result};
use crate::math::Vec2;

fn chord(a: &[f64], b: &[f64], dt: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| (y - x) / dt).collect()
}

fn mid_posture(start: &[f64; 6], end: &[f64; 6]) -> [f64; 6] {
    // [q_foot2, q_shin1, q_thigh1, q_thigh2, q_shin2, q_trunk]
    let qt2 = 0.25;
    let flex = 0.6;
    let qs1 = 0.5 * (start[1] + end[1]);
    let qt1 = 0.5 * (start[2] + end[2]);
    [
        0.0,
        qs1,
        qt1.max(qs1),
        qt2,
        qt2 - flex,
        0.5 * (start[5] + end[5]),
    ]
}

/// The built-in starting point of a gait at its speed (public parameters).
///
/// Where the heuristic cannot build one (typically a speed far outside walking, where its
/// step cannot be reached), an `InvalidParameter` on `speed` whose reason carries the
/// heuristic's error: pass a start of your own there.
pub fn initial_guess(gait: &Gait) -> Result<Vec<f64>> {
    let v = gait.settings().speed;
    heuristic(gait)
        .or_else(|e| table1_chart(gait).map_err(|_| e))
        .map_err(|e| {
            Error::invalid(
                "speed",
                v,
                format!(
                    "no built-in starting point of gait {} at {:.2} km/h ({e}); pass a start \
                 of your own",
                    gait.kind().number(),
                    v * 3.6
                ),
            )
        })
}

/// The built-in start of a four-bar whose lengths the heuristic cannot build (a
/// co-designed linkage that does not assemble at the heuristic's intermediate postures,
/// e.g. an open knee of 20.5/16.8/13.5/10.0 mm at 102.6 deg): Table 1's linkage's built-in
/// start in the joint-space chart (stance shin, flexions, trunk, mid-step angles, end
/// velocities: the same step in joint space), read on this gait's linkage.
fn table1_chart(gait: &Gait) -> Result<Vec<f64>> {
    let m = gait.biped().model();
    let t = crate::model::Model::default().knee;
    let k = &m.knee;
    if !k.kind.is_four_bar() || [k.a, k.b, k.c, k.d] == [t.a, t.b, t.c, t.d] {
        return Err(Error::invalid(
            "knee",
            f64::NAN,
            "no other linkage to start from",
        ));
    }
    let mut tm = m.clone();
    tm.knee.a = t.a;
    tm.knee.b = t.b;
    tm.knee.c = t.c;
    tm.knee.d = t.d;
    let s = gait.settings();
    let tg = Gait::new(&tm, gait.kind(), s.speed)?.with_samples(s.samples_ss, s.samples_ds)?;
    let p = heuristic(&tg)?;
    let z = super::problem::GaitProblem::new(tg)?.chart_from_params(&p)?;
    super::problem::params_of_chart(gait, &z)
}

fn heuristic(gait: &Gait) -> Result<Vec<f64>> {
    let v = gait.settings().speed;
    let (_, reach) = gait.leg().max_reach();
    let b = gait.biped();
    let hp = b.model().foot.ankle_height;
    match gait.kind() {
        GaitKind::One => {
            let d = 0.20 + 0.10 * v;
            let dur = d / v;
            let x_h = 0.5 * d;
            let len = 0.995 * reach;
            let y_h = (len * len - x_h * x_h).sqrt();
            let end = end_configuration_flat(gait.biped(), x_h, y_h, d, 0.0)?;
            let x_end = b.complete_single_support(&end, &[0.0; 6], &[0.0; 6])?.x;
            let start = ss_coords(b, &relabel(b, &x_end, d));
            let mid = mid_posture(&start, &end);
            let mut vn = chord(&mid, &end, 0.5 * dur);
            vn[0] = 0.0;
            let mut p = vec![x_h, y_h, d, 0.0];
            p.extend_from_slice(&mid);
            p.extend_from_slice(&vn);
            Ok(p)
        }
        GaitKind::Two => {
            let d = 0.30 + 0.10 * v;
            let dur = d / v;
            let t_ds = 0.05;
            let t_ss = dur - t_ds;
            let x_h = 0.45 * d;
            let len = 0.995 * reach;
            let qf2 = 0.05;
            // Both legs within reach: the lower of the two hip heights.
            let f = &b.model().foot;
            let a2 = Vec2::new(d - f.heel_to_ankle, 0.0)
                - crate::dynamics::chain::rot(qf2, &Vec2::new(-f.heel_to_ankle, -f.ankle_height));
            let y1 = (len * len - x_h * x_h).sqrt();
            let y2 = a2.y - hp + (len * len - (a2.x - x_h).powi(2)).sqrt();
            let y_h = y1.min(y2);
            let ss_end = end_configuration_heel(gait.biped(), x_h, y_h, 0.0, d, qf2)?;
            let x_heel = b.complete_single_support(&ss_end, &[0.0; 6], &[0.0; 6])?.x;
            let x0 = relabel(b, &x_heel, d);
            let branch = rear_branch(gait, b.flexions(&x0)[1]);
            // Double-support end: hip forward by v T_DS, front knee slightly bent.
            let hip0 = Vec2::new(x0[b.layout().hip_x], x0[b.layout().hip_y]);
            let hx = hip0.x + v * t_ds;
            let hip = Vec2::new(hx, hp + ((0.99 * reach).powi(2) - hx * hx).sqrt());
            let (qs1, qt1) = gait.leg().inverse(
                hip,
                Vec2::new(0.0, hp),
                crate::kinematics::leg::FlexionBranch::SmallestNonNegative,
            )?;
            let theta_rear = b.flexions(&x0)[1] + 0.1;
            let ds = ds_end_from_chart(gait.biped(), qs1, qt1 - qs1, 0.0, theta_rear, d)?;
            // ds = [q_foot2, q_shin1, q_thigh1, q_trunk]
            let x_ds = b
                .complete_double_support(
                    &[0.0, ds[0], ds[1], ds[2], ds[3]],
                    &[0.0; 5],
                    &[0.0; 5],
                    d,
                    branch,
                )?
                .x;
            let ss_start = ss_coords(b, &x_ds);
            let mid = mid_posture(&ss_start, &ss_end);
            let ds0 = super::ds_coords(b, &x0);
            let ds_end = [0.0, ds[0], ds[1], ds[2], ds[3]];
            let vds = chord(&ds0, &ds_end, t_ds);
            let mut vn = chord(&mid, &ss_end, 0.5 * t_ss);
            vn[0] = 0.0;
            let mut p = vec![ds[0], ds[1], ds[2], ds[3]];
            p.extend_from_slice(&vds);
            p.push(t_ds);
            p.extend_from_slice(&[0.0, 0.0, 0.0]);
            p.extend_from_slice(&mid);
            p.extend_from_slice(&[x_h, y_h, 0.0, d, qf2]);
            p.extend_from_slice(&vn);
            Ok(p)
        }
    }
}
