//! Cooperative interruption of long loops (runs, campaigns), and the `fov` command's SIGINT,
//! SIGTERM and SIGHUP handlers.
//!
//! An [`Interrupt`] is a shared flag holding the number of the signal that asked the work to
//! stop (0: none). The `fov` command sets it from SIGINT/SIGTERM handlers, the Python layer
//! from `KeyboardInterrupt`; the run loop and the campaign workers poll it and stop cleanly, so
//! that every output is finished (summary written, files closed) before the process exits.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// SIGINT's number (exit status 128 + 2 = 130).
pub const SIGINT: i32 = 2;
/// SIGTERM's number (exit status 128 + 15 = 143).
pub const SIGTERM: i32 = 15;
/// SIGHUP's number (a closed terminal; exit status 128 + 1 = 129).
pub const SIGHUP: i32 = 1;
/// The signals the `fov` command handles.
pub const HANDLED: [i32; 3] = [SIGINT, SIGTERM, SIGHUP];

/// A stop request shared between threads; cloning shares the same flag.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(Arc<AtomicUsize>);

impl Interrupt {
    /// A flag nobody has raised.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the work to stop; `signal` is the signal number (any non-zero code).
    pub fn request(&self, signal: i32) {
        self.0.store(
            usize::try_from(signal.max(1)).unwrap_or(1),
            Ordering::SeqCst,
        );
    }

    /// The signal that asked to stop, if any.
    pub fn requested(&self) -> Option<i32> {
        match self.0.load(Ordering::Relaxed) {
            0 => None,
            s => Some(i32::try_from(s).unwrap_or(i32::MAX)),
        }
    }

    /// The shared atomic, for signal handlers that store the signal number into it directly
    /// (`signal_hook::flag::register_usize`).
    pub fn flag(&self) -> &Arc<AtomicUsize> {
        &self.0
    }

    /// The conventional exit status after the signal: 128 + its number.
    pub fn exit_status(&self) -> Option<u8> {
        self.requested()
            .map(|s| u8::try_from(128 + s.clamp(1, 127)).unwrap_or(u8::MAX))
    }
}

/// The process's handlers: the interrupt they raise, and whether a signal ends the process at
/// once (true until [`cooperative`] is called, and again after a first signal).
struct Handlers {
    interrupt: Interrupt,
    exit_at_once: Arc<AtomicBool>,
}

static HANDLERS: std::sync::OnceLock<Handlers> = std::sync::OnceLock::new();

/// Installs the process's SIGINT, SIGTERM and SIGHUP handlers, in the mode where a signal ends
/// the process at once with status 128 + its number: the `fov` command calls this first, so
/// that a signal is honoured from its first instruction (while it reads its input, say), when
/// nothing needs finishing yet. [`cooperative`] switches to the mode of a running command.
/// Calling it again (a process that runs the command more than once, as the Python extension
/// may) returns the handlers to this mode with no signal pending.
pub fn install_early() -> std::io::Result<()> {
    let h = handlers()?;
    h.exit_at_once.store(true, Ordering::SeqCst);
    h.interrupt.0.store(0, Ordering::SeqCst);
    Ok(())
}

/// Switches the handlers (installing them first if needed) to the mode of a command whose
/// outputs must be finished: the first signal raises the returned [`Interrupt`] (the run or
/// the campaign stops at its next boundary and finishes every output), a second signal ends
/// the process at once. Call it before creating the first output.
pub fn cooperative() -> std::io::Result<Interrupt> {
    let h = handlers()?;
    if h.interrupt.requested().is_none() {
        h.exit_at_once.store(false, Ordering::SeqCst);
    }
    Ok(h.interrupt.clone())
}

fn handlers() -> std::io::Result<&'static Handlers> {
    if let Some(h) = HANDLERS.get() {
        return Ok(h);
    }
    let h = Handlers {
        interrupt: Interrupt::new(),
        exit_at_once: Arc::new(AtomicBool::new(true)),
    };
    use signal_hook::flag;
    for sig in HANDLED {
        // Handlers run in registration order: the shutdown one sees the flag as the previous
        // signal (or the early mode) left it.
        flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&h.exit_at_once))?;
        flag::register(sig, Arc::clone(&h.exit_at_once))?;
        flag::register_usize(sig, Arc::clone(h.interrupt.flag()), sig as usize)?;
    }
    Ok(HANDLERS.get_or_init(|| h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_raised_flag_is_seen_by_every_clone_with_its_exit_status() {
        let a = Interrupt::new();
        let b = a.clone();
        assert_eq!(b.requested(), None);
        assert_eq!(b.exit_status(), None);
        a.request(SIGINT);
        assert_eq!(b.requested(), Some(SIGINT));
        assert_eq!(b.exit_status(), Some(130));
        a.request(SIGTERM);
        assert_eq!(b.exit_status(), Some(143));
    }
}
