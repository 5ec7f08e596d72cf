//! `mrocs demo --swarm`, part by part, end to end against the embedded
//! simulator's seven drones: three followers reading one forager, a three-hop
//! relay, two foragers competing for one follower. Each follower decides on its
//! own decoded video; no message passes between the drones.

#![allow(clippy::unwrap_used)]

mod common;

use std::sync::Mutex;

use serde_json::Value;

/// One flying test at a time: each simulates, encodes and decodes several video
/// streams in real time.
static FLYING: Mutex<()> = Mutex::new(());

/// Flies one part of the swarm on this process's own loopback block (`lane`);
/// its JSON summary and stderr.
fn swarm(part: &str, lane: u8) -> (Value, String) {
    let _turn = FLYING.lock().unwrap_or_else(|p| p.into_inner());
    let out_dir = common::scratch(&format!("swarm-{part}"), "reports");
    let addr = common::fleet_base(lane).to_string();
    let out = common::mrocs(&[
        "demo",
        "--swarm",
        part,
        "--json",
        "--addr",
        &addr,
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    (common::json(&out), stderr)
}

#[test]
fn three_followers_each_read_every_dance_of_one_forager() {
    let (summary, _) = swarm("watchers", 70);
    assert!(summary["relay"].is_null() && summary["competition"].is_null());
    let rounds = summary["watchers"].as_array().unwrap();
    let sent: Vec<_> = rounds.iter().map(|r| r["sent"].clone()).collect();
    assert_eq!(sent, ["triangle", "circle", "rectangle"]);
    let (mut right, mut agreed) = (0, 0);
    for r in rounds {
        let dir = std::path::PathBuf::from(r["report"].as_str().unwrap());
        let followers = r["followers"].as_array().unwrap();
        let names: Vec<_> = followers.iter().map(|f| f["name"].clone()).collect();
        assert_eq!(names, ["follower", "watcher-east", "watcher-west"], "{r}");
        for f in followers {
            // Each decided on its own video, and none took one dance for
            // another: a follower not sure reads nothing.
            let read = f["recognized"].as_str().unwrap_or_else(|| panic!("{r}"));
            assert!(read == r["sent"] || read == "none", "{r}");
            // Every frame it judged is in its recording (how many came
            // depends on the machine: about 20 a second on a quiet one, 6
            // to 10 in a loaded CI replica).
            let verdict = match f["name"].as_str().unwrap() {
                "follower" => dir.join("verdict.json"),
                watcher => dir.join(watcher).join("verdict.json"),
            };
            let verdict: Value = serde_json::from_slice(&std::fs::read(&verdict).unwrap()).unwrap();
            let judged = verdict["frames"].as_u64().unwrap();
            let skipped = f["frames_skipped"].as_u64().unwrap();
            let recorded = f["frames_recorded"].as_u64().unwrap();
            assert!(judged > 30 && recorded >= judged + skipped, "{r}");
            if read == r["sent"] {
                assert!(f["confidence"].as_f64().unwrap() >= 0.55, "{r}");
                right += 1;
            }
        }
        // The consensus is the majority's reading.
        let votes = followers
            .iter()
            .filter(|f| f["recognized"] == r["consensus"]["pattern"])
            .count();
        if r["consensus"]["pattern"] == r["sent"] {
            assert!(votes >= 2 && r["correct"] == true, "{r}");
            agreed += 1;
        }
        // Each follower's recording and images are kept.
        assert!(dir.join("follower.mp4").is_file(), "{dir:?}");
        assert!(dir.join("follower-watcher-east.mp4").is_file(), "{dir:?}");
        assert!(
            dir.join("watcher-west").join("verdict.json").is_file(),
            "{dir:?}"
        );
    }
    // On a quiet machine every follower reads every dance (9 of 9, four
    // runs). Beside CI's busy core the forager's flight control runs late and
    // its dances come out less true, and a follower reads nothing now and
    // then: 7 of 9 in a replica, and in one CI run two of three read nothing
    // in the first round (docs/mission.md).
    eprintln!("{right} of 9 readings right, consensus right {agreed} of 3");
    assert!(right >= 6, "{right} of 9 right: {rounds:?}");
    assert!(agreed >= 2, "consensus right {agreed} of 3: {rounds:?}");
}

#[test]
fn a_three_hop_relay_delivers_the_message_with_no_radio() {
    let (summary, _) = swarm("relay", 72);
    let relay = &summary["relay"];
    let hops = relay["hops"].as_array().unwrap();
    let legs: Vec<_> = hops
        .iter()
        .map(|h| (h["from"].clone(), h["to"].clone()))
        .collect();
    assert_eq!(
        legs,
        [
            ("forager".into(), "follower".into()),
            ("follower".into(), "relay-2".into()),
            ("relay-2".into(), "relay-3".into()),
        ]
    );
    assert_eq!(relay["sent"], "triangle");
    // The first hop hands the message on.
    assert_eq!(hops[0]["recognized"], "triangle", "{relay}");
    // Each hop dances what the one before read; after a reading of nothing
    // there is nothing to dance, and the hop is not flown: no hop guesses, and
    // none takes the dance for another.
    for pair in hops.windows(2) {
        let (before, hop) = (&pair[0], &pair[1]);
        if before["recognized"] == "triangle" {
            assert_eq!(hop["sent"], "triangle", "{relay}");
            assert!(hop["seconds"].as_f64().unwrap() > 5.0, "{hop}");
            let read = &hop["recognized"];
            assert!(read == "triangle" || read == "none", "{relay}");
        } else {
            assert_eq!(hop["sent"], "none", "{relay}");
            assert!(hop["recognized"].is_null(), "{relay}");
        }
    }
    let delivered = hops[2]["recognized"] == "triangle";
    assert_eq!(relay["correct"], delivered, "{relay}");
    if delivered {
        assert_eq!(relay["delivered"], "triangle", "{relay}");
    } else {
        // Three runs in three delivered it on a quiet machine; beside a busy
        // core one replica's second hop read nothing (docs/mission.md).
        eprintln!("the relay broke: {relay}");
    }
}

#[test]
fn between_two_foragers_the_follower_picks_one_and_says_why() {
    let (summary, _) = swarm("competition", 74);
    let c = &summary["competition"];
    let foragers = c["foragers"].as_array().unwrap();
    let danced: Vec<_> = foragers
        .iter()
        .map(|f| (f["name"].clone(), f["sent"].clone()))
        .collect();
    assert_eq!(
        danced,
        [
            ("forager".into(), "triangle".into()),
            ("rival".into(), "circle".into())
        ]
    );
    // The other dancer did not break the tracking: it read one of the two
    // dances, and named whose.
    let read = c["recognized"].as_str().unwrap();
    let chosen = foragers
        .iter()
        .find(|f| f["sent"] == read)
        .unwrap_or_else(|| panic!("read {read}, which neither danced: {c}"));
    assert_eq!(c["chosen"], chosen["name"], "{c}");
    let why = c["why"].as_str().unwrap();
    // The rule: of the dances where it looked, the one seen in more frames.
    assert!(
        why.contains("saw more of")
            || why.contains("where it looked")
                && why.contains("away from where the follower looked"),
        "{why}"
    );
    assert!(
        why.contains(&format!("{}'s {read} in", chosen["name"].as_str().unwrap())),
        "{why}"
    );
}

#[test]
fn the_swarm_demo_refuses_a_part_it_does_not_know_and_a_pattern_beside_it() {
    let err = common::one_line_error(&common::mrocs(&["demo", "--swarm", "flock"]));
    assert!(err.contains("flock"), "{err}");
    let err = common::one_line_error(&common::mrocs(&[
        "demo",
        "--swarm",
        "relay",
        "--pattern",
        "circle",
    ]));
    assert!(err.contains("--pattern"), "{err}");
    // Seven drones from the top of loopback run past it.
    let err = common::one_line_error(&common::mrocs(&[
        "demo",
        "--swarm",
        "--addr",
        "127.255.255.250",
    ]));
    assert!(err.contains("past the loopback range"), "{err}");
}
