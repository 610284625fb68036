"""An independent check of `fov.design_observer`: the same LMI written in cvxpy and solved with
its own Clarabel build, and the H∞ norm of fov's closed loop from a dense frequency sweep."""

import numpy as np
import pytest

import fov

cp = pytest.importorskip("cvxpy")


def lmi_gains(a: float, gamma0: float):
    """Scalar observer model A = a: minimise τ subject to the bounded-real LMI with W = P K̄."""
    n, N = 1, 2
    A = a * np.eye(n)
    Ab = np.block([[A, -A], [np.zeros((n, n)), np.zeros((n, n))]])
    Cb = np.hstack([np.eye(n), np.zeros((n, n))])
    P = cp.Variable((N, N), symmetric=True)
    W = cp.Variable((N, n))
    tau = cp.Variable()
    L1 = cp.bmat([[Ab.T @ P + P @ Ab - Cb.T @ W.T - W @ Cb + np.eye(N), P], [P, -(gamma0**2) * np.eye(N)]])
    L3 = cp.bmat([[tau * np.eye(n), W.T], [W, P]])
    eps = 1e-7
    cons = [P >> eps * np.eye(N), (L1 + L1.T) / 2 << -eps * np.eye(2 * N), (L3 + L3.T) / 2 >> 0]
    cp.Problem(cp.Minimize(tau), cons).solve(solver=cp.CLARABEL)
    K = np.linalg.solve(P.value, W.value)
    return -K[n:, 0][0], K[:n, 0][0]  # (f1, f2): K̄ = [F2; −F1]


def hinf_sweep(acl: np.ndarray, cz: np.ndarray) -> float:
    """max over ω of σmax(Cz (jωI − A)⁻¹), by a log sweep refined around its peak."""
    def gain(w):
        return np.linalg.svd(cz @ np.linalg.inv(1j * w * np.eye(acl.shape[0]) - acl), compute_uv=False)[0]

    ws = np.concatenate([[0.0], np.logspace(-4, 3, 4000)])
    g = np.array([gain(w) for w in ws])
    k = int(np.argmax(g))
    lo, hi = ws[max(k - 1, 0)], ws[min(k + 1, len(ws) - 1)]
    fine = np.linspace(lo, hi, 2001)
    return max(g.max(), max(gain(w) for w in fine))


def test_gains_match_an_independent_lmi_solve():
    f1, f2 = lmi_gains(1.0, 2.0)
    d = fov.design_observer(1.0, gamma=2.0, r=0.1)
    assert d["f1"][0, 0] == pytest.approx(f1, abs=2e-4)
    assert d["f2"][0, 0] == pytest.approx(f2, abs=2e-4)
    assert f1 == pytest.approx(1.56298, abs=2e-4) and f2 == pytest.approx(3.22459, abs=2e-4)


def test_certified_gamma_matches_a_frequency_sweep():
    d = fov.design_observer(1.0, gamma=2.0, r=0.1)
    F1, F2 = d["f1"], d["f2"]
    A = np.eye(2)
    acl = np.block([[A - F2, -A], [F1, np.zeros((2, 2))]])
    kbar = np.vstack([F2, -F1])
    cb = np.hstack([np.eye(2), np.zeros((2, 2))])
    cz = np.vstack([np.eye(4), -np.sqrt(0.1) * kbar @ cb])  # o = [x; R̄^{1/2} u]
    assert hinf_sweep(acl, cz) == pytest.approx(d["gamma"], rel=1e-5)
    # Without the R̄ term the same gains give the LMI's own bound.
    assert hinf_sweep(acl, np.eye(4)) == pytest.approx(d["gamma_without_r"], rel=1e-5)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(acl)), np.sort_complex(d["closed_loop_eigs"]), atol=1e-8)
