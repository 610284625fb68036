//! The step allocates nothing: a counting global allocator around `Swarm::step`.

use fov_core::swarm::Swarm;
use fov_sim::scenario::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations made by this thread (tests run on parallel threads; each counts its own).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

fn bump() {
    // `try_with`: the allocator may run while thread-locals are being torn down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in_steps(name: &str, integrator: &str, steps: usize) -> usize {
    let mut sc = Scenario::builtin(name).unwrap();
    sc.integrator = serde_json::from_value(serde_json::json!(integrator)).unwrap();
    let b = sc.build().unwrap();
    let mut s = Swarm::new(b.config, b.graph, &b.poses).unwrap();
    s.step().unwrap();
    let before = count();
    for _ in 0..steps {
        s.step().unwrap();
    }
    count() - before
}

#[test]
fn step_allocates_nothing() {
    for (name, integrator) in [
        ("paper-nominal", "euler"),
        ("paper-nominal", "rk4"),
        ("paper-adaptive", "euler"),
        ("paper", "euler"),
        ("paper", "rk4"),
        ("matlab-n5", "euler"),
    ] {
        let n = allocations_in_steps(name, integrator, 500);
        assert_eq!(n, 0, "{name} ({integrator}): {n} allocations in 500 steps");
    }
}

#[test]
fn the_counter_counts() {
    // Guard against a counter that never moves: a Vec allocation is seen.
    let before = count();
    let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
    assert!(count() > before);
    drop(v);
}
