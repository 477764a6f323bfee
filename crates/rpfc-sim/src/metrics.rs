//! Metrics of one run (PAPER-NOTES definitions, so results compare).
//!
//! * Tracking error `e = alpha_true - alpha_c` at the control instants:
//!   `IAE = Σ |e| Ts`, `ISE = Σ e² Ts`, RMS, max |e|.
//! * Steady offsets: the mean of `e` over each window `[t0, t1]` (inclusive), windows
//!   that end before the next command step (eq 27: [1.5, 1.9], [3.5, 3.9], [5.5, 5.9] s;
//!   eq 28: [3.5, 3.9], [5.5, 5.9], [9.5, 10] s). `max_abs_offset` is the largest |mean|.
//! * Control activity: max |u|, total variation `Σ |u(k) - u(k-1)|`, and the fraction of
//!   samples with `|u|` at the soft limit (within 1e-9 deg).
//! * Recovery time (when the scenario defines one, eq 28 presets): the time from
//!   `recovery_from` after which `|e|` stays within `recovery_band` until
//!   `recovery_until`; `null` when it never does (or is not applicable).
//! * NDO error: the RMS over the run of `d_hat - d_eff` per channel, with
//!   `d_eff = x'_true - f_nominal(x) - g u` at the sample instants; `null` without an NDO.
//! * `diverged`, `diverged_at`: see [`crate::closed_loop`].

use serde::Serialize;

use crate::closed_loop::{RunOutput, Sample, Termination};
use crate::scenario::Scenario;

/// A steady-offset window and the mean error in it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Offset {
    /// Window start (s).
    pub t0: f64,
    /// Window end (s).
    pub t1: f64,
    /// Mean tracking error in the window (deg); `null` when no sample falls in it (a
    /// diverged run).
    pub mean_error: Option<f64>,
}

/// The metrics of one run: the contents of `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// Noise seed.
    pub seed: u64,
    /// Integral of |e| (deg s).
    pub iae: f64,
    /// Integral of e² (deg² s).
    pub ise: f64,
    /// RMS of e (deg).
    pub rms_error: f64,
    /// Max |e| (deg).
    pub max_abs_error: f64,
    /// Steady offsets per window.
    pub offsets: Vec<Offset>,
    /// Largest |mean error| over the offset windows (deg); `null` with no window.
    pub max_abs_offset: Option<f64>,
    /// Max |u| (deg).
    pub max_abs_u: f64,
    /// Σ |u(k) - u(k-1)| (deg).
    pub u_total_variation: f64,
    /// Fraction of samples with |u| at the soft limit.
    pub u_at_limit_fraction: f64,
    /// Recovery time (s) after saturation; `null` when not applicable or never.
    pub recovery_time: Option<f64>,
    /// RMS of d_hat - d_eff per channel (deg/s, deg/s², deg/s); `null` without an NDO.
    pub ndo_rms_error: Option<[f64; 3]>,
    /// Whether the run diverged.
    pub diverged: bool,
    /// When it diverged (s), or `null`.
    pub diverged_at: Option<f64>,
    /// How the run ended, in words.
    pub termination: String,
    /// Control instants recorded.
    pub samples: usize,
    /// Controller steps that used a numerical fallback.
    pub fallbacks: u32,
    /// Controller steps with a non-finite measurement.
    pub bad_measurements: u32,
}

fn error(s: &Sample) -> f64 {
    s.x[0] - s.alpha_ref
}

/// Compute the metrics of a run.
pub fn compute(scenario: &Scenario, controller: &str, seed: u64, run: &RunOutput) -> Metrics {
    let ts = scenario.control_period;
    let s = &run.samples;
    let n = s.len();
    let (mut iae, mut ise, mut max_e) = (0.0, 0.0, 0.0_f64);
    for smp in s {
        let e = error(smp);
        iae += e.abs() * ts;
        ise += e * e * ts;
        max_e = max_e.max(e.abs());
    }
    let rms = if n > 0 { (ise / (n as f64 * ts)).sqrt() } else { 0.0 };
    let tol = 1e-9;
    let offsets: Vec<Offset> = scenario
        .offset_windows
        .iter()
        .map(|w| {
            let (sum, count) = s
                .iter()
                .filter(|p| p.t >= w[0] - tol && p.t <= w[1] + tol)
                .fold((0.0, 0usize), |(a, c), p| (a + error(p), c + 1));
            Offset { t0: w[0], t1: w[1], mean_error: (count > 0).then(|| sum / count as f64) }
        })
        .collect();
    let max_abs_offset = offsets
        .iter()
        .filter_map(|o| o.mean_error)
        .map(f64::abs)
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
    let limit = scenario.servo.command_limit;
    let max_u = s.iter().map(|p| p.u.abs()).fold(0.0, f64::max);
    let tv: f64 = s.windows(2).map(|w| (w[1].u - w[0].u).abs()).sum();
    let at_limit = s.iter().filter(|p| p.u.abs() >= limit - 1e-9).count();
    let recovery_time = scenario.recovery.and_then(|r| {
        let seg: Vec<&Sample> = s.iter().filter(|p| p.t >= r.from - tol && p.t < r.until - tol).collect();
        let last = seg.last()?;
        if error(last).abs() > r.band {
            return None;
        }
        match seg.iter().rposition(|p| error(p).abs() > r.band) {
            None => Some(0.0),
            Some(i) => seg.get(i + 1).map(|p| p.t - r.from),
        }
    });
    let with_hat: Vec<(&Sample, [f64; 3])> = s.iter().filter_map(|p| p.d_hat.map(|h| (p, h))).collect();
    let ndo_rms_error = (!with_hat.is_empty()).then(|| {
        let mut acc = [0.0; 3];
        for (p, h) in &with_hat {
            for i in 0..3 {
                acc[i] += (h[i] - p.d[i]).powi(2);
            }
        }
        acc.map(|a| (a / with_hat.len() as f64).sqrt())
    });
    let (diverged, diverged_at) = match run.termination {
        Termination::Completed => (false, None),
        Termination::Diverged { t, .. } => (true, Some(t)),
    };
    Metrics {
        scenario: scenario.name.clone(),
        controller: controller.to_string(),
        seed,
        iae,
        ise,
        rms_error: rms,
        max_abs_error: max_e,
        offsets,
        max_abs_offset,
        max_abs_u: max_u,
        u_total_variation: tv,
        u_at_limit_fraction: if n > 0 { at_limit as f64 / n as f64 } else { 0.0 },
        recovery_time,
        ndo_rms_error,
        diverged,
        diverged_at,
        termination: run.termination.describe(),
        samples: n,
        fallbacks: run.telemetry.fallbacks,
        bad_measurements: run.telemetry.bad_measurements,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::Termination;

    fn synthetic(errors: &[f64], us: &[f64]) -> RunOutput {
        let samples = errors
            .iter()
            .zip(us)
            .enumerate()
            .map(|(k, (&e, &u))| Sample {
                t: k as f64 * 0.01,
                alpha_ref: 1.0,
                x: [1.0 + e, 0.0, 0.0],
                u,
                meas: [0.0; 3],
                d: [0.0; 3],
                d_hat: None,
            })
            .collect();
        RunOutput { samples, termination: Termination::Completed, telemetry: Default::default() }
    }

    #[test]
    fn known_values() {
        let sc = Scenario::load("nominal").unwrap();
        let run = synthetic(&[1.0, -1.0, 2.0, 0.0], &[0.0, 20.0, -20.0, 5.0]);
        let m = compute(&sc, "x", 1, &run);
        assert!((m.iae - 0.04).abs() < 1e-15);
        assert!((m.ise - 0.06).abs() < 1e-15);
        assert!((m.rms_error - 1.5_f64.sqrt()).abs() < 1e-15);
        assert_eq!(m.max_abs_error, 2.0);
        assert_eq!(m.max_abs_u, 20.0);
        assert_eq!(m.u_total_variation, 20.0 + 40.0 + 25.0);
        assert_eq!(m.u_at_limit_fraction, 0.5);
        assert!(m.ndo_rms_error.is_none());
        assert!(m.recovery_time.is_none());
    }

    #[test]
    fn shift_invariance_of_error_metrics() {
        // shifting reference and alpha together leaves every error metric unchanged
        let sc = Scenario::load("fig2").unwrap();
        let mut run = synthetic(&[0.3; 300], &[1.0; 300]);
        let a = compute(&sc, "x", 1, &run);
        for s in &mut run.samples {
            s.alpha_ref += 7.5;
            s.x[0] += 7.5;
        }
        let b = compute(&sc, "x", 1, &run);
        assert!((a.iae - b.iae).abs() < 1e-12 && (a.rms_error - b.rms_error).abs() < 1e-12);
        assert_eq!(a.offsets.len(), b.offsets.len());
    }
}
