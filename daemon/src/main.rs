//! `mrocs`: the MRoCS ground station (see the library for the parts).

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::Parser;
use mrocs::cli::{Cli, Command};

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A service logs what it does; a one-shot command only what went wrong.
    let default_level = match cli.command {
        Command::Daemon { .. } => "info",
        _ => "warn",
    };
    // Logs go to stderr (the journal, under systemd) so stdout stays clean for `--json`.
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level)),
        )
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
    match mrocs::commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // One line: the cause chain joined, as the CLI contract asks.
            eprintln!("mrocs: {err:#}");
            ExitCode::FAILURE
        }
    }
}
