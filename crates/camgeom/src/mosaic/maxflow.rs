//! Minimum s-t cuts of sparse graphs by Boykov and Kolmogorov's augmenting-path algorithm ("An
//! experimental comparison of min-cut/max-flow algorithms for energy minimization in vision",
//! PAMI 2004): two search trees, grown from the source and the sink and reused between
//! augmentations, which on image grids is far faster than breadth-first searches from scratch.

const NONE: u32 = u32::MAX;
/// The parent "arc" of a tree root: its terminal.
const TERMINAL: u32 = u32::MAX - 1;
/// The parent of a node cut off from its tree, awaiting adoption.
const ORPHAN: u32 = u32::MAX - 2;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tree {
    Free,
    Source,
    Sink,
}

/// A graph of `n` nodes with capacities to the terminals and between nodes.
pub(crate) struct Graph {
    /// Per node: residual capacity of its terminal arc (> 0 from the source, < 0 to the sink).
    terminal: Vec<f64>,
    first: Vec<u32>,
    parent: Vec<u32>,
    tree: Vec<Tree>,
    /// Distance to the terminal along the parents, valid when `stamp` is the current time.
    dist: Vec<u32>,
    stamp: Vec<u32>,
    /// Per arc (arcs come in pairs, `a ^ 1` the reverse of `a`): its head, the next arc out of
    /// its tail, its residual capacity.
    head: Vec<u32>,
    next: Vec<u32>,
    cap: Vec<f64>,
}

impl Graph {
    pub fn new(n: usize) -> Graph {
        Graph {
            terminal: vec![0.0; n],
            first: vec![NONE; n],
            parent: vec![NONE; n],
            tree: vec![Tree::Free; n],
            dist: vec![0; n],
            stamp: vec![0; n],
            head: Vec::new(),
            next: Vec::new(),
            cap: Vec::new(),
        }
    }

    /// Add capacities from the source and to the sink of node `p` (both >= 0).
    pub fn add_terminal(&mut self, p: usize, source: f64, sink: f64) {
        // Only the difference matters: whatever side p ends on, the smaller of the two is cut.
        self.terminal[p] += source - sink;
    }

    /// An arc p -> q of capacity `pq` and q -> p of capacity `qp` (both >= 0).
    pub fn add_edge(&mut self, p: usize, q: usize, pq: f64, qp: f64) {
        for (from, to, c) in [(p, q, pq), (q, p, qp)] {
            let a = self.head.len() as u32;
            self.head.push(to as u32);
            self.next.push(self.first[from]);
            self.cap.push(c);
            self.first[from] = a;
        }
    }

    /// Whether the residual arc from a node of `tree` along arc `a` (towards the sink for the
    /// source tree, from the source for the sink tree) can carry flow.
    fn open(&self, tree: Tree, a: u32) -> bool {
        match tree {
            Tree::Source => self.cap[a as usize] > 0.0,
            _ => self.cap[(a ^ 1) as usize] > 0.0,
        }
    }

    /// Run the algorithm; then [`Graph::source_side`] tells the minimum cut. Returns the
    /// maximum flow (the cut's capacity, terminal arcs counted by their difference).
    pub fn max_flow(&mut self) -> f64 {
        let n = self.terminal.len();
        let mut flow = 0.0;
        let mut active = std::collections::VecDeque::new();
        let mut orphans = Vec::new();
        let mut time = 1u32;
        for p in 0..n {
            let t = self.terminal[p];
            if t != 0.0 {
                self.tree[p] = if t > 0.0 { Tree::Source } else { Tree::Sink };
                self.parent[p] = TERMINAL;
                self.dist[p] = 1;
                self.stamp[p] = time;
                active.push_back(p as u32);
            }
        }
        while let Some(p) = active.pop_front() {
            let p = p as usize;
            let tp = self.tree[p];
            if tp == Tree::Free {
                continue;
            }
            // Growth: find an arc to the other tree, adopting free neighbours on the way.
            let mut bridge = None;
            let mut a = self.first[p];
            while a != NONE {
                if self.open(tp, a) {
                    let q = self.head[a as usize] as usize;
                    match self.tree[q] {
                        Tree::Free => {
                            self.tree[q] = tp;
                            self.parent[q] = a ^ 1;
                            self.dist[q] = self.dist[p] + 1;
                            self.stamp[q] = self.stamp[p];
                            active.push_back(q as u32);
                        }
                        t if t != tp => {
                            bridge = Some(a);
                            break;
                        }
                        _ => {}
                    }
                }
                a = self.next[a as usize];
            }
            let Some(a) = bridge else { continue };
            // p stays active: it may have more paths.
            active.push_front(p as u32);
            time += 1;
            flow += self.augment(p, a, &mut orphans);
            self.adopt(&mut orphans, &mut active, time);
        }
        flow
    }

    /// Push the bottleneck along source -> ... -> p -(a)- q -> ... -> sink (or the reverse
    /// when p is in the sink tree); the nodes whose parent arc saturates become orphans.
    fn augment(&mut self, p: usize, a: u32, orphans: &mut Vec<u32>) -> f64 {
        // Orient: `s` in the source tree, `t` in the sink tree, `st` the arc s -> t.
        let q = self.head[a as usize] as usize;
        let (s, t, st) = if self.tree[p] == Tree::Source { (p, q, a) } else { (q, p, a ^ 1) };
        let mut b = self.cap[st as usize];
        let mut v = s;
        while self.parent[v] != TERMINAL {
            let pa = self.parent[v];
            b = b.min(self.cap[(pa ^ 1) as usize]);
            v = self.head[pa as usize] as usize;
        }
        b = b.min(self.terminal[v]);
        let mut v = t;
        while self.parent[v] != TERMINAL {
            let pa = self.parent[v];
            b = b.min(self.cap[pa as usize]);
            v = self.head[pa as usize] as usize;
        }
        b = b.min(-self.terminal[v]);
        self.cap[st as usize] -= b;
        self.cap[(st ^ 1) as usize] += b;
        let mut v = s;
        while self.parent[v] != TERMINAL {
            let pa = self.parent[v] as usize;
            self.cap[pa ^ 1] -= b;
            self.cap[pa] += b;
            let up = self.head[pa] as usize;
            if self.cap[pa ^ 1] <= 0.0 {
                self.parent[v] = ORPHAN;
                orphans.push(v as u32);
            }
            v = up;
        }
        self.terminal[v] -= b;
        if self.terminal[v] <= 0.0 {
            self.parent[v] = ORPHAN;
            orphans.push(v as u32);
        }
        let mut v = t;
        while self.parent[v] != TERMINAL {
            let pa = self.parent[v] as usize;
            self.cap[pa] -= b;
            self.cap[pa ^ 1] += b;
            let up = self.head[pa] as usize;
            if self.cap[pa] <= 0.0 {
                self.parent[v] = ORPHAN;
                orphans.push(v as u32);
            }
            v = up;
        }
        self.terminal[v] += b;
        if self.terminal[v] >= 0.0 {
            self.parent[v] = ORPHAN;
            orphans.push(v as u32);
        }
        b
    }

    /// The distance to the terminal from `q` along valid parents, or `None` if its chain ends
    /// at an orphan; marks the chain with `time`.
    fn rooted(&mut self, q: usize, time: u32) -> Option<u32> {
        let mut d = 0u32;
        let mut v = q;
        let found = loop {
            if self.stamp[v] == time {
                break Some(d + self.dist[v]);
            }
            match self.parent[v] {
                TERMINAL => {
                    break Some(d + 1);
                }
                ORPHAN | NONE => break None,
                pa => {
                    d += 1;
                    v = self.head[pa as usize] as usize;
                }
            }
        };
        let total = found?;
        // Record the distances along the chain for the next queries.
        let mut v = q;
        let mut dv = total;
        while self.stamp[v] != time {
            self.stamp[v] = time;
            self.dist[v] = dv;
            match self.parent[v] {
                TERMINAL | ORPHAN | NONE => break,
                pa => {
                    dv -= 1;
                    v = self.head[pa as usize] as usize;
                }
            }
        }
        Some(total)
    }

    fn adopt(&mut self, orphans: &mut Vec<u32>, active: &mut std::collections::VecDeque<u32>, time: u32) {
        while let Some(p) = orphans.pop() {
            let p = p as usize;
            let tp = self.tree[p];
            // A new parent: a neighbour in the same tree, rooted, with an open arc to p.
            let mut best: Option<(u32, u32)> = None;
            let mut a = self.first[p];
            while a != NONE {
                let q = self.head[a as usize] as usize;
                // The arc from q towards p must be open in q's direction of flow.
                if self.tree[q] == tp && self.open(tp, a ^ 1) {
                    if let Some(d) = self.rooted(q, time) {
                        if best.is_none_or(|(_, bd)| d < bd) {
                            best = Some((a, d));
                        }
                    }
                }
                a = self.next[a as usize];
            }
            if let Some((a, d)) = best {
                self.parent[p] = a;
                self.stamp[p] = time;
                self.dist[p] = d + 1;
                continue;
            }
            // None: p leaves its tree; its children become orphans, its neighbours that could
            // reach it again become active.
            let mut a = self.first[p];
            while a != NONE {
                let q = self.head[a as usize] as usize;
                if self.tree[q] == tp {
                    if self.open(tp, a ^ 1) {
                        active.push_back(q as u32);
                    }
                    let pq = self.parent[q];
                    if pq != TERMINAL && pq != ORPHAN && pq != NONE && self.head[pq as usize] as usize == p {
                        self.parent[q] = ORPHAN;
                        orphans.push(q as u32);
                    }
                }
                a = self.next[a as usize];
            }
            self.tree[p] = Tree::Free;
            self.parent[p] = NONE;
        }
    }

    /// After [`Graph::max_flow`]: whether node `p` is on the source side of the minimum cut
    /// (the nodes the source still reaches; free nodes go to the sink).
    pub fn source_side(&self, p: usize) -> bool {
        self.tree[p] == Tree::Source
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The minimum cut by trying every labelling.
    fn brute(n: usize, term: &[(f64, f64)], edges: &[(usize, usize, f64, f64)]) -> f64 {
        let mut best = f64::INFINITY;
        for mask in 0u32..(1 << n) {
            let src = |p: usize| mask >> p & 1 == 1;
            let mut c = 0.0;
            for (p, &(s, t)) in term.iter().enumerate() {
                c += if src(p) { t } else { s };
            }
            for &(p, q, pq, qp) in edges {
                if src(p) && !src(q) {
                    c += pq;
                }
                if src(q) && !src(p) {
                    c += qp;
                }
            }
            best = best.min(c);
        }
        best
    }

    #[test]
    fn random_graphs_match_the_brute_force_cut() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for case in 0..300 {
            let n = rng.random_range(2..11);
            let term: Vec<(f64, f64)> = (0..n)
                .map(|_| {
                    let r = |rng: &mut ChaCha8Rng| {
                        if rng.random::<f64>() < 0.4 {
                            rng.random_range(0.0..5.0)
                        } else {
                            0.0
                        }
                    };
                    (r(&mut rng), r(&mut rng))
                })
                .collect();
            let mut edges = Vec::new();
            for p in 0..n {
                for q in p + 1..n {
                    if rng.random::<f64>() < 0.4 {
                        edges.push((p, q, rng.random_range(0.0..3.0), rng.random_range(0.0..3.0)));
                    }
                }
            }
            let mut g = Graph::new(n);
            for (p, &(s, t)) in term.iter().enumerate() {
                g.add_terminal(p, s, t);
            }
            for &(p, q, pq, qp) in &edges {
                g.add_edge(p, q, pq, qp);
            }
            let flow = g.max_flow();
            // The flow counts terminal arcs by their difference: add back the common part.
            let common: f64 = term.iter().map(|&(s, t)| s.min(t)).sum();
            let want = brute(n, &term, &edges);
            assert!((flow + common - want).abs() < 1e-9, "case {case}: flow {} vs cut {want}", flow + common);
            // The labelling the algorithm returns is a minimum cut.
            let mut c = common;
            for (p, &(s, t)) in term.iter().enumerate() {
                let d = s - s.min(t) - (t - s.min(t));
                c += if g.source_side(p) { (-d).max(0.0) } else { d.max(0.0) };
            }
            for &(p, q, pq, qp) in &edges {
                if g.source_side(p) && !g.source_side(q) {
                    c += pq;
                }
                if g.source_side(q) && !g.source_side(p) {
                    c += qp;
                }
            }
            assert!((c - want).abs() < 1e-9, "case {case}: labelling cuts {c}, minimum {want}");
        }
    }

    #[test]
    fn a_grid_is_cut_along_its_cheapest_line() {
        // A 20 x 10 grid, source on the left column, sink on the right; one column of cheap
        // vertical edges' neighbours (column 13 to 14) costs 0.1 per row, the rest 1.
        let (w, h) = (20, 10);
        let mut g = Graph::new(w * h);
        for y in 0..h {
            g.add_terminal(y * w, 100.0, 0.0);
            g.add_terminal(y * w + w - 1, 0.0, 100.0);
            for x in 0..w - 1 {
                let c = if x == 13 { 0.1 } else { 1.0 };
                g.add_edge(y * w + x, y * w + x + 1, c, c);
            }
        }
        for y in 0..h - 1 {
            for x in 0..w {
                g.add_edge(y * w + x, (y + 1) * w + x, 1.0, 1.0);
            }
        }
        let f = g.max_flow();
        assert!((f - 1.0).abs() < 1e-9);
        for y in 0..h {
            for x in 0..w {
                assert_eq!(g.source_side(y * w + x), x <= 13);
            }
        }
    }
}
