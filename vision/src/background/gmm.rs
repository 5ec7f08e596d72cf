//! A MATLAB-compatible Gaussian-mixture foreground detector
//! (`vision.ForegroundDetector` defaults), after KaewTraKulPong & Bowden:
//!
//! - 5 isotropic Gaussians per pixel over RGB, kept sorted by weight / σ;
//! - learning rate 1/t for the first 150 frames (`AdaptLearningRate`), then 0.005;
//! - a sample matches the first component within 2.5 σ; the matched one learns
//!   (weight, mean and variance at the learning rate), the weights are renormalised;
//! - no match replaces the weakest component (weight 0.05, variance 900);
//! - background = the leading components whose weights sum past 0.7; a sample is
//!   foreground if it matched none of them.

use image::RgbImage;

use crate::mask::Mask;

/// `vision.ForegroundDetector`'s defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GmmConfig {
    pub gaussians: usize,
    pub training_frames: u32,
    pub learning_rate: f32,
    pub background_ratio: f32,
    /// For 8-bit input, 30².
    pub initial_variance: f32,
    /// Match within this many standard deviations.
    pub match_sigmas: f32,
    /// Weight given to a new component.
    pub initial_weight: f32,
    /// Floor on a component's variance, so a still pixel never becomes infinitely
    /// sure of itself (MATLAB exposes none; one 8-bit level).
    pub min_variance: f32,
}

impl Default for GmmConfig {
    fn default() -> Self {
        Self {
            gaussians: 5,
            training_frames: 150,
            learning_rate: 0.005,
            background_ratio: 0.7,
            initial_variance: 900.0,
            match_sigmas: 2.5,
            initial_weight: 0.05,
            min_variance: 1.0,
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Component {
    weight: f32,
    /// weight / σ, the sort key.
    key: f32,
    variance: f32,
    mean: [f32; 3],
}

/// The per-pixel mixture model of a fixed-size video.
#[derive(Debug, Clone)]
pub struct GmmDetector {
    config: GmmConfig,
    width: usize,
    height: usize,
    components: Vec<Component>,
    frames: u32,
}

impl GmmDetector {
    pub fn new(width: usize, height: usize, config: GmmConfig) -> Self {
        Self {
            config,
            width,
            height,
            components: vec![Component::default(); width * height * config.gaussians],
            frames: 0,
        }
    }

    /// The learning rate for the frame about to be processed.
    pub fn learning_rate(&self) -> f32 {
        let t = self.frames + 1;
        if t <= self.config.training_frames {
            1.0 / t as f32
        } else {
            self.config.learning_rate
        }
    }

    /// Learns `frame` and writes its foreground mask.
    pub fn apply(&mut self, frame: &RgbImage, mask: &mut Mask) {
        let (w, h) = (self.width, self.height);
        super::fit_output((w, h), frame.dimensions(), mask);
        let alpha = self.learning_rate();
        self.frames += 1;
        let c = self.config;
        let threshold = c.match_sigmas * c.match_sigmas;
        let initial_key = c.initial_weight / c.initial_variance.sqrt();
        let pixels = frame.as_raw();
        let out = mask.as_bytes_mut();
        for (i, mixture) in self.components.chunks_exact_mut(c.gaussians).enumerate() {
            let x = [
                f32::from(pixels[i * 3]),
                f32::from(pixels[i * 3 + 1]),
                f32::from(pixels[i * 3 + 2]),
            ];
            let mut hit: Option<usize> = None;
            let mut used = mixture.len();
            for k in 0..mixture.len() {
                let m = &mut mixture[k];
                if m.weight < f32::EPSILON {
                    used = k;
                    break;
                }
                let d = [x[0] - m.mean[0], x[1] - m.mean[1], x[2] - m.mean[2]];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if d2 < threshold * m.variance {
                    m.weight += alpha * (1.0 - m.weight);
                    for (mu, dc) in m.mean.iter_mut().zip(d) {
                        *mu += alpha * dc;
                    }
                    m.variance = (m.variance + alpha * (d2 - m.variance)).max(c.min_variance);
                    m.key = m.weight / m.variance.sqrt();
                    // Only the matched component rose: one insertion step keeps order.
                    let mut j = k;
                    while j > 0 && mixture[j - 1].key < mixture[j].key {
                        mixture.swap(j - 1, j);
                        j -= 1;
                    }
                    hit = Some(j);
                    break;
                }
            }
            let hit = hit.unwrap_or_else(|| {
                // Nothing matched: the weakest (or first unused) component becomes x.
                let k = used.min(mixture.len() - 1);
                mixture[k] = Component {
                    weight: c.initial_weight,
                    key: initial_key,
                    variance: c.initial_variance,
                    mean: x,
                };
                k
            });
            let total: f32 = mixture.iter().map(|m| m.weight).sum();
            let scale = 1.0 / total;
            let mut cumulative = 0.0;
            let gaussians = mixture.len();
            let mut background_modes = gaussians;
            for (k, m) in mixture.iter_mut().enumerate() {
                m.weight *= scale;
                m.key *= scale;
                cumulative += m.weight;
                if cumulative > c.background_ratio && background_modes == gaussians {
                    background_modes = k + 1;
                }
            }
            out[i] = u8::from(hit >= background_modes);
        }
    }

    pub fn frames(&self) -> u32 {
        self.frames
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(t: u32, with_object: bool) -> RgbImage {
        RgbImage::from_fn(64, 48, |x, y| {
            // A textured static background with a little noise.
            let n = ((x * 7 + y * 13 + t * 31) % 5) as u8;
            let bg = [(x * 3 % 200) as u8 + n, (y * 5 % 200) as u8 + n, 120 + n];
            let inside = with_object
                && (x as i64 - 20 - t as i64 % 20).abs() < 4
                && (y as i64 - 24).abs() < 4;
            image::Rgb(if inside { [250, 20, 20] } else { bg })
        })
    }

    #[test]
    fn learning_rate_follows_matlab() {
        let mut d = GmmDetector::new(2, 2, GmmConfig::default());
        let frame = RgbImage::new(2, 2);
        let mut mask = Mask::new(2, 2);
        assert_eq!(d.learning_rate(), 1.0);
        d.apply(&frame, &mut mask);
        assert_eq!(d.learning_rate(), 0.5);
        for _ in 1..150 {
            d.apply(&frame, &mut mask);
        }
        assert_eq!(d.learning_rate(), 0.005);
    }

    #[test]
    fn the_first_frame_is_background() {
        let mut d = GmmDetector::new(64, 48, GmmConfig::default());
        let mut mask = Mask::new(64, 48);
        d.apply(&scene(0, true), &mut mask);
        assert_eq!(
            mask.count(),
            0,
            "unlike MOG2, a fresh model calls nothing foreground"
        );
    }

    #[test]
    fn a_moving_object_is_foreground_and_the_background_is_not() {
        let mut d = GmmDetector::new(64, 48, GmmConfig::default());
        let mut mask = Mask::new(64, 48);
        for t in 0..60 {
            d.apply(&scene(t, false), &mut mask);
        }
        assert!(
            mask.count() < 10,
            "background learned: {} false pixels",
            mask.count()
        );
        d.apply(&scene(61, true), &mut mask);
        let x0 = 20 + 61 % 20;
        assert!(mask.get(x0, 24), "the object is foreground");
        assert!(mask.count() >= 40 && mask.count() <= 80, "{}", mask.count());
    }

    #[test]
    fn a_stopped_object_is_absorbed_in_time() {
        let mut d = GmmDetector::new(64, 48, GmmConfig::default());
        let mut mask = Mask::new(64, 48);
        for t in 0..160 {
            d.apply(&scene(t, false), &mut mask);
        }
        // The object stops (t fixed at 0 for its position) and stays.
        let still = scene(0, true);
        d.apply(&still, &mut mask);
        assert!(mask.get(20, 24));
        // ln(0.7/0.95)/ln(0.995) ≈ 61 frames until it joins the background.
        for _ in 0..120 {
            d.apply(&still, &mut mask);
        }
        assert!(!mask.get(20, 24), "absorbed after ~60 frames");
    }
}
