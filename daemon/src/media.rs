//! Reading video files: a raw PaVE capture (recognised by its signature) goes through
//! the driver's PaVE framing and H.264 decoder; anything else through FFmpeg's
//! demuxers. Either way, frames are handed over one at a time, so memory stays flat,
//! as RGB pictures or (for a grey-level recogniser) their luma alone.

use std::path::Path;

use anyhow::{Context, bail};
use ardrone::proto::pave::{PaveDecoder, SIGNATURE};
use ardrone::video::h264::Converter;
use ardrone::video::{H264Decoder, VideoFrame};
use ffmpeg_next as ffmpeg;
use image::{GrayImage, RgbImage};

/// A picture format a decode pass can hand over.
pub trait Picture: Sized {
    fn dimensions(&self) -> (u32, u32);
    fn decode(d: &mut H264Decoder, payload: &[u8], number: u32, ts: u32) -> Vec<VideoFrame<Self>>;
    fn flush(d: &mut H264Decoder) -> Vec<VideoFrame<Self>>;
    fn convert(c: &mut Converter, frame: &ffmpeg::frame::Video) -> Result<Self, ffmpeg::Error>;
}

impl Picture for RgbImage {
    fn dimensions(&self) -> (u32, u32) {
        image::GenericImageView::dimensions(self)
    }
    fn decode(d: &mut H264Decoder, payload: &[u8], number: u32, ts: u32) -> Vec<VideoFrame<Self>> {
        d.decode(payload, number, ts)
    }
    fn flush(d: &mut H264Decoder) -> Vec<VideoFrame<Self>> {
        d.flush()
    }
    fn convert(c: &mut Converter, frame: &ffmpeg::frame::Video) -> Result<Self, ffmpeg::Error> {
        c.rgb(frame)
    }
}

impl Picture for GrayImage {
    fn dimensions(&self) -> (u32, u32) {
        image::GenericImageView::dimensions(self)
    }
    fn decode(d: &mut H264Decoder, payload: &[u8], number: u32, ts: u32) -> Vec<VideoFrame<Self>> {
        d.decode_luma(payload, number, ts)
    }
    fn flush(d: &mut H264Decoder) -> Vec<VideoFrame<Self>> {
        d.flush_luma()
    }
    fn convert(c: &mut Converter, frame: &ffmpeg::frame::Video) -> Result<Self, ffmpeg::Error> {
        c.luma(frame)
    }
}

/// What a decode pass saw.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecodeSummary {
    pub frames_decoded: u64,
    pub width: u32,
    pub height: u32,
    pub skipped_before_keyframe: u64,
    /// PaVE input only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_frame_number: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_frame_number: Option<u32>,
    /// `pave` or the FFmpeg demuxer's name.
    pub container: String,
    pub decode_errors: u64,
}

/// The frame rate `path` declares, frames per second: a PaVE capture's is the
/// drone's 30; a container's, its video stream's base rate (then its average,
/// which a short file's last frame skews).
/// A rate that is missing or absurd (outside 1 to 240) is taken as 30.
pub fn frame_rate(path: &Path) -> anyhow::Result<f64> {
    const DRONE: f64 = 30.0;
    if is_pave(path) {
        return Ok(DRONE);
    }
    ardrone::video::h264::init_ffmpeg()?;
    let input = ffmpeg::format::input(&path)
        .with_context(|| format!("{} is not a video FFmpeg can read", path.display()))?;
    let stream = input
        .streams()
        .best(ffmpeg::media::Type::Video)
        .with_context(|| format!("{} has no video stream", path.display()))?;
    let rate = [stream.rate(), stream.avg_frame_rate()]
        .into_iter()
        .map(f64::from)
        .find(|r| (1.0..=240.0).contains(r));
    Ok(rate.unwrap_or(DRONE))
}

fn is_pave(path: &Path) -> bool {
    let mut head = [0u8; 4];
    std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .map(|()| head == SIGNATURE)
        .unwrap_or(false)
}

/// Decodes every frame of `path`, calling `on_frame` with each in order (RGB or
/// luma, as `on_frame` takes).
pub fn decode_file<P: Picture>(
    path: &Path,
    mut on_frame: impl FnMut(&VideoFrame<P>) -> anyhow::Result<()>,
) -> anyhow::Result<DecodeSummary> {
    let mut summary = if is_pave(path) {
        decode_pave(path, &mut on_frame)?
    } else {
        decode_container(path, &mut on_frame)?
    };
    if summary.frames_decoded == 0 {
        bail!("{}: no video frame could be decoded", path.display());
    }
    summary.container.make_ascii_lowercase();
    Ok(summary)
}

fn note<P: Picture>(summary: &mut DecodeSummary, frame: &VideoFrame<P>) {
    summary.frames_decoded += 1;
    (summary.width, summary.height) = P::dimensions(&frame.image);
}

fn decode_pave<P: Picture>(
    path: &Path,
    on_frame: &mut impl FnMut(&VideoFrame<P>) -> anyhow::Result<()>,
) -> anyhow::Result<DecodeSummary> {
    use std::io::Read;
    let mut file =
        std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut pave = PaveDecoder::new();
    let mut decoder = H264Decoder::new()?;
    let mut summary = DecodeSummary {
        container: "pave".into(),
        ..DecodeSummary::default()
    };
    let mut started = false;
    let mut buf = vec![0u8; 256 * 1024];
    loop {
        let n = file
            .read(&mut buf)
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 {
            break;
        }
        pave.push(&buf[..n]);
        while let Some(f) = pave.next_frame() {
            if !started && !f.header.is_keyframe() {
                summary.skipped_before_keyframe += 1;
                continue;
            }
            started = true;
            summary
                .first_frame_number
                .get_or_insert(f.header.frame_number);
            summary.last_frame_number = Some(f.header.frame_number);
            for frame in P::decode(
                &mut decoder,
                &f.payload,
                f.header.frame_number,
                f.header.timestamp,
            ) {
                note(&mut summary, &frame);
                on_frame(&frame)?;
            }
        }
    }
    for frame in P::flush(&mut decoder) {
        note(&mut summary, &frame);
        on_frame(&frame)?;
    }
    summary.decode_errors = decoder.errors();
    Ok(summary)
}

fn decode_container<P: Picture>(
    path: &Path,
    on_frame: &mut impl FnMut(&VideoFrame<P>) -> anyhow::Result<()>,
) -> anyhow::Result<DecodeSummary> {
    ardrone::video::h264::init_ffmpeg()?;
    let mut input = ffmpeg::format::input(&path)
        .with_context(|| format!("{} is not a video FFmpeg can read", path.display()))?;
    let stream = input
        .streams()
        .best(ffmpeg::media::Type::Video)
        .with_context(|| format!("{} has no video stream", path.display()))?;
    let index = stream.index();
    let mut context = ffmpeg::codec::context::Context::from_parameters(stream.parameters())?;
    // A file has no latency to keep (unlike the live stream): a second decoding
    // thread lets the operating system spread decoding, stabilising and the rest
    // of the recogniser over both cores rather than queueing them on one.
    context.set_threading(ffmpeg::threading::Config {
        kind: ffmpeg::threading::Type::Frame,
        count: 2,
        safe: true,
    });
    let mut decoder = context.decoder().video()?;
    let mut summary = DecodeSummary {
        container: input.format().name().to_owned(),
        ..DecodeSummary::default()
    };
    let mut converter = Converter::default();
    let mut decoded = ffmpeg::frame::Video::empty();
    let mut number = 0u32;
    let mut emit =
        |decoder: &mut ffmpeg::decoder::Video, summary: &mut DecodeSummary| -> anyhow::Result<()> {
            while decoder.receive_frame(&mut decoded).is_ok() {
                let frame = VideoFrame {
                    number,
                    timestamp_ms: 0,
                    image: P::convert(&mut converter, &decoded)?,
                };
                number += 1;
                note(summary, &frame);
                on_frame(&frame)?;
            }
            Ok(())
        };
    for (s, packet) in input.packets() {
        if s.index() != index {
            continue;
        }
        if decoder.send_packet(&packet).is_err() {
            summary.decode_errors += 1;
            continue;
        }
        emit(&mut decoder, &mut summary)?;
    }
    let _ = decoder.send_eof();
    emit(&mut decoder, &mut summary)?;
    Ok(summary)
}

/// [`decode_file`] on a thread of its own, which also runs `prepare` on each frame
/// (the first stage of the work); at most `ahead` prepared frames wait for
/// `consume`, which runs on this thread. Decoding, preparing and consuming share
/// the machine's cores. If `consume` fails, decoding stops too.
pub fn decode_file_pipelined<P: Picture, T: Send>(
    path: &Path,
    ahead: usize,
    mut prepare: impl FnMut(&VideoFrame<P>) -> T + Send,
    mut consume: impl FnMut(T) -> anyhow::Result<()>,
) -> anyhow::Result<DecodeSummary> {
    let (tx, rx) = std::sync::mpsc::sync_channel::<T>(ahead.max(1));
    std::thread::scope(|s| {
        let decoder = s.spawn(move || {
            decode_file(path, |frame: &VideoFrame<P>| {
                tx.send(prepare(frame))
                    .map_err(|_| anyhow::anyhow!("the consumer stopped"))
            })
        });
        let mut consumed = Ok(());
        for item in rx.iter() {
            if let Err(e) = consume(item) {
                consumed = Err(e);
                break;
            }
        }
        // Dropping the receiver ends a decoder still sending.
        drop(rx);
        let decoded = decoder
            .join()
            .map_err(|_| anyhow::anyhow!("the decoding thread panicked"))?;
        consumed?;
        decoded
    })
}

/// Feeds every frame of `path` to `recognizer` the fastest way its method allows,
/// calling `after` once per frame: the robust method reads luma straight from the
/// decoder and stabilises it on the decoding thread (its first stage), the paper's
/// reads colour. `mrocs recognize` and `mrocs eval` both come through here.
pub fn recognise_file(
    path: &Path,
    recognizer: &mut vision::Recognizer,
    mut after: impl FnMut(&vision::Recognizer) -> anyhow::Result<()>,
) -> anyhow::Result<DecodeSummary> {
    match recognizer.front_end() {
        Some(mut front) => decode_file_pipelined(
            path,
            8,
            |frame: &VideoFrame<GrayImage>| {
                front.process(&frame.image, vision::CameraPose::default())
            },
            |stabilised| {
                recognizer.push_stabilised(stabilised);
                after(recognizer)
            },
        ),
        None => decode_file_pipelined(
            path,
            8,
            |frame: &VideoFrame| frame.image.clone(),
            |image| {
                recognizer.push(&image);
                after(recognizer)
            },
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardrone::video::writer::{Codec, VideoWriter};

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("mrocs-media-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn a_files_frame_rate_is_its_streams_and_a_captures_the_drones() {
        // A waggle's swing and period are timed in frames: a 25 fps file read
        // at 30 would name a place a fifth nearer.
        for fps in [25, 30, 60] {
            let path = scratch(&format!("rate-{fps}.mp4"));
            let mut writer =
                VideoWriter::create(&path, Codec::H264 { bitrate: 200_000 }, (64, 48), fps)
                    .unwrap();
            for k in 0..10u8 {
                writer
                    .write(&RgbImage::from_pixel(64, 48, image::Rgb([k * 20, 0, 0])))
                    .unwrap();
            }
            writer.finish().unwrap();
            assert!(
                (frame_rate(&path).unwrap() - f64::from(fps)).abs() < 1e-6,
                "{fps}"
            );
        }
        let capture = scratch("capture.pave");
        let mut bytes = SIGNATURE.to_vec();
        bytes.extend([0u8; 60]);
        std::fs::write(&capture, bytes).unwrap();
        assert_eq!(frame_rate(&capture).unwrap(), 30.0);
        let junk = scratch("junk.mp4");
        std::fs::write(&junk, b"not a video at all").unwrap();
        assert!(frame_rate(&junk).is_err());
        let _ = std::fs::remove_dir_all(junk.parent().unwrap());
    }
}
