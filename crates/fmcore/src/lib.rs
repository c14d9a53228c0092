//! Native core of fmdistance: streaming BVH and AMC parsers and the one-pass
//! FMDistance energy profile (Onuma, Faloutsos, Hodgins, CMU-CS-07-164).
//!
//! Policy (feature sets, weights, normalisation, search) lives in Python; this
//! crate only turns bytes into frames and frames into per-channel energies (and
//! the few facts about the frames that the checks of keyframed files need).

pub mod amc;
pub mod bindpose;
pub mod bvh;
pub mod error;
pub mod files;
pub mod frames;
pub mod limits;
pub mod lines;
pub mod num;
pub mod profile;
pub mod quat;
pub mod rig;

pub use error::{CoreError, ErrorKind, ParseError};
pub use lines::CancelFlag;

/// Receives parsed frames one at a time, so a parser never needs to hold a file.
pub trait FrameSink {
    fn frame(&mut self, row: &[f64]);
    /// Why the sink takes no more frames (over its memory limit), if so: the parser stops with it.
    fn refused(&self) -> Option<&str> {
        None
    }
}

/// A sink that keeps every frame (row-major, frames x channels), up to
/// [`limits::max_frame_bytes`]: growth is bounded and fallible (`try_reserve`), so a file
/// that holds more frames than memory allows is an error, never an abort.
#[derive(Default)]
pub struct Collect {
    pub data: Vec<f64>,
    pub rows: usize,
    refused: Option<String>,
    limit: Option<u64>,
}

impl Collect {
    /// A sink with its own limit (bytes) instead of [`limits::max_frame_bytes`].
    pub fn with_limit(bytes: u64) -> Self {
        Collect { limit: Some(bytes), ..Default::default() }
    }

    fn limit(&self) -> u64 {
        self.limit.unwrap_or_else(limits::max_frame_bytes)
    }

    /// Reserves room for `values` more values now (a declared frame count), within the limit;
    /// false (nothing reserved) when the limit or the allocator refuses.
    pub fn try_reserve(&mut self, values: usize) -> bool {
        let most = (self.limit() / 8) as usize;
        values <= most.saturating_sub(self.data.len()) && self.data.try_reserve_exact(values).is_ok()
    }
}

impl FrameSink for Collect {
    fn frame(&mut self, row: &[f64]) {
        if self.refused.is_some() {
            return;
        }
        let need = self.data.len() + row.len();
        if need > self.data.capacity() {
            let limit = self.limit();
            let most = (limit / 8) as usize;
            if need > most {
                self.refused = Some(format!(
                    "the frames take more than {} MiB (frame {} of {} channels; the limit is set by \
                     FMDISTANCE_MAX_ARRAY_MB or fmdistance.io.set_max_array_bytes)",
                    limit >> 20,
                    self.rows + 1,
                    row.len()
                ));
                return;
            }
            let want = need.max(self.data.capacity().saturating_mul(2)).max(1024).min(most);
            if self.data.try_reserve_exact(want - self.data.len()).is_err() {
                self.refused = Some(format!(
                    "out of memory holding the frames ({} MiB at frame {})",
                    (want * 8) >> 20,
                    self.rows + 1
                ));
                return;
            }
        }
        self.data.extend_from_slice(row);
        self.rows += 1;
    }

    fn refused(&self) -> Option<&str> {
        self.refused.as_deref()
    }
}

/// Drops the first `skip` frames before passing the rest on.
pub struct Skip<'a, S: FrameSink> {
    pub inner: &'a mut S,
    pub skip: usize,
}

impl<S: FrameSink> FrameSink for Skip<'_, S> {
    fn frame(&mut self, row: &[f64]) {
        if self.skip > 0 {
            self.skip -= 1;
        } else {
            self.inner.frame(row);
        }
    }

    fn refused(&self) -> Option<&str> {
        self.inner.refused()
    }
}
