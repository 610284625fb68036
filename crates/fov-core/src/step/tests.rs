//! Tests of the step: the fused step against the phased one, the integrators alone against
//! the swarm's step, and the parallel evaluation against the sequential one.

use super::*;
use crate::formation;
use crate::geometry::Fov;
use crate::swarm::{Leader, LeaderMotion, Swarm};

fn chain_config(n: usize, integrator: Integrator) -> (SwarmConfig, formation::Formation) {
    let f = formation::chain(n, 4.0, &Fov::default(), 0.5).unwrap();
    let cfg = SwarmConfig {
        integrator,
        leaders: vec![Leader {
            robot: n - 1,
            motion: LeaderMotion::Velocity {
                vx_mps: 0.1,
                vy_mps: 0.0,
                yaw_rate_rps: 0.02,
            },
        }],
        ..SwarmConfig::default()
    };
    (cfg, f)
}

/// Every leader of `f` at the world-frame velocity (`vx_mps`, `vy_mps`), turning at
/// `yaw_rate_rps`.
fn velocity_leaders(
    f: &formation::Formation,
    vx_mps: f64,
    vy_mps: f64,
    yaw_rate_rps: f64,
) -> Vec<Leader> {
    f.leaders
        .iter()
        .map(|&robot| Leader {
            robot,
            motion: LeaderMotion::Velocity {
                vx_mps,
                vy_mps,
                yaw_rate_rps,
            },
        })
        .collect()
}

/// [`Dynamics::integrate`] called alone reproduces the swarm's step bit for bit, and its Euler step is
/// x + dt·f(t, x).
#[test]
fn integrate_alone_is_the_swarm_step() {
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let (cfg, f) = chain_config(40, integ);
        let mut swarm = Swarm::new(cfg.clone(), f.graph(), &f.poses).unwrap();
        let d = Dynamics::new(cfg, f.graph()).unwrap();
        let x0 = d.initial_state(&f.poses);
        assert_eq!(x0, swarm.state());
        let (mut ws, mut st) = (d.workspace(), d.stages());
        let mut mask = vec![false; d.graph().edge_count()];
        let mut x1 = vec![0.0; d.state_len()];
        d.integrate(
            0.0,
            &x0,
            &x0,
            Mask::Update(&mut mask),
            &mut x1,
            &mut st,
            &mut ws,
            &mut |_, _, _| {},
        )
        .unwrap();
        swarm.step().unwrap();
        assert_eq!(x1, swarm.state(), "{integ:?}");
        assert!(mask.iter().all(|&a| a));
        let mut f0 = vec![0.0; d.state_len()];
        d.rhs(0.0, &x0, &x0, Mask::Frozen(&mask), &mut f0, &mut ws)
            .unwrap();
        assert_eq!(f0, st.k1());
        if integ == Integrator::Euler {
            for q in 0..x0.len() {
                assert_eq!(x1[q], x0[q] + 0.01 * f0[q]);
            }
        }
        // Only the leader has an exogenous input; the followers descend their potentials.
        assert_eq!(f0[3 * 39], 0.1);
        assert!(f0[0].abs() > 0.0);
    }
}

/// The fused step of [`Swarm::step`] is the phased step ([`Dynamics::integrate`], the
/// monitor of the first stage, the FOV test of the next state) bit for bit: states, masks,
/// FOV tests, losses and monitor, with both integrators, the monitor on and off, one and two
/// threads, turning leaders, actuator faults and edges that are lost.
#[test]
fn fused_step_equals_the_phased_step() {
    use crate::faults::{Axes, Fault, FaultTarget, Signal};
    use crate::swarm::{Monitor, state_monitor};
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let fov = Fov::default();
    let shapes = [
        formation::chain(7, 3.85, &fov, 0.5).unwrap(),
        formation::chain(3_000, 4.0, &fov, 0.5).unwrap(),
        formation::tree(40, 3, 3.0, &fov, 0.5).unwrap(),
        // Edges 0..4 sorted as (0,1), (0,3), (1,0), (2,3): the FOV test's ready list of the one
        // block is 0, 2 (both robots ≤ 1) then 1, 3 (robot 3), not ascending.
        formation::Formation {
            poses: vec![
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(4.0, 0.5, std::f64::consts::PI),
                Vector3::new(0.0, -3.0, 0.0),
                Vector3::new(4.0, -1.0, 0.0),
            ],
            edges: vec![(0, 1), (0, 3), (1, 0), (2, 3)],
            leaders: vec![3],
        },
        // A 300-robot chain with robots 0 and 299 relabelled: robot 0 leads and is seen by 298,
        // so the folded monitor's terms of robot 0 are due only after robot 298 (no ring).
        {
            let mut f = formation::chain(300, 4.0, &fov, 0.5).unwrap();
            let relabel = |v: usize| match v {
                0 => 299,
                299 => 0,
                v => v,
            };
            f.poses.swap(0, 299);
            for e in &mut f.edges {
                *e = (relabel(e.0), relabel(e.1));
            }
            f.leaders = f.leaders.iter().map(|&l| relabel(l)).collect();
            f
        },
    ];
    // The folded monitor's ring of per-robot slots: used, wrapped, and not used.
    let masks: Vec<(usize, usize)> = shapes
        .iter()
        .map(|f| {
            let d = Dynamics::new(SwarmConfig::default(), f.graph()).unwrap();
            (f.poses.len(), d.mon_slot_mask)
        })
        .collect();
    assert!(
        masks
            .iter()
            .any(|&(n, m)| m == MON_RING - 1 && n > MON_RING)
    );
    assert_eq!(masks.last(), Some(&(300, usize::MAX)));
    for f in &shapes {
        let n = f.poses.len();
        for (integrator, monitor, threads, speed, faults) in [
            (Integrator::Euler, false, 1, 0.1, false),
            (Integrator::Euler, true, 1, 0.1, true),
            (Integrator::Rk4, true, 1, 0.1, false),
            (Integrator::Rk4, false, 1, 0.1, true),
            (Integrator::Euler, true, 2, 0.1, true),
            (Integrator::Rk4, false, 2, 0.1, false),
            (Integrator::Euler, true, 1, 40.0, false),
            (Integrator::Rk4, true, 2, 40.0, false),
            // Without the monitor a step reads the first-stage edges the step before cached.
            (Integrator::Euler, false, 2, 0.1, true),
            (Integrator::Euler, false, 1, 40.0, true),
            (Integrator::Euler, false, 2, 40.0, false),
            (Integrator::Rk4, false, 1, 40.0, false),
            (Integrator::Rk4, false, 2, 40.0, true),
        ] {
            let cfg = SwarmConfig {
                integrator,
                monitor,
                threads,
                k_theta: 0.7,
                leaders: velocity_leaders(f, speed, 0.03, 0.2),
                faults: if faults {
                    (0..n)
                        .step_by(2)
                        .map(|robot| Fault {
                            target: FaultTarget::Actuator,
                            robot,
                            axes: Axes::Both,
                            signal: Signal::Sine {
                                amplitude: 0.3,
                                frequency_hz: 1.0,
                                phase_rad: 0.0,
                            },
                            start_s: 0.0,
                            end_s: f64::INFINITY,
                        })
                        .collect()
                } else {
                    Vec::new()
                },
                ..SwarmConfig::default()
            };
            let mut swarm = Swarm::new(cfg.clone(), f.graph(), &f.poses).unwrap();
            let d = Dynamics::new(cfg, f.graph()).unwrap();
            assert!(d.fused());
            let mut x = d.initial_state(&f.poses);
            let (mut ws, mut st) = (d.workspace(), d.stages());
            let m = d.graph().edge_count();
            let mut mask = vec![false; m];
            let mut inside = vec![false; m];
            d.headings(&x, &mut ws);
            d.update_inside(&x, &mut ws, &mut inside);
            assert_eq!(inside, swarm.inside());
            let mut x1 = vec![0.0; d.state_len()];
            let mut lost_any = false;
            for k in 0..60 {
                let t = k as f64 * d.cfg.dt_s;
                let mut mon = Monitor::default();
                let x0 = x.clone();
                d.integrate(
                    t,
                    &x,
                    &x,
                    Mask::Update(&mut mask),
                    &mut x1,
                    &mut st,
                    &mut ws,
                    &mut |d, k1, w| {
                        d.monitor(t, &x0, k1, w, &mut mon);
                        state_monitor(d, &x0, w, &mut mon);
                    },
                )
                .unwrap();
                std::mem::swap(&mut x, &mut x1);
                d.headings(&x, &mut ws);
                let (lost, first) = d.update_inside(&x, &mut ws, &mut inside);
                lost_any |= lost > 0;
                let out = swarm.step().unwrap();
                assert_eq!(bits(&x), bits(swarm.state()), "step {k}");
                assert_eq!(mask, swarm.acting());
                assert_eq!(inside, swarm.inside());
                assert_eq!((lost, first), (out.edges_lost, out.first_lost_edge));
                if monitor {
                    let s = swarm.monitor();
                    for (a, b) in [
                        (mon.t_s, s.t_s),
                        (mon.v, s.v),
                        (mon.v_dot, s.v_dot),
                        (mon.p_ext, s.p_ext),
                        (mon.dissipation, s.dissipation),
                        (mon.min_side_distance_m, s.min_side_distance_m),
                        (mon.max_formation_error_m, s.max_formation_error_m),
                    ] {
                        assert_eq!(a.to_bits(), b.to_bits(), "monitor at step {k}");
                    }
                }
            }
            assert_eq!(
                lost_any,
                speed > 1.0,
                "edges are lost only with the fast leader"
            );
        }
    }
}

/// The parallel phases give the sequential vector field bit for bit.
#[test]
fn parallel_rhs_equals_sequential() {
    let (cfg, f) = chain_config(3 * CHUNK + 17, Integrator::Euler);
    let d = Dynamics::new(cfg, f.graph()).unwrap();
    let x0 = d.initial_state(&f.poses);
    let mask = vec![true; d.graph().edge_count()];
    let mut seq = vec![0.0; d.state_len()];
    let mut ws = d.workspace();
    d.rhs(0.3, &x0, &x0, Mask::Frozen(&mask), &mut seq, &mut ws)
        .unwrap();
    let (b_seq, bp_seq) = (ws.node_b.clone(), ws.node_bp.clone());
    let mut par = vec![0.0; d.state_len()];
    ws.set_parallel(true);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    pool.install(|| d.rhs(0.3, &x0, &x0, Mask::Frozen(&mask), &mut par, &mut ws))
        .unwrap();
    assert_eq!(seq, par);
    assert_eq!(b_seq, ws.node_b);
    assert_eq!(bp_seq, ws.node_bp);
}

/// The bits of every state entry and of the monitor's V and V̇ over `steps` steps of `cfg` on
/// `f`, in the generic build (`generic`) or the build the processor takes.
fn trace_in_build(
    cfg: &SwarmConfig,
    f: &formation::Formation,
    steps: usize,
    generic: bool,
) -> Vec<u64> {
    crate::isa::GENERIC_ONLY.with(|g| g.set(generic));
    let mut s = Swarm::new(cfg.clone(), f.graph(), &f.poses).unwrap();
    let mut trace = Vec::new();
    for _ in 0..steps {
        s.step().unwrap();
        trace.extend(s.state().iter().map(|v| v.to_bits()));
        trace.push(s.monitor().v.to_bits());
        trace.push(s.monitor().v_dot.to_bits());
    }
    crate::isa::GENERIC_ONLY.with(|g| g.set(false));
    trace
}

/// The AVX2 build of the fused step gives the generic build's trajectory bit for bit, with
/// both kernels, both integrators and the monitor; the generic build also calls the C library's
/// `exp` per lane where the AVX2 one runs it on vector lanes (`libm_lanes`), so this compares
/// those too (on a processor without AVX2 both runs take the generic build and the test holds
/// trivially).
#[test]
fn the_avx2_build_of_the_fused_step_equals_the_generic_one() {
    use crate::swarm::Kernel;
    let fov = Fov::default();
    let mut f = formation::tree(300, 3, 3.0, &fov, 0.5).unwrap();
    for (k, p) in f.poses.iter_mut().enumerate() {
        p.z += 0.05 * (k as f64).sin();
    }
    for kernel in [Kernel::Exact, Kernel::Fast] {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let cfg = SwarmConfig {
                kernel,
                integrator,
                threads: 1,
                leaders: velocity_leaders(&f, 0.1, 0.0, 0.1),
                ..SwarmConfig::default()
            };
            let run = |generic: bool| trace_in_build(&cfg, &f, 100, generic);
            assert!(run(false) == run(true), "{kernel:?} {integrator:?}");
        }
    }
}

/// The AVX2 build of the phased step's parts that have one (the adaptive gains' edge phase and
/// law, the per-robot phase) gives the generic build's trajectory, gains and monitor bit for
/// bit: adaptive gains with and without the observer and a sensor fault, in absolute and in
/// relative sensing, both integrators, on a tree whose headings change and whose last lane
/// group is partial (on a processor without AVX2 both runs take the generic build and the test
/// holds trivially). The detector's sample has an AVX2 build too; `tests/it/resilience.rs`
/// compares it with the full sample, which has none.
#[test]
fn the_avx2_build_of_the_phased_step_equals_the_generic_one() {
    use crate::adaptive::AdaptiveConfig;
    use crate::faults::{Axes, Signal};
    use crate::swarm::ObserverConfig;
    let fov = Fov::default();
    let mut f = formation::tree(61, 3, 3.0, &fov, 0.5).unwrap();
    for (k, p) in f.poses.iter_mut().enumerate() {
        p.z += 0.05 * (k as f64).sin();
    }
    let ramp = Fault {
        target: FaultTarget::Sensor,
        robot: 4,
        axes: Axes::Both,
        signal: Signal::Ramp { slope_per_s: 0.2 },
        start_s: 0.0,
        end_s: f64::INFINITY,
    };
    let cases = [Sensing::Absolute, Sensing::Relative]
        .into_iter()
        .flat_map(|s| [None, Some(ObserverConfig::default())].map(|o| (s, o)));
    for (sensing, observer) in cases {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let cfg = SwarmConfig {
                integrator,
                sensing,
                threads: 1,
                adaptive: Some(AdaptiveConfig::default()),
                observer,
                faults: vec![ramp],
                leaders: velocity_leaders(&f, 0.1, 0.0, 0.1),
                ..SwarmConfig::default()
            };
            let run = |generic: bool| trace_in_build(&cfg, &f, 60, generic);
            let observed = cfg.observer.is_some();
            assert!(
                run(false) == run(true),
                "{sensing:?}, observer {observed}, {integrator:?}"
            );
        }
    }
}

/// The position of robot `v` that the law reads: the true one from `x`, or the workspace's.
fn law_pos(d: &Dynamics, x: &[f64], ws: &Workspace, v: usize) -> Vector2<f64> {
    edges::law_positions(d.reads_true_positions(), x, &ws.px, &ws.py)(v)
}

/// In absolute sensing the edge phase runs on lanes ([`lanes::gradient`]; [`lanes::hessian`]
/// with adaptive gains); per edge it gives the scalar kernel's numbers bit for bit: the mask of [`Fov::contains_at_heading`], and for every acting
/// edge the gradient and the value of `gradient_at_heading` (and with adaptive gains the edge
/// model of `evaluate_at_heading`); an edge outside the mask, or whose head has crossed a
/// side, does not act. With and without adaptive gains; on the true positions and, with the
/// observer, on the estimates; with the mask computed and frozen; over 19 edges, so that the
/// last lane group is partial.
#[test]
fn edge_lanes_equal_the_scalar_kernel() {
    use crate::adaptive::AdaptiveConfig;
    use crate::swarm::ObserverConfig;
    for (adaptive, observer) in [
        (None, None),
        (None, Some(ObserverConfig::default())),
        (Some(AdaptiveConfig::default()), None),
        (
            Some(AdaptiveConfig::default()),
            Some(ObserverConfig::default()),
        ),
    ] {
        let with_gains = adaptive.is_some();
        let (mut cfg, mut f) = chain_config(20, Integrator::Euler);
        cfg.adaptive = adaptive;
        cfg.observer = observer;
        // Off the straight line (where ∂V̄/∂y and ∂V̄/∂θ vanish); every fifth robot looks
        // away, so that its out-edge leaves its FOV.
        for (k, p) in f.poses.iter_mut().enumerate() {
            p.y += 0.2 * (k as f64).sin();
            p.z += 0.05 * (k as f64).cos();
        }
        for k in (2..20).step_by(5) {
            f.poses[k].z += std::f64::consts::PI;
        }
        let d = Dynamics::new(cfg, f.graph()).unwrap();
        let x0 = d.initial_state(&f.poses);
        let m = d.graph().edge_count();
        let pp = &d.cfg.potentials;
        let margin = d.cfg.edge_margin_m;
        let mut out = vec![0.0; d.state_len()];
        let mut ws = d.workspace();
        let check = |mask: &[bool], ws: &Workspace| {
            let (mut acting, mut idle) = (0, 0);
            for e in 0..m {
                let (i, j) = (d.tail[e], d.head[e]);
                let pos = |v: usize| law_pos(&d, &x0, ws, v);
                let h = Vector2::new(ws.hc[i], ws.hs[i]);
                let (g, hess) = pp.evaluate_at_heading(&pos(i), h, &pos(j));
                assert_eq!(g, pp.gradient_at_heading(&pos(i), h, &pos(j)));
                let acts = mask[e] && g.min_delta_m() > 0.0;
                assert_eq!(ws.acting[e], acts, "edge {e}");
                if with_gains {
                    assert_eq!(ws.models[e].active, acts, "edge {e}");
                }
                if !acts {
                    idle += 1;
                    continue;
                }
                acting += 1;
                let gp = g.grad_p();
                assert_eq!(
                    [
                        ws.terms.gx[e],
                        ws.terms.gy[e],
                        ws.terms.gth[e],
                        ws.terms.value[e]
                    ]
                    .map(f64::to_bits),
                    [gp.x, gp.y, g.dtheta(), g.value()].map(f64::to_bits),
                    "edge {e}"
                );
                if !with_gains {
                    continue;
                }
                let k_p = d.cfg.k_p;
                let model = EdgeModel {
                    active: true,
                    m: -gp * k_p,
                    dm_dp: -hess.hess_pp * k_p,
                    dm_dtheta: -hess.hess_ptheta * k_p,
                    q: pos(i) - pos(j),
                    vbar: g.value(),
                };
                assert_eq!(ws.models[e], model, "edge {e}");
            }
            assert!(acting > 0 && idle > 0, "{acting} acting, {idle} idle edges");
        };
        // The mask computed at x0: the scalar FOV test of every edge.
        let mut mask = vec![false; m];
        d.rhs(0.0, &x0, &x0, Mask::Update(&mut mask), &mut out, &mut ws)
            .unwrap();
        for e in 0..m {
            let (i, j) = (d.tail[e], d.head[e]);
            let p = |v: usize| law_pos(&d, &x0, &ws, v);
            let h = Vector2::new(ws.hc[i], ws.hs[i]);
            assert_eq!(
                mask[e],
                pp.fov.contains_at_heading(&p(i), h, &p(j), margin),
                "edge {e}"
            );
        }
        assert!(mask.iter().any(|&v| !v) && mask.iter().any(|&v| v));
        check(&mask, &ws);
        // Frozen all on: the edges whose head is outside stop acting by the side distances.
        let all = vec![true; m];
        d.rhs(0.0, &x0, &x0, Mask::Frozen(&all), &mut out, &mut ws)
            .unwrap();
        check(&all, &ws);
    }
}

/// The fold of [`EdgeExtremes`] gives the same bits in every order of the edges (with signed
/// zeros: −0 counts as +0, and NaN is skipped), and over a run it equals the join of its folds
/// over the two parts of any split.
#[test]
fn edge_extremes_fold_in_any_order_and_join_as_the_whole() {
    let sides = [
        [0.5, 0.0, 2.0],
        [f64::NAN, -0.0, 3.0],
        [0.0, 1.0, -0.0],
        [4.0, f64::NAN, 0.25],
        [-0.0, 0.0, 9.0],
    ];
    let forms = [0.0, 1.5, f64::NAN, 1.5, -0.0];
    let fold = |order: &[usize]| {
        let mut x = EdgeExtremes::default();
        for &e in order {
            x.add(&sides[e], forms[e]);
        }
        x
    };
    let bits = |x: EdgeExtremes| {
        (
            x.min_side_distance_m.to_bits(),
            x.max_formation_error_m.to_bits(),
        )
    };
    let all: Vec<usize> = (0..sides.len()).collect();
    let whole = fold(&all);
    assert_eq!(bits(whole), (0.0f64.to_bits(), 1.5f64.to_bits()));
    // Every order (Heap's algorithm over the 120 permutations).
    let mut order = all.clone();
    let mut c = vec![0; order.len()];
    let mut k = 0;
    let mut seen = 1;
    while k < order.len() {
        if c[k] < k {
            order.swap(if k % 2 == 0 { 0 } else { c[k] }, k);
            assert_eq!(bits(fold(&order)), bits(whole), "order {order:?}");
            seen += 1;
            c[k] += 1;
            k = 0;
        } else {
            c[k] = 0;
            k += 1;
        }
    }
    assert_eq!(seen, 120);
    for at in 0..=sides.len() {
        let joined = fold(&all[..at]).join(fold(&all[at..]));
        assert_eq!(bits(joined), bits(whole), "split at {at}");
    }
    // Of ±0 alone: +0 for both, whichever comes first.
    let zeros = |a: f64, b: f64| {
        let mut x = EdgeExtremes::default();
        x.add(&[a, b, 1.0], -0.0);
        x.add(&[1.0, 1.0, 1.0], 0.0);
        bits(x)
    };
    assert_eq!(zeros(0.0, -0.0), zeros(-0.0, 0.0));
    assert_eq!(zeros(0.0, -0.0), (0.0f64.to_bits(), 0.0f64.to_bits()));
    assert_eq!(zeros(-0.0, -0.0), (0.0f64.to_bits(), 0.0f64.to_bits()));
}

/// The lane-group copy is `copy_from_slice` for every length, short groups included.
#[test]
fn lane_copies_equal_copy_from_slice() {
    for len in 0..=3 * lanes::LANES + 1 {
        let src: Vec<u32> = (0..len as u32).map(|v| 7 * v + 1).collect();
        let mut dst = vec![0u32; len + 2];
        lanes::copy_lanes(&mut dst[1..=len], &src);
        assert_eq!(&dst[1..=len], &src[..], "length {len}");
        assert_eq!(
            (dst[0], dst[len + 1]),
            (0, 0),
            "length {len}: outside written"
        );
    }
}

/// The word-wise scan of the deferred edges gives the indices of the set flags in increasing
/// order, for every length and pattern (words with none, one or all set, short tails).
#[test]
fn set_flags_lists_the_true_entries_in_order() {
    for len in 0..=4 * 8 + 3 {
        for pattern in 0u64..24 {
            let flags: Vec<bool> = (0..len)
                .map(|k| match pattern {
                    0 => false,
                    1 => true,
                    p => (k as u64 * 2_654_435_761 + p).is_multiple_of(p % 7 + 2),
                })
                .collect();
            let want: Vec<usize> = (0..len).filter(|&k| flags[k]).collect();
            let got: Vec<usize> = next::set_flags(&flags).collect();
            assert_eq!(got, want, "length {len}, pattern {pattern}");
        }
    }
}

/// `headings` evaluates only the headings whose θ changed since the workspace's were computed:
/// an unchanged θ keeps its entry (a planted value survives), a changed one is evaluated, and
/// without a record every heading is; sequential and in parallel chunks alike. (That the
/// reuse changes no number: the golden digests and the fused-against-phased tests.)
#[test]
fn headings_are_evaluated_only_where_theta_changed() {
    for parallel in [false, true] {
        let (cfg, f) = chain_config(2 * CHUNK + 5, Integrator::Euler);
        let d = Dynamics::new(cfg, f.graph()).unwrap();
        let n = d.layout.n;
        let mut x = d.initial_state(&f.poses);
        let mut ws = d.workspace();
        ws.set_parallel(parallel);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let exact = |x: &[f64], i: usize| d.unit_heading(x[3 * i + 2]);
        pool.install(|| d.headings(&x, &mut ws));
        for i in 0..n {
            assert_eq!(ws.heading(i), exact(&x, i), "robot {i}");
        }
        // Plant a value in an unchanged robot's entry and change another robot's θ.
        let (kept, moved) = (3, CHUNK + 1);
        ws.hc[kept] = 7.0;
        x[3 * moved + 2] += 0.25;
        pool.install(|| d.headings(&x, &mut ws));
        assert_eq!(ws.hc[kept], 7.0, "an unchanged θ is not evaluated again");
        assert_eq!(ws.heading(moved), exact(&x, moved));
        assert_ne!(ws.heading(moved), d.unit_heading(f.poses[moved].z));
        // Without a record (a new workspace, or after the fused step's pass wrote the
        // headings itself) every heading is evaluated.
        ws.hc[kept] = 7.0;
        ws.heads_known = false;
        pool.install(|| d.headings(&x, &mut ws));
        assert_eq!(ws.heading(kept), exact(&x, kept));
    }
}

/// The faults' values and the camera offsets of a stage, drawn from the noise streams computed
/// when the lists were installed, are each fault's own value bit for bit: white noise on every
/// choice of axes and seeds beside other signals, before and after the lists are replaced (so
/// that no stream of the old list is read).
#[test]
fn noise_drawn_from_the_installed_streams_is_each_faults_own_value() {
    use crate::faults::{Axes, CameraEffect, Signal};
    let (cfg, f) = chain_config(6, Integrator::Euler);
    let noise = |seed: u64, period_s: f64| Signal::Noise {
        std_dev: 0.3,
        seed,
        period_s,
    };
    let robot = |robot: usize, axes: Axes, signal: Signal| Fault {
        target: if robot.is_multiple_of(2) {
            FaultTarget::Sensor
        } else {
            FaultTarget::Actuator
        },
        robot,
        axes,
        signal,
        start_s: 0.5,
        end_s: 4.0,
    };
    let camera = |tail: usize, axes: Axes, signal: Signal| CameraFault {
        tail,
        head: tail + 1,
        axes,
        effect: CameraEffect::Offset(signal),
        start_s: 0.25,
        end_s: f64::INFINITY,
    };
    let lists = |seed: u64| {
        let robots = vec![
            robot(0, Axes::Both, noise(seed, 0.01)),
            robot(1, Axes::X, noise(seed + 1, 0.05)),
            robot(2, Axes::Y, noise(seed, 0.01)),
            robot(3, Axes::Both, Signal::Ramp { slope_per_s: 0.2 }),
            robot(4, Axes::Both, noise(seed, 0.1)),
        ];
        let cameras = vec![
            camera(0, Axes::Both, noise(seed, 0.01)),
            camera(1, Axes::Y, noise(seed + 7, 0.02)),
            camera(2, Axes::Both, Signal::Constant { value: 0.5 }),
            camera(3, Axes::X, noise(seed, 0.01)),
        ];
        (robots, cameras)
    };
    let (robots, cameras) = lists(11);
    let mut d = Dynamics::new(
        SwarmConfig {
            faults: robots,
            camera_faults: cameras,
            ..cfg
        },
        f.graph(),
    )
    .unwrap();
    let bits = |v: &Vector2<f64>| [v.x.to_bits(), v.y.to_bits()];
    for seed in [11, 12, 13] {
        if seed != 11 {
            let (robots, cameras) = lists(seed);
            d.set_faults(robots).unwrap();
            d.set_camera_faults(cameras).unwrap();
        }
        let mut ws = d.workspace();
        let mut values = Vec::new();
        for t_s in [0.0, 0.25, 0.5, 0.51, 1.0, 2.345, 3.99, 4.0, 9.0] {
            d.fault_values(t_s, &mut values);
            let own: Vec<_> = d.config().faults.iter().map(|f| f.value(t_s)).collect();
            assert_eq!(
                values.iter().map(bits).collect::<Vec<_>>(),
                own.iter().map(bits).collect::<Vec<_>>(),
                "seed {seed}, t = {t_s}"
            );
            d.camera_offsets(t_s, &mut ws);
            let (_, offsets) = ws.held_camera_offsets().unwrap();
            let own: Vec<_> = d
                .config()
                .camera_faults
                .iter()
                .map(|f| f.offset(t_s))
                .collect();
            assert_eq!(
                offsets.iter().map(bits).collect::<Vec<_>>(),
                own.iter().map(bits).collect::<Vec<_>>(),
                "cameras, seed {seed}, t = {t_s}"
            );
            if t_s > 0.5 && t_s < 4.0 {
                assert_ne!(
                    values[0],
                    Vector2::zeros(),
                    "the noise is drawn in its window"
                );
            }
        }
    }
}
