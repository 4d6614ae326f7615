//! Returns to a section: a bound for all time from enclosures of finite
//! time, for trajectories that come back (an attracting periodic orbit).
//!
//! A section is a piece `S = {x : x_i = c, x_j ∈ [l_j, u_j] for j ≠ i}` of
//! a coordinate hyperplane. Let `g(x) = s·(x_i - c)` with `s = ±1` the
//! direction in which trajectories cross it. Suppose a validated enclosure
//! of every trajectory from a set `A` has, at some step end `t_a`, every
//! state strictly on the side `g < 0`, at a later step end `t_b` every
//! state strictly on the side `g > 0`, and every tube box between them
//! whose range of `g` holds 0 lies, in its other states, inside the
//! segment's ranges. Then every trajectory from `A` meets `S`: `g` changes
//! sign on `[t_a, t_b]`, so it vanishes at some `t*`, and the state then
//! lies in the tube box of the step holding `t*` (where `g` may be 0), so
//! inside the ranges, and on the hyperplane: in `S`.
//!
//! With `A = S` itself (`t_a > 0`: a state of `S` has `g = 0`, not `< 0`),
//! every trajectory from `S` comes back to `S` after at least `t_a` and at
//! most `t_b`, staying in the tube until then; from there it does the same
//! again. So the tube of `[0, t_b]` from `S` holds every trajectory from
//! `S` for all time, and with the tube from X0 up to its own crossing, it
//! holds every trajectory from X0 for all time. Nothing is sampled: the
//! section is chosen from simulations ([`proposals`]), but only enclosures
//! prove that it works.

use super::enclosure::TubeStep;
use super::integrate::{Field, Method, Trajectory, integrate};
use crate::exec::interval::Interval;

/// A piece of the hyperplane `x_axis = value`, crossed in `direction`.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    /// The state whose value defines the hyperplane.
    pub axis: usize,
    /// The hyperplane's value (exact: a double).
    pub value: f64,
    /// `1.0` where trajectories cross with `x_axis` increasing, `-1.0`
    /// decreasing.
    pub direction: f64,
    /// Every state's range on the piece; the axis's is `[value, value]`.
    pub segment: Vec<Interval>,
}

impl Section {
    /// An enclosure of `g = direction·(x_axis - value)` over every state of
    /// the box `b`.
    fn side(&self, b: &[Interval]) -> Interval {
        (b[self.axis] - Interval::point(self.value)) * Interval::point(self.direction)
    }

    /// The steps (a count from the first) by which every trajectory that
    /// `steps` encloses (from `steps[0].start`) has met the section, or
    /// `None` where the enclosure does not show it (see the module
    /// documentation: the first step end strictly on the side `g < 0`, the
    /// first after it strictly on `g > 0`, and every step between whose
    /// states may have `g = 0` inside the segment's ranges). A start strictly
    /// on `g < 0` counts as the first such end.
    pub fn met_by(&self, steps: &[TubeStep]) -> Option<usize> {
        let first = steps.first()?;
        let marks = std::iter::once(&first.start).chain(steps.iter().map(|s| &s.end));
        let below = marks.clone().position(|b| self.side(b).hi < 0.0)?;
        let above = marks
            .enumerate()
            .skip(below + 1)
            .find(|(_, b)| self.side(b).lo > 0.0)?
            .0;
        let on_segment = |step: &TubeStep| {
            (0..self.segment.len())
                .filter(|&j| j != self.axis)
                .all(|j| {
                    let v = step.row(&[(j, 1.0)]);
                    v.lo >= self.segment[j].lo && v.hi <= self.segment[j].hi
                })
        };
        steps[below..above]
            .iter()
            .all(|step| {
                let g = step.row(&[(self.axis, self.direction)])
                    - Interval::point(self.direction * self.value);
                g.lo > 0.0 || g.hi < 0.0 || on_segment(step)
            })
            .then_some(above)
    }
}

/// A section and the times to enclose, chosen from simulations.
#[derive(Clone, Debug, PartialEq)]
pub struct Proposal {
    /// The section.
    pub section: Section,
    /// The time to enclose from X0: every simulated trajectory has met the
    /// section by then, with a margin.
    pub from_horizon: f64,
    /// The time to enclose from the section: every simulated return is
    /// shorter, with a margin.
    pub horizon: f64,
    /// The spread of the runs' last crossings over that of their first
    /// (summed over the states other than the axis; under several fields,
    /// each field's runs apart, and the largest ratio): far below 1 where the
    /// trajectories converge onto a cycle, near 1 for a neutral one (a
    /// conserved quantity), whose returns no enclosure can show inside
    /// the segment.
    pub contraction: f64,
}

/// How long [`proposals`] simulates, in problem horizons (at least
/// [`MIN_SIMULATED`] time units): enough for a few returns of an orbit
/// whose period is about the horizon.
const HORIZONS_SIMULATED: f64 = 6.0;

/// The least time [`proposals`] simulates.
const MIN_SIMULATED: f64 = 20.0;

/// RK4 steps per simulated trajectory.
const SIMULATION_STEPS: usize = 8_000;

/// Most states for which [`proposals`] simulates from every vertex of X0
/// (16 runs); in more, the centre and the face centres only (a search
/// that could not have started in 8 states: 256 vertices' runs took
/// seconds).
const MOST_VERTEX_STATES: usize = 4;

/// The segment's ranges: the crossings' hull, widened on each side by this
/// share of its width (and [`SEGMENT_FLOOR`] times the value's scale):
/// room for the enclosure's width at the return.
const SEGMENT_MARGIN: f64 = 0.15;

/// The least widening of a segment's range, relative to its values' scale.
const SEGMENT_FLOOR: f64 = 1e-3;

/// The times to enclose: the simulated ones plus this share of the
/// longest return, so that the enclosure ends strictly past the section.
const TIME_MARGIN: f64 = 0.1;

/// Most sections [`proposals`] offers.
const MOST_PROPOSALS: usize = 9;

/// Steps of an enclosure over a return (as the first of the guarantee's
/// settings takes): a tube box spans the motion over its step, so a
/// segment's range is widened by [`STEPS_OF_ROOM`] steps' motion.
const ENCLOSURE_STEPS: f64 = 1024.0;

/// Steps' motion (see [`ENCLOSURE_STEPS`]) a segment's range has room for.
const STEPS_OF_ROOM: f64 = 4.0;

/// Sections that the trajectories from the box `x0` (the centre, the
/// vertices for up to 4 states, the face centres) cross again and again
/// over a long simulation under each of `fields`, the earliest reached
/// first; none where they do not (they settle at a rest point, leave, or
/// the simulation fails). The fields are the closed loop under each
/// scenario of held inputs known by range (the centre first; see
/// [`crate::sim::simulate::input_scenarios`]), or the one closed loop.
/// Each section passes through a point of the first field's centre's late
/// trajectory (its fastest, the largest rate relative to the state's late
/// spread, and points spread over its last return), across the state
/// fastest there; its segment is the hull of every simulated crossing
/// under every field, widened; its times cover every simulated first
/// crossing and return. Only guesses: the enclosures decide
/// ([`Section::met_by`]).
pub fn proposals(fields: &[Field<'_>], x0: &[(f64, f64)], horizon: f64) -> Vec<Proposal> {
    let Some(field) = fields.first() else {
        return Vec::new();
    };
    let long = (horizon * HORIZONS_SIMULATED).max(MIN_SIMULATED);
    let method = Method::Rk4 {
        step: long / SIMULATION_STEPS as f64,
    };
    let starts = sample_starts(x0);
    // One list of runs per field, each from every start.
    let runs: Option<Vec<Vec<Trajectory>>> = fields
        .iter()
        .map(|f| {
            starts
                .iter()
                .map(|s| integrate(f, s, long, method).ok())
                .collect()
        })
        .collect();
    let Some(runs) = runs.filter(|r| r.iter().flatten().all(|r| !r.ends_before(long))) else {
        return Vec::new();
    };
    let runs: Vec<(&Field<'_>, &[Trajectory])> =
        fields.iter().zip(runs.iter().map(Vec::as_slice)).collect();
    let centre = &runs[0].1[0];
    let half = centre.len() / 2;
    let mut spread = vec![(f64::INFINITY, f64::NEG_INFINITY); x0.len()];
    for k in half..centre.len() {
        widen(&mut spread, centre.state(k));
    }
    let fastest = (half..centre.len())
        .filter_map(|k| fastest_state(field, centre.state(k), &spread).map(|(v, _, _)| (v, k)))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    // A rest point (no motion late in the run) has no section.
    let Some((_, k)) = fastest.filter(|(v, _)| v * long > 1.0) else {
        return Vec::new();
    };
    let Some(first) = proposal_at(field, &runs, centre.state(k), &spread) else {
        return Vec::new();
    };
    // Points over the centre's last return, a return's share apart.
    let period = first.horizon;
    let dt = long / SIMULATION_STEPS as f64;
    // A motion that dies down (a spiral into a rest point) comes back
    // ever closer to the rest point, never to one segment: the settling
    // enclosure is the tool there.
    let window = ((period / dt) as usize).max(1);
    if !sustained(centre, window) {
        return Vec::new();
    }
    let share = period / (MOST_PROPOSALS - 1) as f64;
    let mut out: Vec<Proposal> = (0..MOST_PROPOSALS - 1)
        .filter_map(|j| {
            let back = ((j as f64 + 0.5) * share / dt) as usize;
            let k = centre.len().checked_sub(1 + back)?;
            proposal_at(field, &runs, centre.state(k), &spread)
        })
        .collect();
    out.push(first);
    out.sort_by(|a, b| a.from_horizon.total_cmp(&b.from_horizon));
    out
}

/// Least ratio of the motion's extent over the last `window` samples to
/// its extent over the `window` before, for a motion that is sustained.
const SUSTAINED: f64 = 0.9;

/// Whether the run's extent (the sum of its states' spreads) over its last
/// `window` samples is at least [`SUSTAINED`] times its extent over the
/// `window` samples before.
fn sustained(run: &Trajectory, window: usize) -> bool {
    let extent = |from: usize, to: usize| -> f64 {
        (0..run.dim)
            .map(|i| {
                let values = (from..to).map(|k| run.state(k)[i]);
                let hi = values.clone().fold(f64::NEG_INFINITY, f64::max);
                let lo = values.fold(f64::INFINITY, f64::min);
                hi - lo
            })
            .sum()
    };
    let end = run.len();
    let Some(start) = end.checked_sub(2 * window) else {
        return false;
    };
    extent(start + window, end) >= SUSTAINED * extent(start, start + window)
}

/// The state whose rate at `x` is largest relative to its spread (with
/// that ratio and the rate's sign).
fn fastest_state(field: &Field<'_>, x: &[f64], spread: &[(f64, f64)]) -> Option<(f64, usize, f64)> {
    let mut rate = vec![0.0; x.len()];
    field.eval(x, &mut rate);
    (0..x.len())
        .filter_map(|i| {
            let width = spread[i].1 - spread[i].0;
            (width > 0.0 && rate[i].is_finite() && rate[i] != 0.0)
                .then(|| (rate[i].abs() / width, i, rate[i].signum()))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// The section through `point` across `field`'s fastest state there,
/// fitted to the crossings of `runs` (each field's runs; see
/// [`proposals`]); `None` where a run crosses it fewer than three times.
fn proposal_at(
    field: &Field<'_>,
    runs: &[(&Field<'_>, &[Trajectory])],
    point: &[f64],
    spread: &[(f64, f64)],
) -> Option<Proposal> {
    let n = point.len();
    let (_, axis, direction) = fastest_state(field, point, spread)?;
    let value = point[axis];
    let side = |x: &[f64]| direction * (x[axis] - value);
    // Every crossing (from g < 0 to g >= 0) of every run: its time and
    // point (interpolated between samples), and the rates there.
    let mut hull = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
    let mut fastest = vec![0.0f64; n];
    let mut rate = vec![0.0; n];
    let (mut first_max, mut return_max) = (0.0f64, 0.0f64);
    let spread =
        |h: &[(f64, f64)]| -> f64 { (0..n).filter(|&j| j != axis).map(|j| h[j].1 - h[j].0).sum() };
    // The contraction under each field (whose cycles may differ from one
    // another's), the largest.
    let mut contraction = 0.0f64;
    for &(run_field, field_runs) in runs {
        // The hulls of these runs' first and last crossing points.
        let mut firsts = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
        let mut lasts = firsts.clone();
        for run in field_runs {
            let mut last: Option<f64> = None;
            let mut crossings = 0;
            let mut point = vec![0.0; n];
            for k in 1..run.len() {
                let (a, b) = (side(run.state(k - 1)), side(run.state(k)));
                if !(a < 0.0 && b >= 0.0) {
                    continue;
                }
                crossings += 1;
                let w = a / (a - b);
                let (ta, tb) = (run.times[k - 1], run.times[k]);
                let t = ta + w * (tb - ta);
                for (j, p) in point.iter_mut().enumerate() {
                    *p = run.state(k - 1)[j] + w * (run.state(k)[j] - run.state(k - 1)[j]);
                }
                widen(&mut hull, &point);
                if last.is_none() {
                    widen(&mut firsts, &point);
                }
                run_field.eval(run.state(k), &mut rate);
                for (f, r) in fastest.iter_mut().zip(&rate) {
                    *f = f.max(r.abs());
                }
                match last {
                    None => first_max = first_max.max(t),
                    Some(prev) => return_max = return_max.max(t - prev),
                }
                last = Some(t);
            }
            if crossings < 3 {
                return None;
            }
            widen(&mut lasts, &point);
        }
        let first_spread = spread(&firsts);
        if first_spread > 0.0 {
            contraction = contraction.max(spread(&lasts) / first_spread);
        }
    }
    let horizon = rounded_up(return_max * (1.0 + TIME_MARGIN));
    let segment = hull
        .iter()
        .enumerate()
        .map(|(j, &(lo, hi))| {
            if j == axis {
                return Interval::point(value);
            }
            let scale = lo.abs().max(hi.abs()).max(1.0);
            let motion = fastest[j] * horizon / ENCLOSURE_STEPS * STEPS_OF_ROOM;
            let pad = SEGMENT_MARGIN * (hi - lo) + SEGMENT_FLOOR * scale + motion;
            Interval::new(lo - pad, hi + pad)
        })
        .collect();
    Some(Proposal {
        section: Section {
            axis,
            value,
            direction,
            segment,
        },
        from_horizon: rounded_up(first_max + TIME_MARGIN * return_max),
        horizon,
        contraction,
    })
}

/// `hull` widened to hold `point`.
fn widen(hull: &mut [(f64, f64)], point: &[f64]) {
    for (h, &v) in hull.iter_mut().zip(point) {
        *h = (h.0.min(v), h.1.max(v));
    }
}

/// `t` rounded up to three significant digits (times a user reads).
fn rounded_up(t: f64) -> f64 {
    if t.is_nan() || t <= 0.0 {
        return t;
    }
    // Dividing by an integer power of ten (exact) rounds once, not twice.
    let digits = 10f64.powi(2 - t.log10().floor() as i32);
    (t * digits).ceil() / digits
}

/// The box's centre, its vertices (up to [`MOST_VERTEX_STATES`] states)
/// and its
/// face centres: the starts [`proposals`] simulates, the centre first.
fn sample_starts(x0: &[(f64, f64)]) -> Vec<Vec<f64>> {
    let n = x0.len();
    let centre: Vec<f64> = x0.iter().map(|(l, h)| 0.5 * (l + h)).collect();
    let mut starts = vec![centre.clone()];
    if n <= MOST_VERTEX_STATES {
        for mask in 0..1usize << n {
            starts.push(
                (0..n)
                    .map(|i| if mask >> i & 1 == 1 { x0[i].1 } else { x0[i].0 })
                    .collect(),
            );
        }
    }
    for i in 0..n {
        for end in [x0[i].0, x0[i].1] {
            let mut s = centre.clone();
            s[i] = end;
            starts.push(s);
        }
    }
    starts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(start: [(f64, f64); 2], tube: [(f64, f64); 2], end: [(f64, f64); 2]) -> TubeStep {
        let b = |v: [(f64, f64); 2]| v.iter().map(|&(l, h)| Interval::new(l, h)).collect();
        TubeStep {
            from: 0.0,
            to: 1.0,
            length: 1.0,
            start: b(start),
            rates: vec![Interval::new(-1e9, 1e9); 2],
            tube: b(tube),
            end: b(end),
        }
    }

    fn section() -> Section {
        // y = 0, crossed downwards, x in [1, 2].
        Section {
            axis: 1,
            value: 0.0,
            direction: -1.0,
            segment: vec![Interval::new(1.0, 2.0), Interval::point(0.0)],
        }
    }

    #[test]
    fn a_crossing_inside_the_segment_is_met() {
        let steps = [
            step(
                [(1.2, 1.4), (0.5, 0.6)],
                [(1.2, 1.5), (0.1, 0.6)],
                [(1.3, 1.5), (0.1, 0.2)],
            ),
            step(
                [(1.3, 1.5), (0.1, 0.2)],
                [(1.3, 1.7), (-0.3, 0.2)],
                [(1.5, 1.7), (-0.3, -0.1)],
            ),
        ];
        assert_eq!(section().met_by(&steps), Some(2));
    }

    #[test]
    fn a_crossing_that_may_leave_the_segment_or_not_end_is_not_met() {
        // The crossing's box reaches x = 2.1, outside [1, 2].
        let wide = [step(
            [(1.2, 1.4), (0.5, 0.6)],
            [(1.2, 2.1), (-0.3, 0.6)],
            [(1.5, 1.7), (-0.3, -0.1)],
        )];
        assert_eq!(section().met_by(&wide), None);
        // The end box still holds y = 0: not every trajectory has crossed.
        let short = [step(
            [(1.2, 1.4), (0.5, 0.6)],
            [(1.2, 1.5), (-0.1, 0.6)],
            [(1.3, 1.5), (-0.1, 0.2)],
        )];
        assert_eq!(section().met_by(&short), None);
        // A start on the section (g = 0) is not strictly before it: a
        // return needs a step end strictly before it first.
        let from_section = [step(
            [(1.2, 1.4), (0.0, 0.0)],
            [(1.2, 1.5), (-0.3, 0.0)],
            [(1.3, 1.5), (-0.3, -0.1)],
        )];
        assert_eq!(section().met_by(&from_section), None);
    }

    #[test]
    fn times_are_rounded_up_to_three_digits() {
        assert_eq!(rounded_up(6.6512), 6.66);
        assert_eq!(rounded_up(0.7), 0.7);
        assert_eq!(rounded_up(12.01), 12.1);
        assert!(rounded_up(0.012345) >= 0.012345);
    }
}
