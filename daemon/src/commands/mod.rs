//! One module per subcommand; `run` dispatches.

mod drone;
mod navdata;
mod video;

use crate::cli::{Cli, Command, NavdataCommand, VideoCommand};

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Drone(args) => runtime()?.block_on(drone::run(args)),
        Command::Navdata {
            command: NavdataCommand::Decode { file, json },
        } => navdata::decode(&file, json),
        Command::Video {
            command: VideoCommand::Decode { file, out, json },
        } => video::decode(&file, &out, json),
    }
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?)
}
