"""Φ (side barriers) and Ψ (Gaussian quality map) with their derivatives, vectorised over numpy
arrays of configurations. Everything is evaluated by the same Rust code the simulator uses.

>>> import numpy as np, fov.potentials as P
>>> v = P.evaluate(p_i=[[0, 0]], theta_i=[0.0], p_j=[[4.0, 1.0]])
>>> v["phi"] + v["psi"]          # V̄_ij
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _fov

__all__ = ["evaluate", "phi", "psi", "value"]


def evaluate(
    p_i: Any,
    theta_i: Any,
    p_j: Any,
    *,
    range_m: float = 10.0,
    half_aperture_deg: float = 45.0,
    lookahead_m: float = 5.0,
    sigma_sq_m2: float = 5.0,
    matlab_far_side_half: bool = False,
) -> dict[str, np.ndarray]:
    """For N edges (tail pose p_i, θ_i; head position p_j) returns a dict of arrays:

    ``delta`` (N, 3) side distances; ``phi``, ``psi`` (N,); ``grad_p_phi``, ``grad_p_psi`` (N, 2)
    gradients in p_i (the gradients in p_j are their negatives); ``dtheta_phi``, ``dtheta_psi``
    (N,); ``hess_pp`` (N, 2, 2) = ∇²_{p_i p_i} V̄; ``hess_ptheta`` (N, 2) = ∂θ ∇_{p_i} V̄;
    ``hess_thetatheta`` (N,) = ∂²V̄/∂θ².

    A head on or outside the tail's triangle (some ``delta`` ≤ 0) has Φ = +∞, the barrier, and
    non-finite derivatives: select the edges with ``delta.min(axis=1) > 0`` before using them.
    """
    return _fov.potentials(
        p_i, theta_i, p_j, range_m, half_aperture_deg, lookahead_m, sigma_sq_m2, matlab_far_side_half
    )


def phi(p_i: Any, theta_i: Any, p_j: Any, **params: Any) -> np.ndarray:
    """Φ_ij = Σ_k δ_k⁻²."""
    return evaluate(p_i, theta_i, p_j, **params)["phi"]


def psi(p_i: Any, theta_i: Any, p_j: Any, **params: Any) -> np.ndarray:
    """Ψ_ij = 1 − exp(−‖p_i + L_d h(θ_i) − p_j‖² / (2σ²))."""
    return evaluate(p_i, theta_i, p_j, **params)["psi"]


def value(p_i: Any, theta_i: Any, p_j: Any, **params: Any) -> np.ndarray:
    """V̄_ij = Φ_ij + Ψ_ij."""
    v = evaluate(p_i, theta_i, p_j, **params)
    out: np.ndarray = v["phi"] + v["psi"]
    return out
