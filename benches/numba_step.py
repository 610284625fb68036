"""The nominal step of the plain law compiled with Numba (`@njit`, `fastmath=False`: IEEE
arithmetic, no contraction into fused multiply-adds), with the same numbers as the Rust step.

The swarms of `numpy_step.py` (the benchmark chain, the lattice, any graph with edges sorted
by (tail, head)). The graph is held as CSR: robot i's out-edges are `start[i]..start[i + 1]`.
One pass over the robots per step: robot i's heading once, then each out-edge's side
distances, FOV mask, barrier weights (products: 2 inv^3 with inv = 1/delta,
inv^3 = (inv inv) inv) and Gaussian, summed in registers, the leader's input and the Euler
update written to the next state's arrays (the heads read the step's start state); no
temporary arrays. Each operation is the one of `crates/fov-core/src/potentials.rs`, in the
same order, so the trajectory is the Rust one bit for bit (`compare_peers.py` checks it).

The FOV test after a step (edge losses) is the mask of the next pass at the same state: each
pass counts the edges outside for the step before, and `finish` tests the last state.
`parallel=True` (`prange` over the robots, Numba's threads) is the two-thread variant.

    OMP_WAIT_POLICY=passive python3 benches/numba_step.py [ROBOTS] [STEPS] [THREADS]

(`OMP_WAIT_POLICY=passive`: on shared cores the default spinning made two threads 5-15x slower
than one here.)
"""

import math
import pathlib
import sys
import time

import numba
import numpy as np
from numba import njit, prange

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from numpy_step import CA, DEPTH, DT, KP, KTH, LD, MARGIN, S2, SA, chain  # noqa: E402


def _make(parallel):
    rng = prange if parallel else range

    @njit(fastmath=False, parallel=parallel, cache=False)
    def step(x, y, th, xn, yn, thn, start, head, lead, lead_u, lead_speed):
        """One Euler step from (x, y, th) into (xn, yn, thn); the edges outside the FOV at
        (x, y, th). `lead[i]`: 0 follower, 1 velocity leader with input `lead_u[i]`, 2
        unicycle at `lead_speed[i]` with yaw rate `lead_u[i, 2]`."""
        n = x.shape[0]
        lost = 0
        for i in rng(n):
            c = math.cos(th[i])
            s = math.sin(th[i])
            n1x = c * SA - s * CA
            n1y = s * SA + c * CA
            n2x = c * SA + s * CA
            n2y = s * SA - c * CA
            bx = 0.0
            by = 0.0
            bt = 0.0
            out = 0
            for e in range(start[i], start[i + 1]):
                j = head[e]
                rx = x[j] - x[i]
                ry = y[j] - y[i]
                d1 = n1x * rx + n1y * ry
                d2 = n2x * rx + n2y * ry
                d3 = DEPTH - (c * rx + s * ry)
                if not (d1 >= MARGIN and d2 >= MARGIN and d3 >= MARGIN):
                    out += 1
                    continue
                inv = 1.0 / d1
                w1 = 2.0 * (inv * inv * inv)
                inv = 1.0 / d2
                w2 = 2.0 * (inv * inv * inv)
                inv = 1.0 / d3
                w3 = 2.0 * (inv * inv * inv)
                gx = n1x * w1 + n2x * w2 - c * w3
                gy = n1y * w1 + n2y * w2 - s * w3
                gt = -(w1 * (n1x * ry - n1y * rx)) - w2 * (n2x * ry - n2y * rx) - w3 * (s * rx - c * ry)
                qx = c * LD - rx
                qy = s * LD - ry
                gs = math.exp((qx * qx + qy * qy) / (-2.0 * S2)) / S2
                bx += gx + qx * gs
                by += gy + qy * gs
                bt += gt + gs * LD * (c * qy - s * qx)
            lost += out
            ux = -KP * bx
            uy = -KP * by
            ut = -KTH * bt
            if lead[i] == 1:
                ux += lead_u[i, 0]
                uy += lead_u[i, 1]
                ut += lead_u[i, 2]
            elif lead[i] == 2:
                ux += c * lead_speed[i]
                uy += s * lead_speed[i]
                ut += lead_u[i, 2]
            xn[i] = x[i] + DT * ux
            yn[i] = y[i] + DT * uy
            thn[i] = th[i] + DT * ut
        return lost

    return step


_STEP = {False: _make(False), True: _make(True)}


class Swarm:
    """The state (two copies, swapped each step), the CSR graph and the leaders' inputs."""

    def __init__(self, poses, edges, leaders, threads=1):
        x, y, th = (np.array(a, dtype=float) for a in poses)
        tail, head = (np.asarray(a, dtype=np.int64) for a in edges)
        self.n = len(x)
        assert np.all(np.diff(tail * self.n + head) > 0), "edges sorted by (tail, head)"
        self.start = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(tail, minlength=self.n), out=self.start[1:])
        self.head = np.ascontiguousarray(head)
        self.cur = [x, y, th]
        self.nxt = [np.empty(self.n) for _ in range(3)]
        self.leaders = leaders
        self.lead = np.zeros(self.n, dtype=np.int64)
        self.lead_u = np.zeros((self.n, 3))
        self.lead_speed = np.zeros(self.n)
        self.k, self.lost, self.threads = 0, 0, threads
        self.parallel = threads > 1
        for ld in leaders:
            self.lead[ld.robot] = 1 if ld.velocity is not None else 2
            if ld.velocity is not None:
                self.lead_u[ld.robot] = ld.velocity
            else:
                self.lead_speed[ld.robot] = ld.speed

    def step(self):
        t = self.k * DT
        for ld in self.leaders:
            if ld.velocity is None:
                self.lead_u[ld.robot, 2] = next((r for a, b, r in ld.turns if a <= t < b), 0.0)
        lost = _STEP[self.parallel](*self.cur, *self.nxt, self.start, self.head, self.lead,
                                    self.lead_u, self.lead_speed)
        if self.k > 0:
            self.lost += lost
        self.cur, self.nxt = self.nxt, self.cur
        self.k += 1

    def run(self, steps):
        if self.parallel:
            numba.set_num_threads(self.threads)
        for _ in range(steps):
            self.step()
        return self

    def finish(self):
        """The last step's FOV test (a step into scratch arrays); the edge losses so far."""
        k = self.k
        self.lost += _STEP[False](*self.cur, *self.nxt, self.start, self.head, self.lead,
                                  self.lead_u, self.lead_speed)
        self.k = k
        return self.lost

    def poses(self):
        return np.stack(self.cur, axis=1)


def rate(n, steps, threads=1):
    """Robot-steps/s of `steps` steps of the n-robot chain (after steps/10 warm-up steps)."""
    sw = Swarm(*chain(n), threads=threads).run(max(1, steps // 10))
    t0 = time.perf_counter()
    sw.run(steps)
    wall = time.perf_counter() - t0
    assert sw.finish() == 0
    return n * steps / wall, sw.cur[0]


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    threads = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    r, _ = rate(n, steps, threads)
    print(f"robots={n} steps={steps} threads={threads} numba robot_steps_per_s={r:.4e}")
