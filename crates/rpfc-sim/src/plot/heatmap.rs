//! Heatmaps of a flight envelope (`rpfc envelope`): one figure per metric, one panel per
//! controller, Mach on x and altitude on y, each grid point a cell coloured by the
//! metric's value, its value written in it. Each panel has its own colour scale, shown
//! as a bar under it (one controller's range does not flatten the others'); the good end
//! is the same colour on every heatmap (yellow: small IAE, large margins), and the bar
//! says which end is better. Marks: a black **X** over a point where some run
//! diverged, a magenta frame and "no trim" where the steady fin of a command level is
//! beyond the servo position limit, grey where there is no value (every run diverged, or
//! a shard that does not hold the point). In the house style of [`crate::plot`]
//! (embedded DejaVu Sans, SVG and PNG).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::axes::tick_label;
use super::{color, encode_png, err, register_fonts, PlotError, FONT};
use crate::controllers::ControllerKind;

/// One grid point of one controller's panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// The value (`None`: grey).
    pub value: Option<f64>,
    /// Some run diverged here (an X).
    pub diverged: bool,
    /// The trim is infeasible here (a frame).
    pub no_trim: bool,
    /// The point fails (`--margins`: a command level linearly unstable or without an
    /// operating point; or some of its runs limit-cycle): a red corner triangle and "FAIL".
    pub failing: bool,
}

/// A heatmap figure: the grid, the cells of each controller (`cells[c][im * n_alt + ia]`,
/// `None` for a point not held).
#[derive(Debug, Clone)]
pub struct Heatmap<'a> {
    /// Title.
    pub title: String,
    /// What the colour shows (with its unit).
    pub label: String,
    /// Mach values (x).
    pub mach: &'a [f64],
    /// Altitudes (m, y).
    pub altitude: &'a [f64],
    /// Per controller, its cells.
    pub panels: Vec<(ControllerKind, Vec<Option<Cell>>)>,
    /// Explain the "FAIL" mark in the key (envelopes with margins).
    pub failing_key: bool,
    /// Larger values are better (margins); else smaller ones are (IAE, offsets). The
    /// better end is drawn yellow.
    pub higher_is_better: bool,
    /// The factor from the stored value to the one shown (1e3: seconds shown in ms).
    pub scale: f64,
}

const GREY: RGBColor = RGBColor(200, 200, 200);
const FRAME: RGBColor = RGBColor(220, 0, 160);
const FAIL: RGBColor = RGBColor(230, 20, 20);
const VIRIDIS: [(f64, f64, f64); 5] =
    [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];

/// The colour of `t` in [0, 1] (viridis, piecewise linear through 5 stops).
pub fn colormap(t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round().clamp(0.0, 255.0) as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A panel's colour scale: the smallest and largest finite value it shows, widened
/// about its middle to at least [`MIN_RELATIVE_SPAN`] of the larger magnitude (so that
/// values equal within a few per cent look alike instead of spanning the whole map).
fn value_range(cells: &[Option<Cell>], scale: f64) -> Option<(f64, f64)> {
    let mut it = cells.iter().flatten().filter_map(|c| c.value).map(|v| v * scale).filter(|v| v.is_finite());
    let first = it.next()?;
    let (lo, hi) = it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let span = MIN_RELATIVE_SPAN * lo.abs().max(hi.abs());
    if hi - lo < span {
        let mid = 0.5 * (lo + hi);
        return Some((mid - 0.5 * span, mid + 0.5 * span));
    }
    Some((lo, hi))
}

/// The narrowest colour scale, relative to the values' magnitude.
const MIN_RELATIVE_SPAN: f64 = 0.1;

/// Where `v` sits on the colour map: 0 the worse end (dark), 1 the better (yellow).
fn goodness(v: f64, (lo, hi): (f64, f64), higher_is_better: bool) -> f64 {
    if hi > lo {
        let t = (v - lo) / (hi - lo);
        if higher_is_better {
            t
        } else {
            1.0 - t
        }
    } else {
        0.5
    }
}

/// Height of a panel's colour bar and its labels (px).
const BAR_BAND: u32 = 96;

/// A value as written in a cell: 3 significant digits.
fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.2e}")
    } else {
        let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, h: &Heatmap) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (top, rest) = root.split_vertically(70);
    top.titled(&h.title, (FONT, 28).into_font().style(FontStyle::Bold)).map_err(err)?;
    let (_, height) = rest.dim_in_pixel();
    let (body, bottom) = rest.split_vertically(height.saturating_sub(KEY_BAND));
    let n = h.panels.len().max(1);
    let cols = n.min(2);
    let rows = n.div_ceil(cols);
    let areas = body.split_evenly((rows, cols));
    let (nx, ny) = (h.mach.len(), h.altitude.len());
    let x_label = |v: &f64| {
        let k = v.round();
        if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < nx {
            tick_label(&h.mach[k as usize], 1.0)
        } else {
            String::new()
        }
    };
    let y_label = |v: &f64| {
        let k = v.round();
        if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < ny {
            tick_label(&h.altitude[k as usize], 1.0)
        } else {
            String::new()
        }
    };
    for (whole, (kind, cells)) in areas.iter().zip(&h.panels) {
        let (_, ph) = whole.dim_in_pixel();
        let (area, bar) = whole.split_vertically(ph.saturating_sub(BAR_BAND));
        let range = value_range(cells, h.scale);
        draw_bar(&bar, range, h)?;
        let area = &area;
        let mut chart = ChartBuilder::on(area)
            .caption(kind.label(), (FONT, 24).into_font().color(&color(*kind)))
            .margin(12)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(nx.min(40) * 2 + 1)
            .y_labels(ny.min(40) * 2 + 1)
            .x_desc("Mach")
            .y_desc("altitude (m)")
            .label_style((FONT, 19))
            .axis_desc_style((FONT, 20))
            .x_label_formatter(&x_label)
            .y_label_formatter(&y_label)
            .draw()
            .map_err(err)?;
        let text_ok = nx <= 16 && ny <= 16;
        for (g, cell) in cells.iter().enumerate() {
            let (ix, iy) = ((g / ny.max(1)) as f64, (g % ny.max(1)) as f64);
            let (x0, x1, y0, y1) = (ix - 0.5, ix + 0.5, iy - 0.5, iy + 0.5);
            let t = match (cell.and_then(|c| c.value), range) {
                (Some(v), Some(r)) => Some(goodness(v * h.scale, r, h.higher_is_better)),
                _ => None,
            };
            let fill = t.map_or(GREY, colormap);
            chart.draw_series([Rectangle::new([(x0, y0), (x1, y1)], fill.filled())]).map_err(err)?;
            chart.draw_series([Rectangle::new([(x0, y0), (x1, y1)], WHITE.stroke_width(1))]).map_err(err)?;
            let Some(c) = cell else { continue };
            if c.no_trim {
                let d = 0.06;
                chart
                    .draw_series([Rectangle::new([(x0 + d, y0 + d), (x1 - d, y1 - d)], FRAME.stroke_width(4))])
                    .map_err(err)?;
            }
            if c.diverged {
                let d = 0.12;
                let style = BLACK.stroke_width(3);
                chart
                    .draw_series([
                        PathElement::new(vec![(x0 + d, y0 + d), (x1 - d, y1 - d)], style),
                        PathElement::new(vec![(x0 + d, y1 - d), (x1 - d, y0 + d)], style),
                    ])
                    .map_err(err)?;
            }
            if c.failing {
                let d = 0.04;
                chart
                    .draw_series([Polygon::new(
                        vec![(x0 + d, y1 - d), (x0 + 0.42, y1 - d), (x0 + d, y1 - 0.42)],
                        FAIL.filled(),
                    )])
                    .map_err(err)?;
                chart
                    .draw_series([Rectangle::new([(x0 + d, y0 + d), (x1 - d, y1 - d)], FAIL.stroke_width(2))])
                    .map_err(err)?;
            }
            if text_ok {
                let ink = if t.is_some_and(|t| t > 0.55) { BLACK } else { WHITE };
                let ink = if t.is_none() { BLACK } else { ink };
                let centre =
                    TextStyle::from((FONT, 17).into_font()).color(&ink).pos(Pos::new(HPos::Center, VPos::Center));
                let text = c.value.map_or_else(|| "-".to_string(), |v| short(v * h.scale));
                chart.draw_series([Text::new(text, (ix, iy + 0.12), centre.clone())]).map_err(err)?;
                if c.no_trim {
                    chart.draw_series([Text::new("no trim", (ix, iy - 0.22), centre.clone())]).map_err(err)?;
                }
                if c.failing {
                    let red =
                        TextStyle::from((FONT, 17).into_font()).color(&FAIL).pos(Pos::new(HPos::Center, VPos::Center));
                    let y = if c.no_trim { iy - 0.38 } else { iy - 0.22 };
                    chart.draw_series([Text::new("FAIL", (ix, y), red)]).map_err(err)?;
                }
            }
        }
    }
    // the key
    let (w, _) = bottom.dim_in_pixel();
    let under = |h: HPos| TextStyle::from((FONT, 19).into_font()).pos(Pos::new(h, VPos::Top));
    let centre = w as i32 / 2;
    bottom
        .draw(&Text::new(
            "X: some runs diverged   magenta frame, \"no trim\": a command level's steady fin beyond the servo limit   grey: no value",
            (centre, 14),
            under(HPos::Center),
        ))
        .map_err(err)?;
    if h.failing_key {
        bottom
            .draw(&Text::new(
                "red corner, \"FAIL\": a command level linearly unstable or without an operating point, or runs that limit-cycle (summary.md says why)",
                (centre, 42),
                under(HPos::Center),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// One panel's colour bar: worse (dark) on the left, better (yellow) on the right, the
/// end values under it and what the colour shows, "worse" and "better" at the ends.
fn draw_bar<DB: DrawingBackend>(
    bar: &DrawingArea<DB, Shift>,
    range: Option<(f64, f64)>,
    h: &Heatmap,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let (w, _) = bar.dim_in_pixel();
    let (bx0, bx1, by0, by1) = (102i32, (w as i32 - 42).max(200), 6i32, 30i32);
    let steps = 160;
    for k in 0..steps {
        let xa = bx0 + (bx1 - bx0) * k / steps;
        let xb = bx0 + (bx1 - bx0) * (k + 1) / steps;
        bar.draw(&Rectangle::new([(xa, by0), (xb + 1, by1)], colormap(k as f64 / (steps - 1) as f64).filled()))
            .map_err(err)?;
    }
    bar.draw(&Rectangle::new([(bx0, by0), (bx1, by1)], BLACK.stroke_width(1))).map_err(err)?;
    let under = |p: HPos| TextStyle::from((FONT, 19).into_font()).pos(Pos::new(p, VPos::Top));
    // the worse end's value on the left, the better end's on the right
    let (worse, better) = match range {
        Some((lo, hi)) if h.higher_is_better => (short(lo), short(hi)),
        Some((lo, hi)) => (short(hi), short(lo)),
        None => ("no value".to_string(), String::new()),
    };
    bar.draw(&Text::new(format!("worse: {worse}"), (bx0, by1 + 5), under(HPos::Left))).map_err(err)?;
    bar.draw(&Text::new(format!("better: {better}"), (bx1, by1 + 5), under(HPos::Right))).map_err(err)?;
    bar.draw(&Text::new(h.label.clone(), ((bx0 + bx1) / 2, by1 + 32), under(HPos::Center))).map_err(err)?;
    Ok(())
}

/// Height of the key under the panels (px).
const KEY_BAND: u32 = 80;

/// The figure's size (px): two panels per row.
fn size(h: &Heatmap) -> (u32, u32) {
    let rows = h.panels.len().max(1).div_ceil(2) as u32;
    (1600, 70 + KEY_BAND + rows * (720 + BAR_BAND))
}

/// The heatmap as SVG.
pub fn heatmap_svg(h: &Heatmap) -> Result<String, PlotError> {
    register_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size(h)).into_drawing_area();
        draw(root, h)?;
    }
    Ok(svg)
}

/// The heatmap as PNG.
pub fn heatmap_png(h: &Heatmap) -> Result<Vec<u8>, PlotError> {
    register_fonts();
    let (w, ht) = size(h);
    let mut rgb = vec![0u8; (w * ht * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, ht)).into_drawing_area();
        draw(root, h)?;
    }
    encode_png(&rgb, w, ht)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colormap_ends_and_clamps() {
        assert_eq!(colormap(0.0), RGBColor(68, 1, 84));
        assert_eq!(colormap(1.0), RGBColor(253, 231, 37));
        assert_eq!(colormap(0.5), RGBColor(33, 145, 140));
        assert_eq!(colormap(-3.0), colormap(0.0));
        assert_eq!(colormap(f64::NAN), colormap(0.0));
        assert_eq!(short(0.41256), "0.413");
        assert_eq!(short(123.456), "123");
        assert_eq!(short(12345.0), "1.23e4");
        // the better end is 1 whichever way the metric points
        assert_eq!(goodness(2.0, (0.0, 8.0), true), 0.25);
        assert_eq!(goodness(2.0, (0.0, 8.0), false), 0.75);
        // a panel's own scale, at least 10 % of the magnitude wide
        let cells = |v: &[f64]| -> Vec<Option<Cell>> {
            v.iter().map(|&v| Some(Cell { value: Some(v), diverged: false, no_trim: false, failing: false })).collect()
        };
        assert_eq!(value_range(&cells(&[1.0, 3.0, 2.0]), 1.0), Some((1.0, 3.0)));
        let (lo, hi) = value_range(&cells(&[0.012, 0.0121]), 1e3).unwrap();
        assert!((lo - 11.445).abs() < 1e-9 && (hi - 12.655).abs() < 1e-9, "{lo} {hi}");
    }

    #[test]
    fn draws_marks_and_missing_cells() {
        let mach = [1.5, 2.0];
        let alt = [0.0, 5000.0, 10000.0];
        let cell = |v: f64| Some(Cell { value: Some(v), diverged: v > 2.0, no_trim: v > 3.0, failing: false });
        let h = Heatmap {
            title: "t".into(),
            label: "IAE (deg s)".into(),
            mach: &mach,
            altitude: &alt,
            failing_key: false,
            higher_is_better: false,
            scale: 1.0,
            panels: vec![(ControllerKind::Pfc, vec![cell(1.0), cell(2.5), cell(3.5), None, cell(0.5), None])],
        };
        let svg = heatmap_svg(&h).unwrap();
        assert!(svg.contains("no trim") && svg.contains("2.50") && svg.contains("PFC"));
        // the panel's own scale, its better end named: smaller is better here
        assert!(svg.contains("better: 0.500") && svg.contains("worse: 3.50"), "{svg}");
        assert!(heatmap_png(&h).unwrap().starts_with(b"\x89PNG"));
    }
}
