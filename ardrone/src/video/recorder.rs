//! Video recording that survives a crash: the H.264 elementary stream is appended to
//! `<name>.h264` and flushed frame by frame as it arrives (any player and FFmpeg read
//! a raw Annex-B stream, truncated or not), and remuxed into an MP4 when recording
//! ends.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use ffmpeg_next as ffmpeg;

use crate::proto::pave::{FrameClock, PaveFrame};
use crate::video::h264::init_ffmpeg;

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {cause}")]
    Io { path: PathBuf, cause: io::Error },
    #[error("remuxing {path} to MP4: {cause}")]
    Remux { path: PathBuf, cause: ffmpeg::Error },
    #[error("no keyframe arrived, so nothing was recorded")]
    Empty,
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub mp4: PathBuf,
    pub raw: PathBuf,
    pub frames: u64,
    /// Frames received before the first keyframe, which cannot be decoded.
    pub skipped_before_keyframe: u64,
    /// The frame rate written into the MP4, from the PaVE timestamps.
    pub fps: f64,
}

/// Appends a drone's video to disk as it arrives.
#[derive(Debug)]
pub struct Recorder {
    mp4: PathBuf,
    raw: PathBuf,
    out: BufWriter<File>,
    frames: u64,
    skipped: u64,
    clock: FrameClock,
    syncer: Syncer,
}

/// How often the raw stream is forced to the disk (it is flushed to the OS on
/// every frame, which survives a killed process; a sync survives a power cut).
const SYNC_EVERY: Duration = Duration::from_secs(1);

/// Forces the raw stream to the disk every [`SYNC_EVERY`], from a thread of its
/// own. A sync waits for the file system's journal (ext4 commits every 5 s):
/// done where the frames are written, on the task reading the drone's video, it
/// held the async runtime, and with it every drone's command ticks, for up to
/// 300 ms once the streams outnumbered its threads.
#[derive(Debug)]
struct Syncer {
    /// Dropped to stop the thread; it exits after any sync under way.
    stop: Option<mpsc::Sender<()>>,
    thread: Option<JoinHandle<()>>,
    failed: Arc<Mutex<Option<io::Error>>>,
}

impl Syncer {
    fn start(file: File) -> io::Result<Self> {
        let (stop, stopped) = mpsc::channel::<()>();
        let failed = Arc::new(Mutex::new(None));
        let report = failed.clone();
        let thread = std::thread::Builder::new()
            .name("recording-sync".into())
            .spawn(move || {
                while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(SYNC_EVERY) {
                    if let Err(e) = file.sync_data() {
                        *report.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                        break;
                    }
                }
            })?;
        Ok(Self {
            stop: Some(stop),
            thread: Some(thread),
            failed,
        })
    }

    /// A sync that failed since the last call.
    fn failure(&self) -> Option<io::Error> {
        self.failed.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    /// Stops the thread and waits for it (blocking: a sync may be under way).
    fn stop(&mut self) {
        self.stop.take();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Recorder {
    /// The raw stream goes to `<mp4>.h264` beside the MP4 it will become.
    pub fn create(mp4: &Path) -> Result<Self, RecordError> {
        let raw = raw_path(mp4);
        let io = |cause| RecordError::Io {
            path: raw.clone(),
            cause,
        };
        let file = File::create(&raw).map_err(io)?;
        let syncer = Syncer::start(file.try_clone().map_err(io)?).map_err(io)?;
        Ok(Self {
            mp4: mp4.to_owned(),
            raw,
            out: BufWriter::with_capacity(256 * 1024, file),
            frames: 0,
            skipped: 0,
            clock: FrameClock::default(),
            syncer,
        })
    }

    pub fn raw_path(&self) -> &Path {
        &self.raw
    }

    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Appends one PaVE frame's payload; frames before the first keyframe are
    /// skipped, since nothing can decode them.
    pub fn write(&mut self, frame: &PaveFrame) -> Result<(), RecordError> {
        if self.frames == 0 && !frame.header.is_keyframe() {
            self.skipped += 1;
            return Ok(());
        }
        if frame.payload.is_empty() {
            return Ok(());
        }
        let io = |cause| RecordError::Io {
            path: self.raw.clone(),
            cause,
        };
        self.out.write_all(&frame.payload).map_err(io)?;
        self.out.flush().map_err(io)?;
        if let Some(cause) = self.syncer.failure() {
            return Err(io(cause));
        }
        self.clock.saw(frame.header.timestamp);
        self.frames += 1;
        Ok(())
    }

    /// The frame rate the timestamps imply (30 fps, the drone's default, if unknown).
    fn fps(&self) -> f64 {
        self.clock
            .rate_over(1)
            .map_or(30.0, |fps| fps.clamp(1.0, 120.0))
    }

    /// Flushes the raw stream and remuxes it into the MP4. The raw file is kept.
    pub fn finish(mut self) -> Result<Recording, RecordError> {
        let io = |cause| RecordError::Io {
            path: self.raw.clone(),
            cause,
        };
        self.out.flush().map_err(io)?;
        self.syncer.stop();
        self.out.get_ref().sync_all().map_err(io)?;
        if self.frames == 0 {
            return Err(RecordError::Empty);
        }
        let fps = self.fps();
        remux_to_mp4(&self.raw, &self.mp4, fps)?;
        Ok(Recording {
            mp4: self.mp4,
            raw: self.raw,
            frames: self.frames,
            skipped_before_keyframe: self.skipped,
            fps,
        })
    }
}

/// `<path>.h264`.
pub fn raw_path(mp4: &Path) -> PathBuf {
    let mut name = mp4.as_os_str().to_owned();
    name.push(".h264");
    PathBuf::from(name)
}

/// Copies a raw H.264 stream into an MP4 container at `fps`, without re-encoding.
/// Also the way to recover a recording whose process was killed.
pub fn remux_to_mp4(raw: &Path, mp4: &Path, fps: f64) -> Result<u64, RecordError> {
    let remux = |cause| RecordError::Remux {
        path: raw.to_owned(),
        cause,
    };
    init_ffmpeg().map_err(remux)?;
    let mut input = ffmpeg::format::input(&raw).map_err(remux)?;
    let (index, parameters, in_time_base) = {
        let stream = input
            .streams()
            .best(ffmpeg::media::Type::Video)
            .ok_or(ffmpeg::Error::StreamNotFound)
            .map_err(remux)?;
        (stream.index(), stream.parameters(), stream.time_base())
    };
    let mut output = ffmpeg::format::output(&mp4).map_err(remux)?;
    {
        let mut stream = output
            .add_stream(ffmpeg::encoder::find(ffmpeg::codec::Id::None))
            .map_err(remux)?;
        // A raw stream has no codec tag, so the MP4 muxer picks its own (`avc1`).
        stream.set_parameters(parameters);
        stream.set_time_base(ffmpeg::Rational::new(1, 90_000));
    }
    output.write_header().map_err(remux)?;
    let out_time_base = output
        .stream(0)
        .map(|s| s.time_base())
        .unwrap_or(in_time_base);
    let ticks_per_frame =
        f64::from(out_time_base.denominator()) / f64::from(out_time_base.numerator()) / fps;
    let mut written = 0u64;
    for (stream, mut packet) in input.packets() {
        if stream.index() != index {
            continue;
        }
        // A raw stream carries no timestamps: number the frames at the measured rate.
        let ts = (written as f64 * ticks_per_frame).round() as i64;
        packet.set_pts(Some(ts));
        packet.set_dts(Some(ts));
        packet.set_duration(ticks_per_frame.round() as i64);
        packet.set_stream(0);
        packet.set_position(-1);
        packet.write_interleaved(&mut output).map_err(remux)?;
        written += 1;
    }
    output.write_trailer().map_err(remux)?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_syncer_stops_when_asked_and_a_recorder_dropped_unfinished_keeps_its_stream() {
        let dir = std::env::temp_dir().join(format!("mrocs-syncer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = File::create(dir.join("raw")).unwrap();
        let mut syncer = Syncer::start(file).unwrap();
        assert!(syncer.failure().is_none());
        // Stopping ends and joins the thread.
        syncer.stop();
        assert!(syncer.thread.is_none() && syncer.stop.is_none());
        // Dropped without `finish` (a stream that failed): its thread ends on
        // its own, and the raw stream stays.
        let recorder = Recorder::create(&dir.join("x.mp4")).unwrap();
        let raw = recorder.raw_path().to_owned();
        drop(recorder);
        assert!(raw.is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
