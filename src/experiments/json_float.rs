//! Floats that may be infinite, in the JSON of run records and unit files: `serde_json`
//! writes a non-finite float as `null` and cannot read that back as a number, so a threshold
//! calibrated to a reference that never sent (`L_max = ∞`) or the interval matched to it
//! would make a record unreadable. These write `"inf"`, `"-inf"` or `"nan"` instead and read
//! both forms; finite values are written exactly as before.

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serializer};
use std::fmt;

fn write<S: Serializer>(v: f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(v)
    } else if v.is_nan() {
        s.serialize_str("nan")
    } else if v > 0.0 {
        s.serialize_str("inf")
    } else {
        s.serialize_str("-inf")
    }
}

struct FloatVisitor;

impl Visitor<'_> for FloatVisitor {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number, \"inf\", \"-inf\" or \"nan\"")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        match v {
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            "nan" => Ok(f64::NAN),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

/// `#[serde(with = "json_float::plain")]` for an `f64`.
pub mod plain {
    use super::*;

    /// Writes `v`, non-finite as a string.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        write(*v, s)
    }

    /// Reads a number or one of the strings.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        d.deserialize_any(FloatVisitor)
    }
}

/// `#[serde(with = "json_float::optional")]` for an `Option<f64>` (`null` is `None`).
pub mod optional {
    use super::*;

    /// Writes `v`, `None` as `null`, non-finite as a string.
    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => write(*x, s),
            None => s.serialize_none(),
        }
    }

    /// Reads `null`, a number or one of the strings.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        #[derive(Deserialize)]
        struct Wrapped(#[serde(with = "super::plain")] f64);
        Ok(Option::<Wrapped>::deserialize(d)?.map(|w| w.0))
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Record {
        #[serde(with = "super::plain")]
        x: f64,
        #[serde(with = "super::optional")]
        y: Option<f64>,
    }

    #[test]
    fn non_finite_values_round_trip_and_finite_ones_are_unchanged() {
        for (x, y) in [
            (f64::INFINITY, Some(f64::NEG_INFINITY)),
            (0.1 + 0.2, None),
            (-1e-300, Some(12.5)),
        ] {
            let json = serde_json::to_string(&Record { x, y }).unwrap();
            let back: Record = serde_json::from_str(&json).unwrap();
            assert_eq!(back, Record { x, y }, "{json}");
        }
        let nan: Record = serde_json::from_str(r#"{"x":"nan","y":"inf"}"#).unwrap();
        assert!(nan.x.is_nan() && nan.y == Some(f64::INFINITY));
        // Finite values are written as serde_json writes any f64, so old records still read.
        assert_eq!(
            serde_json::to_string(&Record {
                x: 0.5,
                y: Some(3.0)
            })
            .unwrap(),
            r#"{"x":0.5,"y":3.0}"#
        );
        assert!(serde_json::from_str::<Record>(r#"{"x":"big","y":null}"#).is_err());
    }
}
