//! What the end-to-end experiment tests share: a sweep CSV read by column name, and the
//! transmissions of a periodic schedule counted from the schedule alone.

use std::collections::HashMap;

/// A sweep table's rows as maps from column name to field: columns are found by their
/// header, never by position (columns may be added).
pub fn rows(csv: &str) -> Vec<HashMap<String, String>> {
    let mut lines = csv.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

/// The number in `column` of `row`.
pub fn number(row: &HashMap<String, String>, column: &str) -> f64 {
    row.get(column)
        .unwrap_or_else(|| panic!("no column {column}"))
        .parse()
        .unwrap()
}

/// The slots `round(j·ΔT/T_s) < slots`, j = 0, 1, 2, … (SPEC 8), counted.
pub fn periodic_transmissions(interval: f64, slots: u64) -> u64 {
    (0..)
        .map(|j| (j as f64 * interval).round())
        .take_while(|&k| k < slots as f64)
        .count() as u64
}
