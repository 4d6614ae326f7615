//! Certified barrier synthesis (the role FOSSIL plays in the paper):
//! simulate, build and bloat the working region, then a CEGIS loop of an LP
//! learner and the sound verifier, escalating the bloat on failure.
//!
//! The learner. The template is linear in its coefficients `a`, so every
//! sampled condition is a linear constraint on `a`:
//!
//! * `B(a, x) <= -m` at samples of X0;
//! * `B(a, x) >= m` at samples of the unsafe set within Xb and, in closed
//!   mode, of the boundary of Xb;
//! * `L(a, x) + μ B(a, x) <= -m` at samples of Xb, for a fixed `μ >= 0`
//!   (which implies `L < 0` wherever `B = 0`).
//!
//! Each row is divided by the norm of its monomial vector, so the margin
//! `m` is relative. The scale of `a` is free; `|a_i| <= 1` fixes it. Among
//! feasible `a` the LP maximises the mean of `B` over samples of Xb: the
//! tightest reach set `{B <= 0} ∩ Xb` the samples allow (without it,
//! `B ≡ -1` would satisfy working-region mode). A seed (the previous
//! certificate of a sweep) is tried as is first, then kept close by an L1
//! penalty. Candidates are checked against a larger sample pool in `f64`
//! (violations join the LP), then by the sound verifier, whose
//! counterexamples join the LP too. Only the verifier's proof certifies.
//!
//! Alternative not built: gradient descent on hinge losses. The LP decides
//! the same linear constraints exactly and in milliseconds, which is what
//! the 2-second budget per instance needs.

pub mod guarantee;
pub mod lyapunov;
pub mod settle;
#[cfg(feature = "sos")]
pub mod sos;

use crate::exec::function::CompileError;
use crate::exec::function::{FunctionSpec, Interpreter, VectorFunction};
use crate::ir::{Mode, Problem, Spec};
use crate::model::BarrierModel;
use crate::model::formula::membership;
use crate::model::instance::{Instance, InstanceError};
use crate::sim::integrate::{Field, IntegrationError, in_box};
use crate::sim::region::{Bloat, WorkingRegion};
use crate::sim::simulate::{self, BoxBounds, CompiledField, Settings, Simulation};
use crate::symbolic::rational::{Rational, exact_all, rational_from_f64, to_f64};
use crate::verify::{self, Options, Report, SolverChoice, Verdict};
use microlp::{ComparisonOp, OptimizationDirection};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::Cell;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// Why a synthesis could not run (a certificate not found is not an
/// error: it is a [`Synthesis`] with `certified: false`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SynthError {
    /// The instance is not one synthesis can start from.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// The field, monomials or Lie derivatives could not be compiled.
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// A simulated trajectory failed (non-finite or blown up).
    #[error(transparent)]
    Simulation(#[from] IntegrationError),
}

/// Settings of one synthesis.
#[derive(Clone, Debug)]
pub struct SynthOptions {
    /// Total time budget (simulation, learning and verification).
    pub timeout: Duration,
    /// Certificate conditions to prove.
    pub mode: Mode,
    /// Escalating bloat values.
    pub bloats: Vec<Bloat>,
    /// Seed of every random choice.
    pub seed: u64,
    /// A previous certificate to start from (a sweep's last solution).
    pub seed_coefficients: Option<Vec<f64>>,
    /// Per-condition time limit of the verifier on the seed as is: the
    /// learner's own (a sweep's seed is one of many), or longer for a seed
    /// built to be proved (a Lyapunov candidate, see [`lyapunov`]).
    pub seed_check_limit: Duration,
    /// Simulation settings.
    pub simulation: Settings,
    /// Most CEGIS iterations per bloat value.
    pub max_iterations: usize,
    /// How far inside the learner's feasible set to move a proved
    /// certificate (see [`Interior`]): an interior certificate tolerates
    /// perturbation (a MetaNN's prediction error) better than the tightest
    /// one.
    pub interior: Interior,
    /// Weight of `Σ |a_i - s_i|` against tightness when a seed `s` is
    /// given (0.5: tightness first; large: the certified certificate
    /// nearest the seed).
    pub seed_weight: f64,
    /// Which learner proposes candidates.
    pub learner: Learner,
    /// Prove on the problem's own working region set (any shape whose
    /// coordinates are bounded: a ball, an ellipsoid, a polytope), with the
    /// given region only as the box the learner samples in (points outside
    /// the set are dropped): how `--region declared` takes a region that
    /// is not a box or an octagon.
    pub on_declared_set: bool,
}

/// Which learner proposes candidates; the sound verifier judges every one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Learner {
    /// The sampled LP described above, in a CEGIS loop.
    Lp,
    /// The sum-of-squares program (see `synth/sos.rs`), for polynomial
    /// problems: one semidefinite program per decay rate, no sampling.
    Sos,
    /// The SOS program first where it applies (polynomial problems, when
    /// built with it), then the LP.
    Auto,
}

impl Learner {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Learner::Lp => "lp",
            Learner::Sos => "sos",
            Learner::Auto => "auto",
        }
    }
}

impl SynthOptions {
    /// A search within `timeout` for `mode` over `bloats`, simulating with
    /// `simulation` and seeded by its seed: no seed certificate, 30
    /// iterations per bloat value, no interior step.
    pub fn new(timeout: Duration, mode: Mode, bloats: Vec<Bloat>, simulation: Settings) -> Self {
        SynthOptions {
            timeout,
            mode,
            bloats,
            seed: simulation.seed,
            seed_coefficients: None,
            seed_check_limit: LP_CHECK_LIMIT,
            simulation,
            max_iterations: 30,
            interior: Interior::NONE,
            seed_weight: 0.5,
            learner: Learner::Lp,
            on_declared_set: false,
        }
    }
}

/// How far inside the learner's feasible set to move a proved certificate.
/// After a proof the learner is re-solved on the same sampled constraints
/// with raised margins, still maximising tightness, and the result is kept
/// if it is proved too. The fractions and the margin are in `[0, 1]`; zero
/// (the default) keeps the tightest certificate on the first bloat value
/// that proves one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Interior {
    /// `β`: every row's margin raised to `β` times the largest common
    /// margin the constraints allow (1: the margin-maximising certificate).
    pub all: f64,
    /// `β_f`: the flow margin raised at the proved certificate's zero set,
    /// where the flow condition is decided: rows `dB/dt <= -δ |l(z)|` at
    /// its zeros z, with δ `β_f` times the largest the other rows allow at
    /// their margins (see `interior_learn`). The initial and boundary
    /// rows often bound the common margin (X0 must fit inside `{B <= 0}`,
    /// and that inside Xb), and the sampled flow rows are bound near an
    /// equilibrium, which leaves the flow condition, the one a prediction
    /// error breaks, with almost none; this raises it alone.
    pub flow: f64,
    /// A flow margin to reach by escalating the bloat: a proved
    /// certificate whose flow margin at its zero set (the least
    /// coefficient error, unit norm in the learner's scaled basis, that
    /// could make `dB/dt` vanish at the zero points found along segments
    /// from X0's centre) is below this is kept only if no larger bloat
    /// value gives one that reaches it (then the largest margin found
    /// wins). Where Xb leaves the invariant sets no room, every certificate
    /// is nearly tangent to the flow, and a little more room makes robust
    /// ones possible, at the cost of a looser reach set there. 0: the
    /// first bloat value that proves a certificate, as without it.
    pub min_flow_margin: f64,
}

impl Interior {
    /// No interior step: the tightest certificate.
    pub const NONE: Interior = Interior {
        all: 0.0,
        flow: 0.0,
        min_flow_margin: 0.0,
    };

    /// Whether a proved certificate is moved inside.
    pub fn moves(&self) -> bool {
        self.all > 0.0 || self.flow > 0.0
    }

    /// Whether a proved certificate can be replaced (moved inside, or
    /// passed over for a larger bloat value).
    pub fn any(&self) -> bool {
        self.moves() || self.min_flow_margin > 0.0
    }
}

pub use crate::verify::certificate::StageTimes;
use crate::verify::certificate::{CertificateBody, Number, Record, RegionRow};

/// The result of a synthesis.
#[derive(Clone, Debug)]
pub struct Synthesis {
    /// Whether a certificate was proved.
    pub certified: bool,
    /// Coefficients (f64, in basis order); exactly these were verified.
    pub coefficients: Vec<f64>,
    /// The bloat that succeeded (or the last tried).
    pub bloat: Bloat,
    /// The bloated working region the certificate was proved on.
    pub region: WorkingRegion,
    /// CEGIS iterations in total.
    pub iterations: usize,
    /// Whether the seed was certified as is.
    pub seeded: bool,
    /// Per-stage times.
    pub stages: StageTimes,
    /// Wall time.
    pub seconds: f64,
    /// The simulation (for plots).
    pub simulation: Simulation,
    /// The last verification report.
    pub report: Option<Report>,
    /// Why it failed, if it did.
    pub failure: Option<String>,
    /// The simulation rules out a certificate of any template degree, in
    /// any region built around the trajectories (the `failure` says how):
    /// a simulated trajectory enters the unsafe set, or, in closed mode,
    /// no bounded invariant holds them (see
    /// [`Synthesis::no_bounded_invariant`]). Escalating is then pointless.
    pub simulation_rules_out: bool,
    /// Closed mode only: the simulation shows that no bounded invariant
    /// holds the trajectories (one leaves every bounded box tried, or they
    /// come to rest on a continuum of rest points) and none enters the
    /// unsafe set, while a certificate that holds on `[0, T]` may exist.
    pub no_bounded_invariant: bool,
    /// The template's monomials (the basis the coefficients are in), so
    /// that the record is written without rebuilding the model.
    pub basis: Vec<crate::symbolic::Expr>,
    /// The learner whose candidate was proved (`None`: not certified, or
    /// the seed proved as is).
    pub learner: Option<Learner>,
    /// The conditions were proved on the problem's own working region set,
    /// `region` being only the box sampled in
    /// ([`SynthOptions::on_declared_set`]).
    pub on_declared_set: bool,
}

/// The learner's basis: the template's monomials, in scaled coordinates
/// `z_j = (x_j - c_j) / s_j` (centre and half-width of the region, rounded
/// to short binary fractions) for time-augmented problems, whose time axis
/// and spatial extents differ most, so that every monomial ranges over
/// about [-1, 1]. The scaled basis spans the same polynomials;
/// [`Basis::to_original`] maps learned coefficients back. Other problems
/// learn in the template's basis: on the car's working-region problems
/// scaling made synthesis slower without raising its success.
struct Basis<'a> {
    /// Interpreted monomials and Lie derivatives of this instance...
    owned: Option<(Interpreter, Interpreter)>,
    /// ... or a family's compiled ones with this instance's held inputs.
    shared: Option<(&'a LearnerBasis, Vec<f64>)>,
    n: usize,
    /// Column `i`: the scaled monomial `i` in the original basis.
    matrix: Vec<Vec<f64>>,
    inverse: Option<nalgebra::DMatrix<f64>>,
    /// The values of the held inputs known only by range that the Lie
    /// derivatives are evaluated at (one empty scenario without them):
    /// a flow row at a point is one row per scenario.
    scenarios: Vec<Vec<f64>>,
}

/// `v` rounded to a power of two (for scales) or to a multiple of `unit`.
fn short(v: f64, unit: f64) -> f64 {
    if unit > 0.0 {
        (v / unit).round() * unit
    } else if v > 0.0 {
        2f64.powi(v.log2().round() as i32)
    } else {
        1.0
    }
}

/// The template's monomials and their Lie derivatives for a family
/// problem, JIT-compiled once with the held inputs as arguments, so that a
/// loop synthesizing many instances of the family (the planner) does not
/// rebuild and interpret them for each.
pub struct LearnerBasis {
    m: crate::exec::jit::Jit,
    l: crate::exec::jit::Jit,
    inputs: Vec<String>,
    template: usize,
}

impl LearnerBasis {
    /// Compiles the basis of `problem` (inputs without values stay
    /// arguments, in the order of [`LearnerBasis::inputs`]).
    pub fn compile(spec: &Spec, problem: &Problem) -> Result<LearnerBasis, CompileError> {
        let model = BarrierModel::build(spec, problem);
        let inputs: Vec<String> = model
            .symbolic_inputs
            .iter()
            .map(|s| s.name.clone())
            .collect();
        let fs = |outputs: &Vec<crate::symbolic::Expr>| FunctionSpec {
            outputs: outputs.clone(),
            x: model.states.clone(),
            p: inputs.clone(),
        };
        let m = crate::exec::jit::Jit::compile(&fs(&model.basis))?;
        let l = crate::exec::jit::Jit::compile(&fs(&model.lie_basis))?;
        Ok(LearnerBasis {
            m,
            l,
            inputs,
            template: problem.template,
        })
    }

    /// Names of the held inputs the basis takes as arguments.
    pub fn inputs(&self) -> &[String] {
        &self.inputs
    }
}

impl<'a> Basis<'a> {
    fn new(
        model: &BarrierModel,
        spec: &Spec,
        problem: &Problem,
        bbox: &[(f64, f64)],
        shared: Option<(&'a LearnerBasis, Vec<f64>)>,
        scenarios: Vec<Vec<f64>>,
    ) -> Result<Basis<'a>, CompileError> {
        if let Some((lb, p)) = shared
            && problem.time.is_none()
            && lb.template == problem.template
            && p.len() == lb.inputs.len()
        {
            let n = model.basis.len();
            let identity = (0..n)
                .map(|k| (0..n).map(|i| if i == k { 1.0 } else { 0.0 }).collect())
                .collect();
            return Ok(Basis {
                owned: None,
                shared: Some((lb, p)),
                n,
                matrix: identity,
                inverse: Some(nalgebra::DMatrix::identity(n, n)),
                scenarios: vec![Vec::new()],
            });
        }
        let template = &spec.templates[problem.template];
        let map: Vec<(Rational, Rational)> = template
            .states
            .iter()
            .map(|&j| {
                if problem.time.is_none() {
                    return (
                        Rational::from_integer(1.into()),
                        Rational::from_integer(0.into()),
                    );
                }
                let (lo, hi) = bbox[j];
                let half = short((0.5 * (hi - lo)).max(1e-6), 0.0);
                let centre = short(0.5 * (lo + hi), half / 16.0);
                let q = |v: f64| rational_from_f64(v).expect("finite");
                (q(1.0 / half), q(-centre / half))
            })
            .collect();
        let (monomials, matrix) = template.affine_change(&spec.states, &map);
        let lies: Vec<crate::symbolic::Expr> = monomials
            .iter()
            .map(|m| crate::model::lie_derivative(m, &model.states, &model.field))
            .collect();
        // The held inputs without values are arguments, given by the
        // scenarios (without values for them, the functions do not compile).
        let k = model.symbolic_inputs.len();
        let p: Vec<String> = if scenarios.iter().all(|s| s.len() == k) {
            model
                .symbolic_inputs
                .iter()
                .map(|s| s.name.clone())
                .collect()
        } else {
            Vec::new()
        };
        let fs = |outputs: &Vec<crate::symbolic::Expr>| FunctionSpec {
            outputs: outputs.clone(),
            x: model.states.clone(),
            p: p.clone(),
        };
        let m = Interpreter::new(&fs(&monomials))?;
        let l = Interpreter::new(&fs(&lies))?;
        let n = monomials.len();
        let matrix: Vec<Vec<f64>> = matrix
            .iter()
            .map(|row| row.iter().map(to_f64).collect())
            .collect();
        // Without a time axis the change is the identity: its inverse is
        // too (inverting it as a dense matrix cost 3-5 s at degree 6 in 7
        // states, 1716 monomials, more than the search had).
        let identity = matrix.iter().enumerate().all(|(k, row)| {
            row.iter()
                .enumerate()
                .all(|(i, v)| *v == if i == k { 1.0 } else { 0.0 })
        });
        let inverse = if identity {
            Some(nalgebra::DMatrix::identity(n, n))
        } else {
            nalgebra::DMatrix::from_fn(n, n, |k, i| matrix[k][i]).try_inverse()
        };
        Ok(Basis {
            owned: Some((m, l)),
            shared: None,
            n,
            matrix,
            inverse,
            scenarios,
        })
    }

    /// Monomials and Lie derivatives at each point under each scenario
    /// (point-major: a point's scenarios in turn), through the batch
    /// evaluators (SIMD lanes for a compiled family basis).
    fn eval_many(&self, pts: &[Vec<f64>]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let count = pts.len();
        let xs = Self::lanes(pts);
        let m = self.monomials_at(count, &xs);
        let mut l = Vec::with_capacity(self.scenarios.len());
        for p in &self.scenarios {
            let mut out = vec![0.0; self.n * count];
            match (&self.shared, &self.owned) {
                (Some((lb, p)), _) => lb.l.eval_batch(count, &xs, p, &mut out),
                (None, Some((_, li))) => li.eval_batch(count, &xs, p, &mut out),
                (None, None) => unreachable!("a basis has its functions"),
            }
            l.push(out);
        }
        let column = |v: &[f64], j: usize| (0..self.n).map(|k| v[k * count + j]).collect();
        (0..count)
            .flat_map(|j| l.iter().map(move |l| (j, l)))
            .map(|(j, l)| (column(&m, j), column(l, j)))
            .collect()
    }

    /// The monomials at each point, with no Lie derivatives (an empty
    /// second part): what the rows of `init`, `unsafe` and `boundary`
    /// need, one per point whatever the scenarios.
    fn eval_monomials(&self, pts: &[Vec<f64>]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let count = pts.len();
        let m = self.monomials_at(count, &Self::lanes(pts));
        let column = |j: usize| (0..self.n).map(|k| m[k * count + j]).collect();
        (0..count).map(|j| (column(j), Vec::new())).collect()
    }

    /// What rows of condition `kind` (see [`rows_of`]) are made from.
    fn eval_for(&self, kind: u8, pts: &[Vec<f64>]) -> Vec<(Vec<f64>, Vec<f64>)> {
        match kind {
            0 | 1 => self.eval_monomials(pts),
            _ => self.eval_many(pts),
        }
    }

    /// `pts` in structure-of-arrays layout.
    fn lanes(pts: &[Vec<f64>]) -> Vec<f64> {
        let dim = pts.first().map_or(0, Vec::len);
        (0..dim)
            .flat_map(|i| pts.iter().map(move |x| x[i]))
            .collect()
    }

    /// The monomials at `count` points `xs` (structure of arrays), in
    /// structure of arrays (the monomials take no inputs).
    fn monomials_at(&self, count: usize, xs: &[f64]) -> Vec<f64> {
        let mut m = vec![0.0; self.n * count];
        match (&self.shared, &self.owned) {
            (Some((lb, p)), _) => lb.m.eval_batch(count, xs, p, &mut m),
            (None, Some((mi, _))) => {
                // Inputs a monomial never reads: any values do.
                let p = &self.scenarios[0];
                mi.eval_batch(count, xs, p, &mut m)
            }
            (None, None) => unreachable!("a basis has its functions"),
        }
        m
    }

    /// Coefficients in the template's own basis.
    fn to_original(&self, b: &[f64]) -> Vec<f64> {
        self.matrix.iter().map(|row| dot(row, b)).collect()
    }

    /// Coefficients in the scaled basis (for seeds).
    fn scaled(&self, a: &[f64]) -> Option<Vec<f64>> {
        let inv = self.inverse.as_ref()?;
        let v = inv * nalgebra::DVector::from_column_slice(a);
        Some(v.iter().copied().collect())
    }
}

/// A sampled condition: `sense * a·row <= -margin` after normalisation.
#[derive(Clone)]
struct Row {
    coefficients: Vec<f64>,
}

fn normalised(v: Vec<f64>) -> Row {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
    Row {
        coefficients: v.into_iter().map(|x| x / norm).collect(),
    }
}

/// Points sampled for each condition: a pool for checking and an active
/// subset in the LP.
struct Samples {
    init: Vec<Vec<f64>>,
    unsafe_: Vec<Vec<f64>>,
    boundary: Vec<Vec<f64>>,
    region: Vec<Vec<f64>>,
}

/// Seeded samples of each condition's set: X0, the unsafe set and the
/// region's points (in `region`, and in `within` when it is given: a
/// declared set sampled in its bounding box), and for closed mode points on
/// the region's boundary.
fn sample(
    spec: &Spec,
    problem: &Problem,
    initial: &BoxBounds,
    (region, within): (&WorkingRegion, Option<&crate::model::formula::Formula>),
    mode: Mode,
    rng: &mut ChaCha8Rng,
    count: usize,
) -> Samples {
    // Long by design: draws the pools of every condition from one RNG in a fixed order,
    // which keeps datasets byte-stable.
    let n = spec.states.len();
    let mut init = simulate::start_points(initial, count / 2, rng.random(), 64);
    init.truncate(count);
    // `initial` bounds a set that is not a box: rows only at its points.
    if !crate::model::instance::initial_is_box(spec, problem) {
        let inside = membership(spec, problem.initial);
        init.retain(|x| inside.holds_at(x, &spec.states));
    }
    // The time state of a time-augmented problem is not a row of the
    // (spatial) region: it ranges over [0, T].
    let time = problem.time.as_ref().map(|a| (a.state, to_f64(&a.horizon)));
    let bbox: Vec<(f64, f64)> = (0..n)
        .map(|i| match time {
            Some((t, horizon)) if t == i => (0.0, horizon),
            _ => {
                let r = region
                    .rows
                    .iter()
                    .find(|r| r.terms.len() == 1 && r.terms[0].0 == i)
                    .expect("regions bound every spatial state");
                (r.lo, r.hi)
            }
        })
        .collect();
    let uniform = |rng: &mut ChaCha8Rng| -> Vec<f64> {
        bbox.iter()
            .map(|&(l, h)| if l < h { rng.random_range(l..=h) } else { l })
            .collect()
    };
    let mut region_pts = Vec::new();
    for _ in 0..count * 20 {
        if region_pts.len() >= count {
            break;
        }
        let x = uniform(rng);
        if region.contains(&x) && within.is_none_or(|w| w.holds_at(&x, &spec.states)) {
            region_pts.push(x);
        }
    }
    let mut unsafe_ = Vec::new();
    if let Some(u) = problem.unsafe_set {
        let f = membership(spec, u);
        // Fewer draws than for the region: the unsafe set often misses the
        // region altogether (the planner's obstacles), and the verifier's
        // counterexamples supply unsafe points where the samples miss.
        for _ in 0..count * 4 {
            if unsafe_.len() >= count {
                break;
            }
            let x = uniform(rng);
            if region.contains(&x)
                && f.holds_at(&x, &spec.states)
                && within.is_none_or(|w| w.holds_at(&x, &spec.states))
            {
                unsafe_.push(x);
            }
        }
    }
    let mut boundary = Vec::new();
    if mode == Mode::Closed {
        // Rays from the centre of X0 through random directions, cut at the
        // region's boundary (the region is convex and contains the centre).
        let c: Vec<f64> = initial.iter().map(|&(l, h)| 0.5 * (l + h)).collect();
        for _ in 0..count {
            let d: Vec<f64> = (0..n)
                .map(|i| match time {
                    Some((t, _)) if t == i => 0.0,
                    _ => rng.random_range(-1.0..1.0) * (bbox[i].1 - bbox[i].0).max(1e-9),
                })
                .collect();
            let mut t = f64::INFINITY;
            for r in &region.rows {
                let nd: f64 = r.terms.iter().map(|(i, s)| s * d[*i]).sum();
                let nc: f64 = r.terms.iter().map(|(i, s)| s * c[*i]).sum();
                if nd > 0.0 {
                    t = t.min((r.hi - nc) / nd);
                } else if nd < 0.0 {
                    t = t.min((r.lo - nc) / nd);
                }
            }
            if t.is_finite() && t > 0.0 {
                // Within a declared set (convex in closed mode, holding the
                // centre), the ray's exit from it, by bisection.
                if let Some(w) = within {
                    let at = |t: f64| -> Vec<f64> {
                        c.iter().zip(&d).map(|(ci, di)| ci + t * di).collect()
                    };
                    let (mut lo, mut hi) = (0.0, t);
                    for _ in 0..40 {
                        let m = 0.5 * (lo + hi);
                        if w.holds_at(&at(m), &spec.states) {
                            lo = m;
                        } else {
                            hi = m;
                        }
                    }
                    t = lo;
                }
                let mut p: Vec<f64> = c.iter().zip(&d).map(|(ci, di)| ci + t * di).collect();
                if let Some((ti, horizon)) = time {
                    p[ti] = rng.random_range(0.0..=horizon);
                }
                boundary.push(p);
            }
        }
    }
    Samples {
        init,
        unsafe_,
        boundary,
        region: region_pts,
    }
}

/// Why the LP learner gave no coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NoCandidate {
    /// The LP is infeasible (or failed), or its pools were still violated
    /// after the last round of added rows.
    Infeasible,
    /// No time for a solve (see [`LpClock`]), or the solve was interrupted.
    OutOfTime,
}

/// How many times the last LP solve's duration must be left for the next
/// one to start: the active rows grow between solves, and the last few
/// solves of a learner call each took up to 1.4 times the one before.
const LP_PACE: f64 = 1.5;

/// The LP learner's clock: the synthesis' deadline and the duration of the
/// last LP solve. microlp looks at its time limit only every 1000 pivots,
/// which on a 70-coefficient LP unoptimised is half a second, so a solve
/// that starts with less time left than it takes overruns the deadline; a
/// solve is started only with [`LP_PACE`] times the last one's left.
struct LpClock {
    deadline: Cell<Instant>,
    last: Cell<Duration>,
}

impl LpClock {
    fn new(deadline: Instant) -> LpClock {
        LpClock {
            deadline: Cell::new(deadline),
            last: Cell::new(Duration::ZERO),
        }
    }

    /// Whether there is no time left for one more solve at the last one's
    /// pace: what follows a search that would start one (sampling a new
    /// region, say) is time lost.
    fn exhausted(&self) -> bool {
        let left = self
            .deadline
            .get()
            .saturating_duration_since(Instant::now());
        left.is_zero() || left < self.last.get().mul_f64(LP_PACE)
    }

    /// Solves `lp` if there is time for it at the last solve's pace.
    fn solve(&self, lp: &mut microlp::Problem) -> Result<microlp::Solution, NoCandidate> {
        if self.exhausted() {
            return Err(NoCandidate::OutOfTime);
        }
        lp.set_time_limit(
            self.deadline
                .get()
                .saturating_duration_since(Instant::now()),
        );
        let started = Instant::now();
        let solved = lp.solve();
        self.last.set(started.elapsed());
        match solved {
            Ok(outcome) => outcome.into_solution().map_err(|_| NoCandidate::OutOfTime),
            Err(_) => Err(NoCandidate::Infeasible),
        }
    }
}

/// The LP: the coefficients, or why there are none.
fn learn(
    init: &[Row],
    pos: &[Row],
    flow: &[Row],
    tight: &[f64],
    seed: Option<(&[f64], f64)>,
    margins: [f64; 3],
    clock: &LpClock,
) -> Result<Vec<f64>, NoCandidate> {
    let d = tight.len();
    let mut lp = microlp::Problem::new(OptimizationDirection::Maximize);
    let a: Vec<microlp::Variable> = (0..d).map(|i| lp.add_var(tight[i], (-1.0, 1.0))).collect();
    if let Some((s, seed_weight)) = seed {
        // Stay near the seed: maximise tightness - w * Σ |a_i - s_i|.
        for i in 0..d {
            let t = lp.add_var(-seed_weight, (0.0, 2.0));
            lp.add_constraint([(t, 1.0), (a[i], -1.0)], ComparisonOp::Ge, -s[i]);
            lp.add_constraint([(t, 1.0), (a[i], 1.0)], ComparisonOp::Ge, s[i]);
        }
    }
    let add = |lp: &mut microlp::Problem, rows: &[Row], op: ComparisonOp, rhs: f64| {
        for r in rows {
            let terms: Vec<(microlp::Variable, f64)> = a
                .iter()
                .zip(&r.coefficients)
                .filter(|(_, c)| c.abs() > 1e-15)
                .map(|(v, c)| (*v, *c))
                .collect();
            if !terms.is_empty() {
                lp.add_constraint(terms, op, rhs);
            } else if (matches!(op, ComparisonOp::Le) && rhs < 0.0)
                || (matches!(op, ComparisonOp::Ge) && rhs > 0.0)
            {
                lp.add_constraint([(a[0], 0.0)], op, rhs); // infeasible row, kept as such
            }
        }
    };
    add(&mut lp, init, ComparisonOp::Le, -margins[0]);
    add(&mut lp, pos, ComparisonOp::Ge, margins[1]);
    add(&mut lp, flow, ComparisonOp::Le, -margins[2]);
    let solution = clock.solve(&mut lp)?;
    Ok(a.iter().map(|v| solution.var_value(*v)).collect())
}

/// [`learn`] with pool checks: solves on the `active` rows (init, positive,
/// flow), with `margins` per kind, adds each pool's worst violations (at
/// half its margin) to the active rows and solves again, at most 12 times.
/// [`NoCandidate::Infeasible`] also when the pools are still violated.
fn learn_checked(
    pools: [&[Row]; 3],
    active: &mut [Vec<Row>; 3],
    tight: &[f64],
    seed: Option<(&[f64], f64)>,
    margins: [f64; 3],
    clock: &LpClock,
) -> Result<Vec<f64>, NoCandidate> {
    for _ in 0..12 {
        let [init, pos, flow] = &*active;
        let a = learn(init, pos, flow, tight, seed, margins, clock)?;
        let mut added = 0;
        for (((pool, rows), sign), margin) in pools
            .iter()
            .zip(active.iter_mut())
            .zip([1.0, -1.0, 1.0])
            .zip(margins)
        {
            let mut bad: Vec<(f64, usize)> = pool
                .iter()
                .enumerate()
                .map(|(k, r)| (sign * dot(&a, &r.coefficients) + margin * 0.5, k))
                .filter(|(v, _)| *v > 0.0)
                .collect();
            bad.sort_by(|x, y| y.0.total_cmp(&x.0));
            for (_, k) in bad.into_iter().take(40) {
                rows.push(pool[k].clone());
                added += 1;
            }
        }
        if added == 0 {
            return Ok(a);
        }
    }
    Err(NoCandidate::Infeasible)
}

/// The margin-maximising coefficients over row `groups`, each `(rows,
/// sign, margin)` asking `sign * a·r <= -margin`: max t with the rows of
/// the groups whose margin is `None` at margin t, `|a_i| <= 1`, ties broken
/// towards tightness. Returns them with the margin t reached.
fn robust_learn(
    groups: &[(&[Row], f64, Option<f64>)],
    tight: &[f64],
    clock: &LpClock,
) -> Option<(Vec<f64>, f64)> {
    let d = tight.len();
    let mut lp = microlp::Problem::new(OptimizationDirection::Maximize);
    let a: Vec<microlp::Variable> = (0..d)
        .map(|i| lp.add_var(1e-3 * tight[i], (-1.0, 1.0)))
        .collect();
    let t = lp.add_var(1.0, (0.0, 1.0));
    for &(rows, sign, margin) in groups {
        for r in rows {
            let mut terms: Vec<(microlp::Variable, f64)> = a
                .iter()
                .zip(&r.coefficients)
                .filter(|(_, c)| c.abs() > 1e-15)
                .map(|(v, c)| (*v, sign * c))
                .collect();
            match margin {
                None => {
                    terms.push((t, 1.0));
                    lp.add_constraint(terms, ComparisonOp::Le, 0.0);
                }
                Some(m) if !terms.is_empty() => {
                    lp.add_constraint(terms, ComparisonOp::Le, -m);
                }
                Some(_) => {}
            }
        }
    }
    let solution = clock.solve(&mut lp).ok()?;
    let reached = solution.var_value(t);
    (reached > 0.0).then(|| (a.iter().map(|v| solution.var_value(*v)).collect(), reached))
}

/// The coefficients with the widest common margin on the `active` rows
/// (init, positive, flow; see [`robust_learn`]), or why there are none.
fn widest_learn(
    active: &[Vec<Row>; 3],
    tight: &[f64],
    clock: &LpClock,
) -> Result<Vec<f64>, NoCandidate> {
    robust_learn(&groups(active, [None; 3]), tight, clock)
        .map(|(a, _)| a)
        .ok_or(NoCandidate::Infeasible)
}

/// The `active` rows (init, positive, flow) as [`robust_learn`]'s groups,
/// each with its sign and `margins` entry.
fn groups(active: &[Vec<Row>; 3], margins: [Option<f64>; 3]) -> Vec<(&[Row], f64, Option<f64>)> {
    active
        .iter()
        .zip([1.0, -1.0, 1.0])
        .zip(margins)
        .map(|((rows, sign), m)| (&rows[..], sign, m))
        .collect()
}

/// Points of the zero set of `B = a·m(x)` (scaled basis): on each segment
/// from `centre` (where B < 0) to a point of `targets` where B > 0, the
/// crossing found by bisection. Segments without a sign change give none.
fn zero_points(
    basis: &Basis<'_>,
    a: &[f64],
    centre: &[f64],
    targets: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    let value = |pts: &[Vec<f64>]| -> Vec<f64> {
        basis
            .eval_monomials(pts)
            .iter()
            .map(|(m, _)| dot(a, m))
            .collect()
    };
    if value(&[centre.to_vec()])[0] >= 0.0 {
        return Vec::new();
    }
    let ends: Vec<Vec<f64>> = targets
        .iter()
        .zip(value(targets))
        .filter(|(_, v)| *v > 0.0)
        .map(|(p, _)| p.clone())
        .collect();
    let point = |p: &[f64], s: f64| -> Vec<f64> {
        centre.iter().zip(p).map(|(c, x)| c + s * (x - c)).collect()
    };
    // Bracket [lo, hi] on each segment, B(lo) < 0 < B(hi), halved 30 times.
    let mut brackets = vec![(0.0f64, 1.0f64); ends.len()];
    for _ in 0..30 {
        let mids: Vec<Vec<f64>> = ends
            .iter()
            .zip(&brackets)
            .map(|(p, (lo, hi))| point(p, 0.5 * (lo + hi)))
            .collect();
        for (b, v) in brackets.iter_mut().zip(value(&mids)) {
            let mid = 0.5 * (b.0 + b.1);
            if v > 0.0 {
                b.1 = mid;
            } else {
                b.0 = mid;
            }
        }
    }
    ends.iter()
        .zip(&brackets)
        .map(|(p, (lo, hi))| point(p, 0.5 * (lo + hi)))
        .collect()
}

/// The flow margin of a certificate at its zero set: the least
/// `-a·r(z) / |a|` over points z of the zero set ([`zero_points`]), with
/// `r(z)` the normalised row of the monomials' Lie derivatives and `a`
/// the coefficients in the learner's scaled basis. A coefficient error of
/// smaller norm cannot make `dB/dt` vanish at those points. Infinite when
/// no segment crosses the zero set (nothing to decide there).
fn zero_set_margin(zero_set: &ZeroSet<'_, '_>, a: &[f64]) -> f64 {
    let norm = dot(a, a).sqrt();
    if norm.is_nan() || norm <= 0.0 {
        return f64::NEG_INFINITY;
    }
    let zeros = zero_points(zero_set.basis, a, zero_set.centre, zero_set.targets);
    zero_set
        .basis
        .eval_many(&zeros)
        .into_iter()
        .map(|(_, l)| -dot(a, &normalised(l).coefficients) / norm)
        .fold(f64::INFINITY, f64::min)
}

/// What [`interior_learn`] needs to raise the flow margin at a proved
/// certificate's zero set: the basis, X0's centre and points of Xb to
/// aim segments at.
struct ZeroSet<'a, 'b> {
    basis: &'a Basis<'b>,
    centre: &'a [f64],
    targets: &'a [Vec<f64>],
}

/// The coefficients [`Interior`] asks for, moved from the proved `proved`
/// (scaled basis) on the `active` rows and checked against the `pools`:
/// `None` when the raised margins leave the LP infeasible or time runs out.
#[allow(clippy::too_many_arguments)]
fn interior_learn(
    pools: [&[Row]; 3],
    active: &[Vec<Row>; 3],
    tight: &[f64],
    seed: Option<(&[f64], f64)>,
    base: f64,
    interior: Interior,
    proved: &[f64],
    zero_set: &ZeroSet<'_, '_>,
    clock: &LpClock,
) -> Option<Vec<f64>> {
    let mut margins = [base; 3];
    if interior.all > 0.0 {
        let (b, best) = robust_learn(&groups(active, [None; 3]), tight, clock)?;
        if interior.all >= 1.0 && interior.flow <= 0.0 {
            return Some(b);
        }
        margins = [base.max(interior.all * best); 3];
    }
    let mut active = active.clone();
    if interior.flow <= 0.0 {
        return learn_checked(pools, &mut active, tight, seed, margins, clock).ok();
    }
    // dB/dt <= -delta |l(z)| at the zeros z of the certificate, with delta
    // raised to β_f times the most the other rows allow. These rows bind
    // where the flow condition is decided; the sampled flow rows over all
    // of Xb are bound elsewhere (near an equilibrium, where dB/dt vanishes
    // whatever B is). The zero set moves with the certificate, so the rows
    // are gathered again at each new one, a few times.
    let zero_rows = |a: &[f64]| -> Vec<Row> {
        let zeros = zero_points(zero_set.basis, a, zero_set.centre, zero_set.targets);
        zero_set
            .basis
            .eval_many(&zeros)
            .into_iter()
            .map(|(_, l)| normalised(l))
            .collect()
    };
    let rows = zero_rows(proved);
    if rows.is_empty() {
        return None;
    }
    let mut all = groups(&active, margins.map(Some));
    all.push((&rows[..], 1.0, None));
    let (_, best) = robust_learn(&all, tight, clock)?;
    let delta = interior.flow * best;
    if delta <= margins[2] {
        return learn_checked(pools, &mut active, tight, seed, margins, clock).ok();
    }
    // A row scaled by margin/delta asks a·r <= -delta at the flow rows'
    // common margin.
    let scale = margins[2] / delta;
    let scaled = |rows: Vec<Row>| {
        rows.into_iter().map(move |r| Row {
            coefficients: r.coefficients.iter().map(|c| c * scale).collect(),
        })
    };
    active[2].extend(scaled(rows));
    let mut b = learn_checked(pools, &mut active, tight, seed, margins, clock).ok()?;
    for _ in 0..ZERO_SET_ROUNDS {
        let rows = zero_rows(&b);
        let worst = rows
            .iter()
            .map(|r| dot(&b, &r.coefficients))
            .fold(f64::NEG_INFINITY, f64::max);
        if worst <= -0.5 * delta {
            break;
        }
        active[2].extend(scaled(rows));
        b = learn_checked(pools, &mut active, tight, seed, margins, clock).ok()?;
    }
    Some(b)
}

/// How many times [`interior_learn`] gathers flow rows at a moved zero set.
const ZERO_SET_ROUNDS: usize = 4;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Synthesizes a certificate for `problem` (held inputs already fixed in
/// it) from the initial box `initial` (exact bounds).
pub fn synthesize(
    spec: &Spec,
    problem: &Problem,
    options: &SynthOptions,
) -> Result<Synthesis, SynthError> {
    compile_then_search(spec, problem, options, None)
}

/// [`synthesize`] on a given working region `region` (the spec's declared
/// one, say) instead of the bloated hull of the simulation: the search runs
/// once, on `region` (with zero bloat: each bound moves outward by an ulp,
/// so the region proved on contains `region`). The simulation still runs,
/// for plots and to explain a failure.
pub fn synthesize_in(
    spec: &Spec,
    problem: &Problem,
    region: WorkingRegion,
    options: &SynthOptions,
) -> Result<Synthesis, SynthError> {
    compile_then_search(spec, problem, options, Some(region))
}

/// [`synthesize_with`] with the closed loop compiled here (inputs held at
/// the problem's values), on `region` when one is given.
fn compile_then_search(
    spec: &Spec,
    problem: &Problem,
    options: &SynthOptions,
    region: Option<WorkingRegion>,
) -> Result<Synthesis, SynthError> {
    let start = Instant::now();
    let compiled = CompiledField::new(spec, problem, simulate::Backend::Jit)?;
    // Held inputs known only by range are simulated under each scenario
    // (the closed loop alone names them: the model is built by the search).
    let scenarios = input_scenarios(problem, &crate::model::closed_loop(spec, problem).1)?;
    let fields: Vec<Field<'_>> = scenarios
        .into_iter()
        .map(|p| Field::new(compiled.function.as_ref(), p))
        .collect();
    simulate_then_search(spec, problem, &fields, options, start, region)
}

/// The values the simulation and the learner give the held inputs without
/// values, `symbolic` (the closed loop's, as the model has them:
/// [`simulate::input_scenarios`] of their ranges, in that order; one empty
/// scenario without such inputs), or the inputs with no range to take
/// values from.
fn input_scenarios(
    problem: &Problem,
    symbolic: &[crate::model::SymbolicInput],
) -> Result<Vec<Vec<f64>>, SynthError> {
    let missing: Vec<String> = symbolic
        .iter()
        .filter(|s| s.range.is_none())
        .map(|s| s.name.clone())
        .collect();
    if !missing.is_empty() {
        return Err(InstanceError::InputsWithoutValues {
            problem: problem.name.clone(),
            missing,
        }
        .into());
    }
    let ranges: Vec<(f64, f64)> = symbolic
        .iter()
        .filter_map(|s| s.range.as_ref())
        .map(|(lo, hi)| (to_f64(lo), to_f64(hi)))
        .collect();
    Ok(simulate::input_scenarios(&ranges))
}

/// [`synthesize`] with the closed-loop field already compiled (`field`
/// must be the problem's closed loop with its held inputs' values), so that
/// a caller certifying many instances compiles once.
pub fn synthesize_with(
    spec: &Spec,
    problem: &Problem,
    field: &Field<'_>,
    options: &SynthOptions,
) -> Result<Synthesis, SynthError> {
    let fields = std::slice::from_ref(field);
    simulate_then_search(spec, problem, fields, options, Instant::now(), None)
}

/// [`synthesize_with`] on a given working region `region` (see
/// [`synthesize_in`]).
pub fn synthesize_with_in(
    spec: &Spec,
    problem: &Problem,
    field: &Field<'_>,
    region: WorkingRegion,
    options: &SynthOptions,
) -> Result<Synthesis, SynthError> {
    let fields = std::slice::from_ref(field);
    simulate_then_search(spec, problem, fields, options, Instant::now(), Some(region))
}

/// Simulates under each of `fields` (the closed loop under each input
/// scenario; see [`simulate::simulate_initial_under`]), then searches with
/// what is left of `options.timeout` since `start` (the budget covers
/// compiling and simulating too): on the simulation's bloated hull, or
/// once on `region` when one is given.
fn simulate_then_search(
    spec: &Spec,
    problem: &Problem,
    fields: &[Field<'_>],
    options: &SynthOptions,
    start: Instant,
    region: Option<WorkingRegion>,
) -> Result<Synthesis, SynthError> {
    let initial = simulate::initial_box(spec, problem)?;
    let t = Instant::now();
    let mut sim =
        simulate::simulate_initial_under(fields, spec, problem, &initial, &options.simulation)?;
    let mut closed = ClosedHull::default();
    // Whether a failure says what cycle the trajectories come back to.
    let mut tell_cycle = false;
    if region.is_none() && options.mode == Mode::Closed {
        let degree = spec.templates[problem.template].degree;
        let degree_too_low = (degree < 2 && problem.time.is_none()).then(|| format!(
            "no certificate can exist: closed mode needs a template of degree 2 or more, and this one has degree {degree}: {{B <= 0}} is then a half-space (or empty, or everything), which meets the boundary of every bounded Xb it shares a point with"
        ));
        // With no certificate possible at this degree, the look-ahead
        // would only cost its simulation.
        let evidence;
        (sim, evidence) = match degree_too_low {
            Some(_) => (sim, Evidence::default()),
            None => follow_past_domain(fields, spec, problem, &initial, &options.simulation, sim),
        };
        tell_cycle = degree_too_low.is_none() && evidence.no_invariant.is_none();
        closed = ClosedHull {
            evidence,
            degree_too_low,
            widen: problem.time.is_none() && problem.simulation.bloat.is_none(),
        };
    }
    let mut simulated = t.elapsed().as_secs_f64();
    let mut left = SynthOptions {
        timeout: options.timeout.saturating_sub(start.elapsed()),
        ..options.clone()
    };
    if let Some(region) = region {
        sim.region = region;
        left.bloats = vec![Bloat::Absolute(0.0)];
    }
    let mut r = search_from(spec, problem, sim, &left, None, closed)?;
    // Simulated only where it is said: on a failure.
    if tell_cycle && !r.certified {
        let t = Instant::now();
        // Evidence from the nominal scenario (the ranges' centre).
        let cycle = cycle_note(&fields[0], &initial, options.simulation.horizon);
        simulated += t.elapsed().as_secs_f64();
        if let (Some(failure), Some(cycle)) = (r.failure.as_mut(), cycle) {
            *failure = format!("{failure}; {cycle}");
        }
    }
    r.stages.simulate += simulated;
    r.seconds = start.elapsed().as_secs_f64();
    Ok(r)
}

/// How far past the domain, in domain widths on each side, closed mode
/// follows trajectories that leave it (see [`follow_past_domain`]).
const CLOSED_STOP_WIDTHS: f64 = 1000.0;

/// Widths (of the simulated hull's bounding box) by which closed mode
/// widens that box once the default bloat values fail: an invariant
/// sublevel set `{B <= 0}` of a low degree is rarely as tight as the hull
/// of trajectories over `[0, T]`, and must lie inside Xb whole. Each step
/// quadruples the room.
const CLOSED_WIDENINGS: [f64; 3] = [0.5, 2.0, 8.0];

/// The share of the time that closed mode's widened boxes keep for
/// themselves (see [`search_from`]).
const WIDENED_SHARE: f64 = 0.5;

/// From this many states on, closed mode tries its first
/// [`LEADING_BOXES`] widened boxes before the bloated octagons: an octagon
/// has `2n^2` faces, each an SOS multiplier and a boundary piece, and its
/// quadratic invariants rarely fit the hull of trajectories over `[0, T]`;
/// a box has `2n` faces and room. In fewer states the octagons are cheap
/// enough, and their reach sets tighter (in three states, a half to an
/// eighth of the box's volume; the tutorial's, a third of its area), so
/// they stay first.
const LEADING_BOX_STATES: usize = 4;

/// How many widened boxes lead (see [`LEADING_BOX_STATES`]): the least,
/// where the invariants of the nonlinear fields tried were found, and the
/// next, which the stiff chains of FOSSIL's `hi_ord` need.
const LEADING_BOXES: usize = 2;

/// The share of the time left that each leading box may take: the first
/// box's SOS program at two degrees above the least, where invariants of
/// nonlinear fields are found (2.9 s for coupled oscillators in 4 states),
/// must fit within the share `reach` gives degree 2; the second box has
/// half of what is left.
const LEADING_BOX_SHARES: [f64; LEADING_BOXES] = [0.7, 0.5];

/// Which of the SOS learner's relaxation orders a pass over a region
/// tries (see [`SOS_ORDERS`]).
#[derive(Clone, Copy, Debug, PartialEq)]
enum OrderPass {
    /// Every order, and the LP learner too.
    Every,
    /// The orders below the largest, and the LP learner.
    Cheaper,
    /// The largest order alone, and no LP: the region's second pass.
    Largest,
}

/// The leading boxes' passes when the SOS learner runs: the cheaper
/// orders on each box, then the largest on each, with each pass's share
/// of the time left. The largest order's solve on the first box (5.5 s in
/// 6 states) otherwise runs before the second box is tried at all.
const ORDER_MAJOR_SHARES: [f64; 2 * LEADING_BOXES] = [0.35, 0.35, 0.7, 0.5];

/// The share of the search's time that the check of an SOS candidate may
/// run past its region's end (see [`Cegis::check_sos`]). At a tenth, the
/// 8-state cyclic system of `bench scale` under `reach` (3.75 s for
/// closed mode at degree 2, the first box's SOS share about 1 s) found its
/// candidate (margin 0.2) with 0.57 s left and lost it in one run of two
/// to a flow check that needed 0.5-0.6 s.
#[cfg(feature = "sos")]
const SOS_CHECK_GRACE: f64 = 0.25;

/// The SOS learner's share (under `auto`) of each widened box's time: on a
/// box the SOS program of a polynomial field is small (its Putinar
/// multipliers are one per face), and it is what certified FOSSIL's
/// `hi_ord` chains there; the LP gets the rest, and all of it when the
/// SOS route does not apply.
const WIDENED_SOS_SHARE: f64 = 0.8;

/// What closed mode on the simulated hull adds to a search.
#[derive(Default)]
struct ClosedHull {
    /// What the look past the horizon and the domain found.
    evidence: Evidence,
    /// Why no certificate of the template's degree can exist.
    degree_too_low: Option<String>,
    /// Whether the hull's bounding box is widened after the default bloat
    /// values ([`CLOSED_WIDENINGS`]): on a problem that gives no bloat
    /// values of its own and has no time axis.
    widen: bool,
}

/// How much longer than the horizon closed mode simulates to look for
/// trajectories that leave (see [`follow_past_domain`]): an invariant
/// holds every trajectory for all time, not only over `[0, T]`.
const CLOSED_LOOK_AHEAD: f64 = 10.0;

/// Speed, relative to the largest along its trajectory, under which a
/// simulated state at the look-ahead's end is at rest.
const REST_SPEED: f64 = 1e-6;

/// Spread of the at-rest ends (largest distance between two, max norm),
/// relative to the starts', from which they are at different rest points.
const REST_SPREAD: f64 = 0.05;

/// Ratio of a finite-difference Jacobian's least singular value to its
/// largest under which it is singular.
const SINGULAR_RATIO: f64 = 1e-6;

/// What closed mode's look past the horizon and the domain found.
#[derive(Default)]
struct Evidence {
    /// Why no bounded invariant is searched for: a simulated trajectory
    /// leaves every box tried, or the trajectories come to rest on a
    /// continuum of rest points. No degree helps.
    no_invariant: Option<String>,
    /// What a failure should add: trajectories that leave the domain.
    note: Option<String>,
}

/// What simulations from the box `initial` say of a cycle that the
/// trajectories come back to, for a closed-mode failure to add: a neutral
/// one (the crossings of a section as far apart after many returns as at
/// first, as under a conserved quantity) leaves no set whose boundary every
/// trajectory strictly enters (a flow that keeps a measure cannot map such
/// a set strictly inside itself), and a converging one must be held whole.
/// Evidence, not proof, and said as such; `None` where no section is
/// proposed (see [`crate::sim::section::proposals`]).
fn cycle_note(field: &Field<'_>, initial: &[(f64, f64)], horizon: f64) -> Option<String> {
    let found = crate::sim::section::proposals(std::slice::from_ref(field), initial, horizon);
    let least = found.iter().map(|p| p.contraction).reduce(f64::min)?;
    Some(if least >= guarantee::NEUTRAL_CONTRACTION {
        format!(
            "simulated trajectories from X0 come back to a section with their crossings as far apart as at first (spread ratio {least:.2}): a neutral cycle, as under a conserved quantity, whose orbits no set with a strictly entering boundary holds, so a closed-mode certificate is unlikely to exist (working-region mode proves a horizon)"
        )
    } else {
        format!(
            "simulated trajectories from X0 converge onto a cycle (the spread of their crossings of a section falls to {least:.2} of the first): an invariant must hold the whole cycle (`reach` also looks for a return to the section, which shows all time without one)"
        )
    })
}

/// Closed mode on the simulated hull: an invariant holds every trajectory
/// from X0 for all time, and so must Xb, while the domain only bounds plots
/// and stops simulations. The trajectories are simulated
/// [`CLOSED_LOOK_AHEAD`] times longer than the horizon, in the domain
/// widened by [`CLOSED_STOP_WIDTHS`] on each side:
///
/// * one that leaves this box (a blow-up, FOSSIL's `barr_1`) is held by
///   no invariant inside it: `no_invariant` says so, and no search is
///   made; so it does where they come to rest on a continuum of rest
///   points ([`rest_continuum`]; under one field, not the scenarios of
///   held inputs known by range);
/// * one that leaves the domain only is noted, for a failure to say;
/// * trajectories that left the domain within `[0, T]` are simulated again
///   over `[0, T]` in the widened box, and the hull holds them whole (a
///   bounded system whose domain is too small: FOSSIL's `hi_ord`).
///
/// This is the simulation's evidence, not a proof, and is said as such. A
/// look-ahead that fails to integrate (a stiff field's step cap, say) is
/// no evidence: the `[0, T]` simulation is then followed as far as it
/// goes. Returns the simulation over `[0, T]` the hull is built from, and
/// the evidence.
fn follow_past_domain(
    fields: &[Field<'_>],
    spec: &Spec,
    problem: &Problem,
    initial: &[(f64, f64)],
    settings: &Settings,
    sim: Simulation,
) -> (Simulation, Evidence) {
    let horizon = settings.horizon;
    let Some(domain) = settings.domain.clone() else {
        return (sim, Evidence::default());
    };
    let wide = Settings {
        domain: Some(simulate::widened(&domain, CLOSED_STOP_WIDTHS)),
        ..settings.clone()
    };
    let long = Settings {
        horizon: horizon * CLOSED_LOOK_AHEAD,
        ..wide.clone()
    };
    let mut note = None;
    if let Ok(ahead) = simulate::simulate_initial_under(fields, spec, problem, initial, &long) {
        if let Some(t) = ahead.first_stopped(long.horizon) {
            let leaves = format!(
                "no bounded invariant: the simulated trajectory from ({}) leaves even the domain widened {CLOSED_STOP_WIDTHS} times its width on each side, by t = {:.3}, so no invariant within it holds every trajectory from X0 (closed mode cannot be certified there; working-region mode, or --sound-horizon, can)",
                point_words(spec, t.state(0)),
                t.times.last().copied().unwrap_or(0.0)
            );
            let no_invariant = Some(leaves);
            return (
                sim,
                Evidence {
                    no_invariant,
                    note: None,
                },
            );
        }
        // A start outside the domain (an X0, or a settling box at `T`,
        // that reaches past it) has not left it: said apart.
        let outside = |t: &crate::sim::integrate::Trajectory| {
            (0..t.len()).find(|&k| !in_box(t.state(k), &domain))
        };
        note = ahead
            .trajectories
            .iter()
            .find_map(|t| {
                let k = outside(t).filter(|&k| k > 0)?;
                Some(format!(
                    "simulated trajectories from X0 leave the domain (the one from ({}) by t = {:.3}, simulated to t = {}): an invariant must hold them outside it too",
                    point_words(spec, t.state(0)),
                    t.times[k],
                    long.horizon
                ))
            })
            .or_else(|| {
                let t = ahead.trajectories.iter().find(|t| outside(t) == Some(0))?;
                Some(format!(
                    "the initial set reaches past the domain (the simulated start ({}) lies outside it): an invariant must hold those states too",
                    point_words(spec, t.state(0)),
                ))
            });
        if let [field] = fields
            && let Some(why) = rest_continuum(field, spec, &ahead, long.horizon)
        {
            return (
                sim,
                Evidence {
                    no_invariant: Some(why),
                    note,
                },
            );
        }
    }
    if sim.first_stopped(horizon).is_some()
        && let Ok(followed) =
            simulate::simulate_initial_under(fields, spec, problem, initial, &wide)
        && followed.first_stopped(horizon).is_none()
    {
        return (
            followed,
            Evidence {
                no_invariant: None,
                note,
            },
        );
    }
    (
        sim,
        Evidence {
            no_invariant: None,
            note,
        },
    )
}

/// Why the simulation `ahead` (to `horizon`, under `field`) shows that
/// no bounded invariant holds its trajectories, when it shows they come
/// to rest on a continuum of rest points: every trajectory ends at rest
/// (its speed under [`REST_SPEED`] of its largest), the ends lie apart
/// ([`REST_SPREAD`] of the starts' spread), and the Jacobian at each is
/// singular ([`SINGULAR_RATIO`]), as where rest points are not isolated
/// (an epidemic's `i = 0`, a conserved quantity's levels). An invariant
/// `{B <= 0} ∩ Xb` must hold the rest points the trajectories tend to,
/// and a line of rest points through them leaves the bounded set through
/// its boundary: on `{B = 0}` the flow is zero there, and on Xb's
/// boundary `B <= 0`, so neither condition can hold. Evidence, not proof
/// (a circle of rest points could lie inside), and said as such. `None`
/// where any test fails, or a trajectory stopped early.
fn rest_continuum(
    field: &Field<'_>,
    spec: &Spec,
    ahead: &Simulation,
    horizon: f64,
) -> Option<String> {
    let trajectories = &ahead.trajectories;
    if trajectories.len() < 2
        || trajectories
            .iter()
            .any(|t| t.is_empty() || t.ends_before(horizon))
    {
        return None;
    }
    let n = field.dim();
    let mut out = vec![0.0; n];
    let mut speed = |x: &[f64]| {
        field.eval(x, &mut out);
        out.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    };
    for t in trajectories {
        let top = (0..t.len())
            .map(|k| speed(t.state(k)))
            .fold(0.0f64, f64::max);
        if !(top > 0.0 && speed(t.last()) <= REST_SPEED * top) {
            return None;
        }
    }
    let farthest = |at: &dyn Fn(&crate::sim::integrate::Trajectory) -> &[f64]| {
        let mut best = (0.0f64, 0, 0);
        for (i, a) in trajectories.iter().enumerate() {
            for (j, b) in trajectories.iter().enumerate().skip(i + 1) {
                let d = at(a)
                    .iter()
                    .zip(at(b))
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                if d > best.0 {
                    best = (d, i, j);
                }
            }
        }
        best
    };
    let (starts, _, _) = farthest(&|t| t.state(0));
    let (ends, i, j) = farthest(&|t| t.last());
    if !(starts > 0.0 && ends >= REST_SPREAD * starts) {
        return None;
    }
    let singular = |x: &[f64]| {
        let mut jac = nalgebra::DMatrix::zeros(n, n);
        let (mut up, mut down) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..n {
            let h = 1e-6 * (1.0 + x[k].abs());
            let mut y = x.to_vec();
            y[k] = x[k] + h;
            field.eval(&y, &mut up);
            y[k] = x[k] - h;
            field.eval(&y, &mut down);
            for r in 0..n {
                jac[(r, k)] = (up[r] - down[r]) / (2.0 * h);
            }
        }
        let sv = jac.singular_values();
        let (lo, hi) = (sv.min(), sv.max());
        hi == 0.0 || lo <= SINGULAR_RATIO * hi
    };
    if !trajectories.iter().all(|t| singular(t.last())) {
        return None;
    }
    Some(format!(
        "no bounded invariant: simulated trajectories from X0 come to rest at different points (at t = {horizon}, ({}) and ({}), {ends:.3} apart), where the Jacobian is singular: a continuum of rest points, which leaves any bounded invariant holding them through its boundary, where neither the flow condition (the flow is zero) nor the boundary condition can hold; closed mode cannot be certified (working-region mode, or --sound-horizon, can). This is the simulation's evidence",
        point_words(spec, trajectories[i].last()),
        point_words(spec, trajectories[j].last())
    ))
}

/// The regions tried in turn, each with the bloat that made it: the
/// hull bloated by each of `options.bloats`, then, in closed mode where
/// `closed.widen` says so, the hull's bounding box widened by each of
/// [`CLOSED_WIDENINGS`] (from the hull bloated by the last bloat value),
/// within the domain if the hull is. From [`LEADING_BOX_STATES`] states
/// on, the first [`LEADING_BOXES`] boxes come before the bloated hulls.
fn regions_to_try(
    spec: &Spec,
    problem: &Problem,
    options: &SynthOptions,
    hull: &WorkingRegion,
    closed: &ClosedHull,
) -> Vec<(Bloat, WorkingRegion)> {
    let mut out: Vec<(Bloat, WorkingRegion)> = options
        .bloats
        .iter()
        .map(|&b| (b, hull.bloated(b)))
        .collect();
    if closed.widen && options.mode == Mode::Closed && !options.on_declared_set {
        // Within the domain only where the trajectories stay in it: past
        // it (FOSSIL's `hi_ord`, whose X0 sticks out of its domain) the
        // domain says nothing of where an invariant may lie.
        let domain = simulate::domain_box(spec, problem)
            .filter(|d| d.iter().all(|&(lo, hi)| lo.is_finite() && hi.is_finite()))
            .filter(|d| {
                (0..d.len()).all(|i| {
                    hull.range_of(i)
                        .is_some_and(|(lo, hi)| d[i].0 <= lo && hi <= d[i].1)
                })
            });
        let from = out.last().map_or_else(|| hull.clone(), |(_, r)| r.clone());
        let mut boxes: Vec<(Bloat, WorkingRegion)> = CLOSED_WIDENINGS
            .iter()
            .map(|&w| (Bloat::Widened(w), from.widened_box(w, domain.as_deref())))
            .collect();
        // Boxes clipped to the same domain are one region: tried once, it
        // keeps their time (Van der Pol's two widest were the domain).
        boxes.dedup_by(|later, earlier| later.1 == earlier.1);
        // From four states on, the least widened boxes go first (see
        // [`LEADING_BOX_STATES`]).
        if spec.states.len() >= LEADING_BOX_STATES {
            let leading: Vec<_> = boxes.drain(..LEADING_BOXES.min(boxes.len())).collect();
            out.splice(0..0, leading);
        }
        out.extend(boxes);
    }
    out
}

/// [`synthesize`] from a simulation already run (of the problem's initial
/// box, with `options.simulation`), so that a caller that simulated to try
/// a prediction first does not simulate twice.
///
/// `basis`, when given, is the family's compiled basis with this instance's
/// held-input values (in [`LearnerBasis::inputs`] order).
pub fn synthesize_from(
    spec: &Spec,
    problem: &Problem,
    sim: Simulation,
    options: &SynthOptions,
    basis: Option<(&LearnerBasis, Vec<f64>)>,
) -> Result<Synthesis, SynthError> {
    search_from(spec, problem, sim, options, basis, ClosedHull::default())
}

/// [`synthesize_from`] with what closed mode on the simulated hull adds.
fn search_from(
    spec: &Spec,
    problem: &Problem,
    mut sim: Simulation,
    options: &SynthOptions,
    basis: Option<(&LearnerBasis, Vec<f64>)>,
    closed: ClosedHull,
) -> Result<Synthesis, SynthError> {
    let start = Instant::now();
    let initial = simulate::initial_box(spec, problem)?;
    if let Some(axis) = &problem.time {
        sim.region = sim.region.without_state(axis.state);
    }
    let model = BarrierModel::build(spec, problem);
    let scale = scale_box(spec.states.len(), problem, &sim.region);
    // A family-shared basis is the planner's: its step budget is better
    // left to the safe controllers than to the zero-set search.
    let zero_set_search = basis.is_none();
    // A family-shared basis carries its inputs' values.
    let scenarios = match (input_scenarios(problem, &model.symbolic_inputs), &basis) {
        (Ok(s), _) => s,
        (Err(_), Some(_)) => vec![Vec::new()],
        (Err(e), None) => return Err(e),
    };
    let basis = Basis::new(&model, spec, problem, &scale, basis, scenarios)?;
    let mut progress = Progress {
        rng: ChaCha8Rng::seed_from_u64(options.seed),
        iterations: 0,
        stages: StageTimes::default(),
        last_report: None,
        last_failure: String::from("the time ran out before a working region was searched"),
        sos_seconds: 0.0,
        seed_checked: false,
        last: (
            options
                .bloats
                .first()
                .copied()
                .unwrap_or(Bloat::Absolute(0.0)),
            sim.region.clone(),
            vec![0.0; basis.n],
        ),
        best: None,
        ruled_out: false,
        failure_note: None,
    };
    let search = Cegis {
        spec,
        problem,
        options,
        seed_scaled: unit_seed(&basis, options.seed_coefficients.as_deref()),
        mus: decay_rates(problem, options.simulation.horizon.max(1e-9)),
        model,
        basis,
        initial,
        sim,
        start,
        deadline: Cell::new(start + options.timeout),
        budget: Cell::new(options.timeout),
        sos_share: Cell::new(SOS_SHARE),
        lp: LpClock::new(start + options.timeout),
        zero_set_search,
        within: options
            .on_declared_set
            .then(|| membership(spec, problem.region())),
        pass: Cell::new(OrderPass::Every),
    };
    progress.failure_note = closed.evidence.note.clone();
    if let Some(why) = closed.evidence.no_invariant.clone() {
        progress.last_failure = why;
        progress.ruled_out = true;
        return Ok(search.finish(progress));
    }
    if let Some(why) = closed.degree_too_low.clone() {
        progress.last_failure = why;
        return Ok(search.finish(progress));
    }
    let regions = order_passes(
        regions_to_try(spec, problem, options, &search.sim.region, &closed),
        spec.states.len() >= LEADING_BOX_STATES && sos_learns(options.learner),
    );
    if regions.is_empty() {
        progress.last_failure = "no working region to search (no bloat value given)".into();
    }
    let end = start + options.timeout;
    let kinds: Vec<Bloat> = regions.iter().map(|(b, _, _)| *b).collect();
    let order_major = regions.iter().any(|r| r.2 == OrderPass::Largest);
    let shares: &[f64] = if order_major {
        &ORDER_MAJOR_SHARES
    } else {
        &LEADING_BOX_SHARES
    };
    let slots = time_slots(&kinds, options.bloats.len(), shares);
    let boxes_trail = slots.contains(&Slot::Trailing);
    let count = regions.len();
    for (k, (bloat, region, pass)) in regions.into_iter().enumerate() {
        search.pass.set(pass);
        let now = Instant::now();
        let left = end.saturating_duration_since(now);
        match slots[k] {
            Slot::Leading(fraction) => {
                let share = left.mul_f64(fraction);
                search.until(now + share, share, WIDENED_SOS_SHARE, &mut progress);
            }
            Slot::Bloats => {
                let until = end - left.mul_f64(WIDENED_SHARE);
                search.until(
                    until,
                    until.saturating_duration_since(now),
                    SOS_SHARE,
                    &mut progress,
                );
            }
            Slot::Rest => search.until(end, left, SOS_SHARE, &mut progress),
            Slot::Trailing => {
                let share = left / (count - k) as u32;
                search.until(now + share, share, WIDENED_SOS_SHARE, &mut progress);
            }
            Slot::Same => {}
        }
        // A seed not yet checked is checked whatever the LP's pace: its
        // check needs no solve.
        let seed_waits = options.seed_coefficients.is_some() && !progress.seed_checked;
        if search.lp.exhausted() && !seed_waits {
            if boxes_trail && Instant::now() < end {
                continue;
            }
            break;
        }
        let last = k + 1 == count;
        if let Some(s) = search.on_region(bloat, region, last, &mut progress) {
            return Ok(s);
        }
    }
    Ok(search.finish(progress))
}

/// Whether the SOS learner runs under `learner`.
fn sos_learns(learner: Learner) -> bool {
    cfg!(feature = "sos") && learner != Learner::Lp
}

/// The passes over `regions`: each region once with every order, except
/// that with `order_major` the leading widened boxes (at most
/// [`LEADING_BOXES`]) are passed twice, the cheaper orders on each before
/// the largest on each (see [`ORDER_MAJOR_SHARES`]).
fn order_passes(
    mut regions: Vec<(Bloat, WorkingRegion)>,
    order_major: bool,
) -> Vec<(Bloat, WorkingRegion, OrderPass)> {
    let leading = if order_major {
        regions
            .iter()
            .take_while(|(b, _)| matches!(b, Bloat::Widened(_)))
            .count()
            .min(LEADING_BOXES)
    } else {
        0
    };
    let rest = regions.split_off(leading);
    let first = regions
        .iter()
        .map(|(b, r)| (*b, r.clone(), OrderPass::Cheaper));
    let second = regions
        .iter()
        .map(|(b, r)| (*b, r.clone(), OrderPass::Largest));
    let rest = rest.into_iter().map(|(b, r)| (b, r, OrderPass::Every));
    first.chain(second).chain(rest).collect()
}

/// How [`search_from`] times a region (see [`time_slots`]).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Slot {
    /// A leading box: this fraction of the time left.
    Leading(f64),
    /// The first bloat value where boxes trail: the bloat values share
    /// the time left but the trailing boxes' [`WIDENED_SHARE`].
    Bloats,
    /// The first region after the leading boxes where none trail: the
    /// time left.
    Rest,
    /// A trailing box: an even share of the time left.
    Trailing,
    /// The time the region before it had.
    Same,
}

/// The time slot of each region of `regions` (the bloats that made them,
/// in order), `bloat_values` of them from the bloat values. Closed mode's
/// widened boxes keep a share of the time: a failing SOS program on a
/// tight octagon (a third of a second a solve in six states) would
/// otherwise take the whole budget from the boxes, where invariants fit.
/// The leading boxes (from four states on) have their shares first
/// ([`LEADING_BOX_SHARES`]); the bloat values share the rest as before;
/// each trailing box then has an even share of the time left. At most
/// [`LEADING_BOXES`] lead: a caller's empty list of bloat values leaves
/// only boxes, and the last of them trails.
fn time_slots(regions: &[Bloat], bloat_values: usize, leading_shares: &[f64]) -> Vec<Slot> {
    let leading = regions
        .iter()
        .take_while(|b| matches!(b, Bloat::Widened(_)))
        .count()
        .min(leading_shares.len());
    let trailing = leading + bloat_values;
    let trails = regions.len() > trailing;
    (0..regions.len())
        .map(|k| {
            if k < leading {
                Slot::Leading(leading_shares[k])
            } else if k == leading && trails && bloat_values > 0 {
                Slot::Bloats
            } else if k == leading && leading > 0 {
                Slot::Rest
            } else if trails && k >= trailing {
                Slot::Trailing
            } else {
                Slot::Same
            }
        })
        .collect()
}

/// The learner's scaling box: the time axis over `[0, T]`, each state over
/// the region's bounds on it (or `[-1, 1]` where it has none).
fn scale_box(n: usize, problem: &Problem, region: &WorkingRegion) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| match &problem.time {
            Some(axis) if axis.state == i => (0.0, to_f64(&axis.horizon)),
            _ => region
                .rows
                .iter()
                .find(|r| r.terms.len() == 1 && r.terms[0].0 == i)
                .map(|r| (r.lo, r.hi))
                .unwrap_or((-1.0, 1.0)),
        })
        .collect()
}

/// The seed at the learner's scale (max |a_i| = 1 in the scaled basis):
/// every condition is invariant under positive scaling, and a seed of
/// another scale (a MetaNN trained on unit-norm targets) would otherwise
/// pull the L1 term towards certificates the bounds |a_i| <= 1 cut off.
fn unit_seed(basis: &Basis<'_>, seed: Option<&[f64]>) -> Option<Vec<f64>> {
    seed.and_then(|a| basis.scaled(a)).map(|s| {
        let top = s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if top > 0.0 && top.is_finite() {
            s.iter().map(|v| v / top).collect()
        } else {
            s
        }
    })
}

/// The decay rates `mu` tried, per second of the horizon. The flow rows
/// are L + mu B <= -margin: mu > 0 strengthens them where B > 0. A
/// time-augmented certificate is a tube moving with the flow, so far from
/// it (B >> 0) dB/dt may well be positive: negative mu relaxes the rows
/// there.
fn decay_rates(problem: &Problem, horizon: f64) -> Vec<f64> {
    let rates: &[f64] = if problem.time.is_some() {
        &[0.0, -0.3, -1.0, -3.0, 0.3, 1.0]
    } else {
        &[0.0, 0.3, 1.0, 3.0]
    };
    rates.iter().map(|m| m / horizon).collect()
}

/// The SOS learner's decay rates per second of the horizon: the flow
/// identity is `-(∇B·f + μB) - t` SOS on Xb, a constant multiplier of
/// `B = 0`, so either sign may be what a certificate needs (negative where
/// an equilibrium lies in `{B > 0}`, as in the unsafe set).
#[cfg(feature = "sos")]
const SOS_RATES: [f64; 7] = [0.0, 1.0, -1.0, 0.3, -0.3, 3.0, -3.0];

/// The SOS learner's decay rates for `mode` (see [`SOS_RATES`]). In
/// closed mode without a time axis only the positive ones: the identity
/// makes `-(∇B·f + μB) > 0` on all of Xb, so on the compact invariant set
/// `{B <= 0} ∩ Xb` too, and that set carries an invariant probability
/// measure (Krylov-Bogolyubov), under which the mean of `∇B·f` is zero. The
/// mean of `-μB` must then be positive, with `B <= 0` there: `μ > 0`. A
/// rate of zero or below only costs its solve (seconds for an 8-state
/// program that ends out of time rather than infeasible).
#[cfg(feature = "sos")]
fn sos_rates(mode: Mode, problem: &Problem) -> Vec<f64> {
    SOS_RATES
        .iter()
        .copied()
        .filter(|&r| mode != Mode::Closed || problem.time.is_some() || r > 0.0)
        .collect()
}

/// A relaxation order of the SOS learner (see `SosProgram::with_order`
/// and `SosProgram::strengthened`).
#[cfg(feature = "sos")]
#[derive(Clone, Copy)]
enum Order {
    /// Every identity's least degree raised by this much.
    Raised(u32),
    /// Every identity at the largest's degree, with interval products.
    Strengthened,
}

/// Relaxation orders the SOS learner tries: the least; then, from
/// [`STRENGTHENED_ORDER_STATES`] states on, the strengthened order; then
/// two degrees more.
#[cfg(feature = "sos")]
const SOS_ORDERS: [Order; 3] = [
    Order::Raised(0),
    Order::Strengthened,
    Order::Raised(SOS_RAISED_LAST),
];

/// The degrees the last of [`SOS_ORDERS`] adds: the order the alternation
/// of `SosProgram::solve_alternating` runs at.
#[cfg(feature = "sos")]
const SOS_RAISED_LAST: u32 = 2;

/// From this many states on, the SOS learner tries the strengthened order
/// between the least and two degrees more (see [`SOS_ORDERS`]). There two
/// degrees more is a large program (a cubic field with a quadratic `B`:
/// a Gram block of side 35 in 4 states, 84 in 6, where the strengthened
/// order keeps 15 and 28): the strengthened order certified the coupled
/// oscillators in 4 states in 0.9 s (was 2.8 s) and the cyclic chain of
/// `bench scale` in 6 states in 4.1 s (was: not within 10 s). In fewer
/// states the larger order is cheap, and it is what certified the
/// bundled closed problems; the strengthened order there only cost time
/// (the tutorial's 0.36 s became 0.77 s, with another certificate).
#[cfg(feature = "sos")]
const STRENGTHENED_ORDER_STATES: usize = 4;

/// The SOS learner's share of the time left under `--learner auto`: the
/// LP keeps the rest.
const SOS_SHARE: f64 = 0.5;

/// The SOS learner's share under `--learner auto` once its program needs
/// SDD blocks (see [`SosBudget`]).
#[cfg(feature = "sos")]
const SDD_SOS_SHARE: f64 = 0.8;

/// When the SOS learner's solves and proofs must end. A program too large
/// for PSD blocks has SDD ones, whose solves and flow proofs take seconds
/// each (2.4 s and 2.7-4.2 s for a quartic in 6 states), where the LP learner's
/// candidates of that size are rarely proved (`bench scale`: none with 45
/// coefficients or more): under `auto` such a program gets
/// [`SDD_SOS_SHARE`] of the budget instead of [`SOS_SHARE`].
#[cfg(feature = "sos")]
#[derive(Clone, Copy)]
struct SosBudget {
    psd: Instant,
    sdd: Instant,
}

/// The learner's margin on every row.
const LEARN_MARGIN: f64 = 1e-3;

/// Per-condition time limit of the verifier on the LP learner's
/// candidates: they come by the dozen, and one the verifier cannot settle
/// quickly is usually improved by the next round's rows.
const LP_CHECK_LIMIT: Duration = Duration::from_millis(800);

/// Verifier settings for one check within `deadline`, each condition
/// limited to `limit`.
fn verify_options(deadline: Instant, limit: Duration) -> Options {
    Options {
        solver: SolverChoice::Auto,
        timeout: deadline.saturating_duration_since(Instant::now()).clamp(
            Duration::from_millis(5),
            limit.max(Duration::from_millis(5)),
        ),
        deadline: Some(deadline),
        ..Options::default()
    }
}

/// About `k` rows of `rows`, evenly strided: the learner's first active set.
fn stride(rows: &[Row], k: usize) -> Vec<Row> {
    rows.iter()
        .step_by((rows.len() / k).max(1))
        .cloned()
        .collect()
}

/// Rows for condition `kind` (0 init, 1 unsafe/boundary, 2 flow) and decay
/// `mu`, from evaluated (monomials, Lie derivatives).
fn rows_of(evaluated: &[(Vec<f64>, Vec<f64>)], kind: u8, mu: f64) -> Vec<Row> {
    evaluated
        .iter()
        .map(|(m, l)| match kind {
            0 | 1 => normalised(m.clone()),
            _ => normalised(l.iter().zip(m).map(|(li, mi)| li + mu * mi).collect()),
        })
        .collect()
}

/// What one CEGIS search reads: the instance, its model and learner basis,
/// the simulation, and the budget.
struct Cegis<'a> {
    spec: &'a Spec,
    problem: &'a Problem,
    options: &'a SynthOptions,
    model: BarrierModel,
    basis: Basis<'a>,
    initial: BoxBounds,
    sim: Simulation,
    seed_scaled: Option<Vec<f64>>,
    mus: Vec<f64>,
    start: Instant,
    /// When the current region's search must end: the synthesis' deadline,
    /// or the region's share of it (see [`search_from`]).
    deadline: Cell<Instant>,
    /// The time the current region's search has in all (its share, or the
    /// whole timeout): what the SOS learner's share is of.
    budget: Cell<Duration>,
    /// The SOS learner's share of `budget` under `auto` while its program
    /// has PSD blocks only ([`SOS_SHARE`], or [`WIDENED_SOS_SHARE`] on
    /// closed mode's widened boxes).
    #[cfg_attr(not(feature = "sos"), allow(dead_code))]
    sos_share: Cell<f64>,
    /// The LP learner's clock, to `deadline`.
    lp: LpClock,
    /// Whether [`Cegis::at_zero_set`] is tried when the decay rows fail.
    zero_set_search: bool,
    /// With [`SynthOptions::on_declared_set`]: the problem's working
    /// region set, which samples must lie in.
    within: Option<crate::model::formula::Formula>,
    /// Which orders the current region's pass tries.
    pass: Cell<OrderPass>,
}

/// What one CEGIS search changes as it goes.
struct Progress {
    rng: ChaCha8Rng,
    iterations: usize,
    stages: StageTimes,
    last_report: Option<Report>,
    last_failure: String,
    /// The last candidate: its bloat, region and coefficients.
    last: (Bloat, WorkingRegion, Vec<f64>),
    /// The best proved certificate so far, with its flow margin, while the
    /// bloat escalates towards `Interior::min_flow_margin`.
    best: Option<(f64, Synthesis)>,
    /// Whether the simulation rules out every certificate (see
    /// [`Synthesis::simulation_rules_out`]).
    ruled_out: bool,
    /// What a failure adds to its reason (see [`Evidence::note`]).
    failure_note: Option<String>,
    /// Seconds the SOS learner has spent, over every bloat value.
    #[cfg_attr(not(feature = "sos"), allow(dead_code))]
    sos_seconds: f64,
    /// Whether the seed has had its one check with
    /// [`SynthOptions::seed_check_limit`] (later regions check it within
    /// their own time, with the learner's limit).
    seed_checked: bool,
}

impl Progress {
    /// Records why the LP learner gave no candidate (`which`: the rows it
    /// had). Out of time, the last candidate's failure says more, if there
    /// was one.
    fn no_candidate(&mut self, why: NoCandidate, which: String) {
        match why {
            NoCandidate::Infeasible => {
                self.last_failure = format!("the learner found no candidate {which}");
            }
            NoCandidate::OutOfTime if self.last_report.is_none() => {
                self.last_failure =
                    format!("the time ran out before the LP learner found a candidate {which}");
            }
            NoCandidate::OutOfTime => {}
        }
    }

    /// Records a candidate that `report` did not prove with `bloat`.
    fn not_proved(&mut self, bloat: Bloat, report: Report) {
        self.last_failure = format!("not proved with bloat {bloat}: {}", summary(&report));
        self.last_report = Some(report);
    }
}

/// The instance a candidate is checked on: the spec and problem with the
/// bloated working region.
struct Target<'a> {
    spec: &'a Spec,
    problem: &'a Problem,
    bloat: Bloat,
    region: &'a WorkingRegion,
}

impl Target<'_> {
    fn proof(&self, coefficients: Vec<f64>, seeded: bool, report: Report) -> Proof {
        Proof {
            coefficients,
            bloat: self.bloat,
            region: self.region.clone(),
            seeded,
            report,
        }
    }
}

/// The sample pools of one region, evaluated once for every `mu`.
struct Evaluated {
    region: Vec<(Vec<f64>, Vec<f64>)>,
    init: Vec<(Vec<f64>, Vec<f64>)>,
    positive: Vec<(Vec<f64>, Vec<f64>)>,
    /// The mean of the region's rows (the LP's tightness objective).
    tight: Vec<f64>,
}

impl Evaluated {
    fn of(basis: &Basis<'_>, pool: &Samples) -> Evaluated {
        let region = basis.eval_many(&pool.region);
        let init = basis.eval_monomials(&pool.init);
        let mut pos_pts: Vec<Vec<f64>> = pool.unsafe_.clone();
        pos_pts.extend(pool.boundary.iter().cloned());
        let positive = basis.eval_monomials(&pos_pts);
        let rows = rows_of(&region, 0, 0.0);
        let mut tight = vec![0.0; basis.n];
        for r in &rows {
            for (ti, ci) in tight.iter_mut().zip(&r.coefficients) {
                *ti += ci / rows.len().max(1) as f64;
            }
        }
        Evaluated {
            region,
            init,
            positive,
            tight,
        }
    }
}

impl Cegis<'_> {
    /// A proved certificate as the search's result.
    fn done(&self, proof: Proof, iterations: usize, stages: StageTimes) -> Synthesis {
        Synthesis {
            certified: true,
            coefficients: proof.coefficients,
            bloat: proof.bloat,
            region: proof.region,
            iterations,
            seeded: proof.seeded,
            stages,
            seconds: self.start.elapsed().as_secs_f64(),
            simulation: self.sim.clone(),
            report: Some(proof.report),
            failure: None,
            simulation_rules_out: false,
            no_bounded_invariant: false,
            basis: self.model.basis.clone(),
            learner: (!proof.seeded).then_some(Learner::Lp),
            on_declared_set: self.options.on_declared_set,
        }
    }

    /// Verifies the original-basis coefficients `a` on `target`.
    fn check(&self, target: &Target<'_>, a: &[f64], progress: &mut Progress) -> Report {
        self.check_with(
            target,
            a,
            progress,
            &verify_options(self.deadline.get(), LP_CHECK_LIMIT),
        )
    }

    /// [`Cegis::check`] of an SOS learner's candidate: by `deadline`, with
    /// no limit per condition and the Putinar prover first (see
    /// [`Options::sos_first`]). Such a candidate took seconds to solve and
    /// comes with an identity of the kind that prover searches for.
    #[cfg(feature = "sos")]
    fn check_sos(
        &self,
        target: &Target<'_>,
        a: &[f64],
        progress: &mut Progress,
        deadline: Instant,
    ) -> Report {
        // A candidate found near the region's end keeps a little time to
        // be proved, within the search's own end: it cost the solve, and
        // its check is the cheaper part (0.2 s after the coupled
        // oscillators' 2.9 s solve, which ended with the region's time).
        let end = self.start + self.options.timeout;
        let grace = Instant::now() + self.budget.get().mul_f64(SOS_CHECK_GRACE);
        let until = deadline.min(self.deadline.get()).max(grace.min(end));
        let options = Options {
            sos_first: true,
            ..verify_options(until, Duration::MAX)
        };
        self.check_with(target, a, progress, &options)
    }

    fn check_with(
        &self,
        target: &Target<'_>,
        a: &[f64],
        progress: &mut Progress,
        options: &Options,
    ) -> Report {
        let t = Instant::now();
        let report = verify::verify_with(
            target.spec,
            target.problem,
            &self.model,
            &exact_all(a),
            options,
        );
        progress.stages.verify += t.elapsed().as_secs_f64();
        report
    }

    /// Searches on the region bloated by `bloat` (`last`: the last bloat
    /// value): the search's result, or `None` to go on with the next one.
    /// Ends the current region's search at `deadline`, with `budget` in
    /// all, `sos_share` of it the SOS learner's (under `auto`), whose
    /// count starts again.
    fn until(&self, deadline: Instant, budget: Duration, sos_share: f64, progress: &mut Progress) {
        self.deadline.set(deadline);
        self.lp.deadline.set(deadline);
        self.budget.set(budget);
        self.sos_share.set(sos_share);
        progress.sos_seconds = 0.0;
    }

    /// The search on `region` (made with `bloat`); `last` says whether it
    /// is the last region tried.
    fn on_region(
        &self,
        bloat: Bloat,
        region: WorkingRegion,
        last: bool,
        progress: &mut Progress,
    ) -> Option<Synthesis> {
        // On the declared set itself, `region` is only where samples are drawn.
        let instance = Instance::of(self.spec, self.problem);
        let instance = if self.within.is_some() {
            instance
        } else {
            instance.with_region(region.to_shape())
        };
        let (vspec, vproblem) = instance.with_mode(self.options.mode).into_parts();
        let target = Target {
            spec: &vspec,
            problem: &vproblem,
            bloat,
            region: &region,
        };
        // The seed, as is. With an interior step asked for, a proved seed
        // is moved inside like any other proof (the learner keeps near it)
        // and returned as is only if that fails.
        let mut proved_seed = self.options.seed_coefficients.as_ref().and_then(|seed| {
            let first = !std::mem::replace(&mut progress.seed_checked, true);
            let r = if first {
                // The first check may run past the region's share of the
                // time, to the search's end: a seed built to be proved (a
                // Lyapunov candidate) is worth its limit once.
                let end = self.start + self.options.timeout;
                let options = Options {
                    // A Lyapunov candidate's conditions are the kind the
                    // Putinar prover settles (its flow condition on
                    // Laub-Loomis: 0.6 s, where the interval prover ran
                    // out of time).
                    sos_first: self.options.seed_check_limit > LP_CHECK_LIMIT,
                    ..verify_options(end, self.options.seed_check_limit)
                };
                self.check_with(&target, seed, progress, &options)
            } else {
                self.check(&target, seed, progress)
            };
            if first && r.verdict != Verdict::Valid {
                // Said until a later failure says more (a search out of
                // time after this check would otherwise report that no
                // region was searched).
                progress.last_failure = format!("the seed was not proved as is: {}", summary(&r));
            }
            (r.verdict == Verdict::Valid).then(|| (seed.clone(), r))
        });
        if !self.options.interior.any()
            && let Some((seed, report)) = proved_seed.take()
        {
            return Some(self.done(target.proof(seed, true, report), 0, progress.stages.clone()));
        }
        let pool = sample(
            self.spec,
            self.problem,
            &self.initial,
            (&region, self.within.as_ref()),
            self.options.mode,
            &mut progress.rng,
            1500,
        );
        // Segments from X0's centre to these points of Xb cross the zero
        // set of a proved certificate (see `Interior::flow`).
        let centre: Vec<f64> = self.initial.iter().map(|&(l, h)| 0.5 * (l + h)).collect();
        let targets: Vec<Vec<f64>> = pool
            .region
            .iter()
            .step_by((pool.region.len() / 128).max(1))
            .cloned()
            .collect();
        let zero_set = ZeroSet {
            basis: &self.basis,
            centre: &centre,
            targets: &targets,
        };
        let seed_margin = || {
            self.seed_scaled
                .as_deref()
                .map_or(f64::NEG_INFINITY, |a| zero_set_margin(&zero_set, a))
        };
        let min_margin = self.options.interior.min_flow_margin;
        if !self.options.interior.moves()
            && let Some((seed, report)) = proved_seed.take()
        {
            let proved = self.done(target.proof(seed, true, report), 0, progress.stages.clone());
            return keep(&mut progress.best, proved, min_margin, seed_margin);
        }
        if self.options.learner != Learner::Lp {
            if let ControlFlow::Break(found) = self.by_sos(&target, &zero_set, last, progress) {
                return found;
            }
            // A second pass (the largest order) leaves the LP to the first.
            if self.options.learner == Learner::Sos || self.pass.get() == OrderPass::Largest {
                return None;
            }
        }
        let evaluated = Evaluated::of(&self.basis, &pool);
        for &mu in &self.mus {
            if self.lp.exhausted() {
                break;
            }
            if let ControlFlow::Break(found) =
                self.at_rate(mu, &target, &evaluated, &zero_set, progress)
            {
                return found;
            }
        }
        // Last resort on the last region: flow rows only where the theorem
        // asks for them, at the candidate's zero set.
        if last
            && self.zero_set_search
            && proved_seed.is_none()
            && progress.best.is_none()
            && !self.lp.exhausted()
            && let ControlFlow::Break(found) =
                self.at_zero_set(&target, &evaluated, &zero_set, progress)
        {
            return found;
        }
        let (seed, report) = proved_seed?;
        let proved = self.done(
            target.proof(seed, true, report),
            progress.iterations,
            progress.stages.clone(),
        );
        keep(&mut progress.best, proved, min_margin, seed_margin)
    }

    /// The SOS learner's candidates on `target`, one per decay rate, each
    /// checked by the verifier: `Break` as [`Cegis::at_rate`] once one is
    /// proved, `Continue` (with the reason in `progress`) otherwise.
    #[cfg(feature = "sos")]
    fn by_sos(
        &self,
        target: &Target<'_>,
        zero_set: &ZeroSet<'_, '_>,
        last: bool,
        progress: &mut Progress,
    ) -> ControlFlow<Option<Synthesis>> {
        if self.options.learner == Learner::Auto
            && progress.sos_seconds >= self.budget.get().as_secs_f64() * self.sos_share.get()
        {
            return ControlFlow::Continue(());
        }
        // Building the program may take until the synthesis' own deadline;
        // its solves have the SOS learner's share.
        let t = Instant::now();
        let program = sos::SosProgram::new(
            target.spec,
            target.problem,
            &self.model,
            self.deadline.get(),
        );
        progress.stages.learn += t.elapsed().as_secs_f64();
        progress.sos_seconds += t.elapsed().as_secs_f64();
        let program = match program {
            Ok(p) => p,
            Err(why) => {
                if self.options.learner == Learner::Sos {
                    progress.last_failure = why.to_string();
                }
                return ControlFlow::Continue(());
            }
        };
        // Under `auto` the LP keeps half the budget, or a fifth once the
        // program needs SDD blocks: the SOS learner's share counts over
        // every bloat value.
        let budget = match self.options.learner {
            Learner::Auto => {
                let by_share = |share: f64| {
                    let left =
                        (self.budget.get().as_secs_f64() * share - progress.sos_seconds).max(0.0);
                    self.deadline
                        .get()
                        .min(Instant::now() + std::time::Duration::from_secs_f64(left))
                };
                SosBudget {
                    psd: by_share(self.sos_share.get()),
                    sdd: by_share(SDD_SOS_SHARE),
                }
            }
            _ => SosBudget {
                psd: self.deadline.get(),
                sdd: self.deadline.get(),
            },
        };
        let started = Instant::now();
        let found = self.by_sos_until(program, budget, target, zero_set, last, progress);
        progress.sos_seconds += started.elapsed().as_secs_f64();
        found
    }

    /// [`Cegis::by_sos`] with `program` built, within `budget`.
    #[cfg(feature = "sos")]
    fn by_sos_until(
        &self,
        program: sos::SosProgram,
        budget: SosBudget,
        target: &Target<'_>,
        zero_set: &ZeroSet<'_, '_>,
        last: bool,
        progress: &mut Progress,
    ) -> ControlFlow<Option<Synthesis>> {
        let horizon = self.options.simulation.horizon.max(1e-9);
        // The least relaxation order first, then two degrees more.
        let mut program = Some(program);
        let mut deadline = budget.psd;
        // The constant rate whose margin came closest: its margin, rate.
        let mut closest: Option<(f64, f64)> = None;
        let largest = |o: &Order| matches!(o, Order::Raised(SOS_RAISED_LAST));
        let orders = SOS_ORDERS.iter().filter(|o| match self.pass.get() {
            OrderPass::Every => true,
            OrderPass::Cheaper => !largest(o),
            OrderPass::Largest => largest(o),
        });
        for &order in orders {
            let Some(p) = program.take() else { break };
            let (mut p, name) = match order {
                Order::Raised(extra) => (p.with_order(extra), format!("+{extra}")),
                Order::Strengthened
                    if self.spec.states.len() >= STRENGTHENED_ORDER_STATES
                        && p.can_strengthen() =>
                {
                    (p.strengthened(), "strengthened".to_string())
                }
                Order::Strengthened => {
                    program = Some(p);
                    continue;
                }
            };
            let mut rates = sos_rates(self.options.mode, self.problem);
            let mut k = 0;
            while let Some(&rate) = rates.get(k) {
                if Instant::now() >= deadline {
                    return ControlFlow::Continue(());
                }
                let mu = rate / horizon;
                let t = Instant::now();
                let solved = p.solve(mu, deadline);
                progress.stages.learn += t.elapsed().as_secs_f64();
                // Too large with PSD blocks: the same rate again with the
                // large blocks SDD (and so on at the higher order).
                let too_large = matches!(
                    solved,
                    Err(sos::SosFailure::TooLarge(_) | sos::SosFailure::TooSlow(..))
                );
                if too_large && !p.is_sdd() {
                    p = p.with_sdd(crate::verify::sdp::SDD_FROM);
                    deadline = budget.sdd;
                    // Each SDD solve takes seconds, so `μ = 0` goes last:
                    // `-∇B·f >= t` fails for every B at a rest point of the
                    // flow, and Xb holds one whenever trajectories from X0
                    // settle (every bounded invariant, every hull of
                    // converging trajectories).
                    if let Some(zero) = rates[k..].iter().position(|&r| r == 0.0) {
                        let r = rates.remove(k + zero);
                        rates.push(r);
                    }
                    continue;
                }
                k += 1;
                progress.iterations += 1;
                let a = match solved {
                    Ok((a, _margin)) => a,
                    Err(why @ (sos::SosFailure::TooLarge(_) | sos::SosFailure::TooSlow(..))) => {
                        progress.last_failure = why.to_string();
                        break;
                    }
                    Err(why) => {
                        if let sos::SosFailure::NoMargin(m) = why
                            && closest.is_none_or(|c| m > c.0)
                        {
                            closest = Some((m, rate));
                        }
                        progress.last_failure = format!("{why} (mu = {mu}, order {name})");
                        continue;
                    }
                };
                if let Some(found) = self.try_sos_candidate(a, target, zero_set, progress, deadline)
                {
                    return ControlFlow::Break(found);
                }
            }
            program = Some(p);
        }
        // Last resort of `--learner sos` on the last region, every constant
        // rate having failed at every order: a multiplier of B that varies
        // over Xb, by alternation from the rate whose margin came closest,
        // at the highest order (the program kept). Each round is two
        // solves. Under `auto` the LP comes next instead: on every system
        // tried where the alternation certified (bistable fields on their
        // declared domains) the LP did too, sooner, and where it did not
        // (a bistable field in three states) its rounds took the LP's time
        // (0.5 s became 10 s); on every region, the SOS time of the
        // regions without a certificate doubled (a limit cycle certified
        // in 2.2 s took 10 s).
        if let Some(p) = program
            .filter(|p| last && self.options.learner == Learner::Sos && !p.is_sdd() && p.has_flow())
            && Instant::now() < deadline
        {
            let mu =
                closest.map_or(sos_rates(self.options.mode, self.problem)[0], |c| c.1) / horizon;
            let mut found = None;
            // Learning time up to each candidate, so that a proof's record
            // counts it.
            let mut since = Instant::now();
            let mut accept = |a: Vec<f64>, _margin: f64| {
                progress.stages.learn += since.elapsed().as_secs_f64();
                progress.iterations += 1;
                found = self.try_sos_candidate(a, target, zero_set, progress, deadline);
                since = Instant::now();
                found.is_some()
            };
            let solved = p.solve_alternating(mu, deadline, &mut accept);
            progress.stages.learn += since.elapsed().as_secs_f64();
            if let Some(found) = found {
                return ControlFlow::Break(found);
            }
            if let Err(why) = solved {
                progress.last_failure = format!(
                    "{why} (a multiplier of B of degree {}, order +{})",
                    p.multiplier_degree(),
                    SOS_RAISED_LAST
                );
            }
        }
        ControlFlow::Continue(())
    }

    /// Checks the SOS learner's candidate `a` on `target` by `deadline`:
    /// the result to end the search with once it is proved (as
    /// [`Cegis::at_rate`]: the certificate, or the best one kept while the
    /// bloat escalates), `None` to go on.
    #[cfg(feature = "sos")]
    fn try_sos_candidate(
        &self,
        a: Vec<f64>,
        target: &Target<'_>,
        zero_set: &ZeroSet<'_, '_>,
        progress: &mut Progress,
        deadline: Instant,
    ) -> Option<Option<Synthesis>> {
        let report = self.check_sos(target, &a, progress, deadline);
        progress.last = (target.bloat, target.region.clone(), a.clone());
        if report.verdict != Verdict::Valid {
            progress.not_proved(target.bloat, report);
            return None;
        }
        let scaled = self.basis.scaled(&a);
        let mut proved = self.done(
            target.proof(a, false, report),
            progress.iterations,
            progress.stages.clone(),
        );
        proved.learner = Some(Learner::Sos);
        let margin = || scaled.map_or(f64::NEG_INFINITY, |s| zero_set_margin(zero_set, &s));
        let min_margin = self.options.interior.min_flow_margin;
        Some(keep(&mut progress.best, proved, min_margin, margin))
    }

    /// Without the SOS learner built in: `--learner sos` has nothing to
    /// offer, `auto` goes on with the LP.
    #[cfg(not(feature = "sos"))]
    fn by_sos(
        &self,
        _target: &Target<'_>,
        _zero_set: &ZeroSet<'_, '_>,
        _last: bool,
        progress: &mut Progress,
    ) -> ControlFlow<Option<Synthesis>> {
        if self.options.learner == Learner::Sos {
            progress.last_failure =
                "this build has no SOS learner (built without the `sos` feature)".into();
        }
        ControlFlow::Continue(())
    }

    /// CEGIS with flow rows only at the zero set of each candidate (and at
    /// the verifier's flow counterexamples): what the flow condition asks
    /// (`∇B·f < 0` where `B = 0`), not the decay rows of [`Cegis::at_rate`]
    /// at every sample of Xb, which cannot hold where an equilibrium lies
    /// in `{B >= 0}`. The zero set is found on segments from X0's centre.
    /// Results as for [`Cegis::at_rate`].
    fn at_zero_set(
        &self,
        target: &Target<'_>,
        evaluated: &Evaluated,
        zero_set: &ZeroSet<'_, '_>,
        progress: &mut Progress,
    ) -> ControlFlow<Option<Synthesis>> {
        let init_pool = rows_of(&evaluated.init, 0, 0.0);
        let pos_pool = rows_of(&evaluated.positive, 1, 0.0);
        let mut flow_pool: Vec<Row> = Vec::new();
        let mut active = [stride(&init_pool, 64), stride(&pos_pool, 64), Vec::new()];
        let seed = self
            .seed_scaled
            .as_deref()
            .map(|s| (s, self.options.seed_weight));
        for _ in 0..self.options.max_iterations {
            if self.lp.exhausted() {
                break;
            }
            progress.iterations += 1;
            let t = Instant::now();
            let candidate = learn_checked(
                [&init_pool[..], &pos_pool[..], &flow_pool[..]],
                &mut active,
                &evaluated.tight,
                seed,
                [LEARN_MARGIN; 3],
                &self.lp,
            );
            progress.stages.learn += t.elapsed().as_secs_f64();
            let candidate = match candidate {
                Ok(c) => c,
                Err(why) => {
                    progress.no_candidate(why, "with flow rows at the zero set".into());
                    break;
                }
            };
            let a = self.basis.to_original(&candidate);
            let report = self.check(target, &a, progress);
            progress.last = (target.bloat, target.region.clone(), a.clone());
            if report.verdict == Verdict::Valid {
                let proved = self.done(
                    target.proof(a, false, report),
                    progress.iterations,
                    progress.stages.clone(),
                );
                let margin = || zero_set_margin(zero_set, &candidate);
                let min_margin = self.options.interior.min_flow_margin;
                return ControlFlow::Break(keep(&mut progress.best, proved, min_margin, margin));
            }
            // The flow condition where this candidate is zero.
            let zeros = zero_points(
                zero_set.basis,
                &candidate,
                zero_set.centre,
                zero_set.targets,
            );
            let at_zeros = rows_of(&self.basis.eval_many(&zeros), 2, 0.0);
            let mut progressed = !at_zeros.is_empty();
            flow_pool.extend(at_zeros.iter().cloned());
            active[2].extend(at_zeros);
            for (kind, pts) in counterexample_rows(
                &report,
                self.spec.states.len(),
                &self.initial,
                &mut progress.rng,
            ) {
                let rows = rows_of(&self.basis.eval_for(kind, &pts), kind, 0.0);
                if kind == 2 {
                    flow_pool.extend(rows.iter().cloned());
                }
                active[kind as usize].extend(rows);
                progressed = true;
            }
            progress.not_proved(target.bloat, report);
            if !progressed {
                break;
            }
        }
        ControlFlow::Continue(())
    }

    /// CEGIS iterations at decay rate `mu`: `Break` with the search's
    /// result (or `None` for the next bloat value) once a candidate is
    /// proved; `Continue` to try the next rate.
    fn at_rate(
        &self,
        mu: f64,
        target: &Target<'_>,
        evaluated: &Evaluated,
        zero_set: &ZeroSet<'_, '_>,
        progress: &mut Progress,
    ) -> ControlFlow<Option<Synthesis>> {
        // Long by design: one CEGIS loop at one decay rate (learn, verify, move inside,
        // add counterexamples); the active rows are its state.
        let init_pool = rows_of(&evaluated.init, 0, mu);
        let pos_pool = rows_of(&evaluated.positive, 1, mu);
        let flow_pool = rows_of(&evaluated.region, 2, mu);
        // Active sets: the initial box's vertices and a stride of the pools.
        let pools = [&init_pool[..], &pos_pool[..], &flow_pool[..]];
        let mut active = [
            stride(&init_pool, 64),
            stride(&pos_pool, 64),
            stride(&flow_pool, 128),
        ];
        let seed = self
            .seed_scaled
            .as_deref()
            .map(|s| (s, self.options.seed_weight));
        let tight = &evaluated.tight;
        // Set after a check left conditions unknown without a counterexample:
        // the next candidate is the one with the widest common margin on the
        // same rows, which the provers settle more easily than the tightest.
        let mut widest_next = false;
        let mut widest_tried = false;
        for _ in 0..self.options.max_iterations {
            if self.lp.exhausted() {
                break;
            }
            progress.iterations += 1;
            let t = Instant::now();
            let candidate = if std::mem::take(&mut widest_next) {
                widest_tried = true;
                widest_learn(&active, tight, &self.lp)
            } else {
                learn_checked(pools, &mut active, tight, seed, [LEARN_MARGIN; 3], &self.lp)
            };
            progress.stages.learn += t.elapsed().as_secs_f64();
            let proved = match candidate {
                Ok(c) => c,
                Err(why) => {
                    progress.no_candidate(why, format!("for mu = {mu}"));
                    break;
                }
            };
            let a = self.basis.to_original(&proved);
            let report = self.check(target, &a, progress);
            progress.last = (target.bloat, target.region.clone(), a.clone());
            if report.verdict == Verdict::Valid {
                // Prefer an interior certificate when asked, if it is proved too.
                let moved = if self.options.interior.moves() {
                    interior_learn(
                        pools,
                        &active,
                        tight,
                        seed,
                        LEARN_MARGIN,
                        self.options.interior,
                        &proved,
                        zero_set,
                        &self.lp,
                    )
                } else {
                    None
                };
                let (coefficients, report, scaled) = moved
                    .and_then(|scaled| {
                        let b = self.basis.to_original(&scaled);
                        let r = self.check(target, &b, progress);
                        (r.verdict == Verdict::Valid).then_some((b, r, scaled))
                    })
                    .unwrap_or((a, report, proved));
                let proved = self.done(
                    target.proof(coefficients, false, report),
                    progress.iterations,
                    progress.stages.clone(),
                );
                let margin = || zero_set_margin(zero_set, &scaled);
                let min_margin = self.options.interior.min_flow_margin;
                return ControlFlow::Break(keep(&mut progress.best, proved, min_margin, margin));
            }
            // Counterexamples join the LP, with a few neighbours.
            let mut progressed = false;
            for (kind, pts) in counterexample_rows(
                &report,
                self.spec.states.len(),
                &self.initial,
                &mut progress.rng,
            ) {
                active[kind as usize].extend(rows_of(&self.basis.eval_for(kind, &pts), kind, mu));
                progressed = true;
            }
            let undecided = report.verdict == Verdict::Unknown;
            progress.not_proved(target.bloat, report);
            if !progressed {
                if undecided && !widest_tried {
                    widest_next = true;
                    continue;
                }
                break; // unknown without counterexamples: try the next mu
            }
        }
        ControlFlow::Continue(())
    }

    /// The search's result when no bloat value returned one: the best
    /// proved certificate passed over for a larger bloat, or the last
    /// candidate, not certified.
    fn finish(self, progress: Progress) -> Synthesis {
        if let Some((_, mut s)) = progress.best {
            s.iterations = progress.iterations;
            s.stages = progress.stages;
            s.seconds = self.start.elapsed().as_secs_f64();
            return s;
        }
        let (bloat, region, coefficients) = progress.last;
        // Why no certificate can exist, when the simulation shows it.
        let inside = |x: &[f64]| match self.within.as_ref() {
            Some(w) => w.holds_at(x, &self.spec.states),
            None => region.contains(x),
        };
        let entry = self
            .problem
            .requires_containment()
            .then(|| start_outside(self.spec, &self.sim, &inside))
            .flatten()
            .or_else(|| entering_unsafe(self.spec, self.problem, &self.sim, &inside));
        let simulation_rules_out = progress.ruled_out || entry.is_some();
        let no_bounded_invariant = progress.ruled_out && entry.is_none();
        let failure = entry.unwrap_or(progress.last_failure);
        let failure = match progress.failure_note {
            Some(note) => format!("{failure}; {note}"),
            None => failure,
        };
        Synthesis {
            certified: false,
            coefficients,
            bloat,
            region,
            iterations: progress.iterations,
            seeded: false,
            stages: progress.stages,
            seconds: self.start.elapsed().as_secs_f64(),
            simulation: self.sim,
            report: progress.last_report,
            failure: Some(failure),
            simulation_rules_out,
            no_bounded_invariant,
            learner: None,
            basis: self.model.basis,
            on_declared_set: self.options.on_declared_set,
        }
    }
}

/// A simulated start point (a point of X0) outside the working region
/// proved on (`inside` says what is in it), said as the reason no
/// certificate exists where the problem requires X0 ⊆ Xb.
fn start_outside(spec: &Spec, sim: &Simulation, inside: &dyn Fn(&[f64]) -> bool) -> Option<String> {
    let x = sim
        .trajectories
        .iter()
        .map(|t| t.state(0))
        .find(|x| !inside(x))?;
    Some(format!(
        "no certificate can exist: the initial point ({}) lies outside the working region, so X0 ⊆ Xb fails; the initial set or the region must change",
        point_words(spec, x)
    ))
}

/// `x = 1.0000, y = -0.5000`: a state, for messages.
fn point_words(spec: &Spec, x: &[f64]) -> String {
    spec.states
        .iter()
        .zip(x)
        .map(|(n, v)| format!("{n} = {v:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A simulated trajectory that enters the unsafe set, said as the reason no
/// certificate exists: `B <= 0` holds along every trajectory from X0 while it
/// stays in Xb, and `B > 0` on the unsafe set within Xb: only a
/// trajectory that stays in Xb (`inside`) up to the unsafe point counts.
/// (Only used to explain a failed search: a numerical point near the
/// set's edge is not a proof.)
fn entering_unsafe(
    spec: &Spec,
    problem: &Problem,
    sim: &Simulation,
    inside: &dyn Fn(&[f64]) -> bool,
) -> Option<String> {
    let unsafe_set = problem.unsafe_set?;
    let in_unsafe = membership(spec, unsafe_set);
    for tr in &sim.trajectories {
        for k in 0..tr.len() {
            let x = tr.state(k);
            if !inside(x) {
                break;
            }
            if in_unsafe.holds_at(x, &spec.states) {
                let start = point_words(spec, tr.state(0));
                let at = point_words(spec, x);
                if k == 0 {
                    return Some(format!(
                        "no certificate can exist: the initial point ({}) lies in the unsafe set `{}`: the initial and unsafe sets overlap",
                        start, spec.sets[unsafe_set].name,
                    ));
                }
                return Some(format!(
                    "no certificate can exist: the simulated trajectory from ({}) enters the unsafe set `{}` at t = {:.4}, at ({}); the initial set or the horizon must change",
                    start, spec.sets[unsafe_set].name, tr.times[k], at
                ));
            }
        }
    }
    None
}

/// The counterexamples of a report, each with 4 random neighbours (within
/// 1e-3 of X0's widths), grouped by the learner's row kind (0 init, 1
/// unsafe or boundary, 2 flow); conditions without a row kind are skipped.
fn counterexample_rows(
    report: &Report,
    dim: usize,
    initial: &[(f64, f64)],
    rng: &mut ChaCha8Rng,
) -> Vec<(u8, Vec<Vec<f64>>)> {
    let mut out = Vec::new();
    for c in &report.conditions {
        let Some(cx) = &c.counterexample else {
            continue;
        };
        let p: Vec<f64> = cx.point.iter().take(dim).map(|(_, v)| *v).collect();
        let mut pts = vec![p.clone()];
        for _ in 0..4 {
            pts.push(
                p.iter()
                    .zip(initial)
                    .map(|(v, (lo, hi))| v + 1e-3 * (hi - lo + 1e-3) * rng.random_range(-1.0..1.0))
                    .collect(),
            );
        }
        let kind = match c.name {
            "init" => 0,
            "unsafe" | "boundary" => 1,
            "flow" => 2,
            _ => continue,
        };
        out.push((kind, pts));
    }
    out
}

/// A certificate the verifier proved during the search.
struct Proof {
    /// Its coefficients (exactly these were verified).
    coefficients: Vec<f64>,
    /// The bloat value of the region it was proved on.
    bloat: Bloat,
    /// That region.
    region: WorkingRegion,
    /// Whether it is the search's seed, as given.
    seeded: bool,
    /// The verifier's report.
    report: Report,
}

/// A proved certificate `proved`: returned when no flow margin is asked
/// for (`target` 0) or its margin reaches it; otherwise kept in `best` if
/// its margin beats the best so far, and `None` (try the next bloat).
fn keep(
    best: &mut Option<(f64, Synthesis)>,
    proved: Synthesis,
    target: f64,
    margin: impl FnOnce() -> f64,
) -> Option<Synthesis> {
    if target <= 0.0 {
        return Some(proved);
    }
    let m = margin();
    if m >= target {
        return Some(proved);
    }
    if best.as_ref().is_none_or(|(b, _)| m > *b) {
        *best = Some((m, proved));
    }
    None
}

fn summary(r: &Report) -> String {
    r.conditions
        .iter()
        .filter(|c| c.verdict != Verdict::Valid)
        .map(|c| format!("{} {:?}", c.name, c.verdict).to_lowercase())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The problem's escalating bloat sequence (`simulation.bloat`), or the
/// default absolute sequence 0.05, 0.1, 0.2, 0.4.
pub fn bloats_of(problem: &Problem) -> Vec<Bloat> {
    match &problem.simulation.bloat {
        Some(b) => b
            .epsilons
            .iter()
            .map(|e| {
                if b.relative {
                    Bloat::Relative(to_f64(e))
                } else {
                    Bloat::Absolute(to_f64(e))
                }
            })
            .collect(),
        None => [0.05, 0.1, 0.2, 0.4]
            .into_iter()
            .map(Bloat::Absolute)
            .collect(),
    }
}

/// Exact rational bounds of an `f64` box.
pub fn exact_box(b: &[(f64, f64)]) -> Vec<(Rational, Rational)> {
    b.iter()
        .map(|(l, h)| {
            (
                rational_from_f64(*l).unwrap(),
                rational_from_f64(*h).unwrap(),
            )
        })
        .collect()
}

/// The `f64` box of exact bounds.
pub fn float_box(b: &[(Rational, Rational)]) -> BoxBounds {
    b.iter().map(|(l, h)| (to_f64(l), to_f64(h))).collect()
}

impl Synthesis {
    /// The certificate record (`reachbc synth --json`; read back by
    /// `reachbc verify --certificate`; one dataset record).
    pub fn to_record(
        &self,
        spec: &Spec,
        mode: Mode,
        initial: &[(Rational, Rational)],
        inputs: &[(String, Rational)],
    ) -> Record {
        let exact = exact_all(&self.coefficients);
        let (kind, epsilon) = match self.bloat {
            Bloat::Absolute(e) => ("absolute", e),
            Bloat::Relative(e) => ("relative", e),
            Bloat::Widened(e) => ("widened", e),
        };
        Record {
            ok: Some(true),
            certified: self.certified,
            certificate: Some(CertificateBody {
                polynomial: Some(crate::model::combine(&self.basis, &exact).to_string()),
                monomials: Some(self.basis.iter().map(|m| m.to_string()).collect()),
                coefficients: self.coefficients.iter().map(|&c| c.into()).collect(),
            }),
            states: Some(spec.states.clone()),
            initial: Some(Number::exact_box(&spec.states, initial)),
            inputs: Some(
                inputs
                    .iter()
                    .map(|(n, v)| (n.clone(), Number::exact_of(v)))
                    .collect(),
            ),
            epsilon: Some(epsilon),
            bloat: Some(kind.to_string()),
            mode: Some(mode),
            // Proved on the problem's own set: a record without rows
            // names it (verify and compile read the problem's region).
            region: (!self.on_declared_set).then(|| {
                self.region
                    .constraints()
                    .into_iter()
                    .map(|c| RegionRow {
                        bound: c.bound.into(),
                        normal: c.normal.into_iter().map(Number::from).collect(),
                    })
                    .collect()
            }),
            iterations: Some(self.iterations),
            learner: self.learner.map(|l| l.name().to_string()),
            seeded: Some(self.seeded),
            seconds: Some(self.seconds),
            stages: Some(self.stages.clone()),
            failure: self.failure.clone(),
            ..Record::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed mode's SOS rates are the positive ones, in their order; a
    /// working-region or time-augmented problem keeps every rate.
    #[cfg(feature = "sos")]
    #[test]
    fn closed_mode_tries_only_positive_sos_rates() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let (spec, _) = crate::load_spec(&root.join("examples/tutorial.yaml"))
            .ok()
            .unwrap();
        let p = &spec.problems[0];
        assert_eq!(sos_rates(Mode::Closed, p), [1.0, 0.3, 3.0]);
        assert_eq!(sos_rates(Mode::WorkingRegion, p), SOS_RATES);
        let t = crate::symbolic::rational::Rational::from_integer(2.into());
        let (_, timed) = crate::model::time_augmented(&spec, p, &t).unwrap();
        assert_eq!(sos_rates(Mode::Closed, &timed), SOS_RATES);
    }

    /// The regions closed mode tries on `spec`'s first problem, hull `X0`
    /// (a box), by the bloat that made each.
    fn closed_regions(source: &str) -> Vec<Bloat> {
        regions_of(source).into_iter().map(|(b, _)| b).collect()
    }

    /// The regions closed mode tries on `source`'s first problem.
    fn regions_of(source: &str) -> Vec<(Bloat, WorkingRegion)> {
        let spec = crate::front::parse_spec(source, "test.yaml").unwrap();
        let problem = &spec.problems[0];
        let hull = WorkingRegion::from_shape(&spec.sets[problem.initial].shape, spec.states.len())
            .unwrap();
        let options = SynthOptions::new(
            Duration::from_secs(1),
            Mode::Closed,
            bloats_of(problem),
            Settings::new(5.0),
        );
        let closed = ClosedHull {
            widen: true,
            ..ClosedHull::default()
        };
        regions_to_try(&spec, problem, &options, &hull, &closed)
    }

    /// A closed problem in `n` states on `[-4, 4]^n`, X0 `[0.5, 1]^n`.
    fn closed_in(n: usize) -> String {
        let names: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
        let each = |v: &str| {
            names
                .iter()
                .map(|x| format!("{x}: {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "system:\n  name: s\n  states: [{}]\n  dynamics: {{{}}}\nsets:\n  domain: {{box: {{{}}}}}\n  init: {{box: {{{}}}}}\ntemplates:\n  q: {{degree: 2}}\nproblems:\n  p: {{domain: domain, initial: init, template: q, mode: closed, horizon: 5}}\n",
            names.join(", "),
            names
                .iter()
                .map(|x| format!("{x}: -{x}"))
                .collect::<Vec<_>>()
                .join(", "),
            each("[-4, 4]"),
            each("[0.5, 1]"),
        )
    }

    /// From four states on, the two least widened boxes come before the
    /// octagons; in two or three, every octagon comes first. Each box is widened
    /// from the hull bloated by the last bloat value, within the domain.
    #[test]
    fn widened_boxes_lead_from_four_states_on() {
        let octagons: Vec<Bloat> = [0.05, 0.1, 0.2, 0.4].map(Bloat::Absolute).into();
        let boxes: Vec<Bloat> = CLOSED_WIDENINGS.map(Bloat::Widened).into();
        for n in [2, 3] {
            let order = closed_regions(&closed_in(n));
            assert_eq!(
                order,
                [octagons.clone(), boxes.clone()].concat(),
                "{n} states"
            );
        }
        for n in [4, 5] {
            let order = closed_regions(&closed_in(n));
            let expected = [&boxes[..2], &octagons[..], &boxes[2..]].concat();
            assert_eq!(order, expected, "{n} states");
        }
    }

    /// With the SOS learner the leading boxes are passed twice, the cheaper
    /// orders on both before the largest on both; every other region once
    /// with every order. Without it (or with no leading boxes) each region
    /// is passed once.
    #[test]
    fn leading_boxes_pass_the_cheaper_orders_before_the_largest() {
        let regions = |n: usize| regions_of(&closed_in(n));
        let kinds = |passes: Vec<(Bloat, WorkingRegion, OrderPass)>| {
            passes
                .into_iter()
                .map(|(b, _, p)| (b, p))
                .collect::<Vec<_>>()
        };
        let [w0, w1, w2] = CLOSED_WIDENINGS.map(Bloat::Widened);
        let octagons = [0.05, 0.1, 0.2, 0.4].map(|b| (Bloat::Absolute(b), OrderPass::Every));
        let four = regions(4);
        let passed = order_passes(four.clone(), true);
        assert_eq!(passed[0].1, four[0].1, "the same box twice");
        assert_eq!(passed[2].1, four[0].1);
        let expected = [
            &[
                (w0, OrderPass::Cheaper),
                (w1, OrderPass::Cheaper),
                (w0, OrderPass::Largest),
                (w1, OrderPass::Largest),
            ][..],
            &octagons[..],
            &[(w2, OrderPass::Every)][..],
        ]
        .concat();
        assert_eq!(kinds(passed), expected);
        let once = kinds(order_passes(four.clone(), false));
        assert_eq!(once.len(), four.len());
        assert!(once.iter().all(|(_, p)| *p == OrderPass::Every));
        // In two states no box leads: one pass each, SOS learner or not.
        let two = kinds(order_passes(regions(2), true));
        assert!(two.iter().all(|(_, p)| *p == OrderPass::Every));
        assert_eq!(two.len(), octagons.len() + CLOSED_WIDENINGS.len());
        // The four leading passes have their own shares of the time.
        let bloats: Vec<Bloat> = expected.iter().map(|(b, _)| *b).collect();
        let slots = time_slots(&bloats, octagons.len(), &ORDER_MAJOR_SHARES);
        assert_eq!(slots[..4], ORDER_MAJOR_SHARES.map(Slot::Leading));
        assert_eq!(slots[4], Slot::Bloats);
        assert_eq!(slots[8], Slot::Trailing);
    }

    /// The time slots of the regions closed mode tries: in two states the
    /// bloat values then the boxes; from four on two leading boxes; a
    /// caller's empty list of bloat values leaves at most two leading.
    #[test]
    fn time_slots_follow_the_regions_order() {
        let (b, w) = (Bloat::Absolute(0.1), Bloat::Widened(0.5));
        let [l0, l1] = LEADING_BOX_SHARES.map(Slot::Leading);
        use Slot::{Bloats, Rest, Same, Trailing};
        assert_eq!(
            time_slots(&[b, b, b, b, w, w, w], 4, &LEADING_BOX_SHARES),
            [Bloats, Same, Same, Same, Trailing, Trailing, Trailing]
        );
        assert_eq!(
            time_slots(&[w, w, b, b, b, b, w], 4, &LEADING_BOX_SHARES),
            [l0, l1, Bloats, Same, Same, Same, Trailing]
        );
        assert_eq!(
            time_slots(&[w, w, b, b], 2, &LEADING_BOX_SHARES),
            [l0, l1, Rest, Same]
        );
        assert_eq!(
            time_slots(&[w, w, w], 0, &LEADING_BOX_SHARES),
            [l0, l1, Rest]
        );
        assert_eq!(time_slots(&[b, b], 2, &LEADING_BOX_SHARES), [Same, Same]);
    }

    /// max x subject to x <= 1 (and x >= `lo`), x in [-2, 2].
    fn lp(lo: f64) -> (microlp::Problem, microlp::Variable) {
        let mut lp = microlp::Problem::new(OptimizationDirection::Maximize);
        let x = lp.add_var(1.0, (-2.0, 2.0));
        lp.add_constraint([(x, 1.0)], ComparisonOp::Le, 1.0);
        lp.add_constraint([(x, 1.0)], ComparisonOp::Ge, lo);
        (lp, x)
    }

    #[test]
    fn the_lp_clock_solves_in_time_and_records_the_pace() {
        let clock = LpClock::new(Instant::now() + Duration::from_secs(60));
        let (mut p, x) = lp(0.0);
        let solution = clock.solve(&mut p).unwrap();
        assert!((solution.var_value(x) - 1.0).abs() < 1e-9);
        assert!(clock.last.get() > Duration::ZERO);
        assert!(!clock.exhausted());
        let (mut p, _) = lp(1.5);
        assert_eq!(clock.solve(&mut p).err(), Some(NoCandidate::Infeasible));
    }

    #[test]
    fn the_widest_candidate_has_the_largest_common_margin() {
        // a0 <= -t (init), a1 >= t (unsafe), a0 + a1 <= -t (flow), |a_i| <= 1:
        // the widest margin is t = 1/2 at a = (-1, 1/2).
        let row = |c: &[f64]| Row {
            coefficients: c.to_vec(),
        };
        let active = [
            vec![row(&[1.0, 0.0])],
            vec![row(&[0.0, 1.0])],
            vec![row(&[1.0, 1.0])],
        ];
        let clock = LpClock::new(Instant::now() + Duration::from_secs(60));
        let a = widest_learn(&active, &[0.0, 0.0], &clock).unwrap();
        assert!(
            (a[0] + 1.0).abs() < 1e-9 && (a[1] - 0.5).abs() < 1e-9,
            "{a:?}"
        );
        // Rows that no coefficients meet with a positive margin: none.
        let contradictory = [vec![row(&[1.0, 0.0])], vec![row(&[1.0, 0.0])], Vec::new()];
        assert_eq!(
            widest_learn(&contradictory, &[0.0, 0.0], &clock),
            Err(NoCandidate::Infeasible)
        );
    }

    #[test]
    fn the_lp_clock_starts_no_solve_slower_than_the_time_left() {
        // The last solve took 1 s and half a second is left: a solve at
        // that pace would end after the deadline.
        let clock = LpClock::new(Instant::now() + Duration::from_millis(500));
        clock.last.set(Duration::from_secs(1));
        assert!(clock.exhausted());
        let (mut p, _) = lp(0.0);
        assert_eq!(clock.solve(&mut p).err(), Some(NoCandidate::OutOfTime));
        // Its duration is not recorded: no solve ran.
        assert_eq!(clock.last.get(), Duration::from_secs(1));
        // A passed deadline refuses whatever the pace.
        let late = LpClock::new(Instant::now());
        assert!(late.exhausted());
        let (mut p, _) = lp(0.0);
        assert_eq!(late.solve(&mut p).err(), Some(NoCandidate::OutOfTime));
    }
}
