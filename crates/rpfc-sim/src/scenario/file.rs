//! The serde mirror of a scenario TOML file. Every table and key is optional and
//! defaults to the paper's value; unknown keys are rejected. Validation happens once, in
//! [`Scenario::try_from`](super::Scenario).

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
    /// Airframe parameters (Table 1 by default).
    #[serde(default)]
    pub airframe: AirframeSection,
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

/// The `[airframe]` table: Table 1 of the paper by default. SI units except the
/// aerodynamic coefficients (per degree).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[allow(missing_docs)]
pub struct AirframeSection {
    pub a_n: f64,
    pub b_n: f64,
    pub c_n: f64,
    pub d_n: f64,
    pub a_m: f64,
    pub b_m: f64,
    pub c_m: f64,
    pub d_m: f64,
    /// Reference area (m^2).
    pub s: f64,
    /// Reference length (m).
    pub d: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Pitch inertia (kg m^2).
    pub iyy: f64,
    /// Servo time constant (s).
    pub tau: f64,
    /// Speed (m/s).
    pub v: f64,
    /// Air density (kg/m^3).
    pub rho: f64,
    /// Mach number.
    pub mach: f64,
    /// Gravity (m/s^2), unused by the model.
    pub g: f64,
}

impl Default for AirframeSection {
    fn default() -> Self {
        AirframeParams::default().into()
    }
}

impl From<AirframeParams> for AirframeSection {
    fn from(p: AirframeParams) -> Self {
        Self {
            a_n: p.a_n,
            b_n: p.b_n,
            c_n: p.c_n,
            d_n: p.d_n,
            a_m: p.a_m,
            b_m: p.b_m,
            c_m: p.c_m,
            d_m: p.d_m,
            s: p.s,
            d: p.d,
            mass: p.mass,
            iyy: p.iyy,
            tau: p.tau,
            v: p.v,
            rho: p.rho,
            mach: p.mach,
            g: p.g,
        }
    }
}

impl From<AirframeSection> for AirframeParams {
    fn from(p: AirframeSection) -> Self {
        Self {
            a_n: p.a_n,
            b_n: p.b_n,
            c_n: p.c_n,
            d_n: p.d_n,
            a_m: p.a_m,
            b_m: p.b_m,
            c_m: p.c_m,
            d_m: p.d_m,
            s: p.s,
            d: p.d,
            mass: p.mass,
            iyy: p.iyy,
            tau: p.tau,
            v: p.v,
            rho: p.rho,
            mach: p.mach,
            g: p.g,
        }
    }
}
