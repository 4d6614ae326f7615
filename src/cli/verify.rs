//! `reachbc verify`: a certificate of the spec, a certificate file, or
//! every record of a dataset, verified soundly.

use super::args::VerifyArgs;
use super::common::{load, pick_problem};
use super::{CliError, Outcome};
use reachbc::ir::{Problem, Spec};
use reachbc::symbolic::rational::Rational;
use reachbc::verify::certificate::{Number, Record};
use reachbc::verify::{self, Options, Verdict};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Exit code of a certificate refuted by a counterexample.
const INVALID: u8 = 3;
/// Exit code of a certificate neither proved nor refuted.
pub const UNKNOWN: u8 = 4;

/// Reads a certificate file into coefficients and a spec/problem with the
/// file's instance applied, and the record (what it overrides).
pub fn certificate_file(
    spec: &Spec,
    problem: &Problem,
    path: &Path,
) -> Result<(Spec, Problem, Vec<Rational>, Record), CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Io(format!("cannot read {}: {e}", path.display())))?;
    let what = path.display().to_string();
    let record = Record::parse(&text, &what)?;
    let (s, p, c) = record.apply(spec, problem, &what)?;
    Ok((s, p, c, record))
}

/// What a certificate file changes of the problem's instance, as a text
/// line and a JSON object: the fields it overrides and their values, with
/// the spec's where they differ.
fn instance_override(
    spec: &Spec,
    problem: &Problem,
    record: &Record,
    path: &Path,
) -> (String, Value) {
    let mut parts = Vec::new();
    let mut overrides = Vec::new();
    // A file's initial box equal to the spec's (every `synth` record
    // carries one) replaces nothing.
    let spec_box = reachbc::model::instance::initial_box(spec, problem).ok();
    let same_initial = |init: &std::collections::BTreeMap<String, (Number, Number)>| {
        spec_box.as_ref().is_some_and(|b| {
            init.len() == spec.states.len()
                && spec.states.iter().zip(b).all(|(name, (lo, hi))| {
                    init.get(name).is_some_and(|(l, h)| {
                        l.exact("").ok().as_ref() == Some(lo)
                            && h.exact("").ok().as_ref() == Some(hi)
                    })
                })
        })
    };
    if let Some(init) = record.initial.as_ref().filter(|i| !same_initial(i)) {
        overrides.push("initial");
        let b: Vec<String> = init
            .iter()
            .map(|(n, (lo, hi))| format!("{n} in [{}, {}]", show(lo), show(hi)))
            .collect();
        parts.push(format!("initial {}", b.join(", ")));
    }
    if let Some(inputs) = record.inputs.as_ref().filter(|m| !m.is_empty()) {
        overrides.push("inputs");
        let v: Vec<String> = inputs
            .iter()
            .map(|(n, v)| {
                let held = spec
                    .inputs
                    .iter()
                    .position(|s| s == n)
                    .and_then(|i| problem.input_values[i].as_ref());
                match held {
                    Some(q) if v.exact("").ok().as_ref() != Some(q) => {
                        format!("{n} = {} (the spec holds {q})", show(v))
                    }
                    _ => format!("{n} = {}", show(v)),
                }
            })
            .collect();
        parts.push(format!("inputs {}", v.join(", ")));
    }
    if let Some(ranges) = record.input_ranges.as_ref().filter(|m| !m.is_empty()) {
        overrides.push("input_ranges");
        let v: Vec<String> = ranges
            .iter()
            .map(|(n, (lo, hi))| format!("{n} in [{}, {}]", show(lo), show(hi)))
            .collect();
        parts.push(format!(
            "held inputs known by range {} (proved for every value in them)",
            v.join(", ")
        ));
    }
    if let Some(st) = &record.settle {
        overrides.push("settle");
        let b: Vec<String> = st
            .from
            .iter()
            .map(|(n, (lo, hi))| format!("{n} in [{}, {}]", show(lo), show(hi)))
            .collect();
        parts.push(format!(
            "settled: the initial box holds every state at t = {} of the trajectories from {} (verify computes that validated enclosure again)",
            st.time,
            b.join(", ")
        ));
    }
    if let Some(h) = &record.sound_horizon {
        overrides.push("sound_horizon");
        parts.push(format!(
            "time-augmented over t in [0, {}] (a sound-horizon certificate)",
            h.horizon
        ));
    }
    if let Some(rows) = &record.region {
        overrides.push("region");
        parts.push(format!("working region of {} rows", rows.len()));
    }
    if let Some(m) = record.mode.filter(|m| *m != problem.mode) {
        overrides.push("mode");
        parts.push(format!(
            "mode {} (the spec says {})",
            m.as_str(),
            problem.mode.as_str()
        ));
    }
    let text = if parts.is_empty() {
        format!(
            "  instance: the problem's own ({} overrides nothing)\n",
            path.display()
        )
    } else {
        format!(
            "  instance from {} (not the spec's): {}\n",
            path.display(),
            parts.join("; ")
        )
    };
    let value = json!({
        "source": path.display().to_string(),
        "overrides": overrides,
        "initial": record.initial,
        "inputs": record.inputs,
        "input_ranges": record.input_ranges,
        "region_rows": record.region.as_ref().map(Vec::len),
    });
    (text, value)
}

/// A number as written in the file (an exact string as is).
fn show(n: &Number) -> String {
    match n {
        Number::Float(v) => format!("{v}"),
        Number::Text(t) => t.clone(),
    }
}

fn run_verify_dataset(
    spec: &Spec,
    problem: &Problem,
    path: &Path,
    options: &Options,
) -> Result<Outcome, CliError> {
    let records = reachbc::learn::dataset::read_records(path, false).map_err(CliError::from)?;
    let start = std::time::Instant::now();
    let (mut valid, mut invalid, mut unknown, mut skipped) = (0usize, 0usize, 0usize, 0usize);
    let mut failures = Vec::new();
    for (line, r) in records.iter().enumerate() {
        if !r.certified {
            skipped += 1;
            continue;
        }
        let what = format!("{}:{}", path.display(), line + 1);
        let (s, p, c) = r.apply(spec, problem, &what).map_err(CliError::from)?;
        // Each record's conditions in the order its proof took, as for a
        // certificate file.
        let options = Options {
            sos_first: from_sos_or_lyapunov(r),
            ..options.clone()
        };
        match verify::verify(&s, &p, &c, &options).verdict {
            Verdict::Valid => valid += 1,
            v => {
                if v == Verdict::Invalid {
                    invalid += 1
                } else {
                    unknown += 1
                }
                failures.push(
                    json!({"line": line + 1, "index": r.index, "augment": r.augment, "verdict": v}),
                );
            }
        }
    }
    let text = format!(
        "{}: {} certified record(s) re-verified in {:.2} s: {valid} valid, {invalid} invalid, {unknown} unknown ({skipped} uncertified record(s) skipped)\n",
        path.display(),
        valid + invalid + unknown,
        start.elapsed().as_secs_f64()
    );
    let code = if invalid > 0 {
        INVALID
    } else if unknown > 0 {
        UNKNOWN
    } else {
        0
    };
    Ok(Outcome {
        text,
        value: json!({"ok": true, "records": records.len(), "valid": valid, "invalid": invalid, "unknown": unknown, "skipped": skipped, "failures": failures, "seconds": start.elapsed().as_secs_f64()}),
        code,
    })
}

/// Whether a record's certificate came from an SOS program or is a
/// settled box's Lyapunov candidate proved as is: its conditions then go
/// to the Putinar prover after a short first pass of the interval prover
/// ([`Options::sos_first`]), the order its proof took. Under the default
/// order the interval prover branches for a quarter of the limit first on
/// such a flow condition in 7 states (Laub-Loomis: 2.7 s in all, against
/// 1 s), which leaves the default 2 s limit short.
fn from_sos_or_lyapunov(record: &Record) -> bool {
    record.learner.as_deref() == Some("sos")
        || (record.settle.is_some() && record.seeded == Some(true))
}

/// `reachbc verify`.
pub fn run(a: &VerifyArgs) -> Result<Outcome, CliError> {
    // One certificate's verification, model building included, ends by
    // the limit (see `cli::wall_limit` for what guards the rest).
    let deadline = std::time::Instant::now() + a.timeout;
    let spec = load(&a.target.spec)?;
    let problem = pick_problem(&spec, a.target.problem.as_deref())?;
    let solver = a.solver.into();
    let timeout = a.timeout;
    if let Some(path) = &a.dataset {
        return run_verify_dataset(
            &spec,
            problem,
            path,
            &Options {
                solver,
                timeout,
                ..Options::default()
            },
        );
    }
    // A name of the problem's certificates first; anything else is a file.
    let named = a
        .certificate
        .as_ref()
        .and_then(|n| problem.certificates.iter().find(|c| &c.name == n));
    let file = match (&a.certificate_file, named, &a.certificate) {
        (Some(path), _, _) => Some(path.clone()),
        (None, None, Some(name)) => {
            let path = PathBuf::from(name);
            if !path.is_file() {
                let known: Vec<&str> = problem
                    .certificates
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect();
                return Err(CliError::Input(format!(
                    "problem `{}` has no certificate `{name}` and no such file exists (certificates: {})",
                    problem.name,
                    known.join(", ")
                )));
            }
            Some(path)
        }
        _ => None,
    };
    let mut instance = None;
    let mut settle = None;
    let mut sos_first = false;
    // A record's split of X0 for its enclosure bounds the split here, and
    // its return to a section is computed again.
    let mut pieces = 1;
    let mut returns = None;
    let (spec, mut problem, coefficients, label) = match (file, named) {
        (Some(path), _) => {
            let (s, p, c, record) = certificate_file(&spec, problem, &path)?;
            instance = Some(instance_override(&spec, problem, &record, &path));
            settle = record
                .settle
                .clone()
                .map(|st| (st, path.display().to_string()));
            sos_first = from_sos_or_lyapunov(&record);
            pieces = record
                .guarantee
                .as_ref()
                .and_then(|g| g.pieces)
                .unwrap_or(1);
            returns = record.guarantee.as_ref().and_then(|g| g.section.clone());
            (s, p, c, path.display().to_string())
        }
        (None, Some(cert)) => (
            spec.clone(),
            problem.clone(),
            cert.coefficients.clone(),
            format!("`{}`", cert.name),
        ),
        (None, None) => {
            return Err(CliError::Input(
                "give --certificate NAME, --certificate-file PATH or --dataset PATH".into(),
            ));
        }
    };
    if let Some(m) = a.mode {
        problem.mode = m.into();
    }
    if problem.mode == reachbc::ir::Mode::Closed
        && !spec.sets[problem.region()]
            .shape
            .is_basic_convex(&spec.sets)
    {
        return Err(CliError::Input(format!(
            "closed mode needs a convex working region, but `{}` is not",
            spec.sets[problem.region()].name
        )));
    }
    let options = Options {
        solver,
        timeout,
        deadline: Some(deadline),
        sos_first,
        ..Options::default()
    };
    let returns = returns
        .map(|r| {
            reachbc::synth::guarantee::Return::from_record(&r, &spec.states)
                .map_err(|why| CliError::Input(format!("{label}: {why}")))
        })
        .transpose()?;
    // One model for the proof and for the guarantee's enclosure.
    let model = reachbc::model::BarrierModel::build(&spec, &problem);
    let report = verify::verify_with(&spec, &problem, &model, &coefficients, &options);
    // What the proof shows (the enclosure starts from X0's bounding box).
    let guarantee = (report.verdict == Verdict::Valid).then(|| {
        let initial = reachbc::model::instance::initial_hull(&spec, &problem).ok();
        let mut g =
            reachbc::synth::guarantee::guarantee(
            &spec,
            &problem,
            &model,
            initial.as_deref(),
            pieces,
            returns.as_ref(),
            None,
            Some(deadline),
        );
        if let Some((st, what)) = &settle {
            match settled_again(&spec, &problem, &model, st, what) {
                Ok(()) => {
                    let again = st.varying_inputs.then(|| {
                        varying_again(&spec, &problem, &model, st, what, &coefficients, &options)
                    });
                    if let Some(Err(why)) = &again {
                        g.notes.push(format!(
                            "the file's settling enclosure for inputs varying in time was not reproduced ({why}): the guarantee holds for constant values"
                        ));
                    }
                    let varying = again.is_some_and(|r| r.is_ok());
                    let notes = std::mem::take(&mut g.notes);
                    g = reachbc::synth::settle::settled_guarantee(
                        st.time,
                        &model.symbolic_inputs,
                        varying,
                    );
                    g.notes.extend(notes);
                }
                Err(why) => g.notes.push(format!(
                    "the file's settling enclosure was not reproduced ({why}): the guarantee covers the trajectories from the file's initial box only"
                )),
            }
        }
        if g.kind == "until-exit" {
            g.notes.extend(reachbc::synth::guarantee::containment_note(
                &problem, &report,
            ));
        }
        g
    });
    let mut text = report_text(&problem, &label, &report);
    if let Some(g) = &guarantee {
        text.push_str(&format!("  {}\n", reachbc::synth::guarantee::describe(g)));
    }
    if let Some((line, _)) = &instance {
        text.push_str(line);
    }
    let code = match report.verdict {
        Verdict::Valid => 0,
        Verdict::Invalid => INVALID,
        Verdict::Unknown => UNKNOWN,
    };
    let mut value = serde_json::to_value(&report).unwrap_or(Value::Null);
    if let Value::Object(m) = &mut value {
        m.insert("ok".into(), json!(true));
        m.insert("problem".into(), json!(problem.name));
        m.insert("mode".into(), json!(problem.mode));
        if let Some((_, v)) = instance {
            m.insert("instance".into(), v);
        }
        if let Some(g) = guarantee {
            m.insert("guarantee".into(), json!(g));
        }
    }
    Ok(Outcome { text, value, code })
}

/// Whether the settling enclosure for held inputs varying in time of a
/// `synth --settle` record holds again: from its `from` box over its
/// horizon it misses the unsafe set, covers its time, and ends inside the
/// certificate's `{B <= 0} ∩ Xb` (see
/// [`reachbc::synth::settle::enters_invariant`]).
fn varying_again(
    spec: &Spec,
    problem: &Problem,
    model: &reachbc::model::BarrierModel,
    st: &reachbc::verify::certificate::Settle,
    what: &str,
    coefficients: &[reachbc::symbolic::rational::Rational],
    options: &Options,
) -> Result<(), String> {
    let from = st.from_box(&spec.states, what).map_err(|e| e.to_string())?;
    reachbc::synth::settle::enters_invariant(
        spec,
        problem,
        model,
        &from,
        st.horizon,
        st.time,
        coefficients,
        options,
    )
}

/// Whether the settling enclosure of a `synth --settle` record holds
/// again: from its `from` box over its horizon, every box missing the
/// unsafe set, ending at its time inside the record's initial box (the
/// problem's initial set, as the record set it).
fn settled_again(
    spec: &Spec,
    problem: &Problem,
    model: &reachbc::model::BarrierModel,
    st: &reachbc::verify::certificate::Settle,
    what: &str,
) -> Result<(), String> {
    if problem.mode != reachbc::ir::Mode::Closed {
        return Err("the certificate was not checked in closed mode".into());
    }
    let from = st.from_box(&spec.states, what).map_err(|e| e.to_string())?;
    let initial =
        reachbc::model::instance::initial_box(spec, problem).map_err(|e| e.to_string())?;
    let paths = reachbc::synth::settle::InputPaths::Constant;
    let again =
        reachbc::synth::settle::settle(spec, problem, model, &from, st.horizon, paths, None)?;
    if again.time != st.time {
        return Err(format!(
            "it covers t = {}, the file says {}",
            again.time, st.time
        ));
    }
    if !reachbc::synth::settle::box_within(&again.end, &initial) {
        return Err("its box at the end does not lie in the initial box".into());
    }
    Ok(())
}

/// A verdict as a word.
fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Valid => "valid",
        Verdict::Invalid => "invalid",
        Verdict::Unknown => "unknown",
    }
}

/// The text report: the verdict, then one line per condition with its
/// counterexample or detail.
fn report_text(problem: &Problem, label: &str, report: &verify::Report) -> String {
    let mut text = format!(
        "problem `{}`, certificate {label} ({} mode): {} in {:.4} s\n",
        problem.name,
        problem.mode.as_str(),
        verdict_word(report.verdict).to_uppercase(),
        report.seconds
    );
    for c in &report.conditions {
        text.push_str(&format!(
            "  {:<10} {:<8} {:<9} {:.4} s\n",
            c.name,
            verdict_word(c.verdict),
            c.solver,
            c.seconds
        ));
        if let Some(cx) = &c.counterexample {
            let pt: Vec<String> = cx.point.iter().map(|(n, v)| format!("{n} = {v}")).collect();
            text.push_str(&format!(
                "    counterexample: {} (B = {}, dB/dt = {})\n    {}\n",
                pt.join(", "),
                cx.barrier,
                cx.lie,
                cx.witness
            ));
        }
        if let Some(d) = &c.detail {
            text.push_str(&format!("    {d}\n"));
        }
    }
    text
}
