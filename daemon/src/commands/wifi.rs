//! `mrocs drone --addr IP wifi join|forget`: moves a drone onto a shared network
//! over its telnet shell (`ardrone::proto::shell` holds the recipe), then checks
//! that it answers there.

use std::net::{IpAddr, SocketAddr};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use ardrone::proto::navdata::DroneState;
use ardrone::proto::shell::{SCAN, WifiJoin, forget_commands};
use ardrone::telnet::DroneShell;
use ardrone::{ConnectOptions, Drone, DroneAddr};

use crate::cli::WifiCommand;
use crate::commands::say;

/// How long one shell command may take (a scan takes a few seconds).
const COMMAND_LIMIT: Duration = Duration::from_secs(15);

pub async fn run(
    addr: DroneAddr,
    telnet_port: u16,
    command: WifiCommand,
    timeout: Duration,
) -> anyhow::Result<()> {
    let shell_addr = SocketAddr::new(addr.ip, telnet_port);
    match command {
        WifiCommand::Join {
            ssid,
            address,
            netmask,
            persist,
            wait,
        } => {
            let join = WifiJoin::new(&ssid, address, netmask, persist)?;
            refuse_if_flying(addr, timeout).await?;
            let mut shell = DroneShell::connect(shell_addr, COMMAND_LIMIT).await?;
            let scan = run_ok(&mut shell, SCAN, "cannot scan for networks").await?;
            join.check_scan(&scan)?;
            run_all(&mut shell, &[join.join_command()]).await?;
            drop(shell);
            say!(
                "{} is leaving its own network for {ssid:?} as {address}; connect this machine to {ssid:?}",
                addr.ip
            );
            let moved = DroneAddr {
                ip: IpAddr::V4(address),
                ..addr
            };
            answers_at(moved, Duration::from_secs_f64(wait)).await?;
            say!("{address} answers: the drone is on {ssid:?}");
            // Only a join that worked is made to last: one that failed is
            // undone by reconnecting the battery.
            if persist {
                let at = SocketAddr::new(IpAddr::V4(address), telnet_port);
                let mut shell = DroneShell::connect(at, COMMAND_LIMIT).await?;
                run_all(&mut shell, &join.persist_commands()).await?;
                say!(
                    "{address} rejoins {ssid:?} after every boot (undo: mrocs drone --addr {address} wifi forget)"
                );
            }
            Ok(())
        }
        WifiCommand::Forget => {
            let mut shell = DroneShell::connect(shell_addr, COMMAND_LIMIT).await?;
            run_all(&mut shell, &forget_commands()).await?;
            say!(
                "{}: the join is forgotten; from its next boot the drone is its own access point again",
                addr.ip
            );
            Ok(())
        }
    }
}

/// Runs each command, stopping at the first that fails.
async fn run_all(shell: &mut DroneShell, commands: &[String]) -> anyhow::Result<()> {
    for command in commands {
        run_ok(shell, command, &format!("refused `{command}`")).await?;
    }
    Ok(())
}

/// Runs `command` and returns its output; if it fails, the error says the
/// drone `failed` (with its status and output).
async fn run_ok(shell: &mut DroneShell, command: &str, failed: &str) -> anyhow::Result<String> {
    let ran = shell.run(command).await?;
    if ran.status != 0 {
        bail!("the drone {failed} ({}): {}", ran.status, ran.output.trim());
    }
    Ok(ran.output)
}

/// A drone in the air would lose its ground station mid-flight.
async fn refuse_if_flying(addr: DroneAddr, timeout: Duration) -> anyhow::Result<()> {
    let options = ConnectOptions {
        connect_timeout: timeout,
        ..ConnectOptions::default()
    };
    let drone = Drone::connect(addr, options)
        .await
        .with_context(|| format!("checking {} is on the ground first", addr.ip))?;
    let flying = drone
        .telemetry()
        .borrow()
        .navdata
        .as_ref()
        .is_some_and(|n| n.state.contains(DroneState::FLY));
    if flying {
        bail!(
            "{} is flying: land it first (it would lose this ground station)",
            addr.ip
        );
    }
    Ok(())
}

/// Waits for the drone's navdata on its new address.
async fn answers_at(addr: DroneAddr, wait: Duration) -> anyhow::Result<()> {
    let end = Instant::now() + wait;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let options = ConnectOptions {
            connect_timeout: left
                .min(Duration::from_secs(3))
                .max(Duration::from_millis(200)),
            ..ConnectOptions::default()
        };
        if Drone::connect(addr, options).await.is_ok() {
            return Ok(());
        }
        // Refused at once (nothing there yet): no hot loop.
        tokio::time::sleep(Duration::from_millis(200)).await;
        if Instant::now() >= end {
            bail!(
                "the drone did not answer on {} within {wait:?}: is this machine on the same network, \
                 and is the address free? (A drone that cannot join stays unreachable until its \
                 battery is reconnected.)",
                addr.ip
            );
        }
    }
}
