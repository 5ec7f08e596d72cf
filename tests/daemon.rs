//! The `mrocs daemon` binary end to end, against simulated drones: sd_notify on a
//! real NOTIFY_SOCKET, the control API through the `mrocs` client commands (and its
//! token), SIGHUP reloads, and SIGTERM in the middle of a mission.

#![allow(clippy::unwrap_used)]

mod common;

use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use common::daemon::{Daemon, Setup, config, ready_daemon, setup, until_status};
use common::{json, one_line_error, scratch};
use sim::firmware::Phase;
use sim::render::Environment;
use sim::{SimConfig, Simulator};

#[tokio::test(flavor = "multi_thread")]
async fn ready_status_token_reload_and_a_clean_stop() {
    let Setup {
        first,
        sim: _sim,
        reports,
        file,
    } = setup("daemon-api", 170).await;
    let daemon = Daemon::start("daemon-api", &file, format!("{first}:7411"));
    let ready = daemon.expect("READY=1", Duration::from_secs(20));
    assert!(
        ready.contains("STATUS=idle, 2/2 drones connected"),
        "{ready}"
    );
    daemon.expect("WATCHDOG=1", Duration::from_secs(5));

    let status = tokio::task::block_in_place(|| daemon.status());
    let drones = status["drones"].as_array().unwrap();
    assert_eq!(drones.len(), 2);
    for d in drones {
        assert_eq!(d["link"], "up", "{d}");
        assert_eq!(d["flight_state"], "LANDED", "{d}");
        assert_eq!(d["battery_percent"], 100, "{d}");
        assert_eq!(d["altitude_m"], 0.0, "{d}");
    }
    assert_eq!(status["missions"], serde_json::json!(["paper"]));
    assert_eq!(status["mission"], serde_json::Value::Null);
    let human = common::stdout(&daemon.cli(&["status"], Some("s3cret")));
    assert!(
        human.contains("alpha") && human.contains("LANDED"),
        "{human}"
    );

    // The token is checked, and a refusal is one clear line.
    for token in [Some("wrong"), None] {
        let err = one_line_error(&daemon.cli(&["status"], token));
        assert!(err.contains("401") && err.contains("bearer token"), "{err}");
        let err = one_line_error(&daemon.cli(&["emergency"], token));
        assert!(err.contains("401"), "{err}");
    }
    let err = one_line_error(&daemon.cli(&["mission", "start", "nope"], Some("s3cret")));
    assert!(err.contains("404") && err.contains("\"nope\""), "{err}");
    // A web page in the operator's browser cannot act, token or not: not with
    // a cross-site "simple" POST, not through DNS rebinding.
    let api = format!("{first}:7411");
    for (what, request) in [
        (
            "cross-site text/plain POST",
            format!(
                "POST /v1/emergency HTTP/1.1\r\nHost: {api}\r\nOrigin: http://evil.example\r\n\
                 Content-Type: text/plain\r\nAuthorization: Bearer s3cret\r\nContent-Length: 2\r\n\
                 Connection: close\r\n\r\n{{}}"
            ),
        ),
        (
            "rebound host name",
            "POST /v1/emergency HTTP/1.1\r\nHost: evil.example:7411\r\n\
             Content-Type: application/json\r\nAuthorization: Bearer s3cret\r\n\
             Content-Length: 2\r\nConnection: close\r\n\r\n{}"
                .to_owned(),
        ),
    ] {
        let answer = raw_http(&api, &request);
        assert!(answer.starts_with("HTTP/1.1 403"), "{what}: {answer}");
    }
    let status = tokio::task::block_in_place(|| daemon.status());
    for d in status["drones"].as_array().unwrap() {
        assert_eq!(d["emergency"], false, "{d}");
    }
    // Landing a fleet on the ground is harmless, and says whom it told.
    let landed = json(&daemon.cli(&["land", "--json"], Some("s3cret")));
    assert_eq!(
        landed["drones"],
        serde_json::json!([
            { "drone": "alpha", "confirmed": true },
            { "drone": "bravo", "confirmed": true },
        ])
    );

    // SIGHUP reloads: a new mission and a new drone (which nothing answers for)
    // appear at once; a broken file is refused and kept out.
    let nobody = Ipv4Addr::from(u32::from(first) + 2);
    let extra = format!(
        "[mission.solo]\nforager = \"alpha\"\nfollower = \"bravo\"\nrounds = [{{ pattern = \"circle\", message = \"x\" }}]\n\n\
         [[drone]]\nname = \"charlie\"\nrole = \"follower\"\naddress = \"{nobody}\"\n"
    );
    std::fs::write(&file, config(first, &reports, &extra)).unwrap();
    daemon.signal("HUP");
    daemon.expect("RELOADING=1", Duration::from_secs(10));
    daemon.expect("READY=1", Duration::from_secs(10));
    let status = tokio::task::block_in_place(|| daemon.status());
    assert_eq!(status["missions"], serde_json::json!(["paper", "solo"]));
    assert_eq!(status["drones"][0]["link"], "up", "connections kept");
    assert_eq!(status["drones"][2]["name"], "charlie");
    assert_eq!(status["drones"][2]["link"], "missing");
    assert_eq!(status["summary"], "idle, 2/3 drones connected");
    std::fs::write(&file, "[control]\nbnd = 1\n").unwrap();
    daemon.signal("HUP");
    daemon.expect("READY=1", Duration::from_secs(10));
    let status = tokio::task::block_in_place(|| daemon.status());
    assert_eq!(status["missions"], serde_json::json!(["paper", "solo"]));

    daemon.signal("TERM");
    daemon.expect("STOPPING=1", Duration::from_secs(10));
    let (code, err) = daemon.wait(Duration::from_secs(30));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("reload refused") && err.contains("control.bnd"),
        "{err}"
    );
}

/// Sends `request` as it is and returns the whole answer.
fn raw_http(addr: &str, request: &str) -> String {
    use std::io::{Read, Write};
    let mut stream = std::net::TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    stream.write_all(request.as_bytes()).unwrap();
    let mut answer = String::new();
    let _ = stream.read_to_string(&mut answer);
    answer
}

/// The one run folder of `mission` under `reports`.
/// Waits until the run's `telemetry.csv`, as flushed so far, satisfies `done`.
async fn until_telemetry(run: &Path, done: impl Fn(&str) -> bool) {
    let csv = run.join("telemetry.csv");
    common::until_shown(
        Duration::from_secs(30),
        || done(&std::fs::read_to_string(&csv).unwrap_or_default()),
        || {
            let rows = std::fs::read_to_string(&csv).unwrap_or_default();
            let tail: Vec<&str> = rows.lines().rev().take(3).collect();
            format!("telemetry: {} rows, ending {tail:?}", rows.lines().count())
        },
    )
    .await;
}

fn run_dir(reports: &Path, mission: &str) -> PathBuf {
    std::fs::read_dir(reports)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with(&format!("{mission}-"))
        })
        .unwrap()
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Starts `paper` and waits until the forager dances and the follower watches.
async fn mid_mission(daemon: &Daemon) -> serde_json::Value {
    let started = json(&daemon.cli(&["mission", "start", "paper", "--json"], Some("s3cret")));
    assert_eq!(started["rounds"], 2);
    until_status(daemon, Duration::from_secs(40), |s| {
        s["mission"]["current"]["forager_phase"] == "Dancing(1)"
            && s["mission"]["current"]["follower_phase"] == "Watching"
    })
    .await
}

#[tokio::test(flavor = "multi_thread")]
async fn sigterm_mid_mission_lands_the_drones_and_keeps_the_report() {
    let (Setup { sim, reports, .. }, daemon) = ready_daemon("daemon-term", 180).await;

    let status = mid_mission(&daemon).await;
    let again = one_line_error(&daemon.cli(&["mission", "start", "paper"], Some("s3cret")));
    assert!(
        again.contains("409") && again.contains("running"),
        "{again}"
    );
    daemon.expect(
        "STATUS=mission paper: round 1/2 (0 recognised so far), 2/2 drones connected",
        Duration::from_secs(10),
    );
    assert_eq!(status["mission"]["state"], "running");
    assert_eq!(status["mission"]["current"]["sent"], "triangle");
    assert_eq!(
        status["drones"][0]["flight_state"]
            .as_str()
            .unwrap()
            .split('/')
            .next(),
        Some("FLYING")
    );
    assert!(sim.phase(0) != Phase::Landed && sim.phase(1) != Phase::Landed);
    let run = run_dir(&reports, "paper");
    until_telemetry(&run, |rows| {
        rows.contains(",alpha,Dancing(1),") && rows.contains(",bravo,Watching,")
    })
    .await;

    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(120)));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(sim.phase(0), Phase::Landed, "the forager landed");
    assert_eq!(sim.phase(1), Phase::Landed, "the follower landed");

    // The report is complete: summary, the round, its recording and images.
    let summary = read_json(&run.join("summary.json"));
    assert_eq!(summary["state"], "interrupted", "{summary:#}");
    assert!(summary["finished"].is_string());
    let round = &summary["rounds"][0];
    assert_eq!(round["sent"], "triangle");
    assert_eq!(round["forager_abort"], "landed by the operator");
    assert_eq!(round["forager_phase"], "Landed");
    assert_eq!(
        summary["rounds"].as_array().unwrap().len(),
        1,
        "round 2 never started"
    );
    let mp4 = PathBuf::from(round["recording"].as_str().unwrap());
    assert!(mp4.ends_with("round-1-triangle/follower.mp4"), "{mp4:?}");
    // Playable: the recogniser decodes it end to end.
    let decoded = json(&common::mrocs(&[
        "recognize",
        mp4.to_str().unwrap(),
        "--json",
    ]));
    // Every frame it holds: how many depends on how far the round got before
    // the signal, which a loaded machine slows (139 frames in one CI replica).
    assert_eq!(decoded["frames"], round["frames_recorded"], "{decoded}");
    assert!(decoded["frames"].as_u64().unwrap() > 30, "{decoded}");
    for png in ["fused.png", "filled.png", "track.png"] {
        assert!(mp4.with_file_name(png).is_file(), "{png}");
    }
    let telemetry = std::fs::read_to_string(run.join("telemetry.csv")).unwrap();
    assert!(telemetry.lines().count() > 100);
    assert!(telemetry.contains(",alpha,Dancing(1),") && telemetry.contains(",bravo,Watching,"));
    let events = std::fs::read_to_string(run.join("events.jsonl")).unwrap();
    assert!(
        events.contains(r#""event":"land_all","why":"shutdown""#),
        "{events}"
    );
    assert_eq!(
        std::fs::read_to_string(run.join("rounds.jsonl"))
            .unwrap()
            .lines()
            .count(),
        1
    );
}

/// Keeps opening connections to `addr` until `stop`, holding the newest `n`
/// open: half of them send nothing, the others half a request head (a
/// "slowloris"). Returns how many it opened.
/// Opens connections to `addr` until `stop`, holding the newest `n` (every other
/// one with half a request head sent), counting them in `opened`.
fn flood(
    addr: String,
    n: usize,
    stop: Arc<std::sync::atomic::AtomicBool>,
    opened: Arc<std::sync::atomic::AtomicUsize>,
) {
    use std::io::Write;
    use std::sync::atomic::Ordering::Relaxed;
    let mut held = std::collections::VecDeque::new();
    while !stop.load(Relaxed) {
        let Ok(mut stream) = std::net::TcpStream::connect(&addr) else {
            continue;
        };
        if opened.fetch_add(1, Relaxed) % 2 == 1 {
            let _ = stream.write_all(b"GET /v1/status HTTP/1.1\r\nHost: ");
        }
        held.push_back(stream);
        if held.len() > n {
            held.pop_front();
        }
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_flood_of_idle_connections_neither_locks_out_land_nor_costs_the_recording() {
    // The daemon may hold 512 files; the flood alone would take more than that.
    let Setup {
        first,
        sim,
        reports,
        file,
    } = setup("daemon-flood", 230).await;
    let daemon =
        Daemon::start_with_fd_limit("daemon-flood", &file, format!("{first}:7411"), Some(512));
    daemon.expect("READY=1", Duration::from_secs(20));
    mid_mission(&daemon).await;
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let opened = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let flooding = {
        let (addr, stop, opened) = (daemon.api.clone(), stop.clone(), opened.clone());
        std::thread::spawn(move || flood(addr, 700, stop, opened))
    };
    // Land once the flood holds more connections than the daemon has files.
    let count = || opened.load(std::sync::atomic::Ordering::Relaxed);
    common::until_shown(
        Duration::from_secs(60),
        || count() > 700,
        || format!("the flood opened only {}", count()),
    )
    .await;
    let landed = tokio::task::block_in_place(|| daemon.cli(&["land", "--json"], Some("s3cret")));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    flooding.join().unwrap();
    assert!(landed.status.success(), "{}", one_line_error(&landed));
    let status = until_status(&daemon, Duration::from_secs(40), |s| {
        s["mission_running"] == false
    })
    .await;
    assert_eq!(status["mission"]["state"], "landed", "{status:#}");
    assert_eq!(sim.phase(0), Phase::Landed);
    let summary = read_json(&run_dir(&reports, "paper").join("summary.json"));
    let mp4 = PathBuf::from(summary["rounds"][0]["recording"].as_str().unwrap());
    assert!(
        std::fs::metadata(&mp4).unwrap().len() > 10_000,
        "{summary:#}"
    );
    assert_eq!(summary["report_errors"], 0, "{summary:#}");
}

#[tokio::test(flavor = "multi_thread")]
async fn landing_drones_that_are_gone_is_reported_unconfirmed_not_done() {
    let (Setup { sim, reports, .. }, daemon) = ready_daemon("daemon-gone", 240).await;
    mid_mission(&daemon).await;
    // Both drones out of reach, still flying.
    sim.cut_link(0, Duration::from_secs(15));
    sim.cut_link(1, Duration::from_secs(15));
    let out = tokio::task::block_in_place(|| daemon.cli(&["land", "--json"], Some("s3cret")));
    assert!(
        !out.status.success(),
        "a landing nobody confirmed is no success"
    );
    let answer: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for d in answer["drones"].as_array().unwrap() {
        assert_eq!(d["confirmed"], false, "{answer}");
        assert!(d["why"].as_str().unwrap().contains("navdata"), "{answer}");
    }
    assert!(
        one_line_error(&out).contains("not confirmed on alpha, bravo"),
        "{}",
        one_line_error(&out)
    );
    let status = until_status(&daemon, Duration::from_secs(60), |s| {
        s["mission_running"] == false
    })
    .await;
    // The report says what is known: they were told to land, nothing confirmed it.
    let summary = read_json(&run_dir(&reports, "paper").join("summary.json"));
    let round = &summary["rounds"][0];
    for key in ["forager_phase", "follower_phase"] {
        let phase = round[key].as_str().unwrap();
        assert!(phase.starts_with("unknown (link lost"), "{key}: {phase}");
    }
    assert_eq!(status["mission"]["state"], "landed", "{status:#}");
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(90)));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("NOT CONFIRMED"), "{err}");
    // Once the links came back, the drivers' repeated landing brought them down.
    assert_eq!(sim.phase(0), Phase::Landed, "{err}");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_lost_link_and_the_safety_landing_it_causes_are_logged_as_they_happen() {
    let (Setup { sim, reports, .. }, daemon) = ready_daemon("daemon-link", 210).await;
    mid_mission(&daemon).await;
    sim.cut_link(0, Duration::from_secs(6));
    let status = until_status(&daemon, Duration::from_secs(60), |s| {
        s["mission"]["state"] != "running"
    })
    .await;
    assert_eq!(status["mission"]["state"], "failed", "{status:#}");
    let run = run_dir(&reports, "paper");
    let events = std::fs::read_to_string(run.join("events.jsonl")).unwrap();
    for needle in [
        r#""event":"link","drone":"alpha","link":"lost""#,
        r#""event":"abort","drone":"alpha","why":"safety: linklost""#,
    ] {
        assert!(events.contains(needle), "{needle} not in {events}");
    }
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(60)));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("link lost"), "{err}");
    assert!(err.contains("safety: linklost"), "{err}");
}

#[tokio::test(flavor = "multi_thread")]
async fn the_emergency_stop_cuts_both_drones_mid_mission_and_a_new_mission_can_fly() {
    let (Setup { sim, reports, .. }, daemon) = ready_daemon("daemon-emergency", 200).await;
    mid_mission(&daemon).await;

    let cut = json(&daemon.cli(&["emergency", "--json"], Some("s3cret")));
    assert_eq!(
        cut["drones"],
        serde_json::json!([
            { "drone": "alpha", "confirmed": true },
            { "drone": "bravo", "confirmed": true },
        ])
    );
    assert_eq!(cut["mission_stopped"], "paper");
    let status = until_status(&daemon, Duration::from_secs(10), |s| {
        s["mission_running"] == false
    })
    .await;
    assert_eq!(status["mission"]["state"], "emergency", "{status:#}");
    assert!(
        status["drones"]
            .as_array()
            .unwrap()
            .iter()
            .all(|d| d["emergency"] == true),
        "{status:#}"
    );
    let human = common::stdout(&daemon.cli(&["status"], Some("s3cret")));
    assert_eq!(human.matches("EMERGENCY").count(), 2, "{human}");
    assert_eq!(sim.phase(0), Phase::Emergency);
    assert_eq!(sim.phase(1), Phase::Emergency);
    let run = run_dir(&reports, "paper");
    let summary = read_json(&run.join("summary.json"));
    assert_eq!(summary["state"], "emergency");
    assert_eq!(summary["rounds"][0]["forager_abort"], "emergency stop");

    // The next mission clears the emergency state on the ground and flies.
    tokio::task::block_in_place(|| {
        json(&daemon.cli(&["mission", "start", "paper", "--json"], Some("s3cret")))
    });
    common::until_shown(
        Duration::from_secs(20),
        || sim.phase(0) == Phase::Hovering,
        || format!("the forager did not fly again: {:?}", sim.phase(0)),
    )
    .await;
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(120)));
    assert_eq!(code, Some(0), "{err}");
    // The other run folder (the daemon's `.lock` lies beside them).
    let second = std::fs::read_dir(&reports)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir() && *p != run)
        .unwrap();
    let events = std::fs::read_to_string(second.join("events.jsonl")).unwrap();
    assert_eq!(sim.phase(0), Phase::Landed, "{err}\n{events}");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_killed_daemon_leaves_a_playable_stream_and_the_next_one_recovers_the_run() {
    let Setup {
        first,
        sim,
        reports,
        file,
    } = setup("daemon-kill", 190).await;
    let api = format!("{first}:7411");
    let daemon = Daemon::start("daemon-kill", &file, api.clone());
    daemon.expect("READY=1", Duration::from_secs(20));
    mid_mission(&daemon).await;
    // A second daemon on the same folder (and port) leaves the live run alone.
    let second = Daemon::start("daemon-kill-second", &file, api.clone());
    let (code, err) = tokio::task::block_in_place(|| second.wait(Duration::from_secs(20)));
    assert_ne!(code, Some(0), "{err}");
    assert!(err.contains("in use by another mrocs daemon"), "{err}");
    let run = run_dir(&reports, "paper");
    assert_eq!(read_json(&run.join("summary.json"))["state"], "running");
    assert!(!run.join("round-1-triangle/follower.mp4").exists());
    until_telemetry(&run, |rows| rows.lines().count() > 100).await;
    daemon.signal("KILL");
    let (code, _) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(10)));
    assert_eq!(code, None, "killed by a signal");

    let round = run.join("round-1-triangle");
    let raw = round.join("follower.mp4.h264");
    assert!(
        !round.join("follower.mp4").exists(),
        "no MP4 without a clean stop"
    );
    let decoded = json(&common::mrocs(&[
        "recognize",
        raw.to_str().unwrap(),
        "--json",
    ]));
    assert!(decoded["frames"].as_u64().unwrap() > 60, "{decoded}");
    assert_eq!(read_json(&run.join("summary.json"))["state"], "running");
    let telemetry = std::fs::read_to_string(run.join("telemetry.csv")).unwrap();
    assert!(
        telemetry.lines().count() > 100,
        "telemetry was flushed as it came"
    );
    // Without its ground station, each drone's firmware lands it by itself.
    common::until_shown(
        Duration::from_secs(20),
        || sim.phase(0) == Phase::Landed && sim.phase(1) == Phase::Landed,
        || "the firmware did not land the drones".to_owned(),
    )
    .await;

    // The next daemon closes the run and remuxes the recording.
    let daemon = Daemon::start("daemon-kill", &file, api);
    daemon.expect("READY=1", Duration::from_secs(20));
    assert_eq!(read_json(&run.join("summary.json"))["state"], "crashed");
    let mp4 = round.join("follower.mp4");
    let decoded = json(&common::mrocs(&[
        "recognize",
        mp4.to_str().unwrap(),
        "--json",
    ]));
    assert!(decoded["frames"].as_u64().unwrap() > 60, "{decoded}");
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(30)));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("recovered the recording"), "{err}");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_mission_that_cannot_keep_its_report_does_not_take_off() {
    let Setup {
        first, sim, file, ..
    } = setup("daemon-noreport", 220).await;
    // The reports "directory" is a file.
    let blocker = scratch("daemon-noreport", "not-a-dir");
    std::fs::write(&blocker, "").unwrap();
    let text = config(first, &blocker, "");
    std::fs::write(&file, text).unwrap();
    let daemon = Daemon::start("daemon-noreport", &file, format!("{first}:7411"));
    daemon.expect("READY=1", Duration::from_secs(20));
    let err = one_line_error(&daemon.cli(&["mission", "start", "paper"], Some("s3cret")));
    assert!(
        err.contains("500") && err.contains("cannot write reports"),
        "{err}"
    );
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(30)));
    assert_eq!(code, Some(0), "{err}");
    // Checked once the daemon is gone, so no command can still be on its way.
    assert_eq!(sim.phase(0), Phase::Landed, "nothing took off");
    assert_eq!(sim.phase(1), Phase::Landed, "nothing took off");
}

#[test]
fn bad_configs_are_refused_with_file_line_and_key() {
    for good in ["sim.toml", "real.toml"] {
        let file = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../examples")
            .join(good);
        let out = common::stdout(&common::mrocs(&["check-config", file.to_str().unwrap()]));
        assert!(out.contains(": ok ("), "{out}");
    }
    let cases = [
        (
            "[[drone]]\nname = \"a\"\nrole = \"forager\"\naddress = \"127.0.0.2\"\ncolour = \"red\"\n",
            "bad.toml:5:1: drone[0].colour: unknown field `colour`",
        ),
        (
            "[[drone]]\nname = \"a\"\nrole = \"pilot\"\naddress = \"127.0.0.2\"\n",
            "bad.toml:3:8: drone[0].role: unknown variant `pilot`",
        ),
        (
            "[[drone]]\nname = \"a\"\nrole = \"forager\"\n",
            "bad.toml:1:1: drone[0]: missing field `address`",
        ),
        (
            "[vision]\nmin_confidence = 1.5\n",
            "bad.toml:2:18: vision.min_confidence: a confidence is between 0 and 1",
        ),
        (
            "[mission.m]\nrounds = []\n",
            "bad.toml:2:1: mission.m.rounds: a mission needs rounds",
        ),
        // What would fail only in flight.
        (
            "[dance]\naltitude = 1e9\n",
            "bad.toml:2:12: dance.altitude: the triangle reaches 1000000001.04 m, above the safety ceiling (3 m)",
        ),
        (
            "[safety]\nceiling = 3.0\n[dance]\naltitude = 1.95\ncircle_radius = 1.3\n",
            "bad.toml:4:12: dance.altitude: the circle reaches 3.25 m, above the safety ceiling (3 m)",
        ),
        (
            "[dance]\nspeed = 100\n",
            "bad.toml:2:9: dance.speed: must be at most 2 m/s",
        ),
        (
            "[vision]\nwatch_timeout = 1e12\n",
            "bad.toml:2:17: vision.watch_timeout: must be more than 0 and at most 600 s",
        ),
        // Names end up in folder names, logs and terminals.
        (
            "[mission.\"../escaped\"]\nrounds = [{ pattern = \"circle\", message = \"x\" }]\n",
            "bad.toml:1:10: mission.\"../escaped\": '.' is not allowed in a name",
        ),
        (
            "[[drone]]\nname = \"a\\u001b[2Jb\"\nrole = \"forager\"\naddress = \"127.0.0.2\"\n",
            "bad.toml:2:8: drone[0].name: '\\u{1b}' is not allowed in a name",
        ),
    ];
    let file = scratch("daemon-config", "bad.toml");
    for (text, expected) in cases {
        std::fs::write(&file, text).unwrap();
        for command in [&["check-config"][..], &["daemon", "--config"][..]] {
            let mut args = command.to_vec();
            args.push(file.to_str().unwrap());
            let err = one_line_error(&common::mrocs(&args));
            let err = err.trim_end().strip_prefix("mrocs: ").unwrap();
            let folder = format!("{}/", file.parent().unwrap().display());
            let err = err.strip_prefix(&folder).unwrap_or(err);
            assert!(err.starts_with(expected), "{command:?} {text:?}: {err}");
        }
    }
    let err = one_line_error(&common::mrocs(&["check-config", "/nonexistent/mrocs.toml"]));
    assert!(err.contains("/nonexistent/mrocs.toml"), "{err}");
    assert_eq!(
        err.matches("No such file").count(),
        1,
        "the cause once: {err}"
    );
}

#[test]
fn a_token_file_that_cannot_serve_is_named_by_its_key() {
    let file = scratch("daemon-token-file", "mrocs.toml");
    let token = file.with_file_name("api.token");
    std::fs::write(&token, "\n").unwrap();
    std::fs::write(&file, "[control]\ntoken_file = \"api.token\"\n").unwrap();
    let path = file.to_str().unwrap();
    // Empty: nobody could ever authenticate.
    for command in [
        &["check-config", path][..],
        &["daemon", "--config", path][..],
    ] {
        let err = one_line_error(&common::mrocs(command));
        assert!(
            err.contains("control.token_file: ") && err.contains("api.token is empty"),
            "{command:?}: {err}"
        );
    }
    // Missing: said by check-config (the file may live on the ground laptop
    // only), refused by the daemon.
    std::fs::remove_file(&token).unwrap();
    let out = common::mrocs(&["check-config", path]);
    assert!(out.status.success());
    let note = String::from_utf8_lossy(&out.stderr);
    assert!(note.contains("does not exist here"), "{note}");
    let err = one_line_error(&common::mrocs(&["daemon", "--config", path]));
    assert!(err.contains("control.token_file: cannot read"), "{err}");
}

/// `examples/sim.toml` on this test's own addresses: drone `127.0.0.N` of the
/// file becomes the `N - 2`th from `first`; the API on `first`, with a token;
/// reports in `reports`.
fn examples_sim_toml(first: Ipv4Addr, reports: &Path) -> String {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/sim.toml"))
            .unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let line = match line.trim().strip_prefix("address = \"127.0.0.") {
            Some(rest) => {
                let n: u32 = rest.trim_end_matches('"').parse().unwrap();
                format!("address = \"{}\"", Ipv4Addr::from(u32::from(first) + n - 2))
            }
            None if line.starts_with("bind = ") => {
                format!("bind = \"{first}:7411\"\ntoken = \"s3cret\"")
            }
            None if line.starts_with("dir = ") => format!("dir = \"{}\"", reports.display()),
            None => line.to_owned(),
        };
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// Seven simulated drones standing as `examples/sim.toml` places them (the
/// simulator's fleet layout), on this test's `lane`, and a daemon flying that
/// file with `extra` appended, ready; and its reports folder.
async fn examples_daemon(tag: &str, lane: u8, extra: &str) -> (Simulator, PathBuf, Daemon) {
    let first = common::fleet_base(lane);
    let sim = Simulator::start(SimConfig::fleet(7, first, Environment::Indoor, 11))
        .await
        .unwrap();
    let reports = scratch(tag, "reports");
    let file = scratch(tag, "sim.toml");
    std::fs::write(&file, examples_sim_toml(first, &reports) + extra).unwrap();
    let daemon = Daemon::start(tag, &file, format!("{first}:7411"));
    daemon.expect("READY=1", Duration::from_secs(20));
    (sim, reports, daemon)
}

#[tokio::test(flavor = "multi_thread")]
async fn the_examples_competition_flies_through_the_daemon_and_names_its_choice() {
    let (sim, reports, daemon) = examples_daemon("daemon-competition", 220, "").await;
    let started = tokio::task::block_in_place(|| {
        json(&daemon.cli(
            &["mission", "start", "competition", "--json"],
            Some("s3cret"),
        ))
    });
    assert_eq!(started["forager"], "forager, rival", "{started}");
    assert_eq!(started["follower"], "watcher-east", "{started}");
    let status = until_status(&daemon, Duration::from_secs(240), |s| {
        s["mission"]["state"] != "running" && s["mission_running"] == false
    })
    .await;
    assert_eq!(status["mission"]["state"], "complete", "{status:#}");
    let round = &status["mission"]["rounds"][0];
    assert_eq!(round["rival"]["forager"], "rival", "{round:#}");
    assert_eq!(round["rival"]["sent"], "circle", "{round:#}");
    let read = round["recognized"].as_str().unwrap();
    let whose = match read {
        "triangle" => "forager",
        "circle" => "rival",
        other => panic!("read {other}, which neither forager danced: {round:#}"),
    };
    assert_eq!(round["choice"]["chosen"], whose, "{round:#}");
    assert_eq!(round["correct"], true, "{round:#}");
    // Every drone of the round is down, the others never flew.
    for i in [0, 2, 6] {
        assert_eq!(sim.phase(i), Phase::Landed, "drone {i}");
    }
    assert_eq!(sim.phase(1), Phase::Landed);
    let run = run_dir(&reports, "competition");
    let events = std::fs::read_to_string(run.join("events.jsonl")).unwrap();
    assert!(
        events.contains(r#""drone":"rival","phase":"Dancing(1)""#),
        "{events}"
    );
    assert!(!events.contains(r#""drone":"relay-2""#), "{events}");
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(60)));
    assert_eq!(code, Some(0), "{err}");
}

#[tokio::test(flavor = "multi_thread")]
async fn missions_on_disjoint_drones_fly_at_once_and_a_shared_drone_is_refused() {
    let side = r#"
[mission.side]
forager = "rival"
follower = "watcher-east"
rounds = [{ pattern = "circle", message = "area clear" }]
"#;
    let (sim, reports, daemon) = examples_daemon("daemon-concurrent", 224, side).await;
    let start = |mission: &str| {
        tokio::task::block_in_place(|| {
            daemon.cli(&["mission", "start", mission, "--json"], Some("s3cret"))
        })
    };
    assert!(start("paper").status.success());
    assert!(start("side").status.success());
    // A third that needs a drone of the first is refused, and says which.
    let err = one_line_error(&start("competition"));
    assert!(
        err.contains(r#"drone "forager" flies mission "paper""#),
        "{err}"
    );
    let err = one_line_error(&start("side"));
    assert!(err.contains(r#"mission "side" is running"#), "{err}");
    // Both in the air at once (a round takes far longer than this).
    let status = until_status(&daemon, Duration::from_secs(30), |s| {
        s["in_flight"].as_array().is_some_and(|m| m.len() == 2)
            && [0, 1, 2, 6].iter().all(|&i| sim.phase(i).airborne())
    })
    .await;
    assert_eq!(status["mission_running"], true);
    assert!(
        status["summary"]
            .as_str()
            .unwrap()
            .contains("mission paper")
            && status["summary"].as_str().unwrap().contains("mission side"),
        "{status:#}"
    );
    // One landing stops both.
    let landed =
        tokio::task::block_in_place(|| json(&daemon.cli(&["land", "--json"], Some("s3cret"))));
    assert_eq!(landed["mission_stopped"], "paper, side", "{landed}");
    let status = until_status(&daemon, Duration::from_secs(60), |s| {
        s["mission_running"] == false
    })
    .await;
    assert_eq!(status["in_flight"], serde_json::json!([]));
    for (mission, crew) in [("paper", [0, 1]), ("side", [6, 2])] {
        let summary = read_json(&run_dir(&reports, mission).join("summary.json"));
        assert_eq!(summary["state"], "landed", "{mission}: {summary:#}");
        for i in crew {
            assert_eq!(sim.phase(i), Phase::Landed, "{mission}: drone {i}");
        }
    }
    daemon.signal("TERM");
    let (code, err) = tokio::task::block_in_place(|| daemon.wait(Duration::from_secs(60)));
    assert_eq!(code, Some(0), "{err}");
}
