//! Hardware realism (`[sensor.*]`, `[servo] model`, `[disturbance]` signals, `[gust]`,
//! `[loop] input_delay`) against independent references: byte identity when zero, a
//! pure shift for the delay, the Dryden model's variance and spectrum, and the NDO's
//! transfer function on a sinusoidal disturbance.

use rpfc_core::{Controller, Measurement, Reference, Telemetry};
use rpfc_sim::closed_loop::{simulate, Sample};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::hardware::exogenous::Exogenous;
use rpfc_sim::hardware::settings::Gust;
use rpfc_sim::plant::Plant;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

fn fig(preset: &str, extra: &str) -> Scenario {
    let base = rpfc_sim::scenario::presets::get(preset).unwrap();
    Scenario::from_toml(&format!("{base}\n{extra}"), "test.toml", "test").unwrap()
}

fn fly(sc: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    let mut c = kind.build(sc).unwrap();
    simulate(sc, &sc.plant(), &mut c, kind.noise_std(sc), &mut NoiseStream::new(sc.seed, 0)).samples
}

fn same_bits(a: &[Sample], b: &[Sample]) -> bool {
    let bits = |s: &Sample| {
        let mut v = vec![s.t, s.alpha_ref, s.u];
        v.extend(s.x);
        v.extend(s.meas);
        v.extend(s.d);
        v.extend(s.d_hat.unwrap_or([0.0; 3]));
        v.into_iter().map(f64::to_bits).collect::<Vec<_>>()
    };
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| bits(x) == bits(y))
}

/// Every new key at zero (or at the value that means "as before") gives the trace of the
/// scenario without it, bit for bit, with noise on (fig4) and off (fig2).
#[test]
fn zero_valued_keys_give_identical_traces() {
    // fig2's disturbances written as steps at t = 0 equal its constants at every t >= 0
    let zero = "[sensor.alpha]\nbias = 0.0\nfilter_time_constant = 0.0\ndelay = 0\nquantization = 0.0\n\
                dropout_rate = 0.0\n[sensor.q]\nbias = 0.0\n[sensor.delta]\ndropouts = []\n\
                [gust]\nkind = \"dryden\"\nsigma = 0.0\nlength = 533.4\n[loop]\ninput_delay = 0.0\n";
    for preset in ["fig2", "fig4"] {
        let base = Scenario::load(preset).unwrap();
        let sc = fig(preset, zero);
        assert!(sc.gust.is_some() && sc.sensor.alpha.is_some());
        // d1 written as a step at t = 0 equals the constant at every t >= 0
        let text = rpfc_sim::scenario::presets::get(preset)
            .unwrap()
            .replace("d1 = 0.0686", "d1 = { kind = \"step\", value = 0.0686, time = 0.0 }");
        let stepped = Scenario::from_toml(&text, "t.toml", "t").unwrap();
        assert!(stepped.disturbance_signals[0].is_some() && stepped.disturbance.d1 == 0.0);
        for kind in ControllerKind::ALL {
            let want = fly(&base, kind);
            assert!(same_bits(&want, &fly(&sc, kind)), "{preset} {kind}: zero-valued keys changed the trace");
            assert!(same_bits(&want, &fly(&stepped, kind)), "{preset} {kind}: a step at 0 is not the constant");
        }
    }
}

/// A controller that replays a command sequence, `commands[k]` at instant `k`.
struct Replay(Vec<f64>, usize);

impl Controller for Replay {
    fn update(&mut self, _t: f64, _m: &Measurement, _r: &dyn Reference) -> f64 {
        let u = self.0.get(self.1).copied().unwrap_or(0.0);
        self.1 += 1;
        u
    }
    fn reset(&mut self) {
        self.1 = 0;
    }
    fn telemetry(&self) -> Telemetry {
        Telemetry::default()
    }
}

/// `[loop] input_delay = k h` is a pure shift of the command: the delayed loop's states
/// equal those of the undelayed plant fed the recorded commands `k h` later, for a whole
/// number of control periods (replayed through the loop) and for a fraction of one
/// (integrated here with the plant's RK4, independently of the loop's delay line).
#[test]
fn input_delay_is_a_pure_shift_of_the_command() {
    let delayed = fig("fig2", "[loop]\ninput_delay = 0.02");
    let run = fly(&delayed, ControllerKind::PfcNdo);
    let mut shifted = vec![0.0, 0.0];
    shifted.extend(run.iter().map(|s| s.u));
    let plain = Scenario::load("fig2").unwrap();
    let mut replay = Replay(shifted, 0);
    let open = simulate(&plain, &plain.plant(), &mut replay, [0.0; 3], &mut NoiseStream::new(1, 0)).samples;
    assert_eq!(open.len(), run.len());
    for (a, b) in run.iter().zip(&open) {
        assert_eq!(a.x, b.x, "t = {}", a.t);
    }
    // 3 ms: three RK4 steps into each period
    let delayed = fig("fig2", "[loop]\ninput_delay = 0.003");
    let run = fly(&delayed, ControllerKind::PfcNdo);
    let plant: Plant = delayed.plant();
    let h = delayed.integration_step;
    let mut x = rpfc_core::Vector3::zeros();
    for (k, s) in run.iter().enumerate() {
        assert!((s.x[0] - x[0]).abs() < 1e-9 && (s.x[2] - x[2]).abs() < 1e-9, "t = {}: {:?} vs {x}", s.t, s.x);
        for j in 0..10 {
            // the input during sub-step j of period k: u of the period 3 ms earlier
            let n = (k * 10 + j) as i64 - 3;
            let u = if n < 0 { 0.0 } else { run[(n / 10) as usize].u };
            x = plant.rk4_step(&x, u, h);
        }
    }
}

/// One-sided PSD over angular frequency of a sampled signal at `omega` (rad/s), by Welch
/// averaging of Hann-windowed segments, evaluated at single frequencies (Goertzel-like).
fn psd(x: &[f64], dt: f64, seg: usize, omega: f64) -> f64 {
    let window: Vec<f64> =
        (0..seg).map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / seg as f64).cos()).collect();
    let u: f64 = window.iter().map(|w| w * w).sum::<f64>() / seg as f64;
    let (c, s) = (omega * dt).sin_cos();
    let mut acc = 0.0;
    let mut count = 0;
    for chunk in x.chunks_exact(seg) {
        let mean = chunk.iter().sum::<f64>() / seg as f64;
        let (mut re, mut im) = (0.0, 0.0);
        let (mut cr, mut ci) = (1.0, 0.0); // e^{-i omega dt n}
        for (v, w) in chunk.iter().zip(&window) {
            let y = (v - mean) * w;
            re += y * cr;
            im += y * ci;
            let nr = cr * s + ci * c;
            let ni = ci * s - cr * c;
            (cr, ci) = (nr, ni);
        }
        acc += re * re + im * im;
        count += 1;
    }
    // two-sided per Hz: dt |X|^2 / (N U); one-sided per rad/s: 2 / (2 pi) of it
    let two_sided = dt * acc / (count as f64 * seg as f64 * u);
    two_sided / std::f64::consts::PI
}

/// The Dryden gust: the output variance is sigma^2 (within 5 %) and its spectrum is the
/// model's (the fitted half-power frequency within 10 %, and the level within 15 %).
#[test]
fn dryden_variance_and_spectrum_match_the_model() {
    let (v, sigma, length) = (947.6, 3.0, 100.0);
    let h = 1e-3;
    let mut ex = Exogenous::new([None, None, None], Some(Gust::Dryden { sigma, length }), v, h, NoiseStream::new(7, 0));
    let n = 1_200_000;
    let mut w = Vec::with_capacity(n);
    for k in 0..n {
        ex.step(k as f64 * h, h);
        w.push(ex.gust_velocity());
    }
    let mean = w.iter().sum::<f64>() / n as f64;
    let var = w.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
    assert!((var / (sigma * sigma) - 1.0).abs() < 0.05, "variance {var} vs {}", sigma * sigma);
    let tc = length / v;
    let model = |om: f64, t: f64| {
        sigma * sigma * t / std::f64::consts::PI * (1.0 + 3.0 * (t * om).powi(2)) / (1.0 + (t * om).powi(2)).powi(2)
    };
    let corner = (2.0 + 5f64.sqrt()).sqrt() / tc;
    let omegas: Vec<f64> = (0..30).map(|i| corner * 0.1 * 100f64.powf(i as f64 / 29.0)).collect();
    let est: Vec<f64> = omegas.iter().map(|&om| psd(&w, h, 1 << 14, om)).collect();
    // level at low frequency
    let low = est[..5].iter().sum::<f64>() / 5.0;
    let low_model = omegas[..5].iter().map(|&om| model(om, tc)).sum::<f64>() / 5.0;
    assert!((low / low_model - 1.0).abs() < 0.15, "low-frequency level {low} vs {low_model}");
    // fit the time scale T (the level fixed by sigma): least squares in log
    let cost = |t: f64| -> f64 { omegas.iter().zip(&est).map(|(&om, e)| (e.ln() - model(om, t).ln()).powi(2)).sum() };
    let best = (0..=400).map(|i| tc * (0.5 + i as f64 / 400.0)).min_by(|a, b| cost(*a).total_cmp(&cost(*b))).unwrap();
    let fitted_corner = (2.0 + 5f64.sqrt()).sqrt() / best;
    assert!((fitted_corner / corner - 1.0).abs() < 0.10, "corner {fitted_corner} rad/s vs {corner}");
}

/// A 2 Hz sinusoidal d2 on the nominal plant without noise, PFC + NDO holding a constant
/// command: the NDO's d2 estimate is the disturbance through the observer's discrete
/// transfer function `(1 - a) z / (z - a)` times the period average `(1 - z^-1) / (s Ts)`
/// (`a = e^{-l Ts}`), in gain (within 3 %) and lag (within 2 ms).
#[test]
fn ndo_follows_a_sine_disturbance_as_its_transfer_function_says() {
    let f = 2.0;
    let amp = 100.0;
    let text = format!(
        "duration = 10.0\n[reference]\nkind = \"constant\"\nvalue = 5.0\n\
         [disturbance]\nd2 = {{ kind = \"sine\", amplitude = {amp}, frequency = {f} }}\n"
    );
    let sc = Scenario::from_toml(&text, "sine.toml", "sine").unwrap();
    let run = fly(&sc, ControllerKind::PfcNdo);
    let om = 2.0 * std::f64::consts::PI * f;
    let ts = sc.control_period;
    // least-squares fit of d2_hat = A sin(om t) + B cos(om t) + C over whole periods after 2 s
    let pts: Vec<(f64, f64)> =
        run.iter().filter(|s| s.t >= 2.0 && s.t < 9.0).map(|s| (s.t, s.d_hat.unwrap()[1])).collect();
    let (mut ss, mut sc2, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(t, y) in &pts {
        let (s, c) = (om * t).sin_cos();
        ss += s * s;
        sc2 += s * c;
        cc += c * c;
        ys += y * s;
        yc += y * c;
    }
    let det = ss * cc - sc2 * sc2;
    let a = (ys * cc - yc * sc2) / det;
    let b = (yc * ss - ys * sc2) / det;
    let gain = (a * a + b * b).sqrt() / amp;
    let lag = -b.atan2(a) / om; // d2_hat ~ sin(om (t - lag))
                                // the model
    let l = sc.ndo_params().gains[1];
    let decay = (-l * ts).exp();
    let z = num_complex(0.0, om * ts);
    let filter = mul(scale(z, 1.0 - decay), inv(sub(z, (decay, 0.0))));
    let average = mul(sub((1.0, 0.0), inv(z)), inv((0.0, om * ts)));
    let hz = mul(filter, average);
    let want_gain = (hz.0 * hz.0 + hz.1 * hz.1).sqrt();
    let want_lag = -hz.1.atan2(hz.0) / om;
    assert!((gain / want_gain - 1.0).abs() < 0.03, "gain {gain} vs {want_gain}");
    assert!((lag - want_lag).abs() < 0.002, "lag {lag} s vs {want_lag} s");
    // and the model is far from the ideal observer: a lag of tens of ms at 2 Hz
    assert!(want_lag > 0.02, "{want_lag}");
}

type C = (f64, f64);
fn num_complex(re: f64, im: f64) -> C {
    // e^{re + i im}
    let m = re.exp();
    (m * im.cos(), m * im.sin())
}
fn mul(a: C, b: C) -> C {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}
fn scale(a: C, k: f64) -> C {
    (a.0 * k, a.1 * k)
}
fn sub(a: C, b: C) -> C {
    (a.0 - b.0, a.1 - b.1)
}
fn inv(a: C) -> C {
    let d = a.0 * a.0 + a.1 * a.1;
    (a.0 / d, -a.1 / d)
}

/// The second-order servo and the sensors fly: fig2 with a 150 rad/s, 0.7 servo, a
/// filtered, quantized, delayed alpha sensor and dropouts completes with every controller.
#[test]
fn realistic_hardware_flies_fig2() {
    let sc = fig(
        "fig2",
        "[sensor.alpha]\nbias = 0.1\nfilter_time_constant = 0.005\nquantization = 0.01\ndelay = 1\n\
         dropout_rate = 0.01\ndropouts = [7.0]\n[gust]\nkind = \"1-cosine\"\namplitude = 10.0\nlength = 400.0\nstart = 5.0\n",
    );
    let mut text = rpfc_sim::scenario::presets::get("fig2").unwrap().to_string();
    text = text.replace(
        "command_limit = 20.0",
        "command_limit = 20.0\nmodel = \"second-order\"\nnatural_frequency = 150.0\ndamping = 0.7",
    );
    let servo2 = Scenario::from_toml(&text, "s.toml", "s").unwrap();
    for s in [&sc, &servo2] {
        for kind in ControllerKind::ALL {
            let mut c = kind.build(s).unwrap();
            let out = simulate(s, &s.plant(), &mut c, kind.noise_std(s), &mut NoiseStream::new(1, 0));
            assert_eq!(out.termination, rpfc_sim::closed_loop::Termination::Completed, "{} {kind}", s.name);
            if s.name == "test" {
                assert!(out.telemetry.bad_measurements >= 1, "{kind}: the dropouts reached the controller");
            }
        }
    }
}

/// `[gust] intensity`: the MIL-F-8785C sigma and length at the flight condition's
/// altitude (or `[gust] altitude`), flown exactly as the explicit gust they resolve to;
/// the keys that conflict are refused, each named.
#[test]
fn turbulence_intensity_follows_altitude() {
    let (ft, kt) = (0.3048, 1852.0 / 3600.0);
    // without [flight]: the gust's own altitude (300 m: low altitude, L = h, 0.1 W20)
    let sc = fig("fig2", "[gust]\nkind = \"dryden\"\nintensity = \"moderate\"\naltitude = 300.0\n");
    match sc.gust {
        Some(Gust::Dryden { sigma, length }) => {
            assert!((sigma - 3.0 * kt).abs() < 1e-12 && (length - 300.0).abs() < 1e-9, "{sigma} {length}")
        }
        g => panic!("{g:?}"),
    }
    let explicit = fig("fig2", &format!("[gust]\nkind = \"dryden\"\nsigma = {}\nlength = 300.0\n", 3.0 * kt));
    assert!(same_bits(&fly(&sc, ControllerKind::PfcNdo), &fly(&explicit, ControllerKind::PfcNdo)));
    // with [flight]: its altitude at t = 0 (10 km: the high-altitude table, L = 1750 ft)
    let sc =
        fig("fig2", "[flight]\nmach = 3.0\naltitude = 10000.0\n[gust]\nkind = \"dryden\"\nintensity = \"severe\"\n");
    let h = 10000.0 / ft;
    let want = (20.0 + (h - 25000.0) / 10000.0 * (16.0 - 20.0)) * ft;
    match sc.gust {
        Some(Gust::Dryden { sigma, length }) => {
            assert!((sigma - want).abs() < 1e-12 && (length - 1750.0 * ft).abs() < 1e-9, "{sigma} {length}")
        }
        g => panic!("{g:?}"),
    }
    let base = rpfc_sim::scenario::presets::get("fig2").unwrap();
    for (extra, field) in [
        ("intensity = \"light\"\n", "gust.altitude"),
        ("intensity = \"light\"\naltitude = 50000.0\n", "gust.altitude"),
        ("intensity = \"light\"\naltitude = 100.0\nsigma = 1.0\n", "gust.sigma"),
        ("sigma = 1.0\n", "gust.length"),
        ("length = 100.0\n", "gust.sigma"),
        ("sigma = 1.0\nlength = 100.0\naltitude = 100.0\n", "gust.altitude"),
        ("intensity = \"calm\"\naltitude = 100.0\n", "calm"),
    ] {
        let text = format!("{base}\n[gust]\nkind = \"dryden\"\n{extra}");
        let e = Scenario::from_toml(&text, "t.toml", "t").unwrap_err().to_string();
        assert!(e.contains(field) && !e.contains('\n'), "{extra}: {e}");
    }
    let text = format!("{base}\n[flight]\nmach = 3.0\naltitude = 100.0\n[gust]\nkind = \"dryden\"\nintensity = \"light\"\naltitude = 5.0\n");
    let e = Scenario::from_toml(&text, "t.toml", "t").unwrap_err().to_string();
    assert!(e.contains("gust.altitude") && e.contains("[flight]"), "{e}");
}
