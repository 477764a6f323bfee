//! `rpfc.margins` and `Margins`.

#![allow(unused_imports)]
use super::*;

/// The stability margins of one operating point, as `rpfc margins --controller C --alpha A`:
/// `margins` (the margins.json dict: trim, stability, closed-loop poles, gain / phase /
/// delay / disk margins, every crossing), `loop` (the linearized loop L(z) broken at the
/// plant input, `(a, b, c, d, dt)` NumPy arrays: `control.ss(*m.loop)`, closed loop
/// `control.feedback(L, 1)`; None when the trim is infeasible) and `states` (the loop's
/// states as (name, unit)).
#[pyclass(module = "rpfc", name = "Margins", frozen)]
pub(crate) struct PyMargins {
    /// margins.json as a dict.
    #[pyo3(get)]
    pub(crate) margins: Py<PyAny>,
    /// `(a, b, c, d, dt)`: L(z) = c (zI - a)^-1 b + d, input the plant input (deg),
    /// output minus the command (deg), sample time dt (s); None without an operating point.
    #[pyo3(get, name = "loop")]
    pub(crate) loop_: Option<Py<PyTuple>>,
    /// The states of `loop`, in order: (name, unit).
    #[pyo3(get)]
    pub(crate) states: Vec<(String, String)>,
    pub(crate) analysis: rpfc_sim::analysis::Analysis,
    pub(crate) report: rpfc_sim::analysis::Margins,
    pub(crate) scenario: Py<PyScenario>,
}

pub(crate) fn analysis_error(e: rpfc_sim::analysis::AnalysisError) -> PyErr {
    match e {
        rpfc_sim::analysis::AnalysisError::Param(p) => param_error(p),
        other => PyRuntimeError::new_err(format!("margins: {other}")),
    }
}

pub(crate) fn matrix<'py>(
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
                use rpfc_sim::jobs::margins::{MarginsError, Outcome, Requirements};
                let outcome = Outcome::of_point(name, a.clone(), m.clone(), &Requirements::default());
                outcome.write(&dir, force).map(|(c, _)| c).map_err(|e| match e {
                    MarginsError::Output(e) => output_error(e),
                    other => PyRuntimeError::new_err(other.to_string()),
                })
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
/// nonlinear loop at 0.8x and 1.25x of each margin (`margins["verification"]`) and bisects
/// its own margins (`margins["nonlinear_margins"]`); `loop` is where the loop is broken
/// (`rpfc margins --loop`: plant-input, alpha-sensor, q-sensor, delta-sensor). Returns
/// a Margins (`.margins` dict, `.loop` for python-control). The GIL is released.
#[pyfunction]
#[pyo3(signature = (scenario, controller = "pfc-ndo", alpha = 0.0, verify = false, r#loop = "plant-input"))]
pub(crate) fn margins(
    py: Python<'_>,
    scenario: Py<PyScenario>,
    controller: &str,
    alpha: f64,
    verify: bool,
    r#loop: &str,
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
        // the CLI's warning, as a Python UserWarning
        if let Some(w) = analysis::condition::alpha_warning(&[alpha]) {
            let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
            PyErr::warn(py, &category, &std::ffi::CString::new(w.trim_start_matches("warning: ")).unwrap_or_default(), 1)?;
        }
        let sc = &scenario.get().inner;
        let at: analysis::breaks::BreakPoint = r#loop.parse().map_err(|e: String| PyValueError::new_err(e))?;
        if at == analysis::breaks::BreakPoint::Sensors {
            // `.loop` is a SISO state space; the 3 x 3 loop is `rpfc margins --loop sensors`'s loop.json
            return Err(PyValueError::new_err(
                "loop = 'sensors': expected plant-input, alpha-sensor, q-sensor or delta-sensor (the multi-loop margin is `rpfc margins --loop sensors`)",
            ));
        }
        let options = rpfc_sim::jobs::margins::PointOptions { at, verify };
        let (a, report) = py.detach(|| rpfc_sim::jobs::margins::point(sc, kind, alpha, options).map_err(analysis_error))?;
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
