//! SAC-EO: Soft Actor-Critic with Expert Observations, as a small, exact, ROS-free engine.
pub mod nn;
pub mod rng;
