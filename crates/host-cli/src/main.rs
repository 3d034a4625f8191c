//! The `tscal` binary: parses the command line, runs it, and turns an error into one line on
//! stderr and exit code 1.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = tscal::cli::Cli::parse();
    match tscal::cli::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line: the cause chain joined, outermost first, leaving out a cause whose text
            // the message before it already ends with (errors that print their source).
            let mut line = String::new();
            for cause in error.chain().map(ToString::to_string) {
                if line.ends_with(&cause) {
                    continue;
                }
                if !line.is_empty() {
                    line.push_str(": ");
                }
                line.push_str(&cause);
            }
            eprintln!("tscal: error: {line}");
            ExitCode::FAILURE
        }
    }
}
