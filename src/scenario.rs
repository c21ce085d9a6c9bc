//! Scenario: the leader's path and the initial states, which the paper leaves open (SPEC 3).
//!
//! ```text
//! nominal motion: s_x = v_c·t (agreed cruise), everything else 0
//! speed ramp:     ṡ_x = v_c · min(t/T_r, 1)                         (accelerate from rest)
//! swerve:         s_y = D/2 · (1 − cos(2π(t − t₁)/(t₂ − t₁))),  t₁ ≤ t ≤ t₂   (toward the follower)
//! ```
//!
//! Every state is expressed as the deviation from the nominal motion, as the leader
//! transmits it (Sec. IV): cruise at constant speed solves the model with `u = 0`, so the
//! deviation obeys the same dynamics and stays bounded. The tilt references are the
//! accelerations the path needs, `ϑ = s̈_x/g`, `φ = s̈_y/g`, and their rates `s⃛/g`.

use crate::plant::{STATE_DIM, StateMatrix, StateVector, index};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The leader's path and the filter's start (SPEC 3). The defaults are the calibrated
/// scenario of `guide/src/scenario.md` (also in `experiments/paper.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Cruise speed `v_c` along s_x in m/s: the agreed nominal motion.
    pub cruise_speed: f64,
    /// Duration `T_r` of the linear speed ramp from rest to cruise, in seconds.
    pub ramp_duration: f64,
    /// Lateral size `D` of the swerve toward the follower (+s_y), in metres.
    pub swerve_offset: f64,
    /// Start `t₁` of the swerve in seconds.
    pub swerve_start: f64,
    /// End `t₂` of the swerve in seconds (back on the straight line).
    pub swerve_end: f64,
    /// Simulated time in seconds.
    pub horizon: f64,
    /// The filter's initial covariance `Σ₀ = σ₀·I` (it starts at the true initial state).
    pub initial_covariance: f64,
    /// What drives the leader: its tracking controller along the path (the paper's
    /// scenario) or white noise, the filter's own model (SPEC 5's model-matched setting).
    pub leader_input: LeaderInput,
}

/// The leader's input `u_L`, which the follower does not know and its filter models as white
/// noise of covariance `Q_u` (SPEC 2, 5).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeaderInput {
    /// `u_L = −K(x_L − x_ref(t))`: the leader flies the path of this scenario (SPEC 3).
    #[default]
    Tracking,
    /// `u_L ~ N(0, Q_u)` white, and the leader's initial state drawn from the filter's prior
    /// `N(x̂₀, Σ₀)`: the setting in which the filter's model is true, so its covariance equals
    /// the error covariance exactly (SPEC 5). The path is ignored; the draws come from a
    /// stream of their own, so no other number of the realization changes.
    WhiteNoise,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            cruise_speed: 1.0,
            ramp_duration: 2.0,
            swerve_offset: 1.0,
            swerve_start: 10.0,
            swerve_end: 40.0,
            horizon: 50.0,
            initial_covariance: 1e-3,
            leader_input: LeaderInput::Tracking,
        }
    }
}

/// A scenario parameter out of range; names the field.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("scenario.{field}: {message}")]
pub struct ScenarioError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

impl Scenario {
    /// Checks every field; a scenario that passes gives finite references at all times.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let err = |field, message: &str| {
            Err(ScenarioError {
                field,
                message: message.into(),
            })
        };
        let fields = [
            ("cruise_speed", self.cruise_speed),
            ("ramp_duration", self.ramp_duration),
            ("swerve_offset", self.swerve_offset),
            ("swerve_start", self.swerve_start),
            ("swerve_end", self.swerve_end),
            ("horizon", self.horizon),
            ("initial_covariance", self.initial_covariance),
        ];
        for (field, value) in fields {
            if !value.is_finite() {
                return err(field, "must be a finite number");
            }
        }
        if self.ramp_duration <= 0.0 {
            return err("ramp_duration", "must be positive");
        }
        if self.swerve_start < 0.0 {
            return err("swerve_start", "must not be negative");
        }
        if self.swerve_end <= self.swerve_start {
            return err("swerve_end", "must be later than swerve_start");
        }
        if self.horizon <= 0.0 {
            return err("horizon", "must be positive");
        }
        if self.initial_covariance < 0.0 {
            return err("initial_covariance", "must not be negative");
        }
        Ok(())
    }

    /// Number of slots `round(horizon / T_s)` simulated with sample time `ts`.
    pub fn slots(&self, ts: f64) -> u64 {
        (self.horizon / ts).round() as u64
    }

    /// The leader's reference state at time `t` in the deviation frame (module docs).
    pub fn leader_reference(&self, t: f64, gravity: f64) -> StateVector {
        let mut x = StateVector::zeros();
        let (v, tr) = (self.cruise_speed, self.ramp_duration);
        if t < tr {
            x[index::S_X] = v * t * t / (2.0 * tr) - v * t;
            x[index::V_X] = v * t / tr - v;
            x[index::THETA] = v / (tr * gravity);
        } else {
            x[index::S_X] = -v * tr / 2.0;
        }
        let (t1, t2) = (self.swerve_start, self.swerve_end);
        if (t1..=t2).contains(&t) {
            let omega = 2.0 * std::f64::consts::PI / (t2 - t1);
            let half = self.swerve_offset / 2.0;
            let (sin, cos) = (omega * (t - t1)).sin_cos();
            x[index::S_Y] = half * (1.0 - cos);
            x[index::V_Y] = half * omega * sin;
            x[index::PHI] = half * omega * omega * cos / gravity;
            x[index::PHI_RATE] = -half * omega.powi(3) * sin / gravity;
        }
        x
    }

    /// The leader's initial state: at rest and level, so in the deviation frame its speed
    /// deviation is `−v_c`.
    pub fn leader_initial(&self) -> StateVector {
        let mut x = StateVector::zeros();
        x[index::V_X] = -self.cruise_speed;
        x
    }

    /// The follower's initial state: at rest at its formation slot, `x_F = C x_L + s̄`, so
    /// that the initial deviation is zero.
    pub fn follower_initial(&self, selector: &StateMatrix, offset: &StateVector) -> StateVector {
        selector * self.leader_initial() + offset
    }

    /// The filter's initial covariance `Σ₀ = σ₀·I`.
    pub fn initial_covariance_matrix(&self) -> StateMatrix {
        StateMatrix::identity() * self.initial_covariance
    }
}

const _: () = assert!(
    STATE_DIM == 8,
    "the scenario is written for the paper's 8-state UAV"
);

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference is a trajectory of the model: its velocity and tilt entries are the
    /// numerical derivatives of its position entries (central differences, error O(h²)).
    #[test]
    fn reference_is_kinematically_consistent() {
        let s = Scenario::default();
        let g = 9.81;
        let h = 1e-4;
        for &t in &[0.5, 1.5, 5.0, 12.0, 22.0, 27.5, 31.0, 45.0] {
            let (minus, mid, plus) = (
                s.leader_reference(t - h, g),
                s.leader_reference(t, g),
                s.leader_reference(t + h, g),
            );
            for (pos, vel) in [(index::S_X, index::V_X), (index::S_Y, index::V_Y)] {
                let numeric = (plus[pos] - minus[pos]) / (2.0 * h);
                assert!(
                    (numeric - mid[vel]).abs() < 1e-6,
                    "t={t}: d/dt of state {pos}"
                );
            }
            for (vel, angle) in [(index::V_X, index::THETA), (index::V_Y, index::PHI)] {
                let accel = (plus[vel] - minus[vel]) / (2.0 * h);
                assert!(
                    (accel - g * mid[angle]).abs() < 1e-6,
                    "t={t}: acceleration of state {vel}"
                );
            }
            for (angle, rate) in [
                (index::THETA, index::THETA_RATE),
                (index::PHI, index::PHI_RATE),
            ] {
                let jerk = (plus[angle] - minus[angle]) / (2.0 * h);
                assert!(
                    (jerk - mid[rate]).abs() < 1e-6,
                    "t={t}: rate of state {angle}"
                );
            }
        }
    }

    #[test]
    fn path_shape() {
        let s = Scenario::default();
        let g = 9.81;
        // Cruise reached after the ramp: no speed deviation, the ramp's lag T_r·v_c/2 remains.
        let cruise = s.leader_reference(s.ramp_duration + 1.0, g);
        assert_eq!(cruise[index::V_X], 0.0);
        assert!((cruise[index::S_X] + s.ramp_duration * s.cruise_speed / 2.0).abs() < 1e-12);
        // Peak of the swerve halfway, toward the follower (on the side of its formation
        // offset), and back on the line afterwards.
        let middle = (s.swerve_start + s.swerve_end) / 2.0;
        let peak = s.leader_reference(middle, g)[index::S_Y];
        assert!((peak - s.swerve_offset).abs() < 1e-12);
        let follower_side = crate::model::ModelParams::default().formation_offset[index::S_Y];
        assert!(
            peak * follower_side > 0.0,
            "the swerve goes away from the follower"
        );
        assert_eq!(s.leader_reference(s.swerve_end + 1.0, g)[index::S_Y], 0.0);
        assert_eq!(s.leader_reference(s.swerve_start - 1.0, g)[index::S_Y], 0.0);
        assert_eq!(s.slots(0.1), 500);
    }

    #[test]
    fn validation_names_the_field() {
        let bad = Scenario {
            swerve_end: 10.0,
            ..Scenario::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "swerve_end");
        let bad = Scenario {
            horizon: f64::NAN,
            ..Scenario::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "horizon");
        assert!(Scenario::default().validate().is_ok());
    }
}
