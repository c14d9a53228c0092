//! Mutation fuzzing of the BVH and AMC parsers, with no extra crates: seed inputs
//! (small valid texts embedded here, plus the first ~20 KB of real CMU files from
//! `../../../shared/data/cmu` when that folder exists) get random byte and line
//! mutations from a fixed-seed PRNG and go through `bvh::parse` / `amc::parse`
//! inside `catch_unwind`. No input may panic. Besides that:
//!
//! * a parsed input yields `rows x channels` finite values, and `frames == rows`;
//! * an error has a line (`1..=lines in the input`) unless the file is empty;
//! * the outcome does not depend on how the reader chunks its bytes (each input
//!   is also fed through a reader that returns a few bytes per call);
//! * the parsers stop at the end of their input: through the few-bytes reader, at most a
//!   few `read` calls come after it has handed out its last byte (a parser that kept
//!   asking would exceed it). Time is not asserted here: `bench/bench_robustness.py`
//!   times mutated inputs, and this test prints its slowest.
//!
//! `cargo test --release -p fmcore --test fuzz_mutations -- --nocapture` prints
//! the counts. `FMCORE_FUZZ_ITERS` sets the number of inputs (default 20000) and
//! `FMCORE_FUZZ_SEED` the PRNG seed, for longer runs by hand.
use std::collections::BTreeMap;
use std::io::Read;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use fmcore::amc::Layout;
use fmcore::{amc, bvh, Collect, CoreError, ErrorKind};

const SEED: u64 = 0x5EED_F00D_2024_0611;
const DEFAULT_ITERS: usize = 20_000;
const REAL_BYTES: usize = 20_000;

const SMALL_BVH: &str = "HIERARCHY
ROOT Hips
{
\tOFFSET 0.0 0.0 0.0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 5.21 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 3.1 0
\t\t}
\t}
\tJOINT Left Leg
\t{
\t\tOFFSET 3.9 -1.0 0
\t\tCHANNELS 1 Xrotation
\t\tEnd Site {
\t\t\tOFFSET 0 -8 0
\t\t}
\t}
}
MOTION
Frames: 7
Frame Time: 0.0083333
0.0 35.1 0.0 -1.5 2.25 90 0 0 0 10
0.1 35.2 0.3 -1.4 2.5 91 1 -1 0.5 12
0.2 35.3 0.6 -1.3 2.75 92 2 -2 1 14
0.3 35.2 0.9 -1.2 3e0 93 3 -3 1.5 16
0.4 35.1 1.2 -1.1 3.25 94 4 -4 2 18
0.5 35.0 1.5 -1.0 3.5 179.5 5 -5 2.5 20
0.6 34.9 1.8 -0.9 3.75 -179.5 6 -6 3 22.125
";

const SMALL_AMC: &str = "# comment
:FULLY-SPECIFIED
:DEGREES
1
root 0.1 17.0 -0.1 -0.2 112.6 0.01
lfemur -2.4 -0.03 -0.18
ltibia 24.3
2
root 0.2 17.1 0.0 -0.1 112.7 0.02
lfemur -2.5 -0.04 -0.19
ltibia 24.4
3
ltibia 24.5
root 0.3 17.2 0.1 0.0 112.8 0.03
lfemur -2.6 -0.05 -0.20
";

fn small_layout() -> Layout {
    Layout {
        bones: vec![
            ("root".into(), 6),
            ("lhipjoint".into(), 0),
            ("lfemur".into(), 3),
            ("ltibia".into(), 1),
        ],
    }
}

/// splitmix64: small, fast and good enough to pick mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }

    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// Texts spliced in: numbers the parsers must reject or survive, structure, bytes.
const TOKENS: &[&[u8]] = &[
    b"nan",
    b"NaN",
    b"-nan",
    b"inf",
    b"-inf",
    b"Infinity",
    b"1e999",
    b"-1e999",
    b"1e-320",
    b"4.9e-324",
    b"1e308",
    b"1.7976931348623157e308",
    b"-",
    b"+",
    b".",
    b"-.",
    b"e",
    b"1e",
    b"1e+",
    b"0x1F",
    b"1,5",
    b"1.2.3",
    b"--1",
    b"00000000000000000000001",
    b"99999999999999999999",
    b"18446744073709551616",
    b"9007199254740993",
    b"0.30000000000000004",
    b"-0",
    b"0",
    b"1",
    b"7",
    b"{",
    b"}",
    b"{ {",
    b"} }",
    b"\n",
    b"\r\n",
    b"\r",
    b"\0",
    b"\xff",
    b"\xc3",
    b"\xe9",
    b"\xef\xbb\xbf",
    b"HIERARCHY",
    b"ROOT",
    b"ROOT r",
    b"JOINT",
    b"JOINT j",
    b"End Site",
    b"End",
    b"OFFSET",
    b"OFFSET 0 0 0",
    b"CHANNELS",
    b"CHANNELS 6",
    b"CHANNELS 0",
    b"CHANNELS 99",
    b"Xrotation",
    b"MOTION",
    b"Frames:",
    b"Frames: 0",
    b"Frames: 3",
    b"Frame Time:",
    b"Frame Time: 0",
    b"Frame",
    b"Time:",
    b"root",
    b"lfemur",
    b"ltibia",
    b"lhipjoint",
    b":DEGREES",
    b":RADIANS",
    b":FULLY-SPECIFIED",
    b"#",
    b" ",
    b"\t",
    b"  ",
];

fn line_bounds(d: &[u8], i: usize) -> (usize, usize) {
    let i = i.min(d.len());
    let s = d[..i]
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |p| p + 1);
    let e = d[i..]
        .iter()
        .position(|&b| b == b'\n')
        .map_or(d.len(), |p| i + p + 1);
    (s, e)
}

fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut d = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = d.len();
        let i = rng.below(len + 1);
        match rng.below(10) {
            0 if len > 0 => d[i.min(len - 1)] ^= 1 << rng.below(8), // flip a bit
            1 => d.insert(i, rng.next() as u8),                     // insert a byte
            2 if len > 0 => d[i.min(len - 1)] = rng.next() as u8,   // overwrite a byte
            3 => {
                // delete a run
                let n = 1 + rng.below(64);
                d.drain(i..(i + n).min(len));
            }
            4 => {
                // duplicate a chunk somewhere else
                let j = rng.below(len + 1);
                let chunk = d[j..(j + 1 + rng.below(256)).min(len)].to_vec();
                d.splice(i..i, chunk);
            }
            5 => {
                // splice a token over a few bytes
                let n = rng.below(5);
                d.splice(i..(i + n).min(len), rng.pick(TOKENS).iter().copied());
            }
            6 => {
                // replace the whole whitespace-separated word at i
                let isw = |b: u8| b == b' ' || b == b'\t' || b == b'\n' || b == b'\r';
                let s = d[..i].iter().rposition(|&b| isw(b)).map_or(0, |p| p + 1);
                let e = d[i..].iter().position(|&b| isw(b)).map_or(len, |p| i + p);
                d.splice(s..e.max(s), rng.pick(TOKENS).iter().copied());
            }
            7 => {
                // delete, repeat or move a line
                let (s, e) = line_bounds(&d, i);
                let line = d[s..e].to_vec();
                match rng.below(3) {
                    0 => {
                        d.drain(s..e);
                    }
                    1 => {
                        d.splice(s..s, line);
                    }
                    _ => {
                        d.drain(s..e);
                        let (t, _) = line_bounds(&d, rng.below(d.len() + 1));
                        d.splice(t..t, line);
                    }
                }
            }
            8 => d.truncate(i), // cut the file short
            _ => {
                // a run of random bytes (binary garbage)
                let n = 1 + rng.below(32);
                let junk: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                d.splice(i..i, junk);
            }
        }
    }
    d
}

/// A reader that returns a few bytes per call, to cross every buffer boundary; it counts the
/// calls made once it has nothing left.
struct Chunky<'a> {
    data: &'a [u8],
    rng: Rng,
    reads_at_end: &'a std::cell::Cell<usize>,
}

/// Most `read` calls a parser may make after the input ends.
const READS_AFTER_END: usize = 4;

impl Read for Chunky<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.data.is_empty() {
            self.reads_at_end.set(self.reads_at_end.get() + 1);
        }
        let n = (1 + self.rng.below(61)).min(buf.len()).min(self.data.len());
        buf[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        Ok(n)
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Fmt {
    Bvh,
    Amc,
}

struct Seed {
    name: String,
    fmt: Fmt,
    data: Vec<u8>,
    layout: Option<Layout>,
}

/// What a parse gave, comparable across readers.
#[derive(Debug, PartialEq)]
enum Outcome {
    Parsed {
        rows: usize,
        cols: usize,
        data: Vec<u64>,
        frames: u64,
    },
    Failed {
        kind: ErrorKind,
        line: u64,
        column: u64,
        message: String,
    },
    Io(String),
}

fn run<R: Read>(fmt: Fmt, src: R, layout: Option<&Layout>) -> Outcome {
    let mut sink = Collect::default();
    let res = match fmt {
        Fmt::Bvh => bvh::parse(src, &mut sink).map(|(h, d)| (h.n_channels, d.frames)),
        Fmt::Amc => {
            let lay = layout.expect("AMC seed has a layout");
            amc::parse(src, lay, &mut sink).map(|i| (lay.bones.iter().map(|b| b.1).sum(), i.frames))
        }
    };
    match res {
        Ok((cols, frames)) => Outcome::Parsed {
            rows: sink.rows,
            cols,
            data: sink.data.iter().map(|v| v.to_bits()).collect(),
            frames,
        },
        Err(CoreError::Parse(p)) => Outcome::Failed {
            kind: p.kind,
            line: p.line,
            column: p.column,
            message: p.message,
        },
        Err(CoreError::Io(e)) => Outcome::Io(e.to_string()),
    }
}

/// Checks what must hold for any input; returns a complaint if something does not.
fn check(input: &[u8], out: &Outcome) -> Option<String> {
    // LF, CRLF and a bare CR each end a line
    let crlf = input.windows(2).filter(|w| w == b"\r\n").count();
    let lines = (input.iter().filter(|&&b| b == b'\n' || b == b'\r').count() - crlf) as u64 + 1;
    match out {
        Outcome::Parsed {
            rows,
            cols,
            data,
            frames,
        } => {
            if data.len() != rows * cols {
                return Some(format!("{} values for {rows} x {cols}", data.len()));
            }
            if *frames != *rows as u64 {
                return Some(format!("info says {frames} frames, sink got {rows}"));
            }
            if let Some(v) = data
                .iter()
                .map(|&b| f64::from_bits(b))
                .find(|v| !v.is_finite())
            {
                return Some(format!("a non-finite value {v} got through"));
            }
        }
        Outcome::Failed {
            kind,
            line,
            message,
            ..
        } => {
            if message.is_empty() {
                return Some("an error without a message".into());
            }
            if *line == 0 && *kind != ErrorKind::Empty {
                return Some(format!("{kind:?} error without a line: {message}"));
            }
            if *line > lines {
                return Some(format!(
                    "error at line {line} of a {lines}-line input: {message}"
                ));
            }
        }
        Outcome::Io(e) => return Some(format!("an I/O error from memory: {e}")),
    }
    None
}

fn shown(input: &[u8]) -> String {
    let s = String::from_utf8_lossy(&input[..input.len().min(300)]).into_owned();
    format!("{s:?}{}", if input.len() > 300 { " ..." } else { "" })
}

// --- seeds from real files -----------------------------------------------------------------

fn cmu_dir() -> Option<PathBuf> {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    [
        crate_dir.join("../../../shared/data/cmu"),
        crate_dir.join("../../shared/data/cmu"),
    ]
    .into_iter()
    .find(|p| p.is_dir())
}

fn files(dir: &Path, ext: &str, max: usize) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(subs) = std::fs::read_dir(dir) else {
        return out;
    };
    let mut subs: Vec<PathBuf> = subs.filter_map(|e| e.ok().map(|e| e.path())).collect();
    subs.sort();
    for sub in subs {
        let Ok(entries) = std::fs::read_dir(&sub) else {
            continue;
        };
        let mut fs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case(ext)))
            .collect();
        fs.sort();
        out.extend(fs.into_iter().take(1));
        if out.len() == max {
            break;
        }
    }
    out
}

/// The first ~20 KB of a BVH, cut at a line end, with `Frames:` made to match.
fn bvh_head(raw: &[u8]) -> Vec<u8> {
    let cut = &raw[..raw.len().min(REAL_BYTES)];
    let cut = &cut[..cut.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1)];
    let text = String::from_utf8_lossy(cut);
    let mut out = String::new();
    let mut data_lines = 0;
    let mut in_data = false;
    let mut frames_at = None;
    for line in text.split_inclusive('\n') {
        if in_data && !line.trim().is_empty() {
            data_lines += 1;
        }
        if line.trim_start().starts_with("Frames:") {
            frames_at = Some(out.len());
        } else if line.trim_start().starts_with("Frame Time:") {
            in_data = true;
        }
        out.push_str(line);
    }
    if let Some(at) = frames_at {
        let end = at + out[at..].find('\n').unwrap_or(out.len() - at);
        out.replace_range(at..end, &format!("Frames: {data_lines}"));
    }
    out.into_bytes()
}

/// The first ~20 KB of an AMC, cut before the last (possibly incomplete) frame.
fn amc_head(raw: &[u8]) -> Vec<u8> {
    let cut = &raw[..raw.len().min(REAL_BYTES)];
    let mut end = cut.len();
    let mut pos = 0;
    for line in cut.split_inclusive(|&b| b == b'\n') {
        let t = line.trim_ascii();
        if !t.is_empty() && t.iter().all(u8::is_ascii_digit) {
            end = pos;
        }
        pos += line.len();
    }
    if raw.len() <= REAL_BYTES {
        end = raw.len();
    }
    cut[..end].to_vec()
}

/// Bone layout of an ASF (root `order`, then each bone's name and `dof` count): enough for the AMC parser.
fn asf_layout(text: &str) -> Option<Layout> {
    let mut bones = vec![("root".to_string(), 0)];
    let mut section = String::new();
    let mut name: Option<String> = None;
    let mut dof = 0;
    for line in text.lines() {
        let t = line.split('#').next().unwrap_or("").trim();
        let mut toks = t.split_whitespace();
        let Some(first) = toks.next() else { continue };
        if first.starts_with(':') {
            section = first.to_ascii_lowercase();
            continue;
        }
        match (section.as_str(), first.to_ascii_lowercase().as_str()) {
            (":root", "order") => bones[0].1 = toks.count(),
            (":bonedata", "begin") => (name, dof) = (None, 0),
            (":bonedata", "name") => name = toks.next().map(str::to_string),
            (":bonedata", "dof") => dof = toks.count(),
            (":bonedata", "end") => bones.push((name.take()?, dof)),
            _ => {}
        }
    }
    (bones.len() > 1).then_some(Layout { bones })
}

fn seeds() -> Vec<Seed> {
    let mut out = vec![
        Seed {
            name: "small.bvh".into(),
            fmt: Fmt::Bvh,
            data: SMALL_BVH.as_bytes().to_vec(),
            layout: None,
        },
        Seed {
            name: "small-crlf.bvh".into(),
            fmt: Fmt::Bvh,
            data: SMALL_BVH.replace('\n', "\r\n").into_bytes(),
            layout: None,
        },
        Seed {
            name: "small.amc".into(),
            fmt: Fmt::Amc,
            data: SMALL_AMC.as_bytes().to_vec(),
            layout: Some(small_layout()),
        },
    ];
    let Some(cmu) = cmu_dir() else {
        println!("fuzz: no CMU data beside the checkout; embedded seeds only");
        return out;
    };
    for f in files(&cmu.join("bvh"), "bvh", 3) {
        if let Ok(raw) = std::fs::read(&f) {
            out.push(Seed {
                name: f.display().to_string(),
                fmt: Fmt::Bvh,
                data: bvh_head(&raw),
                layout: None,
            });
        }
    }
    for f in files(&cmu.join("asfamc"), "amc", 3) {
        let subject = f
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.split('_').next())
            .unwrap_or("");
        let asf = f.with_file_name(format!("{subject}.asf"));
        let (Ok(raw), Ok(asf_text)) = (std::fs::read(&f), std::fs::read_to_string(&asf)) else {
            continue;
        };
        if let Some(layout) = asf_layout(&asf_text) {
            out.push(Seed {
                name: f.display().to_string(),
                fmt: Fmt::Amc,
                data: amc_head(&raw),
                layout: Some(layout),
            });
        }
    }
    out
}

#[test]
fn mutated_inputs_never_panic() {
    let iters: usize = std::env::var("FMCORE_FUZZ_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_ITERS);
    let seeds = seeds();
    for s in &seeds {
        let out = run(s.fmt, &s.data[..], s.layout.as_ref());
        assert!(
            matches!(out, Outcome::Parsed { .. }),
            "seed {} does not parse: {out:?}",
            s.name
        );
    }
    let seed0: u64 = std::env::var("FMCORE_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(SEED);
    let mut rng = Rng(seed0);
    let (mut panics, mut parsed, mut complaints) = (0usize, 0usize, Vec::new());
    let mut kinds: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut slowest = Duration::ZERO;
    let t0 = Instant::now();
    for n in 0..iters {
        let seed = &seeds[n % seeds.len()];
        let input = mutate(&mut rng, &seed.data);
        let chunk_seed = rng.next();
        let reads_at_end = std::cell::Cell::new(0usize);
        let t = Instant::now();
        let got = catch_unwind(AssertUnwindSafe(|| {
            let a = run(seed.fmt, &input[..], seed.layout.as_ref());
            // a quarter of the inputs again through a reader that hands out a few bytes at a time
            let b = (n % 4 == 0).then(|| {
                run(
                    seed.fmt,
                    Chunky {
                        data: &input,
                        rng: Rng(chunk_seed),
                        reads_at_end: &reads_at_end,
                    },
                    seed.layout.as_ref(),
                )
            });
            (a, b)
        }));
        slowest = slowest.max(t.elapsed());
        match got {
            Err(payload) => {
                panics += 1;
                let msg = payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                let saved = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-panic-{n}"));
                let _ = std::fs::write(&saved, &input);
                complaints.push(format!(
                    "input {n} (from {}) panicked: {msg}; saved to {}",
                    seed.name,
                    saved.display()
                ));
            }
            Ok((a, b)) => {
                if let Some(c) = check(&input, &a) {
                    complaints.push(format!(
                        "input {n} (from {}): {c}\n  {}",
                        seed.name,
                        shown(&input)
                    ));
                }
                if reads_at_end.get() > READS_AFTER_END {
                    complaints.push(format!(
                        "input {n} (from {}): {} read calls after the end of its {} bytes",
                        seed.name,
                        reads_at_end.get(),
                        input.len()
                    ));
                }
                if let Some(b) = b {
                    if b != a {
                        complaints.push(format!(
                            "input {n} (from {}): chunked read gave {b:?}, whole gave {a:?}",
                            seed.name
                        ));
                    }
                }
                match a {
                    Outcome::Parsed { .. } => parsed += 1,
                    Outcome::Failed { kind, .. } => *kinds.entry(kind.name()).or_default() += 1,
                    Outcome::Io(_) => {}
                }
            }
        }
    }
    let elapsed = t0.elapsed();
    println!(
        "fuzz: {iters} inputs, {panics} panics ({} seeds, {:.2} s, slowest input {:.1} ms)",
        seeds.len(),
        elapsed.as_secs_f64(),
        slowest.as_secs_f64() * 1e3
    );
    println!("fuzz: {parsed} parsed cleanly; errors by kind: {kinds:?}");
    for c in complaints.iter().take(20) {
        println!("  {c}");
    }
    assert_eq!(panics, 0, "{panics} of {iters} mutated inputs panicked");
    assert!(
        complaints.is_empty(),
        "{} inputs broke an invariant (see above)",
        complaints.len()
    );
    assert!(
        kinds.len() >= 8,
        "the mutations reach too few kinds of error: {kinds:?}"
    );
}
