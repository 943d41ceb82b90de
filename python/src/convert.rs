//! Python values into scene tables: a dict as a TOML table, a path as its file, and the
//! overrides dict as typed `--set`s.
//!
//! pythonize's deserialiser would do most of this, but it refuses NumPy scalars and arrays
//! (`np.int64(400)`, `np.linspace(…)`), which notebooks pass all the time, and its errors do
//! not name the field; the walk below takes both through `tolist()` and names the dotted key.
//!
//! The walk is bounded, so that no input can crash it or fill memory: a dict or list that
//! contains itself, nesting deeper than [`MAX_DEPTH`], more than [`MAX_VALUES`] values, a str
//! longer than [`MAX_STR`] bytes, or a `tolist()` that does not give plain values are refused
//! with a `SceneError` naming the dotted field, before anything of that size is allocated. It
//! reads dicts and lists from a copy of their items, so that a `tolist()` which changes them
//! cannot change what is being read.

use grainsort::scene::{apply_overrides, parse_table, SceneError, DEFAULT_SCENE};
use grainsort::sweep::MAX_SCENES;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Deepest nesting of dicts, lists and `tolist()` results: the deepest a scene or sweep has
/// is 5 (a sweep's axis of `time.outputs` lists: document, `axes`, the axis, its list, a list).
pub const MAX_DEPTH: usize = 16;

/// Most values (numbers, strings, lists and dicts, counted one by one) in one scene, sweep or
/// overrides dict: a sweep axis lists at most [`MAX_SCENES`] values, and a scene's
/// `time.outputs` at most 10⁶.
pub const MAX_VALUES: usize = MAX_SCENES;

/// Longest str value or key, in bytes: the longest a scene has is a method or model name.
pub const MAX_STR: usize = 4096;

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

pub fn kind(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// `obj` for a message: its repr, cut to 60 characters, or its type when it has no repr (an
/// int of more digits than Python prints).
pub fn shown(obj: &Bound<'_, PyAny>) -> String {
    match obj.repr() {
        Ok(r) => {
            let r = r.to_string();
            match r.char_indices().nth(60) {
                Some((i, _)) => format!("{}…", &r[..i]),
                None => r,
            }
        }
        Err(_) => format!("a {}", kind(obj)),
    }
}

/// One walk over a Python value: the values made so far, and the containers on the way down
/// to the current one (by address, to see a container inside itself).
#[derive(Default)]
struct Walk {
    values: usize,
    path: Vec<usize>,
}

impl Walk {
    /// Whether `n` more values stay within [`MAX_VALUES`], asked before they are made.
    fn room(&self, n: usize, field: &str, what: &str) -> Result<(), Refused> {
        match self.values.checked_add(n) {
            Some(total) if total <= MAX_VALUES => Ok(()),
            _ => Err(unsupported(
                field,
                &format!("{what}: at most {MAX_VALUES} values in all, as many as a sweep has scenes"),
            )),
        }
    }

    /// Enters the container `obj` under `field`; refused inside itself or too deep.
    fn enter(&mut self, obj: &Bound<'_, PyAny>, field: &str) -> Result<(), Refused> {
        let address = obj.as_ptr() as usize;
        if self.path.contains(&address) {
            return Err(unsupported(
                field,
                &format!("a {} that contains itself (a cycle) has no TOML value", kind(obj)),
            ));
        }
        if self.path.len() >= MAX_DEPTH {
            return Err(unsupported(
                field,
                &format!("nested deeper than {MAX_DEPTH} levels, more than any scene or sweep"),
            ));
        }
        self.path.push(address);
        Ok(())
    }

    /// `obj` as a TOML value; `field` is its dotted key, for errors. `listed` is true for the
    /// result of a `tolist()`, which must be plain.
    fn value(&mut self, obj: &Bound<'_, PyAny>, field: &str, listed: bool) -> Result<toml::Value, Refused> {
        self.room(1, field, "too many values")?;
        self.values += 1;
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
            return text(s, field).map(toml::Value::String);
        }
        if let Ok(d) = obj.cast::<PyDict>() {
            return self.table(d, field).map(toml::Value::Table);
        }
        // A list is read from a copy of its items, made once there is room for them.
        if let Ok(list) = obj.cast::<PyList>() {
            self.room(list.len(), field, &format!("a list of {} items", list.len()))?;
            return self.array(obj, &list.to_tuple(), field);
        }
        if let Ok(tuple) = obj.cast::<PyTuple>() {
            self.room(tuple.len(), field, &format!("a tuple of {} items", tuple.len()))?;
            return self.array(obj, tuple, field);
        }
        // NumPy scalars and arrays become Python numbers and lists.
        if !listed && obj.hasattr("tolist")? {
            let plain = obj.call_method0("tolist")?;
            self.enter(obj, field)?;
            let value = self.value(&plain, field, true);
            self.path.pop();
            return value;
        }
        if listed {
            return Err(unsupported(
                field,
                &format!("`tolist()` gave a {}, not a number, bool, str, list or dict", kind(obj)),
            ));
        }
        Err(unsupported(field, &format!("a {} has no TOML value: give a number, bool, str, list or dict", kind(obj))))
    }

    /// The items of the list or tuple `obj` as a TOML array under `field`.
    fn array(
        &mut self,
        obj: &Bound<'_, PyAny>,
        items: &Bound<'_, PyTuple>,
        field: &str,
    ) -> Result<toml::Value, Refused> {
        self.enter(obj, field)?;
        let list = items.iter().enumerate().map(|(i, item)| self.value(&item, &format!("{field}[{i}]"), false));
        let list = list.collect::<Result<_, _>>().map(toml::Value::Array);
        self.path.pop();
        list
    }

    /// A dict with `str` keys as a TOML table under `field`.
    fn table(&mut self, dict: &Bound<'_, PyDict>, field: &str) -> Result<toml::Table, Refused> {
        self.room(dict.len(), field, &format!("a dict of {} items", dict.len()))?;
        self.enter(dict.as_any(), field)?;
        let mut t = toml::Table::new();
        for pair in dict.items().iter() {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = pair.extract()?;
            let Ok(key) = k.cast::<PyString>() else {
                return Err(unsupported(field, &format!("keys are str, not {}", shown(&k))));
            };
            let key = text(key, field)?;
            let path = if field.is_empty() { key.clone() } else { format!("{field}.{key}") };
            let value = self.value(&v, &path, false)?;
            t.insert(key, value);
        }
        self.path.pop();
        Ok(t)
    }
}

/// A str of at most [`MAX_STR`] bytes.
fn text(s: &Bound<'_, PyString>, field: &str) -> Result<String, Refused> {
    // The length in code points bounds the UTF-8 length from below, without encoding it.
    let chars = s.len()?;
    if chars > MAX_STR {
        return Err(unsupported(field, &format!("a str of {chars} characters: at most {MAX_STR} bytes")));
    }
    let s = s.to_str()?;
    if s.len() > MAX_STR {
        return Err(unsupported(field, &format!("a str of {} bytes: at most {MAX_STR}", s.len())));
    }
    Ok(s.to_owned())
}

/// The table of a dict, or of the TOML file at a path (`str` or `os.PathLike`).
fn document(obj: &Bound<'_, PyAny>) -> Result<toml::Table, Refused> {
    if let Ok(d) = obj.cast::<PyDict>() {
        return Walk::default().table(d, "");
    }
    let path: PathBuf = obj
        .extract()
        .map_err(|_| unsupported("", &format!("expected a dict or the path of a TOML file, got a {}", kind(obj))))?;
    let text = grainsort::output::read_input(&path).map_err(|e| match e.kind() {
        // Too large, or not UTF-8: the file is not a scene.
        std::io::ErrorKind::InvalidData => unsupported("", &format!("cannot read {e}")),
        // pyo3 raises the OSError subclass of the error's kind (FileNotFoundError, …).
        kind => PyErr::from(std::io::Error::new(kind, format!("cannot read {e}"))).into(),
    })?;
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
    apply_overrides(&mut t, overrides_of(overrides)?.iter().map(|(k, v)| (k.as_str(), v.clone())))?;
    Ok(t)
}

/// The table of a sweep argument (dict or path).
pub fn sweep_table(sweep: &Bound<'_, PyAny>) -> Result<toml::Table, Refused> {
    document(sweep)
}

/// A dict of dotted keys as `--set` pairs, to apply with `apply_overrides`.
pub fn overrides_of(overrides: Option<&Bound<'_, PyDict>>) -> Result<Vec<(String, toml::Value)>, Refused> {
    let Some(overrides) = overrides else { return Ok(Vec::new()) };
    let mut walk = Walk::default();
    walk.room(overrides.len(), "", &format!("an overrides dict of {} items", overrides.len()))?;
    walk.enter(overrides.as_any(), "")?;
    let mut pairs = Vec::with_capacity(overrides.len());
    for pair in overrides.items().iter() {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = pair.extract()?;
        let Ok(key) = k.cast::<PyString>() else {
            return Err(unsupported("", &format!("override keys are dotted str keys, not {}", shown(&k))));
        };
        let key = text(key, "")?;
        let value = walk.value(&v, &key, false)?;
        pairs.push((key, value));
    }
    Ok(pairs)
}
