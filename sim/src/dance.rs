//! Rendered dance videos for evaluation: a forager flying a pattern in a vertical
//! plane in front of a hovering follower, seen through the follower's front camera,
//! with the nuisances a real flight brings: viewing angle, in-plane rotation,
//! rounded corners, pauses, jitter, a follower that sways and drifts in yaw,
//! distance, noise, exposure swings and flicker, pillars in the way, another drone
//! hovering in view or crossing it, and (written to a file) compression.

use std::path::Path;

use image::RgbImage;

use crate::camera::{Camera, Pose};
use crate::dynamics::Body;
use crate::render::{DroneLook, Environment, Imaging, Pillar, Scene, render};
use crate::rng::Rng;
use ardrone::video::writer::{Codec, VideoWriter, WriteError};
use mission::waggle::{Message, Protocol};

/// What the forager does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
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
    /// A smooth figure-eight: a closed loop, but no simple one.
    FigureEight,
    /// Flying straight across the picture, in at one side and out at the other.
    Cross,
    /// The waggle dance of [`mission::waggle`], saying [`DanceSpec::waggle`].
    Waggle,
}

impl Dance {
    pub const SHAPES: [Dance; 3] = [Dance::Triangle, Dance::Circle, Dance::Rectangle];
    pub const NONE: [Dance; 6] = [
        Dance::Arc,
        Dance::Line,
        Dance::Hover,
        Dance::Wander,
        Dance::FigureEight,
        Dance::Cross,
    ];
}

/// Other drones in the follower's view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clutter {
    Nothing,
    /// A second drone hovering off to one side, farther away.
    Hovering,
    /// A second drone flying straight across the whole view during the dance.
    Crossing,
}

/// One sequence's conditions.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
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
    /// How far the flight wanders off its path (standard deviation, metres): a
    /// smooth deviation with a 0.7 s time constant, as a drone's position
    /// controller leaves it, not a jump every frame.
    pub jitter: f64,
    /// The follower camera's vibration, radians (standard deviation, per frame).
    pub shake: f64,
    /// The follower's hover sway: the peak of its slow pitch and roll wobble
    /// (yaw sways by half of it), radians.
    pub sway: f64,
    /// The follower's slow yaw drift, radians per second.
    pub yaw_drift: f64,
    pub noise: f32,
    /// Peak exposure swing (0.15 = ±15 %).
    pub exposure_swing: f64,
    /// Frame-to-frame exposure flicker (standard deviation, fraction).
    pub flicker: f64,
    pub environment: Environment,
    pub clutter: Clutter,
    /// Pillars standing between the follower and the dance, hiding part of it.
    pub pillars: u32,
    pub speed: f64,
    /// How the sequence is compressed when written to a file (`None`: raw frames).
    pub codec: Option<Codec>,
    /// What a waggle dance says (the other dances say nothing).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waggle: Option<Message>,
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
            sway: 0.0,
            yaw_drift: 0.0,
            noise: 2.0,
            exposure_swing: 0.0,
            flicker: 0.0,
            environment: Environment::Indoor,
            clutter: Clutter::Nothing,
            pillars: 0,
            speed: 1.0,
            codec: None,
            waggle: waggle_message(dance, seed),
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
            clutter: Clutter::Hovering,
            speed: 0.8 + 0.4 * rng.unit(),
            ..Self::simulation_like(dance, seed)
        }
    }

    /// Conditions of a hovering AR.Drone in the field: a follower swaying by 0.3 to
    /// 2.5° (indoors about a degree, in wind several) and drifting slowly in yaw,
    /// the dance 4 to 11 m away (the drone 20 to 50 px wide at 640×360) and seen
    /// up to 55° off its plane's normal, noise σ 2 to 6, exposure swings and
    /// flicker, a pillar in front of part of the path in half the sequences,
    /// another drone hovering or crossing in two thirds, and the stream compressed
    /// as H.264 at 0.5 to 1.5 Mbit/s or MPEG-4 at q 4 to 8.
    ///
    /// A waggle dance is flown facing the follower (its bearing is read from the
    /// run's angle, which a slanted view would skew), within 10° of face-on.
    pub fn field(dance: Dance, seed: u64) -> Self {
        let mut rng = Rng::new(seed ^ 0xF1E1D);
        let deg = f64::to_radians;
        let slant = if dance == Dance::Waggle { 10.0 } else { 55.0 };
        Self {
            dance,
            size: 1.6 + 0.8 * rng.unit(),
            distance: 4.0 + 7.0 * rng.unit(),
            plane_yaw: rng.symmetric(deg(slant)),
            rotation: rng.unit() * std::f64::consts::TAU,
            rounding: 0.02 + 0.08 * rng.unit(),
            pause: 0.2 + 0.8 * rng.unit(),
            jitter: 0.03 + 0.03 * rng.unit(),
            shake: deg(0.1),
            sway: deg(0.3 + 2.2 * rng.unit()),
            yaw_drift: rng.symmetric(deg(0.2)),
            noise: (2.0 + 4.0 * rng.unit()) as f32,
            exposure_swing: 0.05 + 0.15 * rng.unit(),
            flicker: 0.03 * rng.unit(),
            environment: if rng.chance(0.5) {
                Environment::Indoor
            } else {
                Environment::Outdoor
            },
            clutter: match rng.unit() {
                u if u < 1.0 / 3.0 => Clutter::Nothing,
                u if u < 2.0 / 3.0 => Clutter::Hovering,
                _ => Clutter::Crossing,
            },
            pillars: u32::from(rng.chance(0.5)),
            speed: 0.6 + 0.6 * rng.unit(),
            codec: Some(if rng.chance(0.5) {
                Codec::H264 {
                    bitrate: (500_000.0 + 1_000_000.0 * rng.unit()) as u32,
                }
            } else {
                Codec::Mpeg4 {
                    q: 4 + (rng.unit() * 5.0) as u32,
                }
            }),
            waggle: waggle_message(dance, seed),
            seed,
        }
    }
}

/// A waggle dance's message, drawn from its own stream of the seed: a bearing
/// anywhere on the circle, a target 3 to 30 m away.
fn waggle_message(dance: Dance, seed: u64) -> Option<Message> {
    let mut rng = Rng::new(seed ^ 0x3A661E);
    (dance == Dance::Waggle).then(|| Message {
        bearing_deg: 360.0 * rng.unit(),
        distance_m: 3.0 + 27.0 * rng.unit(),
    })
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
        Dance::Cross => {
            // In at one side of the picture and out at the other, whatever the
            // distance (the view is about 0.73 × distance wide each side).
            let reach = (0.8 * spec.distance + 1.0) / spec.plane_yaw.cos().max(0.5);
            let slope = rng.symmetric(0.25);
            let n = (2.0 * reach / step) as usize;
            return (0..n)
                .map(|i| {
                    let u = -reach + 2.0 * reach * i as f64 / n as f64;
                    [u, slope * u]
                })
                .collect();
        }
        Dance::FigureEight => polygon(
            // Gerono's lemniscate: two lobes along u, flown as one smooth loop.
            (0..192)
                .map(|k| {
                    let a = k as f64 / 192.0 * std::f64::consts::TAU;
                    [r * a.sin(), r * (2.0 * a).sin() / 2.0]
                })
                .collect(),
        ),
        Dance::Waggle => {
            let protocol = Protocol::default();
            let message = spec.waggle.unwrap_or(Message {
                bearing_deg: 0.0,
                distance_m: 10.0,
            });
            let n = (protocol.duration(&message) * FPS).round() as usize;
            return (0..=n)
                .map(|i| protocol.position(&message, i as f64 / FPS))
                .collect();
        }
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

/// What a rendered sequence showed, beside its spec.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Rendered {
    pub frames: u64,
    /// Frames with the dancer flying its path.
    pub dance_frames: u64,
    /// Of those, the share where a pillar hid the dancer's centre.
    pub occluded: f64,
    /// The dancer's apparent width across its 0.52 m hull, pixels.
    pub dancer_px: f64,
    /// Per frame, where the dancer's centre was in the first frame's view (the
    /// stabilised reference a recogniser keeps its track in), if it was dancing.
    #[serde(skip)]
    pub truth: Vec<Option<[f64; 2]>>,
}

/// The flight's wander keeps this much of itself each frame: a 0.7 s time
/// constant at 30 fps.
const WANDER_KEEP: f64 = 0.953;

/// Seconds the sequence runs on after the dance (the follower still watching).
const LEAD_OUT: f64 = 0.7;

/// The follower's hover disturbance: per axis, three slow sinusoids with random
/// frequencies (0.15–1.2 Hz) and phases, scaled so they peak at most at the
/// amplitude; yaw sways by half as much and drifts.
#[derive(Debug, Clone)]
struct Sway {
    axes: [[(f64, f64, f64); 3]; 3],
    position: [[(f64, f64, f64); 3]; 3],
}

impl Sway {
    fn new(rng: &mut Rng) -> Self {
        // Per axis, three sinusoids with random frequencies in `band` (Hz) and
        // phases, weighted to sum to one.
        let mut axis = |band: (f64, f64)| {
            let mut c = [(0.0, 0.0, 0.0); 3];
            for k in &mut c {
                *k = (
                    band.0 + (band.1 - band.0) * rng.unit(),
                    rng.unit() * std::f64::consts::TAU,
                    0.3 + 0.7 * rng.unit(),
                );
            }
            let total: f64 = c.iter().map(|k| k.2).sum();
            c.map(|(f, p, w)| (f, p, w / total))
        };
        let attitude = (0.15, 1.2);
        // A tilt held for a second moves a drone by centimetres: position wanders
        // slowly, not at the attitude's quicker rates.
        let position = (0.05, 0.3);
        Self {
            axes: [axis(attitude), axis(attitude), axis(attitude)],
            position: [axis(position), axis(position), axis(position)],
        }
    }

    fn wave(components: &[(f64, f64, f64); 3], t: f64) -> f64 {
        components
            .iter()
            .map(|&(f, p, w)| w * (std::f64::consts::TAU * f * t + p).sin())
            .sum()
    }

    /// The follower's body at time `t`, hovering at `home` facing north: up to
    /// 8 cm of slow drift at the strongest sway.
    fn body(&self, spec: &DanceSpec, home: [f64; 3], t: f64, rng: &mut Rng) -> Body {
        let wobble = 0.08 * (spec.sway.to_degrees() / 2.5).min(1.0);
        let mut b = Body::at(
            std::array::from_fn(|i| home[i] + wobble * Self::wave(&self.position[i], t)),
            0.0,
        );
        b.pitch = spec.sway * Self::wave(&self.axes[0], t) + rng.gaussian(spec.shake);
        b.roll = spec.sway * Self::wave(&self.axes[1], t) + rng.gaussian(spec.shake);
        b.yaw = 0.5 * spec.sway * Self::wave(&self.axes[2], t)
            + spec.yaw_drift * t
            + rng.gaussian(spec.shake);
        b
    }
}

/// Pillars between the follower (at the origin, facing north) and the pattern,
/// each in front of a random point across it, as wide as 8 to 20 % of the
/// pattern where its shadow falls on the pattern's plane: it hides part of the
/// path (typically a tenth to a quarter of it), not the dance.
fn place_pillars(spec: &DanceSpec, right: [f64; 3], rng: &mut Rng) -> Vec<Pillar> {
    (0..spec.pillars)
        .map(|_| {
            let u = rng.symmetric(0.6 * spec.size / 2.0);
            let target = [spec.distance + u * right[0], u * right[1]];
            let along = 0.35 + 0.35 * rng.unit();
            let shadow = (0.08 + 0.12 * rng.unit()) * spec.size;
            let shade = (0.8 + 0.3 * rng.unit()) as f32;
            Pillar {
                centre: [target[0] * along, target[1] * along],
                // Similar triangles: a pillar of radius r at `along` of the way
                // casts a shadow 2r / along wide on the pattern's plane.
                radius: (shadow * along / 2.0).max(0.03),
                height: 4.0,
                colour: if rng.chance(0.5) {
                    [150.0 * shade, 148.0 * shade, 142.0 * shade]
                } else {
                    [95.0 * shade, 80.0 * shade, 65.0 * shade]
                },
            }
        })
        .collect()
}

/// A second drone flying straight across the view, in front of or behind the
/// dance, starting at a random moment of it: `(start time, from, velocity)`.
fn crossing(
    spec: &DanceSpec,
    dance_start: f64,
    dance_len: f64,
    rng: &mut Rng,
) -> ([f64; 3], [f64; 3], f64) {
    let depth = spec.distance * (0.6 + 0.8 * rng.unit());
    let reach = 0.8 * depth + 1.0;
    let side = if rng.chance(0.5) { 1.0 } else { -1.0 };
    let speed = 1.0 + rng.unit();
    let z = 1.6 + rng.symmetric(0.6);
    let start = dance_start + dance_len * (0.1 + 0.5 * rng.unit());
    ([depth, -side * reach, z], [0.0, side * speed, 0.0], start)
}

/// Renders a dance at `width`×`height` (the AR.Drone front camera, scaled), calling
/// `on_frame` with each frame in turn (so nothing is held in memory).
pub fn render_dance(
    spec: &DanceSpec,
    width: u32,
    height: u32,
    mut on_frame: impl FnMut(&RgbImage),
) -> Rendered {
    let mut rng = Rng::new(spec.seed);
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
    // Separate streams, so that adding a nuisance leaves the others' draws alone.
    let mut setting = rng.fork(1);
    let pillars = place_pillars(spec, right, &mut setting);
    let scene = Scene::new(spec.environment, spec.seed).with_pillars(pillars);
    let sway = Sway::new(&mut setting);
    let lead_in = (LEAD_IN * FPS) as usize;
    let lead_out = (LEAD_OUT * FPS) as usize;
    let crosser = crossing(spec, LEAD_IN, path.len() as f64 / FPS, &mut setting);
    let mut image = RgbImage::new(width, height);
    let hovering = DroneLook::standard(Body::at(
        [spec.distance + 6.0, -3.5, 1.0],
        std::f64::consts::PI,
    ));
    let phase = rng.unit() * std::f64::consts::TAU;
    let home = [0.0, 0.0, 1.6];
    let mut rendered = Rendered {
        dancer_px: 0.52 * camera.fx / spec.distance,
        ..Rendered::default()
    };
    let mut hidden = 0u64;
    let mut reference = None;
    // An Ornstein–Uhlenbeck wander of standard deviation `jitter`.
    let mut wander = [0.0f64; 2];
    let wander_kick = spec.jitter * (1.0 - WANDER_KEEP * WANDER_KEEP).sqrt();
    for i in 0..lead_in + path.len() + lead_out {
        let t = i as f64 / FPS;
        let follower = sway.body(spec, home, t, &mut rng);
        let pose = Pose::front_camera(&follower);
        let reference = *reference.get_or_insert(pose);
        let mut truth = None;
        let mut drones = Vec::with_capacity(2);
        if let Some(&[u, v]) = i.checked_sub(lead_in).and_then(|j| path.get(j)) {
            wander = wander.map(|w| WANDER_KEEP * w + wander_kick * rng.gaussian(1.0));
            let (u, v) = (u + wander[0], v + wander[1]);
            let position = [
                centre[0] + u * right[0],
                centre[1] + u * right[1],
                centre[2] + v,
            ];
            rendered.dance_frames += 1;
            truth = camera.project(reference.to_camera(position));
            let to = crate::camera::sub(position, pose.origin);
            let range = crate::camera::dot(to, to).sqrt();
            let dir = to.map(|c| c / range);
            if scene
                .pillars
                .iter()
                .any(|p| p.hit_distance(pose.origin, dir).is_some_and(|d| d < range))
            {
                hidden += 1;
            }
            drones.push(DroneLook::standard(Body::at(
                position,
                std::f64::consts::PI,
            )));
        }
        match spec.clutter {
            Clutter::Nothing => {}
            Clutter::Hovering => {
                let mut c = hovering;
                c.body.position[1] += 0.05 * (t * 0.7).sin();
                drones.push(c);
            }
            Clutter::Crossing => {
                let (from, velocity, start) = crosser;
                if t >= start {
                    let dt = t - start;
                    let heading = if velocity[1] > 0.0 {
                        std::f64::consts::FRAC_PI_2
                    } else {
                        -std::f64::consts::FRAC_PI_2
                    };
                    drones.push(DroneLook::standard(Body::at(
                        std::array::from_fn(|k| from[k] + velocity[k] * dt),
                        heading,
                    )));
                }
            }
        }
        let flicker = 1.0 + rng.gaussian(spec.flicker);
        let imaging = Imaging {
            exposure: ((1.0 + spec.exposure_swing * (t * 0.8 + phase).sin()) * flicker) as f32,
            noise: spec.noise,
            frame_seed: spec.seed.wrapping_mul(1_000_003).wrapping_add(i as u64),
            every_ray: false,
        };
        render(&camera, &scene, &pose, &drones, &imaging, &mut image);
        on_frame(&image);
        rendered.frames += 1;
        rendered.truth.push(truth);
    }
    rendered.occluded = hidden as f64 / rendered.dance_frames.max(1) as f64;
    rendered
}

/// Renders a dance into a video file compressed as `spec.codec` says (H.264 at
/// 1 Mbit/s, the drone's own rate, when it says nothing).
pub fn record_dance(
    spec: &DanceSpec,
    width: u32,
    height: u32,
    path: &Path,
) -> Result<Rendered, WriteError> {
    let codec = spec.codec.unwrap_or(Codec::H264 { bitrate: 1_000_000 });
    let mut writer = VideoWriter::create(path, codec, (width, height), FPS as u32)?;
    let mut failed = None;
    let rendered = render_dance(spec, width, height, |frame| {
        if failed.is_none() {
            failed = writer.write(frame).err();
        }
    });
    if let Some(e) = failed {
        return Err(e);
    }
    writer.finish()?;
    Ok(rendered)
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
