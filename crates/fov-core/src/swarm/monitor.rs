//! The Lyapunov monitor of the swarm: [`Monitor`], the values it reports, and the functions
//! that fill the fields depending on the state only ([`state_monitor`]) and both parts after
//! the first stage of a step ([`both_monitors`]); the vector-field part is
//! [`Dynamics::monitor`].

use crate::kernel::{Dynamics, Workspace};
use nalgebra::Vector2;

/// Values of the Lyapunov monitor at the start of the last step (analytic, not differenced).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Monitor {
    /// Time (s).
    pub t_s: f64,
    /// V = Σ_e k_e V̄_e (+ F with adaptation), over the edges acting.
    pub v: f64,
    /// V̇ = ∇_s V·ṡ (+ ∇_k V·k̇).
    pub v_dot: f64,
    /// Power injected by the leaders' exogenous inputs, Σ_L ∇_{s_L} V̂·u_L with V̂ = Σ_e k_e V̄_e.
    ///
    /// With adaptation, the F part ∇_{s_L}F·ṡ_L is the leader's β_L, which the cancellation term
    /// w compensates; it is therefore not counted as injected.
    pub p_ext: f64,
    /// ξᵀ sym(L̄) ξ with ξ_e = k_e ∇_{s_tail} V̄_e.
    pub dissipation: f64,
    /// F (adaptive only).
    pub cost_f: f64,
    /// Reducible part of F.
    pub cost_f_reducible: f64,
    /// Σ_e (α_e w_e − c_e).
    pub cancellation_residual: f64,
    /// Edges whose w was clamped.
    pub w_clamped: usize,
    /// Σ_e |c_e|: the scale against which the cancellation residual is judged.
    pub cancellation_scale: f64,
    /// ‖∇_k F‖² over the edges acting (adaptive only).
    pub grad_k_f_sq: f64,
    /// Smallest side distance over desired edges (true positions).
    pub min_side_distance_m: f64,
    /// max_i ‖ẽ_i‖.
    pub max_e_tilde_m: f64,
    /// max_i ‖p_i − p̄_i‖.
    pub max_estimate_error_m: f64,
    /// Formation error: the largest distance of a desired head from the centre of its tail's
    /// quality map, $\max_{(i,j)} \lVert p_i + L_d h(\theta_i) - p_j \rVert$ (true positions).
    pub max_formation_error_m: f64,
}

impl Monitor {
    /// Whether the adaptive law's cancellation Σ_e α_e w_e = Σ_e c_e held at this step, to
    /// 1e-9·(1 + Σ_e |c_e|). Always true without adaptation.
    pub fn cancellation_exact(&self) -> bool {
        self.cancellation_residual.abs() <= 1e-9 * (1.0 + self.cancellation_scale)
    }
}

/// [`Dynamics::monitor`] and [`state_monitor`] after the first stage of a step. On a parallel
/// step the two run side by side on the pool; each is the same sequential code either way, so
/// every field is the same bit for bit on any number of threads.
pub(super) fn both_monitors(
    d: &Dynamics,
    t_s: f64,
    x: &[f64],
    k1: &[f64],
    ws: &Workspace,
    mon: &mut Monitor,
) {
    if ws.parallel() {
        let mut state = *mon;
        rayon::join(
            || d.monitor(t_s, x, k1, ws, mon),
            || state_monitor(d, x, ws, &mut state),
        );
        mon.min_side_distance_m = state.min_side_distance_m;
        mon.max_formation_error_m = state.max_formation_error_m;
        mon.max_e_tilde_m = state.max_e_tilde_m;
        mon.max_estimate_error_m = state.max_estimate_error_m;
    } else {
        d.monitor(t_s, x, k1, ws, mon);
        state_monitor(d, x, ws, mon);
    }
}

/// The monitor fields that depend on the state only: the smallest side distance over the
/// desired edges (true positions) and the observer's largest residual and estimate error.
///
/// `ws` holds the headings of `x` and the fault values at its time: the first stage of the step
/// has just been evaluated.
pub(crate) fn state_monitor(d: &Dynamics, x: &[f64], ws: &Workspace, mon: &mut Monitor) {
    let fov = &d.cfg.potentials.fov;
    let lay = d.layout;
    let ld = d.cfg.potentials.lookahead_m;
    let mut min_d = f64::INFINITY;
    let mut form = 0.0f64;
    for edge in d.graph.edges() {
        let (p_i, p_j) = (lay.pos(x, edge.tail), lay.pos(x, edge.head));
        let h = ws.heading(edge.tail);
        let dist = fov.side_distances_at_heading(&p_i, h, &p_j);
        min_d = min_d.min(dist[0]).min(dist[1]).min(dist[2]);
        form = form.max((p_i + h * ld - p_j).norm());
    }
    mon.min_side_distance_m = min_d;
    mon.max_formation_error_m = form;
    let (mut et, mut ee) = (0.0f64, 0.0f64);
    if lay.observer.is_some() {
        for i in 0..lay.n {
            let measured = lay.pos(x, i) + d.sensor_total_of_stage(i, ws);
            let p_bar = lay.p_bar(x, i).unwrap_or(measured);
            let d_hat = lay.delta_hat(x, i).unwrap_or_else(Vector2::zeros);
            et = et.max((measured - p_bar - d_hat).norm());
            ee = ee.max((lay.pos(x, i) - p_bar).norm());
        }
    }
    mon.max_e_tilde_m = et;
    mon.max_estimate_error_m = ee;
}
