//! A run's flight condition: the `[flight]` plan (a constant condition or a profile
//! `[[t, mach, altitude], ...]`), the truth plant along it, and the air data the
//! controllers are scheduled on.
//!
//! At every control instant `t_k` of a scenario with `[flight]` ([`FlightRun::at`]):
//! 1. the true condition `(M(t_k), h(t_k))`: the profile interpolated linearly in time,
//!    its end points' values before the first and after the last point;
//! 2. with a profile, the truth plant rebuilt at that condition (`V = M a(h)`,
//!    `rho(h)`, the Mach terms of eq 2; the run's uncertainties, disturbances and servo
//!    kept: [`Plant::at_params`]), held over the control period like the command (the
//!    condition moves over seconds, the period is milliseconds);
//! 3. the measured condition `M + bias + noise z1`, `h + bias + noise z2`
//!    (`[sensor.mach]`, `[sensor.altitude]`), `z` from the run's own air-data stream
//!    ([`Purpose::AirData`]: two draws every instant, whatever the noise levels), told
//!    to the controller ([`rpfc_core::Controller::schedule`]) before its update.
//!
//! The controllers are built for the condition at `t = 0` (the scenario's airframe), so
//! with exact air data and a constant condition the scheduled run is bit for bit the
//! unscheduled one. Without `[flight]` nothing here runs: today's behaviour, unchanged.

use rpfc_core::schedule::AirData;
use rpfc_core::AirframeParams;

use super::air_data::AirDataSensor;
use crate::plant::Plant;
use crate::sensor::{NoiseStream, Purpose};

/// The Mach numbers a flight condition accepts (the model itself is given for 1.5 to 3:
/// [`MACH_RANGE`](crate::analysis::condition::MACH_RANGE)); below 0.05 the dynamic
/// pressure is so small that the trim and the poles stop being numbers.
pub const MACH_ACCEPTED: [f64; 2] = [0.05, 20.0];

/// The validated `[flight]` plan of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightPlan {
    /// `[t, mach, altitude]`, times strictly increasing; one point: a constant condition.
    points: Vec<[f64; 3]>,
    /// The Mach sensor.
    pub mach_sensor: AirDataSensor,
    /// The altitude sensor.
    pub altitude_sensor: AirDataSensor,
}

impl FlightPlan {
    /// A plan (the points already validated: times strictly increasing, at least one).
    pub fn new(points: Vec<[f64; 3]>, mach_sensor: AirDataSensor, altitude_sensor: AirDataSensor) -> Self {
        Self { points, mach_sensor, altitude_sensor }
    }

    /// The points `[t, mach, altitude]`.
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    /// `true` for a profile (more than one point): the truth plant moves.
    pub fn is_profile(&self) -> bool {
        self.points.len() > 1
    }

    /// The true condition at `t` (s): linear between points, the end points' beyond them.
    ///
    /// ```
    /// use rpfc_sim::hardware::flight::FlightPlan;
    /// let plan = FlightPlan::new(vec![[0.0, 3.0, 6000.0], [10.0, 2.0, 15000.0]], Default::default(), Default::default());
    /// let c = plan.condition(2.5);
    /// assert_eq!((c.mach, c.altitude), (2.75, 8250.0));
    /// assert_eq!(plan.condition(99.0).mach, 2.0);
    /// ```
    pub fn condition(&self, t: f64) -> AirData {
        let pts = &self.points;
        let at = |p: &[f64; 3]| AirData { mach: p[1], altitude: p[2] };
        let (Some(first), Some(last)) = (pts.first(), pts.last()) else {
            return AirData { mach: f64::NAN, altitude: f64::NAN };
        };
        if t <= first[0] || t.is_nan() {
            return at(first);
        }
        if t >= last[0] {
            return at(last);
        }
        // the segment [a, b] holding t (times strictly increasing)
        let i = pts.partition_point(|p| p[0] <= t).clamp(1, pts.len() - 1);
        let (a, b) = (pts[i - 1], pts[i]);
        let s = (t - a[0]) / (b[0] - a[0]);
        AirData { mach: a[1] + s * (b[1] - a[1]), altitude: a[2] + s * (b[2] - a[2]) }
    }
}

/// The flight condition of one run, instant by instant.
#[derive(Debug, Clone)]
pub struct FlightRun<'a> {
    plan: &'a FlightPlan,
    /// The run's truth plant at the design condition (its uncertainties, disturbances,
    /// servo limits).
    base: Plant,
    /// The truth plant at the last condition, and that condition's bits.
    current: Option<(Plant, (u64, u64))>,
    noise: NoiseStream,
}

impl<'a> FlightRun<'a> {
    /// The run of `plan` with the truth plant `plant` (built at the condition at `t = 0`),
    /// the air-data noise drawn from the companion of the run's noise stream `noise`.
    pub fn new(plan: &'a FlightPlan, plant: &Plant, noise: &NoiseStream) -> Self {
        Self { plan, base: *plant, current: None, noise: noise.sibling(Purpose::AirData) }
    }

    /// At control instant `t` (s): the truth plant when the profile moves it (`None`: the
    /// run's own plant) and the measured condition to tell the controller.
    pub fn at(&mut self, t: f64) -> (Option<&Plant>, AirData) {
        let truth = self.plan.condition(t);
        let (zm, zh) = (self.noise.standard_normal(), self.noise.standard_normal());
        let (ms, hs) = (self.plan.mach_sensor, self.plan.altitude_sensor);
        let told =
            AirData { mach: truth.mach + ms.bias + ms.noise * zm, altitude: truth.altitude + hs.bias + hs.noise * zh };
        if !self.plan.is_profile() {
            return (None, told);
        }
        let bits = (truth.mach.to_bits(), truth.altitude.to_bits());
        if self.current.as_ref().is_none_or(|(_, b)| *b != bits) {
            let plant = match self.base.airframe().params().at_condition(truth.mach, truth.altitude) {
                Some(params) => self.base.at_params(params),
                // validated conditions are inside the atmosphere: never reached
                None => self.base,
            };
            self.current = Some((plant, bits));
        }
        (self.current.as_ref().map(|(p, _)| p), told)
    }
}

/// The airframe parameters of `base` at the true condition of `plan` at `t` (s).
pub fn params_at(base: &AirframeParams, plan: &FlightPlan, t: f64) -> Option<AirframeParams> {
    let c = plan.condition(t);
    base.at_condition(c.mach, c.altitude)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn condition_interpolates_between_points() {
        let plan = FlightPlan::new(
            vec![[1.0, 3.0, 6000.0], [3.0, 2.5, 10_000.0], [4.0, 2.0, 12_000.0]],
            AirDataSensor::default(),
            AirDataSensor::default(),
        );
        // reference: the segments' linear formulas written out
        for (t, m, h) in [
            (0.0, 3.0, 6000.0),
            (1.0, 3.0, 6000.0),
            (2.0, 2.75, 8000.0),
            (3.0, 2.5, 10_000.0),
            (3.5, 2.25, 11_000.0),
            (4.0, 2.0, 12_000.0),
            (7.0, 2.0, 12_000.0),
        ] {
            let c = plan.condition(t);
            assert!((c.mach - m).abs() < 1e-12 && (c.altitude - h).abs() < 1e-9, "{t}: {c:?}");
        }
    }
}
