//! Channel traces (issue 26: channels from outside): a trace recorded from a built-in model
//! plays back that model's channels bit for bit, carries its statistics (the Kronecker
//! covariance, against its closed form), and every malformed file is refused with a message
//! that names `channel.file`, the path and the reason. The files numpy writes, and numpy's
//! reading of ours, are in `tests/trace_numpy.rs`.

use eventmimo::link::trace::{record, write_npz};
use eventmimo::link::{
    C64, ChannelMatrix, ChannelModel, ChannelTrace, Kronecker, MAX_TRACE_BYTES, RayleighFading,
    TraceError,
};
use eventmimo::streams::{RealizationSeed, Streams};
use nalgebra::{Dyn, U8};
use ndarray::Array;
use sha2::{Digest, Sha256};
use std::path::Path;

/// The keys of `count` realizations of experiment seed `seed`.
fn seeds(seed: u64, count: u64) -> Vec<RealizationSeed> {
    (0..count)
        .map(|realization| RealizationSeed {
            seed,
            point: 0,
            realization,
        })
        .collect()
}

/// The refusal of reading `path`, checked to name the field and the path.
fn refusal(path: &Path) -> String {
    let error: TraceError = ChannelTrace::read(path).expect_err("a refusal");
    assert_eq!(error.field, "channel.file");
    let text = error.to_string();
    assert!(text.starts_with("channel.file: "), "{text}");
    assert!(text.contains(&path.display().to_string()), "{text}");
    text
}

/// A 2×3 trace of three Rayleigh realizations plays, slot by slot and bit for bit, what
/// `RayleighFading` draws in those realizations — drawn here in reverse and only every third
/// slot, as a run that transmits rarely would — and realization 4 plays the trace's 4 mod 3.
/// The hash is the SHA-256 of the file's bytes, computed here by `sha2` from the file.
#[test]
fn a_recorded_rayleigh_trace_plays_the_model_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rayleigh.npz");
    let (slots, nf, nl) = (50u64, 2, 3);
    let keys = seeds(7, 3);
    let entries = record(|| RayleighFading, &keys, slots, nf, nl).unwrap();
    write_npz(&path, &entries, [3, 50, nf, nl]).unwrap();
    // The write left the file alone in its folder: no temporary file behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let trace = ChannelTrace::read(&path).unwrap();
    assert_eq!(trace.shape(), [3, 50, 2, 3]);
    let expected_hash: String = Sha256::digest(std::fs::read(&path).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(trace.hash(), expected_hash);
    trace.check(nf, nl, slots).unwrap();

    let bits = |h: &ChannelMatrix<Dyn, Dyn>| -> Vec<(u64, u64)> {
        h.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
    };
    let mut played = ChannelMatrix::<Dyn, Dyn>::zeros(nf, nl);
    let mut drawn = ChannelMatrix::<Dyn, Dyn>::zeros(nf, nl);
    for (run_realization, key) in [(0, keys[0]), (1, keys[1]), (2, keys[2]), (4, keys[1])] {
        let streams = Streams::new(key);
        let mut player = trace.player(run_realization);
        assert_eq!(player.realization() as u64, run_realization % 3);
        ChannelModel::<Dyn, Dyn>::start(&mut player, &streams);
        // Every third slot from the last down, then every slot in order.
        for slot in (0..slots).rev().step_by(3).chain(0..slots) {
            ChannelModel::<Dyn, Dyn>::draw(&mut player, slot, &streams, &mut played);
            RayleighFading.draw(slot, &streams, &mut drawn);
            assert_eq!(bits(&played), bits(&drawn), "{key:?} slot {slot}");
        }
    }
}

/// The paper's fixed 8×8 arrays: a player as a `U8 × U8` model writes what the Rayleigh
/// model draws into a stack matrix, and a trace of more slots than the horizon passes
/// `check` (the slots beyond it are unused).
#[test]
fn a_trace_plays_into_the_fixed_8x8_matrices() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("eight.npz");
    let keys = seeds(3, 2);
    let entries = record(|| RayleighFading, &keys, 6, 8, 8).unwrap();
    write_npz(&path, &entries, [2, 6, 8, 8]).unwrap();
    let trace = ChannelTrace::read(&path).unwrap();
    trace.check(8, 8, 4).unwrap();
    // Debug names the file by shape and hash instead of printing 768 entries.
    let shown = format!("{trace:?}");
    assert!(
        shown.contains(trace.hash()) && shown.contains("[2, 6, 8, 8]"),
        "{shown}"
    );
    for (r, key) in keys.iter().enumerate() {
        let streams = Streams::new(*key);
        let mut player = trace.player(r as u64);
        let (mut played, mut drawn) = (
            ChannelMatrix::<U8, U8>::zeros(),
            ChannelMatrix::<U8, U8>::zeros(),
        );
        for slot in 0..6 {
            player.draw(slot, &streams, &mut played);
            RayleighFading.draw(slot, &streams, &mut drawn);
            assert_eq!(played, drawn, "realization {r} slot {slot}");
        }
    }
}

/// A trace of the Kronecker model (ρ_F = 0.7 over 3 follower antennas, ρ_L = 0.5 over 2
/// leader antennas), as its players read it back from the file, has the covariance
/// `E[vec H vec Hᴴ] = R_Lᵀ ⊗ R_F`, `[R]_ij = ρ^{|i−j|}` written out here, and pseudo-covariance
/// 0, within 5 standard errors: each entry of `H` is CN(0, 1), so a product of two has
/// variance 1 and the mean of n has standard error 1/√n.
#[test]
fn a_kronecker_trace_carries_the_models_covariance() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kronecker.npz");
    let (realizations, slots, nf, nl, rho_f, rho_l) = (400u64, 10u64, 3, 2, 0.7, 0.5);
    let model = || Kronecker::new(RayleighFading, rho_f, rho_l, Dyn(nf), Dyn(nl));
    let entries = record(model, &seeds(11, realizations), slots, nf, nl).unwrap();
    write_npz(&path, &entries, [400, 10, nf, nl]).unwrap();
    let trace = ChannelTrace::read(&path).unwrap();

    let dim = nf * nl;
    let mut covariance = vec![C64::new(0.0, 0.0); dim * dim];
    let mut pseudo = covariance.clone();
    let mut h = ChannelMatrix::<Dyn, Dyn>::zeros(nf, nl);
    let streams = Streams::new(RealizationSeed::from(0));
    for r in 0..realizations {
        let mut player = trace.player(r);
        for slot in 0..slots {
            ChannelModel::<Dyn, Dyn>::draw(&mut player, slot, &streams, &mut h);
            // vec H stacks the columns: entry (i, j) is element i + N_F·j.
            let v = h.as_slice();
            for a in 0..dim {
                for b in 0..dim {
                    covariance[a * dim + b] += v[a] * v[b].conj();
                    pseudo[a * dim + b] += v[a] * v[b];
                }
            }
        }
    }
    let n = (realizations * slots) as f64;
    let tolerance = 5.0 / n.sqrt();
    for (a, b) in (0..dim).flat_map(|a| (0..dim).map(move |b| (a, b))) {
        let (i, j, k, l) = (a % nf, a / nf, b % nf, b / nf);
        let expected =
            rho_f.powi((i as i32 - k as i32).abs()) * rho_l.powi((j as i32 - l as i32).abs());
        let sample = covariance[a * dim + b] / n;
        assert!(
            (sample - expected).norm() < tolerance,
            "E[H_{i}{j} conj H_{k}{l}] = {sample}, expected {expected} ± {tolerance}"
        );
        assert!(
            (pseudo[a * dim + b] / n).norm() < tolerance,
            "pseudo ({a}, {b})"
        );
    }
}

/// Writes an `.npy` of `descr` and `shape` whose header is written out here (numpy's format
/// 1.0: magic, version, header length, the dictionary padded to 64 bytes) and `data` after it.
fn write_npy_raw(path: &Path, descr: &str, shape: &str, data: &[u8]) {
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend((dict.len() as u16).to_le_bytes());
    bytes.extend(dict.as_bytes());
    bytes.extend(data);
    std::fs::write(path, bytes).unwrap();
}

/// The little-endian bytes of complex128 entries.
fn complex_bytes(entries: &[C64]) -> Vec<u8> {
    entries
        .iter()
        .flat_map(|z| [z.re.to_le_bytes(), z.im.to_le_bytes()])
        .flatten()
        .collect()
}

/// Every malformed file is refused with its reason, without numpy: a missing file, a cut-off
/// archive and array, something else altogether, an archive without `H`, another dtype, 3
/// dimensions, an empty dimension, a NaN (with its index), a file over the bound (a sparse
/// file) and a header claiming more than the bound (refused before any allocation).
#[test]
fn malformed_files_are_refused_with_their_reason() {
    let dir = tempfile::tempdir().unwrap();
    let at = |name: &str| dir.path().join(name);
    let has = |text: &str, part: &str| assert!(text.contains(part), "{text:?} lacks {part:?}");

    has(&refusal(&at("absent.npz")), "no such file");

    let valid = at("valid.npz");
    let entries = record(|| RayleighFading, &seeds(1, 2), 4, 2, 2).unwrap();
    write_npz(&valid, &entries, [2, 4, 2, 2]).unwrap();
    let bytes = std::fs::read(&valid).unwrap();
    std::fs::write(at("half.npz"), &bytes[..bytes.len() / 2]).unwrap();
    has(&refusal(&at("half.npz")), "cut off");

    std::fs::write(at("notes.npz"), "H = [[1, 2], [3, 4]]\n").unwrap();
    has(
        &refusal(&at("notes.npz")),
        "neither an .npz archive nor an .npy array",
    );
    std::fs::write(at("empty.npy"), "").unwrap();
    has(&refusal(&at("empty.npy")), "is empty");

    let mut npz = ndarray_npy::NpzWriter::new(std::fs::File::create(at("g.npz")).unwrap());
    npz.add_array("G", &Array::<C64, _>::zeros((1, 1, 1, 1)))
        .unwrap();
    npz.add_array("names", &Array::<f64, _>::zeros(2)).unwrap();
    npz.finish().unwrap();
    let text = refusal(&at("g.npz"));
    has(&text, "no array named H");
    has(&text, "G, names");

    let data = complex_bytes(&[C64::new(1.0, 0.0); 8]);
    write_npy_raw(&at("c64.npy"), "<c8", "(2, 2, 2, 1)", &data[..64]);
    has(
        &refusal(&at("c64.npy")),
        "dtype complex64 ('<c8'); a trace must be complex128",
    );
    write_npy_raw(&at("f64.npy"), "<f8", "(2, 2, 2, 1)", &data[..64]);
    has(&refusal(&at("f64.npy")), "dtype float64 ('<f8')");
    write_npy_raw(&at("three.npy"), "<c16", "(2, 2, 2)", &data);
    has(
        &refusal(&at("three.npy")),
        "is 3-dimensional, shape (2, 2, 2)",
    );
    write_npy_raw(&at("no_slots.npy"), "<c16", "(1, 0, 2, 2)", &[]);
    has(&refusal(&at("no_slots.npy")), "no slots");
    write_npy_raw(&at("short.npy"), "<c16", "(1, 2, 2, 2)", &data[..100]);
    has(
        &refusal(&at("short.npy")),
        "is cut off: shape (1, 2, 2, 2) needs 128 bytes of data, the file has 100",
    );
    write_npy_raw(&at("long.npy"), "<c16", "(1, 2, 2, 1)", &data);
    has(&refusal(&at("long.npy")), "64 bytes after its data");
    write_npy_raw(&at("huge.npy"), "<c16", "(1000000, 1000000, 8, 8)", &data);
    has(&refusal(&at("huge.npy")), "more than a trace may have");

    let mut nan = vec![C64::new(0.5, -0.5); 12];
    // Shape (1, 3, 2, 2) in C order: H[0, 2, 1, 0] is entry (2·2 + 1)·2 + 0 = 10.
    nan[10] = C64::new(1.0, f64::NAN);
    write_npy_raw(&at("nan.npy"), "<c16", "(1, 3, 2, 2)", &complex_bytes(&nan));
    has(
        &refusal(&at("nan.npy")),
        "H[0, 2, 1, 0] = 1+NaNi is not finite",
    );

    let sparse = std::fs::File::create(at("big.npz")).unwrap();
    sparse.set_len(MAX_TRACE_BYTES + 1).unwrap();
    has(
        &refusal(&at("big.npz")),
        &format!("more than a trace may have ({MAX_TRACE_BYTES} bytes)"),
    );
}

/// `check` refuses a trace of other antenna counts, or of fewer slots than the horizon,
/// saying what was expected and what the file has; and a player asked, against that check,
/// for a slot the trace lacks writes zeros in a release build (debug builds stop there).
#[test]
fn check_refuses_other_links_and_short_traces() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.npz");
    let entries = record(|| RayleighFading, &seeds(2, 1), 5, 2, 3).unwrap();
    write_npz(&path, &entries, [1, 5, 2, 3]).unwrap();
    let trace = ChannelTrace::read(&path).unwrap();
    let error = trace.check(8, 8, 5).unwrap_err();
    assert_eq!(error.field, "channel.file");
    let text = error.to_string();
    assert!(
        text.contains("holds 2×3 channels") && text.contains("8×8 expected"),
        "{text}"
    );
    let text = trace.check(2, 3, 6).unwrap_err().to_string();
    assert!(
        text.contains("holds 5 slots, but the horizon is 6"),
        "{text}"
    );
    assert!(
        trace.check(3, 2, 5).is_err(),
        "N_F and N_L are not interchangeable"
    );
    trace.check(2, 3, 5).unwrap();
    trace.check(2, 3, 1).unwrap();
    if !cfg!(debug_assertions) {
        let mut h = ChannelMatrix::<Dyn, Dyn>::from_element(2, 3, C64::new(1.0, 1.0));
        let streams = Streams::new(RealizationSeed::from(0));
        ChannelModel::<Dyn, Dyn>::draw(&mut trace.player(0), 5, &streams, &mut h);
        assert!(h.iter().all(|z| *z == C64::new(0.0, 0.0)));
    }
}

/// The writer refuses what the reader would: entries that do not fill the shape, an empty
/// dimension, a non-finite entry (with its index); and `record` an empty shape.
#[test]
fn the_writer_refuses_what_the_reader_would() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.npz");
    let ones = vec![C64::new(1.0, 0.0); 12];
    let text = write_npz(&path, &ones[..11], [1, 3, 2, 2])
        .unwrap_err()
        .to_string();
    assert!(
        text.starts_with("channel.file: ") && text.contains("11 entries"),
        "{text}"
    );
    assert!(
        write_npz(&path, &[], [0, 3, 2, 2])
            .unwrap_err()
            .to_string()
            .contains("no realizations")
    );
    let mut bad = ones.clone();
    bad[5] = C64::new(f64::INFINITY, 0.0);
    let text = write_npz(&path, &bad, [1, 3, 2, 2])
        .unwrap_err()
        .to_string();
    assert!(text.contains("H[0, 1, 0, 1] = inf+0i"), "{text}");
    assert!(!path.exists(), "nothing written");
    assert!(record(|| RayleighFading, &[], 3, 2, 2).is_err());
    assert!(record(|| RayleighFading, &seeds(0, 1), 0, 2, 2).is_err());
}
