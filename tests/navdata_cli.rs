//! `mrocs navdata decode` end to end: the real binary on real and broken captures.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use common::{fixture, mrocs, one_line_error};

fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let path = common::scratch("navdata-cli", name);
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn json_output_has_the_documented_fields() {
    let path = fixture("navdata-2012.bin");
    let out = mrocs(&["navdata", "decode", path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["state"], 0x4f80_00d0u32);
    assert_eq!(v["sequence"], 300711);
    assert_eq!(v["vision_defined"], 1);
    assert_eq!(v["checksum_ok"], true);
    assert_eq!(v["control_state"], "LANDED");
    let bits: Vec<&str> = v["state_bits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_str().unwrap())
        .collect();
    assert!(bits.contains(&"COMMAND"));
    assert!(!bits.contains(&"FLY"));
    let o = &v["options"];
    assert_eq!(o["demo"]["ctrl_state"], 131072);
    assert_eq!(o["demo"]["vbat_flying_percentage"], 50);
    assert_eq!(o["demo"]["theta"], 2974.0);
    assert_eq!(o["raw_measures"]["vbat_raw"], 11686);
    assert_eq!(o["magneto"]["mx"], 30);
    assert_eq!(o["kalman_pressure"]["bool_effet_sol"], 1);
    assert_eq!(o["vision_detect"]["type"].as_array().unwrap().len(), 4);
    assert!(o["zimmu_3000"].is_object());
    assert!(o.get("gps").is_none());
    assert_eq!(o.as_object().unwrap().len(), 28);
}

#[test]
fn gps_and_unknown_tags_are_reported() {
    use ardrone::proto::navdata::{Gps, Navdata, UnknownOption};
    let mut nav = Navdata::decode(include_bytes!("fixtures/navdata-2012.bin")).unwrap();
    nav.options.zimmu_3000 = None;
    nav.options.gps = Some(Gps {
        latitude: 52.5,
        longitude: 13.4,
        nb_satellites: 9,
        ..Gps::default()
    });
    nav.options.unknown.push(UnknownOption {
        tag: 28,
        data: vec![0; 12],
    });
    let path = scratch("gps.bin", &nav.to_bytes());
    let out = mrocs(&["navdata", "decode", path.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["options"]["gps"]["latitude"], 52.5);
    assert_eq!(v["options"]["gps"]["nb_satellites"], 9);
    assert_eq!(
        v["options"]["unknown"],
        serde_json::json!([{"tag": 28, "size": 16}])
    );
}

#[test]
fn human_output_summarises() {
    let path = fixture("navdata-2012.bin");
    let out = mrocs(&["navdata", "decode", path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("sequence 300711"), "{text}");
    assert!(text.contains("LANDED"));
    assert!(text.contains("50 %"));
}

fn assert_refused(path: &Path, needle: &str) {
    let out = mrocs(&["navdata", "decode", path.to_str().unwrap(), "--json"]);
    assert!(out.stdout.is_empty(), "nothing on stdout for bad input");
    let err = one_line_error(&out);
    assert!(err.contains(needle), "{err:?} should mention {needle:?}");
}

#[test]
fn bad_input_exits_non_zero_with_one_line() {
    let capture = include_bytes!("fixtures/navdata-2012.bin");
    let mut bumped = capture.to_vec();
    bumped[20] += 1;
    assert_refused(
        &scratch("bumped.bin", &bumped),
        "checksum mismatch: computed 36359, packet says 36358",
    );
    assert_refused(&scratch("cut.bin", &capture[..900]), "truncated");
    assert_refused(&fixture("pave-68.bin"), "not navdata");
    assert_refused(&scratch("tiny.bin", &[1, 2, 3, 4]), "truncated");
    assert_refused(Path::new("/nonexistent/navdata.bin"), "cannot read");
}

#[test]
fn an_endless_input_is_refused_at_a_datagram_s_size() {
    assert_refused(Path::new("/dev/zero"), "larger than 65535 bytes");
}

#[test]
fn a_reader_that_went_away_is_no_error() {
    // `mrocs navdata decode FILE | true`: stdout closed before the line is out.
    let path = fixture("navdata-2012.bin");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mrocs"))
        .args(["navdata", "decode", path.to_str().unwrap(), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
}
