//! The fused step of the plain law: one pass per stage over blocks of robots and their
//! out-edges, bit-identical to the phased evaluation of the parent module (see the impl block
//! "The fused step" below).
//!
//! This file holds the pass's inputs and outputs and the step with its passes (sequential, or
//! in parts on the worker pool); `blocks.rs` one pass over a range of robots, in blocks of
//! [`BLOCK_ROBOTS`]; `fold.rs` the monitor's terms, folded into the pass or summed after it.

use super::chunks::split_per;
use super::lanes;
use super::law::{
    EdgeTerms, advance, applied_velocity_with, below_state_limit, edge_acts, gather_out,
    rk4_combine,
};
use super::next::{CachedEdges, EdgeCache, NextEdges, NextTest, lane_groups, set_flags};
use super::*;

mod blocks;
mod fold;

/// Robots per block of the fused step (one lane group of headings).
pub(super) const BLOCK_ROBOTS: usize = lanes::LANES;
/// Edges per sub-block of the fused step.
const BLOCK_EDGES: usize = lanes::LANES;

/// Edges grouped by the larger of their two robots, ascending edge index within a group (CSR).
pub(super) fn ready_lists(g: &DiGraph) -> (Vec<usize>, Vec<usize>) {
    let n = g.robots();
    let mut start = vec![0; n + 1];
    for e in g.edges() {
        start[e.tail.max(e.head) + 1] += 1;
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut edge = vec![0; g.edge_count()];
    for (k, e) in g.edges().iter().enumerate() {
        let v = e.tail.max(e.head);
        edge[fill[v]] = k;
        fill[v] += 1;
    }
    (start, edge)
}

/// What one pass of the fused step writes per robot besides $f$.
#[derive(Clone, Copy)]
enum Pass<'a> {
    /// Euler: $x_{k+1} = x_k + \Delta t\, f(t_k, x_k)$.
    Euler,
    /// RK4 stages 1–3: $y_{s+1} = x_k + c_s \Delta t\, k_s$ (`c_dt` $= c_s \Delta t$).
    Stage { c_dt: f64 },
    /// RK4 stage 4: $x_{k+1} = x_k + \tfrac{\Delta t}{6}(k_1 + 2k_2 + 2k_3 + k_4)$.
    Last {
        k1: &'a [f64],
        k2: &'a [f64],
        k3: &'a [f64],
    },
}

impl Pass<'_> {
    /// Whether this pass produces the next state.
    fn last(&self) -> bool {
        !matches!(self, Pass::Stage { .. })
    }
}

/// The inputs of one fused step ([`Dynamics::fused_step`]).
pub(crate) struct FusedStepIn<'a> {
    /// Time of the state.
    pub(crate) t_s: f64,
    /// The state.
    pub(crate) x: &'a [f64],
    /// The workspace already holds the headings of `x`.
    pub(crate) headings_fresh: bool,
    /// The workspace's edge cache holds the first stage's edges at `x` (the step before
    /// computed them and nothing changed the swarm since).
    pub(crate) edges_fresh: bool,
    /// The FOV test of every edge at `x`.
    pub(crate) inside_now: &'a [bool],
    /// Fold the monitor's sums into the first stage.
    pub(crate) monitor: bool,
}

/// The outputs of one fused step ([`Dynamics::fused_step`]).
pub(crate) struct FusedStepOut<'a> {
    /// The FOV mask at the state.
    pub(crate) mask: &'a mut [bool],
    /// The FOV test of every edge at the next state.
    pub(crate) inside_next: &'a mut [bool],
    /// The next state.
    pub(crate) x_next: &'a mut [f64],
}

/// One pass of the fused step ([`Dynamics::fused_pass`]): a stage at time `t_s` on the stage
/// input `y` into `y_next` (and its derivative into `k`, RK4 stages 1–3).
struct PassSpec<'a> {
    t_s: f64,
    y: &'a [f64],
    y_next: &'a mut [f64],
    k: &'a mut [f64],
    pass: Pass<'a>,
    mask: Mask<'a>,
    /// Keep the monitor's intermediates (first stage only).
    monitor: bool,
    /// On the last pass: the FOV test of the state before, the FOV test of the next state and
    /// the next state's edge cache.
    inside: Option<(&'a [bool], &'a mut [bool], &'a mut EdgeCache)>,
    /// On the first stage: its edge results at `x`, computed by the step before.
    cached: Option<CachedEdges<'a>>,
}

impl<'a> PassSpec<'a> {
    /// RK4 stage 1–3 at `t_s` on `y`: $y_{s+1} = x + $ `c_dt` $k_s$ into `y_next`, $k_s$ into `k`.
    fn stage(
        t_s: f64,
        y: &'a [f64],
        y_next: &'a mut [f64],
        k: &'a mut [f64],
        c_dt: f64,
        mask: Mask<'a>,
    ) -> Self {
        Self {
            t_s,
            y,
            y_next,
            k,
            pass: Pass::Stage { c_dt },
            mask,
            monitor: false,
            inside: None,
            cached: None,
        }
    }
}

/// The read-only inputs of one pass of the fused step.
struct PassIn<'a> {
    /// Time of the stage.
    t_s: f64,
    /// State at the start of the step.
    x: &'a [f64],
    /// Input of the stage (`x` for the first).
    y: &'a [f64],
    /// Headings $(\cos\theta_i, \sin\theta_i)$ of `x`.
    hx: (&'a [f64], &'a [f64]),
    /// Whether `y` is `x` (the first stage).
    y_is_x: bool,
    /// The frozen mask, or `None` to compute it (first stage).
    frozen: Option<&'a [bool]>,
    /// Store the intermediates the monitor reads.
    keep: bool,
    /// With `keep` on one thread: fold the monitor's sums into the pass.
    fold: bool,
    pass: Pass<'a>,
    /// On the sequential last pass: the FOV test of the state before, to count edge losses.
    inside_now: Option<&'a [bool]>,
    /// The faults' values at `t_s` ([`Dynamics::eval_faults`]).
    fault_v: &'a [Vector2<f64>],
    /// On the first stage: its edge results at `x`, computed by the step before.
    cached: Option<CachedEdges<'a>>,
}

/// The outputs of one pass of the fused step for the robots `first..` of a part, with their
/// out-edges (contiguous in the sorted edge order). Unused outputs are empty slices.
struct PassOut<'a> {
    first: usize,
    graph: &'a DiGraph,
    /// Stage derivative $k_s$, 3 per robot (RK4 only).
    k: &'a mut [f64],
    /// The next stage's input, or the next state, 3 per robot.
    y_next: &'a mut [f64],
    /// Headings of the next state (last pass).
    hc_next: &'a mut [f64],
    hs_next: &'a mut [f64],
    /// Per out-edge.
    mask: &'a mut [bool],
    acting: &'a mut [bool],
    terms: EdgeTerms<&'a mut [f64]>,
    /// Per robot (monitor).
    node_bp: &'a mut [Vector3<f64>],
    s_dot: &'a mut [Vector3<f64>],
    u_ext: &'a mut [Vector3<f64>],
    /// The FOV test of the next state, for every edge (sequential only).
    inside: Option<&'a mut [bool]>,
    /// In parallel: the FOV test of the part's out-edges whose head is in the part, and which
    /// out-edges are left for the sequential pass after the parts.
    inside_part: &'a mut [bool],
    deferred: &'a mut [bool],
    /// The next state's [`EdgeCache`] entries, like `inside` (every edge, sequential only)
    /// and `inside_part` (the part's out-edges).
    next: Option<NextEdges<'a>>,
    next_part: NextEdges<'a>,
}

impl Split for PassOut<'_> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let g = self.graph;
        let e0 = g.out_edges(self.first).start;
        let em = g.out_edges(self.first + mid).start - e0;
        debug_assert!(
            self.inside.is_none(),
            "the fused FOV test runs sequentially"
        );
        let (k0, k1) = split_per(self.k, 3 * mid);
        let (y0, y1) = split_per(self.y_next, 3 * mid);
        let (c0, c1) = split_per(self.hc_next, mid);
        let (s0, s1) = split_per(self.hs_next, mid);
        let (m0, m1) = split_per(self.mask, em);
        let (a0, a1) = split_per(self.acting, em);
        let (t0, t1) = self.terms.split(em);
        let (b0, b1) = split_per(self.node_bp, mid);
        let (d0, d1) = split_per(self.s_dot, mid);
        let (u0, u1) = split_per(self.u_ext, mid);
        let (i0, i1) = split_per(self.inside_part, em);
        let (f0, f1) = split_per(self.deferred, em);
        debug_assert!(
            self.next.is_none(),
            "the sequential cache runs sequentially"
        );
        let (n0, n1) = self.next_part.split(em);
        (
            PassOut {
                first: self.first,
                graph: g,
                k: k0,
                y_next: y0,
                hc_next: c0,
                hs_next: s0,
                mask: m0,
                acting: a0,
                terms: t0,
                node_bp: b0,
                s_dot: d0,
                u_ext: u0,
                inside: None,
                inside_part: i0,
                deferred: f0,
                next: None,
                next_part: n0,
            },
            PassOut {
                first: self.first + mid,
                graph: g,
                k: k1,
                y_next: y1,
                hc_next: c1,
                hs_next: s1,
                mask: m1,
                acting: a1,
                terms: t1,
                node_bp: b1,
                s_dot: d1,
                u_ext: u1,
                inside: None,
                inside_part: i1,
                deferred: f1,
                next: None,
                next_part: n1,
            },
        )
    }
}

/// What a pass reports: whether every entry it wrote to the next state is below
/// [`STATE_LIMIT`], and the edge losses of the fused FOV test.
#[derive(Debug, Clone, Copy)]
struct PassResult {
    finite: bool,
    /// The FOV test of the next state (last pass), with the monitor the extremes of the edges
    /// tested there.
    next: NextTest,
    /// The monitor's sums, when folded into the pass.
    mon: FoldedMonitor,
}

/// The monitor's sums at the first stage, folded into the sequential fused pass in the orders
/// of [`Dynamics::monitor`] and the state monitor: V, $\min_k \delta_k$ and the formation error
/// over the edges in index order, $\dot V$, the leaders' power and the dissipation over the
/// robots in index order (each robot as soon as every edge touching it is done). The edges'
/// extremes are folded by the parallel parts too, and joined ([`EdgeExtremes::join`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FoldedMonitor {
    /// $V = \sum_e \bar V_e$ over the acting edges.
    pub(crate) v: f64,
    /// $\dot V = \sum_v (B\xi)_v \cdot \dot s_v$.
    pub(crate) v_dot: f64,
    /// $\sum_v (B\xi)_v \cdot u^{ext}_v$.
    pub(crate) p_ext: f64,
    /// $\sum_v (B\xi)_v^{xy} \cdot (B_+\xi)_v^{xy} + ((B_+\xi)_v^\theta)^2$.
    pub(crate) dissipation: f64,
    /// $\min_e \min_k \delta_{e,k}$ and $\max_e \lVert p_i + L_d h_i - p_j \rVert$ over every
    /// desired edge.
    pub(crate) extremes: EdgeExtremes,
}

impl Default for FoldedMonitor {
    fn default() -> Self {
        Self {
            v: 0.0,
            v_dot: 0.0,
            p_ext: 0.0,
            dissipation: 0.0,
            extremes: EdgeExtremes::default(),
        }
    }
}

impl PassResult {
    fn join(a: Self, b: Self) -> Self {
        debug_assert!(
            a.mon.v == 0.0 && b.mon.v == 0.0,
            "the monitor's sums fold on one thread"
        );
        Self {
            mon: FoldedMonitor {
                extremes: a.mon.extremes.join(b.mon.extremes),
                ..a.mon
            },
            next: NextTest::join(a.next, b.next),
            finite: a.finite && b.finite,
        }
    }
}

/// # The fused step
///
/// For the plain law (absolute sensing of the true positions: no observer, no sensor faults, no
/// adaptive gains, no MATLAB switch) one stage of a step is a single pass over the robots in index
/// order: for robot i the frame of its heading once
/// ([`PotentialParams::frame`](crate::potentials::PotentialParams::frame)), then its out-edges in
/// ascending order (FOV mask, side distances shared with the gradient,
/// [`PotentialParams::gradient_in_frame`](crate::potentials::PotentialParams::gradient_in_frame)),
/// the sum $(B_+\xi)_i$, the input and the integrator's update of the robot's entries. On the pass
/// that produces the next state the robot's next heading follows (the heading of the step's start
/// when θ keeps its bits), and every edge whose two robots are done is tested against the FOV (in
/// parallel, each part tests the edges it holds both robots of, and the edges between parts
/// follow). That test is the next step's mask: the same side distances at the same state. So the
/// edge kernel of the next step's first stage is evaluated there, with it, and kept per edge
/// (`EdgeCache`, in `next.rs`); the next step's first stage reads it (when nothing changed the
/// swarm in between) instead of evaluating its edges. On one thread the monitor's sums are folded
/// into the first pass in their sequential orders; in parallel the parts fold the edges' extremes
/// and each robot's terms are computed in parallel after the pass, then summed in the same orders.
/// Each value is computed by the same operations in the same order as in the phases above, so the
/// trajectory, the masks, the FOV tests and the monitor are the same bit for bit.
impl Dynamics {
    /// Whether [`Swarm::step`](crate::swarm::Swarm::step) takes the fused step: absolute
    /// sensing of the true positions (no observer, no sensor faults), no adaptive gains and no
    /// MATLAB switch. Actuator faults, leaders, both integrators and the monitor are allowed.
    pub(crate) fn fused(&self) -> bool {
        self.not_fused_because(self.has_sensor_faults).is_none()
    }

    /// The fused step of [`Dynamics::fused`] configurations from `(inp.t_s, inp.x)` into
    /// `out.x_next`.
    ///
    /// `out.mask` receives the FOV mask at `x` (the law reads the true positions). With
    /// `inp.monitor`, `after_first` runs after the first stage, with the folded monitor's sums.
    /// On success the workspace holds the headings of `x_next` and `out.inside_next` the FOV
    /// test of every edge at `x_next`; the edges inside before (`inp.inside_now`) and not now
    /// are counted and the first of them returned. On error nothing but `out` and scratch
    /// buffers has changed. Allocates nothing.
    pub(crate) fn fused_step(
        &self,
        inp: FusedStepIn<'_>,
        out: FusedStepOut<'_>,
        stages: &mut Stages,
        ws: &mut Workspace,
        after_first: &mut dyn FnMut(&FoldedMonitor),
    ) -> Result<(usize, Option<usize>), StepError> {
        let FusedStepIn {
            t_s,
            x,
            headings_fresh,
            edges_fresh,
            inside_now,
            monitor,
        } = inp;
        let FusedStepOut {
            mask,
            inside_next,
            x_next,
        } = out;
        debug_assert!(self.fused());
        assert_eq!(x.len(), self.layout.len, "state sized for this system");
        let dt = self.cfg.dt_s;
        if !headings_fresh {
            self.headings(x, ws);
        }
        ws.adaptive_stats = None;
        // The last pass also computes the next step's first-stage edges.
        let mut caches = ws
            .edge_caches
            .take()
            .expect("the workspace holds its edge caches");
        let (lo, hi) = caches.split_at_mut(1);
        let (now, next) = if ws.edges_now == 0 {
            (&lo[0], &mut hi[0])
        } else {
            (&hi[0], &mut lo[0])
        };
        let cached = edges_fresh.then(|| now.view(inside_now));
        let result = match self.cfg.integrator {
            Integrator::Euler => self.fused_pass(
                x,
                PassSpec {
                    t_s,
                    y: x,
                    y_next: x_next,
                    k: &mut [],
                    pass: Pass::Euler,
                    mask: Mask::Update(mask),
                    monitor,
                    inside: Some((inside_now, inside_next, &mut *next)),
                    cached,
                },
                ws,
                after_first,
            ),
            Integrator::Rk4 => {
                let Stages { k, y, y2 } = stages;
                let [k1, k2, k3, _] = k;
                let half = 0.5 * dt;
                let first = PassSpec {
                    monitor,
                    cached,
                    ..PassSpec::stage(t_s, x, y, k1, half, Mask::Update(mask))
                };
                self.fused_pass(x, first, ws, after_first);
                let none = &mut |_: &FoldedMonitor| {};
                let second = PassSpec::stage(t_s + half, y, y2, k2, half, Mask::Frozen(mask));
                self.fused_pass(x, second, ws, none);
                let third = PassSpec::stage(t_s + half, y2, y, k3, 1.0 * dt, Mask::Frozen(mask));
                self.fused_pass(x, third, ws, none);
                let last = PassSpec {
                    t_s: t_s + 1.0 * dt,
                    y,
                    y_next: x_next,
                    k: &mut [],
                    pass: Pass::Last { k1, k2, k3 },
                    mask: Mask::Frozen(mask),
                    monitor: false,
                    inside: Some((inside_now, inside_next, &mut *next)),
                    cached: None,
                };
                self.fused_pass(x, last, ws, none)
            }
        };
        if monitor {
            next.extremes = result.next.extremes.total();
        }
        ws.edge_caches = Some(caches);
        if !result.finite {
            return Err(StepError::NonFinite { t_s });
        }
        // The cache of the next state becomes the cache of the state (the caller commits).
        ws.edges_now = 1 - ws.edges_now;
        std::mem::swap(&mut ws.hc, &mut ws.hc_next);
        std::mem::swap(&mut ws.hs, &mut ws.hs_next);
        // Headings written by the pass, not by `headings`: their θ are not recorded.
        ws.heads_known = false;
        Ok((result.next.lost, result.next.first_lost))
    }

    /// One pass of [`Dynamics::fused_step`] from the step's state `x` ([`PassSpec`]), in
    /// parallel parts when the workspace says so; the first stage (with [`Mask::Update`])
    /// reads the workspace's headings, the others compute them.
    fn fused_pass(
        &self,
        x: &[f64],
        spec: PassSpec<'_>,
        ws: &mut Workspace,
        after_first: &mut dyn FnMut(&FoldedMonitor),
    ) -> PassResult {
        let PassSpec {
            t_s,
            y,
            y_next,
            k,
            pass,
            mask,
            monitor,
            inside,
            cached,
        } = spec;
        self.eval_faults(t_s, ws);
        let n = self.layout.n;
        let par = ws.parallel;
        let last = pass.last();
        let (frozen, mask_out): (Option<&[bool]>, &mut [bool]) = match mask {
            Mask::Update(mk) => (None, mk),
            Mask::Frozen(mk) => (Some(mk), &mut []),
        };
        let first_stage = frozen.is_none();
        let keep = monitor && first_stage;
        let (inside_now, inside_next, mut next) = match inside {
            Some((a, b, c)) => (Some(a), Some(b), Some(c)),
            None => (None, None, None),
        };
        let mut inside_next = inside_next;
        let (inside_seq, inside_part, deferred): (Option<&mut [bool]>, &mut [bool], &mut [bool]) =
            match inside_next.as_deref_mut() {
                Some(v) if par => (None, v, &mut ws.deferred[..]),
                v => (v, &mut [], &mut []),
            };
        let inp = PassIn {
            t_s,
            x,
            y,
            hx: (&ws.hc[..], &ws.hs[..]),
            y_is_x: first_stage,
            frozen,
            keep,
            fold: keep && !par,
            pass,
            inside_now,
            fault_v: &ws.fault_v,
            cached: cached.filter(|_| first_stage),
        };
        fn kept<T>(keep: bool, v: &mut [T]) -> &mut [T] {
            if keep { v } else { &mut [] }
        }
        let (next_seq, next_part) = match next.as_deref_mut() {
            Some(c) if par => (None, c.slices()),
            c => (c.map(EdgeCache::slices), NextEdges::none()),
        };
        let mut out = PassOut {
            first: 0,
            graph: &self.graph,
            k,
            y_next: &mut *y_next,
            hc_next: kept(last, &mut ws.hc_next),
            hs_next: kept(last, &mut ws.hs_next),
            mask: mask_out,
            acting: &mut ws.acting,
            terms: if keep {
                ws.terms.view_mut()
            } else {
                EdgeTerms::none()
            },
            node_bp: kept(keep, &mut ws.node_bp),
            s_dot: kept(keep, &mut ws.s_dot),
            u_ext: kept(keep, &mut ws.u_ext),
            inside: inside_seq,
            inside_part,
            deferred,
            next: next_seq,
            next_part,
        };
        // One thread calls the pass directly: `PassOut` is a few hundred bytes of slices,
        // which every move by value through `map_chunks` would copy.
        let mut r = if par {
            map_chunks(
                true,
                n,
                out,
                &|_, mut o: PassOut<'_>| self.fused_range(&inp, &mut o),
                &PassResult::join,
            )
        } else {
            self.fused_range(&inp, &mut out)
        };
        if let (true, Some(c)) = (keep, inp.cached) {
            // The edges' extremes at this state, folded when the step before computed them.
            r.mon.extremes = c.extremes;
        }
        if let (true, Some(before), Some(inside), Some(next)) = (par, inside_now, inside_next, next)
        {
            // The edges between two parts, now that every robot has its next state.
            let next_state = (&*y_next, &ws.hc_next[..], &ws.hs_next[..]);
            let next = &mut next.slices();
            let deferred = &ws.deferred;
            lane_groups(set_flags(deferred), |es| {
                self.test_next(es, 0, next_state, before, |e| e, inside, next, &mut r.next);
            });
        }
        if keep && !par {
            after_first(&r.mon);
        } else if keep {
            // In parallel: each robot's terms of the folded monitor ([`Dynamics::fold_robot`]),
            // kept in the storage of (B ξ)_v, which the fused step does not keep; then the
            // sums in the orders of one thread.
            let mut terms = std::mem::take(&mut ws.node_b);
            let ro: &Workspace = &*ws;
            map_chunks(
                par,
                n,
                &mut terms[..],
                &|start, t: &mut [Vector3<f64>]| {
                    for (q, t) in t.iter_mut().enumerate() {
                        let [vd, pe, di] = self.robot_terms(ro, inp.cached, start + q);
                        *t = Vector3::new(vd, pe, di);
                    }
                },
                &|(), ()| (),
            );
            let mut mon = FoldedMonitor {
                extremes: r.mon.extremes,
                ..FoldedMonitor::default()
            };
            let values = inp.cached.map_or(&ws.terms.value[..], |c| c.terms.value);
            for (&act, &v) in ws.acting.iter().zip(values) {
                if act {
                    mon.v += v;
                }
            }
            for t in &terms {
                mon.v_dot += t.x;
                mon.p_ext += t.y;
                mon.dissipation += t.z;
            }
            ws.node_b = terms;
            after_first(&mon);
        }
        r
    }
}
