//! The online certifier shared by `certify`/`evaluate` and the planner: a
//! predicted certificate is verified on the instance's working region, and
//! when that fails, the variants a policy derives from it (a fitted level,
//! wider-box queries) are verified in turn. Only the verifier's proof
//! certifies; the policy only decides what is tried and for how long.
//! Repair by CEGIS, when nothing here is proved, is the caller's.

use crate::ir::{Mode, Problem, Spec};
use crate::model::BarrierModel;
use crate::model::instance::Instance;
use crate::sim::region::{Bloat, WorkingRegion};
use crate::symbolic::rational::exact_all;
use crate::verify::{self, Report, Verdict};
use serde::Serialize;
use std::time::{Duration, Instant};

/// How a certificate was obtained online.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CertifyPath {
    /// The prediction verified as is.
    Predicted,
    /// The prediction failed; a variant fitted to this instance verified:
    /// the prediction with its constant term lowered to cover the initial
    /// box (see [`super::metann::fit_level`]), or the network's prediction
    /// for a wider box ([`super::metann::INFLATIONS`]) at such a level. No
    /// search; not counted as first-shot.
    Fitted,
    /// The prediction failed; CEGIS seeded from it succeeded.
    Repaired,
    /// Neither within the budget.
    Failed,
}

impl CertifyPath {
    /// How the certificate came about, as a phrase for messages.
    pub fn describe(self) -> &'static str {
        match self {
            CertifyPath::Predicted => "proved as predicted",
            CertifyPath::Fitted => "proved after fitting the prediction to the instance",
            CertifyPath::Repaired => "proved after repairing the prediction by a seeded search",
            CertifyPath::Failed => "not certified",
        }
    }
}

impl CertifyPath {
    /// The spelling used in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            CertifyPath::Predicted => "predicted",
            CertifyPath::Fitted => "fitted",
            CertifyPath::Repaired => "repaired",
            CertifyPath::Failed => "failed",
        }
    }
}

/// Variants of a failed prediction, given the prediction and the report of
/// its last verification.
pub type Variants<'a> = dyn Fn(&[f64], &Report) -> Vec<Vec<f64>> + 'a;

/// What differs between the callers of [`prove_prediction`].
pub struct CertifyPolicy<'a> {
    /// Bloat values each candidate is verified on, in order; the first
    /// proof wins.
    pub bloats: &'a [Bloat],
    /// The working region a bloat value gives (the simulated region
    /// bloated; the planner widens it to contain its enclosure).
    pub region: &'a dyn Fn(Bloat) -> WorkingRegion,
    /// The conditions to prove.
    pub mode: Mode,
    /// The most time one verification may take (at least 5 ms, at most
    /// what is left before the deadline).
    pub check_timeout: Duration,
    /// When the whole certification must be done.
    pub deadline: Instant,
    /// Variants to try after the prediction failed, given the prediction
    /// and the report of its last verification.
    pub variants: &'a Variants<'a>,
    /// Prepared atoms shared with other certifications (see
    /// [`verify::Options::atoms`]).
    pub atoms: Option<&'a std::sync::Arc<crate::verify::prover::AtomCache>>,
}

/// A proved candidate.
pub struct Proved {
    /// Predicted or fitted.
    pub path: CertifyPath,
    /// Its coefficients (exactly these were verified).
    pub coefficients: Vec<f64>,
    /// The bloat value of the region it was proved on.
    pub bloat: Bloat,
    /// That region.
    pub region: WorkingRegion,
    /// The verifier's report.
    pub report: Report,
    /// For a fitted variant: why the prediction itself was not proved.
    pub prediction_failure: Option<String>,
}

/// Why no candidate was proved.
pub struct NotProved {
    /// The first condition of the prediction's last verification that was
    /// not proved (`"init invalid"`, say).
    pub prediction_failure: Option<String>,
    /// The last verification's report, if any ran.
    pub last_report: Option<Report>,
}

/// The first condition of a report that was not proved.
fn first_unproved(report: &Report) -> Option<&verify::ConditionReport> {
    report
        .conditions
        .iter()
        .find(|c| c.verdict != Verdict::Valid)
}

/// The first condition of a report that was not proved, as `name verdict`.
pub fn first_failure(report: &Report) -> Option<String> {
    first_unproved(report)
        .map(|c| format!("{} {}", c.name, format!("{:?}", c.verdict).to_lowercase()))
}

/// Verifies `prediction`, then the policy's variants of it, on the
/// instance (`spec`, `problem`, with `model` built for it).
pub fn prove_prediction(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    prediction: &[f64],
    policy: &CertifyPolicy<'_>,
) -> Result<Proved, NotProved> {
    let mut candidates = vec![(CertifyPath::Predicted, prediction.to_vec())];
    let mut not_proved = NotProved {
        prediction_failure: None,
        last_report: None,
    };
    let mut k = 0;
    while k < candidates.len() {
        let (path, coefficients) = candidates[k].clone();
        k += 1;
        match prove_on_bloats(spec, problem, model, &coefficients, policy) {
            Ok((bloat, region, report)) => {
                return Ok(Proved {
                    path,
                    coefficients,
                    bloat,
                    region,
                    report,
                    prediction_failure: not_proved.prediction_failure,
                });
            }
            Err(Some(report)) => {
                if path == CertifyPath::Predicted {
                    not_proved.prediction_failure = first_failure(&report);
                    for v in (policy.variants)(&coefficients, &report) {
                        candidates.push((CertifyPath::Fitted, v));
                    }
                }
                not_proved.last_report = Some(report);
            }
            Err(None) => {}
        }
    }
    Err(not_proved)
}

/// Verifies `coefficients` on each of the policy's bloat values in turn:
/// the first proof, or the report of the last verification. An `init`
/// failure ends the search early: that condition does not depend on the
/// region, so larger bloat values cannot help.
fn prove_on_bloats(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    coefficients: &[f64],
    policy: &CertifyPolicy<'_>,
) -> Result<(Bloat, WorkingRegion, Report), Option<Report>> {
    let exact = exact_all(coefficients);
    let mut last = None;
    for &bloat in policy.bloats {
        let region = (policy.region)(bloat);
        let (vspec, vproblem) = Instance::of(spec, problem)
            .with_region(region.to_shape())
            .with_mode(policy.mode)
            .into_parts();
        let left = policy.deadline.saturating_duration_since(Instant::now());
        let vo = verify::Options {
            timeout: left.min(policy.check_timeout).max(Duration::from_millis(5)),
            early_exit: true,
            atoms: policy.atoms.cloned(),
            ..verify::Options::default()
        };
        let report = verify::verify_with(&vspec, &vproblem, model, &exact, &vo);
        if report.verdict == Verdict::Valid {
            return Ok((bloat, region, report));
        }
        let init_first = first_unproved(&report).is_some_and(|c| c.name == "init");
        last = Some(report);
        if init_first {
            break;
        }
    }
    Err(last)
}
