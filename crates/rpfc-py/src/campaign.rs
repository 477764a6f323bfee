//! `rpfc.campaign` (interruptible), `Campaign`, and `rpfc.reproduce`.

#![allow(unused_imports)]
use super::*;

/// Run `job` on a worker thread while this thread, without the GIL, waits and checks
/// for signals every 20 ms: on one (Ctrl-C: `KeyboardInterrupt`), `stop` is set, the
/// worker is joined (it stops within about one run) and the signal's exception returned.
/// A panic on the worker is a `RuntimeError`.
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    job: impl FnOnce(&AtomicBool, &AtomicUsize) -> T + Send,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let progress = AtomicUsize::new(0);
    std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let (stop, progress) = (&stop, &progress);
        let worker = s.spawn(move || {
            let out = job(stop, progress);
            let _ = tx.send(());
            out
        });
        let mut rx = rx;
        loop {
            let (waited, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(20)), rx));
            rx = back;
            match waited {
                // done, or the worker panicked (the sender dropped): join it
                Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(signal) = py.check_signals() {
                        stop.store(true, Ordering::Relaxed);
                        let _ = py.detach(|| worker.join());
                        return Err(signal);
                    }
                }
            }
        }
        py.detach(|| worker.join()).map_err(panic_error)
    })
}

// ---------------------------------------------------------------------------------------
// campaigns

/// A finished campaign: `runs` (runs.csv's columns: one entry per run and controller)
/// and `summary` (the summary.json dict: rates, percentiles, worst runs per
/// controller).
#[pyclass(module = "rpfc", name = "Campaign", frozen)]
pub(crate) struct PyCampaign {
    /// runs.csv as columns: run (int64), signs and controller (str arrays), the sampled
    /// f1 b1 f2 b2 tau d1 d2 d3, iae ise rms_error max_abs_error max_abs_offset max_abs_u
    /// u_total_variation u_at_limit_fraction recovery_time (float64, NaN where runs.csv is
    /// empty), diverged (bool), diverged_at (float64, NaN when not diverged), trim_feasible (bool), limit_cycle (bool),
    /// limit_cycle_signal (str, empty without one), limit_cycle_frequency / _amplitude / _start / _end
    /// (float64, NaN without one).
    #[pyo3(get)]
    pub(crate) runs: Py<PyDict>,
    /// summary.json as a dict.
    #[pyo3(get)]
    pub(crate) summary: Py<PyAny>,
    /// The scenario (its uncertainties and disturbances are the bounds).
    #[pyo3(get)]
    pub(crate) scenario: Py<PyScenario>,
    /// The campaign seed.
    #[pyo3(get)]
    pub(crate) seed: u64,
    /// The controllers, in the order run.
    #[pyo3(get)]
    pub(crate) controllers: Vec<String>,
}

#[pymethods]
impl PyCampaign {
    /// Rows (runs x controllers).
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.runs.bind(py).get_item("run")?.map_or(Ok(0), |a| a.len())
    }

    /// runs as a pandas DataFrame. Needs pandas.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py.import("pandas").map_err(|e| {
            PyImportError::new_err(format!("Campaign.to_pandas needs pandas (pip install pandas): {e}"))
        })?;
        pandas.call_method1("DataFrame", (self.runs.bind(py),))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Campaign({:?}, seed {}, {} rows, controllers {})",
            self.scenario.get().inner.name,
            self.seed,
            self.__len__(py)?,
            self.controllers.join(",")
        ))
    }
}

pub(crate) fn runs_columns<'py>(py: Python<'py>, rows: &[RunRecord]) -> PyResult<Bound<'py, PyDict>> {
    let np = py.import("numpy")?;
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let f = |get: &dyn Fn(&RunRecord) -> f64| -> Bound<'py, PyAny> {
        PyArray1::from_vec(py, rows.iter().map(get).collect()).into_any()
    };
    let strs = |get: &dyn Fn(&RunRecord) -> String| -> PyResult<Bound<'py, PyAny>> {
        np.call_method1("array", (rows.iter().map(get).collect::<Vec<_>>(), "U"))
    };
    let mut cols: Vec<(&str, Bound<'py, PyAny>)> = vec![
        ("run", PyArray1::from_vec(py, rows.iter().map(|r| r.run as i64).collect()).into_any()),
        ("signs", strs(&|r| r.signs.clone())?),
        ("controller", strs(&|r| r.controller.name().to_string())?),
    ];
    for (j, name) in rpfc_sim::jobs::campaign::sampling::PARAMS.iter().enumerate() {
        cols.push((name, f(&|r| r.params[j])));
    }
    cols.extend([
        ("iae", f(&|r| r.iae)),
        ("ise", f(&|r| r.ise)),
        ("rms_error", f(&|r| r.rms_error)),
        ("max_abs_error", f(&|r| r.max_abs_error)),
        ("max_abs_offset", f(&|r| nan(r.max_abs_offset))),
        ("max_abs_u", f(&|r| r.max_abs_u)),
        ("u_total_variation", f(&|r| r.u_total_variation)),
        ("u_at_limit_fraction", f(&|r| r.u_at_limit_fraction)),
        ("recovery_time", f(&|r| nan(r.recovery_time))),
        ("diverged", PyArray1::from_vec(py, rows.iter().map(|r| r.diverged).collect()).into_any()),
        ("diverged_at", f(&|r| nan(r.diverged_at))),
        ("trim_feasible", PyArray1::from_vec(py, rows.iter().map(|r| r.trim_feasible).collect()).into_any()),
        ("limit_cycle", PyArray1::from_vec(py, rows.iter().map(|r| r.limit_cycle.is_some()).collect()).into_any()),
        ("limit_cycle_signal", strs(&|r| r.limit_cycle.as_ref().map_or("", |c| c.signal.name()).to_string())?),
        ("limit_cycle_frequency", f(&|r| nan(r.limit_cycle.as_ref().map(|c| c.frequency)))),
        ("limit_cycle_amplitude", f(&|r| nan(r.limit_cycle.as_ref().map(|c| c.amplitude)))),
        ("limit_cycle_start", f(&|r| nan(r.limit_cycle.as_ref().map(|c| c.start)))),
        ("limit_cycle_end", f(&|r| nan(r.limit_cycle.as_ref().map(|c| c.end)))),
    ]);
    // the names are runs.csv's header, in its order
    let names: Vec<&str> = cols.iter().map(|c| c.0).collect();
    if names != rpfc_sim::jobs::campaign::records::RUNS_HEADER.split(',').collect::<Vec<_>>() {
        return Err(PyRuntimeError::new_err(format!("internal error: runs columns {names:?} are not runs.csv's")));
    }
    let d = PyDict::new(py);
    for (name, col) in cols {
        d.set_item(name, col)?;
    }
    Ok(d)
}

/// A robustness campaign, as `rpfc campaign`: Monte Carlo over the scenario's uncertainty
/// box (`samples` runs, uniform or "normal" = truncated normal), or with `corners=True`
/// its 256 corners and centre: one of the two is required, as `--samples` or `--corners`
/// is for the CLI. Every run flies every controller (None: all
/// four) with the same noise. `seed`: None is the scenario's seed. `threads`: worker
/// threads (None: all cores); results never depend on it. `equal_noise`: give IOL + ESO
/// the others' noise. The GIL is released; Ctrl-C stops it (KeyboardInterrupt) within
/// about one run.
#[pyfunction]
#[pyo3(signature = (scenario, samples = None, corners = false, seed = None, controllers = None, threads = None, distribution = "uniform", equal_noise = false))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn campaign(
    py: Python<'_>,
    scenario: Py<PyScenario>,
    samples: Option<usize>,
    corners: bool,
    seed: Option<u64>,
    controllers: Option<Vec<String>>,
    threads: Option<usize>,
    distribution: &str,
    equal_noise: bool,
) -> PyResult<PyCampaign> {
    guard(|| {
        let kinds = controller_kinds(controllers)?;
        let distribution = match distribution {
            "uniform" => Distribution::Uniform,
            "normal" => Distribution::TruncatedNormal,
            other => {
                return Err(PyValueError::new_err(format!(
                    "distribution = {other:?}: expected \"uniform\" or \"normal\""
                )))
            }
        };
        // the CLI's rule (one library function): samples or corners, exactly one
        let mode = Mode::chosen(samples, corners, distribution).map_err(|e| match e {
            ModeChoice::Neither => PyValueError::new_err(
                "samples = None: give samples=N (N Monte Carlo samples, e.g. 1000) or corners=True (the 257 corners and centre)",
            ),
            ModeChoice::Both => PyValueError::new_err("samples: not with corners=True (257 runs)"),
        })?;
        if let Some(t) = threads {
            if !(1..=1024).contains(&t) {
                return Err(PyValueError::new_err(format!("threads = {t}: expected 1 to 1024 (or None: all cores)")));
            }
        }
        let mut sc = scenario.get().inner.clone();
        if equal_noise {
            sc.noise.iol_eso_alpha = None;
        }
        let c = SimCampaign {
            seed: seed.unwrap_or(sc.seed),
            scenario: sc,
            mode,
            controllers: kinds.clone(),
            shard: None,
            equal_noise,
            vary: Vec::new(),
        };
        c.validate().map_err(batch_error)?;
        let exec = rpfc_sim::batch::Exec::threads(threads);
        let records = interruptible(py, |stop, progress| c.run_until(&exec, progress, stop))?.map_err(batch_error)?;
        // a stop without a signal cannot happen (only a signal sets it)
        let records = records.ok_or_else(|| PyRuntimeError::new_err("campaign stopped"))?;
        let summary = rpfc_sim::jobs::campaign::stats::summarize(&c.manifest(), &records);
        Ok(PyCampaign {
            runs: runs_columns(py, &records)?.unbind(),
            summary: json_loads(py, &rpfc_sim::jobs::campaign::stats::summary_json(&summary))?.unbind(),
            scenario: scenario.clone_ref(py),
            seed: c.seed,
            controllers: kinds.iter().map(|k| k.name().to_string()).collect(),
        })
    })
}

// ---------------------------------------------------------------------------------------
// reproduce

/// Reproduce the paper's Section 4, as `rpfc reproduce --out OUT`: fig2 ... fig7 with
/// all four controllers, figures, tables, claims.md, the verification of the four
/// controllers on fig2 against `requirements` (a requirements file's path; None: the
/// shipped examples/requirements/classical.toml), index.html, all or nothing (an
/// earlier rpfc report in OUT is replaced, as by the CLI; any other rpfc output there only
/// with `force=True`; a directory rpfc did not write is refused: the library's one policy,
/// `rpfc_sim::output::permit`).
/// `seed`: None is each preset's. Returns {"out": path, "passed": bool, "claims": [...]}
/// (each claim: id, statement, criterion, pass). The GIL is released.
#[pyfunction]
#[pyo3(signature = (out = PathBuf::from("report"), seed = None, force = false, requirements = None))]
#[pyo3(text_signature = "(out='report', seed=None, force=False, requirements=None)")]
pub(crate) fn reproduce<'py>(
    py: Python<'py>,
    out: PathBuf,
    seed: Option<u64>,
    force: bool,
    requirements: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    use rpfc_sim::jobs::reproduce::verification;
    guard(|| {
        let (path, claims) = py.detach(|| -> PyResult<_> {
            // the CLI's cmd_reproduce
            let reqs = match &requirements {
                None => verification::Requirements::classical(),
                Some(p) => verification::Requirements::read(p),
            }
            .map_err(report_error)?;
            reqs.plan_size().map_err(report_error)?;
            let staged = StagedDir::new(&out, output::OutputKind::Reproduce, force).map_err(output_error)?;
            let results = sim_reproduce::run_paper(seed).map_err(report_error)?;
            let verified = verification::run(reqs, &rpfc_sim::batch::Exec::threads(None), &AtomicUsize::new(0))
                .map_err(report_error)?;
            let provenance = html::Provenance::capture(seed);
            let claims =
                sim_reproduce::write_report(&staged, &results, &verified, &provenance).map_err(report_error)?;
            let committed = staged.commit().map_err(output_error)?;
            Ok((committed.path, claims))
        })?;
        let d = PyDict::new(py);
        d.set_item("out", path.display().to_string())?;
        d.set_item("passed", claims.iter().all(|c| c.pass()))?;
        let list = PyList::empty(py);
        for c in &claims {
            let item = PyDict::new(py);
            item.set_item("id", c.id)?;
            item.set_item("statement", c.statement)?;
            item.set_item("criterion", c.criterion)?;
            item.set_item("pass", c.pass())?;
            list.append(item)?;
        }
        d.set_item("claims", list)?;
        Ok(d)
    })
}
