"""The full step (adaptive gains, resilient observer, faults) in vectorised NumPy, written for
speed, with the numbers of the Rust step.

The benchmark of `benches/lib.rs` (`full_swarm_with(n, monitor = false)`): a chain of n robots
4 m apart along +x, robot k seeing robot k + 1, the last leading at 0.1 m/s; FOV R = 10 m,
alpha = 45 deg, L_d = 5 m, sigma^2 = 5 m^2, k_p = k_theta = 1, edge margin 1e-6 m; an actuator
fault 1.5 sin(2 pi t) on both axes of every follower and a sensor ramp 0.2 t on both axes of
every 10th robot; the resilient observer with F1 = -F2 = -2 I (reading (b): the robot is driven
by u_bar); adaptive gains in the regularized mode (k(0) = 1, eps_alpha = 1e-10, w_max = 100,
projected onto [0.05, 20] after each step); explicit Euler, dt = 0.01 s. Any graph whose edges
are sorted by (tail, head) runs (`FullSwarm`), with any out-degrees, one velocity leader and
faults of the signals `Sine`, `Ramp` and `Constant`. F1 and F2 are 2x2 matrices; the diagonal
ones (the default) are what `compare_full.py` checks against Rust.

The state is s_v = (x_v, y_v, theta_v) per robot, k_e per edge, and the observer's p_bar_v and
delta_hat_v per robot. One step at t = k dt, on whole preallocated arrays (`out=`, in-place):

1. Faults at t: delta^u_i(t) (actuator) and delta^p_i(t) (sensor), each signal once.
2. The law reads the estimates: per edge e = (i, j), r = p_bar_j - p_bar_i and the tail's
   heading h_i = (cos theta_i, sin theta_i); the normals n_1 = sin(a) h + cos(a) Jh,
   n_2 = sin(a) h - cos(a) Jh, n_3 = -h (Jh = (-h_y, h_x)); the side distances
   delta_k = n_k . r (+ R cos a for k = 3); the FOV mask min_k delta_k >= margin (the edges
   that act in this step).
3. The edge kernel with its Hessian blocks (`potentials.rs`, `hessian_before_exp` and
   `hessian_after_exp`), with inv = 1/delta_k, inv^2 = inv inv, inv^3 = inv^2 inv,
   inv^4 = inv^2 inv^2 (products, as Rust computes them), J n_k . r = dd_k:

       Phi = sum inv^2,   grad_p Phi = sum 2 inv^3 n_k,   d_theta Phi = -sum 2 inv^3 dd_k,
       H_pp Phi = sum 6 inv^4 n_k n_k^T,
       H_ptheta Phi = sum (-6 inv^4 dd_k n_k + 2 inv^3 J n_k),
       q = L_d h - r,  G = exp(-|q|^2 / (2 sigma^2)),  gs = G / sigma^2,
       grad_p = grad_p Phi + gs q,   d_theta = d_theta Phi + gs L_d (Jh . q),
       H_pp = H_pp Phi + gs (I - q q^T / sigma^2),
       H_ptheta = H_ptheta Phi + gs (L_d Jh - q L_d (Jh . q) / sigma^2),
       V_bar = Phi + (1 - G).

   The edge model of the adaptive law: m = -k_p grad_p, D = -k_p H_pp, tau = -k_p H_ptheta,
   q_m = p_bar_i - p_bar_j.
4. Per robot: (B+ xi)_i = sum over acting out-edges of k_e grad_e (np.bincount, which adds in
   the edges' order, from 0); u = (-k_p (B+ xi)^xy, -k_theta (B+ xi)^theta) + the leader's
   input; p_dot = u^xy + delta^u; the observer e~ = (p + delta^p) - p_bar - delta_hat,
   p_bar_dot = u^xy + (F1 + F2) e~, delta_hat_dot = -F1 e~; the law's rate
   s_dot = (p_bar_dot, theta_dot).
5. The adaptive law (`adaptive/reference.rs`; formulas in `adaptive/mod.rs`): per tail i,
   u_bar_i = sum_j k_ij m_ij; per out-edge h of i, with qq = |q|^2, A x = q (q . x) / qq:
   r = A u_bar - m_h, rho = A r, g_A = [r (q.u) + u (r.q)]/qq - q 2 (q.u)(r.q)/qq^2 (all 0 but
   r = -m_h when |q| < 1e-9); dF/dk_ij += rho . m_ij over the pairs (h, j) of one tail;
   grad_{p_i} F += g_A - D_h^T r + sum_j k_j D_j^T rho, d_theta_i F += -tau_h . r
   + sum_j k_j tau_j . rho, grad_{p_h} F += D_h^T r - g_A, grad_{p_j} F -= k_j D_j^T rho;
   beta_v = -grad_{s_v} F . s_dot_v; per edge alpha = V_bar + dF/dk, gamma = V_bar dF/dk,
   c = gamma + beta_i/deg_i + beta_j/deg_j, w = c alpha / (alpha^2 + eps (1 + V_bar^2)) clamped
   to |w| <= w_max, k_dot = -dF/dk + w (0 on edges that do not act).
6. Euler, s + dt s_dot, k + dt k_dot (then k projected onto [k_min, k_max]), p_bar + dt
   p_bar_dot, delta_hat + dt delta_hat_dot; the headings of the new state; the FOV test of the
   new state by the true positions, which counts the edges lost in the step.

Every sum runs in the order the Rust law takes it: the sums into robots of terms from several
edges (u_bar, grad_s F, dF/dk) are np.bincount over a sequence of terms laid out once in the
order of the Rust loops, so that each bin adds its terms in that order starting from 0. Each
product and sum is the Rust one (a - b for a + (-b), (-a) b for -(a b), which IEEE 754 makes
equal), so the trajectory agrees with the Rust step bit for bit with the C library's exp
(`compare_full.py` checks it, substituting that exp where NumPy's differs: `numpy_step.EXP`).
The Lyapunov monitor is not computed (the Rust step runs with `no-monitor`).

    python3 benches/numpy_full.py [ROBOTS] [STEPS]
"""

import math
import sys
import time

import numpy as np

import numpy_step
from numpy_step import side_distances

LD, S2, DT, MARGIN, KP, KTH = 5.0, 5.0, 0.01, 1e-6, 1.0, 1.0
Q_NORM_MIN_M = 1e-9
# The default `AdaptiveConfig` (mode "regularized") and `ObserverConfig` (F1 = -F2 = -2 I).
K_MIN, K_MAX, K_INITIAL, EPS_ALPHA, W_MAX = 0.05, 20.0, 1.0, 1e-10, 100.0
F1 = np.array([[-2.0, -0.0], [-0.0, -2.0]])
F2 = np.array([[2.0, 0.0], [0.0, 2.0]])


class Sine:
    """delta(t) = amplitude sin(2 pi f t + phase) on both axes."""

    def __init__(self, amplitude, frequency_hz, phase_rad=0.0):
        self.a, self.f, self.ph = amplitude, frequency_hz, phase_rad

    def __call__(self, t_s):
        return self.a * math.sin(2.0 * math.pi * self.f * t_s + self.ph)


class Ramp:
    """delta(t) = slope t on both axes."""

    def __init__(self, slope_per_s):
        self.slope = slope_per_s

    def __call__(self, t_s):
        return self.slope * t_s


class Constant:
    """delta(t) = value on both axes."""

    def __init__(self, value):
        self.value = value

    def __call__(self, t_s):
        return self.value


def full_chain(n, spacing=4.0):
    """Poses, edges, leader velocity (robot, vx, vy, yaw rate) and faults of `full_swarm_with`:
    faults as (robots, signal) groups, actuator and sensor; a robot's faults of one kind add up
    in the order of the groups."""
    x = np.arange(n, dtype=float) * spacing
    tail, head = np.arange(n - 1), np.arange(1, n)
    followers = np.arange(n - 1)
    actuator = [(followers, Sine(1.5, 1.0))]
    sensor = [(followers[followers % 10 == 0], Ramp(0.2))]
    return (x, np.zeros(n), np.zeros(n)), (tail, head), (n - 1, 0.1, 0.0, 0.0), actuator, sensor


class OrderedSum:
    """Sums of terms into bins in a fixed order: term s of a sequence laid out once goes to bin
    `bins[s]`; np.bincount adds each bin's terms in the sequence's order, from 0.0. `place(g,
    values)` puts the values of group g (an index array, or a slice of the sequence) in."""

    def __init__(self, bins, groups, n):
        self.bins = np.ascontiguousarray(bins, dtype=np.intp)
        self.groups = groups
        self.n = n
        self.vals = np.zeros(len(self.bins))

    def place(self, g, values):
        self.vals[self.groups[g]] = values

    def sum(self, out):
        out[:] = np.bincount(self.bins, self.vals, minlength=self.n)


def _as_slice(idx):
    """`idx` as a slice when it is an arithmetic run (so that the sequence is written through a
    view), else the index array itself."""
    if len(idx) == 0:
        return slice(0, 0)
    step = int(idx[1] - idx[0]) if len(idx) > 1 else 1
    if step > 0 and np.array_equal(idx, idx[0] + step * np.arange(len(idx))):
        return slice(int(idx[0]), int(idx[0]) + step * len(idx), step)
    return idx


class FullSwarm:
    """The state and every buffer of the full step, allocated once."""

    def __init__(self, poses, edges, leader, actuator, sensor):
        x, y, th = poses
        self.x, self.y, self.th = (np.array(a, dtype=float) for a in (x, y, th))
        self.tail, self.head = (np.ascontiguousarray(a, dtype=np.intp) for a in edges)
        n, m = len(self.x), len(self.tail)
        self.n, self.m = n, m
        assert np.all(np.diff(self.tail * (n + 1) + self.head) > 0), "edges sorted by (tail, head)"
        self.leader = leader
        # Fault groups' robots as slices where they are runs (every follower, every 10th robot).
        self.actuator = [(_as_slice(np.asarray(r)), f) for r, f in actuator]
        self.sensor = [(_as_slice(np.asarray(r)), f) for r, f in sensor]
        self.k_step, self.lost = 0, 0
        self.gain = np.full(m, K_INITIAL)
        e = lambda: np.empty(m)  # noqa: E731
        v = lambda: np.empty(n)  # noqa: E731
        # Per robot.
        self.c, self.s = v(), v()
        self.dux, self.duy, self.dpx, self.dpy = v(), v(), v(), v()
        (self.bpx, self.bpy, self.bpt, self.ux, self.uy, self.ut, self.ex, self.ey, self.pbdx,
         self.pbdy, self.dhdx, self.dhdy, self.ubx, self.uby, self.gsx, self.gsy, self.gst,
         self.beta, self.rv, self.deg) = (v() for _ in range(20))
        # Per edge.
        names = ("hx hy rx ry n1x n1y n2x n2y n3x n3y d1 d2 d3 t1 t2 t3 t4 phi gx gy gth h00 h01"
                 " h11 ptx pty qx qy gs mx my D00 D01 D11 tx ty qmx qmy vbar uex uey qq qu rrx rry"
                 " rq rhox rhoy gax gay hrx hry gpx gpy gth0 df alpha kdot xi").split()
        for nm in names:
            setattr(self, nm, e())
        self.act, self.inact, self.small, self.b1 = (np.empty(m, bool) for _ in range(4))
        self.inside = np.empty(m, bool)
        # Robots' arrays read by edges: views where tails and heads are runs (the chain).
        self.slices = None
        if m and np.array_equal(self.tail, np.arange(self.tail[0], self.tail[0] + m)) and \
                np.array_equal(self.head, np.arange(self.head[0], self.head[0] + m)):
            self.slices = (slice(int(self.tail[0]), int(self.tail[0]) + m),
                           slice(int(self.head[0]), int(self.head[0]) + m))
        # Out-edge ranges (CSR) and the pairs (h, j) of out-edges of one tail, in the order of
        # the Rust loops (for eh in out(i): for ej in out(i)).
        start = np.searchsorted(self.tail, np.arange(n + 1))
        self.out_degree = np.diff(start)
        self.single = bool(np.all(self.out_degree <= 1))
        ph, pj = [], []
        for i in range(n):
            r = np.arange(start[i], start[i + 1])
            ph.append(np.repeat(r, len(r)))
            pj.append(np.tile(r, len(r)))
        self.ph = np.concatenate(ph) if ph else np.zeros(0, np.intp)
        self.pj = np.concatenate(pj) if pj else np.zeros(0, np.intp)
        p = len(self.ph)
        # grad_{s} F in xy, one sequence: per tail i, per out-edge h: the terms -t_(h, j) into
        # head(j) for each j, then D_h^T r - g_A into head(h), then grad_{p_i} F_ih into i.
        per_h = self.out_degree[self.tail] + 2  # terms of one pair-row h
        row = np.concatenate(([0], np.cumsum(per_h)))
        # Position of pair (h, j) number q within row h: its index in the tail's range.
        pos_t = row[self.ph] + (self.pj - start[self.tail[self.ph]] if p else 0)
        pos_gh = row[:-1] + self.out_degree[self.tail]
        pos_gpi = pos_gh + 1
        bins = np.empty(row[-1], np.intp)
        bins[pos_t] = self.head[self.pj]
        bins[pos_gh] = self.head
        bins[pos_gpi] = self.tail
        self.grad_seq = [OrderedSum(bins, {"t": _as_slice(pos_t), "gh": _as_slice(pos_gh),
                                           "gpi": _as_slice(pos_gpi)}, n) for _ in range(2)]
        if not self.single:
            # grad_{p_i} F_ih and d_theta F_ih: per row h, its own term first, then the pairs'.
            rowp = np.concatenate(([0], np.cumsum(self.out_degree[self.tail] + 1)))
            pos_self = rowp[:-1]
            pos_pair = rowp[self.ph] + 1 + (self.pj - start[self.tail[self.ph]])
            b = np.empty(rowp[-1], np.intp)
            b[pos_self] = np.arange(m)
            b[pos_pair] = self.ph
            self.pair_seq = [OrderedSum(b, {"self": _as_slice(pos_self),
                                            "pair": _as_slice(pos_pair)}, m) for _ in range(3)]
            self.pairs = {nm: np.empty(p) for nm in ("tx", "ty", "tt", "df", "w1", "w2", "rhx",
                                                      "rhy", "kj", "a", "b")}
        # The observer's gains F1 + F2 and F1 (diagonal here: their zeros add nothing).
        self.fs, self.f1 = F1 + F2, F1
        self.diag = not (self.fs[0, 1] or self.fs[1, 0] or self.f1[0, 1] or self.f1[1, 0])
        # The observer's state: p_bar(0) = p(0) + delta^p(0), delta_hat(0) = 0.
        self._faults(0.0)
        self.pbx, self.pby = self.x + self.dpx, self.y + self.dpy
        self.dhx, self.dhy = np.zeros(n), np.zeros(n)
        np.cos(self.th, out=self.c)
        np.sin(self.th, out=self.s)
        self._inside(self.inside)

    # -- helpers -------------------------------------------------------------------------------

    def _edge_pair(self, a, out_t, out_h):
        """a[tail] into out_t and a[head] into out_h (views of `a` for the chain)."""
        if self.slices:
            ts, hs = self.slices
            return a[ts], a[hs]
        np.take(a, self.tail, out=out_t)
        np.take(a, self.head, out=out_h)
        return out_t, out_h

    def _faults(self, t_s):
        """delta^u and delta^p of every robot at t (each group's signal once)."""
        for (groups, dx, dy) in ((self.actuator, self.dux, self.duy),
                                 (self.sensor, self.dpx, self.dpy)):
            dx.fill(0.0)
            dy.fill(0.0)
            for robots, signal in groups:
                val = signal(t_s)
                dx[robots] += val
                dy[robots] += val

    def _sides(self, px, py, d1, d2, d3):
        """Headings of the tails, r = p_head - p_tail (of px, py), the normals and the side
        distances into d1..d3; the edges inside by the margin into `act`."""
        t1, t2 = self.t1, self.t2
        if self.slices:
            ts, hs = self.slices
            hx, hy = self.c[ts], self.s[ts]
            np.subtract(px[hs], px[ts], out=self.rx)
            np.subtract(py[hs], py[ts], out=self.ry)
        else:
            hx, hy = self.hx, self.hy
            np.take(self.c, self.tail, out=hx)
            np.take(self.s, self.tail, out=hy)
            np.take(px, self.head, out=self.rx)
            np.take(px, self.tail, out=t1)
            self.rx -= t1
            np.take(py, self.head, out=self.ry)
            np.take(py, self.tail, out=t1)
            self.ry -= t1
        normals = (self.n1x, self.n1y, self.n2x, self.n2y)
        side_distances(hx, hy, self.rx, self.ry, (t1, t2), normals, (d1, d2, d3))
        return hx, hy

    def _inside_by_margin(self, d1, d2, d3, out):
        np.greater_equal(d1, MARGIN, out=out)
        np.greater_equal(d2, MARGIN, out=self.b1)
        out &= self.b1
        np.greater_equal(d3, MARGIN, out=self.b1)
        out &= self.b1

    def _inside(self, out):
        """The FOV test by the true positions (the headings of the state)."""
        self._sides(self.x, self.y, self.d1, self.d2, self.d3)
        self._inside_by_margin(self.d1, self.d2, self.d3, out)

    # -- the step ------------------------------------------------------------------------------

    def _kernel(self):
        """Mask, gradient, V_bar and Hessian blocks of every edge at the estimates p_bar; the
        edge models (zero on the edges that do not act)."""
        hx, hy = self._sides(self.pbx, self.pby, self.d1, self.d2, self.d3)
        act = self.act
        self._inside_by_margin(self.d1, self.d2, self.d3, act)
        np.logical_not(act, out=self.inact)
        rx, ry, t1, t2, t3, t4 = self.rx, self.ry, self.t1, self.t2, self.t3, self.t4
        np.negative(hx, out=self.n3x)
        np.negative(hy, out=self.n3y)
        phi, gx, gy, gth = self.phi, self.gx, self.gy, self.gth
        h00, h01, h11, ptx, pty = self.h00, self.h01, self.h11, self.ptx, self.pty
        for a in (phi, gx, gy, gth, h00, h01, h11, ptx, pty):
            a.fill(0.0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for nx, ny, d in ((self.n1x, self.n1y, self.d1), (self.n2x, self.n2y, self.d2),
                              (self.n3x, self.n3y, self.d3)):
                # dd = (J n) . r = n_x r_y - n_y r_x, into d once delta is used.
                np.divide(1.0, d, out=t1)          # inv
                np.multiply(nx, ry, out=t2)
                np.multiply(ny, rx, out=t3)
                np.subtract(t2, t3, out=d)         # dd
                np.multiply(t1, t1, out=t2)        # inv^2
                phi += t2
                np.multiply(t2, t1, out=t3)        # inv^3
                np.multiply(t2, t2, out=t1)        # inv^4
                t3 *= 2.0                          # w = 2 inv^3
                t1 *= 6.0                          # s6 = 6 inv^4
                np.multiply(nx, t3, out=t2)
                gx += t2
                np.multiply(ny, t3, out=t2)
                gy += t2
                np.multiply(t3, d, out=t2)
                gth -= t2
                np.multiply(nx, nx, out=t2)
                t2 *= t1
                h00 += t2
                np.multiply(nx, ny, out=t2)
                t2 *= t1
                h01 += t2
                np.multiply(ny, ny, out=t2)
                t2 *= t1
                h11 += t2
                # H_ptheta += n (-(s6 dd)) + (J n) w:
                # x -= n_x s6 dd + n_y w, y += n_x w - n_y s6 dd.
                t1 *= d                            # s6 dd
                np.multiply(nx, t1, out=t2)
                np.multiply(ny, t3, out=t4)
                t2 += t4
                ptx -= t2
                np.multiply(nx, t3, out=t2)
                np.multiply(ny, t1, out=t4)
                t2 -= t4
                pty += t2
            # The Gaussian: q = L_d h - r, G = exp(-|q|^2 / (2 sigma^2)), gs = G / sigma^2.
            qx, qy, gs = self.qx, self.qy, self.gs
            np.multiply(hx, LD, out=qx)
            qx -= rx
            np.multiply(hy, LD, out=qy)
            qy -= ry
            np.multiply(qx, qx, out=t1)
            np.multiply(qy, qy, out=t2)
            t1 += t2
            np.divide(t1, -2.0 * S2, out=t1)
            numpy_step.EXP(t1, out=t1)             # G
            np.subtract(1.0, t1, out=t2)
            np.add(phi, t2, out=self.vbar)         # V_bar = Phi + (1 - G)
            np.divide(t1, S2, out=gs)
            np.multiply(qx, gs, out=t2)
            gx += t2
            np.multiply(qy, gs, out=t2)
            gy += t2
            # Jh . q = h_x q_y - h_y q_x.
            np.multiply(hx, qy, out=t3)
            np.multiply(hy, qx, out=t2)
            t3 -= t2
            np.multiply(gs, LD, out=t2)
            t2 *= t3
            gth += t2
            # H_pp += (I - q q^T / sigma^2) gs.
            for a, b, hh, diag in ((qx, qx, h00, True), (qx, qy, h01, False), (qy, qy, h11, True)):
                np.multiply(a, b, out=t2)
                t2 /= S2
                if diag:
                    np.subtract(1.0, t2, out=t2)
                    t2 *= gs
                    hh += t2
                else:
                    t2 *= gs
                    hh -= t2
            # H_ptheta += (L_d Jh - q (L_d (Jh . q) / sigma^2)) gs.
            np.multiply(t3, LD, out=t3)
            t3 /= S2                               # cc
            np.multiply(hy, LD, out=t1)
            np.multiply(qx, t3, out=t2)
            t1 += t2
            t1 *= gs
            ptx -= t1
            np.multiply(hx, LD, out=t1)
            np.multiply(qy, t3, out=t2)
            t1 -= t2
            t1 *= gs
            pty += t1
        # The edge models, and zeros on the edges that do not act (when there are any).
        inact = self.inact
        some_inactive = self.some_inactive = bool(inact.any())
        for src, dst in ((gx, self.mx), (gy, self.my), (h00, self.D00), (h01, self.D01),
                         (h11, self.D11), (ptx, self.tx), (pty, self.ty), (rx, self.qmx),
                         (ry, self.qmy)):
            np.negative(src, out=dst)
            if KP != 1.0 and dst is not self.qmx and dst is not self.qmy:
                dst *= KP
            if some_inactive:
                np.copyto(dst, 0.0, where=inact)
        if some_inactive:
            for a in (gx, gy, gth, self.vbar):
                np.copyto(a, 0.0, where=inact)

    def _sum_tails(self, w, out):
        out[:] = np.bincount(self.tail, w, minlength=self.n)

    def _nodes(self, t_s):
        """Inputs, applied velocities, the observer's rates and the law's rate s_dot."""
        k = self.gain
        for g, bp in ((self.gx, self.bpx), (self.gy, self.bpy), (self.gth, self.bpt)):
            np.multiply(g, k, out=self.xi)
            self._sum_tails(self.xi, bp)
        np.multiply(self.bpx, -KP, out=self.ux)
        np.multiply(self.bpy, -KP, out=self.uy)
        np.multiply(self.bpt, -KTH, out=self.ut)
        i, vx, vy, wz = self.leader
        self.ux[i] += vx
        self.uy[i] += vy
        self.ut[i] += wz
        # Observer: e~ = (p + delta^p) - p_bar - delta_hat.
        np.add(self.x, self.dpx, out=self.ex)
        self.ex -= self.pbx
        self.ex -= self.dhx
        np.add(self.y, self.dpy, out=self.ey)
        self.ey -= self.pby
        self.ey -= self.dhy
        fs, f1 = self.fs, self.f1
        if self.diag:
            for a, b, e, j in ((self.pbdx, self.dhdx, self.ex, 0),
                               (self.pbdy, self.dhdy, self.ey, 1)):
                if fs[j, j] == 0.0:
                    np.copyto(a, self.ux if j == 0 else self.uy)
                else:
                    np.multiply(e, fs[j, j], out=a)
                    a += self.ux if j == 0 else self.uy
                np.multiply(e, -f1[j, j], out=b)
        else:
            t = self.rv
            for a, b, j, u in ((self.pbdx, self.dhdx, 0, self.ux),
                               (self.pbdy, self.dhdy, 1, self.uy)):
                np.multiply(self.ex, fs[j, 0], out=a)
                np.multiply(self.ey, fs[j, 1], out=t)
                a += t
                a += u
                np.multiply(self.ex, f1[j, 0], out=b)
                np.multiply(self.ey, f1[j, 1], out=t)
                b += t
                np.negative(b, out=b)

    def _adaptive(self):
        """k_dot of every edge (regularized mode); s_dot = (p_bar_dot, theta_dot)."""
        k, m = self.gain, self.m
        mx, my, qmx, qmy = self.mx, self.my, self.qmx, self.qmy
        D00, D01, D11, tx, ty = self.D00, self.D01, self.D11, self.tx, self.ty
        t1, t2, t3 = self.t1, self.t2, self.t3
        # u_bar_i = sum_j k_ij m_ij, read by each out-edge of i.
        np.multiply(mx, k, out=t1)
        self._sum_tails(t1, self.ubx)
        np.multiply(my, k, out=t1)
        self._sum_tails(t1, self.uby)
        if self.slices:
            uex, uey = self.ubx[self.slices[0]], self.uby[self.slices[0]]
        else:
            np.take(self.ubx, self.tail, out=self.uex)
            np.take(self.uby, self.tail, out=self.uey)
            uex, uey = self.uex, self.uey
        qq, qu, rrx, rry, rq = self.qq, self.qu, self.rrx, self.rry, self.rq
        rhox, rhoy, gax, gay = self.rhox, self.rhoy, self.gax, self.gay
        with np.errstate(divide="ignore", invalid="ignore"):
            np.multiply(qmx, qmx, out=qq)
            np.multiply(qmy, qmy, out=t1)
            qq += t1
            np.sqrt(qq, out=t1)
            np.less(t1, Q_NORM_MIN_M, out=self.small)
            np.multiply(qmx, uex, out=qu)
            np.multiply(qmy, uey, out=t1)
            qu += t1
            np.divide(qu, qq, out=t1)
            np.multiply(qmx, t1, out=rrx)
            rrx -= mx
            np.multiply(qmy, t1, out=rry)
            rry -= my
            np.multiply(rrx, qmx, out=rq)
            np.multiply(rry, qmy, out=t1)
            rq += t1
            np.divide(rq, qq, out=t1)
            np.multiply(qmx, t1, out=rhox)
            np.multiply(qmy, t1, out=rhoy)
            # g_A = (r (q.u) + u (r.q)) / qq - q ((2 (q.u)) (r.q) / (qq qq)).
            np.multiply(qu, 2.0, out=t3)
            t3 *= rq
            np.multiply(qq, qq, out=t1)
            t3 /= t1
            for r_, u_, q_, g_ in ((rrx, uex, qmx, gax), (rry, uey, qmy, gay)):
                np.multiply(r_, qu, out=g_)
                np.multiply(u_, rq, out=t1)
                g_ += t1
                g_ /= qq
                np.multiply(q_, t3, out=t1)
                g_ -= t1
        if self.small.any():
            small = self.small
            np.negative(mx, out=rrx, where=small)
            np.negative(my, out=rry, where=small)
            for a in (rhox, rhoy, gax, gay):
                np.copyto(a, 0.0, where=small)
        # D_h^T r (D symmetric: D01 = D10).
        hrx, hry = self.hrx, self.hry
        np.multiply(D00, rrx, out=hrx)
        np.multiply(D01, rry, out=t1)
        hrx += t1
        np.multiply(D01, rrx, out=hry)
        np.multiply(D11, rry, out=t1)
        hry += t1
        # grad_{p_i} F_ih = g_A - D_h^T r + sum_j k_j D_j^T rho; d_theta F_ih = -tau_h . r + ...
        gpx, gpy, gth0, df = self.gpx, self.gpy, self.gth0, self.df
        np.subtract(gax, hrx, out=gpx)
        np.subtract(gay, hry, out=gpy)
        np.multiply(tx, rrx, out=gth0)
        np.multiply(ty, rry, out=t1)
        gth0 += t1
        np.negative(gth0, out=gth0)
        if self.single:
            # One out-edge per robot: the only pair of a row is (h, h).
            tpx, tpy = self.t2, self.t3        # t = (D^T rho) k
            np.multiply(D00, rhox, out=tpx)
            np.multiply(D01, rhoy, out=t1)
            tpx += t1
            tpx *= k
            np.multiply(D01, rhox, out=tpy)
            np.multiply(D11, rhoy, out=t1)
            tpy += t1
            tpy *= k
            np.multiply(rhox, mx, out=df)
            np.multiply(rhoy, my, out=t1)
            df += t1
            gpx += tpx
            gpy += tpy
            np.multiply(tx, rhox, out=t1)
            np.multiply(ty, rhoy, out=self.xi)
            t1 += self.xi
            t1 *= k
            gth0 += t1
            np.negative(tpx, out=tpx)
            np.negative(tpy, out=tpy)
        else:
            # Every pair (h, j) of out-edges of one tail: rho of h, the model and gain of j.
            ph, pj, P = self.ph, self.pj, self.pairs
            w1, w2, ga, gb = P["w1"], P["w2"], P["a"], P["b"]
            rho_hx, rho_hy, kj = P["rhx"], P["rhy"], P["kj"]
            np.take(rhox, ph, out=rho_hx)
            np.take(rhoy, ph, out=rho_hy)
            np.take(k, pj, out=kj)
            np.take(D00, pj, out=ga)
            np.take(D01, pj, out=gb)
            np.multiply(ga, rho_hx, out=P["tx"])
            np.multiply(gb, rho_hy, out=w1)
            P["tx"] += w1
            P["tx"] *= kj
            np.take(D11, pj, out=ga)
            np.multiply(gb, rho_hx, out=P["ty"])
            np.multiply(ga, rho_hy, out=w1)
            P["ty"] += w1
            P["ty"] *= kj
            np.take(mx, pj, out=ga)
            np.take(my, pj, out=gb)
            np.multiply(rho_hx, ga, out=P["df"])
            np.multiply(rho_hy, gb, out=w1)
            P["df"] += w1
            df[:] = np.bincount(pj, P["df"], minlength=m)
            np.take(tx, pj, out=ga)
            np.take(ty, pj, out=gb)
            np.multiply(ga, rho_hx, out=w1)
            np.multiply(gb, rho_hy, out=w2)
            w1 += w2
            np.multiply(kj, w1, out=P["tt"])
            for seq, own, pair in zip(self.pair_seq, (gpx, gpy, gth0), ("tx", "ty", "tt")):
                seq.place("self", own)
                seq.place("pair", P[pair])
                seq.sum(own)
            tpx, tpy = P["tx"], P["ty"]
            np.negative(tpx, out=tpx)
            np.negative(tpy, out=tpy)
        # grad_s F into the robots, in the Rust order; theta from the tails alone.
        hrx -= gax                              # D_h^T r - g_A
        hry -= gay
        for seq, tp, gh, gp, out in ((self.grad_seq[0], tpx, hrx, gpx, self.gsx),
                                     (self.grad_seq[1], tpy, hry, gpy, self.gsy)):
            seq.place("t", tp)
            seq.place("gh", gh)
            seq.place("gpi", gp)
            seq.sum(out)
        self._sum_tails(gth0, self.gst)
        # Degrees and beta_v = -grad_{s_v} F . s_dot_v (0 without an acting edge).
        self.deg[:] = np.bincount(self.tail, self.act, minlength=self.n)
        self.deg += np.bincount(self.head, self.act, minlength=self.n)
        beta, rv = self.beta, self.rv
        np.multiply(self.gsx, self.pbdx, out=beta)
        np.multiply(self.gsy, self.pbdy, out=rv)
        beta += rv
        np.multiply(self.gst, self.ut, out=rv)
        beta += rv
        np.negative(beta, out=beta)
        with np.errstate(divide="ignore", invalid="ignore"):
            beta /= self.deg                    # beta_v / deg_v (unused where deg_v = 0)
        bt, bh = self._edge_pair(beta, t1, t2)
        # alpha, gamma, c, w, k_dot per edge.
        alpha, kdot, vbar = self.alpha, self.kdot, self.vbar
        np.add(vbar, df, out=alpha)
        np.multiply(vbar, df, out=t3)           # gamma
        t3 += bt
        t3 += bh                                # c
        t3 *= alpha                             # c alpha
        np.multiply(vbar, vbar, out=t1)
        t1 += 1.0
        t1 *= EPS_ALPHA
        np.multiply(alpha, alpha, out=t2)
        t2 += t1                                # den
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(t3, t2, out=kdot)
        np.greater(t2, 0.0, out=self.b1)        # w = 0 where not den > 0
        np.logical_not(self.b1, out=self.b1)
        if self.b1.any():
            np.copyto(kdot, 0.0, where=self.b1)
        np.clip(kdot, -W_MAX, W_MAX, out=kdot)
        kdot -= df                              # -dF/dk + w
        if self.some_inactive:
            np.copyto(kdot, 0.0, where=self.inact)

    def _update(self):
        """Euler on the whole state; the gains projected; the new headings; the FOV test of the
        new state by the true positions (edge losses)."""
        # Poses: p_dot = u^xy + delta^u, theta_dot = u^theta.
        self.ux += self.dux
        self.uy += self.duy
        for a, r in ((self.x, self.ux), (self.y, self.uy), (self.th, self.ut),
                     (self.pbx, self.pbdx), (self.pby, self.pbdy), (self.dhx, self.dhdx),
                     (self.dhy, self.dhdy), (self.gain, self.kdot)):
            r *= DT
            a += r
        np.clip(self.gain, K_MIN, K_MAX, out=self.gain)
        self.k_step += 1
        np.cos(self.th, out=self.c)
        np.sin(self.th, out=self.s)
        now = self.b1
        self._inside(now)
        self.lost += int(np.count_nonzero(self.inside & ~now))
        self.inside, self.b1 = now, self.inside

    def step(self):
        t = self.k_step * DT
        self._faults(t)
        self._kernel()
        self._nodes(t)
        self._adaptive()
        self._update()

    def run(self, steps):
        for _ in range(steps):
            self.step()
        return self

    def state(self):
        """[poses (3n) | gains (|E|) | p_bar (2n) | delta_hat (2n)], the layout of the Rust
        state vector."""
        return np.concatenate([np.stack([self.x, self.y, self.th], 1).ravel(), self.gain,
                               np.stack([self.pbx, self.pby], 1).ravel(),
                               np.stack([self.dhx, self.dhy], 1).ravel()])


def rate(n, steps):
    """Robot-steps/s of `steps` full steps of the n-robot chain (after steps/10 warm-up)."""
    sw = FullSwarm(*full_chain(n)).run(max(1, steps // 10))
    t0 = time.perf_counter()
    sw.run(steps)
    return n * steps / (time.perf_counter() - t0), sw


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 100
    r, sw = rate(n, steps)
    print(f"robots={n} steps={steps} numpy full robot_steps_per_s={r:.4e} edges_lost={sw.lost}")
