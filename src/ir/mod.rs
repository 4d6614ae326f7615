//! The checked spec: the intermediate representation every later stage
//! reads. The front end (the `front` stage) produces it; the model, the back
//! ends and the engines consume it: the resolved names, exact numbers and
//! set shapes a user declared. Nothing here parses.

mod plan;
mod span;

pub use plan::{
    CostWeights, Plan, Proposals, Reflection, RouteSpec, SafeController, ScenarioSpec, Symmetries,
};
pub use span::Span;

use crate::symbolic::expr::Expr;
use crate::symbolic::poly;
use crate::symbolic::rational::Rational;

/// Name of the directory holding a problem's template queries in compiled
/// output. Certificate names may not take it (the spec reader rejects that).
pub const TEMPLATE_DIR: &str = "template";

/// A parsed and checked spec.
#[derive(Clone, Debug)]
pub struct Spec {
    /// The system's name (`system.name`).
    pub name: String,
    /// The file it came from, as given.
    pub file: String,
    /// State names, in order.
    pub states: Vec<String>,
    /// Control input names, in order.
    pub inputs: Vec<String>,
    /// Named constants with their exact values, in order.
    pub parameters: Vec<(String, Rational)>,
    /// Open-loop dynamics per state (parameters substituted, inputs symbolic).
    pub dynamics: Vec<Expr>,
    /// Where the dynamics are defined (see [`Guard`]).
    pub guards: Vec<Guard>,
    /// Controllers by name, in file order.
    pub controllers: Vec<Controller>,
    /// Sets by name, in file order.
    pub sets: Vec<SetDef>,
    /// Certificate templates by name, in file order.
    pub templates: Vec<Template>,
    /// Problems by name, in file order.
    pub problems: Vec<Problem>,
    /// Online planning scenarios by name, in file order.
    pub plans: Vec<Plan>,
}

/// Where an operation of the spec is defined: `expr rel 0` must hold
/// (collected from the expression as written, before simplification could
/// cancel it: `x/x` becomes 1, `0*f` becomes 0).
#[derive(Clone, Debug, PartialEq)]
pub struct Guard {
    /// The expression (a denominator, a `log` argument, ...).
    pub expr: Expr,
    /// What it must satisfy.
    pub rel: GuardRel,
}

/// The relation a [`Guard`] asks of its expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuardRel {
    /// `expr != 0` (a denominator; `cos` under `tan`; `x^2 + y^2` under `atan2`).
    NonZero,
    /// `expr > 0` (`log`; the base of a non-integer negative power).
    Positive,
    /// `expr >= 0` (`sqrt`; the base of a non-integer power).
    NonNegative,
}

/// How a controller sets each input.
#[derive(Clone, Debug, PartialEq)]
pub enum InputLaw {
    /// A feedback law: an expression of states (parameters substituted).
    Feedback(Expr),
    /// Held constant over a horizon; the value comes from the problem or
    /// stays symbolic over the problem's family range.
    Constant,
}

/// A named controller: one law per system input.
#[derive(Clone, Debug)]
pub struct Controller {
    /// Its name.
    pub name: String,
    /// The law for each input, in input order.
    pub laws: Vec<InputLaw>,
    /// The feedback laws again with parameters left as variables (None for
    /// held inputs), so that a planner can rebind a parameter such as a
    /// reference point at run time.
    pub parametric: Vec<Option<Expr>>,
    /// Where the feedback laws are defined.
    pub guards: Vec<Guard>,
}

/// A linear form with ±1 coefficients over at most two states, and its
/// bounds: one row of an octagon.
#[derive(Clone, Debug, PartialEq)]
pub struct OctagonRow {
    /// `(state index, +1 or -1)` terms.
    pub terms: Vec<(usize, i8)>,
    /// Lower bound.
    pub lo: Rational,
    /// Upper bound.
    pub hi: Rational,
}

/// The shape of a set. All sets live in the full state space; states a
/// shape does not mention are unconstrained.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// `lo_i <= x_i <= hi_i` for the listed states.
    Box(Vec<(usize, Rational, Rational)>),
    /// `Σ (x_i - c_i)^2 <= r^2` over the listed states.
    Ball {
        /// Centre coordinates per state.
        center: Vec<(usize, Rational)>,
        /// Radius (positive).
        radius: Rational,
    },
    /// `Σ ((x_i - c_i) / r_i)^2 <= 1`: an axis-aligned ellipsoid.
    Ellipsoid {
        /// Centre coordinates per state.
        center: Vec<(usize, Rational)>,
        /// Semi-axis per centre coordinate, in the same order (positive).
        radii: Vec<Rational>,
    },
    /// `normal · x <= bound`.
    Halfspace {
        /// Normal coefficients per state.
        normal: Vec<(usize, Rational)>,
        /// Right-hand side.
        bound: Rational,
    },
    /// Bounds on `±x_i` and `±x_i ± x_j`.
    Octagon(Vec<OctagonRow>),
    /// `expr <= 0` (`expr < 0` when strict): a set given by an inequality
    /// (`where: "x + y^2 <= 0"`, normalised).
    Where {
        /// The left-hand side minus the right-hand side (sides swapped for
        /// `>=` and `>`).
        expr: Expr,
        /// `<` rather than `<=`.
        strict: bool,
    },
    /// Union of other sets.
    Union(Vec<usize>),
    /// Intersection of other sets.
    Intersection(Vec<usize>),
    /// `first \ second`.
    Difference(usize, usize),
}

impl Shape {
    /// Whether the set is convex and described by closed constraints, so
    /// that its boundary can be written face by face (needed by closed mode).
    pub fn is_basic_convex(&self, sets: &[SetDef]) -> bool {
        match self {
            Shape::Box(_)
            | Shape::Ball { .. }
            | Shape::Ellipsoid { .. }
            | Shape::Halfspace { .. }
            | Shape::Octagon(_) => true,
            Shape::Intersection(xs) => xs.iter().all(|&i| sets[i].shape.is_basic_convex(sets)),
            // Convexity of an inequality's set is not known.
            Shape::Union(_) | Shape::Difference(..) | Shape::Where { .. } => false,
        }
    }
}

/// A named set.
#[derive(Clone, Debug)]
pub struct SetDef {
    /// Its name.
    pub name: String,
    /// Its shape.
    pub shape: Shape,
    /// Where it is defined.
    pub span: Span,
}

/// A polynomial certificate template `B(a, x) = Σ a_i m_i(x)`.
///
/// The basis holds every monomial of total degree at most `degree` over the
/// template's states, in graded lexicographic order: by total degree, then
/// lexicographically by exponent with the first state largest. For states
/// `(x, y)` and degree 2: `1, x, y, x^2, x*y, y^2`.
#[derive(Clone, Debug)]
pub struct Template {
    /// Its name.
    pub name: String,
    /// Indices of the states the template ranges over.
    pub states: Vec<usize>,
    /// Maximum total degree.
    pub degree: u32,
    /// Exponent vectors over `states`, in basis order.
    pub basis: Vec<Vec<u32>>,
}

/// Largest number of monomials a template may have.
pub const MAX_TEMPLATE_TERMS: usize = 2000;

/// A template of some degree would have more than [`MAX_TEMPLATE_TERMS`]
/// monomials.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "template `{template}` over {states} state(s) at degree {degree} would have {terms} monomials, more than {MAX_TEMPLATE_TERMS}"
)]
pub struct TooManyTerms {
    /// The template's name.
    pub template: String,
    /// Its number of states.
    pub states: usize,
    /// The degree asked for.
    pub degree: u32,
    /// The monomials it would have.
    pub terms: usize,
}

impl TooManyTerms {
    /// `Ok` when `template`'s states at `degree` stay within the limit.
    pub fn check(template: &Template, degree: u32) -> Result<(), TooManyTerms> {
        let terms = poly::basis_size(template.states.len(), degree);
        if terms > MAX_TEMPLATE_TERMS {
            return Err(TooManyTerms {
                template: template.name.clone(),
                states: template.states.len(),
                degree,
                terms,
            });
        }
        Ok(())
    }
}

impl Template {
    /// Names of the template's states, in template order.
    pub fn vars<'a>(&self, states: &'a [String]) -> Vec<&'a str> {
        self.states.iter().map(|&i| states[i].as_str()).collect()
    }

    /// The basis monomials, printed (`1`, `x`, `x*y`, `y^2`, ...).
    pub fn basis_names(&self, states: &[String]) -> Vec<String> {
        let vars = self.vars(states);
        self.basis
            .iter()
            .map(|e| poly::monomial(e, &vars).to_string())
            .collect()
    }

    /// The coefficient vector of polynomial `e` in the basis, or a message
    /// saying why it does not fit.
    pub fn coefficients_of(&self, e: &Expr, states: &[String]) -> Result<Vec<Rational>, String> {
        let vars = self.vars(states);
        poly::coefficients_in_basis(e, &self.basis, &vars).map_err(|why| match why {
            poly::BasisError::NotPolynomial => format!(
                "`{e}` is not a polynomial in the template's states ({})",
                vars.join(", ")
            ),
            poly::BasisError::Outside(exps) => format!(
                "monomial `{}` is not in template `{}` (degree {} over {})",
                poly::monomial(&exps, &vars),
                self.name,
                self.degree,
                vars.join(", ")
            ),
        })
    }

    /// The basis under an affine change of the template's states (see
    /// [`poly::affine_change`]).
    pub fn affine_change(
        &self,
        states: &[String],
        map: &[(Rational, Rational)],
    ) -> (Vec<Expr>, Vec<Vec<Rational>>) {
        poly::affine_change(&self.basis, &self.vars(states), map)
    }

    /// The matrix of [`Template::affine_change`] alone
    /// ([`poly::affine_matrix`]: the same rationals, faster).
    pub fn affine_matrix(&self, map: &[(Rational, Rational)]) -> Vec<Vec<Rational>> {
        poly::affine_matrix(&self.basis, map)
    }

    /// Builds a template with the documented basis order.
    pub fn new(name: &str, states: Vec<usize>, degree: u32) -> Template {
        let basis = poly::graded_lex_basis(states.len(), degree);
        Template {
            name: name.to_string(),
            states,
            degree,
            basis,
        }
    }
}

/// Which certificate conditions a problem asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The paper's Theorem 2: B <= 0 on X0, B > 0 on Xu ∩ Xb, and
    /// ∇B·f < 0 on {B = 0} ∩ Xb.
    WorkingRegion,
    /// Additionally B > 0 on the boundary of Xb, so that {B <= 0} ∩ Xb is
    /// invariant and over-approximates the reach set for all time.
    Closed,
}

impl Mode {
    /// The spelling used in specs and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::WorkingRegion => "working-region",
            Mode::Closed => "closed",
        }
    }
}

/// Ranges of a sweep over initial boxes and held inputs (used to generate
/// training data; also bounds symbolic inputs in emitted queries).
#[derive(Clone, Debug, Default)]
pub struct Family {
    /// Range of the initial box's centre, per state.
    pub center: Vec<(usize, Rational, Rational)>,
    /// Range of the initial box's full width, per state.
    pub width: Vec<(usize, Rational, Rational)>,
    /// Range of each held-constant input.
    pub inputs: Vec<(usize, Rational, Rational)>,
}

/// Simulation settings of a problem (`simulation:`), each optional.
#[derive(Clone, Debug, Default)]
pub struct SimulationSpec {
    /// Random start points inside the initial box, besides its vertices.
    pub samples: Option<usize>,
    /// Seed of the random start points.
    pub seed: Option<u64>,
    /// Enclose trajectories in a box instead of an octagon.
    pub box_region: bool,
    /// Escalating bloat values, and whether they are relative.
    pub bloat: Option<BloatSpec>,
}

/// An escalating sequence of bloat values.
#[derive(Clone, Debug)]
pub struct BloatSpec {
    /// Relative (fraction of each row's width) rather than absolute.
    pub relative: bool,
    /// Strictly increasing, non-negative values.
    pub epsilons: Vec<Rational>,
}

/// A concrete certificate to check.
#[derive(Clone, Debug)]
pub struct Certificate {
    /// Its name.
    pub name: String,
    /// Coefficients in the template's basis order.
    pub coefficients: Vec<Rational>,
}

/// A barrier problem.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Its name.
    pub name: String,
    /// Where it is named in the spec.
    pub span: Span,
    /// The controller closing the loop, if the system has inputs.
    pub controller: Option<usize>,
    /// A fixed value for each input held constant (None: symbolic).
    pub input_values: Vec<Option<Rational>>,
    /// For a held input without a value, the range its constant value is
    /// known to lie in (`[lo, hi]` in the problem's `inputs`, or
    /// `--input u=lo:hi`); `None`: the family's range, if any.
    pub input_ranges: Vec<Option<(Rational, Rational)>>,
    /// The domain set.
    pub domain: usize,
    /// The initial set X0.
    pub initial: usize,
    /// The unsafe set Xu, if any.
    pub unsafe_set: Option<usize>,
    /// The working region Xb (the domain when absent).
    pub working_region: Option<usize>,
    /// The template.
    pub template: usize,
    /// Which conditions to state.
    pub mode: Mode,
    /// Simulation horizon, if given.
    pub horizon: Option<Rational>,
    /// Sweep family, if given.
    pub family: Option<Family>,
    /// Certificates to check.
    pub certificates: Vec<Certificate>,
    /// Simulation settings.
    pub simulation: SimulationSpec,
    /// A time axis, when the problem is time-augmented (see
    /// `model::time_augmented`); never set by the reader.
    pub time: Option<TimeAxis>,
    /// Whether the certificate must show X0 ⊆ Xb (spec key
    /// `initial_in_region`); see [`Problem::requires_containment`].
    pub initial_in_region: Containment,
}

/// Whether a problem's certificate must show that X0 lies in Xb.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Containment {
    /// X0 ⊆ Xb is a condition like the others (the default): the
    /// certificate then speaks of every trajectory from X0.
    #[default]
    Required,
    /// FOSSIL's statement: X0 ⊆ Xb is decided and reported but not
    /// required, and the guarantee covers the trajectories that start in
    /// X0 ∩ Xb, while they stay in Xb (a trajectory from a point of X0
    /// outside Xb has left Xb at time 0, so Theorem 2 says nothing of it).
    /// Only working-region mode without a time axis admits it.
    Optional,
}

/// The time state of a time-augmented problem: `t' = 1`, `t in [0, horizon]`.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeAxis {
    /// Index of the time state.
    pub state: usize,
    /// The horizon `T`: every condition ranges over `0 <= t <= T`.
    pub horizon: Rational,
}

/// A problem without the `horizon` that simulation needs.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "problem `{problem}` (spec line {}, column {}) has no `horizon`: simulating, synthesizing and sweeping need one; add `horizon: T` (seconds) to it",
    .at.line,
    .at.column
)]
pub struct NoHorizon {
    /// The problem's name.
    pub problem: String,
    /// Where the problem is named in the spec.
    pub at: Span,
}

impl Problem {
    /// The simulation horizon in seconds, or why the problem has none.
    pub fn horizon_seconds(&self) -> Result<f64, NoHorizon> {
        self.horizon
            .as_ref()
            .map(crate::symbolic::rational::to_f64)
            .ok_or_else(|| NoHorizon {
                problem: self.name.clone(),
                at: self.span,
            })
    }

    /// The set the flow and unsafe conditions range over.
    pub fn region(&self) -> usize {
        self.working_region.unwrap_or(self.domain)
    }

    /// Whether X0 ⊆ Xb is part of what the certificate must prove: always
    /// in closed mode (the invariant `{B <= 0} ∩ Xb` holds X0 only if Xb
    /// does) and for a time-augmented problem (its horizon statement covers
    /// every trajectory from X0), otherwise unless the spec says
    /// `initial_in_region: optional`.
    pub fn requires_containment(&self) -> bool {
        self.mode == Mode::Closed
            || self.time.is_some()
            || self.initial_in_region == Containment::Required
    }
}

impl Spec {
    /// Looks a problem up by name.
    pub fn problem(&self, name: &str) -> Option<&Problem> {
        self.problems.iter().find(|p| p.name == name)
    }

    /// Adds `shape` as a set named `name` (made unique with `_` suffixes)
    /// and returns its index: how instances add their initial boxes,
    /// working regions and obstacles.
    pub fn add_set(&mut self, name: &str, shape: Shape) -> usize {
        let mut unique = name.to_string();
        while self.sets.iter().any(|x| x.name == unique) {
            unique.push('_');
        }
        self.sets.push(SetDef {
            name: unique,
            shape,
            span: Span::default(),
        });
        self.sets.len() - 1
    }

    /// The index of a template over the same states as template `of` with
    /// total degree `degree`: `of` itself at its own degree, else a new
    /// graded template (`<name>_degree_<d>`), added once; or why it would
    /// be too large.
    pub fn template_of_degree(&mut self, of: usize, degree: u32) -> Result<usize, TooManyTerms> {
        let base = &self.templates[of];
        if base.degree == degree {
            return Ok(of);
        }
        TooManyTerms::check(base, degree)?;
        let name = format!("{}_degree_{degree}", base.name);
        if let Some(i) = self.templates.iter().position(|t| t.name == name) {
            return Ok(i);
        }
        let t = Template::new(&name, base.states.clone(), degree);
        self.templates.push(t);
        Ok(self.templates.len() - 1)
    }
}
