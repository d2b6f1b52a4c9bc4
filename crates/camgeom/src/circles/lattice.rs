//! Grid assembly: lattices grown from seed blobs by local prediction, then the one placement of
//! the requested pattern in the lattice, or why there is none.
//!
//! Both patterns are lattices: a symmetric grid is the integer lattice in pattern coordinates
//! (x, y) = (column, row); an asymmetric grid is the sublattice x = y (mod 2), point (j, i) at
//! (2 j + i % 2, i). A lattice grown with any local basis (the two nearest non-parallel
//! neighbours of the seed) is mapped to pattern coordinates by every small integer matrix that
//! carries the integers onto the pattern's lattice, and each complete window of the pattern's
//! shape is a placement. Growth is local (each blob predicted from its neighbour and the step
//! there), so lens distortion and perspective bend the grid without breaking it.

use std::collections::{HashMap, HashSet};

/// A blob for the assembly: its centre and size.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub centre: [f64; 2],
    pub radius: f64,
}

/// A grown lattice: blob index per lattice coordinate (in the seed's basis).
pub(crate) struct Lattice {
    pub cells: HashMap<(i32, i32), usize>,
}

/// Buckets of blob indices by position, for nearest-blob queries.
struct Buckets {
    cell: f64,
    map: HashMap<(i64, i64), Vec<usize>>,
}

impl Buckets {
    fn new(nodes: &[Node], cell: f64) -> Buckets {
        let mut map: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (i, n) in nodes.iter().enumerate() {
            map.entry(((n.centre[0] / cell).floor() as i64, (n.centre[1] / cell).floor() as i64)).or_default().push(i);
        }
        Buckets { cell, map }
    }

    /// The blob nearest `p` within `tol`, if any.
    fn nearest(&self, nodes: &[Node], p: [f64; 2], tol: f64) -> Option<usize> {
        let k = |v: f64| (v / self.cell).floor() as i64;
        let mut best: Option<(usize, f64)> = None;
        for bx in k(p[0] - tol)..=k(p[0] + tol) {
            for by in k(p[1] - tol)..=k(p[1] + tol) {
                for &i in self.map.get(&(bx, by)).into_iter().flatten() {
                    let c = nodes[i].centre;
                    let d = (c[0] - p[0]).hypot(c[1] - p[1]);
                    if d <= tol && best.is_none_or(|b| d < b.1) {
                        best = Some((i, d));
                    }
                }
            }
        }
        best.map(|b| b.0)
    }
}

/// Two blobs may be neighbours on one board: sizes within a factor of 2 (perspective changes the
/// size across a board, not that much between neighbours).
fn similar(a: &Node, b: &Node) -> bool {
    a.radius < 2.0 * b.radius && b.radius < 2.0 * a.radius
}

/// Every lattice grown from the blobs, each set of blobs once. Growth from one seed can stop
/// short of the board (a basis spanning half of the board's lattice, a step predicted badly where
/// perspective changes the steps fast), so a blob already in a lattice still seeds its own growth,
/// and lattices may share blobs, unless it lies in a lattice of `enough` blobs or more already.
pub(crate) fn grow_all(nodes: &[Node], enough: usize) -> Vec<Lattice> {
    if nodes.len() < 4 {
        return Vec::new();
    }
    let mean_r = nodes.iter().map(|n| n.radius).sum::<f64>() / nodes.len() as f64;
    let buckets = Buckets::new(nodes, (4.0 * mean_r).max(4.0));
    let mut covered = vec![false; nodes.len()];
    let mut seen: HashSet<Vec<usize>> = HashSet::new();
    let mut out = Vec::new();
    for seed in 0..nodes.len() {
        if covered[seed] {
            continue;
        }
        let Some((u, v)) = basis(nodes, seed) else { continue };
        let lattice = grow(nodes, &buckets, seed, u, v);
        if lattice.cells.len() < 4 {
            continue;
        }
        let mut set: Vec<usize> = lattice.cells.values().copied().collect();
        set.sort_unstable();
        if lattice.cells.len() >= enough {
            for &i in &set {
                covered[i] = true;
            }
        }
        if seen.insert(set) {
            out.push(lattice);
        }
    }
    out
}

/// The seed's local basis: the step to its nearest similar blob, and to the nearest similar
/// blob at least 35 degrees off that line and at most 2.5 times as far.
fn basis(nodes: &[Node], seed: usize) -> Option<([f64; 2], [f64; 2])> {
    let s = nodes[seed];
    let mut near: Vec<(f64, [f64; 2])> = nodes
        .iter()
        .enumerate()
        .filter(|&(i, n)| i != seed && similar(&s, n))
        .map(|(_, n)| {
            let d = [n.centre[0] - s.centre[0], n.centre[1] - s.centre[1]];
            (d[0].hypot(d[1]), d)
        })
        // Blobs overlapping the seed are not its neighbours on a board.
        .filter(|&(d, _)| d > 1.8 * s.radius)
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    let &(du, u) = near.first()?;
    let sin_min = 35f64.to_radians().sin();
    let &(_, v) =
        near.iter().skip(1).take_while(|&&(d, _)| d <= 2.5 * du).find(|&&(d, v)| (u[0] * v[1] - u[1] * v[0]).abs() >= sin_min * du * d)?;
    Some((u, v))
}

/// Breadth-first growth: each new blob predicted from the lattice around it (the affine map of
/// lattice to image coordinates fitted to the blobs within two steps, where they span a plane;
/// else one step from its neighbour along the step last measured there), and taken if a similar
/// blob not yet in the lattice lies within 0.3 of a step.
fn grow(nodes: &[Node], buckets: &Buckets, seed: usize, u: [f64; 2], v: [f64; 2]) -> Lattice {
    struct Cell {
        node: usize,
        steps: [[f64; 2]; 2],
    }
    let mut cells: HashMap<(i32, i32), Cell> = HashMap::new();
    let mut taken: HashMap<usize, (i32, i32)> = HashMap::new();
    cells.insert((0, 0), Cell { node: seed, steps: [u, v] });
    taken.insert(seed, (0, 0));
    let mut queue = std::collections::VecDeque::from([(0i32, 0i32)]);
    while let Some(at) = queue.pop_front() {
        let (p, steps) = {
            let c = &cells[&at];
            (nodes[c.node], c.steps)
        };
        for (axis, sign) in [(0usize, 1.0f64), (0, -1.0), (1, 1.0), (1, -1.0)] {
            let next = if axis == 0 { (at.0 + sign as i32, at.1) } else { (at.0, at.1 + sign as i32) };
            if cells.contains_key(&next) {
                continue;
            }
            let step = steps[axis];
            let pred = local_affine(next, |k| cells.get(&k).map(|c| nodes[c.node].centre))
                .unwrap_or([p.centre[0] + sign * step[0], p.centre[1] + sign * step[1]]);
            let len = steps[0][0].hypot(steps[0][1]).min(steps[1][0].hypot(steps[1][1]));
            let Some(q) = buckets.nearest(nodes, pred, 0.3 * len) else { continue };
            if taken.contains_key(&q) || !similar(&p, &nodes[q]) {
                continue;
            }
            let mut new_steps = steps;
            let d = [nodes[q].centre[0] - p.centre[0], nodes[q].centre[1] - p.centre[1]];
            new_steps[axis] = [sign * d[0], sign * d[1]];
            cells.insert(next, Cell { node: q, steps: new_steps });
            taken.insert(q, next);
            queue.push_back(next);
        }
    }
    Lattice { cells: cells.into_iter().map(|(k, c)| (k, c.node)).collect() }
}

/// The image position of lattice cell `at` by the affine map fitted (least squares, each blob
/// weighted by the inverse of its lattice distance) to the known cells within two steps of it;
/// `None` with fewer than four or when they lie on one line.
fn local_affine(at: (i32, i32), centre: impl Fn((i32, i32)) -> Option<[f64; 2]>) -> Option<[f64; 2]> {
    // Normal equations in coordinates relative to `at`: the fitted map's value there is its
    // constant term.
    let mut n = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Matrix3x2::<f64>::zeros();
    let mut count = 0;
    for di in -2..=2i32 {
        for dj in -2..=2i32 {
            let Some(c) = centre((at.0 + di, at.1 + dj)) else { continue };
            let w = 1.0 / (di.abs() + dj.abs()) as f64;
            let a = nalgebra::Vector3::new(di as f64, dj as f64, 1.0);
            n += w * a * a.transpose();
            b += w * a * nalgebra::RowVector2::new(c[0], c[1]);
            count += 1;
        }
    }
    if count < 4 {
        return None;
    }
    // Collinear cells leave the normal matrix singular: refuse it well before rounding decides.
    let scale = n[(0, 0)].max(n[(1, 1)]).max(n[(2, 2)]);
    if n.determinant().abs() < 1e-6 * scale.powi(3) {
        return None;
    }
    let x = n.cholesky()?.solve(&b);
    Some([x[(2, 0)], x[(2, 1)]])
}

/// The two patterns' shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shape {
    Symmetric,
    Asymmetric,
}

impl Shape {
    /// Pattern coordinates of point k of a cols x rows pattern (row-major).
    pub fn point(self, k: usize, cols: usize) -> (i32, i32) {
        let (j, i) = ((k % cols) as i32, (k / cols) as i32);
        match self {
            Shape::Symmetric => (j, i),
            Shape::Asymmetric => (2 * j + i % 2, i),
        }
    }

    /// The integer matrices [[a, b], [c, d]] (lattice coordinates to pattern coordinates) that
    /// carry the integer lattice onto the pattern's lattice, with entries small enough for any
    /// basis [`basis`] picks (its steps are among the shortest of the lattice).
    fn maps(self) -> Vec<[i32; 4]> {
        let mut out = Vec::new();
        let r = 3;
        for a in -r..=r {
            for b in -r..=r {
                for c in -r..=r {
                    for d in -r..=r {
                        let det: i32 = a * d - b * c;
                        let ok = match self {
                            Shape::Symmetric => det.abs() == 1,
                            // Both columns in the sublattice x = y (mod 2), of index 2.
                            Shape::Asymmetric => det.abs() == 2 && (a - c) % 2 == 0 && (b - d) % 2 == 0,
                        };
                        if ok {
                            out.push([a, b, c, d]);
                        }
                    }
                }
            }
        }
        out
    }
}

/// What a lattice holds of the requested pattern.
pub(crate) enum Placement {
    /// The pattern's points in order of every mapping that places it (one window of blobs; the
    /// orderings differ by the pattern's symmetries).
    One(Vec<Vec<usize>>),
    /// `windows` different sets of blobs each form the whole pattern: a larger grid.
    Several { windows: usize },
    /// No complete window.
    None,
}

/// The placements of a cols x rows pattern in `lattice`. A window with more blobs of the
/// lattice just beyond one of its sides (half a row or more) is not the board: the grid goes on
/// there, and a board whose edge is not seen cannot be placed.
pub(crate) fn place(lattice: &Lattice, shape: Shape, cols: usize, rows: usize) -> Placement {
    let n = cols * rows;
    let pattern: Vec<(i32, i32)> = (0..n).map(|k| shape.point(k, cols)).collect();
    let mut windows: Vec<(Vec<usize>, Vec<usize>)> = Vec::new(); // (sorted blob set, ordering)
    let mut orderings: HashMap<Vec<usize>, Vec<Vec<usize>>> = HashMap::new();
    for m in shape.maps() {
        let mapped: HashMap<(i32, i32), usize> =
            lattice.cells.iter().map(|(&(i, j), &b)| ((m[0] * i + m[1] * j, m[2] * i + m[3] * j), b)).collect();
        for &origin_pt in mapped.keys() {
            let o = (origin_pt.0 - pattern[0].0, origin_pt.1 - pattern[0].1);
            let order: Option<Vec<usize>> = pattern.iter().map(|&(x, y)| mapped.get(&(x + o.0, y + o.1)).copied()).collect();
            let Some(order) = order else { continue };
            if continues(&mapped, o, shape, cols, rows) {
                continue;
            }
            let mut set = order.clone();
            set.sort_unstable();
            if !orderings.contains_key(&set) {
                windows.push((set.clone(), order.clone()));
            }
            let list = orderings.entry(set).or_default();
            if !list.contains(&order) {
                list.push(order);
            }
        }
    }
    match windows.len() {
        0 => Placement::None,
        1 => Placement::One(orderings.remove(&windows[0].0).expect("recorded")),
        k => Placement::Several { windows: k },
    }
}

/// Whether the lattice has half a row (or column) or more of blobs just outside a side of the
/// window at offset `o`.
fn continues(mapped: &HashMap<(i32, i32), usize>, o: (i32, i32), shape: Shape, cols: usize, rows: usize) -> bool {
    let width = match shape {
        Shape::Symmetric => cols as i32,
        Shape::Asymmetric => 2 * cols as i32,
    };
    let (h, w) = (rows as i32, width);
    let on_lattice = |&(x, y): &(i32, i32)| shape == Shape::Symmetric || (x - y).rem_euclid(2) == 0;
    let count = |line: &[(i32, i32)]| line.iter().filter(|&&(x, y)| mapped.contains_key(&(x + o.0, y + o.1))).count();
    // The lines just outside the window: rows y = -1 and y = h, columns x = -1 and x = w (the
    // points of the pattern's lattice on them).
    let row = |y: i32| -> Vec<(i32, i32)> { (0..w).map(|x| (x, y)).filter(on_lattice).collect() };
    let col = |x: i32| -> Vec<(i32, i32)> { (0..h).map(|y| (x, y)).filter(on_lattice).collect() };
    let lines = [row(-1), row(h), col(-1), col(w)];
    lines.iter().any(|line| !line.is_empty() && 2 * count(line) >= line.len())
}
/// The sizes (cols, rows) of the pattern the lattice is, if it is one whole (every blob in one
/// complete window of that size in pattern coordinates of some mapping), each way it reads.
pub(crate) fn whole_sizes(lattice: &Lattice, shape: Shape) -> Vec<(usize, usize)> {
    let n = lattice.cells.len();
    let mut out = Vec::new();
    for m in shape.maps() {
        let pts: Vec<(i32, i32)> = lattice.cells.keys().map(|&(i, j)| (m[0] * i + m[1] * j, m[2] * i + m[3] * j)).collect();
        let x0 = pts.iter().map(|p| p.0).min().unwrap_or(0);
        let x1 = pts.iter().map(|p| p.0).max().unwrap_or(0);
        let y0 = pts.iter().map(|p| p.1).min().unwrap_or(0);
        let y1 = pts.iter().map(|p| p.1).max().unwrap_or(0);
        let (w, h) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
        let size = match shape {
            Shape::Symmetric => (w * h == n).then_some((w, h)),
            // Row 0 starts at the left edge and the width is even: cols = width / 2 a row.
            Shape::Asymmetric => (pts.contains(&(x0, y0)) && w % 2 == 0 && (w / 2) * h == n).then_some((w / 2, h)),
        };
        if let Some(s) = size {
            if !out.contains(&s) {
                out.push(s);
            }
        }
    }
    out
}

/// The extent (cols, rows) of the lattice's bounding box in its own coordinates (a diagnostic
/// for grids too small).
pub(crate) fn extent(lattice: &Lattice) -> (usize, usize) {
    let xs = lattice.cells.keys().map(|k| k.0);
    let ys = lattice.cells.keys().map(|k| k.1);
    let span = |mut it: Box<dyn Iterator<Item = i32>>| {
        let first = it.next().unwrap_or(0);
        let (lo, hi) = it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v)));
        (hi - lo + 1) as usize
    };
    (span(Box::new(xs)), span(Box::new(ys)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nodes(pts: &[[f64; 2]]) -> Vec<Node> {
        pts.iter().map(|&c| Node { centre: c, radius: 3.0 }).collect()
    }

    /// An asymmetric cols x rows grid sheared and rotated, plus clutter.
    fn asym_grid(cols: usize, rows: usize) -> Vec<[f64; 2]> {
        let (c, s) = (0.4f64.cos(), 0.4f64.sin());
        (0..cols * rows)
            .map(|k| {
                let (x, y) = Shape::Asymmetric.point(k, cols);
                let (x, y) = (12.0 * x as f64 + 2.0 * y as f64, 11.0 * y as f64);
                [200.0 + c * x - s * y, 50.0 + s * x + c * y]
            })
            .collect()
    }

    #[test]
    fn places_an_asymmetric_grid_among_clutter_and_refuses_other_sizes() {
        let mut pts = asym_grid(4, 11);
        // Clutter off the grid: not on its lattice, so never joined to it.
        pts.extend([[20.0, 20.0], [37.0, 25.0], [25.0, 41.0], [400.0, 300.0], [417.0, 311.0]]);
        let n = nodes(&pts);
        let lattices = grow_all(&n, 44);
        let big = lattices.iter().max_by_key(|l| l.cells.len()).unwrap();
        assert_eq!(big.cells.len(), 44);
        match place(big, Shape::Asymmetric, 4, 11) {
            // An odd number of rows: one order up to the mirror (the choice of handedness).
            Placement::One(orders) => assert!(orders.iter().any(|o| o.iter().copied().eq(0..44)), "{orders:?}"),
            _ => panic!("not placed"),
        }
        assert!(matches!(place(big, Shape::Asymmetric, 4, 10), Placement::None));
        assert!(whole_sizes(big, Shape::Asymmetric).contains(&(4, 11)));
        // A symmetric reading of the same blobs has no 4 x 11 window.
        assert!(!matches!(place(big, Shape::Symmetric, 4, 11), Placement::One(_)));
    }

    /// A grid whose scale halves across it (strong perspective): the blobs of every seed's
    /// lattice may seed again, so the whole grid is found whichever blob seeds first.
    #[test]
    fn a_foreshortened_grid_is_grown_whole() {
        let (cols, rows) = (4usize, 11usize);
        let pts: Vec<[f64; 2]> = (0..cols * rows)
            .map(|k| {
                let (x, y) = Shape::Asymmetric.point(k, cols);
                // A homography-like shrink along y: the steps fall from 24 to 9 pixels.
                let s = 1.0 / (1.0 + 0.16 * y as f64);
                [300.0 + 24.0 * x as f64 * s, 40.0 + 300.0 * (1.0 - s)]
            })
            .collect();
        let n: Vec<Node> =
            pts.iter().enumerate().map(|(k, &c)| Node { centre: c, radius: 4.0 / (1.0 + 0.16 * (k / cols) as f64) }).collect();
        let lattices = grow_all(&n, cols * rows);
        assert!(lattices.iter().any(|l| l.cells.len() == cols * rows), "{:?}", lattices.iter().map(|l| l.cells.len()).collect::<Vec<_>>());
    }
}
