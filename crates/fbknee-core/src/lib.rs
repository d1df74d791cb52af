//! # fbknee-core
//!
//! Four-bar knee kinematics, the closed-loop dynamics of a planar biped with four-bar (or
//! revolute) knees, inelastic impacts, cyclic gaits and their optimisation.
//!
//! The model's conventions are those of the project's `SPEC.md` (a copy of the decisions
//! lives in `docs/MODEL.md`): SI units, absolute body angles measured from the upward
//! vertical, counter-clockwise positive, `u(q) = (cos q, sin q)`, `v(q) = (-sin q, cos q)`.
//!
//! Layout (one concept per file):
//! - [`model`]: the model as data (parameters, serde file format, validation, defaults);
//! - [`kinematics`]: the four-bar knee ([`kinematics::fourbar`]) and the knee interface
//!   shared by four-bar and revolute knees ([`kinematics::knee`]);
//! - [`error`]: the crate's typed error;
//! - the `f64` report layer above the kernel, the one home of every rule the front ends
//!   share: [`report`] (sample counts, records read back, the ZMP), [`speed`] (speeds as
//!   text), [`sweep`] (sweeps, their journal and resume), [`gait::paper`] (the paper's
//!   vectors).
#![warn(missing_docs)]

pub mod codesign;
pub mod dynamics;
pub mod error;
pub mod export;
pub mod gait;
pub mod impact;
pub mod interrupt;
pub mod kinematics;
pub mod math;
pub mod model;
pub mod optim;
pub mod report;
pub mod scalar;
pub mod simulate;
pub mod speed;
pub mod sweep;

pub use error::{Error, Result};
pub use kinematics::fourbar::{
    FourBar, FourBarKind, FourBarPose, Grashof, Singularity, SingularityKind,
};
pub use kinematics::knee::{Knee, KneeState};
pub use model::{HeelStrike, KneeKind, Model, ModelParam, MotorPlace};
