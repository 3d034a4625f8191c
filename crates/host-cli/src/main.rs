//! The `tscal` binary: parses the command line, runs it, and turns an error into one line on
//! stderr and exit code 1.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = tscal::cli::Cli::parse();
    match tscal::cli::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line: the cause chain joined, outermost first.
            let causes: Vec<String> = error.chain().map(ToString::to_string).collect();
            eprintln!("tscal: error: {}", causes.join(": "));
            ExitCode::FAILURE
        }
    }
}
