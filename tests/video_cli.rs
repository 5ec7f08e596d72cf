//! `mrocs video decode` end to end on the real capture and on bad input.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use common::{fixture, mrocs, one_line_error};

fn scratch(name: &str) -> PathBuf {
    common::scratch("video-cli", name)
}

/// `mrocs video decode INPUT --out OUT --json`, which must succeed.
fn decode_json(input: &Path, out_dir: &Path) -> serde_json::Value {
    let out = mrocs(&[
        "video",
        "decode",
        input.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn pave_capture_decodes_to_five_frames() {
    let out_dir = scratch("pave");
    let v = decode_json(&fixture("pave-68.bin"), &out_dir);
    assert_eq!(v["frames_decoded"], 5);
    assert_eq!(v["width"], 640);
    assert_eq!(v["height"], 360);
    assert_eq!(v["skipped_before_keyframe"], 0);
    assert_eq!(v["first_frame_number"], 245401);
    assert_eq!(v["last_frame_number"], 245405);
    let mut pngs: Vec<_> = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    pngs.sort();
    assert_eq!(
        pngs,
        [
            "frame-000001.png",
            "frame-000002.png",
            "frame-000003.png",
            "frame-000004.png",
            "frame-000005.png"
        ]
    );
    let img = image::open(out_dir.join("frame-000001.png")).unwrap();
    assert_eq!((img.width(), img.height()), (640, 360));
}

#[test]
fn a_capture_starting_on_p_frames_skips_to_the_keyframe() {
    // Frames 2..5 first (P-frames), then the whole capture: the decoder starts at
    // the IDR.
    let capture = std::fs::read(fixture("pave-68.bin")).unwrap();
    let first_len = 68 + 10180;
    let mut shuffled = capture[first_len..].to_vec();
    shuffled.extend_from_slice(&capture);
    let dir = scratch("shuffled");
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("p-first.pave");
    std::fs::write(&input, &shuffled).unwrap();
    let v = decode_json(&input, &dir.join("frames"));
    assert_eq!(v["skipped_before_keyframe"], 4);
    assert_eq!(v["frames_decoded"], 5);
    assert_eq!(v["first_frame_number"], 245401);
}

#[test]
fn bad_input_is_refused_in_one_line() {
    let dir = scratch("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.bin");
    std::fs::write(&junk, b"this is not a video at all").unwrap();
    for input in [
        junk.to_str().unwrap(),
        "/nonexistent/video.mp4",
        fixture("navdata-2012.bin").to_str().unwrap(),
    ] {
        let out = mrocs(&[
            "video",
            "decode",
            input,
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        one_line_error(&out);
    }
}
