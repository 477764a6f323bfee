//! `rpfc.Controller`: a controller for the user's own loop.

#![allow(unused_imports)]
use super::*;

/// A controller for a loop of one's own: `step(t, alpha, q, delta)` is the command u
/// (deg) at time t (s) from the measured state, with the scenario's reference and
/// settings; the same code as the CLI's loop (a run replayed through `step` gives the
/// trace's u exactly).
#[pyclass(module = "rpfc", name = "Controller")]
pub(crate) struct PyController {
    pub(crate) kind: ControllerKind,
    pub(crate) inner: AnyController,
    pub(crate) scenario: Py<PyScenario>,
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
    /// fallbacks, bad_measurements and timing_faults (calls off the fixed rate).
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.inner.telemetry();
        let d = PyDict::new(py);
        d.set_item("d_hat", t.d_hat.map(|v| vec![v[0], v[1], v[2]]))?;
        d.set_item("eso", t.eso.map(|v| v.to_vec()))?;
        d.set_item("gain", t.gain.map(|v| vec![v[0], v[1], v[2]]))?;
        d.set_item("fallbacks", t.fallbacks)?;
        d.set_item("bad_measurements", t.bad_measurements)?;
        d.set_item("timing_faults", t.timing_faults)?;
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
pub(crate) fn panic_for_test(py: Python<'_>, r#where: &str) -> PyResult<()> {
    guard(|| match r#where {
        "here" => panic!("a test panic"),
        "detached" => py.detach(|| panic!("a test panic without the GIL")),
        "worker" => interruptible(py, |_, _| -> () { panic!("a test panic on a worker thread") }),
        other => Err(PyValueError::new_err(format!("where = {other:?}"))),
    })
}
