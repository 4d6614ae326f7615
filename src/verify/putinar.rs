//! The Putinar prover: polynomial conditions refuted by a sum-of-squares
//! identity that is found numerically and then checked exactly.
//!
//! Each disjunct of a condition's negation is a set `{g_k >= 0, e_j = 0}`
//! (strict constraints read as non-strict and `≠` dropped: both enlarge
//! the set, so showing the larger set empty shows the disjunct empty). It
//! is empty when
//!
//! ```text
//! s_0 + Σ σ_k g_k + Σ λ_j e_j = 0,   s_0 = z^T Q_0 z with Q_0 positive definite,
//!                                     σ_k sums of squares, λ_j any polynomials,
//! ```
//!
//! because on the set the left side is at least `s_0 > 0` (the monomials
//! `z` include `1`, so `z ≠ 0`). Variables are first scaled exactly to
//! about `[-1, 1]` over the condition's search box, and each bounded
//! variable adds the redundant constraint `1 - y_i^2 >= 0` (the set lies in
//! the box), which makes the certificate search Archimedean.
//!
//! Clarabel finds `Q_0`, `σ_k`, `λ_j` in floating point with every Gram
//! matrix at least `s I` and `s` maximised. Nothing of that is trusted:
//! the multipliers are rounded to rationals, the identity's remainder is
//! computed in exact rational arithmetic and moved into `Q_0` (each
//! coefficient's error spread over the Gram entries that produce it, the
//! projection of Peyrl and Parrilo), and every Gram matrix is then shown
//! positive definite exactly (all leading principal minors positive, by
//! fraction-free elimination over the integers). Only then is the disjunct
//! proved empty.
//!
//! Where the program with dense PSD blocks would not end in time (an
//! 84 × 84 Gram block in 6 variables at degree 6), the large blocks are
//! scaled diagonally dominant instead (see [`super::sdp::SDD_FROM`]): each
//! a sum of PSD 2 × 2 parts, one per pair of monomials, which the solver
//! handles as small second-order cones. Their exact check is
//! [`sdd_definite`]: the rounded parts, each shown PSD exactly, plus a
//! positive diagonal make up the projected Gram matrix.

use super::sdp::{Builder, Multiplier, Poly, SdpError};
use crate::exec::interval::Interval;
use crate::model::formula::{Formula, Rel};
use crate::symbolic::expr::{self as sx, Expr};
use crate::symbolic::poly::{
    Polynomial, add_scaled, affine_substitute, monomial_product, multiply, to_polynomial,
};
use crate::symbolic::rational::{Rational, rational_from_f64, to_f64};
use num_bigint::BigInt;
use num_traits::{One, Signed, Zero};
use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

/// Degrees added to each identity above the least its constraints need,
/// tried in turn while time is left.
const ORDERS: [u32; 2] = [0, 2];

/// Gram entries and multiplier coefficients are rounded to multiples of
/// `2^-GRID_BITS` before the exact check.
const GRID_BITS: i32 = 50;

/// Smallest shift `s` (every Gram matrix at least `s I`) worth checking:
/// below it the rounding and the solver's tolerances decide.
const MIN_SHIFT: f64 = 1e-9;

/// What the prover concluded.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Every disjunct is empty: the condition holds.
    Proved,
    /// No certificate was found or checked (why).
    Unknown(String),
}

/// Proves the formula `query` unsatisfiable over `vars`, every solution
/// of which lies in the box `domain`, by `deadline`.
pub fn prove(query: &Formula, vars: &[String], domain: &[Interval], deadline: Instant) -> Outcome {
    let Some(disjuncts) = query.dnf() else {
        return Outcome::Unknown("the condition has too many disjuncts".into());
    };
    let Some(map) = scaling(domain) else {
        return Outcome::Unknown("the search box is empty".into());
    };
    let names: Vec<&str> = vars.iter().map(String::as_str).collect();
    // Disjuncts share atoms (the region's rows, `B`, its Lie derivative):
    // each is converted once.
    let mut converted = HashMap::new();
    for (k, atoms) in disjuncts.iter().enumerate() {
        let Some(set) = constraints(atoms, &names, &map, &mut converted, deadline) else {
            return Outcome::Unknown(format!(
                "disjunct {} is not polynomial, or out of time",
                k + 1
            ));
        };
        if let Err(why) = refute(&set, vars.len(), deadline) {
            return Outcome::Unknown(if disjuncts.len() > 1 {
                format!("disjunct {} of {}: {why}", k + 1, disjuncts.len())
            } else {
                why
            });
        }
    }
    Outcome::Proved
}

/// A disjunct's constraints in scaled variables, exactly.
#[derive(Debug, Default)]
struct Constraints {
    /// `g_k >= 0`.
    inequalities: Vec<Polynomial>,
    /// `e_j = 0`.
    equalities: Vec<Polynomial>,
    /// A constraint that no point meets (a negative constant `>= 0`, a
    /// non-zero constant `= 0`): the disjunct is empty as it stands.
    contradiction: bool,
}

/// Per variable, the exact change `x = c + h y` (`h` a power of two, `c` a
/// multiple of `h / 16`) with `[c - h, c + h]` containing its side of the
/// search box, and whether the side is bounded; `None` for an empty box.
fn scaling(domain: &[Interval]) -> Option<Vec<(Rational, Rational, bool)>> {
    domain
        .iter()
        .map(|side| {
            let q = |v: f64| rational_from_f64(v).expect("finite");
            if side.lo > side.hi {
                return None;
            }
            if !(side.lo.is_finite() && side.hi.is_finite()) {
                return Some((Rational::zero(), Rational::one(), false));
            }
            let radius = 0.5 * (side.hi - side.lo);
            let mut h = 2f64.powi((radius.max(1e-12) * 1.0625).log2().ceil() as i32);
            let centre = {
                let unit = h / 16.0;
                (0.5 * (side.lo + side.hi) / unit).round() * unit
            };
            if !(h.is_finite() && centre.is_finite()) {
                return Some((Rational::zero(), Rational::one(), false));
            }
            // Exactly: c - h <= lo and hi <= c + h (doubling h if not).
            let (lo, hi, c) = (q(side.lo), q(side.hi), q(centre));
            while !(&c - q(h) <= lo && &c + q(h) >= hi) {
                h *= 2.0;
                if !h.is_finite() {
                    // Sides near the largest double: left unscaled and
                    // without the redundant box constraint.
                    return Some((Rational::zero(), Rational::one(), false));
                }
            }
            Some((c, q(h), true))
        })
        .collect()
}

/// The disjunct `atoms` as constraints in the scaled variables, with
/// `1 - y_i^2 >= 0` for each bounded variable; `None` if an atom is not
/// polynomial or `deadline` passes (exact expansion of a large Lie
/// derivative takes a while). `converted` keeps each `a - b` already
/// written in the scaled variables.
fn constraints(
    atoms: &[crate::model::formula::Atom],
    vars: &[&str],
    map: &[(Rational, Rational, bool)],
    converted: &mut HashMap<(Expr, Expr), Polynomial>,
    deadline: Instant,
) -> Option<Constraints> {
    let n = vars.len();
    let affine: Vec<(Rational, Rational)> =
        map.iter().map(|(c, h, _)| (c.clone(), h.clone())).collect();
    let mut out = Constraints::default();
    for (lhs, rel, rhs) in atoms {
        let (a, b) = match rel {
            Rel::Le | Rel::Lt => (rhs, lhs),
            Rel::Ge | Rel::Gt | Rel::Eq => (lhs, rhs),
            Rel::Ne => continue,
        };
        if Instant::now() >= deadline {
            return None;
        }
        let key = (a.clone(), b.clone());
        let p = match converted.get(&key) {
            Some(p) => p.clone(),
            None => {
                let p = to_polynomial(&sx::sub(a.clone(), b.clone()), vars)?;
                let p = normalised(affine_substitute(&p, &affine));
                converted.insert(key, p.clone());
                p
            }
        };
        let constant = p.keys().all(|e| e.iter().all(|&k| k == 0));
        if constant {
            let value = p.values().next().cloned().unwrap_or_else(Rational::zero);
            let violated = match rel {
                Rel::Eq => !value.is_zero(),
                _ => value.is_negative(),
            };
            out.contradiction |= violated;
            continue;
        }
        match rel {
            Rel::Eq => out.equalities.push(p),
            _ => out.inequalities.push(p),
        }
    }
    for (i, (_, _, bounded)) in map.iter().enumerate() {
        if *bounded {
            let mut square = vec![0u32; n];
            square[i] = 2;
            out.inequalities.push(Polynomial::from([
                (vec![0u32; n], Rational::one()),
                (square, -Rational::one()),
            ]));
        }
    }
    Some(out)
}

/// `p` divided by the power of two nearest its largest coefficient (a
/// positive scale keeps every constraint's meaning; the solver sees
/// coefficients of about one).
fn normalised(p: Polynomial) -> Polynomial {
    let top = p.values().map(|v| to_f64(v).abs()).fold(0.0f64, f64::max);
    if !(top.is_finite() && top > 0.0) {
        return p;
    }
    // Clamped so that the power of two stays a finite double.
    let exponent = (top.log2().round() as i32).clamp(-1000, 1000);
    let scale = rational_from_f64(2f64.powi(-exponent)).expect("finite");
    p.into_iter().map(|(e, v)| (e, v * &scale)).collect()
}

/// Shows one disjunct empty, or says why not.
fn refute(set: &Constraints, n: usize, deadline: Instant) -> Result<(), String> {
    if set.contradiction {
        return Ok(());
    }
    if set.inequalities.is_empty() && set.equalities.is_empty() {
        return Err("the disjunct constrains nothing".into());
    }
    let mut why = String::new();
    for extra in ORDERS {
        // PSD blocks first; SDD ones where those would not end in time.
        let found = match search(set, n, extra, usize::MAX, deadline) {
            Err(Search::Larger(_) | Search::Stop(_)) => {
                search(set, n, extra, super::sdp::SDD_FROM, deadline)
            }
            other => other,
        };
        let found = match found {
            Ok(found) => found,
            Err(Search::Stop(e)) => return Err(e),
            Err(Search::Larger(e)) => {
                why = e;
                break;
            }
            Err(Search::Next(e)) => {
                why = e;
                continue;
            }
        };
        match check(set, n, &found, deadline) {
            Ok(()) => return Ok(()),
            Err(e) => why = e,
        }
    }
    Err(why)
}

/// A floating solution of the identity's program.
struct Found {
    identity: super::sdp::Identity,
    blocks: Vec<super::sdp::Block>,
    x: Vec<f64>,
    shift: f64,
}

/// Why [`search`] found nothing, and whether a higher order may.
enum Search {
    /// Try the next order.
    Next(String),
    /// No higher order fits the time.
    Larger(String),
    /// Nothing will (too many unknowns at any order).
    Stop(String),
}

/// Solves the identity's program at relaxation order `extra`, with Gram
/// blocks of side `sdd_from` or more scaled diagonally dominant, by
/// `deadline`: the floating solution with a positive shift.
fn search(
    set: &Constraints,
    n: usize,
    extra: u32,
    sdd_from: usize,
    deadline: Instant,
) -> Result<Found, Search> {
    let left = deadline
        .saturating_duration_since(Instant::now())
        .as_secs_f64();
    if left <= 0.0 {
        return Err(Search::Larger("out of time".into()));
    }
    let floating = |ps: &[Polynomial]| -> Vec<Poly> {
        ps.iter()
            .map(|p| p.iter().map(|(e, v)| (e.clone(), to_f64(v))).collect())
            .collect()
    };
    let (ineq, eq) = (floating(&set.inequalities), floating(&set.equalities));
    let mut program = Builder::new(1);
    program.shift = Some(0);
    program.extra = extra;
    program.sdd_from = sdd_from;
    let identity = program.identity(n, Vec::new(), &ineq, &eq);
    program.bound_diagonals(1.0);
    program.nonnegative(vec![(0, -1.0)], 1.0);
    let blocks = program.blocks.clone();
    let x = match program.maximise(0, left) {
        Ok(x) => x,
        Err(SdpError::TooLarge(k)) => {
            return Err(Search::Stop(format!("the SDP has {k} unknowns")));
        }
        Err(SdpError::TooSlow(estimate, left)) => {
            return Err(Search::Larger(format!(
                "the SDP would take about {estimate:.1} s, {left:.1} s are left"
            )));
        }
        Err(SdpError::Failed(status)) => return Err(Search::Next(status)),
    };
    // `grid` rounds each value to an integer multiple of 2^-50 as a
    // double: only finite, moderate values are read.
    if x.iter().any(|v| !v.is_finite() || v.abs() > 1e200) {
        return Err(Search::Next("the solver's solution is not finite".into()));
    }
    let shift = x[0];
    if shift <= MIN_SHIFT {
        return Err(Search::Next(format!(
            "no strictly positive certificate (shift {shift:.1e})"
        )));
    }
    Ok(Found {
        identity,
        blocks,
        x,
        shift,
    })
}

/// The exact check of a floating solution `x` (see the module docs).
fn check(set: &Constraints, n: usize, found: &Found, deadline: Instant) -> Result<(), String> {
    let Found {
        identity,
        blocks,
        x,
        shift,
    } = found;
    let (x, shift) = (&x[..], *shift);
    let late = || Instant::now() >= deadline;
    // remainder = -(Σ σ_k g_k + Σ λ_j e_j), which s_0 must equal.
    let mut remainder = Polynomial::new();
    let constraints = set.inequalities.iter().chain(&set.equalities);
    for (multiplier, g) in identity.multipliers.iter().zip(constraints) {
        if late() {
            return Err("out of time in the exact check".into());
        }
        let m: Polynomial = match multiplier {
            Multiplier::Gram(b) => {
                let block = &blocks[*b];
                let q = rounded(&block.gram(x, shift));
                if !definite(block, &q, x) {
                    return Err(
                        "a multiplier's rounded Gram matrix is not positive definite".into(),
                    );
                }
                gram_polynomial(&block.basis, &q)
            }
            Multiplier::Scalar(col) => {
                let v = grid(x[*col] + shift);
                if v.is_negative() {
                    return Err("a constant multiplier rounds to a negative number".into());
                }
                Polynomial::from([(vec![0u32; n], v)])
            }
            Multiplier::Free { first, monomials } => monomials
                .iter()
                .enumerate()
                .map(|(k, e)| (e.clone(), grid(x[first + k])))
                .filter(|(_, v)| !v.is_zero())
                .collect(),
        };
        add_scaled(&mut remainder, &multiply(&m, g), &-Rational::one());
    }
    let block = &blocks[identity.s0];
    let mut q0 = rounded(&block.gram(x, shift));
    project(&mut q0, &block.basis, &remainder)?;
    if late() {
        return Err("out of time in the exact check".into());
    }
    if !definite(block, &q0, x) {
        return Err("s_0's Gram matrix is not positive definite after the exact projection".into());
    }
    Ok(())
}

/// `v` rounded to the nearest multiple of `2^-GRID_BITS`, exactly.
fn grid(v: f64) -> Rational {
    let unit = 2f64.powi(-GRID_BITS);
    let k = (v / unit).round();
    Rational::new(
        rational_from_f64(k).expect("finite").to_integer(),
        BigInt::one() << GRID_BITS as usize,
    )
}

fn rounded(q: &[Vec<f64>]) -> Vec<Vec<Rational>> {
    q.iter()
        .map(|row| row.iter().map(|&v| grid(v)).collect())
        .collect()
}

/// `z^T Q z` expanded.
fn gram_polynomial(z: &[Vec<u32>], q: &[Vec<Rational>]) -> Polynomial {
    let mut out = Polynomial::new();
    for (i, zi) in z.iter().enumerate() {
        for (j, zj) in z.iter().enumerate() {
            if q[i][j].is_zero() {
                continue;
            }
            *out.entry(monomial_product(zi, zj))
                .or_insert_with(Rational::zero) += &q[i][j];
        }
    }
    out.retain(|_, v| !v.is_zero());
    out
}

/// Moves `Q` to the nearest matrix (in the Frobenius norm) with
/// `z^T Q z = target` exactly: each monomial's error is spread evenly over
/// the entries `(i, j)` with `z_i z_j` equal to it, which keeps `Q`
/// symmetric. Fails if `target` has a monomial no product `z_i z_j` gives.
fn project(q: &mut [Vec<Rational>], z: &[Vec<u32>], target: &Polynomial) -> Result<(), String> {
    let mut pairs: BTreeMap<Vec<u32>, Vec<(usize, usize)>> = BTreeMap::new();
    for (i, zi) in z.iter().enumerate() {
        for (j, zj) in z.iter().enumerate() {
            pairs
                .entry(monomial_product(zi, zj))
                .or_default()
                .push((i, j));
        }
    }
    if let Some(e) = target.keys().find(|e| !pairs.contains_key(*e)) {
        return Err(format!(
            "the remainder has a monomial {e:?} beyond s_0's degree"
        ));
    }
    for (e, entries) in &pairs {
        let have: Rational = entries.iter().map(|&(i, j)| q[i][j].clone()).sum();
        let want = target.get(e).cloned().unwrap_or_else(Rational::zero);
        let error = want - have;
        if error.is_zero() {
            continue;
        }
        let share = error / Rational::from_integer(BigInt::from(entries.len()));
        for &(i, j) in entries {
            q[i][j] += &share;
        }
    }
    Ok(())
}

/// Whether the exact Gram matrix `q` of `block` is positive definite: by
/// Sylvester's criterion for a PSD block, by [`sdd_definite`] with the
/// solver's parts `x` for an SDD one.
fn definite(block: &super::sdp::Block, q: &[Vec<Rational>], x: &[f64]) -> bool {
    match block.pairs {
        None => positive_definite(q),
        Some(start) => {
            let parts: Vec<(Rational, Rational)> = (0..super::sdp::pairs(q.len()).count())
                .map(|p| (grid(x[start + 2 * p]), grid(x[start + 2 * p + 1])))
                .collect();
            sdd_definite(q, &parts)
        }
    }
}

/// Whether the symmetric rational matrix `q` is shown positive definite
/// as `Σ_p M_p + D`: one 2 × 2 matrix `M_p = (d_p, q_ij; q_ij, e_p)` per
/// pair `p = (i, j)`, `i < j` (in [`super::sdp::pairs`]' order, `parts`
/// giving `(d_p, e_p)`, the solver's values rounded), each PSD
/// (`d, e >= 0`, `d e >= q_ij²`), and `D` diagonal and positive. Row `i`'s
/// slack `r_i = q_ii - Σ` of its parts must be positive: half of it stays
/// on `D`, half is spread over the row's parts (which only helps them).
/// Everything in exact arithmetic.
fn sdd_definite(q: &[Vec<Rational>], parts: &[(Rational, Rational)]) -> bool {
    let n = q.len();
    if n == 1 {
        return q[0][0].is_positive();
    }
    let mut slack: Vec<Rational> = (0..n).map(|i| q[i][i].clone()).collect();
    for ((i, j), (d, e)) in super::sdp::pairs(n).zip(parts) {
        slack[i] -= d;
        slack[j] -= e;
    }
    if slack.iter().any(|r| !r.is_positive()) {
        return false;
    }
    let spread = Rational::from_integer(BigInt::from(2 * (n - 1)));
    let extra: Vec<Rational> = slack.iter().map(|r| r / &spread).collect();
    super::sdp::pairs(n).zip(parts).all(|((i, j), (d, e))| {
        let (d, e) = (d + &extra[i], e + &extra[j]);
        !d.is_negative() && !e.is_negative() && &d * &e >= &q[i][j] * &q[i][j]
    })
}

use super::level_set::positive_definite;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::expr::{self as sx};
    use std::time::Duration;

    use crate::symbolic::rational::ratio as q;

    #[test]
    fn sylvester_criterion_exactly() {
        let pd = vec![vec![q(2, 1), q(-1, 1)], vec![q(-1, 1), q(2, 1)]];
        assert!(positive_definite(&pd));
        // Singular (determinant zero): not definite.
        let singular = vec![vec![q(1, 1), q(1, 1)], vec![q(1, 1), q(1, 1)]];
        assert!(!positive_definite(&singular));
        // Determinant 1/3 - 1/9 > 0 with fractions.
        let frac = vec![vec![q(1, 3), q(1, 3)], vec![q(1, 3), q(2, 3)]];
        assert!(positive_definite(&frac));
        let indefinite = vec![
            vec![q(1, 1), q(0, 1), q(0, 1)],
            vec![q(0, 1), q(1, 1), q(2, 1)],
            vec![q(0, 1), q(2, 1), q(1, 1)],
        ];
        assert!(!positive_definite(&indefinite));
    }

    #[test]
    fn projection_matches_the_target_exactly() {
        let z = vec![vec![0], vec![1]];
        let mut m = vec![vec![q(1, 1), q(0, 1)], vec![q(0, 1), q(1, 1)]];
        // 1 + 3 y + 2 y^2
        let target = Polynomial::from([(vec![0], q(1, 1)), (vec![1], q(3, 1)), (vec![2], q(2, 1))]);
        project(&mut m, &z, &target).unwrap();
        assert_eq!(gram_polynomial(&z, &m), target);
        assert_eq!(m[0][1], q(3, 2));
        let beyond = Polynomial::from([(vec![3], q(1, 1))]);
        assert!(project(&mut m, &z, &beyond).is_err());
    }

    fn atom(lhs: sx::Expr, rel: Rel, rhs: sx::Expr) -> Formula {
        Formula::atom(lhs, rel, rhs)
    }

    #[test]
    fn empty_sets_are_proved_and_others_are_not() {
        let (x, y) = (sx::var("x"), sx::var("y"));
        let vars = vec!["x".to_string(), "y".to_string()];
        let domain = vec![Interval::new(-2.0, 2.0), Interval::new(-2.0, 2.0)];
        let soon = || Instant::now() + Duration::from_secs(10);
        // x^2 + y^2 <= 1 and x + y >= 1.5: empty (the line is at distance
        // 1.5 / sqrt 2 > 1 from the origin).
        let ball = atom(
            sx::add([
                sx::pow(x.clone(), sx::int(2)),
                sx::pow(y.clone(), sx::int(2)),
            ]),
            Rel::Le,
            sx::int(1),
        );
        let line = |c: Rational| atom(sx::add([x.clone(), y.clone()]), Rel::Ge, sx::constant(c));
        let empty = Formula::and(vec![ball.clone(), line(q(3, 2))]);
        assert_eq!(prove(&empty, &vars, &domain, soon()), Outcome::Proved);
        // With x + y >= 1.4 the line cuts the disc (1.4 / sqrt 2 < 1).
        let meets = Formula::and(vec![ball, line(q(7, 5))]);
        assert!(matches!(
            prove(&meets, &vars, &domain, soon()),
            Outcome::Unknown(_)
        ));
        // An equality: x y = 1 within |x|, |y| <= 1/2 has no point.
        let hyperbola = Formula::and(vec![
            atom(sx::mul([x.clone(), y.clone()]), Rel::Eq, sx::int(1)),
            atom(
                sx::pow(x.clone(), sx::int(2)),
                Rel::Le,
                sx::constant(q(1, 4)),
            ),
            atom(sx::pow(y, sx::int(2)), Rel::Le, sx::constant(q(1, 4))),
        ]);
        assert_eq!(prove(&hyperbola, &vars, &domain, soon()), Outcome::Proved);
    }

    #[test]
    fn never_proves_a_set_that_has_points() {
        // The disc x^2 + y^2 <= 1 meets x + y >= d exactly when d <= sqrt 2
        // (1.41421356...): near that edge the solver's shift is within its
        // tolerances of zero either way, and only the exact check decides.
        let (x, y) = (sx::var("x"), sx::var("y"));
        let vars = vec!["x".to_string(), "y".to_string()];
        let domain = vec![Interval::new(-2.0, 2.0), Interval::new(-2.0, 2.0)];
        let set = |d: Rational| {
            Formula::and(vec![
                atom(
                    sx::add([
                        sx::pow(x.clone(), sx::int(2)),
                        sx::pow(y.clone(), sx::int(2)),
                    ]),
                    Rel::Le,
                    sx::int(1),
                ),
                atom(sx::add([x.clone(), y.clone()]), Rel::Ge, sx::constant(d)),
            ])
        };
        let soon = || Instant::now() + Duration::from_secs(10);
        for d in [
            q(14_142_135, 10_000_000),
            q(141_421, 100_000),
            q(7, 5),
            q(1, 1),
            q(0, 1),
            q(-3, 1),
        ] {
            assert!(
                matches!(
                    prove(&set(d.clone()), &vars, &domain, soon()),
                    Outcome::Unknown(_)
                ),
                "proved empty with d = {d}"
            );
        }
        for d in [q(3, 2), q(2, 1)] {
            assert_eq!(prove(&set(d), &vars, &domain, soon()), Outcome::Proved);
        }
    }

    #[test]
    fn the_exact_check_rejects_an_identity_of_another_set() {
        // The identity found for the empty set {x^2 <= 1, x >= 3/2}, put
        // to the non-empty {x^2 <= 1, x >= 1/2} (the same monomials, one
        // constant changed): rounding and projection cannot make it hold.
        let ball = Polynomial::from([(vec![0], q(1, 1)), (vec![2], q(-1, 1))]);
        let line = |c: Rational| Polynomial::from([(vec![0], -c), (vec![1], q(1, 1))]);
        let constraints = |c: Rational| Constraints {
            inequalities: vec![ball.clone(), line(c)],
            ..Constraints::default()
        };
        let soon = Instant::now() + Duration::from_secs(10);
        let empty = constraints(q(3, 2));
        let Ok(found) = search(&empty, 1, 0, usize::MAX, soon) else {
            panic!("no identity for an empty set")
        };
        assert_eq!(check(&empty, 1, &found, soon), Ok(()));
        assert!(check(&constraints(q(1, 2)), 1, &found, soon).is_err());
    }

    #[test]
    fn sdd_parts_show_definiteness_exactly() {
        // Diagonally dominant: one pair (1, 1) leaves slack 1 on each row.
        let dominant = vec![vec![q(2, 1), q(1, 1)], vec![q(1, 1), q(2, 1)]];
        assert!(sdd_definite(&dominant, &[(q(1, 1), q(1, 1))]));
        // Definite but not diagonally dominant (1 < 2): parts 9/10 and 49/10
        // (their product 4.41 >= 4) leave slack 1/10 on each row.
        let scaled = vec![vec![q(1, 1), q(2, 1)], vec![q(2, 1), q(5, 1)]];
        assert!(sdd_definite(&scaled, &[(q(9, 10), q(49, 10))]));
        // Parts that use up a row's diagonal leave no slack: not shown.
        assert!(!sdd_definite(&scaled, &[(q(1, 1), q(4, 1))]));
        // Indefinite (eigenvalues 3 and -1): no parts can show it definite.
        let indefinite = vec![vec![q(1, 1), q(2, 1)], vec![q(2, 1), q(1, 1)]];
        for parts in [
            (q(1, 2), q(1, 2)),
            (q(99, 100), q(99, 100)),
            (q(0, 1), q(0, 1)),
        ] {
            assert!(!sdd_definite(&indefinite, &[parts]));
        }
        // Three by three: pairs (0,1), (0,2), (1,2) in `pairs`' order.
        let three = vec![
            vec![q(3, 1), q(1, 1), q(1, 1)],
            vec![q(1, 1), q(3, 1), q(1, 1)],
            vec![q(1, 1), q(1, 1), q(3, 1)],
        ];
        let one = || (q(1, 1), q(1, 1));
        assert!(sdd_definite(&three, &[one(), one(), one()]));
        assert!(sdd_definite(&[vec![q(1, 3)]], &[]));
        assert!(!sdd_definite(&[vec![q(0, 1)]], &[]));
    }

    #[test]
    fn sdd_blocks_refute_an_empty_set_and_not_a_nonempty_one() {
        // The disc x^2 + y^2 <= 1 against x + y >= c, every Gram block of
        // side 2 or more SDD: c = 3/2 is proved (the exact check passes on
        // the SDD parts), c = 7/5 (the line cuts the disc) is not.
        let disc = Polynomial::from([
            (vec![0, 0], q(1, 1)),
            (vec![2, 0], q(-1, 1)),
            (vec![0, 2], q(-1, 1)),
        ]);
        let line = |c: Rational| {
            Polynomial::from([
                (vec![0, 0], -c),
                (vec![1, 0], q(1, 1)),
                (vec![0, 1], q(1, 1)),
            ])
        };
        let set = |c: Rational| Constraints {
            inequalities: vec![disc.clone(), line(c)],
            ..Constraints::default()
        };
        let soon = Instant::now() + Duration::from_secs(10);
        let empty = set(q(3, 2));
        let found = match search(&empty, 2, 2, 2, soon) {
            Ok(found) => found,
            Err(_) => panic!("no SDD identity for an empty set"),
        };
        assert!(found.blocks.iter().any(|b| b.pairs.is_some()));
        assert_eq!(check(&empty, 2, &found, soon), Ok(()));
        let meets = set(q(7, 5));
        let refuted = match search(&meets, 2, 2, 2, soon) {
            Ok(found) => check(&meets, 2, &found, soon).is_ok(),
            Err(_) => false,
        };
        assert!(!refuted, "a set with points was proved empty");
        assert!(check(&meets, 2, &found, soon).is_err());
    }

    #[test]
    fn extreme_numbers_are_scaled_without_panics() {
        let tiny = Polynomial::from([(vec![1], rational_from_f64(1e-310).unwrap())]);
        let p = normalised(tiny);
        assert!(p.values().all(|v| v.is_positive()));
        // Sides near the largest double stay unscaled and unbounded.
        let map = scaling(&[Interval::new(-1e308, 1e308)]).unwrap();
        assert!(!map[0].2);
        assert!(grid(0.75) == q(3, 4) && grid(-1e-17).is_zero());
    }

    #[test]
    fn scaled_boxes_contain_the_search_box() {
        let map = scaling(&[
            Interval::new(0.3, 0.7),
            Interval::new(-5.0, 17.0),
            Interval::ENTIRE,
        ])
        .unwrap();
        for ((c, h, bounded), (lo, hi)) in map.iter().zip([(0.3, 0.7), (-5.0, 17.0)]) {
            assert!(*bounded);
            assert!(c - h <= rational_from_f64(lo).unwrap());
            assert!(c + h >= rational_from_f64(hi).unwrap());
        }
        assert!(!map[2].2);
    }
}
