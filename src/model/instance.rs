//! An instance of a problem: its exact initial box, the values of the held
//! inputs it leaves open (what `--initial` and `--input` name on the
//! command line, or a sweep point), and the working region and mode its
//! certificate is checked on.

use super::closed_loop;
use crate::ir::{Mode, Problem, Shape, Spec};
use crate::symbolic::rational::Rational;

/// A problem instance: a copy of the spec with the instance's sets added,
/// and the problem pointing at them. [`Instance::of`] copies the spec once;
/// every `with_*` step changes it in place, so an instance with many sets
/// (region rows, obstacles) costs one copy.
#[derive(Clone, Debug)]
pub struct Instance {
    /// The spec, with the instance's sets appended.
    pub spec: Spec,
    /// The problem, with the instance's initial set, inputs, region and mode.
    pub problem: Problem,
}

impl Instance {
    /// The problem as the spec states it.
    pub fn of(spec: &Spec, problem: &Problem) -> Instance {
        Instance {
            spec: spec.clone(),
            problem: problem.clone(),
        }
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
            }
        }
        self
    }

    /// Replaces the working region by the set `shape`.
    pub fn with_region(mut self, shape: Shape) -> Instance {
        self.problem.working_region = Some(self.spec.add_set("working_region", shape));
        self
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

/// Exact bounds per state, in state order.
pub type ExactBox = Vec<(Rational, Rational)>;

/// The problem's initial box, exactly as the spec states it. The initial
/// set must be a box that bounds every state.
pub fn initial_box(spec: &Spec, problem: &Problem) -> Result<ExactBox, String> {
    let set = &spec.sets[problem.initial];
    let Shape::Box(bounds) = &set.shape else {
        return Err(format!(
            "the initial set `{}` must be a box to be simulated",
            set.name
        ));
    };
    let mut out = vec![None; spec.states.len()];
    for (i, lo, hi) in bounds {
        out[*i] = Some((lo.clone(), hi.clone()));
    }
    out.into_iter()
        .enumerate()
        .map(|(i, b)| {
            b.ok_or_else(|| {
                format!(
                    "the initial box `{}` does not bound state `{}`",
                    set.name, spec.states[i]
                )
            })
        })
        .collect()
}

/// The problem's initial box with the bounds of some states replaced:
/// `(state index, lo, hi)`, each with `lo <= hi`.
pub fn initial_with(
    spec: &Spec,
    problem: &Problem,
    overrides: &[(usize, Rational, Rational)],
) -> Result<ExactBox, String> {
    let mut exact = initial_box(spec, problem)?;
    for (i, lo, hi) in overrides {
        if lo > hi {
            return Err(format!(
                "--initial: empty interval for `{}`",
                spec.states[*i]
            ));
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

/// Checks that `given` assigns every open held input (see [`open_inputs`])
/// and returns it.
pub fn require_inputs(
    spec: &Spec,
    problem: &Problem,
    given: Vec<(String, Rational)>,
) -> Result<Vec<(String, Rational)>, String> {
    let open = open_inputs(spec, problem);
    let missing: Vec<&str> = open
        .iter()
        .filter(|n| !given.iter().any(|(m, _)| m == *n))
        .map(String::as_str)
        .collect();
    if let Some(first) = missing.first() {
        return Err(format!(
            "problem `{}` holds input(s) {} without values: give them with --input (e.g. --input {first}=1)",
            problem.name,
            missing.join(", "),
        ));
    }
    Ok(given)
}
