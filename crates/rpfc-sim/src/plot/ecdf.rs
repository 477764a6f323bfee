//! Campaign figures: empirical distribution functions (ECDFs) of a statistic per
//! controller, one panel per statistic, in the house style of [`crate::plot`];
//! the x axis is linear or logarithmic ([`XScale`]).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{axes_with, draw_curve, draw_legend_clear, finite_range, panel_axes, tick_label, Chart};
use super::{color, encode_png, err, register_fonts, simplify, PlotError, FONT};
use crate::controllers::ControllerKind;

/// One panel of empirical distribution functions: per controller, the values.
#[derive(Debug, Clone, Default)]
pub struct EcdfPanel {
    /// Panel title.
    pub title: String,
    /// x-axis label (with unit).
    pub x_label: String,
    /// `(controller, values)`: every value, or evenly spaced order statistics of them.
    pub series: Vec<(ControllerKind, Vec<f64>)>,
    /// How many runs each series stands for, when its values are order statistics of
    /// more (a series without an entry here: its number of values).
    pub runs: Vec<usize>,
}

/// The x scale of an ECDF panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum XScale {
    /// Logarithmic when the positive values span more than two decades (curves bunched
    /// near 0 then separate), else linear.
    #[default]
    Auto,
    /// Linear.
    Linear,
    /// Logarithmic (values <= 0 are drawn at the smallest positive value / 10).
    Log,
}

impl XScale {
    /// Whether `values` are drawn on a log axis.
    pub fn is_log(self, values: impl Iterator<Item = f64>) -> bool {
        match self {
            XScale::Linear => false,
            XScale::Log => true,
            XScale::Auto => {
                let (lo, hi) = values
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
                lo.is_finite() && hi / lo > 100.0
            }
        }
    }
}

fn draw_ecdf<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[EcdfPanel],
    native_width: bool,
    scale: XScale,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(60);
    top.titled(title, (FONT, 26).into_font().style(FontStyle::Bold)).map_err(err)?;
    let areas = body.split_evenly((1, panels.len().max(1)));
    for (area, panel) in areas.iter().zip(panels) {
        let log = scale.is_log(panel.series.iter().flat_map(|(_, v)| v.iter().copied()));
        // on a log axis the curves are drawn over log10(x); ticks are labelled with x
        let floor = panel
            .series
            .iter()
            .flat_map(|(_, v)| v.iter().copied())
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold(f64::INFINITY, f64::min);
        let floor = if floor.is_finite() { floor / 10.0 } else { 1e-12 };
        let map = |x: f64| if log { x.max(floor).log10() } else { x };
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, v) in &panel.series {
            for &x in v.iter().filter(|x| x.is_finite()) {
                lo = lo.min(map(x));
                hi = hi.max(map(x));
            }
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        let (x0, x1) = finite_range(lo, hi);
        let x_label = if log { format!("{} (log scale)", panel.x_label) } else { panel.x_label.clone() };
        let mut chart = if log {
            log_x_axes(area, &panel.title, x0..x1, 0.0..1.02, &x_label, "fraction of runs <= x")?
        } else {
            panel_axes(area, &panel.title, x0..x1, 0.0..1.02, &x_label, "fraction of runs <= x")?
        };
        let mut drawn: Vec<(Vec<(f64, f64)>, String)> = Vec::new();
        for (j, (kind, values)) in panel.series.iter().enumerate() {
            let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).map(map).collect();
            if v.is_empty() {
                continue;
            }
            v.sort_by(f64::total_cmp);
            let n = v.len() as f64;
            let mut pts = Vec::with_capacity(2 * v.len());
            for (i, x) in v.iter().enumerate() {
                pts.push((*x, i as f64 / n));
                pts.push((*x, (i + 1) as f64 / n));
            }
            let sx = 700.0 / (x1 - x0);
            let pts = simplify(&pts, sx, 500.0, 0.25);
            let runs = panel.runs.get(j).copied().unwrap_or(v.len());
            let label = format!("{} ({runs} runs)", kind.label());
            draw_curve(&mut chart, &pts, color(*kind), false, native_width, &label)?;
            drawn.push((pts, label));
        }
        // where the legend covers no curve (ECDFs leave the upper left or lower right free)
        let curves: Vec<&[(f64, f64)]> = drawn.iter().map(|(p, _)| p.as_slice()).collect();
        let labels: Vec<&str> = drawn.iter().map(|(_, l)| l.as_str()).collect();
        draw_legend_clear(&mut chart, &curves, &labels)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Size of an ECDF figure (px).
pub const ECDF_SIZE: (u32, u32) = (1600, 700);

/// Empirical distribution functions as SVG.
pub fn ecdf_svg(title: &str, panels: &[EcdfPanel]) -> Result<String, PlotError> {
    ecdf_svg_scaled(title, panels, XScale::Auto)
}

/// [`ecdf_svg`] with a chosen x scale.
pub fn ecdf_svg_scaled(title: &str, panels: &[EcdfPanel], scale: XScale) -> Result<String, PlotError> {
    register_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, ECDF_SIZE).into_drawing_area();
        draw_ecdf(root, title, panels, true, scale)?;
    }
    Ok(svg)
}

/// Empirical distribution functions as PNG.
pub fn ecdf_png(title: &str, panels: &[EcdfPanel]) -> Result<Vec<u8>, PlotError> {
    ecdf_png_scaled(title, panels, XScale::Auto)
}

/// [`ecdf_png`] with a chosen x scale.
pub fn ecdf_png_scaled(title: &str, panels: &[EcdfPanel], scale: XScale) -> Result<Vec<u8>, PlotError> {
    register_fonts();
    let (w, h) = ECDF_SIZE;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw_ecdf(root, title, panels, false, scale)?;
    }
    encode_png(&rgb, w, h)
}

/// [`panel_axes`] for an x axis that holds log10 of the values: its ticks are labelled
/// with the values themselves (`0.01`, `0.0316`, `0.1`).
fn log_x_axes<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, PlotError>
where
    DB::ErrorType: 'static,
{
    let decade_label = |v: &f64| {
        let x = 10f64.powf(*v);
        let r: f64 = format!("{x:.2e}").parse().unwrap_or(x);
        tick_label(&r, r.abs())
    };
    axes_with(area, title, x, y, x_desc, y_desc, &decade_label)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ecdf_log_scale_is_chosen_for_data_over_two_decades() {
        assert!(XScale::Auto.is_log([0.001, 0.5, 2.0].into_iter()));
        assert!(!XScale::Auto.is_log([1.0, 50.0].into_iter()));
        assert!(!XScale::Auto.is_log([0.0, 0.0].into_iter()));
        assert!(XScale::Log.is_log([1.0].into_iter()) && !XScale::Linear.is_log([1e-9, 1.0].into_iter()));
        let panels = [EcdfPanel {
            title: "t".into(),
            x_label: "x".into(),
            series: vec![
                (ControllerKind::Pfc, vec![0.001, 0.01, 0.1, 1.0, 0.0]),
                (ControllerKind::Sdre, vec![2.0, 3.0]),
            ],
            runs: Vec::new(),
        }];
        let svg = ecdf_svg("t", &panels).unwrap();
        assert!(svg.contains("(log scale)"));
        for piece in svg.split("<text").skip(1) {
            let text = piece.split_once('>').map(|(_, t)| t).unwrap_or("").split("</text>").next().unwrap_or("").trim();
            if !text.is_empty() && text.chars().all(|c| c.is_ascii_digit() || "-.e+".contains(c)) {
                assert!(text.len() <= 8, "{text}");
            }
        }
        let lin = ecdf_svg_scaled("t", &panels, XScale::Linear).unwrap();
        assert!(!lin.contains("(log scale)"));
    }
}
