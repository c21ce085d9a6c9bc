//! One slot of both vehicles' dynamics behind one trait, so that the slot loop is written
//! once for the paper's linear plant and the rigid body (issue 27).
//!
//! ```text
//! linear:      x ← A x + B u + w                                       (SPEC 1)
//! rigid body:  n_cmd = mixer(u, holds);  RK4 over T_s with n_cmd held;  8 states += w
//! ```
//!
//! The plant noise `w` of the paper's model reaches the rigid body as the same kick to the
//! same 8 states, so a rigid-body scheme and a linear one of the same realization share
//! their noise as they share their channels.

use super::mixer::Mixer;
use super::params::PlantParams;
use super::rigid_body::{
    Airframe, BodyState, OutOfPlane, at, embed, euler, paper_state_with, set_euler, upright,
};
use super::wind::{Gust, Wind};
use crate::linalg::SparseMatrix;
use crate::plant::{InputMatrix, InputVector, StateVector, index};
use crate::scenario::Scenario;
use crate::streams::{Purpose, Streams};
use nalgebra::Vector3;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// One slot of the leader's and the follower's dynamics.
pub trait PlantStep {
    /// Whether the plant can leave its envelope (the linear one cannot), so that the loop
    /// asks [`PlantStep::crashed`] only where it can be true.
    const FLIES: bool;

    /// Advances both vehicles over slot `slot` with inputs `u_leader`, `u_follower` held and
    /// plant noise `w_leader`, `w_follower`, writing their new 8 states.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        slot: u64,
        leader: &mut StateVector,
        u_leader: &InputVector,
        w_leader: &StateVector,
        follower: &mut StateVector,
        u_follower: &InputVector,
        w_follower: &StateVector,
    );

    /// Whether a vehicle left the attitude envelope in the last step.
    fn crashed(&self) -> bool {
        false
    }

    /// The flight metrics after `slots` slots (`None` for the linear plant).
    fn metrics(&self, slots: u64) -> Option<FlightMetrics> {
        let _ = slots;
        None
    }
}

/// The paper's plant: `x ← A x + B u + w`, with `A` in its sparse form (SPEC 1).
pub struct LinearPlant<'a> {
    /// `A = e^{ÃT_s}`.
    pub a: &'a SparseMatrix,
    /// `B`.
    pub b: &'a InputMatrix,
}

impl PlantStep for LinearPlant<'_> {
    const FLIES: bool = false;

    #[inline(always)]
    fn step(
        &mut self,
        _: u64,
        leader: &mut StateVector,
        u_leader: &InputVector,
        w_leader: &StateVector,
        follower: &mut StateVector,
        u_follower: &InputVector,
        w_follower: &StateVector,
    ) {
        *leader = self.a.mul_vector(leader) + self.b * u_leader + w_leader;
        *follower = self.a.mul_vector(follower) + self.b * u_follower + w_follower;
    }
}

/// The follower's flight metrics of one realization (issue 27).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlightMetrics {
    /// Slots in which any rotor of either vehicle was commanded outside `[n_min, n_max]`:
    /// a saturated leader leaves its path, which the follower then chases.
    pub saturated_slots: u64,
    /// The follower's largest tilt from upright over the slots, in degrees.
    pub peak_tilt_deg: f64,
    /// The follower's root-mean-square height error `z − z_ref` over the slots, in m.
    pub altitude_error: f64,
    /// The follower's propulsion energy `∫ Σᵢ k_m nᵢ³ dt / η` over the slots flown, in J.
    pub propulsion_energy: f64,
    /// Whether a vehicle left the attitude envelope (`crash_tilt_deg`); the realization
    /// ended there, and its means are over the slots it flew.
    pub crashed: bool,
}

/// What flies one vehicle over one slot: the vector field, the mixer and the integration.
struct Flyer {
    airframe: Airframe,
    mixer: Mixer,
    ts: f64,
    substeps: u32,
    cruise_speed: f64,
}

/// Leader and follower as rigid bodies in the same air (module docs of [`super`]).
pub struct RigidBodyPair {
    flyer: Flyer,
    wind: Wind,
    gust: Gust,
    wind_rng: Option<Xoshiro256PlusPlus>,
    leader: BodyState,
    follower: BodyState,
    leader_attitude: ([f64; 3], [f64; 3]),
    follower_attitude: ([f64; 3], [f64; 3]),
    crash_upright: f64,
    crashed: bool,
    saturated_slots: u64,
    least_upright: f64,
    squared_height: f64,
}

impl RigidBodyPair {
    /// Both vehicles at the paper's initial 8 states `leader`, `follower` (SPEC 3), level at
    /// the reference height with rotors at hover speed; the gust, in turbulence, drawn from
    /// its stationary law on the realization's stream [`Purpose::Wind`].
    pub fn new(
        params: &PlantParams,
        gravity: f64,
        scenario: &Scenario,
        ts: f64,
        leader: &StateVector,
        follower: &StateVector,
        streams: &Streams,
    ) -> Self {
        let airframe = Airframe::new(params, gravity);
        let hover = [params.hover_speed(gravity); 4];
        let rest = OutOfPlane::default();
        let cruise = scenario.cruise_speed;
        let wind = Wind::new(params, cruise, ts);
        let mut wind_rng = wind
            .is_turbulent()
            .then(|| streams.sequential(Purpose::Wind));
        let gust = match &mut wind_rng {
            Some(rng) => wind.start(rng),
            None => Gust::default(),
        };
        let leader = embed(leader, &rest, 0.0, cruise, &hover, 0.0);
        let follower = embed(follower, &rest, 0.0, cruise, &hover, 0.0);
        Self {
            flyer: Flyer {
                airframe,
                mixer: Mixer::new(params, gravity),
                ts,
                substeps: params.substeps,
                cruise_speed: cruise,
            },
            wind,
            gust,
            wind_rng,
            leader_attitude: euler(&leader),
            follower_attitude: euler(&follower),
            leader,
            follower,
            crash_upright: params.crash_tilt_deg.to_radians().cos(),
            crashed: false,
            saturated_slots: 0,
            least_upright: upright(&follower),
            squared_height: 0.0,
        }
    }

    /// The follower's full state (for tests and traces).
    pub fn follower(&self) -> &BodyState {
        &self.follower
    }

    /// The leader's full state.
    pub fn leader(&self) -> &BodyState {
        &self.leader
    }
}

impl Flyer {
    /// One vehicle over one slot: rotor commands from `u` and the holds, RK4 with them held,
    /// then the plant-noise kick on the 8 states. `attitude` holds the vehicle's Euler angles
    /// and rates at the slot's start and receives them at its end, so that each slot reads
    /// them off the quaternion once. Returns the new 8 states and whether the mixer
    /// saturated.
    fn fly(
        &self,
        x: &mut BodyState,
        attitude: &mut ([f64; 3], [f64; 3]),
        u: &InputVector,
        w: &StateVector,
        t: f64,
        air: &Vector3<f64>,
    ) -> (StateVector, bool) {
        let (angles, rates) = *attitude;
        let rest = OutOfPlane {
            height: x[at::POSITION + 2],
            climb: x[at::VELOCITY + 2],
            yaw: angles[2],
            yaw_rate: rates[2],
        };
        // cos ϑ cos φ, straight from the quaternion.
        let command = self.mixer.command(u, upright(x), &rest);
        self.airframe
            .integrate(x, &command.speeds, air, self.ts, self.substeps);
        let t_next = t + self.ts;
        let (mut angles, mut rates) = euler(x);
        let mut s = paper_state_with(x, &angles, &rates, t_next, self.cruise_speed);
        if w.iter().any(|v| *v != 0.0) {
            s += w;
            x[at::POSITION] += w[index::S_X];
            x[at::VELOCITY] += w[index::V_X];
            x[at::POSITION + 1] += w[index::S_Y];
            x[at::VELOCITY + 1] += w[index::V_Y];
            // The kick in the paper's angles: pitch ϑ, and φ = −roll.
            angles[0] = -s[index::PHI];
            angles[1] = s[index::THETA];
            rates[0] = -s[index::PHI_RATE];
            rates[1] = s[index::THETA_RATE];
            set_euler(x, &angles, &rates);
        }
        *attitude = (angles, rates);
        (s, command.saturated)
    }
}

impl PlantStep for RigidBodyPair {
    const FLIES: bool = true;

    fn step(
        &mut self,
        slot: u64,
        leader: &mut StateVector,
        u_leader: &InputVector,
        w_leader: &StateVector,
        follower: &mut StateVector,
        u_follower: &InputVector,
        w_follower: &StateVector,
    ) {
        let t = slot as f64 * self.flyer.ts;
        let air = self.wind.velocity(&self.gust);
        let (leader_saturated, follower_saturated);
        (*leader, leader_saturated) = self.flyer.fly(
            &mut self.leader,
            &mut self.leader_attitude,
            u_leader,
            w_leader,
            t,
            &air,
        );
        (*follower, follower_saturated) = self.flyer.fly(
            &mut self.follower,
            &mut self.follower_attitude,
            u_follower,
            w_follower,
            t,
            &air,
        );
        let saturated = leader_saturated || follower_saturated;
        if let Some(rng) = &mut self.wind_rng {
            self.wind.step(&mut self.gust, rng);
        }
        self.saturated_slots += u64::from(saturated);
        // Tilts compared by their cosines: the arc cosine only for the reported peak.
        let follower_upright = upright(&self.follower);
        self.least_upright = self.least_upright.min(follower_upright);
        self.squared_height += self.follower[at::POSITION + 2].powi(2);
        self.crashed =
            follower_upright < self.crash_upright || upright(&self.leader) < self.crash_upright;
    }

    fn crashed(&self) -> bool {
        self.crashed
    }

    fn metrics(&self, slots: u64) -> Option<FlightMetrics> {
        Some(FlightMetrics {
            saturated_slots: self.saturated_slots,
            peak_tilt_deg: self.least_upright.acos().to_degrees(),
            altitude_error: (self.squared_height / slots.max(1) as f64).sqrt(),
            propulsion_energy: self.follower[at::ENERGY],
            crashed: self.crashed,
        })
    }
}
