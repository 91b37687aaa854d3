//! SAC-EO: Soft Actor-Critic with Expert Observations, as a small, exact, ROS-free engine.
//!
//! See README.md for the API walk-through and `algorithm.rs` for Algorithm 1 line by line.
pub mod agent;
pub mod algorithm;
pub mod buffer;
mod checkpoint;
pub mod config;
pub mod env;
mod error;
pub mod gemm;
mod memory;
pub mod nn;
pub mod parts;
pub mod rng;

pub use agent::{ActorLoss, Counters, Diagnostics, SacEo};
pub use algorithm::ExpertModelReport;
pub use buffer::Transition;
pub use config::{
    Components, CriticTrust, Disagreement, ExpertErrorUnits, ExpertPull, ExpertWeighting,
    ModelBatches, PolicyLossScale, Rule, SacEoConfig, StateWeights,
};
pub use error::Error;
