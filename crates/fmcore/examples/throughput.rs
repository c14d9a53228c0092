//! cargo run --release -p fmcore --example throughput -- FILE.bvh...
use fmcore::profile::{ChannelSpec, JointSpec, ProfileSpec, Profiler};
use fmcore::{bvh, lines::LineReader, Collect, FrameSink};
use std::time::Instant;

struct Null(u64);
impl FrameSink for Null {
    fn frame(&mut self, row: &[f64]) { self.0 += row.len() as u64; }
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    let bytes: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    let total: usize = bytes.iter().map(|b| b.len()).sum();
    let modes: Vec<String> = std::env::var("MODES").map(|m| m.split(",").map(String::from).collect()).unwrap_or(vec!["parse".into(), "collect".into(), "euler".into(), "euler+quat".into()]);
    for mode in modes.iter().map(|s| s.as_str()) {
        let t = Instant::now();
        for b in &bytes {
            let mut r = LineReader::new(&b[..]);
            let h = bvh::read_header(&mut r).unwrap();
            match mode {
                "parse" => { bvh::read_data(&mut r, &h, &mut Null(0)).unwrap(); }
                "collect" => { bvh::read_data(&mut r, &h, &mut Collect::default()).unwrap(); }
                _ => {
                    let mut channels = vec![]; let mut joints = vec![]; let mut col = 0;
                    for j in &h.joints {
                        let mut axes = vec![];
                        for c in &j.channels { channels.push(ChannelSpec { rotation: c.is_rotation(), scale: 1.0 }); if c.is_rotation() { axes.push((c.axis(), col)); } col += 1; }
                        if !axes.is_empty() && mode == "euler+quat" { joints.push(JointSpec { axes }); }
                    }
                    let mut p = Profiler::new(ProfileSpec { channels, joints, dt: 1.0 / 120.0, curves: false, root: Vec::new(), hop: 0, heading: None, quat_input: false, filter: fmcore::profile::Filter::Paper }).unwrap();
                    bvh::read_data(&mut r, &h, &mut p).unwrap();
                    std::hint::black_box(p.finish());
                }
            }
        }
        let dt = t.elapsed().as_secs_f64();
        println!("{mode:12} {:.1} MB/s", total as f64 / 1e6 / dt);
    }
}
