//! Reading video files: a raw PaVE capture (recognised by its signature) goes through
//! the driver's PaVE framing and H.264 decoder; anything else through FFmpeg's
//! demuxers. Either way, frames are handed over one at a time, so memory stays flat.

use std::path::Path;

use anyhow::{Context, bail};
use ardrone::proto::pave::{PaveDecoder, SIGNATURE};
use ardrone::video::h264::RgbConverter;
use ardrone::video::{H264Decoder, VideoFrame};
use ffmpeg_next as ffmpeg;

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

/// Decodes every frame of `path`, calling `on_frame` with each in order.
pub fn decode_file(
    path: &Path,
    mut on_frame: impl FnMut(&VideoFrame) -> anyhow::Result<()>,
) -> anyhow::Result<DecodeSummary> {
    let mut head = [0u8; 4];
    let is_pave = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .map(|()| head == SIGNATURE)
        .unwrap_or(false);
    let mut summary = if is_pave {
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

fn note(summary: &mut DecodeSummary, frame: &VideoFrame) {
    summary.frames_decoded += 1;
    (summary.width, summary.height) = frame.image.dimensions();
}

fn decode_pave(
    path: &Path,
    on_frame: &mut impl FnMut(&VideoFrame) -> anyhow::Result<()>,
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
            for frame in decoder.decode(&f.payload, f.header.frame_number, f.header.timestamp) {
                note(&mut summary, &frame);
                on_frame(&frame)?;
            }
        }
    }
    for frame in decoder.flush() {
        note(&mut summary, &frame);
        on_frame(&frame)?;
    }
    summary.decode_errors = decoder.errors();
    Ok(summary)
}

fn decode_container(
    path: &Path,
    on_frame: &mut impl FnMut(&VideoFrame) -> anyhow::Result<()>,
) -> anyhow::Result<DecodeSummary> {
    ardrone::video::h264::init_ffmpeg()?;
    let mut input = ffmpeg::format::input(&path)
        .with_context(|| format!("{} is not a video FFmpeg can read", path.display()))?;
    let stream = input
        .streams()
        .best(ffmpeg::media::Type::Video)
        .with_context(|| format!("{} has no video stream", path.display()))?;
    let index = stream.index();
    let context = ffmpeg::codec::context::Context::from_parameters(stream.parameters())?;
    let mut decoder = context.decoder().video()?;
    let mut summary = DecodeSummary {
        container: input.format().name().to_owned(),
        ..DecodeSummary::default()
    };
    let mut rgb = RgbConverter::default();
    let mut decoded = ffmpeg::frame::Video::empty();
    let mut number = 0u32;
    let mut emit =
        |decoder: &mut ffmpeg::decoder::Video, summary: &mut DecodeSummary| -> anyhow::Result<()> {
            while decoder.receive_frame(&mut decoded).is_ok() {
                let frame = VideoFrame {
                    number,
                    timestamp_ms: 0,
                    image: rgb.convert(&decoded)?,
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
