//! The `[[scheme]]` sections: each scheme's trigger, precoder and the scheme it is matched
//! to, as written, and their resolution into [`SchemeSpec`]s.

use super::ExperimentFile;
use super::error::{ExperimentError, check_name, field_error};
use crate::experiments::{IntervalSpec, SchemeSpec, TriggerSpec};
use crate::simulation::PrecoderKind;
use crate::trigger::DriftForm;
use serde::{Deserialize, Serialize};

/// Which trigger a scheme uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerKind {
    /// The event trigger with the sweep point's `L_max`.
    Event,
    /// `E[L] > L_max` alone (SPEC 11).
    Threshold,
    /// `tr(CᵀPCΣ) > L_max` (SPEC 11).
    EstimationError,
    /// Periodic transmission.
    Periodic,
}

/// A periodic interval as written: a number of slots, or the name of an earlier scheme.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum IntervalValue {
    /// A fixed average interval in slots.
    Slots(f64),
    /// The average interval of the named scheme at the same point.
    Scheme(String),
}

/// A scheme as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SchemeSection {
    /// The scheme's name in outputs (`scheme` column).
    pub name: String,
    /// `event`, `threshold`, `estimation_error` or `periodic`.
    pub trigger: TriggerKind,
    /// `lyapunov_drift`, `water_filling`, `widely_linear`, `equal_power` or
    /// `water_filling_aligned`.
    pub precoder: PrecoderKind,
    /// Event trigger only: `exact` (default) or `paper`.
    pub drift: Option<DriftForm>,
    /// Periodic trigger only: slots, or the name of another scheme to match.
    pub interval: Option<IntervalValue>,
    /// Event, threshold or estimation-error trigger only: the name of another scheme whose
    /// average interval this one's `L_max` is calibrated to, at every point.
    pub match_interval: Option<String>,
}

impl ExperimentFile {
    pub(super) fn resolve_schemes(&self) -> Result<Vec<SchemeSpec>, ExperimentError> {
        if self.schemes.is_empty() {
            return Err(field_error("scheme", "at least one scheme is needed"));
        }
        let mut out: Vec<SchemeSpec> = Vec::new();
        for (i, s) in self.schemes.iter().enumerate() {
            let at = |f: &str| format!("scheme[{i}].{f}");
            check_name(&at("name"), &s.name)?;
            if out.iter().any(|o| o.name == s.name) {
                return Err(field_error(
                    at("name"),
                    format!("\"{}\" is used twice", s.name),
                ));
            }
            if s.drift.is_some() && s.trigger != TriggerKind::Event {
                return Err(field_error(
                    at("drift"),
                    "only event-triggered schemes have a drift form",
                ));
            }
            if s.interval.is_some() && s.trigger != TriggerKind::Periodic {
                return Err(field_error(
                    at("interval"),
                    "only periodic schemes have an interval",
                ));
            }
            if s.match_interval.is_some() && s.trigger == TriggerKind::Periodic {
                return Err(field_error(
                    at("match_interval"),
                    "a periodic scheme matches another with interval = \"<scheme>\"",
                ));
            }
            let other = |field: &str, name: &str| -> Result<usize, ExperimentError> {
                match self.schemes.iter().position(|o| o.name == name) {
                    Some(index) if index != i => Ok(index),
                    Some(_) => Err(field_error(at(field), "a scheme cannot match itself")),
                    None => Err(field_error(
                        at(field),
                        format!("\"{name}\" is not the name of a scheme"),
                    )),
                }
            };
            let trigger = match s.trigger {
                TriggerKind::Event => TriggerSpec::Event {
                    drift: s.drift.unwrap_or_default(),
                },
                TriggerKind::Threshold => TriggerSpec::Threshold,
                TriggerKind::EstimationError => TriggerSpec::EstimationError,
                TriggerKind::Periodic => match &s.interval {
                    None => {
                        return Err(field_error(
                            at("interval"),
                            "a periodic scheme needs an interval",
                        ));
                    }
                    Some(IntervalValue::Slots(v)) => {
                        if !(v.is_finite() && *v >= 1.0) {
                            return Err(field_error(
                                at("interval"),
                                format!("must be a finite number ≥ 1 slot, got {v}"),
                            ));
                        }
                        TriggerSpec::Periodic(IntervalSpec::Slots(*v))
                    }
                    Some(IntervalValue::Scheme(name)) => {
                        TriggerSpec::Periodic(IntervalSpec::MatchedTo(other("interval", name)?))
                    }
                },
            };
            let match_interval = s
                .match_interval
                .as_deref()
                .map(|name| other("match_interval", name))
                .transpose()?;
            out.push(SchemeSpec {
                name: s.name.clone(),
                trigger,
                precoder: s.precoder,
                match_interval,
            });
        }
        Ok(out)
    }
}
