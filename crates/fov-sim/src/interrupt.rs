//! Cooperative interruption of long loops (runs, campaigns), and the `fov` command's SIGINT and
//! SIGTERM handlers.
//!
//! An [`Interrupt`] is a shared flag holding the number of the signal that asked the work to
//! stop (0: none). The `fov` command sets it from SIGINT/SIGTERM handlers, the Python layer
//! from `KeyboardInterrupt`; the run loop and the campaign workers poll it and stop cleanly, so
//! that every output is finished (summary written, files closed) before the process exits.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// SIGINT's number (exit status 128 + 2 = 130).
pub const SIGINT: i32 = 2;
/// SIGTERM's number (exit status 128 + 15 = 143).
pub const SIGTERM: i32 = 15;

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

/// Routes SIGINT and SIGTERM into `interrupt` (the work then stops cleanly and finishes its
/// outputs); a second signal of either kind ends the process at once, with status 128 + its
/// number.
pub fn install_signal_handlers(interrupt: &Interrupt) -> std::io::Result<()> {
    use signal_hook::flag;
    let seen = Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // Handlers run in registration order: the shutdown one sees the flag set by the
        // previous signal only.
        flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&seen))?;
        flag::register(sig, Arc::clone(&seen))?;
        flag::register_usize(sig, Arc::clone(interrupt.flag()), sig as usize)?;
    }
    Ok(())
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
