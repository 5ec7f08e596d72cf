//! `mrocs drone` end to end: the real binary against a scripted drone on loopback.

#![allow(clippy::unwrap_used)]

mod common;

use std::process::Command;
use std::time::Duration;

use common::mrocs_blocking as mrocs;
use common::{one_line_error, stdout};

use ardrone::proto::navdata::DroneState;
use ardrone::testing::{LoopbackDrone, frames_of, unique_loopback_ip};

const PAVE: &[u8] = include_bytes!("fixtures/pave-68.bin");

fn drone_args(fake: &LoopbackDrone, rest: &[&str]) -> Vec<String> {
    let mut args = vec![
        "drone".to_owned(),
        "--addr".to_owned(),
        fake.addr.ip.to_string(),
    ];
    args.extend(rest.iter().map(|s| s.to_string()));
    args
}

fn scratch(name: &str) -> std::path::PathBuf {
    common::scratch("drone-cli", name)
}

#[tokio::test(flavor = "multi_thread")]
async fn status_json_reports_the_drone() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), Vec::new())
        .await
        .unwrap();
    let out = mrocs(drone_args(&fake, &["status", "--json"])).await;
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["link"], "up");
    assert_eq!(v["flight_state"], "LANDED");
    assert_eq!(v["battery_percent"], 80);
    assert_eq!(v["altitude_m"], 0.0);
    assert_eq!(v["firmware_version"], "2.4.8");
    assert!(v["attitude_deg"]["pitch"].is_number());
}

#[tokio::test(flavor = "multi_thread")]
async fn takeoff_land_and_emergency() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), Vec::new())
        .await
        .unwrap();
    let out = mrocs(drone_args(&fake, &["takeoff"])).await;
    assert!(stdout(&out).contains("airborne"));
    assert!(fake.firmware().flying);
    let out = mrocs(drone_args(&fake, &["land"])).await;
    assert!(stdout(&out).contains("landed"));
    assert!(!fake.firmware().flying);
    mrocs(drone_args(&fake, &["takeoff"])).await;
    let out = mrocs(drone_args(&fake, &["emergency"])).await;
    assert!(stdout(&out).contains("emergency"));
    assert!(fake.firmware().state.contains(DroneState::EMERGENCY));
    // A take-off now says why it cannot, at once; `reset` clears the way.
    let out = mrocs(drone_args(&fake, &["takeoff"])).await;
    let err = common::one_line_error(&out);
    assert!(
        err.contains("is in emergency") && err.contains("reset"),
        "{err}"
    );
    let out = mrocs(drone_args(&fake, &["reset"])).await;
    assert!(stdout(&out).contains("out of emergency"));
    assert!(!fake.firmware().state.contains(DroneState::EMERGENCY));
    let out = mrocs(drone_args(&fake, &["takeoff"])).await;
    assert!(stdout(&out).contains("airborne"));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_new_cli_session_does_not_land_a_flying_drone() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), Vec::new())
        .await
        .unwrap();
    mrocs(drone_args(&fake, &["takeoff"])).await;
    let refs_before = fake.firmware().refs().count();
    stdout(&mrocs(drone_args(&fake, &["status"])).await);
    let fw = fake.firmware();
    assert!(fw.flying);
    assert!(
        fw.refs()
            .skip(refs_before)
            .all(|r| r.contains(ardrone::proto::at::RefFlags::TAKEOFF))
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn config_get_and_set() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), Vec::new())
        .await
        .unwrap();
    let out = mrocs(drone_args(
        &fake,
        &["config", "set", "control:altitude_max", "2200"],
    ))
    .await;
    assert!(stdout(&out).contains("acknowledged"));
    let out = mrocs(drone_args(
        &fake,
        &["config", "get", "control:altitude_max"],
    ))
    .await;
    assert_eq!(stdout(&out).trim(), "2200");
    let out = mrocs(drone_args(&fake, &["config", "get", "--json"])).await;
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["general:navdata_demo"], true);
    let out = mrocs(drone_args(&fake, &["config", "get", "no:such_key"])).await;
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no key no:such_key"), "{err}");
}

#[tokio::test(flavor = "multi_thread")]
async fn an_unanswering_drone_is_a_clear_error() {
    let ip = unique_loopback_ip().to_string();
    let args: Vec<String> = ["drone", "--addr", &ip, "--timeout", "0.5", "status"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let err = one_line_error(&mrocs(args).await);
    assert!(err.contains("no navdata from"), "{err}");
    let args: Vec<String> = [
        "drone",
        "--addr",
        &ip,
        "--timeout",
        "0.5",
        "video",
        "record",
        "/tmp/never.mp4",
        "--seconds",
        "1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let out = mrocs(args).await;
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no video from"));
}

#[tokio::test(flavor = "multi_thread")]
async fn navdata_record_writes_json_lines() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), Vec::new())
        .await
        .unwrap();
    let file = scratch("nav.jsonl");
    let out = mrocs(drone_args(
        &fake,
        &[
            "navdata",
            "record",
            file.to_str().unwrap(),
            "--seconds",
            "1",
        ],
    ))
    .await;
    assert!(stdout(&out).contains("navdata packets"));
    let text = std::fs::read_to_string(&file).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // The scripted drone sends ~15 a second, but a starved machine delays its
    // sends: what is tested is that every packet taken in is a line, in order.
    assert!(lines.len() >= 2, "{} lines", lines.len());
    let seqs: Vec<u64> = lines
        .iter()
        .map(|l| l["sequence"].as_u64().unwrap())
        .collect();
    assert!(seqs.windows(2).all(|w| w[1] > w[0]));
    assert!(lines[0]["options"]["demo"].is_object());
    assert!(lines[0]["t"].as_f64().unwrap() >= 0.0);
}

/// `mrocs video decode FILE --out <scratch>/FRAMES --json`, its JSON.
async fn decode(file: &std::path::Path, frames: &str) -> serde_json::Value {
    let args = vec![
        "video".to_owned(),
        "decode".to_owned(),
        file.to_str().unwrap().to_owned(),
        "--out".to_owned(),
        scratch(frames).to_str().unwrap().to_owned(),
        "--json".to_owned(),
    ];
    serde_json::from_str(&stdout(&mrocs(args).await)).unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn video_record_gives_a_playable_mp4() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let file = scratch("video.mp4");
    let out = mrocs(drone_args(
        &fake,
        &["video", "record", file.to_str().unwrap(), "--seconds", "1"],
    ))
    .await;
    assert!(stdout(&out).contains("frames"));
    let v = decode(&file, "video-frames").await;
    assert!(v["frames_decoded"].as_u64().unwrap() >= 20, "{v}");
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(640), Some(360))
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn a_recording_that_could_not_be_kept_is_refused_before_it_starts() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let folder = scratch("record-into");
    std::fs::create_dir_all(&folder).unwrap();
    let out = mrocs(drone_args(
        &fake,
        &[
            "video",
            "record",
            folder.to_str().unwrap(),
            "--seconds",
            "1",
        ],
    ))
    .await;
    let err = one_line_error(&out);
    assert!(err.contains("is a folder"), "{err}");
    assert_eq!(
        std::fs::read_dir(&folder).unwrap().count(),
        0,
        "nothing left"
    );
    let nowhere = folder.join("missing").join("v.mp4");
    let out = mrocs(drone_args(
        &fake,
        &[
            "video",
            "record",
            nowhere.to_str().unwrap(),
            "--seconds",
            "1",
        ],
    ))
    .await;
    assert!(one_line_error(&out).contains("no such folder"));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_killed_recording_stays_playable() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let file = scratch("killed.mp4");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mrocs"))
        .args(drone_args(
            &fake,
            &["video", "record", file.to_str().unwrap(), "--seconds", "30"],
        ))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let raw = ardrone::video::recorder::raw_path(&file);
    common::until_shown(
        Duration::from_secs(10),
        || std::fs::metadata(&raw).map(|m| m.len()).unwrap_or(0) >= 100_000,
        || "the recording did not grow".to_owned(),
    )
    .await;
    child.kill().unwrap();
    child.wait().unwrap();
    // The raw stream written so far decodes, with FFmpeg's own demuxer.
    let v = decode(&raw, "killed-frames").await;
    assert!(v["frames_decoded"].as_u64().unwrap() >= 5, "{v}");
    assert_eq!(v["width"], 640);
}
