//! The symbolic core: exact expressions, calculus, and the barrier model.
//!
//! symbolica was ruled out (source-available licence with runtime rights per
//! user, restrictions on automated analysis, statically linked LGPL GMP), so
//! this is a small engine of our own over exact rationals.

pub mod expr;
pub mod poly;
pub mod print;
pub mod rational;

pub use expr::{Expr, Func};
pub use rational::Rational;
