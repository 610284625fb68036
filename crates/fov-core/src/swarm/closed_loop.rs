//! The closed loop as the [`Detector`](crate::detector::Detector) reads it: [`ClosedLoop`] for
//! [`Dynamics`], from its configuration, its fault indices and its FOV measurements.

use crate::config::{Integrator, Kernel};
use crate::detector::ClosedLoop;
use crate::graph::DiGraph;
use crate::step::{Dynamics, Workspace};
use nalgebra::Vector2;

impl ClosedLoop for Dynamics {
    #[inline(always)]
    fn graph(&self) -> &DiGraph {
        Dynamics::graph(self)
    }

    #[inline(always)]
    fn dt_s(&self) -> f64 {
        self.config().dt_s
    }

    #[inline(always)]
    fn integrator(&self) -> Integrator {
        self.config().integrator
    }

    #[inline(always)]
    fn sensor_offset_m(&self, i: usize, t_s: f64) -> Vector2<f64> {
        self.sensor_total(i, t_s)
    }

    #[inline(always)]
    fn actuator_offset_mps(&self, i: usize, t_s: f64) -> Vector2<f64> {
        self.actuator_total(i, t_s)
    }

    #[inline(always)]
    fn measurement(&self, e: usize, t_s: f64, x: &[f64], h: Vector2<f64>) -> Option<Vector2<f64>> {
        Dynamics::measurement(self, e, t_s, x, h)
    }

    #[inline(always)]
    fn network(&self) -> Option<crate::config::NetworkConfig> {
        self.config().network
    }
}

/// The closed loop at the end of a step, as the detector samples it: [`Dynamics`] with what
/// the step already holds. The faults' values at the two times a sample reads (the step's start
/// and end, each evaluated once per step instead of once per robot and edge that reads them),
/// the camera faults' offsets at the step's end (the workspace's, which the next step's law
/// reads too) and the headings of the state (the workspace's, when they are the C library's sine and
/// cosine, as [`crate::geometry::heading`] computes them). Every answer is the same number as
/// [`Dynamics`]' own: a time other than the two is evaluated as there.
pub(crate) struct SampledStep<'a> {
    d: &'a Dynamics,
    /// Fault values ([`Dynamics::fault_values`]) at the times whose bits are given: the step's
    /// start, and what the workspace holds (its end).
    faults_at: [(u64, &'a [Vector2<f64>]); 2],
    /// The workspace: the headings of the sampled state and the camera offsets it holds.
    ws: &'a Workspace,
}

/// The `held` values if they are for the time `t_s` (`held` gives their time's bits).
#[inline(always)]
fn held_at(held: Option<(u64, &[Vector2<f64>])>, t_s: f64) -> Option<&[Vector2<f64>]> {
    held.filter(|(t, _)| *t == t_s.to_bits()).map(|(_, v)| v)
}

impl<'a> SampledStep<'a> {
    /// The step of `d` whose start's fault values are `before` (with its time's bits) and
    /// whose end the workspace `ws` describes.
    pub(crate) fn new(
        d: &'a Dynamics,
        before: (u64, &'a [Vector2<f64>]),
        ws: &'a Workspace,
    ) -> Self {
        Self {
            d,
            faults_at: [before, ws.held_fault_values().unwrap_or(before)],
            ws,
        }
    }

    /// The fault values at `t_s`, if they are held.
    #[inline(always)]
    fn values_at(&self, t_s: f64) -> Option<&[Vector2<f64>]> {
        let bits = t_s.to_bits();
        self.faults_at
            .iter()
            .find(|(t, _)| *t == bits)
            .map(|(_, v)| *v)
    }
}

impl ClosedLoop for SampledStep<'_> {
    #[inline(always)]
    fn graph(&self) -> &DiGraph {
        self.d.graph()
    }

    #[inline(always)]
    fn dt_s(&self) -> f64 {
        self.d.config().dt_s
    }

    #[inline(always)]
    fn integrator(&self) -> Integrator {
        self.d.config().integrator
    }

    #[inline(always)]
    fn sensor_offset_m(&self, i: usize, t_s: f64) -> Vector2<f64> {
        match self.values_at(t_s) {
            Some(v) => self.d.sensor_total_from(v, i),
            None => self.d.sensor_total(i, t_s),
        }
    }

    #[inline(always)]
    fn actuator_offset_mps(&self, i: usize, t_s: f64) -> Vector2<f64> {
        match self.values_at(t_s) {
            Some(v) => self.d.actuator_total_from(v, i),
            None => self.d.actuator_total(i, t_s),
        }
    }

    #[inline(always)]
    fn measurement(&self, e: usize, t_s: f64, x: &[f64], h: Vector2<f64>) -> Option<Vector2<f64>> {
        let offsets = held_at(self.ws.held_camera_offsets(), t_s);
        self.d.measurement_with(e, t_s, x, h, offsets)
    }

    #[inline(always)]
    fn heading(&self, i: usize, x: &[f64]) -> Vector2<f64> {
        if self.d.config().kernel == Kernel::Exact {
            let (hc, hs) = self.ws.headings();
            Vector2::new(hc[i], hs[i])
        } else {
            crate::geometry::heading(x[3 * i + 2])
        }
    }

    #[inline(always)]
    fn network(&self) -> Option<crate::config::NetworkConfig> {
        self.d.config().network
    }
}
