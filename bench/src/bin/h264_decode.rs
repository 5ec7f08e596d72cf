//! H.264 decoding throughput of `ardrone::video::H264Decoder` (decode and RGB
//! conversion, as the driver delivers frames) on a raw Annex-B stream, for
//! `bench/h264-vs-ffmpeg.sh`. Packets are demuxed into memory first, so only
//! decoding is timed. Prints one JSON line: the best of 3 passes.
//!
//!   h264_decode FILE.h264

use std::time::Instant;

use ardrone::video::H264Decoder;
use ffmpeg_next as ffmpeg;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: h264_decode FILE.h264")?;
    ardrone::video::h264::init_ffmpeg()?;
    let mut input = ffmpeg::format::input(&path)?;
    let index = input
        .streams()
        .best(ffmpeg::media::Type::Video)
        .ok_or("no video stream")?
        .index();
    let packets: Vec<Vec<u8>> = input
        .packets()
        .filter(|(s, _)| s.index() == index)
        .filter_map(|(_, p)| p.data().map(<[u8]>::to_vec))
        .collect();
    let mut best = f64::INFINITY;
    let mut frames = 0;
    let mut size = (0, 0);
    for _ in 0..3 {
        let mut decoder = H264Decoder::new()?;
        let start = Instant::now();
        frames = 0;
        for (i, p) in packets.iter().enumerate() {
            for f in decoder.decode(p, i as u32, 0) {
                size = f.image.dimensions();
                frames += 1;
            }
        }
        frames += decoder.flush().len();
        best = best.min(start.elapsed().as_secs_f64());
    }
    println!(
        r#"{{"impl":"mrocs","frames":{frames},"width":{},"height":{},"seconds":{best:.4},"fps":{:.1}}}"#,
        size.0,
        size.1,
        frames as f64 / best
    );
    Ok(())
}
