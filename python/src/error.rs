//! How the crates' errors reach Python.
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::PyErr;

pyo3::create_exception!(
    microvalue,
    MicrovalueError,
    PyValueError,
    "A model blob, dataset, log or request microvalue refuses; the message says why."
);

/// `problem` as a [`MicrovalueError`].
pub fn refused(problem: impl std::fmt::Display) -> PyErr {
    MicrovalueError::new_err(problem.to_string())
}

/// A file of `path` that cannot be read or written, as `OSError` with its errno (so a missing
/// file is a `FileNotFoundError`), message and file name.
pub fn io(path: &std::path::Path, e: &std::io::Error) -> PyErr {
    match e.raw_os_error() {
        Some(errno) => PyOSError::new_err((errno, e.to_string(), path.to_path_buf())),
        None => PyOSError::new_err(format!("{}: {e}", path.display())),
    }
}

/// A model-crate error: its I/O failures as `OSError`, the rest as [`MicrovalueError`].
pub fn model(e: microvalue_model::ModelError) -> PyErr {
    match &e {
        microvalue_model::ModelError::Io { path, source, .. } => io(path, source),
        _ => refused(e),
    }
}
