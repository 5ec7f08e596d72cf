//! `mrocs`: the MRoCS ground station.
//!
//! This binary owns the command line, the config-driven daemon (supervisor,
//! sd_notify, signals, control API), the simulator front end, the demo, recordings
//! and reports. Each subcommand lives in `commands/`.

mod cli;
mod commands;
mod media;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    // Logs go to stderr so that stdout stays clean for `--json`.
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // One line: the cause chain joined, as the CLI contract asks.
            eprintln!("mrocs: {err:#}");
            ExitCode::FAILURE
        }
    }
}
