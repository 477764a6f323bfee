//! The files of an envelope directory: `envelope.csv` (written and read strictly),
//! `summary.md`, the heatmaps, and `envelope.json` (the manifest, with the SHA-256 of
//! every other file), written by one [`EnvelopeWriter`] for a whole envelope, a shard or
//! a merge.

use std::collections::BTreeMap;
use std::io::Write as _;

use serde::{Deserialize, Serialize};

use crate::batch::BatchError;
use crate::controllers::ControllerKind;
use crate::digest::{sha256_hex, Hashing};
use crate::jobs::campaign::sampling::Mode;
use crate::jobs::campaign::stats::ControllerSummary;
use crate::output::{StagedDir, StagedFile};
use crate::plot::heatmap::{heatmap_png, heatmap_svg, Cell, Heatmap};

use super::margins::{PointCheck, PointMargins, CHECK_COLUMNS, DISK_COLUMNS, MARGIN_COLUMNS, MARGIN_METRICS};
use crate::analysis::breaks::BreakPoint;

/// The `envelope.csv` header.
pub const ENVELOPE_HEADER: &str =
    "mach,altitude,controller,runs,diverged,iae_p50,iae_max,max_abs_offset_max,max_abs_u_max,trim_feasible";

/// The metrics drawn as heatmaps (`<metric>.svg`, `<metric>.png`), with what the colour
/// shows. `diverged` is drawn as the fraction of the point's runs that diverged.
pub const METRICS: [(&str, &str); 5] = [
    ("diverged", "diverged runs (fraction)"),
    ("iae_p50", "IAE p50 over the runs that did not diverge (deg s)"),
    ("iae_max", "IAE max over the runs that did not diverge (deg s)"),
    ("max_abs_offset_max", "max |steady offset| over the runs (deg)"),
    ("max_abs_u_max", "max |u| over the runs (deg)"),
];

/// The last column of every `envelope.csv`: the runs of the point that limit-cycle
/// ([`crate::metrics::limit_cycle`]; a point with any fails, [`EnvelopeRow::failing`]).
pub const LIMIT_CYCLE_COLUMN: &str = "limit_cycles";

/// The `envelope.csv` header: [`ENVELOPE_HEADER`], with `--margins` the margin columns
/// ([`MARGIN_COLUMNS`], [`CHECK_COLUMNS`], [`DISK_COLUMNS`]), then [`LIMIT_CYCLE_COLUMN`].
pub fn header(margins: bool) -> String {
    if margins {
        format!(
            "{ENVELOPE_HEADER},{},{},{},{LIMIT_CYCLE_COLUMN}",
            MARGIN_COLUMNS.join(","),
            CHECK_COLUMNS.join(","),
            DISK_COLUMNS.join(",")
        )
    } else {
        format!("{ENVELOPE_HEADER},{LIMIT_CYCLE_COLUMN}")
    }
}

/// The heatmap metrics of an envelope (with `--margins`, the margins too).
pub fn metrics(margins: bool) -> Vec<(&'static str, &'static str)> {
    let mut v = METRICS.to_vec();
    if margins {
        v.extend(MARGIN_METRICS);
    }
    v
}

/// The files with a digest in `envelope.json`, in the order they are written (then
/// `envelope.json`): [`ENVELOPE_FILES`], and with `--margins` the margins' heatmaps before
/// `summary.md`.
pub fn files_of(margins: bool) -> Vec<String> {
    let mut v = vec!["envelope.csv".to_string()];
    for (m, _) in metrics(margins) {
        v.push(format!("{m}.svg"));
        v.push(format!("{m}.png"));
    }
    v.push("summary.md".into());
    v
}

/// The files of an envelope directory (without `--margins`) with a digest in
/// `envelope.json`, in the order they are written (then `envelope.json`).
pub const ENVELOPE_FILES: [&str; 12] = [
    "envelope.csv",
    "diverged.svg",
    "diverged.png",
    "iae_p50.svg",
    "iae_p50.png",
    "iae_max.svg",
    "iae_max.png",
    "max_abs_offset_max.svg",
    "max_abs_offset_max.png",
    "max_abs_u_max.svg",
    "max_abs_u_max.png",
    "summary.md",
];

/// One row of `envelope.csv`: one controller at one grid point.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeRow {
    /// Mach number.
    pub mach: f64,
    /// Altitude (m).
    pub altitude: f64,
    /// The controller.
    pub controller: ControllerKind,
    /// Runs at this point.
    pub runs: usize,
    /// Runs that diverged.
    pub diverged: usize,
    /// IAE median over the runs that did not diverge (deg s).
    pub iae_p50: Option<f64>,
    /// IAE max over the runs that did not diverge (deg s).
    pub iae_max: Option<f64>,
    /// Largest max |steady offset| (deg).
    pub max_abs_offset_max: Option<f64>,
    /// Largest max |u| (deg).
    pub max_abs_u_max: Option<f64>,
    /// The steady fin of every command level within the servo limit.
    pub trim_feasible: bool,
    /// Runs that limit-cycle (diverged ones included).
    pub limit_cycles: usize,
    /// With `--margins`: `[gm_lower_db, gm_upper_db, pm_deg, dm_s]`.
    pub margins: Option<PointMargins>,
    /// With `--margins`: why the point fails the linear check (`None`: it passes), and
    /// where each worst margin is (`alpha:corner`).
    pub check: Option<(Option<String>, [Option<String>; 4])>,
    /// With `--margins`: the break point, the smallest disk margin `α` and its
    /// `alpha:corner` ([`DISK_COLUMNS`]).
    pub disk: Option<(BreakPoint, Option<f64>, Option<String>)>,
}

impl EnvelopeRow {
    /// The rows of one point from its campaign statistics (in `controllers` order).
    pub fn of_point(
        mach: f64,
        altitude: f64,
        trim_feasible: bool,
        controllers: &[ControllerKind],
        summaries: Vec<ControllerSummary>,
        margins: Option<(BreakPoint, &[PointCheck])>,
    ) -> Vec<Self> {
        controllers
            .iter()
            .zip(summaries)
            .enumerate()
            .map(|(j, (&controller, s))| EnvelopeRow {
                mach,
                altitude,
                controller,
                runs: s.runs,
                diverged: s.diverged,
                iae_p50: s.iae.p50,
                iae_max: s.iae.max,
                max_abs_offset_max: s.abs_offset.max,
                max_abs_u_max: s.max_abs_u.max,
                trim_feasible,
                limit_cycles: s.limit_cycles,
                margins: margins.map(|(_, m)| m[j].margins),
                check: margins.map(|(_, m)| (m[j].failure.clone(), m[j].at.clone())),
                disk: margins.map(|(b, m)| (b, m[j].disk.0, m[j].disk.1.clone())),
            })
            .collect()
    }

    /// The value of a heatmap metric ([`METRICS`]).
    pub fn metric(&self, name: &str) -> Option<f64> {
        match name {
            "diverged" => Some(if self.runs == 0 { 0.0 } else { self.diverged as f64 / self.runs as f64 }),
            "iae_p50" => self.iae_p50,
            "iae_max" => self.iae_max,
            "max_abs_offset_max" => self.max_abs_offset_max,
            "max_abs_u_max" => self.max_abs_u_max,
            "disk_alpha" => self.disk.as_ref().and_then(|d| d.1),
            m => MARGIN_COLUMNS.iter().position(|c| *c == m).and_then(|j| self.margins.and_then(|v| v[j])),
        }
    }

    /// The CSV line (no newline).
    pub fn line(&self) -> String {
        let o = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        let mut line = format!(
            "{},{},{},{},{},{},{},{},{},{}",
            self.mach,
            self.altitude,
            self.controller.name(),
            self.runs,
            self.diverged,
            o(self.iae_p50),
            o(self.iae_max),
            o(self.max_abs_offset_max),
            o(self.max_abs_u_max),
            self.trim_feasible
        );
        for v in self.margins.iter().flatten() {
            line.push(',');
            line.push_str(&o(*v));
        }
        if let Some((failure, at)) = &self.check {
            line.push_str(&format!(",{},{}", failure.is_some(), failure.as_deref().unwrap_or("")));
            for a in at {
                line.push(',');
                line.push_str(a.as_deref().unwrap_or(""));
            }
        }
        if let Some((b, alpha, at)) = &self.disk {
            line.push_str(&format!(",{},{},{}", b.name(), o(*alpha), at.as_deref().unwrap_or("")));
        }
        line.push_str(&format!(",{}", self.limit_cycles));
        line
    }

    /// The point fails the linear check (`--margins`).
    pub fn failing_linear(&self) -> bool {
        self.check.as_ref().is_some_and(|c| c.0.is_some())
    }

    /// The point fails: the linear check (`--margins`) or some of its runs limit-cycle.
    pub fn failing(&self) -> bool {
        self.failing_linear() || self.limit_cycles > 0
    }

    /// Why the point fails, each reason in words (empty: it passes).
    pub fn failure_reasons(&self) -> Vec<String> {
        let mut v: Vec<String> = self.check.iter().filter_map(|c| c.0.clone()).collect();
        if self.limit_cycles > 0 {
            v.push(format!("{} of {} runs limit-cycle", self.limit_cycles, self.runs));
        }
        v
    }

    /// Parse a line strictly: 11 fields (24 with `margins`), canonical numbers (as
    /// [`EnvelopeRow::line`] writes them), finite, `diverged <= runs`, `limit_cycles <=
    /// runs`.
    pub fn parse(line: &str, margins: bool) -> Result<Self, String> {
        let f: Vec<&str> = line.split(',').collect();
        let want = if margins { 24 } else { 11 };
        if f.len() != want {
            return Err(format!("{} fields, expected {want}", f.len()));
        }
        let cut = |s: &str| crate::text::escape_controls(&s.chars().take(40).collect::<String>()).into_owned();
        let num = |name: &str, s: &str| match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v.to_string() == s => Ok(v),
            _ => Err(format!("{name} = '{}': expected a finite number as rpfc writes it", cut(s))),
        };
        let opt = |name: &str, s: &str| if s.is_empty() { Ok(None) } else { num(name, s).map(Some) };
        let count = |name: &str, s: &str| {
            s.parse::<usize>()
                .ok()
                .filter(|v| v.to_string() == s)
                .ok_or_else(|| format!("{name} = '{}': expected a count", cut(s)))
        };
        let row = EnvelopeRow {
            mach: num("mach", f[0])?,
            altitude: num("altitude", f[1])?,
            controller: f[2].parse().map_err(|_| format!("controller = '{}': not a controller name", cut(f[2])))?,
            runs: count("runs", f[3])?,
            diverged: count("diverged", f[4])?,
            iae_p50: opt("iae_p50", f[5])?,
            iae_max: opt("iae_max", f[6])?,
            max_abs_offset_max: opt("max_abs_offset_max", f[7])?,
            max_abs_u_max: opt("max_abs_u_max", f[8])?,
            trim_feasible: match f[9] {
                "true" => true,
                "false" => false,
                s => return Err(format!("trim_feasible = '{}': expected true or false", cut(s))),
            },
            limit_cycles: count(LIMIT_CYCLE_COLUMN, f[want - 1])?,
            margins: None,
            check: None,
            disk: None,
        };
        let row = if margins {
            let mut m = [None; 4];
            for (j, v) in m.iter_mut().enumerate() {
                *v = opt(MARGIN_COLUMNS[j], f[10 + j])?;
            }
            let text = |s: &str| (!s.is_empty()).then(|| s.to_string());
            let failure = match (f[14], f[15]) {
                ("true", r) if !r.is_empty() => Some(r.to_string()),
                ("false", "") => None,
                (a, _) => {
                    return Err(format!(
                        "margins_failing = '{}': expected true with a reason, or false without",
                        cut(a)
                    ))
                }
            };
            let at = [text(f[16]), text(f[17]), text(f[18]), text(f[19])];
            let b = f[20]
                .parse::<BreakPoint>()
                .map_err(|_| format!("margins_loop = '{}': not a break point name", cut(f[20])))?;
            let disk = (b, opt("disk_alpha", f[21])?, text(f[22]));
            EnvelopeRow { margins: Some(m), check: Some((failure, at)), disk: Some(disk), ..row }
        } else {
            row
        };
        if row.diverged > row.runs {
            return Err(format!("diverged = {} > runs = {}", row.diverged, row.runs));
        }
        if row.limit_cycles > row.runs {
            return Err(format!("limit_cycles = {} > runs = {}", row.limit_cycles, row.runs));
        }
        // the statistics are magnitudes (never -0), and a median is not above its maximum
        for (name, v) in [
            ("iae_p50", row.iae_p50),
            ("iae_max", row.iae_max),
            ("max_abs_offset_max", row.max_abs_offset_max),
            ("max_abs_u_max", row.max_abs_u_max),
        ] {
            if v.is_some_and(|v| v.is_sign_negative()) {
                return Err(format!("{name} = {}: expected a magnitude >= 0", v.unwrap_or_default()));
            }
        }
        if let (Some(p50), Some(max)) = (row.iae_p50, row.iae_max)
            && p50 > max
        {
            return Err(format!("iae_p50 = {p50} > iae_max = {max}"));
        }
        Ok(row)
    }
}

/// `envelope.json`: every setting that changes a result, the point range, the digests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeManifest {
    /// Scenario name (plain).
    pub scenario: String,
    /// The scenario as TOML (every field).
    pub scenario_toml: String,
    /// Seed.
    pub seed: u64,
    /// The runs of each point.
    pub mode: Mode,
    /// The controllers, in order.
    pub controllers: Vec<String>,
    /// The bounds `[Δf1, Δb1, Δf2, Δb2, Δτ, Δd1, Δd2, Δd3]` (absolute values).
    pub bounds: [f64; 8],
    /// The Mach values.
    pub mach: Vec<f64>,
    /// The altitudes (m).
    pub altitude: Vec<f64>,
    /// `[first, end)` grid points in this directory.
    pub points: [usize; 2],
    /// `[K, N]` for a shard, `null` for a whole envelope.
    pub shard: Option<[usize; 2]>,
    /// IOL + ESO got the same noise as the others.
    pub equal_noise: bool,
    /// The margins were computed (`--margins`).
    pub margins: bool,
    /// Where the loop of the margins is broken (`--loop`: `plant-input`, `alpha-sensor`,
    /// `q-sensor`, `delta-sensor`, `sensors`); `plant-input` when absent.
    #[serde(default = "plant_input")]
    pub margins_loop: String,
    /// The rpfc version that ran it.
    pub rpfc_version: String,
    /// SHA-256 (lowercase hex) of each file of [`files_of`].
    pub digests: BTreeMap<String, String>,
}

fn plant_input() -> String {
    BreakPoint::PlantInput.name().to_string()
}

impl EnvelopeManifest {
    /// `envelope.json` text.
    pub fn json(&self) -> String {
        crate::de::json_text(self, "{}")
    }

    /// Parse strictly.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| format!("not an envelope manifest: {e}"))
    }

    /// The settings (without point range, shard and digests): shards merge when equal.
    pub fn settings(&self) -> Self {
        Self { points: [0, 0], shard: None, digests: BTreeMap::new(), ..self.clone() }
    }

    /// Check a manifest against itself: the envelope it describes is valid and gives
    /// exactly this manifest (scenario TOML as rpfc writes it, bounds, point range of the
    /// shard, this rpfc version), and there is a well-formed digest for each file.
    pub fn check(&self) -> Result<super::Envelope, String> {
        let e = super::Envelope::from_manifest(self)?;
        e.validate().map_err(|e| e.to_string())?;
        let again = e.manifest();
        if again != (Self { digests: BTreeMap::new(), ..self.clone() }) {
            let what = if again.scenario_toml != self.scenario_toml || again.scenario != self.scenario {
                "scenario_toml"
            } else if again.bounds != self.bounds {
                "bounds"
            } else if again.points != self.points {
                "points"
            } else {
                "rpfc_version"
            };
            return Err(format!("{what} is not what its settings give (edited, or written by another rpfc)"));
        }
        let mut wanted = files_of(self.margins);
        wanted.sort_unstable();
        if self.digests.keys().ne(wanted.iter())
            || self
                .digests
                .values()
                .any(|d| d.len() != 64 || !d.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')))
        {
            return Err(format!("digests: expected 64 lowercase hex digits for exactly the files {wanted:?}"));
        }
        Ok(e)
    }
}

fn io(file: &str) -> impl FnOnce(std::io::Error) -> BatchError + '_ {
    move |source| BatchError::Io { file: file.to_string(), source }
}

/// Writes one envelope directory: `envelope.csv` row by row, then the rest.
pub struct EnvelopeWriter<'a> {
    staged: &'a StagedDir,
    manifest: EnvelopeManifest,
    controllers: Vec<ControllerKind>,
    csv: Hashing<StagedFile<'a>>,
    rows: Vec<EnvelopeRow>,
}

impl<'a> EnvelopeWriter<'a> {
    /// Start writing the directory of `manifest`.
    pub fn new(
        staged: &'a StagedDir,
        manifest: EnvelopeManifest,
        controllers: &[ControllerKind],
    ) -> Result<Self, BatchError> {
        let mut csv = Hashing::new(staged.create("envelope.csv")?);
        writeln!(csv, "{}", header(manifest.margins)).map_err(io("envelope.csv"))?;
        Ok(Self { staged, manifest, controllers: controllers.to_vec(), csv, rows: Vec::new() })
    }

    /// Append one row (points in order, each point's controllers in the manifest's order).
    pub fn push(&mut self, r: &EnvelopeRow) -> Result<(), BatchError> {
        writeln!(self.csv, "{}", r.line()).map_err(io("envelope.csv"))?;
        self.rows.push(r.clone());
        Ok(())
    }

    /// Write the heatmaps, `summary.md` and `envelope.json`; returns the rows.
    pub fn finish(self) -> Result<Vec<EnvelopeRow>, BatchError> {
        let Self { staged, mut manifest, controllers, csv, rows } = self;
        let (file, digest) = csv.finish();
        file.finish().map_err(io("envelope.csv"))?;
        manifest.digests.clear();
        manifest.digests.insert("envelope.csv".into(), digest);
        let mut files: Vec<(String, Vec<u8>)> = Vec::new();
        for (metric, label) in metrics(manifest.margins) {
            let h = heatmap(&manifest, &controllers, &rows, metric, label);
            let plot = |e: crate::plot::PlotError| BatchError::Plot(e.to_string());
            files.push((format!("{metric}.svg"), heatmap_svg(&h).map_err(plot)?.into_bytes()));
            files.push((format!("{metric}.png"), heatmap_png(&h).map_err(plot)?));
        }
        files
            .push(("summary.md".into(), super::summary::summary_markdown(&manifest, &controllers, &rows).into_bytes()));
        for (name, bytes) in files {
            manifest.digests.insert(name.clone(), sha256_hex(&bytes));
            staged.write(&name, bytes)?;
        }
        staged.write("envelope.json", manifest.json())?;
        Ok(rows)
    }
}

pub(super) fn mode_text(m: &EnvelopeManifest) -> String {
    match m.mode {
        Mode::Corners => "256 corners + centre per point".into(),
        Mode::MonteCarlo { samples, distribution } => {
            format!("{samples} Monte Carlo samples per point ({distribution:?}), seed {}", m.seed)
        }
    }
}

/// The index of a row's point in the grid.
fn grid_index(m: &EnvelopeManifest, r: &EnvelopeRow) -> Option<usize> {
    let im = m.mach.iter().position(|v| v.to_bits() == r.mach.to_bits())?;
    let ia = m.altitude.iter().position(|v| v.to_bits() == r.altitude.to_bits())?;
    Some(im * m.altitude.len() + ia)
}

fn heatmap<'m>(
    m: &'m EnvelopeManifest,
    controllers: &[ControllerKind],
    rows: &[EnvelopeRow],
    metric: &str,
    label: &str,
) -> Heatmap<'m> {
    let n = m.mach.len() * m.altitude.len();
    let panels = controllers
        .iter()
        .map(|&k| {
            let mut cells = vec![None; n];
            for r in rows.iter().filter(|r| r.controller == k) {
                if let Some(g) = grid_index(m, r) {
                    cells[g] = Some(Cell {
                        value: r.metric(metric),
                        diverged: r.diverged > 0,
                        no_trim: !r.trim_feasible,
                        failing: r.failing(),
                    });
                }
            }
            (k, cells)
        })
        .collect();
    let shard = m.shard.map(|[k, n]| format!(" (shard {k}/{n})")).unwrap_or_default();
    let (mut title, label, scale, higher_is_better) = shown_as(metric, label);
    if MARGIN_METRICS.iter().any(|(n, _)| *n == metric) {
        let at = m.margins_loop.parse::<BreakPoint>().map_or("the plant input", |b| b.describe());
        title.push_str(&format!(" (loop broken at {at})"));
    }
    Heatmap {
        title: format!("{} envelope: {title}; {}{shard}", m.scenario, mode_text(m)),
        label,
        mach: &m.mach,
        altitude: &m.altitude,
        panels,
        failing_key: m.margins || rows.iter().any(|r| r.limit_cycles > 0),
        higher_is_better,
        scale,
    }
}

/// How a heatmap shows `metric`: its title in words, the colour bar's text (with the
/// unit shown), the factor from the stored value to the shown one (the delay margin,
/// stored in s, is shown in ms as everywhere else) and whether larger is better (the
/// margins; the lower gain margin is negative: more negative is better).
fn shown_as(metric: &str, label: &str) -> (String, String, f64, bool) {
    let (title, scale, higher) = match metric {
        "diverged" => ("diverged runs", 1.0, false),
        "iae_p50" => ("IAE, median run", 1.0, false),
        "iae_max" => ("IAE, worst run", 1.0, false),
        "max_abs_offset_max" => ("steady tracking offset, worst run", 1.0, false),
        "max_abs_u_max" => ("largest control command |u|", 1.0, false),
        "gm_lower_db" => ("lower gain margin, worst command level", 1.0, false),
        "gm_upper_db" => ("upper gain margin, worst command level", 1.0, true),
        "pm_deg" => ("phase margin, worst command level", 1.0, true),
        "dm_s" => ("delay margin, worst command level", 1e3, true),
        "disk_alpha" => ("disk margin alpha, worst command level", 1.0, true),
        other => (other, 1.0, false),
    };
    let label = if metric == "dm_s" { label.replace("(s)", "(ms)") } else { label.to_string() };
    (title.to_string(), label, scale, higher)
}
