//! `mrocs drone --addr IP ... COMMAND`: one drone, directly.

use crate::commands::say;
use std::io::Write;
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, bail};
use ardrone::proto::navdata::{DroneState, Navdata, checksum};
use ardrone::video::{VideoClient, VideoOptions};
use ardrone::{ConnectOptions, Drone, DroneAddr, Telemetry};
use serde_json::json;

use crate::cli::{ConfigCommand, DroneArgs, DroneCommand, RecordCommand};
use crate::commands::navdata::to_json;
use crate::commands::shutdown_signal;

/// How long flight-state changes (take-off, landing) may take.
const FLIGHT_CHANGE_TIMEOUT: Duration = Duration::from_secs(15);

pub async fn run(args: DroneArgs) -> anyhow::Result<()> {
    let addr = DroneAddr {
        ip: args.addr,
        navdata: args.navdata_port,
        video: args.video_port,
        at: args.at_port,
        control: args.control_port,
    };
    let timeout = Duration::from_secs_f64(args.timeout.max(0.1));
    if let DroneCommand::Wifi { command } = args.command {
        return super::wifi::run(addr, args.telnet_port, command, timeout).await;
    }
    if let DroneCommand::Video {
        command: RecordCommand::Record { file, seconds },
    } = &args.command
    {
        return record_video(addr, file, *seconds, timeout).await;
    }
    let options = ConnectOptions {
        connect_timeout: timeout,
        ..ConnectOptions::default()
    };
    let drone = Drone::connect(addr, options).await?;
    match args.command {
        DroneCommand::Status { json } => status(&drone, json).await,
        DroneCommand::Takeoff => {
            // The firmware ignores a take-off while its motors are cut.
            if state(&drone).contains(DroneState::EMERGENCY) {
                bail!(
                    "{} is in emergency (motors cut): clear it with `mrocs drone --addr {} reset` once it is on the ground",
                    drone.addr(),
                    drone.addr()
                );
            }
            drone.takeoff().await?;
            wait_for_state(&drone, "airborne", true, |s| s.contains(DroneState::FLY)).await
        }
        DroneCommand::Reset => {
            drone.reset_emergency().await?;
            wait_for_state(&drone, "out of emergency", false, |s| {
                !s.contains(DroneState::EMERGENCY)
            })
            .await
        }
        DroneCommand::Land => {
            drone.land().await?;
            wait_for_state(&drone, "landed", true, |s| !s.contains(DroneState::FLY)).await
        }
        DroneCommand::Emergency => {
            drone.emergency().await?;
            wait_for_state(&drone, "in emergency", false, |s| {
                s.contains(DroneState::EMERGENCY)
            })
            .await
        }
        DroneCommand::Config {
            command: ConfigCommand::Get { key, json },
        } => config_get(&drone, key.as_deref(), json).await,
        DroneCommand::Config {
            command: ConfigCommand::Set { key, value },
        } => {
            drone.set_config(&key, &value).await?;
            say!("{key} = {value} (acknowledged)");
            Ok(())
        }
        DroneCommand::Navdata {
            command: RecordCommand::Record { file, seconds },
        } => record_navdata(&drone, &file, seconds).await,
        DroneCommand::Video { .. } | DroneCommand::Wifi { .. } => unreachable!("handled above"),
    }
}

/// The state word of the newest navdata (connect waited for some).
fn state(drone: &Drone) -> DroneState {
    drone
        .telemetry()
        .borrow()
        .navdata
        .as_ref()
        .map_or(DroneState::empty(), |n| n.state)
}

/// Waits for navdata to show `done`; with `emergency_ends`, the motors cut
/// while waiting end the wait too, as the failure it is.
async fn wait_for_state(
    drone: &Drone,
    what: &str,
    emergency_ends: bool,
    done: impl Fn(DroneState) -> bool,
) -> anyhow::Result<()> {
    let mut telemetry = drone.telemetry();
    let reached = telemetry.wait_for(|t| {
        t.navdata.as_ref().is_some_and(|n| {
            done(n.state) || (emergency_ends && n.state.contains(DroneState::EMERGENCY))
        })
    });
    match tokio::time::timeout(FLIGHT_CHANGE_TIMEOUT, reached).await {
        Ok(Ok(_)) if !done(state(drone)) => bail!(
            "{} went into emergency (motors cut) instead of being {what}",
            drone.addr()
        ),
        Ok(Ok(_)) => {
            say!("{}: {what}", drone.addr());
            Ok(())
        }
        Ok(Err(_)) => bail!(
            "lost the driver while waiting for {} to be {what}",
            drone.addr()
        ),
        Err(_) => bail!(
            "{} was not {what} after {FLIGHT_CHANGE_TIMEOUT:?}",
            drone.addr()
        ),
    }
}

async fn status(drone: &Drone, as_json: bool) -> anyhow::Result<()> {
    let telemetry: Telemetry = drone.telemetry().borrow().clone();
    let nav = telemetry.navdata.context("no navdata yet")?;
    let version = match drone.config().await {
        Ok(dump) => dump.get("general:num_version_soft").map(|v| v.to_string()),
        Err(e) => {
            tracing::warn!("no configuration dump: {e}");
            None
        }
    };
    let demo = nav.options.demo.unwrap_or_default();
    let value = json!({
        "addr": drone.addr().to_string(),
        "link": format!("{:?}", telemetry.link).to_lowercase(),
        "flight_state": nav.control_state().map(|c| c.to_string()),
        "battery_percent": demo.vbat_flying_percentage,
        "altitude_m": demo.altitude as f64 / 1000.0,
        "attitude_deg": {
            "pitch": demo.theta / 1000.0,
            "roll": demo.phi / 1000.0,
            "yaw": demo.psi / 1000.0,
        },
        "velocity_mps": [demo.vx / 1000.0, demo.vy / 1000.0, demo.vz / 1000.0],
        "state_bits": nav.state.names(),
        "navdata_sequence": nav.sequence,
        "firmware_version": version,
    });
    if as_json {
        say!("{value}");
    } else {
        say!(
            "{}: link {}, {}, battery {} %, altitude {:.2} m, pitch {:.1}° roll {:.1}° yaw {:.1}°, firmware {}",
            drone.addr(),
            value["link"].as_str().unwrap_or("?"),
            value["flight_state"].as_str().unwrap_or("unknown state"),
            demo.vbat_flying_percentage,
            demo.altitude as f64 / 1000.0,
            demo.theta / 1000.0,
            demo.phi / 1000.0,
            demo.psi / 1000.0,
            version.as_deref().unwrap_or("unknown"),
        );
    }
    Ok(())
}

async fn config_get(drone: &Drone, key: Option<&str>, as_json: bool) -> anyhow::Result<()> {
    let dump = drone.config().await?;
    match key {
        Some(key) => {
            let value = dump
                .get(key)
                .with_context(|| format!("the drone has no key {key}"))?;
            if as_json {
                say!("{}", json!({ key: value }));
            } else {
                say!("{value}");
            }
        }
        None if as_json => say!("{}", serde_json::to_string(&dump)?),
        None => {
            for (key, value) in dump.iter() {
                say!("{key} = {value}");
            }
        }
    }
    Ok(())
}

/// Navdata as JSON lines: one packet a line, the `navdata decode --json` object plus
/// `t`, seconds since the recording started. Each line is flushed as written.
async fn record_navdata(drone: &Drone, file: &Path, seconds: f64) -> anyhow::Result<()> {
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(file).with_context(|| format!("cannot create {}", file.display()))?,
    );
    let mut telemetry = drone.telemetry();
    let start = tokio::time::Instant::now();
    let end = start + Duration::from_secs_f64(seconds.max(0.0));
    eprintln!(
        "recording navdata from {} to {} for {seconds} s",
        drone.addr(),
        file.display()
    );
    let mut packets = 0u64;
    let mut last_seq = None;
    let mut missed = 0u64;
    loop {
        tokio::select! {
            changed = telemetry.changed() => {
                if changed.is_err() {
                    bail!("the driver stopped while recording");
                }
                let (nav, at) = {
                    let t = telemetry.borrow_and_update();
                    (t.navdata.clone(), t.received_at)
                };
                let (Some(nav), Some(at)) = (nav, at) else { continue };
                if last_seq == Some(nav.sequence) {
                    continue;
                }
                if let Some(last) = last_seq {
                    missed += u64::from(nav.sequence.saturating_sub(last).saturating_sub(1));
                }
                last_seq = Some(nav.sequence);
                let mut line = to_json(&nav, packet_checksum(&nav));
                line["t"] = json!(at.duration_since(start).as_secs_f64());
                writeln!(out, "{line}")?;
                out.flush()?;
                packets += 1;
            }
            () = tokio::time::sleep_until(end) => break,
        }
    }
    say!(
        "{}: {packets} navdata packets in {seconds} s written to {}{}",
        drone.addr(),
        file.display(),
        if missed > 0 {
            format!(" ({missed} sequence numbers not seen)")
        } else {
            String::new()
        }
    );
    Ok(())
}

fn packet_checksum(nav: &Navdata) -> u32 {
    let bytes = nav.to_bytes();
    checksum(&bytes[..bytes.len() - 8])
}

async fn record_video(
    addr: DroneAddr,
    file: &Path,
    seconds: f64,
    timeout: Duration,
) -> anyhow::Result<()> {
    let options = VideoOptions {
        decode: false,
        connect_timeout: timeout,
        ..VideoOptions::default()
    };
    // Before anything is recorded: a recording that cannot be kept is refused.
    if file.is_dir() {
        bail!(
            "{} is a folder: give the recording a file name, such as {}",
            file.display(),
            file.join("recording.mp4").display()
        );
    }
    let folder = file.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(folder) = folder.filter(|p| !p.is_dir()) {
        bail!("{}: no such folder", folder.display());
    }
    let video = VideoClient::connect(addr.video_addr(), options)?;
    video.start_recording(file.to_owned()).await?;
    let deadline = tokio::time::Instant::now() + timeout;
    while video.stats().frames_received == 0 {
        if tokio::time::Instant::now() >= deadline {
            bail!(
                "no video from {} within {timeout:?}: is the drone on and reachable?",
                addr.video_addr()
            );
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    eprintln!(
        "recording {} for {seconds} s (Ctrl-C stops early and keeps the recording)",
        file.display()
    );
    tokio::select! {
        () = tokio::time::sleep(Duration::from_secs_f64(seconds.max(0.0))) => {}
        () = shutdown_signal() => eprintln!("stopping early"),
    }
    let recording = video.stop_recording().await?;
    let stats = video.stats();
    say!(
        "{}: {} frames at {:.1} fps written to {} (raw stream kept in {}; {} skipped before the first keyframe, {} bytes of garbage)",
        addr,
        recording.frames,
        recording.fps,
        recording.mp4.display(),
        recording.raw.display(),
        recording.skipped_before_keyframe,
        stats.garbage_bytes,
    );
    Ok(())
}
