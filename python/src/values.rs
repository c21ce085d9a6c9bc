//! Python values as TOML values, for `Experiment.with_values` (SPEC 14): each field is then
//! set and checked by the core exactly as the file's would be, so `{"link.leader_antennas":
//! 4.5}` is the same error as `leader_antennas = 4.5` in the file. Two conversions are
//! Python's own: a seed above 2⁶³ − 1, which no TOML integer holds, goes as its digits
//! (which the core takes for `seed`), and [`whole_numbers`] reads `4.0` as the count 4.

use crate::errors::{UNSIGNED, value_error};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// The deepest nesting a field's value may have: a matrix of rows is 2 levels; a table of
/// them a few more. Deeper (or a list that contains itself) is an error, not a stack overflow.
const MAX_DEPTH: usize = 8;

/// `value` as TOML, or `None` for Python's `None` (the field takes its default): bool, int,
/// float, str, a list or tuple (or NumPy array) of them, or a dict; anything else is a
/// `ValueError` naming `field`. The `seed` takes any int from 0 to 2⁶⁴ − 1.
pub fn field_value(field: &str, value: &Bound<'_, PyAny>) -> PyResult<Option<toml::Value>> {
    if value.is_none() {
        return Ok(None);
    }
    if field == "seed" && value.is_instance_of::<PyInt>() && !value.is_instance_of::<PyBool>() {
        let seed: u64 = value
            .extract()
            .map_err(|_| value_error(format!("seed: must be {UNSIGNED}, got {value}")))?;
        // The core reads a seed beyond a TOML integer's range from its decimal digits.
        return Ok(Some(i64::try_from(seed).map_or_else(
            |_| toml::Value::String(seed.to_string()),
            toml::Value::Integer,
        )));
    }
    to_toml(field, value, 0).map(Some)
}

/// `value` with every float that is a whole number (`4.0`, as NumPy's float arrays hold
/// counts) as that integer, or `None` when it holds no such float.
pub fn whole_numbers(value: &toml::Value) -> Option<toml::Value> {
    // 2⁶³: the first float beyond a TOML integer.
    const BEYOND: f64 = 9_223_372_036_854_775_808.0;
    match value {
        toml::Value::Float(x) if x.fract() == 0.0 && x.abs() < BEYOND => {
            Some(toml::Value::Integer(*x as i64))
        }
        toml::Value::Array(items) => {
            let converted: Vec<Option<toml::Value>> = items.iter().map(whole_numbers).collect();
            converted.iter().any(Option::is_some).then(|| {
                let items = items.iter().zip(converted);
                toml::Value::Array(
                    items
                        .map(|(old, new)| new.unwrap_or_else(|| old.clone()))
                        .collect(),
                )
            })
        }
        toml::Value::Table(table) => {
            let mut changed = false;
            let table = table
                .iter()
                .map(|(k, v)| {
                    let new = whole_numbers(v);
                    changed |= new.is_some();
                    (k.clone(), new.unwrap_or_else(|| v.clone()))
                })
                .collect();
            changed.then_some(toml::Value::Table(table))
        }
        _ => None,
    }
}

fn to_toml(field: &str, value: &Bound<'_, PyAny>, depth: usize) -> PyResult<toml::Value> {
    if depth > MAX_DEPTH {
        return Err(value_error(format!(
            "{field}: the value is nested more than {MAX_DEPTH} levels deep (or contains itself)"
        )));
    }
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        return value
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| {
                value_error(format!(
                    "{field}: the integer {value} is beyond a file's integers, −2⁶³ … 2⁶³ − 1"
                ))
            });
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if value.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(value.extract()?));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for item in value.try_iter()? {
            items.push(to_toml(field, &item?, depth + 1)?);
        }
        return Ok(toml::Value::Array(items));
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in dict.iter() {
            let key: String = k
                .extract()
                .map_err(|_| value_error(format!("{field}: a key that is not a string")))?;
            let inner = to_toml(&format!("{field}.{key}"), &v, depth + 1)?;
            table.insert(key, inner);
        }
        return Ok(toml::Value::Table(table));
    }
    // NumPy scalars and arrays: as the Python value they stand for.
    if value.hasattr("tolist")? {
        let plain = value.call_method0("tolist")?;
        if !plain.is(value) {
            return to_toml(field, &plain, depth + 1);
        }
    }
    Err(value_error(format!(
        "{field}: a value of type {} cannot be a field's value (bool, int, float, str, a \
         list of them, or None for the default)",
        value.get_type().name()?
    )))
}
