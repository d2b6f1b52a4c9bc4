//! Scale-space extrema of the difference of Gaussians, refined to sub-pixel and sub-scale
//! position by Newton's method on the local quadratic (Brown and Lowe 2002), with Lowe's contrast
//! and edge tests.

use super::pyramid::Octave;
use rayon::prelude::*;

/// Samples this close to an octave's border are not searched (the refinement and the
/// orientation window need the neighbourhood).
pub(crate) const BORDER: usize = 5;
/// Newton steps before a candidate that keeps moving is given up.
const MAX_STEPS: usize = 5;

/// A refined extremum, in its octave's sample units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extremum {
    /// Index into the pyramid's octaves.
    pub octave: usize,
    /// The difference layer (1..=layers) it was found in after refinement; its Gaussian level
    /// of the same index holds the orientation and descriptor samples.
    pub layer: usize,
    pub x: f64,
    pub y: f64,
    /// Scale in octave samples: `sigma0 2^((layer + offset) / layers)`.
    pub sigma: f64,
    /// |D| at the refined position (intensity units of [0, 1] images).
    pub response: f64,
}

pub(crate) struct DetectParams {
    pub layers: usize,
    pub sigma0: f64,
    pub contrast_threshold: f64,
    pub edge_threshold: f64,
}

#[inline(always)]
fn is_extremum(dog: &[super::plane::Plane], i: usize, x: usize, y: usize, thr: f32) -> bool {
    let w = dog[i].w;
    let v = dog[i].data[y * w + x];
    if !(v.abs() > thr) {
        return false;
    }
    let (lo, hi) = (y * w + x - w - 1, y * w + x + w + 1);
    let _ = hi;
    for l in [i - 1, i, i + 1] {
        let d = &dog[l].data;
        for r in 0..3 {
            let s = lo + r * w;
            let n = &d[s..s + 3];
            if v > 0.0 {
                if n[0] > v || n[1] > v || n[2] > v {
                    return false;
                }
            } else if n[0] < v || n[1] < v || n[2] < v {
                return false;
            }
        }
    }
    true
}

/// The extrema of one octave, in row order of each layer.
pub(crate) fn find(oct: &Octave, octave: usize, p: &DetectParams) -> Vec<Extremum> {
    let (w, h) = (oct.dog[0].w, oct.dog[0].h);
    if w <= 2 * BORDER || h <= 2 * BORDER {
        return Vec::new();
    }
    // A candidate must pass half the final contrast test before refinement (Lowe's prefilter).
    let thr = (0.5 * p.contrast_threshold / p.layers as f64) as f32;
    let rows: Vec<(usize, usize)> = (1..=p.layers).flat_map(|l| (BORDER..h - BORDER).map(move |y| (l, y))).collect();
    rows.par_chunks(8)
        .flat_map_iter(|chunk| {
            let mut out = Vec::new();
            for &(l, y) in chunk {
                for x in BORDER..w - BORDER {
                    if is_extremum(&oct.dog, l, x, y, thr) {
                        if let Some(e) = refine(oct, octave, l, x, y, p) {
                            out.push(e);
                        }
                    }
                }
            }
            out
        })
        .collect()
}

/// Newton refinement of the candidate at sample (x, y) of difference layer `l`; `None` if it
/// leaves the octave, keeps moving, lacks contrast or lies on an edge.
fn refine(oct: &Octave, octave: usize, mut l: usize, mut x: usize, mut y: usize, p: &DetectParams) -> Option<Extremum> {
    let (w, h) = (oct.dog[0].w, oct.dog[0].h);
    let mut step = [0.0f64; 3];
    let mut grad = [0.0f64; 3];
    let mut converged = false;
    let mut hess = [[0.0f64; 3]; 3];
    for _ in 0..MAX_STEPS {
        let at = |dl: isize, dx: isize, dy: isize| -> f64 {
            let d = &oct.dog[(l as isize + dl) as usize];
            d.at((x as isize + dx) as usize, (y as isize + dy) as usize) as f64
        };
        let v = at(0, 0, 0);
        grad = [0.5 * (at(0, 1, 0) - at(0, -1, 0)), 0.5 * (at(0, 0, 1) - at(0, 0, -1)), 0.5 * (at(1, 0, 0) - at(-1, 0, 0))];
        let dxx = at(0, 1, 0) + at(0, -1, 0) - 2.0 * v;
        let dyy = at(0, 0, 1) + at(0, 0, -1) - 2.0 * v;
        let dss = at(1, 0, 0) + at(-1, 0, 0) - 2.0 * v;
        let dxy = 0.25 * (at(0, 1, 1) - at(0, -1, 1) - at(0, 1, -1) + at(0, -1, -1));
        let dxs = 0.25 * (at(1, 1, 0) - at(1, -1, 0) - at(-1, 1, 0) + at(-1, -1, 0));
        let dys = 0.25 * (at(1, 0, 1) - at(1, 0, -1) - at(-1, 0, 1) + at(-1, 0, -1));
        hess = [[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]];
        step = solve3(&hess, &grad)?.map(|v| -v);
        if step.iter().all(|s| s.abs() < 0.5) {
            converged = true;
            break;
        }
        if step.iter().any(|s| !(s.abs() < 1e6)) {
            return None;
        }
        let nx = x as isize + step[0].round() as isize;
        let ny = y as isize + step[1].round() as isize;
        let nl = l as isize + step[2].round() as isize;
        if nl < 1 || nl > p.layers as isize || nx < BORDER as isize || nx >= (w - BORDER) as isize || ny < BORDER as isize || ny >= (h - BORDER) as isize {
            return None;
        }
        (x, y, l) = (nx as usize, ny as usize, nl as usize);
    }
    if !converged {
        return None;
    }
    let v = oct.dog[l].at(x, y) as f64;
    let contrast = v + 0.5 * (grad[0] * step[0] + grad[1] * step[1] + grad[2] * step[2]);
    if contrast.abs() * (p.layers as f64) < p.contrast_threshold {
        return None;
    }
    // Ratio of principal curvatures (Harris-like): tr^2 / det < (r + 1)^2 / r.
    let (dxx, dyy, dxy) = (hess[0][0], hess[1][1], hess[0][1]);
    let tr = dxx + dyy;
    let det = dxx * dyy - dxy * dxy;
    let r = p.edge_threshold;
    if det <= 0.0 || tr * tr * r >= (r + 1.0) * (r + 1.0) * det {
        return None;
    }
    Some(Extremum {
        octave,
        layer: l,
        x: x as f64 + step[0],
        y: y as f64 + step[1],
        sigma: p.sigma0 * 2f64.powf((l as f64 + step[2]) / p.layers as f64),
        response: contrast.abs(),
    })
}

/// Solve the symmetric 3x3 system `a z = b` by Cramer's rule; `None` if singular.
fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(a);
    if !(d.abs() > 1e-300) {
        return None;
    }
    let mut z = [0.0; 3];
    for (c, zc) in z.iter_mut().enumerate() {
        let mut m = *a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *zc = det3(&m) / d;
    }
    Some(z)
}
