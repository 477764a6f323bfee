//! `index.html` of `rpfc reproduce`: one self-contained page a reviewer can cite: a table
//! of contents, the run's provenance, the claims with their checks, the findings beyond
//! the paper, the margins against the 6 dB / 45 deg / one-period rule (failures marked),
//! the robustness tables (one per metric), what the metrics mean, per preset the metrics
//! and the figure (inline SVG that scales to the page but never below 930 px, so that
//! figure text stays at least 11 px: a narrower screen scrolls the figure sideways), and
//! a link to every file of the report.
//!
//! Provenance: the rpfc version, the git commit it was built from (when built from a
//! checkout), the seed, the command line and the date (UTC; `SOURCE_DATE_EPOCH` when set,
//! for reproducible reports). `index.html` and `provenance.json` are therefore the only
//! files of a report that differ between two runs of the same command.

use std::fmt::Write as _;

use serde::Serialize;

use crate::compare;
use crate::jobs::reproduce::claims::Claim;
use crate::jobs::reproduce::findings::Finding;
use crate::jobs::reproduce::PresetResult;
use crate::metrics::Metrics;
use crate::text::escape_controls;

/// Where a report came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// rpfc version.
    pub rpfc_version: String,
    /// The git commit rpfc was built from (`""` when not built from a checkout).
    pub git_commit: String,
    /// The noise seed given (`null`: each preset's own).
    pub seed: Option<u64>,
    /// The command line.
    pub command: String,
    /// When (UTC, ISO 8601).
    pub date: String,
}

impl Provenance {
    /// The provenance of this process's run with `seed`.
    pub fn capture(seed: Option<u64>) -> Self {
        let secs =
            std::env::var("SOURCE_DATE_EPOCH").ok().and_then(|s| s.trim().parse::<i64>().ok()).unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_secs() as i64)
                    .unwrap_or(0)
            });
        Self {
            rpfc_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: env!("RPFC_GIT_COMMIT").to_string(),
            seed,
            command: escape_controls(&std::env::args().collect::<Vec<_>>().join(" ")).into_owned(),
            date: iso8601(secs),
        }
    }

    /// `provenance.json` text.
    pub fn json(&self) -> String {
        crate::de::json_text(self, "{}")
    }
}

/// Seconds since the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian, UTC).
pub fn iso8601(secs: i64) -> String {
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    // civil from days (H. Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// HTML-escaped text.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn html_table(rows: &[Metrics]) -> String {
    let cells =
        |tag: &str, row: &[String]| row.iter().map(|c| format!("<{tag}>{}</{tag}>", esc(c))).collect::<String>();
    let header: Vec<String> = compare::TABLE_HEADER.iter().map(|h| h.to_string()).collect();
    let mut out = format!("<div class=\"wide\"><table><tr>{}</tr>\n", cells("th", &header));
    for m in rows {
        let _ = writeln!(out, "<tr>{}</tr>", cells("td", &compare::table_row(m)));
    }
    out.push_str("</table></div>\n");
    out
}

const STYLE: &str = "body{font-family:DejaVu Sans,Helvetica,Arial,sans-serif;max-width:1700px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}\n\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}td:first-child,th:first-child{text-align:left}\n\
.wide{overflow-x:auto}.pass{color:#1a7f37;font-weight:bold}.fail{color:#cf222e;font-weight:bold}\n\
td.failcell{background:#ffe3e3;color:#a40e26;font-weight:bold}td.worst{background:#fff3cd}td.best{background:#e6f4ea}\n\
.fig{overflow-x:auto}.fig svg,.fig img{display:block;width:100%;min-width:930px;max-width:1600px;height:auto;border:1px solid #ddd}\n\
nav ol{columns:2}code{background:#f4f4f4;padding:0 3px}dl.defs dt{font-weight:bold;float:left;clear:left;width:9em}dl.defs dd{margin-left:9.5em}\n\
@media (max-width:900px){body{margin:0.5em auto;padding:0 0.4em}td,th{padding:2px 4px;font-size:13px}nav ol{columns:1}}\n";

/// What the metrics tables' columns mean (their units are in the headers).
const METRIC_DEFINITIONS: &str = "<dl class=\"defs\">\n\
<dt>IAE</dt><dd>integrated absolute error: the sum of |e| Ts over the run, e = true alpha - command alpha at the control instants (deg s)</dd>\n\
<dt>RMS e</dt><dd>RMS of e (deg)</dd>\n\
<dt>max abs offset</dt><dd>the largest |mean e| over the steady-offset windows, just before each command step and at the end (deg)</dd>\n\
<dt>max abs u</dt><dd>the largest |u|, u the fin command the controller sends to the servo (deg)</dd>\n\
<dt>TV u</dt><dd>total variation of the command, the sum of |u(k) - u(k-1)| over the run (deg): how far the fin command travels; noise or chatter makes it large</dd>\n\
<dt>u at limit</dt><dd>share of the control instants with u at its limit</dd>\n\
<dt>recovery</dt><dd>after saturation, the time after the command comes back within reach until |e| stays within the band (s; - when never)</dd>\n\
<dt>NDO RMS</dt><dd>RMS of the NDO's estimation error of d1, d2, d3 (deg/s, deg/s², deg/s)</dd>\n\
<dt>first step</dt><dd>the first command step: rise time (10-90 %), overshoot, settling time (into the 5 % band for good)</dd>\n\
</dl>\n";

/// A section of `index.html` between the findings and the presets: its anchor, its entry
/// in the contents, and its HTML (with its own `<h2 id=...>`).
pub struct Section {
    /// The anchor.
    pub id: &'static str,
    /// The contents entry.
    pub title: &'static str,
    /// The HTML.
    pub html: String,
}

/// `index.html`. `files`: every file of the report (relative paths), for the links.
pub fn index_html(
    results: &[PresetResult],
    svgs: &[String],
    claims: &[Claim],
    findings: &[Finding],
    sections: &[Section],
    provenance: &Provenance,
    files: &[String],
) -> String {
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>rpfc reproduce</title>\n<style>\n{STYLE}</style></head><body>\n<h1>rpfc reproduce: robust PFC + NDO, the paper's Section 4</h1>\n"
    );
    // contents
    out.push_str("<nav><h2>Contents</h2><ol>\n<li><a href=\"#provenance\">Provenance</a></li>\n<li><a href=\"#claims\">The paper's claims</a></li>\n<li><a href=\"#findings\">Findings beyond the paper</a></li>\n");
    for sec in sections {
        let _ = writeln!(out, "<li><a href=\"#{}\">{}</a></li>", esc(sec.id), esc(sec.title));
    }
    out.push_str("<li><a href=\"#metrics\">The metrics of the tables</a></li>\n");
    for r in results {
        let _ = writeln!(
            out,
            "<li><a href=\"#{0}\">{0}: {1}</a></li>",
            esc(&r.scenario.name),
            esc(&r.scenario.description)
        );
    }
    out.push_str("<li><a href=\"#files\">Files</a></li>\n</ol></nav>\n");
    // provenance
    let p = provenance;
    let _ = writeln!(
        out,
        "<h2 id=\"provenance\">Provenance</h2>\n<table><tr><td>rpfc</td><td>{}</td></tr><tr><td>git commit</td><td>{}</td></tr><tr><td>seed</td><td>{}</td></tr><tr><td>command</td><td><code>{}</code></td></tr><tr><td>date (UTC)</td><td>{}</td></tr></table>",
        esc(&p.rpfc_version),
        if p.git_commit.is_empty() { "(not built from a git checkout)".to_string() } else { esc(&p.git_commit) },
        p.seed.map(|s| s.to_string()).unwrap_or_else(|| "each preset's own".into()),
        esc(&p.command),
        esc(&p.date)
    );
    // claims
    out.push_str("<h2 id=\"claims\">The paper's claims</h2>\n<div class=\"wide\"><table><tr><th>claim</th><th>verdict</th></tr>\n");
    for c in claims {
        let (cls, word) = if c.pass() { ("pass", "PASS") } else { ("fail", "FAIL") };
        let _ = writeln!(out, "<tr><td>{}. {}</td><td class=\"{cls}\">{word}</td></tr>", c.id, esc(c.statement));
    }
    out.push_str("</table></div>\n");
    for c in claims {
        let _ = writeln!(out, "<details><summary>Claim {}: checks</summary><p>{}</p><div class=\"wide\"><table><tr><th>check</th><th>value</th><th>required</th><th></th></tr>", c.id, esc(c.criterion));
        for k in &c.checks {
            let v = if k.value.is_nan() { "none".to_string() } else { format!("{:.4}", k.value) };
            let (cls, word) = if k.pass { ("pass", "pass") } else { ("fail", "fail") };
            let _ = writeln!(
                out,
                "<tr><td>{}</td><td>{v}</td><td>{} {:.4}</td><td class=\"{cls}\">{word}</td></tr>",
                esc(&k.what),
                k.op,
                k.threshold
            );
        }
        out.push_str("</table></div></details>\n");
    }
    // findings
    out.push_str("<h2 id=\"findings\">Findings beyond the paper</h2>\n<p>What the reproduction shows that the paper does not say, with numbers from this run.</p>\n<ol>\n");
    for f in findings {
        let _ = writeln!(out, "<li><strong>{}.</strong> {}</li>", esc(f.title), esc(&f.text));
    }
    out.push_str("</ol>\n");
    // analysis sections (margins, robustness)
    for sec in sections {
        out.push_str(&sec.html);
    }
    // presets, after what their tables' columns mean
    out.push_str("<h2 id=\"metrics\">The metrics of the tables</h2>\n");
    out.push_str(METRIC_DEFINITIONS);
    for (r, svg) in results.iter().zip(svgs) {
        let rows: Vec<Metrics> = r.entries.iter().map(|e| e.metrics.clone()).collect();
        let name = esc(&r.scenario.name);
        let _ = writeln!(out, "<h2 id=\"{name}\">{name}: {}</h2>", esc(&r.scenario.description));
        out.push_str(&html_table(&rows));
        let _ = writeln!(
            out,
            "<p>Figure: <a href=\"{name}/figure.svg\">SVG</a>, <a href=\"{name}/figure.png\">PNG</a>; data: <a href=\"{name}/summary.csv\">summary.csv</a>, <a href=\"{name}/summary.json\">summary.json</a>, traces {}.</p>",
            r.entries
                .iter()
                .map(|e| format!("<a href=\"{name}/{0}/trace.csv\">{0}</a>", e.kind.name()))
                .collect::<Vec<_>>()
                .join(", ")
        );
        // the SVG document without its XML prolog, inline
        // (never narrower than 930 px: the figures' 19 px text stays at least 11 px)
        let body = svg.find("<svg").map(|i| &svg[i..]).unwrap_or(svg);
        out.push_str("<div class=\"fig\">");
        out.push_str(body);
        out.push_str("</div>\n");
    }
    // files
    out.push_str("<h2 id=\"files\">Files</h2>\n<ul>\n");
    for f in files {
        let _ = writeln!(out, "<li><a href=\"{0}\">{0}</a></li>", esc(f));
    }
    out.push_str("<li><a href=\"provenance.json\">provenance.json</a></li>\n</ul>\n</body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso8601_known_dates() {
        assert_eq!(iso8601(0), "1970-01-01T00:00:00Z");
        assert_eq!(iso8601(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(iso8601(1_797_222_896), "2026-12-14T04:34:56Z");
        assert_eq!(iso8601(-1), "1969-12-31T23:59:59Z");
    }
}
