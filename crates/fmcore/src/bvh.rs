//! BVH: header (hierarchy) and streaming motion data.
use std::io::Read;

use crate::error::{show, CoreError, ErrorKind, ParseError};
use crate::limits::{MAX_FRAME_TIME, MAX_JOINTS, MAX_NAME_BYTES, MIN_FRAME_TIME};
use crate::lines::{is_blank, tokens, LineReader};
use crate::num::{parse_f64, parse_f64_any, parse_row};
use crate::profile::{ChainJoint, ChannelSpec, Filter, JointSpec, ProfileSpec};
use crate::rig::{root_chain, TreeJoint};
use std::collections::HashSet;
use crate::FrameSink;
use std::hash::{Hash, Hasher};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    fn parse(tok: &[u8]) -> Option<Channel> {
        // case-insensitive: some exporters write XROTATION or xrotation
        let t = tok.to_ascii_lowercase();
        Some(match &t[..] {
            b"xposition" => Channel::Xposition,
            b"yposition" => Channel::Yposition,
            b"zposition" => Channel::Zposition,
            b"xrotation" => Channel::Xrotation,
            b"yrotation" => Channel::Yrotation,
            b"zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    pub fn is_rotation(self) -> bool {
        matches!(self, Channel::Xrotation | Channel::Yrotation | Channel::Zrotation)
    }

    /// 0, 1, 2 for x, y, z.
    pub fn axis(self) -> u8 {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: [f64; 3],
    pub channels: Vec<Channel>,
    pub end_sites: Vec<[f64; 3]>,
    pub line: u64,
}

#[derive(Clone, Debug)]
pub struct Header {
    pub joints: Vec<Joint>,
    pub n_channels: usize,
    pub frames_declared: u64,
    pub frames_line: u64,
    pub frame_time: f64,
    pub frame_time_text: String,
    /// Line of `Frame Time:`; data starts after it.
    pub header_lines: u64,
    /// Column of the frame time value.
    pub frame_time_column: u64,
}

impl Header {
    /// Refuses a `Frame Time` outside [`MIN_FRAME_TIME`], [`MAX_FRAME_TIME`] seconds, naming its line:
    /// called where the file's own rate is used (a rate given by the caller makes it irrelevant).
    pub fn check_frame_time(&self) -> Result<(), ParseError> {
        let t = self.frame_time;
        if (MIN_FRAME_TIME..=MAX_FRAME_TIME).contains(&t) {
            return Ok(());
        }
        Err(ParseError::new(
            ErrorKind::Number,
            format!(
                "Frame Time {} s (a rate of {:.3e} fps) is outside {MIN_FRAME_TIME:e} to {MAX_FRAME_TIME} s: \
                 the file's rate cannot be right; give the rate (--fps)",
                self.frame_time_text,
                1.0 / t
            ),
            self.header_lines,
            self.frame_time_column,
        ))
    }

    /// The profile spec a BVH implies: rotation channels in degrees, and each
    /// joint's rotation order its channel order (R = R(first) R(second) ...).
    pub fn profile_spec(&self, dt: f64, curves: bool) -> ProfileSpec {
        let mut channels = Vec::with_capacity(self.n_channels);
        let mut joints = Vec::new();
        for j in &self.joints {
            let mut axes = Vec::new();
            for c in &j.channels {
                if c.is_rotation() {
                    axes.push((c.axis(), channels.len()));
                }
                channels.push(ChannelSpec { rotation: c.is_rotation(), scale: 1.0 });
            }
            if !axes.is_empty() {
                joints.push(JointSpec { axes });
            }
        }
        ProfileSpec { channels, joints, dt, curves, root: self.root_spec(), hop: 0, heading: None, quat_input: false, filter: Filter::Paper }
    }

    /// The chain from the top node to the body's root ([`crate::rig::root_chain`]),
    /// with each joint's offset, translation columns and rotations.
    pub fn root_spec(&self) -> Vec<ChainJoint> {
        let tree: Vec<TreeJoint> = self
            .joints
            .iter()
            .map(|j| TreeJoint { parent: j.parent, has_translation: j.channels.iter().any(|c| !c.is_rotation()) })
            .collect();
        let mut first = Vec::with_capacity(self.joints.len());
        let mut col = 0;
        for j in &self.joints {
            first.push(col);
            col += j.channels.len();
        }
        root_chain(&tree)
            .into_iter()
            .map(|i| {
                let j = &self.joints[i];
                let mut cj = ChainJoint { offset: j.offset, ..Default::default() };
                for (t, c) in j.channels.iter().enumerate() {
                    if c.is_rotation() {
                        cj.rot.push((c.axis(), first[i] + t));
                    } else {
                        cj.trans[c.axis() as usize] = Some(first[i] + t);
                    }
                }
                cj
            })
            .collect()
    }

    /// A hash of the skeleton part of the header (names, parents, offsets, channels, end sites):
    /// equal headers give equal skeletons, so callers can cache what they build from one.
    pub fn fingerprint(&self) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for j in &self.joints {
            j.name.hash(&mut h);
            j.parent.hash(&mut h);
            for v in j.offset {
                v.to_bits().hash(&mut h);
            }
            for c in &j.channels {
                c.name().hash(&mut h);
            }
            for e in &j.end_sites {
                for v in e {
                    v.to_bits().hash(&mut h);
                }
            }
        }
        h.finish()
    }
}

/// The frame rate a `Frame Time` means, and whether it was snapped: truncated
/// fractions such as 0.033333 or 0.0083333 snap to the whole rate (30, 120).
pub fn fps_from_frame_time(frame_time: f64) -> (f64, bool) {
    const SNAP_RTOL: f64 = 1e-4;
    let raw = 1.0 / frame_time;
    let whole = raw.round();
    if whole >= 1.0 && (raw - whole).abs() <= SNAP_RTOL * whole {
        (whole, raw != whole)
    } else {
        (raw, false)
    }
}

#[derive(Clone, Debug)]
pub struct DataInfo {
    pub frames: u64,
    pub last_line: u64,
    pub warnings: Vec<String>,
}

struct Toks<'r, R: Read> {
    r: &'r mut LineReader<R>,
    line: Vec<(usize, String)>,
    pos: usize,
    line_no: u64,
}

impl<'r, R: Read> Toks<'r, R> {
    fn new(r: &'r mut LineReader<R>) -> Self {
        Toks { r, line: Vec::new(), pos: 0, line_no: 0 }
    }

    fn fill(&mut self) -> Result<bool, CoreError> {
        while self.pos >= self.line.len() {
            let Some((no, raw)) = self.r.next_line()? else { return Ok(false) };
            self.line_no = no;
            let text = match std::str::from_utf8(raw) {
                Ok(t) => t,
                Err(e) => {
                    return Err(ParseError::new(
                        ErrorKind::Encoding,
                        format!("bytes that are not UTF-8 text: '{}'", show(&raw[e.valid_up_to()..])),
                        no,
                        (e.valid_up_to() + 1) as u64,
                    )
                    .into())
                }
            };
            if text.contains('\0') {
                return Err(ParseError::new(ErrorKind::Encoding, "a NUL byte in the header (binary data?)", no, 0).into());
            }
            self.line = tokens(text.as_bytes())
                .map(|(c, t)| (c, String::from_utf8_lossy(t).into_owned()))
                .collect();
            self.pos = 0;
        }
        Ok(true)
    }

    fn next(&mut self, expected: &str) -> Result<(u64, usize, String), CoreError> {
        if !self.fill()? {
            return Err(ParseError::new(
                ErrorKind::Syntax,
                format!("file ends in the header, expected {expected}"),
                self.r.line_no(),
                0,
            )
            .into());
        }
        let (c, t) = self.line[self.pos].clone();
        self.pos += 1;
        Ok((self.line_no, c, t))
    }

    fn rest_of_line(&mut self) -> Vec<(usize, String)> {
        let rest = self.line[self.pos..].to_vec();
        self.pos = self.line.len();
        rest
    }

    fn expect(&mut self, word: &str) -> Result<(u64, usize), CoreError> {
        let (l, c, t) = self.next(&format!("'{word}'"))?;
        if !t.eq_ignore_ascii_case(word) {
            return Err(syntax(format!("expected '{word}', found '{}'", show(t.as_bytes())), l, c));
        }
        Ok((l, c))
    }

    fn number(&mut self, what: &str) -> Result<f64, CoreError> {
        let (l, c, t) = self.next(what)?;
        Ok(parse_f64(t.as_bytes(), l, c)?)
    }
}

fn syntax(msg: String, line: u64, col: usize) -> CoreError {
    ParseError::new(ErrorKind::Syntax, msg, line, col as u64).into()
}

const MAX_DEPTH: usize = 256;

/// Reads the header up to and including the `Frame Time:` line.
pub fn read_header<R: Read>(r: &mut LineReader<R>) -> Result<Header, CoreError> {
    let mut t = Toks::new(r);
    if !t.fill()? {
        return Err(ParseError::new(ErrorKind::Empty, "the file is empty", 0, 0).into());
    }
    t.expect("HIERARCHY")?;
    let mut joints: Vec<Joint> = Vec::new();
    let mut names: HashSet<String> = HashSet::new();
    let mut stack: Vec<Option<usize>> = Vec::new(); // None = End Site block
    let mut has_channels: Vec<bool> = Vec::new();
    loop {
        let (l, c, word) = t.next("'ROOT', 'JOINT', 'End Site', '}' or 'MOTION'")?;
        let w = word.to_ascii_uppercase();
        match w.as_str() {
            "ROOT" | "JOINT" => {
                if w == "ROOT" && !stack.is_empty() {
                    return Err(syntax("'ROOT' inside another joint".into(), l, c));
                }
                if w == "JOINT" && stack.is_empty() {
                    return Err(syntax("'JOINT' outside of a ROOT block".into(), l, c));
                }
                if w == "ROOT" && !joints.is_empty() {
                    return Err(syntax("a second ROOT: only one skeleton per file is supported".into(), l, c));
                }
                if stack.len() >= MAX_DEPTH {
                    return Err(syntax(format!("joints nested deeper than {MAX_DEPTH}"), l, c));
                }
                let mut rest = t.rest_of_line();
                let brace_on_line = rest.last().is_some_and(|(_, s)| s == "{");
                if brace_on_line {
                    rest.pop();
                }
                if rest.is_empty() {
                    return Err(syntax(format!("'{word}' without a joint name"), l, c));
                }
                let name = rest.iter().map(|(_, s)| s.as_str()).collect::<Vec<_>>().join(" ");
                if name.len() > MAX_NAME_BYTES {
                    return Err(syntax(
                        format!("joint name of {} characters (at most {MAX_NAME_BYTES})", name.chars().count()),
                        l,
                        rest[0].0,
                    ));
                }
                if joints.len() >= MAX_JOINTS {
                    return Err(syntax(format!("more than {MAX_JOINTS} joints"), l, c));
                }
                if !names.insert(name.clone()) {
                    return Err(syntax(format!("joint name '{}' used twice", show(name.as_bytes())), l, c));
                }
                if !brace_on_line {
                    t.expect("{")?;
                }
                let parent = stack.last().copied().flatten();
                if stack.last().is_some_and(|s| s.is_none()) {
                    return Err(syntax("a joint inside an End Site".into(), l, c));
                }
                joints.push(Joint { name, parent, offset: [0.0; 3], channels: Vec::new(), end_sites: Vec::new(), line: l });
                stack.push(Some(joints.len() - 1));
                has_channels.push(false);
            }
            "OFFSET" => {
                let off = [t.number("an OFFSET value")?, t.number("an OFFSET value")?, t.number("an OFFSET value")?];
                match stack.last() {
                    Some(Some(j)) => joints[*j].offset = off,
                    Some(None) => {
                        let j = stack.iter().rev().find_map(|s| *s).expect("End Site has a parent");
                        *joints[j].end_sites.last_mut().expect("End Site pushed") = off;
                    }
                    None => return Err(syntax("'OFFSET' outside of a joint".into(), l, c)),
                }
            }
            "CHANNELS" => {
                let Some(Some(j)) = stack.last().copied() else {
                    return Err(syntax("'CHANNELS' outside of a joint".into(), l, c));
                };
                if has_channels[j] {
                    return Err(syntax(format!("a second 'CHANNELS' for joint '{}'", joints[j].name), l, c));
                }
                has_channels[j] = true;
                let (nl, nc, nt) = t.next("a channel count")?;
                let count: usize = match nt.parse() {
                    Ok(n) if n <= 6 => n,
                    _ => return Err(syntax(format!("channel count must be 0 to 6, found '{}'", show(nt.as_bytes())), nl, nc)),
                };
                for _ in 0..count {
                    let (chl, chc, ch) = t.next("a channel name")?;
                    let Some(kind) = Channel::parse(ch.as_bytes()) else {
                        return Err(syntax(
                            format!("unknown channel '{}' (expected X/Y/Z position or rotation)", show(ch.as_bytes())),
                            chl,
                            chc,
                        ));
                    };
                    if joints[j].channels.contains(&kind) {
                        return Err(syntax(format!("channel {} listed twice", kind.name()), chl, chc));
                    }
                    joints[j].channels.push(kind);
                }
            }
            "END" => {
                let (sl, sc, site) = t.next("'Site'")?;
                if !site.eq_ignore_ascii_case("Site") {
                    return Err(syntax(format!("expected 'End Site', found 'End {}'", show(site.as_bytes())), sl, sc));
                }
                let Some(Some(parent)) = stack.last().copied() else {
                    return Err(syntax("'End Site' outside of a joint".into(), l, c));
                };
                // "End Site {" with the brace on the same line, as for ROOT and JOINT
                if t.rest_of_line().last().is_none_or(|(_, s)| s != "{") {
                    t.expect("{")?;
                }
                joints[parent].end_sites.push([0.0; 3]);
                stack.push(None);
            }
            "}" => {
                if stack.pop().is_none() {
                    return Err(syntax("'}' without a matching '{'".into(), l, c));
                }
            }
            "MOTION" => {
                if !stack.is_empty() {
                    return Err(syntax(format!("'MOTION' with {} unclosed '{{'", stack.len()), l, c));
                }
                if joints.is_empty() {
                    return Err(syntax("'MOTION' before any ROOT".into(), l, c));
                }
                break;
            }
            "{" => return Err(syntax("'{' without a joint".into(), l, c)),
            _ => {
                return Err(syntax(
                    format!("expected 'ROOT', 'JOINT', 'End Site', '}}' or 'MOTION', found '{}'", show(word.as_bytes())),
                    l,
                    c,
                ))
            }
        }
    }
    let n_channels = joints.iter().map(|j| j.channels.len()).sum();
    // Frames: N
    let (fl, fc, fw) = t.next("'Frames:'")?;
    if fw.eq_ignore_ascii_case("Frames") {
        t.expect(":")?;
    } else if !fw.eq_ignore_ascii_case("Frames:") {
        return Err(syntax(format!("expected 'Frames:', found '{}'", show(fw.as_bytes())), fl, fc));
    }
    let (nl, nc, nt) = t.next("the frame count")?;
    let frames_declared: u64 = nt
        .parse()
        .map_err(|_| syntax(format!("frame count must be a whole number, found '{}'", show(nt.as_bytes())), nl, nc))?;
    // Frame Time: t
    let (tl, tc, tw) = t.next("'Frame Time:'")?;
    if !tw.eq_ignore_ascii_case("Frame") {
        return Err(syntax(format!("expected 'Frame Time:', found '{}'", show(tw.as_bytes())), tl, tc));
    }
    let (tl2, tc2, tw2) = t.next("'Time:'")?;
    if tw2.eq_ignore_ascii_case("Time") {
        t.expect(":")?;
    } else if !tw2.eq_ignore_ascii_case("Time:") {
        return Err(syntax(format!("expected 'Frame Time:', found 'Frame {}'", show(tw2.as_bytes())), tl2, tc2));
    }
    let (vl, vc, vt) = t.next("the frame time")?;
    let frame_time = parse_f64_any(vt.as_bytes(), vl, vc)?;
    if frame_time <= 0.0 {
        return Err(syntax(format!("frame time must be positive, found '{vt}'"), vl, vc));
    }
    if !(1.0 / frame_time).is_finite() {
        // below ~5.6e-309 the frame rate 1/frame_time overflows to infinity
        return Err(syntax(format!("frame time '{vt}' is too small: the frame rate would be infinite"), vl, vc));
    }
    if t.pos < t.line.len() {
        let (c, s) = t.line[t.pos].clone();
        return Err(syntax(format!("unexpected '{}' after the frame time", show(s.as_bytes())), vl, c));
    }
    Ok(Header {
        joints,
        n_channels,
        frames_declared,
        frames_line: nl,
        frame_time,
        frame_time_text: vt,
        header_lines: vl,
        frame_time_column: vc as u64,
    })
}

/// Streams the frame lines after the header into `sink`.
pub fn read_data<R: Read, S: FrameSink>(
    r: &mut LineReader<R>,
    header: &Header,
    sink: &mut S,
) -> Result<DataInfo, CoreError> {
    let k = header.n_channels;
    let mut row = vec![0.0; k];
    let mut frames = 0u64;
    let mut last_line = header.header_lines;
    while let Some((no, line)) = r.next_line()? {
        if is_blank(line) {
            continue;
        }
        if k == 0 {
            return Err(ParseError::new(ErrorKind::TokenCount, "values on a frame line, but the skeleton has no channels", no, 1).into());
        }
        parse_row(line, 0, &mut row, no, "channel values")?;
        sink.frame(&row);
        if let Some(why) = sink.refused() {
            return Err(ParseError::new(ErrorKind::TooLarge, why, no, 0).into());
        }
        frames += 1;
        last_line = no;
    }
    let declared = header.frames_declared;
    let mut warnings = Vec::new();
    if frames != declared {
        let diff = frames.abs_diff(declared);
        let msg = format!("the header declares {declared} frames (line {}) but the data holds {frames}", header.frames_line);
        if diff == 1 {
            warnings.push(msg);
        } else {
            return Err(ParseError::new(ErrorKind::FrameCount, msg, last_line, 0).into());
        }
    }
    Ok(DataInfo { frames, last_line, warnings })
}

/// Header and data in one pass.
pub fn parse<R: Read, S: FrameSink>(src: R, sink: &mut S) -> Result<(Header, DataInfo), CoreError> {
    let mut r = LineReader::new(src);
    let h = read_header(&mut r)?;
    let d = read_data(&mut r, &h, sink)?;
    Ok((h, d))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Collect;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Bip01 L Thigh\n\t{\n\t\tOFFSET 1 -2 0\n\t\tCHANNELS 3 Xrotation Zrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -3 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.0083333\n1 2 3 4 5 6 7 8 9\r\n1e1 2 3 4 5 6 7 8 -9.5E-1\n";

    #[test]
    fn parses_small_file() {
        let mut sink = Collect::default();
        let (h, d) = parse(SMALL.as_bytes(), &mut sink).unwrap();
        assert_eq!(h.joints.len(), 2);
        assert_eq!(h.joints[1].name, "Bip01 L Thigh");
        assert_eq!(h.joints[1].parent, Some(0));
        assert_eq!(h.joints[1].end_sites, vec![[0.0, -3.0, 0.0]]);
        assert_eq!(h.n_channels, 9);
        assert_eq!(h.frame_time_text, "0.0083333");
        assert_eq!(d.frames, 2);
        assert_eq!(sink.data[9], 10.0);
        assert_eq!(sink.data[17], -0.95);
    }

    #[test]
    fn frame_count_mismatch() {
        let one_short = SMALL.replace("Frames: 2", "Frames: 3");
        let (_, d) = parse(one_short.as_bytes(), &mut Collect::default()).unwrap();
        assert_eq!(d.warnings.len(), 1);
        let e = parse(SMALL.replace("Frames: 2", "Frames: 5").as_bytes(), &mut Collect::default()).unwrap_err();
        assert!(matches!(e, CoreError::Parse(ParseError { kind: ErrorKind::FrameCount, .. })));
    }

    #[test]
    fn end_site_brace_on_its_line_and_tiny_frame_time() {
        let same_line = SMALL.replace("End Site\n\t\t{", "End Site {");
        assert!(same_line.contains("End Site {"));
        let (h, _) = parse(same_line.as_bytes(), &mut Collect::default()).unwrap();
        assert_eq!(h.joints[1].end_sites, vec![[0.0, -3.0, 0.0]]);
        // 1 / 1e-320 overflows: refused here rather than an infinite frame rate downstream
        let tiny = SMALL.replace("Frame Time: 0.0083333", "Frame Time: 1e-320");
        match parse(tiny.as_bytes(), &mut Collect::default()).unwrap_err() {
            CoreError::Parse(p) => assert_eq!((p.kind, p.line, p.column), (ErrorKind::Syntax, 18, 13)),
            e => panic!("{e}"),
        }
    }

    #[test]
    fn absurd_frame_time_is_refused_with_its_line() {
        let huge = SMALL.replace("Frame Time: 0.0083333", "Frame Time: 1e308");
        let (h, _) = parse(huge.as_bytes(), &mut Collect::default()).unwrap(); // readable, with a rate given
        let e = h.check_frame_time().unwrap_err();
        assert_eq!((e.kind, e.line, e.column), (ErrorKind::Number, 18, 13));
        assert!(SMALL.contains("0.0083333"));
        let (h, _) = parse(SMALL.as_bytes(), &mut Collect::default()).unwrap();
        h.check_frame_time().unwrap();
        let one_fps = SMALL.replace("Frame Time: 0.0083333", "Frame Time: 1.0");
        parse(one_fps.as_bytes(), &mut Collect::default()).unwrap().0.check_frame_time().unwrap();
    }

    #[test]
    fn names_are_bounded_and_wide_skeletons_linear() {
        let long = SMALL.replace("ROOT Hips", &format!("ROOT {}", "n".repeat(MAX_NAME_BYTES + 1)));
        match parse(long.as_bytes(), &mut Collect::default()).unwrap_err() {
            CoreError::Parse(p) => assert_eq!((p.kind, p.line, p.column), (ErrorKind::Syntax, 2, 6)),
            e => panic!("{e}"),
        }
        // 100,000 joints in one flat level: the duplicate-name check is a hash set, not a scan
        let n = 100_000;
        let mut text = String::from("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n");
        for i in 0..n {
            text.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n}}\n"));
        }
        text.push_str("}\nMOTION\nFrames: 0\nFrame Time: 0.01\n");
        let (h, d) = parse(text.as_bytes(), &mut Collect::default()).unwrap();
        assert_eq!((h.joints.len(), h.n_channels, d.frames), (n + 1, n + 3, 0));
        let dup = text.replace("JOINT j7\n", "JOINT j3\n");
        assert!(parse(dup.as_bytes(), &mut Collect::default()).is_err());
    }

    #[test]
    fn bare_cr_file_reads_like_lf() {
        let cr = SMALL.replace("\r\n", "\n").replace('\n', "\r");
        let (h, d) = parse(cr.as_bytes(), &mut Collect::default()).unwrap();
        assert_eq!((h.joints.len(), d.frames, h.header_lines), (2, 2, 18));
    }

    #[test]
    fn unbalanced_braces() {
        let bad = SMALL.replace("\t}\n}\nMOTION", "\t}\nMOTION");
        let e = parse(bad.as_bytes(), &mut Collect::default()).unwrap_err();
        match e {
            CoreError::Parse(p) => assert_eq!((p.kind, p.line), (ErrorKind::Syntax, 15)),
            _ => panic!(),
        }
    }

    #[test]
    fn frames_over_the_limit_are_an_error_not_an_abort() {
        let mut text = String::from("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n");
        text.push_str(" End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1000000000\nFrame Time: 0.01\n");
        for _ in 0..100 {
            text.push_str("1 2 3\n");
        }
        let e = parse(text.as_bytes(), &mut Collect::with_limit(50 * 3 * 8)); // 50 frames fit, the 51st (line 64) not
        match e {
            Err(CoreError::Parse(p)) => assert_eq!((p.kind, p.line), (ErrorKind::TooLarge, 14 + 50)),
            other => panic!("expected a too-large error, got {:?}", other.map(|_| ())),
        }
    }
}
