//! Front end: YAML with locations, the expression grammar, and the reader
//! that turns them into the checked spec ([`crate::ir::Spec`]) or located
//! diagnostics.

pub mod diagnostics;
pub mod expr;
pub mod lint;
pub mod reader;
pub mod yaml;

pub use diagnostics::{Diagnostic, Span};
pub use lint::{problem_warnings, warnings};
pub use reader::{parse_spec, render_diagnostics};
