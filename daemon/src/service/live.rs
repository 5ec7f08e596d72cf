//! What the dashboard shows live, published by whoever flies (the daemon's
//! runner, the demo) and read by the dashboard's streams. Publishing never
//! waits on a browser: every channel here keeps only the newest value (or a
//! bounded backlog of events that a slow reader loses first), and the
//! recogniser draws its picture only when the last one was taken.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

use ardrone::video::DecodedFrame;
use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;
use bytes::Bytes;
use image::RgbImage;
use serde::Serialize;
use tokio::sync::{Notify, broadcast, watch};

/// Events a dashboard may fall behind by before it loses the oldest.
const EVENT_BACKLOG: usize = 256;
/// The recogniser's pictures win over the camera's raw ones for this long after
/// the last: while the follower watches, the page shows what it makes of it.
const OVERLAY_HOLD: Duration = Duration::from_millis(500);
/// JPEG quality of the live video: sharp enough for the overlay's thin lines.
const JPEG_QUALITY: u8 = 80;

/// One picture of the follower's eye, ready to send.
#[derive(Debug)]
pub struct EyeFrame {
    pub jpeg: Bytes,
    pub meta: EyeMeta,
}

/// What the page is told of a picture.
#[derive(Debug, Clone, Serialize)]
pub struct EyeMeta {
    /// The decoder's picture number.
    pub index: u64,
    /// When it was decoded, milliseconds since the UNIX epoch: the page's
    /// latency is measured from here.
    pub decoded_at_ms: f64,
    /// `camera` (raw video) or `recogniser` (the stabilised frame, its
    /// foreground and tracks).
    pub source: &'static str,
    pub width: u32,
    pub height: u32,
}

/// A picture waiting to be encoded.
#[derive(Debug)]
enum Picture {
    /// The decoder's own picture, shared rather than copied.
    Camera(Arc<DecodedFrame>),
    /// What the recogniser drew of the frame decoded at `decoded_at`.
    Recogniser {
        image: RgbImage,
        index: u64,
        decoded_at: SystemTime,
    },
}

impl Picture {
    fn image(&self) -> &RgbImage {
        match self {
            Self::Camera(frame) => &frame.frame.image,
            Self::Recogniser { image, .. } => image,
        }
    }

    fn index(&self) -> u64 {
        match self {
            Self::Camera(frame) => frame.index,
            Self::Recogniser { index, .. } => *index,
        }
    }

    fn decoded_at(&self) -> SystemTime {
        match self {
            Self::Camera(frame) => frame.decoded_at,
            Self::Recogniser { decoded_at, .. } => *decoded_at,
        }
    }

    fn source(&self) -> &'static str {
        match self {
            Self::Camera(_) => "camera",
            Self::Recogniser { .. } => "recogniser",
        }
    }
}

/// The drones' positions on the map, metres north and east of the follower's
/// first take-off point.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Positions {
    /// By each drone's own dead reckoning, by name.
    pub estimated: Vec<(String, [f64; 3])>,
    /// The simulator's ground truth, where there is one (the demo).
    pub truth: Vec<(String, [f64; 3])>,
}

type TruthFn = dyn Fn() -> Vec<(String, [f64; 3])> + Send + Sync;

/// The dashboard's sources. Cheap to clone; a default one has no viewer and
/// costs nothing to publish to.
#[derive(Clone)]
pub struct Live {
    inner: Arc<Inner>,
}

struct Inner {
    eye: watch::Sender<Option<Arc<EyeFrame>>>,
    /// The newest recogniser picture not yet encoded.
    overlay: Mutex<Option<Picture>>,
    overlay_ready: Notify,
    /// The encoder took the last overlay: the recogniser may draw the next.
    overlay_wanted: AtomicBool,
    /// Open eye streams.
    viewers: AtomicUsize,
    events: broadcast::Sender<Arc<str>>,
    /// The drones' own estimates, as last published.
    estimated: Mutex<Vec<(String, [f64; 3])>>,
    truth: Mutex<Option<Arc<TruthFn>>>,
}

impl Default for Live {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live")
            .field("viewers", &self.viewers())
            .finish_non_exhaustive()
    }
}

impl Live {
    pub fn new() -> Self {
        Self {
            inner: Arc::new(Inner {
                eye: watch::channel(None).0,
                overlay: Mutex::new(None),
                overlay_ready: Notify::new(),
                overlay_wanted: AtomicBool::new(true),
                viewers: AtomicUsize::new(0),
                events: broadcast::channel(EVENT_BACKLOG).0,
                estimated: Mutex::new(Vec::new()),
                truth: Mutex::new(None),
            }),
        }
    }

    pub fn viewers(&self) -> usize {
        self.inner.viewers.load(Ordering::Relaxed)
    }

    /// A viewer of the eye: the pictures, newest only. Counted while held.
    pub fn view(&self) -> Viewer {
        self.inner.viewers.fetch_add(1, Ordering::Relaxed);
        Viewer {
            live: self.clone(),
            frames: self.inner.eye.subscribe(),
        }
    }

    /// Whether the recogniser should draw a picture now: someone watches and
    /// the last one was taken.
    pub fn overlay_wanted(&self) -> bool {
        self.viewers() > 0 && self.inner.overlay_wanted.load(Ordering::Relaxed)
    }

    /// The recogniser's picture of `frame` (see [`Live::overlay_wanted`]).
    pub fn overlay(&self, image: RgbImage, index: u64, decoded_at: SystemTime) {
        self.inner.overlay_wanted.store(false, Ordering::Relaxed);
        *lock(&self.inner.overlay) = Some(Picture::Recogniser {
            image,
            index,
            decoded_at,
        });
        self.inner.overlay_ready.notify_one();
    }

    /// One `events.jsonl` line, as written.
    pub fn event(&self, line: &str) {
        // No receiver is no error: nobody is watching.
        let _ = self.inner.events.send(Arc::from(line));
    }

    pub fn events(&self) -> broadcast::Receiver<Arc<str>> {
        self.inner.events.subscribe()
    }

    /// The drones' estimated positions (every control tick: it only stores).
    pub fn set_estimated(&self, estimated: Vec<(String, [f64; 3])>) {
        *lock(&self.inner.estimated) = estimated;
    }

    /// The positions for the map: the estimates, and the truth (asked of the
    /// simulator now, only when a page reads them) if there is one.
    pub fn positions(&self) -> Positions {
        let truth = lock(&self.inner.truth).clone();
        Positions {
            estimated: lock(&self.inner.estimated).clone(),
            truth: truth.map(|f| f()).unwrap_or_default(),
        }
    }

    /// Where the simulator says the drones truly are (the demo sets it).
    pub fn set_truth(&self, truth: impl Fn() -> Vec<(String, [f64; 3])> + Send + Sync + 'static) {
        *lock(&self.inner.truth) = Some(Arc::new(truth));
    }

    /// Encodes the follower's eye for viewers until `frames` closes: the
    /// recogniser's pictures while it draws them, the camera's otherwise. One
    /// picture is encoded at a time, the newest; with no viewer nothing is.
    pub async fn show(&self, mut frames: watch::Receiver<Option<Arc<DecodedFrame>>>) {
        let mut last_overlay: Option<std::time::Instant> = None;
        loop {
            let picture = tokio::select! {
                changed = frames.changed() => {
                    if changed.is_err() {
                        return;
                    }
                    let newest = frames.borrow_and_update().clone();
                    let recent = last_overlay.is_some_and(|t| t.elapsed() < OVERLAY_HOLD);
                    let Some(frame) = newest.filter(|_| self.viewers() > 0 && !recent) else {
                        continue;
                    };
                    Picture::Camera(frame)
                }
                () = self.inner.overlay_ready.notified() => {
                    let Some(picture) = lock(&self.inner.overlay).take() else {
                        continue;
                    };
                    last_overlay = Some(std::time::Instant::now());
                    picture
                }
            };
            let encoded = tokio::task::spawn_blocking(move || encode(&picture)).await;
            self.inner.overlay_wanted.store(true, Ordering::Relaxed);
            match encoded {
                Ok(Ok(frame)) => {
                    self.inner.eye.send_replace(Some(Arc::new(frame)));
                }
                Ok(Err(e)) => tracing::warn!("dashboard: cannot encode a picture: {e}"),
                Err(_) => return,
            }
        }
    }
}

/// An open eye stream.
#[derive(Debug)]
pub struct Viewer {
    live: Live,
    frames: watch::Receiver<Option<Arc<EyeFrame>>>,
}

impl Viewer {
    /// The next picture newer than the last one taken; `None` once the source
    /// is gone.
    pub async fn next(&mut self) -> Option<Arc<EyeFrame>> {
        loop {
            self.frames.changed().await.ok()?;
            if let Some(frame) = self.frames.borrow_and_update().clone() {
                return Some(frame);
            }
        }
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.live.inner.viewers.fetch_sub(1, Ordering::Relaxed);
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn encode(picture: &Picture) -> image::ImageResult<EyeFrame> {
    let (width, height) = picture.image().dimensions();
    let mut jpeg = Vec::with_capacity((width * height / 4) as usize);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, JPEG_QUALITY)
        .encode_image(picture.image())?;
    let decoded_at_ms = picture
        .decoded_at()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1000.0);
    Ok(EyeFrame {
        jpeg: Bytes::from(jpeg),
        meta: EyeMeta {
            index: picture.index(),
            decoded_at_ms,
            source: picture.source(),
            width,
            height,
        },
    })
}

impl EyeFrame {
    /// The picture as the page's event stream carries it: the metadata's
    /// fields and `jpeg`, the JPEG in base64.
    pub fn to_json(&self) -> serde_json::Value {
        let mut value = serde_json::to_value(&self.meta).unwrap_or_default();
        value["jpeg"] = BASE64.encode(&self.jpeg).into();
        value
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardrone::video::h264::VideoFrame;

    fn decoded(index: u64) -> Arc<DecodedFrame> {
        Arc::new(DecodedFrame {
            index,
            frame: VideoFrame {
                number: index as u32,
                timestamp_ms: 0,
                image: RgbImage::from_pixel(64, 36, image::Rgb([index as u8, 90, 200])),
            },
            decoded_at: SystemTime::now(),
        })
    }

    fn parse(frame: &EyeFrame) -> (serde_json::Value, image::RgbImage) {
        let mut json = frame.to_json();
        let jpeg = BASE64.decode(json["jpeg"].as_str().unwrap()).unwrap();
        json.as_object_mut().unwrap().remove("jpeg");
        let image = image::load_from_memory(&jpeg).unwrap().to_rgb8();
        (json, image)
    }

    /// A live view encoding the camera's pictures sent on the returned channel.
    fn showing() -> (
        Live,
        watch::Sender<Option<Arc<DecodedFrame>>>,
        tokio::task::JoinHandle<()>,
    ) {
        let live = Live::new();
        let (tx, rx) = watch::channel(None);
        let shown = tokio::spawn({
            let live = live.clone();
            async move { live.show(rx).await }
        });
        (live, tx, shown)
    }

    #[tokio::test]
    async fn a_viewer_sees_the_camera_then_the_recogniser_and_nothing_is_encoded_unwatched() {
        let (live, tx, shown) = showing();
        // Unwatched: nothing is encoded and the recogniser is not asked to draw.
        tx.send_replace(Some(decoded(1)));
        tokio::task::yield_now().await;
        assert!(!live.overlay_wanted());
        assert!(live.inner.eye.borrow().is_none());

        let mut viewer = live.view();
        assert_eq!(live.viewers(), 1);
        tx.send_replace(Some(decoded(2)));
        let frame = tokio::time::timeout(Duration::from_secs(5), viewer.next())
            .await
            .unwrap()
            .unwrap();
        let (meta, image) = parse(&frame);
        assert_eq!(meta["index"], 2);
        assert_eq!(meta["source"], "camera");
        assert_eq!(image.dimensions(), (64, 36));
        assert!(meta["decoded_at_ms"].as_f64().unwrap() > 1.6e12);

        // The recogniser draws once asked, and is not asked again until taken.
        assert!(live.overlay_wanted());
        live.overlay(
            RgbImage::from_pixel(32, 18, image::Rgb([255, 0, 0])),
            3,
            SystemTime::now(),
        );
        assert!(!live.overlay_wanted());
        let frame = tokio::time::timeout(Duration::from_secs(5), viewer.next())
            .await
            .unwrap()
            .unwrap();
        assert_eq!(frame.meta.source, "recogniser");
        assert_eq!((frame.meta.width, frame.meta.height), (32, 18));
        assert!(live.overlay_wanted());
        // While the recogniser draws, the camera's pictures are not shown.
        tx.send_replace(Some(decoded(4)));
        tokio::task::yield_now().await;
        assert_eq!(live.inner.eye.borrow().as_ref().unwrap().meta.index, 3);

        drop(viewer);
        assert_eq!(live.viewers(), 0);
        assert!(!live.overlay_wanted());
        drop(tx);
        tokio::time::timeout(Duration::from_secs(5), shown)
            .await
            .unwrap()
            .unwrap();
    }

    #[tokio::test]
    async fn a_viewer_that_never_reads_holds_nothing_up() {
        let (live, tx, shown) = showing();
        let stalled = live.view();
        // Pictures keep coming; the stalled viewer's channel keeps only the
        // newest, and the recogniser is asked to draw again after each encode.
        for index in 1..=50 {
            tx.send_replace(Some(decoded(index)));
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        let newest = tokio::time::timeout(Duration::from_secs(5), async {
            loop {
                if let Some(frame) = live
                    .inner
                    .eye
                    .borrow()
                    .as_ref()
                    .filter(|f| f.meta.index == 50)
                {
                    return frame.meta.index;
                }
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
        })
        .await
        .unwrap();
        assert_eq!(newest, 50);
        assert!(live.overlay_wanted());
        drop(stalled);
        drop(tx);
        shown.await.unwrap();
    }

    #[test]
    fn events_reach_each_subscriber_and_publishing_to_none_is_fine() {
        let live = Live::new();
        live.event(r#"{"event":"nobody"}"#);
        let mut events = live.events();
        live.event(r#"{"event":"round_start"}"#);
        assert_eq!(&*events.try_recv().unwrap(), r#"{"event":"round_start"}"#);
        assert!(events.try_recv().is_err());
    }

    #[test]
    fn positions_carry_the_truth_when_there_is_one() {
        let live = Live::new();
        live.set_estimated(vec![("alpha".into(), [5.0, 0.0, 1.7])]);
        assert!(live.positions().truth.is_empty());
        live.set_truth(|| vec![("alpha".into(), [5.1, 0.1, 1.6])]);
        let now = live.positions();
        assert_eq!(now.estimated[0].1, [5.0, 0.0, 1.7]);
        assert_eq!(now.truth[0].1, [5.1, 0.1, 1.6]);
    }
}
