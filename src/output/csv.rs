//! CSV tables of the sweeps and of the traced realization (column lists below).
//!
//! Numbers are written in Rust's shortest round-trip form, so equal results give equal
//! bytes; a quantity that does not exist (an interval without transmissions, a confidence
//! interval of one realization) is an empty field, never NaN.

use crate::experiments::{SweepResult, Trace};
use crate::plant::index;
use std::fmt::Write;

/// The header of a sweep table (`snr_sweep.csv`, `lmax_sweep.csv`, …).
pub const SWEEP_HEADER: &str = "scheme,snr_db,l_max,runs,slots,deviation_mean,deviation_ci95,deviation_median,\
input_power_mean,input_power_ci95,input_power_median,interval_slots,transmissions,energy";

/// The header of `trajectory.csv`.
pub const TRAJECTORY_HEADER: &str = "scheme,slot,time_s,leader_sy,follower_sy,transmitted";

fn opt(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// The column a sweep with calibrated thresholds gains (SPEC 11): the `L_max` each scheme
/// ran with, empty for schemes that were not calibrated. Sweeps without calibration keep
/// [`SWEEP_HEADER`] exactly.
pub const CALIBRATED_COLUMN: &str = "calibrated_l_max";

/// One row per (point, scheme): the statistics of SPEC 9. `energy` is the mean radiated
/// energy per realization. A sweep over other fields adds a column per field with the
/// point's value, and one with calibrated thresholds the `calibrated_l_max` column.
pub fn sweep_table(sweep: &SweepResult) -> String {
    let calibrated = sweep
        .points
        .iter()
        .flat_map(|p| &p.schemes)
        .any(|s| s.calibration.is_some());
    let mut out = String::from(SWEEP_HEADER);
    // One column per varied field (SPEC 10), named by the field.
    for field in &sweep.fields {
        out.push(',');
        out.push_str(field);
    }
    if calibrated {
        out.push(',');
        out.push_str(CALIBRATED_COLUMN);
    }
    out.push('\n');
    for point in &sweep.points {
        for s in &point.schemes {
            write!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                s.scheme,
                point.point.snr_db,
                point.point.l_max,
                s.runs,
                s.slots,
                s.deviation.mean,
                opt(s.deviation.ci95),
                s.deviation.median,
                s.input_power.mean,
                opt(s.input_power.ci95),
                s.input_power.median,
                opt(s.interval_slots()),
                s.transmissions,
                s.energy.mean,
            )
            .expect("writing to a String");
            for value in &point.point.values {
                let _ = write!(out, ",{value}");
            }
            if calibrated {
                out.push(',');
                out.push_str(&opt(s.calibration.as_ref().map(|c| c.l_max)));
            }
            out.push('\n');
        }
    }
    out
}

/// The traced realization: lateral position `s_y` of leader and follower per slot (Fig. 2).
pub fn trajectory_table(traces: &[Trace]) -> String {
    let mut out = String::from(TRAJECTORY_HEADER);
    out.push('\n');
    for trace in traces {
        for r in &trace.records {
            writeln!(
                out,
                "{},{},{},{},{},{}",
                trace.scheme,
                r.slot,
                r.time,
                r.leader[index::S_Y],
                r.follower[index::S_Y],
                u8::from(r.transmitted)
            )
            .expect("writing to a String");
        }
    }
    out
}

/// The states' names in the trace columns (the paper's ordering, Sec. II-D).
const STATE_NAMES: [&str; crate::plant::STATE_DIM] = [
    "sx",
    "vx",
    "theta",
    "theta_rate",
    "sy",
    "vy",
    "phi",
    "phi_rate",
];

/// The header of [`full_trace_table`] before the states.
pub const FULL_TRACE_HEADER: &str = "scheme,slot,time_s,transmitted,lyapunov,input_power,\
expected_lyapunov,expected_drift,transmit_power";

/// The full per-slot trace of `eventmimo simulate --trace`: per scheme and slot, whether it
/// transmitted, `eᵀPe`, `‖u_F‖²`, the `E[L]` and drift the trigger saw, the radiated power,
/// and every state of leader, follower and estimate.
pub fn full_trace_table(traces: &[Trace]) -> String {
    let mut out = String::from(FULL_TRACE_HEADER);
    for who in ["leader", "follower", "estimate"] {
        for name in STATE_NAMES {
            let _ = write!(out, ",{who}_{name}");
        }
    }
    out.push('\n');
    for trace in traces {
        for r in &trace.records {
            let _ = write!(
                out,
                "{},{},{},{},{},{},{},{},{}",
                trace.scheme,
                r.slot,
                r.time,
                u8::from(r.transmitted),
                r.lyapunov,
                r.input_power,
                r.expected_lyapunov,
                r.expected_drift,
                r.transmit_power
            );
            for x in r
                .leader
                .iter()
                .chain(r.follower.iter())
                .chain(r.estimate.iter())
            {
                let _ = write!(out, ",{x}");
            }
            out.push('\n');
        }
    }
    out
}
