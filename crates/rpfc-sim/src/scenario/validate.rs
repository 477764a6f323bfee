//! [`Scenario::validate`]: every field of a parsed file checked once (finite, within its
//! documented range), the first bad one reported with its name, the value and what is
//! accepted; the world's types are built from the checked values.

use super::*;

impl Scenario {
    /// Validate a parsed file. The first field outside its documented range is reported
    /// (see [`ScenarioFile`] and `docs/scenario-format.md` for every range); the stored file gets the
    /// defaults filled in (`integration_step`).
    pub fn validate(mut file: ScenarioFile, origin: &str, default_name: &str) -> Result<Self, ScenarioError> {
        let c = Checker { origin };
        // the one name rule, for every way a name comes in (the file's `name`, a file's
        // stem, a preset, Python's `from_toml(name=...)`)
        let name = file.name.clone().unwrap_or_else(|| default_name.to_string());
        if let Some(expected) = name_problem(&name) {
            let chars = name.chars().count();
            let from_file = if file.name.is_none() { ", from the file's name: set a `name` key" } else { "" };
            // its first 40 characters, escaped, and how many it has
            let head: String = name.chars().take(40).collect();
            let more = if chars > 40 { "..." } else { "" };
            let value = format!("\"{}{more}\" ({chars} characters{from_file})", crate::text::escape_controls(&head));
            return Err(c.fail("name", value, expected));
        }
        c.label("description", &file.description, usize::MAX)?;
        let [ts_min, ts_max] = CONTROL_PERIOD_RANGE;
        let ts = c.range("control_period", file.control_period, B::In(ts_min), B::In(ts_max), "s")?;
        let duration = file.duration;
        if !(duration.is_finite() && duration >= ts && duration <= MAX_DURATION) {
            return Err(c.fail(
                "duration",
                num(duration),
                &format!("a number in [control_period = {}, {}] s", num(ts), num(MAX_DURATION)),
            ));
        }
        // an error about a value the user never wrote says it is the default
        let (h, h_field) = match file.integration_step {
            Some(h) => (h, "integration_step".to_string()),
            None => (
                file::DEFAULT_INTEGRATION_STEP,
                format!("integration_step (default {})", num(file::DEFAULT_INTEGRATION_STEP)),
            ),
        };
        if !(h.is_finite() && h > 0.0) {
            return Err(c.fail(&h_field, num(h), "a number > 0 s"));
        }
        if h > ts {
            return Err(c.fail(&h_field, num(h), &format!("at most control_period ({} s)", num(ts))));
        }
        let ratio = ts / h;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(c.fail(
                &h_field,
                num(h),
                &format!("a whole fraction of control_period = {} (control_period / integration_step = {ratio} is not an integer)", num(ts)),
            ));
        }
        if ratio > MAX_SUBSTEPS {
            return Err(c.fail(
                &h_field,
                num(h),
                &format!(
                    "at most {MAX_SUBSTEPS} RK4 steps per control period (integration_step >= {})",
                    num(ts / MAX_SUBSTEPS)
                ),
            ));
        }
        if duration / h > MAX_RK4_STEPS {
            return Err(c.fail(
                "duration",
                num(duration),
                &format!(
                    "at most {} RK4 steps of {h_field} = {} s: duration <= {} s",
                    num(MAX_RK4_STEPS),
                    num(h),
                    num(MAX_RK4_STEPS * h)
                ),
            ));
        }
        file.integration_step = Some(h);
        validate_reference(&c, &file.reference.signal)?;
        let a = &file.airframe.params;
        for (field, v) in [
            ("airframe.a_n", a.a_n),
            ("airframe.b_n", a.b_n),
            ("airframe.c_n", a.c_n),
            ("airframe.d_n", a.d_n),
            ("airframe.a_m", a.a_m),
            ("airframe.b_m", a.b_m),
            ("airframe.c_m", a.c_m),
            ("airframe.d_m", a.d_m),
            ("airframe.g", a.g),
        ] {
            c.within(field, v, 1e6, "")?;
        }
        for (field, v, max, unit) in [
            ("airframe.s", a.s, 1e9, "m^2"),
            ("airframe.d", a.d, 1e9, "m"),
            ("airframe.mass", a.mass, 1e9, "kg"),
            ("airframe.iyy", a.iyy, 1e9, "kg m^2"),
            ("airframe.tau", a.tau, 1e9, "s"),
            ("airframe.v", a.v, 1e4, "m/s"),
            ("airframe.rho", a.rho, 10.0, "kg/m^3"),
            ("airframe.mach", a.mach, 20.0, ""),
        ] {
            c.positive(field, v, max, unit)?;
        }
        // the derived coefficients of eq (2) must be finite and non-zero too (e.g. a
        // subnormal tau or mass would make them infinite)
        let af = Airframe::new(file.airframe.params);
        for (what, v) in [
            ("K1 = 180 Q S / (pi m V)", af.k1()),
            ("K2 = 180 Q S d / (pi Iyy)", af.k2()),
            ("b2 = K2 d_m", af.b2()),
            ("1 / tau", 1.0 / af.tau()),
        ] {
            if !v.is_finite() || v == 0.0 {
                return Err(c.fail(
                    "airframe",
                    format!("{what} = {}", num(v)),
                    "parameters whose derived coefficients are finite and non-zero",
                ));
            }
        }
        let (airframe, flight) = match flight::validate_flight(&c, &mut file)? {
            Some((design, plan)) => {
                flight::check_plan_coefficients(&c, &file.airframe.params, &plan)?;
                (design, Some(plan))
            }
            None => (file.airframe.params, None),
        };
        let u = &file.uncertainty;
        c.fraction("uncertainty.f1", u.f1)?;
        c.fraction("uncertainty.b1", u.b1)?;
        c.fraction("uncertainty.f2", u.f2)?;
        c.fraction("uncertainty.b2", u.b2)?;
        c.fraction("uncertainty.tau", u.tau)?;
        validate_hardware::disturbances(&c, &file.disturbance, duration)?;
        let n = &file.noise;
        c.range("noise.alpha", n.alpha, B::In(0.0), B::In(10.0), "deg")?;
        c.range("noise.q", n.q, B::In(0.0), B::In(10.0), "deg/s")?;
        c.range("noise.delta", n.delta, B::In(0.0), B::In(10.0), "deg")?;
        if let Some(v) = n.iol_eso_alpha {
            c.range("noise.iol_eso_alpha", v, B::In(0.0), B::In(10.0), "deg")?;
        }
        let s = &file.servo;
        c.positive("servo.position_limit", s.position_limit, 90.0, "deg")?;
        c.positive("servo.rate_limit", s.rate_limit, 1e5, "deg/s")?;
        c.positive("servo.command_limit", s.command_limit, 90.0, "deg")?;
        validate_hardware::servo(&c, s, h, file.uncertainty.tau)?;
        validate_hardware::sensors(&c, &file.sensor, duration)?;
        let gust = match &file.gust {
            Some(g) => {
                let altitude = flight.as_ref().and_then(|p| p.points().first()).map(|p| p[2]);
                let g = g.resolve(altitude).map_err(|(field, value, expected)| c.fail(field, value, expected))?;
                validate_hardware::gust(&c, &g)?;
                Some(g)
            }
            None => None,
        };
        let p = &file.pfc;
        let fl = flight.is_some();
        flight::check_scheduled(&c, "pfc.rise_time", &p.rise_time, 100.0, "s", fl)?;
        let cp = CoincidencePoints::new(&p.coincidence)
            .map_err(|e| c.fail("pfc.coincidence", format!("{:?}", p.coincidence), e.expected))?;
        let bf = BaseFunctions::from_count(p.base_functions)
            .map_err(|e| c.fail("pfc.base_functions", p.base_functions, e.expected))?;
        if bf.count() > cp.as_slice().len() {
            return Err(c.fail(
                "pfc.base_functions",
                p.base_functions,
                &format!("at most the number of coincidence points ({})", cp.as_slice().len()),
            ));
        }
        let max_delay = rpfc_core::control::MAX_DELAY_PERIODS as f64 * ts;
        c.range("pfc.model_delay", p.model_delay, B::In(0.0), B::In(max_delay), "s (8 control periods)")?;
        let vector = |field: &str, v: &grid::ScheduledVec, max: f64, unit: &str| match v {
            grid::ScheduledVec::Value(v) => {
                for (i, g) in v.iter().enumerate() {
                    c.positive(&format!("{field}[{i}]"), *g, max, unit)?;
                }
                Ok(())
            }
            grid::ScheduledVec::Grid(g) => grid::check_grid(&c, field, g, 3, max, unit, fl),
        };
        vector("ndo.gains", &file.ndo.gains, 1e4, "1/s")?;
        vector("sdre.q", &file.sdre.q, 1e12, "")?;
        flight::check_scheduled(&c, "sdre.r", &file.sdre.r, 1e12, "", fl)?;
        let io = &file.iol_eso;
        flight::check_scheduled(&c, "iol_eso.control_bandwidth", &io.control_bandwidth, 1e4, "rad/s", fl)?;
        flight::check_scheduled(&c, "iol_eso.observer_bandwidth", &io.observer_bandwidth, 1e4, "rad/s", fl)?;
        flight::check_scheduled(&c, "iol_eso.prefilter_bandwidth", &io.prefilter_bandwidth, 1e4, "rad/s", fl)?;
        let m = &file.metrics;
        let offset_windows = match &m.offset_windows {
            Some(w) => {
                for (i, win) in w.iter().enumerate() {
                    let field = format!("metrics.offset_windows[{i}]");
                    if !(win[0].is_finite()
                        && win[1].is_finite()
                        && win[0] >= 0.0
                        && win[0] < win[1]
                        && win[1] <= duration)
                    {
                        return Err(c.fail(
                            &field,
                            format!("{win:?}"),
                            &format!("[t0, t1] with 0 <= t0 < t1 <= duration ({})", num(duration)),
                        ));
                    }
                }
                w.clone()
            }
            // the reference's default windows that fit in the run
            None => file
                .reference
                .signal
                .default_offset_windows(duration)
                .into_iter()
                .filter(|w| w[1] <= duration + 1e-9)
                .collect(),
        };
        let recovery = match m.recovery_from {
            None => {
                if m.recovery_until.is_some() || m.recovery_band.is_some() {
                    return Err(c.fail(
                        "metrics.recovery_from",
                        "(absent)",
                        "a time in [0, duration) when recovery_until or recovery_band is given",
                    ));
                }
                None
            }
            Some(from) => {
                if !(from.is_finite() && from >= 0.0 && from < duration) {
                    return Err(c.fail(
                        "metrics.recovery_from",
                        num(from),
                        &format!("a time in [0, {})", num(duration)),
                    ));
                }
                let until = match m.recovery_until {
                    Some(u) => u,
                    None => {
                        match file.reference.signal.step_times().into_iter().find(|&t| t > from + RECOVERY_LOOKAHEAD) {
                            Some(t) => (t - RECOVERY_LOOKAHEAD).min(duration),
                            None => duration,
                        }
                    }
                };
                if !(until.is_finite() && until > from && until <= duration) {
                    return Err(c.fail(
                        "metrics.recovery_until",
                        num(until),
                        &format!("a time in ({}, {}]", num(from), num(duration)),
                    ));
                }
                let band = c.positive("metrics.recovery_band", m.recovery_band.unwrap_or(0.5), 180.0, "deg")?;
                Some(Recovery { from, until, band })
            }
        };
        let disturbance = validate_hardware::scaled_disturbance(
            &c,
            &file.disturbance,
            &airframe,
            flight.as_ref().is_some_and(|f| f.is_profile()),
        )?;
        let lp = file.loop_settings;
        c.positive("loop.input_gain", lp.input_gain, 100.0, "")?;
        c.range("loop.input_delay", lp.input_delay, B::In(0.0), B::In(1.0), "s")?;
        Ok(Self {
            name,
            description: file.description.clone(),
            duration,
            control_period: ts,
            integration_step: h,
            seed: file.seed,
            reference: file.reference.signal.clone(),
            preview: file.reference.preview(),
            airframe,
            uncertainty: file.uncertainty,
            disturbance,
            disturbance_signals: file.disturbance.signals(),
            sensor: file.sensor.clone(),
            gust,
            noise: file.noise,
            servo: file.servo,
            pfc: file.pfc.clone(),
            ndo: file.ndo.clone(),
            sdre: file.sdre.clone(),
            iol_eso: file.iol_eso.clone(),
            offset_windows,
            recovery,
            loop_settings: lp,
            flight,
            file,
        })
    }
}

fn validate_reference(c: &Checker, r: &ReferenceSignal) -> Result<(), ScenarioError> {
    let time = |field: &str, v: f64| c.range(field, v, B::In(0.0), B::In(MAX_REFERENCE_TIME), "s").map(|_| ());
    match r {
        ReferenceSignal::Eq27 | ReferenceSignal::Eq28 => Ok(()),
        ReferenceSignal::Constant { value } => c.within("reference.value", *value, MAX_ANGLE, "deg").map(|_| ()),
        ReferenceSignal::Step { initial, final_value, time: t } => {
            c.within("reference.initial", *initial, MAX_ANGLE, "deg")?;
            c.within("reference.final", *final_value, MAX_ANGLE, "deg")?;
            time("reference.time", *t)
        }
        ReferenceSignal::Sine { amplitude, frequency, phase, offset, start } => {
            c.within("reference.amplitude", *amplitude, MAX_ANGLE, "deg")?;
            c.within("reference.offset", *offset, MAX_ANGLE, "deg")?;
            if amplitude.abs() + offset.abs() > MAX_ANGLE {
                return Err(c.fail(
                    "reference.amplitude",
                    num(*amplitude),
                    &format!("|offset| + |amplitude| <= {} deg (offset = {})", num(MAX_ANGLE), num(*offset)),
                ));
            }
            c.range("reference.frequency", *frequency, B::In(0.0), B::In(1000.0), "Hz")?;
            c.within("reference.phase", *phase, 1e6, "rad")?;
            time("reference.start", *start)
        }
        ReferenceSignal::Table { points, .. } => {
            if points.is_empty() {
                return Err(c.fail("reference.points", "[]", "at least one [t, value] point"));
            }
            let mut last = f64::NEG_INFINITY;
            for (i, p) in points.iter().enumerate() {
                let field = format!("reference.points[{i}]");
                if !(p[0].is_finite() && p[0] >= 0.0 && p[0] <= MAX_REFERENCE_TIME) {
                    return Err(c.fail(
                        &field,
                        format!("{p:?}"),
                        &format!("[t, value] with t in [0, {}] s", num(MAX_REFERENCE_TIME)),
                    ));
                }
                if !(p[1].is_finite() && p[1].abs() <= MAX_ANGLE) {
                    return Err(c.fail(
                        &field,
                        format!("{p:?}"),
                        &format!("[t, value] with value within ±{} deg", num(MAX_ANGLE)),
                    ));
                }
                if p[0] <= last {
                    return Err(c.fail(&field, format!("{p:?}"), "times strictly increasing"));
                }
                last = p[0];
            }
            Ok(())
        }
    }
}
