//! SAC-EO: Soft Actor-Critic with Expert Observations, ROS-free: Algorithm 1 on `nn_engine`.
//!
//! See README.md for the API walk-through and `algorithm.rs` for Algorithm 1 line by line.
//! The networks, their products and the optimizer are the `nn_engine` crate's; this crate has
//! no `unsafe`.
#![forbid(unsafe_code)]
pub mod agent;
pub mod algorithm;
pub mod buffer;
mod checkpoint;
pub mod config;
pub mod env;
mod error;
pub mod parts;
pub mod training;

pub use agent::{ActorChoiceReport, ActorLoss, Counters, Diagnostics, SacEo};
pub use algorithm::ExpertModelReport;
pub use buffer::Transition;
pub use config::{
    Actors, BellmanTargets, ChoiceIncumbent, Components, CriticTrust, Disagreement,
    ExpertErrorUnits, ExpertPull, ExpertWeighting, ModelBatches, PolicyLossScale, Rule,
    SacEoConfig, StateWeights, ValidConfig,
};
pub use error::Error;
