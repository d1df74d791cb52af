//! The gait optimisation problem of SPEC §10 as an [`Nlp`]: minimise `C_W` subject to
//! `g(P) <= 0`, in the joint-space chart of SPEC §9 ("Conditioning": knee flexions instead
//! of hip positions at the step's ends, the rear knee's flexion instead of the rear foot
//! angle at the end of double support), with every variable scaled to O(1). The public,
//! paper-like parameters stay the interface: [`GaitProblem::params_from_chart`] and
//! [`GaitProblem::chart_from_params`] map between the two.

use super::gait1::{end_from_chart, Gait1Config};
use super::gait2::{ds_end_from_chart, heel_from_chart, rear_branch, Gait2Config};
use super::{initial::initial_guess, relabel, Gait, GaitEvaluation, GaitKind, KernelValues};
use crate::dynamics::Biped;
use crate::error::{check_finite, check_len, Error, Result};
use crate::interrupt::Interrupt;
use crate::kinematics::leg::FlexionBranch;
use crate::model::ModelParam;
use crate::scalar::{Dual, Real};
use serde::{Deserialize, Serialize};
use std::sync::{Mutex, OnceLock};

use nalgebra::{DMatrix, DVector};

use crate::optim::{
    fd, ConstraintKind, Derivatives, EvalError, FdOptions, Nlp, ResidualsResult, Values,
};

/// Chart variable names of gait 1.
pub const CHART1: [&str; 16] = [
    "q_shin1(T)",
    "theta1(T)",
    "theta2(T)",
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

/// Chart variable names of gait 2.
pub const CHART2: [&str; 30] = [
    "theta_rear(T_DS)",
    "q_shin1(T_DS)",
    "theta1(T_DS)",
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
    "q_shin1(T)",
    "theta1(T)",
    "theta2(T)",
    "q_trunk(T)",
    "q_foot2(T)",
    "qd_foot2(T)",
    "qd_shin1(T)",
    "qd_thigh1(T)",
    "qd_thigh2(T)",
    "qd_shin2(T)",
    "qd_trunk(T)",
];

/// How a [`GaitProblem`] computes its first derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DerivativeMethod {
    /// Exact, by forward-mode automatic differentiation through the kernel (dual numbers;
    /// factorisations and iterative solves differentiated by the implicit-function rule).
    #[default]
    Exact,
    /// Central finite differences of the `f64` kernel (the oracle the exact ones are tested
    /// against; kept for comparison).
    Fd,
}

impl std::fmt::Display for DerivativeMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DerivativeMethod::Exact => "exact",
            DerivativeMethod::Fd => "fd",
        })
    }
}

impl std::str::FromStr for DerivativeMethod {
    type Err = crate::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "exact" | "ad" => Ok(DerivativeMethod::Exact),
            "fd" => Ok(DerivativeMethod::Fd),
            _ => Err(crate::Error::UnknownOption {
                what: "derivatives".into(),
                value: s.chars().take(40).collect(),
                expected: "exact, fd".into(),
            }),
        }
    }
}

/// A gait as an NLP over scaled chart variables.
#[derive(Debug)]
pub struct GaitProblem {
    gait: Gait,
    derivatives: DerivativeMethod,
    scale: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    c_ref: f64,
    n_ineq: usize,
    n_res: usize,
    gauss_newton: bool,
    /// Residuals and their Jacobian at the last point differentiated (for Gauss-Newton).
    cache: Mutex<Option<ResidualCache>>,
    /// Constraint names (structural: the same at every point), made on first request.
    names: OnceLock<Vec<String>>,
    /// The caller's request to stop, seen by the SQP as [`Nlp::interrupted`].
    interrupt: Option<Interrupt>,
}

#[derive(Debug, Clone)]
struct ResidualCache {
    y: Vec<f64>,
    r: Vec<f64>,
    jr: DMatrix<f64>,
}

/// A gait evaluation's exact derivatives with respect to model parameters
/// ([`GaitProblem::model_sensitivity`]): `C_W`, the constraints and the residuals at fixed
/// chart values, each with its derivatives (one column per parameter, in `params` order).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSensitivity {
    /// The parameters, in column order.
    pub params: Vec<ModelParam>,
    /// `C_W` (as [`GaitEvaluation::criterion`]).
    pub criterion: f64,
    /// `d C_W / d p`.
    pub criterion_gradient: Vec<f64>,
    /// Constraint values (`<= 0` feasible).
    pub constraints: Vec<f64>,
    /// `d g / d p` (constraints × parameters).
    pub constraint_jacobian: DMatrix<f64>,
    /// Least-squares residuals (`C_W` is their squared norm).
    pub residuals: Vec<f64>,
    /// `d r / d p` (residuals × parameters).
    pub residual_jacobian: DMatrix<f64>,
}

impl Clone for GaitProblem {
    fn clone(&self) -> Self {
        GaitProblem {
            gait: self.gait.clone(),
            derivatives: self.derivatives,
            scale: self.scale.clone(),
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            c_ref: self.c_ref,
            n_ineq: self.n_ineq,
            n_res: self.n_res,
            gauss_newton: self.gauss_newton,
            cache: Mutex::new(None),
            names: self.names.clone(),
            interrupt: self.interrupt.clone(),
        }
    }
}

/// Public parameters of `gait` from chart values `z` (what
/// [`GaitProblem::params_from_chart`] gives, without a problem: the built-in start's
/// fallback, which cannot build one, uses it).
pub(crate) fn params_of_chart(gait: &Gait, z: &[f64]) -> Result<Vec<f64>> {
    check_len("chart", z, gait.n_params())?;
    // The configurations read the biped alone; the problem's fields are not used.
    let p = GaitProblemView;
    match gait.kind() {
        GaitKind::One => p.config1(gait.biped(), z)?.to_params(gait),
        GaitKind::Two => p.config2(gait.biped(), z)?.to_params(gait),
    }
}

/// The chart's configuration readers without a problem.
struct GaitProblemView;

impl GaitProblemView {
    /// The gait-1 configuration of chart values `z` (length checked by the caller).
    fn config1<T: Real>(&self, b: &Biped<T>, z: &[T]) -> Result<Gait1Config<T>> {
        let (end, d) = end_from_chart(b, z[0], z[1], z[2], z[3])?;
        Ok(Gait1Config {
            end,
            d,
            mid: arr(&z[4..10]),
            vn: arr(&z[10..16]),
        })
    }

    fn config2<T: Real>(&self, b: &Biped<T>, z: &[T]) -> Result<Gait2Config<T>> {
        let (ss_end, d) = heel_from_chart(b, z[19], z[20], z[21], z[22], z[23])?;
        // The double support starts from the relabelled heel-strike state: its rear leg is
        // the stance leg at the heel strike, whose knee flexion is theta1(T) (z[20]). The
        // rear leg stays on that side of the fold (maximum reach) through the double
        // support (SPEC §9; `ds.rear_knee_end_side` keeps the end flexion z[0] there): the
        // branch comes from the start, never from the end, so the first double-support
        // sample is the heel strike's pose and not its mirror.
        let (ts, _) = b.leg().max_reach();
        let branch = if z[20].re() >= ts {
            FlexionBranch::Flexed
        } else {
            FlexionBranch::Extended
        };
        let ds_end = ds_end_from_chart(b, z[1], z[2], z[3], z[0], d)?;
        Ok(Gait2Config {
            ss_end,
            d,
            ds_end,
            ds_vn: arr(&z[4..9]),
            t_ds: z[9],
            rx: arr(&z[10..13]),
            mid: arr(&z[13..19]),
            ss_vn: arr(&z[24..30]),
            branch: Some(branch),
            theta_rear: Some(z[0]),
        })
    }
}

/// The first `N` entries of `s` as an array.
fn arr<T: Real, const N: usize>(s: &[T]) -> [T; N] {
    let mut a = [T::zero(); N];
    a.copy_from_slice(&s[..N]);
    a
}

fn kind_of(name: &str) -> (f64, f64, f64) {
    // (scale, lower, upper) of a chart variable, from its name.
    if name.starts_with("qd") {
        (1.0, -20.0, 20.0)
    } else if name.starts_with("theta") {
        (0.1, 0.0, 100f64.to_radians())
    } else if name == "T_DS" {
        (0.05, super::gait2::MIN_T_DS, 1.0)
    } else if name == "d0" {
        (50.0, -2000.0, 2000.0)
    } else if name == "d1" {
        (500.0, -2e4, 2e4)
    } else if name == "d2" {
        (5000.0, -2e5, 2e5)
    } else {
        (0.1, -1.5, 1.5)
    }
}

impl GaitProblem {
    /// The problem of a gait; `C_W` is scaled by its value at the built-in start.
    pub fn new(gait: Gait) -> Result<Self> {
        let names: &[&str] = match gait.kind() {
            GaitKind::One => &CHART1,
            GaitKind::Two => &CHART2,
        };
        let lim = &gait.biped().model().run.limits;
        let mut scale = Vec::new();
        let mut lower = Vec::new();
        let mut upper = Vec::new();
        for n in names {
            let (s, mut l, mut u) = kind_of(n);
            if n.starts_with("theta") {
                l = lim.knee_min_deg.to_radians();
                u = lim.knee_max_deg.to_radians();
            }
            scale.push(s);
            lower.push(l);
            upper.push(u);
        }
        let mut p = GaitProblem {
            gait,
            derivatives: DerivativeMethod::default(),
            scale,
            lower,
            upper,
            c_ref: 1.0,
            n_ineq: 0,
            n_res: 0,
            gauss_newton: true,
            cache: Mutex::new(None),
            names: OnceLock::new(),
            interrupt: None,
        };
        let start = initial_guess(&p.gait)?;
        let z = p.chart_from_params(&start)?;
        let e = p.evaluate_chart(&z, false)?;
        p.c_ref = e.criterion.max(1.0);
        p.n_ineq = e.constraints.len();
        p.n_res = e.residuals.len();
        Ok(p)
    }

    /// The problem with its derivatives computed by `method` (default: exact).
    pub fn with_derivatives(mut self, method: DerivativeMethod) -> Self {
        self.derivatives = method;
        self
    }

    /// How the problem computes its derivatives.
    pub fn derivative_method(&self) -> DerivativeMethod {
        self.derivatives
    }

    /// The problem with an interruption flag the SQP checks once per iteration (None: it
    /// runs to its own end).
    pub fn with_interrupt(mut self, interrupt: Option<Interrupt>) -> Self {
        self.interrupt = interrupt;
        self
    }

    /// The interruption flag given by [`with_interrupt`](Self::with_interrupt).
    pub fn interrupt(&self) -> Option<&Interrupt> {
        self.interrupt.as_ref()
    }

    /// Offers (or not) the least-squares structure of `C_W` to the SQP, which then uses a
    /// Gauss–Newton Hessian for the objective (default: offered).
    pub fn with_gauss_newton(mut self, on: bool) -> Self {
        self.gauss_newton = on;
        self
    }

    /// `[f, g, r]` at scaled `y` into `v` (f = C_W / c_ref, r scaled so that f = |r|²).
    fn stacked(&self, y: &[f64], v: &mut DVector<f64>) -> std::result::Result<(), EvalError> {
        let z = self.from_scaled(y);
        let e = self
            .evaluate_chart(&z, false)
            .map_err(|e| EvalError::Undefined(e.to_string()))?;
        if e.constraints.len() != self.n_ineq || e.residuals.len() != self.n_res {
            return Err(EvalError::Undefined(
                "constraint or residual count changed".into(),
            ));
        }
        v[0] = e.criterion / self.c_ref;
        let s = 1.0 / self.c_ref.sqrt();
        for (i, g) in e.constraints.iter().enumerate() {
            v[1 + i] = *g;
        }
        for (i, r) in e.residuals.iter().enumerate() {
            v[1 + self.n_ineq + i] = r * s;
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(EvalError::NonFinite("gait evaluation"));
        }
        Ok(())
    }

    /// The exact Jacobian of `[f, g, r]` at scaled `y` and its values, in one pass of the
    /// kernel on dual numbers with one direction per variable.
    fn stacked_exact(
        &self,
        y: &[f64],
    ) -> std::result::Result<(DVector<f64>, DMatrix<f64>), EvalError> {
        match self.gait.kind() {
            GaitKind::One => self.stacked_dual::<{ CHART1.len() }>(y),
            GaitKind::Two => self.stacked_dual::<{ CHART2.len() }>(y),
        }
    }

    fn stacked_dual<const N: usize>(
        &self,
        y: &[f64],
    ) -> std::result::Result<(DVector<f64>, DMatrix<f64>), EvalError> {
        let n = self.scale.len();
        if n != N || y.len() != n {
            return Err(EvalError::Undefined(format!(
                "exact derivatives: {} variables, {N} directions",
                y.len()
            )));
        }
        // z_j = s_j y_j: tangent s_j e_j, so the tangents are derivatives in y.
        let z: Vec<Dual<N>> = (0..n)
            .map(|j| {
                let mut e = nalgebra::SVector::<f64, N>::zeros();
                e[j] = self.scale[j];
                Dual::new(y[j] * self.scale[j], num_dual::Derivative::some(e))
            })
            .collect();
        // The biped cast once per pass (its constants without tangents: a few microseconds
        // against the pass's milliseconds).
        let b = self.gait.biped().cast::<Dual<N>>(&[]);
        let e = self
            .kernel_chart(&b, &z)
            .map_err(|e| EvalError::Undefined(e.to_string()))?;
        if e.constraints.len() != self.n_ineq || e.residuals.len() != self.n_res {
            return Err(EvalError::Undefined(
                "constraint or residual count changed".into(),
            ));
        }
        let m = 1 + self.n_ineq + self.n_res;
        let mut v = DVector::zeros(m);
        let mut jac = DMatrix::zeros(m, n);
        let s = 1.0 / self.c_ref.sqrt();
        let mut put = |row: usize, x: &Dual<N>, scale: f64| {
            v[row] = x.re * scale;
            if let Some(t) = &x.eps.0 {
                for j in 0..n {
                    jac[(row, j)] = t[j] * scale;
                }
            }
        };
        put(0, &e.criterion, 1.0 / self.c_ref);
        for (i, g) in e.constraints.iter().enumerate() {
            put(1 + i, g, 1.0);
        }
        for (i, r) in e.residuals.iter().enumerate() {
            put(1 + self.n_ineq + i, r, s);
        }
        // `f = C_W / c_ref` exactly as the f64 evaluation computes it.
        v[0] = e.criterion.re / self.c_ref;
        if v.iter().chain(jac.iter()).any(|x| !x.is_finite()) {
            return Err(EvalError::NonFinite("gait derivatives"));
        }
        Ok((v, jac))
    }

    /// One derivative pass (exact, or finite differences) for the gradient, the constraint
    /// Jacobian and the residual Jacobian; caches the residual part for [`Nlp::residuals`].
    fn differentiate(
        &self,
        y: &[f64],
        opts: &FdOptions,
    ) -> std::result::Result<DMatrix<f64>, EvalError> {
        let m = 1 + self.n_ineq + self.n_res;
        let (v, jac) = match self.derivatives {
            DerivativeMethod::Exact => self.stacked_exact(y)?,
            DerivativeMethod::Fd => {
                let jac = fd::jacobian(|z, v| self.stacked(z, v), y, m, opts)?;
                let mut v = DVector::zeros(m);
                self.stacked(y, &mut v)?;
                (v, jac)
            }
        };
        let r: Vec<f64> = v
            .rows(1 + self.n_ineq, self.n_res)
            .iter()
            .copied()
            .collect();
        let jr = jac.rows(1 + self.n_ineq, self.n_res).into_owned();
        if let Ok(mut c) = self.cache.lock() {
            *c = Some(ResidualCache {
                y: y.to_vec(),
                r,
                jr,
            });
        }
        Ok(jac)
    }

    /// The same problem (chart, scaling, bounds, `C_W`'s scale, constraint layout) on another
    /// model of the same knee kind, at the same speed and on the same grid: a co-design's
    /// changed linkage ([`crate::codesign`]) evaluates every speed's chart on the changed
    /// robot with the scaling of the start, so its variables keep their meaning.
    pub fn for_model(&self, model: &crate::model::Model) -> Result<GaitProblem> {
        let own = self.gait.biped().model();
        if model.knee.kind != own.knee.kind || model.run.limits != own.run.limits {
            return Err(Error::invalid(
                "model",
                f64::NAN,
                "a problem moves to a model of the same knee kind and joint limits only",
            ));
        }
        let s = self.gait.settings();
        let gait = Gait::new(model, self.gait.kind(), s.speed)?
            .with_samples(s.samples_ss, s.samples_ds)?;
        let mut p = self.clone();
        p.gait = gait;
        Ok(p)
    }

    /// The gait.
    pub fn gait(&self) -> &Gait {
        &self.gait
    }

    /// Chart variable names.
    pub fn chart_names(&self) -> &'static [&'static str] {
        match self.gait.kind() {
            GaitKind::One => &CHART1,
            GaitKind::Two => &CHART2,
        }
    }

    /// The objective's scale (`f = C_W / c_ref`).
    pub fn criterion_scale(&self) -> f64 {
        self.c_ref
    }

    /// Scaled variables from chart values.
    pub fn to_scaled(&self, z: &[f64]) -> Vec<f64> {
        z.iter().zip(&self.scale).map(|(v, s)| v / s).collect()
    }

    /// Chart values from scaled variables.
    pub fn from_scaled(&self, y: &[f64]) -> Vec<f64> {
        y.iter().zip(&self.scale).map(|(v, s)| v * s).collect()
    }

    /// Chart values from public parameters.
    pub fn chart_from_params(&self, p: &[f64]) -> Result<Vec<f64>> {
        let g = &self.gait;
        check_len("params", p, g.n_params())?;
        check_finite("params", p)?;
        let b = g.biped();
        match g.kind() {
            GaitKind::One => {
                let c = Gait1Config::from_params(g, p)?;
                let e = c.end;
                let mut z = vec![e[1], e[2] - e[1], e[3] - e[4], e[5]];
                z.extend_from_slice(&c.mid);
                z.extend_from_slice(&c.vn);
                Ok(z)
            }
            GaitKind::Two => {
                let c = Gait2Config::from_params(g, p)?;
                let pre = b.complete_single_support(&c.ss_end, &[0.0; 6], &[0.0; 6])?;
                let x0 = relabel(b, &pre.x, c.d);
                let branch = rear_branch(g, b.flexions(&x0)[1]);
                let ds = [0.0, c.ds_end[0], c.ds_end[1], c.ds_end[2], c.ds_end[3]];
                let x_ds = b
                    .complete_double_support(&ds, &[0.0; 5], &[0.0; 5], c.d, branch)?
                    .x;
                let mut z = vec![
                    b.flexions(&x_ds)[1],
                    c.ds_end[1],
                    c.ds_end[2] - c.ds_end[1],
                    c.ds_end[3],
                ];
                z.extend_from_slice(&c.ds_vn);
                z.push(c.t_ds);
                z.extend_from_slice(&c.rx);
                z.extend_from_slice(&c.mid);
                let e = c.ss_end;
                z.extend_from_slice(&[e[1], e[2] - e[1], e[3] - e[4], e[5], e[0]]);
                z.extend_from_slice(&c.ss_vn);
                Ok(z)
            }
        }
    }

    fn config1<T: Real>(&self, b: &Biped<T>, z: &[T]) -> Result<Gait1Config<T>> {
        GaitProblemView.config1(b, z)
    }

    fn config2<T: Real>(&self, b: &Biped<T>, z: &[T]) -> Result<Gait2Config<T>> {
        GaitProblemView.config2(b, z)
    }

    /// The kernel's `(C_W, constraints, residuals)` at chart values `z` on any scalar (no
    /// record): on dual numbers, with their exact derivatives.
    fn kernel_chart<T: Real>(&self, b: &Biped<T>, z: &[T]) -> Result<KernelValues<T>> {
        let g = &self.gait;
        check_len("chart", z, g.n_params())?;
        check_finite("chart", &crate::scalar::re_vec(z))?;
        match g.kind() {
            GaitKind::One => super::gait1::evaluate_kernel(g, b, &self.config1(b, z)?),
            GaitKind::Two => super::gait2::evaluate_kernel(g, b, &self.config2(b, z)?),
        }
    }

    /// Public parameters from chart values.
    pub fn params_from_chart(&self, z: &[f64]) -> Result<Vec<f64>> {
        params_of_chart(&self.gait, z)
    }

    /// Evaluates chart values (the record's parameters are the public ones).
    pub fn evaluate_chart(&self, z: &[f64], record: bool) -> Result<GaitEvaluation> {
        let g = &self.gait;
        check_len("chart", z, g.n_params())?;
        check_finite("chart", z)?;
        match g.kind() {
            GaitKind::One => {
                let c = self.config1(g.biped(), z)?;
                let p = if record { c.to_params(g)? } else { Vec::new() };
                super::gait1::evaluate_config(g, &c, p, record)
            }
            GaitKind::Two => {
                let c = self.config2(g.biped(), z)?;
                let p = if record { c.to_params(g)? } else { Vec::new() };
                super::gait2::evaluate_config(g, &c, p, record)
            }
        }
    }

    /// Unscaled bounds of the chart variables.
    pub fn chart_bounds(&self) -> (&[f64], &[f64]) {
        (&self.lower, &self.upper)
    }

    /// `C_W`, the constraints and the residuals at chart values `z` with their exact
    /// derivatives with respect to the model parameters `params` (at most
    /// [`ModelParam::ALL`]'s count, none twice; four-bar ones only for a four-bar knee),
    /// the chart held fixed: the same joint-space step (stance shin, flexions, trunk,
    /// mid-step angles, end velocities) on a changed robot, so a changed linkage moves the
    /// hip, the step length and every torque. One pass of the kernel on a biped cast with
    /// the parameters seeded ([`Biped::cast`]).
    pub fn model_sensitivity(&self, z: &[f64], params: &[ModelParam]) -> Result<ModelSensitivity> {
        const P: usize = ModelParam::ALL.len();
        if params.len() > P {
            return Err(Error::invalid(
                "params",
                params.len() as f64,
                format!("at most {P} model parameters"),
            ));
        }
        let four_bar = self.gait.biped().knee().four_bar().is_some();
        for (i, p) in params.iter().enumerate() {
            if params[..i].contains(p) {
                return Err(Error::invalid(p.name(), 0.0, "listed twice"));
            }
            if p.is_four_bar() && !four_bar {
                return Err(Error::invalid(
                    p.name(),
                    p.value(self.gait.biped().model()),
                    "a revolute knee has no four-bar to differentiate with respect to",
                ));
            }
        }
        let b = self.gait.biped().cast::<Dual<P>>(params);
        let zt: Vec<Dual<P>> = crate::scalar::lift_vec(z);
        let e = self.kernel_chart(&b, &zt)?;
        let k = params.len();
        let grad = |x: &Dual<P>| (0..k).map(|j| x.tangent(j)).collect::<Vec<f64>>();
        let jac = |v: &[Dual<P>]| DMatrix::from_fn(v.len(), k, |i, j| v[i].tangent(j));
        let out = ModelSensitivity {
            params: params.to_vec(),
            criterion: e.criterion.re(),
            criterion_gradient: grad(&e.criterion),
            constraints: crate::scalar::re_vec(&e.constraints),
            constraint_jacobian: jac(&e.constraints),
            residuals: crate::scalar::re_vec(&e.residuals),
            residual_jacobian: jac(&e.residuals),
        };
        if out
            .criterion_gradient
            .iter()
            .chain(out.constraint_jacobian.iter())
            .any(|v| !v.is_finite())
        {
            return Err(Error::NotFinite {
                what: "model-parameter derivatives".into(),
            });
        }
        Ok(out)
    }
}

impl Nlp for GaitProblem {
    fn n(&self) -> usize {
        self.scale.len()
    }

    fn interrupted(&self) -> bool {
        self.interrupt.as_ref().is_some_and(Interrupt::is_requested)
    }

    fn n_eq(&self) -> usize {
        0
    }

    fn n_ineq(&self) -> usize {
        self.n_ineq
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.to_scaled(&self.lower), self.to_scaled(&self.upper))
    }

    fn evaluate(&self, y: &[f64], out: &mut Values) -> std::result::Result<(), EvalError> {
        let z = self.from_scaled(y);
        let e = self
            .evaluate_chart(&z, false)
            .map_err(|e| EvalError::Undefined(e.to_string()))?;
        if e.constraints.len() != self.n_ineq {
            return Err(EvalError::Undefined(format!(
                "constraint count changed ({} vs {})",
                e.constraints.len(),
                self.n_ineq
            )));
        }
        out.f = e.criterion / self.c_ref;
        for (o, v) in out.ineq.iter_mut().zip(&e.constraints) {
            *o = *v;
        }
        if !out.is_finite() {
            return Err(EvalError::NonFinite("gait evaluation"));
        }
        Ok(())
    }

    fn derivatives(&self, y: &[f64], out: &mut Derivatives) -> std::result::Result<(), EvalError> {
        let jac = self.differentiate(y, &out.fd)?;
        for j in 0..self.n() {
            out.grad[j] = jac[(0, j)];
        }
        out.jac_ineq.copy_from(&jac.rows(1, self.n_ineq));
        Ok(())
    }

    fn residuals(&self, y: &[f64]) -> Option<ResidualsResult> {
        if !self.gauss_newton {
            return None;
        }
        if let Ok(c) = self.cache.lock() {
            if let Some(c) = c.as_ref().filter(|c| c.y == y) {
                return Some(Ok((c.r.clone(), c.jr.clone())));
            }
        }
        Some(self.differentiate(y, &FdOptions::default()).and_then(|_| {
            self.cache
                .lock()
                .ok()
                .and_then(|c| c.as_ref().map(|c| (c.r.clone(), c.jr.clone())))
                .ok_or(EvalError::Undefined("residual cache".into()))
        }))
    }

    fn constraint_name(&self, kind: ConstraintKind, i: usize) -> String {
        let names = self.names.get_or_init(|| {
            initial_guess(&self.gait)
                .and_then(|p| self.gait.constraint_names(&p))
                .map(|v| v.into_iter().map(|c| c.name).collect())
                .unwrap_or_default()
        });
        match (kind, names.get(i)) {
            (ConstraintKind::Inequality, Some(n)) => n.clone(),
            (ConstraintKind::Inequality, None) => format!("c_I[{i}]"),
            (ConstraintKind::Equality, _) => format!("c_E[{i}]"),
        }
    }

    fn variable_name(&self, j: usize) -> String {
        self.chart_names()
            .get(j)
            .map(|s| s.to_string())
            .unwrap_or_else(|| format!("z[{j}]"))
    }
}
