//! cargo run --release -p fmcore --example amc_throughput -- FILE.amc...
//! The bone layout is taken from each file's first frame (enough for timing).
use fmcore::{amc, FrameSink};
use std::time::Instant;

struct Null;
impl FrameSink for Null {
    fn frame(&mut self, _row: &[f64]) {}
}

fn layout(text: &[u8]) -> amc::Layout {
    let mut bones = Vec::new();
    let mut in_frame = false;
    for line in text.split(|&b| b == b'\n').map(|l| l.strip_suffix(b"\r").unwrap_or(l)) {
        let t: Vec<&[u8]> = line.split(|&b| b == b' ').filter(|t| !t.is_empty() && *t != b"\r").collect();
        if t.is_empty() || t[0][0] == b'#' || t[0][0] == b':' {
            continue;
        }
        if t[0].iter().all(|b| b.is_ascii_digit()) {
            if in_frame {
                break;
            }
            in_frame = true;
            continue;
        }
        bones.push((String::from_utf8_lossy(t[0]).into_owned(), t.len() - 1));
    }
    amc::Layout { bones }
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    let data: Vec<(Vec<u8>, amc::Layout)> = files
        .iter()
        .map(|f| {
            let b = std::fs::read(f).unwrap();
            let l = layout(&b);
            (b, l)
        })
        .collect();
    let total: usize = data.iter().map(|d| d.0.len()).sum();
    for _ in 0..3 {
        let t = Instant::now();
        for (b, l) in &data {
            amc::parse(&b[..], l, &mut Null).unwrap();
        }
        println!("amc parse {:.1} MB/s", total as f64 / 1e6 / t.elapsed().as_secs_f64());
    }
}
