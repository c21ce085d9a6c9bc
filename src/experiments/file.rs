//! The experiment file: TOML as the user writes it, and its resolution into a validated
//! [`Experiment`]. Every field is documented in `docs/experiment-format.md`.
//!
//! Parsing is strict (`deny_unknown_fields`: a misspelt key is an error, not a silent
//! default); every missing field takes the paper's value. Resolution checks every value
//! once and names the offending field in its error.

use super::overrides;
use super::{
    ComparisonSpec, Environment, Experiment, FigureSpec, IntervalSpec, Matching, Point, SchemeSpec,
    Sweep, TrajectorySpec, TriggerSpec,
};
use super::{FigureX, FigureY};
use crate::link::{ChannelParams, Sampling};
use crate::model::{Model, ModelError, ModelParams};
use crate::plant::{INPUT_DIM, STATE_DIM};
use crate::scenario::Scenario;
use crate::simulation::{ConfigError, LinkParams, PrecoderKind};
use crate::trigger::DriftForm;
use nalgebra::{SMatrix, SVector};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;
use thiserror::Error;

/// Why an experiment file was rejected.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// Not valid TOML, an unknown key or a value of the wrong type (with line and column).
    #[error("{0}")]
    Parse(String),
    /// A value out of range or of the wrong shape; names the field.
    #[error("{field}: {message}")]
    Field {
        /// The offending field, as a TOML path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The model is invalid (names its field).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The link, scenario or a scheme is invalid (names its field).
    #[error(transparent)]
    Config(#[from] ConfigError),
}

fn field_error(field: impl Into<String>, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Field {
        field: field.into(),
        message: message.into(),
    }
}

/// The top level of an experiment file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// A name for the experiment (recorded in the outputs).
    pub name: String,
    /// Seed of all random streams.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Realizations per sweep point.
    #[serde(default = "default_runs")]
    pub runs: u64,
    /// Table I.
    #[serde(default)]
    pub model: ModelSection,
    /// The wireless link (the SNR comes from the sweeps).
    #[serde(default)]
    pub link: LinkSection,
    /// The link models beyond the paper's (SPEC 10); absent means the paper's link.
    #[serde(default, skip_serializing_if = "is_neutral")]
    pub channel: ChannelParams,
    /// The leader's path and initial states.
    #[serde(default)]
    pub scenario: Scenario,
    /// A formation of followers (SPEC 12); absent means the paper's single follower.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub formation: Option<FormationSection>,
    /// The schemes compared at every point, in order.
    #[serde(rename = "scheme")]
    pub schemes: Vec<SchemeSection>,
    /// The sweeps, each written to `NAME.csv`.
    #[serde(rename = "sweep")]
    pub sweeps: Vec<SweepSection>,
    /// One traced realization (Fig. 2).
    pub trajectory: Option<TrajectorySection>,
    /// The figures; absent means one figure per sweep and metric.
    #[serde(rename = "figure")]
    pub figures: Option<Vec<FigureSection>>,
    /// Paired comparisons of two schemes that `report.md` answers.
    #[serde(rename = "comparison", default, skip_serializing_if = "Vec::is_empty")]
    pub comparisons: Vec<ComparisonSection>,
}

/// The most realizations per point (their per-realization metrics are kept: 40 bytes each).
pub const MAX_RUNS: u64 = 1_000_000;
/// The most points in one sweep.
pub const MAX_POINTS: usize = 100_000;

/// Whether a `[channel]` section says nothing beyond the paper's link (it is then left out of
/// the experiment's identity, which older results were recorded under).
fn is_neutral(channel: &ChannelParams) -> bool {
    *channel == ChannelParams::default()
}

fn default_seed() -> u64 {
    ExperimentFile::DEFAULT_SEED
}
fn default_runs() -> u64 {
    50
}

/// A matrix as written: a number `s` (meaning `s·I`), a list of `n` numbers (a diagonal), or a
/// list of rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum MatrixValue {
    /// `s·I`.
    Scalar(f64),
    /// `diag(d)`.
    Diagonal(Vec<f64>),
    /// Full matrix, row by row.
    Rows(Vec<Vec<f64>>),
}

impl<'de> Deserialize<'de> for MatrixValue {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct MatrixVisitor;
        impl<'de> Visitor<'de> for MatrixVisitor {
            type Value = MatrixValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number (a multiple of the identity), a list of numbers (a diagonal) or a list of rows")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Scalar(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Scalar(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MatrixValue, E> {
                Ok(MatrixValue::Scalar(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<MatrixValue, A::Error> {
                #[derive(Deserialize)]
                #[serde(untagged)]
                enum Entry {
                    Number(f64),
                    Row(Vec<f64>),
                }
                let mut numbers = Vec::new();
                let mut rows = Vec::new();
                while let Some(entry) = seq.next_element::<Entry>()? {
                    match entry {
                        Entry::Number(x) => numbers.push(x),
                        Entry::Row(r) => rows.push(r),
                    }
                }
                match (numbers.is_empty(), rows.is_empty()) {
                    (_, true) => Ok(MatrixValue::Diagonal(numbers)),
                    (true, false) => Ok(MatrixValue::Rows(rows)),
                    (false, false) => Err(de::Error::custom("mixes numbers and rows")),
                }
            }
        }
        deserializer.deserialize_any(MatrixVisitor)
    }
}

impl MatrixValue {
    fn resolve<const R: usize, const C: usize>(
        &self,
        field: &str,
    ) -> Result<SMatrix<f64, R, C>, ExperimentError> {
        let shape = format!("{R}×{C}");
        let m = match self {
            MatrixValue::Scalar(s) if R == C => SMatrix::<f64, R, C>::identity() * *s,
            MatrixValue::Diagonal(d) if R == C && d.len() == R => {
                let mut m = SMatrix::<f64, R, C>::zeros();
                for (i, v) in d.iter().enumerate() {
                    m[(i, i)] = *v;
                }
                m
            }
            MatrixValue::Rows(rows) if rows.len() == R && rows.iter().all(|r| r.len() == C) => {
                SMatrix::<f64, R, C>::from_fn(|i, j| rows[i][j])
            }
            MatrixValue::Scalar(_) => {
                return Err(field_error(
                    field,
                    format!("must be a {shape} matrix given as rows"),
                ));
            }
            MatrixValue::Diagonal(d) => {
                return Err(field_error(
                    field,
                    format!(
                        "a diagonal of {} numbers does not fit a {shape} matrix",
                        d.len()
                    ),
                ));
            }
            MatrixValue::Rows(rows) => {
                let cols: Vec<usize> = rows.iter().map(Vec::len).collect();
                return Err(field_error(
                    field,
                    format!(
                        "{} rows of lengths {cols:?} do not fit a {shape} matrix",
                        rows.len()
                    ),
                ));
            }
        };
        if m.iter().any(|v| !v.is_finite()) {
            return Err(field_error(field, "contains a non-finite number"));
        }
        Ok(m)
    }
}

/// Table I as written; every field defaults to the paper's value.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSection {
    /// `T_s` in seconds.
    pub sample_time: f64,
    /// `g` in m/s².
    pub gravity: f64,
    /// `Ã` (8×8 rows); absent: the UAV model.
    pub continuous_a: Option<MatrixValue>,
    /// `B̃` (8×2 rows); absent: the UAV model.
    pub continuous_b: Option<MatrixValue>,
    /// `C` (8×8).
    pub formation_selector: MatrixValue,
    /// `s̄` (8 numbers).
    pub formation_offset: Vec<f64>,
    /// `P` (8×8).
    pub lyapunov_weight: MatrixValue,
    /// `Q` (8×8).
    pub state_weight: MatrixValue,
    /// `R` (2×2).
    pub input_weight: MatrixValue,
    /// `W_L` (8×8).
    pub leader_noise: MatrixValue,
    /// `W_F` (8×8).
    pub follower_noise: MatrixValue,
    /// `Q_u` (2×2).
    pub leader_input_covariance: MatrixValue,
}

impl Default for ModelSection {
    fn default() -> Self {
        let p = ModelParams::default();
        let diag = |m: &nalgebra::SMatrix<f64, STATE_DIM, STATE_DIM>| {
            MatrixValue::Diagonal(m.diagonal().iter().copied().collect())
        };
        Self {
            sample_time: p.sample_time,
            gravity: p.gravity,
            continuous_a: None,
            continuous_b: None,
            formation_selector: diag(&p.formation_selector),
            formation_offset: p.formation_offset.iter().copied().collect(),
            lyapunov_weight: diag(&p.lyapunov_weight),
            state_weight: MatrixValue::Scalar(p.state_weight[(0, 0)]),
            input_weight: MatrixValue::Scalar(p.input_weight[(0, 0)]),
            leader_noise: MatrixValue::Scalar(p.leader_noise[(0, 0)]),
            follower_noise: MatrixValue::Scalar(p.follower_noise[(0, 0)]),
            leader_input_covariance: MatrixValue::Scalar(p.leader_input_covariance[(0, 0)]),
        }
    }
}

impl ModelSection {
    fn resolve(&self) -> Result<Model, ExperimentError> {
        let f = |name: &str| format!("model.{name}");
        if self.formation_offset.len() != STATE_DIM {
            return Err(field_error(
                f("formation_offset"),
                format!(
                    "must have {STATE_DIM} entries, has {}",
                    self.formation_offset.len()
                ),
            ));
        }
        let params = ModelParams {
            sample_time: self.sample_time,
            gravity: self.gravity,
            continuous_a: self
                .continuous_a
                .as_ref()
                .map(|m| m.resolve(&f("continuous_a")))
                .transpose()?,
            continuous_b: self
                .continuous_b
                .as_ref()
                .map(|m| m.resolve::<STATE_DIM, INPUT_DIM>(&f("continuous_b")))
                .transpose()?,
            formation_selector: self.formation_selector.resolve(&f("formation_selector"))?,
            formation_offset: SVector::from_column_slice(&self.formation_offset),
            lyapunov_weight: self.lyapunov_weight.resolve(&f("lyapunov_weight"))?,
            state_weight: self.state_weight.resolve(&f("state_weight"))?,
            input_weight: self.input_weight.resolve(&f("input_weight"))?,
            leader_noise: self.leader_noise.resolve(&f("leader_noise"))?,
            follower_noise: self.follower_noise.resolve(&f("follower_noise"))?,
            leader_input_covariance: self
                .leader_input_covariance
                .resolve(&f("leader_input_covariance"))?,
        };
        Ok(Model::new(params)?)
    }
}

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
    /// values alone, where that is equal in law (issue 14; [`crate::link::Sampling`]).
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
    fn resolve(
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

/// Which trigger a scheme uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerKind {
    /// The event trigger with the sweep point's `L_max`.
    Event,
    /// `E[L] > L_max` alone (SPEC 11).
    Threshold,
    /// `tr(CᵀPCΣ) > L_max` (SPEC 11).
    EstimationError,
    /// Periodic transmission.
    Periodic,
}

/// A periodic interval as written: a number of slots, or the name of an earlier scheme.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum IntervalValue {
    /// A fixed average interval in slots.
    Slots(f64),
    /// The average interval of the named scheme at the same point.
    Scheme(String),
}

/// A scheme as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SchemeSection {
    /// The scheme's name in outputs (`scheme` column).
    pub name: String,
    /// `event`, `threshold`, `estimation_error` or `periodic`.
    pub trigger: TriggerKind,
    /// `lyapunov_drift`, `water_filling`, `widely_linear`, `equal_power` or
    /// `water_filling_aligned`.
    pub precoder: PrecoderKind,
    /// Event trigger only: `exact` (default) or `paper`.
    pub drift: Option<DriftForm>,
    /// Periodic trigger only: slots, or the name of another scheme to match.
    pub interval: Option<IntervalValue>,
    /// Event, threshold or estimation-error trigger only: the name of another scheme whose
    /// average interval this one's `L_max` is calibrated to, at every point.
    pub match_interval: Option<String>,
}

/// A number or a list of numbers.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Values {
    /// One value.
    One(f64),
    /// Several values.
    Many(Vec<f64>),
}

impl Values {
    fn to_vec(&self) -> Vec<f64> {
        match self {
            Values::One(v) => vec![*v],
            Values::Many(v) => v.clone(),
        }
    }
}

/// A sweep as written: every combination of its `snr_db` and `l_max` values.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSection {
    /// Name; results go to `NAME.csv`.
    pub name: String,
    /// SNR values in dB.
    pub snr_db: Values,
    /// Thresholds `L_max` of the event, threshold and estimation-error triggers.
    pub l_max: Values,
    /// The name of a scheme whose average interval every other threshold-type scheme is
    /// calibrated to in this sweep.
    pub match_interval: Option<String>,
    /// Fields varied beyond SNR and `L_max`, each over its values; the points are every
    /// combination (SPEC 10: a sweep over any parameter).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vary: Vec<VarySection>,
}

/// One varied field (or several tied to the same values) of a sweep, as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VarySection {
    /// The field's dotted path (`channel.rician_k`), or a list of paths that all take each
    /// value (`["channel.leader_correlation", "channel.follower_correlation"]`).
    pub field: FieldPaths,
    /// The values, numbers as the field takes them (integers for counts).
    pub values: Vec<toml::Value>,
    /// The CSV column's and the figures' name for it (default: the path, or the paths
    /// joined by `+`).
    pub name: Option<String>,
}

/// One field path or several.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum FieldPaths {
    /// One field.
    One(String),
    /// Several fields, tied to the same values.
    Tied(Vec<String>),
}

impl FieldPaths {
    fn paths(&self) -> Vec<&str> {
        match self {
            FieldPaths::One(p) => vec![p.as_str()],
            FieldPaths::Tied(ps) => ps.iter().map(String::as_str).collect(),
        }
    }
}

/// The traced realization of Fig. 2 as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySection {
    /// SNR in dB.
    pub snr_db: f64,
    /// `L_max` of event-triggered schemes.
    pub l_max: f64,
    /// Which realization to trace.
    #[serde(default)]
    pub realization: u64,
}

/// A figure as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSection {
    /// File stem of the figure (`NAME.svg`, `.png`, `.tex`).
    pub name: String,
    /// The sweep it plots.
    pub sweep: String,
    /// `snr_db`, `l_max`, `interval_slots` or the name of one of the sweep's varied fields.
    pub x: String,
    /// `deviation`, `input_power`, `interval_slots` or `energy`.
    pub y: FigureY,
    /// Key of the paper's values to draw beside ours.
    pub reference: Option<String>,
    /// Whether to draw our medians beside the means (default true).
    pub medians: Option<bool>,
}

/// A paired comparison as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ComparisonSection {
    /// The report section it appears in (default "Comparisons").
    pub section: Option<String>,
    /// The question it answers, in words.
    pub question: String,
    /// The sweep whose points it compares.
    pub sweep: String,
    /// The scheme expected to do better.
    pub better: String,
    /// The scheme it is compared with.
    pub than: String,
}

/// The largest experiment file read: the paper's is 4 kB and a sweep of 10⁵ listed values
/// under 1 MB, while the parser takes about 50 bytes of memory per line (4 MB of blank
/// lines: 200 MB), so a larger file is a mistake refused before it is parsed.
pub const MAX_FILE_BYTES: usize = 4 << 20;

/// The most characters of the file an error message quotes.
pub const MAX_EXCERPT: usize = 200;

/// Why an experiment file could not be read (before its text is parsed).
#[derive(Debug, Error)]
pub enum ReadError {
    /// It cannot be opened or read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause (`NotFound` for a missing file).
        #[source]
        source: std::io::Error,
    },
    /// It is larger than [`MAX_FILE_BYTES`].
    #[error(
        "{}: an experiment file has at most {} MB, this one has more",
        path.display(),
        MAX_FILE_BYTES >> 20
    )]
    TooLarge {
        /// The file.
        path: std::path::PathBuf,
    },
    /// It is not UTF-8 text.
    #[error("{}: not a text file (not UTF-8)", path.display())]
    NotText {
        /// The file.
        path: std::path::PathBuf,
    },
}

/// `text` cut to at most [`MAX_EXCERPT`] characters around the character at `column` (from
/// 0), with `…` where it was cut, and the column's position in the excerpt.
fn excerpt(text: &str, column: usize) -> (String, usize) {
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= MAX_EXCERPT {
        return (text.to_string(), column);
    }
    let start = column
        .saturating_sub(MAX_EXCERPT / 2)
        .min(chars.len() - MAX_EXCERPT);
    let end = start + MAX_EXCERPT;
    let mut out: String = if start > 0 {
        "…".into()
    } else {
        String::new()
    };
    let shift = column - start + usize::from(start > 0);
    out.extend(&chars[start..end]);
    if end < chars.len() {
        out.push('…');
    }
    (out, shift)
}

/// A TOML error as the `toml` crate words it, with its quote of the file cut to an excerpt
/// ([`MAX_EXCERPT`]): a line of megabytes is never repeated whole.
fn parse_message(text: &str, e: &toml::de::Error) -> String {
    let Some(span) = e.span() else {
        return shorten(&e.to_string());
    };
    let at = span.start.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..at].chars().count();
    let line_text = text[line_start..].split('\n').next().unwrap_or("");
    let (quote, caret) = excerpt(line_text.trim_end_matches('\r'), column);
    let margin = line.to_string().len();
    let message = overrides::in_plain_words(e.message(), key_before(&text[line_start..at]), None);
    format!(
        "TOML parse error at line {line}, column {}\n{:margin$} |\n{line} | {quote}\n{:margin$} | {}^\n{}",
        column + 1,
        "",
        "",
        " ".repeat(caret),
        shorten(&message)
    )
}

/// The name of the field whose value begins where `line_before` ends: `leader_antennas` of
/// `leader_antennas = `; `None` within a list.
fn key_before(line_before: &str) -> Option<&str> {
    let key = line_before.trim_end().strip_suffix('=')?.trim_end();
    let key = key.rsplit([' ', '\t', '{', ',']).next()?;
    key.rsplit('.').next().map(|k| k.trim_matches('"'))
}

/// Every line of `message` cut to [`MAX_EXCERPT`] characters: an error that quotes a value
/// of the user's quotes at most that much of it.
pub fn shorten(message: &str) -> String {
    message
        .split('\n')
        .map(|line| {
            if line.chars().count() <= MAX_EXCERPT {
                line.to_string()
            } else {
                let mut cut: String = line.chars().take(MAX_EXCERPT).collect();
                cut.push('…');
                cut
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

impl ExperimentError {
    /// The error with every quote of the user's text cut short ([`shorten`]).
    fn shortened(self) -> Self {
        match self {
            ExperimentError::Parse(m) => ExperimentError::Parse(shorten(&m)),
            ExperimentError::Field { field, message } => ExperimentError::Field {
                field: shorten(&field),
                message: shorten(&message),
            },
            other => other,
        }
    }
}

impl ExperimentFile {
    /// The seed of a file that gives none.
    pub const DEFAULT_SEED: u64 = 1;

    /// The text of the experiment file at `path`, refused unread beyond
    /// [`MAX_FILE_BYTES`].
    pub fn read_text(path: &std::path::Path) -> Result<String, ReadError> {
        use std::io::Read as _;
        let io = |source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let mut bytes = Vec::new();
        file.take(MAX_FILE_BYTES as u64 + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() > MAX_FILE_BYTES {
            return Err(ReadError::TooLarge {
                path: path.to_path_buf(),
            });
        }
        String::from_utf8(bytes).map_err(|_| ReadError::NotText {
            path: path.to_path_buf(),
        })
    }

    /// Parses TOML text strictly; text longer than [`MAX_FILE_BYTES`] is refused unparsed,
    /// and an error quotes at most `MAX_EXCERPT` (200) characters of it.
    pub fn parse(text: &str) -> Result<Self, ExperimentError> {
        if text.len() > MAX_FILE_BYTES {
            return Err(ExperimentError::Parse(format!(
                "an experiment file has at most {} MB, this one has {:.1} MB",
                MAX_FILE_BYTES >> 20,
                text.len() as f64 / (1 << 20) as f64
            )));
        }
        toml::from_str(text).map_err(|e| ExperimentError::Parse(parse_message(text, &e)))
    }

    /// Validates every field and builds the [`Experiment`]; an error names the field and
    /// quotes at most `MAX_EXCERPT` (200) characters of a value.
    pub fn resolve(&self) -> Result<Experiment, ExperimentError> {
        self.resolve_unshortened()
            .map_err(ExperimentError::shortened)
    }

    fn resolve_unshortened(&self) -> Result<Experiment, ExperimentError> {
        if self.runs == 0 || self.runs > MAX_RUNS {
            return Err(field_error(
                "runs",
                format!("must be between 1 and {MAX_RUNS}, got {}", self.runs),
            ));
        }
        check_name("name", &self.name)?;
        let Environment {
            model,
            link,
            channel,
            scenario,
            formation,
        } = self.resolve_environment()?;
        let schemes = self.resolve_schemes()?;
        let sweeps = self.resolve_sweeps()?;
        let trajectory = self
            .trajectory
            .as_ref()
            .map(|t| {
                check_point("trajectory", t.snr_db, t.l_max)?;
                if t.realization >= self.runs {
                    return Err(field_error(
                        "trajectory.realization",
                        "must be smaller than runs",
                    ));
                }
                Ok(TrajectorySpec {
                    point: Point::new(t.snr_db, t.l_max),
                    realization: t.realization,
                })
            })
            .transpose()?;
        let figures = match &self.figures {
            Some(list) => self.resolve_figures(list, &sweeps)?,
            None => default_figures(&sweeps),
        };
        let comparisons = self.resolve_comparisons(&schemes, &sweeps)?;
        let experiment = Experiment {
            name: self.name.clone(),
            seed: self.seed,
            runs: self.runs,
            model,
            link,
            channel,
            scenario,
            formation,
            schemes,
            sweeps,
            trajectory,
            figures,
            comparisons,
            file: self.clone(),
        };
        check_references(&experiment)?;
        check_formation_precoders(&experiment)?;
        Ok(experiment)
    }

    /// The part of the file a point may change — model, link, link models, scenario — each
    /// checked, with the horizon in slots, as a simulation will.
    fn resolve_environment(&self) -> Result<Environment, ExperimentError> {
        let model = self.model.resolve()?;
        let link = LinkParams {
            leader_antennas: self.link.leader_antennas,
            follower_antennas: self.link.follower_antennas,
            max_power: self.link.max_power,
            state_bound: self.link.state_bound,
            snr_db: 0.0,
            sampling: self.link.sampling,
        };
        let mut config = crate::simulation::SimConfig::new(model, link, self.scenario)?
            .with_channel(self.channel)?;
        let mut link = link;
        if let Some(section) = &self.formation {
            let formation = section.resolve(&config.model, &link)?;
            if formation.is_single() {
                // One follower is the paper's system: its offset and antennas, no formation.
                link.follower_antennas = formation.followers()[0].antennas;
                config.model = formation.models()[0].clone();
                config.link = link;
            } else {
                config.formation = Some(Arc::new(formation));
            }
            config.validate()?;
        }
        Ok(Environment {
            model: config.model,
            link,
            channel: self.channel,
            scenario: self.scenario,
            formation: config.formation,
        })
    }

    fn resolve_schemes(&self) -> Result<Vec<SchemeSpec>, ExperimentError> {
        if self.schemes.is_empty() {
            return Err(field_error("scheme", "at least one scheme is needed"));
        }
        let mut out: Vec<SchemeSpec> = Vec::new();
        for (i, s) in self.schemes.iter().enumerate() {
            let at = |f: &str| format!("scheme[{i}].{f}");
            check_name(&at("name"), &s.name)?;
            if out.iter().any(|o| o.name == s.name) {
                return Err(field_error(
                    at("name"),
                    format!("\"{}\" is used twice", s.name),
                ));
            }
            if s.drift.is_some() && s.trigger != TriggerKind::Event {
                return Err(field_error(
                    at("drift"),
                    "only event-triggered schemes have a drift form",
                ));
            }
            if s.interval.is_some() && s.trigger != TriggerKind::Periodic {
                return Err(field_error(
                    at("interval"),
                    "only periodic schemes have an interval",
                ));
            }
            if s.match_interval.is_some() && s.trigger == TriggerKind::Periodic {
                return Err(field_error(
                    at("match_interval"),
                    "a periodic scheme matches another with interval = \"<scheme>\"",
                ));
            }
            let other = |field: &str, name: &str| -> Result<usize, ExperimentError> {
                match self.schemes.iter().position(|o| o.name == name) {
                    Some(index) if index != i => Ok(index),
                    Some(_) => Err(field_error(at(field), "a scheme cannot match itself")),
                    None => Err(field_error(
                        at(field),
                        format!("\"{name}\" is not the name of a scheme"),
                    )),
                }
            };
            let trigger = match s.trigger {
                TriggerKind::Event => TriggerSpec::Event {
                    drift: s.drift.unwrap_or_default(),
                },
                TriggerKind::Threshold => TriggerSpec::Threshold,
                TriggerKind::EstimationError => TriggerSpec::EstimationError,
                TriggerKind::Periodic => match &s.interval {
                    None => {
                        return Err(field_error(
                            at("interval"),
                            "a periodic scheme needs an interval",
                        ));
                    }
                    Some(IntervalValue::Slots(v)) => {
                        if !(v.is_finite() && *v >= 1.0) {
                            return Err(field_error(
                                at("interval"),
                                format!("must be a finite number ≥ 1 slot, got {v}"),
                            ));
                        }
                        TriggerSpec::Periodic(IntervalSpec::Slots(*v))
                    }
                    Some(IntervalValue::Scheme(name)) => {
                        TriggerSpec::Periodic(IntervalSpec::MatchedTo(other("interval", name)?))
                    }
                },
            };
            let match_interval = s
                .match_interval
                .as_deref()
                .map(|name| other("match_interval", name))
                .transpose()?;
            out.push(SchemeSpec {
                name: s.name.clone(),
                trigger,
                precoder: s.precoder,
                match_interval,
            });
        }
        Ok(out)
    }

    fn resolve_sweeps(&self) -> Result<Vec<Sweep>, ExperimentError> {
        if self.sweeps.is_empty() {
            return Err(field_error("sweep", "at least one sweep is needed"));
        }
        let mut out: Vec<Sweep> = Vec::new();
        for (i, s) in self.sweeps.iter().enumerate() {
            let at = |f: &str| format!("sweep[{i}].{f}");
            check_name(&at("name"), &s.name)?;
            // "trajectory" names the traced realization in run errors and replays.
            if out.iter().any(|o| o.name == s.name) || s.name == "trajectory" {
                return Err(field_error(
                    at("name"),
                    format!("\"{}\" is used twice or reserved", s.name),
                ));
            }
            let (snrs, lmaxs) = (s.snr_db.to_vec(), s.l_max.to_vec());
            if snrs.is_empty() {
                return Err(field_error(at("snr_db"), "is an empty list"));
            }
            if lmaxs.is_empty() {
                return Err(field_error(at("l_max"), "is an empty list"));
            }
            let (fields, combinations) = self.resolve_vary(i, s)?;
            let count = snrs
                .len()
                .saturating_mul(lmaxs.len())
                .saturating_mul(combinations.len().max(1));
            if count > MAX_POINTS {
                return Err(field_error(
                    at("snr_db"),
                    format!("with l_max and vary gives {count} points, more than {MAX_POINTS}"),
                ));
            }
            let mut points = Vec::with_capacity(count);
            let mut environments = Vec::new();
            for &snr_db in &snrs {
                for &l_max in &lmaxs {
                    check_point(&format!("sweep[{i}]"), snr_db, l_max)?;
                    if combinations.is_empty() {
                        points.push(Point::new(snr_db, l_max));
                    }
                    for (values, environment) in &combinations {
                        points.push(Point {
                            snr_db,
                            l_max,
                            values: values.clone(),
                        });
                        environments.push(Arc::clone(environment));
                    }
                }
            }
            let match_interval = match &s.match_interval {
                None => None,
                Some(name) => match self.schemes.iter().position(|o| &o.name == name) {
                    Some(index) => Some(index),
                    None => {
                        return Err(field_error(
                            at("match_interval"),
                            format!("\"{name}\" is not the name of a scheme"),
                        ));
                    }
                },
            };
            out.push(Sweep {
                name: s.name.clone(),
                points,
                match_interval,
                fields,
                environments,
            });
        }
        Ok(out)
    }

    /// The names of sweep `index`'s varied fields and every combination of their values,
    /// each with the environment it makes (checked: an unknown field, a wrong type or an
    /// out-of-range value is an error naming the sweep, the field and the value).
    #[allow(clippy::type_complexity)]
    fn resolve_vary(
        &self,
        index: usize,
        sweep: &SweepSection,
    ) -> Result<(Vec<String>, Vec<(Vec<f64>, Arc<Environment>)>), ExperimentError> {
        if sweep.vary.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        let mut names: Vec<String> = Vec::new();
        for (j, v) in sweep.vary.iter().enumerate() {
            let at = |f: &str| format!("sweep[{index}].vary[{j}].{f}");
            let paths = v.field.paths();
            if paths.is_empty() {
                return Err(field_error(at("field"), "names no field"));
            }
            for path in &paths {
                overrides::check_path(path).map_err(|e| field_error(at("field"), e.to_string()))?;
                if ["link.snr_db", "link.l_max"].contains(path) {
                    return Err(field_error(
                        at("field"),
                        "snr_db and l_max are the sweep's own",
                    ));
                }
            }
            if v.values.is_empty() {
                return Err(field_error(at("values"), "is an empty list"));
            }
            for value in &v.values {
                if number(value).is_none() {
                    return Err(field_error(
                        at("values"),
                        format!(
                            "{value} is not a number: a sweep varies number fields only (of {}); \
                             a string field such as link.sampling cannot be varied: give each \
                             value its own scheme or experiment",
                            overrides::SETTABLE_SECTIONS.join(", ")
                        ),
                    ));
                }
            }
            let name = v.name.clone().unwrap_or_else(|| paths.join("+"));
            check_field_name(&at("name"), &name)?;
            if names.contains(&name) {
                return Err(field_error(at("name"), format!("\"{name}\" is used twice")));
            }
            names.push(name);
        }
        // Every combination, the first field outermost.
        let mut combinations: Vec<Vec<usize>> = vec![Vec::new()];
        for v in &sweep.vary {
            combinations = combinations
                .into_iter()
                .flat_map(|c| {
                    (0..v.values.len()).map(move |k| {
                        let mut next = c.clone();
                        next.push(k);
                        next
                    })
                })
                .collect();
            if combinations.len() > MAX_POINTS {
                return Err(field_error(
                    format!("sweep[{index}].vary"),
                    format!("gives more than {MAX_POINTS} combinations"),
                ));
            }
        }
        combinations
            .into_iter()
            .map(|c| {
                let assignments: Vec<(&str, &toml::Value)> = sweep
                    .vary
                    .iter()
                    .zip(&c)
                    .flat_map(|(v, &k)| v.field.paths().into_iter().map(move |p| (p, &v.values[k])))
                    .collect();
                let values: Vec<f64> = sweep
                    .vary
                    .iter()
                    .zip(&c)
                    .map(|(v, &k)| number(&v.values[k]).expect("checked above"))
                    .collect();
                let described = assignments
                    .iter()
                    .map(|(p, v)| format!("{p} = {v}"))
                    .collect::<Vec<_>>()
                    .join(", ");
                let wrap = |e: ExperimentError| {
                    field_error(format!("sweep[{index}] at {described}"), e.to_string())
                };
                let file = overrides::with_values(self, &assignments).map_err(wrap)?;
                let environment = file.resolve_environment().map_err(wrap)?;
                Ok((values, Arc::new(environment)))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(|c| (names, c))
    }

    fn resolve_figures(
        &self,
        list: &[FigureSection],
        sweeps: &[Sweep],
    ) -> Result<Vec<FigureSpec>, ExperimentError> {
        let mut out: Vec<FigureSpec> = Vec::new();
        for (i, f) in list.iter().enumerate() {
            let at = |x: &str| format!("figure[{i}].{x}");
            check_name(&at("name"), &f.name)?;
            let reserved = [
                super::TRAJECTORY_FIGURE,
                "formation_trajectory_sx",
                "formation_trajectory_sy",
            ];
            if out.iter().any(|o| o.name == f.name) || reserved.contains(&f.name.as_str()) {
                return Err(field_error(
                    at("name"),
                    format!("\"{}\" is used twice or reserved", f.name),
                ));
            }
            let Some(sweep) = sweeps.iter().position(|s| s.name == f.sweep) else {
                return Err(field_error(
                    at("sweep"),
                    format!("no sweep is named \"{}\"", f.sweep),
                ));
            };
            if let Some(key) = &f.reference
                && super::reference::lookup(key).is_none()
            {
                return Err(field_error(
                    at("reference"),
                    format!(
                        "no paper values are named \"{key}\" (known: {})",
                        super::reference::keys().join(", ")
                    ),
                ));
            }
            let x = match f.x.as_str() {
                "snr_db" => FigureX::SnrDb,
                "l_max" => FigureX::LMax,
                "interval_slots" => FigureX::IntervalSlots,
                field => match sweeps[sweep].fields.iter().position(|n| n == field) {
                    Some(k) => FigureX::Field(k),
                    None => {
                        return Err(field_error(
                            at("x"),
                            format!(
                                "\"{field}\" is none of snr_db, l_max, interval_slots or a field sweep \"{}\" varies ({})",
                                f.sweep,
                                sweeps[sweep].fields.join(", ")
                            ),
                        ));
                    }
                },
            };
            out.push(FigureSpec {
                name: f.name.clone(),
                sweep,
                x,
                y: f.y,
                reference: f.reference.clone(),
                medians: f.medians.unwrap_or(true),
            });
        }
        Ok(out)
    }
}

impl ExperimentFile {
    fn resolve_comparisons(
        &self,
        schemes: &[SchemeSpec],
        sweeps: &[Sweep],
    ) -> Result<Vec<ComparisonSpec>, ExperimentError> {
        let mut out = Vec::new();
        for (i, c) in self.comparisons.iter().enumerate() {
            let at = |x: &str| format!("comparison[{i}].{x}");
            let scheme = |field: &str, name: &str| {
                schemes
                    .iter()
                    .position(|s| s.name == name)
                    .ok_or_else(|| field_error(at(field), format!("no scheme is named \"{name}\"")))
            };
            let Some(sweep) = sweeps.iter().position(|s| s.name == c.sweep) else {
                return Err(field_error(
                    at("sweep"),
                    format!("no sweep is named \"{}\"", c.sweep),
                ));
            };
            let (better, than) = (scheme("better", &c.better)?, scheme("than", &c.than)?);
            if better == than {
                return Err(field_error(at("than"), "compares a scheme with itself"));
            }
            if c.question.trim().is_empty() {
                return Err(field_error(at("question"), "is empty"));
            }
            out.push(ComparisonSpec {
                section: c.section.clone().unwrap_or_else(|| "Comparisons".into()),
                question: c.question.clone(),
                sweep,
                better,
                than,
            });
        }
        Ok(out)
    }
}

/// A matched scheme's reference must run in the first stage: it may not be matched itself
/// in the same sweep (or the trajectory), or the two would wait for each other.
fn check_references(experiment: &Experiment) -> Result<(), ExperimentError> {
    let contexts = (0..experiment.sweeps.len())
        .map(Some)
        .chain(experiment.trajectory.as_ref().map(|_| None));
    for sweep in contexts {
        for (i, spec) in experiment.schemes.iter().enumerate() {
            let matching = experiment.matching(sweep, i);
            let Some(r) = matching.reference() else {
                continue;
            };
            if experiment.matching(sweep, r) != Matching::None {
                let field = match (matching, sweep) {
                    (Matching::Interval(_), _) => format!("scheme[{i}].interval"),
                    (_, _) if spec.match_interval.is_some() => {
                        format!("scheme[{i}].match_interval")
                    }
                    (_, Some(s)) => format!("sweep[{s}].match_interval"),
                    (_, None) => format!("scheme[{i}].match_interval"),
                };
                let place = match sweep {
                    Some(s) => format!(" in sweep \"{}\"", experiment.sweeps[s].name),
                    None => " in the trajectory".into(),
                };
                return Err(field_error(
                    field,
                    format!(
                        "\"{}\" is itself matched to another scheme{place}; a reference must not be matched",
                        experiment.schemes[r].name
                    ),
                ));
            }
        }
    }
    // A sweep's match_interval must calibrate something: the threshold-type schemes other
    // than its reference that do not name a reference of their own.
    for (k, sweep) in experiment.sweeps.iter().enumerate() {
        let Some(r) = sweep.match_interval else {
            continue;
        };
        let calibrated = experiment
            .schemes
            .iter()
            .enumerate()
            .filter(|&(i, s)| i != r && s.has_threshold() && s.match_interval.is_none())
            .count();
        if calibrated == 0 {
            return Err(field_error(
                format!("sweep[{k}].match_interval"),
                "no other event-, threshold- or estimation-error-triggered scheme to calibrate",
            ));
        }
    }
    Ok(())
}

/// A formation of several followers takes the multicast precoders only (SPEC 12): checked
/// at every point where one flies, naming the scheme.
fn check_formation_precoders(experiment: &Experiment) -> Result<(), ExperimentError> {
    let several = experiment.formation.is_some()
        || experiment
            .sweeps
            .iter()
            .flat_map(|s| &s.environments)
            .any(|e| e.formation.is_some());
    if !several {
        return Ok(());
    }
    for (i, s) in experiment.schemes.iter().enumerate() {
        use crate::simulation::PrecoderKind as K;
        if !matches!(s.precoder, K::Neediest | K::SumTrace | K::WaterFilling) {
            return Err(field_error(
                format!("scheme[{i}].precoder"),
                format!(
                    "\"{}\" serves one follower; a formation of several takes neediest, \
                     sum_trace or water_filling (on the stacked channel)",
                    s.precoder.name()
                ),
            ));
        }
    }
    Ok(())
}

/// One figure per sweep and metric, against the swept axis (SNR if it varies, else `L_max`).
fn default_figures(sweeps: &[Sweep]) -> Vec<FigureSpec> {
    let mut out = Vec::new();
    for (i, s) in sweeps.iter().enumerate() {
        let snr_varies = s.points.iter().any(|p| p.snr_db != s.points[0].snr_db);
        let x = if !s.fields.is_empty() {
            FigureX::Field(0)
        } else if snr_varies {
            FigureX::SnrDb
        } else {
            FigureX::LMax
        };
        for y in [
            FigureY::Deviation,
            FigureY::InputPower,
            FigureY::IntervalSlots,
        ] {
            out.push(FigureSpec {
                name: format!("{}_{}", s.name, y.key()),
                sweep: i,
                x,
                y,
                reference: None,
                medians: true,
            });
        }
    }
    out
}

/// A varied value as a number (an integer or a float), or `None`.
fn number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(x) if x.is_finite() => Some(*x),
        _ => None,
    }
}

/// A varied field's name becomes a CSV column and an axis: letters, digits, `_`, `-`, `.`
/// and `+`.
fn check_field_name(field: &str, name: &str) -> Result<(), ExperimentError> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.+".contains(c));
    if ok {
        Ok(())
    } else {
        Err(field_error(
            field,
            format!("\"{name}\" must be 1–128 letters, digits, '_', '-', '.' or '+'"),
        ))
    }
}

fn check_point(at: &str, snr_db: f64, l_max: f64) -> Result<(), ExperimentError> {
    if !snr_db.is_finite() {
        return Err(field_error(
            format!("{at}.snr_db"),
            format!("must be a finite number, got {snr_db}"),
        ));
    }
    if !(l_max.is_finite() && l_max >= 0.0) {
        return Err(field_error(
            format!("{at}.l_max"),
            format!("must be a finite number ≥ 0, got {l_max}"),
        ));
    }
    Ok(())
}

/// Names become file names: letters, digits, `_` and `-` only.
fn check_name(field: &str, name: &str) -> Result<(), ExperimentError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(field_error(
            field,
            format!("\"{name}\" must be 1–64 letters, digits, '_' or '-'"),
        ))
    }
}
