//! Phase 2 of an evaluation, per edge (parent module docs): the FOV mask and the edge kernel,
//! on lanes of 8 edges ([`super::lanes`]): from the positions in absolute sensing, from the
//! measurement in relative sensing ([`Dynamics::relative_range`]; [`Dynamics::relative_edge`]
//! is the same kernel for one edge, for the split by robot).

use super::law::{edge_acts, edge_model};
use super::*;
use nalgebra::Matrix2;

/// Phase 2's outputs in relative sensing for a range of edges: acting flags, edge terms and
/// edge models (adaptive gains), indexed from the range's start.
type RelativeOut<'a> = (
    &'a mut [bool],
    EdgeTerms<&'a mut [f64]>,
    &'a mut [EdgeModel],
);

impl Dynamics {
    /// Phase 2: per edge, the mask (with [`Mask::Update`]) and the edge kernel.
    ///
    /// On lanes of edges: in absolute sensing [`Dynamics::edges_gradient`], and
    /// [`Dynamics::edges_hessian`] with adaptive gains; in relative sensing
    /// [`Dynamics::relative_range`], from the measurement $z_{ij}$ (which reads the true
    /// positions from `x`). $\bar V_e$ is stored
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
        // The camera faults' offsets at this stage's time, once for every edge.
        self.camera_offsets(t_s, ws);
        let Workspace {
            camera_v,
            hc,
            hs,
            acting,
            terms,
            models,
            hessian_lanes,
            parallel,
            ..
        } = ws;
        let offsets = Some(&camera_v[..]);
        let heads = (&hc[..], &hs[..]);
        let mut out = (&mut acting[..], terms.view_mut(), &mut models[..]);
        if adaptive {
            // On one thread, with the lanes' Hessian buffers of the workspace.
            let scratch = Some(hessian_lanes);
            self.relative_range(t_s, x, heads, offsets, 0, mask, keep, &mut out, scratch);
            return;
        }
        match mask {
            Mask::Update(mk) => {
                let data = (mk, out.0, out.1, out.2);
                for_chunks(*parallel, m, data, &|start, (mk, a, t, md)| {
                    let mask = Mask::Update(mk);
                    let mut o = (a, t, md);
                    self.relative_range(t_s, x, heads, offsets, start, mask, keep, &mut o, None);
                });
            }
            Mask::Frozen(mk) => {
                for_chunks(*parallel, m, out, &|start, mut o: RelativeOut<'_>| {
                    let mask = Mask::Frozen(mk);
                    self.relative_range(t_s, x, heads, offsets, start, mask, keep, &mut o, None);
                });
            }
        }
    }

    /// Phase 2 in relative sensing for the edges `start..start + o.0.len()`, on lane groups of
    /// [`lanes::LANES`] edges: per edge the numbers of [`Dynamics::relative_edge`] (its
    /// measurement, the mask computed into [`Mask::Update`]'s slice of this range or read from
    /// [`Mask::Frozen`]'s whole one,
    /// [`body_gradient`](crate::potentials::PotentialParams::body_gradient) split around the
    /// exponential, and with adaptive gains the Hessian blocks of
    /// [`evaluate_at_heading`](crate::potentials::PotentialParams::evaluate_at_heading) by
    /// [`lanes::hessian`]), with the exponentials of a group at once. Lanes without a measurement
    /// repeat one that has it and are dropped. `scratch`: the Hessian lanes' buffers (adaptive
    /// gains only).
    #[allow(clippy::too_many_arguments)]
    fn relative_range(
        &self,
        t_s: f64,
        x: &[f64],
        heads: (&[f64], &[f64]),
        offsets: Option<&[Vector2<f64>]>,
        start: usize,
        mask: Mask<'_>,
        keep: bool,
        o: &mut RelativeOut<'_>,
        scratch: Option<&mut lanes::HessianLanes>,
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && !generic_only() {
            // SAFETY: the processor has AVX2 (checked just above), the one requirement of
            // calling a `target_feature` function; the function itself is safe code.
            #[allow(unsafe_code)]
            return unsafe {
                self.relative_range_avx2(t_s, x, heads, offsets, start, mask, keep, o, scratch)
            };
        }
        self.relative_range_any(t_s, x, heads, offsets, start, mask, keep, o, scratch)
    }

    /// [`Dynamics::relative_range`] compiled for AVX2, as the fused pass is: the same numbers.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    fn relative_range_avx2(
        &self,
        t_s: f64,
        x: &[f64],
        heads: (&[f64], &[f64]),
        offsets: Option<&[Vector2<f64>]>,
        start: usize,
        mask: Mask<'_>,
        keep: bool,
        o: &mut RelativeOut<'_>,
        scratch: Option<&mut lanes::HessianLanes>,
    ) {
        self.relative_range_any(t_s, x, heads, offsets, start, mask, keep, o, scratch)
    }

    /// [`Dynamics::relative_range`] for any processor.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn relative_range_any(
        &self,
        t_s: f64,
        x: &[f64],
        heads: (&[f64], &[f64]),
        offsets: Option<&[Vector2<f64>]>,
        start: usize,
        mut mask: Mask<'_>,
        keep: bool,
        o: &mut RelativeOut<'_>,
        mut scratch: Option<&mut lanes::HessianLanes>,
    ) {
        use lanes::LANES;
        let pp = &self.cfg.potentials;
        let adaptive = self.cfg.adaptive.is_some();
        let len = o.0.len();
        let mut s0 = 0;
        while s0 < len {
            let ne = LANES.min(len - s0);
            let mut z = [Vector2::zeros(); LANES];
            let mut p_i = [Vector2::zeros(); LANES];
            let mut h = [Vector2::zeros(); LANES];
            let mut seen = [false; LANES];
            let mut first = None;
            for l in 0..ne {
                let k = s0 + l;
                let e = start + k;
                o.0[k] = false;
                if adaptive {
                    o.2[k].active = false;
                }
                if let Mask::Frozen(mk) = mask
                    && !mk[e]
                {
                    continue;
                }
                let i = self.tail[e];
                let hi = Vector2::new(heads.0[i], heads.1[i]);
                let zi = self.law_measurement(e, t_s, x, hi, offsets);
                let update = match &mut mask {
                    Mask::Update(mk) => Some(&mut mk[k]),
                    Mask::Frozen(_) => None,
                };
                let Some(zi) = self.relative_seen(zi, update) else {
                    continue;
                };
                (z[l], p_i[l], h[l], seen[l]) =
                    (zi, Vector2::new(x[3 * i], x[3 * i + 1]), hi, true);
                first.get_or_insert(l);
            }
            let Some(f) = first else {
                s0 += ne;
                continue;
            };
            for l in 0..LANES {
                if !seen[l] {
                    (z[l], p_i[l], h[l]) = (z[f], p_i[f], h[f]);
                }
            }
            // ∇_z V̄ and V̄ of every lane, the exponentials at once.
            let mut pre = [body::BodyBeforeExp::default(); LANES];
            let mut arg = [0.0; LANES];
            for l in 0..LANES {
                pre[l] = pp.body_gradient_before_exp(&z[l]);
                arg[l] = pre[l].exp_arg;
            }
            let g = crate::libm_lanes::exp_lanes(&arg, LANES);
            // The head as the law perceives it, in the world frame: V̄ at (p_i, θ_i, p̃_j) is
            // V̄(z), and its p_i-derivatives with p̃_j held are those of V̄(z(p_i)).
            let mut head = [Vector2::zeros(); LANES];
            let hess = match scratch.as_deref_mut() {
                Some(s) if adaptive => {
                    let mut lin = lanes::LaneInput::default();
                    for l in 0..LANES {
                        head[l] = p_i[l] + body::world_from_body(h[l], z[l]);
                        (lin.hx[l], lin.hy[l]) = (h[l].x, h[l].y);
                        lin.rx[l] = head[l].x - p_i[l].x;
                        lin.ry[l] = head[l].y - p_i[l].y;
                    }
                    Some(lanes::hessian(pp, &lin, LANES, s))
                }
                _ => None,
            };
            for l in 0..ne {
                if seen[l] {
                    let bg = pp.body_gradient_after_exp(&pre[l], g[l]);
                    self.relative_outputs(&bg, z[l], h[l], s0 + l, keep, o, || {
                        let hs = hess.expect("adaptive gains come with the Hessian lanes");
                        (hs.hess_pp[l], hs.hess_ptheta[l], p_i[l] - head[l])
                    });
                }
            }
            s0 += ne;
        }
    }

    /// One edge of phase 2 in relative sensing, from what its law reads, `z` (the measurement
    /// $z_{ij}$ or its substitute; `None`: no neighbour there), the tail's position `p_i` (read
    /// by the adaptive gains' Hessian blocks) and unit heading `h`: writes entry `k` of `o`
    /// (acting flag, edge terms, and with adaptive gains the edge model) and, with `update`, the
    /// mask's entry ($z$ inside the FOV by the margin).
    #[inline(always)]
    pub(super) fn relative_edge(
        &self,
        z: Option<Vector2<f64>>,
        p_i: Vector2<f64>,
        h: Vector2<f64>,
        k: usize,
        update: Option<&mut bool>,
        keep: bool,
        o: &mut RelativeOut<'_>,
    ) {
        o.0[k] = false;
        if self.cfg.adaptive.is_some() {
            o.2[k].active = false;
        }
        let Some(z) = self.relative_seen(z, update) else {
            return;
        };
        let bg = self.cfg.potentials.body_gradient(&z);
        self.relative_outputs(&bg, z, h, k, keep, o, || {
            // The head as the law perceives it, in the world frame: V̄ at (p_i, θ_i, p̃_j)
            // is V̄(z), and its p_i-derivatives with p̃_j held are those of V̄(z(p_i)).
            let head = p_i + body::world_from_body(h, z);
            let hess = self.cfg.potentials.evaluate_at_heading(&p_i, h, &head).1;
            (hess.hess_pp, hess.hess_ptheta, p_i - head)
        });
    }

    /// The measurement an edge's law acts on in relative sensing: everything comes from $z_{ij}$
    /// (module docs), so no measurement, no action; with `update`, also $z$ inside the FOV by the
    /// margin, written to the mask's entry.
    #[inline(always)]
    fn relative_seen(
        &self,
        z: Option<Vector2<f64>>,
        update: Option<&mut bool>,
    ) -> Option<Vector2<f64>> {
        let Some(slot) = update else {
            return z;
        };
        let fov = &self.cfg.potentials.fov;
        *slot = z.is_some_and(|z| body::contains(fov, &z, self.cfg.edge_margin_m));
        if *slot { z } else { None }
    }

    /// Entry `k` of `o` in relative sensing from the edge's body-frame gradient `bg` at the
    /// measurement `z` and the tail's heading `h`: $\nabla_{p_i}\bar V$ (world frame),
    /// $\partial\bar V/\partial\theta_i$ and $\bar V$ when the edge acts, and with adaptive gains
    /// the edge model from `hessian()` $= (\nabla^2_{p_i p_i}\bar V,\ \partial_\theta
    /// \nabla_{p_i}\bar V,\ p_i - \tilde p_j)$ at the perceived head $\tilde p_j$.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn relative_outputs(
        &self,
        bg: &body::BodyGradient,
        z: Vector2<f64>,
        h: Vector2<f64>,
        k: usize,
        keep: bool,
        o: &mut RelativeOut<'_>,
        hessian: impl FnOnce() -> (Matrix2<f64>, Vector2<f64>, Vector2<f64>),
    ) {
        let adaptive = self.cfg.adaptive.is_some();
        let (gp, dtheta, value) = (bg.grad_p_world(h), bg.dtheta(&z), bg.value);
        // Inside a stage the head may cross a side: that edge then stops acting.
        if !edge_acts(true, bg.min_delta_m()) {
            return;
        }
        o.0[k] = true;
        o.1.set(k, Vector3::new(gp.x, gp.y, dtheta), value, keep || adaptive);
        if adaptive {
            let (hess_pp, hess_ptheta, tail_minus_head) = hessian();
            o.2[k] = edge_model(
                self.cfg.k_p,
                gp,
                hess_pp,
                hess_ptheta,
                tail_minus_head,
                value,
            );
        }
    }

    /// Phase 2 without adaptive gains in absolute sensing, on [`lanes::LANES`] edges at a time
    /// ([`lanes::gradient`]) in the chunks of [`for_chunks`]: per edge the same numbers as the
    /// per-edge kernel (the FOV mask from the same side distances as
    /// [`crate::geometry::Fov::contains_at_heading`], then
    /// [`crate::potentials::PotentialParams::gradient_at_heading`]). Edges outside the mask are
    /// evaluated too and their results dropped.
    fn edges_gradient(&self, x: &[f64], mask: Mask<'_>, keep: bool, ws: &mut Workspace) {
        let m = self.graph.edge_count();
        let par = ws.parallel;
        let at = law_positions(self.reads_true_positions(), x, &ws.px, &ws.py);
        let heads = (&ws.hc[..], &ws.hs[..]);
        let (a, t) = (&mut ws.acting[..], ws.terms.view_mut());
        match mask {
            Mask::Update(mk) => for_chunks(par, m, (mk, a, t), &|start, (mk, a, t)| {
                self.gradient_chunk(&at, heads, start, Mask::Update(mk), keep, a, t);
            }),
            Mask::Frozen(mk) => for_chunks(par, m, (a, t), &|start, (a, t)| {
                self.gradient_chunk(&at, heads, start, Mask::Frozen(mk), keep, a, t);
            }),
        }
    }

    /// [`Dynamics::edges_gradient`] for the edges `start..start + acting.len()`: the mask
    /// computed into [`Mask::Update`]'s slice (this chunk's entries) or read from
    /// [`Mask::Frozen`]'s (the whole mask); `at` gives the position the law reads
    /// ([`law_positions`]), `heads` the (cos, sin) of every robot.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn gradient_chunk(
        &self,
        at: &impl Fn(usize) -> Vector2<f64>,
        heads: (&[f64], &[f64]),
        start: usize,
        mut mask: Mask<'_>,
        keep: bool,
        acting: &mut [bool],
        mut terms: EdgeTerms<&mut [f64]>,
    ) {
        let pp = &self.cfg.potentials;
        let margin = self.cfg.edge_margin_m;
        let len = acting.len();
        let mut s0 = 0;
        while s0 < len {
            let ne = lanes::LANES.min(len - s0);
            let ends = |l: usize| self.ends(start + s0 + l.min(ne - 1));
            let lin = Self::lane_input(ends, |i| (heads.0[i], heads.1[i]), at);
            let gr = lanes::gradient(pp, self.cfg.kernel, &lin, ne, |_| {});
            for l in 0..ne {
                let k = s0 + l;
                let seen = mask_at(&mut mask, start, k, &gr.side(l), margin);
                // Inside a stage the head may cross a side: that edge then stops acting.
                let act = edge_acts(seen, gr.min_delta[l]);
                acting[k] = act;
                if act {
                    terms.set(k, gr.grad(l), gr.terms.value[l], keep);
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
    fn edges_hessian(&self, x: &[f64], mask: Mask<'_>, ws: &mut Workspace) {
        let m = self.graph.edge_count();
        let pos = law_positions(self.reads_true_positions(), x, &ws.px, &ws.py);
        let heads = (&ws.hc[..], &ws.hs[..]);
        let out = (&mut ws.acting[..], &mut ws.models[..], ws.terms.view_mut());
        self.hessian_range(0..m, pos, heads, mask, out, &mut ws.hessian_lanes);
    }

    /// [`Dynamics::edges_hessian`] for the edges of `range` (every edge, or one robot's out-edges):
    /// lane groups from `range.start` on, the mask computed into [`Mask::Update`]'s slice (the
    /// range's entries) or read from [`Mask::Frozen`]'s (the whole mask); `pos` gives the position
    /// the law reads, `heads` the (cos, sin) of every tail of the range; `out` the acting flags,
    /// edge models and edge terms, indexed by edge; `scratch` the lanes' buffers. A lane's numbers
    /// do not depend on its group ([`lanes`]), so an edge gets the same numbers in either call.
    pub(super) fn hessian_range(
        &self,
        range: std::ops::Range<usize>,
        pos: impl Fn(usize) -> Vector2<f64> + Copy,
        heads: (&[f64], &[f64]),
        mask: Mask<'_>,
        out: (&mut [bool], &mut [EdgeModel], EdgeTerms<&mut [f64]>),
        scratch: &mut lanes::HessianLanes,
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && !generic_only() {
            // SAFETY: the processor has AVX2 (checked just above), the one requirement of
            // calling a `target_feature` function; the function itself is safe code.
            #[allow(unsafe_code)]
            return unsafe { self.hessian_range_avx2(range, pos, heads, mask, out, scratch) };
        }
        self.hessian_range_any(range, pos, heads, mask, out, scratch)
    }

    /// [`Dynamics::hessian_range`] compiled for AVX2, as the fused pass is: no multiplication
    /// and addition is contracted, every operation is IEEE-exact per lane, so the numbers are
    /// those of the generic build bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn hessian_range_avx2(
        &self,
        range: std::ops::Range<usize>,
        pos: impl Fn(usize) -> Vector2<f64> + Copy,
        heads: (&[f64], &[f64]),
        mask: Mask<'_>,
        out: (&mut [bool], &mut [EdgeModel], EdgeTerms<&mut [f64]>),
        scratch: &mut lanes::HessianLanes,
    ) {
        self.hessian_range_any(range, pos, heads, mask, out, scratch)
    }

    /// [`Dynamics::hessian_range`] for any processor.
    #[inline(always)]
    fn hessian_range_any(
        &self,
        range: std::ops::Range<usize>,
        pos: impl Fn(usize) -> Vector2<f64> + Copy,
        heads: (&[f64], &[f64]),
        mut mask: Mask<'_>,
        out: (&mut [bool], &mut [EdgeModel], EdgeTerms<&mut [f64]>),
        scratch: &mut lanes::HessianLanes,
    ) {
        let (acting, models, mut terms) = out;
        let pp = &self.cfg.potentials;
        let margin = self.cfg.edge_margin_m;
        let k_p = self.cfg.k_p;
        let (start, end) = (range.start, range.end);
        let mut s0 = start;
        while s0 < end {
            let ne = lanes::LANES.min(end - s0);
            let ends = |l: usize| self.ends(s0 + l.min(ne - 1));
            let lin = Self::lane_input(ends, |i| (heads.0[i], heads.1[i]), pos);
            let k = lanes::hessian(pp, &lin, ne, scratch);
            for l in 0..ne {
                let e = s0 + l;
                let seen = mask_at(&mut mask, start, e - start, &k.grad.side(l), margin);
                // Inside a stage the head may cross a side: that edge then stops acting.
                let act = edge_acts(seen, k.grad.min_delta[l]);
                acting[e] = act;
                models[e].active = false;
                if !act {
                    continue;
                }
                let (i, j) = (self.tail[e], self.head[e]);
                let g = k.grad.grad(l);
                let value = k.grad.terms.value[l];
                terms.set(e, g, value, true);
                let gp = Vector2::new(g.x, g.y);
                let q = pos(i) - pos(j);
                models[e] = edge_model(k_p, gp, k.hess_pp[l], k.hess_ptheta[l], q, value);
            }
            s0 += ne;
        }
    }

    /// The lane input of one lane group: lane l holds the edge with robots `ends(l)` = (tail,
    /// head), the tail's unit heading `heading(tail)` $= (\cos\theta_i, \sin\theta_i)$ and
    /// $r = p_j - p_i$ from the positions `at` gives. A caller with fewer edges than lanes
    /// repeats the last and drops its results.
    #[inline(always)]
    pub(super) fn lane_input(
        ends: impl Fn(usize) -> (usize, usize),
        heading: impl Fn(usize) -> (f64, f64),
        at: impl Fn(usize) -> Vector2<f64>,
    ) -> lanes::LaneInput {
        let mut lin = lanes::LaneInput::default();
        for l in 0..lanes::LANES {
            let (i, j) = ends(l);
            (lin.hx[l], lin.hy[l]) = heading(i);
            let (p_i, p_j) = (at(i), at(j));
            lin.rx[l] = p_j.x - p_i.x;
            lin.ry[l] = p_j.y - p_i.y;
        }
        lin
    }

    /// The (tail, head) of edge e.
    #[inline(always)]
    pub(super) fn ends(&self, e: usize) -> (usize, usize) {
        (self.tail[e], self.head[e])
    }
}

/// The position of robot v that the law reads: the true one from `x` when `true_positions`
/// ([`Dynamics`]'s `reads_true_positions`), else the law positions `(px, py)` of phase 1.
#[inline(always)]
pub(super) fn law_positions<'a>(
    true_positions: bool,
    x: &'a [f64],
    px: &'a [f64],
    py: &'a [f64],
) -> impl Fn(usize) -> Vector2<f64> + Copy + Sync + 'a {
    move |v| {
        if true_positions {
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
