//! The co-design as one NLP ([`CodesignProblem`]): the four-bar's free lengths and every
//! speed's gait chart together, minimising the weighted mean of `C_W` over the speeds
//! under every gait's constraints and the linkage's ([`super::linkage`]).
//!
//! Variables: the free lengths in centimetres (`knee.a`.. `knee.d`, those whose bounds
//! differ), then each speed's scaled chart ([`GaitProblem`]'s variables, with the scaling
//! of the start linkage kept for every linkage). The bars' masses follow their lengths
//! (`mass_b = rho_b b`, `mass_d = rho_d d`). Derivatives are exact: the chart's from each
//! gait's dual pass, the lengths' from [`GaitProblem::model_sensitivity`] (lengths and bar
//! masses seeded, chained through the mass rule) and from the linkage rows on dual lengths.

use std::sync::{Arc, Mutex, OnceLock};

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::linkage::LinkageRules;
use crate::error::{Error, Result};
use crate::gait::problem::GaitProblem;
use crate::interrupt::Interrupt;
use crate::kinematics::fourbar::FourBar;
use crate::model::{Model, ModelParam};
use crate::optim::{ConstraintKind, Derivatives, EvalError, Nlp, ResidualsResult, Values};
use crate::scalar::{Dual, Real};

/// Scale of a length variable (m per unit): lengths are variables in centimetres.
pub const LENGTH_SCALE: f64 = 0.01;

/// The model parameters a length variable moves: the four lengths and the two bar masses,
/// the first six of [`ModelParam::ALL`].
const SEEDS: usize = 6;

/// The model `base` with four-bar lengths `l` and the bar masses of the mass rule `rho`
/// (kg/m of the `b` and `d` bars). Not validated.
pub fn model_with_lengths(base: &Model, l: [f64; 4], rho: [f64; 2]) -> Model {
    let mut m = base.clone();
    m.knee.a = l[0];
    m.knee.b = l[1];
    m.knee.c = l[2];
    m.knee.d = l[3];
    // The model's own length with its own rate keeps its mass bit for bit (0.3 / 0.035 *
    // 0.035 is not 0.3 in floating point, and a search is not blind to 5e-17 kg).
    let keep = |len: f64, mass: f64, l: f64, r: f64| {
        if l == len && r == mass / len {
            mass
        } else {
            r * l
        }
    };
    m.knee.mass_b = keep(base.knee.b, base.knee.mass_b, l[1], rho[0]);
    m.knee.mass_d = keep(base.knee.d, base.knee.mass_d, l[3], rho[1]);
    m
}

/// The per-speed problems of one set of lengths.
type ProblemsAt = Option<([f64; 4], Arc<Vec<GaitProblem>>)>;

#[derive(Debug)]
struct DerivCache {
    x: Vec<f64>,
    /// `[f, g, r]` at `x`.
    values: DVector<f64>,
    /// Their Jacobian.
    jac: DMatrix<f64>,
}

/// The co-design NLP (see the module docs).
#[derive(Debug)]
pub struct CodesignProblem {
    base: Model,
    start: [f64; 4],
    free: Vec<usize>,
    bounds: [[f64; 2]; 4],
    rho: [f64; 2],
    linkage: FourBar,
    rules: LinkageRules,
    templates: Vec<GaitProblem>,
    weights: Vec<f64>,
    c_ref: f64,
    offsets: Vec<usize>,
    n: usize,
    n_g: Vec<usize>,
    n_r: Vec<usize>,
    labels: Vec<String>,
    problems: Mutex<ProblemsAt>,
    deriv: Mutex<Option<DerivCache>>,
    names: OnceLock<Vec<String>>,
    interrupt: Option<Interrupt>,
}

impl CodesignProblem {
    /// The problem of `templates` (one [`GaitProblem`] per speed, all on `base`, whose knee
    /// lengths are the start), speed `labels` for names, `weights` (normalised here),
    /// length `bounds`, mass rule `rho` and linkage `rules`.
    pub fn new(
        base: &Model,
        templates: Vec<GaitProblem>,
        labels: Vec<String>,
        weights: &[f64],
        bounds: [[f64; 2]; 4],
        rho: [f64; 2],
        rules: LinkageRules,
    ) -> Result<Self> {
        if templates.is_empty() || templates.len() != weights.len() {
            return Err(Error::invalid(
                "weights",
                weights.len() as f64,
                "one weight per speed",
            ));
        }
        let total: f64 = weights.iter().sum();
        if weights.iter().any(|w| !w.is_finite() || *w < 0.0) || total <= 0.0 {
            return Err(Error::invalid(
                "weights",
                total,
                "weights must be finite, non-negative, and not all zero",
            ));
        }
        let weights: Vec<f64> = weights.iter().map(|w| w / total).collect();
        let k = &base.knee;
        let start = [k.a, k.b, k.c, k.d];
        let free: Vec<usize> = (0..4).filter(|&i| bounds[i][0] < bounds[i][1]).collect();
        let linkage = FourBar::from_params(k)?;
        let c_ref = templates
            .iter()
            .zip(&weights)
            .map(|(t, w)| w * t.criterion_scale())
            .sum::<f64>()
            .max(1e-12);
        let mut offsets = Vec::new();
        let mut n = free.len();
        let mut n_g = Vec::new();
        let mut n_r = Vec::new();
        for t in &templates {
            offsets.push(n);
            n += t.n();
            n_g.push(t.n_ineq());
            n_r.push(0);
        }
        let mut p = CodesignProblem {
            base: base.clone(),
            start,
            free,
            bounds,
            rho,
            linkage,
            rules,
            templates,
            weights,
            c_ref,
            offsets,
            n,
            n_g,
            n_r,
            labels,
            problems: Mutex::new(None),
            deriv: Mutex::new(None),
            names: OnceLock::new(),
            interrupt: None,
        };
        // Residual counts, from the start's charts' structure (fixed by the grid).
        for s in 0..p.templates.len() {
            let t = &p.templates[s];
            let e = crate::gait::initial::initial_guess(t.gait())
                .and_then(|q| t.chart_from_params(&q))
                .and_then(|z| t.evaluate_chart(&z, false))?;
            p.n_r[s] = e.residuals.len();
        }
        Ok(p)
    }

    /// The problem with an interruption flag (checked once per SQP iteration).
    pub fn with_interrupt(mut self, interrupt: Option<Interrupt>) -> Self {
        self.interrupt = interrupt;
        self
    }

    /// The per-speed problems at the start linkage.
    pub fn templates(&self) -> &[GaitProblem] {
        &self.templates
    }

    /// Indices (0..4 for `a..d`) of the free lengths, the first variables.
    pub fn free_lengths(&self) -> &[usize] {
        &self.free
    }

    /// The normalised weights of the speeds.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The linkage rules.
    pub fn rules(&self) -> &LinkageRules {
        &self.rules
    }

    /// The mass rule (kg/m of the `b` and `d` bars).
    pub fn mass_per_metre(&self) -> [f64; 2] {
        self.rho
    }

    /// The four lengths (m) of variables `x`.
    pub fn lengths(&self, x: &[f64]) -> [f64; 4] {
        let mut l = self.start;
        for (j, &i) in self.free.iter().enumerate() {
            l[i] = x[j] * LENGTH_SCALE;
        }
        l
    }

    /// The model of variables `x` (lengths and bar masses set).
    pub fn model(&self, x: &[f64]) -> Model {
        model_with_lengths(&self.base, self.lengths(x), self.rho)
    }

    /// Speed `s`'s chart values in `x`.
    pub fn chart(&self, x: &[f64], s: usize) -> Vec<f64> {
        let t = &self.templates[s];
        t.from_scaled(&x[self.offsets[s]..self.offsets[s] + t.n()])
    }

    /// Variables from lengths (m) and every speed's chart values.
    pub fn variables(&self, lengths: [f64; 4], charts: &[Vec<f64>]) -> Result<Vec<f64>> {
        if charts.len() != self.templates.len() {
            return Err(Error::invalid(
                "charts",
                charts.len() as f64,
                "one chart per speed",
            ));
        }
        let mut x: Vec<f64> = self
            .free
            .iter()
            .map(|&i| lengths[i] / LENGTH_SCALE)
            .collect();
        for (t, z) in self.templates.iter().zip(charts) {
            crate::error::check_len("chart", z, t.n())?;
            x.extend(t.to_scaled(z));
        }
        Ok(x)
    }

    /// The per-speed problems at lengths `l` (cached for the last lengths asked).
    pub fn problems_at(&self, l: [f64; 4]) -> Result<Arc<Vec<GaitProblem>>> {
        if let Ok(c) = self.problems.lock() {
            if let Some((cl, p)) = c.as_ref() {
                if *cl == l {
                    return Ok(p.clone());
                }
            }
        }
        let m = model_with_lengths(&self.base, l, self.rho);
        m.validate()?;
        let fb = FourBar::from_params(&m.knee)?;
        if fb.branch != self.linkage.branch {
            return Err(Error::invalid(
                "knee",
                fb.branch,
                "the linkage changed assembly branch",
            ));
        }
        let p: Vec<GaitProblem> = self
            .templates
            .iter()
            .map(|t| t.for_model(&m))
            .collect::<Result<_>>()?;
        let p = Arc::new(p);
        if let Ok(mut c) = self.problems.lock() {
            *c = Some((l, p.clone()));
        }
        Ok(p)
    }

    fn n_linkage(&self) -> usize {
        self.rules.rows(self.linkage.motor)
    }

    fn n_res(&self) -> usize {
        self.n_r.iter().sum()
    }

    /// Each speed's `C_W` at `x`, and the weighted mean.
    pub fn criteria(&self, x: &[f64]) -> Result<(Vec<f64>, f64)> {
        let probs = self.problems_at(self.lengths(x))?;
        let mut out = Vec::new();
        for (s, p) in probs.iter().enumerate() {
            let e = p.evaluate_chart(&self.chart(x, s), false)?;
            out.push(e.criterion);
        }
        let mean = out.iter().zip(&self.weights).map(|(c, w)| c * w).sum();
        Ok((out, mean))
    }

    /// `[f, g, r]` and their Jacobian at `x` (cached for the last point).
    fn differentiate(
        &self,
        x: &[f64],
    ) -> std::result::Result<(DVector<f64>, DMatrix<f64>), EvalError> {
        if let Ok(c) = self.deriv.lock() {
            if let Some(c) = c.as_ref().filter(|c| c.x == x) {
                return Ok((c.values.clone(), c.jac.clone()));
            }
        }
        let und = |e: Error| EvalError::Undefined(e.to_string());
        let l = self.lengths(x);
        let probs = self.problems_at(l).map_err(und)?;
        let n_ineq = self.n_ineq();
        let m = 1 + n_ineq + self.n_res();
        let mut v = DVector::zeros(m);
        let mut jac = DMatrix::zeros(m, self.n);
        // Per speed (in parallel, assembled in order).
        type Part = (
            f64,
            Vec<f64>,
            DMatrix<f64>,
            Vec<f64>,
            DMatrix<f64>,
            crate::gait::problem::ModelSensitivity,
            Vec<f64>,
        );
        let parts: Vec<std::result::Result<Part, EvalError>> = (0..probs.len())
            .into_par_iter()
            .map(|s| {
                let p = &probs[s];
                let y = &x[self.offsets[s]..self.offsets[s] + p.n()];
                let mut d = Derivatives::new(p.n(), 0, p.n_ineq());
                p.derivatives(y, &mut d)?;
                let mut vals = Values::new(0, p.n_ineq());
                p.evaluate(y, &mut vals)?;
                let (r, jr) = p
                    .residuals(y)
                    .unwrap_or(Err(EvalError::Undefined("residuals".into())))?;
                let z = p.from_scaled(y);
                let ms = p
                    .model_sensitivity(&z, &ModelParam::ALL[..SEEDS])
                    .map_err(und)?;
                Ok((
                    vals.f,
                    vals.ineq.iter().copied().collect(),
                    d.jac_ineq,
                    r,
                    jr,
                    ms,
                    d.grad.iter().copied().collect(),
                ))
            })
            .collect();
        // d X / d (free length j) through lengths and the mass rule, in variable units.
        let chain = |col: &dyn Fn(usize) -> f64, i: usize| -> f64 {
            let mut t = col(i);
            if i == 1 {
                t += self.rho[0] * col(4);
            }
            if i == 3 {
                t += self.rho[1] * col(5);
            }
            t * LENGTH_SCALE
        };
        let mut row_g = 1;
        let mut row_r = 1 + n_ineq;
        for (s, part) in parts.into_iter().enumerate() {
            let (f_s, g, jg, r, jr, ms, grad) = part?;
            let t = &self.templates[s];
            let cs = t.criterion_scale();
            let w = self.weights[s];
            let off = self.offsets[s];
            // f
            v[0] += w * f_s * cs / self.c_ref;
            for (j, gj) in grad.iter().enumerate() {
                jac[(0, off + j)] += w * gj * cs / self.c_ref;
            }
            for (jj, &i) in self.free.iter().enumerate() {
                jac[(0, jj)] += w / self.c_ref * chain(&|k| ms.criterion_gradient[k], i);
            }
            // g
            for (k, gk) in g.iter().enumerate() {
                v[row_g + k] = *gk;
                for j in 0..t.n() {
                    jac[(row_g + k, off + j)] = jg[(k, j)];
                }
                for (jj, &i) in self.free.iter().enumerate() {
                    jac[(row_g + k, jj)] = chain(&|c| ms.constraint_jacobian[(k, c)], i);
                }
            }
            row_g += g.len();
            // r (each gait's scaled residuals back to sqrt(C_W) units, then weighted)
            let rs = (w / self.c_ref).sqrt();
            let un = cs.sqrt();
            for (k, rk) in r.iter().enumerate() {
                v[row_r + k] = rs * un * rk;
                for j in 0..t.n() {
                    jac[(row_r + k, off + j)] = rs * un * jr[(k, j)];
                }
                for (jj, &i) in self.free.iter().enumerate() {
                    jac[(row_r + k, jj)] = rs * chain(&|c| ms.residual_jacobian[(k, c)], i);
                }
            }
            row_r += r.len();
        }
        // Linkage rows on dual lengths.
        let lin = self.linkage_dual(l).map_err(und)?;
        for (k, d) in lin.iter().enumerate() {
            v[row_g + k] = d.re();
            for (jj, &i) in self.free.iter().enumerate() {
                jac[(row_g + k, jj)] = d.tangent(i) * LENGTH_SCALE;
            }
        }
        if v.iter().chain(jac.iter()).any(|x| !x.is_finite()) {
            return Err(EvalError::NonFinite("co-design derivatives"));
        }
        if let Ok(mut c) = self.deriv.lock() {
            *c = Some(DerivCache {
                x: x.to_vec(),
                values: v.clone(),
                jac: jac.clone(),
            });
        }
        Ok((v, jac))
    }

    fn linkage_dual(&self, l: [f64; 4]) -> Result<Vec<Dual<4>>> {
        let seeded: [Dual<4>; 4] = std::array::from_fn(|i| {
            let mut e = nalgebra::SVector::<f64, 4>::zeros();
            e[i] = 1.0;
            Dual::new(l[i], num_dual::Derivative::some(e))
        });
        self.rules.values(&self.linkage.with_lengths(seeded))
    }

    /// The linkage rows at lengths `l` (`<= 0` feasible).
    pub fn linkage_values(&self, l: [f64; 4]) -> Result<Vec<f64>> {
        self.rules.values(&self.linkage.with_lengths(l))
    }

    /// The length bounds (m).
    pub fn length_bounds(&self) -> [[f64; 2]; 4] {
        self.bounds
    }
}

impl Nlp for CodesignProblem {
    fn n(&self) -> usize {
        self.n
    }

    fn n_eq(&self) -> usize {
        0
    }

    fn n_ineq(&self) -> usize {
        self.n_g.iter().sum::<usize>() + self.n_linkage()
    }

    fn interrupted(&self) -> bool {
        self.interrupt.as_ref().is_some_and(Interrupt::is_requested)
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo: Vec<f64> = self
            .free
            .iter()
            .map(|&i| self.bounds[i][0] / LENGTH_SCALE)
            .collect();
        let mut hi: Vec<f64> = self
            .free
            .iter()
            .map(|&i| self.bounds[i][1] / LENGTH_SCALE)
            .collect();
        for t in &self.templates {
            let (l, u) = t.bounds();
            lo.extend(l);
            hi.extend(u);
        }
        (lo, hi)
    }

    fn evaluate(&self, x: &[f64], out: &mut Values) -> std::result::Result<(), EvalError> {
        let und = |e: Error| EvalError::Undefined(e.to_string());
        let l = self.lengths(x);
        let probs = self.problems_at(l).map_err(und)?;
        let mut f = 0.0;
        let mut row = 0;
        for (s, p) in probs.iter().enumerate() {
            let y = &x[self.offsets[s]..self.offsets[s] + p.n()];
            let mut vals = Values::new(0, p.n_ineq());
            p.evaluate(y, &mut vals)?;
            f += self.weights[s] * vals.f * p.criterion_scale() / self.c_ref;
            for g in vals.ineq.iter() {
                out.ineq[row] = *g;
                row += 1;
            }
        }
        for g in self.linkage_values(l).map_err(und)? {
            out.ineq[row] = g;
            row += 1;
        }
        out.f = f;
        if !out.is_finite() {
            return Err(EvalError::NonFinite("co-design evaluation"));
        }
        Ok(())
    }

    fn derivatives(&self, x: &[f64], out: &mut Derivatives) -> std::result::Result<(), EvalError> {
        let (_, jac) = self.differentiate(x)?;
        for j in 0..self.n {
            out.grad[j] = jac[(0, j)];
        }
        out.jac_ineq.copy_from(&jac.rows(1, self.n_ineq()));
        Ok(())
    }

    fn residuals(&self, x: &[f64]) -> Option<ResidualsResult> {
        Some(self.differentiate(x).map(|(v, jac)| {
            let k = 1 + self.n_ineq();
            let nr = self.n_res();
            (
                v.rows(k, nr).iter().copied().collect(),
                jac.rows(k, nr).into_owned(),
            )
        }))
    }

    fn constraint_name(&self, kind: ConstraintKind, i: usize) -> String {
        let names = self.names.get_or_init(|| {
            let mut out = Vec::new();
            for (s, t) in self.templates.iter().enumerate() {
                for k in 0..t.n_ineq() {
                    out.push(format!(
                        "{} {}",
                        self.labels[s],
                        t.constraint_name(ConstraintKind::Inequality, k)
                    ));
                }
            }
            out.extend(self.rules.names(self.linkage.motor));
            out
        });
        match (kind, names.get(i)) {
            (ConstraintKind::Inequality, Some(n)) => n.clone(),
            (ConstraintKind::Inequality, None) => format!("c_I[{i}]"),
            (ConstraintKind::Equality, _) => format!("c_E[{i}]"),
        }
    }

    fn variable_name(&self, j: usize) -> String {
        if j < self.free.len() {
            return ModelParam::LENGTHS[self.free[j]].name().to_string();
        }
        for (s, t) in self.templates.iter().enumerate().rev() {
            if j >= self.offsets[s] {
                return format!(
                    "{} {}",
                    self.labels[s],
                    t.variable_name(j - self.offsets[s])
                );
            }
        }
        format!("x[{j}]")
    }
}
