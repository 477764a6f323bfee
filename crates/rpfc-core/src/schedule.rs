//! Gain scheduling: the flight condition a controller is told (air data), the airframe
//! model re-evaluated there, and controller parameters tabulated over Mach.
//!
//! A controller is designed on a model of the airframe at one flight condition (eq 2:
//! `K1`, `K2` scale with the dynamic pressure `Q = rho V² / 2`, the Mach number enters
//! `c_n (2 - M/3)` and `c_m (-7 + 8M/3)`). Told a new condition by
//! [`Controller::schedule`](crate::Controller::schedule), PFC / PFC + NDO, SDRE and
//! IOL + ESO re-evaluate that model (and with it `b1`, `b2`, the SDC matrices, the NDO's
//! `f(x)`, the ESO's `b0 = b2 / tau`) at the told condition:
//!
//! * The condition is `(Mach, altitude)` ([`AirData`]), the two air-data measurements;
//!   `V = M a(h)` and `rho = rho(h)` come from the ICAO standard atmosphere
//!   ([`crate::atmosphere`]), so the model is scheduled on Mach and dynamic pressure.
//! * Per-period cost: the model is re-evaluated only when the told condition differs
//!   (bit for bit) from the last one ([`Memo`]); told the condition it was designed for, a
//!   controller's arithmetic is unchanged (bit for bit the unscheduled controller).
//! * Robustness: a non-finite condition is ignored (the last model is kept and the event
//!   counted as a bad measurement); a finite one outside the envelope is clamped into it
//!   (Mach to [`MACH_ENVELOPE`], altitude to the atmosphere's range), as a saturated
//!   air-data sensor would read.
//! * [`Controller::reset`](crate::Controller::reset) clears the observers and memories
//!   but keeps the scheduled model: the condition is an input, not a memory.
//! * [`MachTable`]: a controller parameter given as a table over Mach (at most
//!   [`MAX_TABLE_POINTS`] `[mach, value]` points, Mach strictly increasing), interpolated
//!   linearly and clamped at the ends. PFC supports it for its rise time `T_r`
//!   ([`Pfc::set_rise_time_schedule`](crate::control::Pfc::set_rise_time_schedule)).
//! * [`Grid`]: a controller parameter (a number or a vector of up to
//!   [`MAX_GRID_WIDTH`] numbers, e.g. the NDO's three gains) tabulated over Mach x
//!   altitude (at most [`MAX_TABLE_POINTS`] points on each axis, each strictly
//!   increasing), interpolated bilinearly and clamped at the edges; one altitude makes it
//!   a table over Mach. Every tunable real key of every controller can be scheduled on
//!   one ([`PfcSchedule`](crate::control::PfcSchedule),
//!   [`SdreSchedule`](crate::control::SdreSchedule),
//!   [`IolEsoSchedule`](crate::control::IolEsoSchedule)); the whole-number keys
//!   (coincidence points, base functions) are not schedulable (a change of the problem's
//!   size is not a smooth function of the condition). The interpolation is exact at a
//!   grid point (the cell's corner weight is 1 and the others 0, bit for bit), so a
//!   scheduled controller flown at a grid point is the fixed design with that point's
//!   values.

use crate::atmosphere;
use crate::error::ParamError;
use crate::AirframeParams;

/// The Mach range a told condition is clamped to.
pub const MACH_ENVELOPE: [f64; 2] = [0.1, 20.0];

/// Most points of a [`MachTable`] (and of each axis of a [`Grid`]).
pub const MAX_TABLE_POINTS: usize = 8;

/// Most numbers per point of a [`Grid`] (the NDO's gains, SDRE's state weights: 3).
pub const MAX_GRID_WIDTH: usize = 3;

/// Most nodes of a [`Grid`] (`n_mach * n_altitude`: e.g. 8 x 4, 5 x 5 or 6 x 5), which
/// bounds a controller's size (a C caller's storage).
pub const MAX_GRID_NODES: usize = 32;

/// The flight condition a controller is told: the air data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirData {
    /// Mach number (-).
    pub mach: f64,
    /// Geometric altitude (m).
    pub altitude: f64,
}

impl AirData {
    /// `true` when both values are finite.
    pub fn is_finite(&self) -> bool {
        self.mach.is_finite() && self.altitude.is_finite()
    }

    /// The condition clamped into the envelope (Mach to [`MACH_ENVELOPE`], altitude to
    /// the atmosphere's range); `None` when a value is not finite.
    pub fn clamped(&self) -> Option<AirData> {
        self.is_finite().then(|| AirData {
            mach: self.mach.clamp(MACH_ENVELOPE[0], MACH_ENVELOPE[1]),
            altitude: self.altitude.clamp(atmosphere::MIN_ALTITUDE, atmosphere::MAX_ALTITUDE),
        })
    }
}

impl AirframeParams {
    /// These parameters (coefficients, geometry, mass) flown at Mach `mach` and geometric
    /// altitude `altitude` (m) of the standard atmosphere: `mach`, `v = mach a(h)` and
    /// `rho = rho(h)` replaced. `None` for a Mach number outside (0, 20] or an altitude
    /// outside the atmosphere's range (or a value that is not finite).
    ///
    /// ```
    /// use rpfc_core::AirframeParams;
    /// let p = AirframeParams::default().at_condition(3.0, 6096.0).unwrap();
    /// // Table 1 (947.6 m/s, 0.654 kg/m^3) rounds the standard's 948.1 m/s, 0.6531 kg/m^3
    /// assert!((p.v - 947.6).abs() < 0.6 && (p.rho - 0.654).abs() < 0.001);
    /// ```
    pub fn at_condition(&self, mach: f64, altitude: f64) -> Option<AirframeParams> {
        if !(mach.is_finite() && mach > 0.0 && mach <= MACH_ENVELOPE[1]) {
            return None;
        }
        let air = atmosphere::standard(altitude)?;
        Some(AirframeParams { mach, v: mach * air.speed_of_sound, rho: air.density, ..*self })
    }
}

impl crate::Airframe {
    /// This airframe re-evaluated at the condition `c` (see
    /// [`AirframeParams::at_condition`]); `None` when the condition is outside the
    /// atmosphere or the derived coefficients (K1, K2, b2) are not finite and non-zero.
    pub fn at_condition(&self, c: &AirData) -> Option<crate::Airframe> {
        let af = crate::Airframe::new(self.params().at_condition(c.mach, c.altitude)?);
        [af.k1(), af.k2(), af.b2()].iter().all(|v| v.is_finite() && *v != 0.0).then_some(af)
    }
}

/// The last condition a controller was told, to re-evaluate its model only when the
/// condition moved.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Memo {
    last: Option<(u64, u64)>,
}

impl Memo {
    /// `Some(condition)` (clamped into the envelope) when `told` differs from the last
    /// condition seen, which it then becomes; `None` when it is the same or not finite.
    pub fn moved(&mut self, told: &AirData) -> Option<AirData> {
        let c = told.clamped()?;
        let bits = (c.mach.to_bits(), c.altitude.to_bits());
        if self.last == Some(bits) {
            return None;
        }
        self.last = Some(bits);
        Some(c)
    }

    /// Forget the last condition.
    pub fn clear(&mut self) {
        self.last = None;
    }
}

/// A parameter tabulated over Mach: `[mach, value]` points, Mach strictly increasing,
/// interpolated linearly between points and clamped (constant) beyond the ends. `Copy`,
/// no heap.
///
/// ```
/// use rpfc_core::schedule::MachTable;
/// let t = MachTable::new("pfc.rise_time", &[[2.0, 0.25], [3.0, 0.2]]).unwrap();
/// assert_eq!((t.at(1.0), t.at(2.5), t.at(4.0)), (0.25, 0.225, 0.2));
/// assert!(MachTable::new("pfc.rise_time", &[[3.0, 0.2], [2.0, 0.25]]).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachTable {
    points: [[f64; 2]; MAX_TABLE_POINTS],
    len: usize,
}

impl MachTable {
    /// Check and store the points: 1 to [`MAX_TABLE_POINTS`] of them, finite, Mach > 0
    /// and strictly increasing, values > 0. `field` names the parameter in errors.
    pub fn new(field: &'static str, points: &[[f64; 2]]) -> Result<Self, ParamError> {
        if points.is_empty() || points.len() > MAX_TABLE_POINTS {
            return Err(ParamError { field, value: points.len() as f64, expected: "1 to 8 [mach, value] points" });
        }
        let mut out = [[0.0; 2]; MAX_TABLE_POINTS];
        let mut last = 0.0;
        for (slot, p) in out.iter_mut().zip(points) {
            let [m, v] = *p;
            if !(m.is_finite() && m > last) {
                return Err(ParamError { field, value: m, expected: "Mach numbers > 0, strictly increasing" });
            }
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError { field, value: v, expected: "finite values > 0" });
            }
            *slot = [m, v];
            last = m;
        }
        Ok(Self { points: out, len: points.len() })
    }

    /// The points.
    pub fn points(&self) -> &[[f64; 2]] {
        self.points.get(..self.len).unwrap_or(&[])
    }

    /// The value at Mach `mach`: linear between points, the end values beyond them (and
    /// the first value for a Mach number that is not finite).
    pub fn at(&self, mach: f64) -> f64 {
        let pts = self.points();
        let (Some(first), Some(last)) = (pts.first(), pts.last()) else { return 0.0 };
        if !(mach > first[0]) {
            return first[1];
        }
        if mach >= last[0] {
            return last[1];
        }
        for w in pts.windows(2) {
            if let [a, b] = w
                && mach <= b[0]
            {
                let s = (mach - a[0]) / (b[0] - a[0]);
                return a[1] + s * (b[1] - a[1]);
            }
        }
        last[1]
    }
}

/// A parameter (a number, or a vector of up to [`MAX_GRID_WIDTH`] numbers) tabulated over
/// Mach x altitude: 1 to [`MAX_TABLE_POINTS`] Mach numbers and 1 to [`MAX_TABLE_POINTS`]
/// altitudes (m), each strictly increasing, at most [`MAX_GRID_NODES`] nodes in all, and
/// a value (> 0) at every node; bilinear
/// between nodes, clamped (constant) beyond the edges. `Copy`, no heap; evaluating it
/// ([`at`](Self::at)) is a bounded, allocation-free computation.
///
/// The values are given flat, altitude-major: node `(i_alt, i_mach)`'s `width` numbers
/// start at `(i_alt * n_mach + i_mach) * width`.
///
/// ```
/// use rpfc_core::schedule::Grid;
/// // T_r over Mach {2, 4} x altitude {0, 20 km}
/// let g = Grid::new("pfc.rise_time", &[2.0, 4.0], &[0.0, 20_000.0], &[0.2, 0.4, 0.3, 0.6], 1).unwrap();
/// assert_eq!(g.at(2.0, 0.0)[0], 0.2);
/// // the centre: the mean of the four corners
/// assert!((g.at(3.0, 10_000.0)[0] - 0.375).abs() < 1e-15);
/// assert_eq!(g.at(9.0, -500.0)[0], 0.4); // clamped
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    mach: [f64; MAX_TABLE_POINTS],
    altitude: [f64; MAX_TABLE_POINTS],
    values: [[f64; MAX_GRID_WIDTH]; MAX_GRID_NODES],
    n_mach: usize,
    n_altitude: usize,
    width: usize,
}

/// `axis` checked: 1 to 8 finite values, strictly increasing (and `> floor`).
fn checked_axis(
    field: &'static str,
    axis: &[f64],
    floor: f64,
    expected: &'static str,
) -> Result<[f64; MAX_TABLE_POINTS], ParamError> {
    if axis.is_empty() || axis.len() > MAX_TABLE_POINTS {
        return Err(ParamError { field, value: axis.len() as f64, expected: "1 to 8 points on each axis" });
    }
    let mut out = [0.0; MAX_TABLE_POINTS];
    let mut last = floor;
    for (slot, &x) in out.iter_mut().zip(axis) {
        if !(x.is_finite() && x > last) {
            return Err(ParamError { field, value: x, expected });
        }
        *slot = x;
        last = x;
    }
    Ok(out)
}

/// Where `x` falls on `axis`: `(i, j, s)`, the value is `v_i + s (v_j - v_i)`, `s` in
/// `[0, 1)`; exactly `(i, i, 0)` at a node and beyond the ends (and for a non-finite `x`:
/// the first node).
fn bracket(axis: &[f64], x: f64) -> (usize, usize, f64) {
    let n = axis.len();
    let (Some(&first), Some(&last)) = (axis.first(), axis.last()) else { return (0, 0, 0.0) };
    if !(x > first) {
        return (0, 0, 0.0);
    }
    if x >= last {
        return (n - 1, n - 1, 0.0);
    }
    for (i, w) in axis.windows(2).enumerate() {
        if let [a, b] = w
            && x < *b
        {
            if x == *a {
                return (i, i, 0.0);
            }
            return (i, i + 1, (x - a) / (b - a));
        }
    }
    (n - 1, n - 1, 0.0)
}

impl Grid {
    /// Check and store a grid: `mach` (> 0) and `altitude` (m; empty: one altitude, a
    /// table over Mach) strictly increasing with 1 to [`MAX_TABLE_POINTS`] points each,
    /// `width` in 1..=[`MAX_GRID_WIDTH`], and `values` (altitude-major, see the type)
    /// exactly `n_altitude * n_mach * width` finite numbers `> 0`. `field` names the
    /// parameter in errors.
    pub fn new(
        field: &'static str,
        mach: &[f64],
        altitude: &[f64],
        values: &[f64],
        width: usize,
    ) -> Result<Self, ParamError> {
        if width == 0 || width > MAX_GRID_WIDTH {
            return Err(ParamError { field, value: width as f64, expected: "1 to 3 numbers per grid point" });
        }
        let m = checked_axis(field, mach, 0.0, "Mach numbers > 0, strictly increasing")?;
        let one = [0.0];
        let alt = if altitude.is_empty() { &one[..] } else { altitude };
        let h = checked_axis(field, alt, f64::NEG_INFINITY, "altitudes (m) strictly increasing")?;
        let (n_mach, n_altitude) = (mach.len(), alt.len());
        if n_mach * n_altitude > MAX_GRID_NODES {
            return Err(ParamError {
                field,
                value: (n_mach * n_altitude) as f64,
                expected: "at most 32 grid points (n_mach x n_altitude)",
            });
        }
        if values.len() != n_mach * n_altitude * width {
            return Err(ParamError {
                field,
                value: values.len() as f64,
                expected: "one value per grid point (n_altitude x n_mach x width numbers)",
            });
        }
        let mut out = [[0.0; MAX_GRID_WIDTH]; MAX_GRID_NODES];
        for (slot, node) in out.iter_mut().zip(values.chunks(width)) {
            for (s, &v) in slot.iter_mut().zip(node) {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ParamError { field, value: v, expected: "finite values > 0" });
                }
                *s = v;
            }
        }
        Ok(Self { mach: m, altitude: h, values: out, n_mach, n_altitude, width })
    }

    /// A table over Mach as a grid (one altitude, width 1).
    pub fn from_mach_table(t: &MachTable) -> Self {
        let mut g = Self {
            mach: [0.0; MAX_TABLE_POINTS],
            altitude: [0.0; MAX_TABLE_POINTS],
            values: [[0.0; MAX_GRID_WIDTH]; MAX_GRID_NODES],
            n_mach: t.len,
            n_altitude: 1,
            width: 1,
        };
        for ((m, v), p) in g.mach.iter_mut().zip(g.values.iter_mut()).zip(t.points()) {
            *m = p[0];
            v[0] = p[1];
        }
        g
    }

    /// `grid` checked to hold `width` numbers per point (for a controller's schedule).
    pub fn checked_width(field: &'static str, grid: Option<Grid>, width: usize) -> Result<Option<Grid>, ParamError> {
        match grid {
            Some(g) if g.width != width => Err(ParamError {
                field,
                value: g.width as f64,
                expected: if width == 1 { "a grid of 1 number per point" } else { "a grid of 3 numbers per point" },
            }),
            g => Ok(g),
        }
    }

    /// Numbers per point.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The Mach axis.
    pub fn mach(&self) -> &[f64] {
        self.mach.get(..self.n_mach).unwrap_or(&[])
    }

    /// The altitude axis (m).
    pub fn altitude(&self) -> &[f64] {
        self.altitude.get(..self.n_altitude).unwrap_or(&[])
    }

    fn node(&self, i_alt: usize, i_mach: usize) -> [f64; MAX_GRID_WIDTH] {
        self.values.get(i_alt * self.n_mach + i_mach).copied().unwrap_or([0.0; MAX_GRID_WIDTH])
    }

    /// The value at (`mach`, `altitude`): bilinear in the cell, the edge values beyond
    /// the grid (the first node's for a coordinate that is not finite). Elements beyond
    /// [`width`](Self::width) are 0. At a node it is that node's value bit for bit.
    pub fn at(&self, mach: f64, altitude: f64) -> [f64; MAX_GRID_WIDTH] {
        let (m0, m1, s) = bracket(self.mach(), mach);
        let (h0, h1, t) = bracket(self.altitude(), altitude);
        let (a, b, c, d) = (self.node(h0, m0), self.node(h0, m1), self.node(h1, m0), self.node(h1, m1));
        let mut out = [0.0; MAX_GRID_WIDTH];
        let corners = a.iter().zip(b.iter()).zip(c.iter().zip(d.iter()));
        for (o, ((a, b), (c, d))) in out.iter_mut().zip(corners).take(self.width) {
            let low = a + s * (b - a);
            let high = c + s * (d - c);
            *o = low + t * (high - low);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_clamps() {
        let t = MachTable::new("x", &[[1.5, 4.0], [2.0, 2.0], [3.0, 1.0]]).unwrap();
        // independent reference: the piecewise-linear formula written out
        for (m, want) in [(0.5, 4.0), (1.5, 4.0), (1.75, 3.0), (2.0, 2.0), (2.5, 1.5), (3.0, 1.0), (9.0, 1.0)] {
            assert!((t.at(m) - want).abs() < 1e-15, "{m}: {}", t.at(m));
        }
        assert_eq!(t.at(f64::NAN), 4.0);
        assert_eq!(MachTable::new("x", &[[2.0, 3.0]]).unwrap().at(7.0), 3.0);
        for bad in
            [&[][..], &[[2.0, 1.0], [2.0, 1.0]], &[[0.0, 1.0]], &[[2.0, 0.0]], &[[f64::NAN, 1.0]], &[[1.0, 1.0]; 9]]
        {
            assert!(MachTable::new("x", bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn grid_is_bilinear_exact_at_nodes_and_clamped() {
        let (m, h) = ([2.0, 3.0, 4.0], [0.0, 10_000.0]);
        // width 2: node value (m + h / 1e4, 10 m)
        let mut v = [0.0; 12];
        for (node, (hh, mm)) in v.chunks_mut(2).zip(h.iter().flat_map(|hh| m.iter().map(move |mm| (hh, mm)))) {
            node.copy_from_slice(&[mm * mm + hh / 1e4 + 1.0, 10.0 * mm]);
        }
        let g = Grid::new("x", &m, &h, &v, 2).unwrap();
        for (ih, hh) in h.iter().enumerate() {
            for (im, mm) in m.iter().enumerate() {
                let at = g.at(*mm, *hh);
                assert_eq!([at[0], at[1]], [v[(ih * 3 + im) * 2], v[(ih * 3 + im) * 2 + 1]]);
            }
        }
        // hand-computed: (2.5, 2500 m) in the cell [2, 3] x [0, 1e4], s = 0.5, t = 0.25
        // corners of element 0: 5, 10, 6, 11 -> low 7.5, high 8.5 -> 7.75
        assert!((g.at(2.5, 2500.0)[0] - 7.75).abs() < 1e-12);
        assert!((g.at(2.5, 2500.0)[1] - 25.0).abs() < 1e-12);
        assert_eq!(g.at(2.5, 2500.0)[2], 0.0);
        // clamped at the edges, the first node for NaN
        assert_eq!(g.at(9.0, 5e4)[0], 17.0 + 1.0);
        assert_eq!(g.at(0.5, -100.0)[0], 5.0);
        assert_eq!(g.at(f64::NAN, f64::NAN)[0], 5.0);
        // one altitude: a table over Mach, equal to MachTable
        let t = MachTable::new("x", &[[1.5, 4.0], [2.0, 2.0], [3.0, 1.0]]).unwrap();
        let g1 = Grid::new("x", &[1.5, 2.0, 3.0], &[], &[4.0, 2.0, 1.0], 1).unwrap();
        assert_eq!(Grid::from_mach_table(&t), g1);
        for x in [0.0, 1.5, 1.7, 2.0, 2.9, 3.0, 7.0] {
            assert!((g1.at(x, 1234.0)[0] - t.at(x)).abs() < 1e-15);
        }
    }

    #[test]
    fn grid_refuses_bad_tables() {
        let ok = Grid::new("x", &[2.0, 3.0], &[0.0], &[1.0, 2.0], 1);
        assert!(ok.is_ok());
        for (m, h, v, w) in [
            (&[3.0, 2.0][..], &[0.0][..], &[1.0, 2.0][..], 1),
            (&[2.0, 3.0], &[5.0, 5.0], &[1.0; 4], 1),
            (&[0.0, 3.0], &[0.0], &[1.0, 2.0], 1),
            (&[2.0, 3.0], &[0.0], &[1.0], 1),
            (&[2.0, 3.0], &[0.0], &[1.0, 0.0], 1),
            (&[2.0, 3.0], &[0.0], &[1.0, f64::INFINITY], 1),
            (&[2.0, 3.0], &[0.0], &[1.0; 8], 4),
            (&[1.0; 9], &[0.0], &[1.0; 9], 1),
            (&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &[1.0; 36], 1),
        ] {
            assert!(Grid::new("x", m, h, v, w).is_err(), "{m:?} {h:?} {v:?} {w}");
        }
    }

    #[test]
    fn memo_reports_moves_only() {
        let mut m = Memo::default();
        let c = AirData { mach: 3.0, altitude: 6096.0 };
        assert_eq!(m.moved(&c), Some(c));
        assert_eq!(m.moved(&c), None);
        assert_eq!(m.moved(&AirData { mach: f64::NAN, altitude: 0.0 }), None);
        let far = AirData { mach: 50.0, altitude: 1e6 };
        assert_eq!(m.moved(&far), Some(AirData { mach: 20.0, altitude: atmosphere::MAX_ALTITUDE }));
        m.clear();
        assert_eq!(m.moved(&c), Some(c));
    }

    #[test]
    fn condition_replaces_speed_and_density_only() {
        let base = AirframeParams::default();
        let p = base.at_condition(2.0, 15_000.0).unwrap();
        let air = atmosphere::standard(15_000.0).unwrap();
        assert_eq!((p.mach, p.v, p.rho), (2.0, 2.0 * air.speed_of_sound, air.density));
        assert_eq!(AirframeParams { mach: base.mach, v: base.v, rho: base.rho, ..p }, base);
        assert!(base.at_condition(0.0, 0.0).is_none() && base.at_condition(3.0, 40_000.0).is_none());
    }
}
