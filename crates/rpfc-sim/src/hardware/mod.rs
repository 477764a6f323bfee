//! Hardware realism: what stands between the paper's ideal loop and one that flies.
//!
//! - [`sensors`]: bias, anti-alias filter, quantization, delay and dropouts per channel
//!   (`[sensor.alpha]`, `[sensor.q]`, `[sensor.delta]`);
//! - [`servo`]: a second-order truth servo (`[servo] model = "second-order"`);
//! - [`exogenous`]: time-varying disturbances (`[disturbance] dN = { kind = ... }`) and
//!   vertical gusts (`[gust]`: Dryden turbulence or a 1-cosine gust);
//! - the transport delay of the command (`[loop] input_delay`) is the closed loop's own
//!   ([`crate::closed_loop`]).
//!
//! Each has its own seeded stream where it draws ([`crate::sensor::Purpose`]): a sensor
//! table or a gust never changes the measurement-noise draws. With none of these keys a
//! run is the paper's loop, byte for byte.

pub mod exogenous;
pub mod sensors;
pub mod servo;

use crate::plant::{Plant, ServoModel};
use crate::scenario::Scenario;
use crate::sensor::{NoiseStream, Purpose};

pub use exogenous::Exogenous;
pub use sensors::{Sampled, Sensors};
pub use servo::SecondOrder;

/// The realism of one run.
#[derive(Debug, Clone)]
pub struct Hardware {
    /// The sensor chain.
    pub sensors: Sensors,
    /// Exogenous inputs.
    pub exogenous: Exogenous,
    /// The second-order servo, if the scenario has one.
    pub servo: Option<SecondOrder>,
}

impl Hardware {
    /// The hardware of `scenario` flown with the truth `plant` (its servo time-constant
    /// uncertainty scales the second-order servo) for the run whose noise is `noise` (its
    /// siblings give the dropout and gust streams).
    pub fn new(scenario: &Scenario, plant: &Plant, noise: &NoiseStream) -> Self {
        let ts = scenario.control_period;
        let h = scenario.integration_step;
        let sensors = Sensors::new(scenario.sensor.channels(), ts, h, noise.sibling(Purpose::Dropouts));
        let exogenous = Exogenous::new(
            scenario.disturbance_signals.clone(),
            scenario.gust,
            scenario.airframe.v,
            h,
            noise.sibling(Purpose::Gust),
        );
        let s = &scenario.servo;
        let servo = match (s.model, s.natural_frequency, s.damping) {
            (ServoModel::SecondOrder, Some(wn), Some(zeta)) => {
                Some(SecondOrder::new(wn, zeta, plant.uncertainty().tau))
            }
            _ => None,
        };
        Self { sensors, exogenous, servo }
    }

    /// The hardware of `scenario`, or `None` when it has none (the paper's loop: nothing is
    /// built, no stream is seeded).
    pub fn of(scenario: &Scenario, plant: &Plant, noise: &NoiseStream) -> Option<Self> {
        (!Self::is_ideal_scenario(scenario)).then(|| Self::new(scenario, plant, noise))
    }

    /// Whether `scenario` has none of it: ideal sensors, no time-varying disturbance, still
    /// air, the first-order servo.
    pub fn is_ideal_scenario(scenario: &Scenario) -> bool {
        scenario.sensor.is_ideal()
            && scenario.disturbance_signals.iter().all(Option::is_none)
            && scenario.gust.is_none()
            && scenario.servo.model.is_first_order()
    }
}
