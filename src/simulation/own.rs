//! The path of a realization with parts of one's own (issue 26, [`crate::parts`]): each part
//! built for this realization from the configuration's registered [`crate::parts::Parts`], behind `dyn`,
//! the built-in ones beside them on their enum types; the same slot loop, streams and metrics.

use super::slot_loop::{Channel, Recorder, dispatch};
use super::{
    ConfigError, PrecoderKind, RealizationSeed, RunResult, Scheme, SimConfig, SimError,
    TriggerPolicy, finish,
};
use crate::formation::FormationError;
use crate::parts::{EitherPrecoder, EitherTrigger, OwnChannel};

/// The dyn path: a scheme with a part of one's own, or any scheme on a channel model of one's
/// own, each part built for this realization from the configuration's registered
/// [`crate::parts::Parts`], the built-in ones as on the enum path.
pub(super) fn run<R: Recorder>(
    config: &SimConfig,
    scheme: &Scheme,
    seed: RealizationSeed,
    recorder: R,
) -> Result<RunResult, SimError> {
    let unregistered = |field: &'static str, what: &str| {
        SimError::Config(ConfigError::Scheme {
            field,
            message: format!("{what} of one's own is not among the configuration's parts"),
        })
    };
    if config.formation.is_some() {
        return Err(SimError::Config(ConfigError::Formation(FormationError {
            field: "formation".into(),
            message: "parts of one's own serve the paper's single follower; a formation runs \
                      the built-in schemes"
                .into(),
        })));
    }
    let parts = config.parts.as_deref();
    let mut precoder = match scheme.precoder {
        PrecoderKind::Own(i) => {
            let made = parts.and_then(|p| p.precoders.get(i));
            EitherPrecoder::Own((made
                .ok_or_else(|| unregistered("precoder", "a precoder"))?
                .make)(&seed))
        }
        built => EitherPrecoder::Built(built),
    };
    let mut trigger = match scheme.trigger {
        TriggerPolicy::Own { index, l_max } => {
            scheme.validate()?;
            let made = parts.and_then(|p| p.triggers.get(index));
            EitherTrigger::Own((made
                .ok_or_else(|| unregistered("trigger", "a trigger"))?
                .make)(l_max, &seed))
        }
        _ => EitherTrigger::Built(scheme.instantiate()?),
    };
    match parts.and_then(|p| p.channel.as_ref()) {
        Some(channel) => {
            let mut model = (channel.make)(&seed);
            let given = Channel::Given(&mut model);
            finish(dispatch(
                config,
                scheme.plant,
                &mut precoder,
                &mut trigger,
                given,
                seed,
                recorder,
            )?)
        }
        None => {
            let from_config = Channel::<Box<dyn OwnChannel>>::FromConfig;
            finish(dispatch(
                config,
                scheme.plant,
                &mut precoder,
                &mut trigger,
                from_config,
                seed,
                recorder,
            )?)
        }
    }
}
