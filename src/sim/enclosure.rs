//! Validated enclosures of every trajectory from a box: an interval Taylor
//! method of order 2 or 3 with a priori enclosures (the classical first
//! stage of validated ODE solvers), outward-rounded throughout.
//!
//! For one step of length `h` from a box `X` that contains every state at
//! time `t`:
//!
//! * **A priori enclosure.** If `F = X + [0, h]·f(E)` lies strictly inside
//!   a box `E`, then no solution from `X` leaves `E` during `[t, t + h]`:
//!   at a first exit time `s ≤ h` the state would be
//!   `x(t) + s·mean(f(x(τ)))`, the mean over states in `E`, which lies in
//!   `X + [0, h]·f(E) = F` (an interval hull is convex), inside `E`, a
//!   contradiction. The same argument puts every state of the step in `F`
//!   itself, the step's *tube* box.
//! * **End box.** Taylor's theorem with the Lagrange remainder, per
//!   component: `x(t + h) = x(t) + h f(x(t)) + h²/2 · (Df·f)(x(ξ))` with
//!   `x(ξ) ∈ F`. The first two terms are enclosed by the centred form
//!   `c + h f(c) + (I + h Df(X))(X - c)` intersected with the natural one
//!   `X + h f(X)` (the centred form keeps a contracting flow contracting).
//!   Fields with `abs` or `atan2` are not twice differentiable everywhere;
//!   for them the end box is the first-order `X + h f(F)`, except over a
//!   step whose tube gives every `abs` argument one sign: there the field
//!   equals a smooth one (each `abs(g)` replaced by `±g`), whose
//!   trajectories the step's are, and that field takes the step.
//! * **Order 3** ([`EnclosureOptions::order`]): the same with one more
//!   term, `x(t + h) = x + h f(x) + h²/2 (Df·f)(x) + h³/6 · x⁽³⁾(ξ)`,
//!   where `x⁽³⁾ = D(Df·f)·f`. The first three terms are a function of
//!   `x(t)`, enclosed by the centred form with Jacobian
//!   `I + h Df + h²/2 D(Df·f)` (and moved by the zonotope alike);
//!   only the last is a box over the tube. At order 2 the remainder's box,
//!   `h²/2` times as wide as `|Df|²·|F|`, is added at every step whatever
//!   the flow does; with large coefficients (FOSSIL's `hi_ord_4`, `|Df|` in
//!   the thousands) it outgrows the contraction at every step count tried,
//!   while at order 3 that term contracts with the flow.
//!
//! * **Zonotope.** Boxes wrap: a box rotated or sheared by the flow is
//!   enclosed by a larger box at every step, so the end boxes can grow
//!   without bound although the trajectories do not. Beside the box, every
//!   state is kept in a zonotope `c + G·u`, `u ∈ [-1, 1]^m` (`c` a point,
//!   `G` a float matrix of generators). With `J = I + h Df(X ∪ c)` (mean
//!   value form over a box that holds the segment from `c` to every state)
//!   the end states lie in `ψ(c) + (J G)·u`, `ψ(c) = c + h f(c) + h²/2
//!   (Df·f)(F)`. The generators move to `G' = mid(J G)`, and everything
//!   else, `(J G - G')·u` and `ψ(c)`'s own width, is one fresh box: a
//!   diagonal generator per state. Nothing is inverted and nothing is
//!   re-wrapped: the first `n` generators are the linearised flow's image of
//!   the initial box (they never wrap, however ill-conditioned the flow
//!   makes them), and every step's error moves with the flow after it, so a
//!   contracting flow sheds it. Past `ERROR_ORDER · n` error generators the
//!   smallest by Girard's measure (`|g|₁ - |g|∞`) are enclosed in the fresh
//!   box (Kühn's zonotope method with Girard's reduction). The end box is
//!   intersected with the zonotope's box, so it is never looser than the
//!   box method's alone. This replaced a parallelepiped with re-wrapped
//!   axes (Lohner's QR method), whose error box grew on a 7-D stable system
//!   while the trajectories converged (docs/benchmarks.md).
//! * **Quadratic terms.** The mean-value form boxes `J`'s spread over the
//!   set (first order in its width) times `G` at every step: an error of
//!   second order in the width, which lost wide boxes of a curved flow
//!   (Laub-Loomis from W = 0.05). Where the step map's Hessian compiles
//!   (at most 10 states), the zonotope carries `Q(u₀)`, quadratic in the
//!   initial box's coordinates, and a step expands the map at `c` to
//!   second order: the linear part moves `G` and `Q` by `Dψ(c)`, the
//!   quadratic part of the initial box's image joins `Q`, and only
//!   third-order terms and those with an error generator are boxed (see
//!   `Flow::zonotope_step`).
//! * **Inputs that vary in time** ([`EnclosureOptions::varying_inputs`]).
//!   Everything above but the a priori enclosure takes the field's
//!   derivatives along a trajectory, which an input path `u(t)` that
//!   jumps does not have. For the differential inclusion `x' ∈ f(x, P)`
//!   the tube's argument holds as it is (the mean of `f` along any path
//!   lies in the hull of `f(E, P)`), the end box is the first-order
//!   `X + h·f(F, P)`, and the zonotope moves by the mean-value form of one
//!   path's flow map, whose derivative is the sensitivity along that path
//!   (see `Flow::varying_step`).
//!
//! The steps cover `[0, T]`: every step length is a power-of-two multiple
//! of a quantum rounded up from `T / (N 2^J)`, so their sum is at least `T`
//! exactly. A step whose a priori enclosure fails is halved (at most `J`
//! times). Nothing here is sampled: the planner uses the tube boxes to
//! prove that no trajectory leaves a working region over a step.

use crate::exec::function::CompileError;
use crate::exec::interval::Interval;
use crate::exec::tape::Tape;
use crate::model::lie_derivative;
use crate::sim::region::WorkingRegion;
use crate::symbolic::expr::{self as sx, Expr};

/// A closed-loop field compiled for enclosures.
pub struct Flow {
    n: usize,
    /// `f` (n outputs).
    field: Tape,
    /// `Df` row-major (n² outputs) and `Df·f` (n outputs), when `f` is
    /// twice differentiable.
    second: Option<(Tape, Tape)>,
    /// `D(Df·f)` row-major (n² outputs) and `D(Df·f)·f` (n outputs, the
    /// third time derivative), for the order-3 steps; with `second`.
    third: Option<(Tape, Tape)>,
    /// The Hessians of `f` and of `Df·f`: per component `i`, the entries
    /// `∂²/∂x_j∂x_k` for `j <= k` (in [`pairs`] order), `n · n(n+1)/2` outputs
    /// each, for the zonotope's quadratic terms. `None` for a field without
    /// second derivatives, one whose Hessian does not compile, or one of
    /// more than [`QUADRATIC_MAX_STATES`] states; the `Df·f` tape alone may
    /// be missing (then only order-2 steps keep quadratic terms).
    hessians: Option<(Tape, Option<Tape>)>,
    /// For a field whose only non-smooth functions are `abs`: its
    /// arguments, and the smooth fields that equal it where they have
    /// given signs (see [`Kinks`]).
    kinks: Option<Kinks>,
}

/// Most distinct `abs` arguments a field may have for [`Kinks`] (a smooth
/// variant per sign pattern met, compiled when first met).
const MAX_KINKS: usize = 8;

/// The `abs` calls of a field that is smooth but for them. Over a step
/// whose tube box gives every argument `g` one sign (`g >= 0` or `g <= 0`
/// throughout), the field equals the smooth field with each `abs(g)`
/// replaced by `g` or `-g` there; the trajectories stay in the tube over
/// the step, so they are that smooth field's trajectories, and its Taylor
/// terms, remainder and zonotope step enclose them. A step whose tube
/// meets a kink (an argument's range holds both signs) keeps the
/// first-order end box.
struct Kinks {
    /// The arguments, each once, as one tape over the states and inputs.
    args: Tape,
    /// The same arguments, as expressions (the keys of the rewrite).
    exprs: Vec<Expr>,
    /// The field, states and inputs, to compile the variants from.
    field: Vec<Expr>,
    states: Vec<String>,
    inputs: Vec<String>,
    /// The variants compiled so far, per sign pattern (`true`: `g >= 0`);
    /// `None` where one did not compile.
    variants: std::sync::Mutex<std::collections::HashMap<Vec<bool>, Option<std::sync::Arc<Flow>>>>,
}

impl Kinks {
    /// The kinks of `field`, where `abs` is its only non-smooth function
    /// and it has at most [`MAX_KINKS`] distinct arguments.
    fn of(field: &[Expr], states: &[String], inputs: &[String]) -> Option<Kinks> {
        let mut exprs: Vec<Expr> = Vec::new();
        for e in field {
            e.walk(&mut |n| {
                if let Expr::Call(sx::Func::Abs, a) = n
                    && !exprs.contains(&a[0])
                {
                    exprs.push(a[0].clone());
                }
            });
        }
        if exprs.is_empty() || exprs.len() > MAX_KINKS {
            return None;
        }
        let all_positive = vec![true; exprs.len()];
        let smooth = field
            .iter()
            .map(|e| with_signs(e, &exprs, &all_positive))
            .collect::<Vec<_>>();
        if !sx::smooth(&smooth) {
            return None;
        }
        let vars: Vec<String> = states.iter().chain(inputs).cloned().collect();
        Some(Kinks {
            args: Tape::new(&exprs, &vars).ok()?,
            exprs,
            field: field.to_vec(),
            states: states.to_vec(),
            inputs: inputs.to_vec(),
            variants: Default::default(),
        })
    }

    /// The smooth field equal to this one on `tube` (with inputs `p`),
    /// when every argument has one sign there.
    fn variant_on(
        &self,
        tube: &[Interval],
        p: &[Interval],
        scratch: &mut Vec<Interval>,
    ) -> Option<std::sync::Arc<Flow>> {
        let signs = Flow::eval(&self.args, tube, p, scratch)
            .iter()
            .map(|g| {
                if g.lo >= 0.0 {
                    Some(true)
                } else if g.hi <= 0.0 {
                    Some(false)
                } else {
                    None
                }
            })
            .collect::<Option<Vec<bool>>>()?;
        let mut variants = self.variants.lock().ok()?;
        variants
            .entry(signs)
            .or_insert_with_key(|signs| {
                let field: Vec<Expr> = self
                    .field
                    .iter()
                    .map(|e| with_signs(e, &self.exprs, signs))
                    .collect();
                Flow::new(&field, &self.states, &self.inputs)
                    .ok()
                    .filter(|f| f.second.is_some())
                    .map(std::sync::Arc::new)
            })
            .clone()
    }
}

/// `e` with every `abs(g)` for `g` among `args` replaced by `g` where its
/// entry of `positive` says so, by `-g` otherwise (inner calls first).
fn with_signs(e: &Expr, args: &[Expr], positive: &[bool]) -> Expr {
    if let Expr::Call(sx::Func::Abs, a) = e
        && let Some(k) = args.iter().position(|g| g == &a[0])
    {
        let inner = with_signs(&a[0], args, positive);
        return if positive[k] { inner } else { sx::neg(inner) };
    }
    e.map_children(&mut |c| with_signs(c, args, positive))
}

/// The linearised flow along one simulated trajectory
/// ([`Flow::sensitivity`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Sensitivity {
    /// `Φ(t) = ∂x(t)/∂x(0)`, row-major.
    pub phi: Vec<f64>,
    /// How far each state moved over `[0, t]` (its range's width along
    /// the trajectory): the scale its spread is measured against.
    pub motion: Vec<f64>,
}

/// RK4 steps of [`Flow::sensitivity`]: a guess for where to split, so
/// coarse (a few milliseconds in 8 states).
pub const SENSITIVITY_STEPS: usize = 256;

/// The most states for which the zonotope keeps quadratic terms: their
/// Hessian tapes have `n²(n+1)/2` outputs and a step costs `O(n⁴)`.
const QUADRATIC_MAX_STATES: usize = 10;

/// The pairs `(j, k)`, `j <= k < n`, `j`-major: the layout of a
/// Hessian's entries and of the zonotope's quadratic coefficients.
fn pairs(n: usize) -> Vec<(usize, usize)> {
    (0..n).flat_map(|j| (j..n).map(move |k| (j, k))).collect()
}

/// The range of the monomial `u_j u_k` over `u ∈ [-1, 1]^n`.
fn monomial_range(j: usize, k: usize) -> Interval {
    if j == k {
        Interval::new(0.0, 1.0)
    } else {
        Interval::new(-1.0, 1.0)
    }
}

/// Step settings.
#[derive(Clone, Copy, Debug)]
pub struct EnclosureOptions {
    /// Steps over the horizon (before halving).
    pub steps: usize,
    /// Most halvings of one step.
    pub halvings: u32,
    /// Give up when a box is wider than this in some state (a diverging
    /// enclosure is useless long before it is infinite).
    pub max_width: f64,
    /// Carry the zonotope beside the boxes (see the module documentation):
    /// tight on rotating and sheared fields over long horizons, at some
    /// cost per step.
    pub zonotope: bool,
    /// The Taylor order of a step, 2 or 3 (see the module documentation):
    /// order 3 moves the second-order term into the mean-value form, so
    /// that only `h³/6 · x⁽³⁾(tube)` is added as a box. Fields with
    /// large coefficients (`|Df| h` not small) need it: at order 2 their
    /// remainder `h²/2 · (Df·f)(tube)`, as wide as `|Df|² · |tube|`,
    /// outgrows the flow's contraction. Fields without second derivatives
    /// take order 1 steps whatever this says, and fields whose third-order
    /// terms do not compile order 2.
    pub order: u32,
    /// The most error generators the zonotope keeps, in multiples of the
    /// dimension (see [`ERROR_ORDER`]): past it, the smallest by Girard's
    /// measure are boxed with the step's fresh error.
    pub error_order: usize,
    /// The inputs may vary in time within their intervals, along any
    /// measurable path: every step then takes the forms that hold for the
    /// differential inclusion `x' ∈ f(x, P)` (the first-order end box and
    /// the mean-value zonotope step of [`Flow::varying_step`]), and `order`
    /// is not used. Taylor terms past the first take the field's
    /// derivatives along a trajectory, which an input that jumps does not
    /// have.
    pub varying_inputs: bool,
}

impl Default for EnclosureOptions {
    fn default() -> Self {
        EnclosureOptions {
            steps: 64,
            halvings: 4,
            max_width: 1e6,
            zonotope: true,
            order: 2,
            error_order: ERROR_ORDER,
            varying_inputs: false,
        }
    }
}

/// One step's boxes.
#[derive(Clone, Debug, PartialEq)]
pub struct TubeStep {
    /// Start time (rounded: the step lengths themselves are exact).
    pub from: f64,
    /// End time.
    pub to: f64,
    /// The step's length (exact).
    pub length: f64,
    /// Every state at the step's start.
    pub start: Vec<Interval>,
    /// `f` over the tube box: every rate during the step.
    pub rates: Vec<Interval>,
    /// Every state of every trajectory during the step.
    pub tube: Vec<Interval>,
    /// Every state at the step's end.
    pub end: Vec<Interval>,
}

/// A validated enclosure over `[0, covered]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Enclosure {
    /// The steps, in time order.
    pub steps: Vec<TubeStep>,
    /// The time covered (at least the horizon asked for).
    pub covered: f64,
}

impl TubeStep {
    /// An enclosure of `Σ s_k x_{i_k}` (`terms` as `(state, s)`) over every
    /// state of the step: the tube box's, intersected with
    /// `Σ s_k X_{i_k} + [0, h]·Σ s_k f_{i_k}(tube)`, which holds because
    /// `x(t + τ) = x(t) + τ·mean(f)` with one `τ` for every component (much
    /// tighter than the box for rows across the direction of motion).
    pub fn row(&self, terms: &[(usize, f64)]) -> Interval {
        let sum = |v: &[Interval]| {
            terms.iter().fold(Interval::point(0.0), |acc, (i, s)| {
                acc + Interval::point(*s) * v[*i]
            })
        };
        let boxed = sum(&self.tube);
        let moved = sum(&self.start) + Interval::new(0.0, self.length) * sum(&self.rates);
        boxed.intersect(&moved).unwrap_or(boxed)
    }
}

impl Enclosure {
    /// `region` with each row's bounds moved out just enough to contain the
    /// enclosure (rows it already contains are unchanged).
    pub fn widened(&self, region: &WorkingRegion) -> WorkingRegion {
        let mut out = region.clone();
        for r in &mut out.rows {
            for s in &self.steps {
                let v = s.row(&r.terms);
                r.lo = r.lo.min(v.lo);
                r.hi = r.hi.max(v.hi);
            }
        }
        out
    }

    /// The first `(step, row)` at which the enclosure may leave `region`,
    /// or `None` when it certainly stays inside (rows compared with the
    /// region's exact bounds).
    pub fn leaves(&self, region: &WorkingRegion) -> Option<(usize, usize)> {
        self.steps.iter().enumerate().find_map(|(k, s)| {
            region
                .rows
                .iter()
                .position(|r| {
                    let v = s.row(&r.terms);
                    !(v.lo >= r.lo && v.hi <= r.hi)
                })
                .map(|row| (k, row))
        })
    }

    /// The hull of every tube box.
    pub fn hull(&self) -> Vec<Interval> {
        let mut h = self.steps[0].tube.clone();
        for s in &self.steps[1..] {
            for (a, b) in h.iter_mut().zip(&s.tube) {
                *a = a.hull(b);
            }
        }
        h
    }
}

/// Every state lies in `c + G·u + Q(u₀)` for some `u` in `[-1, 1]^m`,
/// where `u₀` is `u`'s first `n` coordinates: the first `n` columns of `G`
/// are the linear image of the initial box, the others the errors of the
/// steps so far, and `Q` is quadratic in `u₀`, the flow's curvature of the
/// initial box (see the module documentation).
#[derive(Clone, Debug)]
struct Zonotope {
    c: Vec<f64>,
    /// Column-major: column `k` is `g[k * n .. (k + 1) * n]`.
    g: Vec<f64>,
    /// State-major: `Q_i(u₀) = Σ q[i·P + p] u_j u_k` over the pairs
    /// `p = (j, k)` of [`pairs`] (`P = n(n+1)/2`); empty (`Q = 0`) until a
    /// step with the Hessian made it, and always for a flow moved to first
    /// order only.
    q: Vec<f64>,
}

/// The most error generators a [`Zonotope`] keeps by default, in multiples
/// of the dimension: past it, the smallest are enclosed by one box
/// (Girard's reduction). The boxed errors are the freshest (nearly
/// axis-aligned, Girard's measure near 0), so a box of errors is wrapped
/// again at almost every step, and grows as a box would under the flow:
/// on a stable 4-D cart-pole loop (`|Df|` row sums near 40) the enclosure
/// of a single state diverged by `t = 6` at this order and stayed within
/// 0.1 over `[0, 10]` at four times it, at about twice the cost per step
/// (docs/benchmarks.md).
pub const ERROR_ORDER: usize = 4;

impl Zonotope {
    /// The box `x` itself: `c = mid(x)`, `G = diag(x - c)` rounded out.
    fn of_box(x: &[Interval]) -> Zonotope {
        let n = x.len();
        let c: Vec<f64> = x.iter().map(|v| v.mid()).collect();
        let mut g = vec![0.0; n * n];
        for (i, (v, ci)) in x.iter().zip(&c).enumerate() {
            let offset = *v - Interval::point(*ci);
            g[i * n + i] = offset.lo.abs().max(offset.hi.abs());
        }
        Zonotope {
            c,
            g,
            q: Vec::new(),
        }
    }

    /// An enclosure of `Q_i(u₀)` over `u₀ ∈ [-1, 1]^n`.
    fn quadratic_range(&self, i: usize) -> Interval {
        let n = self.c.len();
        let count = self.q.len() / n;
        let row = &self.q[i * count..(i + 1) * count];
        let mut range = Interval::point(0.0);
        let mut p = 0;
        for j in 0..n {
            for k in j..n {
                if let Some(v) = row.get(p) {
                    range = range + Interval::point(*v) * monomial_range(j, k);
                }
                p += 1;
            }
        }
        range
    }

    fn columns(&self) -> usize {
        self.g.len() / self.c.len()
    }

    /// An enclosure of the zonotope by a box (exact up to rounding).
    fn hull(&self) -> Vec<Interval> {
        let n = self.c.len();
        let unit = Interval::new(-1.0, 1.0);
        (0..n)
            .map(|i| {
                (0..self.columns()).fold(
                    Interval::point(self.c[i]) + self.quadratic_range(i),
                    |acc, k| acc + Interval::point(self.g[k * n + i]) * unit,
                )
            })
            .collect()
    }
}

/// Upper bounds of `Σ_k |g_k|` over the columns `picked` of `g`
/// (column-major, `n` rows): the box that encloses their zonotope.
fn column_box(g: &[f64], n: usize, picked: &[usize]) -> Vec<f64> {
    (0..n)
        .map(|i| {
            picked
                .iter()
                .fold(Interval::point(0.0), |acc, &k| {
                    acc + Interval::point(g[k * n + i].abs())
                })
                .hi
        })
        .collect()
}

/// `set` moved by a step whose centre's image lies in `psi` and whose
/// derivative lies in `jm` (row-major, `n × n` intervals): the new centre
/// `mid(ψ)`, the generators (column-major: the midpoints of their images)
/// and the fresh error's box so far, per state: `ψ`'s own width, then
/// each image's spread (`(J g - mid(J g))·u` lies in that box for `u` in
/// `[-1, 1]`).
fn moved(set: &Zonotope, psi: &[Interval], jm: &[Interval]) -> (Vec<f64>, Vec<f64>, Vec<Interval>) {
    let c: Vec<f64> = psi.iter().map(|v| v.mid()).collect();
    let mut fresh: Vec<Interval> = psi
        .iter()
        .zip(&c)
        .map(|(v, ci)| (*v - Interval::point(*ci)).abs())
        .collect();
    let n = set.c.len();
    let zero = Interval::point(0.0);
    let columns = set.columns();
    let mut g = vec![0.0; columns * n];
    for k in 0..columns {
        let column = &set.g[k * n..(k + 1) * n];
        for i in 0..n {
            let image = (0..n).fold(zero, |acc, l| {
                acc + jm[i * n + l] * Interval::point(column[l])
            });
            let m = image.mid();
            g[k * n + i] = m;
            fresh[i] = fresh[i] + (image - Interval::point(m)).abs();
        }
    }
    (c, g, fresh)
}

/// Adds `set`'s quadratic part `Q`, moved by `jm`, to `fresh` as a box
/// (for a step that does not carry `Q`).
fn box_quadratic(set: &Zonotope, jm: &[Interval], fresh: &mut [Interval]) {
    if set.q.is_empty() {
        return;
    }
    let n = set.c.len();
    let zero = Interval::point(0.0);
    let ranges: Vec<Interval> = (0..n).map(|l| set.quadratic_range(l)).collect();
    for (i, error) in fresh.iter_mut().enumerate() {
        let moved = (0..n).fold(zero, |acc, l| acc + jm[i * n + l] * ranges[l]);
        *error = *error + moved.abs();
    }
}

/// The zonotope with centre `c`, generators `g` (column-major: the initial
/// box's image first, then the errors), quadratic part `q` and the fresh
/// error `fresh` (a box per state): the initial box's image is kept; of
/// the errors, the smallest by Girard's measure (`|g|₁ - |g|∞`: short or
/// nearly axis-aligned generators lose least in a box) are enclosed with
/// the fresh error in one box, so that at most `error_order · n` error
/// columns remain. `None` where a number is not finite.
fn reduced(
    c: Vec<f64>,
    g: Vec<f64>,
    q: Vec<f64>,
    fresh: &[Interval],
    error_order: usize,
) -> Option<Zonotope> {
    let n = c.len();
    let columns = g.len() / n;
    let keep = (error_order.max(1) * n).saturating_sub(n);
    let mut reduced: Vec<usize> = Vec::new();
    let mut kept: Vec<usize> = (n..columns).collect();
    if kept.len() > keep {
        // Each column's measure once, not at every comparison.
        let measure: Vec<f64> = (0..columns)
            .map(|k| {
                let col = &g[k * n..(k + 1) * n];
                let one: f64 = col.iter().map(|v| v.abs()).sum();
                let inf = col.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                one - inf
            })
            .collect();
        kept.sort_by(|&a, &b| measure[a].total_cmp(&measure[b]).then(a.cmp(&b)));
        let excess = kept.len() - keep;
        reduced = kept.drain(..excess).collect();
        kept.sort_unstable();
    }
    let boxed = column_box(&g, n, &reduced);
    let mut next = g[..n * n].to_vec();
    for &k in &kept {
        next.extend_from_slice(&g[k * n..(k + 1) * n]);
    }
    for i in 0..n {
        let radius = (fresh[i] + Interval::point(boxed[i])).hi;
        // A radius that is not a number would drop the step's error.
        if radius.is_nan() {
            return None;
        }
        if radius > 0.0 {
            let mut column = vec![0.0; n];
            column[i] = radius;
            next.extend_from_slice(&column);
        }
    }
    (c.iter().chain(&next).chain(&q).all(|v| v.is_finite())).then_some(Zonotope { c, g: next, q })
}

/// An a priori enclosure `E` (row-major `n × n`) of the sensitivity `Φ(s)`,
/// `s ∈ [0, h]`, of every trajectory whose Jacobian `Df(x(s), u(s))` lies
/// in `j` over the step: `Φ(s) = I + ∫ Df Φ`, so if `I + [0, h]·j·E` lies
/// strictly inside `E`, `Φ` cannot reach `E`'s boundary (the tube's
/// argument for a linear equation). The image itself is returned.
fn sensitivity_tube(j: &[Interval], n: usize, h: f64) -> Option<Vec<Interval>> {
    let span = Interval::new(0.0, h);
    let identity = |idx: usize| Interval::point(if idx / n == idx % n { 1.0 } else { 0.0 });
    let advance = |e: &[Interval]| identity_plus(j, e, n, span);
    let widen = |v: &[Interval]| -> Vec<Interval> {
        v.iter()
            .enumerate()
            .map(|(idx, a)| {
                let motion = (*a - identity(idx)).abs().hi;
                let pad = 0.1 * motion + 1e-12 * (1.0 + a.lo.abs().max(a.hi.abs()));
                Interval::new(a.lo - pad, a.hi + pad)
            })
            .collect()
    };
    let start: Vec<Interval> = (0..n * n).map(identity).collect();
    let mut e = widen(&advance(&start));
    for _ in 0..8 {
        let f = advance(&e);
        if f.iter().any(|v| !(v.lo.is_finite() && v.hi.is_finite())) {
            return None;
        }
        if f.iter().zip(&e).all(|(a, b)| a.lo > b.lo && a.hi < b.hi) {
            return Some(f);
        }
        e = e.iter().zip(widen(&f)).map(|(b, a)| a.hull(b)).collect();
    }
    None
}

/// `I + s·(j e)` for `n × n` interval matrices `j` and `e` (row-major):
/// the sensitivity after a step of length `s` (or over `s = [0, h]`) whose
/// Jacobians lie in `j`, where the sensitivities lie in `e`.
fn identity_plus(j: &[Interval], e: &[Interval], n: usize, s: Interval) -> Vec<Interval> {
    let zero = Interval::point(0.0);
    (0..n * n)
        .map(|idx| {
            let (r, col) = (idx / n, idx % n);
            let je = (0..n).fold(zero, |acc, k| acc + j[r * n + k] * e[k * n + col]);
            Interval::point(if r == col { 1.0 } else { 0.0 }) + s * je
        })
        .collect()
}

/// Why no validated enclosure was computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EnclosureError {
    /// The field could not be compiled to interval tapes.
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// Arguments of the wrong length or value.
    #[error("{0}")]
    Arguments(String),
    /// No a priori enclosure even at the smallest step.
    #[error("no a priori enclosure for a step of {step:e} from t = {from:.4}")]
    NoApriori {
        /// The smallest step tried.
        step: f64,
        /// The time it started at.
        from: f64,
    },
    /// The enclosure grew past the width limit.
    #[error("the enclosure diverges by t = {at:.4}")]
    Diverges {
        /// The end of the step where it did.
        at: f64,
    },
    /// A step failed the caller's test ([`Flow::enclose_while`]): the
    /// enclosure leaves the region it had to stay in.
    #[error("the validated enclosure leaves the region by t = {at:.4}")]
    Left {
        /// The end of the first step that failed the test.
        at: f64,
    },
    /// The enclosure was computed but does not show what its caller asked
    /// of it as a whole ([`crate::sim::split::enclose_split_accepting`]:
    /// for instance, that every trajectory meets a section).
    #[error("the validated enclosure does not show what was asked of it")]
    Unaccepted,
}

impl Flow {
    /// Compiles the field `f(x, p)` over `states` then `inputs`.
    pub fn new(
        field: &[Expr],
        states: &[String],
        inputs: &[String],
    ) -> Result<Flow, EnclosureError> {
        let n = states.len();
        if field.len() != n {
            return Err(EnclosureError::Arguments(format!(
                "{} field components for {n} states",
                field.len()
            )));
        }
        let vars: Vec<String> = states.iter().chain(inputs).cloned().collect();
        let tape = Tape::new(field, &vars)?;
        let second = if sx::smooth(field) {
            let jac: Vec<Expr> = field
                .iter()
                .flat_map(|fi| states.iter().map(move |x| sx::expand(&sx::diff(fi, x))))
                .collect();
            let accel: Vec<Expr> = field
                .iter()
                .map(|fi| lie_derivative(fi, states, field))
                .collect();
            Some((jac, accel))
        } else {
            None
        };
        // The order-3 terms: the Jacobian and Lie derivative of `Df·f`. A
        // field whose terms do not compile keeps order 2 (`third` is
        // optional; the lower orders are not).
        let third = match &second {
            Some((_, accel)) => {
                let jac2: Vec<Expr> = accel
                    .iter()
                    .flat_map(|ai| states.iter().map(move |x| sx::expand(&sx::diff(ai, x))))
                    .collect();
                let jerk: Vec<Expr> = accel
                    .iter()
                    .map(|ai| lie_derivative(ai, states, field))
                    .collect();
                Tape::new(&jac2, &vars)
                    .and_then(|j| Tape::new(&jerk, &vars).map(|k| (j, k)))
                    .ok()
            }
            None => None,
        };
        // The Hessians of the step map's terms, for the quadratic terms of
        // the zonotope (optional: without them it moves to first order).
        let hessians = match &second {
            Some((_, accel)) if n <= QUADRATIC_MAX_STATES => {
                let hessian = |g: &[Expr]| -> Vec<Expr> {
                    let pairs = pairs(n);
                    g.iter()
                        .flat_map(|gi| {
                            let first: Vec<Expr> = states.iter().map(|x| sx::diff(gi, x)).collect();
                            pairs
                                .iter()
                                .map(|&(j, k)| sx::expand(&sx::diff(&first[j], &states[k])))
                                .collect::<Vec<_>>()
                        })
                        .collect()
                };
                Tape::new(&hessian(field), &vars)
                    .ok()
                    .map(|hf| (hf, Tape::new(&hessian(accel), &vars).ok()))
            }
            _ => None,
        };
        let second = match second {
            Some((jac, accel)) => Some((Tape::new(&jac, &vars)?, Tape::new(&accel, &vars)?)),
            None => None,
        };
        let kinks = match second {
            Some(_) => None,
            None => Kinks::of(field, states, inputs),
        };
        Ok(Flow {
            n,
            field: tape,
            second,
            third,
            hessians,
            kinks,
        })
    }

    fn eval(
        tape: &Tape,
        x: &[Interval],
        p: &[Interval],
        scratch: &mut Vec<Interval>,
    ) -> Vec<Interval> {
        let vars: Vec<Interval> = x.iter().chain(p).copied().collect();
        let mut out = Vec::new();
        tape.eval(&vars, scratch, &mut out);
        out
    }

    /// `f` and `Df` (row-major) at the point `x` with inputs `p` (the
    /// midpoints of their outward-rounded values), for a twice
    /// differentiable field; `None` otherwise. For guesses (a rest point's
    /// Newton steps), not proofs.
    pub fn at_point(&self, x: &[f64], p: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
        let (jac, _) = self.second.as_ref()?;
        let point =
            |v: &[f64]| -> Vec<Interval> { v.iter().map(|a| Interval::point(*a)).collect() };
        let (x, p) = (point(x), point(p));
        let mut scratch = Vec::new();
        let mid = |v: Vec<Interval>| -> Vec<f64> { v.iter().map(|a| a.mid()).collect() };
        let f = mid(Flow::eval(&self.field, &x, &p, &mut scratch));
        let df = mid(Flow::eval(jac, &x, &p, &mut scratch));
        Some((f, df))
    }

    /// The sensitivity `Φ(t) = ∂x(t)/∂x(0)` of the trajectory from the
    /// point `x` (inputs `p`), by RK4 over [`SENSITIVITY_STEPS`] steps of
    /// the variational equation `Φ' = Df(x) Φ`, `Φ(0) = I`; `None` for a
    /// field without second derivatives or where the simulation is not
    /// finite (a stiff field at these steps). A guess, not a proof:
    /// [`crate::sim::split`] splits a box along the side that most of the
    /// states' spread at `t` comes from.
    pub fn sensitivity(&self, x: &[f64], p: &[f64], t: f64) -> Option<Sensitivity> {
        let n = self.n;
        // The state and `Φ` in one vector: `x` then `Φ` row-major.
        let rate = |v: &[f64]| -> Option<Vec<f64>> {
            let (f, df) = self.at_point(&v[..n], p)?;
            let phi = &v[n..];
            let mut out = f;
            for r in 0..n {
                for c in 0..n {
                    out.push((0..n).map(|k| df[r * n + k] * phi[k * n + c]).sum());
                }
            }
            Some(out)
        };
        let mut v: Vec<f64> = x.to_vec();
        v.extend((0..n * n).map(|k| if k % (n + 1) == 0 { 1.0 } else { 0.0 }));
        let mut range: Vec<(f64, f64)> = x.iter().map(|a| (*a, *a)).collect();
        let h = t / SENSITIVITY_STEPS as f64;
        let axpy = |a: &[f64], k: &[f64], s: f64| -> Vec<f64> {
            a.iter().zip(k).map(|(a, k)| a + s * k).collect()
        };
        for _ in 0..SENSITIVITY_STEPS {
            let k1 = rate(&v)?;
            let k2 = rate(&axpy(&v, &k1, h / 2.0))?;
            let k3 = rate(&axpy(&v, &k2, h / 2.0))?;
            let k4 = rate(&axpy(&v, &k3, h))?;
            for (i, vi) in v.iter_mut().enumerate() {
                *vi += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            if !v.iter().all(|a| a.is_finite()) {
                return None;
            }
            for (r, a) in range.iter_mut().zip(&v) {
                *r = (r.0.min(*a), r.1.max(*a));
            }
        }
        Some(Sensitivity {
            motion: range.iter().map(|(lo, hi)| hi - lo).collect(),
            phi: v.split_off(n),
        })
    }

    /// The tube box of one step of length `h` from `x`, if an a priori
    /// enclosure is found.
    /// Returns the tube box and the rates over it.
    fn tube(
        &self,
        x: &[Interval],
        p: &[Interval],
        h: f64,
        scratch: &mut Vec<Interval>,
    ) -> Option<(Vec<Interval>, Vec<Interval>)> {
        let span = Interval::new(0.0, h);
        let advance = |e: &[Interval], scratch: &mut Vec<Interval>| -> Option<Vec<Interval>> {
            let fe = Flow::eval(&self.field, e, p, scratch);
            let out: Vec<Interval> = x.iter().zip(&fe).map(|(xi, fi)| *xi + span * *fi).collect();
            out.iter()
                .all(|v| v.lo.is_finite() && v.hi.is_finite())
                .then_some(out)
        };
        let widen = |v: &[Interval]| -> Vec<Interval> {
            v.iter()
                .zip(x)
                .map(|(i, xi)| {
                    // A candidate only: the strict inclusion below is what
                    // counts. Room for the motion over the step (what the
                    // candidate adds to `x`), not for `x`'s own width.
                    let motion = (i.width() - xi.width()).max(0.0);
                    let pad = 0.1 * motion + 1e-12 * (1.0 + i.lo.abs().max(i.hi.abs()));
                    Interval::new(i.lo - pad, i.hi + pad)
                })
                .collect()
        };
        let mut e = widen(&advance(x, scratch)?);
        for _ in 0..8 {
            let f = advance(&e, scratch)?;
            if f.iter().zip(&e).all(|(a, b)| a.lo > b.lo && a.hi < b.hi) {
                // F lies in E, so f(F) lies in f(E): the rates over F.
                let rates = Flow::eval(&self.field, &f, p, scratch);
                return Some((f, rates));
            }
            // Grow the candidate to the padded image, where the image left
            // it: padding the whole candidate at every try grew the states
            // the image already fitted, and with them the rates of a state
            // they feed (a flat state fed by a square, `z' = 1000 y^2` from
            // `y = z = 0`, chased its own growing image for good).
            e = e.iter().zip(widen(&f)).map(|(b, a)| a.hull(b)).collect();
        }
        None
    }

    /// The Lagrange remainder of a step of length `h`, per component:
    /// `h²/2 · (Df·f)(tube)` at order 2, `h³/6 · (D(Df·f)·f)(tube)` at
    /// order 3, for a twice differentiable field (`None` otherwise): shared
    /// by the end box and the zonotope.
    fn remainder(
        &self,
        p: &[Interval],
        h: f64,
        tube: &[Interval],
        order: u32,
        scratch: &mut Vec<Interval>,
    ) -> Option<Vec<Interval>> {
        let (_, accel) = self.second.as_ref()?;
        let hh = Interval::point(h);
        let (tape, factor) = match (order, &self.third) {
            (3, Some((_, jerk))) => (jerk, hh * hh * hh / Interval::point(6.0)),
            _ => (accel, hh * hh * Interval::point(0.5)),
        };
        let g = Flow::eval(tape, tube, p, scratch);
        Some(g.into_iter().map(|gi| factor * gi).collect())
    }

    /// At order 3, `h²/2 · (Df·f)(x)` and `h²/2 · D(Df·f)(x)` (row-major):
    /// the second-order term and its Jacobian, moved out of the remainder
    /// into the step's map. `None` at order 2.
    fn second_order_term(
        &self,
        x: &[Interval],
        p: &[Interval],
        h: f64,
        order: u32,
        scratch: &mut Vec<Interval>,
    ) -> Option<(Vec<Interval>, Vec<Interval>)> {
        let ((_, accel), Some((jac2, _))) = (self.second.as_ref()?, &self.third) else {
            return None;
        };
        if order != 3 {
            return None;
        }
        let hh = Interval::point(h);
        let half_h2 = hh * hh * Interval::point(0.5);
        let a = Flow::eval(accel, x, p, scratch);
        let da = Flow::eval(jac2, x, p, scratch);
        Some((
            a.into_iter().map(|v| half_h2 * v).collect(),
            da.into_iter().map(|v| half_h2 * v).collect(),
        ))
    }

    /// The end box of a step of length `h` from `x` with tube box `tube`
    /// and (for a twice differentiable field) remainder `remainder` of
    /// Taylor order `order`.
    #[allow(clippy::too_many_arguments)]
    fn end(
        &self,
        x: &[Interval],
        p: &[Interval],
        h: f64,
        tube: &[Interval],
        remainder: Option<&[Interval]>,
        order: u32,
        scratch: &mut Vec<Interval>,
    ) -> Vec<Interval> {
        let n = self.n;
        let hh = Interval::point(h);
        let (Some((jac, _)), Some(rem)) = (&self.second, remainder) else {
            let ft = Flow::eval(&self.field, tube, p, scratch);
            return x.iter().zip(&ft).map(|(xi, fi)| *xi + hh * *fi).collect();
        };
        let fx = Flow::eval(&self.field, x, p, scratch);
        let c: Vec<Interval> = x.iter().map(|v| Interval::point(v.mid())).collect();
        let fc = Flow::eval(&self.field, &c, p, scratch);
        let j = Flow::eval(jac, x, p, scratch);
        // Order 3: `h²/2 (Df·f)` in both forms, its Jacobian in the centred one.
        let zero = Interval::point(0.0);
        let (ax, dax) = self
            .second_order_term(x, p, h, order, scratch)
            .unwrap_or_else(|| (vec![zero; n], vec![zero; n * n]));
        let ac = match self.second_order_term(&c, p, h, order, scratch) {
            Some((a, _)) => a,
            None => vec![zero; n],
        };
        (0..n)
            .map(|i| {
                let natural = x[i] + hh * fx[i] + ax[i];
                let mut centred = c[i] + hh * fc[i] + ac[i];
                for k in 0..n {
                    let d = if i == k {
                        Interval::point(1.0)
                    } else {
                        Interval::point(0.0)
                    };
                    centred = centred + (d + hh * j[i * n + k] + dax[i * n + k]) * (x[k] - c[k]);
                }
                let first = natural.intersect(&centred).unwrap_or(natural);
                let v = first + rem[i];
                v.intersect(&tube[i]).unwrap_or(v)
            })
            .collect()
    }

    /// The Hessian of the step map `ψ` over `x` (per component and pair, as
    /// [`Flow::hessians`]): `h·H(f)`, plus `h²/2·H(Df·f)` at order 3 (where
    /// `ψ` has that term, see [`Flow::second_order_term`]). `None` where a
    /// Hessian is missing.
    fn step_hessian(
        &self,
        x: &[Interval],
        p: &[Interval],
        h: f64,
        order: u32,
        scratch: &mut Vec<Interval>,
    ) -> Option<Vec<Interval>> {
        let (hf, ha) = self.hessians.as_ref()?;
        let hh = Interval::point(h);
        let f = Flow::eval(hf, x, p, scratch);
        if order == 3 && self.third.is_some() {
            let a = Flow::eval(ha.as_ref()?, x, p, scratch);
            let half_h2 = hh * hh * Interval::point(0.5);
            Some(
                f.iter()
                    .zip(&a)
                    .map(|(fi, ai)| hh * *fi + half_h2 * *ai)
                    .collect(),
            )
        } else {
            Some(f.into_iter().map(|fi| hh * fi).collect())
        }
    }

    /// One step of the zonotope `set` (every state, also in the box `x`),
    /// of length `h` with the step's remainder `remainder` of Taylor order
    /// `order`: the next zonotope, or `None` for a field without second
    /// derivatives or a step whose numbers are not finite.
    ///
    /// With the step map's Hessian, Taylor's theorem at the centre `c`:
    /// `ψ(c + d) = ψ(c) + Dψ(c)·d + ½ dᵀ Hψ(ξ) d` with `ξ` in a box around
    /// `c` and every state. For `d = G₀u₀ + s` (`G₀u₀` the initial box's
    /// image, `s` the error generators and `Q(u₀)`), `Dψ(c)` moves `G` and
    /// `Q`, `½ (G₀u₀)ᵀ Hψ(c) (G₀u₀)` joins `Q`, and the fresh error box
    /// takes only what is of third order in the set's width (or holds an
    /// error generator): `(G₀u₀)ᵀ Hψ(c) s + ½ sᵀ Hψ(c) s` and
    /// `½ dᵀ (Hψ(ξ) - Hψ(c)) d`, each enclosed with the boxes of its
    /// parts. Without it, `G` moves by the mean-value form over that box,
    /// whose spread (of first order in the width) times `G` is the error.
    #[allow(clippy::too_many_arguments)]
    fn zonotope_step(
        &self,
        set: &Zonotope,
        x: &[Interval],
        p: &[Interval],
        h: f64,
        remainder: Option<&[Interval]>,
        order: u32,
        error_order: usize,
        scratch: &mut Vec<Interval>,
    ) -> Option<Zonotope> {
        let n = self.n;
        let (jac, _) = self.second.as_ref()?;
        let rem = remainder?;
        let hh = Interval::point(h);
        let c: Vec<Interval> = set.c.iter().map(|v| Interval::point(*v)).collect();
        // A box holding the segment from c to every state.
        let around: Vec<Interval> = x.iter().zip(&c).map(|(a, b)| a.hull(b)).collect();
        let quadratic = self
            .step_hessian(&around, p, h, order, scratch)
            .and_then(|over| Some((over, self.step_hessian(&c, p, h, order, scratch)?)));
        // The Jacobian moves the generators: at c with the Hessian, over
        // the box around the set without it.
        let at: &[Interval] = if quadratic.is_some() { &c } else { &around };
        let j = Flow::eval(jac, at, p, scratch);
        let fc = Flow::eval(&self.field, &c, p, scratch);
        // Order 3: J gains `h²/2 D(Df·f)`, ψ(c) gains `h²/2 (Df·f)(c)`.
        let zero = Interval::point(0.0);
        let dax = match self.second_order_term(at, p, h, order, scratch) {
            Some((_, d)) => d,
            None => vec![zero; n * n],
        };
        let ac = match self.second_order_term(&c, p, h, order, scratch) {
            Some((a, _)) => a,
            None => vec![zero; n],
        };
        let psi: Vec<Interval> = (0..n).map(|i| c[i] + hh * fc[i] + ac[i] + rem[i]).collect();
        // J = I + h Df (+ h²/2 D(Df·f) at order 3), row-major.
        let jm: Vec<Interval> = (0..n * n)
            .map(|e| {
                let id = if e / n == e % n { 1.0 } else { 0.0 };
                Interval::point(id) + hh * j[e] + dax[e]
            })
            .collect();
        let (c2, g, mut fresh) = moved(set, &psi, &jm);
        let q = match &quadratic {
            Some((over, centre)) => self.quadratic_terms(set, &jm, over, centre, &mut fresh),
            None => {
                // Without the Hessian a `Q` is boxed into the fresh error,
                // moved by `J` (there is none where no Hessian was ever
                // available, the only case so far).
                box_quadratic(set, &jm, &mut fresh);
                Vec::new()
            }
        };
        reduced(c2, g, q, &fresh, error_order)
    }

    /// The zonotope step for inputs that vary in time within `p`
    /// ([`EnclosureOptions::varying_inputs`]), for a once differentiable
    /// field (`None` otherwise, or where an a priori enclosure fails). For
    /// one input path `u`, the end state from `x₀ = c + G·u₀` is
    /// `ψ(c) + Φ̄ (x₀ - c)`, where `ψ(c)`, the end of `c`'s own trajectory,
    /// lies in `c + h·f(F_c, P)` (`F_c` its tube), and `Φ̄` is the mean of
    /// the sensitivities `Φ(h)` of the trajectories from the segment between
    /// `c` and `x₀`, each `I + ∫ Df(x(s), u(s)) Φ(s) ds`. Those trajectories
    /// lie in the tube `F` of the box around the set and `c`, and their
    /// sensitivities in an a priori enclosure `E`
    /// (`I + [0, h]·Df(F, P)·E` inside `E`), so `Φ̄` lies in the interval
    /// matrix `I + h·Df(F, P)·E`, which moves the generators as `J` does in
    /// [`Flow::zonotope_step`]. Nothing here takes a derivative along a
    /// trajectory: the step holds for every measurable `u(t)` in `P`.
    fn varying_step(
        &self,
        set: &Zonotope,
        x: &[Interval],
        p: &[Interval],
        h: f64,
        error_order: usize,
        scratch: &mut Vec<Interval>,
    ) -> Option<Zonotope> {
        let n = self.n;
        let (jac, _) = self.second.as_ref()?;
        let hh = Interval::point(h);
        let c: Vec<Interval> = set.c.iter().map(|v| Interval::point(*v)).collect();
        let (_, centre_rates) = self.tube(&c, p, h, scratch)?;
        let psi: Vec<Interval> = (0..n).map(|i| c[i] + hh * centre_rates[i]).collect();
        let around: Vec<Interval> = x.iter().zip(&c).map(|(a, b)| a.hull(b)).collect();
        let (tube, _) = self.tube(&around, p, h, scratch)?;
        let j = Flow::eval(jac, &tube, p, scratch);
        let e = sensitivity_tube(&j, n, h)?;
        let jm = identity_plus(&j, &e, n, hh);
        let (c2, g, mut fresh) = moved(set, &psi, &jm);
        box_quadratic(set, &jm, &mut fresh);
        reduced(c2, g, Vec::new(), &fresh, error_order)
    }

    /// The next quadratic coefficients of `set` moved by `jm` (`Dψ(c)`,
    /// row-major) with the step map's Hessians over the box around the set
    /// (`over`) and at its centre (`centre`), adding to `fresh` what they
    /// leave out (see [`Flow::zonotope_step`]).
    fn quadratic_terms(
        &self,
        set: &Zonotope,
        jm: &[Interval],
        over: &[Interval],
        centre: &[Interval],
        fresh: &mut [Interval],
    ) -> Vec<f64> {
        let n = self.n;
        let pairs = pairs(n);
        let count = pairs.len();
        let zero = Interval::point(0.0);
        // `Q` so far (none before the first step that made one).
        let zeros;
        let old: &[f64] = if set.q.is_empty() {
            zeros = vec![0.0; n * count];
            &zeros
        } else {
            &set.q
        };
        let symmetric = |r: f64| Interval::new(-r, r);
        // The boxes of `G₀u₀`, of `s` (the error generators and `Q`) and
        // of `d`, their sum.
        let all: Vec<usize> = (0..n).collect();
        let errors: Vec<usize> = (n..set.columns()).collect();
        let initial: Vec<Interval> = column_box(&set.g, n, &all)
            .into_iter()
            .map(symmetric)
            .collect();
        let rest: Vec<Interval> = column_box(&set.g, n, &errors)
            .into_iter()
            .enumerate()
            .map(|(a, r)| symmetric(r) + set.quadratic_range(a))
            .collect();
        let whole: Vec<Interval> = initial.iter().zip(&rest).map(|(a, b)| *a + *b).collect();
        let half = Interval::point(0.5);
        let mut q = vec![0.0; n * count];
        for i in 0..n {
            // The Hessian's entries that are not exactly zero, `(a, b)` with
            // `a <= b`, at the centre and their spread over the box (fields
            // of low degree have few: Laub-Loomis's bilinear field, two per
            // component of `f`).
            let entries: Vec<(usize, usize, Interval, Interval)> = pairs
                .iter()
                .enumerate()
                .filter_map(|(pi, &(a, b))| {
                    let hc = centre[i * count + pi];
                    let ho = over[i * count + pi];
                    let zero_entry = |v: &Interval| v.lo == 0.0 && v.hi == 0.0;
                    (!(zero_entry(&hc) && zero_entry(&ho))).then(|| (a, b, hc, ho - hc))
                })
                .collect();
            // `W = Hψ_i(c) G₀` (n × n, row a, column k), and which rows of
            // it are not zero.
            let mut w = vec![zero; n * n];
            let mut used = vec![false; n];
            let mut left = zero;
            for &(a, b, hc, spread) in &entries {
                for k in 0..n {
                    w[a * n + k] = w[a * n + k] + hc * Interval::point(set.g[k * n + b]);
                    if a != b {
                        w[b * n + k] = w[b * n + k] + hc * Interval::point(set.g[k * n + a]);
                    }
                }
                used[a] = true;
                used[b] = true;
                // What `Q` leaves out, for `(a, b)` and (off the diagonal)
                // `(b, a)`.
                let term = |a: usize, b: usize| {
                    hc * (initial[a] * rest[b] + half * rest[a] * rest[b])
                        + half * spread * whole[a] * whole[b]
                };
                left = left + term(a, b);
                if a != b {
                    left = left + term(b, a);
                }
            }
            for (pi, &(j, k)) in pairs.iter().enumerate() {
                // `(Dψ(c) Q)_i` plus `½ g_jᵀ H g_j` (j = k) or `g_jᵀ H g_k`.
                let moved = (0..n).fold(zero, |acc, l| {
                    acc + jm[i * n + l] * Interval::point(old[l * count + pi])
                });
                let form = (0..n).filter(|&a| used[a]).fold(zero, |acc, a| {
                    acc + Interval::point(set.g[j * n + a]) * w[a * n + k]
                });
                let form = if j == k { form * half } else { form };
                let v = moved + form;
                let m = v.mid();
                q[i * count + pi] = m;
                fresh[i] = fresh[i] + ((v - Interval::point(m)) * monomial_range(j, k)).abs();
            }
            fresh[i] = fresh[i] + left.abs();
        }
        q
    }

    /// Encloses every trajectory from `initial` (inputs `p`) over
    /// `[0, horizon]`.
    pub fn enclose(
        &self,
        initial: &[Interval],
        p: &[Interval],
        horizon: f64,
        options: &EnclosureOptions,
    ) -> Result<Enclosure, EnclosureError> {
        self.enclose_while(initial, p, horizon, options, &mut |_| true)
    }

    /// [`Flow::enclose`], stopping with [`EnclosureError::Left`] at the
    /// first step for which `keep` is false (a step that may leave the
    /// region the trajectories must stay in: the rest is not needed).
    pub fn enclose_while(
        &self,
        initial: &[Interval],
        p: &[Interval],
        horizon: f64,
        options: &EnclosureOptions,
        keep: &mut dyn FnMut(&TubeStep) -> bool,
    ) -> Result<Enclosure, EnclosureError> {
        if initial.len() != self.n {
            return Err(EnclosureError::Arguments(format!(
                "{} bounds for {} states",
                initial.len(),
                self.n
            )));
        }
        if !(horizon.is_finite() && horizon > 0.0) {
            return Err(EnclosureError::Arguments(format!(
                "horizon {horizon} is not positive"
            )));
        }
        if !options.varying_inputs && !matches!(options.order, 2 | 3) {
            return Err(EnclosureError::Arguments(format!(
                "Taylor order {} (2 or 3)",
                options.order
            )));
        }
        let order = options.order;
        let fine = options.steps.max(1) as f64 * 2f64.powi(options.halvings as i32);
        // The quantum, rounded up: `fine * quantum >= horizon` exactly. With
        // a power-of-two `fine` the division is exact (for a normal
        // quotient) and the steps end at the horizon itself.
        let quantum = {
            let q = horizon / fine;
            let exact = (fine as u64).is_power_of_two() && q.is_normal() && q * fine == horizon;
            if exact { q } else { q.next_up() }
        };
        let total = options.steps.max(1) as u64 * (1u64 << options.halvings);
        let mut done = 0u64;
        let mut x = initial.to_vec();
        let mut set = (self.second.is_some() || self.kinks.is_some())
            .then_some(())
            .filter(|_| options.zonotope)
            .map(|_| Zonotope::of_box(initial));
        let mut steps = Vec::new();
        let mut scratch = Vec::new();
        // A step starts one level above the last step's (at most the
        // largest): a field that needed halved steps (a stiff one) does not
        // fail its a priori enclosure at every level again at every step.
        let mut next_level = options.halvings;
        while done < total {
            let mut level = next_level;
            let (tube, rates, remainder, mut end, h, size, variant) = loop {
                // A power of two, so that `h` is exact and the lengths sum
                // to `total` quanta.
                let left = total - done;
                let size = (1u64 << level).min(1u64 << (63 - left.leading_zeros()));
                let h = quantum * size as f64;
                if let Some((tube, rates)) = self.tube(&x, p, h, &mut scratch) {
                    if options.varying_inputs {
                        // `X + h·f(F, P)`: the mean rate of any input path.
                        let end = self.end(&x, p, h, &tube, None, 1, &mut scratch);
                        break (tube, rates, None, end, h, size, None);
                    }
                    // Over a tube clear of every kink, the smooth field
                    // that equals this one there takes the step.
                    let variant = self
                        .kinks
                        .as_ref()
                        .and_then(|k| k.variant_on(&tube, p, &mut scratch));
                    let flow = variant.as_deref().unwrap_or(self);
                    let remainder = flow.remainder(p, h, &tube, order, &mut scratch);
                    let end = flow.end(&x, p, h, &tube, remainder.as_deref(), order, &mut scratch);
                    break (tube, rates, remainder, end, h, size, variant);
                }
                if level == 0 {
                    return Err(EnclosureError::NoApriori {
                        step: h,
                        from: quantum * done as f64,
                    });
                }
                level -= 1;
            };
            // The zonotope's box tightens the end box (both hold
            // every end state); a step it cannot take drops it for good.
            let flow = variant.as_deref().unwrap_or(self);
            // A field with kinks loses its zonotope over a step that meets
            // one (first order only there), and starts a new one from the
            // box at the next step clear of them.
            if set.is_none() && variant.is_some() && options.zonotope {
                set = Some(Zonotope::of_box(&x));
            }
            set = set.and_then(|s| {
                let e = options.error_order;
                if options.varying_inputs {
                    return flow.varying_step(&s, &x, p, h, e, &mut scratch);
                }
                flow.zonotope_step(&s, &x, p, h, remainder.as_deref(), order, e, &mut scratch)
            });
            if let Some(s) = &set {
                for (e, b) in end.iter_mut().zip(s.hull()) {
                    if let Some(v) = e.intersect(&b) {
                        *e = v;
                    }
                }
            }
            if end
                .iter()
                .chain(&tube)
                .any(|v| v.width().is_nan() || v.width() > options.max_width)
            {
                return Err(EnclosureError::Diverges {
                    at: quantum * (done + size) as f64,
                });
            }
            let step = TubeStep {
                from: quantum * done as f64,
                to: quantum * (done + size) as f64,
                length: h,
                start: x.clone(),
                rates,
                tube,
                end: end.clone(),
            };
            if !keep(&step) {
                return Err(EnclosureError::Left { at: step.to });
            }
            steps.push(step);
            next_level = (level + 1).min(options.halvings);
            x = end;
            done += size;
        }
        Ok(Enclosure {
            steps,
            covered: quantum * total as f64,
        })
    }
}
