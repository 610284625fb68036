//! The triangular field of view $T_i$ (docs/model.md §1).
//!
//! The apex sits at the robot position $p_i$; the two lateral sides have length $R$ and make the
//! half-aperture $\alpha$ with the heading $h(\theta_i) = (\cos\theta_i, \sin\theta_i)$. In the body frame
//! of robot i, a neighbour at $(a, b) = R(\theta_i)^\top (p_j - p_i)$ has the signed perpendicular
//! distances
//!
//! $$\delta_1 = a \sin\alpha + b \cos\alpha, \qquad \delta_2 = a \sin\alpha - b \cos\alpha, \qquad \delta_3 = R \cos\alpha - a$$
//!
//! to the right side ($v_1 v_2$), the left side ($v_1 v_3$) and the far side ($v_2 v_3$), each positive on
//! the inner side, so $p_j \in T_i \iff \min_k \delta_k > 0$. In world form
//! $\delta_k = n_k(\theta_i) \cdot (p_j - p_i) + c_k$ with the inward unit normals $n_k$ and
//! $c = (0, 0, R \cos\alpha)$.

use crate::error::{ConfigError, positive};
use nalgebra::Vector2;

/// Rotation by a quarter turn, J = [[0, −1], [1, 0]]: ∂/∂θ R(θ)v = J R(θ)v.
#[inline]
pub fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// Whether side distances δ = (δ1, δ2, δ3) put a point inside a triangle with every side
/// distance at least `margin_m`: the test of [`Fov::contains`] for a caller that has δ.
#[inline(always)]
pub fn inside_by_margin(delta_m: &[f64; 3], margin_m: f64) -> bool {
    delta_m[0] >= margin_m && delta_m[1] >= margin_m && delta_m[2] >= margin_m
}

/// Unit heading h(θ) = (cos θ, sin θ).
#[inline]
pub fn heading(theta_rad: f64) -> Vector2<f64> {
    let (s, c) = theta_rad.sin_cos();
    Vector2::new(c, s)
}

/// Triangle FOV parameters (validated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fov {
    range_m: f64,
    half_aperture_rad: f64,
    sin_a: f64,
    cos_a: f64,
}

impl Default for Fov {
    /// R = 10 m, α = 45° (the authors' values).
    fn default() -> Self {
        Self::new(10.0, std::f64::consts::FRAC_PI_4).expect("default FOV is valid")
    }
}

impl Fov {
    /// A triangle with lateral sides `range_m` (R) and half-aperture `half_aperture_rad` (α).
    ///
    /// R must be finite and positive, α in (0, π/2).
    pub fn new(range_m: f64, half_aperture_rad: f64) -> Result<Self, ConfigError> {
        positive("range_m", range_m)?;
        if !(half_aperture_rad.is_finite()
            && half_aperture_rad > 0.0
            && half_aperture_rad < std::f64::consts::FRAC_PI_2)
        {
            return Err(ConfigError::new(
                "half_aperture_rad",
                "a half-aperture in (0, π/2) rad, i.e. (0°, 90°)",
                half_aperture_rad,
            ));
        }
        let (sin_a, cos_a) = half_aperture_rad.sin_cos();
        Ok(Self {
            range_m,
            half_aperture_rad,
            sin_a,
            cos_a,
        })
    }

    /// Length R of the two lateral sides.
    pub fn range_m(&self) -> f64 {
        self.range_m
    }

    /// Half-aperture α.
    pub fn half_aperture_rad(&self) -> f64 {
        self.half_aperture_rad
    }

    /// $(\sin\alpha, \cos\alpha)$, computed once when the FOV is built (the same numbers as
    /// `half_aperture_rad().sin_cos()`).
    #[inline]
    pub fn sin_cos_half_aperture(&self) -> (f64, f64) {
        (self.sin_a, self.cos_a)
    }

    /// Depth of the triangle along its axis, R cos α (distance of the far side from the apex).
    pub fn depth_m(&self) -> f64 {
        self.range_m * self.cos_a
    }

    /// Inward unit normals n_1, n_2, n_3 of the three sides for heading θ.
    ///
    /// n1 = R(θ)[sin α, cos α], n2 = R(θ)[sin α, −cos α], n3 = −h(θ).
    #[inline]
    pub fn normals(&self, theta_rad: f64) -> [Vector2<f64>; 3] {
        self.normals_at_heading(heading(theta_rad))
    }

    /// [`Fov::normals`] from the unit heading $h = (\cos\theta, \sin\theta)$ (world frame), for
    /// callers that compute the trigonometry once per robot.
    #[inline]
    pub fn normals_at_heading(&self, h: Vector2<f64>) -> [Vector2<f64>; 3] {
        let l = perp(h);
        [
            h * self.sin_a + l * self.cos_a,
            h * self.sin_a - l * self.cos_a,
            -h,
        ]
    }

    /// Offsets c = (0, 0, R cos α) of δ_k = n_k·r + c_k.
    #[inline]
    pub fn offsets(&self) -> [f64; 3] {
        [0.0, 0.0, self.depth_m()]
    }

    /// Signed distances (δ1, δ2, δ3) of `p_j` from the three sides of robot i's triangle.
    #[inline]
    pub fn side_distances(
        &self,
        p_i: &Vector2<f64>,
        theta_i_rad: f64,
        p_j: &Vector2<f64>,
    ) -> [f64; 3] {
        self.side_distances_at_heading(p_i, heading(theta_i_rad), p_j)
    }

    /// [`Fov::side_distances`] with the tail's unit heading `h_i` = h(θ_i) given (world frame).
    #[inline]
    pub fn side_distances_at_heading(
        &self,
        p_i: &Vector2<f64>,
        h_i: Vector2<f64>,
        p_j: &Vector2<f64>,
    ) -> [f64; 3] {
        let r = p_j - p_i;
        let n = self.normals_at_heading(h_i);
        let c = self.offsets();
        [
            n[0].dot(&r) + c[0],
            n[1].dot(&r) + c[1],
            n[2].dot(&r) + c[2],
        ]
    }

    /// Whether p_j lies inside T_i with every side distance above `margin_m`.
    ///
    /// `margin_m = 0` counts the boundary as inside (MATLAB's `inpolygon`); the barrier Φ is
    /// infinite there, so the control laws use a small positive margin.
    #[inline]
    pub fn contains(
        &self,
        p_i: &Vector2<f64>,
        theta_i_rad: f64,
        p_j: &Vector2<f64>,
        margin_m: f64,
    ) -> bool {
        self.contains_at_heading(p_i, heading(theta_i_rad), p_j, margin_m)
    }

    /// [`Fov::contains`] with the tail's unit heading `h_i` = h(θ_i) given (world frame).
    #[inline]
    pub fn contains_at_heading(
        &self,
        p_i: &Vector2<f64>,
        h_i: Vector2<f64>,
        p_j: &Vector2<f64>,
        margin_m: f64,
    ) -> bool {
        inside_by_margin(&self.side_distances_at_heading(p_i, h_i, p_j), margin_m)
    }

    /// World-frame vertices v1 (apex), v2 (right corner), v3 (left corner).
    pub fn vertices(&self, p_i: &Vector2<f64>, theta_i_rad: f64) -> [Vector2<f64>; 3] {
        let h = heading(theta_i_rad);
        let l = perp(h);
        let fwd = h * (self.range_m * self.cos_a);
        let side = l * (self.range_m * self.sin_a);
        [*p_i, p_i + fwd - side, p_i + fwd + side]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_euclidean_distances_to_the_side_lines() {
        let fov = Fov::default();
        let p_i = Vector2::new(1.0, -2.0);
        let th = 0.7;
        let v = fov.vertices(&p_i, th);
        let p_j = Vector2::new(4.0, 1.5);
        let d = fov.side_distances(&p_i, th, &p_j);
        let line_dist = |a: Vector2<f64>, b: Vector2<f64>| {
            let t = b - a;
            (t.x * (p_j - a).y - t.y * (p_j - a).x).abs() / t.norm()
        };
        assert!((d[0].abs() - line_dist(v[0], v[1])).abs() < 1e-12);
        assert!((d[1].abs() - line_dist(v[0], v[2])).abs() < 1e-12);
        assert!((d[2].abs() - line_dist(v[1], v[2])).abs() < 1e-12);
        // Vertices lie on their sides.
        let dv2 = fov.side_distances(&p_i, th, &v[1]);
        assert!(dv2[0].abs() < 1e-12 && dv2[2].abs() < 1e-12 && dv2[1] > 0.0);
    }

    #[test]
    fn inside_test_matches_body_frame_description() {
        // Inside iff 0 <= a <= R cos α and |b| <= a tan α.
        let fov = Fov::default();
        let depth = fov.depth_m();
        for &(a, b, inside) in &[
            (3.0, 0.0, true),
            (3.0, 2.9, true),
            (3.0, 3.1, false),
            (7.0, 0.0, true),
            (7.2, 0.0, false),
            (-0.1, 0.0, false),
            (depth - 1e-9, 0.0, true),
        ] {
            assert_eq!(
                fov.contains(&Vector2::zeros(), 0.0, &Vector2::new(a, b), 0.0),
                inside,
                "({a}, {b})"
            );
        }
    }

    #[test]
    fn rejects_bad_geometry() {
        assert!(Fov::new(0.0, 0.5).is_err());
        assert!(Fov::new(f64::NAN, 0.5).is_err());
        assert!(Fov::new(10.0, 1.6).is_err());
        let e = Fov::new(-1.0, 0.5).unwrap_err();
        assert_eq!(e.field, "range_m");
    }
}
