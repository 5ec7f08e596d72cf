//! Where the robust recogniser's time goes, stage by stage, on a real video file:
//! the file is decoded into memory first (grey frames), then every stage runs over
//! all frames on one thread, best of 3.
//!
//!   cargo run --release -p mrocs-bench --bin vision_stages -- FILE.mp4

use image::GrayImage;
use mrocs_bench::best_of_3;
use vision::Mask;
use vision::background::mog2::{Mog2, Mog2Config, Roles};
use vision::filter::MajorityFilter;
use vision::robust::{CameraPose, RobustPipeline};
use vision::stabilise::pyramid::Pyramid;
use vision::stabilise::warp::warp_into;
use vision::stabilise::{Stabiliser, StabiliserConfig};
use vision::tracking::{TrackerConfig, blobs};

fn main() {
    let path = std::env::args().nth(1).expect("usage: vision_stages FILE");
    let frames = mrocs_bench::decode_video(&path, false).luma;
    let n = frames.len();
    let (w, h) = (frames[0].width() as usize, frames[0].height() as usize);
    let ms = |s: f64| 1000.0 * s / n as f64;
    println!("{path}: {n} frames of {w}x{h}, ms per frame, one thread, best of 3");

    let whole = best_of_3(|| {
        let mut p = RobustPipeline::new(w, h);
        for f in &frames {
            p.push_luma(f, CameraPose::default());
        }
        std::hint::black_box(p.result());
    });
    println!(
        "  whole pipeline (stabilise .. classify)  {:7.3}",
        ms(whole)
    );

    let mut pyramid = Pyramid::default();
    let t = best_of_3(|| {
        for f in &frames {
            pyramid.build(f, 2, 4);
        }
    });
    println!("  pyramid                                 {:7.3}", ms(t));

    let mut motions = Vec::with_capacity(n);
    let t = best_of_3(|| {
        motions.clear();
        let mut s = Stabiliser::new(StabiliserConfig::default());
        for f in &frames {
            motions.push(s.push(f, None));
        }
    });
    println!("  stabiliser (pyramid + alignment)        {:7.3}", ms(t));
    let aligned = motions.iter().filter(|m| m.aligned).count();
    println!("    aligned {aligned}/{n}");

    // Into one buffer, as the pipeline warps each frame into the same one (a
    // buffer per frame would time the memory's bandwidth, not the warp).
    let (mut out, mut valid) = (GrayImage::new(w as u32, h as u32), Vec::new());
    let t = best_of_3(|| {
        for (f, m) in frames.iter().zip(&motions) {
            warp_into(f, &m.frame_from_canvas, &mut out, &mut valid);
            std::hint::black_box((&out, &valid));
        }
    });
    println!("  warp                                    {:7.3}", ms(t));
    let warped: Vec<(GrayImage, Vec<u8>)> = frames
        .iter()
        .zip(&motions)
        .map(|(f, m)| {
            let (mut out, mut valid) = (GrayImage::new(1, 1), Vec::new());
            warp_into(f, &m.frame_from_canvas, &mut out, &mut valid);
            (out, valid)
        })
        .collect();

    let mut masks = Vec::with_capacity(n);
    let mut general = 0;
    let mut modes = Vec::new();
    let t = best_of_3(|| {
        masks.clear();
        general = 0;
        let mut model = Mog2::new(w, h, Mog2Config::default());
        for (img, valid) in &warped {
            let mut mask = Mask::new(w, h);
            let roles = Roles {
                valid: Some(valid),
                ..Roles::default()
            };
            model.apply_within(img, &roles, &mut mask);
            general += model.general_updates();
            masks.push(mask);
        }
        modes = model.modes_in_use();
    });
    println!("  background model                        {:7.3}", ms(t));
    println!(
        "    general updates {:.0} px per frame",
        general as f64 / n as f64
    );

    let mut filtered = Vec::with_capacity(n);
    let mut filter = MajorityFilter::with_radius(2);
    let t = best_of_3(|| {
        filtered.clear();
        for m in &masks {
            let mut out = Mask::new(w, h);
            filter.apply(m, &mut out);
            filtered.push(out);
        }
    });
    println!("  5x5 majority                            {:7.3}", ms(t));
    let fg: usize = filtered.iter().map(Mask::count).sum();
    println!("    foreground {:.0} px per frame", fg as f64 / n as f64);

    let config = TrackerConfig::default();
    let t = best_of_3(|| {
        for m in &filtered {
            std::hint::black_box(blobs(m, &config));
        }
    });
    println!("  blobs                                   {:7.3}", ms(t));
}
