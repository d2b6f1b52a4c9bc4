//! Growing a grid of corners from a seed by local consistency.
//!
//! Each empty cell next to the grid gets a predicted position from its filled neighbours only
//! (linear or quadratic extrapolation along a row or column, or the parallelogram rule from three
//! corners of a square), never from a global model, so lens distortion and perspective
//! foreshortening are followed as the grid grows. A candidate fills the cell if it is close to the
//! prediction (relative to the local spacing), if its edge lines run along the grid lines to its
//! neighbours (the neighbours of a corner lie on its own edges), and if every square it completes
//! has the colour the checker pattern demands (judged against the local mid level, so uneven
//! lighting does not matter).

use super::cell_map::{CellMap, CellSet};
use super::local_homography::LocalHomography;
use super::plane::Plane;
use super::saddle::{line_angle_diff, Junction};

/// Cells (column i, row j) of a grown grid and the junction index in each.
#[derive(Debug, Clone, Default)]
pub(crate) struct Grid {
    pub cells: CellMap<(i32, i32), usize>,
    /// Sign of (square centre - mid level) for the square whose lowest corner is cell (0, 0).
    parity: Option<bool>,
}

impl Grid {
    /// (min i, min j, number of columns, number of rows) of the bounding box.
    pub fn bounds(&self) -> (i32, i32, usize, usize) {
        let i0 = self.cells.keys().map(|c| c.0).min().unwrap_or(0);
        let i1 = self.cells.keys().map(|c| c.0).max().unwrap_or(-1);
        let j0 = self.cells.keys().map(|c| c.1).min().unwrap_or(0);
        let j1 = self.cells.keys().map(|c| c.1).max().unwrap_or(-1);
        (i0, j0, (i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize)
    }

    /// Whether the square with lowest corner (i, j) is dark, by the pattern's parity (`None`
    /// before the grid has a complete square).
    pub fn dark_square(&self, i: i32, j: i32) -> Option<bool> {
        self.parity.map(|p| p != ((i + j).rem_euclid(2) == 1))
    }
}

/// The mean level of a square with corners `q` (p00, p10, p01, p11) in its body: four points
/// between its centre and its corners, off a marker's dot (radius 0.17 of the square about the
/// centre, OpenCV's marked boards) and a little off the corners' blur.
pub(crate) fn square_body(smooth: &Plane, q: [[f64; 2]; 4]) -> f32 {
    [(0.27, 0.27), (0.73, 0.27), (0.27, 0.73), (0.73, 0.73)].iter().map(|&(u, v)| smooth.sample_in(q, u, v)).sum::<f32>() / 4.0
}

/// Candidates bucketed on a coarse grid for neighbourhood queries.
pub(crate) struct Index {
    cell: f64,
    buckets: CellMap<(i64, i64), Vec<usize>>,
}

impl Index {
    pub fn new(junctions: &[Junction], cell: f64) -> Index {
        let mut idx = Index { cell, buckets: CellMap::default() };
        for (k, j) in junctions.iter().enumerate() {
            idx.insert(k, j.x, j.y);
        }
        idx
    }

    fn key(&self, x: f64, y: f64) -> (i64, i64) {
        ((x / self.cell).floor() as i64, (y / self.cell).floor() as i64)
    }

    pub fn insert(&mut self, k: usize, x: f64, y: f64) {
        let key = self.key(x, y);
        self.buckets.entry(key).or_default().push(k);
    }

    /// Indices of candidates that may lie within `r` of (x, y) (a superset).
    pub fn near(&self, x: f64, y: f64, r: f64) -> Vec<usize> {
        let (a0, b0) = self.key(x - r, y - r);
        let (a1, b1) = self.key(x + r, y + r);
        let mut out = Vec::new();
        for a in a0..=a1 {
            for b in b0..=b1 {
                if let Some(v) = self.buckets.get(&(a, b)) {
                    out.extend_from_slice(v);
                }
            }
        }
        out
    }
}

/// Tolerances of the growth, all relative or angular so they hold at any scale.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GrowParams {
    /// Accept a candidate within this fraction of the local spacing from the prediction.
    pub radius_fraction: f64,
    /// Largest angle between a grid line and a corner's edge line (radians).
    pub angle_tolerance: f64,
}

/// Looks for a junction where the grid predicts one although the response peak was missed
/// (low contrast, blur): returns it, already refined, or `None`.
pub(crate) type Probe<'a> = dyn Fn(f64, f64, f64) -> Option<Junction> + Sync + 'a;

struct Grower<'a> {
    junctions: &'a mut Vec<Junction>,
    index: &'a mut Index,
    smooth: &'a Plane,
    params: GrowParams,
    probe: &'a Probe<'a>,
    grid: Grid,
    used: CellMap<usize, (i32, i32)>,
    /// Where the probe already found nothing for a cell: a frontier cell is retried every round
    /// of growth, and the probe (a refinement and a circle test) is the costly part.
    probed: CellMap<(i32, i32), [f64; 2]>,
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    // sqrt rather than hypot: pixel distances are far from overflow, and hypot is much slower.
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

impl Grower<'_> {
    fn pos(&self, c: (i32, i32)) -> Option<[f64; 2]> {
        self.grid.cells.get(&c).map(|&k| [self.junctions[k].x, self.junctions[k].y])
    }

    /// Predicted position of an empty cell and the local spacing, from its filled neighbours.
    fn predict(&self, c: (i32, i32)) -> Option<([f64; 2], f64, usize)> {
        let mut preds: Vec<[f64; 2]> = Vec::with_capacity(8);
        let mut spacing = f64::INFINITY;
        for d in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let at = |k: i32| self.pos((c.0 - k * d.0, c.1 - k * d.1));
            if let (Some(a), Some(b)) = (at(1), at(2)) {
                let p = match at(3) {
                    Some(z) => [3.0 * a[0] - 3.0 * b[0] + z[0], 3.0 * a[1] - 3.0 * b[1] + z[1]],
                    None => [2.0 * a[0] - b[0], 2.0 * a[1] - b[1]],
                };
                spacing = spacing.min(norm(sub(a, b)));
                preds.push(p);
            }
        }
        for (dx, dy) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
            let a = self.pos((c.0 - dx, c.1));
            let b = self.pos((c.0, c.1 - dy));
            let o = self.pos((c.0 - dx, c.1 - dy));
            if let (Some(a), Some(b), Some(o)) = (a, b, o) {
                spacing = spacing.min(norm(sub(a, o))).min(norm(sub(b, o)));
                preds.push([a[0] + b[0] - o[0], a[1] + b[1] - o[1]]);
            }
        }
        let n = preds.len();
        if n == 0 {
            return None;
        }
        let mean = [preds.iter().map(|p| p[0]).sum::<f64>() / n as f64, preds.iter().map(|p| p[1]).sum::<f64>() / n as f64];
        // Predictions that disagree (strong foreshortening, a wrong neighbour) are not averaged
        // into a position between two corners: the cell waits, or stays empty.
        if preds.iter().any(|p| norm(sub(*p, mean)) > 0.5 * self.params.radius_fraction * spacing) {
            return None;
        }
        Some((mean, spacing, n))
    }

    /// The edge lines of junction `k` placed at cell `c` agree with the grid lines to its
    /// filled 4-neighbours.
    fn edges_agree(&self, k: usize, c: (i32, i32)) -> bool {
        let q = &self.junctions[k];
        let tol = self.params.angle_tolerance;
        for d in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            if let Some(&m) = self.grid.cells.get(&(c.0 + d.0, c.1 + d.1)) {
                let n = &self.junctions[m];
                let dir = (n.y - q.y).atan2(n.x - q.x);
                let on_q = q.lines.iter().any(|&l| line_angle_diff(l, dir) < tol);
                let on_n = n.lines.iter().any(|&l| line_angle_diff(l, dir) < tol);
                if !on_q || !on_n {
                    return false;
                }
                // No other corner half-way between, on the link and with an edge along it: the
                // link would skip over it. (Other saddle-like points near the link, where the
                // board's edge or a margin meets a square, do not count.)
                let (mx, my) = (0.5 * (n.x + q.x), 0.5 * (n.y + q.y));
                let len = ((n.x - q.x).powi(2) + (n.y - q.y).powi(2)).sqrt();
                let (ux, uy) = ((n.x - q.x) / len, (n.y - q.y) / len);
                let skipped = self.index.near(mx, my, 0.3 * len).into_iter().any(|o| {
                    let p = &self.junctions[o];
                    let (dx, dy) = (p.x - mx, p.y - my);
                    o != k
                        && o != m
                        && (dx * dx + dy * dy).sqrt() < 0.3 * len
                        && (dx * uy - dy * ux).abs() < 0.1 * len
                        && p.lines.iter().any(|&l| line_angle_diff(l, dir) < tol)
                });
                if skipped {
                    return false;
                }
            }
        }
        true
    }

    /// Colour of the square with lowest corner `c` if all four corners are filled (with `extra`
    /// standing in for an empty cell): `Some(Some(dark?))`, `Some(None)` if not clearly either;
    /// by its centre, or by its `body` around the centre ([`square_body`]).
    fn square_colour(&self, c: (i32, i32), extra: Option<((i32, i32), usize)>, body: bool) -> Option<Option<bool>> {
        let mut pts = [0usize; 4];
        for (slot, d) in pts.iter_mut().zip([(0, 0), (1, 0), (0, 1), (1, 1)]) {
            let cell = (c.0 + d.0, c.1 + d.1);
            *slot = match (self.grid.cells.get(&cell), extra) {
                (Some(&k), _) => k,
                (None, Some((e, k))) if e == cell => k,
                _ => return None,
            };
        }
        let (mut x, mut y, mut mid, mut contrast) = (0.0, 0.0, 0f32, 0f32);
        for &k in &pts {
            let j = &self.junctions[k];
            x += 0.25 * j.x;
            y += 0.25 * j.y;
            mid += 0.25 * j.mid;
            contrast += 0.25 * j.contrast;
        }
        let level =
            if body { square_body(self.smooth, pts.map(|k| [self.junctions[k].x, self.junctions[k].y])) } else { self.smooth.sample(x, y) };
        let v = level - mid;
        Some((v.abs() > 0.15 * contrast).then_some(v < 0.0))
    }

    /// Every square that junction `k` at cell `c` completes has the checker pattern's colour.
    fn colours_agree(&mut self, k: usize, c: (i32, i32)) -> bool {
        let mut parity = self.grid.parity;
        for d in [(0, 0), (-1, 0), (0, -1), (-1, -1)] {
            let s = (c.0 + d.0, c.1 + d.1);
            let odd = (s.0 + s.1).rem_euclid(2) == 1;
            let mut colour = self.square_colour(s, Some((c, k)), false);
            let fits = |colour: Option<Option<bool>>| match colour {
                Some(None) => false,
                Some(Some(dark)) => parity.is_none_or(|p| p == (dark != odd)),
                None => true,
            };
            if !fits(colour) {
                // A marker's dot (OpenCV's marked boards) flips or greys the centre: the body
                // around it decides.
                colour = self.square_colour(s, Some((c, k)), true);
            }
            match colour {
                None => {}
                Some(None) => return false,
                Some(Some(dark)) => {
                    let dark_at_origin = dark != odd;
                    match parity {
                        None => parity = Some(dark_at_origin),
                        Some(p) if p != dark_at_origin => return false,
                        Some(_) => {}
                    }
                }
            }
        }
        self.grid.parity = parity;
        true
    }

    fn place(&mut self, k: usize, c: (i32, i32)) {
        self.grid.cells.insert(c, k);
        self.used.insert(k, c);
    }

    /// Tries to fill the empty cell `c`; true if it was filled.
    fn fill(&mut self, c: (i32, i32)) -> bool {
        let Some((p, spacing, _)) = self.predict(c) else { return false };
        self.fill_at(c, p, spacing)
    }

    /// Fills the empty cell `c` with the nearest candidate to the prediction `p` (local
    /// spacing `spacing`) whose edges and colours fit, or with one the probe finds there.
    fn fill_at(&mut self, c: (i32, i32), p: [f64; 2], spacing: f64) -> bool {
        let r = self.params.radius_fraction * spacing;
        let mut best: Option<(f64, usize)> = None;
        for k in self.index.near(p[0], p[1], r) {
            if self.used.contains_key(&k) {
                continue;
            }
            let d = norm(sub([self.junctions[k].x, self.junctions[k].y], p));
            if d < r && best.is_none_or(|(bd, _)| d < bd) && self.edges_agree(k, c) {
                best = Some((d, k));
            }
        }
        let k = match best {
            Some((_, k)) => k,
            None => {
                if self.probed.get(&c).is_some_and(|&q| norm(sub(q, p)) < 0.15 * spacing) {
                    return false;
                }
                let found = (self.probe)(p[0], p[1], spacing).filter(|j| norm(sub([j.x, j.y], p)) < r);
                let Some(j) = found else {
                    self.probed.insert(c, p);
                    return false;
                };
                let k = self.junctions.len();
                self.junctions.push(j);
                self.index.insert(k, j.x, j.y);
                if !self.edges_agree(k, c) {
                    return false;
                }
                k
            }
        };
        if !self.colours_agree(k, c) {
            return false;
        }
        self.place(k, c);
        true
    }

    /// The nearest junction from `k` along direction `dir` (radians) that shares that edge.
    fn along(&self, k: usize, dir: f64, max_dist: f64) -> Option<usize> {
        let q = &self.junctions[k];
        let tol = self.params.angle_tolerance;
        let mut best: Option<(f64, usize)> = None;
        for m in self.index.near(q.x, q.y, max_dist) {
            if m == k || self.used.contains_key(&m) {
                continue;
            }
            let n = &self.junctions[m];
            let d = (n.x - q.x).hypot(n.y - q.y);
            if d < 3.0 || d > max_dist {
                continue;
            }
            let a = (n.y - q.y).atan2(n.x - q.x);
            let off = super::saddle::wrap(a - dir).abs();
            if off < tol && n.lines.iter().any(|&l| line_angle_diff(l, a) < tol) && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, m));
            }
        }
        best.map(|(_, m)| m)
    }

    /// Places the seed at cell (0, 0) and completes a first square around it: a neighbour along
    /// each edge line (tried in the four quadrants in turn) and the diagonal corner. False if no
    /// quadrant gives a square of the pattern's colour.
    fn seed_square(&mut self, seed: usize, max_dist: f64) -> bool {
        let [l0, l1] = self.junctions[seed].lines;
        let pi = std::f64::consts::PI;
        let s = [self.junctions[seed].x, self.junctions[seed].y];
        for (da, di) in [(0.0, 1), (pi, -1)] {
            for (db, dj) in [(0.0, 1), (pi, -1)] {
                self.grid = Grid::default();
                self.used.clear();
                self.place(seed, (0, 0));
                let Some(a) = self.along(seed, l0 + da, max_dist) else { continue };
                self.place(a, (di, 0));
                let Some(b) = self.along(seed, l1 + db, max_dist) else { continue };
                let la = norm(sub([self.junctions[a].x, self.junctions[a].y], s));
                let lb = norm(sub([self.junctions[b].x, self.junctions[b].y], s));
                // The two sides of one square: even a strongly foreshortened square is not more
                // than four times longer than it is wide.
                if la > 4.0 * lb || lb > 4.0 * la {
                    continue;
                }
                self.place(b, (0, dj));
                if self.fill((di, dj)) {
                    return true;
                }
            }
        }
        self.grid = Grid::default();
        self.used.clear();
        false
    }

    /// Drops every cell that is not a corner of a complete square of the grid; true if any was
    /// dropped (the grid is then grown again).
    fn prune(&mut self) -> bool {
        let lonely: Vec<(i32, i32)> = self
            .grid
            .cells
            .keys()
            .copied()
            .filter(|&c| {
                [(0, 0), (-1, 0), (0, -1), (-1, -1)].iter().all(|d| {
                    let s = (c.0 + d.0, c.1 + d.1);
                    ![(0, 0), (1, 0), (0, 1), (1, 1)].iter().all(|e| self.grid.cells.contains_key(&(s.0 + e.0, s.1 + e.1)))
                })
            })
            .collect();
        for c in &lonely {
            if let Some(k) = self.grid.cells.remove(c) {
                self.used.remove(&k);
            }
        }
        !lonely.is_empty()
    }

    /// Predicts an empty cell from a homography fitted to the filled cells within two cells of
    /// it (a local model of the board's perspective and the lens's distortion, where the
    /// neighbour rules disagree or lack neighbours): position and local spacing.
    fn predict_by_homography(&self, c: (i32, i32)) -> Option<([f64; 2], f64)> {
        let (mut src, mut dst) = (Vec::with_capacity(24), Vec::with_capacity(24));
        for j in c.1 - 2..=c.1 + 2 {
            for i in c.0 - 2..=c.0 + 2 {
                if let Some(p) = self.pos((i, j)) {
                    src.push([i as f64, j as f64]);
                    dst.push(p);
                }
            }
        }
        let span = |k: usize| {
            let lo = src.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
            let hi = src.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
            hi - lo
        };
        // At least two squares' worth of cells, spread in both directions.
        if src.len() < 6 || span(0) < 1.0 || span(1) < 1.0 {
            return None;
        }
        let h = LocalHomography::fit(&src, &dst)?;
        let (i, j) = (c.0 as f64, c.1 as f64);
        let p0 = h.map(i, j)?;
        let spacing = norm(sub(h.map(i + 1.0, j)?, p0)).min(norm(sub(h.map(i, j + 1.0)?, p0)));
        // The model must reproduce the cells it was fitted to (a wrong cell among them, or a
        // model that does not fit, predicts nothing).
        let worst = src.iter().zip(&dst).map(|(s, d)| h.map(s[0], s[1]).map_or(f64::INFINITY, |p| norm(sub(p, *d)))).fold(0.0, f64::max);
        (spacing > 2.0 && worst < 0.15 * spacing).then_some((p0, spacing))
    }

    /// Fills the empty cells next to the grid that the neighbour rules left empty, from local
    /// homographies, until none more can be filled; true if any was.
    fn extend_by_homography(&mut self, max_cells: usize) -> bool {
        let mut any = false;
        loop {
            let mut frontier: Vec<(i32, i32)> = self
                .grid
                .cells
                .keys()
                .flat_map(|&c| [(1, 0), (-1, 0), (0, 1), (0, -1)].map(|d| (c.0 + d.0, c.1 + d.1)))
                .filter(|e| !self.grid.cells.contains_key(e))
                .collect();
            frontier.sort_unstable();
            frontier.dedup();
            let mut added = false;
            for c in frontier {
                if self.grid.cells.len() >= max_cells {
                    return any;
                }
                if let Some((p, spacing)) = self.predict_by_homography(c) {
                    if self.fill_at(c, p, spacing) {
                        added = true;
                        any = true;
                    }
                }
            }
            if !added {
                return any;
            }
        }
    }

    fn grow(&mut self, max_cells: usize) {
        loop {
            let mut frontier: Vec<((i32, i32), usize)> = Vec::new();
            let mut seen = CellSet::default();
            for &c in self.grid.cells.keys() {
                for d in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                    let e = (c.0 + d.0, c.1 + d.1);
                    if !self.grid.cells.contains_key(&e) && seen.insert(e) {
                        if let Some((_, _, n)) = self.predict(e) {
                            frontier.push((e, n));
                        }
                    }
                }
            }
            // Best-supported cells first; ties in a fixed order so the result is deterministic.
            frontier.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            let mut added = false;
            for (c, _) in frontier {
                if self.grid.cells.len() >= max_cells {
                    return;
                }
                if !self.grid.cells.contains_key(&c) && self.fill(c) {
                    added = true;
                }
            }
            if !added {
                return;
            }
        }
    }
}

/// Grows grids from the strongest candidates in turn and returns the largest one found; stops
/// early once a grid reaches `target` corners. `max_cells` bounds a runaway growth.
///
/// A grid starts from one complete square (the seed, a neighbour along each of its edge lines
/// and the diagonal corner the two predict, with the colour the pattern demands), so a far
/// candidate that happens to lie along an edge line (a neighbour missing at the board's edge)
/// never joins it. After growing, corners that complete no square are dropped (a grid corner
/// always has one) and the growth resumes, so a wrong early cell cannot block its neighbours.
pub(crate) fn best_grid(
    junctions: &mut Vec<Junction>,
    smooth: &Plane,
    params: GrowParams,
    probe: &Probe<'_>,
    target: usize,
    max_seeds: usize,
) -> Grid {
    let max_dist = 0.25 * smooth.width.max(smooth.height) as f64;
    let mut index = Index::new(junctions, 16.0);
    let mut best = Grid::default();
    let mut consumed = CellSet::default();
    let seeds = junctions.len();
    let mut tried = 0;
    for seed in 0..seeds {
        if tried >= max_seeds || best.cells.len() >= target {
            break;
        }
        if consumed.contains(&seed) {
            continue;
        }
        tried += 1;
        let mut g = Grower {
            junctions,
            index: &mut index,
            smooth,
            params,
            probe,
            grid: Grid::default(),
            used: CellMap::default(),
            probed: CellMap::default(),
        };
        if !g.seed_square(seed, max_dist) {
            continue;
        }
        let max_cells = 4 * target + 16;
        g.grow(max_cells);
        for _ in 0..3 {
            let pruned = g.prune();
            let extended = g.extend_by_homography(max_cells);
            if !pruned && !extended {
                break;
            }
            g.grow(max_cells);
        }
        let grid = g.grid;
        consumed.extend(grid.cells.values().copied());
        consumed.insert(seed);
        if grid.cells.len() > best.cells.len() {
            best = grid;
        }
    }
    best
}
