//! What the command-line tests share: running the binary and naming temporary files.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A path in the temporary folder, unique to this test process and `name`.
pub fn temp(prefix: &str, name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("microvalue-{prefix}-{}-{name}", std::process::id()))
}

/// Runs `microvalue ARGS` and returns what it did.
pub fn microvalue(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// `p` as a command-line argument.
pub fn path(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}
