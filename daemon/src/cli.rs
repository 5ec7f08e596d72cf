//! The command-line contract (see `docs/architecture.md`).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "mrocs",
    version,
    about = "MRoCS: passive action recognition for AR.Drone 2.0 swarms"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Work with captured navdata.
    Navdata {
        #[command(subcommand)]
        command: NavdataCommand,
    },
}

#[derive(Debug, Subcommand)]
pub enum NavdataCommand {
    /// Decode one captured navdata datagram.
    Decode {
        /// A file holding exactly one navdata datagram, as received on UDP 5554.
        file: PathBuf,
        /// Print one JSON object instead of the human summary.
        #[arg(long)]
        json: bool,
    },
}
