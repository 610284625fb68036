//! Cross-crate integration tests live in `it/` and `alloc.rs`; this library is empty.
