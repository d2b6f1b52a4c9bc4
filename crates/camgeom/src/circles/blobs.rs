//! Blob candidates: the connected regions darker (or lighter) than each of a ladder of grey
//! thresholds, kept where they are compact ellipse-like regions found at two or more thresholds
//! (as OpenCV's SimpleBlobDetector does). Global thresholds at many levels, not one adaptive
//! threshold, so uneven light costs only the levels where a blob has merged with its
//! surroundings. Pixel (0, 0) is the centre of the top-left pixel.

use rayon::prelude::*;

/// A region at one threshold: its area (pixels), centroid and second central moments.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Region {
    pub area: f64,
    pub centre: [f64; 2],
    /// Second central moments (xx, xy, yy), pixels squared.
    pub moments: [f64; 3],
}

impl Region {
    /// The eigenvalues (smaller, larger) of the second-moment matrix.
    pub fn eigen(&self) -> (f64, f64) {
        let [a, b, c] = self.moments;
        let mean = 0.5 * (a + c);
        let d = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        (mean - d, mean + d)
    }

    /// Radius of the disc of the same area, pixels.
    pub fn radius(&self) -> f64 {
        (self.area / std::f64::consts::PI).sqrt()
    }
}

/// What makes a region a blob candidate.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BlobFilter {
    pub min_area: f64,
    pub max_area: f64,
    /// Least ratio of the smaller to the larger second moment (1 for a disc; a circle seen at
    /// angle a from the normal gives cos(a)^2).
    pub min_inertia: f64,
}

/// Blob candidates of `data` (w x h): `dark` blobs are regions below the threshold, else above.
/// Each returned region is the one at the middle of the thresholds where its blob was found,
/// whose outline is nearest the blob's mid-level edge.
pub(crate) fn detect(data: &[u8], w: usize, h: usize, dark: bool, filter: &BlobFilter) -> Vec<Region> {
    // A 3 x 3 box average before thresholding: noise no longer breaks the regions' outlines
    // into fragments, and the edges move by less than a tenth of a pixel.
    let smooth = box3(data, w, h);
    let thresholds: Vec<u8> = (0..23).map(|k| 15 + 10 * k as u8).collect();
    let per_level: Vec<Vec<Region>> =
        thresholds.par_iter().map(|&t| regions(&smooth, w, h, |v| if dark { v < t } else { v > t }, filter)).collect();
    group(&per_level)
}

fn box3(data: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut out = vec![0u8; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let (y0, y1) = (y.saturating_sub(1), (y + 1).min(h - 1));
        for (x, o) in row.iter_mut().enumerate() {
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let mut sum = 0u32;
            let mut n = 0u32;
            for yy in y0..=y1 {
                for xx in x0..=x1 {
                    sum += data[yy * w + xx] as u32;
                    n += 1;
                }
            }
            *o = ((sum + n / 2) / n) as u8;
        }
    });
    out
}

/// The 4-connected regions of pixels where `inside` holds that pass `filter` and do not touch
/// the image border (a cut-off blob's centroid is not its centre).
fn regions(data: &[u8], w: usize, h: usize, inside: impl Fn(u8) -> bool, filter: &BlobFilter) -> Vec<Region> {
    let mut seen = vec![false; w * h];
    let mut stack: Vec<usize> = Vec::new();
    let mut out = Vec::new();
    for start in 0..w * h {
        if seen[start] || !inside(data[start]) {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0f64, 0f64, 0f64, 0f64, 0f64, 0f64);
        let mut border = false;
        // Coordinates relative to the first pixel keep the sums of squares well conditioned.
        let (ox, oy) = ((start % w) as f64, (start / w) as f64);
        while let Some(p) = stack.pop() {
            let (x, y) = (p % w, p / w);
            let (fx, fy) = (x as f64 - ox, y as f64 - oy);
            n += 1.0;
            sx += fx;
            sy += fy;
            sxx += fx * fx;
            sxy += fx * fy;
            syy += fy * fy;
            border |= x == 0 || y == 0 || x == w - 1 || y == h - 1;
            let mut visit = |q: usize| {
                if !seen[q] && inside(data[q]) {
                    seen[q] = true;
                    stack.push(q);
                }
            };
            if x > 0 {
                visit(p - 1);
            }
            if x + 1 < w {
                visit(p + 1);
            }
            if y > 0 {
                visit(p - w);
            }
            if y + 1 < h {
                visit(p + w);
            }
        }
        if border || n < filter.min_area || n > filter.max_area {
            continue;
        }
        let (mx, my) = (sx / n, sy / n);
        // Pixel-quantised moments: a pixel is a unit square, adding 1/12 to each variance.
        let moments = [sxx / n - mx * mx + 1.0 / 12.0, sxy / n - mx * my, syy / n - my * my + 1.0 / 12.0];
        let r = Region { area: n, centre: [mx + ox, my + oy], moments };
        let (lo, hi) = r.eigen();
        if lo <= 0.0 || lo < filter.min_inertia * hi {
            continue;
        }
        // An ellipse of second moments l1, l2 has area 4 pi sqrt(l1 l2): a region much smaller
        // (a ring, a cross, a bar with a hole) or larger than that is not a filled ellipse.
        let fill = n / (4.0 * std::f64::consts::PI * (lo * hi).sqrt());
        if !(0.85..=1.15).contains(&fill) {
            continue;
        }
        out.push(r);
    }
    out
}

/// Regions of consecutive thresholds with (nearly) the same centre are one blob; blobs found at
/// one threshold only (noise, a shape that is blob-like by chance) are dropped.
fn group(per_level: &[Vec<Region>]) -> Vec<Region> {
    struct Group {
        members: Vec<Region>,
        last_level: usize,
    }
    let mut groups: Vec<Group> = Vec::new();
    // Groups by a coarse cell of their latest centre, to find a region's group without looking
    // at every group.
    const CELL: f64 = 8.0;
    let key = |c: [f64; 2]| ((c[0] / CELL).floor() as i64, (c[1] / CELL).floor() as i64);
    let mut cells: std::collections::HashMap<(i64, i64), Vec<usize>> = std::collections::HashMap::new();
    for (level, regions) in per_level.iter().enumerate() {
        for r in regions {
            let (kx, ky) = key(r.centre);
            let mut best: Option<(usize, f64)> = None;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for &g in cells.get(&(kx + dx, ky + dy)).into_iter().flatten() {
                        let last = groups[g].members.last().expect("groups are never empty");
                        if groups[g].last_level + 1 != level {
                            continue;
                        }
                        let d = (last.centre[0] - r.centre[0]).hypot(last.centre[1] - r.centre[1]);
                        // The same blob at the next level: its centre moves by a fraction of
                        // its radius (by at most a pixel for a lone symmetric blob).
                        if d < (0.25 * last.radius().min(r.radius())).clamp(1.0, CELL) && best.is_none_or(|b| d < b.1) {
                            best = Some((g, d));
                        }
                    }
                }
            }
            match best {
                Some((g, _)) => {
                    groups[g].members.push(*r);
                    groups[g].last_level = level;
                }
                None => {
                    groups.push(Group { members: vec![*r], last_level: level });
                    cells.entry((kx, ky)).or_default().push(groups.len() - 1);
                }
            }
        }
    }
    groups.into_iter().filter(|g| g.members.len() >= 2).map(|g| g.members[g.members.len() / 2]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_discs_and_ignores_rings_bars_and_cut_off_blobs() {
        let (w, h) = (120, 80);
        let mut img = vec![220u8; w * h];
        let mut paint = |f: &dyn Fn(f64, f64) -> bool| {
            for y in 0..h {
                for x in 0..w {
                    if f(x as f64, y as f64) {
                        img[y * w + x] = 40;
                    }
                }
            }
        };
        paint(&|x, y| (x - 20.3).hypot(y - 30.6) < 7.0);
        paint(&|x, y| ((x - 60.0) / 9.0).hypot((y - 30.0) / 5.0) < 1.0);
        let ring = |x: f64, y: f64| (6.0..9.0).contains(&(x - 95.0).hypot(y - 30.0));
        paint(&ring);
        paint(&|x, y| (10.0..50.0).contains(&x) && (60.0..64.0).contains(&y));
        paint(&|x, y| (x - 2.0).hypot(y - 70.0) < 6.0);
        let filter = BlobFilter { min_area: 8.0, max_area: 2000.0, min_inertia: 0.1 };
        let blobs = detect(&img, w, h, true, &filter);
        assert_eq!(blobs.len(), 2, "{blobs:?}");
        let mut c: Vec<[f64; 2]> = blobs.iter().map(|b| b.centre).collect();
        c.sort_by(|a, b| a[0].total_cmp(&b[0]));
        // Centroids of pixel-quantised discs: within a quarter pixel of the true centre.
        assert!((c[0][0] - 20.3).abs() < 0.25 && (c[0][1] - 30.6).abs() < 0.25, "{c:?}");
        assert!((c[1][0] - 60.0).abs() < 0.25 && (c[1][1] - 30.0).abs() < 0.25, "{c:?}");
        // Light blobs: only the ring's hole (the background touches the border).
        let light = detect(&img, w, h, false, &filter);
        assert_eq!(light.len(), 1, "{light:?}");
        assert!((light[0].centre[0] - 95.0).abs() < 0.25 && (light[0].centre[1] - 30.0).abs() < 0.25);
    }
}
