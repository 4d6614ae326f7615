//! What several subcommands share: loading the spec, choosing the problem,
//! reading `name=value` lists, instances, plot axes and progress bars.

use super::CliError;
use super::args::InstanceArgs;
use reachbc::ir::{Problem, Spec};
use reachbc::model::instance::{self, ExactBox, HeldInputs};
use reachbc::symbolic::rational::Rational;
use reachbc::verify::certificate;
use std::path::Path;

/// Reads and checks a spec; its errors become located diagnostics.
pub fn load(path: &Path) -> Result<Spec, CliError> {
    load_with_source(path).map(|(spec, _)| spec)
}

/// [`load`], with the spec's text (to render warnings against).
pub fn load_with_source(path: &Path) -> Result<(Spec, String), CliError> {
    let file = path.display().to_string();
    let render = |diagnostics: &[reachbc::front::Diagnostic], source: &str| {
        format!(
            "{}\n{} error(s) in {}",
            reachbc::front::render_diagnostics(diagnostics, source).trim_end(),
            diagnostics.len(),
            path.display()
        )
    };
    let source = reachbc::read_bounded(path, reachbc::MAX_SPEC_BYTES).map_err(|e| {
        let diagnostics = vec![reachbc::front::Diagnostic::error(
            &file,
            reachbc::front::Span::at(1, 1, 1),
            format!("cannot read spec: {e}"),
        )];
        CliError::Unreadable {
            rendered: render(&diagnostics, ""),
            diagnostics,
        }
    })?;
    let spec =
        reachbc::front::parse_spec(&source, &file).map_err(|diagnostics| CliError::Spec {
            rendered: render(&diagnostics, &source),
            diagnostics,
        })?;
    Ok((spec, source))
}

/// Prints the warnings about `problem` ([`reachbc::front::problem_warnings`])
/// to stderr, rendered against the spec's text at `path`.
pub fn eprint_problem_warnings(spec: &Spec, problem: &Problem, path: &Path) {
    let warnings = reachbc::front::problem_warnings(spec, problem, &path.display().to_string());
    if warnings.is_empty() {
        return;
    }
    let source = reachbc::read_bounded(path, reachbc::MAX_SPEC_BYTES).unwrap_or_default();
    eprintln!(
        "{}",
        reachbc::front::render_diagnostics(&warnings, &source).trim_end()
    );
}

/// The spec's warnings ([`reachbc::front::warnings`]) rendered against its
/// text, empty when there are none.
pub fn rendered_warnings(
    spec: &Spec,
    path: &Path,
    source: &str,
) -> (Vec<reachbc::front::Diagnostic>, String) {
    let warnings = reachbc::front::warnings(spec, &path.display().to_string());
    let text = if warnings.is_empty() {
        String::new()
    } else {
        format!(
            "{}\n",
            reachbc::front::render_diagnostics(&warnings, source).trim_end()
        )
    };
    (warnings, text)
}

/// The problem named on the command line, or the only one.
pub fn pick_problem<'s>(spec: &'s Spec, problem: Option<&str>) -> Result<&'s Problem, CliError> {
    let names: Vec<&str> = spec.problems.iter().map(|p| p.name.as_str()).collect();
    match problem {
        Some(n) => spec.problem(n).ok_or_else(|| {
            CliError::Input(format!(
                "no problem `{n}` in the spec (problems: {})",
                names.join(", ")
            ))
        }),
        None if spec.problems.len() == 1 => Ok(&spec.problems[0]),
        None => Err(CliError::Input(format!(
            "the spec has {} problems; choose one with --problem ({})",
            names.len(),
            names.join(", ")
        ))),
    }
}

/// Parses `name=value,...` with each name in `names`.
pub fn assignments(
    text: &str,
    names: &[String],
    what: &str,
) -> Result<Vec<(usize, String)>, CliError> {
    let mut out = Vec::new();
    for part in text.split(',').filter(|p| !p.trim().is_empty()) {
        let (name, value) = part.split_once('=').ok_or_else(|| {
            CliError::Input(format!("{what}: expected `name=value`, found `{part}`"))
        })?;
        let i = names.iter().position(|n| n == name.trim()).ok_or_else(|| {
            CliError::Input(format!(
                "{what}: unknown name `{}` (expected one of {})",
                name.trim(),
                names.join(", ")
            ))
        })?;
        out.push((i, value.trim().to_string()));
    }
    Ok(out)
}

/// An exact number written on the command line.
fn exact_number(text: &str, what: &str) -> Result<Rational, CliError> {
    certificate::Number::Text(text.trim().to_string())
        .exact(what)
        .map_err(CliError::from)
}

/// The instance the command line names: the problem's initial box with
/// `--initial` applied, and `--input` values or ranges for the open held
/// inputs.
pub fn instance(
    spec: &Spec,
    problem: &Problem,
    args: &InstanceArgs,
) -> Result<(ExactBox, HeldInputs), CliError> {
    Ok((
        initial_override(spec, problem, args.initial.as_deref())?,
        held_inputs(spec, problem, args.input.as_deref())?,
    ))
}

/// Resolves `--initial` against the problem's initial box (exact bounds).
pub fn initial_override(
    spec: &Spec,
    problem: &Problem,
    text: Option<&str>,
) -> Result<ExactBox, CliError> {
    let mut overrides = Vec::new();
    if let Some(text) = text {
        for (i, v) in assignments(text, &spec.states, "--initial")? {
            let (lo, hi) = v.split_once(':').ok_or_else(|| {
                CliError::Input(format!(
                    "--initial: expected `lo:hi` for `{}`, found `{v}`",
                    spec.states[i]
                ))
            })?;
            overrides.push((
                i,
                exact_number(lo, "--initial")?,
                exact_number(hi, "--initial")?,
            ));
        }
    }
    instance::initial_with(spec, problem, &overrides).map_err(CliError::from)
}

/// Exact values, or ranges (`lo:hi`), for held inputs left open by the
/// problem (`--input`); every open input needs one unless the problem
/// gives it a range.
pub fn held_inputs(
    spec: &Spec,
    problem: &Problem,
    text: Option<&str>,
) -> Result<HeldInputs, CliError> {
    let open = instance::open_inputs(spec, problem);
    let mut given = HeldInputs::default();
    if let Some(text) = text {
        for (i, v) in assignments(text, &open, "--input")? {
            let name = open[i].clone();
            match v.split_once(':') {
                Some((lo, hi)) => {
                    let (lo, hi) = (exact_number(lo, "--input")?, exact_number(hi, "--input")?);
                    if lo > hi {
                        return Err(CliError::Input(format!(
                            "--input: empty range for `{name}` ({lo} > {hi})"
                        )));
                    }
                    given.ranges.push((name, lo, hi));
                }
                None => given.values.push((name, exact_number(&v, "--input")?)),
            }
        }
    }
    instance::require_inputs(spec, problem, given).map_err(CliError::from)
}

/// Exact values for every held input left open by the problem
/// (`--input`), for a command that runs one instance of its family (a
/// MetaNN prediction): a range does not do.
pub fn input_values(
    spec: &Spec,
    problem: &Problem,
    text: Option<&str>,
) -> Result<Vec<(String, Rational)>, CliError> {
    let open = instance::open_inputs(spec, problem);
    let held = held_inputs(spec, problem, text)?;
    if let Some(name) = open
        .iter()
        .find(|n| !held.values.iter().any(|(m, _)| m == *n))
    {
        return Err(CliError::Input(format!(
            "--input: this command runs one instance, so `{name}` needs a value (e.g. --input {name}=1), not a range"
        )));
    }
    Ok(held.values)
}

/// The problem's horizon in seconds, or a located hint that it has none.
pub fn horizon_of(problem: &Problem) -> Result<f64, CliError> {
    problem.horizon_seconds().map_err(CliError::from)
}

/// The two states a plot shows: `--axes a,b`, else the first two. A
/// system with one state is drawn against time (`(0, 0)`: the plot module
/// puts time on the first axis).
pub fn plot_axes(spec: &Spec, axes: Option<&str>) -> Result<(usize, usize), CliError> {
    if spec.states.len() == 1 {
        return match axes {
            None => Ok((0, 0)),
            Some(_) => Err(CliError::Input(format!(
                "--axes does not apply: a system with one state (`{}`) is plotted against time",
                spec.states[0]
            ))),
        };
    }
    match axes {
        Some(t) => {
            let names: Vec<&str> = t.split(',').map(str::trim).collect();
            let idx: Option<Vec<usize>> = names
                .iter()
                .map(|n| spec.states.iter().position(|s| s == n))
                .collect();
            match idx.as_deref() {
                Some([i, j]) if i != j => Ok((*i, *j)),
                _ => Err(CliError::Input(format!(
                    "--axes needs two distinct states, e.g. --axes {}",
                    spec.states.join(",")
                ))),
            }
        }
        None => Ok((0, 1)),
    }
}

/// A progress bar on standard error, hidden under `--json` or when standard
/// error is not a terminal. `template` is indicatif's.
pub fn progress(len: u64, template: &str, json: bool) -> indicatif::ProgressBar {
    if json || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b
}

/// The certificate's polynomial with each coefficient rounded to four
/// significant digits, for reading (the proof is of the exact one).
pub fn rounded_polynomial(record: &reachbc::verify::certificate::Record) -> String {
    let Some(body) = &record.certificate else {
        return String::new();
    };
    let monomials = body.monomials.clone().unwrap_or_default();
    let mut terms = Vec::new();
    for (c, m) in body.coefficients.iter().map(|c| c.to_f64()).zip(&monomials) {
        if c == 0.0 || !c.is_finite() {
            continue;
        }
        // Below 1e-4, scientific notation: `9.313e-10`, not a row of zeros.
        let magnitude = if c.abs() < 1e-4 {
            format!("{:.3e}", c.abs())
        } else {
            let digits = (3 - c.abs().log10().floor() as i32).max(0) as usize;
            format!("{:.digits$}", c.abs())
        };
        let term = match (
            m.as_str(),
            magnitude.trim_end_matches('0').trim_end_matches('.'),
        ) {
            ("1", _) => magnitude,
            (_, "1") => m.clone(),
            _ => format!("{magnitude}*{m}"),
        };
        let sign = if c < 0.0 { "-" } else { "+" };
        terms.push((sign, term));
    }
    let mut out = String::new();
    for (k, (sign, term)) in terms.iter().enumerate() {
        match (k, *sign) {
            (0, "-") => out.push_str(&format!("-{term}")),
            (0, _) => out.push_str(term),
            (_, s) => out.push_str(&format!(" {s} {term}")),
        }
    }
    if out.is_empty() { "0".into() } else { out }
}

#[cfg(test)]
mod tests {
    use super::rounded_polynomial;
    use reachbc::verify::certificate::{CertificateBody, Number, Record};

    #[test]
    fn coefficients_are_rounded_for_reading() {
        let record = Record {
            certificate: Some(CertificateBody {
                coefficients: [-1.0, 0.31724, 9.313e-10, 0.0, 1.0]
                    .into_iter()
                    .map(Number::from)
                    .collect(),
                monomials: Some(["1", "x", "x*y", "y", "y^2"].map(String::from).to_vec()),
                polynomial: None,
            }),
            ..Record::default()
        };
        assert_eq!(
            rounded_polynomial(&record),
            "-1.000 + 0.3172*x + 9.313e-10*x*y + y^2"
        );
    }
}
