//! Reference signals `alpha_c(t)` (deg).
//!
//! * `eq27`: 15 deg for t < 2 s, -10 for t < 4, 0 for t < 6, then 10 sin(2π t / 3).
//! * `eq28`: 25 for t < 2, -10 for t < 4, 0 after (the saturation test).
//! * `constant`: `value`.
//! * `step`: `initial` before `time`, `final` from `time` on.
//! * `sine`: `offset + amplitude sin(2π frequency (t - start) + phase)` from `start` on,
//!   `offset` before.
//! * `table`: a list of `[t, value]` points, held (`interpolation = "hold"`, the default)
//!   or linearly interpolated (`"linear"`); the first value before the first point, the
//!   last after the last.
//!
//! Every signal can say where its command steps are, which sets the default windows of
//! the steady-offset metric.

use serde::{Deserialize, Serialize};

/// How a tabulated reference is interpolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Hold each value until the next point (a staircase).
    #[default]
    Hold,
    /// Linear between points.
    Linear,
}

/// A reference signal. In a scenario file: a `[reference]` table with a `kind` key.
///
/// Accepted (checked by [`Scenario::validate`](crate::scenario::Scenario::validate)):
/// every angle within ±90 deg (for `sine`, `|offset| + |amplitude| <= 90`), every time
/// finite in [0, 1e6] s, frequency in [0, 1000] Hz, phase within ±1e6 rad. Unknown keys
/// are rejected for every kind, `eq27` and `eq28` included.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields, try_from = "RawReference")]
pub enum ReferenceSignal {
    /// The paper's eq (27).
    Eq27,
    /// The paper's eq (28).
    Eq28,
    /// A constant command.
    Constant {
        /// Value (deg), within ±90.
        value: f64,
    },
    /// A single step.
    Step {
        /// Value before the step (deg), within ±90. Default 0.
        #[serde(default)]
        initial: f64,
        /// Value from the step on (deg), within ±90.
        #[serde(rename = "final")]
        final_value: f64,
        /// Step time (s), in [0, 1e6]. Default 0.
        #[serde(default)]
        time: f64,
    },
    /// A sine wave.
    Sine {
        /// Amplitude (deg), with `|offset| + |amplitude| <= 90`.
        amplitude: f64,
        /// Frequency (Hz), in [0, 1000].
        frequency: f64,
        /// Phase (rad), within ±1e6. Default 0.
        #[serde(default)]
        phase: f64,
        /// Offset (deg), with `|offset| + |amplitude| <= 90`. Default 0.
        #[serde(default)]
        offset: f64,
        /// Start time (s), in [0, 1e6]. Default 0.
        #[serde(default)]
        start: f64,
    },
    /// A tabulated list of `[t (s), value (deg)]` points, times strictly increasing.
    Table {
        /// The points: each exactly `[t, value]`, t in [0, 1e6] s, value within ±90 deg;
        /// at least one.
        points: Vec<[f64; 2]>,
        /// Hold or linear.
        #[serde(default)]
        interpolation: Interpolation,
    },
}

/// What a `[reference]` table is read as. Unlike unit variants of an internally tagged
/// enum (which ignore every other key), the empty struct variants `Eq27 {}` and
/// `Eq28 {}` reject unknown keys; fixed-size pairs must have exactly two elements.
#[derive(Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum RawReference {
    Eq27 {
        #[serde(default, deserialize_with = "preview_flag")]
        preview: Option<bool>,
    },
    Eq28 {
        #[serde(default, deserialize_with = "preview_flag")]
        preview: Option<bool>,
    },
    Constant {
        #[serde(default, deserialize_with = "preview_flag")]
        preview: Option<bool>,
        value: f64,
    },
    Step {
        #[serde(default, deserialize_with = "preview_flag")]
        preview: Option<bool>,
        #[serde(default)]
        initial: f64,
        #[serde(rename = "final")]
        final_value: f64,
        #[serde(default)]
        time: f64,
    },
    Sine {
        #[serde(default, deserialize_with = "preview_flag")]
        preview: Option<bool>,
        amplitude: f64,
        frequency: f64,
        #[serde(default)]
        phase: f64,
        #[serde(default)]
        offset: f64,
        #[serde(default)]
        start: f64,
    },
    Table {
        #[serde(default, deserialize_with = "preview_flag")]
        preview: Option<bool>,
        #[serde(deserialize_with = "reference_points")]
        points: Vec<[f64; 2]>,
        #[serde(default)]
        interpolation: Interpolation,
    },
}

fn reference_points<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<[f64; 2]>, D::Error> {
    crate::de::number_pairs(d, "reference.points", "[t, value]")
}

fn preview_flag<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
    bool::deserialize(d).map(Some).map_err(|e| serde::de::Error::custom(format_args!("reference.preview: {e}")))
}

impl RawReference {
    /// The signal and the `preview` key.
    fn split(self) -> (ReferenceSignal, Option<bool>) {
        use ReferenceSignal as R;
        match self {
            RawReference::Eq27 { preview } => (R::Eq27, preview),
            RawReference::Eq28 { preview } => (R::Eq28, preview),
            RawReference::Constant { preview, value } => (R::Constant { value }, preview),
            RawReference::Step { preview, initial, final_value, time } => {
                (R::Step { initial, final_value, time }, preview)
            }
            RawReference::Sine { preview, amplitude, frequency, phase, offset, start } => {
                (R::Sine { amplitude, frequency, phase, offset, start }, preview)
            }
            RawReference::Table { preview, points, interpolation } => (R::Table { points, interpolation }, preview),
        }
    }
}

impl TryFrom<RawReference> for ReferenceSignal {
    type Error = &'static str;
    fn try_from(r: RawReference) -> Result<Self, Self::Error> {
        match r.split() {
            (s, None) => Ok(s),
            (_, Some(_)) => Err("preview: only in a scenario's [reference] table"),
        }
    }
}

/// A scenario's `[reference]` table: the signal, and whether the controllers may read it
/// ahead (`preview`, default true: the paper's setting, in which PFC's coincidence points
/// read the command 70 and 80 ms ahead; SDRE and IOL + ESO never look ahead). With
/// `preview = false` every controller sees only the command up to the current instant
/// ([`NoPreview`]): a pilot's stick, not a known trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "RawReference")]
pub struct ReferenceSpec {
    /// The signal.
    #[serde(flatten)]
    pub signal: ReferenceSignal,
    /// `preview` as written (absent: true).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preview: Option<bool>,
}

impl ReferenceSpec {
    /// Whether the controllers may read the command ahead.
    pub fn preview(&self) -> bool {
        self.preview.unwrap_or(true)
    }
}

impl From<RawReference> for ReferenceSpec {
    fn from(r: RawReference) -> Self {
        let (signal, preview) = r.split();
        Self { signal, preview }
    }
}

impl From<ReferenceSignal> for ReferenceSpec {
    fn from(signal: ReferenceSignal) -> Self {
        Self { signal, preview: None }
    }
}

/// A controller that sees the command only up to the current instant: `reference(t')`
/// for `t' > t` is `reference(t)`.
#[derive(Debug, Clone)]
pub struct NoPreview<C>(pub C);

/// The reference frozen at `now`.
pub struct Frozen<'a> {
    /// The signal.
    pub reference: &'a dyn rpfc_core::Reference,
    /// The current instant (s).
    pub now: f64,
}

impl rpfc_core::Reference for Frozen<'_> {
    fn value(&self, t: f64) -> f64 {
        self.reference.value(t.min(self.now))
    }
}

impl<C: rpfc_core::Controller> rpfc_core::Controller for NoPreview<C> {
    fn update(&mut self, t: f64, meas: &rpfc_core::Measurement, reference: &dyn rpfc_core::Reference) -> f64 {
        self.0.update(t, meas, &Frozen { reference, now: t })
    }
    fn reset(&mut self) {
        self.0.reset();
    }
    fn telemetry(&self) -> rpfc_core::Telemetry {
        self.0.telemetry()
    }
}

impl ReferenceSignal {
    /// `alpha_c(t)` in deg.
    ///
    /// ```
    /// use rpfc_sim::reference::ReferenceSignal;
    /// let r = ReferenceSignal::Eq27;
    /// assert_eq!((r.value(1.0), r.value(3.0), r.value(5.0)), (15.0, -10.0, 0.0));
    /// assert!((r.value(6.75) - 10.0).abs() < 1e-12); // 10 sin(2 pi t / 3) at its peak
    /// ```
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Self::Eq27 => {
                if t < 2.0 {
                    15.0
                } else if t < 4.0 {
                    -10.0
                } else if t < 6.0 {
                    0.0
                } else {
                    10.0 * (2.0 * std::f64::consts::PI * t / 3.0).sin()
                }
            }
            Self::Eq28 => {
                if t < 2.0 {
                    25.0
                } else if t < 4.0 {
                    -10.0
                } else {
                    0.0
                }
            }
            Self::Constant { value } => *value,
            Self::Step { initial, final_value, time } => {
                if t < *time {
                    *initial
                } else {
                    *final_value
                }
            }
            Self::Sine { amplitude, frequency, phase, offset, start } => {
                if t < *start {
                    *offset
                } else {
                    offset + amplitude * (2.0 * std::f64::consts::PI * frequency * (t - start) + phase).sin()
                }
            }
            Self::Table { points, interpolation } => table_value(points, *interpolation, t),
        }
    }

    /// Times (s) at which the command jumps, in increasing order.
    pub fn step_times(&self) -> Vec<f64> {
        match self {
            Self::Eq27 => vec![2.0, 4.0, 6.0],
            Self::Eq28 => vec![2.0, 4.0],
            Self::Constant { .. } | Self::Sine { .. } => vec![],
            Self::Step { time, .. } => vec![*time],
            Self::Table { points, interpolation } => match interpolation {
                Interpolation::Hold => points.iter().skip(1).map(|p| p[0]).collect(),
                Interpolation::Linear => vec![],
            },
        }
    }

    /// The default steady-offset windows `[t0, t1]` for a run of `duration` s: the
    /// windows of PAPER-NOTES for eq 27 and eq 28; for other signals, `[t - 0.5, t - 0.1]`
    /// before each command step and `[T - 0.5, T]` at the end, for the constant segments.
    pub fn default_offset_windows(&self, duration: f64) -> Vec<[f64; 2]> {
        match self {
            Self::Eq27 => vec![[1.5, 1.9], [3.5, 3.9], [5.5, 5.9]],
            Self::Eq28 => vec![[3.5, 3.9], [5.5, 5.9], [9.5, 10.0]],
            Self::Sine { .. } => vec![],
            Self::Table { interpolation: Interpolation::Linear, .. } => vec![],
            _ => {
                let mut w: Vec<[f64; 2]> = self
                    .step_times()
                    .into_iter()
                    .filter(|&t| t - 0.5 >= 0.0 && t <= duration)
                    .map(|t| [t - 0.5, t - 0.1])
                    .collect();
                if duration >= 0.5 {
                    w.push([duration - 0.5, duration]);
                }
                w
            }
        }
    }
}

impl rpfc_core::Reference for ReferenceSignal {
    fn value(&self, t: f64) -> f64 {
        ReferenceSignal::value(self, t)
    }
}

pub(crate) fn table_value(points: &[[f64; 2]], interpolation: Interpolation, t: f64) -> f64 {
    let Some(first) = points.first() else {
        return 0.0;
    };
    if t < first[0] {
        return first[1];
    }
    // index of the last point with time <= t
    let idx = points.partition_point(|p| p[0] <= t).saturating_sub(1);
    let p0 = points[idx];
    match (interpolation, points.get(idx + 1)) {
        (Interpolation::Linear, Some(p1)) => p0[1] + (p1[1] - p0[1]) * (t - p0[0]) / (p1[0] - p0[0]),
        _ => p0[1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_signals() {
        let r = ReferenceSignal::Eq27;
        assert_eq!(r.value(0.0), 15.0);
        assert_eq!(r.value(1.999), 15.0);
        assert_eq!(r.value(2.0), -10.0);
        assert_eq!(r.value(5.0), 0.0);
        assert!((r.value(6.75) - 10.0 * (2.0 * std::f64::consts::PI * 6.75 / 3.0).sin()).abs() < 1e-12);
        let r = ReferenceSignal::Eq28;
        assert_eq!(r.value(1.0), 25.0);
        assert_eq!(r.value(3.0), -10.0);
        assert_eq!(r.value(9.0), 0.0);
    }

    #[test]
    fn table_hold_and_linear() {
        let points = vec![[1.0, 2.0], [2.0, 4.0], [4.0, 0.0]];
        let hold = ReferenceSignal::Table { points: points.clone(), interpolation: Interpolation::Hold };
        let lin = ReferenceSignal::Table { points, interpolation: Interpolation::Linear };
        assert_eq!(hold.value(0.0), 2.0);
        assert_eq!(hold.value(1.5), 2.0);
        assert_eq!(hold.value(3.0), 4.0);
        assert_eq!(hold.value(9.0), 0.0);
        assert_eq!(lin.value(1.5), 3.0);
        assert_eq!(lin.value(3.0), 2.0);
        assert_eq!(lin.value(9.0), 0.0);
        assert_eq!(hold.step_times(), vec![2.0, 4.0]);
    }
}
