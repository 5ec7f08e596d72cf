//! H.264 decoding with FFmpeg (ffmpeg-next): one PaVE payload is one packet, and
//! decoded pictures come out as RGB images, or as their luma plane alone (what a
//! grey-level recogniser needs, with no colour conversion at all).

use std::collections::VecDeque;
use std::sync::Once;

use ffmpeg::format::Pixel;
use ffmpeg::software::scaling;
use ffmpeg_next as ffmpeg;
use image::{GrayImage, RgbImage};

/// One decoded picture, with the stream's numbering: RGB unless asked for luma.
#[derive(Debug, Clone)]
pub struct VideoFrame<P = RgbImage> {
    /// The PaVE `frame_number` (or the packet index for other sources).
    pub number: u32,
    /// The PaVE timestamp, milliseconds.
    pub timestamp_ms: u32,
    /// The decoder's output, cropped as the SPS says (640×360 for the 360p stream).
    pub image: P,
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
    converter: Converter,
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
            converter: Converter::default(),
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
        self.decode_as(payload, number, timestamp_ms, Converter::rgb)
    }

    /// [`H264Decoder::decode`], keeping only the luma plane.
    pub fn decode_luma(
        &mut self,
        payload: &[u8],
        number: u32,
        timestamp_ms: u32,
    ) -> Vec<VideoFrame<GrayImage>> {
        self.decode_as(payload, number, timestamp_ms, Converter::luma)
    }

    fn decode_as<P>(
        &mut self,
        payload: &[u8],
        number: u32,
        timestamp_ms: u32,
        convert: Convert<P>,
    ) -> Vec<VideoFrame<P>> {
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
        self.receive(convert)
    }

    /// Drains pictures still inside the decoder (end of stream).
    pub fn flush(&mut self) -> Vec<VideoFrame> {
        let _ = self.decoder.send_eof();
        self.receive(Converter::rgb)
    }

    /// [`H264Decoder::flush`], keeping only the luma plane.
    pub fn flush_luma(&mut self) -> Vec<VideoFrame<GrayImage>> {
        let _ = self.decoder.send_eof();
        self.receive(Converter::luma)
    }

    fn receive<P>(&mut self, convert: Convert<P>) -> Vec<VideoFrame<P>> {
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
            match convert(&mut self.converter, &self.decoded) {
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

/// A conversion of a decoded picture.
type Convert<P> = fn(&mut Converter, &ffmpeg::frame::Video) -> Result<P, ffmpeg::Error>;

/// Converts decoded pictures of any pixel format to packed RGB images, or to their
/// luma, keeping its scaler while the format and size stay the same.
#[derive(Default)]
pub struct Converter {
    scaler: Option<(scaling::Context, (Pixel, Pixel, u32, u32))>,
    out: Option<ffmpeg::frame::Video>,
}

impl std::fmt::Debug for Converter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Converter").finish_non_exhaustive()
    }
}

/// Formats whose first plane is 8-bit luma, one byte a pixel.
const LUMA_FIRST: [Pixel; 7] = [
    Pixel::YUV420P,
    Pixel::YUVJ420P,
    Pixel::YUV422P,
    Pixel::YUVJ422P,
    Pixel::YUV444P,
    Pixel::YUVJ444P,
    Pixel::NV12,
];

impl Converter {
    pub fn rgb(&mut self, frame: &ffmpeg::frame::Video) -> Result<RgbImage, ffmpeg::Error> {
        let (w, h, data) = self.scaled(frame, Pixel::RGB24, 3)?;
        RgbImage::from_raw(w, h, data).ok_or(ffmpeg::Error::InvalidData)
    }

    /// The picture's luma, full range: its Y plane when it has one (video's
    /// limited 16..235 stretched to 0..255, the grey an RGB conversion would give),
    /// else a grey conversion.
    pub fn luma(&mut self, frame: &ffmpeg::frame::Video) -> Result<GrayImage, ffmpeg::Error> {
        if LUMA_FIRST.contains(&frame.format()) {
            let (w, h) = (frame.width(), frame.height());
            let mut data = packed(frame.data(0), frame.stride(0), w as usize, h as usize);
            // As swscale does: only the J formats are full range, whatever the
            // stream's range flag says.
            let full = matches!(
                frame.format(),
                Pixel::YUVJ420P | Pixel::YUVJ422P | Pixel::YUVJ444P
            );
            if !full {
                let table: [u8; 256] = std::array::from_fn(|y| {
                    ((y as f32 - 16.0) * 255.0 / 219.0)
                        .round()
                        .clamp(0.0, 255.0) as u8
                });
                for v in &mut data {
                    *v = table[usize::from(*v)];
                }
            }
            return GrayImage::from_raw(w, h, data).ok_or(ffmpeg::Error::InvalidData);
        }
        let (w, h, data) = self.scaled(frame, Pixel::GRAY8, 1)?;
        GrayImage::from_raw(w, h, data).ok_or(ffmpeg::Error::InvalidData)
    }

    /// The picture converted to `target` (`bytes` a pixel), rows unpadded.
    fn scaled(
        &mut self,
        frame: &ffmpeg::frame::Video,
        target: Pixel,
        bytes: usize,
    ) -> Result<(u32, u32, Vec<u8>), ffmpeg::Error> {
        let key = (frame.format(), target, frame.width(), frame.height());
        if self.scaler.as_ref().is_none_or(|(_, k)| *k != key) {
            let (format, _, width, height) = key;
            let ctx = scaling::Context::get(
                format,
                width,
                height,
                target,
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
        let (width, height) = (key.2, key.3);
        Ok((
            width,
            height,
            packed(
                out.data(0),
                out.stride(0),
                width as usize * bytes,
                height as usize,
            ),
        ))
    }
}

/// Rows of `row` bytes from a plane padded to `stride`.
fn packed(data: &[u8], stride: usize, row: usize, height: usize) -> Vec<u8> {
    let mut pixels = Vec::with_capacity(row * height);
    for y in 0..height {
        pixels.extend_from_slice(&data[y * stride..y * stride + row]);
    }
    pixels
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
    fn the_luma_of_the_real_capture_is_its_rgb_picture_in_grey() {
        let decode = |luma: bool| {
            let mut pave = PaveDecoder::new();
            pave.push(PAVE);
            let mut decoder = H264Decoder::new().unwrap();
            let (mut rgb, mut grey) = (Vec::new(), Vec::new());
            while let Some(f) = pave.next_frame() {
                let (n, t) = (f.header.frame_number, f.header.timestamp);
                if luma {
                    grey.extend(decoder.decode_luma(&f.payload, n, t));
                } else {
                    rgb.extend(decoder.decode(&f.payload, n, t));
                }
            }
            grey.extend(decoder.flush_luma());
            (rgb, grey)
        };
        let (rgb, _) = decode(false);
        let (_, grey) = decode(true);
        assert_eq!(grey.len(), 5);
        assert_eq!(grey[0].number, rgb[0].number);
        assert_eq!(grey[0].image.dimensions(), (640, 360));
        // The same grey but for rounding, except where a saturated colour was
        // clipped in RGB (a few pixels).
        let mut diffs: Vec<f64> = grey[0]
            .image
            .pixels()
            .zip(rgb[0].image.pixels())
            .map(|(g, p)| {
                let l = 0.299 * f64::from(p.0[0])
                    + 0.587 * f64::from(p.0[1])
                    + 0.114 * f64::from(p.0[2]);
                (f64::from(g.0[0]) - l).abs()
            })
            .collect();
        diffs.sort_by(f64::total_cmp);
        let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
        let p99 = diffs[diffs.len() * 99 / 100];
        assert!(
            mean < 1.5 && p99 < 5.0,
            "luma and RGB disagree: mean {mean:.2}, p99 {p99:.2}"
        );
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
