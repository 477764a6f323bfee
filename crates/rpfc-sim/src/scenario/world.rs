//! The world's types a scenario builds for a run: its hardware ([`crate::hardware`]).

use super::Scenario;
use crate::hardware::exogenous::Exogenous;
use crate::hardware::sensors::Sensors;
use crate::hardware::servo::SecondOrder;
use crate::hardware::Hardware;
use crate::plant::{Plant, ServoModel};
use crate::sensor::{NoiseStream, Purpose};

impl Scenario {
    /// The hardware of this scenario flown with the truth `plant` (its servo time-constant
    /// uncertainty scales the second-order servo, or the lag before the mode) for the run whose noise is `noise` (its
    /// siblings give the dropout and gust streams), or `None` when it has none (the
    /// paper's loop: nothing is built, no stream is seeded).
    pub fn hardware(&self, plant: &Plant, noise: &NoiseStream) -> Option<Hardware> {
        (!self.has_ideal_hardware()).then(|| {
            let ts = self.control_period;
            let h = self.integration_step;
            let sensors = Sensors::new(self.sensor.channels(), ts, h, noise.sibling(Purpose::Dropouts));
            let exogenous = Exogenous::new(
                self.disturbance_signals.clone(),
                self.gust,
                self.airframe.v,
                h,
                noise.sibling(Purpose::Gust),
            );
            let s = &self.servo;
            let servo = match (s.model, s.natural_frequency, s.damping) {
                (ServoModel::SecondOrder, Some(wn), Some(zeta)) => {
                    Some(SecondOrder::new(wn, zeta, plant.uncertainty().tau))
                }
                (ServoModel::LagSecondOrder, Some(wn), Some(zeta)) => Some(SecondOrder::after_lag(wn, zeta)),
                _ => None,
            };
            Hardware { sensors, exogenous, servo }
        })
    }

    /// Whether this scenario has no hardware realism: ideal sensors, no time-varying
    /// disturbance, still air, the first-order servo.
    pub fn has_ideal_hardware(&self) -> bool {
        self.sensor.is_ideal()
            && self.disturbance_signals.iter().all(Option::is_none)
            && self.gust.is_none()
            && self.servo.model.is_first_order()
    }
}
