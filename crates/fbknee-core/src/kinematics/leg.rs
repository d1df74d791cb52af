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
use crate::math::{angle_of_v, lift2, v, Vec2, V2};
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

/// One leg: the knee and the two segment lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// The knee.
    pub knee: Knee,
    /// Shin length ankle → K_s.
    pub shin: f64,
    /// Thigh length K_t → hip.
    pub thigh: f64,
    theta_star: f64,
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
        let ts = 0.5 * (a + b);
        let reach = f(ts).sqrt();
        g.theta_star = ts;
        g.reach = reach;
        Ok(g)
    }

    /// The flexion of maximum reach `theta*` and the maximum leg length.
    pub fn max_reach(&self) -> (f64, f64) {
        (self.theta_star, self.reach)
    }

    /// `w(theta)` (hip → ankle, shin frame) and its first two `theta`-derivatives.
    pub fn hip_to_ankle<T: Real>(&self, theta: T) -> Result<(V2<T>, V2<T>, V2<T>)> {
        let k = self.knee.state(theta)?;
        let vt = v(theta);
        let ut = crate::math::u(theta);
        let thigh = T::cst(self.thigh);
        let w = lift2::<T>(&Vec2::new(0.0, -self.shin)) - k.k_t - vt * thigh;
        let dw = -k.dk_t + ut * thigh;
        let ddw = -k.ddk_t + vt * thigh;
        Ok((w, dw, ddw))
    }

    /// Leg length (hip to ankle) at a flexion.
    pub fn length<T: Real>(&self, theta: T) -> Result<T> {
        Ok(self.hip_to_ankle(theta)?.0.norm())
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

    /// Inverse kinematics: shin and thigh angles `(q_shin, q_thigh)` placing the ankle at
    /// `ankle` for a hip at `hip`, with the flexion on `branch`.
    ///
    /// Generic over the scalar: the flexion is found in `f64` and lifted to `T` by the
    /// implicit-function rule on `|w(theta)| - |ankle - hip| = 0` (exact tangents).
    pub fn inverse<T: Real>(
        &self,
        hip: V2<T>,
        ankle: V2<T>,
        branch: FlexionBranch,
    ) -> Result<(T, T)> {
        let wv = ankle - hip;
        let len = wv.norm();
        let theta0 = self.flexion_for_length(len.re(), branch)?;
        let theta = if T::DIRECTIONS == 0 {
            T::cst(theta0)
        } else {
            // g(theta, len) = |w(theta)| - len: g' = -len', g_theta = w.w'/|w|.
            let (w0, dw0, _) = self.hip_to_ankle(theta0)?;
            let l0 = w0.norm();
            let slope = if l0 > 0.0 { w0.dot(&dw0) / l0 } else { 0.0 };
            if slope == 0.0 {
                // A straight leg at full reach: the flexion is not differentiable in the
                // length there; its tangent is taken as zero (held at theta*).
                T::cst(theta0)
            } else {
                T::implicit(theta0, &(T::cst(l0) - len), slope)
            }
        };
        let (w, _, _) = self.hip_to_ankle(theta)?;
        // R(q_shin) w = wv: the shin angle is the angle between them.
        let q_shin = angle_of_v(&wv) - angle_of_v(&w);
        let q_shin = crate::math::wrap_angle(q_shin);
        Ok((q_shin, q_shin + theta))
    }
}
