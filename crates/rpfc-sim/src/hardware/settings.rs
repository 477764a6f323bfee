//! The hardware-realism tables of a scenario file: the sensors (`[sensor.alpha]`,
//! `[sensor.q]`, `[sensor.delta]`), time-varying disturbances (`[disturbance] d1 = {...}`)
//! and gusts (`[gust]`). The servo's model (`[servo] model`) lives with its limits in
//! [`ServoLimits`](crate::plant::ServoLimits). Every key is optional; absent, a run is
//! byte for byte what it was without them. How they act: [`crate::hardware`].

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use crate::reference::Interpolation;

/// One sensor channel between the true state and the controller: the true signal is
/// filtered (first-order anti-alias filter, continuous, run at the integration step),
/// biased, delayed (whole control periods, or any delay in seconds), sampled with the
/// `[noise]` noise, quantized,
/// and sometimes dropped (the controller then receives NaN, the way a flight computer
/// flags a missing sample; the C API's contract).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorChannel {
    /// Constant bias added to the measurement (deg, or deg/s for q): within ±90 (±1000 for q).
    #[serde(skip_serializing_if = "is_zero")]
    pub bias: f64,
    /// Time constant of the first-order anti-alias filter (s), in [0, 10]; 0: none.
    #[serde(skip_serializing_if = "is_zero")]
    pub filter_time_constant: f64,
    /// Transport delay of the measurement (whole control periods), in 0..=1000.
    #[serde(skip_serializing_if = "is_zero_u")]
    pub delay: u32,
    /// Transport delay of the measurement in seconds, any value in [0, 10] (not with
    /// `delay`): the controller receives at `t_k` what the sensor saw at `t_k -
    /// delay_time` (the truth sampled at that instant exactly; a whole number of control
    /// periods is `delay`, byte for byte).
    #[serde(skip_serializing_if = "is_zero")]
    pub delay_time: f64,
    /// Quantization step (least significant bit), in [0, 10] (same unit as the channel);
    /// 0: none. Rounds to the nearest multiple (mid-tread).
    #[serde(skip_serializing_if = "is_zero")]
    pub quantization: f64,
    /// Probability that a sample is dropped, in [0, 1], drawn per sample from the run's
    /// own dropout stream (never the noise stream).
    #[serde(skip_serializing_if = "is_zero")]
    pub dropout_rate: f64,
    /// Times (s) of samples that are dropped: each drops the control instant nearest to it
    /// (times in [0, duration], at most 100 000).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub dropouts: Vec<f64>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0 && v.is_sign_positive()
}
fn is_zero_u(v: &u32) -> bool {
    *v == 0
}

impl SensorChannel {
    /// Whether the channel is the ideal one (the measurement is the state plus noise).
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }

    /// The delay (s) at control period `ts`: `delay` periods or `delay_time`.
    pub fn delay_s(&self, ts: f64) -> f64 {
        f64::from(self.delay) * ts + self.delay_time
    }
}

/// The `[sensor]` tables: one per measured state (absent: ideal).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettings {
    /// Angle of attack (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<SensorChannel>,
    /// Pitch rate (deg/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<SensorChannel>,
    /// Fin deflection (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delta: Option<SensorChannel>,
    /// Air data: the Mach number told to scheduled controllers (needs `[flight]`; see
    /// [`super::air_data`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mach: Option<super::air_data::AirDataSensor>,
    /// Air data: the altitude (m) told to scheduled controllers (needs `[flight]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub altitude: Option<super::air_data::AirDataSensor>,
}

impl SensorSettings {
    /// No table at all.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// The Mach sensor (exact when absent).
    pub fn mach_sensor(&self) -> super::air_data::AirDataSensor {
        self.mach.unwrap_or_default()
    }

    /// The altitude sensor (exact when absent).
    pub fn altitude_sensor(&self) -> super::air_data::AirDataSensor {
        self.altitude.unwrap_or_default()
    }

    /// No table, or only ideal ones (of the state sensors; air data acts only with
    /// `[flight]`).
    pub fn is_ideal(&self) -> bool {
        self.channels().iter().all(|c| c.is_none_or(SensorChannel::is_ideal))
    }

    /// `[alpha, q, delta]`.
    pub fn channels(&self) -> [Option<&SensorChannel>; 3] {
        [self.alpha.as_ref(), self.q.as_ref(), self.delta.as_ref()]
    }
}

/// A time-varying external disturbance on one channel (same unit as the channel's
/// constant: deg/s, deg/s², deg/s). In a scenario file: `d2 = { kind = "sine", ... }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceSignal {
    /// 0 before `time`, `value` from `time` on.
    Step {
        /// The value after the step.
        value: f64,
        /// When (s), in [0, 1e6]. Default 0.
        #[serde(default)]
        time: f64,
    },
    /// `amplitude sin(2π frequency t + phase)`.
    Sine {
        /// Amplitude.
        amplitude: f64,
        /// Frequency (Hz), in [0, 1000].
        frequency: f64,
        /// Phase (rad), within ±1e6. Default 0.
        #[serde(default)]
        phase: f64,
    },
    /// 0 before `start`, `rate (t - start)` after (the value must stay within the
    /// channel's bound until the end of the run).
    Ramp {
        /// Slope (unit per s).
        rate: f64,
        /// When it starts (s), in [0, 1e6]. Default 0.
        #[serde(default)]
        start: f64,
    },
    /// `[t, value]` points, held or linearly interpolated (as a table reference).
    Table {
        /// The points, times strictly increasing, at least one.
        #[serde(deserialize_with = "disturbance_points")]
        points: Vec<[f64; 2]>,
        /// `"hold"` (default) or `"linear"`.
        #[serde(default)]
        interpolation: Interpolation,
    },
}

fn disturbance_points<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
    crate::de::number_pairs(d, "disturbance points", "[t, value]")
}

impl DisturbanceSignal {
    /// The value at `t`.
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Self::Step { value, time } => {
                if t >= *time {
                    *value
                } else {
                    0.0
                }
            }
            Self::Sine { amplitude, frequency, phase } => {
                amplitude * (2.0 * std::f64::consts::PI * frequency * t + phase).sin()
            }
            Self::Ramp { rate, start } => {
                if t > *start {
                    rate * (t - start)
                } else {
                    0.0
                }
            }
            Self::Table { points, interpolation } => crate::reference::table_value(points, *interpolation, t),
        }
    }

    /// The largest |value| over `[0, duration]`.
    pub fn max_abs(&self, duration: f64) -> f64 {
        match self {
            Self::Step { value, .. } => value.abs(),
            Self::Sine { amplitude, .. } => amplitude.abs(),
            Self::Ramp { rate, start } => (rate * (duration - start).max(0.0)).abs(),
            Self::Table { points, .. } => points.iter().map(|p| p[1].abs()).fold(0.0, f64::max),
        }
    }
}

/// One channel of `[disturbance]`: a constant (as the paper) or a signal.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum DisturbanceValue {
    /// A constant (also a campaign's bound).
    Constant(f64),
    /// A time-varying signal (a campaign flies it as is in every run: its bound is 0).
    Signal(DisturbanceSignal),
}

impl Default for DisturbanceValue {
    fn default() -> Self {
        Self::Constant(0.0)
    }
}

impl DisturbanceValue {
    /// The constant part (0 for a signal).
    pub fn constant(&self) -> f64 {
        match self {
            Self::Constant(v) => *v,
            Self::Signal(_) => 0.0,
        }
    }

    /// The signal, if any.
    pub fn signal(&self) -> Option<&DisturbanceSignal> {
        match self {
            Self::Constant(_) => None,
            Self::Signal(s) => Some(s),
        }
    }
}

impl<'de> Deserialize<'de> for DisturbanceValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = DisturbanceValue;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or a table with a kind (step, sine, ramp, table)")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
                Ok(DisturbanceValue::Constant(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
                Ok(DisturbanceValue::Constant(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
                Ok(DisturbanceValue::Constant(v as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
                DisturbanceSignal::deserialize(de::value::MapAccessDeserializer::new(map)).map(DisturbanceValue::Signal)
            }
        }
        d.deserialize_any(V)
    }
}

/// The `[disturbance]` table as written: each channel a number or a signal.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceFile {
    /// Δd1 (deg/s), within ±1000.
    pub d1: DisturbanceValue,
    /// Δd2 (deg/s²), within ±10000.
    pub d2: DisturbanceValue,
    /// Δd3 (deg/s), within ±1000.
    pub d3: DisturbanceValue,
    /// How the constants follow the flight condition: `fixed` (the paper: the values as
    /// written, at every condition) or `dynamic-pressure` (aerodynamic disturbances: the
    /// values are at the airframe's Table 1 condition and scale with it, see
    /// [`DisturbanceScale`]).
    #[serde(skip_serializing_if = "DisturbanceScale::is_fixed")]
    pub scale: DisturbanceScale,
}

/// How `[disturbance]`'s constants follow the flight condition (`[disturbance] scale`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceScale {
    /// The values as written at every condition (the paper's single condition).
    #[default]
    Fixed,
    /// Aerodynamic disturbances: the values are those at the airframe's Table 1
    /// condition (`V0` = 947.6 m/s, `rho0` = 0.654 kg/m³, dynamic pressure `Q0`); at a
    /// condition `(V, rho)` a force `dF = dC_N Q S` gives `d1 = d1_0 (Q / Q0) (V0 / V)`
    /// (its rate `180 dF / (pi m V)`), a moment `dM = dC_m Q S d` gives `d2 = d2_0 (Q /
    /// Q0)`; `d3` (the servo's) is not aerodynamic and kept.
    DynamicPressure,
}

impl DisturbanceScale {
    /// The paper's: the values as written.
    pub fn is_fixed(&self) -> bool {
        *self == Self::Fixed
    }

    /// The factors on `[d1, d2, d3]` at the airspeed `v` (m/s) and density `rho` (kg/m³).
    ///
    /// ```
    /// use rpfc_sim::hardware::settings::DisturbanceScale;
    /// assert_eq!(DisturbanceScale::Fixed.factors(500.0, 0.1), [1.0; 3]);
    /// // Table 1's condition: 1
    /// assert_eq!(DisturbanceScale::DynamicPressure.factors(947.6, 0.654), [1.0; 3]);
    /// // twice the density: twice the dynamic pressure
    /// assert_eq!(DisturbanceScale::DynamicPressure.factors(947.6, 1.308), [2.0, 2.0, 1.0]);
    /// ```
    pub fn factors(&self, v: f64, rho: f64) -> [f64; 3] {
        match self {
            Self::Fixed => [1.0; 3],
            Self::DynamicPressure => {
                let t = rpfc_core::AirframeParams::default();
                [(rho * v) / (t.rho * t.v), (rho * v * v) / (t.rho * t.v * t.v), 1.0]
            }
        }
    }
}

impl DisturbanceFile {
    /// `[d1, d2, d3]`.
    pub fn channels(&self) -> [&DisturbanceValue; 3] {
        [&self.d1, &self.d2, &self.d3]
    }

    /// The constant parts.
    pub fn constants(&self) -> crate::plant::Disturbance {
        crate::plant::Disturbance { d1: self.d1.constant(), d2: self.d2.constant(), d3: self.d3.constant() }
    }

    /// The signals.
    pub fn signals(&self) -> [Option<DisturbanceSignal>; 3] {
        self.channels().map(|c| c.signal().cloned())
    }

    /// The constants replaced by `d` on the channels that are constants (a campaign's
    /// draw); signals kept.
    pub fn with_constants(&self, d: crate::plant::Disturbance) -> Self {
        let set = |old: &DisturbanceValue, v: f64| match old {
            DisturbanceValue::Constant(_) => DisturbanceValue::Constant(v),
            s => s.clone(),
        };
        Self { d1: set(&self.d1, d.d1), d2: set(&self.d2, d.d2), d3: set(&self.d3, d.d3), scale: self.scale }
    }
}

impl From<crate::plant::Disturbance> for DisturbanceFile {
    fn from(d: crate::plant::Disturbance) -> Self {
        Self {
            d1: DisturbanceValue::Constant(d.d1),
            d2: DisturbanceValue::Constant(d.d2),
            d3: DisturbanceValue::Constant(d.d3),
            scale: DisturbanceScale::Fixed,
        }
    }
}

/// The `[gust]` table as written: [`Gust`] once resolved ([`GustFile::resolve`]). A
/// Dryden gust takes either `sigma` and `length`, or an `intensity` whose sigma and scale
/// length follow altitude ([`crate::hardware::turbulence`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", deny_unknown_fields)]
pub enum GustFile {
    /// Continuous turbulence (see [`Gust::Dryden`]).
    #[serde(rename = "dryden")]
    Dryden {
        /// RMS intensity sigma_w (m/s), in [0, 100]; with `length`, not with `intensity`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sigma: Option<f64>,
        /// Scale length L_w (m), in (0, 1e5]; with `sigma`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        length: Option<f64>,
        /// A MIL-F-8785C severity: sigma_w and L_w from the altitude.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        intensity: Option<super::turbulence::Intensity>,
        /// The altitude (m) of `intensity` when the scenario has no `[flight]`, in
        /// [-2000, 32161]; with `[flight]`, its altitude at t = 0 (not this key).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        altitude: Option<f64>,
    },
    /// A discrete gust (see [`Gust::OneMinusCosine`]).
    #[serde(rename = "1-cosine")]
    OneMinusCosine {
        /// Peak gust velocity (m/s), within ±100.
        amplitude: f64,
        /// Whole length of the gust (m), in (0, 1e5].
        length: f64,
        /// When the vehicle enters it (s), in [0, 1e6]. Default 0.
        #[serde(default)]
        start: f64,
    },
}

impl GustFile {
    /// The gust flown, `flight_altitude` the flight condition's altitude at t = 0 (with
    /// `[flight]`); `Err((field, value, expected))` when the keys do not make one.
    pub fn resolve(&self, flight_altitude: Option<f64>) -> Result<Gust, (&'static str, String, &'static str)> {
        match *self {
            Self::OneMinusCosine { amplitude, length, start } => Ok(Gust::OneMinusCosine { amplitude, length, start }),
            Self::Dryden { sigma, length, intensity: None, altitude } => {
                if let Some(a) = altitude {
                    return Err(("gust.altitude", a.to_string(), "only with `intensity` (sigma and length are given)"));
                }
                match (sigma, length) {
                    (Some(sigma), Some(length)) => Ok(Gust::Dryden { sigma, length }),
                    (None, _) => Err((
                        "gust.sigma",
                        "absent".into(),
                        "sigma and length (m/s, m), or an intensity = \"light\" | \"moderate\" | \"severe\"",
                    )),
                    (Some(_), None) => {
                        Err(("gust.length", "absent".into(), "a scale length (m) in (0, 1e5] with sigma"))
                    }
                }
            }
            Self::Dryden { sigma, length, intensity: Some(i), altitude } => {
                if let Some(v) = sigma {
                    return Err((
                        "gust.sigma",
                        v.to_string(),
                        "not with `intensity` (which sets it from the altitude)",
                    ));
                }
                if let Some(v) = length {
                    return Err((
                        "gust.length",
                        v.to_string(),
                        "not with `intensity` (which sets it from the altitude)",
                    ));
                }
                let h = match (flight_altitude, altitude) {
                    (Some(_), Some(a)) => {
                        return Err((
                            "gust.altitude",
                            a.to_string(),
                            "absent with [flight] (its altitude at t = 0 is used)",
                        ))
                    }
                    (Some(h), None) | (None, Some(h)) => h,
                    (None, None) => {
                        return Err((
                            "gust.altitude",
                            "absent".into(),
                            "an altitude (m) in [-2000, 32161] for `intensity` without [flight]",
                        ))
                    }
                };
                if !(-2000.0..=32161.0).contains(&h) {
                    return Err(("gust.altitude", h.to_string(), "an altitude (m) in [-2000, 32161]"));
                }
                let (sigma, length) = i.dryden(h);
                Ok(Gust::Dryden { sigma, length })
            }
        }
    }
}

/// A vertical gust `w_g` (m/s): the `[gust]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", deny_unknown_fields)]
pub enum Gust {
    /// Continuous turbulence: the Dryden vertical form filter of MIL-F-8785C /
    /// MIL-HDBK-1797, `H(s) = sigma sqrt(L / (pi V)) (1 + sqrt(3) (L/V) s) / (1 + (L/V) s)^2`,
    /// driven by its own seeded white-noise stream.
    #[serde(rename = "dryden")]
    Dryden {
        /// RMS intensity sigma_w (m/s), in [0, 100].
        sigma: f64,
        /// Scale length L_w (m), in (0, 1e5]. MIL-F-8785C above 2000 ft: 533.4 (1750 ft).
        length: f64,
    },
    /// A discrete gust: `w = amplitude / 2 (1 - cos(2 pi s / length))` for the distance
    /// `s = V (t - start)` in `[0, length]`, 0 otherwise (its peak at `length / 2`, which is
    /// MIL-F-8785C's gust length d_m).
    #[serde(rename = "1-cosine")]
    OneMinusCosine {
        /// Peak gust velocity (m/s), within ±100.
        amplitude: f64,
        /// Whole length of the gust (m), in (0, 1e5].
        length: f64,
        /// When the vehicle enters it (s), in [0, 1e6]. Default 0.
        #[serde(default)]
        start: f64,
    },
}
