//! Validation of the hardware-realism keys ([`crate::hardware::settings`], `[servo] model`).

use super::error::num;
use super::{Checker, ScenarioError, B, MAX_REFERENCE_TIME};
use crate::hardware::settings::{DisturbanceFile, DisturbanceSignal, DisturbanceValue, Gust, SensorSettings};
use crate::plant::{ServoLimits, ServoModel};

/// Most listed dropout times per channel.
const MAX_DROPOUTS: usize = 100_000;

/// The bound and unit of `[d1, d2, d3]`.
const CHANNELS: [(f64, &str); 3] = [(1000.0, "deg/s"), (10_000.0, "deg/s²"), (1000.0, "deg/s")];

/// Each channel's constant within its bound, or its signal's values within it.
pub(super) fn disturbances(c: &Checker, d: &DisturbanceFile, duration: f64) -> Result<(), ScenarioError> {
    for (i, (value, (bound, unit))) in d.channels().into_iter().zip(CHANNELS).enumerate() {
        let field = format!("disturbance.d{}", i + 1);
        match value {
            DisturbanceValue::Constant(v) => {
                c.within(&field, *v, bound, unit)?;
            }
            DisturbanceValue::Signal(s) => signal(c, &field, s, bound, unit, duration)?,
        }
    }
    Ok(())
}

/// The constant disturbances of the truth plant: as written, or (`scale =
/// "dynamic-pressure"`) scaled from the airframe's Table 1 condition to `airframe`'s
/// (the condition at t = 0), each within its channel's bound. The scaling holds a
/// constant flight condition only: a `[flight] profile` or a disturbance signal with it is
/// refused.
pub(super) fn scaled_disturbance(
    c: &Checker,
    d: &DisturbanceFile,
    airframe: &rpfc_core::AirframeParams,
    profile: bool,
) -> Result<crate::plant::Disturbance, ScenarioError> {
    let written = d.constants();
    if d.scale.is_fixed() {
        return Ok(written);
    }
    const SCALED: &str = "\"dynamic-pressure\"";
    if profile {
        return Err(c.fail(
            "disturbance.scale",
            SCALED,
            "\"fixed\" with a [flight] profile (the scaling holds one flight condition: give [flight] mach and altitude)",
        ));
    }
    if let Some(i) = d.channels().iter().position(|v| matches!(v, DisturbanceValue::Signal(_))) {
        return Err(c.fail(
            "disturbance.scale",
            SCALED,
            &format!(
                "\"fixed\" when a channel is a signal (disturbance.d{} is one; the scaling applies to constants)",
                i + 1
            ),
        ));
    }
    let [k1, k2, k3] = d.scale.factors(airframe.v, airframe.rho);
    let scaled = crate::plant::Disturbance { d1: written.d1 * k1, d2: written.d2 * k2, d3: written.d3 * k3 };
    for (i, (v, (bound, unit))) in [scaled.d1, scaled.d2, scaled.d3].into_iter().zip(CHANNELS).enumerate() {
        c.within(&format!("disturbance.d{} scaled to the flight condition", i + 1), v, bound, unit)?;
    }
    Ok(scaled)
}

fn signal(
    c: &Checker,
    field: &str,
    s: &DisturbanceSignal,
    bound: f64,
    unit: &str,
    duration: f64,
) -> Result<(), ScenarioError> {
    let time = |name: &str, v: f64| {
        c.range(&format!("{field}.{name}"), v, B::In(0.0), B::In(MAX_REFERENCE_TIME), "s").map(|_| ())
    };
    match s {
        DisturbanceSignal::Step { value, time: t } => {
            c.within(&format!("{field}.value"), *value, bound, unit)?;
            time("time", *t)
        }
        DisturbanceSignal::Sine { amplitude, frequency, phase } => {
            c.within(&format!("{field}.amplitude"), *amplitude, bound, unit)?;
            c.range(&format!("{field}.frequency"), *frequency, B::In(0.0), B::In(1000.0), "Hz")?;
            c.within(&format!("{field}.phase"), *phase, 1e6, "rad")?;
            Ok(())
        }
        DisturbanceSignal::Ramp { rate, start } => {
            time("start", *start)?;
            let reach = (rate * (duration - start).max(0.0)).abs();
            if !(rate.is_finite() && reach <= bound) {
                return Err(c.fail(
                    &format!("{field}.rate"),
                    num(*rate),
                    &format!(
                        "a slope that stays within ±{} {unit} until the end of the run (|rate| <= {} per s)",
                        num(bound),
                        num(bound / (duration - start).max(1e-9))
                    ),
                ));
            }
            Ok(())
        }
        DisturbanceSignal::Table { points, .. } => {
            if points.is_empty() {
                return Err(c.fail(&format!("{field}.points"), "[]", "at least one [t, value] point"));
            }
            let mut last = f64::NEG_INFINITY;
            for (i, p) in points.iter().enumerate() {
                let f = format!("{field}.points[{i}]");
                if !(p[0].is_finite() && p[0] >= 0.0 && p[0] <= MAX_REFERENCE_TIME && p[0] > last) {
                    return Err(c.fail(
                        &f,
                        format!("{p:?}"),
                        &format!("[t, value] with t in [0, {}] s, times strictly increasing", num(MAX_REFERENCE_TIME)),
                    ));
                }
                if !(p[1].is_finite() && p[1].abs() <= bound) {
                    return Err(c.fail(
                        &f,
                        format!("{p:?}"),
                        &format!("[t, value] with value within ±{} {unit}", num(bound)),
                    ));
                }
                last = p[0];
            }
            Ok(())
        }
    }
}

/// `[servo] model`: the second-order servo (or mode, with `"lag+second-order"`) needs its
/// natural frequency and damping, and the RK4 step must resolve it; the first-order one
/// takes neither.
pub(super) fn servo(c: &Checker, s: &ServoLimits, h: f64, tau_uncertainty: f64) -> Result<(), ScenarioError> {
    let model = match s.model {
        ServoModel::FirstOrder => {
            for (name, v) in [("servo.natural_frequency", s.natural_frequency), ("servo.damping", s.damping)] {
                if let Some(v) = v {
                    return Err(c.fail(
                        name,
                        num(v),
                        "no value with model = \"first-order\" (set model = \"second-order\" or \"lag+second-order\")",
                    ));
                }
            }
            return Ok(());
        }
        ServoModel::SecondOrder => "second-order",
        ServoModel::LagSecondOrder => "lag+second-order",
    };
    let Some(wn) = s.natural_frequency else {
        return Err(c.fail(
            "servo.natural_frequency",
            "(absent)",
            &format!("a natural frequency in (0, 1e4] rad/s with model = \"{model}\""),
        ));
    };
    let Some(zeta) = s.damping else {
        return Err(c.fail(
            "servo.damping",
            "(absent)",
            &format!("a damping ratio in (0, 10] with model = \"{model}\""),
        ));
    };
    c.positive("servo.natural_frequency", wn, 1e4, "rad/s")?;
    c.positive("servo.damping", zeta, 10.0, "")?;
    // RK4 must resolve the servo's fastest pole, wn (zeta + sqrt(zeta^2 - 1)) for an
    // overdamped servo, at the fastest servo the time-constant uncertainty gives
    // (1 - |Δτ|, also a campaign's worst draw); the mode after the lag is not scaled
    let t = tau_uncertainty;
    let scale = match s.model {
        ServoModel::LagSecondOrder => 1.0,
        _ if t.abs() < 1.0 => 1.0 - t.abs(),
        _ => 1.0 + t,
    };
    let fast = wn / scale * (zeta + (zeta * zeta - 1.0).max(0.0).sqrt()).max(1.0);
    if fast * h > 0.5 {
        let du = if s.model == ServoModel::LagSecondOrder {
            String::new()
        } else {
            format!(" and Δτ = ±{}", num(tau_uncertainty.abs()))
        };
        return Err(c.fail(
            "servo.natural_frequency",
            num(wn),
            &format!(
                "a servo whose fastest pole, {} rad/s with damping {}{du}, is at most 0.5 / integration_step = {} rad/s (RK4 resolves the servo; lower integration_step)",
                num((fast * 1e3).round() / 1e3),
                num(zeta),
                num(0.5 / h)
            ),
        ));
    }
    Ok(())
}

/// `[sensor.alpha]`, `[sensor.q]`, `[sensor.delta]`.
pub(super) fn sensors(c: &Checker, s: &SensorSettings, duration: f64) -> Result<(), ScenarioError> {
    for (ch, name, bias_bound, unit) in [
        (s.alpha.as_ref(), "alpha", 90.0, "deg"),
        (s.q.as_ref(), "q", 1000.0, "deg/s"),
        (s.delta.as_ref(), "delta", 90.0, "deg"),
    ] {
        let Some(ch) = ch else { continue };
        let f = |k: &str| format!("sensor.{name}.{k}");
        c.within(&f("bias"), ch.bias, bias_bound, unit)?;
        c.range(&f("filter_time_constant"), ch.filter_time_constant, B::In(0.0), B::In(10.0), "s")?;
        if ch.delay > 1000 {
            return Err(c.fail(&f("delay"), ch.delay, "a whole number of control periods in 0..=1000"));
        }
        c.range(&f("delay_time"), ch.delay_time, B::In(0.0), B::In(10.0), "s")?;
        if ch.delay_time > 0.0 && ch.delay > 0 {
            return Err(c.fail(
                &f("delay_time"),
                num(ch.delay_time),
                &format!(
                    "0 with sensor.{name}.delay = {} (one of the two: whole control periods or seconds)",
                    ch.delay
                ),
            ));
        }
        c.range(&f("quantization"), ch.quantization, B::In(0.0), B::In(10.0), unit)?;
        if ch.quantization > 0.0 && ch.quantization < 1e-9 {
            return Err(c.fail(
                &f("quantization"),
                num(ch.quantization),
                &format!("0 (none) or a step in [1e-9, 10] {unit}"),
            ));
        }
        c.range(&f("dropout_rate"), ch.dropout_rate, B::In(0.0), B::In(1.0), "")?;
        if ch.dropouts.len() > MAX_DROPOUTS {
            return Err(c.fail(&f("dropouts"), format!("{} times", ch.dropouts.len()), "at most 100000 times"));
        }
        for (i, t) in ch.dropouts.iter().enumerate() {
            c.range(&format!("sensor.{name}.dropouts[{i}]"), *t, B::In(0.0), B::In(duration), "s")?;
        }
    }
    Ok(())
}

/// `[gust]`.
pub(super) fn gust(c: &Checker, g: &Gust) -> Result<(), ScenarioError> {
    match g {
        Gust::Dryden { sigma, length } => {
            c.range("gust.sigma", *sigma, B::In(0.0), B::In(100.0), "m/s")?;
            c.positive("gust.length", *length, 1e5, "m")?;
        }
        Gust::OneMinusCosine { amplitude, length, start } => {
            c.within("gust.amplitude", *amplitude, 100.0, "m/s")?;
            c.positive("gust.length", *length, 1e5, "m")?;
            c.range("gust.start", *start, B::In(0.0), B::In(MAX_REFERENCE_TIME), "s")?;
        }
    }
    Ok(())
}
