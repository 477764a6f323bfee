//! The worst-case line figure: a metric along the line from the uncertainty box's centre
//! (t = 0) through the search's worst point (t = 1) to the box's boundary, with the worst
//! point of all (the line's own points included) and the worst corner's value marked.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{draw_curve, draw_legend, finite_range, panel_axes, png_of, svg_of, titled};
use super::{err, PlotError};

/// Size of the figure (px).
pub const SIZE: (u32, u32) = (1000, 650);

/// What the figure draws.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFigure<'a> {
    /// The title.
    pub title: &'a str,
    /// The subtitle.
    pub subtitle: &'a str,
    /// The metric's axis label (with its unit).
    pub metric: &'a str,
    /// `(t, value)` along the line; `None`: cannot be evaluated there (marked by a cross
    /// at the top).
    pub points: Vec<(f64, Option<f64>)>,
    /// The worst point found `(t, value)`.
    pub worst: Option<(f64, f64)>,
    /// The worst corner's value.
    pub worst_corner: Option<f64>,
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &LineFigure, native: bool) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(&root, f.title, f.subtitle)?;
    let values = f.points.iter().filter_map(|p| p.1).chain(f.worst.map(|w| w.1)).chain(f.worst_corner);
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (y0, y1) = if lo.is_finite() { finite_range(lo, hi) } else { (0.0, 1.0) };
    let pad = 0.06 * (y1 - y0);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let x1 = f.points.iter().map(|p| p.0).fold(1.0f64, f64::max);
    let mut chart = panel_axes(
        &body,
        "",
        0.0..x1,
        y0..y1,
        "t along the line (0: the box's centre, 1: the search's worst point)",
        f.metric,
    )?;
    let blue = RGBColor(31, 119, 180);
    let pts: Vec<(f64, f64)> = f.points.iter().filter_map(|p| p.1.map(|v| (p.0, v))).collect();
    draw_curve(&mut chart, &pts, blue, false, native, "the metric along the line")?;
    chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, blue.filled()))).map_err(err)?;
    let crosses: Vec<(f64, f64)> = f.points.iter().filter(|p| p.1.is_none()).map(|p| (p.0, y1 - pad / 2.0)).collect();
    chart.draw_series(crosses.iter().map(|&p| Cross::new(p, 6, RED.stroke_width(2)))).map_err(err)?;
    if let Some(c) = f.worst_corner {
        let grey = RGBColor(120, 120, 120);
        draw_curve(&mut chart, &[(0.0, c), (x1, c)], grey, true, native, "the worst corner's value")?;
    }
    if let Some(w) = f.worst {
        let red = RGBColor(214, 39, 40);
        chart
            .draw_series(std::iter::once(Circle::new(w, 7, red.filled())))
            .map_err(err)?
            .label("the worst point found")
            .legend(move |(x, y)| Circle::new((x + 11, y), 5, red.filled()));
    }
    // the legend in the corner (about 40 % x 25 % of the panel) with the fewest points
    let marks: Vec<(f64, f64)> = pts.iter().copied().chain(f.worst).collect();
    let count = |right: bool, upper: bool| {
        marks
            .iter()
            .filter(|(x, y)| {
                let fx = x / x1;
                let fy = (y - y0) / (y1 - y0);
                (if right { fx > 0.6 } else { fx < 0.4 }) && (if upper { fy > 0.75 } else { fy < 0.25 })
            })
            .count()
    };
    let corners = [
        (SeriesLabelPosition::LowerRight, count(true, false)),
        (SeriesLabelPosition::UpperRight, count(true, true)),
        (SeriesLabelPosition::LowerLeft, count(false, false)),
        (SeriesLabelPosition::UpperLeft, count(false, true)),
    ];
    let best = corners.iter().min_by_key(|c| c.1).map_or(SeriesLabelPosition::LowerRight, |c| c.0.clone());
    draw_legend(&mut chart, best)?;
    root.present().map_err(err)
}

/// The figure as SVG.
pub fn svg(f: &LineFigure) -> Result<String, PlotError> {
    svg_of(SIZE, |root| draw(root, f, true))
}

/// The figure as PNG.
pub fn png(f: &LineFigure) -> Result<Vec<u8>, PlotError> {
    png_of(SIZE, |root| draw(root, f, false))
}
