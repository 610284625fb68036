//! fov simulation library.
