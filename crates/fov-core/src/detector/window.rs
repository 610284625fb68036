//! Closing a window: each residual's test against its threshold, the isolation of the faulty
//! sensor, camera or actuator (module docs of [`super`]), and the noise estimates' windows.

use super::{Alarm, AlarmKind, Detector, MAX_ALARMS, chi2_threshold_shared};
use crate::body;
use crate::graph::DiGraph;
use nalgebra::Vector2;

impl Detector {
    /// Whether the decider of a window knows the test of edge `e`: its head, from the tail
    /// (`by_head`), or its tail, the head's decision (`!by_head`).
    #[inline]
    fn knows(&self, e: usize, by_head: bool) -> bool {
        match &self.exchange {
            None => true,
            Some(ex) if by_head => ex.known_by_head[e],
            Some(ex) => ex.known_by_tail[e],
        }
    }

    fn threshold_for(&mut self, count: u32) -> f64 {
        if let Some(t) = self.cfg.threshold {
            t
        } else if u64::from(count) == self.window_steps {
            self.threshold_full
        } else if let Some(slot) = self.thr_by_count.get_mut(count as usize) {
            // Windows with fewer samples (an edge out of view, messages lost) come back with
            // the same few counts: each threshold is computed once.
            if slot.is_nan() {
                *slot = chi2_threshold_shared(count, self.p_test);
            }
            *slot
        } else {
            chi2_threshold_shared(count, self.p_test)
        }
    }

    pub(super) fn close_window(&mut self, g: &DiGraph, t_s: f64, x: &[f64]) {
        let (n, m) = (g.robots(), g.edge_count());
        for e in 0..m {
            self.test_edge(e);
        }
        for i in 0..n {
            self.test_motion(i);
        }
        let theta = |r: usize| x[3 * r + 2];
        for k in 0..n {
            self.decide_sensor(g, k, t_s, theta);
        }
        for (e, edge) in g.edges().iter().enumerate() {
            self.decide_camera(g, e, t_s, |det| det.quiet_other(g, edge.head, e));
        }
        for k in 0..n {
            self.decide_actuator(g, k, t_s);
        }
        self.learn_noise(g);
        self.end_window();
    }

    /// The test of edge `e`'s residual over the window: its statistic, threshold and whether
    /// it fired.
    pub(crate) fn test_edge(&mut self, e: usize) {
        let c = self.e_count[e];
        if let Some(est) = self.e_est.get(e) {
            self.e_stat[e] = self.e_sq[e] / est.variance();
            self.e_thr[e] = if c > 0 {
                est.threshold(c, self.p_test)
            } else {
                0.0
            };
        } else {
            self.e_stat[e] = self.e_sq[e] / self.var_edge;
            self.e_thr[e] = if c > 0 { self.threshold_for(c) } else { 0.0 };
        }
        self.e_fired[e] = c > 0 && self.e_stat[e] > self.e_thr[e];
    }

    /// The test of robot i's motion residual over the window.
    pub(crate) fn test_motion(&mut self, i: usize) {
        let c = self.m_count[i];
        if let Some(est) = self.m_est.get(i) {
            self.m_stat[i] = self.m_sq[i] / est.variance();
            self.m_thr[i] = if c > 0 {
                est.threshold(c, self.p_test)
            } else {
                0.0
            };
        } else {
            self.m_stat[i] = self.m_sq[i] / self.var_motion;
            self.m_thr[i] = if c > 0 { self.threshold_for(c) } else { 0.0 };
        }
        self.m_fired[i] = c > 0 && self.m_stat[i] > self.m_thr[i];
    }

    /// Robot k's sensor isolation at the window's end `t_s` from the tests of its incident
    /// edges (its out-edges' and those its in-neighbours sent) and its motion test; `theta`
    /// gives a tail's heading $\theta$ (rad) at `t_s`, by which the body-frame mean residual
    /// of a fired edge is turned into the world frame of the offset estimate.
    pub(crate) fn decide_sensor(
        &mut self,
        g: &DiGraph,
        k: usize,
        t_s: f64,
        theta: impl Fn(usize) -> f64,
    ) {
        let edges = g.edges();
        let (mut measured, mut fired) = (0usize, 0usize);
        let (mut best, mut best_thr) = (0.0f64, 0.0f64);
        let mut offset = Vector2::zeros();
        let mut mask = 0u64;
        let mut unknown = false;
        let incident = g.out_edges(k).chain(g.in_edges(k).iter().copied());
        for (q, e) in incident.enumerate() {
            // k's own tests, and those of its in-neighbours that reached it; without one
            // of those, k keeps its decision of the window before.
            if edges[e].head == k && !self.knows(e, true) {
                unknown = true;
                continue;
            }
            if self.e_count[e] == 0 {
                continue;
            }
            measured += 1;
            if self.e_fired[e] {
                fired += 1;
                if q < 64 {
                    mask |= 1 << q;
                }
                if self.e_stat[e] / self.e_thr[e] > best / best_thr.max(f64::MIN_POSITIVE) {
                    best = self.e_stat[e];
                    best_thr = self.e_thr[e];
                }
                // r = −R(θ_i)ᵀ(δ_j − δ_i): k as tail gives δ_k ≈ R(θ_k) r̄, as head −R(θ_i) r̄.
                let tail = edges[e].tail;
                let h = crate::geometry::heading(theta(tail));
                let mean = self.e_sum[e] / f64::from(self.e_count[e]);
                let w = body::world_from_body(h, mean);
                offset += if tail == k { w } else { -w };
            }
        }
        let on = if unknown {
            self.sensor_on[k]
        } else {
            measured > 0 && fired == measured && (measured >= 2 || self.m_fired[k])
        };
        if on && !self.sensor_on[k] {
            self.push(Alarm {
                t_s,
                robot: k,
                kind: AlarmKind::Sensor,
                edge: None,
                isolated: true,
                statistic: best,
                threshold: best_thr,
                residual_m: offset / fired as f64,
                edges_fired: fired,
                incident_fired: mask,
                motion_fired: self.m_fired[k],
            });
        }
        self.sensor_on[k] = on;
    }

    /// Whether robot v has a quiet measured edge other than `e` among the tests v holds (the
    /// head's answer reaches the tail with its decision).
    pub(crate) fn quiet_other(&self, g: &DiGraph, v: usize, e: usize) -> bool {
        let edges = g.edges();
        (v == edges[e].tail || self.knows(e, false))
            && g.out_edges(v)
                .chain(g.in_edges(v).iter().copied())
                .any(|f| {
                    f != e
                        && self.e_count[f] > 0
                        && !self.e_fired[f]
                        && (edges[f].head != v || self.knows(f, true))
                })
    }

    /// The camera isolation of edge `e` at the window's end `t_s`, by its tail, once both
    /// endpoints' sensor decisions of the window are known; `head_quiet` answers
    /// [`Detector::quiet_other`] for the head (asked only when an alarm is raised).
    pub(crate) fn decide_camera(
        &mut self,
        g: &DiGraph,
        e: usize,
        t_s: f64,
        head_quiet: impl FnOnce(&Self) -> bool,
    ) {
        let edge = &g.edges()[e];
        // Without the head's decision of this window the tail keeps its own of the window
        // before (the head may have a sensor alarm that explains the edge).
        let on = if self.knows(e, false) {
            self.e_fired[e] && !self.sensor_on[edge.tail] && !self.sensor_on[edge.head]
        } else {
            self.camera_on[e]
        };
        if on && !self.camera_on[e] {
            let isolated = self.quiet_other(g, edge.tail, e) && head_quiet(self);
            self.push(Alarm {
                t_s,
                robot: edge.tail,
                kind: AlarmKind::Camera,
                edge: Some(e),
                isolated,
                statistic: self.e_stat[e],
                threshold: self.e_thr[e],
                residual_m: self.e_sum[e] / f64::from(self.e_count[e]),
                edges_fired: 1,
                incident_fired: 0,
                motion_fired: false,
            });
        }
        self.camera_on[e] = on;
    }

    /// Robot k's actuator isolation at the window's end `t_s`, after its sensor decision.
    pub(crate) fn decide_actuator(&mut self, g: &DiGraph, k: usize, t_s: f64) {
        let edges = g.edges();
        let on = self.m_fired[k] && !self.sensor_on[k];
        if on && !self.actuator_on[k] {
            let seen = g
                .out_edges(k)
                .chain(g.in_edges(k).iter().copied())
                .any(|e| self.e_count[e] > 0 && (edges[e].head != k || self.knows(e, true)));
            self.push(Alarm {
                t_s,
                robot: k,
                kind: AlarmKind::Actuator,
                edge: None,
                isolated: seen,
                statistic: self.m_stat[k],
                threshold: self.m_thr[k],
                residual_m: self.m_sum[k] / f64::from(self.m_count[k]),
                edges_fired: 0,
                incident_fired: 0,
                motion_fired: true,
            });
        }
        self.actuator_on[k] = on;
    }

    /// Closes the noise estimates' windows: a residual is frozen while an alarm that involves
    /// it stands (its edge's camera or either endpoint's sensor; its robot's actuator or sensor).
    fn learn_noise(&mut self, g: &DiGraph) {
        for e in 0..self.e_est.len() {
            self.learn_noise_edge(g, e);
        }
        for k in 0..self.m_est.len() {
            self.learn_noise_motion(k);
        }
    }

    /// [`Detector::learn_noise`] for edge `e`'s estimate (none for the given noise).
    pub(crate) fn learn_noise_edge(&mut self, g: &DiGraph, e: usize) {
        let edge = &g.edges()[e];
        let frozen = self.camera_on[e] || self.sensor_on[edge.tail] || self.sensor_on[edge.head];
        if let Some(est) = self.e_est.get_mut(e) {
            est.close_aside(self.e_fired[e], frozen);
        }
    }

    /// [`Detector::learn_noise`] for robot k's motion estimate (none for the given noise).
    pub(crate) fn learn_noise_motion(&mut self, k: usize) {
        let frozen = self.actuator_on[k] || self.sensor_on[k];
        if let Some(est) = self.m_est.get_mut(k) {
            est.close_aside(self.m_fired[k], frozen);
        }
    }

    /// Ends the window: one more completed, its sums cleared.
    pub(crate) fn end_window(&mut self) {
        self.windows += 1;
        self.clear_window();
    }

    fn push(&mut self, alarm: Alarm) {
        if self.alarms.len() < MAX_ALARMS {
            self.alarms.push(alarm);
        } else {
            self.dropped += 1;
        }
    }
}
