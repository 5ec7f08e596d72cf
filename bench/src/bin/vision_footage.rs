//! Per-frame throughput of both recognisers on real-like footage, one thread, for
//! `bench/vision-vs-opencv.sh`: every file is decoded into memory first (so only
//! the recogniser is timed), then each pipeline runs over all of its frames, best
//! of 3. Prints one JSON line per pipeline with the frames per second over all
//! files together.
//!
//! - `robust`: the default method whole, from the decoder's luma plane:
//!   stabilisation, warp, background model, filter, blobs, tracking, paths and
//!   the classifier;
//! - `robust-half`: the same with its background model and masks at half the
//!   frame's size each way (`RobustConfig::detect_scale` 2; not the default);
//! - `paper`: the paper's Algorithm 1 on RGB frames (MATLAB-compatible GMM, 7×7
//!   majority, OR fusion, fill, Extent).
//!
//!   cargo run --release -p mrocs-bench --bin vision_footage -- [--only robust|robust-half|paper] FILE.mp4...

use mrocs_bench::{Footage, best_of_3, decode_video};
use vision::{CameraPose, Method, Recognizer};

/// The pipelines timed, by name.
const PIPELINES: [&str; 3] = ["robust", "robust-half", "paper"];

fn main() {
    let mut paths: Vec<String> = std::env::args().skip(1).collect();
    // `--only NAME`: one pipeline, for profiling it alone.
    let only = match paths.iter().position(|a| a == "--only") {
        Some(at) if at + 1 < paths.len() => {
            let name = paths.remove(at + 1);
            paths.remove(at);
            Some(name)
        }
        _ => None,
    };
    assert!(
        !paths.is_empty(),
        "usage: vision_footage [--only robust|robust-half|paper] FILE..."
    );
    let footage: Vec<Footage> = paths.iter().map(|p| decode_video(p, true)).collect();
    let frames: usize = footage.iter().map(|f| f.luma.len()).sum();
    for name in PIPELINES
        .into_iter()
        .filter(|name| only.as_deref().is_none_or(|o| o == *name))
    {
        let seconds = best_of_3(|| {
            for f in &footage {
                let mut r = match name {
                    "paper" => Recognizer::new(Method::Paper),
                    "robust-half" => Recognizer::new(Method::Robust).at_detect_scale(2),
                    _ => Recognizer::new(Method::Robust),
                };
                if name == "paper" {
                    f.rgb.iter().for_each(|c| r.push(c));
                } else {
                    f.luma
                        .iter()
                        .for_each(|g| r.push_luma(g, CameraPose::default()));
                }
                std::hint::black_box(r.outcome());
            }
        });
        println!(
            "{{\"impl\": \"mrocs\", \"pipeline\": \"{name}\", \"files\": {}, \"frames\": {frames}, \"fps\": {:.1}}}",
            paths.len(),
            frames as f64 / seconds
        );
    }
}
