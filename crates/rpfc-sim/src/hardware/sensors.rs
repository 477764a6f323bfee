//! The sensor chain of `[sensor.alpha]`, `[sensor.q]`, `[sensor.delta]`, per channel, in
//! this order:
//!
//! 1. **anti-alias filter** `y' = (x - y) / T_f` on the true continuous signal, run at the
//!    integration step, exact for a signal linear over the step (first-order hold):
//!    `y1 = a y0 + (1 - a) x0 + (x1 - x0) (1 - (T_f / h) (1 - a))`, `a = e^{-h/T_f}`,
//!    started at `y(0) = x(0)` (in steady state);
//! 2. **bias** added, then the `[noise]` white noise of the sample (the same draws as
//!    without a sensor table);
//! 3. **quantization** to the nearest multiple of the LSB (mid-tread);
//! 4. **delay**: `delay` whole control periods through a ring buffer (before the first
//!    sample has come through, the first sample is repeated); `delay_time` seconds, `m`
//!    whole periods and a fraction `f` (`0 < f < Ts`): the chain's input (the filter's
//!    output, or the true state) is taken at `t_k - f` inside the period before (the
//!    loop splits that RK4 sub-step there, [`Sensors::cut_in`], and hands the state at the
//!    instant to [`Sensors::capture`]; the filter is advanced piece by piece, exact as on
//!    a whole sub-step), then bias, noise and quantization as for any sample, then the
//!    `m` periods of the ring buffer. The first sample (`k = 0`) has no instant before
//!    it: it is the state at `t_0`. A `delay_time` within 1e-9 (relative) of a whole
//!    number of periods is that many periods, the bytes of `delay`;
//! 5. **dropouts**: at the listed instants and with probability `dropout_rate` per sample
//!    (one uniform draw per channel and sample from the run's dropout stream, drawn
//!    whether or not the rate is 0, so that channels do not shift each other's draws) the
//!    controller receives NaN on that channel. The trace records the sensor's output all
//!    the same (what was lost on the bus); the controller counts the lost samples
//!    (`bad_measurements`).

use super::settings::SensorChannel;
use crate::sensor::NoiseStream;

/// One channel's state.
#[derive(Debug, Clone)]
struct Channel {
    spec: SensorChannel,
    /// Filter output (the channel's unit), or `None` before the first sample.
    filtered: Option<f64>,
    /// `e^{-h / T_f}` and `T_f / h (1 - a)`.
    a: f64,
    b: f64,
    /// The whole periods of the delay.
    whole: usize,
    /// A fractional delay's instant in the period before the sample: `(sub-step j,
    /// offset r in [0, h))`; `r = 0`: at the start of sub-step `j`.
    cut: Option<(usize, f64)>,
    /// The chain's input at that instant, taken in the period before this sample.
    captured: Option<f64>,
    /// The last `whole + 1` outputs, oldest first.
    line: std::collections::VecDeque<f64>,
    /// The control instants (indices) dropped by `dropouts`, sorted.
    dropped_at: Vec<usize>,
}

/// The sensor chain of one run.
#[derive(Debug, Clone)]
pub struct Sensors {
    channels: [Option<Channel>; 3],
    dropouts: NoiseStream,
    any_random_dropout: bool,
}

/// What one sample gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampled {
    /// What the sensors output (finite): the trace's measurement.
    pub output: [f64; 3],
    /// What the controller receives: `output`, or NaN on a dropped channel.
    pub received: [f64; 3],
}

impl Sensors {
    /// The chain of `channels` (`None`: ideal) for control period `ts` and RK4 step `h`;
    /// random dropouts draw from `dropouts`.
    pub fn new(channels: [Option<&SensorChannel>; 3], ts: f64, h: f64, dropouts: NoiseStream) -> Self {
        let make = |spec: &SensorChannel| {
            let tf = spec.filter_time_constant;
            let (a, b) = if tf > 0.0 {
                let a = (-h / tf).exp();
                (a, tf / h * (1.0 - a))
            } else {
                (0.0, 0.0)
            };
            let mut dropped_at: Vec<usize> = spec.dropouts.iter().map(|t| (t / ts).round().max(0.0) as usize).collect();
            dropped_at.sort_unstable();
            let (whole, cut) = split_delay(spec, ts, h);
            Channel {
                spec: spec.clone(),
                filtered: None,
                a,
                b,
                whole,
                cut,
                captured: None,
                line: Default::default(),
                dropped_at,
            }
        };
        let channels = channels.map(|c| c.filter(|c| !c.is_ideal()).map(make));
        let any_random_dropout = channels.iter().flatten().any(|c| c.spec.dropout_rate > 0.0);
        Self { channels, dropouts, any_random_dropout }
    }

    /// Whether every channel is ideal (the chain is the identity plus noise).
    pub fn is_ideal(&self) -> bool {
        self.channels.iter().all(Option::is_none)
    }

    /// Whether a filter needs the state at every integration step.
    pub fn filters(&self) -> bool {
        self.channels.iter().flatten().any(|c| c.spec.filter_time_constant > 0.0)
    }

    /// Whether a channel has a fractional delay (the loop then asks [`Sensors::cut_in`]
    /// at every sub-step).
    pub fn has_cuts(&self) -> bool {
        self.channels.iter().flatten().any(|c| c.cut.is_some())
    }

    /// The channels that take their input inside sub-step `j` of a period: `(channel,
    /// offset in [0, h))`, `0`: at its start (no split needed).
    pub fn cut_in(&self, j: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.channels
            .iter()
            .enumerate()
            .filter_map(move |(i, c)| c.as_ref()?.cut.filter(|(jj, _)| *jj == j).map(|(_, r)| (i, r)))
    }

    /// Take channel `i`'s input now (the true state `x` of that channel at the instant;
    /// the filter's output where it has one) for the next sample.
    pub fn capture(&mut self, i: usize, x: f64) {
        if let Some(c) = &mut self.channels[i] {
            c.captured = Some(if c.spec.filter_time_constant > 0.0 { c.filtered.unwrap_or(x) } else { x });
        }
    }

    /// Advance the anti-alias filters over a piece of `len` seconds of an RK4 sub-step,
    /// from `x0` to `x1` (the loop's split sub-steps; exact for a signal linear over the
    /// piece, as [`Sensors::integrate`] over a whole one).
    pub fn integrate_piece(&mut self, x0: &[f64; 3], x1: &[f64; 3], len: f64) {
        for (i, c) in self.channels.iter_mut().enumerate() {
            if let Some(c) = c
                && c.spec.filter_time_constant > 0.0
                && len > 0.0
            {
                let tf = c.spec.filter_time_constant;
                let a = (-len / tf).exp();
                let b = tf / len * (1.0 - a);
                let y0 = c.filtered.unwrap_or(x0[i]);
                c.filtered = Some(a * y0 + (1.0 - a) * x0[i] + (x1[i] - x0[i]) * (1.0 - b));
            }
        }
    }

    /// Advance the anti-alias filters over one RK4 step from `x0` to `x1`.
    pub fn integrate(&mut self, x0: &[f64; 3], x1: &[f64; 3]) {
        for (i, c) in self.channels.iter_mut().enumerate() {
            if let Some(c) = c
                && c.spec.filter_time_constant > 0.0
            {
                let y0 = c.filtered.unwrap_or(x0[i]);
                c.filtered = Some(c.a * y0 + (1.0 - c.a) * x0[i] + (x1[i] - x0[i]) * (1.0 - c.b));
            }
        }
    }

    /// The sample at control instant `k` of the true state `x`, with the noise `noise`
    /// (`std * z`, per channel) of this instant.
    pub fn sample(&mut self, k: usize, x: &[f64; 3], noise: &[f64; 3]) -> Sampled {
        let mut output = [0.0; 3];
        let mut received = [0.0; 3];
        for i in 0..3 {
            let u = if self.any_random_dropout { self.dropouts.uniform() } else { 1.0 };
            let Some(c) = &mut self.channels[i] else {
                output[i] = x[i] + noise[i];
                received[i] = output[i];
                continue;
            };
            let s = &c.spec;
            let filtered = if s.filter_time_constant > 0.0 { *c.filtered.get_or_insert(x[i]) } else { x[i] };
            // a fractional delay: what the chain took at t_k - f (none yet at k = 0)
            let filtered = c.captured.take().unwrap_or(filtered);
            let mut y = filtered + s.bias + noise[i];
            if s.quantization > 0.0 {
                y = (y / s.quantization).round() * s.quantization;
            }
            c.line.push_back(y);
            while c.line.len() > c.whole + 1 {
                c.line.pop_front();
            }
            let out = c.line.front().copied().unwrap_or(y);
            output[i] = out;
            // uniform() is in (0, 1]: a rate of 1 drops every sample, 0 none
            let dropped = u <= s.dropout_rate || c.dropped_at.binary_search(&k).is_ok();
            received[i] = if dropped { f64::NAN } else { out };
        }
        Sampled { output, received }
    }
}

/// A channel's delay as whole periods and the instant of a fraction `f` inside the period
/// before the sample, `Ts - f` after its start: `(sub-step, offset)` (module docs).
fn split_delay(spec: &SensorChannel, ts: f64, h: f64) -> (usize, Option<(usize, f64)>) {
    if spec.delay_time <= 0.0 {
        return (spec.delay as usize, None);
    }
    let periods = spec.delay_time / ts;
    let near = periods.round();
    if (periods - near).abs() <= 1e-9 * periods.max(1.0) {
        return (near as usize, None);
    }
    let whole = periods.floor();
    // the instant, from the start of the period before the sample
    let s = ts - (spec.delay_time - whole * ts);
    let sub = (ts / h).round() as usize;
    let steps = s / h;
    let j = steps.round();
    let cut = if (steps - j).abs() <= 1e-9 * steps.max(1.0) {
        (j as usize, 0.0)
    } else {
        (steps.floor() as usize, (s - steps.floor() * h).clamp(0.0, h))
    };
    // an instant at the very end of the period is the sample's own: no fraction
    if cut.0 >= sub {
        return (whole as usize, None);
    }
    (whole as usize, Some(cut))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chan(f: impl FnOnce(&mut SensorChannel)) -> SensorChannel {
        let mut c = SensorChannel::default();
        f(&mut c);
        c
    }

    #[test]
    fn bias_quantization_and_delay() {
        let a = chan(|c| {
            c.bias = 0.5;
            c.quantization = 0.25;
            c.delay = 2;
        });
        let mut s = Sensors::new([Some(&a), None, None], 0.01, 0.001, NoiseStream::new(1, 0));
        let got: Vec<f64> = (0..5).map(|k| s.sample(k, &[k as f64 + 0.1, 3.0, 0.0], &[0.0; 3]).output[0]).collect();
        // 0.6 -> 0.5, 1.6 -> 1.5, 2.6 -> 2.5, ... delayed by two samples (the first repeated)
        assert_eq!(got, vec![0.5, 0.5, 0.5, 1.5, 2.5]);
        let q = s.sample(5, &[0.0, 3.0, 0.0], &[0.0, 0.5, 0.0]);
        assert_eq!(q.output[1], 3.5);
    }

    #[test]
    fn listed_dropouts_and_rates() {
        let a = chan(|c| c.dropouts = vec![0.02, 0.051]);
        let d = chan(|c| c.dropout_rate = 0.25);
        let mut s = Sensors::new([Some(&a), None, Some(&d)], 0.01, 0.001, NoiseStream::new(3, 0));
        let mut lost = 0;
        for k in 0..40_000 {
            let r = s.sample(k, &[1.0, 2.0, 3.0], &[0.0; 3]);
            assert_eq!(r.output, [1.0, 2.0, 3.0]);
            assert_eq!(r.received[0].is_nan(), k == 2 || k == 5, "k = {k}");
            assert!(r.received[1] == 2.0);
            lost += usize::from(r.received[2].is_nan());
        }
        let rate = lost as f64 / 40_000.0;
        assert!((rate - 0.25).abs() < 0.01, "dropout rate {rate}");
    }

    /// The filter against the exact response of a first-order lag to a ramp.
    #[test]
    fn filter_is_exact_on_a_ramp() {
        let tf = 0.02;
        let a = chan(|c| c.filter_time_constant = tf);
        let h = 0.001;
        let mut s = Sensors::new([Some(&a), None, None], 0.01, h, NoiseStream::new(1, 0));
        s.sample(0, &[0.0; 3], &[0.0; 3]);
        let rate = 50.0;
        for j in 0..200 {
            let (t0, t1) = (j as f64 * h, (j + 1) as f64 * h);
            s.integrate(&[rate * t0, 0.0, 0.0], &[rate * t1, 0.0, 0.0]);
        }
        let t = 0.2;
        let exact = rate * (t - tf * (1.0 - (-t / tf).exp()));
        let got = s.sample(20, &[rate * t, 0.0, 0.0], &[0.0; 3]).output[0];
        assert!((got - exact).abs() < 1e-10, "{got} vs {exact}");
    }
}

#[cfg(test)]
mod fractional {
    use super::*;

    /// Fly the chain as the closed loop does: sample at `t_k`, then each sub-step of the
    /// period, split at a channel's instant, the signal `x(t)` handed over there.
    fn fly(s: &mut Sensors, x: &dyn Fn(f64) -> f64, ts: f64, h: f64, n: usize) -> Vec<f64> {
        let sub = (ts / h).round() as usize;
        let at = |t: f64| [x(t), 0.0, 0.0];
        let mut out = Vec::new();
        for k in 0..n {
            let t = k as f64 * ts;
            out.push(s.sample(k, &at(t), &[0.0; 3]).output[0]);
            for j in 0..sub {
                let a = t + j as f64 * h;
                let cuts: Vec<(usize, f64)> = s.cut_in(j).collect();
                let mut pos = 0.0;
                for (i, r) in cuts {
                    if r > 0.0 {
                        s.integrate_piece(&at(a), &at(a + r), r);
                        pos = r;
                    }
                    s.capture(i, x(a + r));
                }
                if pos > 0.0 {
                    s.integrate_piece(&at(a + pos), &at(a + h), h - pos);
                } else if s.filters() {
                    s.integrate(&at(a), &at(a + h));
                }
            }
        }
        out
    }

    fn delayed(f: impl FnOnce(&mut SensorChannel)) -> SensorChannel {
        let mut c = SensorChannel::default();
        f(&mut c);
        c
    }

    /// The sample is the signal at `t_k - D` exactly: for a sine, the continuous
    /// sensor's response `e^{-j w D}` (unit gain, phase `-w D`), whatever the fraction.
    #[test]
    fn a_fractional_delay_samples_the_signal_at_the_delayed_instant() {
        let (ts, h) = (0.01, 0.001);
        let w = 37.0;
        let sine = |t: f64| (w * t).sin();
        for d in [0.0137, 0.0003, 0.0099, 0.005, 0.0234567] {
            let c = delayed(|c| c.delay_time = d);
            let mut s = Sensors::new([Some(&c), None, None], ts, h, NoiseStream::new(1, 0));
            let got = fly(&mut s, &sine, ts, h, 60);
            for (k, y) in got.iter().enumerate().skip(4) {
                let want = (w * (k as f64 * ts - d)).sin();
                assert!((y - want).abs() < 1e-12, "D = {d}, k = {k}: {y} vs {want}");
            }
        }
    }

    /// With the anti-alias filter, the filter's output at `t_k - D`: exact on a ramp
    /// (the filter is exact for a signal linear over each piece).
    #[test]
    fn the_filter_is_taken_at_the_delayed_instant() {
        let (ts, h, tf, rate) = (0.01, 0.001, 0.02, 50.0);
        let d = 0.01234;
        let c = delayed(|c| {
            c.delay_time = d;
            c.filter_time_constant = tf;
        });
        let mut s = Sensors::new([Some(&c), None, None], ts, h, NoiseStream::new(1, 0));
        let got = fly(&mut s, &|t: f64| rate * t, ts, h, 40);
        for (k, y) in got.iter().enumerate().skip(3) {
            let t = k as f64 * ts - d;
            let want = rate * (t - tf * (1.0 - (-t / tf).exp()));
            assert!((y - want).abs() < 1e-10, "k = {k}: {y} vs {want}");
        }
    }

    /// A whole number of periods in seconds is `delay`, byte for byte; the limits
    /// `f -> 0` and `f -> Ts` of a fraction are the whole-period delays.
    #[test]
    fn whole_periods_in_seconds_are_delay_and_the_limits_meet() {
        let (ts, h) = (0.01, 0.001);
        let sig = |t: f64| (23.0 * t).sin() + 0.3 * t;
        let run = |c: &SensorChannel| {
            let mut s = Sensors::new([Some(c), None, None], ts, h, NoiseStream::new(1, 0));
            fly(&mut s, &sig, ts, h, 50)
        };
        for m in [1u32, 2, 7] {
            let whole = run(&delayed(|c| c.delay = m));
            assert_eq!(run(&delayed(|c| c.delay_time = f64::from(m) * ts)), whole, "{m} periods");
            // 3e-11 s off: a fraction (f -> Ts from below), or a hair past the period (f -> 0)
            for eps in [3e-11, -3e-11] {
                let near = run(&delayed(|c| c.delay_time = f64::from(m) * ts + eps));
                let worst = near.iter().zip(&whole).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(worst < 1e-9, "{m} periods {eps:+e}: {worst:e}");
            }
        }
    }
}
