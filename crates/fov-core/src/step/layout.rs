//! The index layout of the flat state vector ([`Layout`]) and the indices built once from the
//! configuration: the faults of each robot by target ([`FaultIndex`]), the faults with the same
//! value ([`fault_twins`]) and the camera faults of each edge ([`CameraIndex`]).

use crate::error::ConfigError;
use crate::faults::{CameraFault, Fault, FaultTarget};
use crate::graph::DiGraph;
use nalgebra::Vector2;

/// One (x, y) pair per robot, cut from the flat state vector.
pub(crate) type Pairs<'x> = &'x [[f64; 2]];

/// Index layout of the flat state vector.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub(crate) n: usize,
    pub(crate) gains: Option<usize>,
    pub(crate) observer: Option<usize>,
    pub(crate) len: usize,
}

impl Layout {
    pub(super) fn new(n: usize, m: usize, adaptive: bool, observer: bool) -> Self {
        let mut len = 3 * n;
        let gains = adaptive.then(|| {
            let o = len;
            len += m;
            o
        });
        let observer = observer.then(|| {
            let o = len;
            len += 4 * n;
            o
        });
        Self {
            n,
            gains,
            observer,
            len,
        }
    }
    #[inline]
    pub(crate) fn pos(&self, x: &[f64], i: usize) -> Vector2<f64> {
        Vector2::new(x[3 * i], x[3 * i + 1])
    }
    #[inline]
    pub(crate) fn theta(&self, x: &[f64], i: usize) -> f64 {
        x[3 * i + 2]
    }
    /// The observer's estimates p̄ and δ̂ of every robot, as (x, y) pairs: the blocks
    /// `x[o..o + 2n]` and `x[o + 2n..o + 4n]` of the state; `None` without an observer.
    #[inline]
    pub(crate) fn observer_states<'x>(&self, x: &'x [f64]) -> Option<(Pairs<'x>, Pairs<'x>)> {
        self.observer.map(|o| {
            let n = self.n;
            let (p_bar, d_hat) = x[o..o + 4 * n].split_at(2 * n);
            (p_bar.as_chunks::<2>().0, d_hat.as_chunks::<2>().0)
        })
    }
    #[inline]
    pub(crate) fn p_bar(&self, x: &[f64], i: usize) -> Option<Vector2<f64>> {
        self.observer
            .map(|o| Vector2::new(x[o + 2 * i], x[o + 2 * i + 1]))
    }
    #[inline]
    pub(crate) fn delta_hat(&self, x: &[f64], i: usize) -> Option<Vector2<f64>> {
        self.observer.map(|o| {
            let d = o + 2 * self.n;
            Vector2::new(x[d + 2 * i], x[d + 2 * i + 1])
        })
    }
}

/// Faults of one target grouped by robot (CSR), in the order of the configuration: robot
/// i's are `fault[a..b]` for `[a, b] = range[i]`, that is `fault[start[i]..start[i + 1]]`.
#[derive(Debug, Clone)]
pub(super) struct FaultIndex {
    range: Vec<[usize; 2]>,
    start: Vec<usize>,
    fault: Vec<usize>,
}

impl FaultIndex {
    pub(super) fn new(faults: &[Fault], target: FaultTarget, n: usize) -> Self {
        let mut start = vec![0; n + 1];
        for f in faults.iter().filter(|f| f.target == target) {
            start[f.robot + 1] += 1;
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut fault = vec![0; start[n]];
        for (k, f) in faults.iter().enumerate() {
            if f.target == target {
                fault[fill[f.robot]] = k;
                fill[f.robot] += 1;
            }
        }
        let range = start.windows(2).map(|w| [w[0], w[1]]).collect();
        Self {
            range,
            start,
            fault,
        }
    }

    /// $\sum_f \delta_f(t)$ over the faults of robot i, in configuration order (the same sum
    /// as [`crate::faults::total`]).
    #[inline(always)]
    pub(super) fn total(&self, faults: &[Fault], i: usize, t_s: f64) -> Vector2<f64> {
        let mut v = Vector2::zeros();
        if self.fault.is_empty() {
            return v;
        }
        let [a, b] = self.range[i];
        for &k in &self.fault[a..b] {
            v += faults[k].value(t_s);
        }
        v
    }

    /// [`FaultIndex::total`] from the fault values of the stage ([`Dynamics::eval_faults`]):
    /// the same sum of the same numbers.
    ///
    /// [`Dynamics::eval_faults`]: super::Dynamics::eval_faults
    #[inline(always)]
    pub(super) fn total_from(&self, values: &[Vector2<f64>], i: usize) -> Vector2<f64> {
        sum_of(&self.fault, &self.range, i, values)
    }

    /// [`FaultIndex::total_from`] read through the CSR starts (`fault[start[i]..start[i + 1]]`)
    /// instead of the `[a, b]` pairs: the same sum of the same numbers. The fused pass's loop
    /// over a block's robots takes this form (callgrind, nominal 10⁴-robot chain: 304.5
    /// instructions per robot-step against 308.0 through the pairs); everywhere else the pairs
    /// are cheaper.
    #[inline(always)]
    pub(super) fn total_from_starts(&self, values: &[Vector2<f64>], i: usize) -> Vector2<f64> {
        let mut v = Vector2::zeros();
        if self.fault.is_empty() {
            return v;
        }
        for &k in &self.fault[self.start[i]..self.start[i + 1]] {
            v += values[k];
        }
        v
    }

    /// The faults of robots `start..start + len`, for a pass over them.
    ///
    /// # Panics
    /// If a robot is out of range.
    #[inline(always)]
    pub(super) fn chunk(&self, start: usize, len: usize) -> FaultChunk<'_> {
        FaultChunk {
            range: &self.range[start..start + len],
            fault: &self.fault,
        }
    }
}

/// The faults of a chunk of robots ([`FaultIndex::chunk`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct FaultChunk<'a> {
    range: &'a [[usize; 2]],
    fault: &'a [usize],
}

impl FaultChunk<'_> {
    /// [`FaultIndex::total_from`] of the chunk's robot `k`: the same sum of the same numbers.
    #[inline(always)]
    pub(super) fn total_from(&self, values: &[Vector2<f64>], k: usize) -> Vector2<f64> {
        sum_of(self.fault, self.range, k, values)
    }
}

/// $\sum_f$ `values[f]` over the faults `fault[a..b]`, `[a, b] = range[k]`, in their order
/// (zero without faults, before reading `range`).
#[inline(always)]
fn sum_of(
    fault: &[usize],
    range: &[[usize; 2]],
    k: usize,
    values: &[Vector2<f64>],
) -> Vector2<f64> {
    let mut v = Vector2::zeros();
    if fault.is_empty() {
        return v;
    }
    let [a, b] = range[k];
    for &f in &fault[a..b] {
        v += values[f];
    }
    v
}

/// A number no other list of faults of this process has: [`super::Dynamics`] takes one when
/// it is built and whenever its faults are replaced, and a [`super::Workspace`]'s fault values
/// name the list they were evaluated for by it (clones share the number, and their lists,
/// until one replaces its faults).
pub(super) fn next_faults_id() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// For each fault, the first earlier fault with the same value at every time
/// ([`Fault::value_key`]), whose value the stage copies instead of evaluating the signal
/// again (the paper's one sine on five followers is one `sin` per stage).
pub(super) fn fault_twins(faults: &[Fault]) -> Vec<Option<usize>> {
    let mut first = std::collections::HashMap::new();
    faults
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let key = f.value_key()?;
            let k0 = *first.entry(key).or_insert(k);
            (k0 != k).then_some(k0)
        })
        .collect()
}

/// Camera faults grouped by edge (CSR), in the order of the configuration.
#[derive(Debug, Clone)]
pub(super) struct CameraIndex {
    pub(super) start: Vec<usize>,
    pub(super) fault: Vec<usize>,
}

impl CameraIndex {
    pub(super) fn new(faults: &[CameraFault], graph: &DiGraph) -> Result<Self, ConfigError> {
        let m = graph.edge_count();
        let mut edge_of = Vec::with_capacity(faults.len());
        for (k, f) in faults.iter().enumerate() {
            let e = graph.edge_index(f.tail, f.head).ok_or_else(|| {
                ConfigError::new(
                    format!("camera_faults[{k}].edge"),
                    "a desired edge of the graph (tail sees head)",
                    format!("{}-{}", f.tail + 1, f.head + 1),
                )
            })?;
            f.validate()
                .map_err(|err| err.within(&format!("camera_faults[{k}]")))?;
            edge_of.push(e);
        }
        let mut start = vec![0; m + 1];
        for &e in &edge_of {
            start[e + 1] += 1;
        }
        for e in 0..m {
            start[e + 1] += start[e];
        }
        let mut fill = start.clone();
        let mut fault = vec![0; start[m]];
        for (k, &e) in edge_of.iter().enumerate() {
            fault[fill[e]] = k;
            fill[e] += 1;
        }
        Ok(Self { start, fault })
    }
}
