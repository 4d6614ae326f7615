//! Benchmarks run from the CLI (`reachbc bench ...`): they print figures and
//! ratios against baselines measured in the same process. Nothing here is a
//! test; tests check correctness only.

use super::args::{BenchArgs, Benchmark};
use super::{CliError, Outcome};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reachbc::exec::function::{FunctionSpec, Interpreter, VectorFunction};
use reachbc::exec::jit::Jit;
use reachbc::front::expr::parse_free;
use reachbc::sim::integrate::{Field, rk4_step};
use reachbc::stats::quantile;
use serde::Serialize;
use serde_json::json;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Throughput of one vector field under the three evaluators.
#[derive(Clone, Debug, Serialize)]
pub struct FieldFigures {
    /// Which field.
    pub field: String,
    /// Evaluations per second: JIT.
    pub jit_per_s: f64,
    /// Evaluations per second: tree-walking interpreter.
    pub interpreter_per_s: f64,
    /// Evaluations per second: hand-written Rust closure.
    pub closure_per_s: f64,
    /// JIT throughput over the closure's (target >= 0.7).
    pub jit_over_closure: f64,
    /// JIT throughput over the interpreter's (target >= 10).
    pub jit_over_interpreter: f64,
    /// Evaluations per second: the JIT's batch function (SIMD lanes) over
    /// 1024 points per call.
    pub jit_batch_per_s: f64,
    /// Evaluations per second: the hand-written closure looped over the
    /// same structure-of-arrays batch (the compiler may vectorise it).
    pub closure_batch_per_s: f64,
    /// Batch JIT throughput over the batch closure's.
    pub jit_batch_over_closure_batch: f64,
    /// Batch JIT throughput over the interpreter's.
    pub jit_batch_over_interpreter: f64,
}

/// All figures of `reachbc bench simulate`.
#[derive(Clone, Debug, Serialize)]
pub struct SimulateFigures {
    /// Per-field evaluator throughput.
    pub fields: Vec<FieldFigures>,
    /// RK4 steps per second on the car under the baseline controller (JIT).
    pub car_rk4_steps_per_s: f64,
    /// Evaluations timed per evaluator and field.
    pub evaluations: usize,
}

struct Case {
    name: &'static str,
    states: Vec<&'static str>,
    exprs: Vec<&'static str>,
    closure: fn(&[f64], &mut [f64]),
    closure_batch: fn(usize, &[f64], &mut [f64]),
    scale: f64,
}

/// `f` over a structure-of-arrays batch of `n` points (`D` inputs, `O`
/// outputs); generic so that the compiler inlines `f` into the loop.
fn soa<const D: usize, const O: usize>(
    f: impl Fn(&[f64], &mut [f64]),
    n: usize,
    xs: &[f64],
    out: &mut [f64],
) {
    let (mut x, mut o) = ([0.0; D], [0.0; O]);
    for j in 0..n {
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = xs[i * n + j];
        }
        f(&x, &mut o);
        for (k, ok) in o.iter().enumerate() {
            out[k * n + j] = *ok;
        }
    }
}

fn car_baseline(x: &[f64], out: &mut [f64]) {
    let (px, py, th) = (x[0], x[1], x[2]);
    let d = ((px - 10.0).powi(2) + (py - 10.0).powi(2)).sqrt();
    let v = 0.2 * (1.0 - (-3.54 * d).exp());
    let w = 0.06 * ((10.0 - py).atan2(10.0 - px) - th);
    out[0] = v * th.cos();
    out[1] = v * th.sin();
    out[2] = w;
}

fn car_held(x: &[f64], out: &mut [f64]) {
    let th = x[2];
    out[0] = 2.0 * th.cos();
    out[1] = 2.0 * th.sin();
    out[2] = 0.05;
}

fn linear_complex(x: &[f64], out: &mut [f64]) {
    out[0] = x[1];
    out[1] = -0.2 * x[0] - 0.2 * x[1];
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "car (baseline controller)",
            states: vec!["x", "y", "theta"],
            exprs: vec![
                "0.2*(1 - exp(-3.54*sqrt((x - 10)^2 + (y - 10)^2)))*cos(theta)",
                "0.2*(1 - exp(-3.54*sqrt((x - 10)^2 + (y - 10)^2)))*sin(theta)",
                "0.06*(atan2(10 - y, 10 - x) - theta)",
            ],
            closure: car_baseline,
            closure_batch: |n, xs, out| soa::<3, 3>(car_baseline, n, xs, out),
            scale: 10.0,
        },
        Case {
            name: "car (inputs held: v = 2, omega = 0.05)",
            states: vec!["x", "y", "theta"],
            exprs: vec!["2*cos(theta)", "2*sin(theta)", "0.05"],
            closure: car_held,
            closure_batch: |n, xs, out| soa::<3, 3>(car_held, n, xs, out),
            scale: 10.0,
        },
        Case {
            name: "linear complex",
            states: vec!["x", "y"],
            exprs: vec!["y", "-0.2*x - 0.2*y"],
            closure: linear_complex,
            closure_batch: |n, xs, out| soa::<2, 2>(linear_complex, n, xs, out),
            scale: 3.0,
        },
    ]
}

fn spec_of(case: &Case) -> FunctionSpec {
    FunctionSpec {
        // The expressions go through the spec grammar and the symbolic core,
        // exactly as a spec's dynamics would.
        outputs: case
            .exprs
            .iter()
            .map(|e| parse_free(e).expect("benchmark expression"))
            .collect(),
        x: case.states.iter().map(|s| s.to_string()).collect(),
        p: vec![],
    }
}

fn points(dim: usize, scale: f64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..1024 * dim)
        .map(|_| rng.random_range(-scale..scale))
        .collect()
}

/// Seconds per evaluation of `f` over the point table, one run.
fn time_per_eval(
    evals: usize,
    dim: usize,
    pts: &[f64],
    f: &mut dyn FnMut(&[f64], &mut [f64]),
) -> f64 {
    let mut out = vec![0.0; dim];
    let start = Instant::now();
    let mut k = 0;
    for _ in 0..evals {
        f(black_box(&pts[k * dim..(k + 1) * dim]), &mut out);
        black_box(&out);
        k = (k + 1) & 1023;
    }
    start.elapsed().as_secs_f64() / evals as f64
}

/// A batch evaluation `(n, xs, out)` in structure-of-arrays layout.
type BatchEval<'a> = dyn FnMut(usize, &[f64], &mut [f64]) + 'a;

/// Seconds per point of `f` over batches of the 1024 points, one run.
fn time_per_batched_eval(evals: usize, dim: usize, pts: &[f64], f: &mut BatchEval<'_>) -> f64 {
    let n = pts.len() / dim;
    // Structure-of-arrays: input i of point j at i*n + j.
    let soa: Vec<f64> = (0..dim)
        .flat_map(|i| (0..n).map(move |j| pts[j * dim + i]))
        .collect();
    let mut out = vec![0.0; dim * n];
    let calls = evals.div_ceil(n);
    let start = Instant::now();
    for _ in 0..calls {
        f(n, black_box(&soa), &mut out);
        black_box(&out);
    }
    start.elapsed().as_secs_f64() / (calls * n) as f64
}

/// Best (smallest) time of each measurement over `ROUNDS` rounds in which
/// every measurement runs once, in turn. Interleaving makes the ratios
/// robust to the load of a shared machine changing during the run.
fn interleaved_best(measurements: &mut [&mut dyn FnMut() -> f64]) -> Vec<f64> {
    const ROUNDS: usize = 7;
    let mut best = vec![f64::INFINITY; measurements.len()];
    for _ in 0..ROUNDS {
        for (b, m) in best.iter_mut().zip(measurements.iter_mut()) {
            *b = b.min(m());
        }
    }
    best
}

/// Runs the simulation benchmarks with `evals` evaluations per measurement.
pub fn simulate(evals: usize) -> SimulateFigures {
    let mut fields = Vec::new();
    for case in cases() {
        let spec = spec_of(&case);
        let dim = spec.x.len();
        let jit = Jit::compile(&spec).expect("benchmark field compiles");
        let interp = Interpreter::new(&spec).expect("benchmark field resolves");
        let pts = points(dim, case.scale);
        let closure = case.closure;
        let closure_batch = case.closure_batch;
        let per_round = evals / 4 + 1;
        let t = interleaved_best(&mut [
            &mut || time_per_eval(per_round, dim, &pts, &mut |x, o| jit.eval(x, &[], o)),
            &mut || {
                time_per_eval(per_round / 4 + 1, dim, &pts, &mut |x, o| {
                    interp.eval(x, &[], o)
                })
            },
            &mut || time_per_eval(per_round, dim, &pts, &mut |x, o| closure(x, o)),
            &mut || {
                time_per_batched_eval(per_round, dim, &pts, &mut |n, x, o| {
                    jit.eval_batch(n, x, &[], o)
                })
            },
            &mut || {
                time_per_batched_eval(per_round, dim, &pts, &mut |n, x, o| closure_batch(n, x, o))
            },
        ]);
        let (t_jit, t_int, t_clo, t_batch, t_clo_batch) = (t[0], t[1], t[2], t[3], t[4]);
        fields.push(FieldFigures {
            field: case.name.to_string(),
            jit_per_s: 1.0 / t_jit,
            interpreter_per_s: 1.0 / t_int,
            closure_per_s: 1.0 / t_clo,
            jit_over_closure: t_clo / t_jit,
            jit_over_interpreter: t_int / t_jit,
            jit_batch_per_s: 1.0 / t_batch,
            closure_batch_per_s: 1.0 / t_clo_batch,
            jit_batch_over_closure_batch: t_clo_batch / t_batch,
            jit_batch_over_interpreter: t_int / t_batch,
        });
    }
    let car = spec_of(&cases()[0]);
    let jit = Jit::compile(&car).expect("car field compiles");
    let field = Field::new(&jit, vec![]);
    let mut k: [Vec<f64>; 5] = std::array::from_fn(|_| vec![0.0; 3]);
    let (mut x, mut next) = (vec![0.0, 0.0, 0.8], vec![0.0; 3]);
    let steps = evals / 4 + 1;
    let start = Instant::now();
    for _ in 0..steps {
        rk4_step(&field, black_box(&x), 1e-3, &mut next, &mut k);
        std::mem::swap(&mut x, &mut next);
    }
    black_box(&x);
    let car_rk4_steps_per_s = steps as f64 / start.elapsed().as_secs_f64();
    SimulateFigures {
        fields,
        car_rk4_steps_per_s,
        evaluations: evals,
    }
}

/// The figures as a text table.
pub fn simulate_report(f: &SimulateFigures) -> String {
    let mut s = format!(
        "vector-field evaluation (best of 7 interleaved rounds of about {} evaluations each)\n{:<42} {:>14} {:>14} {:>14} {:>10} {:>10}\n",
        f.evaluations / 4,
        "field",
        "JIT eval/s",
        "interp eval/s",
        "closure eval/s",
        "JIT/clos",
        "JIT/interp"
    );
    for r in &f.fields {
        s.push_str(&format!(
            "{:<42} {:>14.3e} {:>14.3e} {:>14.3e} {:>10.2} {:>10.1}\n",
            r.field,
            r.jit_per_s,
            r.interpreter_per_s,
            r.closure_per_s,
            r.jit_over_closure,
            r.jit_over_interpreter
        ));
    }
    s.push_str(&format!(
        "\nbatches of 1024 points (structure of arrays)\n{:<42} {:>14} {:>14} {:>10} {:>10}\n",
        "field", "JIT eval/s", "closure eval/s", "JIT/clos", "JIT/interp"
    ));
    for r in &f.fields {
        s.push_str(&format!(
            "{:<42} {:>14.3e} {:>14.3e} {:>10.2} {:>10.1}\n",
            r.field,
            r.jit_batch_per_s,
            r.closure_batch_per_s,
            r.jit_batch_over_closure_batch,
            r.jit_batch_over_interpreter
        ));
    }
    s.push_str(&format!(
        "RK4 steps per second, car under the baseline controller (JIT): {:.3e}\n",
        f.car_rk4_steps_per_s
    ));
    s.push_str("targets: JIT/closure >= 0.7, JIT/interpreter >= 10\n");
    s
}

/// Timing of one certificate's verification.
#[derive(Clone, Debug, Serialize)]
pub struct VerifyFigures {
    /// `spec/problem/certificate`.
    pub case: String,
    /// Prover.
    pub solver: String,
    /// Runs timed.
    pub runs: usize,
    /// Median seconds.
    pub median_s: f64,
    /// 99th percentile seconds.
    pub p99_s: f64,
    /// Verdict (must be `valid` for the bundled valid certificates).
    pub verdict: String,
}

/// Verifies each case study's valid certificate `runs` times per prover.
pub fn verify(root: &std::path::Path, runs: usize) -> Result<Vec<VerifyFigures>, String> {
    use reachbc::verify::{self as v, Options, SolverChoice};
    let cases = [
        ("linear_real", "reach_closed"),
        ("linear_real", "reach_hull"),
        ("linear_complex", "reach"),
        ("car", "step"),
    ];
    let mut out = Vec::new();
    for (name, problem) in cases {
        let spec = bundled(root, name)?;
        let p = spec.problem(problem).ok_or("bundled problem missing")?;
        let cert = p
            .certificates
            .iter()
            .find(|c| c.name == "valid")
            .ok_or("bundled certificate missing")?;
        let polynomial = reachbc::model::BarrierModel::build(&spec, p).is_polynomial();
        let solvers: &[(&str, SolverChoice)] = if polynomial {
            &[
                ("auto", SolverChoice::Auto),
                ("interval", SolverChoice::Interval),
                ("z3", SolverChoice::Z3),
                // Without the `sos` feature its rows say `unknown`.
                ("sos", SolverChoice::Sos),
            ]
        } else {
            &[
                ("auto", SolverChoice::Auto),
                ("interval", SolverChoice::Interval),
                ("relaxation", SolverChoice::Relaxation),
            ]
        };
        for &(label, solver) in solvers {
            let options = Options {
                solver,
                ..Options::default()
            };
            let mut times = Vec::with_capacity(runs);
            let mut verdict = String::new();
            for _ in 0..runs {
                let start = Instant::now();
                let r = v::verify(&spec, p, &cert.coefficients, &options);
                times.push(start.elapsed().as_secs_f64());
                verdict = format!("{:?}", r.verdict).to_lowercase();
            }
            times.sort_by(f64::total_cmp);
            out.push(VerifyFigures {
                case: format!("{name}/{problem}/valid"),
                solver: label.into(),
                runs,
                median_s: quantile(&times, 0.5),
                p99_s: quantile(&times, 0.99),
                verdict,
            });
        }
    }
    Ok(out)
}

/// The verification figures as a text table.
pub fn verify_report(rows: &[VerifyFigures]) -> String {
    let mut s = format!(
        "{:<36} {:<9} {:>6} {:>12} {:>12}  verdict\n",
        "certificate", "prover", "runs", "median ms", "p99 ms"
    );
    for r in rows {
        s.push_str(&format!(
            "{:<36} {:<9} {:>6} {:>12.3} {:>12.3}  {}\n",
            r.case,
            r.solver,
            r.runs,
            r.median_s * 1e3,
            r.p99_s * 1e3,
            r.verdict
        ));
    }
    s.push_str("times include building the symbolic model and conditions from the spec (extraction); paper: < 700 ms with dReal\n");
    s.push_str("targets: median <= 10 ms (car), <= 2 ms (linear systems)\n");
    s
}

/// Success rate and time distribution of synthesis on random instances.
#[derive(Clone, Debug, Serialize)]
pub struct SynthFigures {
    /// `spec/problem`.
    pub case: String,
    /// Instances tried.
    pub instances: usize,
    /// Time budget per instance (s).
    pub budget_s: f64,
    /// Certified within the budget.
    pub certified: usize,
    /// Fraction certified within the budget.
    pub rate: f64,
    /// Median seconds (all instances).
    pub median_s: f64,
    /// Mean seconds.
    pub mean_s: f64,
    /// 99th percentile seconds.
    pub p99_s: f64,
    /// Maximum seconds.
    pub max_s: f64,
}

/// Dataset generation throughput.
#[derive(Clone, Debug, Serialize)]
pub struct DatasetFigures {
    /// `spec/problem`.
    pub case: String,
    /// Sweep points generated.
    pub points: usize,
    /// Certified records.
    pub certified: usize,
    /// Certified records per second.
    pub per_s: f64,
    /// Projected minutes for the paper's 5414 certificates.
    pub minutes_for_5414: f64,
}

/// Random instances of a problem's family (uniform in every range).
fn random_instances(
    spec: &reachbc::ir::Spec,
    problem: &reachbc::ir::Problem,
    n: usize,
    seed: u64,
) -> Result<Vec<reachbc::learn::dataset::SweepPoint>, String> {
    // A dense sweep, then a seeded random choice of its points.
    let all = reachbc::learn::dataset::sweep(spec, problem, 20_000).map_err(|e| e.to_string())?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Ok((0..n)
        .map(|_| all[rng.random_range(0..all.len())].clone())
        .collect())
}

/// Synthesis on `n` random instances per case; and dataset throughput on
/// the car.
pub fn synth(
    root: &std::path::Path,
    n: usize,
) -> Result<(Vec<SynthFigures>, DatasetFigures), String> {
    // Long by design: one benchmark table: every row measured in the same process, in the
    // order printed.
    use reachbc::synth::{self as s, SynthOptions};
    let mut rows = Vec::new();
    for (name, problem, budget) in [
        ("car", "sweep", 2.0),
        ("linear_real", "reach_hull", 0.5),
        ("linear_complex", "sweep", 0.5),
    ] {
        let spec = bundled(root, name)?;
        let p = spec.problem(problem).ok_or("bundled problem missing")?;
        let horizon = p
            .horizon
            .as_ref()
            .map(reachbc::symbolic::rational::to_f64)
            .ok_or("bundled problem has no horizon")?;
        let bloats = reachbc::synth::bloats_of(p);
        let mut times = Vec::new();
        let mut certified = 0;
        for (k, point) in random_instances(&spec, p, n, 7)?.iter().enumerate() {
            let (ispec, iproblem) = reachbc::model::instance::Instance::of(&spec, p)
                .with_initial(&point.initial)
                .with_inputs(&point.inputs)
                .into_parts();
            let mut sim = reachbc::sim::simulate::Settings::new(horizon);
            sim.seed = k as u64;
            let options = SynthOptions {
                seed: k as u64,
                ..SynthOptions::new(Duration::from_secs_f64(budget), p.mode, bloats.clone(), sim)
            };
            let start = Instant::now();
            let r = s::synthesize(&ispec, &iproblem, &options).map_err(|e| e.to_string())?;
            let t = start.elapsed().as_secs_f64();
            if r.certified && t <= budget {
                certified += 1;
            }
            times.push(t);
        }
        let mut sorted = times.clone();
        sorted.sort_by(f64::total_cmp);
        rows.push(SynthFigures {
            case: format!("{name}/{problem}"),
            instances: n,
            budget_s: budget,
            certified,
            rate: certified as f64 / n as f64,
            median_s: quantile(&sorted, 0.5),
            mean_s: times.iter().sum::<f64>() / n as f64,
            p99_s: quantile(&sorted, 0.99),
            max_s: *sorted.last().unwrap_or(&0.0),
        });
    }
    // Dataset throughput on the car sweep.
    let spec = bundled(root, "car")?;
    let p = spec.problem("sweep").ok_or("bundled problem missing")?;
    let out = std::env::temp_dir().join(format!(
        "reachbc-bench-dataset-{}.jsonl",
        std::process::id()
    ));
    let _ = std::fs::remove_file(&out);
    let points = (n * 4).max(50);
    let options = reachbc::learn::dataset::DatasetOptions {
        count: points,
        shard: (0, 1),
        seed: 0,
        timeout: Duration::from_secs(2),
        augment: 0,
        sigma: 0.0,
        mode: p.mode,
        bloats: reachbc::synth::bloats_of(p),
        samples: 32,
        interior: reachbc::synth::Interior::NONE,
        seed_weight: 0.5,
        random: false,
        region: None,
    };
    let summary = reachbc::learn::dataset::generate(&spec, p, &options, &out, &mut |_, _| {})
        .map_err(|e| e.to_string())?;
    let _ = std::fs::remove_file(&out);
    let per_s = summary.certified as f64 / summary.seconds;
    let dataset = DatasetFigures {
        case: "car/sweep".into(),
        points,
        certified: summary.certified,
        per_s,
        minutes_for_5414: 5414.0 / per_s / 60.0,
    };
    Ok((rows, dataset))
}

/// The synthesis figures as a text table.
pub fn synth_report(rows: &[SynthFigures], d: &DatasetFigures) -> String {
    let mut s = format!(
        "{:<28} {:>5} {:>8} {:>10} {:>9} {:>9} {:>9} {:>9}\n",
        "problem", "n", "budget", "certified", "median s", "mean s", "p99 s", "max s"
    );
    for r in rows {
        s.push_str(&format!(
            "{:<28} {:>5} {:>7.1}s {:>9.1}% {:>9.4} {:>9.4} {:>9.4} {:>9.4}\n",
            r.case,
            r.instances,
            r.budget_s,
            100.0 * r.rate,
            r.median_s,
            r.mean_s,
            r.p99_s,
            r.max_s
        ));
    }
    s.push_str("paper (FOSSIL, car, 100 instances): 78% within 2 s, mean 7.11 s (valid ones), max 160 s, 3 time-outs at 200 s\n");
    s.push_str(&format!(
        "dataset throughput, {}: {} of {} points certified, {:.1} certificates/s, {:.1} min for 5414 (paper: 10 hours)\n",
        d.case, d.certified, d.points, d.per_s, d.minutes_for_5414
    ));
    s
}

/// Planning-loop figures for one configuration.
#[derive(Clone, Debug, Serialize)]
pub struct PlanFigures {
    /// `cegis` (every step synthesized) or `metann` (predicted, repaired
    /// when the prediction fails).
    pub certificates: String,
    /// The plan run (`paper`: base, then safe controllers; `routed`: the
    /// obstacle-aware proposals).
    pub plan: String,
    /// Obstacles per layout.
    pub obstacles: usize,
    /// Applied steps by how they were certified: the prediction as is,
    /// after the level fit, by repair or synthesis, and by a safe
    /// controller.
    pub by_path: std::collections::BTreeMap<String, usize>,
    /// Layouts run.
    pub layouts: usize,
    /// Planning iterations (steps) run.
    pub steps: usize,
    /// Median milliseconds per iteration.
    pub median_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
    /// Iterations whose first attempt (base controller) was certified by
    /// the prediction as is.
    pub predicted: usize,
    /// Base steps whose prediction was proved after the level fit
    /// (`metann::fit_level`).
    pub fitted: usize,
    /// Layouts with a collision (must be 0).
    pub collisions: usize,
    /// Applied (certified) steps.
    pub applied: usize,
    /// Applied steps whose horizon was proved (sound-horizon mode).
    pub sound: usize,
    /// Layouts that reached the target.
    pub reached: usize,
    /// Layouts that stopped.
    pub stopped: usize,
    /// Applied steps from whose sensing box one of 1000 fresh trajectories
    /// meets an obstacle: for the simulation-judged reference the
    /// collisions that judging by simulation lets through, for the
    /// certified rows an independent check of their certificates.
    pub unsafe_steps: Option<usize>,
}

/// The name of the simulation-judged reference rows.
const SIMULATED: &str = "simulation only (unsound)";

/// Applied steps of `run` from whose sensing box one of 1000 seeded fresh
/// trajectories (RK4 at 0.01) meets one of the layout's obstacles.
fn resimulated_collisions(
    spec: &reachbc::ir::Spec,
    plan: &reachbc::ir::Plan,
    layout: &[reachbc::plan::BoxObstacle],
    run: &reachbc::plan::PlanRun,
) -> Result<usize, String> {
    use rand::{Rng, SeedableRng};
    use reachbc::sim::integrate::{Field, Method, integrate};
    let problem = &spec.problems[plan.problem];
    let compiled = reachbc::sim::simulate::CompiledField::new(
        spec,
        problem,
        reachbc::sim::simulate::Backend::Jit,
    )
    .map_err(|e| e.to_string())?;
    let sensing: Vec<f64> = plan
        .sensing
        .iter()
        .map(reachbc::symbolic::rational::to_f64)
        .collect();
    let step = reachbc::symbolic::rational::to_f64(&plan.step);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1000);
    let hits = |x: &[f64]| {
        layout
            .iter()
            .any(|b| b.iter().all(|(i, lo, hi)| *lo <= x[*i] && x[*i] <= *hi))
    };
    let mut unsafe_steps = 0;
    for s in &run.steps {
        let Some(a) = s.applied() else { continue };
        let p: Vec<f64> = compiled
            .inputs
            .iter()
            .map(|n| {
                a.inputs
                    .iter()
                    .find(|(m, _)| m == n)
                    .map_or(0.0, |(_, v)| *v)
            })
            .collect();
        let field = Field::new(compiled.function.as_ref(), p);
        let mut hit = false;
        for _ in 0..1000 {
            let x0: Vec<f64> = s
                .state
                .iter()
                .zip(&sensing)
                .map(|(c, w)| c + w * rng.random_range(-1.0..=1.0))
                .collect();
            let path = integrate(&field, &x0, step, Method::Rk4 { step: 0.01 })
                .map_err(|e| e.to_string())?;
            if (0..path.len()).any(|n| hits(path.state(n))) {
                hit = true;
                break;
            }
        }
        unsafe_steps += usize::from(hit);
    }
    Ok(unsafe_steps)
}

/// Runs the car's `paper` plan over `n` suite layouts, with CEGIS
/// certificates and, when `model` is given, with the MetaNN.
pub fn plan(
    root: &std::path::Path,
    n: usize,
    model: Option<&std::path::Path>,
) -> Result<Vec<PlanFigures>, String> {
    use reachbc::plan::{HorizonMode, Judge, PlanOptions, Planner, scenario_layouts};
    // Long by design: one table row per configuration, each a loop over
    // the layouts that tallies every column of the row.
    let spec = bundled(root, "car")?;
    let find = |name: &str| {
        spec.plans
            .iter()
            .find(|p| p.name == name)
            .ok_or(format!("spec/car.yaml has no plan `{name}`"))
    };
    let (paper, routed, passages) = (find("paper")?, find("routed")?, find("passages")?);
    // The second vehicle, with its own model when bundled.
    let di = bundled(root, "double_integrator")?;
    let di_routed = di
        .plans
        .iter()
        .find(|p| p.name == "routed")
        .ok_or("spec/double_integrator.yaml has no plan `routed`")?;
    let di_net = reachbc::learn::metann::MetaNet::load(
        &root.join("models/double_integrator_plan_step"),
        &di,
        &di.problems[di_routed.problem],
    )
    .ok();
    let net = match model {
        Some(m) => Some(
            reachbc::learn::metann::MetaNet::load(m, &spec, &spec.problems[paper.problem])
                .map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    let mut out = Vec::new();
    // Each row's spec, plan and runs, for the re-simulation at the end.
    let mut planned = Vec::new();
    // The paper's loop (CEGIS, then with a model the MetaNN in both
    // horizon modes), then the routed proposals on 3, 6 and 10 obstacles.
    let wr = HorizonMode::WorkingRegion;
    let sh = HorizonMode::SoundHorizon;
    let mut configs = vec![(&spec, paper, None, wr, "cegis", 3)];
    if let Some(net) = net.as_ref() {
        configs.push((&spec, paper, Some(net), wr, "metann", 3));
        configs.push((&spec, paper, Some(net), sh, "metann+sound-horizon", 3));
        for k in [3, 6, 10] {
            configs.push((&spec, routed, Some(net), wr, "metann", k));
        }
        configs.push((&spec, routed, Some(net), sh, "metann+sound-horizon", 3));
        configs.push((&spec, passages, Some(net), wr, "metann", 0));
    }
    // Reference (b): the same proposals accepted by simulation alone (an
    // upper bound on what they can reach; unsound by construction).
    for k in [3, 6, 10] {
        configs.push((&spec, routed, None, wr, SIMULATED, k));
    }
    configs.push((&spec, passages, None, wr, SIMULATED, 0));
    configs.push((&di, di_routed, None, wr, SIMULATED, 3));
    if let Some(net) = di_net.as_ref() {
        configs.push((&di, di_routed, Some(net), wr, "metann", 3));
    }
    for (spec, declared, net, mode, name, obstacles) in configs {
        let mut the_plan = declared.clone();
        if let Some(sc) = the_plan.scenarios.as_mut() {
            sc.obstacles = obstacles;
        }
        let the_plan = &the_plan;
        let layouts = scenario_layouts(spec, the_plan);
        let mut ms = Vec::new();
        let mut f = PlanFigures {
            plan: format!("{}/{}", spec.name, the_plan.name),
            obstacles,
            by_path: Default::default(),
            certificates: name.into(),
            layouts: 0,
            steps: 0,
            median_ms: 0.0,
            p99_ms: 0.0,
            predicted: 0,
            fitted: 0,
            sound: 0,
            applied: 0,
            collisions: 0,
            reached: 0,
            stopped: 0,
            unsafe_steps: None,
        };
        let options = PlanOptions {
            mode,
            judge: if name == SIMULATED {
                Judge::Simulation(64)
            } else {
                Judge::Certificates
            },
            ..PlanOptions::default()
        };
        let mut runs = Vec::new();
        for layout in layouts.iter().take(n) {
            let planner = Planner::new(spec, the_plan, net, Some(layout), options.clone())
                .map_err(|e| e.to_string())?;
            runs.push((
                layout.clone(),
                planner.run(&|_| {}).map_err(|e| e.to_string())?,
            ));
        }
        for (_, run) in &runs {
            f.layouts += 1;
            f.collisions += usize::from(run.collisions > 0);
            f.reached += usize::from(run.reached_target);
            f.stopped += usize::from(run.stopped.is_some());
            for s in &run.steps {
                ms.push(s.ms);
                if s.attempts.first().is_some_and(|a| a.path == "predicted") {
                    f.predicted += 1;
                }
                if s.attempts.first().is_some_and(|a| a.path == "fitted") {
                    f.fitted += 1;
                }
                if let Some(a) = s.applied() {
                    f.applied += 1;
                    f.sound += usize::from(a.mode == HorizonMode::SoundHorizon);
                    let how = if a.controller == "base" || a.controller == "fan" {
                        a.path.to_string()
                    } else {
                        "safe controller".to_string()
                    };
                    *f.by_path.entry(how).or_insert(0) += 1;
                }
            }
        }
        ms.sort_by(f64::total_cmp);
        f.steps = ms.len();
        if !ms.is_empty() {
            f.median_ms = quantile(&ms, 0.5);
            f.p99_ms = quantile(&ms, 0.99);
        }
        out.push(f);
        planned.push((spec, the_plan.clone(), runs));
    }
    // Every row, certified or not, is re-simulated: for the certified ones
    // an independent check of what their certificates claim. After every
    // row has run, not between layouts, where it slowed the next layout's
    // steps by a quarter (the 10-obstacle suite's 3.4 ms median became
    // 4.3 ms).
    for (row, (spec, the_plan, runs)) in out.iter_mut().zip(&planned) {
        for (layout, run) in runs {
            *row.unsafe_steps.get_or_insert(0) +=
                resimulated_collisions(spec, the_plan, layout, run)?;
        }
    }
    Ok(out)
}

/// The planning figures as text, against the paper's 0.03 s per iteration
/// and the 5 ms target.
pub fn plan_report(rows: &[PlanFigures]) -> String {
    let mut o = String::from(
        "car plans over suite layouts (paper: about 30 ms per iteration on a laptop; target 5 ms)\n",
    );
    for r in rows {
        o.push_str(&format!(
            "  {:<24} {:<21} {:>2} obstacles, {} layouts, {} iterations: median {:.2} ms (paper/ours {:.1}x, target/ours {:.2}x), p99 {:.2} ms; first attempt predicted as is {}, level-fitted {}; applied steps by path {}; horizon proved on {} of {} applied steps; collisions {}{}, reached {}, stopped {}\n",
            r.plan,
            r.certificates,
            r.obstacles,
            r.layouts,
            r.steps,
            r.median_ms,
            30.0 / r.median_ms.max(1e-9),
            5.0 / r.median_ms.max(1e-9),
            r.p99_ms,
            r.predicted,
            r.fitted,
            r.by_path
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", "),
            r.sound,
            r.applied,
            r.collisions,
            r.unsafe_steps
                .map(|u| format!(" (steps that 1000 fresh trajectories show unsafe: {u})"))
                .unwrap_or_default(),
            r.reached,
            r.stopped
        ));
    }
    o
}

/// The bundled spec `spec/NAME.yaml` under `root`.
fn bundled(root: &std::path::Path, name: &str) -> Result<reachbc::ir::Spec, String> {
    let path = root.join(format!("spec/{name}.yaml"));
    reachbc::load_spec(&path)
        .map(|(spec, _)| spec)
        .map_err(|(d, _)| format!("{}: {}", path.display(), d[0].message))
}

/// One row of `reachbc bench suite`.
#[derive(serde::Serialize)]
struct SuiteRow {
    spec: String,
    problem: String,
    mode: &'static str,
    region: &'static str,
    learner: &'static str,
    states: usize,
    degree: u32,
    certified: bool,
    guarantee: Option<String>,
    seconds: f64,
    failure: Option<String>,
}

/// Time budget of each suite row.
const SUITE_BUDGET: Duration = Duration::from_secs(10);

fn suite(root: &std::path::Path) -> Result<Vec<SuiteRow>, String> {
    use reachbc::sim::region::WorkingRegion;
    use reachbc::synth::{self as s, SynthOptions};
    let dir = root.join("spec/benchmarks");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    files.sort();
    let mut rows = Vec::new();
    for path in files {
        let (spec, _) = reachbc::load_spec(&path)
            .map_err(|(d, _)| format!("{}: {}", path.display(), d[0].message))?;
        for p in &spec.problems {
            let horizon = p.horizon_seconds().map_err(|e| e.to_string())?;
            let mut sim = reachbc::sim::simulate::Settings::new(horizon);
            sim.domain = reachbc::sim::simulate::domain_box(&spec, p);
            let base = SynthOptions::new(SUITE_BUDGET, p.mode, s::bloats_of(p), sim);
            // A box or an octagon as it is; another shape (a ball, ...)
            // proved on the set itself, sampled in its bounding box.
            let declared = super::synth::declared_region(&spec, p)
                .map(|r| (r, false))
                .or_else(|_| super::synth::declared_bounding_box(&spec, p).map(|r| (r, true)));
            let mut runs: Vec<(&'static str, Option<(WorkingRegion, bool)>)> =
                vec![("simulated", None)];
            if let Ok(r) = declared {
                runs.push(("declared", Some(r)));
            }
            let learners = [s::Learner::Lp, s::Learner::Sos, s::Learner::Auto];
            for ((region, declared), learner) in runs
                .iter()
                .flat_map(|r| learners.iter().map(move |l| (r, *l)))
            {
                let options = SynthOptions {
                    learner,
                    on_declared_set: declared.as_ref().is_some_and(|(_, on_set)| *on_set),
                    ..base.clone()
                };
                let start = Instant::now();
                let r = match declared {
                    None => s::synthesize(&spec, p, &options),
                    Some((d, _)) => s::synthesize_in(&spec, p, d.clone(), &options),
                };
                let seconds = start.elapsed().as_secs_f64();
                let (certified, guarantee, failure) =
                    suite_outcome(&spec, p, p.mode, r.as_ref().map_err(|e| e.to_string()));
                rows.push(SuiteRow {
                    spec: spec.name.clone(),
                    problem: p.name.clone(),
                    mode: p.mode.as_str(),
                    region,
                    learner: learner.name(),
                    states: spec.states.len(),
                    degree: spec.templates[p.template].degree,
                    certified,
                    guarantee,
                    seconds,
                    failure,
                });
            }
            rows.push(closed_suite_row(&spec, p, &base));
        }
    }
    Ok(rows)
}

/// The suite's closed-mode row of `p`: the all-time guarantee on the
/// simulated hull (widened as closed mode widens it), `auto` learner, at
/// the template's degree or 2 where it is lower (an affine `B` has no
/// bounded sublevel set).
fn closed_suite_row(
    spec: &reachbc::ir::Spec,
    p: &reachbc::ir::Problem,
    base: &reachbc::synth::SynthOptions,
) -> SuiteRow {
    use reachbc::synth as s;
    let degree = spec.templates[p.template].degree.max(2);
    let options = s::SynthOptions {
        learner: s::Learner::Auto,
        mode: reachbc::ir::Mode::Closed,
        ..base.clone()
    };
    let start = Instant::now();
    let r = reachbc::model::instance::Instance::of(spec, p)
        .with_degree(degree)
        .map_err(|e| e.to_string())
        .and_then(|i| {
            let (ispec, iproblem) = i.into_parts();
            s::synthesize(&ispec, &iproblem, &options)
                .map(|r| (r, ispec, iproblem))
                .map_err(|e| e.to_string())
        });
    let seconds = start.elapsed().as_secs_f64();
    let (certified, guarantee, failure) = match &r {
        Ok((r, ispec, iproblem)) => suite_outcome(ispec, iproblem, options.mode, Ok(r)),
        Err(e) => (false, None, Some(e.clone())),
    };
    SuiteRow {
        spec: spec.name.clone(),
        problem: p.name.clone(),
        mode: options.mode.as_str(),
        region: "simulated",
        learner: options.learner.name(),
        states: spec.states.len(),
        degree,
        certified,
        guarantee,
        seconds,
        failure,
    }
}

/// A suite run's outcome: whether it is certified, its guarantee's kind,
/// and why it failed (the error's words when it could not run).
fn suite_outcome(
    spec: &reachbc::ir::Spec,
    p: &reachbc::ir::Problem,
    mode: reachbc::ir::Mode,
    r: Result<&reachbc::synth::Synthesis, String>,
) -> (bool, Option<String>, Option<String>) {
    match r {
        Ok(r) => {
            let initial = reachbc::model::instance::initial_hull(spec, p).unwrap_or_default();
            let g =
                reachbc::synth::guarantee::of_synthesis(spec, p, mode, r, &initial, 1, None, None);
            (r.certified, g.map(|g| g.kind), r.failure.clone())
        }
        Err(e) => (false, None, Some(e)),
    }
}

/// One row of `reachbc bench scale`.
#[derive(serde::Serialize)]
struct ScaleRow {
    mode: &'static str,
    states: usize,
    degree: u32,
    coefficients: usize,
    learner: &'static str,
    certified: bool,
    seconds: f64,
    learn: f64,
    verify: f64,
    failure: Option<String>,
}

/// The generated system of `bench scale` in `n` states: `x_i' = -x_i +
/// 0.5 x_{i+1} - 0.2 x_i^3` (indices cyclic; stable: the linear part's
/// eigenvalues are `-1 + 0.5 ω` with `|ω| = 1`), X0 a small box, the unsafe
/// set `x_1 >= 1.5` within the domain `[-2, 2]^n`, a template of `degree`
/// over every state, in `mode` (its spec name) on the simulated hull.
fn scale_spec(n: usize, degree: u32, mode: &str) -> String {
    let names: Vec<String> = (1..=n).map(|i| format!("x{i}")).collect();
    let dynamics: String = (0..n)
        .map(|i| {
            let (x, next) = (&names[i], &names[(i + 1) % n]);
            format!("    {x}: -{x} + 0.5*{next} - 0.2*{x}^3\n")
        })
        .collect();
    let boxed = |f: &dyn Fn(usize) -> &'static str| -> String {
        let parts: Vec<String> = (0..n).map(|i| format!("{}: {}", names[i], f(i))).collect();
        format!("{{{}}}", parts.join(", "))
    };
    format!(
        "system:\n  name: scale_{n}\n  states: [{}]\n  dynamics:\n{dynamics}sets:\n  domain:\n    box: {}\n  init:\n    box: {}\n  unsafe:\n    box: {}\ntemplates:\n  t:\n    degree: {degree}\nproblems:\n  p:\n    domain: domain\n    initial: init\n    unsafe: unsafe\n    template: t\n    mode: {mode}\n    horizon: 5\n",
        names.join(", "),
        boxed(&|_| "[-2, 2]"),
        boxed(&|_| "[0.4, 0.6]"),
        boxed(&|i| if i == 0 { "[1.5, 2]" } else { "[-2, 2]" }),
    )
}

fn scale() -> Result<Vec<ScaleRow>, CliError> {
    use reachbc::synth::Learner;
    let mut rows = Vec::new();
    for n in [2usize, 3, 4, 6, 8] {
        for degree in [2u32, 4, 6] {
            let terms = reachbc::symbolic::poly::basis_size(n, degree);
            // Past a few hundred coefficients each run is the 10 s limit.
            if terms > 300 {
                continue;
            }
            for learner in [Learner::Lp, Learner::Sos] {
                rows.push(scale_row(n, degree, "working-region", learner)?);
            }
        }
    }
    // Closed mode (all time) on the same systems, at the least degree it
    // takes, with the default learner.
    for n in [2usize, 3, 4, 6, 8] {
        rows.push(scale_row(n, 2, "closed", Learner::Auto)?);
    }
    Ok(rows)
}

/// One run of `bench scale`: [`scale_spec`]'s system in `n` states with a
/// template of `degree`, in `mode`, by `learner`, within [`SUITE_BUDGET`].
fn scale_row(
    n: usize,
    degree: u32,
    mode: &'static str,
    learner: reachbc::synth::Learner,
) -> Result<ScaleRow, CliError> {
    use reachbc::synth::{self as s, SynthOptions};
    let text = scale_spec(n, degree, mode);
    let spec = reachbc::front::parse_spec(&text, "scale.yaml").map_err(|d| {
        CliError::Input(format!(
            "the generated spec does not read: {}",
            d[0].message
        ))
    })?;
    let p = &spec.problems[0];
    let mut sim = reachbc::sim::simulate::Settings::new(5.0);
    sim.domain = reachbc::sim::simulate::domain_box(&spec, p);
    let options = SynthOptions {
        learner,
        ..SynthOptions::new(SUITE_BUDGET, p.mode, s::bloats_of(p), sim)
    };
    let start = Instant::now();
    let r = s::synthesize(&spec, p, &options);
    let seconds = start.elapsed().as_secs_f64();
    let (certified, learn, verify, failure) = match r {
        Ok(r) => (r.certified, r.stages.learn, r.stages.verify, r.failure),
        Err(e) => (false, 0.0, 0.0, Some(e.to_string())),
    };
    Ok(ScaleRow {
        mode,
        states: n,
        degree,
        coefficients: reachbc::symbolic::poly::basis_size(n, degree),
        learner: learner.name(),
        certified,
        seconds,
        learn,
        verify,
        failure,
    })
}

/// A table row's last column: the first 60 characters of why a run was
/// not certified, empty for a certified one.
fn why_not(certified: bool, failure: Option<&str>) -> String {
    if certified {
        return String::new();
    }
    failure.unwrap_or("").chars().take(60).collect()
}

fn scale_report(rows: &[ScaleRow]) -> String {
    let mut o = format!(
        "{:<14} {:>2} {:>3} {:>6} {:<7} {:<9} {:>7} {:>7} {:>7}  why not\n",
        "mode", "n", "deg", "coefs", "learner", "certified", "s", "learn", "verify"
    );
    for r in rows {
        o.push_str(&format!(
            "{:<14} {:>2} {:>3} {:>6} {:<7} {:<9} {:>7.2} {:>7.2} {:>7.2}  {}\n",
            r.mode,
            r.states,
            r.degree,
            r.coefficients,
            r.learner,
            if r.certified { "yes" } else { "no" },
            r.seconds,
            r.learn,
            r.verify,
            why_not(r.certified, r.failure.as_deref())
        ));
    }
    o
}

fn suite_report(rows: &[SuiteRow]) -> String {
    let mut o = format!(
        "{:<14} {:<16} {:<14} {:<10} {:<7} {:>3} {:>3} {:<10} {:<11} {:>7}  why not\n",
        "spec", "problem", "mode", "Xb", "learner", "n", "deg", "certified", "guarantee", "s"
    );
    for r in rows {
        o.push_str(&format!(
            "{:<14} {:<16} {:<14} {:<10} {:<7} {:>3} {:>3} {:<10} {:<11} {:>7.2}  {}\n",
            r.spec,
            r.problem,
            r.mode,
            r.region,
            r.learner,
            r.states,
            r.degree,
            if r.certified { "yes" } else { "no" },
            r.guarantee.as_deref().unwrap_or("-"),
            r.seconds,
            why_not(r.certified, r.failure.as_deref())
        ));
    }
    o
}

fn fuzz_report(f: &reachbc::fuzz::FuzzSummary, seconds: f64) -> String {
    let mut o = format!(
        "{} mutants in {seconds:.1} s: {} refused with diagnostics ({} unlocated), {} read; {} compiled, {} simulated, {} verified, {} synthesized; {} panic(s)\n",
        f.mutants,
        f.refused,
        f.unlocated,
        f.accepted,
        f.compiled,
        f.simulated,
        f.verified,
        f.synthesized,
        f.panic_count
    );
    for p in &f.panics {
        o.push_str(&format!("  panic: {p}\n"));
    }
    o
}

/// `reachbc bench`.
pub fn run(a: &BenchArgs) -> Result<Outcome, CliError> {
    let evals = a.evals;
    let root = || {
        std::env::current_dir().map_err(|e| CliError::Input(format!("no working directory: {e}")))
    };
    let in_root = |m: String| CliError::Input(format!("{m} (run from the repository root)"));
    let (text, value) = match a.which {
        Benchmark::Simulate => {
            let f = simulate(evals.max(1000));
            (simulate_report(&f), json!(f))
        }
        Benchmark::Verify => {
            let runs = (evals / 10_000).clamp(5, 10_000);
            let rows = verify(&root()?, runs).map_err(in_root)?;
            (verify_report(&rows), json!({"ok": true, "rows": rows}))
        }
        Benchmark::Synth => {
            let n = (evals / 20_000).clamp(5, 10_000);
            let (rows, dataset) = synth(&root()?, n).map_err(in_root)?;
            (
                synth_report(&rows, &dataset),
                json!({"ok": true, "rows": rows, "dataset": dataset}),
            )
        }
        Benchmark::Plan => {
            let root = root()?;
            let n = (evals / 20_000).clamp(1, 10_000);
            let model = root.join("models/car_plan_step");
            let model = model
                .with_extension("bpk")
                .exists()
                .then_some(model.as_path());
            let rows = plan(&root, n, model).map_err(in_root)?;
            (plan_report(&rows), json!({"ok": true, "rows": rows}))
        }
        Benchmark::Suite => {
            let rows = suite(&root()?).map_err(in_root)?;
            (suite_report(&rows), json!({"ok": true, "rows": rows}))
        }
        Benchmark::Scale => {
            let rows = scale()?;
            (scale_report(&rows), json!({"ok": true, "rows": rows}))
        }
        Benchmark::Fuzz => {
            let root = root()?;
            // The bundled specs and the benchmarks (balls, unions, `where:`).
            let mut paths: Vec<String> = ["car", "linear_complex", "linear_real"]
                .iter()
                .map(|name| format!("spec/{name}.yaml"))
                .collect();
            if let Ok(entries) = std::fs::read_dir(root.join("spec/benchmarks")) {
                let mut more: Vec<String> = entries
                    .filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
                    .filter_map(|p| p.strip_prefix(&root).ok().map(|p| p.display().to_string()))
                    .collect();
                more.sort();
                paths.extend(more);
            }
            let sources: Vec<(String, String)> = paths
                .into_iter()
                .map(|path| {
                    std::fs::read_to_string(root.join(&path))
                        .map(|text| (path, text))
                        .map_err(|e| in_root(e.to_string()))
                })
                .collect::<Result<_, _>>()?;
            let n = (evals / 20).max(1);
            let bar = super::common::progress(
                n as u64,
                "fuzz {bar:40} {pos}/{len} mutants ({per_sec}, ETA {eta})",
                a.output.json,
            );
            let start = Instant::now();
            let f = reachbc::fuzz::run(&sources, n, n, 0, Duration::from_millis(50), &mut |k| {
                bar.set_position(k as u64)
            });
            bar.finish_and_clear();
            let seconds = start.elapsed().as_secs_f64();
            (
                fuzz_report(&f, seconds),
                json!({"ok": true, "summary": f, "seconds": seconds}),
            )
        }
    };
    Ok(Outcome::ok(text, value))
}
