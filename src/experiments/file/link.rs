//! The `[link]` section: the antennas, the power and the state bound as written (the SNR is
//! each point's).

use crate::link::Sampling;
use crate::simulation::LinkParams;
use serde::{Deserialize, Serialize};

/// The link as written (the SNR is swept).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkSection {
    /// `N_L`.
    pub leader_antennas: usize,
    /// `N_F`.
    pub follower_antennas: usize,
    /// `P_max`.
    pub max_power: f64,
    /// `q`.
    pub state_bound: f64,
    /// How the channel is drawn: `"dense"` (the default) or `"spectral"`, its singular
    /// values alone, where that is equal in law ([`crate::link::Sampling`]).
    #[serde(skip_serializing_if = "Sampling::is_dense")]
    pub sampling: Sampling,
}

impl Default for LinkSection {
    fn default() -> Self {
        let l = LinkParams::default();
        Self {
            leader_antennas: l.leader_antennas,
            follower_antennas: l.follower_antennas,
            max_power: l.max_power,
            state_bound: l.state_bound,
            sampling: l.sampling,
        }
    }
}
