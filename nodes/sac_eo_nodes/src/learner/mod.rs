//! The learner node around the one training loop of `sac_eo::training`: its parameters
//! ([`params`]), the adapter between the topics' messages and the loop ([`training`]), the
//! status it publishes ([`status`]), its run directory ([`run_dir`]), the learning curves there
//! ([`plot`]), what it publishes and how ([`publishing`]), the inputs that overtake their
//! EnvSpec ([`early_inputs`]) and another learner on its domain ([`rivals`]).
//! The binary `learner` wires these to DDS.

pub mod early_inputs;
pub mod params;
pub mod plot;
pub mod publishing;
pub mod rivals;
pub mod run_dir;
pub mod status;
pub mod training;

pub use params::*;
pub use plot::{plot_learning_curves, CurvePoint};
pub use run_dir::{last_evaluated, RunDir};
pub use sac_eo::training::{EvalRound, EvalSchedule, Recorded};
pub use status::StatusTracker;
pub use training::{normalized_action, scaled_action, Core};
