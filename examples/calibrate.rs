//! The calibration search behind the default scenario (guide/src/scenario.md).
//!
//! The paper does not give the leader's path. This searches a grid of scenarios and scores
//! each by how far the *proposed* scheme lands from the paper's own curves for it — ΔT/Ts
//! (Fig. 3c, target ±25%), mean eᵀPe against SNR (Fig. 3a, target factor 2) and mean eᵀPe
//! against ΔT/Ts (Fig. 4a, factor 2) — never by the baseline or by the claims, so the
//! comparison the paper makes is not tuned. Score: the worst of |ln ratio| / ln(limit) over
//! all points; below 1 meets every target.
//!
//! Run: `cargo run --release --example calibrate`.

use eventmimo::experiments::reference::lookup;
use eventmimo::experiments::{Experiment, SchemeSpec, TriggerSpec, run_point};
use eventmimo::scenario::Scenario;
use rayon::prelude::*;

fn score(base: &Experiment, scenario: Scenario) -> (f64, String) {
    let mut e = base.clone();
    e.scenario = scenario;
    e.schemes = vec![SchemeSpec {
        name: "proposed".into(),
        trigger: TriggerSpec::Event {
            drift: Default::default(),
        },
        precoder: eventmimo::simulation::PrecoderKind::LyapunovDrift,
        match_interval: None,
        plant: eventmimo::airframe::PlantKind::Linear,
    }];
    let (fig3a, fig3c, fig4a) = (
        lookup("fig3a_snr_deviation").unwrap(),
        lookup("fig3c_snr_interval").unwrap(),
        lookup("fig4a_interval_deviation").unwrap(),
    );
    let mut worst: f64 = 0.0;
    let mut notes = Vec::new();
    for (sweep, s) in e.sweeps.iter().enumerate() {
        for (i, p) in s.points.iter().enumerate() {
            let r = run_point(&e, sweep, i, &|_: u64| {}).unwrap();
            let ours = &r.schemes[0];
            let interval = ours.interval_slots().unwrap_or(f64::INFINITY);
            let mut check = |ratio: f64, limit: f64, what: &str| {
                worst = worst.max(ratio.ln().abs() / limit.ln());
                notes.push(format!("{what}{ratio:.2}"));
            };
            if sweep == 0 {
                check(
                    interval / fig3c.value_at("proposed", p.snr_db).unwrap(),
                    1.25,
                    "T",
                );
                check(
                    ours.deviation.mean / fig3a.value_at("proposed", p.snr_db).unwrap(),
                    2.0,
                    "e",
                );
            } else if let Some(paper) = fig4a.value_at("proposed", interval) {
                check(ours.deviation.mean / paper, 2.0, "4a:");
            }
        }
    }
    (worst, notes.join(" "))
}

fn main() {
    let base = Experiment::paper();
    let mut grid = Vec::new();
    for cruise_speed in [1.0, 1.5, 2.0] {
        for ramp_duration in [2.0, 4.0, 8.0] {
            for swerve_offset in [0.5, 1.0, 1.5, 2.0] {
                for (swerve_start, swerve_end) in
                    [(20.0, 35.0), (10.0, 40.0), (15.0, 45.0), (20.0, 30.0)]
                {
                    grid.push(Scenario {
                        cruise_speed,
                        ramp_duration,
                        swerve_offset,
                        swerve_start,
                        swerve_end,
                        ..base.scenario
                    });
                }
            }
        }
    }
    let mut scored: Vec<(Scenario, (f64, String))> =
        grid.into_par_iter().map(|s| (s, score(&base, s))).collect();
    scored.sort_by(|a, b| a.1.0.total_cmp(&b.1.0));
    println!(
        "{} scenarios; best first (score < 1 meets every target):",
        scored.len()
    );
    for (s, (w, notes)) in scored.iter().take(10) {
        println!(
            "{w:.3}  cruise {} m/s, ramp {} s, swerve {} m over {}–{} s | {notes}",
            s.cruise_speed, s.ramp_duration, s.swerve_offset, s.swerve_start, s.swerve_end
        );
    }
    let current = score(&base, base.scenario);
    println!("paper.toml's scenario: {:.3} | {}", current.0, current.1);
    let spec = Scenario {
        cruise_speed: 1.5,
        ramp_duration: 4.0,
        swerve_offset: 1.5,
        swerve_start: 20.0,
        swerve_end: 35.0,
        ..base.scenario
    };
    let start = score(&base, spec);
    println!("SPEC 3's starting point: {:.3} | {}", start.0, start.1);
}
