//! The update law of the adaptive gains: ∂F/∂k, ∇_s F, the cancellation term w and
//! k̇ = −∂F/∂k + w, with what the monitor reports of one evaluation (formulas in the module
//! docs of [`crate::adaptive`]).

use super::config::{AdaptiveConfig, WMode};
use super::model::{EdgeModel, Projected, projected};
use crate::graph::{DiGraph, Edge};
use nalgebra::{Vector2, Vector3};

/// Scalars the monitor reports for one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AdaptiveStats {
    /// F = Σ F_ih.
    pub cost_f: f64,
    /// Reducible part F' = Σ ½‖A_ih(ū_i − m_ih)‖².
    pub cost_f_reducible: f64,
    /// Σ_e (α_e w_e − c_e).
    pub cancellation_residual: f64,
    /// Edges whose w was clamped.
    pub clamped: usize,
}

/// An evaluation the law cannot carry out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AdaptiveError {
    /// `paper` mode met α_e ≈ 0.
    Singular {
        /// Edge index.
        edge: usize,
        /// The value of α_e.
        alpha: f64,
    },
}

/// Buffers and per-edge / per-robot results of the adaptive law, sized once.
///
/// Every per-edge entry of an inactive edge is 0 after [`AdaptiveWorkspace::evaluate`].
#[derive(Debug, Clone)]
pub struct AdaptiveWorkspace {
    /// ∂F/∂k_e (eq:del_F).
    pub df_dk: Vec<f64>,
    /// ∇_{s_v}F = (∂F/∂x_v, ∂F/∂y_v, ∂F/∂θ_v).
    pub grad_s_f: Vec<Vector3<f64>>,
    /// F_v = Σ_h F_vh.
    pub cost_by_robot: Vec<f64>,
    /// k̇_e = −∂F/∂k_e + w_e.
    pub k_dot: Vec<f64>,
    /// F_e = ½‖r_e‖² of edge e = (i, h).
    pub cost_by_edge: Vec<f64>,
    /// ū_v = Σ_j k_vj m_vj (translation model input of robot v).
    pub u_bar: Vec<Vector2<f64>>,
    /// α_e = V̄_e + ∂F/∂k_e (eq:psd_cond_edg).
    pub alpha: Vec<f64>,
    /// γ_e = V̄_e · ∂F/∂k_e.
    pub gamma: Vec<f64>,
    /// c_e = γ_e + β_i/deg_i + β_j/deg_j.
    pub c: Vec<f64>,
    /// w_e, the cancellation term (eq:wij2, by [`WMode`]).
    pub w: Vec<f64>,
    /// β_v = −∇_{s_v}F · ṡ_v (0 for a robot without active edges).
    pub beta: Vec<f64>,
    /// deg_v: number of active edges touching v (in + out).
    pub degree: Vec<usize>,
    /// β_v/deg_v, the share of β_v every edge at v takes into c (0 where deg_v = 0).
    beta_per_degree: Vec<f64>,
    /// ∇_{s_v}F and deg_v while they are being summed; all zero between evaluations (the
    /// pass that reads them clears them), so no evaluation clears a buffer first.
    sums: Vec<RobotSums>,
}

/// The per-robot sums of one evaluation, kept together: one index check reaches both.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct RobotSums {
    /// $\nabla_{s_v} F$ so far.
    pub(crate) grad_s_f: Vector3<f64>,
    /// deg_v so far.
    pub(crate) degree: usize,
}

/// Where one tail's pass puts its terms of $\nabla_s F$ and of the degrees
/// ([`tail_pass`]): the whole swarm's sums (`[RobotSums]`, [`AdaptiveWorkspace::evaluate`]),
/// or one robot's record of what it sends to its heads (the per-robot controller of
/// [`crate::robot`]). Every term is handed over in the order the evaluation adds it, so a
/// receiver that adds them in that order gets the same sums bit for bit.
pub(crate) trait SumSink {
    /// Tail i's accumulator at the start of its pass (the sums of the tails before it).
    fn begin(&mut self, i: usize) -> RobotSums;
    /// Adds one of tail i's own terms $(\nabla_{p_i} F_{ih}, \partial F_{ih}/\partial\theta_i)$.
    fn own(&mut self, acc: &mut RobotSums, term: Vector3<f64>);
    /// Tail i's accumulator at the end of its pass.
    fn end(&mut self, i: usize, acc: RobotSums);
    /// $\nabla_{p_l} F \mathrel{-}= t$ for the head l of tail i's out-edge at position `slot`.
    fn head_sub(&mut self, slot: usize, head: usize, t: Vector2<f64>);
    /// The pair (i, h) at position `slot` closes: $\deg_h \mathrel{+}= 1$,
    /// $\nabla_{p_h} F \mathrel{+}= g_h$.
    fn head_close(&mut self, slot: usize, head: usize, g_h: Vector2<f64>);
}

impl SumSink for [RobotSums] {
    #[inline(always)]
    fn begin(&mut self, i: usize) -> RobotSums {
        self[i]
    }
    #[inline(always)]
    fn own(&mut self, acc: &mut RobotSums, term: Vector3<f64>) {
        acc.grad_s_f += term;
    }
    #[inline(always)]
    fn end(&mut self, i: usize, acc: RobotSums) {
        self[i] = acc;
    }
    #[inline(always)]
    fn head_sub(&mut self, _slot: usize, head: usize, t: Vector2<f64>) {
        let gl = &mut self[head].grad_s_f;
        gl.x -= t.x;
        gl.y -= t.y;
    }
    #[inline(always)]
    fn head_close(&mut self, _slot: usize, head: usize, g_h: Vector2<f64>) {
        let acc_h = &mut self[head];
        acc_h.degree += 1;
        acc_h.grad_s_f.x += g_h.x;
        acc_h.grad_s_f.y += g_h.y;
    }
}

/// Pass 1 of [`AdaptiveWorkspace::evaluate`] for one tail robot i alone: ū_i and F_i, with
/// F_ih and ∂F/∂k_ih of its out-edges written to `df_dk` and `cost_by_edge` (its out-edges'
/// entries only, in edge order), F and F' added to `stats`, and its terms of ∇_s F and the
/// degrees handed to `sink`. `edges` and `k` hold one entry per edge of `graph`; only tail i's
/// out-edges are read.
#[inline(always)]
pub(crate) fn tail_pass<S: SumSink + ?Sized>(
    graph: &DiGraph,
    edges: &[EdgeModel],
    k: &[f64],
    i: usize,
    df_dk: &mut [f64],
    cost_by_edge: &mut [f64],
    sink: &mut S,
    stats: &mut AdaptiveStats,
) -> (Vector2<f64>, f64) {
    let range = graph.out_edges(i);
    let out = Out {
        models: &edges[range.clone()],
        k: &k[range.clone()],
        topo: &graph.edges()[range],
    };
    out.tail(i, df_dk, cost_by_edge, sink, stats)
}

/// Pass 2 of [`AdaptiveWorkspace::evaluate`] for one robot v: $\beta_v = -\nabla_{s_v} F \cdot
/// \dot s_v$ and its share $\beta_v / \deg_v$ from the robot's finished sums `g`, `d`
/// ((0, 0) for a robot without active edges).
#[inline(always)]
pub(crate) fn beta_share(g: Vector3<f64>, d: usize, s_dot: &Vector3<f64>) -> (f64, f64) {
    if d > 0 {
        let beta = -g.dot(s_dot);
        // deg_v ≤ 2·(edge count) < 2^63: through i64 (one conversion instruction) to
        // the same f64 as from usize.
        (beta, beta / d as i64 as f64)
    } else {
        (0.0, 0.0)
    }
}

/// Pass 3 of [`AdaptiveWorkspace::evaluate`] for one active edge e = (i, j) up to w:
/// $(\alpha_e, \gamma_e, c_e) = (\bar V_e + \partial F/\partial k_e,\ \bar V_e\, \partial F/\partial k_e,\
/// \gamma_e + \beta_i/\deg_i + \beta_j/\deg_j)$ from the shares of its tail and its head.
#[inline(always)]
pub(crate) fn cancel_terms(
    vbar: f64,
    df: f64,
    share_tail: f64,
    share_head: f64,
) -> (f64, f64, f64) {
    let alpha = vbar + df;
    let gamma = vbar * df;
    let c = gamma + share_tail + share_head;
    (alpha, gamma, c)
}

/// The cancellation term $w_e$ of edge e by the law's [`WMode`] (module docs), with the count of
/// clamped edges in `clamped` and the first singular edge in `singular` ([`WMode::Paper`]).
#[inline(always)]
pub(crate) fn cancellation_w(
    cfg: &AdaptiveConfig,
    e: usize,
    alpha: f64,
    c: f64,
    vbar: f64,
    clamped: &mut usize,
    singular: &mut Option<AdaptiveError>,
) -> f64 {
    match cfg.mode {
        WMode::Paper => w_paper(cfg, e, alpha, c, singular),
        WMode::Regularized => w_regularized(cfg, alpha, c, vbar, clamped),
        WMode::Off => 0.0,
    }
}

/// [`WMode::Paper`]: w = c/α, 0 and the first singular edge noted where |α| is at or below
/// the tolerance.
#[inline(always)]
fn w_paper(
    cfg: &AdaptiveConfig,
    e: usize,
    alpha: f64,
    c: f64,
    singular: &mut Option<AdaptiveError>,
) -> f64 {
    if alpha.abs() <= cfg.alpha_singular_tol {
        singular.get_or_insert(AdaptiveError::Singular { edge: e, alpha });
        0.0
    } else {
        c / alpha
    }
}

/// [`WMode::Regularized`]: w = c α/(α² + ε), then |w| ≤ w_max (counted in `clamped`).
#[inline(always)]
fn w_regularized(cfg: &AdaptiveConfig, alpha: f64, c: f64, vbar: f64, clamped: &mut usize) -> f64 {
    let den = alpha * alpha + cfg.eps_alpha * (1.0 + vbar * vbar);
    let w = if den > 0.0 { c * alpha / den } else { 0.0 };
    if w.abs() > cfg.w_max {
        *clamped += 1;
        cfg.w_max.copysign(w)
    } else {
        w
    }
}

impl AdaptiveWorkspace {
    /// Sizes the buffers for `graph`.
    pub fn new(graph: &DiGraph) -> Self {
        let (n, m) = (graph.robots(), graph.edge_count());
        Self {
            df_dk: vec![0.0; m],
            grad_s_f: vec![Vector3::zeros(); n],
            cost_by_robot: vec![0.0; n],
            k_dot: vec![0.0; m],
            cost_by_edge: vec![0.0; m],
            u_bar: vec![Vector2::zeros(); n],
            alpha: vec![0.0; m],
            gamma: vec![0.0; m],
            c: vec![0.0; m],
            w: vec![0.0; m],
            beta: vec![0.0; n],
            degree: vec![0; n],
            beta_per_degree: vec![0.0; n],
            sums: vec![RobotSums::default(); n],
        }
    }

    /// Evaluates F, ∂F/∂k, ∇_s F, α, γ, β, c, w and k̇ (module docs give the formulas).
    ///
    /// `edges` and `k` hold one entry per edge of `graph` (sorted order), `s_dot` the applied
    /// rate ṡ_v = (ṗ_x, ṗ_y, θ̇) of every robot. Allocation-free.
    ///
    /// Three passes, each writing every entry it owns: ū, F, ∂F/∂k and the sums of ∇_s F
    /// and deg, one tail robot (one contiguous edge range, CSR) at a time; β_v and β_v/deg_v
    /// per robot; α, γ, c, w and k̇ per edge. Every sum accumulates its terms in the order of
    /// the edges.
    ///
    /// # Errors
    /// [`AdaptiveError::Singular`] in [`WMode::Paper`] for the first edge with
    /// |α_e| ≤ `alpha_singular_tol`. All buffers are still filled; such edges get w_e = 0.
    ///
    /// # Panics
    /// If the slices or the workspace are not sized for `graph`.
    pub fn evaluate(
        &mut self,
        cfg: &AdaptiveConfig,
        graph: &DiGraph,
        edges: &[EdgeModel],
        k: &[f64],
        s_dot: &[Vector3<f64>],
    ) -> Result<AdaptiveStats, AdaptiveError> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && !crate::isa::generic_only() {
            // SAFETY: the processor has AVX2 (checked just above), the one requirement of
            // calling a `target_feature` function; the function itself is safe code.
            #[allow(unsafe_code)]
            return unsafe { self.evaluate_avx2(cfg, graph, edges, k, s_dot) };
        }
        self.evaluate_any(cfg, graph, edges, k, s_dot)
    }

    /// [`AdaptiveWorkspace::evaluate`] compiled for AVX2 (as the step's fused pass is): no
    /// multiplication and addition is contracted and every operation is IEEE-exact, so the
    /// numbers are those of the generic build bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn evaluate_avx2(
        &mut self,
        cfg: &AdaptiveConfig,
        graph: &DiGraph,
        edges: &[EdgeModel],
        k: &[f64],
        s_dot: &[Vector3<f64>],
    ) -> Result<AdaptiveStats, AdaptiveError> {
        self.evaluate_any(cfg, graph, edges, k, s_dot)
    }

    /// [`AdaptiveWorkspace::evaluate`] for any processor.
    #[inline(always)]
    fn evaluate_any(
        &mut self,
        cfg: &AdaptiveConfig,
        graph: &DiGraph,
        edges: &[EdgeModel],
        k: &[f64],
        s_dot: &[Vector3<f64>],
    ) -> Result<AdaptiveStats, AdaptiveError> {
        let (n, m) = (graph.robots(), graph.edge_count());
        assert_eq!(edges.len(), m, "one edge model per edge");
        assert_eq!(k.len(), m, "one gain per edge");
        assert_eq!(s_dot.len(), n, "one rate per robot");
        let per_edge = [
            &self.df_dk,
            &self.k_dot,
            &self.cost_by_edge,
            &self.alpha,
            &self.gamma,
            &self.c,
            &self.w,
        ];
        let per_robot = [&self.cost_by_robot, &self.beta, &self.beta_per_degree];
        assert!(
            per_edge.iter().all(|v| v.len() == m)
                && per_robot.iter().all(|v| v.len() == n)
                && [self.grad_s_f.len(), self.u_bar.len()] == [n, n]
                && [self.degree.len(), self.sums.len()] == [n, n],
            "workspace sized for another graph"
        );
        // Cut to their lengths once, the slices share the bounds checks below.
        let (topo, edges, k) = (&graph.edges()[..m], &edges[..m], &k[..m]);
        let (df_dk, cost_by_edge) = (&mut self.df_dk[..m], &mut self.cost_by_edge[..m]);
        let sums = &mut self.sums[..n];
        let mut stats = AdaptiveStats::default();

        for (i, (u_out, cost_out)) in self.u_bar[..n]
            .iter_mut()
            .zip(&mut self.cost_by_robot[..n])
            .enumerate()
        {
            let range = graph.out_edges(i);
            let out = Out {
                models: &edges[range.clone()],
                k: &k[range.clone()],
                topo: &topo[range.clone()],
            };
            let (df, f) = (&mut df_dk[range.clone()], &mut cost_by_edge[range]);
            // Out-degree 1 (chains, trees) as its own copy, its loops unrolled.
            (*u_out, *cost_out) = if let ([mh], [kh], [th], [dh], [fh]) =
                (out.models, out.k, out.topo, &mut *df, &mut *f)
            {
                // A copy of the pair: its head is then read once, not again after each store.
                let th = *th;
                let one = Out {
                    models: std::slice::from_ref(mh),
                    k: std::slice::from_ref(kh),
                    topo: std::slice::from_ref(&th),
                };
                one.tail(
                    i,
                    std::slice::from_mut(dh),
                    std::slice::from_mut(fh),
                    sums,
                    &mut stats,
                )
            } else {
                out.tail(i, df, f, sums, &mut stats)
            };
        }

        // β_v = −∇_{s_v}F · ṡ_v and its share β_v/deg_v; the sums are handed over and cleared.
        let robots = self.grad_s_f[..n]
            .iter_mut()
            .zip(&mut self.degree[..n])
            .zip(
                self.beta[..n]
                    .iter_mut()
                    .zip(&mut self.beta_per_degree[..n]),
            );
        for ((((g_out, d_out), (b, b_share)), sd), acc) in robots.zip(&s_dot[..n]).zip(sums) {
            let RobotSums {
                grad_s_f: g,
                degree: d,
            } = std::mem::take(acc);
            (*g_out, *d_out) = (g, d);
            (*b, *b_share) = beta_share(g, d, sd);
        }

        let mut per_edge = PerEdge {
            models: edges,
            topo,
            df_dk,
            beta_per_degree: &self.beta_per_degree[..n],
            alpha: &mut self.alpha[..m],
            gamma: &mut self.gamma[..m],
            c: &mut self.c[..m],
            w: &mut self.w[..m],
            k_dot: &mut self.k_dot[..m],
        };
        let mut singular = None;
        stats.cancellation_residual = match cfg.mode {
            WMode::Paper => {
                per_edge.cancel(|e, alpha, c, _| w_paper(cfg, e, alpha, c, &mut singular))
            }
            WMode::Regularized => per_edge
                .cancel(|_, alpha, c, vbar| w_regularized(cfg, alpha, c, vbar, &mut stats.clamped)),
            WMode::Off => per_edge.cancel(|_, _, _, _| 0.0),
        };
        match singular {
            Some(err) => Err(err),
            None => Ok(stats),
        }
    }
}

/// The out-edges of one tail robot i: their models, gains and (tail, head) pairs.
struct Out<'a> {
    models: &'a [EdgeModel],
    k: &'a [f64],
    topo: &'a [Edge],
}

/// ∇_{p_i}F_ih and ∂F_ih/∂θ_i of one pair (i, h), being accumulated.
struct Coupled {
    g_pi: Vector2<f64>,
    g_th: f64,
}

impl Out<'_> {
    /// ū_i and F_i of tail robot i; writes F_ih and ∂F/∂k_ih of its out-edges (`df_dk`,
    /// `cost_by_edge`), adds its terms to F, F' (`stats`), ∇_s F and deg (`sums`).
    #[inline(always)]
    fn tail<S: SumSink + ?Sized>(
        &self,
        i: usize,
        df_dk: &mut [f64],
        cost_by_edge: &mut [f64],
        sums: &mut S,
        stats: &mut AdaptiveStats,
    ) -> (Vector2<f64>, f64) {
        let mut u = Vector2::zeros();
        let mut out_degree = 0;
        for (me, &ke) in self.models.iter().zip(self.k) {
            if me.active {
                u += me.m * ke;
                out_degree += 1;
            }
        }
        // No self-loops: no head of i is i, so ∇_{s_i}F takes only i's own terms here.
        let mut acc_i = sums.begin(i);
        acc_i.degree += out_degree;
        let mut cost_i = 0.0;
        let mut first = true;
        for (a, ((mh, eh), f_out)) in self
            .models
            .iter()
            .zip(self.topo)
            .zip(cost_by_edge)
            .enumerate()
        {
            if !mh.active {
                *f_out = 0.0;
                df_dk[a] = 0.0;
                continue;
            }
            let Projected { r, rho, g_a } = projected(&mh.q, &u, &mh.m);
            let f = 0.5 * r.norm_squared();
            *f_out = f;
            cost_i += f;
            stats.cost_f += f;
            // ρ = A(A ū − m_h) = A(ū − m_h): the reducible part of r.
            stats.cost_f_reducible += 0.5 * rho.norm_squared();

            let hr = mh.dm_dp.tr_mul(&r);
            let mut g = Coupled {
                g_pi: g_a - hr,
                g_th: -mh.dm_dtheta.dot(&r),
            };
            // The first active pair of i starts every ∂F/∂k_ij at 0.
            if first {
                first = false;
                self.couple::<true, S>(&rho, df_dk, sums, &mut g);
            } else {
                self.couple::<false, S>(&rho, df_dk, sums, &mut g);
            }
            let g_h = hr - g_a;
            sums.head_close(a, eh.head, g_h);
            sums.own(&mut acc_i, Vector3::new(g.g_pi.x, g.g_pi.y, g.g_th));
        }
        sums.end(i, acc_i);
        (u, cost_i)
    }

    /// The terms of pair (i, h) through every active out-edge (i, j) of i, with ρ = ρ_ih:
    /// ∂F/∂k_ij += ρ·m_ij (set to 0 + ρ·m_ij if `FIRST`), ∇_{p_i}F_ih += k_ij H_ijᵀρ,
    /// ∇_{p_j}F −= k_ij H_ijᵀρ, ∂F_ih/∂θ_i += k_ij τ_ij·ρ.
    #[inline(always)]
    fn couple<const FIRST: bool, S: SumSink + ?Sized>(
        &self,
        rho: &Vector2<f64>,
        df_dk: &mut [f64],
        sums: &mut S,
        g: &mut Coupled,
    ) {
        let pairs = self.models.iter().zip(self.k).zip(self.topo).zip(df_dk);
        for (b, (((mj, &kj), ej), df)) in pairs.enumerate() {
            if !mj.active {
                continue;
            }
            // ∂F_ih/∂k_ij = ρ_ih·m_ij (A symmetric and idempotent).
            let d = rho.dot(&mj.m);
            *df = if FIRST { 0.0 + d } else { *df + d };
            let t = mj.dm_dp.tr_mul(rho) * kj;
            g.g_pi += t;
            sums.head_sub(b, ej.head, t);
            g.g_th += kj * mj.dm_dtheta.dot(rho);
        }
    }
}

/// The per-edge inputs and outputs of the cancellation term.
struct PerEdge<'a> {
    models: &'a [EdgeModel],
    topo: &'a [Edge],
    df_dk: &'a [f64],
    beta_per_degree: &'a [f64],
    alpha: &'a mut [f64],
    gamma: &'a mut [f64],
    c: &'a mut [f64],
    w: &'a mut [f64],
    k_dot: &'a mut [f64],
}

impl PerEdge<'_> {
    /// α_e, γ_e, c_e, w_e = `w_of(e, α_e, c_e, V̄_e)` and k̇_e of every edge (0 on an inactive
    /// one); returns Σ_e (α_e w_e − c_e) over the active edges.
    #[inline(always)]
    fn cancel(&mut self, mut w_of: impl FnMut(usize, f64, f64, f64) -> f64) -> f64 {
        let mut residual = 0.0;
        let outputs = self
            .alpha
            .iter_mut()
            .zip(self.gamma.iter_mut())
            .zip(self.c.iter_mut())
            .zip(self.w.iter_mut())
            .zip(self.k_dot.iter_mut());
        let inputs = self.models.iter().zip(self.topo).zip(self.df_dk);
        for (e, (((me, ed), &df), ((((a_out, g_out), c_out), w_out), kd_out))) in
            inputs.zip(outputs).enumerate()
        {
            if !me.active {
                (*a_out, *g_out, *c_out, *w_out, *kd_out) = (0.0, 0.0, 0.0, 0.0, 0.0);
                continue;
            }
            let (alpha, gamma, c) = cancel_terms(
                me.vbar,
                df,
                self.beta_per_degree[ed.tail],
                self.beta_per_degree[ed.head],
            );
            let w = w_of(e, alpha, c, me.vbar);
            (*a_out, *g_out, *c_out, *w_out, *kd_out) = (alpha, gamma, c, w, -df + w);
            residual += alpha * w - c;
        }
        residual
    }
}
