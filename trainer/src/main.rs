//! The `phaserl` command line.

use std::process::ExitCode;

fn main() -> ExitCode {
    match phaserl_trainer::cli::run(std::env::args_os()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
