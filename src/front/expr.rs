//! Expressions of the spec language: the pest grammar (`grammar.pest`), a
//! located syntax tree, and its lowering to the symbolic core.

use crate::ir::{Guard, GuardRel};
use crate::symbolic::expr::{self as sx, Expr, Func};
use crate::symbolic::rational::{NumberError, Rational, as_small_integer, parse_decimal};
use pest::Parser as _;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::LazyLock;

mod grammar {
    #![allow(missing_docs)]
    #[derive(pest_derive::Parser)]
    #[grammar = "front/grammar.pest"]
    pub(super) struct ExprParser;
}
use grammar::{ExprParser, Rule};

/// A binary operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `^`
    Pow,
}

/// A syntax-tree node with its character range in the expression text.
#[derive(Clone, Debug, PartialEq)]
pub struct Ast {
    /// What the node is.
    pub kind: AstKind,
    /// First character (0-based, in characters).
    pub start: usize,
    /// One past the last character.
    pub end: usize,
}

/// Syntax-tree node kinds.
#[derive(Clone, Debug, PartialEq)]
pub enum AstKind {
    /// An exact numeric literal.
    Number(Rational),
    /// A variable, parameter or input name.
    Name(String),
    /// Unary minus.
    Neg(Box<Ast>),
    /// A binary operation.
    Binary(BinOp, Box<Ast>, Box<Ast>),
    /// A function call; `name_end` is where the name stops.
    Call {
        /// The function name as written.
        name: String,
        /// Where the name stops (character offset).
        name_end: usize,
        /// The arguments.
        args: Vec<Ast>,
    },
}

/// A located error inside an expression (character offsets).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExprError {
    /// What is wrong.
    pub message: String,
    /// Optional advice.
    pub help: Option<String>,
    /// First character.
    pub start: usize,
    /// One past the last character.
    pub end: usize,
}

impl ExprError {
    fn new(message: impl Into<String>, start: usize, end: usize) -> ExprError {
        ExprError {
            message: message.into(),
            help: None,
            start,
            end,
        }
    }
}

/// Longest expression accepted.
pub const MAX_EXPRESSION_LEN: usize = 20_000;
/// Deepest parenthesis nesting accepted (bounds the parser's recursion).
pub const MAX_NESTING: usize = 100;
/// Largest integer exponent accepted in a spec.
pub const MAX_EXPONENT: i64 = 64;

static PRATT: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
        .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
        .op(Op::prefix(Rule::neg) | Op::prefix(Rule::pos))
        .op(Op::infix(Rule::pow, Assoc::Right))
});

/// Where the expression's nesting first exceeds [`MAX_NESTING`], counting
/// open parentheses and, at every level, the length of the `^` chain in
/// progress (`^` is right-associative: `a^b^c` is `a^(b^c)`, one level per
/// `^`). A binary `+ - * /` or `,` ends a chain; a sign after an operator
/// does not. Every later stage recurses over the expression, so this bound
/// is what keeps them on the stack.
fn deepest_operator_nesting(text: &str) -> Option<usize> {
    // One chain length per open parenthesis level; the sum is the depth.
    let mut chains: Vec<usize> = vec![0];
    let mut prev: Option<char> = None;
    for (i, c) in text.chars().enumerate() {
        match c {
            '(' => chains.push(0),
            ')' if chains.len() > 1 => {
                chains.pop();
            }
            '^' => {
                if let Some(last) = chains.last_mut() {
                    *last += 1;
                }
            }
            '+' | '-' => {
                let unary = prev.is_none_or(|p| "^*/+-(,".contains(p) || p == 'e' || p == 'E');
                if !unary && let Some(last) = chains.last_mut() {
                    *last = 0;
                }
            }
            '*' | '/' | ',' => {
                if let Some(last) = chains.last_mut() {
                    *last = 0;
                }
            }
            _ => {}
        }
        if chains.len() - 1 + chains.iter().sum::<usize>() > MAX_NESTING {
            return Some(i);
        }
        if !c.is_whitespace() {
            prev = Some(c);
        }
    }
    None
}

/// Parses an expression. Never panics, whatever the input.
pub fn parse(text: &str) -> Result<Ast, ExprError> {
    let chars = text.chars().count();
    if chars > MAX_EXPRESSION_LEN {
        return Err(ExprError::new(
            format!("expression longer than {MAX_EXPRESSION_LEN} characters"),
            0,
            1,
        ));
    }
    let mut depth = 0usize;
    for (i, c) in text.chars().enumerate() {
        match c {
            '(' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(ExprError::new(
                        format!("parentheses nested deeper than {MAX_NESTING}"),
                        i,
                        i + 1,
                    ));
                }
            }
            ')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    if let Some(i) = deepest_operator_nesting(text) {
        return Err(ExprError {
            message: format!("operators nested deeper than {MAX_NESTING}"),
            help: Some("a chain `a^b^c^...` nests to the right, like parentheses".into()),
            start: i,
            end: i + 1,
        });
    }
    // Runs of prefix operators also recurse in the Pratt parser.
    let mut run = 0usize;
    for (i, c) in text.chars().enumerate() {
        if c == '-' || c == '+' {
            run += 1;
            if run > MAX_NESTING {
                return Err(ExprError::new("too many consecutive signs", i, i + 1));
            }
        } else if !c.is_whitespace() {
            run = 0;
        }
    }
    let to_char = |byte: usize| text[..byte.min(text.len())].chars().count();
    let mut pairs = ExprParser::parse(Rule::expression, text).map_err(|e| {
        let (start, end) = match e.location {
            pest::error::InputLocation::Pos(p) => (to_char(p), to_char(p) + 1),
            pest::error::InputLocation::Span((a, b)) => (to_char(a), to_char(b)),
        };
        let message = match &e.variant {
            pest::error::ErrorVariant::ParsingError { positives, .. } => {
                describe_expected(positives, text, start)
            }
            pest::error::ErrorVariant::CustomError { message } => message.clone(),
        };
        ExprError::new(message, start, end)
    })?;
    let expression = pairs.next().expect("grammar: expression");
    let expr = expression.into_inner().next().expect("grammar: expr");
    build(expr, &to_char)
}

fn describe_expected(positives: &[Rule], text: &str, at: usize) -> String {
    let found = match text.chars().nth(at) {
        Some(c) => format!("`{c}`"),
        None => "end of expression".to_string(),
    };
    let mut wanted: Vec<&str> = positives
        .iter()
        .map(|r| match r {
            Rule::number | Rule::name | Rule::call | Rule::expr | Rule::neg | Rule::pos => {
                "an operand"
            }
            Rule::add | Rule::sub | Rule::mul | Rule::div | Rule::pow => "an operator",
            Rule::EOI => "end of expression",
            Rule::arguments => "arguments",
            _ => "something else",
        })
        .collect();
    wanted.dedup();
    if wanted.is_empty() {
        format!("syntax error in expression at {found}")
    } else {
        format!(
            "syntax error in expression: expected {}, found {found}",
            wanted.join(" or ")
        )
    }
}

fn build(pair: Pair<'_, Rule>, to_char: &dyn Fn(usize) -> usize) -> Result<Ast, ExprError> {
    PRATT
        .map_primary(|p| primary(p, to_char))
        .map_prefix(|op, rhs| {
            let rhs = rhs?;
            let start = to_char(op.as_span().start());
            let end = rhs.end;
            Ok(match op.as_rule() {
                Rule::neg => Ast {
                    kind: AstKind::Neg(Box::new(rhs)),
                    start,
                    end,
                },
                _ => Ast { start, ..rhs },
            })
        })
        .map_infix(|lhs, op, rhs| {
            let (lhs, rhs) = (lhs?, rhs?);
            let op = match op.as_rule() {
                Rule::add => BinOp::Add,
                Rule::sub => BinOp::Sub,
                Rule::mul => BinOp::Mul,
                Rule::div => BinOp::Div,
                _ => BinOp::Pow,
            };
            let (start, end) = (lhs.start, rhs.end);
            Ok(Ast {
                kind: AstKind::Binary(op, Box::new(lhs), Box::new(rhs)),
                start,
                end,
            })
        })
        .parse(pair.into_inner())
}

fn primary(pair: Pair<'_, Rule>, to_char: &dyn Fn(usize) -> usize) -> Result<Ast, ExprError> {
    let span = pair.as_span();
    let (start, end) = (to_char(span.start()), to_char(span.end()));
    match pair.as_rule() {
        Rule::number => {
            let value = parse_decimal(pair.as_str()).map_err(|e| match e {
                NumberError::Malformed => ExprError::new("malformed number", start, end),
                NumberError::OutOfRange(t) => ExprError {
                    message: format!("number `{t}` is out of range"),
                    help: Some("numbers must lie within ±1e15 and be either 0 or at least 1e-300 in magnitude".into()),
                    start,
                    end,
                },
            })?;
            Ok(Ast {
                kind: AstKind::Number(value),
                start,
                end,
            })
        }
        Rule::name => Ok(Ast {
            kind: AstKind::Name(pair.as_str().to_string()),
            start,
            end,
        }),
        Rule::call => {
            let mut inner = pair.into_inner();
            let name = inner.next().expect("grammar: call name");
            let name_end = to_char(name.as_span().end());
            let args = inner.next().expect("grammar: arguments");
            let args = args
                .into_inner()
                .map(|a| build(a, to_char))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Ast {
                kind: AstKind::Call {
                    name: name.as_str().to_string(),
                    name_end,
                    args,
                },
                start,
                end,
            })
        }
        Rule::expr => build(pair, to_char),
        r => Err(ExprError::new(format!("unexpected {r:?}"), start, end)),
    }
}

/// What a name in an expression stands for.
pub type Resolver<'a> = dyn Fn(&str) -> Result<Expr, String> + 'a;

/// Lowers a syntax tree to a canonical symbolic expression, resolving names
/// through `resolve` and checking functions, arities, division by constant
/// zero and exponent sizes.
pub fn lower(ast: &Ast, resolve: &Resolver<'_>) -> Result<Expr, ExprError> {
    lower_guarded(ast, resolve, &mut Vec::new())
}

/// [`lower`], collecting in `guards` where every operation is defined
/// (denominators non-zero, `log` arguments positive, ...), from the
/// operands as written: simplification may cancel the operation itself.
/// A guard on a constant that fails is an error here.
pub fn lower_guarded(
    ast: &Ast,
    resolve: &Resolver<'_>,
    guards: &mut Vec<Guard>,
) -> Result<Expr, ExprError> {
    match &ast.kind {
        AstKind::Number(q) => Ok(sx::constant(q.clone())),
        AstKind::Name(n) => resolve(n).map_err(|m| ExprError::new(m, ast.start, ast.end)),
        AstKind::Neg(a) => Ok(sx::neg(lower_guarded(a, resolve, guards)?)),
        AstKind::Binary(op, a, b) => {
            let (l, r) = (
                lower_guarded(a, resolve, guards)?,
                lower_guarded(b, resolve, guards)?,
            );
            Ok(match op {
                BinOp::Add => sx::add([l, r]),
                BinOp::Sub => sx::sub(l, r),
                BinOp::Mul => sx::mul([l, r]),
                BinOp::Div => {
                    if r.is_zero() {
                        return Err(ExprError::new("division by zero", b.start, b.end));
                    }
                    if vanishes_identically(&r) {
                        return Err(ExprError::new(
                            "division by an expression that is identically zero",
                            b.start,
                            b.end,
                        ));
                    }
                    add_guard(guards, ast, &r, GuardRel::NonZero, "division by zero")?;
                    sx::div(l, r)
                }
                BinOp::Pow => {
                    if let Some(q) = r.as_const() {
                        match as_small_integer(q) {
                            Some(n) if n.abs() > MAX_EXPONENT => {
                                return Err(ExprError {
                                    message: format!("exponent {n} is too large"),
                                    help: Some(format!(
                                        "integer exponents are limited to ±{MAX_EXPONENT}"
                                    )),
                                    start: b.start,
                                    end: b.end,
                                });
                            }
                            None if crate::symbolic::rational::is_integer(q) => {
                                return Err(ExprError::new(
                                    "exponent is too large",
                                    b.start,
                                    b.end,
                                ));
                            }
                            _ => {}
                        }
                        if l.is_zero() && crate::symbolic::rational::sign(q) < 0 {
                            return Err(ExprError::new(
                                "division by zero (zero to a negative power)",
                                ast.start,
                                ast.end,
                            ));
                        }
                        let negative = crate::symbolic::rational::sign(q) < 0;
                        if !crate::symbolic::rational::is_integer(q) {
                            let rel = if negative {
                                GuardRel::Positive
                            } else {
                                GuardRel::NonNegative
                            };
                            add_guard(
                                guards,
                                ast,
                                &l,
                                rel,
                                "a fractional power of a negative number",
                            )?;
                        } else if negative {
                            add_guard(guards, ast, &l, GuardRel::NonZero, "division by zero")?;
                        }
                    } else {
                        // `a^b` with a variable exponent is `exp(b log a)`.
                        add_guard(
                            guards,
                            ast,
                            &l,
                            GuardRel::Positive,
                            "a variable power of a non-positive number",
                        )?;
                    }
                    sx::pow(l, r)
                }
            })
        }
        AstKind::Call {
            name,
            name_end,
            args,
        } => {
            let Some(f) = Func::from_name(name) else {
                let known: Vec<&str> = Func::ALL.iter().map(|f| f.name()).collect();
                return Err(ExprError {
                    message: format!("unknown function `{name}`"),
                    help: Some(format!("known functions: {}", known.join(", "))),
                    start: ast.start,
                    end: *name_end,
                });
            };
            if args.len() != f.arity() {
                return Err(ExprError::new(
                    format!(
                        "`{name}` takes {} argument{}, found {}",
                        f.arity(),
                        if f.arity() == 1 { "" } else { "s" },
                        args.len()
                    ),
                    ast.start,
                    ast.end,
                ));
            }
            let lowered = args
                .iter()
                .map(|a| lower_guarded(a, resolve, guards))
                .collect::<Result<Vec<_>, _>>()?;
            match f {
                Func::Log => add_guard(
                    guards,
                    ast,
                    &lowered[0],
                    GuardRel::Positive,
                    "`log` of a non-positive number",
                )?,
                Func::Sqrt => add_guard(
                    guards,
                    ast,
                    &lowered[0],
                    GuardRel::NonNegative,
                    "`sqrt` of a negative number",
                )?,
                Func::Tan => add_guard(
                    guards,
                    ast,
                    &sx::call(Func::Cos, vec![lowered[0].clone()]),
                    GuardRel::NonZero,
                    "`tan` where the cosine is zero",
                )?,
                Func::Atan2 => add_guard(
                    guards,
                    ast,
                    &sx::add([
                        sx::pow(lowered[0].clone(), sx::int(2)),
                        sx::pow(lowered[1].clone(), sx::int(2)),
                    ]),
                    GuardRel::NonZero,
                    "`atan2(0, 0)`",
                )?,
                _ => {}
            }
            Ok(sx::call(f, lowered))
        }
    }
}

/// Whether the polynomial `e` is identically zero although not written as
/// 0 (say `(x+1)^2 - x^2 - 2*x - 1`): it vanishes at two fixed rational
/// points of general position (a non-zero polynomial almost never does),
/// and its expansion then confirms it. Non-polynomials are not tested here;
/// the verifier's `defined` condition covers every denominator.
fn vanishes_identically(e: &Expr) -> bool {
    if !e.is_polynomial() {
        return false;
    }
    let at = |k: i64| {
        e.eval_rational(&|name: &str| {
            let h = name
                .bytes()
                .fold(k, |h, b| h.wrapping_mul(31).wrapping_add(b as i64))
                .rem_euclid(1000);
            Some(Rational::new((h + 17).into(), (h % 89 + 101).into()))
        })
    };
    at(7).is_some_and(|v| v == Rational::from_integer(0.into()))
        && at(13).is_some_and(|v| v == Rational::from_integer(0.into()))
        && sx::expand(e).is_zero()
}

/// Largest total degree of a polynomial part of a spec expression.
pub const MAX_DEGREE: u64 = 64;
/// Most monomials the expansion of a spec expression may have (an upper
/// bound computed without expanding): the model is built by expanding, and
/// `(x + y + z + 1)^64` alone has 47,905 terms.
pub const MAX_TERMS: u128 = 20_000;

/// Why an expression is too large to build a model of: its degree or its
/// expanded size, bounded from above without expanding it. Function calls
/// are not expanded; their arguments are measured on their own.
pub fn size_limit_error(e: &Expr) -> Option<String> {
    let (degree, terms) = expansion_bound(e);
    if degree > MAX_DEGREE {
        return Some(format!(
            "the expression has degree up to {degree}; the limit is {MAX_DEGREE}"
        ));
    }
    if terms > MAX_TERMS {
        return Some(format!(
            "the expression expands to up to {terms} terms; the limit is {MAX_TERMS}"
        ));
    }
    None
}

/// Upper bounds on the total degree and on the number of terms of the
/// expansion of `e`, and the largest of these over its call arguments.
fn expansion_bound(e: &Expr) -> (u64, u128) {
    fn vars(e: &Expr, out: &mut std::collections::BTreeSet<String>) {
        match e {
            Expr::Var(v) => {
                out.insert(v.to_string());
            }
            Expr::Add(xs) | Expr::Mul(xs) | Expr::Call(_, xs) => {
                xs.iter().for_each(|x| vars(x, out))
            }
            Expr::Pow(p) => {
                vars(&p.0, out);
                vars(&p.1, out);
            }
            Expr::Const(_) | Expr::Coef(_) => {}
        }
    }
    // C(n + d, n): the monomials of degree <= d in n variables.
    fn monomials(n: u64, d: u64) -> u128 {
        let mut c: u128 = 1;
        for i in 1..=n.min(d) as u128 {
            c = c.saturating_mul(n.max(d) as u128 + i) / i;
            if c > MAX_TERMS * 1000 {
                return c;
            }
        }
        c
    }
    match e {
        Expr::Const(_) | Expr::Coef(_) => (0, 1),
        Expr::Var(_) => (1, 1),
        Expr::Add(xs) => xs
            .iter()
            .map(expansion_bound)
            .fold((0, 0), |(d, t), (dx, tx)| (d.max(dx), t.saturating_add(tx))),
        Expr::Mul(xs) => xs
            .iter()
            .map(expansion_bound)
            .fold((0, 1), |(d, t), (dx, tx)| {
                (d.saturating_add(dx), t.saturating_mul(tx))
            }),
        Expr::Pow(p) => {
            let (bd, bt) = expansion_bound(&p.0);
            match p.1.as_const().and_then(as_small_integer) {
                Some(k) if k >= 0 => {
                    let k = k as u64;
                    let mut set = std::collections::BTreeSet::new();
                    vars(&p.0, &mut set);
                    let degree = bd.saturating_mul(k);
                    let by_power = bt.checked_pow(k as u32).unwrap_or(u128::MAX);
                    (degree, by_power.min(monomials(set.len() as u64, degree)))
                }
                // Negative or non-integer powers are not expanded.
                _ => (bd, bt),
            }
        }
        Expr::Call(_, args) => {
            let (d, t) = args
                .iter()
                .map(expansion_bound)
                .fold((0, 0), |(d, t), (dx, tx)| (d.max(dx), t.max(tx)));
            // The call is one opaque factor of degree 0; an argument over
            // a limit is passed up so that it is reported.
            (
                if d > MAX_DEGREE { d } else { 0 },
                if t > MAX_TERMS { t } else { 1 },
            )
        }
    }
}

/// Records that `expr rel 0` must hold where `ast` is evaluated; a constant
/// that fails it is the error `what`.
fn add_guard(
    guards: &mut Vec<Guard>,
    ast: &Ast,
    expr: &Expr,
    rel: GuardRel,
    what: &str,
) -> Result<(), ExprError> {
    let Some(q) = expr.as_const() else {
        let g = Guard {
            expr: expr.clone(),
            rel,
        };
        if !guards.contains(&g) {
            guards.push(g);
        }
        return Ok(());
    };
    let sign = crate::symbolic::rational::sign(q);
    let holds = match rel {
        GuardRel::NonZero => sign != 0,
        GuardRel::Positive => sign > 0,
        GuardRel::NonNegative => sign >= 0,
    };
    if holds {
        Ok(())
    } else {
        Err(ExprError::new(what.to_string(), ast.start, ast.end))
    }
}

/// Parses and lowers in one step, with every name resolving to a variable.
/// Convenient for tests and examples.
pub fn parse_free(text: &str) -> Result<Expr, ExprError> {
    let ast = parse(text)?;
    lower(&ast, &|n| Ok(sx::var(n)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::expr::{int, var};

    #[test]
    fn precedence_follows_mathematics() {
        assert_eq!(
            parse_free("-x^2").unwrap(),
            sx::neg(sx::pow(var("x"), int(2)))
        );
        assert_eq!(parse_free("2^3^2").unwrap(), int(512));
        assert_eq!(parse_free("1 - 2 - 3").unwrap(), int(-4));
        assert_eq!(parse_free("8/4/2").unwrap(), int(1));
        assert_eq!(parse_free("2*-3").unwrap(), int(-6));
        assert_eq!(parse_free("x^-1").unwrap(), sx::pow(var("x"), int(-1)));
        assert_eq!(
            parse_free("0.2").unwrap(),
            sx::constant(Rational::new(1.into(), 5.into()))
        );
    }

    #[test]
    fn errors_are_located() {
        let e = parse_free("x + * y").unwrap_err();
        assert_eq!(e.start, 4);
        let e = parse_free("1/(x - x)").unwrap_err();
        assert_eq!(
            (e.message.as_str(), e.start, e.end),
            ("division by zero", 3, 8)
        );
        let e = parse_free("foo(x)").unwrap_err();
        assert_eq!((e.start, e.end), (0, 3));
        let e = parse_free("atan2(x)").unwrap_err();
        assert!(e.message.contains("takes 2 arguments"), "{}", e.message);
        assert!(parse_free("x^1000").is_err());
        assert!(parse_free(&"(".repeat(500)).is_err());
    }
}
