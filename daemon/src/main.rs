//! `mrocs`: the MRoCS ground station (see the library for the parts).

use std::process::ExitCode;

use clap::Parser;
use mrocs::cli::{Cli, Command};

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version: what was asked for, on stdout.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // No command at all: the help is the answer (on stderr, status 2).
            let _ = e.print();
            return ExitCode::from(2);
        }
        Err(e) => {
            // One line, like every other error; the usage is one --help away.
            let mut text = e.render().to_string();
            // A value holding line breaks or escapes is shown escaped, so the
            // line stays whole and the terminal untouched.
            if let Some(clap::error::ContextValue::String(value)) =
                e.get(clap::error::ContextKind::InvalidValue)
                && value.contains(char::is_control)
            {
                text = text.replace(value.as_str(), &value.escape_default().to_string());
            }
            let first = text.lines().next().unwrap_or("bad arguments");
            let first = first.strip_prefix("error: ").unwrap_or(first);
            eprintln!("mrocs: {first} (see --help)");
            return ExitCode::from(2);
        }
    };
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
