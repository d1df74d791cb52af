//! Kinematics: the four-bar knee ([`fourbar`]) and the knee interface that hides the
//! difference between four-bar and revolute knees from the rest of the crate ([`knee`]).

pub mod fourbar;
pub mod knee;
pub mod leg;
