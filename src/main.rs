//! The `reachbc` command line.

use clap::{Parser, Subcommand};
use reachbc::back::{self, smtlib::Dialect, smtlib::SmtOptions};
use reachbc::front::Spec;
use reachbc::front::spec::render_diagnostics;
use reachbc::model::BarrierModel;
use reachbc::symbolic::{poly, rational};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exit code for mistakes in the user's input (spec or arguments).
const USER_ERROR: u8 = 2;
/// Exit code for failures of the environment (I/O).
const ENV_ERROR: u8 = 1;

#[derive(Parser)]
#[command(
    name = "reachbc",
    version,
    about = "Safe reach sets via barrier certificates: compile a YAML model spec to a symbolic model and SMT-LIB.",
    long_about = "reachbc reads a YAML spec describing a dynamical system (states, inputs, dynamics), its \
controllers, named sets (initial, unsafe, domain, working region), polynomial certificate templates and \
barrier problems. It builds the exact symbolic model (closed-loop vector field, template \
B(a,x) = sum a_i m_i(x) and its Lie derivative) and emits SMT-LIB queries for Z3, cvc5 and dReal.\n\n\
Every query file asserts the NEGATION of one certificate condition: `unsat` proves the condition.\n\n\
Examples:\n  reachbc check spec/car.yaml\n  reachbc compile spec/linear_real.yaml --out generated/linear_real\n  \
reachbc lie spec/linear_complex.yaml --certificate valid\n\n\
Exit codes: 0 success, 2 error in the spec or the arguments (located diagnostics), 1 I/O failure.\n\
The spec language is documented in spec/README.md."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and check a spec; report what it declares or every error found.
    Check {
        /// The YAML spec file.
        spec: PathBuf,
        /// Print one JSON object ({ok, diagnostics, spec}) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Build the symbolic model and write model.txt plus SMT-LIB files
    /// (DIR/<dialect>/<problem>/<certificate or template>/<condition>.smt2).
    Compile {
        /// The YAML spec file.
        spec: PathBuf,
        /// Output directory (created if missing; existing files are replaced).
        #[arg(long, short)]
        out: PathBuf,
        /// Emit only these dialects (comma separated: z3, cvc5, dreal). Default: all.
        #[arg(long, value_delimiter = ',')]
        dialect: Vec<String>,
        /// dReal's precision δ, written as (set-option :precision δ).
        #[arg(long, default_value = "0.001")]
        dreal_precision: String,
        /// Print one JSON object ({ok, files, ...}) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print the Lie derivative dB/dt = grad B . f of a problem's template
    /// (symbolic coefficients a_i) or of one of its certificates.
    Lie {
        /// The YAML spec file.
        spec: PathBuf,
        /// Problem name (default: the only problem, if there is one).
        #[arg(long, short)]
        problem: Option<String>,
        /// A certificate of the problem, by name (default: the template).
        #[arg(long, short)]
        certificate: Option<String>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// A failure to report: message and exit code, plus JSON diagnostics.
struct Failure {
    code: u8,
    text: String,
    json: Value,
}

fn user_error(message: String) -> Failure {
    Failure {
        code: USER_ERROR,
        json: json!({"ok": false, "error": message, "diagnostics": []}),
        text: format!("error: {message}"),
    }
}

fn load(path: &Path) -> Result<Spec, Failure> {
    reachbc::load_spec(path)
        .map(|(s, _)| s)
        .map_err(|(diags, source)| Failure {
            code: USER_ERROR,
            text: format!(
                "{}\n{} error(s) in {}",
                render_diagnostics(&diags, &source).trim_end(),
                diags.len(),
                path.display()
            ),
            json: json!({"ok": false, "diagnostics": diags}),
        })
}

fn summary(spec: &Spec) -> Value {
    json!({
        "name": spec.name,
        "states": spec.states,
        "inputs": spec.inputs,
        "parameters": spec.parameters.iter().map(|(n, v)| json!({"name": n, "value": v.to_string(), "approx": rational::to_f64(v)})).collect::<Vec<_>>(),
        "controllers": spec.controllers.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        "sets": spec.sets.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "templates": spec.templates.iter().map(|t| json!({
            "name": t.name,
            "states": poly::template_vars(t, &spec.states),
            "degree": t.degree,
            "basis": poly::basis_names(t, &spec.states),
        })).collect::<Vec<_>>(),
        "problems": spec.problems.iter().map(|p| json!({
            "name": p.name,
            "mode": p.mode,
            "template": spec.templates[p.template].name,
            "certificates": p.certificates.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

fn check(path: &Path) -> Result<(String, Value), Failure> {
    let spec = load(path)?;
    let mut text = format!(
        "{}: ok: system `{}` with {} state(s), {} input(s), {} set(s), {} template(s), {} problem(s)\n",
        path.display(),
        spec.name,
        spec.states.len(),
        spec.inputs.len(),
        spec.sets.len(),
        spec.templates.len(),
        spec.problems.len()
    );
    for p in &spec.problems {
        let t = &spec.templates[p.template];
        text.push_str(&format!(
            "  problem `{}`: {} mode, template `{}` ({} coefficients), {} certificate(s)\n",
            p.name,
            p.mode.as_str(),
            t.name,
            t.basis.len(),
            p.certificates.len()
        ));
    }
    Ok((
        text,
        json!({"ok": true, "diagnostics": [], "spec": summary(&spec)}),
    ))
}

fn compile(
    path: &Path,
    out: &Path,
    dialects: &[String],
    precision: &str,
) -> Result<(String, Value), Failure> {
    let dreal_precision = rational::parse_decimal(precision)
        .ok()
        .filter(|q| rational::sign(q) > 0)
        .ok_or_else(|| {
            user_error(format!(
                "--dreal-precision must be a positive decimal, found `{precision}`"
            ))
        })?;
    let mut wanted = Vec::new();
    for d in dialects {
        match Dialect::from_name(d.trim()) {
            Some(x) => wanted.push(x),
            None => {
                return Err(user_error(format!(
                    "unknown dialect `{d}` (expected z3, cvc5 or dreal)"
                )));
            }
        }
    }
    let spec = load(path)?;
    let files = back::compile(&spec, &SmtOptions { dreal_precision });
    let files: Vec<_> = files
        .into_iter()
        .filter(|f| {
            wanted.is_empty()
                || f.path == "model.txt"
                || wanted
                    .iter()
                    .any(|d| f.path.starts_with(&format!("{}/", d.name())))
        })
        .collect();
    let written = back::write_files(out, &files).map_err(|e| Failure {
        code: ENV_ERROR,
        text: format!("error: cannot write to {}: {e}", out.display()),
        json: json!({"ok": false, "error": format!("cannot write to {}: {e}", out.display()), "diagnostics": []}),
    })?;
    let paths: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    let text = format!(
        "{}: wrote {} file(s) under {}\n",
        path.display(),
        paths.len(),
        out.display()
    );
    Ok((
        text,
        json!({"ok": true, "spec": spec.name, "out": out.display().to_string(), "files": paths}),
    ))
}

fn lie(
    path: &Path,
    problem: Option<&str>,
    certificate: Option<&str>,
) -> Result<(String, Value), Failure> {
    let spec = load(path)?;
    let names: Vec<&str> = spec.problems.iter().map(|p| p.name.as_str()).collect();
    let p = match problem {
        Some(n) => spec.problem(n).ok_or_else(|| {
            user_error(format!(
                "no problem `{n}` in the spec (problems: {})",
                names.join(", ")
            ))
        })?,
        None if spec.problems.len() == 1 => &spec.problems[0],
        None => {
            return Err(user_error(format!(
                "the spec has {} problems; choose one with --problem ({})",
                names.len(),
                names.join(", ")
            )));
        }
    };
    let model = BarrierModel::build(&spec, p);
    let (label, b, l) = match certificate {
        None => (
            "template".to_string(),
            model.barrier_template(),
            model.lie_template(),
        ),
        Some(c) => {
            let cert = p.certificates.iter().find(|x| x.name == c).ok_or_else(|| {
                let known: Vec<&str> = p.certificates.iter().map(|x| x.name.as_str()).collect();
                user_error(format!(
                    "problem `{}` has no certificate `{c}` (certificates: {})",
                    p.name,
                    known.join(", ")
                ))
            })?;
            (
                format!("certificate `{c}`"),
                model.barrier(&cert.coefficients),
                model.lie(&cert.coefficients),
            )
        }
    };
    let mut text = format!("problem `{}`, {label}\nB = {b}\ndB/dt = {l}\n", p.name);
    if certificate.is_none() {
        text.push_str("basis Lie derivatives:\n");
        for (i, (m, lm)) in model.basis.iter().zip(&model.lie_basis).enumerate() {
            text.push_str(&format!("  [{i}] d({m})/dt = {lm}\n"));
        }
    }
    let value = json!({
        "ok": true,
        "problem": p.name,
        "certificate": certificate,
        "states": spec.states,
        "barrier": b.to_string(),
        "lie": l.to_string(),
        "basis": model.basis.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
        "lie_basis": model.lie_basis.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
    });
    Ok((text, value))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let (json_out, result) = match &cli.command {
        Command::Check { spec, json } => (*json, check(spec)),
        Command::Compile {
            spec,
            out,
            dialect,
            dreal_precision,
            json,
        } => (*json, compile(spec, out, dialect, dreal_precision)),
        Command::Lie {
            spec,
            problem,
            certificate,
            json,
        } => (*json, lie(spec, problem.as_deref(), certificate.as_deref())),
    };
    match result {
        Ok((text, value)) => {
            if json_out {
                println!("{value}");
            } else {
                print!("{text}");
            }
            ExitCode::SUCCESS
        }
        Err(f) => {
            if json_out {
                println!("{}", f.json);
            } else {
                eprintln!("{}", f.text);
            }
            ExitCode::from(f.code)
        }
    }
}
