//! The match graph: images as nodes, verified pairs as edges weighted by their inlier counts;
//! its connected components, a maximum spanning tree and its centre.

/// A verified pair: images `i` and `j` and the weight of their edge (inliers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Edge {
    pub i: usize,
    pub j: usize,
    pub weight: f64,
}

/// Union-find over `n` nodes.
struct Sets {
    parent: Vec<usize>,
}

impl Sets {
    fn new(n: usize) -> Sets {
        Sets { parent: (0..n).collect() }
    }
    fn find(&mut self, mut a: usize) -> usize {
        while self.parent[a] != a {
            self.parent[a] = self.parent[self.parent[a]];
            a = self.parent[a];
        }
        a
    }
    /// Join the sets of a and b; false if they were one already.
    fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.parent[ra.max(rb)] = ra.min(rb);
        true
    }
}

/// The connected components of `n` nodes, each sorted, ordered by their smallest node.
pub(crate) fn components(n: usize, edges: &[Edge]) -> Vec<Vec<usize>> {
    let mut s = Sets::new(n);
    for e in edges {
        s.union(e.i, e.j);
    }
    let mut by_root: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for v in 0..n {
        let r = s.find(v);
        by_root.entry(r).or_default().push(v);
    }
    by_root.into_values().collect()
}

/// A maximum spanning forest (Kruskal): the heaviest edges that close no loop, ties broken by
/// the pair's indices, so the same graph always gives the same tree.
pub(crate) fn max_spanning_tree(n: usize, edges: &[Edge]) -> Vec<Edge> {
    let mut sorted: Vec<Edge> = edges.to_vec();
    sorted.sort_by(|a, b| b.weight.total_cmp(&a.weight).then((a.i, a.j).cmp(&(b.i, b.j))));
    let mut s = Sets::new(n);
    sorted.into_iter().filter(|e| s.union(e.i, e.j)).collect()
}

/// Neighbours of each node in `tree`.
pub(crate) fn adjacency(n: usize, tree: &[Edge]) -> Vec<Vec<(usize, usize)>> {
    let mut adj = vec![Vec::new(); n];
    for (k, e) in tree.iter().enumerate() {
        adj[e.i].push((e.j, k));
        adj[e.j].push((e.i, k));
    }
    adj
}

/// Hops from `root` to every node of its tree (`usize::MAX` for nodes outside it) and, for
/// each reached node, the tree edge it was reached by (`None` for the root), in breadth-first
/// order.
pub(crate) fn bfs(adj: &[Vec<(usize, usize)>], root: usize) -> (Vec<usize>, Vec<(usize, Option<usize>)>) {
    let mut depth = vec![usize::MAX; adj.len()];
    let mut order = vec![(root, None)];
    depth[root] = 0;
    let mut k = 0;
    while k < order.len() {
        let v = order[k].0;
        for &(w, e) in &adj[v] {
            if depth[w] == usize::MAX {
                depth[w] = depth[v] + 1;
                order.push((w, Some(e)));
            }
        }
        k += 1;
    }
    (depth, order)
}

/// The centre of the tree spanning `nodes`: the node whose farthest node is fewest hops away
/// (chained homographies drift least from it); ties to the heavier total edge weight, then to
/// the lower index.
pub(crate) fn centre(nodes: &[usize], tree: &[Edge], n: usize) -> usize {
    let adj = adjacency(n, tree);
    let mut weight = vec![0.0; n];
    for e in tree {
        weight[e.i] += e.weight;
        weight[e.j] += e.weight;
    }
    let mut best = (usize::MAX, f64::NEG_INFINITY, usize::MAX);
    for &v in nodes {
        let (depth, _) = bfs(&adj, v);
        let ecc = nodes.iter().map(|&w| depth[w]).max().unwrap_or(0);
        let key = (ecc, weight[v], v);
        if key.0 < best.0 || (key.0 == best.0 && (key.1 > best.1 || (key.1 == best.1 && key.2 < best.2))) {
            best = key;
        }
    }
    best.2
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(i: usize, j: usize, w: f64) -> Edge {
        Edge { i, j, weight: w }
    }

    #[test]
    fn components_tree_and_centre() {
        // 0-1-2-3-4 a chain with a heavy shortcut 0-2, node 5 alone, 6-7 apart.
        let edges = [e(0, 1, 10.0), e(1, 2, 10.0), e(2, 3, 10.0), e(3, 4, 10.0), e(0, 2, 50.0), e(6, 7, 5.0)];
        let comps = components(8, &edges);
        assert_eq!(comps, vec![vec![0, 1, 2, 3, 4], vec![5], vec![6, 7]]);
        let tree = max_spanning_tree(8, &edges);
        assert_eq!(tree.len(), 5);
        assert!(tree.contains(&e(0, 2, 50.0)));
        // The tree 1-0-2-3-4 (or 0-1-2...), centre 2: at most 2 hops from every node.
        assert_eq!(centre(&comps[0], &tree, 8), 2);
        let (depth, order) = bfs(&adjacency(8, &tree), 2);
        assert_eq!(depth[4], 2);
        assert_eq!(order[0], (2, None));
        assert_eq!(depth[5], usize::MAX);
    }
}
