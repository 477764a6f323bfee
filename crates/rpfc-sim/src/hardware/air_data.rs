//! The air-data sensors of the `[sensor]` table ([`super::settings::SensorSettings`]).
//!
//! The air data a scheduled controller is told ([`crate::hardware::flight`]): `[sensor.mach]`
//! and `[sensor.altitude]`, each a constant `bias` and zero-mean Gaussian white `noise`
//! (standard deviation), one sample per control period. They need a flight condition
//! (`[flight]`): without one there is nothing to measure. Their noise is drawn from a
//! stream of its own ([`crate::sensor::Purpose::AirData`]): adding air data never
//! changes the state-measurement noise of a run. Accepted: Mach bias within ±1, noise in
//! [0, 1]; altitude bias within ±5000 m, noise in [0, 5000] m.

use serde::{Deserialize, Serialize};

/// An air-data sensor: the measured value is `truth + bias + noise * z`, `z` standard
/// normal, drawn once per control period.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AirDataSensor {
    /// Constant bias (the quantity's unit: - for Mach, m for altitude). Default 0.
    pub bias: f64,
    /// Standard deviation of the white noise (same unit), >= 0. Default 0.
    pub noise: f64,
}

/// Largest |bias| and noise of the Mach sensor (-).
pub const MACH_SENSOR_MAX: f64 = 1.0;
/// Largest |bias| and noise of the altitude sensor (m).
pub const ALTITUDE_SENSOR_MAX: f64 = 5000.0;
