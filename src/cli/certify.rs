//! `reachbc certify`: one instance certified online by a trained MetaNN
//! (predict, verify, repair).

use super::args::{CertifyArgs, RegionArg};
use super::common::{initial_override, input_values, load, pick_problem};
use super::synth::{NOT_CERTIFIED, plot_certificate};
use super::{CliError, Outcome};
use reachbc::learn::metann;
use reachbc::model::instance::Instance;
use serde_json::json;

/// `reachbc certify`.
pub fn run(a: &CertifyArgs) -> Result<Outcome, CliError> {
    let spec = load(&a.target.spec)?;
    let problem = pick_problem(&spec, a.target.problem.as_deref())?;
    let net = metann::MetaNet::load(&a.model, &spec, problem).map_err(CliError::from)?;
    let initial = initial_override(&spec, problem, a.instance.initial.as_deref())?;
    let inputs = input_values(&spec, problem, a.instance.input.as_deref())?;
    let (ispec, iproblem) = Instance::of(&spec, problem)
        .with_initial(&initial)
        .with_inputs(&inputs)
        .into_parts();
    let features = metann::features(&initial, &inputs, &net.meta.features);
    let mut options =
        metann::CertifyOptions::for_problem(problem, a.timeout).map_err(CliError::from)?;
    if a.region == RegionArg::Declared {
        options.region = Some(super::synth::declared_region(&ispec, &iproblem)?);
    }
    let c =
        metann::certify(&net, &ispec, &iproblem, &features, &options).map_err(CliError::from)?;
    if let Some(path) = &a.plot.plot {
        plot_certificate(
            &spec,
            problem,
            &c.synthesis,
            &initial,
            None,
            a.plot.axes.as_deref(),
            path,
        )?;
    }
    let mut record = c
        .synthesis
        .to_record(&ispec, options.mode, &initial, &inputs);
    record.guarantee = reachbc::synth::guarantee::of_synthesis(
        &ispec,
        &iproblem,
        options.mode,
        &c.synthesis,
        &initial,
        1,
        None,
        None,
    );
    let mut value = serde_json::to_value(&record).unwrap_or(serde_json::Value::Null);
    value["path"] = json!(c.path);
    value["prediction_failure"] = json!(c.prediction_failure);
    value["prediction"] = json!(c.prediction);
    value["times"] = json!(c.times);
    let mut text = format!(
        "problem `{}`: {} in {:.2} ms (predict {:.3} ms, simulate {:.3} ms, verify {:.3} ms, repair {:.3} ms)\n  B(x) = {}   (coefficients to 4 digits; exact in --json)\n",
        problem.name,
        c.path.describe(),
        1e3 * c.synthesis.seconds,
        1e3 * c.times.predict,
        1e3 * c.times.simulate,
        1e3 * c.times.verify,
        1e3 * c.times.repair,
        super::common::rounded_polynomial(&record)
    );
    if let Some(g) = &record.guarantee {
        text.push_str(&format!("  {}\n", reachbc::synth::guarantee::describe(g)));
    }
    Ok(Outcome {
        text,
        value,
        code: if c.synthesis.certified {
            0
        } else {
            NOT_CERTIFIED
        },
    })
}
