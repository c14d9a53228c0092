//! AMC: streaming frames for a bone layout taken from the ASF (parsed in Python).
use std::collections::HashMap;
use std::io::Read;

use crate::error::{show, CoreError, ErrorKind, ParseError};
use crate::lines::{is_blank, is_space, LineReader};
use crate::num::parse_row;
use crate::FrameSink;

/// Bones in column order: (name, number of values on its AMC line).
#[derive(Clone, Debug)]
pub struct Layout {
    pub bones: Vec<(String, usize)>,
}

#[derive(Clone, Debug, Default)]
pub struct Info {
    pub fully_specified: bool,
    /// `Some(true)` for `:DEGREES`, `Some(false)` for `:RADIANS`, `None` if not said.
    pub degrees: Option<bool>,
    pub first_frame: Option<i64>,
    pub frames: u64,
    pub last_line: u64,
    /// Other `:KEYWORD` lines of the header.
    pub keywords: Vec<String>,
}

struct Bone {
    col: usize,
    ndof: usize,
}

fn err(kind: ErrorKind, msg: String, line: u64, col: u64) -> CoreError {
    ParseError::new(kind, msg, line, col).into()
}

fn frame_number(tok: &[u8]) -> Option<i64> {
    if tok.is_empty() || tok.len() > 18 || !tok.iter().all(|b| b.is_ascii_digit()) {
        return None;
    }
    std::str::from_utf8(tok).ok()?.parse().ok()
}

/// Byte equality without a library call: bone names are short.
#[inline(always)]
fn same_name(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x == y)
}

struct Frame {
    line: u64,
    number: i64,
}

pub fn parse<R: Read, S: FrameSink>(src: R, layout: &Layout, sink: &mut S) -> Result<Info, CoreError> {
    let mut r = LineReader::new(src);
    let mut bones: HashMap<Vec<u8>, usize> = HashMap::new();
    let mut table = Vec::with_capacity(layout.bones.len());
    let mut k = 0;
    for (i, (name, ndof)) in layout.bones.iter().enumerate() {
        bones.insert(name.as_bytes().to_vec(), i);
        table.push(Bone { col: k, ndof: *ndof });
        k += ndof;
    }
    let needed: Vec<usize> = (0..table.len()).filter(|&i| table[i].ndof > 0).collect();
    let mut row = vec![0.0; k];
    let mut seen = vec![0u64; table.len()];
    let mut info = Info::default();
    let mut current: Option<Frame> = None;
    let mut any_line = false;
    // bones tend to come in the same order every frame: guess the next one first
    let mut order: Vec<usize> = Vec::new();
    let mut recording = true;
    let mut pos_in_frame = 0usize;

    let close = |frame: &Frame, row: &[f64], seen: &[u64], sink: &mut S, frames: &mut u64| -> Result<(), CoreError> {
        let stamp = *frames + 1;
        for &b in &needed {
            if seen[b] != stamp {
                return Err(err(
                    ErrorKind::MissingBone,
                    format!("frame {} has no line for bone '{}'", frame.number, layout.bones[b].0),
                    frame.line,
                    0,
                ));
            }
        }
        sink.frame(row);
        if let Some(why) = sink.refused() {
            return Err(err(ErrorKind::TooLarge, why.to_string(), frame.line, 0));
        }
        *frames += 1;
        Ok(())
    };

    while let Some((no, line)) = r.next_line()? {
        let Some(start) = line.iter().position(|&b| !is_space(b)) else {
            continue; // blank
        };
        any_line = true;
        let body = &line[start..];
        if body[0] == b'#' {
            continue;
        }
        if body[0] == b':' {
            if current.is_some() || info.frames > 0 {
                return Err(err(ErrorKind::Syntax, format!("header keyword '{}' after the first frame", show(body)), no, start as u64 + 1));
            }
            let kw = String::from_utf8_lossy(body).trim().to_ascii_uppercase();
            match kw.as_str() {
                ":FULLY-SPECIFIED" => info.fully_specified = true,
                ":DEGREES" => info.degrees = Some(true),
                ":RADIANS" => info.degrees = Some(false),
                _ => info.keywords.push(kw),
            }
            continue;
        }
        let end = body.iter().position(|&b| is_space(b)).unwrap_or(body.len());
        let name = &body[..end];
        if let Some(n) = if name[0].is_ascii_digit() { frame_number(name) } else { None } {
            if end != body.len() && !is_blank(&body[end..]) {
                let junk = end + body[end..].iter().position(|&b| !is_space(b)).unwrap_or(0);
                return Err(err(ErrorKind::Syntax, "a frame number must stand alone on its line".into(), no, (start + junk + 1) as u64));
            }
            if let Some(f) = current.take() {
                if f.number + 1 != n {
                    let what = if n == f.number { "repeats".to_string() } else if n > f.number { format!("skips {} frame(s)", n - f.number - 1) } else { "goes backwards".to_string() };
                    return Err(err(ErrorKind::FrameSequence, format!("frame number {n} after {}: the sequence {what}", f.number), no, start as u64 + 1));
                }
                close(&f, &row, &seen, sink, &mut info.frames)?;
                if recording && !order.is_empty() {
                    recording = false;
                }
            } else if info.first_frame.is_none() {
                info.first_frame = Some(n);
            }
            current = Some(Frame { line: no, number: n });
            pos_in_frame = 0;
            continue;
        }
        let Some(_) = current else {
            if std::str::from_utf8(name).is_err() {
                return Err(err(ErrorKind::Encoding, format!("bytes that are not UTF-8 text where a frame number is expected: '{}'", show(name)), no, start as u64 + 1));
            }
            return Err(err(ErrorKind::Syntax, format!("expected a frame number, found '{}'", show(name)), no, start as u64 + 1));
        };
        let guess = if !recording { order.get(pos_in_frame).copied() } else { None };
        let b = match guess {
            Some(g) if same_name(layout.bones[g].0.as_bytes(), name) => g,
            _ => match bones.get(name) {
                Some(&b) => b,
                None => {
                    let shown = show(name);
                    if std::str::from_utf8(name).is_err() {
                        return Err(err(ErrorKind::Encoding, format!("bone name '{shown}' is not UTF-8 text"), no, start as u64 + 1));
                    }
                    return Err(err(
                        ErrorKind::UnknownBone,
                        format!("bone '{shown}' is not in the skeleton (does this AMC belong to that ASF?)"),
                        no,
                        start as u64 + 1,
                    ));
                }
            },
        };
        if recording {
            order.push(b);
        }
        pos_in_frame += 1;
        let stamp = info.frames + 1;
        if seen[b] == stamp {
            return Err(err(ErrorKind::DuplicateBone, format!("bone '{}' appears twice in one frame", layout.bones[b].0), no, start as u64 + 1));
        }
        seen[b] = stamp;
        let bone = &table[b];
        // the bone name goes into the message only on error: no allocation per line
        if let Err(mut e) = parse_row(line, start + end, &mut row[bone.col..bone.col + bone.ndof], no, "values") {
            if e.kind == ErrorKind::TokenCount {
                e.message = e.message.replacen(" values,", &format!(" values for bone '{}',", layout.bones[b].0), 1);
            }
            return Err(e.into());
        }
        info.last_line = no;
    }
    if !any_line {
        return Err(err(ErrorKind::Empty, "the file is empty".into(), 0, 0));
    }
    if let Some(f) = current.take() {
        close(&f, &row, &seen, sink, &mut info.frames)?;
    }
    info.last_line = info.last_line.max(r.line_no());
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Collect;

    fn layout() -> Layout {
        Layout { bones: vec![("root".into(), 6), ("lhipjoint".into(), 0), ("ltibia".into(), 1)] }
    }

    #[test]
    fn parses_frames() {
        let text = "# c\n:FULLY-SPECIFIED\r\n:DEGREES\n1\nroot 1 2 3 4 5 6\nltibia 7\n2\nltibia 8\nroot 0 0 0 0 0 1e-3\n";
        let mut s = Collect::default();
        let info = parse(text.as_bytes(), &layout(), &mut s).unwrap();
        assert_eq!(info.frames, 2);
        assert!(info.fully_specified);
        assert_eq!(info.degrees, Some(true));
        assert_eq!(s.data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.001, 8.0]);
    }

    fn kind(text: &str) -> (ErrorKind, u64) {
        match parse(text.as_bytes(), &layout(), &mut Collect::default()).unwrap_err() {
            CoreError::Parse(p) => (p.kind, p.line),
            e => panic!("{e}"),
        }
    }

    #[test]
    fn errors_name_the_line() {
        assert_eq!(kind("1\nroot 1 2 3 4 5 6\nltibia 1\n3\nroot 1 2 3 4 5 6\nltibia 1\n"), (ErrorKind::FrameSequence, 4));
        assert_eq!(kind("1\nroot 1 2 3 4 5 6\nltibia 1\n1\n"), (ErrorKind::FrameSequence, 4));
        assert_eq!(kind("1\nroot 1 2 3 4 5 6\n2\nroot 1 2 3 4 5 6\nltibia 1\n"), (ErrorKind::MissingBone, 1));
        assert_eq!(kind("1\nroot 1 2 3 4 5 6\nlfoot 1\n"), (ErrorKind::UnknownBone, 3));
        assert_eq!(kind("1\nroot 1 2 3 4 5\nltibia 1\n"), (ErrorKind::TokenCount, 2));
        assert_eq!(kind("1\nroot 1 2 3 4 5 6\nltibia 1\nltibia 2\n"), (ErrorKind::DuplicateBone, 4));
        assert_eq!(kind("root 1 2 3 4 5 6\n"), (ErrorKind::Syntax, 1));
        assert_eq!(kind("\n\n"), (ErrorKind::Empty, 0));
        assert_eq!(kind("\u{ff}\u{fe}garbage\n"), (ErrorKind::Syntax, 1)); // valid UTF-8: syntax
        let e = parse(&b"\xff\xfe\x00garbage\n"[..], &layout(), &mut Collect::default()).unwrap_err();
        assert!(matches!(e, CoreError::Parse(ParseError { kind: ErrorKind::Encoding, line: 1, column: 1, .. })));
        let e = parse(&b"1\nroot 1 2 3 4 5 6\nltibia 1\n 2  x\n"[..], &layout(), &mut Collect::default()).unwrap_err();
        assert!(matches!(e, CoreError::Parse(ParseError { kind: ErrorKind::Syntax, line: 4, column: 5, .. })));
    }
}
