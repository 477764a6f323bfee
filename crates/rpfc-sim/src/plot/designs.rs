//! Two designs of one controller side by side (the report's tuned design against the
//! paper's): one row per scenario, the angle of attack (the command dashed, then both
//! designs) on the left and the command u on the right, the first design as a wide pale
//! band under the second so that both stay visible where they coincide.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{draw_curve, draw_legend_clear, finite_range, panel_axes, png_of, svg_of, titled};
use super::{draw_band, err, simplify, PlotError, TRUTH};
use crate::closed_loop::RunOutput;

/// Width of the figure (px).
pub const WIDTH: u32 = 1600;
/// Height of one row (px); the title takes 100 more.
pub const ROW_HEIGHT: u32 = 400;

/// One row: a scenario flown by both designs.
#[derive(Debug, Clone, Copy)]
pub struct DesignRow<'a> {
    /// The row's name (the scenario), at the head of both panels.
    pub name: &'a str,
    /// The first design's run (drawn as the band).
    pub first: &'a RunOutput,
    /// The second design's run.
    pub second: &'a RunOutput,
}

/// What the figure draws.
#[derive(Debug, Clone)]
pub struct DesignsFigure<'a> {
    /// The title.
    pub title: String,
    /// The line under it.
    pub subtitle: String,
    /// The two designs' names, in the legends.
    pub labels: [String; 2],
    /// The two designs' colours.
    pub colors: [RGBColor; 2],
    /// One row per scenario.
    pub rows: Vec<DesignRow<'a>>,
}

impl DesignsFigure<'_> {
    /// The figure's size (px).
    pub fn size(&self) -> (u32, u32) {
        (WIDTH, 100 + ROW_HEIGHT * self.rows.len().max(1) as u32)
    }
}

type Series = Vec<(f64, f64)>;

/// A panel: its name, its y label, its curves (each dashed or not).
type PanelCurves = (&'static str, &'static str, Vec<(Series, bool)>);

fn series(run: &RunOutput, f: fn(&crate::closed_loop::Sample) -> f64) -> Series {
    run.samples.iter().map(|s| (s.t, f(s))).collect()
}

fn range(curves: &[&Series]) -> (f64, f64) {
    let (lo, hi) = curves
        .iter()
        .flat_map(|c| c.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    finite_range(lo, hi)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &DesignsFigure, native: bool) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(&root, &f.title, &f.subtitle)?;
    let areas = body.split_evenly((f.rows.len().max(1), 2));
    for (row, pair) in f.rows.iter().zip(areas.chunks(2)) {
        let t_end = row.first.samples.iter().chain(&row.second.samples).map(|s| s.t).fold(0.0_f64, f64::max);
        let (x0, x1) = if t_end > 0.0 { (0.0, t_end) } else { (0.0, 1.0) };
        let command = series(row.first, |s| s.alpha_ref);
        let panels: [PanelCurves; 2] = [
            (
                "angle of attack",
                "alpha (deg)",
                vec![(command, true), (series(row.first, |s| s.x[0]), false), (series(row.second, |s| s.x[0]), false)],
            ),
            (
                "control command",
                "u (deg)",
                vec![(series(row.first, |s| s.u), false), (series(row.second, |s| s.u), false)],
            ),
        ];
        for (area, (what, y_label, curves)) in pair.iter().zip(panels) {
            let (y0, y1) = range(&curves.iter().map(|c| &c.0).collect::<Vec<_>>());
            let mut chart = panel_axes(area, &format!("{}: {what}", row.name), x0..x1, y0..y1, "t (s)", y_label)?;
            let sx = 700.0 / (x1 - x0);
            let sy = 300.0 / (y1 - y0);
            let (lo, hi) = (y0 - (y1 - y0), y1 + (y1 - y0));
            let mut drawn: Vec<Series> = Vec::new();
            let mut labels: Vec<String> = Vec::new();
            // the designs are the last two curves: the first as the band, the second on top
            let n = curves.len();
            for (i, (points, dashed)) in curves.into_iter().enumerate() {
                let clamped: Series = points.iter().map(|&(x, y)| (x, y.clamp(lo, hi))).collect();
                let points = simplify(&clamped, sx, sy, 0.25);
                if dashed {
                    labels.push("command".into());
                    draw_curve(&mut chart, &points, TRUTH, true, native, "command")?;
                } else if i + 2 == n {
                    let label = format!("{} (wide band)", f.labels[0]);
                    draw_band(&mut chart, &points, f.colors[0], native, &label)?;
                    labels.push(label);
                } else {
                    draw_curve(&mut chart, &points, f.colors[1], false, native, &f.labels[1])?;
                    labels.push(f.labels[1].clone());
                }
                drawn.push(points);
            }
            let curves: Vec<&[(f64, f64)]> = drawn.iter().map(Vec::as_slice).collect();
            let labels: Vec<&str> = labels.iter().map(String::as_str).collect();
            draw_legend_clear(&mut chart, &curves, &labels)?;
        }
    }
    root.present().map_err(err)
}

/// The figure as SVG.
pub fn svg(f: &DesignsFigure) -> Result<String, PlotError> {
    svg_of(f.size(), |root| draw(root, f, true))
}

/// The figure as PNG.
pub fn png(f: &DesignsFigure) -> Result<Vec<u8>, PlotError> {
    png_of(f.size(), |root| draw(root, f, false))
}
