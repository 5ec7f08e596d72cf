//! H.264 encoding of rendered frames as the drone's 360p stream: libx264 through
//! ffmpeg-next, baseline profile, zero latency, an IDR about once a second with SPS
//! and PPS in band, each access unit framed as PaVE.

use bytes::Bytes;
use ffmpeg::format::Pixel;
use ffmpeg::software::scaling;
use ffmpeg_next as ffmpeg;
use image::RgbImage;

use ardrone::proto::pave::{FrameType, PaveEncoder, PaveFrame};

#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("FFmpeg has no libx264 encoder (install libx264 and FFmpeg built with it)")]
    NoEncoder,
    #[error("FFmpeg: {0}")]
    Ffmpeg(#[from] ffmpeg::Error),
}

/// Encoder settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderConfig {
    pub width: u32,
    pub height: u32,
    pub fps: u32,
    /// Frames between IDRs.
    pub gop: u32,
    pub bitrate: usize,
}

impl Default for EncoderConfig {
    /// The AR.Drone 2.0 default: H264_360P at 30 fps, about 1 Mbit/s.
    fn default() -> Self {
        Self {
            width: 640,
            height: 360,
            fps: 30,
            gop: 30,
            bitrate: 1_000_000,
        }
    }
}

/// One drone's video encoder: RGB frames in, PaVE frames out.
pub struct VideoEncoder {
    encoder: ffmpeg::encoder::Video,
    scaler: scaling::Context,
    yuv: ffmpeg::frame::Video,
    rgb: ffmpeg::frame::Video,
    pave: PaveEncoder,
    config: EncoderConfig,
}

impl std::fmt::Debug for VideoEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoEncoder")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl VideoEncoder {
    pub fn new(config: EncoderConfig) -> Result<Self, EncodeError> {
        ardrone::video::h264::init_ffmpeg()?;
        let codec = ffmpeg::encoder::find_by_name("libx264").ok_or(EncodeError::NoEncoder)?;
        let mut video = ffmpeg::codec::context::Context::new_with_codec(codec)
            .encoder()
            .video()?;
        video.set_width(config.width);
        video.set_height(config.height);
        video.set_format(Pixel::YUV420P);
        video.set_time_base((1, 1000));
        video.set_frame_rate(Some((config.fps as i32, 1)));
        video.set_gop(config.gop);
        video.set_max_b_frames(0);
        video.set_bit_rate(config.bitrate);
        // No global header: SPS and PPS then travel in band before every IDR.
        let mut options = ffmpeg::Dictionary::new();
        options.set("preset", "ultrafast");
        options.set("tune", "zerolatency");
        options.set("profile", "baseline");
        options.set("threads", "1");
        // A requested keyframe is an IDR, so a newly connected client can start.
        options.set("forced-idr", "1");
        let encoder = video.open_with(options)?;
        let scaler = scaling::Context::get(
            Pixel::RGB24,
            config.width,
            config.height,
            Pixel::YUV420P,
            config.width,
            config.height,
            scaling::Flags::BILINEAR,
        )?;
        // The drone's stream is coded at 640×368 (whole macroblocks) and cropped.
        let coded_height = config.height.div_ceil(16) * 16;
        let pave = PaveEncoder::h264(
            (config.width as u16, coded_height as u16),
            (config.width as u16, config.height as u16),
            1,
        );
        Ok(Self {
            encoder,
            scaler,
            yuv: ffmpeg::frame::Video::new(Pixel::YUV420P, config.width, config.height),
            rgb: ffmpeg::frame::Video::new(Pixel::RGB24, config.width, config.height),
            pave,
            config,
        })
    }

    /// Encodes one picture taken at `timestamp_ms`, as an IDR if `keyframe`; returns
    /// the PaVE frames ready (with zero latency, exactly one per picture).
    pub fn encode(
        &mut self,
        image: &RgbImage,
        timestamp_ms: u32,
        keyframe: bool,
    ) -> Result<Vec<PaveFrame>, EncodeError> {
        let (w, h) = (self.config.width as usize, self.config.height as usize);
        if image.dimensions() != (self.config.width, self.config.height) {
            return Err(EncodeError::Ffmpeg(ffmpeg::Error::InvalidData));
        }
        let stride = self.rgb.stride(0);
        let data = self.rgb.data_mut(0);
        for (y, row) in image.as_raw().chunks_exact(w * 3).enumerate().take(h) {
            data[y * stride..y * stride + w * 3].copy_from_slice(row);
        }
        self.scaler.run(&self.rgb, &mut self.yuv)?;
        self.yuv.set_pts(Some(i64::from(timestamp_ms)));
        self.yuv.set_kind(if keyframe {
            ffmpeg::picture::Type::I
        } else {
            ffmpeg::picture::Type::None
        });
        self.encoder.send_frame(&self.yuv)?;
        self.drain(timestamp_ms)
    }

    fn drain(&mut self, timestamp_ms: u32) -> Result<Vec<PaveFrame>, EncodeError> {
        let mut out = Vec::new();
        let mut packet = ffmpeg::Packet::empty();
        while self.encoder.receive_packet(&mut packet).is_ok() {
            let Some(data) = packet.data() else { continue };
            let kind = if packet.is_key() {
                FrameType::Idr
            } else {
                FrameType::P
            };
            let ts = packet.pts().map_or(timestamp_ms, |p| p as u32);
            out.push(self.pave.frame(Bytes::copy_from_slice(data), kind, ts));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardrone::proto::pave::PaveDecoder;
    use ardrone::video::H264Decoder;

    fn test_image(t: u32) -> RgbImage {
        RgbImage::from_fn(640, 360, |x, y| {
            image::Rgb([(x + t * 4) as u8, (y * 2) as u8, ((x ^ y) + t) as u8])
        })
    }

    #[test]
    fn encodes_a_decodable_drone_like_stream() {
        let mut enc = VideoEncoder::new(EncoderConfig::default()).unwrap();
        let mut wire = Vec::new();
        let mut frames = Vec::new();
        for i in 0..65 {
            for f in enc.encode(&test_image(i), i * 33, i == 45).unwrap() {
                f.encode(&mut wire);
                frames.push(f);
            }
        }
        assert_eq!(
            frames.len(),
            65,
            "zero latency: one access unit per picture"
        );
        let idrs: Vec<_> = frames
            .iter()
            .enumerate()
            .filter(|(_, f)| f.header.is_keyframe())
            .map(|(i, _)| i)
            .collect();
        // An IDR a second, and one on request (frame 45), after which the GOP
        // restarts.
        assert_eq!(idrs, [0, 30, 45]);
        let first = &frames[0];
        assert_eq!(first.header.header_size, 64);
        assert_eq!(
            (
                first.header.encoded_stream_width,
                first.header.encoded_stream_height
            ),
            (640, 368)
        );
        assert_eq!(
            (first.header.display_width, first.header.display_height),
            (640, 360)
        );
        assert!(
            first.header.header1_size > 0 && first.header.header2_size > 0,
            "SPS and PPS in band"
        );
        assert_eq!(first.payload[4] & 0x1F, 7, "an IDR starts with its SPS");
        assert!(
            frames
                .windows(2)
                .all(|w| w[1].header.frame_number == w[0].header.frame_number + 1)
        );
        // The PaVE stream decodes with the driver's own decoder.
        let mut pave = PaveDecoder::new();
        pave.push(&wire);
        let mut dec = H264Decoder::new().unwrap();
        let mut decoded = 0;
        while let Some(f) = pave.next_frame() {
            for pic in dec.decode(&f.payload, f.header.frame_number, f.header.timestamp) {
                assert_eq!(pic.image.dimensions(), (640, 360));
                decoded += 1;
            }
        }
        assert_eq!(decoded, 65);
        assert_eq!(dec.errors(), 0);
    }
}
