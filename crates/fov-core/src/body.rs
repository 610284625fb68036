//! Relative (body-frame) sensing: the potentials and the law from the FOV measurement alone
//! (docs/model.md §7).
//!
//! Tail i measures its head j in its own body frame (x forward along $h(\theta_i)$, y to the left):
//!
//! $$z_{ij} = R(\theta_i)^\top (p_j - p_i), \qquad R(\theta) = \begin{pmatrix} \cos\theta & -\sin\theta \\ \sin\theta & \cos\theta \end{pmatrix}.$$
//!
//! The side distances and both potentials are functions of $z$ alone:
//!
//! $$\delta_1 = z_x \sin\alpha + z_y \cos\alpha, \quad \delta_2 = z_x \sin\alpha - z_y \cos\alpha, \quad \delta_3 = R\cos\alpha - z_x,$$
//! $$\Phi(z) = \sum_k \delta_k^{-2}, \qquad \Psi(z) = 1 - \exp\Big(-\frac{\lVert L_d e_x - z \rVert^2}{2\sigma^2}\Big),$$
//!
//! because $R(\theta_i)^\top (p_i + L_d h(\theta_i) - p_j) = L_d e_x - z$. With
//! $\partial z / \partial p_i = -R(\theta_i)^\top$ and $\partial z / \partial \theta_i = (z_y, -z_x)$,
//!
//! $$\nabla_{p_i} \bar V = -R(\theta_i) \nabla_z \bar V, \qquad \frac{\partial \bar V}{\partial \theta_i} = \nabla_z \bar V \cdot (z_y, -z_x),$$
//!
//! so the law $u_i = -K \nabla_{s_i} \sum_j k_{ij} \bar V_{ij}$ needs no absolute position, no
//! absolute heading and no neighbour broadcast: in the tail's own frame
//! $u_p^{body} = k_p \sum_j k_{ij} \nabla_z \bar V(z_{ij})$ and
//! $u_\theta = -k_\theta \sum_j k_{ij} \nabla_z \bar V(z_{ij}) \cdot (z_y, -z_x)$.

use crate::geometry::Fov;
use crate::potentials::PotentialParams;
use nalgebra::{Matrix2, Vector2};

/// $R(\theta)^\top v$ for the unit heading $h = (\cos\theta, \sin\theta)$: a world vector in the body frame.
#[inline]
pub fn body_from_world(h: Vector2<f64>, v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(h.x * v.x + h.y * v.y, -h.y * v.x + h.x * v.y)
}

/// $R(\theta) v$ for the unit heading $h$: a body vector in the world frame.
#[inline]
pub fn world_from_body(h: Vector2<f64>, v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(h.x * v.x - h.y * v.y, h.y * v.x + h.x * v.y)
}

/// Inward unit normals of the three sides in the body frame:
/// $n_1 = (\sin\alpha, \cos\alpha)$, $n_2 = (\sin\alpha, -\cos\alpha)$, $n_3 = (-1, 0)$
/// (from the sine and cosine the FOV keeps, so no trigonometry per call).
#[inline]
pub fn body_normals(fov: &Fov) -> [Vector2<f64>; 3] {
    let (s, c) = fov.sin_cos_half_aperture();
    [
        Vector2::new(s, c),
        Vector2::new(s, -c),
        Vector2::new(-1.0, 0.0),
    ]
}

/// Side distances $\delta_k = n_k \cdot z + c_k$ of a body-frame point.
#[inline]
pub fn side_distances(fov: &Fov, z: &Vector2<f64>) -> [f64; 3] {
    let n = body_normals(fov);
    let c = fov.offsets();
    [n[0].dot(z) + c[0], n[1].dot(z) + c[1], n[2].dot(z) + c[2]]
}

/// Whether the body-frame point lies in the triangle with every side distance above `margin_m`
/// (`margin_m = 0` counts the boundary as inside, as [`Fov::contains`]).
#[inline]
pub fn contains(fov: &Fov, z: &Vector2<f64>, margin_m: f64) -> bool {
    crate::geometry::inside_by_margin(&side_distances(fov, z), margin_m)
}

/// Whether a body-frame point is strictly inside $T_i$ (every $\delta_k > 0$): where a camera
/// sees its neighbour.
#[inline]
pub fn strictly_inside(fov: &Fov, z: &Vector2<f64>) -> bool {
    let d = side_distances(fov, z);
    d[0] > 0.0 && d[1] > 0.0 && d[2] > 0.0
}

/// Index of the side nearest to a body-frame point (smallest $\delta_k$; the first on ties).
#[inline]
pub fn nearest_side(fov: &Fov, z: &Vector2<f64>) -> usize {
    let d = side_distances(fov, z);
    let mut k = 0;
    for (j, &dj) in d.iter().enumerate().skip(1) {
        if dj < d[k] {
            k = j;
        }
    }
    k
}

/// $\bar V(z)$ and its body-frame gradient.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyGradient {
    /// Side distances (m).
    pub delta_m: [f64; 3],
    /// $\bar V = \Phi + \Psi$.
    pub value: f64,
    /// $\nabla_z \bar V = -\sum_k 2\delta_k^{-3} n_k - \frac{G}{\sigma^2}(L_d e_x - z)$.
    pub grad_z: Vector2<f64>,
}

/// [`PotentialParams::body_gradient`] up to the exponential
/// ([`PotentialParams::body_gradient_before_exp`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyBeforeExp {
    /// Side distances (m).
    pub delta_m: [f64; 3],
    /// $\Phi = \sum_k \delta_k^{-2}$.
    pub phi: f64,
    /// $\nabla_z \Phi$.
    pub grad_phi: Vector2<f64>,
    /// $w = L_d e_x - z$.
    pub w: Vector2<f64>,
    /// $-\lVert w\rVert^2 / 2\sigma^2$.
    pub exp_arg: f64,
}

impl BodyGradient {
    /// Smallest side distance (m).
    #[inline]
    pub fn min_delta_m(&self) -> f64 {
        self.delta_m[0].min(self.delta_m[1]).min(self.delta_m[2])
    }

    /// $\nabla_{p_i} \bar V = -R(\theta_i) \nabla_z \bar V$ in the world frame, for the tail heading `h`.
    #[inline]
    pub fn grad_p_world(&self, h: Vector2<f64>) -> Vector2<f64> {
        -world_from_body(h, self.grad_z)
    }

    /// $\partial \bar V / \partial \theta_i = \nabla_z \bar V \cdot (z_y, -z_x)$ at the point `z`.
    #[inline]
    pub fn dtheta(&self, z: &Vector2<f64>) -> f64 {
        self.grad_z.x * z.y - self.grad_z.y * z.x
    }
}

impl PotentialParams {
    /// $\bar V(z)$ and $\nabla_z \bar V$ at the body-frame measurement `z` (module docs).
    ///
    /// The MATLAB far-side factor does not exist in this form (it breaks the potential
    /// structure the body-frame law relies on); scenarios refuse the combination.
    #[inline]
    pub fn body_gradient(&self, z: &Vector2<f64>) -> BodyGradient {
        let pre = self.body_gradient_before_exp(z);
        self.body_gradient_after_exp(&pre, pre.exp_arg.exp())
    }

    /// The part of [`PotentialParams::body_gradient`] before the exponential: the barrier
    /// terms $\Phi$, $\nabla_z\Phi = -\sum_k 2\delta_k^{-3} n_k$, the side distances, $w = L_d
    /// e_x - z$ and the exponent $-\lVert w\rVert^2 / 2\sigma^2$. Split there so that a caller
    /// can evaluate many edges' exponentials at once; with
    /// [`PotentialParams::body_gradient_after_exp`] the same operations in the same order.
    #[inline(always)]
    pub fn body_gradient_before_exp(&self, z: &Vector2<f64>) -> BodyBeforeExp {
        let n = body_normals(&self.fov);
        let c = self.fov.offsets();
        let mut delta = [0.0; 3];
        let mut value = 0.0;
        let mut grad = Vector2::zeros();
        for k in 0..3 {
            let d = n[k].dot(z) + c[k];
            delta[k] = d;
            let inv = 1.0 / d;
            let inv2 = inv * inv;
            value += inv2;
            grad -= n[k] * (2.0 * inv2 * inv);
        }
        let w = Vector2::new(self.lookahead_m - z.x, -z.y);
        BodyBeforeExp {
            delta_m: delta,
            phi: value,
            grad_phi: grad,
            w,
            exp_arg: -w.norm_squared() / (2.0 * self.sigma_sq_m2),
        }
    }

    /// The rest of [`PotentialParams::body_gradient`] from $G = \exp$(`pre.exp_arg`):
    /// $\bar V = \Phi + 1 - G$ and $\nabla_z \bar V = \nabla_z\Phi - w\,G/\sigma^2$.
    #[inline(always)]
    pub fn body_gradient_after_exp(&self, pre: &BodyBeforeExp, g: f64) -> BodyGradient {
        BodyGradient {
            delta_m: pre.delta_m,
            value: pre.phi + (1.0 - g),
            grad_z: pre.grad_phi - pre.w * (g / self.sigma_sq_m2),
        }
    }

    /// $\nabla_z^2 \bar V = \sum_k 6\delta_k^{-4} n_k n_k^\top + \frac{G}{\sigma^2}\big(I - \frac{w w^\top}{\sigma^2}\big)$, $w = L_d e_x - z$.
    pub fn body_hessian(&self, z: &Vector2<f64>) -> Matrix2<f64> {
        let n = body_normals(&self.fov);
        let c = self.fov.offsets();
        let mut h = Matrix2::zeros();
        for k in 0..3 {
            let d = n[k].dot(z) + c[k];
            let inv2 = 1.0 / (d * d);
            h += n[k] * n[k].transpose() * (6.0 * inv2 * inv2);
        }
        let w = Vector2::new(self.lookahead_m - z.x, -z.y);
        let s2 = self.sigma_sq_m2;
        let g = (-w.norm_squared() / (2.0 * s2)).exp();
        h + (Matrix2::identity() - w * w.transpose() / s2) * (g / s2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::heading;
    use proptest::prelude::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / (1.0 + a.abs().max(b.abs()))
    }

    /// A tail pose and a head strictly inside its FOV (margin 0.3 m).
    fn config() -> impl Strategy<Value = (Vector2<f64>, f64, Vector2<f64>)> {
        (
            -20.0..20.0f64,
            -20.0..20.0f64,
            -3.1..3.1f64,
            0.05..0.95f64,
            -0.95..0.95f64,
        )
            .prop_filter_map("head not inside", |(x, y, th, fa, fb)| {
                let fov = Fov::default();
                let a = fa * fov.depth_m();
                let b = fb * a * fov.half_aperture_rad().tan();
                let p_i = Vector2::new(x, y);
                let p_j = p_i + world_from_body(heading(th), Vector2::new(a, b));
                fov.contains(&p_i, th, &p_j, 0.3).then_some((p_i, th, p_j))
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

        /// ∇_z V̄ and ∇²_z V̄ against central differences of V̄(z) and of ∇_z V̄.
        #[test]
        fn body_gradient_and_hessian_match_differences((p_i, th, p_j) in config()) {
            let pp = PotentialParams::default();
            let z = body_from_world(heading(th), p_j - p_i);
            let g = pp.body_gradient(&z);
            let hs = pp.body_hessian(&z);
            let h = 1e-6;
            for ax in 0..2 {
                let mut e = Vector2::zeros();
                e[ax] = h;
                let fd = (pp.body_gradient(&(z + e)).value - pp.body_gradient(&(z - e)).value) / (2.0 * h);
                prop_assert!(rel(fd, g.grad_z[ax]) < 1e-6, "∂z[{}]: {} vs {}", ax, fd, g.grad_z[ax]);
                let gp = pp.body_gradient(&(z + e)).grad_z;
                let gm = pp.body_gradient(&(z - e)).grad_z;
                for row in 0..2 {
                    let fdh = (gp[row] - gm[row]) / (2.0 * h);
                    prop_assert!(rel(fdh, hs[(row, ax)]) < 1e-5);
                }
            }
        }

        /// The body-frame value, the world gradient −R∇_z V̄ and ∂θ = ∇_z V̄·(z_y, −z_x) equal
        /// the world-frame potentials, and the world gradients match differences of V̄(z(s_i)).
        #[test]
        fn body_form_equals_world_form((p_i, th, p_j) in config()) {
            let pp = PotentialParams::default();
            let hd = heading(th);
            let z = body_from_world(hd, p_j - p_i);
            let b = pp.body_gradient(&z);
            let w = pp.gradient(&p_i, th, &p_j);
            prop_assert!(rel(b.value, w.value()) < 1e-12);
            let gp = b.grad_p_world(hd);
            prop_assert!((gp - w.grad_p()).norm() < 1e-10 * (1.0 + w.grad_p().norm()));
            prop_assert!(rel(b.dtheta(&z), w.dtheta()) < 1e-10);
            for k in 0..3 {
                prop_assert!((b.delta_m[k] - w.delta_m[k]).abs() < 1e-12);
            }
            // Finite differences of V̄(z(p_i, θ_i)) in the tail's state.
            let v = |p: Vector2<f64>, t: f64| pp.body_gradient(&body_from_world(heading(t), p_j - p)).value;
            let h = 1e-6;
            let ex = Vector2::new(h, 0.0);
            let ey = Vector2::new(0.0, h);
            prop_assert!(rel((v(p_i + ex, th) - v(p_i - ex, th)) / (2.0 * h), gp.x) < 1e-6);
            prop_assert!(rel((v(p_i + ey, th) - v(p_i - ey, th)) / (2.0 * h), gp.y) < 1e-6);
            prop_assert!(rel((v(p_i, th + h) - v(p_i, th - h)) / (2.0 * h), b.dtheta(&z)) < 1e-6);
        }
    }

    #[test]
    fn frames_and_sides_are_consistent() {
        let fov = Fov::default();
        let h = heading(0.7);
        let v = Vector2::new(1.5, -0.25);
        assert!((world_from_body(h, body_from_world(h, v)) - v).norm() < 1e-15);
        // δ1 vanishes on the right side (z_y = −z_x tan α), δ2 on the left side.
        let near_left = Vector2::new(5.0, 4.9);
        assert_eq!(nearest_side(&fov, &near_left), 1);
        let near_right = Vector2::new(5.0, -4.9);
        assert_eq!(nearest_side(&fov, &near_right), 0);
        let near_far = Vector2::new(7.0, 0.0);
        assert_eq!(nearest_side(&fov, &near_far), 2);
        assert!(contains(&fov, &Vector2::new(3.0, 0.0), 1e-6));
        assert!(!contains(&fov, &Vector2::new(-0.1, 0.0), 0.0));
    }
}
