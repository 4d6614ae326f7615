//! A quadratic Lyapunov candidate near a stable rest point: the seed of a
//! closed-mode search whose initial set is a small box that trajectories
//! settle into (see [`super::settle`]).
//!
//! Near a rest point `x*` with Hurwitz Jacobian `A`, the solution `P` of
//! `AᵀP + PA = -I` gives `V(x) = (x - x*)ᵀP(x - x*)` with `dV/dt =
//! -|x - x*|² + O(|x - x*|³)`: a small enough level set `{V <= c}` is
//! invariant. The candidate is `B = V - c` with `c` a little above `V`'s
//! largest value on the box (at a vertex: `V` is convex). It is only a
//! candidate: the verifier proves it or the search goes on from it. Its
//! sampled margin, `max dV/dt / c` on `{V = c}`, says how far the level
//! set is from where the cubic terms win, and so how long to let the
//! trajectories settle before trying it.

use crate::model::BarrierModel;
use crate::sim::enclosure::Flow;
use crate::symbolic::poly::to_polynomial;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The level `c` over `V`'s largest value on the box: room for the initial
/// condition's proof without a level set much larger than the box needs.
const LEVEL_OVER_BOX: f64 = 1.2;

/// The level `c` over `V`'s largest value at the rest points of the other
/// input scenarios (held inputs known only by range): the level set's
/// radius three times theirs, so that its boundary keeps away from every rest
/// point the range moves the system to (on a level set through one, the
/// flow under that input cannot enter everywhere).
const LEVEL_OVER_REST_POINTS: f64 = 9.0;

/// Most states for the candidate: the box's `2^n` vertices are evaluated,
/// and the Lyapunov equation is an `n² × n²` system.
pub const MAX_STATES: usize = 12;

/// Points sampled on the level set for the margin.
const SAMPLES: usize = 20_000;

/// A candidate `B = (x - x*)ᵀP(x - x*) - c` in a template's basis.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Coefficients in the template's basis order, largest magnitude 1.
    pub coefficients: Vec<f64>,
    /// `max dV/dt / |x - x*|²` over points sampled on `{V = c}`: -1 for
    /// the linearised flow, negative where the flow enters the level set
    /// at every sample.
    pub margin: f64,
    /// The rest point.
    pub rest: Vec<f64>,
    /// A box around the level set `{V <= c}`: its bounding box (`x*_i ±
    /// sqrt(c (P⁻¹)_ii)`) widened by half its radius per state, so that
    /// the level set lies well inside it. A working region for closed mode
    /// in which `B > 0` on the faces can hold: the simulated hull of
    /// trajectories from a settled box hugs the box, and an eccentric
    /// level set that holds the box reaches past it.
    pub region: Vec<(f64, f64)>,
}

/// The level set's radius per state is widened by this factor for
/// [`Candidate::region`].
const REGION_OVER_LEVEL_SET: f64 = 1.5;

/// The candidate for the box `bounds` (float bounds per state) under the
/// field of `flow` with inputs at each of `scenarios` (the first is the
/// nominal one, whose rest point centres `V`; see
/// [`crate::sim::simulate::input_scenarios`]; `[[]]` without held inputs
/// known by range), in `model`'s template basis. The level holds the
/// other scenarios' rest points well inside ([`LEVEL_OVER_REST_POINTS`]),
/// and the margin is the worst over the scenarios. `None`
/// when there is no stable rest point near the box (Newton from its centre
/// does not converge, or the Jacobian there is not Hurwitz), the template
/// is not over every state or lacks a monomial of degree 2 or less, or
/// there are more than [`MAX_STATES`] states.
pub fn candidate(
    model: &BarrierModel,
    flow: &Flow,
    scenarios: &[Vec<f64>],
    bounds: &[(f64, f64)],
) -> Option<Candidate> {
    let n = model.states.len();
    if n == 0 || n > MAX_STATES || model.template_states != model.states || bounds.len() != n {
        return None;
    }
    let p = scenarios.first()?;
    let centre: Vec<f64> = bounds.iter().map(|(l, h)| 0.5 * (l + h)).collect();
    let (rest, a) = rest_point(flow, &centre, p)?;
    let pm = lyapunov_matrix(&a, n)?;
    let v = |x: &[f64]| -> f64 {
        let d = DVector::from_fn(n, |i, _| x[i] - rest[i]);
        (d.transpose() * &pm * &d)[(0, 0)]
    };
    let top = (0..1u64 << n)
        .map(|m| {
            let vertex: Vec<f64> = (0..n)
                .map(|i| {
                    if m >> i & 1 == 1 {
                        bounds[i].1
                    } else {
                        bounds[i].0
                    }
                })
                .collect();
            v(&vertex)
        })
        .fold(0.0f64, f64::max);
    // The other scenarios' rest points, by Newton from the nominal one (a
    // scenario without one nearby adds nothing; its rows still decide).
    let moved = scenarios[1..]
        .iter()
        .filter_map(|q| rest_point(flow, &rest, q))
        .map(|(r, _)| v(&r))
        .fold(0.0f64, f64::max);
    let c = (LEVEL_OVER_BOX * top).max(LEVEL_OVER_REST_POINTS * moved);
    if !(c.is_finite() && c > 0.0) {
        return None;
    }
    let coefficients = in_basis(model, &pm, &rest, c)?;
    let margin = scenarios
        .iter()
        .map(|q| sampled_margin(flow, q, &pm, &rest, c))
        .collect::<Option<Vec<f64>>>()?
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max);
    let inverse = pm.clone().try_inverse()?;
    let region = (0..n)
        .map(|i| {
            let r = REGION_OVER_LEVEL_SET * (c * inverse[(i, i)]).sqrt();
            // The box itself stays inside (rounding aside).
            (
                (rest[i] - r).min(bounds[i].0),
                (rest[i] + r).max(bounds[i].1),
            )
        })
        .collect::<Vec<_>>();
    region
        .iter()
        .all(|(l, h)| l.is_finite() && h.is_finite())
        .then_some(Candidate {
            coefficients,
            margin,
            rest,
            region,
        })
}

/// Newton's method for `f(x) = 0` from `start`: the rest point and the
/// Jacobian there, when it converges.
fn rest_point(flow: &Flow, start: &[f64], p: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = start.len();
    let mut x = start.to_vec();
    let scale = 1.0 + x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for _ in 0..50 {
        let (f, df) = flow.at_point(&x, p)?;
        let residual = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if residual <= 1e-12 * scale {
            return Some((x, df));
        }
        let jac = DMatrix::from_row_slice(n, n, &df);
        let step = jac.lu().solve(&DVector::from_vec(f))?;
        for (xi, si) in x.iter_mut().zip(step.iter()) {
            *xi -= si;
        }
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
    }
    None
}

/// `P` with `AᵀP + PA = -I` (row-major `a`), when `P` is symmetric positive
/// definite (then `A` is Hurwitz).
fn lyapunov_matrix(a: &[f64], n: usize) -> Option<DMatrix<f64>> {
    let a = DMatrix::from_row_slice(n, n, a);
    let identity = DMatrix::<f64>::identity(n, n);
    // vec(AᵀP + PA) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P), column-major vec.
    let at = a.transpose();
    let system = identity.kronecker(&at) + at.kronecker(&identity);
    let rhs = DVector::from_iterator(n * n, (-&identity).iter().copied());
    let solution = system.lu().solve(&rhs)?;
    let p = DMatrix::from_column_slice(n, n, solution.as_slice());
    let p = (&p + p.transpose()) * 0.5;
    p.clone().cholesky()?;
    Some(p)
}

/// The coefficients of `(x - r)ᵀP(x - r) - c` in the template basis,
/// scaled to largest magnitude 1.
fn in_basis(model: &BarrierModel, p: &DMatrix<f64>, r: &[f64], c: f64) -> Option<Vec<f64>> {
    let n = r.len();
    let names: Vec<&str> = model.states.iter().map(String::as_str).collect();
    // Each basis element's exponent vector.
    let exponents: Vec<Vec<u32>> = model
        .basis
        .iter()
        .map(|m| {
            let poly = to_polynomial(m, &names)?;
            (poly.len() == 1)
                .then(|| poly.keys().next().cloned())
                .flatten()
        })
        .collect::<Option<_>>()?;
    let mut coefficients = vec![0.0; exponents.len()];
    let mut add = |e: Vec<u32>, v: f64| -> Option<()> {
        let k = exponents.iter().position(|x| *x == e)?;
        coefficients[k] += v;
        Some(())
    };
    let unit = |i: usize| -> Vec<u32> {
        let mut e = vec![0; n];
        e[i] = 1;
        e
    };
    let mut constant = -c;
    for i in 0..n {
        for j in 0..n {
            let pij = p[(i, j)];
            let mut e = unit(i);
            e[j] += 1;
            add(e, pij)?;
            add(unit(i), -pij * r[j])?;
            add(unit(j), -pij * r[i])?;
            constant += pij * r[i] * r[j];
        }
    }
    add(vec![0; n], constant)?;
    let top = coefficients.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (top.is_finite() && top > 0.0).then(|| coefficients.iter().map(|v| v / top).collect())
}

/// `max dV/dt / |x - r|²` over [`SAMPLES`] points of `{V = c}` (seeded):
/// -1 for the linearisation (`dV/dt = -|x - r|²`), near it where the
/// cubic terms are small against it, 0 or above where they win.
fn sampled_margin(flow: &Flow, p: &[f64], pm: &DMatrix<f64>, r: &[f64], c: f64) -> Option<f64> {
    let n = r.len();
    let chol = pm.clone().cholesky()?;
    // x = r + L⁻ᵀ z with |z|² = c puts x on the level set (P = L Lᵀ).
    let lt = chol.l().transpose();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst = f64::NEG_INFINITY;
    for _ in 0..SAMPLES {
        let z: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        let z = DVector::from_iterator(n, z.iter().map(|v| v / norm * c.sqrt()));
        let d = lt.solve_upper_triangular(&z)?;
        let x: Vec<f64> = (0..n).map(|i| r[i] + d[i]).collect();
        let (f, _) = flow.at_point(&x, p)?;
        let rate = 2.0 * (d.transpose() * pm * DVector::from_vec(f))[(0, 0)];
        worst = worst.max(rate / d.norm_squared());
    }
    worst.is_finite().then_some(worst)
}

/// A standard normal sample (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(dynamics: &str) -> BarrierModel {
        let text = format!(
            "system:\n  name: s\n  states: [x, y]\n  dynamics:\n{dynamics}sets:\n  domain: {{box: {{x: [-9, 9], y: [-9, 9]}}}}\n  start: {{box: {{x: [1, 1.2], y: [0.9, 1.1]}}}}\ntemplates:\n  t: {{states: [x, y], degree: 2}}\nproblems:\n  p: {{domain: domain, initial: start, template: t, horizon: 1, mode: closed}}\n"
        );
        let spec = crate::front::parse_spec(&text, "s.yaml").unwrap();
        BarrierModel::build(&spec, &spec.problems[0])
    }

    #[test]
    fn a_linear_stable_field_gets_its_lyapunov_level_set() {
        // Rest point (1, 1); A = [[-1, 2], [0, -3]] is Hurwitz. For a linear
        // field dV/dt = -|x - x*|² exactly, so the margin is -1.
        let m = model("    x: -(x - 1) + 2*(y - 1)\n    y: -3*(y - 1)\n");
        let flow = Flow::new(&m.field, &m.states, &[]).unwrap();
        let bounds = [(1.0, 1.2), (0.9, 1.1)];
        let c = candidate(&m, &flow, &[vec![]], &bounds).unwrap();
        assert!((c.rest[0] - 1.0).abs() < 1e-9 && (c.rest[1] - 1.0).abs() < 1e-9);
        assert!((c.margin + 1.0).abs() < 1e-9, "margin {}", c.margin);
        // B <= 0 on the box's vertices, B > 0 far away.
        let b = |x: f64, y: f64| -> f64 {
            let values = [1.0, x, y, x * x, x * y, y * y];
            let names = ["1", "x", "y", "x^2", "x*y", "y^2"];
            m.basis
                .iter()
                .zip(&c.coefficients)
                .map(|(e, a)| {
                    let k = names.iter().position(|n| *n == e.to_string()).unwrap();
                    a * values[k]
                })
                .sum()
        };
        for (x, y) in [(1.0, 0.9), (1.0, 1.1), (1.2, 0.9), (1.2, 1.1)] {
            assert!(b(x, y) < 0.0, "B({x}, {y}) = {}", b(x, y));
        }
        assert!(b(3.0, 3.0) > 0.0);
    }

    #[test]
    fn no_candidate_without_a_stable_rest_point() {
        // A saddle at the origin, and a field with no rest point.
        let saddle = model("    x: x\n    y: -y\n");
        let flow = Flow::new(&saddle.field, &saddle.states, &[]).unwrap();
        assert!(candidate(&saddle, &flow, &[vec![]], &[(0.1, 0.2), (0.1, 0.2)]).is_none());
        let drift = model("    x: 1\n    y: -y\n");
        let flow = Flow::new(&drift.field, &drift.states, &[]).unwrap();
        assert!(candidate(&drift, &flow, &[vec![]], &[(0.1, 0.2), (0.1, 0.2)]).is_none());
    }
}
