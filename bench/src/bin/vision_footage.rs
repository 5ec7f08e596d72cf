//! Per-frame throughput of both recognisers on real-like footage, one thread, for
//! `bench/vision-vs-opencv.sh`: every file is decoded into memory first (so only
//! the recogniser is timed), then each pipeline runs over all of its frames, best
//! of 3. Prints one JSON line per pipeline with the frames per second over all
//! files together.
//!
//! - `robust`: the default method whole, from the decoder's luma plane:
//!   stabilisation, warp, background model, filter, blobs, tracking, paths and
//!   the classifier;
//! - `paper`: the paper's Algorithm 1 on RGB frames (MATLAB-compatible GMM, 7×7
//!   majority, OR fusion, fill, Extent).
//!
//!   cargo run --release -p mrocs-bench --bin vision_footage -- FILE.mp4...

use std::time::Instant;

use ffmpeg_next as ffmpeg;
use image::{GrayImage, RgbImage};
use vision::{Method, Recognizer};

/// One file's frames, as the two methods take them.
struct Footage {
    luma: Vec<GrayImage>,
    rgb: Vec<RgbImage>,
}

fn decode(path: &str) -> Footage {
    ardrone::video::h264::init_ffmpeg().expect("ffmpeg");
    let mut input = ffmpeg::format::input(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let stream = input
        .streams()
        .best(ffmpeg::media::Type::Video)
        .expect("a video stream");
    let index = stream.index();
    let context =
        ffmpeg::codec::context::Context::from_parameters(stream.parameters()).expect("codec");
    let mut decoder = context.decoder().video().expect("decoder");
    let mut footage = Footage {
        luma: Vec::new(),
        rgb: Vec::new(),
    };
    let mut frame = ffmpeg::frame::Video::empty();
    let mut scaler: Option<ffmpeg::software::scaling::Context> = None;
    let mut take = |decoder: &mut ffmpeg::decoder::Video, footage: &mut Footage| {
        while decoder.receive_frame(&mut frame).is_ok() {
            let (w, h) = (frame.width(), frame.height());
            let stride = frame.stride(0);
            let data = frame.data(0);
            footage.luma.push(GrayImage::from_fn(w, h, |x, y| {
                image::Luma([data[y as usize * stride + x as usize]])
            }));
            let scaler = scaler.get_or_insert_with(|| {
                ffmpeg::software::scaling::Context::get(
                    frame.format(),
                    w,
                    h,
                    ffmpeg::format::Pixel::RGB24,
                    w,
                    h,
                    ffmpeg::software::scaling::Flags::BILINEAR,
                )
                .expect("scaler")
            });
            let mut rgb = ffmpeg::frame::Video::empty();
            scaler.run(&frame, &mut rgb).expect("scaling");
            let stride = rgb.stride(0);
            let data = rgb.data(0);
            footage.rgb.push(RgbImage::from_fn(w, h, |x, y| {
                let i = y as usize * stride + 3 * x as usize;
                image::Rgb([data[i], data[i + 1], data[i + 2]])
            }));
        }
    };
    for (s, packet) in input.packets() {
        if s.index() == index && decoder.send_packet(&packet).is_ok() {
            take(&mut decoder, &mut footage);
        }
    }
    let _ = decoder.send_eof();
    take(&mut decoder, &mut footage);
    footage
}

fn best_of_3(mut run: impl FnMut()) -> f64 {
    (0..3)
        .map(|_| {
            let start = Instant::now();
            run();
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    assert!(!paths.is_empty(), "usage: vision_footage FILE...");
    let footage: Vec<Footage> = paths.iter().map(|p| decode(p)).collect();
    let frames: usize = footage.iter().map(|f| f.luma.len()).sum();
    for method in [Method::Robust, Method::Paper] {
        let seconds = best_of_3(|| {
            for f in &footage {
                let mut r = Recognizer::new(method);
                match method {
                    Method::Robust => f.luma.iter().for_each(|g| r.push_luma(g, None)),
                    Method::Paper => f.rgb.iter().for_each(|c| r.push(c)),
                }
                std::hint::black_box(r.outcome());
            }
        });
        println!(
            "{{\"impl\": \"mrocs\", \"pipeline\": \"{}\", \"files\": {}, \"frames\": {frames}, \"fps\": {:.1}}}",
            method.name(),
            paths.len(),
            frames as f64 / seconds
        );
    }
}
