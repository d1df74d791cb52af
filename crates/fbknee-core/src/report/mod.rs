//! The `f64` report layer above the numeric kernel: the rules and analyses that every front
//! end (the CLI, the Python bindings) needs and that therefore live once, here. The kernel
//! (kinematics, dynamics, impacts, gait evaluation; generic over the scalar) computes; this
//! layer decides how a request is read and what a result says:
//!
//! - [`claims`]: the reproduction of the paper's claims (`fbknee reproduce`'s plan,
//!   `results.json`, the claims checked, the knees compared; `fbknee.paper_claims`);
//! - [`fourbar`]: the four-bar knee's analysis tables (`fbknee fourbar`,
//!   `fbknee.fourbar_report`);
//! - [`samples`]: the double-support sample count that goes with a single-support one
//!   (`Gait::with_ss_samples`);
//! - [`record`]: reading a [`GaitRecord`](crate::gait::GaitRecord) back from JSON, and the
//!   result files of `evaluate --out` / `optimize --out`;
//! - [`params_file`]: parameter files read for a gait (`--params`, `--start`,
//!   `fbknee.read_params`), with what in them does not fit the run;
//! - [`pool`]: warm-start pools for the search from result files, folders of them and
//!   sweep folders (`optimize --pool`, `fbknee.optimize(pool=)`);
//! - [`residuals`]: the residual check of a state (loops, contacts, momentum balance);
//! - [`zmp`]: the zero-moment point on the ground in both phases.
//!
//! Elsewhere in the same layer: the sweep journal and resume ([`crate::sweep`]), speeds
//! as text ([`crate::speed`]), the paper's vectors ([`crate::gait::paper`]).

pub mod claims;
pub mod fourbar;
pub mod params_file;
pub mod pool;
pub mod record;
pub mod residuals;
pub mod samples;
pub mod zmp;
