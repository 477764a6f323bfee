//! The output files of `rpfc margins` (a contract: users' scripts read them). No NaN or
//! infinity is ever written: JSON gets `null`, CSV an empty field.
//!
//! * `margins.json`: [`super::Margins`] (pretty JSON).
//! * `loop.json`: the discrete state-space of `L`, `{dt, a, b, c, d, states}` with `a`
//!   (n x n), `b` (n x 1), `c` (1 x n) and `d` (1 x 1) as row-major lists of lists,
//!   loadable as `control.ss(a, b, c, d, dt)` in python-control; `states` names each
//!   state and its unit.
//! * `freq.csv`: [`FREQ_HEADER`], the [`RESPONSE_POINTS`](super::statespace::RESPONSE_POINTS)
//!   points from 0.1 rad/s to the Nyquist frequency; `phase_deg` is unwrapped along the
//!   grid (continuous), starting in (-360, 0] at 0.1 rad/s.
//! * `margins.csv` (sweeps): [`MARGINS_HEADER`], one row per case.
//! * `summary.md`: written by the margins job (`jobs::margins::summary_md`), with
//!   the requirements' verdicts.

use std::fmt::Write as _;

use serde::Serialize;

use super::linearize::{LinearLoop, LoopState};
use super::statespace::{Response, C64};
use super::Margins;

/// The `freq.csv` header.
pub const FREQ_HEADER: &str = "omega_rad_s,magnitude_db,phase_deg,real,imag";

/// The `margins.csv` header.
pub const MARGINS_HEADER: &str = "controller,alpha,signs,trim_feasible,stable,gm_lower_db,gm_upper_db,pm_deg,dm_s,disk_alpha,disk_gm_db,disk_pm_deg,crossover_rad_s,loop,pm_over_omega_s,ms_db,mt_db";

/// Pretty JSON with a trailing newline.
fn pretty<T: Serialize>(v: &T) -> String {
    crate::de::json_text(v, "{}")
}

/// `margins.json`.
pub fn margins_json(m: &Margins) -> String {
    pretty(m)
}

#[derive(Serialize)]
struct LoopFile<'a> {
    dt: f64,
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    d: Vec<Vec<f64>>,
    states: &'a [LoopState],
}

/// `loop.json`.
pub fn loop_json(l: &LinearLoop) -> String {
    let ss = &l.ss;
    let n = ss.order();
    let file = LoopFile {
        dt: ss.dt,
        a: (0..n).map(|i| (0..n).map(|j| ss.a[(i, j)]).collect()).collect(),
        b: (0..n).map(|i| vec![ss.b[i]]).collect(),
        c: vec![ss.c.iter().copied().collect()],
        d: vec![vec![ss.d]],
        states: &l.states,
    };
    pretty(&file)
}

/// `loop.json` of the loop broken at every measurement at once: `b` (n x 3), `c` (3 x n),
/// `d` (3 x 3 zeros), input the measurements the controller receives `[alpha, q, delta]`,
/// output minus the sensors' measurements (`control.ss(a, b, c, d, dt)`, closed loop
/// `control.feedback(L, np.eye(3))`).
pub fn mimo_loop_json(model: &super::Model) -> String {
    let (a, b, c) = model.asm.sensors_mimo();
    let n = a.nrows();
    let states = model.states();
    let file = LoopFile {
        dt: model.asm.dt,
        a: (0..n).map(|i| (0..n).map(|j| a[(i, j)]).collect()).collect(),
        b: (0..n).map(|i| (0..3).map(|j| b[(i, j)]).collect()).collect(),
        c: (0..3).map(|i| (0..n).map(|j| c[(i, j)]).collect()).collect(),
        d: vec![vec![0.0; 3]; 3],
        states: &states,
    };
    pretty(&file)
}

/// The `sensitivity.csv` header.
pub const SENSITIVITY_HEADER: &str = "omega_rad_s,s_db,t_db,ks_alpha_db,ks_q_db,ks_delta_db";

/// `sensitivity.csv`: `|S|`, `|T|` at the break point (`sensors`: the largest singular
/// values) and `|KS_j|` (the command's response to a noise on measurement `j`), in dB.
pub fn sensitivity_csv(s: &super::sensitivity::Sensitivity) -> String {
    let db = |v: f64| 20.0 * v.log10();
    let mut out = String::with_capacity(100 * (s.omega.len() + 1));
    out.push_str(SENSITIVITY_HEADER);
    out.push('\n');
    for i in 0..s.omega.len() {
        let _ = write!(out, "{}", s.omega[i]);
        for v in [s.s[i], s.t[i]] {
            out.push(',');
            cell(&mut out, v.map(db));
        }
        for j in 0..3 {
            out.push(',');
            cell(&mut out, s.ks[i].map(|k| db(k[j])));
        }
        out.push('\n');
    }
    out
}

/// The phase of each value (deg), unwrapped along the sequence from a first value in
/// (-360, 0] (missing values keep their place as `None`).
pub fn unwrapped_phase(values: &[Option<C64>]) -> Vec<Option<f64>> {
    let mut last: Option<f64> = None;
    values
        .iter()
        .map(|v| {
            let v = (*v)?;
            let p = v.arg().to_degrees();
            let p = match last {
                Some(prev) => p + 360.0 * ((prev - p) / 360.0).round(),
                // the first value in (-360, 0]: a lagging loop reads as lag
                None if p > 0.0 => p - 360.0,
                None => p,
            };
            last = Some(p);
            Some(p)
        })
        .collect()
}

fn cell(out: &mut String, v: Option<f64>) {
    if let Some(v) = v.filter(|v| v.is_finite()) {
        let _ = write!(out, "{v}");
    }
}

/// `freq.csv`.
pub fn freq_csv(resp: &Response) -> String {
    let (om, vals) = resp.output();
    let phase = unwrapped_phase(vals);
    let mut out = String::with_capacity(80 * (om.len() + 1));
    out.push_str(FREQ_HEADER);
    out.push('\n');
    for ((w, v), p) in om.iter().zip(vals).zip(&phase) {
        let _ = write!(out, "{w}");
        out.push(',');
        cell(&mut out, v.map(|v| 20.0 * v.norm().log10()));
        out.push(',');
        cell(&mut out, *p);
        out.push(',');
        cell(&mut out, v.map(|v| v.re));
        out.push(',');
        cell(&mut out, v.map(|v| v.im));
        out.push('\n');
    }
    out
}

/// The gain-crossover frequency of a case: the frequency of its phase margin.
fn crossover(m: &Margins) -> Option<f64> {
    m.phase_margin.frequency_rad_s
}

/// `margins.csv`.
pub fn margins_csv(rows: &[Margins]) -> String {
    let mut out = String::with_capacity(120 * (rows.len() + 1));
    out.push_str(MARGINS_HEADER);
    out.push('\n');
    for m in rows {
        let _ = write!(out, "{},{},{},{},", m.controller, m.alpha, m.signs, m.trim_feasible);
        if let Some(s) = m.stable {
            let _ = write!(out, "{s}");
        }
        for v in [
            m.gain_margin.lower_db,
            m.gain_margin.upper_db,
            m.phase_margin.deg,
            m.delay_margin.s,
            m.disk_margin.alpha,
            m.disk_margin.gain_db[1],
            m.disk_margin.phase_deg,
            crossover(m),
        ] {
            out.push(',');
            cell(&mut out, v);
        }
        let _ = write!(out, ",{}", m.loop_at);
        for v in [m.delay_margin.pm_over_omega_s, m.sensitivity.ms_db, m.sensitivity.mt_db] {
            out.push(',');
            cell(&mut out, v);
        }
        out.push('\n');
    }
    out
}

/// Largest |alpha| accepted by [`parse_alphas`] (deg): the angle of attack at which a
/// run counts as diverged.
pub const MAX_ALPHA: f64 = 90.0;
/// Most commands of one `a:b:step` range.
pub const MAX_ALPHAS: usize = 1000;

/// `alpha` (`rpfc margins --alpha`): one command `A` (deg) or a range `a:b:step` (`a`, `a + step`, ... up to
/// `b` inclusive, within 1e-9 step). The error is one line naming the value and the
/// accepted range.
pub fn parse_alphas(text: &str) -> Result<Vec<f64>, crate::text::BadValue> {
    let bad = || {
        crate::text::BadValue::new(
            "alpha",
            crate::text::quoted(text),
            format!(
                "a number within ±{MAX_ALPHA} deg, or a:b:step with -{MAX_ALPHA} <= a <= b <= {MAX_ALPHA}, step > 0 and at most {MAX_ALPHAS} values"
            ),
        )
    };
    let num = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let parts: Vec<&str> = text.split(':').collect();
    let ok = |v: f64| v.abs() <= MAX_ALPHA;
    match parts.as_slice() {
        [one] => num(one).filter(|v| ok(*v)).map(|v| vec![v]).ok_or_else(bad),
        [a, b, step] => {
            let (a, b, step) = (num(a).ok_or_else(bad)?, num(b).ok_or_else(bad)?, num(step).ok_or_else(bad)?);
            if !(ok(a) && ok(b) && a <= b && step > 0.0) {
                return Err(bad());
            }
            let n = ((b - a) / step + 1e-9).floor();
            if n.is_nan() || n >= MAX_ALPHAS as f64 {
                return Err(bad());
            }
            // a + i step, rounded to 1e-9 deg so that -15:15:5 gives 0, not 3.5e-15
            Ok((0..=n as usize).map(|i| ((a + i as f64 * step) * 1e9).round() / 1e9).collect())
        }
        _ => Err(bad()),
    }
}

/// A few lines on one operating point's margins, for the terminal.
pub fn text_summary(m: &Margins) -> String {
    let mut out = String::new();
    let f = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    let _ = writeln!(
        out,
        "{} / {} at alpha = {} deg (loop broken at {}, dt = {} s)",
        crate::text::escape_controls(&m.scenario),
        m.controller,
        m.alpha,
        m.loop_at.parse::<super::breaks::BreakPoint>().map_or("the plant input", |b| b.describe()),
        m.dt
    );
    let x = m.trim.x;
    let _ = writeln!(
        out,
        "  operating point: alpha {} deg, q {} deg/s, delta {} deg, u {} deg ({} after {:.2} s)",
        f(x[0], 4),
        f(x[1], 4),
        f(x[2], 4),
        f(m.trim.u, 4),
        if m.trim.settled { "settled" } else { "not settled" },
        m.trim.time_s
    );
    if !m.trim_feasible {
        let _ = writeln!(out, "  no margins: {}", m.trim.failure.as_deref().unwrap_or("no operating point"));
        return out;
    }
    let radius = m.closed_loop_poles.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max);
    let _ = writeln!(
        out,
        "  closed loop: {} ({} poles, largest |z| = {radius:.4}); open-loop unstable poles: {}",
        if m.stable == Some(true) { "stable" } else { "UNSTABLE" },
        m.closed_loop_poles.len(),
        m.open_loop_unstable_poles.map_or("-".into(), |n| n.to_string())
    );
    let g = &m.gain_margin;
    let _ = writeln!(
        out,
        "  gain margins: lower {} dB at {} rad/s, upper {} dB at {} rad/s",
        f(g.lower_db, 2),
        f(g.lower_frequency_rad_s, 2),
        f(g.upper_db, 2),
        f(g.upper_frequency_rad_s, 2)
    );
    let _ = writeln!(
        out,
        "  phase margin: {} deg at {} rad/s;  delay margin: {} ms at {} rad/s (PM / omega: {} ms)",
        f(m.phase_margin.deg, 2),
        f(m.phase_margin.frequency_rad_s, 2),
        f(m.delay_margin.s.map(|s| s * 1e3), 2),
        f(m.delay_margin.frequency_rad_s, 2),
        f(m.delay_margin.pm_over_omega_s.map(|s| s * 1e3), 2)
    );
    let d = &m.disk_margin;
    let _ = writeln!(
        out,
        "  disk margin ({}): alpha {}, gain [{}, {}] dB, phase {} deg at {} rad/s",
        if m.loop_at == "sensors" { "multi-loop, every measurement at once" } else { "balanced" },
        f(d.alpha, 3),
        f(d.gain_db[0], 2),
        f(d.gain_db[1], 2),
        f(d.phase_deg, 2),
        f(d.frequency_rad_s, 2)
    );
    for r in &m.loop_at_a_time {
        let _ = writeln!(
            out,
            "  {} alone: gain [{}, {}] dB, phase {} deg, delay {} ms, disk alpha {}",
            r.loop_at,
            f(r.gain_margin.lower_db, 2),
            f(r.gain_margin.upper_db, 2),
            f(r.phase_margin.deg, 2),
            f(r.delay_margin.s.map(|s| s * 1e3), 2),
            f(r.disk_margin.alpha, 3)
        );
    }
    if !m.linearized.is_empty() {
        let _ = writeln!(out, "  hardware in the model: {}", m.linearized.join("; "));
    }
    if let Some(Some(n)) = &m.noise {
        let _ = writeln!(
            out,
            "  noise (linear prediction): u RMS {:.4} deg, fin rate RMS {:.3} deg/s",
            n.u_rms_deg, n.fin_rate_rms_deg_s
        );
    }
    if let Some(n) = &m.nonlinear_margins {
        let show = |b: &super::Bisected, scale: f64, unit: &str| match (b.linear, b.nonlinear) {
            (l, Some(v)) => format!("linear {} {unit}, nonlinear {:.2} {unit}", f(l.map(|l| l * scale), 2), v * scale),
            (l, None) => format!("linear {} {unit}, nonlinear -: {}", f(l.map(|l| l * scale), 2), b.note.unwrap_or("")),
        };
        let _ = writeln!(out, "  nonlinear margins (bisected): delay {}", show(&n.delay_s, 1e3, "ms"));
        let _ = writeln!(out, "    upper gain {}", show(&n.gain_upper_db, 1.0, "dB"));
        let _ = writeln!(out, "    lower gain {}", show(&n.gain_lower_db, 1.0, "dB"));
        let _ = writeln!(out, "    perturbed: {}", n.perturbation);
    }
    if let Some(v) = &m.verification {
        for r in v {
            let _ = writeln!(
                out,
                "  verify {} x{:.3} ({}): nonlinear loop {}, linear prediction {}{}",
                r.perturbation,
                r.factor,
                if r.perturbation == "delay" {
                    format!("{:.1} ms", r.value * 1e3)
                } else {
                    format!("gain {:.4}", r.value)
                },
                if r.stable { "stable" } else { "unstable" },
                if r.predicted_stable { "stable" } else { "unstable" },
                if r.stable == r.predicted_stable { "" } else { "  <- DISAGREES" }
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_unwrapping() {
        let v: Vec<Option<C64>> = [170.0, -170.0, -100.0, 10.0, 100.0]
            .iter()
            .map(|d: &f64| Some(C64::from_polar(1.0, d.to_radians())))
            .collect();
        let p: Vec<f64> = unwrapped_phase(&v).into_iter().map(|p| p.unwrap().round()).collect();
        assert_eq!(p, vec![-190.0, -170.0, -100.0, 10.0, 100.0]);
    }

    #[test]
    fn alpha_ranges() {
        assert_eq!(parse_alphas("10").unwrap(), vec![10.0]);
        assert_eq!(parse_alphas("-15:15:5").unwrap(), vec![-15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0]);
        assert_eq!(parse_alphas("0:1:0.1").unwrap().len(), 11);
        assert_eq!(parse_alphas("0:1:0.1").unwrap()[3], 0.3);
        for bad in ["x", "100", "5:1:1", "0:1:0", "0:1", "nan", "0:90:0.01", "1:2:3:4", ""] {
            let e = parse_alphas(bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("alpha = {bad}: expected")) && !e.contains('\n'), "{e}");
        }
    }
}
