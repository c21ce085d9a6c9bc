//! A TOML reader's messages in the file's terms (`must be a whole number ≥ 1, got 4.5`
//! instead of serde's `invalid type: floating point `4.5`, expected usize`), with the quote
//! of the file cut to an excerpt: what a parse error, and an override's, says.

use super::error::{MAX_RUNS, excerpt, shorten};

/// A TOML error as the `toml` crate words it, with its quote of the file cut to an excerpt
/// ([`MAX_EXCERPT`](super::error::MAX_EXCERPT)): a line of megabytes is never repeated whole.
pub(super) fn parse_message(text: &str, e: &toml::de::Error) -> String {
    let Some(span) = e.span() else {
        return shorten(&e.to_string());
    };
    let at = span.start.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..at].chars().count();
    let line_text = text[line_start..].split('\n').next().unwrap_or("");
    let (quote, caret) = excerpt(line_text.trim_end_matches('\r'), column);
    let margin = line.to_string().len();
    let message = in_plain_words(e.message(), key_before(&text[line_start..at]), None);
    format!(
        "TOML parse error at line {line}, column {}\n{:margin$} |\n{line} | {quote}\n{:margin$} | {}^\n{}",
        column + 1,
        "",
        "",
        " ".repeat(caret),
        shorten(&message)
    )
}

/// The name of the field whose value begins where `line_before` ends: `leader_antennas` of
/// `leader_antennas = `; `None` within a list.
fn key_before(line_before: &str) -> Option<&str> {
    let key = line_before.trim_end().strip_suffix('=')?.trim_end();
    let key = key.rsplit([' ', '\t', '{', ',']).next()?;
    key.rsplit('.').next().map(|k| k.trim_matches('"'))
}

/// What a whole-number field takes, by its name: serde knows only its type (`usize`), not
/// the range its resolution checks.
fn whole_number(leaf: Option<&str>) -> String {
    match leaf {
        Some("seed") => "a whole number from 0 to 2⁶⁴ − 1".into(),
        Some("runs") => format!("a whole number from 1 to {}", MAX_RUNS),
        Some("leader_antennas" | "follower_antennas" | "antennas" | "count") => {
            "a whole number ≥ 1".into()
        }
        Some("csi_delay") => "a whole number of slots ≥ 0".into(),
        _ => "a whole number ≥ 0".into(),
    }
}

/// What serde calls the type a field expects, in the words of guide/src/experiment-file.md;
/// `None` for words that are already the file's (a type's own `expecting`, which begins
/// with an article) or that are not understood (left as serde says them).
fn takes(expected: &str, leaf: Option<&str>) -> Option<String> {
    Some(match expected {
        "usize" | "u64" | "u32" | "u16" | "u8" => whole_number(leaf),
        "i64" | "i32" | "i16" | "i8" => "a whole number".into(),
        "f64" | "f32" => "a number".into(),
        "a boolean" => "true or false".into(),
        "a sequence" => "a list".into(),
        "a map" => "a table".into(),
        s if s.starts_with("struct ") => "a table".into(),
        s if s.starts_with("a ") || s.starts_with("an ") => s.into(),
        _ => return None,
    })
}

/// What a value of an untagged enum of the file may be.
fn untagged(name: &str) -> Option<&'static str> {
    Some(match name {
        "Values" => "a number or a list of numbers",
        "IntervalValue" => "a number of slots or the name of a scheme",
        "FieldPaths" => "a field path or a list of field paths",
        "Entry" => "a number or a row of numbers",
        _ => return None,
    })
}

/// What serde calls the value it was given (`floating point `4.5``), as the file writes it.
fn given(unexpected: &str) -> String {
    for kind in ["floating point ", "integer ", "boolean ", "char "] {
        if let Some(quoted) = unexpected.strip_prefix(kind) {
            return quoted.trim_matches('`').to_string();
        }
    }
    match unexpected {
        "sequence" => "a list".into(),
        "map" => "a table".into(),
        _ => unexpected
            .strip_prefix("string ")
            .unwrap_or(unexpected)
            .to_string(),
    }
}

/// A TOML reader's message about a value of the wrong type or range, in the file's terms:
/// `invalid type: floating point `4.5`, expected usize` becomes `must be a whole number ≥ 1,
/// got 4.5` (for `leaf` `leader_antennas`), `data did not match any variant of untagged enum
/// Values` becomes `must be a number or a list of numbers` (`, got VALUE` when `value`, the
/// value given, is known). Any other message (an unknown field or variant, a missing field)
/// is already in the file's terms and is returned as it is.
pub fn in_plain_words(message: &str, leaf: Option<&str>, value: Option<&toml::Value>) -> String {
    if let Some(name) = message.strip_prefix("data did not match any variant of untagged enum ")
        && let Some(takes) = untagged(name)
    {
        return match value {
            Some(v) => format!("must be {takes}, got {}", shorten(&v.to_string())),
            None => format!("must be {takes}"),
        };
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = message.strip_prefix(prefix)
            && let Some((unexpected, expected)) = rest.rsplit_once(", expected ")
            && let Some(takes) = takes(expected, leaf)
        {
            return format!("must be {takes}, got {}", given(unexpected));
        }
    }
    message.to_string()
}
