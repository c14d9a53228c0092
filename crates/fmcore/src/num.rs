//! Number parsing for frame lines.
use crate::error::{show, ErrorKind, ParseError};
use crate::lines::is_space;

/// Parses one finite f64 from a whole token.
pub fn parse_f64(tok: &[u8], line: u64, col: usize) -> Result<f64, ParseError> {
    match fast_float2::parse_partial::<f64, _>(tok) {
        Ok((v, n)) if n == tok.len() => finite(v, tok, line, col),
        _ => Err(bad_number(tok, line, col)),
    }
}

fn finite(v: f64, tok: &[u8], line: u64, col: usize) -> Result<f64, ParseError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ParseError::new(
            ErrorKind::NonFinite,
            format!("value '{}' is not a finite number", show(tok)),
            line,
            col as u64,
        ))
    }
}

fn bad_number(tok: &[u8], line: u64, col: usize) -> ParseError {
    ParseError::new(ErrorKind::Number, format!("malformed number '{}'", show(tok)), line, col as u64)
}

/// Parses exactly `out.len()` numbers from `line[from..]` into `out`.
/// `what` names the values for the message (for example "channel values").
pub fn parse_row(line: &[u8], from: usize, out: &mut [f64], line_no: u64, what: &str) -> Result<(), ParseError> {
    let n = line.len();
    let mut i = from;
    let mut k = 0;
    loop {
        while i < n && is_space(line[i]) {
            i += 1;
        }
        if i >= n {
            break;
        }
        if k == out.len() {
            let extra = crate::lines::tokens(&line[i..]).count();
            return Err(ParseError::new(
                ErrorKind::TokenCount,
                format!("expected {} {what}, found {}", out.len(), k + extra),
                line_no,
                (i + 1) as u64,
            ));
        }
        let rest = &line[i..];
        match fast_float2::parse_partial::<f64, _>(rest) {
            Ok((v, len)) if len > 0 && (len == rest.len() || is_space(rest[len])) => {
                out[k] = finite(v, &rest[..len], line_no, i + 1)?;
                k += 1;
                i += len;
            }
            _ => {
                let end = rest.iter().position(|&b| is_space(b)).unwrap_or(rest.len());
                return Err(bad_number(&rest[..end], line_no, i + 1));
            }
        }
    }
    if k != out.len() {
        return Err(ParseError::new(
            ErrorKind::TokenCount,
            format!("expected {} {what}, found {k}", out.len()),
            line_no,
            0,
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_ok_and_errors() {
        let mut out = [0.0; 3];
        parse_row(b"1 -2.5e1\t.5", 0, &mut out, 1, "values").unwrap();
        assert_eq!(out, [1.0, -25.0, 0.5]);
        let e = parse_row(b"1 2", 0, &mut out, 7, "values").unwrap_err();
        assert_eq!((e.kind, e.line), (ErrorKind::TokenCount, 7));
        let e = parse_row(b"1 2 3 4", 0, &mut out, 1, "values").unwrap_err();
        assert_eq!(e.kind, ErrorKind::TokenCount);
        assert!(e.message.contains("found 4"));
        let e = parse_row(b"1 2x 3", 0, &mut out, 1, "values").unwrap_err();
        assert_eq!((e.kind, e.column), (ErrorKind::Number, 3));
        let e = parse_row(b"1 nan 3", 0, &mut out, 1, "values").unwrap_err();
        assert_eq!((e.kind, e.column), (ErrorKind::NonFinite, 3));
        let e = parse_row(b"1 2 -inf", 0, &mut out, 1, "values").unwrap_err();
        assert_eq!(e.kind, ErrorKind::NonFinite);
        let e = parse_row(b"1 \xff 3", 0, &mut out, 1, "values").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Number);
        assert!(e.message.contains("\\xff"));
    }
}
