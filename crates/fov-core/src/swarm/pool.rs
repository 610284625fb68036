//! The worker pool of the parallel step, with workers kept awake between the parallel phases.
//!
//! A rayon worker that finds no work yields about thirty times and then sleeps; the next
//! `join` must wake it, which on a virtual machine can take tens of microseconds, a quarter of
//! a 10^4-robot step. So a step taken on a worker of the pool (a loop of steps in
//! [`super::Swarm::in_pool`], the run loop of `fov run`) makes sure that the other workers run
//! a *spinner*: a job that takes and runs the pool's pending jobs as they come (`yield_now`)
//! and returns after [`SPIN_IDLE`] without any, so that a swarm that stops stepping lets its
//! workers sleep.
//! Which worker runs which part never changes a result: the parts and the order of their
//! folds are fixed by the thread count alone.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long a spinner waits for work before it returns and lets its worker sleep.
pub(super) const SPIN_IDLE: Duration = Duration::from_micros(500);

/// The worker pool of a parallel swarm ([`super::Swarm::pool`]): rayon workers, the count of
/// those that spin and the count of the loops of steps that run on it.
#[derive(Debug)]
pub struct StepPool {
    pool: rayon::ThreadPool,
    threads: usize,
    spinners: AtomicUsize,
    /// Calls of [`StepPool::install`] from outside the pool that have not returned: loops of
    /// steps (or single steps) of swarms that share the pool, each holding a worker.
    loops: AtomicUsize,
}

impl StepPool {
    /// A pool of `threads` workers shared by every swarm with that thread count, for the whole
    /// process; `None` if the operating system refuses the threads.
    pub(super) fn shared(threads: usize) -> Option<Arc<Self>> {
        static POOLS: Mutex<Vec<Arc<StepPool>>> = Mutex::new(Vec::new());
        let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = pools.iter().find(|p| p.threads == threads) {
            return Some(p.clone());
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|k| format!("fov-step-{k}"))
            .build()
            .ok()?;
        let pool = Arc::new(Self {
            pool,
            threads,
            spinners: AtomicUsize::new(0),
            loops: AtomicUsize::new(0),
        });
        pools.push(pool.clone());
        Some(pool)
    }

    /// Runs `f` on a worker of the pool; when the caller is one, directly, with the workers
    /// that no other loop holds spinning.
    pub fn install<R: Send>(self: &Arc<Self>, f: impl FnOnce() -> R + Send) -> R {
        match self.pool.current_thread_index() {
            // A worker of this pool (a loop of steps in `Swarm::in_pool`): the others spin.
            Some(here) => {
                self.warm(here);
                f()
            }
            // A caller outside hands `f` to a worker and blocks until it is done; spinners
            // do not help there (measured: the same rate, the same futex calls per step), so
            // a loop of steps belongs in `Swarm::in_pool`.
            None => {
                struct Held<'a>(&'a AtomicUsize);
                impl Drop for Held<'_> {
                    fn drop(&mut self) {
                        self.0.fetch_sub(1, Ordering::AcqRel);
                    }
                }
                self.loops.fetch_add(1, Ordering::AcqRel);
                let _held = Held(&self.loops);
                self.pool.install(f)
            }
        }
    }

    /// Runs `f` on a worker of `pool` ([`StepPool::install`]), or on this thread when there is
    /// no pool (a swarm that steps sequentially).
    pub fn install_on<R: Send>(pool: Option<Arc<Self>>, f: impl FnOnce() -> R + Send) -> R {
        match pool {
            Some(pool) => pool.install(f),
            None => f(),
        }
    }

    /// Whether the pool has more spinners (or is about to) than workers no loop holds.
    fn too_many(&self, spinners: usize) -> bool {
        spinners + self.loops.load(Ordering::Acquire) > self.threads
    }

    /// Starts spinners on the workers that no loop holds (called on a worker of the pool).
    fn warm(self: &Arc<Self>, here: usize) {
        while self
            .spinners
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |s| {
                (!self.too_many(s + 1)).then_some(s + 1)
            })
            .is_ok()
        {
            let pool = self.clone();
            self.pool.spawn(move || pool.spin(here));
        }
    }

    /// Runs the pool's pending jobs as they come, until none came for [`SPIN_IDLE`] or another
    /// loop needs the worker. A spinner that the worker which started it takes back (from its
    /// own queue, while it waits for the others) returns at once: that worker has its own
    /// work to go back to. So does one that another loop's worker takes while it waits for a
    /// part of its own step (the loops then outnumber the free workers).
    fn spin(&self, started_on: usize) {
        if self.pool.current_thread_index() != Some(started_on) {
            let mut last_job = Instant::now();
            let mut idle_rounds = 0u32;
            while !self.too_many(self.spinners.load(Ordering::Acquire)) {
                match self.pool.yield_now() {
                    Some(rayon::Yield::Executed) => {
                        idle_rounds = 0;
                        last_job = Instant::now();
                    }
                    Some(rayon::Yield::Idle) => {
                        std::hint::spin_loop();
                        idle_rounds += 1;
                        if idle_rounds.is_multiple_of(64) {
                            if last_job.elapsed() > SPIN_IDLE {
                                break;
                            }
                            // Lets another thread that wants this core run.
                            std::thread::yield_now();
                        }
                    }
                    None => break,
                }
            }
        }
        self.spinners.fetch_sub(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spinners(pool: &StepPool) -> usize {
        pool.spinners.load(Ordering::Acquire)
    }

    /// Work installed from outside starts no spinner; work installed on a worker leaves
    /// `threads - 1`, which run the pool's jobs while they last and return once no job came
    /// for [`SPIN_IDLE`].
    #[test]
    fn spinners_run_jobs_and_then_let_their_workers_sleep() {
        // A thread count of its own, so that no other test shares the pool.
        let pool = StepPool::shared(5).unwrap();
        let sum = |p: &Arc<StepPool>| {
            p.install(|| {
                let (a, b) = rayon::join(
                    || (0..1000u64).sum::<u64>(),
                    || (1000..2000u64).sum::<u64>(),
                );
                a + b
            })
        };
        assert_eq!(sum(&pool), 1999 * 1000);
        assert_eq!(spinners(&pool), 0);
        let inner = pool.clone();
        let total = pool.install(|| {
            let first: u64 = sum(&inner);
            assert_eq!(spinners(&inner), 4);
            // Many small joins while the spinners run, as steps do.
            (0..200).map(|_| sum(&inner)).fold(first, |a, b| a.max(b))
        });
        assert_eq!(total, 1999 * 1000);
        // Each returns within SPIN_IDLE of the last job (allow for a loaded machine).
        let deadline = Instant::now() + Duration::from_secs(5);
        while spinners(&pool) > 0 {
            assert!(Instant::now() < deadline, "the spinners did not return");
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(sum(&pool), 1999 * 1000);
        assert!(Arc::ptr_eq(&pool, &StepPool::shared(5).unwrap()));
        // Other loops hold workers: only the free ones spin, none when every one is held.
        for (others, free) in [(2usize, 2usize), (4, 0)] {
            pool.loops.fetch_add(others, Ordering::AcqRel);
            let inner = pool.clone();
            let seen = pool.install(|| {
                sum(&inner);
                spinners(&inner)
            });
            pool.loops.fetch_sub(others, Ordering::AcqRel);
            assert!(seen <= free, "{others} other loops: {seen} spinners");
            let deadline = Instant::now() + Duration::from_secs(5);
            while spinners(&pool) > 0 {
                assert!(Instant::now() < deadline, "the spinners did not return");
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}
