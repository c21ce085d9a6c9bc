//! The link models of an experiment (SPEC 10) as data — the `[channel]` section — and the
//! composed model they make. Every field is neutral by default, and a neutral value written
//! out (K = 0, ρ = 0, σ_e² = 0, p = 0) is the paper's link bit for bit.
//!
//! ```text
//! H_k = √(K/(K+1)) a_F a_Lᴴ + √(1/(K+1)) R_F^{1/2} X_{k+d} R_L^{1/2}
//! X: i.i.d. CN(0,1) per slot, or Gauss–Markov with ρ (or ρ = J₀(2π f_D T_s))
//! Ĥ_k: the same with X̂_k for X_{k+d}, X̂_k the MMSE estimate of X_k of error σ_e² (see Csi)
//! transmissions lost by Bernoulli(p) or Gilbert–Elliott
//! ```

use super::erasure::{Erasures, GilbertElliott};
use super::{
    ChannelMatrix, ChannelModel, Csi, GaussMarkov, Kronecker, RayleighFading, Rician,
    doppler_correlation,
};
use crate::streams::Streams;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A link-model parameter out of range; names the field.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("channel.{field}: {message}")]
pub struct ChannelError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

/// The name of the channel model that plays a file of matrices ([`ChannelParams::file`]).
pub const TRACE: &str = "trace";

/// The link models (SPEC 10), as the `[channel]` section of an experiment file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelParams {
    /// Where the scattered channel comes from (issue 26): absent, the composed fading model
    /// of the fields below; `"trace"`, the matrices of [`Self::file`]; any other name, a
    /// channel model the program registered ([`crate::parts`]). Erasures and the leader's
    /// CSI apply on top of every source.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// With `model = "trace"`: the `.npz` (or `.npy`) file of complex128 `H` of shape
    /// (realizations, slots, N_F, N_L), relative to the experiment file's folder.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Rician factor K ≥ 0 (linear); 0 is Rayleigh.
    pub rician_k: Option<f64>,
    /// Rician factor in dB, instead of `rician_k`.
    pub rician_k_db: Option<f64>,
    /// Line-of-sight angle at the leader in degrees from broadside; drawn uniformly in
    /// [−90°, 90°) per realization if absent.
    pub leader_angle_deg: Option<f64>,
    /// Line-of-sight angle at the follower in degrees; drawn per realization if absent.
    pub follower_angle_deg: Option<f64>,
    /// Exponential correlation ρ_L in `[0, 1)` between the leader's antennas.
    pub leader_correlation: f64,
    /// Exponential correlation ρ_F in `[0, 1)` between the follower's antennas.
    pub follower_correlation: f64,
    /// Gauss–Markov correlation ρ in `(−1, 1)` between successive slots; 0 (or absent) is
    /// independent fading per slot.
    pub time_correlation: Option<f64>,
    /// Doppler frequency f_D ≥ 0 in Hz, instead of `time_correlation`: ρ = J₀(2π f_D T_s);
    /// 0 is a static channel.
    pub doppler_hz: Option<f64>,
    /// The leader's channel-estimation error variance σ_e² in `[0, 1)`.
    pub csi_error: f64,
    /// The age d in slots of the leader's channel estimate (needs time correlation).
    pub csi_delay: u64,
    /// Bernoulli loss probability p in `[0, 1]` of each transmission.
    pub erasure_probability: f64,
    /// Bursty losses by a Gilbert–Elliott chain, instead of `erasure_probability`.
    pub gilbert_elliott: Option<GilbertElliott>,
}

fn in_unit(field: &'static str, value: f64, open_top: bool) -> Result<(), ChannelError> {
    let ok = value.is_finite() && value >= 0.0 && if open_top { value < 1.0 } else { value <= 1.0 };
    if ok {
        Ok(())
    } else {
        Err(ChannelError {
            field,
            message: format!(
                "must be in [0, 1{}, got {value}",
                if open_top { ")" } else { "]" }
            ),
        })
    }
}

impl ChannelParams {
    /// Checks every field, naming the offending one; `sample_time` is the model's `T_s`.
    pub fn validate(&self, sample_time: f64) -> Result<(), ChannelError> {
        let err = |field, message: String| Err(ChannelError { field, message });
        self.validate_source()?;
        if self.rician_k.is_some() && self.rician_k_db.is_some() {
            return err(
                "rician_k_db",
                "give rician_k or rician_k_db, not both".into(),
            );
        }
        if let Some(k) = self.rician_k
            && !(k.is_finite() && k >= 0.0)
        {
            return err("rician_k", format!("must be a finite number ≥ 0, got {k}"));
        }
        if let Some(k) = self.rician_k_db
            && !k.is_finite()
        {
            return err("rician_k_db", format!("must be a finite number, got {k}"));
        }
        for (field, angle) in [
            ("leader_angle_deg", self.leader_angle_deg),
            ("follower_angle_deg", self.follower_angle_deg),
        ] {
            if let Some(a) = angle
                && !(a.is_finite() && (-90.0..=90.0).contains(&a))
            {
                return err(field, format!("must be in [−90, 90] degrees, got {a}"));
            }
        }
        if self.leader_angle_deg.is_some() != self.follower_angle_deg.is_some() {
            return err(
                "follower_angle_deg",
                "give both angles (fixed line of sight) or neither (drawn per realization)".into(),
            );
        }
        in_unit("leader_correlation", self.leader_correlation, true)?;
        in_unit("follower_correlation", self.follower_correlation, true)?;
        if self.time_correlation.is_some() && self.doppler_hz.is_some() {
            return err(
                "doppler_hz",
                "give time_correlation or doppler_hz, not both".into(),
            );
        }
        if let Some(rho) = self.time_correlation
            && !(rho.is_finite() && rho > -1.0 && rho < 1.0)
        {
            return err("time_correlation", format!("must be in (−1, 1), got {rho}"));
        }
        if let Some(f) = self.doppler_hz
            && !(f.is_finite() && f >= 0.0)
        {
            return err(
                "doppler_hz",
                format!("must be a finite number ≥ 0, got {f}"),
            );
        }
        in_unit("csi_error", self.csi_error, true)?;
        // A model of one's own or a trace has its own correlation in time, which the
        // delayed estimate reads as it is.
        if self.csi_delay > 0
            && self.model.is_none()
            && self.time_correlation(sample_time).is_none()
        {
            return err(
                "csi_delay",
                "an outdated estimate needs time correlation (time_correlation or doppler_hz)"
                    .into(),
            );
        }
        if self.csi_delay > 1_000_000 {
            return err(
                "csi_delay",
                format!("must be at most 10⁶ slots, got {}", self.csi_delay),
            );
        }
        in_unit("erasure_probability", self.erasure_probability, false)?;
        if let Some(ge) = &self.gilbert_elliott {
            if self.erasure_probability > 0.0 {
                return err(
                    "gilbert_elliott",
                    "give erasure_probability or gilbert_elliott, not both".into(),
                );
            }
            in_unit("gilbert_elliott.good_to_bad", ge.good_to_bad, false)?;
            in_unit("gilbert_elliott.bad_to_good", ge.bad_to_good, false)?;
            in_unit("gilbert_elliott.loss_good", ge.loss_good, false)?;
            in_unit("gilbert_elliott.loss_bad", ge.loss_bad, false)?;
            if ge.good_to_bad + ge.bad_to_good == 0.0 {
                return err(
                    "gilbert_elliott.bad_to_good",
                    "good_to_bad + bad_to_good must be positive (the chain must move)".into(),
                );
            }
        }
        Ok(())
    }

    /// The model's name unless it is the composed fading model ([`Self::model`]).
    pub fn source(&self) -> Option<&str> {
        self.model.as_deref()
    }

    /// `model` and `file` agree, and a channel that is not the composed fading model has
    /// none of its layers' fields: they would be silently ignored.
    fn validate_source(&self) -> Result<(), ChannelError> {
        let err = |field, message: String| Err(ChannelError { field, message });
        match (self.model.as_deref(), &self.file) {
            (Some(TRACE), None) => {
                return err(
                    "file",
                    "model = \"trace\" reads its matrices from a file: give file = \"….npz\""
                        .into(),
                );
            }
            (Some(TRACE), Some(_)) | (None, None) => {}
            (_, Some(_)) => {
                return err("file", "a file of channels needs model = \"trace\"".into());
            }
            (Some(name), None) => {
                if name.is_empty() || name.len() > 64 || name.chars().any(char::is_control) {
                    return err(
                        "model",
                        "must be a name of 1 to 64 printable characters".into(),
                    );
                }
            }
        }
        let Some(model) = &self.model else {
            return Ok(());
        };
        let neutral = Self::default();
        let layers = [
            ("rician_k", self.rician_k != neutral.rician_k),
            ("rician_k_db", self.rician_k_db != neutral.rician_k_db),
            (
                "leader_angle_deg",
                self.leader_angle_deg != neutral.leader_angle_deg,
            ),
            (
                "follower_angle_deg",
                self.follower_angle_deg != neutral.follower_angle_deg,
            ),
            (
                "leader_correlation",
                self.leader_correlation != neutral.leader_correlation,
            ),
            (
                "follower_correlation",
                self.follower_correlation != neutral.follower_correlation,
            ),
            (
                "time_correlation",
                self.time_correlation != neutral.time_correlation,
            ),
            ("doppler_hz", self.doppler_hz != neutral.doppler_hz),
        ];
        match layers.into_iter().find(|(_, set)| *set) {
            Some((field, _)) => err(
                field,
                format!(
                    "shapes the built-in fading model; the channel of model = \"{model}\" is \
                     taken as it comes (CSI and erasures still apply)"
                ),
            ),
            None => Ok(()),
        }
    }

    /// The Rician factor K, linear.
    pub fn k_factor(&self) -> f64 {
        match (self.rician_k, self.rician_k_db) {
            (Some(k), _) => k,
            (None, Some(db)) => 10f64.powf(db / 10.0),
            (None, None) => 0.0,
        }
    }

    /// The lag-one correlation ρ of the time-correlated fading, `None` for independent
    /// fading per slot (ρ = 0 or nothing given).
    pub fn time_correlation(&self, sample_time: f64) -> Option<f64> {
        let rho = match (self.time_correlation, self.doppler_hz) {
            (Some(rho), _) => rho,
            (None, Some(f)) => doppler_correlation(f, sample_time),
            (None, None) => 0.0,
        };
        (rho != 0.0).then_some(rho)
    }

    /// The leader's channel knowledge.
    pub fn csi(&self) -> Csi {
        Csi {
            error: self.csi_error,
            delay: self.csi_delay,
        }
    }

    /// The losses over a run of `slots` slots.
    pub fn erasures(&self, slots: u64) -> Erasures {
        match (&self.gilbert_elliott, self.erasure_probability) {
            (Some(chain), _) => Erasures::gilbert_elliott(*chain, slots),
            (None, p) if p > 0.0 => Erasures::Bernoulli(p),
            (None, _) => Erasures::None,
        }
    }

    /// The fading model these parameters make, for `nf × nl` antennas and a run of `slots`
    /// slots of `sample_time` seconds.
    pub fn fading<NF: Dim, NL: Dim>(
        &self,
        sample_time: f64,
        slots: u64,
        nf: NF,
        nl: NL,
    ) -> Fading<NF, NL>
    where
        DefaultAllocator: FadingAllocator<NF, NL>,
    {
        let white = match self.time_correlation(sample_time) {
            None => Scattered::Independent(RayleighFading),
            Some(rho) => {
                Scattered::TimeCorrelated(GaussMarkov::new(rho, slots + self.csi_delay, nf, nl))
            }
        };
        let correlated = Kronecker::new(
            white,
            self.follower_correlation,
            self.leader_correlation,
            nf,
            nl,
        );
        let angles = self
            .leader_angle_deg
            .zip(self.follower_angle_deg)
            .map(|(l, f)| (l.to_radians(), f.to_radians()));
        Fading(Rician::new(correlated, self.k_factor(), angles, nf, nl))
    }
}

/// The storage a [`Fading`] model needs, in one bound.
pub trait FadingAllocator<NF: Dim, NL: Dim>:
    Allocator<NF, NL> + Allocator<NF, NF> + Allocator<NL, NL>
{
}

impl<NF: Dim, NL: Dim> FadingAllocator<NF, NL> for DefaultAllocator where
    DefaultAllocator: Allocator<NF, NL> + Allocator<NF, NF> + Allocator<NL, NL>
{
}

/// The white scattered process: independent per slot, or Gauss–Markov in time.
#[derive(Debug, Clone)]
pub enum Scattered<NF: Dim, NL: Dim>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    /// i.i.d. per slot (SPEC 4).
    Independent(RayleighFading),
    /// Gauss–Markov in time (SPEC 10).
    TimeCorrelated(GaussMarkov<NF, NL>),
}

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for Scattered<NF, NL>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    fn start(&mut self, streams: &Streams) {
        match self {
            Scattered::Independent(m) => ChannelModel::<NF, NL>::start(m, streams),
            Scattered::TimeCorrelated(m) => m.start(streams),
        }
    }

    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        match self {
            Scattered::Independent(m) => m.draw(slot, streams, h),
            Scattered::TimeCorrelated(m) => m.draw(slot, streams, h),
        }
    }

    /// Either process is white: its draw of slot `slot`, perturbed.
    fn draw_perturbed(
        &mut self,
        slot: u64,
        streams: &Streams,
        h: &mut ChannelMatrix<NF, NL>,
        perturb: impl FnMut(&mut ChannelMatrix<NF, NL>),
    ) {
        match self {
            Scattered::Independent(m) => m.draw_perturbed(slot, streams, h, perturb),
            Scattered::TimeCorrelated(m) => m.draw_perturbed(slot, streams, h, perturb),
        }
    }
}

/// The composed fading model of an experiment's `[channel]` section: Rician over Kronecker
/// over the scattered process, each layer idle at its neutral setting.
#[derive(Debug, Clone)]
pub struct Fading<NF: Dim, NL: Dim>(Rician<Kronecker<Scattered<NF, NL>, NF, NL>, NF, NL>)
where
    DefaultAllocator: FadingAllocator<NF, NL>;

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for Fading<NF, NL>
where
    DefaultAllocator: FadingAllocator<NF, NL>,
{
    fn start(&mut self, streams: &Streams) {
        self.0.start(streams);
    }

    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        self.0.draw(slot, streams, h);
    }

    /// The layers' own composition of the perturbed white process.
    fn draw_perturbed(
        &mut self,
        slot: u64,
        streams: &Streams,
        h: &mut ChannelMatrix<NF, NL>,
        perturb: impl FnMut(&mut ChannelMatrix<NF, NL>),
    ) {
        self.0.draw_perturbed(slot, streams, h, perturb);
    }
}
