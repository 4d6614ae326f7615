//! The simulation engine and the working region, through the library and
//! the CLI.

mod common;

use reachbc::sim::integrate::Field;
use reachbc::sim::region::{Bloat, RegionKind, WorkingRegion};
use reachbc::sim::simulate::{self, Backend, CompiledField, Settings};
use std::path::Path;

fn load(name: &str) -> reachbc::ir::Spec {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    reachbc::load_spec(&root.join(format!("spec/{name}.yaml")))
        .ok()
        .unwrap()
        .0
}

fn run(
    name: &str,
    problem: &str,
    p: Vec<f64>,
    backend: Backend,
    kind: RegionKind,
    seed: u64,
) -> simulate::Simulation {
    let spec = load(name);
    let pr = spec.problem(problem).unwrap();
    let compiled = CompiledField::new(&spec, pr, backend).unwrap();
    let field = Field::new(compiled.function.as_ref(), p);
    let bounds = simulate::initial_box(&spec, pr).unwrap();
    let mut settings = Settings::new(reachbc::symbolic::rational::to_f64(
        pr.horizon.as_ref().unwrap(),
    ));
    settings.kind = kind;
    settings.seed = seed;
    simulate::simulate(&field, &bounds, &settings).unwrap()
}

#[test]
fn region_contains_every_point_and_every_bound_is_attained() {
    for (name, problem, kind) in [
        ("linear_real", "reach_hull", RegionKind::Octagon),
        ("linear_complex", "reach", RegionKind::Octagon),
        ("car", "step", RegionKind::Octagon),
        ("car", "target", RegionKind::Box),
    ] {
        let sim = run(name, problem, vec![], Backend::Jit, kind, 0);
        let pts: Vec<&[f64]> = sim
            .trajectories
            .iter()
            .flat_map(|t| (0..t.len()).map(move |k| t.state(k)))
            .collect();
        assert!(
            pts.iter().all(|p| sim.region.contains(p)),
            "{name}/{problem}: a point lies outside"
        );
        for row in &sim.region.rows {
            let value = |p: &[f64]| row.terms.iter().map(|(i, s)| s * p[*i]).sum::<f64>();
            assert!(
                pts.iter().any(|p| value(p) == row.lo) && pts.iter().any(|p| value(p) == row.hi),
                "{name}: bound not tight"
            );
        }
        let n = sim.region.dim;
        let expected_rows = if kind == RegionKind::Octagon {
            n + n * (n - 1)
        } else {
            n
        };
        assert_eq!(sim.region.rows.len(), expected_rows);
        // Starts include every vertex of the initial box.
        assert_eq!(sim.trajectories.len(), (1 << n) + 32);
    }
}

#[test]
fn octagon_is_inside_the_box_and_bloating_escalates() {
    let oct = run(
        "linear_complex",
        "reach",
        vec![],
        Backend::Jit,
        RegionKind::Octagon,
        3,
    );
    let bx = run(
        "linear_complex",
        "reach",
        vec![],
        Backend::Jit,
        RegionKind::Box,
        3,
    );
    assert_eq!(bx.region.rows[..], oct.region.rows[..2]);
    let mut previous: Option<WorkingRegion> = None;
    for e in [0.0, 0.05, 0.1, 0.2] {
        let b = oct.bloated(Bloat::Absolute(e));
        for (r, s) in b.rows.iter().zip(&oct.region.rows) {
            assert!(
                r.lo < s.lo && r.hi > s.hi,
                "bloated bounds move strictly outward"
            );
        }
        if let Some(p) = previous {
            assert!(
                b.rows
                    .iter()
                    .zip(&p.rows)
                    .all(|(r, s)| r.lo <= s.lo && r.hi >= s.hi)
            );
        }
        previous = Some(b);
    }
}

#[test]
fn simulation_is_seeded_and_backends_agree() {
    let a = run("car", "step", vec![], Backend::Jit, RegionKind::Octagon, 5);
    let b = run("car", "step", vec![], Backend::Jit, RegionKind::Octagon, 5);
    assert_eq!(a.region, b.region);
    // The seed decides the interior start points (the vertices are fixed).
    let bounds = [(0.0, 1.0), (-1.0, 1.0)];
    assert_eq!(
        simulate::start_points(&bounds, 8, 5, 4096),
        simulate::start_points(&bounds, 8, 5, 4096)
    );
    assert_ne!(
        simulate::start_points(&bounds, 8, 5, 4096),
        simulate::start_points(&bounds, 8, 6, 4096)
    );
    let starts = simulate::start_points(&bounds, 8, 5, 4096);
    assert_eq!(starts.len(), 4 + 8);
    assert!(
        starts
            .iter()
            .all(|p| (0.0..=1.0).contains(&p[0]) && (-1.0..=1.0).contains(&p[1]))
    );
    let i = run(
        "car",
        "step",
        vec![],
        Backend::Interpreter,
        RegionKind::Octagon,
        5,
    );
    for (r, s) in a.region.rows.iter().zip(&i.region.rows) {
        assert!((r.lo - s.lo).abs() < 1e-10 && (r.hi - s.hi).abs() < 1e-10);
    }
}

#[test]
fn region_converts_to_an_exact_spec_shape() {
    let sim = run(
        "linear_real",
        "reach_hull",
        vec![],
        Backend::Jit,
        RegionKind::Octagon,
        0,
    );
    let reachbc::ir::Shape::Octagon(rows) = sim.region.to_shape() else {
        panic!()
    };
    for (r, s) in rows.iter().zip(&sim.region.rows) {
        assert_eq!(reachbc::symbolic::rational::to_f64(&r.lo), s.lo);
        assert_eq!(reachbc::symbolic::rational::to_f64(&r.hi), s.hi);
    }
}

use common::cli;

#[test]
fn cli_simulates_every_bundled_problem_and_plots() {
    let dir = common::temp_dir("simulate-cli");
    for (spec, problem, extra) in [
        ("linear_real", "reach_closed", vec![]),
        ("linear_real", "reach_hull", vec![]),
        ("linear_complex", "reach", vec![]),
        ("car", "step", vec!["--axes", "x,y"]),
        (
            "car",
            "sweep",
            vec!["--input", "v=5,omega=0.1", "--axes", "x,theta"],
        ),
        ("car", "target", vec![]),
    ] {
        for ext in ["svg", "png"] {
            let plot = dir.join(format!("{spec}-{problem}.{ext}"));
            let spec_path = format!("spec/{spec}.yaml");
            let mut args = vec![
                "simulate",
                spec_path.as_str(),
                "--problem",
                problem,
                "--json",
                "--plot",
                plot.to_str().unwrap(),
            ];
            args.extend(extra.iter().copied());
            let (code, v, err) = cli(&args);
            assert_eq!(code, Some(0), "{spec}/{problem}: {err}");
            let n = v["states"].as_array().unwrap().len();
            for key in ["region", "bloated"] {
                let cs = v[key].as_array().unwrap();
                assert!(!cs.is_empty());
                assert!(
                    cs.iter()
                        .all(|c| c["normal"].as_array().unwrap().len() == n
                            && c["bound"].is_number())
                );
            }
            assert!(v["trajectories"].as_u64().unwrap() > 0 && v["points"].as_u64().unwrap() > 0);
            assert!(
                std::fs::metadata(&plot).unwrap().len() > 1000,
                "{} is empty",
                plot.display()
            );
        }
    }
}

#[test]
fn cli_simulate_rejects_bad_arguments_with_exit_code_2() {
    for args in [
        vec![
            "simulate",
            "spec/car.yaml",
            "--problem",
            "sweep",
            "--input",
            "v=2:1",
        ],
        vec![
            "simulate",
            "spec/car.yaml",
            "--problem",
            "step",
            "--axes",
            "x,q",
            "--plot",
            "/tmp/x.svg",
        ],
        vec![
            "simulate",
            "spec/car.yaml",
            "--problem",
            "step",
            "--plot",
            "/tmp/x.gif",
        ],
        vec![
            "simulate",
            "spec/car.yaml",
            "--problem",
            "step",
            "--initial",
            "x=1:0",
        ],
        vec![
            "simulate",
            "spec/car.yaml",
            "--problem",
            "step",
            "--horizon",
            "-1",
        ],
        vec![
            "simulate",
            "spec/car.yaml",
            "--problem",
            "step",
            "--method",
            "euler",
        ],
        vec!["simulate", "spec/car.yaml"],
    ] {
        let (code, _, err) = cli(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
    }
}

#[test]
fn bench_simulate_reports_its_figures() {
    let (code, v, err) = cli(&["bench", "simulate", "--evals", "1000", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let fields = v["fields"].as_array().unwrap();
    assert_eq!(fields.len(), 3);
    for f in fields {
        for k in [
            "jit_per_s",
            "interpreter_per_s",
            "closure_per_s",
            "jit_over_closure",
            "jit_over_interpreter",
        ] {
            assert!(f[k].as_f64().unwrap() > 0.0, "{k}");
        }
    }
    assert!(v["car_rk4_steps_per_s"].as_f64().unwrap() > 0.0);
}

/// An initial set that is not a box is simulated from points inside it,
/// as synthesis simulates it: with no samples, a ball's bounding-box
/// corners (all outside the ball) are dropped and its centre is the one
/// start; `--initial` gives a box, simulated from its corners.
#[test]
fn cli_simulates_a_ball_from_points_inside_it() {
    let (code, v, err) = cli(&[
        "simulate",
        "spec/benchmarks/barr_2.yaml",
        "--samples",
        "0",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["trajectories"], 1, "{v}");
    let (code, v, err) = cli(&[
        "simulate",
        "spec/benchmarks/barr_2.yaml",
        "--samples",
        "0",
        "--initial",
        "x=-0.9:-0.1,y=0.1:0.9",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["trajectories"], 4, "{v}");
}

/// A system with one state: simulated, certified and drawn against time
/// (`simulate --plot`, `reach --out`); `--axes` does not apply to it and
/// is refused with exit code 2.
#[test]
fn a_system_with_one_state_is_plotted_against_time() {
    let dir = common::temp_dir("one-state");
    let spec = dir.join("one.yaml");
    std::fs::write(
        &spec,
        "system:\n  name: one\n  states: [x]\n  dynamics:\n    x: -x^3 + 0.5*x\n\
         sets:\n  domain: {box: {x: [-3, 3]}}\n  start: {box: {x: [0.2, 0.4]}}\n  danger: {box: {x: [1.5, 3]}}\n\
         templates:\n  q: {degree: 2}\n\
         problems:\n  p: {domain: domain, initial: start, unsafe: danger, template: q, mode: closed, horizon: 10}\n",
    )
    .unwrap();
    let spec = spec.to_str().unwrap();
    let plot = dir.join("one.svg");
    let (code, _, err) = cli(&["simulate", spec, "--plot", plot.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    // Its title says so (where a font was found to draw text with).
    assert!(
        !svg.contains("<text") || svg.contains("against time"),
        "{}",
        &svg[..svg.len().min(400)]
    );
    let out = dir.join("out");
    let (code, _, err) = cli(&["reach", spec, "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    assert!(std::fs::metadata(out.join("reach.svg")).unwrap().len() > 1000);
    let (code, _, err) = cli(&[
        "simulate",
        spec,
        "--plot",
        plot.to_str().unwrap(),
        "--axes",
        "x,x",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("plotted against time"), "{err}");
}

/// Held inputs known only by range are simulated at the ranges' centre
/// and every corner (without repeats; past four inputs, each range's ends
/// one at a time), each scenario from the box's vertices.
#[test]
fn held_inputs_known_by_range_are_simulated_at_their_centre_and_corners() {
    assert_eq!(simulate::input_scenarios(&[]), vec![Vec::<f64>::new()]);
    assert_eq!(
        simulate::input_scenarios(&[(0.0, 1.0)]),
        vec![vec![0.5], vec![0.0], vec![1.0]]
    );
    // A point range adds no corners of its own.
    assert_eq!(
        simulate::input_scenarios(&[(0.0, 1.0), (2.0, 2.0)]),
        vec![vec![0.5, 2.0], vec![0.0, 2.0], vec![1.0, 2.0]]
    );
    assert_eq!(simulate::input_scenarios(&[(-1.0, 1.0); 4]).len(), 17);
    let five = simulate::input_scenarios(&[(-1.0, 1.0); 5]);
    assert_eq!(five.len(), 11);
    assert!(
        five[1..]
            .iter()
            .all(|p| p.iter().filter(|v| **v != 0.0).count() == 1)
    );
    let args = |input: &str| {
        let (code, v, err) = cli(&[
            "simulate",
            "spec/car.yaml",
            "-p",
            "plan_step",
            "--input",
            input,
            "--json",
        ]);
        assert_eq!(code, Some(0), "{err}");
        v
    };
    let (one, ranged) = (args("v=1,omega=0"), args("v=1:3,omega=0"));
    assert_eq!(one["input_scenarios"], 1, "{one}");
    assert_eq!(ranged["input_scenarios"], 3, "{ranged}");
    assert_eq!(
        ranged["inputs"]["v"],
        serde_json::json!([1.0, 3.0]),
        "{ranged}"
    );
    // Each scenario from the box's 8 vertices, the samples shared out.
    let n = ranged["trajectories"].as_u64().unwrap();
    assert!(
        n >= 24 && n > one["trajectories"].as_u64().unwrap(),
        "{ranged}"
    );
}
