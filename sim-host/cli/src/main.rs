//! The `microvalue` command line.

fn main() -> std::process::ExitCode {
    microvalue_cli::cli::main(std::env::args_os().collect(), None).into()
}
