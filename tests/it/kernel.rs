//! The fast arithmetic ([`Kernel::Fast`]): close to the exact one, really in use, and refused
//! outside the plain law.

use fov_core::faults::{Axes, Fault, FaultTarget, Signal};
use fov_core::formation;
use fov_core::swarm::{Integrator, Kernel, Swarm, SwarmConfig};
use fov_core::{DiGraph, Fov};
use fov_sim::scenario::Scenario;
use nalgebra::Vector3;

/// Runs `steps` steps of the same swarm with both kernels; the largest difference of any state
/// entry at any step, and of the Lyapunov value V (relative).
fn fast_vs_exact(
    cfg: &SwarmConfig,
    graph: &DiGraph,
    poses: &[Vector3<f64>],
    steps: u64,
) -> (f64, f64) {
    let mk = |kernel| {
        let c = SwarmConfig {
            kernel,
            ..cfg.clone()
        };
        Swarm::new(c, graph.clone(), poses).unwrap()
    };
    let (mut exact, mut fast) = (mk(Kernel::Exact), mk(Kernel::Fast));
    let (mut dx, mut dv) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        assert_eq!(exact.step().unwrap(), fast.step().unwrap());
        for (a, b) in exact.state().iter().zip(fast.state()) {
            dx = dx.max((a - b).abs());
        }
        let (va, vb) = (exact.monitor().v, fast.monitor().v);
        dv = dv.max((va - vb).abs() / va.abs().max(1e-300));
    }
    (dx, dv)
}

#[test]
fn fast_kernel_follows_the_exact_one_closely_and_is_really_used() {
    let fov = Fov::default();
    // Headings that change in every step, so that the polynomial (cos, sin) is exercised.
    let mut f = formation::chain(300, 4.0, &fov, 0.5).unwrap();
    for (k, p) in f.poses.iter_mut().enumerate() {
        p.z = 0.05 * (k as f64).sin();
    }
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let cfg = SwarmConfig {
            integrator,
            leaders: crate::velocity_leaders(&f, 0.02),
            faults: vec![Fault {
                target: FaultTarget::Actuator,
                robot: 7,
                axes: Axes::Both,
                signal: Signal::Sine {
                    amplitude: 0.1,
                    frequency_hz: 0.2,
                    phase_rad: 0.0,
                },
                start_s: 0.0,
                end_s: f64::INFINITY,
            }],
            ..SwarmConfig::default()
        };
        let (dx, dv) = fast_vs_exact(&cfg, &f.graph(), &f.poses, 1_000);
        assert!(dx <= 1e-9, "{integrator:?}: states differ by {dx:e} m");
        assert!(dv <= 1e-9, "{integrator:?}: V differs by {dv:e} (relative)");
        assert!(
            dx > 0.0,
            "{integrator:?}: the fast arithmetic changed no bit"
        );
    }
    // The paper's nominal experiment, whole.
    let b = Scenario::builtin("paper-nominal").unwrap().build().unwrap();
    let (dx, dv) = fast_vs_exact(&b.config, &b.graph, &b.poses, b.steps);
    assert!(dx <= 1e-9, "paper-nominal: states differ by {dx:e} m");
    assert!(dv <= 1e-9, "paper-nominal: V differs by {dv:e} (relative)");
}

#[test]
fn fast_kernel_is_refused_outside_the_plain_law() {
    for name in ["paper", "paper-adaptive", "paper-relative", "matlab-n5"] {
        let mut sc = Scenario::builtin(name).unwrap();
        sc.kernel = fov_sim::scenario::KernelKind::Fast;
        let err = sc
            .build()
            .err()
            .unwrap_or_else(|| panic!("{name}: fast accepted"));
        let text = err.to_string();
        assert!(
            text.contains("`kernel`") && text.contains("found \"fast\" with"),
            "{name}: {text}"
        );
    }
    // A sensor fault set online is refused too, and leaves the faults as they were.
    let mut sc = Scenario::builtin("paper-nominal").unwrap();
    sc.kernel = fov_sim::scenario::KernelKind::Fast;
    let b = sc.build().unwrap();
    let mut s = Swarm::new(b.config, b.graph, &b.poses).unwrap();
    let fault = |target| Fault {
        target,
        robot: 1,
        axes: Axes::Both,
        signal: Signal::Constant { value: 0.1 },
        start_s: 0.0,
        end_s: f64::INFINITY,
    };
    let err = s.set_faults(vec![fault(FaultTarget::Sensor)]).unwrap_err();
    assert!(err.to_string().contains("a sensor fault"), "{err}");
    assert!(s.config().faults.is_empty());
    s.set_faults(vec![fault(FaultTarget::Actuator)]).unwrap();
    s.step().unwrap();
}

#[test]
fn fast_kernel_flushes_subnormal_state_entries_and_exact_keeps_them() {
    let fov = Fov::default();
    let mut f = formation::chain(6, 4.0, &fov, 0.5).unwrap();
    // A heading a hair off the axis: subnormal, as a converged formation's decay produces.
    f.poses[2].z = 1e-310;
    let subnormal = |s: &Swarm| s.state().iter().filter(|v| v.is_subnormal()).count();
    for (kernel, integrator) in [
        (Kernel::Exact, Integrator::Euler),
        (Kernel::Fast, Integrator::Euler),
        (Kernel::Fast, Integrator::Rk4),
    ] {
        let cfg = SwarmConfig {
            kernel,
            integrator,
            leaders: crate::velocity_leaders(&f, 0.0),
            ..SwarmConfig::default()
        };
        let mut s = Swarm::new(cfg, f.graph(), &f.poses).unwrap();
        assert_eq!(subnormal(&s), 1);
        for _ in 0..10 {
            s.step().unwrap();
        }
        match kernel {
            Kernel::Exact => assert!(subnormal(&s) >= 1, "the exact kernel keeps the subnormal"),
            Kernel::Fast => assert_eq!(subnormal(&s), 0, "{integrator:?}: {:?}", s.state()),
        }
    }
}
