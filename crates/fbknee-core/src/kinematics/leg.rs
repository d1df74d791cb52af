//! A leg's geometry as a function of its knee flexion, and its inverse kinematics.
//!
//! In the shin frame (origin K_s), the ankle is at `(0, -L_shin)` and the hip at
//! `K_t(theta) + L_thigh v(theta)`, so the vector hip → ankle is
//! `w(theta) = (0, -L_shin) - K_t(theta) - L_thigh v(theta)`, and the leg length
//! `|w(theta)|` depends on the flexion alone. It is maximal at the flexion of maximum reach
//! `theta*` (≈ +0.32° for the crossed Table-1 knee, ≈ +8.0° for the open one, 0 for a
//! revolute knee); a shorter length is met by two flexions, one each side of `theta*`.

use serde::{Deserialize, Serialize};

use super::knee::Knee;
use crate::error::{Error, Result};
use crate::math::{angle_of_v, v, V2};
use crate::model::Model;
use crate::scalar::Real;

/// Which of the two flexions meeting a leg length to take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlexionBranch {
    /// The flexion at or below `theta*` (towards hyper-extension).
    Extended,
    /// The flexion at or above `theta*` (the knee bent forward).
    Flexed,
    /// The smaller non-negative of the two (SPEC §9: the meaning of the paper's hip
    /// parameters): `Extended` if its flexion is `>= 0`, else `Flexed`.
    SmallestNonNegative,
}

/// One leg: the knee and the two segment lengths, of the kernel's scalar (`f64` from a
/// model, or cast, see [`LegGeometry::map`]); the flexion of maximum reach and the search
/// bracket are the `f64` leg's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry<T: Real = f64> {
    /// The knee.
    pub knee: Knee<T>,
    /// Shin length ankle → K_s.
    pub shin: T,
    /// Thigh length K_t → hip.
    pub thigh: T,
    theta_star: f64,
    /// `theta_star` on the scalar `T`: with the tangents of the argmax of the leg length
    /// when the leg's constants carry some ([`LegGeometry::with_lifted_reach`]).
    theta_star_t: T,
    reach: f64,
    /// Bracket of flexions searched by the inverse kinematics.
    range: (f64, f64),
}

impl LegGeometry {
    /// The leg of a model.
    pub fn new(model: &Model) -> Result<Self> {
        let knee = Knee::from_params(&model.knee)?;
        let mut g = LegGeometry {
            knee,
            shin: model.shin.length,
            thigh: model.thigh.length,
            theta_star: 0.0,
            theta_star_t: 0.0,
            reach: 0.0,
            range: (-2.6, 2.6),
        };
        if let Some(fb) = knee.four_bar() {
            let (l, h) = fb.usable_range();
            g.range = (l.max(-std::f64::consts::FRAC_PI_2), h.min(2.6));
        }
        // Maximise |w|² by golden section on [-30°, 40°] (unimodal for physical knees).
        let f = |t: f64| g.hip_to_ankle(t).map(|w| w.0.norm_squared()).unwrap_or(0.0);
        let (mut a, mut b) = ((-30f64).to_radians(), 40f64.to_radians());
        let r = 0.5 * (5f64.sqrt() - 1.0);
        let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
        let (mut fc, mut fd) = (f(c), f(d));
        while b - a > 1e-12 {
            if fc > fd {
                b = d;
                d = c;
                fd = fc;
                c = b - r * (b - a);
                fc = f(c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + r * (b - a);
                fd = f(d);
            }
        }
        // Golden section locates the flat maximum only to ~sqrt(eps) (1e-8 rad); Newton on
        // its defining equation `w . w' = 0` polishes it to round-off, so that theta* moves
        // smoothly with the four-bar (its derivatives, docs/MODEL.md).
        let mut ts = 0.5 * (a + b);
        for _ in 0..4 {
            let Ok((w, dw, ddw)) = g.hip_to_ankle(ts) else {
                break;
            };
            let (gt, g_theta) = (w.dot(&dw), dw.dot(&dw) + w.dot(&ddw));
            if g_theta >= 0.0 || gt == 0.0 {
                break;
            }
            let next = ts - gt / g_theta;
            if (next - ts).abs() > 1e-6 {
                break;
            }
            ts = next;
        }
        let reach = f(ts).sqrt();
        g.theta_star = ts;
        g.theta_star_t = ts;
        g.reach = reach;
        Ok(g)
    }

    /// The flexion giving leg length `len` on a branch, to 1e-14 rad.
    pub fn flexion_for_length(&self, len: f64, branch: FlexionBranch) -> Result<f64> {
        if !len.is_finite() {
            return Err(Error::NotFinite {
                what: "leg length".into(),
            });
        }
        let (ts, reach) = (self.theta_star, self.reach);
        // A straight leg at full reach, up to round-off, is the flexion of maximum reach.
        if len > reach && len <= reach * (1.0 + 1e-12) {
            return Ok(ts);
        }
        if len > reach {
            return Err(Error::OutOfReach {
                what: "leg length".into(),
                value: len,
                lo: 0.0,
                hi: reach,
            });
        }
        // Safeguarded Newton on g(t) = |w(t)| - len (Numerical Recipes' `rtsafe`): a
        // Newton step when it stays inside the bracket and shrinks |g| fast enough, a
        // bisection otherwise. ~5 leg evaluations instead of bisection's ~50; the
        // bracket keeps the root on the branch.
        let solve = |lo: f64, hi: f64| -> Result<f64> {
            let g = |t: f64| -> Result<(f64, f64)> {
                let (w, dw, _) = self.hip_to_ankle(t)?;
                let l = w.norm();
                Ok((l - len, if l > 0.0 { w.dot(&dw) / l } else { 0.0 }))
            };
            let (ga, _) = g(lo)?;
            let (gb, _) = g(hi)?;
            if ga * gb > 0.0 {
                return Err(Error::OutOfReach {
                    what: "leg length".into(),
                    value: len,
                    lo: (ga.min(gb)) + len,
                    hi: reach,
                });
            }
            if ga == 0.0 {
                return Ok(lo);
            }
            if gb == 0.0 {
                return Ok(hi);
            }
            // Orient the bracket so that g(neg) < 0 < g(pos).
            let (mut neg, mut pos) = if ga < 0.0 { (lo, hi) } else { (hi, lo) };
            let mut t = 0.5 * (lo + hi);
            let (mut dx_old, mut dx) = ((hi - lo).abs(), (hi - lo).abs());
            let (mut gt, mut dg) = g(t)?;
            for _ in 0..200 {
                let newton_ok = ((t - pos) * dg - gt) * ((t - neg) * dg - gt) < 0.0
                    && (2.0 * gt).abs() <= (dx_old * dg).abs();
                dx_old = dx;
                if newton_ok {
                    dx = gt / dg;
                    t -= dx;
                } else {
                    dx = 0.5 * (pos - neg);
                    t = neg + dx;
                }
                if dx.abs() < 1e-15 || (pos - neg).abs() < 1e-15 {
                    break;
                }
                (gt, dg) = g(t)?;
                if gt == 0.0 {
                    break;
                }
                if gt < 0.0 {
                    neg = t;
                } else {
                    pos = t;
                }
            }
            Ok(t)
        };
        let (lo, hi) = self.range;
        let extended = || solve(lo, ts);
        let flexed = || solve(ts, hi);
        match branch {
            FlexionBranch::Extended => extended(),
            FlexionBranch::Flexed => flexed(),
            FlexionBranch::SmallestNonNegative => match extended() {
                Ok(t) if t >= 0.0 => Ok(t),
                _ => flexed(),
            },
        }
    }
}

impl<T: Real> LegGeometry<T> {
    /// This leg with its constants cast by `f` (the flexion of maximum reach and the
    /// bracket stay the `f64` leg's).
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> LegGeometry<U> {
        LegGeometry {
            knee: self.knee.map(&f),
            shin: f(self.shin),
            thigh: f(self.thigh),
            theta_star: self.theta_star,
            theta_star_t: f(self.theta_star_t),
            reach: self.reach,
            range: self.range,
        }
    }

    /// The flexion of maximum reach on the scalar `T` ([`LegGeometry::max_reach`]'s
    /// `theta*` with tangents once [`LegGeometry::with_lifted_reach`] has run).
    pub fn theta_star(&self) -> T {
        self.theta_star_t
    }

    /// This leg with `theta*` lifted to `T` by the implicit-function rule on its defining
    /// equation `w . w' = 0` (the derivative of `|w|² / 2` in the flexion): exact tangents
    /// in the leg's constants (the four-bar's lengths). A no-op when they carry none.
    pub fn with_lifted_reach(mut self) -> Result<Self> {
        let ts = self.theta_star;
        self.theta_star_t = T::cst(ts);
        if !self.constants_constant() {
            let (w, dw, ddw) = self.re().hip_to_ankle(ts)?;
            let g_theta = dw.dot(&dw) + w.dot(&ddw);
            let (wt, dwt, _) = self.hip_to_ankle(T::cst(ts))?;
            if g_theta != 0.0 {
                self.theta_star_t = T::implicit(ts, &wt.dot(&dwt), g_theta);
            }
        }
        Ok(self)
    }

    /// The `f64` leg of the constants' real parts (where the iterations run).
    pub fn re(&self) -> LegGeometry {
        self.map(|x| x.re())
    }

    /// The flexion of maximum reach `theta*` and the maximum leg length.
    pub fn max_reach(&self) -> (f64, f64) {
        (self.theta_star, self.reach)
    }

    /// Whether no constant of the leg carries a tangent.
    fn constants_constant(&self) -> bool {
        self.shin.is_constant()
            && self.thigh.is_constant()
            && self.knee.four_bar().is_none_or(|fb| fb.lengths_constant())
    }

    /// `w(theta)` (hip → ankle, shin frame) and its first two `theta`-derivatives.
    pub fn hip_to_ankle(&self, theta: T) -> Result<(V2<T>, V2<T>, V2<T>)> {
        let k = self.knee.state(theta)?;
        let vt = v(theta);
        let ut = crate::math::u(theta);
        let thigh = self.thigh;
        let w = V2::new(T::zero(), -self.shin) - k.k_t - vt * thigh;
        let dw = -k.dk_t + ut * thigh;
        let ddw = -k.ddk_t + vt * thigh;
        Ok((w, dw, ddw))
    }

    /// Leg length (hip to ankle) at a flexion.
    pub fn length(&self, theta: T) -> Result<T> {
        Ok(self.hip_to_ankle(theta)?.0.norm())
    }

    /// Inverse kinematics: shin and thigh angles `(q_shin, q_thigh)` placing the ankle at
    /// `ankle` for a hip at `hip`, with the flexion on `branch`.
    ///
    /// Generic over the scalar: the flexion is found in `f64` and lifted to `T` by the
    /// implicit-function rule on `|w(theta)| - |ankle - hip| = 0` (exact tangents).
    pub fn inverse(&self, hip: V2<T>, ankle: V2<T>, branch: FlexionBranch) -> Result<(T, T)> {
        let wv = ankle - hip;
        let len = wv.norm();
        let theta0 = self.re().flexion_for_length(len.re(), branch)?;
        let theta = if T::DIRECTIONS == 0 {
            T::cst(theta0)
        } else {
            // g(theta, len) = |w(theta)| - len: g' = -len' (+ the tangents of |w| in the
            // leg's constants, when they carry some), g_theta = w.w'/|w|.
            let (w0, dw0, _) = self.re().hip_to_ankle(theta0)?;
            let l0 = w0.norm();
            let slope = if l0 > 0.0 { w0.dot(&dw0) / l0 } else { 0.0 };
            if slope == 0.0 {
                // A straight leg at full reach: the flexion is not differentiable in the
                // length there; its tangent is taken as zero (held at theta*).
                T::cst(theta0)
            } else if self.constants_constant() {
                T::implicit(theta0, &(T::cst(l0) - len), slope)
            } else {
                let l0 = self.length(T::cst(theta0))?;
                T::implicit(theta0, &(l0 - len), slope)
            }
        };
        let (w, _, _) = self.hip_to_ankle(theta)?;
        // R(q_shin) w = wv: the shin angle is the angle between them.
        let q_shin = angle_of_v(&wv) - angle_of_v(&w);
        let q_shin = crate::math::wrap_angle(q_shin);
        Ok((q_shin, q_shin + theta))
    }
}
