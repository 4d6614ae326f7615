//! Numeric evaluation of lists of expressions: the trait that callers use,
//! and the tree-walking interpreter that is the reference every faster back
//! end (the Cranelift JIT) is tested against.

use crate::symbolic::expr::{Expr, Func};
use crate::symbolic::rational::{as_small_integer, to_f64};

/// What to compile: `outputs[k]` as a function of the variables named in
/// `x` (read from the first argument) and `p` (the second argument).
#[derive(Clone, Debug)]
pub struct FunctionSpec {
    /// The expressions, one per output.
    pub outputs: Vec<Expr>,
    /// Variables read from `x`, in order (the states).
    pub x: Vec<String>,
    /// Variables read from `p`, in order (held inputs, parameters).
    pub p: Vec<String>,
}

/// Why a function could not be compiled.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompileError(pub String);

impl std::fmt::Display for CompileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CompileError {}

/// A compiled vector-valued function `out = F(x, p)`. Implementations are
/// interchangeable: callers never depend on which one they hold. They are
/// pure (no state between calls), so one may be shared between threads
/// (the planner ranks its candidates in parallel).
pub trait VectorFunction: Send + Sync {
    /// Number of `x` inputs.
    fn x_len(&self) -> usize;
    /// Number of `p` inputs.
    fn p_len(&self) -> usize;
    /// Number of outputs.
    fn out_len(&self) -> usize;
    /// Evaluates at `(x, p)` into `out`. Panics if a slice has the wrong length.
    fn eval(&self, x: &[f64], p: &[f64], out: &mut [f64]);
    /// Evaluates at `n` points sharing `p`. The arrays are
    /// structure-of-arrays: input `i` of point `j` is `xs[i * n + j]` and
    /// output `k` of point `j` is `out[k * n + j]`. The result equals `n`
    /// calls of [`VectorFunction::eval`] bit for bit; implementations only
    /// make it faster (the JIT uses SIMD lanes). Panics if a slice has the
    /// wrong length.
    fn eval_batch(&self, n: usize, xs: &[f64], p: &[f64], out: &mut [f64]) {
        assert!(
            xs.len() == n * self.x_len()
                && p.len() == self.p_len()
                && out.len() == n * self.out_len()
        );
        for j in 0..n {
            eval_point_of_batch(self, n, j, xs, p, out);
        }
    }
}

/// Point `j` of a structure-of-arrays batch of `n` points, through
/// [`VectorFunction::eval`].
pub fn eval_point_of_batch<F: VectorFunction + ?Sized>(
    f: &F,
    n: usize,
    j: usize,
    xs: &[f64],
    p: &[f64],
    out: &mut [f64],
) {
    let x: Vec<f64> = (0..f.x_len()).map(|i| xs[i * n + j]).collect();
    let mut o = vec![0.0; f.out_len()];
    f.eval(&x, p, &mut o);
    for (k, v) in o.into_iter().enumerate() {
        out[k * n + j] = v;
    }
}

/// A resolved expression node: variables are slot indices.
#[derive(Clone, Debug)]
enum Node {
    Const(f64),
    X(usize),
    P(usize),
    Add(Vec<Node>),
    Mul(Vec<Node>),
    PowI(Box<Node>, i32),
    Pow(Box<Node>, Box<Node>),
    Call(Func, Vec<Node>),
}

/// The reference evaluator: walks the expression tree.
#[derive(Clone, Debug)]
pub struct Interpreter {
    nodes: Vec<Node>,
    x_len: usize,
    p_len: usize,
}

fn resolve(e: &Expr, spec: &FunctionSpec) -> Result<Node, CompileError> {
    Ok(match e {
        Expr::Const(q) => Node::Const(to_f64(q)),
        Expr::Var(v) => {
            if let Some(i) = spec.x.iter().position(|n| n == &**v) {
                Node::X(i)
            } else if let Some(i) = spec.p.iter().position(|n| n == &**v) {
                Node::P(i)
            } else {
                return Err(CompileError(format!(
                    "variable `{v}` is neither an x nor a p input"
                )));
            }
        }
        Expr::Coef(i) => {
            return Err(CompileError(format!(
                "coefficient a{i} must be substituted before evaluation"
            )));
        }
        Expr::Add(xs) => Node::Add(
            xs.iter()
                .map(|x| resolve(x, spec))
                .collect::<Result<_, _>>()?,
        ),
        Expr::Mul(xs) => Node::Mul(
            xs.iter()
                .map(|x| resolve(x, spec))
                .collect::<Result<_, _>>()?,
        ),
        Expr::Pow(p) => match p.1.as_const().and_then(as_small_integer) {
            Some(n) if n.unsigned_abs() <= i32::MAX as u64 => {
                Node::PowI(Box::new(resolve(&p.0, spec)?), n as i32)
            }
            _ => Node::Pow(
                Box::new(resolve(&p.0, spec)?),
                Box::new(resolve(&p.1, spec)?),
            ),
        },
        Expr::Call(f, args) => Node::Call(
            *f,
            args.iter()
                .map(|x| resolve(x, spec))
                .collect::<Result<_, _>>()?,
        ),
    })
}

fn eval_node(n: &Node, x: &[f64], p: &[f64]) -> f64 {
    match n {
        Node::Const(c) => *c,
        Node::X(i) => x[*i],
        Node::P(i) => p[*i],
        Node::Add(xs) => xs.iter().map(|t| eval_node(t, x, p)).sum(),
        Node::Mul(xs) => xs.iter().map(|t| eval_node(t, x, p)).product(),
        Node::PowI(b, k) => powi(eval_node(b, x, p), *k),
        Node::Pow(b, e) => eval_node(b, x, p).powf(eval_node(e, x, p)),
        Node::Call(f, args) => {
            let a = eval_node(&args[0], x, p);
            match f {
                Func::Atan2 => a.atan2(eval_node(&args[1], x, p)),
                _ => f.eval_f64(&[a]),
            }
        }
    }
}

/// `b^k` by square-and-multiply, the same sequence of roundings as the JIT.
pub fn powi(b: f64, k: i32) -> f64 {
    let mut result = 1.0;
    let mut square = b;
    let mut n = k.unsigned_abs();
    let mut first = true;
    while n > 0 {
        if n & 1 == 1 {
            result = if first { square } else { result * square };
            first = false;
        }
        n >>= 1;
        if n > 0 {
            square *= square;
        }
    }
    if k < 0 { 1.0 / result } else { result }
}

impl Interpreter {
    /// Resolves the expressions' variables against `spec.x` and `spec.p`.
    pub fn new(spec: &FunctionSpec) -> Result<Interpreter, CompileError> {
        let nodes = spec
            .outputs
            .iter()
            .map(|e| resolve(e, spec))
            .collect::<Result<_, _>>()?;
        Ok(Interpreter {
            nodes,
            x_len: spec.x.len(),
            p_len: spec.p.len(),
        })
    }
}

impl VectorFunction for Interpreter {
    fn x_len(&self) -> usize {
        self.x_len
    }
    fn p_len(&self) -> usize {
        self.p_len
    }
    fn out_len(&self) -> usize {
        self.nodes.len()
    }
    fn eval(&self, x: &[f64], p: &[f64], out: &mut [f64]) {
        assert!(x.len() == self.x_len && p.len() == self.p_len && out.len() == self.nodes.len());
        for (o, n) in out.iter_mut().zip(&self.nodes) {
            *o = eval_node(n, x, p);
        }
    }
}
