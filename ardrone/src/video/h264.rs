//! H.264 decoding with FFmpeg (ffmpeg-next): one PaVE payload is one packet, and
//! decoded pictures come out as RGB images.

use std::collections::VecDeque;
use std::sync::Once;

use ffmpeg::format::Pixel;
use ffmpeg::software::scaling;
use ffmpeg_next as ffmpeg;
use image::RgbImage;

/// One decoded picture, with the stream's numbering.
#[derive(Debug, Clone)]
pub struct VideoFrame {
    /// The PaVE `frame_number` (or the packet index for other sources).
    pub number: u32,
    /// The PaVE timestamp, milliseconds.
    pub timestamp_ms: u32,
    /// The decoder's output, cropped as the SPS says (640×360 for the 360p stream).
    pub image: RgbImage,
}

#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("FFmpeg has no H.264 decoder")]
    NoDecoder,
    #[error("FFmpeg: {0}")]
    Ffmpeg(#[from] ffmpeg::Error),
}

/// Initialises FFmpeg once per process and keeps its logging quiet: a corrupt
/// frame is our counter's business, not a line on stderr.
pub fn init_ffmpeg() -> Result<(), ffmpeg::Error> {
    static INIT: Once = Once::new();
    let mut result = Ok(());
    INIT.call_once(|| {
        result = ffmpeg::init();
        ffmpeg::util::log::set_level(ffmpeg::util::log::Level::Fatal);
    });
    result
}

/// Frame metadata waiting for its picture. Baseline H.264 has no reordering, but a
/// decoder may still hold a packet back, so pictures are matched by their pts.
#[derive(Debug, Clone, Copy)]
struct Pending {
    pts: i64,
    number: u32,
    timestamp_ms: u32,
}

/// A single-threaded, low-latency H.264 decoder.
pub struct H264Decoder {
    decoder: ffmpeg::decoder::Video,
    rgb: RgbConverter,
    decoded: ffmpeg::frame::Video,
    pending: VecDeque<Pending>,
    next_pts: i64,
    errors: u64,
}

impl std::fmt::Debug for H264Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("H264Decoder")
            .field("errors", &self.errors)
            .finish_non_exhaustive()
    }
}

impl H264Decoder {
    pub fn new() -> Result<Self, DecodeError> {
        init_ffmpeg()?;
        let codec =
            ffmpeg::codec::decoder::find(ffmpeg::codec::Id::H264).ok_or(DecodeError::NoDecoder)?;
        let mut context = ffmpeg::codec::context::Context::new_with_codec(codec);
        // Frame threading would add a frame of latency per thread.
        context.set_threading(ffmpeg::threading::Config {
            kind: ffmpeg::threading::Type::Slice,
            count: 1,
            safe: true,
        });
        let decoder = context.decoder().video()?;
        Ok(Self {
            decoder,
            rgb: RgbConverter::default(),
            decoded: ffmpeg::frame::Video::empty(),
            pending: VecDeque::new(),
            next_pts: 0,
            errors: 0,
        })
    }

    /// Packets the decoder rejected (corrupt or undecodable data); decoding goes on.
    pub fn errors(&self) -> u64 {
        self.errors
    }

    /// Decodes one access unit (Annex-B), returning the pictures it completes.
    pub fn decode(&mut self, payload: &[u8], number: u32, timestamp_ms: u32) -> Vec<VideoFrame> {
        let mut packet = ffmpeg::Packet::copy(payload);
        let pts = self.next_pts;
        self.next_pts += 1;
        packet.set_pts(Some(pts));
        packet.set_dts(Some(pts));
        if self.decoder.send_packet(&packet).is_err() {
            self.errors += 1;
            return Vec::new();
        }
        self.pending.push_back(Pending {
            pts,
            number,
            timestamp_ms,
        });
        // A decoder that fell behind keeps at most a few frames of metadata.
        while self.pending.len() > 16 {
            self.pending.pop_front();
        }
        self.receive()
    }

    /// Drains pictures still inside the decoder (end of stream).
    pub fn flush(&mut self) -> Vec<VideoFrame> {
        let _ = self.decoder.send_eof();
        self.receive()
    }

    fn receive(&mut self) -> Vec<VideoFrame> {
        let mut out = Vec::new();
        while self.decoder.receive_frame(&mut self.decoded).is_ok() {
            let pts = self.decoded.pts();
            let meta = match self.pending.iter().position(|p| Some(p.pts) == pts) {
                Some(i) => {
                    let meta = self.pending[i];
                    self.pending.drain(..=i);
                    meta
                }
                None => Pending {
                    pts: -1,
                    number: 0,
                    timestamp_ms: 0,
                },
            };
            match self.rgb.convert(&self.decoded) {
                Ok(image) => out.push(VideoFrame {
                    number: meta.number,
                    timestamp_ms: meta.timestamp_ms,
                    image,
                }),
                Err(_) => self.errors += 1,
            }
        }
        out
    }
}

/// Converts decoded pictures of any pixel format to packed RGB images, keeping its
/// scaler while the format and size stay the same.
#[derive(Default)]
pub struct RgbConverter {
    scaler: Option<(scaling::Context, (Pixel, u32, u32))>,
    out: Option<ffmpeg::frame::Video>,
}

impl std::fmt::Debug for RgbConverter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RgbConverter").finish_non_exhaustive()
    }
}

impl RgbConverter {
    pub fn convert(&mut self, frame: &ffmpeg::frame::Video) -> Result<RgbImage, ffmpeg::Error> {
        let key = (frame.format(), frame.width(), frame.height());
        if self.scaler.as_ref().is_none_or(|(_, k)| *k != key) {
            let (format, width, height) = key;
            let ctx = scaling::Context::get(
                format,
                width,
                height,
                Pixel::RGB24,
                width,
                height,
                scaling::Flags::BILINEAR,
            )?;
            self.scaler = Some((ctx, key));
        }
        let out = self.out.get_or_insert_with(ffmpeg::frame::Video::empty);
        if let Some((scaler, _)) = &mut self.scaler {
            scaler.run(frame, out)?;
        }
        // Rows of the converted frame are padded to its stride.
        let (width, height) = (key.1, key.2);
        let (stride, data) = (out.stride(0), out.data(0));
        let row = width as usize * 3;
        let mut pixels = Vec::with_capacity(row * height as usize);
        for y in 0..height as usize {
            pixels.extend_from_slice(&data[y * stride..y * stride + row]);
        }
        RgbImage::from_raw(width, height, pixels).ok_or(ffmpeg::Error::InvalidData)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::pave::PaveDecoder;

    const PAVE: &[u8] = include_bytes!("../../../tests/fixtures/pave-68.bin");

    #[test]
    fn decodes_the_real_capture_to_640x360() {
        let mut pave = PaveDecoder::new();
        pave.push(PAVE);
        let mut decoder = H264Decoder::new().unwrap();
        let mut frames = Vec::new();
        while let Some(f) = pave.next_frame() {
            frames.extend(decoder.decode(&f.payload, f.header.frame_number, f.header.timestamp));
        }
        frames.extend(decoder.flush());
        assert_eq!(frames.len(), 5);
        assert_eq!(decoder.errors(), 0);
        assert_eq!(frames[0].number, 245401);
        assert_eq!(frames[0].timestamp_ms, 8015353);
        for f in &frames {
            assert_eq!(f.image.dimensions(), (640, 360));
        }
        // A real picture, not a blank buffer.
        let lumas: Vec<u8> = frames[0].image.pixels().map(|p| p.0[1]).collect();
        let (min, max) = (lumas.iter().min().unwrap(), lumas.iter().max().unwrap());
        assert!(max - min > 50, "range {min}..{max}");
    }

    #[test]
    fn garbage_is_counted_not_fatal() {
        let mut decoder = H264Decoder::new().unwrap();
        let frames = decoder.decode(&[0, 0, 0, 1, 0x65, 0xFF, 0x00, 0x12], 1, 0);
        assert!(frames.is_empty());
        let mut pave = PaveDecoder::new();
        pave.push(PAVE);
        let first = pave.next_frame().unwrap();
        assert_eq!(
            decoder.decode(&first.payload, 1, 0).len(),
            1,
            "recovers at a keyframe"
        );
    }
}
