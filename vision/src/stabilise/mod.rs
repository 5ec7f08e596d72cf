//! Ego-motion compensation for a hovering follower's camera.
//!
//! Each frame is aligned to a reference frame (a keyframe) by [`align`]: robust
//! direct alignment on a pyramid, starting from the last frame's motion, or, where
//! the drone's attitude is known (navdata), from the rotation it reports since the
//! last frame. The result maps one fixed reference, the *canvas* (the first
//! keyframe's view), to the current frame: the background model lives in the
//! canvas, each frame is warped into it before it is compared, and the dancer's
//! track is kept there, so a swaying camera neither floods the mask nor bends the
//! path. When the view has drifted far from the keyframe, or alignment keeps
//! failing, the current frame becomes the keyframe (its place in the canvas known
//! from the chain of estimates).

pub mod align;
pub mod pyramid;
pub mod warp;

use image::GrayImage;

use crate::motion::{Homography, rotation_homography};
use align::{AlignConfig, Template};
use pyramid::Pyramid;

/// The camera's attitude when a frame was taken (the follower's navdata), radians:
/// pitch nose-up positive, roll right-side-down positive, yaw clockwise (to the
/// right) positive.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Attitude {
    pub pitch: f64,
    pub roll: f64,
    pub yaw: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabiliserConfig {
    pub align: AlignConfig,
    /// Pyramid levels (the finest about 320 pixels wide).
    pub levels: usize,
    /// A new keyframe once the view has moved this share of the frame width from
    /// the current one.
    pub rekey_shift: f64,
    /// Alignment agreeing on less than this share of the reference is a failure...
    pub min_inliers: f64,
    /// ...and so is one that moves the picture by more than this share of the width
    /// from where the last frame (or the attitude) said it would be.
    pub max_jump: f64,
    /// Failures in a row after which the current frame becomes the keyframe.
    pub rekey_after_failures: u32,
    /// The focal length the attitude prior assumes, as a share of the frame width
    /// (the AR.Drone 2.0 front camera: about 0.8 near the centre).
    pub focal: f64,
    /// A hovering camera's view of the canvas can turn by at most this much in
    /// the image plane (radians)...
    pub max_roll: f64,
    /// ...and grow or shrink by at most this factor: an estimate beyond is a
    /// misalignment (a featureless sky or floor lets one drift), not a motion.
    pub max_zoom: f64,
}

impl Default for StabiliserConfig {
    fn default() -> Self {
        Self {
            align: AlignConfig::default(),
            levels: 4,
            rekey_shift: 0.1,
            min_inliers: 0.35,
            max_jump: 0.08,
            rekey_after_failures: 15,
            focal: 0.8,
            max_roll: 8f64.to_radians(),
            max_zoom: 1.12,
        }
    }
}

/// Where a frame sits in the canvas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Canvas pixels → this frame's pixels.
    pub frame_from_canvas: Homography,
    /// Whether the image alignment succeeded (otherwise the estimate is the
    /// prediction: the last motion, or the attitude's).
    pub aligned: bool,
    pub inliers: f64,
    /// This frame became the keyframe.
    pub rekeyed: bool,
}

#[derive(Debug, Clone)]
struct Key {
    template: Template,
    canvas_from_key: Homography,
}

/// Tracks the camera's motion frame by frame (see the module notes).
#[derive(Debug, Clone)]
pub struct Stabiliser {
    config: StabiliserConfig,
    pyramid: Pyramid,
    key: Option<Key>,
    /// Keyframe pixels → the last frame's pixels.
    frame_from_key: Homography,
    attitude: Option<Attitude>,
    failures: u32,
    size: (usize, usize),
}

impl Stabiliser {
    pub fn new(config: StabiliserConfig) -> Self {
        Self {
            config,
            pyramid: Pyramid::default(),
            key: None,
            frame_from_key: Homography::IDENTITY,
            attitude: None,
            failures: 0,
            size: (0, 0),
        }
    }

    /// The finest pyramid level's reduction for a frame this wide: about 320 px.
    fn base(width: usize) -> usize {
        let mut base = 1;
        while width / (base * 2) >= 320 {
            base *= 2;
        }
        base
    }

    /// Estimates where `frame` sits in the canvas. `attitude`, where known, is the
    /// camera's attitude when the frame was taken.
    pub fn push(&mut self, frame: &GrayImage, attitude: Option<Attitude>) -> Motion {
        let (w, h) = (frame.width() as usize, frame.height() as usize);
        self.size = (w, h);
        self.pyramid.build(frame, Self::base(w), self.config.levels);
        let Some(key) = &self.key else {
            self.key = Some(Key {
                template: Template::new(&self.pyramid, &self.config.align),
                canvas_from_key: Homography::IDENTITY,
            });
            self.frame_from_key = Homography::IDENTITY;
            self.attitude = attitude;
            return Motion {
                frame_from_canvas: Homography::IDENTITY,
                aligned: true,
                inliers: 1.0,
                rekeyed: true,
            };
        };
        // Predict: the attitude's rotation since the last frame, or no motion.
        let turn = match (self.attitude, attitude) {
            (Some(a), Some(b)) => rotation_homography(
                self.config.focal * w as f64,
                [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0],
                b.pitch - a.pitch,
                wrap(b.yaw - a.yaw),
                b.roll - a.roll,
            ),
            _ => Homography::IDENTITY,
        };
        self.attitude = attitude;
        let predicted = turn.then_after(&self.frame_from_key);
        let corners = corners(w, h);
        let centre = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        let canvas_from_key = key.canvas_from_key;
        let key_from_canvas = canvas_from_key.inverse().unwrap_or_default();
        let plausible = |frame_from_key: &Homography| {
            let (roll, zoom) = frame_from_key
                .then_after(&key_from_canvas)
                .rotation_and_scale_at(centre);
            roll.abs() <= self.config.max_roll
                && zoom <= self.config.max_zoom
                && zoom >= 1.0 / self.config.max_zoom
        };
        let estimate = align::align(&key.template, &self.pyramid, predicted, &self.config.align)
            .filter(|a| {
                a.inliers >= self.config.min_inliers
                    && a.homography
                        .then_after(&predicted.inverse().unwrap_or_default())
                        .max_displacement(&corners)
                        <= self.config.max_jump * w as f64
                    && plausible(&a.homography)
            });
        let (frame_from_key, aligned, inliers) = match estimate {
            Some(a) => {
                self.failures = 0;
                (a.homography, true, a.inliers)
            }
            None => {
                self.failures += 1;
                (predicted, false, 0.0)
            }
        };
        self.frame_from_key = frame_from_key;
        let key_from_frame = frame_from_key.inverse().unwrap_or_default();
        let frame_from_canvas = frame_from_key.then_after(&key_from_canvas);
        let drifted =
            key_from_frame.max_displacement(&[centre]) > self.config.rekey_shift * w as f64;
        let lost = self.failures >= self.config.rekey_after_failures;
        let rekeyed = drifted || lost;
        if rekeyed {
            self.key = Some(Key {
                template: Template::new(&self.pyramid, &self.config.align),
                canvas_from_key: canvas_from_key.then_after(&key_from_frame),
            });
            self.frame_from_key = Homography::IDENTITY;
            self.failures = 0;
        }
        Motion {
            frame_from_canvas,
            aligned,
            inliers,
            rekeyed,
        }
    }
}

fn corners(w: usize, h: usize) -> [[f64; 2]; 4] {
    let (x, y) = ((w - 1) as f64, (h - 1) as f64);
    [[0.0, 0.0], [x, 0.0], [0.0, y], [x, y]]
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured wall seen through a camera turned by (pitch, yaw, roll).
    fn view(pitch: f64, yaw: f64, roll: f64) -> GrayImage {
        let h = rotation_homography(512.0, [319.5, 179.5], pitch, yaw, roll);
        let inv = h.inverse().unwrap();
        GrayImage::from_fn(640, 360, |x, y| {
            let [u, v] = inv.apply([f64::from(x), f64::from(y)]);
            let value = 120.0
                + 45.0 * ((u * 0.031).sin() * (v * 0.047).cos())
                + 30.0 * ((u * 0.011 + v * 0.017).sin())
                + 20.0 * ((u * 0.13).sin() * (v * 0.17).sin());
            image::Luma([value.clamp(0.0, 255.0) as u8])
        })
    }

    fn error(a: &Homography, b: &Homography) -> f64 {
        a.distance(b, 640.0, 360.0)
    }

    #[test]
    fn follows_a_swaying_camera_through_keyframe_changes() {
        let mut s = Stabiliser::new(StabiliserConfig::default());
        let deg = f64::to_radians;
        let mut rekeys = 0;
        let mut worst: f64 = 0.0;
        for i in 0..60 {
            let t = f64::from(i) / 30.0;
            // 2° of sway and a yaw drift of 4°/s: the view leaves the first
            // keyframe behind.
            let (pitch, yaw, roll) = (
                deg(2.0) * (3.0 * t).sin(),
                deg(4.0) * t,
                deg(1.5) * (2.0 * t).cos(),
            );
            let m = s.push(&view(pitch, yaw, roll), None);
            rekeys += usize::from(m.rekeyed);
            let truth = rotation_homography(512.0, [319.5, 179.5], pitch, yaw, roll).then_after(
                &rotation_homography(512.0, [319.5, 179.5], 0.0, 0.0, deg(1.5))
                    .inverse()
                    .unwrap(),
            );
            if i > 0 {
                assert!(m.aligned, "frame {i}");
            }
            worst = worst.max(error(&m.frame_from_canvas, &truth));
        }
        assert!(rekeys >= 2, "{rekeys} keyframes");
        assert!(worst < 0.6, "worst error {worst:.2} px");
    }

    #[test]
    fn a_view_turned_further_than_a_hovering_camera_can_is_refused() {
        // Rolled by 4° a step: 4° and 8° are motions, 12° is past what a hovering
        // drone's camera does and must be a misalignment (as a featureless sky
        // lets one drift), so the last plausible place is kept.
        let mut s = Stabiliser::new(StabiliserConfig::default());
        let deg = f64::to_radians;
        s.push(&view(0.0, 0.0, 0.0), None);
        let mut aligned = Vec::new();
        for roll in [2.0, 4.0, 6.0, 7.5, 10.0, 12.0] {
            let m = s.push(&view(0.0, 0.0, deg(roll)), None);
            let (angle, _) = m.frame_from_canvas.rotation_and_scale_at([319.5, 179.5]);
            assert!(
                angle.abs() <= deg(8.0) + 1e-9,
                "{roll}°: {}",
                angle.to_degrees()
            );
            aligned.push(m.aligned);
        }
        assert_eq!(aligned, [true, true, true, true, false, false]);
    }

    #[test]
    fn the_attitude_prior_carries_it_across_a_lost_frame() {
        let mut s = Stabiliser::new(StabiliserConfig::default());
        let deg = f64::to_radians;
        let at = |yaw: f64| {
            Some(Attitude {
                pitch: 0.0,
                roll: 0.0,
                yaw,
            })
        };
        s.push(&view(0.0, 0.0, 0.0), at(0.0));
        // A blank frame (a glitch) cannot be aligned: the attitude says where it is.
        let blank = GrayImage::from_pixel(640, 360, image::Luma([0]));
        let m = s.push(&blank, at(deg(1.0)));
        assert!(!m.aligned);
        let truth = rotation_homography(0.8 * 640.0, [319.5, 179.5], 0.0, deg(1.0), 0.0);
        assert!(error(&m.frame_from_canvas, &truth) < 1e-6);
        // A 3° turn in one frame is more than the image search would find alone
        // from a standstill guess; the prior starts it close.
        let m = s.push(&view(0.0, deg(3.0), 0.0), at(deg(3.0)));
        assert!(m.aligned);
        let truth = rotation_homography(512.0, [319.5, 179.5], 0.0, deg(3.0), 0.0);
        assert!(
            error(&m.frame_from_canvas, &truth) < 0.6,
            "{:?}",
            m.frame_from_canvas
        );
    }
}
