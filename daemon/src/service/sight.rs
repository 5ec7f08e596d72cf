//! The follower's recogniser on a thread of its own, fed by a task of its own.
//! Stabilising, modelling the background and searching the paths take
//! milliseconds a frame and, for the verdict, longer the more was watched; run on
//! the control loop, that time would come out of the 10 ms ticks that fly both
//! drones, and a loop busy with telemetry would miss pictures (the decoder keeps
//! only the newest). Here a feeder task does nothing but wait for pictures and
//! queue them for the worker (dropping them, counted, if it falls behind); the
//! control loop only says when to watch, asks for verdicts and picks them up.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use ardrone::proto::pave::FrameSlots;
use ardrone::video::DecodedFrame;
use tokio::sync::watch;

use super::live::Live;
use vision::{CameraPose, Outcome, Recognizer};

/// Frames queued for the worker at most: a few seconds of video.
const QUEUE: usize = 90;

enum Job {
    Frame(Arc<DecodedFrame>, CameraPose),
    /// A verdict on every frame queued before it.
    Verdict,
}

/// The queue into the worker, shared by the feeder and the control loop.
#[derive(Clone)]
struct Queue {
    jobs: SyncSender<Job>,
    /// Frames lost while watching: the worker behind, or the feeder too late.
    dropped: Arc<AtomicU64>,
}

impl Queue {
    fn frame(&self, frame: Arc<DecodedFrame>, pose: CameraPose) {
        if self.jobs.try_send(Job::Frame(frame, pose)).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The recogniser's thread and its feeder.
pub struct Sight {
    queue: Option<Queue>,
    watching: Arc<AtomicBool>,
    verdicts: Arc<Mutex<Option<(u64, Outcome)>>>,
    worker: Option<JoinHandle<Recognizer>>,
    feeder: Option<tokio::task::JoinHandle<()>>,
    /// A verdict was asked for while the queue was full: ask again next time.
    verdict_owed: bool,
    taken: u64,
}

impl Sight {
    /// The worker thread alone; frames come in through [`Sight::push`].
    /// It draws what it sees for `live`'s viewers, when they want a picture.
    pub fn spawn(recognizer: Recognizer, live: Live) -> std::io::Result<Self> {
        let (jobs, rx) = mpsc::sync_channel(QUEUE);
        let verdicts = Arc::new(Mutex::new(None));
        let out = Arc::clone(&verdicts);
        let worker = std::thread::Builder::new()
            .name("recogniser".into())
            .spawn(move || work(recognizer, &rx, &out, &live))?;
        Ok(Self {
            queue: Some(Queue {
                jobs,
                dropped: Arc::new(AtomicU64::new(0)),
            }),
            watching: Arc::new(AtomicBool::new(false)),
            verdicts,
            worker: Some(worker),
            feeder: None,
            verdict_owed: false,
            taken: 0,
        })
    }

    /// The worker, fed every picture of `frames` that arrives while
    /// [`Sight::watch`] is on, with what `pose` says of the camera at that
    /// moment. Call it inside a tokio runtime.
    pub fn feeding(
        recognizer: Recognizer,
        mut frames: watch::Receiver<Option<Arc<DecodedFrame>>>,
        pose: impl Fn(&DecodedFrame) -> CameraPose + Send + 'static,
        live: Live,
    ) -> std::io::Result<Self> {
        let mut sight = Self::spawn(recognizer, live)?;
        let (Some(queue), watching) = (sight.queue.clone(), Arc::clone(&sight.watching)) else {
            unreachable!("a new sight has its queue")
        };
        sight.feeder = Some(tokio::spawn(async move {
            let mut last = None;
            while frames.changed().await.is_ok() {
                let Some(frame) = frames.borrow_and_update().clone() else {
                    continue;
                };
                let skipped = last.map_or(0, |l: u64| frame.index.saturating_sub(l + 1));
                last = Some(frame.index);
                if watching.load(Ordering::Relaxed) {
                    queue.dropped.fetch_add(skipped, Ordering::Relaxed);
                    let pose = pose(&frame);
                    queue.frame(frame, pose);
                }
            }
        }));
        Ok(sight)
    }

    /// Whether frames go to the recogniser.
    pub fn watch(&self, on: bool) {
        self.watching.store(on, Ordering::Relaxed);
    }

    /// Hands a frame over; a frame the worker has no room for is dropped.
    pub fn push(&self, frame: Arc<DecodedFrame>, pose: CameraPose) {
        if let Some(queue) = &self.queue {
            queue.frame(frame, pose);
        }
    }

    /// Asks for a verdict on everything handed over so far.
    pub fn ask(&mut self) {
        let sent = self
            .queue
            .as_ref()
            .is_some_and(|q| q.jobs.try_send(Job::Verdict).is_ok());
        self.verdict_owed = !sent;
    }

    /// The newest verdict not taken before, if one came in.
    pub fn take(&mut self) -> Option<Outcome> {
        if self.verdict_owed {
            self.ask();
        }
        let newest = self.verdicts.lock().unwrap_or_else(|p| p.into_inner());
        match &*newest {
            Some((n, outcome)) if *n > self.taken => {
                self.taken = *n;
                Some(outcome.clone())
            }
            _ => None,
        }
    }

    /// Frames lost while watching.
    pub fn dropped(&self) -> u64 {
        self.queue
            .as_ref()
            .map_or(0, |q| q.dropped.load(Ordering::Relaxed))
    }

    /// Stops the feeder and waits for the worker to finish what it was given; its
    /// recogniser, for the round's debug images (`None` if the worker died).
    pub fn finish(mut self) -> Option<Recognizer> {
        self.close();
        self.worker.take()?.join().ok()
    }

    fn close(&mut self) {
        if let Some(feeder) = self.feeder.take() {
            feeder.abort();
        }
        self.queue.take();
    }
}

impl std::fmt::Debug for Sight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sight")
            .field("watching", &self.watching.load(Ordering::Relaxed))
            .field("taken", &self.taken)
            .field("dropped", &self.dropped())
            .finish_non_exhaustive()
    }
}

impl Drop for Sight {
    fn drop(&mut self) {
        // The worker ends once its queue is closed; it is not waited for here.
        self.close();
    }
}

fn work(
    mut recognizer: Recognizer,
    queue: &Receiver<Job>,
    out: &Mutex<Option<(u64, Outcome)>>,
    live: &Live,
) -> Recognizer {
    let mut verdicts = 0;
    // Frames lost on the way (the link, the decoder, this queue) are holes in
    // the camera's time, not time that never passed: a waggle's runs are timed
    // by frames.
    let mut slots = FrameSlots::new(recognizer.frame_rate());
    while let Ok(job) = queue.recv() {
        match job {
            Job::Frame(frame, pose) => {
                let Some(missed) = slots.place(frame.frame.timestamp_ms) else {
                    continue;
                };
                recognizer.lost(missed);
                recognizer.push_seen_from(&frame.frame.image, pose);
                // Drawn only once the last picture was taken, so a slow or
                // stalled page never makes the recogniser draw more.
                if live.overlay_wanted() {
                    let mut picture = image::RgbImage::new(0, 0);
                    if recognizer.overlay(&mut picture) {
                        live.overlay(picture, frame.index, frame.decoded_at);
                    }
                }
            }
            Job::Verdict => {
                let outcome = recognizer.outcome();
                verdicts += 1;
                *out.lock().unwrap_or_else(|p| p.into_inner()) = Some((verdicts, outcome));
            }
        }
    }
    recognizer
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardrone::video::h264::VideoFrame;
    use vision::synth::{Shape, synthetic_video};
    use vision::{Method, Pattern};

    /// A picture of a stream that stamps no time.
    fn decoded(index: u64, image: image::RgbImage) -> Arc<DecodedFrame> {
        stamped(index, 0, image)
    }

    fn stamped(index: u64, timestamp_ms: u32, image: image::RgbImage) -> Arc<DecodedFrame> {
        Arc::new(DecodedFrame {
            index,
            frame: VideoFrame {
                number: index as u32,
                timestamp_ms,
                image,
            },
            decoded_at: std::time::SystemTime::now(),
        })
    }

    fn verdict(sight: &mut Sight) -> Outcome {
        sight.ask();
        loop {
            if let Some(o) = sight.take() {
                return o;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn the_feeder_passes_on_what_arrives_while_watching_only() {
        let (tx, rx) = watch::channel(None);
        let mut sight = Sight::feeding(
            Recognizer::new(Method::Robust),
            rx,
            |_: &DecodedFrame| CameraPose::default(),
            Live::default(),
        )
        .unwrap();
        let video = synthetic_video(Shape::Triangle, 160, 120, 220, 5);
        // 40 pictures come before the follower watches, then the dance.
        let before = std::iter::repeat_n(video[0].clone(), 40);
        for (i, image) in before.chain(video).enumerate() {
            sight.watch(i >= 40);
            tx.send_replace(Some(decoded(i as u64 + 1, image)));
            // As the drone streams: a picture at a time, with time between.
            tokio::time::sleep(std::time::Duration::from_millis(8)).await;
        }
        let o = tokio::task::block_in_place(|| verdict(&mut sight));
        assert_eq!(o.frames + sight.dropped(), 220, "{o:?}");
        assert_eq!(o.pattern, Pattern::Triangle, "{o:?}");
        // Taken once.
        assert!(sight.take().is_none());
        let recognizer = sight.finish().unwrap();
        assert_eq!(recognizer.outcome().frames, o.frames);
    }

    #[test]
    fn frames_lost_on_the_way_are_holes_in_the_recognisers_time() {
        let (jobs, queue) = mpsc::sync_channel(200);
        let video = synthetic_video(Shape::Circle, 160, 120, 150, 3);
        for (i, image) in video.into_iter().enumerate() {
            // Five in a row never came, and every tenth later on.
            if (50..55).contains(&i) || (i > 60 && i.is_multiple_of(10)) {
                continue;
            }
            let at = 40_000 + i as u32 * 100 / 3;
            jobs.send(Job::Frame(
                stamped(i as u64, at, image),
                CameraPose::default(),
            ))
            .unwrap();
        }
        drop(jobs);
        let o = work(
            Recognizer::new(Method::Robust),
            &queue,
            &Mutex::new(None),
            &Live::default(),
        )
        .outcome();
        let lost = o.pipeline.unwrap().lost;
        assert_eq!(lost, 5 + 8, "{o:?}");
        assert_eq!(o.frames + lost, 150, "{o:?}");
    }

    #[test]
    fn a_full_queue_drops_frames_and_still_owes_the_verdict() {
        let (jobs, rx) = mpsc::sync_channel(1);
        let mut sight = Sight {
            queue: Some(Queue {
                jobs,
                dropped: Arc::new(AtomicU64::new(0)),
            }),
            watching: Arc::new(AtomicBool::new(true)),
            verdicts: Arc::new(Mutex::new(None)),
            worker: None,
            feeder: None,
            verdict_owed: false,
            taken: 0,
        };
        let frame = decoded(1, image::RgbImage::new(8, 8));
        sight.push(Arc::clone(&frame), CameraPose::default());
        sight.push(frame, CameraPose::default());
        assert_eq!(sight.dropped(), 1);
        sight.ask();
        assert!(sight.verdict_owed);
        // The worker takes the queued frame: the owed verdict goes out next time.
        assert!(matches!(rx.recv(), Ok(Job::Frame(..))));
        assert!(sight.take().is_none());
        assert!(!sight.verdict_owed);
        assert!(matches!(rx.recv(), Ok(Job::Verdict)));
    }
}
