//! One entry point for both methods: feed frames, ask for the outcome.

use image::{GrayImage, RgbImage};

use crate::Pattern;
use crate::mask::Mask;
use crate::paper::PaperPipeline;
use crate::region::{fill_holes, largest_region};
use crate::robust::{
    CameraPose, FrontEnd, PipelineStats, RobustConfig, RobustPipeline, Stabilised,
};
use crate::trajectory::{Features, TrackPoint};

/// Which recogniser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The paper's Algorithm 1, exactly.
    Paper,
    /// Tracking and the trajectory classifier (the default).
    Robust,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Self::Paper),
            "robust" => Ok(Self::Robust),
            other => Err(format!("unknown method {other:?} (paper or robust)")),
        }
    }
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Robust => "robust",
        }
    }
}

/// What a recogniser concluded about a video.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Outcome {
    pub pattern: Pattern,
    pub method: Method,
    /// The robust method: the calibrated probability that the verdict is right.
    /// The paper's: 0.5 at an Extent boundary, 1 in the middle of a range.
    pub confidence: f64,
    /// The robust method: how far the decisive feature was from its threshold,
    /// 0..1 (what the confidence is calibrated from).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
    /// The Extent of the largest filled region of the fused mask (the paper's
    /// feature, reported by both methods).
    pub extent: Option<f64>,
    /// The trajectory features (robust method).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<Features>,
    /// Why the robust method said `none`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<&'static str>,
    pub frames: u64,
    /// How the robust method saw the video: alignment, flooded frames, tracks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pipeline: Option<PipelineStats>,
    /// The paths the robust method weighed (the decision is about the best).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub candidates: Vec<crate::paths::Candidate>,
    /// A waggle dance's reading (robust method).
    pub waggle: Option<crate::waggle::Reading>,
}

impl Outcome {
    /// What a recogniser says before any frame: `none`, for want of frames.
    pub fn nothing(method: Method) -> Self {
        Self {
            pattern: Pattern::None,
            method,
            confidence: 1.0,
            margin: None,
            extent: None,
            trajectory: None,
            reason: Some("no frames"),
            frames: 0,
            pipeline: None,
            candidates: Vec::new(),
            waggle: None,
        }
    }
}

#[derive(Debug, Clone)]
enum Inner {
    Paper(Box<PaperPipeline>),
    Robust(Box<RobustPipeline>),
}

/// A recogniser that sizes itself on its first frame.
#[derive(Debug, Clone)]
pub struct Recognizer {
    method: Method,
    /// See `RobustConfig::expect_at`.
    expect_at: Option<[f64; 2]>,
    /// Whether waggle dances are read (see `RobustConfig::waggle`).
    waggles: bool,
    /// The video's frames per second: a waggle's swing and period are timed.
    frame_rate: f64,
    /// See `RobustConfig::detect_scale`.
    detect_scale: usize,
    inner: Option<Inner>,
}

impl Recognizer {
    pub fn new(method: Method) -> Self {
        Self {
            method,
            expect_at: None,
            waggles: true,
            frame_rate: crate::waggle::WaggleConfig::default().frame_rate,
            detect_scale: RobustConfig::default().detect_scale,
            inner: None,
        }
    }

    /// The same, for video taken at `fps` frames per second (a file's declared
    /// rate; 30, the drone's, unless told): a waggle's swing and period are
    /// timed by it. A live stream that loses frames keeps its camera's rate and
    /// reports the losses ([`Recognizer::lost`]). Rates outside 1 to 240 are
    /// ignored. Set before the first frame.
    pub fn at_frame_rate(mut self, fps: f64) -> Self {
        if (1.0..=240.0).contains(&fps) {
            self.frame_rate = fps;
        }
        self
    }

    /// The same, the robust method detecting on the frame reduced `scale` times
    /// each way (1 or 2; see `RobustConfig::detect_scale`: faster, worse on far
    /// dancers). Set before the first frame.
    pub fn at_detect_scale(self, scale: usize) -> Self {
        assert!((1..=2).contains(&scale), "detection scale {scale}: 1 or 2");
        Self {
            detect_scale: scale,
            ..self
        }
    }

    /// How many times each way the frames are reduced for detection: the fused
    /// mask's pixels are this many frame pixels across (1 for the paper's
    /// method).
    pub fn detect_scale(&self) -> usize {
        match self.method {
            Method::Robust => self.detect_scale,
            Method::Paper => 1,
        }
    }

    /// The same, reading shapes only: for a follower whose mission has no waggle
    /// dance (agreed beforehand, like the vocabulary), a figure-eight is no message.
    pub fn without_waggles(self) -> Self {
        Self {
            waggles: false,
            ..self
        }
    }

    /// A recogniser told where in the frame the dance is expected (fractions of
    /// width and height), so that the robust method follows that dancer rather than
    /// the largest moving thing. The paper's method fuses everything regardless.
    pub fn expecting(method: Method, at: [f64; 2]) -> Self {
        Self {
            expect_at: Some(at),
            ..Self::new(method)
        }
    }

    /// The robust method's configuration, as this recogniser was set up.
    fn robust_config(&self) -> RobustConfig {
        RobustConfig {
            expect_at: self.expect_at,
            detect_scale: self.detect_scale,
            waggle: self.waggles.then(|| crate::waggle::WaggleConfig {
                frame_rate: self.frame_rate,
                ..crate::waggle::WaggleConfig::default()
            }),
            ..RobustConfig::default()
        }
    }

    fn inner(&mut self, w: usize, h: usize) -> &mut Inner {
        let (method, config) = (self.method, self.robust_config());
        self.inner.get_or_insert_with(|| match method {
            Method::Paper => Inner::Paper(Box::new(PaperPipeline::new(w, h))),
            Method::Robust => Inner::Robust(Box::new(RobustPipeline::with_config(w, h, config))),
        })
    }

    pub fn method(&self) -> Method {
        self.method
    }

    /// One colour frame.
    pub fn push(&mut self, frame: &RgbImage) {
        self.push_seen_from(frame, CameraPose::default());
    }

    /// One colour frame and what the camera knew of itself when it was taken
    /// (the live follower's navdata): the robust method's stabiliser starts
    /// from its attitude, and its waggle reader takes its parallax out.
    pub fn push_seen_from(&mut self, frame: &RgbImage, pose: CameraPose) {
        let (w, h) = (frame.width() as usize, frame.height() as usize);
        match self.inner(w, h) {
            Inner::Paper(p) => p.push(frame),
            Inner::Robust(r) => {
                let mut gray = GrayImage::new(0, 0);
                crate::background::mog2::to_gray(frame, &mut gray);
                r.push_luma(&gray, pose);
            }
        }
    }

    /// `frames` frames the camera took that never came, between the last one
    /// pushed and the next (a live stream's loss, counted by its timestamps:
    /// `ardrone::proto::pave::FrameSlots`). The robust method keeps the
    /// camera's time through them; the paper's, which fuses masks and times
    /// nothing, has nothing to keep.
    pub fn lost(&mut self, frames: u64) {
        if let Some(Inner::Robust(r)) = self.inner.as_mut() {
            r.lost(frames);
        }
    }

    /// The frame rate the waggle reader times the frames by.
    pub fn frame_rate(&self) -> f64 {
        self.frame_rate
    }

    /// The robust method's first stage (stabilisation), to run on another thread;
    /// its frames then come in through [`Recognizer::push_stabilised`]. `None`
    /// for the paper's method.
    pub fn front_end(&self) -> Option<FrontEnd> {
        (self.method == Method::Robust).then(|| FrontEnd::for_config(&self.robust_config()))
    }

    /// A frame from the front end [`Recognizer::front_end`] gave.
    pub fn push_stabilised(&mut self, frame: Stabilised) {
        let (w, h) = frame.frame_size;
        if let Inner::Robust(r) = self.inner(w as usize, h as usize) {
            r.push_stabilised(frame);
        }
    }

    /// Whether this method needs colour ([`Recognizer::push`]); the robust one
    /// works on grey ([`Recognizer::push_luma`], a decoder's luma plane, no
    /// conversion at all).
    pub fn wants_colour(&self) -> bool {
        self.method == Method::Paper
    }

    /// One grey frame (the paper's method, which models colour, sees it as grey
    /// colour).
    pub fn push_luma(&mut self, frame: &GrayImage, pose: CameraPose) {
        let (w, h) = (frame.width() as usize, frame.height() as usize);
        match self.inner(w, h) {
            Inner::Paper(p) => {
                let rgb = RgbImage::from_fn(frame.width(), frame.height(), |x, y| {
                    let v = frame.get_pixel(x, y).0[0];
                    image::Rgb([v, v, v])
                });
                p.push(&rgb);
            }
            Inner::Robust(r) => r.push_luma(frame, pose),
        }
    }

    /// The fused foreground so far (Figure 11), if any frame was seen.
    pub fn fused(&self) -> Option<&Mask> {
        match self.inner.as_ref()? {
            Inner::Paper(p) => Some(p.fused()),
            Inner::Robust(r) => Some(r.fused()),
        }
    }

    /// Draws what the robust method sees now (see [`crate::overlay`]): the
    /// stabilised frame, its foreground and the tracks, the most watched live one
    /// highlighted. `false` for the paper's method or before any frame.
    pub fn overlay(&self, out: &mut RgbImage) -> bool {
        let Some(Inner::Robust(r)) = &self.inner else {
            return false;
        };
        let highlight = r
            .tracks()
            .iter()
            .filter(|t| t.alive())
            .max_by_key(|t| t.detections)
            .map(|t| t.id);
        let scale = r.config().detect_scale;
        crate::overlay::draw(
            r.canvas(),
            Some(r.mask()),
            r.tracks(),
            scale,
            highlight,
            out,
        );
        true
    }

    /// Every track the robust method kept (empty for the paper's).
    pub fn tracks(&self) -> &[crate::tracking::Track] {
        match &self.inner {
            Some(Inner::Robust(r)) => r.tracks(),
            _ => &[],
        }
    }

    /// The decided path (robust method), and the frame (0-based) it starts at.
    pub fn track(&self) -> (u64, Vec<TrackPoint>) {
        match &self.inner {
            Some(Inner::Robust(r)) => r
                .decide()
                .path
                .map(|p| (p.start, p.points))
                .unwrap_or_default(),
            _ => (0, Vec::new()),
        }
    }

    pub fn outcome(&self) -> Outcome {
        let none = Outcome::nothing(self.method);
        match &self.inner {
            None => none,
            Some(Inner::Paper(p)) => {
                let r = p.result();
                Outcome {
                    pattern: r.pattern,
                    confidence: r.extent.map_or(1.0, paper_confidence),
                    extent: r.extent,
                    reason: None,
                    frames: r.frames,
                    ..none
                }
            }
            Some(Inner::Robust(r)) => {
                let decision = r.decide();
                let c = decision.classification;
                let extent = largest_region(&fill_holes(r.fused())).map(|region| region.extent());
                Outcome {
                    pattern: c.pattern,
                    confidence: c.confidence,
                    margin: Some(c.margin),
                    extent,
                    trajectory: Some(c.features),
                    reason: c.reason,
                    frames: r.frames(),
                    pipeline: Some(r.stats()),
                    candidates: decision.candidates,
                    waggle: decision.waggle,
                    ..none
                }
            }
        }
    }
}

/// How far inside its Extent range a value lies: 0.5 at a boundary, 1 at the
/// range's middle; outside every range, by the distance to the nearest.
fn paper_confidence(extent: f64) -> f64 {
    let ranges = [(0.45, 0.65), (0.65, 0.82), (0.82, 1.0)];
    let inside = ranges
        .iter()
        .find(|(lo, hi)| (*lo..*hi).contains(&extent) || (*hi == 1.0 && extent == 1.0));
    match inside {
        Some(&(lo, hi)) => {
            let half = (hi - lo) / 2.0;
            0.5 + 0.5 * ((extent - lo).min(hi - extent) / half).clamp(0.0, 1.0)
        }
        None => 0.5 + 0.5 * ((0.45 - extent) / 0.45).clamp(0.0, 1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{Shape, synthetic_video};

    #[test]
    fn both_methods_through_one_entry_point() {
        for method in [Method::Paper, Method::Robust] {
            let mut r = Recognizer::new(method);
            assert_eq!(r.outcome().pattern, Pattern::None);
            for frame in synthetic_video(Shape::Rectangle, 160, 120, 220, 9) {
                r.push(&frame);
            }
            let o = r.outcome();
            assert_eq!(o.pattern, Pattern::Rectangle, "{method:?}: {o:?}");
            assert_eq!(o.frames, 220);
            assert!(o.extent.unwrap() > 0.82);
            assert!((0.5..=1.0).contains(&o.confidence));
            assert!(r.fused().is_some_and(|m| m.count() > 0));
        }
        assert_eq!("robust".parse::<Method>(), Ok(Method::Robust));
        assert!("magic".parse::<Method>().is_err());
    }

    #[test]
    fn a_detection_scale_reaches_the_pipeline_and_its_front_end() {
        let video = synthetic_video(Shape::Triangle, 160, 120, 220, 9);
        let mut direct = Recognizer::new(Method::Robust).at_detect_scale(2);
        let half = Recognizer::new(Method::Robust).at_detect_scale(2);
        let mut front = half.front_end().expect("the robust method has one");
        let mut through_front = half;
        for frame in &video {
            direct.push(frame);
            let mut gray = GrayImage::new(1, 1);
            crate::background::mog2::to_gray(frame, &mut gray);
            through_front.push_stabilised(front.process(&gray, CameraPose::default()));
        }
        for r in [&direct, &through_front] {
            let Some(Inner::Robust(p)) = &r.inner else {
                panic!("a robust pipeline")
            };
            assert_eq!(p.canvas().dimensions(), (80, 60));
            assert_eq!(r.outcome().pattern, Pattern::Triangle);
        }
    }

    #[test]
    #[should_panic(expected = "detection scale 3")]
    fn a_detection_scale_beyond_two_is_refused() {
        let _ = Recognizer::new(Method::Robust).at_detect_scale(3);
    }

    #[test]
    fn a_declared_frame_rate_times_the_waggle_reader() {
        let timed = |fps: f64| {
            let mut r = Recognizer::new(Method::Robust).at_frame_rate(fps);
            r.push(&RgbImage::new(64, 48));
            match &r.inner {
                Some(Inner::Robust(p)) => p.config().waggle.map(|w| w.frame_rate),
                _ => None,
            }
        };
        assert_eq!(timed(28.5), Some(28.5));
        for absurd in [0.0, -3.0, f64::NAN, 1e6] {
            assert_eq!(timed(absurd), Some(30.0), "{absurd}");
        }
    }

    #[test]
    fn frames_lost_in_transit_keep_the_waggles_time() {
        // A dot dancing three waggle runs of 4 s (loops of 4 s), 30 frames a
        // second, after the camera's 30 settling frames.
        let dance = crate::waggle::tests::figure_eight(30.0, 4.0, 3, 40.0, 0.0, &|_| 0.12);
        let dots = std::iter::repeat_n(None, 30)
            .chain(dance.iter().map(|p| Some([p.x - 160.0, p.y - 90.0])));
        let video = crate::synth::dot_video(320, 180, dots, 5);
        // Lost on the way: one frame in six, and four in a row every 97.
        let lost = |i: usize| i > 30 && (i.is_multiple_of(6) || i % 97 < 4);
        let read = |drop: &dyn Fn(usize) -> bool, keep_time: bool| {
            let mut r = Recognizer::new(Method::Robust);
            let mut missed = 0;
            for (i, frame) in video.iter().enumerate() {
                if drop(i) {
                    missed += 1;
                    continue;
                }
                if keep_time {
                    r.lost(missed);
                }
                missed = 0;
                r.push(frame);
            }
            let o = r.outcome();
            assert_eq!(o.pattern, Pattern::Waggle, "{o:?}");
            o.waggle.unwrap()
        };
        let whole = read(&|_| false, true);
        let kept = read(&lost, true);
        let closed_up = read(&lost, false);
        assert!((whole.run_seconds - 4.0).abs() < 0.2, "{whole:?}");
        assert!(
            (kept.run_seconds - whole.run_seconds).abs() < 0.1,
            "{kept:?}"
        );
        assert!(
            (kept.bearing_deg - whole.bearing_deg).abs() < 1.0,
            "{kept:?}"
        );
        // A fifth of the frames gone and the rest closed up: the period read a
        // fifth short, and the run (the period less the loop) far shorter.
        assert!(
            closed_up.run_seconds < 0.8 * whole.run_seconds,
            "{closed_up:?}"
        );
    }

    #[test]
    fn a_stream_thinned_to_a_third_still_shows_its_shape() {
        // A loaded link delivers one frame in three: the shape is the same
        // shape, and no frame of it was hidden.
        let mut r = Recognizer::new(Method::Robust);
        for frame in synthetic_video(Shape::Triangle, 160, 120, 220, 9) {
            r.lost(2);
            r.push(&frame);
        }
        let o = r.outcome();
        assert_eq!(o.pattern, Pattern::Triangle, "{o:?}");
        assert_eq!(o.pipeline.unwrap().lost, 2 * 219);
    }

    #[test]
    fn paper_confidence_peaks_mid_range() {
        assert!((paper_confidence(0.735) - 1.0).abs() < 1e-9);
        assert!((paper_confidence(0.65) - 0.5).abs() < 1e-9);
        assert!(paper_confidence(0.1) > 0.8);
    }
}
