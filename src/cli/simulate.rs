//! `reachbc simulate`: trajectories from the initial box, the working
//! region that encloses them, and its bloating.

use super::args::{BackendArg, MethodArg, SimulateArgs};
use super::common::{held_inputs, initial_override, load, pick_problem, plot_axes};
use super::{CliError, Outcome};
use reachbc::ir::{Problem, Spec};
use reachbc::sim::integrate::{Field, Method};
use reachbc::sim::region::{Bloat, RegionKind, WorkingRegion};
use reachbc::sim::simulate::{self, Backend, CompiledField};
use reachbc::symbolic::rational;
use serde_json::{Value, json};

/// One line per row of a region: `lo <= form <= hi`.
pub fn region_lines(spec: &Spec, r: &WorkingRegion) -> String {
    r.rows
        .iter()
        .map(|row| {
            let form: Vec<String> = row
                .terms
                .iter()
                .enumerate()
                .map(|(k, (i, s))| {
                    let name = &spec.states[*i];
                    match (k, *s > 0.0) {
                        (0, true) => name.clone(),
                        (0, false) => format!("-{name}"),
                        (_, true) => format!(" + {name}"),
                        (_, false) => format!(" - {name}"),
                    }
                })
                .collect();
            format!("  {} <= {} <= {}\n", row.lo, form.concat(), row.hi)
        })
        .collect()
}

/// `reachbc simulate`.
pub fn run(a: &SimulateArgs) -> Result<Outcome, CliError> {
    // Long by design: formats the report (text and JSON) of the whole `simulate` command
    // and its optional plot.
    let spec = load(&a.target.spec)?;
    let problem = pick_problem(&spec, a.target.problem.as_deref())?;
    let exact = initial_override(&spec, problem, a.instance.initial.as_deref())?;
    let bounds = reachbc::synth::float_box(&exact);
    let given = held_inputs(&spec, problem, a.instance.input.as_deref())?;
    // The instance simulated: `--input`'s ranges (over the problem's), and
    // `--initial`'s box whatever the spec's set.
    let instance =
        reachbc::model::instance::Instance::of(&spec, problem).with_input_ranges(&given.ranges);
    let instance = match a.instance.initial {
        Some(_) => instance.with_initial(&exact),
        None => instance,
    };
    let (sim_spec, sim_problem) = instance.into_parts();
    let backend = match a.backend {
        BackendArg::Jit => Backend::Jit,
        BackendArg::Interpreter => Backend::Interpreter,
    };
    let compiled = CompiledField::new(&sim_spec, &sim_problem, backend)
        .map_err(|e| CliError::Input(e.to_string()))?;
    // Each open input's value, or the range its constant lies in.
    let (_, symbolic) = reachbc::model::closed_loop(&sim_spec, &sim_problem);
    let ranges: Vec<(f64, f64)> = compiled
        .inputs
        .iter()
        .map(|n| {
            if let Some((_, v)) = given.values.iter().find(|(m, _)| m == n) {
                let v = rational::to_f64(v);
                return (v, v);
            }
            let range = symbolic
                .iter()
                .find(|s| &s.name == n)
                .and_then(|s| s.range.as_ref());
            range.map_or((f64::NAN, f64::NAN), |(lo, hi)| {
                (rational::to_f64(lo), rational::to_f64(hi))
            })
        })
        .collect();
    // Inputs known only by range: simulated under each scenario.
    let scenarios = simulate::input_scenarios(&ranges);
    let (mut settings, bloat) = settings(a, problem)?;
    settings.domain = simulate::domain_box(&spec, problem);
    let horizon = settings.horizon;
    let (epsilon, relative) = match bloat {
        Bloat::Absolute(e) => (e, false),
        Bloat::Relative(e) | Bloat::Widened(e) => (e, true),
    };
    let fields: Vec<Field<'_>> = scenarios
        .iter()
        .map(|p| Field::new(compiled.function.as_ref(), p.clone()))
        .collect();
    // A set that is not a box is simulated from points inside it (of its
    // bounding box's samples), as synthesis does; `--initial` gives a box.
    let sim =
        simulate::simulate_initial_under(&fields, &sim_spec, &sim_problem, &bounds, &settings)
            .map_err(|e| CliError::Input(e.to_string()))?;
    let bloated = sim.bloated(bloat);
    let left = sim
        .trajectories
        .iter()
        .filter(|t| t.ends_before(horizon))
        .count();

    let mut text = format!(
        "simulated {} trajectories of problem `{}` over [0, {horizon}] ({} samples + vertices, seed {}), {} points\n",
        sim.trajectories.len(),
        problem.name,
        settings.samples,
        settings.seed,
        sim.points()
    );
    if scenarios.len() > 1 {
        text.push_str(&format!(
            "held inputs known by range ({}): simulated under {} scenarios of their values (the ranges' centre and corners)\n",
            compiled
                .inputs
                .iter()
                .zip(&ranges)
                .filter(|(_, (lo, hi))| lo < hi)
                .map(|(n, (lo, hi))| format!("{n} in [{lo}, {hi}]"))
                .collect::<Vec<_>>()
                .join(", "),
            scenarios.len()
        ));
    }
    if left > 0 {
        text.push_str(&format!(
            "{left} trajector{} left the domain `{}` and end there\n",
            if left == 1 { "y" } else { "ies" },
            spec.sets[problem.domain].name
        ));
    }
    let kind = if settings.kind == RegionKind::Box {
        "box"
    } else {
        "octagon"
    };
    text.push_str(&format!(
        "working region ({kind}):\n{}",
        region_lines(&spec, &sim.region)
    ));
    text.push_str(&format!(
        "bloated ({} epsilon = {epsilon}):\n{}",
        if relative { "relative" } else { "absolute" },
        region_lines(&spec, &bloated)
    ));
    if let Some(path) = &a.plot.plot {
        let axes = plot_axes(&spec, a.plot.axes.as_deref())?;
        let unsafe_set = problem
            .unsafe_set
            .map(|u| reachbc::model::formula::membership(&spec, u));
        let plot = reachbc::plot::SimulationPlot {
            title: format!(
                "{} / {}: traces, X0, octagon and bloated octagon",
                spec.name, problem.name
            ),
            axis_names: (spec.states[axes.0].clone(), spec.states[axes.1].clone()),
            axes,
            traces: &sim.trajectories,
            initial: &bounds,
            region: &sim.region,
            bloated: Some(&bloated),
            level_set: None,
            unsafe_set: unsafe_set.as_ref(),
            initial_set: None,
            region_set: None,
            states: &spec.states,
            tube: &[],
            tube_label: "",
        };
        reachbc::plot::write(path, &plot)?;
        text.push_str(&format!("plot written to {}\n", path.display()));
    }
    let initial: serde_json::Map<String, Value> = spec
        .states
        .iter()
        .zip(&bounds)
        .map(|(s, (lo, hi))| (s.clone(), json!([lo, hi])))
        .collect();
    let value = json!({
        "ok": true,
        "problem": problem.name,
        "states": spec.states,
        "initial": initial,
        "inputs": compiled.inputs.iter().zip(&ranges).map(|(n, &(lo, hi))| (n.clone(), if lo == hi { json!(lo) } else { json!([lo, hi]) })).collect::<serde_json::Map<_, _>>(),
        "input_scenarios": scenarios.len(),
        "horizon": horizon,
        "seed": settings.seed,
        "samples": settings.samples,
        "region_kind": kind,
        "bloat": if relative { "relative" } else { "absolute" },
        "epsilon": epsilon,
        "trajectories": sim.trajectories.len(),
        "points": sim.points(),
        "region": sim.region.constraints(),
        "bloated": bloated.constraints(),
        "plot": a.plot.plot.as_ref().map(|p| p.display().to_string()),
    });
    Ok(Outcome::ok(text, value))
}

/// The simulation settings and the bloat: the command line's, else the
/// problem's `simulation:` section, else the defaults.
fn settings(a: &SimulateArgs, problem: &Problem) -> Result<(simulate::Settings, Bloat), CliError> {
    let horizon = match (a.horizon, &problem.horizon) {
        (Some(h), _) => h,
        (None, Some(h)) => rational::to_f64(h),
        (None, None) => {
            return Err(CliError::Input(format!(
                "problem `{}` has no `horizon`: give --horizon",
                problem.name
            )));
        }
    };
    let mut settings = simulate::Settings::new(horizon);
    let sim_spec = &problem.simulation;
    settings.samples = a.samples.or(sim_spec.samples).unwrap_or(32);
    settings.seed = a.seed.or(sim_spec.seed).unwrap_or(0);
    settings.kind = if a.box_region || sim_spec.box_region {
        RegionKind::Box
    } else {
        RegionKind::Octagon
    };
    settings.method = match a.method {
        MethodArg::Dopri5 => Method::default_for(horizon),
        MethodArg::Rk4 if a.step > 0.0 && a.step.is_finite() => Method::Rk4 { step: a.step },
        MethodArg::Rk4 => {
            return Err(CliError::Input(format!(
                "--step must be positive, found {}",
                a.step
            )));
        }
    };
    let (epsilon, relative) = match (a.epsilon, &sim_spec.bloat) {
        (Some(e), _) => (e, a.relative),
        (None, Some(b)) => (rational::to_f64(&b.epsilons[0]), b.relative),
        (None, None) => (0.0, a.relative),
    };
    let bloat = if relative {
        Bloat::Relative(epsilon)
    } else {
        Bloat::Absolute(epsilon)
    };
    Ok((settings, bloat))
}
