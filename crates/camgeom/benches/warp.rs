//! The warp engine alone (no Python): 1920x1080 RGB uint8, bilinear, constant border, 1 and 2
//! threads, for two homographies: the one of benchmarks/bench_warp.py (rotated, with a fifth
//! of the output outside the source), and a sub-pixel shift (every pixel through the kernel:
//! the kernel's and the point computation's own speed).
//! Usage: cargo bench -p camgeom --bench warp [-- THREADS]

use camgeom::image::Image;

use camgeom::warp::{warp_perspective, WarpOptions};
use nalgebra::Matrix3;
use std::time::Instant;

fn main() {
    let (w, h) = (1920, 1080);
    let mut state = 1u32;
    let data: Vec<u8> = (0..w * h * 3)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as u8
        })
        .collect();
    let src = Image::from_vec(data, w, h, 3).unwrap();
    let cases = [
        ("rotated", Matrix3::new(0.92, 0.08, 40.0, -0.06, 0.95, 30.0, 2e-5, 1e-5, 1.0)),
        ("shifted", Matrix3::new(1.0, 0.0, 0.3, 0.0, 1.0, 0.4, 0.0, 0.0, 1.0)),
    ];
    // `cargo bench -p camgeom --bench warp -- N` measures N threads only.
    let counts: Vec<usize> = match std::env::args().nth(1).and_then(|a| a.parse().ok()) {
        Some(n) => vec![n],
        None => vec![1, 2],
    };
    for (name, hm) in cases {
        for &threads in &counts {
            let opts = WarpOptions { threads, ..WarpOptions::default() };
            let mut times: Vec<f64> = (0..21)
                .map(|_| {
                    let t = Instant::now();
                    std::hint::black_box(warp_perspective(&src.view(), &hm, w, h, &opts).unwrap());
                    t.elapsed().as_secs_f64()
                })
                .collect();
            times.sort_by(f64::total_cmp);
            // The minimum is the least disturbed by other processes on a shared machine.
            let (best, median) = (times[0], times[times.len() / 2]);
            let mps = |t: f64| (w * h) as f64 / t / 1e6;
            println!("{name} threads {threads}: best {:.2} ms ({:.0} MP/s), median {:.2} ms", best * 1e3, mps(best), median * 1e3);
        }
    }
}
