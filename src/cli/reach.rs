//! `reachbc reach`: a certified over-approximation of where the system can
//! go, said plainly: the set `{B <= 0} ∩ Xb`, the certificate with rounded
//! coefficients (exact in `--json`), what the proof guarantees, and a
//! picture.

use super::args::{ReachArgs, SynthArgs, SynthRegionArg};
use super::synth::{NOT_CERTIFIED, Run, plot_certificate, region_words, synthesize_at};
use super::{CliError, Outcome};
use reachbc::back::OutputFile;
use reachbc::ir::{Problem, Spec};
use reachbc::synth;
use serde_json::{Value, json};

/// `reachbc reach`.
pub fn run(args: &ReachArgs) -> Result<Outcome, CliError> {
    let a = &args.synth;
    let (run, attempts) = strongest(a)?;
    let spec = &run.spec;
    let problem = &spec.problems[run.problem];
    super::common::eprint_problem_warnings(spec, problem, &a.target.spec);
    let mut value = serde_json::to_value(&run.record).unwrap_or(Value::Null);
    let mut text = String::new();
    if attempts.len() > 1 {
        text.push_str("templates tried:\n");
        for t in &attempts {
            // The region is named when it is not the default.
            let region = match t.region {
                "simulated" => String::new(),
                r => format!(" on the {r} region"),
            };
            let settled = if t.settled {
                " after a settling enclosure"
            } else {
                ""
            };
            text.push_str(&format!(
                "  {}{settled}{region}, degree {}: {} in {:.2} s{}\n",
                t.mode,
                t.degree,
                match (&t.guarantee, t.certified) {
                    (Some(g), true) => format!("certified ({g})"),
                    (None, true) => "certified".to_string(),
                    _ => "not certified".to_string(),
                },
                t.seconds,
                t.failure
                    .as_deref()
                    .map(|f| format!(" ({f})"))
                    .unwrap_or_default()
            ));
        }
    }
    if let Value::Object(m) = &mut value {
        m.insert(
            "attempts".into(),
            serde_json::to_value(&attempts).unwrap_or(Value::Null),
        );
    }
    if run.result.certified {
        let states = run.ispec.states.join(", ");
        let set = format!("{{({states}) : B <= 0}}");
        let claim = match (
            run.record
                .guarantee
                .as_ref()
                .map(|g| (g.kind.as_str(), g.horizon)),
            &run.record.settle,
        ) {
            (Some(("all-time", _)), Some(st)) => format!(
                "every trajectory from X0 stays in a validated enclosure up to t = {} and in {set} ∩ Xb after it, for all time",
                st.time
            ),
            (Some(("all-time", _)), None) => {
                format!("every trajectory from X0 stays in {set} ∩ Xb for all time")
            }
            (Some(("horizon", Some(t))), _) => {
                format!("every trajectory from X0 stays in {set} ∩ Xb for t in [0, {t}]")
            }
            _ => format!(
                "every trajectory from X0 stays in {set} while it stays in Xb (that it stays in Xb is not shown)"
            ),
        };
        text.push_str(&format!(
            "reach set of `{}` / `{}`: certified\n  {claim}, with\n    B = {}\n    Xb = {}\n",
            spec.name,
            problem.name,
            super::common::rounded_polynomial(&run.record),
            region_words(&run),
        ));
        if let Some(g) = &run.record.guarantee {
            text.push_str(&format!("  {}\n", synth::guarantee::describe(g)));
        }
        text.push_str("  (coefficients rounded to 4 significant digits here; exact in --json)\n");
        if let Value::Object(m) = &mut value {
            let reach_set = if run.record.settle.is_some() {
                "the settling enclosure ∪ ({B <= 0} ∩ Xb)"
            } else {
                "{B <= 0} ∩ Xb"
            };
            m.insert("reach_set".into(), json!(reach_set));
        }
    } else {
        text.push_str(&format!(
            "reach set of `{}` / `{}`: no certificate found ({})\n",
            spec.name,
            problem.name,
            run.result.failure.as_deref().unwrap_or("unknown reason")
        ));
        let timeout = a.timeout.unwrap_or(TIMEOUT);
        if let Some(hint) = longer_timeout_hint(&attempts, timeout) {
            text.push_str(&format!("  {hint}\n"));
        }
    }
    if let Some(hint) = declared_region_hint(spec, problem, a.region) {
        text.push_str(&format!("  {hint}\n"));
    }
    if let Some(path) = &a.plot.plot {
        plot_certificate(
            spec,
            problem,
            &run.result,
            &run.initial,
            run.drawn_enclosure(),
            a.plot.axes.as_deref(),
            path,
        )?;
        text.push_str(&format!("  picture: {}\n", path.display()));
    }
    if let Some(dir) = &args.out {
        let files = output_files(a, &run, &text)?;
        let written = super::compile::write_owned_tree(dir, &files)?;
        text.push_str(&format!(
            "  wrote {} file(s) under {}: reach.svg (the picture), reach.txt (this report){}\n",
            written.len(),
            dir.display(),
            if run.result.certified {
                ", certificate.json (for `verify --certificate-file`), model.txt and the SMT-LIB files of each condition for z3, cvc5 and dReal"
            } else {
                ""
            }
        ));
        if let Value::Object(m) = &mut value {
            m.insert("out".into(), json!(dir.display().to_string()));
            m.insert("files".into(), json!(written));
        }
    }
    Ok(Outcome {
        text,
        value,
        code: if run.result.certified {
            0
        } else {
            NOT_CERTIFIED
        },
    })
}

/// What to say when the problem declares a working region and `reach` was
/// not asked to prove on it (`--region` is `simulated` by default):
/// FOSSIL-style statements (the flow condition on the domain) are proved
/// on the declared one.
fn declared_region_hint(
    spec: &reachbc::ir::Spec,
    problem: &reachbc::ir::Problem,
    region: SynthRegionArg,
) -> Option<String> {
    let declared = problem.working_region?;
    (region != SynthRegionArg::Declared).then(|| {
        format!(
            "hint: the problem declares `working_region: {}`; `--region declared` proves on it instead",
            spec.sets[declared].name
        )
    })
}

/// What to say when no attempt was certified but some ended for want of
/// time (a condition left `unknown` by the provers, a learner or a program
/// out of time): a longer `--timeout` may then certify what this one did
/// not (a 4-D coupled oscillator with a cubic term, not certified at 10 s,
/// was at 60 s). `None` when every attempt ended for a reason time does not
/// change.
fn longer_timeout_hint(attempts: &[Attempt], timeout: std::time::Duration) -> Option<String> {
    const FOR_WANT_OF_TIME: [&str; 5] = [
        " unknown",
        "time ran out",
        "out of time",
        "would take about",
        "not proved in time",
    ];
    if attempts.iter().any(|t| t.certified) {
        return None;
    }
    let short = attempts.iter().any(|t| {
        t.failure
            .as_deref()
            .is_some_and(|f| FOR_WANT_OF_TIME.iter().any(|w| f.contains(w)))
    });
    short.then(|| {
        let now = timeout.as_secs_f64();
        format!(
            "hint: some attempts ended for want of time (conditions left `unknown`, or a search out of time) within --timeout {now}s; a longer one (say --timeout {}s) may certify it",
            (now * 6.0).ceil()
        )
    })
}

/// `reach`'s time budget without `--timeout`: longer than `synth`'s, as
/// it is shared by the degrees it tries.
pub const TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// The share of `--timeout` that `reach`'s stages are planned in. Some
/// work does not look at the clock (building a large template's model, a
/// solver's setup), and each stage may end a little late; the rest keeps
/// those overruns within the command's wall limit (5% over `--timeout`),
/// which otherwise ends the run and loses the report of every stage done
/// (a 6-D run with a 924-term degree-6 stage, at 10 s).
const PLANNED_SHARE: f64 = 0.92;

/// Highest template degree `reach` escalates to.
const MAX_ESCALATED_DEGREE: u32 = 6;

/// One mode and template degree `reach` tried.
#[derive(serde::Serialize)]
struct Attempt {
    mode: &'static str,
    /// Closed mode from the box at `T` of a settling enclosure
    /// (`synth --settle`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    settled: bool,
    /// The working region: `simulated`, `declared` or `enclosed`.
    region: &'static str,
    degree: u32,
    certified: bool,
    /// What a certified attempt proves (`all-time`, `horizon`, `until-exit`).
    #[serde(skip_serializing_if = "Option::is_none")]
    guarantee: Option<String>,
    seconds: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    failure: Option<String>,
}

/// The strongest guarantee `reach` finds within its budget: the problem's
/// own mode first (with [`escalate`]); then, in the time left and each
/// while what is proved is weaker than the stage can prove, working-region
/// mode on the octagon of validated enclosures (when the region is the
/// simulated one), whose certificate holds on `[0, T]` with nothing
/// assumed, or for all time after a return to a section; then closed mode
/// at the first degree (unless `--mode` was given), whose certificate is
/// invariant for all time; closed mode after a settling enclosure; closed
/// mode's higher degrees. The stages share the time by weight; where
/// simulations show the trajectories converging onto a cycle, the enclosed
/// stage looks for a return first, at one degree, with
/// [`RETURN_FIRST_SHARE`] of it. A later result replaces the earlier only
/// when its guarantee is stronger. Every attempt is listed. A problem
/// declared closed goes the other way ([`closed_or_horizon`]).
fn strongest(a: &SynthArgs) -> Result<(Run, Vec<Attempt>), CliError> {
    let total = a.timeout.unwrap_or(TIMEOUT).mul_f64(PLANNED_SHARE);
    let start = std::time::Instant::now();
    if a.mode.is_none() && !a.sound_horizon && a.region == SynthRegionArg::Simulated {
        let spec = super::common::load(&a.target.spec)?;
        let problem = super::common::pick_problem(&spec, a.target.problem.as_deref())?;
        if problem.mode == reachbc::ir::Mode::Closed {
            return closed_or_horizon(a, &spec, problem, total);
        }
    }
    let (mut run, mut attempts) = escalate(a, total)?;
    // Whether `r` is certified with one of `kinds` as its guarantee.
    let proves = |r: &Run, kinds: &[&str]| {
        r.result.certified
            && r.record
                .guarantee
                .as_ref()
                .is_some_and(|g| kinds.contains(&g.kind.as_str()))
    };
    if a.sound_horizon {
        return Ok((run, attempts));
    }
    // Each stronger attempt with the guarantees it improves on: closed
    // mode's all-time one improves on both others, the enclosed region's
    // horizon one on until-exit only.
    // Each with its weight in the time left: the settling stage is cheap
    // where it works (its enclosure decides quickly, and the invariant
    // needs to hold only the small box at `T`).
    let mut stronger: Vec<(SynthArgs, &[&str], f64)> = Vec::new();
    // First the enclosed region's horizon guarantee (nothing assumed),
    // where the problem's mode proved only until-exit: it is cheap where
    // the enclosure holds (Laub-Loomis W = 0.1: 2 s), and closed mode's
    // stages after it still replace it when they prove theirs. Last, the
    // stages before could leave it no time (closed mode in many states
    // often runs past its share).
    let enclosed = (a.region == SynthRegionArg::Simulated
        && a.mode
            .is_none_or(|m| m == super::args::ModeArg::WorkingRegion))
    .then(|| SynthArgs {
        mode: Some(super::args::ModeArg::WorkingRegion),
        region: SynthRegionArg::Enclosed,
        ..a.clone()
    });
    // Whether the enclosed stage is for a return to a section, with
    // [`RETURN_FIRST_SHARE`] of the time left (see `closed_or_horizon`).
    let mut return_first = false;
    if let Some(next) = enclosed {
        // How the simulated crossings of a section contract, if some
        // section is proposed: simulated once, for both uses below.
        let returns = (a.degree.is_none() || proves(&run, &["horizon"]))
            .then(|| return_contraction(&run))
            .flatten();
        // Where the problem's own region already proved a horizon, the
        // enclosed region is worth trying only for a return to a section
        // (all time): where simulations show trajectories coming back.
        let improves_on: &[&str] = if proves(&run, &["horizon"]) && returns.is_some() {
            &["until-exit", "horizon"]
        } else {
            &["until-exit"]
        };
        if a.degree.is_none() && converging(returns) {
            return_first = true;
            let template = &run.spec.templates[run.spec.problems[run.problem].template];
            let next = SynthArgs {
                degree: Some(template.degree),
                ..next
            };
            stronger.push((next, &["until-exit", "horizon"], ENCLOSED_WEIGHT));
        } else {
            stronger.push((next, improves_on, ENCLOSED_WEIGHT));
        }
    }
    if a.mode.is_none() {
        let closed_at = |degree: Option<u32>| SynthArgs {
            mode: Some(super::args::ModeArg::Closed),
            degree,
            ..a.clone()
        };
        // Closed mode from X0 at the first degree, then the settling stage,
        // then closed mode's higher degrees: the settling stage is cheap
        // where it works (a quadratic Lyapunov candidate near a rest
        // point, proved as is), while the higher degrees are costly in many
        // states (1716 terms at degree 6 in 7).
        let template = &run.spec.templates[run.spec.problems[run.problem].template];
        // Closed mode has no certificate of degree 1 (`{B <= 0}` is a
        // half-space): unless `--degree` says otherwise, its first degree is
        // 2, with the first degree's share (FOSSIL's `hi_ord_4`, an affine
        // template, needs about 1 s for its quadratic).
        let first = match a.degree {
            Some(d) => d,
            None => template.degree.max(2),
        };
        let higher: Vec<u32> = match a.degree {
            Some(_) => Vec::new(),
            None => escalated_degrees(first, reachbc::ir::Mode::Closed)
                .into_iter()
                .take_while(|&d| reachbc::ir::TooManyTerms::check(template, d).is_ok())
                .collect(),
        };
        let closed_weight = if higher.is_empty() { 1.0 } else { 0.5 };
        stronger.push((
            closed_at(Some(first)),
            &["until-exit", "horizon"],
            closed_weight,
        ));
        // At the first degree only: its whole share for the enclosure and
        // the Lyapunov candidate's check (Laub-Loomis, 7 states: 0.5 s and
        // 0.7 s), where escalating gave it half.
        let settle_at = SynthArgs {
            degree: Some(first),
            ..settling(a)
        };
        stronger.push((settle_at, &["until-exit", "horizon"], SETTLE_WEIGHT));
        for &d in &higher {
            let weight = 0.5 / higher.len() as f64;
            stronger.push((closed_at(Some(d)), &["until-exit", "horizon"], weight));
        }
    }
    if return_first {
        // Its weight against the stages after it, as a share of them all.
        let rest: f64 = stronger[1..].iter().map(|s| s.2).sum();
        stronger[0].2 = rest.max(1.0) * RETURN_FIRST_SHARE / (1.0 - RETURN_FIRST_SHARE);
    }
    let weights: Vec<f64> = stronger.iter().map(|s| s.2).collect();
    // No bounded invariant (trajectories that leave every box, or come to
    // rest on a continuum of rest points, seen by closed mode from X0) rules
    // out the settling stage's invariant and every degree of closed mode;
    // a simulation that rules out closed mode rules out its higher
    // degrees.
    let (mut no_invariant, mut ruled_out) = (false, false);
    for (k, (next, improves_on, weight)) in stronger.into_iter().enumerate() {
        let closed_from_x0 = !next.settle && next.mode == Some(super::args::ModeArg::Closed);
        if (next.settle && no_invariant) || (closed_from_x0 && (no_invariant || ruled_out)) {
            continue;
        }
        // The time left, shared by the stages still to come by weight.
        let to_come: f64 = weights[k..].iter().sum();
        let left = total
            .saturating_sub(start.elapsed())
            .mul_f64(weight / to_come);
        if left.is_zero() {
            break;
        }
        if !proves(&run, improves_on) {
            continue;
        }
        let end = stage(&next, left, &mut run, &mut attempts);
        no_invariant |= end.no_invariant;
        ruled_out |= closed_from_x0 && end.rules_out;
    }
    Ok((run, attempts))
}

/// Runs one more stage, `next` (with [`escalate`]) within `left`, adding
/// its attempts; a certified result with a stronger guarantee
/// ([`strength`]) replaces `run`, and says so. A stage
/// may not apply where the problem's mode did (a declared region that is
/// not convex, a field the enclosure loses): that is one more failed
/// attempt, and what was proved before stays the result.
fn stage(
    next: &SynthArgs,
    left: std::time::Duration,
    run: &mut Run,
    attempts: &mut Vec<Attempt>,
) -> StageEnd {
    match escalate_within(next, left) {
        Ok((r, more)) => {
            attempts.extend(more);
            let end = StageEnd {
                certified: r.result.certified,
                no_invariant: r.result.no_bounded_invariant,
                rules_out: r.result.simulation_rules_out,
            };
            // Only a stronger guarantee replaces what was proved (the last
            // stage, for a return, may prove the horizon again).
            if end.certified && strength(&r) > strength(run) {
                *run = r;
            } else if let (Some(note), Some(g)) = (r.return_note, run.record.guarantee.as_mut()) {
                // Why the stronger guarantee was not shown is worth saying.
                if g.kind != "all-time" && !g.notes.contains(&note) {
                    g.notes.push(note);
                }
            }
            end
        }
        Err(e) => {
            attempts.push(failed_attempt(next, &e, run.mode, attempts[0].degree));
            StageEnd {
                certified: false,
                no_invariant: false,
                rules_out: false,
            }
        }
    }
}

/// The attempt of a stage, `next`, that ended in the error `e` (`mode` and
/// `degree`: what it had, where `next` does not say).
fn failed_attempt(next: &SynthArgs, e: &CliError, mode: reachbc::ir::Mode, degree: u32) -> Attempt {
    Attempt {
        mode: if next.settle {
            "closed"
        } else {
            next.mode.map_or(mode, Into::into).as_str()
        },
        settled: next.settle,
        region: region_name(next.region),
        degree: next.degree.unwrap_or(degree),
        certified: false,
        guarantee: None,
        seconds: 0.0,
        failure: Some(e.to_string()),
    }
}

/// Where simulations of `run`'s instance from X0's box show trajectories
/// coming back to a section, how their crossings contract (see
/// [`synth::guarantee::may_return`]).
fn return_contraction(run: &Run) -> Option<f64> {
    let initial = super::synth::initial_of(&run.ispec, &run.iproblem, &run.initial);
    synth::guarantee::may_return(&run.ispec, &run.iproblem, &initial, run.horizon)
}

/// Whether crossings that contract by `contraction` converge onto a cycle
/// (a neutral one's do not).
fn converging(contraction: Option<f64>) -> bool {
    contraction.is_some_and(|c| c < synth::guarantee::NEUTRAL_CONTRACTION)
}

/// Whether simulations of `a`'s instance of `problem` (formed as `synth`
/// forms it) show trajectories converging onto a cycle that they come back
/// to: its crossings contract (see [`synth::guarantee::may_return`]). An
/// input the instance cannot be formed from says no (the stages report it).
fn converges_onto_a_cycle(a: &SynthArgs, spec: &Spec, problem: &Problem) -> bool {
    let (Ok(start), Ok(horizon)) = (
        super::synth::start_of(spec, problem, a),
        super::common::horizon_of(problem),
    ) else {
        return false;
    };
    let base = reachbc::model::instance::Instance::of(spec, problem)
        .with_inputs(&start.inputs)
        .with_input_ranges(&start.ranges);
    let (ispec, iproblem) = super::synth::started(base, start.keep_set, &start.initial);
    let initial = super::synth::initial_of(&ispec, &iproblem, &start.initial);
    converging(synth::guarantee::may_return(
        &ispec, &iproblem, &initial, horizon,
    ))
}

/// How strong a run's result is: 0 not certified, 1 until-exit, 2 a
/// horizon, 3 all time.
fn strength(run: &Run) -> u8 {
    let kind = run.record.guarantee.as_ref().map(|g| g.kind.as_str());
    match (run.result.certified, kind) {
        (false, _) => 0,
        (true, Some("all-time")) => 3,
        (true, Some("horizon")) => 2,
        (true, _) => 1,
    }
}

/// [`escalate`] within `left`, waited for a quarter longer (and 0.2 s):
/// a solver call that ignores its clock (an SOS program, an LP) may run
/// past a stage's share, and waiting for it would let the command's wall
/// limit end the run and lose what the earlier stages proved. A stage not
/// done by then is left running on its thread, and reported out of time.
fn escalate_within(
    next: &SynthArgs,
    left: std::time::Duration,
) -> Result<(Run, Vec<Attempt>), CliError> {
    let (sender, receiver) = std::sync::mpsc::channel();
    let args = next.clone();
    std::thread::Builder::new()
        .name("reach-stage".into())
        .spawn(move || {
            // The receiver is gone when the stage was given up on.
            let _ = sender.send(escalate(&args, left));
        })
        .map_err(|e| CliError::Io(format!("cannot start a stage: {e}")))?;
    let patience = left + left / 4 + std::time::Duration::from_millis(200);
    receiver.recv_timeout(patience).unwrap_or_else(|_| {
        Err(CliError::NotProved(format!(
            "the stage ran past its share of the time ({:.2} s) and was given up",
            left.as_secs_f64()
        )))
    })
}

/// How a stage of [`strongest`] ended.
struct StageEnd {
    /// Its result replaced the run.
    certified: bool,
    /// Its simulation showed that no bounded invariant holds the
    /// trajectories (closed mode; see `Synthesis::no_bounded_invariant`).
    no_invariant: bool,
    /// Its simulation ruled out every certificate of its mode (see
    /// `Synthesis::simulation_rules_out`).
    rules_out: bool,
}

/// The enclosed region's weight in the time `reach` shares among its
/// stages: its escalation gives the first degree half of it, and FOSSIL's
/// `hi_ord_8` (8 states, an affine template) needs about 1.8 s there.
const ENCLOSED_WEIGHT: f64 = 1.5;

/// The settling stage's weight in the time `reach` shares among its stages
/// (closed mode from X0 weighs 1 over its degrees, the enclosed region
/// [`ENCLOSED_WEIGHT`]).
const SETTLE_WEIGHT: f64 = 1.0;

/// `a` as closed mode after a settling enclosure (`synth --settle`).
fn settling(a: &SynthArgs) -> SynthArgs {
    SynthArgs {
        settle: true,
        mode: None,
        ..a.clone()
    }
}

/// The share of `reach`'s time that a problem declared closed gives closed
/// mode before [`closed_or_horizon`] falls back: the bundled closed
/// problems and every closed system measured that was certified at all
/// took under a fifth of the default 10 s.
const CLOSED_FIRST_SHARE: f64 = 0.9;

/// The share of `reach`'s time (of the time left after the problem's own
/// mode, for a working-region problem) that a return to a section gets
/// before closed mode, where simulations show the trajectories converging
/// onto a cycle (see [`closed_or_horizon`]): the search for a return takes
/// three fifths of it, and Van der Pol's with `mu = 2` needs 2.3 s.
const RETURN_FIRST_SHARE: f64 = 0.6;

/// [`strongest`] for a problem declared closed: closed mode (all time)
/// first, with [`CLOSED_FIRST_SHARE`] of `total`; before it, where
/// simulations show the trajectories converging onto a cycle, a return to
/// a section on the enclosed region (all time too), with
/// [`RETURN_FIRST_SHARE`]. Where nothing proves all time (no invariant
/// exists, or none was found), a reach set that holds on `[0, T]` is still
/// worth having, so closed mode after a settling enclosure, then
/// working-region mode follow: on the octagon of a validated enclosure
/// (`horizon`, nothing assumed; unless the return's stage tried it), then
/// on the simulated hull (`until-exit`), until one is certified. A
/// simulation that enters the unsafe set rules them all out, and ends the
/// search; one that leaves every box rules out closed mode only.
fn closed_or_horizon(
    a: &SynthArgs,
    spec: &Spec,
    problem: &Problem,
    total: std::time::Duration,
) -> Result<(Run, Vec<Attempt>), CliError> {
    let start = std::time::Instant::now();
    let on_enclosed = SynthArgs {
        mode: Some(super::args::ModeArg::WorkingRegion),
        region: SynthRegionArg::Enclosed,
        ..a.clone()
    };
    // Trajectories converging onto a cycle: an invariant must hold the
    // whole cycle (none of degree <= 6 holds Van der Pol's below its unsafe
    // set, nor the Brusselator's), while a return to a section proves all
    // time from the enclosures alone. It goes first, at the template's own
    // degree (the enclosures are the work, and escalating would build
    // them again at every degree), and what it proves stands unless closed
    // mode proves all time too.
    let (mut returned, mut failed_first) = (None, None);
    if a.degree.is_none() && converges_onto_a_cycle(a, spec, problem) {
        let next = SynthArgs {
            degree: Some(spec.templates[problem.template].degree),
            ..on_enclosed.clone()
        };
        // A return not found (no enclosure at all, say) is one more failed
        // attempt; closed mode follows.
        match escalate_within(&next, total.mul_f64(RETURN_FIRST_SHARE)) {
            Ok(r) if strength(&r.0) == 3 => return Ok(r),
            Ok(r) => returned = Some(r),
            Err(e) => {
                let mode = reachbc::ir::Mode::WorkingRegion;
                failed_first = Some(failed_attempt(&next, &e, mode, 0));
            }
        }
    }
    let (mut run, mut attempts) = escalate(
        a,
        total
            .mul_f64(CLOSED_FIRST_SHARE)
            .saturating_sub(start.elapsed()),
    )?;
    // No bounded invariant rules out closed mode only.
    let done = run.result.certified
        || (run.result.simulation_rules_out && !run.result.no_bounded_invariant);
    if let Some((r, mut before)) = returned.take() {
        before.append(&mut attempts);
        attempts = before;
        if strength(&r) > strength(&run) {
            run = r;
        }
    }
    if let Some(failed) = failed_first.take() {
        attempts.insert(0, failed);
    }
    if done {
        return Ok((run, attempts));
    }
    // Closed mode after a settling enclosure (all time still) where the
    // trajectories stay bounded; then working-region mode (on the enclosed
    // region unless it was tried first).
    let mut fallbacks: Vec<SynthArgs> = Vec::new();
    if !run.result.no_bounded_invariant {
        fallbacks.push(settling(a));
    }
    if !attempts.iter().any(|t| t.region == "enclosed") {
        fallbacks.push(on_enclosed);
    }
    fallbacks.push(SynthArgs {
        mode: Some(super::args::ModeArg::WorkingRegion),
        region: SynthRegionArg::Simulated,
        ..a.clone()
    });
    let stages = fallbacks.len();
    for (k, next) in fallbacks.into_iter().enumerate() {
        // A third of the time left for the settling stage, two thirds of
        // the rest for the enclosed region (its degrees escalate within
        // it), all of it for the last.
        let left = total.saturating_sub(start.elapsed());
        let left = if k + 1 == stages {
            left
        } else if next.settle {
            left / 3
        } else {
            left.mul_f64(2.0 / 3.0)
        };
        if left.is_zero() {
            break;
        }
        // The simulated region's until-exit adds nothing to a horizon.
        if next.region == SynthRegionArg::Simulated && !next.settle && strength(&run) > 0 {
            break;
        }
        if stage(&next, left, &mut run, &mut attempts).certified {
            break;
        }
    }
    Ok((run, attempts))
}

/// `--region`'s value as the attempt lists it.
fn region_name(r: SynthRegionArg) -> &'static str {
    match r {
        SynthRegionArg::Simulated => "simulated",
        SynthRegionArg::Declared => "declared",
        SynthRegionArg::Enclosed => "enclosed",
    }
}

/// Synthesizes at the spec's degree (or `--degree`) and, without
/// `--degree`, at each degree above it that [`escalated_degrees`] lists
/// (within the template size limit) until one is certified, within `total`:
/// the last run and every attempt.
fn escalate(a: &SynthArgs, total: std::time::Duration) -> Result<(Run, Vec<Attempt>), CliError> {
    let start = std::time::Instant::now();
    // Half the budget for the first degree when others may follow.
    let first_budget = if a.degree.is_some() { total } else { total / 2 };
    let mut run = synthesize_at(a, a.degree, first_budget)?;
    let attempt = |r: &Run, degree: u32| Attempt {
        mode: r.mode.as_str(),
        settled: a.settle,
        region: region_name(a.region),
        degree,
        certified: r.result.certified,
        guarantee: r
            .record
            .guarantee
            .as_ref()
            .filter(|_| r.result.certified)
            .map(|g| g.kind.as_str().to_string()),
        seconds: r.result.seconds,
        failure: r.result.failure.clone(),
    };
    // The spec's own template (the run's spec is the spec as loaded).
    let template = &run.spec.templates[run.spec.problems[run.problem].template];
    let first = a.degree.unwrap_or(template.degree);
    let mut attempts = vec![attempt(&run, first)];
    // A trajectory that enters the unsafe set rules out every degree.
    if a.degree.is_some() || run.result.certified || run.result.simulation_rules_out {
        return Ok((run, attempts));
    }
    let degrees: Vec<u32> = escalated_degrees(first, run.mode)
        .into_iter()
        .take_while(|&d| reachbc::ir::TooManyTerms::check(template, d).is_ok())
        .collect();
    for (k, &d) in degrees.iter().enumerate() {
        // Half of the time left for each degree (all of it for the last):
        // a lower degree is cheaper to search and to prove, and the closed
        // mode's widened boxes need their share within it.
        let left = total.saturating_sub(start.elapsed());
        let share = if k + 1 == degrees.len() {
            left
        } else {
            left / 2
        };
        if share.is_zero() {
            break;
        }
        let next = synthesize_at(a, Some(d), share)?;
        attempts.push(attempt(&next, d));
        let done = next.result.certified;
        run = next;
        if done {
            break;
        }
    }
    Ok((run, attempts))
}

/// The degrees [`escalate`] tries after `first`, up to
/// [`MAX_ESCALATED_DEGREE`]. In closed mode the even ones: an odd
/// template's top terms change sign, so an odd `B` is rarely positive on
/// every far face. In working-region mode every degree up to 4, then the
/// even ones: nothing there asks for a bounded sublevel set, and a cubic
/// is what some problems need (FOSSIL's `barr_4` on its domain is
/// certified with a cubic and not with a quadratic; docs/benchmarks.md).
fn escalated_degrees(first: u32, mode: reachbc::ir::Mode) -> Vec<u32> {
    (first + 1..=MAX_ESCALATED_DEGREE)
        .filter(|d| d % 2 == 0 || (mode == reachbc::ir::Mode::WorkingRegion && *d <= 4))
        .collect()
}

/// What `reach --out` writes: the picture, the report, and for a
/// certificate the record and the SMT-LIB files of its conditions, built
/// from the record as `verify --certificate-file` would read it back.
fn output_files(a: &SynthArgs, run: &Run, report: &str) -> Result<Vec<OutputFile>, CliError> {
    let spec = &run.spec;
    let problem = &spec.problems[run.problem];
    let picture = std::env::temp_dir().join(format!("reachbc-reach-{}.svg", std::process::id()));
    let drawn = plot_certificate(
        spec,
        problem,
        &run.result,
        &run.initial,
        run.drawn_enclosure(),
        a.plot.axes.as_deref(),
        &picture,
    )
    .and_then(|()| {
        std::fs::read_to_string(&picture)
            .map_err(|e| CliError::Io(format!("cannot read back {}: {e}", picture.display())))
    });
    let _ = std::fs::remove_file(&picture);
    let mut files = vec![
        OutputFile {
            path: "reach.svg".into(),
            contents: drawn?,
        },
        OutputFile {
            path: "reach.txt".into(),
            contents: report.to_string(),
        },
    ];
    if run.result.certified {
        let record = serde_json::to_string_pretty(&run.record).unwrap_or_default() + "\n";
        let what = "the synthesized certificate";
        let parsed = reachbc::verify::certificate::Record::parse(&record, what)?;
        let (s, p, c) = parsed.apply(&run.ispec, &run.iproblem, what)?;
        files.extend(reachbc::compile_certificate(
            &s,
            &p,
            "certificate",
            &c,
            &reachbc::back::smtlib::SmtOptions::default(),
        ));
        files.push(OutputFile {
            path: "certificate.json".into(),
            contents: record,
        });
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn attempt(certified: bool, failure: Option<&str>) -> Attempt {
        Attempt {
            mode: "closed",
            settled: false,
            region: "simulated",
            degree: 2,
            certified,
            guarantee: None,
            seconds: 1.0,
            failure: failure.map(str::to_string),
        }
    }

    #[test]
    fn working_region_mode_escalates_through_the_cubic_and_closed_mode_by_even_degrees() {
        use reachbc::ir::Mode;
        assert_eq!(escalated_degrees(1, Mode::WorkingRegion), [2, 3, 4, 6]);
        assert_eq!(escalated_degrees(2, Mode::WorkingRegion), [3, 4, 6]);
        assert_eq!(escalated_degrees(4, Mode::WorkingRegion), [6]);
        assert_eq!(escalated_degrees(2, Mode::Closed), [4, 6]);
        assert_eq!(escalated_degrees(3, Mode::Closed), [4, 6]);
        assert!(escalated_degrees(6, Mode::WorkingRegion).is_empty());
    }

    #[test]
    fn a_declared_working_region_is_pointed_to_when_another_was_used() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let (spec, _) = reachbc::load_spec(&root.join("spec/benchmarks/barr_1.yaml")).unwrap();
        let p = spec.problem("fossil").unwrap();
        let hint = declared_region_hint(&spec, p, SynthRegionArg::Simulated).unwrap();
        assert!(hint.contains("`working_region: domain`"), "{hint}");
        assert!(declared_region_hint(&spec, p, SynthRegionArg::Declared).is_none());
        // The tutorial declares none: no hint.
        let (spec, _) = reachbc::load_spec(&root.join("examples/tutorial.yaml")).unwrap();
        assert!(!spec.problems.is_empty());
        for p in &spec.problems {
            assert!(p.working_region.is_none(), "{}", p.name);
            assert!(declared_region_hint(&spec, p, SynthRegionArg::Simulated).is_none());
        }
    }

    #[test]
    fn a_longer_timeout_is_suggested_only_when_time_was_short() {
        let ten = std::time::Duration::from_secs(10);
        let undecided = attempt(false, Some("not proved with bloat 0.1: flow unknown"));
        let refuted = attempt(false, Some("not proved with bloat 0.1: flow invalid"));
        let hint = longer_timeout_hint(&[refuted, undecided], ten).unwrap();
        assert!(hint.contains("--timeout 60s"), "{hint}");
        let refuted = attempt(false, Some("not proved with bloat 0.1: flow invalid"));
        let impossible = attempt(
            false,
            Some("no bounded invariant: the simulated trajectory"),
        );
        assert_eq!(longer_timeout_hint(&[refuted, impossible], ten), None);
        let undecided = attempt(false, Some("the time ran out before the LP learner found"));
        let certified = attempt(true, None);
        assert_eq!(longer_timeout_hint(&[undecided, certified], ten), None);
    }
}
