//! `mrocs`: the MRoCS ground station (see the library for the parts).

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
    mrocs::logging::init(default_level);
    match mrocs::commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // One line: the cause chain joined, as the CLI contract asks.
            eprintln!("mrocs: {err:#}");
            ExitCode::FAILURE
        }
    }
}
