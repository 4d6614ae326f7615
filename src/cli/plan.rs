//! `reachbc plan`: online safe planning, one run or a suite of random
//! obstacle layouts, with every applied step certified.

use super::args::PlanArgs;
use super::common::{load, plot_axes, progress};
use super::{CliError, Outcome};
use reachbc::ir::{Plan, Spec};
use reachbc::learn::metann::MetaNet;
use reachbc::plan::{self, BoxObstacle, PlanOptions, Planner};
use reachbc::symbolic::rational;
use serde_json::{Value, json};
use std::path::Path;

/// Exit code of a run whose re-simulated path hit an obstacle.
const COLLISION: u8 = 6;

/// `reachbc plan`.
pub fn run(a: &PlanArgs) -> Result<Outcome, CliError> {
    let spec = load(&a.spec)?;
    let mut the_plan = choose_plan(&spec, a)?.clone();
    if let Some(n) = a.obstacles {
        match the_plan.scenarios.as_mut() {
            Some(sc) => sc.obstacles = n as usize,
            None => {
                return Err(CliError::Input(format!(
                    "--obstacles: plan `{}` declares no `scenarios`",
                    the_plan.name
                )));
            }
        }
    }
    let the_plan = &the_plan;
    let problem = &spec.problems[the_plan.problem];
    let net = match &a.model {
        Some(m) => Some(MetaNet::load(m, &spec, problem).map_err(CliError::from)?),
        None => None,
    };
    let options = PlanOptions {
        mode: a.mode.into(),
        budget: a.budget,
        seed: a.seed,
        ..PlanOptions::default()
    };
    let layouts = plan::scenario_layouts(&spec, the_plan);
    match a.suite {
        Some(n) => run_suite(&spec, the_plan, net.as_ref(), &layouts, n, &options, a),
        None => run_one(&spec, the_plan, net.as_ref(), &layouts, options, a),
    }
}

/// A progress bar over `n` items named `what`.
fn bar(n: usize, what: &str, a: &PlanArgs) -> indicatif::ProgressBar {
    progress(
        n as u64,
        &format!("{{bar:40}} {what} {{pos}}/{{len}}  {{msg}}"),
        a.output.json,
    )
}

/// `--suite N`: the first N layouts (all for 0).
fn run_suite(
    spec: &Spec,
    the_plan: &Plan,
    net: Option<&MetaNet>,
    layouts: &[Vec<BoxObstacle>],
    n: usize,
    options: &PlanOptions,
    a: &PlanArgs,
) -> Result<Outcome, CliError> {
    if layouts.is_empty() {
        return Err(CliError::Input(format!(
            "plan `{}` declares no `scenarios`",
            the_plan.name
        )));
    }
    let n = if n == 0 {
        layouts.len()
    } else {
        n.min(layouts.len())
    };
    // Checked before the suite runs: a bad `--axes` is known at once.
    let axes = match &a.plot.plot {
        Some(_) => Some(plot_axes(spec, a.plot.axes.as_deref())?),
        None => None,
    };
    let pb = bar(n, "layout", a);
    let (mut collided, mut reached, mut stopped) = (0, 0, 0);
    let mut pictured: Vec<Pictured> = Vec::new();
    let summary = plan::run_suite(
        spec,
        the_plan,
        net,
        &layouts[..n],
        options,
        &mut |row, run, route| {
            if let Some(axes) = axes
                && pictured.len() < SUITE_PICTURE_LAYOUTS
            {
                pictured.push((
                    row.clone(),
                    run.clone(),
                    route_in_plane(the_plan, route, axes),
                ));
            }
            collided += usize::from(row.collisions > 0);
            reached += usize::from(row.reached_target);
            stopped += usize::from(row.stopped);
            pb.inc(1);
            pb.set_message(format!(
                "collisions {collided}, reached {reached}, stopped {stopped}"
            ));
        },
    )
    .map_err(CliError::from)?;
    pb.finish_and_clear();
    if let (Some(path), Some(axes)) = (&a.plot.plot, axes) {
        let plots: Vec<reachbc::plot::PlanPlot<'_>> = pictured
            .iter()
            .enumerate()
            .map(|(k, (row, run, route))| {
                let outcome = if row.collisions > 0 {
                    "COLLISION"
                } else if row.reached_target {
                    "reached"
                } else if row.stopped {
                    "stopped"
                } else {
                    "out of time"
                };
                let title = format!("layout {}: {outcome}, {} steps", row.layout, row.steps);
                let mut plot = plan_plot(
                    spec,
                    the_plan,
                    Some(&layouts[row.layout]),
                    run,
                    route.clone(),
                    axes,
                    title,
                );
                plot.legend = k == 0;
                plot
            })
            .collect();
        reachbc::plot::write_plan_grid(path, &plots)?;
    }
    let s = &summary;
    let text = format!(
        "plan `{}`: {n} random layouts: {} with a collision, {} reached the target ({:.0}%), {} stopped ({:.0}%); {} steps, median {:.2} ms per step (p99 {:.2} ms); certified steps by mode: {}\n",
        the_plan.name,
        s.collisions,
        s.reached_target,
        100.0 * s.reached_target as f64 / n as f64,
        s.stopped,
        100.0 * s.stopped as f64 / n as f64,
        s.steps,
        s.median_step_ms,
        s.p99_step_ms,
        s.modes
            .iter()
            .map(|(m, c)| format!("{m} {c}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut v = serde_json::to_value(s).unwrap_or(Value::Null);
    v["ok"] = json!(s.collisions == 0);
    Ok(Outcome {
        text,
        value: v,
        code: if s.collisions == 0 { 0 } else { COLLISION },
    })
}

/// One run: the plan's declared obstacles, or `--layout K`.
fn run_one(
    spec: &Spec,
    the_plan: &Plan,
    net: Option<&MetaNet>,
    layouts: &[Vec<BoxObstacle>],
    options: PlanOptions,
    a: &PlanArgs,
) -> Result<Outcome, CliError> {
    let layout = match a.layout {
        Some(k) => Some(layouts.get(k).ok_or_else(|| {
            CliError::Input(format!(
                "--layout {k}: plan `{}` has {} layouts",
                the_plan.name,
                layouts.len()
            ))
        })?),
        None => None,
    };
    let planner = Planner::new(spec, the_plan, net, layout.map(|l| l.as_slice()), options)
        .map_err(CliError::from)?;
    let total =
        (rational::to_f64(&the_plan.horizon) / rational::to_f64(&the_plan.step)).ceil() as usize;
    let pb = bar(total, "step", a);
    let run = planner
        .run(&|s| {
            pb.inc(1);
            pb.set_message(format!("{:.1} ms", s.ms));
        })
        .map_err(CliError::from)?;
    pb.finish_and_clear();
    if let Some(path) = &a.plot.plot {
        plot_plan(
            spec,
            the_plan,
            layout.map(|l| l.as_slice()),
            &run,
            planner.route(),
            a.plot.axes.as_deref(),
            path,
        )?;
    }
    let mut text = format!("plan `{}`:\n", the_plan.name);
    for s in &run.steps {
        let shown = s.applied().or(s.attempts.last());
        if let Some(at) = shown {
            text.push_str(&format!(
                "  step {:>2} t={:>5.1}  {:<8} {:<13} {:<14} {:<11} inputs {}  {:.1} ms\n",
                s.index,
                s.time,
                at.controller,
                if s.applied().is_some() {
                    "certified"
                } else {
                    "NOT certified"
                },
                at.mode.as_str(),
                at.path,
                at.inputs
                    .iter()
                    .map(|(n, v)| format!("{n}={v:.4}"))
                    .collect::<Vec<_>>()
                    .join(","),
                s.ms
            ));
        }
    }
    text.push_str(&format!(
        "collisions: {}, reached target: {}, stopped: {}; median {:.2} ms per step\n",
        run.collisions,
        run.reached_target,
        run.stopped.clone().unwrap_or_else(|| "no".into()),
        run.median_step_ms
    ));
    let v = json!({
        "ok": run.collisions == 0,
        "plan": the_plan.name,
        "steps": run.steps.iter().map(|s| step_json(spec, s)).collect::<Vec<_>>(),
        "collisions": run.collisions,
        "reached_target": run.reached_target,
        "stopped": run.stopped.is_some(),
        "stop_reason": run.stopped,
        "median_step_ms": run.median_step_ms,
        "final_state": run.final_state,
    });
    Ok(Outcome {
        text,
        value: v,
        code: if run.collisions == 0 { 0 } else { COLLISION },
    })
}

/// The plan named by `--plan`, or the spec's first.
fn choose_plan<'s>(spec: &'s Spec, a: &PlanArgs) -> Result<&'s Plan, CliError> {
    Ok(match &a.plan {
        Some(name) => spec.plans.iter().find(|p| &p.name == name).ok_or_else(|| {
            CliError::Input(format!(
                "no plan `{name}` in {} (plans: {})",
                a.spec.display(),
                spec.plans
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?,
        None => match spec.plans.first() {
            Some(first) => first,
            None => {
                return Err(CliError::Input(format!(
                    "{} declares no plans",
                    a.spec.display()
                )));
            }
        },
    })
}

/// One step of a run, for `--json`.
fn step_json(spec: &Spec, step: &plan::Step) -> Value {
    let applied = step.applied();
    let last = step.attempts.last();
    let shown = applied.or(last);
    json!({
        "index": step.index,
        "time": step.time,
        "state": spec.states.iter().cloned().zip(step.state.iter().map(|v| json!(v))).collect::<serde_json::Map<String, Value>>(),
        "inputs": shown.map(|a| a.inputs.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<String, Value>>()),
        "controller": shown.map(|a| a.controller.clone()),
        "verdict": if applied.is_some() { "certified" } else { "not certified" },
        "mode": shown.map(|a| a.mode.as_str()),
        "horizon_proof": shown.and_then(|a| a.horizon_proof),
        "path": shown.map(|a| a.path),
        "ms": step.ms,
        "times": shown.map(|a| json!({
            "predict_ms": 1e3 * a.times.predict,
            "simulate_ms": 1e3 * a.times.simulate,
            "verify_ms": 1e3 * a.times.verify,
            "repair_ms": 1e3 * a.times.repair,
            "enclose_ms": 1e3 * a.times.enclose,
            "total_ms": 1e3 * a.times.total,
        })),
        "attempts": step.attempts,
    })
}

/// Draws the run: obstacles, target, every attempt's centre trajectory and
/// each applied step's zero level set.
fn plot_plan(
    spec: &Spec,
    the_plan: &Plan,
    layout: Option<&[BoxObstacle]>,
    run: &plan::PlanRun,
    route: Option<&plan::route::Route>,
    axes: Option<&str>,
    path: &Path,
) -> Result<(), CliError> {
    let axes = plot_axes(spec, axes)?;
    let title = format!("{}: plan `{}`", spec.name, the_plan.name);
    let route = route_in_plane(the_plan, route, axes);
    let plot = plan_plot(spec, the_plan, layout, run, route, axes, title);
    Ok(reachbc::plot::write_plan(path, &plot)?)
}

/// A layout a suite's picture shows: its row, its run and its route in
/// the plotted plane.
type Pictured = (plan::SuiteRow, plan::PlanRun, Option<Vec<(f64, f64)>>);

/// Layouts a suite's picture shows (its first ones).
const SUITE_PICTURE_LAYOUTS: usize = 12;

/// The route's points when it lies in the plotted plane.
fn route_in_plane(
    the_plan: &Plan,
    route: Option<&plan::route::Route>,
    axes: (usize, usize),
) -> Option<Vec<(f64, f64)>> {
    route
        .zip(the_plan.proposals.as_ref().and_then(|p| p.route.as_ref()))
        .filter(|(_, r)| r.states == axes)
        .map(|(route, _)| route.points.clone())
}

/// One run's picture: obstacles, target, route, applied and rejected
/// paths, each certified step's reach set.
fn plan_plot<'a>(
    spec: &Spec,
    the_plan: &Plan,
    layout: Option<&[BoxObstacle]>,
    run: &'a plan::PlanRun,
    route: Option<Vec<(f64, f64)>>,
    axes: (usize, usize),
    title: String,
) -> reachbc::plot::PlanPlot<'a> {
    let rect = |sides: &[Option<(f64, f64)>]| -> Option<[(f64, f64); 2]> {
        let (a, b) = (sides[axes.0]?, sides[axes.1]?);
        Some([(a.0, b.0), (a.1, b.1)])
    };
    let obstacles: Vec<[(f64, f64); 2]> = match layout {
        Some(boxes) => boxes
            .iter()
            .filter_map(|b| {
                let mut sides = vec![None; spec.states.len()];
                for (i, lo, hi) in b {
                    sides[*i] = Some((*lo, *hi));
                }
                rect(&sides)
            })
            .collect(),
        None => match the_plan.obstacles {
            Some(o) => {
                let parts = match &spec.sets[o].shape {
                    reachbc::ir::Shape::Union(xs) => xs.clone(),
                    _ => vec![o],
                };
                parts
                    .iter()
                    .filter_map(|&c| rect(&plan::approximate_box(spec, c)))
                    .collect()
            }
            None => Vec::new(),
        },
    };
    let target = the_plan
        .target
        .and_then(|t| rect(&plan::approximate_box(spec, t)));
    let mut applied = Vec::new();
    let mut rejected = Vec::new();
    let step_len = rational::to_f64(&the_plan.step);
    let mut steps = Vec::new();
    for s in &run.steps {
        let used = s.applied().map(|a| a as *const plan::Attempt);
        for at in &s.attempts {
            if Some(at as *const plan::Attempt) == used {
                applied.push(&at.centre);
            } else {
                rejected.push(&at.centre);
            }
        }
        if let Some(at) = s.applied()
            && let (Some(b), Some(r)) = (&at.barrier, &at.region)
        {
            let mid = at.centre.state(at.centre.len() / 2).to_vec();
            let mut fixed = mid.clone();
            // A time-augmented certificate is drawn at a few times; an
            // enclosure-proved step's certificate is over the states alone.
            let sound = at.variables.len() > spec.states.len();
            if sound {
                fixed.push(0.0);
            }
            steps.push(reachbc::plot::PlanStepPlot {
                barrier: b,
                region: r,
                fixed,
                variables: &at.variables,
                times: sound.then(|| (spec.states.len(), vec![0.0, 0.5 * step_len, step_len])),
                tube: at.tube.as_deref(),
            });
        }
    }
    reachbc::plot::PlanPlot {
        title,
        axis_names: (spec.states[axes.0].clone(), spec.states[axes.1].clone()),
        axes,
        obstacles,
        target,
        applied,
        rejected,
        steps,
        route,
        legend: true,
    }
}
