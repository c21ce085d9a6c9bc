//! The airframe: the paper's linear design flown on a rigid-body quadrotor (issue 27).
//!
//! ```text
//! controller, filter, trigger, precoders:  the linear model (A, B, K, P) of Sec. II-D
//! plant:                                   [plant] model = "linear" | "rigid_body"
//! ```
//!
//! Every number of the paper comes from its linearised hover model `s̈ = g ϑ, ϑ̈ = u`. With
//! `rigid_body` the same gain, filter, trigger and precoders fly a quadrotor with rotors,
//! motor lag, saturation, drag and wind ([`rigid_body`], [`mixer`], [`wind`]); the mismatch
//! is the point. The 8 states the leader transmits and the follower controls are read off
//! the rigid body ([`rigid_body::paper_state`]); [`flight::PlantStep`] is the one slot of
//! dynamics the loop calls for either plant.

pub mod flight;
pub mod mixer;
pub mod params;
pub mod rigid_body;
pub mod wind;

pub use flight::{FlightMetrics, LinearPlant, PlantStep, RigidBodyPair};
pub use params::{PlantError, PlantKind, PlantParams};
