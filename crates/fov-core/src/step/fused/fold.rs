//! The monitor's terms of one robot, folded into the fused pass on one thread or summed after
//! the parallel parts, by the operations of [`Dynamics::monitor`] ([`robot_monitor_terms`]).

use super::super::integrate::robot_monitor_terms;
use super::*;

impl Dynamics {
    /// Robot v's terms of the folded monitor added to `mon`: [`robot_monitor_terms`] of
    /// $(B\xi)_v$ (gathered from the pass's edges, or from the cache of the first stage's
    /// edges when the pass read it) and of the pass's per-robot intermediates.
    #[inline(always)]
    pub(super) fn fold_robot(
        &self,
        out: &PassOut<'_>,
        from_cache: Option<CachedEdges<'_>>,
        v: usize,
        mon: &mut FoldedMonitor,
    ) {
        let b = match from_cache {
            Some(c) => self.gather_b(c.acting, &c.terms, v),
            None => self.gather_b(out.acting, &out.terms.view(), v),
        };
        let slot = v & self.mon_slot_mask;
        let [vd, pe, di] =
            robot_monitor_terms(b, b, out.node_bp[slot], out.s_dot[slot], out.u_ext[slot]);
        mon.v_dot += vd;
        mon.p_ext += pe;
        mon.dissipation += di;
    }

    /// [`Dynamics::fold_robot`]'s terms of robot v from the workspace, and from the cache of
    /// the first stage's edges when the pass read it.
    #[inline(always)]
    pub(super) fn robot_terms(
        &self,
        ws: &Workspace,
        from_cache: Option<CachedEdges<'_>>,
        v: usize,
    ) -> [f64; 3] {
        let b = match from_cache {
            Some(c) => self.gather_b(c.acting, &c.terms, v),
            None => self.gather_b(&ws.acting, &ws.terms.view(), v),
        };
        robot_monitor_terms(b, b, ws.node_bp[v], ws.s_dot[v], ws.u_ext[v])
    }

    /// $(B\xi)_v$ of the plain law (gains 1) from per-edge slices (whole, by edge index):
    /// [`Dynamics::gather`].
    #[inline(always)]
    fn gather_b(&self, acting: &[bool], terms: &EdgeTerms<&[f64]>, v: usize) -> Vector3<f64> {
        self.gather::<true>(acting, terms, None, v).0
    }
}
