//! The file format of a trace: numpy's `.npy` array, alone or as the member `H` of an
//! `.npz` archive (`np.save`, `np.savez`, `np.savez_compressed`), read by `ndarray-npy` and
//! `zip` after the checks that make every refusal say what is wrong.
//!
//! ```text
//! .npy = "\x93NUMPY" · header {descr, fortran_order, shape} · R·S·N_F·N_L entries of 16 bytes
//! .npz = a zip archive whose member "H.npy" is such an array
//! ```
//!
//! The header is read and checked (dtype, dimensions, size, length of the data) before any
//! entry is, so that a header claiming more than the file holds costs no allocation.

use super::{MAX_TRACE_BYTES, TraceError, refuse};
use crate::link::C64;
use ndarray::Array4;
use ndarray_npy::ReadNpyExt;
use ndarray_npy::npy::header::Header;
use std::io::{Cursor, ErrorKind, Read};
use std::path::Path;
use zip::ZipArchive;

/// The names of the four axes of `H`, for messages.
pub(super) const AXES: [&str; 4] = ["realizations", "slots", "N_F", "N_L"];

/// The bytes of the file at `path`, refused before reading when it is missing, not a file,
/// or larger than [`MAX_TRACE_BYTES`].
pub(super) fn file_bytes(path: &Path) -> Result<Vec<u8>, TraceError> {
    let shown = path.display();
    let metadata = std::fs::metadata(path).map_err(|e| match e.kind() {
        ErrorKind::NotFound => refuse(format!("{shown}: no such file")),
        _ => refuse(format!("{shown}: cannot be read: {e}")),
    })?;
    if !metadata.is_file() {
        return Err(refuse(format!("{shown}: is not a file")));
    }
    if metadata.len() > MAX_TRACE_BYTES {
        return Err(refuse(format!(
            "{shown}: is {} bytes, more than a trace may have ({MAX_TRACE_BYTES} bytes)",
            metadata.len()
        )));
    }
    std::fs::read(path).map_err(|e| refuse(format!("{shown}: cannot be read: {e}")))
}

/// The array `H` of a file's `bytes`: an `.npz` archive's member `H`, or a plain `.npy`,
/// told apart by their first bytes (zip's local-header signature, numpy's magic string).
pub(super) fn parse(path: &Path, bytes: &[u8]) -> Result<Array4<C64>, TraceError> {
    let shown = path.display();
    if bytes.starts_with(b"PK") {
        let member = npz_member(path, bytes)?;
        parse_npy(&format!("{shown}: the array H"), &member)
    } else if bytes.starts_with(b"\x93NUMPY") {
        parse_npy(&format!("{shown}:"), bytes)
    } else if bytes.is_empty() {
        Err(refuse(format!("{shown}: is empty")))
    } else {
        Err(refuse(format!(
            "{shown}: is neither an .npz archive nor an .npy array (np.savez and np.save write them)"
        )))
    }
}

/// The bytes of the member `H` (`H.npy`, or `H` as numpy also finds it) of the archive,
/// decompressed; refused when the archive is damaged or cut off (its directory is at its
/// end), has no such member (the names it has are listed), or the member is too large.
fn npz_member(path: &Path, bytes: &[u8]) -> Result<Vec<u8>, TraceError> {
    let shown = path.display();
    let damaged = |e: &dyn std::fmt::Display| {
        refuse(format!(
            "{shown}: is not a readable .npz archive (cut off or damaged): {e}"
        ))
    };
    let mut archive = ZipArchive::new(Cursor::new(bytes)).map_err(|e| damaged(&e))?;
    let Some(index) = ["H.npy", "H"]
        .into_iter()
        .find_map(|name| archive.index_for_name(name))
    else {
        let names: Vec<String> = archive
            .file_names()
            .map(|name| match name {
                Ok(name) => name.strip_suffix(".npy").unwrap_or(&name).to_owned(),
                Err(_) => "(an unreadable name)".to_owned(),
            })
            .collect();
        let has = if names.is_empty() {
            "none".to_owned()
        } else {
            names.join(", ")
        };
        return Err(refuse(format!(
            "{shown}: has no array named H (np.savez(path, H=...) writes one); its arrays: {has}"
        )));
    };
    let member = archive.by_index(index).map_err(|e| damaged(&e))?;
    if member.size() > MAX_TRACE_BYTES {
        return Err(refuse(format!(
            "{shown}: the array H is {} bytes, more than a trace may have ({MAX_TRACE_BYTES} bytes)",
            member.size()
        )));
    }
    // The declared size may lie: the reading stops one byte past the bound, whatever it says.
    let mut out = Vec::new();
    member
        .take(MAX_TRACE_BYTES + 1)
        .read_to_end(&mut out)
        .map_err(|e| damaged(&e))?;
    if out.len() as u64 > MAX_TRACE_BYTES {
        return Err(refuse(format!(
            "{shown}: the array H decompresses to more than a trace may have ({MAX_TRACE_BYTES} bytes)"
        )));
    }
    Ok(out)
}

/// The 4-dimensional complex128 array of an `.npy`'s `bytes` (C or Fortran order), checked
/// header first; `what` begins each message (the path, and which array).
fn parse_npy(what: &str, bytes: &[u8]) -> Result<Array4<C64>, TraceError> {
    let mut cursor = Cursor::new(bytes);
    let header = Header::from_reader(&mut cursor).map_err(|e| {
        refuse(format!(
            "{what} has no readable .npy header (cut off?): {e}"
        ))
    })?;
    // The descriptor as a Python literal: a plain dtype is a quoted string, '<c16'.
    let descriptor = header.type_descriptor.to_string();
    if descriptor != "'<c16'" && descriptor != "'>c16'" {
        return Err(refuse(format!(
            "{what} has dtype {}; a trace must be complex128 (no conversion is made: \
             save H.astype(np.complex128) if that is what you mean)",
            dtype_name(&descriptor)
        )));
    }
    let shape = &header.shape;
    let shown_shape = format!("{shape:?}").replace('[', "(").replace(']', ")");
    if shape.len() != 4 {
        return Err(refuse(format!(
            "{what} is {}-dimensional, shape {shown_shape}; a trace is 4-dimensional: \
             (realizations, slots, N_F, N_L)",
            shape.len()
        )));
    }
    let expected = super::data_bytes(what, [shape[0], shape[1], shape[2], shape[3]])?;
    let available = bytes.len() as u64 - cursor.position();
    if available < expected {
        return Err(refuse(format!(
            "{what} is cut off: shape {shown_shape} needs {expected} bytes of data, \
             the file has {available}"
        )));
    }
    if available > expected {
        return Err(refuse(format!(
            "{what} has {} bytes after its data (shape {shown_shape}): not an array numpy wrote",
            available - expected
        )));
    }
    Array4::<C64>::read_npy(Cursor::new(bytes)).map_err(|e| refuse(format!("{what} {e}")))
}

/// numpy's name of the dtype a header's descriptor (a Python literal: `'<c8'`) describes,
/// with the descriptor as written: `complex64 ('<c8')`; a structured dtype as written.
fn dtype_name(descriptor: &str) -> String {
    let Some(descr) = descriptor
        .strip_prefix('\'')
        .and_then(|d| d.strip_suffix('\''))
    else {
        return format!("{descriptor} (a structured dtype)");
    };
    let code = descr.trim_start_matches(['<', '>', '|', '=']);
    let (kind, size) = code.split_at(code.len().min(1));
    let name = size.parse::<u32>().ok().and_then(|bytes| {
        let bits = 8 * bytes;
        match kind {
            "c" => Some(format!("complex{bits}")),
            "f" => Some(format!("float{bits}")),
            "i" => Some(format!("int{bits}")),
            "u" => Some(format!("uint{bits}")),
            "b" if bytes == 1 => Some("bool".to_owned()),
            _ => None,
        }
    });
    match name {
        Some(name) => format!("{name} ({descriptor})"),
        None => descriptor.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// numpy's names of the descriptors it writes (`np.dtype(np.complex64).str == '<c8'`).
    #[test]
    fn dtype_names_are_numpys() {
        assert_eq!(dtype_name("'<c8'"), "complex64 ('<c8')");
        assert_eq!(dtype_name("'>c16'"), "complex128 ('>c16')");
        assert_eq!(dtype_name("'<f8'"), "float64 ('<f8')");
        assert_eq!(dtype_name("'<f4'"), "float32 ('<f4')");
        assert_eq!(dtype_name("'<i8'"), "int64 ('<i8')");
        assert_eq!(dtype_name("'|u1'"), "uint8 ('|u1')");
        assert_eq!(dtype_name("'|b1'"), "bool ('|b1')");
        assert_eq!(dtype_name("'<U3'"), "'<U3'");
        assert_eq!(dtype_name("''"), "''");
        let structured = "[('re', '<f8'), ('im', '<f8')]";
        assert_eq!(
            dtype_name(structured),
            format!("{structured} (a structured dtype)")
        );
    }
}
