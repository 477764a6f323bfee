//! `rpfc.Scenario`.

#![allow(unused_imports)]
use super::*;

/// A validated scenario: everything one simulation needs (timing, reference, airframe,
/// uncertainties, disturbances, noise, servo limits, controller settings, metric windows).
///
/// Immutable: `replace` returns a new scenario. Make one with `Scenario.preset("fig4")`,
/// `Scenario.from_toml(text)` or `Scenario.from_file(path)`; the keys, units and ranges
/// are those of the scenario TOML files (see `docs/scenario-format.md`, `rpfc scenarios show fig4`).
#[pyclass(module = "rpfc", name = "Scenario", frozen)]
pub(crate) struct PyScenario {
    pub(crate) inner: SimScenario,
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
    fn reference(&self, t: f64) -> PyResult<f64> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t = {t}: expected a finite time (s)")));
        }
        Ok(rpfc_sim::rpfc_core::Reference::value(&self.inner.reference, t))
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
        format!("Scenario({:?}: {})", self.inner.name, rpfc_sim::text::escape_controls(&self.inner.description))
    }

    /// Pickling: the TOML text and the name.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, String))> {
        let me = slf.get();
        Ok((slf.get_type().getattr("from_toml")?, (me.inner.to_toml(), me.inner.name.clone())))
    }
}
