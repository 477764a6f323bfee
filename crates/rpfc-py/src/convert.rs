//! Errors, the panic guard, and Python <-> TOML / JSON conversions.

#![allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------------
// errors and the panic guard

/// Run `f`; a panic in it becomes a `RuntimeError` instead of crossing into Python.
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| Err(panic_error(payload)))
}

/// The `RuntimeError` for a caught panic's payload.
pub(crate) fn panic_error(payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let msg = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into());
    PyRuntimeError::new_err(format!("internal error in rpfc (a bug, please report it): {msg}"))
}

pub(crate) fn scenario_error(e: SimScenarioError) -> PyErr {
    ScenarioError::new_err(e.to_string())
}

pub(crate) fn param_error(e: ParamError) -> PyErr {
    ScenarioError::new_err(format!("controller parameters: {e}"))
}

pub(crate) fn output_error(e: OutputError) -> PyErr {
    match e {
        // the CLI's message names its flag; here the argument is `force`
        OutputError::NotEmpty(dir) => PyFileExistsError::new_err(format!(
            "output directory {dir} holds an earlier rpfc output (force=True replaces it)"
        )),
        other => PyOSError::new_err(other.to_string()),
    }
}

pub(crate) fn report_error(e: ReportError) -> PyErr {
    match e {
        ReportError::Scenario(e) => scenario_error(e),
        ReportError::Param(e) => param_error(e),
        ReportError::Output(e) => output_error(e),
        ReportError::Requirements(m) => PyValueError::new_err(m),
        ReportError::Verification(e) => batch_error(e),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

pub(crate) fn batch_error(e: BatchError) -> PyErr {
    match e {
        BatchError::Invalid { .. } => PyValueError::new_err(e.to_string()),
        BatchError::Param(e) => param_error(e),
        BatchError::Output(e) => output_error(e),
        BatchError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

pub(crate) fn controller_kind(name: &str) -> PyResult<ControllerKind> {
    name.parse().map_err(|e: rpfc_sim::controllers::UnknownController| PyValueError::new_err(e.to_string()))
}

/// The controllers named (`None`: all four), in the order given, each once (as the CLI).
pub(crate) fn controller_kinds(names: Option<Vec<String>>) -> PyResult<Vec<ControllerKind>> {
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
pub(crate) fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

// ---------------------------------------------------------------------------------------
// Python values <-> TOML values (scenario keys)

/// The deepest nesting of a value converted from Python (a scenario's deepest table is
/// three levels; a dict nested 10 000 deep, or one that holds itself, is refused instead
/// of exhausting the stack).
const MAX_DEPTH: usize = 32;
/// The most items (dict entries, list elements, characters / 64) one conversion visits.
const MAX_ITEMS: usize = 1 << 20;

/// A Python value as a TOML value for the scenario key `key`, bounded in depth and size
/// (a `ScenarioError` beyond either).
pub(crate) fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let mut budget = MAX_ITEMS;
    to_toml_bounded(v, key, 0, &mut budget)
}

fn to_toml_bounded(v: &Bound<'_, PyAny>, key: &str, depth: usize, budget: &mut usize) -> PyResult<toml::Value> {
    let key_shown = rpfc_sim::text::quoted(key);
    if depth > MAX_DEPTH {
        return Err(ScenarioError::new_err(format!(
            "{key_shown}: nested more than {MAX_DEPTH} levels deep (or a dict / list that holds itself): not a scenario value"
        )));
    }
    if *budget == 0 {
        return Err(ScenarioError::new_err(format!("{key_shown}: more than {MAX_ITEMS} items: not a scenario value")));
    }
    *budget -= 1;
    let key = key_shown.as_str();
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
        let text: String = s.extract()?;
        let cost = text.len() / 64;
        if cost > *budget {
            return Err(ScenarioError::new_err(format!(
                "{key}: a string of {} bytes: too long for a scenario",
                text.len()
            )));
        }
        *budget -= cost;
        return Ok(toml::Value::String(text));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, item) in d.iter() {
            let k: String = k.extract().map_err(|_| bad("dict with a key that is not a str"))?;
            if !item.is_none() {
                t.insert(k.clone(), to_toml_bounded(&item, &format!("{key}.{k}"), depth + 1, budget)?);
            }
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let n = v.len()?;
        if n > *budget {
            return Err(ScenarioError::new_err(format!("{key}: a list of {n} items: too long for a scenario")));
        }
        let items: Vec<Bound<'_, PyAny>> = v.extract()?;
        return items
            .iter()
            .enumerate()
            .map(|(i, item)| to_toml_bounded(item, &format!("{key}[{i}]"), depth + 1, budget))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    // NumPy scalars and arrays (bounded by their size before converting)
    if v.hasattr("tolist")? {
        if let Ok(size) = v.getattr("size").and_then(|s| s.extract::<usize>()) {
            if size > *budget {
                return Err(ScenarioError::new_err(format!(
                    "{key}: an array of {size} items: too long for a scenario"
                )));
            }
        }
        let plain = v.call_method0("tolist")?;
        if !plain.is(v) {
            return to_toml_bounded(&plain, key, depth + 1, budget);
        }
    }
    Err(bad(&v.get_type().name()?.to_string()))
}

pub(crate) fn from_toml<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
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
