//! MCAP logs of a run (Foxglove-readable). Implementation pending.
