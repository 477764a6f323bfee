//! A known delay of PFC's command ([`super::PfcParams::model_delay`]), split into whole
//! control periods and a rest.

use crate::error::ParamError;

/// Most control periods of known delay ([`PfcParams::model_delay`](super::PfcParams::model_delay)) a PFC compensates.
pub const MAX_DELAY_PERIODS: u32 = 8;

/// Commands remembered beyond `u(k-1)`: `u(k-2) .. u(k-MAX_DELAY_PERIODS-1)` (a delay of
/// `m Ts + θ` needs `m + [θ > 0]` of them).
pub(super) const PAST: usize = MAX_DELAY_PERIODS as usize;

/// A known delay `m Ts + θ`, `0 <= θ < Ts`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Delay {
    /// Whole control periods `m`.
    pub(super) whole: usize,
    /// The rest `θ` (s); 0 when the delay is within 1e-9 `Ts` of a whole number of periods.
    pub(super) frac: f64,
    /// The delay `m Ts + θ` (s).
    pub(super) seconds: f64,
}

impl Delay {
    /// Validate and split `d` (s) at the period `ts`.
    pub(super) fn new(d: f64, ts: f64) -> Result<Self, ParamError> {
        let max = MAX_DELAY_PERIODS as f64;
        let periods = d / ts;
        if !(d.is_finite() && d >= 0.0 && periods <= max * (1.0 + 1e-9)) {
            return Err(ParamError {
                field: "pfc.model_delay",
                value: d,
                expected: "a delay (s) in [0, 8 control periods]",
            });
        }
        let m = crate::math::floor(periods);
        let rest = periods - m;
        let (whole, frac) = if rest < 1e-9 {
            (m as usize, 0.0)
        } else if rest > 1.0 - 1e-9 {
            (m as usize + 1, 0.0)
        } else {
            (m as usize, d - m * ts)
        };
        let whole = whole.min(MAX_DELAY_PERIODS as usize);
        let frac = if whole == MAX_DELAY_PERIODS as usize { 0.0 } else { frac };
        Ok(Self { whole, frac, seconds: whole as f64 * ts + frac })
    }

    /// `true` for no delay (the paper's controller).
    pub(super) fn is_zero(&self) -> bool {
        self.whole == 0 && self.frac == 0.0
    }

    /// The commands beyond `u(k-1)` the compensation reads: `u(k-2) .. u(k-1-extra)`.
    pub(super) fn extra(&self) -> usize {
        if self.is_zero() {
            0
        } else {
            self.whole + usize::from(self.frac > 0.0)
        }
    }
}
