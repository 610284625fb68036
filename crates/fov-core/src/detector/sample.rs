//! Sampling the residuals after a step: the motion residual of every robot (the dead-reckoning
//! filter's innovation) and the edge residual of every measured edge (module docs of
//! [`super`]), into the sums of the open window; the window's close is `window.rs`.

use super::{ClosedLoop, Detector};
use crate::body;
use crate::config::Integrator;
use nalgebra::Vector2;

impl Detector {
    /// Samples the residuals after the step that ended at `t_s` with state `x`, and closes the
    /// window if it is full. `t_prev_s` is the start of the step.
    pub fn sample<L: ClosedLoop + ?Sized>(&mut self, d: &L, t_prev_s: f64, t_s: f64, x: &[f64]) {
        // The stated noise model over the ideal exchange (the paper's detector) samples with
        // none of the extra work compiled in.
        let plain = !self.keep_broadcasts
            && self.exchange.is_none()
            && self.e_est.is_empty()
            && self.m_est.is_empty();
        if !plain {
            self.sample_full(d, t_prev_s, t_s, x);
            return;
        }
        self.sample_plain(d, (t_prev_s, t_s), x);
        if self.end_sample(t_s) {
            self.close_window(d.graph(), t_s, x);
        }
    }

    /// [`Detector::sample`] with broadcasts kept, over a network or with noise estimates (the
    /// network's edge residuals close the sample themselves).
    #[inline(never)]
    fn sample_full<L: ClosedLoop + ?Sized>(&mut self, d: &L, t_prev_s: f64, t_s: f64, x: &[f64]) {
        let dt = t_s - t_prev_s;
        let n = self.x_hat.len();
        let gain = self.begin_sample();
        // Motion residuals: the commanded displacement is the true one less what the actuator
        // faults added, integrated by the same scheme.
        for i in 0..n {
            let p = Vector2::new(x[3 * i], x[3 * i + 1]);
            let commanded = commanded_displacement(d, i, p, self.p_prev[i], t_prev_s, t_s);
            self.p_prev[i] = p;
            let p_hat = p + d.sensor_offset_m(i, t_s);
            self.sample_motion(i, commanded, p_hat, gain, dt);
        }
        if self.exchange.is_some() {
            self.sample_edges_over_network(d, t_s, x);
            return;
        }
        // Edge residuals, where the tail sees its head.
        for (e, edge) in d.graph().edges().iter().enumerate() {
            let h = d.heading(edge.tail, x);
            if let Some(z) = d.measurement(e, t_s, x, h) {
                // p̂ of both ends, as the motion residuals computed them just above.
                self.sample_edge(edge.tail, edge.head, e, z, h);
            }
        }
        if self.end_sample(t_s) {
            self.close_window(d.graph(), t_s, x);
        }
    }

    /// [`Detector::sample`] of the stated test alone (no broadcasts kept, no network, no noise
    /// estimates): the updates of [`Detector::sample_motion`] and [`Detector::sample_edge`]
    /// without the others, on every robot and edge over slices cut once.
    #[inline(never)]
    fn sample_plain<L: ClosedLoop + ?Sized>(&mut self, d: &L, times: (f64, f64), x: &[f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && !crate::isa::generic_only() {
            // SAFETY: the processor has AVX2 (checked just above), the one requirement of
            // calling a `target_feature` function; the function itself is safe code.
            #[allow(unsafe_code)]
            return unsafe { self.sample_plain_avx2(d, times, x) };
        }
        self.sample_plain_any(d, times, x)
    }

    /// [`Detector::sample_plain`] compiled for AVX2, as the step's fused pass is: no
    /// multiplication and addition is contracted, every operation is IEEE-exact, so the numbers
    /// are those of the generic build bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn sample_plain_avx2<L: ClosedLoop + ?Sized>(&mut self, d: &L, times: (f64, f64), x: &[f64]) {
        self.sample_plain_any(d, times, x)
    }

    /// [`Detector::sample_plain`] for any processor.
    #[inline(always)]
    fn sample_plain_any<L: ClosedLoop + ?Sized>(
        &mut self,
        d: &L,
        (t_prev_s, t_s): (f64, f64),
        x: &[f64],
    ) {
        let gain = self.begin_sample();
        let n = self.x_hat.len();
        let (poses, _) = x[..3 * n].as_chunks::<3>();
        let filter = self.x_hat[..n].iter_mut().zip(&mut self.p_prev[..n]);
        let window = (self.m_sq[..n].iter_mut())
            .zip(&mut self.m_sum[..n])
            .zip(&mut self.m_count[..n]);
        let robots = filter.zip(&mut self.p_hat_now[..n]).zip(window);
        for (i, ((((x_hat, p_prev), p_hat_out), ((sq, sum), count)), s)) in
            robots.zip(poses).enumerate()
        {
            let p = Vector2::new(s[0], s[1]);
            let commanded = commanded_displacement(d, i, p, *p_prev, t_prev_s, t_s);
            *p_prev = p;
            let p_hat = p + d.sensor_offset_m(i, t_s);
            *p_hat_out = p_hat;
            let nu = filter_update(x_hat, commanded, p_hat, gain);
            add_to_window(sq, sum, count, nu);
        }
        let m = d.graph().edge_count();
        let p_hat = &self.p_hat_now[..n];
        let window = (self.e_sq[..m].iter_mut())
            .zip(&mut self.e_sum[..m])
            .zip(&mut self.e_count[..m]);
        for (e, (edge, ((sq, sum), count))) in d.graph().edges().iter().zip(window).enumerate() {
            let h = d.heading(edge.tail, x);
            if let Some(z) = d.measurement(e, t_s, x, h) {
                let r = edge_residual(z, h, p_hat[edge.tail], p_hat[edge.head]);
                add_to_window(sq, sum, count, r);
            }
        }
    }

    /// Counts a new sample and returns the motion filter's gain for it, $\max(L, 1/(k + 1))$
    /// at the k-th sample (module docs).
    #[inline(always)]
    pub(crate) fn begin_sample(&mut self) -> f64 {
        self.samples += 1;
        self.gain.max(1.0 / (self.samples + 1) as f64)
    }

    /// One sample of robot i's motion residual: the filter's prediction from the commanded
    /// displacement `commanded` (world, m) over the step of `dt` s, the innovation
    /// $\nu = \hat p_i - \hat x^-$ against its measurement `p_hat` $= \hat p_i$ (world, m), the
    /// update with `gain` ([`Detector::begin_sample`]) and ν into the window; `p_hat` is kept
    /// for the edge residuals of the sample.
    #[inline(always)]
    pub(crate) fn sample_motion(
        &mut self,
        i: usize,
        commanded: Vector2<f64>,
        p_hat: Vector2<f64>,
        gain: f64,
        dt: f64,
    ) {
        self.p_hat_now[i] = p_hat;
        let nu = filter_update(&mut self.x_hat[i], commanded, p_hat, gain);
        if self.keep_broadcasts {
            self.p_hat_sent[i] = p_hat;
            self.u_sent[i] = commanded / dt;
        }
        add_to_window(
            &mut self.m_sq[i],
            &mut self.m_sum[i],
            &mut self.m_count[i],
            nu,
        );
        if let Some(est) = self.m_est.get_mut(i) {
            est.push(nu, true);
        }
    }

    /// One sample of the residual of edge `e` (tail i, head j) from the camera's `z`
    /// $= z_{ij}$ (body frame of i, m) at the tail heading `h` (world unit vector), with the
    /// $\hat p_i, \hat p_j$ of the sample ([`Detector::sample_motion`], or
    /// [`Detector::set_broadcast`] for a head whose broadcast a robot holds):
    /// $r_{ij} = z_{ij} - R(\theta_i)^\top(\hat p_j - \hat p_i)$.
    #[inline(always)]
    pub(crate) fn sample_edge(
        &mut self,
        i: usize,
        j: usize,
        e: usize,
        z: Vector2<f64>,
        h: Vector2<f64>,
    ) {
        let r = edge_residual(z, h, self.p_hat_now[i], self.p_hat_now[j]);
        self.add_edge_sample(e, r, self.samples);
    }

    /// Ends the sample taken at `t_s`; whether it filled the window (which then closes).
    #[inline(always)]
    pub(crate) fn end_sample(&mut self, t_s: f64) -> bool {
        self.sent_s = t_s;
        self.in_window += 1;
        self.in_window >= self.window_steps
    }

    /// Adds the residual `r` of edge `e` to its window and to its noise estimate, if it has
    /// one; `index` numbers the edge's samples (the step, or the message over a network),
    /// so that the estimate sees which samples follow each other.
    #[inline(always)]
    pub(super) fn add_edge_sample(&mut self, e: usize, r: Vector2<f64>, index: u64) {
        add_to_window(
            &mut self.e_sq[e],
            &mut self.e_sum[e],
            &mut self.e_count[e],
            r,
        );
        if let Some(est) = self.e_est.get_mut(e) {
            let follows = self.e_last[e].wrapping_add(1) == index;
            self.e_last[e] = index;
            est.push(r, follows);
        }
    }
}

/// The commanded displacement of robot i over the step from `t_prev_s` to `t_s`, as the motion
/// residual reads it: the true displacement $p_i(t) - p_i(t_{prev})$ (`p`, `p_prev`, world, m)
/// less what the actuator faults added, $\int \delta^u_i\,dt$ by the loop's integration
/// scheme (Euler: $\delta^u_i(t_{prev})\,\Delta t$; RK4: Simpson's rule over the step), m.
#[inline(always)]
pub(crate) fn commanded_displacement<L: ClosedLoop + ?Sized>(
    d: &L,
    i: usize,
    p: Vector2<f64>,
    p_prev: Vector2<f64>,
    t_prev_s: f64,
    t_s: f64,
) -> Vector2<f64> {
    let dt = t_s - t_prev_s;
    let fault_disp = match d.integrator() {
        Integrator::Euler => d.actuator_offset_mps(i, t_prev_s) * dt,
        Integrator::Rk4 => {
            (d.actuator_offset_mps(i, t_prev_s)
                + d.actuator_offset_mps(i, t_prev_s + 0.5 * dt) * 4.0
                + d.actuator_offset_mps(i, t_s))
                * (dt / 6.0)
        }
    };
    p - p_prev - fault_disp
}

/// The motion filter's step for one robot: the prediction $\hat x^- = \hat x + \Delta p_{cmd}$
/// from the commanded displacement `commanded` (world, m), the innovation
/// $\nu = \hat p - \hat x^-$ against the measurement `p_hat` (world, m), and the update
/// $\hat x \leftarrow \hat x^- + L\,\nu$ with `gain` $= L$; returns ν.
#[inline(always)]
fn filter_update(
    x_hat: &mut Vector2<f64>,
    commanded: Vector2<f64>,
    p_hat: Vector2<f64>,
    gain: f64,
) -> Vector2<f64> {
    let predicted = *x_hat + commanded;
    let nu = p_hat - predicted;
    *x_hat = predicted + nu * gain;
    nu
}

/// A residual `r` into its window's sums: $\sum \lVert r\rVert^2$ (`sq`), $\sum r$ (`sum`) and the
/// sample count.
#[inline(always)]
fn add_to_window(sq: &mut f64, sum: &mut Vector2<f64>, count: &mut u32, r: Vector2<f64>) {
    *sq += r.norm_squared();
    *sum += r;
    *count += 1;
}

/// The edge residual $r_{ij} = z_{ij} - R(\theta_i)^\top(\hat p_j - \hat p_i)$ (body frame of
/// i, m) from the camera's $z_{ij}$, the tail's heading `h` (world unit vector) and the two
/// absolute measurements (world, m).
#[inline(always)]
pub(crate) fn edge_residual(
    z: Vector2<f64>,
    h: Vector2<f64>,
    p_hat_tail: Vector2<f64>,
    p_hat_head: Vector2<f64>,
) -> Vector2<f64> {
    z - body::body_from_world(h, p_hat_head - p_hat_tail)
}
