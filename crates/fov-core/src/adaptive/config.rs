//! Parameters of the adaptive law: the cancellation mode and the projection bounds of k.

/// How the cancellation term w_ij of k̇_ij = −∂F/∂k_ij + w_ij is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WMode {
    /// w = c/α exactly as the paper writes it; |α| below the singularity tolerance is an error.
    Paper,
    /// w = c·α/(α² + ε), then |w| ≤ w_max (default).
    Regularized,
    /// w = 0: plain gradient descent on F.
    Off,
}

/// Parameters of the adaptive law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveConfig {
    /// Cancellation mode.
    pub mode: WMode,
    /// Lower projection bound of k_ij.
    pub k_min: f64,
    /// Upper projection bound of k_ij.
    pub k_max: f64,
    /// Initial gain k_ij(0).
    pub k_initial: f64,
    /// Tikhonov weight: ε = eps_alpha·(1 + V̄_ij²). The default 1e-10 keeps the relative bias
    /// ε/α² of the cancellation below 1e-8 wherever |α| > 1e-1·(1 + V̄), while |w| stays bounded
    /// (by the clamp) as α → 0. A weight of 1e-6 leaves a 1e-5 relative bias on typical runs.
    pub eps_alpha: f64,
    /// Clamp on |w_ij|.
    pub w_max: f64,
    /// `paper` mode: |α_ij| at or below this is reported as a singularity.
    pub alpha_singular_tol: f64,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        Self {
            mode: WMode::Regularized,
            k_min: 0.05,
            k_max: 20.0,
            k_initial: 1.0,
            eps_alpha: 1e-10,
            w_max: 100.0,
            alpha_singular_tol: 1e-9,
        }
    }
}
