//! A global reference for the planner's proposals: the shortest route on a
//! grid in the plane of two states, from the start to the goal, through
//! cells that keep a clearance from every obstacle box (A* with 8
//! neighbours). It only ranks candidate inputs: safety is the
//! certificates' alone, so a route through a gap the car cannot take costs
//! progress, never soundness.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// An axis-aligned rectangle in the route's plane: `[(x0, y0), (x1, y1)]`.
pub type Rect = [(f64, f64); 2];

/// A route: a polyline from the start to the goal.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    /// Its vertices, start first.
    pub points: Vec<(f64, f64)>,
}

/// Largest grid side, in cells (a finer `cell` is coarsened to it).
const MAX_CELLS: usize = 400;

/// An A* queue entry, ordered by estimated total length (smallest first).
struct Open {
    f: f64,
    cell: usize,
}

impl PartialEq for Open {
    fn eq(&self, other: &Self) -> bool {
        self.f == other.f
    }
}
impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f)
    }
}

/// The squared distance from a point to a rectangle.
pub fn distance_sq(p: (f64, f64), r: &Rect) -> f64 {
    let dx = (r[0].0 - p.0).max(p.0 - r[1].0).max(0.0);
    let dy = (r[0].1 - p.1).max(p.1 - r[1].1).max(0.0);
    dx * dx + dy * dy
}

/// The shortest grid route from `start` to `goal` inside `bounds`, through
/// cells whose centres keep `clearance` from every obstacle; `None` when
/// the goal cannot be reached. The start's and the goal's own cells are
/// always allowed, so that a start near an obstacle still has a route.
pub fn plan_route(
    bounds: &Rect,
    obstacles: &[Rect],
    clearance: f64,
    cell: f64,
    start: (f64, f64),
    goal: (f64, f64),
) -> Option<Route> {
    let (w, h) = (bounds[1].0 - bounds[0].0, bounds[1].1 - bounds[0].1);
    if !(w > 0.0 && h > 0.0 && cell > 0.0) {
        return None;
    }
    let cell = cell.max(w.max(h) / MAX_CELLS as f64);
    let (nx, ny) = ((w / cell).ceil() as usize, (h / cell).ceil() as usize);
    let centre = |c: usize| {
        (
            bounds[0].0 + (c % nx) as f64 * cell + 0.5 * cell,
            bounds[0].1 + (c / nx) as f64 * cell + 0.5 * cell,
        )
    };
    let index = |p: (f64, f64)| -> Option<usize> {
        let i = ((p.0 - bounds[0].0) / cell).floor();
        let j = ((p.1 - bounds[0].1) / cell).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < nx && (j as usize) < ny)
            .then(|| j as usize * nx + i as usize)
    };
    let (s, g) = (index(start)?, index(goal)?);
    let c2 = clearance * clearance;
    let free: Vec<bool> = (0..nx * ny)
        .map(|c| c == s || c == g || obstacles.iter().all(|r| distance_sq(centre(c), r) >= c2))
        .collect();
    let dist = |a: (f64, f64), b: (f64, f64)| ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
    let mut best = vec![f64::INFINITY; nx * ny];
    let mut from = vec![usize::MAX; nx * ny];
    let mut open = BinaryHeap::new();
    best[s] = 0.0;
    open.push(Open {
        f: dist(centre(s), goal),
        cell: s,
    });
    while let Some(Open { cell: c, .. }) = open.pop() {
        if c == g {
            let mut points = vec![goal];
            let mut k = from[g];
            while k != usize::MAX && k != s {
                points.push(centre(k));
                k = from[k];
            }
            points.push(start);
            points.reverse();
            return Some(Route { points });
        }
        let (ci, cj) = ((c % nx) as i64, (c / nx) as i64);
        for (di, dj) in [
            (-1, -1),
            (-1, 0),
            (-1, 1),
            (0, -1),
            (0, 1),
            (1, -1),
            (1, 0),
            (1, 1),
        ] {
            let (i, j) = (ci + di, cj + dj);
            if i < 0 || j < 0 || i >= nx as i64 || j >= ny as i64 {
                continue;
            }
            let n = j as usize * nx + i as usize;
            // No corner cutting past a blocked cell.
            let side_a = cj as usize * nx + i as usize;
            let side_b = j as usize * nx + ci as usize;
            if !free[n] || (di != 0 && dj != 0 && (!free[side_a] || !free[side_b])) {
                continue;
            }
            let g_new = best[c] + dist(centre(c), centre(n));
            if g_new < best[n] {
                best[n] = g_new;
                from[n] = c;
                open.push(Open {
                    f: g_new + dist(centre(n), goal),
                    cell: n,
                });
            }
        }
    }
    None
}

impl Route {
    /// The length of the route still to go from the route point nearest to
    /// `p`, plus the distance from `p` to that point: lower is nearer the
    /// goal along the route.
    pub fn to_go(&self, p: (f64, f64)) -> f64 {
        let pts = &self.points;
        if pts.len() < 2 {
            return pts
                .first()
                .map_or(0.0, |q| ((q.0 - p.0).powi(2) + (q.1 - p.1).powi(2)).sqrt());
        }
        let (d2, k, t) = self.nearest(p);
        let seg = |k: usize| {
            let (a, b) = (pts[k], pts[k + 1]);
            ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt()
        };
        let rest: f64 = (k + 1..pts.len() - 1).map(seg).sum();
        d2.sqrt() + (1.0 - t) * seg(k) + rest
    }

    /// The nearest point of the polyline to `p`: its squared distance, its
    /// segment and the fraction along it.
    fn nearest(&self, p: (f64, f64)) -> (f64, usize, f64) {
        let pts = &self.points;
        let mut nearest = (f64::INFINITY, 0usize, 0.0f64);
        for k in 0..pts.len() - 1 {
            let (a, b) = (pts[k], pts[k + 1]);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len2 = dx * dx + dy * dy;
            let t = if len2 > 0.0 {
                (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = (a.0 + t * dx, a.1 + t * dy);
            let d = (q.0 - p.0).powi(2) + (q.1 - p.1).powi(2);
            if d < nearest.0 {
                nearest = (d, k, t);
            }
        }
        nearest
    }

    /// The point `ahead` along the route beyond the route point nearest to
    /// `p` (the goal when the route ends sooner).
    pub fn waypoint(&self, p: (f64, f64), ahead: f64) -> (f64, f64) {
        let pts = &self.points;
        if pts.len() < 2 {
            return pts.first().copied().unwrap_or(p);
        }
        let nearest = self.nearest(p);
        let (_, mut k, t) = nearest;
        let seg = |k: usize| {
            let (a, b) = (pts[k], pts[k + 1]);
            ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt()
        };
        let mut left = ahead + t * seg(k);
        while k < pts.len() - 1 {
            let l = seg(k);
            if left <= l && l > 0.0 {
                let (a, b) = (pts[k], pts[k + 1]);
                let f = left / l;
                return (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1));
            }
            left -= l;
            k += 1;
        }
        *pts.last().expect("two points")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_route_goes_around_a_wall_and_keeps_its_clearance() {
        let bounds = [(0.0, 0.0), (10.0, 10.0)];
        // A wall across the middle with a gap at the top.
        let wall = [(4.5, 0.0), (5.5, 8.0)];
        let r = plan_route(&bounds, &[wall], 0.5, 0.25, (1.0, 1.0), (9.0, 1.0)).unwrap();
        assert_eq!(r.points.first(), Some(&(1.0, 1.0)));
        assert_eq!(r.points.last(), Some(&(9.0, 1.0)));
        let inner = &r.points[1..r.points.len() - 1];
        assert!(inner.iter().all(|p| distance_sq(*p, &wall) >= 0.25));
        assert!(inner.iter().any(|p| p.1 > 8.0), "it must pass the gap");
        // The waypoint moves along the route, towards the goal.
        let w = r.waypoint((1.0, 1.0), 2.0);
        assert!(((w.0 - 1.0).powi(2) + (w.1 - 1.0).powi(2)).sqrt() <= 2.0 + 1e-9);
        assert_eq!(r.waypoint((9.0, 1.0), 2.0), (9.0, 1.0));
        // Distance to go falls along the route and is 0 at the goal.
        assert!(r.to_go((9.0, 1.0)) < 1e-9);
        assert!(r.to_go(w) < r.to_go((1.0, 1.0)));
    }

    #[test]
    fn a_goal_behind_a_closed_wall_has_no_route() {
        let bounds = [(0.0, 0.0), (10.0, 10.0)];
        let wall = [(4.5, -1.0), (5.5, 11.0)];
        assert!(plan_route(&bounds, &[wall], 0.1, 0.25, (1.0, 1.0), (9.0, 1.0)).is_none());
    }
}
