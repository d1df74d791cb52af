//! Orbital stability of the simulated gait: the step-to-step Poincaré map `P` on the
//! section right after the impact that starts a step, charted by the phase's independent
//! coordinates (so every point is a state on the constraint manifold: the core's completion
//! builds it), its fixed point by Newton from the optimum's post-impact state, its Jacobian
//! by central finite differences of `P` (each column two one-step simulations; the events'
//! times are located to 1e-12 s, so `P` is smooth to that accuracy away from saturation)
//! and the Jacobian's eigenvalues, the Floquet multipliers.
//!
//! The chart has directions `P` cannot move: gait 1's swing foot starts flat on the ground
//! (its angle and its ankle's height are fixed by the impact that ended the previous step),
//! gait 2's rear foot starts flat and at rest. Their multipliers are exactly zero (to the
//! differences' error) and carry no information; we count them as `trivial` (modulus below
//! 1e-6). There is no multiplier 1 of a time shift: the reference is indexed by the time
//! since the last impact, so the closed loop is not autonomous along the orbit. The orbit
//! is stable iff every multiplier has modulus below 1.
//!
//! The push test: the largest horizontal hip impulse, spread over `push_duration` and
//! centred at the first step's mid single support, after which the robot still walks 10
//! steps, by doubling then bisection, forwards and backwards.

// Index loops over state components mirror the equations (tableaux, Hermite sums).
#![allow(clippy::needless_range_loop)]

use serde::Serialize;

use super::hybrid::{Push, Simulator};
use crate::dynamics::{DOUBLE_SUPPORT_COORDS, SINGLE_SUPPORT_COORDS};
use crate::error::{Error, Result};
use crate::gait::GaitKind;

/// The Poincaré map's fixed point and multipliers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stability {
    /// Names of the section coordinates.
    pub coordinates: Vec<String>,
    /// The fixed point found.
    pub fixed_point: Vec<f64>,
    /// `|P(z0) - z0|_inf` at the optimum's section point.
    pub optimum_residual: f64,
    /// `|P(z) - z|_inf` at the fixed point.
    pub residual: f64,
    /// `|z - z0|_inf`: how far the fixed point lies from the optimum's.
    pub distance_from_optimum: f64,
    /// Newton iterations.
    pub newton_iterations: usize,
    /// Newton reached `residual <= 1e-9`.
    pub converged: bool,
    /// Multipliers `(re, im)`, largest modulus first.
    pub multipliers: Vec<[f64; 2]>,
    /// Their moduli.
    pub moduli: Vec<f64>,
    /// How many are trivial (modulus below 1e-6: the section's fixed directions).
    pub trivial: usize,
    /// The largest modulus.
    pub spectral_radius: f64,
    /// Every multiplier inside the unit circle.
    pub stable: bool,
    /// The Jacobian (rows of `dP/dz`).
    pub jacobian: Vec<Vec<f64>>,
}

/// The push test's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PushTest {
    /// Steps the robot must walk after the push's step.
    pub steps_after: usize,
    /// The push's duration (s).
    pub duration: f64,
    /// Largest forward impulse survived (N s).
    pub forward: f64,
    /// Largest backward impulse survived (N s, as a positive number).
    pub backward: f64,
    /// The bisection's resolution (N s).
    pub resolution: f64,
    /// The search's cap (N s): a value equal to it was not bounded.
    pub cap: f64,
}

/// The largest impulse the push test tries (N s).
pub const PUSH_CAP: f64 = 256.0;

impl Simulator {
    /// The section coordinates' names.
    pub fn section_names(&self) -> Vec<String> {
        let (q, extra): (&[&str], &[&str]) = match self.reference.gait {
            GaitKind::One => (&SINGLE_SUPPORT_COORDS, &[]),
            GaitKind::Two => (&DOUBLE_SUPPORT_COORDS, &["d"]),
        };
        let mut names: Vec<String> = q.iter().map(|s| s.to_string()).collect();
        names.extend(extra.iter().map(|s| s.to_string()));
        names.extend(q.iter().map(|s| format!("qd{}", s.trim_start_matches('q'))));
        names
    }

    /// The Poincaré map: the next step's section point, or `None` if the robot falls.
    pub fn poincare(&self, z: &[f64]) -> Result<Option<Vec<f64>>> {
        let run = self.run_from(z, 1, None, false)?;
        Ok(if run.fall.is_some() {
            None
        } else {
            run.sections.get(1).cloned()
        })
    }

    fn poincare_or_err(&self, z: &[f64]) -> Result<Vec<f64>> {
        self.poincare(z)?.ok_or_else(|| Error::NotConverged {
            what: "Poincaré map (the robot falls within a step of a perturbed section point)"
                .into(),
            iterations: 0,
            residual: f64::INFINITY,
        })
    }

    /// `dP/dz` by central differences (step `1e-6 (1 + |z_i|)`).
    pub fn poincare_jacobian(&self, z: &[f64]) -> Result<Vec<Vec<f64>>> {
        let m = z.len();
        let mut jac = vec![vec![0.0; m]; m];
        for j in 0..m {
            let h = 1e-6 * (1.0 + z[j].abs());
            let mut zp = z.to_vec();
            zp[j] += h;
            let mut zm = z.to_vec();
            zm[j] -= h;
            let (fp, fm) = (self.poincare_or_err(&zp)?, self.poincare_or_err(&zm)?);
            for i in 0..m {
                jac[i][j] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        Ok(jac)
    }

    /// The fixed point (chord Newton from the optimum's section point, at most 8
    /// iterations) and its multipliers.
    pub fn stability(&self) -> Result<Stability> {
        let z0 = self.optimum_section()?;
        let m = z0.len();
        let norm = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let mut z = z0.clone();
        let mut pz = self.poincare_or_err(&z)?;
        let optimum_residual = norm(&diff(&pz, &z));
        let mut residual = optimum_residual;
        let mut iterations = 0;
        // Chord Newton: the Jacobian at the optimum's point, computed again at the end only
        // if the fixed point lies farther than 1e-6 from it.
        let mut jac = self.poincare_jacobian(&z)?;
        let newton = nalgebra::DMatrix::from_fn(m, m, |i, j| jac[i][j] - f64::from(i == j)).lu();
        while residual > 1e-9 && iterations < 8 {
            iterations += 1;
            let f = nalgebra::DVector::from_vec(diff(&pz, &z));
            let dz = newton.solve(&(-f)).ok_or_else(|| Error::Singular {
                what: "Newton matrix dP/dz - I of the Poincaré map".into(),
            })?;
            for i in 0..m {
                z[i] += dz[i];
            }
            pz = self.poincare_or_err(&z)?;
            residual = norm(&diff(&pz, &z));
        }
        if norm(&diff(&z, &z0)) > 1e-6 {
            jac = self.poincare_jacobian(&z)?;
        }
        let a = nalgebra::DMatrix::from_fn(m, m, |i, j| jac[i][j]);
        let mut mult: Vec<[f64; 2]> = a
            .complex_eigenvalues()
            .iter()
            .map(|c| [c.re, c.im])
            .collect();
        mult.sort_by(|p, q| q[0].hypot(q[1]).total_cmp(&p[0].hypot(p[1])));
        let moduli: Vec<f64> = mult.iter().map(|c| c[0].hypot(c[1])).collect();
        let spectral_radius = moduli.first().copied().unwrap_or(0.0);
        Ok(Stability {
            coordinates: self.section_names(),
            distance_from_optimum: norm(&diff(&z, &z0)),
            fixed_point: z,
            optimum_residual,
            residual,
            newton_iterations: iterations,
            converged: residual <= 1e-9,
            trivial: moduli.iter().filter(|&&r| r < 1e-6).count(),
            spectral_radius,
            stable: spectral_radius < 1.0,
            multipliers: mult,
            moduli,
            jacobian: jac,
        })
    }

    /// Whether the robot walks `1 + steps_after` steps with a push `impulse` in the first.
    pub fn survives_push(&self, impulse: f64, steps_after: usize) -> Result<bool> {
        let z0 = self.optimum_section()?;
        let run = self.run_from(&z0, 1 + steps_after, Some(Push { step: 0, impulse }), false)?;
        Ok(run.fall.is_none())
    }

    /// The push test (`steps_after` steps, resolution `resolution` N s).
    pub fn push_test(&self, steps_after: usize, resolution: f64) -> Result<PushTest> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(Error::invalid("resolution", resolution, "must be positive"));
        }
        let mut best = [0.0; 2];
        if self.survives_push(0.0, steps_after)? {
            for (k, sign) in [1.0, -1.0].into_iter().enumerate() {
                let (mut lo, mut hi) = (0.0, 1.0);
                while self.survives_push(sign * hi, steps_after)? {
                    lo = hi;
                    hi *= 2.0;
                    if hi > PUSH_CAP {
                        break;
                    }
                }
                if hi <= PUSH_CAP {
                    while hi - lo > resolution {
                        let mid = 0.5 * (lo + hi);
                        if self.survives_push(sign * mid, steps_after)? {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                }
                best[k] = lo;
            }
        }
        Ok(PushTest {
            steps_after,
            duration: self.settings.push_duration,
            forward: best[0],
            backward: best[1],
            resolution,
            cap: PUSH_CAP,
        })
    }
}

fn diff(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}
