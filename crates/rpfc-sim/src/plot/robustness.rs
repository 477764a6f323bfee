//! The robustness figure: IAE and the total variation of u against the transport delay
//! of the command, per controller, on fig2 (diverged runs are left out of the curves and
//! marked with a cross at the panel's top).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{draw_curve, draw_legend_clear, finite_range, panel_axes, png_of, svg_of, titled};
use super::{color, err, PlotError};
use crate::controllers::ControllerKind;
use crate::metrics::Metrics;

/// The delay scan the figure draws: per controller, `(transport delay ms, metrics)` of
/// each run.
pub type DelayScan = [(ControllerKind, Vec<(u32, Metrics)>)];

/// Size of the figure (px).
pub const SIZE: (u32, u32) = (1600, 700);

type Panel = (&'static str, &'static str, fn(&Metrics) -> f64);

const PANELS: [Panel; 2] = [("IAE", "deg s", |m| m.iae), ("Total variation of u", "deg", |m| m.u_total_variation)];

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, scan: &DelayScan, native: bool) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(
        &root,
        "fig2 with a transport delay between the command and the servo",
        "each point one run ([loop] input_delay); x: a diverged run (left out of the curve)",
    )?;
    let max_ms = scan.iter().flat_map(|(_, s)| s.iter().map(|p| p.0)).max().unwrap_or(1) as f64;
    for (area, panel) in body.split_evenly((1, 2)).iter().zip(&PANELS) {
        let values = scan.iter().flat_map(|(_, s)| s.iter().filter(|p| !p.1.diverged).map(|p| (panel.2)(&p.1)));
        let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let (y0, y1) = if lo.is_finite() { finite_range(0.0f64.min(lo), hi) } else { (0.0, 1.0) };
        let mut chart = panel_axes(area, panel.0, 0.0..max_ms, y0..y1, "input delay (ms)", panel.1)?;
        let mut drawn: Vec<Vec<(f64, f64)>> = Vec::new();
        for (k, s) in scan {
            let pts: Vec<(f64, f64)> =
                s.iter().filter(|p| !p.1.diverged).map(|p| (p.0 as f64, (panel.2)(&p.1))).collect();
            draw_curve(&mut chart, &pts, color(*k), false, native, k.label())?;
            drawn.push(pts.clone());
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color(*k).filled()))).map_err(err)?;
            let crosses: Vec<(f64, f64)> = s.iter().filter(|p| p.1.diverged).map(|p| (p.0 as f64, y1)).collect();
            chart.draw_series(crosses.iter().map(|&p| Cross::new(p, 6, color(*k).stroke_width(2)))).map_err(err)?;
        }
        let curves: Vec<&[(f64, f64)]> = drawn.iter().map(Vec::as_slice).collect();
        let labels: Vec<&str> = scan.iter().map(|(k, _)| k.label()).collect();
        draw_legend_clear(&mut chart, &curves, &labels)?;
    }
    root.present().map_err(err)
}

/// The figure as SVG.
pub fn svg(scan: &DelayScan) -> Result<String, PlotError> {
    svg_of(SIZE, |root| draw(root, scan, true))
}

/// The figure as PNG.
pub fn png(scan: &DelayScan) -> Result<Vec<u8>, PlotError> {
    png_of(SIZE, |root| draw(root, scan, false))
}
