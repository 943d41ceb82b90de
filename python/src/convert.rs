//! Python values into scene tables: a dict as a TOML table, a path as its file, and the
//! overrides dict as typed `--set`s.
//!
//! pythonize's deserialiser would do most of this, but it refuses NumPy scalars and arrays
//! (`np.int64(400)`, `np.linspace(…)`), which notebooks pass all the time, and its errors do
//! not name the field; the walk below takes both through `tolist()` and names the dotted key.

use grainsort::scene::{apply_overrides, parse_table, SceneError, DEFAULT_SCENE};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Why a Python value could not become a table: a bad value (a `SceneError`) or a file
/// that could not be read (an `OSError`).
pub enum Refused {
    Scene(SceneError),
    Python(PyErr),
}

impl From<SceneError> for Refused {
    fn from(e: SceneError) -> Self {
        Refused::Scene(e)
    }
}

impl From<PyErr> for Refused {
    fn from(e: PyErr) -> Self {
        Refused::Python(e)
    }
}

fn unsupported(field: &str, what: &str) -> Refused {
    let field = if field.is_empty() { "." } else { field };
    Refused::Scene(SceneError::Field { field: field.into(), message: what.into() })
}

/// `obj` as a TOML value; `field` is its dotted key, for errors.
pub fn value(obj: &Bound<'_, PyAny>, field: &str) -> Result<toml::Value, Refused> {
    // bool before int: Python's bool is an int.
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| unsupported(field, "integer out of the 64-bit range"));
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(toml::Value::Float(f.value()));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_str()?.to_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return table(d, field).map(toml::Value::Table);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj.try_iter()?.enumerate().map(|(i, item)| value(&item?, &format!("{field}[{i}]")));
        return items.collect::<Result<_, _>>().map(toml::Value::Array);
    }
    // NumPy scalars and arrays become Python numbers and lists.
    if obj.hasattr("tolist")? {
        let plain = obj.call_method0("tolist")?;
        if !plain.is(obj) {
            return value(&plain, field);
        }
    }
    let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    Err(unsupported(field, &format!("a {kind} has no TOML value: give a number, bool, str, list or dict")))
}

/// A dict with `str` keys as a TOML table under `field`.
fn table(dict: &Bound<'_, PyDict>, field: &str) -> Result<toml::Table, Refused> {
    let mut t = toml::Table::new();
    for (k, v) in dict.iter() {
        let Ok(key) = k.cast::<PyString>() else {
            return Err(unsupported(field, &format!("keys are str, not {}", k.repr()?)));
        };
        let key = key.to_str()?;
        let path = if field.is_empty() { key.to_owned() } else { format!("{field}.{key}") };
        t.insert(key.to_owned(), value(&v, &path)?);
    }
    Ok(t)
}

/// The table of a dict, or of the TOML file at a path (`str` or `os.PathLike`).
fn document(obj: &Bound<'_, PyAny>) -> Result<toml::Table, Refused> {
    if let Ok(d) = obj.cast::<PyDict>() {
        return table(d, "");
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        unsupported("", &format!("expected a dict or the path of a TOML file, got a {kind}"))
    })?;
    // pyo3 raises the OSError subclass of the error's kind (FileNotFoundError, …).
    let text = std::fs::read_to_string(&path)
        .map_err(|e| PyErr::from(std::io::Error::new(e.kind(), format!("cannot read {}: {e}", path.display()))))?;
    Ok(parse_table(&text)?)
}

/// The scene table of `scene` (dict, path or `None` for the embedded default) with `overrides`
/// (a dict of dotted keys) applied as `--set` applies them.
pub fn scene_table(
    scene: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> Result<toml::Table, Refused> {
    // Parsed once: the TOML parse is 0.7 % of the default scene's run.
    static DEFAULT: OnceLock<Result<toml::Table, SceneError>> = OnceLock::new();
    let mut t = match scene {
        None => DEFAULT.get_or_init(|| parse_table(DEFAULT_SCENE)).clone()?,
        Some(obj) => document(obj)?,
    };
    apply(&mut t, overrides)?;
    Ok(t)
}

/// The table of a sweep argument (dict or path).
pub fn sweep_table(sweep: &Bound<'_, PyAny>) -> Result<toml::Table, Refused> {
    document(sweep)
}

/// Applies a dict of dotted keys to `table`, as `--set` does.
pub fn apply(table: &mut toml::Table, overrides: Option<&Bound<'_, PyDict>>) -> Result<(), Refused> {
    let Some(overrides) = overrides else { return Ok(()) };
    let (mut keys, mut values) = (Vec::with_capacity(overrides.len()), Vec::with_capacity(overrides.len()));
    for (k, v) in overrides.iter() {
        let Ok(key) = k.cast::<PyString>() else {
            return Err(unsupported("", &format!("override keys are dotted str keys, not {}", k.repr()?)));
        };
        let key = key.to_str()?.to_owned();
        values.push(value(&v, &key)?);
        keys.push(key);
    }
    apply_overrides(table, keys.iter().map(String::as_str).zip(values))?;
    Ok(())
}
