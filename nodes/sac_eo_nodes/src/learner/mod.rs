//! The learner node around the one training loop of `sac_eo::training`: its parameters
//! ([`params`]), the adapter between the topics' messages and the loop ([`training`]), the
//! status it publishes ([`status`]) and the learning curves of its run directory ([`plot`]).
//! The binary `learner` wires these to DDS.

pub mod params;
pub mod plot;
pub mod status;
pub mod training;

pub use params::*;
pub use plot::{plot_learning_curves, CurvePoint};
pub use sac_eo::training::{EvalRound, EvalSchedule, Recorded};
pub use status::StatusTracker;
pub use training::{normalized_action, scaled_action, Core};
