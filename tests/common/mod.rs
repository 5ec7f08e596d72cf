//! Helpers shared by the end-to-end tests of the `mrocs` binary.

#![allow(dead_code, clippy::unwrap_used)] // each test crate uses its own subset

pub mod daemon;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the real `mrocs` binary to completion.
pub fn mrocs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mrocs"))
        .args(args)
        .output()
        .unwrap()
}

/// [`mrocs`] off the runtime's worker threads, for tests whose drones (or
/// simulator) this process serves.
pub async fn mrocs_blocking(args: Vec<String>) -> Output {
    tokio::task::spawn_blocking(move || {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        mrocs(&args)
    })
    .await
    .unwrap()
}

/// A real capture from `tests/fixtures/`.
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

/// `name` inside a scratch folder of this test process (created), so parallel and
/// repeated runs never share files. The folders live in Cargo's target folder, not
/// in `/tmp`; a folder is kept after its run (to inspect a failure) until a later
/// run of the same tag finds its process gone and removes it, so a suite run many
/// times does not fill the disk with recordings.
pub fn scratch(tag: &str, name: &str) -> PathBuf {
    static PRUNED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let root = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let mut pruned = PRUNED.lock().unwrap_or_else(|e| e.into_inner());
    if !pruned.iter().any(|t| t == tag) {
        prune_dead_runs(root, tag);
        pruned.push(tag.to_owned());
    }
    let dir = root.join(format!("mrocs-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// What happened in a mission, look by look: its `events.jsonl` (in the folder
/// above `round_dir`), each change of a follower's reading and each phase, one
/// line. For a failed assertion's message: a CI machine's scratch folder, and
/// the recording in it, are gone by the time anyone reads the log.
pub fn event_trail(round_dir: &Path) -> String {
    let Some(events) = round_dir.parent().map(|d| d.join("events.jsonl")) else {
        return String::new();
    };
    let Ok(text) = std::fs::read_to_string(&events) else {
        return format!("(no {})", events.display());
    };
    // A string as it is, anything else as JSON, nothing for null.
    let text_of = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => String::new(),
        other => other.to_string(),
    };
    let mut lines = Vec::new();
    let mut last_reading = None;
    for event in text
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
    {
        let t = event["t"].as_f64().unwrap_or(f64::NAN);
        let said = match event["event"].as_str() {
            Some("phase") => format!("{} {}", text_of(&event["drone"]), text_of(&event["phase"])),
            Some("verdict") => {
                let (pattern, reason) = (text_of(&event["pattern"]), text_of(&event["reason"]));
                let reading = if reason.is_empty() {
                    pattern
                } else {
                    format!("{pattern} ({reason})")
                };
                // A reading repeated look after look is one line.
                if last_reading.as_ref() == Some(&reading) {
                    continue;
                }
                last_reading = Some(reading.clone());
                format!("follower {} read {reading}", event["follower"])
            }
            _ => continue,
        };
        lines.push(format!("{t:7.2} s  {said}"));
    }
    lines.join("\n")
}

/// Removes `mrocs-{tag}-{pid}` folders under `root` whose process no longer runs.
fn prune_dead_runs(root: &Path, tag: &str) {
    let prefix = format!("mrocs-{tag}-");
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// The command's stdout, after asserting it succeeded (showing its stderr if not).
pub fn stdout(out: &Output) -> String {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// The one JSON object a successful `--json` command printed.
pub fn json(out: &Output) -> serde_json::Value {
    serde_json::from_str(&stdout(out)).unwrap()
}

/// Asserts the command failed with exactly one line on stderr, and returns it.
pub fn one_line_error(out: &Output) -> String {
    assert!(
        !out.status.success(),
        "should have failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let err = String::from_utf8(out.stderr.clone()).unwrap();
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected: {err}"
    );
    err
}

/// A block of loopback addresses of this test process's own (127.x.y.z and up), for
/// a simulated fleet; `lane` keeps the blocks of different test files apart.
pub fn fleet_base(lane: u8) -> std::net::Ipv4Addr {
    let std::net::IpAddr::V4(first) = ardrone::testing::unique_loopback_ip() else {
        unreachable!("loopback addresses here are IPv4")
    };
    let o = first.octets();
    std::net::Ipv4Addr::new(o[0], o[1], o[2].wrapping_add(lane), 2 + (o[3] % 50) * 4)
}

/// Sets `key` to `value`, then reads a fresh configuration dump and asserts it
/// shows `expected` there (not always `value`: see multiconfig); returns the dump.
pub async fn set_then_dump(
    drone: &ardrone::Drone,
    key: &str,
    value: &str,
    expected: ardrone::proto::config::ConfigValue,
) -> ardrone::proto::config::ConfigDump {
    drone.set_config(key, value).await.unwrap();
    let dump = drone.config().await.unwrap();
    assert_eq!(
        dump.get(key),
        Some(&expected),
        "{key} after setting {value}"
    );
    dump
}

/// Waits (up to `limit`) until the drone's own navdata shows `bit` set.
pub async fn navdata_shows(
    drone: &ardrone::Drone,
    bit: ardrone::proto::navdata::DroneState,
    limit: std::time::Duration,
) {
    let mut telemetry = drone.telemetry();
    let seen = telemetry.wait_for(|t| t.navdata.as_ref().is_some_and(|n| n.state.contains(bit)));
    tokio::time::timeout(limit, seen)
        .await
        .unwrap_or_else(|_| panic!("navdata never showed {bit:?} within {limit:?}"))
        .unwrap();
}

/// Polls `cond` every 10 ms until it holds; fails the test after `limit`.
pub async fn until(limit: std::time::Duration, cond: impl FnMut() -> bool) {
    until_shown(limit, cond, || "condition not met".to_owned()).await;
}

/// Blocks until `probe` gives a value, checking every 100 ms; fails after `limit`.
pub fn poll<T>(limit: std::time::Duration, mut probe: impl FnMut() -> Option<T>) -> T {
    let end = std::time::Instant::now() + limit;
    loop {
        if let Some(value) = probe() {
            return value;
        }
        assert!(std::time::Instant::now() < end, "not within {limit:?}");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// [`until`], failing with what `show` says of the state it got stuck in.
pub async fn until_shown(
    limit: std::time::Duration,
    mut cond: impl FnMut() -> bool,
    show: impl Fn() -> String,
) {
    let end = tokio::time::Instant::now() + limit;
    while !cond() {
        assert!(
            tokio::time::Instant::now() < end,
            "{} within {limit:?}",
            show()
        );
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
}

/// Waits for the next `wanted` event of a drone (callers bound it with a timeout).
pub async fn until_event(
    events: &mut tokio::sync::broadcast::Receiver<ardrone::proto::session::Event>,
    wanted: ardrone::proto::session::Event,
) {
    loop {
        match events.recv().await {
            Ok(e) if e == wanted => return,
            Ok(_) | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
            Err(tokio::sync::broadcast::error::RecvError::Closed) => {
                panic!("the driver stopped before {wanted:?}")
            }
        }
    }
}
