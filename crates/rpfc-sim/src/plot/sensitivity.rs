//! The sensitivity figure of `rpfc margins` (`sensitivity.svg/png`), in the house style of
//! [`crate::plot`]: against `ω` (log axis, the `sensitivity.csv` grid up to the Nyquist
//! frequency `π / dt`, marked by a dashed vertical line and labelled),
//!
//! * upper panel: `|S|` and `|T|` (dB) at the break point (at `sensors` the largest
//!   singular values of `S_o`, `T_o`), the 0 dB line, and the peaks `Ms`, `Mt` marked
//!   where they are (the golden-section refined frequency and value of `margins.json`
//!   `sensitivity`) and labelled beside the mark, clear of the curves;
//! * lower panel: `|K S|_j` (dB) for each measurement `j` (the command's response to a
//!   noise on that measurement: deg of `u` per deg of alpha, per deg/s of q, per deg of
//!   delta); a channel the controller does not read has no curve.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{clip_polyline, finite_range, frequency_axes, place_label, png_of, svg_of, titled};
use super::{err, PlotError, FONT};
use crate::analysis::sensitivity::Sensitivity;
use crate::analysis::Margins;

/// Size of the figure (px).
pub const SIZE: (u32, u32) = (1400, 1100);

const GREY: RGBColor = RGBColor(150, 150, 150);
const MARK: RGBColor = RGBColor(0, 0, 0);
const S_COLOR: RGBColor = RGBColor(31, 119, 180);
const T_COLOR: RGBColor = RGBColor(214, 39, 40);
const KS_COLORS: [RGBColor; 3] = [RGBColor(44, 160, 44), RGBColor(255, 127, 14), RGBColor(148, 103, 189)];
const KS_NAMES: [&str; 3] = ["|KS| alpha (deg per deg)", "|KS| q (deg per deg/s)", "|KS| delta (deg per deg)"];

/// A drawn curve: its points `(ω, dB)`, colour and legend text.
type Curve = (Vec<(f64, f64)>, RGBColor, &'static str);

/// The figure's input.
pub struct SensitivityFigure<'a> {
    /// Title (scenario, controller, alpha, break point).
    pub title: String,
    /// The curves.
    pub sensitivity: &'a Sensitivity,
    /// The margins (`dt`, the peaks).
    pub margins: &'a Margins,
}

fn db(v: f64) -> f64 {
    20.0 * v.log10()
}

/// The finite points `(ω, dB)` of one curve.
fn curve(om: &[f64], v: impl Fn(usize) -> Option<f64>) -> Vec<(f64, f64)> {
    om.iter()
        .enumerate()
        .filter_map(|(i, &w)| v(i).filter(|x| *x > 0.0).map(|x| (w, db(x))).filter(|p| p.1.is_finite()))
        .collect()
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &SensitivityFigure) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let m = f.margins;
    let p = &m.sensitivity;
    let fmt = |v: Option<f64>, w: Option<f64>| match (v, w) {
        (Some(v), Some(w)) => format!("{v:.2} dB at {w:.1} rad/s"),
        _ => "-".into(),
    };
    let mut line = format!("Ms {}, Mt {}", fmt(p.ms_db, p.ms_frequency_rad_s), fmt(p.mt_db, p.mt_frequency_rad_s));
    if m.stable != Some(true) {
        line.push_str(" (the closed loop is unstable: no peaks)");
    }
    let body = titled(&root, &f.title, &line)?;
    let (upper, lower) = body.split_vertically(body.dim_in_pixel().1 / 2);
    let s = f.sensitivity;
    let om = &s.omega;
    let nyquist = std::f64::consts::PI / m.dt;
    let w0 = om.first().copied().unwrap_or(0.1);
    let w1 = om.last().copied().unwrap_or(nyquist).max(nyquist) * 1.6;
    let panels: [Vec<Curve>; 2] = [
        vec![
            (curve(om, |i| s.s[i]), S_COLOR, if m.loop_at == "sensors" { "max sigma(S_o)" } else { "|S|" }),
            (curve(om, |i| s.t[i]), T_COLOR, if m.loop_at == "sensors" { "max sigma(T_o)" } else { "|T|" }),
        ],
        (0..3).map(|j| (curve(om, |i| s.ks[i].map(|k| k[j])), KS_COLORS[j], KS_NAMES[j])).collect(),
    ];
    for (panel, (area, curves)) in [&upper, &lower].into_iter().zip(&panels).enumerate() {
        let (lo, hi) = curves
            .iter()
            .flat_map(|c| c.0.iter().map(|p| p.1))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let (lo, hi) = if panel == 0 {
            finite_range(lo.clamp(-60.0, -10.0), hi.max(5.0) + 4.0)
        } else {
            finite_range(lo, hi + 6.0)
        };
        let (title, y_desc) = if panel == 0 {
            ("Sensitivity S and complementary sensitivity T", "dB")
        } else {
            ("Command's response to each measurement's noise, KS", "dB")
        };
        let mut chart = frequency_axes(area, title, y_desc, (w0, w1), (lo, hi))?;
        let span = hi - lo;
        if (lo..=hi).contains(&0.0) {
            chart
                .draw_series(DashedLineSeries::new([(w0, 0.0), (w1, 0.0)], 8, 5, GREY.stroke_width(2)))
                .map_err(err)?;
        }
        chart
            .draw_series(DashedLineSeries::new([(nyquist, lo), (nyquist, hi)], 6, 4, MARK.stroke_width(2)))
            .map_err(err)?;
        for (pts, col, name) in curves {
            if pts.is_empty() {
                continue;
            }
            let style = ShapeStyle::from(col).stroke_width(2);
            // clipped: plotters would draw what is below the axis along its edge
            let parts = clip_polyline(pts, w0, w1, lo, hi);
            for (k, part) in parts.iter().enumerate() {
                let series = chart.draw_series(LineSeries::new(part.clone(), style)).map_err(err)?;
                if k == 0 {
                    series.label(*name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], style));
                }
            }
        }
        let mut avoid: Vec<Vec<(f64, f64)>> = curves.iter().map(|c| c.0.clone()).collect();
        avoid.push(vec![(nyquist, lo), (nyquist, hi)]);
        let mut taken = Vec::new();
        place_label(
            &mut chart,
            (nyquist, lo + 0.08 * span),
            &format!("Nyquist {nyquist:.0} rad/s"),
            &avoid,
            &[1, 0, 3, 2],
            &mut taken,
        )?;
        if panel == 0 {
            for (v, w, name, col) in
                [(p.ms_db, p.ms_frequency_rad_s, "Ms", S_COLOR), (p.mt_db, p.mt_frequency_rad_s, "Mt", T_COLOR)]
            {
                if let (Some(v), Some(w)) = (v, w) {
                    chart.draw_series([Circle::new((w, v), 7, col.filled())]).map_err(err)?;
                    chart.draw_series([Circle::new((w, v), 7, MARK.stroke_width(1))]).map_err(err)?;
                    let text = format!("{name} {v:.2} dB at {w:.1} rad/s");
                    place_label(&mut chart, (w, v), &text, &avoid, &[0, 1, 2, 3], &mut taken)?;
                }
            }
        }
        chart
            .configure_series_labels()
            .position(if panel == 0 { SeriesLabelPosition::MiddleLeft } else { SeriesLabelPosition::UpperLeft })
            .legend_area_size(40)
            .label_font((FONT, 19))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// The figure as SVG.
pub fn sensitivity_svg(f: &SensitivityFigure) -> Result<String, PlotError> {
    svg_of(SIZE, |r| draw(r, f))
}

/// The figure as PNG.
pub fn sensitivity_png(f: &SensitivityFigure) -> Result<Vec<u8>, PlotError> {
    png_of(SIZE, |r| draw(r, f))
}
