//! The Cranelift JIT against the reference interpreter, and the integrators
//! against exact solutions.

mod common;

use common::expr_strategy;
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reachbc::exec::function::{FunctionSpec, Interpreter, VectorFunction};
use reachbc::exec::jit::Jit;
use reachbc::model::BarrierModel;
use reachbc::sim::integrate::{
    Field, Method, StopReason, Trajectory, integrate, integrate_in, integrate_many,
    integrate_many_in,
};
use reachbc::sim::simulate::{Backend, CompiledField};
use std::path::Path;

fn agree(a: f64, b: f64) -> bool {
    (!a.is_finite() && !b.is_finite()) || a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

fn compare(spec: &FunctionSpec, points: usize, scale: f64, seed: u64) {
    let jit = Jit::compile(spec).unwrap();
    let interp = Interpreter::new(spec).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut a, mut b) = (vec![0.0; spec.outputs.len()], vec![0.0; spec.outputs.len()]);
    for _ in 0..points {
        let x: Vec<f64> = (0..spec.x.len())
            .map(|_| rng.random_range(-scale..scale))
            .collect();
        let p: Vec<f64> = (0..spec.p.len())
            .map(|_| rng.random_range(-scale..scale))
            .collect();
        jit.eval(&x, &p, &mut a);
        interp.eval(&x, &p, &mut b);
        for k in 0..a.len() {
            assert!(
                agree(a[k], b[k]),
                "output {k} `{}` at {x:?}, {p:?}: jit {} vs interpreter {}",
                spec.outputs[k],
                a[k],
                b[k]
            );
        }
    }
}

/// The batch function (SIMD lanes) against the point function, bit for bit,
/// on `points` random points (an odd count, so the scalar tail runs too)
/// mixed with arguments that take the C-library paths: large, infinite,
/// NaN and signed zeros.
fn compare_batch(spec: &FunctionSpec, points: usize, scale: f64, seed: u64) {
    let jit = Jit::compile(spec).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = points | 1;
    let special = [1e5, -7e4, 709.5, -750.0, f64::INFINITY, f64::NAN, 0.0, -0.0];
    let p: Vec<f64> = (0..spec.p.len())
        .map(|_| rng.random_range(-scale..scale))
        .collect();
    let rows: Vec<Vec<f64>> = (0..n)
        .map(|j| {
            (0..spec.x.len())
                .map(|_| {
                    if j % 17 == 5 {
                        special[rng.random_range(0..special.len())]
                    } else {
                        rng.random_range(-scale..scale)
                    }
                })
                .collect()
        })
        .collect();
    let xs: Vec<f64> = (0..spec.x.len())
        .flat_map(|i| rows.iter().map(move |r| r[i]))
        .collect();
    let mut batch = vec![0.0; n * spec.outputs.len()];
    jit.eval_batch(n, &xs, &p, &mut batch);
    let mut point = vec![0.0; spec.outputs.len()];
    for (j, x) in rows.iter().enumerate() {
        jit.eval(x, &p, &mut point);
        for (k, want) in point.iter().enumerate() {
            let got = batch[k * n + j];
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "output {k} `{}` at {x:?}, {p:?}: batch {got:e} vs point {want:e}",
                spec.outputs[k]
            );
        }
    }
}

#[test]
fn jit_matches_interpreter_on_every_bundled_model() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for spec_path in common::bundled_specs() {
        let (spec, _) = reachbc::load_spec(&root.join(&spec_path)).ok().unwrap();
        for problem in &spec.problems {
            let model = BarrierModel::build(&spec, problem);
            let p: Vec<String> = model
                .symbolic_inputs
                .iter()
                .map(|s| s.name.clone())
                .collect();
            for (what, outputs) in [
                ("field", &model.field),
                ("basis", &model.basis),
                ("lie basis", &model.lie_basis),
            ] {
                let fs = FunctionSpec {
                    outputs: outputs.clone(),
                    x: spec.states.clone(),
                    p: p.clone(),
                };
                eprintln!("{}/{}: {what}", spec.name, problem.name);
                compare(&fs, 2000, 12.0, 7);
                compare_batch(&fs, 301, 12.0, 8);
            }
        }
    }
}

proptest! {
    #![proptest_config(common::proptest_config(200))]
    #[test]
    fn jit_matches_interpreter_on_random_expressions(e in expr_strategy(), f in expr_strategy()) {
        let fs = FunctionSpec { outputs: vec![e, f], x: vec!["x".into()], p: vec!["y".into()] };
        compare(&fs, 50, 3.0, 11);
        compare_batch(&fs, 21, 3.0, 12);
    }
}

#[test]
fn unknown_variables_and_coefficients_are_compile_errors() {
    let fs = FunctionSpec {
        outputs: vec![reachbc::symbolic::expr::var("z")],
        x: vec!["x".into()],
        p: vec![],
    };
    assert!(Jit::compile(&fs).is_err() && Interpreter::new(&fs).is_err());
    let fs = FunctionSpec {
        outputs: vec![reachbc::symbolic::expr::coef(0)],
        x: vec!["x".into()],
        p: vec![],
    };
    assert!(Jit::compile(&fs).unwrap_err().0.contains("coefficient"));
}

#[test]
fn dropping_a_function_frees_its_code_and_leaves_the_others_running() {
    use reachbc::symbolic::expr as sx;
    // Functions `k x + y`, compiled in turn; every other one is dropped at
    // once (its code freed) while the rest stay alive and are called last.
    let spec = |k: i64| FunctionSpec {
        outputs: vec![sx::add([sx::mul([sx::int(k), sx::var("x")]), sx::var("y")])],
        x: vec!["x".into()],
        p: vec!["y".into()],
    };
    let mut kept = Vec::new();
    for k in 0..64 {
        let jit = Jit::compile(&spec(k)).unwrap();
        let mut out = [0.0];
        jit.eval(&[2.0], &[1.0], &mut out);
        assert_eq!(out[0], (2 * k + 1) as f64);
        if k % 2 == 0 {
            kept.push((k, jit));
        }
    }
    for (k, jit) in &kept {
        let mut out = [0.0];
        jit.eval(&[3.0], &[0.5], &mut out);
        assert_eq!(out[0], 3.0 * *k as f64 + 0.5);
    }
}

fn linear_field(spec_name: &str) -> (CompiledField, Matrix2<f64>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (spec, _) = reachbc::load_spec(&root.join(format!("spec/{spec_name}.yaml")))
        .ok()
        .unwrap();
    let compiled = CompiledField::new(&spec, &spec.problems[0], Backend::Jit).unwrap();
    let a = match spec_name {
        "linear_real" => Matrix2::new(-1.0, 0.0, 0.0, -2.0),
        _ => Matrix2::new(0.0, 1.0, -0.2, -0.2),
    };
    (compiled, a)
}

#[test]
fn dormand_prince_matches_the_matrix_exponential() {
    for name in ["linear_real", "linear_complex"] {
        let (compiled, a) = linear_field(name);
        let field = Field::new(compiled.function.as_ref(), vec![]);
        for x0 in [[1.0, 0.0], [0.3, -0.7], [-2.0, 1.5]] {
            let t = 10.0;
            let method = Method::DormandPrince {
                atol: 1e-10,
                rtol: 1e-10,
                max_step: 1.0,
                max_steps: 100_000,
            };
            let traj = integrate(&field, &x0, t, method).unwrap();
            assert_eq!(*traj.times.last().unwrap(), t);
            for k in 0..traj.len() {
                let exact = (a * traj.times[k]).exp() * Vector2::new(x0[0], x0[1]);
                let got = traj.state(k);
                let error = ((got[0] - exact[0]).powi(2) + (got[1] - exact[1]).powi(2)).sqrt();
                assert!(
                    error < 1e-8,
                    "{name} from {x0:?} at t = {}: error {error}",
                    traj.times[k]
                );
            }
        }
    }
}

#[test]
fn rk4_converges_at_fourth_order() {
    let (compiled, a) = linear_field("linear_complex");
    let field = Field::new(compiled.function.as_ref(), vec![]);
    let x0 = [1.0, -0.5];
    let exact = (a * 5.0).exp() * Vector2::new(x0[0], x0[1]);
    let error = |h: f64| {
        let traj = integrate(&field, &x0, 5.0, Method::Rk4 { step: h }).unwrap();
        let x = traj.last();
        ((x[0] - exact[0]).powi(2) + (x[1] - exact[1]).powi(2)).sqrt()
    };
    let (e1, e2) = (error(0.1), error(0.05));
    assert!(e2 < 1e-8, "RK4 h = 0.05: error {e2}");
    let order = (e1 / e2).log2();
    assert!((3.5..4.5).contains(&order), "observed order {order}");
}

fn scalar_field(expr: &str) -> Jit {
    let e = reachbc::front::expr::parse_free(expr).unwrap();
    Jit::compile(&FunctionSpec {
        outputs: vec![e],
        x: vec!["x".into()],
        p: vec![],
    })
    .unwrap()
}

#[test]
fn blow_up_non_finite_and_step_cap_stop_with_clear_errors() {
    // dx = x^2 blows up at t = 1 from x = 1.
    let f = scalar_field("x^2");
    let field = Field::new(&f, vec![]);
    let e = integrate(&field, &[1.0], 2.0, Method::Rk4 { step: 1e-3 }).unwrap_err();
    assert!(
        matches!(e.reason, StopReason::BlowUp | StopReason::NonFinite),
        "{e}"
    );
    assert!(e.time > 0.9 && e.time < 1.1, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("trajectory from (1)") && msg.contains("t = "),
        "{msg}"
    );
    let e = integrate(&field, &[1.0], 2.0, Method::default_for(2.0)).unwrap_err();
    assert!(e.time < 1.0 + 1e-6, "{e}");

    // dx = log(x) is NaN for x < 0: non-finite at the start.
    let f = scalar_field("log(x)");
    let field = Field::new(&f, vec![]);
    let e = integrate(&field, &[-1.0], 1.0, Method::Rk4 { step: 0.1 }).unwrap_err();
    assert_eq!(e.reason, StopReason::NonFinite);

    // A tiny step budget is exhausted rather than looping.
    let f = scalar_field("-x");
    let field = Field::new(&f, vec![]);
    let method = Method::DormandPrince {
        atol: 1e-12,
        rtol: 1e-12,
        max_step: 1.0,
        max_steps: 5,
    };
    let e = integrate(&field, &[1.0], 100.0, method).unwrap_err();
    assert_eq!(e.reason, StopReason::StepCap);
}

/// `alone` and `together` (the trajectory from `x0`) agree bit for bit.
fn assert_same_bits(alone: &Trajectory, together: &Trajectory, x0: &[f64]) {
    assert_eq!(alone.times, together.times, "from {x0:?}");
    assert!(
        alone
            .states
            .iter()
            .zip(&together.states)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "trajectory from {x0:?} differs"
    );
}

#[test]
fn lockstep_rk4_equals_one_trajectory_at_a_time() {
    // The ensemble integrator (batch JIT, SIMD lanes) against `integrate`
    // per start, bit for bit, on the car under its baseline controller
    // (an odd number of starts, so the batch's scalar tail runs too).
    let spec = FunctionSpec {
        outputs: [
            "0.2*(1 - exp(-3.54*sqrt((x - 10)^2 + (y - 10)^2)))*cos(theta)",
            "0.2*(1 - exp(-3.54*sqrt((x - 10)^2 + (y - 10)^2)))*sin(theta)",
            "0.06*(atan2(10 - y, 10 - x) - theta)",
        ]
        .iter()
        .map(|e| reachbc::front::expr::parse_free(e).unwrap())
        .collect(),
        x: vec!["x".into(), "y".into(), "theta".into()],
        p: vec![],
    };
    let jit = Jit::compile(&spec).unwrap();
    let field = Field::new(&jit, vec![]);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let starts: Vec<Vec<f64>> = (0..7)
        .map(|_| (0..3).map(|_| rng.random_range(-3.0..3.0)).collect())
        .collect();
    let method = Method::Rk4 { step: 0.01 };
    let together = integrate_many(&field, &starts, 2.0, method).unwrap();
    for (x0, t) in starts.iter().zip(&together) {
        assert_same_bits(&integrate(&field, x0, 2.0, method).unwrap(), t, x0);
    }
    // One failing start: the same error as integrating it alone.
    let f = scalar_field("x^2");
    let field = Field::new(&f, vec![]);
    let starts = vec![vec![0.1], vec![1.0], vec![-0.5]];
    let e = integrate_many(&field, &starts, 2.0, method).unwrap_err();
    assert_eq!(e, integrate(&field, &[1.0], 2.0, method).unwrap_err());
}

#[test]
fn ensembles_split_across_threads_equal_one_trajectory_at_a_time() {
    // Past 16 starts an ensemble is split into chunks integrated on
    // several threads (a pool of 2 here whatever the machine): each
    // trajectory the same bit for bit, in the starts' order, with and
    // without a domain, and the first failure in that order reported.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let f = scalar_field("-x + 0.3*sin(3*x)");
    let field = Field::new(&f, vec![]);
    let starts: Vec<Vec<f64>> = (0..101).map(|i| vec![-5.0 + 0.1 * i as f64]).collect();
    let method = Method::Rk4 { step: 0.01 };
    let domain = [(-4.0, 4.0)];
    for domain in [None, Some(&domain[..])] {
        let together = pool
            .install(|| integrate_many_in(&field, &starts, 1.5, method, domain))
            .unwrap();
        assert_eq!(together.len(), starts.len());
        for (x0, t) in starts.iter().zip(&together) {
            let alone = integrate_in(&field, x0, 1.5, method, domain).unwrap();
            assert_same_bits(&alone, t, x0);
        }
    }
    // Failures in the first and the last chunk: the first one's error.
    let f = scalar_field("x^2");
    let field = Field::new(&f, vec![]);
    let mut starts: Vec<Vec<f64>> = (0..64).map(|_| vec![0.01]).collect();
    starts[3] = vec![2.0];
    starts[60] = vec![1.0];
    let e = pool
        .install(|| integrate_many(&field, &starts, 2.0, method))
        .unwrap_err();
    assert_eq!(e, integrate(&field, &[2.0], 2.0, method).unwrap_err());
}

#[test]
fn inline_sine_and_cosine_match_the_c_library() {
    // The JIT's own sin/cos (range reduction + minimax kernels below 2^16,
    // the C library above) against libm, on wide ranges, near multiples of
    // pi/2 (where the reduction cancels), at the fast path's limit, and on
    // special values.
    let spec = FunctionSpec {
        outputs: vec![
            reachbc::front::expr::parse_free("sin(x)").unwrap(),
            reachbc::front::expr::parse_free("cos(x)").unwrap(),
        ],
        x: vec!["x".into()],
        p: vec![],
    };
    let jit = Jit::compile(&spec).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut points: Vec<f64> = (0..20_000)
        .map(|_| rng.random_range(-70_000.0..70_000.0))
        .collect();
    points.extend((0..20_000).map(|_| rng.random_range(-4.0..4.0)));
    for k in -2000..2000 {
        let m = k as f64 * std::f64::consts::FRAC_PI_2;
        points.extend([m, m.next_up(), m.next_down(), m + 1e-9, m - 1e-12]);
    }
    points.extend([
        0.0, -0.0, 1e-300, -1e-300, 65535.9, 65536.0, -65536.0, 1e10, -1e300,
    ]);
    points.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    let mut out = [0.0; 2];
    let mut worst: f64 = 0.0;
    let n = points.len();
    let mut batch = vec![0.0; 2 * n];
    jit.eval_batch(n, &points, &[], &mut batch);
    for (j, &x) in points.iter().enumerate() {
        jit.eval(&[x], &[], &mut out);
        for (got, b) in [(out[0], batch[j]), (out[1], batch[n + j])] {
            assert!(
                got.to_bits() == b.to_bits() || (got.is_nan() && b.is_nan()),
                "x = {x:e}: point {got:e} vs batch {b:e}"
            );
        }
        for (got, want) in [(out[0], x.sin()), (out[1], x.cos())] {
            if !want.is_finite() {
                assert!(!got.is_finite(), "x = {x:e}: {got} vs {want}");
                continue;
            }
            let err = (got - want).abs() / want.abs().max(1e-300);
            // A few ulps relative; at a root (x = k pi/2 rounded), where the
            // value is itself a reduction residue of size ~|x| 2^-53 * 2^-53,
            // a few ulps of that residue.
            let tolerance = if want.abs() >= 1e-6 {
                4.0 * f64::EPSILON
            } else {
                1e-9
            };
            worst = worst.max(if want.abs() >= 1e-6 { err } else { 0.0 });
            assert!(
                err <= tolerance,
                "x = {x:e}: jit {got:e} vs libm {want:e} (relative {err:e})"
            );
        }
    }
    println!("worst relative error away from roots: {worst:e}");
    assert!(worst <= 4.0 * f64::EPSILON);
}

#[test]
fn inline_exponential_matches_the_c_library() {
    // The JIT's own exp (fdlibm's, below 708 in magnitude; the C library
    // beyond) against libm, point and batch functions.
    let spec = FunctionSpec {
        outputs: vec![reachbc::front::expr::parse_free("exp(x)").unwrap()],
        x: vec!["x".into()],
        p: vec![],
    };
    let jit = Jit::compile(&spec).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut points: Vec<f64> = (0..20_000)
        .map(|_| rng.random_range(-720.0..720.0))
        .collect();
    points.extend((0..20_000).map(|_| rng.random_range(-2.0..2.0)));
    for k in -1000..1000 {
        let m = k as f64 * std::f64::consts::LN_2;
        points.extend([
            m,
            m.next_up(),
            m.next_down(),
            m + 0.5 * std::f64::consts::LN_2,
        ]);
    }
    points.extend([
        0.0, -0.0, 1e-300, -1e-300, 707.9, 708.0, -708.0, 709.7, 709.8, -745.0, -746.0,
    ]);
    points.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    let mut batch = vec![0.0; points.len()];
    jit.eval_batch(points.len(), &points, &[], &mut batch);
    let mut out = [0.0];
    for (&x, &b) in points.iter().zip(&batch) {
        jit.eval(&[x], &[], &mut out);
        let (got, want) = (out[0], x.exp());
        assert!(
            got.to_bits() == b.to_bits() || (got.is_nan() && b.is_nan()),
            "x = {x:e}: point {got:e} vs batch {b:e}"
        );
        if want.is_nan() || want.is_infinite() || want == 0.0 {
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "x = {x:e}: jit {got:e} vs libm {want:e}"
            );
            continue;
        }
        let err = (got - want).abs() / want.abs();
        assert!(
            err <= 2.0 * f64::EPSILON,
            "x = {x:e}: jit {got:e} vs libm {want:e} (relative {err:e})"
        );
    }
}
