//! Gait 1 (paper Fig. 10, SPEC §9): single support on the flat foot of leg 1, then a
//! flat-foot impact of the swing foot with the stance foot taking off. The six single-support
//! coordinates are clamped cubic splines with knots `0, T/2, T`; the start of the step is
//! the relabelled state after the impact that ends it, so the gait is cyclic by
//! construction.
//!
//! Parameters (16, paper Eq. (37)): `[x_h(T), y_h(T), d, q_trunk(T), q6(T/2) (6),
//! q̇6(T) (6)]`, with `(x_h, y_h)` the hip relative to the stance ankle, `d` the step
//! length ankle to ankle, and the end configuration following by the legs' inverse
//! kinematics (flexions: the smaller non-negative one, SPEC §9).

use super::spline::{simpson_weights, CubicSpline};
use super::{relabel, ss_coords, At, Ctx, Gait, GaitEvaluation, GaitImpact, GaitRecord};
use crate::dynamics::chain::Trig;
use crate::dynamics::{Biped, Contact, State};
use crate::error::{Error, Result};
use crate::kinematics::leg::FlexionBranch;
use crate::math::{lift2, Vec2, V2};
use crate::scalar::Real;

/// Parameter names of gait 1.
pub const PARAM_NAMES: [&str; 16] = [
    "x_h(T)",
    "y_h(T)",
    "d",
    "q_trunk(T)",
    "q_foot2(T/2)",
    "q_shin1(T/2)",
    "q_thigh1(T/2)",
    "q_thigh2(T/2)",
    "q_shin2(T/2)",
    "q_trunk(T/2)",
    "qd_foot2(T)",
    "qd_shin1(T)",
    "qd_thigh1(T)",
    "qd_thigh2(T)",
    "qd_shin2(T)",
    "qd_trunk(T)",
];

/// The end configuration of a step with both feet flat: the hip at `(x_h, y_h)` from the
/// stance ankle, the swing ankle `d` ahead, the trunk at `q_trunk`; returns the six
/// single-support coordinates.
pub fn end_configuration_flat<T: Real>(
    b: &Biped<T>,
    x_h: T,
    y_h: T,
    d: T,
    q_trunk: T,
) -> Result<[T; 6]> {
    let hp = b.model().foot.ankle_height;
    let hip = V2::new(x_h, y_h + T::cst(hp));
    let leg = b.leg();
    let (qs1, qt1) = leg.inverse(
        hip,
        lift2(&Vec2::new(0.0, hp)),
        FlexionBranch::SmallestNonNegative,
    )?;
    let (qs2, qt2) = leg.inverse(
        hip,
        V2::new(d, T::cst(hp)),
        FlexionBranch::SmallestNonNegative,
    )?;
    Ok([T::zero(), qs1, qt1, qt2, qs2, q_trunk])
}

/// Samples a single-support phase on `[t0, t0 + dur]` (splines through `start`, `mid`,
/// `end` with end velocities `v0`, `vn`): inverse dynamics, constraints, record. Returns
/// `int sum Gamma² dt` and the state at the end.
#[allow(clippy::too_many_arguments)]
pub(crate) fn single_support_phase<T: Real>(
    ctx: &mut Ctx<T>,
    t0: T,
    dur: T,
    start: &[T; 6],
    mid: &[T],
    end: &[T; 6],
    v0: &[T; 6],
    vn: &[T],
) -> Result<(T, State<T>)> {
    let gait = ctx.gait;
    let b = ctx.biped;
    let n = gait.settings().samples_ss;
    let c = T::cst;
    let knots = [t0, t0 + c(0.5) * dur, t0 + dur];
    let splines: Vec<CubicSpline<T>> = (0..6)
        .map(|i| CubicSpline::new(&knots, &[start[i], mid[i], end[i]], v0[i], vn[i]))
        .collect::<Result<_>>()?;
    let w = simpson_weights(n, dur / c(n as f64));
    let m = b.model();
    let f = &m.foot;
    let weight = b.total_mass() * c(m.gravity);
    let mu = c(m.run.friction);
    let clearance = c(m.run.clearance);
    let edge = gait.clearance_edge();
    let mut integral = T::zero();
    let mut last = None;
    let point = |t: T| -> [[T; 6]; 3] {
        let z = T::zero();
        let (mut q, mut qd, mut qdd) = ([z; 6], [z; 6], [z; 6]);
        let basis = splines[0].basis(t);
        for i in 0..6 {
            let e = splines[i].eval_with(&basis);
            q[i] = e[0];
            qd[i] = e[1];
            qdd[i] = e[2];
        }
        [q, qd, qdd]
    };
    // The samples (quadrature, record), then the points between them that the gait's
    // refinement adds ([`super::Refinement`]): the same rows, no quadrature weight.
    let extra = &gait.settings().between_ss;
    let points = (0..=n)
        .map(|k| (At::Sample(k), t0 + dur * c(k as f64) / c(n as f64)))
        .chain(
            extra
                .iter()
                .map(|&u| (At::Between(u * n as f64), t0 + dur * c(u))),
        );
    for (at, t) in points {
        let [q, qd, qdd] = point(t);
        let s = b.complete_single_support(&q, &qd, &qdd)?;
        let fr = b.inverse_dynamics_single_support(&s.x, &s.xd, &s.xdd, &mut ctx.data)?;
        let speeds = ctx.joint_speeds(&s.xd);
        let [fx, fy, mc] = fr.reaction;
        let sink = &mut ctx.sink;
        sink.push((fx - mu * fy) / weight, "ss", t, || {
            format!("ss.friction+[{at}]")
        });
        sink.push((-fx - mu * fy) / weight, "ss", t, || {
            format!("ss.friction-[{at}]")
        });
        // CoP inside the foot, multiplied by fy (>= 0 by the friction pair).
        sink.push(
            (mc - c(f.length - f.heel_to_ankle) * fy) / (weight * c(f.length)),
            "ss",
            t,
            || format!("ss.zmp_toe[{at}]"),
        );
        sink.push(
            (c(-f.heel_to_ankle) * fy - mc) / (weight * c(f.length)),
            "ss",
            t,
            || format!("ss.zmp_heel[{at}]"),
        );
        if at.interior(n) {
            // the clearance over [edge, 1 - edge] of the phase, the ground outside it
            let u = at.position() / n as f64;
            let inside = u >= edge * (1.0 - 1e-12) && u <= 1.0 - edge * (1.0 - 1e-12);
            let height = if inside { clearance } else { T::zero() };
            let lp = b.leg_points(1);
            let (hy, ty) = (lp.heel.position(&s.x).y, lp.toe.position(&s.x).y);
            sink.push(height - hy, "ss", t, || format!("ss.clearance_heel2[{at}]"));
            sink.push(height - ty, "ss", t, || format!("ss.clearance_toe2[{at}]"));
        }
        ctx.joint_constraints("ss", t, at, &s.x, &fr.torques, &speeds)?;
        let At::Sample(k) = at else {
            continue;
        };
        integral += ctx.quadrature(w[k], &fr.torques);
        ctx.record(
            t,
            "ss",
            &s,
            fr.torques,
            speeds,
            &fr.reaction,
            Some(fr.zmp_x),
        );
        last = Some(s);
    }
    let last = last.ok_or_else(|| Error::invalid("samples_ss", 0.0, "no samples"))?;
    Ok((integral, last))
}

/// Pushes the constraints of a flat-foot impulse (friction cone, CoP under the foot).
pub(crate) fn flat_impulse_constraints<T: Real>(
    ctx: &mut Ctx<T>,
    phase: &'static str,
    t: T,
    tag: &str,
    imp: &[T],
) {
    let [fp, fm, toe, heel] = flat_impulse_rows(ctx.biped, imp);
    let sink = &mut ctx.sink;
    sink.push(fp, phase, t, || format!("{phase}.{tag}_friction+"));
    sink.push(fm, phase, t, || format!("{phase}.{tag}_friction-"));
    sink.push(toe, phase, t, || format!("{phase}.{tag}_cop_toe"));
    sink.push(heel, phase, t, || format!("{phase}.{tag}_cop_heel"));
}

/// The rows of a flat-foot impulse `(ix, iy, c)`, each `<= 0`: friction `+`, `-`, CoP
/// behind the toe, CoP ahead of the heel (impulses scaled by `m * (1 m/s)`, the CoP rows
/// also by the foot's length). Linear in the impulse.
pub(crate) fn flat_impulse_rows<T: Real>(b: &Biped<T>, imp: &[T]) -> [T; 4] {
    let m = b.model();
    let f = &m.foot;
    let k = T::cst;
    let mu = k(m.run.friction);
    let scale = b.total_mass();
    let (ix, iy, c) = (imp[0], imp[1], imp[2]);
    [
        (ix - mu * iy) / scale,
        (-ix - mu * iy) / scale,
        (c - k(f.length - f.heel_to_ankle) * iy) / (b.total_mass() * k(f.length)),
        (k(-f.heel_to_ankle) * iy - c) / (b.total_mass() * k(f.length)),
    ]
}

/// A gait-1 step in configuration form: the end configuration (both feet flat), step
/// length, mid-step configuration and end velocities.
#[derive(Debug, Clone, PartialEq)]
pub struct Gait1Config<T: Real = f64> {
    /// Six single-support coordinates at `T` (`q_foot2 = 0`).
    pub end: [T; 6],
    /// Step length, ankle to ankle (m).
    pub d: T,
    /// Configuration at `T/2`.
    pub mid: [T; 6],
    /// Velocities at `T⁻`.
    pub vn: [T; 6],
}

/// The joint-space chart of the end configuration (SPEC §9, "Conditioning"): stance shin
/// angle, both knee flexions and the trunk angle at `T`. Returns the configuration and the
/// step length.
pub fn end_from_chart<T: Real>(
    b: &Biped<T>,
    q_shin1: T,
    theta1: T,
    theta2: T,
    q_trunk: T,
) -> Result<([T; 6], T)> {
    let hp = b.model().foot.ankle_height;
    let leg = b.leg();
    let (w1, _, _) = leg.hip_to_ankle(theta1)?;
    let hip = lift2::<T>(&Vec2::new(0.0, hp)) - crate::math::rotate(q_shin1, &w1);
    let (w2, _, _) = leg.hip_to_ankle(theta2)?;
    let l2 = w2.norm();
    let h = hip.y - T::cst(hp);
    if h.re() > l2.re() || h.re() <= 0.0 {
        return Err(Error::OutOfReach {
            what: "swing leg length at the end of the step".into(),
            value: h.re(),
            lo: 0.0,
            hi: l2.re(),
        });
    }
    let ankle2 = hip + V2::new((l2 * l2 - h * h).sqrt(), -h);
    let q_shin2 = crate::math::wrap_angle(
        crate::math::angle_of_v(&(ankle2 - hip)) - crate::math::angle_of_v(&w2),
    );
    Ok((
        [
            T::zero(),
            q_shin1,
            q_shin1 + theta1,
            q_shin2 + theta2,
            q_shin2,
            q_trunk,
        ],
        ankle2.x,
    ))
}

impl Gait1Config {
    /// From the public parameters (inverse kinematics, smaller non-negative flexions).
    pub fn from_params(gait: &Gait, p: &[f64]) -> Result<Self> {
        let d = p[2];
        if d <= 0.0 {
            return Err(Error::invalid("d", d, "the step length must be positive"));
        }
        let end = end_configuration_flat(gait.biped(), p[0], p[1], d, p[3])?;
        Ok(Gait1Config {
            end,
            d,
            mid: p[4..10].try_into().unwrap_or([0.0; 6]),
            vn: p[10..16].try_into().unwrap_or([0.0; 6]),
        })
    }

    /// The public parameters of this configuration.
    pub fn to_params(&self, gait: &Gait) -> Result<Vec<f64>> {
        let b = gait.biped();
        let x = b
            .complete_single_support(&self.end, &[0.0; 6], &[0.0; 6])?
            .x;
        let hp = b.model().foot.ankle_height;
        let lay = b.layout();
        let mut p = vec![x[lay.hip_x], x[lay.hip_y] - hp, self.d, self.end[5]];
        p.extend_from_slice(&self.mid);
        p.extend_from_slice(&self.vn);
        Ok(p)
    }
}

/// Evaluates gait 1 from its public parameters.
pub(crate) fn evaluate(gait: &Gait, p: &[f64], record: bool) -> Result<GaitEvaluation> {
    let cfg = Gait1Config::from_params(gait, p)?;
    evaluate_config(gait, &cfg, p.to_vec(), record)
}

/// The step of a gait-1 configuration on the kernel's scalar: samples into `ctx`
/// (constraints, torques, record), returns `(C_W, the impact's pre-impact state, the
/// impact)`.
fn step<T: Real>(
    gait: &Gait,
    cfg: &Gait1Config<T>,
    ctx: &mut Ctx<T>,
) -> Result<(T, State<T>, crate::impact::Impact<T>)> {
    let b = ctx.biped;
    let d = cfg.d;
    if d.re().is_nan() || d.re() <= 0.0 {
        return Err(Error::invalid(
            "d",
            d.re(),
            "the step length must be positive",
        ));
    }
    let dur = d / T::cst(gait.settings().speed);
    let (end, mid, vn) = (&cfg.end, &cfg.mid, &cfg.vn);
    let z = [T::zero(); 6];
    // The impact at T, from the end configuration and velocity.
    let pre = b.complete_single_support(end, vn, &z)?;
    let imp = b.impact(
        &pre.x,
        &pre.xd,
        &[Contact::Flat(1)],
        &[Contact::Flat(0)],
        &mut ctx.data,
    )?;
    // The step starts from the relabelled post-impact state.
    let x0 = relabel(b, &pre.x, d);
    let xd0 = relabel(b, &imp.xd_plus, T::zero());
    let start = ss_coords(b, &x0);
    let v0 = ss_coords(b, &xd0);
    let (integral, _) = single_support_phase(ctx, T::zero(), dur, &start, mid, end, &v0, vn)?;
    // Impact constraints.
    flat_impulse_constraints(ctx, "impact", dur, "flat", &imp.contacts[0].impulse);
    let [[h1, t1], _] = imp.foot_vy_plus;
    ctx.sink
        .push(-h1, "impact", dur, || "impact.heel1_leaves_up".into());
    ctx.sink
        .push(-t1, "impact", dur, || "impact.toe1_leaves_up".into());
    let approach = b.leg_points(1).sole.velocity(&Trig::new(&pre.x), &pre.xd).y;
    ctx.sink
        .push(approach, "impact", dur, || "impact.foot2_approaches".into());
    Ok((integral / d, pre, imp))
}

/// `(C_W, constraints, residuals)` of a gait-1 configuration on the kernel's scalar (no
/// record): with dual numbers, their exact derivatives.
pub(crate) fn evaluate_kernel<T: Real>(
    gait: &Gait,
    biped: &Biped<T>,
    cfg: &Gait1Config<T>,
) -> Result<super::KernelValues<T>> {
    let mut ctx = Ctx::new(gait, biped, false);
    let (criterion, _, _) = step(gait, cfg, &mut ctx)?;
    Ok(super::KernelValues {
        criterion,
        residuals: ctx.residuals(cfg.d),
        constraints: ctx.sink.values,
    })
}

/// Evaluates a gait-1 configuration (`params`: its public parameters, for the record).
/// The record carries the check on the finer grid and the step's physics
/// ([`super::physics`]).
pub fn evaluate_config(
    gait: &Gait,
    cfg: &Gait1Config,
    params: Vec<f64>,
    record: bool,
) -> Result<GaitEvaluation> {
    evaluate_config_checked(gait, cfg, params, record, true)
}

/// [`evaluate_config`], the record's finer-grid check and physics only when `check`.
fn evaluate_config_checked(
    gait: &Gait,
    cfg: &Gait1Config,
    params: Vec<f64>,
    record: bool,
    check: bool,
) -> Result<GaitEvaluation> {
    let b = gait.biped();
    let d = cfg.d;
    let mut ctx = Ctx::new(gait, b, record);
    let (criterion, pre, imp) = step(gait, cfg, &mut ctx)?;
    let dur = d / gait.settings().speed;
    let constraints = std::mem::take(&mut ctx.sink.values);
    let residuals = ctx.residuals(d);
    let record = if record {
        let max_violation = super::max_value(&constraints);

        let mut r = GaitRecord {
            gait: 1,
            knee: b.knee().kind().to_string(),
            speed: gait.settings().speed,
            step_length: d,
            duration: dur,
            duration_ds: 0.0,
            duration_ss: dur,
            criterion,
            criterion_ds: 0.0,
            criterion_ss: criterion,
            params: params.clone(),
            param_names: PARAM_NAMES.iter().map(|s| s.to_string()).collect(),
            samples: ctx.samples.take().unwrap_or_default(),
            impacts: vec![GaitImpact {
                name: "flat",
                t: dur,
                x: pre.x.clone(),
                xd_minus: pre.xd.clone(),
                impact: imp,
            }],
            constraints: constraints.clone(),
            constraint_info: ctx.sink.info.take().unwrap_or_default(),
            max_violation,
            max_violation_fine: f64::NAN,
            fine_grid_error: None,
            heel_strike_cone: None,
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
