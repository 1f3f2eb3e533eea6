//! RPL values as Python objects and back, by the RPL type the program
//! declares: the one place that knows how each type crosses.
//!
//! | RPL | Python, out | Python, in |
//! |---|---|---|
//! | `int` | `int` | `int` (not `bool`) |
//! | `float` | `float` | `float` or `int` |
//! | `bool` | `bool` | `bool` |
//! | `string` | `str` | `str` |
//! | `duration` | `int` microseconds | `int` microseconds or `datetime.timedelta` |
//! | enum | the variant's name, `str` | its name, or its number |
//! | record | `dict` by field name | a `dict` with exactly its fields, or any object with them as attributes (a dataclass) |
//! | list `[T; n]` | `list` | any sequence (not `str`) of at most `n` |
//! | map `{K: V; n}` | `dict` (read only: maps do not cross into a VM, E0212) | refused |

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};
use rpl::{Str, Type, TypeDef, Value};
use rpl_bytecode::type_name;

/// `v`, of RPL type `t`, as a Python object (`None` for unit).
pub fn to_py(py: Python<'_>, v: &Value, t: Type, types: &[TypeDef]) -> PyResult<Py<PyAny>> {
    let bad = || {
        PyValueError::new_err(format!(
            "a value that is not a {}: {v:?} (a bug in RPL: please report it)",
            type_name(types, t)
        ))
    };
    Ok(match (t, v) {
        (Type::Unit, _) => py.None(),
        (Type::Int | Type::Duration, Value::Int(i)) => i.into_pyobject(py)?.into_any().unbind(),
        (Type::Bool, Value::Int(i)) => PyBool::new(py, *i != 0).to_owned().into_any().unbind(),
        (Type::Float, Value::Float(f)) => PyFloat::new(py, *f).into_any().unbind(),
        (Type::String, Value::Str(s)) => PyString::new(py, s.as_str()).into_any().unbind(),
        (Type::Enum(k), Value::Int(i)) => match types.get(k as usize) {
            Some(TypeDef::Enum { variants, .. }) => {
                let name = usize::try_from(*i)
                    .ok()
                    .and_then(|i| variants.get(i))
                    .ok_or_else(bad)?;
                PyString::new(py, name).into_any().unbind()
            }
            _ => return Err(bad()),
        },
        (Type::Record(k), Value::Agg(a)) => match types.get(k as usize) {
            Some(TypeDef::Record { fields, .. }) if fields.len() == a.items().len() => {
                let d = PyDict::new(py);
                for ((name, ft), fv) in fields.iter().zip(a.items()) {
                    d.set_item(name, to_py(py, fv, *ft, types)?)?;
                }
                d.into_any().unbind()
            }
            _ => return Err(bad()),
        },
        (Type::List(k), Value::Agg(a)) => match types.get(k as usize) {
            Some(TypeDef::List { elem, .. }) => {
                let l = PyList::empty(py);
                for x in a.items() {
                    l.append(to_py(py, x, *elem, types)?)?;
                }
                l.into_any().unbind()
            }
            _ => return Err(bad()),
        },
        (Type::Map(k), Value::Agg(a)) => match types.get(k as usize) {
            Some(TypeDef::Map { pair, .. }) => {
                let (kt, vt) = rpl_bytecode::map_types(types, *pair).ok_or_else(bad)?;
                let d = PyDict::new(py);
                for p in a.items() {
                    let [key, value] = p.items().ok_or_else(bad)? else {
                        return Err(bad());
                    };
                    d.set_item(to_py(py, key, kt, types)?, to_py(py, value, vt, types)?)?;
                }
                d.into_any().unbind()
            }
            _ => return Err(bad()),
        },
        _ => return Err(bad()),
    })
}

/// The Python name of `o`'s type, for messages.
fn py_type(o: &Bound<'_, PyAny>) -> String {
    o.get_type()
        .name()
        .map_or_else(|_| "object".to_owned(), |n| n.to_string())
}

/// `o` as an RPL value of type `t`; `what` names the place in messages
/// (`sensor speed`, `argument 2 of walk_to`).
///
/// # Errors
/// `TypeError` for a Python value of the wrong kind, `ValueError` for one
/// of the right kind that does not fit (an unknown variant or field, a
/// list past its bound), each naming `what` and the RPL type.
pub fn from_py(o: &Bound<'_, PyAny>, t: Type, types: &[TypeDef], what: &str) -> PyResult<Value> {
    let want = || type_name(types, t);
    let wrong = || PyTypeError::new_err(format!("{what} is a {}, not a {}", want(), py_type(o)));
    let is_bool = o.is_instance_of::<PyBool>();
    Ok(match t {
        Type::Unit => Value::Int(0),
        Type::Int if o.is_instance_of::<PyInt>() && !is_bool => {
            Value::Int(o.extract::<i64>().map_err(|_| {
                PyValueError::new_err(format!("{what}: {o} does not fit an int (64 bits)"))
            })?)
        }
        Type::Float
            if (o.is_instance_of::<PyFloat>() || o.is_instance_of::<PyInt>()) && !is_bool =>
        {
            Value::Float(o.extract::<f64>()?)
        }
        Type::Bool if is_bool => Value::Int(i64::from(o.extract::<bool>()?)),
        Type::String => match o.cast::<PyString>() {
            Ok(s) => Value::Str(Str::unmetered(s.extract::<String>()?)),
            Err(_) => return Err(wrong()),
        },
        Type::Duration if o.is_instance_of::<PyInt>() && !is_bool => {
            Value::Int(o.extract::<i64>().map_err(|_| {
                PyValueError::new_err(format!("{what}: {o} µs does not fit a duration"))
            })?)
        }
        Type::Duration if o.hasattr("total_seconds")? && o.hasattr("microseconds")? => {
            // A timedelta, exactly: days, seconds and microseconds are ints.
            let (d, s, us): (i64, i64, i64) = (
                o.getattr("days")?.extract()?,
                o.getattr("seconds")?.extract()?,
                o.getattr("microseconds")?.extract()?,
            );
            let total = d
                .checked_mul(86_400_000_000)
                .and_then(|x| x.checked_add(s * 1_000_000 + us))
                .ok_or_else(|| {
                    PyValueError::new_err(format!("{what}: {o} does not fit a duration"))
                })?;
            Value::Int(total)
        }
        Type::Enum(k) => {
            let Some(TypeDef::Enum { name, variants }) = types.get(k as usize) else {
                return Err(wrong());
            };
            if let Ok(s) = o.cast::<PyString>() {
                let s: String = s.extract()?;
                let s = s.as_str();
                // `Mode.Idle` or `Idle`.
                let v = s
                    .strip_prefix(name.as_str())
                    .and_then(|r| r.strip_prefix('.'))
                    .unwrap_or(s);
                match variants.iter().position(|x| x == v) {
                    Some(i) => Value::Int(i as i64),
                    None => {
                        return Err(PyValueError::new_err(format!(
                            "{what}: {name} has no variant {s:?} (it has {})",
                            variants.join(", ")
                        )))
                    }
                }
            } else if o.is_instance_of::<PyInt>() && !is_bool {
                let i: i64 = o.extract()?;
                if i < 0 || i as usize >= variants.len() {
                    return Err(PyValueError::new_err(format!(
                        "{what}: {name} has {} variants, not a variant {i}",
                        variants.len()
                    )));
                }
                Value::Int(i)
            } else {
                return Err(wrong());
            }
        }
        Type::Record(k) => {
            let Some(TypeDef::Record { name, fields }) = types.get(k as usize) else {
                return Err(wrong());
            };
            let mut items = Vec::with_capacity(fields.len());
            if let Ok(d) = o.cast::<PyDict>() {
                for key in d.keys() {
                    let key: String = key.extract().map_err(|_| {
                        PyTypeError::new_err(format!(
                            "{what}: a {name}'s keys are field names (str)"
                        ))
                    })?;
                    if !fields.iter().any(|(f, _)| *f == key) {
                        return Err(PyValueError::new_err(format!(
                            "{what}: {name} has no field {key:?} (it has {})",
                            fields
                                .iter()
                                .map(|(f, _)| f.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        )));
                    }
                }
                for (f, ft) in fields {
                    let v = d.get_item(f)?.ok_or_else(|| {
                        PyValueError::new_err(format!("{what}: the {name} has no field {f:?}"))
                    })?;
                    items.push(from_py(&v, *ft, types, &format!("{what}.{f}"))?);
                }
            } else {
                for (f, ft) in fields {
                    let v = o.getattr(f.as_str()).map_err(|_| {
                        PyTypeError::new_err(format!(
                            "{what} is a {name}: a dict or an object with its fields, not a {} without field {f:?}",
                            py_type(o)
                        ))
                    })?;
                    items.push(from_py(&v, *ft, types, &format!("{what}.{f}"))?);
                }
            }
            Value::record(items)
        }
        Type::List(k) => {
            let Some(TypeDef::List { elem, cap }) = types.get(k as usize) else {
                return Err(wrong());
            };
            if o.is_instance_of::<PyString>() || o.is_instance_of::<PyDict>() {
                return Err(wrong());
            }
            let iter = o.try_iter().map_err(|_| wrong())?;
            let mut items = Vec::new();
            for (i, x) in iter.enumerate() {
                if i >= *cap as usize {
                    return Err(PyValueError::new_err(format!(
                        "{what} is a {}: at most {cap} items",
                        want()
                    )));
                }
                items.push(from_py(&x?, *elem, types, &format!("{what}[{i}]"))?);
            }
            Value::list(items, *cap)
        }
        Type::Map(_) => {
            return Err(PyTypeError::new_err(format!(
                "{what} is a map ({}): maps do not cross into a VM (E0212)",
                want()
            )))
        }
        _ => return Err(wrong()),
    })
}
