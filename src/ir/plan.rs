//! The `plans:` section: online safe-planning scenarios (the paper's
//! figure 2). A plan names the trained family problem, a base controller, a
//! list of safe controllers, the start state, sensing error, horizons,
//! obstacles, target, declared symmetries and a random scenario suite.

use super::Span;
use crate::symbolic::rational::Rational;

/// A fallback controller tried when the base controller's step cannot be
/// certified.
#[derive(Clone, Debug)]
pub struct SafeController {
    /// The controller (feedback laws for every input).
    pub controller: usize,
    /// Parameters rebound to a coordinate of the unsafe point (the point
    /// where certification failed, or the nearest obstacle's centre):
    /// `(parameter name, state index)`.
    pub reference: Vec<(String, usize)>,
}

/// A sign flip of some states and inputs under which the dynamics are
/// declared symmetric: `f(Sx, Ru) = S f(x, u)`.
#[derive(Clone, Debug, Default)]
pub struct Reflection {
    /// States negated.
    pub states: Vec<usize>,
    /// Inputs negated.
    pub inputs: Vec<usize>,
}

/// Declared symmetries of the dynamics. They only shape the MetaNN's query
/// (the paper's properties 1 and 2): every certificate is mapped back and
/// verified in the original coordinates, so a wrong declaration costs
/// predictions, never soundness.
#[derive(Clone, Debug, Default)]
pub struct Symmetries {
    /// States in which the dynamics are translation invariant.
    pub shift: Vec<usize>,
    /// An optional reflection.
    pub reflect: Option<Reflection>,
    /// States in which the dynamics are periodic, with their periods.
    pub period: Vec<(usize, Rational)>,
}

/// The random obstacle-layout suite of a plan.
#[derive(Clone, Debug)]
pub struct ScenarioSpec {
    /// Number of layouts.
    pub count: usize,
    /// Seed of the layouts.
    pub seed: u64,
    /// Obstacles per layout.
    pub obstacles: usize,
    /// Side length range of each (square-footprint) box obstacle.
    pub size: (Rational, Rational),
    /// Where obstacle centres are drawn: bounds on some states.
    pub region: Vec<(usize, Rational, Rational)>,
    /// Least distance from an obstacle to the start and to the target's
    /// centre (so that a layout is not trivially blocked).
    pub clearance: Rational,
    /// Walls per layout (besides the box obstacles), one after the other
    /// across the region's first state, each spanning the problem's domain
    /// in the second state but for one gap.
    pub walls: usize,
    /// The range of each wall's gap width.
    pub gap: (Rational, Rational),
    /// Each wall's thickness.
    pub thickness: Rational,
}

/// A global reference for a plan's proposals: a shortest grid route in
/// the plane of two states, around the obstacles inflated by a clearance,
/// from the start to the target's centre, computed once per layout.
#[derive(Clone, Debug)]
pub struct RouteSpec {
    /// The two states of the plane (e.g. `x`, `y`).
    pub states: (usize, usize),
    /// How far the route keeps from every obstacle.
    pub clearance: Rational,
    /// The grid's cell side.
    pub cell: Rational,
    /// The waypoint a step aims for: this far along the route beyond the
    /// route point nearest to the state.
    pub ahead: Rational,
    /// Parameters of the base controller rebound to the waypoint's
    /// coordinates, so that the base controller tracks the route:
    /// `(parameter name, state index)`.
    pub reference: Vec<(String, usize)>,
}

/// Weights of the cost that ranks a step's candidate inputs (lower first).
#[derive(Clone, Debug)]
pub struct CostWeights {
    /// Distance from the step's end to the waypoint (or the target).
    pub progress: Rational,
    /// The inverse of the step's least distance to an obstacle.
    pub clearance: Rational,
    /// The change of the inputs from the last applied ones, each scaled by
    /// its range.
    pub smoothness: Rational,
}

/// Obstacle-aware proposals: besides the base controller's inputs, a fan
/// of constant inputs is tried at every step, ranked by a cost; the
/// certificate layer still decides what is applied.
#[derive(Clone, Debug)]
pub struct Proposals {
    /// Values tried per input (input index, values): their product is the
    /// fan.
    pub fan: Vec<(usize, Vec<Rational>)>,
    /// The global reference, if any.
    pub route: Option<RouteSpec>,
    /// The ranking cost.
    pub cost: CostWeights,
    /// Apply a step only when a candidate of the next step, from the end
    /// of this one, is certified too.
    pub lookahead: bool,
    /// At most this many candidates of the next step are certified per
    /// lookahead (in rank order). A step itself tries every candidate's
    /// prediction, then repairs the best.
    pub attempts: usize,
}

/// One online planning scenario.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Its name.
    pub name: String,
    /// The family problem the certificates are for (held inputs).
    pub problem: usize,
    /// The base controller.
    pub base: usize,
    /// Safe controllers, tried in order.
    pub safe: Vec<SafeController>,
    /// Start state, one value per state.
    pub start: Vec<Rational>,
    /// Sensing error: half-width of each step's initial box, per state.
    pub sensing: Vec<Rational>,
    /// Total horizon T.
    pub horizon: Rational,
    /// Planning step T_r.
    pub step: Rational,
    /// Obstacles (the unsafe set), if any.
    pub obstacles: Option<usize>,
    /// The target region, if any.
    pub target: Option<usize>,
    /// Declared symmetries.
    pub symmetries: Symmetries,
    /// The random scenario suite, if declared.
    pub scenarios: Option<ScenarioSpec>,
    /// Obstacle-aware proposals, if declared (else the base controller,
    /// then the safe controllers, as in the paper).
    pub proposals: Option<Proposals>,
    /// Where it is declared.
    pub span: Span,
}
