//! `reachbc synth`: one certified certificate for an instance of a
//! problem (CEGIS), its certificate object and an optional picture.

use super::args::{SynthArgs, SynthRegionArg};
use super::common::{held_inputs, horizon_of, instance, load, pick_problem, plot_axes};
use super::{CliError, Outcome};
use reachbc::ir::{Problem, Spec};
use reachbc::model::instance::Instance;
use reachbc::sim::region::WorkingRegion;
use reachbc::sim::simulate;
use reachbc::symbolic::rational::{self, Rational};
use reachbc::synth;
use reachbc::verify::certificate::{Number, Settle, SoundHorizon};
use serde_json::Value;
use std::path::Path;

/// The budget up to which the Lyapunov seed's check may take all of it
/// (see its use): below it, the search after an unproved seed has too little
/// time to find another certificate in the settled box anyway (`reach`'s
/// settling stage on Laub-Loomis gets about 2 s, of which its enclosure
/// takes 0.6 s and the seed's flow condition about 1 s).
const SEED_CHECK_FULL: std::time::Duration = std::time::Duration::from_secs(5);

/// Exit code of an instance left without a certificate.
pub const NOT_CERTIFIED: u8 = 5;

/// `synth`'s time budget without `--timeout`.
pub const TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// A synthesis run from the command line: the instance, the result and
/// its record (what `synth` and `reach` print).
pub struct Run {
    /// The spec as loaded.
    pub spec: reachbc::ir::Spec,
    /// The problem's index in it.
    pub problem: usize,
    /// The instance's spec and problem (time-augmented for `--sound-horizon`).
    pub ispec: reachbc::ir::Spec,
    /// See `ispec`.
    pub iproblem: reachbc::ir::Problem,
    /// The conditions proved.
    pub mode: reachbc::ir::Mode,
    /// The exact initial box.
    pub initial: Vec<(Rational, Rational)>,
    /// The synthesis.
    pub result: synth::Synthesis,
    /// Its record, with the guarantee.
    pub record: reachbc::verify::certificate::Record,
    /// The horizon simulated.
    pub horizon: f64,
    /// With `--settle`: X0's box and the settling enclosure from it.
    pub settled: Option<(Vec<(Rational, Rational)>, synth::settle::Settling)>,
    /// Whether Xb was the box around a Lyapunov candidate's level set
    /// (`--settle` near a stable rest point, see [`synth::lyapunov`]).
    pub level_set_region: bool,
    /// The working region asked for (`reach`'s stages ask for others than
    /// its own arguments say).
    pub region: SynthRegionArg,
    /// Pieces of X0 that the enclosed region's enclosure took (1: whole).
    pub pieces: usize,
    /// Whether the enclosed region holds enclosures from X0 to a section
    /// and from the section back to it (not of `[0, T]`).
    pub returns: bool,
    /// The tube boxes of the enclosures the enclosed region holds (empty
    /// for another region).
    pub enclosure_tube: Vec<Vec<reachbc::exec::interval::Interval>>,
    /// Why the enclosed region shows no return where simulations show
    /// trajectories coming back (also among the guarantee's notes).
    pub return_note: Option<String>,
}

/// A validated enclosure drawn in a certificate's picture.
pub struct DrawnEnclosure<'a> {
    /// Where X0 is, for a settling enclosure (the certificate's initial
    /// box is then the settled one).
    pub from: Option<&'a [(Rational, Rational)]>,
    /// Every step's tube box.
    pub tube: &'a [Vec<reachbc::exec::interval::Interval>],
    /// The legend's words.
    pub words: &'static str,
}

impl Run {
    /// The validated enclosure that is part of the run's proof, for a
    /// picture: the settling enclosure, or the enclosed region's.
    pub fn drawn_enclosure(&self) -> Option<DrawnEnclosure<'_>> {
        if let Some((from, s)) = &self.settled {
            return Some(DrawnEnclosure {
                from: Some(from),
                tube: &s.tube,
                words: "validated enclosure over the settling time",
            });
        }
        let words = if self.returns {
            "validated enclosures to the section and back: every state, for all time"
        } else {
            "validated enclosure over [0, T]"
        };
        (!self.enclosure_tube.is_empty()).then_some(DrawnEnclosure {
            from: None,
            tube: &self.enclosure_tube,
            words,
        })
    }
}

/// Loads, forms the instance and synthesizes, as `synth` does.
pub fn synthesize(a: &SynthArgs) -> Result<Run, CliError> {
    synthesize_at(a, a.degree, a.timeout.unwrap_or(TIMEOUT))
}

/// [`synthesize`] with the template of total degree `degree` (the spec's
/// when `None`) within `budget`.
pub fn synthesize_at(
    a: &SynthArgs,
    degree: Option<u32>,
    budget: std::time::Duration,
) -> Result<Run, CliError> {
    // The budget covers this whole function: loading, the instance, an
    // enclosed region (an enclosure can take a second) and the search.
    let begun = std::time::Instant::now();
    let spec = load(&a.target.spec)?;
    let problem = pick_problem(&spec, a.target.problem.as_deref())?;
    let template = &spec.templates[problem.template];
    let degree = degree.filter(|&d| d != template.degree);
    let Start {
        keep_set,
        initial,
        inputs,
        ranges,
    } = start_of(&spec, problem, a)?;
    let base = Instance::of(&spec, problem)
        .with_inputs(&inputs)
        .with_input_ranges(&ranges);
    let base = match degree {
        Some(d) => base
            .with_degree(d)
            .map_err(|e| CliError::Input(format!("--degree {d}: {e}")))?,
        None => base,
    };
    let horizon = horizon_of(problem)?;
    // `--settle`: closed mode from the box at `T` of a validated enclosure
    // of every trajectory from X0 (its bounding box) over `[0, T]`.
    let settling = if a.settle {
        if a.mode.is_some_and(|m| m != super::args::ModeArg::Closed) {
            return Err(CliError::Input(
                "--settle proves a closed-mode certificate; it does not combine with --mode working-region".into(),
            ));
        }
        // X0's box: `--initial`'s, the spec's, or a set's bounding box.
        let from = initial.clone();
        let seeded = synth::settle::settle_with_seed(
            base.spec(),
            base.problem(),
            base.model(),
            &from,
            horizon,
            Some(begun + budget / 2),
        )
        .map_err(|why| CliError::NotProved(format!("--settle: {why}")))?;
        Some((from, seeded))
    } else {
        None
    };
    // The quadratic Lyapunov candidate of the settled box, if any, seeds
    // the closed-mode search (checked as is first, then a pull on the LP).
    let lyapunov_seed = settling.as_ref().and_then(|(_, s)| s.seed.clone());
    let (settle_horizon, settling) = match settling {
        Some((from, s)) => (s.horizon, Some((from, s.settling))),
        None => (horizon, None),
    };
    let (keep_set, initial) = match &settling {
        Some((_, settled)) => (false, settled.end.clone()),
        None => (keep_set, initial),
    };
    let (ispec, iproblem) = started(base, keep_set, &initial);
    let (ispec, iproblem) = if a.sound_horizon {
        let t = problem.horizon.clone().expect("checked by horizon_of");
        reachbc::model::time_augmented(&ispec, &iproblem, &t).map_err(CliError::from)?
    } else {
        (ispec, iproblem)
    };
    let mode = if a.settle {
        reachbc::ir::Mode::Closed
    } else {
        a.mode.map_or(iproblem.mode, Into::into)
    };
    let mut sim = simulate::Settings::new(horizon);
    sim.samples = problem.simulation.samples.unwrap_or(32);
    if problem.simulation.box_region {
        sim.kind = reachbc::sim::region::RegionKind::Box;
    }
    let sim_kind = sim.kind;
    sim.seed = a.seed.or(problem.simulation.seed).unwrap_or(0);
    // Trajectories end where they leave the domain.
    sim.domain = simulate::domain_box(&ispec, &iproblem);
    let mut options = synth::SynthOptions {
        learner: a.learner.into(),
        ..synth::SynthOptions::new(budget, mode, synth::bloats_of(problem), sim)
    };
    if let Some(seed) = &lyapunov_seed {
        // Built to be proved: its one long check may take the whole budget
        // per condition up to `SEED_CHECK_FULL`, and half of a longer one
        // (its flow condition takes about 1 s on Laub-Loomis), not the LP
        // learner's 0.8 s. Where it is refuted or left unknown, the search
        // goes on from it with what is left: with a long budget, half.
        options.seed_coefficients = Some(seed.coefficients.clone());
        options.seed_check_limit = (budget / 2).max(budget.min(SEED_CHECK_FULL));
    }
    // Near a stable rest point, closed mode's Xb is the box around the
    // candidate's level set (the simulated hull of trajectories from the
    // settled box hugs that box, and the level set reaches past it).
    let level_set_region = match &lyapunov_seed {
        Some(seed) if a.region == SynthRegionArg::Simulated => {
            // Finite: the candidate is only made with a finite region.
            let rows = synth::exact_box(&seed.region)
                .into_iter()
                .enumerate()
                .map(|(i, (lo, hi))| (i, lo, hi))
                .collect();
            WorkingRegion::from_shape(&reachbc::ir::Shape::Box(rows), ispec.states.len())
        }
        _ => None,
    };
    // What is left of the budget when the search starts.
    let left = |options: &synth::SynthOptions| synth::SynthOptions {
        timeout: budget.saturating_sub(begun.elapsed()),
        ..options.clone()
    };
    // Pieces of X0 that the enclosed region's enclosure took (1: whole).
    let mut pieces = 1;
    // The return to a section the enclosed region holds, if any, and the
    // tube boxes of its enclosures.
    let mut returns = None;
    // The enclosed region's enclosures, for its guarantee.
    let mut evidence = None;
    let mut enclosure_tube = Vec::new();
    // Why no return was shown where trajectories come back, if so.
    let mut return_note = None;
    let result = match a.region {
        SynthRegionArg::Simulated => match &level_set_region {
            Some(region) => {
                synth::synthesize_in(&ispec, &iproblem, region.clone(), &left(&options))?
            }
            None => synth::synthesize(&ispec, &iproblem, &left(&options))?,
        },
        SynthRegionArg::Declared => match declared_region(&ispec, &iproblem) {
            Ok(region) => synth::synthesize_in(&ispec, &iproblem, region, &left(&options))?,
            // Another shape (a ball, an ellipsoid, a polytope): proved on
            // the set itself, sampled in its bounding box.
            Err(_) => {
                let region = declared_bounding_box(&ispec, &iproblem)?;
                let options = synth::SynthOptions {
                    on_declared_set: true,
                    ..left(&options)
                };
                synth::synthesize_in(&ispec, &iproblem, region, &options)?
            }
        },
        SynthRegionArg::Enclosed => {
            let model = reachbc::model::BarrierModel::build(&ispec, &iproblem);
            let exact = initial_of(&ispec, &iproblem, &initial);
            // The split may take three quarters of the budget (a
            // certificate on a region whose tubes miss the unsafe set is
            // quick to find); the search has the rest.
            let region_by = |paths, deadline| {
                synth::guarantee::enclosed_region(
                    &ispec, &iproblem, &model, &exact, horizon, sim_kind, paths, deadline,
                )
                .map_err(|why| CliError::Input(format!("--region enclosed: {why}")))
            };
            let mut enclosed = region_by(
                synth::guarantee::InputPaths::Constant,
                Some(begun + budget.mul_f64(0.75)),
            )?;
            let mut result =
                synth::synthesize_in(&ispec, &iproblem, enclosed.region.clone(), &left(&options))?;
            // Held inputs known by range: in the time left, the region of
            // an enclosure for inputs that vary in time (larger), where a
            // certificate on it holds for them too. What was proved for
            // constant values stays the result otherwise.
            let now = std::time::Instant::now();
            let varying_deadline = now
                + (begun + budget)
                    .saturating_duration_since(now)
                    .mul_f64(synth::guarantee::VARYING_SHARE);
            if result.certified
                && enclosed.returns.is_none()
                && !model.symbolic_inputs.is_empty()
                && begun.elapsed() < budget
                && let Ok(varying) = region_by(
                    synth::guarantee::InputPaths::Varying,
                    Some(varying_deadline),
                )
            {
                let region = varying.region.clone();
                let again = synth::synthesize_in(&ispec, &iproblem, region, &left(&options))?;
                if again.certified {
                    (enclosed, result) = (varying, again);
                }
            }
            pieces = enclosed.pieces;
            returns = enclosed.returns;
            evidence = Some(enclosed.evidence);
            enclosure_tube = enclosed.tube;
            return_note = enclosed.note;
            result
        }
    };
    let mut record = result.to_record(&ispec, mode, &initial, &inputs);
    record.input_ranges = input_ranges_of(&ispec, &iproblem);
    if keep_set {
        // The record's instance is the spec's own initial set.
        record.initial = None;
    }
    record.degree = degree;
    record.guarantee = synth::guarantee::of_synthesis(
        &ispec,
        &iproblem,
        mode,
        &result,
        &initial_of(&ispec, &iproblem, &initial),
        pieces,
        returns.as_ref(),
        evidence.as_ref(),
    );
    if let (Some(g), Some(note)) = (&mut record.guarantee, &return_note) {
        g.notes.push(note.clone());
    }
    if let Some((from, settled)) = &settling {
        let mut settle = Settle::new(&spec.states, settle_horizon, settled.time, from);
        let inputs = reachbc::model::closed_loop(&ispec, &iproblem).1;
        // With held inputs known by range, whether trajectories under
        // inputs that vary in time enter the invariant too, in the time
        // left.
        let coefficients: Option<Vec<Rational>> = result
            .coefficients
            .iter()
            .map(|c| reachbc::symbolic::rational::rational_from_f64(*c))
            .collect();
        let varying = match coefficients {
            Some(coefficients)
                if result.certified
                    && inputs.iter().any(|i| i.range.is_some())
                    && begun.elapsed() < budget =>
            {
                let instance =
                    synth::guarantee::certificate_instance(&ispec, &iproblem, mode, &result);
                let check = reachbc::verify::Options {
                    deadline: Some(begun + budget),
                    ..reachbc::verify::Options::default()
                };
                Some(synth::settle::enters_invariant(
                    instance.spec(),
                    instance.problem(),
                    instance.model(),
                    from,
                    settle_horizon,
                    settled.time,
                    &coefficients,
                    &check,
                ))
            }
            _ => None,
        };
        settle.varying_inputs = varying.as_ref().is_some_and(Result::is_ok);
        if let Some(g) = &mut record.guarantee {
            // The closed-mode guarantee's notes, then the settled one's.
            let mut notes = std::mem::take(&mut g.notes);
            *g = synth::settle::settled_guarantee(settled.time, &inputs, settle.varying_inputs);
            notes.append(&mut g.notes);
            if let Some(Err(why)) = varying {
                notes.push(format!(
                    "a settling enclosure for inputs varying in time did not enter the invariant: {why}"
                ));
            }
            g.notes = notes;
        }
        record.settle = Some(settle);
    }
    if a.sound_horizon {
        // The certificate's last state is time; its proof covers [0, T].
        record.sound_horizon = Some(SoundHorizon {
            time_state: ispec.states.last().cloned(),
            horizon,
        });
    }
    let problem = spec
        .problems
        .iter()
        .position(|p| p.name == problem.name)
        .expect("picked from the spec");
    Ok(Run {
        spec,
        problem,
        ispec,
        iproblem,
        mode,
        initial,
        result,
        record,
        horizon,
        settled: settling,
        level_set_region: level_set_region.is_some(),
        region: a.region,
        pieces,
        returns: returns.is_some(),
        enclosure_tube,
        return_note,
    })
}

/// The problem's declared working region as the region certified on
/// (`--region declared`), or why it cannot be one.
pub fn declared_region(
    spec: &reachbc::ir::Spec,
    problem: &reachbc::ir::Problem,
) -> Result<WorkingRegion, CliError> {
    let set = &spec.sets[problem.region()];
    WorkingRegion::from_shape(&set.shape, spec.states.len()).ok_or_else(|| {
        CliError::Input(format!(
            "--region declared: the working region `{}` must be a box or an octagon that bounds every state",
            set.name
        ))
    })
}

/// The bounding box of the problem's declared working region (any shape),
/// rounded outward, as the region the learner samples in; an error when
/// some state is unbounded.
pub fn declared_bounding_box(
    spec: &reachbc::ir::Spec,
    problem: &reachbc::ir::Problem,
) -> Result<WorkingRegion, CliError> {
    let set = &spec.sets[problem.region()];
    let bounds = reachbc::model::formula::bounding_box(spec, problem.region());
    let rows: Option<Vec<(usize, Rational, Rational)>> = bounds
        .into_iter()
        .enumerate()
        .map(|(i, b)| b.map(|(lo, hi)| (i, lo, hi)))
        .collect();
    rows.and_then(|rows| {
        WorkingRegion::from_shape(&reachbc::ir::Shape::Box(rows), spec.states.len())
    })
    .ok_or_else(|| {
        CliError::Input(format!(
            "--region declared: the working region `{}` must bound every state",
            set.name
        ))
    })
}

/// The working region a run certified on, in words.
pub fn region_words(run: &Run) -> String {
    if run.level_set_region {
        return "a box around the Lyapunov candidate's level set (its bounding box widened by half its radius per state)".to_string();
    }
    match (run.region, run.result.bloat) {
        (SynthRegionArg::Enclosed, _) if run.returns => {
            "the octagon of validated enclosures from X0 to a section and from the section back to it".to_string()
        }
        (SynthRegionArg::Enclosed, _) if run.pieces > 1 => format!(
            "the octagon of a validated enclosure of every trajectory over [0, T] (X0 split into {} pieces)",
            run.pieces
        ),
        (SynthRegionArg::Enclosed, _) => {
            "the octagon of a validated enclosure of every trajectory over [0, T]".to_string()
        }
        (SynthRegionArg::Declared, _) if run.result.on_declared_set => format!(
            "the declared `{}` (as it is)",
            run.ispec.sets[run.iproblem.region()].name
        ),
        (SynthRegionArg::Declared, _) => format!(
            "the declared `{}` (its bounds rounded outward to doubles)",
            run.ispec.sets[run.iproblem.region()].name
        ),
        (SynthRegionArg::Simulated, reachbc::sim::region::Bloat::Absolute(e)) => {
            format!("the simulated hull, bloated by {e}")
        }
        (SynthRegionArg::Simulated, reachbc::sim::region::Bloat::Relative(e)) => {
            format!("the simulated hull, bloated by {e} of its widths")
        }
        (SynthRegionArg::Simulated, reachbc::sim::region::Bloat::Widened(e)) => format!(
            "the simulated hull's bounding box, widened by {e} of its widths (within the domain, where the hull lies inside it)"
        ),
    }
}

/// `reachbc synth`.
pub fn run(a: &SynthArgs) -> Result<Outcome, CliError> {
    let run = synthesize(a)?;
    let Run {
        spec,
        problem,
        mode,
        initial,
        result,
        record,
        horizon,
        ..
    } = &run;
    let problem = &spec.problems[*problem];
    super::common::eprint_problem_warnings(spec, problem, &a.target.spec);
    let value = serde_json::to_value(record).unwrap_or(Value::Null);
    let found_by = match result.learner {
        Some(l) => format!(", found by the {} learner", l.name().to_uppercase()),
        None => String::new(),
    };
    let mut text = format!(
        "problem `{}` ({} mode): {}{found_by} in {:.3} s after {} iteration(s) (simulate {:.3} s, learn {:.3} s, verify {:.3} s)\n",
        problem.name,
        mode.as_str(),
        if result.certified {
            "CERTIFIED"
        } else {
            "NOT CERTIFIED"
        },
        result.seconds,
        result.iterations,
        result.stages.simulate,
        result.stages.learn,
        result.stages.verify
    );
    // A search that tried nothing (ruled out before it began) has no
    // candidate and no region to show.
    if result.certified || result.iterations > 0 {
        let region = region_words(&run);
        text.push_str(&format!(
            "  B(x) = {}   (coefficients to 4 digits; exact in --json)\n  working region Xb: {region}\n",
            super::common::rounded_polynomial(record),
        ));
    }
    if a.sound_horizon {
        text.push_str(&format!(
            "  sound horizon: B(x, t) over t in [0, {horizon}]; a proof shows no trajectory from X0 leaves Xb before then\n"
        ));
    }
    if let Some(g) = &record.guarantee {
        text.push_str(&format!("  {}\n", synth::guarantee::describe(g)));
    }
    if let Some(f) = &result.failure {
        text.push_str(&format!("  {f}\n"));
    }
    if let Some(path) = &a.plot.plot {
        plot_certificate(
            spec,
            problem,
            result,
            initial,
            run.drawn_enclosure(),
            a.plot.axes.as_deref(),
            path,
        )?;
        text.push_str(&format!("  plot written to {}\n", path.display()));
    }
    Ok(Outcome {
        text,
        value,
        code: if result.certified { 0 } else { NOT_CERTIFIED },
    })
}

/// The ranges of the instance's held inputs known only by range, as a
/// record states them (`None` without such inputs).
pub(super) fn input_ranges_of(
    spec: &Spec,
    problem: &Problem,
) -> Option<std::collections::BTreeMap<String, (Number, Number)>> {
    let (_, symbolic) = reachbc::model::closed_loop(spec, problem);
    let ranges: std::collections::BTreeMap<_, _> = symbolic
        .into_iter()
        .filter_map(|s| {
            let (lo, hi) = s.range?;
            Some((s.name, (Number::exact_of(&lo), Number::exact_of(&hi))))
        })
        .collect();
    (!ranges.is_empty()).then_some(ranges)
}

/// Where `synth`'s instance starts: X0 and the held inputs' values.
pub(super) struct Start {
    /// Whether X0 stays the spec's own set (it is not a box, and
    /// `--initial` does not replace it): simulation starts inside it.
    pub keep_set: bool,
    /// X0's exact box (`--initial`'s, the spec's, or the set's bounding
    /// box).
    pub initial: Vec<(Rational, Rational)>,
    /// The held inputs' values.
    pub inputs: Vec<(String, Rational)>,
    /// The held inputs known only by range, `(name, lo, hi)`: proved for
    /// every value in it.
    pub ranges: Vec<(String, Rational, Rational)>,
}

/// [`Start`] of `problem` under `a`'s `--initial` and `--input`.
pub(super) fn start_of(spec: &Spec, problem: &Problem, a: &SynthArgs) -> Result<Start, CliError> {
    let keep_set =
        !reachbc::model::instance::initial_is_box(spec, problem) && a.instance.initial.is_none();
    let (initial, held) = if keep_set {
        let hull = reachbc::model::instance::initial_hull(spec, problem)?;
        (
            hull,
            held_inputs(spec, problem, a.instance.input.as_deref())?,
        )
    } else {
        instance(spec, problem, &a.instance)?
    };
    Ok(Start {
        keep_set,
        initial,
        inputs: held.values,
        ranges: held.ranges,
    })
}

/// The spec and problem of `base` started from X0: the box `initial`, or
/// the spec's own set where `keep_set` (see [`Start::keep_set`]).
pub(super) fn started(
    base: Instance,
    keep_set: bool,
    initial: &[(Rational, Rational)],
) -> (Spec, Problem) {
    if keep_set {
        base.into_parts()
    } else {
        base.with_initial(initial).into_parts()
    }
}

/// The instance's initial box, exactly (the time-augmented one adds
/// `t in [0, 0]` to the spec's box).
pub(super) fn initial_of(
    ispec: &Spec,
    iproblem: &Problem,
    initial: &[(Rational, Rational)],
) -> Vec<(Rational, Rational)> {
    reachbc::model::instance::initial_box(ispec, iproblem).unwrap_or_else(|_| initial.to_vec())
}

/// Plots traces, both octagons and the zero level set of a certificate.
pub fn plot_certificate(
    spec: &Spec,
    problem: &Problem,
    result: &synth::Synthesis,
    initial: &[(Rational, Rational)],
    enclosure: Option<DrawnEnclosure<'_>>,
    axes: Option<&str>,
    path: &Path,
) -> Result<(), CliError> {
    let axes = plot_axes(spec, axes)?;
    let b = reachbc::model::combine(&result.basis, &rational::exact_all(&result.coefficients));
    // After a settling enclosure, X0 is where it started, and the
    // enclosure's boxes are drawn (8 steps' boxes to one hull); so are an
    // enclosed region's.
    let from = enclosure.as_ref().and_then(|e| e.from);
    let bounds = synth::float_box(from.unwrap_or(initial));
    let tube_label = enclosure.as_ref().map_or("", |e| e.words);
    let tube: Vec<Vec<(f64, f64)>> = enclosure
        .map(|e| {
            e.tube
                .chunks(8)
                .map(|c| {
                    (0..c[0].len())
                        .map(|k| {
                            c.iter()
                                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| {
                                    (lo.min(b[k].lo), hi.max(b[k].hi))
                                })
                        })
                        .collect()
                })
                .collect()
        })
        .unwrap_or_default();
    let unsafe_set = problem
        .unsafe_set
        .map(|u| reachbc::model::formula::membership(spec, u));
    // A set that is not a box, kept as the spec states it (not replaced by
    // `--initial`): the run's initial box is then its bounding box.
    let kept = !reachbc::model::instance::initial_is_box(spec, problem)
        && reachbc::model::instance::initial_hull(spec, problem).is_ok_and(|h| h == initial);
    let initial_set = kept.then(|| reachbc::model::formula::membership(spec, problem.initial));
    // Proved on a declared set that is not a polygon: drawn as it is.
    let region_set = result
        .on_declared_set
        .then(|| reachbc::model::formula::membership(spec, problem.region()));
    // The plane of a plot of more than two states goes through the centre
    // of the certificate's initial box.
    let centre: Vec<f64> = synth::float_box(initial)
        .iter()
        .map(|(l, h)| 0.5 * (l + h))
        .collect();
    let plot = reachbc::plot::SimulationPlot {
        title: if spec.states.len() > 2 {
            format!(
                "{} / {}: traces, octagons, B = 0 (other states at the centre of X0)",
                spec.name, problem.name
            )
        } else {
            format!(
                "{} / {}: traces, octagons and the zero level set of B",
                spec.name, problem.name
            )
        },
        axis_names: (spec.states[axes.0].clone(), spec.states[axes.1].clone()),
        axes,
        traces: &result.simulation.trajectories,
        initial: &bounds,
        region: &result.simulation.region,
        bloated: Some(&result.region),
        level_set: Some(reachbc::plot::LevelSet {
            expr: &b,
            states: &spec.states,
            fixed: centre,
        }),
        unsafe_set: unsafe_set.as_ref(),
        initial_set: initial_set.as_ref(),
        region_set: region_set.as_ref(),
        states: &spec.states,
        tube: &tube,
        tube_label,
    };
    Ok(reachbc::plot::write(path, &plot)?)
}
