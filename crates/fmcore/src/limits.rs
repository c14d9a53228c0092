//! Bounds on what a reader accepts, so that no input can take memory or time without end
//! (the same numbers are in `python/fmdistance/io/_files.py` and `io/_rate.py`).

/// Longest line, in bytes (a frame line of 100,000 joints is about 20 MB).
pub const MAX_LINE_BYTES: usize = 64 << 20;
/// Longest joint or bone name, in bytes (real rigs use a few dozen).
pub const MAX_NAME_BYTES: usize = 1000;
/// Most joints in one BVH skeleton.
pub const MAX_JOINTS: usize = 1_000_000;
/// Largest magnitude of a value (angle, position, offset): beyond it energies could overflow.
pub const MAX_VALUE: f64 = 1e15;
/// A BVH `Frame Time` outside these seconds is refused unless a frame rate is given (100 kHz to 1 frame an hour).
pub const MIN_FRAME_TIME: f64 = 1e-5;
pub const MAX_FRAME_TIME: f64 = 3600.0;

use std::sync::atomic::{AtomicU64, Ordering};

/// Default of [`max_frame_bytes`]: 4 GiB of frames (a 100,000-frame take of 200 channels is 160 MB).
pub const DEFAULT_MAX_FRAME_BYTES: u64 = 4 << 30;
static MAX_FRAME_BYTES: AtomicU64 = AtomicU64::new(DEFAULT_MAX_FRAME_BYTES);

/// Most bytes of frames a reader holds at once ([`crate::Collect`]); beyond it the read stops with
/// [`crate::ErrorKind::TooLarge`] instead of asking for memory without end (a compressed bomb).
pub fn max_frame_bytes() -> u64 {
    MAX_FRAME_BYTES.load(Ordering::Relaxed)
}

/// Sets [`max_frame_bytes`] (for every thread; `fmdistance.io.set_max_array_bytes` from Python).
pub fn set_max_frame_bytes(n: u64) {
    MAX_FRAME_BYTES.store(n.max(8), Ordering::Relaxed);
}
