//! Hardware realism: what stands between the paper's ideal loop and one that flies. Part
//! of the world (with [`crate::plant`], [`crate::sensor`], [`crate::reference`]): each
//! file owns its settings types ([`settings`], [`air_data`]) and imports only the world's
//! files and the bottom helpers ([`crate::text`], [`crate::de`]), never the scenario,
//! which builds these types ([`crate::scenario::Scenario::hardware`]).
//!
//! - [`sensors`]: bias, anti-alias filter, quantization, delay and dropouts per channel
//!   (`[sensor.alpha]`, `[sensor.q]`, `[sensor.delta]`);
//! - [`servo`]: a second-order truth servo (`[servo] model = "second-order"`), or the lag
//!   in series with an unmodelled second-order mode (`"lag+second-order"`);
//! - [`exogenous`]: time-varying disturbances (`[disturbance] dN = { kind = ... }`) and
//!   vertical gusts (`[gust]`: Dryden turbulence or a 1-cosine gust);
//! - [`flight`]: the flight condition of a run (`[flight]`: a constant condition or a
//!   profile) and the air data ([`air_data`]) a scheduled controller is told;
//! - the transport delay of the command (`[loop] input_delay`) is the closed loop's own
//!   ([`crate::closed_loop`]).
//!
//! Each has its own seeded stream where it draws ([`crate::sensor::Purpose`]): a sensor
//! table or a gust never changes the measurement-noise draws. With none of these keys a
//! run is the paper's loop, byte for byte.

pub mod air_data;
pub mod exogenous;
pub mod flight;
pub mod sensors;
pub mod servo;
pub mod settings;
pub mod turbulence;

use exogenous::Exogenous;
use sensors::Sensors;
use servo::SecondOrder;

/// The realism of one run.
#[derive(Debug, Clone)]
pub struct Hardware {
    /// The sensor chain.
    pub sensors: Sensors,
    /// Exogenous inputs.
    pub exogenous: Exogenous,
    /// The truth servo with unmodelled dynamics, if the scenario has one.
    pub servo: Option<SecondOrder>,
}
