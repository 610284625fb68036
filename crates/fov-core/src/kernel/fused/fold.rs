//! The monitor's terms of one robot, folded into the fused pass on one thread or summed after
//! the parallel parts, by the operations of [`Dynamics::monitor`].

use super::*;

impl Dynamics {
    /// Robot v's terms of the folded monitor, in [`Dynamics::monitor`]'s operations (those of
    /// [`monitor_terms`], written out: through it the pass measured 548 against 541
    /// instructions per robot-step).
    #[inline(always)]
    pub(super) fn fold_robot(
        &self,
        out: &PassOut<'_>,
        from_cache: Option<CachedEdges<'_>>,
        v: usize,
        mon: &mut FoldedMonitor,
    ) {
        let b = match from_cache {
            Some(c) => self.gather_b_cached(c, v),
            None => self.gather_b_from(out.acting, out.gx, out.gy, out.gth, v),
        };
        let slot = v & self.mon_slot_mask;
        let bp = out.node_bp[slot];
        mon.v_dot += b.dot(&out.s_dot[slot]);
        mon.p_ext += b.dot(&out.u_ext[slot]);
        mon.dissipation += b.x * bp.x + b.y * bp.y + bp.z * bp.z;
    }

    /// [`Dynamics::fold_robot`]'s terms of robot v from the workspace, and from the cache of
    /// the first stage's edges when the pass read it.
    #[inline(always)]
    pub(super) fn robot_terms(
        &self,
        ws: &Workspace,
        from_cache: Option<CachedEdges<'_>>,
        v: usize,
    ) -> Vector3<f64> {
        let b = match from_cache {
            Some(c) => self.gather_b_cached(c, v),
            None => self.gather_b(ws, v),
        };
        monitor_terms(b, ws.node_bp[v], ws.s_dot[v], ws.u_ext[v])
    }

    /// $(B\xi)_v$ from the stored edge gradients, in the sorted edge order (module docs).
    #[inline]
    fn gather_b(&self, ws: &Workspace, v: usize) -> Vector3<f64> {
        self.gather_b_from(&ws.acting, &ws.gx, &ws.gy, &ws.gth, v)
    }

    /// [`Dynamics::gather_b`] from the cache of the first stage's edges.
    #[inline(always)]
    fn gather_b_cached(&self, c: CachedEdges<'_>, v: usize) -> Vector3<f64> {
        self.gather_b_from(c.acting, c.num[GX], c.num[GY], c.num[GTH], v)
    }

    /// [`Dynamics::gather_b`] from the given per-edge slices (whole, by edge index).
    #[inline(always)]
    fn gather_b_from(
        &self,
        acting: &[bool],
        gx: &[f64],
        gy: &[f64],
        gth: &[f64],
        v: usize,
    ) -> Vector3<f64> {
        let g = &self.graph;
        let xi = |e: usize| Vector3::new(gx[e], gy[e], gth[e]);
        let mut b = Vector3::zeros();
        let out_e = g.out_edges(v);
        let (before, after) = g.in_edges(v).split_at(self.in_before_out[v]);
        for &e in before {
            if acting[e] {
                let xi = xi(e);
                b -= Vector3::new(xi.x, xi.y, 0.0);
            }
        }
        for e in out_e {
            if acting[e] {
                b += xi(e);
            }
        }
        for &e in after {
            if acting[e] {
                let xi = xi(e);
                b -= Vector3::new(xi.x, xi.y, 0.0);
            }
        }
        b
    }
}

/// A robot's terms of the monitor's sums, $((B\xi)_v \cdot \dot s_v,\ (B\xi)_v \cdot u^{ext}_v,\
/// (B\xi)_v^{xy} \cdot (B_+\xi)_v^{xy} + ((B_+\xi)_v^\theta)^2)$, by the operations of
/// [`Dynamics::monitor`].
#[inline(always)]
fn monitor_terms(
    b: Vector3<f64>,
    bp: Vector3<f64>,
    s_dot: Vector3<f64>,
    u_ext: Vector3<f64>,
) -> Vector3<f64> {
    Vector3::new(
        b.dot(&s_dot),
        b.dot(&u_ext),
        b.x * bp.x + b.y * bp.y + bp.z * bp.z,
    )
}
