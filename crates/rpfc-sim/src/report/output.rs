//! Output files: `trace.csv`, `metrics.json`, and all-or-nothing output directories.
//!
//! `trace.csv` has one row per control instant and the header
//! `t,alpha_ref,alpha,q,delta,u,alpha_meas,q_meas,delta_meas,d1,d2,d3,d1_hat,d2_hat,d3_hat`
//! (s, deg, deg, deg/s, deg, deg, measured deg, deg/s, deg, then the true lumped
//! disturbance d_eff in deg/s, deg/s², deg/s and its NDO estimate; the `_hat` columns are
//! empty for a controller without an NDO). Numbers are written in the shortest form that
//! reads back to the same `f64` (`ryu`, through the `csv` crate), so the same run gives
//! byte-identical files. [`TraceWriter`] streams the rows as the run goes (memory does
//! not grow with the run).
//!
//! Directories are written through [`StagedDir`] (see [`crate::report::outdir`] for the
//! rules that keep a user's files safe).

use std::io::{self, Write};

use crate::closed_loop::{Recorder, RunOutput, Sample};

pub use crate::report::outdir::{
    add_files, check_target, escape_controls, remove_staged_dirs_and_exit, shown, write_new_file, Committed,
    OutputError, StagedDir, Target, MARKER,
};

/// The `trace.csv` header (a contract: users' scripts rely on it).
pub const TRACE_HEADER: &str = "t,alpha_ref,alpha,q,delta,u,alpha_meas,q_meas,delta_meas,d1,d2,d3,d1_hat,d2_hat,d3_hat";

/// A [`Recorder`] that writes `trace.csv` rows as they come (buffered). The first write
/// error is kept (later rows are dropped) and returned by [`TraceWriter::finish`].
pub struct TraceWriter<W: Write> {
    csv: csv::Writer<W>,
    error: Option<io::Error>,
}

impl<W: Write> TraceWriter<W> {
    /// Start a trace on `w` (the header is written at once).
    pub fn new(w: W) -> Self {
        let mut csv = csv::WriterBuilder::new().has_headers(false).from_writer(w);
        let error = csv.write_record(TRACE_HEADER.split(',')).err().map(into_io);
        Self { csv, error }
    }

    /// Flush and return the writer, or the first error.
    pub fn finish(mut self) -> io::Result<W> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.csv.flush()?;
        self.csv.into_inner().map_err(|e| io::Error::other(e.to_string()))
    }
}

fn into_io(e: csv::Error) -> io::Error {
    match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        other => io::Error::other(format!("{other:?}")),
    }
}

impl<W: Write> Recorder for TraceWriter<W> {
    fn record(&mut self, s: &Sample) {
        if self.error.is_some() {
            return;
        }
        let mut fields = [None; 15];
        let values =
            [s.t, s.alpha_ref, s.x[0], s.x[1], s.x[2], s.u, s.meas[0], s.meas[1], s.meas[2], s.d[0], s.d[1], s.d[2]];
        for (f, v) in fields.iter_mut().zip(values) {
            *f = Some(v);
        }
        if let Some(h) = s.d_hat {
            fields[12..].copy_from_slice(&h.map(Some));
        }
        if let Err(e) = self.csv.serialize(fields) {
            self.error = Some(into_io(e));
        }
    }
}

/// The trace as CSV text (the bytes [`TraceWriter`] streams).
pub fn trace_csv(run: &RunOutput) -> String {
    let mut w = TraceWriter::new(Vec::with_capacity(160 * (run.samples.len() + 1)));
    for s in &run.samples {
        w.record(s);
    }
    String::from_utf8(w.finish().unwrap_or_default()).unwrap_or_default()
}

/// `metrics.json` text (pretty JSON, trailing newline).
pub fn metrics_json(m: &crate::metrics::Metrics) -> String {
    let mut s = serde_json::to_string_pretty(m).unwrap_or_else(|_| "{}".into());
    s.push('\n');
    s
}
