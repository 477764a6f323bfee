//! Control-step timing: the figure a flight-software team asks first (the worst case,
//! not only the average). Each controller flies the scenario; every `update` call is
//! timed with the monotonic clock, and the whole closed loop is timed too.

use std::time::Instant;

use rpfc_core::{Controller, Measurement, Reference, Telemetry};

use crate::controllers::ControllerKind;
use crate::run::Run;
use crate::scenario::Scenario;
use crate::sensor::NoiseStream;

/// A controller wrapper that records the duration of every `update`.
struct Timed<C> {
    inner: C,
    ns: Vec<u64>,
}

impl<C: Controller> Controller for Timed<C> {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let start = Instant::now();
        let u = self.inner.update(t, meas, reference);
        self.ns.push(start.elapsed().as_nanos() as u64);
        u
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
    fn telemetry(&self) -> Telemetry {
        self.inner.telemetry()
    }
}

/// Step-time statistics of one controller (nanoseconds).
#[derive(Debug, Clone, PartialEq)]
pub struct StepTiming {
    /// The controller.
    pub kind: ControllerKind,
    /// Control steps timed.
    pub steps: usize,
    /// Median step time (ns).
    pub median_ns: u64,
    /// 99th percentile (ns).
    pub p99_ns: u64,
    /// Maximum (ns).
    pub max_ns: u64,
    /// Wall time of the whole closed loop, plant and recording included (ns), the
    /// fastest of the repetitions.
    pub loop_ns: u64,
}

/// Nearest-rank percentile of sorted data.
pub fn percentile_sorted<T: Copy>(sorted: &[T], p: f64) -> Option<T> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted.get(rank.clamp(1, sorted.len()) - 1).copied()
}

/// The most control steps timed per controller (their times are kept for the exact
/// percentiles: 8 bytes each, 160 MB at this bound).
pub const MAX_TIMED_STEPS: usize = 20_000_000;

/// The most repetitions of `scenario` that [`time_controllers`] accepts.
pub fn max_repeats(scenario: &Scenario) -> usize {
    (MAX_TIMED_STEPS / scenario.steps().max(1)).max(1)
}

/// Time every controller in `kinds` over `repeats` runs of `scenario` (the step
/// statistics pool all repetitions; at most [`max_repeats`], more are clamped to it).
/// The closed loop records each run's metrics online, as `rpfc run` does.
pub fn time_controllers(
    scenario: &Scenario,
    kinds: &[ControllerKind],
    repeats: usize,
) -> Result<Vec<StepTiming>, rpfc_core::control::ParamError> {
    let plant = scenario.plant();
    let repeats = repeats.clamp(1, max_repeats(scenario));
    let mut out = Vec::new();
    for &kind in kinds {
        let mut all = Vec::with_capacity(scenario.steps() * repeats);
        let mut best_loop = u64::MAX;
        for _ in 0..repeats {
            let run = Run::new(scenario, kind, scenario.seed)?
                .with_plant(plant)
                .with_noise(NoiseStream::new(scenario.seed, 0))
                .map_controller(|inner| Timed { inner, ns: Vec::with_capacity(scenario.steps()) });
            let start = Instant::now();
            let flown = run.fly(&mut ());
            std::hint::black_box(&flown.metrics);
            best_loop = best_loop.min(start.elapsed().as_nanos() as u64);
            all.extend_from_slice(&flown.controller.ns);
        }
        all.sort_unstable();
        out.push(StepTiming {
            kind,
            steps: all.len(),
            median_ns: percentile_sorted(&all, 50.0).unwrap_or(0),
            p99_ns: percentile_sorted(&all, 99.0).unwrap_or(0),
            max_ns: all.last().copied().unwrap_or(0),
            loop_ns: best_loop,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(percentile_sorted(&v, 50.0), Some(50));
        assert_eq!(percentile_sorted(&v, 99.0), Some(99));
        assert_eq!(percentile_sorted(&v, 100.0), Some(100));
        assert_eq!(percentile_sorted(&v, 0.0), Some(1));
        assert_eq!(percentile_sorted::<u64>(&[], 50.0), None);
    }
}
