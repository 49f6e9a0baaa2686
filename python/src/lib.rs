//! The extension module of the `microvalue` Python package (`microvalue._microvalue`):
//!
//! * [`model`]: a model blob acting through the runtime's own controllers, and its networks;
//! * [`dataset`]: datasets (`.mvd`) as NumPy arrays, and the importers of `.npz` and Minari
//!   logs;
//! * [`envs`]: the Panda simulation, stepped by `microvalue.envs`' Gymnasium environments;
//! * [`cli`]: the `microvalue` command line, run in process.
//!
//! Every error of the runtime or the importers is raised as `microvalue.MicrovalueError`
//! (a `ValueError`) with their own message; files that cannot be read raise `OSError`.
#![deny(missing_docs)]

use pyo3::prelude::*;

mod cli;
mod dataset;
mod envs;
mod error;
mod model;

/// The module `microvalue._microvalue`.
#[pymodule]
fn _microvalue(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add(
        "MicrovalueError",
        module.py().get_type::<error::MicrovalueError>(),
    )?;
    module.add("__version__", env!("CARGO_PKG_VERSION"))?;
    model::register(module)?;
    dataset::register(module)?;
    envs::register(module)?;
    cli::register(module)?;
    Ok(())
}
