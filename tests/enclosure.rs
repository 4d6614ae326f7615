//! Validated enclosures: every simulated trajectory lies in the tube box of
//! its time and in the end boxes; a known solution is enclosed tightly; a
//! contracting flow stays contracting; a diverging flow is an error, never
//! a box; order-3 steps enclose a field with large coefficients that order
//! 2 cannot; the planner's region checks refuse a region the flow leaves.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reachbc::exec::interval::Interval;
use reachbc::sim::enclosure::{Enclosure, EnclosureOptions, Flow};
use reachbc::sim::integrate::{Field, Method, integrate};
use reachbc::sim::region::{Bloat, WorkingRegion};
use reachbc::sim::simulate::{Backend, CompiledField};

fn system(dynamics: &str, states: &[&str]) -> reachbc::ir::Spec {
    let text = format!(
        "system:\n  name: s\n  states: [{}]\n  dynamics:\n{dynamics}sets:\n  domain: {{box: {{{}}}}}\n  start: {{box: {{{}}}}}\ntemplates:\n  t: {{states: [{}], degree: 2}}\nproblems:\n  p: {{domain: domain, initial: start, template: t, horizon: 1}}\n",
        states.join(", "),
        states
            .iter()
            .map(|s| format!("{s}: [-100, 100]"))
            .collect::<Vec<_>>()
            .join(", "),
        states
            .iter()
            .map(|s| format!("{s}: [-1, 1]"))
            .collect::<Vec<_>>()
            .join(", "),
        states.join(", "),
    );
    reachbc::front::parse_spec(&text, "s.yaml").unwrap()
}

fn flow(spec: &reachbc::ir::Spec) -> Flow {
    let model = reachbc::model::BarrierModel::build(spec, &spec.problems[0]);
    Flow::new(&model.field, &model.states, &[]).unwrap()
}

fn boxed(b: &[(f64, f64)]) -> Vec<Interval> {
    b.iter().map(|&(l, h)| Interval::new(l, h)).collect()
}

/// Simulates random starts (and the box's vertices) and checks that each
/// state lies in the tube box of every step whose time span holds it, and
/// the final state in the last end box.
fn assert_encloses(spec: &reachbc::ir::Spec, x0: &[(f64, f64)], e: &Enclosure, horizon: f64) {
    assert_encloses_with(spec, x0, e, horizon, 400, 40, 1e-9);
}

/// [`assert_encloses`] with `steps` RK4 steps over the horizon, `random`
/// random starts besides the vertices, and `tolerance` for RK4's own error.
fn assert_encloses_with(
    spec: &reachbc::ir::Spec,
    x0: &[(f64, f64)],
    e: &Enclosure,
    horizon: f64,
    steps: usize,
    random: usize,
    tolerance: f64,
) {
    let compiled = CompiledField::new(spec, &spec.problems[0], Backend::Interpreter).unwrap();
    let f = Field::new(compiled.function.as_ref(), vec![]);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = x0.len();
    let mut starts: Vec<Vec<f64>> = (0..1u32 << n)
        .map(|m| {
            (0..n)
                .map(|i| if m >> i & 1 == 1 { x0[i].1 } else { x0[i].0 })
                .collect()
        })
        .collect();
    for _ in 0..random {
        starts.push(x0.iter().map(|&(l, h)| rng.random_range(l..=h)).collect());
    }
    let dt = horizon / steps as f64;
    for s in &starts {
        let traj = integrate(&f, s, horizon, Method::Rk4 { step: dt }).unwrap();
        for k in 0..traj.len() {
            let t = traj.times[k];
            let x = traj.state(k);
            // The steps are in time order: those whose span holds t.
            let first = e.steps.partition_point(|st| st.to < t);
            for step in e.steps[first..].iter().take_while(|st| st.from <= t) {
                for (i, v) in x.iter().enumerate() {
                    let b = step.tube[i];
                    // RK4 itself errs by far less than the tolerance.
                    assert!(
                        b.lo - tolerance <= *v && *v <= b.hi + tolerance,
                        "x{i} = {v} outside the tube {b:?} at t = {t}"
                    );
                }
            }
        }
        let last = traj.last();
        let end = &e.steps.last().unwrap().end;
        for (i, v) in last.iter().enumerate() {
            assert!(end[i].lo - tolerance <= *v && *v <= end[i].hi + tolerance);
        }
    }
    assert!(e.covered >= horizon);
    let mut t = 0.0;
    for s in &e.steps {
        assert!(s.length > 0.0);
        t += s.length;
    }
    assert!(t >= horizon);
}

#[test]
fn a_decaying_linear_flow_is_enclosed_tightly_and_stays_contracting() {
    let spec = system("    x: -x\n    y: -2*y\n", &["x", "y"]);
    let f = flow(&spec);
    let x0 = [(1.0, 2.0), (-1.0, 1.0)];
    let e = f
        .enclose(&boxed(&x0), &[], 1.0, &EnclosureOptions::default())
        .unwrap();
    assert_encloses(&spec, &x0, &e, 1.0);
    // The exact end set is [e^-1, 2 e^-1] x [-e^-2, e^-2].
    let end = &e.steps.last().unwrap().end;
    let (a, b) = ((-1f64).exp(), (-2f64).exp());
    assert!(end[0].lo <= a && 2.0 * a <= end[0].hi);
    assert!(end[1].lo <= -b && b <= end[1].hi);
    assert!(
        (end[0].lo - a).abs() < 1e-3 && (end[0].hi - 2.0 * a).abs() < 1e-3,
        "{:?}",
        end[0]
    );
    assert!(end[1].width() < 2.0 * b + 2e-3, "{:?}", end[1]);
}

#[test]
fn a_rotating_flow_is_enclosed_without_wrapping() {
    // A focus turning about 1.6 times over [0, 10]: boxes alone wrap (each
    // rotated box is boxed again), so they grow without bound; the
    // zonotope follows the rotation. The exact end set is the start
    // box rotated and shrunk by e^-1 (its box has width at most
    // 0.2·√2·e^-1 ≈ 0.104 in each state); boxes alone end 1650 wide.
    let widest_with = |dynamics: &str, x0: &[(f64, f64)], zonotope: bool| -> f64 {
        let spec = system(dynamics, &["x", "y"]);
        let options = EnclosureOptions {
            steps: 1024,
            zonotope,
            ..Default::default()
        };
        let e = flow(&spec)
            .enclose(&boxed(x0), &[], 10.0, &options)
            .unwrap();
        assert_encloses(&spec, x0, &e, 10.0);
        let end = &e.steps.last().unwrap().end;
        end.iter().map(|v| v.width()).fold(0.0, f64::max)
    };
    let widest = |dynamics: &str, x0: &[(f64, f64)]| widest_with(dynamics, x0, true);
    let focus = "    x: -0.1*x - y\n    y: x - 0.1*y\n";
    let w = widest(focus, &[(0.9, 1.1), (-0.1, 0.1)]);
    assert!(w < 0.13, "wrapped: {w}");
    let boxes = widest_with(focus, &[(0.9, 1.1), (-0.1, 0.1)], false);
    assert!(boxes > 100.0, "boxes alone: {boxes}");
    // A nonlinear rotating field (a damped pendulum), over several turns.
    let w = widest(
        "    x: y\n    y: -sin(x) - 0.2*y\n",
        &[(0.45, 0.55), (-0.05, 0.05)],
    );
    assert!(w < 0.15, "wrapped: {w}");
}

#[test]
fn the_car_under_held_inputs_is_enclosed() {
    let spec = system(
        "    x: 3*cos(theta)\n    y: 3*sin(theta)\n    theta: 2/5\n",
        &["x", "y", "theta"],
    );
    let f = flow(&spec);
    let x0 = [(-0.1, 0.1), (-0.1, 0.1), (0.7, 0.75)];
    let e = f
        .enclose(&boxed(&x0), &[], 2.0, &EnclosureOptions::default())
        .unwrap();
    assert_encloses(&spec, &x0, &e, 2.0);
    // theta(t) = theta0 + 0.4 t exactly, so its end interval is tight.
    let end = &e.steps.last().unwrap().end;
    assert!(
        (end[2].lo - 1.5).abs() < 1e-9 && (end[2].hi - 1.55).abs() < 1e-9,
        "{:?}",
        end[2]
    );
}

#[test]
fn fields_that_are_not_twice_differentiable_use_the_first_order_form() {
    let spec = system("    x: 1 - abs(x)\n    y: x\n", &["x", "y"]);
    let f = flow(&spec);
    let x0 = [(-0.5, 0.5), (0.0, 0.1)];
    let e = f
        .enclose(&boxed(&x0), &[], 1.5, &EnclosureOptions::default())
        .unwrap();
    assert_encloses(&spec, &x0, &e, 1.5);
}

#[test]
fn a_flow_that_blows_up_is_an_error() {
    // x' = x^2 from x0 = 2 reaches infinity at t = 1/2.
    let spec = system("    x: x^2\n", &["x"]);
    let f = flow(&spec);
    let r = f.enclose(
        &boxed(&[(1.0, 2.0)]),
        &[],
        2.0,
        &EnclosureOptions::default(),
    );
    assert!(r.is_err(), "{r:?}");
}

#[test]
fn region_checks_follow_the_rows_and_widening_contains_the_enclosure() {
    let spec = system("    x: 1\n    y: 1\n", &["x", "y"]);
    let f = flow(&spec);
    let x0 = [(-0.1, 0.1), (-0.1, 0.1)];
    let e = f
        .enclose(&boxed(&x0), &[], 1.0, &EnclosureOptions::default())
        .unwrap();
    // The octagon of the simulated diagonal motion, bloated a little: the
    // row x - y is constant along the flow, which the boxes alone would
    // overestimate by the length of a step.
    let pts: Vec<Vec<f64>> = [(-0.1, -0.1), (0.1, -0.1), (-0.1, 0.1), (0.1, 0.1)]
        .iter()
        .flat_map(|&(a, b)| [vec![a, b], vec![a + 1.0, b + 1.0]])
        .collect();
    let refs: Vec<&[f64]> = pts.iter().map(|p| p.as_slice()).collect();
    let region = WorkingRegion::enclosing(2, reachbc::sim::region::RegionKind::Octagon, refs)
        .bloated(Bloat::Absolute(1e-6));
    assert_eq!(e.leaves(&region), None);
    // Shrink the far x bound: the flow crosses it near the end.
    let mut short = region.clone();
    let row = short
        .rows
        .iter()
        .position(|r| r.terms == [(0, 1.0)])
        .unwrap();
    short.rows[row].hi = 0.9;
    let (step, which) = e.leaves(&short).unwrap();
    assert_eq!(which, row);
    assert!(e.steps[step].to > 0.79);
    let wide = e.widened(&short);
    assert_eq!(e.leaves(&wide), None);
    assert!(wide.rows[row].hi >= 1.1 && wide.rows[row].hi < 1.1 + 1e-6);
}

#[test]
fn order_three_steps_enclose_a_field_with_large_coefficients() {
    // FOSSIL's hi_ord_4 (coefficients up to 4180, an eigenvalue near
    // -3979, the others near -1): at order 2
    // the remainder h²/2 (Df·f)(tube), as wide as |Df|² |tube|, outgrows
    // the contraction and the enclosure diverges; at order 3 that term is
    // in the step's map and only h³/6 · x⁽³⁾(tube) is a box.
    let dynamics = "    a: b\n    b: c\n    c: d\n    d: -3980*d - 4180*c - 2400*b - 576*a\n";
    let spec = system(dynamics, &["a", "b", "c", "d"]);
    let f = flow(&spec);
    let x0 = [(0.5, 1.5); 4];
    let with = |order: u32| EnclosureOptions {
        steps: 1024,
        order,
        ..Default::default()
    };
    // Order 2 diverges (an error past the width limit, or boxes thousands
    // wide: the zonotope carries the remainder's boxes with the flow, but
    // they are added faster than the slow modes shed them).
    if let Ok(e) = f.enclose(&boxed(&x0), &[], 2.0, &with(2)) {
        let end = &e.steps.last().unwrap().end;
        assert!(end.iter().any(|v| v.width() > 1000.0), "order 2: {end:?}");
    }
    let e = f.enclose(&boxed(&x0), &[], 2.0, &with(3)).unwrap();
    // RK4 needs |λ| dt well inside its stability region (λ ≈ -3979): at
    // dt = 4e-5 its error, summed over the decaying fast mode, is below
    // 1e-5 (the boxes are some 10 wide).
    assert_encloses_with(&spec, &x0, &e, 2.0, 50_000, 4, 1e-5);
    // Bounded, and within a few times the start box's width (2 to 4 wide;
    // the boxes alone were 12 to 50 wide, order 2 thousands).
    let end = &e.steps.last().unwrap().end;
    assert!(end.iter().all(|v| v.width() < 10.0), "end box {end:?}");
    // An order other than 2 or 3 is refused.
    assert!(f.enclose(&boxed(&x0), &[], 2.0, &with(4)).is_err());
}

#[test]
fn order_three_steps_enclose_nonlinear_and_transcendental_flows() {
    for (dynamics, states, x0, horizon) in [
        (
            "    x: y\n    y: -x + (1 - x^2)*y\n",
            &["x", "y"][..],
            vec![(1.0, 1.2), (0.0, 0.2)],
            2.0,
        ),
        (
            "    th: w\n    w: -9.81*sin(th) - 0.5*w\n",
            &["th", "w"][..],
            vec![(0.9, 1.1), (-0.1, 0.1)],
            4.0,
        ),
    ] {
        let spec = system(dynamics, states);
        let options = EnclosureOptions {
            steps: 1024,
            order: 3,
            ..Default::default()
        };
        let e = flow(&spec)
            .enclose(&boxed(&x0), &[], horizon, &options)
            .unwrap_or_else(|err| panic!("{dynamics}: {err}"));
        assert_encloses(&spec, &x0, &e, horizon);
    }
}

/// The spec of a damped oscillator from `x0` (a box), with the unsafe set
/// `unsafe_box` and the horizon `horizon`.
fn settling_spec(x0: &str, unsafe_box: &str, horizon: f64) -> reachbc::ir::Spec {
    let text = format!(
        "system:\n  name: s\n  states: [x, y]\n  dynamics:\n    x: y\n    y: -x - 0.6*y + 0.1*x^2*y\nsets:\n  domain: {{box: {{x: [-4, 4], y: [-4, 4]}}}}\n  start: {{box: {x0}}}\n  bad: {{box: {unsafe_box}}}\ntemplates:\n  t: {{degree: 2}}\nproblems:\n  p: {{domain: domain, initial: start, unsafe: bad, template: t, mode: closed, horizon: {horizon}}}\n"
    );
    reachbc::front::parse_spec(&text, "s.yaml").unwrap()
}

fn settle(
    spec: &reachbc::ir::Spec,
    horizon: f64,
) -> Result<reachbc::synth::settle::Settling, String> {
    let problem = &spec.problems[0];
    let model = reachbc::model::BarrierModel::build(spec, problem);
    let x0 = reachbc::model::instance::initial_box(spec, problem).unwrap();
    let paths = reachbc::synth::settle::InputPaths::Constant;
    reachbc::synth::settle::settle(spec, problem, &model, &x0, horizon, paths, None)
}

/// RK4 from the vertices of `x0` and random points in it: each state at
/// `horizon` lies in `end`, and each state on the way in some tube box.
fn assert_settles_into(
    spec: &reachbc::ir::Spec,
    x0: &[(f64, f64)],
    s: &reachbc::synth::settle::Settling,
    horizon: f64,
) {
    let compiled = CompiledField::new(spec, &spec.problems[0], Backend::Interpreter).unwrap();
    let f = Field::new(compiled.function.as_ref(), vec![]);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut starts: Vec<Vec<f64>> = (0..4u32)
        .map(|m| {
            (0..2)
                .map(|i| if m >> i & 1 == 1 { x0[i].1 } else { x0[i].0 })
                .collect()
        })
        .collect();
    for _ in 0..30 {
        starts.push(x0.iter().map(|&(l, h)| rng.random_range(l..=h)).collect());
    }
    let end: Vec<(f64, f64)> = s
        .end
        .iter()
        .map(|(l, h)| {
            (
                reachbc::symbolic::rational::to_f64(l),
                reachbc::symbolic::rational::to_f64(h),
            )
        })
        .collect();
    let tol = 1e-9;
    for start in &starts {
        let traj = integrate(
            &f,
            start,
            horizon,
            Method::Rk4 {
                step: horizon / 4000.0,
            },
        )
        .unwrap();
        for k in (0..traj.len()).step_by(37) {
            let x = traj.state(k);
            assert!(
                s.tube.iter().any(|b| b
                    .iter()
                    .zip(x)
                    .all(|(v, xi)| v.lo - tol <= *xi && *xi <= v.hi + tol)),
                "the state {x:?} at t = {} is in no tube box",
                traj.times[k]
            );
        }
        for (i, v) in traj.last().iter().enumerate() {
            assert!(
                end[i].0 - tol <= *v && *v <= end[i].1 + tol,
                "x{i} = {v} at t = {horizon} outside the end box {:?}",
                end[i]
            );
        }
    }
}

#[test]
fn a_settling_enclosure_holds_every_state_at_its_time_and_misses_the_unsafe_set() {
    // The trajectories spiral in from x = 2 and dip to y = -1.66: the
    // unsafe set below y = -1.68 is missed.
    let spec = settling_spec(
        "{x: [2.0, 2.2], y: [-0.1, 0.1]}",
        "{x: [-4, 4], y: [-4, -1.68]}",
        6.0,
    );
    let s = settle(&spec, 6.0).unwrap();
    // The steps sum to the horizon itself.
    assert_eq!(s.time, 6.0);
    assert_settles_into(&spec, &[(2.0, 2.2), (-0.1, 0.1)], &s, 6.0);
    // The states at t = 6 lie in a box much smaller than X0's distance
    // from the rest point.
    for (l, h) in &s.end {
        assert!(reachbc::symbolic::rational::to_f64(&(h - l)) < 0.2);
    }
    // No tube box meets the unsafe set.
    assert!(s.tube.iter().all(|b| b[1].lo > -1.68));
}

#[test]
fn a_settling_enclosure_that_may_meet_the_unsafe_set_is_refused() {
    // The unsafe set below y = -1.5 lies on the trajectories' way.
    let spec = settling_spec(
        "{x: [2.0, 2.2], y: [-0.1, 0.1]}",
        "{x: [-4, 4], y: [-4, -1.5]}",
        6.0,
    );
    let why = settle(&spec, 6.0).unwrap_err();
    assert!(why.contains("may meet the unsafe set"), "{why}");
}

#[test]
fn a_wide_initial_box_is_split_until_each_piece_misses_the_unsafe_set() {
    // From a wide box the one enclosure meets the unsafe set, 0.03 below
    // the lowest state of RK4 from X0 (y = -1.881): its tube widens. Pieces
    // of it do not, and their end boxes hold every state. (At 0.07 below,
    // the zonotope's quadratic terms keep the one enclosure clear.)
    let spec = settling_spec(
        "{x: [1.6, 2.4], y: [-0.4, 0.4]}",
        "{x: [-4, 4], y: [-4, -1.91]}",
        6.0,
    );
    let s = settle(&spec, 6.0).unwrap();
    assert!(s.pieces > 1, "{} piece(s)", s.pieces);
    assert_settles_into(&spec, &[(1.6, 2.4), (-0.4, 0.4)], &s, 6.0);
}

#[test]
fn a_damped_rotation_with_a_fast_mode_stays_tight_over_a_long_horizon() {
    // The spread from X0 shrinks (at t = 8 it is 0.04 in x and y, RK4 from
    // the vertices), while the linearised flow's axes grow ill-conditioned
    // (the z mode contracts four times faster than the rotation): kept as
    // the axes of a parallelepiped (the zonotope's predecessor), they
    // amplified the remainder into its coefficient box at every step, and
    // the end box was 4.4 wide.
    let spec = system(
        "    x: y\n    y: -x - 0.5*y + 0.3*z\n    z: -z + 0.2*x*y\n",
        &["x", "y", "z"],
    );
    let x0 = [(2.0, 2.2), (-0.1, 0.1), (0.9, 1.0)];
    let options = EnclosureOptions {
        steps: 1024,
        ..EnclosureOptions::default()
    };
    let e = flow(&spec)
        .enclose(&boxed(&x0), &[], 8.0, &options)
        .unwrap();
    assert_encloses_with(&spec, &x0, &e, 8.0, 4000, 20, 1e-9);
    let end = &e.steps.last().unwrap().end;
    for (i, v) in end.iter().enumerate() {
        assert!(v.width() < 0.15, "x{i}: {v:?} at t = 8");
    }
}

/// ARCH-COMP's Laub-Loomis model and the centre of its initial boxes.
fn laub_loomis() -> (reachbc::ir::Spec, [f64; 7]) {
    let spec = system(
        "    x1: 1.4*x3 - 0.9*x1\n    x2: 2.5*x5 - 1.5*x2\n    x3: 0.6*x7 - 0.8*x2*x3\n    x4: 2 - 1.3*x3*x4\n    x5: 0.7*x1 - x4*x5\n    x6: 0.3*x1 - 3.1*x6\n    x7: 1.8*x6 - 1.5*x2*x7\n",
        &["x1", "x2", "x3", "x4", "x5", "x6", "x7"],
    );
    (spec, [1.2, 1.05, 1.5, 2.4, 1.0, 0.1, 0.45])
}

#[test]
fn a_stable_seven_state_system_stays_enclosed_while_its_trajectories_converge() {
    // ARCH-COMP's Laub-Loomis model from its W = 0.01 box: the spread from
    // X0 grows to 0.058 by t = 4 and shrinks to 0.0025 by t = 20 (RK4 from
    // the vertices). A parallelepiped whose error box was re-wrapped at
    // every step (Lohner's QR method) grew to 1.1 by t = 12 and lost its a
    // priori enclosure by t = 14 at every step count tried.
    let (spec, centre) = laub_loomis();
    let x0: Vec<(f64, f64)> = centre.iter().map(|c| (c - 0.01, c + 0.01)).collect();
    let options = EnclosureOptions {
        steps: 1024,
        order: 3,
        ..EnclosureOptions::default()
    };
    let e = flow(&spec)
        .enclose(&boxed(&x0), &[], 20.0, &options)
        .unwrap();
    assert_encloses_with(&spec, &x0, &e, 20.0, 4000, 20, 1e-7);
    let widest = |t: f64| -> f64 {
        let step = e.steps.iter().find(|s| s.to >= t).unwrap();
        step.end.iter().map(|v| v.width()).fold(0.0, f64::max)
    };
    assert!(widest(4.0) < 0.1, "{} at t = 4", widest(4.0));
    assert!(widest(20.0) < 0.02, "{} at t = 20", widest(20.0));
    // ARCH-COMP's bound: x4 < 4.5 on [0, 20].
    assert!(e.steps.iter().all(|s| s.tube[3].hi < 4.5));
}

#[test]
fn the_flows_curvature_of_a_wide_box_is_kept_not_boxed() {
    // Laub-Loomis from ARCH-COMP's W = 0.05 and W = 0.1 boxes. Moving the
    // zonotope by the mean-value form over the whole set boxes a spread of
    // the Jacobian, of first order in the width, times the generators at
    // every step: that error grows as W², and the enclosure lost its a
    // priori tube by t = 11.3 (W = 0.05) and t = 4.6 (W = 0.1). With the
    // quadratic terms of the flow's image kept (only third-order terms are
    // boxed) both last to t = 20. The true spread at t = 20 is 0.013 and
    // 0.026 (RK4 from the vertices).
    let (spec, centre) = laub_loomis();
    let options = EnclosureOptions {
        steps: 1024,
        order: 3,
        ..EnclosureOptions::default()
    };
    for (w, at_20) in [(0.05, 0.1), (0.1, 1.0)] {
        let x0: Vec<(f64, f64)> = centre.iter().map(|c| (c - w, c + w)).collect();
        let e = flow(&spec)
            .enclose(&boxed(&x0), &[], 20.0, &options)
            .unwrap_or_else(|err| panic!("W = {w}: {err}"));
        if w == 0.1 {
            assert_encloses_with(&spec, &x0, &e, 20.0, 4000, 20, 1e-7);
        }
        let end = &e.steps.last().unwrap().end;
        let widest = end.iter().map(|v| v.width()).fold(0.0, f64::max);
        assert!(widest < at_20, "W = {w}: {widest} wide at t = 20");
    }
}

/// Where one enclosure of the whole box fails (Van der Pol from ARCH-COMP's
/// X0: no a priori step by `t = 6.72` of 7), enclosures of its pieces do
/// not: the pieces tile X0, and each piece's enclosure holds every RK4
/// trajectory from it and keeps `y` below ARCH-COMP's bound 2.75.
#[test]
fn a_box_that_one_enclosure_loses_is_enclosed_in_pieces() {
    use reachbc::sim::split::{SplitLimits, enclose_split};
    let spec = system("    x: y\n    y: (1 - x^2)*y - x\n", &["x", "y"]);
    let f = flow(&spec);
    let x0 = [(1.25, 1.55), (2.35, 2.45)];
    let options = [
        EnclosureOptions {
            steps: 1024,
            order: 2,
            ..Default::default()
        },
        EnclosureOptions {
            steps: 1024,
            order: 3,
            ..Default::default()
        },
    ];
    let split = |max_pieces: usize| {
        let limits = SplitLimits {
            max_pieces,
            deadline: None,
            from_centre: false,
        };
        let mut below = |s: &reachbc::sim::enclosure::TubeStep| s.tube[1].hi < 2.75;
        enclose_split(
            &f,
            &boxed(&x0),
            &[],
            7.0,
            &options,
            &options,
            &mut below,
            &limits,
        )
    };
    assert!(split(1).is_err(), "X0 whole was enclosed");
    let pieces = split(64).unwrap();
    assert!(pieces.len() > 1, "{} piece(s)", pieces.len());
    let mut area = 0.0;
    for e in &pieces {
        let start = &e.steps[0].start;
        for (v, (lo, hi)) in start.iter().zip(x0) {
            assert!(lo <= v.lo && v.hi <= hi, "{start:?} is not inside X0");
        }
        area += start.iter().map(|v| v.hi - v.lo).product::<f64>();
        let piece: Vec<(f64, f64)> = start.iter().map(|v| (v.lo, v.hi)).collect();
        assert_encloses_with(&spec, &piece, e, 7.0, 7000, 8, 1e-7);
        assert!(e.steps.iter().all(|s| s.tube[1].hi < 2.75));
    }
    // Bisections of X0: the pieces' areas sum to X0's.
    let whole = (1.55 - 1.25) * (2.45 - 2.35);
    assert!(
        (area - whole).abs() < 1e-9 * whole,
        "the pieces do not tile X0"
    );
}

/// Van der Pol's trajectories come back to a section near their limit
/// cycle: some proposed section's enclosure from the section itself shows
/// every trajectory meeting it again, RK4 trajectories from points of the
/// section cross its hyperplane again inside its segment within the
/// horizon, and the same enclosure does not show a return to a segment
/// shifted off the crossings. A spiral into a rest point is offered no
/// section.
#[test]
fn van_der_pol_comes_back_to_a_section_and_a_spiral_does_not() {
    use reachbc::sim::section::{Section, proposals};
    use reachbc::sim::split::{SplitLimits, enclose_split_accepting};
    let spec = system("    x: y\n    y: (1 - x^2)*y - x\n", &["x", "y"]);
    let f = flow(&spec);
    let compiled = CompiledField::new(&spec, &spec.problems[0], Backend::Jit).unwrap();
    let field = Field::new(&*compiled.function, vec![]);
    let x0 = [(1.25, 1.55), (2.35, 2.45)];
    let found = proposals(std::slice::from_ref(&field), &x0, 7.0);
    assert!(!found.is_empty());
    let options = [EnclosureOptions {
        steps: 1024,
        order: 3,
        ..Default::default()
    }];
    let limits = SplitLimits {
        max_pieces: 16,
        deadline: None,
        from_centre: false,
    };
    let back = |section: &Section, horizon: f64| {
        let mut meets = |e: &Enclosure| section.met_by(&e.steps).is_some();
        enclose_split_accepting(
            &f,
            &section.segment,
            &[],
            horizon,
            &options,
            &options,
            &mut |_| true,
            &mut meets,
            &limits,
        )
    };
    let (proposal, pieces) = found
        .iter()
        .find_map(|p| back(&p.section, p.horizon).ok().map(|e| (p, e)))
        .expect("no proposed section's return was enclosed");
    let s = &proposal.section;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20 {
        let start: Vec<f64> = s
            .segment
            .iter()
            .map(|v| v.lo + (v.hi - v.lo) * rng.random::<f64>())
            .collect();
        let steps = 20_000;
        let run = integrate(
            &field,
            &start,
            proposal.horizon,
            Method::Rk4 {
                step: proposal.horizon / steps as f64,
            },
        )
        .unwrap();
        let side = |x: &[f64]| s.direction * (x[s.axis] - s.value);
        let crossing =
            (1..run.len()).find(|&k| side(run.state(k - 1)) < 0.0 && side(run.state(k)) >= 0.0);
        let k = crossing.expect("a simulated trajectory did not come back");
        for (j, v) in s.segment.iter().enumerate() {
            if j != s.axis {
                let x = run.state(k)[j];
                assert!(v.lo - 1e-6 <= x && x <= v.hi + 1e-6, "{x} outside {v:?}");
            }
        }
    }
    // The same enclosures, asked for a return to a segment beside the
    // crossings, do not show it.
    let other = 1 - s.axis;
    let width = s.segment[other].hi - s.segment[other].lo;
    let mut beside = s.clone();
    beside.segment[other] = Interval::new(s.segment[other].hi, s.segment[other].hi + width);
    assert!(pieces.iter().all(|e| beside.met_by(&e.steps).is_none()));
    let spiral = system("    x: y\n    y: -x - 0.6*y + 0.1*x^2*y\n", &["x", "y"]);
    let compiled = CompiledField::new(&spiral, &spiral.problems[0], Backend::Jit).unwrap();
    let field = Field::new(&*compiled.function, vec![]);
    assert!(
        proposals(
            std::slice::from_ref(&field),
            &[(2.0, 2.2), (-0.1, 0.1)],
            6.0
        )
        .is_empty()
    );
}

/// A stable linear loop whose Jacobian has large off-diagonal entries (a
/// cart-pole under state feedback: eigenvalues -2.36 ± 2.61i and
/// -0.64 ± 0.62i, row sums of `|Df|` up to 41): the enclosure of one
/// state wraps its boxed errors at almost every step, and at the default
/// error order they grow faster than the flow contracts them; with four
/// times the error generators they are carried by the flow long enough
/// to shrink.
#[test]
fn more_error_generators_keep_a_stiffly_coupled_stable_loop_tight() {
    let spec = system(
        "    p: v\n    v: p + 2*v + 30*th + 8*w\n    th: w\n    w: -p - 2*v - 20.2*th - 8*w\n",
        &["p", "v", "th", "w"],
    );
    let f = flow(&spec);
    let x0 = boxed(&[(0.0, 0.0), (0.0, 0.0), (0.075, 0.075), (0.0, 0.0)]);
    let width = |error_order: usize| {
        let options = EnclosureOptions {
            steps: 1024,
            order: 3,
            error_order,
            ..EnclosureOptions::default()
        };
        f.enclose(&x0, &[], 10.0, &options)
            .map_or(f64::INFINITY, |e| {
                let last = e.steps.last().unwrap();
                last.end.iter().map(|v| v.hi - v.lo).fold(0.0, f64::max)
            })
    };
    let default = width(reachbc::sim::enclosure::ERROR_ORDER);
    let more = width(4 * reachbc::sim::enclosure::ERROR_ORDER);
    assert!(default > 1.0, "the default order kept it to {default}");
    assert!(more < 0.1, "four times the order left {more}");
}

/// A wide box with a flat state (a segment of a section, as a return
/// search starts from): the a priori tube of a short step is found, and
/// the enclosure holds the simulated trajectories. The candidate tube has
/// room for the step's motion; room for the box's own width (a tenth of it
/// each try) grew the wide state until the flat one's rates over it left
/// every candidate (the Brusselator's segment `x in [0.60, 1.05]` at `y =
/// 2.198` had no tube at a step of 4.5e-4).
#[test]
fn a_wide_box_with_a_flat_state_has_a_tube_for_a_short_step() {
    let spec = system(
        "    x: 1 - 3.5*x + x^2*y\n    y: 2.5*x - x^2*y\n",
        &["x", "y"],
    );
    let f = flow(&spec);
    let x0 = [
        (0.6012939115109307, 1.0476174076118654),
        (2.1977444799333306, 2.1977444799333306),
    ];
    let options = EnclosureOptions {
        steps: 1,
        halvings: 0,
        ..EnclosureOptions::default()
    };
    let h = 4.510498046875e-4;
    let e = f.enclose(&boxed(&x0), &[], h, &options).unwrap();
    assert_encloses(&spec, &x0, &e, h);
}

/// A point start with a flat state fed by a square (Robertson's chemical
/// kinetics from `(1, 0, 0)`: `z' = 1000 y^2` is 0 at the start and grows
/// with `y`): the a priori tube of every step is found and the enclosure
/// holds the simulated trajectories. Padding the whole candidate at every
/// try grew `y`, and `z`'s image (quadratic in `y`) outgrew its own room:
/// no tube at any step from `t = 0`.
#[test]
fn a_flat_state_fed_by_a_square_has_a_tube_from_a_point() {
    let spec = system(
        "    x: -0.4*x + 100*y*z\n    y: 0.4*x - 100*y*z - 1000*y^2\n    z: 1000*y^2\n",
        &["x", "y", "z"],
    );
    let f = flow(&spec);
    let x0 = [(1.0, 1.0), (0.0, 0.0), (0.0, 0.0)];
    let horizon = 0.0625;
    let e = f
        .enclose(&boxed(&x0), &[], horizon, &EnclosureOptions::default())
        .unwrap();
    assert_encloses(&spec, &x0, &e, horizon);
}

/// A failing box is halved along a side its spread comes from, not along
/// a side the flow contracts: a rotation in `(x, y)` beside a fast decay in
/// `z`, with a test that the tube's `x` and `y` sides stay narrow (a box
/// rotated by 45 degrees is wider by up to √2). Every side is as wide
/// relative to the box's own widths, so relative widths alone would halve
/// `z` (the last) first, in vain; the sensitivity halves `x` or `y`, and
/// two pieces pass.
#[test]
fn a_split_halves_the_side_the_spread_comes_from() {
    use reachbc::sim::split::{SplitLimits, enclose_split};
    let spec = system("    x: -y\n    y: x\n    z: -5*z\n", &["x", "y", "z"]);
    let f = flow(&spec);
    let x0 = [(0.8, 1.2), (-0.2, 0.2), (-1.0, 1.0)];
    let options = [EnclosureOptions {
        steps: 1024,
        ..Default::default()
    }];
    let limits = SplitLimits {
        max_pieces: 64,
        deadline: None,
        from_centre: false,
    };
    let mut narrow = |s: &reachbc::sim::enclosure::TubeStep| {
        s.tube[0].width() < 0.48 && s.tube[1].width() < 0.48
    };
    let pieces = enclose_split(
        &f,
        &boxed(&x0),
        &[],
        1.0,
        &options,
        &options,
        &mut narrow,
        &limits,
    )
    .unwrap();
    assert_eq!(pieces.len(), 2, "{} pieces", pieces.len());
    for e in &pieces {
        let start = &e.steps[0].start;
        assert_eq!((start[2].lo, start[2].hi), (-1.0, 1.0), "z was halved");
        assert_encloses(
            &spec,
            &[
                (start[0].lo, start[0].hi),
                (start[1].lo, start[1].hi),
                (-1.0, 1.0),
            ],
            e,
            1.0,
        );
    }
}

/// A failing box is halved along a side the linear map varies along,
/// though its first-order spread is small: a PID loop on a mass `m` known
/// only by range, the mass riding along as a state of rate 0. The loop is
/// linear in the states, so the zonotope carries their spread exactly;
/// the mass multiplies them, and its width is what the enclosure loses.
/// By the first-order spread alone the states' sides were halved first,
/// and the tube kept clear of `z <= -0.8` with 16 pieces; with the
/// second-order part (the linearised flow from the faces' centres), the
/// mass is halved and four pieces do.
#[test]
fn a_split_halves_a_side_the_linear_map_varies_along() {
    use reachbc::sim::split::{SplitLimits, enclose_split};
    let spec = system(
        "    z: w\n    w: (-2*z - 3*w - e)/m\n    e: z\n    m: 0\n",
        &["z", "w", "e", "m"],
    );
    let f = flow(&spec);
    let x0 = [(0.9, 1.1), (-0.1, 0.1), (-0.1, 0.1), (0.8, 1.2)];
    // The settling enclosure's settings for pieces.
    let error_order = reachbc::sim::enclosure::ERROR_ORDER;
    let options = [
        EnclosureOptions {
            steps: 1024,
            order: 2,
            error_order,
            ..Default::default()
        },
        EnclosureOptions {
            steps: 1024,
            order: 3,
            error_order: 4 * error_order,
            ..Default::default()
        },
    ];
    let limits = SplitLimits {
        max_pieces: 64,
        deadline: None,
        from_centre: false,
    };
    let mut clear = |s: &reachbc::sim::enclosure::TubeStep| s.tube[0].lo > -0.8;
    let pieces = enclose_split(
        &f,
        &boxed(&x0),
        &[],
        15.0,
        &options,
        &options,
        &mut clear,
        &limits,
    )
    .unwrap();
    assert!(pieces.len() <= 4, "{} pieces", pieces.len());
    assert!(
        pieces.iter().all(|e| e.steps[0].start[3].width() < 0.4),
        "the mass was not halved"
    );
    for e in &pieces {
        let start: Vec<(f64, f64)> = e.steps[0].start.iter().map(|v| (v.lo, v.hi)).collect();
        assert_encloses(&spec, &start, e, 15.0);
    }
}

/// A field smooth but for `abs`: over a step whose tube gives `abs`'s
/// argument one sign the field equals a smooth one (`|y| y` is `y²` or
/// `-y²` there), which takes the step at order 2 or 3 with the zonotope;
/// a step across the kink is first order, and the zonotope starts again
/// after it. The quadratically damped oscillator crosses `y = 0` about
/// three times over `[0, 10]`: enclosed, every simulated state inside,
/// the end box tight (0.08 by 0.10 from a box of 0.1 by 0.1; first order
/// throughout, no a priori enclosure was found from `t = 3.26` on).
#[test]
fn a_field_with_abs_is_enclosed_at_higher_order_between_its_kinks() {
    let spec = system("    x: y\n    y: -x - 0.5*abs(y)*y\n", &["x", "y"]);
    let f = flow(&spec);
    let x0 = [(0.95, 1.05), (-0.05, 0.05)];
    let options = EnclosureOptions {
        steps: 1024,
        order: 3,
        ..EnclosureOptions::default()
    };
    let e = f.enclose(&boxed(&x0), &[], 10.0, &options).unwrap();
    assert_encloses(&spec, &x0, &e, 10.0);
    let end = &e.steps.last().unwrap().end;
    let widths: Vec<f64> = end.iter().map(|v| v.width()).collect();
    assert!(widths.iter().all(|w| *w < 0.5), "{widths:?}");
}

/// A damped oscillator pushed by an input `u in [-0.1, 0.1]` (symbolic,
/// over its range): the flow compiled over the states then `u`.
fn pushed_oscillator() -> Flow {
    let text = "system:\n  name: s\n  states: [x, y]\n  inputs: [u]\n  dynamics:\n    x: y\n    y: -x - 0.2*y + u\ncontrollers:\n  hold: {constant: [u]}\nsets:\n  domain: {box: {x: [-5, 5], y: [-5, 5]}}\n  start: {box: {x: [-0.05, 0.05], y: [-0.05, 0.05]}}\ntemplates:\n  t: {degree: 2}\nproblems:\n  p: {domain: domain, initial: start, template: t, controller: hold, inputs: {u: [-0.1, 0.1]}, horizon: 20}\n";
    let spec = reachbc::front::parse_spec(text, "s.yaml").unwrap();
    let model = reachbc::model::BarrierModel::build(&spec, &spec.problems[0]);
    Flow::new(&model.field, &model.states, &["u".to_string()]).unwrap()
}

/// RK4 of the pushed oscillator from `x0` over `[0, horizon]` in `steps`
/// steps, the input held over each step at `u(t, x)`: every state with its
/// time.
fn pushed_path(
    x0: [f64; 2],
    horizon: f64,
    steps: usize,
    mut u: impl FnMut(f64, [f64; 2]) -> f64,
) -> Vec<(f64, [f64; 2])> {
    let f = |x: [f64; 2], u: f64| [x[1], -x[0] - 0.2 * x[1] + u];
    let h = horizon / steps as f64;
    let mut x = x0;
    let mut out = vec![(0.0, x)];
    for k in 0..steps {
        let v = u(k as f64 * h, x);
        x = common::rk4_step(|y| f(y, v), x, h);
        out.push(((k + 1) as f64 * h, x));
    }
    out
}

/// Whether every state of `path` lies (within `tolerance`) in the tube box
/// of each step whose time span holds it.
fn path_inside(e: &Enclosure, path: &[(f64, [f64; 2])], tolerance: f64) -> bool {
    path.iter().all(|(t, x)| {
        let first = e.steps.partition_point(|st| st.to < *t);
        e.steps[first..]
            .iter()
            .take_while(|st| st.from <= *t)
            .all(|st| {
                (0..2)
                    .all(|i| st.tube[i].lo - tolerance <= x[i] && x[i] <= st.tube[i].hi + tolerance)
            })
    })
}

#[test]
fn inputs_that_vary_in_time_are_enclosed_and_a_constant_inputs_enclosure_does_not_hold_them() {
    let pushed = pushed_oscillator();
    let (x0, u) = ([(-0.05, 0.05), (-0.05, 0.05)], [Interval::new(-0.1, 0.1)]);
    let horizon = 20.0;
    let varying = EnclosureOptions {
        steps: 2048,
        error_order: 64,
        varying_inputs: true,
        ..Default::default()
    };
    let e = pushed.enclose(&boxed(&x0), &u, horizon, &varying).unwrap();
    // Pushed in phase with its velocity, the oscillator gains energy until
    // the damping takes it all: amplitude near 0.1 · 4/π / 0.2 / 2 ≈ 0.64,
    // far past any constant push's (its rest point moves by 0.1 at most).
    let resonant = pushed_path([0.0, 0.0], horizon, 20_000, |_, x| 0.1 * x[1].signum());
    let reach = resonant.iter().map(|(_, x)| x[0].abs()).fold(0.0, f64::max);
    assert!(reach > 0.5, "the resonant push reaches only |x| = {reach}");
    assert!(
        path_inside(&e, &resonant, 1e-9),
        "the resonant push leaves the tubes"
    );
    // Inputs that jump between their bounds at random times, from X0's
    // corners and random states.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for k in 0..24 {
        let start = if k < 4 {
            [
                x0[0].0 + 0.1 * (k & 1) as f64,
                x0[1].0 + 0.1 * (k >> 1) as f64,
            ]
        } else {
            [
                rng.random_range(-0.05..=0.05),
                rng.random_range(-0.05..=0.05),
            ]
        };
        let mut next = 0.0;
        let mut value = 0.1;
        let path = pushed_path(start, horizon, 20_000, |t, _| {
            if t >= next {
                next = t + rng.random_range(0.05..2.0);
                value = if rng.random_bool(0.5) { 0.1 } else { -0.1 };
            }
            value
        });
        assert!(path_inside(&e, &path, 1e-9), "path {k} leaves the tubes");
    }
    // The end box is not blown up by wrapping: the zonotope carries the
    // rotation (a first-order box alone grows like e^(0.6 t)), and with
    // enough error generators it is within a quarter of the resonant
    // amplitude (at 4 per state, as for constant inputs: 3.4 wide).
    let end = &e.steps.last().unwrap().end;
    assert!(end[0].width() < 1.6 && end[1].width() < 1.6, "{end:?}");
    // An enclosure for constant inputs (the input a state of rate 0, as the
    // guarantees over `[0, T]` take it) does not hold the resonant push:
    // the distinction the option makes is real.
    let spec = system(
        "    x: y\n    y: -x - 0.2*y + u\n    u: 0\n",
        &["x", "y", "u"],
    );
    let x0u = [x0[0], x0[1], (-0.1, 0.1)];
    let constant = flow(&spec)
        .enclose(
            &boxed(&x0u),
            &[],
            horizon,
            &EnclosureOptions {
                steps: 2048,
                ..Default::default()
            },
        )
        .unwrap();
    assert!(!path_inside(&constant, &resonant, 1e-9));
}
