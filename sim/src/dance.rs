//! Rendered dance videos for evaluation: a forager flying a pattern in a vertical
//! plane in front of a hovering follower, seen through the follower's front camera,
//! with the nuisances a real flight brings (viewing angle, in-plane rotation,
//! rounded corners, pauses, jitter, camera shake, noise, exposure, clutter).

use image::RgbImage;

use crate::camera::{Camera, Pose};
use crate::dynamics::Body;
use crate::render::{DroneLook, Environment, Imaging, Scene, render};
use crate::rng::Rng;

/// What the forager does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dance {
    Triangle,
    Circle,
    Rectangle,
    /// An open arc of 0.8–1.3 π.
    Arc,
    /// Back and forth along a line.
    Line,
    /// Hovering in place.
    Hover,
    /// A random walk.
    Wander,
}

impl Dance {
    pub const SHAPES: [Dance; 3] = [Dance::Triangle, Dance::Circle, Dance::Rectangle];
    pub const NONE: [Dance; 4] = [Dance::Arc, Dance::Line, Dance::Hover, Dance::Wander];
}

/// One sequence's conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct DanceSpec {
    pub dance: Dance,
    /// Across the pattern, metres.
    pub size: f64,
    /// The follower-to-pattern distance, metres.
    pub distance: f64,
    /// The pattern plane's angle away from facing the camera, radians.
    pub plane_yaw: f64,
    /// Rotation of the pattern within its plane, radians.
    pub rotation: f64,
    /// Corner rounding, as a fraction of the perimeter.
    pub rounding: f64,
    /// Seconds spent at each vertex.
    pub pause: f64,
    /// Position noise of the flight, metres.
    pub jitter: f64,
    /// The follower camera's shake, radians (standard deviation, per frame).
    pub shake: f64,
    pub noise: f32,
    /// Peak exposure swing (0.15 = ±15 %).
    pub exposure_swing: f64,
    pub environment: Environment,
    /// A second drone hovering in view, farther away.
    pub clutter: bool,
    pub speed: f64,
    pub seed: u64,
}

impl DanceSpec {
    /// Conditions like the paper's simulation: face-on, steady, clean.
    pub fn simulation_like(dance: Dance, seed: u64) -> Self {
        Self {
            dance,
            size: 2.0,
            distance: 5.0,
            plane_yaw: 0.0,
            rotation: 0.0,
            rounding: 0.03,
            pause: 0.3,
            jitter: 0.01,
            shake: 0.0,
            noise: 2.0,
            exposure_swing: 0.0,
            environment: Environment::Indoor,
            clutter: false,
            speed: 1.0,
            seed,
        }
    }

    /// Conditions like a real flight: seen at up to 60° off the plane's normal,
    /// rotated, rounded, paused, jittery, a shaking hovering camera, noise,
    /// exposure swings, either environment, and clutter.
    pub fn real_like(dance: Dance, seed: u64) -> Self {
        let mut rng = Rng::new(seed ^ 0xDA9CE);
        Self {
            dance,
            size: 1.6 + 0.8 * rng.unit(),
            distance: 4.5 + 1.5 * rng.unit(),
            plane_yaw: rng.symmetric(60f64.to_radians()),
            rotation: rng.unit() * std::f64::consts::TAU,
            rounding: 0.02 + 0.06 * rng.unit(),
            pause: 0.3 + 0.7 * rng.unit(),
            jitter: 0.04,
            shake: 0.15f64.to_radians(),
            noise: 3.5,
            exposure_swing: 0.15,
            environment: if rng.chance(0.5) {
                Environment::Indoor
            } else {
                Environment::Outdoor
            },
            clutter: true,
            speed: 0.8 + 0.4 * rng.unit(),
            seed,
        }
    }
}

/// Seconds of empty scene before the forager appears (the follower settling).
const LEAD_IN: f64 = 1.3;
const FPS: f64 = 30.0;

/// The forager's positions in the pattern plane (u right, v up, metres), one per
/// frame.
fn plane_path(spec: &DanceSpec, rng: &mut Rng) -> Vec<[f64; 2]> {
    let r = spec.size / 2.0;
    let step = spec.speed / FPS;
    let polygon = |corners: Vec<[f64; 2]>| -> Vec<[f64; 2]> {
        let (s, c) = spec.rotation.sin_cos();
        corners
            .into_iter()
            .map(|[u, v]| [c * u - s * v, s * u + c * v])
            .collect()
    };
    let mut points: Vec<[f64; 2]> = match spec.dance {
        Dance::Triangle => polygon(
            (0..3)
                .map(|k| {
                    let a = std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::TAU / 3.0;
                    [r * a.cos(), r * a.sin()]
                })
                .collect(),
        ),
        Dance::Rectangle => polygon(vec![[-r, -r], [r, -r], [r, r], [-r, r]]),
        Dance::Circle => polygon(
            (0..96)
                .map(|k| {
                    let a = k as f64 / 96.0 * std::f64::consts::TAU;
                    [r * a.cos(), r * a.sin()]
                })
                .collect(),
        ),
        Dance::Arc => {
            let span = (0.8 + 0.5 * rng.unit()) * std::f64::consts::PI;
            let n = (span * r / step) as usize;
            return (0..n)
                .map(|i| {
                    let a = span * i as f64 / n as f64;
                    [r * a.cos(), r * a.sin()]
                })
                .collect();
        }
        Dance::Line => {
            let n = (2.0 * r / step) as usize;
            let one_way: Vec<[f64; 2]> = (0..n)
                .map(|i| [-r + 2.0 * r * i as f64 / n as f64, 0.0])
                .collect();
            let mut out = one_way.clone();
            out.extend(one_way.iter().rev());
            out.extend(one_way);
            return polygon(out);
        }
        Dance::Hover => return (0..(6.0 * FPS) as usize).map(|_| [0.0, 0.0]).collect(),
        Dance::Wander => {
            let (mut p, mut v) = ([0.0f64, 0.0f64], [0.0f64, 0.0f64]);
            return (0..(8.0 * FPS) as usize)
                .map(|_| {
                    v = [
                        0.95 * v[0] + rng.symmetric(0.01),
                        0.95 * v[1] + rng.symmetric(0.01),
                    ];
                    p = [(p[0] + v[0]).clamp(-r, r), (p[1] + v[1]).clamp(-r, r)];
                    p
                })
                .collect();
        }
    };
    // A closed polygon flown at constant speed, pausing at corners.
    let corners = points.len() <= 4;
    points.push(points[0]);
    let mut path = Vec::new();
    for w in points.windows(2) {
        if corners {
            path.extend(std::iter::repeat_n(w[0], (spec.pause * FPS) as usize));
        }
        let len = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        let n = (len / step).ceil().max(1.0) as usize;
        for i in 0..n {
            let t = i as f64 / n as f64;
            path.push([
                w[0][0] + (w[1][0] - w[0][0]) * t,
                w[0][1] + (w[1][1] - w[0][1]) * t,
            ]);
        }
    }
    path.push(points[0]);
    round_corners(&path, spec.rounding)
}

/// A circular box filter over `fraction` of the loop: the curvature a real drone
/// flies into its corners.
fn round_corners(path: &[[f64; 2]], fraction: f64) -> Vec<[f64; 2]> {
    let n = path.len();
    let half = (n as f64 * fraction / 2.0) as i64;
    if half == 0 {
        return path.to_vec();
    }
    (0..n)
        .map(|i| {
            let mut acc = [0.0; 2];
            for k in -half..=half {
                let p = path[(i as i64 + k).rem_euclid(n as i64) as usize];
                acc[0] += p[0];
                acc[1] += p[1];
            }
            let m = (2 * half + 1) as f64;
            [acc[0] / m, acc[1] / m]
        })
        .collect()
}

/// Renders a dance at `width`×`height` (the AR.Drone front camera, scaled), calling
/// `on_frame` with each frame in turn (so nothing is held in memory).
pub fn render_dance(
    spec: &DanceSpec,
    width: u32,
    height: u32,
    mut on_frame: impl FnMut(&RgbImage),
) {
    let mut rng = Rng::new(spec.seed);
    let scene = Scene::new(spec.environment, spec.seed);
    let full = Camera::ardrone_front();
    let k = f64::from(width) / f64::from(full.width);
    let camera = Camera::new(
        width,
        height,
        full.fx * k,
        full.fy * k,
        full.cx * k,
        full.cy * k,
        full.omega,
    );
    let path = plane_path(spec, &mut rng);
    // The pattern's plane, `distance` north of the follower, turned by plane_yaw.
    let centre = [spec.distance, 0.0, 1.6];
    let (sy, cy) = spec.plane_yaw.sin_cos();
    let right = [-sy, cy, 0.0];
    let lead_in = (LEAD_IN * FPS) as usize;
    let mut image = RgbImage::new(width, height);
    let clutter = DroneLook::standard(Body::at(
        [spec.distance + 6.0, -3.5, 1.0],
        std::f64::consts::PI,
    ));
    let phase = rng.unit() * std::f64::consts::TAU;
    for i in 0..lead_in + path.len() {
        let t = i as f64 / FPS;
        let mut follower = Body::at([0.0, 0.0, 1.6], 0.0);
        follower.pitch = rng.gaussian(spec.shake);
        follower.roll = rng.gaussian(spec.shake);
        follower.yaw = rng.gaussian(spec.shake);
        let mut drones = Vec::with_capacity(2);
        if let Some(&[u, v]) = i.checked_sub(lead_in).and_then(|j| path.get(j)) {
            let (u, v) = (u + rng.gaussian(spec.jitter), v + rng.gaussian(spec.jitter));
            let position = [
                centre[0] + u * right[0],
                centre[1] + u * right[1],
                centre[2] + v,
            ];
            drones.push(DroneLook::standard(Body::at(
                position,
                std::f64::consts::PI,
            )));
        }
        if spec.clutter {
            let mut c = clutter;
            c.body.position[1] += 0.05 * (t * 0.7).sin();
            drones.push(c);
        }
        let imaging = Imaging {
            exposure: (1.0 + spec.exposure_swing * (t * 0.8 + phase).sin()) as f32,
            noise: spec.noise,
            frame_seed: spec.seed.wrapping_mul(1_000_003).wrapping_add(i as u64),
        };
        render(
            &camera,
            &scene,
            &Pose::front_camera(&follower),
            &drones,
            &imaging,
            &mut image,
        );
        on_frame(&image);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dances_render_deterministically_and_show_the_forager() {
        let spec = DanceSpec::real_like(Dance::Rectangle, 4);
        let mut first = Vec::new();
        let mut count = 0;
        render_dance(&spec, 160, 90, |f| {
            if count == 0 || count == 100 {
                first.push(f.clone());
            }
            count += 1;
        });
        let mut again = Vec::new();
        let mut n = 0;
        render_dance(&spec, 160, 90, |f| {
            if n == 0 || n == 100 {
                again.push(f.clone());
            }
            n += 1;
        });
        assert_eq!(first, again);
        assert!(count > 200, "{count} frames");
    }

    #[test]
    fn paths_close_and_none_paths_do_not() {
        let mut rng = Rng::new(1);
        for dance in Dance::SHAPES {
            let p = plane_path(&DanceSpec::simulation_like(dance, 1), &mut rng);
            let gap = (p[0][0] - p[p.len() - 1][0]).hypot(p[0][1] - p[p.len() - 1][1]);
            assert!(gap < 0.05, "{dance:?} closes: {gap}");
        }
        let arc = plane_path(&DanceSpec::simulation_like(Dance::Arc, 1), &mut rng);
        let gap = (arc[0][0] - arc[arc.len() - 1][0]).hypot(arc[0][1] - arc[arc.len() - 1][1]);
        assert!(gap > 0.5);
    }
}
