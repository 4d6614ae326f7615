//! Bounding boxes of convex quadratic sublevel sets, exactly.
//!
//! A condition's query that contains `p(x) <= 0` (or `p(x) = 0`) for a
//! quadratic `p` whose quadratic part is positive definite has every
//! solution in the ellipsoid `{p <= 0}`. With `p(x) = a + bᵀx + xᵀMx`, its
//! centre is `c = -M⁻¹b/2` and `p(x) = (x - c)ᵀM(x - c) + p(c)`, so every
//! point of `{p <= 0}` has `|x_i - c_i| <= sqrt(ρ (M⁻¹)_ii)` with
//! `ρ = -p(c)` (the maximum of `x_i` over the ellipsoid). `M⁻¹`, `c` and `ρ`
//! are exact rationals ([`formula::ellipsoid`], which also bounds the sets
//! a spec gives by such an inequality); only the square root is rounded,
//! outward.
//!
//! The provers start from these boxes: a closed-mode certificate near a
//! rest point is a small ellipsoid inside a working region many times its
//! size, and its flow condition (`B = 0`, `dB/dt >= 0`) searched over the
//! whole region wastes the interval prover's boxes on points where
//! `B = 0` cannot hold and scales the Putinar prover's program to the
//! region, where the ellipsoid is a speck.

use crate::exec::interval::Interval;
use crate::model::formula::{self, Formula, Rel};
use crate::symbolic::expr::{self as sx, Expr};
use crate::symbolic::poly::{Polynomial, to_polynomial};
use num_traits::Signed;

/// Atoms larger than this (in expression nodes) are not expanded to look
/// for a quadratic: the constraints that bound a query are small.
const MAX_NODES: usize = 4000;

/// Narrows `domain` (over `vars`) by the bounding box of every convex
/// quadratic sublevel set among the query's top-level conjuncts.
pub(crate) fn narrow(query: &Formula, vars: &[String], domain: &mut [Interval]) {
    let atoms: Vec<&Formula> = match query {
        Formula::And(parts) => parts.iter().collect(),
        atom @ Formula::Atom(..) => vec![atom],
        _ => return,
    };
    let names: Vec<&str> = vars.iter().map(String::as_str).collect();
    for atom in atoms {
        let Formula::Atom(lhs, rel, rhs) = atom else {
            continue;
        };
        if !(small_polynomial(lhs) && small_polynomial(rhs)) {
            continue;
        }
        // `p <= 0` for each orientation the relation gives.
        let sides: &[bool] = match rel {
            Rel::Le | Rel::Lt => &[false],
            Rel::Ge | Rel::Gt => &[true],
            Rel::Eq => &[false, true],
            Rel::Ne => &[],
        };
        let Some(p) = to_polynomial(&sx::sub(lhs.clone(), rhs.clone()), &names) else {
            continue;
        };
        for &negate in sides {
            let q: Polynomial = if negate {
                p.iter().map(|(e, v)| (e.clone(), -v.clone())).collect()
            } else {
                p.clone()
            };
            if let Some(bounds) = sublevel_box(&q, vars.len()) {
                for (i, b) in bounds {
                    if let Some(x) = domain[i].intersect(&b) {
                        domain[i] = x;
                    }
                }
            }
        }
    }
}

/// Whether `e` is small and free of functions and non-integer powers (a
/// polynomial candidate worth expanding).
fn small_polynomial(e: &Expr) -> bool {
    let mut nodes = 0usize;
    let mut ok = true;
    e.walk(&mut |n| {
        nodes += 1;
        if matches!(n, Expr::Call(..)) {
            ok = false;
        }
    });
    ok && nodes <= MAX_NODES
}

/// The bounds `(variable index, interval)` of `{x : p(x) <= 0}` over the
/// variables `p` involves, when `p` has degree 2 with a positive definite
/// quadratic part and the set is not empty ([`formula::ellipsoid`]);
/// `None` otherwise.
pub(crate) fn sublevel_box(p: &Polynomial, n: usize) -> Option<Vec<(usize, Interval)>> {
    if p.keys().any(|e| e.len() != n) {
        return None;
    }
    let e = formula::ellipsoid(p, n)?;
    if e.r2.is_negative() {
        return None;
    }
    Some(
        e.used
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                let r = Interval::from_rational(&(&e.r2 * &e.inverse_diagonal[k]))
                    .sqrt()
                    .hi;
                (
                    i,
                    Interval::from_rational(&e.centre[k]) + Interval::new(-r, r),
                )
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::rational::{Rational, ratio as q};

    fn poly(terms: &[(&[u32], Rational)]) -> Polynomial {
        terms.iter().map(|(e, v)| (e.to_vec(), v.clone())).collect()
    }

    #[test]
    fn an_ellipse_gets_its_exact_bounding_box() {
        // (x - 1)² + 4 (y + 2)² - 4 <= 0: x in [-1, 3], y in [-3, -1].
        // Expanded: x² - 2x + 1 + 4y² + 16y + 16 - 4.
        let p = poly(&[
            (&[2, 0], q(1, 1)),
            (&[1, 0], q(-2, 1)),
            (&[0, 2], q(4, 1)),
            (&[0, 1], q(16, 1)),
            (&[0, 0], q(13, 1)),
        ]);
        let b = sublevel_box(&p, 2).unwrap();
        assert_eq!(b.len(), 2);
        let (x, y) = (b[0].1, b[1].1);
        assert!(x.lo <= -1.0 && x.lo > -1.0 - 1e-12 && x.hi >= 3.0 && x.hi < 3.0 + 1e-12);
        assert!(y.lo <= -3.0 && y.lo > -3.0 - 1e-12 && y.hi >= -1.0 && y.hi < -1.0 + 1e-12);
    }

    #[test]
    fn a_tilted_ellipse_is_bounded_by_its_extreme_points() {
        // x² + xy + y² <= 3: M = [[1, 1/2], [1/2, 1]], M⁻¹ = (4/3)[[1, -1/2],
        // [-1/2, 1]], so |x| <= sqrt(3 · 4/3) = 2, reached at (2, -1).
        let p = poly(&[
            (&[2, 0], q(1, 1)),
            (&[1, 1], q(1, 1)),
            (&[0, 2], q(1, 1)),
            (&[0, 0], q(-3, 1)),
        ]);
        let b = sublevel_box(&p, 2).unwrap();
        for (_, side) in b {
            assert!(side.lo <= -2.0 && side.lo > -2.0 - 1e-12, "{side:?}");
            assert!(side.hi >= 2.0 && side.hi < 2.0 + 1e-12, "{side:?}");
        }
    }

    #[test]
    fn indefinite_cubic_and_empty_sets_give_nothing() {
        // x² - y² <= 1 (a hyperbola's region), x³ <= 1, x² + 1 <= 0.
        let saddle = poly(&[(&[2, 0], q(1, 1)), (&[0, 2], q(-1, 1)), (&[0, 0], q(-1, 1))]);
        assert!(sublevel_box(&saddle, 2).is_none());
        let cubic = poly(&[(&[3, 0], q(1, 1)), (&[0, 0], q(-1, 1))]);
        assert!(sublevel_box(&cubic, 2).is_none());
        let empty = poly(&[(&[2, 0], q(1, 1)), (&[0, 0], q(1, 1))]);
        assert!(sublevel_box(&empty, 2).is_none());
    }

    #[test]
    fn only_the_variables_involved_are_bounded() {
        // x² - 1 <= 0 over (x, y): x in [-1, 1], y untouched.
        let p = poly(&[(&[2, 0], q(1, 1)), (&[0, 0], q(-1, 1))]);
        let b = sublevel_box(&p, 2).unwrap();
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].0, 0);
        let mut domain = vec![Interval::new(-5.0, 5.0), Interval::new(-5.0, 5.0)];
        let x = sx::var("x");
        let query = Formula::and(vec![
            Formula::atom(sx::mul(vec![x.clone(), x]), Rel::Le, sx::int(1)),
            Formula::atom(sx::var("y"), Rel::Ge, sx::int(0)),
        ]);
        narrow(&query, &["x".into(), "y".into()], &mut domain);
        assert!(domain[0].lo >= -1.0 - 1e-12 && domain[0].hi <= 1.0 + 1e-12);
        assert_eq!(domain[1], Interval::new(-5.0, 5.0));
    }
}
