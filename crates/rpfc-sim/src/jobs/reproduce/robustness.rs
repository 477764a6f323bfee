//! The robustness section of `rpfc reproduce`, beyond the paper: the four controllers
//! on fig2 under the hardware a flight computer has ([`crate::hardware`]), one condition
//! at a time, and a scan of the command's transport delay.
//!
//! Conditions (each fig2 plus one change; their scenario files are written to
//! `robustness/<name>.toml`): the paper's loop; 5 and 10 ms of latency between the
//! command and the servo (`[loop] input_delay`); the design model's 0.1 s lag in series
//! with an unmodelled second-order mode of 150 rad/s and damping 0.7 (`[servo] model =
//! "lag+second-order"`: the honest unmodelled-dynamics condition); a second-order servo
//! of 150 rad/s and damping 0.7 *in place of* the lag (`"second-order"`: a servo 15 times
//! faster than the controllers' first-order model, a gross mismatch with which every
//! loop is linearly unstable and flies a rate-limited limit cycle); Dryden turbulence of
//! sigma = 3 m/s, L = 533.4 m (MIL-F-8785C's scale above 2000 ft; a moderate intensity);
//! d2 a 2 Hz sine of the paper's amplitude (232 deg/s²) instead of the constant; and the
//! preview off (every controller sees the command only up to now). The two servo
//! conditions also get their linear margins at the plant input, alpha = [`SERVO_ALPHA`]
//! ([`crate::analysis::margins_at`]), beside the nonlinear runs.
//!
//! The delay scan flies fig2 with `input_delay` = 0, 1, ..., 30 ms. A run **fails**
//! when it diverges, when its command oscillates (total variation of u more than three
//! times the undelayed run's: a limit cycle) or when its largest steady offset grows by
//! more than 1 deg over the undelayed run's. The first failing delay of each controller
//! is reported.

use std::fmt::Write as _;

use crate::controllers::ControllerKind;
use crate::jobs::reproduce::findings::Finding;
use crate::jobs::reproduce::html::esc;
use crate::jobs::reproduce::ReportError;
use crate::metrics::Metrics;
use crate::run::Run;
use crate::scenario::Scenario;

/// A condition: its name, what it is, and the TOML that fig2 is changed by.
pub struct Condition {
    /// Short name (a file stem).
    pub name: &'static str,
    /// In words.
    pub what: &'static str,
    /// The scenario.
    pub scenario: Scenario,
}

/// The conditions whose linear margins are computed beside the runs.
pub const SERVO_CONDITIONS: [&str; 2] = ["servo-lag-mode", "servo-2nd-order"];
/// The command level the servo conditions' margins are computed at (deg).
pub const SERVO_ALPHA: f64 = 5.0;

/// The largest delay scanned (ms).
pub const SCAN_MAX_MS: u32 = 30;

/// fig2 with `edit` applied to its text (lines replaced) and `extra` appended.
fn fig2_with(name: &str, edit: &[(&str, &str)], extra: &str) -> Result<Scenario, ReportError> {
    let mut text = crate::scenario::presets::get("fig2").unwrap_or_default().to_string();
    for (from, to) in edit {
        text = text.replacen(from, to, 1);
    }
    text = text.replacen("name = \"fig2\"", &format!("name = \"fig2-{name}\""), 1);
    text.push_str(extra);
    Ok(Scenario::from_toml(&text, &format!("robustness/{name}.toml"), name)?)
}

/// The conditions, in order.
pub fn conditions() -> Result<Vec<Condition>, ReportError> {
    let c = |name, what, s: Result<Scenario, ReportError>| s.map(|scenario| Condition { name, what, scenario });
    Ok(vec![
        c("paper", "the paper's loop (fig2)", fig2_with("paper", &[], ""))?,
        c(
            "latency-5ms",
            "5 ms between command and servo",
            fig2_with("latency-5ms", &[], "\n[loop]\ninput_delay = 0.005\n"),
        )?,
        c(
            "latency-10ms",
            "10 ms between command and servo",
            fig2_with("latency-10ms", &[], "\n[loop]\ninput_delay = 0.010\n"),
        )?,
        c(
            "servo-lag-mode",
            "the 0.1 s lag in series with an unmodelled 150 rad/s, 0.7 mode",
            fig2_with(
                "servo-lag-mode",
                &[(
                    "command_limit = 20.0",
                    "command_limit = 20.0\nmodel = \"lag+second-order\"\nnatural_frequency = 150.0\ndamping = 0.7",
                )],
                "",
            ),
        )?,
        c(
            "servo-2nd-order",
            "second-order servo of 150 rad/s, 0.7 in place of the 0.1 s lag: 15 times faster than the design model (a gross mismatch, linearly unstable)",
            fig2_with(
                "servo-2nd-order",
                &[(
                    "command_limit = 20.0",
                    "command_limit = 20.0\nmodel = \"second-order\"\nnatural_frequency = 150.0\ndamping = 0.7",
                )],
                "",
            ),
        )?,
        c(
            "dryden",
            "Dryden turbulence, sigma 3 m/s, L 533.4 m",
            fig2_with("dryden", &[], "\n[gust]\nkind = \"dryden\"\nsigma = 3.0\nlength = 533.4\n"),
        )?,
        c(
            "sine-d2",
            "d2 a 2 Hz sine of amplitude 232 deg/s^2",
            fig2_with("sine-d2", &[("d2 = 232.0", "d2 = { kind = \"sine\", amplitude = 232.0, frequency = 2.0 }")], ""),
        )?,
        c(
            "no-preview",
            "preview off: the command only up to now",
            fig2_with("no-preview", &[("kind = \"eq27\"", "kind = \"eq27\"\npreview = false")], ""),
        )?,
    ])
}

/// Fly `kind` on `scenario` (its own noise stream) and return the metrics only.
fn fly(scenario: &Scenario, kind: ControllerKind) -> Result<Metrics, rpfc_core::control::ParamError> {
    Ok(Run::new(scenario, kind, scenario.seed)?.fly(&mut ()).metrics)
}

/// One row of the table.
#[derive(Debug, Clone)]
pub struct Row {
    /// The condition's name.
    pub condition: &'static str,
    /// In words.
    pub what: &'static str,
    /// The controller.
    pub kind: ControllerKind,
    /// The metrics.
    pub metrics: Metrics,
}

/// The robustness results: the table and the delay scan.
#[derive(Debug, Clone)]
pub struct Robustness {
    /// Every condition x controller.
    pub rows: Vec<Row>,
    /// Per controller, the scan: `(delay ms, metrics)`.
    pub scan: Vec<(ControllerKind, Vec<(u32, Metrics)>)>,
    /// Each condition's name and scenario file (`robustness/<name>.toml`).
    pub files: Vec<(&'static str, String)>,
    /// The linear margins of the [`SERVO_CONDITIONS`] at the plant input, alpha =
    /// [`SERVO_ALPHA`] (`plant` is the condition's name).
    pub servo_margins: Vec<super::margins::MarginRow>,
}

/// Fly every condition and the delay scan (in parallel threads; each run deterministic).
pub fn run() -> Result<Robustness, ReportError> {
    let conds = conditions()?;
    let mut scan_scenarios = Vec::new();
    for ms in 0..=SCAN_MAX_MS {
        let extra = format!("\n[loop]\ninput_delay = {}\n", ms as f64 / 1000.0);
        scan_scenarios.push((ms, fig2_with(&format!("delay-{ms}ms"), &[], &extra)?));
    }
    let cases: Vec<(usize, ControllerKind)> =
        (0..conds.len() + scan_scenarios.len()).flat_map(|i| ControllerKind::ALL.map(|k| (i, k))).collect();
    let scenario_of = |i: usize| if i < conds.len() { &conds[i].scenario } else { &scan_scenarios[i - conds.len()].1 };
    // the batch engine runs them (threads, results in order)
    let mut results = Vec::with_capacity(cases.len());
    crate::batch::for_each_ordered(
        &crate::batch::Exec::threads(None),
        [0, cases.len()],
        &std::sync::atomic::AtomicUsize::new(0),
        |j| {
            let (i, k) = cases[j];
            fly(scenario_of(i), k).map_err(crate::batch::BatchError::Param)
        },
        |_, m| {
            results.push(m);
            Ok(())
        },
    )
    .map_err(|e| match e {
        crate::batch::BatchError::Param(p) => ReportError::Param(p),
        other => ReportError::Analysis(format!("robustness runs: {other}")),
    })?;
    let mut rows = Vec::new();
    let mut scan: Vec<(ControllerKind, Vec<(u32, Metrics)>)> = ControllerKind::ALL.map(|k| (k, Vec::new())).to_vec();
    for (&(i, kind), m) in cases.iter().zip(results) {
        if i < conds.len() {
            rows.push(Row { condition: conds[i].name, what: conds[i].what, kind, metrics: m });
        } else if let Some(slot) = scan.iter_mut().find(|(k, _)| *k == kind) {
            slot.1.push((scan_scenarios[i - conds.len()].0, m));
        }
    }
    let files = conds.iter().map(|c| (c.name, c.scenario.to_toml())).collect();
    let mut servo_margins = Vec::new();
    for c in conds.iter().filter(|c| SERVO_CONDITIONS.contains(&c.name)) {
        for kind in ControllerKind::ALL {
            let margins = crate::analysis::margins_at(&c.scenario, kind, SERVO_ALPHA)
                .map_err(|e| ReportError::Analysis(format!("{} / {}: {e}", c.name, kind.name())))?;
            servo_margins.push(super::margins::MarginRow {
                plant: c.name,
                kind,
                margins,
                control_period: c.scenario.control_period,
            });
        }
    }
    Ok(Robustness { rows, scan, files, servo_margins })
}

/// Whether a delayed run failed against the undelayed one (see the module docs).
pub fn failed(m: &Metrics, base: &Metrics) -> bool {
    let offset = |m: &Metrics| m.max_abs_offset.unwrap_or(0.0);
    m.diverged || m.u_total_variation > 3.0 * base.u_total_variation || offset(m) > offset(base) + 1.0
}

impl Robustness {
    /// Per controller, the first failing delay of the scan (ms), if any.
    pub fn first_failures(&self) -> Vec<(ControllerKind, Option<u32>)> {
        self.scan
            .iter()
            .map(|(k, runs)| {
                let first = runs.first().and_then(|(_, base)| runs.iter().find(|(_, m)| failed(m, base)).map(|r| r.0));
                (*k, first)
            })
            .collect()
    }

    fn row(&self, condition: &str, kind: ControllerKind) -> Option<&Metrics> {
        self.rows.iter().find(|r| r.condition == condition && r.kind == kind).map(|r| &r.metrics)
    }

    /// `robustness.csv`: `condition,controller,iae,max_abs_offset,u_total_variation,
    /// max_abs_u,diverged,diverged_at` and, for the scan, `delay-<ms>ms` conditions.
    pub fn csv(&self) -> String {
        let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
        let _ = w.write_record([
            "condition",
            "controller",
            "iae",
            "max_abs_offset",
            "u_total_variation",
            "max_abs_u",
            "diverged",
            "diverged_at",
        ]);
        let num = crate::compare::csv_number;
        let opt = |v: Option<f64>| v.map(num).unwrap_or_default();
        let mut put = |cond: &str, m: &Metrics| {
            let _ = w.write_record([
                cond.to_string(),
                m.controller.clone(),
                num(m.iae),
                opt(m.max_abs_offset),
                num(m.u_total_variation),
                num(m.max_abs_u),
                m.diverged.to_string(),
                opt(m.diverged_at),
            ]);
        };
        for r in &self.rows {
            put(r.condition, &r.metrics);
        }
        for (_, runs) in &self.scan {
            for (ms, m) in runs {
                put(&format!("delay-{ms}ms"), m);
            }
        }
        String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
    }

    fn cell(m: Option<&Metrics>) -> String {
        match m {
            None => "-".into(),
            Some(m) if m.diverged => format!("diverged at {:.2} s", m.diverged_at.unwrap_or(0.0)),
            Some(m) => {
                let cycle = m.limit_cycle_summary().map_or(String::new(), |c| {
                    format!(
                        ", limit cycle of the {} at {:.1} Hz ±{:.2} deg",
                        c.signal.name().replace('_', " "),
                        c.frequency,
                        c.amplitude
                    )
                });
                format!(
                    "{:.1} / {} / {:.0}{cycle}",
                    m.iae,
                    m.max_abs_offset.map_or("-".into(), |o| format!("{o:.2}")),
                    m.u_total_variation
                )
            }
        }
    }

    fn conditions(&self) -> Vec<(&'static str, &'static str)> {
        let mut out: Vec<(&'static str, &'static str)> = Vec::new();
        for r in &self.rows {
            if !out.iter().any(|c| c.0 == r.condition) {
                out.push((r.condition, r.what));
            }
        }
        out
    }

    /// The Markdown section (for `summary.md`).
    pub fn markdown(&self) -> String {
        let mut out = String::from(
            "\n## Robustness beyond the paper (fig2)\n\nEach cell: IAE (deg s) / max |offset| (deg) / total variation of u (deg). \
             Preview on (the paper's setting) except in the no-preview row.\n\n| condition |",
        );
        for k in ControllerKind::ALL {
            let _ = write!(out, " {} |", k.label());
        }
        out.push_str("\n|---|");
        out.push_str(&"---|".repeat(ControllerKind::ALL.len()));
        out.push('\n');
        for (name, what) in self.conditions() {
            let _ = write!(out, "| {what} (`{name}`) |");
            for k in ControllerKind::ALL {
                let _ = write!(out, " {} |", Self::cell(self.row(name, k)));
            }
            out.push('\n');
        }
        let _ = write!(
            out,
            "\nLinear margins of the servo conditions at the plant input, alpha = {SERVO_ALPHA} (the margins of an \
             unstable closed loop mean nothing):\n\n"
        );
        out.push_str(&super::margins::margins_markdown_rows(&self.servo_margins, "condition"));
        out.push_str("\nFirst failing transport delay on fig2 (scan 0..30 ms in 1 ms; diverged, u oscillating with 3x the total variation, or the offset 1 deg larger):\n\n");
        for (k, first) in self.first_failures() {
            let _ = writeln!(
                out,
                "- {}: {}",
                k.label(),
                first.map_or(format!("none up to {SCAN_MAX_MS} ms"), |ms| format!("{ms} ms"))
            );
        }
        out
    }

    /// The HTML section (for `index.html`): one table per metric (IAE, max |offset|,
    /// total variation of u), conditions by controllers; a diverged run is marked, a limit
    /// cycle noted under the total variation; then the delay-scan figure.
    pub fn html(&self) -> String {
        let mut out = String::from(
            "<h2 id=\"robustness\">Robustness beyond the paper</h2>\n<p>fig2 flown under one change at a time \
             (<a href=\"robustness.csv\">robustness.csv</a>, scenario files in <code>robustness/</code>), one table per \
             metric; the lowest value of each row among the runs that neither diverge nor limit-cycle is shaded green. Preview on (the paper's setting) except in the \
             no-preview row.</p>\n",
        );
        type Pick = fn(&Metrics) -> Option<f64>;
        let tables: [(&str, &str, Pick, usize); 3] = [
            ("IAE (deg s)", "integrated absolute tracking error", |m| Some(m.iae), 1),
            ("max |offset| (deg)", "the largest steady tracking offset", |m| m.max_abs_offset, 2),
            (
                "TV u (deg)",
                "total variation of the fin command, the sum of |u(k) - u(k-1)|",
                |m| Some(m.u_total_variation),
                0,
            ),
        ];
        for (title, what, pick, digits) in tables {
            let _ = write!(
                out,
                "<h3>{}</h3>\n<p>{}.</p>\n<div class=\"wide\"><table>\n<tr><th>condition</th>",
                esc(title),
                esc(what)
            );
            for k in ControllerKind::ALL {
                let _ = write!(out, "<th>{}</th>", esc(k.label()));
            }
            out.push_str("</tr>\n");
            for (name, cond) in self.conditions() {
                let _ = write!(out, "<tr><td>{} (<code>{}</code>)</td>", esc(cond), esc(name));
                let row: Vec<Option<&Metrics>> = ControllerKind::ALL.iter().map(|&k| self.row(name, k)).collect();
                let values: Vec<Option<f64>> = row.iter().map(|m| m.filter(|m| !m.diverged).and_then(pick)).collect();
                // a limit cycle is no one's best, however small its number
                let best = row
                    .iter()
                    .zip(&values)
                    .filter(|(m, _)| m.is_some_and(|m| !m.limit_cycle))
                    .filter_map(|(_, v)| *v)
                    .fold(f64::INFINITY, f64::min);
                for (m, v) in row.iter().zip(&values) {
                    match (m, v) {
                        (None, _) => out.push_str("<td>-</td>"),
                        (Some(m), _) if m.diverged => {
                            let _ = write!(
                                out,
                                "<td class=\"failcell\">diverged at {:.2} s</td>",
                                m.diverged_at.unwrap_or(0.0)
                            );
                        }
                        (Some(m), v) => {
                            let cycle = if title.starts_with("TV") {
                                m.limit_cycle_summary().map_or(String::new(), |c| {
                                    format!(
                                        " (limit cycle of the {} at {:.1} Hz ±{:.2} deg)",
                                        c.signal.name().replace('_', " "),
                                        c.frequency,
                                        c.amplitude
                                    )
                                })
                            } else {
                                String::new()
                            };
                            let text = v.map_or("-".to_string(), |v| format!("{v:.digits$}"));
                            let class = if v.is_some_and(|v| v == best) { " class=\"best\"" } else { "" };
                            let _ = write!(out, "<td{class}>{}{}</td>", esc(&text), esc(&cycle));
                        }
                    }
                }
                out.push_str("</tr>\n");
            }
            out.push_str("</table></div>\n");
        }
        let _ = write!(
            out,
            "<h3>Linear margins of the servo conditions</h3>\n<p>At the plant input, alpha = {SERVO_ALPHA}, each \
             condition's own loop (the servo's extra states in the linear model): the nonlinear rows above beside the \
             linear prediction. The margins of an unstable closed loop are printed but mean nothing.</p>\n"
        );
        out.push_str(&super::margins::margins_html_labelled(&self.servo_margins, "condition"));
        out.push_str("<div class=\"fig\"><img src=\"robustness.svg\" alt=\"IAE and total variation of u against the transport delay\"></div>\n");
        out
    }

    /// The findings in numbers.
    pub fn findings(&self) -> Vec<Finding> {
        use ControllerKind::*;
        let mut out = Vec::new();
        let failures = self.first_failures();
        let fail_of = |k: ControllerKind| failures.iter().find(|f| f.0 == k).and_then(|f| f.1);
        let words = |k: ControllerKind| {
            fail_of(k).map_or(format!("no failure up to {SCAN_MAX_MS} ms"), |ms| format!("fails from {ms} ms"))
        };
        out.push(Finding {
            title: "Latency",
            text: format!(
                "With a transport delay between the command and the servo, on fig2: PFC + NDO {}, PFC {}, SDRE {}, IOL + ESO {} \
                 (diverged, a limit cycle of u, or a 1 deg larger offset). At 10 ms PFC + NDO gives {}; at 5 ms {} (the paper's \
                 loop: {}).",
                words(PfcNdo),
                words(Pfc),
                words(Sdre),
                words(IolEso),
                Self::cell(self.row("latency-10ms", PfcNdo)),
                Self::cell(self.row("latency-5ms", PfcNdo)),
                Self::cell(self.row("paper", PfcNdo)),
            ),
        });
        let pair = |cond: &str| {
            ControllerKind::ALL
                .iter()
                .map(|&k| format!("{} {}", k.label(), Self::cell(self.row(cond, k))))
                .collect::<Vec<_>>()
                .join("; ")
        };
        let linear = |cond: &str| {
            self.servo_margins
                .iter()
                .filter(|r| r.plant == cond)
                .map(|r| {
                    let m = &r.margins;
                    let f = |v: Option<f64>, scale: f64| v.map_or("-".to_string(), |v| format!("{:.1}", scale * v));
                    match m.stable {
                        Some(false) => {
                            format!("{} unstable (PM {} deg)", r.kind.label(), f(m.phase_margin.deg, 1.0))
                        }
                        _ => format!(
                            "{} stable, PM {} deg, DM {} ms",
                            r.kind.label(),
                            f(m.phase_margin.deg, 1.0),
                            f(m.delay_margin.s, 1e3)
                        ),
                    }
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        let unstable = |cond: &str| {
            self.servo_margins.iter().filter(|r| r.plant == cond && r.margins.stable == Some(false)).count()
        };
        out.push(Finding {
            title: "Unmodelled servo dynamics (corrected)",
            text: format!(
                "Correction: earlier reports said a second-order servo of 150 rad/s, 0.7 \"multiplies command activity by \
                 10 to 25\". That was wrong: the servo replaced the 0.1 s lag, so it is 15 times faster than the \
                 controllers' design model, {} of the 4 loops are linearly unstable \
                 with it (plant input, alpha = {SERVO_ALPHA}: {}), and the runs are rate-limited limit cycles, not a \
                 noisier command: {}. The honest condition keeps the design model's lag and adds an unmodelled 150 rad/s, \
                 0.7 mode in series (`[servo] model = \"lag+second-order\"`): linear {}; nonlinear IAE / max |offset| / \
                 TV(u) {}.",
                unstable("servo-2nd-order"),
                linear("servo-2nd-order"),
                pair("servo-2nd-order"),
                linear("servo-lag-mode"),
                pair("servo-lag-mode"),
            ),
        });
        out.push(Finding {
            title: "Gusts and a fast disturbance",
            text: format!(
                "IAE / max |offset| / TV(u) on fig2 with Dryden turbulence (3 m/s): {}. With d2 a 2 Hz sine: {}.",
                pair("dryden"),
                pair("sine-d2")
            ),
        });
        out
    }
}
