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
    let path = scratch(name);
    let config = EncoderConfig {
        width: 320,
        height: 180,
        ..EncoderConfig::default()
    };
    let mut encoder = VideoEncoder::new(config).unwrap();
    let mut bytes = Vec::new();
    let mut t = 0;
    render_dance(&DanceSpec::simulation_like(dance, 21), 320, 180, |frame| {
        for f in encoder.encode(frame, t, false).unwrap() {
            f.encode(&mut bytes);
        }
        t += 33;
    });
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn both_methods_recognise_a_rendered_flight() {
    let video = pave_video(Dance::Circle, "circle.pave");
    let debug = scratch("debug");
    let v = json(&mrocs(&[
        "recognize",
        video.to_str().unwrap(),
        "--json",
        "--debug-dir",
        debug.to_str().unwrap(),
    ]));
    assert_eq!(v["pattern"], "circle", "{v}");
    assert_eq!(v["method"], "robust");
    assert!(v["confidence"].as_f64().unwrap() >= 0.5);
    assert!(v["features"]["extent"].as_f64().unwrap() > 0.6);
    assert!(v["features"]["trajectory"]["ellipse_residual"].is_number());
    assert!(v["frames"].as_u64().unwrap() > 200);
    assert!(v["timing"]["fps"].as_f64().unwrap() > 0.0);
    for png in ["fused.png", "filled.png", "track.png"] {
        let img = image::open(debug.join(png)).unwrap();
        assert_eq!((img.width(), img.height()), (320, 180), "{png}");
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
    ] {
        one_line_error(&mrocs(&args));
    }
}

#[test]
fn eval_writes_its_tables_and_figures() {
    let out_dir = scratch("eval");
    let out = mrocs(&[
        "eval",
        "--per-class",
        "1",
        "--size",
        "160x90",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "simulation-like",
        "real-like",
        "paper sensitivity",
        "| circle |",
    ] {
        assert!(text.contains(needle), "{needle} missing from:\n{text}");
    }
    let trials: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("trials.json")).unwrap())
            .unwrap();
    assert_eq!(
        trials.as_array().unwrap().len(),
        8,
        "4 classes × 2 conditions × 1"
    );
    for f in [
        "results.md",
        "extent.png",
        "confusion-paper-real-like.png",
        "confusion-robust-simulation-like.png",
    ] {
        assert!(Path::new(&out_dir.join(f)).exists(), "{f}");
    }
}
