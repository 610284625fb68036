//! Phase 3 of an evaluation ([`Dynamics::rhs`]): the gather of the edge gradients into the
//! robots through the CSR adjacency, in the fixed order of the module docs, then each robot's
//! input, leader input, faults and observer; when it keeps the monitor's intermediates, also
//! the state monitor's observer extremes ([`ObserverExtremes`]).

use super::law::{GatherView, ObserverRates, applied_velocity_with, observer_rates};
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
    /// Phase 3 for the robots `start..start + len` of the chunk: [`Dynamics::nodes_as`]
    /// compiled for `keep` and for whether there is an observer, so that neither is tested
    /// per robot. Returns the chunk's observer extremes with `keep` and an observer (else the
    /// extremes over no robot).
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
    ) -> ObserverExtremes {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && !generic_only() {
            // SAFETY: the processor has AVX2 (checked just above), the one requirement of
            // calling a `target_feature` function; the function itself is safe code.
            #[allow(unsafe_code)]
            return unsafe { self.nodes_avx2(t_s, x, prev_pose, gains, ws, keep, start, d) };
        }
        self.nodes_any(t_s, x, prev_pose, gains, ws, keep, start, d)
    }

    /// [`Dynamics::nodes`] compiled for AVX2, as the fused pass is: no multiplication and
    /// addition is contracted, every operation is IEEE-exact, so the numbers are those of the
    /// generic build bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    fn nodes_avx2(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        gains: Option<&[f64]>,
        ws: &Workspace,
        keep: bool,
        start: usize,
        d: NodeOut<'_>,
    ) -> ObserverExtremes {
        self.nodes_any(t_s, x, prev_pose, gains, ws, keep, start, d)
    }

    /// [`Dynamics::nodes`] for any processor.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn nodes_any(
        &self,
        t_s: f64,
        x: &[f64],
        prev_pose: &[f64],
        gains: Option<&[f64]>,
        ws: &Workspace,
        keep: bool,
        start: usize,
        d: NodeOut<'_>,
    ) -> ObserverExtremes {
        match (keep, self.observer_runs()) {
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
    ) -> ObserverExtremes {
        let (node_b, node_bp, s_dot, u_ext_out, pose_out, pbar_out, dhat_out) = d;
        let cfg = &self.cfg;
        let lay = self.layout;
        let g = &self.graph;
        let len = node_b.len();
        let robots = start..start + len;
        // Every per-robot slice cut to the chunk's `len` robots (and every per-edge one to the
        // edge count), so that the loop's indices need no bounds checks.
        let (poses, _) = x[..3 * lay.n].as_chunks::<3>();
        let poses = &poses[robots.clone()];
        let (pose_out, _) = pose_out.0.as_chunks_mut::<3>();
        let pose_out = &mut pose_out[..len];
        let leader_of = &self.leader_of[robots.clone()];
        let gather_ranges = &self.gather_ranges[robots.clone()];
        let (actuator, sensor) = (
            self.actuator.chunk(start, len),
            self.sensor.chunk(start, len),
        );
        let (hc, hs) = (&ws.hc[robots.clone()], &ws.hs[robots]);
        let (node_b, node_bp, s_dot, u_ext_out) = if KEEP {
            (
                &mut node_b[..len],
                &mut node_bp[..len],
                &mut s_dot[..len],
                &mut u_ext_out[..len],
            )
        } else {
            (&mut [][..], &mut [][..], &mut [][..], &mut [][..])
        };
        // The observer's state (p̄, δ̂) of the chunk's robots and their rates.
        let mut obs_parts = None;
        if OBSERVER && let (Some(obs), Some(o)) = (&cfg.observer, lay.observer) {
            let n = lay.n;
            let (p_bar, _) = x[o..o + 2 * n].as_chunks::<2>();
            let (d_hat, _) = x[o + 2 * n..o + 4 * n].as_chunks::<2>();
            let (pbar_out, _) = pbar_out.0.as_chunks_mut::<2>();
            let (dhat_out, _) = dhat_out.0.as_chunks_mut::<2>();
            obs_parts = Some((
                obs,
                &p_bar[start..start + len],
                &d_hat[start..start + len],
                &mut pbar_out[..len],
                &mut dhat_out[..len],
            ));
        }
        let edges = GatherView::cut(&ws.acting, &ws.terms.view(), gains);
        let mut extremes = ObserverExtremes::default();
        for k in 0..len {
            let i = start + k;
            // Gather in the sorted edge order (module docs): (B ξ) too only with `KEEP`.
            let (b, bp) = self.gather_view::<KEEP>(&edges, gather_ranges[k]);
            if KEEP {
                node_b[k] = b;
                node_bp[k] = bp;
            }

            // Commanded input: ū_i (translation), ω_i.
            let heading = || Vector2::new(hc[k], hs[k]);
            let leader = self.leader_input(leader_of[k], t_s, heading);
            let mut u = self.commanded_input(bp, leader);
            if leader.is_some() {
                let ins = g.in_edges(i);
                match cfg.compat.leader_feedforward {
                    LeaderFeedforward::Off => {}
                    LeaderFeedforward::InEdgeDescent => {
                        for &e in ins {
                            if ws.acting[e] {
                                u.x += ws.terms.gx[e];
                                u.y += ws.terms.gy[e];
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
            if KEEP {
                u_ext_out[k] = leader.unwrap_or_else(Vector3::zeros);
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
            let mut p_dot = applied_velocity_with(&u, actuator.total_from(&ws.fault_v, k));
            let mut law_rate = p_dot;
            if OBSERVER && let Some((obs, p_bar, d_hat, pbar_out, dhat_out)) = &mut obs_parts {
                let [px, py, _] = poses[k];
                let p_hat = Vector2::new(px, py) + sensor.total_from(&ws.fault_v, k);
                let ObserverRates {
                    e_tilde,
                    w,
                    p_bar_dot,
                    d_hat_dot,
                } = observer_rates(obs, &u, p_hat, p_bar[k].into(), d_hat[k].into());
                if KEEP {
                    // The state monitor's terms (`swarm::state_monitor`), from the same numbers.
                    extremes.add(e_tilde, Vector2::new(px, py) - Vector2::from(p_bar[k]));
                }
                if obs.drive_with_w {
                    p_dot += w;
                }
                pbar_out[k] = [p_bar_dot.x, p_bar_dot.y];
                dhat_out[k] = [d_hat_dot.x, d_hat_dot.y];
                // The law reads p̄ with absolute sensing; with relative sensing it reads the
                // true relative positions, whose rate is the applied velocity.
                if !self.relative {
                    law_rate = p_bar_dot;
                }
            }
            pose_out[k] = [p_dot.x, p_dot.y, u.z];
            if KEEP {
                s_dot[k] = Vector3::new(law_rate.x, law_rate.y, u.z);
            }
        }
        extremes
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
