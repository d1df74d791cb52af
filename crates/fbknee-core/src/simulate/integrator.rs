//! Explicit Runge-Kutta steps for the simulation: the classical fixed-step RK4 and the
//! embedded Dormand-Prince 5(4) pair with its error estimate (Hairer, Nørsett & Wanner,
//! *Solving ODEs I*, II.5; the step-size rule of II.4 with a safety factor).
//!
//! Both are single-step maps `y(t) -> y(t + h)`: the hybrid simulation takes steps, checks
//! its event functions at each step's end and locates a root by re-stepping from the step's
//! start with a shorter `h` (so an event's state is as accurate as any step's). We keep our
//! own ~100 lines rather than a crate: `ode_solvers`' Dopri5 and `diffsol` own the time loop
//! (events only through a stop callback, no re-step from a given state), while the
//! simulation needs a step it controls, a projection onto the constraints after every
//! accepted step, and the impact maps in between.

// Index loops over state components mirror the equations (tableaux, Hermite sums).
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};

/// An ODE right-hand side `ẏ = f(t, y)` that may fail (a singular configuration).
pub trait Rhs {
    /// Writes `f(t, y)` into `dy`.
    fn eval(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()>;
}

/// Which integrator, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Integrator {
    /// Classical RK4 with a fixed step `dt` (s).
    Rk4 {
        /// Step (s).
        dt: f64,
    },
    /// Dormand-Prince 5(4) with error control: mixed tolerance `tol` on every component,
    /// steps between `dt_min` and `dt_max` (s).
    Adaptive {
        /// Relative and absolute tolerance per step.
        tol: f64,
        /// Largest step (s).
        dt_max: f64,
        /// Smallest step (s); a step that would need less fails.
        dt_min: f64,
    },
}

impl Integrator {
    /// RK4 at the default step, 2.5e-4 s (the PD's stiffest mode, the swing ankle with
    /// `Kd = 20` on a foot of 0.003 kg m², needs `dt < 4e-4` for RK4's stability).
    pub const RK4_DEFAULT_DT: f64 = 2.5e-4;
    /// The adaptive integrator's default tolerance.
    pub const ADAPTIVE_DEFAULT_TOL: f64 = 1e-8;

    /// RK4 with the default step.
    pub fn rk4() -> Self {
        Integrator::Rk4 {
            dt: Self::RK4_DEFAULT_DT,
        }
    }

    /// Dormand-Prince with the default tolerance, steps 1e-9 s to 5e-3 s.
    pub fn adaptive() -> Self {
        Integrator::Adaptive {
            tol: Self::ADAPTIVE_DEFAULT_TOL,
            dt_max: 5e-3,
            dt_min: 1e-9,
        }
    }

    /// The integrator named `name` (`rk4` or `adaptive`): RK4 with step `dt` (default
    /// [`Integrator::RK4_DEFAULT_DT`]), or Dormand-Prince with tolerance `tol` (default
    /// [`Integrator::ADAPTIVE_DEFAULT_TOL`]) and largest step `dt` (default 5e-3 s); the
    /// front ends' one reading of their flags. Validated.
    pub fn from_name(name: &str, dt: Option<f64>, tol: Option<f64>) -> Result<Self> {
        let i = match name {
            "rk4" => Integrator::Rk4 {
                dt: dt.unwrap_or(Self::RK4_DEFAULT_DT),
            },
            "adaptive" => match Integrator::adaptive() {
                Integrator::Adaptive {
                    tol: t0,
                    dt_max,
                    dt_min,
                } => Integrator::Adaptive {
                    tol: tol.unwrap_or(t0),
                    dt_max: dt.unwrap_or(dt_max),
                    dt_min,
                },
                other => other,
            },
            _ => {
                return Err(Error::UnknownOption {
                    what: "integrator".into(),
                    value: name.into(),
                    expected: "rk4, adaptive".into(),
                })
            }
        };
        i.validate()?;
        Ok(i)
    }

    /// `rk4` or `adaptive`.
    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Rk4 { .. } => "rk4",
            Integrator::Adaptive { .. } => "adaptive",
        }
    }

    /// Checks the parameters: finite, `MIN_DT <= dt <= 0.1 s` (RK4), `0 < tol <= 1`,
    /// `MIN_DT_ADAPTIVE <= dt_min <= dt_max <= 0.1 s` (adaptive). Smaller steps would never
    /// end a simulated second (`t + dt == t` below about 1e-16 t).
    pub fn validate(&self) -> Result<()> {
        let within = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    v,
                    format!(
                        "must be finite, at least {} and at most {} s",
                        crate::error::Num(lo),
                        crate::error::Num(hi)
                    ),
                ))
            }
        };
        match *self {
            Integrator::Rk4 { dt } => within("dt", dt, Self::MIN_DT, 0.1),
            Integrator::Adaptive {
                tol,
                dt_max,
                dt_min,
            } => {
                if !(tol.is_finite() && tol > 0.0 && tol <= 1.0) {
                    return Err(Error::invalid("tol", tol, "must be in (0, 1]"));
                }
                within("dt_max", dt_max, Self::MIN_DT_ADAPTIVE, 0.1)?;
                within("dt_min", dt_min, Self::MIN_DT_ADAPTIVE, dt_max)
            }
        }
    }

    /// The least fixed step (s): 20 steps of a walk at 1e-6 s are 12 million RK4 steps.
    pub const MIN_DT: f64 = 1e-6;

    /// The least step (s) the adaptive integrator may take.
    pub const MIN_DT_ADAPTIVE: f64 = 1e-10;

    /// The first step to try.
    pub fn initial_step(&self) -> f64 {
        match *self {
            Integrator::Rk4 { dt } => dt,
            Integrator::Adaptive { dt_max, .. } => (1e-4f64).min(dt_max),
        }
    }
}

/// Work space of the steps (stages), allocated once.
#[derive(Debug, Clone)]
pub struct Stepper {
    k: [Vec<f64>; 7],
    tmp: Vec<f64>,
}

/// Dormand-Prince 5(4) tableau.
const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// Fifth-order weights minus the embedded fourth-order ones (the error estimate).
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

impl Stepper {
    /// Work space for states of `n` components.
    pub fn new(n: usize) -> Self {
        Stepper {
            k: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
        }
    }

    /// One RK4 step of size `h` from `(t, y)` into `out`.
    pub fn rk4<F: Rhs>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &[f64],
        h: f64,
        out: &mut [f64],
    ) -> Result<()> {
        let n = y.len();
        let [k1, k2, k3, k4, ..] = &mut self.k;
        let tmp = &mut self.tmp;
        f.eval(t, y, k1)?;
        for i in 0..n {
            tmp[i] = y[i] + 0.5 * h * k1[i];
        }
        f.eval(t + 0.5 * h, tmp, k2)?;
        for i in 0..n {
            tmp[i] = y[i] + 0.5 * h * k2[i];
        }
        f.eval(t + 0.5 * h, tmp, k3)?;
        for i in 0..n {
            tmp[i] = y[i] + h * k3[i];
        }
        f.eval(t + h, tmp, k4)?;
        for i in 0..n {
            out[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        Ok(())
    }

    /// One Dormand-Prince step of size `h` from `(t, y)` into `out` (the fifth-order
    /// solution); returns the error norm `max_i |err_i| / (tol (1 + max(|y_i|, |out_i|)))`
    /// over the first `controlled` components (`<= 1`: accept).
    #[allow(clippy::too_many_arguments)]
    pub fn dopri<F: Rhs>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &[f64],
        h: f64,
        tol: f64,
        controlled: usize,
        out: &mut [f64],
    ) -> Result<f64> {
        let n = y.len();
        for s in 0..7 {
            for i in 0..n {
                let mut acc = y[i];
                for (j, a) in A[s].iter().enumerate().take(s) {
                    acc += h * a * self.k[j][i];
                }
                self.tmp[i] = acc;
            }
            let (tmp, k) = (&self.tmp, &mut self.k[s]);
            f.eval(t + C[s] * h, tmp, k)?;
        }
        // Stage 7 is evaluated at the fifth-order solution (FSAL), held in tmp.
        out.copy_from_slice(&self.tmp);
        let mut err: f64 = 0.0;
        for i in 0..controlled.min(n) {
            let mut e = 0.0;
            for (s, es) in E.iter().enumerate() {
                e += es * self.k[s][i];
            }
            let scale = tol * (1.0 + y[i].abs().max(out[i].abs()));
            err = err.max((h * e).abs() / scale);
        }
        Ok(err)
    }
}

/// The next step size after a step of error norm `err` (order 5, safety 0.9, growth
/// between 0.2 and 5).
pub fn next_step(h: f64, err: f64) -> f64 {
    let factor = if err == 0.0 {
        5.0
    } else {
        (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
    };
    h * factor
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Oscillator;
    impl Rhs for Oscillator {
        fn eval(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = y[1];
            dy[1] = -y[0];
            Ok(())
        }
    }

    #[test]
    fn both_steps_have_their_order() {
        let mut s = Stepper::new(2);
        let exact = |h: f64| [h.cos(), -h.sin()];
        let mut out = [0.0; 2];
        let mut errs = Vec::new();
        for h in [0.1, 0.05] {
            s.rk4(&mut Oscillator, 0.0, &[1.0, 0.0], h, &mut out)
                .unwrap();
            let e4 = (out[0] - exact(h)[0]).abs();
            s.dopri(&mut Oscillator, 0.0, &[1.0, 0.0], h, 1e-6, 2, &mut out)
                .unwrap();
            let e5 = (out[0] - exact(h)[0]).abs();
            errs.push((e4, e5));
        }
        // Local errors O(h^5) and O(h^6).
        assert!((errs[0].0 / errs[1].0).log2() > 4.5, "{errs:?}");
        assert!((errs[0].1 / errs[1].1).log2() > 5.5, "{errs:?}");
    }
}
