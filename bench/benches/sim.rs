//! Simulator video costs per frame: `cargo bench -p mrocs-bench --bench sim`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use image::RgbImage;
use sim::camera::{Camera, Pose};
use sim::dynamics::Body;
use sim::encoder::{EncoderConfig, VideoEncoder};
use sim::render::{DroneLook, Environment, Imaging, Scene, render};

fn frames(c: &mut Criterion) {
    let camera = Camera::ardrone_front();
    let viewer = Pose::front_camera(&Body::at([0.0, 0.0, 1.0], 0.0));
    let forager = [DroneLook::standard(Body::at(
        [5.0, 0.5, 1.2],
        std::f64::consts::PI,
    ))];
    let mut image = RgbImage::new(640, 360);
    for env in [Environment::Indoor, Environment::Outdoor] {
        let scene = Scene::new(env, 1);
        let mut seed = 0;
        c.bench_function(&format!("sim/render_{env:?}_640x360").to_lowercase(), |b| {
            b.iter(|| {
                seed += 1;
                let imaging = Imaging {
                    frame_seed: seed,
                    ..Imaging::default()
                };
                render(
                    &camera,
                    &scene,
                    &viewer,
                    black_box(&forager),
                    &imaging,
                    &mut image,
                );
            })
        });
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
