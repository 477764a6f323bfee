//! `rpfc` for Python: the native module `rpfc._rpfc` (re-exported by the `rpfc` package).
//!
//! A front end with no logic of its own: every function goes through `rpfc-sim`'s library
//! API, as the CLI does (`jobs::fly::fly_into`, the one run assembly,
//! `jobs::fly::run_into` for `Run.save`, `Campaign::run_until` for campaigns,
//! `jobs::reproduce` for `reproduce`). What is here converts: Python values to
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
use rpfc_sim::controllers::{AnyController, ControllerKind};
use rpfc_sim::jobs::campaign::records::RunRecord;
use rpfc_sim::jobs::campaign::sampling::{Distribution, Mode, ModeChoice};
use rpfc_sim::jobs::campaign::Campaign as SimCampaign;
use rpfc_sim::jobs::fly;
use rpfc_sim::jobs::reproduce::{self as sim_reproduce, html, ReportError};
use rpfc_sim::metrics::Metrics;
use rpfc_sim::output::columns::{self, TraceColumns};
use rpfc_sim::output::{self, OutputError, StagedDir};
use rpfc_sim::rpfc_core::control::ParamError;
use rpfc_sim::rpfc_core::{Controller as _, Measurement};
use rpfc_sim::scenario::{presets as sim_presets, replace, Scenario as SimScenario, ScenarioError as SimScenarioError};

pyo3::create_exception!(
    rpfc,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be loaded or validated, or a bad scenario key. A ValueError; the message is the CLI's one line, naming the file and field (e.g. `scenario fig4: noise.alpha = -1: expected a number in [0, 10] deg`)."
);

mod campaign;
mod controller;
mod convert;
mod margins;
mod runs;
mod scenario;
mod verify;

use campaign::*;
use controller::*;
use convert::*;
use margins::*;
use runs::*;
use scenario::*;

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
    m.add_function(wrap_pyfunction!(campaign::campaign, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(margins::margins, m)?)?;
    m.add_function(wrap_pyfunction!(verify::verify, m)?)?;
    m.add_function(wrap_pyfunction!(verify::worst_case, m)?)?;
    m.add_function(wrap_pyfunction!(panic_for_test, m)?)?;
    Ok(())
}
