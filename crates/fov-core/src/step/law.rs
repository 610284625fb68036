//! The law itself, once: the per-edge terms and whether an edge acts, the gather of the edge
//! gradients into the robots, each robot's commanded input and applied velocity, and the
//! integrators' updates. The phased evaluation ([`Dynamics::rhs`], [`Dynamics::integrate`])
//! and the fused step (`fused/`) are two evaluation orders of these functions, so they give the
//! same numbers by construction. The edge kernel itself (side distances, $\bar V_e$ and its
//! gradient) is [`crate::potentials::PotentialParams`]' on lanes of edges (`lanes.rs`).

use super::chunks::split_per;
use super::*;
use crate::adaptive::EdgeModel;
use nalgebra::Matrix2;

/// The per-edge terms of the law as a struct of arrays: the gradient
/// $(\partial_x \bar V_e, \partial_y \bar V_e, \partial_\theta \bar V_e)$ of edge e at its tail
/// (the tail gradient $\xi_e$ before its gain) and $\bar V_e$; `T` holds one number per edge
/// (a vector, a slice, or one lane group).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct EdgeTerms<T> {
    /// $\partial_x \bar V_e$ (world frame).
    pub(super) gx: T,
    /// $\partial_y \bar V_e$ (world frame).
    pub(super) gy: T,
    /// $\partial \bar V_e / \partial\theta_{tail}$.
    pub(super) gth: T,
    /// $\bar V_e$.
    pub(super) value: T,
}

impl EdgeTerms<Vec<f64>> {
    /// `edges` zeros in each array (none in `value` unless `with_value`).
    pub(super) fn zeros(edges: usize, with_value: bool) -> Self {
        Self {
            gx: vec![0.0; edges],
            gy: vec![0.0; edges],
            gth: vec![0.0; edges],
            value: vec![0.0; if with_value { edges } else { 0 }],
        }
    }

    pub(super) fn view_mut(&mut self) -> EdgeTerms<&mut [f64]> {
        EdgeTerms {
            gx: &mut self.gx,
            gy: &mut self.gy,
            gth: &mut self.gth,
            value: &mut self.value,
        }
    }
}

impl<T: AsRef<[f64]>> EdgeTerms<T> {
    /// The arrays as slices.
    #[inline(always)]
    pub(super) fn view(&self) -> EdgeTerms<&[f64]> {
        EdgeTerms {
            gx: self.gx.as_ref(),
            gy: self.gy.as_ref(),
            gth: self.gth.as_ref(),
            value: self.value.as_ref(),
        }
    }
}

impl Split for EdgeTerms<&mut [f64]> {
    #[inline]
    fn split_at(self, mid: usize) -> (Self, Self) {
        self.split(mid)
    }
}

impl EdgeTerms<&mut [f64]> {
    /// Nowhere (every slice empty).
    pub(super) fn none() -> Self {
        Self {
            gx: &mut [],
            gy: &mut [],
            gth: &mut [],
            value: &mut [],
        }
    }

    /// The first `at` edges and the rest (an empty slice stays empty).
    pub(super) fn split(self, at: usize) -> (Self, Self) {
        let (gx0, gx1) = split_per(self.gx, at);
        let (gy0, gy1) = split_per(self.gy, at);
        let (gt0, gt1) = split_per(self.gth, at);
        let (v0, v1) = split_per(self.value, at);
        (
            Self {
                gx: gx0,
                gy: gy0,
                gth: gt0,
                value: v0,
            },
            Self {
                gx: gx1,
                gy: gy1,
                gth: gt1,
                value: v1,
            },
        )
    }

    /// Stores edge `k`'s gradient `g` (and $\bar V_e$ = `value` when `with_value`).
    #[inline(always)]
    pub(super) fn set(&mut self, k: usize, g: Vector3<f64>, value: f64, with_value: bool) {
        self.gx[k] = g.x;
        self.gy[k] = g.y;
        self.gth[k] = g.z;
        if with_value {
            self.value[k] = value;
        }
    }
}

/// Whether an edge acts: it is in the mask (`seen`) and its head has not crossed a side of the
/// tail's triangle during the stage, $\min_k \delta_k > 0$ (a NaN side distance acts, as it
/// does not stop the edge: the test is $\neg(\min_k \delta_k \le 0)$).
#[inline(always)]
pub(super) fn edge_acts(seen: bool, min_delta_m: f64) -> bool {
    let stops = min_delta_m <= 0.0;
    seen && !stops
}

/// The edge model the adaptive law reads, from the edge's gradient $\nabla_{p_i}\bar V$, its
/// Hessian blocks and $q = p_i - \tilde p_j$: $m = -k_p \nabla_{p_i}\bar V$,
/// $\partial m/\partial p = -k_p \nabla^2_{p_i p_i}\bar V$,
/// $\partial m/\partial\theta = -k_p \partial_\theta\nabla_{p_i}\bar V$.
#[inline(always)]
pub(super) fn edge_model(
    k_p: f64,
    grad_p: Vector2<f64>,
    hess_pp: Matrix2<f64>,
    hess_ptheta: Vector2<f64>,
    q: Vector2<f64>,
    vbar: f64,
) -> EdgeModel {
    EdgeModel {
        active: true,
        m: -grad_p * k_p,
        dm_dp: -hess_pp * k_p,
        dm_dtheta: -hess_ptheta * k_p,
        q,
        vbar,
    }
}

/// The per-edge arrays the gather reads: whether each edge acts, its gradient and its gain.
#[derive(Debug, Clone, Copy)]
pub(super) struct GatherView<'a> {
    acting: &'a [bool],
    gx: &'a [f64],
    gy: &'a [f64],
    gth: &'a [f64],
    gains: Option<&'a [f64]>,
}

impl<'a> GatherView<'a> {
    /// The arrays as they are (each index checked against each array).
    #[inline(always)]
    pub(super) fn new(
        acting: &'a [bool],
        terms: &EdgeTerms<&'a [f64]>,
        gains: Option<&'a [f64]>,
    ) -> Self {
        Self {
            acting,
            gx: terms.gx,
            gy: terms.gy,
            gth: terms.gth,
            gains,
        }
    }

    /// The arrays cut to the length of `acting` (the edge count), so that one bounds check of
    /// an edge index covers all of them; for a pass over many robots.
    ///
    /// # Panics
    /// If an array is shorter than `acting`.
    #[inline(always)]
    pub(super) fn cut(
        acting: &'a [bool],
        terms: &EdgeTerms<&'a [f64]>,
        gains: Option<&'a [f64]>,
    ) -> Self {
        let m = acting.len();
        Self {
            acting,
            gx: &terms.gx[..m],
            gy: &terms.gy[..m],
            gth: &terms.gth[..m],
            gains: gains.map(|g| &g[..m]),
        }
    }

    /// The k-weighted tail gradient $\xi_e = k_e \nabla_{s_{tail}} \bar V_e$ of edge e (gain 1
    /// without adaptive gains), `None` when the edge does not act.
    #[inline(always)]
    fn xi(&self, e: usize) -> Option<Vector3<f64>> {
        if !self.acting[e] {
            return None;
        }
        let k = self.gains.map_or(1.0, |g| g[e]);
        Some(Vector3::new(self.gx[e], self.gy[e], self.gth[e]) * k)
    }
}

/// Adds out-edge e's $\xi_e$ to its tail's $(B_+\xi)$ (or $(B\xi)$).
#[inline(always)]
pub(super) fn gather_out(acc: &mut Vector3<f64>, xi: Vector3<f64>) {
    *acc += xi;
}

/// Adds in-edge e's $-\xi_e^{xy}$ to its head's $(B\xi)$.
#[inline(always)]
fn gather_in(acc: &mut Vector3<f64>, xi: Vector3<f64>) {
    *acc -= Vector3::new(xi.x, xi.y, 0.0);
}

impl Dynamics {
    /// The gather of robot v through the CSR adjacency, in the fixed order of the module docs:
    /// $((B\xi)_v, (B_+\xi)_v)$ with `B`, else $(0, (B_+\xi)_v)$ (the out-edges alone, by
    /// ascending head). Only acting edges count.
    #[inline(always)]
    pub(super) fn gather<const B: bool>(
        &self,
        acting: &[bool],
        terms: &EdgeTerms<&[f64]>,
        gains: Option<&[f64]>,
        v: usize,
    ) -> (Vector3<f64>, Vector3<f64>) {
        self.gather_view::<B>(
            &GatherView::new(acting, terms, gains),
            self.gather_ranges[v],
        )
    }

    /// [`Dynamics::gather`] from a [`GatherView`], for the robot whose edges are `ranges`
    /// (its entry of `gather_ranges`).
    #[inline(always)]
    pub(super) fn gather_view<const B: bool>(
        &self,
        edges: &GatherView<'_>,
        ranges: [usize; 5],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut b = Vector3::zeros();
        let mut bp = Vector3::zeros();
        let [o0, o1, i0, i1, i2] = ranges;
        let ins = self.graph.in_edge_list();
        let (before, after) = (&ins[i0..i1], &ins[i1..i2]);
        if B {
            for &e in before {
                if let Some(xi) = edges.xi(e) {
                    gather_in(&mut b, xi);
                }
            }
        }
        for e in o0..o1 {
            if let Some(xi) = edges.xi(e) {
                gather_out(&mut bp, xi);
                if B {
                    gather_out(&mut b, xi);
                }
            }
        }
        if B {
            for &e in after {
                if let Some(xi) = edges.xi(e) {
                    gather_in(&mut b, xi);
                }
            }
        }
        (b, bp)
    }

    /// The exogenous input of a robot that is `leader` (its index in [`SwarmConfig::leaders`],
    /// `None` for a follower): the leader's motion's input at `t_s` for the robot's unit
    /// heading `heading()` (called only for a leader).
    #[inline(always)]
    pub(super) fn leader_input(
        &self,
        leader: Option<usize>,
        t_s: f64,
        heading: impl FnOnce() -> Vector2<f64>,
    ) -> Option<Vector3<f64>> {
        leader.map(|l| self.cfg.leaders[l].motion.input_at_heading(t_s, heading()))
    }

    /// The commanded input of a robot (`eq:u_i`), $(\bar u, \omega) = (-k_p (B_+\xi)^{xy},\
    /// -k_\theta (B_+\xi)^\theta)$, plus the leader input $u^{ext}$ when there is one.
    #[inline(always)]
    pub(super) fn commanded_input(
        &self,
        bp: Vector3<f64>,
        leader: Option<Vector3<f64>>,
    ) -> Vector3<f64> {
        let cfg = &self.cfg;
        let mut u = Vector3::new(-cfg.k_p * bp.x, -cfg.k_p * bp.y, -cfg.k_theta * bp.z);
        if let Some(u_ext) = leader {
            u += u_ext;
        }
        u
    }
}

/// The applied velocity $\dot p_i = \bar u_i + \delta^u_i$ from the commanded input `u` and the
/// sum `delta_u_mps` of the robot's actuator faults at the stage's time (both evaluation orders
/// sum it from the stage's fault values through the fault index: phase 3 through its chunk,
/// the fused pass through its CSR starts).
#[inline(always)]
pub(super) fn applied_velocity_with(u: &Vector3<f64>, delta_u_mps: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(u.x, u.y) + delta_u_mps
}

/// The resilient observer's terms of one robot (paper `eq:new_dyn`,
/// [`ObserverConfig`](crate::swarm::ObserverConfig)).
#[derive(Debug, Clone, Copy)]
pub(super) struct ObserverRates {
    /// $\tilde e = \hat p - \bar p - \hat\delta$ (m).
    pub(super) e_tilde: Vector2<f64>,
    /// $W = (F_1 + F_2)\tilde e$ (m/s).
    pub(super) w: Vector2<f64>,
    /// $\dot{\bar p} = \bar u + W$ (m/s).
    pub(super) p_bar_dot: Vector2<f64>,
    /// $\dot{\hat\delta} = -F_1 \tilde e$ (m/s).
    pub(super) d_hat_dot: Vector2<f64>,
}

/// The observer of one robot with commanded input `u`, measurement $\hat p$ = `p_hat`,
/// estimate $\bar p$ = `p_bar` and fault estimate $\hat\delta$ = `d_hat`:
/// $\tilde e = \hat p - \bar p - \hat\delta$, then [`ObserverRates`].
#[inline(always)]
pub(super) fn observer_rates(
    obs: &crate::config::ObserverConfig,
    u: &Vector3<f64>,
    p_hat: Vector2<f64>,
    p_bar: Vector2<f64>,
    d_hat: Vector2<f64>,
) -> ObserverRates {
    let e_tilde = p_hat - p_bar - d_hat;
    let w = (obs.f1 + obs.f2) * e_tilde;
    let p_bar_dot = Vector2::new(u.x, u.y) + w;
    let d_hat_dot = -(obs.f1 * e_tilde);
    ObserverRates {
        e_tilde,
        w,
        p_bar_dot,
        d_hat_dot,
    }
}

/// The later stages of RK4 and their nodes $c_s$: stage s evaluates $f$ at
/// $(t + c_s \Delta t,\ x + c_s \Delta t\, k_{s-1})$.
pub(super) const RK4_LATER_STAGES: [(usize, f64); 3] = [(1, 0.5), (2, 0.5), (3, 1.0)];

/// One entry of an explicit step along a derivative: $x + h\,k$ (Euler with $h = \Delta t$, an
/// RK4 stage input with $h = c_s \Delta t$).
#[inline(always)]
pub(super) fn advance(x: f64, h: f64, k: f64) -> f64 {
    x + h * k
}

/// One entry of the RK4 combination, $x + \tfrac{\Delta t}{6}(k_1 + 2k_2 + 2k_3 + k_4)$
/// (`dt6` $= \Delta t / 6$), in this association.
#[inline(always)]
pub(super) fn rk4_combine(x: f64, dt6: f64, k1: f64, k2: f64, k3: f64, k4: f64) -> f64 {
    x + dt6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
}

/// A fold of "every entry is below [`STATE_LIMIT`] in magnitude" without a branch per entry
/// (`&`, so in vector registers); NaN compares false.
#[inline(always)]
pub(super) fn below_state_limit(all: bool, v: &f64) -> bool {
    all & (v.abs() < STATE_LIMIT)
}
