//! `microvalue.cli`: the `microvalue` command line, run in this process.
use std::ffi::OsString;

use pyo3::prelude::*;

/// Runs the `microvalue` command line `args` (without the program name) in this process and
/// returns its exit status; output goes to this process's stdout and stderr. `program` is
/// the command line `demo` starts its steps with (the package passes its interpreter and
/// `-m microvalue`). A panic is reported and gives status 101, as the binary's does.
#[pyfunction]
#[pyo3(signature = (args, program = None))]
fn main(py: Python<'_>, args: Vec<OsString>, program: Option<Vec<OsString>>) -> u8 {
    let argv = std::iter::once(OsString::from("microvalue"))
        .chain(args)
        .collect();
    py.detach(|| {
        // The default panic hook has printed the message by the time this returns.
        std::panic::catch_unwind(|| microvalue_cli::cli::main(argv, program)).unwrap_or(101)
    })
}

/// Adds `main` to the module.
pub fn register(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_function(wrap_pyfunction!(main, module)?)
}
