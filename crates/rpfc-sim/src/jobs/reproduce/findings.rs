//! Findings beyond the paper: what the reproduction shows that the paper does not say,
//! each stated with numbers from the run (`rpfc reproduce` puts them in `claims.md` and
//! `index.html`). A reproduction that only confirms is not a review.
//!
//! 1. **Noise in the command.** The NDO differentiates the measured state, so PFC + NDO
//!    passes the sensor noise to the fin command: the total variation of u in fig4
//!    (noisy) against fig2 (the same plant without noise), and against plain PFC in fig4.
//! 2. **The d1 estimate under noise.** The ratio RMS(d1) / RMS(d̂1 - d1) away from
//!    command changes (the signal-to-noise ratio of the estimate) in fig4, against fig2.
//! 3. **IOL + ESO is flown with a tenth of the alpha noise** (the paper's choice,
//!    `noise.iol_eso_alpha`): fig4 flown again with equal noise.
//! 4. **Only PFC reads the command ahead** (its coincidence points look 70 and 80 ms
//!    ahead; SDRE and IOL + ESO see only the command at t): PFC + NDO on fig2 flown again
//!    with the reference frozen at the current instant ([`NoPreview`]).

use crate::controllers::ControllerKind;
use crate::jobs::reproduce::claims::{ndo_error_split, PresetRuns};
use crate::metrics::Metrics;
use crate::run::Run;

/// One finding: a title and a paragraph with its numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    /// A short title.
    pub title: &'static str,
    /// What the numbers show.
    pub text: String,
}

use crate::reference::NoPreview;

fn metric<'a>(runs: &'a [PresetRuns], preset: &str, kind: ControllerKind) -> Option<&'a Metrics> {
    runs.iter().find(|r| r.scenario.name == preset)?.entries.iter().find(|e| e.kind == kind).map(|e| &e.metrics)
}

fn ratio(a: f64, b: f64) -> String {
    if b > 0.0 {
        format!("{:.1}x", a / b)
    } else {
        "-".into()
    }
}

/// The findings that the runs support (a finding whose presets are missing is left out).
pub fn findings(runs: &[PresetRuns]) -> Vec<Finding> {
    use ControllerKind::*;
    let mut out = Vec::new();
    // 1. noise in the command
    if let (Some(n), Some(q), Some(p)) =
        (metric(runs, "fig4", PfcNdo), metric(runs, "fig2", PfcNdo), metric(runs, "fig4", Pfc))
    {
        out.push(Finding {
            title: "PFC + NDO passes the sensor noise to the fin command",
            text: format!(
                "The total variation of the PFC + NDO command is {:.0} deg in fig4 (noise 0.1 deg, 1 deg/s, 0.1 deg) \
                 against {:.0} deg in fig2, the same plant without noise ({}), and {} that of plain PFC in fig4 ({:.0} deg). \
                 The NDO differentiates the measured state (x(k) - x(k-1)), so its estimate, and the command that cancels \
                 it, carry the noise at the full control rate: a servo and its power supply would see this activity. The \
                 paper's tracking numbers hold; its figures do not show this cost.",
                n.u_total_variation,
                q.u_total_variation,
                ratio(n.u_total_variation, q.u_total_variation),
                ratio(n.u_total_variation, p.u_total_variation),
                p.u_total_variation,
            ),
        });
    }
    // 2. the d1 estimate under noise
    let split = |preset: &str| {
        let r = runs.iter().find(|r| r.scenario.name == preset)?;
        let e = r.entries.iter().find(|e| e.kind == PfcNdo)?;
        Some(ndo_error_split(r.scenario, e))
    };
    if let (Some(noisy), Some(clean)) = (split("fig4"), split("fig2"))
        && let ((Some(e4), Some(d4), _), (Some(e2), Some(d2), _), (Some(e4b), Some(d4b), _)) =
            (noisy[0], clean[0], noisy[1])
    {
        out.push(Finding {
                title: "Under the paper's noise the d1 estimate is mostly noise",
                text: format!(
                    "Away from command changes, in fig4 the true d1 has an RMS of {d4:.3} deg/s and the NDO's error on it \
                     {e4:.3} deg/s: a signal-to-noise ratio of {:.2} (in fig2, without noise, the error is {e2:.4} deg/s, \
                     a ratio of {:.0}). The d2 channel fares better (RMS {d4b:.1} deg/s², error {e4b:.1} deg/s², ratio {:.1}). \
                     With gains [20, 30, 40] 1/s the observer cannot separate d1 from the alpha noise; a d1 estimate at this \
                     noise level would need lower gains or a filtered measurement.",
                    d4 / e4,
                    d2 / e2.max(f64::MIN_POSITIVE),
                    d4b / e4b,
                ),
            });
    }
    // 3. IOL + ESO with equal noise
    if let Some(r) = runs.iter().find(|r| r.scenario.name == "fig4")
        && let (Some(paper), Some(alpha)) = (metric(runs, "fig4", IolEso), r.scenario.noise.iol_eso_alpha)
    {
        let mut equal = r.scenario.clone();
        equal.noise.iol_eso_alpha = None;
        let seed = paper.seed;
        if let Ok(run) = Run::new(&equal, IolEso, seed) {
            let m = run.fly(&mut ()).metrics;
            let offset = |m: &Metrics| m.max_abs_offset.map(|v| format!("{v:.3} deg")).unwrap_or_else(|| "-".into());
            out.push(Finding {
                    title: "IOL + ESO is compared with a tenth of the alpha noise",
                    text: format!(
                        "The paper flies IOL + ESO with alpha noise {alpha} deg where the others get {} deg. With the same \
                         noise as the others (fig4, --equal-noise), IOL + ESO's total variation of u grows from {:.0} to \
                         {:.0} deg, its max |steady offset| goes from {} to {}, its IAE from {:.2} to {:.2} deg s{}. \
                         The comparison in the paper's Figure 4-7 favours IOL + ESO on noise.",
                        r.scenario.noise.alpha,
                        paper.u_total_variation,
                        m.u_total_variation,
                        offset(paper),
                        offset(&m),
                        paper.iae,
                        m.iae,
                        if m.diverged { " and it diverges" } else { "" },
                    ),
                });
        }
    }
    // 4. preview
    if let Some(r) = runs.iter().find(|r| r.scenario.name == "fig2") {
        let flyable = metric(runs, "fig2", PfcNdo).and_then(|w| Some((w, Run::new(r.scenario, PfcNdo, w.seed).ok()?)));
        if let Some((with, run)) = flyable {
            let m = run.map_controller(NoPreview).fly(&mut ()).metrics;
            let others = [Sdre, IolEso]
                .iter()
                .filter_map(|&k| metric(runs, "fig2", k).map(|x| format!("{} {:.2}", k.label(), x.iae)))
                .collect::<Vec<_>>()
                .join(", ");
            out.push(Finding {
                title: "Only PFC reads the command ahead",
                text: format!(
                    "PFC's coincidence points ({:?} periods) read the command up to {:.0} ms ahead; SDRE and IOL + ESO see \
                     only the command at t. On fig2, PFC + NDO's IAE is {:.2} deg s with this preview and {:.2} deg s when \
                     it too sees only the current command (the others: {others} deg s). The paper's IAE comparison mixes \
                     a controller that knows the future command with two that do not.",
                    r.scenario.pfc.coincidence,
                    1e3 * r.scenario.control_period * f64::from(r.scenario.pfc.coincidence.last().copied().unwrap_or(0)),
                    with.iae,
                    m.iae,
                ),
            });
        }
    }
    out
}

/// The findings as Markdown (a section of `claims.md`).
pub fn findings_markdown(findings: &[Finding]) -> String {
    let mut out = String::from("\n# Findings beyond the paper\n\nWhat the reproduction shows that the paper does not say (numbers from this run).\n");
    for (i, f) in findings.iter().enumerate() {
        out.push_str(&format!("\n## {}. {}\n\n{}\n", i + 1, f.title, f.text));
    }
    out
}

#[cfg(test)]
mod tests {
    use crate::reference::Frozen;
    use rpfc_core::Reference;

    #[test]
    fn frozen_reference_never_looks_ahead() {
        let step = |t: f64| if t < 1.0 { 0.0 } else { 5.0 };
        let f = Frozen { reference: &step, now: 0.95 };
        assert_eq!((f.value(0.5), f.value(0.95), f.value(1.03)), (0.0, 0.0, 0.0));
        let f = Frozen { reference: &step, now: 1.0 };
        assert_eq!(f.value(1.08), 5.0);
    }
}
