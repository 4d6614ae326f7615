//! Online safe planning and the sound horizon: the paper's plan runs end to
//! end without collision and every applied step's certified reach set
//! really contains fresh trajectories from its initial box; the collision
//! suite (smoke size) has no collision; a time-augmented certificate is
//! proved on a system where one exists, and a mutated one is refuted.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reachbc::model::instance::Instance;
use reachbc::plan::{HorizonMode, HorizonProof, PlanOptions, Planner};
use reachbc::sim::integrate::{Field, Method, integrate};
use reachbc::sim::simulate::{Backend, CompiledField};
use reachbc::symbolic::rational::{rational_from_f64, to_f64};
use reachbc::{sim::simulate, synth, verify};
use std::path::Path;
use std::time::Duration;

fn car() -> reachbc::ir::Spec {
    reachbc::load_spec(&Path::new(env!("CARGO_MANIFEST_DIR")).join("spec/car.yaml"))
        .unwrap()
        .0
}

#[test]
fn paper_plan_steps_are_certified_and_their_reach_sets_hold_fresh_trajectories() {
    let spec = car();
    let plan = spec.plans.iter().find(|p| p.name == "paper").unwrap();
    let planner = Planner::new(&spec, plan, None, None, PlanOptions::default()).unwrap();
    let run = planner.run(&|_| {}).unwrap();
    assert_eq!(run.collisions, 0);
    assert!(!run.steps.is_empty());
    // The base controller heads into obstacle_a on the second step: the
    // safe controller must have been needed at least once.
    assert!(
        run.steps
            .iter()
            .flat_map(|s| &s.attempts)
            .any(|a| a.controller != "base"),
        "the scenario should exercise the safe controller"
    );
    let problem = &spec.problems[plan.problem];
    let field = CompiledField::new(&spec, problem, Backend::Interpreter).unwrap();
    let obstacles = reachbc::model::formula::membership(&spec, plan.obstacles.unwrap());
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut applied = 0;
    for step in &run.steps {
        let Some(a) = step.applied() else { continue };
        applied += 1;
        assert_eq!(a.mode, HorizonMode::WorkingRegion);
        let hits = |x: &[f64]| {
            let get = |n: &str| {
                spec.states
                    .iter()
                    .position(|s| s == n)
                    .map(|i| x[i])
                    .unwrap_or(f64::NAN)
            };
            obstacles.holds_f64(&get)
        };
        fresh_trajectories_hold(&spec, plan, &field, step, a, &hits, 40, &mut rng);
    }
    assert!(applied >= 2);
}

#[test]
fn sound_horizon_plan_proves_every_applied_step_by_a_validated_enclosure() {
    let spec = car();
    let plan = spec.plans.iter().find(|p| p.name == "paper").unwrap();
    let problem = &spec.problems[plan.problem];
    let net = reachbc::learn::metann::MetaNet::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("models/car_plan_step"),
        &spec,
        problem,
    )
    .unwrap();
    let options = PlanOptions {
        mode: HorizonMode::SoundHorizon,
        ..PlanOptions::default()
    };
    let run = Planner::new(&spec, plan, Some(&net), None, options)
        .unwrap()
        .run(&|_| {})
        .unwrap();
    assert_eq!(run.collisions, 0);
    let field = CompiledField::new(&spec, problem, Backend::Interpreter).unwrap();
    let obstacles = reachbc::model::formula::membership(&spec, plan.obstacles.unwrap());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let sensing: Vec<f64> = plan.sensing.iter().map(to_f64).collect();
    let step_len = to_f64(&plan.step);
    let mut applied = 0;
    for step in &run.steps {
        let Some(a) = step.applied() else { continue };
        applied += 1;
        assert_eq!(
            a.mode,
            HorizonMode::SoundHorizon,
            "step {}: {:?}",
            step.index,
            a.horizon_note
        );
        assert_eq!(a.horizon_proof, Some(HorizonProof::Enclosure));
        let tube = a.tube.as_ref().unwrap();
        let b = a.barrier.as_ref().unwrap();
        let region = a.region.as_ref().unwrap();
        let p: Vec<f64> = field
            .inputs
            .iter()
            .map(|n| a.inputs.iter().find(|(m, _)| m == n).unwrap().1)
            .collect();
        let f = Field::new(field.function.as_ref(), p);
        // The unconditional guarantee: trajectories from X0 (its vertices
        // and random points) stay in Xb for the whole step, hence in
        // {B <= 0}, hence out of the obstacles.
        let n = step.state.len();
        let mut starts: Vec<Vec<f64>> = (0..1u32 << n)
            .map(|m| {
                (0..n)
                    .map(|i| {
                        step.state[i]
                            + if m >> i & 1 == 1 {
                                sensing[i]
                            } else {
                                -sensing[i]
                            }
                    })
                    .collect()
            })
            .collect();
        for _ in 0..30 {
            starts.push(
                step.state
                    .iter()
                    .zip(&sensing)
                    .map(|(c, s)| c + s * rng.random_range(-1.0..=1.0))
                    .collect(),
            );
        }
        for x0 in &starts {
            let traj = integrate(&f, x0, step_len, Method::Rk4 { step: 0.01 }).unwrap();
            for k in 0..traj.len() {
                let x = traj.state(k);
                let get = |name: &str| {
                    spec.states
                        .iter()
                        .position(|s| s == name)
                        .map(|i| x[i])
                        .unwrap_or(f64::NAN)
                };
                assert!(region.contains(x), "step {}: left Xb at {x:?}", step.index);
                assert!(
                    b.eval_f64(&get, &[]) <= 1e-9,
                    "step {}: outside {{B <= 0}}",
                    step.index
                );
                assert!(!obstacles.holds_f64(&get));
                assert!(
                    // (within the test's own RK4 rounding, about 1e-14 here)
                    tube.iter().any(|bx| bx
                        .iter()
                        .zip(x)
                        .all(|(i, v)| i.lo - 1e-9 <= *v && *v <= i.hi + 1e-9)),
                    "step {}: {x:?} in no tube box",
                    step.index
                );
            }
        }
    }
    assert!(applied >= 2);
}

#[test]
fn a_suite_plot_is_a_grid_of_its_first_layouts() {
    let dir = common::temp_dir("plan-suite-plot");
    let plot = dir.join("suite.svg");
    let args = |axes: &str| {
        vec![
            "plan".to_string(),
            "spec/car.yaml".into(),
            "--plan".into(),
            "routed".into(),
            "--model".into(),
            "models/car_plan_step".into(),
            "--suite".into(),
            "3".into(),
            "--plot".into(),
            plot.to_str().unwrap().into(),
            "--axes".into(),
            axes.into(),
            "--json".into(),
        ]
    };
    let run = |axes: &str| {
        let a = args(axes);
        common::cli(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // A bad axis is refused before the suite runs, and writes nothing.
    let (code, _, err) = run("x,speed");
    assert_eq!(code, Some(2), "{err}");
    assert!(!plot.exists());
    let (code, v, err) = run("x,y");
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["layouts"], 3, "{v}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.contains("<svg"), "not a picture");
    // With fonts (CI installs them), one captioned panel per layout with
    // its outcome, and the legend once.
    if svg.contains("<text") {
        let rows = v["runs"].as_array().unwrap();
        for (k, row) in rows.iter().enumerate() {
            let outcome = if row["reached_target"] == true {
                "reached"
            } else if row["stopped"] == true {
                "stopped"
            } else {
                "out of time"
            };
            let caption = format!("layout {k}: {outcome}, {} steps", row["steps"]);
            assert!(svg.contains(&caption), "no caption `{caption}`");
        }
        assert_eq!(svg.matches("global reference (route)").count(), 1);
    }
}

#[test]
fn plan_cli_runs_a_smoke_sized_collision_suite_and_writes_the_plot() {
    let dir = common::temp_dir("plan");
    let plot = dir.join("plan.svg");
    let (code, v, err) = common::cli(&[
        "plan",
        "spec/car.yaml",
        "--json",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    for key in [
        "steps",
        "collisions",
        "reached_target",
        "stopped",
        "median_step_ms",
    ] {
        assert!(!v[key].is_null(), "missing `{key}` in {v}");
    }
    for s in v["steps"].as_array().unwrap() {
        for key in ["inputs", "controller", "verdict", "mode", "ms"] {
            assert!(!s[key].is_null(), "missing step key `{key}` in {s}");
        }
    }
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
    // Sound-horizon mode through the CLI: each certified step names its proof.
    let (code, v, err) = common::cli(&[
        "plan",
        "spec/car.yaml",
        "--model",
        "models/car_plan_step",
        "--mode",
        "sound-horizon",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    let steps = v["steps"].as_array().unwrap();
    assert!(!steps.is_empty());
    for s in steps.iter().filter(|s| s["verdict"] == "certified") {
        assert_eq!(s["mode"], "sound-horizon", "{s}");
        assert_eq!(s["horizon_proof"], "enclosure", "{s}");
        assert!(s["times"]["enclose_ms"].as_f64().unwrap() > 0.0);
    }
    let (code, v, err) = common::cli(&["plan", "spec/car.yaml", "--suite", "8", "--json"]);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["layouts"], 8);
    assert_eq!(v["collisions"], 0);
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 8);
    assert!(runs.iter().all(|r| r["collisions"] == 0));
    // Errors in the arguments are user errors.
    let (code, _, _) = common::cli(&["plan", "spec/car.yaml", "--plan", "nope", "--json"]);
    assert_eq!(code, Some(2));
    let (code, _, _) = common::cli(&["plan", "spec/car.yaml", "--mode", "bogus", "--json"]);
    assert_eq!(code, Some(2));
}

const DRIFT: &str = r#"
system:
  name: drift
  states: [x, y]
  dynamics:
    x: 1
    y: -y
sets:
  domain: {box: {x: [-10, 10], y: [-10, 10]}}
  start: {box: {x: [-0.1, 0.1], y: [-0.1, 0.1]}}
  wall: {box: {x: [-1, -0.5], y: [-1, 1]}}
templates:
  quadratic: {states: [x, y], degree: 2}
problems:
  p: {domain: domain, initial: start, unsafe: wall, template: quadratic, horizon: 2}
"#;

#[test]
fn sound_horizon_certificates_are_proved_and_mutations_refuted() {
    let spec = reachbc::front::parse_spec(DRIFT, "drift.yaml").unwrap();
    let p = spec.problem("p").unwrap();
    let horizon = rational_from_f64(2.0).unwrap();
    let (ts, tp) = reachbc::model::time_augmented(&spec, p, &horizon).unwrap();
    assert_eq!(ts.states, ["x", "y", "t"]);
    assert_eq!(ts.templates[tp.template].basis.len(), 10);
    let mut sim = simulate::Settings::new(2.0);
    sim.samples = 16;
    let options = synth::SynthOptions {
        seed: 0,
        max_iterations: 30,
        interior: synth::Interior::NONE,
        seed_weight: 0.5,
        learner: synth::Learner::Lp,
        on_declared_set: false,
        ..synth::SynthOptions::new(Duration::from_secs(20), tp.mode, synth::bloats_of(&tp), sim)
    };
    let r = synth::synthesize(&ts, &tp, &options).unwrap();
    assert!(r.certified, "{:?}", r.failure);
    let names: Vec<&str> = r
        .report
        .as_ref()
        .unwrap()
        .conditions
        .iter()
        .map(|c| c.name)
        .collect();
    assert_eq!(names, ["contained", "init", "unsafe", "boundary", "flow"]);
    // The proof covers t in [0, 2] only: x = t + x0 leaves the region's
    // x-range just after T, so the same certificate cannot hold for T = 4.
    let exact: Vec<_> = r
        .coefficients
        .iter()
        .map(|v| rational_from_f64(*v).unwrap())
        .collect();
    let (vs, vp) = Instance::of(&ts, &tp)
        .with_region(r.region.to_shape())
        .with_mode(tp.mode)
        .into_parts();
    let again = verify::verify(&vs, &vp, &exact, &verify::Options::default());
    assert_eq!(again.verdict, verify::Verdict::Valid);
    let mut longer = vp.clone();
    longer.time.as_mut().unwrap().horizon = rational_from_f64(4.0).unwrap();
    let report = verify::verify(&vs, &longer, &exact, &verify::Options::default());
    assert_eq!(
        report.verdict,
        verify::Verdict::Invalid,
        "{:?}",
        report.conditions
    );
    // Mutations: shifting B up breaks init; negating it breaks boundary.
    let mut up = r.coefficients.clone();
    up[0] += 10.0;
    let mut neg = r.coefficients.clone();
    neg.iter_mut().for_each(|c| *c = -*c);
    for (what, c) in [("init", up), ("boundary", neg)] {
        let exact: Vec<_> = c.iter().map(|v| rational_from_f64(*v).unwrap()).collect();
        let report = verify::verify(&vs, &vp, &exact, &verify::Options::default());
        assert_eq!(report.verdict, verify::Verdict::Invalid);
        let cond = report.conditions.iter().find(|c| c.name == what).unwrap();
        assert_eq!(cond.verdict, verify::Verdict::Invalid, "{what}");
    }
    // And the guarantee itself: fresh trajectories from X0 stay inside Xb
    // and inside {B(x, t) <= 0} until T.
    let field = CompiledField::new(&ts, &tp, Backend::Interpreter).unwrap();
    let f = Field::new(field.function.as_ref(), vec![]);
    let model = reachbc::model::BarrierModel::build(&ts, &tp);
    let b = model.barrier(&exact);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..50 {
        let x0 = vec![
            rng.random_range(-0.1..=0.1),
            rng.random_range(-0.1..=0.1),
            0.0,
        ];
        let traj = integrate(&f, &x0, 2.0, Method::Rk4 { step: 0.01 }).unwrap();
        for k in 0..traj.len() {
            let x = traj.state(k);
            assert!(r.region.contains(x), "left Xb at {x:?}");
            let get = |n: &str| match n {
                "x" => x[0],
                "y" => x[1],
                "t" => x[2],
                _ => f64::NAN,
            };
            assert!(b.eval_f64(&get, &[]) <= 1e-9);
        }
    }
}

#[test]
fn synth_cli_proves_a_sound_horizon_certificate() {
    let dir = common::temp_dir("sound-horizon-cli");
    let spec = dir.join("drift.yaml");
    std::fs::write(&spec, DRIFT).unwrap();
    let spec = spec.to_str().unwrap();
    // A budget for a loaded machine and a debug build (the library test
    // above gives 20 s too); it usually takes well under a second.
    let (code, v, err) = common::cli(&[
        "synth",
        spec,
        "--sound-horizon",
        "--timeout",
        "20s",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err} {v}");
    assert_eq!(v["certified"], true);
    assert_eq!(v["mode"], "closed");
    assert_eq!(v["states"], serde_json::json!(["x", "y", "t"]));
    assert_eq!(v["sound_horizon"]["time_state"], "t");
    assert_eq!(v["sound_horizon"]["horizon"], 2.0);
    // The certificate depends on time: some monomial has t in it.
    let monomials = v["certificate"]["monomials"].as_array().unwrap();
    assert!(monomials.iter().any(|m| m.as_str().unwrap().contains('t')));
    // Both mode choices at once is a user error.
    let (code, _, _) = common::cli(&["synth", spec, "--sound-horizon", "--mode", "closed"]);
    assert_eq!(code, Some(2));
}

/// The obstacle-aware proposals, on a few layouts of each suite (the
/// car's `routed` plan with 3, 6 and 10 obstacles, its `passages` plan with
/// walls, and the double integrator's `routed` plan with its model): no
/// collision, every applied step certified with its reach set holding
/// fresh trajectories from its initial box, and candidates ranked.
#[test]
fn proposal_suites_certify_every_step_and_avoid_every_obstacle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let car = car();
    let car_net = reachbc::learn::metann::MetaNet::load(
        &root.join("models/car_plan_step"),
        &car,
        car.problems.iter().find(|p| p.name == "plan_step").unwrap(),
    )
    .unwrap();
    let di = reachbc::load_spec(&root.join("spec/double_integrator.yaml"))
        .unwrap()
        .0;
    let di_net = reachbc::learn::metann::MetaNet::load(
        &root.join("models/double_integrator_plan_step"),
        &di,
        di.problems.iter().find(|p| p.name == "plan_step").unwrap(),
    )
    .unwrap();
    let mut reached = 0;
    for (spec, plan, net, obstacles, layouts) in [
        (&car, "routed", Some(&car_net), 3, 3),
        (&car, "routed", Some(&car_net), 6, 1),
        (&car, "routed", Some(&car_net), 10, 1),
        (&car, "passages", Some(&car_net), 0, 1),
        (&di, "routed", Some(&di_net), 3, 2),
    ] {
        reached += check_suite(spec, plan, net, obstacles, layouts);
    }
    assert!(reached >= 1, "no layout reached the target");
}

/// Runs `layouts` layouts of `plan`'s suite (with `obstacles` boxes each)
/// and checks them; returns how many reached the target.
fn check_suite(
    spec: &reachbc::ir::Spec,
    plan: &str,
    net: Option<&reachbc::learn::metann::MetaNet>,
    obstacles: usize,
    layouts: usize,
) -> usize {
    let mut plan = spec.plans.iter().find(|p| p.name == plan).unwrap().clone();
    plan.scenarios.as_mut().unwrap().obstacles = obstacles;
    let problem = &spec.problems[plan.problem];
    let field = CompiledField::new(spec, problem, Backend::Interpreter).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut reached = 0;
    for layout in reachbc::plan::scenario_layouts(spec, &plan)
        .iter()
        .take(layouts)
    {
        let planner = Planner::new(spec, &plan, net, Some(layout), PlanOptions::default()).unwrap();
        assert!(planner.route().is_some(), "{}: a route exists", plan.name);
        let run = planner.run(&|_| {}).unwrap();
        assert_eq!(run.collisions, 0);
        reached += usize::from(run.reached_target);
        let inside = |x: &[f64]| {
            layout
                .iter()
                .any(|b| b.iter().all(|(i, lo, hi)| *lo <= x[*i] && x[*i] <= *hi))
        };
        for step in &run.steps {
            assert!(
                step.attempts.iter().any(|a| a.cost.is_some()),
                "step {}: no ranked candidate",
                step.index
            );
            let Some(a) = step.applied() else { continue };
            assert!(a.certified);
            fresh_trajectories_hold(spec, &plan, &field, step, a, &inside, 20, &mut rng);
        }
    }
    reached
}

/// `count` fresh trajectories from random points of an applied step's
/// sensing box, under its inputs: none meets an obstacle (`hits`), and
/// each stays in the certified reach set `{B <= 0}` while it stays in Xb
/// (Theorem 2 speaks of the trajectory while it stays in Xb).
#[allow(clippy::too_many_arguments)]
fn fresh_trajectories_hold(
    spec: &reachbc::ir::Spec,
    plan: &reachbc::ir::Plan,
    field: &CompiledField,
    step: &reachbc::plan::Step,
    a: &reachbc::plan::Attempt,
    hits: &dyn Fn(&[f64]) -> bool,
    count: usize,
    rng: &mut ChaCha8Rng,
) {
    let sensing: Vec<f64> = plan.sensing.iter().map(to_f64).collect();
    let p: Vec<f64> = field
        .inputs
        .iter()
        .map(|n| a.inputs.iter().find(|(m, _)| m == n).unwrap().1)
        .collect();
    let f = Field::new(field.function.as_ref(), p);
    let b = a.barrier.as_ref().unwrap();
    let region = a.region.as_ref().unwrap();
    for _ in 0..count {
        let x0: Vec<f64> = step
            .state
            .iter()
            .zip(&sensing)
            .map(|(c, s)| c + s * rng.random_range(-1.0..=1.0))
            .collect();
        let traj = integrate(&f, &x0, to_f64(&plan.step), Method::Rk4 { step: 0.01 }).unwrap();
        for k in 0..traj.len() {
            let x = traj.state(k);
            assert!(
                !hits(x),
                "step {}: a trajectory from X0 enters an obstacle",
                step.index
            );
            if !region.contains(x) {
                break;
            }
            let get = |n: &str| {
                spec.states
                    .iter()
                    .position(|s| s == n)
                    .map(|i| x[i])
                    .unwrap_or(f64::NAN)
            };
            assert!(
                b.eval_f64(&get, &[]) <= 1e-9,
                "step {}: the certified reach set misses {x:?}",
                step.index
            );
        }
    }
}
