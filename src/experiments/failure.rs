//! Where a realization failed: the error a run stops with, naming the sweep, point, scheme
//! and stream key, and what the scheme ran with, so that `eventmimo simulate` can replay it.

use super::spec::periodic_interval;
use super::{IntervalSpec, Point, SchemeSpec, TriggerSpec};
use crate::simulation::{RealizationSeed, Scheme, SimError};
use thiserror::Error;

/// A realization failed (boxed: the details are large and errors are rare).
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{0}")]
pub struct RunError(pub Box<FailedRealization>);

impl From<FailedRealization> for RunError {
    fn from(failure: FailedRealization) -> Self {
        Self(Box::new(failure))
    }
}

/// Where a realization failed, so that `eventmimo simulate` can replay it.
#[derive(Debug, Error, Clone, PartialEq)]
#[error(
    "sweep \"{sweep}\" point {point} (SNR {snr_db} dB, L_max {l_max}), scheme \"{scheme}\", \
     realization {realization} (stream key: seed {seed}, point key {point_key}): {source}"
)]
pub struct FailedRealization {
    /// The sweep's name (`trajectory` for Fig. 2).
    pub sweep: String,
    /// The point's index in the sweep.
    pub point: usize,
    /// The point's SNR.
    pub snr_db: f64,
    /// The point's threshold.
    pub l_max: f64,
    /// The scheme's name.
    pub scheme: String,
    /// The realization's index.
    pub realization: u64,
    /// The experiment seed.
    pub seed: u64,
    /// The point key of the random streams ([`point_key`](super::point_key)).
    pub point_key: u64,
    /// The periodic interval the scheme ran with, if periodic (a matched interval depends on
    /// the other realizations, so a replay needs it).
    pub interval: Option<f64>,
    /// The threshold the scheme ran with, if calibrated (likewise).
    pub threshold: Option<f64>,
    /// What went wrong.
    pub source: SimError,
}

impl FailedRealization {
    /// The `eventmimo simulate` command that reruns this realization alone, with its trace:
    /// the stream key, and the interval or threshold that depended on the other
    /// realizations. `experiment` is the experiment file, if not the paper's.
    pub fn replay_command(&self, experiment: Option<&std::path::Path>) -> String {
        use std::fmt::Write as _;
        let mut command = String::from("eventmimo simulate");
        if let Some(path) = experiment {
            let _ = write!(command, " --experiment {}", path.display());
        }
        let _ = write!(
            command,
            " --scheme {} --snr-db {} --l-max {} --seed {} --point-key {} --realization {}",
            self.scheme, self.snr_db, self.l_max, self.seed, self.point_key, self.realization
        );
        if self.sweep != "trajectory" {
            let _ = write!(command, " --sweep {}", self.sweep);
        }
        if let Some(interval) = self.interval {
            let _ = write!(command, " --interval {interval}");
        }
        if let Some(threshold) = self.threshold {
            let _ = write!(command, " --threshold {threshold}");
        }
        command
    }
}

/// The error of a realization that failed: where it was (sweep, point, scheme, stream key)
/// and what the scheme ran with, so that `eventmimo simulate` can replay it.
pub(super) fn failed(
    sweep: &str,
    point_index: usize,
    point: &Point,
    spec: &SchemeSpec,
    scheme: &Scheme,
    seed: RealizationSeed,
    source: SimError,
) -> RunError {
    RunError::from(FailedRealization {
        sweep: sweep.to_string(),
        point: point_index,
        snr_db: point.snr_db,
        l_max: point.l_max,
        scheme: spec.name.clone(),
        realization: seed.realization,
        seed: seed.seed,
        point_key: seed.point,
        // Only what the replay cannot derive by itself: a matched interval (a fixed one is
        // in the file), a calibrated threshold.
        interval: matches!(
            spec.trigger,
            TriggerSpec::Periodic(IntervalSpec::MatchedTo(_))
        )
        .then(|| periodic_interval(scheme))
        .flatten(),
        threshold: scheme.trigger.l_max().filter(|&l| l != point.l_max),
        source,
    })
}
