//! The spec reader: the located YAML tree in, the checked [`crate::ir::Spec`]
//! out, with every name resolved, every number exact, and every mistake
//! reported with its location.
//!
//! The language reference is `spec/README.md`. Reading is in two passes over
//! the located YAML tree: names first (states, inputs, parameters, sets,
//! templates, controllers), then everything that refers to them, so that
//! references are checked regardless of the order of the sections.

use super::diagnostics::{Diagnostic, Diagnostics};
use super::expr::{self as ex, ExprError};
use super::yaml::{self, Kind, Node};
use crate::ir::*;
use crate::symbolic::expr::{self as sx, Expr, Func};
use crate::symbolic::poly;
use crate::symbolic::rational::{Rational, sign, within_spec_magnitude};
use std::collections::{HashMap, HashSet};

mod plan;

/// Reads and checks a spec from its text. On failure returns every
/// diagnostic found, in source order.
pub fn parse_spec(source: &str, file: &str) -> Result<Spec, Vec<Diagnostic>> {
    let root = yaml::parse(source, file).map_err(|d| vec![*d])?;
    let mut r = Reader {
        d: Diagnostics::new(file),
        broken: HashSet::new(),
        broken_controllers: HashSet::new(),
        names: HashMap::new(),
        params: HashMap::new(),
        keep_parameters: false,
        guards: Vec::new(),
        state_positions: HashMap::new(),
        inline_sets: Vec::new(),
    };
    let spec = r.spec(&root);
    match spec {
        Some(s) if !r.d.has_errors() => Ok(s),
        _ => Err(r.d.into_sorted()),
    }
}

/// What a name in an expression refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NameKind {
    State,
    Input,
    Parameter,
}

struct Reader {
    d: Diagnostics,
    /// Sets and templates that failed to read: references to them are not
    /// reported again.
    broken: HashSet<String>,
    /// Controllers that failed to read (a separate namespace from sets and
    /// templates): references to them are not reported again.
    broken_controllers: HashSet<String>,
    names: HashMap<String, NameKind>,
    params: HashMap<String, Rational>,
    /// Lower parameters to variables instead of their values.
    keep_parameters: bool,
    /// Guards collected while lowering expressions (see `ir::Guard`); the
    /// dynamics and the controllers take theirs.
    guards: Vec<Guard>,
    /// Each state's index, for [`Reader::state_index`].
    state_positions: HashMap<String, usize>,
    /// Sets written inline as members of a union, intersection, difference
    /// or complement (named `parent[k]`); they follow the named sets.
    inline_sets: Vec<SetDef>,
}

/// The keys of a mapping, checked for duplicates (and optionally against a
/// list of allowed keys).
struct Fields<'a> {
    entries: Vec<(&'a str, &'a Node, &'a Node)>,
    span: Span,
}

impl<'a> Fields<'a> {
    fn get(&self, key: &str) -> Option<&'a Node> {
        self.entries.iter().find(|e| e.0 == key).map(|e| e.2)
    }

    fn key(&self, key: &str) -> Option<&'a Node> {
        self.entries.iter().find(|e| e.0 == key).map(|e| e.1)
    }
}

const TOP_KEYS: &[&str] = &[
    "system",
    "controllers",
    "sets",
    "templates",
    "problems",
    "plans",
];
const SYSTEM_KEYS: &[&str] = &[
    "name",
    "description",
    "states",
    "inputs",
    "parameters",
    "dynamics",
];
const CONTROLLER_KEYS: &[&str] = &["description", "feedback", "constant"];
const TEMPLATE_KEYS: &[&str] = &["states", "degree"];
const PROBLEM_KEYS: &[&str] = &[
    "description",
    "controller",
    "inputs",
    "domain",
    "initial",
    "unsafe",
    "working_region",
    "initial_in_region",
    "template",
    "mode",
    "horizon",
    "family",
    "certificates",
    "simulation",
];
const SIMULATION_KEYS: &[&str] = &["samples", "seed", "region", "bloat"];
const FAMILY_KEYS: &[&str] = &["center", "width", "inputs"];
const SET_KINDS: &[&str] = &[
    "box",
    "ball",
    "ellipsoid",
    "halfspace",
    "octagon",
    "where",
    "union",
    "intersection",
    "difference",
    "complement",
];

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn closest<'b>(word: &str, options: &[&'b str]) -> Option<&'b str> {
    // A cheap edit-distance suggestion for misspelt keys and names.
    fn distance(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut prev: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut cur = vec![i + 1];
            for (j, cb) in b.iter().enumerate() {
                let cost = usize::from(ca != *cb);
                cur.push((prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1));
            }
            prev = cur;
        }
        prev[b.len()]
    }
    options
        .iter()
        .copied()
        .filter(|o| distance(word, o) <= 2)
        .min_by_key(|o| distance(word, o))
}

impl Reader {
    fn err(&mut self, span: Span, msg: impl Into<String>) {
        self.d.error(span, msg);
    }

    /// The entries of a mapping node; reports non-mappings, non-scalar keys
    /// and duplicate keys.
    fn entries<'a>(&mut self, node: &'a Node, what: &str) -> Option<Fields<'a>> {
        let Kind::Map(items) = &node.kind else {
            if node.is_null() {
                return Some(Fields {
                    entries: Vec::new(),
                    span: node.span,
                });
            }
            self.err(
                node.span,
                format!("{what} must be a mapping, found {}", node.shape()),
            );
            return None;
        };
        let mut seen: HashSet<&str> = HashSet::new();
        let mut entries = Vec::with_capacity(items.len());
        for (k, v) in items {
            let Some(key) = k.as_str() else {
                self.err(k.span, format!("keys in {what} must be plain names"));
                continue;
            };
            if !seen.insert(key) {
                self.err(k.span, format!("duplicate key `{key}` in {what}"));
                continue;
            }
            entries.push((key, k, v));
        }
        Some(Fields {
            entries,
            span: node.span,
        })
    }

    /// Like [`Self::entries`], also rejecting keys outside `allowed`.
    fn fields<'a>(&mut self, node: &'a Node, what: &str, allowed: &[&str]) -> Option<Fields<'a>> {
        let f = self.entries(node, what)?;
        for (key, k, _) in &f.entries {
            if !allowed.contains(key) {
                let help = match closest(key, allowed) {
                    Some(s) => format!(
                        "did you mean `{s}`? expected one of: {}",
                        allowed.join(", ")
                    ),
                    None => format!("expected one of: {}", allowed.join(", ")),
                };
                self.d
                    .error_help(k.span, format!("unknown key `{key}` in {what}"), help);
            }
        }
        Some(f)
    }

    fn required<'a>(&mut self, f: &Fields<'a>, key: &str, what: &str) -> Option<&'a Node> {
        let v = f.get(key);
        if v.is_none() {
            self.err(f.span, format!("missing key `{key}` in {what}"));
        }
        v
    }

    fn list<'a>(&mut self, node: &'a Node, what: &str) -> Option<&'a [Node]> {
        match &node.kind {
            Kind::Seq(items) => Some(items),
            _ if node.is_null() => Some(&[]),
            _ => {
                self.err(
                    node.span,
                    format!("{what} must be a list, found {}", node.shape()),
                );
                None
            }
        }
    }

    fn scalar<'a>(&mut self, node: &'a Node, what: &str) -> Option<&'a str> {
        match &node.kind {
            Kind::Scalar(s, _) if !node.is_null() => Some(s),
            _ => {
                self.err(
                    node.span,
                    format!("{what} must be a scalar, found {}", node.shape()),
                );
                None
            }
        }
    }

    /// A user-chosen identifier (state, set, problem ... name).
    fn identifier(&mut self, node: &Node, what: &str) -> Option<String> {
        let s = self.scalar(node, what)?;
        if !is_identifier(s) {
            self.err(node.span, format!("{what} `{s}` is not a valid name (letters, digits and `_`, not starting with a digit)"));
            return None;
        }
        Some(s.to_string())
    }

    fn expr_error(&mut self, node: &Node, e: ExprError) {
        let span = node.sub_span(e.start, e.end);
        match e.help {
            Some(h) => self.d.error_help(span, e.message, h),
            None => self.d.error(span, e.message),
        }
    }

    /// Parses and lowers an expression scalar with `allowed` name kinds.
    fn expression(&mut self, node: &Node, what: &str, allowed: &[NameKind]) -> Option<Expr> {
        let text = self.scalar(node, what)?.to_string();
        let mut guards = Vec::new();
        let lowered = ex::parse(&text).and_then(|ast| {
            let resolve = |n: &str| -> Result<Expr, String> {
                match self.names.get(n) {
                    Some(k) if allowed.contains(k) => Ok(match k {
                        NameKind::Parameter if self.keep_parameters => sx::var(n),
                        NameKind::Parameter => match self.params.get(n) {
                            Some(q) => sx::constant(q.clone()),
                            None => {
                                return Err(format!(
                                    "parameter `{n}` has no valid value (see its own error)"
                                ));
                            }
                        },
                        _ => sx::var(n),
                    }),
                    Some(NameKind::Parameter) => {
                        Err(format!("parameter `{n}` cannot be used here"))
                    }
                    Some(NameKind::Input) => Err(format!("input `{n}` cannot be used in {what}")),
                    Some(NameKind::State) => Err(format!("state `{n}` cannot be used in {what}")),
                    None if Func::from_name(n).is_some() => {
                        Err(format!("`{n}` is a function; call it as `{n}(...)`"))
                    }
                    None if self.params.is_empty()
                        && !self.names.contains_key(n)
                        && allowed == [NameKind::Parameter] =>
                    {
                        Err(format!("unknown name `{n}` (a constant is expected here)"))
                    }
                    None => Err(format!("unknown variable `{n}`")),
                }
            };
            ex::lower_guarded(&ast, &resolve, &mut guards)
        });
        if !self.keep_parameters {
            for g in guards {
                if !self.guards.contains(&g) {
                    self.guards.push(g);
                }
            }
        }
        match lowered {
            Ok(e) => match ex::size_limit_error(&e) {
                None => Some(e),
                Some(message) => {
                    self.err(node.span, message);
                    None
                }
            },
            Err(e) => {
                self.expr_error(node, e);
                None
            }
        }
    }

    /// A set given by one inequality, `lhs <= rhs` (or `<`, `>=`, `>`), over
    /// states and parameters, normalised to `expr <= 0` (or `< 0`).
    fn inequality(&mut self, node: &Node) -> Option<Shape> {
        let text = self.scalar(node, "an inequality")?.to_string();
        let ops: Vec<(usize, &str)> = ["<=", ">=", "<", ">"]
            .iter()
            .flat_map(|op| text.match_indices(op).collect::<Vec<_>>())
            .collect();
        // `<=` also matches `<` at the same place: keep the longest there.
        let mut at: Vec<(usize, &str)> = Vec::new();
        for (i, op) in ops {
            if !at
                .iter()
                .any(|(j, o)| *j == i || (o.len() == 2 && *j + 1 == i))
            {
                at.push((i, op));
            }
        }
        let [(i, op)] = at[..] else {
            self.d.error_help(
                node.span,
                format!("`{text}` is not one inequality"),
                "write `lhs <= rhs` (or <, >=, >), e.g. `x + y^2 <= 0`",
            );
            return None;
        };
        let side = |from: usize, to: usize| {
            let chars_before = text[..from].chars().count();
            Node {
                kind: yaml::Kind::Scalar(text[from..to].to_string(), yaml::Style::Plain),
                span: node.span,
                text_origin: node
                    .text_origin
                    .map(|(line, col)| (line, col + chars_before)),
            }
        };
        let allowed = [NameKind::State, NameKind::Parameter];
        let lhs = self.expression(&side(0, i), "an inequality", &allowed);
        let rhs = self.expression(&side(i + op.len(), text.len()), "an inequality", &allowed);
        let (lhs, rhs) = (lhs?, rhs?);
        let (expr, strict) = match op {
            "<=" => (sx::sub(lhs, rhs), false),
            "<" => (sx::sub(lhs, rhs), true),
            ">=" => (sx::sub(rhs, lhs), false),
            _ => (sx::sub(rhs, lhs), true),
        };
        Some(Shape::Where {
            expr: sx::expand(&expr),
            strict,
        })
    }

    /// An exact constant: a number or a constant expression over parameters.
    fn number(&mut self, node: &Node, what: &str) -> Option<Rational> {
        if let Some(s) = node.as_str() {
            let lower = s.trim().to_ascii_lowercase();
            let bare = lower.trim_start_matches(['+', '-']);
            if matches!(bare, ".inf" | "inf" | "infinity" | ".nan" | "nan") {
                self.err(node.span, format!("{what} must be finite, found `{s}`"));
                return None;
            }
        }
        let e = self.expression(node, what, &[NameKind::Parameter])?;
        match e.as_const() {
            Some(q) => {
                if !within_spec_magnitude(q) {
                    self.err(
                        node.span,
                        format!("{what} is out of range (magnitude above 1e15)"),
                    );
                    return None;
                }
                Some(q.clone())
            }
            None => {
                self.err(
                    node.span,
                    format!("{what} must be an exact rational constant, found `{e}`"),
                );
                None
            }
        }
    }

    /// A `[lo, hi]` pair with `lo <= hi`.
    fn interval(&mut self, node: &Node, what: &str) -> Option<(Rational, Rational)> {
        let items = self.list(node, what)?;
        if items.len() != 2 {
            self.err(
                node.span,
                format!(
                    "{what} must be a pair [lo, hi], found {} item(s)",
                    items.len()
                ),
            );
            return None;
        }
        let lo = self.number(&items[0], "a lower bound");
        let hi = self.number(&items[1], "an upper bound");
        let (lo, hi) = (lo?, hi?);
        if lo > hi {
            self.err(
                node.span,
                format!("empty interval in {what}: lower bound {lo} exceeds upper bound {hi}"),
            );
            return None;
        }
        Some((lo, hi))
    }

    fn state_index(&mut self, states: &[String], key: &str, span: Span) -> Option<usize> {
        // Indexed once per list, so that reading n states' entries is linear.
        if self.state_positions.len() != states.len()
            || states
                .first()
                .is_some_and(|s| self.state_positions.get(s) != Some(&0))
        {
            self.state_positions = states
                .iter()
                .enumerate()
                .map(|(i, s)| (s.clone(), i))
                .collect();
        }
        let i = self
            .state_positions
            .get(key)
            .copied()
            .filter(|&i| states.get(i).is_some_and(|s| s == key))
            .or_else(|| states.iter().position(|s| s == key));
        if i.is_none() {
            let opts: Vec<&str> = states.iter().map(String::as_str).collect();
            match closest(key, &opts) {
                Some(s) => self.d.error_help(
                    span,
                    format!("unknown state `{key}`"),
                    format!("did you mean `{s}`?"),
                ),
                None => self.d.error_help(
                    span,
                    format!("unknown state `{key}`"),
                    format!("states are: {}", opts.join(", ")),
                ),
            }
        }
        i
    }

    /// `{state: [lo, hi], ...}` with known states and non-empty intervals.
    fn state_intervals(
        &mut self,
        node: &Node,
        states: &[String],
        what: &str,
    ) -> Option<Vec<(usize, Rational, Rational)>> {
        let f = self.entries(node, what)?;
        let mut out = Vec::new();
        let mut ok = true;
        for (key, k, v) in &f.entries {
            let i = self.state_index(states, key, k.span);
            let iv = self.interval(v, &format!("the bounds of `{key}`"));
            match (i, iv) {
                (Some(i), Some((lo, hi))) => out.push((i, lo, hi)),
                _ => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// `{state: number, ...}`.
    fn state_values(
        &mut self,
        node: &Node,
        states: &[String],
        what: &str,
    ) -> Option<Vec<(usize, Rational)>> {
        let f = self.entries(node, what)?;
        let mut out = Vec::new();
        let mut ok = true;
        for (key, k, v) in &f.entries {
            let i = self.state_index(states, key, k.span);
            let q = self.number(v, &format!("the value for `{key}`"));
            match (i, q) {
                (Some(i), Some(q)) => out.push((i, q)),
                _ => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn declare(&mut self, node: &Node, kind: NameKind, what: &str) -> Option<String> {
        let name = self.identifier(node, what)?;
        if Func::from_name(&name).is_some() {
            self.err(
                node.span,
                format!("{what} `{name}` clashes with the function of that name"),
            );
            return None;
        }
        if let Some(prev) = self.names.get(&name) {
            let prev = match prev {
                NameKind::State => "a state",
                NameKind::Input => "an input",
                NameKind::Parameter => "a parameter",
            };
            self.err(
                node.span,
                format!("duplicate name `{name}`: already declared as {prev}"),
            );
            return None;
        }
        self.names.insert(name.clone(), kind);
        Some(name)
    }

    fn spec(&mut self, root: &Node) -> Option<Spec> {
        // Long by design: reads the top-level sections in dependency order (parameters
        // before dynamics, sets before problems), each a call of its own.
        let top = self.fields(root, "the spec", TOP_KEYS)?;
        let system = self.required(&top, "system", "the spec");
        let system = system.and_then(|s| self.fields(s, "`system`", SYSTEM_KEYS));
        let system = system?;
        let name = self
            .required(&system, "name", "`system`")
            .and_then(|n| self.identifier(n, "the system name"));

        // Names: states, inputs, parameters.
        let mut states = Vec::new();
        if let Some(list) = self
            .required(&system, "states", "`system`")
            .and_then(|n| self.list(n, "`states`"))
        {
            for n in list {
                if let Some(s) = self.declare(n, NameKind::State, "state") {
                    states.push(s);
                }
            }
            if list.is_empty() {
                self.err(system.span, "`states` must list at least one state");
            }
        }
        let mut inputs = Vec::new();
        if let Some(list) = system.get("inputs").and_then(|n| self.list(n, "`inputs`")) {
            for n in list {
                if let Some(s) = self.declare(n, NameKind::Input, "input") {
                    inputs.push(s);
                }
            }
        }
        let mut parameters = Vec::new();
        if let Some(pf) = system
            .get("parameters")
            .and_then(|n| self.entries(n, "`parameters`"))
        {
            for (key, k, v) in &pf.entries {
                // Each parameter may use the ones declared before it.
                let value = self.number(v, &format!("parameter `{key}`"));
                if let (Some(name), Some(value)) =
                    (self.declare(k, NameKind::Parameter, "parameter"), value)
                {
                    self.params.insert(name.clone(), value.clone());
                    parameters.push((name, value));
                }
            }
        }

        // Dynamics: one expression per state.
        self.guards.clear();
        let mut dynamics: Vec<Option<Expr>> = vec![None; states.len()];
        let dynamics_key = system.key("dynamics").map(|k| k.span);
        if let Some(df) = self
            .required(&system, "dynamics", "`system`")
            .and_then(|n| self.entries(n, "`dynamics`"))
        {
            for (key, k, v) in &df.entries {
                let Some(i) = self.state_index(&states, key, k.span) else {
                    continue;
                };
                dynamics[i] = self.expression(
                    v,
                    "dynamics",
                    &[NameKind::State, NameKind::Input, NameKind::Parameter],
                );
                if dynamics[i].is_none() {
                    dynamics[i] = Some(sx::int(0)); // already reported; avoid a second "missing" error
                }
            }
            let given: HashSet<&str> = df.entries.iter().map(|e| e.0).collect();
            for (i, s) in states.iter().enumerate() {
                if dynamics[i].is_none() && !given.contains(s.as_str()) {
                    self.err(
                        dynamics_key.unwrap_or(df.span),
                        format!("state `{s}` has no dynamics"),
                    );
                }
            }
        }
        let dynamics: Vec<Expr> = dynamics
            .into_iter()
            .map(|d| d.unwrap_or_else(|| sx::int(0)))
            .collect();
        let guards = std::mem::take(&mut self.guards);

        let controllers = match top.get("controllers") {
            Some(n) => self.controllers(n, &inputs),
            None => Vec::new(),
        };
        let sets = match top.get("sets") {
            Some(n) => self.sets(n, &states),
            None => Vec::new(),
        };
        let templates = match top.get("templates") {
            Some(n) => self.templates(n, &states),
            None => Vec::new(),
        };
        let problems = match top.get("problems") {
            Some(n) => self.problems(n, &states, &inputs, &controllers, &sets, &templates),
            None => Vec::new(),
        };
        let plans = match top.get("plans") {
            Some(n) => self.plans(
                n,
                &states,
                &inputs,
                &parameters,
                &controllers,
                &sets,
                &problems,
            ),
            None => Vec::new(),
        };
        Some(Spec {
            name: name?,
            file: self.d.file().to_string(),
            states,
            inputs,
            parameters,
            dynamics,
            guards,
            controllers,
            sets,
            templates,
            problems,
            plans,
        })
    }

    fn controllers(&mut self, node: &Node, inputs: &[String]) -> Vec<Controller> {
        let Some(cf) = self.entries(node, "`controllers`") else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for (key, k, v) in &cf.entries {
            let Some(name) = self.identifier(k, "controller name") else {
                continue;
            };
            let errors_before = self.d.len();
            let Some(f) = self.fields(v, &format!("controller `{key}`"), CONTROLLER_KEYS) else {
                self.broken_controllers.insert(name);
                continue;
            };
            let mut laws: Vec<Option<InputLaw>> = vec![None; inputs.len()];
            self.guards.clear();
            let mut parametric: Vec<Option<Expr>> = vec![None; inputs.len()];
            let mut assign = |r: &mut Reader, input: &str, span: Span, law: InputLaw| match inputs
                .iter()
                .position(|i| i == input)
            {
                None => r.err(span, format!("`{input}` is not an input of the system")),
                Some(i) if laws[i].is_some() => r.err(
                    span,
                    format!("input `{input}` is given twice in controller `{key}`"),
                ),
                Some(i) => laws[i] = Some(law),
            };
            if let Some(fb) = f
                .get("feedback")
                .and_then(|n| self.entries(n, "`feedback`"))
            {
                for (input, ik, iv) in &fb.entries {
                    let law = self.expression(
                        iv,
                        "a feedback law",
                        &[NameKind::State, NameKind::Parameter],
                    );
                    if let Some(law) = law {
                        self.keep_parameters = true;
                        let kept = self.expression(
                            iv,
                            "a feedback law",
                            &[NameKind::State, NameKind::Parameter],
                        );
                        self.keep_parameters = false;
                        if let (Some(i), Some(kept)) =
                            (inputs.iter().position(|x| x == input), kept)
                        {
                            parametric[i] = Some(kept);
                        }
                        assign(self, input, ik.span, InputLaw::Feedback(law));
                    }
                }
            }
            if let Some(list) = f.get("constant").and_then(|n| self.list(n, "`constant`")) {
                for item in list {
                    if let Some(input) = self.scalar(item, "an input name") {
                        assign(self, input, item.span, InputLaw::Constant);
                    }
                }
            }
            let missing: Vec<&str> = inputs
                .iter()
                .zip(&laws)
                .filter(|(_, l)| l.is_none())
                .map(|(i, _)| i.as_str())
                .collect();
            if !missing.is_empty() {
                // A law that failed to read has its own error already.
                if self.d.len() == errors_before {
                    self.d.error_help(
                        k.span,
                        format!(
                            "controller `{key}` does not set input(s) {}",
                            missing.join(", ")
                        ),
                        "give each input a `feedback` law or list it under `constant`",
                    );
                }
                self.broken_controllers.insert(name);
                continue;
            }
            out.push(Controller {
                name,
                laws: laws.into_iter().map(Option::unwrap).collect(),
                parametric,
                guards: std::mem::take(&mut self.guards),
            });
        }
        out
    }

    fn templates(&mut self, node: &Node, states: &[String]) -> Vec<Template> {
        let Some(tf) = self.entries(node, "`templates`") else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for (key, k, v) in &tf.entries {
            let Some(name) = self.identifier(k, "template name") else {
                continue;
            };
            let Some(f) = self.fields(v, &format!("template `{key}`"), TEMPLATE_KEYS) else {
                continue;
            };
            let mut over = Vec::new();
            let mut ok = true;
            match f.get("states") {
                Some(n) => {
                    if let Some(list) = self.list(n, "`states`") {
                        for item in list {
                            let Some(s) = self.scalar(item, "a state name") else {
                                ok = false;
                                continue;
                            };
                            match self.state_index(states, s, item.span) {
                                Some(i) if over.contains(&i) => {
                                    self.err(item.span, format!("state `{s}` listed twice"));
                                    ok = false;
                                }
                                Some(i) => over.push(i),
                                None => ok = false,
                            }
                        }
                        if list.is_empty() {
                            self.err(n.span, "a template needs at least one state");
                            ok = false;
                        }
                    } else {
                        ok = false;
                    }
                }
                None => over = (0..states.len()).collect(),
            }
            let degree = self
                .required(&f, "degree", &format!("template `{key}`"))
                .and_then(|n| {
                    let q = self.number(n, "the degree")?;
                    match crate::symbolic::rational::as_small_integer(&q) {
                        Some(d) if (1..=12).contains(&d) => Some(d as u32),
                        _ => {
                            self.err(
                                n.span,
                                format!("the degree must be an integer from 1 to 12, found {q}"),
                            );
                            None
                        }
                    }
                });
            let (Some(degree), true) = (degree, ok) else {
                self.broken.insert(name);
                continue;
            };
            let terms = poly::basis_size(over.len(), degree);
            if terms > MAX_TEMPLATE_TERMS {
                self.err(
                    v.span,
                    format!(
                        "template `{key}` would have {terms} monomials (limit {MAX_TEMPLATE_TERMS})"
                    ),
                );
                self.broken.insert(name);
                continue;
            }
            out.push(Template::new(&name, over, degree));
        }
        out
    }

    fn sets(&mut self, node: &Node, states: &[String]) -> Vec<SetDef> {
        let Some(sf) = self.entries(node, "`sets`") else {
            return Vec::new();
        };
        // Names first, so sets may refer to sets defined later. Inline
        // members are numbered after them.
        let names: Vec<&str> = sf.entries.iter().map(|e| e.0).collect();
        self.inline_sets.clear();
        let mut out = Vec::new();
        for (key, k, v) in &sf.entries {
            let Some(name) = self.identifier(k, "set name") else {
                continue;
            };
            match self.shape(v, key, states, &names) {
                Some(shape) => out.push(SetDef {
                    name,
                    shape,
                    span: k.span,
                }),
                None => {
                    self.broken.insert(name);
                }
            }
        }
        if out.len() != sf.entries.len() {
            return out; // references may point at sets that failed; already reported
        }
        out.append(&mut self.inline_sets);
        // Reject cycles through union/intersection/difference.
        for i in 0..out.len() {
            if reaches(&out, i, i, &mut vec![false; out.len()]) {
                let span = out[i].span;
                let name = out[i].name.clone();
                self.err(span, format!("set `{name}` refers to itself"));
            }
        }
        out
    }

    /// Member `k` (from 1) of the set `parent`: a set name, or a set written
    /// inline (a mapping), which becomes the set `parent[k]`.
    fn member(
        &mut self,
        node: &Node,
        parent: &str,
        k: usize,
        states: &[String],
        names: &[&str],
    ) -> Option<usize> {
        if let Kind::Seq(_) = node.kind {
            self.err(
                node.span,
                format!("member {k} of set `{parent}` must be a set name or a set, found a list"),
            );
            return None;
        }
        if !matches!(node.kind, Kind::Map(_)) {
            return self.set_ref(node, names);
        }
        let name = format!("{parent}[{k}]");
        let shape = self.shape(node, &name, states, names)?;
        self.inline_sets.push(SetDef {
            name,
            shape,
            span: node.span,
        });
        Some(names.len() + self.inline_sets.len() - 1)
    }

    fn set_ref(&mut self, node: &Node, names: &[&str]) -> Option<usize> {
        let s = self.scalar(node, "a set name")?;
        let i = names.iter().position(|n| *n == s);
        if i.is_none() && !self.broken.contains(s) {
            match closest(s, names) {
                Some(c) => self.d.error_help(
                    node.span,
                    format!("unknown set `{s}`"),
                    format!("did you mean `{c}`?"),
                ),
                None => self.err(node.span, format!("unknown set `{s}`")),
            }
        }
        i
    }

    fn shape(
        &mut self,
        node: &Node,
        name: &str,
        states: &[String],
        names: &[&str],
    ) -> Option<Shape> {
        // Long by design: one arm per set kind of the spec language; each arm is short
        // and reads that kind's fields.
        let what = format!("set `{name}`");
        let f = self.entries(node, &what)?;
        if f.entries.is_empty() {
            self.d.error_help(
                node.span,
                format!("{what} is empty"),
                format!("give one of: {}", SET_KINDS.join(", ")),
            );
            return None;
        }
        let (kind, kn, body) = f.entries[0];
        let allowed_extra: &[&str] = if kind == "complement" {
            &["within"]
        } else {
            &[]
        };
        for (key, k, _) in &f.entries[1..] {
            if !allowed_extra.contains(key) {
                self.err(
                    k.span,
                    format!("unexpected key `{key}` in {what}: a set has exactly one kind"),
                );
            }
        }
        match kind {
            "box" => {
                let bounds = self.state_intervals(body, states, "a box")?;
                if bounds.is_empty() {
                    self.err(body.span, "a box must bound at least one state");
                    return None;
                }
                Some(Shape::Box(bounds))
            }
            "ball" | "ellipsoid" => {
                let keys: &[&str] = if kind == "ball" {
                    &["center", "radius"]
                } else {
                    &["center", "radii"]
                };
                let shape = with_article(kind);
                let bf = self.fields(body, &shape, keys)?;
                let center = self
                    .required(&bf, "center", &shape)
                    .and_then(|n| self.state_values(n, states, "the center"));
                if kind == "ball" {
                    let radius = self.required(&bf, "radius", &shape).and_then(|n| {
                        let r = self.number(n, "the radius")?;
                        if sign(&r) <= 0 {
                            self.err(n.span, "the radius must be positive");
                            return None;
                        }
                        Some(r)
                    });
                    let center = center?;
                    if center.is_empty() {
                        self.err(
                            body.span,
                            "a ball needs a centre coordinate for at least one state",
                        );
                        return None;
                    }
                    Some(Shape::Ball {
                        center,
                        radius: radius?,
                    })
                } else {
                    let radii = self
                        .required(&bf, "radii", &shape)
                        .and_then(|n| self.state_values(n, states, "the radii"));
                    let (center, radii) = (center?, radii?);
                    let mut rs = Vec::new();
                    for (i, _) in &center {
                        match radii.iter().find(|r| r.0 == *i) {
                            Some((_, r)) if sign(r) > 0 => rs.push(r.clone()),
                            Some(_) => {
                                self.err(
                                    body.span,
                                    format!("radius for `{}` must be positive", states[*i]),
                                );
                                return None;
                            }
                            None => {
                                self.err(body.span, format!("missing radius for `{}`", states[*i]));
                                return None;
                            }
                        }
                    }
                    if radii.len() != center.len() || center.is_empty() {
                        self.err(
                            body.span,
                            "an ellipsoid needs the same states in `center` and `radii`",
                        );
                        return None;
                    }
                    Some(Shape::Ellipsoid { center, radii: rs })
                }
            }
            "halfspace" => {
                let hf = self.fields(body, "a halfspace", &["normal", "bound"])?;
                let normal = self
                    .required(&hf, "normal", "a halfspace")
                    .and_then(|n| self.state_values(n, states, "the normal"));
                let bound = self
                    .required(&hf, "bound", "a halfspace")
                    .and_then(|n| self.number(n, "the bound"));
                let normal = normal?;
                if normal.iter().all(|(_, q)| sign(q) == 0) {
                    self.err(body.span, "the normal of a halfspace must not be zero");
                    return None;
                }
                Some(Shape::Halfspace {
                    normal,
                    bound: bound?,
                })
            }
            "where" => self.inequality(body),
            "octagon" => {
                let of = self.entries(body, "an octagon")?;
                let mut rows = Vec::new();
                let mut ok = true;
                for (key, k, v) in &of.entries {
                    let terms = self.octagon_form(k, key, states);
                    let iv = self.interval(v, &format!("the bounds of `{key}`"));
                    match (terms, iv) {
                        (Some(terms), Some((lo, hi))) => rows.push(OctagonRow { terms, lo, hi }),
                        _ => ok = false,
                    }
                }
                if rows.is_empty() && ok {
                    self.err(body.span, "an octagon needs at least one bounded form");
                }
                (ok && !rows.is_empty()).then_some(Shape::Octagon(rows))
            }
            "union" | "intersection" => {
                let items = self.list(body, &with_article(kind))?;
                if items.is_empty() {
                    self.err(
                        body.span,
                        format!("{} needs at least one set", with_article(kind)),
                    );
                    return None;
                }
                let refs: Vec<Option<usize>> = items
                    .iter()
                    .enumerate()
                    .map(|(k, n)| self.member(n, name, k + 1, states, names))
                    .collect();
                let refs: Option<Vec<usize>> = refs.into_iter().collect();
                let refs = refs?;
                Some(if kind == "union" {
                    Shape::Union(refs)
                } else {
                    Shape::Intersection(refs)
                })
            }
            "difference" => {
                let items = self.list(body, "a difference")?;
                if items.len() != 2 {
                    self.err(
                        body.span,
                        "a difference is written [A, B] and means A minus B",
                    );
                    return None;
                }
                let (a, b) = (
                    self.member(&items[0], name, 1, states, names),
                    self.member(&items[1], name, 2, states, names),
                );
                Some(Shape::Difference(a?, b?))
            }
            "complement" => {
                let a = self.member(body, name, 1, states, names);
                let within = match f.get("within") {
                    Some(n) => self.member(n, name, 2, states, names),
                    None => {
                        self.d.error_help(
                            node.span,
                            "a complement needs `within`",
                            "write `complement: A` and `within: D` for D minus A",
                        );
                        None
                    }
                };
                Some(Shape::Difference(within?, a?))
            }
            other => {
                let help = match closest(other, SET_KINDS) {
                    Some(s) => format!(
                        "did you mean `{s}`? set kinds are: {}",
                        SET_KINDS.join(", ")
                    ),
                    None => format!("set kinds are: {}", SET_KINDS.join(", ")),
                };
                self.d
                    .error_help(kn.span, format!("unknown set kind `{other}`"), help);
                None
            }
        }
    }

    /// An octagon row's linear form: `x`, `-x`, `x + y`, `x - y`, `-x - y`.
    fn octagon_form(
        &mut self,
        key_node: &Node,
        key: &str,
        states: &[String],
    ) -> Option<Vec<(usize, i8)>> {
        let e = self.expression(key_node, "an octagon form", &[NameKind::State])?;
        let names: Vec<&str> = states.iter().map(String::as_str).collect();
        let bad = |r: &mut Reader| {
            r.d.error_help(
                key_node.span,
                format!("`{key}` is not an octagon form"),
                "octagon forms are ±x or ±x ± y for states x and y, with unit coefficients",
            );
            None
        };
        let Some(terms) = poly::to_polynomial(&e, &names) else {
            return bad(self);
        };
        if terms.is_empty() || terms.len() > 2 {
            return bad(self);
        }
        let mut out = Vec::new();
        for (exps, c) in &terms {
            let degree: u32 = exps.iter().sum();
            let unit = c.numer().magnitude() == c.denom().magnitude()
                && c.denom().magnitude() == &1u32.into();
            if degree != 1 || !unit {
                return bad(self);
            }
            let i = exps.iter().position(|&x| x == 1).unwrap();
            out.push((i, if sign(c) > 0 { 1 } else { -1 }));
        }
        Some(out)
    }

    #[allow(clippy::too_many_arguments)]
    fn problems(
        &mut self,
        node: &Node,
        states: &[String],
        inputs: &[String],
        controllers: &[Controller],
        sets: &[SetDef],
        templates: &[Template],
    ) -> Vec<Problem> {
        // Long by design: reads every field of a problem in source order, each with its
        // own located diagnostic; later fields are checked against earlier ones.
        let Some(pf) = self.entries(node, "`problems`") else {
            return Vec::new();
        };
        let set_names: Vec<&str> = sets.iter().map(|s| s.name.as_str()).collect();
        let mut out = Vec::new();
        for (key, k, v) in &pf.entries {
            let what = format!("problem `{key}`");
            let Some(name) = self.identifier(k, "problem name") else {
                continue;
            };
            let Some(f) = self.fields(v, &what, PROBLEM_KEYS) else {
                continue;
            };
            let set_field =
                |r: &mut Reader, field: &str, required: bool| -> Result<Option<usize>, ()> {
                    match f.get(field) {
                        Some(n) => r.set_ref(n, &set_names).map(Some).ok_or(()),
                        None if required => {
                            r.err(f.span, format!("missing key `{field}` in {what}"));
                            Err(())
                        }
                        None => Ok(None),
                    }
                };
            let domain = set_field(self, "domain", true);
            let initial = set_field(self, "initial", true);
            let unsafe_set = set_field(self, "unsafe", false);
            let working_region = set_field(self, "working_region", false);
            let template = self.required(&f, "template", &what).and_then(|n| {
                let s = self.scalar(n, "a template name")?;
                let i = templates.iter().position(|t| t.name == s);
                if i.is_none() && !self.broken.contains(s) {
                    self.err(n.span, format!("unknown template `{s}`"));
                }
                i
            });
            let mode = match f.get("mode") {
                None => Some(Mode::WorkingRegion),
                Some(n) => match self.scalar(n, "the mode") {
                    Some("working-region") => Some(Mode::WorkingRegion),
                    Some("closed") => Some(Mode::Closed),
                    Some(other) => {
                        self.d.error_help(
                            n.span,
                            format!("unknown mode `{other}`"),
                            "modes are `working-region` and `closed`",
                        );
                        None
                    }
                    None => None,
                },
            };
            let initial_in_region = match f.get("initial_in_region") {
                None => Some(Containment::Required),
                Some(n) => match self.scalar(n, "`initial_in_region`") {
                    Some("required") => Some(Containment::Required),
                    Some("optional") if mode == Some(Mode::Closed) => {
                        self.d.error_help(
                            n.span,
                            "closed mode needs X0 inside the working region",
                            "closed mode's invariant {B <= 0} ∩ Xb holds X0 only if Xb does; use `working-region` mode or drop `initial_in_region: optional`",
                        );
                        None
                    }
                    Some("optional") => Some(Containment::Optional),
                    Some(other) => {
                        self.d.error_help(
                            n.span,
                            format!("unknown value `{other}` for `initial_in_region`"),
                            "`required` (the default: the certificate shows X0 ⊆ Xb) or `optional` (FOSSIL's statement: trajectories from X0 outside Xb are not covered)",
                        );
                        None
                    }
                    None => None,
                },
            };
            let controller = match f.get("controller") {
                Some(n) => self.scalar(n, "a controller name").and_then(|s| {
                    let i = controllers.iter().position(|c| c.name == s);
                    if i.is_none() && !self.broken_controllers.contains(s) {
                        self.err(n.span, format!("unknown controller `{s}`"));
                    }
                    i.map(Some)
                }),
                None if !inputs.is_empty() => {
                    self.d.error_help(
                        f.span,
                        format!(
                            "{what} needs a `controller`: the system has inputs ({})",
                            inputs.join(", ")
                        ),
                        "add `controller: NAME` naming one of `controllers`",
                    );
                    None
                }
                None => Some(None),
            };
            let mut input_values: Vec<Option<Rational>> = vec![None; inputs.len()];
            let mut input_ranges: Vec<Option<(Rational, Rational)>> = vec![None; inputs.len()];
            if let (Some(n), Some(c)) = (f.get("inputs"), controller)
                && let Some(iv) = self.entries(n, "`inputs`")
            {
                {
                    for (input, ik, ival) in &iv.entries {
                        match inputs.iter().position(|i| i == input) {
                            None => self
                                .err(ik.span, format!("`{input}` is not an input of the system")),
                            Some(i) => {
                                let held = c
                                    .map(|c| controllers[c].laws[i] == InputLaw::Constant)
                                    .unwrap_or(false);
                                if !held {
                                    self.err(ik.span, format!("input `{input}` is not held constant by the problem's controller"));
                                } else if matches!(ival.kind, Kind::Seq(_)) {
                                    // A constant known only to lie in `[lo, hi]`.
                                    input_ranges[i] =
                                        self.interval(ival, &format!("the range of `{input}`"));
                                } else {
                                    input_values[i] =
                                        self.number(ival, &format!("the value of `{input}`"));
                                }
                            }
                        }
                    }
                }
            }
            let horizon = f.get("horizon").and_then(|n| {
                let h = self.number(n, "the horizon")?;
                if sign(&h) <= 0 {
                    self.err(n.span, "the horizon must be positive");
                    return None;
                }
                Some(h)
            });
            let family = f.get("family").and_then(|n| {
                self.family(
                    n,
                    states,
                    inputs,
                    controller.flatten().map(|c| &controllers[c]),
                )
            });
            let simulation = match f.get("simulation") {
                Some(n) => self.simulation(n),
                None => Some(SimulationSpec::default()),
            };
            let certificates = match (f.get("certificates"), template) {
                (Some(n), Some(t)) => self.certificates(n, &templates[t], states),
                _ => Vec::new(),
            };
            let (Ok(domain), Ok(initial), Ok(unsafe_set), Ok(working_region)) =
                (domain, initial, unsafe_set, working_region)
            else {
                continue;
            };
            let (
                Some(domain),
                Some(initial),
                Some(template),
                Some(mode),
                Some(controller),
                Some(simulation),
                Some(initial_in_region),
            ) = (
                domain,
                initial,
                template,
                mode,
                controller,
                simulation,
                initial_in_region,
            )
            else {
                continue;
            };
            let region = working_region.unwrap_or(domain);
            if mode == Mode::Closed && !sets[region].shape.is_basic_convex(sets) {
                let span = f
                    .get("working_region")
                    .or(f.get("domain"))
                    .map(|n| n.span)
                    .unwrap_or(f.span);
                self.d.error_help(
                    span,
                    format!(
                        "closed mode needs a convex working region, but `{}` is not",
                        sets[region].name
                    ),
                    "use a box, octagon, halfspace, ball, ellipsoid or an intersection of those",
                );
                continue;
            }
            out.push(Problem {
                name,
                span: k.span,
                controller,
                input_values,
                input_ranges,
                domain,
                initial,
                unsafe_set,
                working_region,
                template,
                mode,
                horizon,
                family,
                certificates,
                simulation,
                time: None,
                initial_in_region,
            });
        }
        out
    }

    fn simulation(&mut self, node: &Node) -> Option<SimulationSpec> {
        let f = self.fields(node, "`simulation`", SIMULATION_KEYS)?;
        let mut out = SimulationSpec::default();
        let count = |r: &mut Reader, key: &str, max: u64| -> Option<Option<u64>> {
            let Some(n) = f.get(key) else {
                return Some(None);
            };
            let q = r.number(n, &format!("`{key}`"))?;
            match crate::symbolic::rational::as_small_integer(&q) {
                Some(v) if v >= 0 && (v as u64) <= max => Some(Some(v as u64)),
                _ => {
                    r.err(
                        n.span,
                        format!("`{key}` must be an integer from 0 to {max}, found {q}"),
                    );
                    None
                }
            }
        };
        out.samples = count(self, "samples", 1_000_000)?.map(|v| v as usize);
        out.seed = count(self, "seed", u32::MAX as u64)?;
        if let Some(n) = f.get("region") {
            match self.scalar(n, "the region kind")? {
                "octagon" => {}
                "box" => out.box_region = true,
                other => {
                    self.err(
                        n.span,
                        format!("unknown region kind `{other}` (expected `octagon` or `box`)"),
                    );
                    return None;
                }
            }
        }
        if let Some(n) = f.get("bloat") {
            let bf = self.fields(n, "`bloat`", &["absolute", "relative"])?;
            if bf.entries.len() != 1 {
                self.err(
                    n.span,
                    "`bloat` takes exactly one of `absolute` or `relative`",
                );
                return None;
            }
            let (kind, _, list) = bf.entries[0];
            let items = self.list(list, "the bloat values")?;
            let values: Option<Vec<Rational>> = items
                .iter()
                .map(|i| self.number(i, "a bloat value"))
                .collect();
            let values = values?;
            if values.is_empty()
                || values.iter().any(|v| sign(v) < 0)
                || values.windows(2).any(|w| w[0] >= w[1])
            {
                self.err(
                    list.span,
                    "bloat values must be non-negative and strictly increasing",
                );
                return None;
            }
            out.bloat = Some(BloatSpec {
                relative: kind == "relative",
                epsilons: values,
            });
        }
        Some(out)
    }

    fn family(
        &mut self,
        node: &Node,
        states: &[String],
        inputs: &[String],
        controller: Option<&Controller>,
    ) -> Option<Family> {
        let f = self.fields(node, "`family`", FAMILY_KEYS)?;
        let mut fam = Family::default();
        if let Some(n) = f.get("center") {
            fam.center = self.state_intervals(n, states, "`center`")?;
        }
        if let Some(n) = f.get("width") {
            fam.width = self.state_intervals(n, states, "`width`")?;
            for (i, lo, _) in &fam.width {
                if sign(lo) < 0 {
                    self.err(
                        n.span,
                        format!("the width of `{}` must not be negative", states[*i]),
                    );
                    return None;
                }
            }
        }
        if let Some(n) = f.get("inputs") {
            let g = self.entries(n, "`inputs`")?;
            for (input, ik, iv) in &g.entries {
                let Some(i) = inputs.iter().position(|x| x == input) else {
                    self.err(ik.span, format!("`{input}` is not an input of the system"));
                    continue;
                };
                if controller.is_none_or(|c| c.laws[i] != InputLaw::Constant) {
                    self.err(
                        ik.span,
                        format!("input `{input}` is not held constant by the problem's controller"),
                    );
                    continue;
                }
                if let Some((lo, hi)) = self.interval(iv, &format!("the range of `{input}`")) {
                    fam.inputs.push((i, lo, hi));
                }
            }
        }
        Some(fam)
    }

    fn certificates(
        &mut self,
        node: &Node,
        template: &Template,
        states: &[String],
    ) -> Vec<Certificate> {
        let Some(cf) = self.entries(node, "`certificates`") else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for (key, k, v) in &cf.entries {
            let Some(name) = self.identifier(k, "certificate name") else {
                continue;
            };
            if name == crate::ir::TEMPLATE_DIR {
                self.err(k.span, format!("`{name}` is reserved for the template's own queries; choose another certificate name"));
                continue;
            }
            let coefficients = match &v.kind {
                Kind::Seq(items) => {
                    if items.len() != template.basis.len() {
                        self.d.error_help(
                            v.span,
                            format!(
                                "certificate `{key}` has {} coefficients, but template `{}` has {}",
                                items.len(),
                                template.name,
                                template.basis.len()
                            ),
                            format!("the basis is: {}", template.basis_names(states).join(", ")),
                        );
                        continue;
                    }
                    let cs: Vec<Option<Rational>> = items
                        .iter()
                        .map(|n| self.number(n, "a coefficient"))
                        .collect();
                    match cs.into_iter().collect::<Option<Vec<_>>>() {
                        Some(c) => c,
                        None => continue,
                    }
                }
                Kind::Scalar(..) => {
                    let Some(e) = self.expression(
                        v,
                        "a certificate",
                        &[NameKind::State, NameKind::Parameter],
                    ) else {
                        continue;
                    };
                    match template.coefficients_of(&e, states) {
                        Ok(c) => c,
                        Err(msg) => {
                            self.err(v.span, format!("certificate `{key}`: {msg}"));
                            continue;
                        }
                    }
                }
                Kind::Map(_) => {
                    self.err(v.span, format!("certificate `{key}` must be a list of coefficients or a polynomial expression"));
                    continue;
                }
            };
            out.push(Certificate { name, coefficients });
        }
        out
    }
}

fn reaches(sets: &[SetDef], from: usize, target: usize, seen: &mut Vec<bool>) -> bool {
    let children: Vec<usize> = match &sets[from].shape {
        Shape::Union(xs) | Shape::Intersection(xs) => xs.clone(),
        Shape::Difference(a, b) => vec![*a, *b],
        _ => Vec::new(),
    };
    for c in children {
        if c == target {
            return true;
        }
        if !seen[c] {
            seen[c] = true;
            if reaches(sets, c, target, seen) {
                return true;
            }
        }
    }
    false
}

/// Renders diagnostics against the source text, one after another.
pub fn render_diagnostics(diagnostics: &[Diagnostic], source: &str) -> String {
    // The source's lines once, not once per diagnostic.
    let lines: Vec<&str> = source.lines().collect();
    diagnostics
        .iter()
        .map(|d| d.render_line(lines.get(d.line.saturating_sub(1)).copied()))
        .collect::<Vec<_>>()
        .join("\n")
}

/// `kind` with its indefinite article ("an ellipsoid", "a ball"), for the
/// messages that name a set's shape.
fn with_article(kind: &str) -> String {
    let vowel = kind.starts_with(['a', 'e', 'i', 'o', 'u']);
    format!("{} {kind}", if vowel { "an" } else { "a" })
}
