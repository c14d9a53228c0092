//! A line reader over any `Read` that hands out borrowed lines from one
//! reusable buffer: memory stays at the longest line (or one chunk), not the file.
use std::io::{self, Read};

const CHUNK: usize = 1 << 18;

pub struct LineReader<R: Read> {
    src: R,
    buf: Vec<u8>,
    start: usize,
    end: usize,
    eof: bool,
    line_no: u64,
}

impl<R: Read> LineReader<R> {
    pub fn new(src: R) -> Self {
        LineReader { src, buf: vec![0; CHUNK], start: 0, end: 0, eof: false, line_no: 0 }
    }

    /// Number of the line last returned (1-based).
    pub fn line_no(&self) -> u64 {
        self.line_no
    }

    /// The next line without its `\n` (and a `\r` before it), or `None` at the end.
    pub fn next_line(&mut self) -> io::Result<Option<(u64, &[u8])>> {
        let (s, e) = loop {
            if let Some(pos) = memchr::memchr(b'\n', &self.buf[self.start..self.end]) {
                let s = self.start;
                self.start = s + pos + 1;
                break (s, s + pos);
            }
            if self.eof {
                if self.start < self.end {
                    let s = self.start;
                    self.start = self.end;
                    break (s, self.end);
                }
                return Ok(None);
            }
            if self.start > 0 {
                self.buf.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
            }
            if self.end == self.buf.len() {
                let n = self.buf.len() * 2;
                self.buf.resize(n, 0);
            }
            match self.src.read(&mut self.buf[self.end..]) {
                Ok(0) => self.eof = true,
                Ok(n) => self.end += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        };
        self.line_no += 1;
        let mut line = &self.buf[s..e];
        if let [rest @ .., b'\r'] = line {
            line = rest;
        }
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
