//! One module per subcommand; `run` dispatches.

pub mod control;
mod demo;
mod drone;
pub mod eval;
mod navdata;
mod recognize;
mod sim;
pub(crate) use sim::{parse_faults, parse_pose};
mod video;
mod wifi;

use crate::cli::{Cli, Command, MissionCommand, NavdataCommand, VideoCommand};

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo(args) => runtime()?.block_on(demo::run(args)),
        Command::Daemon { config } => runtime()?.block_on(crate::service::serve(&config)),
        Command::CheckConfig { file, json } => check_config(&file, json),
        Command::Status { api, json } => control::status(&api, json),
        Command::Mission {
            command: MissionCommand::Start { name, api, json },
        } => control::start(&name, &api, json),
        Command::Land { api, json } => control::land(&api, json),
        Command::Emergency { api, json } => control::emergency(&api, json),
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
            expect_at,
            detect_scale,
        } => recognize::run(
            &file,
            method,
            json,
            debug_dir.as_deref(),
            expect_at,
            detect_scale.into(),
        ),
        Command::Video {
            command: VideoCommand::Decode { file, out, json },
        } => video::decode(&file, &out, json),
    }
}

/// `mrocs check-config FILE`: parses and validates, flies nothing.
fn check_config(file: &std::path::Path, json: bool) -> anyhow::Result<()> {
    let config = crate::config::Config::load(file)?;
    // The daemon reads its token at start: a token file it could not use fails
    // here; one not on this machine (checking a config written for another)
    // is said, not failed.
    match config.token() {
        Err(crate::config::ConfigError::TokenFile(crate::input::InputError::Io {
            path,
            cause,
        })) if cause.kind() == std::io::ErrorKind::NotFound => {
            eprintln!(
                "mrocs: note: control.token_file {path} does not exist here; the daemon will not start until it does"
            );
        }
        other => {
            other?;
        }
    }
    if json {
        say!("{}", serde_json::json!({ "ok": true, "config": config }));
    } else {
        say!(
            "{}: ok ({} drones, missions: {}; control API on {})",
            file.display(),
            config.drones.len(),
            config
                .missions
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
            config.control.bind
        );
    }
    Ok(())
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?)
}

/// Resolves on SIGINT or SIGTERM received from the moment it is called, not
/// from its first poll: keep one and poll it again (a fresh one in each turn of
/// a loop would miss a signal that comes between two turns). Call it inside
/// the runtime.
pub(crate) fn shutdown_signal() -> impl Future<Output = ()> {
    use tokio::signal::unix::{SignalKind, signal};
    let listening = (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    );
    async move {
        match listening {
            (Ok(mut interrupt), Ok(mut term)) => {
                tokio::select! {
                    _ = interrupt.recv() => {}
                    _ = term.recv() => {}
                }
            }
            _ => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
}

/// `println!` for commands: through [`print_line`], so a reader that has gone
/// ends nothing and a full disk is an error, never a panic.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::commands::print_line(&format!($($arg)*))?
    };
}
pub(crate) use say;

/// Prints one line on stdout. A reader that has gone (`mrocs ... | head`) is
/// not an error: there is no one left to tell.
pub(crate) fn print_line(line: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::Error::new(e).context("cannot write to stdout"))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The signal arrives before anything polls the listener (as one can
    /// between two turns of a loop): it is kept, not lost, and does not kill
    /// the process.
    #[tokio::test]
    async fn a_signal_before_the_first_poll_is_kept() {
        let stop = shutdown_signal();
        let me = std::process::id().to_string();
        let sent = std::process::Command::new("kill")
            .args(["-s", "TERM", &me])
            .status()
            .unwrap();
        assert!(sent.success());
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        tokio::time::timeout(std::time::Duration::from_secs(5), stop)
            .await
            .expect("the signal was kept");
    }
}
