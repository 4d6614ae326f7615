//! The `reachbc` command line: one module per subcommand, each calling the
//! library and formatting its result as text or JSON. [`args`] holds the
//! grammar; [`run`] dispatches; errors carry their exit code in their type.

pub mod args;
mod bench;
mod certify;
mod check;
mod common;
mod compile;
mod dataset;
mod evaluate;
mod lie;
mod plan;
mod reach;
mod simulate;
mod synth;
mod train;
mod verify;

use args::Command;
use reachbc::front::Diagnostic;
use serde_json::{Value, json};
use std::process::ExitCode;

/// Exit code for mistakes in the user's input (spec or arguments).
pub const USER_ERROR: u8 = 2;
/// Exit code for failures of the environment (I/O).
pub const ENV_ERROR: u8 = 1;

/// What a subcommand prints on success: text, the JSON object, and the
/// exit code (0, or the code of a negative verdict: invalid, unknown, not
/// certified, a collision).
pub struct Outcome {
    /// The text report.
    pub text: String,
    /// The `--json` object.
    pub value: Value,
    /// The exit code.
    pub code: u8,
}

impl Outcome {
    /// A successful outcome with exit code 0.
    pub fn ok(text: String, value: Value) -> Outcome {
        Outcome {
            text,
            value,
            code: 0,
        }
    }
}

/// Why a subcommand failed; the exit code follows from the variant.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The spec has errors: located diagnostics, rendered against its source.
    #[error("{rendered}")]
    Spec {
        /// The diagnostics, in source order.
        diagnostics: Vec<Diagnostic>,
        /// Their rendering with carets, and a count.
        rendered: String,
    },
    /// The spec file cannot be read (exit code 1): one diagnostic at 1:1.
    #[error("{rendered}")]
    Unreadable {
        /// The diagnostic.
        diagnostics: Vec<Diagnostic>,
        /// Its rendering.
        rendered: String,
    },
    /// A mistake in the arguments or in an input file (exit code 2).
    #[error("{0}")]
    Input(String),
    /// The environment failed: a file could not be written (exit code 1).
    #[error("{0}")]
    Io(String),
    /// Nothing to certify with: the input is fine, but a proof this search
    /// needs cannot be had (a settling enclosure that may meet the unsafe
    /// set, say). Reported as not certified (exit code 5).
    #[error("{0}")]
    NotProved(String),
}

impl From<reachbc::plot::PlotError> for CliError {
    fn from(e: reachbc::plot::PlotError) -> Self {
        match e {
            reachbc::plot::PlotError::Format(_) => CliError::Input(e.to_string()),
            reachbc::plot::PlotError::Draw(_) | reachbc::plot::PlotError::Write(..) => {
                CliError::Io(e.to_string())
            }
        }
    }
}

/// Library errors that are the input's fault (the spec, the arguments or
/// an input file's content): exit code 2.
macro_rules! input_errors {
    ($($t:ty),* $(,)?) => {$(
        impl From<$t> for CliError {
            fn from(e: $t) -> Self {
                CliError::Input(e.to_string())
            }
        }
    )*};
}

input_errors!(
    reachbc::ir::NoHorizon,
    reachbc::model::instance::InstanceError,
    reachbc::exec::function::CompileError,
    reachbc::sim::integrate::IntegrationError,
    reachbc::synth::SynthError,
    reachbc::plan::PlanError,
    reachbc::verify::certificate::RecordError,
);

impl From<reachbc::learn::LearnError> for CliError {
    fn from(e: reachbc::learn::LearnError) -> Self {
        match e {
            reachbc::learn::LearnError::Io { .. } => CliError::Io(e.to_string()),
            _ => CliError::Input(e.to_string()),
        }
    }
}

impl CliError {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Spec { .. } | CliError::Input(_) => USER_ERROR,
            CliError::Unreadable { .. } | CliError::Io(_) => ENV_ERROR,
            CliError::NotProved(_) => synth::NOT_CERTIFIED,
        }
    }

    /// The `--json` error object (`ok: false`, `diagnostics`, and `error`
    /// for errors that are not located in the spec).
    pub fn to_json(&self) -> Value {
        match self {
            CliError::Spec { diagnostics, .. } | CliError::Unreadable { diagnostics, .. } => {
                json!({"ok": false, "diagnostics": diagnostics})
            }
            CliError::Input(m) | CliError::Io(m) => {
                json!({"ok": false, "error": m, "diagnostics": []})
            }
            CliError::NotProved(m) => json!({"ok": true, "certified": false, "failure": m}),
        }
    }

    /// The text printed on standard error.
    pub fn to_text(&self) -> String {
        match self {
            CliError::Spec { rendered, .. } | CliError::Unreadable { rendered, .. } => {
                rendered.clone()
            }
            CliError::Input(m) | CliError::Io(m) => format!("error: {m}"),
            CliError::NotProved(m) => format!("NOT CERTIFIED: {m}"),
        }
    }
}

/// The wall-clock limit of a subcommand that has one (`verify` of one
/// certificate, `synth`, `certify`: their `--timeout`, with 5% and 30 ms for
/// starting and printing), and the outcome reported when it is reached
/// first. The limit is enforced by `main`, which stops waiting for the
/// subcommand: whatever it was doing (building a model, a solver call that
/// ignores its own timer), the process ends on time and says so.
pub fn wall_limit(command: &Command) -> Option<(std::time::Duration, Outcome)> {
    let (limit, what, code) = match command {
        Command::Verify(a) if a.dataset.is_none() => (a.timeout, "verification", verify::UNKNOWN),
        Command::Synth(a) => (
            a.timeout.unwrap_or(synth::TIMEOUT),
            "synthesis",
            synth::NOT_CERTIFIED,
        ),
        Command::Reach(a) => (
            a.synth.timeout.unwrap_or(reach::TIMEOUT),
            "synthesis",
            synth::NOT_CERTIFIED,
        ),
        Command::Certify(a) => (a.timeout, "certification", synth::NOT_CERTIFIED),
        _ => return None,
    };
    let seconds = limit.as_secs_f64();
    let message = format!("the time limit of {seconds} s was reached before the {what} finished");
    let value = if code == verify::UNKNOWN {
        json!({"ok": true, "verdict": "unknown", "timed_out": true, "limit_seconds": seconds, "failure": message})
    } else {
        json!({"ok": true, "certified": false, "timed_out": true, "limit_seconds": seconds, "failure": message})
    };
    let word = if code == verify::UNKNOWN {
        "UNKNOWN"
    } else {
        "NOT CERTIFIED"
    };
    let outcome = Outcome {
        text: format!("{word}: {message}\n"),
        value,
        code,
    };
    Some((
        limit + limit / 20 + std::time::Duration::from_millis(30),
        outcome,
    ))
}

/// Runs one subcommand.
pub fn run(command: &Command) -> Result<Outcome, CliError> {
    match command {
        Command::Check { spec, .. } => check::run(spec),
        Command::Compile(a) => compile::run(a),
        Command::Lie {
            target,
            certificate,
            ..
        } => lie::run(target, certificate.as_deref()),
        Command::Simulate(a) => simulate::run(a),
        Command::Verify(a) => verify::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Reach(a) => reach::run(a),
        Command::Dataset(c) => dataset::run(c),
        Command::Train(a) => train::run(a),
        Command::Certify(a) => certify::run(a),
        Command::Evaluate(a) => evaluate::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Bench(a) => bench::run(a),
    }
}

/// Prints the outcome (text or JSON) and returns the exit code.
pub fn report(result: Result<Outcome, CliError>, json: bool) -> ExitCode {
    match result {
        Ok(o) => {
            if json {
                print_stdout(&format!("{}\n", o.value));
            } else {
                print_stdout(&o.text);
            }
            ExitCode::from(o.code)
        }
        Err(e) => {
            if json {
                print_stdout(&format!("{}\n", e.to_json()));
            } else {
                eprintln!("{}", e.to_text());
            }
            ExitCode::from(e.exit_code())
        }
    }
}

/// Writes to standard output. A reader that has gone away (`reachbc ... |
/// head`) is not an error of ours: the rest of the output is dropped
/// quietly instead of panicking as `print!` would.
fn print_stdout(text: &str) {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
}
