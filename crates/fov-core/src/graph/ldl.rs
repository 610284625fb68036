//! The sparse Theorem 1 test: λ_min of $\operatorname{sym}(B^\top B_+)$ per weakly connected
//! component, from Sylvester inertia counts of a sparse LDLᵀ factorisation (docs/model.md §2).
//!
//! For a component's symmetric edge matrix $S$ and a shift σ, $P (S - \sigma I) P^\top = L D L^\top$
//! (P a minimum-degree order, no pivoting) has as many pivots $d_k \le 0$ as S has eigenvalues
//! $\le \sigma$; bisection on σ gives λ_min, and one factorisation at $\sigma = -10^{-9}$ decides
//! Theorem 1.

use super::{DiGraph, Edge, THEOREM1_TOL};
use nalgebra::DMatrix;

/// The sparse Theorem 1 test of a graph would pass a limit: refused before the allocation or
/// the work, with what was known to be needed when the limit was passed. A dense graph's
/// factor fills in: its memory grows as the square and its work as the cube of its edges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GraphTooLarge {
    /// What is known to be needed at that point (a lower bound of the whole need).
    pub need: u64,
    /// The limit given.
    pub limit: u64,
    /// Bytes of memory, or operations of work.
    pub resource: Resource,
    /// The part of the test that passed the limit.
    pub stage: &'static str,
}

/// The resource a [`GraphTooLarge`] counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resource {
    /// Bytes of memory.
    Bytes,
    /// Arithmetic and index operations.
    Operations,
}

/// The most operations the sparse Theorem 1 test takes on (about 20 s here): the
/// fill-reducing order's merges, and the numeric factorisations' multiply-adds (times the
/// bisection's number of factorisations for λ_min).
pub const WORK_MAX: u64 = 10_000_000_000;

impl std::fmt::Display for GraphTooLarge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.resource {
            Resource::Bytes => write!(
                f,
                "the Theorem 1 test needs at least {:.3} GB for {}, more than the {:.3} GB this \
                 process may use",
                self.need as f64 / 1e9,
                self.stage,
                self.limit as f64 / 1e9
            ),
            Resource::Operations => write!(
                f,
                "the Theorem 1 test needs at least {:.1e} operations for {}, more than the \
                 {:.0e} it takes on (the factor of a graph this dense fills in)",
                self.need as f64, self.stage, self.limit as f64
            ),
        }
    }
}

impl std::error::Error for GraphTooLarge {}

/// Bytes of one `usize` or `f64`.
const WORD: u64 = 8;

/// Limits of memory (bytes) and work (operations), checked before each large allocation and
/// as the work of the sparse path accumulates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Budget {
    bytes: u64,
    operations: u64,
}

impl Budget {
    /// No limit: the infallible entry points.
    pub(crate) const UNLIMITED: Budget = Budget::new(u64::MAX, u64::MAX);

    pub(crate) const fn new(bytes: u64, operations: u64) -> Self {
        Self { bytes, operations }
    }

    fn check(self, bytes: u64, stage: &'static str) -> Result<(), GraphTooLarge> {
        within(bytes, self.bytes, Resource::Bytes, stage)
    }

    fn check_work(self, operations: u64, stage: &'static str) -> Result<(), GraphTooLarge> {
        within(operations, self.operations, Resource::Operations, stage)
    }
}

/// `need` against `limit`, the refusal naming `resource` and `stage`.
fn within(
    need: u64,
    limit: u64,
    resource: Resource,
    stage: &'static str,
) -> Result<(), GraphTooLarge> {
    if need > limit {
        Err(GraphTooLarge {
            need,
            limit,
            resource,
            stage,
        })
    } else {
        Ok(())
    }
}

/// Weakly connected components with at most this many edges get a dense eigenvalue solve of
/// their block in [`DiGraph::lambda_min_sparse`]; larger ones the sparse inertia bisection.
pub(crate) const DENSE_BLOCK_MAX: usize = 64;

/// The symmetric edge matrix $S = \operatorname{sym}(B^\top B_+)$ of one weakly connected
/// component, in compressed rows over local edge indices (diagonal included).
struct SymBlock {
    /// Row starts (len + 1).
    start: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
}

impl SymBlock {
    /// Upper bounds of the entries of the block and of its widest row: a row has at most
    /// $d^+_{t_e} + d^+_{h_e} + d^-_{t_e}$ entries.
    fn entries_bound(g: &DiGraph, edges: &[usize]) -> (usize, usize) {
        let mut entries: usize = 0;
        let mut widest: usize = 0;
        for &e in edges {
            let Edge { tail, head } = g.edges[e];
            let row = g.out_degree(tail) + g.out_degree(head) + g.in_degree(tail);
            entries = entries.saturating_add(row);
            widest = widest.max(row);
        }
        (entries, widest)
    }

    /// An upper bound of the bytes [`SymBlock::new`] allocates for these edges (a column index
    /// and a value per entry, the row starts, the widest row's scratch).
    fn bytes_bound(g: &DiGraph, edges: &[usize]) -> u64 {
        let (entries, widest) = Self::entries_bound(g, edges);
        (entries as u64)
            .saturating_add(widest as u64)
            .saturating_mul(2 * WORD)
            .saturating_add((edges.len() as u64 + 1) * WORD)
    }

    /// The bytes this block holds.
    fn bytes(&self) -> u64 {
        (self.start.capacity() + self.col.capacity() + self.val.capacity()) as u64 * WORD
    }

    /// $S_{ef} = [t_e = t_f] - \tfrac12([h_e = t_f] + [h_f = t_e])$ over the edges `edges` (global
    /// indices, ascending) of one component; `local` maps global to local indices. Refused
    /// before any allocation when [`SymBlock::bytes_bound`] passes the budget.
    fn new(
        g: &DiGraph,
        edges: &[usize],
        local: &[usize],
        budget: Budget,
    ) -> Result<Self, GraphTooLarge> {
        budget.check(
            Self::bytes_bound(g, edges),
            "the symmetric edge matrix sym(B^T B+)",
        )?;
        let (entries, widest) = Self::entries_bound(g, edges);
        let mut start = Vec::with_capacity(edges.len() + 1);
        // Reserved whole: growth by doubling would hold the old and the new buffer at once.
        let mut col = Vec::with_capacity(entries);
        let mut val = Vec::with_capacity(entries);
        let mut row: Vec<(usize, f64)> = Vec::with_capacity(widest);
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
        Ok(Self { start, col, val })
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
/// edges added explicitly (no fill at all on chains and trees). The adjacency lists and the
/// heap are counted against `budget` (beside `held` bytes already in use) as they grow.
fn minimum_degree(b: &SymBlock, held: u64, budget: Budget) -> Result<Vec<usize>, GraphTooLarge> {
    const STAGE: &str = "the fill-reducing order (the fill of the factor)";
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let m = b.len();
    let mut adj: Vec<Vec<usize>> = (0..m)
        .map(|r| {
            let row = &b.col[b.start[r]..b.start[r + 1]];
            let mut a = Vec::with_capacity(row.len());
            a.extend(row.iter().copied().filter(|&c| c != r));
            a
        })
        .collect();
    let mut gone = vec![false; m];
    let mut heap: BinaryHeap<Reverse<(usize, usize)>> =
        (0..m).map(|v| Reverse((adj[v].len(), v))).collect();
    let mut order = Vec::with_capacity(m);
    let mut merged = Vec::new();
    // Words held by the adjacency lists (their capacities), `gone`, `order` and the heap.
    let mut adj_words: u64 = adj.iter().map(|a| a.capacity() as u64).sum::<u64>() + 3 * m as u64;
    let held_bytes =
        |adj_words: u64, heap: &BinaryHeap<Reverse<(usize, usize)>>, merged: &Vec<usize>| {
            held + (adj_words + 2 * heap.capacity() as u64 + merged.capacity() as u64) * WORD
        };
    budget.check(held_bytes(adj_words, &heap, &merged), STAGE)?;
    // Words read by the merges so far.
    let mut work: u64 = 0;
    while let Some(Reverse((deg, v))) = heap.pop() {
        if gone[v] || deg != adj[v].len() {
            continue;
        }
        gone[v] = true;
        order.push(v);
        let nbrs = std::mem::take(&mut adj[v]);
        adj_words -= nbrs.capacity() as u64;
        for &u in &nbrs {
            // adj[u] ← (adj[u] ∪ nbrs) \ {u, v}, kept sorted.
            work += (adj[u].len() + nbrs.len()) as u64;
            budget.check_work(work, STAGE)?;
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
            adj_words = adj_words + adj[u].capacity() as u64 - merged.capacity() as u64;
            heap.push(Reverse((adj[u].len(), u)));
            budget.check(held_bytes(adj_words, &heap, &merged), STAGE)?;
        }
    }
    Ok(order)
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
    /// The symbolic factorisation; refused before the factor's allocation when the block, its
    /// permuted upper triangle and the factor pass `budget`.
    fn new(b: &SymBlock, factorisations: u64, budget: Budget) -> Result<Self, GraphTooLarge> {
        const NONE: usize = usize::MAX;
        let m = b.len();
        let order = minimum_degree(b, b.bytes(), budget)?;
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
        // The block, its permuted upper triangle (ap, ai, ax), eight vectors of length m (inv,
        // parent, flag, lnz, lp, d, y, pattern) and the factor's indices and values.
        let need = b.bytes()
            + (ap.len() + ai.len() + ax.len()) as u64 * WORD
            + 8 * m as u64 * WORD
            + 2 * nnz as u64 * WORD;
        budget.check(need, "the LDL^T factor")?;
        // A column k of L with c_k entries costs about c_k² multiply-adds (the up-looking
        // solve touches each of its entries' columns).
        let per_factorisation = lnz
            .iter()
            .map(|&c| (c as u64).saturating_mul(c as u64))
            .fold(0u64, u64::saturating_add);
        budget.check_work(
            per_factorisation.saturating_mul(factorisations),
            "the LDL^T factorisations",
        )?;
        Ok(Self {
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
        })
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
    ///
    /// Its memory grows with the fill of the factor (none on chains and trees, quadratic in
    /// the edges of a dense graph); [`DiGraph::lambda_min_within`] refuses before it allocates
    /// past a budget.
    pub fn lambda_min_sparse(&self) -> f64 {
        match self.lambda_min_sparse_with(DENSE_BLOCK_MAX, Budget::UNLIMITED) {
            Ok(l) => l,
            Err(e) => unreachable!("an unlimited budget is never passed: {e}"),
        }
    }

    pub(crate) fn lambda_min_sparse_with(
        &self,
        dense_block_max: usize,
        budget: Budget,
    ) -> Result<f64, GraphTooLarge> {
        if self.edges.is_empty() {
            return Ok(0.0);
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
            let block = SymBlock::new(self, &comp, &local, budget)?;
            let l = if block.len() <= dense_block_max {
                block.dense().symmetric_eigenvalues().min()
            } else {
                // The bisection from Gershgorin's bound to 1e-13 halves at most 60 times.
                let mut ldl = Ldl::new(&block, 60, budget)?;
                bisect(&mut ldl, &block)
            };
            lam = lam.min(l);
        }
        Ok(lam)
    }

    /// Theorem 1 without dense matrices: whether $S + 10^{-9} I$ has no negative pivot (one
    /// sparse LDLᵀ per weakly connected component; the Gram block is always ⪰ 0).
    pub fn theorem1_sparse(&self) -> bool {
        match self.theorem1_sparse_with(Budget::UNLIMITED) {
            Ok(t) => t,
            Err(e) => unreachable!("an unlimited budget is never passed: {e}"),
        }
    }

    pub(crate) fn theorem1_sparse_with(&self, budget: Budget) -> Result<bool, GraphTooLarge> {
        let mut local = vec![0; self.edges.len()];
        for comp in self.edge_components() {
            for (k, &e) in comp.iter().enumerate() {
                local[e] = k;
            }
            let block = SymBlock::new(self, &comp, &local, budget)?;
            if Ldl::new(&block, 1, budget)?.any_below(-THEOREM1_TOL) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// λ_min and Theorem 1 together, each the number its own function gives
    /// ([`DiGraph::lambda_min_sparse`], [`DiGraph::theorem1_sparse`]), from one symmetric block,
    /// one fill-reducing order and one symbolic factorisation per component instead of two.
    pub(crate) fn lambda_min_and_theorem1_sparse_with(
        &self,
        budget: Budget,
    ) -> Result<(f64, bool), GraphTooLarge> {
        if self.edges.is_empty() {
            return Ok((0.0, true));
        }
        let gram = if (0..self.robots).any(|v| self.out_degree(v) >= 2) {
            0.0
        } else {
            1.0
        };
        let mut local = vec![0; self.edges.len()];
        let (mut lam, mut theorem1): (f64, bool) = (gram, true);
        for comp in self.edge_components() {
            for (k, &e) in comp.iter().enumerate() {
                local[e] = k;
            }
            let block = SymBlock::new(self, &comp, &local, budget)?;
            let small = block.len() <= DENSE_BLOCK_MAX;
            // Theorem 1's one factorisation, and λ_min's bisection on a larger block.
            let mut ldl = Ldl::new(&block, if small { 1 } else { 60 }, budget)?;
            theorem1 &= !ldl.any_below(-THEOREM1_TOL);
            let l = if small {
                block.dense().symmetric_eigenvalues().min()
            } else {
                bisect(&mut ldl, &block)
            };
            lam = lam.min(l);
        }
        Ok((lam, theorem1))
    }
}

/// λ_min of a block by bisection on the inertia of `ldl` (its factorisation), from
/// Gershgorin's bound to 1e-13 absolute.
fn bisect(ldl: &mut Ldl, block: &SymBlock) -> f64 {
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
            let ldl = g.lambda_min_sparse_with(0, Budget::UNLIMITED).unwrap();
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

    /// All ordered pairs of n robots: S has about 3(n−1) entries in each of its n(n−1) rows.
    fn complete(n: usize) -> DiGraph {
        let e: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .collect();
        DiGraph::new(n, &e).unwrap()
    }

    #[test]
    fn a_budget_refuses_before_allocating_and_names_the_stage() {
        let g = complete(25);
        let m = g.edge_count() as u64;
        // The matrix alone: every row has 3·24 entries bound (the diagonal counted once).
        let bound = SymBlock::bytes_bound(&g, &(0..g.edge_count()).collect::<Vec<_>>());
        assert!(bound >= m * 3 * 24 * 16, "{bound}");
        let e = g.lambda_min_within(bound / 2, u64::MAX).unwrap_err();
        assert_eq!(e.stage, "the symmetric edge matrix sym(B^T B+)");
        assert_eq!(
            (e.need, e.limit, e.resource),
            (bound, bound / 2, Resource::Bytes)
        );
        assert!(g.theorem1_within(bound / 2, u64::MAX).is_err());
        // Room for the matrix but not for its fill: the complete graph's factor is dense.
        let e = g.lambda_min_within(2 * bound, u64::MAX).unwrap_err();
        assert!(e.stage.starts_with("the fill-reducing order") || e.stage == "the LDL^T factor");
        assert!(e.need > 2 * bound);
        // With room it agrees with the unlimited path, which agrees with the dense solve.
        let l = g.lambda_min_within(1 << 33, WORK_MAX).unwrap();
        assert_eq!(l.to_bits(), g.lambda_min().to_bits());
        assert_eq!(g.theorem1_within(1 << 33, WORK_MAX).unwrap(), g.theorem1());
        assert!(e.to_string().contains("GB"), "{e}");
    }

    #[test]
    fn a_work_limit_refuses_a_dense_graph_before_its_factorisations() {
        let g = complete(40);
        // The order's merges alone pass 10⁶ word reads.
        let e = g.lambda_min_within(u64::MAX, 1_000_000).unwrap_err();
        assert_eq!(e.resource, Resource::Operations);
        assert!(e.stage.starts_with("the fill-reducing order"), "{e}");
        assert!(e.to_string().contains("operations"), "{e}");
        // λ_min's 60 factorisations cost 60 times Theorem 1's one.
        let theorem1 = g.theorem1_within(u64::MAX, u64::MAX).unwrap();
        let mut limit = 1u64 << 20;
        while g.theorem1_within(u64::MAX, limit).is_err() {
            limit *= 2;
        }
        assert_eq!(g.theorem1_within(u64::MAX, limit).unwrap(), theorem1);
        let e = g.lambda_min_within(u64::MAX, limit).unwrap_err();
        assert_eq!(e.stage, "the LDL^T factorisations", "{e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 100, ..ProptestConfig::default() })]

        /// λ_min and Theorem 1 from one factorisation per block equal their own functions'.
        #[test]
        fn together_equal_apart(g in small_graph()) {
            let (l, t) = g.lambda_min_and_theorem1_sparse_with(Budget::UNLIMITED).unwrap();
            prop_assert_eq!(l.to_bits(), g.lambda_min_sparse().to_bits());
            prop_assert_eq!(t, g.theorem1_sparse());
        }
    }

    #[test]
    fn together_equal_apart_on_blocks_that_bisect() {
        // Blocks beyond 64 edges take the LDLᵀ bisection: a path, a complete graph (fails
        // Theorem 1) and a path beside a five-way in-star into a relay.
        let mut e: Vec<(usize, usize)> = (0..300).map(|i| (i, i + 1)).collect();
        e.extend((0..5).map(|t| (302 + t, 307)));
        e.push((307, 308));
        for g in [path(500), complete(12), DiGraph::new(309, &e).unwrap()] {
            let (l, t) = g
                .lambda_min_and_theorem1_within(u64::MAX, u64::MAX)
                .unwrap();
            assert_eq!(l.to_bits(), g.lambda_min().to_bits());
            assert_eq!(t, g.theorem1());
        }
        assert!(!complete(12).theorem1());
    }

    #[test]
    fn a_chain_fits_a_budget_linear_in_its_edges() {
        // No fill on a path: about a hundred words per edge cover the whole test.
        let g = path(20_000);
        let budget = 100 * 8 * g.edge_count() as u64;
        assert_eq!(
            g.lambda_min_within(budget, 1 << 30).unwrap().to_bits(),
            g.lambda_min().to_bits()
        );
        assert!(g.theorem1_within(budget, 1 << 30).unwrap());
    }
}
