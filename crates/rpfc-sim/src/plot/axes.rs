//! The house style every figure shares: the axes (linear and against a log frequency),
//! tick labels, curves, legends placed where they cover the fewest points, labels that
//! dodge each other, titled SVG / PNG canvases. Imports only [`super`]'s fonts, colours
//! and errors.

use plotters::coord::combinators::LogCoord;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{encode_png, err, register_fonts, PlotError, FONT};

/// A drawable axis range around `[lo, hi]`: 6 % padding, a unit range around a
/// constant, and never a span that plotters cannot handle (its tick search overflows an
/// integer, or in release never ends, on spans near f64::MAX): values are clamped to
/// ±1e12, far beyond anything the bounded scenario inputs produce.
pub(crate) fn finite_range(lo: f64, hi: f64) -> (f64, f64) {
    const BIG: f64 = 1e12;
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let (lo, hi) = (lo.clamp(-BIG, BIG), hi.clamp(-BIG, BIG));
    let span = hi - lo;
    if span < 1e-9 * (1.0 + lo.abs().max(hi.abs())) {
        let pad = 1.0_f64.max(1e-3 * lo.abs());
        return (lo - pad, hi + pad);
    }
    (lo - 0.06 * span, hi + 0.06 * span)
}

pub(crate) type Chart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// One panel's axes in the house style of every figure (paper figures and campaign
/// ECDFs): caption, margins (room on the right for the last x tick), light grid, tick
/// labels by [`tick_label`].
pub(crate) fn panel_axes<'a, DB: DrawingBackend + 'a>(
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
    let x_span = x.end - x.start;
    axes_with(area, title, x, y, x_desc, y_desc, &|v| tick_label(v, x_span))
}

/// The house-style axes with `x_label` formatting the x ticks.
pub(crate) fn axes_with<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_desc: &str,
    y_desc: &str,
    x_label: &dyn Fn(&f64) -> String,
) -> Result<Chart<'a, DB>, PlotError>
where
    DB::ErrorType: 'static,
{
    let y_span = y.end - y.start;
    house_axes(area, title, (x, y), (x_desc, y_desc), x_label, &|v| tick_label(v, y_span))
}

/// A chart over the coordinates `X`, `Y` (ranges, log ranges).
type Frame<'a, DB, X, Y> =
    ChartContext<'a, DB, Cartesian2d<<X as AsRangedCoord>::CoordDescType, <Y as AsRangedCoord>::CoordDescType>>;

/// The house style's frame of a chart over any coordinates (linear, log): caption,
/// margins (room on the right for the last x tick), label areas, light grid, the tick
/// labels by `x_label` and `y_label`. Every figure's axes are built here.
fn house_axes<'a, DB, X, Y>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    (x, y): (X, Y),
    (x_desc, y_desc): (&str, &str),
    x_label: &dyn Fn(&<X::CoordDescType as Ranged>::ValueType) -> String,
    y_label: &dyn Fn(&<Y::CoordDescType as Ranged>::ValueType) -> String,
) -> Result<Frame<'a, DB, X, Y>, PlotError>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: AsRangedCoord,
    Y: AsRangedCoord,
    X::CoordDescType: ValueFormatter<<X::CoordDescType as Ranged>::ValueType>,
    Y::CoordDescType: ValueFormatter<<Y::CoordDescType as Ranged>::ValueType>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 24))
        .margin(12)
        .margin_right(30)
        .x_label_area_size(46)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 19))
        .axis_desc_style((FONT, 20))
        .light_line_style(RGBColor(235, 235, 235))
        .x_label_formatter(x_label)
        .y_label_formatter(y_label)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Draw one labelled curve. With `native_width` (SVG) it is a 2-px line; otherwise two
/// 1-px lines one pixel apart (plotters' bitmap rasterizer draws spikes on some thick,
/// sharply turning lines).
pub(crate) fn draw_curve<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: &[(f64, f64)],
    color: RGBColor,
    dashed: bool,
    native_width: bool,
    label: &str,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let style = ShapeStyle::from(&color).stroke_width(if native_width { 2 } else { 1 });
    let (y0, y1) = (chart.y_range().start, chart.y_range().end);
    let px = chart.plotting_area().dim_in_pixel().1.max(1) as f64;
    let dy = (y1 - y0) / px;
    let passes: &[f64] = if native_width { &[0.0] } else { &[dy, 0.0] };
    for (k, &shift) in passes.iter().enumerate() {
        let pts: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (x, y + shift)).collect();
        let series = if dashed {
            chart.draw_series(DashedLineSeries::new(pts, 8, 5, style)).map_err(err)?
        } else {
            chart.draw_series(LineSeries::new(pts, style)).map_err(err)?
        };
        if k + 1 == passes.len() {
            // the legend's sample drawn as the curve is: solid, or dashed (8 on, 5 off)
            series.label(label).legend(move |(x, y)| {
                let dashes = if dashed { [(0, 8), (13, 21), (26, 30)] } else { [(0, 30), (0, 0), (0, 0)] };
                let dash = |(a, b): (i32, i32)| PathElement::new(vec![(a, 0), (b, 0)], color.stroke_width(2));
                EmptyElement::at((x, y)) + dash(dashes[0]) + dash(dashes[1]) + dash(dashes[2])
            });
        }
    }
    Ok(())
}

/// The legend box of a panel.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .legend_area_size(40)
        .label_font((FONT, 19))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .draw()
        .map_err(err)
}

/// How many points of the polylines `px` (pixels; each segment sampled every 2 px) fall
/// in the box `(x0, x1, y0, y1)` (pixels, bounds included): how much of the curves a
/// label or legend there would cover.
pub(crate) fn samples_in_box(px: &[Vec<(i32, i32)>], (x0, x1, y0, y1): (i32, i32, i32, i32)) -> usize {
    let inside = |x: f64, y: f64| x >= f64::from(x0) && x <= f64::from(x1) && y >= f64::from(y0) && y <= f64::from(y1);
    let mut n = 0;
    for s in px.iter().flat_map(|c| c.windows(2)) {
        let (a, b) = ((f64::from(s[0].0), f64::from(s[0].1)), (f64::from(s[1].0), f64::from(s[1].1)));
        let k = (((b.0 - a.0).abs() + (b.1 - a.1).abs()) / 2.0).ceil().clamp(1.0, 4000.0) as usize;
        n += (0..k)
            .filter(|i| {
                let t = *i as f64 / k as f64;
                inside(a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
            })
            .count();
    }
    n
}

/// The legend box of a panel where it covers the fewest points of the `curves` (their
/// segments sampled every 2 px): the first of the four corners, then the edges' middles,
/// that covers none, else the one covering the fewest. `labels`: the legend's lines (for
/// its size, as plotters lays it out: 10 px margins, a 40 px sample area).
pub(crate) fn draw_legend_clear<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    curves: &[&[(f64, f64)]],
    labels: &[&str],
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let font = TextStyle::from((FONT, 19).into_font());
    let area = chart.plotting_area();
    let mut text_w = 0;
    for l in labels {
        text_w = text_w.max(area.estimate_text_size(l, &font).map_err(err)?.0 as i32);
    }
    let line_h = (f64::from(area.estimate_text_size("Ag", &font).map_err(err)?.1) * 1.25).ceil() as i32;
    let (w, h) = (text_w + 40 + 20, line_h * labels.len() as i32 + 20);
    let (xr, yr) = area.get_pixel_range();
    let (aw, ah) = (xr.end - xr.start, yr.end - yr.start);
    let px: Vec<Vec<(i32, i32)>> = curves
        .iter()
        .map(|c| c.iter().map(|p| chart.backend_coord(p)).map(|(x, y)| (x - xr.start, y - yr.start)).collect())
        .collect();
    let covered = |x0: i32, y0: i32| samples_in_box(&px, (x0, x0 + w, y0, y0 + h));
    let (l, c, r) = (5, (aw - w) / 2, aw - w - 5);
    let (t, m, b) = (5, (ah - h) / 2, ah - h - 5);
    let spots = [(r, t), (l, t), (r, b), (l, b), (c, t), (c, b), (l, m), (r, m)];
    let mut best = (usize::MAX, spots[0]);
    for &(x, y) in &spots {
        let n = covered(x, y);
        if n < best.0 {
            best = (n, (x, y));
        }
        if n == 0 {
            break;
        }
    }
    draw_legend(chart, SeriesLabelPosition::Coordinate(best.1 .0, best.1 .1))
}

/// An axis tick as a reader writes it: `10`, `0.5`, `-200`, `2.5e-7`, `1e300` (not
/// `10.0`, `0.30000000000000004` or `-0.0000000000000000555`): a value within 1e-9 of
/// the axis span of zero is zero (the tick generator's rounding noise), others are
/// rounded to 12 significant digits, then written in the shortest form, in exponent form
/// below 1e-4 and from 1e6 in magnitude.
pub(crate) fn tick_label(v: &f64, span: f64) -> String {
    if v.abs() <= 1e-9 * span.abs() {
        return "0".into();
    }
    let r: f64 = format!("{v:.11e}").parse().unwrap_or(*v);
    if r == 0.0 {
        "0".into()
    } else if r.abs() < 1e-4 || r.abs() >= 1e6 {
        format!("{r:e}")
    } else {
        format!("{r}")
    }
}

pub(crate) fn svg_of(
    size: (u32, u32),
    f: impl FnOnce(DrawingArea<SVGBackend, Shift>) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    register_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        f(root)?;
    }
    Ok(svg)
}

pub(crate) fn png_of(
    size: (u32, u32),
    f: impl FnOnce(DrawingArea<BitMapBackend, Shift>) -> Result<(), PlotError>,
) -> Result<Vec<u8>, PlotError> {
    register_fonts();
    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        f(root)?;
    }
    encode_png(&rgb, size.0, size.1)
}

/// A label at a marker: to its right, or to its left when the marker is in the right
/// part of the axis (`right_side`), so that it stays inside the figure.
pub(crate) fn label_style(right_side: bool) -> TextStyle<'static> {
    let anchor = if right_side { HPos::Right } else { HPos::Left };
    TextStyle::from((FONT, 19).into_font()).pos(Pos::new(anchor, VPos::Bottom))
}

/// The parts of a polyline inside the box `[x0, x1] x [y0, y1]` (Liang-Barsky clipping
/// of each segment): plotters draws points outside its axes at the edge.
pub(crate) fn clip_polyline(points: &[(f64, f64)], x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![];
    let mut current: Vec<(f64, f64)> = vec![];
    for w in points.windows(2) {
        let ((ax, ay), (bx, by)) = (w[0], w[1]);
        let (dx, dy) = (bx - ax, by - ay);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        let mut visible = true;
        for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
            if p == 0.0 {
                visible &= q >= 0.0;
            } else if p < 0.0 {
                t0 = t0.max(q / p);
            } else {
                t1 = t1.min(q / p);
            }
        }
        if !visible || t0 > t1 {
            if current.len() > 1 {
                out.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        if t0 > 0.0 && current.len() > 1 {
            out.push(std::mem::take(&mut current));
        }
        if current.is_empty() || t0 > 0.0 {
            current.clear();
            current.push((ax + t0 * dx, ay + t0 * dy));
        }
        current.push((ax + t1 * dx, ay + t1 * dy));
        if t1 < 1.0 {
            out.push(std::mem::take(&mut current));
        }
    }
    if current.len() > 1 {
        out.push(current);
    }
    out
}

pub(crate) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    line: &str,
) -> Result<DrawingArea<DB, Shift>, PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(100);
    top.draw(&Text::new(title.to_string(), (20, 14), (FONT, 28).into_font().style(FontStyle::Bold))).map_err(err)?;
    top.draw(&Text::new(line.to_string(), (20, 56), (FONT, 22))).map_err(err)?;
    Ok(body)
}

/// A pixel box `[x0, x1] x [y0, y1]` (backend coordinates).
pub(crate) type PxBox = (i32, i32, i32, i32);

/// Where a label goes around its point: `(dx, dy)` from the point (px) and the anchor.
const AROUND: [(i32, i32, HPos, VPos); 4] = [
    (-10, -8, HPos::Right, VPos::Bottom),
    (10, -8, HPos::Left, VPos::Bottom),
    (-10, 8, HPos::Right, VPos::Top),
    (10, 8, HPos::Left, VPos::Top),
];

/// Draw `text` next to the data point `at`, on the first of `order` (indices into
/// [`AROUND`]: 0 above left, 1 above right, 2 below left, 3 below right; then the same
/// sides five times farther) whose box stays inside the plotting area, clear of the
/// `curves` (polylines in data coordinates, their segments sampled every 2 px) and of the boxes already
/// `taken`; when none is clear, the one inside covering the least (another label counts
/// most). The box drawn is added to `taken`.
pub(crate) fn place_label<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    at: (f64, f64),
    text: &str,
    curves: &[Vec<(f64, f64)>],
    order: &[usize],
    taken: &mut Vec<PxBox>,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let font = (FONT, 19).into_font();
    let (w, h) = chart.plotting_area().estimate_text_size(text, &TextStyle::from(font.clone())).map_err(err)?;
    let (w, h) = (w as i32, h as i32);
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let p = chart.backend_coord(&at);
    // each side of `order` near the point, then the same sides farther away
    let far = |k: usize| -> (i32, i32, HPos, VPos) {
        let (dx, dy, hp, vp) = AROUND[k % 4];
        if k >= 4 {
            (dx, dy * 5, hp, vp)
        } else {
            (dx, dy, hp, vp)
        }
    };
    let boxed = |k: usize| -> PxBox {
        let (dx, dy, hp, vp) = far(k);
        let x0 = if matches!(hp, HPos::Right) { p.0 + dx - w } else { p.0 + dx };
        let y0 = if matches!(vp, VPos::Bottom) { p.1 + dy - h } else { p.1 + dy };
        (x0, x0 + w, y0, y0 + h)
    };
    let inside = |b: &PxBox| b.0 >= xr.start && b.1 <= xr.end && b.2 >= yr.start && b.3 <= yr.end;
    let px: Vec<Vec<(i32, i32)>> = curves.iter().map(|c| c.iter().map(|p| chart.backend_coord(p)).collect()).collect();
    // the curve samples under the box, and a large penalty for covering another label
    let cost = |b: &PxBox| -> usize {
        samples_in_box(&px, (b.0 - 3, b.1 + 3, b.2 - 3, b.3 + 3))
            + 100_000 * taken.iter().filter(|t| b.0 < t.1 && t.0 < b.1 && b.2 < t.3 && t.2 < b.3).count()
    };
    let candidates: Vec<usize> = order.iter().copied().chain(order.iter().map(|k| k + 4)).collect();
    let mut best: Option<(usize, usize)> = None;
    for &k in &candidates {
        let b = boxed(k);
        if !inside(&b) {
            continue;
        }
        let c = cost(&b);
        if best.is_none_or(|(bc, _)| c < bc) {
            best = Some((c, k));
        }
        if c == 0 {
            break;
        }
    }
    let k = best.map_or(order[0], |(_, k)| k);
    let (dx, dy, hp, vp) = far(k);
    taken.push(boxed(k));
    let style = TextStyle::from(font).pos(Pos::new(hp, vp));
    chart.draw_series([EmptyElement::at(at) + Text::new(text.to_string(), (dx, dy), style)]).map_err(err)?;
    Ok(())
}

/// A chart against `omega` (log axis, rad/s) in the house style: caption, mesh, tick
/// labels (the Bode and sensitivity figures).
pub(crate) fn frequency_axes<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    (w0, w1): (f64, f64),
    (lo, hi): (f64, f64),
) -> Result<ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, RangedCoordf64>>, PlotError>
where
    DB::ErrorType: 'static,
{
    let span = hi - lo;
    house_axes(area, title, ((w0..w1).log_scale(), lo..hi), ("omega (rad/s)", y_desc), &|v| tick_label(v, *v), &|v| {
        tick_label(v, span)
    })
}
