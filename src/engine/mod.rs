//! Engines that run the model: integration, simulation and working regions.

pub mod certificate;
pub mod dataset;
pub mod enclosure;
pub mod integrate;
pub mod interval;
pub mod metann;
pub mod plan;
pub mod region;
pub mod simulate;
pub mod synth;
pub mod verify;
