//! Trigger: when the leader transmits — the paper's event trigger (Sec. III-B, SPEC 7) and
//! the baseline's periodic schedule (Sec. IV, SPEC 8), behind one interface.
//!
//! ```text
//! E[L_k]  = êᵀPê + tr(CᵀPC Σ)
//! E[ΔL_k] = aᵀPa + tr(P(CAΣAᵀCᵀ + CBQ_uBᵀCᵀ + W_F + CW_LCᵀ)) − êᵀPê − tr(CᵀPCΣ),
//!           a = (A − BK)ê + (AC − CA)x̂_L + (A − I)s̄
//! event:    send  ⇔  E[L_k] > L_max  and  E[ΔL_k] ≥ 0        (Σ = Σ_{k|k−1}: nothing sent yet)
//! periodic: send  ⇔  k = round(j·ΔT/T_s) for some j = 0, 1, 2, …
//! ```
//!
//! The exact drift follows from `e_{k+1} = (A−BK)ê + (AC−CA)x̂_L + CA(x̂_L − x_L) + (A−I)s̄
//! − CBu_L + w_F − Cw_L`; the paper's eq. (drift) treats `A` and `C` as commuting and so
//! drops the commutator term and writes `W_L` for `CW_LCᵀ`. Its `≤ 0` in the trigger is a
//! typo for `≥ 0` (SPEC 7). Both forms are kept: [`DriftForm::Exact`] by default and
//! [`DriftForm::Paper`] for comparison.

use crate::model::Model;
use crate::plant::{StateMatrix, StateVector};
use serde::{Deserialize, Serialize};

/// What a trigger sees at the start of slot k, before anything is sent this slot.
#[derive(Debug, Clone, Copy)]
pub struct SlotState<'a> {
    /// Slot index k.
    pub slot: u64,
    /// The a-priori deviation estimate `ê_k = x_F − C x̂_{k|k−1} − s̄`.
    pub deviation_estimate: &'a StateVector,
    /// The a-priori leader estimate `x̂_{k|k−1}`.
    pub leader_estimate: &'a StateVector,
    /// The a-priori covariance `Σ_{k|k−1}`.
    pub prior_covariance: &'a StateMatrix,
}

/// A transmission policy: decides, slot by slot and in order, whether the follower requests
/// the leader's state.
pub trait Trigger {
    /// Whether to transmit in this slot.
    fn decide(&mut self, model: &Model, state: &SlotState<'_>) -> bool;
}

/// Which expression of the expected drift the event trigger uses (SPEC 7).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriftForm {
    /// The exact one-step drift, with the commutator term `(AC − CA)x̂_L`.
    #[default]
    Exact,
    /// The paper's eq. (drift), which treats `A` and `C` as commuting.
    Paper,
}

/// The paper's event trigger (Sec. III-B): send when the expected Lyapunov function exceeds
/// `L_max` and the expected drift without a transmission is not negative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventTrigger {
    /// The threshold `L_max` on `E[L_k]`.
    pub l_max: f64,
    /// The drift expression used.
    pub drift: DriftForm,
}

impl Trigger for EventTrigger {
    fn decide(&mut self, model: &Model, state: &SlotState<'_>) -> bool {
        if expected_lyapunov(model, state.deviation_estimate, state.prior_covariance) <= self.l_max
        {
            return false;
        }
        let drift = match self.drift {
            DriftForm::Exact => expected_drift(
                model,
                state.deviation_estimate,
                state.leader_estimate,
                state.prior_covariance,
            ),
            DriftForm::Paper => {
                expected_drift_paper(model, state.deviation_estimate, state.prior_covariance)
            }
        };
        drift >= 0.0
    }
}

/// The baseline's periodic schedule (SPEC 8): transmit at slots `round(j·interval)`,
/// `j = 0, 1, 2, …`, which realises a non-integer average interval `ΔT/T_s` exactly in the
/// long run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodicSchedule {
    interval: f64,
    next_index: u64,
}

impl PeriodicSchedule {
    /// A schedule with average interval `interval = ΔT/T_s` slots; `None` unless
    /// `interval ≥ 1` (at most one transmission per slot). An infinite interval never
    /// transmits: the periodic match of a scheme that never transmitted.
    pub fn new(interval: f64) -> Option<Self> {
        (interval >= 1.0).then_some(Self {
            interval,
            next_index: 0,
        })
    }

    /// The average interval in slots.
    pub fn interval(&self) -> f64 {
        self.interval
    }

    fn slot_of(&self, j: u64) -> u64 {
        (j as f64 * self.interval).round() as u64
    }
}

impl Trigger for PeriodicSchedule {
    fn decide(&mut self, _model: &Model, state: &SlotState<'_>) -> bool {
        if self.interval.is_infinite() {
            return false;
        }
        // Slots are visited in order; skip indices whose slot already passed (a schedule
        // first consulted mid-run), then send if this slot is the next one due.
        while self.slot_of(self.next_index) < state.slot {
            self.next_index += 1;
        }
        if self.slot_of(self.next_index) == state.slot {
            self.next_index += 1;
            true
        } else {
            false
        }
    }
}

/// The expected Lyapunov function `E[L_k] = êᵀPê + tr(CᵀPCΣ)` over the follower's
/// uncertainty about the leader (Sec. III-B).
pub fn expected_lyapunov(
    model: &Model,
    deviation_estimate: &StateVector,
    covariance: &StateMatrix,
) -> f64 {
    model.lyapunov(deviation_estimate) + model.sparse.observed_weight.frobenius_dot(covariance)
}

/// The exact expected drift `E[L(e_{k+1})] − E[L(e_k)]` when `Σ` is the covariance of the
/// leader estimate after this slot's (possible) update (SPEC 7; module docs).
pub fn expected_drift(
    model: &Model,
    deviation_estimate: &StateVector,
    leader_estimate: &StateVector,
    covariance: &StateMatrix,
) -> f64 {
    let mean_next = model.closed_loop * deviation_estimate
        + model.commutator * leader_estimate
        + model.offset_drift;
    model.lyapunov(&mean_next) - model.lyapunov(deviation_estimate)
        + model
            .drift_covariance_weight
            .component_mul(covariance)
            .sum()
        + model.drift_noise_term
}

/// The paper's eq. (drift) verbatim, for comparison with [`expected_drift`]: it omits
/// `(AC − CA)x̂_L` and uses `tr(P(W_F + W_L))` for the plant-noise term.
pub fn expected_drift_paper(
    model: &Model,
    deviation_estimate: &StateVector,
    covariance: &StateMatrix,
) -> f64 {
    let p = model.params();
    let c = &p.formation_selector;
    let pw = &p.lyapunov_weight;
    let cb = c * model.b;
    let noise = (pw * (p.follower_noise + p.leader_noise)).trace()
        + (cb.transpose() * pw * cb * p.leader_input_covariance).trace();
    let mean_next = model.closed_loop * deviation_estimate + model.offset_drift;
    model.lyapunov(&mean_next) - model.lyapunov(deviation_estimate)
        + model
            .drift_covariance_weight
            .component_mul(covariance)
            .sum()
        + noise
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state<'a>(
        slot: u64,
        e: &'a StateVector,
        x: &'a StateVector,
        s: &'a StateMatrix,
    ) -> SlotState<'a> {
        SlotState {
            slot,
            deviation_estimate: e,
            leader_estimate: x,
            prior_covariance: s,
        }
    }

    #[test]
    fn periodic_schedule_rounds_multiples_of_the_interval() {
        let model = Model::paper();
        let (e, x, s) = (
            StateVector::zeros(),
            StateVector::zeros(),
            StateMatrix::zeros(),
        );
        let mut schedule = PeriodicSchedule::new(2.5).unwrap();
        let sent: Vec<u64> = (0..12)
            .filter(|&k| schedule.decide(&model, &state(k, &e, &x, &s)))
            .collect();
        // round(j·2.5) for j = 0..4 with halves away from zero: 0, 3 (2.5), 5, 8 (7.5), 10.
        assert_eq!(sent, vec![0, 3, 5, 8, 10]);
        let mut every = PeriodicSchedule::new(1.0).unwrap();
        assert!((0..50).all(|k| every.decide(&model, &state(k, &e, &x, &s))));
        assert!(PeriodicSchedule::new(0.5).is_none());
        assert!(PeriodicSchedule::new(f64::NAN).is_none());
        let mut never = PeriodicSchedule::new(f64::INFINITY).unwrap();
        assert!((0..50).all(|k| !never.decide(&model, &state(k, &e, &x, &s))));
    }

    #[test]
    fn long_run_rate_of_the_schedule_is_the_interval() {
        let model = Model::paper();
        let (e, x, s) = (
            StateVector::zeros(),
            StateVector::zeros(),
            StateMatrix::zeros(),
        );
        let interval = 7.3;
        let mut schedule = PeriodicSchedule::new(interval).unwrap();
        let slots = 100_000u64;
        let sent = (0..slots)
            .filter(|&k| schedule.decide(&model, &state(k, &e, &x, &s)))
            .count();
        assert_eq!(sent as u64, (slots as f64 / interval).floor() as u64 + 1);
    }

    /// The event trigger is exactly the conjunction of its two conditions.
    #[test]
    fn event_trigger_sends_iff_above_threshold_and_drift_not_negative() {
        let model = Model::paper();
        let x = StateVector::zeros();
        let sigma = StateMatrix::identity() * 1e-3;
        let mut lcg = 12345u64;
        let mut next = move || {
            lcg = lcg
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((lcg >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let (mut sent, mut held) = (0, 0);
        for slot in 0..2000 {
            let e = StateVector::from_fn(|_, _| 1.5 * next());
            let l = expected_lyapunov(&model, &e, &sigma);
            let drift = expected_drift(&model, &e, &x, &sigma);
            let mut trigger = EventTrigger {
                l_max: 1.0,
                drift: DriftForm::Exact,
            };
            let decision = trigger.decide(&model, &state(slot, &e, &x, &sigma));
            assert_eq!(decision, l > 1.0 && drift >= 0.0);
            if decision { sent += 1 } else { held += 1 }
        }
        // Both branches were exercised.
        assert!(sent > 50 && held > 50, "sent {sent}, held {held}");
    }
}
