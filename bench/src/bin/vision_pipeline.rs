//! Per-frame foreground pipeline throughput at 640×360 on one thread, for
//! `bench/vision-vs-opencv.sh`: the same workload as the OpenCV baseline in
//! `shared/docs/vision-notes.md` §3 (300 frames of a static texture with N(0, 4)
//! noise and a dark disk, r = 6 px, flying one circle; no disk in the first 30),
//! frames generated in memory first. Prints one JSON line per pipeline, best of 3.
//!
//! - `mog2+majority7+or`: the robust method's model (MOG2-style, grey), the 7×7
//!   majority, and OR fusion: the OpenCV pipeline's counterpart;
//! - `gmm+majority7+or`: the paper's MATLAB-compatible GMM on RGB, same filter.

use std::time::Instant;

use image::{GrayImage, RgbImage};
use vision::Mask;
use vision::background::gmm::{GmmConfig, GmmDetector};
use vision::background::mog2::{Mog2, Mog2Config};
use vision::filter::MajorityFilter;

const W: u32 = 640;
const H: u32 = 360;
const FRAMES: usize = 300;

fn frames() -> Vec<RgbImage> {
    let mut rng = vision::rng::Rng::new(0x1234_5678_9ABC_DEF1);
    let mut noise = move || rng.gaussian(4.0);
    let texture = |x: u32, y: u32| {
        90.0 + 60.0 * (((x / 16) ^ (y / 16)) & 1) as f64
            + 20.0 * ((x as f64 * 0.05).sin() * (y as f64 * 0.07).cos())
    };
    (0..FRAMES)
        .map(|t| {
            let angle = (t as f64 - 30.0) / (FRAMES - 30) as f64 * std::f64::consts::TAU;
            let disk =
                (t >= 30).then(|| [320.0 + 120.0 * angle.cos(), 180.0 + 120.0 * angle.sin()]);
            RgbImage::from_fn(W, H, |x, y| {
                let inside =
                    disk.is_some_and(|d| (f64::from(x) - d[0]).hypot(f64::from(y) - d[1]) <= 6.0);
                let v = if inside {
                    20.0
                } else {
                    texture(x, y) + noise()
                };
                let v = v.clamp(0.0, 255.0) as u8;
                image::Rgb([v, v, v])
            })
        })
        .collect()
}

fn best_of_3(mut run: impl FnMut() -> usize) -> (f64, usize) {
    let mut best = f64::INFINITY;
    let mut fused = 0;
    for _ in 0..3 {
        let start = Instant::now();
        fused = run();
        best = best.min(start.elapsed().as_secs_f64());
    }
    (FRAMES as f64 / best, fused)
}

fn main() {
    let rgb = frames();
    let gray: Vec<GrayImage> = rgb
        .iter()
        .map(|f| {
            let mut g = GrayImage::new(W, H);
            vision::background::mog2::to_gray(f, &mut g);
            g
        })
        .collect();
    let (fps, fused) = best_of_3(|| {
        // OpenCV's MOG2 settings in the baseline: history 500, varThreshold 16, no
        // shadows; our extras (exposure compensation, shake tolerance) stay on.
        let mut model = Mog2::new(
            W as usize,
            H as usize,
            Mog2Config {
                warm_up: 30,
                ..Mog2Config::default()
            },
        );
        let mut filter = MajorityFilter::new();
        let (mut raw, mut filtered, mut fused) = (
            Mask::new(640, 360),
            Mask::new(640, 360),
            Mask::new(640, 360),
        );
        for g in &gray {
            model.apply(g, &[], &mut raw);
            filter.apply(&raw, &mut filtered);
            fused.or_assign(&filtered);
        }
        fused.count()
    });
    println!(
        r#"{{"impl":"mrocs","pipeline":"mog2+majority7+or","fps":{fps:.1},"fused_pixels":{fused}}}"#
    );
    let (fps, fused) = best_of_3(|| {
        let mut model = GmmDetector::new(W as usize, H as usize, GmmConfig::default());
        let mut filter = MajorityFilter::new();
        let (mut raw, mut filtered, mut fused) = (
            Mask::new(640, 360),
            Mask::new(640, 360),
            Mask::new(640, 360),
        );
        for f in &rgb {
            model.apply(f, &mut raw);
            filter.apply(&raw, &mut filtered);
            fused.or_assign(&filtered);
        }
        fused.count()
    });
    println!(
        r#"{{"impl":"mrocs","pipeline":"gmm+majority7+or","fps":{fps:.1},"fused_pixels":{fused}}}"#
    );
}
