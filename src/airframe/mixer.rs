//! The paper's input mapped onto the rotors, with the altitude and yaw holds the paper's
//! planar model leaves out (issue 27).
//!
//! ```text
//! n₁² − n₂² = u₁/θ₁,   n₃² − n₄² = u₂/θ₂                        (Sec. II-D's definition of u)
//! k_f Σ nᵢ² cos ϑ cos φ = m (g + a_z),   a_z = −k_z z − d_z ż       (altitude hold)
//! k_m (n₁² + n₂² − n₃² − n₄²) = J_z (−k_ψ ψ − d_ψ ψ̇)              (yaw hold)
//! ```
//!
//! Four equations in the four `nᵢ²`, solved exactly, then each speed clipped to
//! `[n_min, n_max]`; a clipped rotor is a saturated slot.

use super::params::PlantParams;
use super::rigid_body::OutOfPlane;
use crate::plant::InputVector;

/// The rotor commands of one slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorCommand {
    /// Commanded speeds `n₁…n₄` in rad/s, within `[n_min, n_max]`.
    pub speeds: [f64; 4],
    /// Whether any rotor's unclipped command fell outside `[n_min, n_max]`.
    pub saturated: bool,
}

/// The map from the paper's `u`, the holds' thrust and yaw torque to rotor speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer {
    inverse_gains: [f64; 2],
    weight_per_thrust: f64,
    gravity: f64,
    yaw_per_torque: f64,
    altitude: [f64; 2],
    yaw: [f64; 2],
    squared_min: f64,
    squared_max: f64,
}

/// The smallest `cos ϑ cos φ` the thrust is divided by: beyond 84° of tilt the altitude hold
/// asks for no more than ten times the hover thrust (the crash envelope ends runs long before).
const LEAST_VERTICAL: f64 = 0.1;

impl Mixer {
    /// The mixer of `params` (validated) under gravity `g`.
    pub fn new(params: &PlantParams, gravity: f64) -> Self {
        let [t1, t2] = params.input_gains();
        Self {
            inverse_gains: [1.0 / t1, 1.0 / t2],
            weight_per_thrust: params.mass / params.thrust_coefficient,
            gravity,
            yaw_per_torque: params.inertia[2] / params.torque_coefficient,
            altitude: [params.altitude_stiffness, params.altitude_damping],
            yaw: [params.yaw_stiffness, params.yaw_damping],
            squared_min: params.rotor_speed_min.powi(2),
            squared_max: params.rotor_speed_max.powi(2),
        }
    }

    /// The rotor speeds for the paper's input `u`, the out-of-plane states `rest` and the
    /// attitude's `cos ϑ cos φ` (module docs).
    pub fn command(&self, u: &InputVector, vertical: f64, rest: &OutOfPlane) -> RotorCommand {
        let climb = -self.altitude[0] * rest.height - self.altitude[1] * rest.climb;
        // Σ nᵢ² = m (g + a_z) / (k_f cos ϑ cos φ).
        let sum = self.weight_per_thrust * (self.gravity + climb) / vertical.max(LEAST_VERTICAL);
        // (n₁² + n₂²) − (n₃² + n₄²) = J_z (−k_ψ ψ − d_ψ ψ̇) / k_m.
        let yaw = self.yaw_per_torque * (-self.yaw[0] * rest.yaw - self.yaw[1] * rest.yaw_rate);
        let pitch = u[0] * self.inverse_gains[0];
        let roll = u[1] * self.inverse_gains[1];
        let (front_back, sides) = ((sum + yaw) / 2.0, (sum - yaw) / 2.0);
        let squared = [
            (front_back + pitch) / 2.0,
            (front_back - pitch) / 2.0,
            (sides + roll) / 2.0,
            (sides - roll) / 2.0,
        ];
        let mut saturated = false;
        let speeds = squared.map(|s| {
            let clipped = s.clamp(self.squared_min, self.squared_max);
            saturated |= clipped != s;
            clipped.sqrt()
        });
        RotorCommand { speeds, saturated }
    }
}
