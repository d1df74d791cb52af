//! Cooperative interruption of long computations (Ctrl-C in the CLI and in Python).
//!
//! An [`Interrupt`] is a shared flag: a signal handler or another thread calls
//! [`Interrupt::request`]; the SQP checks it once per iteration (through
//! [`Nlp::interrupted`](crate::optim::Nlp::interrupted)) and stops with
//! [`Status::Interrupted`](crate::optim::Status::Interrupted), returning its best point as
//! for any other stop. A gait optimisation hands its flag to every start
//! ([`optimize_interruptible`](crate::gait::optimize::optimize_interruptible)), a sweep
//! to every case, which then stop within one SQP iteration.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A shared interruption flag; clones share it. Once requested it stays requested.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(Arc<AtomicBool>);

impl Interrupt {
    /// A flag not requested yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks every computation holding this flag (or a clone) to stop at its next check.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether [`request`](Self::request) was called.
    pub fn is_requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}
