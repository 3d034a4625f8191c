//! The `tscal` binary: parses the command line, runs it, and turns an error into one line on
//! stderr and exit code 1 (a run stopped by a signal: 128 + the signal's number). Writing to a
//! closed pipe (`tscal … | head`) ends the process quietly with exit code 0.

use std::io::Write;
use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    let cli = tscal::cli::Cli::parse();
    match tscal::cli::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            if let Some(stopped) = error.downcast_ref::<tscal::cli::acquire::Stopped>() {
                // Ignored: after SIGHUP the terminal may be gone.
                let _ = writeln!(std::io::stderr(), "tscal: {stopped}");
                return ExitCode::from(stopped.exit_code());
            }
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
            let _ = writeln!(std::io::stderr(), "tscal: error: {line}");
            ExitCode::FAILURE
        }
    }
}

/// `print!` panics when stdout is a closed pipe; that panic ends the process quietly with exit
/// code 0 instead, as a closed pipe ends a C program (the commands print their reports through
/// `cli::print_text`, which ignores a closed pipe, so the outputs are written before a final
/// `print!` ends the process). Every other panic is reported as usual.
fn quiet_on_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or_default();
        let broken_pipe = std::io::Error::from_raw_os_error(EPIPE).to_string();
        if message.starts_with("failed printing to std") && message.ends_with(&broken_pipe) {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// The `errno` of a write to a pipe with no reader (the same on Linux, the BSDs and macOS).
const EPIPE: i32 = 32;
