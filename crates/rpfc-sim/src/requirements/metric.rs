//! The metrics a requirement can name, their units, and their values read from a
//! margins report or a run's metrics.

use serde::Serialize;

use super::Value;
use crate::analysis::breaks::BreakPoint;
use crate::analysis::Margins;
use crate::metrics::Metrics;

/// A unit: its name in the file and the units a bound may be written in (name, factor
/// to this unit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Unit {
    /// Decibels.
    #[serde(rename = "dB")]
    Db,
    /// Degrees.
    #[serde(rename = "deg")]
    Deg,
    /// Seconds (a bound may be written in `ms`).
    #[serde(rename = "s")]
    S,
    /// Degree-seconds (IAE).
    #[serde(rename = "deg s")]
    DegS,
    /// Square-degree-seconds (ISE).
    #[serde(rename = "deg^2 s")]
    Deg2S,
    /// Percent.
    #[serde(rename = "%")]
    Percent,
    /// No unit (a ratio, a fraction, a flag).
    #[serde(rename = "")]
    None,
}

impl Unit {
    /// The units a bound may be written in, with their factors to this unit.
    pub fn written(self) -> &'static [(&'static str, f64)] {
        match self {
            Unit::Db => &[("dB", 1.0)],
            Unit::Deg => &[("deg", 1.0)],
            Unit::S => &[("s", 1.0), ("ms", 1e-3)],
            Unit::DegS => &[("deg s", 1.0)],
            Unit::Deg2S => &[("deg^2 s", 1.0)],
            Unit::Percent => &[("%", 1.0)],
            Unit::None => &[],
        }
    }

    /// The unit's own name (`""` without one).
    pub fn name(self) -> &'static str {
        self.written().first().map_or("", |w| w.0)
    }
}

/// A margin of the linear analysis (`rpfc margins`) at a break point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum MarginMetric {
    /// Both gain margins: the nearer of the two to 0 dB (dB, as a distance).
    #[serde(rename = "gm")]
    Gm,
    /// The lower gain margin as a distance below 0 dB (dB; -11.3 dB in `margins.csv` is 11.3).
    #[serde(rename = "gm_lower")]
    GmLower,
    /// The upper gain margin (dB).
    #[serde(rename = "gm_upper")]
    GmUpper,
    /// The phase margin (deg).
    #[serde(rename = "pm")]
    Pm,
    /// The exact delay margin of the sampled-data loop (s).
    #[serde(rename = "dm")]
    Dm,
    /// The balanced disk margin's alpha (-).
    #[serde(rename = "disk_alpha")]
    DiskAlpha,
    /// The disk margin's gain margin: the nearer of its two gains to 0 dB (dB).
    #[serde(rename = "disk_gm")]
    DiskGm,
    /// The disk margin's phase margin (deg).
    #[serde(rename = "disk_pm")]
    DiskPm,
    /// The sensitivity peak `Ms = max |S|` (-).
    #[serde(rename = "ms")]
    Ms,
    /// The complementary sensitivity peak `Mt = max |T|` (-).
    #[serde(rename = "mt")]
    Mt,
}

/// Every margin metric: its name, unit and meaning (the docs' table).
pub const MARGIN_METRICS: [(MarginMetric, &str, Unit, &str); 10] = [
    (MarginMetric::Gm, "gm", Unit::Db, "both gain margins: the nearer of the two to 0 dB"),
    (MarginMetric::GmLower, "gm_lower", Unit::Db, "the lower gain margin as a distance below 0 dB"),
    (MarginMetric::GmUpper, "gm_upper", Unit::Db, "the upper gain margin"),
    (MarginMetric::Pm, "pm", Unit::Deg, "the phase margin (the smallest)"),
    (MarginMetric::Dm, "dm", Unit::S, "the exact delay margin of the sampled-data loop"),
    (MarginMetric::DiskAlpha, "disk_alpha", Unit::None, "the balanced disk margin's alpha"),
    (MarginMetric::DiskGm, "disk_gm", Unit::Db, "the disk margin's gain margin (the nearer gain to 0 dB)"),
    (MarginMetric::DiskPm, "disk_pm", Unit::Deg, "the disk margin's phase margin"),
    (MarginMetric::Ms, "ms", Unit::None, "the sensitivity peak max |S|"),
    (MarginMetric::Mt, "mt", Unit::None, "the complementary sensitivity peak max |T|"),
];

/// A metric of a nonlinear run (`rpfc run`'s `metrics.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum RunMetric {
    /// IAE (deg s).
    #[serde(rename = "iae")]
    Iae,
    /// ISE (deg^2 s).
    #[serde(rename = "ise")]
    Ise,
    /// RMS tracking error (deg).
    #[serde(rename = "rms_error")]
    RmsError,
    /// Max |tracking error| (deg).
    #[serde(rename = "max_abs_error")]
    MaxAbsError,
    /// Max |steady offset| over the offset windows (deg).
    #[serde(rename = "offset")]
    Offset,
    /// Max |u| (deg).
    #[serde(rename = "max_abs_u")]
    MaxAbsU,
    /// Total variation of u (deg).
    #[serde(rename = "tv_u")]
    TvU,
    /// Fraction of samples with u at the soft limit (-).
    #[serde(rename = "u_at_limit")]
    UAtLimit,
    /// Recovery time (s).
    #[serde(rename = "recovery_time")]
    RecoveryTime,
    /// The largest 10-90 % rise time of the run's command steps (s).
    #[serde(rename = "rise_time")]
    RiseTime,
    /// The largest overshoot of the run's command steps (%).
    #[serde(rename = "overshoot")]
    Overshoot,
    /// The largest 5 % settling time of the run's command steps (s).
    #[serde(rename = "settling_time")]
    SettlingTime,
    /// 1 when the run has a limit cycle, else 0 (`<= 0`: no limit cycle).
    #[serde(rename = "limit_cycle")]
    LimitCycle,
}

/// Every run metric: its name, unit and meaning (the docs' table).
pub const RUN_METRICS: [(RunMetric, &str, Unit, &str); 13] = [
    (RunMetric::Iae, "iae", Unit::DegS, "integral of |alpha - alpha_c|"),
    (RunMetric::Ise, "ise", Unit::Deg2S, "integral of (alpha - alpha_c)^2"),
    (RunMetric::RmsError, "rms_error", Unit::Deg, "RMS tracking error"),
    (RunMetric::MaxAbsError, "max_abs_error", Unit::Deg, "largest |tracking error|"),
    (RunMetric::Offset, "offset", Unit::Deg, "largest |steady offset| over the offset windows"),
    (RunMetric::MaxAbsU, "max_abs_u", Unit::Deg, "largest |u|"),
    (RunMetric::TvU, "tv_u", Unit::Deg, "total variation of u"),
    (RunMetric::UAtLimit, "u_at_limit", Unit::None, "fraction of samples with u at the soft limit"),
    (RunMetric::RecoveryTime, "recovery_time", Unit::S, "the scenario's recovery time"),
    (RunMetric::RiseTime, "rise_time", Unit::S, "largest 10-90 % rise time of the command steps"),
    (RunMetric::Overshoot, "overshoot", Unit::Percent, "largest overshoot of the command steps"),
    (RunMetric::SettlingTime, "settling_time", Unit::S, "largest 5 % settling time of the command steps"),
    (RunMetric::LimitCycle, "limit_cycle", Unit::None, "1 with a limit cycle, else 0"),
];

/// What a requirement measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Metric {
    /// A linear margin with the loop broken at `at`.
    Margin {
        /// Which margin.
        metric: MarginMetric,
        /// The break point (`--loop`).
        #[serde(serialize_with = "break_name")]
        at: BreakPoint,
    },
    /// A metric of a nonlinear run.
    Run {
        /// Which metric.
        metric: RunMetric,
    },
}

fn break_name<S: serde::Serializer>(at: &BreakPoint, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(at.name())
}

impl Metric {
    /// Its name: `dm@alpha-sensor`, `offset`.
    pub fn name(&self) -> String {
        match self {
            Metric::Margin { metric, at } => format!("{}@{}", margin_entry(*metric).1, at.name()),
            Metric::Run { metric } => run_entry(*metric).1.to_string(),
        }
    }

    /// Its unit.
    pub fn unit(&self) -> Unit {
        match self {
            Metric::Margin { metric, .. } => margin_entry(*metric).2,
            Metric::Run { metric } => run_entry(*metric).2,
        }
    }
}

fn margin_entry(m: MarginMetric) -> &'static (MarginMetric, &'static str, Unit, &'static str) {
    MARGIN_METRICS.iter().find(|e| e.0 == m).expect("every margin metric is listed")
}

fn run_entry(m: RunMetric) -> &'static (RunMetric, &'static str, Unit, &'static str) {
    RUN_METRICS.iter().find(|e| e.0 == m).expect("every run metric is listed")
}

fn distance(v: Option<f64>) -> Value {
    v.map_or(Value::Unbounded, Value::Number)
}

impl MarginMetric {
    /// Its value in a margins report: unavailable without an operating point or with an
    /// unstable linearized loop; unbounded without a crossing of its kind.
    pub fn value(self, m: &Margins) -> Value {
        if !m.trim_feasible {
            let why = m.trim.failure.clone().unwrap_or_else(|| "the loop does not settle".into());
            return Value::Unavailable(format!("no operating point: {why}"));
        }
        if m.stable != Some(true) {
            return Value::Unavailable("the linearized closed loop is unstable".into());
        }
        let gm = &m.gain_margin;
        let nearer = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        match self {
            MarginMetric::Gm => distance(nearer(gm.lower_db.map(|v| -v), gm.upper_db)),
            MarginMetric::GmLower => distance(gm.lower_db.map(|v| -v)),
            MarginMetric::GmUpper => distance(gm.upper_db),
            MarginMetric::Pm => distance(m.phase_margin.deg),
            MarginMetric::Dm => distance(m.delay_margin.s),
            MarginMetric::DiskAlpha => distance(m.disk_margin.alpha),
            MarginMetric::DiskGm => {
                let [lo, hi] = m.disk_margin.gain_db;
                distance(nearer(lo.map(|v| -v), hi))
            }
            MarginMetric::DiskPm => distance(m.disk_margin.phase_deg),
            MarginMetric::Ms => {
                m.sensitivity.ms.map_or(Value::Unavailable("no sensitivity peak".into()), Value::Number)
            }
            MarginMetric::Mt => {
                m.sensitivity.mt.map_or(Value::Unavailable("no sensitivity peak".into()), Value::Number)
            }
        }
    }
}

impl RunMetric {
    /// Its value in a run's metrics: unavailable when the run diverged (but for
    /// `limit_cycle`, which a diverged run also fails), or when the run has no such value.
    pub fn value(self, m: &Metrics) -> Value {
        if m.diverged {
            let at = m.diverged_at.map(|t| format!(" at t = {t} s")).unwrap_or_default();
            return Value::Unavailable(format!("the run diverged{at}"));
        }
        let steps = |f: fn(&crate::metrics::StepInfo) -> Option<f64>, what: &str| {
            if m.steps.is_empty() {
                return Value::Unavailable("the run has no command step".into());
            }
            let mut worst = f64::NEG_INFINITY;
            for (k, s) in m.steps.iter().enumerate() {
                match f(s) {
                    Some(v) => worst = worst.max(v),
                    None => return Value::Unavailable(format!("step {k} (to {} deg): no {what}", s.to)),
                }
            }
            Value::Number(worst)
        };
        match self {
            RunMetric::Iae => Value::Number(m.iae),
            RunMetric::Ise => Value::Number(m.ise),
            RunMetric::RmsError => Value::Number(m.rms_error),
            RunMetric::MaxAbsError => Value::Number(m.max_abs_error),
            RunMetric::Offset => {
                m.max_abs_offset.map_or(Value::Unavailable("the run has no offset window".into()), Value::Number)
            }
            RunMetric::MaxAbsU => Value::Number(m.max_abs_u),
            RunMetric::TvU => Value::Number(m.u_total_variation),
            RunMetric::UAtLimit => Value::Number(m.u_at_limit_fraction),
            RunMetric::RecoveryTime => m.recovery_time.map_or(
                Value::Unavailable("no recovery (never within the band, or not defined)".into()),
                Value::Number,
            ),
            RunMetric::RiseTime => steps(|s| s.rise_time, "rise time"),
            RunMetric::Overshoot => steps(|s| s.overshoot_percent, "overshoot"),
            RunMetric::SettlingTime => steps(|s| s.settling_time, "settling time"),
            RunMetric::LimitCycle => Value::Number(if m.limit_cycle { 1.0 } else { 0.0 }),
        }
    }
}
