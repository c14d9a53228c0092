//! A line reader over any `Read` that hands out borrowed lines from one
//! reusable buffer: memory stays at the longest line (or one chunk), not the file.
//! Lines end at LF, CRLF or a bare CR alike; a line longer than
//! [`MAX_LINE_BYTES`](crate::limits::MAX_LINE_BYTES) is an error, not a
//! growing buffer. A reader stops at its next chunk when the cancel flag of its
//! thread is set ([`set_thread_cancel`]).
use std::cell::RefCell;
use std::io::{self, Read};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::{CoreError, ErrorKind, ParseError};
use crate::limits::MAX_LINE_BYTES;

const CHUNK: usize = 1 << 18;

/// Set (from any thread) to make the readers that watch it stop.
pub type CancelFlag = Arc<AtomicBool>;

thread_local! {
    static CANCEL: RefCell<Option<CancelFlag>> = const { RefCell::new(None) };
}

/// The flag that line readers made on this thread from now on watch (`None`: none).
pub fn set_thread_cancel(flag: Option<CancelFlag>) {
    CANCEL.with(|c| *c.borrow_mut() = flag);
}

fn thread_cancel() -> Option<CancelFlag> {
    CANCEL.with(|c| c.borrow().clone())
}

pub struct LineReader<R: Read> {
    src: R,
    buf: Vec<u8>,
    start: usize,
    end: usize,
    eof: bool,
    line_no: u64,
    /// The last line ended with CR: a LF right after it belongs to it (CRLF).
    skip_lf: bool,
    cancel: Option<CancelFlag>,
    max_line: usize,
}

impl<R: Read> LineReader<R> {
    pub fn new(src: R) -> Self {
        Self::with_max_line(src, MAX_LINE_BYTES)
    }

    pub fn with_max_line(src: R, max_line: usize) -> Self {
        LineReader {
            src,
            buf: vec![0; CHUNK],
            start: 0,
            end: 0,
            eof: false,
            line_no: 0,
            skip_lf: false,
            cancel: thread_cancel(),
            max_line,
        }
    }

    /// Number of the line last returned (1-based).
    pub fn line_no(&self) -> u64 {
        self.line_no
    }

    /// The next line without its end (LF, CRLF or CR), or `None` at the end.
    pub fn next_line(&mut self) -> Result<Option<(u64, &[u8])>, CoreError> {
        let (s, e) = loop {
            if self.skip_lf && (self.start < self.end || self.eof) {
                if self.start < self.end && self.buf[self.start] == b'\n' {
                    self.start += 1;
                }
                self.skip_lf = false;
            }
            if !self.skip_lf {
                if let Some(pos) = memchr::memchr2(b'\n', b'\r', &self.buf[self.start..self.end]) {
                    let s = self.start;
                    let e = s + pos;
                    self.skip_lf = self.buf[e] == b'\r';
                    self.start = e + 1;
                    break (s, e);
                }
                if self.eof {
                    if self.start < self.end {
                        let s = self.start;
                        self.start = self.end;
                        break (s, self.end);
                    }
                    return Ok(None);
                }
            }
            if self.end - self.start > self.max_line {
                return Err(ParseError::new(
                    ErrorKind::Syntax,
                    format!("a line longer than {} MB: binary data, or not a motion file", self.max_line >> 20),
                    self.line_no + 1,
                    0,
                )
                .into());
            }
            if self.start > 0 {
                self.buf.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
            }
            if self.end == self.buf.len() {
                let n = (self.buf.len() * 2).min(self.max_line + 2).max(self.end + 1);
                self.buf.resize(n, 0);
            }
            if let Some(c) = &self.cancel {
                if c.load(Ordering::Relaxed) {
                    return Err(io::Error::new(io::ErrorKind::Interrupted, "reading was cancelled").into());
                }
            }
            match self.src.read(&mut self.buf[self.end..]) {
                Ok(0) => self.eof = true,
                Ok(n) => self.end += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        };
        self.line_no += 1;
        let mut line = &self.buf[s..e];
        if self.line_no == 1 {
            if let [0xEF, 0xBB, 0xBF, rest @ ..] = line {
                line = rest;
            }
        }
        Ok(Some((self.line_no, line)))
    }
}

#[inline]
pub fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | 0x0b | 0x0c)
}

/// Whitespace-separated tokens of a line with their 1-based columns.
pub fn tokens(line: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < line.len() && is_space(line[i]) {
            i += 1;
        }
        if i >= line.len() {
            return None;
        }
        let s = i;
        while i < line.len() && !is_space(line[i]) {
            i += 1;
        }
        Some((s + 1, &line[s..i]))
    })
}

pub fn is_blank(line: &[u8]) -> bool {
    line.iter().all(|&b| is_space(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_crlf_bom_and_no_final_newline() {
        let data = b"\xEF\xBB\xBFa b\r\n\r\nlast".to_vec();
        let mut r = LineReader::new(&data[..]);
        assert_eq!(r.next_line().unwrap(), Some((1, &b"a b"[..])));
        assert_eq!(r.next_line().unwrap(), Some((2, &b""[..])));
        assert_eq!(r.next_line().unwrap(), Some((3, &b"last"[..])));
        assert_eq!(r.next_line().unwrap(), None);
    }

    fn all_lines(data: &[u8]) -> Vec<(u64, Vec<u8>)> {
        let mut r = LineReader::new(data);
        let mut out = Vec::new();
        while let Some((n, l)) = r.next_line().unwrap() {
            out.push((n, l.to_vec()));
        }
        out
    }

    #[test]
    fn lf_crlf_and_bare_cr_alike() {
        let want = vec![(1, b"a".to_vec()), (2, b"".to_vec()), (3, b"b c".to_vec()), (4, b"d".to_vec())];
        assert_eq!(all_lines(b"a\n\nb c\nd"), want);
        assert_eq!(all_lines(b"a\r\n\r\nb c\r\nd\r\n"), want);
        assert_eq!(all_lines(b"a\r\rb c\rd\r"), want);
        assert_eq!(all_lines(b"a\r\n\rb c\nd"), want); // mixed
        // a CRLF split across two reads is one line end
        let mut data = vec![b'x'; CHUNK - 1];
        data.extend_from_slice(b"\r\ny\n");
        let lines = all_lines(&data);
        assert_eq!((lines.len(), &lines[1].1[..]), (2, &b"y"[..]));
    }

    #[test]
    fn line_length_is_bounded() {
        let data = vec![b'x'; 5000];
        let mut r = LineReader::with_max_line(&data[..], 1000);
        match r.next_line() {
            Err(CoreError::Parse(p)) => assert_eq!((p.kind, p.line), (ErrorKind::Syntax, 1)),
            _ => panic!("a line over the limit must be an error"),
        }
    }

    #[test]
    fn cancel_flag_stops_reading() {
        let flag: CancelFlag = Arc::new(AtomicBool::new(true));
        set_thread_cancel(Some(flag));
        let data = vec![b'x'; 10];
        let mut r = LineReader::new(&data[..]);
        set_thread_cancel(None);
        assert!(matches!(r.next_line(), Err(CoreError::Io(e)) if e.kind() == io::ErrorKind::Interrupted));
    }

    #[test]
    fn long_line_grows_buffer() {
        let mut data = vec![b'x'; 3 * CHUNK + 7];
        data.push(b'\n');
        data.extend_from_slice(b"y\n");
        let mut r = LineReader::new(&data[..]);
        assert_eq!(r.next_line().unwrap().unwrap().1.len(), 3 * CHUNK + 7);
        assert_eq!(r.next_line().unwrap().unwrap().1, b"y");
    }

    #[test]
    fn tokens_with_columns() {
        let t: Vec<_> = tokens(b" ab\tc  d ").collect();
        assert_eq!(t, vec![(2, &b"ab"[..]), (5, &b"c"[..]), (8, &b"d"[..])]);
    }
}
