//! The quadrotor as a rigid body (issue 27): Newton–Euler with rotors, motor lag and drag,
//! integrated by fixed-step RK4 with the rotor commands held over the slot.
//!
//! ```text
//! ṗ = v,   m v̇ = R(q)·[0, 0, k_f Σnᵢ²] − m g e_z − c_D ‖v − w‖ (v − w)
//! q̇ = ½ q ⊗ (0, Ω),   J Ω̇ = τ − Ω × JΩ,   ṅᵢ = (n_cmd,i − nᵢ)/τ_m,   Ė = Σ k_m nᵢ³ / η
//! τ = [l k_f (n₄² − n₃²), l k_f (n₁² − n₂²), k_m (n₁² + n₂² − n₃² − n₄²)]
//! ```
//!
//! The world frame has x along the flight direction (the paper's s_x), y toward the
//! follower's side (s_y) and z up. The rotors sit in a "+": 1 at −x, 2 at +x, 3 at −y,
//! 4 at +y, so that `u₁ ∝ n₁² − n₂²` pitches the nose down toward +x (ϑ > 0 accelerates
//! along +s_x, as `s̈_x = g ϑ`) and `u₂ ∝ n₃² − n₄²` rolls toward +y (the paper's φ is
//! minus the roll angle about x, so that `s̈_y = g φ`). Rotors 1, 2 spin one way, 3, 4 the
//! other, so their drag torques cancel at hover. The attitude is the unit quaternion `q`
//! (body to world, renormalised after every substep); Euler angles appear only where the
//! paper's 8 states are read off ([`paper_state`]) or written ([`embed`]).

use super::params::PlantParams;
use crate::plant::{StateVector, index};
use nalgebra::{SVector, UnitQuaternion, Vector3};

/// Entries of the full state: position 3, velocity 3, quaternion 4 (w, i, j, k), body
/// rates 3, rotor speeds 4 and the propulsion energy spent so far.
pub const BODY_DIM: usize = 18;

/// The full state `[p, v, q, Ω, n, E]` of one vehicle in the world frame.
pub type BodyState = SVector<f64, BODY_DIM>;

/// Offsets of the blocks of a [`BodyState`].
pub mod at {
    /// Position `p` (3).
    pub const POSITION: usize = 0;
    /// Velocity `v` (3).
    pub const VELOCITY: usize = 3;
    /// Quaternion `q = (w, i, j, k)` (4).
    pub const QUATERNION: usize = 6;
    /// Body rates `Ω` (3).
    pub const RATES: usize = 10;
    /// Rotor speeds `n₁…n₄` in rad/s (4).
    pub const ROTORS: usize = 13;
    /// Propulsion energy `E` in J spent so far (1).
    pub const ENERGY: usize = 17;
}

/// The constants of the vector field, derived once from a [`PlantParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Airframe {
    /// Mass `m`.
    pub mass: f64,
    /// `[J_x, J_y, J_z]`.
    pub inertia: [f64; 3],
    /// `l k_f`: the torque per unit of `n²` difference.
    pub lever: f64,
    /// `k_f`.
    pub thrust: f64,
    /// `k_m`.
    pub torque: f64,
    /// `1/τ_m`, or 0 for rotors that follow their command at once.
    pub motor_rate: f64,
    /// `k_m/η`: the electrical power per `n³`.
    pub power: f64,
    /// `c_D/m`.
    pub drag: f64,
    /// `g`.
    pub gravity: f64,
    /// `k_f/m`.
    pub thrust_per_mass: f64,
    /// `[1/J_x, 1/J_y, 1/J_z]`.
    pub inverse_inertia: [f64; 3],
}

impl Airframe {
    /// The vector field's constants for `params` (validated) under gravity `g`.
    pub fn new(params: &PlantParams, gravity: f64) -> Self {
        Self {
            mass: params.mass,
            inertia: params.inertia,
            lever: params.arm * params.thrust_coefficient,
            thrust: params.thrust_coefficient,
            torque: params.torque_coefficient,
            motor_rate: if params.motor_time_constant > 0.0 {
                1.0 / params.motor_time_constant
            } else {
                0.0
            },
            power: params.torque_coefficient / params.motor_efficiency,
            drag: params.drag_coefficient / params.mass,
            gravity,
            thrust_per_mass: params.thrust_coefficient / params.mass,
            inverse_inertia: params.inertia.map(|j| 1.0 / j),
        }
    }

    /// The time derivative of `x` with rotor commands `command` in air moving at `wind`
    /// (module docs). With instant rotors (`τ_m = 0`) the speeds in `x` are the commands
    /// and stay constant.
    #[inline(always)]
    pub fn derivative(&self, x: &BodyState, command: &[f64; 4], wind: &Vector3<f64>) -> BodyState {
        let mut dx = BodyState::zeros();
        let v = x.fixed_rows::<3>(at::VELOCITY);
        let (qw, qi, qj, qk) = (
            x[at::QUATERNION],
            x[at::QUATERNION + 1],
            x[at::QUATERNION + 2],
            x[at::QUATERNION + 3],
        );
        let omega = Vector3::new(x[at::RATES], x[at::RATES + 1], x[at::RATES + 2]);
        let n = [
            x[at::ROTORS],
            x[at::ROTORS + 1],
            x[at::ROTORS + 2],
            x[at::ROTORS + 3],
        ];
        let sq = n.map(|s| s * s);
        // The body z axis in the world, R(q)·e_z, for a quaternion of unit norm up to the
        // RK4 stage's drift of O(h⁵).
        let body_z = Vector3::new(
            2.0 * (qi * qk + qw * qj),
            2.0 * (qj * qk - qw * qi),
            1.0 - 2.0 * (qi * qi + qj * qj),
        );
        let specific_thrust = self.thrust_per_mass * (sq[0] + sq[1] + sq[2] + sq[3]);
        let air = Vector3::new(v[0] - wind[0], v[1] - wind[1], v[2] - wind[2]);
        let drag = air * (self.drag * air.norm());
        let accel = body_z * specific_thrust - drag - Vector3::new(0.0, 0.0, self.gravity);
        for i in 0..3 {
            dx[at::POSITION + i] = v[i];
            dx[at::VELOCITY + i] = accel[i];
        }
        // q̇ = ½ q ⊗ (0, Ω).
        let (p, q, r) = (omega[0], omega[1], omega[2]);
        dx[at::QUATERNION] = -0.5 * (qi * p + qj * q + qk * r);
        dx[at::QUATERNION + 1] = 0.5 * (qw * p + qj * r - qk * q);
        dx[at::QUATERNION + 2] = 0.5 * (qw * q + qk * p - qi * r);
        dx[at::QUATERNION + 3] = 0.5 * (qw * r + qi * q - qj * p);
        let [jx, jy, jz] = self.inertia;
        let tau = [
            self.lever * (sq[3] - sq[2]),
            self.lever * (sq[0] - sq[1]),
            self.torque * (sq[0] + sq[1] - sq[2] - sq[3]),
        ];
        // J Ω̇ = τ − Ω × JΩ (the gyroscopic term), J diagonal.
        let [ix, iy, iz] = self.inverse_inertia;
        dx[at::RATES] = (tau[0] - (jz - jy) * q * r) * ix;
        dx[at::RATES + 1] = (tau[1] - (jx - jz) * r * p) * iy;
        dx[at::RATES + 2] = (tau[2] - (jy - jx) * p * q) * iz;
        for i in 0..4 {
            dx[at::ROTORS + i] = self.motor_rate * (command[i] - n[i]);
        }
        dx[at::ENERGY] = self.power * (sq[0] * n[0] + sq[1] * n[1] + sq[2] * n[2] + sq[3] * n[3]);
        dx
    }

    /// One classical RK4 step of length `h` (negative steps back) with the commands held,
    /// the quaternion renormalised after it.
    pub fn rk4_step(
        &self,
        x: &BodyState,
        command: &[f64; 4],
        wind: &Vector3<f64>,
        h: f64,
    ) -> BodyState {
        let mut next = *x;
        self.rk4_in_place(&mut next, command, wind, h);
        next
    }

    /// [`Airframe::rk4_step`] on `x` in place (the slot loop's form: no state is moved).
    #[inline]
    fn rk4_in_place(&self, x: &mut BodyState, command: &[f64; 4], wind: &Vector3<f64>, h: f64) {
        // The weighted sum k₁ + 2k₂ + 2k₃ + k₄ is accumulated as the stages come.
        let k = self.derivative(x, command, wind);
        let mut sum = k;
        let k = self.derivative(&(*x + k * (h / 2.0)), command, wind);
        sum += k * 2.0;
        let k = self.derivative(&(*x + k * (h / 2.0)), command, wind);
        sum += k * 2.0;
        let k = self.derivative(&(*x + k * h), command, wind);
        sum += k;
        *x += sum * (h / 6.0);
        normalise_quaternion(x);
    }

    /// `substeps` RK4 steps over `duration` with the commands held (the zero-order hold).
    /// With instant rotors the speeds are set to the commands first.
    pub fn integrate(
        &self,
        x: &mut BodyState,
        command: &[f64; 4],
        wind: &Vector3<f64>,
        duration: f64,
        substeps: u32,
    ) {
        if self.motor_rate == 0.0 {
            for (i, c) in command.iter().enumerate() {
                x[at::ROTORS + i] = *c;
            }
        }
        let h = duration / f64::from(substeps);
        for _ in 0..substeps {
            self.rk4_in_place(x, command, wind, h);
        }
    }
}

/// Scales `x`'s quaternion back to unit norm.
pub fn normalise_quaternion(x: &mut BodyState) {
    let mut q = x.fixed_rows_mut::<4>(at::QUATERNION);
    let norm = q.norm();
    q /= norm;
}

/// The attitude of `x` as a unit quaternion.
pub fn attitude(x: &BodyState) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
        x[at::QUATERNION],
        x[at::QUATERNION + 1],
        x[at::QUATERNION + 2],
        x[at::QUATERNION + 3],
    ))
}

/// Euler angles `(roll φ_r, pitch θ, yaw ψ)` (Z-Y-X, nalgebra's convention) and their
/// rates from the body rates: `φ̇_r = p + (q sin φ_r + r cos φ_r) tan θ`,
/// `θ̇ = q cos φ_r − r sin φ_r`, `ψ̇ = (q sin φ_r + r cos φ_r)/cos θ`.
///
/// The angles come straight from the quaternion, `φ_r = atan2(2(wi + jk), 1 − 2(i² + j²))`,
/// `θ = asin(2(wj − ki))`, `ψ = atan2(2(wk + ij), 1 − 2(j² + k²))`, and the sines and
/// cosines the rates need from the same terms, so that a read-off costs three inverse
/// trigonometric functions and no forward ones.
pub fn euler(x: &BodyState) -> ([f64; 3], [f64; 3]) {
    let (w, i, j, k) = (
        x[at::QUATERNION],
        x[at::QUATERNION + 1],
        x[at::QUATERNION + 2],
        x[at::QUATERNION + 3],
    );
    let (roll_sin, roll_cos) = (2.0 * (w * i + j * k), 1.0 - 2.0 * (i * i + j * j));
    let sp = (2.0 * (w * j - k * i)).clamp(-1.0, 1.0);
    let roll = roll_sin.atan2(roll_cos);
    let pitch = sp.asin();
    let yaw = (2.0 * (w * k + i * j)).atan2(1.0 - 2.0 * (j * j + k * k));
    let radius = (roll_sin * roll_sin + roll_cos * roll_cos).sqrt();
    let (sr, cr) = (roll_sin / radius, roll_cos / radius);
    let cp = (1.0 - sp * sp).sqrt();
    let tp = sp / cp;
    let (p, q, r) = (x[at::RATES], x[at::RATES + 1], x[at::RATES + 2]);
    let across = q * sr + r * cr;
    (
        [roll, pitch, yaw],
        [p + across * tp, q * cr - r * sr, across / cp],
    )
}

/// The paper's 8 states read off the rigid body at time `t`, in the deviation frame of the
/// nominal cruise `s_x = v_c t` (SPEC 3): `[s_x − v_c t, ṡ_x − v_c, ϑ, ϑ̇, s_y, ṡ_y, φ, φ̇]`
/// with `ϑ` the pitch and `φ` minus the roll (module docs).
pub fn paper_state(x: &BodyState, t: f64, cruise_speed: f64) -> StateVector {
    let (angles, rates) = euler(x);
    paper_state_with(x, &angles, &rates, t, cruise_speed)
}

/// [`paper_state`] with the Euler angles and rates of `x` already in hand.
pub fn paper_state_with(
    x: &BodyState,
    angles: &[f64; 3],
    rates: &[f64; 3],
    t: f64,
    cruise_speed: f64,
) -> StateVector {
    let mut s = StateVector::zeros();
    s[index::S_X] = x[at::POSITION] - cruise_speed * t;
    s[index::V_X] = x[at::VELOCITY] - cruise_speed;
    s[index::THETA] = angles[1];
    s[index::THETA_RATE] = rates[1];
    s[index::S_Y] = x[at::POSITION + 1];
    s[index::V_Y] = x[at::VELOCITY + 1];
    s[index::PHI] = -angles[0];
    s[index::PHI_RATE] = -rates[0];
    s
}

/// What the paper's 8 states leave open: height, climb rate, yaw and yaw rate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OutOfPlane {
    /// Height `z` above the reference height, in m.
    pub height: f64,
    /// Climb rate `ż` in m/s.
    pub climb: f64,
    /// Yaw `ψ` in rad.
    pub yaw: f64,
    /// Yaw rate `ψ̇` in rad/s.
    pub yaw_rate: f64,
}

/// The rigid body whose [`paper_state`] at time `t` is `s`, with the out-of-plane states
/// `rest`, rotors at `rotors` and energy `energy`: the inverse of the read-off (the body
/// rates from the Euler rates, `p = φ̇_r − ψ̇ sin θ`, `q = θ̇ cos φ_r + ψ̇ sin φ_r cos θ`,
/// `r = −θ̇ sin φ_r + ψ̇ cos φ_r cos θ`).
pub fn embed(
    s: &StateVector,
    rest: &OutOfPlane,
    t: f64,
    cruise_speed: f64,
    rotors: &[f64; 4],
    energy: f64,
) -> BodyState {
    let mut x = BodyState::zeros();
    x[at::POSITION] = s[index::S_X] + cruise_speed * t;
    x[at::POSITION + 1] = s[index::S_Y];
    x[at::POSITION + 2] = rest.height;
    x[at::VELOCITY] = s[index::V_X] + cruise_speed;
    x[at::VELOCITY + 1] = s[index::V_Y];
    x[at::VELOCITY + 2] = rest.climb;
    set_attitude(&mut x, s, rest);
    for (i, n) in rotors.iter().enumerate() {
        x[at::ROTORS + i] = *n;
    }
    x[at::ENERGY] = energy;
    x
}

/// Writes the attitude and body rates of `x` from the paper's angles and rates in `s` and
/// the yaw and yaw rate in `rest`.
pub fn set_attitude(x: &mut BodyState, s: &StateVector, rest: &OutOfPlane) {
    set_euler(
        x,
        &[-s[index::PHI], s[index::THETA], rest.yaw],
        &[-s[index::PHI_RATE], s[index::THETA_RATE], rest.yaw_rate],
    );
}

/// Writes the attitude and body rates of `x` from Euler angles `(roll, pitch, yaw)` and
/// their rates (the inverse of [`euler`]).
///
/// The quaternion is `q_z(ψ) q_y(θ) q_x(φ_r)` from the half angles' sines and cosines, and
/// the whole angles' by the double-angle formulas: three `sin_cos` in all.
pub fn set_euler(x: &mut BodyState, angles: &[f64; 3], rates: &[f64; 3]) {
    let [roll, pitch, yaw] = *angles;
    let [roll_rate, pitch_rate, yaw_rate] = *rates;
    let (s1, c1) = (roll / 2.0).sin_cos();
    let (s2, c2) = (pitch / 2.0).sin_cos();
    let (s3, c3) = (yaw / 2.0).sin_cos();
    x[at::QUATERNION] = c1 * c2 * c3 + s1 * s2 * s3;
    x[at::QUATERNION + 1] = s1 * c2 * c3 - c1 * s2 * s3;
    x[at::QUATERNION + 2] = c1 * s2 * c3 + s1 * c2 * s3;
    x[at::QUATERNION + 3] = c1 * c2 * s3 - s1 * s2 * c3;
    let (sr, cr) = (2.0 * s1 * c1, c1 * c1 - s1 * s1);
    let (sp, cp) = (2.0 * s2 * c2, c2 * c2 - s2 * s2);
    x[at::RATES] = roll_rate - yaw_rate * sp;
    x[at::RATES + 1] = pitch_rate * cr + yaw_rate * sr * cp;
    x[at::RATES + 2] = -pitch_rate * sr + yaw_rate * cr * cp;
}

/// The tilt of `x`: the angle between its body z axis and the world's, `acos(cos φ_r cos θ)`.
pub fn tilt(x: &BodyState) -> f64 {
    upright(x).acos()
}

/// The cosine of the tilt of `x`, `cos φ_r cos θ = 1 − 2(i² + j²)`: what the envelope test
/// compares, without the arc cosine.
pub fn upright(x: &BodyState) -> f64 {
    let (qi, qj) = (x[at::QUATERNION + 1], x[at::QUATERNION + 2]);
    (1.0 - 2.0 * (qi * qi + qj * qj)).clamp(-1.0, 1.0)
}
