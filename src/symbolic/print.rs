//! Printing expressions back in the spec grammar.
//!
//! The output parses back (with the spec's expression parser) to the same
//! canonical expression; a property test checks the round trip. Constants are
//! printed exactly: terminating decimals as decimals (`0.2`), other rationals
//! as quotients (`x/3`), never through `f64`.

use super::expr::{Expr, int, pow};
use super::rational::{Rational, sign, terminating_decimal};
use num_traits::{One, Signed};

const SUM: u8 = 1;
const PRODUCT: u8 = 2;
const UNARY: u8 = 3;
const POWER: u8 = 4;
const ATOM: u8 = 5;

/// Longest decimal expansion printed as a decimal; longer ones print as `p/q`.
const MAX_DECIMAL_DIGITS: usize = 80;

/// The expression in the spec grammar.
pub fn to_grammar(e: &Expr) -> String {
    render(e).0
}

fn wrap((text, level): (String, u8), context: u8) -> String {
    if level < context {
        format!("({text})")
    } else {
        text
    }
}

/// Prints a non-negative rational; returns the text and its precedence.
fn render_magnitude(q: &Rational) -> (String, u8) {
    if let Some(d) = terminating_decimal(q, MAX_DECIMAL_DIGITS) {
        (d, ATOM)
    } else {
        (format!("{}/{}", q.numer().abs(), q.denom()), PRODUCT)
    }
}

fn render(e: &Expr) -> (String, u8) {
    match e {
        Expr::Const(q) => {
            let (m, level) = render_magnitude(q);
            if sign(q) < 0 {
                (format!("-{m}"), level.min(UNARY))
            } else {
                (m, level)
            }
        }
        Expr::Var(v) => (v.to_string(), ATOM),
        Expr::Coef(i) => (format!("a{i}"), ATOM),
        Expr::Add(terms) => {
            // Display order only: constant first, then by total degree.
            let mut terms: Vec<&Expr> = terms.iter().collect();
            terms.sort_by_key(|t| degree(t));
            let mut out = String::new();
            for (k, t) in terms.into_iter().enumerate() {
                let negative = is_negative_term(t);
                if k == 0 {
                    out.push_str(&wrap(render(t), SUM));
                } else if negative {
                    out.push_str(" - ");
                    out.push_str(&wrap(render(&negate(t)), PRODUCT));
                } else {
                    out.push_str(" + ");
                    out.push_str(&wrap(render(t), PRODUCT));
                }
            }
            (out, SUM)
        }
        Expr::Mul(factors) => render_product(factors),
        Expr::Pow(p) => {
            let base = wrap(render(&p.0), ATOM);
            let exponent = wrap(render(&p.1), POWER);
            (format!("{base}^{exponent}"), POWER)
        }
        Expr::Call(f, args) => {
            let args: Vec<String> = args.iter().map(|a| wrap(render(a), SUM)).collect();
            (format!("{}({})", f.name(), args.join(", ")), ATOM)
        }
    }
}

/// Total degree in the variables, for display ordering (functions count 1).
fn degree(e: &Expr) -> u64 {
    match e {
        Expr::Const(_) | Expr::Coef(_) => 0,
        Expr::Var(_) | Expr::Call(..) => 1,
        Expr::Add(xs) => xs.iter().map(degree).max().unwrap_or(0),
        Expr::Mul(xs) => xs.iter().map(degree).sum(),
        Expr::Pow(p) => match p
            .1
            .as_const()
            .and_then(crate::symbolic::rational::as_small_integer)
        {
            Some(n) if n > 0 => degree(&p.0) * n as u64,
            _ => 1,
        },
    }
}

fn is_negative_term(t: &Expr) -> bool {
    match t {
        Expr::Const(q) => sign(q) < 0,
        Expr::Mul(xs) => matches!(xs.first(), Some(Expr::Const(q)) if sign(q) < 0),
        _ => false,
    }
}

fn negate(t: &Expr) -> Expr {
    super::expr::neg(t.clone())
}

fn render_product(factors: &[Expr]) -> (String, u8) {
    let (coefficient, rest) = match factors.first() {
        Some(Expr::Const(q)) => (q.clone(), &factors[1..]),
        _ => (Rational::one(), factors),
    };
    let negative = sign(&coefficient) < 0;
    let magnitude = coefficient.abs();
    let mut numerator: Vec<String> = Vec::new();
    let mut denominator: Vec<(String, u8)> = Vec::new();
    if !magnitude.is_one() {
        match terminating_decimal(&magnitude, MAX_DECIMAL_DIGITS) {
            Some(d) => numerator.push(d),
            None => {
                if !magnitude.numer().is_one() {
                    numerator.push(magnitude.numer().to_string());
                }
                denominator.push((magnitude.denom().to_string(), ATOM));
            }
        }
    }
    for f in rest {
        match f {
            Expr::Pow(p) if p.1.as_const().is_some_and(|e| sign(e) < 0) => {
                let flipped = pow(p.0.clone(), Expr::Const(-p.1.as_const().unwrap().clone()));
                denominator.push(render(&flipped));
            }
            _ => numerator.push(wrap(render(f), POWER)),
        }
    }
    let mut text = if numerator.is_empty() {
        int(1).to_string()
    } else {
        numerator.join("*")
    };
    // Each denominator factor is its own division (`x/3/(1 + y^2)`), never a
    // parenthesised product: `3*(1 + y^2)` would reparse as a distributed sum.
    for d in denominator {
        text = format!("{text}/{}", wrap(d, POWER));
    }
    if negative {
        text = format!("-{text}");
    }
    (text, PRODUCT)
}
