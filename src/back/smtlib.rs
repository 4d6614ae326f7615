//! SMT-LIB 2 emission for Z3, cvc5 and dReal.
//!
//! Each query is a formula whose satisfying assignments are counterexamples
//! to one certificate condition; `unsat` proves the condition. The dialect
//! rules below were established against z3 4.8.12, cvc5 1.0.3 and dReal
//! 4.21 (see the README); each is applied where it is written:
//!
//! * powers are multiplied out (`x^3` is `(* x x x)`): z3 rejects `^` under QF_NRA;
//! * negative literals are `(- 1.0)`: cvc5 rejects `-1.0`;
//! * reals are decimals (`0.2`) or exact quotients `(/ 1.0 3.0)`, never
//!   scientific notation (only dReal accepts `1e-3`) and never rounded: an
//!   `f64` coefficient is written as the exact rational it denotes;
//! * comparisons are binary (dReal accepts no chains);
//! * functions a solver lacks are replaced by fresh variables with
//!   constraints, either exact definitions or sound over-approximations.
//!   Over-approximating keeps `unsat` a proof (any real counterexample still
//!   satisfies the relaxed query) while `sat` may be spurious; a file that
//!   relaxes anything says so in its header.

use crate::model::formula::{Formula, Rel};
use crate::symbolic::expr::{Expr, Func};
use crate::symbolic::rational::{Rational, as_small_integer, sign, terminating_decimal};
use num_traits::Signed;
use std::collections::{BTreeSet, HashMap};
use std::fmt::Write as _;

/// A target solver's flavour of SMT-LIB.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Dialect {
    /// Z3 (4.8.12 and later).
    Z3,
    /// cvc5 (1.0.3 and later).
    Cvc5,
    /// dReal 4 (δ-complete; answers `unsat` or `delta-sat`).
    DReal,
}

impl Dialect {
    /// Every dialect, in output order.
    pub const ALL: [Dialect; 3] = [Dialect::Z3, Dialect::Cvc5, Dialect::DReal];

    /// Directory and display name.
    pub fn name(self) -> &'static str {
        match self {
            Dialect::Z3 => "z3",
            Dialect::Cvc5 => "cvc5",
            Dialect::DReal => "dreal",
        }
    }

    /// Parses a dialect name.
    pub fn from_name(s: &str) -> Option<Dialect> {
        Dialect::ALL.into_iter().find(|d| d.name() == s)
    }
}

/// Emission settings.
#[derive(Clone, Debug)]
pub struct SmtOptions {
    /// dReal's δ, written as `(set-option :precision δ)`.
    pub dreal_precision: Rational,
}

impl Default for SmtOptions {
    fn default() -> Self {
        SmtOptions {
            dreal_precision: Rational::new(1.into(), 1000.into()),
        }
    }
}

/// A query ready for emission.
pub struct Query<'a> {
    /// Comment lines for the header (without `;`).
    pub comments: Vec<String>,
    /// Real-valued variables to declare, in order.
    pub variables: Vec<String>,
    /// Template coefficients to declare (`a_i`), by index.
    pub coefficients: usize,
    /// The formula to refute.
    pub formula: &'a Formula,
}

/// Names that must not be used as SMT-LIB symbols: reserved words and the
/// built-in functions of any of the three dialects.
const RESERVED: &[&str] = &[
    "abs", "acos", "and", "arccos", "arcsin", "arctan", "as", "asin", "atan", "atan2", "cos",
    "cosh", "distinct", "div", "e", "exists", "exp", "false", "forall", "ite", "let", "log",
    "match", "max", "min", "mod", "not", "or", "par", "pi", "pow", "sin", "sinh", "sqrt", "tan",
    "tanh", "true", "xor", "Real", "Int", "Bool", "to_real", "to_int", "is_int", "exit",
];

/// Maps spec names to SMT-LIB symbols that collide with nothing.
#[derive(Clone, Debug)]
pub struct Symbols {
    map: HashMap<String, String>,
    coefficient_prefix: String,
}

impl Symbols {
    /// Symbols for the given user names (states, inputs). Coefficients are
    /// `a0, a1, ...` unless a user name could clash, in which case the
    /// prefix grows (`a_0`, `a__0`, ...).
    pub fn new(names: &[String]) -> Symbols {
        let taken: BTreeSet<&str> = names.iter().map(String::as_str).collect();
        let mut map = HashMap::new();
        for n in names {
            let mut s = n.clone();
            while RESERVED.contains(&s.as_str()) || (s != *n && taken.contains(s.as_str())) {
                s.push('_');
            }
            map.insert(n.clone(), s);
        }
        let mut prefix = "a".to_string();
        while map.values().any(|s| {
            s.starts_with(&prefix) && s[prefix.len()..].chars().all(|c| c.is_ascii_digit())
        }) {
            prefix.push('_');
        }
        Symbols {
            map,
            coefficient_prefix: prefix,
        }
    }

    /// The SMT symbol of a spec name.
    pub fn var(&self, name: &str) -> String {
        self.map
            .get(name)
            .cloned()
            .unwrap_or_else(|| name.to_string())
    }

    /// The SMT symbol of coefficient `i`.
    pub fn coef(&self, i: usize) -> String {
        format!("{}{i}", self.coefficient_prefix)
    }
}

/// Longest decimal expansion written as a decimal; longer ones as quotients.
const MAX_DECIMAL_DIGITS: usize = 30;

/// An exact real literal: `2.0`, `0.2`, `(/ 1.0 3.0)`, `(- 0.5)`.
pub fn real_literal(q: &Rational) -> String {
    let magnitude = match terminating_decimal(q, MAX_DECIMAL_DIGITS) {
        Some(d) if d.contains('.') => d,
        Some(d) => format!("{d}.0"),
        None => format!("(/ {}.0 {}.0)", q.numer().abs(), q.denom()),
    };
    if sign(q) < 0 {
        format!("(- {magnitude})")
    } else {
        magnitude
    }
}

/// Renders one query in `dialect`.
pub fn emit(
    query: &Query<'_>,
    symbols: &Symbols,
    dialect: Dialect,
    options: &SmtOptions,
) -> String {
    let mut r = Renderer {
        dialect,
        symbols,
        aux: Vec::new(),
        side: Vec::new(),
        memo: HashMap::new(),
        transcendental: false,
        relaxed: BTreeSet::new(),
    };
    let asserts: Vec<String> = match query.formula {
        Formula::And(parts) => parts.iter().map(|p| r.formula(p)).collect(),
        other => vec![r.formula(other)],
    };
    let logic = match (dialect, r.transcendental) {
        (Dialect::DReal, _) | (_, false) => "QF_NRA",
        // z3 4.8.12 rejects sin under QF_NRA and ignores QF_NRAT.
        (Dialect::Z3, true) => "ALL",
        (Dialect::Cvc5, true) => "QF_NRAT",
    };
    let mut out = String::new();
    for c in &query.comments {
        let _ = writeln!(out, "; {c}");
    }
    let _ = writeln!(out, "; dialect: {}, logic: {logic}", dialect.name());
    let _ = writeln!(
        out,
        "; unsat proves the condition; a model is a counterexample."
    );
    if !r.relaxed.is_empty() {
        let names: Vec<&str> = r.relaxed.iter().copied().collect();
        let _ = writeln!(
            out,
            "; {} over-approximated by fresh variables with sound constraints: unsat is still a proof, sat may be spurious.",
            names.join(", ")
        );
    }
    match dialect {
        Dialect::DReal => {
            let _ = writeln!(
                out,
                "(set-option :precision {})",
                real_literal(&options.dreal_precision)
            );
        }
        // cvc5 prints models only with produce-models; z3 accepts it too.
        Dialect::Z3 | Dialect::Cvc5 => {
            let _ = writeln!(out, "(set-option :produce-models true)");
        }
    }
    let _ = writeln!(out, "(set-logic {logic})");
    for v in &query.variables {
        let _ = writeln!(out, "(declare-fun {} () Real)", symbols.var(v));
    }
    for i in 0..query.coefficients {
        let _ = writeln!(out, "(declare-fun {} () Real)", symbols.coef(i));
    }
    for a in &r.aux {
        let _ = writeln!(out, "(declare-fun {a} () Real)");
    }
    for s in r.side.iter().chain(&asserts) {
        let _ = writeln!(out, "(assert {s})");
    }
    out.push_str("(check-sat)\n(exit)\n");
    out
}

struct Renderer<'a> {
    dialect: Dialect,
    symbols: &'a Symbols,
    aux: Vec<String>,
    side: Vec<String>,
    memo: HashMap<(Func, Vec<String>), String>,
    transcendental: bool,
    relaxed: BTreeSet<&'static str>,
}

fn app(op: &str, args: &[String]) -> String {
    format!("({op} {})", args.join(" "))
}

impl Renderer<'_> {
    fn formula(&mut self, f: &Formula) -> String {
        match f {
            Formula::Atom(l, rel, r) => {
                let (l, r) = (self.term(l), self.term(r));
                match rel {
                    // `distinct` is not in every dialect's arithmetic fragment.
                    Rel::Ne => format!("(not (= {l} {r}))"),
                    _ => app(rel.smt(), &[l, r]),
                }
            }
            Formula::And(xs) if xs.is_empty() => "true".into(),
            Formula::Or(xs) if xs.is_empty() => "false".into(),
            Formula::And(xs) => {
                let parts: Vec<String> = xs.iter().map(|x| self.formula(x)).collect();
                app("and", &parts)
            }
            Formula::Or(xs) => {
                let parts: Vec<String> = xs.iter().map(|x| self.formula(x)).collect();
                app("or", &parts)
            }
            Formula::Not(x) => {
                let inner = self.formula(x);
                app("not", &[inner])
            }
        }
    }

    fn term(&mut self, e: &Expr) -> String {
        match e {
            Expr::Const(q) => real_literal(q),
            Expr::Var(v) => self.symbols.var(v),
            Expr::Coef(i) => self.symbols.coef(*i),
            Expr::Add(xs) => {
                let parts: Vec<String> = xs.iter().map(|x| self.term(x)).collect();
                app("+", &parts)
            }
            Expr::Mul(xs) => {
                let parts: Vec<String> = xs.iter().map(|x| self.term(x)).collect();
                app("*", &parts)
            }
            Expr::Pow(p) => self.power(&p.0, &p.1),
            Expr::Call(f, args) => {
                let args: Vec<String> = args.iter().map(|a| self.term(a)).collect();
                self.function(*f, args)
            }
        }
    }

    /// Powers become products (no `^` in any dialect's polynomial fragment).
    fn power(&mut self, base: &Expr, exponent: &Expr) -> String {
        let b = self.term(base);
        if let Some(n) = exponent.as_const().and_then(as_small_integer) {
            let product = |k: u64| -> String {
                if k == 1 {
                    b.clone()
                } else {
                    app("*", &vec![b.clone(); k as usize])
                }
            };
            if n > 0 {
                return product(n as u64);
            }
            return app("/", &["1.0".to_string(), product(n.unsigned_abs())]);
        }
        if exponent.as_const() == Some(&Rational::new(1.into(), 2.into())) {
            return self.function(Func::Sqrt, vec![b]);
        }
        // General power b^e = exp(e * log(b)) for b > 0.
        let e = self.term(exponent);
        let log = self.function(Func::Log, vec![b]);
        let product = app("*", &[e, log]);
        self.function(Func::Exp, vec![product])
    }

    /// A fresh auxiliary variable, memoised by function and arguments.
    fn fresh(&mut self, f: Func, args: &[String]) -> (String, bool) {
        let key = (f, args.to_vec());
        if let Some(name) = self.memo.get(&key) {
            return (name.clone(), false);
        }
        let name = format!("{}_aux{}", f.name(), self.aux.len());
        self.aux.push(name.clone());
        self.memo.insert(key, name.clone());
        (name, true)
    }

    fn function(&mut self, f: Func, args: Vec<String>) -> String {
        // Long by design: one arm per function of the expression language, each with its
        // dialect's rule.
        use Dialect::*;
        let u = args[0].clone();
        match (self.dialect, f) {
            (_, Func::Sin | Func::Cos | Func::Tan) => {
                self.transcendental = true;
                app(f.name(), &args)
            }
            // dReal has every function of the grammar natively.
            (DReal, _) => app(f.name(), &args),
            (Z3, Func::Atan) => {
                self.transcendental = true;
                app("atan", &args)
            }
            (Cvc5, Func::Atan) => {
                self.transcendental = true;
                app("arctan", &args)
            }
            (Cvc5, Func::Exp) => {
                self.transcendental = true;
                app("exp", &args)
            }
            // |u| exactly, as a case split.
            (Z3 | Cvc5, Func::Abs) => format!("(ite (>= {u} 0.0) {u} (- {u}))"),
            // sqrt(u) = s with s >= 0 and s*s = u wherever u >= 0; where u < 0
            // the square root is undefined and s is left free (a relaxation).
            (Z3 | Cvc5, Func::Sqrt) => {
                let (s, new) = self.fresh(f, &args);
                if new {
                    self.side.push(format!("(>= {s} 0.0)"));
                    self.side
                        .push(format!("(=> (>= {u} 0.0) (= (* {s} {s}) {u}))"));
                }
                s
            }
            // atan2(y, x) by quadrant from the one-argument arc tangent.
            (Z3 | Cvc5, Func::Atan2) => {
                self.transcendental = true;
                let (y, x) = (&args[0], &args[1]);
                let (atan, pi) = if self.dialect == Z3 {
                    ("atan", "pi")
                } else {
                    ("arctan", "real.pi")
                };
                let base = format!("({atan} (/ {y} {x}))");
                format!(
                    "(ite (> {x} 0.0) {base} (ite (< {x} 0.0) (ite (>= {y} 0.0) (+ {base} {pi}) (- {base} {pi})) (ite (> {y} 0.0) (/ {pi} 2.0) (ite (< {y} 0.0) (- (/ {pi} 2.0)) 0.0))))"
                )
            }
            // z3 4.8.12 has no exp: e = exp(u) is over-approximated by
            // e > 0 and e >= 1 + u (true for every real u).
            (Z3, Func::Exp) => {
                let (e, new) = self.fresh(f, &args);
                if new {
                    self.relaxed.insert("exp");
                    self.side.push(format!("(> {e} 0.0)"));
                    self.side.push(format!("(>= {e} (+ 1.0 {u}))"));
                }
                e
            }
            // log: cvc5 defines l = log(u) exactly by exp(l) = u for u > 0;
            // z3 over-approximates with 1 - 1/u <= l <= u - 1 for u > 0.
            (Cvc5, Func::Log) => {
                self.transcendental = true;
                let (l, new) = self.fresh(f, &args);
                if new {
                    self.side
                        .push(format!("(=> (> {u} 0.0) (= (exp {l}) {u}))"));
                }
                l
            }
            (Z3, Func::Log) => {
                let (l, new) = self.fresh(f, &args);
                if new {
                    self.relaxed.insert("log");
                    self.side.push(format!(
                        "(=> (> {u} 0.0) (and (<= {l} (- {u} 1.0)) (>= (* {l} {u}) (- {u} 1.0))))"
                    ));
                }
                l
            }
            // tanh(u) = (exp(2u) - 1) / (exp(2u) + 1) exactly in cvc5.
            (Cvc5, Func::Tanh) => {
                self.transcendental = true;
                let e2 = format!("(exp (* 2.0 {u}))");
                format!("(/ (- {e2} 1.0) (+ {e2} 1.0))")
            }
            // z3: t = tanh(u) over-approximated by -1 < t < 1 and 0 <= t*u <= u*u.
            (Z3, Func::Tanh) => {
                let (t, new) = self.fresh(f, &args);
                if new {
                    self.relaxed.insert("tanh");
                    self.side.push(format!("(< (- 1.0) {t})"));
                    self.side.push(format!("(< {t} 1.0)"));
                    self.side.push(format!("(<= 0.0 (* {t} {u}))"));
                    self.side.push(format!("(<= (* {t} {u}) (* {u} {u}))"));
                }
                t
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::symbolic::rational::rational_from_f64;

    #[test]
    fn literals_follow_dialect_rules() {
        use crate::symbolic::rational::ratio as q;
        assert_eq!(real_literal(&q(2, 1)), "2.0");
        assert_eq!(real_literal(&q(1, 5)), "0.2");
        assert_eq!(real_literal(&q(-1, 1)), "(- 1.0)");
        assert_eq!(real_literal(&q(1, 3)), "(/ 1.0 3.0)");
        assert_eq!(real_literal(&q(-2, 3)), "(- (/ 2.0 3.0))");
        // An f64 coefficient is written as exactly the rational it denotes.
        assert_eq!(
            real_literal(&rational_from_f64(0.1).unwrap()),
            "(/ 3602879701896397.0 36028797018963968.0)"
        );
        assert!(!real_literal(&q(1, 1000)).contains('e'));
    }

    #[test]
    fn symbols_avoid_reserved_words_and_coefficient_clashes() {
        let s = Symbols::new(&["x".into(), "pi".into(), "a0".into()]);
        assert_eq!(s.var("x"), "x");
        assert_eq!(s.var("pi"), "pi_");
        assert_eq!(s.coef(0), "a_0");
    }
}
