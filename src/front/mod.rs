//! Front end: YAML with locations, the expression grammar, and the typed
//! spec with located diagnostics.

pub mod diagnostics;
pub mod expr;
pub mod spec;
pub mod yaml;

pub use diagnostics::{Diagnostic, Span};
pub use spec::{Spec, parse_spec};
