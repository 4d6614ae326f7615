//! Property tests of the symbolic core and fuzzing of the parsers.

mod common;

use common::expr_strategy;
use proptest::prelude::*;
use reachbc::front::expr::{parse, parse_free};
use reachbc::symbolic::expr::{self as sx, Expr};
use reachbc::symbolic::rational::Rational;

fn eval(e: &Expr, x: f64, y: f64) -> f64 {
    e.eval_f64(&|n| if n == "x" { x } else { y }, &[])
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * (1.0 + a.abs().max(b.abs()))
}

proptest! {
    #![proptest_config(common::proptest_config(1000))]

    #[test]
    fn derivative_matches_central_differences(e in expr_strategy(), x in -1.5f64..1.5, y in -1.5f64..1.5) {
        let h = 1e-5;
        for (var, (xp, yp), (xm, ym)) in [("x", (x + h, y), (x - h, y)), ("y", (x, y + h), (x, y - h))] {
            let fd = (eval(&e, xp, yp) - eval(&e, xm, ym)) / (2.0 * h);
            let d = eval(&sx::diff(&e, var), x, y);
            prop_assume!(fd.is_finite() && d.is_finite() && fd.abs() < 1e6);
            prop_assert!(close(d, fd, 1e-4), "d/d{var} of {e} at ({x}, {y}): symbolic {d}, numeric {fd}");
        }
    }

    #[test]
    fn expansion_preserves_value(e in expr_strategy(), x in -1.5f64..1.5, y in -1.5f64..1.5) {
        let expanded = sx::expand(&e);
        let (a, b) = (eval(&e, x, y), eval(&expanded, x, y));
        prop_assume!(a.is_finite() && a.abs() < 1e8);
        prop_assert!(close(a, b, 1e-9), "{e} = {a} but expanded {expanded} = {b}");
        prop_assert_eq!(sx::expand(&expanded), expanded.clone(), "expansion is not idempotent");
    }

    #[test]
    fn simplification_is_idempotent(e in expr_strategy()) {
        let once = e.simplify();
        prop_assert_eq!(&once, &e, "constructors did not produce a canonical form");
        prop_assert_eq!(once.simplify(), once);
    }

    #[test]
    fn printing_round_trips_through_the_parser(e in expr_strategy()) {
        let text = e.to_string();
        let back = parse_free(&text).map_err(|err| TestCaseError::fail(format!("`{text}`: {}", err.message)))?;
        prop_assert_eq!(back, e, "`{}` parsed differently", text);
    }

    #[test]
    fn expression_parser_never_panics(s in "[-+*/^().,xyz0-9eE sinco_]{0,60}") {
        let _ = parse(&s);
        let _ = parse_free(&s);
    }

    #[test]
    fn expression_parser_never_panics_on_any_text(s in any::<String>()) {
        let _ = parse_free(&s);
    }

    #[test]
    fn spec_reader_never_panics_on_mutated_specs(pos in 0usize..2000, edit in 0u8..3, c in any::<char>()) {
        let base = include_str!("../spec/car.yaml");
        let mut chars: Vec<char> = base.chars().collect();
        let p = pos % chars.len();
        match edit {
            0 => { chars.remove(p); }
            1 => chars.insert(p, c),
            _ => chars[p] = c,
        }
        let text: String = chars.into_iter().collect();
        match reachbc::front::parse_spec(&text, "mutated.yaml") {
            Ok(spec) => { let _ = reachbc::compile(&spec, &Default::default()); }
            Err(diags) => prop_assert!(!diags.is_empty()),
        }
    }

    #[test]
    fn spec_reader_never_panics_on_any_text(s in any::<String>()) {
        let _ = reachbc::front::parse_spec(&s, "any.yaml");
    }
}

#[test]
fn lie_derivative_is_linear_in_the_coefficients() {
    // For every bundled problem: the template's Lie derivative, with a
    // concrete coefficient vector substituted, equals the certificate's.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in ["linear_real", "linear_complex", "car"] {
        let (spec, _) = reachbc::load_spec(&root.join(format!("spec/{name}.yaml")))
            .ok()
            .unwrap();
        for p in &spec.problems {
            let model = reachbc::model::BarrierModel::build(&spec, p);
            let n = model.coefficient_count();
            let (free, per) =
                sx::linear_in_coefficients(&model.lie_template(), n).expect("linear in a");
            assert!(
                free.is_zero(),
                "{name}/{}: coefficient-free part {free}",
                p.name
            );
            for (i, l) in per.iter().enumerate() {
                assert_eq!(l, &model.lie_basis[i], "{name}/{}: coefficient {i}", p.name);
            }
            let c: Vec<Rational> = (0..n)
                .map(|i| Rational::new((i as i64 * 7 - 20).into(), 3.into()))
                .collect();
            assert_eq!(
                sx::expand(&model.lie_template().substitute_coefficients(&c)),
                model.lie(&c)
            );
            assert_eq!(
                sx::expand(&model.barrier_template().substitute_coefficients(&c)),
                model.barrier(&c)
            );
        }
    }
}
