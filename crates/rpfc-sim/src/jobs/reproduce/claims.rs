//! The paper's four claims (PAPER-NOTES), each checked from the runs by an explicit
//! criterion. Every criterion is a list of numeric checks `value op threshold`; a claim
//! passes when all its checks pass.
//!
//! | claim | presets | checks |
//! |---|---|---|
//! | 1. Under uncertainty and disturbances PFC and SDRE keep a constant offset; PFC + NDO and IOL + ESO track without offset | fig2, fig3 | `max_abs_offset` >= [`OFFSET_KEPT`] for pfc and sdre; <= [`OFFSET_NONE`] for pfc-ndo and iol-eso |
//! | 2. The NDO estimates are close to the true lumped disturbances except just after sudden command changes | fig2, fig3 | per channel, away from command changes (outside `[t_c - ANTICIPATION, t_c + TRANSIENT)` around each change `t_c`, `t = 0` included): RMS(d_hat - d) <= [`NDO_CLOSE`] x RMS(d) + [`NDO_FLOOR`]; and at every sample there \|d_hat - d\| <= [`NDO_MAX_ERROR`] (0.02 deg/s, 5 deg/s², 0.5 deg/s) |
//! | 3. With noise, SDRE and PFC keep their offset and are insensitive to the noise; IOL + ESO (with a tenth of the alpha noise) degrades and its command oscillates; PFC + NDO stays accurate | fig4 vs fig2, fig5 vs fig3 | pfc, sdre: `max_abs_offset` >= [`OFFSET_KEPT`] and every window's offset within [`NOISE_INSENSITIVE`] of the noise-free run; iol-eso: the largest total variation of u of the four and at least [`OSCILLATION_RATIO`] x its noise-free value; pfc-ndo: `max_abs_offset` <= [`OFFSET_NONE`] |
//! | 4. Under saturation (25 deg) no controller tracks; once the command is within reach (-10 deg) PFC + NDO recovers quickly; SDRE and PFC keep their offset | fig6, fig7 | every controller: mean abs error over [1.5, 1.9] s >= [`NOT_TRACKING`]; pfc-ndo: `recovery_time` <= [`QUICK_RECOVERY`]; pfc, sdre: `max_abs_offset` >= [`OFFSET_KEPT`] and no recovery |

use std::fmt::Write as _;

use crate::compare::Entry;
use crate::controllers::ControllerKind;
use crate::scenario::Scenario;
use crate::text::md_cell;

/// A steady offset that counts as "kept" (deg).
pub const OFFSET_KEPT: f64 = 0.5;
/// A steady offset that counts as "none" (deg).
pub const OFFSET_NONE: f64 = 0.1;
/// Length of the window after a command change excluded from "close" (s).
pub const TRANSIENT: f64 = 0.5;
/// How long before a command change the transient window starts (s): PFC reads the
/// command ahead (coincidence points up to 8 periods = 0.08 s) and starts to move early.
pub const ANTICIPATION: f64 = 0.1;
/// Allowed RMS estimation error away from command changes, relative to the RMS of d.
pub const NDO_CLOSE: f64 = 0.1;
/// Absolute floor of that allowance (per channel units), for channels where d ~ 0.
pub const NDO_FLOOR: f64 = 0.01;
/// Largest change of a steady offset due to noise that counts as "insensitive" (deg).
pub const NOISE_INSENSITIVE: f64 = 0.1;
/// Growth of the total variation of u that counts as "oscillates".
pub const OSCILLATION_RATIO: f64 = 5.0;
/// Mean |error| over [1.5, 1.9] s that counts as "does not track" 25 deg (deg).
pub const NOT_TRACKING: f64 = 2.0;
/// A recovery time that counts as "quick" (s).
pub const QUICK_RECOVERY: f64 = 1.0;

/// One numeric check.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What is checked, e.g. `fig2 pfc max_abs_offset`.
    pub what: String,
    /// The measured value (NaN when it does not exist, e.g. no recovery).
    pub value: f64,
    /// `>=` or `<=`.
    pub op: &'static str,
    /// The threshold.
    pub threshold: f64,
    /// Whether it holds.
    pub pass: bool,
}

fn check(what: impl Into<String>, value: Option<f64>, op: &'static str, threshold: f64) -> Check {
    let v = value.unwrap_or(f64::NAN);
    let pass = match op {
        ">=" => v >= threshold,
        "<=" => v <= threshold,
        _ => false,
    };
    Check { what: what.into(), value: v, op, threshold, pass }
}

/// One of the paper's claims and its verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// 1 to 4.
    pub id: u8,
    /// The claim, in words.
    pub statement: &'static str,
    /// The criterion, in words.
    pub criterion: &'static str,
    /// The checks.
    pub checks: Vec<Check>,
}

impl Claim {
    /// All checks pass (and there is at least one).
    pub fn pass(&self) -> bool {
        !self.checks.is_empty() && self.checks.iter().all(|c| c.pass)
    }
}

/// A preset's scenario and its runs.
pub struct PresetRuns<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its runs, one per controller.
    pub entries: &'a [Entry],
}

fn find<'a>(runs: &'a [PresetRuns<'a>], preset: &str) -> Option<&'a PresetRuns<'a>> {
    runs.iter().find(|r| r.scenario.name == preset)
}

/// The run of `kind` in preset `p`, if both are there.
fn entry<'a>(p: Option<&'a PresetRuns<'a>>, kind: ControllerKind) -> Option<&'a Entry> {
    p?.entries.iter().find(|e| e.kind == kind)
}

fn rms(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (n > 0).then(|| (s / n as f64).sqrt())
}

/// The largest |d_hat - d| allowed away from command changes, per channel, in the
/// paper's units (d1 deg/s, d2 deg/s², d3 deg/s): claim 2's absolute bound. 1.7 to 2.7
/// times the worst error rpfc measures on fig2 / fig3 (0.011 / 0.009 deg/s, 1.5 / 3.0
/// deg/s², 0.20 / 0.18 deg/s), so that an observer twice as inaccurate fails; against
/// the disturbances themselves (|d1| up to 0.19 deg/s, |d2| up to 350 deg/s², |d3| up to
/// 2.7 deg/s away from the changes) that is 11 %, 1.4 % and 19 % of the largest value.
pub const NDO_MAX_ERROR: [f64; 3] = [0.02, 5.0, 0.5];

/// The samples of a run with an NDO estimate: `(t, d_hat, the disturbance over the
/// period the observer has seen, near a command change)`.
fn ndo_pairs(scenario: &Scenario, e: &Entry) -> Vec<(f64, [f64; 3], [f64; 3], bool)> {
    let mut changes = vec![0.0];
    changes.extend(scenario.reference.step_times());
    let near = |t: f64| changes.iter().any(|&c| t >= c - ANTICIPATION - 1e-9 && t < c + TRANSIENT);
    e.run
        .samples
        .iter()
        .enumerate()
        .filter_map(|(k, s)| {
            let prev = k.checked_sub(1).and_then(|p| e.run.samples.get(p));
            Some((s.t, s.d_hat?, s.d_seen(prev)?, near(s.t)))
        })
        .collect()
}

/// Per channel, the largest |d_hat - d| away from command changes (outside the windows
/// of [`ndo_error_split`]).
pub fn ndo_max_error_away(scenario: &Scenario, e: &Entry) -> [Option<f64>; 3] {
    let pairs = ndo_pairs(scenario, e);
    std::array::from_fn(|ch| {
        pairs
            .iter()
            .filter(|p| !p.3)
            .map(|p| (p.1[ch] - p.2[ch]).abs())
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
    })
}

/// NDO error statistics of a run: per channel (RMS error away from changes, RMS of d
/// away from changes, RMS error just after changes).
pub fn ndo_error_split(scenario: &Scenario, e: &Entry) -> [(Option<f64>, Option<f64>, Option<f64>); 3] {
    let mut out = [(None, None, None); 3];
    let pairs = ndo_pairs(scenario, e);
    for (ch, slot) in out.iter_mut().enumerate() {
        let away = || pairs.iter().filter(|p| !p.3).map(|p| (p.1[ch], p.2[ch]));
        let close = || pairs.iter().filter(|p| p.3).map(|p| (p.1[ch], p.2[ch]));
        *slot = (rms(away().map(|(h, d)| h - d)), rms(away().map(|(_, d)| d)), rms(close().map(|(h, d)| h - d)));
    }
    out
}

fn mean_abs_error(e: &Entry, t0: f64, t1: f64) -> Option<f64> {
    let (sum, n) = e
        .run
        .samples
        .iter()
        .filter(|s| s.t >= t0 - 1e-9 && s.t <= t1 + 1e-9)
        .fold((0.0, 0usize), |(sum, n), s| (sum + (s.x[0] - s.alpha_ref).abs(), n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Check the four claims on the runs of the paper's presets (`fig2` ... `fig7`, all
/// four controllers). A missing preset or controller makes its checks fail.
pub fn evaluate(runs: &[PresetRuns]) -> Vec<Claim> {
    use ControllerKind::*;
    let mut claims = Vec::new();

    // claim 1
    let mut checks = Vec::new();
    for preset in ["fig2", "fig3"] {
        let p = find(runs, preset);
        for (kind, op, thr) in [
            (Pfc, ">=", OFFSET_KEPT),
            (Sdre, ">=", OFFSET_KEPT),
            (PfcNdo, "<=", OFFSET_NONE),
            (IolEso, "<=", OFFSET_NONE),
        ] {
            let v = entry(p, kind).and_then(|e| e.metrics.max_abs_offset);
            checks.push(check(format!("{preset} {kind} max |offset| (deg)"), v, op, thr));
        }
    }
    claims.push(Claim {
        id: 1,
        statement: "Under uncertainty and disturbances, PFC and SDRE keep a constant tracking offset; PFC + NDO and IOL + ESO track without offset (Figs 2-3).",
        criterion: "fig2, fig3: max |steady offset| >= 0.5 deg for pfc and sdre, <= 0.1 deg for pfc-ndo and iol-eso.",
        checks,
    });

    // claim 2
    let mut checks = Vec::new();
    for preset in ["fig2", "fig3"] {
        let Some((p, e)) = find(runs, preset).and_then(|p| entry(Some(p), PfcNdo).map(|e| (p, e))) else {
            checks.push(check(format!("{preset} pfc-ndo run"), None, ">=", 0.0));
            continue;
        };
        let max_away = ndo_max_error_away(p.scenario, e);
        let units = ["deg/s", "deg/s²", "deg/s"];
        for (ch, (err_away, d_away, _)) in ndo_error_split(p.scenario, e).into_iter().enumerate() {
            let allowed = d_away.map(|d| NDO_CLOSE * d + NDO_FLOOR);
            checks.push(check(
                format!("{preset} d{} RMS error away from command changes ({})", ch + 1, units[ch]),
                err_away,
                "<=",
                allowed.unwrap_or(f64::NAN),
            ));
            // an absolute bound on every sample away from the changes
            checks.push(check(
                format!("{preset} d{} largest |error| away from command changes ({})", ch + 1, units[ch]),
                max_away[ch],
                "<=",
                NDO_MAX_ERROR[ch],
            ));
        }
    }
    claims.push(Claim {
        id: 2,
        statement: "The NDO estimates of the lumped disturbances are close to the true ones except just after sudden command changes (Figs 2-3 b, d, f).",
        criterion: "fig2, fig3, each channel: outside [t_c - 0.1 s, t_c + 0.5 s) around each command change t_c (PFC + NDO reads the command 0.08 s ahead), RMS(d_hat - d) <= 0.1 RMS(d) + 0.01, and at every sample there |d_hat - d| <= 0.02 deg/s (d1), 5 deg/s² (d2), 0.5 deg/s (d3).",
        checks,
    });

    // claim 3
    let mut checks = Vec::new();
    for (noisy, clean) in [("fig4", "fig2"), ("fig5", "fig3")] {
        let (pn, pc) = (find(runs, noisy), find(runs, clean));
        for kind in [Pfc, Sdre] {
            let en = entry(pn, kind);
            let ec = entry(pc, kind);
            checks.push(check(
                format!("{noisy} {kind} max |offset| (deg)"),
                en.and_then(|e| e.metrics.max_abs_offset),
                ">=",
                OFFSET_KEPT,
            ));
            let change = match (en, ec) {
                (Some(en), Some(ec)) => en
                    .metrics
                    .offsets
                    .iter()
                    .zip(&ec.metrics.offsets)
                    .map(|(a, b)| match (a.mean_error, b.mean_error) {
                        (Some(a), Some(b)) => (a - b).abs(),
                        _ => f64::NAN,
                    })
                    .try_fold(0.0_f64, |m, v| (!v.is_nan()).then(|| m.max(v))),
                _ => None,
            };
            checks.push(check(
                format!("{noisy} vs {clean} {kind} largest change of an offset (deg)"),
                change,
                "<=",
                NOISE_INSENSITIVE,
            ));
        }
        let tv = |p: Option<&PresetRuns>, k| entry(p, k).map(|e| e.metrics.u_total_variation);
        let iol_n = tv(pn, IolEso);
        let others = [Pfc, PfcNdo, Sdre].iter().map(|&k| tv(pn, k)).try_fold(0.0_f64, |m, v| v.map(|v| m.max(v)));
        checks.push(check(
            format!("{noisy} iol-eso TV(u) minus the largest other TV(u) (deg)"),
            iol_n.zip(others).map(|(a, b)| a - b),
            ">=",
            0.0,
        ));
        checks.push(check(
            format!("{noisy} iol-eso TV(u) / {clean} iol-eso TV(u)"),
            iol_n.zip(tv(pc, IolEso)).map(|(a, b)| a / b),
            ">=",
            OSCILLATION_RATIO,
        ));
        checks.push(check(
            format!("{noisy} pfc-ndo max |offset| (deg)"),
            entry(pn, PfcNdo).and_then(|e| e.metrics.max_abs_offset),
            "<=",
            OFFSET_NONE,
        ));
    }
    claims.push(Claim {
        id: 3,
        statement: "With measurement noise, SDRE and PFC still keep their offset and are insensitive to the noise; IOL + ESO, even with a tenth of the alpha noise, degrades and its command oscillates; PFC + NDO stays accurate (Figs 4-5).",
        criterion: "fig4 (vs fig2), fig5 (vs fig3): pfc and sdre keep max |offset| >= 0.5 deg and no window's offset moves by more than 0.1 deg; iol-eso has the largest total variation of u of the four and at least 5x its noise-free value; pfc-ndo max |offset| <= 0.1 deg.",
        checks,
    });

    // claim 4
    let mut checks = Vec::new();
    for preset in ["fig6", "fig7"] {
        let p = find(runs, preset);
        for kind in ControllerKind::ALL {
            let v = entry(p, kind).and_then(|e| mean_abs_error(e, 1.5, 1.9));
            checks.push(check(format!("{preset} {kind} mean |error| over [1.5, 1.9] s (deg)"), v, ">=", NOT_TRACKING));
        }
        let ndo = entry(p, PfcNdo);
        checks.push(check(
            format!("{preset} pfc-ndo recovery time (s)"),
            ndo.and_then(|e| e.metrics.recovery_time),
            "<=",
            QUICK_RECOVERY,
        ));
        for kind in [Pfc, Sdre] {
            let e = entry(p, kind);
            checks.push(check(
                format!("{preset} {kind} max |offset| (deg)"),
                e.and_then(|e| e.metrics.max_abs_offset),
                ">=",
                OFFSET_KEPT,
            ));
            let recovered = e.map(|e| if e.metrics.recovery_time.is_some() { 1.0 } else { 0.0 });
            checks.push(check(format!("{preset} {kind} recovered (1 = yes)"), recovered, "<=", 0.0));
        }
    }
    claims.push(Claim {
        id: 4,
        statement: "Under saturation (25 deg command) no controller tracks; once the command comes back within reach (-10 deg), PFC + NDO recovers quickly; SDRE and PFC keep their offset (Figs 6-7).",
        criterion: "fig6, fig7: every controller's mean |error| over [1.5, 1.9] s >= 2 deg; pfc-ndo recovers (|error| within 0.5 deg until 3.9 s) within 1 s of the 2 s command change; pfc and sdre keep max |offset| >= 0.5 deg and never recover.",
        checks,
    });
    claims
}

fn fmt_value(v: f64) -> String {
    if v.is_nan() {
        "none".into()
    } else {
        format!("{v:.4}")
    }
}

/// `claims.md`.
pub fn claims_markdown(claims: &[Claim]) -> String {
    let mut out = String::from("# The paper's claims, checked\n\n");
    out.push_str("Each claim is checked from the runs of `rpfc reproduce` by the criterion stated below it ");
    out.push_str("(thresholds in `rpfc_sim::report::claims`).\n\n");
    out.push_str("| claim | verdict |\n|---|---|\n");
    for c in claims {
        let _ =
            writeln!(out, "| {}. {} | **{}** |", c.id, md_cell(c.statement), if c.pass() { "PASS" } else { "FAIL" });
    }
    for c in claims {
        let _ = writeln!(
            out,
            "\n## Claim {}: {}\n\n{}\n\nCriterion: {}\n",
            c.id,
            if c.pass() { "PASS" } else { "FAIL" },
            c.statement,
            c.criterion
        );
        out.push_str("| check | value | required | |\n|---|---:|---|---|\n");
        for k in &c.checks {
            let _ = writeln!(
                out,
                "| {} | {} | {} {} | {} |",
                md_cell(&k.what),
                fmt_value(k.value),
                k.op,
                fmt_value(k.threshold),
                if k.pass { "pass" } else { "**fail**" }
            );
        }
    }
    out
}
