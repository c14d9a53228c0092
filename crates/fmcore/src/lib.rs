//! Native core of fmdistance: streaming BVH and AMC parsers and the one-pass
//! FMDistance energy profile (Onuma, Faloutsos, Hodgins, CMU-CS-07-164).
//!
//! Policy (feature sets, weights, normalisation, search) lives in Python; this
//! crate only turns bytes into frames and frames into per-channel energies (and
//! the few facts about the frames that the checks of keyframed files need).

pub mod amc;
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
}

/// A sink that keeps every frame (row-major, frames x channels).
#[derive(Default)]
pub struct Collect {
    pub data: Vec<f64>,
    pub rows: usize,
}

impl FrameSink for Collect {
    fn frame(&mut self, row: &[f64]) {
        self.data.extend_from_slice(row);
        self.rows += 1;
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
}
