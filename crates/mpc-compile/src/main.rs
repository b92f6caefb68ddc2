//! `mpc-compile`: command-line front end of the explicit LPV-MPC compiler.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // A bug must still reach the user as one line, not as a backtrace.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".into());
        let location = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!("mpc-compile: internal error ({msg}{location}); please report it with the input that caused it");
    }));
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => {
            // Buffered output not yet written (e.g. to /dev/full) must fail here, not silently.
            if let Err(e) = std::io::Write::flush(&mut std::io::stdout()) {
                cli::stdout_failed(e);
            }
            code
        }
        Err(e) => {
            eprintln!("mpc-compile: error: {}", cli::error_line(&e));
            ExitCode::from(1)
        }
    }
}
