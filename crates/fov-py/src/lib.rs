//! Python bindings of fov (module `fov._fov`).

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _fov(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
