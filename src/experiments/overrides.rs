//! Setting any field of an experiment file by its dotted path (`channel.rician_k`,
//! `link.leader_antennas`, `model.leader_noise`), checked exactly as the file is: the file is
//! written to a TOML table, the value set, and the table read back strictly, so an unknown
//! field or a value of the wrong type is the same error a typo in the file would be.
//!
//! This is what a sweep over a field does at each point (SPEC 10: "a sweep may vary any
//! numeric field"), and what a script or notebook does to change one field of a file.

use super::ExperimentError;
use super::file::ExperimentFile;

/// The sections whose fields a sweep or an override may set: what a point's environment is
/// made of. (`name`, `seed`, `runs`, schemes and sweeps are the experiment, not a point.)
pub const SETTABLE_SECTIONS: [&str; 4] = ["model", "link", "channel", "scenario"];

fn error(path: &str, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Field {
        field: path.to_string(),
        message: message.into(),
    }
}

/// Sets `path` to `value` in `table`, creating the tables on the way.
fn set(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), ExperimentError> {
    let mut parts = path.split('.').peekable();
    let mut current = table;
    while let Some(key) = parts.next() {
        if key.is_empty() {
            return Err(error(path, "is not a field path (an empty part)"));
        }
        if parts.peek().is_none() {
            current.insert(key.to_string(), value);
            return Ok(());
        }
        let entry = current
            .entry(key.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(error(path, format!("`{key}` is a value, not a section"))),
        };
    }
    Err(error(path, "is empty"))
}

/// Checks that `path` names a field of one of [`SETTABLE_SECTIONS`].
pub fn check_path(path: &str) -> Result<(), ExperimentError> {
    let section = path.split('.').next().unwrap_or("");
    if !path.contains('.') || !SETTABLE_SECTIONS.contains(&section) {
        return Err(error(
            path,
            format!(
                "only fields of {} can be set, as section.field",
                SETTABLE_SECTIONS.join(", ")
            ),
        ));
    }
    Ok(())
}

/// The file with each `(path, value)` set, read back strictly: an unknown field, a value of
/// the wrong type or a malformed path is an error naming the path.
pub fn with_values(
    file: &ExperimentFile,
    values: &[(&str, &toml::Value)],
) -> Result<ExperimentFile, ExperimentError> {
    let mut table = toml::Table::try_from(file)
        .map_err(|e| ExperimentError::Parse(format!("cannot write the experiment: {e}")))?;
    for &(path, value) in values {
        check_path(path)?;
        set(&mut table, path, value.clone())?;
    }
    let names: Vec<&str> = values.iter().map(|(p, _)| *p).collect();
    table
        .try_into()
        .map_err(|e: toml::de::Error| error(&names.join(", "), e.message().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::PAPER_EXPERIMENT;

    #[test]
    fn fields_are_set_and_checked_as_in_a_file() {
        let file = ExperimentFile::parse(PAPER_EXPERIMENT).unwrap();
        let four = toml::Value::Integer(4);
        let k = toml::Value::Float(3.0);
        let changed = with_values(
            &file,
            &[("link.leader_antennas", &four), ("channel.rician_k", &k)],
        )
        .unwrap();
        assert_eq!(changed.link.leader_antennas, 4);
        assert_eq!(changed.channel.rician_k, Some(3.0));
        assert_eq!(changed.scenario, file.scenario);
        // A typo, a wrong type and a field outside the settable sections are errors naming it.
        let typo = with_values(&file, &[("channel.rician_kk", &k)])
            .unwrap_err()
            .to_string();
        assert!(
            typo.contains("channel.rician_kk") && typo.contains("rician_kk"),
            "{typo}"
        );
        let wrong = with_values(&file, &[("link.leader_antennas", &k)])
            .unwrap_err()
            .to_string();
        assert!(wrong.contains("link.leader_antennas"), "{wrong}");
        let outside = with_values(&file, &[("runs", &four)])
            .unwrap_err()
            .to_string();
        assert!(
            outside.contains("runs") && outside.contains("section.field"),
            "{outside}"
        );
        let nested = with_values(&file, &[("link.leader_antennas.x", &four)]).unwrap_err();
        assert!(nested.to_string().contains("not a section"), "{nested}");
    }
}
