//! Benchmark inputs and timing helpers shared by the criterion benches and the
//! side-by-side runners (which compare this project with a peer in one run).

use std::time::{Duration, Instant};

/// A full (all options, tags 0..=27) navdata packet from a real drone.
pub const NAVDATA_FULL: &[u8] = include_bytes!("../../tests/fixtures/navdata-2012.bin");
/// Five PaVE frames with 68-byte headers from a real drone.
pub const PAVE_68: &[u8] = include_bytes!("../../tests/fixtures/pave-68.bin");

/// Nanoseconds per call of `f`: the best of `rounds` rounds of about `round` each.
/// The best round is the least disturbed by the rest of the machine.
pub fn ns_per_call(rounds: usize, round: Duration, mut f: impl FnMut()) -> f64 {
    // Calibrate a batch that takes roughly a millisecond.
    let mut batch = 1u64;
    loop {
        let start = Instant::now();
        for _ in 0..batch {
            f();
        }
        if start.elapsed() >= Duration::from_millis(1) || batch >= 1 << 30 {
            break;
        }
        batch *= 2;
    }
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let start = Instant::now();
        let mut calls = 0u64;
        while start.elapsed() < round {
            for _ in 0..batch {
                f();
            }
            calls += batch;
        }
        best = best.min(start.elapsed().as_nanos() as f64 / calls as f64);
    }
    best
}

/// A video file's frames in memory, as the two recognisers take them: the
/// decoder's luma plane (the robust method) and RGB (the paper's).
#[derive(Debug)]
pub struct Footage {
    pub luma: Vec<image::GrayImage>,
    pub rgb: Vec<image::RgbImage>,
}

/// Decodes every frame of `path` (any container FFmpeg reads); `rgb` also
/// converts each to RGB.
pub fn decode_video(path: &str, rgb: bool) -> Footage {
    use ffmpeg_next as ffmpeg;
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
            footage.luma.push(image::GrayImage::from_fn(w, h, |x, y| {
                image::Luma([data[y as usize * stride + x as usize]])
            }));
            if !rgb {
                continue;
            }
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
            let mut converted = ffmpeg::frame::Video::empty();
            scaler.run(&frame, &mut converted).expect("scaling");
            let stride = converted.stride(0);
            let data = converted.data(0);
            footage.rgb.push(image::RgbImage::from_fn(w, h, |x, y| {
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

/// Seconds `run` takes, the best of three runs.
pub fn best_of_3(mut run: impl FnMut()) -> f64 {
    (0..3)
        .map(|_| {
            let start = Instant::now();
            run();
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The process's user + system CPU seconds so far (`/proc/PID/stat`), if it
/// is still there.
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command's closing parenthesis; utime and stime are the
    // 14th and 15th of the whole line.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // The kernel's USER_HZ, 100 on every Linux this runs on.
    Some(ticks / 100.0)
}

/// `x` to three decimals, for JSON that reads well.
pub fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
