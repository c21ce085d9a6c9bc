//! Experiments: the Monte Carlo studies behind the paper's figures (Sec. IV, SPEC 9) as
//! data — a TOML file of model, link, scenario, schemes, sweeps, figures, runs and seed.
//!
//! ```text
//! for each sweep, for each point (SNR, L_max), for each scheme in order:
//!     R realizations keyed by (seed, point, realization) → mean ± 95% CI and median
//! ```
//!
//! The paper's experiment is [`PAPER_EXPERIMENT`], embedded from `experiments/paper.toml`.
//! A periodic scheme may take its interval from an earlier scheme at the same point
//! (the paper's fair comparison, SPEC 8); all schemes of a realization share its plant noise
//! and per-slot channels.

pub mod claims;
mod file;
mod monte_carlo;
pub mod reference;
pub mod stats;

pub use file::{ExperimentError, ExperimentFile};
pub use monte_carlo::{
    FailedRealization, NoStore, PointResult, PointStore, RunError, RunFailure, SchemeResult,
    SweepResult, Trace, point_key, run_point, run_sweep, run_trajectory,
};

use crate::model::Model;
use crate::scenario::Scenario;
use crate::simulation::{LinkParams, PrecoderKind, Scheme, TriggerPolicy};
use crate::trigger::DriftForm;
use serde::{Deserialize, Serialize};

/// The text of `experiments/paper.toml`: the paper's Section IV.
pub const PAPER_EXPERIMENT: &str = include_str!("../../experiments/paper.toml");

/// The file stem of the traced-realization figure (Fig. 2).
pub const TRAJECTORY_FIGURE: &str = "fig2_trajectory";

/// A validated experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Its name.
    pub name: String,
    /// Seed of all random streams.
    pub seed: u64,
    /// Realizations per point.
    pub runs: u64,
    /// The model of Table I.
    pub model: Model,
    /// The link; its `snr_db` is replaced by each point's.
    pub link: LinkParams,
    /// The leader's path.
    pub scenario: Scenario,
    /// The schemes, in order.
    pub schemes: Vec<SchemeSpec>,
    /// The sweeps.
    pub sweeps: Vec<Sweep>,
    /// The traced realization of Fig. 2.
    pub trajectory: Option<TrajectorySpec>,
    /// The figures.
    pub figures: Vec<FigureSpec>,
}

impl Experiment {
    /// Parses and validates an experiment file's text.
    pub fn from_toml(text: &str) -> Result<Self, ExperimentError> {
        ExperimentFile::parse(text)?.resolve()
    }

    /// The paper's experiment ([`PAPER_EXPERIMENT`]).
    pub fn paper() -> Self {
        Self::from_toml(PAPER_EXPERIMENT).expect("the embedded paper experiment is valid")
    }

    /// Total slots one full run of the experiment simulates (all sweeps, schemes and
    /// realizations, and the trajectory).
    pub fn total_slots(&self) -> u64 {
        let per_run = self.scenario.slots(self.model.params().sample_time);
        let points: u64 = self.sweeps.iter().map(|s| s.points.len() as u64).sum();
        let schemes = self.schemes.len() as u64;
        per_run * schemes * (points * self.runs + u64::from(self.trajectory.is_some()))
    }
}

/// A scheme of an experiment: a trigger rule and a precoder.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemeSpec {
    /// Name in the outputs.
    pub name: String,
    /// When it transmits.
    pub trigger: TriggerSpec,
    /// How it precodes.
    pub precoder: PrecoderKind,
}

impl SchemeSpec {
    /// The concrete scheme at point `p`; a periodic scheme matched to scheme `i` takes
    /// `matched_interval(i)`, and never transmits when that is `None` (its reference never
    /// transmitted).
    pub fn at(&self, p: &Point, matched_interval: impl Fn(usize) -> Option<f64>) -> Scheme {
        let trigger = match self.trigger {
            TriggerSpec::Event { drift } => TriggerPolicy::Event {
                l_max: p.l_max,
                drift,
            },
            TriggerSpec::Periodic(IntervalSpec::Slots(interval)) => {
                TriggerPolicy::Periodic { interval }
            }
            TriggerSpec::Periodic(IntervalSpec::MatchedTo(index)) => TriggerPolicy::Periodic {
                interval: matched_interval(index).unwrap_or(f64::INFINITY),
            },
        };
        Scheme {
            trigger,
            precoder: self.precoder,
        }
    }
}

/// A scheme's trigger, before a point fixes `L_max` or a matched interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TriggerSpec {
    /// The event trigger with the point's `L_max`.
    Event {
        /// The drift expression.
        drift: DriftForm,
    },
    /// Periodic transmission.
    Periodic(IntervalSpec),
}

/// Where a periodic scheme's interval comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IntervalSpec {
    /// A fixed average interval in slots.
    Slots(f64),
    /// The average interval `ΔT/T_s` of the scheme with this index at the same point
    /// (SPEC 8); if that scheme never transmitted, this one never does either.
    MatchedTo(usize),
}

/// One operating point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// SNR in dB.
    pub snr_db: f64,
    /// Event-trigger threshold.
    pub l_max: f64,
}

/// A named list of points.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Name; results go to `NAME.csv`.
    pub name: String,
    /// The points, in file order (SNR outer, `L_max` inner).
    pub points: Vec<Point>,
}

/// The traced realization (Fig. 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySpec {
    /// Its operating point.
    pub point: Point,
    /// Which realization.
    pub realization: u64,
}

/// What a figure plots on its horizontal axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FigureX {
    /// The SNR in dB.
    SnrDb,
    /// The threshold `L_max`.
    LMax,
    /// Each scheme's average interval `ΔT/T_s` at the point (Fig. 4).
    IntervalSlots,
}

/// What a figure plots on its vertical axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FigureY {
    /// Mean `eᵀPe` (with its 95% CI).
    Deviation,
    /// Mean `‖u_F‖²` (with its 95% CI).
    InputPower,
    /// `ΔT/T_s`.
    IntervalSlots,
    /// Mean radiated energy per realization.
    Energy,
}

impl FigureY {
    /// The metric's short name in file names and tables.
    pub fn key(self) -> &'static str {
        match self {
            FigureY::Deviation => "deviation",
            FigureY::InputPower => "input_power",
            FigureY::IntervalSlots => "interval",
            FigureY::Energy => "energy",
        }
    }
}

/// A figure of an experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSpec {
    /// File stem.
    pub name: String,
    /// Index of the sweep it plots.
    pub sweep: usize,
    /// Horizontal axis.
    pub x: FigureX,
    /// Vertical axis.
    pub y: FigureY,
    /// Key of the paper's values drawn beside ours.
    pub reference: Option<String>,
}

/// All results of one experiment run.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentResults {
    /// One per sweep, in order.
    pub sweeps: Vec<SweepResult>,
    /// The traced realization, one trace per scheme.
    pub trajectory: Option<Vec<Trace>>,
}

impl ExperimentResults {
    /// Slots simulated to produce these results.
    pub fn total_slots(&self) -> u64 {
        let sweeps: u64 = self
            .sweeps
            .iter()
            .flat_map(|s| &s.points)
            .flat_map(|p| &p.schemes)
            .map(|s| s.slots)
            .sum();
        let traces: u64 = self
            .trajectory
            .iter()
            .flatten()
            .map(|t| t.records.len() as u64)
            .sum();
        sweeps + traces
    }
}

/// Runs every sweep and the trajectory of `experiment` on the current rayon pool, taking
/// finished points from `store` and recording new ones there; `progress` is told how many
/// realizations finished.
pub fn run_experiment(
    experiment: &Experiment,
    progress: &(dyn Fn(u64) + Sync),
    store: &dyn PointStore,
) -> Result<ExperimentResults, RunFailure> {
    let sweeps = (0..experiment.sweeps.len())
        .map(|i| run_sweep(experiment, i, progress, store))
        .collect::<Result<_, _>>()?;
    Ok(ExperimentResults {
        sweeps,
        trajectory: run_trajectory(experiment)?,
    })
}
