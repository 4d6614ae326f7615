//! `reachbc compile`: the model dump and the SMT-LIB files of every
//! problem, certificate and condition, or of one certificate file.

use super::args::CompileArgs;
use super::common::{load, pick_problem};
use super::{CliError, Outcome};
use reachbc::back::{self, OutputFile, smtlib::SmtOptions};
use serde_json::json;
use std::path::Path;

/// `reachbc compile`.
pub fn run(a: &CompileArgs) -> Result<Outcome, CliError> {
    let spec = load(&a.spec)?;
    let options = SmtOptions {
        dreal_precision: a.dreal_precision.clone(),
    };
    let files = match &a.certificate_file {
        None => reachbc::compile(&spec, &options),
        Some(path) => {
            let problem = pick_problem(&spec, a.problem.as_deref())?;
            let name = match &a.name {
                Some(n) => directory_name(n)?,
                None => stem_name(path),
            };
            let (s, p, coefficients, _) = super::verify::certificate_file(&spec, problem, path)?;
            reachbc::compile_certificate(&s, &p, &name, &coefficients, &options)
        }
    };
    let files: Vec<OutputFile> = files
        .into_iter()
        .filter(|f| {
            a.dialect.is_empty()
                || f.path == "model.txt"
                || a.dialect
                    .iter()
                    .any(|d| f.path.starts_with(&format!("{}/", d.name())))
        })
        .collect();
    let paths = write_owned_tree(&a.out, &files)?;
    let text = format!(
        "{}: wrote {} file(s) under {}\n",
        a.spec.display(),
        paths.len(),
        a.out.display()
    );
    Ok(Outcome::ok(
        text,
        json!({"ok": true, "spec": spec.name, "out": a.out.display().to_string(), "files": paths}),
    ))
}

/// Writes `files` as a fresh tree under `dir` ([`back::write_tree`]), with
/// its refusals as CLI errors; returns the paths written.
pub fn write_owned_tree(dir: &Path, files: &[OutputFile]) -> Result<Vec<String>, CliError> {
    let written = back::write_tree(dir, files).map_err(|e| match e {
        back::TreeError::NotOurs(_) => CliError::Input(e.to_string()),
        back::TreeError::Io(..) => CliError::Io(e.to_string()),
    })?;
    Ok(written.iter().map(|p| p.display().to_string()).collect())
}

/// A certificate's directory name as given: one path component of letters,
/// digits, `_`, `-` and `.`, not starting with `.`, and not the template's.
fn directory_name(name: &str) -> Result<String, CliError> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name != back::TEMPLATE_DIR
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(name.to_string())
    } else {
        Err(CliError::Input(format!(
            "--name `{name}`: a certificate's directory name is letters, digits, `_`, `-` and `.` (not first), and not `{}`",
            back::TEMPLATE_DIR
        )))
    }
}

/// A directory name from a certificate file's name: its stem, with every
/// other character replaced by `_`.
fn stem_name(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if clean.is_empty() || clean == back::TEMPLATE_DIR {
        format!("certificate_{clean}")
    } else {
        clean
    }
}
