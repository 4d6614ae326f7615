//! Seeded robustness runs: mutated specs through the whole pipeline.
//!
//! Each mutant is a bundled spec's text with a few random edits (deleted
//! spans, repeated or swapped lines, hostile tokens and numbers). It is
//! read; if it reads, compiled to SMT-LIB, simulated, verified and
//! synthesized with small budgets. What counts is how each stage ends: a
//! result, a located diagnostic or a typed error are all fine; a panic is a
//! finding. A stack overflow or an abort would end the process itself, so
//! a run that reaches its report found none. `tests/hostile.rs` runs a few
//! hundred mutants; `reachbc bench fuzz` runs as many as asked.

use crate::symbolic::rational::to_f64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Duration;

/// Tokens a mutation inserts: the grammar's and YAML's own, and values at
/// the edges of what they accept.
const TOKENS: &[&str] = &[
    "^",
    "(",
    ")",
    "/",
    "*",
    "-",
    "+",
    ",",
    ":",
    "[",
    "]",
    "{",
    "}",
    "&a ",
    "*a",
    "0",
    "-1",
    "1e400",
    "1e-400",
    "64",
    "65",
    "0.0",
    "nan",
    "inf",
    ".inf",
    "x",
    "y",
    "theta",
    "log(",
    "sqrt(",
    "atan2(",
    "tan(",
    "1/x",
    "x^x^x^x",
    "\n",
    "  ",
    "\t",
    "'",
    "\"",
    "#",
    "degree: 99",
    "horizon: -1",
    "horizon: 0",
    "box:",
    "ball:",
    "complement:",
    "octagon:",
    "mode: closed",
    "samples: 0",
    "where: \"x + y^2 <= 0\"",
    "where:",
    "é",
    "\u{0}",
];

/// A mutation of `text`: `edits` random edits, drawn from `rng`.
pub fn mutate(text: &str, edits: usize, rng: &mut ChaCha8Rng) -> String {
    let mut s: Vec<char> = text.chars().collect();
    for _ in 0..edits {
        if s.is_empty() {
            s.extend("x".chars());
        }
        let at = rng.random_range(0..s.len());
        match rng.random_range(0..6) {
            // Delete a short span.
            0 => {
                let end = (at + rng.random_range(1..12)).min(s.len());
                s.drain(at..end);
            }
            // Insert a token.
            1 | 2 => {
                let t = TOKENS[rng.random_range(0..TOKENS.len())];
                s.splice(at..at, t.chars());
            }
            // Replace a digit run by an edge value.
            3 => {
                if let Some(start) = (at..s.len()).find(|&i| s[i].is_ascii_digit()) {
                    let end = (start..s.len())
                        .find(|&i| !(s[i].is_ascii_digit() || s[i] == '.'))
                        .unwrap_or(s.len());
                    let v = ["0", "1e15", "-0", "1e-300", "99999999999999999999", "3"]
                        [rng.random_range(0..6)];
                    s.splice(start..end, v.chars());
                }
            }
            // Repeat a line.
            4 => {
                let line: String = s.iter().collect();
                let lines: Vec<&str> = line.lines().collect();
                let k = rng.random_range(0..lines.len().max(1));
                let mut out: Vec<&str> = lines.clone();
                if let Some(l) = lines.get(k) {
                    out.insert(k, l);
                }
                s = (out.join("\n") + "\n").chars().collect();
            }
            // Swap two lines.
            _ => {
                let line: String = s.iter().collect();
                let mut lines: Vec<&str> = line.lines().collect();
                if lines.len() > 1 {
                    let (a, b) = (
                        rng.random_range(0..lines.len()),
                        rng.random_range(0..lines.len()),
                    );
                    lines.swap(a, b);
                }
                s = (lines.join("\n") + "\n").chars().collect();
            }
        }
    }
    s.into_iter().collect()
}

/// What a fuzz run saw.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FuzzSummary {
    /// Mutants tried.
    pub mutants: usize,
    /// Mutants refused with diagnostics (every one located at a line).
    pub refused: usize,
    /// Mutants that read and went through the later stages.
    pub accepted: usize,
    /// Runs of each later stage.
    pub compiled: usize,
    /// Simulations run (of mutants whose initial set is a box).
    pub simulated: usize,
    /// Verifications run (of mutants with a certificate).
    pub verified: usize,
    /// Syntheses run.
    pub synthesized: usize,
    /// Diagnostics without a location (line 0).
    pub unlocated: usize,
    /// Panics caught, as `stage: message` (the first few).
    pub panics: Vec<String>,
    /// Panics in all.
    pub panic_count: usize,
}

impl FuzzSummary {
    /// Runs `f`, recording a panic as a finding of `stage` (`None` then).
    fn guarded<T>(&mut self, here: &str, stage: &str, f: impl FnOnce() -> T) -> Option<T> {
        match catch_unwind(AssertUnwindSafe(f)) {
            Ok(v) => Some(v),
            Err(e) => {
                let m = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                self.panic_count += 1;
                if self.panics.len() < 20 {
                    self.panics.push(format!("{here}, {stage}: {m}"));
                }
                None
            }
        }
    }
}

/// Runs `count` mutants of `sources` (`(name, text)`), seeded by `seed`;
/// `deep` of them at most (the first that read) also go through simulate,
/// verify and synth, each with a budget of `budget`. `progress` gets the
/// number done.
pub fn run(
    sources: &[(String, String)],
    count: usize,
    deep: usize,
    seed: u64,
    budget: Duration,
    progress: &mut dyn FnMut(usize),
) -> FuzzSummary {
    let mut summary = FuzzSummary::default();
    if sources.is_empty() {
        return summary;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for i in 0..count {
        let (name, text) = &sources[rng.random_range(0..sources.len())];
        let edits = rng.random_range(1..5);
        let mutant = mutate(text, edits, &mut rng);
        summary.mutants += 1;
        let here = format!("{name} mutant {i}");
        let parsed = summary.guarded(&here, "check", || crate::front::parse_spec(&mutant, name));
        let spec = match parsed {
            Some(Ok(spec)) => spec,
            Some(Err(d)) => {
                summary.refused += 1;
                summary.unlocated += d.iter().filter(|d| d.line == 0).count();
                progress(i + 1);
                continue;
            }
            None => {
                progress(i + 1);
                continue;
            }
        };
        summary.accepted += 1;
        if summary
            .guarded(&here, "compile", || {
                crate::compile(&spec, &crate::back::smtlib::SmtOptions::default())
            })
            .is_some()
        {
            summary.compiled += 1;
        }
        if summary.accepted <= deep {
            deep_stages(&spec, budget, &mut summary, &here);
        }
        progress(i + 1);
    }
    summary
}

/// Simulate, verify and synthesize the first problem of `spec` with small
/// budgets (the results do not matter; how the stages end does).
fn deep_stages(spec: &crate::ir::Spec, budget: Duration, summary: &mut FuzzSummary, here: &str) {
    use crate::symbolic::rational::Rational;
    let Some(problem) = spec.problems.first() else {
        return;
    };
    // Held inputs left open get the middle of their family range, or 0.
    let mut p = problem.clone();
    for (i, v) in p.input_values.iter_mut().enumerate() {
        if v.is_none() {
            let mid = problem
                .family
                .as_ref()
                .and_then(|f| f.inputs.iter().find(|r| r.0 == i))
                .map(|(_, lo, hi)| (lo + hi) / Rational::from_integer(2.into()));
            *v = Some(mid.unwrap_or_else(|| Rational::from_integer(0.into())));
        }
    }
    let horizon = p.horizon.as_ref().map_or(1.0, to_f64).clamp(1e-3, 2.0);
    let mut settings = crate::sim::simulate::Settings::new(horizon);
    settings.samples = 4;
    let simulated = summary.guarded(here, "simulate", || {
        use crate::sim::simulate::{Backend, CompiledField, initial_box, simulate};
        if let (Ok(field), Ok(initial)) = (
            CompiledField::new(spec, &p, Backend::Interpreter),
            initial_box(spec, &p),
        ) && field.inputs.is_empty()
        {
            let f = crate::sim::integrate::Field::new(field.function.as_ref(), vec![]);
            let _ = simulate(&f, &initial, &settings);
        }
    });
    summary.simulated += usize::from(simulated.is_some());
    if let Some(cert) = p.certificates.first() {
        let options = crate::verify::Options {
            timeout: budget,
            deadline: Some(std::time::Instant::now() + budget),
            ..crate::verify::Options::default()
        };
        let verified = summary.guarded(here, "verify", || {
            crate::verify::verify(spec, &p, &cert.coefficients, &options)
        });
        summary.verified += usize::from(verified.is_some());
    }
    let options =
        crate::synth::SynthOptions::new(budget, p.mode, crate::synth::bloats_of(&p), settings);
    let synthesized = summary.guarded(here, "synth", || {
        crate::synth::synthesize(spec, &p, &options)
    });
    summary.synthesized += usize::from(synthesized.is_some());
}
