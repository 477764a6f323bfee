//! Output files: `trace.csv` and `metrics.json`.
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
//! Directories are written through [`StagedDir`](crate::output::StagedDir) (see
//! [`crate::output`] for the rules that keep a user's files safe).

use std::io::{self, Write};

use super::columns::{trace_row, TRACE_HEADER};
use crate::closed_loop::{Recorder, RunOutput, Sample};

/// A [`Recorder`] that writes `trace.csv` rows as they come (buffered). The first write
/// error is kept (later rows are dropped) and returned by [`TraceWriter::finish`].
///
/// The header goes through the `csv` crate; the rows hold only finite numbers (the closed
/// loop guarantees it), which never need quoting, so they are formatted straight into
/// the buffer with `ryu` (the formatter the `csv` crate itself uses for floats): the same
/// bytes as `csv::Writer::serialize`, at half the cost.
pub struct TraceWriter<W: Write> {
    out: W,
    line: Vec<u8>,
    float: ryu::Buffer,
    error: Option<io::Error>,
}

impl<W: Write> TraceWriter<W> {
    /// Start a trace on `w` (the header is written at once).
    pub fn new(w: W) -> Self {
        let mut header = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        let mut error = header.write_record(TRACE_HEADER.split(',')).err().map(into_io);
        let mut out = w;
        match header.into_inner() {
            Ok(bytes) => {
                if let Err(e) = out.write_all(&bytes) {
                    error.get_or_insert(e);
                }
            }
            Err(e) => {
                error.get_or_insert(io::Error::other(e.to_string()));
            }
        }
        Self { out, line: Vec::with_capacity(512), float: ryu::Buffer::new(), error }
    }

    /// Flush and return the writer, or the first error.
    pub fn finish(mut self) -> io::Result<W> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()?;
        Ok(self.out)
    }

    fn number(&mut self, v: f64) {
        // ryu's `format` writes NaN / inf as words; a row never holds one (see above)
        self.line.extend_from_slice(self.float.format(v).as_bytes());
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
        self.line.clear();
        // the row's layout is defined once, in `columns::trace_row`; its NaN (no d_hat)
        // is an empty cell: a recorded sample holds no other non-finite number
        for (i, v) in trace_row(s).into_iter().enumerate() {
            if i > 0 {
                self.line.push(b',');
            }
            if !v.is_nan() {
                self.number(v);
            }
        }
        self.line.push(b'\n');
        if let Err(e) = self.out.write_all(&self.line) {
            self.error = Some(e);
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
    crate::de::json_text(m, "{}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-formatted rows are exactly what the `csv` crate writes for the same
    /// numbers (its serializer formats floats with ryu and quotes nothing numeric).
    #[test]
    fn rows_equal_the_csv_crate_output() {
        let sc = crate::scenario::Scenario::load("fig4").unwrap();
        for kind in crate::controllers::ControllerKind::ALL {
            let run = crate::run::traced(&sc, kind, 1).unwrap().0;
            let mine = trace_csv(&run);
            let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
            w.write_record(TRACE_HEADER.split(',')).unwrap();
            for s in &run.samples {
                let f: Vec<Option<f64>> = trace_row(s).into_iter().map(|v| (!v.is_nan()).then_some(v)).collect();
                w.serialize(f).unwrap();
            }
            let theirs = String::from_utf8(w.into_inner().unwrap()).unwrap();
            assert_eq!(mine, theirs, "{kind:?}");
            // and every number reads back to the same f64
            let mut r = csv::Reader::from_reader(mine.as_bytes());
            for (rec, s) in r.records().zip(&run.samples) {
                let rec = rec.unwrap();
                assert_eq!(rec[0].parse::<f64>().unwrap().to_bits(), s.t.to_bits());
                assert_eq!(rec[5].parse::<f64>().unwrap().to_bits(), s.u.to_bits());
            }
        }
    }

    /// Every column equals `trace.csv`'s, bit for bit, and empty cells are NaN.
    #[test]
    fn columns_are_trace_csv() {
        let sc = crate::scenario::Scenario::load("fig4").unwrap();
        assert_eq!(crate::output::columns::names().count(), crate::output::columns::TRACE_COLUMNS);
        for kind in crate::controllers::ControllerKind::ALL {
            let run = crate::run::traced(&sc, kind, 1).unwrap().0;
            let mut cols = crate::output::columns::TraceColumns::with_capacity(run.samples.len());
            for s in &run.samples {
                cols.record(s);
            }
            assert_eq!(cols.len(), run.samples.len());
            let cols = cols.into_columns();
            let csv = trace_csv(&run);
            let mut lines = csv.lines();
            assert_eq!(lines.next().unwrap(), crate::output::columns::names().collect::<Vec<_>>().join(","));
            for (k, line) in lines.enumerate() {
                for (j, cell) in line.split(',').enumerate() {
                    let v = cols[j][k];
                    if cell.is_empty() {
                        assert!(v.is_nan() && !kind.has_ndo(), "{kind} row {k} column {j}");
                    } else {
                        assert_eq!(cell.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{kind} row {k} column {j}");
                    }
                }
            }
        }
    }
}
