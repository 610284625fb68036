//! The pairwise potential $\bar V_{ij} = \Phi_{ij} + \Psi_{ij}$ of an edge (i, j) (docs/model.md §1).
//!
//! With $r = p_j - p_i$, the signed side distances $\delta_k = n_k(\theta_i) \cdot r + c_k$ of $p_j$ in
//! the triangle $T_i$ ([`crate::geometry`]) and the unit heading $h(\theta_i) = (\cos\theta_i, \sin\theta_i)$:
//!
//! * side barrier (the paper's "energy of the perpendicular distances", in the form of the authors'
//!   MATLAB code), infinite on the sides of $T_i$:
//!   $$\Phi_{ij} = \sum_{k=1}^{3} \delta_k^{-2};$$
//! * quality map, a Gaussian well centred $L_d$ ahead of robot i on its FOV axis:
//!   $$\Psi_{ij} = 1 - \exp\Big(-\frac{\lVert q \rVert^2}{2\sigma^2}\Big), \qquad q = p_i + L_d h(\theta_i) - p_j.$$
//!
//! ($\Psi = 1 - G$ rather than the code's $-G$: the same control, but $\bar V_{ij} \ge 0$, which the
//! Lyapunov arguments need.) Both depend on $s_i = (p_i, \theta_i)$ and $p_j$ only through $r$ and
//! $\theta_i$, so $\nabla_{p_j} \bar V_{ij} = -\nabla_{p_i} \bar V_{ij}$ and
//! $\partial \bar V_{ij} / \partial \theta_j = 0$. [`PotentialParams::evaluate`] returns the values, the
//! gradients in $s_i$ and the second-derivative blocks in closed form.

use crate::error::{ConfigError, positive};
use crate::geometry::{Fov, heading, perp};
use nalgebra::{Matrix2, Vector2};

/// Parameters of V̄_ij.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PotentialParams {
    /// The FOV triangle.
    pub fov: Fov,
    /// Distance L_d of the Gaussian's centre along the FOV axis.
    pub lookahead_m: f64,
    /// Isotropic variance σ² of the Gaussian.
    pub sigma_sq_m2: f64,
    /// MATLAB compatibility: the far-side barrier's *translation* gradient carries a factor ½
    /// (docs/model.md §4). With it, the translation and rotation gradients are not those of a
    /// single potential. Off by default.
    pub matlab_far_side_half: bool,
}

impl Default for PotentialParams {
    /// R = 10 m, α = 45°, L_d = 5 m, σ² = 5 m², exact gradients.
    fn default() -> Self {
        Self {
            fov: Fov::default(),
            lookahead_m: 5.0,
            sigma_sq_m2: 5.0,
            matlab_far_side_half: false,
        }
    }
}

impl PotentialParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("lookahead_m", self.lookahead_m)?;
        positive("sigma_sq_m2", self.sigma_sq_m2)?;
        Ok(())
    }
}

/// Values and first derivatives of V̄_ij with respect to the tail's state s_i = (p_i, θ_i).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EdgeGradient {
    /// Signed side distances δ1..δ3 (m).
    pub delta_m: [f64; 3],
    /// Φ_ij = Σ δ_k⁻².
    pub phi: f64,
    /// Ψ_ij = 1 − G.
    pub psi: f64,
    /// ∇_{p_i}Φ_ij = Σ 2 δ_k⁻³ n_k (far-side term halved under the MATLAB switch).
    pub grad_p_phi: Vector2<f64>,
    /// ∂Φ_ij/∂θ_i = −Σ 2 δ_k⁻³ (J n_k)·r.
    pub dtheta_phi: f64,
    /// ∇_{p_i}Ψ_ij = (G/σ²) q.
    pub grad_p_psi: Vector2<f64>,
    /// ∂Ψ_ij/∂θ_i = (G/σ²) L_d (J h)·q.
    pub dtheta_psi: f64,
}

impl EdgeGradient {
    /// V̄_ij = Φ_ij + Ψ_ij.
    #[inline]
    pub fn value(&self) -> f64 {
        self.phi + self.psi
    }
    /// ∇_{p_i} V̄_ij.
    #[inline]
    pub fn grad_p(&self) -> Vector2<f64> {
        self.grad_p_phi + self.grad_p_psi
    }
    /// ∂V̄_ij/∂θ_i.
    #[inline]
    pub fn dtheta(&self) -> f64 {
        self.dtheta_phi + self.dtheta_psi
    }
    /// Smallest side distance min_k δ_k.
    #[inline]
    pub fn min_delta_m(&self) -> f64 {
        self.delta_m[0].min(self.delta_m[1]).min(self.delta_m[2])
    }
}

/// Second-derivative blocks of V̄_ij in s_i.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EdgeHessian {
    /// ∇²_{p_i p_i} V̄ = Σ 6 δ_k⁻⁴ n_k n_kᵀ + (G/σ²)(I − q qᵀ/σ²).
    pub hess_pp: Matrix2<f64>,
    /// ∂/∂θ_i ∇_{p_i} V̄ = Σ [−6 δ_k⁻⁴ ((J n_k)·r) n_k + 2 δ_k⁻³ J n_k]
    ///                    + (G/σ²)(L_d J h − q L_d ((J h)·q)/σ²).
    pub hess_ptheta: Vector2<f64>,
    /// ∂²V̄/∂θ_i² = Σ [6 δ_k⁻⁴ ((J n_k)·r)² + 2 δ_k⁻³ n_k·r]
    ///             + (G L_d/σ²)(L_d − h·q − L_d ((J h)·q)²/σ²).
    pub hess_thetatheta: f64,
}

/// The tail's unit heading $h_i = (\cos\theta_i, \sin\theta_i)$ and the inward normals
/// $n_1 = \sin\alpha\, h_i + \cos\alpha\, J h_i$, $n_2 = \sin\alpha\, h_i - \cos\alpha\, J h_i$,
/// $n_3 = -h_i$ of its triangle ([`crate::geometry`]): what every out-edge of robot i shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingFrame {
    /// $h_i$.
    pub h: Vector2<f64>,
    /// $n_1, n_2, n_3$.
    pub n: [Vector2<f64>; 3],
}

/// The edge kernel up to its exponential ([`PotentialParams::gradient_before_exp`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BeforeExp {
    /// δ1..δ3.
    pub delta: [f64; 3],
    /// Φ_ij.
    pub phi: f64,
    /// ∇_{p_i}Φ_ij.
    pub grad_p_phi: Vector2<f64>,
    /// ∂Φ_ij/∂θ_i.
    pub dtheta_phi: f64,
    /// q = L_d h_i − r.
    pub q: Vector2<f64>,
    /// −‖q‖²/(2σ²).
    pub exp_arg: f64,
}

/// The Hessian kernel up to its exponential ([`PotentialParams::hessian_before_exp`]): the
/// gradient's part and the barrier's Hessian blocks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HessianBeforeExp {
    /// The gradient's part, as [`PotentialParams::gradient_before_exp`] gives it.
    pub grad: BeforeExp,
    /// $\nabla^2_{p_i p_i}\Phi$.
    pub hess_pp: Matrix2<f64>,
    /// $\partial_\theta \nabla_{p_i}\Phi$.
    pub hess_ptheta: Vector2<f64>,
    /// $\partial^2_\theta \Phi$.
    pub hess_tt: f64,
}

impl PotentialParams {
    /// Values and gradients of V̄_ij at tail state (p_i, θ_i) and head position p_j.
    ///
    /// Computes no second derivatives; bit for bit the first half of [`PotentialParams::evaluate`].
    #[inline]
    pub fn gradient(
        &self,
        p_i: &Vector2<f64>,
        theta_i_rad: f64,
        p_j: &Vector2<f64>,
    ) -> EdgeGradient {
        self.gradient_at_heading(p_i, heading(theta_i_rad), p_j)
    }

    /// [`PotentialParams::gradient`] from the tail's unit heading $h_i = (\cos\theta_i, \sin\theta_i)$
    /// (world frame), so that a caller evaluating many edges of one tail computes the
    /// trigonometry once. With $r = p_j - p_i$ and $q = p_i + L_d h_i - p_j$:
    ///
    /// $$\nabla_{p_i}\Phi_{ij} = \sum_k 2\delta_k^{-3} n_k, \quad \frac{\partial\Phi_{ij}}{\partial\theta_i} = -\sum_k 2\delta_k^{-3} (J n_k)\cdot r, \quad \nabla_{p_i}\Psi_{ij} = \frac{G}{\sigma^2} q, \quad \frac{\partial\Psi_{ij}}{\partial\theta_i} = \frac{G}{\sigma^2} L_d (J h_i)\cdot q,$$
    ///
    /// $G = \exp(-\lVert q\rVert^2 / 2\sigma^2)$ (docs/model.md §1–2).
    #[inline]
    pub fn gradient_at_heading(
        &self,
        p_i: &Vector2<f64>,
        h: Vector2<f64>,
        p_j: &Vector2<f64>,
    ) -> EdgeGradient {
        // The same operations, in the same order, as `evaluate` without its Hessian terms.
        let r = p_j - p_i;
        let f = self.frame(h);
        let delta = self.side_distances_in_frame(&f, &r);
        self.gradient_in_frame(&f, &r, delta)
    }

    /// The per-tail part of the edge kernel for the unit heading $h_i$: the inward normals of
    /// [`Fov::normals_at_heading`], computed once for all out-edges of robot i.
    #[inline(always)]
    pub fn frame(&self, h: Vector2<f64>) -> HeadingFrame {
        HeadingFrame {
            h,
            n: self.fov.normals_at_heading(h),
        }
    }

    /// The side distances $\delta_k = n_k \cdot r + c_k$ of the head at $r = p_j - p_i$ in the
    /// tail's triangle (the same numbers as [`Fov::side_distances_at_heading`]).
    #[inline(always)]
    pub fn side_distances_in_frame(&self, f: &HeadingFrame, r: &Vector2<f64>) -> [f64; 3] {
        let c = self.fov.offsets();
        [
            f.n[0].dot(r) + c[0],
            f.n[1].dot(r) + c[1],
            f.n[2].dot(r) + c[2],
        ]
    }

    /// [`PotentialParams::gradient_at_heading`] from the tail's frame, the head's offset
    /// $r = p_j - p_i$ and its side distances `delta` ([`PotentialParams::side_distances_in_frame`]),
    /// so that a caller that has already tested the FOV reuses $\delta$. With $q = L_d h_i - r$:
    ///
    /// $$\Phi = \sum_k \delta_k^{-2}, \quad \nabla_{p_i}\Phi = \sum_k 2\delta_k^{-3} n_k, \quad \frac{\partial\Phi}{\partial\theta_i} = -\sum_k 2\delta_k^{-3} (J n_k)\cdot r, \quad \Psi = 1 - G, \quad \nabla_{p_i}\Psi = \frac{G}{\sigma^2} q, \quad \frac{\partial\Psi}{\partial\theta_i} = \frac{G}{\sigma^2} L_d (J h_i)\cdot q.$$
    #[inline(always)]
    pub fn gradient_in_frame(
        &self,
        f: &HeadingFrame,
        r: &Vector2<f64>,
        delta: [f64; 3],
    ) -> EdgeGradient {
        let pre = self.gradient_before_exp(f, r, delta);
        self.gradient_after_exp(f, &pre, pre.exp_arg.exp())
    }

    /// The part of [`PotentialParams::gradient_in_frame`] before the exponential: the barrier
    /// terms, $q = L_d h_i - r$ and the exponent $-\lVert q\rVert^2 / (2\sigma^2)$. Split there so that
    /// a caller can evaluate many edges' exponentials in a row.
    #[inline(always)]
    pub fn gradient_before_exp(
        &self,
        f: &HeadingFrame,
        r: &Vector2<f64>,
        delta: [f64; 3],
    ) -> BeforeExp {
        // The gradient's part of the Hessian kernel; the optimiser drops the unused Hessian
        // terms, so this costs what the gradient alone did (the fused step: 390 instructions per
        // robot-step before and after, callgrind).
        self.hessian_before_exp(f, r, delta).grad
    }

    /// The rest of [`PotentialParams::gradient_in_frame`] from $G = \exp$(`pre.exp_arg`).
    #[inline(always)]
    pub fn gradient_after_exp(&self, f: &HeadingFrame, pre: &BeforeExp, g: f64) -> EdgeGradient {
        let jh = perp(f.h);
        let ld = self.lookahead_m;
        let s2 = self.sigma_sq_m2;
        let q = pre.q;
        let gs = g / s2;
        let jh_q = jh.dot(&q);
        EdgeGradient {
            delta_m: pre.delta,
            phi: pre.phi,
            psi: 1.0 - g,
            grad_p_phi: pre.grad_p_phi,
            dtheta_phi: pre.dtheta_phi,
            grad_p_psi: q * gs,
            dtheta_psi: gs * ld * jh_q,
        }
    }

    /// Values, gradients and second-derivative blocks of V̄_ij.
    ///
    /// With the MATLAB far-side switch on, the far side's translation gradient and its
    /// translation Hessian blocks are halved consistently; rotation terms are exact.
    pub fn evaluate(
        &self,
        p_i: &Vector2<f64>,
        theta_i_rad: f64,
        p_j: &Vector2<f64>,
    ) -> (EdgeGradient, EdgeHessian) {
        self.evaluate_at_heading(p_i, heading(theta_i_rad), p_j)
    }

    /// [`PotentialParams::evaluate`] from the tail's unit heading $h_i = (\cos\theta_i, \sin\theta_i)$,
    /// for a caller that has the trigonometry already; its gradient is
    /// [`PotentialParams::gradient_at_heading`] bit for bit.
    #[inline]
    pub fn evaluate_at_heading(
        &self,
        p_i: &Vector2<f64>,
        h: Vector2<f64>,
        p_j: &Vector2<f64>,
    ) -> (EdgeGradient, EdgeHessian) {
        let r = p_j - p_i;
        let f = self.frame(h);
        let delta = self.side_distances_in_frame(&f, &r);
        let pre = self.hessian_before_exp(&f, &r, delta);
        self.hessian_after_exp(&f, &pre, pre.grad.exp_arg.exp())
    }

    /// The part of [`PotentialParams::evaluate_at_heading`] before the exponential, from the
    /// tail's frame, $r = p_j - p_i$ and its side distances: the barrier terms of the value,
    /// the gradient ([`PotentialParams::gradient_before_exp`], the same numbers) and the
    /// Hessian blocks,
    ///
    /// $$\nabla^2_{p_i p_i}\Phi = \sum_k 6\delta_k^{-4} n_k n_k^\top, \quad \partial_\theta \nabla_{p_i}\Phi = \sum_k \bigl(-6\delta_k^{-4} ((J n_k)\cdot r)\, n_k + 2\delta_k^{-3} J n_k\bigr), \quad \partial^2_\theta\Phi = \sum_k \bigl(6\delta_k^{-4} ((J n_k)\cdot r)^2 + 2\delta_k^{-3}\, n_k\cdot r\bigr).$$
    ///
    /// Split there so that a caller can evaluate many edges' exponentials in a row.
    #[inline(always)]
    pub fn hessian_before_exp(
        &self,
        f: &HeadingFrame,
        r: &Vector2<f64>,
        delta: [f64; 3],
    ) -> HessianBeforeExp {
        let n = &f.n;
        let mut phi = 0.0;
        let mut grad_p_phi = Vector2::zeros();
        let mut dtheta_phi = 0.0;
        let mut hess_pp = Matrix2::zeros();
        let mut hess_ptheta = Vector2::zeros();
        let mut hess_tt = 0.0;
        for k in 0..3 {
            let d = delta[k];
            let inv = 1.0 / d;
            let inv2 = inv * inv;
            let inv3 = inv2 * inv;
            let inv4 = inv2 * inv2;
            let jn = perp(n[k]);
            let dd_dtheta = jn.dot(r);
            // Translation weight: the far side carries ½ under the MATLAB switch.
            let wp = if k == 2 && self.matlab_far_side_half {
                0.5
            } else {
                1.0
            };
            phi += inv2;
            grad_p_phi += n[k] * (2.0 * inv3 * wp);
            dtheta_phi -= 2.0 * inv3 * dd_dtheta;
            hess_pp += n[k] * n[k].transpose() * (6.0 * inv4 * wp);
            hess_ptheta += (n[k] * (-6.0 * inv4 * dd_dtheta) + jn * (2.0 * inv3)) * wp;
            // ∂²δ/∂θ² = (J J n)·r = −n·r.
            hess_tt += 6.0 * inv4 * dd_dtheta * dd_dtheta + 2.0 * inv3 * n[k].dot(r);
        }
        let q = -r + f.h * self.lookahead_m;
        HessianBeforeExp {
            grad: BeforeExp {
                delta,
                phi,
                grad_p_phi,
                dtheta_phi,
                q,
                exp_arg: -q.norm_squared() / (2.0 * self.sigma_sq_m2),
            },
            hess_pp,
            hess_ptheta,
            hess_tt,
        }
    }

    /// The rest of [`PotentialParams::evaluate_at_heading`] from $G = \exp$(`pre.grad.exp_arg`):
    /// the Gaussian's terms ([`PotentialParams::gradient_after_exp`], the same numbers) and its
    /// Hessian blocks added to the barrier's.
    #[inline(always)]
    pub fn hessian_after_exp(
        &self,
        f: &HeadingFrame,
        pre: &HessianBeforeExp,
        g: f64,
    ) -> (EdgeGradient, EdgeHessian) {
        let h = f.h;
        let jh = perp(h);
        let ld = self.lookahead_m;
        let s2 = self.sigma_sq_m2;
        let q = pre.grad.q;
        let gs = g / s2;
        let jh_q = jh.dot(&q);
        let grad_p_psi = q * gs;
        let dtheta_psi = gs * ld * jh_q;
        let hess_pp = pre.hess_pp + (Matrix2::identity() - q * q.transpose() / s2) * gs;
        let hess_ptheta = pre.hess_ptheta + (jh * ld - q * (ld * jh_q / s2)) * gs;
        let hess_tt = pre.hess_tt + gs * ld * (ld - h.dot(&q) - ld * jh_q * jh_q / s2);
        (
            EdgeGradient {
                delta_m: pre.grad.delta,
                phi: pre.grad.phi,
                psi: 1.0 - g,
                grad_p_phi: pre.grad.grad_p_phi,
                dtheta_phi: pre.grad.dtheta_phi,
                grad_p_psi,
                dtheta_psi,
            },
            EdgeHessian {
                hess_pp,
                hess_ptheta,
                hess_thetatheta: hess_tt,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A random tail pose and a head strictly inside its FOV (margin 0.3 m).
    fn in_fov_config() -> impl Strategy<Value = (Vector2<f64>, f64, Vector2<f64>)> {
        (
            -20.0..20.0f64,
            -20.0..20.0f64,
            -3.1..3.1f64,
            0.05..0.95f64,
            -0.95..0.95f64,
        )
            .prop_filter_map("head not inside with margin", |(x, y, th, fa, fb)| {
                let fov = Fov::default();
                let a = fa * fov.depth_m();
                let b = fb * a * fov.half_aperture_rad().tan();
                let p_i = Vector2::new(x, y);
                let p_j = p_i + nalgebra::Rotation2::new(th) * Vector2::new(a, b);
                fov.contains(&p_i, th, &p_j, 0.3).then_some((p_i, th, p_j))
            })
    }

    fn value(pp: &PotentialParams, p_i: Vector2<f64>, th: f64, p_j: Vector2<f64>) -> f64 {
        pp.gradient(&p_i, th, &p_j).value()
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / (1.0 + a.abs().max(b.abs()))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

        #[test]
        fn gradients_match_central_differences((p_i, th, p_j) in in_fov_config()) {
            let pp = PotentialParams::default();
            let (g, hs) = pp.evaluate(&p_i, th, &p_j);
            let h = 1e-6;
            for ax in 0..2 {
                let mut e = Vector2::zeros();
                e[ax] = h;
                let fd = (value(&pp, p_i + e, th, p_j) - value(&pp, p_i - e, th, p_j)) / (2.0 * h);
                prop_assert!(rel(fd, g.grad_p()[ax]) < 1e-6, "d/dp_i[{}]: fd {} vs {}", ax, fd, g.grad_p()[ax]);
                let fdj = (value(&pp, p_i, th, p_j + e) - value(&pp, p_i, th, p_j - e)) / (2.0 * h);
                prop_assert!(rel(fdj, -g.grad_p()[ax]) < 1e-6);
                // Hessian columns from differences of the analytic gradient.
                let gp = pp.gradient(&(p_i + e), th, &p_j).grad_p();
                let gm = pp.gradient(&(p_i - e), th, &p_j).grad_p();
                for row in 0..2 {
                    let fdh = (gp[row] - gm[row]) / (2.0 * h);
                    prop_assert!(rel(fdh, hs.hess_pp[(row, ax)]) < 1e-5, "H[{},{}]: {} vs {}", row, ax, fdh, hs.hess_pp[(row, ax)]);
                }
            }
            let fdt = (value(&pp, p_i, th + h, p_j) - value(&pp, p_i, th - h, p_j)) / (2.0 * h);
            prop_assert!(rel(fdt, g.dtheta()) < 1e-6, "d/dθ: {} vs {}", fdt, g.dtheta());
            let gp = pp.gradient(&p_i, th + h, &p_j);
            let gm = pp.gradient(&p_i, th - h, &p_j);
            for row in 0..2 {
                let fd = (gp.grad_p()[row] - gm.grad_p()[row]) / (2.0 * h);
                prop_assert!(rel(fd, hs.hess_ptheta[row]) < 1e-5, "∂θ∇p[{}]: {} vs {}", row, fd, hs.hess_ptheta[row]);
            }
            let fdtt = (gp.dtheta() - gm.dtheta()) / (2.0 * h);
            prop_assert!(rel(fdtt, hs.hess_thetatheta) < 1e-5, "∂²θ: {} vs {}", fdtt, hs.hess_thetatheta);
            // Components separately: Φ and Ψ each have their own exact gradient.
            let phi = |a: Vector2<f64>, t: f64| pp.gradient(&a, t, &p_j).phi;
            let e0 = Vector2::new(h, 0.0);
            let fdphi = (phi(p_i + e0, th) - phi(p_i - e0, th)) / (2.0 * h);
            prop_assert!(rel(fdphi, g.grad_p_phi.x) < 1e-6);
        }

        /// The gradient-only path is the first half of `evaluate`, bit for bit.
        #[test]
        fn gradient_only_equals_evaluate_bitwise((p_i, th, p_j) in in_fov_config(), half in any::<bool>()) {
            let pp = PotentialParams { matlab_far_side_half: half, ..PotentialParams::default() };
            let full = pp.evaluate(&p_i, th, &p_j).0;
            let only = pp.gradient(&p_i, th, &p_j);
            prop_assert_eq!(full, only);
            prop_assert_eq!(only, pp.gradient_at_heading(&p_i, heading(th), &p_j));
            let at = pp.evaluate_at_heading(&p_i, heading(th), &p_j);
            prop_assert_eq!(at, pp.evaluate(&p_i, th, &p_j));
            prop_assert_eq!(at.0, only);
        }

        #[test]
        fn psi_is_bounded_and_phi_positive((p_i, th, p_j) in in_fov_config()) {
            let g = PotentialParams::default().gradient(&p_i, th, &p_j);
            prop_assert!(g.phi > 0.0 && g.psi >= 0.0 && g.psi < 1.0);
        }
    }

    #[test]
    fn matlab_far_side_half_only_changes_far_translation_term() {
        let exact = PotentialParams::default();
        let quirk = PotentialParams {
            matlab_far_side_half: true,
            ..exact
        };
        let p_i = Vector2::new(0.3, -0.2);
        let p_j = Vector2::new(5.0, 1.0);
        let (a, b) = (
            exact.gradient(&p_i, 0.2, &p_j),
            quirk.gradient(&p_i, 0.2, &p_j),
        );
        let n3 = exact.fov.normals(0.2)[2];
        let far = n3 * (2.0 / a.delta_m[2].powi(3));
        assert!((a.grad_p_phi - b.grad_p_phi - far * 0.5).norm() < 1e-12);
        assert_eq!(a.dtheta_phi, b.dtheta_phi);
        assert_eq!(a.phi, b.phi);
    }

    #[test]
    fn gaussian_is_centred_lookahead_ahead() {
        // With p_j at c_i = p_i + L_d h(θ_i), Ψ = 0 and its gradient vanishes.
        let pp = PotentialParams::default();
        let p_i = Vector2::new(1.0, 2.0);
        let th = 0.4;
        let p_j = p_i + heading(th) * 5.0;
        let g = pp.gradient(&p_i, th, &p_j);
        assert!(g.psi.abs() < 1e-15 && g.grad_p_psi.norm() < 1e-15 && g.dtheta_psi.abs() < 1e-15);
    }
}
