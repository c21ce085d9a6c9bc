//! Formation: one leader broadcasting to N followers in a star (SPEC 12).
//!
//! ```text
//! follower i:  e_i = x_{F,i} − C x_L − s̄_i,   y_i = H_i F x_L + z_i,   z_i ~ CN(0, σ_i² I)
//! σ_i² = σ_z² · 10^{noise_db_i/10}            (σ_z² from the point's SNR)
//! ```
//!
//! Each follower has its own offset `s̄_i`, antenna count `N_{F,i}`, channel `H_i` (its own
//! keyed streams, [`Follower::stream`]), Kalman filter, LQR control and metrics; the leader
//! broadcasts one `F x_L` that every follower hears. A [`Formation`] that exists is valid:
//! [`Formation::new`] checks every follower once and builds each one's [`Model`] (the
//! leader's model with the follower's offset), so no realization repeats the Riccati solve.
//!
//! One follower with the paper's receiver noise is the paper's system exactly: the
//! simulation runs it on the paper's loop with this follower's offset and antennas.

use crate::model::{Model, ModelError, ModelParams};
use crate::plant::{STATE_DIM, StateVector, index};
use thiserror::Error;

/// The most followers of one formation: a broadcast to more than this many UAVs is a
/// different system (scheduling, not one precoder).
pub const MAX_FOLLOWERS: usize = 64;

/// One follower as given (SPEC 12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Follower {
    /// Its formation offset `s̄_i` in the deviation frame (positions; the paper's
    /// `[0,0,0,0,2.5,0,0,0]`).
    pub offset: StateVector,
    /// Its receive antennas `N_{F,i}`.
    pub antennas: usize,
    /// Its receiver noise relative to the point's `σ_z²`, in dB (0: the point's SNR; +3:
    /// twice the noise, a follower farther away).
    pub noise_db: f64,
    /// The index of its random streams ([`crate::streams::Streams::indexed`]): channel,
    /// receiver noise, erasures and plant noise. The file gives follower i the index i, so
    /// followers are independent and the first one draws the paper's numbers; index 0's plant
    /// noise is drawn after the leader's from the leader's stream, as in the paper. Two
    /// followers given the same index other than 0 see the same channels and noises.
    pub stream: u32,
}

/// A follower list out of range; names the field (`formation.follower[1].offset`).
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{field}: {message}")]
pub struct FormationError {
    /// The offending field, as a path in the experiment file.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

fn error(field: impl Into<String>, message: impl Into<String>) -> FormationError {
    FormationError {
        field: field.into(),
        message: message.into(),
    }
}

/// A validated formation: its followers and each one's model.
#[derive(Debug, Clone)]
pub struct Formation {
    followers: Vec<Follower>,
    models: Vec<Model>,
}

impl Formation {
    /// Checks `followers` against the leader's `model` and builds each follower's model (the
    /// leader's with `s̄ = s̄_i`). Refused: no follower, more than [`MAX_FOLLOWERS`], an
    /// antenna count outside `1..=max_antennas`, a non-finite offset or noise, an offset at
    /// the leader's position, and two followers at the same position (they would collide).
    pub fn new(
        model: &Model,
        followers: Vec<Follower>,
        max_antennas: usize,
    ) -> Result<Self, FormationError> {
        if followers.is_empty() {
            return Err(error(
                "formation.follower",
                "a formation needs at least one follower",
            ));
        }
        if followers.len() > MAX_FOLLOWERS {
            return Err(error(
                "formation.follower",
                format!(
                    "has {} followers, more than {MAX_FOLLOWERS}",
                    followers.len()
                ),
            ));
        }
        let mut models: Vec<Model> = Vec::with_capacity(followers.len());
        for (i, f) in followers.iter().enumerate() {
            let at = |name: &str| format!("formation.follower[{i}].{name}");
            if f.antennas == 0 || f.antennas > max_antennas {
                return Err(error(
                    at("antennas"),
                    format!("must be between 1 and {max_antennas}, got {}", f.antennas),
                ));
            }
            if !f.offset.iter().all(|v| v.is_finite()) {
                return Err(error(at("offset"), "contains a non-finite number"));
            }
            if !f.noise_db.is_finite() {
                return Err(error(at("noise_db"), "must be a finite number"));
            }
            let position = |o: &StateVector| (o[index::S_X], o[index::S_Y]);
            if position(&f.offset) == (0.0, 0.0) {
                return Err(error(
                    at("offset"),
                    "puts the follower at the leader's position (s_x = s_y = 0): they would collide",
                ));
            }
            if let Some(j) = followers[..i]
                .iter()
                .position(|o| position(&o.offset) == position(&f.offset))
            {
                return Err(error(
                    at("offset"),
                    format!("is follower {j}'s position too: the two would collide"),
                ));
            }
            let params = ModelParams {
                formation_offset: f.offset,
                ..model.params().clone()
            };
            let own =
                Model::new(params).map_err(|e: ModelError| error(at("offset"), e.to_string()))?;
            models.push(own);
        }
        Ok(Self { followers, models })
    }

    /// The followers, in order.
    pub fn followers(&self) -> &[Follower] {
        &self.followers
    }

    /// Follower i's model: the leader's dynamics, gain and weights with its offset `s̄_i`
    /// (so its deviation, `E[L_i]` and drift are its own).
    pub fn models(&self) -> &[Model] {
        &self.models
    }

    /// How many followers fly.
    pub fn len(&self) -> usize {
        self.followers.len()
    }

    /// Never: a formation has at least one follower.
    pub fn is_empty(&self) -> bool {
        self.followers.is_empty()
    }

    /// Whether this is the paper's single follower in all but its offset and antennas: one
    /// follower with the point's receiver noise, which the paper's loop runs exactly.
    pub fn is_single(&self) -> bool {
        self.followers.len() == 1 && self.followers[0].noise_db == 0.0
    }
}

/// An offset from its position entries: `[s_x, s_y]` (the other states zero) or all
/// [`STATE_DIM`] entries; `None` for another length.
pub fn offset_from(entries: &[f64]) -> Option<StateVector> {
    match entries.len() {
        2 => {
            let mut o = StateVector::zeros();
            o[index::S_X] = entries[0];
            o[index::S_Y] = entries[1];
            Some(o)
        }
        STATE_DIM => Some(StateVector::from_column_slice(entries)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn follower(sx: f64, sy: f64, stream: u32) -> Follower {
        Follower {
            offset: offset_from(&[sx, sy]).unwrap(),
            antennas: 8,
            noise_db: 0.0,
            stream,
        }
    }

    #[test]
    fn each_follower_gets_the_leaders_model_with_its_own_offset() {
        let leader = Model::paper();
        let f = Formation::new(
            &leader,
            vec![follower(0.0, 2.5, 0), follower(-2.0, -2.5, 1)],
            1024,
        )
        .unwrap();
        assert_eq!(f.len(), 2);
        assert!(!f.is_empty());
        let m = &f.models()[1];
        assert_eq!(m.params().formation_offset[index::S_Y], -2.5);
        assert_eq!(m.params().formation_offset[index::S_X], -2.0);
        assert_eq!(m.gain, leader.gain);
        // (A − I)s̄ vanishes for a position offset: the formation is an equilibrium.
        assert!(m.offset_drift.norm() < 1e-15);
        // The paper's follower rebuilds the paper's model exactly.
        let paper = Formation::new(&leader, vec![follower(0.0, 2.5, 0)], 1024).unwrap();
        assert!(paper.is_single());
        assert_eq!(paper.models()[0].gain, leader.gain);
        assert_eq!(
            paper.models()[0].params().formation_offset,
            leader.params().formation_offset
        );
    }

    #[test]
    fn bad_followers_are_named() {
        let leader = Model::paper();
        let field = |list: Vec<Follower>| Formation::new(&leader, list, 16).unwrap_err().field;
        assert_eq!(field(vec![]), "formation.follower");
        assert_eq!(
            field(vec![follower(0.0, 2.5, 0), follower(0.0, 2.5, 1)]),
            "formation.follower[1].offset"
        );
        assert_eq!(
            field(vec![follower(0.0, 0.0, 0)]),
            "formation.follower[0].offset"
        );
        let mut wide = follower(0.0, 2.5, 0);
        wide.antennas = 17;
        assert_eq!(field(vec![wide]), "formation.follower[0].antennas");
        wide.antennas = 0;
        assert_eq!(field(vec![wide]), "formation.follower[0].antennas");
        let mut loud = follower(0.0, 2.5, 0);
        loud.noise_db = f64::NAN;
        assert_eq!(field(vec![loud]), "formation.follower[0].noise_db");
        // Offsets that differ only in a velocity entry still collide.
        let mut moving = follower(0.0, 2.5, 1);
        moving.offset[index::V_Y] = 1.0;
        assert_eq!(
            field(vec![follower(0.0, 2.5, 0), moving]),
            "formation.follower[1].offset"
        );
        assert!(offset_from(&[1.0, 2.0, 3.0]).is_none());
        assert_eq!(
            offset_from(&[0.0, 0.0, 0.0, 0.0, 2.5, 0.0, 0.0, 0.0]),
            offset_from(&[0.0, 2.5])
        );
    }
}
