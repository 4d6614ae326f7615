//! `reachbc compile`: the model dump and the SMT-LIB files of every
//! problem, certificate and condition.

use super::args::CompileArgs;
use super::common::load;
use super::{CliError, Outcome};
use reachbc::back::{self, smtlib::SmtOptions};
use serde_json::json;

/// `reachbc compile`.
pub fn run(a: &CompileArgs) -> Result<Outcome, CliError> {
    let spec = load(&a.spec)?;
    let options = SmtOptions {
        dreal_precision: a.dreal_precision.clone(),
    };
    let files: Vec<_> = reachbc::compile(&spec, &options)
        .into_iter()
        .filter(|f| {
            a.dialect.is_empty()
                || f.path == "model.txt"
                || a.dialect
                    .iter()
                    .any(|d| f.path.starts_with(&format!("{}/", d.name())))
        })
        .collect();
    let written = back::write_tree(&a.out, &files).map_err(|e| match e {
        back::TreeError::NotOurs(_) => CliError::Input(e.to_string()),
        back::TreeError::Io(..) => CliError::Io(e.to_string()),
    })?;
    let paths: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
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
