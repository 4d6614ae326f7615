//! Validated enclosures of every trajectory from a box: an interval Taylor
//! method of order 2 with a priori enclosures (the classical first stage
//! of validated ODE solvers), outward-rounded throughout.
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
//!   for them the end box is the first-order `X + h f(F)`.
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
use crate::symbolic::expr::{self as sx, Expr, Func};

/// A closed-loop field compiled for enclosures.
pub struct Flow {
    n: usize,
    /// `f` (n outputs).
    field: Tape,
    /// `Df` row-major (n² outputs) and `Df·f` (n outputs), when `f` is
    /// twice differentiable.
    second: Option<(Tape, Tape)>,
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
}

impl Default for EnclosureOptions {
    fn default() -> Self {
        EnclosureOptions {
            steps: 64,
            halvings: 4,
            max_width: 1e6,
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

fn smooth(field: &[Expr]) -> bool {
    let mut ok = true;
    for e in field {
        e.walk(&mut |n| {
            if let Expr::Call(Func::Abs | Func::Atan2, _) = n {
                ok = false;
            }
        });
    }
    ok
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
        let second = if smooth(field) {
            let jac: Vec<Expr> = field
                .iter()
                .flat_map(|fi| states.iter().map(move |x| sx::expand(&sx::diff(fi, x))))
                .collect();
            let accel: Vec<Expr> = field
                .iter()
                .map(|fi| lie_derivative(fi, states, field))
                .collect();
            Some((Tape::new(&jac, &vars)?, Tape::new(&accel, &vars)?))
        } else {
            None
        };
        Ok(Flow {
            n,
            field: tape,
            second,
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
                .map(|i| {
                    // A candidate only: the strict inclusion below is what counts.
                    let pad = 0.1 * i.width() + 1e-12 * (1.0 + i.lo.abs().max(i.hi.abs()));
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
            let grown: Vec<Interval> = f.iter().zip(&e).map(|(a, b)| a.hull(b)).collect();
            e = widen(&grown);
        }
        None
    }

    /// The end box of a step of length `h` from `x` with tube box `tube`.
    fn end(
        &self,
        x: &[Interval],
        p: &[Interval],
        h: f64,
        tube: &[Interval],
        scratch: &mut Vec<Interval>,
    ) -> Vec<Interval> {
        let n = self.n;
        let hh = Interval::point(h);
        let Some((jac, accel)) = &self.second else {
            let ft = Flow::eval(&self.field, tube, p, scratch);
            return x.iter().zip(&ft).map(|(xi, fi)| *xi + hh * *fi).collect();
        };
        let fx = Flow::eval(&self.field, x, p, scratch);
        let c: Vec<Interval> = x.iter().map(|v| Interval::point(v.mid())).collect();
        let fc = Flow::eval(&self.field, &c, p, scratch);
        let j = Flow::eval(jac, x, p, scratch);
        let g = Flow::eval(accel, tube, p, scratch);
        let half_h2 = hh * hh * Interval::point(0.5);
        (0..n)
            .map(|i| {
                let natural = x[i] + hh * fx[i];
                let mut centred = c[i] + hh * fc[i];
                for k in 0..n {
                    let d = if i == k {
                        Interval::point(1.0)
                    } else {
                        Interval::point(0.0)
                    };
                    centred = centred + (d + hh * j[i * n + k]) * (x[k] - c[k]);
                }
                let first = natural.intersect(&centred).unwrap_or(natural);
                let v = first + half_h2 * g[i];
                v.intersect(&tube[i]).unwrap_or(v)
            })
            .collect()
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
        let fine = options.steps.max(1) as f64 * 2f64.powi(options.halvings as i32);
        // The quantum, rounded up: `fine * quantum >= horizon` exactly.
        let quantum = (horizon / fine).next_up();
        let total = options.steps.max(1) as u64 * (1u64 << options.halvings);
        let mut done = 0u64;
        let mut x = initial.to_vec();
        let mut steps = Vec::new();
        let mut scratch = Vec::new();
        while done < total {
            let mut level = options.halvings;
            let (tube, rates, end, h, size) = loop {
                // A power of two, so that `h` is exact and the lengths sum
                // to `total` quanta.
                let left = total - done;
                let size = (1u64 << level).min(1u64 << (63 - left.leading_zeros()));
                let h = quantum * size as f64;
                if let Some((tube, rates)) = self.tube(&x, p, h, &mut scratch) {
                    let end = self.end(&x, p, h, &tube, &mut scratch);
                    break (tube, rates, end, h, size);
                }
                if level == 0 {
                    return Err(EnclosureError::NoApriori {
                        step: h,
                        from: quantum * done as f64,
                    });
                }
                level -= 1;
            };
            if end
                .iter()
                .chain(&tube)
                .any(|v| v.width().is_nan() || v.width() > options.max_width)
            {
                return Err(EnclosureError::Diverges {
                    at: quantum * (done + size) as f64,
                });
            }
            steps.push(TubeStep {
                from: quantum * done as f64,
                to: quantum * (done + size) as f64,
                length: h,
                start: x.clone(),
                rates,
                tube,
                end: end.clone(),
            });
            x = end;
            done += size;
        }
        Ok(Enclosure {
            steps,
            covered: quantum * total as f64,
        })
    }
}
