//! Why an experiment file is refused, and the limits beyond which it is: the errors, the
//! checks of a name or a point that every section shares, and the cutting of a quote of the
//! user's text to [`MAX_EXCERPT`] characters.

use crate::model::ModelError;
use crate::simulation::ConfigError;
use thiserror::Error;

/// Why an experiment file was rejected.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// Not valid TOML, an unknown key or a value of the wrong type (with line and column).
    #[error("{0}")]
    Parse(String),
    /// A value out of range or of the wrong shape; names the field.
    #[error("{field}: {message}")]
    Field {
        /// The offending field, as a TOML path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The model is invalid (names its field).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The link, scenario or a scheme is invalid (names its field).
    #[error(transparent)]
    Config(#[from] ConfigError),
}

pub(super) fn field_error(field: impl Into<String>, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Field {
        field: field.into(),
        message: message.into(),
    }
}

/// The most realizations per point (their per-realization metrics are kept: 40 bytes each).
pub const MAX_RUNS: u64 = 1_000_000;
/// The most points in one sweep.
pub const MAX_POINTS: usize = 100_000;

/// The largest experiment file read: the paper's is 4 kB and a sweep of 10⁵ listed values
/// under 1 MB, while the parser takes about 50 bytes of memory per line (4 MB of blank
/// lines: 200 MB), so a larger file is a mistake refused before it is parsed.
pub const MAX_FILE_BYTES: usize = 4 << 20;

/// The most characters of the file an error message quotes.
pub const MAX_EXCERPT: usize = 200;

/// Why an experiment file could not be read (before its text is parsed).
#[derive(Debug, Error)]
pub enum ReadError {
    /// It cannot be opened or read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause (`NotFound` for a missing file).
        #[source]
        source: std::io::Error,
    },
    /// It is larger than [`MAX_FILE_BYTES`].
    #[error(
        "{}: an experiment file has at most {} MB, this one has more",
        path.display(),
        MAX_FILE_BYTES >> 20
    )]
    TooLarge {
        /// The file.
        path: std::path::PathBuf,
    },
    /// It is not UTF-8 text.
    #[error("{}: not a text file (not UTF-8)", path.display())]
    NotText {
        /// The file.
        path: std::path::PathBuf,
    },
}

/// `text` cut to at most [`MAX_EXCERPT`] characters around the character at `column` (from
/// 0), with `…` where it was cut, and the column's position in the excerpt.
pub(super) fn excerpt(text: &str, column: usize) -> (String, usize) {
    let chars: Vec<char> = text.chars().collect();
    if chars.len() <= MAX_EXCERPT {
        return (text.to_string(), column);
    }
    let start = column
        .saturating_sub(MAX_EXCERPT / 2)
        .min(chars.len() - MAX_EXCERPT);
    let end = start + MAX_EXCERPT;
    let mut out: String = if start > 0 {
        "…".into()
    } else {
        String::new()
    };
    let shift = column - start + usize::from(start > 0);
    out.extend(&chars[start..end]);
    if end < chars.len() {
        out.push('…');
    }
    (out, shift)
}

/// Every line of `message` cut to [`MAX_EXCERPT`] characters: an error that quotes a value
/// of the user's quotes at most that much of it.
pub fn shorten(message: &str) -> String {
    message
        .split('\n')
        .map(|line| {
            if line.chars().count() <= MAX_EXCERPT {
                line.to_string()
            } else {
                let mut cut: String = line.chars().take(MAX_EXCERPT).collect();
                cut.push('…');
                cut
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

impl ExperimentError {
    /// The error with every quote of the user's text cut short ([`shorten`]).
    pub(super) fn shortened(self) -> Self {
        match self {
            ExperimentError::Parse(m) => ExperimentError::Parse(shorten(&m)),
            ExperimentError::Field { field, message } => ExperimentError::Field {
                field: shorten(&field),
                message: shorten(&message),
            },
            other => other,
        }
    }
}

pub(super) fn check_point(at: &str, snr_db: f64, l_max: f64) -> Result<(), ExperimentError> {
    if !snr_db.is_finite() {
        return Err(field_error(
            format!("{at}.snr_db"),
            format!("must be a finite number, got {snr_db}"),
        ));
    }
    if !(l_max.is_finite() && l_max >= 0.0) {
        return Err(field_error(
            format!("{at}.l_max"),
            format!("must be a finite number ≥ 0, got {l_max}"),
        ));
    }
    Ok(())
}

/// Names become file names: letters, digits, `_` and `-` only.
pub(crate) fn check_name(field: &str, name: &str) -> Result<(), ExperimentError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(field_error(
            field,
            format!("\"{name}\" must be 1–64 letters, digits, '_' or '-'"),
        ))
    }
}
