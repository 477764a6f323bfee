//! The tuning's price-of-robustness figure: the objective of every evaluated design
//! against its worst delay margin, the Pareto front (the designs no other beats on both),
//! the scenario's own design, the tuned design and the delay-margin bound.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{draw_curve, draw_legend, finite_range, panel_axes, png_of, svg_of, titled};
use super::{err, PlotError};

/// Size of the figure (px).
pub const SIZE: (u32, u32) = (1000, 700);

/// What the figure draws (x: the worst delay margin, ms; y: the objective).
#[derive(Debug, Clone, PartialEq)]
pub struct ParetoFigure {
    /// The title.
    pub title: String,
    /// The subtitle.
    pub subtitle: String,
    /// The objective's axis label (with its unit).
    pub objective: String,
    /// Every design: `(dm, objective, meets every requirement on its conditions)`.
    pub designs: Vec<(f64, f64, bool)>,
    /// The front, by increasing delay margin.
    pub front: Vec<(f64, f64)>,
    /// The scenario's own design.
    pub paper: Option<(f64, f64)>,
    /// The tuned design.
    pub tuned: Option<(f64, f64)>,
    /// The delay-margin bound (ms), if a requirement states one at the plant input.
    pub bound: Option<f64>,
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &ParetoFigure, native: bool) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(&root, &f.title, &f.subtitle)?;
    let xs = f.designs.iter().map(|d| d.0).chain(f.bound);
    let ys = f.designs.iter().map(|d| d.1);
    let range = |it: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = it.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let (a, b) = if lo.is_finite() { finite_range(lo, hi) } else { (0.0, 1.0) };
        let pad = 0.05 * (b - a);
        (a - pad, b + pad)
    };
    let (x0, x1) = range(&mut xs.into_iter());
    let (y0, y1) = range(&mut ys.into_iter());
    let mut chart = panel_axes(&body, "", x0..x1, y0..y1, "worst delay margin at the plant input (ms)", &f.objective)?;
    let grey = RGBColor(150, 150, 150);
    let green = RGBColor(44, 160, 44);
    let infeasible: Vec<(f64, f64)> = f.designs.iter().filter(|d| !d.2).map(|d| (d.0, d.1)).collect();
    let feasible: Vec<(f64, f64)> = f.designs.iter().filter(|d| d.2).map(|d| (d.0, d.1)).collect();
    chart
        .draw_series(infeasible.iter().map(|&p| Circle::new(p, 3, grey.filled())))
        .map_err(err)?
        .label("a design that fails a requirement")
        .legend(move |(x, y)| Circle::new((x + 11, y), 3, grey.filled()));
    if !feasible.is_empty() {
        chart
            .draw_series(feasible.iter().map(|&p| Circle::new(p, 4, green.filled())))
            .map_err(err)?
            .label("a design that meets every requirement (its conditions)")
            .legend(move |(x, y)| Circle::new((x + 11, y), 4, green.filled()));
    }
    let red = RGBColor(214, 39, 40);
    draw_curve(&mut chart, &f.front, red, false, native, "the Pareto front")?;
    chart.draw_series(f.front.iter().map(|&p| Circle::new(p, 5, red.filled()))).map_err(err)?;
    if let Some(b) = f.bound {
        draw_curve(&mut chart, &[(b, y0), (b, y1)], RGBColor(90, 90, 90), true, native, "the delay-margin bound")?;
    }
    let blue = RGBColor(31, 119, 180);
    if let Some(p) = f.paper {
        chart
            .draw_series(std::iter::once(TriangleMarker::new(p, 10, blue.filled())))
            .map_err(err)?
            .label("the scenario's own design")
            .legend(move |(x, y)| TriangleMarker::new((x + 11, y), 7, blue.filled()));
    }
    if let Some(p) = f.tuned {
        let black = RGBColor(0, 0, 0);
        chart
            .draw_series(std::iter::once(Cross::new(p, 9, black.stroke_width(3))))
            .map_err(err)?
            .label("the tuned design")
            .legend(move |(x, y)| Cross::new((x + 11, y), 6, black.stroke_width(3)));
    }
    // the legend in the corner with the fewest designs
    let count = |right: bool, upper: bool| {
        f.designs
            .iter()
            .filter(|(x, y, _)| {
                let fx = (x - x0) / (x1 - x0);
                let fy = (y - y0) / (y1 - y0);
                (if right { fx > 0.55 } else { fx < 0.45 }) && (if upper { fy > 0.7 } else { fy < 0.3 })
            })
            .count()
    };
    let corners = [
        (SeriesLabelPosition::UpperRight, count(true, true)),
        (SeriesLabelPosition::LowerRight, count(true, false)),
        (SeriesLabelPosition::UpperLeft, count(false, true)),
        (SeriesLabelPosition::LowerLeft, count(false, false)),
    ];
    let best = corners.iter().min_by_key(|c| c.1).map_or(SeriesLabelPosition::UpperRight, |c| c.0.clone());
    draw_legend(&mut chart, best)?;
    root.present().map_err(err)
}

/// The figure as SVG.
pub fn svg(f: &ParetoFigure) -> Result<String, PlotError> {
    svg_of(SIZE, |root| draw(root, f, true))
}

/// The figure as PNG.
pub fn png(f: &ParetoFigure) -> Result<Vec<u8>, PlotError> {
    png_of(SIZE, |root| draw(root, f, false))
}
