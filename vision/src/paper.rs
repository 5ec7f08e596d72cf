//! The paper's recognition pipeline, exactly as its Algorithm 1 (MRoCS §4.2):
//! GMM foreground per frame → 7×7 median → OR fusion of every frame → fill holes →
//! the largest 8-connected region's Extent → thresholds.

use image::RgbImage;

use crate::Pattern;
use crate::background::gmm::{GmmConfig, GmmDetector};
use crate::filter::MajorityFilter;
use crate::mask::Mask;
use crate::region::{Region, fill_holes, largest_region};

/// The paper's Extent ranges (widened from the ideal 0.5 / 0.785 / 1.0 for curved
/// corners and off-axis views).
pub fn classify_extent(extent: f64) -> Pattern {
    match extent {
        e if (0.45..0.65).contains(&e) => Pattern::Triangle,
        e if (0.65..0.82).contains(&e) => Pattern::Circle,
        e if (0.82..=1.0).contains(&e) => Pattern::Rectangle,
        _ => Pattern::None,
    }
}

/// What the paper's pipeline concluded.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperResult {
    pub pattern: Pattern,
    /// The largest filled region, if any foreground was seen.
    pub region: Option<Region>,
    pub extent: Option<f64>,
    pub frames: u64,
}

/// Algorithm 1, fed one frame at a time; memory is a few masks and the model.
#[derive(Debug, Clone)]
pub struct PaperPipeline {
    detector: GmmDetector,
    filter: MajorityFilter,
    raw: Mask,
    filtered: Mask,
    fused: Mask,
    frames: u64,
}

impl PaperPipeline {
    pub fn new(width: usize, height: usize) -> Self {
        Self::with_config(width, height, GmmConfig::default())
    }

    pub fn with_config(width: usize, height: usize, config: GmmConfig) -> Self {
        Self {
            detector: GmmDetector::new(width, height, config),
            filter: MajorityFilter::new(),
            raw: Mask::new(width, height),
            filtered: Mask::new(width, height),
            fused: Mask::new(width, height),
            frames: 0,
        }
    }

    pub fn push(&mut self, frame: &RgbImage) {
        self.detector.apply(frame, &mut self.raw);
        self.filter.apply(&self.raw, &mut self.filtered);
        self.fused.or_assign(&self.filtered);
        self.frames += 1;
    }

    /// The OR of every filtered mask so far (the paper's Figure 11).
    pub fn fused(&self) -> &Mask {
        &self.fused
    }

    /// The last frame's filtered foreground.
    pub fn last_mask(&self) -> &Mask {
        &self.filtered
    }

    /// The fused mask with its holes filled (Figure 12).
    pub fn filled(&self) -> Mask {
        fill_holes(&self.fused)
    }

    pub fn result(&self) -> PaperResult {
        let region = largest_region(&self.filled());
        let extent = region.map(|r| r.extent());
        PaperResult {
            pattern: extent.map_or(Pattern::None, classify_extent),
            region,
            extent,
            frames: self.frames,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{Shape, draw_filled, synthetic_video, trace_outline};

    #[test]
    fn ideal_rasterised_shapes_have_the_ideal_extents() {
        for (shape, ideal, tol) in [
            (Shape::Triangle, 0.5, 0.02),
            (Shape::Circle, std::f64::consts::FRAC_PI_4, 0.01),
            (Shape::Rectangle, 1.0, 0.01),
        ] {
            let m = draw_filled(shape, 400, 300, [200.0, 150.0], 120.0, 0.0);
            let e = largest_region(&m).unwrap().extent();
            assert!((e - ideal).abs() < tol, "{shape:?}: {e}");
        }
    }

    #[test]
    fn a_traced_outline_filled_classifies_by_extent() {
        for shape in [Shape::Triangle, Shape::Circle, Shape::Rectangle] {
            let ring = trace_outline(shape, 320, 240, [160.0, 120.0], 90.0, 0.0, 5.0);
            let filled = fill_holes(&ring);
            let e = largest_region(&filled).unwrap().extent();
            assert_eq!(classify_extent(e), shape.pattern(), "{shape:?}: extent {e}");
        }
    }

    #[test]
    fn thresholds_are_the_papers() {
        assert_eq!(classify_extent(0.44), Pattern::None);
        assert_eq!(classify_extent(0.45), Pattern::Triangle);
        assert_eq!(classify_extent(0.65), Pattern::Circle);
        assert_eq!(classify_extent(0.82), Pattern::Rectangle);
        assert_eq!(classify_extent(1.0), Pattern::Rectangle);
    }

    #[test]
    fn the_pipeline_recognises_a_dot_flying_each_shape() {
        for shape in [Shape::Triangle, Shape::Circle, Shape::Rectangle] {
            let mut p = PaperPipeline::new(160, 120);
            for frame in synthetic_video(shape, 160, 120, 200, 7) {
                p.push(&frame);
            }
            let r = p.result();
            assert_eq!(
                r.pattern,
                shape.pattern(),
                "{shape:?}: extent {:?}",
                r.extent
            );
            assert_eq!(r.frames, 200);
        }
    }

    #[test]
    fn a_static_scene_is_none() {
        let mut p = PaperPipeline::new(160, 120);
        for frame in synthetic_video(Shape::Circle, 160, 120, 120, 7)
            .into_iter()
            .take(1)
            .cycle()
            .take(120)
        {
            p.push(&frame);
        }
        assert_eq!(p.result().pattern, Pattern::None);
        assert!(p.result().region.is_none());
    }
}
