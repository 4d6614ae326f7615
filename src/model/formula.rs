//! First-order formulas over the model's variables, and the membership and
//! boundary formulas of the spec's sets.

use crate::ir::{OctagonRow, SetDef, Shape, Spec};
use crate::symbolic::expr::{self as sx, Expr};
use crate::symbolic::rational::Rational;
use num_traits::{Signed, Zero};

/// A comparison `lhs REL rhs`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rel {
    /// `<=`
    Le,
    /// `<`
    Lt,
    /// `>=`
    Ge,
    /// `>`
    Gt,
    /// `=`
    Eq,
    /// `!=` (only arises when negating an equality)
    Ne,
}

impl Rel {
    /// The SMT-LIB operator.
    pub fn smt(self) -> &'static str {
        match self {
            Rel::Le => "<=",
            Rel::Lt => "<",
            Rel::Ge => ">=",
            Rel::Gt => ">",
            Rel::Eq => "=",
            Rel::Ne => "distinct",
        }
    }

    /// The relation of the negated atom.
    pub fn negate(self) -> Rel {
        match self {
            Rel::Le => Rel::Gt,
            Rel::Lt => Rel::Ge,
            Rel::Ge => Rel::Lt,
            Rel::Gt => Rel::Le,
            Rel::Eq => Rel::Ne,
            Rel::Ne => Rel::Eq,
        }
    }
}

/// An atom `lhs REL rhs` of a disjunct.
pub type Atom = (Expr, Rel, Expr);

/// Largest disjunctive normal form produced before giving up.
pub const MAX_DISJUNCTS: usize = 65_536;

/// A quantifier-free formula; free variables are existentially read by the
/// back ends (a query is a formula to be shown unsatisfiable).
#[derive(Clone, Debug, PartialEq)]
pub enum Formula {
    /// `lhs REL rhs`.
    Atom(Expr, Rel, Expr),
    /// Conjunction (empty: true).
    And(Vec<Formula>),
    /// Disjunction (empty: false).
    Or(Vec<Formula>),
    /// Negation.
    Not(Box<Formula>),
}

impl Formula {
    /// `lhs REL rhs`.
    pub fn atom(lhs: Expr, rel: Rel, rhs: Expr) -> Formula {
        Formula::Atom(lhs, rel, rhs)
    }

    /// Conjunction, flattening nested conjunctions.
    pub fn and(parts: Vec<Formula>) -> Formula {
        let mut out = Vec::new();
        for p in parts {
            match p {
                Formula::And(xs) => out.extend(xs),
                other => out.push(other),
            }
        }
        if out.len() == 1 {
            out.pop().unwrap()
        } else {
            Formula::And(out)
        }
    }

    /// Disjunction, flattening nested disjunctions.
    pub fn or(parts: Vec<Formula>) -> Formula {
        let mut out = Vec::new();
        for p in parts {
            match p {
                Formula::Or(xs) => out.extend(xs),
                other => out.push(other),
            }
        }
        if out.len() == 1 {
            out.pop().unwrap()
        } else {
            Formula::Or(out)
        }
    }

    /// The formula in disjunctive normal form (negations pushed into the
    /// atoms), or `None` if it would exceed [`MAX_DISJUNCTS`] disjuncts.
    pub fn dnf(&self) -> Option<Vec<Vec<Atom>>> {
        self.dnf_signed(false)
    }

    fn dnf_signed(&self, negated: bool) -> Option<Vec<Vec<Atom>>> {
        match (self, negated) {
            (Formula::Atom(l, r, e), false) => Some(vec![vec![(l.clone(), *r, e.clone())]]),
            (Formula::Atom(l, r, e), true) => Some(vec![vec![(l.clone(), r.negate(), e.clone())]]),
            (Formula::Not(x), n) => x.dnf_signed(!n),
            (Formula::Or(xs), false) | (Formula::And(xs), true) => {
                let mut out = Vec::new();
                for x in xs {
                    out.extend(x.dnf_signed(negated)?);
                    if out.len() > MAX_DISJUNCTS {
                        return None;
                    }
                }
                Some(out)
            }
            (Formula::And(xs), false) | (Formula::Or(xs), true) => {
                let mut acc: Vec<Vec<Atom>> = vec![Vec::new()];
                for x in xs {
                    let part = x.dnf_signed(negated)?;
                    if acc.len().saturating_mul(part.len()) > MAX_DISJUNCTS {
                        return None;
                    }
                    let mut next = Vec::with_capacity(acc.len() * part.len());
                    for a in &acc {
                        for p in &part {
                            let mut c = a.clone();
                            c.extend(p.iter().cloned());
                            next.push(c);
                        }
                    }
                    acc = next;
                }
                Some(acc)
            }
        }
    }

    /// Whether the formula holds at the point `x` (one value per name of
    /// `states`; other names read as NaN), in `f64` arithmetic (for
    /// sampling; never for proofs).
    pub fn holds_at(&self, x: &[f64], states: &[String]) -> bool {
        self.holds_f64(&|n| {
            states
                .iter()
                .position(|s| s == n)
                .map(|i| x[i])
                .unwrap_or(f64::NAN)
        })
    }

    /// Whether the formula holds at a point in `f64` arithmetic (for
    /// sampling; never for proofs).
    pub fn holds_f64(&self, get: &dyn Fn(&str) -> f64) -> bool {
        match self {
            Formula::Atom(l, r, e) => {
                let (a, b) = (l.eval_f64(get, &[]), e.eval_f64(get, &[]));
                match r {
                    Rel::Le => a <= b,
                    Rel::Lt => a < b,
                    Rel::Ge => a >= b,
                    Rel::Gt => a > b,
                    Rel::Eq => a == b,
                    Rel::Ne => a != b,
                }
            }
            Formula::And(xs) => xs.iter().all(|g| g.holds_f64(get)),
            Formula::Or(xs) => xs.iter().any(|g| g.holds_f64(get)),
            Formula::Not(g) => !g.holds_f64(get),
        }
    }

    /// The formula with `f` applied to every expression.
    pub fn map_exprs(&self, f: &mut impl FnMut(&Expr) -> Expr) -> Formula {
        match self {
            Formula::Atom(l, r, e) => Formula::Atom(f(l), *r, f(e)),
            Formula::And(xs) => Formula::And(xs.iter().map(|x| x.map_exprs(f)).collect()),
            Formula::Or(xs) => Formula::Or(xs.iter().map(|x| x.map_exprs(f)).collect()),
            Formula::Not(x) => Formula::Not(Box::new(x.map_exprs(f))),
        }
    }

    /// Calls `visit` on every expression in the formula.
    pub fn for_each_expr(&self, visit: &mut impl FnMut(&Expr)) {
        match self {
            Formula::Atom(l, _, r) => {
                visit(l);
                visit(r);
            }
            Formula::And(xs) | Formula::Or(xs) => xs.iter().for_each(|x| x.for_each_expr(visit)),
            Formula::Not(x) => x.for_each_expr(visit),
        }
    }
}

fn state(spec: &Spec, i: usize) -> Expr {
    sx::var(&spec.states[i])
}

fn row_form(spec: &Spec, row: &OctagonRow) -> Expr {
    sx::add(
        row.terms
            .iter()
            .map(|&(i, s)| sx::mul([sx::int(s as i64), state(spec, i)]))
            .collect::<Vec<_>>(),
    )
}

fn within(lo: &Rational, e: Expr, hi: &Rational) -> Vec<Formula> {
    vec![
        Formula::atom(sx::constant(lo.clone()), Rel::Le, e.clone()),
        Formula::atom(e, Rel::Le, sx::constant(hi.clone())),
    ]
}

fn quadratic_form(
    spec: &Spec,
    center: &[(usize, Rational)],
    scale: &dyn Fn(usize) -> Rational,
) -> Expr {
    sx::add(
        center
            .iter()
            .enumerate()
            .map(|(k, (i, c))| {
                let d = sx::sub(state(spec, *i), sx::constant(c.clone()));
                sx::mul([sx::constant(scale(k)), sx::pow(d, sx::int(2))])
            })
            .collect::<Vec<_>>(),
    )
}

/// The left-hand side and bound of a ball or ellipsoid: `q(x) <= bound`.
fn round_set(spec: &Spec, shape: &Shape) -> Option<(Expr, Expr)> {
    match shape {
        Shape::Ball { center, radius } => {
            let q = quadratic_form(spec, center, &|_| Rational::from_integer(1.into()));
            Some((q, sx::constant(radius * radius)))
        }
        Shape::Ellipsoid { center, radii } => {
            let q = quadratic_form(spec, center, &|k| (&radii[k] * &radii[k]).recip());
            Some((q, sx::int(1)))
        }
        _ => None,
    }
}

/// `x ∈ S` for the set with index `set`.
pub fn membership(spec: &Spec, set: usize) -> Formula {
    let SetDef { shape, .. } = &spec.sets[set];
    match shape {
        Shape::Box(bounds) => Formula::and(
            bounds
                .iter()
                .flat_map(|(i, lo, hi)| within(lo, state(spec, *i), hi))
                .collect(),
        ),
        Shape::Ball { .. } | Shape::Ellipsoid { .. } => {
            let (q, bound) = round_set(spec, shape).unwrap();
            Formula::atom(q, Rel::Le, bound)
        }
        Shape::Halfspace { normal, bound } => Formula::atom(
            halfspace_form(spec, normal),
            Rel::Le,
            sx::constant(bound.clone()),
        ),
        Shape::Octagon(rows) => Formula::and(
            rows.iter()
                .flat_map(|r| within(&r.lo, row_form(spec, r), &r.hi))
                .collect(),
        ),
        Shape::Where { expr, strict } => Formula::atom(
            expr.clone(),
            if *strict { Rel::Lt } else { Rel::Le },
            sx::int(0),
        ),
        Shape::Union(xs) => Formula::or(xs.iter().map(|&i| membership(spec, i)).collect()),
        Shape::Intersection(xs) => Formula::and(xs.iter().map(|&i| membership(spec, i)).collect()),
        Shape::Difference(a, b) => Formula::and(vec![
            membership(spec, *a),
            Formula::Not(Box::new(membership(spec, *b))),
        ]),
    }
}

fn halfspace_form(spec: &Spec, normal: &[(usize, Rational)]) -> Expr {
    sx::add(
        normal
            .iter()
            .map(|(i, c)| sx::mul([sx::constant(c.clone()), state(spec, *i)]))
            .collect::<Vec<_>>(),
    )
}

/// The faces of a convex set: a point of the set lies on its boundary when
/// it satisfies one of the returned equalities. For an intersection the
/// faces of every member are returned: a superset of the true boundary
/// within the set, which only makes a boundary condition stronger.
///
/// Returns `None` for sets that are not basic convex (see
/// [`Shape::is_basic_convex`]); the spec reader rejects closed-mode
/// problems over such regions.
pub fn boundary(spec: &Spec, set: usize) -> Option<Formula> {
    let shape = &spec.sets[set].shape;
    let eq = |e: Expr, q: &Rational| Formula::atom(e, Rel::Eq, sx::constant(q.clone()));
    Some(match shape {
        Shape::Box(bounds) => Formula::or(
            bounds
                .iter()
                .flat_map(|(i, lo, hi)| [eq(state(spec, *i), lo), eq(state(spec, *i), hi)])
                .collect(),
        ),
        Shape::Ball { .. } | Shape::Ellipsoid { .. } => {
            let (q, bound) = round_set(spec, shape).unwrap();
            Formula::atom(q, Rel::Eq, bound)
        }
        Shape::Halfspace { normal, bound } => eq(halfspace_form(spec, normal), bound),
        Shape::Octagon(rows) => Formula::or(
            rows.iter()
                .flat_map(|r| [eq(row_form(spec, r), &r.lo), eq(row_form(spec, r), &r.hi)])
                .collect(),
        ),
        Shape::Intersection(xs) => Formula::or(
            xs.iter()
                .map(|&i| boundary(spec, i))
                .collect::<Option<Vec<_>>>()?,
        ),
        Shape::Union(_) | Shape::Difference(..) | Shape::Where { .. } => return None,
    })
}

/// A box (per state: `Some((lo, hi))` or unbounded) containing the set, for
/// starting a branch-and-prune search. Exact rationals.
pub fn bounding_box(spec: &Spec, set: usize) -> Vec<Option<(Rational, Rational)>> {
    let n = spec.states.len();
    match &spec.sets[set].shape {
        Shape::Box(bounds) => {
            let mut out = vec![None; n];
            for (i, lo, hi) in bounds {
                out[*i] = Some((lo.clone(), hi.clone()));
            }
            out
        }
        Shape::Ball { center, radius } => {
            let mut out = vec![None; n];
            for (i, c) in center {
                out[*i] = Some((c - radius, c + radius));
            }
            out
        }
        Shape::Ellipsoid { center, radii } => {
            let mut out = vec![None; n];
            for ((i, c), r) in center.iter().zip(radii) {
                out[*i] = Some((c - r, c + r));
            }
            out
        }
        Shape::Halfspace { .. } => vec![None; n],
        Shape::Where { expr, .. } => ellipsoid_bounds(expr, &spec.states),
        Shape::Octagon(rows) if rows.iter().any(|r| r.terms.len() > 1) => {
            // Diagonal rows bound a state too (`x + y` and `x - y` alone
            // bound both).
            jointly_bounded(bounding_box_of_rows(rows, n), &implied_rows(spec, set))
        }
        Shape::Octagon(rows) => bounding_box_of_rows(rows, n),
        Shape::Intersection(xs) => {
            let out = xs
                .iter()
                .map(|&i| bounding_box(spec, i))
                .fold(vec![None; n], meet);
            let out = meet(out, halfspace_bounds(spec, xs));
            let rows = implied_rows(spec, set);
            if rows
                .iter()
                .any(|r| r.a.iter().filter(|c| !c.is_zero()).count() > 1)
            {
                // A polytope's sides bound states jointly (a triangle's
                // hypotenuse).
                jointly_bounded(out, &rows)
            } else {
                out
            }
        }
        Shape::Union(xs) => {
            let boxes: Vec<_> = xs.iter().map(|&i| bounding_box(spec, i)).collect();
            (0..n)
                .map(|k| {
                    let mut acc: Option<(Rational, Rational)> = None;
                    for b in &boxes {
                        let (l, h) = b[k].clone()?;
                        acc = Some(match acc {
                            Some((al, ah)) => (al.min(l), ah.max(h)),
                            None => (l, h),
                        });
                    }
                    acc
                })
                .collect()
        }
        Shape::Difference(a, _) => bounding_box(spec, *a),
    }
}

/// The bounding box of `{g <= 0}` (or `g < 0`) when `g` is a quadratic
/// polynomial whose quadratic part is positive definite in the states it
/// has: the set is then an ellipsoid, `g = (x - c)ᵀ A (x - c) - r²`, and
/// each of those states lies within `c_i ± sqrt(r² (A⁻¹)_ii)`, rounded
/// outward to rationals (exact arithmetic throughout). `None` for the states
/// `g` does not have, and for every state when `g` is of another form.
fn ellipsoid_bounds(g: &Expr, states: &[String]) -> Vec<Option<(Rational, Rational)>> {
    let n = states.len();
    let names: Vec<&str> = states.iter().map(String::as_str).collect();
    match crate::symbolic::poly::to_polynomial(g, &names).and_then(|p| ellipsoid(&p, n)) {
        Some(e) => e.bounds(n),
        None => vec![None; n],
    }
}

/// `{p <= 0}` for a quadratic `p = xᵀ A x + bᵀ x + c` over `n` variables
/// whose quadratic part is positive definite in the variables it has:
/// `p = (x - centre)ᵀ A (x - centre) - r²`, exactly.
pub(crate) struct Ellipsoid {
    /// The variables `p` has, in order.
    pub used: Vec<usize>,
    /// `-A⁻¹ b / 2`, over `used`.
    pub centre: Vec<Rational>,
    /// `bᵀ A⁻¹ b / 4 - c`: negative for an empty set.
    pub r2: Rational,
    /// `(A⁻¹)_ii`, over `used`.
    pub inverse_diagonal: Vec<Rational>,
    /// `A`, over `used`.
    pub quadratic: Vec<Vec<Rational>>,
}

impl Ellipsoid {
    /// Its bounding box over `n` states: `c_i ± sqrt(r² (A⁻¹)_ii)` rounded
    /// outward to rationals for the states it has, `None` for the others
    /// (an empty set, `r² < 0`, is bounded by the point `c`).
    pub fn bounds(&self, n: usize) -> Vec<Option<(Rational, Rational)>> {
        let mut out = vec![None; n];
        for (k, &i) in self.used.iter().enumerate() {
            let reach = if self.r2.is_negative() {
                Rational::zero()
            } else {
                sqrt_upper(&(&self.r2 * &self.inverse_diagonal[k]))
            };
            out[i] = Some((&self.centre[k] - &reach, &self.centre[k] + &reach));
        }
        out
    }
}

/// The [`Ellipsoid`] of `p` (exponent vectors of length `n`), or `None`
/// when `p` has a term above degree 2, no variable, or a quadratic part
/// that is not positive definite.
pub(crate) fn ellipsoid(p: &crate::symbolic::poly::Polynomial, n: usize) -> Option<Ellipsoid> {
    if p.keys().any(|e| e.iter().sum::<u32>() > 2) {
        return None;
    }
    let used: Vec<usize> = (0..n).filter(|&i| p.keys().any(|e| e[i] > 0)).collect();
    let m = used.len();
    if m == 0 {
        return None;
    }
    let coefficient = |e: Vec<u32>| p.get(&e).cloned().unwrap_or_else(Rational::zero);
    let unit = |i: usize, j: Option<usize>| {
        let mut e = vec![0u32; n];
        e[i] += 1;
        if let Some(j) = j {
            e[j] += 1;
        }
        e
    };
    let half = Rational::new(1.into(), 2.into());
    // `A` (symmetric), `b` and `c` of `p = xᵀ A x + bᵀ x + c`.
    let a: Vec<Vec<Rational>> = used
        .iter()
        .map(|&i| {
            used.iter()
                .map(|&j| {
                    let q = coefficient(unit(i, Some(j)));
                    if i == j { q } else { q * &half }
                })
                .collect()
        })
        .collect();
    let b: Vec<Rational> = used.iter().map(|&i| coefficient(unit(i, None))).collect();
    let c = coefficient(vec![0u32; n]);
    let inverse = positive_definite_inverse(a.clone())?;
    // The centre `-A⁻¹ b / 2` and `r² = bᵀ A⁻¹ b / 4 - c`.
    let centre: Vec<Rational> = (0..m)
        .map(|i| -(0..m).map(|j| &inverse[i][j] * &b[j]).sum::<Rational>() * &half)
        .collect();
    let quarter = &half * &half;
    let r2 = (0..m)
        .map(|i| {
            (0..m)
                .map(|j| &b[i] * &inverse[i][j] * &b[j])
                .sum::<Rational>()
        })
        .sum::<Rational>()
        * quarter
        - c;
    let inverse_diagonal = (0..m).map(|k| inverse[k][k].clone()).collect();
    Some(Ellipsoid {
        used,
        centre,
        r2,
        inverse_diagonal,
        quadratic: a,
    })
}

/// The inverse of the symmetric matrix `a` when it is positive definite
/// (every pivot of its elimination without row exchanges positive), by
/// Gauss-Jordan elimination in exact arithmetic; `None` otherwise.
fn positive_definite_inverse(mut a: Vec<Vec<Rational>>) -> Option<Vec<Vec<Rational>>> {
    let m = a.len();
    let mut inv: Vec<Vec<Rational>> = (0..m)
        .map(|i| {
            (0..m)
                .map(|j| Rational::from_integer(i64::from(i == j).into()))
                .collect()
        })
        .collect();
    for k in 0..m {
        let pivot = a[k][k].clone();
        if !pivot.is_positive() {
            return None;
        }
        for j in 0..m {
            a[k][j] = &a[k][j] / &pivot;
            inv[k][j] = &inv[k][j] / &pivot;
        }
        for r in (0..m).filter(|&r| r != k) {
            let f = a[r][k].clone();
            if f.is_zero() {
                continue;
            }
            for j in 0..m {
                let (ak, ik) = (a[k][j].clone(), inv[k][j].clone());
                a[r][j] -= &f * ak;
                inv[r][j] -= &f * ik;
            }
        }
    }
    Some(inv)
}

/// A rational `u >= sqrt(s)` for `s >= 0`, within a few ulps of it.
fn sqrt_upper(s: &Rational) -> Rational {
    let root = crate::symbolic::rational::to_f64(s).sqrt();
    let mut slack = 1e-12;
    while slack < 1.0 && root.is_finite() {
        if let Some(u) = crate::symbolic::rational::rational_from_f64(root * (1.0 + slack) + slack)
            && &(&u * &u) >= s
        {
            return u;
        }
        slack *= 1e3;
    }
    // `sqrt(s) <= max(1, s) <= s + 1`.
    s + Rational::from_integer(1.into())
}

/// The bounds an octagon's single-state rows put on their states.
fn bounding_box_of_rows(rows: &[OctagonRow], n: usize) -> Vec<Option<(Rational, Rational)>> {
    let mut out = vec![None; n];
    for r in rows.iter().filter(|r| r.terms.len() == 1) {
        let (i, s) = r.terms[0];
        let (lo, hi) = if s > 0 {
            (r.lo.clone(), r.hi.clone())
        } else {
            (-r.hi.clone(), -r.lo.clone())
        };
        out[i] = Some(match out[i].take() {
            Some((l, h)) => (lo.max(l), hi.min(h)),
            None => (lo, hi),
        });
    }
    out
}

/// One linear constraint `a · x <= b` over every state.
#[derive(Clone, Debug, PartialEq)]
struct LinearRow {
    a: Vec<Rational>,
    b: Rational,
}

/// The linear constraints a set implies: all of a box's, a halfspace's,
/// an octagon's or a linear `where` set's (its closure), an
/// intersection's parts' together, and for any other part (a ball, a
/// union) the sides of its bounding box. Every point of the set satisfies
/// them all; they describe a superset (`verify`'s `linear_rows` gives a
/// set's rows only where they describe it exactly).
fn implied_rows(spec: &Spec, set: usize) -> Vec<LinearRow> {
    let n = spec.states.len();
    let unit = |i: usize, sign: i32| {
        let mut a = vec![Rational::zero(); n];
        a[i] = Rational::from_integer(sign.into());
        a
    };
    let box_rows = |b: Vec<Option<(Rational, Rational)>>| {
        b.into_iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|s| (i, s)))
            .flat_map(|(i, (lo, hi))| {
                [
                    LinearRow {
                        a: unit(i, 1),
                        b: hi,
                    },
                    LinearRow {
                        a: unit(i, -1),
                        b: -lo,
                    },
                ]
            })
            .collect::<Vec<_>>()
    };
    match &spec.sets[set].shape {
        Shape::Halfspace { normal, bound } => {
            let mut a = vec![Rational::zero(); n];
            for (i, c) in normal {
                a[*i] += c;
            }
            vec![LinearRow {
                a,
                b: bound.clone(),
            }]
        }
        Shape::Octagon(rows) => rows
            .iter()
            .flat_map(|r| {
                let mut a = vec![Rational::zero(); n];
                for &(i, s) in &r.terms {
                    a[i] += Rational::from_integer(s.into());
                }
                let below = a.iter().map(|c| -c).collect();
                [
                    LinearRow { a, b: r.hi.clone() },
                    LinearRow {
                        a: below,
                        b: -r.lo.clone(),
                    },
                ]
            })
            .collect(),
        Shape::Where { expr, .. } => {
            let names: Vec<&str> = spec.states.iter().map(String::as_str).collect();
            match crate::symbolic::poly::to_polynomial(expr, &names) {
                Some(p) if p.keys().all(|e| e.iter().sum::<u32>() <= 1) => {
                    // `Σ c_i x_i + c_0 <= 0`.
                    let mut row = LinearRow {
                        a: vec![Rational::zero(); n],
                        b: Rational::zero(),
                    };
                    for (e, c) in &p {
                        match e.iter().position(|&k| k == 1) {
                            Some(i) => row.a[i] += c,
                            None => row.b -= c,
                        }
                    }
                    vec![row]
                }
                _ => box_rows(bounding_box(spec, set)),
            }
        }
        Shape::Intersection(xs) => xs.iter().flat_map(|&i| implied_rows(spec, i)).collect(),
        _ => box_rows(bounding_box(spec, set)),
    }
}

/// `direct` (bounds found side by side) tightened by the rows that bound
/// states jointly: where `direct` leaves a state unbounded, the exact
/// projections of the polytope ([`polytope_bounds`]: a triangle of
/// halfspaces, an octagon of diagonal rows); where it bounds every state
/// (an octagon's box rows, a box cut by a halfspace), interval propagation
/// of the rows over it ([`propagated`]), which costs little in many states
/// (a simulated hull's octagon in 8 has 128 rows).
fn jointly_bounded(
    direct: Vec<Option<(Rational, Rational)>>,
    rows: &[LinearRow],
) -> Vec<Option<(Rational, Rational)>> {
    let n = direct.len();
    if let Some(bounded) = direct.iter().cloned().collect::<Option<Vec<_>>>() {
        return propagated(rows, bounded).into_iter().map(Some).collect();
    }
    meet(direct, polytope_bounds(rows, n))
}

/// The bounds of both, state by state: the tighter side of each, or the
/// one that bounds a state the other leaves open.
fn meet(
    a: Vec<Option<(Rational, Rational)>>,
    b: Vec<Option<(Rational, Rational)>>,
) -> Vec<Option<(Rational, Rational)>> {
    a.into_iter()
        .zip(b)
        .map(|(x, y)| match (x, y) {
            (Some((l1, h1)), Some((l2, h2))) => Some((l1.max(l2), h1.min(h2))),
            (Some(v), None) | (None, Some(v)) => Some(v),
            (None, None) => None,
        })
        .collect()
}

/// The box `bounds` tightened by the rows: each row `a · x <= b` bounds
/// `a_k x_k` by `b` less the least of its other terms over the box, a few
/// passes over the rows, exactly. Sound (every point of the box that meets
/// the rows stays in it), not always tight.
fn propagated(
    rows: &[LinearRow],
    mut bounds: Vec<(Rational, Rational)>,
) -> Vec<(Rational, Rational)> {
    let least = |c: &Rational, (lo, hi): &(Rational, Rational)| {
        if c.is_negative() { c * hi } else { c * lo }
    };
    for _ in 0..4 {
        let mut changed = false;
        for r in rows {
            let total: Rational = r.a.iter().zip(&bounds).map(|(c, b)| least(c, b)).sum();
            // Bounds tightened by this row's earlier terms leave `total`
            // lower than it is: still sound, a little loose.
            for (c, bound) in r.a.iter().zip(bounds.iter_mut()) {
                if c.is_zero() {
                    continue;
                }
                // `c x_k <= b - (total - least term k)`.
                let v = (&r.b - &total + least(c, bound)) / c;
                let side = if c.is_positive() {
                    &mut bound.1
                } else {
                    &mut bound.0
                };
                if (c.is_positive() && v < *side) || (c.is_negative() && v > *side) {
                    *side = v;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    bounds
}

/// The most rows [`polytope_bounds`] lets an elimination step make: in
/// many states with many sides Fourier-Motzkin grows without bound, and
/// the states it gives up on keep the bounds found otherwise.
const MAX_ELIMINATION_ROWS: usize = 256;

/// The exact bounds of each state over the polytope `{a · x <= b}`, each
/// by Fourier-Motzkin elimination of the other states (exact rationals: the
/// projection of the polytope onto the state, so the bounds are tight).
/// `None` for a state that the rows leave unbounded or whose elimination
/// would pass [`MAX_ELIMINATION_ROWS`].
fn polytope_bounds(rows: &[LinearRow], n: usize) -> Vec<Option<(Rational, Rational)>> {
    (0..n).map(|k| project_onto(rows.to_vec(), k, n)).collect()
}

/// The interval `{x_k : a · x <= b for some x}` (see [`polytope_bounds`]).
fn project_onto(mut rows: Vec<LinearRow>, k: usize, n: usize) -> Option<(Rational, Rational)> {
    loop {
        rows = reduced(rows);
        // The next state to eliminate: the one whose elimination makes
        // the fewest rows.
        let next = (0..n)
            .filter(|&j| j != k)
            .filter_map(|j| {
                let pos = rows.iter().filter(|r| r.a[j].is_positive()).count();
                let neg = rows.iter().filter(|r| r.a[j].is_negative()).count();
                (pos + neg > 0).then_some((pos * neg, j))
            })
            .min();
        let Some((made, j)) = next else { break };
        if rows.len() + made > MAX_ELIMINATION_ROWS {
            return None;
        }
        let (with, mut rest): (Vec<_>, Vec<_>) = rows.into_iter().partition(|r| !r.a[j].is_zero());
        let (pos, neg): (Vec<_>, Vec<_>) = with.into_iter().partition(|r| r.a[j].is_positive());
        for p in &pos {
            for q in &neg {
                // `p / p_j - q / q_j`: x_j cancels, and both weights are
                // positive.
                let (wp, wq) = (p.a[j].recip(), -q.a[j].recip());
                let a =
                    p.a.iter()
                        .zip(&q.a)
                        .map(|(x, y)| x * &wp + y * &wq)
                        .collect();
                rest.push(LinearRow {
                    a,
                    b: &p.b * &wp + &q.b * &wq,
                });
            }
        }
        rows = rest;
    }
    let (mut lo, mut hi): (Option<Rational>, Option<Rational>) = (None, None);
    for r in &rows {
        let c = &r.a[k];
        if c.is_zero() {
            continue;
        }
        let v = &r.b / c;
        if c.is_positive() {
            hi = Some(hi.map_or(v.clone(), |h| h.min(v)));
        } else {
            lo = Some(lo.map_or(v.clone(), |l| l.max(v)));
        }
    }
    Some((lo?, hi?))
}

/// `rows` with each scaled to its largest coefficient's magnitude 1, the
/// trivial ones (`0 <= b`) dropped, and of rows with the same left side
/// the tightest kept.
fn reduced(rows: Vec<LinearRow>) -> Vec<LinearRow> {
    let mut tightest: std::collections::BTreeMap<Vec<Rational>, Rational> = Default::default();
    for r in rows {
        let Some(scale) = r.a.iter().map(|c| c.abs()).max().filter(|m| !m.is_zero()) else {
            continue;
        };
        let a: Vec<Rational> = r.a.iter().map(|c| c / &scale).collect();
        let b = &r.b / &scale;
        tightest
            .entry(a)
            .and_modify(|old| {
                if b < *old {
                    *old = b.clone();
                }
            })
            .or_insert(b);
    }
    tightest
        .into_iter()
        .map(|(a, b)| LinearRow { a, b })
        .collect()
}

/// The bounds that the single-variable halfspaces among `parts` (an
/// intersection's) put on each variable bounded on both sides by them: a
/// working region read from a certificate file is such an intersection,
/// one halfspace per row, and its bounding box is what the provers search.
fn halfspace_bounds(spec: &Spec, parts: &[usize]) -> Vec<Option<(Rational, Rational)>> {
    let n = spec.states.len();
    let mut lower: Vec<Option<Rational>> = vec![None; n];
    let mut upper: Vec<Option<Rational>> = vec![None; n];
    for &part in parts {
        let Shape::Halfspace { normal, bound } = &spec.sets[part].shape else {
            continue;
        };
        let mut terms = normal.iter().filter(|(_, c)| !c.is_zero());
        let (Some((k, c)), None) = (terms.next(), terms.next()) else {
            continue;
        };
        // c x_k <= bound: x_k <= bound / c for c > 0, x_k >= bound / c for c < 0.
        let v = bound / c;
        if c.is_positive() {
            upper[*k] = Some(upper[*k].take().map_or(v.clone(), |u| u.min(v)));
        } else {
            lower[*k] = Some(lower[*k].take().map_or(v.clone(), |l| l.max(v)));
        }
    }
    lower
        .into_iter()
        .zip(upper)
        .map(|(l, h)| Some((l?, h?)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::rational::ratio as q;
    use crate::symbolic::rational::to_f64;

    #[test]
    fn halfspace_rows_bound_the_variables_they_constrain_alone_or_jointly() {
        let mut spec = crate::front::parse_spec(
            "system:\n  name: s\n  states: [x, y]\n  dynamics:\n    x: -x\n    y: -y\n",
            "s.yaml",
        )
        .unwrap();
        let row = |spec: &mut Spec, normal: Vec<(usize, Rational)>, bound: Rational| {
            spec.add_set("row", Shape::Halfspace { normal, bound })
        };
        // 2x <= 3, -x <= 1, x + y <= 5, -y <= 0 (y has no upper row of its
        // own, but x + y <= 5 and x >= -1 bound it by 6), and a zero entry
        // that must not count as a term.
        let parts = |spec: &mut Spec, diagonal: Rational| {
            vec![
                row(spec, vec![(0, q(2, 1)), (1, q(0, 1))], q(3, 1)),
                row(spec, vec![(0, q(-1, 1))], q(1, 1)),
                row(spec, vec![(0, q(1, 1)), (1, diagonal)], q(5, 1)),
                row(spec, vec![(1, q(-1, 1))], q(0, 1)),
            ]
        };
        let rows = parts(&mut spec, q(1, 1));
        let set = spec.add_set("region", Shape::Intersection(rows));
        let b = bounding_box(&spec, set);
        assert_eq!(b[0], Some((q(-1, 1), q(3, 2))));
        assert_eq!(b[1], Some((q(0, 1), q(6, 1))));
        // With x - y <= 5 instead, nothing bounds y above.
        let rows = parts(&mut spec, q(-1, 1));
        let set = spec.add_set("open", Shape::Intersection(rows));
        let b = bounding_box(&spec, set);
        assert_eq!(b[0], Some((q(-1, 1), q(3, 2))));
        assert_eq!(b[1], None);
    }

    /// A polytope's sides bound its states jointly: a triangle, an octagon
    /// of diagonal rows only and a simplex in four states get their exact
    /// projections, a ball cut by a linear inequality its box cut by it,
    /// and an elimination past the row limit gives up on the state and
    /// keeps the bounds found side by side.
    #[test]
    fn polytopes_are_bounded_by_their_exact_projections() {
        let parse = |states: &str, sets: &str| {
            crate::front::parse_spec(
                &format!(
                    "system:\n  name: s\n  states: [{states}]\n  dynamics: {{{}}}\nsets:\n{sets}",
                    states
                        .split(", ")
                        .map(|x| format!("{x}: -{x}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                "s.yaml",
            )
            .unwrap()
        };
        let some = |lo: Rational, hi: Rational| Some((lo, hi));
        let named =
            |spec: &Spec, name: &str| spec.sets.iter().position(|s| s.name == name).unwrap();
        // x >= 1/2, y >= 0, x + y <= 1.
        let spec = parse(
            "x, y",
            "  t: {intersection: [{halfspace: {normal: {x: -1}, bound: -0.5}}, {halfspace: {normal: {y: -1}, bound: 0}}, {where: \"x + y <= 1\"}]}\n",
        );
        assert_eq!(
            bounding_box(&spec, named(&spec, "t")),
            vec![some(q(1, 2), q(1, 1)), some(q(0, 1), q(1, 2))]
        );
        // |x + y| <= 1, |x - y| <= 2: x in [-3/2, 3/2], y in [-3/2, 3/2].
        let spec = parse(
            "x, y",
            "  o: {octagon: {\"x + y\": [-1, 1], \"x - y\": [-2, 2]}}\n",
        );
        assert_eq!(
            bounding_box(&spec, named(&spec, "o")),
            vec![some(q(-3, 2), q(3, 2)), some(q(-3, 2), q(3, 2))]
        );
        // x_i >= 0, x1 + 2 x2 + 4 x3 + 8 x4 <= 8.
        let spec = parse(
            "x1, x2, x3, x4",
            "  s: {intersection: [{box: {x1: [0, 100], x2: [0, 100], x3: [0, 100], x4: [0, 100]}}, {halfspace: {normal: {x1: 1, x2: 2, x3: 4, x4: 8}, bound: 8}}]}\n",
        );
        let b = bounding_box(&spec, named(&spec, "s"));
        for (i, hi) in [8, 4, 2, 1].into_iter().enumerate() {
            assert_eq!(b[i], some(q(0, 1), q(hi, 1)), "x{}", i + 1);
        }
        // The unit ball cut by x + y >= 3/2: its box's corner x, y >= 1/2.
        let spec = parse(
            "x, y",
            "  c: {intersection: [{ball: {center: {x: 0, y: 0}, radius: 1}}, {where: \"x + y >= 1.5\"}]}\n",
        );
        assert_eq!(
            bounding_box(&spec, named(&spec, "c")),
            vec![some(q(1, 2), q(1, 1)), some(q(1, 2), q(1, 1))]
        );
        // Past the limit: a state that no elimination reaches keeps its box.
        let n = 8;
        let mut rows = Vec::new();
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    for s in [1, -1] {
                        let mut a = vec![q(0, 1); n];
                        a[i] = q(1, 1);
                        a[j] = q(s, 1);
                        rows.push(LinearRow { a, b: q(1, 1) });
                    }
                }
            }
        }
        assert_eq!(project_onto(rows, 0, n), None);
    }

    /// A `where` set that is an ellipsoid is bounded by its exact extents,
    /// rounded outward; a saddle, a cubic and a state it lacks stay
    /// unbounded.
    #[test]
    fn ellipsoid_where_sets_are_bounded_outward_and_others_are_not() {
        let states: Vec<String> = ["x", "y", "z"].map(String::from).into();
        let parse = |text: &str| {
            let spec = crate::front::parse_spec(
                &format!(
                    "system:\n  name: s\n  states: [x, y, z]\n  dynamics: {{x: -x, y: -y, z: -z}}\nsets:\n  s: {{where: \"{text}\"}}\n"
                ),
                "s.yaml",
            )
            .unwrap();
            let Shape::Where { expr, .. } = &spec.sets[0].shape else {
                panic!("not a where set")
            };
            expr.clone()
        };
        // 2(x - 1)^2 + (x - 1) y + y^2 <= 1/20: A = [[2, 1/2], [1/2, 1]],
        // A⁻¹ = [[4/7, -2/7], [-2/7, 8/7]], centre (1, 0), r² = 1/20.
        let b = ellipsoid_bounds(&parse("2*(x - 1)^2 + (x - 1)*y + y^2 <= 0.05"), &states);
        let centre = [q(1, 1), q(0, 1)];
        for (i, extent2) in [q(4, 140), q(8, 140)].into_iter().enumerate() {
            let (lo, hi) = b[i].clone().unwrap();
            assert_eq!(
                &lo + &hi,
                &centre[i] + &centre[i],
                "symmetric about the centre"
            );
            let reach = &hi - &centre[i];
            assert!(&reach * &reach >= extent2, "outward");
            let gap = to_f64(&reach) - to_f64(&extent2).sqrt();
            assert!((0.0..1e-9).contains(&gap), "tight: {gap}");
        }
        assert_eq!(b[2], None, "z is not in the set's inequality");
        for not_an_ellipsoid in ["x^2 - y^2 <= 1", "x^2 + y^2 + x^3 <= 1", "x + y <= 1"] {
            let b = ellipsoid_bounds(&parse(not_an_ellipsoid), &states);
            assert!(b.iter().all(Option::is_none), "{not_an_ellipsoid}");
        }
        // Empty (r² < 0): the point at its centre.
        let b = ellipsoid_bounds(&parse("x^2 + y^2 + z^2 + 1 <= 0"), &states);
        assert!(b.iter().all(|s| s == &Some((q(0, 1), q(0, 1)))), "{b:?}");
    }
}
