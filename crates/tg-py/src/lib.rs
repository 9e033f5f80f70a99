//! Python bindings of tgrasp: the private native module `tgrasp._native`.
use pyo3::prelude::*;

/// The native module behind the `tgrasp` Python package.
#[pymodule]
mod _native {
    /// The version of the Rust core the module was built from.
    #[pymodule_export]
    const __version__: &str = env!("CARGO_PKG_VERSION");
}
