//! `mrocs demo`, the README's first command, end to end: the forager dances each
//! pattern against the embedded simulator, the follower decodes every message from
//! video alone, and the report holds every round.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::PathBuf;

#[test]
fn the_demo_recognises_all_three_patterns() {
    let out_dir = common::scratch("demo", "reports");
    let out = common::mrocs(&["demo", "--json", "--out", out_dir.to_str().unwrap()]);
    let summary = common::json(&out);
    let rounds = summary["rounds"].as_array().unwrap();
    let sent: Vec<_> = rounds.iter().map(|r| r["sent"].clone()).collect();
    assert_eq!(sent, ["triangle", "circle", "rectangle"]);
    for r in rounds {
        assert_eq!(r["recognized"], r["sent"], "{r}");
        assert_eq!(r["message"], r["message_sent"], "{r}");
        assert!(r["confidence"].as_f64().unwrap() >= 0.55, "{r}");
        let mp4 = PathBuf::from(r["recording"].as_str().unwrap());
        assert!(std::fs::metadata(&mp4).unwrap().len() > 10_000, "{mp4:?}");
        assert!(mp4.with_file_name("track.png").is_file());
    }
    assert_eq!(summary["recognized"], 3);
    assert_eq!(summary["state"], "complete");
    let report = PathBuf::from(summary["report"].as_str().unwrap());
    assert!(report.starts_with(&out_dir));
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(on_disk["state"], "complete");
    assert_eq!(on_disk["rounds"].as_array().unwrap().len(), 3);
    // Progress went to stderr as it happened.
    let progress = String::from_utf8_lossy(&out.stderr);
    assert!(
        progress.contains("round 3/3 (rectangle): forager Dancing(1)"),
        "{progress}"
    );
}

#[test]
fn the_demo_refuses_a_non_loopback_address() {
    let out = common::mrocs(&["demo", "--addr", "10.0.0.2"]);
    let err = common::one_line_error(&out);
    assert!(err.contains("loopback"), "{err}");
}
