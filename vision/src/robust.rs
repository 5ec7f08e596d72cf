//! The robust recogniser: each frame is stabilised (the follower's sway measured
//! from the background and, where known, its attitude) and warped into one
//! reference view; a MOG2-style model there gives the foreground; a 5×5 majority
//! cleans it; every moving blob is tracked (several at once, coasting through
//! occlusions); the track whose path is most dance-like is classified. The tracked
//! blobs' neighbourhoods are frozen in the background model, so a drone pausing at
//! a vertex stays foreground.

use image::{GrayImage, RgbImage};

use crate::background::mog2::{Mog2, Mog2Config, Rect, Roles, to_gray};
use crate::filter::MajorityFilter;
use crate::mask::Mask;
use crate::paths::{Decision, Detections, PathConfig, WaggleView, decide};
use crate::stabilise::warp::{halve_into, warp_into};
use crate::stabilise::{Attitude, Stabiliser, StabiliserConfig};
use crate::tracking::{MultiTracker, Track, TrackerConfig, blobs, mark_clipped};
use crate::trajectory::{Classification, ClassifierConfig, TrackPoint};
use crate::waggle::WaggleConfig;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustConfig {
    pub background: Mog2Config,
    pub tracker: TrackerConfig,
    pub paths: PathConfig,
    /// Ego-motion compensation; `None` for a camera known to be fixed.
    pub stabiliser: Option<StabiliserConfig>,
    /// The background model and everything on its masks work on the frame
    /// reduced by this factor each way (1 or 2). At 2 they see a quarter of
    /// the pixels, each the mean of four: the pipeline runs about 2.4 times as
    /// fast, but a dancer under ~30 px wide breaks up (field dev seeds 1 and 2:
    /// 174/192 against 178/192) and a waggle beside a pillar goes unread (test
    /// seed 26: 57/72 against 69/72; docs/vision.md), so 1 is the default.
    /// Blobs are reported in the frame's own pixels either way: the tracks and
    /// paths do not depend on it.
    pub detect_scale: usize,
    /// The majority filter's radius at the detection scale: 2 (5×5) keeps a
    /// distant drone seen edge-on, a few pixels tall, which the paper's 7×7
    /// erases.
    pub filter_radius: usize,
    pub classifier: ClassifierConfig,
    /// Where the dancer is expected, as fractions of the frame's width and height
    /// (a follower facing the forager: the middle). Among dance-like tracks the
    /// nearest to it wins. `None`: no preference.
    pub expect_at: Option<[f64; 2]>,
    /// A frame whose foreground covers more than this share of the pixels seen
    /// is not believed (an exposure jump, a failed alignment): tracks coast.
    pub max_foreground: f64,
    /// Reading waggle dances; `None`: shapes only.
    pub waggle: Option<WaggleConfig>,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self {
            background: Mog2Config::default(),
            tracker: TrackerConfig::default(),
            paths: PathConfig::default(),
            stabiliser: Some(StabiliserConfig::default()),
            waggle: Some(WaggleConfig::default()),
            detect_scale: 1,
            filter_radius: 2,
            classifier: ClassifierConfig::default(),
            expect_at: None,
            max_foreground: 0.05,
        }
    }
}

/// The most frames [`RobustPipeline::lost`] counts at once: ten seconds of an
/// AR.Drone's video (a longer stall is no gap a waggle's run is read across,
/// and a caller's absurd count must not move the clock by years).
pub const MOST_LOST_AT_ONCE: u64 = 300;

/// How the pipeline saw its frames.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PipelineStats {
    pub frames: u64,
    /// Frames the image alignment succeeded on (the rest used a prediction).
    pub aligned: u64,
    /// Frames not believed (see [`RobustConfig::max_foreground`]).
    pub flooded: u64,
    pub keyframes: u64,
    /// Tracks started.
    pub tracks: u64,
    /// Frames the camera took that never came (see [`RobustPipeline::lost`]):
    /// their time went by with nothing seen.
    pub lost: u64,
}

/// The robust pipeline's first stage: each frame stabilised into the canvas. It
/// depends on nothing the later stages learn, so it may run ahead on another
/// thread (the one decoding, say) and hand over [`Stabilised`] frames.
#[derive(Debug, Clone)]
pub struct FrontEnd {
    /// The frame size, fixed by the first frame.
    size: Option<(u32, u32)>,
    stabiliser: Option<Stabiliser>,
    /// See [`RobustConfig::detect_scale`].
    scale: usize,
    /// The frame reduced to the detection scale (scratch).
    reduced: GrayImage,
}

/// A frame as the background model sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Stabilised {
    /// The frame warped into the canvas (the frame itself without stabilisation),
    /// at the detection scale.
    pub canvas: GrayImage,
    /// The frame's own size (the canvas's is this divided by the detection
    /// scale, rounded down).
    pub frame_size: (u32, u32),
    /// Which canvas pixels the frame covers (`None`: all).
    pub valid: Option<Vec<u8>>,
    /// The image alignment succeeded.
    pub aligned: bool,
    /// The frame became a keyframe.
    pub rekeyed: bool,
    /// How far the frame's view is turned clockwise from the canvas's, radians.
    pub turn: f64,
    /// The camera's roll (right side down) when the frame was taken, if known.
    pub camera_roll: Option<f64>,
    /// What the camera's own movement did to the watched drone's image, if
    /// known (see [`CameraPose::parallax`]).
    pub parallax: Option<[f64; 2]>,
}

/// What the camera's own drone knew of it when a frame was taken (a live
/// follower's navdata and dead reckoning); a file's frames know nothing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraPose {
    /// Its attitude: the stabiliser starts from it, and gravity's up is the
    /// canvas's first roll.
    pub attitude: Option<Attitude>,
    /// How far its own movement across the line of sight, since some fixed
    /// moment, has shifted the watched drone's image: pixels right and down.
    /// The stabiliser aligns the far background, which a camera drifting
    /// sideways hardly moves; a dancer 5 m off moves `f · Δ / 5 m`, and a
    /// follower drifting 5 cm across a 1.2 m waggle run turns it by 2.4°. The
    /// waggle reader takes it out.
    pub parallax: Option<[f64; 2]>,
}

impl Stabilised {
    /// An empty frame, to fill with [`FrontEnd::process_into`].
    pub fn blank(width: u32, height: u32) -> Self {
        Self {
            canvas: GrayImage::new(width, height),
            frame_size: (width, height),
            valid: None,
            aligned: false,
            rekeyed: false,
            turn: 0.0,
            camera_roll: None,
            parallax: None,
        }
    }
}

impl FrontEnd {
    /// A front end that stabilises with `config` (`None`: a fixed camera) into
    /// a canvas reduced by `scale` each way (see [`RobustConfig::detect_scale`]).
    pub fn new(config: Option<StabiliserConfig>, scale: usize) -> Self {
        assert!((1..=2).contains(&scale), "detection scale {scale}: 1 or 2");
        Self {
            size: None,
            stabiliser: config.map(Stabiliser::new),
            scale,
            reduced: GrayImage::new(0, 0),
        }
    }

    /// A front end for a pipeline of `config`.
    pub fn for_config(config: &RobustConfig) -> Self {
        Self::new(config.stabiliser, config.detect_scale)
    }

    /// Stabilises one grey frame, taken from `pose`, into `out` (reusing its
    /// buffers).
    pub fn process_into(&mut self, frame: &GrayImage, pose: CameraPose, out: &mut Stabilised) {
        let attitude = pose.attitude;
        assert_eq!(
            *self.size.get_or_insert(frame.dimensions()),
            frame.dimensions(),
            "frame size changed"
        );
        out.frame_size = frame.dimensions();
        let reduced = if self.scale == 2 {
            halve_into(frame, &mut self.reduced);
            &self.reduced
        } else {
            frame
        };
        match &mut self.stabiliser {
            Some(stabiliser) => {
                // Aligned at the frame's own resolution (its pyramid), warped at
                // the detection scale.
                let motion = stabiliser.push(frame, attitude);
                let valid = out.valid.get_or_insert_with(Vec::new);
                let map = if self.scale == 1 {
                    motion.frame_from_canvas
                } else {
                    motion.frame_from_canvas.rescaled(1.0 / self.scale as f64)
                };
                warp_into(reduced, &map, &mut out.canvas, valid);
                out.aligned = motion.aligned;
                out.rekeyed = motion.rekeyed;
                let centre = [
                    f64::from(frame.width()) / 2.0,
                    f64::from(frame.height()) / 2.0,
                ];
                out.turn = motion.frame_from_canvas.rotation_and_scale_at(centre).0;
            }
            None => {
                out.canvas.clone_from(reduced);
                out.valid = None;
                out.aligned = true;
                out.rekeyed = false;
                out.turn = 0.0;
            }
        }
        out.camera_roll = attitude.map(|a| a.roll);
        out.parallax = pose.parallax;
    }

    pub fn process(&mut self, frame: &GrayImage, pose: CameraPose) -> Stabilised {
        let mut out = Stabilised::blank(0, 0);
        self.process_into(frame, pose, &mut out);
        out
    }
}

/// The robust pipeline, fed one frame at a time.
#[derive(Debug, Clone)]
pub struct RobustPipeline {
    config: RobustConfig,
    /// The frames' size: tracks and paths are in their pixels.
    width: usize,
    height: usize,
    /// The canvas's at the detection scale: the background model's and the
    /// masks' (see [`RobustConfig::detect_scale`]).
    detect_size: (usize, usize),
    /// The tracker's blob rules at the detection scale.
    blob_rules: TrackerConfig,
    front: FrontEnd,
    /// The last frame handed to the later stages.
    current: Stabilised,
    background: Mog2,
    filter: MajorityFilter,
    gray: GrayImage,
    raw: Mask,
    filtered: Mask,
    fused: Mask,
    /// Per pixel, a running share of recent frames it was foreground in (256 =
    /// always), and from it the pixels to absorb next frame.
    heat: Vec<u16>,
    absorb: Vec<u8>,
    tracker: MultiTracker,
    /// Every frame's blobs, for the decision.
    detections: Detections,
    stats: PipelineStats,
    tilt: Tilt,
    /// The camera's clock: the newest frame's slot, and every frame's (the
    /// decision times the waggle by it once a frame was lost, see
    /// [`RobustPipeline::lost`]).
    slot: u64,
    clock: Vec<u64>,
    /// Every frame's parallax, where the camera knew it (see
    /// [`CameraPose::parallax`]).
    parallax: Vec<Option<[f64; 2]>>,
}

/// What is known of the canvas's tilt from gravity (see [`RobustPipeline::tilt`]).
#[derive(Debug, Clone, Copy, Default)]
struct Tilt {
    /// The first frame's camera roll, if its attitude was known.
    first_roll: Option<f64>,
    /// The sum and count of aligned frames' turns from the canvas.
    turns: f64,
    aligned: u64,
}

/// Foreground this often (of 256, about 37 %) over the last second or so,
/// outside a moving track, is something that stays put: the background takes it
/// in. A dancer crossing a pixel lights it for a few frames a lap.
const HOT: u16 = 96;

impl RobustPipeline {
    pub fn new(width: usize, height: usize) -> Self {
        Self::with_config(width, height, RobustConfig::default())
    }

    pub fn with_config(width: usize, height: usize, config: RobustConfig) -> Self {
        // Refuses a detection scale other than 1 or 2.
        let front = FrontEnd::for_config(&config);
        let s = config.detect_scale;
        let (dw, dh) = (width / s, height / s);
        let blob_rules = TrackerConfig {
            min_blob_area: config.tracker.min_blob_area.div_ceil(s * s),
            merge_gap: config.tracker.merge_gap.div_ceil(s),
            ..config.tracker
        };
        Self {
            config,
            width,
            height,
            detect_size: (dw, dh),
            blob_rules,
            front,
            current: Stabilised::blank(dw as u32, dh as u32),
            background: Mog2::new(dw, dh, config.background),
            filter: MajorityFilter::with_radius(config.filter_radius),
            gray: GrayImage::new(width as u32, height as u32),
            raw: Mask::new(dw, dh),
            filtered: Mask::new(dw, dh),
            fused: Mask::new(dw, dh),
            heat: vec![0; dw * dh],
            absorb: vec![0; dw * dh],
            tracker: MultiTracker::new(config.tracker),
            detections: Detections::default(),
            stats: PipelineStats::default(),
            tilt: Tilt::default(),
            slot: 0,
            clock: Vec::new(),
            parallax: Vec::new(),
        }
    }

    /// A first stage like this pipeline's own, to run elsewhere (another
    /// thread) and feed [`RobustPipeline::push_stabilised`].
    pub fn front_end(&self) -> FrontEnd {
        FrontEnd::for_config(&self.config)
    }

    pub fn push(&mut self, frame: &RgbImage) {
        let mut gray = std::mem::take(&mut self.gray);
        to_gray(frame, &mut gray);
        self.push_luma(&gray, CameraPose::default());
        self.gray = gray;
    }

    /// One grey frame (a decoder's luma plane), with what was known of the
    /// camera when it was taken.
    pub fn push_luma(&mut self, frame: &GrayImage, pose: CameraPose) {
        let mut current = std::mem::replace(&mut self.current, Stabilised::blank(0, 0));
        self.front.process_into(frame, pose, &mut current);
        self.detect(current);
    }

    /// One frame stabilised by a [`FrontEnd`] (see [`RobustPipeline::front_end`]).
    pub fn push_stabilised(&mut self, frame: Stabilised) {
        let (dw, dh) = self.detect_size;
        assert_eq!(
            (frame.frame_size, frame.canvas.dimensions()),
            (
                (self.width as u32, self.height as u32),
                (dw as u32, dh as u32)
            ),
            "frame size changed, or another detection scale"
        );
        self.detect(frame);
    }

    /// `frames` frames the camera took that never came (a stream that lost
    /// them, by its timestamps): their time goes by, so what is timed (a
    /// waggle's swing and runs) keeps the camera's clock. Nothing else counts
    /// them: the tracks and the shapes see the frames as they came. Before the
    /// first frame there is no time to keep; more than [`MOST_LOST_AT_ONCE`]
    /// at once are that many.
    pub fn lost(&mut self, frames: u64) {
        if self.stats.frames == 0 {
            return;
        }
        let frames = frames.min(MOST_LOST_AT_ONCE);
        self.stats.lost += frames;
        self.slot += frames;
    }

    /// The later stages: background model, filter, blobs, tracks.
    fn detect(&mut self, frame: Stabilised) {
        if self.stats.frames == 0 {
            self.tilt.first_roll = frame.camera_roll;
        }
        if frame.aligned {
            self.tilt.turns += frame.turn;
            self.tilt.aligned += 1;
        }
        if self.stats.frames > 0 {
            self.slot += 1;
        }
        self.clock.push(self.slot);
        self.parallax.push(frame.parallax);
        self.current = frame;
        self.stats.frames += 1;
        self.stats.aligned += u64::from(self.current.aligned);
        self.stats.keyframes += u64::from(self.current.rekeyed);
        let frozen = self.tracker.freeze_regions(self.width, self.height);
        let frozen = self.to_detection(&frozen);
        let (dw, dh) = self.detect_size;
        let valid = self.current.valid.as_deref();
        let roles = Roles {
            valid,
            frozen: &frozen,
            absorb: Some(&self.absorb),
        };
        self.background
            .apply_within(&self.current.canvas, &roles, &mut self.raw);
        if self.background.warming_up() {
            // Nothing to track yet; the tracker's frames still count with ours.
            self.tracker.update(None);
            self.detections.push(None, &self.config.paths);
            return;
        }
        self.filter.apply(&self.raw, &mut self.filtered);
        let seen = valid.map_or(dw * dh, |v| v.iter().map(|&b| usize::from(b)).sum());
        if self.filtered.count() as f64 > self.config.max_foreground * seen as f64 {
            self.stats.flooded += 1;
            self.tracker.update(None);
            self.detections.push(None, &self.config.paths);
            return;
        }
        self.fused.or_assign(&self.filtered);
        self.update_heat(&frozen);
        let mut found = blobs(&self.filtered, &self.blob_rules);
        let valid = self.current.valid.as_deref();
        mark_clipped(&mut found, dw, dh, valid);
        let s = self.config.detect_scale;
        if s > 1 {
            for blob in &mut found {
                *blob = blob.scaled(s);
            }
        }
        let newest = |t: &MultiTracker| t.tracks().iter().map(|t| t.id).max().unwrap_or(0);
        let before = newest(&self.tracker);
        self.tracker.update(Some(&found));
        self.detections.push(Some(&found), &self.config.paths);
        self.stats.tracks += u64::from(newest(&self.tracker).saturating_sub(before));
    }

    /// Frame rectangles at the detection scale (each covering the pixels whose
    /// area it touches).
    fn to_detection(&self, frame: &[Rect]) -> Vec<Rect> {
        let s = self.config.detect_scale;
        let (last_x, last_y) = (
            self.detect_size.0.saturating_sub(1),
            self.detect_size.1.saturating_sub(1),
        );
        frame
            .iter()
            .map(|r| Rect {
                x0: (r.x0 / s).min(last_x),
                y0: (r.y0 / s).min(last_y),
                x1: (r.x1 / s).min(last_x),
                y1: (r.y1 / s).min(last_y),
            })
            .collect()
    }

    /// Ages the heat map by this frame's foreground; the hot pixels no moving
    /// track covers are marked for absorbing, and left out of this frame's blobs
    /// (what keeps lighting up in place is the scene, not a dancer).
    fn update_heat(&mut self, frozen: &[Rect]) {
        for ((h, a), &f) in self
            .heat
            .iter_mut()
            .zip(&mut self.absorb)
            .zip(self.filtered.as_bytes())
        {
            *h = *h - (*h >> 5) + u16::from(f) * 8;
            *a = u8::from(*h >= HOT);
        }
        let w = self.detect_size.0;
        for r in frozen {
            for y in r.y0..=r.y1 {
                self.absorb[y * w + r.x0..=y * w + r.x1].fill(0);
            }
        }
        for (m, &a) in self.filtered.as_bytes_mut().iter_mut().zip(&self.absorb) {
            *m &= 1 - a;
        }
    }

    /// The OR of every believed filtered mask after the warm-up (stabilised
    /// coordinates; for debug output).
    pub fn fused(&self) -> &Mask {
        &self.fused
    }

    pub fn frames(&self) -> u64 {
        self.stats.frames
    }

    /// The last frame as the background model saw it (stabilised).
    pub fn canvas(&self) -> &GrayImage {
        &self.current.canvas
    }

    /// The last frame's filtered foreground (canvas coordinates).
    pub fn mask(&self) -> &Mask {
        &self.filtered
    }

    pub fn stats(&self) -> PipelineStats {
        self.stats
    }

    /// Every track kept so far.
    pub fn tracks(&self) -> &[Track] {
        self.tracker.tracks()
    }

    /// How far the canvas's up is turned clockwise from gravity's, radians: the
    /// first frame's roll where the attitude said it; otherwise the mean turn of
    /// every frame from the canvas. A hovering drone sways about level, so its
    /// frames' mean view is level, and the canvas (the first frame's view) is
    /// turned from it by as much as the frames are turned, on average, from the
    /// canvas.
    pub fn tilt(&self) -> f64 {
        match self.tilt.first_roll {
            Some(roll) => roll,
            None if self.tilt.aligned > 0 => self.tilt.turns / self.tilt.aligned as f64,
            None => 0.0,
        }
    }

    pub fn config(&self) -> &RobustConfig {
        &self.config
    }

    /// The decision: the path it is about and its classification (see
    /// [`crate::paths::decide`]).
    pub fn decide(&self) -> Decision {
        let expected = self.config.expect_at.map(|[fx, fy]| {
            (
                [fx * self.width as f64, fy * self.height as f64],
                self.width.max(self.height) as f64 / 3.0,
            )
        });
        let parallax = self.parallax();
        let waggle = self.config.waggle.as_ref().map(|config| WaggleView {
            config,
            tilt: self.tilt(),
            clock: (self.stats.lost > 0).then_some(self.clock.as_slice()),
            parallax: parallax.as_deref(),
        });
        decide(
            &self.detections,
            &self.config.paths,
            &self.config.classifier,
            expected,
            waggle,
        )
    }

    /// Every frame's parallax, if any frame knew it: a frame that did not
    /// keeps the one before's (the first known, before it).
    fn parallax(&self) -> Option<Vec<[f64; 2]>> {
        let first = self.parallax.iter().find_map(|p| *p)?;
        let mut held = first;
        Some(
            self.parallax
                .iter()
                .map(|p| {
                    held = p.unwrap_or(held);
                    held
                })
                .collect(),
        )
    }

    /// The decided path's points (canvas coordinates, coasted ones not visible).
    pub fn track(&self) -> Vec<TrackPoint> {
        self.decide().path.map(|p| p.points).unwrap_or_default()
    }

    pub fn result(&self) -> Classification {
        self.decide().classification
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pattern;
    use crate::synth::{Shape, synthetic_video};

    #[test]
    fn recognises_a_dot_flying_each_shape() {
        for shape in Shape::ALL {
            let mut p = RobustPipeline::new(160, 120);
            for frame in synthetic_video(shape, 160, 120, 240, 3) {
                p.push(&frame);
            }
            let r = p.result();
            assert_eq!(
                r.pattern,
                shape.pattern(),
                "{shape:?}: {:?} {:#?}",
                r.reason,
                r.features
            );
            assert!(p.track().len() > 150);
        }
    }

    #[test]
    fn detecting_at_half_scale_tracks_in_the_frames_pixels() {
        let config = RobustConfig {
            detect_scale: 2,
            ..RobustConfig::default()
        };
        for shape in Shape::ALL {
            let mut p = RobustPipeline::with_config(160, 120, config);
            let mut full = RobustPipeline::new(160, 120);
            for frame in synthetic_video(shape, 160, 120, 240, 3) {
                p.push(&frame);
                full.push(&frame);
            }
            assert_eq!(p.canvas().dimensions(), (80, 60));
            let r = p.result();
            assert_eq!(r.pattern, shape.pattern(), "{shape:?}: {:?}", r.reason);
            // The same path as at full scale, within about a reduced pixel.
            let (half, whole) = (p.track(), full.track());
            let centre = |t: &[TrackPoint]| {
                let n = t.len() as f64;
                [
                    t.iter().map(|q| q.x).sum::<f64>() / n,
                    t.iter().map(|q| q.y).sum::<f64>() / n,
                ]
            };
            let (a, b) = (centre(&half), centre(&whole));
            assert!(
                (a[0] - b[0]).hypot(a[1] - b[1]) < 2.0,
                "{shape:?}: {a:?} against {b:?}"
            );
        }
    }

    #[test]
    fn frames_of_a_few_pixels_are_read_as_nothing() {
        // A hostile file's 1×1 frames: at half scale not one pixel is left.
        for (w, h, detect_scale) in [(1, 1, 1), (3, 3, 1), (1, 1, 2), (3, 1, 2), (3, 3, 2)] {
            let config = RobustConfig {
                detect_scale,
                ..RobustConfig::default()
            };
            let mut p = RobustPipeline::with_config(w, h, config);
            for t in 0..40u8 {
                p.push(&RgbImage::from_pixel(
                    w as u32,
                    h as u32,
                    image::Rgb([t, t, t]),
                ));
            }
            assert_eq!(
                p.result().pattern,
                Pattern::None,
                "{w}x{h} at {detect_scale}"
            );
        }
    }

    #[test]
    #[should_panic(expected = "another detection scale")]
    fn a_front_end_of_another_scale_is_refused() {
        let mut p = RobustPipeline::new(160, 120);
        let mut front = FrontEnd::new(None, 2);
        let frame = GrayImage::new(160, 120);
        p.push_stabilised(front.process(&frame, CameraPose::default()));
    }

    #[test]
    fn a_static_scene_is_none() {
        let mut p = RobustPipeline::new(160, 120);
        let video = synthetic_video(Shape::Circle, 160, 120, 1, 3);
        for _ in 0..120 {
            p.push(&video[0]);
        }
        assert_eq!(p.result().pattern, Pattern::None);
        assert!(p.track().is_empty());
    }

    /// The triangle's synthetic video with a bigger dark square sliding up and down
    /// the left edge at the same time: another drone passing through the view.
    fn with_a_passing_drone(frames: Vec<RgbImage>) -> Vec<RgbImage> {
        frames
            .into_iter()
            .enumerate()
            .map(|(t, mut frame)| {
                if t >= 30 {
                    let phase = ((t - 30) as f64 / 40.0).sin();
                    let (cx, cy) = (12.0, 60.0 + 40.0 * phase);
                    for y in 0..frame.height() {
                        for x in 0..frame.width() {
                            if (f64::from(x) - cx).abs() <= 7.0 && (f64::from(y) - cy).abs() <= 7.0
                            {
                                frame.put_pixel(x, y, image::Rgb([25, 25, 30]));
                            }
                        }
                    }
                }
                frame
            })
            .collect()
    }

    #[test]
    fn another_drone_in_view_does_not_take_the_dancers_place() {
        // The old single tracker took the largest blob, the passer-by, and missed
        // the triangle unless told where the dance was; tracking every blob finds
        // it either way.
        let video = with_a_passing_drone(synthetic_video(Shape::Triangle, 160, 120, 240, 3));
        for expect_at in [Some([0.5, 0.5]), None] {
            let config = RobustConfig {
                expect_at,
                ..RobustConfig::default()
            };
            let mut p = RobustPipeline::with_config(160, 120, config);
            for frame in &video {
                p.push(frame);
            }
            assert_eq!(p.result().pattern, Pattern::Triangle, "{expect_at:?}");
            assert!(p.tracks().len() >= 2, "the passer-by has its own track");
        }
    }
}
