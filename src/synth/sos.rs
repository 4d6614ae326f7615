//! The sum-of-squares learner: for a polynomial problem, one semidefinite
//! program per decay rate `μ` whose solution is a candidate certificate,
//! solved by the interior-point solver Clarabel.
//!
//! Every certificate condition is "a semialgebraic set is empty": the
//! disjuncts of its negation (see [`crate::model::conditions`]), each a
//! conjunction of set constraints `g_k(x) >= 0`, `e_j(x) = 0` and one
//! condition on `B`. Emptiness follows from a Putinar-style identity
//!
//! ```text
//! q(x) - t = s_0(x) + Σ σ_k(x) g_k(x) + Σ λ_j(x) e_j(x),   s_0, σ_k SOS, t > 0,
//! ```
//!
//! with `q = -B` (init), `q = B` (unsafe, boundary) or `q = -(∇B·f + μB)`
//! (flow: where `B = 0` this is `-∇B·f`, so a constant multiplier `μ` of
//! the equality `B = 0` keeps the program linear in `B`'s coefficients).
//! Strict set constraints are read as non-strict and `≠` constraints are
//! dropped: both enlarge the set, so an identity for the enlarged set still
//! shows the original one empty.
//!
//! Two solves per rate: the largest common margin `t`, then, keeping a
//! quarter of it, the largest mean of `B` over the region's bounding box
//! (the tightest reach set `{B <= 0}`, as the LP learner's objective), with
//! `|b_i| <= 1` on the coefficients in scaled coordinates (`y = (x - c) / h`,
//! every variable over about `[-1, 1]`). Its answer is floating point and
//! nothing of it is trusted: the caller hands the coefficients to the sound
//! verifier like any other candidate.
//!
//! A program whose PSD blocks would not be solved in the time left is
//! solved with its large blocks scaled diagonally dominant (see
//! [`SosProgram::with_sdd`]): one solve per rate (the widest margin), and
//! the rate 0 last.

use crate::ir::{Mode, Problem, Spec};
use crate::model::BarrierModel;
use crate::model::conditions::{ConditionKind, conditions};
use crate::model::formula::{Atom, Rel, bounding_box};
use crate::symbolic::expr::{self as sx, Expr};
use crate::symbolic::poly::{
    Polynomial, affine_substitute, basis_size, graded_lex_basis, monomial_product, to_polynomial,
};
use crate::symbolic::rational::{Rational, rational_from_f64, to_f64};
use crate::verify::sdp::{Builder, Lin, MAX_COLUMNS, Poly, SdpError, degree, least_columns};
use num_traits::Zero;
use std::collections::BTreeMap;
use std::time::Instant;

/// The fraction of the largest margin the second solve keeps while it
/// maximises the mean of `B` (the tightest reach set).
const KEPT_MARGIN: f64 = 0.25;

/// Smallest margin accepted as a candidate: below it the identity is
/// within the solver's tolerances of failing.
const MIN_MARGIN: f64 = 1e-6;

/// Why the SOS learner offers no candidate.
#[derive(Clone, Debug, PartialEq)]
pub enum SosFailure {
    /// The problem is outside the route (a condition that is not
    /// polynomial, a condition form it does not handle).
    NotApplicable(String),
    /// The program was solved and has no positive margin, or the solver
    /// stopped (its status is given).
    NoCandidate(String),
    /// The program was solved; its best margin is not positive.
    NoMargin(f64),
    /// The program is larger than the solver is given (at every rate).
    TooLarge(usize),
    /// The solve would not end within the time left: its estimate and the
    /// seconds left.
    TooSlow(f64, f64),
    /// The time ran out while the program was being built (the exact
    /// expansion of many large Lie derivatives): the monomials done, of
    /// how many.
    OutOfTime(usize, usize),
}

impl From<SdpError> for SosFailure {
    fn from(e: SdpError) -> Self {
        match e {
            SdpError::TooLarge(n) => SosFailure::TooLarge(n),
            SdpError::TooSlow(estimate, left) => SosFailure::TooSlow(estimate, left),
            SdpError::Failed(why) => SosFailure::NoCandidate(why),
        }
    }
}

impl std::fmt::Display for SosFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SosFailure::NotApplicable(why) => write!(f, "the SOS route does not apply: {why}"),
            SosFailure::NoCandidate(why) => write!(f, "the SOS program has no candidate: {why}"),
            SosFailure::NoMargin(m) => write!(
                f,
                "the SOS program has no candidate: the best margin is {m:.2e}"
            ),
            SosFailure::TooSlow(estimate, left) => write!(
                f,
                "the SOS program would take about {estimate:.0} s, and {left:.1} s are left (a lower degree or fewer states keep it smaller)"
            ),
            SosFailure::TooLarge(n) => write!(
                f,
                "the SOS program has {n} unknowns, more than {MAX_COLUMNS} (a lower degree keeps it smaller)"
            ),
            SosFailure::OutOfTime(done, of) => write!(
                f,
                "the time ran out while the SOS program was built ({done} of {of} Lie derivatives expanded)"
            ),
        }
    }
}

/// The multiplier of `B` in the flow identities `-(∇B·f + λB) - t`.
enum Rate<'a> {
    /// A constant decay rate `μ`.
    Constant(f64),
    /// A polynomial `λ(y)` in the scaled variables.
    Polynomial(&'a [(Vec<u32>, f64)]),
    /// No identity that involves `∇B·f` at all (the margin of those on
    /// `B` alone).
    Omitted,
}

/// Rounds of [`SosProgram::solve_alternating`] at most.
const ALTERNATION_ROUNDS: usize = 20;

/// A round of [`SosProgram::solve_alternating`] that raises the flow
/// margin by less than this fraction of it (or of `1e-3`) ends the search.
const ALTERNATION_GAIN: f64 = 1e-3;

/// Bound on each coefficient of the multiplier `λ(y)` (scaled variables,
/// where `B`'s coefficients are at most 1).
const MULTIPLIER_BOUND: f64 = 100.0;

/// What a disjunct asks of the unknown barrier.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Target {
    /// `-B >= t` on the set.
    NegB,
    /// `B >= t` on the set.
    PosB,
    /// `-(∇B·f + μB) >= t` on the set (the set lies in `B = 0`).
    Flow,
    /// `-∇B·f >= t` on the set.
    NegL,
}

/// One disjunct: set constraints and what it asks of `B`.
struct Piece {
    target: Target,
    inequalities: Vec<Poly>,
    /// Products of the inequalities that bound one variable on both sides
    /// (see [`interval_products`]), added at the strengthened order, and at
    /// every order where `products_always` says so.
    products: Vec<Poly>,
    /// Whether `products` are constraints at every order: on X0 in closed
    /// mode (see [`SosProgram::inequalities`]).
    products_always: bool,
    equalities: Vec<Poly>,
}

/// The SOS program of one problem on one working region, built once and
/// solved for each decay rate.
pub struct SosProgram {
    /// Number of variables (states, then symbolic inputs).
    vars: usize,
    /// Template monomials over all variables (the scaled basis).
    basis: Vec<Vec<u32>>,
    /// Lie derivative of each scaled basis monomial, in scaled variables.
    lie: Vec<Poly>,
    pieces: Vec<Piece>,
    /// Mean of each scaled basis monomial over `[-1, 1]^n`.
    means: Vec<f64>,
    /// Column `i`: scaled monomial `i` in the template's own basis.
    to_original: Vec<Vec<f64>>,
    /// Degree added to every identity above the least its terms need (see
    /// [`SosProgram::with_order`]).
    extra: u32,
    /// The least degree of every identity before `extra` (see
    /// [`SosProgram::strengthened`]).
    least_degree: u32,
    /// Whether the pieces' interval products are constraints too (see
    /// [`SosProgram::strengthened`]).
    strengthened: bool,
    /// Gram blocks of this side or more are scaled diagonally dominant
    /// (see [`SosProgram::with_sdd`]).
    sdd_from: usize,
}

/// The names `B` and `∇B·f` stand under in the condition formulas this
/// learner reads (not names a spec can declare).
const B_NAME: &str = "\u{1}B";
const L_NAME: &str = "\u{1}L";

impl SosProgram {
    /// The program of `problem` (its region, sets and mode as given: the
    /// problem the verifier will be asked about) for the model `model`,
    /// built by `deadline`.
    pub fn new(
        spec: &Spec,
        problem: &Problem,
        model: &BarrierModel,
        deadline: Instant,
    ) -> Result<Self, SosFailure> {
        if !model.is_polynomial() {
            return Err(SosFailure::NotApplicable(
                "the vector field is not polynomial".into(),
            ));
        }
        let mut names: Vec<String> = spec.states.clone();
        names.extend(model.symbolic_inputs.iter().map(|s| s.name.clone()));
        let n = names.len();
        let vars: Vec<&str> = names.iter().map(String::as_str).collect();
        let field = model
            .field
            .iter()
            .map(|f| to_polynomial(f, &vars))
            .collect::<Option<Vec<Polynomial>>>()
            .ok_or_else(|| {
                SosFailure::NotApplicable("the vector field is not polynomial".into())
            })?;
        // The flow identity's `s_0` alone bounds the program's size: one
        // the solver is not given is refused before anything is built (a
        // large template's change of basis alone takes seconds).
        let field_degree = field
            .iter()
            .filter_map(|p| p.keys().map(|e| e.iter().sum::<u32>()).max())
            .max()
            .unwrap_or(1)
            .max(1);
        let template = &spec.templates[problem.template];
        let side = basis_size(n, (template.degree + field_degree - 1).div_ceil(2));
        let least = least_columns(side, seconds_left(deadline)?);
        if least > MAX_COLUMNS {
            return Err(SosFailure::TooLarge(least));
        }
        let scale = scaling(spec, problem, model);
        let to_scaled = |e: &Expr| scaled_polynomial(e, &names, &scale);
        // The scaled basis: m_k((x - c) / h), which spans the template's
        // polynomials (templates are graded bases, closed under affine maps).
        let matrix = template.affine_matrix(&scaled_map(template, &scale));
        let basis = full_basis(template, n);
        let velocity = scaled_velocity(&names, &scale, &model.states, &field);
        let lie = scaled_lie_derivatives(&basis, &velocity, deadline)?;
        let b = sx::var(B_NAME);
        let l = sx::var(L_NAME);
        let mut pieces = Vec::new();
        for condition in conditions(spec, problem, model, &b, &l) {
            let Some(dnf) = condition.query.dnf() else {
                return Err(SosFailure::NotApplicable(format!(
                    "the {} condition has too many cases",
                    condition.kind.name()
                )));
            };
            for atoms in dnf {
                if let Some(mut piece) = piece_of(&atoms, &to_scaled).map_err(|why| {
                    SosFailure::NotApplicable(format!("{} condition: {why}", condition.kind.name()))
                })? {
                    // A region's faces are its most numerous pieces (98 for
                    // an octagon in 7 states), and a positive `B` on a face
                    // needed no products: there they only cost.
                    if condition.kind == ConditionKind::Boundary {
                        piece.products.clear();
                    }
                    piece.products_always =
                        problem.mode == Mode::Closed && piece.target == Target::NegB;
                    pieces.push(piece);
                }
            }
        }
        let means = basis.iter().map(|e| box_mean(e)).collect();
        let to_original = matrix
            .iter()
            .map(|row| row.iter().map(to_f64).collect())
            .collect();
        Ok(SosProgram {
            vars: n,
            basis,
            lie,
            pieces,
            means,
            to_original,
            extra: 0,
            least_degree: 0,
            strengthened: false,
            sdd_from: usize::MAX,
        })
    }

    /// The same program with every identity's degree raised by `extra`
    /// (even): multipliers of higher degree, a stronger (and larger)
    /// relaxation. At the least degree the multipliers of linear
    /// constraints under a quadratic `B` are constants (the S-procedure),
    /// too weak for the closed-mode problems; two more degrees certify them.
    pub fn with_order(mut self, extra: u32) -> SosProgram {
        self.extra = extra;
        self.strengthened = false;
        self.least_degree = 0;
        self
    }

    /// The same program at the strengthened order: every identity has the
    /// degree of the largest (the flow identity's, under a nonlinear
    /// field), and each variable bounded on both sides by a piece's affine
    /// rows gets their product as one more constraint (see
    /// [`interval_products`]). The identities on `B` alone get the
    /// multipliers two more degrees give them, while the flow identity,
    /// the program's largest block, keeps its own size: under a cubic
    /// field in 4 states with a quadratic `B` that block has side 15
    /// instead of 35. The products cost a small block per variable (in 7
    /// states, with the octagon's pieces, they tripled the least order's
    /// time, so below this order only the pieces on `-B` have them).
    pub fn strengthened(mut self) -> SosProgram {
        self.extra = 0;
        self.strengthened = true;
        self.least_degree = self.common_degree();
        self
    }

    /// A piece's inequalities at this order: with the products of its
    /// intervals when strengthened, and at every order on X0 in closed
    /// mode. There they cost a constant multiplier each at the least order
    /// under a quadratic `B`, and without them no convex `B` is proved
    /// negative on a box (the `-y_i^2` that a concave `-B` needs has no
    /// other source), while in closed mode every quadratic `B` is convex
    /// (a component of `{B <= 0}` that stays off Xb's boundary is bounded,
    /// and only a positive definite quadratic part has bounded ones). So
    /// closed mode on a box X0 had no candidate below the orders that raise
    /// every identity, which are over the program's size limit in 8 states
    /// (`bench scale`'s cyclic system: 75,451 and 159,631 unknowns; with
    /// the products the least order certifies it in 1 s). In
    /// working-region mode `B` need not be convex, and the products there
    /// changed the least order's candidates (Laub-Loomis lost its degree-2
    /// horizon certificate to an unproved flow condition).
    fn inequalities(&self, piece: &Piece) -> Vec<Poly> {
        let mut all = piece.inequalities.clone();
        if self.strengthened || piece.products_always {
            all.extend(piece.products.iter().cloned());
        }
        all
    }

    /// The largest least degree of the program's identities (even).
    fn common_degree(&self) -> u32 {
        self.least_degrees().max().unwrap_or(0)
    }

    /// Whether [`SosProgram::strengthened`] raises some identity's degree:
    /// the identities' least degrees differ (a nonlinear field's flow
    /// identity above those on `B` alone). Where they do not (a linear
    /// field), its products alone were tried and only cost time: FOSSIL's
    /// `hi_ord` chains in closed mode took twice as long, certified as
    /// before.
    pub fn can_strengthen(&self) -> bool {
        let common = self.common_degree();
        self.least_degrees().any(|d| d < common)
    }

    /// Each identity's least degree (even): that of `∇B·f` or `B` and of
    /// its set constraints.
    fn least_degrees(&self) -> impl Iterator<Item = u32> + '_ {
        let (b, l) = (self.b_degree(), self.lie_degree());
        self.pieces.iter().map(move |piece| {
            let q = match piece.target {
                Target::NegB | Target::PosB => b,
                Target::Flow | Target::NegL => l,
            };
            let sets = piece.inequalities.iter().chain(&piece.equalities);
            let top = sets.map(|g| degree(g)).max().unwrap_or(0).max(q);
            top + top % 2
        })
    }

    /// The degree of `∇B·f`, at least `B`'s: a flow identity's terms.
    fn lie_degree(&self) -> u32 {
        let lie = self.lie.iter().map(|p| degree(p)).max().unwrap_or(0);
        lie.max(self.b_degree())
    }

    /// The template's degree.
    fn b_degree(&self) -> u32 {
        self.basis
            .iter()
            .map(|e| e.iter().sum::<u32>())
            .max()
            .unwrap_or(0)
    }

    /// The same program with Gram blocks of side `from` or more scaled
    /// diagonally dominant: a smaller cone than the PSD one (some
    /// certificates are lost) whose solve grows far slower with the
    /// blocks' size; for programs whose PSD form would not end in time.
    pub fn with_sdd(mut self, from: usize) -> SosProgram {
        self.sdd_from = from;
        self
    }

    /// Whether some Gram blocks are scaled diagonally dominant.
    pub fn is_sdd(&self) -> bool {
        self.sdd_from != usize::MAX
    }

    /// The program's constraints with `rate` the multiplier of `B` in the
    /// flow identities: one identity per disjunct, `|b_i| <= 1` and
    /// `t <= 1` (column `nb` is `t`). With `split`, the margin `t` is the
    /// flow identities' alone, and the identities on `B` alone (init,
    /// unsafe, boundary) keep a margin of at least `split` of their own
    /// (column `nb + 1`): [`SosProgram::solve_alternating`]'s step for `B`,
    /// whose flow margin may be negative while the others fix the scale.
    fn program(&self, rate: &Rate<'_>, split: Option<f64>) -> Builder {
        let nb = self.basis.len();
        let mut p = Builder::new(nb + 1 + usize::from(split.is_some()));
        p.extra = self.extra;
        p.least_degree = self.least_degree;
        p.sdd_from = self.sdd_from;
        let t = nb;
        let s = if split.is_some() { nb + 1 } else { t };
        let b_poly: Vec<(Vec<u32>, Lin)> = self
            .basis
            .iter()
            .enumerate()
            .map(|(i, e)| (e.clone(), vec![(i, 1.0)]))
            .collect();
        let l_poly = |scale: f64| -> Vec<(Vec<u32>, Lin)> {
            let mut acc: BTreeMap<Vec<u32>, Lin> = BTreeMap::new();
            for (i, li) in self.lie.iter().enumerate() {
                for (e, c) in li {
                    acc.entry(e.clone()).or_default().push((i, scale * c));
                }
            }
            acc.into_iter().collect()
        };
        for piece in &self.pieces {
            if matches!(rate, Rate::Omitted) && matches!(piece.target, Target::Flow | Target::NegL)
            {
                continue;
            }
            // q(y) with coefficients linear in b, less its margin.
            let (mut q, margin): (Vec<(Vec<u32>, Lin)>, usize) = match piece.target {
                Target::NegB => (negate(&b_poly), s),
                Target::PosB => (b_poly.clone(), s),
                Target::NegL => (l_poly(-1.0), t),
                Target::Flow => {
                    let mut q = l_poly(-1.0);
                    match rate {
                        Rate::Constant(mu) => q.extend(b_poly.iter().map(|(e, lin)| {
                            (e.clone(), lin.iter().map(|&(i, c)| (i, -mu * c)).collect())
                        })),
                        Rate::Omitted => {}
                        Rate::Polynomial(lambda) => {
                            for (i, m) in self.basis.iter().enumerate() {
                                q.extend(
                                    lambda
                                        .iter()
                                        .map(|(e, c)| (monomial_product(e, m), vec![(i, -c)])),
                                );
                            }
                        }
                    }
                    (q, t)
                }
            };
            q.push((vec![0; self.vars], vec![(margin, -1.0)]));
            p.identity(self.vars, q, &self.inequalities(piece), &piece.equalities);
        }
        for i in 0..nb {
            p.nonnegative(vec![(i, -1.0)], 1.0);
            p.nonnegative(vec![(i, 1.0)], 1.0);
        }
        p.nonnegative(vec![(t, -1.0)], 1.0);
        if let Some(least) = split {
            p.nonnegative(vec![(s, 1.0)], -least);
            p.nonnegative(vec![(s, -1.0)], 1.0);
        }
        p
    }

    /// The flow identities for the fixed scaled barrier `b`, whose unknown
    /// is the multiplier `λ(y)` of `B` (its coefficients over
    /// `monomials`, the first columns), then the margin `t`, then a column
    /// held at 1 (the constant terms of `-∇B·f`): the step for `λ` of
    /// [`SosProgram::solve_alternating`].
    fn multiplier_program(&self, b: &[f64], monomials: &[Vec<u32>]) -> Builder {
        let nl = monomials.len();
        let (t, one) = (nl, nl + 1);
        let mut p = Builder::new(nl + 2);
        p.extra = self.extra;
        p.least_degree = self.least_degree;
        p.sdd_from = self.sdd_from;
        let b_poly = self.scaled_barrier(b);
        let mut minus_l: BTreeMap<Vec<u32>, f64> = BTreeMap::new();
        for (li, bi) in self.lie.iter().zip(b) {
            for (e, c) in li {
                *minus_l.entry(e.clone()).or_default() -= bi * c;
            }
        }
        for piece in self.pieces.iter().filter(|p| p.target == Target::Flow) {
            let mut q: Vec<(Vec<u32>, Lin)> = minus_l
                .iter()
                .map(|(e, c)| (e.clone(), vec![(one, *c)]))
                .collect();
            for (k, z) in monomials.iter().enumerate() {
                q.extend(
                    b_poly
                        .iter()
                        .map(|(e, c)| (monomial_product(e, z), vec![(k, -c)])),
                );
            }
            q.push((vec![0; self.vars], vec![(t, -1.0)]));
            p.identity(self.vars, q, &self.inequalities(piece), &piece.equalities);
        }
        for k in 0..nl {
            p.nonnegative(vec![(k, -1.0)], MULTIPLIER_BOUND);
            p.nonnegative(vec![(k, 1.0)], MULTIPLIER_BOUND);
        }
        p.nonnegative(vec![(t, -1.0)], 1.0);
        p.nonnegative(vec![(one, 1.0)], -1.0);
        p.nonnegative(vec![(one, -1.0)], 1.0);
        p
    }

    /// `Σ b_i y^(e_i)`: the scaled barrier of coefficients `b`.
    fn scaled_barrier(&self, b: &[f64]) -> Poly {
        self.basis
            .iter()
            .zip(b)
            .filter(|(_, c)| **c != 0.0)
            .map(|(e, c)| (e.clone(), *c))
            .collect()
    }

    /// The degree of the multiplier `λ(y)` of `B` in a flow identity: what
    /// keeps `λB` within the identity's degree (that of `∇B·f`, made even,
    /// raised by the relaxation order). For a linear field at the least
    /// order it is 0, the constant rate.
    pub fn multiplier_degree(&self) -> u32 {
        let top = self.lie_degree();
        ((top + top % 2).max(self.least_degree) + self.extra).saturating_sub(self.b_degree())
    }

    /// Whether the program has a flow identity (one with a multiplier of
    /// `B` to search for).
    pub fn has_flow(&self) -> bool {
        self.pieces.iter().any(|p| p.target == Target::Flow)
    }

    /// The SOS program with a state-dependent multiplier of `B` in the flow
    /// identities, `-(∇B·f + λ(y)B) - t` SOS on Xb, in place of the constant
    /// rate `μ`: bilinear in `(B, λ)`, solved by alternation from
    /// `λ = mu`. The identities on `B` alone keep a quarter of their widest
    /// margin (which fixes `B`'s scale); each step keeps the previous
    /// step's solution feasible, so the flow margin never falls. Every
    /// round whose flow margin is positive offers its `B` (in the
    /// template's basis) to `accept`, which ends the search by returning
    /// `true`; the search also ends when the margin stops growing, after
    /// [`ALTERNATION_ROUNDS`] rounds, or at `deadline`.
    ///
    /// Why a multiplier that varies: the identity asks `-(∇B·f + μB) > 0`
    /// on all of Xb, not only where `B = 0`. At a rest point `p` of the
    /// flow in Xb, `∇B·f = 0`, so `μB(p) < 0`: one constant `μ > 0` needs
    /// every rest point in Xb inside `{B < 0}`. A region that also holds a
    /// rest point the invariant must leave out (a saddle or an unstable
    /// node past which trajectories escape, as in a bistable system on
    /// its declared domain) needs `μ > 0` at one and `μ < 0` at the other;
    /// `λ` can change sign across Xb.
    /// Returns the best flow margin reached.
    pub fn solve_alternating(
        &self,
        mu: f64,
        deadline: Instant,
        accept: &mut dyn FnMut(Vec<f64>, f64) -> bool,
    ) -> Result<f64, SosFailure> {
        if !self.has_flow() {
            return Err(SosFailure::NotApplicable("no flow condition".into()));
        }
        let nb = self.basis.len();
        // The widest margin of the identities on B alone.
        let p = self.program(&Rate::Omitted, None);
        let widest = p.maximise(nb, seconds_left(deadline)?)?[nb];
        if widest.is_nan() || widest <= MIN_MARGIN {
            return Err(SosFailure::NoMargin(widest));
        }
        let least = KEPT_MARGIN * widest;
        let monomials = graded_lex_basis(self.vars, self.multiplier_degree());
        let mut lambda: Poly = vec![(vec![0; self.vars], mu)];
        let mut best = f64::NEG_INFINITY;
        for _ in 0..ALTERNATION_ROUNDS {
            // B for the current λ.
            let p = self.program(&Rate::Polynomial(&lambda), Some(least));
            let x = p.maximise(nb, seconds_left(deadline)?)?;
            let (b, margin) = (x[..nb].to_vec(), x[nb]);
            if margin > MIN_MARGIN && accept(self.original(&b), margin) {
                return Ok(margin);
            }
            // λ for that B.
            let p = self.multiplier_program(&b, &monomials);
            let y = p.maximise(monomials.len(), seconds_left(deadline)?)?;
            let grown = y[monomials.len()];
            lambda = monomials
                .iter()
                .zip(&y)
                .filter(|(_, c)| **c != 0.0)
                .map(|(e, c)| (e.clone(), *c))
                .collect();
            // The round's gain, against the last round's best.
            let stalled = grown - best < ALTERNATION_GAIN * grown.abs().max(1e-3);
            best = best.max(margin).max(grown);
            if stalled {
                break;
            }
        }
        Err(SosFailure::NoMargin(best))
    }

    /// Solves the program with decay rate `mu` (per unit of time, as in
    /// the LP learner's flow rows) by `deadline`: the candidate's
    /// coefficients in the template's own basis and its margin.
    pub fn solve(&self, mu: f64, deadline: Instant) -> Result<(Vec<f64>, f64), SosFailure> {
        let nb = self.basis.len();
        let t = nb;
        // First the largest margin, then the tightest reach set that keeps
        // a quarter of it: the same program, one row more.
        let program = self.program(&Rate::Constant(mu), None);
        let widest = program.clone().maximise(t, seconds_left(deadline)?)?;
        let margin = widest[t];
        if margin.is_nan() || margin <= MIN_MARGIN {
            let margin = if margin.is_nan() {
                f64::NEG_INFINITY
            } else {
                margin
            };
            return Err(SosFailure::NoMargin(margin));
        }
        // An SDD program is one whose solves take seconds: the widest
        // margin is the candidate (the surest to verify), without a second
        // solve for a tighter reach set (on the 6-D quartic that solve's
        // candidate was not proved in the time left; the widest one was).
        if self.is_sdd() {
            return Ok((self.original(&widest[..nb]), margin));
        }
        let mut p = program;
        p.nonnegative(vec![(t, 1.0)], -KEPT_MARGIN * margin);
        let mut objective = vec![0.0; p.columns];
        for (i, m) in self.means.iter().enumerate() {
            objective[i] = -m;
        }
        let x = match p.solve(objective, seconds_left(deadline)?) {
            Ok(x) if x[t] >= 0.5 * KEPT_MARGIN * margin => x,
            _ => widest,
        };
        Ok((self.original(&x[..nb]), x[t]))
    }

    /// Scaled-basis coefficients `b` in the template's basis, shortened.
    fn original(&self, b: &[f64]) -> Vec<f64> {
        let a: Vec<f64> = self
            .to_original
            .iter()
            .map(|row| row.iter().zip(b).map(|(m, v)| m * v).sum())
            .collect();
        short_coefficients(&a)
    }
}

/// `e` as a polynomial in the scaled variables `y` (`x = c + h y`, one
/// `(c, h)` of `scale` per name of `names`), rounded to `f64` after the
/// exact expansion; `None` if it is not polynomial.
fn scaled_polynomial(e: &Expr, names: &[String], scale: &[(Rational, Rational)]) -> Option<Poly> {
    let e = e.substitute(&|name| {
        let i = names.iter().position(|v| v == name)?;
        let (c, h) = &scale[i];
        Some(sx::add([
            sx::constant(c.clone()),
            sx::mul([sx::constant(h.clone()), sx::var(name)]),
        ]))
    });
    let vars: Vec<&str> = names.iter().map(String::as_str).collect();
    to_polynomial(&e, &vars).map(|p| {
        p.into_iter()
            .map(|(k, v)| (k, to_f64(&v)))
            .filter(|(_, v)| *v != 0.0)
            .collect()
    })
}

/// The change of each template state to its scaled one, `y = x / h - c / h`,
/// as `(1 / h, -c / h)` (see [`crate::ir::Template::affine_matrix`]).
fn scaled_map(
    template: &crate::ir::Template,
    scale: &[(Rational, Rational)],
) -> Vec<(Rational, Rational)> {
    template
        .states
        .iter()
        .map(|&j| {
            let (c, h) = &scale[j];
            let inv = Rational::from_integer(1.into()) / h;
            (inv.clone(), -(c * &inv))
        })
        .collect()
}

/// The template's exponents over all `n` variables of the program.
fn full_basis(template: &crate::ir::Template, n: usize) -> Vec<Vec<u32>> {
    template
        .basis
        .iter()
        .map(|e| {
            let mut full = vec![0u32; n];
            for (k, &j) in template.states.iter().enumerate() {
                full[j] = e[k];
            }
            full
        })
        .collect()
}

/// The scaled field: for each state `x_i` (of `states`, its polynomial
/// right-hand side in `field`), its index among `names` and
/// `ẏ_i = f_i(c + h y) / h_i` in the scaled variables (`x = c + h y`,
/// `scale`: one `(c, h)` per name of `names`), exactly.
fn scaled_velocity(
    names: &[String],
    scale: &[(Rational, Rational)],
    states: &[String],
    field: &[Polynomial],
) -> Vec<(usize, Polynomial)> {
    states
        .iter()
        .zip(field)
        .filter_map(|(state, f)| {
            // The program's names start with the spec's states.
            let j = names.iter().position(|v| v == state)?;
            let inverse = Rational::from_integer(1.into()) / &scale[j].1;
            let mut v = affine_substitute(f, scale);
            for c in v.values_mut() {
                *c *= &inverse;
            }
            Some((j, v))
        })
        .collect()
}

/// The Lie derivative of each scaled basis monomial `y^e` as a polynomial
/// in `y`, from the scaled field `velocity` ([`scaled_velocity`]):
/// `d/dt y^e = Σ_i e_i y^(e - u_i) ẏ_i`. The field is moved to the scaled
/// variables once and each derivative is a sum of its shifted copies,
/// exactly; expanding each monomial's Lie derivative on its own took
/// seconds for a sextic template in 4 states. Held inputs are constant
/// (`ẏ = 0`).
fn scaled_lie_derivatives(
    basis: &[Vec<u32>],
    velocity: &[(usize, Polynomial)],
    deadline: Instant,
) -> Result<Vec<Poly>, SosFailure> {
    let mut lie = Vec::with_capacity(basis.len());
    for (k, e) in basis.iter().enumerate() {
        if Instant::now() >= deadline {
            return Err(SosFailure::OutOfTime(k, basis.len()));
        }
        let mut acc = Polynomial::new();
        for (j, v) in velocity {
            if e[*j] == 0 {
                continue;
            }
            let mut shift = e.clone();
            shift[*j] -= 1;
            let power = Rational::from_integer(e[*j].into());
            for (m, c) in v {
                let entry = acc
                    .entry(monomial_product(m, &shift))
                    .or_insert_with(Rational::zero);
                *entry += c * &power;
            }
        }
        lie.push(
            acc.into_iter()
                .map(|(m, c)| (m, to_f64(&c)))
                .filter(|(_, c)| *c != 0.0)
                .collect(),
        );
    }
    Ok(lie)
}

/// Seconds to `deadline`, or out of time.
fn seconds_left(deadline: Instant) -> Result<f64, SosFailure> {
    let left = deadline
        .saturating_duration_since(Instant::now())
        .as_secs_f64();
    if left <= 0.0 {
        return Err(SosFailure::NoCandidate("out of time".into()));
    }
    Ok(left)
}

/// Bits kept below the largest coefficient by [`short_coefficients`].
const COEFFICIENT_BITS: i32 = 30;

/// `a` scaled to `max |a_i| = 1` (every condition is invariant under a
/// positive scale) and rounded to multiples of `2^-30`: the solver's noise
/// (`1e-17` where the answer is zero) becomes an exact zero, and every
/// coefficient is a short binary fraction, printable in the spec grammar.
/// The margin `t` of the program leaves room for the rounding; the verifier
/// decides either way.
fn short_coefficients(a: &[f64]) -> Vec<f64> {
    let top = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(top.is_finite() && top > 0.0) {
        return a.to_vec();
    }
    let unit = 2f64.powi(-COEFFICIENT_BITS);
    a.iter().map(|v| (v / top / unit).round() * unit).collect()
}

/// Centre and half-width per variable (exact short binary fractions): the
/// region's bounding box for states, `[0, T]` for a time axis, the family
/// interval for a symbolic input; `[-1, 1]` where none is known.
fn scaling(spec: &Spec, problem: &Problem, model: &BarrierModel) -> Vec<(Rational, Rational)> {
    let bbox = bounding_box(spec, problem.region());
    let mut ranges: Vec<Option<(f64, f64)>> = bbox
        .iter()
        .map(|b| b.as_ref().map(|(lo, hi)| (to_f64(lo), to_f64(hi))))
        .collect();
    if let Some(axis) = &problem.time {
        ranges[axis.state] = Some((0.0, to_f64(&axis.horizon)));
    }
    ranges.extend(
        model
            .symbolic_inputs
            .iter()
            .map(|s| s.range.as_ref().map(|(lo, hi)| (to_f64(lo), to_f64(hi)))),
    );
    ranges
        .into_iter()
        .map(|r| {
            let (lo, hi) = r
                .filter(|(lo, hi)| lo.is_finite() && hi.is_finite() && hi > lo)
                .unwrap_or((-1.0, 1.0));
            // As the LP learner's scaled basis rounds them.
            let half = super::short(0.5 * (hi - lo), 0.0);
            let centre = super::short(0.5 * (lo + hi), half / 16.0);
            let q = |v: f64| rational_from_f64(v).expect("finite");
            (q(centre), q(half))
        })
        .collect()
}

/// The mean of the monomial `y^e` over `[-1, 1]^n`.
fn box_mean(e: &[u32]) -> f64 {
    e.iter()
        .map(|&k| {
            if k % 2 == 0 {
                1.0 / (k as f64 + 1.0)
            } else {
                0.0
            }
        })
        .product()
}

/// A disjunct as a [`Piece`], `None` for one that asks nothing of `B`
/// (X0 ⊆ Xb, the field defined: the verifier checks those), or why it is
/// outside the route.
fn piece_of(
    atoms: &[Atom],
    to_scaled: &dyn Fn(&Expr) -> Option<Poly>,
) -> Result<Option<Piece>, String> {
    let mut on_b: Option<Rel> = None;
    let mut on_l: Option<Rel> = None;
    let mut inequalities = Vec::new();
    let mut equalities = Vec::new();
    for (lhs, rel, rhs) in atoms {
        let mentions = |name: &str| lhs.depends_on(name) || rhs.depends_on(name);
        if mentions(B_NAME) {
            on_b = Some(*rel);
            continue;
        }
        if mentions(L_NAME) {
            on_l = Some(*rel);
            continue;
        }
        let d = sx::sub(lhs.clone(), rhs.clone());
        let p = to_scaled(&d).ok_or("a set constraint is not polynomial")?;
        match rel {
            Rel::Le | Rel::Lt => inequalities.push(p.into_iter().map(|(e, c)| (e, -c)).collect()),
            Rel::Ge | Rel::Gt => inequalities.push(p),
            Rel::Eq => equalities.push(p),
            Rel::Ne => {}
        }
    }
    let target = match (on_b, on_l) {
        (None, None) => return Ok(None),
        (Some(Rel::Gt | Rel::Ge), None) => Target::NegB,
        (Some(Rel::Le | Rel::Lt), None) => Target::PosB,
        (Some(Rel::Eq), Some(Rel::Ge | Rel::Gt)) => Target::Flow,
        (None, Some(Rel::Ge | Rel::Gt)) => Target::NegL,
        (b, l) => return Err(format!("unexpected form (B {b:?}, L {l:?})")),
    };
    Ok(Some(Piece {
        target,
        products: interval_products(&inequalities),
        products_always: false,
        inequalities,
        equalities,
    }))
}

/// For each variable that the constraints `g >= 0` bound on both sides by
/// affine rows in it alone (`y_i >= l`, `y_i <= u`: a box's sides), their
/// product `(y_i - l)(u - y_i) >= 0`, a constraint the set already
/// satisfies. With it the multipliers reach degree 2 on each interval
/// without raising the identity's degree: otherwise a linear side's
/// multiplier under a quadratic `B` is a constant, and no convex `B` was proved
/// negative on a box X0 (the `-y_i^2` a concave `-B` needs has no other
/// source); the cross terms `y_1^3 y_2` of a cubic field's flow identity
/// likewise need a quadratic multiplier of a quadratic constraint.
fn interval_products(inequalities: &[Poly]) -> Vec<Poly> {
    // The first lower and upper side of each variable, as the rows.
    let mut sides: BTreeMap<usize, (Option<&Poly>, Option<&Poly>)> = BTreeMap::new();
    for g in inequalities {
        let linear: Vec<(usize, f64)> = g
            .iter()
            .filter(|(e, _)| e.iter().sum::<u32>() == 1)
            .map(|(e, c)| (e.iter().position(|&k| k == 1).unwrap_or(0), *c))
            .collect();
        let affine = g.iter().all(|(e, _)| e.iter().sum::<u32>() <= 1);
        let [(i, a)] = linear[..] else { continue };
        if !affine || a == 0.0 {
            continue;
        }
        let entry = sides.entry(i).or_default();
        if a > 0.0 {
            entry.0.get_or_insert(g);
        } else {
            entry.1.get_or_insert(g);
        }
    }
    sides
        .into_values()
        .filter_map(|(lower, upper)| Some(product(lower?, upper?)))
        .collect()
}

/// The product of two polynomials.
fn product(p: &Poly, q: &Poly) -> Poly {
    let mut acc: BTreeMap<Vec<u32>, f64> = BTreeMap::new();
    for (e, c) in p {
        for (f, d) in q {
            *acc.entry(monomial_product(e, f)).or_default() += c * d;
        }
    }
    acc.into_iter().filter(|(_, c)| *c != 0.0).collect()
}

fn negate(p: &[(Vec<u32>, Lin)]) -> Vec<(Vec<u32>, Lin)> {
    p.iter()
        .map(|(e, lin)| (e.clone(), lin.iter().map(|&(i, c)| (i, -c)).collect()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_are_normalised_and_shortened() {
        let a = short_coefficients(&[-4.0, 1e-17, 2.0 + 1e-12]);
        assert_eq!(a, vec![-1.0, 0.0, 0.5]);
        assert_eq!(short_coefficients(&[0.0, 0.0]), vec![0.0, 0.0]);
    }

    /// The shifted-field derivatives are the exact Lie derivatives of the
    /// scaled monomials: here against each one's own symbolic expansion,
    /// with an off-centre region (so `c != 0`) and a held input.
    #[test]
    fn scaled_lie_derivatives_match_each_monomials_own_expansion() {
        let spec = crate::front::parse_spec(
            "system:
  name: lie
  states: [x, y]
  inputs: [k]
  dynamics:
    x: y - x^3 + k*x
    y: -x - 2*y + x*y
controllers:
  hold:
    constant: [k]
sets:
  domain:
    box: {x: [-1, 3], y: [-2, 1]}
  init:
    box: {x: [0, 0.5], y: [0, 0.5]}
templates:
  cubic:
    states: [x, y]
    degree: 3
problems:
  p:
    domain: domain
    initial: init
    working_region: domain
    template: cubic
    controller: hold
    family:
      center: {x: [0.2, 0.3]}
      width: {x: [0.1, 0.2]}
      inputs: {k: [0.5, 1.5]}
",
            "lie.yaml",
        )
        .unwrap();
        let problem = spec.problem("p").unwrap();
        let model = BarrierModel::build(&spec, problem);
        let mut names = spec.states.clone();
        names.extend(model.symbolic_inputs.iter().map(|s| s.name.clone()));
        let n = names.len();
        let scale = scaling(&spec, problem, &model);
        assert!(scale.iter().any(|(c, _)| !c.is_zero()));
        let template = &spec.templates[problem.template];
        let (monomials, _) = template.affine_change(&spec.states, &scaled_map(template, &scale));
        let basis = full_basis(template, n);
        let far = Instant::now() + std::time::Duration::from_secs(600);
        let vars: Vec<&str> = names.iter().map(String::as_str).collect();
        let field: Vec<Polynomial> = model
            .field
            .iter()
            .map(|f| to_polynomial(f, &vars).unwrap())
            .collect();
        let velocity = scaled_velocity(&names, &scale, &model.states, &field);
        let lie = scaled_lie_derivatives(&basis, &velocity, far).unwrap();
        for (m, fast) in monomials.iter().zip(&lie) {
            let l = crate::model::lie_derivative(m, &model.states, &model.field);
            assert_eq!(
                Some(fast),
                scaled_polynomial(&l, &names, &scale).as_ref(),
                "{m}"
            );
        }
        // The constant's derivative alone vanishes; the input is held.
        assert!(lie[0].is_empty() && lie[1..].iter().all(|p| !p.is_empty()));
        assert_eq!(model.symbolic_inputs.len(), 1);
    }

    /// A bistable field on its declared domain: the invariant must hold
    /// the stable rest point at the origin and leave out the unstable ones
    /// at `x = ±1`, so no constant rate has a positive margin (`μB < 0` at
    /// every rest point), and the multiplier that varies over Xb does; its
    /// candidate is proved by the sound verifier.
    #[test]
    fn a_varying_multiplier_certifies_what_no_constant_rate_can() {
        let spec = crate::front::parse_spec(
            include_str!("../../tests/specs/bistable.yaml"),
            "bistable.yaml",
        )
        .unwrap();
        let problem = spec.problem("p").unwrap();
        let model = BarrierModel::build(&spec, problem);
        let far = Instant::now() + std::time::Duration::from_secs(600);
        // Two degrees above the least: at the least, a quadratic B's
        // multipliers of the boxes' sides are constants, which prove no
        // convex B negative on X0.
        let program = SosProgram::new(&spec, problem, &model, far)
            .unwrap()
            .with_order(2);
        assert!(program.has_flow());
        assert_eq!(program.multiplier_degree(), 4);
        for mu in [0.1, 0.3, 1.0, 3.0, 10.0] {
            assert!(
                matches!(program.solve(mu, far), Err(SosFailure::NoMargin(_))),
                "mu = {mu}"
            );
        }
        let mut offered = Vec::new();
        let mut accept = |a: Vec<f64>, margin: f64| {
            offered.push((a, margin));
            true
        };
        let margin = program.solve_alternating(0.1, far, &mut accept).unwrap();
        assert!(margin > MIN_MARGIN);
        let (a, _) = offered.pop().unwrap();
        assert!(offered.is_empty());
        let report = crate::verify::verify(
            &spec,
            problem,
            &crate::symbolic::rational::exact_all(&a),
            &crate::verify::Options::default(),
        );
        assert_eq!(report.verdict, crate::verify::Verdict::Valid);
    }

    /// Closed mode with a box X0 at the least order: the interval products
    /// of X0's sides let a convex `B` be negative on the box (without them
    /// no rate has a positive margin), and the candidate is proved by the
    /// sound verifier.
    #[test]
    fn closed_mode_proves_a_convex_b_on_a_box_x0_at_the_least_order() {
        let spec = crate::front::parse_spec(
            "system:
  name: cyclic
  states: [x1, x2, x3]
  dynamics:
    x1: -x1 + 0.5*x2 - 0.2*x1^3
    x2: -x2 + 0.5*x3 - 0.2*x2^3
    x3: -x3 + 0.5*x1 - 0.2*x3^3
sets:
  domain:
    box: {x1: [-2, 2], x2: [-2, 2], x3: [-2, 2]}
  region:
    box: {x1: [-1.2, 1.2], x2: [-1.2, 1.2], x3: [-1.2, 1.2]}
  init:
    box: {x1: [0.4, 0.6], x2: [0.4, 0.6], x3: [0.4, 0.6]}
  unsafe:
    box: {x1: [1.5, 2], x2: [-2, 2], x3: [-2, 2]}
templates:
  quadratic:
    degree: 2
problems:
  p:
    domain: domain
    initial: init
    unsafe: unsafe
    working_region: region
    template: quadratic
    mode: closed
",
            "cyclic.yaml",
        )
        .unwrap();
        let problem = spec.problem("p").unwrap();
        let model = BarrierModel::build(&spec, problem);
        let far = Instant::now() + std::time::Duration::from_secs(600);
        let program = SosProgram::new(&spec, problem, &model, far)
            .unwrap()
            .with_order(0);
        let mut without = SosProgram::new(&spec, problem, &model, far)
            .unwrap()
            .with_order(0);
        for piece in &mut without.pieces {
            piece.products_always = false;
        }
        let mut proved = 0;
        for mu in [0.1, 0.3, 1.0] {
            assert!(
                matches!(without.solve(mu, far), Err(SosFailure::NoMargin(_))),
                "mu = {mu}"
            );
            let (a, margin) = program.solve(mu, far).unwrap();
            assert!(margin > MIN_MARGIN, "mu = {mu}: {margin}");
            let report = crate::verify::verify(
                &spec,
                problem,
                &crate::symbolic::rational::exact_all(&a),
                &crate::verify::Options::default(),
            );
            proved += usize::from(report.verdict == crate::verify::Verdict::Valid);
        }
        assert!(proved > 0);
    }

    /// A box's two sides in each variable give their product; a side
    /// without its opposite, and a row in two variables, give none.
    #[test]
    fn interval_products_pair_each_variables_two_sides() {
        // y0 + 1 >= 0, 1 - y0 >= 0, y1 - 0.5 >= 0, y0 + y1 >= 0.
        let rows: Vec<Poly> = vec![
            vec![(vec![0, 0], 1.0), (vec![1, 0], 1.0)],
            vec![(vec![0, 0], 1.0), (vec![1, 0], -1.0)],
            vec![(vec![0, 0], -0.5), (vec![0, 1], 1.0)],
            vec![(vec![1, 0], 1.0), (vec![0, 1], 1.0)],
        ];
        let products = interval_products(&rows);
        // (y0 + 1)(1 - y0) = 1 - y0^2.
        assert_eq!(products, vec![vec![(vec![0, 0], 1.0), (vec![2, 0], -1.0)]]);
    }

    #[test]
    fn monomial_means_over_the_unit_box() {
        assert_eq!(box_mean(&[0, 0]), 1.0);
        assert_eq!(box_mean(&[2, 0]), 1.0 / 3.0);
        assert_eq!(box_mean(&[1, 2]), 0.0);
        assert_eq!(box_mean(&[2, 4]), 1.0 / 15.0);
    }
}
