//! Honest verdicts: the paired margins behind the claims and the
//! comparisons count the uncertainty of the matched baseline's interval, which is the
//! proposed scheme's *estimated* mean interval. Their 95% intervals, over repeated seeds,
//! cover the margin of a large run at least 93% of the time; the intervals conditional on
//! the estimated interval do not.

use eventmimo::experiments::claims::paired_margin;
use eventmimo::experiments::stats::t_quantile_975;
use eventmimo::experiments::{Experiment, PointResult, run_point};
use eventmimo::simulation::RunMetrics;
use rayon::prelude::*;

/// The paper's experiment at its 18.24 dB point alone (where the baseline's deviation is
/// close to the proposed scheme's, so the interval's uncertainty matters most), with `runs`
/// realizations and seed `seed`.
fn point(runs: u64, seed: u64) -> PointResult {
    let experiment = Experiment::paper()
        .with_values(&[
            (
                "sweep.snr_sweep.snr_db",
                Some(toml::Value::Float(18.239087409443187)),
            ),
            ("runs", Some(toml::Value::Integer(runs as i64))),
            ("seed", Some(toml::Value::Integer(seed as i64))),
        ])
        .unwrap();
    run_point(&experiment, 0, 0, &|_: u64| {}).unwrap()
}

type Metric = fn(&RunMetrics) -> f64;
const METRICS: [(&str, Metric); 2] = [
    ("eᵀPe", |m| m.mean_deviation),
    ("‖u_F‖²", |m| m.mean_input_power),
];

/// The paired interval that treats the matched interval as fixed: the Student-t interval
/// of the per-realization margins, written out here.
fn conditional_half_width(p: &PointResult, metric: Metric) -> f64 {
    let m: Vec<f64> = p.schemes[0]
        .realizations
        .iter()
        .zip(&p.schemes[1].realizations)
        .map(|(a, b)| metric(b) - metric(a))
        .collect();
    let n = m.len() as f64;
    let mean = m.iter().sum::<f64>() / n;
    let var = m.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    t_quantile_975(m.len() as u64 - 1) * (var / n).sqrt()
}

/// 300 runs of 50 realizations against one of 20 000. The large run's margin has a
/// standard error about a twentieth of a small run's, so it stands for the true margin; the
/// count of covering intervals is binomial, with a standard deviation of 1.3% at 95%, so
/// 93% is 1.5 standard deviations below the nominal level.
#[test]
#[ignore = "about 20 s on 2 cores: 130 000 realizations; run by scripts/test.sh"]
fn matched_margins_cover_the_large_runs_margin() {
    let large = point(20_000, 987_654_321);
    let truth: Vec<f64> = METRICS
        .iter()
        .map(|(_, metric)| paired_margin(&large.schemes, 0, 1, |a, b| metric(b) - metric(a)).0)
        .collect();
    let seeds = 300;
    let covered: Vec<[(bool, bool); 2]> = (1..=seeds)
        .into_par_iter()
        .map(|seed| {
            let p = point(50, seed);
            let mut out = [(false, false); 2];
            for (k, (_, metric)) in METRICS.iter().enumerate() {
                let (mean, ci, _) = paired_margin(&p.schemes, 0, 1, |a, b| metric(b) - metric(a));
                let miss = (mean - truth[k]).abs();
                out[k] = (
                    miss <= ci.unwrap(),
                    miss <= conditional_half_width(&p, *metric),
                );
            }
            out
        })
        .collect();
    for (k, (name, _)) in METRICS.iter().enumerate() {
        let honest = covered.iter().filter(|c| c[k].0).count() as f64 / seeds as f64;
        let conditional = covered.iter().filter(|c| c[k].1).count() as f64 / seeds as f64;
        println!(
            "{name}: large-run margin {:.5}; coverage {honest:.3} counting the interval, \
             {conditional:.3} conditional on it",
            truth[k]
        );
        assert!(honest >= 0.93, "{name}: {honest}");
        assert!(
            conditional < 0.9,
            "{name}: the conditional interval covers {conditional}: then this point does not \
             show what the test is for"
        );
    }
}
