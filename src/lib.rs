//! PyO3 bindings of `fmcore`: a few functions that read or profile a file or an array.
//! Errors in the bytes of a file raise `CoreParseError(kind, message, line, column)`;
//! the Python layer turns them into `fmdistance.errors` classes with the path.
mod batch;

use std::fs::File;
use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use fmcore::profile::{ChainJoint, ChannelSpec, Filter, HeadingSpec, JointSpec, ProfileResult, ProfileSpec, Profiler, EXTRA};
use fmcore::frames::FrameFacts;
use fmcore::{amc, bvh, Collect, CoreError, FrameSink, Skip};
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

create_exception!(_core, CoreParseError, PyException, "A problem in a file's bytes: args are (kind, message, line, column).");

fn to_py(e: CoreError) -> PyErr {
    match e {
        CoreError::Io(e) => {
            // an exception raised by a Python file object (a gzip stream, say) goes back as it was
            if e.get_ref().is_some_and(|r| r.is::<PyReadError>()) {
                if let Some(Ok(b)) = e.into_inner().map(|b| b.downcast::<PyReadError>()) {
                    return b.0;
                }
                return PyRuntimeError::new_err("internal error in the fmdistance native core: lost a read error");
            }
            PyErr::from(e)
        }
        CoreError::Parse(p) => CoreParseError::new_err((p.kind.name(), p.message, p.line, p.column)),
    }
}

/// An exception from a Python file object's `read`, carried through `std::io::Error`.
#[derive(Debug)]
struct PyReadError(PyErr);

impl std::fmt::Display for PyReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::error::Error for PyReadError {}

/// A Python binary file object (anything with `read(n)` returning bytes) as a `Read`: how a
/// parser streams a decompressed file (gzip, bz2, xz, a zip member) with no copy on disk.
struct PyReader {
    obj: Py<PyAny>,
}

impl Read for PyReader {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        Python::with_gil(|py| {
            let got = self.obj.bind(py).call_method1("read", (buf.len(),)).map_err(|e| std::io::Error::other(PyReadError(e)))?;
            let bytes = got.downcast::<PyBytes>().map_err(|_| std::io::Error::other("a file object's read() returned no bytes"))?;
            let b = bytes.as_bytes();
            if b.len() > buf.len() {
                return Err(std::io::Error::other("a file object's read(n) returned more than n bytes"));
            }
            buf[..b.len()].copy_from_slice(b);
            Ok(b.len())
        })
    }
}

/// Where a parser reads from: a path, or a Python binary file object.
enum Src {
    Path(PathBuf),
    Stream(Py<PyAny>),
}

impl<'py> FromPyObject<'py> for Src {
    fn extract_bound(ob: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(p) = ob.extract::<PathBuf>() {
            return Ok(Src::Path(p));
        }
        if ob.hasattr("read")? {
            return Ok(Src::Stream(ob.clone().unbind()));
        }
        Err(PyTypeError::new_err("expected a path or a binary file object"))
    }
}

enum SrcReader {
    File(File),
    Py(PyReader),
}

impl Read for SrcReader {
    #[inline]
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        match self {
            SrcReader::File(f) => f.read(buf),
            SrcReader::Py(r) => r.read(buf),
        }
    }
}

impl Src {
    fn open(self) -> Result<SrcReader, CoreError> {
        match self {
            Src::Path(p) => Ok(SrcReader::File(open(&p)?)),
            Src::Stream(obj) => Ok(SrcReader::Py(PyReader { obj })),
        }
    }
}

/// Runs `f` without the GIL and turns a panic into a Python error instead of an abort.
fn guarded<T: Send, F: FnOnce() -> Result<T, CoreError> + Send>(py: Python<'_>, f: F) -> PyResult<T> {
    match py.allow_threads(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(to_py(e)),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(PyRuntimeError::new_err(format!("internal error in the fmdistance native core (please report): {msg}")))
        }
    }
}

/// Regular files only: a FIFO or a device is refused before any byte is read.
fn open(path: &PathBuf) -> Result<File, CoreError> {
    fmcore::files::open_regular(path)
}

/// A flag that stops the native readers watching it (see `set_thread_cancel`) at their next chunk.
#[pyclass(module = "fmdistance._core")]
struct CancelFlag {
    flag: Arc<AtomicBool>,
}

#[pymethods]
impl CancelFlag {
    #[new]
    fn new() -> Self {
        CancelFlag { flag: Arc::new(AtomicBool::new(false)) }
    }

    /// Makes the readers that watch this flag stop (with an InterruptedError).
    fn set(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }

    fn is_set(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }
}

/// The flag the readers started on this thread from now on watch (None: none).
#[pyfunction]
#[pyo3(signature = (flag=None))]
fn set_thread_cancel(flag: Option<PyRef<'_, CancelFlag>>) {
    fmcore::lines::set_thread_cancel(flag.map(|f| f.flag.clone()));
}

fn header_dict<'py>(py: Python<'py>, h: &bvh::Header) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let joints = PyList::empty(py);
    for j in &h.joints {
        let jd = PyDict::new(py);
        jd.set_item("name", &j.name)?;
        jd.set_item("parent", j.parent)?;
        jd.set_item("offset", j.offset.to_vec())?;
        jd.set_item("channels", j.channels.iter().map(|c| c.name()).collect::<Vec<_>>())?;
        jd.set_item("end_sites", j.end_sites.iter().map(|e| e.to_vec()).collect::<Vec<_>>())?;
        jd.set_item("line", j.line)?;
        joints.append(jd)?;
    }
    d.set_item("joints", joints)?;
    d.set_item("n_channels", h.n_channels)?;
    d.set_item("frames_declared", h.frames_declared)?;
    d.set_item("frames_line", h.frames_line)?;
    d.set_item("frame_time", h.frame_time)?;
    d.set_item("frame_time_text", &h.frame_time_text)?;
    d.set_item("header_lines", h.header_lines)?;
    d.set_item("frame_time_column", h.frame_time_column)?;
    d.set_item("fingerprint", h.fingerprint())?;
    Ok(d)
}

fn data_dict<'py>(py: Python<'py>, d: &bvh::DataInfo) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("frames", d.frames)?;
    out.set_item("last_line", d.last_line)?;
    out.set_item("warnings", d.warnings.clone())?;
    Ok(out)
}

fn amc_dict<'py>(py: Python<'py>, i: &amc::Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("fully_specified", i.fully_specified)?;
    d.set_item("degrees", i.degrees)?;
    d.set_item("first_frame", i.first_frame)?;
    d.set_item("frames", i.frames)?;
    d.set_item("last_line", i.last_line)?;
    d.set_item("keywords", i.keywords.clone())?;
    Ok(d)
}

fn result_dict<'py>(py: Python<'py>, r: ProfileResult, k: usize, curves: bool) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let kk = k + EXTRA;
    let nj = r.mean_rotation.len() / 9;
    d.set_item("n_frames", r.n_frames)?;
    d.set_item("n_velocities", r.n_velocities)?;
    d.set_item("window", r.window)?;
    d.set_item("euler", r.euler.into_pyarray(py))?;
    d.set_item("quaternion", r.quat.into_pyarray(py))?;
    d.set_item("mean", r.mean.into_pyarray(py))?;
    d.set_item("root_energy", r.root_energy.into_pyarray(py))?;
    d.set_item("root_mean", r.root_mean.into_pyarray(py))?;
    d.set_item("mean_rotation", r.mean_rotation.into_pyarray(py).reshape([nj, 9])?)?;
    facts_into(py, &d, r.frames)?;
    if curves {
        // K channel columns, and the root's world position apart
        let rows = r.n_velocities as usize;
        let split = |all: &[f64]| -> (Vec<f64>, Vec<f64>) {
            let mut ch = Vec::with_capacity(rows * k);
            let mut root = Vec::with_capacity(rows * 3);
            for row in all.chunks_exact(kk) {
                ch.extend_from_slice(&row[..k]);
                root.extend_from_slice(&row[k..]);
            }
            (ch, root)
        };
        let (ce, cr) = split(&r.curves_euler);
        let (cq, _) = split(&r.curves_quat);
        d.set_item("curves_euler", ce.into_pyarray(py).reshape([rows, k])?)?;
        d.set_item("curves_quaternion", cq.into_pyarray(py).reshape([rows, k])?)?;
        d.set_item("curves_root", cr.into_pyarray(py).reshape([rows, EXTRA])?)?;
    }
    let hv = r.head_euler.len() / kk;
    let hf = r.head_values.len() / kk;
    d.set_item("tail_euler", r.tail_euler.into_pyarray(py))?;
    d.set_item("tail_quaternion", r.tail_quat.into_pyarray(py))?;
    d.set_item("tail_mean", r.tail_mean.into_pyarray(py))?;
    d.set_item("tail_rotation", r.tail_rotation.into_pyarray(py).reshape([nj, 9])?)?;
    d.set_item("head_euler", r.head_euler.into_pyarray(py).reshape([hv, kk])?)?;
    d.set_item("head_quaternion", r.head_quat.into_pyarray(py).reshape([hv, kk])?)?;
    d.set_item("head_values", r.head_values.into_pyarray(py).reshape([hf, kk])?)?;
    d.set_item("head_unwrap", r.head_unwrap.into_pyarray(py).reshape([hf, kk])?)?;
    d.set_item("head_rotation", r.head_rotation.into_pyarray(py).reshape([hf, nj, 9])?)?;
    d.set_item("pose_change_head", r.pose_change_head.into_pyarray(py))?;
    d.set_item("pose_change_hist", r.pose_change_hist.into_pyarray(py))?;
    d.set_item("pose_change_zero", r.pose_change_zero)?;
    if !r.tail_vel_stats.is_empty() {
        let (wv, wf) = (r.tail_vel_stats.len(), r.tail_frame_stats.len());
        let (hv, hf) = (r.head_vel_stats.len() / wv, r.head_frame_stats.len() / wf);
        d.set_item("tail_vel_stats", r.tail_vel_stats.into_pyarray(py))?;
        d.set_item("head_vel_stats", r.head_vel_stats.into_pyarray(py).reshape([hv, wv])?)?;
        d.set_item("tail_frame_stats", r.tail_frame_stats.into_pyarray(py))?;
        d.set_item("head_frame_stats", r.head_frame_stats.into_pyarray(py).reshape([hf, wf])?)?;
    }
    if !r.window_euler.is_empty() {
        let rows = r.window_euler.len() / kk;
        let cols = |all: &[f64], from: usize, to: usize| -> Vec<f64> {
            all.chunks_exact(kk).flat_map(|row| row[from..to].iter().copied()).collect()
        };
        d.set_item("window_euler", cols(&r.window_euler, 0, k).into_pyarray(py).reshape([rows, k])?)?;
        d.set_item("window_quaternion", cols(&r.window_quat, 0, k).into_pyarray(py).reshape([rows, k])?)?;
        d.set_item("window_root", cols(&r.window_euler, k, kk).into_pyarray(py).reshape([rows, EXTRA])?)?;
    }
    Ok(d)
}

/// A root chain from Python: [(offset xyz, translation column per axis or -1, [(axis, column), ...]), ...].
type RootArg = Vec<([f64; 3], [i64; 3], Vec<(u8, usize)>)>;
/// The heading from Python: (lateral axis in the body root's frame, up axis 0-2).
type HeadingArg = Option<([f64; 3], u8)>;

fn root_chain_spec(root: RootArg) -> Vec<ChainJoint> {
    root.into_iter()
        .map(|(offset, trans, rot)| ChainJoint { offset, trans: trans.map(|c| usize::try_from(c).ok()), rot })
        .collect()
}

fn facts_into(py: Python<'_>, d: &Bound<'_, PyDict>, f: FrameFacts) -> PyResult<()> {
    d.set_item("mean_step", f.mean_step.into_pyarray(py))?;
    d.set_item("hold_counts", f.holds.counts)?;
    d.set_item("hold_long_frames", f.holds.long_frames)?;
    d.set_item("hold_longest", f.holds.longest)?;
    Ok(())
}

/// The profile filter a `time_base` names: `"seconds"` (the default) or `"paper"`.
pub(crate) fn filter_of(time_base: &str) -> PyResult<Filter> {
    match time_base {
        "seconds" => Ok(Filter::seconds()),
        "paper" => Ok(Filter::Paper),
        other => Err(PyValueError::new_err(format!("time_base must be 'seconds' or 'paper', got {other:?}"))),
    }
}

#[allow(clippy::too_many_arguments)]
fn make_spec(
    rotation: Vec<bool>,
    scale: Vec<f64>,
    joints: Vec<Vec<(u8, usize)>>,
    dt: f64,
    curves: bool,
    root: RootArg,
    hop: usize,
    heading: HeadingArg,
    quat_input: bool,
    time_base: &str,
) -> PyResult<ProfileSpec> {
    if rotation.len() != scale.len() {
        return Err(PyValueError::new_err("rotation and scale must have one entry per channel"));
    }
    let spec = ProfileSpec {
        channels: rotation.into_iter().zip(scale).map(|(rotation, scale)| ChannelSpec { rotation, scale }).collect(),
        joints: joints.into_iter().map(|axes| JointSpec { axes }).collect(),
        dt,
        curves,
        root: root_chain_spec(root),
        hop,
        heading: heading.map(|(lateral, up)| HeadingSpec { lateral, up }),
        quat_input,
        filter: filter_of(time_base)?,
    };
    spec.validate().map_err(PyValueError::new_err)?;
    Ok(spec)
}

/// Sets (and returns) the most bytes of frames a reader holds (`n` None: only returns it).
#[pyfunction]
#[pyo3(signature = (n=None))]
fn max_frame_bytes(n: Option<u64>) -> u64 {
    if let Some(n) = n {
        fmcore::limits::set_max_frame_bytes(n);
    }
    fmcore::limits::max_frame_bytes()
}

/// The smoothing kernel of a `time_base` at frame period `dt`, oldest frame first (M weights:
/// velocity `j` comes from frames `j ..= j + M`).
#[pyfunction]
#[pyo3(signature = (dt, time_base=String::from("seconds")))]
fn smoothing_kernel(dt: f64, time_base: String) -> PyResult<Vec<f64>> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(PyValueError::new_err(format!("frame period must be positive and finite, got {dt}")));
    }
    Ok(fmcore::profile::smoothing_kernel(filter_of(&time_base)?, dt))
}

/// r of the seconds filter's canonical grid at frame period `dt` (every r-th frame).
#[pyfunction]
fn grid_step(dt: f64) -> PyResult<usize> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(PyValueError::new_err(format!("frame period must be positive and finite, got {dt}")));
    }
    Ok(fmcore::profile::grid_step(dt))
}

/// Reads a BVH header only (stops at the `Frame Time:` line).
#[pyfunction]
fn bvh_header(py: Python<'_>, path: Src) -> PyResult<Bound<'_, PyDict>> {
    let h = guarded(py, || {
        let mut r = fmcore::lines::LineReader::new(path.open()?);
        bvh::read_header(&mut r)
    })?;
    header_dict(py, &h)
}

fn read_bvh_from<R: Read + Send>(py: Python<'_>, src: R) -> PyResult<(Bound<'_, PyDict>, PyObject, Bound<'_, PyDict>)> {
    let (h, d, sink) = guarded(py, || {
        let mut sink = Collect::default();
        let (h, d) = bvh::parse(src, &mut sink)?;
        Ok((h, d, sink))
    })?;
    let k = h.n_channels;
    let arr = sink.data.into_pyarray(py).reshape([sink.rows, k])?;
    Ok((header_dict(py, &h)?, arr.into_any().unbind(), data_dict(py, &d)?))
}

/// Reads a whole BVH file (a path or a binary file object): (header, frames x channels array, data info).
#[pyfunction]
fn read_bvh(py: Python<'_>, path: Src) -> PyResult<(Bound<'_, PyDict>, PyObject, Bound<'_, PyDict>)> {
    let f = guarded(py, || path.open())?;
    read_bvh_from(py, f)
}

/// Like `read_bvh`, from bytes in memory.
#[pyfunction]
fn read_bvh_bytes<'py>(py: Python<'py>, data: &[u8]) -> PyResult<(Bound<'py, PyDict>, PyObject, Bound<'py, PyDict>)> {
    let owned = data.to_vec();
    read_bvh_from(py, &owned[..])
}

/// Profiles a BVH file in one streaming pass: (header, data info, result).
#[pyfunction]
#[pyo3(signature = (path, rotation, scale, joints, dt, skip=0, curves=false, root=Vec::new(), hop=0, heading=None, time_base=String::from("seconds")))]
#[allow(clippy::too_many_arguments)]
fn profile_bvh(
    py: Python<'_>,
    path: Src,
    rotation: Vec<bool>,
    scale: Vec<f64>,
    joints: Vec<Vec<(u8, usize)>>,
    dt: f64,
    skip: usize,
    curves: bool,
    root: RootArg,
    hop: usize,
    heading: HeadingArg,
    time_base: String,
) -> PyResult<(Bound<'_, PyDict>, Bound<'_, PyDict>, Bound<'_, PyDict>)> {
    let k = rotation.len();
    let spec = make_spec(rotation, scale, joints, dt, curves, root, hop, heading, false, &time_base)?;
    let (h, d, r) = guarded(py, || {
        let mut r = fmcore::lines::LineReader::new(path.open()?);
        let h = bvh::read_header(&mut r)?;
        if h.n_channels != k {
            return Err(CoreError::Io(std::io::Error::other(format!(
                "the file changed while it was read: {} channels, expected {k}",
                h.n_channels
            ))));
        }
        let mut prof = Profiler::new(spec).map_err(std::io::Error::other)?;
        let d = bvh::read_data(&mut r, &h, &mut Skip { inner: &mut prof, skip })?;
        Ok((h, d, prof.finish()))
    })?;
    Ok((header_dict(py, &h)?, data_dict(py, &d)?, result_dict(py, r, k, curves)?))
}

/// Profiles a BVH file in one pass with the spec its header implies (angles in degrees,
/// rotation order = channel order), at `fps` or at the rate of its `Frame Time`.
/// Returns (header summary with a skeleton fingerprint, data info, result, fps used).
#[pyfunction]
#[pyo3(signature = (path, fps=None, skip=0, curves=false, hop=0, heading=None, resolve=None, time_base=String::from("seconds")))]
#[allow(clippy::too_many_arguments)]
fn profile_bvh_file(
    py: Python<'_>,
    path: Src,
    fps: Option<f64>,
    skip: usize,
    curves: bool,
    hop: usize,
    heading: HeadingArg,
    resolve: Option<PyObject>,
    time_base: String,
) -> PyResult<(Bound<'_, PyDict>, Bound<'_, PyDict>, Bound<'_, PyDict>, f64)> {
    let filter = filter_of(&time_base)?;
    if let Some(f) = fps {
        if !(f.is_finite() && f > 0.0) {
            return Err(PyValueError::new_err(format!("fps must be positive, got {f}")));
        }
    }
    let (h, d, r, rate) = guarded(py, || {
        let mut r = fmcore::lines::LineReader::new(path.open()?);
        let h = bvh::read_header(&mut r)?;
        if fps.is_none() {
            h.check_frame_time()?; // the file's own rate is used: it must be a sane one
        }
        let rate = fps.unwrap_or_else(|| bvh::fps_from_frame_time(h.frame_time).0);
        let mut spec = h.profile_spec(1.0 / rate, curves);
        spec.hop = hop;
        spec.filter = filter;
        let mut heading = heading;
        if let Some(f) = &resolve {
            // the caller decides the heading from the header, read once
            heading = Python::with_gil(|py| -> PyResult<HeadingArg> {
                let hd = header_dict(py, &h)?;
                f.call1(py, (hd,))?.extract::<HeadingArg>(py)
            })
            .map_err(|e| std::io::Error::other(format!("heading resolver failed: {e}")))?;
        }
        spec.heading = heading.map(|(lateral, up)| HeadingSpec { lateral, up });
        spec.validate().map_err(std::io::Error::other)?;
        let mut prof = Profiler::new(spec).map_err(std::io::Error::other)?;
        let d = bvh::read_data(&mut r, &h, &mut Skip { inner: &mut prof, skip })?;
        Ok((h, d, prof.finish(), rate))
    })?;
    let hd = PyDict::new(py);
    hd.set_item("n_channels", h.n_channels)?;
    hd.set_item("n_joints", h.joints.len())?;
    hd.set_item("frames_declared", h.frames_declared)?;
    hd.set_item("frame_time", h.frame_time)?;
    hd.set_item("frame_time_text", &h.frame_time_text)?;
    hd.set_item("header_lines", h.header_lines)?;
    hd.set_item("frame_time_column", h.frame_time_column)?;
    hd.set_item("fingerprint", h.fingerprint())?;
    let k = h.n_channels;
    Ok((hd, data_dict(py, &d)?, result_dict(py, r, k, curves)?, rate))
}

/// The frame rate a BVH `Frame Time` means, and whether it was snapped to a whole rate.
#[pyfunction]
fn fps_from_frame_time(frame_time: f64) -> PyResult<(f64, bool)> {
    if !(frame_time.is_finite() && frame_time > 0.0) {
        return Err(PyValueError::new_err(format!("frame time must be positive, got {frame_time}")));
    }
    Ok(bvh::fps_from_frame_time(frame_time))
}

fn layout(bones: Vec<(String, usize)>) -> amc::Layout {
    amc::Layout { bones }
}

fn read_amc_from<R: Read + Send>(py: Python<'_>, src: R, bones: Vec<(String, usize)>) -> PyResult<(Bound<'_, PyDict>, PyObject)> {
    let k: usize = bones.iter().map(|b| b.1).sum();
    let lay = layout(bones);
    let (info, sink) = guarded(py, || {
        let mut sink = Collect::default();
        let info = amc::parse(src, &lay, &mut sink)?;
        Ok((info, sink))
    })?;
    let arr = sink.data.into_pyarray(py).reshape([sink.rows, k])?;
    Ok((amc_dict(py, &info)?, arr.into_any().unbind()))
}

/// Reads an AMC file for a bone layout [(name, n_values), ...]: (info, frames x channels).
#[pyfunction]
fn read_amc(py: Python<'_>, path: Src, bones: Vec<(String, usize)>) -> PyResult<(Bound<'_, PyDict>, PyObject)> {
    let f = guarded(py, || path.open())?;
    read_amc_from(py, f, bones)
}

/// Like `read_amc`, from bytes in memory.
#[pyfunction]
fn read_amc_bytes<'py>(py: Python<'py>, data: &[u8], bones: Vec<(String, usize)>) -> PyResult<(Bound<'py, PyDict>, PyObject)> {
    let owned = data.to_vec();
    read_amc_from(py, &owned[..], bones)
}

/// Profiles an AMC file in one streaming pass: (info, result).
#[pyfunction]
#[pyo3(signature = (path, bones, rotation, scale, joints, dt, skip=0, curves=false, root=Vec::new(), hop=0, heading=None, time_base=String::from("seconds")))]
#[allow(clippy::too_many_arguments)]
fn profile_amc(
    py: Python<'_>,
    path: Src,
    bones: Vec<(String, usize)>,
    rotation: Vec<bool>,
    scale: Vec<f64>,
    joints: Vec<Vec<(u8, usize)>>,
    dt: f64,
    skip: usize,
    curves: bool,
    root: RootArg,
    hop: usize,
    heading: HeadingArg,
    time_base: String,
) -> PyResult<(Bound<'_, PyDict>, Bound<'_, PyDict>)> {
    let k = rotation.len();
    if bones.iter().map(|b| b.1).sum::<usize>() != k {
        return Err(PyValueError::new_err("the bone layout and the channel spec disagree on the channel count"));
    }
    let spec = make_spec(rotation, scale, joints, dt, curves, root, hop, heading, false, &time_base)?;
    let lay = layout(bones);
    let (info, r) = guarded(py, || {
        let mut prof = Profiler::new(spec).map_err(std::io::Error::other)?;
        let info = amc::parse(path.open()?, &lay, &mut Skip { inner: &mut prof, skip })?;
        Ok((info, prof.finish()))
    })?;
    Ok((amc_dict(py, &info)?, result_dict(py, r, k, curves)?))
}

/// Profiles a (frames x channels) float64 array.
#[pyfunction]
#[pyo3(signature = (data, rotation, scale, joints, dt, skip=0, curves=false, root=Vec::new(), hop=0, heading=None, time_base=String::from("seconds")))]
#[allow(clippy::too_many_arguments)]
fn profile_array<'py>(
    py: Python<'py>,
    data: PyReadonlyArray2<'py, f64>,
    rotation: Vec<bool>,
    scale: Vec<f64>,
    joints: Vec<Vec<(u8, usize)>>,
    dt: f64,
    skip: usize,
    curves: bool,
    root: RootArg,
    hop: usize,
    heading: HeadingArg,
    time_base: String,
) -> PyResult<Bound<'py, PyDict>> {
    let k = rotation.len();
    let shape = data.shape();
    if shape[1] != k {
        return Err(PyValueError::new_err(format!("array has {} channels, spec has {k}", shape[1])));
    }
    let spec = make_spec(rotation, scale, joints, dt, curves, root, hop, heading, false, &time_base)?;
    let slice = data.as_slice().map_err(|_| PyValueError::new_err("array must be C-contiguous"))?;
    let r = guarded(py, || {
        let mut prof = Profiler::new(spec).map_err(std::io::Error::other)?;
        if k > 0 {
            for row in slice.chunks_exact(k).skip(skip) {
                prof.frame(row);
            }
        }
        Ok(prof.finish())
    })?;
    result_dict(py, r, k, curves)
}

/// A profile fed with blocks of frames, so a caller can convert a long take block by block
/// (memory bounded by the block) and still get one pass over every frame.
///
/// With `quaternions=True`, each `feed` also takes a (frames x joints x 4) array of the
/// joints' rotations as quaternions (w, x, y, z), in `joints` order: they replace the
/// rotations composed from the Euler channels for the quaternion variant, the mean
/// rotation and the pose change (the Euler channels still give the Euler energies).
#[pyclass(module = "fmdistance._core")]
struct ArrayProfiler {
    inner: Option<Profiler>,
    k: usize,
    nj: usize,
    quats: bool,
    curves: bool,
    row: Vec<f64>,
}

#[pymethods]
impl ArrayProfiler {
    #[new]
    #[pyo3(signature = (rotation, scale, joints, dt, curves=false, root=Vec::new(), quaternions=false, hop=0, heading=None, time_base=String::from("seconds")))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        rotation: Vec<bool>,
        scale: Vec<f64>,
        joints: Vec<Vec<(u8, usize)>>,
        dt: f64,
        curves: bool,
        root: RootArg,
        quaternions: bool,
        hop: usize,
        heading: HeadingArg,
        time_base: String,
    ) -> PyResult<Self> {
        let k = rotation.len();
        let nj = joints.len();
        let spec = make_spec(rotation, scale, joints, dt, curves, root, hop, heading, quaternions, &time_base)?;
        let width = spec.row_width();
        let inner = Profiler::new(spec).map_err(PyValueError::new_err)?;
        Ok(ArrayProfiler { inner: Some(inner), k, nj, quats: quaternions, curves, row: vec![0.0; width] })
    }

    /// Frames seen so far.
    #[getter]
    fn n_frames(&self) -> u64 {
        self.inner.as_ref().map_or(0, |p| p.frames())
    }

    /// Profiles the next frames: `data` (frames x K) and, with quaternion input, their
    /// rotations (frames x joints x 4).
    #[pyo3(signature = (data, quaternions=None))]
    fn feed(
        &mut self,
        py: Python<'_>,
        data: PyReadonlyArray2<'_, f64>,
        quaternions: Option<PyReadonlyArray3<'_, f64>>,
    ) -> PyResult<()> {
        let (k, nj) = (self.k, self.nj);
        let shape = data.shape();
        if shape[1] != k {
            return Err(PyValueError::new_err(format!("array has {} channels, the profile has {k}", shape[1])));
        }
        let rows = shape[0];
        let slice = data.as_slice().map_err(|_| PyValueError::new_err("array must be C-contiguous"))?;
        let qslice = match (&quaternions, self.quats) {
            (Some(q), true) => {
                let qs = q.shape();
                if qs != [rows, nj, 4] {
                    return Err(PyValueError::new_err(format!(
                        "quaternions must be ({rows}, {nj}, 4) for {rows} frames of {nj} joints, got {qs:?}"
                    )));
                }
                Some(q.as_slice().map_err(|_| PyValueError::new_err("quaternions must be C-contiguous"))?)
            }
            (None, false) => None,
            (Some(_), false) => return Err(PyValueError::new_err("this profile takes no quaternions")),
            (None, true) => return Err(PyValueError::new_err("this profile needs the joints' quaternions")),
        };
        let mut prof = self.inner.take().ok_or_else(|| PyValueError::new_err("the profile is finished"))?;
        let mut row = std::mem::take(&mut self.row);
        let (prof, row) = guarded(py, move || {
            if k > 0 {
                for f in 0..rows {
                    let x = &slice[f * k..(f + 1) * k];
                    match qslice {
                        Some(q) => {
                            row[..k].copy_from_slice(x);
                            row[k..].copy_from_slice(&q[f * nj * 4..(f + 1) * nj * 4]);
                            prof.frame(&row);
                        }
                        None => prof.frame(x),
                    }
                }
            }
            Ok((prof, row))
        })?;
        self.inner = Some(prof);
        self.row = row;
        Ok(())
    }

    /// The result (as `profile_array` returns it); the profile takes no more frames.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let prof = self.inner.take().ok_or_else(|| PyValueError::new_err("the profile is finished"))?;
        let r = guarded(py, move || Ok(prof.finish()))?;
        result_dict(py, r, self.k, self.curves)
    }
}

/// The chain from the top node down to the body's root, for a joint tree given as
/// parent indices (-1 for none) and whether each joint has translation channels.
#[pyfunction]
fn root_chain(parents: Vec<i64>, has_translation: Vec<bool>) -> PyResult<Vec<usize>> {
    if parents.len() != has_translation.len() {
        return Err(PyValueError::new_err("parents and has_translation must have one entry per joint"));
    }
    let tree: Vec<fmcore::rig::TreeJoint> = parents
        .into_iter()
        .zip(has_translation)
        .map(|(p, t)| fmcore::rig::TreeJoint { parent: usize::try_from(p).ok(), has_translation: t })
        .collect();
    Ok(fmcore::rig::root_chain(&tree))
}

/// The frame facts of a (frames x channels) float64 array, without profiling it:
/// {n_frames, mean_step, hold_counts, hold_long_frames, hold_longest}.
#[pyfunction]
#[pyo3(signature = (data, rotation, scale, skip=0))]
fn frame_facts<'py>(
    py: Python<'py>,
    data: PyReadonlyArray2<'py, f64>,
    rotation: Vec<bool>,
    scale: Vec<f64>,
    skip: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let k = rotation.len();
    if data.shape()[1] != k {
        return Err(PyValueError::new_err(format!("array has {} channels, spec has {k}", data.shape()[1])));
    }
    if scale.len() != k {
        return Err(PyValueError::new_err("rotation and scale must have one entry per channel"));
    }
    let slice = data.as_slice().map_err(|_| PyValueError::new_err("array must be C-contiguous"))?;
    let f = guarded(py, || {
        fmcore::frames::frame_facts(slice, &rotation, &scale, skip).map_err(|e| CoreError::Io(std::io::Error::other(e)))
    })?;
    let d = PyDict::new(py);
    d.set_item("n_frames", f.n_frames)?;
    facts_into(py, &d, f)?;
    Ok(d)
}

/// The leading bind-pose frames of a profiled take (`fmdistance.bindpose.detect_bind_pose`), from the
/// core's `head_rotation` (head x joints x 9), `pose_change_head`, `pose_change_hist` and
/// `pose_change_zero`: (frames to drop, the jump in typical steps, the jump over the steps near it).
/// `rule`: (jump ratio, min typical steps, glaring typical steps, near seconds, near min steps,
/// come-back share, min fps), the constants of `fmdistance.bindpose`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn bind_pose(
    head_rotation: numpy::PyReadonlyArray3<'_, f64>,
    steps: numpy::PyReadonlyArray1<'_, f64>,
    hist: numpy::PyReadonlyArray1<'_, u64>,
    zero: u64,
    n_frames: usize,
    fps: f64,
    min_frames: usize,
    rule: (f64, f64, f64, f64, usize, f64, f64),
) -> (usize, f64, f64) {
    use numpy::PyUntypedArrayMethods;
    let shape = head_rotation.shape();
    let (head, joints) = (shape[0], shape[1]);
    let owned = |a: numpy::ndarray::ArrayViewD<'_, f64>| a.iter().copied().collect::<Vec<f64>>();
    let rot: std::borrow::Cow<[f64]> = match head_rotation.as_slice() {
        Ok(s) if shape[2] == 9 => std::borrow::Cow::Borrowed(s),
        _ if shape[2] == 9 => std::borrow::Cow::Owned(owned(head_rotation.as_array().into_dyn())),
        _ => return (0, 0.0, 0.0),
    };
    let st: std::borrow::Cow<[f64]> = match steps.as_slice() {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(owned(steps.as_array().into_dyn())),
    };
    let hs: Vec<u64> = hist.as_array().iter().copied().collect();
    let (jump_ratio, min_typical_steps, glaring_typical_steps, near_seconds, near_min_steps, come_back_share, min_fps) = rule;
    let rule = fmcore::bindpose::Rule {
        jump_ratio, min_typical_steps, glaring_typical_steps, near_seconds, near_min_steps, come_back_share, min_fps,
    };
    let f = fmcore::bindpose::detect(n_frames, &rot, head, joints, &st, &hs, zero, fps, min_frames, &rule);
    (f.frames, f.gap, f.threshold)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CoreParseError", m.py().get_type::<CoreParseError>())?;
    m.add("MIN_FRAMES", fmcore::profile::MIN_FRAMES)?;
    m.add("WINDOW", fmcore::profile::WINDOW)?;
    m.add("SIGMA_SECONDS", fmcore::profile::SIGMA_SECONDS)?;
    m.add("HALF_WIDTH_SECONDS", fmcore::profile::HALF_WIDTH_SECONDS)?;
    m.add("GRID_MIN_FPS", fmcore::profile::GRID_MIN_FPS)?;
    m.add_function(wrap_pyfunction!(smoothing_kernel, m)?)?;
    m.add_function(wrap_pyfunction!(grid_step, m)?)?;
    m.add("HEAD", fmcore::profile::HEAD)?;
    m.add("POSE_BINS_PER_OCTAVE", fmcore::profile::POSE_BINS_PER_OCTAVE)?;
    m.add("POSE_MIN_OCTAVE", fmcore::profile::POSE_MIN_OCTAVE)?;
    m.add_function(wrap_pyfunction!(root_chain, m)?)?;
    m.add("HOLD_CAP", fmcore::frames::HOLD_CAP)?;
    m.add_class::<CancelFlag>()?;
    m.add_function(wrap_pyfunction!(set_thread_cancel, m)?)?;
    m.add("MAX_VALUE", fmcore::limits::MAX_VALUE)?;
    m.add("MAX_NAME_BYTES", fmcore::limits::MAX_NAME_BYTES)?;
    m.add("MIN_FRAME_TIME", fmcore::limits::MIN_FRAME_TIME)?;
    m.add("MAX_FRAME_TIME", fmcore::limits::MAX_FRAME_TIME)?;
    m.add_function(wrap_pyfunction!(max_frame_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(bvh_header, m)?)?;
    m.add_function(wrap_pyfunction!(read_bvh, m)?)?;
    m.add_function(wrap_pyfunction!(read_bvh_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(profile_bvh, m)?)?;
    m.add_function(wrap_pyfunction!(profile_bvh_file, m)?)?;
    m.add_function(wrap_pyfunction!(fps_from_frame_time, m)?)?;
    m.add_function(wrap_pyfunction!(read_amc, m)?)?;
    m.add_function(wrap_pyfunction!(read_amc_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(profile_amc, m)?)?;
    m.add_function(wrap_pyfunction!(profile_array, m)?)?;
    m.add_function(wrap_pyfunction!(frame_facts, m)?)?;
    m.add_class::<ArrayProfiler>()?;
    m.add_function(wrap_pyfunction!(batch::profile_files, m)?)?;
    m.add_function(wrap_pyfunction!(batch::glitch_candidates, m)?)?;
    m.add_function(wrap_pyfunction!(bind_pose, m)?)?;
    m.add_function(wrap_pyfunction!(batch::glitch_columns, m)?)?;
    Ok(())
}
