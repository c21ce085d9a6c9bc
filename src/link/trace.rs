//! Channels from outside (issue 26: channels from outside; SPEC 10): a trace of channel
//! matrices — ray tracing, measurements, a DeepMIMO-like dataset — played back as a
//! [`ChannelModel`].
//!
//! ```text
//! H ∈ ℂ^{R×S×N_F×N_L}, complex128: the array H of an .npz (np.savez), or a plain .npy (np.save)
//! realization r, slot s:   [H_slot]_ij = H[r mod R, s, i, j]   (i: follower antenna, j: leader's)
//! ```
//!
//! Realization `r` of a run plays realization `r mod R` of the trace: a run of more than `R`
//! realizations repeats the trace's, whose channels are then the same, not independent.
//! A trace must hold at least as many slots as the run's horizon ([`ChannelTrace::check`]);
//! more are allowed, and the slots beyond the horizon are unused. The player draws nothing
//! from the realization's streams, so every other draw (plant and receiver noise) is the one
//! it is under any other model. A trace is named by the SHA-256 of its file's bytes
//! ([`ChannelTrace::hash`]), so a result can say which file it was computed from.
//!
//! Reading refuses, with a [`TraceError`] that names the path and the reason, everything
//! that is not a finite complex128 array of four non-empty dimensions: a complex64 or
//! float64 array is refused, not converted. C and Fortran order are both read.

mod npy;

use super::{C64, ChannelMatrix, ChannelModel};
use crate::output::seal::sha256_hex;
use crate::streams::{RealizationSeed, Streams};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, Dyn};
use ndarray::{Array4, ArrayView4, Axis};
use ndarray_npy::NpzWriter;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use thiserror::Error;

/// The largest trace read or written, in bytes: the file's size (checked before reading it)
/// and the size of `H` in memory (16 bytes an entry, checked before allocating it). 2 GiB
/// holds, say, 1000 realizations of 2000 slots of 8×8 channels; reading takes up to about
/// three times the trace's size in memory while the file's bytes and the array coexist.
pub const MAX_TRACE_BYTES: u64 = 2 << 30;

/// The field every [`TraceError`] names: the experiment file's `channel.file`.
const FIELD: &str = "channel.file";

/// A trace refused, or one that cannot be written (issue 26: channels from outside): names
/// the field (always `channel.file`) and, in the message, the path and the reason.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error("{field}: {message}")]
pub struct TraceError {
    /// The offending field: `channel.file`.
    pub field: &'static str,
    /// What is wrong, with the path of the file.
    pub message: String,
}

/// A [`TraceError`] with `message`.
fn refuse(message: String) -> TraceError {
    TraceError {
        field: FIELD,
        message,
    }
}

/// A loaded, validated trace (issue 26: channels from outside): `H` of shape
/// `(R, S, N_F, N_L)`, every entry finite, held in memory and shared by its players, and the
/// SHA-256 of the file it was read from.
#[derive(Clone)]
pub struct ChannelTrace {
    path: PathBuf,
    channels: Arc<Array4<C64>>,
    hash: String,
}

impl ChannelTrace {
    /// Reads and validates the trace at `path` (an `.npz` with an array `H`, or an `.npy`):
    /// refuses a missing, unreadable, cut-off or oversized file (over [`MAX_TRACE_BYTES`]), one
    /// without `H`, of a dtype other than complex128, not 4-dimensional, with an empty
    /// dimension, or with a non-finite entry (its index `(r, s, i, j)` named).
    pub fn read(path: &Path) -> Result<Self, TraceError> {
        let bytes = npy::file_bytes(path)?;
        let hash = sha256_hex(&bytes);
        let channels = npy::parse(path, &bytes)?;
        drop(bytes);
        if let Some(((r, s, i, j), z)) = channels.indexed_iter().find(|(_, z)| !z.is_finite()) {
            return Err(refuse(format!(
                "{}: H[{r}, {s}, {i}, {j}] = {z} is not finite",
                path.display()
            )));
        }
        Ok(Self {
            path: path.to_owned(),
            channels: Arc::new(channels),
            hash,
        })
    }

    /// The shape `[R, S, N_F, N_L]`: realizations, slots, follower and leader antennas.
    pub fn shape(&self) -> [usize; 4] {
        let s = self.channels.shape();
        [s[0], s[1], s[2], s[3]]
    }

    /// The SHA-256 of the file's bytes, lowercase hex: which trace a result was computed from.
    pub fn hash(&self) -> &str {
        &self.hash
    }

    /// The path the trace was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the trace serves a link of `follower_antennas × leader_antennas` over a
    /// horizon of `slots` slots: refuses other antenna counts, and fewer slots than the
    /// horizon; more slots are allowed (those beyond the horizon are unused). A run that
    /// passes this never asks a player for a slot the trace lacks.
    pub fn check(
        &self,
        follower_antennas: usize,
        leader_antennas: usize,
        slots: u64,
    ) -> Result<(), TraceError> {
        let [_, trace_slots, nf, nl] = self.shape();
        let shown = self.path.display();
        if (nf, nl) != (follower_antennas, leader_antennas) {
            return Err(refuse(format!(
                "{shown}: holds {nf}×{nl} channels (N_F × N_L), but the link has \
                 {follower_antennas} follower and {leader_antennas} leader antennas \
                 ({follower_antennas}×{leader_antennas} expected)"
            )));
        }
        if (trace_slots as u64) < slots {
            return Err(refuse(format!(
                "{shown}: holds {trace_slots} slots, but the horizon is {slots} slots \
                 (a trace may have more slots than the horizon, not fewer)"
            )));
        }
        Ok(())
    }

    /// The channel model of the run's realization `realization`: plays the trace's
    /// realization `realization mod R`. Cheap: shares the trace's entries.
    pub fn player(&self, realization: u64) -> TracePlayer {
        let realizations = self.shape()[0] as u64;
        TracePlayer {
            channels: Arc::clone(&self.channels),
            // R ≥ 1 (an empty dimension is refused), and the remainder is below R: a usize.
            realization: (realization % realizations) as usize,
        }
    }
}

/// One realization of a [`ChannelTrace`] as a [`ChannelModel`] (issue 26: channels from
/// outside): slot `s` is `H[r, s]`, row `i` the follower's antenna and column `j` the
/// leader's, as in [`ChannelMatrix`]. Draws nothing from the streams.
#[derive(Clone)]
pub struct TracePlayer {
    channels: Arc<Array4<C64>>,
    realization: usize,
}

/// The path, shape and hash: a trace's entries are too many to print.
impl std::fmt::Debug for ChannelTrace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChannelTrace")
            .field("path", &self.path)
            .field("shape", &self.shape())
            .field("hash", &self.hash)
            .finish()
    }
}

/// The trace's shape and the realization played.
impl std::fmt::Debug for TracePlayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TracePlayer")
            .field("shape", &self.channels.shape())
            .field("realization", &self.realization)
            .finish()
    }
}

impl TracePlayer {
    /// The trace's realization this player plays (`r mod R`).
    pub fn realization(&self) -> usize {
        self.realization
    }
}

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for TracePlayer
where
    DefaultAllocator: Allocator<NF, NL>,
{
    /// Writes `H[r, slot]` into `h`. A slot the trace lacks, or an `h` of other dimensions,
    /// cannot occur after [`ChannelTrace::check`]; should it, `h` is all zeros (no signal
    /// reaches the follower) rather than a panic, and debug builds stop there.
    fn draw(&mut self, slot: u64, _streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        let realization = self.channels.index_axis(Axis(0), self.realization);
        let slot = usize::try_from(slot)
            .ok()
            .filter(|&s| s < realization.shape()[0]);
        let fits = h.shape() == (realization.shape()[1], realization.shape()[2]);
        debug_assert!(
            slot.is_some() && fits,
            "a trace of shape {:?} asked for slot {slot:?} into a {:?} channel",
            self.channels.shape(),
            h.shape()
        );
        match slot {
            Some(s) if fits => {
                for ((i, j), z) in realization.index_axis(Axis(0), s).indexed_iter() {
                    h[(i, j)] = *z;
                }
            }
            _ => h.fill(C64::new(0.0, 0.0)),
        }
    }
}

/// The bytes `H` of `shape` takes (16 an entry), refused when a dimension is empty or the
/// size exceeds [`MAX_TRACE_BYTES`]; `what` begins the message (the path, say).
fn data_bytes(what: &str, shape: [usize; 4]) -> Result<u64, TraceError> {
    let shown = format!("({}, {}, {}, {})", shape[0], shape[1], shape[2], shape[3]);
    if let Some(axis) = shape.iter().position(|&n| n == 0) {
        return Err(refuse(format!(
            "{what} has shape {shown}: no {} (every dimension must be at least 1)",
            npy::AXES[axis]
        )));
    }
    shape
        .iter()
        .try_fold(16u64, |bytes, &n| bytes.checked_mul(n as u64))
        .filter(|&bytes| bytes <= MAX_TRACE_BYTES)
        .ok_or_else(|| {
            refuse(format!(
                "{what} has shape {shown}: more than a trace may have ({MAX_TRACE_BYTES} bytes)"
            ))
        })
}

/// Writes `h`, the entries of `H` of `shape = [R, S, N_F, N_L]` in C order
/// (`h[((r·S + s)·N_F + i)·N_L + j] = H[r, s, i, j]`), as an `.npz` whose array `H` numpy
/// reads (`np.load(path)["H"]`, complex128), so that a trace can be recorded from a built-in
/// model ([`record`]). Atomic: a temporary file in the same folder, renamed into place, so a
/// reader never sees half a file. Refuses what [`ChannelTrace::read`] would refuse: a length
/// that does not match the shape, an empty dimension, an oversized or non-finite trace.
pub fn write_npz(path: &Path, h: &[C64], shape: [usize; 4]) -> Result<(), TraceError> {
    let shown = path.display();
    let what = format!("{shown}: the trace to write");
    data_bytes(&what, shape)?;
    let channels = ArrayView4::from_shape(shape, h).map_err(|_| {
        refuse(format!(
            "{what} has {} entries, but shape {shape:?} needs {}",
            h.len(),
            shape.iter().product::<usize>()
        ))
    })?;
    if let Some(((r, s, i, j), z)) = channels.indexed_iter().find(|(_, z)| !z.is_finite()) {
        return Err(refuse(format!(
            "{what} has H[{r}, {s}, {i}, {j}] = {z}, not finite"
        )));
    }
    let folder = match path.parent() {
        Some(folder) if !folder.as_os_str().is_empty() => folder,
        _ => Path::new("."),
    };
    let failed = |e: &dyn std::fmt::Display| refuse(format!("{shown}: cannot be written: {e}"));
    let mut temporary = tempfile::NamedTempFile::new_in(folder).map_err(|e| failed(&e))?;
    let mut npz = NpzWriter::new(BufWriter::new(temporary.as_file_mut()));
    npz.add_array("H", &channels).map_err(|e| failed(&e))?;
    npz.finish()
        .map_err(|e| failed(&e))?
        .flush()
        .map_err(|e| failed(&e))?;
    temporary.as_file().sync_all().map_err(|e| failed(&e))?;
    temporary.persist(path).map_err(|e| failed(&e.error))?;
    Ok(())
}

/// Records a trace from a model (issue 26: channels from outside): realization `k` is the
/// run of `model()` on `Streams::new(seeds[k])`, every slot `0..slots` of `nf × nl`
/// channels, in the C order of [`write_npz`] (shape `[seeds.len(), slots, nf, nl]`). Every
/// slot is drawn, so only a model whose draws are positioned by slot — the built-in ones —
/// gives the channel it gives in a run, where only transmitting slots are drawn. Refuses a
/// shape [`ChannelTrace::read`] would refuse.
pub fn record<C: ChannelModel<Dyn, Dyn>>(
    mut model: impl FnMut() -> C,
    seeds: &[RealizationSeed],
    slots: u64,
    nf: usize,
    nl: usize,
) -> Result<Vec<C64>, TraceError> {
    let slot_count = usize::try_from(slots).unwrap_or(usize::MAX);
    let bytes = data_bytes("the trace to record", [seeds.len(), slot_count, nf, nl])?;
    let mut entries = Vec::with_capacity((bytes / 16) as usize);
    let mut h = ChannelMatrix::<Dyn, Dyn>::zeros(nf, nl);
    for &seed in seeds {
        let streams = Streams::new(seed);
        let mut model = model();
        model.start(&streams);
        for slot in 0..slots {
            model.draw(slot, &streams, &mut h);
            entries.extend(
                (0..nf)
                    .flat_map(|i| (0..nl).map(move |j| (i, j)))
                    .map(|ij| h[ij]),
            );
        }
    }
    Ok(entries)
}
