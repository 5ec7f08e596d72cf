//! One module per subcommand; `run` dispatches.

mod drone;
mod eval;
mod navdata;
mod recognize;
mod sim;
mod video;

use crate::cli::{Cli, Command, NavdataCommand, VideoCommand};

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Drone(args) => runtime()?.block_on(drone::run(args)),
        Command::Sim(args) => runtime()?.block_on(sim::run(args)),
        Command::Navdata {
            command: NavdataCommand::Decode { file, json },
        } => navdata::decode(&file, json),
        Command::Eval(args) => eval::run(&args),
        Command::Recognize {
            file,
            method,
            json,
            debug_dir,
        } => recognize::run(&file, &method, json, debug_dir.as_deref()),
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

/// Resolves on SIGINT or SIGTERM.
pub(crate) async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let Ok(mut term) = signal(SignalKind::terminate()) else {
        let _ = tokio::signal::ctrl_c().await;
        return;
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
}
