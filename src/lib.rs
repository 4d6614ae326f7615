//! reachbc: safe reach sets via barrier certificates.
//!
//! The pipeline, one module per stage, data flowing one way:
//!
//! * [`front`]: YAML spec with locations → expression grammar (pest) →
//!   typed, checked [`front::Spec`] with located diagnostics;
//! * [`symbolic`]: our exact expression engine (canonical simplification,
//!   differentiation, expansion, polynomials);
//! * [`model`]: the per-problem [`model::BarrierModel`] (closed-loop field,
//!   template, Lie derivative) and its certificate conditions;
//! * [`back`]: the readable model dump, SMT-LIB for Z3, cvc5 and dReal, and
//!   numeric evaluation (reference interpreter, Cranelift JIT);
//! * [`engine`]: integrators, the simulation engine and working regions;
//! * [`plot`], [`bench`]: plots and benchmark figures for the CLI.

#![warn(missing_docs)]

pub mod back;
pub mod bench;
pub mod engine;
pub mod front;
pub mod model;
pub mod plot;
pub mod symbolic;

/// Reads a spec file, returning the source text too (for rendering
/// diagnostics). I/O failures become a single diagnostic at 1:1.
pub fn load_spec(
    path: &std::path::Path,
) -> Result<(front::Spec, String), (Vec<front::Diagnostic>, String)> {
    let file = path.display().to_string();
    let source = match std::fs::read_to_string(path) {
        Ok(s) => s,
        Err(e) => {
            let d = front::Diagnostic::error(
                &file,
                front::Span::at(1, 1, 1),
                format!("cannot read spec: {e}"),
            );
            return Err((vec![d], String::new()));
        }
    };
    match front::parse_spec(&source, &file) {
        Ok(spec) => Ok((spec, source)),
        Err(d) => Err((d, source)),
    }
}
