//! The edge kernel on [`LANES`] edges at once (of the fused step and of phase 2), stored as struct-of-arrays so
//! that the compiler can keep the lanes in vector registers; and the two kinds of arithmetic the
//! step can use for $\exp$ and $(\cos, \sin)$ ([`Kernel`]).
//!
//! Each lane calls the scalar kernel itself
//! ([`PotentialParams::gradient_before_exp`], [`PotentialParams::gradient_after_exp`]),
//! so a lane's numbers are those of the scalar kernel bit for bit by construction. There is no
//! branch per lane: lanes of edges that do not act are computed too (their divisions may give
//! ±∞ or NaN) and their results are discarded by the caller.

use super::law::EdgeTerms;
use crate::config::Kernel;
use crate::potentials::{BeforeExp, EdgeGradient, HessianBeforeExp, PotentialParams};
use nalgebra::{Matrix2, Vector2, Vector3};

/// Edges per lane group (the fused step's edge sub-block).
pub(super) const LANES: usize = 8;

/// `dst.copy_from_slice(src)` without a call of the C library's `memcpy` (which costs more than
/// the copy for the few bytes of a lane group): group by group, a whole group as one array, a
/// shorter one by [`copy_short`].
#[inline(always)]
pub(super) fn copy_lanes<T: Copy>(dst: &mut [T], src: &[T]) {
    assert_eq!(dst.len(), src.len(), "copy between slices of one length");
    for (d, s) in dst.chunks_mut(LANES).zip(src.chunks(LANES)) {
        if let (Ok(d), Ok(s)) = (
            <&mut [T; LANES]>::try_from(&mut *d),
            <&[T; LANES]>::try_from(s),
        ) {
            *d = *s;
        } else {
            copy_short(d, s);
        }
    }
}

/// Copies fewer than [`LANES`] items (out of line: only a swarm's last group is short) as two
/// overlapping fixed-size copies of the first and the last items.
#[inline(never)]
fn copy_short<T: Copy>(dst: &mut [T], src: &[T]) {
    let n = src.len().min(dst.len());
    if n >= LANES / 2 {
        copy_fixed::<T, { LANES / 2 }>(dst, src, 0);
        copy_fixed::<T, { LANES / 2 }>(dst, src, n - LANES / 2);
    } else if n >= 2 {
        copy_fixed::<T, 2>(dst, src, 0);
        copy_fixed::<T, 2>(dst, src, n - 2);
    } else if n == 1 {
        dst[0] = src[0];
    }
}

/// Copies the `K` items of `src` from `at` on to the same places of `dst`.
#[inline(always)]
fn copy_fixed<T: Copy, const K: usize>(dst: &mut [T], src: &[T], at: usize) {
    if let (Ok(d), Ok(s)) = (
        <&mut [T; K]>::try_from(&mut dst[at..at + K]),
        <&[T; K]>::try_from(&src[at..at + K]),
    ) {
        *d = *s;
    }
}

/// One lane group's input: the tail's unit heading $h_i$ and $r = p_j - p_i$ (world frame).
#[derive(Clone, Copy, Default)]
pub(super) struct LaneInput {
    pub(super) hx: [f64; LANES],
    pub(super) hy: [f64; LANES],
    pub(super) rx: [f64; LANES],
    pub(super) ry: [f64; LANES],
}

/// The kernel up to the exponential, per lane.
#[derive(Clone, Copy)]
struct LanesBeforeExp {
    /// $\Phi$.
    phi: [f64; LANES],
    /// $\nabla_{p_i}\Phi$.
    gpx: [f64; LANES],
    gpy: [f64; LANES],
    /// $\partial\Phi/\partial\theta_i$.
    dth: [f64; LANES],
    /// $q = L_d h_i - r$.
    qx: [f64; LANES],
    qy: [f64; LANES],
    /// $-\lVert q\rVert^2 / (2\sigma^2)$.
    arg: [f64; LANES],
}

impl LanesBeforeExp {
    #[inline(always)]
    fn new() -> Self {
        Self {
            phi: [0.0; LANES],
            gpx: [0.0; LANES],
            gpy: [0.0; LANES],
            dth: [0.0; LANES],
            qx: [0.0; LANES],
            qy: [0.0; LANES],
            arg: [0.0; LANES],
        }
    }

    /// Stores lane l (but its side distances, which [`LanesGradient`] keeps).
    #[inline(always)]
    fn set(&mut self, l: usize, pre: &BeforeExp) {
        self.phi[l] = pre.phi;
        self.gpx[l] = pre.grad_p_phi.x;
        self.gpy[l] = pre.grad_p_phi.y;
        self.dth[l] = pre.dtheta_phi;
        self.qx[l] = pre.q.x;
        self.qy[l] = pre.q.y;
        self.arg[l] = pre.exp_arg;
    }

    /// Lane l, with its side distances `delta`.
    #[inline(always)]
    fn get(&self, l: usize, delta: [f64; 3]) -> BeforeExp {
        BeforeExp {
            delta,
            phi: self.phi[l],
            grad_p_phi: Vector2::new(self.gpx[l], self.gpy[l]),
            dtheta_phi: self.dth[l],
            q: Vector2::new(self.qx[l], self.qy[l]),
            exp_arg: self.arg[l],
        }
    }
}

/// The kernel's results per lane.
#[derive(Clone, Copy)]
pub(super) struct LanesGradient {
    /// $\delta_1, \delta_2, \delta_3$ (the FOV test's side distances).
    pub(super) d: [[f64; LANES]; 3],
    /// $\nabla_{p_i}\bar V$, $\partial\bar V/\partial\theta_i$ and $\bar V = \Phi + \Psi$.
    pub(super) terms: EdgeTerms<[f64; LANES]>,
    /// $\min_k \delta_k$.
    pub(super) min_delta: [f64; LANES],
}

impl LanesGradient {
    /// Zeros, for [`gradient`] to fill.
    #[inline(always)]
    pub(super) fn new() -> Self {
        Self {
            d: [[0.0; LANES]; 3],
            terms: EdgeTerms {
                gx: [0.0; LANES],
                gy: [0.0; LANES],
                gth: [0.0; LANES],
                value: [0.0; LANES],
            },
            min_delta: [0.0; LANES],
        }
    }

    /// Stores lane l.
    #[inline(always)]
    fn set(&mut self, l: usize, gr: &EdgeGradient) {
        let gp = gr.grad_p();
        self.terms.gx[l] = gp.x;
        self.terms.gy[l] = gp.y;
        self.terms.gth[l] = gr.dtheta();
        self.terms.value[l] = gr.value();
        self.min_delta[l] = gr.min_delta_m();
    }

    /// Lane l's side distances $\delta_1, \delta_2, \delta_3$.
    #[inline(always)]
    pub(super) fn side(&self, l: usize) -> [f64; 3] {
        [self.d[0][l], self.d[1][l], self.d[2][l]]
    }

    /// Lane l's gradient $(\partial_x \bar V, \partial_y \bar V, \partial_\theta \bar V)$.
    #[inline(always)]
    pub(super) fn grad(&self, l: usize) -> Vector3<f64> {
        Vector3::new(self.terms.gx[l], self.terms.gy[l], self.terms.gth[l])
    }
}

/// The edge kernel of every lane in [`Kernel`]'s arithmetic: the side distances
/// ([`PotentialParams::side_distances_in_frame`]) and $\bar V$ with its gradient
/// ([`PotentialParams::gradient_before_exp`], $\exp$, [`PotentialParams::gradient_after_exp`])
/// in the lane's frame, in three loops (up to the exponential, the exponentials, the rest) so
/// that the first and the last keep the lanes in vector registers. `with_sides` runs between
/// the first loop and the exponentials, on the side distances (`[k][l]`: $\delta_{k+1}$ of
/// lane l), so that a caller's FOV test overlaps the exponentials' latencies. Only the first
/// `live` lanes' results are used: the C library's `exp` is called for those alone (the
/// other lanes repeat an edge of the group and keep $e^{\ldots} = 0$).
#[inline(always)]
pub(super) fn gradient(
    pp: &PotentialParams,
    kernel: Kernel,
    inp: &LaneInput,
    live: usize,
    with_sides: impl FnOnce(&[[f64; LANES]; 3]),
) -> LanesGradient {
    let mut o = LanesGradient::new();
    let mut pre = LanesBeforeExp::new();
    for l in 0..LANES {
        let f = pp.frame(Vector2::new(inp.hx[l], inp.hy[l]));
        let r = Vector2::new(inp.rx[l], inp.ry[l]);
        let d = pp.side_distances_in_frame(&f, &r);
        for k in 0..3 {
            o.d[k][l] = d[k];
        }
        pre.set(l, &pp.gradient_before_exp(&f, &r, d));
    }
    with_sides(&o.d);
    let g = exp_lanes(kernel, &pre.arg, live);
    for l in 0..LANES {
        let f = pp.frame(Vector2::new(inp.hx[l], inp.hy[l]));
        let gr = pp.gradient_after_exp(&f, &pre.get(l, o.side(l)), g[l]);
        o.set(l, &gr);
    }
    o
}

/// The kernel with the Hessian blocks (adaptive gains), per lane.
#[derive(Clone, Copy)]
pub(super) struct LanesHessian {
    /// The gradient's part, as [`gradient`] gives it.
    pub(super) grad: LanesGradient,
    /// $\nabla^2_{p_i p_i}\bar V$.
    pub(super) hess_pp: [Matrix2<f64>; LANES],
    /// $\partial_\theta \nabla_{p_i}\bar V$.
    pub(super) hess_ptheta: [Vector2<f64>; LANES],
}

/// The buffers of [`hessian`]: its result and the lanes' values before the exponential. Every
/// entry of every lane is written by each call before it is read, so the buffers are kept in the
/// workspace from call to call and never cleared (clearing and returning them cost about 220
/// instructions per lane group in `memset` and `memcpy`).
#[derive(Clone, Copy)]
pub(crate) struct HessianLanes {
    /// The last call's result.
    pub(super) out: LanesHessian,
    pre: LanesBeforeExp,
    /// $\nabla^2_{p_i p_i}\Phi$ (column-major) and $\partial_\theta\nabla_{p_i}\Phi$ before the
    /// exponential, per lane. ($\partial^2_\theta\Phi$ is not kept: no caller reads
    /// $\partial^2_\theta \bar V$, and not storing it lets the compiler skip computing it.)
    hpp: [[f64; LANES]; 4],
    hpt: [[f64; LANES]; 2],
}

impl HessianLanes {
    /// Zeros (overwritten by the first call).
    pub(crate) fn new() -> Self {
        Self {
            out: LanesHessian {
                grad: LanesGradient::new(),
                hess_pp: [Matrix2::zeros(); LANES],
                hess_ptheta: [Vector2::zeros(); LANES],
            },
            pre: LanesBeforeExp::new(),
            hpp: [[0.0; LANES]; 4],
            hpt: [[0.0; LANES]; 2],
        }
    }
}

impl std::fmt::Debug for HessianLanes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("HessianLanes { .. }")
    }
}

/// [`PotentialParams::evaluate_at_heading`] of every lane, in the three loops of [`gradient`]:
/// the same scalar functions per lane, so the same numbers (the first `live` lanes, as
/// [`gradient`]'s). Writes every entry of `s` for every lane and returns its result.
#[inline(always)]
pub(super) fn hessian<'a>(
    pp: &PotentialParams,
    inp: &LaneInput,
    live: usize,
    s: &'a mut HessianLanes,
) -> &'a LanesHessian {
    let HessianLanes {
        out: o,
        pre,
        hpp,
        hpt,
    } = s;
    // The part before the exponential, stored lane by lane.
    for l in 0..LANES {
        let f = pp.frame(Vector2::new(inp.hx[l], inp.hy[l]));
        let r = Vector2::new(inp.rx[l], inp.ry[l]);
        let d = pp.side_distances_in_frame(&f, &r);
        for k in 0..3 {
            o.grad.d[k][l] = d[k];
        }
        let h = pp.hessian_before_exp(&f, &r, d);
        pre.set(l, &h.grad);
        for c in 0..4 {
            hpp[c][l] = h.hess_pp[c];
        }
        hpt[0][l] = h.hess_ptheta.x;
        hpt[1][l] = h.hess_ptheta.y;
    }
    let g = exp_lanes(Kernel::Exact, &pre.arg, live);
    for l in 0..LANES {
        let f = pp.frame(Vector2::new(inp.hx[l], inp.hy[l]));
        let h = HessianBeforeExp {
            grad: pre.get(l, o.grad.side(l)),
            hess_pp: Matrix2::new(hpp[0][l], hpp[2][l], hpp[1][l], hpp[3][l]),
            hess_ptheta: Vector2::new(hpt[0][l], hpt[1][l]),
            // Not kept (above); it enters only the result's ∂²V̄/∂θ², which is dropped.
            hess_tt: 0.0,
        };
        let (gr, hess) = pp.hessian_after_exp(&f, &h, g[l]);
        o.grad.set(l, &gr);
        o.hess_pp[l] = hess.hess_pp;
        o.hess_ptheta[l] = hess.hess_ptheta;
    }
    o
}

/// $\exp$ of the lanes: the C library's ([`Kernel::Exact`]: for the first `live` lanes only,
/// the rest 0; on vector lanes where that gives its bits, [`crate::libm_lanes`]) or
/// [`exp_fast`] (every lane at once, in vector registers).
#[inline(always)]
fn exp_lanes(kernel: Kernel, a: &[f64; LANES], live: usize) -> [f64; LANES] {
    match kernel {
        Kernel::Exact => crate::libm_lanes::exp_lanes(a, live),
        Kernel::Fast => {
            let mut g = [0.0; LANES];
            for l in 0..LANES {
                g[l] = exp_fast(a[l]);
            }
            g
        }
    }
}

/// Sets every subnormal entry (0 < |v| < 2.2e-308) to zero ([`Kernel::Fast`] on every state it
/// writes). Offsets and headings that decay toward zero in a converged formation would otherwise
/// reach subnormal numbers, which processors compute many times slower; zeroing them changes the
/// state by less than 2.2e-308 and depends on the value alone, so on no thread count.
#[inline(always)]
pub(super) fn flush_subnormals(v: &mut [f64]) {
    for x in v {
        *x = if x.abs() < f64::MIN_POSITIVE { 0.0 } else { *x };
    }
}

/// $\ln 2$ split so that $n \ln 2_{hi}$ is exact for $|n| < 2^{11}$.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-1
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
/// $1.5 \cdot 2^{52}$: adding it rounds a double of magnitude below $2^{51}$ to an integer.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// $e^x$ without branches or calls, for the Gaussian's exponent ($x \le 0$): $x = n\ln 2 + r$
/// with $n = \mathrm{round}(x / \ln 2)$ and $|r| \le \ln 2 / 2$, $e^r$ by its Taylor polynomial of
/// degree 13 (truncation below $5\cdot10^{-18}$), scaled by $2^n$ through the exponent bits.
/// Within 2 units in the last place of the C library's `exp` over $[-708, 0]$ (tested; 1
/// measured); 0 below $-708$ (where $e^x < 10^{-307}$) and for $-\infty$; NaN for NaN.
#[inline(always)]
pub fn exp_fast(x: f64) -> f64 {
    // Clamp so that 2^n stays a normal number; below −708 the result is set to 0.
    let xc = x.clamp(-708.0, 709.0);
    let t = xc * std::f64::consts::LOG2_E + ROUND_MAGIC;
    let n = t - ROUND_MAGIC;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    // Taylor coefficients 1/k!, Horner from the highest.
    let mut p = 1.0 / 6_227_020_800.0; // 1/13!
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // The low bits of t hold n (two's complement); 2^n = (n + 1023) << 52.
    let bits = (t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits()) as i64).wrapping_add(1023) << 52;
    let y = p * f64::from_bits(bits as u64);
    if x < -708.0 { 0.0 } else { y }
}

/// $(\cos\theta, \sin\theta)$ without calls: $\theta = k\pi/2 + r$ with $k = \mathrm{round}(2\theta/\pi)$
/// (Cody–Waite in three parts, exact for $|k| < 2^{20}$), Taylor polynomials of $\sin r$ (degree 15)
/// and $\cos r$ (degree 16) on $|r| \le \pi/4$, and the quadrant $k \bmod 4$ by selection.
/// Within $2 \cdot 2^{-52}$ of the C library for $|\theta| < 10^5$ rad (tested; $2^{-53}$
/// measured); beyond, and for NaN, the C library's `sin_cos`.
#[inline(always)]
pub fn heading_fast(theta: f64) -> Vector2<f64> {
    if needs_library(theta) {
        let (s, c) = theta.sin_cos();
        return Vector2::new(c, s);
    }
    let (c, s) = cos_sin_poly(theta);
    Vector2::new(c, s)
}

/// Whether [`heading_fast`] leaves `theta` to the C library ($|\theta| \ge 10^5$ rad or NaN).
#[inline(always)]
fn needs_library(theta: f64) -> bool {
    theta.abs() >= 1.0e5 || theta.is_nan()
}

/// [`heading_fast`] of [`LANES`] angles at once, `(cos, sin)` per lane: the polynomial on every
/// lane, then the C library on the rare lanes that need it. The same numbers as
/// [`heading_fast`] lane by lane.
#[inline(always)]
pub(super) fn headings_fast(theta: &[f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
    let mut c = [0.0; LANES];
    let mut s = [0.0; LANES];
    let mut any = false;
    for l in 0..LANES {
        (c[l], s[l]) = cos_sin_poly(theta[l]);
        any |= needs_library(theta[l]);
    }
    if any {
        for l in 0..LANES {
            if needs_library(theta[l]) {
                (s[l], c[l]) = theta[l].sin_cos();
            }
        }
    }
    (c, s)
}

/// The polynomial part of [`heading_fast`], with no branch: `(cos θ, sin θ)` for $|\theta| < 10^5$.
#[inline(always)]
fn cos_sin_poly(theta: f64) -> (f64, f64) {
    const PIO2_1: f64 = 1.570_796_326_734_125_6; // first 33 bits of π/2
    const PIO2_2: f64 = 6.077_100_506_303_966e-11; // next 33 bits
    const PIO2_3: f64 = 2.022_266_248_795_950_6e-21; // the rest
    let t = theta * std::f64::consts::FRAC_2_PI + ROUND_MAGIC;
    let k = t - ROUND_MAGIC;
    let r = ((theta - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let r2 = r * r;
    // sin r = r (1 − r²/3! + r⁴/5! − …), to r^15.
    let mut s = -1.0 / 1_307_674_368_000.0; // −1/15!
    s = s * r2 + 1.0 / 6_227_020_800.0;
    s = s * r2 - 1.0 / 39_916_800.0;
    s = s * r2 + 1.0 / 362_880.0;
    s = s * r2 - 1.0 / 5_040.0;
    s = s * r2 + 1.0 / 120.0;
    s = s * r2 - 1.0 / 6.0;
    let sin_r = r + r * r2 * s;
    // cos r = 1 − r²/2 + r⁴/4! − …, to r^16.
    let mut c = 1.0 / 20_922_789_888_000.0; // 1/16!
    c = c * r2 - 1.0 / 87_178_291_200.0;
    c = c * r2 + 1.0 / 479_001_600.0;
    c = c * r2 - 1.0 / 3_628_800.0;
    c = c * r2 + 1.0 / 40_320.0;
    c = c * r2 - 1.0 / 720.0;
    c = c * r2 + 1.0 / 24.0;
    c = c * r2 - 0.5;
    let cos_r = 1.0 + r2 * c;
    // The quadrant k mod 4, from the low bits of t, by selection.
    let q = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits()) & 3;
    let odd = q & 1 == 1;
    let (cs, sn) = if odd { (sin_r, cos_r) } else { (cos_r, sin_r) };
    // cos is negative in quadrants 1 and 2, sin in 2 and 3.
    let cneg = q == 1 || q == 2;
    let sneg = q >= 2;
    (if cneg { -cs } else { cs }, if sneg { -sn } else { sn })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let (ia, ib) = (a.to_bits() as i64, b.to_bits() as i64);
        if (ia < 0) != (ib < 0) {
            return u64::MAX;
        }
        ia.abs_diff(ib)
    }

    #[test]
    fn exp_fast_is_within_two_ulps_of_the_library() {
        let mut worst = 0;
        let mut x = -707.9;
        while x <= 0.0 {
            let u = ulps(exp_fast(x), x.exp());
            worst = worst.max(u);
            x += 0.000_731;
        }
        for x in [-1e-300, -0.0, 0.0, -1e-12, -0.5, -1.0, -700.0] {
            worst = worst.max(ulps(exp_fast(x), x.exp()));
        }
        assert!(worst <= 2, "worst error {worst} ulps");
        assert_eq!(exp_fast(-709.0), 0.0);
        assert_eq!(exp_fast(f64::NEG_INFINITY), 0.0);
        assert!(exp_fast(f64::NAN).is_nan());
    }

    #[test]
    fn heading_fast_is_within_two_ulps_of_the_library() {
        let mut worst = 0.0f64;
        let mut th = -200.0;
        while th <= 200.0 {
            let h = heading_fast(th);
            let (s, c) = th.sin_cos();
            // Absolute error in units of 2^-53 (the values are at most 1).
            let e = ((h.x - c).abs().max((h.y - s).abs())) / f64::EPSILON;
            worst = worst.max(e);
            th += 0.000_917;
        }
        assert!(worst <= 2.0, "worst error {worst} ulps of 1");
        for th in [0.0, 1e-300, -1e-20, 1e5, -3e7] {
            let h = heading_fast(th);
            let (s, c) = f64::sin_cos(th);
            assert!((h.x - c).abs() <= 2.0 * f64::EPSILON && (h.y - s).abs() <= 2.0 * f64::EPSILON);
        }
        assert!(heading_fast(f64::NAN).x.is_nan());
    }
}
