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
//! 4. **delay** of whole control periods (before the first sample has come through, the
//!    first sample is repeated);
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
    /// The last `delay + 1` outputs, oldest first.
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
            Channel { spec: spec.clone(), filtered: None, a, b, line: Default::default(), dropped_at }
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
            let mut y = filtered + s.bias + noise[i];
            if s.quantization > 0.0 {
                y = (y / s.quantization).round() * s.quantization;
            }
            c.line.push_back(y);
            while c.line.len() > s.delay as usize + 1 {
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
