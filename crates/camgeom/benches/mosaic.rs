//! The mosaic compositor alone (no Python): two 800x640 RGB uint8 images placed as graf img1
//! (by its H1to3p) and img3, on their 800x739 canvas, for each blend.
//! Usage: cargo bench -p camgeom --bench mosaic [-- BLEND]   (feather, multiband, ...)

use camgeom::image::Image;
use camgeom::mosaic::{mosaic, Blend, MosaicOptions, Seams};
use nalgebra::Matrix3;
use std::time::Instant;

fn main() {
    let (w, h) = (800, 640);
    let mut state = 1u32;
    let mut noise = || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        state
    };
    let img = |n: &mut dyn FnMut() -> u32| {
        let data: Vec<u8> = (0..w * h * 3).map(|i| ((i / 3 % w) / 4 + (i / 3 / w) / 3) as u8 ^ (n() as u8 & 15)).collect();
        Image::from_vec(data, w, h, 3).unwrap()
    };
    let (a, b) = (img(&mut noise), img(&mut noise));
    let h13 = Matrix3::new(
        7.6285898e-01,
        -2.9922929e-01,
        2.2567123e+02,
        3.3443473e-01,
        1.0143901e+00,
        -7.6999973e+01,
        3.4663091e-04,
        -1.4364524e-05,
        1.0000000e+00,
    );
    let which = std::env::args().nth(1).unwrap_or_default();
    let cases = [
        ("feather", Blend::Feather, Seams::None),
        ("multiband", Blend::MultiBand { levels: 5 }, Seams::Distance),
        ("multiband-none", Blend::MultiBand { levels: 5 }, Seams::None),
    ];
    for (name, blend, seams) in cases {
        if !which.is_empty() && which != name {
            continue;
        }
        let opts = MosaicOptions { blend, seams: Some(seams), ..MosaicOptions::default() };
        let mut times: Vec<f64> = (0..15)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(mosaic(&[a.view(), b.view()], &[h13, Matrix3::identity()], &opts, None).unwrap());
                t.elapsed().as_secs_f64()
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!("{name}: best {:.2} ms, median {:.2} ms", times[0] * 1e3, times[times.len() / 2] * 1e3);
    }
}
