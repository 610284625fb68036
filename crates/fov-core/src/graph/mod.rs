//! Directed interaction graphs and their algebra (paper §II–III, docs/model.md §2).
//!
//! An edge $e = (i, j)$ means robot i sees robot j ($p_j \in T_i$) and acts to keep it in view.
//! Edges are sorted lexicographically by (tail, head), the paper's bijection g.
//!
//! * Incidence $B \in \mathbb{R}^{n \times |E|}$: $B_{ve} = +1$ if v is the tail of e, $-1$ if v is its
//!   head, 0 otherwise; $B_+ = \max(B, 0)$ keeps the tails.
//! * Directed edge Laplacian $L_E^d = B^\top B_+$ ($|E| \times |E|$).
//! * The paper's stability matrix and its Theorem 1 condition
//!   $$\bar L = \operatorname{blkdiag}\big(B^\top B_+ \otimes I_2, B_+^\top B_+\big), \qquad \operatorname{sym}(\bar L) = \tfrac12 (\bar L + \bar L^\top) \succeq 0,$$
//!   which gives $\dot V = -\xi^\top \operatorname{sym}(\bar L) \xi \le 0$ for $V = \sum_e k_e \bar V_e$
//!   under the law of [`crate::swarm`] with $K = I$ and no leader input, where ξ stacks the
//!   $k_e$-weighted gradients of $\bar V_e$ with respect to the tail's state ([`DiGraph::theorem1`]).
//!   For a directed path of m edges $\operatorname{sym}(B^\top B_+)$ is tridiagonal with 1 on the diagonal
//!   and $-\tfrac12$ beside it, so $\lambda_{\min} = 1 - \cos(\pi / (m + 1))$.
//!
//! Robots are 0-based here; the user-facing layers print them 1-based.

use crate::error::ConfigError;
use nalgebra::DMatrix;

mod ldl;

pub use ldl::{GraphTooLarge, Resource, WORK_MAX};

/// A directed edge (tail, head), 0-based robot indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Edge {
    /// The robot that sees and acts (i).
    pub tail: usize,
    /// The robot that is seen (j).
    pub head: usize,
}

/// A validated directed graph with sorted edges.
///
/// The paper's leader-follower chain 6 → 5 → 1 → 2 → 3 → 4 (1-based, as [`DiGraph::parse`] reads it) is a
/// directed path of 5 edges: it passes Theorem 1 with $\lambda_{\min} = 1 - \cos(\pi/6)$, and every robot
/// reaches robot 4, the root of Assumption 1.
///
/// ```
/// use fov_core::DiGraph;
///
/// let g = DiGraph::parse(6, "6-5, 5-1, 1-2, 2-3, 3-4").unwrap();
/// assert_eq!(g.edge_count(), 5);
/// // Edges are sorted by (tail, head), 0-based: 1-2 comes first, 6-5 last.
/// assert_eq!((g.edges()[0].tail, g.edges()[0].head), (0, 1));
/// assert_eq!(g.edge_index(5, 4), Some(4));
///
/// // Theorem 1: sym(L̄) ⪰ 0, with the closed-form λ_min of a 5-edge directed path.
/// let want = 1.0 - (std::f64::consts::PI / 6.0).cos();
/// assert!((g.lambda_min() - want).abs() < 1e-12);
/// assert!(g.theorem1());
///
/// // Assumption 1: robot 4 (0-based 3) is reached from every robot.
/// assert_eq!(g.spanning_tree_root(), Some(3));
///
/// // Five robots that all see robot 6, which sees robot 7, violate Theorem 1.
/// let star = DiGraph::parse(7, "1-6,2-6,3-6,4-6,5-6,6-7").unwrap();
/// assert!(!star.theorem1());
/// ```
///
/// Besides the sorted edge list the graph keeps compressed sparse row (CSR) adjacency in both
/// directions, built once: the out-edges of v are the contiguous index range
/// [`DiGraph::out_edges`] (heads ascending), its in-edges the index list [`DiGraph::in_edges`]
/// (tails ascending, hence edge indices ascending). Neighbour queries and degrees are O(1) or
/// O(degree).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DiGraph {
    robots: usize,
    edges: Vec<Edge>,
    /// Out-edges of v: `out_start[v]..out_start[v + 1]` (n + 1 entries).
    out_start: Vec<usize>,
    /// In-edges of v: `in_edge[in_start[v]..in_start[v + 1]]` (n + 1 entries).
    in_start: Vec<usize>,
    /// Edge indices grouped by head, ascending within a head.
    in_edge: Vec<usize>,
}

impl DiGraph {
    /// Builds the graph on `robots` vertices from 0-based `(tail, head)` pairs.
    ///
    /// Refuses zero robots, out-of-range indices, self-loops and duplicate edges.
    pub fn new(robots: usize, edges: &[(usize, usize)]) -> Result<Self, ConfigError> {
        if robots == 0 {
            return Err(ConfigError::new("robots", "at least 1 robot", 0));
        }
        let mut sorted = Vec::with_capacity(edges.len());
        for (k, &(tail, head)) in edges.iter().enumerate() {
            // Built only on error: a graph of 10^5 edges would otherwise format 10^5 names.
            let field = || format!("edges[{k}]");
            for v in [tail, head] {
                if v >= robots {
                    return Err(ConfigError::new(
                        field(),
                        format!("robot numbers between 1 and {robots}"),
                        format!("{}-{} (robot {} does not exist)", tail + 1, head + 1, v + 1),
                    ));
                }
            }
            if tail == head {
                return Err(ConfigError::new(
                    field(),
                    "an edge between two different robots",
                    format!("the self-loop {}-{}", tail + 1, head + 1),
                ));
            }
            sorted.push(Edge { tail, head });
        }
        sorted.sort();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(ConfigError::new(
                "edges",
                "each edge at most once",
                format!("{}-{} twice", w[0].tail + 1, w[0].head + 1),
            ));
        }
        let (out_start, in_start, in_edge) = csr(robots, &sorted);
        Ok(Self {
            robots,
            edges: sorted,
            out_start,
            in_start,
            in_edge,
        })
    }

    /// Parses a 1-based edge list such as `"1-2,2-3, 5-1"`.
    pub fn parse(robots: usize, text: &str) -> Result<Self, ConfigError> {
        let mut pairs = Vec::new();
        for (k, item) in text.split(',').enumerate() {
            let item = item.trim();
            if item.is_empty() {
                if text.trim().is_empty() {
                    break;
                }
                return Err(ConfigError::new(
                    "edges",
                    "a comma-separated list of edges i-j such as 1-2,2-3",
                    format!("an empty item at position {}", k + 1),
                ));
            }
            let parsed = item.split_once('-').and_then(|(a, b)| {
                Some((
                    a.trim().parse::<usize>().ok()?,
                    b.trim().parse::<usize>().ok()?,
                ))
            });
            match parsed {
                Some((a, b)) if a >= 1 && b >= 1 => pairs.push((a - 1, b - 1)),
                Some((a, b)) => {
                    return Err(ConfigError::new(
                        format!("edges[{k}]"),
                        format!("robot numbers between 1 and {robots}"),
                        format!("{a}-{b}"),
                    ));
                }
                None => {
                    return Err(ConfigError::new(
                        format!("edges[{k}]"),
                        "an edge written i-j with robot numbers, such as 1-2",
                        format!("`{item}`"),
                    ));
                }
            }
        }
        Self::new(robots, &pairs)
    }

    /// Number of robots n.
    pub fn robots(&self) -> usize {
        self.robots
    }

    /// The sorted edges.
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// Number of edges |E|.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// Index of edge (tail, head) in the sorted order, if present.
    pub fn edge_index(&self, tail: usize, head: usize) -> Option<usize> {
        self.edges.binary_search(&Edge { tail, head }).ok()
    }

    /// Indices of the out-edges (v, ·) of robot v: a contiguous range of the sorted edge list,
    /// heads ascending.
    #[inline]
    pub fn out_edges(&self, v: usize) -> std::ops::Range<usize> {
        self.out_start[v]..self.out_start[v + 1]
    }

    /// Indices of the in-edges (·, v) of robot v, ascending (so tails ascending).
    #[inline]
    pub fn in_edges(&self, v: usize) -> &[usize] {
        &self.in_edge[self.in_start[v]..self.in_start[v + 1]]
    }

    /// Every in-edge index grouped by head: robot v's [`DiGraph::in_edges`] are
    /// `in_edge_list()[in_range(v)]`.
    #[inline]
    pub(crate) fn in_edge_list(&self) -> &[usize] {
        &self.in_edge
    }

    /// Where robot v's in-edges lie in [`DiGraph::in_edge_list`].
    pub(crate) fn in_range(&self, v: usize) -> std::ops::Range<usize> {
        self.in_start[v]..self.in_start[v + 1]
    }

    /// Out-neighbours N_v⁺ = {j : (v, j) ∈ E}, ascending.
    pub fn out_neighbors(&self, v: usize) -> impl Iterator<Item = usize> + '_ {
        self.edges[self.out_edges(v)].iter().map(|e| e.head)
    }

    /// In-neighbours N_v⁻ = {j : (j, v) ∈ E}, ascending.
    pub fn in_neighbors(&self, v: usize) -> impl Iterator<Item = usize> + '_ {
        self.in_edges(v).iter().map(|&e| self.edges[e].tail)
    }

    /// Out-degree |N_v⁺|.
    #[inline]
    pub fn out_degree(&self, v: usize) -> usize {
        self.out_start[v + 1] - self.out_start[v]
    }

    /// In-degree |N_v⁻|.
    #[inline]
    pub fn in_degree(&self, v: usize) -> usize {
        self.in_start[v + 1] - self.in_start[v]
    }

    /// |N_v⁺| + |N_v⁻|.
    #[inline]
    pub fn degree(&self, v: usize) -> usize {
        self.out_degree(v) + self.in_degree(v)
    }

    /// Incidence matrix B (n × |E|): $B_{ve} = +1$ at the tail of e, $-1$ at its head.
    pub fn incidence(&self) -> DMatrix<f64> {
        let mut b = DMatrix::zeros(self.robots, self.edges.len());
        for (k, e) in self.edges.iter().enumerate() {
            b[(e.tail, k)] = 1.0;
            b[(e.head, k)] = -1.0;
        }
        b
    }

    /// B₊ = max(B, 0): the tail part of the incidence matrix.
    pub fn incidence_plus(&self) -> DMatrix<f64> {
        self.incidence().map(|x| x.max(0.0))
    }

    /// Directed edge Laplacian $L_E^d = B^\top B_+$ (|E| × |E|).
    pub fn edge_laplacian(&self) -> DMatrix<f64> {
        self.incidence().transpose() * self.incidence_plus()
    }

    /// The paper's stability matrix $\bar L = \operatorname{blkdiag}(B^\top B_+ \otimes I_2, B_+^\top B_+)$
    /// (3|E| × 3|E|), with the xy components of ξ interleaved per edge and the θ components last.
    pub fn stability_matrix(&self) -> DMatrix<f64> {
        let m = self.edges.len();
        let le = self.edge_laplacian();
        let bp = self.incidence_plus();
        let lt = bp.transpose() * &bp;
        let mut out = DMatrix::zeros(3 * m, 3 * m);
        for r in 0..m {
            for c in 0..m {
                out[(2 * r, 2 * c)] = le[(r, c)];
                out[(2 * r + 1, 2 * c + 1)] = le[(r, c)];
                out[(2 * m + r, 2 * m + c)] = lt[(r, c)];
            }
        }
        out
    }

    /// Smallest eigenvalue of $\operatorname{sym}(\bar L) = (\bar L + \bar L^\top)/2$; 0 for a graph without edges.
    ///
    /// Up to [`DENSE_EDGES_MAX`] edges this is [`DiGraph::lambda_min_dense`], beyond it
    /// [`DiGraph::lambda_min_sparse`] (equal to 1e-9).
    pub fn lambda_min(&self) -> f64 {
        match self.lambda_min_within(u64::MAX, u64::MAX) {
            Ok(l) => l,
            Err(e) => unreachable!("an unlimited budget is never passed: {e}"),
        }
    }

    /// [`DiGraph::lambda_min`] within a memory budget (bytes) and a work budget (operations):
    /// the same number, or [`GraphTooLarge`] before an allocation or the work would pass them
    /// (the sparse path's fill; the dense path of at most [`DENSE_EDGES_MAX`] edges needs under
    /// 2 MB and 10⁸ operations).
    pub fn lambda_min_within(
        &self,
        budget_bytes: u64,
        budget_operations: u64,
    ) -> Result<f64, GraphTooLarge> {
        if self.edges.len() <= DENSE_EDGES_MAX {
            Ok(self.lambda_min_dense())
        } else {
            self.lambda_min_sparse_with(
                ldl::DENSE_BLOCK_MAX,
                ldl::Budget::new(budget_bytes, budget_operations),
            )
        }
    }

    /// [`DiGraph::theorem1`] within budgets, as [`DiGraph::lambda_min_within`].
    pub fn theorem1_within(
        &self,
        budget_bytes: u64,
        budget_operations: u64,
    ) -> Result<bool, GraphTooLarge> {
        if self.edges.len() <= DENSE_EDGES_MAX {
            Ok(self.lambda_min_dense() >= -THEOREM1_TOL)
        } else {
            self.theorem1_sparse_with(ldl::Budget::new(budget_bytes, budget_operations))
        }
    }

    /// ([`DiGraph::lambda_min`], [`DiGraph::theorem1`]) within budgets, as
    /// [`DiGraph::lambda_min_within`]: the same two answers, with one eigenvalue solve (dense
    /// path) or one fill-reducing order and symbolic factorisation per component (sparse path)
    /// where the two functions apart take two.
    pub fn lambda_min_and_theorem1_within(
        &self,
        budget_bytes: u64,
        budget_operations: u64,
    ) -> Result<(f64, bool), GraphTooLarge> {
        if self.edges.len() <= DENSE_EDGES_MAX {
            let l = self.lambda_min_dense();
            Ok((l, l >= -THEOREM1_TOL))
        } else {
            self.lambda_min_and_theorem1_sparse_with(ldl::Budget::new(
                budget_bytes,
                budget_operations,
            ))
        }
    }

    /// λ_min of the dense 3|E| × 3|E| matrix sym(L̄): O(|E|³), the reference for the sparse path.
    pub fn lambda_min_dense(&self) -> f64 {
        if self.edges.is_empty() {
            return 0.0;
        }
        let l = self.stability_matrix();
        let sym = (&l + l.transpose()) * 0.5;
        sym.symmetric_eigenvalues().min()
    }

    /// The paper's Theorem 1 condition $\operatorname{sym}(\bar L) \succeq 0$, tested as
    /// λ_min ≥ −[`THEOREM1_TOL`]: densely up to [`DENSE_EDGES_MAX`] edges, else by
    /// [`DiGraph::theorem1_sparse`].
    pub fn theorem1(&self) -> bool {
        match self.theorem1_within(u64::MAX, u64::MAX) {
            Ok(t) => t,
            Err(e) => unreachable!("an unlimited budget is never passed: {e}"),
        }
    }

    /// Assumption 1: the robot reached from every other robot by following edges i→j, if any.
    ///
    /// Returns the smallest such robot (0-based). For a connected leader-follower graph this is
    /// the leader, the root of the spanning tree of the reversed graph.
    ///
    /// O(n + |E|): a depth-first search of the reversed graph over all robots finishes last at a
    /// robot c that, if any robot is reached from all, is one of them (the "mother vertex" argument:
    /// c's search tree is the last one started, and a root's tree would have contained everything);
    /// one reversed search from c checks it. Every root is then reached from c along i→j, and every
    /// robot reached from c is a root, so a forward search from c lists the roots.
    pub fn spanning_tree_root(&self) -> Option<usize> {
        let n = self.robots;
        // Iterative DFS on the reversed graph (a step from v goes to the tails of its in-edges).
        let mut visited = vec![false; n];
        let mut stack: Vec<(usize, usize)> = Vec::new();
        let mut last = 0;
        for s in 0..n {
            if visited[s] {
                continue;
            }
            visited[s] = true;
            stack.push((s, 0));
            while let Some(&mut (v, ref mut next)) = stack.last_mut() {
                let ins = self.in_edges(v);
                if *next < ins.len() {
                    let u = self.edges[ins[*next]].tail;
                    *next += 1;
                    if !visited[u] {
                        visited[u] = true;
                        stack.push((u, 0));
                    }
                } else {
                    stack.pop();
                }
            }
            last = s;
        }
        let c = last;
        // Does every robot reach c?
        let mut reached = vec![false; n];
        reached[c] = true;
        let mut todo = vec![c];
        let mut count = 1;
        while let Some(v) = todo.pop() {
            for &e in self.in_edges(v) {
                let u = self.edges[e].tail;
                if !reached[u] {
                    reached[u] = true;
                    count += 1;
                    todo.push(u);
                }
            }
        }
        if count < n {
            return None;
        }
        // The roots are the robots reached from c along i→j; the smallest of them.
        let mut root = vec![false; n];
        root[c] = true;
        todo.push(c);
        while let Some(v) = todo.pop() {
            for e in self.out_edges(v) {
                let u = self.edges[e].head;
                if !root[u] {
                    root[u] = true;
                    todo.push(u);
                }
            }
        }
        root.iter().position(|&r| r)
    }
}

/// CSR adjacency of sorted edges: (out_start, in_start, in_edge).
fn csr(n: usize, edges: &[Edge]) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut out_start = vec![0; n + 1];
    let mut in_start = vec![0; n + 1];
    for e in edges {
        out_start[e.tail + 1] += 1;
        in_start[e.head + 1] += 1;
    }
    for v in 0..n {
        out_start[v + 1] += out_start[v];
        in_start[v + 1] += in_start[v];
    }
    let mut fill = in_start.clone();
    let mut in_edge = vec![0; edges.len()];
    // Edge indices ascend, so each head's list comes out ascending.
    for (k, e) in edges.iter().enumerate() {
        in_edge[fill[e.head]] = k;
        fill[e.head] += 1;
    }
    (out_start, in_start, in_edge)
}

/// Graphs with at most this many edges use the dense eigenvalue path in [`DiGraph::lambda_min`]
/// and [`DiGraph::theorem1`] (the numbers they have always reported); larger ones the sparse one.
pub const DENSE_EDGES_MAX: usize = 100;

/// Tolerance of [`DiGraph::theorem1`]: sym(L̄) ⪰ −1e-9·I.
pub const THEOREM1_TOL: f64 = 1e-9;

impl DiGraph {
    /// Edge indices of every weakly connected component that has edges, each ascending.
    pub fn edge_components(&self) -> Vec<Vec<usize>> {
        let n = self.robots;
        let mut up: Vec<usize> = (0..n).collect();
        fn find(up: &mut [usize], mut v: usize) -> usize {
            while up[v] != v {
                up[v] = up[up[v]];
                v = up[v];
            }
            v
        }
        for e in &self.edges {
            let (a, b) = (find(&mut up, e.tail), find(&mut up, e.head));
            if a != b {
                up[a.max(b)] = a.min(b);
            }
        }
        let mut slot = vec![usize::MAX; n];
        let mut out: Vec<Vec<usize>> = Vec::new();
        for (k, e) in self.edges.iter().enumerate() {
            let r = find(&mut up, e.tail);
            if slot[r] == usize::MAX {
                slot[r] = out.len();
                out.push(Vec::new());
            }
            out[slot[r]].push(k);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The directed path 0 → 1 → … → n − 1.
    pub(crate) fn path(n: usize) -> DiGraph {
        let e: Vec<_> = (0..n - 1).map(|i| (i, i + 1)).collect();
        DiGraph::new(n, &e).unwrap()
    }

    #[test]
    fn columns_of_incidence_sum_to_zero() {
        let g = DiGraph::parse(6, "1-2,2-3,3-4,5-1,6-5").unwrap();
        let b = g.incidence();
        for c in 0..b.ncols() {
            assert_eq!(b.column(c).sum(), 0.0);
        }
        assert_eq!(
            g.edges()[3],
            Edge { tail: 4, head: 0 },
            "sorted by (tail, head)"
        );
    }

    #[test]
    fn edge_and_node_laplacians_share_nonzero_spectrum() {
        // Bᵀ B₊ (|E|×|E|) and B₊ Bᵀ (n×n, the out-degree Laplacian) are AB and BA.
        let g = DiGraph::parse(6, "1-2,2-3,3-4,5-1,6-5,1-3,6-1").unwrap();
        let b = g.incidence();
        let bp = g.incidence_plus();
        let node = &bp * b.transpose();
        // Out-degree Laplacian D_out − A.
        for v in 0..6 {
            let out: f64 = g.out_neighbors(v).count() as f64;
            assert_eq!(node[(v, v)], out);
            for w in g.out_neighbors(v) {
                assert_eq!(node[(v, w)], -1.0);
            }
        }
        let mut a: Vec<_> = g
            .edge_laplacian()
            .complex_eigenvalues()
            .iter()
            .filter(|z| z.norm() > 1e-9)
            .map(|z| (z.re, z.im.abs()))
            .collect();
        let mut b2: Vec<_> = node
            .complex_eigenvalues()
            .iter()
            .filter(|z| z.norm() > 1e-9)
            .map(|z| (z.re, z.im.abs()))
            .collect();
        a.sort_by(|x, y| x.partial_cmp(y).unwrap());
        b2.sort_by(|x, y| x.partial_cmp(y).unwrap());
        assert_eq!(a.len(), b2.len());
        // Repeated eigenvalues of non-normal matrices are only accurate to ~√ε.
        for (x, y) in a.iter().zip(&b2) {
            assert!(
                (x.0 - y.0).abs() < 1e-6 && (x.1 - y.1).abs() < 1e-6,
                "{x:?} vs {y:?}"
            );
        }
        // Exact form of the same statement: tr((BᵀB₊)^k) = tr((B₊Bᵀ)^k) for every k.
        let le = g.edge_laplacian();
        let (mut pe, mut pn) = (le.clone(), node.clone());
        for _ in 0..8 {
            assert!((pe.trace() - pn.trace()).abs() < 1e-9 * (1.0 + pe.trace().abs()));
            pe = &pe * &le;
            pn = &pn * &node;
        }
    }

    #[test]
    fn directed_path_lambda_min_closed_form() {
        let g = path(4);
        let want = 1.0 - (std::f64::consts::PI / 4.0).cos();
        assert!((g.lambda_min() - want).abs() < 1e-12, "{}", g.lambda_min());
        assert!(g.theorem1());
        assert_eq!(g.spanning_tree_root(), Some(3));
    }

    #[test]
    fn five_way_in_star_into_a_relay_violates_theorem1() {
        // Five robots see robot 6, which sees robot 7: sym(BᵀB₊) = [[I₅, −½𝟙],[−½𝟙ᵀ, 1]],
        // λ_min = 1 − √5/2 < 0.
        let g = DiGraph::parse(7, "1-6,2-6,3-6,4-6,5-6,6-7").unwrap();
        assert!((g.lambda_min() - (1.0 - 5f64.sqrt() / 2.0)).abs() < 1e-12);
        assert!(!g.theorem1());
    }

    #[test]
    fn stars_have_closed_form_edge_laplacians() {
        let out = DiGraph::parse(4, "1-2,1-3,1-4").unwrap();
        assert_eq!(out.edge_laplacian(), DMatrix::from_element(3, 3, 1.0));
        let inn = DiGraph::parse(4, "2-1,3-1,4-1").unwrap();
        assert_eq!(inn.edge_laplacian(), DMatrix::identity(3, 3));
    }

    #[test]
    fn spanning_tree_detection() {
        assert_eq!(
            DiGraph::parse(6, "1-2,2-3,3-4,5-1,6-5")
                .unwrap()
                .spanning_tree_root(),
            Some(3)
        );
        assert_eq!(
            DiGraph::parse(4, "1-2,3-4").unwrap().spanning_tree_root(),
            None
        );
    }

    /// Random small graphs: up to 8 robots, any edge set.
    pub(crate) fn small_graph() -> impl Strategy<Value = DiGraph> {
        (2usize..9).prop_flat_map(|n| {
            proptest::collection::vec((0..n, 0..n), 0..(2 * n)).prop_map(move |pairs| {
                let mut e: Vec<_> = pairs.into_iter().filter(|(a, b)| a != b).collect();
                e.sort();
                e.dedup();
                DiGraph::new(n, &e).unwrap()
            })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        /// The O(n + |E|) root is the smallest robot that every robot reaches.
        #[test]
        fn spanning_tree_root_matches_brute_force(g in small_graph()) {
            let n = g.robots();
            let brute = (0..n).find(|&root| {
                let mut reached = vec![false; n];
                reached[root] = true;
                let mut stack = vec![root];
                while let Some(v) = stack.pop() {
                    for u in g.in_neighbors(v) {
                        if !reached[u] {
                            reached[u] = true;
                            stack.push(u);
                        }
                    }
                }
                reached.iter().all(|&r| r)
            });
            prop_assert_eq!(g.spanning_tree_root(), brute);
        }

        /// CSR adjacency agrees with a scan of the edge list.
        #[test]
        fn csr_adjacency_matches_the_edge_list(g in small_graph()) {
            for v in 0..g.robots() {
                let outs: Vec<_> = g.edges().iter().filter(|e| e.tail == v).map(|e| e.head).collect();
                let ins: Vec<_> = g.edges().iter().filter(|e| e.head == v).map(|e| e.tail).collect();
                prop_assert_eq!(g.out_neighbors(v).collect::<Vec<_>>(), outs.clone());
                prop_assert_eq!(g.in_neighbors(v).collect::<Vec<_>>(), ins.clone());
                prop_assert_eq!(g.degree(v), outs.len() + ins.len());
                for e in g.out_edges(v) {
                    prop_assert_eq!(g.edges()[e].tail, v);
                }
            }
        }
    }

    #[test]
    fn bad_edge_lists_are_refused_with_the_reason() {
        let e = DiGraph::parse(3, "1-2,2-4").unwrap_err();
        assert!(e.to_string().contains("robot 4 does not exist"), "{e}");
        let e = DiGraph::parse(3, "1-1").unwrap_err();
        assert!(e.to_string().contains("self-loop"), "{e}");
        let e = DiGraph::parse(3, "1-2,1-2").unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
        let e = DiGraph::parse(3, "1-2,x").unwrap_err();
        assert!(e.to_string().contains("`x`"), "{e}");
        let e = DiGraph::parse(3, "0-2").unwrap_err();
        assert!(e.field.contains("edges[0]"), "{e}");
        assert!(DiGraph::parse(0, "").is_err());
    }
}
