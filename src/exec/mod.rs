//! Numeric execution of symbolic expressions: point evaluation (the
//! reference interpreter and the Cranelift JIT, behind one trait) and
//! outward-rounded interval evaluation (interval arithmetic and tapes).
//! Every engine evaluates through here; nothing here knows about specs.

pub mod function;
pub mod interval;
pub mod jit;
pub mod tape;
