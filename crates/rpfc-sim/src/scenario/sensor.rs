//! The `[sensor.*]` tables: what the controllers' sensors add to the truth.
//!
//! Here the air data a scheduled controller is told ([`crate::flight`]): `[sensor.mach]`
//! and `[sensor.altitude]`, each a constant `bias` and zero-mean Gaussian white `noise`
//! (standard deviation), one sample per control period. They need a flight condition
//! (`[flight]`): without one there is nothing to measure. Their noise is drawn from a
//! stream of its own ([`crate::sensor::NoiseStream::air_data`]): adding air data never
//! changes the state-measurement noise of a run.
//!
//! The table is meant to hold the state sensors too (`[sensor.alpha]` and the like): each
//! sensor is an optional member, absent by default, and an absent `[sensor]` is not
//! written back.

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

/// The `[sensor]` table.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettings {
    /// `[sensor.mach]`: the Mach number told to the controllers; bias within ±1, noise in
    /// [0, 1]. Absent: exact.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mach: Option<AirDataSensor>,
    /// `[sensor.altitude]`: the altitude (m) told to the controllers; bias within ±5000 m,
    /// noise in [0, 5000] m. Absent: exact.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub altitude: Option<AirDataSensor>,
}

impl SensorSettings {
    /// No sensor given (the table is then not written).
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// The Mach sensor (exact when absent).
    pub fn mach_sensor(&self) -> AirDataSensor {
        self.mach.unwrap_or_default()
    }

    /// The altitude sensor (exact when absent).
    pub fn altitude_sensor(&self) -> AirDataSensor {
        self.altitude.unwrap_or_default()
    }
}

/// Largest |bias| and noise of the Mach sensor (-).
pub const MACH_SENSOR_MAX: f64 = 1.0;
/// Largest |bias| and noise of the altitude sensor (m).
pub const ALTITUDE_SENSOR_MAX: f64 = 5000.0;
