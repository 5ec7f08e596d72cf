//! How much false foreground a swaying camera leaves after stabilisation: the
//! simulator renders a scene with no drone in it, seen by a follower swaying by a
//! given amplitude (and drifting in position with it, so near things show
//! parallax), and the robust pipeline's foreground is counted. Everything it finds
//! is false. Prints one line per condition.
//!
//!   cargo run --release -p mrocs-bench --bin stabilise_residual

use image::GrayImage;
use sim::dance::{Clutter, Dance, DanceSpec, render_dance};
use sim::render::Environment;
use vision::robust::{CameraPose, RobustPipeline};

fn main() {
    println!("sway°  env      pillar  fg px/frame  flooded  aligned");
    for environment in [Environment::Indoor, Environment::Outdoor] {
        for (sway, pillars) in [(0.0, 0), (1.0, 0), (2.5, 0), (2.5, 1)] {
            let mut spec = DanceSpec::field(Dance::Hover, 7);
            spec.environment = environment;
            spec.sway = f64::to_radians(sway);
            spec.pillars = pillars;
            spec.clutter = Clutter::Nothing;
            spec.codec = None;
            // The dancer far away and tiny: only the background is left to see.
            spec.distance = 400.0;
            let mut pipeline = RobustPipeline::new(640, 360);
            let mut gray = GrayImage::new(1, 1);
            let mut foreground = 0usize;
            let mut frames = 0usize;
            render_dance(&spec, 640, 360, |frame| {
                vision::background::mog2::to_gray(frame, &mut gray);
                pipeline.push_luma(&gray, CameraPose::default());
                frames += 1;
                if frames > 30 {
                    foreground += pipeline.mask().count();
                }
            });
            if let Ok(dir) = std::env::var("DUMP") {
                let name = format!("{dir}/fused-{environment:?}-{sway}-{pillars}.png");
                let _ = pipeline.fused().to_image().save(name);
            }
            let s = pipeline.stats();
            println!(
                "{sway:5.1}  {:8} {pillars:6}  {:11.1}  {:7}  {:7}",
                format!("{environment:?}").to_lowercase(),
                foreground as f64 / (frames - 30) as f64,
                s.flooded,
                s.aligned
            );
        }
    }
}
