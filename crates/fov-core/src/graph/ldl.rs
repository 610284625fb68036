//! The sparse Theorem 1 test: λ_min of $\operatorname{sym}(B^\top B_+)$ per weakly connected
//! component, from Sylvester inertia counts of a sparse LDLᵀ factorisation (docs/model.md §2).
//!
//! For a component's symmetric edge matrix $S$ and a shift σ, $P (S - \sigma I) P^\top = L D L^\top$
//! (P a minimum-degree order, no pivoting) has as many pivots $d_k \le 0$ as S has eigenvalues
//! $\le \sigma$; bisection on σ gives λ_min, and one factorisation at $\sigma = -10^{-9}$ decides
//! Theorem 1.

use super::{DiGraph, Edge, THEOREM1_TOL};
use nalgebra::DMatrix;

/// Weakly connected components with at most this many edges get a dense eigenvalue solve of
/// their block in [`DiGraph::lambda_min_sparse`]; larger ones the sparse inertia bisection.
const DENSE_BLOCK_MAX: usize = 64;

/// The symmetric edge matrix $S = \operatorname{sym}(B^\top B_+)$ of one weakly connected
/// component, in compressed rows over local edge indices (diagonal included).
struct SymBlock {
    /// Row starts (len + 1).
    start: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
}

impl SymBlock {
    /// $S_{ef} = [t_e = t_f] - \tfrac12([h_e = t_f] + [h_f = t_e])$ over the edges `edges` (global
    /// indices, ascending) of one component; `local` maps global to local indices.
    fn new(g: &DiGraph, edges: &[usize], local: &[usize]) -> Self {
        let mut start = Vec::with_capacity(edges.len() + 1);
        let mut col = Vec::new();
        let mut val = Vec::new();
        let mut row: Vec<(usize, f64)> = Vec::new();
        start.push(0);
        for &e in edges {
            let Edge { tail, head } = g.edges[e];
            row.clear();
            // Same tail (e itself included: the diagonal 1).
            row.extend(g.out_edges(tail).map(|f| (local[f], 1.0)));
            // f leaves e's head, or f enters e's tail.
            row.extend(g.out_edges(head).map(|f| (local[f], -0.5)));
            row.extend(g.in_edges(tail).iter().map(|&f| (local[f], -0.5)));
            row.sort_unstable_by_key(|p| p.0);
            for &(c, v) in row.iter() {
                if col.len() > *start.last().unwrap() && *col.last().unwrap() == c {
                    *val.last_mut().unwrap() += v;
                } else {
                    col.push(c);
                    val.push(v);
                }
            }
            start.push(col.len());
        }
        Self { start, col, val }
    }

    fn len(&self) -> usize {
        self.start.len() - 1
    }

    fn dense(&self) -> DMatrix<f64> {
        let m = self.len();
        let mut d = DMatrix::zeros(m, m);
        for r in 0..m {
            for p in self.start[r]..self.start[r + 1] {
                d[(r, self.col[p])] = self.val[p];
            }
        }
        d
    }

    /// Gershgorin lower bound $\min_e (S_{ee} - \sum_{f \ne e} |S_{ef}|)$.
    fn gershgorin_lower(&self) -> f64 {
        (0..self.len())
            .map(|r| {
                let mut s = 0.0;
                for p in self.start[r]..self.start[r + 1] {
                    let v = self.val[p];
                    s += if self.col[p] == r { v } else { -v.abs() };
                }
                s
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// A fill-reducing elimination order of the block's pattern: minimum degree, with the fill
/// edges added explicitly (no fill at all on chains and trees).
fn minimum_degree(b: &SymBlock) -> Vec<usize> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let m = b.len();
    let mut adj: Vec<Vec<usize>> = (0..m)
        .map(|r| {
            b.col[b.start[r]..b.start[r + 1]]
                .iter()
                .copied()
                .filter(|&c| c != r)
                .collect()
        })
        .collect();
    let mut gone = vec![false; m];
    let mut heap: BinaryHeap<Reverse<(usize, usize)>> =
        (0..m).map(|v| Reverse((adj[v].len(), v))).collect();
    let mut order = Vec::with_capacity(m);
    let mut merged = Vec::new();
    while let Some(Reverse((deg, v))) = heap.pop() {
        if gone[v] || deg != adj[v].len() {
            continue;
        }
        gone[v] = true;
        order.push(v);
        let nbrs = std::mem::take(&mut adj[v]);
        for &u in &nbrs {
            // adj[u] ← (adj[u] ∪ nbrs) \ {u, v}, kept sorted.
            merged.clear();
            let (a, c) = (&adj[u], &nbrs);
            let (mut i, mut j) = (0, 0);
            while i < a.len() || j < c.len() {
                let next = match (a.get(i), c.get(j)) {
                    (Some(&x), Some(&y)) if x == y => {
                        i += 1;
                        j += 1;
                        x
                    }
                    (Some(&x), Some(&y)) if x < y => {
                        i += 1;
                        x
                    }
                    (Some(_), Some(&y)) => {
                        j += 1;
                        y
                    }
                    (Some(&x), None) => {
                        i += 1;
                        x
                    }
                    (None, Some(&y)) => {
                        j += 1;
                        y
                    }
                    (None, None) => unreachable!(),
                };
                if next != u && next != v {
                    merged.push(next);
                }
            }
            std::mem::swap(&mut adj[u], &mut merged);
            heap.push(Reverse((adj[u].len(), u)));
        }
    }
    order
}

/// LDLᵀ of $P (S - \sigma I) P^\top$ without pivoting, for inertia counts (Sylvester's law:
/// the number of negative pivots is the number of eigenvalues below σ). Up-looking, column by
/// column along the elimination tree; symbolic part once, numeric part per shift.
struct Ldl {
    /// Upper triangle of the permuted matrix by columns: rows ≤ column.
    ap: Vec<usize>,
    ai: Vec<usize>,
    ax: Vec<f64>,
    parent: Vec<usize>,
    lp: Vec<usize>,
    lnz: Vec<usize>,
    li: Vec<usize>,
    lx: Vec<f64>,
    d: Vec<f64>,
    y: Vec<f64>,
    pattern: Vec<usize>,
    flag: Vec<usize>,
}

impl Ldl {
    fn new(b: &SymBlock) -> Self {
        const NONE: usize = usize::MAX;
        let m = b.len();
        let order = minimum_degree(b);
        let mut inv = vec![0; m];
        for (k, &v) in order.iter().enumerate() {
            inv[v] = k;
        }
        let (mut ap, mut ai, mut ax) = (vec![0], Vec::new(), Vec::new());
        let mut col: Vec<(usize, f64)> = Vec::new();
        for &v in &order {
            let k = inv[v];
            col.clear();
            for p in b.start[v]..b.start[v + 1] {
                let i = inv[b.col[p]];
                if i <= k {
                    col.push((i, b.val[p]));
                }
            }
            col.sort_unstable_by_key(|p| p.0);
            ai.extend(col.iter().map(|p| p.0));
            ax.extend(col.iter().map(|p| p.1));
            ap.push(ai.len());
        }
        // Elimination tree and column counts of L.
        let mut parent = vec![NONE; m];
        let mut flag = vec![NONE; m];
        let mut lnz = vec![0; m];
        for k in 0..m {
            flag[k] = k;
            for p in ap[k]..ap[k + 1] {
                let mut i = ai[p];
                while i < k && flag[i] != k {
                    if parent[i] == NONE {
                        parent[i] = k;
                    }
                    lnz[i] += 1;
                    flag[i] = k;
                    i = parent[i];
                }
            }
        }
        let mut lp = vec![0; m + 1];
        for k in 0..m {
            lp[k + 1] = lp[k] + lnz[k];
        }
        let nnz = lp[m];
        Self {
            ap,
            ai,
            ax,
            parent,
            lp,
            lnz,
            li: vec![0; nnz],
            lx: vec![0.0; nnz],
            d: vec![0.0; m],
            y: vec![0.0; m],
            pattern: vec![0; m],
            flag,
        }
    }

    /// Whether S has an eigenvalue below σ (a zero pivot counts as below): whether the
    /// factorisation meets a pivot ≤ 0, stopping at the first (the pivots before it are those of
    /// the full factorisation, so the answer is that of the full inertia count).
    fn any_below(&mut self, sigma: f64) -> bool {
        self.factor(sigma, 1) >= 1
    }

    /// The numeric factorisation of $S - \sigma I$ up to the `stop`-th pivot ≤ 0; returns the
    /// number of such pivots met.
    fn factor(&mut self, sigma: f64, stop: usize) -> usize {
        const NONE: usize = usize::MAX;
        let m = self.d.len();
        self.flag.fill(NONE);
        let mut negative = 0;
        for k in 0..m {
            self.y[k] = 0.0;
            let mut top = m;
            self.flag[k] = k;
            self.lnz[k] = 0;
            for p in self.ap[k]..self.ap[k + 1] {
                let mut i = self.ai[p];
                self.y[i] += if i == k {
                    self.ax[p] - sigma
                } else {
                    self.ax[p]
                };
                let mut len = 0;
                while self.flag[i] != k {
                    self.pattern[len] = i;
                    len += 1;
                    self.flag[i] = k;
                    i = self.parent[i];
                }
                while len > 0 {
                    top -= 1;
                    len -= 1;
                    self.pattern[top] = self.pattern[len];
                }
            }
            let mut dk = self.y[k];
            self.y[k] = 0.0;
            while top < m {
                let i = self.pattern[top];
                let yi = self.y[i];
                self.y[i] = 0.0;
                let end = self.lp[i] + self.lnz[i];
                for p in self.lp[i]..end {
                    self.y[self.li[p]] -= self.lx[p] * yi;
                }
                let l_ki = yi / self.d[i];
                dk -= l_ki * yi;
                self.li[end] = k;
                self.lx[end] = l_ki;
                self.lnz[i] += 1;
                top += 1;
            }
            if dk <= 0.0 {
                negative += 1;
                if negative >= stop {
                    return negative;
                }
                if dk == 0.0 {
                    dk = -f64::EPSILON;
                }
            }
            self.d[k] = dk;
        }
        negative
    }
}

impl DiGraph {
    /// λ_min(sym L̄) without dense matrices of the whole graph.
    ///
    /// $\operatorname{sym}(\bar L) = \operatorname{blkdiag}(S \otimes I_2, B_+^\top B_+)$ with
    /// $S = \operatorname{sym}(B^\top B_+)$, $S_{ef} = [t_e = t_f] - \tfrac12([h_e = t_f] + [h_f = t_e])$.
    /// The Gram matrix $B_+^\top B_+$ is block diagonal by tail with all-ones blocks of size
    /// $d^+_v$, so its λ_min is 0 if some robot has two out-edges and 1 otherwise. S is block
    /// diagonal by weakly connected component; a block of at most 64 edges gets a dense
    /// eigenvalue solve, a larger one bisection on Sylvester inertia counts of sparse LDLᵀ
    /// factorisations of $S - \sigma I$ (minimum-degree order: no fill on chains and trees), to
    /// 1e-13 absolute, starting from Gershgorin's bound. 0 for a graph without edges.
    pub fn lambda_min_sparse(&self) -> f64 {
        self.lambda_min_sparse_with(DENSE_BLOCK_MAX)
    }

    pub(crate) fn lambda_min_sparse_with(&self, dense_block_max: usize) -> f64 {
        if self.edges.is_empty() {
            return 0.0;
        }
        let gram = if (0..self.robots).any(|v| self.out_degree(v) >= 2) {
            0.0
        } else {
            1.0
        };
        let mut local = vec![0; self.edges.len()];
        let mut lam: f64 = gram;
        for comp in self.edge_components() {
            for (k, &e) in comp.iter().enumerate() {
                local[e] = k;
            }
            let block = SymBlock::new(self, &comp, &local);
            let l = if block.len() <= dense_block_max {
                block.dense().symmetric_eigenvalues().min()
            } else {
                let mut ldl = Ldl::new(&block);
                let (mut lo, mut hi) = (block.gershgorin_lower() - 1e-3, 1.0);
                while hi - lo > 1e-13 {
                    let mid = 0.5 * (lo + hi);
                    if ldl.any_below(mid) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                0.5 * (lo + hi)
            };
            lam = lam.min(l);
        }
        lam
    }

    /// Theorem 1 without dense matrices: whether $S + 10^{-9} I$ has no negative pivot (one
    /// sparse LDLᵀ per weakly connected component; the Gram block is always ⪰ 0).
    pub fn theorem1_sparse(&self) -> bool {
        let mut local = vec![0; self.edges.len()];
        self.edge_components().iter().all(|comp| {
            for (k, &e) in comp.iter().enumerate() {
                local[e] = k;
            }
            let block = SymBlock::new(self, comp, &local);
            !Ldl::new(&block).any_below(-THEOREM1_TOL)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{path, small_graph};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        /// Sparse λ_min (dense blocks, and LDLᵀ bisection forced on every block) = dense λ_min.
        #[test]
        fn sparse_lambda_min_matches_dense(g in small_graph()) {
            let dense = g.lambda_min_dense();
            let sparse = g.lambda_min_sparse();
            let ldl = g.lambda_min_sparse_with(0);
            prop_assert!((dense - sparse).abs() < 1e-9, "dense {} vs sparse {}", dense, sparse);
            prop_assert!((dense - ldl).abs() < 1e-9, "dense {} vs LDLᵀ bisection {}", dense, ldl);
            if (dense + THEOREM1_TOL).abs() > 1e-10 {
                prop_assert_eq!(g.theorem1_sparse(), dense >= -THEOREM1_TOL);
            }
        }
    }

    #[test]
    fn long_chain_and_in_star_relay_by_the_sparse_path() {
        // A directed path of m edges: λ_min = 1 − cos(π/(m+1)) ≈ 1.2e-8 for m = 19 999.
        let g = path(20_000);
        let m = g.edge_count() as f64;
        let want = 1.0 - (std::f64::consts::PI / (m + 1.0)).cos();
        let got = g.lambda_min();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        assert!(g.theorem1());
        assert_eq!(g.spanning_tree_root(), Some(19_999));
        // 200 copies of the five-way in-star into a relay: λ_min = 1 − √5/2 per block.
        let mut e = Vec::new();
        for c in 0..200 {
            let o = 7 * c;
            for t in 0..5 {
                e.push((o + t, o + 5));
            }
            e.push((o + 5, o + 6));
        }
        let g = DiGraph::new(1400, &e).unwrap();
        assert_eq!(g.edge_components().len(), 200);
        assert!((g.lambda_min() - (1.0 - 5f64.sqrt() / 2.0)).abs() < 1e-12);
        assert!(!g.theorem1());
    }
}
