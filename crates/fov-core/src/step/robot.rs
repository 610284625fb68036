//! The evaluation of $f(t, x)$ split by robot, for [`crate::robot`]: what the world renders
//! for robot i (its measured position, its actuator's disturbance, its camera), what robot i
//! computes from that and from its neighbours' broadcasts (its edges, its command, its
//! observer's rates), and how the world turns the commands into the poses' rates.
//!
//! Every function here calls the phases' own functions on one robot's share of the
//! workspace (phase 1 for its own entries, phase 2 for its out-edges, the gather and the input
//! of phase 3 for itself), so that a robot's numbers are those of [`Dynamics::rhs`] bit for
//! bit: the lane kernel's numbers do not depend on the lane group ([`lanes`]), the gather of
//! $(B_+\xi)_i$ reads i's out-edges only, and the sums of the adaptive law are handed over term
//! by term ([`crate::adaptive::SumSink`]).

use super::law::{
    ObserverRates, RK4_LATER_STAGES, advance, applied_velocity_with, below_state_limit,
    observer_rates, rk4_combine,
};
use super::*;

/// What robot i's rates are at one stage, from its command: the rate $\dot s_i$ of the
/// position the law reads (the adaptive law's $\beta_i$ reads it), the observer's correction
/// $W_i$ when the robot is driven by it, and the observer's rates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RobotRates {
    /// $\dot s_i$ = (the law position's rate, $\dot\theta_i$).
    pub(crate) s_dot: Vector3<f64>,
    /// $W_i$, with [`crate::swarm::ObserverConfig::drive_with_w`] only.
    pub(crate) drive_w: Option<Vector2<f64>>,
    /// $(\dot{\bar p}_i, \dot{\hat\delta}_i)$, with the observer only.
    pub(crate) observer: Option<(Vector2<f64>, Vector2<f64>)>,
}

impl Dynamics {
    /// Phase 0 at `t_s` into the workspace (the faults' values, each signal once; and the
    /// camera faults' offsets): the world's side of a stage.
    pub(crate) fn world_stage_faults(&self, t_s: f64, ws: &mut Workspace) {
        self.eval_faults(t_s, ws);
        self.camera_offsets(t_s, ws);
    }

    /// The detector's $\hat p_i = p_i + \delta^p_i(t)$ from the position measurement
    /// [`Dynamics::world_measured_position`] rendered: the same, or with the (zero) sensor
    /// faults' sum added when the world handed over $p_i$ itself, so that a $-0$ coordinate
    /// becomes $+0$ as in the detector's own sum.
    pub(crate) fn detector_position(&self, measured: Vector2<f64>) -> Vector2<f64> {
        if self.layout.observer.is_some() || self.has_sensor_faults {
            measured
        } else {
            measured + Vector2::zeros()
        }
    }

    /// Robot i's position measurement $\hat p_i = p_i + \delta^p_i(t)$ as the reader of the
    /// configuration takes it, from the poses `x` and the stage's fault values in `ws`: the
    /// observer reads $p_i + \delta^p_i$ always; the law without observer reads $p_i$ itself
    /// when no robot has a sensor fault (phase 1 computes nothing then), so that a $-0$
    /// coordinate keeps its sign as it does there.
    pub(crate) fn world_measured_position(
        &self,
        x: &[f64],
        ws: &Workspace,
        i: usize,
    ) -> Vector2<f64> {
        let p = self.layout.pos(x, i);
        if self.layout.observer.is_some() || self.has_sensor_faults {
            p + self.sensor.total_from(&ws.fault_v, i)
        } else {
            p
        }
    }

    /// The sum $\delta^u_i(t)$ of robot i's actuator faults at the stage of `ws`.
    pub(crate) fn world_actuator_offset(&self, ws: &Workspace, i: usize) -> Vector2<f64> {
        self.actuator.total_from(&ws.fault_v, i)
    }

    /// The camera's measurement of edge e ([`Dynamics::measurement`]) at the stage of `ws`
    /// (time `t_s`, camera offsets of [`Dynamics::world_stage_faults`]) from the poses `x`.
    pub(crate) fn world_camera(
        &self,
        e: usize,
        t_s: f64,
        x: &[f64],
        ws: &Workspace,
    ) -> Option<Vector2<f64>> {
        let i = self.tail[e];
        let h = self.unit_heading(self.layout.theta(x, i));
        self.measurement_with(e, t_s, x, h, Some(&ws.camera_v))
    }

    /// The poses' rate of robot i from its command $u_i$ = (translation, ω), the disturbance
    /// $\delta^u_i$ and the observer's correction $W_i$ when the robot is driven by it:
    /// $(\bar u_i + \delta^u_i\ [+ W_i],\ \omega_i)$, as phase 3 composes it.
    pub(crate) fn world_pose_rate(
        &self,
        u: &Vector3<f64>,
        delta_u_mps: Vector2<f64>,
        drive_w: Option<Vector2<f64>>,
    ) -> Vector3<f64> {
        let mut p_dot = applied_velocity_with(u, delta_u_mps);
        if let Some(w) = drive_w {
            p_dot += w;
        }
        Vector3::new(p_dot.x, p_dot.y, u.z)
    }

    /// Phase 1 for robot i alone: its unit heading from $\theta_i$ and the position its law
    /// reads (absolute sensing) into its entries of `ws`.
    pub(crate) fn robot_frame(
        &self,
        i: usize,
        theta_rad: f64,
        law_pos: Vector2<f64>,
        ws: &mut Workspace,
    ) {
        let h = self.unit_heading(theta_rad);
        ws.hc[i] = h.x;
        ws.hs[i] = h.y;
        ws.heads_of[i] = theta_rad;
        ws.px[i] = law_pos.x;
        ws.py[i] = law_pos.y;
    }

    /// Robot j's position as a neighbour's broadcast gives it, into j's entries of `ws`.
    pub(crate) fn robot_neighbour(&self, j: usize, pos: Vector2<f64>, ws: &mut Workspace) {
        ws.px[j] = pos.x;
        ws.py[j] = pos.y;
    }

    /// Phase 2 for robot i's out-edges: the mask (with [`Mask::Update`], whose slice is i's
    /// out-edges' entries; [`Mask::Frozen`] holds every edge's) and the edge kernel, into the
    /// out-edges' entries of `ws`. Absolute sensing reads the positions of
    /// [`Dynamics::robot_frame`] and [`Dynamics::robot_neighbour`]; relative sensing reads
    /// `camera` (one entry per out-edge) and the tail's world position `origin_m` (the adaptive
    /// gains' Hessian blocks are evaluated there).
    pub(crate) fn robot_edges(
        &self,
        i: usize,
        camera: &[Option<Vector2<f64>>],
        origin_m: Vector2<f64>,
        mask: Mask<'_>,
        ws: &mut Workspace,
    ) {
        let range = self.graph.out_edges(i);
        let adaptive = self.cfg.adaptive.is_some();
        let (px, py) = (&ws.px[..], &ws.py[..]);
        let at = move |v: usize| Vector2::new(px[v], py[v]);
        let heads = (&ws.hc[..], &ws.hs[..]);
        if self.relative {
            let h = Vector2::new(heads.0[i], heads.1[i]);
            let mut o = (&mut ws.acting[..], ws.terms.view_mut(), &mut ws.models[..]);
            match mask {
                Mask::Update(mk) => {
                    for (k, e) in range.enumerate() {
                        self.relative_edge(
                            camera[k],
                            origin_m,
                            h,
                            e,
                            Some(&mut mk[k]),
                            false,
                            &mut o,
                        );
                    }
                }
                Mask::Frozen(mk) => {
                    for (k, e) in range.enumerate() {
                        if mk[e] {
                            self.relative_edge(camera[k], origin_m, h, e, None, false, &mut o);
                        } else {
                            o.0[e] = false;
                            if adaptive {
                                o.2[e].active = false;
                            }
                        }
                    }
                }
            }
        } else if adaptive {
            let out = (&mut ws.acting[..], &mut ws.models[..], ws.terms.view_mut());
            self.hessian_range(range, at, heads, mask, out, &mut ws.hessian_lanes);
        } else {
            let (start, len) = (range.start, range.len());
            let terms = ws.terms.view_mut().split(start).1.split(len).0;
            let acting = &mut ws.acting[range];
            self.gradient_chunk(&at, heads, start, mask, false, acting, terms);
        }
    }

    /// Phase 3 up to robot i's commanded input (`eq:u_i`): the gather of its out-edges'
    /// $\xi_e = k_e \nabla \bar V_e$ (`gains` indexed by edge; `None` without adaptive gains),
    /// its leader input at `t_s`, and $u_i$.
    pub(crate) fn robot_input(
        &self,
        i: usize,
        t_s: f64,
        gains: Option<&[f64]>,
        ws: &Workspace,
    ) -> Vector3<f64> {
        let (_, bp) = self.gather::<false>(&ws.acting, &ws.terms.view(), gains, i);
        let heading = || Vector2::new(ws.hc[i], ws.hs[i]);
        let leader = self.leader_input(self.leader_of[i], t_s, heading);
        self.commanded_input(bp, leader)
    }

    /// The rest of phase 3 for robot i from its input `u`, its actuator's disturbance
    /// $\delta^u_i$ and, with the observer, $(\hat p_i, \bar p_i, \hat\delta_i)$.
    pub(crate) fn robot_rates(
        &self,
        u: &Vector3<f64>,
        delta_u_mps: Vector2<f64>,
        observer_in: Option<(Vector2<f64>, Vector2<f64>, Vector2<f64>)>,
    ) -> RobotRates {
        let p_dot = applied_velocity_with(u, delta_u_mps);
        let mut law_rate = p_dot;
        let mut drive_w = None;
        let mut observer = None;
        if let (Some(obs), Some((p_hat, p_bar, d_hat))) = (&self.cfg.observer, observer_in) {
            let ObserverRates {
                w,
                p_bar_dot,
                d_hat_dot,
                ..
            } = observer_rates(obs, u, p_hat, p_bar, d_hat);
            if obs.drive_with_w {
                drive_w = Some(w);
            }
            observer = Some((p_bar_dot, d_hat_dot));
            // The law reads p̄ with absolute sensing; with relative sensing it reads the true
            // relative positions, whose rate is the applied velocity.
            if !self.relative {
                law_rate = p_bar_dot;
            }
        }
        RobotRates {
            s_dot: Vector3::new(law_rate.x, law_rate.y, u.z),
            drive_w,
            observer,
        }
    }

    /// The broadcast form of a [`Substitute`] at `t_s` for a tail whose absolute measurement is
    /// `own` $= \hat p_i(t)$ (world, m) and heading `h` (world unit vector):
    /// $R(\theta_i)^\top(\hat p_j + (t - t_s)\hat u_j - \hat p_i)$ (body frame, m), `None`
    /// outside the FOV. The swarm's law reads it for a reacting edge, and so does the split's
    /// robot in place of its camera ([`Dynamics::robot_camera`]).
    #[inline]
    pub(crate) fn substitute_form(
        &self,
        s: &Substitute,
        t_s: f64,
        own: Vector2<f64>,
        h: Vector2<f64>,
    ) -> Option<Vector2<f64>> {
        let head = s.head_m + s.head_mps * (t_s - s.sent_s);
        let z = body::body_from_world(h, head - own);
        body::strictly_inside(&self.cfg.potentials.fov, &z).then_some(z)
    }

    /// What robot i's law reads of its out-edges at a stage (relative sensing), into `camera`
    /// (one entry per out-edge, the camera's $z_{ij}$ as the world rendered them): the camera,
    /// or for a reacting edge the broadcast form of its substitute ([`Dynamics::substitute_form`])
    /// from the measured position `measured` ([`Dynamics::world_measured_position`]), the
    /// heading $\theta_i$ (rad) and the stage's time.
    pub(crate) fn robot_camera(
        &self,
        i: usize,
        t_s: f64,
        theta_rad: f64,
        measured: Vector2<f64>,
        camera: &mut [Option<Vector2<f64>>],
    ) {
        if self.substitutes_on == 0 {
            return;
        }
        let own = self.detector_position(measured);
        let h = self.unit_heading(theta_rad);
        for (z, e) in camera.iter_mut().zip(self.graph.out_edges(i)) {
            if let Some(s) = &self.substitute[e] {
                *z = self.substitute_form(s, t_s, own, h);
            }
        }
    }

    /// Whether the law reads the camera's $z_{ij}$ (relative sensing).
    pub(crate) fn reads_cameras(&self) -> bool {
        self.relative
    }
}

/// The stages of a step of `integrator` (1 for Euler, 4 for RK4).
pub(crate) fn stage_count(integrator: Integrator) -> usize {
    match integrator {
        Integrator::Euler => 1,
        Integrator::Rk4 => 4,
    }
}

/// The node $c_s$ of stage s ≥ 1 of RK4: the stage reads $t + c_s \Delta t$ and
/// $x + c_s \Delta t\, k_{s-1}$ ([`Dynamics::integrate`]).
pub(crate) fn rk4_node(stage: usize) -> f64 {
    RK4_LATER_STAGES[stage - 1].1
}

/// One part of the state after stage `stage` of a step of `dt_s` by `integrator`, with the
/// stages' derivatives `k` of that part so far: the next stage's input into `y` (`None`
/// returned), or at the last stage the step's end into `y` and whether every entry stays below
/// [`STATE_LIMIT`] (`Some`). Entry by entry the operations of [`Dynamics::integrate`].
pub(crate) fn advance_part(
    integrator: Integrator,
    dt_s: f64,
    stage: usize,
    x: &[f64],
    k: &[Vec<f64>; 4],
    y: &mut [f64],
) -> Option<bool> {
    match (integrator, stage) {
        (Integrator::Euler, _) => {
            for ((y, &x), &k) in y.iter_mut().zip(x).zip(&k[0]) {
                *y = advance(x, dt_s, k);
            }
        }
        (Integrator::Rk4, 0..=2) => {
            let c_dt = rk4_node(stage + 1) * dt_s;
            for ((y, &x), &k) in y.iter_mut().zip(x).zip(&k[stage]) {
                *y = advance(x, c_dt, k);
            }
            return None;
        }
        (Integrator::Rk4, _) => {
            let dt6 = dt_s / 6.0;
            for (q, y) in y.iter_mut().enumerate() {
                *y = rk4_combine(x[q], dt6, k[0][q], k[1][q], k[2][q], k[3][q]);
            }
        }
    }
    Some(y.iter().fold(true, below_state_limit))
}

impl Workspace {
    /// The acting flags of the edges of `range`.
    pub(crate) fn acting_of(&self, range: std::ops::Range<usize>) -> &[bool] {
        &self.acting[range]
    }

    /// The edge models of the last evaluation (every edge's entry).
    pub(crate) fn models(&self) -> &[EdgeModel] {
        &self.models
    }

    /// What one tail's pass of the adaptive law reads and writes: every edge model, and
    /// $\partial F / \partial k_e$ and $F_e$ of the edges of `range`.
    pub(crate) fn tail_buffers(
        &mut self,
        range: std::ops::Range<usize>,
    ) -> (&[EdgeModel], &mut [f64], &mut [f64]) {
        (
            &self.models,
            &mut self.adaptive.df_dk[range.clone()],
            &mut self.adaptive.cost_by_edge[range],
        )
    }
}
