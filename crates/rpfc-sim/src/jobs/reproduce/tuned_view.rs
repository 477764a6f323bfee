//! The tuned-design section's presentation ([`super::tuned`] computes it): the section
//! of `summary.md` and of `index.html`, the figure, and the files under `tuned/`:
//!
//! ```text
//! tuned/design.toml                      the design file flown (its [pfc] and [ndo])
//! tuned/<preset>.toml                    each preset with the design's [pfc] and [ndo]
//!                                        (`rpfc run -s tuned/fig4.toml -c pfc-ndo` flies it)
//! tuned/summary.csv                      per preset the paper's PFC + NDO row, then the tuned
//! tuned/figure.svg, figure.png           alpha and u of both designs on every preset
//! tuned/verification/requirements.toml   the requirements both designs are verified against
//! tuned/verification/paper/, tuned/      `rpfc verify`'s files of each design on fig2
//! ```

use std::fmt::Write as _;

use crate::jobs::reproduce::html::esc;
use crate::jobs::reproduce::tuned::{Compared, TunedSection, KIND, SCENARIO};
use crate::jobs::reproduce::verification::shown;
use crate::jobs::reproduce::{PresetResult, ReportError};
use crate::metrics::Metrics;
use crate::output::StagedDir;
use crate::plot::designs::{self, DesignRow, DesignsFigure};
use crate::text::md_cell;

/// The two designs' directories under `tuned/verification/`, paper's first.
pub const DESIGNS: [&str; 2] = ["paper", "tuned"];

/// The tuned design's colour in the figure (the paper's is PFC + NDO's red).
const TUNED_COLOR: plotters::style::RGBColor = plotters::style::RGBColor(0, 128, 128);

fn pair(a: f64, b: f64, digits: usize) -> String {
    format!("{a:.digits$} / {b:.digits$}")
}

fn offset(m: &Metrics) -> String {
    m.max_abs_offset.map_or("-".into(), |v| format!("{v:.3}"))
}

/// The runs table's header.
const RUNS_HEADER: [&str; 6] = [
    "preset",
    "IAE paper / tuned (deg s)",
    "largest |offset| paper / tuned (deg)",
    "TV(u) paper / tuned (deg)",
    "max |u| paper / tuned (deg)",
    "limit cycle paper / tuned",
];

/// One row per preset: the cells of [`RUNS_HEADER`].
fn run_rows(s: &TunedSection) -> Vec<[String; 6]> {
    s.presets
        .iter()
        .map(|p| {
            let (a, b) = (&p.paper, &p.tuned.metrics);
            [
                p.preset.clone(),
                pair(a.iae, b.iae, 2),
                format!("{} / {}", offset(a), offset(b)),
                pair(a.u_total_variation, b.u_total_variation, 0),
                pair(a.max_abs_u, b.max_abs_u, 1),
                format!("{} / {}", crate::compare::limit_cycle_cell(a), crate::compare::limit_cycle_cell(b)),
            ]
        })
        .collect()
}

/// One design's failing cells and worst value of a requirement, and whether it fails.
fn design_cells(s: &TunedSection, c: &Compared, i: usize) -> (String, String, bool) {
    let r = &s.requirements.parsed[c.requirement];
    let value = c.worst[i].map(|w| shown(r, w)).unwrap_or_default();
    (format!("{} of {}", c.failing[i], c.cells), value, c.failing[i] > 0)
}

fn intro(s: &TunedSection) -> String {
    format!(
        "The PFC + NDO design that `rpfc tune` found against `{}` (docs/tuning.md, \"Measured: the headline\"), \
         shipped as `{}`: {}. Each preset is flown with its `[pfc]` and `[ndo]` tables replaced by the design's \
         (everything else, the noise seed included, the preset's) beside the paper's PFC + NDO run of the same preset.",
        s.requirements.source,
        s.design.source,
        s.design.keys()
    )
}

fn verification_intro(s: &TunedSection) -> String {
    format!(
        "Both designs verified on {SCENARIO} against `{}` ({} requirements over {} conditions each, every condition \
         of the file) by `rpfc verify`'s job: per requirement, the failing cells and the worst value (the failing \
         cell furthest from the bound, else the one nearest to it).",
        s.requirements.source,
        s.requirements.parsed.len(),
        s.tuned.cases.len()
    )
}

/// The section of `summary.md`.
pub fn markdown(s: &TunedSection) -> String {
    let header: Vec<String> = RUNS_HEADER.iter().map(|h| md_cell(h)).collect();
    let mut out = format!("\n## Tuned design\n\n{}\n\n| {} |\n|---|", intro(s), header.join(" | "));
    out.push_str(&"---:|".repeat(4));
    out.push_str("---|\n");
    for row in run_rows(s) {
        let cells: Vec<String> = row.iter().map(|c| md_cell(c)).collect();
        let _ = writeln!(out, "| {} |", cells.join(" | "));
    }
    let _ = write!(
        out,
        "\n`tuned/figure.png`: alpha and u of both designs on every preset.\n\n### Tuned design: verification\n\n{} ✗ \
         marks a failing requirement (`tuned/verification/{{paper,tuned}}/matrix.csv`).\n\n| requirement | bound | \
         paper: failing cells | paper: worst value | tuned: failing cells | tuned: worst value |\n\
         |---|---|---:|---:|---:|---:|\n",
        verification_intro(s).replace("`rpfc verify`", "rpfc verify")
    );
    for c in s.compared() {
        let r = &s.requirements.parsed[c.requirement];
        let _ = write!(out, "| {} | {} |", md_cell(&r.name), r.bound.text());
        for i in 0..2 {
            let (cells, value, fails) = design_cells(s, &c, i);
            let mark = if fails { "✗ " } else { "" };
            let _ = write!(out, " {mark}{cells} | {mark}{} |", md_cell(&value));
        }
        out.push('\n');
    }
    out
}

/// The section of `index.html` (its own `<h2 id="tuned">`), with the figure's SVG inline.
pub fn html(s: &TunedSection, svg: &str) -> String {
    let mut out = format!(
        "<h2 id=\"tuned\">Tuned design</h2>\n<p>{} The design file as flown: <a href=\"tuned/design.toml\">\
         tuned/design.toml</a>; each preset's scenario: <code>tuned/&lt;preset&gt;.toml</code> (<code>rpfc run -s \
         tuned/fig4.toml -c {}</code> flies it); the metrics: <a href=\"tuned/summary.csv\">tuned/summary.csv</a>.</p>\n\
         <div class=\"wide\"><table><tr>",
        esc(&intro(s)).replace('`', ""),
        KIND.name()
    );
    for h in RUNS_HEADER {
        let _ = write!(out, "<th>{}</th>", esc(h));
    }
    out.push_str("</tr>\n");
    for row in run_rows(s) {
        out.push_str("<tr>");
        for c in row {
            let _ = write!(out, "<td>{}</td>", esc(&c));
        }
        out.push_str("</tr>\n");
    }
    out.push_str(
        "</table></div>\n<p>Figure: <a href=\"tuned/figure.svg\">SVG</a>, <a href=\"tuned/figure.png\">PNG</a>.</p>\n\
         <div class=\"fig\">",
    );
    out.push_str(svg.find("<svg").map(|i| &svg[i..]).unwrap_or(svg));
    let _ = write!(
        out,
        "</div>\n<h3>Tuned design: verification</h3>\n<p>{} <span class=\"fail\">&#x2717;</span> marks a failing \
         requirement. The matrices, failing cells first, each with the scenario that reproduces it: \
         <a href=\"tuned/verification/paper/index.html\">the paper's tuning</a>, \
         <a href=\"tuned/verification/tuned/index.html\">the tuned design</a>; the file as verified: \
         <a href=\"tuned/verification/requirements.toml\">tuned/verification/requirements.toml</a>.</p>\n\
         <div class=\"wide\"><table><tr><th>requirement</th><th>bound</th><th>paper: failing cells</th>\
         <th>paper: worst value</th><th>tuned: failing cells</th><th>tuned: worst value</th></tr>\n",
        esc(&verification_intro(s)).replace('`', "")
    );
    for c in s.compared() {
        let r = &s.requirements.parsed[c.requirement];
        let _ = write!(out, "<tr><td>{}</td><td>{}</td>", esc(&r.name), esc(&r.bound.text()));
        for i in 0..2 {
            let (cells, value, fails) = design_cells(s, &c, i);
            if fails {
                let _ = write!(
                    out,
                    "<td class=\"failcell\">&#x2717; {}</td><td class=\"failcell\">&#x2717; {}</td>",
                    esc(&cells),
                    esc(&value)
                );
            } else {
                let _ = write!(out, "<td>{}</td><td>{}</td>", esc(&cells), esc(&value));
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table></div>\n");
    out
}

/// The figure: per preset, the paper's PFC + NDO run (of `results`) and the tuned one.
fn figure<'a>(s: &'a TunedSection, results: &'a [PresetResult]) -> DesignsFigure<'a> {
    let rows = s
        .presets
        .iter()
        .filter_map(|p| {
            let r = results.iter().find(|r| r.scenario.name == p.preset)?;
            let paper = r.entries.iter().find(|e| e.kind == KIND)?;
            Some(DesignRow { name: &p.preset, first: &paper.run, second: &p.tuned.run })
        })
        .collect();
    DesignsFigure {
        title: format!("PFC + NDO: the paper's tuning and the tuned design ({})", s.design.source),
        subtitle: "each preset flown by both designs: the tuned one is the preset with the design's [pfc] and [ndo]"
            .into(),
        labels: ["paper's tuning".into(), "tuned".into()],
        colors: [crate::plot::color(KIND), TUNED_COLOR],
        rows,
    }
}

/// Write the files under `tuned/` (the figure too); returns the figure's SVG.
pub fn write(s: &TunedSection, results: &[PresetResult], dir: &StagedDir) -> Result<String, ReportError> {
    dir.write("tuned/design.toml", &s.design.text)?;
    let mut rows = Vec::with_capacity(2 * s.presets.len());
    for p in &s.presets {
        let header =
            format!("# {} with the [pfc] and [ndo] of {} (rpfc reproduce's tuned design)\n", p.preset, s.design.source);
        dir.write(format!("tuned/{}.toml", p.preset), header + &p.scenario.to_toml())?;
        rows.push(p.paper.clone());
        rows.push(p.tuned.metrics.clone());
    }
    dir.write("tuned/summary.csv", crate::compare::summary_csv(&rows))?;
    let f = figure(s, results);
    let svg = designs::svg(&f)?;
    dir.write("tuned/figure.svg", &svg)?;
    dir.write("tuned/figure.png", designs::png(&f)?)?;
    dir.write("tuned/verification/requirements.toml", &s.requirements.text)?;
    for (name, v) in DESIGNS.iter().zip([&s.paper, &s.tuned]) {
        crate::jobs::verify::write_under(v, &s.requirements.text, dir, &format!("tuned/verification/{name}"))
            .map_err(ReportError::Verification)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::AtomicUsize;

    use super::*;
    use crate::batch::Exec;
    use crate::compare;
    use crate::jobs::reproduce::tuned::tests::edited;
    use crate::jobs::reproduce::tuned::{plan_size, run, Design, DESIGN, DESIGN_SOURCE};
    use crate::jobs::reproduce::verification::Requirements;
    use crate::jobs::verify::{self, Verification};
    use crate::scenario::Scenario;

    /// `rpfc verify`'s `matrix.csv` of `v`.
    fn matrix_csv(v: &Verification) -> Vec<u8> {
        verify::files(v, "").unwrap().into_iter().find(|f| f.0 == "matrix.csv").unwrap().1
    }

    /// The section's numbers are those of flying the hand-edited presets and of `rpfc
    /// verify` run directly, on a small requirements file (the headline file's plan is
    /// checked here; the full section is the slow tier's `rpfc reproduce`).
    #[test]
    fn the_section_is_the_runs_and_the_verifications() {
        let headline = Requirements::headline().unwrap();
        let design = Design::shipped().unwrap();
        // 11 requirements over 771 conditions: 771 x (4 break points + 3 variants with one
        // measurement a period late) + 771 runs per design
        assert_eq!(headline.parsed.len(), 11);
        assert_eq!(plan_size(&design, &headline).unwrap(), 6 + 2 * 8 * 771);
        let results: Vec<PresetResult> = ["fig2", "fig4"]
            .iter()
            .map(|p| {
                let scenario = Scenario::load(p).unwrap();
                let entries = compare::compare(&scenario, &[KIND], scenario.seed).unwrap();
                PresetResult { scenario, entries }
            })
            .collect();
        let text = "[conditions]\nplants = [\"scenario\"]\nalpha = [0.0]\n\n[[requirement]]\nname = \"dm\"\nmetric = \"dm\"\nat = \"plant-input\"\nbound = \">= 20 ms\"\n\n[[requirement]]\nname = \"gm\"\nmetric = \"gm\"\nat = \"plant-input\"\nbound = \">= 6 dB\"\n\n[[requirement]]\nname = \"offset\"\nmetric = \"offset\"\nbound = \"<= 0.1 deg\"\n";
        let reqs = Requirements::parse(text, "small.toml").unwrap();
        let progress = AtomicUsize::new(0);
        let s = run(&results, design.clone(), reqs.clone(), &Exec::threads(Some(2)), &progress).unwrap();
        assert_eq!(progress.into_inner(), 2 + 2 * 2, "2 runs, 2 x (one analysis at the plant input + 1 run)");
        // the runs: the hand-edited presets flown on their seeds
        for (p, r) in s.presets.iter().zip(&results) {
            let (_, m) = crate::run::traced(&edited(&p.preset), KIND, r.scenario.seed).unwrap();
            assert_eq!(p.tuned.metrics, m, "{}", p.preset);
            assert_eq!(p.paper, r.entries[0].metrics);
        }
        // the verifications: `rpfc verify` on fig2 and on the shipped file itself
        let direct = |sc: &Scenario| {
            verify::verify(&reqs.parsed, sc, KIND, &Exec::threads(Some(1)), &AtomicUsize::new(0)).unwrap()
        };
        let file = Scenario::from_toml(DESIGN, DESIGN_SOURCE, "x").unwrap();
        assert_eq!(matrix_csv(&s.paper), matrix_csv(&direct(&Scenario::load("fig2").unwrap())));
        assert_eq!(matrix_csv(&s.tuned), matrix_csv(&direct(&file)));
        // the paper's tuning fails its 20 ms delay margin, the tuned design passes it
        let c = s.compared();
        assert_eq!((c[0].cells, c[0].failing), (1, [1, 0]));
        // the findings: their numbers are the runs'
        let f = s.findings();
        assert_eq!(f.len(), 2);
        let fig2 = &s.presets[0];
        let ratio = fig2.tuned.metrics.iae / fig2.paper.iae;
        assert!(f[1].text.contains(&format!("IAE is {ratio:.2} times the paper's")), "{}", f[1].text);
        let tv = format!(
            "fig4 {:.0} -> {:.0}",
            s.presets[1].paper.u_total_variation, s.presets[1].tuned.metrics.u_total_variation
        );
        assert!(f[0].text.contains(&tv), "{}", f[0].text);
        assert!(f[0].text.contains("dm (>= 20 ms) "), "the delay margin bought: {}", f[0].text);
        // the presentation: both tables, the paper's failing cell marked
        let md = markdown(&s);
        assert!(
            md.contains("\n## Tuned design\n")
                && md.contains(&format!("| fig2 | {:.2} / {:.2} |", fig2.paper.iae, fig2.tuned.metrics.iae)),
            "{md}"
        );
        assert!(md.contains("| dm | >= 20 ms | ✗ 1 of 1 | ✗ "), "{md}");
        let html = html(&s, "<svg></svg>");
        assert!(
            html.starts_with("<h2 id=\"tuned\">") && html.contains("<td class=\"failcell\">&#x2717; 1 of 1</td>"),
            "{html}"
        );
    }
}
