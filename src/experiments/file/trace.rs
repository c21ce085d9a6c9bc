//! `[channel] model = "trace"`: the channel matrices of a file (ray tracing, a dataset,
//! measurements; issue 26), read and checked when the experiment is resolved, against the
//! link and the horizon of every point that may fly.
//!
//! ```text
//! H: complex128 (R, S, N_F, N_L);  realization r, slot k  →  H[r mod R, k + csi_delay]
//! ```
//!
//! The file's SHA-256 joins the experiment's identity, so a changed trace is another
//! experiment; a relative path is read from the experiment file's folder.

use super::ExperimentFile;
use super::error::field_error;
use crate::experiments::{Environment, ExperimentError};
use crate::link::{ChannelTrace, TRACE};
use std::sync::Arc;

impl ExperimentFile {
    /// The trace of a `[channel]` section with `model = "trace"`, read and checked against
    /// every environment a point may give (`None` for any other channel).
    pub(super) fn resolve_trace(
        &self,
        environments: &[&Environment],
    ) -> Result<Option<Arc<ChannelTrace>>, ExperimentError> {
        if self.channel.model.as_deref() != Some(TRACE) {
            return Ok(None);
        }
        let Some(given) = &self.channel.file else {
            return Err(field_error(
                "channel.file",
                "model = \"trace\" needs a file",
            ));
        };
        let path = match &self.folder {
            Some(folder) if std::path::Path::new(given).is_relative() => folder.join(given),
            _ => given.into(),
        };
        let trace = ChannelTrace::read(&path).map_err(|e| field_error(e.field, e.message))?;
        for e in environments {
            let ts = e.model.params().sample_time;
            let slots = e.scenario.slots(ts) + e.channel.csi_delay;
            trace
                .check(e.link.follower_antennas, e.link.leader_antennas, slots)
                .map_err(|e| field_error(e.field, e.message))?;
        }
        Ok(Some(Arc::new(trace)))
    }
}
