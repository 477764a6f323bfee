//! The settings tables of a scenario file (`[noise]`, `[pfc]`, `[ndo]`, `[sdre]`,
//! `[iol_eso]`, `[loop]`, `[metrics]`), each with its documented defaults.

use super::flight::Scheduled;
use super::grid::ScheduledVec;
use super::*;

/// Measurement noise: standard deviations of zero-mean Gaussian white noise, one sample
/// per control period.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// On alpha (deg), in [0, 10]. The paper: 0.1.
    pub alpha: f64,
    /// On q (deg/s), in [0, 10]. The paper: 1.
    pub q: f64,
    /// On delta (deg), in [0, 10]. The paper: 0.1.
    pub delta: f64,
    /// The paper's exception: the alpha noise IOL + ESO gets instead of `alpha` (deg),
    /// in [0, 10]. The paper: 0.01. Absent: IOL + ESO gets the same noise as the others.
    pub iol_eso_alpha: Option<f64>,
    /// Which noise stream of the seed a run draws from (default 0). `rpfc campaign
    /// show-run` writes the campaign run's stream here, so that `rpfc run` flies exactly
    /// that run's noise. Not written when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub stream: u64,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

impl Noise {
    /// `[alpha, q, delta]` standard deviations.
    pub fn std(&self) -> [f64; 3] {
        [self.alpha, self.q, self.delta]
    }
}

/// PFC settings (also used by PFC + NDO).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PfcSettings {
    /// Settling time of the reference trajectory T_r (s), in (0, 100], or a table over
    /// Mach `[[mach, T_r], ...]` (see [`super::flight`]) or a grid over Mach x altitude
    /// (see [`super::grid`]). The paper: 0.2.
    #[serde(deserialize_with = "super::flight::pfc_rise_time")]
    pub rise_time: Scheduled,
    /// Coincidence points (control periods), strictly increasing, 1 to 8 of them, each
    /// in 1..=200. The paper: [7, 8].
    pub coincidence: Vec<u16>,
    /// Number of base functions N_b: 1 = step, 2 = step + ramp, 3 = + parabola. The
    /// paper: 1.
    pub base_functions: u32,
    /// Known delay of the command at the plant input that PFC (and its NDO) compensate
    /// (s), in [0, 8 control periods], any value (beyond the paper; see
    /// [`rpfc_core::control::PfcParams::model_delay`]). Design for the loop's latency:
    /// the computation / transport delay (the truth is `[loop] input_delay`) plus a
    /// delay common to every measurement. Default 0: the paper's PFC. Not written when 0.
    #[serde(skip_serializing_if = "is_zero_f64")]
    pub model_delay: f64,
}

fn is_zero_f64(v: &f64) -> bool {
    *v == 0.0
}

impl Default for PfcSettings {
    fn default() -> Self {
        Self { rise_time: Scheduled::Value(0.2), coincidence: vec![7, 8], base_functions: 1, model_delay: 0.0 }
    }
}

/// NDO settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NdoSettings {
    /// Observer gains `[l_alpha, l_q, l_delta]` (1/s): exactly 3, each in (0, 1e4], or a
    /// grid of them over Mach x altitude ([`super::grid`]). The paper: [20, 30, 40].
    #[serde(deserialize_with = "super::grid::ndo_gains")]
    pub gains: ScheduledVec,
}

impl Default for NdoSettings {
    fn default() -> Self {
        Self { gains: ScheduledVec::Value([20.0, 30.0, 40.0]) }
    }
}

fn sdre_r<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Scheduled, D::Error> {
    super::flight::scheduled(d, "sdre.r")
}
fn control_bandwidth<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Scheduled, D::Error> {
    super::flight::scheduled(d, "iol_eso.control_bandwidth")
}
fn observer_bandwidth<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Scheduled, D::Error> {
    super::flight::scheduled(d, "iol_eso.observer_bandwidth")
}
fn prefilter_bandwidth<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Scheduled, D::Error> {
    super::flight::scheduled(d, "iol_eso.prefilter_bandwidth")
}

/// SDRE settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SdreSettings {
    /// State weights `Q = diag(q)`: exactly 3, each in (0, 1e12], or a grid of them
    /// ([`super::grid`]). The paper: [100, 4, 1].
    #[serde(deserialize_with = "super::grid::sdre_q")]
    pub q: ScheduledVec,
    /// Input weight `R`, in (0, 1e12], or a grid ([`super::grid`]). The paper: 10.
    #[serde(deserialize_with = "sdre_r")]
    pub r: Scheduled,
    /// Warm-start each period's Riccati solve from the previous solution. Default true.
    pub warm_start: bool,
}

impl Default for SdreSettings {
    fn default() -> Self {
        Self { q: ScheduledVec::Value([100.0, 4.0, 1.0]), r: Scheduled::Value(10.0), warm_start: true }
    }
}

/// IOL + ESO settings. Each bandwidth may be a grid over Mach x altitude
/// ([`super::grid`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IolEsoSettings {
    /// Tracking-error bandwidth ω_c (rad/s), in (0, 1e4]. The paper: "10".
    #[serde(deserialize_with = "control_bandwidth")]
    pub control_bandwidth: Scheduled,
    /// ESO bandwidth ω_o (rad/s), in (0, 1e4]. The paper: "100".
    #[serde(deserialize_with = "observer_bandwidth")]
    pub observer_bandwidth: Scheduled,
    /// Reference prefilter bandwidth ω_f (rad/s), in (0, 1e4]. Default 20.
    #[serde(deserialize_with = "prefilter_bandwidth")]
    pub prefilter_bandwidth: Scheduled,
    /// Anti-windup by reference re-initialization. Default true.
    pub anti_windup: bool,
}

impl Default for IolEsoSettings {
    fn default() -> Self {
        Self {
            control_bandwidth: Scheduled::Value(10.0),
            observer_bandwidth: Scheduled::Value(100.0),
            prefilter_bandwidth: Scheduled::Value(20.0),
            anti_windup: true,
        }
    }
}

/// A perturbation of the loop at the plant input, for checking stability margins on the
/// nonlinear loop: the truth plant receives `input_gain * u(t - input_delay)` instead of
/// the controller's command `u(t)` (before `t = 0` the command is the one the run starts
/// from: 0 from rest). The controllers do not know: an NDO still uses its own `u`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopSettings {
    /// Gain on the plant input (-), in (0, 100]. Default 1.
    pub input_gain: f64,
    /// Delay of the plant input (s), in [0, 1], any value (exact: [`crate::closed_loop`]).
    /// Default 0.
    pub input_delay: f64,
}

impl Default for LoopSettings {
    fn default() -> Self {
        Self { input_gain: 1.0, input_delay: 0.0 }
    }
}

impl LoopSettings {
    /// Gain 1 and no delay: the plant receives the command itself.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The delay in RK4 steps of length `h` (s).
    pub fn delay_steps(&self, h: f64) -> usize {
        (self.input_delay / h).round().max(0.0) as usize
    }
}

/// Metric settings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSettings {
    /// Steady-offset windows `[[t0, t1], ...]` (s), each exactly two times with
    /// `0 <= t0 < t1 <= duration`. Absent: the reference's default windows (PAPER-NOTES
    /// for eq 27 / 28).
    #[serde(deserialize_with = "file::offset_windows")]
    pub offset_windows: Option<Vec<[f64; 2]>>,
    /// Start of the recovery measurement (s), in [0, duration): the instant the command
    /// comes back within reach after a saturation (eq 28: 2 s). Absent: no recovery time
    /// is computed.
    pub recovery_from: Option<f64>,
    /// End of the recovery segment (s), in (recovery_from, duration]. Absent: 0.1 s before the next command step after
    /// `recovery_from` (predictive controllers read the command ahead and start moving
    /// before the step), or the end of the run.
    pub recovery_until: Option<f64>,
    /// Recovery band (deg), in (0, 180]: recovered once |error| stays within it until
    /// `recovery_until`. Default 0.5.
    pub recovery_band: Option<f64>,
}

/// The recovery-time definition, resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    /// From (s).
    pub from: f64,
    /// Until (s).
    pub until: f64,
    /// Band (deg).
    pub band: f64,
}
