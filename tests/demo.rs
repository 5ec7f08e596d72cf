//! `mrocs demo`, the README's first command, end to end: the forager dances each
//! shape and a waggle dance against the embedded simulator, the follower decodes
//! every message from video alone (and flies to the waggle's place), and the
//! report holds every round.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::PathBuf;
use std::sync::Mutex;

/// The flying tests take turns: each simulates, encodes and decodes video in real
/// time, and two at once on a 2-core machine would starve each other's control loop.
static FLYING: Mutex<()> = Mutex::new(());

#[test]
fn the_demo_recognises_the_three_shapes_then_flies_to_the_waggles_place() {
    let _turn = FLYING.lock().unwrap_or_else(|p| p.into_inner());
    let out_dir = common::scratch("demo", "reports");
    let truth = common::scratch("demo", "truth.csv");
    // This process's own loopback block: a `mrocs sim` the user left running on
    // 127.0.0.2 (the demo's default) is not disturbed, nor disturbs us.
    let addr = common::fleet_base(60).to_string();
    // The README's demo (`all`), its waggle's place named: the nearest of
    // the demo's random range (8 to 15 m). A 4 m dance (a 3.1 s run, two
    // swings) was read as a circle live, its runs unread (docs/mission.md).
    let out = common::mrocs(&[
        "demo",
        "--json",
        "--bearing",
        "120",
        "--distance",
        "8",
        "--addr",
        &addr,
        "--out",
        out_dir.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    let summary = common::json(&out);
    let rounds = summary["rounds"].as_array().unwrap();
    let sent: Vec<_> = rounds.iter().map(|r| r["sent"].clone()).collect();
    assert_eq!(sent, ["triangle", "circle", "rectangle", "waggle"]);
    // The waggle's swing is flown under a raised tilt limit (the firmware's
    // default 12° would clip it): the forager leaned past 12°.
    let steepest = forager_steepest_roll_deg(&truth);
    assert!((14.0..22.0).contains(&steepest), "{steepest:.1}°");
    let mut right = 0;
    for r in rounds {
        // Never a dance taken for another: a follower not sure reads nothing.
        assert!(
            r["recognized"] == r["sent"] || r["recognized"] == "none",
            "{r}"
        );
        if r["recognized"] == r["sent"] {
            // A waggle's message is the place read (checked below).
            if r["sent"] != "waggle" {
                assert_eq!(r["message"], r["message_sent"], "{r}");
            }
            assert!(r["confidence"].as_f64().unwrap() >= 0.55, "{r}");
            right += 1;
        }
        let mp4 = PathBuf::from(r["recording"].as_str().unwrap());
        assert!(std::fs::metadata(&mp4).unwrap().len() > 10_000, "{mp4:?}");
        assert!(mp4.with_file_name("track.png").is_file());
    }
    // The waggle round says what was sent, what was read and where the
    // follower ended up; read, it names the place roughly (the figures that
    // count come from `mrocs eval` and docs/mission.md's live rounds).
    let waggle = &rounds[3]["waggle"];
    assert_eq!(waggle["true_bearing_deg"], 120.0, "{waggle}");
    assert_eq!(waggle["true_distance_m"], 8.0, "{waggle}");
    if rounds[3]["recognized"] == "waggle" {
        let bearing = waggle["decoded_bearing_deg"].as_f64().unwrap();
        assert!((bearing - 120.0).abs() < 20.0, "{waggle}");
        let distance = waggle["decoded_distance_m"].as_f64().unwrap();
        assert!((distance - 8.0).abs() < 2.0, "{waggle}");
        assert!(waggle["runs_seen"].as_u64().unwrap() >= 3, "{waggle}");
        // By the simulator's truth, and by the follower's own reckoning.
        assert!(
            waggle["arrival_error_m"].as_f64().unwrap() < 3.0,
            "{waggle}"
        );
        assert!(waggle["estimated_arrival_error_m"].is_number(), "{waggle}");
    }
    // 4 of 4 on a quiet machine. Beside CI's busy core the forager's flight
    // control runs late and it can wobble onto its start for seconds; one
    // clean-clone replica's circle was then read once, as the lap closed, and
    // not again (docs/mission.md).
    assert!(right >= 3, "{right} of 4 right: {rounds:?}");
    assert_eq!(summary["recognized"], right);
    assert_eq!(summary["state"], "complete");
    let report = PathBuf::from(summary["report"].as_str().unwrap());
    assert!(report.starts_with(&out_dir));
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(on_disk["state"], "complete");
    assert_eq!(on_disk["rounds"].as_array().unwrap().len(), 4);
    // Progress went to stderr as it happened.
    let progress = String::from_utf8_lossy(&out.stderr);
    assert!(
        progress.contains("round 3/4 (rectangle): forager Dancing(1)"),
        "{progress}"
    );
}

/// The forager's steepest roll in a `--truth` file, degrees.
fn forager_steepest_roll_deg(truth: &std::path::Path) -> f64 {
    let text = std::fs::read_to_string(truth).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (who, roll) = (column("name"), column("roll"));
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[who] == "forager")
        .map(|f| f[roll].parse::<f64>().unwrap().abs().to_degrees())
        .fold(0.0, f64::max)
}

#[test]
fn the_demo_serves_its_dashboard_first_and_lands_when_told() {
    use std::io::BufRead;
    let _turn = FLYING.lock().unwrap_or_else(|p| p.into_inner());
    let out_dir = common::scratch("demo-ui", "reports");
    let truth = common::scratch("demo-ui", "truth.csv");
    let addr = common::fleet_base(64).to_string();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mrocs"))
        .args([
            "demo",
            "--json",
            "--ui",
            "--ui-addr",
            "127.0.0.1:0",
            "--pattern",
            "circle",
        ])
        .args(["--addr", &addr, "--out", out_dir.to_str().unwrap()])
        .arg("--truth")
        .arg(&truth)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    stderr.read_line(&mut first).unwrap();
    let url = first
        .trim()
        .strip_prefix("mrocs demo: the dashboard is on ")
        .unwrap_or_else(|| panic!("the first line names the dashboard: {first:?}"))
        .trim_end_matches('/')
        .to_owned();
    assert!(url.starts_with("http://127.0.0.1:"), "{url}");
    // The rest of stderr is drained, so the demo never blocks on it.
    let progress = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap());
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .timeout_global(Some(std::time::Duration::from_secs(30)))
        .build()
        .into();
    let page = agent
        .get(&url)
        .call()
        .unwrap()
        .into_body()
        .read_to_string()
        .unwrap();
    assert!(page.contains("dashboard.js"), "{page}");
    // Flying: the status says so, as the daemon's would.
    let status = common::poll(std::time::Duration::from_secs(60), || {
        let status: serde_json::Value = agent
            .get(format!("{url}/v1/status"))
            .call()
            .ok()?
            .into_body()
            .read_json()
            .ok()?;
        (status["mission"]["current"]["forager_phase"] == "Positioning").then_some(status)
    });
    assert_eq!(status["missions"], serde_json::json!(["demo"]));
    assert_eq!(status["drones"].as_array().unwrap().len(), 2);
    let landed = agent
        .post(format!("{url}/v1/land"))
        .content_type("application/json")
        .send("{}")
        .unwrap()
        .into_body()
        .read_json::<serde_json::Value>()
        .unwrap();
    assert_eq!(landed["mission_stopped"], "demo", "{landed}");
    let out = child.wait_with_output().unwrap();
    let summary = common::json(&std::process::Output {
        stderr: Vec::new(),
        ..out
    });
    assert_eq!(summary["state"], "landed", "{summary}");
    let progress = progress.join().unwrap();
    assert!(progress.contains("round 1/1 (circle)"), "{progress}");
    // The simulator's ground truth: both drones, the forager up to its dance.
    let truth = std::fs::read_to_string(&truth).unwrap();
    assert!(truth.starts_with("t,drone,name,x,y,z,"), "{truth:.200}");
    let highest = |name: &str| {
        truth
            .lines()
            .filter_map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f.get(2) == Some(&name)).then(|| f[5].parse::<f64>().unwrap())
            })
            .fold(f64::MIN, f64::max)
    };
    assert!(highest("forager") > 0.5, "the forager took off");
    assert!(highest("follower") > 0.5, "the follower took off");
}

#[test]
fn the_demo_refuses_a_fleet_past_loopback_an_unknown_world_method_and_wind() {
    // The follower would take the next address, which is past loopback (only
    // loopback addresses appear in tests; the guard itself is unit-tested).
    let out = common::mrocs(&["demo", "--addr", "127.255.255.255"]);
    let err = common::one_line_error(&out);
    assert!(err.contains("past the loopback range"), "{err}");
    let out = common::mrocs(&["demo", "--env", "mars"]);
    let err = common::one_line_error(&out);
    assert!(err.contains("mars"), "{err}");
    // The demo's dashboard has no token: it stays on loopback.
    let out = common::mrocs(&["demo", "--ui", "--ui-addr", "0.0.0.0:7412"]);
    let err = common::one_line_error(&out);
    assert!(err.contains("loopback only"), "{err}");
    let out = common::mrocs(&["demo", "--method", "guess"]);
    let err = common::one_line_error(&out);
    assert!(err.contains("guess"), "{err}");
    // A place named for a demo that dances none.
    for pattern in ["shapes", "circle"] {
        let out = common::mrocs(&["demo", "--pattern", pattern, "--bearing", "40"]);
        let err = common::one_line_error(&out);
        assert!(err.contains("flies no waggle dance"), "{pattern}: {err}");
    }
    // A gale the drones could not hold against, and wind that is no number.
    for (wind, says) in [
        ("20", "outside 0 to 12"),
        ("NaN", "outside 0 to 12"),
        ("fast", "not a number"),
    ] {
        let out = common::mrocs(&["demo", "--wind", wind]);
        let err = common::one_line_error(&out);
        assert!(err.contains(says), "{wind}: {err}");
    }
    let out = common::mrocs(&["sim", "--wind", "3", "--wind-from", "inf", "--seconds", "1"]);
    let err = common::one_line_error(&out);
    assert!(err.contains("bearing"), "{err}");
    // Durations that would panic deep inside (Duration::from_secs_f64) are
    // refused up front.
    for seconds in ["1e300", "NaN", "-1", "0", "inf"] {
        let out = common::mrocs(&["sim", &format!("--seconds={seconds}")]);
        let err = common::one_line_error(&out);
        assert!(err.contains("a duration is above 0"), "{seconds}: {err}");
    }
    // Poses and faults are typed values: refused before anything starts
    // (an infinite delay used to panic).
    for (arg, says) in [
        ("--fault=0=at-delay-ms:inf", "not a delay of 0 to 10000 ms"),
        ("--fault=0=at-loss:2", "not a probability"),
        ("--pose=0=1,2", "expected four numbers"),
        ("--pose=0=0,0,-1,0", "below the ground"),
        // Raw input never reaches the message (the fuzzer's find: a line break
        // inside a known key made a two-line error).
        ("--fault=0=at-loss\n\n:x", "at-loss: \"x\" is not a number"),
    ] {
        let err = common::one_line_error(&common::mrocs(&["sim", arg]));
        assert!(err.contains(says), "{arg}: {err}");
    }
    // A ground-truth log that cannot be written is an error, not a log line.
    let addr = common::fleet_base(66).to_string();
    let out = common::mrocs(&[
        "sim",
        "--addr",
        &addr,
        "--truth",
        "/nonexistent/truth.csv",
        "--seconds",
        "1",
    ]);
    let err = common::one_line_error(&out);
    assert!(
        err.contains("ground truth log /nonexistent/truth.csv"),
        "{err}"
    );
}

#[test]
fn ctrl_c_lands_the_drones_and_keeps_the_report() {
    let _turn = FLYING.lock().unwrap_or_else(|p| p.into_inner());
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};

    let out_dir = common::scratch("demo-int", "reports");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mrocs"))
        .args(["demo", "--pattern", "circle", "--json", "--addr"])
        .arg(common::fleet_base(64).to_string())
        .arg("--out")
        .arg(&out_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let mut lines = stderr.lines();
    for line in lines.by_ref() {
        if line.unwrap().contains("forager Dancing(1)") {
            break;
        }
    }
    let sent = Command::new("kill")
        .args(["-s", "INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let rest: Vec<String> = lines.map(Result::unwrap).collect();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1), "{rest:?}");
    let last = rest.last().unwrap();
    assert!(last.contains("interrupted; the drones landed"), "{rest:?}");
    let mut stdout = String::new();
    std::io::Read::read_to_string(&mut child.stdout.take().unwrap(), &mut stdout).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["state"], "interrupted");
    let report = PathBuf::from(summary["report"].as_str().unwrap());
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(on_disk["rounds"][0]["forager_phase"], "Landed");
    assert_eq!(on_disk["rounds"][0]["follower_phase"], "Landed");
    assert!(report.join("round-1-circle/follower.mp4").is_file());
}
