//! Plots of simulations and working regions (SVG or PNG, by file extension),
//! in the style of the paper's figure 3: traces, the initial box, the
//! octagon and the bloated octagon, projected on two chosen states.

use crate::sim::integrate::Trajectory;
use crate::sim::region::WorkingRegion;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Fonts tried for labels, in order (Debian's fonts-dejavu-core first).
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers a system font for labels once; false when none is found, in
/// which case plots are drawn without text.
fn fonts_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        for p in FONT_PATHS {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// What to draw.
pub struct SimulationPlot<'a> {
    /// Title above the plot.
    pub title: String,
    /// Names of the two plotted states.
    pub axis_names: (String, String),
    /// Indices of the two plotted states.
    pub axes: (usize, usize),
    /// Trajectories (drawn in red).
    pub traces: &'a [Trajectory],
    /// The initial box, one interval per state.
    pub initial: &'a [(f64, f64)],
    /// The working region (octagon of the trajectories).
    pub region: &'a WorkingRegion,
    /// The bloated region, if any.
    pub bloated: Option<&'a WorkingRegion>,
    /// A barrier whose zero level set is drawn, if any; with a bloated
    /// region, `{B <= 0} ∩ Xb` (the certified reach set's bound) is shaded.
    pub level_set: Option<LevelSet<'a>>,
    /// The unsafe set, shaded where it meets the plot plane (other states
    /// fixed as for the level set, or at the centre of X0).
    pub unsafe_set: Option<&'a crate::model::formula::Formula>,
    /// The initial set, when it is not a box: shaded where it meets the
    /// plot plane, in place of the rectangle of `initial` (its bounding box).
    pub initial_set: Option<&'a crate::model::formula::Formula>,
    /// The working region when it is not a polygon (a declared ball, say):
    /// shaded where it meets the plot plane in place of `bloated`'s
    /// polygon (`region` and `bloated` are then only its bounding box, and
    /// are not drawn), and cutting the shaded reach set.
    pub region_set: Option<&'a crate::model::formula::Formula>,
    /// State names, in order (for `unsafe_set`, `initial_set` and
    /// `region_set`).
    pub states: &'a [String],
    /// Boxes of a validated enclosure (every state of every trajectory
    /// from X0 over a settling time, or over the times a region was built
    /// from), one interval per state; empty when there is none.
    pub tube: &'a [Vec<(f64, f64)>],
    /// The legend's words for `tube`.
    pub tube_label: &'a str,
}

/// The zero level set of an expression, drawn in the plot plane with the
/// other states fixed.
pub struct LevelSet<'a> {
    /// The expression (a certificate `B`).
    pub expr: &'a crate::symbolic::Expr,
    /// State names, in order.
    pub states: &'a [String],
    /// Values of the states not plotted (one per state; plotted ones ignored).
    pub fixed: Vec<f64>,
}

impl LevelSet<'_> {
    /// The expression at the point of the plot plane with state `i` at
    /// `u`, state `j` at `v` and the others at `fixed`.
    fn value_at(&self, i: usize, j: usize, u: f64, v: f64) -> f64 {
        let mut x = self.fixed.clone();
        x[i] = u;
        x[j] = v;
        self.expr.eval_f64(
            &|n| {
                self.states
                    .iter()
                    .position(|s| s == n)
                    .map(|k| x[k])
                    .unwrap_or(f64::NAN)
            },
            &[],
        )
    }
}

/// Segments of `{f = 0}` on a grid over `[x0, x1] × [y0, y1]` (marching squares).
fn zero_contour(
    f: &dyn Fn(f64, f64) -> f64,
    x: (f64, f64),
    y: (f64, f64),
    n: usize,
) -> Vec<[(f64, f64); 2]> {
    let (dx, dy) = ((x.1 - x.0) / n as f64, (y.1 - y.0) / n as f64);
    let v: Vec<Vec<f64>> = (0..=n)
        .map(|i| {
            (0..=n)
                .map(|j| f(x.0 + i as f64 * dx, y.0 + j as f64 * dy))
                .collect()
        })
        .collect();
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let mut pts = Vec::new();
            for k in 0..4 {
                let (a, b) = (corners[k], corners[(k + 1) % 4]);
                let (fa, fb) = (v[a.0][a.1], v[b.0][b.1]);
                if (fa < 0.0) != (fb < 0.0) && fa.is_finite() && fb.is_finite() {
                    let t = fa / (fa - fb);
                    let px = x.0 + (a.0 as f64 + t * (b.0 as f64 - a.0 as f64)) * dx;
                    let py = y.0 + (a.1 as f64 + t * (b.1 as f64 - a.1 as f64)) * dy;
                    pts.push((px, py));
                }
            }
            if pts.len() >= 2 {
                out.push([pts[0], pts[1]]);
            }
            if pts.len() == 4 {
                out.push([pts[2], pts[3]]);
            }
        }
    }
    out
}

/// Why a plot was not written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The file name asks for a format we do not draw (a user error).
    #[error("cannot plot to {}: use a .svg or .png file name", .0.display())]
    Format(std::path::PathBuf),
    /// The file cannot be written.
    #[error("cannot write {}: {}", .0.display(), .1)]
    Write(std::path::PathBuf, std::io::Error),
    /// Drawing or writing the file failed.
    #[error("{0}")]
    Draw(String),
}

/// The picture formats we draw.
enum Format {
    Svg,
    Png,
}

/// The format a file name asks for, from its extension, once the file is
/// known to be writable (the drawing backends report a failure to open it
/// as a debug dump).
fn format_of(path: &Path) -> Result<Format, PlotError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let format = match ext.as_deref() {
        Some("svg") => Format::Svg,
        Some("png") => Format::Png,
        _ => return Err(PlotError::Format(path.to_path_buf())),
    };
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| PlotError::Write(path.to_path_buf(), e))?;
    Ok(format)
}

/// Writes the plot to `path` (`.svg` or `.png`).
pub fn write(path: &Path, plot: &SimulationPlot<'_>) -> Result<(), PlotError> {
    if plot.initial.len() == 1 {
        let lifted = AgainstTime::of(plot);
        return write(path, &lifted.plot(plot));
    }
    let size = (900, 700);
    match format_of(path)? {
        Format::Svg => draw(SVGBackend::new(path, size).into_drawing_area(), plot),
        Format::Png => draw(BitMapBackend::new(path, size).into_drawing_area(), plot),
    }
    .map_err(PlotError::Draw)
}

/// The name of the time axis in a plot of one state against time: not an
/// identifier, so no state has it.
const TIME_AXIS: &str = "t (time)";

/// A system with one state drawn against time: the plane `(t, x)`, in
/// which the traces are curves, X0 the segment at `t = 0`, and each set
/// of the state (the working region, the unsafe set, `{B <= 0}`) a band
/// over the traces' time span.
struct AgainstTime {
    traces: Vec<Trajectory>,
    initial: Vec<(f64, f64)>,
    region: WorkingRegion,
    bloated: Option<WorkingRegion>,
    states: Vec<String>,
    fixed: Vec<f64>,
}

impl AgainstTime {
    fn of(plot: &SimulationPlot<'_>) -> AgainstTime {
        let end = plot
            .traces
            .iter()
            .filter_map(|t| t.times.last().copied())
            .fold(0.0f64, f64::max);
        let end = if end > 0.0 { end } else { 1.0 };
        let traces = plot
            .traces
            .iter()
            .map(|t| Trajectory {
                times: t.times.clone(),
                states: t
                    .times
                    .iter()
                    .zip(&t.states)
                    .flat_map(|(&s, &x)| [s, x])
                    .collect(),
                dim: 2,
            })
            .collect();
        // The region's rows over the state, moved to coordinate 1, and the
        // time span on coordinate 0.
        let lift = |r: &WorkingRegion| WorkingRegion {
            dim: 2,
            kind: r.kind,
            rows: std::iter::once(crate::sim::region::Row {
                terms: vec![(0, 1.0)],
                lo: 0.0,
                hi: end,
            })
            .chain(r.rows.iter().map(|row| crate::sim::region::Row {
                terms: row.terms.iter().map(|&(k, s)| (k + 1, s)).collect(),
                ..row.clone()
            }))
            .collect(),
        };
        let mut states = vec![TIME_AXIS.to_string()];
        states.extend(plot.states.iter().cloned());
        let fixed = match &plot.level_set {
            Some(ls) => [0.0].into_iter().chain(ls.fixed.iter().copied()).collect(),
            None => vec![0.0, 0.5 * (plot.initial[0].0 + plot.initial[0].1)],
        };
        AgainstTime {
            traces,
            // X0 at t = 0, a hundredth of the span wide so that it shows.
            initial: vec![(0.0, 0.01 * end), plot.initial[0]],
            region: lift(plot.region),
            bloated: plot.bloated.map(lift),
            states,
            fixed,
        }
    }

    /// `plot` drawn in the plane `(t, x)`.
    fn plot<'a>(&'a self, plot: &SimulationPlot<'a>) -> SimulationPlot<'a> {
        SimulationPlot {
            title: format!("{} (against time)", plot.title),
            axis_names: ("t".to_string(), plot.states[0].clone()),
            axes: (0, 1),
            traces: &self.traces,
            initial: &self.initial,
            region: &self.region,
            bloated: self.bloated.as_ref(),
            level_set: plot.level_set.as_ref().map(|ls| LevelSet {
                expr: ls.expr,
                states: &self.states,
                fixed: self.fixed.clone(),
            }),
            unsafe_set: plot.unsafe_set,
            initial_set: plot.initial_set,
            region_set: plot.region_set,
            states: &self.states,
            tube: &[],
            tube_label: "",
        }
    }
}

/// A tick label: a few significant digits, and `0` rather than `-0.0`.
fn tick(v: &f64) -> String {
    let v = if v.abs() < 1e-12 { 0.0 } else { *v };
    let text = format!("{v:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".into()
    } else {
        text.to_string()
    }
}

/// Cells per side of the grids shaded for sets.
const SHADE_GRID: usize = 150;

/// The cells of an `n × n` grid over `xr × yr` where `inside` holds at the
/// cell's centre, merged along each grid row into rectangles.
fn shade(
    inside: &dyn Fn(f64, f64) -> bool,
    xr: (f64, f64),
    yr: (f64, f64),
    n: usize,
) -> Vec<[(f64, f64); 2]> {
    let (dx, dy) = ((xr.1 - xr.0) / n as f64, (yr.1 - yr.0) / n as f64);
    let mut out = Vec::new();
    for row in 0..n {
        let (y0, y1) = (yr.0 + row as f64 * dy, yr.0 + (row + 1) as f64 * dy);
        let mut run: Option<usize> = None;
        for col in 0..=n {
            let on = col < n && inside(xr.0 + (col as f64 + 0.5) * dx, 0.5 * (y0 + y1));
            match (on, run) {
                (true, None) => run = Some(col),
                (false, Some(start)) => {
                    out.push([(xr.0 + start as f64 * dx, y0), (xr.0 + col as f64 * dx, y1)]);
                    run = None;
                }
                _ => {}
            }
        }
    }
    out
}

fn polygon_bounds(poly: &[(f64, f64)], acc: &mut (f64, f64, f64, f64)) {
    for &(u, v) in poly {
        acc.0 = acc.0.min(u);
        acc.1 = acc.1.max(u);
        acc.2 = acc.2.min(v);
        acc.3 = acc.3.max(v);
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    plot: &SimulationPlot<'_>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    // Long by design: draws the picture's layers in painting order (sets, traces,
    // regions, level set, legend) on the one chart context plotters lends for the whole
    // drawing.
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| format!("plot failed: {x}");
    let (i, j) = plot.axes;
    let region = plot.region.polygon(i, j);
    let bloated = plot.bloated.map(|b| b.polygon(i, j));
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    polygon_bounds(&region, &mut b);
    if let Some(p) = &bloated {
        polygon_bounds(p, &mut b);
    }
    let x0 = [
        (plot.initial[i].0, plot.initial[j].0),
        (plot.initial[i].1, plot.initial[j].1),
    ];
    polygon_bounds(&x0, &mut b);
    for t in plot.tube {
        polygon_bounds(&[(t[i].0, t[j].0), (t[i].1, t[j].1)], &mut b);
    }
    let pad = |lo: f64, hi: f64| {
        let w = (hi - lo).max(1e-9);
        (lo - 0.06 * w, hi + 0.06 * w)
    };
    let (xr, yr) = (pad(b.0, b.1), pad(b.2, b.3));
    // Room on the right for the legend, so that it covers no data.
    let xr = (xr.0, xr.1 + 0.5 * (xr.1 - xr.0));
    root.fill(&WHITE).map_err(e)?;
    let text = fonts_available();
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder
            .caption(&plot.title, ("sans-serif", 22))
            .x_label_area_size(40)
            .y_label_area_size(55);
    }
    let mut chart = builder
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(e)?;
    if text {
        chart
            .configure_mesh()
            .x_desc(&plot.axis_names.0)
            .y_desc(&plot.axis_names.1)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(e)?;
    }
    let grey = RGBColor(150, 150, 150);
    // The plane's points: the plotted states vary, the others stay fixed.
    let fixed: Vec<f64> = match &plot.level_set {
        Some(ls) => ls.fixed.clone(),
        None => plot.initial.iter().map(|(l, h)| 0.5 * (l + h)).collect(),
    };
    let point = |u: f64, v: f64| {
        let mut x = fixed.clone();
        x[i] = u;
        x[j] = v;
        x
    };
    if let Some(set) = plot.region_set {
        let inside = |u: f64, v: f64| set.holds_at(&point(u, v), plot.states);
        let color = RGBColor(215, 218, 213).mix(0.6);
        let cells = shade(&inside, xr, yr, SHADE_GRID);
        let s = chart
            .draw_series(cells.into_iter().map(|r| Rectangle::new(r, color.filled())))
            .map_err(e)?;
        if text {
            s.label("working region Xb")
                .legend(swatch(RGBColor(215, 218, 213).filled()));
        }
    }
    if let Some(p) = bloated.as_ref().filter(|_| plot.region_set.is_none()) {
        let s = chart
            .draw_series(std::iter::once(Polygon::new(
                p.clone(),
                RGBColor(215, 218, 213).mix(0.6).filled(),
            )))
            .map_err(e)?;
        if text {
            s.label("working region Xb")
                .legend(swatch(RGBColor(215, 218, 213).filled()));
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                ring(p),
                grey.stroke_width(1),
            )))
            .map_err(e)?;
    }
    if plot.region_set.is_none() {
        chart
            .draw_series(std::iter::once(Polygon::new(
                region.clone(),
                grey.mix(0.45).filled(),
            )))
            .map_err(e)?;
        let s = chart
            .draw_series(std::iter::once(PathElement::new(
                ring(&region),
                BLACK.stroke_width(1),
            )))
            .map_err(e)?;
        if text {
            s.label("octagon of the traces")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        }
    }
    if let Some(unsafe_set) = plot.unsafe_set {
        let inside = |u: f64, v: f64| unsafe_set.holds_at(&point(u, v), plot.states);
        let color = RGBColor(214, 39, 40).mix(0.3);
        let cells = shade(&inside, xr, yr, SHADE_GRID);
        let s = chart
            .draw_series(cells.into_iter().map(|r| Rectangle::new(r, color.filled())))
            .map_err(e)?;
        if text {
            s.label("unsafe set Xu").legend(swatch(color.filled()));
        }
    }
    if let (Some(ls), Some(xb)) = (&plot.level_set, plot.bloated) {
        let in_xb = |x: &[f64]| match plot.region_set {
            Some(set) => set.holds_at(x, plot.states),
            None => xb.contains(x),
        };
        let reach = |u: f64, v: f64| in_xb(&point(u, v)) && ls.value_at(i, j, u, v) <= 0.0;
        let color = RGBColor(31, 119, 180).mix(0.3);
        let cells = shade(&reach, xr, yr, SHADE_GRID);
        let s = chart
            .draw_series(cells.into_iter().map(|r| Rectangle::new(r, color.filled())))
            .map_err(e)?;
        if text {
            s.label("certified reach set bound {B <= 0} ∩ Xb")
                .legend(swatch(color.filled()));
        }
    }
    let tube_color = RGBColor(150, 150, 150).mix(0.35);
    let s = chart
        .draw_series(
            plot.tube
                .iter()
                .map(|b| Rectangle::new([(b[i].0, b[j].0), (b[i].1, b[j].1)], tube_color.filled())),
        )
        .map_err(e)?;
    if text && !plot.tube.is_empty() {
        s.label(plot.tube_label)
            .legend(swatch(RGBColor(150, 150, 150).filled()));
    }
    let green = RGBColor(126, 211, 33).mix(0.55);
    let s = match plot.initial_set {
        Some(set) => {
            let inside = |u: f64, v: f64| set.holds_at(&point(u, v), plot.states);
            let cells = shade(&inside, xr, yr, SHADE_GRID);
            chart
                .draw_series(cells.into_iter().map(|r| Rectangle::new(r, green.filled())))
                .map_err(e)?
        }
        None => chart
            .draw_series(std::iter::once(Rectangle::new(x0, green.filled())))
            .map_err(e)?,
    };
    if text {
        s.label("initial set X0")
            .legend(swatch(RGBColor(126, 211, 33).filled()));
    }
    for (k, t) in plot.traces.iter().enumerate() {
        let pts: Vec<(f64, f64)> = (0..t.len())
            .map(|n| (t.state(n)[i], t.state(n)[j]))
            .collect();
        let s = chart
            .draw_series(LineSeries::new(pts, RED.mix(0.8).stroke_width(1)))
            .map_err(e)?;
        if text && k == 0 {
            s.label("simulated trajectories")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
    }
    if let Some(ls) = &plot.level_set {
        let f = |u: f64, v: f64| ls.value_at(i, j, u, v);
        let segments = zero_contour(&f, xr, yr, 160);
        let mut first = true;
        for seg in segments {
            let s = chart
                .draw_series(std::iter::once(PathElement::new(
                    seg.to_vec(),
                    BLACK.stroke_width(2),
                )))
                .map_err(e)?;
            if text && first {
                s.label("zero level set of B").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                });
                first = false;
            }
        }
    }
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Writes a loss curve (`.svg` or `.png`): one line per named series of
/// `(epoch, loss)` points, on a logarithmic loss axis.
pub fn write_curve(
    path: &Path,
    title: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), PlotError> {
    let size = (800, 500);
    match format_of(path)? {
        Format::Svg => draw_curve(
            SVGBackend::new(path, size).into_drawing_area(),
            title,
            series,
        ),
        Format::Png => draw_curve(
            BitMapBackend::new(path, size).into_drawing_area(),
            title,
            series,
        ),
    }
    .map_err(PlotError::Draw)
}

/// A legend entry's colour swatch: a 20 × 10 box at the entry's point.
fn swatch(style: ShapeStyle) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], style)
}

/// A polygon's outline: its vertices with the first repeated at the end.
fn ring(p: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut closed = p.to_vec();
    closed.extend(p.first().copied());
    closed
}

/// Tick values for a log axis over `[lo, hi]`: 1, 2 and 5 times the powers
/// of ten inside it, or every integer multiple when those are fewer than
/// three (plotters' own log key points leave a range within a decade or two
/// without any).
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let pick = |mantissas: &[f64]| -> Vec<f64> {
        let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        (a..=b)
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|v| (lo..=hi).contains(v))
            .collect()
    };
    let ticks = pick(&[1.0, 2.0, 5.0]);
    if ticks.len() >= 3 {
        ticks
    } else {
        pick(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    }
}

fn draw_curve<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| format!("plot failed: {x}");
    let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .filter(|v| *v > 0.0 && v.is_finite())
        .collect();
    let x_max = xs.fold(1.0, f64::max);
    let (y_min, y_max) = (
        ys.iter().copied().fold(f64::INFINITY, f64::min).min(1.0),
        ys.iter().copied().fold(0.0, f64::max).max(1e-3),
    );
    root.fill(&WHITE).map_err(e)?;
    let text = fonts_available();
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder
            .caption(title, ("sans-serif", 20))
            .x_label_area_size(40)
            .y_label_area_size(60);
    }
    let (lo, hi) = (y_min * 0.8, y_max * 1.2);
    let mut chart = builder
        .build_cartesian_2d(
            0.0..x_max,
            (lo..hi).log_scale().with_key_points(log_ticks(lo, hi)),
        )
        .map_err(e)?;
    if text {
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("loss (standardised; training adds the hinge terms)")
            // Three significant digits: log-scale ticks such as 0.7 are
            // not exact in binary and would print 0.7000000000000001.
            .y_label_formatter(&|v| {
                let digits = 2 - v.abs().log10().floor() as i32;
                let scale = 10f64.powi(digits);
                format!("{}", (v * scale).round() / scale)
            })
            .x_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(e)?;
    }
    let colors = [RED, BLUE, GREEN, BLACK];
    for (k, (name, pts)) in series.iter().enumerate() {
        let c = colors[k % colors.len()];
        let s = chart
            .draw_series(LineSeries::new(
                pts.iter().copied().filter(|p| p.1 > 0.0),
                c.stroke_width(2),
            ))
            .map_err(e)?;
        if text {
            s.label(*name).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
            });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// One certified step of a plan, for [`write_plan`].
pub struct PlanStepPlot<'a> {
    /// The certificate `B` (over the states, and `t` in the sound-horizon
    /// mode).
    pub barrier: &'a crate::symbolic::Expr,
    /// Its working region.
    pub region: &'a WorkingRegion,
    /// Values of every variable of `B` (states, then `t` if any); the two
    /// plotted ones are ignored.
    pub fixed: Vec<f64>,
    /// Variable names of `B`, in the order of `fixed`.
    pub variables: &'a [String],
    /// Times at which to draw `{B = 0}` (for time-augmented certificates:
    /// index of `t` in `fixed` and the values); `None` for one contour.
    pub times: Option<(usize, Vec<f64>)>,
    /// The validated enclosure's tube boxes (per state), when they proved
    /// the step's horizon.
    pub tube: Option<&'a [Vec<crate::exec::interval::Interval>]>,
}

/// What a plan plot shows (the paper's figure 4).
pub struct PlanPlot<'a> {
    /// Title above the plot.
    pub title: String,
    /// Names of the two plotted states.
    pub axis_names: (String, String),
    /// Indices of the two plotted states.
    pub axes: (usize, usize),
    /// Obstacles, as rectangles in the plot plane.
    pub obstacles: Vec<[(f64, f64); 2]>,
    /// The target, as a rectangle.
    pub target: Option<[(f64, f64); 2]>,
    /// Applied centre trajectories (green).
    pub applied: Vec<&'a Trajectory>,
    /// Candidate trajectories that could not be certified (red).
    pub rejected: Vec<&'a Trajectory>,
    /// Each certified step: region outline and zero level set of B.
    pub steps: Vec<PlanStepPlot<'a>>,
    /// The global reference route, in the plot plane, if any.
    pub route: Option<Vec<(f64, f64)>>,
    /// Whether to draw the legend (a grid of plans draws it in its first
    /// panel only, where it hides the least).
    pub legend: bool,
}

/// Grid cells per side of a plan step's shaded reach set.
const PLAN_SHADE_GRID: usize = 64;

/// Most sampled values of the states a plan plot does not show.
const PROJECTION_SAMPLES: usize = 16;

/// Points of a step's variables with the two plotted ones left to fill in:
/// the states not plotted on a grid over the region's bounds on them (at
/// most [`PROJECTION_SAMPLES`] points), times the certificate's plotted
/// times, if any; a state without bounds keeps its `fixed` value.
fn projection_samples(step: &PlanStepPlot<'_>, plotted: (usize, usize)) -> Vec<Vec<f64>> {
    let free: Vec<(usize, f64, f64)> = (0..step.region.dim)
        .filter(|&k| k != plotted.0 && k != plotted.1)
        .filter_map(|k| {
            step.region
                .rows
                .iter()
                .find(|r| r.terms.len() == 1 && r.terms[0].0 == k)
                .map(|r| (k, r.lo, r.hi))
        })
        .collect();
    let per = if free.is_empty() {
        1
    } else {
        ((PROJECTION_SAMPLES as f64)
            .powf(1.0 / free.len() as f64)
            .floor() as usize)
            .max(2)
    };
    let mut points = vec![step.fixed.clone()];
    for &(k, lo, hi) in &free {
        points = points
            .iter()
            .flat_map(|p| {
                (0..per).map(move |n| {
                    let mut q = p.clone();
                    q[k] = lo + (hi - lo) * n as f64 / (per - 1) as f64;
                    q
                })
            })
            .collect();
    }
    if let Some((ti, ts)) = &step.times {
        points = points
            .iter()
            .flat_map(|p| {
                ts.iter().map(move |&t| {
                    let mut q = p.clone();
                    q[*ti] = t;
                    q
                })
            })
            .collect();
    }
    points
}

/// Writes a plan plot (`.svg` or `.png`).
pub fn write_plan(path: &Path, plot: &PlanPlot<'_>) -> Result<(), PlotError> {
    let size = (900, 900);
    match format_of(path)? {
        Format::Svg => draw_one_plan(SVGBackend::new(path, size).into_drawing_area(), plot),
        Format::Png => draw_one_plan(BitMapBackend::new(path, size).into_drawing_area(), plot),
    }
    .map_err(PlotError::Draw)
}

/// Side of one panel of [`write_plan_grid`], in pixels.
const GRID_PANEL: u32 = 480;

/// Writes plan plots side by side (`.svg` or `.png`), as nearly square a
/// grid as their number allows: a suite's layouts at a glance.
pub fn write_plan_grid(path: &Path, plots: &[PlanPlot<'_>]) -> Result<(), PlotError> {
    let n = plots.len().max(1);
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let size = (cols as u32 * GRID_PANEL, rows as u32 * GRID_PANEL);
    match format_of(path)? {
        Format::Svg => draw_plan_grid(
            SVGBackend::new(path, size).into_drawing_area(),
            plots,
            (rows, cols),
        ),
        Format::Png => draw_plan_grid(
            BitMapBackend::new(path, size).into_drawing_area(),
            plots,
            (rows, cols),
        ),
    }
    .map_err(PlotError::Draw)
}

fn draw_plan_grid<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    plots: &[PlanPlot<'_>],
    grid: (usize, usize),
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| format!("plot failed: {x}");
    root.fill(&WHITE).map_err(e)?;
    for (area, plot) in root.split_evenly(grid).into_iter().zip(plots) {
        draw_plan(&area, plot)?;
    }
    root.present().map_err(e)
}

fn draw_one_plan<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    plot: &PlanPlot<'_>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    draw_plan(&root, plot)?;
    root.present().map_err(|x| format!("plot failed: {x}"))
}

/// Draws `plot` on `root` (the caller presents it).
fn draw_plan<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &PlanPlot<'_>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    // Long by design: draws the picture's layers in painting order (obstacles, reach
    // sets, paths, legend) on the one chart context plotters lends for the whole drawing.
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| format!("plot failed: {x}");
    let (i, j) = plot.axes;
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for r in plot.obstacles.iter().chain(plot.target.iter()) {
        polygon_bounds(r, &mut b);
    }
    for t in plot.applied.iter().chain(plot.rejected.iter()) {
        let pts: Vec<(f64, f64)> = (0..t.len())
            .map(|n| (t.state(n)[i], t.state(n)[j]))
            .collect();
        polygon_bounds(&pts, &mut b);
    }
    if let Some(route) = &plot.route {
        polygon_bounds(route, &mut b);
    }
    let polygons: Vec<Vec<(f64, f64)>> =
        plot.steps.iter().map(|s| s.region.polygon(i, j)).collect();
    for p in &polygons {
        polygon_bounds(p, &mut b);
    }
    if !b.0.is_finite() {
        b = (-1.0, 1.0, -1.0, 1.0);
    }
    // Equal scales on both axes.
    let (w, h) = (b.1 - b.0, b.3 - b.2);
    let side = w.max(h).max(1e-9) * 1.08;
    let (cx, cy) = (0.5 * (b.0 + b.1), 0.5 * (b.2 + b.3));
    let xr = (cx - 0.5 * side, cx + 0.5 * side);
    let yr = (cy - 0.5 * side, cy + 0.5 * side);
    root.fill(&WHITE).map_err(e)?;
    let text = fonts_available();
    let mut builder = ChartBuilder::on(root);
    builder.margin(20);
    if text {
        builder
            .caption(&plot.title, ("sans-serif", 22))
            .x_label_area_size(40)
            .y_label_area_size(55);
    }
    let mut chart = builder
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(e)?;
    if text {
        chart
            .configure_mesh()
            .x_desc(&plot.axis_names.0)
            .y_desc(&plot.axis_names.1)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(e)?;
    }
    for (k, r) in plot.obstacles.iter().enumerate() {
        let s = chart
            .draw_series(std::iter::once(Rectangle::new(*r, RED.mix(0.45).filled())))
            .map_err(e)?;
        if text && k == 0 {
            s.label("obstacles").legend(swatch(RED.mix(0.45).filled()));
        }
    }
    if let Some(r) = plot.target {
        let s = chart
            .draw_series(std::iter::once(Rectangle::new(
                r,
                RGBColor(126, 211, 33).mix(0.5).filled(),
            )))
            .map_err(e)?;
        if text {
            s.label("target")
                .legend(swatch(RGBColor(126, 211, 33).filled()));
        }
    }
    let grey = RGBColor(150, 150, 150);
    let reach_blue = RGBColor(90, 140, 200);
    let mut reach_labelled = false;
    for (k, (p, step)) in polygons.iter().zip(&plot.steps).enumerate() {
        let s = chart
            .draw_series(std::iter::once(PathElement::new(
                ring(p),
                grey.stroke_width(1),
            )))
            .map_err(e)?;
        if text && k == 0 {
            s.label("working regions Xb")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
        }
        let pb = {
            let mut acc = (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            );
            polygon_bounds(p, &mut acc);
            acc
        };
        if !pb.0.is_finite() {
            continue;
        }
        // The step's certified reach set, projected on the plot plane: a
        // cell is shaded when {B <= 0} ∩ Xb holds at some sampled value of
        // the states not plotted (and of t, for a time-augmented B).
        let others = projection_samples(step, (i, j));
        let inside = |u: f64, v: f64| {
            others.iter().any(|x0| {
                let mut x = x0.clone();
                x[i] = u;
                x[j] = v;
                step.region.contains(&x[..step.region.dim])
                    && step.barrier.eval_f64(
                        &|n| {
                            step.variables
                                .iter()
                                .position(|s| s == n)
                                .map(|k| x[k])
                                .unwrap_or(f64::NAN)
                        },
                        &[],
                    ) <= 0.0
            })
        };
        let cells = shade(&inside, (pb.0, pb.1), (pb.2, pb.3), PLAN_SHADE_GRID);
        let s = chart
            .draw_series(
                cells
                    .into_iter()
                    .map(|r| Rectangle::new(r, reach_blue.mix(0.35).filled())),
            )
            .map_err(e)?;
        if text && !reach_labelled {
            reach_labelled = true;
            s.label("certified reach sets {B <= 0} ∩ Xb (projected)")
                .legend(swatch(reach_blue.mix(0.35).filled()));
        }
    }
    let blue = RGBColor(70, 110, 220);
    let mut labelled = false;
    for step in &plot.steps {
        let Some(tube) = step.tube else { continue };
        let s = chart
            .draw_series(tube.iter().map(|b| {
                Rectangle::new(
                    [(b[i].lo, b[j].lo), (b[i].hi, b[j].hi)],
                    blue.mix(0.5).stroke_width(1),
                )
            }))
            .map_err(e)?;
        if text && !labelled {
            labelled = true;
            s.label("validated enclosure (sound horizon)")
                .legend(swatch(blue.stroke_width(1)));
        }
    }
    if let Some(route) = &plot.route {
        let purple = RGBColor(140, 60, 170);
        let s = chart
            .draw_series(DashedLineSeries::new(
                route.iter().copied(),
                6,
                4,
                purple.stroke_width(2),
            ))
            .map_err(e)?;
        if text {
            s.label("global reference (route)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], purple));
        }
    }
    for (k, t) in plot.rejected.iter().enumerate() {
        let pts: Vec<(f64, f64)> = (0..t.len())
            .map(|n| (t.state(n)[i], t.state(n)[j]))
            .collect();
        let s = chart
            .draw_series(LineSeries::new(pts, RED.stroke_width(2)))
            .map_err(e)?;
        if text && k == 0 {
            s.label("candidates not applied")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
    }
    for (k, t) in plot.applied.iter().enumerate() {
        let pts: Vec<(f64, f64)> = (0..t.len())
            .map(|n| (t.state(n)[i], t.state(n)[j]))
            .collect();
        let green = RGBColor(40, 160, 40);
        let s = chart
            .draw_series(LineSeries::new(pts, green.stroke_width(3)))
            .map_err(e)?;
        if text && k == 0 {
            s.label("applied path (certified)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green));
        }
    }
    if text && plot.legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
    }
    Ok(())
}
