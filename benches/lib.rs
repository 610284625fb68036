//! Benchmarks live in `hot_loop.rs`; this library is empty.
