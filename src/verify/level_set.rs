//! The flow condition of an ellipsoidal certificate, proved without a
//! search of the state space.
//!
//! Take `B = (x - c)ᵀP(x - c) - r²` with `P` positive definite (a
//! Lyapunov candidate's level set, say), a field `f` that is continuously
//! differentiable on the ellipsoid's bounding box `K` (no `abs` or
//! `atan2`, and every quotient, `sqrt` or `log` strictly inside its
//! domain over `K`, in interval arithmetic), and `y = x - c`.
//! Then `∇B·f = 2yᵀP f(x)`, and `f(x) = f(c) + M y` with `M = ∫₀¹ J(c + s y)
//! ds`, whose entries lie in the interval Jacobian `J(K)` (the segment from
//! `c` stays in the box). For any matrix `A` (the Jacobian at `c`, rounded)
//! and `E = M - A`:
//!
//! * `2yᵀPAy = -yᵀSy <= -α yᵀPy` where `S = -(PA + AᵀP)` and `S - αP` is
//!   positive definite (checked exactly, in rationals);
//! * `|2yᵀPEy| <= 2 |Py| |E| |y| <= 2 e sqrt(λ₊/λ₋) yᵀPy`, with `e` the
//!   Frobenius norm of the entrywise bounds of `J(K) - A` (outward-rounded
//!   intervals) and `λ₋ <= λ_min(P)`, `λ₊ >= λ_max(P)` (checked exactly);
//! * `2yᵀP f(c) <= 2 sqrt(yᵀPy) φ` with `φ² >= f(c)ᵀP f(c)`.
//!
//! On `{B = 0}`, where `yᵀPy = r²`, `∇B·f < 0` follows from `α r > 2 e
//! sqrt(λ₊/λ₋) r + 2 φ`, or from either of two tighter forms: with `S -
//! σI` positive definite, `(σ - 2eλ₊) r / λ₊ > 2φ`; entry by entry (see
//! [`entrywise`]), which keeps the structure of `PE` that norms lose. The
//! bound holds on the whole zero set, so on any part of it; its cost does
//! not grow with the search box's dimension (a
//! few exact `n × n` eliminations and one interval evaluation of the
//! Jacobian), where branch and prune in 6 states with `tanh` does not
//! finish. It proves level sets small enough that the Jacobian varies
//! little over them, and says why not otherwise: other provers then try.

use crate::exec::interval::Interval;
use crate::exec::tape::Tape;
use crate::model::BarrierModel;
use crate::symbolic::expr::{self as sx, Expr};
use crate::symbolic::rational::{Rational, rational_from_f64, to_f64};
use nalgebra::DMatrix;
use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, Zero};

/// Proves `∇B·f < 0` on all of `{B = 0}` for a certificate `b` whose
/// polynomial is an ellipsoid in every state, under `model`'s field with
/// its symbolic inputs over `inputs` (one interval each); why not, where
/// it does not apply or the bound is too loose.
pub(crate) fn prove_flow(
    model: &BarrierModel,
    b: &Expr,
    inputs: &[Interval],
) -> Result<(), String> {
    let n = model.states.len();
    if model.time.is_some() || !sx::smooth(&model.field) {
        return Err("the field is not smooth everywhere".into());
    }
    let names: Vec<&str> = model.states.iter().map(String::as_str).collect();
    let p = crate::symbolic::poly::to_polynomial(b, &names).ok_or("B is not a polynomial")?;
    let e = crate::model::formula::ellipsoid(&p, n).ok_or("B is not an ellipsoid")?;
    if e.used.len() != n {
        return Err("B is not an ellipsoid in every state".into());
    }
    if !e.r2.is_positive() {
        return Err("B's zero set is empty or a point".into());
    }
    // `P`, in state order (the ellipsoid has every state).
    let quadratic = &e.quadratic;
    let vars = super::variables(model);
    let mut scratch = Vec::new();
    // The Jacobian over the ellipsoid's box, and at its centre.
    let jacobian: Vec<Expr> = model
        .field
        .iter()
        .flat_map(|fi| model.states.iter().map(move |x| sx::diff(fi, x)))
        .collect();
    let jacobian = Tape::new(&jacobian, &vars).map_err(|e| e.to_string())?;
    let field = Tape::new(&model.field, &vars).map_err(|e| e.to_string())?;
    let mut over_box: Vec<Interval> = e
        .bounds(n)
        .iter()
        .map(crate::verify::prover::side)
        .collect();
    over_box.extend_from_slice(inputs);
    // A partial operation (a quotient, `sqrt`, `log`) must be strictly
    // inside its domain over the whole box: the field is then
    // continuously differentiable there.
    if !model.guards.is_empty() {
        let exprs: Vec<Expr> = model.guards.iter().map(|g| g.expr.clone()).collect();
        let tape = Tape::new(&exprs, &vars).map_err(|e| e.to_string())?;
        let mut values = Vec::new();
        tape.eval(&over_box, &mut scratch, &mut values);
        let clear = model.guards.iter().zip(&values).all(|(g, v)| match g.rel {
            crate::ir::GuardRel::NonZero => v.lo > 0.0 || v.hi < 0.0,
            crate::ir::GuardRel::Positive | crate::ir::GuardRel::NonNegative => v.lo > 0.0,
        });
        if !clear {
            return Err(
                "a partial operation may be undefined or not smooth over the ellipsoid's box"
                    .into(),
            );
        }
    }
    let mut at_centre: Vec<Interval> = e.centre.iter().map(Interval::from_rational).collect();
    at_centre.extend_from_slice(inputs);
    let (mut j_box, mut j_centre, mut f_centre) = (Vec::new(), Vec::new(), Vec::new());
    jacobian.eval(&over_box, &mut scratch, &mut j_box);
    jacobian.eval(&at_centre, &mut scratch, &mut j_centre);
    field.eval(&at_centre, &mut scratch, &mut f_centre);
    let finite = |v: &[Interval]| v.iter().all(|i| i.lo.is_finite() && i.hi.is_finite());
    if !finite(&j_box) || !finite(&f_centre) || !finite(&j_centre) {
        return Err("the Jacobian is unbounded over the ellipsoid's box".into());
    }
    // `A`: the Jacobian at the centre, as doubles (exact rationals).
    let a: Vec<Rational> = j_centre
        .iter()
        .map(|i| rational_from_f64(i.mid()).unwrap_or_else(Rational::zero))
        .collect();
    let s = flow_matrix(quadratic, &a, n);
    let not_entering = "the linearised flow does not enter the level set";
    let alpha = proved_rate(&s, quadratic, n).ok_or(not_entering)?;
    let sigma = proved_rate(&s, &identity(n), n).ok_or(not_entering)?;
    let (low, high) = eigenvalue_bounds(quadratic, n).ok_or("P's eigenvalues are not bounded")?;
    // Interval arithmetic from here: every quantity an outward enclosure.
    // `E`'s entries: `J(box) - A`.
    let spread_entries: Vec<Interval> = j_box
        .iter()
        .zip(&a)
        .map(|(j, a)| *j - Interval::from_rational(a))
        .collect();
    let magnitude = |i: Interval| Interval::point(i.lo.abs().max(i.hi.abs()));
    let e2 = spread_entries
        .iter()
        .map(|e| magnitude(*e).powi(2))
        .fold(Interval::point(0.0), |s, v| s + v);
    let mut phi2 = Interval::point(0.0);
    for i in 0..n {
        for j in 0..n {
            let pij = magnitude(Interval::from_rational(&quadratic[i][j]));
            phi2 = phi2 + pij * magnitude(f_centre[i]) * magnitude(f_centre[j]);
        }
    }
    let two = Interval::point(2.0);
    // Norms from their squares' upper ends (an enclosure of a sum of
    // non-negative terms may reach below 0 by a rounding).
    let norm = |square: Interval| Interval::new(0.0, square.hi.max(0.0)).sqrt();
    let (spread, phi) = (norm(e2), norm(phi2));
    let r = Interval::from_rational(&e.r2).sqrt();
    let kappa = Interval::from_rational(&high) * Interval::from_rational(&low.recip());
    // Two bounds, either enough: in P's norm throughout (`α r > 2 e
    // sqrt(λ₊/λ₋) r + 2φ`), or with `yᵀSy >= σ|y|²` and `|Py| <= λ₊|y|`
    // (`(σ - 2eλ₊) r / λ₊ > 2φ`: no `sqrt(λ₊/λ₋)`, better for an
    // ill-conditioned P).
    let slack = Interval::from_rational(&alpha) * r - two * spread * kappa.sqrt() * r - two * phi;
    let high_i = Interval::from_rational(&high);
    let euclidean = (Interval::from_rational(&sigma) - two * spread * high_i)
        * r
        * Interval::from_rational(&high.recip())
        - two * phi;
    if slack.lo > 0.0 || euclidean.lo > 0.0 || entrywise(&s, quadratic, &spread_entries, r, phi) {
        Ok(())
    } else {
        Err(format!(
            "the Jacobian varies too much over the level set (decay {:.3e} against {:.3e})",
            to_f64(&alpha) * r.mid(),
            (two * spread * kappa.sqrt() * r + two * phi).hi
        ))
    }
}

/// The third bound, entry by entry: `∇B·f = -yᵀM y + 2yᵀPf(c)` with `M =
/// S - (PE + EᵀP)`, each entry of which lies in an interval (`E`'s
/// entries in `e`, `J(box) - A` row-major). Where the midpoint matrix `M_c` less the
/// radius bound `ρ I` (`ρ` the largest row sum of the entries' radii, at
/// least the spectral norm of any symmetric matrix within them) has `M_c
/// - ρI - βP` positive definite (exactly), `yᵀMy >= β r²` on `{B = 0}`,
/// and `β r > 2φ` proves the condition. It keeps the structure the norms
/// lose: a Jacobian that varies in one column moves one column of `PE`.
fn entrywise(
    s: &[Vec<Rational>],
    p: &[Vec<Rational>],
    e: &[Interval],
    r: Interval,
    phi: Interval,
) -> bool {
    let n = p.len();
    let pe = |i: usize, j: usize| {
        (0..n).fold(Interval::point(0.0), |acc, k| {
            acc + Interval::from_rational(&p[i][k]) * e[k * n + j]
        })
    };
    let mut centre = vec![vec![Rational::zero(); n]; n];
    let mut radius = vec![vec![0.0f64; n]; n];
    for i in 0..n {
        for j in 0..n {
            let m = Interval::from_rational(&s[i][j]) - (pe(i, j) + pe(j, i));
            if !(m.lo.is_finite() && m.hi.is_finite()) {
                return false;
            }
            let mid = m.mid();
            let Some(c) = rational_from_f64(mid) else {
                return false;
            };
            // The radius about the rational midpoint, rounded up.
            let (below, above) = (
                Interval::point(mid) - Interval::point(m.lo),
                Interval::point(m.hi) - Interval::point(mid),
            );
            radius[i][j] = below.hi.max(above.hi);
            centre[i][j] = c;
        }
    }
    let rho = radius
        .iter()
        .map(|row| {
            row.iter()
                .fold(Interval::point(0.0), |acc, &v| acc + Interval::point(v))
                .hi
        })
        .fold(0.0f64, f64::max);
    let Some(rho) = rational_from_f64(rho) else {
        return false;
    };
    let shifted = minus_scaled(&centre, &rho, &identity(n));
    let Some(beta) = proved_rate(&shifted, p, n) else {
        return false;
    };
    (Interval::from_rational(&beta) * r - Interval::point(2.0) * phi).lo > 0.0
}

/// `S = -(PA + AᵀP)`, exactly (`a` row-major).
fn flow_matrix(p: &[Vec<Rational>], a: &[Rational], n: usize) -> Vec<Vec<Rational>> {
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let pa: Rational = (0..n).map(|k| &p[i][k] * &a[k * n + j]).sum();
                    let ap: Rational = (0..n).map(|k| &a[k * n + i] * &p[k][j]).sum();
                    -(pa + ap)
                })
                .collect()
        })
        .collect()
}

/// A rate `α > 0` with `S - αW` positive definite (proved exactly), for
/// `W` positive definite: from the least generalized eigenvalue in
/// doubles, shrunk until the exact check passes (twice at most).
fn proved_rate(s: &[Vec<Rational>], w: &[Vec<Rational>], n: usize) -> Option<Rational> {
    let float = |m: &[Vec<Rational>]| DMatrix::from_fn(n, n, |i, j| to_f64(&m[i][j]));
    let l = float(w).cholesky()?.l();
    let l_inv = l.try_inverse()?;
    let reduced = &l_inv * float(s) * l_inv.transpose();
    let least = reduced.symmetric_eigen().eigenvalues.min();
    if !(least.is_finite() && least > 0.0) {
        return None;
    }
    let mut guess = 0.9 * least;
    for _ in 0..3 {
        let alpha = rational_from_f64(guess)?;
        if positive_definite(&minus_scaled(s, &alpha, w)) {
            return Some(alpha);
        }
        guess *= 0.5;
    }
    None
}

/// `(λ₋, λ₊)` with `P - λ₋ I` and `λ₊ I - P` positive definite (proved
/// exactly), `λ₋ > 0`.
fn eigenvalue_bounds(p: &[Vec<Rational>], n: usize) -> Option<(Rational, Rational)> {
    let float = DMatrix::from_fn(n, n, |i, j| to_f64(&p[i][j]));
    let eigen = float.symmetric_eigen().eigenvalues;
    let (least, most) = (eigen.min(), eigen.max());
    if !(least.is_finite() && least > 0.0 && most.is_finite()) {
        return None;
    }
    let low = rational_from_f64(0.99 * least)?;
    let high = rational_from_f64(1.01 * most)?;
    let id = identity(n);
    // `λ₊I - P`: the negation of `P - λ₊I`.
    let below_high: Vec<Vec<Rational>> = minus_scaled(p, &high, &id)
        .into_iter()
        .map(|row| row.into_iter().map(|v| -v).collect())
        .collect();
    (positive_definite(&minus_scaled(p, &low, &id)) && positive_definite(&below_high))
        .then_some((low, high))
}

/// The `n × n` identity, exactly.
fn identity(n: usize) -> Vec<Vec<Rational>> {
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    if i == j {
                        Rational::one()
                    } else {
                        Rational::zero()
                    }
                })
                .collect()
        })
        .collect()
}

/// `a - t·w`, exactly.
fn minus_scaled(a: &[Vec<Rational>], t: &Rational, w: &[Vec<Rational>]) -> Vec<Vec<Rational>> {
    a.iter()
        .zip(w)
        .map(|(ar, wr)| ar.iter().zip(wr).map(|(x, y)| x - t * y).collect())
        .collect()
}

/// Whether a symmetric rational matrix is positive definite: every leading
/// principal minor positive (Sylvester's criterion), the minors computed
/// exactly by Bareiss's fraction-free elimination on the matrix scaled to
/// integers.
pub(crate) fn positive_definite(q: &[Vec<Rational>]) -> bool {
    let n = q.len();
    let denominator = q
        .iter()
        .flatten()
        .fold(BigInt::one(), |l, v| l.lcm(v.denom()));
    let mut m: Vec<Vec<BigInt>> = q
        .iter()
        .map(|row| {
            row.iter()
                .map(|v| v.numer() * (&denominator / v.denom()))
                .collect()
        })
        .collect();
    let mut previous = BigInt::one();
    for k in 0..n {
        if !m[k][k].is_positive() {
            return false;
        }
        for i in k + 1..n {
            for j in k + 1..n {
                let v = (&m[i][j] * &m[k][k] - &m[i][k] * &m[k][j]) / &previous;
                m[i][j] = v;
            }
        }
        previous = m[k][k].clone();
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::rational::ratio as q;

    /// The model of `dynamics`; `held` adds a held input `u` (symbolic:
    /// the problem gives it no value).
    fn model(states: &str, dynamics: &str, held: bool) -> (BarrierModel, crate::ir::Spec) {
        let (inputs, controllers, controller) = if held {
            (
                "  inputs: [u]\n",
                "controllers:\n  hold: {constant: [u]}\n",
                ", controller: hold",
            )
        } else {
            ("", "", "")
        };
        let text = format!(
            "system:\n  name: s\n  states: [{states}]\n{inputs}  dynamics:\n{dynamics}{controllers}sets:\n  domain: {{box: {{x: [-9, 9]}}}}\n  start: {{box: {{x: [0, 0.01]}}}}\ntemplates:\n  t: {{degree: 2}}\nproblems:\n  p: {{domain: domain, initial: start, template: t, horizon: 1, mode: closed{controller}}}\n"
        );
        let spec = crate::front::parse_spec(&text, "s.yaml").unwrap();
        (BarrierModel::build(&spec, &spec.problems[0]), spec)
    }

    /// `∇B·f` at points of `{B = 0}` (`B = 3/2 x² + x y + y² - r2` around
    /// `(cx, 0)`), in doubles: the ground truth the proofs must agree with.
    fn sampled_max(field: impl Fn(f64, f64) -> (f64, f64), cx: f64, r2: f64) -> f64 {
        (0..2000)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 2000.0;
                // A point of the ellipse: scale the direction onto it.
                let (dx, dy) = (t.cos(), t.sin());
                let s = (r2 / (1.5 * dx * dx + dx * dy + dy * dy)).sqrt();
                let (x, y) = (cx + s * dx, s * dy);
                let (fx, fy) = field(x, y);
                (3.0 * (x - cx) + y) * fx + ((x - cx) + 2.0 * y) * fy
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The Lyapunov level sets of a `tanh`-damped oscillator are proved
    /// small and refused large (where sampling shows the flow leaving
    /// them too); an unstable focus's and an off-centre ellipse are
    /// refused, and sampling confirms each has points where the flow
    /// leaves.
    #[test]
    fn small_lyapunov_level_sets_are_proved_and_leaving_ones_are_not() {
        // A = [[0, 1], [-1, -1]] at the origin: P = [[3/2, 1/2], [1/2, 1]].
        let (damped, _) = model("x, y", "    x: y\n    y: -x - tanh(y)\n", false);
        let b = |m: &BarrierModel, cx: Rational, r2: Rational| {
            // 3/2 (x - cx)² + (x - cx) y + y² - r2 in the basis 1, x, y, x², xy, y².
            let three_halves = q(3, 2);
            let coefficients = vec![
                &three_halves * &cx * &cx - r2,
                -q(3, 1) * &cx,
                -cx.clone(),
                three_halves,
                q(1, 1),
                q(1, 1),
            ];
            m.barrier(&coefficients)
        };
        let tanh_field = |x: f64, y: f64| (y, -x - y.tanh());
        assert!(sampled_max(tanh_field, 0.0, 0.01) < 0.0);
        assert_eq!(
            prove_flow(&damped, &b(&damped, q(0, 1), q(1, 100)), &[]),
            Ok(())
        );
        // r² = 100: sampling finds points where the flow leaves, and the
        // bound does not prove it.
        assert!(sampled_max(tanh_field, 0.0, 100.0) > 0.0);
        assert!(prove_flow(&damped, &b(&damped, q(0, 1), q(100, 1)), &[]).is_err());
        // Centred at (1, 0), off the rest point: f(c) = (0, -1) crosses it.
        assert!(sampled_max(tanh_field, 1.0, 0.01) > 0.0);
        assert!(prove_flow(&damped, &b(&damped, q(1, 1), q(1, 100)), &[]).is_err());
        // An unstable focus.
        let (unstable, _) = model("x, y", "    x: y\n    y: -x + y\n", false);
        assert!(sampled_max(|x, y| (y, -x + y), 0.0, 0.01) > 0.0);
        assert!(prove_flow(&unstable, &b(&unstable, q(0, 1), q(1, 100)), &[]).is_err());
        // Not smooth, not an ellipsoid: not for this prover.
        let (kinked, _) = model("x, y", "    x: y\n    y: -x - abs(y)\n", false);
        assert!(prove_flow(&kinked, &b(&kinked, q(0, 1), q(1, 100)), &[]).is_err());
        // A quotient whose denominator stays away from 0 over the box is
        // smooth there; one that vanishes inside it is refused.
        let (quotient, _) = model("x, y", "    x: y\n    y: (-x - y)/(1 + x^2)\n", false);
        assert!(sampled_max(|x, y| (y, (-x - y) / (1.0 + x * x)), 0.0, 0.01) < 0.0);
        assert_eq!(
            prove_flow(&quotient, &b(&quotient, q(0, 1), q(1, 100)), &[]),
            Ok(())
        );
        let (pole, _) = model("x, y", "    x: y\n    y: (-x - y)/(x + 0.01)\n", false);
        assert!(prove_flow(&pole, &b(&pole, q(0, 1), q(1, 100)), &[]).is_err());
        let saddle = damped.barrier(&[q(-1, 1), q(0, 1), q(0, 1), q(1, 1), q(0, 1), q(-1, 1)]);
        assert!(prove_flow(&damped, &saddle, &[]).is_err());
    }

    /// A held input over its range: `x' = -x + u`, `B = x² - 0.36`. On `x =
    /// ±0.6` the flow is `∓1.2 (0.6 ∓ u)`: entering for `|u| < 0.6`. The
    /// bound proves it for `|u| <= 0.5` and not for `|u| <= 0.7`.
    #[test]
    fn a_held_input_is_bounded_over_its_range() {
        let (m, _) = model("x", "    x: -x + u\n", true);
        assert_eq!(m.symbolic_inputs.len(), 1);
        let b = m.barrier(&[q(-36, 100), q(0, 1), q(1, 1)]);
        assert_eq!(prove_flow(&m, &b, &[Interval::new(-0.5, 0.5)]), Ok(()));
        assert!(prove_flow(&m, &b, &[Interval::new(-0.7, 0.7)]).is_err());
    }

    #[test]
    fn sylvester_criterion_decides_definiteness_exactly() {
        assert!(positive_definite(&[
            vec![q(2, 1), q(1, 1)],
            vec![q(1, 1), q(1, 1)]
        ]));
        // Determinant exactly 0: semidefinite, not definite.
        assert!(!positive_definite(&[
            vec![q(1, 1), q(1, 1)],
            vec![q(1, 1), q(1, 1)]
        ]));
        assert!(!positive_definite(&[
            vec![q(1, 3), q(0, 1)],
            vec![q(0, 1), q(-1, 7)]
        ]));
    }
}
