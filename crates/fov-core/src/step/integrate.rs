//! The Lyapunov monitor of an evaluation, the integrators (Euler, RK4) that drive
//! [`Dynamics::rhs`], and the FOV tests of a step's end (edge losses, the MATLAB lagged mask).

use super::lanes::LANES;
use super::law::{RK4_LATER_STAGES, advance, below_state_limit, rk4_combine};
use super::*;

impl Dynamics {
    /// The Lyapunov monitor of the last [`Dynamics::rhs`] evaluation at time `t_s`, state `x`
    /// with derivative `x_dot` (sequential sums, module docs):
    ///
    /// $$V = \sum_e k_e \bar V_e (+F), \qquad \dot V = \sum_v \dot s_v \cdot \nabla_{s_v} V + \sum_e (\bar V_e + \partial F/\partial k_e) \dot k_e, \qquad \xi^\top \operatorname{sym}(\bar L) \xi = \sum_v (B\xi)_v^{xy} \cdot (B_+\xi)_v^{xy} + ((B_+\xi)_v^\theta)^2,$$
    ///
    /// with $\nabla_{s_v} \hat V = ((B\xi)_v^{xy}, (B_+\xi)_v^\theta)$ (paper `eq:adp_vdot`). Fills the
    /// fields that depend on the vector field; the state-only fields
    /// (`min_side_distance_m`, `max_e_tilde_m`, `max_estimate_error_m`) are left as they are.
    pub fn monitor(&self, t_s: f64, x: &[f64], x_dot: &[f64], ws: &Workspace, mon: &mut Monitor) {
        let lay = self.layout;
        let (n, m) = (lay.n, self.graph.edge_count());
        // Cut to their lengths once: the loops below zip them, with no index to check.
        let (acting, value) = (&ws.acting[..m], &ws.terms.value[..m]);
        let robots = ws.node_b[..n]
            .iter()
            .zip(&ws.node_bp[..n])
            .zip(ws.s_dot[..n].iter().zip(&ws.u_ext[..n]));
        let mut v_dot = 0.0;
        let mut p_ext = 0.0;
        let mut diss = 0.0;
        let mut add = |grad, b, bp, s_dot, u_ext| {
            let [vd, pe, di] = robot_monitor_terms(grad, b, bp, s_dot, u_ext);
            v_dot += vd;
            p_ext += pe;
            diss += di;
        };
        if self.cfg.adaptive.is_some() {
            for (((&b, &bp), (&sd, &ue)), &gf) in robots.zip(&ws.adaptive.grad_s_f[..n]) {
                add(b + gf, b, bp, sd, ue);
            }
        } else {
            for ((&b, &bp), (&sd, &ue)) in robots {
                add(b, b, bp, sd, ue);
            }
        }
        let mut v_hat = 0.0;
        if let (Some(st), Some(o)) = (ws.adaptive_stats, lay.gains) {
            // One pass over the edges for V̂, the gains' terms of V̇, |∇_k F|² and Σ|c_e|, each
            // its own sum in edge order (Σ|c_e| from −0, as `Iterator::sum` starts).
            let (k, k_dot) = (&x[o..o + m], &x_dot[o..o + m]);
            let (df_dk, c) = (&ws.adaptive.df_dk[..m], &ws.adaptive.c[..m]);
            let mut gk2 = 0.0;
            let mut c_abs = -0.0;
            let edges = acting.iter().zip(value).zip(k.iter().zip(k_dot));
            for (((&a, &ve), (&ke, &kd)), (&df, &ce)) in edges.zip(df_dk.iter().zip(c)) {
                if a {
                    v_hat += ke * ve;
                    v_dot += (ve + df) * kd;
                    gk2 += df * df;
                    c_abs += ce.abs();
                }
            }
            mon.grad_k_f_sq = gk2;
            mon.cancellation_scale = c_abs;
            mon.cost_f = st.cost_f;
            mon.cost_f_reducible = st.cost_f_reducible;
            mon.cancellation_residual = st.cancellation_residual;
            mon.w_clamped = st.clamped;
            mon.v = v_hat + st.cost_f;
        } else {
            let k = lay.gains.map(|o| &x[o..o + m]);
            for (e, (&a, &ve)) in acting.iter().zip(value).enumerate() {
                if a {
                    v_hat += k.map_or(1.0, |g| g[e]) * ve;
                }
            }
            mon.v = v_hat;
        }
        mon.t_s = t_s;
        mon.v_dot = v_dot;
        mon.p_ext = p_ext;
        mon.dissipation = diss;
    }

    /// One step of the configured integrator from `(t_s, x)` into `x_next`; the mask is
    /// computed at `x` (or, under the MATLAB lag, must be given frozen) and held over the step.
    ///
    /// * Euler: $x_{k+1} = x_k + \Delta t\, f(t_k, x_k)$.
    /// * RK4: $x_{k+1} = x_k + \tfrac{\Delta t}{6}(k_1 + 2k_2 + 2k_3 + k_4)$ with
    ///   $k_1 = f(t, x)$, $k_2 = f(t + \tfrac{\Delta t}{2}, x + \tfrac{\Delta t}{2} k_1)$,
    ///   $k_3 = f(t + \tfrac{\Delta t}{2}, x + \tfrac{\Delta t}{2} k_2)$, $k_4 = f(t + \Delta t, x + \Delta t\, k_3)$.
    ///
    /// `after_first` runs after the first stage, while the workspace still describes $f(t, x)$
    /// (the swarm's monitor). Gains are not projected here. Allocates nothing.
    ///
    /// # Errors
    /// [`StepError::NonFinite`] if `x_next` leaves [`STATE_LIMIT`]; errors of the vector field.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        mask: Mask<'_>,
        x_next: &mut [f64],
        stages: &mut Stages,
        ws: &mut Workspace,
        after_first: &mut dyn FnMut(&Self, &[f64], &Workspace),
    ) -> Result<(), StepError> {
        self.integrate_inner(
            t_s,
            x,
            prev_pose,
            mask,
            false,
            true,
            x_next,
            stages,
            ws,
            after_first,
        )
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn integrate_inner(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        mask: Mask<'_>,
        headings_fresh: bool,
        keep_first: bool,
        x_next: &mut [f64],
        stages: &mut Stages,
        ws: &mut Workspace,
        after_first: &mut dyn FnMut(&Self, &[f64], &Workspace),
    ) -> Result<(), StepError> {
        let dt = self.cfg.dt_s;
        let len = self.layout.len;
        let par = ws.parallel;
        let keep_first = keep_first || self.cfg.adaptive.is_some();
        let keep_later = self.cfg.adaptive.is_some();
        // The mask of the first stage, frozen for the others.
        let frozen: &[bool] = match mask {
            Mask::Update(mk) => {
                self.rhs_inner(
                    t_s,
                    x,
                    prev_pose,
                    Mask::Update(&mut *mk),
                    headings_fresh,
                    keep_first,
                    &mut stages.k[0],
                    ws,
                )?;
                &*mk
            }
            Mask::Frozen(mk) => {
                self.rhs_inner(
                    t_s,
                    x,
                    prev_pose,
                    Mask::Frozen(mk),
                    headings_fresh,
                    keep_first,
                    &mut stages.k[0],
                    ws,
                )?;
                mk
            }
        };
        after_first(self, &stages.k[0], ws);
        // Whether every entry of `x_next` is below the limit, folded into the pass that writes
        // it (`&` of every entry's test, so in any order and split).
        let all = &|a: bool, b: bool| a & b;
        let finite = match self.cfg.integrator {
            Integrator::Euler => {
                let k1 = &stages.k[0];
                map_chunks(
                    par,
                    len,
                    &mut x_next[..],
                    &|s, y: &mut [f64]| {
                        let (x, k1) = (&x[s..s + y.len()], &k1[s..s + y.len()]);
                        let mut below = true;
                        for ((y, &x), &k) in y.iter_mut().zip(x).zip(k1) {
                            *y = advance(x, dt, k);
                            below = below_state_limit(below, y);
                        }
                        below
                    },
                    all,
                )
            }
            Integrator::Rk4 => {
                for (stage, c) in RK4_LATER_STAGES {
                    let (done, todo) = stages.k.split_at_mut(stage);
                    let prev = &done[stage - 1];
                    let c_dt = c * dt;
                    for_chunks(par, len, &mut stages.y[..], &|s, y: &mut [f64]| {
                        let (x, prev) = (&x[s..s + y.len()], &prev[s..s + y.len()]);
                        for ((y, &x), &k) in y.iter_mut().zip(x).zip(prev) {
                            *y = advance(x, c_dt, k);
                        }
                    });
                    self.rhs_inner(
                        t_s + c * dt,
                        &stages.y,
                        prev_pose,
                        Mask::Frozen(frozen),
                        false,
                        keep_later,
                        &mut todo[0],
                        ws,
                    )?;
                }
                let s = &stages.k;
                let dt6 = dt / 6.0;
                map_chunks(
                    par,
                    len,
                    &mut x_next[..],
                    &|o, y: &mut [f64]| {
                        // The part's entries of x and of the four stages, zipped.
                        let r = o..o + y.len();
                        let (k1, k2) = (&s[0][r.clone()], &s[1][r.clone()]);
                        let (k3, k4) = (&s[2][r.clone()], &s[3][r.clone()]);
                        let stages = k1.iter().zip(k2).zip(k3.iter().zip(k4));
                        let mut below = true;
                        for ((y, &x), ((&a, &b), (&c, &d))) in y.iter_mut().zip(&x[r]).zip(stages) {
                            *y = rk4_combine(x, dt6, a, b, c, d);
                            below = below_state_limit(below, y);
                        }
                        below
                    },
                    all,
                )
            }
        };
        if !finite {
            return Err(StepError::NonFinite { t_s });
        }
        Ok(())
    }

    /// Whether each desired edge has its head inside the tail's FOV by the true positions of
    /// `x` (headings from the workspace, [`Dynamics::headings`]), written to `inside`; returns
    /// the number of edges that were inside before and are not now, and the first of them.
    ///
    /// With the monitor on, it also folds the state monitor's extremes over the edges from the
    /// same side distances $\delta_k$: $\min_e \min_k \delta_k$ and
    /// $\max_e \lVert p_i + L_d h_i - p_j \rVert$, kept for the monitor of the next step,
    /// which describes this state ([`Workspace::state_extremes`]).
    pub(crate) fn update_inside(
        &self,
        x: &[f64],
        ws: &mut Workspace,
        inside: &mut [bool],
    ) -> (usize, Option<usize>) {
        let keep = self.cfg.monitor;
        let t = if keep {
            self.inside_tests::<true>(x, ws, inside)
        } else {
            self.inside_tests::<false>(x, ws, inside)
        };
        ws.state_extremes = keep.then_some(t.extremes);
        // The observer's extremes were those of the step's start.
        ws.observer_extremes = None;
        (t.lost, t.first)
    }

    /// [`Dynamics::update_inside`] with `KEEP` = whether the monitor's extremes are folded.
    #[inline(always)]
    fn inside_tests<const KEEP: bool>(
        &self,
        x: &[f64],
        ws: &Workspace,
        inside: &mut [bool],
    ) -> InsideTest {
        let fov = &self.cfg.potentials.fov;
        let margin = self.cfg.edge_margin_m;
        let ld = self.cfg.potentials.lookahead_m;
        let n = self.layout.n;
        // Cut to the robots once: one index check reaches a robot's cos and sin.
        let (hc, hs) = (&ws.hc[..n], &ws.hs[..n]);
        let pos = |i: usize| {
            let p = &x[3 * i..3 * i + 2];
            Vector2::new(p[0], p[1])
        };
        let check = |start: usize, ins: &mut [bool]| {
            let mut t = InsideTest::default();
            let end = start + ins.len();
            let pairs = self.tail[start..end].iter().zip(&self.head[start..end]);
            for (k, (slot, (&i, &j))) in ins.iter_mut().zip(pairs).enumerate() {
                let h = Vector2::new(hc[i], hs[i]);
                let (p_i, p_j) = (pos(i), pos(j));
                let dist = fov.side_distances_at_heading(&p_i, h, &p_j);
                let now = inside_by_margin(&dist, margin);
                if KEEP {
                    t.extremes.add(&dist, formation_error_m(&p_i, h, &p_j, ld));
                }
                if *slot && !now {
                    t.lost += 1;
                    t.first.get_or_insert(start + k);
                }
                *slot = now;
            }
            t
        };
        let m = self.graph.edge_count();
        map_chunks(
            ws.parallel && m > CHUNK,
            m,
            inside,
            &check,
            &InsideTest::join,
        )
    }

    /// The lagged MATLAB mask: edges whose head is inside the tail's FOV at the poses
    /// `prev_pose` of the step before.
    pub(crate) fn lagged_mask(&self, prev_pose: &[f64], mask: &mut [bool]) {
        let fov = &self.cfg.potentials.fov;
        let pairs = self.tail.iter().zip(&self.head);
        for (slot, (&i, &j)) in mask.iter_mut().zip(pairs) {
            let p = prev_pose;
            *slot = fov.contains(
                &Vector2::new(p[3 * i], p[3 * i + 1]),
                p[3 * i + 2],
                &Vector2::new(p[3 * j], p[3 * j + 1]),
                self.cfg.edge_margin_m,
            );
        }
    }
}

/// Robot v's terms of the monitor's sums, $(\nabla_{s_v} V \cdot \dot s_v,\ (B\xi)_v \cdot
/// u^{ext}_v,\ (B\xi)_v^{xy} \cdot (B_+\xi)_v^{xy} + ((B_+\xi)_v^\theta)^2)$, from `grad`
/// $= \nabla_{s_v} V$ ($(B\xi)_v$, plus $\nabla_{s_v} F$ with adaptive gains) and `b`
/// $= (B\xi)_v$. Only the potential part enters the leaders' power: the F part of a leader's
/// motion enters $\beta_L$, which the adaptive law's w cancels.
#[inline(always)]
pub(super) fn robot_monitor_terms(
    grad: Vector3<f64>,
    b: Vector3<f64>,
    bp: Vector3<f64>,
    s_dot: Vector3<f64>,
    u_ext: Vector3<f64>,
) -> [f64; 3] {
    [
        grad.dot(&s_dot),
        b.dot(&u_ext),
        b.x * bp.x + b.y * bp.y + bp.z * bp.z,
    ]
}

/// What [`Dynamics::update_inside`] finds over a range of edges.
#[derive(Debug, Clone, Copy, Default)]
struct InsideTest {
    lost: usize,
    first: Option<usize>,
    extremes: EdgeExtremes,
}

impl InsideTest {
    /// The test of two consecutive ranges, `self` first (exact: counts and index order).
    fn join(self, later: Self) -> Self {
        Self {
            lost: self.lost + later.lost,
            first: self.first.or(later.first),
            extremes: self.extremes.join(later.extremes),
        }
    }
}

/// The state monitor's extremes over a run of edges: the smallest side distance
/// $\min_e \min_k \delta_k$ and the largest formation error
/// $\max_e \lVert p_i + L_d h_i - p_j \rVert$ (true positions).
///
/// The folds compare explicitly: NaN is skipped, and −0 is taken as +0. So the fold gives the
/// same bits in any order of the edges, and the fold over a range
/// equals the [`EdgeExtremes::join`] of the folds over its parts, for any split (the fused step
/// folds the edges in the order it tests them, the phased step in index order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EdgeExtremes {
    pub(crate) min_side_distance_m: f64,
    pub(crate) max_formation_error_m: f64,
}

impl Default for EdgeExtremes {
    /// Over no edges: +∞ and 0.
    fn default() -> Self {
        Self {
            min_side_distance_m: f64::INFINITY,
            max_formation_error_m: 0.0,
        }
    }
}

impl EdgeExtremes {
    /// Adds one edge's side distances and formation error.
    #[inline(always)]
    pub(crate) fn add(&mut self, side_m: &[f64; 3], formation_m: f64) {
        for &d in side_m {
            self.min_side_distance_m = fold_min(self.min_side_distance_m, d);
        }
        self.max_formation_error_m = fold_max(self.max_formation_error_m, formation_m);
    }

    /// The extremes of two consecutive runs, `self` first.
    pub(crate) fn join(self, later: Self) -> Self {
        Self {
            min_side_distance_m: fold_min(self.min_side_distance_m, later.min_side_distance_m),
            max_formation_error_m: fold_max(
                self.max_formation_error_m,
                later.max_formation_error_m,
            ),
        }
    }
}

/// The state monitor's observer extremes over a set of robots: the largest residual
/// $\max_i \lVert \tilde e_i \rVert = \max_i \lVert \hat p_i - \bar p_i - \hat\delta_i \rVert$
/// and the largest estimate error $\max_i \lVert p_i - \bar p_i \rVert$, from 0, folded by
/// `f64::max`. That fold ignores NaN and is commutative and associative on the other values
/// (every norm is +0 or more), so the fold over a set equals the [`ObserverExtremes::join`] of
/// the folds over its parts, in any order and for any split.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ObserverExtremes {
    pub(crate) max_e_tilde_m: f64,
    pub(crate) max_estimate_error_m: f64,
}

impl ObserverExtremes {
    /// Adds one robot's residual $\tilde e_i$ and estimate error $p_i - \bar p_i$.
    #[inline(always)]
    pub(crate) fn add(&mut self, e_tilde_m: Vector2<f64>, estimate_error_m: Vector2<f64>) {
        self.max_e_tilde_m = self.max_e_tilde_m.max(e_tilde_m.norm());
        self.max_estimate_error_m = self.max_estimate_error_m.max(estimate_error_m.norm());
    }

    /// The extremes of two sets of robots.
    pub(crate) fn join(self, other: Self) -> Self {
        Self {
            max_e_tilde_m: self.max_e_tilde_m.max(other.max_e_tilde_m),
            max_estimate_error_m: self.max_estimate_error_m.max(other.max_estimate_error_m),
        }
    }
}

/// [`EdgeExtremes`] lane by lane: lane l folds the l-th edge of every lane group it is given,
/// so the folds are independent and run in vector registers. The fold gives the same bits in
/// any order, so [`LaneExtremes::total`] is the fold over every edge given, whatever the
/// grouping; a lane that repeats an edge of its group changes nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LaneExtremes {
    min_side_distance_m: [f64; LANES],
    max_formation_error_m: [f64; LANES],
}

impl Default for LaneExtremes {
    /// Over no edges.
    fn default() -> Self {
        let none = EdgeExtremes::default();
        Self {
            min_side_distance_m: [none.min_side_distance_m; LANES],
            max_formation_error_m: [none.max_formation_error_m; LANES],
        }
    }
}

impl LaneExtremes {
    /// Adds a lane group's side distances ($\delta_k$ of lane l at `side_m[k][l]`) and
    /// formation errors.
    #[inline(always)]
    pub(crate) fn add(&mut self, side_m: &[[f64; LANES]; 3], formation_m: &[f64; LANES]) {
        for d in side_m {
            for (acc, &v) in self.min_side_distance_m.iter_mut().zip(d) {
                *acc = fold_min(*acc, v);
            }
        }
        for (acc, &v) in self.max_formation_error_m.iter_mut().zip(formation_m) {
            *acc = fold_max(*acc, v);
        }
    }

    /// The extremes of both.
    pub(crate) fn join(self, other: Self) -> Self {
        let mut out = self;
        for l in 0..LANES {
            out.min_side_distance_m[l] =
                fold_min(out.min_side_distance_m[l], other.min_side_distance_m[l]);
            out.max_formation_error_m[l] =
                fold_max(out.max_formation_error_m[l], other.max_formation_error_m[l]);
        }
        out
    }

    /// The extremes over every edge added (lanes folded pairwise, in log₂ LANES rounds).
    pub(crate) fn total(&self) -> EdgeExtremes {
        const { assert!(LANES.is_power_of_two()) };
        let (mut lo, mut hi) = (self.min_side_distance_m, self.max_formation_error_m);
        let mut width = LANES;
        while width > 1 {
            width /= 2;
            for l in 0..width {
                lo[l] = fold_min(lo[l], lo[l + width]);
                hi[l] = fold_max(hi[l], hi[l + width]);
            }
        }
        EdgeExtremes {
            min_side_distance_m: lo[0],
            max_formation_error_m: hi[0],
        }
    }
}

/// The formation error of an edge, $\lVert p_i + L_d h_i - p_j \rVert$: the distance of the head
/// from the centre of the tail's quality map (true positions), as the monitor reports it.
#[inline(always)]
pub(crate) fn formation_error_m(
    p_i: &Vector2<f64>,
    h_i: Vector2<f64>,
    p_j: &Vector2<f64>,
    lookahead_m: f64,
) -> f64 {
    (p_i + h_i * lookahead_m - p_j).norm()
}

/// `v` if it is below `acc`, else `acc` (a running minimum: NaN is skipped, and −0 is taken
/// as +0, so that the fold gives the same bits in any order of its values: `v + 0.0` is +0 for
/// ±0 and `v` otherwise).
#[inline(always)]
fn fold_min(acc: f64, v: f64) -> f64 {
    let v = v + 0.0;
    if v < acc { v } else { acc }
}

/// `v` if it is above `acc`, else `acc` (a running maximum: NaN is skipped, and −0 is taken
/// as +0, as in [`fold_min`]).
#[inline(always)]
fn fold_max(acc: f64, v: f64) -> f64 {
    let v = v + 0.0;
    if v > acc { v } else { acc }
}
