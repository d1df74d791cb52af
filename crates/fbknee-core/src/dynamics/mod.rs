//! Closed-loop dynamics of the planar biped (SPEC §4–§7): the model / data pair
//! ([`biped`]), points as chains ([`chain`]), state completion per phase ([`complete`]),
//! inverse dynamics ([`inverse`]) and constrained forward dynamics ([`forward`]).

pub mod biped;
pub mod chain;
pub mod complete;
pub mod forward;
pub mod inverse;
pub(crate) mod small_lu;

pub use biped::{coordinate_names, Biped, BipedData, Body, Contact, Layout, Leg, TORQUE_NAMES};
pub use complete::{State, DOUBLE_SUPPORT_COORDS, SINGLE_SUPPORT_COORDS};
pub use forward::ForwardDynamics;
pub use inverse::{DoubleSupportForces, ReducedModel, SingleSupportForces};
