//! Several controllers on the same scenario and the same noise sequence, side by side.

use std::fmt::Write as _;

use crate::closed_loop::RunOutput;
use crate::controllers::ControllerKind;
use crate::metrics::Metrics;
use crate::run;
use crate::scenario::Scenario;

/// One controller's run in a comparison.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The controller.
    pub kind: ControllerKind,
    /// Its run.
    pub run: RunOutput,
    /// Its metrics.
    pub metrics: Metrics,
}

/// Run every controller in `kinds` on `scenario` with noise stream `(seed, 0)`: all of
/// them see the same noise draws (scaled by their own standard deviations).
pub fn compare(
    scenario: &Scenario,
    kinds: &[ControllerKind],
    seed: u64,
) -> Result<Vec<Entry>, rpfc_core::control::ParamError> {
    kinds
        .iter()
        .map(|&kind| {
            let (run, metrics) = run::traced(scenario, kind, seed)?;
            Ok(Entry { kind, run, metrics })
        })
        .collect()
}

/// `summary.csv`: one row per controller. Columns: `scenario, controller, seed, iae,
/// ise, rms_error, max_abs_error, offset_1 .. offset_n` (mean error of each offset
/// window, in order), `max_abs_offset, max_abs_u, u_total_variation,
/// u_at_limit_fraction, recovery_time, ndo_rms_error_d1, ndo_rms_error_d2,
/// ndo_rms_error_d3, diverged, diverged_at, fallbacks, step1_rise_time,
/// step1_overshoot_percent, step1_settling_time` (the first command step's time-domain
/// specs, s, %, s; `metrics.json` `steps` has every step), `ndo_rms_error_steady_d1,
/// ndo_rms_error_steady_d2, ndo_rms_error_steady_d3` (the NDO's error inside the offset
/// windows), `limit_cycle, limit_cycle_signal, limit_cycle_frequency,
/// limit_cycle_amplitude, limit_cycle_start, limit_cycle_end`
/// ([`crate::metrics::limit_cycle`]). Empty cells are nulls; fields
/// are quoted where needed (the `csv` crate), so any scenario name is one field.
pub fn summary_csv(rows: &[Metrics]) -> String {
    let windows = rows.iter().map(|m| m.offsets.len()).max().unwrap_or(0);
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    let mut header: Vec<String> =
        ["scenario", "controller", "seed", "iae", "ise", "rms_error", "max_abs_error"].map(String::from).to_vec();
    header.extend((1..=windows).map(|i| format!("offset_{i}")));
    header.extend(
        [
            "max_abs_offset",
            "max_abs_u",
            "u_total_variation",
            "u_at_limit_fraction",
            "recovery_time",
            "ndo_rms_error_d1",
            "ndo_rms_error_d2",
            "ndo_rms_error_d3",
            "diverged",
            "diverged_at",
            "fallbacks",
            "step1_rise_time",
            "step1_overshoot_percent",
            "step1_settling_time",
            "ndo_rms_error_steady_d1",
            "ndo_rms_error_steady_d2",
            "ndo_rms_error_steady_d3",
            "limit_cycle",
            "limit_cycle_signal",
            "limit_cycle_frequency",
            "limit_cycle_amplitude",
            "limit_cycle_start",
            "limit_cycle_end",
        ]
        .map(String::from),
    );
    let _ = w.write_record(&header);
    let num = csv_number;
    let opt = |v: Option<f64>| v.map(csv_number).unwrap_or_default();
    for m in rows {
        let mut rec = vec![
            m.scenario.clone(),
            m.controller.clone(),
            m.seed.to_string(),
            num(m.iae),
            num(m.ise),
            num(m.rms_error),
            num(m.max_abs_error),
        ];
        rec.extend((0..windows).map(|i| opt(m.offsets.get(i).and_then(|o| o.mean_error))));
        let ndo = m.ndo_rms_error.map(|e| e.map(Some)).unwrap_or([None; 3]);
        let steady = m.ndo_rms_error_steady.map(|e| e.map(Some)).unwrap_or([None; 3]);
        rec.extend([
            opt(m.max_abs_offset),
            num(m.max_abs_u),
            num(m.u_total_variation),
            num(m.u_at_limit_fraction),
            opt(m.recovery_time),
            opt(ndo[0]),
            opt(ndo[1]),
            opt(ndo[2]),
            m.diverged.to_string(),
            opt(m.diverged_at),
            m.fallbacks.to_string(),
            opt(m.steps.first().and_then(|s| s.rise_time)),
            opt(m.steps.first().and_then(|s| s.overshoot_percent)),
            opt(m.steps.first().and_then(|s| s.settling_time)),
            opt(steady[0]),
            opt(steady[1]),
            opt(steady[2]),
            m.limit_cycle.to_string(),
            m.limit_cycle_signal.map(|s| s.name().to_string()).unwrap_or_default(),
            opt(m.limit_cycle_frequency),
            opt(m.limit_cycle_amplitude),
            opt(m.limit_cycle_start),
            opt(m.limit_cycle_end),
        ]);
        let _ = w.write_record(&rec);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

/// A number as the CSV files write it: the shortest text that reads back to the same
/// `f64` (Rust's `Display`: `0.5`, `10`, never an exponent).
pub fn csv_number(v: f64) -> String {
    v.to_string()
}

/// `summary.json`: the array of the controllers' `metrics.json` objects.
pub fn summary_json(rows: &[Metrics]) -> String {
    crate::de::json_text(rows, "[]")
}

/// Column headers of the comparison table.
pub const TABLE_HEADER: [&str; 12] = [
    "controller",
    "IAE (deg s)",
    "RMS e (deg)",
    "max abs offset (deg)",
    "max abs u (deg)",
    "TV u (deg)",
    "u at limit",
    "recovery (s)",
    "NDO RMS d1 / d2 / d3",
    "first step: rise / overshoot / settling",
    "diverged",
    "limit cycle",
];

/// The cells of one controller's row of the comparison table.
pub fn table_row(m: &Metrics) -> [String; 12] {
    let dash = || "-".to_string();
    [
        crate::text::md_cell(&m.controller),
        format!("{:.3}", m.iae),
        format!("{:.3}", m.rms_error),
        m.max_abs_offset.map(|v| format!("{v:.3}")).unwrap_or_else(dash),
        format!("{:.2}", m.max_abs_u),
        format!("{:.1}", m.u_total_variation),
        format!("{:.1} %", 100.0 * m.u_at_limit_fraction),
        m.recovery_time.map(|v| format!("{v:.2}")).unwrap_or_else(dash),
        m.ndo_rms_error.map(|e| format!("{:.3} / {:.1} / {:.2}", e[0], e[1], e[2])).unwrap_or_else(dash),
        m.steps
            .first()
            .map(|s| {
                let f = |v: Option<f64>, unit: &str| v.map(|v| format!("{v:.2}{unit}")).unwrap_or_else(|| "-".into());
                format!("{} / {} / {}", f(s.rise_time, " s"), f(s.overshoot_percent, " %"), f(s.settling_time, " s"))
            })
            .unwrap_or_else(dash),
        match m.diverged_at {
            Some(t) => format!("yes ({t:.2} s)"),
            None => "no".into(),
        },
        limit_cycle_cell(m),
    ]
}

/// A run's limit cycle in words: `no`, or `fin 33.1 Hz ±1.03 deg, 0.40-1.91 s`.
pub fn limit_cycle_cell(m: &Metrics) -> String {
    match m.limit_cycle_summary() {
        None => "no".into(),
        Some(c) => {
            format!("{} {:.1} Hz ±{:.2} deg, {:.2}-{:.2} s", c.signal.name(), c.frequency, c.amplitude, c.start, c.end)
        }
    }
}

/// The comparison as a Markdown table (also readable in a terminal).
pub fn table(rows: &[Metrics]) -> String {
    let mut out =
        format!("| {} |\n|---|---:|---:|---:|---:|---:|---:|---:|---|---|---|---|\n", TABLE_HEADER.join(" | "));
    for m in rows {
        let _ = writeln!(out, "| {} |", table_row(m).join(" | "));
    }
    out
}
