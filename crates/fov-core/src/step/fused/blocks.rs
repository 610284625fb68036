//! One pass of the fused step over a range of robots ([`Dynamics::fused_range`]), in blocks of
//! [`BLOCK_ROBOTS`] robots and their out-edges.

use super::*;
use crate::geometry::heading;

impl Dynamics {
    /// One pass of the fused step over the robots of `out` (module docs, "The fused step").
    pub(super) fn fused_range(&self, inp: &PassIn<'_>, out: &mut PassOut<'_>) -> PassResult {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && !generic_only() {
            // SAFETY: the processor has AVX2 (checked just above), the one requirement of
            // calling a `target_feature` function; the function itself is safe code.
            #[allow(unsafe_code)]
            return unsafe { self.fused_range_avx2(inp, out) };
        }
        self.fused_range_any(inp, out)
    }

    /// [`Dynamics::fused_range`] compiled for AVX2 (256-bit vectors). Rust never contracts a
    /// multiplication and an addition into a fused multiply-add, and every operation here is
    /// IEEE-exact per lane, so the results are those of the generic build bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fused_range_avx2(&self, inp: &PassIn<'_>, out: &mut PassOut<'_>) -> PassResult {
        self.fused_range_any(inp, out)
    }

    /// [`Dynamics::fused_range`] for any processor.
    #[inline(always)]
    fn fused_range_any(&self, inp: &PassIn<'_>, out: &mut PassOut<'_>) -> PassResult {
        match (inp.keep, inp.frozen.is_none()) {
            (true, true) => self.fused_blocks::<true, true>(inp, out),
            (true, false) => self.fused_blocks::<true, false>(inp, out),
            (false, true) => self.fused_blocks::<false, true>(inp, out),
            (false, false) => self.fused_blocks::<false, false>(inp, out),
        }
    }

    /// [`Dynamics::fused_range`] in blocks of [`BLOCK_ROBOTS`] robots, each in short loops
    /// with independent iterations (frames; edges up to the exponential; the exponentials;
    /// the gradients and their sums per tail; the inputs and the update; the next headings;
    /// the FOV tests), so that the processor overlaps the long latencies of the divisions and
    /// of the library calls. `KEEP`: store the monitor's intermediates; `UPDATE`: compute the
    /// mask (first stage) instead of reading the frozen one.
    #[inline(always)]
    fn fused_blocks<const KEEP: bool, const UPDATE: bool>(
        &self,
        inp: &PassIn<'_>,
        out: &mut PassOut<'_>,
    ) -> PassResult {
        let cfg = &self.cfg;
        let pp = &cfg.potentials;
        let margin = cfg.edge_margin_m;
        let dt = cfg.dt_s;
        let dt6 = dt / 6.0;
        let g = out.graph;
        let first = out.first;
        let e0 = g.out_edges(first).start;
        let robots = out.y_next.len() / 3;
        let (x, y) = (inp.x, inp.y);
        let last = inp.pass.last();
        let mut res = PassResult {
            finite: true,
            next: NextTest::default(),
            mon: FoldedMonitor::default(),
        };
        let fold = KEEP && inp.fold;
        // Where robot k's monitor intermediates go: a ring of slots when folded on one thread
        // and the robots' terms come soon enough (`mon_slot_mask`), else slot k.
        let slot_mask = if fold { self.mon_slot_mask } else { usize::MAX };
        // Where the monitor reads the first stage's edge numbers: the cache when it is read.
        let from_cache = if UPDATE { inp.cached } else { None };
        let ld = pp.lookahead_m;
        // Next robot whose monitor terms are due (folded monitor).
        let mut due = 0;
        let mut hxs = [0.0f64; BLOCK_ROBOTS];
        let mut hys = [0.0f64; BLOCK_ROBOTS];
        let mut cand = [false; BLOCK_EDGES];
        let mut b0 = 0;
        while b0 < robots {
            let nb = BLOCK_ROBOTS.min(robots - b0);
            let rb = first + b0;
            // Frames of the block's robots (the cached first stage needs none).
            if inp.cached.is_some() {
            } else if inp.y_is_x {
                lanes::copy_lanes(&mut hxs[..nb], &inp.hx.0[rb..rb + nb]);
                lanes::copy_lanes(&mut hys[..nb], &inp.hx.1[rb..rb + nb]);
            } else {
                let mut th = [0.0; BLOCK_ROBOTS];
                for q in 0..nb {
                    th[q] = y[3 * (rb + q) + 2];
                }
                (hxs, hys) = self.block_headings(x, inp.hx, rb, nb, &th);
            }
            let mut bp = [Vector3::<f64>::zeros(); BLOCK_ROBOTS];
            // Edges of the block, in sub-blocks of BLOCK_EDGES.
            let (ea, eb) = (g.out_edges(rb).start, g.out_edges(rb + nb - 1).end);
            let mut s0 = ea;
            if let (true, Some(c)) = (UPDATE, inp.cached) {
                // The first stage's edges, as the step before computed them at this state.
                let acting = &c.acting[ea..eb];
                lanes::copy_lanes(&mut out.mask[ea - e0..eb - e0], &c.mask[ea..eb]);
                lanes::copy_lanes(&mut out.acting[ea - e0..eb - e0], acting);
                let t = &c.terms;
                let xi = t.gx[ea..eb].iter().zip(&t.gy[ea..eb]).zip(&t.gth[ea..eb]);
                for ((&i, &act), ((&gx, &gy), &gth)) in self.tail[ea..eb].iter().zip(acting).zip(xi)
                {
                    if act {
                        gather_out(&mut bp[i - rb], Vector3::new(gx, gy, gth));
                    }
                }
                if KEEP {
                    // The monitor reads the edges' numbers from the cache (they are not
                    // copied to the workspace); V in the block loop's order on one thread
                    // (the edges' extremes come with the cache).
                    if fold {
                        for (&act, &v) in acting.iter().zip(&t.value[ea..eb]) {
                            if act {
                                res.mon.v += v;
                            }
                        }
                    }
                }
                s0 = eb;
            }
            while s0 < eb {
                let ne = BLOCK_EDGES.min(eb - s0);
                // The lanes beyond `ne` repeat the last edge; their results are dropped.
                let ends = |l: usize| self.ends(s0 + l.min(ne - 1));
                let at = |v: usize| Vector2::new(y[3 * v], y[3 * v + 1]);
                let lin = Self::lane_input(ends, |i| (hxs[i - rb], hys[i - rb]), at);
                // The FOV test (the mask) while the exponentials run.
                let test_fov = |d: &[[f64; lanes::LANES]; 3]| {
                    for l in 0..ne {
                        let e = s0 + l;
                        cand[l] = if UPDATE {
                            let d = [d[0][l], d[1][l], d[2][l]];
                            let m = inside_by_margin(&d, margin);
                            out.mask[e - e0] = m;
                            if KEEP {
                                let (i, j) = (self.tail[e], self.head[e]);
                                let h = Vector2::new(lin.hx[l], lin.hy[l]);
                                res.mon
                                    .extremes
                                    .add(&d, formation_error_m(&at(i), h, &at(j), ld));
                            }
                            m
                        } else {
                            inp.frozen.is_some_and(|mk| mk[e])
                        };
                    }
                };
                // Every lane's exponential (as in `next.rs`).
                let gr = lanes::gradient(pp, cfg.kernel, &lin, lanes::LANES, test_fov);
                for l in 0..ne {
                    let e = s0 + l;
                    let le = e - e0;
                    // Inside a stage the head may cross a side: that edge then stops acting.
                    // (As phase 2: stop where min δ ≤ 0, so a NaN side distance acts.)
                    let act = edge_acts(cand[l], gr.min_delta[l]);
                    if act {
                        let i = self.tail[e];
                        gather_out(&mut bp[i - rb], gr.grad(l));
                        if KEEP {
                            out.terms.set(le, gr.grad(l), gr.terms.value[l], true);
                            if fold {
                                res.mon.v += gr.terms.value[l];
                            }
                        }
                    }
                    out.acting[le] = act;
                }
                s0 += ne;
            }
            // Inputs and the integrator's update, as in phase 3.
            let xb = &x[3 * rb..3 * (rb + nb)];
            let yb = &mut out.y_next[3 * b0..3 * (b0 + nb)];
            let robots_b = xb.chunks_exact(3).zip(yb.chunks_exact_mut(3));
            for (q, ((xs, yn), &leader)) in robots_b.zip(&self.leader_of[rb..rb + nb]).enumerate() {
                let k = b0 + q;
                let i = rb + q;
                let bp = bp[q];
                let leader = self.leader_input(leader, inp.t_s, || heading(y[3 * i + 2]));
                let u = self.commanded_input(bp, leader);
                let p_dot =
                    applied_velocity_with(&u, self.actuator.total_from_starts(inp.fault_v, i));
                if KEEP {
                    let k = k & slot_mask;
                    out.node_bp[k] = bp;
                    out.u_ext[k] = leader.unwrap_or_else(Vector3::zeros);
                    out.s_dot[k] = Vector3::new(p_dot.x, p_dot.y, u.z);
                }
                let kd = [p_dot.x, p_dot.y, u.z];
                match inp.pass {
                    Pass::Euler => {
                        for q in 0..3 {
                            yn[q] = advance(xs[q], dt, kd[q]);
                        }
                    }
                    Pass::Stage { c_dt } => {
                        out.k[3 * k..3 * k + 3].copy_from_slice(&kd);
                        for q in 0..3 {
                            yn[q] = advance(xs[q], c_dt, kd[q]);
                        }
                    }
                    Pass::Last { k1, k2, k3 } => {
                        for q in 0..3 {
                            let a = 3 * i + q;
                            yn[q] = rk4_combine(xs[q], dt6, k1[a], k2[a], k3[a], kd[q]);
                        }
                    }
                }
            }
            // The block's entries at once (no branch per entry, so in vector registers).
            let yb = &mut out.y_next[3 * b0..3 * (b0 + nb)];
            if cfg.kernel == Kernel::Fast {
                lanes::flush_subnormals(yb);
            }
            if last {
                res.finite &= yb.iter().fold(true, below_state_limit);
            }
            if last {
                // Headings of the next state: those of the step's start where θ keeps its bits.
                let yb = &out.y_next[3 * b0..3 * (b0 + nb)];
                let pairs = xb.chunks_exact(3).zip(yb.chunks_exact(3));
                if pairs.fold(true, |all, (a, b)| all & (a[2].to_bits() == b[2].to_bits())) {
                    lanes::copy_lanes(&mut out.hc_next[b0..b0 + nb], &inp.hx.0[rb..rb + nb]);
                    lanes::copy_lanes(&mut out.hs_next[b0..b0 + nb], &inp.hx.1[rb..rb + nb]);
                } else {
                    let mut th = [0.0; BLOCK_ROBOTS];
                    for (t, b) in th.iter_mut().zip(yb.chunks_exact(3)) {
                        *t = b[2];
                    }
                    let (c, s) = self.block_headings(x, inp.hx, rb, nb, &th);
                    lanes::copy_lanes(&mut out.hc_next[b0..b0 + nb], &c[..nb]);
                    lanes::copy_lanes(&mut out.hs_next[b0..b0 + nb], &s[..nb]);
                }
                // Every edge whose two robots now have their next state.
                let ready = &self.ready_edge[self.ready_start[rb]..self.ready_start[rb + nb]];
                if let (Some(inside), Some(next), Some(before)) =
                    (out.inside.as_deref_mut(), out.next.as_mut(), inp.inside_now)
                {
                    // One thread: every edge.
                    for es in ready.chunks(lanes::LANES) {
                        let (xn, hc, hs) = (&*out.y_next, &*out.hc_next, &*out.hs_next);
                        let res = &mut res.next;
                        self.test_next(es, 0, (xn, hc, hs), before, |e| e, inside, next, res);
                    }
                } else if let (false, Some(before)) = (out.deferred.is_empty(), inp.inside_now) {
                    // A parallel part: the edges with both robots in the part (the others
                    // follow the parts), by the part's slots.
                    let next_state = (&*out.y_next, &*out.hc_next, &*out.hs_next);
                    let (inside, next) = (&mut *out.inside_part, &mut out.next_part);
                    let slot = |e: usize| e - e0;
                    let within = |e: &usize| self.tail[*e] >= first && self.head[*e] >= first;
                    if ready.iter().all(within) {
                        for es in ready.chunks(lanes::LANES) {
                            let res = &mut res.next;
                            self.test_next(es, first, next_state, before, slot, inside, next, res);
                        }
                    } else {
                        lane_groups(ready.iter().copied().filter(within), |es| {
                            let res = &mut res.next;
                            self.test_next(es, first, next_state, before, slot, inside, next, res);
                        });
                    }
                }
            }
            b0 += nb;
            if fold {
                // Robots whose every edge is done.
                let done = rb + nb;
                while due < done && self.mon_ready[due] < done {
                    self.fold_robot(out, from_cache, due, &mut res.mon);
                    due += 1;
                }
            }
        }
        if fold {
            while due < first + robots {
                self.fold_robot(out, from_cache, due, &mut res.mon);
                due += 1;
            }
        }
        if !out.deferred.is_empty() && inp.inside_now.is_some() {
            // In parallel: the part's out-edges whose head is in another part were not tested
            // above; they are after the parts.
            let end = first + robots;
            let heads = &self.head[e0..e0 + out.deferred.len()];
            for (def, &h) in out.deferred.iter_mut().zip(heads) {
                *def = (h < first) | (h >= end);
            }
        }
        res
    }

    /// The unit headings of the robots `rb..rb + nb` at the angles `theta` (lanes from `nb` on
    /// are ignored): robot i's heading at the step's start (`hx`, the workspace's) when `theta`
    /// has the same bits as $\theta_i$ in `x` (the same number, so the same sine and cosine),
    /// else `Dynamics::unit_heading` of it; with [`Kernel::Fast`] the polynomials run on all
    /// lanes at once ([`lanes::headings_fast`], the same numbers as [`heading_fast`]).
    #[inline(always)]
    fn block_headings(
        &self,
        x: &[f64],
        hx: (&[f64], &[f64]),
        rb: usize,
        nb: usize,
        theta: &[f64; BLOCK_ROBOTS],
    ) -> ([f64; BLOCK_ROBOTS], [f64; BLOCK_ROBOTS]) {
        let same = |q: usize| theta[q].to_bits() == x[3 * (rb + q) + 2].to_bits();
        let (mut c, mut s) = match self.cfg.kernel {
            Kernel::Fast if !(0..nb).all(same) => lanes::headings_fast(theta),
            _ => ([0.0; BLOCK_ROBOTS], [0.0; BLOCK_ROBOTS]),
        };
        for q in 0..nb {
            let i = rb + q;
            if same(q) {
                (c[q], s[q]) = (hx.0[i], hx.1[i]);
            } else if self.cfg.kernel == Kernel::Exact {
                let h = unit_heading(theta[q]);
                (c[q], s[q]) = (h.x, h.y);
            }
        }
        (c, s)
    }
}
