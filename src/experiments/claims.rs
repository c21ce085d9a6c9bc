//! The paper's five claims about Figs. 3 and 4, each decided from the data with paired
//! statistics.
//!
//! The paper states them in words (Sec. IV). Each becomes a set of *margins* — linear in the
//! proposed (p) and baseline (b) value of a metric, positive when the claim is true — at the
//! points where the claim speaks. The tests are exactly those the paper's own figure values
//! pass (checked by a unit test), so they ask no more of our data than of the paper's:
//!
//! | claim | where | margins |
//! |---|---|---|
//! | 1. at low SNR the proposed deviation is far below the baseline's | SNR < 5 dB | b − 2p of eᵀPe |
//! | 2. above 20 dB both perform about equally | SNR > 20 dB | 1.5b − p and p − b/1.5 of eᵀPe |
//! | 3. the proposed control input power is lower | Fig. 3 up to 20 dB, all of Fig. 4 | b − p of ‖u_F‖² |
//! | 4. the proposed interval grows with the SNR | consecutive SNR points | ΔT/Ts(next) − ΔT/Ts |
//! | 5. at equal interval, lower deviation and lower input power | all of Fig. 4 | b − p of eᵀPe and of ‖u_F‖² |
//!
//! Claim 3 stops at 20 dB because the paper's own Fig. 3b has the baseline lower at 30 dB
//! (1.77 against 2.02), where its claim 2 says the schemes perform equally.
//!
//! Both schemes of a realization share its plant noise and channels, so a margin is computed
//! per realization and its mean carries a 95% confidence interval from the paired samples,
//! widened by the uncertainty of the baseline's matched interval, which is the proposed
//! scheme's estimated one ([`super::sensitivity`]: the delta method with the margin's
//! slope in the interval measured).
//! At each point the margin is *supported* (interval above 0), *contradicted* (below 0) or
//! *unresolved* (containing 0). A claim **holds** when every margin is supported, **holds
//! where resolved** when none is contradicted, and **does not hold** when one is. Claim 4
//! compares pooled intervals (`ΔT/Ts` of 25 000 slots per point), which carry no interval.

pub use super::sensitivity::{Outcome, paired_margin};
use super::{SchemeResult, SweepResult};
use crate::simulation::RunMetrics;

/// Low SNR for claim 1, in dB.
pub const LOW_SNR_DB: f64 = 5.0;
/// High SNR for claims 2 and 3, in dB.
pub const HIGH_SNR_DB: f64 = 20.0;

/// The verdict on a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Every margin supported.
    Holds,
    /// No margin contradicted, some unresolved.
    HoldsWhereResolved,
    /// Some margin contradicted.
    DoesNotHold,
}

impl Verdict {
    /// Words for the report.
    pub fn describe(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::HoldsWhereResolved => "holds where resolved",
            Verdict::DoesNotHold => "does not hold",
        }
    }

    /// Whether no margin contradicts the claim.
    pub fn not_contradicted(self) -> bool {
        self != Verdict::DoesNotHold
    }
}

/// One margin at one point.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// Where, in words.
    pub at: String,
    /// The margin's mean (positive: the claim is true on average).
    pub margin: f64,
    /// Its 95% half-width, when there are at least two realizations.
    pub ci95: Option<f64>,
    /// The verdict at this point.
    pub outcome: Outcome,
    /// The values compared.
    pub detail: String,
}

/// One claim and its verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// 1 to 5.
    pub number: u8,
    /// The claim in the paper's words.
    pub statement: &'static str,
    /// The margins tested (module docs).
    pub test: &'static str,
    /// The verdict.
    pub verdict: Verdict,
    /// Every margin at every point.
    pub checks: Vec<Check>,
}

/// A metric of one realization.
#[derive(Debug, Clone, Copy)]
enum Metric {
    Deviation,
    InputPower,
}

impl Metric {
    fn of(self, m: &RunMetrics) -> f64 {
        match self {
            Metric::Deviation => m.mean_deviation,
            Metric::InputPower => m.mean_input_power,
        }
    }
    fn name(self) -> &'static str {
        match self {
            Metric::Deviation => "eᵀPe",
            Metric::InputPower => "‖u_F‖²",
        }
    }
}

/// A margin `a·p + c·b` of one metric (linear, so the mean margin is the margin of the means).
#[derive(Debug, Clone, Copy)]
struct Margin {
    metric: Metric,
    proposed: f64,
    baseline: f64,
}

impl Margin {
    const fn new(metric: Metric, proposed: f64, baseline: f64) -> Self {
        Self {
            metric,
            proposed,
            baseline,
        }
    }
    fn value(&self, p: f64, b: f64) -> f64 {
        self.proposed * p + self.baseline * b
    }
    fn describe(&self) -> String {
        let term = |c: f64, name: &str| match c {
            1.0 => name.to_string(),
            -1.0 => format!("− {name}"),
            c if c < 0.0 => format!("− {}·{name}", fmt_coefficient(-c)),
            c => format!("{}·{name}", fmt_coefficient(c)),
        };
        let (p, b) = (
            term(self.proposed, "proposed"),
            term(self.baseline, "baseline"),
        );
        let (first, second) = if self.baseline > 0.0 { (b, p) } else { (p, b) };
        let second = if second.starts_with('−') {
            format!(" {second}")
        } else {
            format!(" + {second}")
        };
        format!("{first}{second} of {}", self.metric.name())
    }
}

fn fmt_coefficient(c: f64) -> String {
    if (c - 2.0 / 3.0).abs() < 1e-12 {
        "(2/3)".into()
    } else {
        format!("{c}")
    }
}

const CLAIM_1: [Margin; 1] = [Margin::new(Metric::Deviation, -2.0, 1.0)];
const CLAIM_2: [Margin; 2] = [
    Margin::new(Metric::Deviation, -1.0, 1.5),
    Margin::new(Metric::Deviation, 1.0, -1.0 / 1.5),
];
const CLAIM_3: [Margin; 1] = [Margin::new(Metric::InputPower, -1.0, 1.0)];
const CLAIM_5: [Margin; 2] = [
    Margin::new(Metric::Deviation, -1.0, 1.0),
    Margin::new(Metric::InputPower, -1.0, 1.0),
];

/// The schemes of one point and the indices of the proposed scheme and the baseline.
type Pair<'a> = (&'a [SchemeResult], usize, usize);

fn check(margin: &Margin, at: String, (schemes, p, b): Pair<'_>) -> Check {
    let (mean, ci95, outcome) = paired_margin(schemes, p, b, |rp, rb| {
        margin.value(margin.metric.of(rp), margin.metric.of(rb))
    });
    let (p, b) = (&schemes[p], &schemes[b]);
    let (pm, bm) = match margin.metric {
        Metric::Deviation => (p.deviation.mean, b.deviation.mean),
        Metric::InputPower => (p.input_power.mean, b.input_power.mean),
    };
    Check {
        at,
        margin: mean,
        ci95,
        outcome,
        detail: format!("{}: proposed {pm:.4}, baseline {bm:.4}", margin.describe()),
    }
}

fn verdict(checks: &[Check]) -> Verdict {
    if checks.iter().any(|c| c.outcome == Outcome::Contradicted) || checks.is_empty() {
        Verdict::DoesNotHold
    } else if checks.iter().all(|c| c.outcome == Outcome::Supported) {
        Verdict::Holds
    } else {
        Verdict::HoldsWhereResolved
    }
}

fn pair<'a>(schemes: &'a [SchemeResult], names: (&str, &str)) -> Option<Pair<'a>> {
    let find = |name: &str| schemes.iter().position(|s| s.scheme == name);
    Some((schemes, find(names.0)?, find(names.1)?))
}

/// The names of the rigid-body pair whose claims the report's "Flight" section decides
/// (issue 27).
pub const RIGID_PAIR: (&str, &str) = ("proposed_rigid", "baseline_rigid");

/// The sweep whose SNR varies (Fig. 3) and the one whose `L_max` varies (Fig. 4), if present.
pub fn paper_sweeps(results: &[SweepResult]) -> (Option<&SweepResult>, Option<&SweepResult>) {
    let varies = |s: &&SweepResult, f: fn(&super::Point) -> f64| {
        s.points.len() > 1
            && s.points
                .iter()
                .any(|p| f(&p.point) != f(&s.points[0].point))
    };
    (
        results
            .iter()
            .find(|s| varies(s, |p| p.snr_db) && !varies(s, |p| p.l_max)),
        results
            .iter()
            .find(|s| varies(s, |p| p.l_max) && !varies(s, |p| p.snr_db)),
    )
}

/// Decides the five claims; `None` unless both sweeps and both schemes are present.
pub fn evaluate(results: &[SweepResult]) -> Option<Vec<Claim>> {
    evaluate_pair(results, ("proposed", "baseline"))
}

/// The five claims for the schemes named `(proposed, baseline)`: the paper's pair, or the
/// same schemes flown on the rigid body ([`RIGID_PAIR`]).
pub fn evaluate_pair(results: &[SweepResult], names: (&str, &str)) -> Option<Vec<Claim>> {
    let (Some(snr), Some(lmax)) = paper_sweeps(results) else {
        return None;
    };
    let fig3: Vec<(f64, Pair<'_>)> = snr
        .points
        .iter()
        .map(|p| pair(&p.schemes, names).map(|pair| (p.point.snr_db, pair)))
        .collect::<Option<_>>()?;
    let fig4: Vec<(f64, Pair<'_>)> = lmax
        .points
        .iter()
        .map(|p| pair(&p.schemes, names).map(|pair| (p.point.l_max, pair)))
        .collect::<Option<_>>()?;
    let at_snr = |x: f64| format!("{x:.2} dB");
    let at_lmax = |x: f64, (schemes, p, _): Pair<'_>| {
        format!(
            "L_max {x} (ΔT/Ts {})",
            schemes[p]
                .interval_slots()
                .map_or("—".into(), |v| format!("{v:.2}"))
        )
    };
    let checks_at = |margins: &[Margin], points: &[(String, Pair<'_>)]| -> Vec<Check> {
        points
            .iter()
            .flat_map(|(at, pair)| margins.iter().map(move |m| check(m, at.clone(), *pair)))
            .collect()
    };
    let snr_where = |keep: &dyn Fn(f64) -> bool| -> Vec<(String, Pair<'_>)> {
        fig3.iter()
            .filter(|(x, _)| keep(*x))
            .map(|(x, pair)| (at_snr(*x), *pair))
            .collect()
    };
    let fig4_points: Vec<(String, Pair<'_>)> = fig4
        .iter()
        .map(|(x, pair)| (at_lmax(*x, *pair), *pair))
        .collect();

    let mut claims = Vec::new();
    let mut add = |number, statement, test, checks: Vec<Check>| {
        claims.push(Claim {
            number,
            statement,
            test,
            verdict: verdict(&checks),
            checks,
        });
    };
    add(
        1,
        "At low SNR the proposed scheme's control deviation is far below the baseline's.",
        "below 5 dB: baseline eᵀPe − 2 × proposed eᵀPe > 0",
        checks_at(&CLAIM_1, &snr_where(&|x| x < LOW_SNR_DB)),
    );
    add(
        2,
        "Above 20 dB both schemes perform about equally.",
        "above 20 dB: proposed/baseline eᵀPe within [2/3, 3/2]",
        checks_at(&CLAIM_2, &snr_where(&|x| x > HIGH_SNR_DB)),
    );
    let mut claim3 = snr_where(&|x| x <= HIGH_SNR_DB);
    claim3.extend(fig4_points.iter().cloned());
    add(
        3,
        "The proposed scheme needs less control input power.",
        "Fig. 3 up to 20 dB and all of Fig. 4: baseline ‖u_F‖² − proposed ‖u_F‖² > 0",
        checks_at(&CLAIM_3, &claim3),
    );
    add(
        4,
        "The proposed scheme's transmission interval grows with the SNR.",
        "proposed ΔT/Ts larger at each next SNR point",
        fig3.windows(2)
            .map(|w| {
                let interval = |(schemes, p, _): Pair<'_>| schemes[p].interval_slots();
                let (a, b) = (interval(w[0].1), interval(w[1].1));
                let margin = match (a, b) {
                    (Some(a), Some(b)) => b - a,
                    _ => f64::NAN,
                };
                Check {
                    at: format!("{:.2} → {:.2} dB", w[0].0, w[1].0),
                    margin,
                    ci95: None,
                    outcome: if margin > 0.0 {
                        Outcome::Supported
                    } else {
                        Outcome::Contradicted
                    },
                    detail: format!("ΔT/Ts {} → {}", fmt(a), fmt(b)),
                }
            })
            .collect(),
    );
    add(
        5,
        "At equal average interval the proposed scheme has lower deviation and lower input power.",
        "all of Fig. 4: baseline − proposed > 0 for eᵀPe and for ‖u_F‖²",
        checks_at(&CLAIM_5, &fig4_points),
    );
    Some(claims)
}

fn fmt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.2}"))
        .unwrap_or_else(|| "none".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::reference::lookup;

    /// Each claim test, applied to the paper's own figure values, passes: the tests ask no
    /// more of our data than the paper's data give.
    #[test]
    fn the_papers_own_data_pass_every_claim_test() {
        let values =
            |key: &str, scheme: &str| lookup(key).unwrap().series(scheme).unwrap().to_vec();
        let (dp, db) = (
            values("fig3a_snr_deviation", "proposed"),
            values("fig3a_snr_deviation", "baseline"),
        );
        let (up, ub) = (
            values("fig3b_snr_input_power", "proposed"),
            values("fig3b_snr_input_power", "baseline"),
        );
        let margin = |m: &Margin, p: f64, b: f64| m.value(p, b);
        for i in 0..dp.len() {
            let snr = dp[i][0];
            if snr < LOW_SNR_DB {
                assert!(
                    margin(&CLAIM_1[0], dp[i][1], db[i][1]) > 0.0,
                    "claim 1 at {snr}"
                );
            }
            if snr > HIGH_SNR_DB {
                assert!(
                    CLAIM_2.iter().all(|m| margin(m, dp[i][1], db[i][1]) > 0.0),
                    "claim 2 at {snr}"
                );
            }
            if snr <= HIGH_SNR_DB {
                assert!(
                    margin(&CLAIM_3[0], up[i][1], ub[i][1]) > 0.0,
                    "claim 3 at {snr}"
                );
            }
        }
        // Without the 20 dB limit, the paper's own Fig. 3b would fail claim 3 at 30 dB.
        let last = dp.len() - 1;
        assert!(margin(&CLAIM_3[0], up[last][1], ub[last][1]) < 0.0);
        let interval = values("fig3c_snr_interval", "proposed");
        assert!(interval.windows(2).all(|w| w[1][1] > w[0][1]), "claim 4");
        let (ep, eb) = (
            values("fig4a_interval_deviation", "proposed"),
            values("fig4a_interval_deviation", "baseline"),
        );
        let (ip, ib) = (
            values("fig4b_interval_input_power", "proposed"),
            values("fig4b_interval_input_power", "baseline"),
        );
        for i in 0..ep.len() {
            assert!(
                margin(&CLAIM_5[0], ep[i][1], eb[i][1]) > 0.0,
                "claim 5 deviation"
            );
            assert!(
                margin(&CLAIM_5[1], ip[i][1], ib[i][1]) > 0.0,
                "claim 5 input"
            );
            assert!(
                margin(&CLAIM_3[0], ip[i][1], ib[i][1]) > 0.0,
                "claim 3 on Fig. 4"
            );
        }
    }

    #[test]
    fn verdicts_follow_the_outcomes() {
        let c = |outcome| Check {
            at: String::new(),
            margin: 0.0,
            ci95: None,
            outcome,
            detail: String::new(),
        };
        assert_eq!(
            verdict(&[c(Outcome::Supported), c(Outcome::Supported)]),
            Verdict::Holds
        );
        assert_eq!(
            verdict(&[c(Outcome::Supported), c(Outcome::Unresolved)]),
            Verdict::HoldsWhereResolved
        );
        assert_eq!(
            verdict(&[c(Outcome::Supported), c(Outcome::Contradicted)]),
            Verdict::DoesNotHold
        );
        assert_eq!(verdict(&[]), Verdict::DoesNotHold);
    }
}
