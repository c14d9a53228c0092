use std::fmt;

/// What went wrong, as a stable name the Python layer maps to an exception class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The file holds no bytes, or nothing but blank lines.
    Empty,
    /// A keyword, brace or structure is not what the format requires.
    Syntax,
    /// A number could not be read.
    Number,
    /// A number is NaN or infinite.
    NonFinite,
    /// A frame line holds the wrong number of values.
    TokenCount,
    /// The `Frames:` header disagrees with the data by more than one frame.
    FrameCount,
    /// AMC frame numbers with a gap or a repeat.
    FrameSequence,
    /// An AMC frame lacks a bone that has degrees of freedom.
    MissingBone,
    /// An AMC frame names a bone the skeleton does not have (ASF/AMC mismatch).
    UnknownBone,
    /// An AMC frame names the same bone twice.
    DuplicateBone,
    /// Bytes that are not UTF-8 where text is required (names, keywords).
    Encoding,
    /// The path is a FIFO, a device, a socket or a folder, not a regular file.
    NotRegular,
    /// The frames would take more memory than the limit allows (or than can be had).
    TooLarge,
}

impl ErrorKind {
    pub fn name(self) -> &'static str {
        match self {
            ErrorKind::Empty => "empty",
            ErrorKind::Syntax => "syntax",
            ErrorKind::Number => "number",
            ErrorKind::NonFinite => "non_finite",
            ErrorKind::TokenCount => "token_count",
            ErrorKind::FrameCount => "frame_count",
            ErrorKind::FrameSequence => "frame_sequence",
            ErrorKind::MissingBone => "missing_bone",
            ErrorKind::UnknownBone => "unknown_bone",
            ErrorKind::DuplicateBone => "duplicate_bone",
            ErrorKind::Encoding => "encoding",
            ErrorKind::NotRegular => "not_regular",
            ErrorKind::TooLarge => "too_large",
        }
    }
}

/// A problem in the bytes of a file, at a 1-based line and column (0 = unknown).
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    pub kind: ErrorKind,
    pub message: String,
    pub line: u64,
    pub column: u64,
}

impl ParseError {
    pub fn new(kind: ErrorKind, message: impl Into<String>, line: u64, column: u64) -> Self {
        ParseError { kind, message: message.into(), line, column }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}", self.line)?;
        if self.column > 0 {
            write!(f, ", column {}", self.column)?;
        }
        write!(f, ": {}", self.message)
    }
}

#[derive(Debug)]
pub enum CoreError {
    Io(std::io::Error),
    Parse(ParseError),
}

impl From<std::io::Error> for CoreError {
    fn from(e: std::io::Error) -> Self {
        CoreError::Io(e)
    }
}

impl From<ParseError> for CoreError {
    fn from(e: ParseError) -> Self {
        CoreError::Parse(e)
    }
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::Io(e) => write!(f, "{e}"),
            CoreError::Parse(e) => write!(f, "{e}"),
        }
    }
}

/// Shows a token as text for an error message, escaping what is not printable UTF-8.
pub fn show(bytes: &[u8]) -> String {
    const MAX: usize = 40;
    let cut = &bytes[..bytes.len().min(MAX)];
    let mut s = String::new();
    for chunk in cut.utf8_chunks() {
        for c in chunk.valid().chars() {
            if c.is_control() {
                s.extend(c.escape_default());
            } else {
                s.push(c);
            }
        }
        for b in chunk.invalid() {
            s.push_str(&format!("\\x{b:02x}"));
        }
    }
    if bytes.len() > MAX {
        s.push_str("...");
    }
    s
}
