//! The `[formation]` section (SPEC 12): the followers as written, of which the first
//! `count` fly.

use super::error::{ExperimentError, field_error};
use crate::model::Model;
use crate::plant::STATE_DIM;
use crate::simulation::{ConfigError, LinkParams};
use serde::{Deserialize, Serialize};

/// A formation as written (SPEC 12): its followers, of which the first `count` fly.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    /// How many of the listed followers fly, the first ones (default: all); a sweep varies
    /// it as `formation.count`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<usize>,
    /// The followers, in order.
    #[serde(rename = "follower", default)]
    pub followers: Vec<FollowerSection>,
}

/// One follower as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FollowerSection {
    /// `s̄_i` as `[s_x, s_y]` in metres, or all 8 entries.
    pub offset: Vec<f64>,
    /// `N_{F,i}` (default: `link.follower_antennas`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub antennas: Option<usize>,
    /// Receiver noise relative to the point's, in dB (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_db: Option<f64>,
}

impl FormationSection {
    /// The flying followers, checked, with follower i on stream index i.
    pub(super) fn resolve(
        &self,
        model: &Model,
        link: &LinkParams,
    ) -> Result<crate::formation::Formation, ExperimentError> {
        let listed = self.followers.len();
        let count = self.count.unwrap_or(listed);
        if count == 0 {
            return Err(field_error(
                "formation.count",
                "must be at least 1: a formation without followers has nobody to control",
            ));
        }
        if count > listed {
            return Err(field_error(
                "formation.count",
                format!("is {count}, but only {listed} followers are listed"),
            ));
        }
        let mut followers = Vec::with_capacity(count);
        for (i, f) in self.followers.iter().take(count).enumerate() {
            let offset = crate::formation::offset_from(&f.offset).ok_or_else(|| {
                field_error(
                    format!("formation.follower[{i}].offset"),
                    format!(
                        "must be [s_x, s_y] or {STATE_DIM} entries, has {}",
                        f.offset.len()
                    ),
                )
            })?;
            followers.push(crate::formation::Follower {
                offset,
                antennas: f.antennas.unwrap_or(link.follower_antennas),
                noise_db: f.noise_db.unwrap_or(0.0),
                stream: i as u32,
            });
        }
        crate::formation::Formation::new(model, followers, crate::simulation::MAX_ANTENNAS)
            .map_err(|e| ExperimentError::Config(ConfigError::Formation(e)))
    }
}
