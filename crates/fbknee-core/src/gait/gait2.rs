//! Gait 2 (paper Fig. 11, SPEC §9): double support with the front foot (leg 1) rotating on
//! its heel and the rear foot (leg 2) on its toe; toe impact of the front foot, which
//! becomes flat while the rear foot takes off; single support on the flat front foot; heel
//! impact of the swing foot with the stance foot staying flat through it. The relabelled
//! state after the heel impact starts the next double support (rear foot flat, at rest).
//!
//! Parameters (30, SPEC §9 order): double-support end configuration (`q_foot2, q_shin1,
//! q_thigh1, q_trunk`, front foot flat), double-support end velocity (5), `T_DS`, the rear
//! toe's horizontal reaction `d0 + d1 t + d2 t²` (double support's own time), single-support
//! middle configuration (6), single-support end configuration at heel strike (`x_h, y_h,
//! q_trunk, d, q_foot2`), single-support end velocity (6).

use super::gait1::{flat_impulse_constraints, flat_impulse_rows, single_support_phase};
use super::spline::{simpson_weights, CubicSpline};
use super::{
    ds_coords, relabel, ss_coords, At, Ctx, Gait, GaitEvaluation, GaitImpact, GaitRecord,
    HeelStrikeCone,
};
use crate::dynamics::chain::Trig;
use crate::dynamics::{Biped, BipedData, Contact, State};
use crate::error::{Error, Result};
use crate::kinematics::leg::FlexionBranch;
use crate::math::{lift2, Vec2, V2};
use crate::model::HeelStrike;
use crate::scalar::Real;

/// Parameter names of gait 2.
pub const PARAM_NAMES: [&str; 30] = [
    "q_foot2(T_DS)",
    "q_shin1(T_DS)",
    "q_thigh1(T_DS)",
    "q_trunk(T_DS)",
    "qd_foot1(T_DS)",
    "qd_foot2(T_DS)",
    "qd_shin1(T_DS)",
    "qd_thigh1(T_DS)",
    "qd_trunk(T_DS)",
    "T_DS",
    "d0",
    "d1",
    "d2",
    "q_foot2(T_SS/2)",
    "q_shin1(T_SS/2)",
    "q_thigh1(T_SS/2)",
    "q_thigh2(T_SS/2)",
    "q_shin2(T_SS/2)",
    "q_trunk(T_SS/2)",
    "x_h(T)",
    "y_h(T)",
    "q_trunk(T)",
    "d",
    "q_foot2(T)",
    "qd_foot2(T)",
    "qd_shin1(T)",
    "qd_thigh1(T)",
    "qd_thigh2(T)",
    "qd_shin2(T)",
    "qd_trunk(T)",
];

/// Minimum double-support duration (s), SPEC §9.
pub const MIN_T_DS: f64 = 0.01;
/// Margin (rad) kept between the rear knee's flexion and the fold of the double-support
/// chart (the flexion of maximum reach), where the velocity completion is singular.
pub const FOLD_MARGIN: f64 = 1e-3;
/// Minimum single-support duration (s), SPEC §9.
pub const MIN_T_SS: f64 = 0.05;

/// The heel-strike configuration: hip at `(x_h, y_h)` from the stance ankle, swing heel on
/// the ground at `d - l_p` with foot angle `q_foot2`; returns the six single-support
/// coordinates.
pub fn end_configuration_heel<T: Real>(
    b: &Biped<T>,
    x_h: T,
    y_h: T,
    q_trunk: T,
    d: T,
    q_foot2: T,
) -> Result<[T; 6]> {
    let f = &b.model().foot;
    let hip = V2::new(x_h, y_h + T::cst(f.ankle_height));
    let leg = b.leg();
    let (qs1, qt1) = leg.inverse(
        hip,
        lift2(&Vec2::new(0.0, f.ankle_height)),
        FlexionBranch::SmallestNonNegative,
    )?;
    let heel = V2::new(d - T::cst(f.heel_to_ankle), T::zero());
    let ankle2 =
        heel - crate::dynamics::chain::rot(q_foot2, &Vec2::new(-f.heel_to_ankle, -f.ankle_height));
    let (qs2, qt2) = leg.inverse(hip, ankle2, FlexionBranch::SmallestNonNegative)?;
    Ok([q_foot2, qs1, qt1, qt2, qs2, q_trunk])
}

/// The rear leg's flexion branch in double support: the side of the flexion of maximum
/// reach on which the rear knee starts.
pub fn rear_branch(gait: &Gait, rear_flexion: f64) -> FlexionBranch {
    if rear_flexion >= gait.leg().max_reach().0 {
        FlexionBranch::Flexed
    } else {
        FlexionBranch::Extended
    }
}

#[allow(clippy::too_many_arguments)]
fn double_support_phase<T: Real>(
    ctx: &mut Ctx<T>,
    dur: T,
    step: T,
    branch: FlexionBranch,
    start: &[T; 5],
    v0: &[T; 5],
    end: &[T; 5],
    vn: &[T],
    rx: [T; 3],
) -> Result<T> {
    let gait = ctx.gait;
    let b = ctx.biped;
    let n = gait.settings().samples_ds;
    let c = T::cst;
    let splines: Vec<CubicSpline<T>> = (0..5)
        .map(|i| CubicSpline::new(&[T::zero(), dur], &[start[i], end[i]], v0[i], vn[i]))
        .collect::<Result<_>>()?;
    let w = simpson_weights(n, dur / c(n as f64));
    let m = b.model();
    let weight = b.total_mass() * c(m.gravity);
    let mu = c(m.run.friction);
    let mut integral = T::zero();
    // The samples (quadrature, record), then the points between them that the gait's
    // refinement adds ([`super::Refinement`]): the same rows, no quadrature weight.
    let extra = &gait.settings().between_ds;
    let points = (0..=n)
        .map(|k| (At::Sample(k), dur * c(k as f64) / c(n as f64)))
        .chain(
            extra
                .iter()
                .map(|&u| (At::Between(u * n as f64), dur * c(u))),
        );
    for (at, t) in points {
        let z = T::zero();
        let (mut q, mut qd, mut qdd) = ([z; 5], [z; 5], [z; 5]);
        let basis = splines[0].basis(t);
        for i in 0..5 {
            let e = splines[i].eval_with(&basis);
            q[i] = e[0];
            qd[i] = e[1];
            qdd[i] = e[2];
        }
        let s = b.complete_double_support(&q, &qd, &qdd, step, branch)?;
        let r2x = rx[0] + rx[1] * t + rx[2] * t * t;
        let fr = b.inverse_dynamics_double_support(&s.x, &s.xd, &s.xdd, r2x, &mut ctx.data)?;
        let speeds = ctx.joint_speeds(&s.xd);
        let lay = *b.layout();
        let toe1 = b.leg_points(0).toe.position(&s.x).y;
        let heel2 = b.leg_points(1).heel.position(&s.x).y;
        let sink = &mut ctx.sink;
        for (tag, r) in [("heel1", fr.front_heel), ("toe2", fr.rear_toe)] {
            sink.push((r[0] - mu * r[1]) / weight, "ds", t, || {
                format!("ds.friction_{tag}+[{at}]")
            });
            sink.push((-r[0] - mu * r[1]) / weight, "ds", t, || {
                format!("ds.friction_{tag}-[{at}]")
            });
        }
        if !at.is_last(n) {
            sink.push(-toe1, "ds", t, || format!("ds.toe1_above_ground[{at}]"));
            sink.push(-s.x[lay.legs[0].foot], "ds", t, || {
                format!("ds.foot1_angle_nonneg[{at}]")
            });
        }
        if !at.is_first() {
            sink.push(-heel2, "ds", t, || format!("ds.heel2_above_ground[{at}]"));
            sink.push(s.x[lay.legs[1].foot], "ds", t, || {
                format!("ds.foot2_angle_nonpos[{at}]")
            });
        }
        // The rear knee stays on its side of the fold (maximum reach) with a margin.
        let ts = b.leg().theta_star();
        let l2 = lay.legs[1];
        let th2 = s.x[l2.thigh] - s.x[l2.shin];
        let side = if branch == FlexionBranch::Extended {
            -1.0
        } else {
            1.0
        };
        ctx.sink
            .push(c(side) * (ts - th2) + c(FOLD_MARGIN), "ds", t, || {
                format!("ds.rear_knee_fold[{at}]")
            });
        ctx.joint_constraints("ds", t, at, &s.x, &fr.torques, &speeds)?;
        let At::Sample(k) = at else {
            continue;
        };
        integral += ctx.quadrature(w[k], &fr.torques);
        let reaction = [
            fr.front_heel[0],
            fr.front_heel[1],
            fr.rear_toe[0],
            fr.rear_toe[1],
        ];
        ctx.record(t, "ds", &s, fr.torques, speeds, &reaction, None);
    }
    Ok(integral)
}

/// A gait-2 step in configuration form.
#[derive(Debug, Clone, PartialEq)]
pub struct Gait2Config<T: Real = f64> {
    /// Six single-support coordinates at heel strike.
    pub ss_end: [T; 6],
    /// Step length between successive flat stance ankles (m).
    pub d: T,
    /// Double-support end `[q_foot2, q_shin1, q_thigh1, q_trunk]` (front foot flat).
    pub ds_end: [T; 4],
    /// Double-support end velocities `[q_foot1, q_foot2, q_shin1, q_thigh1, q_trunk]`.
    pub ds_vn: [T; 5],
    /// Double-support duration (s).
    pub t_ds: T,
    /// Rear toe horizontal reaction polynomial `[d0, d1, d2]`.
    pub rx: [T; 3],
    /// Single-support middle configuration.
    pub mid: [T; 6],
    /// Single-support end velocities.
    pub ss_vn: [T; 6],
    /// The rear leg's flexion branch in double support (`None`: the side its knee starts
    /// on). It must be the side of the rear knee at the heel strike (the state that starts
    /// the double support): [`GaitProblem`](super::problem::GaitProblem)'s chart takes it
    /// from there, never from the double support's end.
    pub branch: Option<FlexionBranch>,
    /// The chart's rear-knee flexion at the end of double support (`None`: from the
    /// public parameters). It must lie on `branch`'s side of the fold: the row
    /// `ds.rear_knee_end_side` says so (on the other side the chart's value would name the
    /// mirror pose of the one the branch assembles).
    pub theta_rear: Option<T>,
}

fn arr<const N: usize>(s: &[f64]) -> [f64; N] {
    let mut a = [0.0; N];
    a.copy_from_slice(&s[..N]);
    a
}

impl Gait2Config {
    /// From the public parameters (inverse kinematics, smaller non-negative flexions).
    pub fn from_params(gait: &Gait, p: &[f64]) -> Result<Self> {
        let d = p[22];
        if d <= 0.0 {
            return Err(Error::invalid("d", d, "the step length must be positive"));
        }
        Ok(Gait2Config {
            ss_end: end_configuration_heel(gait.biped(), p[19], p[20], p[21], d, p[23])?,
            d,
            ds_end: arr(&p[0..4]),
            ds_vn: arr(&p[4..9]),
            t_ds: p[9],
            rx: arr(&p[10..13]),
            mid: arr(&p[13..19]),
            ss_vn: arr(&p[24..30]),
            branch: None,
            theta_rear: None,
        })
    }

    /// The public parameters of this configuration.
    pub fn to_params(&self, gait: &Gait) -> Result<Vec<f64>> {
        let b = gait.biped();
        let x = b
            .complete_single_support(&self.ss_end, &[0.0; 6], &[0.0; 6])?
            .x;
        let hp = b.model().foot.ankle_height;
        let lay = b.layout();
        let mut p = self.ds_end.to_vec();
        p.extend_from_slice(&self.ds_vn);
        p.push(self.t_ds);
        p.extend_from_slice(&self.rx);
        p.extend_from_slice(&self.mid);
        p.extend_from_slice(&[
            x[lay.hip_x],
            x[lay.hip_y] - hp,
            self.ss_end[5],
            self.d,
            self.ss_end[0],
        ]);
        p.extend_from_slice(&self.ss_vn);
        Ok(p)
    }
}

/// The joint-space chart of heel strike: stance shin angle, both flexions, trunk and swing
/// foot angles; the swing heel on the ground ahead. Returns the configuration and the step
/// length (stance ankle to the swing ankle once its foot is flat).
pub fn heel_from_chart<T: Real>(
    b: &Biped<T>,
    q_shin1: T,
    theta1: T,
    theta2: T,
    q_trunk: T,
    q_foot2: T,
) -> Result<([T; 6], T)> {
    let f = &b.model().foot;
    let leg = b.leg();
    let (w1, _, _) = leg.hip_to_ankle(theta1)?;
    let hip = lift2::<T>(&Vec2::new(0.0, f.ankle_height)) - crate::math::rotate(q_shin1, &w1);
    let (w2, _, _) = leg.hip_to_ankle(theta2)?;
    let l2 = w2.norm();
    let heel_off =
        crate::dynamics::chain::rot(q_foot2, &Vec2::new(-f.heel_to_ankle, -f.ankle_height));
    let h = hip.y + heel_off.y;
    if h.re() > l2.re() || h.re() <= 0.0 {
        return Err(Error::OutOfReach {
            what: "swing leg length at heel strike".into(),
            value: h.re(),
            lo: 0.0,
            hi: l2.re(),
        });
    }
    let ankle2 = hip + V2::new((l2 * l2 - h * h).sqrt(), -h);
    let q_shin2 = crate::math::wrap_angle(
        crate::math::angle_of_v(&(ankle2 - hip)) - crate::math::angle_of_v(&w2),
    );
    let heel_x = ankle2.x + heel_off.x;
    Ok((
        [
            q_foot2,
            q_shin1,
            q_shin1 + theta1,
            q_shin2 + theta2,
            q_shin2,
            q_trunk,
        ],
        heel_x + T::cst(f.heel_to_ankle),
    ))
}

/// Evaluates gait 2 from its public parameters.
pub(crate) fn evaluate(gait: &Gait, p: &[f64], record: bool) -> Result<GaitEvaluation> {
    let cfg = Gait2Config::from_params(gait, p)?;
    evaluate_config(gait, &cfg, p.to_vec(), record)
}

/// What the record of a gait-2 step needs beyond the constraints: the two integrals, the
/// pre-impact states and the impacts.
struct Step2<T: Real> {
    integral_ds: T,
    integral_ss: T,
    pre_toe: State<T>,
    toe: crate::impact::Impact<T>,
    pre_heel: State<T>,
    heel: crate::impact::Impact<T>,
}

/// The step of a gait-2 configuration on the kernel's scalar: samples into `ctx`.
fn step<T: Real>(gait: &Gait, cfg: &Gait2Config<T>, ctx: &mut Ctx<T>) -> Result<Step2<T>> {
    let b = ctx.biped;
    let t_ds = cfg.t_ds;
    let d = cfg.d;
    let k = T::cst;
    if d.re().is_nan() || d.re() <= 0.0 {
        return Err(Error::invalid(
            "d",
            d.re(),
            "the step length must be positive",
        ));
    }
    if t_ds.re().is_nan() || t_ds.re() <= 1e-4 {
        return Err(Error::invalid(
            "T_DS",
            t_ds.re(),
            "the double support must last (T_DS > 0)",
        ));
    }
    let dur = d / k(gait.settings().speed);
    let t_ss = dur - t_ds;
    if t_ss.re() <= 1e-3 {
        return Err(Error::invalid(
            "T_DS",
            t_ds.re(),
            format!("leaves no single support (step lasts {} s)", dur.re()),
        ));
    }
    // Heel strike at T, both feet staying.
    let ss_end = cfg.ss_end;
    let ss_vn = &cfg.ss_vn;
    let pre_heel = b.complete_single_support(&ss_end, ss_vn, &[T::zero(); 6])?;
    let heel = b.impact(
        &pre_heel.x,
        &pre_heel.xd,
        &[Contact::Flat(0), Contact::Heel(1)],
        &[],
        &mut ctx.data,
    )?;
    // The step starts with the relabelled state: front heel at (-l_p, 0), rear foot flat.
    let x0 = relabel(b, &pre_heel.x, d);
    let xd0 = relabel(b, &heel.xd_plus, T::zero());
    let ds_start = ds_coords(b, &x0);
    let ds_v0 = ds_coords(b, &xd0);
    let branch = cfg.branch.unwrap_or_else(|| {
        let l2 = b.layout().legs[1];
        rear_branch(gait, (x0[l2.thigh] - x0[l2.shin]).re())
    });
    // Double-support end (front foot flat).
    let ds_end = [
        T::zero(),
        cfg.ds_end[0],
        cfg.ds_end[1],
        cfg.ds_end[2],
        cfg.ds_end[3],
    ];
    let ds_vn = &cfg.ds_vn;
    let pre_toe = b.complete_double_support(&ds_end, ds_vn, &[T::zero(); 5], d, branch)?;
    // The rear knee's end flexion on the side of its branch (the side it started on at the
    // heel strike): a chart value on the other side would name the mirror pose.
    {
        let l2 = b.layout().legs[1];
        let theta_rear = cfg
            .theta_rear
            .unwrap_or(pre_toe.x[l2.thigh] - pre_toe.x[l2.shin]);
        let side = if branch == FlexionBranch::Extended {
            -1.0
        } else {
            1.0
        };
        let ts = b.leg().theta_star();
        ctx.sink.push(
            k(side) * (ts - theta_rear) + k(FOLD_MARGIN),
            "ds",
            t_ds,
            || "ds.rear_knee_end_side".into(),
        );
    }
    let integral_ds = double_support_phase(
        ctx, t_ds, d, branch, &ds_start, &ds_v0, &ds_end, ds_vn, cfg.rx,
    )?;
    // Toe impact: the front foot becomes flat, the rear foot leaves from its toe.
    let toe = b.impact(
        &pre_toe.x,
        &pre_toe.xd,
        &[Contact::Flat(0)],
        &[Contact::Toe(1)],
        &mut ctx.data,
    )?;
    flat_impulse_constraints(ctx, "toe_impact", t_ds, "flat1", &toe.contacts[0].impulse);
    let toe2_vy = toe.foot_vy_plus[1][1];
    ctx.sink.push(-toe2_vy, "toe_impact", t_ds, || {
        "toe_impact.toe2_leaves_up".into()
    });
    let approach = b
        .leg_points(0)
        .toe
        .velocity(&Trig::new(&pre_toe.x), &pre_toe.xd)
        .y;
    ctx.sink.push(approach, "toe_impact", t_ds, || {
        "toe_impact.toe1_approaches".into()
    });
    // Single support from the post-impact state.
    let ss_start = ss_coords(b, &pre_toe.x);
    let ss_v0 = ss_coords(b, &toe.xd_plus);
    let (integral_ss, _) =
        single_support_phase(ctx, t_ds, t_ss, &ss_start, &cfg.mid, &ss_end, &ss_v0, ss_vn)?;
    match b.model().run.heel_strike {
        HeelStrike::Impact => {
            // Heel impact constraints: the stance foot's flat impulse and the heel's impulse.
            flat_impulse_constraints(ctx, "heel_impact", dur, "flat1", &heel.contacts[0].impulse);
            let [fp, fm] = pivot_impulse_rows(b, &heel.contacts[1].impulse);
            ctx.sink.push(fp, "heel_impact", dur, || {
                "heel_impact.heel2_friction+".into()
            });
            ctx.sink.push(fm, "heel_impact", dur, || {
                "heel_impact.heel2_friction-".into()
            });
            let approach = b
                .leg_points(1)
                .heel
                .velocity(&Trig::new(&pre_heel.x), &pre_heel.xd)
                .y;
            ctx.sink.push(approach, "heel_impact", dur, || {
                "heel_impact.heel2_approaches".into()
            });
        }
        HeelStrike::AtRest => {
            // The landing heel at rest (docs/MODEL.md): the impulses then vanish and the
            // seven rows above hold with equality.
            let v = b
                .leg_points(1)
                .heel
                .velocity(&Trig::new(&pre_heel.x), &pre_heel.xd);
            let sink = &mut ctx.sink;
            sink.push(v.x, "heel_impact", dur, || "heel_impact.heel2_vx+".into());
            sink.push(-v.x, "heel_impact", dur, || "heel_impact.heel2_vx-".into());
            sink.push(v.y, "heel_impact", dur, || "heel_impact.heel2_vy+".into());
            sink.push(-v.y, "heel_impact", dur, || "heel_impact.heel2_vy-".into());
        }
    }
    ctx.sink.push(k(MIN_T_DS) - t_ds, "gait", T::zero(), || {
        "gait.T_DS_min".into()
    });
    ctx.sink.push(k(MIN_T_SS) - t_ss, "gait", T::zero(), || {
        "gait.T_SS_min".into()
    });
    Ok(Step2 {
        integral_ds,
        integral_ss,
        pre_toe,
        toe,
        pre_heel,
        heel,
    })
}

/// `(C_W, constraints, residuals)` of a gait-2 configuration on the kernel's scalar (no
/// record): with dual numbers, their exact derivatives.
pub(crate) fn evaluate_kernel<T: Real>(
    gait: &Gait,
    biped: &Biped<T>,
    cfg: &Gait2Config<T>,
) -> Result<super::KernelValues<T>> {
    let mut ctx = Ctx::new(gait, biped, false);
    let st = step(gait, cfg, &mut ctx)?;
    let d = cfg.d;
    Ok(super::KernelValues {
        criterion: st.integral_ds / d + st.integral_ss / d,
        residuals: ctx.residuals(d),
        constraints: ctx.sink.values,
    })
}

/// Evaluates a gait-2 configuration (`params`: its public parameters, for the record).
/// The record carries the check on the finer grid and the step's physics
/// ([`super::physics`]).
pub fn evaluate_config(
    gait: &Gait,
    cfg: &Gait2Config,
    params: Vec<f64>,
    record: bool,
) -> Result<GaitEvaluation> {
    evaluate_config_checked(gait, cfg, params, record, true)
}

/// [`evaluate_config`], the record's finer-grid check and physics only when `check`.
fn evaluate_config_checked(
    gait: &Gait,
    cfg: &Gait2Config,
    params: Vec<f64>,
    record: bool,
    check: bool,
) -> Result<GaitEvaluation> {
    let b = gait.biped();
    let (t_ds, d) = (cfg.t_ds, cfg.d);
    let mut ctx = Ctx::new(gait, b, record);
    let Step2 {
        integral_ds,
        integral_ss,
        pre_toe,
        toe,
        pre_heel,
        heel,
    } = step(gait, cfg, &mut ctx)?;
    let dur = d / gait.settings().speed;
    let t_ss = dur - t_ds;
    let criterion_ds = integral_ds / d;
    let criterion_ss = integral_ss / d;
    let criterion = criterion_ds + criterion_ss;
    let constraints = std::mem::take(&mut ctx.sink.values);
    let residuals = ctx.residuals(d);
    let record = if record {
        let max_violation = super::max_value(&constraints);

        // (the same KKT matrix as the impact above, so it solves wherever that did; a
        // record without a cone rather than a failed evaluation otherwise)
        let heel_strike_cone = heel_strike_cone(b, &pre_heel, &mut ctx.data).ok();
        let mut r = GaitRecord {
            gait: 2,
            knee: b.knee().kind().to_string(),
            speed: gait.settings().speed,
            step_length: d,
            duration: dur,
            duration_ds: t_ds,
            duration_ss: t_ss,
            criterion,
            criterion_ds,
            criterion_ss,
            params: params.clone(),
            param_names: PARAM_NAMES.iter().map(|s| s.to_string()).collect(),
            samples: ctx.samples.take().unwrap_or_default(),
            impacts: vec![
                GaitImpact {
                    name: "toe",
                    t: t_ds,
                    x: pre_toe.x.clone(),
                    xd_minus: pre_toe.xd.clone(),
                    impact: toe,
                },
                GaitImpact {
                    name: "heel",
                    t: dur,
                    x: pre_heel.x.clone(),
                    xd_minus: pre_heel.xd.clone(),
                    impact: heel,
                },
            ],
            constraints: constraints.clone(),
            constraint_info: ctx.sink.info.take().unwrap_or_default(),
            max_violation,
            max_violation_fine: f64::NAN,
            fine_grid_error: None,
            heel_strike_cone,
            physics: None,
        };
        if check {
            super::check_record(gait, &mut r, |g| {
                evaluate_config_checked(g, cfg, Vec::new(), true, false)
            })?;
        }
        Some(r)
    } else {
        None
    };
    Ok(GaitEvaluation {
        criterion,
        constraints,
        residuals,
        params,
        record,
    })
}

/// The double-support end configuration from a chart that avoids the rear leg's fold:
/// front shin angle `q_shin1`, front flexion `theta1` (front foot flat, ankle at
/// `(0, H_p)`), trunk, and the rear knee's flexion `theta_rear`; the rear foot angle
/// follows from the rear toe at `(L_p - l_p - step, 0)`: of the two solutions, the one
/// closest to flat. That is the heel-up one (`q_foot2 <= 0`) wherever one is near flat;
/// where the heel would have to sink below the ground (`q_foot2 > 0`) the chart goes on
/// continuously and the constraint `ds.foot2_angle_nonpos[n]` rejects the point (the
/// other solution, the foot turned by about -2.4 rad, made `C_W` jump by eight orders of
/// magnitude across `q_foot2 = 0`, a cliff that stalled the SQP on the gait-2 optima
/// whose rear foot stays flat). Returns `[q_foot2, q_shin1, q_thigh1, q_trunk]` (the
/// public double-support end parameters). The rear leg's length, so the pose, depends on
/// `theta_rear` only, not on its side of the fold: the branch the double support is
/// assembled on is the heel strike's ([`Gait2Config::branch`]), and the row
/// `ds.rear_knee_end_side` keeps `theta_rear` on that side.
pub fn ds_end_from_chart<T: Real>(
    b: &Biped<T>,
    q_shin1: T,
    theta1: T,
    q_trunk: T,
    theta_rear: T,
    step: T,
) -> Result<[T; 4]> {
    let f = &b.model().foot;
    let leg = b.leg();
    let (w1, _, _) = leg.hip_to_ankle(theta1)?;
    let hip = lift2::<T>(&Vec2::new(0.0, f.ankle_height)) - crate::math::rotate(q_shin1, &w1);
    let len = leg.length(theta_rear)?;
    let toe = V2::new(T::cst(f.length - f.heel_to_ankle) - step, T::zero());
    let r = Vec2::new(f.length - f.heel_to_ankle, -f.ankle_height);
    let rt = r.norm();
    // Circles (hip, len) and (toe, rt).
    let delta = toe - hip;
    let l = delta.norm();
    let (lr, lenr) = (l.re(), len.re());
    if lr > lenr + rt || lr < (lenr - rt).abs() || lr == 0.0 {
        return Err(Error::OutOfReach {
            what: "rear leg length in double support".into(),
            value: lr,
            lo: (lenr - rt).abs(),
            hi: lenr + rt,
        });
    }
    let e = delta / l;
    let a = (l * l + len * len - T::cst(rt * rt)) / (T::cst(2.0) * l);
    let h2 = len * len - a * a;
    let h = if h2.re() > 0.0 { h2.sqrt() } else { T::zero() };
    let ry_rx = r.y.atan2(r.x);
    let [q_a, q_b] = [1.0, -1.0].map(|s| {
        let ankle = hip + e * a + crate::math::perp(&e) * (T::cst(s) * h);
        // toe - ankle = R(q_foot2) r.
        let tv = toe - ankle;
        crate::math::wrap_angle(tv.y.atan2(tv.x) - T::cst(ry_rx))
    });
    let q_foot2 = if q_b.re().abs() < q_a.re().abs() {
        q_b
    } else {
        q_a
    };
    Ok([q_foot2, q_shin1, q_shin1 + theta1, q_trunk])
}

/// Gait 2's heel strike at the pre-impact state `pre` (stance foot 1 flat, heel 2 landing)
/// as a cone of landing velocities: the impulses are `K v` ([`Biped::impulse_response`]),
/// so each of the seven rows of `HeelStrike::Impact` is `b_k . v <= 0` up to its positive
/// scale; only `v = 0` satisfies them all when the normals leave no gap of 180 degrees.
pub fn heel_strike_cone(b: &Biped, pre: &State, data: &mut BipedData) -> Result<HeelStrikeCone> {
    let after = [Contact::Flat(0), Contact::Heel(1)];
    let k = b.impulse_response(&pre.x, &after, 1, data)?;
    let (jh, _) = b.contact_jacobian(Contact::Heel(1), &pre.x, &pre.xd);
    let v = &jh * nalgebra::DVector::from_column_slice(&pre.xd);
    // The six impulse rows, linear in the impulses (ix1, iy1, c1, ix2, iy2) = K v, at the
    // columns of K: the components of their normals b_k along v_x and v_y.
    let rows_at = |c: usize| {
        let col = &k.as_slice()[k.nrows() * c..k.nrows() * (c + 1)];
        let mut r = [0.0; 6];
        r[..4].copy_from_slice(&flat_impulse_rows(b, &col[..3]));
        r[4..].copy_from_slice(&pivot_impulse_rows(b, &col[3..]));
        r
    };
    let (bx, by) = (rows_at(0), rows_at(1));
    let mut dirs = [90.0; 7]; // the last, heel2_approaches, is v_y <= 0
    for (i, d) in dirs.iter_mut().take(6).enumerate() {
        *d = by[i].atan2(bx[i]).to_degrees();
    }
    let largest_gap_deg = largest_gap_deg(&dirs);
    Ok(HeelStrikeCone {
        heel_velocity: [v[0], v[1]],
        normal_directions_deg: dirs,
        largest_gap_deg,
        only_at_rest: largest_gap_deg < 180.0,
    })
}

/// The friction rows of a pivot's impulse `(ix, iy)`, `+` and `-`, each `<= 0` (scaled by
/// `m * (1 m/s)`). Linear in the impulse.
fn pivot_impulse_rows<T: Real>(b: &Biped<T>, imp: &[T]) -> [T; 2] {
    let mu = T::cst(b.model().run.friction);
    let scale = b.total_mass();
    [
        (imp[0] - mu * imp[1]) / scale,
        (-imp[0] - mu * imp[1]) / scale,
    ]
}

/// The largest angle (deg) between neighbouring directions (deg) around the circle: the
/// half-planes with these normals meet only at the origin when it is below 180.
fn largest_gap_deg(dirs: &[f64]) -> f64 {
    let mut sorted = dirs.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (first, last) = (sorted[0], sorted[sorted.len() - 1]);
    sorted
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(first + 360.0 - last, f64::max)
}

#[cfg(test)]
mod tests {
    use super::largest_gap_deg;

    #[test]
    fn largest_gap_around_the_circle() {
        // one cluster: the gap is the rest of the circle
        assert_eq!(
            largest_gap_deg(&[0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0]),
            300.0
        );
        // four directions a quarter apart (the rows admit only the origin)
        assert_eq!(
            largest_gap_deg(&[-90.0, 0.0, 90.0, 180.0, 0.0, 90.0, -90.0]),
            90.0
        );
        // the gap across +-180 counts
        assert_eq!(
            largest_gap_deg(&[170.0, -170.0, 175.0, -175.0, 180.0, 172.0, -172.0]),
            340.0
        );
        // the default model's heel strike (crossed optimum at 2.2 km/h): only at rest
        let g = largest_gap_deg(&[-113.01, -113.16, -113.14, -113.07, -178.11, 37.05, 90.0]);
        assert!((g - 150.06).abs() < 1e-9 && g < 180.0, "{g}");
    }
}
