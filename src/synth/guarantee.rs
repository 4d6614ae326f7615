//! What a proved certificate guarantees, in the strongest form proved.
//!
//! * Closed mode: `{B <= 0} ∩ Xb` is invariant, so it contains every
//!   trajectory from X0 for all time ("all-time").
//! * A time-augmented certificate `B(x, t)` proves that no trajectory from
//!   X0 leaves Xb or meets the unsafe set before `T` ("horizon").
//! * Working-region mode (Theorem 2) proves `B <= 0` along every trajectory
//!   from X0 while it stays in Xb ("until-exit"). When a validated
//!   enclosure of every trajectory from X0 over `[0, T]` lies inside Xb,
//!   the condition is discharged and the guarantee becomes "horizon".
//!   A problem with `initial_in_region: optional` does not prove X0 ⊆ Xb:
//!   its "until-exit" statement covers the trajectories that start in Xb
//!   (an enclosure inside Xb shows X0 ⊆ Xb, so "horizon" is unchanged).

use crate::exec::interval::Interval;
use crate::exec::tape::Tape;
use crate::ir::{Mode, Problem, Spec};
use crate::model::BarrierModel;
use crate::model::formula::{self, Rel};
use crate::sim::enclosure::Enclosure;
use crate::sim::enclosure::{ERROR_ORDER, EnclosureError, EnclosureOptions, Flow, TubeStep};
use crate::sim::region::{RegionKind, WorkingRegion};
use crate::sim::section::{Section, proposals};
use crate::sim::split::{SplitError, SplitLimits, enclose_split, enclose_split_accepting};
use crate::symbolic::expr::{self as sx};
use crate::symbolic::rational::{Rational, rational_from_f64, to_f64};
use crate::verify::certificate::{Guarantee, RangedInputs, SectionRecord};
use crate::verify::prover::{Status, status};

/// [`Guarantee::proof`] of a horizon proved by a time-augmented
/// certificate `B(x, t)`.
pub const TIME_AUGMENTED: &str = "time-augmented";

/// [`Guarantee::proof`] of an all-time guarantee proved by a settling
/// enclosure, then a closed-mode certificate from its end box.
pub const ENCLOSURE_THEN_INVARIANT: &str = "enclosure, then invariant";

/// [`Guarantee::proof`] of a horizon proved by a validated enclosure of
/// every trajectory for held inputs that vary in time within their ranges
/// (see [`EnclosureOptions::varying_inputs`]).
pub const VARYING_ENCLOSURE: &str = "enclosure for inputs varying in time";

/// [`Guarantee::proof`] of an all-time guarantee proved by a settling
/// enclosure of every trajectory for held inputs that vary in time, whose
/// end box lies in `{B <= 0} ∩ Xb` of a closed-mode certificate.
pub const VARYING_THEN_INVARIANT: &str = "enclosure for inputs varying in time, then invariant";

/// The guarantee of a certificate proved for `problem` (its mode, working
/// region and, for working-region mode, its horizon), with `model` the
/// problem's model and `initial` X0's exact bounding box (an enclosure of
/// every trajectory from it holds every trajectory from X0; `None`: no
/// enclosure is tried), split into at most `pieces` pieces where one
/// enclosure of it leaves Xb (1: X0 whole; see [`enclosed_region`], whose
/// pieces this finds again). With `returns` (a working-region problem),
/// enclosures that show every trajectory from X0 reaching its section,
/// and every trajectory from the section coming back, inside Xb, make the
/// guarantee all-time; where they do not, it says why in a note. No
/// enclosure step is taken after `deadline` (the weaker guarantee then
/// says the time ran out); without one, the same inputs give the same
/// guarantee.
///
/// Held inputs known only by range are named at the statement's end, with
/// what they may do ([`over_input_ranges`]).
#[allow(clippy::too_many_arguments)]
pub fn guarantee(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: Option<&[(Rational, Rational)]>,
    pieces: usize,
    returns: Option<&Return>,
    evidence: Option<&Evidence>,
    deadline: Option<std::time::Instant>,
) -> Guarantee {
    let g = guarantee_for_values(
        spec, problem, model, initial, pieces, returns, evidence, deadline,
    );
    over_input_ranges(g, &model.symbolic_inputs)
}

/// `g` with the held inputs known only by range (of `inputs`, the model's
/// symbolic ones) named at its statement's end, and what they may do
/// ([`Guarantee::ranged_inputs`]). Unchanged without such inputs.
///
/// Every condition of a certificate is proved for all states and input
/// values at once (each input a variable over its range), so a guarantee
/// that the conditions alone prove (closed mode's invariant, Theorem 2's
/// until-exit statement, a time-augmented horizon) holds for inputs that
/// vary in time within their ranges too: along a trajectory, `B` can only
/// cross its zero level where `∇B·f(x, u) >= 0` at the value `u` has then,
/// and no value allows it. A validated enclosure assumes constant values,
/// so a guarantee that takes one holds for every constant value, and a note
/// says what still holds for varying ones.
pub fn over_input_ranges(mut g: Guarantee, inputs: &[crate::model::SymbolicInput]) -> Guarantee {
    let ranged: Vec<String> = inputs
        .iter()
        .filter_map(|s| {
            let (lo, hi) = s.range.as_ref()?;
            Some(format!("{} in [{lo}, {hi}]", s.name))
        })
        .collect();
    if ranged.is_empty() {
        return g;
    }
    let (plural, ranged) = (if ranged.len() == 1 { "" } else { "s" }, ranged.join(", "));
    let varying = match g.proof.as_deref() {
        None | Some(TIME_AUGMENTED) | Some(VARYING_ENCLOSURE) | Some(VARYING_THEN_INVARIANT) => {
            None
        }
        Some(ENCLOSURE_THEN_INVARIANT) => Some(
            "for inputs that vary in time within their ranges, {B <= 0} ∩ Xb is still invariant (its conditions hold at every value); the enclosure that takes X0 into it assumes constant values",
        ),
        Some(_) => Some(
            "for inputs that vary in time within their ranges, the certificate still shows the until-exit statement (its conditions hold at every value); the enclosure that keeps trajectories in Xb assumes constant values",
        ),
    };
    match varying {
        None => {
            g.statement = format!(
                "{}; for every value of the held input{plural} {ranged}, constant or varying in time",
                g.statement
            );
            g.ranged_inputs = Some(RangedInputs::TimeVarying);
        }
        Some(note) => {
            g.statement = format!(
                "{}; for every constant value of the held input{plural} {ranged}",
                g.statement
            );
            g.notes.push(note.into());
            g.ranged_inputs = Some(RangedInputs::Constant);
        }
    }
    g
}

/// [`guarantee`]'s statement, of the states alone.
#[allow(clippy::too_many_arguments)]
fn guarantee_for_values(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: Option<&[(Rational, Rational)]>,
    pieces: usize,
    returns: Option<&Return>,
    evidence: Option<&Evidence>,
    deadline: Option<std::time::Instant>,
) -> Guarantee {
    if let Some(axis) = &problem.time {
        let t = to_f64(&axis.horizon);
        return Guarantee {
            kind: "horizon".into(),
            horizon: Some(t),
            proof: Some(TIME_AUGMENTED.into()),
            pieces: None,
            section: None,
            statement: format!(
                "for t in [0, {t}] every trajectory from X0 stays in {{B(x, t) <= 0}} ∩ Xb, and none meets the unsafe set"
            ),
            notes: Vec::new(),
            ranged_inputs: None,
        };
    }
    if problem.mode == Mode::Closed {
        return Guarantee {
            kind: "all-time".into(),
            horizon: None,
            proof: None,
            pieces: None,
            section: None,
            statement: "{B <= 0} ∩ Xb is invariant: it contains every trajectory from X0 for all t >= 0, and none meets the unsafe set".into(),
            notes: Vec::new(),
            ranged_inputs: None,
        };
    }
    let mut notes = Vec::new();
    // The enclosures built for this X0 in this run, where they still show
    // what is asked inside this Xb; otherwise they are computed again.
    let evidence = |section: Option<&Section>| {
        evidence.filter(|e| initial.is_some_and(|i| e.inside(spec, problem, i, section)))
    };
    if let (Some(r), Some(initial)) = (returns, initial) {
        let shown = match evidence(Some(&r.section)) {
            Some(_) => Ok(()),
            None => returns_inside(spec, problem, model, initial, r, deadline),
        };
        match shown {
            Ok(()) => return returning_guarantee(spec, r),
            Err(why) => notes.push(format!(
                "the return to the section was not shown ({why}), so the guarantee is not all-time"
            )),
        }
    }
    let built = evidence(None).map(|e| (e.from_x0.len(), e.varying_inputs));
    let mut g = within_horizon(spec, problem, model, initial, pieces, built, deadline);
    notes.append(&mut g.notes);
    g.notes = notes;
    g
}

/// Working-region mode's guarantee without a section: horizon where a
/// validated enclosure of X0 (split into at most `pieces`) lies in Xb over
/// `[0, T]`, until-exit otherwise; `built`, the pieces of such an
/// enclosure already checked inside Xb, if one was, and whether it holds
/// held inputs that vary in time. Without one, held inputs known by range
/// are enclosed as constants, then as values that vary in time (the
/// stronger statement, where it holds). Enclosures built for constant
/// values are not tried again for varying ones: the synthesis that built
/// them has tried the varying ones' own region already (`synth --region
/// enclosed`), and this region hugs the constant ones.
fn within_horizon(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: Option<&[(Rational, Rational)]>,
    pieces: usize,
    built: Option<(usize, bool)>,
    deadline: Option<std::time::Instant>,
) -> Guarantee {
    // Without X0 ⊆ Xb among the conditions, a trajectory from a point of
    // X0 outside Xb has left Xb at time 0: the statement covers the others.
    let from = if problem.requires_containment() {
        "X0"
    } else {
        "X0 that starts in Xb"
    };
    let until_exit = |why: String| Guarantee {
        kind: "until-exit".into(),
        horizon: None,
        proof: None,
        pieces: None,
        section: None,
        statement: format!(
            "every trajectory from {from} stays in {{B <= 0}} and away from the unsafe set while it stays in Xb; that it stays in Xb is not shown ({why})"
        ),
        notes: Vec::new(),
        ranged_inputs: None,
    };
    let Some(horizon) = problem.horizon.as_ref().map(to_f64) else {
        return until_exit("the problem has no horizon to enclose".into());
    };
    let Some(initial) = initial else {
        return until_exit("X0 has no bounding box to enclose".into());
    };
    let inside = match built {
        Some(built) => Ok(built),
        None => {
            let at = |paths| {
                stays_inside(
                    spec, problem, model, initial, horizon, pieces, paths, deadline,
                )
            };
            // Constant values first, as before there were varying ones: a
            // varying search that runs out of time then costs nothing.
            let constant = at(InputPaths::Constant);
            let varying = (!model.symbolic_inputs.is_empty())
                .then(|| at(InputPaths::Varying).ok())
                .flatten();
            match varying {
                Some(k) => Ok((k, true)),
                None => constant.map(|k| (k, false)),
            }
        }
    };
    match inside {
        Ok((pieces, varying)) => Guarantee {
            kind: "horizon".into(),
            horizon: Some(horizon),
            proof: Some(
                if varying {
                    VARYING_ENCLOSURE
                } else {
                    "enclosure"
                }
                .into(),
            ),
            pieces: (pieces > 1).then_some(pieces),
            section: None,
            statement: format!(
                "for t in [0, {horizon}] every trajectory from X0 stays in {{B <= 0}} ∩ Xb (a validated enclosure{}{} keeps it in Xb), and none meets the unsafe set",
                if varying { " for every input path" } else { "" },
                if pieces > 1 {
                    format!(" of X0 split into {pieces} pieces")
                } else {
                    String::new()
                }
            ),
            notes: Vec::new(),
            ranged_inputs: None,
        },
        Err(why) => until_exit(why),
    }
}

/// The enclosure's settings, tried in order until one stays in Xb: fine
/// steps, since each step's tube holds the whole motion over the step and
/// the bloated Xb hugs the trajectories; then order 3 at the same steps and
/// 8 times finer, for fields whose second-order remainder (`h²/2 · (Df·f)`
/// over the tube, a box added at every step) outgrows the contraction (at
/// order 3 that term moves with the flow; it replaced an order-2 try at the
/// finer steps, which left FOSSIL's `hi_ord_4` diverging). The order-3 try
/// at 1024 steps keeps four times the error generators (see
/// [`crate::sim::enclosure::ERROR_ORDER`]): a stable cart-pole loop, whose
/// box-wrapped errors grew where its trajectories converged, then holds
/// its horizon, and Laub-Loomis with W = 0.1 settles into a box that its
/// Lyapunov candidate proves for all time.
pub(super) const GUARANTEE_ENCLOSURES: [EnclosureOptions; 3] = [
    EnclosureOptions {
        steps: 1024,
        halvings: 4,
        max_width: 1e6,
        zonotope: true,
        order: 2,
        error_order: ERROR_ORDER,
        varying_inputs: false,
    },
    EnclosureOptions {
        steps: 1024,
        halvings: 4,
        max_width: 1e6,
        zonotope: true,
        order: 3,
        error_order: 4 * ERROR_ORDER,
        varying_inputs: false,
    },
    EnclosureOptions {
        steps: 8192,
        halvings: 4,
        max_width: 1e6,
        zonotope: true,
        order: 3,
        error_order: ERROR_ORDER,
        varying_inputs: false,
    },
];

/// The settings of the enclosures that show a return to a section (in
/// [`enclosed_region`] and again in [`guarantee`]): those of
/// [`GUARANTEE_ENCLOSURES`] at the default error order. The larger order
/// there made the proposals that no enclosure shows returning (a wide
/// segment on the Brusselator's fast stretch) take hundreds of pieces
/// where they had failed within a few, and the search ran out of time
/// before the section that returns (docs/benchmarks.md).
const RETURN_ENCLOSURES: [EnclosureOptions; 3] = [
    EnclosureOptions {
        error_order: ERROR_ORDER,
        ..GUARANTEE_ENCLOSURES[0]
    },
    EnclosureOptions {
        error_order: ERROR_ORDER,
        ..GUARANTEE_ENCLOSURES[1]
    },
    EnclosureOptions {
        error_order: ERROR_ORDER,
        ..GUARANTEE_ENCLOSURES[2]
    },
];

/// The compiled closed loop, X0's box and the held inputs' ranges, as
/// intervals: what an enclosure starts from.
pub(super) fn enclosure_start(
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
) -> Result<(Flow, Vec<Interval>, Vec<Interval>), String> {
    let inputs: Vec<String> = model
        .symbolic_inputs
        .iter()
        .map(|s| s.name.clone())
        .collect();
    let p = held_inputs(&model.symbolic_inputs)?;
    let flow = Flow::new(&model.field, &model.states, &inputs).map_err(|e| e.to_string())?;
    Ok((flow, enclosed_box(initial), p))
}

/// [`enclosure_start`] with the held inputs appended to the states at
/// rate 0 (the field compiled over states then inputs, X0's box followed
/// by the inputs' ranges), and no inputs left: zonotope and Taylor
/// enclosures then keep every state's dependence on each input's
/// constant, where an input range taken as an interval at every step
/// adds its whole effect anew (a pendulum under a torque in `[-0.2, 0.2]`
/// settled into `θ in [-1.27, 1.19]` at `t = 10` that way). The first
/// `model.states.len()` entries of every box are the states.
pub(super) fn enclosure_start_with_inputs_as_states(
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
) -> Result<(Flow, Vec<Interval>), String> {
    let p = held_inputs(&model.symbolic_inputs)?;
    let zero = crate::symbolic::expr::constant(Rational::from_integer(0.into()));
    let mut field = model.field.clone();
    field.extend(model.symbolic_inputs.iter().map(|_| zero.clone()));
    let mut states = model.states.clone();
    states.extend(model.symbolic_inputs.iter().map(|s| s.name.clone()));
    let flow = Flow::new(&field, &states, &[]).map_err(|e| e.to_string())?;
    let mut x0 = enclosed_box(initial);
    x0.extend(p);
    Ok((flow, x0))
}

/// The held inputs' ranges, enclosed outward: each over its range (the
/// problem's own, else `family.inputs`'); one without is an error.
fn held_inputs(symbolic: &[crate::model::SymbolicInput]) -> Result<Vec<Interval>, String> {
    symbolic
        .iter()
        .map(|s| match &s.range {
            Some((lo, hi)) => Ok(Interval::from_rational(lo).hull(&Interval::from_rational(hi))),
            None => Err(format!("input `{}` has no range", s.name)),
        })
        .collect()
}

/// The exact box, enclosed outward.
fn enclosed_box(initial: &[(Rational, Rational)]) -> Vec<Interval> {
    initial
        .iter()
        .map(|(l, h)| Interval::from_rational(l).hull(&Interval::from_rational(h)))
        .collect()
}

/// The settings of the enclosures for held inputs that vary in time
/// within their ranges ([`EnclosureOptions::varying_inputs`]), tried in
/// order (on X0 whole and on every piece): first-order steps, 1024 then
/// 2048 of them, with many more error generators than
/// [`GUARANTEE_ENCLOSURES`]. An input that may take any value at any time
/// adds at each step a segment along the input's direction as the flow
/// has turned it, so the errors point every way and do not shrink by
/// Girard's measure: on a damped oscillator pushed by `u in [-0.1, 0.1]`
/// over `[0, 20]` the end box is 6.7 wide at 4 error generators per state,
/// 1.7 at 16 and 1.3 at 64, where the resonant push alone spans 1.28
/// (8192 steps narrow neither).
const VARYING_ENCLOSURES: [EnclosureOptions; 2] = [
    EnclosureOptions {
        error_order: 4 * ERROR_ORDER,
        varying_inputs: true,
        ..GUARANTEE_ENCLOSURES[0]
    },
    EnclosureOptions {
        steps: 2048,
        error_order: 16 * ERROR_ORDER,
        varying_inputs: true,
        ..GUARANTEE_ENCLOSURES[0]
    },
];

/// The share of the time left, once a certificate holds on the enclosed
/// region for constant values, that `synth --region enclosed` gives the
/// enclosure for held inputs varying in time ([`enclosed_region`] with
/// [`InputPaths::Varying`]); the search for a certificate on its region
/// has the rest.
pub const VARYING_SHARE: f64 = 0.5;

/// The settings of [`GUARANTEE_ENCLOSURES`] tried on a piece of a split
/// X0 (and on its centre): the first two, of 1024 steps (the third's 8192
/// steps, for fields with large coefficients, would cost eight times as
/// much on every piece). X0 whole is tried with all of them.
pub(super) const PIECE_ENCLOSURES: usize = 2;

/// Most pieces X0 is split into (see [`crate::sim::split`]): a box that
/// the enclosure loses (too wide to miss the unsafe set, or diverging) is
/// bisected (along the side its spread comes from) until its pieces are
/// enclosed or there would be more than this many.
pub const MAX_PIECES: usize = 256;

/// The share of the enclosed region's time that the search for a return
/// to a section may take: where one exists it is worth more than the
/// horizon (all time), and the horizon's split is quick where it works.
/// Where no section is proposed, or the cycle is neutral, the search ends
/// at once and the split has the time.
const RETURN_SHARE: f64 = 0.8;

/// A region that holds a validated enclosure, and how many pieces of X0
/// the enclosure took.
#[derive(Clone, Debug)]
pub struct EnclosedRegion {
    /// The region.
    pub region: WorkingRegion,
    /// Pieces of X0 enclosed separately (1: X0 whole); pass it to
    /// [`guarantee`] to find the enclosure again.
    pub pieces: usize,
    /// The return to a section whose enclosures the region holds, if one
    /// was found: pass it to [`guarantee`], which finds it again and then
    /// proves the certificate's statement for all time.
    pub returns: Option<Return>,
    /// Every step's tube box of the enclosures the region holds (of every
    /// piece): every state of every trajectory from X0 over `[0, T]`, or,
    /// with `returns`, for all time.
    pub tube: Vec<Vec<Interval>>,
    /// Why no return was shown where simulations show trajectories coming
    /// back to a section (a note for the guarantee).
    pub note: Option<String>,
    /// The enclosures themselves: pass them to [`guarantee`] (through
    /// [`of_synthesis`]), which then checks them against the certificate's
    /// Xb instead of computing them again.
    pub evidence: Evidence,
}

/// The validated enclosures an [`EnclosedRegion`] was built from: of X0
/// over `[0, T]` (its pieces), or of X0 to a section and of the section
/// back to it. Only [`enclosed_region`] makes one, so they are what they
/// say; a record read back has none, and `verify` encloses again.
#[derive(Clone, Debug)]
pub struct Evidence {
    /// The box they start from.
    x0: Vec<Interval>,
    /// The enclosures from X0, one per piece.
    from_x0: Vec<Enclosure>,
    /// The enclosures from the section, one per piece (none without a
    /// return).
    from_section: Vec<Enclosure>,
    /// They hold the trajectories for held inputs that vary in time within
    /// their ranges (the inputs an interval `p`, not states).
    varying_inputs: bool,
}

impl Evidence {
    /// Whether these enclosures start from the box `initial` and every
    /// step of them lies in `problem`'s working region, and they show what
    /// the guarantee needs: with `section`, that every enclosure meets it
    /// (they are a return's, of its section); without, that those from X0
    /// cover `[0, T]` (they are a horizon's).
    fn inside(
        &self,
        spec: &Spec,
        problem: &Problem,
        initial: &[(Rational, Rational)],
        section: Option<&Section>,
    ) -> bool {
        // The states' box (held inputs may ride along after it).
        let n = initial.len();
        if self.x0.len() < n || self.x0[..n] != enclosed_box(initial)[..] {
            return false;
        }
        let Ok(mut region) = InRegion::new(spec, problem, n) else {
            return false;
        };
        let shows = match section {
            Some(s) => {
                !self.from_section.is_empty()
                    && self
                        .from_x0
                        .iter()
                        .chain(&self.from_section)
                        .all(|e| s.met_by(&e.steps).is_some())
            }
            None => {
                let horizon = problem.horizon.as_ref().map(to_f64);
                self.from_section.is_empty()
                    && horizon.is_some_and(|t| self.from_x0.iter().all(|e| e.covered >= t))
            }
        };
        shows
            && self
                .from_x0
                .iter()
                .chain(&self.from_section)
                .all(|e| e.steps.iter().all(|step| region.holds(step)))
    }
}

/// The region of `kind` (octagon or box) whose rows hold a validated
/// enclosure of every trajectory from the box `initial` over
/// `[0, horizon]`, each row bounded over each step as
/// [`crate::sim::enclosure::TubeStep::row`] bounds it. A working-region
/// certificate proved on it (or on a region containing it) holds on
/// `[0, horizon]` with nothing assumed: [`guarantee`] finds the same
/// enclosure inside it.
///
/// The enclosure is first asked to miss the problem's unsafe set, with X0
/// split (at most [`MAX_PIECES`] pieces, none after `deadline`) where one
/// enclosure is too wide: its tube then misses the unsafe set, which the
/// certificate no longer has to separate from it (on Van der Pol the
/// enclosure of X0 whole fails before `T`, and six pieces' tubes miss the
/// unsafe set by 0.004). Where that fails, X0 is enclosed whole, the
/// unsafe set allowed. An error says why no enclosure was found.
///
/// For [`InputPaths::Varying`] (held inputs known by range, which may
/// vary in time), the region holds instead an enclosure of every
/// trajectory under every input path over `[0, horizon]` that misses the
/// unsafe set, or there is none: no return is sought (it holds for
/// constant values only), and no enclosure that meets the unsafe set is
/// taken.
///
/// Before all that, with [`RETURN_SHARE`] of the time to `deadline`, a return to a
/// section is sought ([`crate::sim::section`]): where trajectories come
/// back (an attracting periodic orbit), a region that holds the
/// enclosures from X0 to the section and from the section back to it
/// holds every trajectory for all time, and the region is that one.
#[allow(clippy::too_many_arguments)]
pub fn enclosed_region(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
    horizon: f64,
    kind: RegionKind,
    paths: InputPaths,
    deadline: Option<std::time::Instant>,
) -> Result<EnclosedRegion, String> {
    let now = std::time::Instant::now();
    let for_return = deadline.map(|d| now + d.saturating_duration_since(now).mul_f64(RETURN_SHARE));
    let states = enclosed_box(initial);
    let n = states.len();
    let centre: Vec<f64> = states.iter().map(|v| v.mid()).collect();
    let seed = WorkingRegion::enclosing(n, kind, [centre.as_slice()]);
    let mut unsafe_set = MissesUnsafe::new(spec, problem)?;
    let mut safe = |step: &TubeStep| unsafe_set.misses(step);
    if paths == InputPaths::Varying {
        // Only an enclosure over `[0, T]` that misses the unsafe set.
        let limits = SplitLimits {
            max_pieces: MAX_PIECES,
            deadline,
            from_centre: true,
        };
        let (flow, x0, p) = paths.start(model, initial)?;
        return enclose_over_horizon(&flow, &x0, &p, horizon, paths, &mut safe, &limits)
            .map(|enclosures| horizon_region(&seed, x0, enclosures, n, None, paths))
            .map_err(missing_unsafe_failure);
    }
    let ranges = held_inputs(&model.symbolic_inputs)?;
    let found = section_proposals(spec, problem, &states, &ranges, horizon)?;
    // Held inputs known by range ride along as states, in the return's
    // enclosures as over `[0, T]`.
    let (flow, x0) = horizon_start(model, initial)?;
    let p: &[Interval] = &[];
    let note = match returning_region(&flow, &x0, n, &seed, found, &mut safe, for_return) {
        ReturnSearch::Found(enclosed) => return Ok(*enclosed),
        ReturnSearch::NoSection => None,
        ReturnSearch::NotShown(why) => Some(why),
    };
    let limits = SplitLimits {
        max_pieces: MAX_PIECES,
        deadline,
        from_centre: true,
    };
    let split = enclose_over_horizon(
        &flow,
        &x0,
        p,
        horizon,
        InputPaths::Constant,
        &mut safe,
        &limits,
    );
    let split_why = match split {
        Err(e) => missing_unsafe_failure(e),
        Ok(enclosures) => {
            let paths = InputPaths::Constant;
            return Ok(horizon_region(&seed, x0, enclosures, n, note, paths));
        }
    };
    let mut why = String::from("no enclosure settings");
    for options in &GUARANTEE_ENCLOSURES {
        match flow.enclose(&x0, p, horizon, options) {
            Ok(enclosure) => {
                let paths = InputPaths::Constant;
                return Ok(horizon_region(&seed, x0, vec![enclosure], n, note, paths));
            }
            Err(e) => {
                why = format!("{split_why}; X0 whole, the unsafe set allowed: no enclosure: {e}")
            }
        }
    }
    Err(match note {
        Some(n) => format!("{why}; {n}"),
        None => why,
    })
}

/// The region of `seed` widened to hold `enclosures` of every trajectory
/// from the box `x0` over `[0, T]` (of `n` states, for the held inputs'
/// `paths`), with them as its evidence.
fn horizon_region(
    seed: &WorkingRegion,
    x0: Vec<Interval>,
    enclosures: Vec<Enclosure>,
    n: usize,
    note: Option<String>,
    paths: InputPaths,
) -> EnclosedRegion {
    EnclosedRegion {
        region: enclosures.iter().fold(seed.clone(), |r, e| e.widened(&r)),
        pieces: enclosures.len(),
        returns: None,
        tube: tube_boxes(&enclosures, n),
        note,
        evidence: Evidence {
            x0,
            from_x0: enclosures,
            from_section: Vec::new(),
            varying_inputs: paths == InputPaths::Varying,
        },
    }
}

/// Which paths of the held inputs known by range an enclosure holds the
/// trajectories for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputPaths {
    /// Constant values: the inputs ride along as states of rate 0 (see
    /// [`horizon_start`]), with [`GUARANTEE_ENCLOSURES`].
    Constant,
    /// Any measurable path within the ranges: the inputs an interval at
    /// every step, with [`VARYING_ENCLOSURES`].
    Varying,
}

impl InputPaths {
    /// The enclosure settings for X0 whole and for each piece of it.
    pub(super) fn settings(self) -> (&'static [EnclosureOptions], &'static [EnclosureOptions]) {
        match self {
            InputPaths::Constant => (
                &GUARANTEE_ENCLOSURES,
                &GUARANTEE_ENCLOSURES[..PIECE_ENCLOSURES],
            ),
            InputPaths::Varying => (&VARYING_ENCLOSURES, &VARYING_ENCLOSURES),
        }
    }

    /// The flow and box the enclosures start from, and the inputs' ranges
    /// as `p` (none where they ride along as states).
    pub(super) fn start(
        self,
        model: &BarrierModel,
        initial: &[(Rational, Rational)],
    ) -> Result<(Flow, Vec<Interval>, Vec<Interval>), String> {
        match self {
            InputPaths::Constant => {
                horizon_start(model, initial).map(|(flow, x0)| (flow, x0, Vec::new()))
            }
            InputPaths::Varying => enclosure_start(model, initial),
        }
    }
}

/// How many pieces of the box `initial` (at most `pieces`) a validated
/// enclosure of every trajectory from it over `[0, horizon]`, for the
/// held inputs' `paths`, took to lie inside the problem's working region,
/// or why none did (no step is taken after `deadline`).
#[allow(clippy::too_many_arguments)]
fn stays_inside(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
    horizon: f64,
    pieces: usize,
    paths: InputPaths,
    deadline: Option<std::time::Instant>,
) -> Result<usize, String> {
    let n = initial.len();
    let (flow, x0, p) = paths.start(model, initial)?;
    let mut region = InRegion::new(spec, problem, n)?;
    // No test from the centres: the same inputs give the same answer
    // (unless the deadline passes).
    let limits = SplitLimits {
        max_pieces: pieces.clamp(1, MAX_PIECES),
        deadline,
        from_centre: false,
    };
    // First the search `enclosed_region` made, replayed: the same test
    // (every step missing the unsafe set) fails the same pieces at the
    // same times, so they are split along the same sides, and the region
    // built from the enclosures holds each of them. Then, for a region
    // built otherwise, the search with the test "inside Xb" itself.
    let search = |keep: &mut dyn FnMut(&TubeStep) -> bool| {
        enclose_over_horizon(&flow, &x0, &p, horizon, paths, keep, &limits)
    };
    let mut unsafe_set = MissesUnsafe::new(spec, problem)?;
    let replayed = search(&mut |step| unsafe_set.misses(step));
    if let Some(enclosures) = replayed.ok().filter(|e| region.holds_all(e)) {
        return Ok(enclosures.len());
    }
    search(&mut |step| region.holds(step))
        .map(|enclosures| enclosures.len())
        .map_err(split_failure)
}

/// Enclosures of every trajectory from the box `x0` (inputs `p`) over
/// `[0, horizon]` for the held inputs' `paths`, with their settings (see
/// [`InputPaths::settings`]), split within `limits`, every step passing
/// `keep`.
fn enclose_over_horizon(
    flow: &Flow,
    x0: &[Interval],
    p: &[Interval],
    horizon: f64,
    paths: InputPaths,
    keep: &mut dyn FnMut(&TubeStep) -> bool,
    limits: &SplitLimits,
) -> Result<Vec<Enclosure>, SplitError> {
    let (whole, piece) = paths.settings();
    enclose_split(flow, x0, p, horizon, whole, piece, keep, limits)
}

/// Every step's tube box of `enclosures`, in order, of the first `n`
/// coordinates (the states, where held inputs ride along).
fn tube_boxes(enclosures: &[Enclosure], n: usize) -> Vec<Vec<Interval>> {
    enclosures
        .iter()
        .flat_map(|e| {
            e.steps
                .iter()
                .map(|s| s.tube[..n.min(s.tube.len())].to_vec())
        })
        .collect()
}

/// The flow and box that enclosures over `[0, T]` (and returns to a
/// section) run on, with no inputs left: [`enclosure_start`]'s where the
/// model has no held inputs left symbolic, else
/// [`enclosure_start_with_inputs_as_states`]'s (the field compiled once
/// either way).
pub(super) fn horizon_start(
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
) -> Result<(Flow, Vec<Interval>), String> {
    if model.symbolic_inputs.is_empty() {
        let (flow, x0, _) = enclosure_start(model, initial)?;
        return Ok((flow, x0));
    }
    enclosure_start_with_inputs_as_states(model, initial)
}

/// Why a split enclosure that had to miss the unsafe set was not found,
/// in words.
fn missing_unsafe_failure(e: SplitError) -> String {
    match e {
        SplitError::Failed {
            error: EnclosureError::Left { at },
            late: false,
        } => format!(
            "with X0 split into {MAX_PIECES} pieces, an enclosure still may meet the unsafe set by t = {at:.4}"
        ),
        SplitError::Centre(EnclosureError::Left { at }) => format!(
            "the enclosure from the centre of a piece of X0 may meet the unsafe set by t = {at:.4}, so no split helps"
        ),
        SplitError::Failed {
            error, late: false, ..
        } => format!("with X0 split into {MAX_PIECES} pieces, no enclosure: {error}"),
        SplitError::Centre(error) => {
            format!("no enclosure from the centre of a piece of X0 ({error}), so no split helps")
        }
        SplitError::Failed { late: true, .. } | SplitError::Late => {
            "the time ran out while X0 was split".into()
        }
    }
}

/// Why a split enclosure that had to stay in Xb was not found, in words.
fn split_failure(e: SplitError) -> String {
    match e {
        SplitError::Failed {
            error: EnclosureError::Left { at },
            ..
        } => format!("the validated enclosure leaves Xb by t = {at:.4}"),
        SplitError::Failed { error, .. } | SplitError::Centre(error) => {
            format!("no enclosure: {error}")
        }
        SplitError::Late => "the time ran out: a longer --timeout may show it".into(),
    }
}

/// The test that every state of a step lies in a problem's working region:
/// an octagon or box region row by row (as [`enclosed_region`] built it),
/// other regions by their formula on the tube boxes.
struct InRegion {
    rows: Option<WorkingRegion>,
    compiled: Vec<Disjunct>,
    scratch: Vec<Interval>,
    out: Vec<Interval>,
}

impl InRegion {
    /// The test for `problem`'s region, in `n` states.
    fn new(spec: &Spec, problem: &Problem, n: usize) -> Result<InRegion, String> {
        Ok(InRegion {
            rows: WorkingRegion::from_shape(&spec.sets[problem.region()].shape, spec.states.len())
                .filter(|r| r.dim == n),
            compiled: compiled_disjuncts(spec, problem.region(), "the region")?,
            scratch: Vec::new(),
            out: Vec::new(),
        })
    }

    /// Whether every step of `enclosures` passes [`InRegion::holds`].
    fn holds_all(&mut self, enclosures: &[Enclosure]) -> bool {
        enclosures
            .iter()
            .all(|e| e.steps.iter().all(|step| self.holds(step)))
    }

    /// Whether the step's states lie in the region by its rows or by its
    /// formula.
    fn holds(&mut self, step: &TubeStep) -> bool {
        self.rows.as_ref().is_some_and(|r| {
            r.rows.iter().all(|row| {
                let v = step.row(&row.terms);
                v.lo >= row.lo && v.hi <= row.hi
            })
        }) || holds_on(step, &self.compiled, &mut self.scratch, &mut self.out)
    }
}

/// The test that no state of a step lies in a problem's unsafe set (every
/// step passes where the problem has none).
pub(super) struct MissesUnsafe {
    compiled: Vec<Disjunct>,
    scratch: Vec<Interval>,
    out: Vec<Interval>,
}

impl MissesUnsafe {
    /// The test for `problem`'s unsafe set.
    pub(super) fn new(spec: &Spec, problem: &Problem) -> Result<MissesUnsafe, String> {
        Ok(MissesUnsafe {
            compiled: match problem.unsafe_set {
                Some(set) => compiled_disjuncts(spec, set, "the unsafe set")?,
                None => Vec::new(),
            },
            scratch: Vec::new(),
            out: Vec::new(),
        })
    }

    /// Whether the step certainly misses the unsafe set.
    pub(super) fn misses(&mut self, step: &TubeStep) -> bool {
        misses(step, &self.compiled, &mut self.scratch, &mut self.out)
    }
}

/// A return to a section (see [`crate::sim::section`]): enclosures of
/// every trajectory from X0 over `[0, from_horizon]` (X0 split into at
/// most `from_pieces`) that meet the section, and of every trajectory from
/// the section over `[0, horizon]` (split into at most `pieces`) that meet
/// it again. Inside Xb, they keep every trajectory from X0 in Xb for all
/// time.
#[derive(Clone, Debug, PartialEq)]
pub struct Return {
    /// The section.
    pub section: Section,
    /// The time enclosed from X0.
    pub from_horizon: f64,
    /// The time enclosed from the section.
    pub horizon: f64,
    /// Most pieces of X0.
    pub from_pieces: usize,
    /// Most pieces of the section.
    pub pieces: usize,
}

impl Return {
    /// The record of the return, with the states named by `states`.
    pub fn to_record(&self, states: &[String]) -> SectionRecord {
        let s = &self.section;
        SectionRecord {
            state: states[s.axis].clone(),
            value: s.value,
            direction: self.direction_word().into(),
            segment: states
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != s.axis)
                .map(|(j, name)| (name.clone(), (s.segment[j].lo, s.segment[j].hi)))
                .collect(),
            from_horizon: self.from_horizon,
            horizon: self.horizon,
            from_pieces: self.from_pieces,
            pieces: self.pieces,
        }
    }

    /// The return a record states, over the states `states`, or why the
    /// record is not one (an unknown or missing state, a direction other
    /// than `increasing` or `decreasing`, a range or horizon that is not a
    /// number or is empty).
    pub fn from_record(r: &SectionRecord, states: &[String]) -> Result<Return, String> {
        let axis = states
            .iter()
            .position(|s| *s == r.state)
            .ok_or_else(|| format!("the section's state `{}` is not a state", r.state))?;
        let direction = match r.direction.as_str() {
            "increasing" => 1.0,
            "decreasing" => -1.0,
            d => {
                return Err(format!(
                    "the section's direction `{d}` is neither `increasing` nor `decreasing`"
                ));
            }
        };
        if let Some(extra) = r
            .segment
            .keys()
            .find(|k| !states.contains(k) || **k == r.state)
        {
            return Err(format!(
                "the section's segment names `{extra}`, not another state"
            ));
        }
        let segment = states
            .iter()
            .enumerate()
            .map(|(j, name)| {
                if j == axis {
                    return Ok(Interval::point(r.value));
                }
                match r.segment.get(name) {
                    Some(&(lo, hi)) if lo.is_finite() && hi.is_finite() && lo <= hi => {
                        Ok(Interval::new(lo, hi))
                    }
                    Some(_) => Err(format!("the section's range of `{name}` is not a range")),
                    None => Err(format!("the section's segment has no range for `{name}`")),
                }
            })
            .collect::<Result<_, String>>()?;
        let positive = |t: f64| t.is_finite() && t > 0.0;
        if !(r.value.is_finite() && positive(r.from_horizon) && positive(r.horizon)) {
            return Err("the section's value or horizons are not positive numbers".into());
        }
        Ok(Return {
            section: Section {
                axis,
                value: r.value,
                direction,
                segment,
            },
            from_horizon: r.from_horizon,
            horizon: r.horizon,
            from_pieces: r.from_pieces,
            pieces: r.pieces,
        })
    }

    /// The section in words: `{y = 0.0125, crossed decreasing, x in [1.9, 2.1]}`.
    fn words(&self, states: &[String]) -> String {
        let s = &self.section;
        let ranges: Vec<String> = (0..states.len())
            .filter(|&j| j != s.axis)
            .map(|j| {
                format!(
                    "{} in [{:.4}, {:.4}]",
                    states[j], s.segment[j].lo, s.segment[j].hi
                )
            })
            .collect();
        format!(
            "{{{} = {:.4}, crossed {}, {}}}",
            states[s.axis],
            s.value,
            self.direction_word(),
            ranges.join(", ")
        )
    }

    /// How trajectories cross the section: `increasing` or `decreasing`.
    fn direction_word(&self) -> &'static str {
        if self.section.direction > 0.0 {
            "increasing"
        } else {
            "decreasing"
        }
    }
}

/// The all-time guarantee of a working-region certificate whose Xb holds
/// the return `r`'s enclosures.
fn returning_guarantee(spec: &Spec, r: &Return) -> Guarantee {
    Guarantee {
        kind: "all-time".into(),
        horizon: None,
        proof: Some("enclosure, then returns to a section".into()),
        pieces: None,
        section: Some(r.to_record(&spec.states)),
        statement: format!(
            "every trajectory from X0 stays in {{B <= 0}} ∩ Xb for all t >= 0, and none meets the unsafe set: validated enclosures inside Xb take every trajectory from X0 to the section {} by t = {}, and every trajectory from the section back to it within {}, so none ever leaves Xb",
            r.words(&spec.states),
            r.from_horizon,
            r.horizon
        ),
        notes: Vec::new(),
        ranged_inputs: None,
    }
}

/// Whether the return `r`'s enclosures, from the box `initial` and from
/// the section, meet the section and lie inside the problem's working
/// region; why not, if not (no step is taken after `deadline`).
fn returns_inside(
    spec: &Spec,
    problem: &Problem,
    model: &BarrierModel,
    initial: &[(Rational, Rational)],
    r: &Return,
    deadline: Option<std::time::Instant>,
) -> Result<(), String> {
    // Held inputs known by range ride along, as `enclosed_region` took them.
    let (flow, x0) = horizon_start(model, initial)?;
    let p: &[Interval] = &[];
    let n = initial.len();
    if r.section.segment.len() != n || r.section.axis >= n {
        return Err("the section has another number of states".into());
    }
    let from_section = section_start(&r.section, &x0[n..]);
    let mut region = InRegion::new(spec, problem, n)?;
    let mut unsafe_set = MissesUnsafe::new(spec, problem)?;
    // No test from the centres, as for `stays_inside`.
    for (from, horizon, pieces, what) in [
        (&x0, r.from_horizon, r.from_pieces, "from X0"),
        (&from_section, r.horizon, r.pieces, "from the section"),
    ] {
        let limits = SplitLimits {
            max_pieces: pieces.clamp(1, MAX_PIECES),
            deadline,
            from_centre: false,
        };
        // The search `enclosed_region` made, replayed (see `stays_inside`),
        // then the search inside Xb.
        let mut safe = |step: &TubeStep| unsafe_set.misses(step);
        let replayed = enclose_to_section(&flow, from, p, horizon, &r.section, &mut safe, &limits);
        if replayed.is_ok_and(|e| region.holds_all(&e)) {
            continue;
        }
        let mut inside = |step: &TubeStep| region.holds(step);
        enclose_to_section(&flow, from, p, horizon, &r.section, &mut inside, &limits).map_err(
            |e| match e {
                SplitError::Failed {
                    error: EnclosureError::Unaccepted,
                    ..
                } => {
                    format!(
                        "{what}: the enclosure does not show every trajectory meeting the section"
                    )
                }
                e => format!("{what}: {}", split_failure(e)),
            },
        )?;
    }
    Ok(())
}

/// Enclosures of every trajectory from the box `from` over `[0, horizon]`
/// with [`RETURN_ENCLOSURES`], split within `limits`, every step passing
/// `keep` and each enclosure showing every trajectory meeting `section`.
fn enclose_to_section(
    flow: &Flow,
    from: &[Interval],
    p: &[Interval],
    horizon: f64,
    section: &Section,
    keep: &mut dyn FnMut(&TubeStep) -> bool,
    limits: &SplitLimits,
) -> Result<Vec<Enclosure>, SplitError> {
    enclose_split_accepting(
        flow,
        from,
        p,
        horizon,
        &RETURN_ENCLOSURES,
        &RETURN_ENCLOSURES[..PIECE_ENCLOSURES],
        keep,
        &mut |e| section.met_by(&e.steps).is_some(),
        limits,
    )
}

/// Whether simulations from the box `initial` over a long time show the
/// trajectories coming back to some section ([`proposals`] offers one):
/// only then can [`enclosed_region`] find a return (a field that does not
/// compile, or a held input without a range, says no). `Some`: how much
/// the simulated crossings contract, the least over the sections offered
/// (below [`NEUTRAL_CONTRACTION`] the trajectories converge onto a cycle,
/// and a return is tried).
pub fn may_return(
    spec: &Spec,
    problem: &Problem,
    initial: &[(Rational, Rational)],
    horizon: f64,
) -> Option<f64> {
    let (_, symbolic) = crate::model::closed_loop(spec, problem);
    let found = held_inputs(&symbolic)
        .and_then(|p| section_proposals(spec, problem, &enclosed_box(initial), &p, horizon))
        .ok()?;
    found.iter().map(|p| p.contraction).reduce(f64::min)
}

/// The sections [`proposals`] offers for trajectories of the problem's
/// closed loop from the box `x0`, under every scenario of its held inputs'
/// ranges `p` ([`input_scenarios`]: the centre, then the corners), whose
/// cycles a section's segment must all hold.
fn section_proposals(
    spec: &Spec,
    problem: &Problem,
    x0: &[Interval],
    p: &[Interval],
    horizon: f64,
) -> Result<Vec<crate::sim::section::Proposal>, String> {
    use crate::sim::integrate::Field;
    use crate::sim::simulate::{Backend, CompiledField, input_scenarios};
    let compiled = CompiledField::new(spec, problem, Backend::Jit).map_err(|e| e.to_string())?;
    let ranges: Vec<(f64, f64)> = p.iter().map(|v| (v.lo, v.hi)).collect();
    let fields: Vec<Field<'_>> = input_scenarios(&ranges)
        .into_iter()
        .map(|values| Field::new(&*compiled.function, values))
        .collect();
    let bounds: Vec<(f64, f64)> = x0.iter().map(|v| (v.lo, v.hi)).collect();
    Ok(proposals(&fields, &bounds, horizon))
}

/// A return to a section among the proposals `found`, for trajectories of
/// `flow` (no inputs left; see [`horizon_start`]) from the box `x0`: the
/// first whose enclosures (each step passing `safe`, none after
/// `deadline`) show the return, with the region that holds them (`seed`
/// widened) and their tube boxes; or that none was proposed, or why none
/// was shown.
///
/// The first `n` coordinates are the states; any past them are held
/// inputs riding along at rate 0 (see [`horizon_start`]), which start
/// from the section over their ranges in `x0` as they do from X0. The
/// return is then one of the section times those ranges to itself: an
/// input's coordinate never moves, so only the states are tested against
/// the segment.
fn returning_region(
    flow: &Flow,
    x0: &[Interval],
    n: usize,
    seed: &WorkingRegion,
    found: Vec<crate::sim::section::Proposal>,
    safe: &mut dyn FnMut(&TubeStep) -> bool,
    deadline: Option<std::time::Instant>,
) -> ReturnSearch {
    let limits = SplitLimits {
        max_pieces: MAX_PIECES,
        deadline,
        from_centre: true,
    };
    if found.is_empty() {
        return ReturnSearch::NoSection;
    }
    // A neutral cycle's return is not tried: an enclosure is wider than
    // the states it holds, so it cannot come back strictly inside a
    // segment that the exact flow maps onto itself.
    let neutral = found.iter().all(|p| p.contraction >= NEUTRAL_CONTRACTION);
    let mut late = false;
    for proposal in found.into_iter().filter(|_| !neutral) {
        if deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            late = true;
            break;
        }
        let section = &proposal.section;
        // The enclosures from `from` meeting the section, or none (and
        // whether the time ran out).
        let mut enclose = |from: &[Interval], horizon: f64, late: &mut bool| {
            enclose_to_section(flow, from, &[], horizon, section, safe, &limits)
                .inspect_err(|e| {
                    *late |= matches!(e, SplitError::Late | SplitError::Failed { late: true, .. })
                })
                .ok()
        };
        // The section's return first: it decides most proposals.
        let from = section_start(section, &x0[n..]);
        let Some(from_section) = enclose(&from, proposal.horizon, &mut late) else {
            continue;
        };
        let Some(from_x0) = enclose(x0, proposal.from_horizon, &mut late) else {
            continue;
        };
        let region = from_x0
            .iter()
            .chain(&from_section)
            .fold(seed.clone(), |r, e| e.widened(&r));
        let mut tube = tube_boxes(&from_x0, n);
        tube.extend(tube_boxes(&from_section, n));
        return ReturnSearch::Found(Box::new(EnclosedRegion {
            region,
            pieces: 1,
            returns: Some(Return {
                section: proposal.section,
                from_horizon: proposal.from_horizon,
                horizon: proposal.horizon,
                from_pieces: from_x0.len(),
                pieces: from_section.len(),
            }),
            tube,
            note: None,
            evidence: Evidence {
                x0: x0.to_vec(),
                from_x0,
                from_section,
                varying_inputs: false,
            },
        }));
    }
    let why = if neutral {
        "they do not converge onto a cycle (their crossings spread as much at the end as at the start: a neutral cycle, as under a conserved quantity, returns no segment strictly inside itself, and no invariant has the trajectories strictly entering it)"
    } else if late {
        "the time ran out before an enclosure showed a return (a longer --timeout may show it)"
    } else {
        "no proposed section's enclosures showed the return (they grew too wide, or met the unsafe set)"
    };
    ReturnSearch::NotShown(format!(
        "simulated trajectories come back to a section, but no return was shown, so not all time: {why}"
    ))
}

/// The box a return's enclosures from `section` start from: its segment
/// (the states), then the ranges of the held inputs `riding` along.
fn section_start(section: &Section, riding: &[Interval]) -> Vec<Interval> {
    section.segment.iter().chain(riding).copied().collect()
}

/// What the search for a return to a section found.
enum ReturnSearch {
    /// A return, and the region that holds its enclosures.
    Found(Box<EnclosedRegion>),
    /// No section that the simulated trajectories come back to.
    NoSection,
    /// Sections the trajectories come back to, but no return shown: why.
    NotShown(String),
}

/// The least [`crate::sim::section::Proposal::contraction`] of a cycle
/// said to be neutral: its crossings spread half as much at the end of the
/// simulation as at the start, or more.
pub const NEUTRAL_CONTRACTION: f64 = 0.5;

/// Whether no state of the step lies in the set given by the disjuncts
/// `compiled`: in every disjunct, some atom certainly fails over the step.
pub(super) fn misses(
    step: &TubeStep,
    compiled: &[Disjunct],
    scratch: &mut Vec<Interval>,
    out: &mut Vec<Interval>,
) -> bool {
    compiled
        .iter()
        .all(|d| atom_ranges(step, d, scratch, out).any(|(g, rel)| status(rel, g) == Status::False))
}

/// Whether every state of the step lies in the set given by the
/// disjuncts `compiled`: in some disjunct, every atom certainly holds.
fn holds_on(
    step: &TubeStep,
    compiled: &[Disjunct],
    scratch: &mut Vec<Interval>,
    out: &mut Vec<Interval>,
) -> bool {
    compiled
        .iter()
        .any(|d| atom_ranges(step, d, scratch, out).all(|(g, rel)| status(rel, g) == Status::True))
}

/// Each atom `g rel 0` of the disjunct `d` with an enclosure of `g` over
/// every state of the step: outward-rounded interval evaluation on the
/// tube box, intersected, where the atom is affine, with its row's bound
/// over the step ([`TubeStep::row`], much tighter across the motion).
fn atom_ranges<'a>(
    step: &'a TubeStep,
    d: &'a Disjunct,
    scratch: &mut Vec<Interval>,
    out: &'a mut Vec<Interval>,
) -> impl Iterator<Item = (Interval, Rel)> + 'a {
    d.tape.eval(&step.tube, scratch, out);
    out.iter()
        .zip(&d.rels)
        .zip(&d.rows)
        .map(move |((g, rel), row)| {
            let g = match row {
                Some((terms, constant)) => {
                    let r = step.row(terms) + *constant;
                    g.intersect(&r).unwrap_or(r)
                }
                None => *g,
            };
            (g, *rel)
        })
}

/// One disjunct of a set: its atoms as one tape of `g` (each atom
/// `g rel 0`), with the relations, and for each atom affine in the states
/// with coefficients that are doubles, its terms `(state, coefficient)`
/// and its constant enclosed: such an atom is bounded over a step by
/// [`TubeStep::row`] too, which is much tighter across the motion.
pub(super) struct Disjunct {
    pub(super) tape: Tape,
    pub(super) rels: Vec<Rel>,
    pub(super) rows: Vec<Option<AffineRow>>,
}

/// An affine atom's terms `(state, coefficient)` and its constant,
/// enclosed.
pub(super) type AffineRow = (Vec<(usize, f64)>, Interval);

/// The set's formula in disjunctive normal form, compiled (`what` names
/// the set in the error of a formula too large).
pub(super) fn compiled_disjuncts(
    spec: &Spec,
    set: usize,
    what: &str,
) -> Result<Vec<Disjunct>, String> {
    let disjuncts = formula::membership(spec, set)
        .dnf()
        .ok_or_else(|| format!("{what}'s formula is too large"))?;
    disjuncts
        .iter()
        .map(|atoms| {
            let gs: Vec<_> = atoms
                .iter()
                .map(|(l, _, r)| sx::sub(l.clone(), r.clone()))
                .collect();
            let rows = gs.iter().map(|g| exact_row(g, &spec.states)).collect();
            let rels = atoms.iter().map(|a| a.1).collect();
            let tape = Tape::new(&gs, &spec.states).map_err(|e| e.to_string())?;
            Ok(Disjunct { tape, rels, rows })
        })
        .collect()
}

/// The guarantee of a certified synthesis for the instance `spec`/`problem`
/// (with initial box `initial`, split into at most `pieces` pieces for
/// the enclosure, and the return to a section `returns`, as for
/// [`guarantee`]): proved in `mode` on the synthesis's bloated working
/// region. `None` when the synthesis is not certified.
#[allow(clippy::too_many_arguments)]
pub fn of_synthesis(
    spec: &Spec,
    problem: &Problem,
    mode: Mode,
    result: &super::Synthesis,
    initial: &[(Rational, Rational)],
    pieces: usize,
    returns: Option<&Return>,
    evidence: Option<&Evidence>,
) -> Option<Guarantee> {
    if !result.certified {
        return None;
    }
    let instance = certificate_instance(spec, problem, mode, result);
    let mut g = guarantee(
        instance.spec(),
        instance.problem(),
        instance.model(),
        Some(initial),
        pieces,
        returns,
        evidence,
        None,
    );
    let reasons = std::mem::take(&mut g.notes);
    g.notes = reasons;
    g.notes
        .extend(vacuity_notes(spec, problem, result, g.kind == "until-exit"));
    if g.kind == "until-exit" {
        g.notes.extend(
            result
                .report
                .as_ref()
                .and_then(|r| containment_note(problem, r)),
        );
    }
    Some(g)
}

/// The instance a synthesis's certificate is proved for: `problem` in
/// `mode`, on the problem's own set or on the synthesis's region.
pub fn certificate_instance(
    spec: &Spec,
    problem: &Problem,
    mode: Mode,
    result: &super::Synthesis,
) -> crate::model::instance::Instance {
    let instance = crate::model::instance::Instance::of(spec, problem);
    if result.on_declared_set {
        instance
    } else {
        instance.with_region(result.region.to_shape())
    }
    .with_mode(mode)
}

/// For a problem that does not require X0 ⊆ Xb, what its report says of
/// it when not proved: those trajectories are not covered. `None` when the
/// problem requires it (a valid report then proved it) or it was proved.
pub fn containment_note(problem: &Problem, report: &crate::verify::Report) -> Option<String> {
    use crate::verify::Verdict;
    if problem.requires_containment() {
        return None;
    }
    let c = report
        .conditions
        .iter()
        .find(|c| c.name == crate::model::conditions::ConditionKind::Contained.name())?;
    let at = c.counterexample.as_ref().map(|cx| {
        let point: Vec<String> = cx
            .point
            .iter()
            .map(|(n, v)| format!("{n} = {v:.4}"))
            .collect();
        format!(" (at {})", point.join(", "))
    });
    match c.verdict {
        Verdict::Valid => None,
        Verdict::Invalid => Some(format!(
            "X0 is not inside Xb{}: the trajectories from points of X0 outside Xb are not covered",
            at.unwrap_or_default()
        )),
        Verdict::Unknown => Some(
            "X0 ⊆ Xb is not proved: the trajectories from points of X0 outside Xb, if any, are not covered"
                .into(),
        ),
    }
}

/// Samples of the region drawn for [`vacuity_notes`].
const VACUITY_SAMPLES: usize = 4000;

/// What the certified statement may fail to say, seen at seeded samples of
/// the synthesis's working region: `{B <= 0}` covering nearly all of it (the
/// bound is then Xb itself), or, when `until_exit` (nothing keeps the
/// trajectories in Xb), an unsafe set that no sample reaches (the
/// certificate then shows nothing about it beyond Xb; with an all-time or
/// horizon guarantee the trajectories stay in Xb, so they never reach it).
pub fn vacuity_notes(
    spec: &Spec,
    problem: &Problem,
    result: &super::Synthesis,
    until_exit: bool,
) -> Vec<String> {
    use rand::{Rng, SeedableRng};
    let region = &result.region;
    let n = spec.states.len();
    // The region's bounding box (rows on single states; the time axis and
    // unbounded states have none and are skipped).
    let bounds: Vec<Option<(f64, f64)>> = (0..n)
        .map(|i| {
            region
                .rows
                .iter()
                .find(|r| r.terms == [(i, 1.0)])
                .map(|r| (r.lo, r.hi))
        })
        .collect();
    if bounds.iter().any(Option::is_none) || problem.time.is_some() {
        return Vec::new();
    }
    let exact = crate::symbolic::rational::exact_all(&result.coefficients);
    let b = crate::model::combine(&result.basis, &exact);
    let unsafe_set = problem.unsafe_set.map(|u| formula::membership(spec, u));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    let (mut inside, mut below, mut in_unsafe) = (0usize, 0usize, 0usize);
    for _ in 0..VACUITY_SAMPLES {
        let x: Vec<f64> = bounds
            .iter()
            .map(|b| {
                let (lo, hi) = b.expect("checked above");
                lo + (hi - lo) * rng.random::<f64>()
            })
            .collect();
        if !region.contains(&x) {
            continue;
        }
        inside += 1;
        let v = b.eval_f64(
            &|name| {
                spec.states
                    .iter()
                    .position(|s| s == name)
                    .map_or(f64::NAN, |k| x[k])
            },
            &[],
        );
        below += usize::from(v <= 0.0);
        if let Some(u) = &unsafe_set {
            in_unsafe += usize::from(u.holds_at(&x, &spec.states));
        }
    }
    let mut notes = Vec::new();
    if inside > 0 && below * 100 >= inside * 99 {
        notes.push(format!(
            "B <= 0 at {below} of {inside} samples of Xb: the reach-set bound is (nearly) Xb itself"
        ));
    }
    if until_exit && unsafe_set.is_some() && inside > 0 && in_unsafe == 0 {
        notes.push(format!(
            "the unsafe set meets none of {inside} samples of Xb: the certificate says nothing of it beyond Xb"
        ));
    }
    notes
}

/// One line of text for `g`: `guarantee: horizon [0, T] (enclosure): ...`.
pub fn describe(g: &Guarantee) -> String {
    let span = g.horizon.map(|t| format!(" [0, {t}]")).unwrap_or_default();
    let proof = g
        .proof
        .as_ref()
        .map(|p| format!(" ({p})"))
        .unwrap_or_default();
    let mut text = format!("guarantee: {}{span}{proof}: {}", g.kind, g.statement);
    for n in &g.notes {
        text.push_str(&format!("\n  note: {n}"));
    }
    text
}

/// `g` as a row `Σ c_i x_i` and an enclosure of its constant, when it is
/// affine with every coefficient exactly a double.
fn exact_row(g: &sx::Expr, states: &[String]) -> Option<AffineRow> {
    let (c, d) = crate::verify::prover::linear_form(g, states)?;
    let mut terms = Vec::new();
    for (i, q) in c.iter().enumerate() {
        if num_traits::Zero::is_zero(q) {
            continue;
        }
        let v = to_f64(q);
        if rational_from_f64(v).as_ref() != Some(q) {
            return None;
        }
        terms.push((i, v));
    }
    Some((terms, Interval::from_rational(&d)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states() -> Vec<String> {
        vec!["x".into(), "y".into()]
    }

    fn a_return() -> Return {
        Return {
            section: Section {
                axis: 1,
                value: 0.0125,
                direction: -1.0,
                segment: vec![Interval::new(1.95, 2.15), Interval::point(0.0125)],
            },
            from_horizon: 1.35,
            horizon: 7.52,
            from_pieces: 1,
            pieces: 4,
        }
    }

    #[test]
    fn a_return_survives_its_record() {
        let r = a_return();
        let record = r.to_record(&states());
        assert_eq!(record.state, "y");
        assert_eq!(record.direction, "decreasing");
        assert_eq!(record.segment.keys().collect::<Vec<_>>(), ["x"]);
        assert_eq!(Return::from_record(&record, &states()), Ok(r));
    }

    #[test]
    fn a_record_that_is_not_a_return_says_why() {
        let good = a_return().to_record(&states());
        let why = |change: &dyn Fn(&mut SectionRecord)| {
            let mut r = good.clone();
            change(&mut r);
            Return::from_record(&r, &states()).unwrap_err()
        };
        assert!(why(&|r| r.state = "z".into()).contains("`z` is not a state"));
        assert!(why(&|r| r.direction = "up".into()).contains("neither"));
        assert!(
            why(&|r| {
                r.segment.insert("y".into(), (0.0, 1.0));
            })
            .contains("not another state")
        );
        assert!(
            why(&|r| {
                r.segment.remove("x");
            })
            .contains("no range for `x`")
        );
        assert!(
            why(&|r| {
                r.segment.insert("x".into(), (2.0, 1.0));
            })
            .contains("not a range")
        );
        assert!(why(&|r| r.horizon = 0.0).contains("not positive"));
        assert!(why(&|r| r.from_horizon = f64::NAN).contains("not positive"));
    }

    /// The enclosures an enclosed region keeps stand for the guarantee only
    /// where they show what it needs inside the certificate's Xb: from the
    /// same X0, every step inside Xb, and a return's for a return. Where
    /// they do not, the guarantee encloses again and says what it finds.
    #[test]
    fn kept_enclosures_stand_only_for_what_they_show_inside_xb() {
        let source = "system:\n  name: hopf\n  states: [x, y]\n  dynamics:\n    x: x - 2*y - x*(x^2 + y^2)\n    y: 2*x + y - y*(x^2 + y^2)\nsets:\n  d: {box: {x: [-3, 3], y: [-3, 3]}}\n  i: {box: {x: [0.25, 0.35], y: [0.05, 0.15]}}\n  u: {where: \"x + y >= 1.6\"}\ntemplates:\n  q: {degree: 2}\nproblems:\n  p: {domain: d, initial: i, unsafe: u, template: q, mode: working-region, horizon: 0.5}\n";
        let spec = crate::front::parse_spec(source, "hopf.yaml").unwrap();
        let problem = &spec.problems[0];
        let model = BarrierModel::build(&spec, problem);
        let initial = crate::model::instance::initial_box(&spec, problem).unwrap();
        let enclosed = enclosed_region(
            &spec,
            problem,
            &model,
            &initial,
            0.5,
            RegionKind::Octagon,
            InputPaths::Constant,
            None,
        )
        .unwrap();
        let r = enclosed
            .returns
            .clone()
            .expect("the trajectories return to a section");
        let on = |region: &WorkingRegion| {
            crate::model::instance::Instance::of(&spec, problem)
                .with_region(region.to_shape())
                .into_parts()
        };
        let (ispec, iproblem) = on(&enclosed.region);
        let e = &enclosed.evidence;
        assert!(e.inside(&ispec, &iproblem, &initial, Some(&r.section)));
        // Not a horizon's enclosures, and not from another X0.
        assert!(!e.inside(&ispec, &iproblem, &initial, None));
        let mut other = initial.clone();
        other[0].1 = other[0].0.clone();
        assert!(!e.inside(&ispec, &iproblem, &other, Some(&r.section)));
        let model_on = |s: &Spec, p: &Problem| BarrierModel::build(s, p);
        let all_time = |s: &Spec, p: &Problem| {
            guarantee(
                s,
                p,
                &model_on(s, p),
                Some(&initial),
                1,
                Some(&r),
                Some(e),
                None,
            )
        };
        assert_eq!(all_time(&ispec, &iproblem).kind, "all-time");
        // An Xb that leaves out part of the tube: the enclosures do not
        // stand, and enclosing again inside it shows no return either.
        let mut smaller = enclosed.region.clone();
        let row = &mut smaller.rows[0];
        row.hi -= 0.25 * (row.hi - row.lo);
        let (sspec, sproblem) = on(&smaller);
        assert!(!e.inside(&sspec, &sproblem, &initial, Some(&r.section)));
        let g = all_time(&sspec, &sproblem);
        assert_ne!(g.kind, "all-time", "{g:?}");
        assert!(
            g.notes
                .iter()
                .any(|n| n.contains("return to the section was not shown")),
            "{g:?}"
        );
    }
}
