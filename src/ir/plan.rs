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
    /// Where it is declared.
    pub span: Span,
}
