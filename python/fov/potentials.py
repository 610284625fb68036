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
from ._fov import FovError

__all__ = ["evaluate", "phi", "psi", "value"]


def _as(name: str, x: Any, tail: tuple[int, ...]) -> np.ndarray:
    if x is None or isinstance(x, (str, bytes)):
        raise FovError(f"{name}: expected an array of real numbers, found {x!r}")
    try:
        raw = np.asarray(x)
        if np.iscomplexobj(raw):
            # numpy would drop the imaginary parts with only a warning.
            raise FovError(f"{name}: expected real numbers, found a complex array")
        a = np.ascontiguousarray(raw.astype("<f8"))
    except (TypeError, ValueError) as e:
        raise FovError(f"{name}: expected an array of real numbers, found {type(x).__name__} ({e})") from None
    if a.shape[1:] != tail or a.ndim != 1 + len(tail):
        want = "(N" + "".join(f", {t}" for t in tail) + ")"
        raise FovError(f"{name}: expected an array of shape {want}, found shape {a.shape}")
    if not np.isfinite(a).all():
        raise FovError(f"{name}: expected finite values, found NaN or infinity")
    return a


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
    from ._sim import _bool_arg

    pi = _as("p_i", _atleast(p_i, 2), (2,))
    th = _as("theta_i", _atleast(theta_i, 1), ())
    pj = _as("p_j", _atleast(p_j, 2), (2,))
    params = {
        name: _real(name, v)
        for name, v in [
            ("range_m", range_m),
            ("half_aperture_deg", half_aperture_deg),
            ("lookahead_m", lookahead_m),
            ("sigma_sq_m2", sigma_sq_m2),
        ]
    }
    far_side_half = _bool_arg("matlab_far_side_half", matlab_far_side_half)
    n = pi.shape[0]
    if th.shape[0] != n or pj.shape[0] != n:
        raise FovError(f"p_i, theta_i, p_j: expected the same N, found {n}, {th.shape[0]}, {pj.shape[0]}")
    out = _fov.potentials(
        pi.tobytes(), th.tobytes(), pj.tobytes(), n,
        params["range_m"], params["half_aperture_deg"], params["lookahead_m"], params["sigma_sq_m2"],
        far_side_half,
    )
    return {k: np.frombuffer(b, dtype="<f8").reshape(shape).copy() for k, (b, shape) in out.items()}


def _atleast(x: Any, ndim: int) -> Any:
    """``x`` with leading axes added up to ``ndim`` (left alone when it is not array-like, for
    :func:`_as` to refuse by name)."""
    if x is None or isinstance(x, (str, bytes)):
        return x
    try:
        return np.atleast_2d(x) if ndim == 2 else np.atleast_1d(x)
    except (TypeError, ValueError):
        return x


def _real(name: str, v: Any) -> float:
    """A real-number keyword as a float (the native side checks its range), or FovError naming
    it: a string or a bool is refused rather than converted."""
    from ._sim import _is_real

    if not _is_real(v):
        raise FovError(f"{name}: expected a number, found {v!r}")
    return float(v)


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
