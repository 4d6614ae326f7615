//! Working regions X_b: octagonal (or box) over-approximations of sampled
//! trajectories, and their bloating.
//!
//! The octagon of a point set is the tightest set of bounds on every `±x_i`
//! and `±x_i ± x_j`. Each bound is a linear functional, and a linear
//! functional attains its extremes over the convex hull of a finite set at
//! points of the set itself, so the octagon of the hull equals the octagon
//! of the points: no explicit hull is needed in any dimension.

use crate::exec::interval::Interval;
use crate::ir::{OctagonRow, Shape};
use crate::symbolic::rational::{Rational, rational_from_f64};
use serde::Serialize;

/// One row of a region: `lo <= Σ s_k x_{i_k} <= hi` with unit signs.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// `(state index, +1.0 or -1.0)`.
    pub terms: Vec<(usize, f64)>,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Row {
    fn value(&self, x: &[f64]) -> f64 {
        self.terms.iter().map(|(i, s)| s * x[*i]).sum()
    }

    /// Euclidean norm of the row's normal (1 or √2).
    fn norm(&self) -> f64 {
        (self.terms.len() as f64).sqrt()
    }
}

/// A linear constraint `normal · x <= bound` (for JSON output).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Constraint {
    /// One coefficient per state, in the spec's state order.
    pub normal: Vec<f64>,
    /// The right-hand side.
    pub bound: f64,
}

/// Which family of bounds a region uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RegionKind {
    /// Bounds on every `x_i` and `x_i ± x_j`.
    Octagon,
    /// Bounds on every `x_i` only.
    Box,
}

/// How to bloat a region.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bloat {
    /// Move every bound outward by `ε · ‖normal‖`: the result contains the
    /// Minkowski sum of the region and a Euclidean ball of radius `ε`.
    Absolute(f64),
    /// Widen every row by `ε` times its width on each side.
    Relative(f64),
    /// The region's bounding box widened by `ε` times its width on each
    /// side (see [`WorkingRegion::widened_box`]): closed mode's room for
    /// an invariant.
    Widened(f64),
}

impl std::fmt::Display for Bloat {
    /// `0.05` (absolute) or `5% relative`, for messages.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bloat::Absolute(e) => write!(f, "{e}"),
            Bloat::Relative(e) => write!(f, "{}% relative", 100.0 * e),
            Bloat::Widened(e) => write!(f, "a box widened by {e} of its widths"),
        }
    }
}

/// A working region in the state space.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkingRegion {
    /// State dimension.
    pub dim: usize,
    /// Octagon or box.
    pub kind: RegionKind,
    /// The rows.
    pub rows: Vec<Row>,
}

fn forms(dim: usize, kind: RegionKind) -> Vec<Vec<(usize, f64)>> {
    let mut out: Vec<Vec<(usize, f64)>> = (0..dim).map(|i| vec![(i, 1.0)]).collect();
    if kind == RegionKind::Octagon {
        for i in 0..dim {
            for j in i + 1..dim {
                out.push(vec![(i, 1.0), (j, 1.0)]);
                out.push(vec![(i, 1.0), (j, -1.0)]);
            }
        }
    }
    out
}

impl WorkingRegion {
    /// A declared box or octagon as a working region over `dim` states,
    /// each bound rounded outward to a double (so the region contains the
    /// declared set); `None` for other shapes and for one that leaves a
    /// state unbounded.
    pub fn from_shape(shape: &Shape, dim: usize) -> Option<WorkingRegion> {
        // A bound that is a double stays itself; others round outward.
        let exact = |q: &Rational| {
            let v = crate::symbolic::rational::to_f64(q);
            (rational_from_f64(v).as_ref() == Some(q)).then_some(v)
        };
        let down = |q: &Rational| exact(q).unwrap_or_else(|| Interval::from_rational(q).lo);
        let up = |q: &Rational| exact(q).unwrap_or_else(|| Interval::from_rational(q).hi);
        let (kind, rows): (RegionKind, Vec<Row>) = match shape {
            Shape::Box(bounds) => (
                RegionKind::Box,
                bounds
                    .iter()
                    .map(|(i, lo, hi)| Row {
                        terms: vec![(*i, 1.0)],
                        lo: down(lo),
                        hi: up(hi),
                    })
                    .collect(),
            ),
            Shape::Octagon(rows) => (
                RegionKind::Octagon,
                rows.iter()
                    .map(|r| Row {
                        terms: r.terms.iter().map(|&(i, s)| (i, f64::from(s))).collect(),
                        lo: down(&r.lo),
                        hi: up(&r.hi),
                    })
                    .collect(),
            ),
            _ => return None,
        };
        // Sampling needs every state bounded.
        let bounded = (0..dim).all(|i| {
            let on = |s: f64| {
                rows.iter()
                    .any(|r: &Row| r.terms == [(i, s)] && r.lo.is_finite() && r.hi.is_finite())
            };
            on(1.0) || on(-1.0)
        });
        bounded.then_some(WorkingRegion { dim, kind, rows })
    }

    /// The tightest region of `kind` containing every point (and hence
    /// their convex hull). Panics if `points` is empty.
    pub fn enclosing<'p>(
        dim: usize,
        kind: RegionKind,
        points: impl IntoIterator<Item = &'p [f64]>,
    ) -> WorkingRegion {
        let mut rows: Vec<Row> = forms(dim, kind)
            .into_iter()
            .map(|terms| Row {
                terms,
                lo: f64::INFINITY,
                hi: f64::NEG_INFINITY,
            })
            .collect();
        let mut any = false;
        for p in points {
            any = true;
            for r in &mut rows {
                let v = r.value(p);
                r.lo = r.lo.min(v);
                r.hi = r.hi.max(v);
            }
        }
        assert!(any, "a working region needs at least one point");
        WorkingRegion { dim, kind, rows }
    }

    /// The region widened to contain the box `bounds` (one `(lo, hi)` per
    /// state): each row's bounds reach the form's range over the box,
    /// rounded outward. A hull of sampled points of a ball misses part of
    /// the ball (in eight dimensions, most of it), and a box's vertices are
    /// simulated only up to a cap; this makes X0 ⊆ Xb hold by construction
    /// for any initial set inside `bounds`.
    pub fn covering_box(mut self, bounds: &[(f64, f64)]) -> WorkingRegion {
        for r in &mut self.rows {
            let (mut lo, mut hi) = (0.0f64, 0.0f64);
            for &(i, s) in &r.terms {
                let (a, b) = (s * bounds[i].0, s * bounds[i].1);
                lo += a.min(b);
                hi += a.max(b);
            }
            // Two terms at most: two ulps each way cover the sum's rounding.
            // A row that already covers the box (its vertices were
            // simulated) keeps its bounds.
            if lo < r.lo {
                r.lo = lo.next_down().next_down();
            }
            if hi > r.hi {
                r.hi = hi.next_up().next_up();
            }
        }
        self
    }

    /// The region bloated by `bloat`. Bounds are rounded outward so that the
    /// result contains the exact bloated region.
    pub fn bloated(&self, bloat: Bloat) -> WorkingRegion {
        let e = match bloat {
            Bloat::Widened(e) => return self.widened_box(e, None),
            Bloat::Absolute(e) | Bloat::Relative(e) => e,
        };
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let d = match bloat {
                    Bloat::Relative(_) => e * (r.hi - r.lo),
                    _ => e * r.norm(),
                };
                Row {
                    terms: r.terms.clone(),
                    lo: (r.lo - d).next_down(),
                    hi: (r.hi + d).next_up(),
                }
            })
            .collect();
        WorkingRegion {
            dim: self.dim,
            kind: self.kind,
            rows,
        }
    }

    /// The region's bounding box (its one-state rows; an octagon's are the
    /// points' own bounds) widened by `widths` times its width on each
    /// side, rounded outward: room for an invariant that a hull of
    /// trajectories is too tight to hold. Where the box lies inside
    /// `within` (the domain) on a side, that side stops at `within`'s
    /// bound (never inside the box itself): sets declared within the
    /// domain (an unsafe box, say) then mean what they say on the region.
    /// Where the box already crosses it, the trajectories do too, and the
    /// side widens in full.
    pub fn widened_box(&self, widths: f64, within: Option<&[(f64, f64)]>) -> WorkingRegion {
        let rows = self
            .rows
            .iter()
            .filter_map(|r| match r.terms[..] {
                [(i, 1.0)] => Some((i, r)),
                _ => None,
            })
            .map(|(i, r)| {
                let d = widths * (r.hi - r.lo);
                let (mut lo, mut hi) = ((r.lo - d).next_down(), (r.hi + d).next_up());
                if let Some(&(dlo, dhi)) = within.and_then(|w| w.get(i)) {
                    if dlo <= r.lo {
                        lo = lo.max(dlo).min(r.lo);
                    }
                    if r.hi <= dhi {
                        hi = hi.min(dhi).max(r.hi);
                    }
                }
                Row {
                    terms: r.terms.clone(),
                    lo,
                    hi,
                }
            })
            .collect();
        WorkingRegion {
            dim: self.dim,
            kind: RegionKind::Box,
            rows,
        }
    }

    /// The bounds of state `i` (its one-state row), if it has them.
    pub fn range_of(&self, i: usize) -> Option<(f64, f64)> {
        self.rows
            .iter()
            .find(|r| r.terms == [(i, 1.0)])
            .map(|r| (r.lo, r.hi))
    }

    /// The region with every row that involves state `i` dropped: `x_i` is
    /// then unconstrained. The remaining rows are the octagon (or box) of
    /// the points projected away from `x_i`, because each row's bound is a
    /// maximum over the points of a form that does not involve `x_i`.
    pub fn without_state(&self, i: usize) -> WorkingRegion {
        WorkingRegion {
            dim: self.dim,
            kind: self.kind,
            rows: self
                .rows
                .iter()
                .filter(|r| r.terms.iter().all(|(j, _)| *j != i))
                .cloned()
                .collect(),
        }
    }

    /// Whether `x` satisfies every row (with no tolerance).
    pub fn contains(&self, x: &[f64]) -> bool {
        self.rows.iter().all(|r| {
            let v = r.value(x);
            r.lo <= v && v <= r.hi
        })
    }

    /// The rows as constraints `normal · x <= bound` (two per row).
    pub fn constraints(&self) -> Vec<Constraint> {
        let mut out = Vec::with_capacity(2 * self.rows.len());
        for r in &self.rows {
            let mut n = vec![0.0; self.dim];
            for (i, s) in &r.terms {
                n[*i] = *s;
            }
            out.push(Constraint {
                normal: n.clone(),
                bound: r.hi,
            });
            out.push(Constraint {
                normal: n.iter().map(|v| -v).collect(),
                bound: -r.lo,
            });
        }
        out
    }

    /// The region as a spec shape with exact rational bounds (each `f64`
    /// bound is the rational it denotes), for the verifier and SMT-LIB.
    pub fn to_shape(&self) -> Shape {
        let q = |v: f64| -> Rational { rational_from_f64(v).expect("finite bounds") };
        Shape::Octagon(
            self.rows
                .iter()
                .map(|r| OctagonRow {
                    terms: r
                        .terms
                        .iter()
                        .map(|(i, s)| (*i, if *s > 0.0 { 1 } else { -1 }))
                        .collect(),
                    lo: q(r.lo),
                    hi: q(r.hi),
                })
                .collect(),
        )
    }

    /// The region's polygon in the plane of states `(i, j)`, from its rows
    /// over those two states (vertices counter-clockwise). For a region
    /// computed from points this is the octagon of the projected points.
    pub fn polygon(&self, i: usize, j: usize) -> Vec<(f64, f64)> {
        let mut halfplanes = Vec::new(); // a*u + b*v <= c
        for r in &self.rows {
            if r.terms.iter().all(|(k, _)| *k == i || *k == j) {
                let (mut a, mut b) = (0.0, 0.0);
                for (k, s) in &r.terms {
                    if *k == i { a += s } else { b += s }
                }
                halfplanes.push((a, b, r.hi));
                halfplanes.push((-a, -b, -r.lo));
            }
        }
        // Start from the bounds on the two states themselves (every region
        // has them), so that clipping works at the region's own scale.
        let bound = |k: usize| {
            self.rows
                .iter()
                .find(|r| r.terms.len() == 1 && r.terms[0].0 == k)
                .map(|r| (r.lo, r.hi))
                .unwrap_or((-1e9, 1e9))
        };
        let ((ulo, uhi), (vlo, vhi)) = (bound(i), bound(j));
        let mut poly = vec![(ulo, vlo), (uhi, vlo), (uhi, vhi), (ulo, vhi)];
        for (a, b, c) in halfplanes {
            poly = clip(&poly, a, b, c);
            if poly.is_empty() {
                break;
            }
        }
        // Drop vertices that coincide up to rounding.
        let scale = (uhi - ulo).abs().max((vhi - vlo).abs()).max(1e-300);
        let mut out: Vec<(f64, f64)> = Vec::with_capacity(poly.len());
        for p in poly {
            let near = |q: &(f64, f64)| (q.0 - p.0).abs().max((q.1 - p.1).abs()) <= 1e-12 * scale;
            if !out.last().is_some_and(near) {
                out.push(p);
            }
        }
        if out.len() > 1
            && (out[0].0 - out[out.len() - 1].0)
                .abs()
                .max((out[0].1 - out[out.len() - 1].1).abs())
                <= 1e-12 * scale
        {
            out.pop();
        }
        out
    }
}

/// Sutherland-Hodgman clipping of a convex polygon by `a*u + b*v <= c`.
fn clip(poly: &[(f64, f64)], a: f64, b: f64, c: f64) -> Vec<(f64, f64)> {
    let inside = |p: (f64, f64)| a * p.0 + b * p.1 <= c;
    let mut out = Vec::with_capacity(poly.len() + 1);
    for k in 0..poly.len() {
        let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
        let (pi, qi) = (inside(p), inside(q));
        if pi {
            out.push(p);
        }
        if pi != qi {
            let fp = a * p.0 + b * p.1 - c;
            let fq = a * q.0 + b * q.1 - c;
            let t = fp / (fp - fq);
            out.push((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn octagon_of_a_square_cuts_corners_only_when_points_do() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let r = WorkingRegion::enclosing(2, RegionKind::Octagon, pts.iter().map(|p| &p[..]));
        assert!(pts.iter().all(|p| r.contains(p)));
        assert!(!r.contains(&[1.0, 1.0]), "x + y <= 1 must cut the corner");
        let b = WorkingRegion::enclosing(2, RegionKind::Box, pts.iter().map(|p| &p[..]));
        assert!(b.contains(&[1.0, 1.0]));
        let poly = r.polygon(0, 1);
        assert_eq!(poly.len(), 3, "{poly:?}");
    }

    /// The widened box of an octagon: its one-state rows only, each side
    /// pushed out by the given widths, and stopped at a bound of `within`
    /// that the box lies inside, never inside the box itself.
    #[test]
    fn a_widened_box_stops_at_the_domain_only_outside_the_hull() {
        let pts = [[0.0, 0.0], [1.0, 2.0]];
        let r = WorkingRegion::enclosing(2, RegionKind::Octagon, pts.iter().map(|p| &p[..]));
        let w = r.widened_box(1.0, None);
        assert_eq!(w.kind, RegionKind::Box);
        assert_eq!(w.rows.len(), 2);
        assert!(w.contains(&[-0.99, -1.99]) && w.contains(&[1.99, 3.99]));
        assert!(!w.contains(&[2.01, 0.0]) && !w.contains(&[0.0, -2.01]));
        // x within [-0.5, 5]: the low side stops at -0.5, the high side at
        // 2 (its full widening, inside the bound); y's upper bound cuts
        // into the hull (the trajectories cross it), so that side widens
        // in full, to 4, and its lower side stops at -1.
        let within = [(-0.5, 5.0), (-1.0, 1.5)];
        let c = r.widened_box(1.0, Some(&within));
        assert_eq!(c.range_of(0).map(|(lo, _)| lo), Some(-0.5));
        assert!(
            c.range_of(0)
                .is_some_and(|(_, hi)| (2.0..2.01).contains(&hi))
        );
        assert_eq!(c.range_of(1).map(|(lo, _)| lo), Some(-1.0));
        assert!(c.range_of(1).is_some_and(|(_, hi)| hi >= 4.0));
        assert!(pts.iter().all(|p| c.contains(p)));
    }

    #[test]
    fn bloating_contains_the_ball() {
        let pts = [[0.0, 0.0], [1.0, 1.0]];
        let r = WorkingRegion::enclosing(2, RegionKind::Octagon, pts.iter().map(|p| &p[..]));
        let e = 0.1;
        let b = r.bloated(Bloat::Absolute(e));
        for k in 0..64 {
            let a = k as f64 * std::f64::consts::TAU / 64.0;
            for p in &pts {
                assert!(b.contains(&[p[0] + e * a.cos(), p[1] + e * a.sin()]));
            }
        }
        let rel = r.bloated(Bloat::Relative(0.5));
        assert!(rel.contains(&[1.4, 1.4]) && !rel.contains(&[1.6, 1.6]));
    }
}
