//! Polynomial conditions decided in process by Z3 (QF_NRA, complete for
//! polynomial real arithmetic given time). Terms are built directly, with
//! exact rational constants; models are read back as exact rationals and
//! re-checked in exact arithmetic before a counterexample is reported.

use crate::model::formula::{Formula, Rel};
use crate::symbolic::expr::Expr;
use crate::symbolic::rational::{Rational, as_small_integer};
use std::collections::HashMap;
use std::time::Duration;
use z3::ast::{Bool, Real};
use z3::{SatResult, Solver};

/// Z3's answer.
#[derive(Clone, Debug, PartialEq)]
pub enum SmtOutcome {
    /// No solution.
    Unsat,
    /// A solution, with its exact values where Z3 gave rationals.
    Sat(Vec<(String, Option<Rational>, f64)>),
    /// Timeout or incompleteness, with Z3's reason.
    Unknown(String),
}

struct Terms {
    vars: HashMap<String, Real>,
}

impl Terms {
    fn real(&self, e: &Expr) -> Option<Real> {
        Some(match e {
            Expr::Const(q) => {
                Real::from_rational_str(&q.numer().to_string(), &q.denom().to_string())?
            }
            Expr::Var(v) => self.vars.get(&**v)?.clone(),
            Expr::Coef(_) | Expr::Call(..) => return None,
            Expr::Add(xs) => Real::add(
                &xs.iter()
                    .map(|x| self.real(x))
                    .collect::<Option<Vec<_>>>()?,
            ),
            Expr::Mul(xs) => Real::mul(
                &xs.iter()
                    .map(|x| self.real(x))
                    .collect::<Option<Vec<_>>>()?,
            ),
            Expr::Pow(p) => {
                let n = p.1.as_const().and_then(as_small_integer)?;
                let b = self.real(&p.0)?;
                let product = if n.unsigned_abs() == 1 {
                    b
                } else {
                    Real::mul(&vec![b; n.unsigned_abs() as usize])
                };
                if n < 0 {
                    Real::from_rational_str("1", "1")?.div(&product)
                } else {
                    product
                }
            }
        })
    }

    fn formula(&self, f: &Formula) -> Option<Bool> {
        Some(match f {
            Formula::Atom(l, rel, r) => {
                let (l, r) = (self.real(l)?, self.real(r)?);
                match rel {
                    Rel::Le => l.le(&r),
                    Rel::Lt => l.lt(&r),
                    Rel::Ge => l.ge(&r),
                    Rel::Gt => l.gt(&r),
                    Rel::Eq => l.eq(&r),
                    Rel::Ne => l.eq(&r).not(),
                }
            }
            Formula::And(xs) => Bool::and(
                &xs.iter()
                    .map(|x| self.formula(x))
                    .collect::<Option<Vec<_>>>()?,
            ),
            Formula::Or(xs) => Bool::or(
                &xs.iter()
                    .map(|x| self.formula(x))
                    .collect::<Option<Vec<_>>>()?,
            ),
            Formula::Not(x) => self.formula(x)?.not(),
        })
    }
}

/// Parses Z3's printing of a rational numeral: `2.0`, `(- 2.0)`, `(/ 1.0 3.0)`.
fn parse_numeral(s: &str) -> Option<Rational> {
    let s = s.trim();
    if let Some(inner) = s.strip_prefix("(- ").and_then(|t| t.strip_suffix(')')) {
        return parse_numeral(inner).map(|q| -q);
    }
    if let Some(inner) = s.strip_prefix("(/ ").and_then(|t| t.strip_suffix(')')) {
        let (a, b) = split_top(inner)?;
        let (a, b) = (parse_numeral(a)?, parse_numeral(b)?);
        return (b != Rational::from_integer(0.into())).then(|| a / b);
    }
    // Z3 prints plain decimals (`43234556422756761.0`), of any size: the
    // spec grammar's magnitude limit is not the solver's.
    crate::symbolic::rational::parse_plain_decimal(s)
}

/// Splits `a b` at the top-level space (arguments may be parenthesised).
fn split_top(s: &str) -> Option<(&str, &str)> {
    let mut depth = 0i32;
    for (i, c) in s.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            ' ' if depth == 0 => return Some((&s[..i], &s[i + 1..])),
            _ => {}
        }
    }
    None
}

/// How long past a query's deadline its caller waits for Z3 to honour the
/// watchdog's interrupt before abandoning the query.
const ABANDON_GRACE: Duration = Duration::from_millis(50);

/// A query for a Z3 worker thread, with where to send its outcome.
struct Job {
    formula: Formula,
    vars: Vec<String>,
    timeout: Duration,
    reply: std::sync::mpsc::Sender<Option<SmtOutcome>>,
}

/// Idle Z3 worker threads (each keeps its Z3 context between queries).
fn idle_workers() -> &'static std::sync::Mutex<Vec<std::sync::mpsc::Sender<Job>>> {
    static IDLE: std::sync::OnceLock<std::sync::Mutex<Vec<std::sync::mpsc::Sender<Job>>>> =
        std::sync::OnceLock::new();
    IDLE.get_or_init(Default::default)
}

/// A worker thread that runs queries until its channel closes.
fn spawn_worker() -> Option<std::sync::mpsc::Sender<Job>> {
    let (tx, rx) = std::sync::mpsc::channel::<Job>();
    std::thread::Builder::new()
        .name("z3-query".into())
        .stack_size(256 << 20)
        .spawn(move || {
            for job in rx {
                let _ = job
                    .reply
                    .send(check_here(&job.formula, &job.vars, job.timeout));
            }
        })
        .ok()?;
    Some(tx)
}

/// Decides `formula` (polynomial) over the real variables `vars`.
/// Returns `None` if the formula is not polynomial.
///
/// The query runs on a worker thread, and the caller waits at most the
/// timeout and a short grace: Z3 4.8 has been seen (in a fuzz run) to
/// ignore the watchdog's interrupt inside a call for more than half an
/// hour, so a call that does not return in time is abandoned and reported
/// `unknown`; its worker is not reused, and ends when Z3 returns.
pub fn check(formula: &Formula, vars: &[String], timeout: Duration) -> Option<SmtOutcome> {
    let idle = idle_workers()
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .pop();
    let Some(worker) = idle.or_else(spawn_worker) else {
        return check_here(formula, vars, timeout);
    };
    let (reply, answer) = std::sync::mpsc::channel();
    let job = Job {
        formula: formula.clone(),
        vars: vars.to_vec(),
        timeout,
        reply,
    };
    if worker.send(job).is_err() {
        return check_here(formula, vars, timeout);
    }
    match answer.recv_timeout(timeout + ABANDON_GRACE) {
        Ok(outcome) => {
            idle_workers()
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(worker);
            outcome
        }
        Err(_) => Some(SmtOutcome::Unknown(
            "timeout (Z3 did not stop at its interrupt; the query was abandoned)".into(),
        )),
    }
}

/// [`check`] on the calling thread.
fn check_here(formula: &Formula, vars: &[String], timeout: Duration) -> Option<SmtOutcome> {
    let terms = Terms {
        vars: vars
            .iter()
            .map(|v| (v.clone(), Real::new_const(v.as_str())))
            .collect(),
    };
    let f = terms.formula(formula)?;
    let solver = Solver::new_for_logic("QF_NRA").unwrap_or_default();
    solver.assert(&f);
    // No `timeout` parameter: Z3 4.8's timer (`scoped_timer`) deadlocks when
    // several threads run solvers at once (seen in fuzz runs: two workers
    // blocked on its mutexes, at 0% CPU, for good). The watchdog interrupts
    // the call at the deadline instead.
    let _watch = super::watchdog::watch(
        solver.get_context().get_z3_context(),
        std::time::Instant::now() + timeout,
    );
    Some(match solver.check() {
        SatResult::Unsat => SmtOutcome::Unsat,
        SatResult::Unknown => SmtOutcome::Unknown(match solver.get_reason_unknown().as_deref() {
            // The watchdog's interrupt at the deadline.
            Some("interrupted" | "canceled") => "timeout".into(),
            Some(r) => r.to_string(),
            None => "unknown".into(),
        }),
        SatResult::Sat => {
            let Some(model) = solver.get_model() else {
                return Some(SmtOutcome::Unknown("no model".into()));
            };
            let values = vars
                .iter()
                .map(|v| {
                    let value = model.eval(&terms.vars[v], true);
                    let exact = value.as_ref().and_then(|r| parse_numeral(&r.to_string()));
                    let approx = value.map(|r| r.approx_f64()).unwrap_or(f64::NAN);
                    (v.clone(), exact, approx)
                })
                .collect();
            SmtOutcome::Sat(values)
        }
    })
}

/// Whether `formula` holds exactly at the rational point (polynomials only).
pub fn holds_exactly(formula: &Formula, point: &HashMap<String, Rational>) -> Option<bool> {
    let get = |n: &str| point.get(n).cloned();
    Some(match formula {
        Formula::Atom(l, rel, r) => {
            let (l, r) = (l.eval_rational(&get)?, r.eval_rational(&get)?);
            match rel {
                Rel::Le => l <= r,
                Rel::Lt => l < r,
                Rel::Ge => l >= r,
                Rel::Gt => l > r,
                Rel::Eq => l == r,
                Rel::Ne => l != r,
            }
        }
        Formula::And(xs) => {
            for x in xs {
                if !holds_exactly(x, point)? {
                    return Some(false);
                }
            }
            true
        }
        Formula::Or(xs) => {
            for x in xs {
                if holds_exactly(x, point)? {
                    return Some(true);
                }
            }
            false
        }
        Formula::Not(x) => !holds_exactly(x, point)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numerals_parse_exactly() {
        use crate::symbolic::rational::ratio as q;
        assert_eq!(parse_numeral("2.0"), Some(q(2, 1)));
        assert_eq!(parse_numeral("(- 2.5)"), Some(q(-5, 2)));
        assert_eq!(parse_numeral("(/ 1.0 3.0)"), Some(q(1, 3)));
        assert_eq!(parse_numeral("(- (/ 7.0 4.0))"), Some(q(-7, 4)));
        assert_eq!(parse_numeral("(root-obj (+ (^ x 2) (- 2)) 1)"), None);
    }
}
