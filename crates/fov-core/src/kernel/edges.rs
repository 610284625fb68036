//! Phase 2 of an evaluation, per edge (parent module docs): the FOV mask and the edge kernel,
//! on lanes of 8 edges in absolute sensing ([`super::lanes`]) and edge by edge, from the
//! measurement, in relative sensing.

use super::*;

impl Dynamics {
    /// Phase 2: per edge, the mask (with [`Mask::Update`]) and the edge kernel.
    ///
    /// In absolute sensing on lanes of edges ([`Dynamics::edges_gradient`], and
    /// [`Dynamics::edges_hessian`] with adaptive gains); in relative sensing edge by edge, from
    /// the measurement $z_{ij}$ (which reads the true positions from `x`). $\bar V_e$ is stored
    /// only with `keep` (the monitor's V) or adaptive gains.
    pub(super) fn edges(
        &self,
        t_s: f64,
        x: &[f64],
        mask: Mask<'_>,
        keep: bool,
        ws: &mut Workspace,
    ) {
        let adaptive = self.cfg.adaptive.is_some();
        if !self.relative {
            return if adaptive {
                self.edges_hessian(x, mask, ws)
            } else {
                self.edges_gradient(x, mask, keep, ws)
            };
        }
        let m = self.graph.edge_count();
        let (hc, hs) = (&ws.hc[..], &ws.hs[..]);
        let out = (
            &mut ws.acting[..],
            &mut ws.gx[..],
            &mut ws.gy[..],
            &mut ws.gth[..],
            &mut ws.value[..],
            &mut ws.models[..],
        );
        let pp = &self.cfg.potentials;
        let margin = self.cfg.edge_margin_m;
        let k_p = self.cfg.k_p;
        type Out<'a> = (
            &'a mut [bool],
            &'a mut [f64],
            &'a mut [f64],
            &'a mut [f64],
            &'a mut [f64],
            &'a mut [EdgeModel],
        );
        // One edge: returns whether it acts, after writing its outputs.
        let par = ws.parallel && !adaptive;
        let kernel = |e: usize, k: usize, update: Option<&mut bool>, o: &mut Out<'_>| {
            let i = self.tail[e];
            let p_i = Vector2::new(x[3 * i], x[3 * i + 1]);
            let h = Vector2::new(hc[i], hs[i]);
            o.0[k] = false;
            if adaptive {
                o.5[k].active = false;
            }
            // Everything from the measurement z_ij (module docs); no measurement, no action.
            let Some(z) = self.measurement(e, t_s, x, h) else {
                if let Some(slot) = update {
                    *slot = false;
                }
                return;
            };
            if let Some(slot) = update {
                *slot = body::contains(&pp.fov, &z, margin);
                if !*slot {
                    return;
                }
            }
            // ∇_{p_i}V̄ (world frame), ∂V̄/∂θ_i, V̄ and the smallest side distance.
            let g = pp.body_gradient(&z);
            let (gp, dtheta, value) = (g.grad_p_world(h), g.dtheta(&z), g.value);
            // Inside a stage the head may cross a side: that edge then stops acting.
            if g.min_delta_m() <= 0.0 {
                return;
            }
            o.0[k] = true;
            o.1[k] = gp.x;
            o.2[k] = gp.y;
            o.3[k] = dtheta;
            if keep || adaptive {
                o.4[k] = value;
            }
            if adaptive {
                // The head as the law perceives it, in the world frame: V̄ at (p_i, θ_i, p̃_j)
                // is V̄(z), and its p_i-derivatives with p̃_j held are those of V̄(z(p_i)).
                let head = p_i + body::world_from_body(h, z);
                let hess = pp.evaluate_at_heading(&p_i, h, &head).1;
                o.5[k] = EdgeModel {
                    active: true,
                    m: -gp * k_p,
                    dm_dp: -hess.hess_pp * k_p,
                    dm_dtheta: -hess.hess_ptheta * k_p,
                    q: p_i - head,
                    vbar: value,
                };
            }
        };
        match mask {
            Mask::Update(mk) => {
                let data = (mk, out.0, out.1, out.2, out.3, out.4, out.5);
                for_chunks(par, m, data, &|start, d| {
                    let (mk, a, b, c, dd, v, md) = d;
                    let mut o = (a, b, c, dd, v, md);
                    for k in 0..mk.len() {
                        kernel(start + k, k, Some(&mut mk[k]), &mut o);
                    }
                });
            }
            Mask::Frozen(mk) => {
                for_chunks(par, m, out, &|start, mut o: Out<'_>| {
                    for k in 0..o.0.len() {
                        let e = start + k;
                        if mk[e] {
                            kernel(e, k, None, &mut o);
                        } else {
                            o.0[k] = false;
                            if adaptive {
                                o.5[k].active = false;
                            }
                        }
                    }
                });
            }
        }
    }

    /// Phase 2 without adaptive gains in absolute sensing, on [`lanes::LANES`] edges at a time
    /// ([`lanes::before_exp`], [`lanes::after_exp`]) in the chunks of [`for_chunks`]: per edge
    /// the same numbers as the per-edge kernel of [`Dynamics::edges`] (the FOV mask from the
    /// same side distances as [`crate::geometry::Fov::contains_at_heading`], then
    /// [`crate::potentials::PotentialParams::gradient_at_heading`]). Edges outside the mask are
    /// evaluated too and their results dropped.
    fn edges_gradient(&self, x: &[f64], mask: Mask<'_>, keep: bool, ws: &mut Workspace) {
        let m = self.graph.edge_count();
        let par = ws.parallel;
        let at = law_positions(self.plain(), x, &ws.px, &ws.py);
        let heads = (&ws.hc[..], &ws.hs[..]);
        let (a, gx, gy, gth, v) = (
            &mut ws.acting[..],
            &mut ws.gx[..],
            &mut ws.gy[..],
            &mut ws.gth[..],
            &mut ws.value[..],
        );
        match mask {
            Mask::Update(mk) => for_chunks(par, m, (mk, a, gx, gy, gth, v), &|start, d| {
                let (mk, a, gx, gy, gth, v) = d;
                let o = (a, gx, gy, gth, v);
                self.gradient_chunk(&at, heads, start, Mask::Update(mk), keep, o);
            }),
            Mask::Frozen(mk) => for_chunks(par, m, (a, gx, gy, gth, v), &|start, o| {
                self.gradient_chunk(&at, heads, start, Mask::Frozen(mk), keep, o);
            }),
        }
    }

    /// [`Dynamics::edges_gradient`] for the edges `start..start + o.0.len()`: the mask computed
    /// into [`Mask::Update`]'s slice (this chunk's entries) or read from [`Mask::Frozen`]'s (the
    /// whole mask); `at` gives the position the law reads ([`law_positions`]), `heads` the
    /// (cos, sin) of every robot.
    #[allow(clippy::type_complexity)]
    #[inline(always)]
    fn gradient_chunk(
        &self,
        at: &impl Fn(usize) -> Vector2<f64>,
        heads: (&[f64], &[f64]),
        start: usize,
        mut mask: Mask<'_>,
        keep: bool,
        o: (&mut [bool], &mut [f64], &mut [f64], &mut [f64], &mut [f64]),
    ) {
        let (acting, gx, gy, gth, value) = o;
        let pp = &self.cfg.potentials;
        let margin = self.cfg.edge_margin_m;
        let len = acting.len();
        let mut s0 = 0;
        while s0 < len {
            let ne = lanes::LANES.min(len - s0);
            let lin = self.lane_input(start + s0, ne, at, heads);
            let pre = lanes::before_exp(pp, &lin);
            let g = lanes::exp_lanes(self.cfg.kernel, &pre.arg);
            let gr = lanes::after_exp(pp, &lin, &pre, &g);
            for l in 0..ne {
                let k = s0 + l;
                acting[k] = false;
                let d = [pre.d[0][l], pre.d[1][l], pre.d[2][l]];
                let seen = mask_at(&mut mask, start, k, &d, margin);
                // Inside a stage the head may cross a side: that edge then stops acting.
                if !seen || gr.min_delta[l] <= 0.0 {
                    continue;
                }
                acting[k] = true;
                gx[k] = gr.gx[l];
                gy[k] = gr.gy[l];
                gth[k] = gr.gth[l];
                if keep {
                    value[k] = gr.value[l];
                }
            }
            s0 += ne;
        }
    }

    /// Phase 2 with adaptive gains in absolute sensing, on [`lanes::LANES`] edges at a time
    /// ([`lanes::hessian`]): per edge the same numbers as the per-edge kernel of
    /// [`Dynamics::edges`] (the FOV mask from the same side distances as
    /// [`crate::geometry::Fov::contains_at_heading`], then
    /// [`crate::potentials::PotentialParams::evaluate_at_heading`] and the edge model).
    /// Edges outside the mask are evaluated too and their results dropped. Sequential, as the
    /// adaptive law is.
    fn edges_hessian(&self, x: &[f64], mut mask: Mask<'_>, ws: &mut Workspace) {
        let m = self.graph.edge_count();
        let pp = &self.cfg.potentials;
        let margin = self.cfg.edge_margin_m;
        let k_p = self.cfg.k_p;
        let pos = law_positions(self.plain(), x, &ws.px, &ws.py);
        let heads = (&ws.hc[..], &ws.hs[..]);
        let mut s0 = 0;
        while s0 < m {
            let ne = lanes::LANES.min(m - s0);
            let k = lanes::hessian(pp, &self.lane_input(s0, ne, &pos, heads));
            for l in 0..ne {
                let e = s0 + l;
                ws.acting[e] = false;
                ws.models[e].active = false;
                let d = [k.d[0][l], k.d[1][l], k.d[2][l]];
                let seen = mask_at(&mut mask, 0, e, &d, margin);
                // Inside a stage the head may cross a side: that edge then stops acting.
                if !seen || k.min_delta[l] <= 0.0 {
                    continue;
                }
                let (i, j) = (self.tail[e], self.head[e]);
                let gp = Vector2::new(k.gx[l], k.gy[l]);
                ws.acting[e] = true;
                ws.gx[e] = gp.x;
                ws.gy[e] = gp.y;
                ws.gth[e] = k.gth[l];
                ws.value[e] = k.value[l];
                ws.models[e] = EdgeModel {
                    active: true,
                    m: -gp * k_p,
                    dm_dp: -k.hess_pp[l] * k_p,
                    dm_dtheta: -k.hess_ptheta[l] * k_p,
                    q: pos(i) - pos(j),
                    vbar: k.value[l],
                };
            }
            s0 += ne;
        }
    }

    /// The lane input of the edges `first..first + ne` (`ne` ≥ 1): the tail's heading and
    /// $r = p_j - p_i$ from the positions `at` gives; the lanes beyond `ne` repeat the last
    /// edge, and the caller drops their results.
    #[inline(always)]
    fn lane_input(
        &self,
        first: usize,
        ne: usize,
        at: &impl Fn(usize) -> Vector2<f64>,
        heads: (&[f64], &[f64]),
    ) -> lanes::LaneInput {
        let mut lin = lanes::LaneInput::default();
        for l in 0..lanes::LANES {
            let e = first + l.min(ne - 1);
            let (i, j) = (self.tail[e], self.head[e]);
            let r = at(j) - at(i);
            lin.hx[l] = heads.0[i];
            lin.hy[l] = heads.1[i];
            lin.rx[l] = r.x;
            lin.ry[l] = r.y;
        }
        lin
    }
}

/// The position of robot v that the law reads: the true one from `x` when `plain`
/// ([`Dynamics`]'s `plain`), else the law positions `(px, py)` of phase 1.
#[inline(always)]
pub(super) fn law_positions<'a>(
    plain: bool,
    x: &'a [f64],
    px: &'a [f64],
    py: &'a [f64],
) -> impl Fn(usize) -> Vector2<f64> + Copy + Sync + 'a {
    move |v| {
        if plain {
            Vector2::new(x[3 * v], x[3 * v + 1])
        } else {
            Vector2::new(px[v], py[v])
        }
    }
}

/// Whether the edge at `k` of a part starting at edge `start` acts by the mask: with
/// [`Mask::Update`] (the part's entries) the FOV test of its side distances `d`, written there;
/// with [`Mask::Frozen`] (the whole mask) the given entry.
#[inline(always)]
fn mask_at(mask: &mut Mask<'_>, start: usize, k: usize, d: &[f64; 3], margin_m: f64) -> bool {
    match mask {
        Mask::Frozen(mk) => mk[start + k],
        Mask::Update(up) => {
            up[k] = inside_by_margin(d, margin_m);
            up[k]
        }
    }
}
