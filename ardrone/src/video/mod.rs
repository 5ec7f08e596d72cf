//! Live video: TCP 5555 → PaVE framing → H.264 decoding → the newest picture.
//!
//! Three parts, each with one job:
//! - a tokio task reads the socket, frames PaVE, feeds the recorder and queues frames
//!   (and reconnects when the stream drops or stalls);
//! - a decoding thread (CPU work stays off the async runtime) takes what is queued,
//!   skipping to the latest keyframe when it has fallen behind, and decodes;
//! - a `watch` holds only the newest picture, so a slow consumer never sees a
//!   backlog: it gets the latest frame and the count of the ones it missed.

pub mod h264;
pub mod recorder;
pub mod writer;

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use tokio::io::AsyncReadExt;
use tokio::net::TcpStream;
use tokio::sync::{mpsc, oneshot, watch};

pub use h264::{DecodeError, H264Decoder, VideoFrame};
pub use recorder::{RecordError, Recorder, Recording};

use crate::proto::pave::{PaveDecoder, PaveFrame, keep_from_latest_keyframe};

/// The front camera's focal length near the middle of its picture, as a share
/// of the picture's width: tum_ardrone's calibration of the AR.Drone 2.0 (ATAN
/// model fx/W 0.771557, ω 1.156010 rad) magnifies the middle by 2 tan(ω/2)/ω.
pub const FRONT_CAMERA_FOCAL: f64 = 0.8708;

/// Tunables for the video client.
#[derive(Debug, Clone)]
pub struct VideoOptions {
    pub connect_timeout: Duration,
    /// No bytes for this long means the stream is dead: reconnect.
    pub stall_timeout: Duration,
    pub reconnect_delay: Duration,
    /// Decode pictures; off for a client that only records.
    pub decode: bool,
}

impl Default for VideoOptions {
    fn default() -> Self {
        Self {
            connect_timeout: Duration::from_secs(2),
            stall_timeout: Duration::from_secs(2),
            reconnect_delay: Duration::from_millis(300),
            decode: true,
        }
    }
}

/// Counters of the video path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VideoStats {
    pub connects: u64,
    pub frames_received: u64,
    pub garbage_bytes: u64,
    /// Received frames discarded because decoding had fallen behind.
    pub dropped_behind: u64,
    /// Frames received before the decoder's first keyframe (after each connect).
    pub skipped_before_keyframe: u64,
    pub frames_decoded: u64,
    pub decode_errors: u64,
    /// Decoded pictures the consumer never saw because a newer one replaced them.
    pub dropped_slow_consumer: u64,
}

/// A decoded picture with its position in the decoded sequence.
#[derive(Debug, Clone)]
pub struct DecodedFrame {
    /// 1 for the first picture decoded, counting up.
    pub index: u64,
    pub frame: VideoFrame,
    /// The wall clock when it was decoded: what a display measures its
    /// latency from (on one machine, the browser's clock is the same).
    pub decoded_at: std::time::SystemTime,
}

enum Item {
    Frame(PaveFrame),
    /// The stream restarted: decoding must wait for a keyframe.
    Reset,
}

/// The hand-over from the reader to the decoder: a queue the reader never blocks on.
#[derive(Default)]
struct FrameQueue {
    items: Mutex<(VecDeque<Item>, bool)>,
    ready: Condvar,
}

/// More than this many queued frames (10 s at 30 fps) means the decoder is stuck.
const QUEUE_LIMIT: usize = 300;

impl FrameQueue {
    fn lock(&self) -> MutexGuard<'_, (VecDeque<Item>, bool)> {
        self.items
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Returns the frames discarded to stay within the limit.
    fn push(&self, item: Item) -> usize {
        let mut guard = self.lock();
        let mut dropped = 0;
        if guard.0.len() >= QUEUE_LIMIT {
            dropped = guard.0.len();
            guard.0.clear();
            guard.0.push_back(Item::Reset);
        }
        guard.0.push_back(item);
        self.ready.notify_one();
        dropped
    }

    /// Everything queued, waiting for at least one item; `None` once closed.
    fn take_all(&self) -> Option<Vec<Item>> {
        let mut guard = self.lock();
        while guard.0.is_empty() && !guard.1 {
            guard = self
                .ready
                .wait(guard)
                .unwrap_or_else(|poisoned| poisoned.into_inner());
        }
        if guard.0.is_empty() {
            return None;
        }
        Some(guard.0.drain(..).collect())
    }

    fn close(&self) {
        self.lock().1 = true;
        self.ready.notify_all();
    }
}

enum Control {
    StartRecording(PathBuf, oneshot::Sender<Result<(), RecordError>>),
    StopRecording(oneshot::Sender<Result<Recording, RecordError>>),
}

/// A live video connection to one drone. Dropping it stops the stream.
#[derive(Debug)]
pub struct VideoClient {
    frames: watch::Receiver<Option<Arc<DecodedFrame>>>,
    last_index: u64,
    stats: Arc<Mutex<VideoStats>>,
    control: mpsc::Sender<Control>,
    reader: tokio::task::JoinHandle<()>,
}

impl Drop for VideoClient {
    fn drop(&mut self) {
        self.reader.abort();
    }
}

fn update(stats: &Mutex<VideoStats>, f: impl FnOnce(&mut VideoStats)) {
    f(&mut stats
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner()));
}

impl VideoClient {
    /// Starts streaming from `addr` (the drone's TCP 5555) in the background; the
    /// connection is retried until it succeeds and re-made whenever it drops.
    /// Call it inside a tokio runtime (it spawns the reader task); the decoder runs
    /// on a thread of its own.
    pub fn connect(addr: SocketAddr, options: VideoOptions) -> Result<Self, DecodeError> {
        let stats = Arc::new(Mutex::new(VideoStats::default()));
        let queue = Arc::new(FrameQueue::default());
        let (frame_tx, frames) = watch::channel(None);
        if options.decode {
            // FFmpeg contexts are not Send: the decoder is built on its own thread,
            // which reports back whether that worked.
            let (queue, stats) = (queue.clone(), stats.clone());
            let (built_tx, built_rx) = std::sync::mpsc::channel();
            std::thread::Builder::new()
                .name("ardrone-video-decode".into())
                .spawn(move || match H264Decoder::new() {
                    Ok(decoder) => {
                        let _ = built_tx.send(Ok(()));
                        decode_loop(decoder, &queue, &frame_tx, &stats);
                    }
                    Err(e) => {
                        let _ = built_tx.send(Err(e));
                    }
                })
                .map_err(|_| DecodeError::Ffmpeg(ffmpeg_next::Error::Bug))?;
            built_rx
                .recv()
                .map_err(|_| DecodeError::Ffmpeg(ffmpeg_next::Error::Bug))??;
        }
        let (control, control_rx) = mpsc::channel(4);
        let reader = tokio::spawn(read_loop(addr, options, queue, stats.clone(), control_rx));
        Ok(Self {
            frames,
            last_index: 0,
            stats,
            control,
            reader,
        })
    }

    /// The decoded pictures as they come, for a consumer that keeps its own
    /// place (and must keep up: a picture replaced before it looked is gone).
    pub fn subscribe(&self) -> watch::Receiver<Option<Arc<DecodedFrame>>> {
        let mut rx = self.frames.clone();
        rx.mark_unchanged();
        rx
    }

    /// Waits for a picture newer than the last one returned. Pictures that were
    /// replaced before this call saw them are counted in `dropped_slow_consumer`.
    pub async fn next_frame(&mut self) -> Option<Arc<DecodedFrame>> {
        self.frames.changed().await.ok()?;
        let frame = self.frames.borrow_and_update().clone()?;
        let missed = frame.index.saturating_sub(self.last_index + 1);
        if missed > 0 {
            update(&self.stats, |s| s.dropped_slow_consumer += missed);
        }
        self.last_index = frame.index;
        Some(frame)
    }

    pub fn latest(&self) -> Option<Arc<DecodedFrame>> {
        self.frames.borrow().clone()
    }

    pub fn stats(&self) -> VideoStats {
        *self
            .stats
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Starts writing the stream to `<mp4>.h264` as it arrives.
    pub async fn start_recording(&self, mp4: PathBuf) -> Result<(), RecordError> {
        let (tx, rx) = oneshot::channel();
        self.control
            .send(Control::StartRecording(mp4, tx))
            .await
            .map_err(|_| closed())?;
        rx.await.map_err(|_| closed())?
    }

    /// Stops recording and remuxes what was recorded into the MP4.
    pub async fn stop_recording(&self) -> Result<Recording, RecordError> {
        let (tx, rx) = oneshot::channel();
        self.control
            .send(Control::StopRecording(tx))
            .await
            .map_err(|_| closed())?;
        rx.await.map_err(|_| closed())?
    }
}

fn closed() -> RecordError {
    RecordError::Io {
        path: PathBuf::new(),
        cause: std::io::Error::new(std::io::ErrorKind::BrokenPipe, "video client stopped"),
    }
}

/// The decoding thread: runs until the reader closes the queue.
fn decode_loop(
    mut decoder: H264Decoder,
    queue: &FrameQueue,
    frames: &watch::Sender<Option<Arc<DecodedFrame>>>,
    stats: &Mutex<VideoStats>,
) {
    let mut started = false;
    let mut index = 0u64;
    while let Some(items) = queue.take_all() {
        let mut batch = Vec::new();
        for item in items {
            match item {
                Item::Frame(f) => batch.push(f),
                Item::Reset => {
                    batch.clear();
                    started = false;
                }
            }
        }
        // Behind by more than one frame: jump to the newest keyframe if there is one.
        let dropped = if batch.len() > 1 {
            keep_from_latest_keyframe(&mut batch)
        } else {
            0
        };
        update(stats, |s| s.dropped_behind += dropped as u64);
        for f in batch {
            if !started && !f.header.is_keyframe() {
                update(stats, |s| s.skipped_before_keyframe += 1);
                continue;
            }
            started = true;
            let errors_before = decoder.errors();
            let pictures = decoder.decode(&f.payload, f.header.frame_number, f.header.timestamp);
            let errors = decoder.errors() - errors_before;
            // Count before publishing, so a consumer never sees a picture the
            // counters do not include.
            update(stats, |s| {
                s.frames_decoded += pictures.len() as u64;
                s.decode_errors += errors;
            });
            for frame in pictures {
                index += 1;
                frames.send_replace(Some(Arc::new(DecodedFrame {
                    index,
                    frame,
                    decoded_at: std::time::SystemTime::now(),
                })));
            }
        }
    }
}

/// The socket side: connect, frame, record, queue; reconnect on any failure.
async fn read_loop(
    addr: SocketAddr,
    options: VideoOptions,
    queue: Arc<FrameQueue>,
    stats: Arc<Mutex<VideoStats>>,
    mut control: mpsc::Receiver<Control>,
) {
    /// Closes the queue however this task ends (including abort), so the decoding
    /// thread exits.
    struct CloseOnDrop(Arc<FrameQueue>);
    impl Drop for CloseOnDrop {
        fn drop(&mut self) {
            self.0.close();
        }
    }
    let _close = CloseOnDrop(queue.clone());
    let mut recorder: Option<Recorder> = None;
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let connect = tokio::time::timeout(options.connect_timeout, TcpStream::connect(addr));
        let mut stream = tokio::select! {
            result = connect => match result {
                Ok(Ok(stream)) => stream,
                _ => {
                    tokio::time::sleep(options.reconnect_delay).await;
                    continue;
                }
            },
            Some(command) = control.recv() => {
                handle_control(command, &mut recorder).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        update(&stats, |s| s.connects += 1);
        queue.push(Item::Reset);
        let mut pave = PaveDecoder::new();
        let mut garbage_seen = 0;
        loop {
            let read = tokio::time::timeout(options.stall_timeout, stream.read(&mut buf));
            let n = tokio::select! {
                result = read => match result {
                    Ok(Ok(n)) if n > 0 => n,
                    _ => break,
                },
                Some(command) = control.recv() => {
                    handle_control(command, &mut recorder).await;
                    continue;
                }
            };
            pave.push(&buf[..n]);
            while let Some(frame) = pave.next_frame() {
                if let Some(rec) = &mut recorder
                    && let Err(e) = rec.write(&frame)
                {
                    tracing::error!("recording stopped: {e}");
                    recorder = None;
                }
                let dropped = queue.push(Item::Frame(frame));
                update(&stats, |s| {
                    s.frames_received += 1;
                    s.dropped_behind += dropped as u64;
                });
            }
            let garbage = pave.stats().garbage_bytes;
            if garbage != garbage_seen {
                update(&stats, |s| s.garbage_bytes += garbage - garbage_seen);
                garbage_seen = garbage;
            }
        }
        tracing::debug!("video stream from {addr} ended; reconnecting");
        tokio::time::sleep(options.reconnect_delay).await;
    }
}

async fn handle_control(command: Control, recorder: &mut Option<Recorder>) {
    match command {
        Control::StartRecording(path, reply) => {
            let result = Recorder::create(&path).map(|r| *recorder = Some(r));
            let _ = reply.send(result);
        }
        Control::StopRecording(reply) => {
            let result = match recorder.take() {
                // Remuxing is blocking file and CPU work.
                Some(r) => tokio::task::spawn_blocking(move || r.finish())
                    .await
                    .unwrap_or(Err(RecordError::Empty)),
                None => Err(RecordError::Empty),
            };
            let _ = reply.send(result);
        }
    }
}
