//! Marker outlines: dark regions of an adaptive threshold whose convex hull is a quadrilateral.
//!
//! A pixel is dark where it is more than `offset` grey levels below the mean of the window around
//! it (so uneven light does not matter). In a black area wider than the window only a band along
//! its edges is dark, but the band's outer outline is still the area's outline: a marker's black
//! border gives one region whose convex hull is the marker's quadrilateral, whatever the window.

/// Dark pixels (1) of `data` at window `2 r + 1` and `offset` grey levels, from an integral image
/// (in integers: value + offset < sum / n as (value + offset) n < sum).
pub(super) fn threshold(data: &[u8], w: usize, h: usize, integral: &[u32], r: usize, offset: u32) -> Vec<u8> {
    let mut out = vec![0u8; w * h];
    let iw = w + 1;
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let sum = integral[y1 * iw + x1] + integral[y0 * iw + x0] - integral[y0 * iw + x1] - integral[y1 * iw + x0];
            let n = ((y1 - y0) * (x1 - x0)) as u32;
            out[y * w + x] = ((data[y * w + x] as u32 + offset) * n < sum) as u8;
        }
    }
    out
}

/// The (w + 1) x (h + 1) integral image (sums of the pixels above and left of each entry).
pub(super) fn integral(data: &[u8], w: usize, h: usize) -> Vec<u32> {
    let iw = w + 1;
    let mut s = vec![0u32; iw * (h + 1)];
    for y in 0..h {
        let mut row = 0u32;
        for x in 0..w {
            row += data[y * w + x] as u32;
            s[(y + 1) * iw + x + 1] = s[y * iw + x + 1] + row;
        }
    }
    s
}

/// One connected dark region (8-connected): its pixel rows' extents.
struct Region {
    y0: usize,
    x0: usize,
    x1: usize,
    y1: usize,
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        parent[a as usize] = parent[parent[a as usize] as usize];
        a = parent[a as usize];
    }
    a
}

/// Quadrilaterals (corners clockwise on screen, pixels) of the dark regions of `mask` whose
/// mean side is `min_side` pixels or more, that stay `margin` pixels inside the image and whose
/// hull is within `tolerance` (a fraction of the mean side, at least a pixel) of four lines.
pub(super) fn quads(mask: &[u8], w: usize, h: usize, min_side: f64, margin: f64, tolerance: f64) -> Vec<[[f64; 2]; 4]> {
    // Two-pass labelling with union-find.
    let mut labels = vec![0u32; w * h];
    let mut parent: Vec<u32> = vec![0];
    for y in 0..h {
        for x in 0..w {
            if mask[y * w + x] == 0 {
                continue;
            }
            let mut neighbours = [0u32; 4];
            let mut n = 0;
            if x > 0 && labels[y * w + x - 1] != 0 {
                neighbours[n] = labels[y * w + x - 1];
                n += 1;
            }
            if y > 0 {
                for dx in [-1i64, 0, 1] {
                    let xx = x as i64 + dx;
                    if xx >= 0 && (xx as usize) < w && labels[(y - 1) * w + xx as usize] != 0 {
                        neighbours[n] = labels[(y - 1) * w + xx as usize];
                        n += 1;
                    }
                }
            }
            let label = if n == 0 {
                parent.push(parent.len() as u32);
                parent.len() as u32 - 1
            } else {
                let root = neighbours[..n].iter().map(|&l| find(&mut parent, l)).min().unwrap();
                for &l in &neighbours[..n] {
                    let r = find(&mut parent, l);
                    parent[r as usize] = root;
                }
                root
            };
            labels[y * w + x] = label;
        }
    }
    let mut regions: Vec<Option<Region>> = (0..parent.len()).map(|_| None).collect();
    for y in 0..h {
        for x in 0..w {
            let l = labels[y * w + x];
            if l == 0 {
                continue;
            }
            let r = find(&mut parent, l);
            labels[y * w + x] = r;
            let reg = regions[r as usize].get_or_insert(Region { y0: y, x0: x, x1: x, y1: y });
            reg.x0 = reg.x0.min(x);
            reg.x1 = reg.x1.max(x);
            reg.y1 = y;
        }
    }
    let mut out = Vec::new();
    for (label, reg) in regions.iter().enumerate() {
        let Some(reg) = reg else { continue };
        let (bw, bh) = ((reg.x1 - reg.x0 + 1) as f64, (reg.y1 - reg.y0 + 1) as f64);
        // A quadrilateral of mean side min_side spans min_side or more one way, and its sides
        // (a quarter of the longest or more) a fifth of that the other way.
        if bw.max(bh) < min_side || bw.min(bh) < 0.2 * min_side || bw > 0.9 * w as f64 || bh > 0.9 * h as f64 {
            continue;
        }
        let mut points = Vec::with_capacity(2 * (reg.y1 - reg.y0 + 1));
        for y in reg.y0..=reg.y1 {
            let row = &labels[y * w + reg.x0..=y * w + reg.x1];
            let first = row.iter().position(|&l| l as usize == label);
            let last = row.iter().rposition(|&l| l as usize == label);
            if let (Some(a), Some(b)) = (first, last) {
                points.push([(reg.x0 + a) as f64, y as f64]);
                if b != a {
                    points.push([(reg.x0 + b) as f64, y as f64]);
                }
            }
        }
        let rows = points.len();
        for x in reg.x0..=reg.x1 {
            let at = |y: usize| labels[y * w + x] as usize == label;
            let first = (reg.y0..=reg.y1).find(|&y| at(y));
            let last = (reg.y0..=reg.y1).rev().find(|&y| at(y));
            if let (Some(a), Some(b)) = (first, last) {
                points.push([x as f64, a as f64]);
                points.push([x as f64, b as f64]);
            }
        }
        let hull = convex_hull(points[..rows].to_vec());
        if let Some(q) = fit_quad(&hull, min_side, tolerance) {
            let inside =
                q.iter().all(|p| p[0] >= margin && p[1] >= margin && p[0] <= w as f64 - 1.0 - margin && p[1] <= h as f64 - 1.0 - margin);
            if inside && outline_fits(&points, &q) {
                out.push(q);
            }
        }
    }
    out
}

/// Whether every point of a region's outline (its rows' and columns' first and last pixels) is
/// within a pixel or 12 % of the mean side of the quadrilateral `q`. The convex hull hides a
/// region's concavities (a letter's hull can be a quadrilateral); its outline does not. OpenCV
/// asks the same of the contour: a polygonal approximation within 3 % of the perimeter
/// (`polygonalApproxAccuracyRate`) with four vertices.
fn outline_fits(outline: &[[f64; 2]], q: &[[f64; 2]; 4]) -> bool {
    let side = (0..4).map(|s| (q[(s + 1) % 4][0] - q[s][0]).hypot(q[(s + 1) % 4][1] - q[s][1])).sum::<f64>() / 4.0;
    let tol = (0.12 * side).max(1.0);
    outline.iter().all(|&p| distance_to_outline(p, q) <= tol)
}

/// Distance from `p` to the nearest side of `q`.
fn distance_to_outline(p: [f64; 2], q: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .map(|s| {
            let (a, b) = (q[s], q[(s + 1) % 4]);
            let len2 = (b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2);
            let t = (((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / len2).clamp(0.0, 1.0);
            (p[0] - a[0] - t * (b[0] - a[0])).hypot(p[1] - a[1] - t * (b[1] - a[1]))
        })
        .fold(f64::INFINITY, f64::min)
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The convex hull (Andrew's monotone chain), clockwise on screen (y down), without collinear
/// vertices.
fn convex_hull(mut p: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    // Andrew's chain with cross <= 0 popped runs anticlockwise in y-up axes: clockwise on screen.
    hull
}

/// The largest-area quadrilateral with vertices on the hull, if every hull vertex is within
/// `tolerance` of it (the hull is a quadrilateral) and its mean side is `min_side` or more;
/// clockwise on screen.
fn fit_quad(hull: &[[f64; 2]], min_side: f64, tolerance: f64) -> Option<[[f64; 2]; 4]> {
    let n = hull.len();
    if n < 4 {
        return None;
    }
    let at = |i: usize| hull[i % n];
    let tri = |a: usize, b: usize, c: usize| cross(at(a), at(b), at(c)).abs();
    let mut best = (0.0, [0usize; 4]);
    for i in 0..n {
        let mut j = i + 1;
        let mut l = i + 3;
        for k in i + 2..i + n - 1 {
            // Triangle area over a convex chain is unimodal in the apex: walk the apexes forward.
            j = j.max(i + 1);
            while j + 1 < k && tri(i, j + 1, k) >= tri(i, j, k) {
                j += 1;
            }
            l = l.max(k + 1);
            while l + 1 < i + n && tri(k, l + 1, i) >= tri(k, l, i) {
                l += 1;
            }
            let area = tri(i, j, k) + tri(k, l, i);
            if area > best.0 {
                best = (area, [i, j, k, l]);
            }
        }
    }
    let q = best.1.map(at);
    let sides: Vec<f64> = (0..4).map(|s| (q[(s + 1) % 4][0] - q[s][0]).hypot(q[(s + 1) % 4][1] - q[s][1])).collect();
    if sides.iter().sum::<f64>() < 4.0 * min_side {
        return None;
    }
    // A square seen up to about 70 degrees from its normal: sides within a factor 4, corners
    // between 25 and 155 degrees. Slivers of texture are not.
    let (shortest, longest) = sides.iter().fold((f64::INFINITY, 0f64), |(a, b), &s| (a.min(s), b.max(s)));
    if shortest < 0.25 * longest {
        return None;
    }
    for k in 0..4 {
        let (a, b, c) = (q[(k + 3) % 4], q[k], q[(k + 1) % 4]);
        let (u, v) = ([a[0] - b[0], a[1] - b[1]], [c[0] - b[0], c[1] - b[1]]);
        let cos = (u[0] * v[0] + u[1] * v[1]) / (u[0].hypot(u[1]) * v[0].hypot(v[1]));
        if cos.abs() > 25f64.to_radians().cos() {
            return None;
        }
    }
    let tol = (tolerance * sides.iter().sum::<f64>() / 4.0).max(1.0);
    hull.iter().all(|&p| distance_to_outline(p, &q) <= tol).then_some(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outline_of_a_rotated_square_ring_is_its_quadrilateral() {
        let (w, h) = (60, 60);
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let mut mask = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f64 - 30.0, y as f64 - 30.0);
                let (u, v) = ((c * dx + s * dy).abs(), (-s * dx + c * dy).abs());
                mask[y * w + x] = (u.max(v) < 15.0 && u.max(v) > 11.0) as u8;
            }
        }
        let q = quads(&mask, w, h, 8.0, 2.0, 0.06);
        assert_eq!(q.len(), 1, "{q:?}");
        let q = q[0];
        // Clockwise on screen: positive cross product in y-down axes.
        assert!(cross(q[0], q[1], q[2]) > 0.0);
        for p in q {
            // Pixel centres of the region's outline: within a pixel of the true corners at radius 15 sqrt 2.
            let r = (p[0] - 30.0).hypot(p[1] - 30.0);
            assert!((r - 15.0 * 2f64.sqrt()).abs() < 1.5, "{p:?}");
        }
        // A disc is no quadrilateral.
        let disc: Vec<u8> = (0..w * h).map(|k| (((k % w) as f64 - 30.0).hypot((k / w) as f64 - 30.0) < 15.0) as u8).collect();
        assert!(quads(&disc, w, h, 8.0, 2.0, 0.06).is_empty());
        // A filled square with a notch cut from its top side halfway down: its hull is the
        // square, its outline is not (a letter's blob can be so).
        let notched: Vec<u8> = (0..w * h)
            .map(|k| {
                let (x, y) = (k % w, k / w);
                let square = (15..45).contains(&x) && (15..45).contains(&y);
                let notch = (27..33).contains(&x) && y < 30;
                (square && !notch) as u8
            })
            .collect();
        assert!(quads(&notched, w, h, 8.0, 2.0, 0.06).is_empty());
    }
}
