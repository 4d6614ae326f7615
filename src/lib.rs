//! reachbc: safe reach sets via barrier certificates.
//!
//! The pipeline, one module per stage, data flowing one way (each module
//! imports only from the modules above it in this list):
//!
//! * [`symbolic`]: our exact expression engine (canonical simplification,
//!   differentiation, expansion, polynomials);
//! * [`ir`]: the checked spec ([`ir::Spec`]) every later stage reads;
//! * [`front`]: YAML with locations → expression grammar (pest) → the
//!   checked spec, or located diagnostics;
//! * [`model`]: the per-problem [`model::BarrierModel`] (closed-loop field,
//!   template, Lie derivative) and its certificate conditions;
//! * [`back`]: the readable model dump and SMT-LIB for Z3, cvc5 and dReal;
//! * [`exec`]: numeric execution (reference interpreter, Cranelift JIT,
//!   outward-rounded intervals);
//! * engines: [`sim`] (integration, simulation, working regions,
//!   enclosures) → [`verify`] (sound verification, certificate files) →
//!   [`synth`] (CEGIS synthesis) → [`learn`] (datasets, MetaNN) → [`plan`]
//!   (online safe planning);
//! * [`plot`]: pictures of all of the above; [`stats`]: quantiles of
//!   measured samples; [`fuzz`]: seeded robustness runs of mutated specs
//!   through every stage.
//!
//! `docs/architecture.md` draws the same pipeline with the types that flow
//! between the stages.

#![warn(missing_docs)]

pub mod back;
pub mod exec;
pub mod front;
pub mod fuzz;
pub mod ir;
pub mod learn;
pub mod model;
pub mod plan;
pub mod plot;
pub mod sim;
pub mod stats;
pub mod symbolic;
pub mod synth;
pub mod verify;

/// The SMT-LIB files (every dialect, every condition) and the model dump
/// of one certificate of `problem` that is not in the spec (a synthesized
/// one, read from a certificate file and applied to the problem with
/// [`verify::certificate::Record::apply`]): the files `compile` writes for
/// a spec certificate, under `<dialect>/<problem>/<name>/`, for the
/// instance the problem now carries. The spec's other problems and plans
/// are left out.
pub fn compile_certificate(
    spec: &ir::Spec,
    problem: &ir::Problem,
    name: &str,
    coefficients: &[symbolic::rational::Rational],
    options: &back::smtlib::SmtOptions,
) -> Vec<back::OutputFile> {
    let mut only = problem.clone();
    only.certificates = vec![ir::Certificate {
        name: name.to_string(),
        coefficients: coefficients.to_vec(),
    }];
    let mut single = spec.clone();
    single.problems = vec![only];
    single.plans.clear();
    let template = format!("/{}/", back::TEMPLATE_DIR);
    compile(&single, options)
        .into_iter()
        .filter(|f| !f.path.contains(&template))
        .collect()
}

/// Largest spec file read (64 MiB): far past any real spec, and a bound
/// that keeps `reachbc check /dev/zero` from reading until memory runs out.
pub const MAX_SPEC_BYTES: u64 = 64 << 20;

/// Reads at most `limit` bytes of UTF-8 text from `path`.
pub fn read_bounded(path: &std::path::Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read as _;
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(std::io::Error::other(format!(
            "the file is larger than {} MiB",
            limit >> 20
        )));
    }
    Ok(text)
}

/// Reads a spec file, returning the source text too (for rendering
/// diagnostics). I/O failures become a single diagnostic at 1:1.
pub fn load_spec(
    path: &std::path::Path,
) -> Result<(ir::Spec, String), (Vec<front::Diagnostic>, String)> {
    let file = path.display().to_string();
    let source = match read_bounded(path, MAX_SPEC_BYTES) {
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

/// Everything `reachbc compile` writes for a spec: builds the model of every
/// problem ([`model::build_all`]) and emits the model dump and the SMT-LIB
/// files ([`back::emit`]).
pub fn compile(spec: &ir::Spec, options: &back::smtlib::SmtOptions) -> Vec<back::OutputFile> {
    back::emit(spec, &model::build_all(spec), options)
}
