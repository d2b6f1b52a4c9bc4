//! A marker's bits, read through the perspective of its quadrilateral.

use crate::checkerboard::local_homography::LocalHomography;
use crate::checkerboard::plane::Plane;

/// Fraction of each cell's side left out on each side when its level is measured (the cell's
/// edges are blurred and the quadrilateral is off by up to a pixel; OpenCV leaves out 0.13).
const MARGIN: f64 = 0.2;

/// The inner bits (row-major from `quad[0]`, first bit most significant, 1 = white) of a marker
/// of `bits x bits` inside a one-cell black border whose outline is `quad` (clockwise on screen),
/// if the cells have contrast and at most `max_border_errors` border cells are white.
pub(super) fn read(image: &Plane, quad: &[[f64; 2]; 4], bits: usize, max_border_errors: usize) -> Option<u64> {
    let s = bits + 2;
    let sf = s as f64;
    let grid = [[0.0, 0.0], [sf, 0.0], [sf, sf], [0.0, sf]];
    let h = LocalHomography::fit(&grid, quad)?;
    // Samples per cell side: enough to average pixel noise, more for large cells.
    let side = (0..4).map(|k| (quad[(k + 1) % 4][0] - quad[k][0]).hypot(quad[(k + 1) % 4][1] - quad[k][1])).sum::<f64>() / 4.0;
    let per = ((side / sf * (1.0 - 2.0 * MARGIN)).round() as usize).clamp(2, 5);
    let mut cells = vec![0f32; s * s];
    for cy in 0..s {
        for cx in 0..s {
            let mut acc = 0f32;
            for sy in 0..per {
                for sx in 0..per {
                    let fx = MARGIN + (1.0 - 2.0 * MARGIN) * (sx as f64 + 0.5) / per as f64;
                    let fy = MARGIN + (1.0 - 2.0 * MARGIN) * (sy as f64 + 0.5) / per as f64;
                    let [x, y] = h.map(cx as f64 + fx, cy as f64 + fy)?;
                    if !image.inside(x, y, 0.0) {
                        return None;
                    }
                    acc += image.sample(x, y);
                }
            }
            cells[cy * s + cx] = acc / (per * per) as f32;
        }
    }
    let t = two_level_threshold(&cells)?;
    let mut border_errors = 0;
    let mut code = 0u64;
    for cy in 0..s {
        for cx in 0..s {
            let white = cells[cy * s + cx] > t;
            if cx == 0 || cy == 0 || cx == s - 1 || cy == s - 1 {
                border_errors += white as usize;
            } else {
                code = (code << 1) | white as u64;
            }
        }
    }
    (border_errors <= max_border_errors).then_some(code)
}

/// The level between the dark and the bright cells (iterated means, as Ridler and Calvard), if
/// the two are at least 20 grey levels apart (a printed marker's black and white always are).
fn two_level_threshold(v: &[f32]) -> Option<f32> {
    let (lo, hi) = v.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if hi - lo < 20.0 {
        return None;
    }
    let mut t = 0.5 * (lo + hi);
    for _ in 0..10 {
        let (mut s0, mut n0, mut s1, mut n1) = (0f32, 0, 0f32, 0);
        for &x in v {
            if x > t {
                s1 += x;
                n1 += 1;
            } else {
                s0 += x;
                n0 += 1;
            }
        }
        let next = 0.5 * (s0 / n0.max(1) as f32 + s1 / n1.max(1) as f32);
        if (next - t).abs() < 0.5 {
            t = next;
            break;
        }
        t = next;
    }
    // The two levels must differ clearly (a marker's bits, not noise on a uniform patch) and hold
    // most of the cells' variance (printed cells are black or white; texture has every level
    // between): Otsu's separability, 0.9 and more for markers with cells of a few pixels.
    let (dark, bright): (Vec<f32>, Vec<f32>) = v.iter().partition(|&&x| x <= t);
    let mean = |a: &[f32]| a.iter().sum::<f32>() / a.len().max(1) as f32;
    if dark.is_empty() || bright.is_empty() || mean(&bright) - mean(&dark) < 20.0 {
        return None;
    }
    let all = mean(v);
    let total: f32 = v.iter().map(|x| (x - all).powi(2)).sum();
    let (p0, p1) = (dark.len() as f32, bright.len() as f32);
    let between = p0 * p1 / (p0 + p1) * (mean(&bright) - mean(&dark)).powi(2);
    (between >= 0.7 * total).then_some(t)
}
