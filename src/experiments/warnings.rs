//! What a run says beside its numbers when a setting or a result is legal but suspect: a
//! Doppler frequency past the slot rate's sampling limit, a scheme that lost almost every
//! packet. Neither is an error — a user may study exactly that — but neither should pass
//! unnoticed into a paper.
//!
//! ```text
//! f_D > 1/(2 T_s):              the slots sample the fading below its Nyquist rate; ρ = J₀(2π f_D T_s)
//! lost ≥ 99% of transmissions:  the follower's filter ran on predictions alone
//! ```

use super::{Experiment, ExperimentResults};
use crate::link::{ChannelParams, doppler_correlation};

/// The share of lost transmissions at and above which a run warns.
pub const LOSS_WARNING: f64 = 0.99;

/// The Doppler facts of a link: `(f_D, T_s, ρ)` when `[channel] doppler_hz` is given.
pub fn doppler(channel: &ChannelParams, sample_time: f64) -> Option<(f64, f64, f64)> {
    channel
        .doppler_hz
        .map(|f| (f, sample_time, doppler_correlation(f, sample_time)))
}

/// Whether a Doppler frequency is past the sampling limit `1/(2 T_s)` of the slots.
pub fn past_sampling_limit(doppler_hz: f64, sample_time: f64) -> bool {
    doppler_hz * 2.0 * sample_time > 1.0
}

/// Whether a link can lose packets (SPEC 10's erasures): a Bernoulli probability above 0, or
/// a Gilbert–Elliott chain with a state that loses.
pub fn can_lose(channel: &ChannelParams) -> bool {
    channel.erasure_probability > 0.0
        || channel
            .gilbert_elliott
            .is_some_and(|g| g.loss_good > 0.0 || g.loss_bad > 0.0)
}

impl Experiment {
    /// Whether any point of sweep `sweep` runs on a link that can lose packets: its CSV then
    /// gains the `lost_mean` column.
    pub fn can_lose_packets(&self, sweep: usize) -> bool {
        let environments = &self.sweeps[sweep].environments;
        if environments.is_empty() {
            can_lose(&self.channel)
        } else {
            environments.iter().any(|e| can_lose(&e.channel))
        }
    }

    /// Warnings about the experiment's settings, before it runs: each Doppler frequency past
    /// the sampling limit, with the correlation it gives, and a trace that holds fewer
    /// realizations than the runs.
    pub fn warnings(&self) -> Vec<String> {
        let mut links = vec![(
            "the experiment".to_string(),
            self.channel.clone(),
            &self.model,
        )];
        for sweep in &self.sweeps {
            for (point, e) in sweep.points.iter().zip(&sweep.environments) {
                let at = format!(
                    "sweep \"{}\" at {}",
                    sweep.name,
                    point_label(&sweep.fields, point)
                );
                links.push((at, e.channel.clone(), &e.model));
            }
        }
        let mut out: Vec<String> = Vec::new();
        for (at, channel, model) in links {
            if let Some((f, ts, rho)) = doppler(&channel, model.params().sample_time)
                && past_sampling_limit(f, ts)
            {
                out.push(format!(
                    "{at}: channel.doppler_hz = {f} Hz is past the sampling limit 1/(2T_s) = {} Hz \
                     of slots of {ts} s; the slots see the lag-one correlation ρ = J₀(2π f_D T_s) = {rho:.4}",
                    1.0 / (2.0 * ts)
                ));
            }
        }
        // A trace of fewer realizations than the runs plays its channels again (r mod R):
        // the realizations are then not independent in their channels.
        if let Some(trace) = self.trace()
            && (trace.shape()[0] as u64) < self.runs
        {
            out.push(format!(
                "channel.file holds {} realizations and runs = {}: realization r plays the \
                 trace's realization r mod {}, so realizations share their channels",
                trace.shape()[0],
                self.runs,
                trace.shape()[0]
            ));
        }
        out
    }
}

impl ExperimentResults {
    /// Warnings about the results: every scheme that lost at least [`LOSS_WARNING`] of its
    /// transmissions at a point, listing the points.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for sweep in &self.sweeps {
            let schemes = sweep.points.first().map_or(0, |p| p.schemes.len());
            for s in 0..schemes {
                let lossy: Vec<String> = sweep
                    .points
                    .iter()
                    .filter(|p| {
                        let r = &p.schemes[s];
                        let lost: u64 = r.realizations.iter().map(|m| m.lost).sum();
                        r.transmissions > 0 && lost as f64 >= LOSS_WARNING * r.transmissions as f64
                    })
                    .map(|p| {
                        let r = &p.schemes[s];
                        let lost: u64 = r.realizations.iter().map(|m| m.lost).sum();
                        format!(
                            "{} ({:.1}%)",
                            point_label(&sweep.fields, &p.point),
                            100.0 * lost as f64 / r.transmissions as f64
                        )
                    })
                    .collect();
                if !lossy.is_empty() {
                    out.push(format!(
                        "sweep \"{}\": scheme \"{}\" lost at least {:.0}% of its transmissions at {}; \
                         its follower's filter ran on predictions alone there",
                        sweep.name,
                        sweep.points[0].schemes[s].scheme,
                        100.0 * LOSS_WARNING,
                        lossy.join(", ")
                    ));
                }
            }
        }
        out
    }
}

fn point_label(fields: &[String], point: &super::Point) -> String {
    let mut parts = vec![
        format!("SNR {} dB", point.snr_db),
        format!("L_max {}", point.l_max),
    ];
    for (name, v) in fields.iter().zip(&point.values) {
        parts.push(format!("{name} = {v}"));
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::GilbertElliott;

    /// A link can lose packets by a Bernoulli probability above 0, or by a Gilbert–Elliott
    /// chain that loses in its good state, its bad state or both; a chain that loses in
    /// neither, and a perfect link, cannot (the sweep's CSV then has no `lost_mean`).
    #[test]
    fn a_link_can_lose_by_either_model_and_in_either_state() {
        let perfect = ChannelParams::default();
        assert!(!can_lose(&perfect));
        assert!(can_lose(&ChannelParams {
            erasure_probability: 1e-9,
            ..perfect.clone()
        }));
        let chain = |loss_good: f64, loss_bad: f64| ChannelParams {
            gilbert_elliott: Some(GilbertElliott {
                good_to_bad: 0.1,
                bad_to_good: 0.3,
                loss_good,
                loss_bad,
            }),
            ..perfect.clone()
        };
        for (good, bad, loses) in [
            (0.0, 0.0, false),
            (0.0, 1.0, true),
            (0.0, 1e-9, true),
            (0.2, 0.0, true),
            (1e-9, 0.0, true),
            (0.2, 0.5, true),
        ] {
            assert_eq!(can_lose(&chain(good, bad)), loses, "{good} {bad}");
        }
    }

    /// A scheme warns at a point where it lost at least 99% of its transmissions, there only:
    /// not at 98%, not for a single loss, and not where it never sent.
    #[test]
    fn a_scheme_warns_where_it_lost_at_least_99_percent_of_what_it_sent() {
        let mut experiment = Experiment::paper();
        experiment.runs = 2;
        experiment.scenario.horizon = 2.0;
        let point = super::super::run_point(&experiment, 0, 0, &|_: u64| {}).unwrap();
        let warned = |transmissions: u64, lost: u64| {
            let mut p = point.clone();
            let r = &mut p.schemes[1];
            r.transmissions = transmissions;
            r.realizations[0].lost = lost;
            r.realizations[1].lost = 0;
            let results = ExperimentResults {
                sweeps: vec![super::super::SweepResult {
                    name: "snr_sweep".into(),
                    fields: Vec::new(),
                    points: vec![p],
                    lossy: true,
                }],
                trajectory: None,
            };
            results.warnings()
        };
        let w = warned(100, 99);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].contains("scheme \"baseline\" lost at least 99%") && w[0].contains("(99.0%)"),
            "{w:?}"
        );
        for (transmissions, lost) in [(100, 98), (100, 1), (1000, 1), (0, 0)] {
            assert_eq!(
                warned(transmissions, lost),
                Vec::<String>::new(),
                "{lost} of {transmissions}"
            );
        }
    }
}
