//! `rpfc.verify` and `rpfc.worst_case`: the jobs of `rpfc verify` and `rpfc worst-case`
//! ([`rpfc_sim::jobs::verify`], [`rpfc_sim::jobs::worst_case`]), their files written by
//! the same library functions into a directory the library's policy permits.

#![allow(unused_imports)]
use super::*;

use rpfc_sim::jobs::campaign::vary::Vary;
use rpfc_sim::jobs::verify as sim_verify;
use rpfc_sim::jobs::worst_case::{self as sim_worst, Ended, Search};
use rpfc_sim::requirements::{self, Value};

fn threads_checked(threads: Option<usize>) -> PyResult<()> {
    match threads {
        Some(t) if !(1..=1024).contains(&t) => {
            Err(PyValueError::new_err(format!("threads = {t}: expected 1 to 1024 (or None: all cores)")))
        }
        _ => Ok(()),
    }
}

/// A value as Python: a float, `inf` for an unbounded margin, None when it cannot be
/// evaluated.
fn value_py(v: &Value) -> Option<f64> {
    match v {
        Value::Number(x) => Some(*x),
        Value::Unbounded => Some(f64::INFINITY),
        Value::Unavailable(_) => None,
    }
}

/// Verify a controller on a scenario against a requirements file, as `rpfc verify
/// REQUIREMENTS -s SCENARIO -c CONTROLLER [--out OUT]`. Returns the matrix: one dict per
/// row of matrix.csv (requirement, metric, bound, condition, value and margin_to_bound in
/// the bound's unit or None, pass, and note: why there is no value, or None). With `out`,
/// writes what the CLI writes (matrix.csv, summary.md, index.html, requirements.json,
/// cases/), all or nothing (`force=True` replaces an earlier rpfc output there; a
/// directory rpfc did not write is refused). A bad file raises ValueError with the CLI's
/// one line. `threads`: None is all cores; the matrix never depends on it. The GIL is
/// released.
#[pyfunction]
#[pyo3(signature = (requirements, scenario, controller = "pfc-ndo", out = None, threads = None, force = false))]
#[pyo3(text_signature = "(requirements, scenario, controller='pfc-ndo', out=None, threads=None, force=False)")]
pub(crate) fn verify<'py>(
    py: Python<'py>,
    requirements: PathBuf,
    scenario: Py<PyScenario>,
    controller: &str,
    out: Option<PathBuf>,
    threads: Option<usize>,
    force: bool,
) -> PyResult<Bound<'py, PyList>> {
    guard(|| {
        let kind = controller_kind(controller)?;
        threads_checked(threads)?;
        let sc = scenario.get().inner.clone();
        let v = py.detach(|| -> PyResult<sim_verify::Verification> {
            // the CLI's cmd_verify: read, parse, check every condition, then write
            let shown = output::shown(&requirements);
            let text = rpfc_sim::de::read_text(&requirements, 1 << 20)
                .map_err(|e| PyValueError::new_err(format!("requirements file {shown}: {e}")))?;
            let reqs = requirements::file::parse(&text)
                .map_err(|e| PyValueError::new_err(format!("requirements file {shown}: {e}")))?;
            sim_verify::plan_size(&reqs, &sc)
                .map_err(|e| PyValueError::new_err(format!("requirements file {shown}: {e}")))?;
            let staged = match &out {
                Some(dir) => Some(StagedDir::new(dir, output::OutputKind::Verify, force).map_err(output_error)?),
                None => None,
            };
            let exec = rpfc_sim::batch::Exec::threads(threads);
            let v = sim_verify::verify(&reqs, &sc, kind, &exec, &AtomicUsize::new(0)).map_err(batch_error)?;
            if let Some(staged) = staged {
                sim_verify::write_into(&v, &text, &staged).map_err(batch_error)?;
                staged.commit().map_err(output_error)?;
            }
            Ok(v)
        })?;
        let rows = PyList::empty(py);
        for row in &v.rows {
            let r = &v.requirements[row.requirement];
            let d = PyDict::new(py);
            d.set_item("requirement", &r.name)?;
            d.set_item("metric", r.metric.name())?;
            d.set_item("bound", r.bound.text())?;
            d.set_item("condition", &row.condition)?;
            d.set_item("value", row.cell.value)?;
            d.set_item("margin_to_bound", row.cell.margin_to_bound)?;
            d.set_item("pass", row.cell.pass)?;
            d.set_item("note", row.cell.note.as_deref())?;
            rows.append(d)?;
        }
        Ok(rows)
    })
}

fn point_dict<'py>(py: Python<'py>, f: &sim_worst::Found, i: usize) -> PyResult<Bound<'py, PyDict>> {
    let p = &f.history[i];
    let d = PyDict::new(py);
    let x = PyDict::new(py);
    for (dim, v) in f.dims.iter().zip(&p.x) {
        x.set_item(&dim.key, *v)?;
    }
    d.set_item("x", x)?;
    d.set_item("value", value_py(&p.value))?;
    d.set_item("note", if let Value::Unavailable(w) = &p.value { Some(w.as_str()) } else { None })?;
    d.set_item("phase", &p.phase)?;
    Ok(d)
}

/// Search the scenario's uncertainty box for the worst value of one metric, as `rpfc
/// worst-case -s SCENARIO -c CONTROLLER --metric METRIC [--out OUT]`: the worst corner,
/// then Nelder-Mead from it and from `starts` random points (docs/requirements.md).
/// `metric`: a margin (gm, pm, dm, ...; `at` its break point) or a run metric (iae,
/// offset, ...); `alpha`: the command level (a margin's operating point, default 0; a
/// run's step, default the scenario's reference), or `alpha_range=(lo, hi)` (deg) to
/// search the command level as a dimension of the box (key "alpha"); `vary`: more keys of the box,
/// "KEY=LO:HI" strings; `evaluations` and `time` (s) bound the search. Returns {"metric",
/// "unit", "worst", "worst_corner" (each {"x": {key: value}, "value", "note", "phase"};
/// value inf for an unbounded margin, None when it cannot be evaluated), "evaluations",
/// "ended" ("budget", "time" or "stopped")}. With `out`, writes what the CLI writes
/// (worst.toml, history.csv, summary.md, the line figure), all or nothing. Ctrl-C stops
/// the search: with `out`, the best point so far is written first, then KeyboardInterrupt
/// is raised. The GIL is released.
#[pyfunction]
#[pyo3(signature = (scenario, controller = "pfc-ndo", metric = "dm", at = None, alpha = None, vary = None, seed = 1, starts = 3, evaluations = 800, time = None, line_points = 41, threads = None, out = None, force = false, alpha_range = None))]
#[pyo3(
    text_signature = "(scenario, controller='pfc-ndo', metric='dm', at=None, alpha=None, vary=None, seed=1, starts=3, evaluations=800, time=None, line_points=41, threads=None, out=None, force=False, alpha_range=None)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn worst_case<'py>(
    py: Python<'py>,
    scenario: Py<PyScenario>,
    controller: &str,
    metric: &str,
    at: Option<&str>,
    alpha: Option<f64>,
    vary: Option<Vec<String>>,
    seed: u64,
    starts: usize,
    evaluations: usize,
    time: Option<f64>,
    line_points: usize,
    threads: Option<usize>,
    out: Option<PathBuf>,
    force: bool,
    alpha_range: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let kind = controller_kind(controller)?;
        threads_checked(threads)?;
        let metric = requirements::file::metric(metric, at, &|k| k.to_string())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let vary: Vec<Vary> = vary
            .unwrap_or_default()
            .iter()
            .map(|s| s.parse::<Vary>().map_err(|e| PyValueError::new_err(format!("vary: {e}"))))
            .collect::<PyResult<_>>()?;
        let search = Search {
            scenario: scenario.get().inner.clone(),
            controller: kind,
            metric,
            alpha,
            alpha_range: alpha_range.map(|(lo, hi)| [lo, hi]),
            vary,
            seed,
            starts,
            max_evaluations: evaluations,
            max_time: time,
            line_points,
        };
        search.validate().map_err(batch_error)?;
        search.dims().map_err(batch_error)?;
        let staged = match &out {
            Some(dir) => Some(StagedDir::new(dir, output::OutputKind::WorstCase, force).map_err(output_error)?),
            None => None,
        };
        let exec = rpfc_sim::batch::Exec::threads(threads);
        // the files are written on the worker, so that a stop still keeps the best so far
        let found = interruptible(py, |stop, progress| -> PyResult<sim_worst::Found> {
            let found = sim_worst::search(&search, &exec, progress, stop).map_err(batch_error)?;
            if let Some(staged) = staged {
                sim_worst::write_into(&found, &staged).map_err(batch_error)?;
                staged.commit().map_err(output_error)?;
            }
            Ok(found)
        })??;
        let d = PyDict::new(py);
        d.set_item("metric", found.search.metric.name())?;
        d.set_item("unit", found.search.metric.unit().name())?;
        d.set_item("worst", point_dict(py, &found, found.worst)?)?;
        d.set_item("worst_corner", point_dict(py, &found, found.worst_corner)?)?;
        d.set_item("evaluations", found.history.len())?;
        d.set_item(
            "ended",
            match found.ended {
                Ended::Budget => "budget",
                Ended::Time => "time",
                Ended::Stopped => "stopped",
            },
        )?;
        Ok(d)
    })
}
