//! Pictures written as a compressed video file: H.264 (libx264) at a bitrate, or
//! MPEG-4 Part 2 at a fixed quantiser, in the container the file name says. The
//! simulator's field sequences are written this way (and read back through the
//! same decoder a user's `mrocs recognize` uses, so compression noise is real
//! noise), and so are the recogniser's overlay videos.

use std::path::Path;

use ffmpeg::format::Pixel;
use ffmpeg::software::scaling;
use ffmpeg_next as ffmpeg;
use image::RgbImage;

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("FFmpeg has no {0} encoder (install FFmpeg built with it)")]
    NoEncoder(&'static str),
    #[error("a {got:?} picture for a {want:?} video")]
    Size { got: (u32, u32), want: (u32, u32) },
    #[error("FFmpeg: {0}")]
    Ffmpeg(#[from] ffmpeg::Error),
}

/// How a sequence is compressed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "codec", rename_all = "lowercase")]
pub enum Codec {
    /// libx264, baseline profile like the drone's, constant bitrate (bit/s).
    H264 { bitrate: u32 },
    /// FFmpeg's MPEG-4 Part 2 encoder at a fixed quantiser (2 best .. 31 worst).
    Mpeg4 { q: u32 },
}

impl std::fmt::Display for Codec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::H264 { bitrate } => write!(f, "H.264 {:.2} Mbit/s", f64::from(*bitrate) / 1e6),
            Self::Mpeg4 { q } => write!(f, "MPEG-4 q{q}"),
        }
    }
}

/// Writes RGB frames into a video file (container from the file name's extension).
pub struct VideoWriter {
    output: ffmpeg::format::context::Output,
    encoder: ffmpeg::encoder::Video,
    scaler: scaling::Context,
    rgb: ffmpeg::frame::Video,
    yuv: ffmpeg::frame::Video,
    encoder_time_base: ffmpeg::Rational,
    stream_time_base: ffmpeg::Rational,
    size: (u32, u32),
    frames: i64,
}

impl std::fmt::Debug for VideoWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoWriter")
            .field("size", &self.size)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl VideoWriter {
    pub fn create(
        path: &Path,
        codec: Codec,
        (width, height): (u32, u32),
        fps: u32,
    ) -> Result<Self, WriteError> {
        super::h264::init_ffmpeg()?;
        let found = match codec {
            Codec::H264 { .. } => {
                ffmpeg::encoder::find_by_name("libx264").ok_or(WriteError::NoEncoder("libx264"))?
            }
            Codec::Mpeg4 { .. } => ffmpeg::encoder::find(ffmpeg::codec::Id::MPEG4)
                .ok_or(WriteError::NoEncoder("MPEG-4"))?,
        };
        let mut output = ffmpeg::format::output(&path)?;
        let global_header = output
            .format()
            .flags()
            .contains(ffmpeg::format::Flags::GLOBAL_HEADER);
        let mut video = ffmpeg::codec::context::Context::new_with_codec(found)
            .encoder()
            .video()?;
        let time_base = ffmpeg::Rational::new(1, fps as i32);
        video.set_width(width);
        video.set_height(height);
        video.set_format(Pixel::YUV420P);
        video.set_time_base(time_base);
        video.set_frame_rate(Some((fps as i32, 1)));
        video.set_gop(fps);
        video.set_max_b_frames(0);
        if global_header {
            video.set_flags(ffmpeg::codec::Flags::GLOBAL_HEADER);
        }
        let mut options = ffmpeg::Dictionary::new();
        match codec {
            Codec::H264 { bitrate } => {
                video.set_bit_rate(bitrate as usize);
                video.set_max_bit_rate(bitrate as usize);
                options.set("preset", "veryfast");
                options.set("profile", "baseline");
                options.set("tune", "zerolatency");
                options.set("threads", "1");
                // Constant bitrate, as the drone's encoder: a one-second buffer.
                options.set("x264-params", &format!("vbv-bufsize={}", bitrate / 1000));
            }
            Codec::Mpeg4 { q } => {
                // FF_QP2LAMBDA: a fixed quantiser is a fixed global quality.
                video.set_flags(
                    ffmpeg::codec::Flags::QSCALE
                        | if global_header {
                            ffmpeg::codec::Flags::GLOBAL_HEADER
                        } else {
                            ffmpeg::codec::Flags::empty()
                        },
                );
                video.set_global_quality((q.clamp(1, 31) * 118) as i32);
            }
        }
        let encoder = video.open_with(options)?;
        let stream_time_base = {
            let mut stream = output.add_stream(found)?;
            stream.set_parameters(&encoder);
            stream.set_time_base(time_base);
            stream.time_base()
        };
        output.write_header()?;
        // The muxer may change the stream's time base when writing the header.
        let stream_time_base = output.stream(0).map_or(stream_time_base, |s| s.time_base());
        let scaler = scaling::Context::get(
            Pixel::RGB24,
            width,
            height,
            Pixel::YUV420P,
            width,
            height,
            scaling::Flags::BILINEAR,
        )?;
        Ok(Self {
            output,
            encoder,
            scaler,
            rgb: ffmpeg::frame::Video::new(Pixel::RGB24, width, height),
            yuv: ffmpeg::frame::Video::new(Pixel::YUV420P, width, height),
            encoder_time_base: time_base,
            stream_time_base,
            size: (width, height),
            frames: 0,
        })
    }

    pub fn write(&mut self, image: &RgbImage) -> Result<(), WriteError> {
        if image.dimensions() != self.size {
            return Err(WriteError::Size {
                got: image.dimensions(),
                want: self.size,
            });
        }
        let w = self.size.0 as usize * 3;
        let stride = self.rgb.stride(0);
        let data = self.rgb.data_mut(0);
        for (y, row) in image.as_raw().chunks_exact(w).enumerate() {
            data[y * stride..y * stride + w].copy_from_slice(row);
        }
        self.scaler.run(&self.rgb, &mut self.yuv)?;
        self.yuv.set_pts(Some(self.frames));
        self.frames += 1;
        self.encoder.send_frame(&self.yuv)?;
        self.drain()
    }

    fn drain(&mut self) -> Result<(), WriteError> {
        let mut packet = ffmpeg::Packet::empty();
        while self.encoder.receive_packet(&mut packet).is_ok() {
            packet.set_stream(0);
            packet.rescale_ts(self.encoder_time_base, self.stream_time_base);
            packet.write_interleaved(&mut self.output)?;
        }
        Ok(())
    }

    /// Flushes the encoder and closes the file; returns the frames written.
    pub fn finish(mut self) -> Result<u64, WriteError> {
        self.encoder.send_eof()?;
        self.drain()?;
        self.output.write_trailer()?;
        Ok(self.frames as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_codecs_write_files_ffmpeg_reads_back() {
        let dir = std::env::temp_dir().join(format!("ardrone-writer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (name, codec) in [
            ("a.mp4", Codec::H264 { bitrate: 500_000 }),
            ("b.mp4", Codec::Mpeg4 { q: 6 }),
        ] {
            let path = dir.join(name);
            let mut writer = VideoWriter::create(&path, codec, (160, 96), 30).unwrap();
            for t in 0..40u32 {
                let img = RgbImage::from_fn(160, 96, |x, y| {
                    image::Rgb([(x + 3 * t) as u8, (2 * y) as u8, ((x ^ y) + t) as u8])
                });
                writer.write(&img).unwrap();
            }
            assert_eq!(writer.finish().unwrap(), 40);
            let input = ffmpeg::format::input(&path).unwrap();
            let stream = input.streams().best(ffmpeg::media::Type::Video).unwrap();
            let want = match codec {
                Codec::H264 { .. } => ffmpeg::codec::Id::H264,
                Codec::Mpeg4 { .. } => ffmpeg::codec::Id::MPEG4,
            };
            assert_eq!(stream.parameters().id(), want, "{codec}");
            assert!(std::fs::metadata(&path).unwrap().len() > 1000);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
