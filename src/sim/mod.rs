//! Simulation: integrators, simulation from an initial box, octagonal
//! working regions and their bloating, and validated enclosures of every
//! trajectory over a horizon (of a box whole, or split into pieces), and
//! returns to a section, which make such enclosures hold for all time.

pub mod enclosure;
pub mod integrate;
pub mod region;
pub mod section;
pub mod simulate;
pub mod split;
