//! Verified merge of envelope shards, with the engine's checks ([`crate::jobs::campaign::merge`]:
//! bounded reads, digests, tiling): each shard's `envelope.json` strictly
//! ([`EnvelopeManifest::check`]), the SHA-256 of each of its files, the settings equal
//! across shards, the point ranges tiling the grid, every row of its `envelope.csv`
//! (strict numbers; the points exactly the shard's, in order, with the grid's Mach and
//! altitude bit for bit; the controllers in order; `trim_feasible` as recomputed), its
//! `summary.md` against its rows, and its first point flown again (the rows bit for bit).

use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};

use super::files::{files_of, header, EnvelopeManifest, EnvelopeRow, EnvelopeWriter};
use super::summary::summary_markdown;
use super::{trim_feasible, Envelope};
use crate::batch::shards::{open_checked, read_limited, tile, verify_digests, Part};
use crate::batch::BatchError;
use crate::controllers::ControllerKind;
use crate::output::{shown, StagedDir};

/// The largest `envelope.json` read.
const MAX_MANIFEST: u64 = 64 << 20;
/// The largest figure or summary read.
const MAX_FILE: u64 = 256 << 20;
/// The longest `envelope.csv` row.
const MAX_ROW: u64 = 4 << 10;

struct Shard {
    dir: PathBuf,
    shown: String,
    manifest: EnvelopeManifest,
    envelope: Envelope,
}

impl Shard {
    fn err(&self, file: &str, reason: impl Into<String>) -> BatchError {
        BatchError::Shard { dir: self.shown.clone(), file: file.into(), reason: reason.into() }
    }

    fn limit(&self, file: &str) -> u64 {
        limit(&self.manifest, file)
    }

    fn open(dir: &Path) -> Result<Self, BatchError> {
        let shown = shown(dir);
        let err = |reason: String| BatchError::Shard { dir: shown.clone(), file: "envelope.json".into(), reason };
        let bytes = read_limited(&dir.join("envelope.json"), MAX_MANIFEST).map_err(err)?;
        let text = std::str::from_utf8(&bytes).map_err(|_| err("not UTF-8".into()))?;
        let manifest = EnvelopeManifest::from_json(text).map_err(err)?;
        let envelope = manifest.check().map_err(err)?;
        let files = files_of(manifest.margins);
        let files: Vec<&str> = files.iter().map(String::as_str).collect();
        verify_digests(dir, &shown, "envelope.json", &manifest.digests, &files, |f| limit(&manifest, f))?;
        Ok(Self { dir: dir.to_path_buf(), shown, manifest, envelope })
    }

    /// Verify `envelope.csv` row by row into `out`, then `summary.md`.
    fn verify_into(&self, out: &mut EnvelopeWriter, refly: bool) -> Result<(), BatchError> {
        let m = &self.manifest;
        let bad = |reason: String| self.err("envelope.csv", reason);
        let file = open_checked(&self.dir.join("envelope.csv"), self.limit("envelope.csv")).map_err(bad)?;
        let mut lines = BufReader::new(crate::digest::Hashing::new(file));
        let mut line = String::new();
        let mut n = 0u64;
        let mut next = |line: &mut String| -> Result<bool, BatchError> {
            line.clear();
            n += 1;
            let read = lines.read_line(line).map_err(|e| bad(format!("line {n}: cannot read: {e}")))?;
            if read > 0 && !line.ends_with('\n') {
                return Err(bad(format!("line {n}: not ended by a newline")));
            }
            line.pop();
            Ok(read > 0)
        };
        if !next(&mut line)? || line != header(m.margins) {
            return Err(bad("line 1: not the envelope.csv header".into()));
        }
        let mut rows = Vec::new();
        let e = &self.envelope;
        let [first, end] = m.points;
        for g in first..end {
            let (mach, altitude) = e.condition(g);
            let feasible = trim_feasible(&super::scenario_at(&e.scenario, mach, altitude)?);
            let flown = if refly && g == first {
                Some(
                    e.fly_point(g)
                        .map_err(|x| self.err("envelope.json", format!("point {g} cannot be flown again: {x}")))?,
                )
            } else {
                None
            };
            for (j, &kind) in e.controllers.iter().enumerate() {
                if !next(&mut line)? {
                    return Err(bad(format!("ends before point {g} of {kind}: rows are missing")));
                }
                let at = 2 + (g - first) * e.controllers.len() + j;
                let r = EnvelopeRow::parse(&line, m.margins).map_err(|x| bad(format!("line {at}: {x}")))?;
                if r.mach.to_bits() != mach.to_bits()
                    || r.altitude.to_bits() != altitude.to_bits()
                    || r.controller != kind
                {
                    return Err(bad(format!(
                        "line {at}: Mach {}, {} m, {}: expected point {g} (Mach {mach}, {altitude} m) of {kind} (rows reordered, missing or relabelled)",
                        r.mach, r.altitude, r.controller
                    )));
                }
                if let Some((b, _, _)) = &r.disk
                    && b.name() != m.margins_loop
                {
                    return Err(bad(format!(
                        "line {at}: margins_loop = {b}, but the manifest says {}",
                        m.margins_loop
                    )));
                }
                if r.trim_feasible != feasible {
                    return Err(bad(format!(
                        "line {at}: trim_feasible = {}, but the settings give {feasible}",
                        r.trim_feasible
                    )));
                }
                if r.runs != e.mode.total() {
                    return Err(bad(format!("line {at}: runs = {}, expected {}", r.runs, e.mode.total())));
                }
                if let Some(again) = flown.as_ref().and_then(|f| f.get(j))
                    && again.line() != r.line()
                {
                    return Err(bad(format!(
                            "line {at}: point {g} of {kind} flown again from envelope.json gives other numbers: the rows or the settings were changed"
                        )));
                }
                out.push(&r)?;
                rows.push(r);
            }
        }
        let extra = next(&mut line)?;
        if extra {
            return Err(bad(format!("line {n}: a row beyond the shard's points {first}..{end}")));
        }
        if Some(&lines.into_inner().finish().1) != m.digests.get("envelope.csv") {
            return Err(bad("changed while it was being merged".into()));
        }
        let expected = summary_markdown(m, &e.controllers, &rows);
        let bytes = read_limited(&self.dir.join("summary.md"), MAX_FILE).map_err(|x| self.err("summary.md", x))?;
        if bytes != expected.as_bytes() {
            return Err(self.err("summary.md", "does not hold the summary of the shard's envelope.csv"));
        }
        Ok(())
    }
}

fn limit(m: &EnvelopeManifest, file: &str) -> u64 {
    match file {
        "envelope.csv" => ((m.points[1] - m.points[0]) as u64 * m.controllers.len() as u64 + 1).saturating_mul(MAX_ROW),
        _ => MAX_FILE,
    }
}

impl Part for Shard {
    type Settings = EnvelopeManifest;
    fn shown(&self) -> &str {
        &self.shown
    }
    fn range(&self) -> [usize; 2] {
        self.manifest.points
    }
    fn settings(&self) -> EnvelopeManifest {
        self.manifest.settings()
    }
    fn total(settings: &EnvelopeManifest) -> usize {
        settings.mach.len() * settings.altitude.len()
    }
    fn difference(&self, _: &EnvelopeManifest) -> String {
        "other settings".into()
    }
}

/// Envelope shard directories ready to merge.
pub struct EnvelopeShards {
    parts: Vec<Shard>,
    whole: EnvelopeManifest,
    controllers: Vec<ControllerKind>,
}

impl EnvelopeShards {
    /// Open and check the shard directories (nothing is written).
    pub fn open(dirs: &[PathBuf]) -> Result<Self, BatchError> {
        if dirs.is_empty() {
            return Err(BatchError::Merge("no shard directories given".into()));
        }
        let parts = dirs.iter().map(|d| Shard::open(d)).collect::<Result<Vec<_>, _>>()?;
        let (parts, reference) = tile(parts, "envelope.json", "points")?;
        let total = reference.mach.len() * reference.altitude.len();
        let whole = EnvelopeManifest { points: [0, total], shard: None, ..reference };
        let controllers = parts[0].envelope.controllers.clone();
        Ok(Self { parts, whole, controllers })
    }

    /// The merged envelope's manifest (digests empty until written).
    pub fn manifest(&self) -> &EnvelopeManifest {
        &self.whole
    }

    /// Verify every shard's rows while writing the merged directory into `staged`
    /// (`refly`: fly the first point of every shard again and require its rows).
    pub fn merge_into(&self, staged: &StagedDir, refly: bool) -> Result<Vec<EnvelopeRow>, BatchError> {
        let mut out = EnvelopeWriter::new(staged, self.whole.clone(), &self.controllers)?;
        for p in &self.parts {
            p.verify_into(&mut out, refly)?;
        }
        out.finish()
    }
}
