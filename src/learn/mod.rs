//! Learning from certificates: sweep datasets of certified certificates
//! and the MetaNN that maps an initial set to certificate coefficients,
//! with online certification of its predictions.

pub mod certify;
pub mod dataset;
pub mod metann;
