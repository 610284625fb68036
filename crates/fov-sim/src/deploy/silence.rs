//! When a robot process counts a neighbour as silent by its liveliness token, and until when it
//! raises `silent` alarms at all (docs/deploy.md, "Faults of the processes").

/// Whether a robot still raises and clears `silent` alarms: not once it has `ended` (taken its
/// last step; in real time, left its loop), nor in real time once the world's `done` came.
pub(super) fn alarms_open(ended: bool, realtime: bool, done: bool) -> bool {
    !(ended || (realtime && done))
}

/// Whether a neighbour whose liveliness token was lost during step `lost_at` (`None`: not
/// lost, or back) counts as gone at the step under way: in real time at once, in lockstep from
/// the next step on.
pub(super) fn token_gone(lost_at: Option<u64>, step: u64, realtime: bool) -> bool {
    lost_at.is_some_and(|at| realtime || step > at)
}

#[cfg(test)]
mod tests {
    use super::{alarms_open, token_gone};

    #[test]
    fn a_token_lost_in_lockstep_counts_from_the_next_step() {
        assert!(!token_gone(None, 7, false));
        assert!(!token_gone(None, 7, true));
        // Lost during step 7: not while step 7 is under way (the neighbour may have left
        // after its last command), from step 8 on.
        assert!(!token_gone(Some(7), 7, false));
        assert!(token_gone(Some(7), 8, false));
        // In real time at once.
        assert!(token_gone(Some(7), 7, true));
    }

    #[test]
    fn no_alarms_after_the_last_step_or_a_real_time_done() {
        assert!(alarms_open(false, false, false));
        assert!(alarms_open(false, true, false));
        // Lockstep: a world that stopped early sends `done` before the last step, and the
        // neighbours' silences are still reported.
        assert!(alarms_open(false, false, true));
        assert!(!alarms_open(true, false, false));
        assert!(!alarms_open(true, true, true));
        assert!(!alarms_open(false, true, true));
    }
}
