//! Sample timing of the observers: how much time passed since the last valid sample.
//!
//! The observers are designed for the control period `Ts` (the ESO's matrices and gain,
//! the NDO's precomputed decay `e^{-l Ts}`), and the controllers are called once per
//! period. A sample the controller rejects (a non-finite measurement: it holds its last
//! command) must not make the observers lose time: at the next valid sample they use the
//! time elapsed since the last valid one, `dt = t - t_last`, which [`elapsed`]
//! classifies:
//!
//! * within [`SNAP_TOLERANCE`] `Ts` of a whole number `n >= 1` of periods:
//!   [`Elapsed::Periods`]`(n)`, and the observers use exactly `n Ts` (the simulator
//!   rounds its instants to 1 ns, so a regular-rate run takes this branch at every
//!   sample with `n = 1`, and its outputs are bit for bit those of the fixed-rate code);
//! * otherwise [`Elapsed::Off`], with `dt`, the nearest whole number of periods (at
//!   least 1) and whether the jitter exceeds [`JITTER_TOLERANCE`] `Ts`: a violation of
//!   the fixed-rate contract, counted in the telemetry (`timing_faults`);
//! * `dt <= 0` or not finite (the time did not advance, or went back): [`Elapsed::Invalid`],
//!   counted; the observer does not update, and the sample becomes the new time origin.
//!
//! The clock's origin is not part of a controller's exported state (a snapshot is
//! time-free): after [`SampleClock::forget`] (which `import_state` calls) the next sample
//! counts as one period after the last.

use crate::math::round;

/// Relative tolerance (a fraction of `Ts`) within which an elapsed time counts as exactly
/// a whole number of periods: 1e-4 (1 us at 10 ms; 10 ns at the smallest control period
/// of the lab, 0.1 ms, ten times its 1 ns rounding of the instants).
pub const SNAP_TOLERANCE: f64 = 1e-4;

/// Relative jitter (a fraction of `Ts`) beyond which a call violates the fixed-rate
/// contract: 1 %.
pub const JITTER_TOLERANCE: f64 = 0.01;

/// The time elapsed since the last valid sample, classified (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Elapsed {
    /// A whole number `n >= 1` of control periods (within [`SNAP_TOLERANCE`]).
    Periods(u32),
    /// Not a whole number of periods.
    Off {
        /// The elapsed time (s), `> 0`.
        dt: f64,
        /// The nearest whole number of periods, at least 1.
        periods: u32,
        /// The jitter `|dt - periods Ts|` exceeds [`JITTER_TOLERANCE`] `Ts`, or `dt` is
        /// less than half a period: a timing fault.
        fault: bool,
    },
    /// `dt <= 0` or not finite.
    Invalid,
}

impl Elapsed {
    /// The whole number of periods to advance a fixed-rate observer by (`None` when
    /// invalid).
    pub fn periods(self) -> Option<u32> {
        match self {
            Self::Periods(n) | Self::Off { periods: n, .. } => Some(n),
            Self::Invalid => None,
        }
    }

    /// `true` for a timing fault (an invalid time, or jitter beyond the tolerance).
    pub fn is_fault(self) -> bool {
        match self {
            Self::Periods(_) => false,
            Self::Off { fault, .. } => fault,
            Self::Invalid => true,
        }
    }
}

/// Classify an elapsed time `dt` (s) against the control period `ts` (s, `> 0`).
///
/// ```
/// use rpfc_core::observer::clock::{elapsed, Elapsed};
/// assert_eq!(elapsed(7.01 - 7.0, 0.01), Elapsed::Periods(1));
/// assert_eq!(elapsed(0.02, 0.01), Elapsed::Periods(2));
/// assert!(matches!(elapsed(0.0105, 0.01), Elapsed::Off { periods: 1, fault: true, .. }));
/// assert!(matches!(elapsed(0.01005, 0.01), Elapsed::Off { periods: 1, fault: false, .. }));
/// assert_eq!(elapsed(0.0, 0.01), Elapsed::Invalid);
/// ```
pub fn elapsed(dt: f64, ts: f64) -> Elapsed {
    if !(dt > 0.0) || !dt.is_finite() || !(ts > 0.0) {
        return Elapsed::Invalid;
    }
    let k = round(dt / ts);
    let jitter = (dt - k * ts).abs();
    // `as` saturates: an absurdly long gap is u32::MAX periods
    let n = k as u32;
    if k >= 1.0 && jitter <= SNAP_TOLERANCE * ts {
        return Elapsed::Periods(n);
    }
    Elapsed::Off { dt, periods: n.max(1), fault: k < 1.0 || jitter > JITTER_TOLERANCE * ts }
}

/// The time of the last valid sample and the count of timing faults. `Copy`; no heap.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SampleClock {
    last: Option<f64>,
    faults: u32,
}

impl SampleClock {
    /// The time elapsed from the last valid sample to `t`: one period when there is no
    /// origin yet (the first sample, or after [`forget`](Self::forget)); invalid when `t`
    /// is not finite.
    pub fn elapsed(&self, t: f64, ts: f64) -> Elapsed {
        match self.last {
            _ if !t.is_finite() => Elapsed::Invalid,
            None => Elapsed::Periods(1),
            Some(t0) => elapsed(t - t0, ts),
        }
    }

    /// [`elapsed`](Self::elapsed), counting a fault; `t` (when finite) becomes the time of
    /// the last valid sample.
    pub fn tick(&mut self, t: f64, ts: f64) -> Elapsed {
        let e = self.elapsed(t, ts);
        if e.is_fault() {
            self.faults = self.faults.saturating_add(1);
        }
        if t.is_finite() {
            self.last = Some(t);
        }
        e
    }

    /// Forget the time origin (the counter is kept): the next sample counts as one
    /// period after the last.
    pub fn forget(&mut self) {
        self.last = None;
    }

    /// Timing faults counted since the start or the last [`reset`](Self::reset).
    pub fn faults(&self) -> u32 {
        self.faults
    }

    /// Back to the initial state (no origin, no fault).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lab's instants, `round(k Ts 1e9) / 1e9`, are whole periods apart at every
    /// control period it accepts, over an hour.
    #[test]
    fn rounded_instants_are_whole_periods() {
        let instant = |k: usize, ts: f64| libm::round(k as f64 * ts * 1e9) / 1e9;
        for ts in [1e-4, 3e-4, 0.001, 0.01, 0.013, 0.1, 1.0] {
            let n = (3600.0 / ts) as usize;
            for k in (1..n).step_by((n / 5000).max(1)).chain([n - 1]) {
                let dt = instant(k, ts) - instant(k - 1, ts);
                assert_eq!(elapsed(dt, ts), Elapsed::Periods(1), "ts {ts} k {k} dt {dt}");
                let dt2 = instant(k + 1, ts) - instant(k - 1, ts);
                assert_eq!(elapsed(dt2, ts), Elapsed::Periods(2), "ts {ts} k {k}");
            }
        }
    }

    #[test]
    fn faults_are_counted_and_the_origin_follows() {
        let mut c = SampleClock::default();
        assert_eq!(c.tick(1.0, 0.1), Elapsed::Periods(1)); // first sample
        assert_eq!(c.tick(1.3, 0.1), Elapsed::Periods(3));
        assert!(matches!(c.tick(1.42, 0.1), Elapsed::Off { periods: 1, fault: true, .. }));
        assert_eq!(c.faults(), 1);
        assert_eq!(c.tick(1.42, 0.1), Elapsed::Invalid); // no time passed
        assert_eq!(c.tick(0.5, 0.1), Elapsed::Invalid); // back in time: new origin
        assert_eq!(c.tick(0.6, 0.1), Elapsed::Periods(1));
        assert_eq!(c.tick(f64::NAN, 0.1), Elapsed::Invalid);
        assert_eq!(c.faults(), 4);
        assert_eq!(c.tick(0.7, 0.1), Elapsed::Periods(1)); // the NaN did not move the origin
        assert!(matches!(c.tick(0.74, 0.1), Elapsed::Off { periods: 1, fault: true, .. })); // under half a period
        c.forget();
        assert_eq!(c.tick(100.0, 0.1), Elapsed::Periods(1));
        assert_eq!(c.faults(), 5);
        c.reset();
        assert_eq!(c, SampleClock::default());
        assert_eq!(elapsed(f64::INFINITY, 0.1), Elapsed::Invalid);
        assert_eq!(elapsed(1e300, 0.1).periods(), Some(u32::MAX));
    }
}
