//! `rpfc.run`, `rpfc.compare` and `Run`; `presets`, `controllers`.

#![allow(unused_imports)]
use super::*;

/// One controller flown on a scenario: the trace as columns and the metrics, by the CLI's
/// own job (`jobs::fly::fly_into`: the one run assembly, the finiteness check).
pub(crate) fn fly_columns(sc: &SimScenario, kind: ControllerKind, seed: u64) -> PyResult<(TraceColumns, Metrics)> {
    let mut cols = TraceColumns::with_capacity(sc.steps().min(1 << 20));
    let metrics = fly::fly_into(sc, kind, seed, &mut cols).map_err(report_error)?;
    Ok((cols, metrics))
}

/// One run: `trace` (a dict of 1-D float64 arrays named as trace.csv's columns, NaN where
/// the CSV is empty) and `metrics` (the metrics.json dict), with the scenario, controller
/// and seed that made it.
#[pyclass(module = "rpfc", name = "Run", frozen)]
pub(crate) struct PyRun {
    /// The scenario flown.
    #[pyo3(get)]
    pub(crate) scenario: Py<PyScenario>,
    /// The controller's name ("pfc", "pfc-ndo", "sdre", "iol-eso").
    #[pyo3(get)]
    pub(crate) controller: String,
    /// The noise seed.
    #[pyo3(get)]
    pub(crate) seed: u64,
    /// trace.csv as columns: t (s), alpha_ref, alpha (deg), q (deg/s), delta, u,
    /// alpha_meas (deg), q_meas (deg/s), delta_meas (deg), d1 (deg/s), d2 (deg/s^2),
    /// d3 (deg/s), d1_hat, d2_hat, d3_hat (NaN without an NDO): 1-D float64 arrays.
    #[pyo3(get)]
    pub(crate) trace: Py<PyDict>,
    /// metrics.json as a dict (IAE, offsets, effort, recovery, NDO error, divergence).
    #[pyo3(get)]
    pub(crate) metrics: Py<PyAny>,
}

pub(crate) fn make_run(
    py: Python<'_>,
    scenario: Py<PyScenario>,
    kind: ControllerKind,
    seed: u64,
    cols: TraceColumns,
    metrics: &Metrics,
) -> PyResult<PyRun> {
    let trace = PyDict::new(py);
    for (name, col) in columns::names().zip(cols.into_columns()) {
        trace.set_item(name, PyArray1::from_vec(py, col))?;
    }
    let metrics = json_loads(py, &output::trace::metrics_json(metrics))?.unbind();
    Ok(PyRun { scenario, controller: kind.name().to_string(), seed, trace: trace.unbind(), metrics })
}

#[pymethods]
impl PyRun {
    /// The trace as a pandas DataFrame (one column per trace.csv column). Needs pandas.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py
            .import("pandas")
            .map_err(|e| PyImportError::new_err(format!("Run.to_pandas needs pandas (pip install pandas): {e}")))?;
        pandas.call_method1("DataFrame", (self.trace.bind(py),))
    }

    /// Write the run as `rpfc run --out DIR` does (trace.csv, metrics.json, and with
    /// `plot=True` figure.svg / figure.png), all or nothing; `force=True` replaces an
    /// earlier rpfc output there (never a directory rpfc did not write). The run is flown
    /// again through the CLI's writer (runs are deterministic: the same numbers as
    /// `trace`). Returns the directory's absolute path.
    #[pyo3(signature = (dir, force = false, plot = false))]
    fn save(&self, py: Python<'_>, dir: PathBuf, force: bool, plot: bool) -> PyResult<String> {
        guard(|| {
            let sc = &self.scenario.get().inner;
            let kind = controller_kind(&self.controller)?;
            let seed = self.seed;
            let committed = py.detach(|| -> PyResult<output::Committed> {
                let staged = StagedDir::new(&dir, output::OutputKind::Run, force).map_err(output_error)?;
                fly::run_into(Some(&staged), sc, kind, seed, plot).map_err(report_error)?;
                staged.commit().map_err(output_error)
            })?;
            if let Some(kept) = committed.kept {
                let msg = format!(
                    "the previous output held a file rpfc did not write; it was kept as {}",
                    output::shown(&kept)
                );
                py.import("warnings")?.call_method1("warn", (msg,))?;
            }
            Ok(committed.path.display().to_string())
        })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let m = self.metrics.bind(py);
        Ok(format!(
            "Run({:?}, {:?}, seed {}: IAE {} deg s, {})",
            self.scenario.get().inner.name,
            self.controller,
            self.seed,
            m.get_item("iae")?,
            m.get_item("termination")?
        ))
    }
}

/// The built-in preset names: "nominal", "fig2" ... "fig7", "climb".
#[pyfunction]
pub(crate) fn presets() -> Vec<&'static str> {
    sim_presets::names()
}

/// The controller names, in the paper's order: "pfc", "pfc-ndo", "sdre", "iol-eso".
#[pyfunction]
pub(crate) fn controllers() -> Vec<&'static str> {
    ControllerKind::ALL.iter().map(|k| k.name()).collect()
}

/// Fly one controller on a scenario, as `rpfc run`: returns a Run (trace arrays and the
/// metrics.json dict, equal to the CLI's files to the last digit). `seed`: the noise
/// seed (None: the scenario's, 1 for every preset). The GIL is released while it flies.
#[pyfunction]
#[pyo3(signature = (scenario, controller = "pfc-ndo", seed = None))]
pub(crate) fn run(py: Python<'_>, scenario: Py<PyScenario>, controller: &str, seed: Option<u64>) -> PyResult<PyRun> {
    guard(|| {
        let kind = controller_kind(controller)?;
        let sc = &scenario.get().inner;
        let seed = seed.unwrap_or(sc.seed);
        let (cols, metrics) = py.detach(|| fly_columns(sc, kind, seed))?;
        make_run(py, scenario.clone_ref(py), kind, seed, cols, &metrics)
    })
}

/// Fly several controllers on the same scenario and noise sequence, as `rpfc compare`:
/// a dict controller name -> Run, in the order given (None: all four). The GIL is
/// released while they fly.
#[pyfunction]
#[pyo3(signature = (scenario, controllers = None, seed = None))]
pub(crate) fn compare<'py>(
    py: Python<'py>,
    scenario: Py<PyScenario>,
    controllers: Option<Vec<String>>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let kinds = controller_kinds(controllers)?;
        let sc = &scenario.get().inner;
        let seed = seed.unwrap_or(sc.seed);
        let flown = py.detach(|| kinds.iter().map(|&k| fly_columns(sc, k, seed)).collect::<PyResult<Vec<_>>>())?;
        let out = PyDict::new(py);
        for (&kind, (cols, metrics)) in kinds.iter().zip(flown) {
            out.set_item(kind.name(), make_run(py, scenario.clone_ref(py), kind, seed, cols, &metrics)?)?;
        }
        Ok(out)
    })
}
