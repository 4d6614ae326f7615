//! Plots of simulations and working regions (SVG or PNG, by file extension),
//! in the style of the paper's figure 3: traces, the initial box, the
//! octagon and the bloated octagon, projected on two chosen states.

use crate::engine::integrate::Trajectory;
use crate::engine::region::WorkingRegion;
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
}

/// Writes the plot to `path` (`.svg` or `.png`).
pub fn write(path: &Path, plot: &SimulationPlot<'_>) -> Result<(), String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let size = (900, 700);
    match ext.as_deref() {
        Some("svg") => draw(SVGBackend::new(path, size).into_drawing_area(), plot),
        Some("png") => draw(BitMapBackend::new(path, size).into_drawing_area(), plot),
        _ => Err(format!(
            "cannot plot to {}: use a .svg or .png file name",
            path.display()
        )),
    }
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
    let pad = |lo: f64, hi: f64| {
        let w = (hi - lo).max(1e-9);
        (lo - 0.06 * w, hi + 0.06 * w)
    };
    let (xr, yr) = (pad(b.0, b.1), pad(b.2, b.3));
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
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(e)?;
    }
    let grey = RGBColor(150, 150, 150);
    if let Some(p) = &bloated {
        chart
            .draw_series(std::iter::once(Polygon::new(
                p.clone(),
                RGBColor(215, 218, 213).mix(0.6).filled(),
            )))
            .map_err(e)?;
        let mut closed = p.clone();
        closed.push(p[0]);
        chart
            .draw_series(std::iter::once(PathElement::new(
                closed,
                grey.stroke_width(1),
            )))
            .map_err(e)?;
    }
    chart
        .draw_series(std::iter::once(Polygon::new(
            region.clone(),
            grey.mix(0.45).filled(),
        )))
        .map_err(e)?;
    let mut closed = region.clone();
    if let Some(first) = region.first() {
        closed.push(*first);
    }
    let s = chart
        .draw_series(std::iter::once(PathElement::new(
            closed,
            BLACK.stroke_width(1),
        )))
        .map_err(e)?;
    if text {
        s.label("octagon of the traces")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    }
    let s = chart
        .draw_series(std::iter::once(Rectangle::new(
            x0,
            RGBColor(126, 211, 33).mix(0.55).filled(),
        )))
        .map_err(e)?;
    if text {
        s.label("initial set X0").legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 5), (x + 20, y + 5)],
                RGBColor(126, 211, 33).filled(),
            )
        });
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
