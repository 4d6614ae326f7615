//! Simulation: integrators, simulation from an initial box, octagonal
//! working regions and their bloating, and validated enclosures of every
//! trajectory over a horizon (of a box whole, or split into pieces).

pub mod enclosure;
pub mod integrate;
pub mod region;
pub mod simulate;
pub mod split;
