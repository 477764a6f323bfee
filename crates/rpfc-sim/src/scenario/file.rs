//! The serde mirror of a scenario TOML file. Every table and key is optional and
//! defaults to the paper's value; unknown keys are rejected. Validation happens once, in
//! [`Scenario::validate`](super::Scenario::validate).

use rpfc_core::AirframeParams;
use serde::{Deserialize, Serialize};

use super::{IolEsoSettings, MetricsSettings, NdoSettings, Noise, PfcSettings, SdreSettings};
use crate::plant::{Disturbance, ServoLimits, Uncertainty};
use crate::reference::ReferenceSignal;

/// A scenario file, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name (defaults to the file stem or preset name).
    #[serde(default)]
    pub name: Option<String>,
    /// One line on what the scenario is.
    #[serde(default)]
    pub description: String,
    /// Simulated time (s). Default 10.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Control period Ts (s). Default 0.01.
    #[serde(default = "default_control_period")]
    pub control_period: f64,
    /// RK4 integration step (s); the control period must be a whole multiple of it.
    /// Default 0.001.
    #[serde(default = "default_integration_step")]
    pub integration_step: f64,
    /// Seed of the measurement-noise stream. Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The command alpha_c(t). Default: eq 27.
    #[serde(default = "default_reference")]
    pub reference: ReferenceSignal,
    /// Airframe parameters (Table 1 by default): the `[airframe]` table, keys as the
    /// fields of [`AirframeParams`] (SI units, aerodynamic coefficients per degree).
    #[serde(default)]
    pub airframe: AirframeParams,
    /// Parameter uncertainties of the truth plant (fractions).
    #[serde(default)]
    pub uncertainty: Uncertainty,
    /// External disturbances of the truth plant.
    #[serde(default)]
    pub disturbance: Disturbance,
    /// Measurement noise.
    #[serde(default)]
    pub noise: Noise,
    /// Servo limits.
    #[serde(default)]
    pub servo: ServoLimits,
    /// PFC (and PFC + NDO) parameters.
    #[serde(default)]
    pub pfc: PfcSettings,
    /// NDO parameters.
    #[serde(default)]
    pub ndo: NdoSettings,
    /// SDRE parameters.
    #[serde(default)]
    pub sdre: SdreSettings,
    /// IOL + ESO parameters.
    #[serde(default)]
    pub iol_eso: IolEsoSettings,
    /// Metric settings.
    #[serde(default)]
    pub metrics: MetricsSettings,
}

fn default_duration() -> f64 {
    10.0
}
fn default_control_period() -> f64 {
    0.01
}
fn default_integration_step() -> f64 {
    0.001
}
fn default_seed() -> u64 {
    1
}
fn default_reference() -> ReferenceSignal {
    ReferenceSignal::Eq27
}
