//! Sealed record files: a point or unit file carries the SHA-256 of its own content, so that
//! a flipped byte, a copy cut short or an edit by hand is found before its numbers reach a
//! table.
//!
//! ```text
//! {"sha256":"<64 hex digits>","content":<the JSON of the record>}
//! sha256 = SHA-256 of the bytes of <the JSON of the record>, exactly as written
//! ```
//!
//! The checksum guards against accidents, not against a forger, who can recompute it: that
//! is why a reader also checks every value's range and the counts' consistency.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::value::RawValue;
use sha2::{Digest, Sha256};

/// SHA-256 of `bytes` in lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `value` as a sealed file's text.
pub fn seal<T: Serialize>(value: &T) -> String {
    let content = serde_json::to_string(value).expect("a record serialises");
    format!(
        "{{\"sha256\":\"{}\",\"content\":{content}}}",
        sha256_hex(content.as_bytes())
    )
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Sealed<'a> {
    sha256: String,
    #[serde(borrow)]
    content: &'a RawValue,
}

/// The value a sealed file's text holds, once its checksum is verified; `Err` says what is
/// wrong in words (not sealed, a checksum mismatch, content that does not parse).
pub fn unseal<T: DeserializeOwned>(text: &str) -> Result<T, String> {
    let sealed: Sealed<'_> =
        serde_json::from_str(text).map_err(|e| format!("not a sealed record file ({e})"))?;
    let found = sha256_hex(sealed.content.get().as_bytes());
    if found != sealed.sha256 {
        return Err("its checksum does not match its content (altered or damaged)".into());
    }
    serde_json::from_str(sealed.content.get()).map_err(|e| format!("its content is invalid: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sealed_value_reads_back_and_any_change_is_found() {
        let value = vec![1.5f64, -0.0, 1e-300];
        let text = seal(&value);
        assert_eq!(unseal::<Vec<f64>>(&text).unwrap(), value);
        // The digest of the empty string, a known value (FIPS 180-2 test vectors).
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        // Every single-byte change of the content is found.
        let start = text.find("\"content\":").unwrap() + 10;
        for i in start..text.len() - 1 {
            let mut bytes = text.clone().into_bytes();
            bytes[i] = if bytes[i] == b'1' { b'2' } else { b'1' };
            let changed = String::from_utf8(bytes).unwrap();
            assert!(unseal::<Vec<f64>>(&changed).is_err(), "{changed}");
        }
        // Cut short, or not sealed at all.
        assert!(unseal::<Vec<f64>>(&text[..text.len() - 3]).is_err());
        assert!(unseal::<Vec<f64>>("[1.5]").is_err());
    }
}
