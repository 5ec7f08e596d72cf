//! The robust recogniser: MOG2-style foreground → 7×7 majority → blobs → a gated
//! constant-velocity tracker that coasts through missed frames → the trajectory
//! classifier. The tracked blob's neighbourhood is frozen in the background model,
//! so a drone pausing at a vertex stays foreground.

use image::{GrayImage, RgbImage};

use crate::background::mog2::{Mog2, Mog2Config, Rect, to_gray};
use crate::filter::MajorityFilter;
use crate::mask::Mask;
use crate::region::regions;
use crate::trajectory::{Classification, ClassifierConfig, TrackPoint, classify_loop};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustConfig {
    pub background: Mog2Config,
    /// Blobs smaller than this (pixels, after filtering) are noise.
    pub min_blob_area: usize,
    /// How far from the prediction a blob may be, pixels.
    pub gate: f64,
    /// Frames the tracker coasts before it gives the target up.
    pub max_coast: u32,
    /// α-β filter gains.
    pub alpha: f64,
    pub beta: f64,
    /// The majority filter's radius: 2 (5×5) keeps a distant drone seen edge-on,
    /// a few pixels tall, which the paper's 7×7 erases.
    pub filter_radius: usize,
    pub classifier: ClassifierConfig,
    /// Where the dancer is expected, as fractions of the frame's width and height
    /// (a follower facing the forager: the middle). With other drones in view the
    /// tracker then acquires the blob nearest to it, not merely the largest.
    /// `None`: the largest.
    pub expect_at: Option<[f64; 2]>,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self {
            background: Mog2Config::default(),
            min_blob_area: 8,
            gate: 40.0,
            max_coast: 60,
            alpha: 0.7,
            beta: 0.3,
            filter_radius: 2,
            classifier: ClassifierConfig::default(),
            expect_at: None,
        }
    }
}

/// A gated α-β (constant-velocity) tracker of one blob.
#[derive(Debug, Clone, Default)]
pub struct BlobTracker {
    position: Option<[f64; 2]>,
    velocity: [f64; 2],
    coasted: u32,
    /// The last matched blob's radius, for the freeze region.
    radius: f64,
    /// Where the dancer is expected (pixels).
    expected: Option<[f64; 2]>,
}

impl BlobTracker {
    /// A tracker that acquires the blob nearest to `point` rather than the largest.
    pub fn expecting(point: [f64; 2]) -> Self {
        Self {
            expected: Some(point),
            ..Self::default()
        }
    }

    /// Higher is better: nearness to the expectation, or else size.
    fn acquisition_score(&self, centroid: [f64; 2], area: usize) -> f64 {
        match self.expected {
            Some(p) => -(centroid[0] - p[0]).hypot(centroid[1] - p[1]),
            None => area as f64,
        }
    }

    /// Advances one frame with this frame's blob centroids and areas; returns the
    /// track point, or `None` while nothing is tracked.
    pub fn update(
        &mut self,
        blobs: &[([f64; 2], usize)],
        config: &RobustConfig,
    ) -> Option<TrackPoint> {
        let Some(pos) = self.position else {
            // Acquire the blob nearest to where the dancer is expected, or else
            // the largest (noise was cut by area already).
            let &(c, area) = blobs.iter().max_by(|a, b| {
                self.acquisition_score(a.0, a.1)
                    .total_cmp(&self.acquisition_score(b.0, b.1))
            })?;
            self.position = Some(c);
            self.velocity = [0.0; 2];
            self.coasted = 0;
            self.radius = (area as f64 / std::f64::consts::PI).sqrt();
            return Some(TrackPoint::seen(c[0], c[1]));
        };
        let predicted = [pos[0] + self.velocity[0], pos[1] + self.velocity[1]];
        let gate = config.gate * (1.0 + 0.1 * f64::from(self.coasted));
        let nearest = blobs
            .iter()
            .map(|&(c, area)| (c, area, (c[0] - predicted[0]).hypot(c[1] - predicted[1])))
            .filter(|&(_, _, d)| d <= gate)
            .min_by(|a, b| a.2.total_cmp(&b.2));
        match nearest {
            Some((c, area, _)) => {
                let r = [c[0] - predicted[0], c[1] - predicted[1]];
                let p = [
                    predicted[0] + config.alpha * r[0],
                    predicted[1] + config.alpha * r[1],
                ];
                self.velocity = [
                    self.velocity[0] + config.beta * r[0],
                    self.velocity[1] + config.beta * r[1],
                ];
                self.position = Some(p);
                self.coasted = 0;
                self.radius = (area as f64 / std::f64::consts::PI).sqrt();
                // The measurement, not the smoothed estimate: the classifier smooths.
                Some(TrackPoint::seen(c[0], c[1]))
            }
            None => {
                self.coasted += 1;
                if self.coasted > config.max_coast {
                    *self = Self {
                        expected: self.expected,
                        ..Self::default()
                    };
                    return None;
                }
                self.position = Some(predicted);
                Some(TrackPoint {
                    x: predicted[0],
                    y: predicted[1],
                    visible: false,
                })
            }
        }
    }

    /// Where the target probably is, as a rectangle to keep out of learning.
    pub fn freeze_region(&self, width: usize, height: usize) -> Option<Rect> {
        let p = self.position?;
        let r = (self.radius * 2.5).max(6.0) + self.velocity[0].hypot(self.velocity[1]);
        let clamp = |v: f64, max: usize| v.clamp(0.0, (max - 1) as f64) as usize;
        Some(Rect {
            x0: clamp(p[0] - r, width),
            y0: clamp(p[1] - r, height),
            x1: clamp(p[0] + r, width),
            y1: clamp(p[1] + r, height),
        })
    }
}

/// The robust pipeline, fed one frame at a time.
#[derive(Debug, Clone)]
pub struct RobustPipeline {
    config: RobustConfig,
    width: usize,
    height: usize,
    background: Mog2,
    filter: MajorityFilter,
    gray: GrayImage,
    raw: Mask,
    filtered: Mask,
    fused: Mask,
    tracker: BlobTracker,
    track: Vec<TrackPoint>,
    frames: u64,
}

impl RobustPipeline {
    pub fn new(width: usize, height: usize) -> Self {
        Self::with_config(width, height, RobustConfig::default())
    }

    pub fn with_config(width: usize, height: usize, config: RobustConfig) -> Self {
        Self {
            config,
            width,
            height,
            background: Mog2::new(width, height, config.background),
            filter: MajorityFilter::with_radius(config.filter_radius),
            gray: GrayImage::new(width as u32, height as u32),
            raw: Mask::new(width, height),
            filtered: Mask::new(width, height),
            fused: Mask::new(width, height),
            tracker: match config.expect_at {
                Some([fx, fy]) => BlobTracker::expecting([fx * width as f64, fy * height as f64]),
                None => BlobTracker::default(),
            },
            track: Vec::new(),
            frames: 0,
        }
    }

    pub fn push(&mut self, frame: &RgbImage) {
        to_gray(frame, &mut self.gray);
        self.push_gray_internal();
    }

    fn push_gray_internal(&mut self) {
        self.frames += 1;
        let frozen: Vec<Rect> = self
            .tracker
            .freeze_region(self.width, self.height)
            .into_iter()
            .collect();
        self.background.apply(&self.gray, &frozen, &mut self.raw);
        if self.background.warming_up() {
            return;
        }
        self.filter.apply(&self.raw, &mut self.filtered);
        self.fused.or_assign(&self.filtered);
        let blobs: Vec<([f64; 2], usize)> = regions(&self.filtered)
            .into_iter()
            .filter(|r| r.area >= self.config.min_blob_area)
            .map(|r| (r.centroid(), r.area))
            .collect();
        if let Some(point) = self.tracker.update(&blobs, &self.config) {
            self.track.push(point);
        }
    }

    /// The track so far (with coasted points marked invisible).
    pub fn track(&self) -> &[TrackPoint] {
        &self.track
    }

    /// The OR of every filtered mask after the warm-up (for debug output).
    pub fn fused(&self) -> &Mask {
        &self.fused
    }

    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Classifies the track (coasted points included: they tell an occlusion
    /// from an open path), or the dance loop inside it when the dancer's arrival
    /// and departure are on the recording too.
    pub fn result(&self) -> Classification {
        classify_loop(&self.track, &self.config.classifier)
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
    fn with_another_drone_in_view_it_follows_the_one_where_the_dance_is() {
        let video = with_a_passing_drone(synthetic_video(Shape::Triangle, 160, 120, 240, 3));
        let run = |expect_at| {
            let config = RobustConfig {
                expect_at,
                ..RobustConfig::default()
            };
            let mut p = RobustPipeline::with_config(160, 120, config);
            for frame in &video {
                p.push(frame);
            }
            p.result().pattern
        };
        assert_eq!(run(Some([0.5, 0.5])), Pattern::Triangle);
        assert_ne!(
            run(None),
            Pattern::Triangle,
            "the largest blob is the passer-by: the test shows what the expectation buys"
        );
    }

    #[test]
    fn acquisition_takes_the_nearest_to_the_expectation() {
        let config = RobustConfig::default();
        let far_and_big = ([10.0, 10.0], 200);
        let near_and_small = ([70.0, 50.0], 60);
        let mut t = BlobTracker::expecting([80.0, 60.0]);
        let p = t.update(&[far_and_big, near_and_small], &config).unwrap();
        assert_eq!((p.x, p.y), (70.0, 50.0));
        let mut plain = BlobTracker::default();
        let p = plain
            .update(&[far_and_big, near_and_small], &config)
            .unwrap();
        assert_eq!((p.x, p.y), (10.0, 10.0), "without one, the largest");
    }

    #[test]
    fn the_tracker_coasts_through_a_gap_and_gives_up_later() {
        let config = RobustConfig {
            max_coast: 3,
            ..RobustConfig::default()
        };
        let mut t = BlobTracker::default();
        for i in 0..5 {
            let p = t
                .update(&[([10.0 + 2.0 * f64::from(i), 10.0], 20)], &config)
                .unwrap();
            assert!(p.visible);
        }
        let coasting = t.update(&[], &config).unwrap();
        assert!(!coasting.visible);
        assert!(coasting.x > 18.0, "predicted forward: {}", coasting.x);
        // A blob far outside the gate is not the target.
        assert!(!t.update(&[([150.0, 150.0], 20)], &config).unwrap().visible);
        t.update(&[], &config);
        assert!(t.update(&[], &config).is_none(), "given up after max_coast");
    }
}
