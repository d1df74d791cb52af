//! The knee interface: four-bar and revolute knees behind one type, so that no later code
//! branches on the knee kind except through it. A knee maps the flexion `theta` to the
//! thigh's attachment point K_t in the shin frame (relative to K_s), the angles of its bars
//! (none for a revolute knee) and its motor's joint variable, each with two derivatives.

use super::fourbar::{FourBar, FourBarPose, MotorForm, MotorState};
use crate::error::Result;
use crate::math::V2;
use crate::model::{KneeKind, KneeParams};
use crate::scalar::Real;

/// A knee of any kind, its constants of the kernel's scalar (see [`FourBar`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Knee<T: Real = f64> {
    /// A four-bar linkage (crossed or open).
    FourBar(FourBar<T>),
    /// A revolute joint: `K_t = K_s`, the motor acts on `theta`.
    Revolute,
}

/// One knee solved at a flexion, in the shin frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeState<T: Real = f64> {
    /// Flexion `theta = q_thigh - q_shin` (rad).
    pub theta: T,
    /// Bar angles relative to the shin `[phi_b, phi_d]` (zeros for a revolute knee).
    pub phi: [T; 2],
    /// Their first `theta`-derivatives.
    pub dphi: [T; 2],
    /// Their second `theta`-derivatives.
    pub ddphi: [T; 2],
    /// K_t relative to K_s.
    pub k_t: V2<T>,
    /// `d K_t / d theta`.
    pub dk_t: V2<T>,
    /// `d² K_t / d theta²`.
    pub ddk_t: V2<T>,
    /// The motor's joint variable.
    pub motor: MotorState<T>,
    /// The full four-bar pose, when there is one.
    pub pose: Option<FourBarPose<T>>,
}

impl Knee {
    /// The knee of a model's parameters.
    pub fn from_params(k: &KneeParams) -> Result<Knee> {
        Ok(match k.kind {
            KneeKind::Revolute => Knee::Revolute,
            _ => Knee::FourBar(FourBar::from_params(k)?),
        })
    }
}

impl<T: Real> Knee<T> {
    /// This knee with its constants cast by `f`.
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> Knee<U> {
        match self {
            Knee::FourBar(fb) => Knee::FourBar(fb.map(f)),
            Knee::Revolute => Knee::Revolute,
        }
    }

    /// The `f64` knee of the constants' real parts.
    pub fn re(&self) -> Knee {
        self.map(|x| x.re())
    }

    /// The knee's kind.
    pub fn kind(&self) -> KneeKind {
        match self {
            Knee::FourBar(fb) => match fb.kind {
                super::fourbar::FourBarKind::Crossed => KneeKind::Crossed,
                super::fourbar::FourBarKind::Open => KneeKind::Open,
            },
            Knee::Revolute => KneeKind::Revolute,
        }
    }

    /// Number of moving bars (2 or 0): the knee's extra coordinates in the full model.
    pub fn n_bars(&self) -> usize {
        match self {
            Knee::FourBar(_) => 2,
            Knee::Revolute => 0,
        }
    }

    /// The four-bar, if this knee is one.
    pub fn four_bar(&self) -> Option<&FourBar<T>> {
        match self {
            Knee::FourBar(fb) => Some(fb),
            Knee::Revolute => None,
        }
    }

    /// The motor's joint variable as a linear form in `(q_shin, q_thigh, q_b, q_d)`.
    pub fn motor_form(&self) -> MotorForm {
        match self {
            Knee::FourBar(fb) => fb.motor_form(),
            Knee::Revolute => [-1.0, 1.0, 0.0, 0.0],
        }
    }

    /// Solves the knee at flexion `theta`.
    ///
    /// On a scalar with several tangent directions and constant lengths, the knee is
    /// solved on a one-direction dual flexion and lifted by the chain rule (everything here
    /// is then a function of `theta` alone): the same tangents as solving it on all
    /// directions, at a fraction of the cost. Lengths that carry tangents (derivatives with
    /// respect to the linkage) are solved on all directions.
    pub fn state(&self, theta: T) -> Result<KneeState<T>> {
        match self {
            Knee::FourBar(fb) => {
                let p = if T::DIRECTIONS > 1 && fb.lengths_constant() {
                    let t1 = crate::scalar::Dual::<1>::from_re(theta.re()).derivative(0);
                    fb.map(|x| crate::scalar::Dual::<1>::from_re(x.re()))
                        .pose(t1)?
                        .lift(&theta)
                } else {
                    fb.pose(theta)?
                };
                Ok(KneeState {
                    theta,
                    phi: [p.phi_b, p.phi_d],
                    dphi: p.dphi,
                    ddphi: p.ddphi,
                    k_t: p.k_t,
                    dk_t: p.dk_t,
                    ddk_t: p.ddk_t,
                    motor: fb.motor_of_pose(&p),
                    pose: Some(p),
                })
            }
            Knee::Revolute => {
                if !theta.re().is_finite() {
                    return Err(crate::error::Error::NotFinite {
                        what: "theta".into(),
                    });
                }
                Ok(KneeState {
                    theta,
                    phi: [T::zero(); 2],
                    dphi: [T::zero(); 2],
                    ddphi: [T::zero(); 2],
                    k_t: V2::zeros(),
                    dk_t: V2::zeros(),
                    ddk_t: V2::zeros(),
                    motor: MotorState {
                        angle: theta,
                        d1: T::one(),
                        d2: T::zero(),
                    },
                    pose: None,
                })
            }
        }
    }
}
