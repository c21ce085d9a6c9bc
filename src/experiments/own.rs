//! Parts of one's own in an experiment (issue 26, [`crate::parts`]): what a program registers
//! by name, how the names the file gives are matched to it, and the identity the parts add.
//!
//! ```text
//! let e = Experiment::from_file(path)?            // precoder = "strongest" resolves to Own(0)
//!     .with_precoder("strongest", "2", || Strongest)?;
//! e.check_parts()?;                               // every name the file uses is registered
//! ```
//!
//! A name the file uses is looked up among the built-in parts first, so a part of one's own
//! cannot shadow a built-in one; registering one under a built-in's name is refused.

use super::Experiment;
use super::file::{ExperimentError, OwnNames, TriggerKind, check_name};
use crate::parts::{
    MakeChannel, MakePrecoder, MakeTrigger, OwnChannel, OwnPrecoder, PartId, PartKind, Parts,
    Registered,
};
use crate::simulation::PrecoderKind;
use crate::streams::RealizationSeed;
use crate::trigger::Trigger;
use std::sync::Arc;

/// The parts a program registered with an experiment, by name: more than the file may use.
#[derive(Clone, Default, Debug)]
pub struct Registry {
    /// Precoders.
    pub precoders: Vec<Registered<MakePrecoder>>,
    /// Triggers.
    pub triggers: Vec<Registered<MakeTrigger>>,
    /// Channel models.
    pub channels: Vec<Registered<MakeChannel>>,
}

/// Adds `part`, replacing one of the same name.
fn put<M>(list: &mut Vec<Registered<M>>, part: Registered<M>) {
    list.retain(|p| p.id.name != part.id.name);
    list.push(part);
}

fn find<'a, M>(list: &'a [Registered<M>], name: &str) -> Option<&'a Registered<M>> {
    list.iter().find(|p| p.id.name == name)
}

fn names<M>(list: &[Registered<M>]) -> Vec<&str> {
    list.iter().map(|p| p.id.name.as_str()).collect()
}

/// A part is registered under a name a file can give (the file's own rule for names), and
/// not under a built-in one's.
fn refuse_builtin(id: &PartId) -> Result<(), ExperimentError> {
    let builtin = match id.kind {
        PartKind::Precoder => PrecoderKind::from_name(&id.name).is_some(),
        PartKind::Trigger => TriggerKind::from_name(&id.name).is_some(),
        PartKind::Channel => id.name == crate::link::TRACE,
    };
    let field = id.kind.name();
    check_name(field, &id.name)?;
    if builtin {
        return Err(ExperimentError::Field {
            field: field.into(),
            message: format!(
                "\"{}\" is the name of a built-in {field}; give one's own another name",
                id.name
            ),
        });
    }
    Ok(())
}

impl Experiment {
    /// The experiment with precoder `name` of one's own, version `version`: `make` builds a
    /// fresh one for each realization. Refused if `name` is a built-in precoder's.
    pub fn with_precoder<P, F>(
        self,
        name: &str,
        version: &str,
        make: F,
    ) -> Result<Self, ExperimentError>
    where
        P: OwnPrecoder + 'static,
        F: Fn() -> P + Send + Sync + 'static,
    {
        let make: MakePrecoder =
            Arc::new(move |_: &RealizationSeed| Box::new(make()) as Box<dyn OwnPrecoder>);
        self.with_registered_precoder(Registered {
            id: PartId {
                kind: PartKind::Precoder,
                name: name.into(),
                version: version.into(),
                source: None,
            },
            make,
        })
    }

    /// The experiment with trigger `name` of one's own, version `version`: `make(l_max)`
    /// builds a fresh one for each realization with its threshold, the point's `L_max` or
    /// the calibrated one of `match_interval`.
    pub fn with_trigger<T, F>(
        self,
        name: &str,
        version: &str,
        make: F,
    ) -> Result<Self, ExperimentError>
    where
        T: Trigger + 'static,
        F: Fn(f64) -> T + Send + Sync + 'static,
    {
        let make: MakeTrigger = Arc::new(move |l_max: f64, _: &RealizationSeed| {
            Box::new(make(l_max)) as Box<dyn Trigger>
        });
        self.with_registered_trigger(Registered {
            id: PartId {
                kind: PartKind::Trigger,
                name: name.into(),
                version: version.into(),
                source: None,
            },
            make,
        })
    }

    /// The experiment with channel model `name` of one's own (`[channel] model = "name"`),
    /// version `version`: `make` builds a fresh one for each realization, which draws from
    /// the realization's streams it is given ([`crate::link::ChannelModel`]).
    pub fn with_channel<C, F>(
        self,
        name: &str,
        version: &str,
        make: F,
    ) -> Result<Self, ExperimentError>
    where
        C: OwnChannel + 'static,
        F: Fn() -> C + Send + Sync + 'static,
    {
        let make: MakeChannel =
            Arc::new(move |_: &RealizationSeed| Box::new(make()) as Box<dyn OwnChannel>);
        self.with_registered_channel(Registered {
            id: PartId {
                kind: PartKind::Channel,
                name: name.into(),
                version: version.into(),
                source: None,
            },
            make,
        })
    }

    /// [`Self::with_precoder`] with the whole registration: an identity with a source
    /// hash, a factory that reads the realization's stream key.
    pub fn with_registered_precoder(
        mut self,
        part: Registered<MakePrecoder>,
    ) -> Result<Self, ExperimentError> {
        refuse_builtin(&part.id)?;
        put(&mut self.registry.precoders, part);
        Ok(self)
    }

    /// [`Self::with_trigger`] with the whole registration.
    pub fn with_registered_trigger(
        mut self,
        part: Registered<MakeTrigger>,
    ) -> Result<Self, ExperimentError> {
        refuse_builtin(&part.id)?;
        put(&mut self.registry.triggers, part);
        Ok(self)
    }

    /// [`Self::with_channel`] with the whole registration.
    pub fn with_registered_channel(
        mut self,
        part: Registered<MakeChannel>,
    ) -> Result<Self, ExperimentError> {
        refuse_builtin(&part.id)?;
        put(&mut self.registry.channels, part);
        Ok(self)
    }

    /// The parts registered with this experiment (more than its file may use).
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// The names of the parts of one's own the file uses.
    pub fn own_names(&self) -> &OwnNames {
        &self.own
    }

    /// Checks that every part of one's own the file names is registered, naming the first
    /// scheme (or `channel.model`) whose part is not, and saying what is.
    pub fn check_parts(&self) -> Result<(), ExperimentError> {
        self.parts().map(|_| ())
    }

    /// The parts the experiment's schemes use, by index, for the slot loop; `None` when it
    /// uses no part of one's own (the built-in path). Fails as [`Self::check_parts`].
    pub fn parts(&self) -> Result<Option<Arc<Parts>>, ExperimentError> {
        if self.own.is_empty() && self.trace.is_none() {
            return Ok(None);
        }
        let missing = |kind: PartKind, name: &str, registered: Vec<&str>| {
            let (field, noun, builtins) = match kind {
                PartKind::Channel => (
                    "channel.model".to_string(),
                    "channel model",
                    format!("{} (with file)", crate::link::TRACE),
                ),
                PartKind::Precoder | PartKind::Trigger => {
                    let i = self
                        .file
                        .schemes
                        .iter()
                        .position(|s| match kind {
                            PartKind::Precoder => s.precoder == name,
                            _ => s.trigger == name,
                        })
                        .unwrap_or(0);
                    let builtins = match kind {
                        PartKind::Precoder => PrecoderKind::names(),
                        _ => TriggerKind::ALL.map(|k| k.name()).join(", "),
                    };
                    (
                        format!("scheme[{i}].{}", kind.name()),
                        kind.name(),
                        builtins,
                    )
                }
            };
            let registered = if registered.is_empty() {
                "none".to_string()
            } else {
                registered.join(", ")
            };
            let with = kind.name();
            ExperimentError::Field {
                field,
                message: format!(
                    "\"{name}\" is neither a built-in {noun} ({builtins}) nor one registered by \
                     the program that runs the experiment (registered: {registered}); a part of \
                     one's own is registered with Experiment::with_{with} in Rust or \
                     exp.with_{with} in Python"
                ),
            }
        };
        let mut parts = Parts::default();
        for name in &self.own.precoders {
            let part = find(&self.registry.precoders, name).ok_or_else(|| {
                missing(PartKind::Precoder, name, names(&self.registry.precoders))
            })?;
            parts.precoders.push(part.clone());
        }
        for name in &self.own.triggers {
            let part = find(&self.registry.triggers, name)
                .ok_or_else(|| missing(PartKind::Trigger, name, names(&self.registry.triggers)))?;
            parts.triggers.push(part.clone());
        }
        if let Some(name) = &self.own.channel {
            let part = find(&self.registry.channels, name)
                .ok_or_else(|| missing(PartKind::Channel, name, names(&self.registry.channels)))?;
            parts.channel = Some(part.clone());
        }
        if let Some(trace) = &self.trace {
            let played = trace.clone();
            let make: MakeChannel = Arc::new(move |seed: &RealizationSeed| {
                Box::new(played.player(seed.realization)) as Box<dyn OwnChannel>
            });
            parts.channel = Some(Registered {
                id: PartId {
                    kind: PartKind::Channel,
                    name: crate::link::TRACE.into(),
                    version: self.file.channel.file.clone().unwrap_or_default(),
                    source: Some(format!("sha256:{}", trace.hash())),
                },
                make,
            });
        }
        Ok(Some(Arc::new(parts)))
    }

    /// The identities of the parts of one's own the experiment uses, sorted (empty for
    /// built-in parts only); unregistered names are left out ([`Self::check_parts`] refuses
    /// them before anything runs).
    pub fn part_ids(&self) -> Vec<crate::parts::PartId> {
        self.parts()
            .ok()
            .flatten()
            .map(|p| p.ids())
            .unwrap_or_default()
    }

    /// The trace of `[channel] model = "trace"`, read and checked.
    pub fn trace(&self) -> Option<&crate::link::ChannelTrace> {
        self.trace.as_deref()
    }

    /// The name of a scheme's precoder as the file gives it.
    pub fn precoder_name(&self, scheme: usize) -> &str {
        &self.file.schemes[scheme].precoder
    }
}
