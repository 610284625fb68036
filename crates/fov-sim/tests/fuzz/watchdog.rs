//! Watchdog: a case that does not finish is reported with its input instead of hanging CI.

use crate::HANG_LIMIT;
use std::collections::HashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Mutex, Once};
use std::thread::ThreadId;
use std::time::{Duration, Instant};

pub(crate) type Watched = HashMap<ThreadId, (Instant, String)>;

pub(crate) fn watched() -> &'static Mutex<Watched> {
    static W: std::sync::OnceLock<Mutex<Watched>> = std::sync::OnceLock::new();
    W.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Marks the current thread as working on `input` until the guard is dropped.
pub(crate) struct Watch;

impl Watch {
    pub(crate) fn start(input: &str) -> Self {
        static SPAWN: Once = Once::new();
        SPAWN.call_once(|| {
            std::thread::spawn(|| {
                loop {
                    std::thread::sleep(Duration::from_millis(500));
                    let w = watched().lock().unwrap_or_else(|e| e.into_inner());
                    for (start, input) in w.values() {
                        if start.elapsed() > HANG_LIMIT {
                            eprintln!(
                                "fuzz: a case has run for more than {HANG_LIMIT:?} (a hang); its input:\n{input}"
                            );
                            std::process::abort();
                        }
                    }
                }
            });
        });
        watched().lock().unwrap_or_else(|e| e.into_inner()).insert(
            std::thread::current().id(),
            (Instant::now(), input.to_string()),
        );
        Watch
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        watched()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&std::thread::current().id());
    }
}

pub(crate) fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(non-string panic payload)".into())
}

/// Runs `f`, turning a panic into an error that carries `what` and the panic message.
pub(crate) fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| format!("{what} panicked: {}", panic_text(p)))
}
