//! A dropped sample (rpfc issue 14): one non-finite angle of attack at t = 7 s on fig2.
//!
//! Each controller is flown twice with `closed_loop::simulate` on the fig2 scenario (its
//! noise, the same seed): once as is, once behind a wrapper that replaces alpha with NaN
//! at the control instant t = 7 s only. Both controllers hold their last command on the
//! bad sample, so the two runs differ by one held period whatever the observers do; what
//! the fix removes is the observers' loss of time (the NDO differencing two periods over
//! one, the ESO's clock slipping a period).
//!
//! References measured on the code before the fix (`c126caf`, this test with the numbers
//! printed, `cargo test -p rpfc-sim --test lab dropout:: -- --nocapture`):
//! * PFC + NDO: the largest change of `d1_hat` over `[7, 7.5]` s was 1.786 deg/s, at
//!   7.01 s (-0.0346 deg/s clean, -1.8208 dropped: the issue's -0.04 to -1.82); the fix
//!   must keep it below 2 % of that.
//! * IOL + ESO: the largest change of `u` over `[7, 7.5]` s was 9.618 deg, at 7.01 s
//!   (-3.1154 deg clean, -12.7330 dropped: the issue's -3.1 to -12.7); the fix must keep
//!   it below 0.5 deg.

use rpfc_core::{Controller, Measurement, Reference, Telemetry};
use rpfc_sim::closed_loop::{simulate, RunOutput, Termination};
use rpfc_sim::controllers::ControllerKind;
use rpfc_sim::scenario::Scenario;
use rpfc_sim::sensor::NoiseStream;

/// The instant of the dropped sample (s): `instant(700, 0.01)`, exactly 7.0.
const DROP_AT: f64 = 7.0;
/// How long after the drop the runs are compared (s).
const WINDOW: f64 = 0.5;
/// The largest change of PFC + NDO's `d1_hat` in the window before the fix (deg/s).
const OLD_D1_CHANGE: f64 = 1.786;

/// `inner`, but the measured alpha is NaN at `DROP_AT` (and only there).
struct Dropout<C> {
    inner: C,
}

impl<C: Controller> Controller for Dropout<C> {
    fn update(&mut self, t: f64, meas: &Measurement, reference: &dyn Reference) -> f64 {
        let meas = if t == DROP_AT { Measurement { alpha: f64::NAN, ..*meas } } else { *meas };
        self.inner.update(t, &meas, reference)
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
    fn telemetry(&self) -> Telemetry {
        self.inner.telemetry()
    }
}

/// The run without and with the dropped sample.
fn fly(kind: ControllerKind) -> (RunOutput, RunOutput) {
    let sc = Scenario::load("fig2").unwrap();
    let plant = sc.plant();
    let noise = || NoiseStream::new(sc.seed, sc.noise.stream);
    let mut clean = kind.build(&sc).unwrap();
    let a = simulate(&sc, &plant, &mut clean, kind.noise_std(&sc), &mut noise());
    let mut dropped = Dropout { inner: kind.build(&sc).unwrap() };
    let b = simulate(&sc, &plant, &mut dropped, kind.noise_std(&sc), &mut noise());
    assert_eq!(a.termination, Termination::Completed, "{kind}");
    assert_eq!(b.termination, Termination::Completed, "{kind}");
    assert_eq!(a.samples.len(), b.samples.len());
    assert!(a.samples.iter().any(|s| s.t == DROP_AT), "no control instant at {DROP_AT} s");
    (a, b)
}

/// The largest `|f(a) - f(b)|` over the samples with `DROP_AT <= t <= DROP_AT + WINDOW`,
/// and the values before (at the last sample before the drop) for the report.
fn largest_change(a: &RunOutput, b: &RunOutput, f: impl Fn(&rpfc_sim::closed_loop::Sample) -> f64) -> f64 {
    let mut worst = 0.0_f64;
    for (sa, sb) in a.samples.iter().zip(&b.samples) {
        assert_eq!(sa.t, sb.t);
        if sa.t < DROP_AT {
            // identical before the drop, bit for bit
            assert_eq!(f(sa).to_bits(), f(sb).to_bits(), "t = {}", sa.t);
        } else if sa.t <= DROP_AT + WINDOW {
            worst = worst.max((f(sa) - f(sb)).abs());
        }
    }
    worst
}

#[test]
fn pfc_ndo_estimate_survives_a_dropped_sample() {
    let (a, b) = fly(ControllerKind::PfcNdo);
    let d1 = |s: &rpfc_sim::closed_loop::Sample| s.d_hat.unwrap()[0];
    let change = largest_change(&a, &b, d1);
    let at = |r: &RunOutput, t: f64| r.samples.iter().find(|s| s.t >= t).map(d1).unwrap();
    println!(
        "PFC + NDO: d1_hat at 7.01 s {:.4} (clean) vs {:.4} (dropped); largest change over {WINDOW} s: {change:.6} deg/s = {:.3} % of the old {OLD_D1_CHANGE}",
        at(&a, 7.005),
        at(&b, 7.005),
        100.0 * change / OLD_D1_CHANGE
    );
    assert!(change < 0.02 * OLD_D1_CHANGE, "d1_hat moved by {change} deg/s");
    // the held command is counted as a bad measurement, not as a timing fault
    assert_eq!(b.telemetry.bad_measurements, 1);
    assert_eq!(b.telemetry.timing_faults, 0);
}

#[test]
fn iol_eso_command_survives_a_dropped_sample() {
    let (a, b) = fly(ControllerKind::IolEso);
    let u = |s: &rpfc_sim::closed_loop::Sample| s.u;
    let change = largest_change(&a, &b, u);
    let at = |r: &RunOutput, t: f64| r.samples.iter().find(|s| s.t >= t).map(u).unwrap();
    println!(
        "IOL + ESO: u at 7 s {:.4} (clean) vs {:.4} (dropped: held); at 7.01 s {:.4} vs {:.4}; largest change over {WINDOW} s: {change:.6} deg",
        at(&a, 6.995),
        at(&b, 6.995),
        at(&a, 7.005),
        at(&b, 7.005)
    );
    assert!(change < 0.5, "u moved by {change} deg");
    assert_eq!(b.telemetry.bad_measurements, 1);
    assert_eq!(b.telemetry.timing_faults, 0);
}
