//! Engines that run the model: integration, simulation and working regions.

pub mod integrate;
pub mod region;
pub mod simulate;
