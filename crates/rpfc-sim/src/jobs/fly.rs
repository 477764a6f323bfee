//! Runs flown straight into an output directory, in bounded memory: the trace is streamed
//! to `trace.csv` as the run goes, the metrics are computed online, and the figure gets a
//! decimated copy of the run ([`Decimator`]), so `rpfc run` and `rpfc compare` hold the
//! same few megabytes whatever the run's length.

use crate::closed_loop::{Recorder, RunOutput, Sample};
use crate::compare::{self, Entry};
use crate::controllers::ControllerKind;
use crate::jobs::reproduce::{self, ReportError};
use crate::metrics::Metrics;
use crate::output::trace::{self, TraceWriter};
use crate::output::{self, OutputError, StagedDir};
use crate::plot;
use crate::run::Run;
use crate::scenario::Scenario;

/// Runs of at most this many samples are drawn whole; longer ones are decimated.
pub const DRAW_WHOLE: usize = 20_000;

/// The number of buckets of a decimated run (two points each: the minimum and the maximum
/// of every column over the bucket), about twice the pixel columns of a panel.
pub const BUCKETS: usize = 2_000;

/// A [`Recorder`] that keeps a run for drawing: every sample of a short run; for a long
/// one, per bucket of consecutive samples, one row of the column-wise minima and one of
/// the maxima (min/max decimation: every excursion stays visible). The rows of a bucket
/// carry the time of its first sample.
#[derive(Debug, Clone)]
pub struct Decimator {
    per_bucket: usize,
    in_bucket: usize,
    lo: Option<Sample>,
    hi: Option<Sample>,
    /// The kept rows.
    pub samples: Vec<Sample>,
}

impl Decimator {
    /// A decimator for a run of `steps` samples.
    pub fn new(steps: usize) -> Self {
        let per_bucket = if steps <= DRAW_WHOLE { 1 } else { steps.div_ceil(BUCKETS) };
        Self { per_bucket, in_bucket: 0, lo: None, hi: None, samples: Vec::with_capacity(steps.min(DRAW_WHOLE)) }
    }

    fn flush(&mut self) {
        if let (Some(lo), Some(hi)) = (self.lo.take(), self.hi.take()) {
            self.samples.push(lo);
            self.samples.push(hi);
        }
        self.in_bucket = 0;
    }

    /// The kept rows as a run (its termination and telemetry are `end`'s).
    pub fn into_run(mut self, end: crate::closed_loop::RunEnd) -> RunOutput {
        self.flush();
        RunOutput { samples: self.samples, termination: end.termination, telemetry: end.telemetry }
    }
}

fn fold(a: &mut Sample, b: &Sample, f: fn(f64, f64) -> f64) {
    a.alpha_ref = f(a.alpha_ref, b.alpha_ref);
    a.u = f(a.u, b.u);
    for i in 0..3 {
        a.x[i] = f(a.x[i], b.x[i]);
        a.meas[i] = f(a.meas[i], b.meas[i]);
        a.d[i] = f(a.d[i], b.d[i]);
    }
    a.d_hat = match (a.d_hat, b.d_hat) {
        (Some(x), Some(y)) => Some([f(x[0], y[0]), f(x[1], y[1]), f(x[2], y[2])]),
        _ => None,
    };
}

impl Recorder for Decimator {
    fn record(&mut self, s: &Sample) {
        if self.per_bucket == 1 {
            self.samples.push(*s);
            return;
        }
        match (&mut self.lo, &mut self.hi) {
            (Some(lo), Some(hi)) => {
                fold(lo, s, f64::min);
                fold(hi, s, f64::max);
            }
            _ => {
                self.lo = Some(*s);
                self.hi = Some(*s);
            }
        }
        self.in_bucket += 1;
        if self.in_bucket == self.per_bucket {
            self.flush();
        }
    }
}

/// Samples per batch handed to the trace-writing thread.
const BATCH: usize = 256;
/// Batches that may wait for the writer (memory: about 1 MB).
const BATCHES_IN_FLIGHT: usize = 32;

/// A [`Recorder`] that hands samples, in batches, to the thread writing `trace.csv`.
struct Batches {
    tx: Option<std::sync::mpsc::SyncSender<Vec<Sample>>>,
    batch: Vec<Sample>,
}

impl Batches {
    fn send(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let full = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH));
        // a failed send means the writer stopped on an I/O error, which it reports
        if let Some(tx) = &self.tx
            && tx.send(full).is_err()
        {
            self.tx = None;
        }
    }
    fn close(&mut self) {
        self.send();
        self.tx = None;
    }
}

impl Recorder for Batches {
    fn record(&mut self, sample: &Sample) {
        if self.tx.is_some() {
            self.batch.push(*sample);
            if self.batch.len() == BATCH {
                self.send();
            }
        }
    }
}

/// One controller flown: its metrics and, when asked for, the run for its figure.
#[derive(Debug, Clone)]
pub struct Flown {
    /// The controller.
    pub kind: ControllerKind,
    /// Its metrics.
    pub metrics: Metrics,
    /// The (decimated) run for drawing.
    pub figure_run: Option<RunOutput>,
}

/// Fly `kind` on `scenario` with noise stream `(seed, noise.stream)` ([`Run::new`]);
/// with `dir`, stream its trace to `trace` inside it and write `metrics` there.
pub fn fly(
    dir: Option<&StagedDir>,
    files: Option<(&str, &str)>,
    scenario: &Scenario,
    kind: ControllerKind,
    seed: u64,
    keep_figure: bool,
) -> Result<Flown, ReportError> {
    let run = Run::new(scenario, kind, seed).map_err(ReportError::Param)?;
    let mut decimator = keep_figure.then(|| Decimator::new(scenario.steps()));
    let (flown, writer_result) = match (dir, files) {
        (Some(dir), Some((trace, _))) => {
            let file = dir.create(trace)?;
            let path = dir.path().join(trace);
            // the rows are formatted on a second thread while the loop runs (bounded: at
            // most BATCHES_IN_FLIGHT batches of BATCH samples wait)
            std::thread::scope(|s| {
                let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<Sample>>(BATCHES_IN_FLIGHT);
                let writing = s.spawn(move || {
                    let mut writer = TraceWriter::new(file);
                    for batch in rx {
                        for sample in &batch {
                            writer.record(sample);
                        }
                    }
                    writer.finish().and_then(|w| w.finish())
                });
                let mut sender = Batches { tx: Some(tx), batch: Vec::with_capacity(BATCH) };
                let flown = run.fly(&mut (&mut sender, &mut decimator));
                sender.close();
                let result = writing
                    .join()
                    .unwrap_or_else(|_| Err(std::io::Error::other("the trace writer panicked")))
                    .map_err(|source| OutputError::Io { path: output::shown(&path), source });
                (flown, result)
            })
        }
        _ => (run.fly(&mut decimator), Ok(())),
    };
    writer_result?;
    let metrics = finite(scenario, flown.metrics)?;
    if let (Some(dir), Some((_, metrics_file))) = (dir, files) {
        dir.write(metrics_file, trace::metrics_json(&metrics))?;
    }
    Ok(Flown { kind, metrics, figure_run: decimator.map(|d| d.into_run(flown.end)) })
}

/// Fly `kind` on `scenario` with noise seed `seed` as `rpfc run` does ([`Run::new`]'s
/// defaults), every recorded instant handed to `recorder` (the Python package's trace
/// columns); the metrics, refused when not finite.
pub fn fly_into(
    scenario: &Scenario,
    kind: ControllerKind,
    seed: u64,
    recorder: &mut impl Recorder,
) -> Result<Metrics, ReportError> {
    finite(scenario, Run::new(scenario, kind, seed).map_err(ReportError::Param)?.fly(recorder).metrics)
}

/// The metrics, or an error when a number in them is not finite (the closed loop and the
/// scenario bounds make this unreachable; never write it).
fn finite(scenario: &Scenario, metrics: Metrics) -> Result<Metrics, ReportError> {
    if metrics.is_finite() {
        Ok(metrics)
    } else {
        Err(ReportError::NonFinite(format!("{} / {}", scenario.name, metrics.controller)))
    }
}

/// `rpfc compare --out`: every controller flown into `dir` (`<controller>/trace.csv`,
/// `<controller>/metrics.json`), then `summary.csv`, `summary.json` and, with `plot`,
/// `figure.svg` / `figure.png`. Without `dir`, only the metrics.
pub fn compare_into(
    dir: Option<&StagedDir>,
    scenario: &Scenario,
    kinds: &[ControllerKind],
    seed: u64,
    plot: bool,
) -> Result<Vec<Metrics>, ReportError> {
    let mut flown = Vec::with_capacity(kinds.len());
    for &kind in kinds {
        let trace = format!("{}/trace.csv", kind.name());
        let metrics = format!("{}/metrics.json", kind.name());
        flown.push(fly(dir, Some((&trace, &metrics)), scenario, kind, seed, plot && dir.is_some())?);
    }
    let rows: Vec<Metrics> = flown.iter().map(|f| f.metrics.clone()).collect();
    if let Some(dir) = dir {
        dir.write("summary.csv", compare::summary_csv(&rows))?;
        dir.write("summary.json", compare::summary_json(&rows))?;
        if plot {
            write_figure(dir, scenario, flown)?;
        }
    }
    Ok(rows)
}

/// `rpfc run --out`: `trace.csv`, `metrics.json` and, with `plot`, the figure.
pub fn run_into(
    dir: Option<&StagedDir>,
    scenario: &Scenario,
    kind: ControllerKind,
    seed: u64,
    plot: bool,
) -> Result<Metrics, ReportError> {
    let f = fly(dir, Some(("trace.csv", "metrics.json")), scenario, kind, seed, plot && dir.is_some())?;
    let metrics = f.metrics.clone();
    if let (Some(dir), true) = (dir, plot) {
        write_figure(dir, scenario, vec![f])?;
    }
    Ok(metrics)
}

fn write_figure(dir: &StagedDir, scenario: &Scenario, flown: Vec<Flown>) -> Result<(), ReportError> {
    let entries: Vec<Entry> = flown
        .into_iter()
        .filter_map(|f| f.figure_run.map(|run| Entry { kind: f.kind, run, metrics: f.metrics }))
        .collect();
    let input = reproduce::figure_input(scenario, &entries);
    dir.write("figure.svg", plot::figure_svg(&input)?)?;
    dir.write("figure.png", plot::figure_png(&input)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_the_extremes() {
        let mk = |k: usize, v: f64| Sample {
            t: k as f64,
            alpha_ref: 0.0,
            x: [v, 0.0, 0.0],
            u: -v,
            meas: [0.0; 3],
            d: [0.0; 3],
            d_end: [0.0; 3],
            d_hat: Some([v, 0.0, 0.0]),
        };
        let n = 100_000;
        let mut d = Decimator::new(n);
        for k in 0..n {
            // one spike in the middle
            d.record(&mk(k, if k == 54_321 { 50.0 } else { (k as f64 * 0.01).sin() }));
        }
        let run = d.into_run(crate::closed_loop::RunEnd {
            termination: crate::closed_loop::Termination::Completed,
            telemetry: Default::default(),
        });
        assert!(run.samples.len() <= 2 * BUCKETS);
        let max = run.samples.iter().map(|s| s.x[0]).fold(f64::MIN, f64::max);
        let min_u = run.samples.iter().map(|s| s.u).fold(f64::MAX, f64::min);
        assert_eq!((max, min_u), (50.0, -50.0));
        assert!(run.samples.windows(2).all(|w| w[0].t <= w[1].t));
        // a short run is kept whole
        let mut d = Decimator::new(10);
        for k in 0..10 {
            d.record(&mk(k, 1.0));
        }
        assert_eq!(d.samples.len(), 10);
    }
}
