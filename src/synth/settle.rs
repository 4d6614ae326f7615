//! Closed mode after a settling time: an all-time guarantee for systems
//! whose initial set lies outside every invariant a low-degree template can
//! describe, but whose trajectories settle.
//!
//! A validated enclosure of every trajectory from X0 over `[0, T]` gives a
//! tube (one box per step) and a box `X_T` holding every state at `T`. If
//! every tube box misses the unsafe set, and a closed-mode certificate `B`
//! is proved with `X_T` as its initial set, then every trajectory from X0
//! stays in the tube on `[0, T]` (it misses the unsafe set) and, from `T`
//! on, in the invariant `{B <= 0} ∩ Xb` (it holds `X_T`, and misses the
//! unsafe set): the reach set for all time lies in the tube's union with
//! `{B <= 0} ∩ Xb`, and no trajectory meets the unsafe set, ever.
//!
//! Why it pays: the invariant has to hold `X_T`, not X0. On Van der Pol
//! the initial box lies up to 0.2 outside the limit cycle, whose peak is
//! 0.07 below the unsafe set, and no invariant of degree 6 holds both
//! (docs/benchmarks.md); after the transient, the states lie near the
//! cycle. A stable rest point is the same: `X_T` is a small box near it.

pub use super::guarantee::InputPaths;
use super::guarantee::{
    MAX_PIECES, MissesUnsafe, enclosure_start, enclosure_start_with_inputs_as_states,
};
use crate::exec::interval::Interval;
use crate::ir::{Problem, Spec};
use crate::model::BarrierModel;
use crate::sim::enclosure::{Enclosure, EnclosureError, EnclosureOptions, Flow, TubeStep};
use crate::sim::split::{SplitError, SplitLimits, enclose_split};
use crate::symbolic::rational::{Rational, rational_from_f64, to_f64};
use crate::verify::certificate::Guarantee;

/// A validated settling enclosure: every trajectory from X0 over
/// `[0, time]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Settling {
    /// The time covered (at least the horizon asked for: the enclosure's
    /// steps are exact powers of two times a quantum rounded up).
    pub time: f64,
    /// A box holding every state at `time`, with exact bounds.
    pub end: Vec<(Rational, Rational)>,
    /// Each step's tube box: every state during the step (of every piece
    /// of X0).
    pub tube: Vec<Vec<Interval>>,
    /// How many pieces X0 was split into.
    pub pieces: usize,
}

/// Encloses every trajectory from the box `initial` (X0's bounding box, or
/// X0 itself) over `[0, horizon]`, for the held inputs' `paths` (constant
/// values, or any path in their ranges), each tube box shown to miss the
/// problem's unsafe set, splitting `initial` (at most [`MAX_PIECES`]
/// pieces, none after `deadline`) where one enclosure is too wide. An error
/// says why no such enclosure was found (it diverges, or it may meet the
/// unsafe set).
pub fn settle(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
    horizon: f64,
    paths: InputPaths,
    deadline: Option<std::time::Instant>,
) -> Result<Settling, String> {
    let (flow, x0, p) = paths.start(model, initial)?;
    settle_flow(spec, problem, &flow, x0, &p, horizon, paths, deadline)
}

/// [`settle`] with the field compiled (`flow`: for constant `paths`, its
/// held inputs appended to the states, see
/// [`super::guarantee::horizon_start`]), from the box `x0` (the states',
/// then any inputs riding along), inputs `p`; the settled box and tube
/// are the states'.
#[allow(clippy::too_many_arguments)]
fn settle_flow(
    spec: &Spec,
    problem: &Problem,
    flow: &Flow,
    x0: Vec<Interval>,
    p: &[Interval],
    horizon: f64,
    paths: InputPaths,
    deadline: Option<std::time::Instant>,
) -> Result<Settling, String> {
    let mut unsafe_set = MissesUnsafe::new(spec, problem)?;
    let mut safe = |step: &TubeStep| unsafe_set.misses(step);
    // A doubled horizon keeps the problem's step length.
    let scale = step_scale(problem, horizon);
    let scaled = |settings: &[EnclosureOptions]| -> Vec<EnclosureOptions> {
        settings
            .iter()
            .map(|o| EnclosureOptions {
                steps: o.steps * scale,
                ..*o
            })
            .collect()
    };
    let (whole, piece) = paths.settings();
    let (whole, piece) = (scaled(whole), scaled(piece));
    let limits = SplitLimits {
        max_pieces: MAX_PIECES,
        deadline,
        from_centre: true,
    };
    let unsafe_or = |e: &EnclosureError| match e {
        EnclosureError::Left { at } => format!(
            "the validated enclosure may meet the unsafe set by t = {at:.4} (the system may be unsafe, or the enclosure too wide)"
        ),
        e => format!("no enclosure: {e}"),
    };
    let enclosures = enclose_split(flow, &x0, p, horizon, &whole, &piece, &mut safe, &limits)
        .map_err(|e| match e {
            SplitError::Late => "the time ran out during the settling enclosure".to_string(),
            SplitError::Centre(e) => format!(
                "{}, even from the single state at the centre of a piece of X0",
                unsafe_or(&e)
            ),
            SplitError::Failed { error, late } => {
                let limit = if late {
                    "the time ran out".to_string()
                } else {
                    format!("X0 split into {MAX_PIECES} pieces")
                };
                format!("{} ({limit})", unsafe_or(&error))
            }
        })?;
    let pieces = enclosures.len();
    let mut settled: Option<Settling> = None;
    for enclosure in enclosures {
        let one = Settling::of(enclosure)?.of_states(spec.states.len());
        settled = Some(match settled {
            None => one,
            Some(all) => all.joined(one)?,
        });
    }
    let mut settled = settled.ok_or("no piece of X0 to enclose")?;
    settled.pieces = pieces;
    Ok(settled)
}

/// Times the settling horizon is doubled while the Lyapunov candidate's
/// sampled margin is above [`SEED_MARGIN`] (see [`settle_with_seed`]).
pub const MAX_DOUBLINGS: u32 = 2;

/// The least relative gain in the candidate's margin for a doubled
/// horizon's enclosure to replace the shorter one's, and for the doubling
/// to go on: with less, the trajectories are as settled as they get (on a
/// 3-state PID loop with a ranged mass the margin did not move, while the
/// end box doubled in width at each doubling, from the enclosure's growing
/// remainder).
const MARGIN_GAIN: f64 = 0.05;

/// The sampled margin (`max dV/dt / |x - x*|²` on the level set, -1 for
/// the linearisation) at which a Lyapunov candidate's level set is deemed
/// settled enough to try: the cubic terms eat at most half the linear
/// decay at every sample.
pub const SEED_MARGIN: f64 = -0.5;

/// A settling enclosure with the Lyapunov candidate for its end box.
#[derive(Clone, Debug)]
pub struct SeededSettling {
    /// The enclosure.
    pub settling: Settling,
    /// The horizon it was asked for (the problem's, or a doubling of it).
    pub horizon: f64,
    /// The quadratic Lyapunov candidate near a stable rest point, if
    /// there is one (see [`super::lyapunov`]).
    pub seed: Option<super::lyapunov::Candidate>,
}

/// [`settle`] over `[0, horizon]`, then, while the end box's Lyapunov
/// candidate has a sampled margin above [`SEED_MARGIN`], over twice the
/// horizon (at most [`MAX_DOUBLINGS`] times): trajectories that settle
/// towards a rest point come closer to it, where a quadratic invariant's
/// cubic terms matter less. Each doubling's enclosure replaces the one
/// before only where its candidate's margin is better by
/// [`MARGIN_GAIN`], and the doubling stops where it is not (the first
/// enclosure is kept when there is no candidate: near a limit cycle, say).
/// Any enclosure is as sound as another; the choice only decides which end
/// box the closed-mode search starts from.
pub fn settle_with_seed(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
    horizon: f64,
    deadline: Option<std::time::Instant>,
) -> Result<SeededSettling, String> {
    // The field compiled once, for every horizon and the candidates.
    // The enclosures with the held inputs as states; the candidate at
    // their values (the same flow without held inputs known by range).
    let (flow, x0, inputs) = enclosure_start(model, initial)?;
    let augmented = (!model.symbolic_inputs.is_empty())
        .then(|| enclosure_start_with_inputs_as_states(model, initial))
        .transpose()?;
    let (enclosed, x0) = match &augmented {
        Some((f, x)) => (f, x.clone()),
        None => (&flow, x0),
    };
    let settle_over = |h: f64| {
        let paths = InputPaths::Constant;
        settle_flow(spec, problem, enclosed, x0.clone(), &[], h, paths, deadline)
    };
    let settling = settle_over(horizon)?;
    // The inputs' centre first, then the corners of their ranges.
    let ranges: Vec<(f64, f64)> = inputs.iter().map(|v| (v.lo, v.hi)).collect();
    let scenarios = crate::sim::simulate::input_scenarios(&ranges);
    let seed_of = |s: &Settling| {
        let bounds: Vec<(f64, f64)> = s.end.iter().map(|(l, h)| (to_f64(l), to_f64(h))).collect();
        super::lyapunov::candidate(model, &flow, &scenarios, &bounds)
    };
    let mut best = SeededSettling {
        seed: seed_of(&settling),
        settling,
        horizon,
    };
    let mut h = horizon;
    for _ in 0..MAX_DOUBLINGS {
        let settled_enough = best.seed.as_ref().is_none_or(|c| c.margin <= SEED_MARGIN);
        let late = deadline.is_some_and(|d| std::time::Instant::now() >= d);
        if settled_enough || late {
            break;
        }
        h *= 2.0;
        let Ok(settling) = settle_over(h) else {
            break;
        };
        let seed = seed_of(&settling);
        let better = match (&seed, &best.seed) {
            (Some(new), Some(old)) => new.margin < old.margin - MARGIN_GAIN * old.margin.abs(),
            _ => false,
        };
        if !better {
            // As settled as a longer horizon makes it (a linear field's
            // margin does not change with the box): a longer one only
            // widens the enclosure.
            break;
        }
        best = SeededSettling {
            settling,
            horizon: h,
            seed,
        };
    }
    Ok(best)
}

/// The factor on the enclosure settings' step counts for a settling
/// horizon past the problem's (a power of two, at most 8): a doubled
/// horizon keeps the step length, and so the end box's tightness, of the
/// problem's own. The factor follows from the problem and the horizon
/// alone, so that `verify` reproduces the enclosure from a record.
fn step_scale(problem: &Problem, horizon: f64) -> usize {
    let own = problem.horizon.as_ref().map_or(horizon, to_f64);
    if !(own > 0.0 && horizon > own) {
        return 1;
    }
    ((horizon / own).round() as usize)
        .next_power_of_two()
        .min(8)
}

impl Settling {
    /// One enclosure's end box (exact) and tube.
    fn of(enclosure: Enclosure) -> Result<Settling, String> {
        let last = enclosure.steps.last().ok_or("an empty enclosure")?;
        let end = last
            .end
            .iter()
            .map(
                |v| match (rational_from_f64(v.lo), rational_from_f64(v.hi)) {
                    (Some(lo), Some(hi)) => Ok((lo, hi)),
                    _ => Err("the enclosure's end box is not finite".to_string()),
                },
            )
            .collect::<Result<_, _>>()?;
        Ok(Settling {
            time: enclosure.covered,
            end,
            tube: enclosure.steps.into_iter().map(|s| s.tube).collect(),
            pieces: 1,
        })
    }

    /// The settling of the first `n` coordinates (the states, where the
    /// enclosure's boxes end with the held inputs).
    fn of_states(mut self, n: usize) -> Settling {
        self.end.truncate(n);
        for t in &mut self.tube {
            t.truncate(n);
        }
        self
    }

    /// Both enclosures: the hull of the end boxes and every tube box. The
    /// end boxes hold the states at the same time only when both cover the
    /// same time (every setting's steps sum to the horizon itself, their
    /// counts being powers of two, so they do: checked all the same).
    fn joined(mut self, other: Settling) -> Result<Settling, String> {
        if self.time != other.time {
            return Err(format!(
                "the pieces' enclosures cover different times ({} and {})",
                self.time, other.time
            ));
        }
        for ((lo, hi), (olo, ohi)) in self.end.iter_mut().zip(other.end) {
            if olo < *lo {
                *lo = olo;
            }
            if ohi > *hi {
                *hi = ohi;
            }
        }
        self.tube.extend(other.tube);
        Ok(self)
    }
}

/// Whether the box `end` lies in the box `within` (both exact).
pub fn box_within(end: &[(Rational, Rational)], within: &[(Rational, Rational)]) -> bool {
    end.len() == within.len()
        && end
            .iter()
            .zip(within)
            .all(|((lo, hi), (wlo, whi))| wlo <= lo && hi <= whi)
}

/// The guarantee of a closed-mode certificate proved with a settling
/// enclosure's end box as its initial set (`inputs`: the model's held
/// inputs without values, named where known only by range). With
/// `varying`, an enclosure for held inputs that vary in time within their
/// ranges ([`settle`] for [`InputPaths::Varying`], over the same time)
/// was shown to end inside `{B <= 0} ∩ Xb` (see [`enters_invariant`]),
/// which is invariant for such inputs too: the guarantee then holds for
/// them.
pub fn settled_guarantee(
    time: f64,
    inputs: &[crate::model::SymbolicInput],
    varying: bool,
) -> Guarantee {
    let (proof, enclosure, at_time) = if varying {
        (
            super::guarantee::VARYING_THEN_INVARIANT,
            "a validated enclosure for every input path",
            "in {B <= 0} ∩ Xb (the enclosure's end box is proved inside it)",
        )
    } else {
        (
            super::guarantee::ENCLOSURE_THEN_INVARIANT,
            "a validated enclosure",
            "in the certificate's initial box",
        )
    };
    let g = Guarantee {
        kind: "all-time".into(),
        horizon: None,
        proof: Some(proof.into()),
        pieces: None,
        section: None,
        statement: format!(
            "for t in [0, {time}] every trajectory from X0 stays in {enclosure} that misses the unsafe set; at t = {time} it is {at_time}, and from then on in {{B <= 0}} ∩ Xb, which is invariant and misses the unsafe set: the reach set for all time lies in the enclosure's union with {{B <= 0}} ∩ Xb"
        ),
        notes: Vec::new(),
        ranged_inputs: None,
    };
    super::guarantee::over_input_ranges(g, inputs)
}

/// Whether trajectories from the box `from` under held inputs that vary in
/// time within their ranges enter the invariant of a closed-mode
/// certificate `coefficients` of `problem` (its region the certificate's
/// Xb; `model` built for its dynamics, controllers, inputs and template,
/// as [`crate::verify::verify_with`] takes it) by `time`: a settling enclosure for such inputs over `[0, horizon]`
/// ([`settle`]) misses the unsafe set and covers `time`, and the
/// verifier proves its end box inside Xb with `B <= 0` on it (the
/// conditions that name X0, with X0 that box). `Err` says why not. The
/// other conditions are the certificate's own, proved for every input
/// value at once: `{B <= 0} ∩ Xb` is invariant for varying inputs too.
#[allow(clippy::too_many_arguments)]
pub fn enters_invariant(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    from: &[(Rational, Rational)],
    horizon: f64,
    time: f64,
    coefficients: &[Rational],
    options: &crate::verify::Options,
) -> Result<(), String> {
    let paths = InputPaths::Varying;
    let settled = settle(spec, problem, model, from, horizon, paths, options.deadline)?;
    if settled.time != time {
        return Err(format!(
            "it covers t = {}, not the settling time {time}",
            settled.time
        ));
    }
    // The sets change, not the model: it is the problem's own.
    let at_end = crate::model::instance::Instance::of(spec, problem).with_initial(&settled.end);
    let report = crate::verify::verify_entry(
        at_end.spec(),
        at_end.problem(),
        model,
        coefficients,
        options,
    );
    match report.verdict {
        crate::verify::Verdict::Valid => Ok(()),
        v => Err(format!(
            "its end box at t = {time} is not proved inside {{B <= 0}} ∩ Xb ({v:?})"
        )),
    }
}
