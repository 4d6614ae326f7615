//! The expression tree and its canonical constructors.
//!
//! Every [`Expr`] is kept in canonical form by construction: the smart
//! constructors [`add`], [`mul`], [`pow`] and [`call`] flatten nested sums and
//! products, fold rational constants exactly, collect like terms (`2*x + 3*x`
//! becomes `5*x`) and like factors (`x*x^2` becomes `x^3`), and sort operands
//! by the derived total order. Two expressions that are equal as canonical
//! trees are therefore syntactically identical, and rebuilding a canonical tree
//! through the constructors returns it unchanged (simplification is
//! idempotent; a property test checks it).
//!
//! Simplification never changes the value of an expression where the
//! expression is defined; the only identities used beyond field arithmetic are
//! `x^a * x^b = x^(a+b)` and `(x*y)^n = x^n * y^n` for integer `n`, and exact
//! evaluations of functions at special points (`sin(0) = 0`, `exp(0) = 1`, ...).

use super::rational::{Rational, as_small_integer, exact_sqrt, is_integer, sign};
use num_bigint::BigInt;
use num_traits::{One, Signed, Zero};
use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

/// A built-in function of the expression language.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Func {
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// Tangent.
    Tan,
    /// Natural exponential.
    Exp,
    /// Natural logarithm.
    Log,
    /// Principal square root.
    Sqrt,
    /// Arc tangent.
    Atan,
    /// Two-argument arc tangent `atan2(y, x)`, the angle of the point `(x, y)`.
    Atan2,
    /// Absolute value.
    Abs,
    /// Hyperbolic tangent.
    Tanh,
}

impl Func {
    /// Every function, in the order the documentation lists them.
    pub const ALL: [Func; 10] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Exp,
        Func::Log,
        Func::Sqrt,
        Func::Atan,
        Func::Atan2,
        Func::Abs,
        Func::Tanh,
    ];

    /// The name used in the spec grammar.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Log => "log",
            Func::Sqrt => "sqrt",
            Func::Atan => "atan",
            Func::Atan2 => "atan2",
            Func::Abs => "abs",
            Func::Tanh => "tanh",
        }
    }

    /// Looks a function up by its grammar name.
    pub fn from_name(name: &str) -> Option<Func> {
        Func::ALL.into_iter().find(|f| f.name() == name)
    }

    /// Number of arguments.
    pub fn arity(self) -> usize {
        if self == Func::Atan2 { 2 } else { 1 }
    }

    /// `f64` evaluation through the platform libm (not for proofs).
    pub fn eval_f64(self, args: &[f64]) -> f64 {
        let a = args[0];
        match self {
            Func::Sin => a.sin(),
            Func::Cos => a.cos(),
            Func::Tan => a.tan(),
            Func::Exp => a.exp(),
            Func::Log => a.ln(),
            Func::Sqrt => a.sqrt(),
            Func::Atan => a.atan(),
            Func::Atan2 => a.atan2(args[1]),
            Func::Abs => a.abs(),
            Func::Tanh => a.tanh(),
        }
    }
}

/// A symbolic expression over named variables and template coefficients.
///
/// Construct expressions only through the functions of this module
/// ([`constant`], [`var`], [`add`], [`mul`], [`pow`], [`call`], ...) so that
/// they stay canonical.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Expr {
    /// An exact rational constant.
    Const(Rational),
    /// The `i`-th coefficient `a_i` of a certificate template. (Ordered
    /// before variables so that products print as `a3*x*y`.)
    Coef(usize),
    /// A named variable: a state, or an input left symbolic.
    Var(Arc<str>),
    /// A sum of at least two terms; a constant term, if any, comes first.
    Add(Arc<[Expr]>),
    /// A product of at least two factors; a constant factor, if any, comes first.
    Mul(Arc<[Expr]>),
    /// `base ^ exponent`.
    Pow(Arc<(Expr, Expr)>),
    /// A function applied to its arguments.
    Call(Func, Arc<[Expr]>),
}

/// Hashing as the derived implementation would, except for constants:
/// `num_rational`'s `Hash` walks a continued-fraction expansion (so that
/// unreduced ratios hash alike), which profiling showed dominating tape
/// construction. Our rationals are always reduced with a positive
/// denominator, so hashing numerator and denominator directly is
/// consistent with `Eq`.
impl std::hash::Hash for Expr {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        std::mem::discriminant(self).hash(state);
        match self {
            Expr::Const(q) => {
                // Digit by digit, without the vector `to_u64_digits`
                // allocates (tapes and the prover's atom cache hash every
                // constant of a certificate).
                (q.numer().sign() as u8).hash(state);
                for part in [q.numer().iter_u64_digits(), q.denom().iter_u64_digits()] {
                    state.write_usize(part.len());
                    part.for_each(|d| state.write_u64(d));
                }
            }
            Expr::Coef(i) => i.hash(state),
            Expr::Var(v) => v.hash(state),
            Expr::Add(xs) | Expr::Mul(xs) => xs.hash(state),
            Expr::Pow(p) => {
                p.0.hash(state);
                p.1.hash(state);
            }
            Expr::Call(f, xs) => {
                f.hash(state);
                xs.hash(state);
            }
        }
    }
}

/// The constant `q`.
pub fn constant(q: Rational) -> Expr {
    Expr::Const(q)
}

/// The integer constant `n`.
pub fn int(n: i64) -> Expr {
    Expr::Const(Rational::from_integer(BigInt::from(n)))
}

/// The variable named `name`.
pub fn var(name: &str) -> Expr {
    Expr::Var(Arc::from(name))
}

/// The template coefficient `a_i`.
pub fn coef(i: usize) -> Expr {
    Expr::Coef(i)
}

impl Expr {
    /// The constant value, if this is a constant.
    pub fn as_const(&self) -> Option<&Rational> {
        match self {
            Expr::Const(q) => Some(q),
            _ => None,
        }
    }

    /// Whether this is the constant zero.
    pub fn is_zero(&self) -> bool {
        matches!(self, Expr::Const(q) if q.is_zero())
    }

    /// Whether this is the constant one.
    pub fn is_one(&self) -> bool {
        matches!(self, Expr::Const(q) if q.is_one())
    }

    /// Whether the variable `name` occurs in the expression.
    pub fn depends_on(&self, name: &str) -> bool {
        match self {
            Expr::Const(_) | Expr::Coef(_) => false,
            Expr::Var(v) => &**v == name,
            Expr::Add(xs) | Expr::Mul(xs) | Expr::Call(_, xs) => {
                xs.iter().any(|x| x.depends_on(name))
            }
            Expr::Pow(p) => p.0.depends_on(name) || p.1.depends_on(name),
        }
    }

    /// Whether any template coefficient occurs in the expression.
    pub fn has_coefficients(&self) -> bool {
        match self {
            Expr::Const(_) | Expr::Var(_) => false,
            Expr::Coef(_) => true,
            Expr::Add(xs) | Expr::Mul(xs) | Expr::Call(_, xs) => {
                xs.iter().any(Expr::has_coefficients)
            }
            Expr::Pow(p) => p.0.has_coefficients() || p.1.has_coefficients(),
        }
    }

    /// Whether the expression is a polynomial: no function calls and only
    /// non-negative integer powers.
    pub fn is_polynomial(&self) -> bool {
        match self {
            Expr::Const(_) | Expr::Var(_) | Expr::Coef(_) => true,
            Expr::Add(xs) | Expr::Mul(xs) => xs.iter().all(Expr::is_polynomial),
            Expr::Pow(p) => {
                p.0.is_polynomial()
                    && matches!(p.1.as_const(), Some(q) if is_integer(q) && sign(q) >= 0)
            }
            Expr::Call(..) => false,
        }
    }

    /// Calls `visit` on this node and every sub-expression, parents first.
    pub fn walk(&self, visit: &mut impl FnMut(&Expr)) {
        visit(self);
        match self {
            Expr::Const(_) | Expr::Var(_) | Expr::Coef(_) => {}
            Expr::Add(xs) | Expr::Mul(xs) | Expr::Call(_, xs) => {
                xs.iter().for_each(|x| x.walk(visit))
            }
            Expr::Pow(p) => {
                p.0.walk(visit);
                p.1.walk(visit);
            }
        }
    }

    /// Evaluates in `f64` (for sampling and tests; never used for proofs).
    pub fn eval_f64(&self, vars: &dyn Fn(&str) -> f64, coefs: &[f64]) -> f64 {
        match self {
            Expr::Const(q) => super::rational::to_f64(q),
            Expr::Var(v) => vars(v),
            Expr::Coef(i) => coefs.get(*i).copied().unwrap_or(f64::NAN),
            Expr::Add(xs) => xs.iter().map(|x| x.eval_f64(vars, coefs)).sum(),
            Expr::Mul(xs) => xs.iter().map(|x| x.eval_f64(vars, coefs)).product(),
            Expr::Pow(p) => {
                let b = p.0.eval_f64(vars, coefs);
                match p.1.as_const().and_then(as_small_integer) {
                    Some(n) if n.unsigned_abs() <= i32::MAX as u64 => b.powi(n as i32),
                    _ => b.powf(p.1.eval_f64(vars, coefs)),
                }
            }
            Expr::Call(f, args) => {
                let vals: Vec<f64> = args.iter().map(|a| a.eval_f64(vars, coefs)).collect();
                f.eval_f64(&vals)
            }
        }
    }

    /// Exact evaluation of a polynomial expression at rational values
    /// (`None` if a variable is unbound or the expression has functions or
    /// non-integer powers, or divides by zero).
    pub fn eval_rational(&self, vars: &dyn Fn(&str) -> Option<Rational>) -> Option<Rational> {
        Some(match self {
            Expr::Const(q) => q.clone(),
            Expr::Var(v) => vars(v)?,
            Expr::Coef(_) | Expr::Call(..) => return None,
            Expr::Add(xs) => {
                let mut acc = Rational::zero();
                for x in xs.iter() {
                    acc += x.eval_rational(vars)?;
                }
                acc
            }
            Expr::Mul(xs) => {
                let mut acc = Rational::one();
                for x in xs.iter() {
                    acc *= x.eval_rational(vars)?;
                }
                acc
            }
            Expr::Pow(p) => {
                let n = p.1.as_const().and_then(as_small_integer)?;
                let b = p.0.eval_rational(vars)?;
                if b.is_zero() && n < 0 {
                    return None;
                }
                let r = num_traits::pow(b, n.unsigned_abs() as usize);
                if n < 0 { r.recip() } else { r }
            }
        })
    }

    /// Rebuilds the tree bottom-up through the canonical constructors.
    /// On a canonical tree this is the identity.
    pub fn simplify(&self) -> Expr {
        self.map_children(&mut |c| c.simplify())
    }

    /// Applies `f` to each direct child and rebuilds this node canonically.
    pub fn map_children(&self, f: &mut impl FnMut(&Expr) -> Expr) -> Expr {
        match self {
            Expr::Const(_) | Expr::Var(_) | Expr::Coef(_) => self.clone(),
            Expr::Add(xs) => add(xs.iter().map(&mut *f).collect::<Vec<_>>()),
            Expr::Mul(xs) => mul(xs.iter().map(&mut *f).collect::<Vec<_>>()),
            Expr::Pow(p) => pow(f(&p.0), f(&p.1)),
            Expr::Call(func, xs) => call(*func, xs.iter().map(&mut *f).collect()),
        }
    }

    /// Replaces every variable for which `sub` returns `Some` and rebuilds
    /// canonically.
    pub fn substitute(&self, sub: &dyn Fn(&str) -> Option<Expr>) -> Expr {
        match self {
            Expr::Var(v) => sub(v).unwrap_or_else(|| self.clone()),
            _ => self.map_children(&mut |c| c.substitute(sub)),
        }
    }

    /// Replaces every template coefficient `a_i` by `values[i]`.
    pub fn substitute_coefficients(&self, values: &[Rational]) -> Expr {
        match self {
            Expr::Coef(i) => constant(values[*i].clone()),
            _ => self.map_children(&mut |c| c.substitute_coefficients(values)),
        }
    }
}

/// Splits a term into its rational coefficient and the rest (`None` when the
/// term is a constant). Inverse of [`scale`] on canonical terms.
fn split_coefficient(term: &Expr) -> (Rational, Option<Expr>) {
    match term {
        Expr::Const(q) => (q.clone(), None),
        Expr::Mul(xs) => match xs.first() {
            Some(Expr::Const(q)) => {
                let rest: Vec<Expr> = xs[1..].to_vec();
                let rest = if rest.len() == 1 {
                    rest.into_iter().next().unwrap()
                } else {
                    Expr::Mul(rest.into())
                };
                (q.clone(), Some(rest))
            }
            _ => (Rational::one(), Some(term.clone())),
        },
        _ => (Rational::one(), Some(term.clone())),
    }
}

/// `c * rest` for a canonical, constant-free `rest`.
fn scale(c: Rational, rest: Expr) -> Expr {
    if c.is_zero() {
        return Expr::Const(c);
    }
    if c.is_one() {
        return rest;
    }
    match rest {
        Expr::Mul(xs) => {
            let mut v = Vec::with_capacity(xs.len() + 1);
            v.push(Expr::Const(c));
            v.extend(xs.iter().cloned());
            Expr::Mul(v.into())
        }
        other => Expr::Mul(vec![Expr::Const(c), other].into()),
    }
}

/// The canonical sum of `terms`.
pub fn add(terms: impl IntoIterator<Item = Expr>) -> Expr {
    let mut constant_sum = Rational::zero();
    let mut collected: BTreeMap<Expr, Rational> = BTreeMap::new();
    let push = |t: &Expr, collected: &mut BTreeMap<Expr, Rational>, constant_sum: &mut Rational| {
        let (c, rest) = split_coefficient(t);
        match rest {
            None => *constant_sum += c,
            Some(r) => *collected.entry(r).or_insert_with(Rational::zero) += c,
        }
    };
    for t in terms {
        match &t {
            Expr::Add(xs) => xs
                .iter()
                .for_each(|x| push(x, &mut collected, &mut constant_sum)),
            _ => push(&t, &mut collected, &mut constant_sum),
        }
    }
    let mut out = Vec::with_capacity(collected.len() + 1);
    if !constant_sum.is_zero() {
        out.push(Expr::Const(constant_sum));
    }
    out.extend(
        collected
            .into_iter()
            .filter(|(_, c)| !c.is_zero())
            .map(|(r, c)| scale(c, r)),
    );
    match out.len() {
        0 => Expr::Const(Rational::zero()),
        1 => out.pop().unwrap(),
        _ => Expr::Add(out.into()),
    }
}

/// The canonical product of `factors`.
pub fn mul(factors: impl IntoIterator<Item = Expr>) -> Expr {
    let mut coefficient = Rational::one();
    // base -> list of exponents to add.
    let mut powers: BTreeMap<Expr, Vec<Expr>> = BTreeMap::new();
    let push =
        |f: &Expr, coefficient: &mut Rational, powers: &mut BTreeMap<Expr, Vec<Expr>>| match f {
            Expr::Const(q) => *coefficient *= q,
            Expr::Pow(p) => powers.entry(p.0.clone()).or_default().push(p.1.clone()),
            other => powers.entry(other.clone()).or_default().push(int(1)),
        };
    for f in factors {
        match &f {
            Expr::Mul(xs) => xs
                .iter()
                .for_each(|x| push(x, &mut coefficient, &mut powers)),
            _ => push(&f, &mut coefficient, &mut powers),
        }
    }
    if coefficient.is_zero() {
        return Expr::Const(coefficient);
    }
    let mut out = Vec::with_capacity(powers.len());
    let mut needs_renormalising = false;
    for (base, exps) in powers {
        let e = if exps.len() == 1 {
            exps.into_iter().next().unwrap()
        } else {
            add(exps)
        };
        let p = pow(base, e);
        match p {
            Expr::Const(q) => coefficient *= q,
            Expr::Mul(_) => {
                needs_renormalising = true;
                out.push(p)
            }
            _ => out.push(p),
        }
    }
    if needs_renormalising {
        out.push(Expr::Const(coefficient));
        return mul(out);
    }
    if coefficient.is_zero() {
        return Expr::Const(coefficient);
    }
    out.sort();
    if out.is_empty() {
        return Expr::Const(coefficient);
    }
    if out.len() == 1 && coefficient.is_one() {
        return out.pop().unwrap();
    }
    if coefficient.is_one() {
        Expr::Mul(out.into())
    } else {
        let mut v = Vec::with_capacity(out.len() + 1);
        v.push(Expr::Const(coefficient));
        v.extend(out);
        Expr::Mul(v.into())
    }
}

/// Largest integer exponent folded into a constant or distributed over a product.
const MAX_FOLDED_EXPONENT: i64 = 1024;

/// The canonical power `base ^ exponent`.
pub fn pow(base: Expr, exponent: Expr) -> Expr {
    if exponent.is_zero() {
        return int(1);
    }
    if exponent.is_one() {
        return base;
    }
    if base.is_one() {
        return int(1);
    }
    let n = exponent
        .as_const()
        .and_then(as_small_integer)
        .filter(|n| n.abs() <= MAX_FOLDED_EXPONENT);
    match (&base, n) {
        (Expr::Const(q), Some(n)) => {
            if q.is_zero() {
                if n > 0 {
                    return Expr::Const(Rational::zero());
                }
                // 0^negative is left unevaluated; the front end reports it as a
                // division by zero before it can reach the model.
                return Expr::Pow(Arc::new((base, exponent)));
            }
            let mag = q.abs();
            // Guard against enormous numbers: keep symbolic beyond ~4096 bits.
            let bits = mag.numer().bits().max(mag.denom().bits()) as i64;
            if bits.saturating_mul(n.abs()) > 4096 {
                return Expr::Pow(Arc::new((base, exponent)));
            }
            let mut r = num_traits::pow(q.clone(), n.unsigned_abs() as usize);
            if n < 0 {
                r = r.recip();
            }
            Expr::Const(r)
        }
        (Expr::Const(q), None) => {
            // Exact square roots of perfect squares: 4^(1/2) = 2.
            if let Some(e) = exponent.as_const()
                && e == &Rational::new(BigInt::from(1), BigInt::from(2))
                && let Some(r) = exact_sqrt(q)
            {
                return Expr::Const(r);
            }
            Expr::Pow(Arc::new((base, exponent)))
        }
        (Expr::Pow(inner), Some(n)) => {
            // (x^a)^n = x^(a*n) for rational a and integer n, wherever the
            // left side is defined. (Not for fractional outer exponents:
            // (x^2)^(1/2) is |x|.)
            if let Some(a) = inner.1.as_const() {
                return pow(
                    inner.0.clone(),
                    Expr::Const(a * Rational::from_integer(BigInt::from(n))),
                );
            }
            Expr::Pow(Arc::new((base, exponent)))
        }
        (Expr::Mul(xs), Some(_)) => mul(xs
            .iter()
            .map(|x| pow(x.clone(), exponent.clone()))
            .collect::<Vec<_>>()),
        _ => Expr::Pow(Arc::new((base, exponent))),
    }
}

/// The canonical application of `f` to `args`, folding exact special values.
pub fn call(f: Func, args: Vec<Expr>) -> Expr {
    if let Some(folded) = fold_call(f, &args) {
        return folded;
    }
    Expr::Call(f, args.into())
}

fn fold_call(f: Func, args: &[Expr]) -> Option<Expr> {
    let a = args.first()?.as_const()?;
    let zero = a.is_zero();
    match f {
        Func::Sin | Func::Tan | Func::Atan | Func::Tanh if zero => Some(int(0)),
        Func::Cos | Func::Exp if zero => Some(int(1)),
        Func::Log if a.is_one() => Some(int(0)),
        Func::Sqrt => exact_sqrt(a).map(Expr::Const),
        Func::Abs => Some(Expr::Const(a.abs())),
        Func::Atan2 => {
            let x = args.get(1)?.as_const()?;
            (zero && sign(x) > 0).then(|| int(0))
        }
        _ => None,
    }
}

/// `-e`.
pub fn neg(e: Expr) -> Expr {
    mul([int(-1), e])
}

/// `a - b`.
pub fn sub(a: Expr, b: Expr) -> Expr {
    add([a, neg(b)])
}

/// `a / b` as `a * b^-1`.
pub fn div(a: Expr, b: Expr) -> Expr {
    mul([a, pow(b, int(-1))])
}

/// Whether every function in `exprs` is continuously differentiable
/// wherever it is defined (`abs` and `atan2` are not): where their
/// derivatives ([`diff`]) bound Taylor remainders and mean values.
pub fn smooth(exprs: &[Expr]) -> bool {
    let mut ok = true;
    for e in exprs {
        e.walk(&mut |n| {
            if let Expr::Call(Func::Abs | Func::Atan2, _) = n {
                ok = false;
            }
        });
    }
    ok
}

/// Partial derivative of `e` with respect to the variable `x`.
pub fn diff(e: &Expr, x: &str) -> Expr {
    if !e.depends_on(x) {
        return int(0);
    }
    match e {
        Expr::Const(_) | Expr::Coef(_) => int(0),
        Expr::Var(v) => int(if &**v == x { 1 } else { 0 }),
        Expr::Add(xs) => add(xs.iter().map(|t| diff(t, x)).collect::<Vec<_>>()),
        Expr::Mul(xs) => {
            // Product rule: sum over i of f_i' * prod_{j != i} f_j.
            let terms = (0..xs.len()).filter(|&i| xs[i].depends_on(x)).map(|i| {
                let mut fs: Vec<Expr> = xs.iter().cloned().collect();
                fs[i] = diff(&xs[i], x);
                mul(fs)
            });
            add(terms.collect::<Vec<_>>())
        }
        Expr::Pow(p) => {
            let (b, n) = (&p.0, &p.1);
            if !n.depends_on(x) {
                // d(b^n) = n * b^(n-1) * b'
                mul([
                    n.clone(),
                    pow(b.clone(), add([n.clone(), int(-1)])),
                    diff(b, x),
                ])
            } else {
                // d(b^n) = b^n * (n' * log(b) + n * b' / b)
                mul([
                    e.clone(),
                    add([
                        mul([diff(n, x), call(Func::Log, vec![b.clone()])]),
                        mul([n.clone(), diff(b, x), pow(b.clone(), int(-1))]),
                    ]),
                ])
            }
        }
        Expr::Call(f, args) => {
            let u = &args[0];
            let du = diff(u, x);
            let inner = match f {
                Func::Sin => call(Func::Cos, vec![u.clone()]),
                Func::Cos => neg(call(Func::Sin, vec![u.clone()])),
                Func::Tan => add([int(1), pow(call(Func::Tan, vec![u.clone()]), int(2))]),
                Func::Exp => e.clone(),
                Func::Log => pow(u.clone(), int(-1)),
                Func::Sqrt => div(int(1), mul([int(2), e.clone()])),
                Func::Atan => pow(add([int(1), pow(u.clone(), int(2))]), int(-1)),
                Func::Abs => div(u.clone(), e.clone()),
                Func::Tanh => sub(int(1), pow(e.clone(), int(2))),
                Func::Atan2 => {
                    // d atan2(y, w) = (w*y' - y*w') / (w^2 + y^2)
                    let (y, w) = (&args[0], &args[1]);
                    let num = sub(mul([w.clone(), diff(y, x)]), mul([y.clone(), diff(w, x)]));
                    return div(num, add([pow(w.clone(), int(2)), pow(y.clone(), int(2))]));
                }
            };
            mul([inner, du])
        }
    }
}

/// Largest positive integer power of a sum that [`expand`] multiplies out.
pub const MAX_EXPANDED_POWER: i64 = 64;

/// Fully distributes products over sums and multiplies out positive integer
/// powers of sums, recursively (function arguments are expanded too).
/// Negative and fractional powers are kept as they are, with expanded bases.
pub fn expand(e: &Expr) -> Expr {
    match e {
        Expr::Const(_) | Expr::Var(_) | Expr::Coef(_) => e.clone(),
        Expr::Add(xs) => add(xs.iter().map(expand).collect::<Vec<_>>()),
        Expr::Mul(xs) => xs
            .iter()
            .map(expand)
            .fold(int(1), |acc, f| distribute(&acc, &f)),
        Expr::Pow(p) => {
            let base = expand(&p.0);
            let exponent = expand(&p.1);
            match exponent.as_const().and_then(as_small_integer) {
                Some(n) if n > 1 && n <= MAX_EXPANDED_POWER && matches!(base, Expr::Add(_)) => {
                    // Square-and-multiply keeps intermediate sums small.
                    let mut result = int(1);
                    let mut square = base;
                    let mut k = n;
                    while k > 0 {
                        if k & 1 == 1 {
                            result = distribute(&result, &square);
                        }
                        k >>= 1;
                        if k > 0 {
                            square = distribute(&square, &square);
                        }
                    }
                    result
                }
                _ => pow(base, exponent),
            }
        }
        Expr::Call(f, args) => call(*f, args.iter().map(expand).collect()),
    }
}

/// Product of two expanded expressions, distributed term by term.
fn distribute(a: &Expr, b: &Expr) -> Expr {
    let terms = |e: &Expr| -> Vec<Expr> {
        match e {
            Expr::Add(xs) => xs.to_vec(),
            other => vec![other.clone()],
        }
    };
    let (ta, tb) = (terms(a), terms(b));
    let mut out = Vec::with_capacity(ta.len() * tb.len());
    for x in &ta {
        for y in &tb {
            out.push(mul([x.clone(), y.clone()]));
        }
    }
    add(out)
}

/// Writes an expanded expression as `c + Σ_i a_i * e_i`: returns the part
/// free of coefficients and, for each coefficient index below `count`, the
/// expression multiplying it. Fails (returns `None`) when the expression is
/// not linear in the coefficients.
pub fn linear_in_coefficients(e: &Expr, count: usize) -> Option<(Expr, Vec<Expr>)> {
    let expanded = expand(e);
    let terms: Vec<Expr> = match &expanded {
        Expr::Add(xs) => xs.to_vec(),
        other => vec![other.clone()],
    };
    let mut free = Vec::new();
    let mut per: Vec<Vec<Expr>> = vec![Vec::new(); count];
    for t in terms {
        let factors: Vec<Expr> = match &t {
            Expr::Mul(xs) => xs.to_vec(),
            other => vec![other.clone()],
        };
        let mut index = None;
        let mut rest = Vec::new();
        for f in factors {
            match f {
                Expr::Coef(i) if index.is_none() && i < count => index = Some(i),
                other if other.has_coefficients() => return None,
                other => rest.push(other),
            }
        }
        match index {
            Some(i) => per[i].push(mul(rest)),
            None => free.push(mul(rest)),
        }
    }
    Some((add(free), per.into_iter().map(add).collect()))
}

impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&super::print::to_grammar(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x() -> Expr {
        var("x")
    }
    fn y() -> Expr {
        var("y")
    }

    #[test]
    fn like_terms_and_factors_collect() {
        assert_eq!(
            add([mul([int(2), x()]), mul([int(3), x()])]),
            mul([int(5), x()])
        );
        assert_eq!(mul([x(), pow(x(), int(2))]), pow(x(), int(3)));
        assert_eq!(sub(x(), x()), int(0));
        assert_eq!(div(x(), x()), int(1));
        assert_eq!(add([x(), y()]), add([y(), x()]));
        assert_eq!(mul([x(), y()]), mul([y(), x()]));
    }

    #[test]
    fn constants_fold_exactly() {
        let fifth = Rational::new(BigInt::from(1), BigInt::from(5));
        assert_eq!(mul([constant(fifth.clone()), int(5)]), int(1));
        assert_eq!(
            pow(int(2), int(-2)),
            constant(Rational::new(BigInt::from(1), BigInt::from(4)))
        );
        assert_eq!(call(Func::Sin, vec![int(0)]), int(0));
        assert_eq!(call(Func::Sqrt, vec![int(9)]), int(3));
        assert!(matches!(call(Func::Sin, vec![int(1)]), Expr::Call(..)));
    }

    #[test]
    fn expansion_multiplies_out() {
        let e = pow(add([x(), int(1)]), int(2));
        let expanded = expand(&e);
        assert_eq!(
            expanded,
            add([pow(x(), int(2)), mul([int(2), x()]), int(1)])
        );
    }

    #[test]
    fn derivatives_of_basic_forms() {
        assert_eq!(
            diff(&pow(x(), int(3)), "x"),
            mul([int(3), pow(x(), int(2))])
        );
        assert_eq!(
            diff(&call(Func::Sin, vec![x()]), "x"),
            call(Func::Cos, vec![x()])
        );
        assert_eq!(diff(&mul([x(), y()]), "y"), x());
    }

    #[test]
    fn linear_coefficient_extraction() {
        let e = add([
            mul([coef(0), x()]),
            mul([coef(1), pow(x(), int(2))]),
            int(3),
        ]);
        let (free, per) = linear_in_coefficients(&e, 2).unwrap();
        assert_eq!(free, int(3));
        assert_eq!(per, vec![x(), pow(x(), int(2))]);
        assert!(linear_in_coefficients(&mul([coef(0), coef(1)]), 2).is_none());
    }
}
