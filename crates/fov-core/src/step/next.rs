//! The fused step's cache of the next step's first-stage edges ([`EdgeCache`]): the FOV test
//! of the next state, which counts a step's lost edges, compares the same side distances at the
//! same state as the next step's mask, so the last pass of a step evaluates the first stage's edge
//! kernel there with it ([`Dynamics::test_next`]) and the next step reads it. The fused pass
//! (`fused/`) calls this file; this file uses none of it.

use super::chunks::split_per;
use super::lanes;
use super::law::{EdgeTerms, edge_acts};
use super::*;

/// The first stage's edge results at the step's state ([`EdgeCache`]), for every edge, and
/// the mask (the FOV test of that state).
#[derive(Clone, Copy)]
pub(super) struct CachedEdges<'a> {
    pub(super) mask: &'a [bool],
    pub(super) acting: &'a [bool],
    /// The gradients $\xi_e$, and $\bar V_e$ with the monitor.
    pub(super) terms: EdgeTerms<&'a [f64]>,
    /// With the monitor: the extremes of the edges at that state.
    pub(super) extremes: EdgeExtremes,
}

/// Per edge, what the first stage of a step computes from the edge kernel: whether the edge
/// acts, its gradient $\xi_e$ and, with the monitor, $\bar V_e$ (summed in edge order by the
/// next step; the edges' extremes, whose fold does not depend on the order, are folded as they
/// are computed and kept whole). The last pass of a step computes them at the next state
/// together with that state's FOV test (from the same side distances, so that test is the next
/// mask), and the next step reads them instead of evaluating its first stage's edges again.
#[derive(Debug, Clone, Default)]
pub(crate) struct EdgeCache {
    acting: Vec<bool>,
    /// $\xi_e$; $\bar V_e$ is empty without the monitor.
    terms: EdgeTerms<Vec<f64>>,
    /// With the monitor: $\min_e \min_k \delta_{e,k}$ and the largest formation error over every
    /// edge at the cache's state.
    pub(super) extremes: EdgeExtremes,
}

impl EdgeCache {
    pub(crate) fn new(edges: usize, monitor: bool) -> Self {
        Self {
            acting: vec![false; edges],
            terms: EdgeTerms::zeros(edges, monitor),
            extremes: EdgeExtremes::default(),
        }
    }

    pub(super) fn view<'a>(&'a self, mask: &'a [bool]) -> CachedEdges<'a> {
        CachedEdges {
            mask,
            acting: &self.acting,
            terms: self.terms.view(),
            extremes: self.extremes,
        }
    }

    pub(super) fn slices(&mut self) -> NextEdges<'_> {
        NextEdges {
            acting: &mut self.acting,
            terms: self.terms.view_mut(),
        }
    }
}

/// Where the last pass writes the next state's [`EdgeCache`] entries.
pub(super) struct NextEdges<'a> {
    acting: &'a mut [bool],
    terms: EdgeTerms<&'a mut [f64]>,
}

impl NextEdges<'_> {
    /// Nowhere (every slice empty).
    pub(super) fn none() -> Self {
        NextEdges {
            acting: &mut [],
            terms: EdgeTerms::none(),
        }
    }

    pub(super) fn split(self, at: usize) -> (Self, Self) {
        let (a0, a1) = split_per(self.acting, at);
        let (t0, t1) = self.terms.split(at);
        (
            NextEdges {
                acting: a0,
                terms: t0,
            },
            NextEdges {
                acting: a1,
                terms: t1,
            },
        )
    }
}

/// What the FOV test of the next state finds over the edges it tested: how many edges inside
/// before are not now and the first of them (the smallest index), and with the monitor the
/// extremes of the edges at the next state.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct NextTest {
    pub(super) lost: usize,
    pub(super) first_lost: Option<usize>,
    pub(super) extremes: LaneExtremes,
}

impl NextTest {
    /// Counts edge `e` as lost (the first lost is the smallest index).
    #[inline(always)]
    fn lose(&mut self, e: usize) {
        self.lost += 1;
        self.first_lost = Some(self.first_lost.map_or(e, |f| f.min(e)));
    }

    /// The test of two sets of edges.
    pub(super) fn join(a: Self, b: Self) -> Self {
        Self {
            lost: a.lost + b.lost,
            first_lost: match (a.first_lost, b.first_lost) {
                (Some(p), Some(q)) => Some(p.min(q)),
                (p, q) => p.or(q),
            },
            extremes: a.extremes.join(b.extremes),
        }
    }
}

/// The next state's FOV test and first-stage edge kernel of one lane group
/// ([`Dynamics::next_lanes`]), lane by lane.
pub(super) struct NextLanes {
    inside: [bool; lanes::LANES],
    acting: [bool; lanes::LANES],
    gr: lanes::LanesGradient,
    /// $\lVert p_i + L_d h_i - p_j \rVert$ (with the monitor only).
    formation: [f64; lanes::LANES],
}

/// Calls `f` on the items of `items` in order, in groups of [`lanes::LANES`] (the last may be
/// shorter).
#[inline(always)]
pub(super) fn lane_groups(items: impl Iterator<Item = usize>, mut f: impl FnMut(&[usize])) {
    let mut group = [0usize; lanes::LANES];
    let mut len = 0;
    for item in items {
        group[len] = item;
        len += 1;
        if len == lanes::LANES {
            f(&group);
            len = 0;
        }
    }
    if len > 0 {
        f(&group[..len]);
    }
}

/// The indices of the `true` entries of `flags`, in increasing order, scanning eight flags at
/// a time (one 64-bit test where all eight are `false`: the edges that cross between parallel
/// parts are few, and this scan runs on one thread after the parts).
pub(super) fn set_flags(flags: &[bool]) -> impl Iterator<Item = usize> + '_ {
    let words = flags.chunks_exact(8);
    let rest = words.remainder();
    let rest_start = flags.len() - rest.len();
    words
        .enumerate()
        .filter(|(_, w)| {
            let w: &[bool; 8] = (*w).try_into().expect("chunks of 8");
            u64::from_ne_bytes(w.map(u8::from)) != 0
        })
        .flat_map(|(c, w)| {
            w.iter()
                .enumerate()
                .filter(|(_, d)| **d)
                .map(move |(k, _)| 8 * c + k)
        })
        .chain(
            rest.iter()
                .enumerate()
                .filter(|(_, d)| **d)
                .map(move |(k, _)| rest_start + k),
        )
}

impl Dynamics {
    /// The FOV test at the next state of the edges `es` (at most [`lanes::LANES`], by edge
    /// index; `next_state`: the positions and headings of the robots from `first` on)
    /// and the first stage's edge kernel there ([`Dynamics::next_lanes`]): each edge inside
    /// before (`before`) and not now counts as lost in `res`; the test goes to
    /// `inside[slot(e)]` and the kernel to the same slot of `next` ([`EdgeCache`]); with the
    /// monitor the edges' extremes are folded into `res`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn test_next(
        &self,
        es: &[usize],
        first: usize,
        next_state: (&[f64], &[f64], &[f64]),
        before: &[bool],
        slot: impl Fn(usize) -> usize,
        inside: &mut [bool],
        next: &mut NextEdges<'_>,
        res: &mut NextTest,
    ) {
        // Monomorphised on the monitor: a runtime test in the lanes cost 2 % of the monitored
        // step (546 against 535 instructions per robot-step).
        if self.cfg.monitor {
            self.test_next_with::<true>(es, first, next_state, before, slot, inside, next, res);
        } else {
            self.test_next_with::<false>(es, first, next_state, before, slot, inside, next, res);
        }
    }

    /// [`Dynamics::test_next`] with the monitor's terms (`MONITOR`) or without.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn test_next_with<const MONITOR: bool>(
        &self,
        es: &[usize],
        first: usize,
        next_state: (&[f64], &[f64], &[f64]),
        before: &[bool],
        slot: impl Fn(usize) -> usize,
        inside: &mut [bool],
        next: &mut NextEdges<'_>,
        res: &mut NextTest,
    ) {
        let nl = self.next_lanes::<MONITOR>(es, first, next_state);
        let n = es.len();
        if MONITOR {
            // Every lane: those beyond `n` repeat an edge of the group.
            res.extremes.add(&nl.gr.d, &nl.formation);
        }
        let t = &nl.gr.terms;
        let next_terms = &mut next.terms;
        // A block's ready edges come robot by robot, so they need not ascend.
        if es.iter().enumerate().all(|(l, &e)| e == es[0] + l) {
            // Consecutive edges, so consecutive slots: stored by slices.
            let (e0, k0) = (es[0], slot(es[0]));
            let now = &nl.inside[..n];
            for (l, (&now, &was)) in now.iter().zip(&before[e0..e0 + n]).enumerate() {
                if was && !now {
                    res.lose(e0 + l);
                }
            }
            lanes::copy_lanes(&mut inside[k0..k0 + n], now);
            lanes::copy_lanes(&mut next.acting[k0..k0 + n], &nl.acting[..n]);
            let copy = |v: &mut [f64], lanes: &[f64; lanes::LANES]| {
                lanes::copy_lanes(&mut v[k0..k0 + n], &lanes[..n]);
            };
            copy(next_terms.gx, &t.gx);
            copy(next_terms.gy, &t.gy);
            copy(next_terms.gth, &t.gth);
            if MONITOR {
                copy(next_terms.value, &t.value);
            }
        } else {
            for (l, &e) in es.iter().enumerate() {
                if before[e] && !nl.inside[l] {
                    res.lose(e);
                }
                let k = slot(e);
                inside[k] = nl.inside[l];
                next.acting[k] = nl.acting[l];
            }
            let scatter = |v: &mut [f64], lanes: &[f64; lanes::LANES]| {
                for (l, &e) in es.iter().enumerate() {
                    v[slot(e)] = lanes[l];
                }
            };
            scatter(next_terms.gx, &t.gx);
            scatter(next_terms.gy, &t.gy);
            scatter(next_terms.gth, &t.gth);
            if MONITOR {
                scatter(next_terms.value, &t.value);
            }
        }
    }

    /// The first stage's edge kernel of the edges `es` (at most [`lanes::LANES`]) at the next
    /// state: the operations of the block loop of [`Dynamics::fused_blocks`] with the mask
    /// computed, on the same inputs (the next step reads this state and these headings), so the
    /// same numbers; with `MONITOR` also the terms the monitor's fold reads, by its operations.
    /// The FOV test is that mask: the side distances are those of
    /// [`Fov::side_distances_at_heading`](crate::geometry::Fov::side_distances_at_heading).
    #[inline(always)]
    fn next_lanes<const MONITOR: bool>(
        &self,
        es: &[usize],
        first: usize,
        (xn, hc, hs): (&[f64], &[f64], &[f64]),
    ) -> NextLanes {
        let pp = &self.cfg.potentials;
        let ne = es.len();
        // The lanes beyond `ne` repeat the last edge; their results are dropped.
        // Robots from `first` on, so from 0 in `next_state`.
        let ends = |l: usize| {
            let (i, j) = self.ends(es[l.min(ne - 1)]);
            (i - first, j - first)
        };
        let at = |v: usize| Vector2::new(xn[3 * v], xn[3 * v + 1]);
        let lin = Self::lane_input(ends, |i| (hc[i], hs[i]), at);
        // Every lane's exponential, also in a short group: a lane count the compiler knows
        // keeps the large swarms' step at its cost (a short group's own count saved 3 M
        // instructions of the 6-robot `paper-nominal` run and cost 1 % per robot-step at 10⁴).
        let gr = lanes::gradient(pp, self.cfg.kernel, &lin, lanes::LANES, |_| {});
        let mut nl = NextLanes {
            inside: [false; lanes::LANES],
            acting: [false; lanes::LANES],
            gr,
            formation: [0.0; lanes::LANES],
        };
        for l in 0..lanes::LANES {
            nl.inside[l] = inside_by_margin(&nl.gr.side(l), self.cfg.edge_margin_m);
            // As the block loop: a candidate stops where min δ ≤ 0.
            nl.acting[l] = edge_acts(nl.inside[l], nl.gr.min_delta[l]);
        }
        if MONITOR {
            let ld = pp.lookahead_m;
            for l in 0..lanes::LANES {
                let (i, j) = ends(l);
                let h = Vector2::new(lin.hx[l], lin.hy[l]);
                nl.formation[l] = formation_error_m(&at(i), h, &at(j), ld);
            }
        }
        nl
    }
}
