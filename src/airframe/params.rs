//! The `[plant]` section: which plant flies, and the airframe, hold loops, integration and
//! air it flies with (issue 27).
//!
//! ```text
//! hover:  4 k_f n_h² = m g          θ₁ = l k_f / J_y,   θ₂ = l k_f / J_x   (ϑ̈ = u at hover)
//! ```
//!
//! The default airframe is the Crazyflie 2.x of RotorPy (Folk, Paulos & Kumar 2023,
//! `rotorpy/vehicles/crazyflie_params.py`), whose rotor constants come from Förster's
//! identification (ETH Zürich 2015); each field names its source.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Which plant a scheme flies on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The paper's linearised hover model `s̈ = g·ϑ, ϑ̈ = u` (Sec. II-D), discretised exactly.
    #[default]
    Linear,
    /// The quadrotor of [`super::rigid_body`]: Newton–Euler, rotors, drag and wind, flown
    /// by the same linear design.
    RigidBody,
}

impl PlantKind {
    /// Every plant, in the order of the docs.
    pub const ALL: [PlantKind; 2] = [PlantKind::Linear, PlantKind::RigidBody];

    /// The plant's name in experiment files.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Linear => "linear",
            PlantKind::RigidBody => "rigid_body",
        }
    }

    /// Whether this is the paper's plant (serde's `skip_serializing_if`).
    pub fn is_linear(&self) -> bool {
        *self == PlantKind::Linear
    }
}

/// A `[plant]` field out of range; names the field.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("plant.{field}: {message}")]
pub struct PlantError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

/// The `[plant]` section: the default plant of every scheme and the rigid body's parameters,
/// in SI units (rotor speeds in rad/s). The linear plant reads none of the airframe fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// The plant of every scheme that does not name its own (`[[scheme]] plant`).
    pub model: PlantKind,
    /// Mass `m` in kg (RotorPy: 0.03).
    pub mass: f64,
    /// Principal moments of inertia `[J_x, J_y, J_z]` in kg·m² (RotorPy: 1.43e-5, 1.43e-5,
    /// 2.89e-5).
    pub inertia: [f64; 3],
    /// Distance `l` from the centre of mass to each rotor in m ("+" configuration; RotorPy's
    /// arm length 0.043).
    pub arm: f64,
    /// Thrust coefficient `k_f` in N/(rad/s)²: a rotor's thrust is `k_f n²` (RotorPy after
    /// Förster 2015: 2.3e-8).
    pub thrust_coefficient: f64,
    /// Drag-torque coefficient `k_m` in N·m/(rad/s)²: a rotor's reaction torque is `k_m n²`
    /// (RotorPy after Förster 2015: 7.8e-10).
    pub torque_coefficient: f64,
    /// Lowest rotor speed `n_min` in rad/s (RotorPy: 0).
    pub rotor_speed_min: f64,
    /// Highest rotor speed `n_max` in rad/s (RotorPy: 2500).
    pub rotor_speed_max: f64,
    /// Time constant `τ_m` of the first-order motor lag `ṅ = (n_cmd − n)/τ_m` in s; 0 makes
    /// the rotors follow their command at once (RotorPy: 0.072).
    pub motor_time_constant: f64,
    /// Motor efficiency `η` in (0, 1]: the propulsion energy is `∫ Σᵢ k_m nᵢ³ dt / η`, shaft
    /// power over efficiency. 0.5 is an assumption of this model, not a measured value; set
    /// it from the motor's datasheet.
    pub motor_efficiency: f64,
    /// Parasitic drag `c_D` in N/(m/s)²: the force `−c_D ‖v_a‖ v_a` on airspeed `v_a`
    /// (RotorPy's earlier releases: `c_Dx = c_Dy` = 0.5e-2, taken isotropic here).
    pub drag_coefficient: f64,
    /// RK4 substeps per sample time `T_s`; the inputs are held over the slot (Sec. II-D's
    /// zero-order hold). Two are converged to 3e-4 of 64 in every metric
    /// (`two_substeps_are_converged` in `tests/airframe.rs`).
    pub substeps: u32,
    /// Altitude hold `a_z = −k_z (z − z_ref) − d_z ż`: stiffness `k_z` in s⁻².
    pub altitude_stiffness: f64,
    /// Altitude hold: damping `d_z` in s⁻¹ (with 4 s⁻² critically damped at 2 rad/s).
    pub altitude_damping: f64,
    /// Yaw hold `τ_z = J_z (−k_ψ ψ − d_ψ ψ̇)`: stiffness `k_ψ` in s⁻².
    pub yaw_stiffness: f64,
    /// Yaw hold: damping `d_ψ` in s⁻¹.
    pub yaw_damping: f64,
    /// The attitude envelope in degrees: a vehicle tilted further from upright has crashed,
    /// and its realization ends there.
    pub crash_tilt_deg: f64,
    /// Height above ground in m that sets Dryden's scale lengths and intensities.
    pub altitude: f64,
    /// Turbulence: the wind speed `W₂₀` at 20 ft in m/s (MIL-F-8785C: light 7.7 (15 kt),
    /// moderate 15.4 (30 kt), severe 23.2 (45 kt)); 0 is calm air.
    pub turbulence: f64,
    /// Steady wind along s_x in m/s (positive blows along the flight direction).
    pub wind_x: f64,
    /// Steady wind along s_y in m/s.
    pub wind_y: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            model: PlantKind::Linear,
            mass: 0.03,
            inertia: [1.43e-5, 1.43e-5, 2.89e-5],
            arm: 0.043,
            thrust_coefficient: 2.3e-8,
            torque_coefficient: 7.8e-10,
            rotor_speed_min: 0.0,
            rotor_speed_max: 2500.0,
            motor_time_constant: 0.072,
            motor_efficiency: 0.5,
            drag_coefficient: 0.5e-2,
            substeps: 2,
            altitude_stiffness: 4.0,
            altitude_damping: 4.0,
            yaw_stiffness: 4.0,
            yaw_damping: 4.0,
            crash_tilt_deg: 60.0,
            altitude: 10.0,
            turbulence: 0.0,
            wind_x: 0.0,
            wind_y: 0.0,
        }
    }
}

/// The most RK4 substeps per slot: beyond this the integration error is far below rounding.
pub const MAX_SUBSTEPS: u32 = 1000;

/// The top of Dryden's low-altitude form (1000 ft), the only one [`super::wind`] has.
pub const DRYDEN_HIGHEST_M: f64 = 304.8;

impl PlantParams {
    /// Checks every field for gravity `g`, naming the offending one; a section that passes
    /// can hover and integrates without a division by zero.
    pub fn validate(&self, gravity: f64) -> Result<(), PlantError> {
        let err = |field, message: String| Err(PlantError { field, message });
        let [jx, jy, jz] = self.inertia;
        let numbers = [
            ("mass", self.mass),
            ("inertia", jx),
            ("inertia", jy),
            ("inertia", jz),
            ("arm", self.arm),
            ("thrust_coefficient", self.thrust_coefficient),
            ("torque_coefficient", self.torque_coefficient),
            ("rotor_speed_min", self.rotor_speed_min),
            ("rotor_speed_max", self.rotor_speed_max),
            ("motor_time_constant", self.motor_time_constant),
            ("motor_efficiency", self.motor_efficiency),
            ("drag_coefficient", self.drag_coefficient),
            ("altitude_stiffness", self.altitude_stiffness),
            ("altitude_damping", self.altitude_damping),
            ("yaw_stiffness", self.yaw_stiffness),
            ("yaw_damping", self.yaw_damping),
            ("crash_tilt_deg", self.crash_tilt_deg),
            ("altitude", self.altitude),
            ("turbulence", self.turbulence),
            ("wind_x", self.wind_x),
            ("wind_y", self.wind_y),
        ];
        for (field, value) in numbers {
            if !value.is_finite() {
                return err(field, format!("must be a finite number, got {value}"));
            }
        }
        let positive = [
            ("mass", self.mass),
            ("inertia", jx.min(jy).min(jz)),
            ("arm", self.arm),
            ("thrust_coefficient", self.thrust_coefficient),
            ("torque_coefficient", self.torque_coefficient),
            ("altitude_stiffness", self.altitude_stiffness),
            ("altitude_damping", self.altitude_damping),
            ("yaw_stiffness", self.yaw_stiffness),
            ("yaw_damping", self.yaw_damping),
            ("altitude", self.altitude),
        ];
        for (field, value) in positive {
            if value <= 0.0 {
                return err(field, format!("must be positive, got {value}"));
            }
        }
        let non_negative = [
            ("rotor_speed_min", self.rotor_speed_min),
            ("motor_time_constant", self.motor_time_constant),
            ("drag_coefficient", self.drag_coefficient),
            ("turbulence", self.turbulence),
        ];
        for (field, value) in non_negative {
            if value < 0.0 {
                return err(field, format!("must not be negative, got {value}"));
            }
        }
        if self.rotor_speed_min >= self.rotor_speed_max {
            return err(
                "rotor_speed_max",
                format!(
                    "must exceed rotor_speed_min = {}, got {}",
                    self.rotor_speed_min, self.rotor_speed_max
                ),
            );
        }
        if !(self.motor_efficiency > 0.0 && self.motor_efficiency <= 1.0) {
            return err(
                "motor_efficiency",
                format!("must lie in (0, 1], got {}", self.motor_efficiency),
            );
        }
        if !(self.crash_tilt_deg > 0.0 && self.crash_tilt_deg < 90.0) {
            return err(
                "crash_tilt_deg",
                format!("must lie in (0, 90) degrees, got {}", self.crash_tilt_deg),
            );
        }
        if self.turbulence > 0.0 && self.altitude > DRYDEN_HIGHEST_M {
            return err(
                "altitude",
                format!(
                    "the low-altitude Dryden form holds up to 1000 ft ({DRYDEN_HIGHEST_M} m), got {} m",
                    self.altitude
                ),
            );
        }
        if self.substeps == 0 || self.substeps > MAX_SUBSTEPS {
            return err(
                "substeps",
                format!(
                    "must be between 1 and {MAX_SUBSTEPS}, got {}",
                    self.substeps
                ),
            );
        }
        let weight = self.mass * gravity;
        let (most, least) = (
            4.0 * self.thrust_coefficient * self.rotor_speed_max.powi(2),
            4.0 * self.thrust_coefficient * self.rotor_speed_min.powi(2),
        );
        if weight >= most {
            return err(
                "rotor_speed_max",
                format!(
                    "hover is infeasible: the weight m·g = {weight:.4} N is at least the most \
                     thrust 4·k_f·n_max² = {most:.4} N"
                ),
            );
        }
        if weight <= least {
            return err(
                "rotor_speed_min",
                format!(
                    "hover is infeasible: the least thrust 4·k_f·n_min² = {least:.4} N is at \
                     least the weight m·g = {weight:.4} N"
                ),
            );
        }
        Ok(())
    }

    /// The rotor speed `n_h = √(m g / (4 k_f))` at which the four rotors carry the weight.
    pub fn hover_speed(&self, gravity: f64) -> f64 {
        (self.mass * gravity / (4.0 * self.thrust_coefficient)).sqrt()
    }

    /// The paper's input gains `[θ₁, θ₂]` of `u = [θ₁(n₁² − n₂²), θ₂(n₃² − n₄²)]` (Sec. II-D)
    /// that make `ϑ̈ = u₁` and `φ̈ = u₂` at hover: `θ₁ = l k_f/J_y` (rotors 1, 2 on the s_x
    /// axis pitch the body) and `θ₂ = l k_f/J_x`.
    pub fn input_gains(&self) -> [f64; 2] {
        let lever = self.arm * self.thrust_coefficient;
        [lever / self.inertia[1], lever / self.inertia[0]]
    }
}
