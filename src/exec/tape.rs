//! Expressions compiled to a straight-line tape for repeated interval
//! evaluation over many boxes (common subexpressions evaluated once).

use crate::exec::function::CompileError;
use crate::exec::interval::Interval;
use crate::symbolic::expr::{Expr, Func};
use crate::symbolic::rational::as_small_integer;
use std::collections::HashMap;
use std::ops::{Add, Mul};

#[derive(Clone, Debug)]
enum Op {
    Const(Interval),
    Var(usize),
    Add(usize, usize),
    Mul(usize, usize),
    PowI(usize, i32),
    Pow(usize, usize),
    Call(Func, usize),
    Atan2(usize, usize),
}

/// A compiled list of expressions over variables `0..vars`.
#[derive(Clone, Debug)]
pub struct Tape {
    ops: Vec<Op>,
    outputs: Vec<usize>,
}

impl Tape {
    /// Compiles `exprs` over the variables named in `vars` (unknown names
    /// and coefficients are rejected).
    pub fn new(exprs: &[Expr], vars: &[String]) -> Result<Tape, CompileError> {
        let mut b = Builder {
            ops: Vec::new(),
            memo: HashMap::new(),
            vars,
        };
        let outputs = exprs
            .iter()
            .map(|e| b.node(e))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Tape {
            ops: b.ops,
            outputs,
        })
    }

    /// Number of outputs.
    pub fn len(&self) -> usize {
        self.outputs.len()
    }

    /// Whether there are no outputs.
    pub fn is_empty(&self) -> bool {
        self.outputs.is_empty()
    }

    /// Evaluates every output over the box `x` (one interval per variable),
    /// using `scratch` as working memory; returns the output enclosures.
    pub fn eval(&self, x: &[Interval], scratch: &mut Vec<Interval>, out: &mut Vec<Interval>) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU has FMA, checked just above.
                return unsafe { self.eval_fma(x, scratch, out) };
            }
        }
        self.eval_ops(x, scratch, out)
    }

    /// [`Tape::eval`] compiled for CPUs with FMA: the outward rounding of
    /// every product takes one (its residual's sign), which is then an
    /// instruction inlined into the loop rather than a call.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    fn eval_fma(&self, x: &[Interval], scratch: &mut Vec<Interval>, out: &mut Vec<Interval>) {
        self.eval_ops(x, scratch, out)
    }

    /// The evaluation loop, inlined into each of [`Tape::eval`]'s versions.
    #[inline(always)]
    fn eval_ops(&self, x: &[Interval], scratch: &mut Vec<Interval>, out: &mut Vec<Interval>) {
        scratch.clear();
        for op in &self.ops {
            let v = match *op {
                Op::Const(c) => c,
                Op::Var(i) => x[i],
                Op::Add(a, b) => scratch[a].add(scratch[b]),
                Op::Mul(a, b) => scratch[a].mul(scratch[b]),
                Op::PowI(a, n) => scratch[a].powi(n),
                Op::Pow(a, b) => scratch[b].mul(scratch[a].log()).exp(),
                Op::Call(f, a) => {
                    let u = scratch[a];
                    match f {
                        Func::Sin => u.sin(),
                        Func::Cos => u.cos(),
                        Func::Tan => u.tan(),
                        Func::Exp => u.exp(),
                        Func::Log => u.log(),
                        Func::Sqrt => u.sqrt(),
                        Func::Atan => u.atan(),
                        Func::Abs => u.abs(),
                        Func::Tanh => u.tanh(),
                        Func::Atan2 => unreachable!("atan2 has its own op"),
                    }
                }
                Op::Atan2(a, b) => scratch[a].atan2(scratch[b]),
            };
            scratch.push(v);
        }
        out.clear();
        out.extend(self.outputs.iter().map(|&k| scratch[k]));
    }
}

struct Builder<'a> {
    ops: Vec<Op>,
    memo: HashMap<Expr, usize>,
    vars: &'a [String],
}

impl Builder<'_> {
    fn push(&mut self, op: Op) -> usize {
        self.ops.push(op);
        self.ops.len() - 1
    }

    fn node(&mut self, e: &Expr) -> Result<usize, CompileError> {
        if let Some(&k) = self.memo.get(e) {
            return Ok(k);
        }
        let k = match e {
            Expr::Const(q) => self.push(Op::Const(Interval::from_rational(q))),
            Expr::Var(v) => {
                let i = self
                    .vars
                    .iter()
                    .position(|n| n == &**v)
                    .ok_or_else(|| CompileError(format!("unknown variable `{v}`")))?;
                self.push(Op::Var(i))
            }
            Expr::Coef(i) => {
                return Err(CompileError(format!(
                    "coefficient a{i} must be substituted"
                )));
            }
            Expr::Add(xs) | Expr::Mul(xs) => {
                let mut acc = self.node(&xs[0])?;
                for t in &xs[1..] {
                    let b = self.node(t)?;
                    acc = self.push(if matches!(e, Expr::Add(_)) {
                        Op::Add(acc, b)
                    } else {
                        Op::Mul(acc, b)
                    });
                }
                acc
            }
            Expr::Pow(p) => {
                let base = self.node(&p.0)?;
                match p.1.as_const().and_then(as_small_integer) {
                    Some(n) if n.unsigned_abs() <= i32::MAX as u64 => {
                        self.push(Op::PowI(base, n as i32))
                    }
                    _ => {
                        let ex = self.node(&p.1)?;
                        self.push(Op::Pow(base, ex))
                    }
                }
            }
            Expr::Call(Func::Atan2, args) => {
                let (y, x) = (self.node(&args[0])?, self.node(&args[1])?);
                self.push(Op::Atan2(y, x))
            }
            Expr::Call(f, args) => {
                let a = self.node(&args[0])?;
                self.push(Op::Call(*f, a))
            }
        };
        self.memo.insert(e.clone(), k);
        Ok(k)
    }
}
