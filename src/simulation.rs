//! Simulation: one realization of the closed loop of Fig. 1 — leader, link, filter, trigger,
//! follower — slot by slot, and its metrics (SPEC 9).
//!
//! ```text
//! slot k:  ê = x_F − Cx̂⁻ − s̄;   send = trigger(ê, x̂⁻, Σ⁻)
//!          if send: H ~ CN(0,1), F = precoder(H, Σ⁻), y = HFx_L + z, filter update
//!          u_F = −K(x_F − Cx̂ − s̄),   u_L = −K(x_L − x_ref(kT_s))
//!          x ← Ax + Bu + w for both;  filter predict
//! ```
//!
//! Randomness comes from independent ChaCha8 streams keyed by (seed, sweep point,
//! realization, purpose), so a realization is reproducible on its own and the schemes of one
//! realization share their plant noise. The channel and receiver-noise streams are positioned
//! by slot, so both schemes also see the same `H_k` in every slot where they transmit, and a
//! slot without a transmission draws nothing. ChaCha only keys: each stream, and each slot's
//! position in the slot-positioned ones, seeds a xoshiro256++ generator that draws the
//! numbers at a third of ChaCha's cost per normal (Blackman & Vigna 2021). The loop allocates nothing for the paper's
//! 8×8 arrays (all matrices are on the stack); other array sizes use dynamic matrices.

use crate::channel::{
    self, C64, ChannelMatrix, ChannelModel, LinkAllocator, PrecoderMatrix, RayleighFading, Received,
};
use crate::control::{formation_input, tracking_input};
use crate::estimation::{EstimationError, Information, KalmanFilter, Prior};
use crate::linalg::{SparseMatrix, all_finite};
use crate::model::Model;
use crate::plant::{InputVector, StateMatrix, StateVector};
use crate::precoding::{Allocation, LyapunovDrift, Precoder, PrecodingError, WaterFilling};
use crate::scenario::{LeaderInput, Scenario, ScenarioError};
use crate::trigger::{self, DriftForm, EventTrigger, PeriodicSchedule, SlotState, Trigger};
use nalgebra::{DefaultAllocator, Dim, DimSub, Dyn, OMatrix, OVector, U1, U8};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The most antennas on either side: larger arrays would not fit the matrices in memory
/// long before they made sense for a UAV.
pub const MAX_ANTENNAS: usize = 1024;
/// The most slots one realization may simulate (10⁷ slots: ten seconds of computation, and a
/// traced run of about 2 GB).
pub const MAX_SLOTS: u64 = 10_000_000;

/// The wireless link's parameters (Sec. II-B, Table I; SPEC 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkParams {
    /// Transmit antennas `N_L` at the leader.
    pub leader_antennas: usize,
    /// Receive antennas `N_F` at the follower.
    pub follower_antennas: usize,
    /// `SNR = P_max/σ_z²` in dB.
    pub snr_db: f64,
    /// Maximum transmit power `P_max`.
    pub max_power: f64,
    /// The bound `q ≥ ‖x_L‖²` that scales the per-transmission budget `tr(FᴴF) ≤ P_max/q`.
    pub state_bound: f64,
}

impl Default for LinkParams {
    fn default() -> Self {
        Self {
            leader_antennas: 8,
            follower_antennas: 8,
            snr_db: 10.0,
            max_power: 1.0,
            state_bound: 3.0,
        }
    }
}

impl LinkParams {
    /// The receiver noise variance `σ_z²` per complex entry.
    pub fn noise_variance(&self) -> f64 {
        channel::noise_variance(self.snr_db, self.max_power)
    }

    /// The per-transmission precoder budget `P_max/q`.
    pub fn power_budget(&self) -> f64 {
        self.max_power / self.state_bound
    }

    /// Checks every field, naming the offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |field, message: &str| {
            Err(ConfigError::Link {
                field,
                message: message.into(),
            })
        };
        for (field, n) in [
            ("leader_antennas", self.leader_antennas),
            ("follower_antennas", self.follower_antennas),
        ] {
            if n == 0 || n > MAX_ANTENNAS {
                return err(
                    field,
                    &format!("must be between 1 and {MAX_ANTENNAS}, got {n}"),
                );
            }
        }
        if !self.snr_db.is_finite() {
            return err("snr_db", "must be a finite number");
        }
        if !(self.max_power.is_finite() && self.max_power > 0.0) {
            return err("max_power", "must be positive and finite");
        }
        if !(self.state_bound.is_finite() && self.state_bound > 0.0) {
            return err("state_bound", "must be positive and finite");
        }
        let sigma2 = self.noise_variance();
        if !(sigma2.is_finite() && sigma2 > 0.0) {
            return err("snr_db", "gives a noise variance that is zero or infinite");
        }
        Ok(())
    }
}

/// An invalid simulation configuration.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// A link parameter is out of range.
    #[error("link.{field}: {message}")]
    Link {
        /// The offending field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A scenario parameter is out of range.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A scheme parameter is out of range.
    #[error("scheme.{field}: {message}")]
    Scheme {
        /// The offending field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Everything one realization needs except the scheme and the seed.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// The validated model of Table I.
    pub model: Model,
    /// The wireless link.
    pub link: LinkParams,
    /// The leader's path and the initial states.
    pub scenario: Scenario,
}

impl SimConfig {
    /// A configuration from its parts, validated.
    pub fn new(model: Model, link: LinkParams, scenario: Scenario) -> Result<Self, ConfigError> {
        let config = Self {
            model,
            link,
            scenario,
        };
        config.validate()?;
        Ok(config)
    }

    /// Checks the link, the scenario and that the horizon is between one slot and
    /// [`MAX_SLOTS`] slots of the model's sample time.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.link.validate()?;
        self.scenario.validate()?;
        let ts = self.model.params().sample_time;
        let slots = (self.scenario.horizon / ts).round();
        if !(slots >= 1.0 && slots <= MAX_SLOTS as f64) {
            return Err(ConfigError::Scenario(ScenarioError {
                field: "horizon",
                message: format!(
                    "gives {slots} slots of {ts} s; it must give between 1 and {MAX_SLOTS}"
                ),
            }));
        }
        Ok(())
    }

    /// The paper's configuration at the given SNR (Table I, SPEC 3 and 4).
    pub fn paper(snr_db: f64) -> Self {
        Self::new(
            Model::paper(),
            LinkParams {
                snr_db,
                ..LinkParams::default()
            },
            Scenario::default(),
        )
        .expect("the paper's configuration is valid")
    }
}

/// When to transmit (SPEC 7, 8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TriggerPolicy {
    /// The paper's event trigger with threshold `L_max`.
    Event {
        /// The threshold `L_max ≥ 0`.
        l_max: f64,
        /// The expected-drift expression.
        #[serde(default)]
        drift: DriftForm,
    },
    /// Periodic transmission every `interval = ΔT/T_s` slots on average.
    Periodic {
        /// The average interval in slots, at least 1.
        interval: f64,
    },
}

/// Which precoder shapes a transmission (SPEC 6, 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PrecoderKind {
    /// The proposed Lyapunov-drift precoder `F*` (eq. F_opt).
    LyapunovDrift,
    /// The capacity-maximising water-filling baseline `F = VΓ`.
    WaterFilling,
}

/// A communication scheme: a trigger composed with a precoder. The paper compares two
/// compositions ([`Scheme::proposed`], [`Scheme::baseline`]); the other two are ablations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scheme {
    /// When to transmit.
    pub trigger: TriggerPolicy,
    /// How to precode.
    pub precoder: PrecoderKind,
}

impl Scheme {
    /// The paper's proposed scheme: event trigger (exact drift) with the Lyapunov precoder.
    pub fn proposed(l_max: f64) -> Self {
        Self {
            trigger: TriggerPolicy::Event {
                l_max,
                drift: DriftForm::Exact,
            },
            precoder: PrecoderKind::LyapunovDrift,
        }
    }

    /// The paper's baseline: periodic transmission with water-filling.
    pub fn baseline(interval: f64) -> Self {
        Self {
            trigger: TriggerPolicy::Periodic { interval },
            precoder: PrecoderKind::WaterFilling,
        }
    }

    /// Checks the scheme's parameters, naming the offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.instantiate().map(|_| ())
    }

    fn instantiate(&self) -> Result<AnyTrigger, ConfigError> {
        match self.trigger {
            TriggerPolicy::Event { l_max, drift } => {
                if !(l_max.is_finite() && l_max >= 0.0) {
                    return Err(ConfigError::Scheme {
                        field: "l_max",
                        message: format!("must be a finite number ≥ 0, got {l_max}"),
                    });
                }
                Ok(AnyTrigger::Event(EventTrigger { l_max, drift }))
            }
            TriggerPolicy::Periodic { interval } => PeriodicSchedule::new(interval)
                .map(AnyTrigger::Periodic)
                .ok_or_else(|| ConfigError::Scheme {
                    field: "interval",
                    message: format!("must be ≥ 1 slot (or infinite: never), got {interval}"),
                }),
        }
    }
}

/// The run-time trigger of a [`TriggerPolicy`] (enum dispatch: no allocation, no `dyn`).
enum AnyTrigger {
    Event(EventTrigger),
    Periodic(PeriodicSchedule),
}

impl Trigger for AnyTrigger {
    fn decide(&mut self, model: &Model, state: &SlotState<'_>) -> bool {
        match self {
            AnyTrigger::Event(t) => t.decide(model, state),
            AnyTrigger::Periodic(t) => t.decide(model, state),
        }
    }
}

impl<NF: Dim, NL: Dim> Precoder<NF, NL> for PrecoderKind
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        prior: &Prior,
        noise_variance: f64,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Allocation, PrecodingError> {
        match self {
            PrecoderKind::LyapunovDrift => {
                LyapunovDrift.precode(h, prior, noise_variance, power, f)
            }
            PrecoderKind::WaterFilling => WaterFilling.precode(h, prior, noise_variance, power, f),
        }
    }
}

/// The key of one realization's random streams: (experiment seed, sweep point, realization).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RealizationSeed {
    /// The experiment's seed.
    pub seed: u64,
    /// The sweep point's index.
    pub point: u64,
    /// The realization's index within the point.
    pub realization: u64,
}

impl From<u64> for RealizationSeed {
    fn from(seed: u64) -> Self {
        Self {
            seed,
            point: 0,
            realization: 0,
        }
    }
}

/// What a random stream is used for; each purpose is an independent ChaCha stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
enum Purpose {
    PlantNoise = 1,
    Channel = 2,
    ReceiverNoise = 3,
    LeaderInput = 4,
}

/// 32-bit words reserved per slot in the slot-positioned streams; a channel and its noise
/// use a few hundred, so a slot never reads into the next one's.
const WORDS_PER_SLOT: u128 = 1 << 20;

impl RealizationSeed {
    fn stream(&self, purpose: Purpose) -> ChaCha8Rng {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&self.seed.to_le_bytes());
        key[8..16].copy_from_slice(&self.point.to_le_bytes());
        key[16..24].copy_from_slice(&self.realization.to_le_bytes());
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(purpose as u64);
        rng
    }
}

/// The generator that draws a stream's numbers, seeded with 256 bits of its ChaCha key
/// stream (at the current position): the keys stay ChaCha's, collision-free by
/// construction, and the bulk of the numbers comes cheaply.
fn drawing_generator(key_stream: &mut ChaCha8Rng) -> Xoshiro256PlusPlus {
    let mut seed = [0u8; 32];
    rand::Rng::fill_bytes(key_stream, &mut seed);
    Xoshiro256PlusPlus::from_seed(seed)
}

/// A failure during a run.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// The configuration or scheme is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A state, covariance or metric stopped being finite.
    #[error("a non-finite value appeared in slot {slot} ({what})")]
    NonFinite {
        /// The slot.
        slot: u64,
        /// Which quantity.
        what: &'static str,
    },
    /// The precoder failed.
    #[error("precoding failed in slot {slot}: {source}")]
    Precoding {
        /// The slot.
        slot: u64,
        /// The cause.
        source: PrecodingError,
    },
    /// The filter failed.
    #[error("the Kalman update failed in slot {slot}: {source}")]
    Estimation {
        /// The slot.
        slot: u64,
        /// The cause.
        source: EstimationError,
    },
}

/// One slot of a realization's trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlotRecord {
    /// Slot index k.
    pub slot: u64,
    /// Time `k·T_s` in seconds.
    pub time: f64,
    /// Leader state `x_L` (deviation frame).
    pub leader: StateVector,
    /// Follower state `x_F` (deviation frame).
    pub follower: StateVector,
    /// The follower's a-posteriori estimate `x̂_{k|k}` of the leader.
    pub estimate: StateVector,
    /// Whether the leader transmitted in this slot.
    pub transmitted: bool,
    /// The expected Lyapunov function `E[L_k] = êᵀPê + tr(CᵀPCΣ)` that the trigger saw,
    /// before this slot's transmission (Sec. III-B).
    pub expected_lyapunov: f64,
    /// The exact expected drift `E[ΔL_k]` without a transmission (SPEC 7), as the event
    /// trigger saw it.
    pub expected_drift: f64,
    /// The radiated power `‖F x_L‖²` of this slot's transmission; 0 without one.
    pub transmit_power: f64,
    /// `eᵀPe` of the true deviation.
    pub lyapunov: f64,
    /// `‖u_F‖²`.
    pub input_power: f64,
}

/// The metrics of one realization (SPEC 9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Slots simulated.
    pub slots: u64,
    /// Transmissions.
    pub transmissions: u64,
    /// Mean over slots of `eᵀPe`.
    pub mean_deviation: f64,
    /// Mean over slots of `‖u_F‖²`.
    pub mean_input_power: f64,
    /// Radiated energy `Σ_k ‖F_k x_{L,k}‖²` over transmissions, in units of power × slot.
    pub energy: f64,
}

impl RunMetrics {
    /// The average transmission interval `ΔT/T_s = slots/transmissions`; `None` without any
    /// transmission.
    pub fn interval_slots(&self) -> Option<f64> {
        (self.transmissions > 0).then(|| self.slots as f64 / self.transmissions as f64)
    }
}

/// The result of [`simulate`]: the metrics, the filter's final state and, on request, the
/// per-slot trace.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// The run's metrics.
    pub metrics: RunMetrics,
    /// The filter's covariance `Σ` after the last slot's prediction.
    pub final_covariance: StateMatrix,
    /// The filter's estimate `x̂` after the last slot's prediction (a priori for the slot
    /// after the horizon, as [`Self::final_covariance`]).
    pub final_estimate: StateVector,
    /// The leader's true state at the same time: with the two above, one sample of the
    /// filter's error `x_L − x̂ ~ N(0, Σ)` where the filter's model holds (SPEC 5).
    pub final_leader: StateVector,
    /// The per-slot trace (from [`simulate_with_trace`]).
    pub trace: Option<Vec<SlotRecord>>,
}

/// Runs one realization of `scheme` and returns its metrics.
pub fn simulate(
    config: &SimConfig,
    scheme: &Scheme,
    seed: impl Into<RealizationSeed>,
) -> Result<RunResult, SimError> {
    let (metrics, last) = dispatch(config, scheme, seed.into(), &mut ())?;
    Ok(RunResult {
        metrics,
        final_covariance: last.covariance,
        final_estimate: last.estimate,
        final_leader: last.leader,
        trace: None,
    })
}

/// Runs one realization of `scheme` and returns its metrics and per-slot trace.
pub fn simulate_with_trace(
    config: &SimConfig,
    scheme: &Scheme,
    seed: impl Into<RealizationSeed>,
) -> Result<RunResult, SimError> {
    let mut trace =
        Vec::with_capacity(config.scenario.slots(config.model.params().sample_time) as usize);
    let (metrics, last) = dispatch(config, scheme, seed.into(), &mut trace)?;
    Ok(RunResult {
        metrics,
        final_covariance: last.covariance,
        final_estimate: last.estimate,
        final_leader: last.leader,
        trace: Some(trace),
    })
}

/// Receives each slot's record; `()` discards them, a `Vec` keeps them. Quantities only the
/// trace shows (the expected drift of a periodic scheme, say) are computed only when
/// `ENABLED`, so an untraced run does no work for them.
trait Recorder {
    const ENABLED: bool;
    fn record(&mut self, record: SlotRecord);
}

impl Recorder for () {
    const ENABLED: bool = false;
    fn record(&mut self, _: SlotRecord) {}
}

impl Recorder for Vec<SlotRecord> {
    const ENABLED: bool = true;
    fn record(&mut self, record: SlotRecord) {
        self.push(record);
    }
}

/// The filter and the leader after the last slot's prediction.
struct FinalState {
    covariance: StateMatrix,
    estimate: StateVector,
    leader: StateVector,
}

/// The paper's array size, which runs on fixed-size (stack) matrices.
const PAPER_ANTENNAS: usize = 8;

fn dispatch(
    config: &SimConfig,
    scheme: &Scheme,
    seed: RealizationSeed,
    recorder: &mut impl Recorder,
) -> Result<(RunMetrics, FinalState), SimError> {
    let link = &config.link;
    match (link.follower_antennas, link.leader_antennas) {
        (PAPER_ANTENNAS, PAPER_ANTENNAS) => {
            run::<U8, U8, _>(config, scheme, seed, U8, U8, recorder)
        }
        (nf, nl) => run::<Dyn, Dyn, _>(config, scheme, seed, Dyn(nf), Dyn(nl), recorder),
    }
}

/// The slot loop of the module docs, for `N_F × N_L` antennas.
fn run<NF: Dim, NL: DimSub<U1>, R: Recorder>(
    config: &SimConfig,
    scheme: &Scheme,
    seed: RealizationSeed,
    nf: NF,
    nl: NL,
    recorder: &mut R,
) -> Result<(RunMetrics, FinalState), SimError>
where
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    config.validate()?;
    let mut trigger = scheme.instantiate()?;
    let mut precoder = scheme.precoder;
    let (model, scenario) = (&config.model, &config.scenario);
    let params = model.params();
    let (ts, gravity) = (params.sample_time, params.gravity);
    let (selector, offset) = (&params.formation_selector, &params.formation_offset);
    let complex_noise = config.link.noise_variance();
    // The precoders see the noise per real dimension, as the filter does (SPEC 4).
    let effective_noise = complex_noise / 2.0;
    let budget = config.link.power_budget();

    let mut plant_rng = drawing_generator(&mut seed.stream(Purpose::PlantNoise));
    let mut channel_key = seed.stream(Purpose::Channel);
    let mut receiver_key = seed.stream(Purpose::ReceiverNoise);

    // The model-matched leader draws its input (and its initial error) from a stream of
    // its own, so that switching it on changes no other draw.
    let mut leader_input_rng = (scenario.leader_input == LeaderInput::WhiteNoise)
        .then(|| drawing_generator(&mut seed.stream(Purpose::LeaderInput)));
    let mut leader = scenario.leader_initial();
    let mut follower = scenario.follower_initial(selector, offset);
    let mut filter = KalmanFilter::new(
        model.a,
        model.filter_process_noise,
        leader,
        scenario.initial_covariance_matrix(),
    );
    if let Some(rng) = &mut leader_input_rng {
        // x_L,0 ~ N(x̂₀, σ₀I): the filter's prior is then the truth (SPEC 5).
        let root = scenario.initial_covariance.sqrt();
        leader += StateVector::from_fn(|_, _| {
            let xi: f64 = StandardNormal.sample(rng);
            root * xi
        });
    }
    let zero = C64::new(0.0, 0.0);
    let mut h: ChannelMatrix<NF, NL> = OMatrix::from_element_generic(nf, nl, zero);
    let mut f: PrecoderMatrix<NL> = OMatrix::from_element_generic(nl, nalgebra::Const, zero);
    let mut precoded: OVector<C64, NL> = OMatrix::from_element_generic(nl, U1, zero);
    let mut back: OVector<C64, NL> = OMatrix::from_element_generic(nl, U1, zero);
    let mut y: Received<NF> = OMatrix::from_element_generic(nf, U1, zero);

    let slots = scenario.slots(ts);
    let (mut sum_deviation, mut sum_input, mut energy, mut transmissions) = (0.0, 0.0, 0.0, 0u64);
    for slot in 0..slots {
        let prior_deviation = model.deviation(&follower, filter.estimate());
        let (expected_lyapunov, expected_drift) = if R::ENABLED {
            (
                trigger::expected_lyapunov(model, &prior_deviation, filter.covariance()),
                trigger::expected_drift(
                    model,
                    &prior_deviation,
                    filter.estimate(),
                    filter.covariance(),
                ),
            )
        } else {
            (0.0, 0.0)
        };
        let mut transmit_power = 0.0;
        let transmitted = trigger.decide(
            model,
            &SlotState {
                slot,
                deviation_estimate: &prior_deviation,
                leader_estimate: filter.estimate(),
                prior_covariance: filter.covariance(),
            },
        );
        if transmitted {
            channel_key.set_word_pos(u128::from(slot) * WORDS_PER_SLOT);
            receiver_key.set_word_pos(u128::from(slot) * WORDS_PER_SLOT);
            let mut channel_rng = drawing_generator(&mut channel_key);
            let mut receiver_rng = drawing_generator(&mut receiver_key);
            RayleighFading.draw(&mut channel_rng, &mut h);
            // The prior's decompositions are computed once, and only if the precoder or the
            // update asks for them.
            let prior = filter.prior();
            let allocation = precoder
                .precode(&h, &prior, effective_noise, budget, &mut f)
                .map_err(|source| SimError::Precoding { slot, source })?;
            channel::transmit(
                &h,
                &f,
                &leader,
                complex_noise,
                &mut receiver_rng,
                &mut precoded,
                &mut y,
            );
            let information = Information {
                matrix: allocation.information,
                vector: channel::information_vector(&h, &f, &y, complex_noise, &mut back),
            };
            filter
                .update(&information, &prior)
                .map_err(|source| SimError::Estimation { slot, source })?;
            // The radiated power of this transmission is ‖F x_L‖².
            transmit_power = precoded.norm_squared();
            energy += transmit_power;
            transmissions += 1;
        }
        // Without a transmission the estimate, and so the deviation estimate, is unchanged.
        let deviation_estimate = if transmitted {
            model.deviation(&follower, filter.estimate())
        } else {
            prior_deviation
        };
        let follower_input = formation_input(&model.gain, &deviation_estimate);
        let deviation = model.deviation(&follower, &leader);
        let lyapunov = model.lyapunov(&deviation);
        let input_power = follower_input.norm_squared();
        if !(lyapunov.is_finite() && input_power.is_finite()) {
            return Err(SimError::NonFinite {
                slot,
                what: "deviation or input",
            });
        }
        if !filter.covariance().trace().is_finite() {
            return Err(SimError::NonFinite {
                slot,
                what: "filter covariance",
            });
        }
        // eᵀPe weighs only some states; every state must stay finite.
        let finite = |x: &StateVector| all_finite(x.as_slice());
        if !(finite(&leader)
            && finite(&follower)
            && finite(filter.estimate())
            && energy.is_finite())
        {
            return Err(SimError::NonFinite {
                slot,
                what: "a state or the estimate",
            });
        }
        sum_deviation += lyapunov;
        sum_input += input_power;
        recorder.record(SlotRecord {
            slot,
            time: slot as f64 * ts,
            leader,
            follower,
            estimate: *filter.estimate(),
            transmitted,
            expected_lyapunov,
            expected_drift,
            transmit_power,
            lyapunov,
            input_power,
        });

        let leader_input = match &mut leader_input_rng {
            None => {
                let reference = scenario.leader_reference(slot as f64 * ts, gravity);
                tracking_input(&model.gain, &leader, &reference)
            }
            Some(rng) => {
                model.leader_input_root
                    * InputVector::from_fn(|_, _| StandardNormal.sample::<_>(&mut *rng))
            }
        };
        let a = &model.sparse.a;
        leader = a.mul_vector(&leader)
            + model.b * leader_input
            + plant_noise(&model.leader_noise_root, &mut plant_rng);
        follower = a.mul_vector(&follower)
            + model.b * follower_input
            + plant_noise(&model.follower_noise_root, &mut plant_rng);
        filter.predict();
    }
    let n = slots.max(1) as f64;
    let metrics = RunMetrics {
        slots,
        transmissions,
        mean_deviation: sum_deviation / n,
        mean_input_power: sum_input / n,
        energy,
    };
    Ok((
        metrics,
        FinalState {
            covariance: *filter.covariance(),
            estimate: *filter.estimate(),
            leader,
        },
    ))
}

/// Draws `w = W^{1/2} ξ`, `ξ ~ N(0, I)` (SPEC 1's plant noise).
fn plant_noise(root: &SparseMatrix, rng: &mut Xoshiro256PlusPlus) -> StateVector {
    let xi = StateVector::from_fn(|_, _| StandardNormal.sample(rng));
    root.mul_vector(&xi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed-size 8×8 path and the dynamic path compute the same realization: the same
    /// decisions, and metrics equal up to the rounding of a different summation order.
    #[test]
    fn fixed_and_dynamic_paths_agree() {
        let config = SimConfig::paper(5.0);
        for scheme in [Scheme::proposed(1.0), Scheme::baseline(6.5)] {
            let seed = RealizationSeed::from(3);
            let fixed = run::<U8, U8, _>(&config, &scheme, seed, U8, U8, &mut ())
                .unwrap()
                .0;
            let dynamic = run::<Dyn, Dyn, _>(&config, &scheme, seed, Dyn(8), Dyn(8), &mut ())
                .unwrap()
                .0;
            assert_eq!(fixed.transmissions, dynamic.transmissions);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
            assert!(close(fixed.mean_deviation, dynamic.mean_deviation));
            assert!(close(fixed.mean_input_power, dynamic.mean_input_power));
            assert!(close(fixed.energy, dynamic.energy));
        }
    }
}
