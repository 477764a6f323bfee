//! `rpfc` for Python: the native module `rpfc._rpfc` (re-exported by the `rpfc` package).
//!
//! A front end with no logic of its own: every function goes through `rpfc-sim`'s library
//! API, as the CLI does (`closed_loop::simulate_into` with the online metrics,
//! `report::fly::run_into` for `Run.save`, `Campaign::run_until` for campaigns,
//! `report::reproduce` for `reproduce`). What is here converts: Python values to
//! scenarios and settings, results to NumPy arrays and dicts (`metrics.json` and
//! `summary.json` are parsed by Python's `json`, so the dicts hold exactly the files'
//! numbers), Rust errors to Python exceptions.
//!
//! Rules kept by every entry point: no panic crosses into Python (each body runs under
//! [`guard`]: a panic is a `RuntimeError`); simulations run with the GIL released
//! (`Python::detach`); campaigns run on a worker thread while the calling thread polls
//! for signals, so Ctrl-C stops them within about one run (`KeyboardInterrupt`).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyFileExistsError, PyImportError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use rpfc_sim::batch::BatchError;
use rpfc_sim::campaign::{self as sim_campaign, Campaign as SimCampaign, Distribution, Mode, RunRecord};
use rpfc_sim::closed_loop::simulate_into;
use rpfc_sim::controllers::{AnyController, ControllerKind};
use rpfc_sim::metrics::{Metrics, Online};
use rpfc_sim::output::{self, OutputError, StagedDir};
use rpfc_sim::report::columns::{self, TraceColumns};
use rpfc_sim::report::{fly, html, reproduce as sim_reproduce, reproduce::ReportError};
use rpfc_sim::rpfc_core::control::ParamError;
use rpfc_sim::rpfc_core::{Controller as _, Measurement};
use rpfc_sim::scenario::{presets as sim_presets, replace, Scenario as SimScenario, ScenarioError as SimScenarioError};
use rpfc_sim::sensor::NoiseStream;

pyo3::create_exception!(
    rpfc,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be loaded or validated, or a bad scenario key. A ValueError; the message is the CLI's one line, naming the file and field (e.g. `scenario fig4: noise.alpha = -1: expected a number in [0, 10] deg`)."
);

// ---------------------------------------------------------------------------------------
// errors and the panic guard

/// Run `f`; a panic in it becomes a `RuntimeError` instead of crossing into Python.
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| Err(panic_error(payload)))
}

/// The `RuntimeError` for a caught panic's payload.
fn panic_error(payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let msg = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into());
    PyRuntimeError::new_err(format!("internal error in rpfc (a bug, please report it): {msg}"))
}

fn scenario_error(e: SimScenarioError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

fn param_error(e: ParamError) -> PyErr {
    ScenarioError::new_err(format!("controller parameters: {e}"))
}

fn output_error(e: OutputError) -> PyErr {
    match e {
        // the CLI's message names its flag; here the argument is `force`
        OutputError::NotEmpty(dir) => PyFileExistsError::new_err(format!(
            "output directory {dir} holds an earlier rpfc output (force=True replaces it)"
        )),
        other => PyOSError::new_err(other.to_string()),
    }
}

fn report_error(e: ReportError) -> PyErr {
    match e {
        ReportError::Scenario(e) => scenario_error(e),
        ReportError::Param(e) => param_error(e),
        ReportError::Output(e) => output_error(e),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

fn batch_error(e: BatchError) -> PyErr {
    match e {
        BatchError::Invalid { .. } => PyValueError::new_err(e.to_string()),
        BatchError::Param(e) => param_error(e),
        BatchError::Output(e) => output_error(e),
        BatchError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

fn controller_kind(name: &str) -> PyResult<ControllerKind> {
    name.parse().map_err(|e: rpfc_sim::controllers::UnknownController| PyValueError::new_err(e.to_string()))
}

/// The controllers named (`None`: all four), in the order given, each once (as the CLI).
fn controller_kinds(names: Option<Vec<String>>) -> PyResult<Vec<ControllerKind>> {
    let Some(names) = names else { return Ok(ControllerKind::ALL.to_vec()) };
    let mut out: Vec<ControllerKind> = Vec::with_capacity(names.len());
    for n in &names {
        let k = controller_kind(n)?;
        if !out.contains(&k) {
            out.push(k);
        }
    }
    if out.is_empty() {
        return Err(PyValueError::new_err(format!(
            "controllers: give at least one of {}",
            ControllerKind::valid_names()
        )));
    }
    Ok(out)
}

/// `json.loads(text)`.
fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

// ---------------------------------------------------------------------------------------
// Python values <-> TOML values (scenario keys)

fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let bad = |what: &str| {
        ScenarioError::new_err(format!(
            "{key}: a {what} is not a scenario value (expected a number, bool, str, list or dict)"
        ))
    };
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| ScenarioError::new_err(format!("{key}: the integer {v} does not fit in 64 bits")));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, item) in d.iter() {
            let k: String = k.extract().map_err(|_| bad("dict with a key that is not a str"))?;
            if !item.is_none() {
                t.insert(k.clone(), to_toml(&item, &format!("{key}.{k}"))?);
            }
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.extract()?;
        return items
            .iter()
            .enumerate()
            .map(|(i, item)| to_toml(item, &format!("{key}[{i}]")))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    // NumPy scalars and arrays
    if v.hasattr("tolist")? {
        let plain = v.call_method0("tolist")?;
        if !plain.is(v) {
            return to_toml(&plain, key);
        }
    }
    Err(bad(&v.get_type().name()?.to_string()))
}

fn from_toml<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let items = a.iter().map(|x| from_toml(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, from_toml(py, x)?)?;
            }
            d.into_any()
        }
    })
}

// ---------------------------------------------------------------------------------------
// Scenario

/// A validated scenario: everything one simulation needs (timing, reference, airframe,
/// uncertainties, disturbances, noise, servo limits, controller settings, metric windows).
///
/// Immutable: `replace` returns a new scenario. Make one with `Scenario.preset("fig4")`,
/// `Scenario.from_toml(text)` or `Scenario.from_file(path)`; the keys, units and ranges
/// are those of the scenario TOML files (see the README, `rpfc scenarios show fig4`).
#[pyclass(module = "rpfc", name = "Scenario", frozen)]
struct PyScenario {
    inner: SimScenario,
}

impl PyScenario {
    fn wrap(inner: SimScenario) -> Self {
        Self { inner }
    }
}

#[pymethods]
impl PyScenario {
    /// A built-in preset by name (`rpfc.presets()`: "nominal", "fig2" ... "fig7"),
    /// the same text as `scenarios/<name>.toml`. Raises ScenarioError for another name.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        guard(|| {
            let text = sim_presets::get(name).ok_or_else(|| {
                scenario_error(SimScenarioError::Unknown {
                    name: name.to_string(),
                    available: sim_presets::names().join(", "),
                })
            })?;
            SimScenario::from_toml(text, name, name).map(Self::wrap).map_err(scenario_error)
        })
    }

    /// Parse and validate scenario TOML text; `name` is used when the text has no
    /// `name` key. Raises ScenarioError with the line, column and field.
    #[staticmethod]
    #[pyo3(signature = (text, name = "scenario"))]
    fn from_toml(text: &str, name: &str) -> PyResult<Self> {
        guard(|| SimScenario::from_toml(text, "<toml>", name).map(Self::wrap).map_err(scenario_error))
    }

    /// Load and validate a scenario TOML file (always a file, never a preset name; the
    /// name defaults to the file's stem). Files over 16 MiB are refused unread.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            let spec = path
                .to_str()
                .ok_or_else(|| ScenarioError::new_err(format!("{}: the path is not UTF-8", path.display())))?;
            // a bare name would be looked up as a preset first (rpfc_sim's rule for
            // `--scenario`): `./` makes it a file
            let explicit = spec.contains(std::path::is_separator) || spec.ends_with(".toml");
            let spec = if explicit { spec.to_string() } else { format!("./{spec}") };
            // a missing file is an I/O error here (`load` would say "not a preset")
            if let Err(e) = std::fs::metadata(&spec) {
                return Err(scenario_error(SimScenarioError::Io { path: spec, message: e.to_string() }));
            }
            SimScenario::load(&spec).map(Self::wrap).map_err(scenario_error)
        })
    }

    /// The scenario as TOML (the validated file with every default filled in):
    /// `Scenario.from_toml(s.to_toml())` is `s` again.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// The scenario as a dict of the TOML's tables and keys (what `to_toml` writes).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let v = toml::Value::try_from(&self.inner.file)
                .map_err(|e| PyRuntimeError::new_err(format!("scenario as a table: {e}")))?;
            from_toml(py, &v)
        })
    }

    /// A new scenario with the dotted keys replaced, validated like a file: the keys are
    /// the TOML's (`**{"uncertainty.f1": 0.2, "noise.alpha": 0.0}`, `duration=4.0`). A
    /// dict replaces a whole table (`reference={"kind": "step", "final": 5.0}`); None
    /// removes a key (its default, e.g. `**{"noise.iol_eso_alpha": None}` gives IOL + ESO
    /// the same noise as the others). Raises ScenarioError naming the key.
    #[pyo3(signature = (**changes))]
    fn replace(&self, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        guard(|| {
            let mut list: Vec<replace::Change> = Vec::new();
            if let Some(changes) = changes {
                for (k, v) in changes.iter() {
                    let key: String = k.extract()?;
                    let value = if v.is_none() { None } else { Some(to_toml(&v, &key)?) };
                    list.push((key, value));
                }
            }
            replace::replace(&self.inner, &list).map(Self::wrap).map_err(scenario_error)
        })
    }

    /// The command alpha_c(t) (deg) at time `t` (s): the scenario's reference signal.
    fn reference(&self, t: f64) -> f64 {
        rpfc_sim::rpfc_core::Reference::value(&self.inner.reference, t)
    }

    /// Name (the preset, the file's stem, or its `name` key).
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// One line on what the scenario is.
    #[getter]
    fn description(&self) -> &str {
        &self.inner.description
    }

    /// Simulated time (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration
    }

    /// Control period Ts (s).
    #[getter]
    fn control_period(&self) -> f64 {
        self.inner.control_period
    }

    /// RK4 integration step of the truth plant (s).
    #[getter]
    fn integration_step(&self) -> f64 {
        self.inner.integration_step
    }

    /// The scenario's noise seed (the default seed of `run`, `compare`, `campaign`).
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// The number of control periods simulated (rows of a complete trace).
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyScenario>().is_ok_and(|o| o.get().inner == self.inner)
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?}: {})", self.inner.name, output::escape_controls(&self.inner.description))
    }

    /// Pickling: the TOML text and the name.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, String))> {
        let me = slf.get();
        Ok((slf.get_type().getattr("from_toml")?, (me.inner.to_toml(), me.inner.name.clone())))
    }
}

// ---------------------------------------------------------------------------------------
// runs

/// One controller flown on a scenario: the trace as columns and the metrics. The same
/// loop as `rpfc run` (`report::fly`): noise stream `(seed, noise.stream)`, the
/// controller's noise, the online metrics, the finiteness check before anything is shown.
fn fly_columns(sc: &SimScenario, kind: ControllerKind, seed: u64) -> PyResult<(TraceColumns, Metrics)> {
    let mut controller = kind.build(sc).map_err(param_error)?;
    let mut noise = NoiseStream::new(seed, sc.noise.stream);
    let plant = sc.plant();
    let mut online = Online::new(sc);
    let mut cols = TraceColumns::with_capacity(sc.steps().min(1 << 20));
    let end = simulate_into(sc, &plant, &mut controller, kind.noise_std(sc), &mut noise, &mut (&mut online, &mut cols));
    let metrics = online.finish(kind.name(), seed, &end);
    if !metrics.is_finite() {
        return Err(report_error(ReportError::NonFinite(format!("{} / {}", sc.name, kind.name()))));
    }
    Ok((cols, metrics))
}

/// One run: `trace` (a dict of 1-D float64 arrays named as trace.csv's columns, NaN where
/// the CSV is empty) and `metrics` (the metrics.json dict), with the scenario, controller
/// and seed that made it.
#[pyclass(module = "rpfc", name = "Run", frozen)]
struct PyRun {
    /// The scenario flown.
    #[pyo3(get)]
    scenario: Py<PyScenario>,
    /// The controller's name ("pfc", "pfc-ndo", "sdre", "iol-eso").
    #[pyo3(get)]
    controller: String,
    /// The noise seed.
    #[pyo3(get)]
    seed: u64,
    /// trace.csv as columns: t (s), alpha_ref, alpha (deg), q (deg/s), delta, u,
    /// alpha_meas (deg), q_meas (deg/s), delta_meas (deg), d1 (deg/s), d2 (deg/s^2),
    /// d3 (deg/s), d1_hat, d2_hat, d3_hat (NaN without an NDO): 1-D float64 arrays.
    #[pyo3(get)]
    trace: Py<PyDict>,
    /// metrics.json as a dict (IAE, offsets, effort, recovery, NDO error, divergence).
    #[pyo3(get)]
    metrics: Py<PyAny>,
}

fn make_run(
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
    let metrics = json_loads(py, &output::metrics_json(metrics))?.unbind();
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
                let staged = StagedDir::new(&dir, force).map_err(output_error)?;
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

/// The built-in preset names: "nominal", "fig2" ... "fig7".
#[pyfunction]
fn presets() -> Vec<&'static str> {
    sim_presets::names()
}

/// The controller names, in the paper's order: "pfc", "pfc-ndo", "sdre", "iol-eso".
#[pyfunction]
fn controllers() -> Vec<&'static str> {
    ControllerKind::ALL.iter().map(|k| k.name()).collect()
}

/// Fly one controller on a scenario, as `rpfc run`: returns a Run (trace arrays and the
/// metrics.json dict, equal to the CLI's files to the last digit). `seed`: the noise
/// seed (None: the scenario's, 1 for every preset). The GIL is released while it flies.
#[pyfunction]
#[pyo3(signature = (scenario, controller = "pfc-ndo", seed = None))]
fn run(py: Python<'_>, scenario: Py<PyScenario>, controller: &str, seed: Option<u64>) -> PyResult<PyRun> {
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
fn compare<'py>(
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

// ---------------------------------------------------------------------------------------
// interruptible work on a worker thread

/// Run `job` on a worker thread while this thread, without the GIL, waits and checks
/// for signals every 20 ms: on one (Ctrl-C: `KeyboardInterrupt`), `stop` is set, the
/// worker is joined (it stops within about one run) and the signal's exception returned.
/// A panic on the worker is a `RuntimeError`.
fn interruptible<T: Send>(py: Python<'_>, job: impl FnOnce(&AtomicBool, &AtomicUsize) -> T + Send) -> PyResult<T> {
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
struct PyCampaign {
    /// runs.csv as columns: run (int64), signs and controller (str arrays), the sampled
    /// f1 b1 f2 b2 tau d1 d2 d3, iae ise rms_error max_abs_error max_abs_offset max_abs_u
    /// u_total_variation u_at_limit_fraction recovery_time (float64, NaN where runs.csv is
    /// empty), diverged (bool), diverged_at (float64, NaN when not diverged).
    #[pyo3(get)]
    runs: Py<PyDict>,
    /// summary.json as a dict.
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// The scenario (its uncertainties and disturbances are the bounds).
    #[pyo3(get)]
    scenario: Py<PyScenario>,
    /// The campaign seed.
    #[pyo3(get)]
    seed: u64,
    /// The controllers, in the order run.
    #[pyo3(get)]
    controllers: Vec<String>,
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

fn runs_columns<'py>(py: Python<'py>, rows: &[RunRecord]) -> PyResult<Bound<'py, PyDict>> {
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
    for (j, name) in sim_campaign::PARAMS.iter().enumerate() {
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
    ]);
    // the names are runs.csv's header, in its order
    let names: Vec<&str> = cols.iter().map(|c| c.0).collect();
    if names != sim_campaign::RUNS_HEADER.split(',').collect::<Vec<_>>() {
        return Err(PyRuntimeError::new_err(format!("internal error: runs columns {names:?} are not runs.csv's")));
    }
    let d = PyDict::new(py);
    for (name, col) in cols {
        d.set_item(name, col)?;
    }
    Ok(d)
}

/// A robustness campaign, as `rpfc campaign`: Monte Carlo over the scenario's uncertainty
/// box (`samples` runs, default 1000, uniform or "normal" = truncated normal), or with
/// `corners=True` its 256 corners and centre. Every run flies every controller (None: all
/// four) with the same noise. `seed`: None is the scenario's seed. `threads`: worker
/// threads (None: all cores); results never depend on it. `equal_noise`: give IOL + ESO
/// the others' noise. The GIL is released; Ctrl-C stops it (KeyboardInterrupt) within
/// about one run.
#[pyfunction]
#[pyo3(signature = (scenario, samples = None, corners = false, seed = None, controllers = None, threads = None, distribution = "uniform", equal_noise = false))]
#[allow(clippy::too_many_arguments)]
fn campaign(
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
        let mode = match (corners, samples) {
            (true, Some(_)) => return Err(PyValueError::new_err("samples: not with corners=True (257 runs)")),
            (true, None) => Mode::Corners,
            (false, n) => Mode::MonteCarlo { samples: n.unwrap_or(1000), distribution },
        };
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
        };
        c.validate().map_err(batch_error)?;
        let exec = sim_campaign::Exec::threads(threads);
        let records = interruptible(py, |stop, progress| c.run_until(&exec, progress, stop))?.map_err(batch_error)?;
        // a stop without a signal cannot happen (only a signal sets it)
        let records = records.ok_or_else(|| PyRuntimeError::new_err("campaign stopped"))?;
        let summary = sim_campaign::summarize(&c.manifest(), &records);
        Ok(PyCampaign {
            runs: runs_columns(py, &records)?.unbind(),
            summary: json_loads(py, &sim_campaign::summary_json(&summary))?.unbind(),
            scenario: scenario.clone_ref(py),
            seed: c.seed,
            controllers: kinds.iter().map(|k| k.name().to_string()).collect(),
        })
    })
}

// ---------------------------------------------------------------------------------------
// reproduce

/// Reproduce the paper's Section 4, as `rpfc reproduce --out OUT`: fig2 ... fig7 with
/// all four controllers, figures, tables, claims.md, index.html, all or nothing (an
/// earlier rpfc report in OUT is replaced; a directory rpfc did not write is refused).
/// `seed`: None is each preset's. Returns {"out": path, "passed": bool, "claims": [...]}
/// (each claim: id, statement, criterion, pass). The GIL is released.
#[pyfunction]
#[pyo3(signature = (out = PathBuf::from("report"), seed = None))]
#[pyo3(text_signature = "(out='report', seed=None)")]
fn reproduce<'py>(py: Python<'py>, out: PathBuf, seed: Option<u64>) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let (path, claims) = py.detach(|| -> PyResult<_> {
            // the CLI's cmd_reproduce
            let staged = StagedDir::new(&out, true).map_err(output_error)?;
            let results = sim_reproduce::run_paper(seed).map_err(report_error)?;
            let provenance = html::Provenance::capture(seed);
            let claims = sim_reproduce::write_report(&staged, &results, &provenance).map_err(report_error)?;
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

// ---------------------------------------------------------------------------------------
// margins

/// The stability margins of one operating point, as `rpfc margins --controller C --alpha A`:
/// `margins` (the margins.json dict: trim, stability, closed-loop poles, gain / phase /
/// delay / disk margins, every crossing), `loop` (the linearized loop L(z) broken at the
/// plant input, `(a, b, c, d, dt)` NumPy arrays: `control.ss(*m.loop)`, closed loop
/// `control.feedback(L, 1)`; None when the trim is infeasible) and `states` (the loop's
/// states as (name, unit)).
#[pyclass(module = "rpfc", name = "Margins", frozen)]
struct PyMargins {
    /// margins.json as a dict.
    #[pyo3(get)]
    margins: Py<PyAny>,
    /// `(a, b, c, d, dt)`: L(z) = c (zI - a)^-1 b + d, input the plant input (deg),
    /// output minus the command (deg), sample time dt (s); None without an operating point.
    #[pyo3(get, name = "loop")]
    loop_: Option<Py<PyTuple>>,
    /// The states of `loop`, in order: (name, unit).
    #[pyo3(get)]
    states: Vec<(String, String)>,
    analysis: rpfc_sim::analysis::Analysis,
    report: rpfc_sim::analysis::Margins,
    scenario: Py<PyScenario>,
}

fn analysis_error(e: rpfc_sim::analysis::AnalysisError) -> PyErr {
    match e {
        rpfc_sim::analysis::AnalysisError::Param(p) => param_error(p),
        other => PyRuntimeError::new_err(format!("margins: {other}")),
    }
}

fn matrix<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    at: impl Fn(usize, usize) -> f64,
) -> PyResult<Bound<'py, PyAny>> {
    let data: Vec<f64> = (0..rows).flat_map(|i| (0..cols).map(move |j| (i, j))).map(|(i, j)| at(i, j)).collect();
    Ok(PyArray1::from_vec(py, data).reshape([rows, cols])?.into_any())
}

#[pymethods]
impl PyMargins {
    /// Write what `rpfc margins --out DIR` writes for one operating point (margins.json,
    /// loop.json, freq.csv, the Bode / Nichols / Nyquist figures, summary.md), all or
    /// nothing; `force=True` replaces an earlier rpfc output. Returns the absolute path.
    #[pyo3(signature = (dir, force = false))]
    fn save(&self, py: Python<'_>, dir: PathBuf, force: bool) -> PyResult<String> {
        guard(|| {
            let name = &self.scenario.get().inner.name;
            let (a, m) = (&self.analysis, &self.report);
            let committed = py.detach(|| -> PyResult<output::Committed> {
                use rpfc_sim::analysis::files;
                let staged = StagedDir::new(&dir, force).map_err(output_error)?;
                for (file, bytes) in
                    files::single_point_files(a, m).map_err(|e| PyRuntimeError::new_err(e.to_string()))?
                {
                    staged.write(file, bytes).map_err(output_error)?;
                }
                let req = files::Requirements::new(None, None, None).map_err(PyValueError::new_err)?;
                let (summary, _) = files::summary_md(name, std::slice::from_ref(m), &req);
                staged.write("summary.md", summary.as_bytes()).map_err(output_error)?;
                staged.commit().map_err(output_error)
            })?;
            Ok(committed.path.display().to_string())
        })
    }

    fn __repr__(&self) -> String {
        let m = &self.report;
        let show = |v: Option<f64>, unit: &str| v.map_or_else(|| "-".to_string(), |v| format!("{v:.2} {unit}"));
        format!(
            "Margins({:?}, {:?}, alpha {}: GM {} / {}, PM {}, DM {})",
            m.scenario,
            m.controller,
            m.alpha,
            show(m.gain_margin.lower_db, "dB"),
            show(m.gain_margin.upper_db, "dB"),
            show(m.phase_margin.deg, "deg"),
            show(m.delay_margin.s.map(|s| s * 1e3), "ms"),
        )
    }
}

/// The stability margins of `controller` on the scenario's truth plant under the constant
/// command `alpha` (deg, within ±90), as `rpfc margins`: the noise-free loop settled at
/// its operating point, linearized at the plant input from the real code, its exact
/// frequency response, gain / phase / delay / disk margins. `verify=True` also flies the
/// nonlinear loop at 0.8x and 1.25x of each margin (`margins["verification"]`). Returns
/// a Margins (`.margins` dict, `.loop` for python-control). The GIL is released.
#[pyfunction]
#[pyo3(signature = (scenario, controller = "pfc-ndo", alpha = 0.0, verify = false))]
fn margins(
    py: Python<'_>,
    scenario: Py<PyScenario>,
    controller: &str,
    alpha: f64,
    verify: bool,
) -> PyResult<PyMargins> {
    guard(|| {
        use rpfc_sim::analysis;
        let kind = controller_kind(controller)?;
        if !(alpha.is_finite() && alpha.abs() <= analysis::files::MAX_ALPHA) {
            return Err(PyValueError::new_err(format!(
                "alpha = {alpha}: expected a number within ±{} deg",
                analysis::files::MAX_ALPHA
            )));
        }
        let sc = &scenario.get().inner;
        let (a, report) = py.detach(|| -> PyResult<_> {
            let a = analysis::analyze(sc, kind, alpha).map_err(analysis_error)?;
            let mut m = a.margins.clone();
            if verify {
                m.verification = Some(analysis::verify::verify(sc, &a).map_err(analysis_error)?);
            }
            Ok((a, m))
        })?;
        let loop_ = match &a.linear {
            Some(l) => {
                let ss = &l.ss;
                let n = ss.order();
                let items: [Bound<'_, PyAny>; 5] = [
                    matrix(py, n, n, |i, j| ss.a[(i, j)])?,
                    matrix(py, n, 1, |i, _| ss.b[i])?,
                    matrix(py, 1, n, |_, j| ss.c[j])?,
                    matrix(py, 1, 1, |_, _| ss.d)?,
                    ss.dt.into_pyobject(py)?.into_any(),
                ];
                Some(PyTuple::new(py, items)?.unbind())
            }
            None => None,
        };
        let states = a
            .linear
            .as_ref()
            .map(|l| l.states.iter().map(|s| (s.name.clone(), s.unit.clone())).collect())
            .unwrap_or_default();
        Ok(PyMargins {
            margins: json_loads(py, &analysis::files::margins_json(&report))?.unbind(),
            loop_,
            states,
            analysis: a,
            report,
            scenario: scenario.clone_ref(py),
        })
    })
}

// ---------------------------------------------------------------------------------------
// controllers for the user's own loop

/// A controller for a loop of one's own: `step(t, alpha, q, delta)` is the command u
/// (deg) at time t (s) from the measured state, with the scenario's reference and
/// settings; the same code as the CLI's loop (a run replayed through `step` gives the
/// trace's u exactly).
#[pyclass(module = "rpfc", name = "Controller")]
struct PyController {
    kind: ControllerKind,
    inner: AnyController,
    scenario: Py<PyScenario>,
}

#[pymethods]
impl PyController {
    /// Build `controller` ("pfc", "pfc-ndo", "sdre", "iol-eso") from the scenario's
    /// settings (nominal airframe, control period, limits, gains).
    #[new]
    #[pyo3(signature = (scenario, controller = "pfc-ndo"))]
    fn new(scenario: Py<PyScenario>, controller: &str) -> PyResult<Self> {
        guard(|| {
            let kind = controller_kind(controller)?;
            let inner = kind.build(&scenario.get().inner).map_err(param_error)?;
            Ok(Self { kind, inner, scenario })
        })
    }

    /// One control period: the command u (deg) at time t (s) from the measured alpha
    /// (deg), q (deg/s) and delta (deg). Call it once per control period, t = k Ts.
    fn step(&mut self, t: f64, alpha: f64, q: f64, delta: f64) -> PyResult<f64> {
        let reference = &self.scenario.get().inner.reference;
        let inner = &mut self.inner;
        guard(|| Ok(inner.update(t, &Measurement { alpha, q, delta }, reference)))
    }

    /// What the controller exposes: d_hat (the NDO's [d1, d2, d3] estimate), eso (ESO
    /// states), gain (SDRE's K), each None when the controller has none, and the counts
    /// fallbacks and bad_measurements.
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.inner.telemetry();
        let d = PyDict::new(py);
        d.set_item("d_hat", t.d_hat.map(|v| vec![v[0], v[1], v[2]]))?;
        d.set_item("eso", t.eso.map(|v| v.to_vec()))?;
        d.set_item("gain", t.gain.map(|v| vec![v[0], v[1], v[2]]))?;
        d.set_item("fallbacks", t.fallbacks)?;
        d.set_item("bad_measurements", t.bad_measurements)?;
        Ok(d)
    }

    /// Return to the initial state (observers and memories cleared, counters zeroed).
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The controller's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.kind.name()
    }

    /// The scenario it was built from.
    #[getter]
    fn scenario(&self, py: Python<'_>) -> Py<PyScenario> {
        self.scenario.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        format!("Controller({:?}, {:?})", self.scenario.get().inner.name, self.kind.name())
    }
}

// ---------------------------------------------------------------------------------------
// test hook

/// For rpfc's own tests: panic on purpose, `where` = "here" (in the call), "detached"
/// (with the GIL released) or "worker" (on a campaign's worker thread), to show that a
/// panic is a RuntimeError and never crosses into Python.
#[pyfunction]
#[pyo3(name = "_panic_for_test")]
fn panic_for_test(py: Python<'_>, r#where: &str) -> PyResult<()> {
    guard(|| match r#where {
        "here" => panic!("a test panic"),
        "detached" => py.detach(|| panic!("a test panic without the GIL")),
        "worker" => interruptible(py, |_, _| -> () { panic!("a test panic on a worker thread") }),
        other => Err(PyValueError::new_err(format!("where = {other:?}"))),
    })
}

/// rpfc: robust predictive functional control (PFC + NDO) pitch autopilots, from Python.
#[pymodule]
fn _rpfc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PyRun>()?;
    m.add_class::<PyCampaign>()?;
    m.add_class::<PyController>()?;
    m.add_class::<PyMargins>()?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(controllers, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(campaign, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(margins, m)?)?;
    m.add_function(wrap_pyfunction!(panic_for_test, m)?)?;
    Ok(())
}
