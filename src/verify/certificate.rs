//! The certificate record: one typed format written by `synth --json`,
//! dataset lines and certify, and read by `verify --certificate`,
//! `verify --dataset`, training and resumption. It holds the coefficients
//! and the instance they were proved on (initial box, held inputs, working
//! region, mode), plus how they were found.
//!
//! Fields are declared in alphabetical order: serialized directly (dataset
//! lines) or through `serde_json::Value` (command output), a record prints
//! its keys in the same order, so files stay byte-stable. Every field a
//! hand-written file may leave out is optional; older files load.

use crate::ir::{Mode, Problem, Shape, Spec};
use crate::symbolic::rational::{Rational, rational_from_f64};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A number as a certificate file writes it: a JSON number (exactly the
/// double it denotes) or a string in the spec grammar (`"1/3"`, `"0.2"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Number {
    /// A JSON number.
    Float(f64),
    /// An exact number in the spec grammar.
    Text(String),
}

impl From<f64> for Number {
    fn from(v: f64) -> Number {
        Number::Float(v)
    }
}

/// Why a certificate record was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// Not JSON, or JSON that is not a record: located in the text.
    #[error("{what}:{line}:{column}: {message}")]
    Syntax {
        /// The source (a path).
        what: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong there.
        message: String,
    },
    /// A record that does not fit the spec's problem.
    #[error("{what}: {message}")]
    Content {
        /// The source (a path).
        what: String,
        /// What does not fit.
        message: String,
    },
}

fn bad(what: &str, message: impl Into<String>) -> RecordError {
    RecordError::Content {
        what: what.to_string(),
        message: message.into(),
    }
}

impl Number {
    /// `q` written exactly: a JSON number when `q` is a double (every
    /// double prints and reads back as itself), else its exact text
    /// (`"3/5"`), so that no bound of a set is rounded.
    pub fn exact_of(q: &Rational) -> Number {
        let v = crate::symbolic::rational::to_f64(q);
        match rational_from_f64(v) {
            Some(r) if &r == q => Number::Float(v),
            _ => Number::Text(q.to_string()),
        }
    }

    /// The box `b` (bounds in the order of `states`) as a record writes
    /// it, per state name, each bound written exactly.
    pub fn exact_box(
        states: &[String],
        b: &[(Rational, Rational)],
    ) -> BTreeMap<String, (Number, Number)> {
        states
            .iter()
            .zip(b)
            .map(|(n, (lo, hi))| (n.clone(), (Number::exact_of(lo), Number::exact_of(hi))))
            .collect()
    }

    /// The exact value; `what` names the source in messages.
    pub fn exact(&self, what: &str) -> Result<Rational, RecordError> {
        match self {
            Number::Float(v) => rational_from_f64(*v)
                .ok_or_else(|| bad(what, format!("`{v}` is not a finite number"))),
            Number::Text(s) => crate::front::expr::parse_free(s)
                .ok()
                .and_then(|e| e.as_const().cloned())
                .ok_or_else(|| bad(what, format!("`{s}` is not an exact number"))),
        }
    }

    /// The value as a double (NaN for text that is not an exact number).
    pub fn to_f64(&self) -> f64 {
        match self {
            Number::Float(v) => *v,
            Number::Text(_) => self
                .exact("")
                .map(|q| crate::symbolic::rational::to_f64(&q))
                .unwrap_or(f64::NAN),
        }
    }
}

/// The certificate proper: `B(x) = Σ coefficients[i] · monomials[i]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CertificateBody {
    /// Coefficients in the template's basis order.
    pub coefficients: Vec<Number>,
    /// The basis monomials, printed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monomials: Option<Vec<String>>,
    /// `B` printed with exact coefficients.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polynomial: Option<String>,
}

/// One half-space of a working region: `normal · x <= bound`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionRow {
    /// The right-hand side.
    pub bound: Number,
    /// One coefficient per state, in the spec's state order.
    pub normal: Vec<Number>,
}

/// Time spent per stage of a synthesis, in seconds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageTimes {
    /// LP learner (including pool checks).
    pub learn: f64,
    /// Simulation and working region.
    pub simulate: f64,
    /// Sound verification.
    pub verify: f64,
}

/// What a proved certificate shows about the reach set, in the strongest
/// form that was proved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Guarantee {
    /// `all-time` (closed mode: `{B <= 0} ∩ Xb` is invariant), `horizon`
    /// (every trajectory from X0 stays in `{B <= 0} ∩ Xb` over `[0, T]`,
    /// nothing assumed) or `until-exit` (Theorem 2: while it stays in Xb).
    pub kind: String,
    /// `T` of a `horizon` guarantee.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<f64>,
    /// How the horizon was proved: `enclosure` (a validated enclosure of
    /// every trajectory from X0 inside Xb) or `time-augmented` (a
    /// certificate `B(x, t)`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proof: Option<String>,
    /// For a horizon proved by an enclosure of X0 split into pieces (see
    /// `crate::sim::split`): how many. `verify` splits X0 into at most
    /// this many again (a bound on its work, not a claim it trusts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pieces: Option<usize>,
    /// For an all-time guarantee proved by returns to a section (see
    /// `crate::sim::section`): the section and the enclosures' horizons,
    /// which `verify` computes again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub section: Option<SectionRecord>,
    /// The statement in words.
    pub statement: String,
    /// What the statement may fail to say, seen at samples of Xb (not
    /// proofs): a bound that covers nearly all of Xb, an unsafe set that
    /// misses Xb; and what still holds where the statement assumes more
    /// (held inputs varying in time, for one proved by an enclosure).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// Where held inputs are known only by range: whether the statement
    /// holds for every constant value in them only (`constant`: a
    /// validated enclosure assumed it) or for inputs that vary in time
    /// within them too (`time-varying`: the conditions alone prove it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ranged_inputs: Option<RangedInputs>,
}

/// What held inputs known only by range may do for a guarantee to hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RangedInputs {
    /// Each stays at one value in its range.
    Constant,
    /// Each may vary in time within its range.
    TimeVarying,
}

/// A section `{state = value}` (its other states in `segment`) that
/// validated enclosures show every trajectory from X0 reaching within
/// `from_horizon`, and every trajectory from the section reaching again
/// within `horizon`, all inside Xb: Xb then holds every trajectory from
/// X0 for all time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionRecord {
    /// The state whose value defines the section's hyperplane.
    pub state: String,
    /// The hyperplane's value.
    pub value: f64,
    /// `increasing` or `decreasing`: how trajectories cross it.
    pub direction: String,
    /// The other states' ranges on the section, per state name (each name
    /// once).
    #[serde(deserialize_with = "unique_keys_required")]
    pub segment: BTreeMap<String, (f64, f64)>,
    /// The time the enclosure from X0 covers.
    pub from_horizon: f64,
    /// The time the enclosure from the section covers.
    pub horizon: f64,
    /// Most pieces X0 is split into for its enclosure.
    pub from_pieces: usize,
    /// Most pieces the section is split into for its enclosure.
    pub pieces: usize,
}

/// The horizon a time-augmented certificate covers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoundHorizon {
    /// The horizon `T`: the proof covers `t` in `[0, T]`.
    pub horizon: f64,
    /// The name of the time state (the certificate's last state).
    pub time_state: Option<String>,
}

/// A certificate proved after a settling enclosure (`synth --settle`): the
/// record's `initial` box holds every state at `time` of every trajectory
/// from the box `from`, as a validated enclosure over `[0, horizon]` shows
/// (every box of it missing the unsafe set). `verify` computes the
/// enclosure again.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settle {
    /// The horizon the enclosure was asked to cover.
    pub horizon: f64,
    /// The time it covers (at least `horizon`).
    pub time: f64,
    /// X0's box, per state name (each name once).
    #[serde(deserialize_with = "unique_keys_required")]
    pub from: BTreeMap<String, (Number, Number)>,
    /// An enclosure for held inputs that vary in time within their ranges,
    /// over the same horizon, ends inside the certificate's `{B <= 0} ∩
    /// Xb` at `time` (see `synth::settle::enters_invariant`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub varying_inputs: bool,
}

/// A certificate record (see the module documentation).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// Dataset lines: 0 for the sweep point's own certificate, `k` for its
    /// `k`-th verified augmentation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub augment: Option<u64>,
    /// `absolute` or `relative`: how the working region was bloated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bloat: Option<String>,
    /// The certificate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<CertificateBody>,
    /// Whether the certificate was proved.
    #[serde(default)]
    pub certified: bool,
    /// Coefficients at the top level (`{"coefficients": [...]}`, a
    /// hand-written file); `certificate.coefficients` is what we write.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coefficients: Option<Vec<Number>>,
    /// The bloat value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// Why no certificate was proved, if none was.
    #[serde(default)]
    pub failure: Option<String>,
    /// Dataset lines: the sweep point's index.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub index: Option<u64>,
    /// The initial box, per state name (each name once).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "unique_keys"
    )]
    pub initial: Option<BTreeMap<String, (Number, Number)>>,
    /// Values of the held inputs, per input name (each name once).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "unique_keys"
    )]
    pub inputs: Option<BTreeMap<String, Number>>,
    /// Ranges of the held inputs known only by range, per input name:
    /// the certificate's conditions are proved for every value in each.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "unique_keys"
    )]
    pub input_ranges: Option<BTreeMap<String, (Number, Number)>>,
    /// CEGIS iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    /// The template's total degree, when it is not the spec's (`synth
    /// --degree`, or `reach` escalating): the certificate is in the graded
    /// basis of this degree over the template's states.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub degree: Option<u32>,
    /// The learner whose candidate was proved (`lp` or `sos`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learner: Option<String>,
    /// The conditions proved.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "mode_name"
    )]
    pub mode: Option<Mode>,
    /// Always `true` in command output.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ok: Option<bool>,
    /// The working region the certificate was proved on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<Vec<RegionRow>>,
    /// Wall time of the search (or of an augmentation's verification).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
    /// Whether the search's seed was proved as is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeded: Option<bool>,
    /// Set for a time-augmented certificate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sound_horizon: Option<SoundHorizon>,
    /// Set for a certificate proved after a settling enclosure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle: Option<Settle>,
    /// Per-stage times of the search.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stages: Option<StageTimes>,
    /// The spec's state names, in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub states: Option<Vec<String>>,
    /// Dataset lines: the prover used (`auto`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verifier: Option<String>,
    /// `reachbc certify`: the path that certified (`predicted`, `fitted`,
    /// `repaired`, `failed`). Informational: not read by verification.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// `reachbc certify`: the MetaNN's prediction (informational).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction: Option<Vec<f64>>,
    /// `reachbc certify`: why the prediction was not proved (informational).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction_failure: Option<String>,
    /// What the certificate proves (see [`Guarantee`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guarantee: Option<Guarantee>,
    /// `reachbc certify`: seconds per stage (informational).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times: Option<BTreeMap<String, f64>>,
}

impl Settle {
    /// The record of a settling enclosure from the box `from` (bounds in
    /// the order of `states`).
    pub fn new(
        states: &[String],
        horizon: f64,
        time: f64,
        from: &[(Rational, Rational)],
    ) -> Settle {
        Settle {
            horizon,
            time,
            from: Number::exact_box(states, from),
            varying_inputs: false,
        }
    }

    /// `from` as an exact box in the order of `states`: every state named
    /// once, each interval non-empty.
    pub fn from_box(
        &self,
        states: &[String],
        what: &str,
    ) -> Result<Vec<(Rational, Rational)>, RecordError> {
        if self.from.len() != states.len() {
            return Err(bad(
                what,
                format!(
                    "`settle.from` names {} states, the spec has {}",
                    self.from.len(),
                    states.len()
                ),
            ));
        }
        states
            .iter()
            .map(|n| {
                let (lo, hi) = self
                    .from
                    .get(n)
                    .ok_or_else(|| bad(what, format!("`settle.from` has no bounds for `{n}`")))?;
                let (lo, hi) = (lo.exact(what)?, hi.exact(what)?);
                if lo > hi {
                    return Err(bad(
                        what,
                        format!("`settle.from`: empty interval for `{n}`"),
                    ));
                }
                Ok((lo, hi))
            })
            .collect()
    }
}

/// [`unique_keys`] for a map that must be present.
fn unique_keys_required<'de, D, V>(d: D) -> Result<BTreeMap<String, V>, D::Error>
where
    D: serde::Deserializer<'de>,
    V: Deserialize<'de>,
{
    unique_keys(d)?.ok_or_else(|| serde::de::Error::custom("an object, not null"))
}

/// A map read with every key at most once: a repeated key is an error
/// (JSON objects allow it, and the last value would silently win).
fn unique_keys<'de, D, V>(d: D) -> Result<Option<BTreeMap<String, V>>, D::Error>
where
    D: serde::Deserializer<'de>,
    V: Deserialize<'de>,
{
    struct Unique<V>(std::marker::PhantomData<V>);
    impl<'de, V: Deserialize<'de>> serde::de::Visitor<'de> for Unique<V> {
        type Value = Option<BTreeMap<String, V>>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("an object with each name once, or null")
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_some<D2: serde::Deserializer<'de>>(self, d: D2) -> Result<Self::Value, D2::Error> {
            d.deserialize_map(self)
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut m: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out = BTreeMap::new();
            while let Some((k, v)) = m.next_entry::<String, V>()? {
                if out.contains_key(&k) {
                    return Err(serde::de::Error::custom(format!("duplicate key `{k}`")));
                }
                out.insert(k, v);
            }
            Ok(Some(out))
        }
    }
    d.deserialize_option(Unique(std::marker::PhantomData))
}

/// Reads a mode by its name, with the spec's message for an unknown one.
fn mode_name<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Mode>, D::Error> {
    let Some(name) = Option::<String>::deserialize(d)? else {
        return Ok(None);
    };
    match name.as_str() {
        "closed" => Ok(Some(Mode::Closed)),
        "working-region" => Ok(Some(Mode::WorkingRegion)),
        other => Err(serde::de::Error::custom(format!(
            "unknown mode `{other}` (expected closed or working-region)"
        ))),
    }
}

impl Record {
    /// A record of a search that failed before it produced a certificate.
    pub fn failed(why: String) -> Record {
        Record {
            certified: false,
            failure: Some(why),
            ..Record::default()
        }
    }

    /// The coefficients, wherever the file put them.
    pub fn coefficient_list(&self) -> Option<&[Number]> {
        self.coefficients
            .as_deref()
            .or(self.certificate.as_ref().map(|c| c.coefficients.as_slice()))
    }

    /// The coefficients as doubles (empty when there are none).
    pub fn coefficients_f64(&self) -> Vec<f64> {
        self.coefficient_list()
            .map(|c| c.iter().map(Number::to_f64).collect())
            .unwrap_or_default()
    }

    /// The `(index, augment)` key of a dataset line (missing index last).
    pub fn key(&self) -> (u64, u64) {
        (self.index.unwrap_or(u64::MAX), self.augment.unwrap_or(0))
    }

    /// Whether this is a sweep point's own record (not an augmentation).
    pub fn is_original(&self) -> bool {
        self.augment.unwrap_or(0) == 0
    }

    /// Reads a record from JSON text; `what` names the source (a path).
    pub fn parse(text: &str, what: &str) -> Result<Record, RecordError> {
        serde_json::from_str(text).map_err(|e| {
            let kind = match e.classify() {
                serde_json::error::Category::Data => "not a certificate record",
                _ => "invalid JSON",
            };
            RecordError::Syntax {
                what: what.to_string(),
                line: e.line(),
                column: e.column(),
                message: format!("{kind}: {e}"),
            }
        })
    }
}

impl Record {
    /// The time-augmented spec and problem a sound-horizon record was
    /// proved for ([`crate::model::time_augmented`]), over the problem's own
    /// exact horizon when the record's equals it as a double, else over the
    /// exact value of the record's double.
    fn time_augmented(
        &self,
        spec: &Spec,
        problem: &Problem,
        h: &SoundHorizon,
        what: &str,
    ) -> Result<(Spec, Problem), RecordError> {
        let horizon = match &problem.horizon {
            Some(t) if crate::symbolic::rational::to_f64(t) == h.horizon => t.clone(),
            _ => rational_from_f64(h.horizon)
                .filter(|t| t > &Rational::from_integer(0.into()))
                .ok_or_else(|| {
                    bad(
                        what,
                        format!(
                            "`sound_horizon.horizon` {} is not a positive number",
                            h.horizon
                        ),
                    )
                })?,
        };
        let (s, p) = crate::model::time_augmented(spec, problem, &horizon)
            .map_err(|e| bad(what, format!("a sound-horizon certificate: {e}")))?;
        if let Some(name) = &h.time_state
            && s.states.last() != Some(name)
        {
            return Err(bad(
                what,
                format!(
                    "`sound_horizon.time_state` `{name}` is not the time state `{}` of the time-augmented problem",
                    s.states.last().map(String::as_str).unwrap_or("")
                ),
            ));
        }
        Ok((s, p))
    }

    /// Applies the record to a spec and problem: returns the spec and
    /// problem with its initial box, inputs, working region and mode, and
    /// the exact coefficients. `what` names the source in messages. The
    /// spec is copied once, whatever the number of region rows.
    pub fn apply(
        &self,
        spec: &Spec,
        problem: &Problem,
        what: &str,
    ) -> Result<(Spec, Problem, Vec<Rational>), RecordError> {
        // Long by design: applies each optional field of a record (states, coefficients,
        // initial set, inputs, region, mode), each with its own located error.
        // A sound-horizon record is a certificate of the time-augmented
        // problem (`synth --sound-horizon`): rebuild that problem first.
        let augmented;
        let (spec, problem) = match &self.sound_horizon {
            Some(h) if problem.time.is_none() => {
                augmented = self.time_augmented(spec, problem, h, what)?;
                (&augmented.0, &augmented.1)
            }
            _ => (spec, problem),
        };
        if let Some(states) = &self.states
            && *states != spec.states
        {
            return Err(bad(
                what,
                format!(
                    "`states` {states:?} do not match the spec's states {:?}",
                    spec.states
                ),
            ));
        }
        let coeffs = self.coefficient_list().ok_or_else(|| {
            bad(
                what,
                "no `coefficients` list (or `certificate.coefficients`)",
            )
        })?;
        let mut spec = spec.clone();
        let mut problem = problem.clone();
        if let Some(d) = self.degree {
            problem.template = spec
                .template_of_degree(problem.template, d)
                .map_err(|e| bad(what, format!("`degree` {d}: {e}")))?;
        }
        let basis = spec.templates[problem.template].basis.len();
        if coeffs.len() != basis {
            return Err(bad(
                what,
                format!(
                    "{} coefficients, but the template has {basis}",
                    coeffs.len()
                ),
            ));
        }
        let coefficients = coeffs
            .iter()
            .map(|c| c.exact(what))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(init) = &self.initial {
            let mut bounds = Vec::new();
            for (name, (lo, hi)) in init {
                let i = spec
                    .states
                    .iter()
                    .position(|s| s == name)
                    .ok_or_else(|| bad(what, format!("unknown state `{name}` in `initial`")))?;
                let (lo, hi) = (lo.exact(what)?, hi.exact(what)?);
                if lo > hi {
                    return Err(bad(what, format!("empty interval for `{name}`")));
                }
                bounds.push((i, lo, hi));
            }
            // A time-augmented problem starts at t = 0 unless the record
            // says otherwise.
            if let Some(axis) = &problem.time
                && !bounds.iter().any(|b| b.0 == axis.state)
            {
                let zero = Rational::from_integer(0.into());
                bounds.push((axis.state, zero.clone(), zero));
            }
            problem.initial = spec.add_set("certificate_initial", Shape::Box(bounds));
        }
        for (name, value) in self.inputs.iter().flatten() {
            let i = spec
                .inputs
                .iter()
                .position(|s| s == name)
                .ok_or_else(|| bad(what, format!("unknown input `{name}`")))?;
            problem.input_values[i] = Some(value.exact(what)?);
        }
        for (name, (lo, hi)) in self.input_ranges.iter().flatten() {
            let i =
                spec.inputs.iter().position(|s| s == name).ok_or_else(|| {
                    bad(what, format!("unknown input `{name}` in `input_ranges`"))
                })?;
            let (lo, hi) = (lo.exact(what)?, hi.exact(what)?);
            if lo > hi {
                return Err(bad(what, format!("empty range for input `{name}`")));
            }
            problem.input_values[i] = None;
            problem.input_ranges[i] = Some((lo, hi));
        }
        if let Some(rows) = &self.region {
            let mut parts = Vec::with_capacity(rows.len());
            for r in rows {
                if r.normal.len() != spec.states.len() {
                    return Err(bad(
                        what,
                        "each region row needs `normal` with one entry per state",
                    ));
                }
                let normal: Vec<(usize, Rational)> = r
                    .normal
                    .iter()
                    .enumerate()
                    .map(|(i, c)| c.exact(what).map(|q| (i, q)))
                    .collect::<Result<_, _>>()?;
                let bound = r.bound.exact(what)?;
                parts.push(
                    spec.add_set("certificate_region_row", Shape::Halfspace { normal, bound }),
                );
            }
            if parts.is_empty() {
                return Err(bad(what, "`region` is empty"));
            }
            problem.working_region =
                Some(spec.add_set("certificate_region", Shape::Intersection(parts)));
        }
        if let Some(m) = self.mode {
            problem.mode = m;
        }
        Ok((spec, problem, coefficients))
    }
}
