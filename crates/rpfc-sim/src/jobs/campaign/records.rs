//! `runs.csv`: one row per run and controller, written and read with the `csv` crate.
//!
//! Numbers are written with Rust's `Display` for `f64` (the shortest text that parses
//! back to the same bits), so a row read back holds exactly the numbers of the run. The
//! reader is strict: the exact header, 29 fields per row, every number finite and in
//! the canonical form rpfc writes (so a verified file re-written is the same bytes),
//! `diverged` consistent with `diverged_at`, `limit_cycle` with its five columns.
//!
//! The limit-cycle columns (appended after `trim_feasible`, before any varied key's):
//! `limit_cycle` (true / false), `limit_cycle_signal` (`fin` or `tracking_error`),
//! `limit_cycle_frequency` (Hz), `limit_cycle_amplitude` (deg, half the peak-to-peak),
//! `limit_cycle_start`, `limit_cycle_end` (s); empty when there is none
//! ([`crate::metrics::limit_cycle`]).

use std::fmt::Write as _;
use std::io::{Read, Write};

use crate::controllers::ControllerKind;
use crate::metrics::limit_cycle::{LimitCycle, Signal};

/// The `runs.csv` header.
pub const RUNS_HEADER: &str = "run,signs,controller,f1,b1,f2,b2,tau,d1,d2,d3,iae,ise,rms_error,max_abs_error,max_abs_offset,max_abs_u,u_total_variation,u_at_limit_fraction,recovery_time,diverged,diverged_at,trim_feasible,limit_cycle,limit_cycle_signal,limit_cycle_frequency,limit_cycle_amplitude,limit_cycle_start,limit_cycle_end";

const FIELDS: usize = 29;

/// One row of `runs.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// Run index.
    pub run: usize,
    /// Corner signs (`+-+...`, or `centre`) for corner campaigns; empty otherwise.
    pub signs: String,
    /// The controller.
    pub controller: ControllerKind,
    /// The sampled parameters (see [`super::sampling::PARAMS`]).
    pub params: [f64; 8],
    /// IAE (deg s).
    pub iae: f64,
    /// ISE (deg² s).
    pub ise: f64,
    /// RMS error (deg).
    pub rms_error: f64,
    /// Max |e| (deg).
    pub max_abs_error: f64,
    /// Max |steady offset| (deg).
    pub max_abs_offset: Option<f64>,
    /// Max |u| (deg).
    pub max_abs_u: f64,
    /// Total variation of u (deg).
    pub u_total_variation: f64,
    /// Fraction of samples at the limit.
    pub u_at_limit_fraction: f64,
    /// Recovery time (s).
    pub recovery_time: Option<f64>,
    /// Diverged.
    pub diverged: bool,
    /// When (s).
    pub diverged_at: Option<f64>,
    /// Whether every command level can be trimmed on the run's plant (the fin for it
    /// within the position limit): an offset of a run that cannot is authority-limited.
    pub trim_feasible: bool,
    /// The run's limit cycle, if it has one.
    pub limit_cycle: Option<LimitCycle>,
    /// The values of the varied keys beside the eight (`--vary`), in the manifest's
    /// order: `runs.csv` columns after `trim_feasible`, named by the keys.
    pub varied: Vec<f64>,
}

/// Writes `runs.csv` rows (the header first) to `W`.
pub struct RunsWriter<W: Write> {
    csv: csv::Writer<W>,
    buf: String,
}

impl<W: Write> RunsWriter<W> {
    /// Start a `runs.csv`: writes the header.
    pub fn new(w: W) -> csv::Result<Self> {
        Self::with_columns(w, &[])
    }

    /// Start a `runs.csv` with the varied keys' columns after the standard ones.
    pub fn with_columns(w: W, varied: &[String]) -> csv::Result<Self> {
        let mut csv = csv::WriterBuilder::new().has_headers(false).from_writer(w);
        csv.write_record(RUNS_HEADER.split(',').chain(varied.iter().map(String::as_str)))?;
        Ok(Self { csv, buf: String::with_capacity(32) })
    }

    fn field(&mut self, v: impl std::fmt::Display) -> csv::Result<()> {
        self.buf.clear();
        let _ = write!(self.buf, "{v}");
        self.csv.write_field(self.buf.as_bytes())
    }

    fn opt(&mut self, v: Option<f64>) -> csv::Result<()> {
        match v {
            Some(v) => self.field(v),
            None => self.csv.write_field(b""),
        }
    }

    /// Append one row.
    pub fn write(&mut self, r: &RunRecord) -> csv::Result<()> {
        self.field(r.run)?;
        self.csv.write_field(r.signs.as_bytes())?;
        self.csv.write_field(r.controller.name().as_bytes())?;
        for v in r.params {
            self.field(v)?;
        }
        for v in [r.iae, r.ise, r.rms_error, r.max_abs_error] {
            self.field(v)?;
        }
        self.opt(r.max_abs_offset)?;
        for v in [r.max_abs_u, r.u_total_variation, r.u_at_limit_fraction] {
            self.field(v)?;
        }
        self.opt(r.recovery_time)?;
        self.field(r.diverged)?;
        self.opt(r.diverged_at)?;
        self.field(r.trim_feasible)?;
        self.field(r.limit_cycle.is_some())?;
        match &r.limit_cycle {
            Some(c) => {
                self.csv.write_field(c.signal.name().as_bytes())?;
                for v in [c.frequency, c.amplitude, c.start, c.end] {
                    self.field(v)?;
                }
            }
            None => {
                for _ in 0..5 {
                    self.csv.write_field(b"")?;
                }
            }
        }
        for v in &r.varied {
            self.field(v)?;
        }
        self.csv.write_record(None::<&[u8]>)
    }

    /// Flush and return the inner writer.
    pub fn finish(self) -> std::io::Result<W> {
        self.csv.into_inner().map_err(|e| std::io::Error::other(e.to_string()))
    }
}

/// `runs.csv` text of `records` (the same bytes as a streamed file).
pub fn runs_csv(records: &[RunRecord]) -> String {
    let mut w = RunsWriter::new(Vec::with_capacity(200 * (records.len() + 1))).expect("writing to memory");
    for r in records {
        w.write(r).expect("writing to memory");
    }
    String::from_utf8(w.finish().expect("writing to memory")).expect("runs.csv is UTF-8")
}

/// At most this much of a bad field is quoted in a message.
fn quoted(s: &str) -> String {
    let mut t: String = s.chars().take(40).collect();
    if t.len() < s.len() {
        t.push_str("...");
    }
    format!("'{}'", crate::text::escape_controls(&t))
}

/// Reads `runs.csv` strictly, one row at a time (memory does not grow with the file).
pub struct RunsReader<R: Read> {
    csv: csv::Reader<R>,
    record: csv::StringRecord,
    header_checked: bool,
    varied: Vec<String>,
}

impl<R: Read> RunsReader<R> {
    /// Read from `r`.
    pub fn new(r: R) -> Self {
        Self::with_columns(r, &[])
    }

    /// Read a `runs.csv` with the varied keys' columns `varied` after the standard ones.
    pub fn with_columns(r: R, varied: &[String]) -> Self {
        let csv = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(r);
        Self { csv, record: csv::StringRecord::new(), header_checked: false, varied: varied.to_vec() }
    }

    /// The inner reader (e.g. to finish a digest).
    pub fn into_inner(self) -> R {
        self.csv.into_inner()
    }

    /// The line of the last row read.
    pub fn line(&self) -> u64 {
        self.record.position().map_or(0, |p| p.line())
    }

    fn read(&mut self) -> Result<bool, String> {
        self.csv.read_record(&mut self.record).map_err(|e| match e.kind() {
            csv::ErrorKind::Utf8 { pos, .. } => {
                format!("line {}: not UTF-8", pos.as_ref().map_or(0, |p| p.line()))
            }
            _ => format!("not readable as CSV: {e}"),
        })
    }

    /// The next row: `Ok(None)` at the end; `Err(reason)` (with its line) on the first bad
    /// row or a bad header.
    pub fn next_record(&mut self) -> Result<Option<RunRecord>, String> {
        if !self.header_checked {
            let read = self.read()?;
            let want = RUNS_HEADER.split(',').chain(self.varied.iter().map(String::as_str));
            if !read || self.record.iter().ne(want) {
                return Err(format!("line 1: the header is not '{}...'", &RUNS_HEADER[..40]));
            }
            self.header_checked = true;
        }
        if !self.read()? {
            return Ok(None);
        }
        parse(&self.record, &self.varied).map(Some).map_err(|e| format!("line {}: {e}", self.line()))
    }
}

/// A finite number, written as rpfc writes it.
fn number(name: &str, s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v.to_string() == s => Ok(v),
        Ok(v) if v.is_finite() => Err(format!("{name} = {}: not written as rpfc writes numbers", quoted(s))),
        _ => Err(format!("{name} = {}: expected a finite number", quoted(s))),
    }
}

fn at_least_zero(name: &str, s: &str) -> Result<f64, String> {
    let v = number(name, s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{name} = {}: expected a number >= 0", quoted(s)))
    }
}

fn optional(name: &str, s: &str) -> Result<Option<f64>, String> {
    if s.is_empty() {
        Ok(None)
    } else {
        at_least_zero(name, s).map(Some)
    }
}

fn parse(f: &csv::StringRecord, varied: &[String]) -> Result<RunRecord, String> {
    if f.len() != FIELDS + varied.len() {
        return Err(format!("{} fields, expected {}", f.len(), FIELDS + varied.len()));
    }
    let names: Vec<&str> = RUNS_HEADER.split(',').collect();
    let get = |j: usize| f.get(j).unwrap_or_default();
    let run: usize = get(0)
        .parse()
        .ok()
        .filter(|r: &usize| r.to_string() == get(0))
        .ok_or_else(|| format!("run = {}: expected a run index", quoted(get(0))))?;
    let controller: ControllerKind =
        get(2).parse().map_err(|_| format!("controller = {}: not a controller name", quoted(get(2))))?;
    let mut params = [0.0; 8];
    for (j, p) in params.iter_mut().enumerate() {
        *p = number(names[3 + j], get(3 + j))?;
    }
    let flag = |name: &str, s: &str| match s {
        "true" => Ok(true),
        "false" => Ok(false),
        s => Err(format!("{name} = {}: expected true or false", quoted(s))),
    };
    let diverged = flag("diverged", get(20))?;
    let trim_feasible = flag("trim_feasible", get(22))?;
    let diverged_at = optional("diverged_at", get(21))?;
    if diverged != diverged_at.is_some() {
        return Err(format!(
            "diverged = {diverged} but diverged_at is {}",
            if diverged_at.is_some() { "set" } else { "empty" }
        ));
    }
    let u_at_limit_fraction = at_least_zero("u_at_limit_fraction", get(18))?;
    if u_at_limit_fraction > 1.0 {
        return Err(format!("u_at_limit_fraction = {}: expected a fraction <= 1", quoted(get(18))));
    }
    let limit_cycle = match (flag("limit_cycle", get(23))?, get(24)) {
        (false, "") if (25..29).all(|j| get(j).is_empty()) => None,
        (true, name) => {
            let signal = Signal::from_name(name)
                .ok_or_else(|| format!("limit_cycle_signal = {}: expected fin or tracking_error", quoted(name)))?;
            Some(LimitCycle {
                signal,
                frequency: at_least_zero("limit_cycle_frequency", get(25))?,
                amplitude: at_least_zero("limit_cycle_amplitude", get(26))?,
                start: at_least_zero("limit_cycle_start", get(27))?,
                end: at_least_zero("limit_cycle_end", get(28))?,
            })
        }
        (false, _) => return Err("limit_cycle = false but its columns are set".into()),
    };
    Ok(RunRecord {
        run,
        signs: get(1).to_string(),
        controller,
        params,
        iae: at_least_zero("iae", get(11))?,
        ise: at_least_zero("ise", get(12))?,
        rms_error: at_least_zero("rms_error", get(13))?,
        max_abs_error: at_least_zero("max_abs_error", get(14))?,
        max_abs_offset: optional("max_abs_offset", get(15))?,
        max_abs_u: at_least_zero("max_abs_u", get(16))?,
        u_total_variation: at_least_zero("u_total_variation", get(17))?,
        u_at_limit_fraction,
        recovery_time: optional("recovery_time", get(19))?,
        diverged,
        diverged_at,
        trim_feasible,
        limit_cycle,
        varied: varied.iter().enumerate().map(|(k, name)| number(name, get(FIELDS + k))).collect::<Result<_, _>>()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> RunRecord {
        RunRecord {
            run: 3,
            signs: "+-++-+--".into(),
            controller: ControllerKind::PfcNdo,
            params: [0.3, -0.3, 0.1, -0.0, 1e-7, 0.0686, -232.0, 1.0],
            iae: 0.41256503708799963,
            ise: 9.39,
            rms_error: 2.75,
            max_abs_error: 21.8,
            max_abs_offset: None,
            max_abs_u: 20.0,
            u_total_variation: 3930.9,
            u_at_limit_fraction: 0.034,
            recovery_time: Some(0.5),
            diverged: true,
            diverged_at: Some(1.25),
            trim_feasible: false,
            limit_cycle: Some(LimitCycle {
                signal: Signal::Fin,
                frequency: 33.1,
                amplitude: 1.03,
                start: 0.4,
                end: 1.91,
            }),
            varied: vec![],
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let text = runs_csv(&[record(), record()]);
        assert!(text.starts_with(RUNS_HEADER));
        assert!(text.contains("\n3,+-++-+--,pfc-ndo,0.3,-0.3,0.1,-0,0.0000001,0.0686,-232,1,0.41256503708799963,"));
        let mut r = RunsReader::new(text.as_bytes());
        for _ in 0..2 {
            let back = r.next_record().unwrap().unwrap();
            assert_eq!(back, record());
            assert!(back.params[3].is_sign_negative(), "-0 stays -0");
        }
        assert_eq!(r.next_record(), Ok(None));
    }

    #[test]
    fn bad_rows_are_refused_with_their_line() {
        let good = runs_csv(&[record()]);
        let row = good.lines().nth(1).unwrap();
        for (bad, fragment) in [
            (row.replace(",0.41256503708799963,", ",NaN,"), "iae = 'NaN': expected a finite number"),
            (row.replace(",0.41256503708799963,", ",inf,"), "expected a finite number"),
            (row.replace(",0.41256503708799963,", ",0.4125650370879996300,"), "not written as rpfc writes"),
            (row.replace(",0.41256503708799963,", ",-1,"), "expected a number >= 0"),
            (row.replace(",true,", ",false,"), "diverged = false but diverged_at is set"),
            (row.replace(",true,", ",yes,"), "expected true or false"),
            (row.replace("pfc-ndo", "lqr"), "not a controller name"),
            (row.replace("3,+", "03,+"), "expected a run index"),
            (format!("{row},1"), "30 fields"),
            (row.replace(",fin,", ",u,"), "expected fin or tracking_error"),
            (row.replace(",true,fin,", ",false,fin,"), "limit_cycle = false but its columns are set"),
            (row.replace(",false", ",maybe"), "trim_feasible = 'maybe': expected true or false"),
        ] {
            let text = format!("{RUNS_HEADER}\n{row}\n{bad}\n");
            let mut r = RunsReader::new(text.as_bytes());
            assert!(r.next_record().unwrap().is_some());
            let e = r.next_record().unwrap_err();
            assert!(e.starts_with("line 3: ") && e.contains(fragment), "{e}");
        }
        let e = RunsReader::new("run,signs\n".as_bytes()).next_record().unwrap_err();
        assert!(e.contains("header"), "{e}");
    }
}
