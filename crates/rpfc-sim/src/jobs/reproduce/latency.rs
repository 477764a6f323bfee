//! The sensor-latency section of `rpfc reproduce`, beyond the paper: fig2 with one control
//! period of delay on one measurement (`[sensor.<channel>] delay = 1`, alpha, q or
//! delta), alpha = [`ALPHA`], the four controllers. For each, the exact delay margin at
//! the plant input of the linear model with that sensor delay in it
//! ([`crate::analysis::margins_at`], as `rpfc margins`), and its nonlinear confirmation:
//! the first failing `[loop] input_delay` of the nonlinear loop, bisected to 0.1 ms
//! ([`crate::analysis::verify::bisect`], as `rpfc margins --verify`). The undelayed loop
//! is the first row. A delay margin under one control period fails (a flight computer
//! that adds one period of latency makes that loop unstable).

use std::fmt::Write as _;

use crate::analysis::{self, Bisected};
use crate::controllers::ControllerKind;
use crate::jobs::reproduce::findings::Finding;
use crate::jobs::reproduce::html::esc;
use crate::jobs::reproduce::ReportError;
use crate::scenario::Scenario;

/// The command level (deg).
pub const ALPHA: f64 = 5.0;
/// The delayed measurements, in order (`None`: no sensor delay).
pub const DELAYED: [Option<&str>; 4] = [None, Some("alpha"), Some("q"), Some("delta")];

/// One cell: a delayed measurement, a controller, its linear and nonlinear margins.
#[derive(Debug, Clone)]
pub struct LatencyCell {
    /// The delayed measurement (`None`: none).
    pub delayed: Option<&'static str>,
    /// The controller.
    pub kind: ControllerKind,
    /// Whether the linear closed loop is stable.
    pub stable: Option<bool>,
    /// The exact delay margin at the plant input (s).
    pub linear_s: Option<f64>,
    /// The bisected nonlinear one (`None`: not stable, or not bisected).
    pub nonlinear: Option<Bisected>,
    /// The control period (s).
    pub control_period: f64,
}

/// fig2 with one period of delay on `channel`.
fn scenario(channel: Option<&str>) -> Result<Scenario, ReportError> {
    let mut text = crate::scenario::presets::get("fig2").unwrap_or_default().to_string();
    let name = channel.map_or("fig2".to_string(), |c| format!("fig2-{c}-delay"));
    text = text.replacen("name = \"fig2\"", &format!("name = \"{name}\""), 1);
    if let Some(c) = channel {
        let _ = write!(text, "\n[sensor.{c}]\ndelay = 1\n");
    }
    Ok(Scenario::from_toml(&text, &format!("latency/{name}.toml"), &name)?)
}

/// Every cell (the analyses and bisections through the batch engine, in order).
pub fn run() -> Result<Vec<LatencyCell>, ReportError> {
    let scenarios: Vec<Scenario> = DELAYED.iter().map(|&c| scenario(c)).collect::<Result<_, _>>()?;
    let cases: Vec<(usize, ControllerKind)> =
        (0..DELAYED.len()).flat_map(|i| ControllerKind::ALL.map(|k| (i, k))).collect();
    let mut out = Vec::with_capacity(cases.len());
    let cell = |j: usize| -> Result<LatencyCell, String> {
        let (i, kind) = cases[j];
        let sc = &scenarios[i];
        let what = |e: analysis::AnalysisError| format!("{} / {}: {e}", sc.name, kind.name());
        let a = analysis::analyze(sc, kind, ALPHA).map_err(what)?;
        let nonlinear = analysis::verify::bisect(sc, &sc.plant(), &a).map_err(what)?.map(|n| n.delay_s);
        Ok(LatencyCell {
            delayed: DELAYED[i],
            kind,
            stable: a.margins.stable,
            linear_s: a.margins.delay_margin.s,
            nonlinear,
            control_period: sc.control_period,
        })
    };
    crate::batch::for_each_ordered(
        &crate::batch::Exec::threads(None),
        [0, cases.len()],
        &std::sync::atomic::AtomicUsize::new(0),
        |j| Ok(cell(j)),
        |_, c| {
            out.push(c);
            Ok(())
        },
    )
    .map_err(|e| ReportError::Analysis(format!("latency: {e}")))?;
    out.into_iter().collect::<Result<Vec<_>, String>>().map_err(ReportError::Analysis)
}

fn label(delayed: Option<&str>) -> String {
    delayed.map_or("none (the paper's loop)".into(), |c| format!("{c}, one period"))
}

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |s| format!("{:.2}", 1e3 * s))
}

impl LatencyCell {
    /// Linear / nonlinear delay margin (ms), or why there is none.
    pub fn text(&self) -> String {
        if self.stable == Some(false) {
            return "UNSTABLE".into();
        }
        let nl = match &self.nonlinear {
            Some(b) if b.nonlinear.is_some() => ms(b.nonlinear),
            Some(b) => b.note.unwrap_or("-").to_string(),
            None => "-".into(),
        };
        format!("{} / {nl}", ms(self.linear_s))
    }

    /// Under one control period (or unstable).
    pub fn fails(&self) -> bool {
        self.stable == Some(false) || self.linear_s.is_some_and(|s| s < self.control_period)
    }
}

fn find<'a>(cells: &'a [LatencyCell], delayed: Option<&str>, kind: ControllerKind) -> Option<&'a LatencyCell> {
    cells.iter().find(|c| c.delayed == delayed && c.kind == kind)
}

/// The Markdown section (for `summary.md`).
pub fn markdown(cells: &[LatencyCell]) -> String {
    let mut out = format!(
        "\n## Sensor latency (fig2, alpha = {ALPHA})\n\nInput-delay margin at the plant input with one control period of \
         delay on one measurement, linear (exact, `rpfc margins`) / nonlinear (bisected to 0.1 ms, `rpfc margins \
         --verify`), ms; ✗: under one control period.\n\n| delayed measurement |"
    );
    for k in ControllerKind::ALL {
        let _ = write!(out, " {} |", k.label());
    }
    out.push_str("\n|---|");
    out.push_str(&"---:|".repeat(ControllerKind::ALL.len()));
    out.push('\n');
    for d in DELAYED {
        let _ = write!(out, "| {} |", label(d));
        for k in ControllerKind::ALL {
            let c = find(cells, d, k);
            let t = c.map_or("-".into(), |c| if c.fails() { format!("✗ {}", c.text()) } else { c.text() });
            let _ = write!(out, " {t} |");
        }
        out.push('\n');
    }
    out
}

/// The HTML section (for `index.html`).
pub fn html(cells: &[LatencyCell]) -> String {
    let period = cells.first().map_or(String::new(), |c| format!(" ({:.0} ms)", 1e3 * c.control_period));
    let mut out = format!(
        "<h2 id=\"latency\">Sensor latency</h2>\n<p>fig2 at alpha = {ALPHA}, one control period of delay on one \
         measurement (<code>[sensor.&lt;channel&gt;] delay = 1</code>). Each cell: the input-delay margin at the plant \
         input (ms) of the linear model with that delay in it (exact, as <code>rpfc margins</code>) / the nonlinear \
         loop's first failing input delay, bisected to 0.1 ms (as <code>rpfc margins --verify</code>). \
         <span class=\"fail\">&#x2717;</span> marks a margin under one control period{period}.</p>\n\
         <div class=\"wide\"><table>\n<tr><th>delayed measurement</th>"
    );
    for k in ControllerKind::ALL {
        let _ = write!(out, "<th>{}</th>", esc(k.label()));
    }
    out.push_str("</tr>\n");
    for d in DELAYED {
        let _ = write!(out, "<tr><td>{}</td>", esc(&label(d)));
        for k in ControllerKind::ALL {
            match find(cells, d, k) {
                None => out.push_str("<td>-</td>"),
                Some(c) if c.fails() => {
                    let _ = write!(out, "<td class=\"failcell\">&#x2717; {}</td>", esc(&c.text()));
                }
                Some(c) => {
                    let _ = write!(out, "<td>{}</td>", esc(&c.text()));
                }
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table></div>\n");
    out
}

/// The finding: PFC + NDO against the others with a late fin or pitch-rate measurement.
pub fn finding(cells: &[LatencyCell]) -> Option<Finding> {
    use ControllerKind::*;
    let t = |d: &str, k| find(cells, Some(d), k).map(LatencyCell::text).unwrap_or_else(|| "-".into());
    let ts = cells.first()?.control_period;
    Some(Finding {
        title: "Sensor latency: PFC + NDO cannot take a late fin or pitch-rate measurement",
        text: format!(
            "fig2 at alpha = {ALPHA}, one control period ({:.0} ms) of delay on one measurement, input-delay margin at \
             the plant input, linear / nonlinear (ms): with the fin position late, PFC + NDO {}, PFC {}, SDRE {}, IOL + \
             ESO {}; with the pitch rate late, PFC + NDO {}, PFC {}, SDRE {}; with alpha late, PFC + NDO {}, IOL + ESO {}. \
             A flight computer whose fin or rate measurement is one period old leaves the paper's controller almost no \
             delay margin.",
            1e3 * ts,
            t("delta", PfcNdo),
            t("delta", Pfc),
            t("delta", Sdre),
            t("delta", IolEso),
            t("q", PfcNdo),
            t("q", Pfc),
            t("q", Sdre),
            t("alpha", PfcNdo),
            t("alpha", IolEso),
        ),
    })
}
