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
                    if cond.kind == conditions::ConditionKind::Contained
                        && !problem.requires_containment()
                    {
                        comments.push(
                            "not required by this problem (initial_in_region: optional): without it the guarantee covers the trajectories from X0 ∩ Xb only".to_string(),
                        );
                    }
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

/// The file in an output directory listing what `reachbc compile` wrote
/// there, one relative path per line: the next compile into the directory
/// removes exactly these before writing, so no stale file survives, and a
/// directory without it is not ours to change.
pub const MANIFEST: &str = ".reachbc-files";

/// Why an output tree was not written.
#[derive(Debug, thiserror::Error)]
pub enum TreeError {
    /// The directory holds files that no compile wrote.
    #[error(
        "{} is not empty and was not written by `reachbc compile` (it has no {MANIFEST}): give a new or empty directory",
        .0.display()
    )]
    NotOurs(PathBuf),
    /// Reading, removing or writing failed.
    #[error("cannot write to {}: {}", .0.display(), .1)]
    Io(PathBuf, std::io::Error),
}

/// Writes `files` under `dir` as a fresh tree: the files a previous compile
/// listed in [`MANIFEST`] are removed first (with the directories they leave
/// empty), then every file is written atomically, the manifest last. A
/// non-empty `dir` without a manifest is refused.
pub fn write_tree(dir: &Path, files: &[OutputFile]) -> Result<Vec<PathBuf>, TreeError> {
    let io = |e: std::io::Error| TreeError::Io(dir.to_path_buf(), e);
    let manifest = dir.join(MANIFEST);
    if dir.is_dir() {
        match std::fs::read_to_string(&manifest) {
            Ok(listed) => {
                for rel in listed.lines().filter(|l| is_relative_inside(l)) {
                    let path = dir.join(rel);
                    match std::fs::remove_file(&path) {
                        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(e)),
                        _ => {}
                    }
                    // Directories it leaves empty go too (never `dir` itself).
                    let mut parent = path.parent();
                    while let Some(p) = parent.filter(|p| *p != dir) {
                        if std::fs::remove_dir(p).is_err() {
                            break;
                        }
                        parent = p.parent();
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                if std::fs::read_dir(dir).map_err(io)?.next().is_some() {
                    return Err(TreeError::NotOurs(dir.to_path_buf()));
                }
            }
            Err(e) => return Err(io(e)),
        }
    }
    let written = write_files(dir, files).map_err(io)?;
    let mut listing: Vec<&str> = files.iter().map(|f| f.path.as_str()).collect();
    listing.sort_unstable();
    let mut text = listing.join("\n");
    text.push('\n');
    write_files(
        dir,
        &[OutputFile {
            path: MANIFEST.to_string(),
            contents: text,
        }],
    )
    .map_err(io)?;
    Ok(written)
}

/// Whether a manifest line names a file inside the directory (a hand-edited
/// manifest must not make compile delete anything outside it).
fn is_relative_inside(line: &str) -> bool {
    let p = Path::new(line);
    !line.is_empty()
        && p.is_relative()
        && p.components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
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
