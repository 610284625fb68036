//! The closed loop as the [`Detector`](crate::detector::Detector) reads it: [`ClosedLoop`] for
//! [`Dynamics`], from its configuration, its fault indices and its FOV measurements.

use crate::config::Integrator;
use crate::detector::ClosedLoop;
use crate::graph::DiGraph;
use crate::step::Dynamics;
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
