//! One module per subcommand; `run` dispatches.

mod navdata;

use crate::cli::{Cli, Command, NavdataCommand};

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Navdata {
            command: NavdataCommand::Decode { file, json },
        } => navdata::decode(&file, json),
    }
}
