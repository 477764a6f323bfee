//! The margins of one operating point as reported: the content of `margins.json`
//! (re-exported by [`super`]).

use serde::Serialize;

use super::margins::{GainCrossing, PhaseCrossing};
use super::noise::NoisePrediction;
use super::sensitivity::Peaks;

/// The operating point as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrimReport {
    /// The loop settled.
    pub settled: bool,
    /// Why there are no margins (absent when feasible).
    pub failure: Option<String>,
    /// The plant state `[alpha (deg), q (deg/s), delta (deg)]` at the end of the search.
    pub x: [Option<f64>; 3],
    /// The command (deg).
    pub u: Option<f64>,
    /// The simulated time (s).
    pub time_s: f64,
    /// What the controller receives there: `x` plus the sensor biases.
    pub measured: [Option<f64>; 3],
}

/// `{lower_db, lower_frequency_rad_s, upper_db, upper_frequency_rad_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct GainMargin {
    /// The nearest gain margin below 0 dB (dB).
    pub lower_db: Option<f64>,
    /// Its frequency (rad/s).
    pub lower_frequency_rad_s: Option<f64>,
    /// The nearest gain margin above 0 dB (dB).
    pub upper_db: Option<f64>,
    /// Its frequency (rad/s).
    pub upper_frequency_rad_s: Option<f64>,
}

/// `{deg, frequency_rad_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PhaseMargin {
    /// The phase margin smallest in magnitude (deg).
    pub deg: Option<f64>,
    /// Its gain-crossing frequency (rad/s).
    pub frequency_rad_s: Option<f64>,
}

/// `{s, frequency_rad_s, pm_over_omega_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DelayMargin {
    /// The exact delay margin of the sampled-data loop (s): the smallest continuous delay
    /// at the break point that makes the closed loop unstable ([`super::delay`]); null
    /// when the closed loop is unstable or has no gain crossing.
    pub s: Option<f64>,
    /// The frequency at which the delay-augmented closed loop's pole reaches the unit
    /// circle (rad/s).
    pub frequency_rad_s: Option<f64>,
    /// The classical estimate `min PM / ω_c` over the gain crossings of the discrete loop
    /// (s) (the `s` of earlier releases).
    pub pm_over_omega_s: Option<f64>,
}

/// `{alpha, gain_db: [lo, hi], phase_deg, frequency_rad_s}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DiskMarginReport {
    /// The disk size α.
    pub alpha: Option<f64>,
    /// The disk gain margin `[lower, upper]` (dB); null when unbounded.
    pub gain_db: [Option<f64>; 2],
    /// The disk phase margin (deg).
    pub phase_deg: Option<f64>,
    /// The frequency of the smallest disk (rad/s).
    pub frequency_rad_s: Option<f64>,
}

/// Every crossing.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Crossings {
    /// Gain crossings.
    pub gain: Vec<GainCrossing>,
    /// Phase crossings.
    pub phase: Vec<PhaseCrossing>,
}

/// The margins of one measurement alone, the others closed (`--loop sensors`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopAtATime {
    /// `alpha-sensor`, `q-sensor`, `delta-sensor`.
    #[serde(rename = "loop")]
    pub loop_at: &'static str,
    /// Poles of this loop outside the unit circle.
    pub open_loop_unstable_poles: Option<usize>,
    /// Gain margins.
    pub gain_margin: GainMargin,
    /// Phase margin.
    pub phase_margin: PhaseMargin,
    /// Delay margin (a delay on this measurement alone).
    pub delay_margin: DelayMargin,
    /// Balanced disk margin of this loop.
    pub disk_margin: DiskMarginReport,
    /// `Ms`, `Mt` of this loop.
    pub sensitivity: Peaks,
    /// Every crossing.
    pub crossings: Crossings,
}

/// One nonlinear verification run (see [`super::verify`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verification {
    /// `gain-lower`, `gain-upper` or `delay`.
    pub perturbation: String,
    /// The factor on the margin (0.8 or 1.25; for a delay, the applied delay over the
    /// margin after rounding to the integration step).
    pub factor: f64,
    /// The applied value: the gain (-) or the added delay (s) at the break point (the
    /// plant input's `[loop]` gain and delay, or at a sensor the gain on the measurement's
    /// deviation from the operating point and the delay added to that channel's).
    pub value: f64,
    /// The nonlinear loop was stable (see [`super::verify`]).
    pub stable: bool,
    /// The linear prediction: stable inside the margin.
    pub predicted_stable: bool,
}

/// A margin bisected on the nonlinear loop beside the linear one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bisected {
    /// The linear margin (s or dB).
    pub linear: Option<f64>,
    /// The nonlinear loop's first failing value (s or dB): the unstable end of the
    /// bracket.
    pub nonlinear: Option<f64>,
    /// `[last stable, first unstable]` (s or dB).
    pub bracket: [Option<f64>; 2],
    /// The bracket's width the bisection stopped at (s or dB).
    pub resolution: f64,
    /// Why there is no nonlinear value, if so.
    pub note: Option<&'static str>,
}

/// With `--verify`: the nonlinear loop's own margins at the break point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NonlinearMargins {
    /// Delay at the break point (s).
    pub delay_s: Bisected,
    /// Upper gain margin (dB).
    pub gain_upper_db: Bisected,
    /// Lower gain margin (dB).
    pub gain_lower_db: Bisected,
    /// What was perturbed: `[loop] input_delay / input_gain`, or the measurement.
    pub perturbation: String,
}

/// The margins of one operating point: the content of `margins.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Margins {
    /// The scenario's name.
    pub scenario: String,
    /// The controller's name.
    pub controller: String,
    /// The corner of the uncertainty box (`+-+-++--`, `centre`), or `scenario` for the
    /// scenario's own plant.
    pub signs: String,
    /// The command (deg).
    pub alpha: f64,
    /// Where the loop is broken.
    #[serde(rename = "loop")]
    pub loop_at: &'static str,
    /// The sample time of `L` (s).
    pub dt: f64,
    /// An operating point with margins exists.
    pub trim_feasible: bool,
    /// The operating point.
    pub trim: TrimReport,
    /// The closed loop of the linearization is stable (null without a linearization).
    pub stable: Option<bool>,
    /// Closed-loop poles `[re, im]` (z-plane), by decreasing modulus.
    pub closed_loop_poles: Vec<[f64; 2]>,
    /// Open-loop poles outside the unit circle.
    pub open_loop_unstable_poles: Option<usize>,
    /// Gain margins (`sensors`: the worst of the loop-at-a-time margins).
    pub gain_margin: GainMargin,
    /// Phase margin (`sensors`: the worst loop at a time).
    pub phase_margin: PhaseMargin,
    /// Delay margin (`sensors`: the smallest loop at a time).
    pub delay_margin: DelayMargin,
    /// Balanced disk margin (`sensors`: the multi-loop disk margin, every measurement
    /// perturbed at once).
    pub disk_margin: DiskMarginReport,
    /// Every crossing (`sensors`: in `loop_at_a_time`).
    pub crossings: Crossings,
    /// The hardware in the linear model.
    pub linearized: Vec<String>,
    /// The hardware left out, and why.
    pub not_linearized: Vec<String>,
    /// `Ms`, `Mt` at the break point.
    pub sensitivity: Peaks,
    /// `sensors`: each measurement alone.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub loop_at_a_time: Vec<LoopAtATime>,
    /// One operating point: the noise prediction (null when the closed loop is unstable).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<Option<NoisePrediction>>,
    /// With `--verify`: the nonlinear checks at 0.8x and 1.25x of each margin.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verification: Option<Vec<Verification>>,
    /// With `--verify`: the nonlinear loop's margins, bisected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonlinear_margins: Option<NonlinearMargins>,
}
