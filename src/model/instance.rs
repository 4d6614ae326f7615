//! An instance of a problem: its exact initial box, the values of the held
//! inputs it leaves open (what `--initial` and `--input` name on the
//! command line, or a sweep point), and the working region and mode its
//! certificate is checked on.

use super::{BarrierModel, closed_loop};
use crate::ir::{Mode, Problem, Shape, Spec};
use crate::symbolic::rational::Rational;
use std::sync::OnceLock;

/// A problem instance: a copy of the spec with the instance's sets added,
/// and the problem pointing at them. [`Instance::of`] copies the spec once;
/// every `with_*` step changes it in place, so an instance with many sets
/// (region rows, obstacles) costs one copy.
///
/// [`Instance::model`] builds the symbolic model once, on first use; it
/// depends on the dynamics, controllers, template and held inputs only,
/// so [`Instance::with_inputs`] drops it and the set-changing steps keep it.
#[derive(Clone, Debug)]
pub struct Instance {
    spec: Spec,
    problem: Problem,
    model: OnceLock<BarrierModel>,
}

impl Instance {
    /// The problem as the spec states it.
    pub fn of(spec: &Spec, problem: &Problem) -> Instance {
        Instance {
            spec: spec.clone(),
            problem: problem.clone(),
            model: OnceLock::new(),
        }
    }

    /// The spec, with the instance's sets appended.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// The problem, with the instance's initial set, inputs, region and mode.
    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The instance's symbolic model, built on first use.
    pub fn model(&self) -> &BarrierModel {
        self.model
            .get_or_init(|| BarrierModel::build(&self.spec, &self.problem))
    }

    /// Replaces the initial set by the box `initial` (one interval per state).
    pub fn with_initial(mut self, initial: &[(Rational, Rational)]) -> Instance {
        let bounds = initial
            .iter()
            .enumerate()
            .map(|(i, (lo, hi))| (i, lo.clone(), hi.clone()))
            .collect();
        self.problem.initial = self.spec.add_set("instance_initial", Shape::Box(bounds));
        self
    }

    /// Holds the named inputs at these values (names the system does not
    /// have are ignored).
    pub fn with_inputs(mut self, inputs: &[(String, Rational)]) -> Instance {
        for (name, v) in inputs {
            if let Some(i) = self.spec.inputs.iter().position(|n| n == name) {
                self.problem.input_values[i] = Some(v.clone());
                self.model = OnceLock::new();
            }
        }
        self
    }

    /// Holds the named inputs at constants known only to lie in these
    /// ranges, `(name, lo, hi)` (names the system does not have are
    /// ignored): they stay symbolic, and conditions are proved for every
    /// value in the range.
    pub fn with_input_ranges(mut self, ranges: &[(String, Rational, Rational)]) -> Instance {
        for (name, lo, hi) in ranges {
            if let Some(i) = self.spec.inputs.iter().position(|n| n == name) {
                self.problem.input_values[i] = None;
                self.problem.input_ranges[i] = Some((lo.clone(), hi.clone()));
                self.model = OnceLock::new();
            }
        }
        self
    }

    /// Replaces the working region by the set `shape`.
    pub fn with_region(mut self, shape: Shape) -> Instance {
        self.problem.working_region = Some(self.spec.add_set("working_region", shape));
        self
    }

    /// Replaces the template by one of total degree `degree` over the same
    /// states (see [`Spec::template_of_degree`]), or says why it would be
    /// too large.
    pub fn with_degree(mut self, degree: u32) -> Result<Instance, crate::ir::TooManyTerms> {
        let t = self
            .spec
            .template_of_degree(self.problem.template, degree)?;
        if t != self.problem.template {
            self.problem.template = t;
            self.model = OnceLock::new();
        }
        Ok(self)
    }

    /// Checks the conditions of `mode`.
    pub fn with_mode(mut self, mode: Mode) -> Instance {
        self.problem.mode = mode;
        self
    }

    /// Adds a set to the instance's spec (see [`Spec::add_set`]).
    pub fn add_set(&mut self, name: &str, shape: Shape) -> usize {
        self.spec.add_set(name, shape)
    }

    /// The spec and problem, for the engines that take them apart.
    pub fn into_parts(self) -> (Spec, Problem) {
        (self.spec, self.problem)
    }
}

/// Why an instance cannot be formed from a problem and the values given.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InstanceError {
    /// The initial set is not a box (simulation starts from a box).
    #[error(
        "the initial set `{set}` (spec line {}, column {}) must be a box to be simulated: simulation starts from a box's vertices and samples, so give it as `box:` (or a box around it); verifying a given certificate works on any set",
        .at.line,
        .at.column
    )]
    InitialNotBox {
        /// The set's name.
        set: String,
        /// Where it is defined.
        at: crate::ir::Span,
    },
    /// The initial set leaves a state unbounded (as far as its shape
    /// says: a `where` set that is not an ellipsoid bounds nothing, nor do
    /// halfspaces that leave the polytope open).
    #[error(
        "the initial set `{set}` (spec line {}, column {}) does not bound state `{state}`: simulation and the enclosure start from a box around X0, and its sides (halfspaces, linear or ellipsoid `where` sets, boxes) leave that state open; intersect it with a box that holds it, e.g. `intersection: [{{where: \"...\"}}, {{box: {{{state}: [lo, hi]}}}}]`",
        .at.line,
        .at.column
    )]
    InitialUnbounded {
        /// The set's name.
        set: String,
        /// The unbounded state.
        state: String,
        /// Where the set is defined.
        at: crate::ir::Span,
    },
    /// An `--initial` override with `lo > hi`.
    #[error("--initial: empty interval for `{state}`")]
    EmptyInterval {
        /// The state overridden.
        state: String,
    },
    /// Held inputs left without values or ranges.
    #[error(
        "problem `{problem}` holds input(s) {} constant without a value or a range: give a value (--input {}=1) or the range the constant lies in (--input {}=-1:1, `inputs: {{{}: [-1, 1]}}` in the problem, or `family.inputs`); with a range, every condition is proved for every value in it",
        .missing.join(", "),
        .missing[0],
        .missing[0],
        .missing[0]
    )]
    InputsWithoutValues {
        /// The problem's name.
        problem: String,
        /// The inputs without values (at least one).
        missing: Vec<String>,
    },
    /// Time augmentation of a problem that already has a time state.
    #[error("problem `{problem}` is already time-augmented")]
    AlreadyTimeAugmented {
        /// The problem's name.
        problem: String,
    },
    /// The sound horizon needs the working region's boundary.
    #[error("the sound horizon needs a convex working region, but `{set}` is not")]
    RegionNotConvex {
        /// The region's name.
        set: String,
    },
    /// The problem has no horizon.
    #[error(transparent)]
    NoHorizon(#[from] crate::ir::NoHorizon),
}

/// Exact bounds per state, in state order.
pub type ExactBox = Vec<(Rational, Rational)>;

/// The problem's initial box, exactly as the spec states it. The initial
/// set must be a box that bounds every state.
pub fn initial_box(spec: &Spec, problem: &Problem) -> Result<ExactBox, InstanceError> {
    let set = &spec.sets[problem.initial];
    let Shape::Box(bounds) = &set.shape else {
        return Err(InstanceError::InitialNotBox {
            set: set.name.clone(),
            at: set.span,
        });
    };
    let mut out = vec![None; spec.states.len()];
    for (i, lo, hi) in bounds {
        out[*i] = Some((lo.clone(), hi.clone()));
    }
    every_state_bounded(spec, problem.initial, out)
}

/// The box `sides` of the initial set `set`, or the first state it leaves
/// unbounded.
fn every_state_bounded(
    spec: &Spec,
    set: usize,
    sides: Vec<Option<(Rational, Rational)>>,
) -> Result<ExactBox, InstanceError> {
    sides
        .into_iter()
        .enumerate()
        .map(|(i, b)| {
            b.ok_or_else(|| InstanceError::InitialUnbounded {
                set: spec.sets[set].name.clone(),
                state: spec.states[i].clone(),
                at: spec.sets[set].span,
            })
        })
        .collect()
}

/// The problem's initial set's bounding box, exactly: the set itself when
/// it is a box, else the box its shape bounds (a ball's, an ellipsoid's, a
/// polytope's with bounded coordinates). Unbounded sets are an error.
pub fn initial_hull(spec: &Spec, problem: &Problem) -> Result<ExactBox, InstanceError> {
    let set = &spec.sets[problem.initial];
    if let Shape::Box(_) = &set.shape {
        return initial_box(spec, problem);
    }
    every_state_bounded(
        spec,
        problem.initial,
        super::formula::bounding_box(spec, problem.initial),
    )
}

/// Whether the problem's initial set is a box.
pub fn initial_is_box(spec: &Spec, problem: &Problem) -> bool {
    matches!(spec.sets[problem.initial].shape, Shape::Box(_))
}

/// The problem's initial box (a set that is not a box: its bounding box)
/// with the bounds of some states replaced:
/// `(state index, lo, hi)`, each with `lo <= hi`.
pub fn initial_with(
    spec: &Spec,
    problem: &Problem,
    overrides: &[(usize, Rational, Rational)],
) -> Result<ExactBox, InstanceError> {
    let mut exact = initial_hull(spec, problem)?;
    for (i, lo, hi) in overrides {
        if lo > hi {
            return Err(InstanceError::EmptyInterval {
                state: spec.states[*i].clone(),
            });
        }
        exact[*i] = (lo.clone(), hi.clone());
    }
    Ok(exact)
}

/// Names of the held inputs that the problem leaves without a value (they
/// stay symbolic in its model), in input order.
pub fn open_inputs(spec: &Spec, problem: &Problem) -> Vec<String> {
    closed_loop(spec, problem)
        .1
        .into_iter()
        .map(|s| s.name)
        .collect()
}

/// Held inputs given on the command line: values, and ranges for
/// constants known only to lie in them.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct HeldInputs {
    /// `(name, value)`.
    pub values: Vec<(String, Rational)>,
    /// `(name, lo, hi)`.
    pub ranges: Vec<(String, Rational, Rational)>,
}

/// Checks that `given` assigns every open held input (see [`open_inputs`])
/// a value or a range, or that the problem gives it a range, and returns
/// it.
pub fn require_inputs(
    spec: &Spec,
    problem: &Problem,
    given: HeldInputs,
) -> Result<HeldInputs, InstanceError> {
    let missing: Vec<String> = closed_loop(spec, problem)
        .1
        .into_iter()
        .filter(|s| s.range.is_none())
        .map(|s| s.name)
        .filter(|n| {
            !given.values.iter().any(|(m, _)| m == n) && !given.ranges.iter().any(|r| &r.0 == n)
        })
        .collect();
    if !missing.is_empty() {
        return Err(InstanceError::InputsWithoutValues {
            problem: problem.name.clone(),
            missing,
        });
    }
    Ok(given)
}
