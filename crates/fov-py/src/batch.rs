//! Batches of runs stepped on demand ([`crate::sim::Runner`]) advanced in parallel on a thread
//! pool without the GIL (`fov.gym`'s vector environments), and the pools themselves.

use crate::args::{self, Count, arg};
use crate::errors::guard;
use crate::interruptible::run_interruptible;
use crate::sim::{Runner, advance_chunked, busy, err};
use fov_sim::log::LiveSink;
use fov_sim::run::Runner as SimRunner;
use pyo3::prelude::*;
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// A thread pool of `threads` threads, built once per size and kept (a vector environment asks
/// for one at every step).
pub(crate) fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>, String> {
    static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = pools.iter().find(|(t, _)| *t == threads) {
        return Ok(Arc::clone(p));
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|k| format!("fov.advance_batch-{k}"))
        .build()
        .map(Arc::new)
        .map_err(|e| format!("cannot start {threads} threads: {e}"))?;
    pools.push((threads, Arc::clone(&p)));
    Ok(p)
}

/// Advances every runner by up to `n` steps in parallel on `threads` threads (default: one per
/// core) without the GIL; returns the steps each took. Ctrl-C stops them all.
#[pyfunction]
#[pyo3(signature = (runners, n, threads = None))]
pub fn advance_batch(
    py: Python<'_>,
    runners: Vec<Bound<'_, Runner>>,
    n: &Bound<'_, PyAny>,
    threads: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<u64>> {
    guard("advance_batch", || {
        let n = arg::<Count>(n, "n")?.0;
        let threads = args::optional::<crate::Threads>(threads, "threads")?
            .map(|t| usize::try_from(t.0).unwrap_or(usize::MAX));
        // Take every runner out of its Python object for the time of the batch.
        let mut taken: Vec<(SimRunner, Option<LiveSink>)> = Vec::with_capacity(runners.len());
        let mut failed = None;
        for (k, r) in runners.iter().enumerate() {
            let mut r = r.try_borrow_mut().map_err(|_| busy())?;
            r.view = None;
            match r.inner.take() {
                Some(inner) => {
                    let live = r.live.take();
                    taken.push((inner, live));
                }
                None => {
                    failed = Some(err(format!(
                        "runners[{k}]: the same Sim twice in one batch, or busy"
                    )));
                    break;
                }
            }
        }
        let out = match failed {
            Some(e) => Err(e),
            None => run_interruptible(py, "advance_batch", |interrupt| {
                let work = |pool_runners: &mut Vec<(SimRunner, Option<LiveSink>)>| {
                    pool_runners
                        .par_iter_mut()
                        .map(|(r, live)| advance_chunked(r, n, &interrupt, live.as_mut()))
                        .collect::<Result<Vec<u64>, String>>()
                };
                match threads {
                    Some(t) => pool(t).and_then(|pool| pool.install(|| work(&mut taken))),
                    None => work(&mut taken),
                }
            })
            .and_then(|r| r.map_err(err)),
        };
        // Give them back, whatever happened.
        let mut back = taken.into_iter();
        for r in &runners {
            let mut r = r.borrow_mut();
            if r.inner.is_none() {
                match back.next() {
                    Some((inner, live)) => {
                        r.inner = Some(inner);
                        r.live = live;
                    }
                    None => break,
                }
            }
        }
        out
    })
}
