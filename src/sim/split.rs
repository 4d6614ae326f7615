//! Validated enclosures of a box split into pieces.
//!
//! One enclosure of a wide box can fail where enclosures of its parts do
//! not: its width grows with the flow's nonlinearity, so the a priori step
//! fails, or a step's tube fails the caller's test (it may meet an unsafe
//! set, or leave a region) only because it is wide. The trajectories from
//! the box are those from its pieces, so enclosures of the pieces together
//! enclose them all. A piece that fails is bisected, depth first, the lower
//! half first, along the side that most of the states' spread comes from
//! when it failed: by the linearised flow along its centre's trajectory
//! ([`Flow::sensitivity`]), `Φ`, and along the trajectory from the centre
//! of each upper face, `Φ^(i)`, the side `i` with the largest
//! `Σ_j (|Φ_ji| w_i + Σ_l |Φ^(i)_jl - Φ_jl| w_l) / (m_j + w_j)` over the
//! states `j` that move, where `w` is the piece's widths and `m_j` how far
//! state `j` moved (a unit-free measure: each state's spread against its
//! own scale); among sides within 1/64 of the largest, and where no
//! sensitivity is known, along its widest side relative to the whole
//! box's. The first term is the spread to first order: a side that the
//! flow contracts, or that feeds no state, is then not halved in vain
//! (splitting the coupled Van der Pol's `y` sides first, as relative widths
//! did, doubled the pieces). The second is the spread to second order that
//! the side carries, how the linear map varies along it: a zonotope carries
//! a linear map exactly, so this is what an enclosure loses (a PID loop
//! linear in its states, on a mass known by range that multiplies them,
//! took 16 pieces with the first term alone, halving the states, and 4
//! with both, halving the mass). A coordinate that does not move (a held
//! input riding along) counts only through the states: its own width
//! counted as spread drew every split of Van der Pol's return with a
//! ranged damping to the damping. The pieces and their order depend only
//! on the box, the settings and the test, so a second run with the same
//! inputs splits alike.

use super::enclosure::{Enclosure, EnclosureError, EnclosureOptions, Flow, Sensitivity, TubeStep};
use crate::exec::interval::Interval;
use std::time::Instant;

/// How far a split enclosure may go.
#[derive(Clone, Copy, Debug)]
pub struct SplitLimits {
    /// Most pieces: a piece that fails when there are this many is not
    /// split (1: the box is enclosed whole or not at all).
    pub max_pieces: usize,
    /// No step is taken after it, and no piece split.
    pub deadline: Option<Instant>,
    /// Whether a piece that fails is first tried from the single state at
    /// its centre: where that enclosure fails too, no split can help (the
    /// trajectory itself may fail the test), and the search ends at once.
    /// Only when the pieces are a power of two in number (the box whole,
    /// then each time they have doubled): a hopeless search is still found
    /// out, the pieces at most doubling between two tries, and a search
    /// that succeeds pays a few enclosures for it (one for every failed
    /// piece was a fifth of the Brusselator's return search).
    pub from_centre: bool,
}

/// Why a split enclosure was not found.
#[derive(Clone, Debug, PartialEq)]
pub enum SplitError {
    /// The deadline passed during a step.
    Late,
    /// A piece's enclosure failed (`error`: its last setting's) and it was
    /// not split: the deadline had passed (`late`), or there were
    /// [`SplitLimits::max_pieces`] pieces.
    Failed {
        /// The piece's last error.
        error: EnclosureError,
        /// Whether the deadline, not the piece limit, stopped the split.
        late: bool,
    },
    /// A piece's enclosure failed, and so did the enclosure from its centre.
    Centre(EnclosureError),
}

/// Encloses every trajectory from the box `x0` (inputs `p`) over
/// `[0, horizon]`, every step passing `keep`, splitting `x0` where an
/// enclosure fails: the box whole is tried with each of `whole`'s settings
/// in turn, every piece with `piece`'s. The enclosures of the pieces, in
/// the order they were found; together they hold every trajectory from
/// `x0` (one enclosure when `x0` needed no split).
#[allow(clippy::too_many_arguments)]
pub fn enclose_split(
    flow: &Flow,
    x0: &[Interval],
    p: &[Interval],
    horizon: f64,
    whole: &[EnclosureOptions],
    piece: &[EnclosureOptions],
    keep: &mut dyn FnMut(&TubeStep) -> bool,
    limits: &SplitLimits,
) -> Result<Vec<Enclosure>, SplitError> {
    enclose_split_accepting(
        flow,
        x0,
        p,
        horizon,
        whole,
        piece,
        keep,
        &mut |_| true,
        limits,
    )
}

/// [`enclose_split`], where an enclosure whose steps all pass `keep` must
/// pass `accept` too (it shows something of the whole tube, such as a
/// return to a section): one that does not fails as
/// [`EnclosureError::Unaccepted`], and its box is split like any other.
#[allow(clippy::too_many_arguments)]
pub fn enclose_split_accepting(
    flow: &Flow,
    x0: &[Interval],
    p: &[Interval],
    horizon: f64,
    whole: &[EnclosureOptions],
    piece: &[EnclosureOptions],
    keep: &mut dyn FnMut(&TubeStep) -> bool,
    accept: &mut dyn FnMut(&Enclosure) -> bool,
    limits: &SplitLimits,
) -> Result<Vec<Enclosure>, SplitError> {
    let past_deadline = || limits.deadline.is_some_and(|d| Instant::now() >= d);
    // A step past the deadline ends its enclosure as one that fails, and
    // the whole search with it: `late` is set.
    let late = std::cell::Cell::new(false);
    let mut guarded = |step: &TubeStep| {
        if past_deadline() {
            late.set(true);
            return false;
        }
        keep(step)
    };
    let widths: Vec<f64> = x0.iter().map(|v| v.hi - v.lo).collect();
    // Pieces still to enclose (depth first), and the enclosures found.
    let mut todo = vec![x0.to_vec()];
    let mut pieces = 1usize;
    let mut found = Vec::new();
    while let Some(box_) = todo.pop() {
        let settings = if pieces == 1 { whole } else { piece };
        let r = first_enclosure(flow, &box_, p, horizon, settings, &mut guarded, accept);
        if late.get() {
            return Err(SplitError::Late);
        }
        let error = match r {
            Ok(enclosure) => {
                found.push(enclosure);
                continue;
            }
            Err(e) => e,
        };
        if limits.from_centre && pieces.is_power_of_two() {
            let centre: Vec<Interval> = box_.iter().map(|v| Interval::point(v.mid())).collect();
            let r = first_enclosure(flow, &centre, p, horizon, piece, &mut guarded, accept);
            if late.get() {
                return Err(SplitError::Late);
            }
            if let Err(e) = r {
                return Err(SplitError::Centre(e));
            }
        }
        let late = past_deadline();
        if pieces >= limits.max_pieces || late {
            return Err(SplitError::Failed { error, late });
        }
        let inputs: Vec<f64> = p.iter().map(|v| v.mid()).collect();
        let spread = Spread::of(flow, &box_, &inputs, failed_at(&error, horizon));
        let (lower, upper) = bisected(box_, &widths, spread.as_ref());
        todo.push(upper);
        todo.push(lower);
        pieces += 1;
    }
    Ok(found)
}

/// The enclosure of the first of `settings` whose steps all pass `keep`
/// and which passes `accept`, or the last setting's error.
fn first_enclosure(
    flow: &Flow,
    x0: &[Interval],
    p: &[Interval],
    horizon: f64,
    settings: &[EnclosureOptions],
    keep: &mut dyn FnMut(&TubeStep) -> bool,
    accept: &mut dyn FnMut(&Enclosure) -> bool,
) -> Result<Enclosure, EnclosureError> {
    let mut last = EnclosureError::Arguments("no enclosure settings".into());
    for options in settings {
        match flow.enclose_while(x0, p, horizon, options, keep) {
            Ok(enclosure) if accept(&enclosure) => return Ok(enclosure),
            Ok(_) => last = EnclosureError::Unaccepted,
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// When the enclosure that failed with `error` failed: the time its
/// trajectories' spread had at the failure (the horizon when the whole
/// enclosure was refused).
fn failed_at(error: &EnclosureError, horizon: f64) -> f64 {
    match error {
        EnclosureError::NoApriori { from, .. } => *from,
        EnclosureError::Diverges { at } | EnclosureError::Left { at } => *at,
        _ => horizon,
    }
}

/// The linearised flow of a piece at the time its enclosure failed: from
/// its centre, and from the centre of each of its upper faces (the change
/// says how the linear map varies across the piece, side by side).
struct Spread {
    centre: Sensitivity,
    faces: Vec<Option<Sensitivity>>,
}

impl Spread {
    /// The spread of `box_` under `flow` (inputs `p`) at `t`; `None` where
    /// the centre's has none.
    fn of(flow: &Flow, box_: &[Interval], p: &[f64], t: f64) -> Option<Spread> {
        let centre: Vec<f64> = box_.iter().map(|v| v.mid()).collect();
        let at_centre = flow.sensitivity(&centre, p, t)?;
        let faces = box_
            .iter()
            .enumerate()
            .map(|(k, side)| {
                let w = side.hi - side.lo;
                (w > 0.0)
                    .then(|| {
                        let mut face = centre.clone();
                        face[k] += w / 2.0;
                        flow.sensitivity(&face, p, t)
                    })
                    .flatten()
            })
            .collect();
        Some(Spread {
            centre: at_centre,
            faces,
        })
    }

    /// Side `i`'s share of the spread of the piece with widths `w` (see
    /// the module documentation): its first-order part, and the
    /// second-order part from how the linear map varies along it, each
    /// moving state's against its own scale.
    fn of_side(&self, i: usize, w: &[f64]) -> f64 {
        let s = &self.centre;
        let n = w.len();
        let moving = (0..n).filter(|&j| s.motion[j] > 0.0);
        let first: f64 = moving
            .clone()
            .map(|j| (s.phi[j * n + i] * w[i]).abs() / (s.motion[j] + w[j]))
            .sum();
        let Some(face) = &self.faces[i] else {
            return first;
        };
        let second: f64 = moving
            .map(|j| {
                let change: f64 = (0..n)
                    .map(|l| ((face.phi[j * n + l] - s.phi[j * n + l]) * w[l]).abs())
                    .sum();
                change / (s.motion[j] + w[j])
            })
            .sum();
        first + second
    }
}

/// The box's halves, lower first, along the side with the largest share
/// of `spread` (see the module documentation), ties (within 1/64) to the
/// widest side relative to `widths` (the whole box's).
fn bisected(
    box_: Vec<Interval>,
    widths: &[f64],
    spread: Option<&Spread>,
) -> (Vec<Interval>, Vec<Interval>) {
    let n = box_.len();
    let own: Vec<f64> = box_.iter().map(|v| v.hi - v.lo).collect();
    let relative = |i: usize| own[i] / widths[i].max(f64::MIN_POSITIVE);
    let spread: Vec<f64> = (0..n)
        .map(|i| spread.map_or(0.0, |s| s.of_side(i, &own)))
        .collect();
    let most = spread.iter().copied().fold(0.0, f64::max);
    let k = (0..n)
        .filter(|&i| spread[i] >= most * (1.0 - 1.0 / 64.0))
        .max_by(|&i, &j| relative(i).total_cmp(&relative(j)))
        .expect("at least one state");
    let mid = box_[k].mid();
    let (mut lower, mut upper) = (box_.clone(), box_);
    lower[k].hi = mid;
    upper[k].lo = mid;
    (lower, upper)
}
