//! A batch of files profiled in parallel (rayon), each read once for both its SHA-256 and its
//! parse: what `fmdistance index` calls for plain (uncompressed) BVH and AMC files.
use std::collections::HashMap;
use std::io::Read;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Mutex;

use fmcore::profile::{HeadingSpec, ProfileResult, Profiler};
use fmcore::{amc, bvh, Collect, CoreError, FrameSink};
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use crate::{amc_dict, data_dict, header_dict, make_spec, result_dict, to_py, CancelFlag, HeadingArg, RootArg};

/// One file: (path, "bvh" or "amc", rate (BVH: an override or None; AMC: the rate), frames to skip,
/// index of its AMC spec or -1).
type Item = (PathBuf, String, Option<f64>, usize, i64);
/// What the AMC files of one ASF share: (bones, rotation, scale, joints, root chain, heading).
/// The last is the factor that turns its angles into radians (for the glitch steps).
type AmcArg = (Vec<(String, usize)>, Vec<bool>, Vec<f64>, Vec<Vec<(u8, usize)>>, RootArg, HeadingArg, f64);

/// The profiler and, when asked, a copy of every frame it sees (for the glitch detector; the
/// profiler keeps the rotation steps).
struct Tee<'a> {
    prof: &'a mut Profiler,
    keep: Option<&'a mut Collect>,
    skip: usize,
}

/// Per joint, its rotation steps (frames - 1 of them), as the profiler kept them.
type Steps = Vec<Vec<[f64; 3]>>;

impl FrameSink for Tee<'_> {
    #[inline]
    fn frame(&mut self, row: &[f64]) {
        if self.skip > 0 {
            self.skip -= 1;
            return;
        }
        self.prof.frame(row);
        if let Some(c) = self.keep.as_deref_mut() {
            c.frame(row);
        }
    }

    fn refused(&self) -> Option<&str> {
        self.keep.as_deref().and_then(|c| c.refused())
    }
}

enum Parsed {
    Bvh { h: bvh::Header, d: bvh::DataInfo, r: ProfileResult, rate: f64, hop: usize },
    Amc { info: amc::Info, r: ProfileResult, k: usize, hop: usize },
}

/// The hop in frames of a file at `fps`: `hop_s` seconds rounded as Python's `round` does
/// (`fmdistance.subsequence._windows.profile_hop`), at least 1; `hop_s` <= 0: the batch's own `hop`.
fn file_hop(s: &Shared<'_>, fps: f64) -> usize {
    if s.hop_s > 0.0 && fps.is_finite() && fps > 0.0 {
        ((s.hop_s * fps).round_ties_even() as usize).max(1)
    } else {
        s.hop
    }
}

struct Done {
    sha: Option<String>,
    out: Result<(Parsed, Collect, Option<Steps>), CoreError>,
    panic: Option<String>,
}

/// A vector of 3-vectors as its flat values, in place.
fn flat3(v: Vec<[f64; 3]>) -> Vec<f64> {
    let mut v = std::mem::ManuallyDrop::new(v);
    let (ptr, len, cap) = (v.as_mut_ptr(), v.len(), v.capacity());
    // SAFETY: [f64; 3] is three f64 with f64's alignment and no padding, so the allocation holds
    // len * 3 f64 of a capacity of cap * 3, with the layout a Vec<f64> of that capacity frees
    unsafe { Vec::from_raw_parts(ptr.cast::<f64>(), len * 3, cap * 3) }
}

fn hex(d: &[u8]) -> String {
    const H: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(d.len() * 2);
    for b in d {
        s.push(H[(b >> 4) as usize] as char);
        s.push(H[(b & 15) as usize] as char);
    }
    s
}

fn io_err(msg: String) -> CoreError {
    CoreError::Io(std::io::Error::other(msg))
}

struct Shared<'a> {
    amc: &'a [(amc::Layout, AmcArg)],
    curves: bool,
    hop: usize,
    time_base: &'a str,
    /// Seconds between window blocks (> 0: each file's hop in frames is worked out from its rate).
    hop_s: f64,
    keep: bool,
    resolve: Option<&'a PyObject>,
    headings: Mutex<HashMap<u64, HeadingArg>>,
}

fn bvh_heading(s: &Shared<'_>, h: &bvh::Header) -> Result<HeadingArg, CoreError> {
    let Some(f) = s.resolve else { return Ok(None) };
    let fp = h.fingerprint();
    if let Some(hit) = s.headings.lock().unwrap().get(&fp) {
        return Ok(*hit);
    }
    // the caller decides the heading from the header, once per skeleton of the batch
    let got = Python::with_gil(|py| -> PyResult<HeadingArg> {
        let hd = header_dict(py, h)?;
        f.call1(py, (hd,))?.extract::<HeadingArg>(py)
    })
    .map_err(|e| io_err(format!("heading resolver failed: {e}")))?;
    s.headings.lock().unwrap().insert(fp, got);
    Ok(got)
}

fn one(s: &Shared<'_>, item: &Item, cancel: &Option<fmcore::CancelFlag>) -> Done {
    let (path, fmt, rate, skip, amc_ix) = item;
    let cancelled = || cancel.as_ref().is_some_and(|c| c.load(Ordering::Relaxed));
    let interrupted = || CoreError::Io(std::io::Error::new(std::io::ErrorKind::Interrupted, "reading was cancelled"));
    if cancelled() {
        return Done { sha: None, out: Err(interrupted()), panic: None };
    }
    let bytes = match fmcore::files::open_regular(path).and_then(|mut f| {
        let len = f.metadata().map(|m| m.len() as usize + 1).unwrap_or(0);
        let mut v = Vec::new();
        // fallible: a file larger than the memory there is fails alone, without aborting the process
        v.try_reserve_exact(len).map_err(|_| {
            std::io::Error::new(std::io::ErrorKind::OutOfMemory, format!("the file ({} MB) does not fit in memory", len >> 20))
        })?;
        f.read_to_end(&mut v)?;
        Ok(v)
    }) {
        Ok(b) => b,
        Err(e) => return Done { sha: None, out: Err(e), panic: None },
    };
    let sha = Some(hex(&Sha256::digest(&bytes)));
    if cancelled() {
        return Done { sha, out: Err(interrupted()), panic: None };
    }
    fmcore::lines::set_thread_cancel(cancel.clone());
    let run = || -> Result<(Parsed, Collect, Option<Steps>), CoreError> {
        let mut frames = Collect::default();
        if fmt == "bvh" {
            let mut r = fmcore::lines::LineReader::new(&bytes[..]);
            let h = bvh::read_header(&mut r)?;
            if rate.is_none() {
                h.check_frame_time()?; // the file's own rate is used: it must be a sane one
            }
            let fps = rate.unwrap_or_else(|| bvh::fps_from_frame_time(h.frame_time).0);
            let mut spec = h.profile_spec(1.0 / fps, s.curves);
            let hop = file_hop(s, fps);
            spec.hop = hop;
            spec.filter = crate::filter_of(s.time_base).map_err(|e| io_err(e.to_string()))?;
            spec.heading = bvh_heading(s, &h)?.map(|(lateral, up)| HeadingSpec { lateral, up });
            spec.validate().map_err(io_err)?;
            let mut prof = Profiler::new(spec).map_err(io_err)?;
            if s.keep {
                // the declared frame count, within what the bytes can hold (two bytes a value at least)
                let most = bytes.len() / (2 * h.n_channels.max(1));
                let n = usize::try_from(h.frames_declared).unwrap_or(usize::MAX).min(most);
                frames.try_reserve(n.saturating_mul(h.n_channels)); // a hint: frames grow as they come
                prof.keep_steps(n);
            }
            let keep = if s.keep { Some(&mut frames) } else { None };
            let d = bvh::read_data(&mut r, &h, &mut Tee { prof: &mut prof, keep, skip: *skip })?;
            let steps = prof.take_steps();
            Ok((Parsed::Bvh { h, d, r: prof.finish(), rate: fps, hop }, frames, steps))
        } else {
            let (lay, (_, rotation, scale, joints, root, heading, _)) = usize::try_from(*amc_ix)
                .ok()
                .and_then(|i| s.amc.get(i))
                .ok_or_else(|| io_err("an AMC file without its spec".into()))?;
            let fps = rate.ok_or_else(|| io_err("an AMC file without its rate".into()))?;
            let hop = file_hop(s, fps);
            let spec = make_spec(
                rotation.clone(), scale.clone(), joints.clone(), 1.0 / fps, s.curves, root.clone(), hop, *heading, false, s.time_base,
            )
            .map_err(|e| io_err(e.to_string()))?;
            let mut prof = Profiler::new(spec).map_err(io_err)?;
            if s.keep {
                prof.keep_steps(0);
            }
            let keep = if s.keep { Some(&mut frames) } else { None };
            let info = amc::parse(&bytes[..], lay, &mut Tee { prof: &mut prof, keep, skip: *skip })?;
            let steps = prof.take_steps();
            Ok((Parsed::Amc { info, r: prof.finish(), k: rotation.len(), hop }, frames, steps))
        }
    };
    let done = match catch_unwind(AssertUnwindSafe(run)) {
        Ok(out) => Done { sha, out, panic: None },
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Done { sha, out: Err(io_err(String::new())), panic: Some(msg) }
        }
    };
    fmcore::lines::set_thread_cancel(None);
    done
}

/// Profiles a batch of files on `threads` threads (0: all cores), each file read once for its
/// SHA-256 and its parse. Returns one dict per item, in order: `sha256` (None when the file
/// could not be read) and either `error` (the exception a single-file call would raise) or
/// `header` (BVH: as `bvh_header`, with its fingerprint) / `info` (AMC), `data` (BVH data info),
/// `result` (as `profile_bvh`), `rate` and, with `keep_frames`, `frames` (the frames profiled,
/// frames x channels float64) and `steps` (per joint of the spec, its rotation steps: (frames - 1)
/// x 3 float64).
///
/// `resolve(header)` gives a BVH's heading argument from its header, called once per skeleton
/// fingerprint. `cancel` stops the files being read at their next chunk and the rest at once.
/// `hop_s` > 0: each file's window hop is `hop_s` seconds in its own frames (not `hop`), said as
/// its `hop` (so that a caller need not read a BVH's header for its rate first).
#[pyfunction]
#[pyo3(signature = (items, amc_specs=Vec::new(), threads=0, curves=false, hop=0, keep_frames=false, resolve=None, cancel=None, time_base=String::from("seconds"), hop_s=0.0))]
#[allow(clippy::too_many_arguments)]
pub fn profile_files<'py>(
    py: Python<'py>,
    items: Vec<Item>,
    amc_specs: Vec<AmcArg>,
    threads: usize,
    curves: bool,
    hop: usize,
    keep_frames: bool,
    resolve: Option<PyObject>,
    cancel: Option<PyRef<'py, CancelFlag>>,
    time_base: String,
    hop_s: f64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    crate::filter_of(&time_base)?;
    if !hop_s.is_finite() || hop_s < 0.0 {
        return Err(PyValueError::new_err(format!("hop_s must be seconds >= 0, got {hop_s}")));
    }
    for (_, fmt, rate, _, ix) in &items {
        if fmt != "bvh" && fmt != "amc" {
            return Err(PyValueError::new_err(format!("format must be 'bvh' or 'amc', got {fmt:?}")));
        }
        if let Some(f) = rate {
            if !(f.is_finite() && *f > 0.0) {
                return Err(PyValueError::new_err(format!("fps must be positive, got {f}")));
            }
        }
        if fmt == "amc" && (usize::try_from(*ix).map_or(true, |i| i >= amc_specs.len()) || rate.is_none()) {
            return Err(PyValueError::new_err("an AMC item needs its rate and the index of its spec"));
        }
    }
    let amc: Vec<(amc::Layout, AmcArg)> =
        amc_specs.into_iter().map(|a| (amc::Layout { bones: a.0.clone() }, a)).collect();
    let cancel = cancel.map(|c| c.flag.clone());
    let shared = Shared { amc: &amc, curves, hop, time_base: &time_base, hop_s, keep: keep_frames, resolve: resolve.as_ref(), headings: Mutex::new(HashMap::new()) };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("fmdistance-core-{i}"))
        .build()
        .map_err(|e| PyValueError::new_err(format!("cannot start the threads: {e}")))?;
    let done: Vec<Done> =
        py.allow_threads(|| pool.install(|| items.par_iter().map(|it| one(&shared, it, &cancel)).collect()));
    let mut out = Vec::with_capacity(done.len());
    for d in done {
        let o = PyDict::new(py);
        o.set_item("sha256", d.sha)?;
        if let Some(msg) = d.panic {
            let e = pyo3::exceptions::PyRuntimeError::new_err(format!(
                "internal error in the fmdistance native core (please report): {msg}"
            ));
            o.set_item("error", e.into_value(py))?;
            out.push(o);
            continue;
        }
        match d.out {
            Err(e) => o.set_item("error", to_py(e).into_value(py))?,
            Ok((parsed, frames, steps)) => {
                let k = match parsed {
                    Parsed::Bvh { h, d, r, rate, hop } => {
                        let k = h.n_channels;
                        o.set_item("hop", hop)?;
                        o.set_item("header", header_dict(py, &h)?)?;
                        o.set_item("data", data_dict(py, &d)?)?;
                        o.set_item("result", result_dict(py, r, k, curves)?)?;
                        o.set_item("rate", rate)?;
                        k
                    }
                    Parsed::Amc { info, r, k, hop } => {
                        o.set_item("hop", hop)?;
                        o.set_item("info", amc_dict(py, &info)?)?;
                        o.set_item("result", result_dict(py, r, k, curves)?)?;
                        k
                    }
                };
                if keep_frames {
                    o.set_item("frames", frames.data.into_pyarray(py).reshape([frames.rows, k])?)?;
                }
                if let Some(st) = steps {
                    // one array per joint, each the joint's own buffer (no copy)
                    let mut tracks = Vec::with_capacity(st.len());
                    for v in st {
                        let rows = v.len();
                        tracks.push(flat3(v).into_pyarray(py).reshape([rows, 3])?);
                    }
                    o.set_item("steps", tracks)?;
                }
            }
        }
        out.push(o);
    }
    Ok(out)
}

/// The glitch detector's rule 2 (cheap tests) for one skeleton: rotation tracks as indices into
/// the steps' joints with weights, translation joints as a column per axis (-1: none) with weights.
type GlitchSpec = (Vec<usize>, Vec<f64>, Vec<[i64; 3]>, Vec<f64>);

#[inline(always)]
fn median5(a: f64, b: f64, c: f64, d: f64, e: f64) -> f64 {
    // numpy's sorting network in fmdistance.glitch._median5, operation for operation
    let f = a.min(b).max(c.min(d));
    let g = a.max(b).min(c.max(d));
    e.min(f).max(e.max(f).min(g))
}

/// How many steps of one track pass the cheap jump tests (loosened by a relative 1e-6, so that
/// the answer is a superset of the exact rule's whatever the last bits of sin and cos: the first
/// test's threshold is at least 0.01, far above the rounding of a step).
fn cheap_jumps(steps: &[[f64; 3]], weight: f64, min_disp: f64, min_ratio: f64) -> usize {
    let n = steps.len();
    if n == 0 {
        return 0;
    }
    let thr = (min_disp / weight).powi(2);
    let ratio2 = min_ratio * min_ratio;
    // a step is off its window's median by at most the track's range, axis by axis: a track whose
    // ranges cannot reach the threshold holds no jump
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for v in steps {
        for c in 0..3 {
            lo[c] = lo[c].min(v[c]);
            hi[c] = hi[c].max(v[c]);
        }
    }
    let reach: f64 = (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum();
    if reach.is_finite() && reach * (1.0 + 1e-3) + 1e-12 <= thr {
        return 0;
    }
    let test = |s: &[f64; 3], w: [&[f64; 3]; 5]| -> bool {
        let mut r2 = 0.0;
        let mut m2 = 0.0;
        for c in 0..3 {
            let m = median5(w[0][c], w[1][c], w[2][c], w[3][c], w[4][c]);
            let d = s[c] - m;
            r2 += d * d;
            m2 += m * m;
        }
        let loose = r2 * (1.0 + 1e-6) + 1e-12;
        loose > thr && loose > ratio2 * m2
    };
    // the ends: windows padded with the end values
    let clamped = |t: usize| {
        let at = |i: isize| &steps[i.clamp(0, n as isize - 1) as usize];
        let t = t as isize;
        test(&steps[t as usize], [at(t - 2), at(t - 1), at(t), at(t + 1), at(t + 2)])
    };
    let mut count = 0;
    let mut ends: Vec<usize> = (0..n.min(2)).collect();
    ends.extend((n.saturating_sub(2).max(2)..n).filter(|&t| t >= 2));
    for t in ends {
        count += usize::from(clamped(t));
    }
    if count >= 2 {
        return count;
    }
    // the inside: whole windows
    for w in steps.windows(5) {
        if test(&w[2], [&w[0], &w[1], &w[2], &w[3], &w[4]]) {
            count += 1;
            if count >= 2 {
                return count;
            }
        }
    }
    count
}

fn candidates(
    x: &[f64],
    k: usize,
    steps: &[&[f64]],
    start: usize,
    spec: &GlitchSpec,
    min_disp: f64,
    min_ratio: f64,
) -> (Vec<usize>, Vec<usize>, bool) {
    let (rot, rot_w, trans, trans_w) = spec;
    let rows = if k > 0 { x.len() / k } else { 0 };
    let x = &x[(start.min(rows)) * k..];
    let n = rows.saturating_sub(start);
    if x.iter().any(|v| !v.is_finite()) {
        return (Vec::new(), Vec::new(), false);
    }
    let (mut out_r, mut out_t) = (Vec::new(), Vec::new());
    if n < 4 {
        return (out_r, out_t, true);
    }
    // the steps of frames start.. of each track (a step leads from one frame to the next)
    let mut one = vec![[0.0; 3]; n - 1];
    for (ti, &ji) in rot.iter().enumerate() {
        let track = &steps[ji][start.min(rows) * 3..];
        if cheap_jumps(track.as_chunks::<3>().0, rot_w[ti], min_disp, min_ratio) >= 2 {
            out_r.push(ti);
        }
    }
    for (ji, cols) in trans.iter().enumerate() {
        let val = |f: usize, a: usize| usize::try_from(cols[a]).map_or(0.0, |c| x[f * k + c]);
        for f in 1..n {
            one[f - 1] = [val(f, 0) - val(f - 1, 0), val(f, 1) - val(f - 1, 1), val(f, 2) - val(f - 1, 2)];
        }
        if cheap_jumps(&one, trans_w[ji], min_disp, min_ratio) >= 2 {
            out_t.push(ji);
        }
    }
    (out_r, out_t, true)
}

/// Steps as `profile_files` gives them (one (frames - 1) x 3 array per joint) or stacked (joints x
/// (frames - 1) x 3).
#[derive(FromPyObject)]
pub enum StepsArg<'py> {
    Stacked(numpy::PyReadonlyArray3<'py, f64>),
    Tracks(Vec<numpy::PyReadonlyArray2<'py, f64>>),
}

/// The joints of each motion that may hold a glitch: those whose steps pass the cheap tests of
/// `fmdistance.glitch` at least twice (a superset of the exact rule's), on `threads` threads.
/// Items are (frames x channels float64 array, their steps (see [`StepsArg`]), first frame, spec
/// index); answers are (rotation joints, translation joints, finite) with joints as indices into
/// the spec's lists.
#[pyfunction]
#[pyo3(signature = (items, specs, min_displacement, min_ratio, threads=0))]
pub fn glitch_candidates<'py>(
    py: Python<'py>,
    items: Vec<(numpy::PyReadonlyArray2<'py, f64>, StepsArg<'py>, usize, usize)>,
    specs: Vec<GlitchSpec>,
    min_displacement: f64,
    min_ratio: f64,
    threads: usize,
) -> PyResult<Vec<(Vec<usize>, Vec<usize>, bool)>> {
    use numpy::PyUntypedArrayMethods;
    let shape_err = || PyValueError::new_err("steps must be (frames - 1) x 3 per joint");
    let mut views = Vec::with_capacity(items.len());
    for (a, st, start, s) in &items {
        if *s >= specs.len() {
            return Err(PyValueError::new_err("glitch spec index out of range"));
        }
        let k = a.shape()[1];
        let per = a.shape()[0].saturating_sub(1);
        let tracks: Vec<&[f64]> = match st {
            StepsArg::Stacked(st) => {
                if st.shape()[1] != per || st.shape()[2] != 3 {
                    return Err(shape_err());
                }
                let sv = st.as_slice().map_err(|_| PyValueError::new_err("steps must be C-contiguous"))?;
                (0..st.shape()[0]).map(|j| &sv[j * per * 3..(j + 1) * per * 3]).collect()
            }
            StepsArg::Tracks(ts) => {
                let mut v = Vec::with_capacity(ts.len());
                for t in ts {
                    if t.shape()[0] != per || t.shape()[1] != 3 {
                        return Err(shape_err());
                    }
                    v.push(t.as_slice().map_err(|_| PyValueError::new_err("steps must be C-contiguous"))?);
                }
                v
            }
        };
        if specs[*s].0.iter().any(|&j| j >= tracks.len()) {
            return Err(PyValueError::new_err("a rotation track beyond the steps' joints"));
        }
        let x = a.as_slice().map_err(|_| PyValueError::new_err("frames must be C-contiguous"))?;
        views.push((x, k, tracks, *start, *s));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyValueError::new_err(format!("cannot start the threads: {e}")))?;
    let specs = &specs;
    Ok(py.allow_threads(|| {
        pool.install(|| {
            views
                .par_iter()
                .map(|(x, k, st, start, s)| candidates(x, *k, st, *start, &specs[*s], min_displacement, min_ratio))
                .collect()
        })
    }))
}

/// What the exact glitch rule needs of a skeleton: per rotation track its Euler factors (axis,
/// column) in rotation order and weight; per translation joint a column per axis (-1: none) and
/// weight; the factor that turns angles into radians.
type GlitchRig = (Vec<Vec<(usize, usize)>>, Vec<f64>, Vec<[i64; 3]>, Vec<f64>, f64);

#[inline(always)]
fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    // fmdistance._glitch_geometry._qmul, term for term
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn median_of(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    let n = s.len();
    let (_, &mut hi, _) = s.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        return hi;
    }
    let lo = s[..n / 2].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo + hi) / 2.0
}

/// One track's jump steps after every test of `fmdistance.glitch._jumps` (cheap, robust z), with
/// the residual and z of each step; None when fewer than two steps pass.
#[allow(clippy::type_complexity)]
fn track_jumps(step: &[[f64; 3]], weight: f64, p: &GlitchParams) -> Option<(Vec<usize>, Vec<f64>, Vec<f64>, Vec<[f64; 3]>)> {
    let n = step.len();
    if n == 0 {
        return None;
    }
    let at = |i: isize| step[i.clamp(0, n as isize - 1) as usize];
    let thr = (p.min_disp / weight).powi(2);
    let ratio2 = p.min_ratio * p.min_ratio;
    let mut r2 = Vec::with_capacity(n);
    let mut smooth = Vec::with_capacity(n);
    let mut cheap = Vec::with_capacity(n);
    for t in 0..n as isize {
        let w = [at(t - 2), at(t - 1), at(t), at(t + 1), at(t + 2)];
        let m: [f64; 3] = std::array::from_fn(|c| median5(w[0][c], w[1][c], w[2][c], w[3][c], w[4][c]));
        let s = step[t as usize];
        let d: [f64; 3] = std::array::from_fn(|c| s[c] - m[c]);
        let v = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let mm = m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
        cheap.push(v > thr && v > ratio2 * mm);
        r2.push(v);
        smooth.push(m);
    }
    if cheap.iter().filter(|&&c| c).count() < 2 {
        return None;
    }
    let r: Vec<f64> = r2.iter().map(|v| v.sqrt()).collect();
    let med = median_of(&r);
    let dev: Vec<f64> = r.iter().map(|v| (v - med).abs()).collect();
    let mad = 1.4826 * median_of(&dev);
    let scale = if mad > 0.0 { mad } else { 1.2533 * (dev.iter().sum::<f64>() / n as f64) };
    let z: Vec<f64> = r
        .iter()
        .map(|&v| if scale > 0.0 { (v - med) / scale } else if v > med { f64::INFINITY } else { 0.0 })
        .collect();
    let s: Vec<usize> = (0..n).filter(|&t| cheap[t] && z[t] > p.min_z).collect();
    if s.len() < 2 {
        return None;
    }
    let sm = s.iter().map(|&t| smooth[t]).collect();
    Some((s.clone(), s.iter().map(|&t| r[t]).collect(), s.iter().map(|&t| z[t]).collect(), sm))
}

struct GlitchParams {
    min_disp: f64,
    min_z: f64,
    min_ratio: f64,
    tolerance: f64,
    gap: usize,
}

/// `fmdistance.glitch._pairs`: index pairs into the jump steps `s` that form glitches.
fn glitch_pairs(s: &[usize], r: &[f64], smooth: &[[f64; 3]], track: &dyn Fn(usize) -> [f64; 4], rotation: bool, p: &GlitchParams) -> Vec<(usize, usize)> {
    let undone = |i: usize, j: usize| -> bool {
        let (before, after, span) = (track(s[i]), track(s[j] + 1), (s[j] - s[i] + 1) as f64);
        let v: [f64; 3] = std::array::from_fn(|c| (smooth[i][c] + smooth[j][c]) * (span / 2.0));
        let miss = if rotation {
            let ang = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let k = if ang > 1e-12 { (ang / 2.0).sin() / ang } else { 0.5 };
            let e = qmul(before, [(ang / 2.0).cos(), v[0] * k, v[1] * k, v[2] * k]);
            let d = qmul([e[0], -e[1], -e[2], -e[3]], after);
            2.0 * (d[1] * d[1] + d[2] * d[2] + d[3] * d[3]).sqrt()
        } else {
            let d: [f64; 3] = std::array::from_fn(|c| after[c] - before[c] - v[c]);
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        miss <= p.tolerance * r[i].min(r[j])
    };
    let n = s.len();
    let mut paired = vec![false; n];
    let mut out = Vec::new();
    for i in 0..n {
        if paired[i] {
            continue;
        }
        for j in i + 1..n {
            if s[j] - s[i] > p.gap {
                break;
            }
            if !paired[j] && undone(i, j) {
                paired[i] = true;
                paired[j] = true;
                out.push((i, j));
                break;
            }
        }
    }
    if rotation {
        let large = 2.0 * (45f64.to_radians() / 2.0).sin();
        for i in 0..n {
            if paired[i] || r[i] < large {
                continue;
            }
            if i + 1 < n && s[i + 1] - s[i] <= p.gap {
                out.push((i, i + 1));
            } else if i > 0 && s[i] - s[i - 1] <= p.gap {
                out.push((i - 1, i));
            }
        }
    }
    out
}

/// The exact rule of `fmdistance.glitch.find_glitches` (default parameters but `min_displacement`,
/// `min_z`, `min_ratio`, `max_gap` in frames, `tolerance` given) on the candidate tracks of one
/// motion: (glitch frames, events, score).
fn glitch_take(x: &[f64], k: usize, start: usize, rig: &GlitchRig, rot_c: &[usize], trans_c: &[usize], p: &GlitchParams) -> (usize, usize, f64) {
    let (factors, rot_w, trans, trans_w, to_rad) = rig;
    let rows = if k > 0 { x.len() / k } else { 0 };
    let x = &x[start.min(rows) * k..];
    let n = rows.saturating_sub(start);
    let mut strength = vec![0.0f64; n];
    let mut found: Vec<(usize, usize)> = Vec::new();
    if n >= 4 {
        let half = to_rad / 2.0;
        for &ti in rot_c {
            let Some(fs) = factors.get(ti) else { continue };
            let q: Vec<[f64; 4]> = (0..n)
                .map(|f| {
                    let mut q: Option<[f64; 4]> = None;
                    for &(axis, col) in fs {
                        let h = x[f * k + col] * half;
                        let (sn, c) = (h.sin(), h.cos());
                        let mut hq = [c, sn * 0.0, sn * 0.0, sn * 0.0];
                        hq[1 + axis] = sn * 1.0;
                        q = Some(match q {
                            None => hq,
                            Some(a) => qmul(a, hq),
                        });
                    }
                    q.unwrap_or([1.0, 0.0, 0.0, 0.0])
                })
                .collect();
            let step: Vec<[f64; 3]> = q
                .windows(2)
                .map(|w| {
                    let (a, b) = (w[0], w[1]);
                    let dw = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
                    let sign = if dw < 0.0 { -2.0 } else { 2.0 };
                    [
                        (a[0] * b[1] - a[1] * b[0] - a[2] * b[3] + a[3] * b[2]) * sign,
                        (a[0] * b[2] + a[1] * b[3] - a[2] * b[0] - a[3] * b[1]) * sign,
                        (a[0] * b[3] - a[1] * b[2] + a[2] * b[1] - a[3] * b[0]) * sign,
                    ]
                })
                .collect();
            let w = rot_w[ti];
            if let Some((s, r, _z, sm)) = track_jumps(&step, w, p) {
                let track = |f: usize| q[f];
                for (i, j) in glitch_pairs(&s, &r, &sm, &track, true, p) {
                    mark(&mut strength, &mut found, s[i] + 1, s[j], r[i].min(r[j]) * w);
                }
            }
        }
        for &ji in trans_c {
            let Some(cols) = trans.get(ji) else { continue };
            let val = |f: usize, a: usize| usize::try_from(cols[a]).map_or(0.0, |c| x[f * k + c]);
            let pos = |f: usize| [val(f, 0), val(f, 1), val(f, 2), 0.0];
            let step: Vec<[f64; 3]> =
                (1..n).map(|f| [val(f, 0) - val(f - 1, 0), val(f, 1) - val(f - 1, 1), val(f, 2) - val(f - 1, 2)]).collect();
            let w = trans_w[ji];
            if let Some((s, r, _z, sm)) = track_jumps(&step, w, p) {
                for (i, j) in glitch_pairs(&s, &r, &sm, &pos, false, p) {
                    mark(&mut strength, &mut found, s[i] + 1, s[j], r[i].min(r[j]) * w);
                }
            }
        }
    }
    // events: the glitches' frame spans, merged where they touch or overlap (fmdistance.glitch._events)
    found.sort_unstable();
    let mut events = 0;
    let mut end: i64 = -2;
    for &(a, b) in &found {
        if events > 0 && a as i64 <= end + 1 {
            end = end.max(b as i64);
        } else {
            events += 1;
            end = b as i64;
        }
    }
    let frames = strength.iter().filter(|&&v| v > 0.0).count();
    (frames, events, (numpy_sum(&strength) / p.min_disp).ln_1p())
}

/// `numpy.sum` of a contiguous float64 vector, addition for addition: numpy's pairwise sum (blocks
/// of 8 partial sums up to 128 values, halves above).
fn numpy_sum(a: &[f64]) -> f64 {
    fn pairwise(a: &[f64]) -> f64 {
        let n = a.len();
        if n < 8 {
            let mut res = 0.0;
            for v in a {
                res += v;
            }
            res
        } else if n <= 128 {
            let mut r = [0.0; 8];
            r.copy_from_slice(&a[..8]);
            let mut i = 8;
            while i < n - n % 8 {
                for j in 0..8 {
                    r[j] += a[i + j];
                }
                i += 8;
            }
            let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
            for v in &a[i..] {
                res += v;
            }
            res
        } else {
            let mut n2 = n / 2;
            n2 -= n2 % 8;
            pairwise(&a[..n2]) + pairwise(&a[n2..])
        }
    }
    pairwise(a)
}

fn mark(strength: &mut [f64], found: &mut Vec<(usize, usize)>, a: usize, b: usize, d: f64) {
    let last = b.min(strength.len().saturating_sub(1));
    for v in &mut strength[a..=last] {
        *v = v.max(d);
    }
    found.push((a, b));
}

/// The glitch columns (frames, events, score) of `fmdistance.glitch.find_glitches` with the given
/// rule on each motion's candidate tracks (from [`glitch_candidates`]), on `threads` threads. Items
/// are (frames x channels float64, first frame, rig index, rotation tracks, translation joints, gap
/// in frames); rigs as [`GlitchRig`]; params (min displacement, min z, min ratio, tolerance).
#[pyfunction]
#[pyo3(signature = (items, rigs, params, threads=0))]
pub fn glitch_columns<'py>(
    py: Python<'py>,
    items: Vec<(numpy::PyReadonlyArray2<'py, f64>, usize, usize, Vec<usize>, Vec<usize>, usize)>,
    rigs: Vec<GlitchRig>,
    params: (f64, f64, f64, f64),
    threads: usize,
) -> PyResult<Vec<(usize, usize, f64)>> {
    use numpy::PyUntypedArrayMethods;
    let mut views = Vec::with_capacity(items.len());
    for (a, start, rig, rot, trans, gap) in &items {
        let r = rigs.get(*rig).ok_or_else(|| PyValueError::new_err("glitch rig index out of range"))?;
        let k = a.shape()[1];
        if r.0.iter().flatten().any(|&(ax, c)| ax > 2 || c >= k) || r.2.iter().flatten().any(|&c| c >= k as i64) {
            return Err(PyValueError::new_err("a glitch track beyond the frames' channels"));
        }
        if rot.iter().any(|&t| t >= r.0.len() || t >= r.1.len()) || trans.iter().any(|&t| t >= r.2.len() || t >= r.3.len()) {
            return Err(PyValueError::new_err("a candidate track beyond the rig's tracks"));
        }
        let x = a.as_slice().map_err(|_| PyValueError::new_err("frames must be C-contiguous"))?;
        views.push((x, k, *start, r, rot.as_slice(), trans.as_slice(), (*gap).max(1)));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyValueError::new_err(format!("cannot start the threads: {e}")))?;
    let (min_disp, min_z, min_ratio, tolerance) = params;
    Ok(py.allow_threads(|| {
        pool.install(|| {
            views
                .par_iter()
                .map(|&(x, k, start, rig, rot, trans, gap)| {
                    let p = GlitchParams { min_disp, min_z, min_ratio, tolerance, gap };
                    glitch_take(x, k, start, rig, rot, trans, &p)
                })
                .collect()
        })
    }))
}
