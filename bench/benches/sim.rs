//! Simulator video costs per frame: `cargo bench -p mrocs-bench --bench sim`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use image::RgbImage;
use sim::camera::{Camera, Pose};
use sim::dynamics::Body;
use sim::encoder::{EncoderConfig, VideoEncoder};
use sim::render::{DroneLook, Environment, Imaging, Scene, render};

/// A hovering follower's view: swaying a few degrees (as the AR.Drone's
/// attitude control holds it) and slowly turning, so that frames differ.
fn swaying(k: u64) -> Pose {
    let t = k as f64 / 30.0;
    let mut body = Body::at([0.0, 0.0, 1.0], 0.4 * (0.3 * t).sin());
    (body.pitch, body.roll) = (0.05 * (1.7 * t).sin(), 0.04 * (2.3 * t).cos());
    Pose::front_camera(&body)
}

fn frames(c: &mut Criterion) {
    let camera = Camera::ardrone_front();
    let forager = [DroneLook::standard(Body::at(
        [5.0, 0.5, 1.2],
        std::f64::consts::PI,
    ))];
    let mut image = RgbImage::new(640, 360);
    for env in [Environment::Indoor, Environment::Outdoor] {
        let scene = Scene::new(env, 1);
        // The renderer, and the same with every pixel's ray cast (its reference).
        for every_ray in [false, true] {
            let name = if every_ray {
                "render_every_ray"
            } else {
                "render"
            };
            let mut k = 0;
            c.bench_function(&format!("sim/{name}_{env:?}_640x360").to_lowercase(), |b| {
                b.iter(|| {
                    k += 1;
                    let imaging = Imaging {
                        frame_seed: k,
                        every_ray,
                        ..Imaging::default()
                    };
                    render(
                        &camera,
                        &scene,
                        &swaying(k),
                        black_box(&forager),
                        &imaging,
                        &mut image,
                    );
                })
            });
        }
    }
    let mut encoder = VideoEncoder::new(EncoderConfig::default()).expect("libx264");
    let mut t = 0;
    c.bench_function("sim/encode_h264_640x360", |b| {
        b.iter(|| {
            t += 33;
            encoder
                .encode(black_box(&image), t, false)
                .expect("encodes")
        })
    });
}

criterion_group!(benches, frames);
criterion_main!(benches);
