//! Phase 3 of an evaluation ([`Dynamics::rhs`]): the gather of the edge gradients into the
//! robots through the CSR adjacency, in the fixed order of the module docs, then each robot's
//! input, leader input, faults and observer.

use super::*;

/// The per-robot outputs of phase 3 for one chunk: (B ξ), (B₊ ξ), ṡ, u_ext, and the pose,
/// p̄ and δ̂ parts of the derivative.
pub(super) type NodeOut<'a> = (
    &'a mut [Vector3<f64>],
    &'a mut [Vector3<f64>],
    &'a mut [Vector3<f64>],
    &'a mut [Vector3<f64>],
    Strided<'a, 3>,
    Strided<'a, 2>,
    Strided<'a, 2>,
);

impl Dynamics {
    /// The k-weighted tail gradient $\xi_e = k_e (\partial_x \bar V_e, \partial_y \bar V_e, \partial_\theta \bar V_e)$.
    #[inline]
    fn xi(&self, ws: &Workspace, gains: Option<&[f64]>, e: usize) -> Vector3<f64> {
        let k = gains.map_or(1.0, |g| g[e]);
        Vector3::new(ws.gx[e], ws.gy[e], ws.gth[e]) * k
    }

    /// Phase 3 for the robots `start..start + len` of the chunk: [`Dynamics::nodes_as`]
    /// compiled for `keep` and for whether there is an observer, so that neither is tested
    /// per robot.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn nodes(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        gains: Option<&[f64]>,
        ws: &Workspace,
        keep: bool,
        start: usize,
        d: NodeOut<'_>,
    ) {
        let observer = self.cfg.observer.is_some() && self.layout.observer.is_some();
        match (keep, observer) {
            (true, true) => self.nodes_as::<true, true>(t_s, x, prev_pose, gains, ws, start, d),
            (true, false) => self.nodes_as::<true, false>(t_s, x, prev_pose, gains, ws, start, d),
            (false, true) => self.nodes_as::<false, true>(t_s, x, prev_pose, gains, ws, start, d),
            (false, false) => self.nodes_as::<false, false>(t_s, x, prev_pose, gains, ws, start, d),
        }
    }

    /// [`Dynamics::nodes`] with `KEEP` = `keep` and `OBSERVER` = whether the observer runs.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn nodes_as<const KEEP: bool, const OBSERVER: bool>(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        gains: Option<&[f64]>,
        ws: &Workspace,
        start: usize,
        d: NodeOut<'_>,
    ) {
        let keep = KEEP;
        let (node_b, node_bp, s_dot, u_ext_out, pose_out, pbar_out, dhat_out) = d;
        let (pose_out, pbar_out, dhat_out) = (pose_out.0, pbar_out.0, dhat_out.0);
        let cfg = &self.cfg;
        let lay = self.layout;
        let g = &self.graph;
        for k in 0..node_b.len() {
            let i = start + k;
            // Gather in the sorted edge order (module docs).
            let mut b = Vector3::zeros();
            let mut bp = Vector3::zeros();
            let out_e = g.out_edges(i);
            let ins = g.in_edges(i);
            if keep {
                let split = self.in_before_out[i];
                for &e in &ins[..split] {
                    if ws.acting[e] {
                        let xi = self.xi(ws, gains, e);
                        b -= Vector3::new(xi.x, xi.y, 0.0);
                    }
                }
                for e in out_e {
                    if ws.acting[e] {
                        let xi = self.xi(ws, gains, e);
                        bp += xi;
                        b += xi;
                    }
                }
                for &e in &ins[split..] {
                    if ws.acting[e] {
                        let xi = self.xi(ws, gains, e);
                        b -= Vector3::new(xi.x, xi.y, 0.0);
                    }
                }
            } else {
                for e in out_e {
                    if ws.acting[e] {
                        bp += self.xi(ws, gains, e);
                    }
                }
            }
            if keep {
                node_b[k] = b;
                node_bp[k] = bp;
            }

            // Commanded input: ū_i (translation), ω_i.
            let mut u = Vector3::new(-cfg.k_p * bp.x, -cfg.k_p * bp.y, -cfg.k_theta * bp.z);
            let mut u_ext = Vector3::zeros();
            if let Some(l) = self.leader_of[i] {
                u_ext = cfg.leaders[l]
                    .motion
                    .input_at_heading(t_s, Vector2::new(ws.hc[i], ws.hs[i]));
                u += u_ext;
                match cfg.compat.leader_feedforward {
                    LeaderFeedforward::Off => {}
                    LeaderFeedforward::InEdgeDescent => {
                        for &e in ins {
                            if ws.acting[e] {
                                u.x += ws.gx[e];
                                u.y += ws.gy[e];
                            }
                        }
                    }
                    LeaderFeedforward::MatlabCumulative => {
                        for &e in ins {
                            u.x -= ws.ff_c[e].x;
                            u.y -= ws.ff_c[e].y;
                        }
                    }
                }
            }
            if keep {
                u_ext_out[k] = u_ext;
            }
            if let Some(r) = cfg.compat.spring_rest_length_m {
                let pi = self.spring_pos(prev_pose, x, i);
                for j in 0..lay.n {
                    if j != i {
                        let s = pi - self.spring_pos(prev_pose, x, j);
                        let dist = s.norm();
                        let f = s * (1.0 / dist - r / (dist * dist));
                        u.x -= f.x;
                        u.y -= f.y;
                    }
                }
            }
            // Applied velocity: commanded + actuator fault (+ W under reading (a)).
            let mut p_dot = Vector2::new(u.x, u.y) + self.actuator.total_from(&ws.fault_v, i);
            let mut law_rate = p_dot;
            if OBSERVER && let (Some(obs), Some(o)) = (&cfg.observer, lay.observer) {
                let p = lay.pos(x, i);
                let p_hat = p + self.sensor.total_from(&ws.fault_v, i);
                let p_bar = Vector2::new(x[o + 2 * i], x[o + 2 * i + 1]);
                let dd = o + 2 * lay.n;
                let d_hat = Vector2::new(x[dd + 2 * i], x[dd + 2 * i + 1]);
                let e_tilde = p_hat - p_bar - d_hat;
                let w = (obs.f1 + obs.f2) * e_tilde;
                if obs.drive_with_w {
                    p_dot += w;
                }
                let p_bar_dot = Vector2::new(u.x, u.y) + w;
                let d_hat_dot = -(obs.f1 * e_tilde);
                pbar_out[2 * k] = p_bar_dot.x;
                pbar_out[2 * k + 1] = p_bar_dot.y;
                dhat_out[2 * k] = d_hat_dot.x;
                dhat_out[2 * k + 1] = d_hat_dot.y;
                // The law reads p̄ with absolute sensing; with relative sensing it reads the
                // true relative positions, whose rate is the applied velocity.
                if !self.relative {
                    law_rate = p_bar_dot;
                }
            }
            pose_out[3 * k] = p_dot.x;
            pose_out[3 * k + 1] = p_dot.y;
            pose_out[3 * k + 2] = u.z;
            if keep {
                s_dot[k] = Vector3::new(law_rate.x, law_rate.y, u.z);
            }
        }
    }

    #[inline]
    fn spring_pos(&self, prev: &[f64], x: &[f64], i: usize) -> Vector2<f64> {
        if self.cfg.compat.lagged_mask_and_spring {
            Vector2::new(prev[3 * i], prev[3 * i + 1])
        } else {
            self.layout.pos(x, i)
        }
    }
}
