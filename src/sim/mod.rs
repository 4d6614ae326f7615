//! Simulation: integrators, simulation from an initial box, octagonal
//! working regions and their bloating, and validated enclosures of every
//! trajectory over a horizon.

pub mod enclosure;
pub mod integrate;
pub mod region;
pub mod simulate;
