//! Figures of `rpfc margins`, in the house style of [`crate::plot`] (embedded DejaVu
//! Sans, text at least 19 px, light grid, each controller in its colour), as SVG and PNG:
//!
//! * **Bode** (`bode.svg/png`): `|L|` (dB) and the unwrapped phase (deg) against `ω`
//!   (log axis, 0.1 rad/s to Nyquist); 0 dB and -180 deg (mod 360) lines; every gain
//!   crossing marked on both panels with its phase margin drawn on the phase plot, every
//!   phase crossing marked on both panels with its gain margin drawn on the magnitude
//!   plot as the segment from the curve to 0 dB (a crossing at `ω = 0` is marked at the
//!   left edge); labels placed clear of the curve and inside the axes.
//! * **Nichols** (`nichols.svg/png`): dB against phase, with the classical exclusion
//!   region (within 6 dB and 45 deg of each critical point -180 + 360 k deg, 0 dB)
//!   shaded and the crossings marked.
//! * **Nyquist** (`nyquist.svg/png`): `L(e^{jω dt})` for `ω` from 0.1 rad/s to Nyquist
//!   (solid) and its mirror image, negative frequencies (dashed), near the critical
//!   point -1 (the low-frequency part lies far outside); unit circle; the disk of the
//!   balanced disk margin (the critical points `-1/f` of the perturbations it covers:
//!   real axis from `-(2+α)/(2-α)` to `-(2-α)/(2+α)`); the phase crossings marked.
//! * **Sweep** (`margins.svg/png`): the margins against alpha, one curve per
//!   controller, each point the worst case over the corners at that alpha.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::{
    clip_polyline, draw_curve, draw_legend, finite_range, frequency_axes, label_style, panel_axes, place_label, png_of,
    svg_of, titled,
};
use super::{color, err, PlotError, FONT};
use crate::analysis::files::unwrapped_phase;
use crate::analysis::statespace::{Response, C64};
use crate::analysis::Margins;
use crate::controllers::ControllerKind;

/// Size of the Bode figure (px).
pub const BODE_SIZE: (u32, u32) = (1400, 1100);
/// Size of the Nichols and Nyquist figures (px).
pub const PLANE_SIZE: (u32, u32) = (1200, 1000);
/// Size of the sweep figure (px).
pub const SWEEP_SIZE: (u32, u32) = (1600, 1000);

const GREY: RGBColor = RGBColor(150, 150, 150);
const MARK: RGBColor = RGBColor(0, 0, 0);
const SHADE: RGBColor = RGBColor(255, 200, 200);

/// One loop's figure input.
pub struct LoopFigure<'a> {
    /// Title (scenario, controller, alpha).
    pub title: String,
    /// The controller (its colour).
    pub controller: ControllerKind,
    /// The frequency response (its `freq.csv` part is drawn).
    pub response: &'a Response,
    /// The margins (marked).
    pub margins: &'a Margins,
}

/// The summary line under a loop figure's title.
fn margins_line(m: &Margins) -> String {
    let f = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    format!(
        "GM {} / {} dB   PM {} deg   DM {} ms   disk alpha {}",
        f(m.gain_margin.lower_db, 2),
        f(m.gain_margin.upper_db, 2),
        f(m.phase_margin.deg, 2),
        f(m.delay_margin.s.map(|s| s * 1e3), 2),
        f(m.disk_margin.alpha, 3)
    )
}

/// The points `(ω, |L| dB, phase deg)` of the drawn response.
fn bode_points(resp: &Response) -> Vec<(f64, f64, f64)> {
    let (om, vals) = resp.output();
    let phase = unwrapped_phase(vals);
    om.iter()
        .zip(vals)
        .zip(phase)
        .filter_map(|((w, v), p)| Some((*w, 20.0 * (*v)?.norm().log10(), p?)))
        .filter(|(_, m, p): &(f64, f64, f64)| m.is_finite() && p.is_finite())
        .collect()
}

/// The phase (unwrapped like the drawn curve) nearest frequency `w`.
fn phase_near(points: &[(f64, f64, f64)], w: f64) -> Option<f64> {
    points.iter().min_by(|a, b| (a.0 - w).abs().total_cmp(&(b.0 - w).abs())).map(|p| p.2)
}

/// The Bode figure. Magnitude: the 0 dB line; at every phase crossing the gain margin
/// drawn as a solid segment from the curve to 0 dB (GM = -|L| dB there: a curve above
/// 0 dB gives a negative GM) and labelled beside it. Phase: the -180 deg (mod 360)
/// lines; every phase crossing marked where the curve meets the line; at every gain
/// crossing the phase margin drawn as a segment from the line to the curve. Dashed
/// verticals through both panels mark the gain crossings (black) and the phase
/// crossings (grey). Labels are placed where they clear the curve and stay inside.
fn draw_bode<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &LoopFigure) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(&root, &f.title, &margins_line(f.margins))?;
    let (upper, lower) = body.split_vertically(body.dim_in_pixel().1 / 2);
    let pts = bode_points(f.response);
    let (om, _) = f.response.output();
    let (w0, w1) = (om.first().copied().unwrap_or(0.1), om.last().copied().unwrap_or(1.0));
    let col = color(f.controller);
    let style = ShapeStyle::from(&col).stroke_width(2);
    let m = f.margins;
    let at_w = |w: f64| if w < w0 { "at omega = 0".to_string() } else { format!("at {w:.1} rad/s") };
    for (panel, area) in [(0, &upper), (1, &lower)] {
        let values: Vec<f64> = pts.iter().map(|p| if panel == 0 { p.1 } else { p.2 }).collect();
        let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        let (lo, hi) = if panel == 0 {
            finite_range(lo.min(-10.0), hi.max(10.0))
        } else {
            finite_range(lo.min(-190.0), hi.max(-170.0))
        };
        let (title, y_desc) = if panel == 0 { ("Magnitude", "|L| (dB)") } else { ("Phase", "phase of L (deg)") };
        let mut chart = frequency_axes(area, title, y_desc, (w0, w1), (lo, hi))?;
        // reference lines: 0 dB, or -180 + 360 k
        let refs: Vec<f64> = if panel == 0 {
            vec![0.0]
        } else {
            let k0 = ((lo + 180.0) / 360.0).ceil() as i64;
            let k1 = ((hi + 180.0) / 360.0).floor() as i64;
            (k0..=k1).map(|k| -180.0 + 360.0 * k as f64).collect()
        };
        for r in &refs {
            chart.draw_series(DashedLineSeries::new([(w0, *r), (w1, *r)], 8, 5, GREY.stroke_width(2))).map_err(err)?;
        }
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, if panel == 0 { p.1 } else { p.2 })).collect();
        chart.draw_series(LineSeries::new(line.clone(), style)).map_err(err)?;
        let mut taken = Vec::new();
        // what labels keep clear of: the curve, and the margin segments and markers
        let mut avoid = vec![line.clone()];
        let mut segment = |a: (f64, f64), b: (f64, f64)| avoid.push(vec![a, b]);
        if panel == 0 {
            for c in &m.crossings.phase {
                let w = c.frequency_rad_s.clamp(w0, w1);
                segment((w, (-c.gain_margin_db).clamp(lo, hi)), (w, 0.0));
            }
        } else {
            for c in &m.crossings.gain {
                let w = c.frequency_rad_s.clamp(w0, w1);
                if let Some(p) = phase_near(&pts, w)
                    && let Some(r) = refs.iter().copied().min_by(|a, b| (a - p).abs().total_cmp(&(b - p).abs()))
                {
                    segment((w, r), (w, p));
                }
            }
        }
        // the crossings' verticals first (labels go over them)
        for c in &m.crossings.gain {
            let w = c.frequency_rad_s.clamp(w0, w1);
            chart.draw_series(DashedLineSeries::new([(w, lo), (w, hi)], 4, 4, MARK.stroke_width(1))).map_err(err)?;
        }
        for c in &m.crossings.phase {
            let w = c.frequency_rad_s.clamp(w0, w1);
            chart.draw_series(DashedLineSeries::new([(w, lo), (w, hi)], 4, 4, GREY.stroke_width(1))).map_err(err)?;
        }
        if panel == 0 {
            for c in &m.crossings.phase {
                let w = c.frequency_rad_s.clamp(w0, w1);
                let y = (-c.gain_margin_db).clamp(lo, hi);
                // the margin: from |L| at the crossing to 0 dB
                chart.draw_series(LineSeries::new([(w, y), (w, 0.0)], MARK.stroke_width(3))).map_err(err)?;
                chart.draw_series([Circle::new((w, y), 6, MARK.filled())]).map_err(err)?;
                // the frequency is on the phase plot's mark of the same crossing
                let text = format!("GM {:+.1} dB", c.gain_margin_db);
                // at the segment's 0 dB end, on the side of the line the curve leaves
                // free there: above it when the curve is below (GM > 0), else below
                let order: &[usize] = if c.gain_margin_db > 0.0 { &[0, 1, 2, 3] } else { &[2, 3, 0, 1] };
                place_label(&mut chart, (w, 0.0), &text, &avoid, order, &mut taken)?;
            }
            for c in &m.crossings.gain {
                let w = c.frequency_rad_s.clamp(w0, w1);
                chart.draw_series([Circle::new((w, 0.0), 5, MARK.filled())]).map_err(err)?;
            }
        } else {
            for c in &m.crossings.gain {
                let w = c.frequency_rad_s.clamp(w0, w1);
                if let Some(p) = phase_near(&pts, w) {
                    // the margin: from the nearest -180 + 360 k line to the curve
                    let r = refs.iter().copied().min_by(|a, b| (a - p).abs().total_cmp(&(b - p).abs()));
                    if let Some(r) = r {
                        chart.draw_series(LineSeries::new([(w, r), (w, p)], MARK.stroke_width(3))).map_err(err)?;
                    }
                    chart.draw_series([Circle::new((w, p), 6, MARK.filled())]).map_err(err)?;
                    let text = format!("PM {:.1} deg {}", c.phase_margin_deg, at_w(c.frequency_rad_s));
                    place_label(&mut chart, (w, p), &text, &avoid, &[0, 1, 2, 3], &mut taken)?;
                }
            }
            for c in &m.crossings.phase {
                let w = c.frequency_rad_s.clamp(w0, w1);
                if let Some(p) = phase_near(&pts, w) {
                    chart.draw_series([Circle::new((w, p), 6, GREY.filled())]).map_err(err)?;
                    chart.draw_series([Circle::new((w, p), 6, MARK.stroke_width(1))]).map_err(err)?;
                    let text = format!("phase crossing {}", at_w(c.frequency_rad_s));
                    place_label(&mut chart, (w, p), &text, &avoid, &[2, 3, 0, 1], &mut taken)?;
                }
            }
        }
    }
    root.present().map_err(err)
}

fn draw_nichols<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &LoopFigure, native: bool) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(&root, &f.title, &margins_line(f.margins))?;
    let pts = bode_points(f.response);
    let (mut x0, mut x1, mut y0, mut y1) = (-225.0_f64, -135.0_f64, -10.0_f64, 10.0_f64);
    for p in &pts {
        (x0, x1, y0, y1) = (x0.min(p.2), x1.max(p.2), y0.min(p.1), y1.max(p.1));
    }
    let (x0, x1) = finite_range(x0, x1);
    let (y0, y1) = finite_range(y0, y1);
    let mut chart = panel_axes(
        &body,
        "Nichols chart (exclusion region: 6 dB, 45 deg)",
        x0..x1,
        y0..y1,
        "phase of L (deg)",
        "|L| (dB)",
    )?;
    let k0 = ((x0 + 180.0) / 360.0).floor() as i64;
    let k1 = ((x1 + 180.0) / 360.0).ceil() as i64;
    for k in k0..=k1 {
        let c = -180.0 + 360.0 * k as f64;
        if c + 45.0 < x0 || c - 45.0 > x1 {
            continue;
        }
        let rect = Rectangle::new(
            [((c - 45.0).max(x0), -6.0_f64.max(y0)), ((c + 45.0).min(x1), 6.0_f64.min(y1))],
            SHADE.mix(0.6).filled(),
        );
        chart.draw_series([rect]).map_err(err)?;
        if c >= x0 && c <= x1 {
            chart.draw_series([Cross::new((c, 0.0), 8, MARK.stroke_width(2))]).map_err(err)?;
        }
    }
    let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.2, p.1)).collect();
    draw_curve(&mut chart, &line, color(f.controller), false, native, f.controller.label())?;
    for c in &f.margins.crossings.gain {
        if let Some(p) = phase_near(&pts, c.frequency_rad_s) {
            chart.draw_series([Circle::new((p, 0.0), 6, MARK.filled())]).map_err(err)?;
            let text = format!("PM {:.1} deg", c.phase_margin_deg);
            chart.draw_series([Text::new(text, (p, 0.0), label_style(p > (x0 + x1) / 2.0))]).map_err(err)?;
        }
    }
    for c in &f.margins.crossings.phase {
        if let Some(p) = phase_near(&pts, c.frequency_rad_s) {
            let y = (-c.gain_margin_db).clamp(y0, y1);
            chart.draw_series([Circle::new((p, y), 6, MARK.filled())]).map_err(err)?;
            let text = format!("GM {:+.1} dB", c.gain_margin_db);
            chart.draw_series([Text::new(text, (p, y), label_style(p > (x0 + x1) / 2.0))]).map_err(err)?;
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(err)
}

/// The visible window of the Nyquist plot.
const NYQUIST_VIEW: ([f64; 2], [f64; 2]) = ([-4.0, 2.0], [-3.0, 3.0]);

fn draw_nyquist<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &LoopFigure, native: bool) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(&root, &f.title, &margins_line(f.margins))?;
    let ([x0, x1], [y0, y1]) = NYQUIST_VIEW;
    let mut chart =
        panel_axes(&body, "Nyquist plot near -1 (dashed: negative frequencies)", x0..x1, y0..y1, "Re L", "Im L")?;
    // the disk of the balanced disk margin
    if let Some(a) = f.margins.disk_margin.alpha.filter(|a| *a > 0.0 && *a < 2.0) {
        let (l, r) = (-(2.0 + a) / (2.0 - a), -(2.0 - a) / (2.0 + a));
        let (c, rad) = (0.5 * (l + r), 0.5 * (r - l));
        let disk: Vec<(f64, f64)> = (0..=180)
            .map(|i| {
                let t = i as f64 / 180.0 * std::f64::consts::TAU;
                (c + rad * t.cos(), (rad * t.sin()).clamp(y0, y1))
            })
            .collect();
        chart.draw_series([Polygon::new(disk, SHADE.mix(0.6).filled())]).map_err(err)?;
    }
    let circle: Vec<(f64, f64)> = (0..=360)
        .map(|i| {
            let t = i as f64 / 360.0 * std::f64::consts::TAU;
            (t.cos(), t.sin())
        })
        .collect();
    chart.draw_series(LineSeries::new(circle, GREY.stroke_width(1))).map_err(err)?;
    chart.draw_series([Cross::new((-1.0, 0.0), 8, MARK.stroke_width(2))]).map_err(err)?;
    let (_, vals) = f.response.output();
    let pos: Vec<(f64, f64)> =
        vals.iter().flatten().filter(|v| v.re.is_finite() && v.im.is_finite()).map(|v: &C64| (v.re, v.im)).collect();
    let neg: Vec<(f64, f64)> = pos.iter().map(|&(x, y)| (x, -y)).collect();
    let col = color(f.controller);
    for (points, dashed) in [(&pos, false), (&neg, true)] {
        let label = if dashed {
            format!("{} (negative frequencies)", f.controller.label())
        } else {
            f.controller.label().to_string()
        };
        for (i, part) in clip_polyline(points, x0, x1, y0, y1).iter().enumerate() {
            draw_curve(&mut chart, part, col, dashed, native, if i == 0 { &label } else { "" })?;
        }
    }
    for c in &f.margins.crossings.phase {
        let x = -(10f64.powf(-c.gain_margin_db / 20.0));
        if x >= x0 && x <= x1 {
            chart.draw_series([Circle::new((x, 0.0), 6, MARK.filled())]).map_err(err)?;
            let text = format!("GM {:+.1} dB", c.gain_margin_db);
            chart.draw_series([Text::new(text, (x, 0.15), label_style(x > (x0 + x1) / 2.0))]).map_err(err)?;
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(err)
}

/// The Bode figure as SVG.
pub fn bode_svg(f: &LoopFigure) -> Result<String, PlotError> {
    svg_of(BODE_SIZE, |r| draw_bode(r, f))
}
/// The Bode figure as PNG.
pub fn bode_png(f: &LoopFigure) -> Result<Vec<u8>, PlotError> {
    png_of(BODE_SIZE, |r| draw_bode(r, f))
}
/// The Nichols chart as SVG.
pub fn nichols_svg(f: &LoopFigure) -> Result<String, PlotError> {
    svg_of(PLANE_SIZE, |r| draw_nichols(r, f, true))
}
/// The Nichols chart as PNG.
pub fn nichols_png(f: &LoopFigure) -> Result<Vec<u8>, PlotError> {
    png_of(PLANE_SIZE, |r| draw_nichols(r, f, false))
}
/// The Nyquist plot as SVG.
pub fn nyquist_svg(f: &LoopFigure) -> Result<String, PlotError> {
    svg_of(PLANE_SIZE, |r| draw_nyquist(r, f, true))
}
/// The Nyquist plot as PNG.
pub fn nyquist_png(f: &LoopFigure) -> Result<Vec<u8>, PlotError> {
    png_of(PLANE_SIZE, |r| draw_nyquist(r, f, false))
}

/// The panels of the sweep figure: title, unit scale, value, "worst" is the largest, the
/// requirement line (from a row: the control period is the scenario's) and its label.
type SweepPanel =
    (&'static str, &'static str, fn(&Margins) -> Option<f64>, bool, Option<(fn(&Margins) -> f64, &'static str)>);

/// The classical requirement drawn on the sweep: 6 dB each way, 45 deg, one control
/// period of delay (the rule the report states).
const SWEEP_PANELS: [SweepPanel; 6] = [
    ("Lower gain margin", "dB", |m| m.gain_margin.lower_db, true, Some((|_| -6.0, "required: -6 dB or below"))),
    ("Upper gain margin", "dB", |m| m.gain_margin.upper_db, false, Some((|_| 6.0, "required: 6 dB or above"))),
    ("Phase margin", "deg", |m| m.phase_margin.deg, false, Some((|_| 45.0, "required: 45 deg or above"))),
    (
        "Delay margin",
        "ms",
        |m| m.delay_margin.s.map(|s| s * 1e3),
        false,
        Some((|m| m.dt * 1e3, "required: one control period")),
    ),
    ("Disk margin alpha", "-", |m| m.disk_margin.alpha, false, None),
    ("Disk phase margin", "deg", |m| m.disk_margin.phase_deg, false, None),
];

/// The grey of the requirement lines.
const REQUIRED: RGBColor = RGBColor(90, 90, 90);

/// Per controller, per alpha, the worst value of `panel` over the stable cases.
fn worst_series(rows: &[Margins], kind: ControllerKind, panel: &SweepPanel) -> Vec<(f64, f64)> {
    let mut alphas: Vec<f64> = rows.iter().filter(|m| m.controller == kind.name()).map(|m| m.alpha).collect();
    alphas.sort_by(f64::total_cmp);
    alphas.dedup();
    alphas
        .into_iter()
        .filter_map(|a| {
            let vals = rows
                .iter()
                .filter(|m| m.controller == kind.name() && m.alpha == a && m.stable == Some(true))
                .filter_map(panel.2);
            let v = if panel.3 { vals.reduce(f64::max) } else { vals.reduce(f64::min) };
            v.filter(|v| v.is_finite()).map(|v| (a, v))
        })
        .collect()
}

fn draw_sweep<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    rows: &[Margins],
    native: bool,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let body = titled(
        &root,
        title,
        "each point: the worst case over the plants at that alpha (stable linear loops only); dashed: the requirement",
    )?;
    let kinds: Vec<ControllerKind> =
        ControllerKind::ALL.into_iter().filter(|k| rows.iter().any(|m| m.controller == k.name())).collect();
    // one legend for the six panels, in the header's right corner, off the data
    let (width, _) = root.dim_in_pixel();
    let legend_font = (FONT, 20).into_font();
    let mut x = width as i32 - 20;
    for k in kinds.iter().rev() {
        let (w, _) = root.estimate_text_size(k.label(), &TextStyle::from(legend_font.clone())).map_err(err)?;
        x -= w as i32 + 44;
        let y = 24;
        root.draw(&PathElement::new(vec![(x, y), (x + 30, y)], color(*k).stroke_width(3))).map_err(err)?;
        root.draw(&Circle::new((x + 15, y), 4, color(*k).filled())).map_err(err)?;
        root.draw(&Text::new(k.label(), (x + 36, y - 11), legend_font.clone())).map_err(err)?;
    }
    let (a0, a1) =
        rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| (lo.min(m.alpha), hi.max(m.alpha)));
    let (a0, a1) = finite_range(a0, a1);
    for (area, panel) in body.split_evenly((2, 3)).iter().zip(&SWEEP_PANELS) {
        let series: Vec<(ControllerKind, Vec<(f64, f64)>)> =
            kinds.iter().map(|&k| (k, worst_series(rows, k, panel))).collect();
        let (lo, hi) = series
            .iter()
            .flat_map(|(_, s)| s.iter().map(|p| p.1))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let required = panel.4.and_then(|(f, label)| rows.first().map(|m| (f(m), label)));
        // the requirement inside the axes, with room above and below the data
        let (lo, hi) = match required {
            Some((r, _)) if lo.is_finite() => (lo.min(r), hi.max(r)),
            Some((r, _)) => (r, r),
            None => (lo, hi),
        };
        let (y0, y1) = if lo.is_finite() {
            let pad = 0.08 * (hi - lo).max(1e-9);
            finite_range(lo - pad, hi + pad)
        } else {
            (0.0, 1.0)
        };
        let mut chart = panel_axes(area, panel.0, a0..a1, y0..y1, "alpha command (deg)", panel.1)?;
        if let Some((r, label)) = required {
            chart
                .draw_series(DashedLineSeries::new([(a0, r), (a1, r)], 10, 6, REQUIRED.stroke_width(2)))
                .map_err(err)?;
            let points: Vec<Vec<(f64, f64)>> = series.iter().map(|(_, s)| s.clone()).collect();
            let mut taken = Vec::new();
            // at the left end of the line, above or below it, where no curve passes
            let text = if panel.0 == "Delay margin" { format!("{label} ({r:.1} ms)") } else { label.to_string() };
            place_label(&mut chart, (a0, r), &text, &points, &[1, 3], &mut taken)?;
        }
        for (k, s) in &series {
            draw_curve(&mut chart, s, color(*k), false, native, k.label())?;
            chart.draw_series(s.iter().map(|&p| Circle::new(p, 4, color(*k).filled()))).map_err(err)?;
        }
    }
    root.present().map_err(err)
}

/// The sweep figure as SVG.
pub fn sweep_svg(title: &str, rows: &[Margins]) -> Result<String, PlotError> {
    svg_of(SWEEP_SIZE, |r| draw_sweep(r, title, rows, true))
}
/// The sweep figure as PNG.
pub fn sweep_png(title: &str, rows: &[Margins]) -> Result<Vec<u8>, PlotError> {
    png_of(SWEEP_SIZE, |r| draw_sweep(r, title, rows, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping() {
        // a segment through the box, one inside, one leaving, one outside
        let parts = clip_polyline(&[(-2.0, 0.0), (0.5, 0.0), (0.5, 0.5), (3.0, 0.5), (4.0, 4.0)], -1.0, 1.0, -1.0, 1.0);
        assert_eq!(parts, vec![vec![(-1.0, 0.0), (0.5, 0.0), (0.5, 0.5), (1.0, 0.5)]]);
        let parts =
            clip_polyline(&[(-3.0, 0.0), (3.0, 0.0), (3.0, 3.0), (0.0, 0.5), (0.0, -3.0)], -1.0, 1.0, -1.0, 1.0);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0], vec![(-1.0, 0.0), (1.0, 0.0)]);
        assert_eq!(parts[1].last(), Some(&(0.0, -1.0)));
    }
}
