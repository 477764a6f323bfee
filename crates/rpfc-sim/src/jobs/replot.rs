//! `rpfc plot DIR`: the figure of an existing `rpfc run` or `rpfc compare` output, drawn
//! from its CSV files (no simulation). A `run` output holds `trace.csv` and
//! `metrics.json`; a `compare` output `<controller>/trace.csv` per controller. Traces are
//! read twice, streaming: once to count the rows in the window, once into a
//! [`Decimator`], so a long trace is drawn in bounded memory.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use crate::closed_loop::{Recorder, RunEnd, RunOutput, Sample, Termination};
use crate::controllers::ControllerKind;
use crate::jobs::fly::Decimator;
use crate::output::columns::TRACE_HEADER;
use crate::output::shown;
use crate::plot::FigureInput;

/// Why a figure could not be drawn again.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplotError {
    /// Neither a `run` nor a `compare` output.
    #[error("{0} holds no trace.csv and no <controller>/trace.csv: not an rpfc run or compare output")]
    NoTrace(String),
    /// A malformed trace.
    #[error("{file}: line {line}: {what}")]
    Bad {
        /// The file.
        file: String,
        /// The line (1 = header).
        line: u64,
        /// What is wrong.
        what: String,
    },
    /// A file that cannot be read (missing, a FIFO, too large, not JSON).
    #[error("{0}: {1}")]
    File(String, String),
    /// The window is empty or backwards.
    #[error(transparent)]
    Window(crate::text::BadValue),
}

/// The traces of an output directory, ready to draw.
#[derive(Debug, Clone)]
pub struct Traces {
    /// The scenario name (from `metrics.json` or `summary.json`), or the directory's name.
    pub scenario: String,
    /// The runs, in the paper's controller order.
    pub runs: Vec<(ControllerKind, RunOutput)>,
    /// The x range drawn.
    pub window: (f64, f64),
}

impl Traces {
    /// The figure input (title: the scenario and the window).
    pub fn figure_input(&self) -> FigureInput<'_> {
        FigureInput {
            title: format!("{} (t = {} to {} s, from its trace.csv)", self.scenario, self.window.0, self.window.1),
            start: self.window.0,
            duration: self.window.1,
            runs: self.runs.iter().map(|(k, r)| (*k, r)).collect(),
        }
    }
}

fn bad(file: &Path, line: u64, what: impl Into<String>) -> ReplotError {
    ReplotError::Bad { file: shown(file), line, what: what.into() }
}

/// The largest trace read (an hour at the finest control period is ~2e7 rows of ~300 bytes).
const MAX_TRACE: u64 = 64 << 30;

fn reader(file: &Path) -> Result<csv::Reader<BufReader<std::io::Take<File>>>, ReplotError> {
    let (f, _) = crate::de::open_regular(file, MAX_TRACE).map_err(|e| ReplotError::File(shown(file), e.to_string()))?;
    let mut r = csv::ReaderBuilder::new().has_headers(true).from_reader(BufReader::new(f));
    let header = r.headers().map_err(|e| bad(file, 1, quoted_error(&e)))?;
    if header.iter().collect::<Vec<_>>().join(",") != TRACE_HEADER {
        return Err(bad(file, 1, format!("expected the header {TRACE_HEADER}")));
    }
    Ok(r)
}

fn parse_row(file: &Path, line: u64, rec: &csv::StringRecord) -> Result<Sample, ReplotError> {
    if rec.len() != 15 {
        return Err(bad(file, line, format!("expected 15 fields, found {}", rec.len())));
    }
    let num = |i: usize| -> Result<f64, ReplotError> {
        // a number rpfc writes has at most ~25 characters; a longer field is not parsed
        // (parsing millions of digits is slow)
        Some(&rec[i])
            .filter(|f| f.len() <= 64)
            .and_then(|f| f.parse::<f64>().ok())
            .filter(|v| v.is_finite())
            .filter(|v| v.abs() <= MAX_VALUE)
            .ok_or_else(|| {
                bad(
                    file,
                    line,
                    format!("field {}: '{}' is not a finite number within ±{MAX_VALUE:e}", i + 1, quoted(&rec[i])),
                )
            })
    };
    let mut v = [0.0; 12];
    for (i, slot) in v.iter_mut().enumerate() {
        *slot = num(i)?;
    }
    let d_hat = if rec[12].is_empty() && rec[13].is_empty() && rec[14].is_empty() {
        None
    } else {
        Some([num(12)?, num(13)?, num(14)?])
    };
    Ok(Sample {
        t: v[0],
        alpha_ref: v[1],
        x: [v[2], v[3], v[4]],
        u: v[5],
        meas: [v[6], v[7], v[8]],
        d: [v[9], v[10], v[11]],
        d_end: [v[9], v[10], v[11]],
        d_hat,
    })
}

/// Read one trace, decimated, keeping the rows with `t` in `window` (all with `None`).
/// Returns the run and the time span of the whole trace.
pub fn read_trace(file: &Path, window: Option<(f64, f64)>) -> Result<(RunOutput, (f64, f64)), ReplotError> {
    let inside = |t: f64| window.is_none_or(|(a, b)| t >= a - 1e-9 && t <= b + 1e-9);
    // pass 1: count the rows in the window, check every row
    let mut r = reader(file)?;
    let (mut count, mut span) = (0usize, (f64::INFINITY, f64::NEG_INFINITY));
    let mut rec = csv::StringRecord::new();
    let mut line = 1;
    let mut last_t = f64::NEG_INFINITY;
    while r.read_record(&mut rec).map_err(|e| bad(file, line + 1, quoted_error(&e)))? {
        line += 1;
        let s = parse_row(file, line, &rec)?;
        if s.t <= last_t {
            return Err(bad(file, line, "times must increase"));
        }
        last_t = s.t;
        span = (span.0.min(s.t), span.1.max(s.t));
        count += usize::from(inside(s.t));
    }
    // pass 2: decimate
    let mut dec = Decimator::new(count);
    let mut r = reader(file)?;
    let mut line = 1;
    while r.read_record(&mut rec).map_err(|e| bad(file, line + 1, quoted_error(&e)))? {
        line += 1;
        let s = parse_row(file, line, &rec)?;
        if inside(s.t) {
            dec.record(&s);
        }
    }
    let end = RunEnd { termination: Termination::Completed, telemetry: Default::default() };
    Ok((dec.into_run(end), span))
}

/// The largest `metrics.json` read.
const MAX_METRICS: u64 = 16 << 20;

/// A field of a JSON file: `Err` when the file cannot be read (a FIFO, a directory, too
/// large, not JSON), `Ok(None)` when it has no such field.
fn json_field(path: &Path, pick: impl Fn(&serde_json::Value) -> Option<String>) -> Result<Option<String>, ReplotError> {
    let text = crate::de::read_text(path, MAX_METRICS).map_err(|e| ReplotError::File(shown(path), e.to_string()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| ReplotError::File(shown(path), format!("not JSON ({e})")))?;
    Ok(pick(&v))
}

/// A csv error as a message quotes it (bounded).
fn quoted_error(e: &csv::Error) -> String {
    crate::text::quoted(&e.to_string())
}

fn quoted(s: &str) -> String {
    crate::text::quoted(s)
}

/// The largest |value| drawn from a trace: beyond it a hand-edited trace would make the
/// axes meaningless (rpfc's own traces stay far inside: angles within 90 deg, times
/// within an hour).
const MAX_VALUE: f64 = 1e9;

fn fs_absent(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_err()
}

fn bad_window(value: String) -> ReplotError {
    ReplotError::Window(crate::text::BadValue::new(
        "window",
        value,
        "t0:t1 (s) with t0 < t1, both within ±1e7, holding at least one sample of the run",
    ))
}

/// Parse `t0:t1`.
pub fn parse_window(s: &str) -> Result<(f64, f64), ReplotError> {
    let (a, b) = s.split_once(':').ok_or_else(|| bad_window(quoted(s)))?;
    let (a, b): (f64, f64) =
        (a.trim().parse().map_err(|_| bad_window(quoted(s)))?, b.trim().parse().map_err(|_| bad_window(quoted(s)))?);
    // runs last at most an hour: a window within ±1e7 s keeps every span finite
    if !(a.is_finite() && b.is_finite() && a < b && a.abs() <= 1e7 && b.abs() <= 1e7) {
        return Err(bad_window(quoted(s)));
    }
    Ok((a, b))
}

/// Load the traces of a `run` or `compare` output directory.
pub fn load(dir: &Path, window: Option<(f64, f64)>) -> Result<Traces, ReplotError> {
    let single = dir.join("trace.csv");
    let mut files: Vec<(ControllerKind, PathBuf)> = Vec::new();
    let mut scenario = None;
    if single.is_file() {
        let meta = dir.join("metrics.json");
        if fs_absent(&meta) {
            return Err(ReplotError::File(
                shown(&meta),
                "missing (an rpfc run output holds trace.csv and metrics.json)".into(),
            ));
        }
        let kind = json_field(&meta, |v| v.get("controller")?.as_str().map(String::from))?
            .and_then(|n| n.parse().ok())
            .ok_or_else(|| ReplotError::File(shown(&meta), "no known controller name in it".into()))?;
        scenario = json_field(&meta, |v| v.get("scenario")?.as_str().map(String::from))?;
        files.push((kind, single));
    } else {
        for kind in ControllerKind::ALL {
            let f = dir.join(kind.name()).join("trace.csv");
            if f.is_file() {
                let meta = dir.join(kind.name()).join("metrics.json");
                if scenario.is_none() && !fs_absent(&meta) {
                    scenario = json_field(&meta, |v| v.get("scenario")?.as_str().map(String::from))?;
                }
                files.push((kind, f));
            }
        }
    }
    if files.is_empty() {
        return Err(ReplotError::NoTrace(shown(dir)));
    }
    let mut runs = Vec::new();
    let mut span = (f64::INFINITY, f64::NEG_INFINITY);
    for (kind, f) in files {
        let (run, s) = read_trace(&f, window)?;
        span = (span.0.min(s.0), span.1.max(s.1));
        runs.push((kind, run));
    }
    let window = match window {
        Some((a, b)) if runs.iter().any(|(_, r)| !r.samples.is_empty()) => (a, b),
        Some((a, b)) => return Err(bad_window(format!("{a}:{b}"))),
        None => (0.0_f64.min(span.0), span.1),
    };
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(Traces { scenario: quoted(&scenario.unwrap_or(name)), runs, window })
}
