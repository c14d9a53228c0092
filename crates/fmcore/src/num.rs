//! Number parsing for frame lines.
use crate::error::{show, ErrorKind, ParseError};
use crate::limits::MAX_VALUE;
use crate::lines::is_space;

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19,
    1e20, 1e21, 1e22,
];

/// Fast path for plain decimals (`-12.345`): an exact integer mantissa below 2^53
/// divided by an exact power of ten is correctly rounded (Clinger), so this gives
/// the same bits as a full parser. Anything else (exponents, long mantissas,
/// nan/inf, garbage) returns `None` and goes to `fast_float2`.
#[inline(always)]
fn fast_decimal(s: &[u8]) -> Option<(f64, usize)> {
    let n = s.len();
    let mut i = 0;
    let neg = match s.first() {
        Some(b'-') => {
            i = 1;
            true
        }
        Some(b'+') => {
            i = 1;
            false
        }
        _ => false,
    };
    let mut mant: u64 = 0;
    let mut digits = 0usize;
    while i < n {
        let d = s[i].wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        mant = mant.wrapping_mul(10).wrapping_add(d as u64);
        digits += 1;
        i += 1;
    }
    let mut frac = 0usize;
    if i < n && s[i] == b'.' {
        i += 1;
        while i < n {
            let d = s[i].wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            mant = mant.wrapping_mul(10).wrapping_add(d as u64);
            frac += 1;
            i += 1;
        }
        digits += frac;
    }
    if digits == 0 || digits > 19 || frac > 22 || mant > (1u64 << 53) || (i < n && !is_space(s[i])) {
        return None;
    }
    let v = mant as f64 / POW10[frac];
    Some((if neg { -v } else { v }, i))
}

/// Parses one finite f64 of at most [`MAX_VALUE`] in magnitude from a whole token.
pub fn parse_f64(tok: &[u8], line: u64, col: usize) -> Result<f64, ParseError> {
    in_range(parse_f64_any(tok, line, col)?, tok, line, col)
}

/// Parses one finite f64 from a whole token, of any magnitude (callers check their own range).
pub fn parse_f64_any(tok: &[u8], line: u64, col: usize) -> Result<f64, ParseError> {
    match fast_float2::parse_partial::<f64, _>(tok) {
        Ok((v, n)) if n == tok.len() => finite(v, tok, line, col),
        _ => Err(bad_number(tok, line, col)),
    }
}

#[inline]
fn in_range(v: f64, tok: &[u8], line: u64, col: usize) -> Result<f64, ParseError> {
    if v.abs() <= MAX_VALUE {
        Ok(v)
    } else {
        Err(ParseError::new(
            ErrorKind::Number,
            format!("value '{}' is out of range: at most {MAX_VALUE:e} in magnitude (energies would overflow)", show(tok)),
            line,
            col as u64,
        ))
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
        if let Some((v, len)) = fast_decimal(rest) {
            out[k] = in_range(v, &rest[..len], line_no, i + 1)?;
            k += 1;
            i += len;
            continue;
        }
        match fast_float2::parse_partial::<f64, _>(rest) {
            Ok((v, len)) if len > 0 && (len == rest.len() || is_space(rest[len])) => {
                out[k] = in_range(finite(v, &rest[..len], line_no, i + 1)?, &rest[..len], line_no, i + 1)?;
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
    fn fast_path_agrees_with_full_parser() {
        let mut x: u64 = 0x9E3779B97F4A7C15;
        let mut buf = String::new();
        for _ in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 10f64.powi((x % 9) as i32 - 2);
            buf.clear();
            buf.push_str(&format!("{:.*}", (x % 12) as usize, v));
            let a = fast_decimal(buf.as_bytes());
            let b: f64 = fast_float2::parse(&buf).unwrap();
            if let Some((a, len)) = a {
                assert_eq!(len, buf.len());
                assert_eq!(a.to_bits(), b.to_bits(), "{buf}");
            }
        }
        assert_eq!(fast_decimal(b"1e5"), None);
        assert_eq!(fast_decimal(b"."), None);
        assert_eq!(fast_decimal(b"-"), None);
        assert_eq!(fast_decimal(b"12345678901234567890"), None);
        assert_eq!(fast_decimal(b"-0.0").map(|v| v.0.to_bits()), Some((-0.0f64).to_bits()));
    }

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
        let e = parse_row(b"1 1e308 3", 0, &mut out, 4, "values").unwrap_err();
        assert_eq!((e.kind, e.line, e.column), (ErrorKind::Number, 4, 3));
        assert!(e.message.contains("out of range"));
        let e = parse_row(b"1 -9000000000000000 3", 0, &mut out, 1, "values").unwrap_err();
        assert_eq!((e.kind, e.column), (ErrorKind::Number, 3)); // the fast path checks too
        parse_row(b"1e15 -1e15 0", 0, &mut out, 1, "values").unwrap();
        let e = parse_row(b"1 \xff 3", 0, &mut out, 1, "values").unwrap_err();
        assert_eq!(e.kind, ErrorKind::Number);
        assert!(e.message.contains("\\xff"));
    }
}
