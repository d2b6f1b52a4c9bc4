//! Which response peaks are checkerboard X-junctions, and along which two edge lines.
//!
//! The intensity on a circle around an X-junction alternates dark, bright, dark, bright: exactly
//! four sign changes about the local mean level, and, because the two edges are straight lines
//! through the junction (locally, even under lens distortion and perspective), opposite sign
//! changes are half a turn apart. Their angles give the two edge lines. Text, texture and the
//! L-junctions at a board edge without a white margin fail this test.

use super::plane::Plane;
use std::f64::consts::PI;

/// A candidate corner: position in pixels and the two edge lines through it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Junction {
    pub x: f64,
    pub y: f64,
    /// Angles of the two edge lines in [0, pi), radians, x right, y down.
    pub lines: [f64; 2],
    /// Mean intensity on the circle: the local level half-way between dark and bright squares.
    pub mid: f32,
    /// Mean absolute deviation from `mid` on the circle (grey levels).
    pub contrast: f32,
}

const SAMPLES: usize = 48;

/// (cos, sin) of the sample angles 2 pi k / SAMPLES, computed once.
fn circle() -> &'static [(f64, f64); SAMPLES] {
    static TABLE: std::sync::OnceLock<[(f64, f64); SAMPLES]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|k| {
            let t = 2.0 * PI * k as f64 / SAMPLES as f64;
            (t.cos(), t.sin())
        })
    })
}

/// Wraps an angle into (-pi, pi].
#[inline]
pub(crate) fn wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Difference between two undirected line angles, in [0, pi/2].
#[inline]
pub(crate) fn line_angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

/// Tests (x, y) with a circle of `radius` pixels on the smoothed image; `None` if it is not an
/// X-junction with at least `min_contrast` grey levels of contrast.
pub(crate) fn classify(smooth: &Plane, x: f64, y: f64, radius: f64, min_contrast: f32) -> Option<Junction> {
    if !smooth.inside(x, y, radius + 1.0) {
        return None;
    }
    let mut raw = [0f32; SAMPLES];
    for (v, &(c, s)) in raw.iter_mut().zip(circle()) {
        *v = smooth.sample(x + radius * c, y + radius * s);
    }
    // A [1 2 1] smoothing along the circle keeps pixel noise from adding sign changes.
    let mut prof = [0f32; SAMPLES];
    for k in 0..SAMPLES {
        prof[k] = 0.25 * raw[(k + SAMPLES - 1) % SAMPLES] + 0.5 * raw[k] + 0.25 * raw[(k + 1) % SAMPLES];
    }
    let mid = prof.iter().sum::<f32>() / SAMPLES as f32;
    let dev = prof.map(|v| v - mid);
    let contrast = dev.iter().map(|v| v.abs()).sum::<f32>() / SAMPLES as f32;
    if contrast < min_contrast {
        return None;
    }
    // Sign changes between samples k and k + 1: (k, position in samples).
    let mut crossings = [(0usize, 0f64); 4];
    let mut n = 0;
    for k in 0..SAMPLES {
        let (a, b) = (dev[k], dev[(k + 1) % SAMPLES]);
        if (a < 0.0) != (b < 0.0) {
            if n == 4 {
                return None;
            }
            crossings[n] = (k, k as f64 + (a / (a - b)) as f64);
            n += 1;
        }
    }
    if n != 4 {
        return None;
    }
    // Each of the four sectors (the samples after one sign change up to the next) must be
    // clearly dark or bright, not a sliver of noise.
    for s in 0..4 {
        let (ka, a) = crossings[s];
        let (kb, b) = crossings[(s + 1) % 4];
        let span = (b - a).rem_euclid(SAMPLES as f64) * 2.0 * PI / SAMPLES as f64;
        if span < 0.25 {
            return None;
        }
        let count = (kb + SAMPLES - ka) % SAMPLES;
        let peak = (1..=count).map(|d| dev[(ka + d) % SAMPLES].abs()).fold(0f32, f32::max);
        if peak < 0.3 * contrast {
            return None;
        }
    }
    let crossings = crossings.map(|(_, c)| c * 2.0 * PI / SAMPLES as f64);
    let mut lines = [0.0; 2];
    for (l, line) in lines.iter_mut().enumerate() {
        let (a, b) = (crossings[l], crossings[l + 2]);
        let opposite = wrap(b - a - PI);
        if opposite.abs() > 0.6 {
            return None;
        }
        *line = (a + 0.5 * opposite).rem_euclid(PI);
    }
    if line_angle_diff(lines[0], lines[1]) < 0.3 {
        return None;
    }
    Some(Junction { x, y, lines, mid, contrast })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An X-junction at (cx, cy) whose edges are the lines at angles a and b.
    fn junction_image(cx: f64, cy: f64, a: f64, b: f64) -> Plane {
        let (w, h) = (41, 41);
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                let s1 = dx * a.sin() - dy * a.cos();
                let s2 = dx * b.sin() - dy * b.cos();
                data.push(if (s1 > 0.0) == (s2 > 0.0) { 210.0 } else { 30.0 });
            }
        }
        Plane { width: w, height: h, data }.gaussian(1.0)
    }

    #[test]
    fn finds_both_edge_lines_of_an_oblique_junction() {
        let (a, b) = (0.3, 1.4);
        let img = junction_image(20.3, 19.6, a, b);
        let j = classify(&img, 20.0, 20.0, 5.0, 5.0).expect("a junction");
        let mut got = j.lines;
        got.sort_by(f64::total_cmp);
        // The circle is centred 0.4 px off the junction and sampled every 7.5 degrees: 0.1 rad.
        assert!(line_angle_diff(got[0], a) < 0.1 && line_angle_diff(got[1], b) < 0.1, "{got:?}");
    }

    #[test]
    fn rejects_a_straight_edge_and_a_flat_patch() {
        let data: Vec<f32> = (0..41).flat_map(|_| (0..41).map(|x| if x < 20 { 200.0 } else { 40.0 })).collect();
        let edge = Plane { width: 41, height: 41, data };
        assert!(classify(&edge, 20.0, 20.0, 5.0, 5.0).is_none());
        let flat = Plane { width: 41, height: 41, data: vec![100.0; 41 * 41] };
        assert!(classify(&flat, 20.0, 20.0, 5.0, 5.0).is_none());
    }
}
