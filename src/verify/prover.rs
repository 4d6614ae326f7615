//! Branch-and-prune over boxes: decides whether a conjunction of atoms
//! `g_k(x) REL 0` has a solution in a box, soundly.
//!
//! * A box is discarded only when some atom is *certainly* false on it
//!   (its outward-rounded enclosure excludes the relation).
//! * Enclosures are the natural interval extension, intersected with the
//!   mean-value form `g(c) + ∇g(X)·(X - c)` (symbolic gradient), and
//!   tightened by monotonicity: where `∂g/∂x_i` has a sign on the box, the
//!   bounds of `g` are taken on the corresponding face.
//! * Linear atoms contract the box (a face `x = c` collapses a dimension).
//! * A counterexample is reported only when proved: either a point at
//!   which every atom certainly holds, or, for one equality `g_e = 0`, two
//!   points of a box on which every other atom certainly holds, with `g_e`
//!   certainly negative at one and positive at the other: by continuity
//!   `g_e` vanishes on the segment between them (intermediate value
//!   theorem), so a real counterexample exists there.
//! * Boxes smaller than δ that are neither discarded nor witnessed are
//!   reported as `unknown`, never as proved.

use crate::exec::function::CompileError;
use crate::exec::interval::Interval;
use crate::exec::tape::Tape;
use crate::model::formula::{Atom, Rel};
use crate::symbolic::expr::{self as sx};
use crate::symbolic::poly;
use crate::symbolic::rational::Rational;
use num_traits::{One, Zero};
use std::collections::HashMap;
use std::ops::{Add, Div, Mul, Neg, Sub};
use std::sync::Arc;
use std::time::Instant;

/// A conjunction of atoms over named variables, compiled for boxes.
#[derive(Clone, Debug)]
pub struct BoxQuery {
    /// Variable names (states, then symbolic inputs).
    pub vars: Vec<String>,
    rels: Vec<Rel>,
    /// Whether each atom's expression is continuous wherever our interval
    /// arithmetic gives it a finite enclosure (false when it contains
    /// `atan2`, whose branch cut is a jump with a finite derivative). Only
    /// continuous atoms use the mean-value form, monotonicity and sign
    /// changes.
    continuous: Vec<bool>,
    values: Tape,
    gradients: Tape,
    linear: Vec<LinearAtom>,
    /// The linear atoms alone are infeasible (decided exactly).
    infeasible: bool,
    /// The search box.
    pub domain: Vec<Interval>,
}

#[derive(Clone, Debug)]
struct LinearAtom {
    coefficients: Vec<(usize, Interval)>,
    /// An enclosure of each coefficient's reciprocal (the whole line where
    /// a coefficient's enclosure holds 0): the contraction multiplies by
    /// it instead of dividing.
    reciprocals: Vec<Interval>,
    constant: Interval,
    rel: Rel,
}

/// Why a counterexample is a counterexample.
#[derive(Clone, Debug, PartialEq)]
pub enum Witness {
    /// Every atom certainly holds at `point`.
    Point,
    /// Every other atom certainly holds on a box containing the segment
    /// `from`..`to`, and the equality's left side changes sign along it;
    /// `point` approximates the root.
    SignChange {
        /// Where the equality's expression is certainly negative.
        from: Vec<f64>,
        /// Where it is certainly positive.
        to: Vec<f64>,
    },
}

/// A proved counterexample.
#[derive(Clone, Debug, PartialEq)]
pub struct Counterexample {
    /// The point (for a sign change, an approximation of the root).
    pub point: Vec<f64>,
    /// The proof.
    pub witness: Witness,
}

/// The prover's answer for one conjunction.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// No solution: the condition holds on the searched box.
    Proved,
    /// A proved solution: the condition fails.
    Counterexample(Counterexample),
    /// Neither within the budget; the reason and an undecided box.
    Unknown(String, Option<Vec<Interval>>),
}

/// What an enclosure `g` of an atom's left side decides of `g rel 0`.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Status {
    /// It holds at every point the enclosure covers.
    True,
    /// It fails at every point.
    False,
    /// Neither is shown.
    Undecided,
}

/// Whether `g rel 0` certainly holds, certainly fails, or neither, for every
/// value in the interval `g`.
pub(crate) fn status(rel: Rel, g: Interval) -> Status {
    let (lo, hi) = (g.lo, g.hi);
    let (t, f) = match rel {
        Rel::Le => (hi <= 0.0, lo > 0.0),
        Rel::Lt => (hi < 0.0, lo >= 0.0),
        Rel::Ge => (lo >= 0.0, hi < 0.0),
        Rel::Gt => (lo > 0.0, hi <= 0.0),
        Rel::Eq => (lo == 0.0 && hi == 0.0, lo > 0.0 || hi < 0.0),
        Rel::Ne => (lo > 0.0 || hi < 0.0, lo == 0.0 && hi == 0.0),
    };
    if f {
        Status::False
    } else if t {
        Status::True
    } else {
        Status::Undecided
    }
}

/// Settings of one search.
#[derive(Clone, Copy, Debug)]
pub struct Budget {
    /// Give up at this instant.
    pub deadline: Instant,
    /// Most boxes examined.
    pub max_boxes: usize,
    /// Boxes whose every side is below this fraction of the domain's are
    /// not split further.
    pub delta: f64,
}

/// What [`BoxQuery`] derives from one atom `l REL r`, independent of the
/// other atoms and of the box: `g = l - r` (expanded when it may be
/// linear), whether it is continuous, its symbolic gradient and, for a
/// linear `g`, its interval and normal forms.
#[derive(Debug)]
struct PreparedAtom {
    g: sx::Expr,
    continuous: bool,
    gradient: Vec<sx::Expr>,
    /// The linear `g` as outward-rounded intervals, for contraction.
    linear_atom: Option<LinearAtom>,
    /// The linear `g` normalised, for [`linear_infeasible`].
    normal: Option<NormalForm>,
}

/// A linear `g = first · (form - value)`, `form`'s first coefficient 1:
/// atoms with equal forms bound the same quantity, so their relations can
/// be compared exactly (normalised once per atom: the divisions are exact
/// rational arithmetic).
#[derive(Debug, PartialEq)]
struct NormalForm {
    form: Vec<(Vec<u32>, Rational)>,
    value: Rational,
    /// Whether `first < 0`: dividing by it flips the relation.
    flipped: bool,
}

/// `p` normalised (see [`NormalForm`]); `None` for a constant.
fn normal_form(p: &poly::Polynomial, n: usize) -> Option<NormalForm> {
    let zero_exp = vec![0u32; n];
    let constant = p.get(&zero_exp).cloned().unwrap_or_else(Rational::zero);
    let terms: Vec<(&Vec<u32>, &Rational)> = p.iter().filter(|(e, _)| **e != zero_exp).collect();
    let first = terms.first()?.1.clone();
    let form = terms
        .iter()
        .enumerate()
        .map(|(k, (e, c))| {
            // `first / first` is 1: no division for it.
            let q = if k == 0 { Rational::one() } else { *c / &first };
            ((*e).clone(), q)
        })
        .collect();
    Some(NormalForm {
        form,
        value: -(constant / &first),
        flipped: first < Rational::zero(),
    })
}

fn prepare(atom: &Atom, vars: &[String]) -> PreparedAtom {
    let (l, rel, r) = atom;
    // Linear atoms (the sets' rows, most atoms of a query) are read
    // directly as `c·x + d`: the general path expands and differentiates
    // with exact rationals, many times slower.
    // `maybe_linear` first: on a nonlinear side (a certificate's `B`)
    // `linear_form` would do exact arithmetic before it gives up.
    if maybe_linear(l)
        && maybe_linear(r)
        && let (Some(a), Some(b)) = (linear_form(l, vars), linear_form(r, vars))
    {
        let (coefficients, constant) = (
            a.0.iter().zip(&b.0).map(|(p, q)| p - q).collect::<Vec<_>>(),
            a.1 - b.1,
        );
        return prepare_linear(&coefficients, &constant, *rel, vars);
    }
    // `l - r`, expanded only when it may be linear: expansion with exact
    // rationals is costly, the enclosures do not need it, and only the
    // linear atoms are read as polynomials.
    let g = match r.as_const() {
        Some(q) if q == &Rational::from_integer(0.into()) => l.clone(),
        _ => sx::sub(l.clone(), r.clone()),
    };
    let g = if maybe_linear(&g) { sx::expand(&g) } else { g };
    let mut continuous = true;
    g.walk(&mut |n| {
        continuous &= !matches!(n, sx::Expr::Call(crate::symbolic::expr::Func::Atan2, _))
    });
    let gradient = vars.iter().map(|v| sx::diff(&g, v)).collect();
    let names: Vec<&str> = vars.iter().map(String::as_str).collect();
    let linear = if maybe_linear(&g) {
        poly::to_polynomial(&g, &names).filter(|p| p.keys().all(|e| e.iter().sum::<u32>() <= 1))
    } else {
        None
    };
    let linear_atom = linear.as_ref().map(|p| linear_atom(p, *rel));
    let normal = linear.as_ref().and_then(|p| normal_form(p, vars.len()));
    PreparedAtom {
        g,
        continuous,
        gradient,
        linear_atom,
        normal,
    }
}

/// The atom `c·x + d REL 0`, prepared.
fn prepare_linear(c: &[Rational], d: &Rational, rel: Rel, vars: &[String]) -> PreparedAtom {
    let n = vars.len();
    let mut p = poly::Polynomial::new();
    for (i, ci) in c.iter().enumerate().filter(|(_, ci)| !ci.is_zero()) {
        let mut e = vec![0u32; n];
        e[i] = 1;
        p.insert(e, ci.clone());
    }
    if !d.is_zero() {
        p.insert(vec![0u32; n], d.clone());
    }
    let g = sx::add(
        std::iter::once(sx::constant(d.clone())).chain(
            c.iter()
                .zip(vars)
                .filter(|(ci, _)| !ci.is_zero())
                .map(|(ci, v)| sx::mul([sx::constant(ci.clone()), sx::var(v)])),
        ),
    );
    PreparedAtom {
        g,
        continuous: true,
        gradient: c.iter().cloned().map(sx::constant).collect(),
        linear_atom: Some(linear_atom(&p, rel)),
        normal: normal_form(&p, n),
    }
}

/// A linear polynomial `p REL 0` as outward-rounded intervals.
fn linear_atom(p: &poly::Polynomial, rel: Rel) -> LinearAtom {
    let mut constant = Interval::point(0.0);
    let mut coefficients = Vec::new();
    for (e, c) in p {
        match e.iter().position(|&x| x == 1) {
            Some(i) => coefficients.push((i, Interval::from_rational(c))),
            None => constant = Interval::from_rational(c),
        }
    }
    let reciprocals = coefficients
        .iter()
        .map(|(_, c)| Interval::point(1.0).div(*c))
        .collect();
    LinearAtom {
        coefficients,
        reciprocals,
        constant,
        rel,
    }
}

/// `e` as `(c, d)` with `e = c·vars + d` exactly, when `e` is built from
/// constants and `vars` by sums and by products with at most one
/// non-constant factor; `None` otherwise (it may still be linear after
/// expansion: the general path decides that).
pub(crate) fn linear_form(e: &sx::Expr, vars: &[String]) -> Option<(Vec<Rational>, Rational)> {
    let n = vars.len();
    match e {
        sx::Expr::Const(q) => Some((vec![Rational::zero(); n], q.clone())),
        sx::Expr::Var(v) => {
            let i = vars.iter().position(|x| **x == **v)?;
            let mut c = vec![Rational::zero(); n];
            c[i] = Rational::from_integer(1.into());
            Some((c, Rational::zero()))
        }
        sx::Expr::Add(xs) => {
            let mut c = vec![Rational::zero(); n];
            let mut d = Rational::zero();
            for x in xs.iter() {
                let (cx, dx) = linear_form(x, vars)?;
                for (a, b) in c.iter_mut().zip(cx) {
                    if !b.is_zero() {
                        *a += b;
                    }
                }
                d += dx;
            }
            Some((c, d))
        }
        sx::Expr::Mul(xs) => {
            let mut k = Rational::from_integer(1.into());
            let mut varying = None;
            for x in xs.iter() {
                match x.as_const() {
                    Some(q) => k *= q,
                    None if varying.is_none() => varying = Some(x),
                    None => return None,
                }
            }
            let (c, d) = match varying {
                Some(x) => linear_form(x, vars)?,
                None => (vec![Rational::zero(); n], Rational::from_integer(1.into())),
            };
            Some((
                c.into_iter()
                    .map(|ci| if ci.is_zero() { ci } else { ci * &k })
                    .collect(),
                d * &k,
            ))
        }
        _ => None,
    }
}

/// Prepared atoms shared by the queries of one verification (the
/// conditions of a certificate repeat most atoms: the working region's
/// rows, the barrier itself), or of many (an online loop's unsafe set is
/// the same at every step): preparing one costs exact rational
/// arithmetic. Safe to share between threads; a race only prepares an
/// atom twice. It holds at most [`ATOM_CACHE_LIMIT`] atoms and starts
/// afresh when full.
#[derive(Debug, Default)]
pub struct AtomCache {
    prepared: std::sync::Mutex<PreparedAtoms>,
}

/// Most atoms an [`AtomCache`] keeps (a few thousand prepared atoms of a
/// planner's certificates are a few megabytes).
pub const ATOM_CACHE_LIMIT: usize = 4096;

/// Prepared atoms by atom and variable order.
type PreparedAtoms = HashMap<(Atom, Vec<String>), Arc<PreparedAtom>>;

impl AtomCache {
    /// The atom's sides prepared; its linear atom's relation is `=`
    /// whatever the atom's (a certificate's `B` appears as `B <= 0`,
    /// `B > 0` and `B = 0`, prepared once).
    fn get(&self, atom: &Atom, vars: &[String]) -> Arc<PreparedAtom> {
        let sides = (atom.0.clone(), Rel::Eq, atom.2.clone());
        let key = (sides, vars.to_vec());
        if let Some(p) = self.lock().get(&key) {
            return p.clone();
        }
        let p = Arc::new(prepare(&key.0, vars));
        let mut prepared = self.lock();
        if prepared.len() >= ATOM_CACHE_LIMIT {
            prepared.clear();
        }
        prepared.insert(key, p.clone());
        p
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, PreparedAtoms> {
        // A panic while holding the lock cannot leave a half-inserted entry.
        self.prepared
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl BoxQuery {
    /// Compiles a conjunction over `vars` within `domain`.
    pub fn new(
        atoms: &[Atom],
        vars: &[String],
        domain: Vec<Interval>,
    ) -> Result<BoxQuery, CompileError> {
        BoxQuery::with_cache(atoms, vars, domain, &AtomCache::default())
    }

    /// [`BoxQuery::new`], taking the atoms' preparation from `cache`.
    pub fn with_cache(
        atoms: &[Atom],
        vars: &[String],
        domain: Vec<Interval>,
        cache: &AtomCache,
    ) -> Result<BoxQuery, CompileError> {
        let prepared: Vec<Arc<PreparedAtom>> = atoms.iter().map(|a| cache.get(a, vars)).collect();
        let rels = atoms.iter().map(|a| a.1).collect();
        let continuous = prepared.iter().map(|p| p.continuous).collect();
        let linear: Vec<LinearAtom> = prepared
            .iter()
            .zip(atoms)
            .filter_map(|(p, (_, rel, _))| {
                let mut a = p.linear_atom.clone()?;
                a.rel = *rel;
                Some(a)
            })
            .collect();
        // A conjunction whose linear atoms already empty the domain (an
        // obstacle far from the working region: most disjuncts of a
        // planner's unsafe condition) needs no tapes and no exact check.
        let mut root = domain.clone();
        if !contract(&linear, &mut root) {
            return Ok(BoxQuery {
                vars: vars.to_vec(),
                rels,
                continuous,
                values: Tape::new(&[], vars)?,
                gradients: Tape::new(&[], vars)?,
                linear,
                infeasible: true,
                domain,
            });
        }
        let gs: Vec<sx::Expr> = prepared.iter().map(|p| p.g.clone()).collect();
        let values = Tape::new(&gs, vars)?;
        let grads: Vec<sx::Expr> = prepared
            .iter()
            .flat_map(|p| p.gradient.iter().cloned())
            .collect();
        let gradients = Tape::new(&grads, vars)?;
        let infeasible = linear_infeasible(&prepared, atoms);
        Ok(BoxQuery {
            vars: vars.to_vec(),
            rels,
            continuous,
            values,
            gradients,
            linear,
            infeasible,
            domain,
        })
    }

    /// Contracts `x` with the linear atoms; `false` if it became empty.
    fn contract(&self, x: &mut [Interval]) -> bool {
        contract(&self.linear, x)
    }

    /// Point evaluation: every atom's status at `p`.
    fn statuses_at(&self, p: &[f64], s: &mut Scratch) -> Vec<Status> {
        let x: Vec<Interval> = p.iter().map(|&v| Interval::point(v)).collect();
        self.values.eval(&x, &mut s.tape, &mut s.out);
        self.rels
            .iter()
            .zip(&s.out)
            .map(|(r, g)| status(*r, *g))
            .collect()
    }

    /// Enclosures of every atom over `x`, as tight as the three forms allow.
    fn enclosures(&self, x: &[Interval], s: &mut Scratch) -> Vec<Interval> {
        self.values.eval(x, &mut s.tape, &mut s.out);
        let mut g: Vec<Interval> = s.out.clone();
        if self
            .rels
            .iter()
            .zip(&g)
            .all(|(r, v)| status(*r, *v) != Status::Undecided)
        {
            return g;
        }
        let n = x.len();
        self.gradients.eval(x, &mut s.tape, &mut s.grad);
        let c: Vec<Interval> = x.iter().map(|v| Interval::point(v.mid())).collect();
        self.values.eval(&c, &mut s.tape, &mut s.out);
        let at_centre = s.out.clone();
        for k in 0..g.len() {
            if status(self.rels[k], g[k]) != Status::Undecided || !self.continuous[k] {
                continue;
            }
            // Mean-value form.
            let mut mv = at_centre[k];
            for i in 0..n {
                mv = mv.add(s.grad[k * n + i].mul(x[i].sub(c[i])));
            }
            if let Some(t) = g[k].intersect(&mv) {
                g[k] = t;
            }
            // Monotonicity: bounds on the faces where the gradient has a sign.
            let mut low = x.to_vec();
            let mut high = x.to_vec();
            let mut any = false;
            for i in 0..n {
                let d = s.grad[k * n + i];
                if d.lo >= 0.0 {
                    low[i] = Interval::point(x[i].lo);
                    high[i] = Interval::point(x[i].hi);
                    any = true;
                } else if d.hi <= 0.0 {
                    low[i] = Interval::point(x[i].hi);
                    high[i] = Interval::point(x[i].lo);
                    any = true;
                }
            }
            if any {
                self.values.eval(&low, &mut s.tape, &mut s.out);
                let lo = s.out[k].lo;
                self.values.eval(&high, &mut s.tape, &mut s.out);
                let hi = s.out[k].hi;
                if let Some(t) = g[k].intersect(&Interval::new(lo, hi)) {
                    g[k] = t;
                }
            }
        }
        g
    }

    /// Searches the domain for a solution.
    pub fn decide(&self, budget: &Budget) -> Outcome {
        if self.infeasible {
            return Outcome::Proved;
        }
        let n = self.domain.len();
        let mut root = self.domain.clone();
        if !self.contract(&mut root) {
            return Outcome::Proved;
        }
        if let Some(i) = root
            .iter()
            .position(|v| !v.lo.is_finite() || !v.hi.is_finite())
        {
            return Outcome::Unknown(
                format!("variable `{}` is unbounded in this query", self.vars[i]),
                None,
            );
        }
        let scale: Vec<f64> = root.iter().map(|v| v.width().max(1e-300)).collect();
        let mut s = Scratch::default();
        let mut stack = vec![root];
        let mut undecided: Option<Vec<Interval>> = None;
        let mut boxes = 0usize;
        while let Some(mut x) = stack.pop() {
            boxes += 1;
            if boxes.is_multiple_of(64) && Instant::now() >= budget.deadline {
                return Outcome::Unknown("timeout".into(), Some(x));
            }
            if boxes > budget.max_boxes {
                return Outcome::Unknown(
                    format!("box budget of {} exhausted", budget.max_boxes),
                    Some(x),
                );
            }
            if !self.contract(&mut x) {
                continue;
            }
            let g = self.enclosures(&x, &mut s);
            let st: Vec<Status> = self
                .rels
                .iter()
                .zip(&g)
                .map(|(r, v)| status(*r, *v))
                .collect();
            if st.contains(&Status::False) {
                continue;
            }
            if st.iter().all(|t| *t == Status::True) {
                let p: Vec<f64> = x.iter().map(Interval::mid).collect();
                return Outcome::Counterexample(Counterexample {
                    point: p,
                    witness: Witness::Point,
                });
            }
            let small = (0..n).all(|i| x[i].width() <= budget.delta * scale[i]);
            if let Some(c) = self.witness(&x, &st, small, &mut s) {
                return Outcome::Counterexample(c);
            }
            if small {
                undecided.get_or_insert(x);
                continue;
            }
            // Bisect the widest side, relative to the domain.
            let i = (0..n)
                .max_by(|&a, &b| (x[a].width() / scale[a]).total_cmp(&(x[b].width() / scale[b])))
                .unwrap();
            let m = x[i].mid();
            let (mut left, mut right) = (x.clone(), x);
            left[i].hi = m;
            right[i].lo = m;
            stack.push(right);
            stack.push(left);
        }
        match undecided {
            None => Outcome::Proved,
            Some(b) => Outcome::Unknown(
                "a box below the resolution δ could not be decided".into(),
                Some(b),
            ),
        }
    }

    /// Tries to prove a counterexample inside `x` from sample points.
    fn witness(
        &self,
        x: &[Interval],
        st: &[Status],
        small: bool,
        s: &mut Scratch,
    ) -> Option<Counterexample> {
        let undecided: Vec<usize> = (0..st.len())
            .filter(|&k| st[k] == Status::Undecided)
            .collect();
        let single_equality = undecided.len() == 1 && self.rels[undecided[0]] == Rel::Eq;
        if !small && !single_equality {
            return None;
        }
        let points = sample_points(x);
        if small {
            for p in &points {
                if self.statuses_at(p, s).iter().all(|t| *t == Status::True) {
                    return Some(Counterexample {
                        point: p.clone(),
                        witness: Witness::Point,
                    });
                }
            }
        }
        // An equality: look for a sign change of its left side between two
        // points whose spanning box keeps every other atom certainly true.
        let eqs: Vec<usize> = (0..st.len()).filter(|&k| self.rels[k] == Rel::Eq).collect();
        if eqs.len() != 1 || undecided.iter().any(|&k| k != eqs[0]) {
            return None;
        }
        let e = eqs[0];
        if !self.continuous[e] {
            return None;
        }
        let mut neg = Vec::new();
        let mut pos = Vec::new();
        for p in &points {
            let xp: Vec<Interval> = p.iter().map(|&v| Interval::point(v)).collect();
            self.values.eval(&xp, &mut s.tape, &mut s.out);
            if s.out[e].hi < 0.0 {
                neg.push(p.clone());
            } else if s.out[e].lo > 0.0 {
                pos.push(p.clone());
            }
        }
        for a in &neg {
            for b in &pos {
                let span: Vec<Interval> = a
                    .iter()
                    .zip(b)
                    .map(|(u, v)| Interval::new(u.min(*v), u.max(*v)))
                    .collect();
                let g = self.enclosures(&span, s);
                // A finite enclosure of the equality's side on the span rules
                // out poles and undefined points: it is continuous there.
                let finite = g[e].lo.is_finite() && g[e].hi.is_finite();
                let ok = finite
                    && (0..g.len()).all(|k| k == e || status(self.rels[k], g[k]) == Status::True);
                if ok {
                    let root = self.bisect_root(a, b, e, s);
                    return Some(Counterexample {
                        point: root,
                        witness: Witness::SignChange {
                            from: a.clone(),
                            to: b.clone(),
                        },
                    });
                }
            }
        }
        None
    }

    /// Approximates the root of atom `e`'s expression on the segment `a..b`.
    fn bisect_root(&self, a: &[f64], b: &[f64], e: usize, s: &mut Scratch) -> Vec<f64> {
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let at = |t: f64| -> Vec<f64> { a.iter().zip(b).map(|(u, v)| u + t * (v - u)).collect() };
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            let xp: Vec<Interval> = at(m).iter().map(|&v| Interval::point(v)).collect();
            self.values.eval(&xp, &mut s.tape, &mut s.out);
            if s.out[e].mid() < 0.0 {
                lo = m;
            } else {
                hi = m;
            }
        }
        at(0.5 * (lo + hi))
    }
}

/// Whether the linear atoms contradict each other, decided exactly: each
/// linear form (normalised so its first coefficient is 1) gets rational
/// lower and upper bounds with strictness, and an empty range refutes the
/// conjunction. This settles queries such as `x < c ∧ x >= c` whatever `c`,
/// which interval arithmetic cannot when `c` is not a float.
/// Whether `e` may be affine: no function calls or powers, and products
/// with at most one non-constant factor (a cheap structural test that
/// spares the polynomial conversion of the nonlinear atoms).
/// Contracts `x` with `linear` (outward-rounded); `false` if it became
/// empty, so that no point of `x` satisfies every atom.
fn contract(linear: &[LinearAtom], x: &mut [Interval]) -> bool {
    for _ in 0..2 {
        let mut changed = false;
        for a in linear {
            // Over the whole box first: an atom that certainly holds on it
            // removes no point (most atoms, deep in a search), and one that
            // certainly fails on it empties it.
            let total = a
                .coefficients
                .iter()
                .fold(a.constant, |sum, (j, cj)| sum.add(cj.mul(x[*j])));
            match status(a.rel, total) {
                Status::True => continue,
                Status::False => return false,
                Status::Undecided => {}
            }
            for (k, (i, ci)) in a.coefficients.iter().enumerate() {
                if a.reciprocals[k] == Interval::ENTIRE {
                    continue;
                }
                // ci * x_i REL -(constant + Σ_{j≠i} c_j x_j)
                let mut rest = a.constant;
                for (m, (j, cj)) in a.coefficients.iter().enumerate() {
                    if m != k {
                        rest = rest.add(cj.mul(x[*j]));
                    }
                }
                // r / c lies in r · [1 / c] for every r and c of the
                // enclosures.
                let bound = rest.neg().mul(a.reciprocals[k]);
                if bound == Interval::ENTIRE {
                    continue;
                }
                let positive = ci.lo > 0.0;
                let (upper, lower) = match (a.rel, positive) {
                    (Rel::Le | Rel::Lt, true) | (Rel::Ge | Rel::Gt, false) => {
                        (Some(bound.hi), None)
                    }
                    (Rel::Ge | Rel::Gt, true) | (Rel::Le | Rel::Lt, false) => {
                        (None, Some(bound.lo))
                    }
                    (Rel::Eq, _) => (Some(bound.hi), Some(bound.lo)),
                    (Rel::Ne, _) => (None, None),
                };
                let mut v = x[*i];
                if let Some(u) = upper {
                    v.hi = v.hi.min(u);
                }
                if let Some(l) = lower {
                    v.lo = v.lo.max(l);
                }
                if v.lo > v.hi {
                    return false;
                }
                changed |= v != x[*i];
                x[*i] = v;
            }
        }
        if !changed {
            break;
        }
    }
    true
}

fn maybe_linear(e: &sx::Expr) -> bool {
    match e {
        sx::Expr::Const(_) | sx::Expr::Var(_) | sx::Expr::Coef(_) => true,
        sx::Expr::Add(xs) => xs.iter().all(maybe_linear),
        sx::Expr::Mul(xs) => {
            let mut varying = xs.iter().filter(|x| x.as_const().is_none());
            match (varying.next(), varying.next()) {
                (None, _) => true,
                (Some(x), None) => maybe_linear(x),
                _ => false,
            }
        }
        sx::Expr::Pow(_) | sx::Expr::Call(..) => false,
    }
}

/// Whether the linear atoms bound one linear form from both sides so that
/// no value is left: decided exactly on their normal forms.
fn linear_infeasible(prepared: &[Arc<PreparedAtom>], atoms: &[Atom]) -> bool {
    use std::collections::BTreeMap;
    type Bound = Option<(Rational, bool)>; // value, strict
    type Form<'a> = &'a [(Vec<u32>, Rational)];
    let mut ranges: BTreeMap<Form<'_>, (Bound, Bound)> = BTreeMap::new();
    for (p, (_, rel, _)) in prepared.iter().zip(atoms) {
        let Some(NormalForm {
            form,
            value,
            flipped,
        }) = &p.normal
        else {
            continue;
        };
        let rel = if *flipped {
            match rel {
                Rel::Le => Rel::Ge,
                Rel::Lt => Rel::Gt,
                Rel::Ge => Rel::Le,
                Rel::Gt => Rel::Lt,
                other => *other,
            }
        } else {
            *rel
        };
        let entry = ranges.entry(form.as_slice()).or_insert((None, None));
        let tighten_hi = |b: &mut Bound, v: &Rational, strict: bool| {
            if b.as_ref()
                .is_none_or(|(w, s)| v < w || (v == w && strict && !s))
            {
                *b = Some((v.clone(), strict));
            }
        };
        let tighten_lo = |b: &mut Bound, v: &Rational, strict: bool| {
            if b.as_ref()
                .is_none_or(|(w, s)| v > w || (v == w && strict && !s))
            {
                *b = Some((v.clone(), strict));
            }
        };
        // form REL value
        match rel {
            Rel::Le => tighten_hi(&mut entry.1, value, false),
            Rel::Lt => tighten_hi(&mut entry.1, value, true),
            Rel::Ge => tighten_lo(&mut entry.0, value, false),
            Rel::Gt => tighten_lo(&mut entry.0, value, true),
            Rel::Eq => {
                tighten_hi(&mut entry.1, value, false);
                tighten_lo(&mut entry.0, value, false);
            }
            Rel::Ne => {}
        }
    }
    ranges.values().any(|(lo, hi)| match (lo, hi) {
        (Some((l, ls)), Some((h, hs))) => l > h || (l == h && (*ls || *hs)),
        _ => false,
    })
}

#[derive(Default)]
struct Scratch {
    tape: Vec<Interval>,
    out: Vec<Interval>,
    grad: Vec<Interval>,
}

/// The centre, the corners (all up to 2^6, else a fixed subset) and the
/// face centres of a box.
fn sample_points(x: &[Interval]) -> Vec<Vec<f64>> {
    let n = x.len();
    let c: Vec<f64> = x.iter().map(Interval::mid).collect();
    let mut out = vec![c.clone()];
    let corners = if n <= 6 { 1usize << n } else { 64 };
    for m in 0..corners {
        let mask = if n <= 6 {
            m as u64
        } else {
            (m as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        };
        out.push(
            (0..n)
                .map(|i| {
                    if (mask >> (i % 64)) & 1 == 1 {
                        x[i].hi
                    } else {
                        x[i].lo
                    }
                })
                .collect(),
        );
    }
    for i in 0..n {
        for end in [x[i].lo, x[i].hi] {
            let mut p = c.clone();
            p[i] = end;
            out.push(p);
        }
    }
    out
}

/// An interval enclosing the exact rational bounds of a search box side.
pub fn side(bounds: &Option<(Rational, Rational)>) -> Interval {
    match bounds {
        Some((lo, hi)) => Interval::from_rational(lo).hull(&Interval::from_rational(hi)),
        None => Interval::ENTIRE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::rational::ratio;

    fn vars() -> Vec<String> {
        vec!["x".into(), "y".into()]
    }

    /// `c·(x, y) + d REL 0` as the contraction reads it.
    fn linear(c: [(i64, i64); 2], d: (i64, i64), rel: Rel) -> LinearAtom {
        let c: Vec<Rational> = c.iter().map(|&(p, q)| ratio(p, q)).collect();
        prepare_linear(&c, &ratio(d.0, d.1), rel, &vars())
            .linear_atom
            .unwrap()
    }

    #[test]
    fn linear_contraction_keeps_every_solution_and_empties_refuted_boxes() {
        let unit = || vec![Interval::new(0.0, 2.0), Interval::new(0.0, 2.0)];
        // 3x + y - 1 <= 0: x <= 1/3 and y <= 1, enclosed outward.
        let mut x = unit();
        assert!(contract(
            &[linear([(3, 1), (1, 1)], (-1, 1), Rel::Le)],
            &mut x
        ));
        assert!(x[0].hi >= 1.0 / 3.0 && x[0].hi < 0.34 && x[0].lo == 0.0);
        assert!(x[1].hi >= 1.0 && x[1].hi < 1.0 + 1e-12);
        // x/7 - y/3 + 1/5 >= 0 contracts y to y <= 3/7 x + 3/5 <= 6/7 + 3/5.
        let mut x = unit();
        assert!(contract(
            &[linear([(1, 7), (-1, 3)], (1, 5), Rel::Ge)],
            &mut x
        ));
        assert!(x[1].hi >= 6.0 / 7.0 + 0.6 && x[1].hi < 6.0 / 7.0 + 0.6 + 1e-12);
        // Certainly true on the box: unchanged.
        let mut x = unit();
        assert!(contract(
            &[linear([(1, 1), (1, 1)], (-5, 1), Rel::Le)],
            &mut x
        ));
        assert_eq!(x, unit());
        // Certainly false on it, and two atoms that contradict each other.
        let mut x = unit();
        assert!(!contract(
            &[linear([(1, 1), (1, 1)], (1, 1), Rel::Le)],
            &mut x
        ));
        let mut x = unit();
        let apart = [
            linear([(1, 1), (0, 1)], (-1, 1), Rel::Ge),
            linear([(1, 1), (1, 1)], (-1, 2), Rel::Le),
        ];
        assert!(!contract(&apart, &mut x));
    }

    #[test]
    fn linear_atoms_read_directly_match_the_expanded_polynomial() {
        let (x, y) = (sx::var("x"), sx::var("y"));
        // 2 (x - 1/3) + 3 y <= 1/7 - y, and -(x) >= 5/4 * (y + 2)
        let atoms: Vec<Atom> = vec![
            (
                sx::add([
                    sx::mul([sx::int(2), sx::sub(x.clone(), sx::constant(ratio(1, 3)))]),
                    sx::mul([sx::int(3), y.clone()]),
                ]),
                Rel::Le,
                sx::sub(sx::constant(ratio(1, 7)), y.clone()),
            ),
            (
                sx::neg(x.clone()),
                Rel::Ge,
                sx::mul([sx::constant(ratio(5, 4)), sx::add([y, sx::int(2)])]),
            ),
        ];
        let names = ["x", "y"];
        for atom in &atoms {
            let p = prepare(atom, &vars());
            let expected =
                poly::to_polynomial(&sx::sub(atom.0.clone(), atom.2.clone()), &names).unwrap();
            assert_eq!(p.normal, normal_form(&expected, names.len()));
            assert!(p.linear_atom.is_some());
            assert_eq!(poly::to_polynomial(&p.g, &names).as_ref(), Some(&expected));
            for (g, v) in p.gradient.iter().zip(names) {
                assert_eq!(*g, sx::expand(&sx::diff(&p.g, v)));
            }
        }
    }

    #[test]
    fn linear_atoms_that_empty_the_domain_prove_at_once_and_others_still_search() {
        let x = sx::var("x");
        let budget = Budget {
            deadline: Instant::now() + std::time::Duration::from_secs(5),
            max_boxes: 100_000,
            delta: 1e-9,
        };
        let domain = vec![Interval::new(0.0, 1.0), Interval::new(0.0, 1.0)];
        let square = (
            sx::pow(x.clone(), sx::int(2)),
            Rel::Le,
            sx::constant(ratio(3, 10)),
        );
        // x >= 5 outside [0, 1]: no solution.
        let far = [(x.clone(), Rel::Ge, sx::int(5)), square.clone()];
        let q = BoxQuery::new(&far, &vars(), domain.clone()).unwrap();
        assert!(q.infeasible);
        assert_eq!(q.decide(&budget), Outcome::Proved);
        // x >= 1/2 and x^2 <= 3/10: solutions in [0.5, 0.547].
        let near = [(x, Rel::Ge, sx::constant(ratio(1, 2))), square];
        let q = BoxQuery::new(&near, &vars(), domain).unwrap();
        match q.decide(&budget) {
            Outcome::Counterexample(c) => assert!(c.point[0] >= 0.5 && c.point[0] <= 0.548),
            other => panic!("expected a counterexample, got {other:?}"),
        }
    }
}
