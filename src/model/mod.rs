//! The symbolic barrier model of one problem: the closed-loop vector field,
//! the template `B(a, x) = Σ a_i m_i(x)`, its Lie derivative
//! `∇B·f = Σ a_i (∇m_i·f)(x)` (expanded, linear in `a`), and the
//! certificate conditions as formulas.

pub mod conditions;
pub mod formula;
pub mod instance;

use crate::ir::{Guard, InputLaw, Mode, Problem, SetDef, Shape, Spec, Template, TimeAxis};
use crate::symbolic::expr::{self as sx, Expr};
use crate::symbolic::poly;
use crate::symbolic::rational::Rational;

/// An input left symbolic in the closed loop (held constant, no value
/// given), with the range its constant lies in, if one is known.
#[derive(Clone, Debug)]
pub struct SymbolicInput {
    /// The input's name.
    pub name: String,
    /// `[lo, hi]`: the problem's own range for it (`inputs: {u: [lo,
    /// hi]}`, `--input u=lo:hi`), else `family.inputs`', if given.
    pub range: Option<(Rational, Rational)>,
}

/// The symbolic model of one problem.
#[derive(Clone, Debug)]
pub struct BarrierModel {
    /// The problem's name.
    pub problem: String,
    /// State names, in order.
    pub states: Vec<String>,
    /// Closed-loop vector field, one expression per state.
    pub field: Vec<Expr>,
    /// Inputs that stay symbolic in `field`.
    pub symbolic_inputs: Vec<SymbolicInput>,
    /// Names of the template's states.
    pub template_states: Vec<String>,
    /// The basis monomials `m_i`, in template order.
    pub basis: Vec<Expr>,
    /// The Lie derivatives `∇m_i · f` of the basis, expanded.
    pub lie_basis: Vec<Expr>,
    /// The time axis of a time-augmented problem.
    pub time: Option<TimeAxis>,
    /// Where the closed-loop field is defined (see [`closed_loop_guards`]).
    pub guards: Vec<Guard>,
}

/// The closed-loop vector field of a problem: the dynamics with each input
/// replaced by its controller's feedback law, by the problem's value for a
/// held input, or left symbolic.
pub fn closed_loop(spec: &Spec, problem: &Problem) -> (Vec<Expr>, Vec<SymbolicInput>) {
    let (replacement, symbolic) = input_replacements(spec, problem);
    let sub = |name: &str| -> Option<Expr> {
        let i = spec.inputs.iter().position(|x| x == name)?;
        replacement[i].clone()
    };
    (
        spec.dynamics.iter().map(|f| f.substitute(&sub)).collect(),
        symbolic,
    )
}

/// Where the closed-loop field is defined: the dynamics' guards with the
/// inputs replaced as in [`closed_loop`], and the guards of the problem's
/// controller (its laws read states and parameters only).
pub fn closed_loop_guards(spec: &Spec, problem: &Problem) -> Vec<Guard> {
    let (replacement, _) = input_replacements(spec, problem);
    let sub = |name: &str| -> Option<Expr> {
        let i = spec.inputs.iter().position(|x| x == name)?;
        replacement[i].clone()
    };
    let mut out: Vec<Guard> = spec
        .guards
        .iter()
        .map(|g| Guard {
            expr: g.expr.substitute(&sub),
            rel: g.rel,
        })
        .collect();
    if let Some(c) = problem.controller {
        out.extend(spec.controllers[c].guards.iter().cloned());
    }
    out
}

/// What each input becomes in the closed loop (`None`: it stays symbolic),
/// and the symbolic ones with their ranges (the problem's own, else the
/// family's).
fn input_replacements(spec: &Spec, problem: &Problem) -> (Vec<Option<Expr>>, Vec<SymbolicInput>) {
    let mut replacement: Vec<Option<Expr>> = vec![None; spec.inputs.len()];
    let mut symbolic = Vec::new();
    if let Some(c) = problem.controller {
        for (i, law) in spec.controllers[c].laws.iter().enumerate() {
            replacement[i] = match (law, &problem.input_values[i]) {
                (InputLaw::Feedback(e), _) => Some(e.clone()),
                (InputLaw::Constant, Some(v)) => Some(sx::constant(v.clone())),
                (InputLaw::Constant, None) => {
                    let range = problem.input_ranges.get(i).cloned().flatten().or_else(|| {
                        let f = problem.family.as_ref()?;
                        let (_, lo, hi) = f.inputs.iter().find(|r| r.0 == i)?;
                        Some((lo.clone(), hi.clone()))
                    });
                    symbolic.push(SymbolicInput {
                        name: spec.inputs[i].clone(),
                        range,
                    });
                    None
                }
            };
        }
    }
    (replacement, symbolic)
}

/// The time-augmented version of `problem` over `[0, horizon]` (the sound
/// horizon): a state `t` with `t' = 1` is added, the initial set becomes
/// `X0 × {0}`, the template gains `t`, and the conditions are the closed
/// ones with `0 <= t <= horizon` conjoined:
///
/// * `B(x, 0) <= 0` on X0;
/// * `B > 0` on `Xu ∩ Xb` and on the (spatial) boundary of Xb, for every
///   `t in [0, T]`;
/// * `∂B/∂t + ∇B·f < 0` where `B = 0` in `Xb × [0, T]`.
///
/// Then no trajectory from X0 leaves Xb or meets Xu before `T`: along a
/// trajectory `B` cannot cross zero upward while in `Xb × [0, T]`, so it
/// stays `<= 0` there, and reaching `∂Xb` (where `B > 0`) before `T` is
/// impossible. Unlike the working-region mode this does not assume the
/// trajectories stay in Xb: it proves it. Returns an error when the working
/// region is not convex (its boundary is then not stated).
pub fn time_augmented(
    spec: &Spec,
    problem: &Problem,
    horizon: &Rational,
) -> Result<(Spec, Problem), instance::InstanceError> {
    if problem.time.is_some() {
        return Err(instance::InstanceError::AlreadyTimeAugmented {
            problem: problem.name.clone(),
        });
    }
    let mut s = spec.clone();
    let mut name = String::from("t");
    while s.states.contains(&name)
        || s.inputs.contains(&name)
        || s.parameters.iter().any(|p| p.0 == name)
    {
        name.push('_');
    }
    let t = s.states.len();
    s.states.push(name.clone());
    s.dynamics.push(sx::int(1));
    if formula::boundary(&s, problem.region()).is_none() {
        return Err(instance::InstanceError::RegionNotConvex {
            set: s.sets[problem.region()].name.clone(),
        });
    }
    let zero = Rational::from_integer(0.into());
    let initial = match &s.sets[problem.initial].shape {
        Shape::Box(bounds) => {
            let mut b = bounds.clone();
            b.push((t, zero.clone(), zero.clone()));
            Shape::Box(b)
        }
        _ => {
            s.sets.push(SetDef {
                name: format!("{name}_zero"),
                shape: Shape::Box(vec![(t, zero.clone(), zero.clone())]),
                span: Default::default(),
            });
            Shape::Intersection(vec![problem.initial, s.sets.len() - 1])
        }
    };
    s.sets.push(SetDef {
        name: format!("{}_at_{name}0", s.sets[problem.initial].name),
        shape: initial,
        span: Default::default(),
    });
    let tmpl = &spec.templates[problem.template];
    let mut states = tmpl.states.clone();
    states.push(t);
    s.templates.push(Template::new(
        &format!("{}_{name}", tmpl.name),
        states,
        tmpl.degree,
    ));
    let mut p = problem.clone();
    p.initial = s.sets.len() - 1;
    p.template = s.templates.len() - 1;
    p.mode = Mode::Closed;
    p.horizon = Some(horizon.clone());
    p.certificates.clear();
    p.time = Some(TimeAxis {
        state: t,
        horizon: horizon.clone(),
    });
    Ok((s, p))
}

/// The Lie derivative `∇e · f = Σ_j ∂e/∂x_j f_j`, expanded.
pub fn lie_derivative(e: &Expr, states: &[String], field: &[Expr]) -> Expr {
    let terms: Vec<Expr> = states
        .iter()
        .zip(field)
        .map(|(x, fx)| sx::mul([sx::diff(e, x), fx.clone()]))
        .collect();
    sx::expand(&sx::add(terms))
}

/// The model of every problem of the spec, in spec order.
pub fn build_all(spec: &Spec) -> Vec<BarrierModel> {
    spec.problems
        .iter()
        .map(|p| BarrierModel::build(spec, p))
        .collect()
}

impl BarrierModel {
    /// Builds the model of `problem`.
    pub fn build(spec: &Spec, problem: &Problem) -> BarrierModel {
        let (field, symbolic_inputs) = closed_loop(spec, problem);
        let template = &spec.templates[problem.template];
        let vars = template.vars(&spec.states);
        let basis: Vec<Expr> = template
            .basis
            .iter()
            .map(|e| poly::monomial(e, &vars))
            .collect();
        let lie_basis = basis
            .iter()
            .map(|m| lie_derivative(m, &spec.states, &field))
            .collect();
        BarrierModel {
            problem: problem.name.clone(),
            states: spec.states.clone(),
            field,
            symbolic_inputs,
            template_states: vars.iter().map(|s| s.to_string()).collect(),
            basis,
            lie_basis,
            time: problem.time.clone(),
            guards: closed_loop_guards(spec, problem),
        }
    }

    /// Number of template coefficients.
    pub fn coefficient_count(&self) -> usize {
        self.basis.len()
    }

    /// `B(a, x) = Σ a_i m_i(x)` with symbolic coefficients.
    pub fn barrier_template(&self) -> Expr {
        sx::add(
            self.basis
                .iter()
                .enumerate()
                .map(|(i, m)| sx::mul([sx::coef(i), m.clone()]))
                .collect::<Vec<_>>(),
        )
    }

    /// `∇B·f = Σ a_i (∇m_i·f)(x)`, expanded and linear in the coefficients.
    pub fn lie_template(&self) -> Expr {
        sx::expand(&sx::add(
            self.lie_basis
                .iter()
                .enumerate()
                .map(|(i, l)| sx::mul([sx::coef(i), l.clone()]))
                .collect::<Vec<_>>(),
        ))
    }

    /// `B(c, x)` for concrete coefficients `c`.
    pub fn barrier(&self, c: &[Rational]) -> Expr {
        combine(&self.basis, c)
    }

    /// `∇B·f` for concrete coefficients `c`.
    pub fn lie(&self, c: &[Rational]) -> Expr {
        combine(&self.lie_basis, c)
    }

    /// `∇B·f` for a concrete barrier `b` (what [`BarrierModel::barrier`]
    /// returns) as `Σ_j (∂B/∂x_j) f_j`, each partial derivative expanded
    /// and the products not: the same function
    /// as [`BarrierModel::lie`], with fewer operations where the field has
    /// functions or quotients (expanding distributes them over every
    /// monomial). By subdistributivity of interval arithmetic each product
    /// `g·f` is enclosed no wider than its expansion `Σ_k (c_k m_k)·f`;
    /// only like terms cancelling across the states' products can make
    /// the expanded form the tighter.
    pub fn lie_factored(&self, b: &Expr) -> Expr {
        sx::add(
            self.states
                .iter()
                .zip(&self.field)
                .map(|(x, fx)| sx::mul([sx::expand(&sx::diff(b, x)), fx.clone()]))
                .collect::<Vec<_>>(),
        )
    }

    /// Whether every condition is polynomial (no functions in the field).
    pub fn is_polynomial(&self) -> bool {
        self.field.iter().all(Expr::is_polynomial)
    }
}

/// `Σ c_i m_i` over `basis`, expanded: the polynomial of coefficients `c`
/// in a template's monomials (what [`BarrierModel::barrier`] returns).
/// Every element of `basis` must be expanded (a model's monomials and Lie
/// derivatives are): each one's terms are scaled and collected, which is
/// what expanding the sum would do, without expanding every term again
/// (online loops combine a certificate at every step).
pub fn combine(basis: &[Expr], c: &[Rational]) -> Expr {
    sx::add(
        basis
            .iter()
            .zip(c)
            .flat_map(|(m, q)| {
                let terms: &[Expr] = match m {
                    Expr::Add(xs) => xs,
                    other => std::slice::from_ref(other),
                };
                terms
                    .iter()
                    .map(move |t| sx::mul([sx::constant(q.clone()), t.clone()]))
            })
            .collect::<Vec<_>>(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::rational::ratio;

    /// `Σ c_i m_i`, expanded as a whole: what [`combine`] must equal.
    fn expanded_sum(basis: &[Expr], c: &[Rational]) -> Expr {
        sx::expand(&sx::add(
            basis
                .iter()
                .zip(c)
                .map(|(m, q)| sx::mul([sx::constant(q.clone()), m.clone()]))
                .collect::<Vec<_>>(),
        ))
    }

    /// Calls `check` with the model of every problem of each spec `file`
    /// and fixed coefficients for its template.
    fn for_each_model(files: &[&str], mut check: impl FnMut(&str, &BarrierModel, &[Rational])) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for file in files {
            let (spec, _) = crate::load_spec(&root.join(file)).unwrap();
            for problem in &spec.problems {
                let model = BarrierModel::build(&spec, problem);
                let c: Vec<Rational> = (0..model.coefficient_count())
                    .map(|i| ratio(i as i64 * 7 % 11 - 5, 1 << (i % 5)))
                    .collect();
                check(file, &model, &c);
            }
        }
    }

    #[test]
    fn combining_a_models_expanded_basis_is_expanding_the_sum() {
        let files = [
            "spec/car.yaml",
            "spec/benchmarks/barr_3.yaml",
            "spec/benchmarks/laub_loomis.yaml",
        ];
        for_each_model(&files, |_, model, c| {
            assert_eq!(model.barrier(c), expanded_sum(&model.basis, c));
            assert_eq!(model.lie(c), expanded_sum(&model.lie_basis, c));
        });
    }

    /// The factored Lie derivative is the expanded one: the same polynomial
    /// once expanded where the field is polynomial, and the same values
    /// where it has functions and quotients (FOSSIL's `barr_4`, the car).
    #[test]
    fn the_factored_lie_derivative_is_the_expanded_one() {
        let files = [
            "spec/car.yaml",
            "spec/benchmarks/barr_4.yaml",
            "spec/benchmarks/barr_3.yaml",
            "spec/benchmarks/lotka_volterra.yaml",
        ];
        for_each_model(&files, |file, model, c| {
            let (factored, expanded) = (model.lie_factored(&model.barrier(c)), model.lie(c));
            if model.is_polynomial() {
                assert_eq!(sx::expand(&factored), expanded, "{file}");
                return;
            }
            // Held inputs are variables of both; any values do.
            let names: Vec<String> = model
                .states
                .iter()
                .cloned()
                .chain(model.symbolic_inputs.iter().map(|s| s.name.clone()))
                .collect();
            for k in 0..50 {
                let x: Vec<f64> = (0..names.len())
                    .map(|i| ((k * 37 + i * 11) % 41) as f64 / 20.0 - 1.0)
                    .collect();
                let at = |n: &str| x[names.iter().position(|m| m == n).unwrap()];
                let (f, e) = (factored.eval_f64(&at, &[]), expanded.eval_f64(&at, &[]));
                assert!(
                    (f - e).abs() <= 1e-9 * (1.0 + e.abs()),
                    "{file}/{}: {f} against {e} at {x:?}",
                    model.problem
                );
            }
        });
    }
}
