//! `mrocs recognize` and `mrocs eval` end to end, on videos rendered and encoded by
//! the simulator.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use common::{json, mrocs, one_line_error};

use sim::dance::{Dance, DanceSpec, render_dance};
use sim::encoder::{EncoderConfig, VideoEncoder};

fn scratch(name: &str) -> PathBuf {
    common::scratch("recognize-cli", name)
}

/// A dance rendered at 320×180, encoded as the drone's H.264 and framed as PaVE.
fn pave_video(dance: Dance, name: &str) -> PathBuf {
    pave_video_of(&DanceSpec::simulation_like(dance, 21), name)
}

fn pave_video_of(spec: &DanceSpec, name: &str) -> PathBuf {
    let path = scratch(name);
    let config = EncoderConfig {
        width: 320,
        height: 180,
        ..EncoderConfig::default()
    };
    let mut encoder = VideoEncoder::new(config).unwrap();
    let mut bytes = Vec::new();
    let mut t = 0;
    render_dance(spec, 320, 180, |frame| {
        for f in encoder.encode(frame, t, false).unwrap() {
            f.encode(&mut bytes);
        }
        t += 33;
    });
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn a_waggle_dance_is_read_as_its_place() {
    let spec = DanceSpec {
        waggle: Some(mission::waggle::Message {
            bearing_deg: 120.0,
            distance_m: 7.0,
        }),
        ..DanceSpec::simulation_like(Dance::Waggle, 21)
    };
    let video = pave_video_of(&spec, "waggle.pave");
    let v = json(&mrocs(&["recognize", video.to_str().unwrap(), "--json"]));
    assert_eq!(v["pattern"], "waggle", "{v}");
    let w = &v["waggle"];
    let bearing = w["bearing_deg"].as_f64().unwrap();
    // One dance, a quarter-size picture (swings of about 8 px): the simulation
    // condition's spread is 2.6° at full size (docs/vision.md), so 5° is two of
    // them. This dance read 124° after the renderer's noise was drawn anew.
    assert!((bearing - 120.0).abs() < 5.0, "{w}");
    let protocol = mission::waggle::Protocol::default();
    let distance = protocol.distance_for(w["run_seconds"].as_f64().unwrap());
    assert!((distance - 7.0).abs() < 0.7, "{w}");
    assert!(w["runs_seen"].as_u64().unwrap() >= 3, "{w}");
    let line = common::stdout(&mrocs(&["recognize", video.to_str().unwrap()]));
    assert!(line.contains("waggle") && line.contains("m away"), "{line}");
    // The same frames in a file that plays them at 25 per second: the dance
    // is timed by the file's clock, so it lasts 30/25 as long.
    let slow = scratch("waggle-25fps.mp4");
    let mut writer = ardrone::video::writer::VideoWriter::create(
        &slow,
        ardrone::video::writer::Codec::H264 { bitrate: 800_000 },
        (320, 180),
        25,
    )
    .unwrap();
    render_dance(&spec, 320, 180, |frame| writer.write(frame).unwrap());
    writer.finish().unwrap();
    let v = json(&mrocs(&["recognize", slow.to_str().unwrap(), "--json"]));
    let period = |w: &serde_json::Value| w["run_seconds"].as_f64().unwrap() + protocol.loop_seconds;
    let stretched = period(&v["waggle"]) / period(w);
    assert!((stretched - 1.2).abs() < 0.05, "{}", v["waggle"]);
}

/// `mrocs recognize VIDEO --json --debug-dir DEBUG` with `more` arguments: its
/// verdict, and the size of a debug image by name.
fn recognise_with_debug(
    video: &Path,
    debug: &Path,
    more: &[&str],
) -> (serde_json::Value, impl Fn(&str) -> (u32, u32)) {
    let mut args = vec![
        "recognize",
        video.to_str().unwrap(),
        "--json",
        "--debug-dir",
        debug.to_str().unwrap(),
    ];
    args.extend_from_slice(more);
    let v = json(&mrocs(&args));
    let debug = debug.to_owned();
    let size = move |png: &str| {
        let img = image::open(debug.join(png)).unwrap();
        (img.width(), img.height())
    };
    (v, size)
}

#[test]
fn both_methods_recognise_a_rendered_flight() {
    let video = pave_video(Dance::Circle, "circle.pave");
    let debug = scratch("debug");
    let (v, size) = recognise_with_debug(&video, &debug, &[]);
    assert_eq!(v["pattern"], "circle", "{v}");
    assert_eq!(v["method"], "robust");
    assert!(v["confidence"].as_f64().unwrap() >= 0.5);
    assert!(v["features"]["extent"].as_f64().unwrap() > 0.6);
    assert!(v["features"]["trajectory"]["ellipse_residual"].is_number());
    assert!(v["frames"].as_u64().unwrap() > 200);
    assert!(v["timing"]["fps"].as_f64().unwrap() > 0.0);
    for png in ["fused.png", "filled.png", "track.png"] {
        assert_eq!(size(png), (320, 180), "{png}");
    }
    let v = json(&mrocs(&[
        "recognize",
        video.to_str().unwrap(),
        "--method",
        "paper",
        "--json",
    ]));
    assert_eq!(v["pattern"], "circle", "{v}");
    assert_eq!(v["method"], "paper");
    // Judged as a follower looking elsewhere would: that dance is not its forager's.
    let v = json(&mrocs(&[
        "recognize",
        video.to_str().unwrap(),
        "--expect-at",
        "0.02,0.02",
        "--json",
    ]));
    assert_eq!(v["pattern"], "none", "{v}");
    assert_eq!(v["reason"], "away from the expected place", "{v}");
}

#[test]
fn a_reduced_detection_scale_reads_the_flight_in_the_frames_pixels() {
    let video = pave_video(Dance::Triangle, "triangle.pave");
    let half = ["--detect-scale", "2"];
    let debug = scratch("debug-half");
    let (v, size) = recognise_with_debug(&video, &debug, &half);
    assert_eq!(v["pattern"], "triangle", "{v}");
    assert_eq!(
        size("fused.png"),
        (160, 90),
        "the mask at the detection scale"
    );
    assert_eq!(
        size("track.png"),
        (320, 180),
        "the track in the frame's pixels"
    );
}

#[test]
fn human_output_and_none() {
    let video = pave_video(Dance::Hover, "hover.pave");
    let out = mrocs(&["recognize", video.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains(": none (robust method"), "{text}");
}

#[test]
fn bad_input_is_refused_in_one_line() {
    let junk = scratch("junk.bin");
    std::fs::write(&junk, b"not a video").unwrap();
    for args in [
        vec!["recognize", junk.to_str().unwrap()],
        vec!["recognize", "/nonexistent.mp4"],
        vec!["recognize", junk.to_str().unwrap(), "--method", "magic"],
        vec!["recognize", junk.to_str().unwrap(), "--detect-scale", "3"],
    ] {
        one_line_error(&mrocs(&args));
    }
}

#[test]
fn eval_writes_its_tables_and_figures() {
    let out_dir = scratch("eval");
    let saved = scratch("eval-videos");
    let out = mrocs(&[
        "eval",
        "--per-class",
        "1",
        "--waggles",
        "1",
        "--size",
        "160x90",
        "--split",
        "dev",
        "--out",
        out_dir.to_str().unwrap(),
        "--save-videos",
        saved.to_str().unwrap(),
    ]);
    let text = common::stdout(&out);
    for needle in [
        "simulation-like",
        "real-like",
        "field",
        "paper sensitivity",
        "| circle |",
        "| waggle |",
        "Waggle dances:",
        "expected calibration error",
    ] {
        assert!(text.contains(needle), "{needle} missing from:\n{text}");
    }
    let trials = trials_of(&out_dir);
    assert_eq!(trials.len(), 15, "5 classes × 3 conditions × 1");
    let waggles: Vec<_> = trials.iter().filter(|t| t["actual"] == "waggle").collect();
    assert_eq!(waggles.len(), 3);
    assert!(
        waggles
            .iter()
            .all(|t| t["waggle"]["true_distance_m"].is_number()),
        "each waggle carries its message"
    );
    for f in [
        "results.md",
        "extent.png",
        "confusion-paper-real-like.png",
        "confusion-robust-simulation-like.png",
        "confusion-robust-field.png",
    ] {
        assert!(Path::new(&out_dir.join(f)).exists(), "{f}");
    }

    // The saved field videos replay through `--videos` with the same labels and
    // the same verdicts: a folder of footage is evaluated exactly like a condition
    // (with both methods, as it was: one method alone reads the decoder's luma
    // plane rather than grey from its RGB, and a borderline verdict can differ).
    let replay_dir = scratch("eval-replay");
    let out = mrocs(&[
        "eval",
        "--videos",
        saved.to_str().unwrap(),
        "--out",
        replay_dir.to_str().unwrap(),
    ]);
    common::stdout(&out);
    let key = |t: &serde_json::Value| {
        let file = t["file"].as_str().unwrap_or_default();
        let name = Path::new(file).file_name().unwrap().to_string_lossy();
        (
            name.into_owned(),
            t["actual"].clone(),
            t["robust"]["pattern"].clone(),
        )
    };
    let mut original: Vec<_> = trials
        .iter()
        .filter(|t| t["file"].is_string())
        .map(key)
        .collect();
    let mut again: Vec<_> = trials_of(&replay_dir).iter().map(key).collect();
    assert!(original.len() >= 4, "the field sequences are saved");
    original.sort_by(|a, b| a.0.cmp(&b.0));
    again.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(original, again);
}

#[test]
fn eval_refuses_a_manifest_that_points_outside_its_folder() {
    let dir = scratch("hostile-manifest");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("manifest.json"),
        r#"{"name":"x","videos":[{"file":"../../etc/passwd","truth":"circle"}]}"#,
    )
    .unwrap();
    one_line_error(&mrocs(&["eval", "--videos", dir.to_str().unwrap()]));
}

#[test]
fn eval_says_before_it_starts_that_a_condition_has_no_videos_to_save() {
    let dir = scratch("no-videos");
    let err = one_line_error(&mrocs(&[
        "eval",
        "--condition",
        "simulation-like",
        "--save-videos",
        dir.to_str().unwrap(),
    ]));
    assert!(err.contains("only --condition field"), "{err}");
    assert!(!dir.exists(), "nothing written");
}

fn trials_of(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("trials.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_array().unwrap().clone()
}
