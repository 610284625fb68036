"""The nominal chain step of `benches/lib.rs` (`chain_swarm`) in vectorised NumPy.

Chain of n robots 4 m apart along +x, robot k sees robot k + 1, the last leads at 0.1 m/s; FOV
R = 10 m, alpha = 45 deg, L_d = 5 m, sigma^2 = 5 m^2, K = I, explicit Euler, dt = 0.01 s. Per step:
headings once per robot, every edge's side distances, mask, barrier and Gaussian gradients as
whole-array operations, and the scatter into the tails with np.bincount. The FOV test after the
step (edge losses) is included, as in the Rust step.

    python3 benches/numpy_step.py [ROBOTS] [STEPS]
"""

import sys
import time

import numpy as np

R, ALPHA, LD, S2, DT, MARGIN = 10.0, np.pi / 4, 5.0, 5.0, 0.01, 1e-6
SA, CA = np.sin(ALPHA), np.cos(ALPHA)
DEPTH = R * CA


def chain(n):
    x = np.arange(n, dtype=float) * 4.0
    return x, np.zeros(n), np.zeros(n), np.arange(n - 1), np.arange(1, n)


def step(x, y, th, tail, head, n):
    c, s = np.cos(th), np.sin(th)
    ct, st = c[tail], s[tail]
    rx, ry = x[head] - x[tail], y[head] - y[tail]
    # Inward normals n1, n2, n3 = R(theta)[sa, ca], R(theta)[sa, -ca], -h and their distances.
    n1x, n1y = ct * SA - st * CA, st * SA + ct * CA
    n2x, n2y = ct * SA + st * CA, st * SA - ct * CA
    d1 = n1x * rx + n1y * ry
    d2 = n2x * rx + n2y * ry
    d3 = DEPTH - (ct * rx + st * ry)
    act = (d1 > MARGIN) & (d2 > MARGIN) & (d3 > MARGIN)
    w1, w2, w3 = 2.0 / d1**3, 2.0 / d2**3, 2.0 / d3**3
    gx = w1 * n1x + w2 * n2x - w3 * ct
    gy = w1 * n1y + w2 * n2y - w3 * st
    # d delta_k / d theta = (J n_k) . r
    gth = -(w1 * (-n1y * rx + n1x * ry) + w2 * (-n2y * rx + n2x * ry) + w3 * (st * rx - ct * ry))
    qx, qy = -rx + LD * ct, -ry + LD * st
    gs = np.exp(-(qx * qx + qy * qy) / (2.0 * S2)) / S2
    gx += gs * qx
    gy += gs * qy
    gth += gs * LD * (-st * qx + ct * qy)
    gx, gy, gth = gx * act, gy * act, gth * act
    ux = -np.bincount(tail, gx, minlength=n)
    uy = -np.bincount(tail, gy, minlength=n)
    uw = -np.bincount(tail, gth, minlength=n)
    ux[n - 1] += 0.1
    x += DT * ux
    y += DT * uy
    th += DT * uw
    # Edge losses at the new state, by true positions.
    c, s = np.cos(th[tail]), np.sin(th[tail])
    rx, ry = x[head] - x[tail], y[head] - y[tail]
    a = c * rx + s * ry
    b = -s * rx + c * ry
    inside = (a * SA + b * CA > MARGIN) & (a * SA - b * CA > MARGIN) & (DEPTH - a > MARGIN)
    return int((~inside).sum())


def rate(n, steps):
    x, y, th, tail, head = chain(n)
    for _ in range(max(1, steps // 10)):
        step(x, y, th, tail, head, n)
    t0 = time.perf_counter()
    lost = 0
    for _ in range(steps):
        lost += step(x, y, th, tail, head, n)
    wall = time.perf_counter() - t0
    assert lost == 0
    return n * steps / wall, x


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    r, _ = rate(n, steps)
    print(f"robots={n} steps={steps} numpy robot_steps_per_s={r:.4e}")
