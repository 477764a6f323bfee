//! Every figure, as SVG and PNG, with an embedded font (DejaVu Sans through plotters'
//! `ab_glyph` backend), so text renders the same on any machine without system font
//! libraries: the paper's panel layout (this file), the campaigns' empirical CDFs
//! ([`ecdf`]), the envelopes' heatmaps ([`heatmap`]), the loop's Bode, Nichols and
//! Nyquist figures and the margins sweep ([`margins`]), the sensitivity figure ([`sensitivity`]) and the report's robustness figure
//! ([`robustness`]), the worst-case line ([`mod@line`]), the tuning's Pareto front ([`pareto`]), the report's two designs of one controller side by side ([`designs`]). A figure takes the data it draws (runs, metrics, margins); this
//! folder may import the bottom helpers, the world, the closed loop, the metrics and
//! analysis' result types, never the batch engine or a job.
//!
//! # The paper's figure
//!
//! Layout (5 rows x 2 columns; PAPER-NOTES: the OCR lost the figures, (a) to (h) are the
//! layout the text implies; (i) and (j) are rpfc's additions):
//!
//! | | |
//! |---|---|
//! | (a) angle of attack of every controller and the command | (b) d1 and its NDO estimate |
//! | (c) NDO estimation error of d1 | (d) d2 and its NDO estimate |
//! | (e) NDO estimation error of d2 | (f) d3 and its NDO estimate |
//! | (g) fin deflection | (h) control command, first half of the controllers |
//! | (i) pitch rate q | (j) control command, second half (same y axis as (h)) |
//!
//! Text is at least 19 px, so it stays above 9 px when a page shows the 1600 px wide
//! figure 800 px wide.
//! The disturbance panels show the run of the first controller with an NDO (PFC + NDO);
//! the true lumped disturbance is the `d_eff` of that run. Each controller keeps its
//! colour in every figure.

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::closed_loop::RunOutput;
use crate::controllers::ControllerKind;
use axes::{draw_curve, draw_legend_clear, finite_range, panel_axes, Chart};

mod axes;
pub mod designs;
pub mod ecdf;
pub mod heatmap;
pub mod line;
pub mod margins;
pub mod pareto;
pub mod robustness;
pub mod sensitivity;

/// Figure width (px).
pub const WIDTH: u32 = 1600;
/// Figure height (px).
pub const HEIGHT: u32 = 2500;

/// The font family name registered for plotters.
pub(crate) const FONT: &str = "sans-serif";

static FONTS: Once = Once::new();

pub(crate) fn register_fonts() {
    FONTS.call_once(|| {
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// The colour of a controller, the same in every figure.
pub fn color(kind: ControllerKind) -> RGBColor {
    match kind {
        ControllerKind::Pfc => RGBColor(31, 119, 180),     // blue
        ControllerKind::PfcNdo => RGBColor(214, 39, 40),   // red
        ControllerKind::Sdre => RGBColor(44, 160, 44),     // green
        ControllerKind::IolEso => RGBColor(148, 103, 189), // purple
    }
}

/// The colour of the command and of true disturbances.
const TRUTH: RGBColor = RGBColor(0, 0, 0);

/// One curve of a panel.
struct Curve {
    label: String,
    color: RGBColor,
    dashed: bool,
    /// Drawn as a wide pale band under the panel's other curves, so that a curve on top
    /// of it leaves it visible (the two controllers of a command panel).
    wide: bool,
    points: Vec<(f64, f64)>,
}

fn curve(label: impl Into<String>, color: RGBColor, dashed: bool, points: Vec<(f64, f64)>) -> Curve {
    Curve { label: label.into(), color, dashed, wide: false, points }
}

struct Panel {
    title: String,
    y_label: &'static str,
    curves: Vec<Curve>,
    /// A y range shared with another panel.
    y_fixed: Option<(f64, f64)>,
}

/// The runs of one figure.
pub struct FigureInput<'a> {
    /// The figure's title.
    pub title: String,
    /// Start of the x range (s): 0 for a whole run.
    pub start: f64,
    /// End of the x range (s): the simulated time for a whole run.
    pub duration: f64,
    /// `(controller, run)` in drawing order.
    pub runs: Vec<(ControllerKind, &'a RunOutput)>,
}

/// The panel titles, in order (a) to (j). (h) and (j) split the controllers in two
/// halves (first half in (h)), on the same y axis, and name them in the drawn title: four
/// noisy commands on one panel hide each other.
pub const PANEL_TITLES: [&str; 10] = [
    "(a) Angle of attack",
    "(b) Lumped disturbance d1 and NDO estimate",
    "(c) NDO estimation error of d1",
    "(d) Lumped disturbance d2 and NDO estimate",
    "(e) NDO estimation error of d2",
    "(f) Lumped disturbance d3 and NDO estimate",
    "(g) Fin deflection",
    "(h) Control command",
    "(i) Pitch rate",
    "(j) Control command",
];

fn panels(input: &FigureInput) -> Vec<Panel> {
    let series = |run: &RunOutput, f: &dyn Fn(&crate::closed_loop::Sample) -> f64| -> Vec<(f64, f64)> {
        run.samples.iter().map(|s| (s.t, f(s))).collect()
    };
    let mut a = Panel { title: PANEL_TITLES[0].into(), y_label: "alpha (deg)", curves: vec![], y_fixed: None };
    if let Some((_, run)) = input.runs.first() {
        a.curves.push(curve("command", TRUTH, true, series(run, &|s| s.alpha_ref)));
    }
    for (kind, run) in &input.runs {
        a.curves.push(curve(kind.label(), color(*kind), false, series(run, &|s| s.x[0])));
    }
    // disturbance panels: the first controller with an NDO, else the first controller
    let ndo_run = input.runs.iter().find(|(k, _)| k.has_ndo()).or(input.runs.first());
    let mut dist = Vec::new();
    for ch in 0..3 {
        let mut p = Panel {
            title: PANEL_TITLES[1 + 2 * ch].into(),
            y_label: ["d1 (deg/s)", "d2 (deg/s²)", "d3 (deg/s)"][ch],
            curves: vec![],
            y_fixed: None,
        };
        let mut e =
            Panel { title: PANEL_TITLES[(2 + 2 * ch).min(7)].into(), y_label: "", curves: vec![], y_fixed: None };
        if let Some((kind, run)) = ndo_run {
            p.curves.push(curve(format!("true d{}", ch + 1), TRUTH, false, series(run, &|s| s.d[ch])));
            if kind.has_ndo() {
                let est: Vec<(f64, f64)> = run.samples.iter().filter_map(|s| s.d_hat.map(|h| (s.t, h[ch]))).collect();
                let err: Vec<(f64, f64)> =
                    run.samples.iter().filter_map(|s| s.d_hat.map(|h| (s.t, h[ch] - s.d[ch]))).collect();
                p.curves.push(curve(format!("{} estimate", kind.label()), color(*kind), false, est));
                e.curves.push(curve(format!("{} error", kind.label()), color(*kind), false, err));
            }
        }
        e.y_label = ["error d1 (deg/s)", "error d2 (deg/s²)", ""][ch];
        dist.push((p, e));
    }
    let mut g = Panel { title: PANEL_TITLES[6].into(), y_label: "delta (deg)", curves: vec![], y_fixed: None };
    let mut q = Panel { title: PANEL_TITLES[8].into(), y_label: "q (deg/s)", curves: vec![], y_fixed: None };
    for (kind, run) in &input.runs {
        g.curves.push(curve(kind.label(), color(*kind), false, series(run, &|s| s.x[2])));
        q.curves.push(curve(kind.label(), color(*kind), false, series(run, &|s| s.x[1])));
    }
    // the commands, in two panels of half the controllers each, on one y axis
    let half = input.runs.len().div_ceil(2);
    let command_panel = |index: usize, runs: &[(ControllerKind, &RunOutput)]| {
        let names: Vec<&str> = runs.iter().map(|(k, _)| k.label()).collect();
        let title = if names.is_empty() {
            PANEL_TITLES[index].to_string()
        } else {
            format!("{}: {}", PANEL_TITLES[index], names.join(", "))
        };
        // the first controller as a wide band under the second: where they coincide both
        // stay visible
        let n = runs.len();
        let curves = runs
            .iter()
            .enumerate()
            .map(|(i, (k, run))| {
                let wide = n > 1 && i == 0;
                let label = if wide { format!("{} (wide band)", k.label()) } else { k.label().to_string() };
                Curve { wide, ..curve(label, color(*k), false, series(run, &|s| s.u)) }
            })
            .collect();
        Panel { title, y_label: "u (deg)", curves, y_fixed: None }
    };
    let mut h = command_panel(7, &input.runs[..half]);
    let mut j = command_panel(9, &input.runs[half..]);
    let both = Panel { title: String::new(), y_label: "", curves: vec![], y_fixed: None };
    let shared = {
        let mut b = both;
        b.curves = h.curves.iter().chain(&j.curves).map(|c| curve("", c.color, false, c.points.clone())).collect();
        y_range(&b)
    };
    h.y_fixed = Some(shared);
    j.y_fixed = Some(shared);
    let mut it = dist.into_iter();
    let (b, c) = it.next().unwrap_or_else(|| (empty_panel(1), empty_panel(2)));
    let (d, e) = it.next().unwrap_or_else(|| (empty_panel(3), empty_panel(4)));
    let (f, _) = it.next().unwrap_or_else(|| (empty_panel(5), empty_panel(5)));
    vec![a, b, c, d, e, f, g, h, q, j]
}

fn empty_panel(i: usize) -> Panel {
    Panel { title: PANEL_TITLES[i].into(), y_label: "", curves: vec![], y_fixed: None }
}

fn y_range(p: &Panel) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in &p.curves {
        for &(_, y) in &c.points {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    finite_range(lo, hi)
}

/// An error while drawing.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the figure: {0}")]
pub struct PlotError(String);

pub(crate) fn err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

/// Draw one labelled curve as a band 7 px wide in a pale version of its colour: a
/// curve drawn over it leaves it visible on both sides. SVG: one wide line; PNG: 1-px
/// lines one pixel apart (see [`draw_curve`]).
fn draw_band<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: &[(f64, f64)],
    color: RGBColor,
    native_width: bool,
    label: &str,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let pale = RGBColor(
        ((u16::from(color.0) + 2 * 255) / 3) as u8,
        ((u16::from(color.1) + 2 * 255) / 3) as u8,
        ((u16::from(color.2) + 2 * 255) / 3) as u8,
    );
    let mid = RGBColor(
        ((u16::from(color.0) * 2 + 255) / 3) as u8,
        ((u16::from(color.1) * 2 + 255) / 3) as u8,
        ((u16::from(color.2) * 2 + 255) / 3) as u8,
    );
    let (y0, y1) = (chart.y_range().start, chart.y_range().end);
    let px = chart.plotting_area().dim_in_pixel().1.max(1) as f64;
    let dy = (y1 - y0) / px;
    if native_width {
        chart.draw_series(LineSeries::new(points.to_vec(), pale.stroke_width(7))).map_err(err)?;
    } else {
        for k in -3..=3 {
            let pts: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (x, y + f64::from(k) * dy)).collect();
            chart.draw_series(LineSeries::new(pts, pale.stroke_width(1))).map_err(err)?;
        }
    }
    // a thin line of the colour itself along the middle, for where nothing covers it
    chart.draw_series(LineSeries::new(points.to_vec(), mid.stroke_width(1))).map_err(err)?.label(label).legend(
        move |(x, y)| {
            EmptyElement::at((x, y))
                + Rectangle::new([(0, -3), (30, 3)], pale.filled())
                + PathElement::new(vec![(0, 0), (30, 0)], mid.stroke_width(1))
        },
    );
    Ok(())
}

/// `native_width`: see [`draw_curve`].
fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    input: &FigureInput,
    native_width: bool,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(70);
    top.titled(&input.title, (FONT, 30).into_font().style(FontStyle::Bold)).map_err(err)?;
    let areas = body.split_evenly((5, 2));
    let ok = input.start.is_finite()
        && input.duration.is_finite()
        && input.duration > input.start
        && (input.duration - input.start).is_finite();
    let (x_start, x_end) = if ok { (input.start, input.duration) } else { finite_range(0.0, 0.0) };
    for (area, panel) in areas.iter().zip(panels(input)) {
        let (y0, y1) = panel.y_fixed.unwrap_or_else(|| y_range(&panel));
        let mut chart = panel_axes(area, &panel.title, x_start..x_end, y0..y1, "t (s)", panel.y_label)?;
        // simplify each curve in (approximate) pixel space: smaller files, and it avoids a
        // plotters bitmap artifact on thick, nearly collinear segments
        let sx = 700.0 / (x_end - x_start).max(1e-9);
        let sy = 380.0 / (y1 - y0);
        // points beyond the axis (clamped huge values) are drawn at its edge: plotters'
        // pixel arithmetic overflows on coordinates far outside the range
        let (lo, hi) = (y0 - (y1 - y0), y1 + (y1 - y0));
        let mut drawn: Vec<Vec<(f64, f64)>> = Vec::new();
        for c in &panel.curves {
            let clamped: Vec<(f64, f64)> = c.points.iter().map(|&(x, y)| (x, y.clamp(lo, hi))).collect();
            let points = simplify(&clamped, sx, sy, 0.25);
            drawn.push(points.clone());
            if c.wide {
                draw_band(&mut chart, &points, c.color, native_width, &c.label)?;
            } else {
                draw_curve(&mut chart, &points, c.color, c.dashed, native_width, &c.label)?;
            }
        }
        if !panel.curves.is_empty() {
            let curves: Vec<&[(f64, f64)]> = drawn.iter().map(Vec::as_slice).collect();
            let labels: Vec<&str> = panel.curves.iter().map(|c| c.label.as_str()).collect();
            draw_legend_clear(&mut chart, &curves, &labels)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Ramer-Douglas-Peucker simplification with tolerance `eps` after scaling x by `sx`
/// and y by `sy` (iterative, no recursion).
pub fn simplify(points: &[(f64, f64)], sx: f64, sy: f64, eps: f64) -> Vec<(f64, f64)> {
    let n = points.len();
    if n < 3 {
        return points.to_vec();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (ax, ay) = (points[a].0 * sx, points[a].1 * sy);
        let (bx, by) = (points[b].0 * sx, points[b].1 * sy);
        let (dx, dy) = (bx - ax, by - ay);
        let len = (dx * dx + dy * dy).sqrt();
        let mut best = (0.0, a);
        for (i, p) in points.iter().enumerate().take(b).skip(a + 1) {
            let (px, py) = (p.0 * sx - ax, p.1 * sy - ay);
            let dist = if len > 0.0 { (px * dy - py * dx).abs() / len } else { (px * px + py * py).sqrt() };
            if dist > best.0 {
                best = (dist, i);
            }
        }
        if best.0 > eps {
            keep[best.1] = true;
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
    points.iter().zip(keep).filter(|(_, k)| *k).map(|(p, _)| *p).collect()
}

/// The figure as SVG text.
pub fn figure_svg(input: &FigureInput) -> Result<String, PlotError> {
    register_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        draw(root, input, true)?;
    }
    Ok(svg)
}

/// The figure as PNG bytes.
pub fn figure_png(input: &FigureInput) -> Result<Vec<u8>, PlotError> {
    register_fonts();
    let mut rgb = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        draw(root, input, false)?;
    }
    encode_png(&rgb, WIDTH, HEIGHT)
}

/// Encode an RGB8 buffer as PNG.
pub fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, PlotError> {
    if rgb.len() != (width as usize) * (height as usize) * 3 {
        return Err(PlotError("RGB buffer size does not match the image size".into()));
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Default);
        let mut w = enc.write_header().map_err(err)?;
        w.write_image_data(rgb).map_err(err)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::axes::{samples_in_box, tick_label};
    use super::*;

    #[test]
    fn huge_values_give_finite_axes() {
        for (lo, hi) in [(-1e308, 1e308), (f64::MAX, f64::MAX), (-f64::MAX, 0.0), (5.0, 5.0), (0.0, 1e-300)] {
            let (a, b) = finite_range(lo, hi);
            assert!(a.is_finite() && b.is_finite() && b > a && (b - a).is_finite(), "{lo} {hi}: {a} {b}");
        }
        // and such a figure is drawn (it hung before)
        let run = RunOutput {
            samples: (0..50)
                .map(|k| crate::closed_loop::Sample {
                    t: k as f64 * 0.1,
                    alpha_ref: if k < 25 { 1e308 } else { -1e308 },
                    x: [0.0; 3],
                    u: 0.0,
                    meas: [0.0; 3],
                    d: [f64::MAX; 3],
                    d_end: [f64::MAX; 3],
                    d_hat: Some([-f64::MAX, 0.0, 1e-300]),
                })
                .collect(),
            termination: crate::closed_loop::Termination::Completed,
            telemetry: Default::default(),
        };
        let input =
            FigureInput { title: "huge".into(), start: 0.0, duration: 5.0, runs: vec![(ControllerKind::PfcNdo, &run)] };
        let svg = figure_svg(&input).unwrap();
        assert!(svg.contains("e12"), "the clamped axis is labelled");
    }

    #[test]
    fn labels_count_the_curve_points_they_would_cover() {
        // a 100 px horizontal line sampled every 2 px: 50 samples, half of them in x <= 49
        let line = vec![vec![(0, 10), (100, 10)]];
        assert_eq!(samples_in_box(&line, (0, 100, 0, 20)), 50);
        assert_eq!(samples_in_box(&line, (0, 49, 0, 20)), 25);
        assert_eq!(samples_in_box(&line, (0, 100, 11, 20)), 0);
        assert_eq!(samples_in_box(&[vec![(5, 5)]], (0, 10, 0, 10)), 0, "a single point is no segment");
    }

    #[test]
    fn tick_labels_are_short() {
        let cases = [
            (10.0, "10"),
            (0.1 + 0.2, "0.3"),
            (-200.0, "-200"),
            (-0.0, "0"),
            (2.5e-7, "2.5e-7"),
            (3e-12, "3e-12"),
            (1.0 / 3.0, "0.333333333333"),
            (1e300, "1e300"),
            (-2.5e6, "-2.5e6"),
        ];
        for (v, want) in cases {
            assert_eq!(tick_label(&v, v.abs().max(1e-300)), want);
        }
        // the tick generator's rounding noise at zero
        assert_eq!(tick_label(&-5.551115123125783e-17, 0.5), "0");
        assert_eq!(tick_label(&2.5e-7, 1e-6), "2.5e-7");
    }
}
