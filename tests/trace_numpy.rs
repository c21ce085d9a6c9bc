//! Channel traces and numpy (issue 26: channels from outside): the files numpy writes
//! (`np.savez`, `np.savez_compressed`, `np.save`, C and Fortran order) are read entry for
//! entry, numpy reads the files `write_npz` writes, and the files a user may get wrong —
//! complex64, float64, no `H`, three dimensions, a NaN, an archive cut in half — are refused
//! with their reason.
//!
//! Python is `$EVENTMIMO_PYTHON` when set (it must have numpy), else `python3`, without
//! numpy there each test prints a note and passes (`python3 -m venv DIR && DIR/bin/pip
//! install numpy`, then `EVENTMIMO_PYTHON=DIR/bin/python`). `scripts/test-python.sh` runs
//! them with its environment's Python, which has numpy.

use eventmimo::link::trace::write_npz;
use eventmimo::link::{C64, ChannelMatrix, ChannelModel, ChannelTrace};
use eventmimo::streams::{RealizationSeed, Streams};
use nalgebra::Dyn;
use std::path::Path;
use std::process::Command;

/// The Python that has numpy, or `None` with a note printed. `$EVENTMIMO_PYTHON`, when set,
/// must have numpy: a test run that names its Python is not skipped.
fn numpy_python() -> Option<String> {
    let named = std::env::var("EVENTMIMO_PYTHON").ok();
    let python = named.clone().unwrap_or_else(|| "python3".to_owned());
    let works = Command::new(&python)
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|out| out.status.success());
    assert!(
        works || named.is_none(),
        "EVENTMIMO_PYTHON={python} cannot import numpy"
    );
    if !works {
        println!("note: {python} cannot import numpy; the numpy interop test is skipped");
    }
    works.then_some(python)
}

/// Runs `script` with numpy imported as `np` and `path` as `p`; fails the test on an error.
fn python(python: &str, path: &Path, script: &str) {
    let program = format!("import sys\nimport numpy as np\np = sys.argv[1]\n{script}");
    let out = Command::new(python)
        .args(["-c", &program, &path.display().to_string()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python failed:\n{script}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The known trace `H[r, s, i, j] = (r + 10 s) + (i − j) j` of shape (3, 4, 2, 3) in numpy.
const KNOWN: &str = "H = np.fromfunction(lambda r, s, i, j: (r + 10 * s) + 1j * (i - j), \
                     (3, 4, 2, 3), dtype=np.complex128)";

/// `H[r, s, i, j]` of [`KNOWN`], worked out here.
fn known(r: usize, s: usize, i: usize, j: usize) -> C64 {
    C64::new((r + 10 * s) as f64, i as f64 - j as f64)
}

/// Every entry the players of `trace` write equals [`KNOWN`]'s.
fn assert_known(trace: &ChannelTrace, what: &str) {
    assert_eq!(trace.shape(), [3, 4, 2, 3], "{what}");
    let streams = Streams::new(RealizationSeed::from(0));
    let mut h = ChannelMatrix::<Dyn, Dyn>::zeros(2, 3);
    for r in 0..3 {
        let mut player = trace.player(r as u64);
        for s in 0..4 {
            ChannelModel::<Dyn, Dyn>::draw(&mut player, s as u64, &streams, &mut h);
            for (i, j) in (0..2).flat_map(|i| (0..3).map(move |j| (i, j))) {
                assert_eq!(h[(i, j)], known(r, s, i, j), "{what} H[{r}, {s}, {i}, {j}]");
            }
        }
    }
}

/// The files numpy writes are read entry for entry: `np.savez`, `np.savez_compressed`,
/// `np.save`, a Fortran-ordered `np.save`, and big-endian complex128; the hash is Python's
/// `hashlib.sha256` of the file.
#[test]
fn numpys_files_are_read_entry_for_entry() {
    let Some(py) = numpy_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (name, save) in [
        ("savez.npz", "np.savez(p, H=H)"),
        (
            "compressed.npz",
            "np.savez_compressed(p, H=H, other=np.zeros(3))",
        ),
        ("plain.npy", "np.save(p, H)"),
        ("fortran.npy", "np.save(p, np.asfortranarray(H))"),
        ("big_endian.npy", "np.save(p, H.astype('>c16'))"),
    ] {
        let path = dir.path().join(name);
        python(&py, &path, &format!("{KNOWN}\n{save}"));
        let trace = ChannelTrace::read(&path).unwrap();
        assert_known(&trace, name);
        let hash = dir.path().join(format!("{name}.sha256"));
        python(
            &py,
            &path,
            &format!(
                "import hashlib\nopen({:?}, 'w').write(hashlib.sha256(open(p, 'rb').read()).hexdigest())",
                hash.display().to_string()
            ),
        );
        assert_eq!(
            trace.hash(),
            std::fs::read_to_string(&hash).unwrap(),
            "{name}"
        );
    }
    // The Fortran file is what its name says: numpy wrote it column-major.
    let header = std::fs::read(dir.path().join("fortran.npy")).unwrap();
    assert!(String::from_utf8_lossy(&header[..128]).contains("'fortran_order': True"));
}

/// numpy reads what `write_npz` writes: `np.load(p)["H"]` is complex128 of the shape given,
/// every entry the known one (checked in Python against the formula).
#[test]
fn numpy_reads_the_written_trace() {
    let Some(py) = numpy_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("written.npz");
    let mut entries = Vec::new();
    for r in 0..3 {
        for s in 0..4 {
            for i in 0..2 {
                for j in 0..3 {
                    entries.push(known(r, s, i, j));
                }
            }
        }
    }
    write_npz(&path, &entries, [3, 4, 2, 3]).unwrap();
    python(
        &py,
        &path,
        &format!(
            "{KNOWN}\nG = np.load(p)['H']\nassert G.dtype == np.complex128, G.dtype\n\
             assert G.shape == (3, 4, 2, 3), G.shape\nassert G[2, 3, 1, 0] == 32 + 1j\n\
             assert G[1, 2, 0, 2] == 21 - 2j\nassert (G == H).all()"
        ),
    );
}

/// What a user may get wrong with numpy is refused with its reason and the path: a complex64
/// or float64 array (not converted), an archive without `H` (its arrays named), three
/// dimensions, a NaN (its index), an archive cut in half.
#[test]
fn numpys_wrong_files_are_refused_with_their_reason() {
    let Some(py) = numpy_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (name, save, reason) in [
        (
            "c64.npz",
            "np.savez(p, H=H.astype(np.complex64))",
            "dtype complex64",
        ),
        ("f64.npz", "np.savez(p, H=H.real)", "dtype float64"),
        ("f64.npy", "np.save(p, H.real)", "dtype float64"),
        (
            "g.npz",
            "np.savez(p, G=H, X=H)",
            "no array named H (np.savez(path, H=...) writes one); its arrays: G, X",
        ),
        (
            "three.npz",
            "np.savez(p, H=H[0])",
            "is 3-dimensional, shape (4, 2, 3)",
        ),
        (
            "nan.npz",
            "H[1, 2, 0, 1] = complex(np.nan, 0)\nnp.savez(p, H=H)",
            "H[1, 2, 0, 1] = NaN+0i is not finite",
        ),
        (
            "inf.npy",
            "H[2, 0, 1, 2] = complex(0, -np.inf)\nnp.save(p, H)",
            "H[2, 0, 1, 2] = 0-infi is not finite",
        ),
        (
            "half.npz",
            "np.savez(p, H=H)\nb = open(p, 'rb').read()\nopen(p, 'wb').write(b[:len(b) // 2])",
            "cut off",
        ),
        (
            "half.npy",
            "np.save(p, H)\nb = open(p, 'rb').read()\nopen(p, 'wb').write(b[:len(b) // 2])",
            "is cut off",
        ),
    ] {
        let path = dir.path().join(name);
        python(&py, &path, &format!("{KNOWN}\n{save}"));
        let error = ChannelTrace::read(&path).expect_err(name);
        assert_eq!(error.field, "channel.file");
        let text = error.to_string();
        assert!(text.starts_with("channel.file: "), "{text}");
        assert!(text.contains(&path.display().to_string()), "{name}: {text}");
        assert!(text.contains(reason), "{name}: {text:?} lacks {reason:?}");
    }
}
