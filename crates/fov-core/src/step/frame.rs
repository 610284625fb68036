//! Phase 1 of an evaluation ([`Dynamics::rhs`]): each robot's unit heading and, when the law
//! does not read the true positions, its law position.

use super::*;

impl Dynamics {
    /// Unit headings $h_i = (\cos\theta_i, \sin\theta_i)$ of the state `x` into the workspace.
    ///
    /// A heading whose $\theta_i$ has the same bits as the one the workspace's $h_i$ was
    /// computed from is kept: the same function of the same bits, so the same numbers, without
    /// the sine and cosine (a straight chain's headings never change).
    pub(crate) fn headings(&self, x: &[f64], ws: &mut Workspace) {
        let n = self.layout.n;
        let (poses, _) = x[..3 * n].as_chunks::<3>();
        let known = ws.heads_known;
        let data = (&mut ws.hc[..], &mut ws.hs[..], &mut ws.heads_of[..]);
        for_chunks(ws.parallel, n, data, &|start,
                                           (hc, hs, of): (
            &mut [f64],
            &mut [f64],
            &mut [f64],
        )| {
            let poses = &poses[start..start + hc.len()];
            let heads = hc.iter_mut().zip(hs.iter_mut()).zip(of.iter_mut());
            for (pose, ((c, s), of)) in poses.iter().zip(heads) {
                let theta = pose[2];
                if known && theta.to_bits() == of.to_bits() {
                    continue;
                }
                let h = self.unit_heading(theta);
                (*c, *s, *of) = (h.x, h.y, theta);
            }
        });
        ws.heads_known = true;
    }

    /// Phase 1: law positions (and, unless `headings_fresh`, headings) of every robot.
    pub(super) fn frame(&self, x: &[f64], headings_fresh: bool, ws: &mut Workspace) {
        if !headings_fresh {
            self.headings(x, ws);
        }
        let n = self.layout.n;
        if self.reads_true_positions() {
            return;
        }
        let fault_v = &ws.fault_v[..];
        let (poses, _) = x[..3 * n].as_chunks::<3>();
        // The observer's estimates p̄ when it runs, else the measured positions.
        let p_bar = self.layout.observer_states(x).map(|(p_bar, _)| p_bar);
        let data = (&mut ws.px[..], &mut ws.py[..]);
        for_chunks(ws.parallel, n, data, &|start,
                                           (px, py): (
            &mut [f64],
            &mut [f64],
        )| {
            let len = px.len();
            let py = &mut py[..len];
            match p_bar {
                Some(p_bar) => {
                    for (k, p) in p_bar[start..start + len].iter().enumerate() {
                        px[k] = p[0];
                        py[k] = p[1];
                    }
                }
                None => {
                    let sensor = self.sensor.chunk(start, len);
                    for (k, pose) in poses[start..start + len].iter().enumerate() {
                        let p = Vector2::new(pose[0], pose[1]) + sensor.total_from(fault_v, k);
                        px[k] = p.x;
                        py[k] = p.y;
                    }
                }
            }
        });
    }
}
