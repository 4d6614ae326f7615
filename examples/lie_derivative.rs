//! Library use: load a spec, build a problem's symbolic model, print its
//! Lie derivative, and emit one condition as SMT-LIB for Z3.
//!
//! ```text
//! cargo run --example lie_derivative -- spec/linear_complex.yaml reach valid
//! ```

use reachbc::back::smtlib::{self, Dialect, Query, SmtOptions, Symbols};
use reachbc::model::BarrierModel;
use reachbc::model::conditions::{ConditionKind, conditions};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [spec_path, problem, certificate] = args.as_slice() else {
        eprintln!("usage: lie_derivative SPEC PROBLEM CERTIFICATE");
        return ExitCode::from(2);
    };
    let (spec, _source) = match reachbc::load_spec(spec_path.as_ref()) {
        Ok(x) => x,
        Err((diags, source)) => {
            eprintln!("{}", reachbc::front::render_diagnostics(&diags, &source));
            return ExitCode::from(2);
        }
    };
    let Some(p) = spec.problem(problem) else {
        eprintln!("no problem `{problem}`");
        return ExitCode::from(2);
    };
    let Some(cert) = p.certificates.iter().find(|c| &c.name == certificate) else {
        eprintln!("no certificate `{certificate}` in problem `{problem}`");
        return ExitCode::from(2);
    };
    let model = BarrierModel::build(&spec, p);
    let b = model.barrier(&cert.coefficients);
    let lie = model.lie(&cert.coefficients);
    println!("B(x)     = {b}");
    println!("dB/dt(x) = {lie}");

    let flow = conditions(&spec, p, &model, &b, &lie)
        .into_iter()
        .find(|c| c.kind == ConditionKind::Flow)
        .unwrap();
    let query = Query {
        comments: vec![format!("flow condition of `{certificate}`")],
        variables: spec.states.clone(),
        coefficients: 0,
        formula: &flow.query,
    };
    print!(
        "{}",
        smtlib::emit(
            &query,
            &Symbols::new(&spec.states),
            Dialect::Z3,
            &SmtOptions::default()
        )
    );
    ExitCode::SUCCESS
}
