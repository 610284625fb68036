"""The nominal step of the plain law in vectorised NumPy, written for speed, with the same
numbers as the Rust step.

The benchmark of `benches/lib.rs` (`chain_swarm`): a chain of n robots 4 m apart along +x,
robot k seeing robot k + 1, the last leading at 0.1 m/s; FOV R = 10 m, alpha = 45 deg,
L_d = 5 m, sigma^2 = 5 m^2, K = I, edge margin 1e-6 m, explicit Euler, dt = 0.01 s. Any graph
whose edges are sorted by (tail, head) runs (`Swarm`), with velocity or unicycle leaders
(`lattice` builds the platoon of `fov_core::formation::lattice`).

Per step, every operation on whole preallocated arrays (`out=`, no temporaries): the headings
once per robot, each edge's side distances, the FOV mask, the barrier weights as products
(2 inv^3 with inv = 1/delta, inv^3 = (inv inv) inv, as the Rust kernel computes them), the
Gaussian, the sum into the tails with np.bincount (np.add.at and, for one out-edge per robot,
a plain scatter are the measured alternatives: `--scatter`), the leaders' inputs and the Euler
update. Where the tails and the heads are each a run of consecutive robots (the chain), the
edges read the robots' arrays through views instead of gathering them with np.take (`--gather`
keeps the gathers). Each operation is the one of `crates/fov-core/src/potentials.rs`, in the same order, so
the trajectory is the Rust one bit for bit where NumPy's exp is the C library's
(`compare_peers.py` checks it, with the C library's exp where it is not: `EXP`).

The FOV test after a step (edge losses, by true positions) is the mask of the next step at the
same state: it is computed once, at the start of each step, and counted there for the step
before (the Rust step likewise keeps the next step's first edge evaluation from its FOV test);
the last step's test is taken after the loop.

    python3 benches/numpy_step.py [ROBOTS] [STEPS] [--scatter bincount|add.at|assign] [--gather]
"""

import math
import sys
import time

import numpy as np

RANGE_M, ALPHA = 10.0, math.pi / 4
LD, S2, DT, MARGIN, KP, KTH = 5.0, 5.0, 0.01, 1e-6, 1.0, 1.0
SA, CA = math.sin(ALPHA), math.cos(ALPHA)
DEPTH = RANGE_M * CA

# The exponential of the Gaussian term, `EXP(x, out=y)`: NumPy's. On processors with AVX-512
# NumPy computes exp with kernels of its own that differ from the C library's in the last bit
# for some arguments (Rust and Numba call the C library), so the checks against Rust set this to
# `libm_exp` there and the timings keep NumPy's.
EXP = np.exp
_MATH_EXP = np.frompyfunc(math.exp, 1, 1)


def libm_exp(x, out):
    """exp of every entry of `x` by the C library (Python's `math.exp`), into `out`."""
    out[...] = _MATH_EXP(x)
    return out


def numpy_exp_differences():
    """How many of 20 001 arguments in [-40, 0] (the Gaussian's) NumPy's exp gives other
    results for than the C library's: 0 where NumPy calls it or agrees with it."""
    probe = np.linspace(-40.0, 0.0, 20_001)
    return int(np.count_nonzero(np.exp(probe) != libm_exp(probe, np.empty_like(probe))))


def with_libm_exp_where_needed(check):
    """`check()` with `EXP` the C library's exp where NumPy's differs (saying so), then NumPy's
    again: a check against Rust compares the same functions, a timing after it NumPy's own."""
    global EXP
    differ = numpy_exp_differences()
    if differ:
        print(f"  NumPy's exp gives other last bits than the C library's on this processor"
              f" ({differ} of 20 001 probes): the check runs the NumPy step with the C"
              f" library's exp, the timings with NumPy's")
        EXP = libm_exp
    try:
        return check()
    finally:
        EXP = np.exp


def side_distances(hx, hy, rx, ry, scratch, normals, out):
    """The FOV's side normals and side distances of edges with tail headings (hx, hy) and
    r = p_head - p_tail = (rx, ry), in the operations of `potentials.rs`: n1 = sa h + ca Jh,
    n2 = sa h - ca Jh (Jh = (-h_y, h_x)) into `normals` = (n1x, n1y, n2x, n2y); delta_k = n_k . r
    for k = 1, 2 and delta_3 = R ca - h . r into `out` = (d1, d2, d3); `scratch` = (t1, t2)."""
    t1, t2 = scratch
    n1x, n1y, n2x, n2y = normals
    d1, d2, d3 = out
    np.multiply(hx, SA, out=t1)
    np.multiply(hy, CA, out=t2)
    np.subtract(t1, t2, out=n1x)
    np.add(t1, t2, out=n2x)
    np.multiply(hy, SA, out=t1)
    np.multiply(hx, CA, out=t2)
    np.add(t1, t2, out=n1y)
    np.subtract(t1, t2, out=n2y)
    for nx, ny, d in ((n1x, n1y, d1), (n2x, n2y, d2)):
        np.multiply(nx, rx, out=d)
        np.multiply(ny, ry, out=t1)
        d += t1
    np.multiply(hx, rx, out=d3)
    np.multiply(hy, ry, out=t1)
    d3 += t1
    np.subtract(DEPTH, d3, out=d3)


class Leader:
    """A leader: `velocity` (vx, vy, yaw rate) or `unicycle` (speed along the heading, turns
    [(start_s, end_s, yaw_rate)] active on start <= t < end)."""

    def __init__(self, robot, velocity=None, speed=None, turns=()):
        self.robot, self.velocity, self.speed, self.turns = robot, velocity, speed, list(turns)

    def input(self, t_s, c, s):
        """(x dot, y dot, theta dot) at t for the unit heading (c, s)."""
        if self.velocity is not None:
            return self.velocity
        w = next((r for a, b, r in self.turns if a <= t_s < b), 0.0)
        return c * self.speed, s * self.speed, w


def chain(n, spacing=4.0):
    """Poses (x, y, theta), edges (tail, head) and the leader of the benchmark chain."""
    x = np.arange(n, dtype=float) * spacing
    tail, head = np.arange(n - 1), np.arange(1, n)
    return (x, np.zeros(n), np.zeros(n)), (tail, head), [Leader(n - 1, velocity=(0.1, 0.0, 0.0))]


def turning_chain(n, spacing=4.0):
    """`turning_chain_swarm` of `benches/lib.rs`: the chain with robot k turned by 0.05 sin k rad,
    so that every heading changes in every step."""
    (x, y, _), edges, leaders = chain(n, spacing)
    th = np.array([0.05 * math.sin(k) for k in range(n)])
    return (x, y, th), edges, leaders


def lattice(n, rows, spacing, leader):
    """`fov_core::formation::lattice(n, rows, spacing, cross_links = true)`: poses and edges
    (the leader, the front robot of row 0, is robot n - 1; `leader` gives its motion)."""
    cols = -(-n // rows)
    back = n - rows * (cols - 1)
    cell = [(c, r) for c in range(cols) for r in reversed(range(back if c == 0 else rows))]

    def index(c, r):
        return back - 1 - r if c == 0 else back + (c - 1) * rows + (rows - 1 - r)

    front = cols - 1
    x = np.array([c * spacing for c, _ in cell])
    y = np.array([r * spacing / 2.0 for _, r in cell])
    th = np.array([-math.pi / 2 if (c == front and r >= 1 and cols > 1) else 0.0 for c, r in cell])
    edges = []
    for i, (c, r) in enumerate(cell):
        if c < front:
            edges.append((i, index(c + 1, r)))
            if r >= 1:
                edges.append((i, index(c + 1, r - 1)))
        elif r >= 1 and cols > 1:
            edges.append((i, index(c, r - 1)))
    edges.sort()
    tail = np.array([e[0] for e in edges])
    head = np.array([e[1] for e in edges])
    leader.robot = n - 1
    return (x, y, th), (tail, head), [leader]


class Swarm:
    """The state and every buffer of the step, allocated once."""

    def __init__(self, poses, edges, leaders, scatter="bincount", gather=False):
        x, y, th = poses
        self.x, self.y, self.th = (np.array(a, dtype=float) for a in (x, y, th))
        self.tail, self.head = (np.ascontiguousarray(a, dtype=np.intp) for a in edges)
        self.n, self.m = len(self.x), len(self.tail)
        self.leaders, self.k, self.lost = leaders, 0, 0
        if scatter == "assign" and len(np.unique(self.tail)) != self.m:
            raise ValueError("--scatter assign needs one out-edge per robot")
        self.scatter = scatter
        e = lambda: np.empty(self.m)  # noqa: E731
        self.c, self.s = np.empty(self.n), np.empty(self.n)
        (self.ct, self.st, self.rx, self.ry, self.t1, self.t2, self.n1x, self.n1y, self.n2x,
         self.n2y, self.d1, self.d2, self.d3, self.gx, self.gy, self.gth) = (e() for _ in range(16))
        self.act, self.b1 = np.empty(self.m, bool), np.empty(self.m, bool)
        # Tails and heads that are each a run of consecutive robots (the chain): views instead
        # of gathers (`slices`, on unless `gather`).
        self.slices = None
        m, t0, h0 = self.m, self.tail[0] if self.m else 0, self.head[0] if self.m else 0
        if (not gather and m and np.array_equal(self.tail, np.arange(t0, t0 + m))
                and np.array_equal(self.head, np.arange(h0, h0 + m))):
            self.slices = (slice(t0, t0 + m), slice(h0, h0 + m))
            self.ct, self.st = self.c[self.slices[0]], self.s[self.slices[0]]
        self.u = [np.zeros(self.n) for _ in range(3)]

    def _sides(self):
        """Frames, r = p_head - p_tail and the side distances at the current state; the mask."""
        np.cos(self.th, out=self.c)
        np.sin(self.th, out=self.s)
        ct, st, rx, ry, t1, t2 = self.ct, self.st, self.rx, self.ry, self.t1, self.t2
        if self.slices:
            ts, hs = self.slices
            np.subtract(self.x[hs], self.x[ts], out=rx)
            np.subtract(self.y[hs], self.y[ts], out=ry)
        else:
            np.take(self.c, self.tail, out=ct)
            np.take(self.s, self.tail, out=st)
            np.take(self.x, self.head, out=rx)
            np.take(self.x, self.tail, out=t1)
            rx -= t1
            np.take(self.y, self.head, out=ry)
            np.take(self.y, self.tail, out=t1)
            ry -= t1
        d1, d2, d3 = self.d1, self.d2, self.d3
        normals = (self.n1x, self.n1y, self.n2x, self.n2y)
        side_distances(ct, st, rx, ry, (t1, t2), normals, (d1, d2, d3))
        act, b1 = self.act, self.b1
        np.greater_equal(d1, MARGIN, out=act)
        np.greater_equal(d2, MARGIN, out=b1)
        act &= b1
        np.greater_equal(d3, MARGIN, out=b1)
        act &= b1
        return int(self.m - np.count_nonzero(act))

    def _gradient(self):
        """The tail gradients (gx, gy, gth) of every edge, zero where the edge does not act."""
        ct, st, rx, ry, t1, t2 = self.ct, self.st, self.rx, self.ry, self.t1, self.t2
        gx, gy, gth = self.gx, self.gy, self.gth
        gx.fill(0.0)
        gy.fill(0.0)
        gth.fill(0.0)
        # Side k: w = 2 inv^3 (inv = 1/delta); grad_p += w n_k, dtheta -= w (J n_k) . r.
        sides = ((self.n1x, self.n1y, self.d1), (self.n2x, self.n2y, self.d2), (None, None, self.d3))
        for nx, ny, d in sides:
            np.divide(1.0, d, out=t1)
            np.multiply(t1, t1, out=t2)
            t2 *= t1
            t2 *= 2.0
            if nx is None:  # n3 = -h, J n3 = (s, -c)
                np.multiply(ct, t2, out=d)
                gx -= d
                np.multiply(st, t2, out=d)
                gy -= d
                np.multiply(st, rx, out=t1)
                np.multiply(ct, ry, out=d)
                t1 -= d
            else:  # J n = (-ny, nx)
                np.multiply(nx, t2, out=t1)
                gx += t1
                np.multiply(ny, t2, out=t1)
                gy += t1
                np.multiply(nx, ry, out=t1)
                np.multiply(ny, rx, out=d)
                t1 -= d
            t1 *= t2
            gth -= t1
        # q = L_d h - r, G = exp(-|q|^2 / 2 sigma^2), grad_p += (G / sigma^2) q,
        # dtheta += (G / sigma^2) L_d (Jh . q). The side distances' buffers are free now.
        qx, qy, gs = self.d1, self.d2, self.d3
        np.multiply(ct, LD, out=qx)
        qx -= rx
        np.multiply(st, LD, out=qy)
        qy -= ry
        np.multiply(qx, qx, out=gs)
        np.multiply(qy, qy, out=t1)
        gs += t1
        np.divide(gs, -2.0 * S2, out=gs)
        EXP(gs, out=gs)
        gs /= S2
        np.multiply(ct, qy, out=t1)
        np.multiply(st, qx, out=t2)
        t1 -= t2
        qx *= gs
        gx += qx
        qy *= gs
        gy += qy
        gs *= LD
        gs *= t1
        gth += gs
        gx *= self.act
        gy *= self.act
        gth *= self.act

    def _update(self):
        """u = -K sum of the out-edges' gradients (+ the leaders' inputs); Euler."""
        t = self.k * DT
        for g, u, k in zip((self.gx, self.gy, self.gth), self.u, (KP, KP, KTH)):
            if self.scatter == "bincount":
                u[:] = np.bincount(self.tail, g, minlength=self.n)
            elif self.scatter == "add.at":
                u.fill(0.0)
                np.add.at(u, self.tail, g)
            elif self.slices:
                u.fill(0.0)
                u[self.slices[0]] = g
            else:
                u.fill(0.0)
                u[self.tail] = g
            u *= -k
        for ld in self.leaders:
            i = ld.robot
            for u, v in zip(self.u, ld.input(t, self.c[i], self.s[i])):
                u[i] += v
        for a, u in zip((self.x, self.y, self.th), self.u):
            u *= DT
            a += u
        self.k += 1

    def step(self):
        lost = self._sides()
        if self.k > 0:
            self.lost += lost
        self._gradient()
        self._update()

    def run(self, steps):
        for _ in range(steps):
            self.step()
        return self

    def finish(self):
        """The last step's FOV test; the edge losses so far."""
        self.lost += self._sides()
        return self.lost

    def poses(self):
        return np.stack([self.x, self.y, self.th], axis=1)


def rate(n, steps, scatter="bincount", gather=False):
    """Robot-steps/s of `steps` steps of the n-robot chain (after steps/10 warm-up steps)."""
    sw = Swarm(*chain(n), scatter=scatter, gather=gather).run(max(1, steps // 10))
    t0 = time.perf_counter()
    sw.run(steps)
    wall = time.perf_counter() - t0
    assert sw.finish() == 0
    return n * steps / wall, sw.x


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    scatter = sys.argv[sys.argv.index("--scatter") + 1] if "--scatter" in sys.argv else "bincount"
    if scatter in args:
        args.remove(scatter)
    n = int(args[0]) if args else 10_000
    steps = int(args[1]) if len(args) > 1 else 200
    gather = "--gather" in sys.argv
    r, _ = rate(n, steps, scatter, gather)
    print(f"robots={n} steps={steps} scatter={scatter} gather={gather} numpy"
          f" robot_steps_per_s={r:.4e}")
