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

use crate::atmosphere;
use crate::error::ParamError;
use crate::AirframeParams;

/// The Mach range a told condition is clamped to.
pub const MACH_ENVELOPE: [f64; 2] = [0.1, 20.0];

/// Most points of a [`MachTable`].
pub const MAX_TABLE_POINTS: usize = 8;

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
