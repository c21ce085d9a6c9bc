//! The `[model]` section: Table I as written, each matrix a number, a diagonal or its rows.

use super::error::{ExperimentError, field_error};
use crate::model::{Model, ModelParams};
use crate::plant::{INPUT_DIM, STATE_DIM};
use nalgebra::{SMatrix, SVector};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;

/// A matrix as written: a number `s` (meaning `s·I`), a list of `n` numbers (a diagonal), or a
/// list of rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum MatrixValue {
    /// `s·I`.
    Scalar(f64),
    /// `diag(d)`.
    Diagonal(Vec<f64>),
    /// Full matrix, row by row.
    Rows(Vec<Vec<f64>>),
}

impl<'de> Deserialize<'de> for MatrixValue {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct MatrixVisitor;
        impl<'de> Visitor<'de> for MatrixVisitor {
            type Value = MatrixValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number (a multiple of the identity), a list of numbers (a diagonal) or a list of rows")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Scalar(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Scalar(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Scalar(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<MatrixValue, A::Error> {
                #[derive(Deserialize)]
                #[serde(untagged)]
                enum Entry {
                    Number(f64),
                    Row(Vec<f64>),
                }
                let mut numbers = Vec::new();
                let mut rows = Vec::new();
                while let Some(entry) = seq.next_element::<Entry>()? {
                    match entry {
                        Entry::Number(x) => numbers.push(x),
                        Entry::Row(r) => rows.push(r),
                    }
                }
                match (numbers.is_empty(), rows.is_empty()) {
                    (_, true) => Ok(MatrixValue::Diagonal(numbers)),
                    (true, false) => Ok(MatrixValue::Rows(rows)),
                    (false, false) => Err(de::Error::custom("mixes numbers and rows")),
                }
            }
        }
        deserializer.deserialize_any(MatrixVisitor)
    }
}

impl MatrixValue {
    pub(super) fn resolve<const R: usize, const C: usize>(
        &self,
        field: &str,
    ) -> Result<SMatrix<f64, R, C>, ExperimentError> {
        let shape = format!("{R}×{C}");
        let m = match self {
            MatrixValue::Scalar(s) if R == C => SMatrix::<f64, R, C>::identity() * *s,
            MatrixValue::Diagonal(d) if R == C && d.len() == R => {
                let mut m = SMatrix::<f64, R, C>::zeros();
                for (i, v) in d.iter().enumerate() {
                    m[(i, i)] = *v;
                }
                m
            }
            MatrixValue::Rows(rows) if rows.len() == R && rows.iter().all(|r| r.len() == C) => {
                SMatrix::<f64, R, C>::from_fn(|i, j| rows[i][j])
            }
            MatrixValue::Scalar(_) => {
                return Err(field_error(
                    field,
                    format!("must be a {shape} matrix given as rows"),
                ));
            }
            MatrixValue::Diagonal(d) => {
                return Err(field_error(
                    field,
                    format!(
                        "a diagonal of {} numbers does not fit a {shape} matrix",
                        d.len()
                    ),
                ));
            }
            MatrixValue::Rows(rows) => {
                let cols: Vec<usize> = rows.iter().map(Vec::len).collect();
                return Err(field_error(
                    field,
                    format!(
                        "{} rows of lengths {cols:?} do not fit a {shape} matrix",
                        rows.len()
                    ),
                ));
            }
        };
        if m.iter().any(|v| !v.is_finite()) {
            return Err(field_error(field, "contains a non-finite number"));
        }
        Ok(m)
    }
}

/// Table I as written; every field defaults to the paper's value.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSection {
    /// `T_s` in seconds.
    pub sample_time: f64,
    /// `g` in m/s².
    pub gravity: f64,
    /// `Ã` (8×8 rows); absent: the UAV model.
    pub continuous_a: Option<MatrixValue>,
    /// `B̃` (8×2 rows); absent: the UAV model.
    pub continuous_b: Option<MatrixValue>,
    /// `C` (8×8).
    pub formation_selector: MatrixValue,
    /// `s̄` (8 numbers).
    pub formation_offset: Vec<f64>,
    /// `P` (8×8).
    pub lyapunov_weight: MatrixValue,
    /// `Q` (8×8).
    pub state_weight: MatrixValue,
    /// `R` (2×2).
    pub input_weight: MatrixValue,
    /// `W_L` (8×8).
    pub leader_noise: MatrixValue,
    /// `W_F` (8×8).
    pub follower_noise: MatrixValue,
    /// `Q_u` (2×2).
    pub leader_input_covariance: MatrixValue,
}

impl Default for ModelSection {
    fn default() -> Self {
        let p = ModelParams::default();
        let diag = |m: &nalgebra::SMatrix<f64, STATE_DIM, STATE_DIM>| {
            MatrixValue::Diagonal(m.diagonal().iter().copied().collect())
        };
        Self {
            sample_time: p.sample_time,
            gravity: p.gravity,
            continuous_a: None,
            continuous_b: None,
            formation_selector: diag(&p.formation_selector),
            formation_offset: p.formation_offset.iter().copied().collect(),
            lyapunov_weight: diag(&p.lyapunov_weight),
            state_weight: MatrixValue::Scalar(p.state_weight[(0, 0)]),
            input_weight: MatrixValue::Scalar(p.input_weight[(0, 0)]),
            leader_noise: MatrixValue::Scalar(p.leader_noise[(0, 0)]),
            follower_noise: MatrixValue::Scalar(p.follower_noise[(0, 0)]),
            leader_input_covariance: MatrixValue::Scalar(p.leader_input_covariance[(0, 0)]),
        }
    }
}

impl ModelSection {
    pub(super) fn resolve(&self) -> Result<Model, ExperimentError> {
        let f = |name: &str| format!("model.{name}");
        if self.formation_offset.len() != STATE_DIM {
            return Err(field_error(
                f("formation_offset"),
                format!(
                    "must have {STATE_DIM} entries, has {}",
                    self.formation_offset.len()
                ),
            ));
        }
        let params = ModelParams {
            sample_time: self.sample_time,
            gravity: self.gravity,
            continuous_a: self
                .continuous_a
                .as_ref()
                .map(|m| m.resolve(&f("continuous_a")))
                .transpose()?,
            continuous_b: self
                .continuous_b
                .as_ref()
                .map(|m| m.resolve::<STATE_DIM, INPUT_DIM>(&f("continuous_b")))
                .transpose()?,
            formation_selector: self.formation_selector.resolve(&f("formation_selector"))?,
            formation_offset: SVector::from_column_slice(&self.formation_offset),
            lyapunov_weight: self.lyapunov_weight.resolve(&f("lyapunov_weight"))?,
            state_weight: self.state_weight.resolve(&f("state_weight"))?,
            input_weight: self.input_weight.resolve(&f("input_weight"))?,
            leader_noise: self.leader_noise.resolve(&f("leader_noise"))?,
            follower_noise: self.follower_noise.resolve(&f("follower_noise"))?,
            leader_input_covariance: self
                .leader_input_covariance
                .resolve(&f("leader_input_covariance"))?,
        };
        Ok(Model::new(params)?)
    }
}
