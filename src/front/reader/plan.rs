//! The `plans:` section: online safe-planning scenarios (the paper's
//! figure 2). A plan names the trained family problem, a base controller, a
//! list of safe controllers, the start state, sensing error, horizons,
//! obstacles, target, declared symmetries and a random scenario suite.

use super::{Node, Reader};
use crate::ir::{
    Controller, CostWeights, InputLaw, Plan, Problem, Proposals, Reflection, RouteSpec,
    SafeController, ScenarioSpec, SetDef, Symmetries,
};
use crate::symbolic::rational::{Rational, sign};

const PLAN_KEYS: &[&str] = &[
    "description",
    "problem",
    "base",
    "safe",
    "start",
    "sensing",
    "horizon",
    "step",
    "obstacles",
    "target",
    "symmetries",
    "scenarios",
    "proposals",
];
const SAFE_KEYS: &[&str] = &["controller", "reference"];
const SYMMETRY_KEYS: &[&str] = &["shift", "reflect", "period"];
const SCENARIO_KEYS: &[&str] = &[
    "count",
    "seed",
    "obstacles",
    "size",
    "region",
    "clearance",
    "walls",
    "gap",
    "thickness",
];
const PROPOSAL_KEYS: &[&str] = &["inputs", "route", "cost", "lookahead", "attempts"];
const ROUTE_KEYS: &[&str] = &["states", "clearance", "cell", "ahead", "reference"];
const COST_KEYS: &[&str] = &["progress", "clearance", "smoothness"];

impl Reader {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn plans(
        &mut self,
        node: &Node,
        states: &[String],
        inputs: &[String],
        parameters: &[(String, Rational)],
        controllers: &[Controller],
        sets: &[SetDef],
        problems: &[Problem],
    ) -> Vec<Plan> {
        // Long by design: reads every field of a `plans:` entry in source order, each
        // with its own located diagnostic, and checks the fields against each other
        // (sensing against the states, the family against the inputs), so they are read
        // in one place.
        let Some(pf) = self.entries(node, "`plans`") else {
            return Vec::new();
        };
        let set_names: Vec<&str> = sets.iter().map(|s| s.name.as_str()).collect();
        let mut out = Vec::new();
        for (key, k, v) in &pf.entries {
            let what = format!("plan `{key}`");
            let Some(name) = self.identifier(k, "plan name") else {
                continue;
            };
            let Some(f) = self.fields(v, &what, PLAN_KEYS) else {
                continue;
            };
            let problem = self.required(&f, "problem", &what).and_then(|n| {
                let s = self.scalar(n, "a problem name")?;
                let i = problems.iter().position(|p| p.name == s);
                if i.is_none() {
                    self.err(n.span, format!("unknown problem `{s}`"));
                }
                i.map(|i| (i, n.span))
            });
            // The problem must hold every input; the controllers must set them.
            let problem = problem.and_then(|(i, span)| {
                let p = &problems[i];
                let holds = p.controller.is_some_and(|c| {
                    controllers[c]
                        .laws
                        .iter()
                        .all(|l| matches!(l, InputLaw::Constant))
                });
                if !holds || inputs.is_empty() {
                    self.d.error_help(
                        span,
                        format!("problem `{}` must hold every input constant", p.name),
                        "a plan applies piecewise-constant inputs, so its problem's controller lists every input under `constant`",
                    );
                    return None;
                }
                Some(i)
            });
            let controller = |r: &mut Reader, n: &Node| -> Option<usize> {
                let s = r.scalar(n, "a controller name")?;
                let Some(c) = controllers.iter().position(|c| c.name == s) else {
                    if !r.broken_controllers.contains(s) {
                        r.err(n.span, format!("unknown controller `{s}`"));
                    }
                    return None;
                };
                if controllers[c].parametric.iter().any(Option::is_none) {
                    r.d.error_help(
                        n.span,
                        format!("controller `{s}` must give a feedback law for every input"),
                        "a plan evaluates the controller at the current state to choose the held inputs",
                    );
                    return None;
                }
                Some(c)
            };
            let base = self
                .required(&f, "base", &what)
                .and_then(|n| controller(self, n));
            let mut safe = Vec::new();
            let mut safe_ok = true;
            if let Some(n) = f.get("safe") {
                let items: Vec<&Node> = match &n.kind {
                    super::Kind::Seq(items) => items.iter().collect(),
                    _ => vec![n],
                };
                for item in items {
                    let Some(sf) = self.fields(item, "a safe controller", SAFE_KEYS) else {
                        safe_ok = false;
                        continue;
                    };
                    let c = self
                        .required(&sf, "controller", "a safe controller")
                        .and_then(|n| controller(self, n));
                    let mut reference = Vec::new();
                    if let Some(rn) = sf.get("reference")
                        && let Some(rf) = self.entries(rn, "`reference`")
                    {
                        for (pname, pk, pv) in &rf.entries {
                            if !parameters.iter().any(|(q, _)| q == pname) {
                                self.err(pk.span, format!("`{pname}` is not a parameter"));
                                safe_ok = false;
                                continue;
                            }
                            let Some(st) = self.scalar(pv, "a state name") else {
                                safe_ok = false;
                                continue;
                            };
                            match self.state_index(states, st, pv.span) {
                                Some(i) => reference.push((pname.to_string(), i)),
                                None => safe_ok = false,
                            }
                        }
                    }
                    match c {
                        Some(controller) => safe.push(SafeController {
                            controller,
                            reference,
                        }),
                        None => safe_ok = false,
                    }
                }
            }
            let start = self.required(&f, "start", &what).and_then(|n| {
                let vals = self.state_values(n, states, "`start`")?;
                let mut out = vec![None; states.len()];
                for (i, q) in vals {
                    out[i] = Some(q);
                }
                let missing: Vec<&str> = states
                    .iter()
                    .zip(&out)
                    .filter(|(_, v)| v.is_none())
                    .map(|(s, _)| s.as_str())
                    .collect();
                if !missing.is_empty() {
                    self.err(
                        n.span,
                        format!("`start` gives no value for {}", missing.join(", ")),
                    );
                    return None;
                }
                Some(out.into_iter().map(Option::unwrap).collect::<Vec<_>>())
            });
            let mut sensing = Some(vec![Rational::from_integer(0.into()); states.len()]);
            if let Some(n) = f.get("sensing") {
                match self.state_values(n, states, "`sensing`") {
                    Some(vals) => {
                        for (i, q) in vals {
                            if sign(&q) < 0 {
                                self.err(n.span, "sensing errors must not be negative");
                                sensing = None;
                                break;
                            }
                            if let Some(s) = sensing.as_mut() {
                                s[i] = q;
                            }
                        }
                    }
                    None => sensing = None,
                }
            }
            let positive = |r: &mut Reader, key: &str| -> Option<Rational> {
                let n = r.required(&f, key, &what)?;
                let q = r.number(n, &format!("`{key}`"))?;
                if sign(&q) <= 0 {
                    r.err(n.span, format!("`{key}` must be positive, found {q}"));
                    return None;
                }
                Some(q)
            };
            let horizon = positive(self, "horizon");
            let step = positive(self, "step");
            if let (Some(h), Some(s), Some(n)) = (&horizon, &step, f.get("step"))
                && s > h
            {
                self.err(
                    n.span,
                    format!("`step` ({s}) must not exceed `horizon` ({h})"),
                );
            }
            let set = |r: &mut Reader, key: &str| -> Result<Option<usize>, ()> {
                match f.get(key) {
                    Some(n) => r.set_ref(n, &set_names).map(Some).ok_or(()),
                    None => Ok(None),
                }
            };
            let obstacles = set(self, "obstacles");
            let target = set(self, "target");
            let symmetries = match f.get("symmetries") {
                Some(n) => self.symmetries(n, states, inputs),
                None => Some(Symmetries::default()),
            };
            let scenarios = match f.get("scenarios") {
                Some(n) => self.scenario_spec(n, states).map(Some),
                None => Some(None),
            };
            let proposals = match f.get("proposals") {
                Some(n) => self.proposals(n, states, inputs, parameters).map(Some),
                None => Some(None),
            };
            if let (
                Some(problem),
                Some(base),
                true,
                Some(start),
                Some(sensing),
                Some(horizon),
                Some(step),
                Ok(obstacles),
                Ok(target),
                Some(symmetries),
                Some(scenarios),
                Some(proposals),
            ) = (
                problem, base, safe_ok, start, sensing, horizon, step, obstacles, target,
                symmetries, scenarios, proposals,
            ) {
                out.push(Plan {
                    name,
                    problem,
                    base,
                    safe,
                    start,
                    sensing,
                    horizon,
                    step,
                    obstacles,
                    target,
                    symmetries,
                    scenarios,
                    proposals,
                    span: k.span,
                });
            }
        }
        out
    }

    fn symmetries(
        &mut self,
        node: &Node,
        states: &[String],
        inputs: &[String],
    ) -> Option<Symmetries> {
        let f = self.fields(node, "`symmetries`", SYMMETRY_KEYS)?;
        let mut out = Symmetries::default();
        let mut ok = true;
        if let Some(n) = f.get("shift") {
            for item in self.list(n, "`shift`")? {
                let s = self.scalar(item, "a state name")?;
                match self.state_index(states, s, item.span) {
                    Some(i) => out.shift.push(i),
                    None => ok = false,
                }
            }
        }
        if let Some(n) = f.get("reflect") {
            let mut r = Reflection::default();
            for item in self.list(n, "`reflect`")? {
                let s = self.scalar(item, "a state or input name")?;
                if let Some(i) = states.iter().position(|x| x == s) {
                    r.states.push(i);
                } else if let Some(i) = inputs.iter().position(|x| x == s) {
                    r.inputs.push(i);
                } else {
                    self.err(item.span, format!("`{s}` is neither a state nor an input"));
                    ok = false;
                }
            }
            out.reflect = Some(r);
        }
        if let Some(n) = f.get("period")
            && let Some(vals) = self.state_values(n, states, "`period`")
        {
            for (i, q) in vals {
                if sign(&q) <= 0 {
                    self.err(n.span, "periods must be positive");
                    ok = false;
                }
                out.period.push((i, q));
            }
        }
        ok.then_some(out)
    }

    fn scenario_spec(&mut self, node: &Node, states: &[String]) -> Option<ScenarioSpec> {
        let f = self.fields(node, "`scenarios`", SCENARIO_KEYS)?;
        let count = |r: &mut Reader, key: &str, default: u64, max: u64| -> Option<u64> {
            let Some(n) = f.get(key) else {
                return Some(default);
            };
            let q = r.number(n, &format!("`{key}`"))?;
            match crate::symbolic::rational::as_small_integer(&q) {
                Some(v) if v >= 0 && (v as u64) <= max => Some(v as u64),
                _ => {
                    r.err(
                        n.span,
                        format!("`{key}` must be an integer from 0 to {max}, found {q}"),
                    );
                    None
                }
            }
        };
        let n_count = count(self, "count", 100, 100_000);
        let seed = count(self, "seed", 0, u32::MAX as u64);
        let obstacles = count(self, "obstacles", 2, 64);
        let size = match f.get("size") {
            Some(n) => {
                let iv = self.interval(n, "`size`")?;
                if sign(&iv.0) <= 0 {
                    self.err(n.span, "obstacle sizes must be positive");
                    return None;
                }
                Some(iv)
            }
            None => Some((
                Rational::from_integer(1.into()),
                Rational::from_integer(1.into()),
            )),
        };
        let region = self
            .required(&f, "region", "`scenarios`")
            .and_then(|n| self.state_intervals(n, states, "`region`"));
        let clearance = match f.get("clearance") {
            Some(n) => {
                let q = self.number(n, "`clearance`")?;
                if sign(&q) < 0 {
                    self.err(n.span, "`clearance` must not be negative");
                    return None;
                }
                Some(q)
            }
            None => Some(Rational::from_integer(0.into())),
        };
        let walls = count(self, "walls", 0, 16);
        let positive_interval = |r: &mut Reader, key: &str| -> Option<(Rational, Rational)> {
            match f.get(key) {
                Some(n) => {
                    let iv = r.interval(n, &format!("`{key}`"))?;
                    if sign(&iv.0) <= 0 {
                        r.err(n.span, format!("`{key}` must be positive"));
                        return None;
                    }
                    Some(iv)
                }
                None => Some((
                    Rational::from_integer(4.into()),
                    Rational::from_integer(4.into()),
                )),
            }
        };
        let gap = positive_interval(self, "gap");
        let thickness = match f.get("thickness") {
            Some(n) => {
                let q = self.number(n, "`thickness`")?;
                if sign(&q) <= 0 {
                    self.err(n.span, "`thickness` must be positive");
                    return None;
                }
                Some(q)
            }
            None => Some(Rational::new(1.into(), 2.into())),
        };
        let region = region?;
        if walls.is_some_and(|w| w > 0) && region.len() < 2 {
            self.err(
                node.span,
                "walls need a `region` over two states (across the first, spanning the second)",
            );
            return None;
        }
        Some(ScenarioSpec {
            walls: walls? as usize,
            gap: gap?,
            thickness: thickness?,
            count: n_count? as usize,
            seed: seed?,
            obstacles: obstacles? as usize,
            size: size?,
            region,
            clearance: clearance?,
        })
    }

    /// `proposals:`: the fan of candidate inputs, the route, the cost and
    /// the lookahead, each with its default.
    fn proposals(
        &mut self,
        node: &Node,
        states: &[String],
        inputs: &[String],
        parameters: &[(String, Rational)],
    ) -> Option<Proposals> {
        let f = self.fields(node, "`proposals`", PROPOSAL_KEYS)?;
        let mut fan = Vec::new();
        if let Some(n) = f.get("inputs") {
            let e = self.entries(n, "`proposals.inputs`")?;
            for (name, k, v) in &e.entries {
                let Some(i) = inputs.iter().position(|x| x == name) else {
                    self.err(k.span, format!("`{name}` is not an input"));
                    return None;
                };
                let mut values = Vec::new();
                for item in self.list(v, "the values of an input")? {
                    values.push(self.number(item, "an input value")?);
                }
                if values.is_empty() {
                    self.err(v.span, format!("no values for `{name}`"));
                    return None;
                }
                fan.push((i, values));
            }
        }
        let non_negative = |r: &mut Reader, f: &super::Fields<'_>, key: &str, default: i64| {
            let Some(n) = f.get(key) else {
                return Some(Rational::from_integer(default.into()));
            };
            let q = r.number(n, &format!("`{key}`"))?;
            if sign(&q) < 0 {
                r.err(n.span, format!("`{key}` must not be negative, found {q}"));
                return None;
            }
            Some(q)
        };
        let route = match f.get("route") {
            None => None,
            Some(n) => {
                let rf = self.fields(n, "`route`", ROUTE_KEYS)?;
                let sn = self.required(&rf, "states", "`route`")?;
                let names = self.list(sn, "`route.states`")?;
                if names.len() != 2 {
                    self.err(
                        sn.span,
                        "`route.states` names two states (the plane of the route)",
                    );
                    return None;
                }
                let mut idx = Vec::new();
                for item in names {
                    let s = self.scalar(item, "a state name")?;
                    idx.push(self.state_index(states, s, item.span)?);
                }
                let clearance = non_negative(self, &rf, "clearance", 0)?;
                let positive = |r: &mut Reader, key: &str, default: (i64, i64)| {
                    let Some(n) = rf.get(key) else {
                        return Some(Rational::new(default.0.into(), default.1.into()));
                    };
                    let q = r.number(n, &format!("`{key}`"))?;
                    if sign(&q) <= 0 {
                        r.err(n.span, format!("`{key}` must be positive, found {q}"));
                        return None;
                    }
                    Some(q)
                };
                let cell = positive(self, "cell", (1, 4))?;
                let ahead = positive(self, "ahead", (2, 1))?;
                let mut reference = Vec::new();
                if let Some(rn) = rf.get("reference") {
                    let e = self.entries(rn, "`route.reference`")?;
                    for (pname, pk, pv) in &e.entries {
                        if !parameters.iter().any(|(q, _)| q == pname) {
                            self.err(pk.span, format!("`{pname}` is not a parameter"));
                            return None;
                        }
                        let st = self.scalar(pv, "a state name")?;
                        reference.push((pname.to_string(), self.state_index(states, st, pv.span)?));
                    }
                }
                Some(RouteSpec {
                    states: (idx[0], idx[1]),
                    clearance,
                    cell,
                    ahead,
                    reference,
                })
            }
        };
        let cost = match f.get("cost") {
            None => CostWeights {
                progress: Rational::from_integer(1.into()),
                clearance: Rational::from_integer(1.into()),
                smoothness: Rational::new(1.into(), 10.into()),
            },
            Some(n) => {
                let cf = self.fields(n, "`cost`", COST_KEYS)?;
                CostWeights {
                    progress: non_negative(self, &cf, "progress", 1)?,
                    clearance: non_negative(self, &cf, "clearance", 1)?,
                    smoothness: match cf.get("smoothness") {
                        Some(_) => non_negative(self, &cf, "smoothness", 0)?,
                        None => Rational::new(1.into(), 10.into()),
                    },
                }
            }
        };
        let lookahead = match f.get("lookahead") {
            None => true,
            Some(n) => match self.scalar(n, "`lookahead`")? {
                "true" => true,
                "false" => false,
                other => {
                    self.err(
                        n.span,
                        format!("`lookahead` is `true` or `false`, found `{other}`"),
                    );
                    return None;
                }
            },
        };
        let attempts = match f.get("attempts") {
            None => 4,
            Some(n) => {
                let q = self.number(n, "`attempts`")?;
                match crate::symbolic::rational::as_small_integer(&q) {
                    Some(v) if (1..=64).contains(&v) => v as usize,
                    _ => {
                        self.err(
                            n.span,
                            format!("`attempts` must be an integer from 1 to 64, found {q}"),
                        );
                        return None;
                    }
                }
            }
        };
        Some(Proposals {
            fan,
            route,
            cost,
            lookahead,
            attempts,
        })
    }
}
