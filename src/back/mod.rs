//! Text back ends: the readable model dump and SMT-LIB files, produced as
//! in-memory files from built models, so that writing (atomic, to any
//! directory) and golden comparison share one path. Numeric execution of
//! the same models is the `exec` stage's.

pub mod smtlib;
pub mod text;

use crate::ir::Spec;
pub use crate::ir::TEMPLATE_DIR;
use crate::model::BarrierModel;
use crate::model::conditions::{self, Condition};
use crate::symbolic::expr::Expr;
use smtlib::{Dialect, Query, SmtOptions, Symbols};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// A file produced by compilation, with its path relative to the output
/// directory (always `/`-separated).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutputFile {
    /// Relative path, e.g. `z3/reach/valid/flow.smt2`.
    pub path: String,
    /// File contents.
    pub contents: String,
}

/// Everything `reachbc compile` writes for a spec, given its built models
/// ([`crate::model::build_all`], one per problem in spec order):
/// `model.txt` and, per dialect, problem, certificate (or the template) and
/// condition, one `.smt2` file.
pub fn emit(spec: &Spec, models: &[BarrierModel], options: &SmtOptions) -> Vec<OutputFile> {
    let mut files = vec![OutputFile {
        path: "model.txt".into(),
        contents: text::model_dump(spec, models),
    }];
    for dialect in Dialect::ALL {
        for (problem, model) in spec.problems.iter().zip(models) {
            let mut names: Vec<String> = spec.states.clone();
            names.extend(model.symbolic_inputs.iter().map(|s| s.name.clone()));
            let symbols = Symbols::new(&names);
            let template_conditions = conditions::conditions(
                spec,
                problem,
                model,
                &model.barrier_template(),
                &model.lie_template(),
            );
            let mut variants: Vec<(String, Vec<Condition>, usize, Option<Expr>)> = vec![(
                TEMPLATE_DIR.to_string(),
                template_conditions,
                model.coefficient_count(),
                None,
            )];
            for c in &problem.certificates {
                let b = model.barrier(&c.coefficients);
                let conds =
                    conditions::conditions(spec, problem, model, &b, &model.lie(&c.coefficients));
                variants.push((c.name.clone(), conds, 0, Some(b)));
            }
            for (variant, conds, coefficients, barrier) in &variants {
                for cond in conds {
                    let mut comments = vec![
                        format!(
                            "reachbc {}: spec `{}`, problem `{}`, {}",
                            env!("CARGO_PKG_VERSION"),
                            spec.name,
                            problem.name,
                            match barrier {
                                None =>
                                    "template with coefficients declared as constants".to_string(),
                                Some(_) => format!("certificate `{variant}`"),
                            }
                        ),
                        format!(
                            "condition `{}` ({} mode): {}",
                            cond.kind.name(),
                            problem.mode.as_str(),
                            cond.kind.statement()
                        ),
                        "this file asserts the negation of the condition".to_string(),
                    ];
                    if let Some(b) = barrier {
                        comments.push(format!("B(x) = {b}"));
                    }
                    let query = Query {
                        comments,
                        variables: names.clone(),
                        coefficients: *coefficients,
                        formula: &cond.query,
                    };
                    files.push(OutputFile {
                        path: format!(
                            "{}/{}/{}/{}.smt2",
                            dialect.name(),
                            problem.name,
                            variant,
                            cond.kind.name()
                        ),
                        contents: smtlib::emit(&query, &symbols, dialect, options),
                    });
                }
            }
        }
    }
    files
}

/// Writes `files` under `dir`, each atomically (written to a temporary file
/// beside it, then renamed), creating directories as needed. Returns the
/// paths written.
pub fn write_files(dir: &Path, files: &[OutputFile]) -> std::io::Result<Vec<PathBuf>> {
    let mut written = Vec::with_capacity(files.len());
    for f in files {
        let path = dir.join(&f.path);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        let tmp = path.with_extension("tmp~");
        {
            let mut out = std::fs::File::create(&tmp)?;
            out.write_all(f.contents.as_bytes())?;
            out.sync_all()?;
        }
        std::fs::rename(&tmp, &path)?;
        written.push(path);
    }
    Ok(written)
}
