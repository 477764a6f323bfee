//! The margins section of `rpfc reproduce`: the four controllers' stability margins at
//! the plant input, alpha = 0, on the nominal, fig2 and fig3 plants
//! ([`crate::analysis::margins_at`]; definitions in `docs/margins.md`), as
//! `margins.csv`, a Markdown table in `summary.md`, a table in `index.html`, and the
//! delay-margin finding (PFC + NDO's delay margin against the control period).

use std::fmt::Write as _;

use crate::analysis::{self, Margins};
use crate::controllers::ControllerKind;
use crate::jobs::reproduce::findings::Finding;
use crate::jobs::reproduce::html::esc;
use crate::jobs::reproduce::ReportError;
use crate::scenario::Scenario;

/// The plants of the table, in order.
pub const PLANTS: [&str; 3] = ["nominal", "fig2", "fig3"];

/// One row: a plant, a controller, its margins.
#[derive(Debug, Clone)]
pub struct MarginRow {
    /// The plant (preset name).
    pub plant: &'static str,
    /// The controller.
    pub kind: ControllerKind,
    /// Its margins at alpha = 0.
    pub margins: Margins,
    /// The control period (s).
    pub control_period: f64,
}

/// The margins of every controller on every plant of [`PLANTS`] at alpha = 0 (in
/// parallel threads; each analysis is deterministic).
pub fn paper_margins() -> Result<Vec<MarginRow>, ReportError> {
    let scenarios: Vec<(&'static str, Scenario)> =
        PLANTS.iter().map(|&p| Scenario::load(p).map(|s| (p, s))).collect::<Result<_, _>>()?;
    let cases: Vec<(&'static str, &Scenario, ControllerKind)> =
        scenarios.iter().flat_map(|(p, s)| ControllerKind::ALL.map(|k| (*p, s, k))).collect();
    std::thread::scope(|sc| {
        let handles: Vec<_> = cases
            .iter()
            .map(|&(plant, s, kind)| {
                sc.spawn(move || {
                    analysis::margins_at(s, kind, 0.0)
                        .map(|margins| MarginRow { plant, kind, margins, control_period: s.control_period })
                        .map_err(|e| ReportError::Analysis(format!("{plant} / {}: {e}", kind.name())))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
    })
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map(|v| format!("{v:.digits$}")).unwrap_or_else(|| "-".into())
}

fn cells(r: &MarginRow) -> [String; 8] {
    let m = &r.margins;
    [
        r.plant.to_string(),
        r.kind.name().to_string(),
        num(m.gain_margin.lower_db, 1),
        num(m.gain_margin.upper_db, 1),
        num(m.phase_margin.deg, 1),
        num(m.phase_margin.frequency_rad_s, 1),
        num(m.delay_margin.s.map(|s| 1e3 * s), 1),
        num(m.disk_margin.alpha, 3),
    ]
}

const HEADER: [&str; 8] = [
    "plant",
    "controller",
    "lower GM (dB)",
    "upper GM (dB)",
    "PM (deg)",
    "at (rad/s)",
    "delay margin (ms)",
    "disk margin alpha",
];

/// `margins.csv`: one row per plant and controller (empty cells: no such margin).
pub fn margins_csv(rows: &[MarginRow]) -> String {
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    let _ = w.write_record([
        "plant",
        "controller",
        "gm_lower_db",
        "gm_upper_db",
        "pm_deg",
        "pm_frequency_rad_s",
        "dm_s",
        "disk_alpha",
        "stable",
    ]);
    let o = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    for r in rows {
        let m = &r.margins;
        let _ = w.write_record([
            r.plant.to_string(),
            r.kind.name().to_string(),
            o(m.gain_margin.lower_db),
            o(m.gain_margin.upper_db),
            o(m.phase_margin.deg),
            o(m.phase_margin.frequency_rad_s),
            o(m.delay_margin.s),
            o(m.disk_margin.alpha),
            m.stable.map(|s| s.to_string()).unwrap_or_default(),
        ]);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

/// The table as Markdown (a section of `summary.md`).
pub fn margins_markdown(rows: &[MarginRow]) -> String {
    let mut out = String::from(
        "\n## Stability margins at the plant input (alpha = 0)\n\nThe loop broken at the servo input, linearized at the operating point of the noise-free loop (definitions in rpfc's `docs/margins.md`; `rpfc margins` gives the crossings and the figures). A failing margin (6 dB / 45 deg / one control period) is marked ✗; the last columns give the closed loop and the verdict.\n\n",
    );
    out.push_str(&margins_markdown_rows(rows, "plant"));
    out
}

/// The rows as a Markdown table whose first column is headed `first`: failing cells
/// marked ✗, then the closed loop (stable / UNSTABLE) and the verdict.
pub fn margins_markdown_rows(rows: &[MarginRow], first: &str) -> String {
    let mut out = String::new();
    let mut header = HEADER;
    header[0] = first;
    let _ = writeln!(
        out,
        "| {} | closed loop | meets 6 dB / 45 deg / 1 period |\n|---|---|---:|---:|---:|---:|---:|---:|---|---|",
        header.join(" | ")
    );
    for r in rows {
        let c: Vec<String> =
            cells(r).iter().zip(failing(r)).map(|(c, bad)| if bad { format!("✗ {c}") } else { c.clone() }).collect();
        let _ = writeln!(out, "| {} | {} | {} |", c.join(" | "), closed_loop(r), verdict(r));
    }
    out
}

/// `stable`, `UNSTABLE`, or `-` (no linear model).
fn closed_loop(r: &MarginRow) -> &'static str {
    match r.margins.stable {
        Some(true) => "stable",
        Some(false) => "UNSTABLE",
        None => "-",
    }
}

/// A row's verdict against 6 dB / 45 deg / one control period: `yes`, `no: <what>`, or
/// `no: closed loop unstable`.
fn verdict(r: &MarginRow) -> String {
    if r.margins.stable == Some(false) {
        return "no: closed loop unstable".into();
    }
    let names = ["", "", "lower GM", "upper GM", "PM", "", "delay margin", ""];
    let which: Vec<&str> = names.iter().zip(failing(r)).filter(|(_, f)| *f).map(|(n, _)| *n).collect();
    if which.is_empty() {
        let m = &r.margins;
        format!("yes (PM {} deg, DM {} ms)", num(m.phase_margin.deg, 1), num(m.delay_margin.s.map(|s| 1e3 * s), 1))
    } else {
        let m = &r.margins;
        format!(
            "no: {} (PM {} deg, DM {} ms)",
            which.join(", "),
            num(m.phase_margin.deg, 1),
            num(m.delay_margin.s.map(|s| 1e3 * s), 1)
        )
    }
}

/// The classical requirement the report checks the margins against: a gain margin of
/// at least [`REQUIRED_GM_DB`] each way, a phase margin of at least [`REQUIRED_PM_DEG`],
/// a delay margin of at least one control period.
pub const REQUIRED_GM_DB: f64 = 6.0;
/// See [`REQUIRED_GM_DB`].
pub const REQUIRED_PM_DEG: f64 = 45.0;

/// Which of a row's cells ([`cells`] order) fail the requirement: lower GM above
/// -6 dB, upper GM below 6 dB, PM below 45 deg, delay margin below one control period
/// (a margin that does not exist, e.g. no lower gain margin, does not fail).
fn failing(r: &MarginRow) -> [bool; 8] {
    let m = &r.margins;
    let below = |v: Option<f64>, min: f64| v.is_some_and(|v| v < min);
    [
        false,
        false,
        m.gain_margin.lower_db.is_some_and(|v| v > -REQUIRED_GM_DB),
        below(m.gain_margin.upper_db, REQUIRED_GM_DB),
        below(m.phase_margin.deg, REQUIRED_PM_DEG),
        false,
        below(m.delay_margin.s, r.control_period),
        false,
    ]
}

/// The margins section of `index.html`: heading, definitions, the rule and the table.
pub fn margins_section_html(rows: &[MarginRow]) -> String {
    let period = rows.first().map_or(String::new(), |r| format!(" ({:.0} ms)", 1e3 * r.control_period));
    let mut out = format!("<h2 id=\"margins\">Stability margins at the plant input (alpha = 0)</h2>\n<p>The loop broken at the servo input, linearized at the operating point of the noise-free loop (definitions in rpfc's <code>docs/margins.md</code>; <a href=\"margins.csv\">margins.csv</a>). The requirement checked here is the classical one: a gain margin of at least 6 dB each way (lower GM -6 dB or below, upper GM 6 dB or above), a phase margin of at least 45 deg, and a delay margin of at least one control period{period}. <span class=\"fail\">&#x2717;</span> marks a margin that fails it; the last column names the failures.</p>\n");
    out.push_str(&margins_html(rows));
    out
}

/// The margins table alone, as HTML: failing cells marked (class `fail`, a ✗), the
/// closed loop (an unstable one marked), and a last column with the row's verdict.
pub fn margins_html(rows: &[MarginRow]) -> String {
    margins_html_labelled(rows, "plant")
}

/// [`margins_html`] with the first column headed `first`.
pub fn margins_html_labelled(rows: &[MarginRow], first: &str) -> String {
    let mut out = String::from("<div class=\"wide\"><table><tr>");
    let mut header = HEADER;
    header[0] = first;
    for h in header {
        let _ = write!(out, "<th>{}</th>", esc(h));
    }
    out.push_str("<th>closed loop</th><th>meets 6 dB / 45 deg / 1 period</th></tr>\n");
    let names = ["", "", "lower GM", "upper GM", "PM", "", "delay margin", ""];
    for r in rows {
        out.push_str("<tr>");
        let fails = failing(r);
        for (c, bad) in cells(r).iter().zip(fails) {
            if bad {
                let _ = write!(out, "<td class=\"failcell\">&#x2717; {}</td>", esc(c));
            } else {
                let _ = write!(out, "<td>{}</td>", esc(c));
            }
        }
        let which: Vec<&str> = names.iter().zip(fails).filter(|(_, f)| *f).map(|(n, _)| *n).collect();
        if r.margins.stable == Some(false) {
            out.push_str(
                "<td class=\"failcell\">&#x2717; UNSTABLE</td><td class=\"fail\">no: closed loop unstable</td>",
            );
        } else if which.is_empty() {
            let _ = write!(out, "<td>{}</td><td class=\"pass\">yes</td>", closed_loop(r));
        } else {
            let _ = write!(out, "<td>{}</td><td class=\"fail\">no: {}</td>", closed_loop(r), esc(&which.join(", ")));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table></div>\n");
    out
}

/// The delay-margin finding: PFC + NDO's delay margin on fig2 against the control period
/// and against PFC and SDRE.
pub fn delay_finding(rows: &[MarginRow]) -> Option<Finding> {
    let dm = |plant: &str, kind: ControllerKind| {
        rows.iter().find(|r| r.plant == plant && r.kind == kind).and_then(|r| r.margins.delay_margin.s)
    };
    let ndo = dm("fig2", ControllerKind::PfcNdo)?;
    let ts = rows.iter().find(|r| r.plant == "fig2")?.control_period;
    let pm = rows
        .iter()
        .find(|r| r.plant == "fig2" && r.kind == ControllerKind::PfcNdo)
        .and_then(|r| r.margins.phase_margin.deg)?;
    let others: Vec<String> = [ControllerKind::Pfc, ControllerKind::Sdre]
        .iter()
        .filter_map(|&k| dm("fig2", k).map(|s| format!("{} {:.1} ms", k.label(), 1e3 * s)))
        .collect();
    let range: Vec<f64> =
        PLANTS.iter().flat_map(|p| [ControllerKind::Pfc, ControllerKind::Sdre].map(|k| dm(p, k))).flatten().collect();
    let (lo, hi) = range.iter().fold((f64::INFINITY, 0.0_f64), |(a, b), &v| (a.min(v), b.max(v)));
    Some(Finding {
        title: "PFC + NDO has less than one control period of delay margin",
        text: format!(
            "Linearized at alpha = 0 on the fig2 plant and broken at the servo input, PFC + NDO has {pm:.1} deg of phase \
             margin and a delay margin of {:.1} ms: {} the {:.0} ms control period ({}; PFC and SDRE {:.1}-{:.1} ms over the \
             nominal, fig2 and fig3 plants). A flight computer that adds one period of computation and bus latency would \
             make the paper's controller unstable on this plant; `rpfc margins --verify` confirms it on the nonlinear loop.",
            1e3 * ndo,
            if ndo < ts { "less than" } else { "more than" },
            1e3 * ts,
            others.join(", "),
            1e3 * lo,
            1e3 * hi,
        ),
    })
}
