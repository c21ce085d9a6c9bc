//! What a recorded result must satisfy before a resume or a merge trusts it: every value in
//! its range, every count consistent with the experiment, and every statistic the one its
//! realizations give.
//!
//! ```text
//! per realization:  slots = the point's horizon in slots,  lost ≤ transmissions ≤ slots,
//!                   eᵀPe, ‖u_F‖², energy finite and ≥ 0,  one entry per follower of a formation
//! per point:        its statistics = the reduction of its realizations (bit for bit)
//! ```
//!
//! A checksum ([`crate::output::seal`]) finds damage and edits; these checks find a file
//! that is whole but says what no run of this experiment can say.

use super::calibration::Calibration;
use super::sensitivity::{Sensitivity, intervals};
use super::units::{PointTotals, Unit, UnitResult, UnitScheme, Work, assemble, expected_schemes};
use super::{Experiment, PointResult};
use crate::simulation::RunMetrics;

impl Experiment {
    /// The slots of one realization at point `point` of sweep `sweep`: its horizon, which a
    /// sweep over `scenario.horizon` or `model.sample_time` sets per point.
    pub fn slots_at(&self, sweep: usize, point: usize) -> u64 {
        match self.sweeps[sweep].environments.get(point) {
            Some(e) => e.scenario.slots(e.model.params().sample_time),
            None => self.scenario.slots(self.model.params().sample_time),
        }
    }

    /// The followers whose metrics a realization at the point lists (SPEC 12): a formation's
    /// count, or 0 for the paper's single follower, whose metrics are the run's own.
    pub fn followers_at(&self, sweep: usize, point: usize) -> usize {
        let formation = match self.sweeps[sweep].environments.get(point) {
            Some(e) => &e.formation,
            None => &self.formation,
        };
        formation.as_ref().map_or(0, |f| f.followers().len())
    }
}

/// Checks one realization's metrics against the point's horizon and followers.
pub fn check_metrics(m: &RunMetrics, slots: u64, followers: usize) -> Result<(), String> {
    if m.slots != slots {
        return Err(format!(
            "a realization of {} slots, where the experiment's has {slots}",
            m.slots
        ));
    }
    if m.transmissions > m.slots || m.lost > m.transmissions {
        return Err(format!(
            "a realization with {} transmissions ({} lost) in {} slots",
            m.transmissions, m.lost, m.slots
        ));
    }
    let mut values = vec![
        ("mean_deviation", m.mean_deviation),
        ("mean_input_power", m.mean_input_power),
        ("energy", m.energy),
    ];
    for f in &m.followers {
        values.push(("a follower's mean_deviation", f.mean_deviation));
        values.push(("a follower's mean_input_power", f.mean_input_power));
    }
    if let Some((name, v)) = values
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v >= 0.0))
    {
        return Err(format!("{name} = {v}, which must be finite and ≥ 0"));
    }
    if m.followers.len() != followers {
        return Err(format!(
            "a realization of {} followers, where the experiment has {followers}",
            m.followers.len()
        ));
    }
    Ok(())
}

fn check_calibration(c: &Calibration) -> Result<(), String> {
    let target_ok = c.target_interval.is_none_or(|t| t.is_finite() && t >= 1.0);
    if c.l_max.is_nan() || c.l_max < 0.0 || !target_ok {
        return Err(format!(
            "a calibration to L_max = {} for the interval {:?}",
            c.l_max, c.target_interval
        ));
    }
    Ok(())
}

/// Checks a unit's results (read from its file) against the unit the file is named for:
/// its schemes, each with the unit's realizations, valid metrics, and a calibration's
/// record exactly where the unit is a calibration.
pub fn check_unit(experiment: &Experiment, unit: &Unit, result: &UnitResult) -> Result<(), String> {
    if result.unit != *unit {
        return Err("not the unit its name says".into());
    }
    let wanted = expected_schemes(experiment, unit);
    let held: Vec<usize> = result.schemes.iter().map(|s| s.scheme).collect();
    if held != wanted {
        return Err(format!("with the schemes {held:?}, not {wanted:?}"));
    }
    let (count, calibrated) = match unit.work {
        Work::Block { count, .. } => (count, false),
        Work::Calibration { .. } => (experiment.runs, true),
    };
    let slots = experiment.slots_at(unit.sweep, unit.point);
    let followers = experiment.followers_at(unit.sweep, unit.point);
    for s in &result.schemes {
        if s.metrics.len() as u64 != count {
            return Err(format!(
                "with {} realizations of scheme {}, not {count}",
                s.metrics.len(),
                s.scheme
            ));
        }
        match (&s.calibration, calibrated) {
            (Some(c), true) => check_calibration(c)?,
            (None, false) => {}
            (None, true) => return Err("without its calibration".into()),
            (Some(_), false) => return Err("with a calibration it should not have".into()),
        }
        for m in &s.metrics {
            check_metrics(m, slots, followers)?;
        }
        if let Some(b) = &s.sensitivity {
            check_sensitivity(experiment, unit.sweep, s.scheme, b, count, slots, followers)?;
        }
    }
    Ok(())
}

/// Checks a matched scheme's runs beside its interval: a scheme that is matched, to the
/// reference it names, `count` valid realizations at each of two intervals around its own.
fn check_sensitivity(
    experiment: &Experiment,
    sweep: usize,
    scheme: usize,
    s: &Sensitivity,
    count: u64,
    slots: u64,
    followers: usize,
) -> Result<(), String> {
    if experiment.matching(Some(sweep), scheme) != super::Matching::Interval(s.reference) {
        return Err(format!(
            "with runs beside a matched interval for scheme {scheme}, which is not matched to \
             scheme {}",
            s.reference
        ));
    }
    let ordered = 1.0 <= s.lower_interval
        && s.lower_interval < s.interval
        && s.interval < s.upper_interval
        && s.upper_interval.is_finite();
    if !ordered {
        return Err(format!(
            "with runs beside the interval {} at {} and {}, not around it",
            s.interval, s.lower_interval, s.upper_interval
        ));
    }
    if s.lower.len() as u64 != count || s.upper.len() as u64 != count {
        return Err(format!(
            "with {} and {} runs beside the interval, not {count}",
            s.lower.len(),
            s.upper.len()
        ));
    }
    for m in s.lower.iter().chain(&s.upper) {
        check_metrics(m, slots, followers)?;
    }
    Ok(())
}

/// Checks a finished point (read from a run record) against the experiment: its point and
/// schemes, every realization's metrics, and every statistic, which must be exactly what
/// the reduction of its realizations gives.
pub fn check_point(
    experiment: &Experiment,
    sweep: usize,
    point: usize,
    result: &PointResult,
) -> Result<(), String> {
    let expected = &experiment.sweeps[sweep].points[point];
    if result.point != *expected {
        return Err("the result of another point".into());
    }
    let names: Vec<&str> = result.schemes.iter().map(|s| s.scheme.as_str()).collect();
    let wanted: Vec<&str> = experiment.schemes.iter().map(|s| s.name.as_str()).collect();
    if names != wanted {
        return Err(format!("with the schemes {names:?}, not {wanted:?}"));
    }
    let slots = experiment.slots_at(sweep, point);
    let followers = experiment.followers_at(sweep, point);
    for s in &result.schemes {
        if s.runs != experiment.runs || s.realizations.len() as u64 != experiment.runs {
            return Err(format!(
                "with {} realizations of {}, not {}",
                s.realizations.len(),
                s.scheme,
                experiment.runs
            ));
        }
        if let Some(c) = &s.calibration {
            check_calibration(c)?;
        }
        for m in &s.realizations {
            check_metrics(m, slots, followers)?;
        }
    }
    for (index, s) in result.schemes.iter().enumerate() {
        let Some(b) = &s.sensitivity else { continue };
        check_sensitivity(
            experiment,
            sweep,
            index,
            b,
            experiment.runs,
            slots,
            followers,
        )?;
        // Its intervals are those its reference's realizations give.
        let reference = &result.schemes[b.reference];
        let totals = PointTotals::of_unit(&UnitResult {
            unit: Unit {
                stage: 1,
                sweep,
                point,
                work: Work::Block {
                    first: 0,
                    count: experiment.runs,
                },
            },
            schemes: vec![UnitScheme {
                scheme: b.reference,
                metrics: reference.realizations.clone(),
                calibration: None,
                sensitivity: None,
            }],
        });
        if intervals(&totals, b.reference) != Some((b.interval, b.lower_interval, b.upper_interval))
        {
            return Err(format!(
                "with {}'s runs beside an interval its reference's realizations do not give",
                s.scheme
            ));
        }
    }
    // Each scheme's realizations as one unit of its stage, and the point reduced again.
    let units: Vec<UnitResult> = result
        .schemes
        .iter()
        .enumerate()
        .map(|(index, s)| {
            let stage = match experiment.matching(Some(sweep), index) {
                super::Matching::None => 1,
                _ => 2,
            };
            let work = match s.calibration {
                Some(_) => Work::Calibration { scheme: index },
                None => Work::Block {
                    first: 0,
                    count: experiment.runs,
                },
            };
            UnitResult {
                unit: Unit {
                    stage,
                    sweep,
                    point,
                    work,
                },
                schemes: vec![UnitScheme {
                    scheme: index,
                    metrics: s.realizations.clone(),
                    calibration: s.calibration.clone(),
                    sensitivity: s.sensitivity.clone(),
                }],
            }
        })
        .collect();
    if assemble(experiment, sweep, point, &units) != *result {
        return Err("its statistics are not those of its realizations".into());
    }
    Ok(())
}
