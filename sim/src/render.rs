//! Rendering a drone's front-camera view by ray casting: a textured environment
//! (an indoor room, or sky and ground outdoors), the other drones as true-size
//! AR.Drone 2.0 bodies with their indoor hull and LEDs, then exposure and sensor
//! noise. Every pixel's ray comes from the calibrated lens model, so distortion is
//! exact and a drone appears where [`Camera::project`] says.

use image::RgbImage;

use crate::camera::{Camera, Pose, dot, sub};
use crate::dynamics::Body;
use crate::rng::Rng;

/// Where the drones fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Environment {
    /// A 16 × 12 × 4 m room: plank floor, walls with posters, lit ceiling.
    Indoor,
    /// Grass to the horizon under a cloudy sky.
    Outdoor,
}

impl std::str::FromStr for Environment {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "indoor" => Ok(Self::Indoor),
            "outdoor" => Ok(Self::Outdoor),
            other => Err(format!("unknown environment {other:?} (indoor or outdoor)")),
        }
    }
}

/// The indoor room's extent (x north, y east, z up), metres.
pub const ROOM_MIN: [f64; 3] = [-4.0, -6.0, 0.0];
pub const ROOM_MAX: [f64; 3] = [12.0, 6.0, 4.0];

/// How another drone looks this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DroneLook {
    pub body: Body,
    /// RGB of the two front LEDs and the two rear ones (black = off).
    pub front_leds: [u8; 3],
    pub rear_leds: [u8; 3],
}

impl DroneLook {
    /// The firmware's standard pattern: green in front, red behind.
    pub fn standard(body: Body) -> Self {
        Self {
            body,
            front_leds: [40, 255, 70],
            rear_leds: [255, 40, 30],
        }
    }
}

/// AR.Drone 2.0 geometry, body frame (x forward, y right, z up): the hull rings span
/// `(ROTOR_OFFSET + ROTOR_RADIUS) · 2` = 0.52 m along each axis, the real indoor
/// hull's 517 mm.
const ROTOR_OFFSET: f64 = 0.145;
const ROTOR_RADIUS: f64 = 0.115;
const HULL_INNER: f64 = 0.085;
/// The hull rings' top and bottom, body frame z.
const HULL_TOP: f64 = 0.045;
const HULL_BOTTOM: f64 = -0.005;
const BODY_HALF: [f64; 3] = [0.10, 0.045, 0.035];
const LED_RADIUS: f64 = 0.02;
/// Half the extent of a box that holds the whole airframe.
const BOUND: f64 = 0.3;

/// Procedural textures, made once from the seed.
#[derive(Debug, Clone)]
struct Texture {
    size: usize,
    texels: Vec<[f32; 3]>,
}

impl Texture {
    fn generate(size: usize, rng: &mut Rng, f: impl Fn(f64, f64, f64) -> [f32; 3]) -> Self {
        assert!(size.is_power_of_two(), "texture sizes are powers of two");
        // Value noise on a coarse lattice, smoothly interpolated, tiling.
        let lattice: Vec<f64> = (0..64 * 64).map(|_| rng.unit()).collect();
        let noise = |x: f64, y: f64, cells: usize| {
            let (fx, fy) = (x * cells as f64, y * cells as f64);
            // Coordinates are non-negative here, so truncation is the floor.
            let (ix, iy) = (fx as usize, fy as usize);
            let (tx, ty) = (fx - ix as f64, fy - iy as f64);
            let at = |i: usize, j: usize| lattice[(j % cells) * 64 + (i % cells)];
            let s = |t: f64| t * t * (3.0 - 2.0 * t);
            let a = at(ix, iy) + (at(ix + 1, iy) - at(ix, iy)) * s(tx);
            let b = at(ix, iy + 1) + (at(ix + 1, iy + 1) - at(ix, iy + 1)) * s(tx);
            a + (b - a) * s(ty)
        };
        let texels = (0..size * size)
            .map(|i| {
                let (x, y) = (
                    (i % size) as f64 / size as f64,
                    (i / size) as f64 / size as f64,
                );
                let n = 0.5 * noise(x, y, 4) + 0.3 * noise(x, y, 16) + 0.2 * noise(x, y, 64);
                f(x, y, n)
            })
            .collect();
        Self { size, texels }
    }

    /// Sample at texture coordinates (wrapping), `scale` metres per tile.
    fn at(&self, u: f64, v: f64, scale: f64) -> [f32; 3] {
        // Sizes are powers of two, so wrapping is a mask (two's complement wraps
        // negative coordinates correctly); a remainder per lookup costs more than
        // the rest of the pixel.
        let k = self.size as f64 / scale;
        let mask = self.size as i64 - 1;
        let x = (floor_i64(u * k) & mask) as usize;
        let y = (floor_i64(v * k) & mask) as usize;
        self.texels[y * self.size + x]
    }
}

/// A vertical cylinder standing in the world (a pillar, a lamp post). It is
/// static, so to a camera it is background, and it hides whatever passes behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pillar {
    /// Its axis (x north, y east), metres.
    pub centre: [f64; 2],
    pub radius: f64,
    /// From the ground up, metres.
    pub height: f64,
    pub colour: [f32; 3],
}

impl Pillar {
    /// The nearest hit along a world ray from `o` in direction `d` (unit): the
    /// distance and the shaded colour (lit from one side, so it has an edge to see).
    fn hit(&self, o: [f64; 3], d: [f64; 3]) -> Option<(f64, [f32; 3])> {
        let t = self.hit_distance(o, d)?;
        let (nx, ny) = (
            (o[0] + d[0] * t - self.centre[0]) / self.radius,
            (o[1] + d[1] * t - self.centre[1]) / self.radius,
        );
        let light = (0.65 + 0.35 * (0.6 * nx + 0.8 * ny)) as f32;
        Some((t, self.colour.map(|c| c * light)))
    }

    /// How far along a world ray (from `o`, direction `d`) it stands, if the ray
    /// meets it.
    pub fn hit_distance(&self, o: [f64; 3], d: [f64; 3]) -> Option<f64> {
        let (px, py) = (o[0] - self.centre[0], o[1] - self.centre[1]);
        let a = d[0] * d[0] + d[1] * d[1];
        if a < 1e-12 {
            return None;
        }
        let b = px * d[0] + py * d[1];
        let c = px * px + py * py - self.radius * self.radius;
        let disc = b * b - a * c;
        if disc < 0.0 {
            return None;
        }
        let t = (-b - disc.sqrt()) / a;
        let z = o[2] + d[2] * t;
        (t > 0.0 && (0.0..=self.height).contains(&z)).then_some(t)
    }
}

/// The static world: environment, its textures, and what stands in it.
#[derive(Debug, Clone)]
pub struct Scene {
    pub environment: Environment,
    pub pillars: Vec<Pillar>,
    floor: Texture,
    wall: Texture,
    ceiling: Texture,
    sky: Texture,
}

impl Scene {
    pub fn new(environment: Environment, seed: u64) -> Self {
        let mut rng = Rng::new(seed ^ 0x5CE7E);
        let floor = match environment {
            Environment::Indoor => Texture::generate(512, &mut rng, |x, _, n| {
                // Planks 8 to a tile, with dark seams.
                let seam = ((x * 8.0).fract() < 0.04) as u8 as f32;
                let base = 0.55 + 0.35 * n as f32;
                [
                    150.0 * base * (1.0 - 0.6 * seam),
                    105.0 * base * (1.0 - 0.6 * seam),
                    70.0 * base * (1.0 - 0.6 * seam),
                ]
            }),
            Environment::Outdoor => Texture::generate(512, &mut rng, |_, _, n| {
                let n = n as f32;
                [60.0 + 70.0 * n, 110.0 + 80.0 * n, 40.0 + 30.0 * n]
            }),
        };
        let wall = Texture::generate(512, &mut rng, |x, y, n| {
            // Light plaster with a few coloured posters.
            let poster =
                |x0: f64, y0: f64, w: f64, h: f64| x > x0 && x < x0 + w && y > y0 && y < y0 + h;
            let n = n as f32;
            if poster(0.1, 0.25, 0.18, 0.3) {
                [200.0 * n + 40.0, 60.0, 60.0]
            } else if poster(0.55, 0.3, 0.25, 0.2) {
                [50.0, 90.0, 160.0 + 60.0 * n]
            } else if poster(0.35, 0.65, 0.12, 0.15) {
                [220.0, 200.0 * n + 20.0, 40.0]
            } else {
                [185.0 + 40.0 * n, 180.0 + 40.0 * n, 165.0 + 35.0 * n]
            }
        });
        let ceiling = Texture::generate(256, &mut rng, |x, y, n| {
            let lamp = (x * 4.0).fract() < 0.3 && (y * 2.0).fract() < 0.2;
            if lamp {
                [255.0, 252.0, 240.0]
            } else {
                [215.0 + 20.0 * n as f32, 215.0 + 20.0 * n as f32, 210.0]
            }
        });
        let sky = Texture::generate(512, &mut rng, |_, _, n| {
            let cloud = ((n - 0.45).max(0.0) * 3.0).min(1.0) as f32;
            [
                90.0 + 150.0 * cloud,
                150.0 + 100.0 * cloud,
                230.0 + 20.0 * cloud,
            ]
        });
        Self {
            environment,
            pillars: Vec::new(),
            floor,
            wall,
            ceiling,
            sky,
        }
    }

    /// The same world with these pillars standing in it.
    pub fn with_pillars(mut self, pillars: Vec<Pillar>) -> Self {
        self.pillars = pillars;
        self
    }

    /// The colour the static world shows along a world ray from `o`, and how far.
    fn background(&self, o: [f64; 3], d: [f64; 3]) -> ([f32; 3], f64) {
        let (mut colour, mut depth) = self.environment_hit(o, d);
        for pillar in &self.pillars {
            if let Some((t, c)) = pillar.hit(o, d)
                && t < depth
            {
                (colour, depth) = (c, t);
            }
        }
        (colour, depth)
    }

    /// The room or the landscape along a world ray.
    fn environment_hit(&self, o: [f64; 3], d: [f64; 3]) -> ([f32; 3], f64) {
        match self.environment {
            Environment::Indoor => {
                // The nearest wall, floor or ceiling hit from inside the room.
                let mut best = (f64::INFINITY, 0usize);
                for axis in 0..3 {
                    if d[axis].abs() < 1e-12 {
                        continue;
                    }
                    let plane = if d[axis] > 0.0 {
                        ROOM_MAX[axis]
                    } else {
                        ROOM_MIN[axis]
                    };
                    let t = (plane - o[axis]) / d[axis];
                    if t > 0.0 && t < best.0 {
                        best = (t, axis);
                    }
                }
                let (t, axis) = best;
                if !t.is_finite() {
                    return ([0.0; 3], f64::INFINITY);
                }
                let p = [o[0] + d[0] * t, o[1] + d[1] * t, o[2] + d[2] * t];
                let color = match axis {
                    2 if d[2] < 0.0 => self.floor.at(p[0], p[1], 4.0),
                    2 => self.ceiling.at(p[0], p[1], 4.0),
                    0 => self.wall.at(p[1], p[2], 6.0),
                    _ => self.wall.at(p[0] + 3.0, p[2], 6.0),
                };
                // Darker towards the floor, as under ceiling lights.
                let light = (0.75 + 0.25 * (p[2] / ROOM_MAX[2])) as f32;
                (color.map(|c| c * light), t)
            }
            Environment::Outdoor => {
                if d[2] < -1e-6 {
                    let t = -o[2] / d[2];
                    let p = [o[0] + d[0] * t, o[1] + d[1] * t];
                    let c = self.floor.at(p[0], p[1], 8.0);
                    // Haze towards the horizon.
                    let haze = (t / 150.0).min(1.0) as f32;
                    (
                        std::array::from_fn(|i| {
                            c[i] * (1.0 - haze) + [175.0, 195.0, 215.0][i] * haze
                        }),
                        t,
                    )
                } else {
                    let elevation = d[2].max(0.0);
                    let c = self
                        .sky
                        .at(d[0] / (elevation + 0.2), d[1] / (elevation + 0.2), 3.0);
                    (c, f64::INFINITY)
                }
            }
        }
    }
}

/// A drone body transformed for intersection: its centre and axes.
struct Placed<'a> {
    look: &'a DroneLook,
    centre: [f64; 3],
    forward: [f64; 3],
    right: [f64; 3],
    up: [f64; 3],
}

impl Placed<'_> {
    /// The nearest hit along a world ray (origin `o`, direction `d`): (t, colour).
    fn hit(&self, o: [f64; 3], d: [f64; 3]) -> Option<(f64, [f32; 3])> {
        let rel = sub(o, self.centre);
        let ob = [
            dot(rel, self.forward),
            dot(rel, self.right),
            dot(rel, self.up),
        ];
        let db = [dot(d, self.forward), dot(d, self.right), dot(d, self.up)];
        let mut best: Option<(f64, [f32; 3])> = None;
        let mut take = |t: f64, c: [f32; 3]| {
            if t > 0.0 && best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, c));
            }
        };
        // The hull: a foam ring around each rotor (a short cylinder wall with its
        // top and bottom rims), and the dark rotor disc inside it.
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let (cx, cy) = (sx * ROTOR_OFFSET, sy * ROTOR_OFFSET);
            if let Some(t) = ring_wall(ob, db, cx, cy) {
                take(t, [225.0, 225.0, 220.0]);
            }
            if db[2].abs() > 1e-9 {
                for (z, inner) in [(HULL_TOP, true), (HULL_BOTTOM, true), (0.02, false)] {
                    let t = (z - ob[2]) / db[2];
                    let (dx, dy) = (ob[0] + db[0] * t - cx, ob[1] + db[1] * t - cy);
                    let r = (dx * dx + dy * dy).sqrt();
                    if inner && (HULL_INNER..ROTOR_RADIUS).contains(&r) {
                        take(t, [235.0, 235.0, 230.0]);
                    } else if !inner && r < HULL_INNER {
                        take(t, [55.0, 55.0, 60.0]);
                    }
                }
            }
        }
        // The central body and the two arms: boxes.
        if let Some(t) = slab(
            ob,
            db,
            [-BODY_HALF[0], -BODY_HALF[1], -BODY_HALF[2]],
            BODY_HALF,
        ) {
            take(t, [240.0, 130.0, 40.0]);
        }
        let arm = ROTOR_OFFSET * std::f64::consts::SQRT_2;
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0)] {
            // Arm along a diagonal: rotate the ray by ∓45° into the arm's frame.
            let (c, s) = (
                std::f64::consts::FRAC_1_SQRT_2,
                std::f64::consts::FRAC_1_SQRT_2 * sy * sx,
            );
            let o2 = [c * ob[0] + s * ob[1], -s * ob[0] + c * ob[1], ob[2]];
            let d2 = [c * db[0] + s * db[1], -s * db[0] + c * db[1], db[2]];
            if let Some(t) = slab(o2, d2, [-arm, -0.01, -0.008], [arm, 0.01, 0.008]) {
                take(t, [25.0, 25.0, 28.0]);
            }
        }
        // LEDs under the motors.
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let centre = [sx * ROTOR_OFFSET, sy * ROTOR_OFFSET, -0.03];
            if let Some(t) = sphere(ob, db, centre, LED_RADIUS) {
                let c = if sx > 0.0 {
                    self.look.front_leds
                } else {
                    self.look.rear_leds
                };
                take(t, c.map(f32::from));
            }
        }
        best
    }
}

/// `x.floor() as i64` without the libm call that baseline x86-64 makes of `floor`.
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t - 1 } else { t }
}

/// Ray–axis-aligned-box intersection: the entry distance, if the ray hits.
fn slab(o: [f64; 3], d: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> Option<f64> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..3 {
        if d[i].abs() < 1e-12 {
            if o[i] < lo[i] || o[i] > hi[i] {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo[i] - o[i]) / d[i], (hi[i] - o[i]) / d[i]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t1 >= t0.max(0.0)).then_some(t0.max(0.0))
}

/// Ray against the outer wall of the hull ring around (cx, cy), between its rims.
fn ring_wall(o: [f64; 3], d: [f64; 3], cx: f64, cy: f64) -> Option<f64> {
    let (px, py) = (o[0] - cx, o[1] - cy);
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return None;
    }
    let b = px * d[0] + py * d[1];
    let c = px * px + py * py - ROTOR_RADIUS * ROTOR_RADIUS;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    [(-b - root) / a, (-b + root) / a]
        .into_iter()
        .find(|&t| t > 0.0 && (HULL_BOTTOM..=HULL_TOP).contains(&(o[2] + d[2] * t)))
}

fn sphere(o: [f64; 3], d: [f64; 3], c: [f64; 3], r: f64) -> Option<f64> {
    let oc = sub(o, c);
    let b = dot(oc, d);
    let disc = b * b - (dot(oc, oc) - r * r);
    (disc >= 0.0).then(|| -b - disc.sqrt())
}

/// Per-frame imaging conditions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imaging {
    /// Overall brightness factor (auto-exposure).
    pub exposure: f32,
    /// Standard deviation of the sensor noise, in 8-bit levels.
    pub noise: f32,
    /// Seeds this frame's noise.
    pub frame_seed: u64,
}

impl Default for Imaging {
    fn default() -> Self {
        Self {
            exposure: 1.0,
            noise: 2.5,
            frame_seed: 0,
        }
    }
}

/// Renders one frame from `pose` into `out` (resized to the camera if needed).
pub fn render(
    camera: &Camera,
    scene: &Scene,
    pose: &Pose,
    drones: &[DroneLook],
    imaging: &Imaging,
    out: &mut RgbImage,
) {
    let (w, h) = (camera.width, camera.height);
    if out.dimensions() != (w, h) {
        *out = RgbImage::new(w, h);
    }
    let placed: Vec<(Placed<'_>, [u32; 4])> = drones
        .iter()
        .filter_map(|look| {
            let (forward, right, up) = Pose::of_body(&look.body);
            let bbox = screen_bounds(camera, pose, look.body.position)?;
            Some((
                Placed {
                    look,
                    centre: look.body.position,
                    forward,
                    right,
                    up,
                },
                bbox,
            ))
        })
        .collect();
    let mut rng = Rng::new(imaging.frame_seed);
    // A triangular variable on [−1, 1] has σ = 1/√6.
    let sigma = imaging.noise * 6f32.sqrt();
    let buf: &mut [u8] = out;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let d = pose.to_world_dir(camera.ray(i));
            let (mut color, depth) = scene.background(pose.origin, d);
            let mut nearest = depth;
            for (p, [x0, y0, x1, y1]) in &placed {
                if x < *x0 || x > *x1 || y < *y0 || y > *y1 {
                    continue;
                }
                if let Some((t, c)) = p.hit(pose.origin, d)
                    && t < nearest
                {
                    nearest = t;
                    color = c;
                }
            }
            // Sensor noise: a triangular distribution per channel (σ = `noise`) from
            // one random word per pixel; a Gaussian per channel costs 5× the frame.
            let bits = rng.next_u64();
            for (k, c) in color.iter().enumerate() {
                let a =
                    ((bits >> (k * 20)) & 0x3FF) as f32 + ((bits >> (k * 20 + 10)) & 0x3FF) as f32;
                let n = (a / 1023.0 - 1.0) * sigma;
                buf[i * 3 + k] = (c * imaging.exposure + n).clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// The pixel rectangle that can contain a drone centred at `centre`, or `None`
/// if it is wholly behind the camera.
fn screen_bounds(camera: &Camera, pose: &Pose, centre: [f64; 3]) -> Option<[u32; 4]> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut behind = 0;
    for i in 0..8 {
        let corner = [
            centre[0] + if i & 1 == 0 { -BOUND } else { BOUND },
            centre[1] + if i & 2 == 0 { -BOUND } else { BOUND },
            centre[2] + if i & 4 == 0 { -BOUND } else { BOUND },
        ];
        match camera.project(pose.to_camera(corner)) {
            Some([u, v]) => {
                lo = [lo[0].min(u), lo[1].min(v)];
                hi = [hi[0].max(u), hi[1].max(v)];
            }
            None => behind += 1,
        }
    }
    if behind == 8 {
        return None;
    }
    if behind > 0 {
        // Straddling the camera plane: test the whole image.
        return Some([0, 0, camera.width - 1, camera.height - 1]);
    }
    let margin = 4.0;
    let clamp = |v: f64, max: u32| v.clamp(0.0, f64::from(max - 1)) as u32;
    if hi[0] < 0.0
        || hi[1] < 0.0
        || lo[0] > f64::from(camera.width)
        || lo[1] > f64::from(camera.height)
    {
        return None;
    }
    Some([
        clamp(lo[0] - margin, camera.width),
        clamp(lo[1] - margin, camera.height),
        clamp(hi[0] + margin, camera.width),
        clamp(hi[1] + margin, camera.height),
    ])
}

/// Where two pictures of the same view differ: the count of pixels whose channels
/// differ by more than `threshold`, and their centroid. With a render of the scene
/// alone as `b`, this finds the drones in `a` (how the tests check what a camera
/// shows against the ground truth).
pub fn changed_pixels(a: &RgbImage, b: &RgbImage, threshold: u8) -> (usize, [f64; 2]) {
    let mut n = 0;
    let mut sum = [0.0; 2];
    for (x, y, p) in a.enumerate_pixels() {
        let q = b.get_pixel(x, y);
        if p.0.iter().zip(q.0).any(|(u, v)| u.abs_diff(v) > threshold) {
            n += 1;
            sum[0] += f64::from(x);
            sum[1] += f64::from(y);
        }
    }
    (n, [sum[0] / n.max(1) as f64, sum[1] / n.max(1) as f64])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(scene: &Scene, viewer: &Body, others: &[DroneLook], noise: f32) -> RgbImage {
        let camera = Camera::ardrone_front();
        let mut out = RgbImage::new(1, 1);
        let imaging = Imaging {
            noise,
            ..Imaging::default()
        };
        render(
            &camera,
            scene,
            &Pose::front_camera(viewer),
            others,
            &imaging,
            &mut out,
        );
        out
    }

    fn difference(a: &RgbImage, b: &RgbImage) -> (usize, [f64; 2]) {
        changed_pixels(a, b, 20)
    }

    #[test]
    fn a_drone_appears_where_the_camera_projects_it() {
        for env in [Environment::Indoor, Environment::Outdoor] {
            let scene = Scene::new(env, 1);
            let viewer = Body::at([0.0, 0.0, 1.0], 0.0);
            for target in [[5.0, 0.0, 1.0], [5.0, 1.2, 1.6], [3.0, -1.0, 0.6]] {
                let other = DroneLook::standard(Body::at(target, std::f64::consts::PI));
                let with = frame(&scene, &viewer, &[other], 0.0);
                let without = frame(&scene, &viewer, &[], 0.0);
                let (n, centroid) = difference(&with, &without);
                let camera = Camera::ardrone_front();
                let expected = camera
                    .project(Pose::front_camera(&viewer).to_camera(target))
                    .unwrap();
                // True size: 0.52 m at 5 m is about 50 px across.
                assert!(n > 300, "{env:?} {target:?}: only {n} pixels");
                let err = (centroid[0] - expected[0]).hypot(centroid[1] - expected[1]);
                assert!(
                    err < 6.0,
                    "{env:?} {target:?}: centroid {centroid:?} vs {expected:?}"
                );
            }
        }
    }

    #[test]
    fn apparent_size_shrinks_with_distance() {
        let scene = Scene::new(Environment::Indoor, 1);
        let viewer = Body::at([0.0, 0.0, 1.0], 0.0);
        let without = frame(&scene, &viewer, &[], 0.0);
        let area = |x: f64| {
            let with = frame(
                &scene,
                &viewer,
                &[DroneLook::standard(Body::at([x, 0.0, 1.0], 0.0))],
                0.0,
            );
            difference(&with, &without).0 as f64
        };
        let (near, far) = (area(3.0), area(6.0));
        // Area goes as 1/distance²; allow for the lens's distortion and pixel edges.
        assert!((3.0..5.5).contains(&(near / far)), "{near} vs {far}");
    }

    #[test]
    fn the_background_is_textured_not_flat() {
        for env in [Environment::Indoor, Environment::Outdoor] {
            let img = frame(
                &Scene::new(env, 3),
                &Body::at([0.0, 0.0, 1.0], 0.3),
                &[],
                0.0,
            );
            let lumas: Vec<f64> = img.pixels().map(|p| f64::from(p.0[1])).collect();
            let mean = lumas.iter().sum::<f64>() / lumas.len() as f64;
            let var = lumas.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lumas.len() as f64;
            assert!(var.sqrt() > 12.0, "{env:?}: σ {}", var.sqrt());
        }
    }

    #[test]
    fn noise_and_exposure_change_the_picture() {
        let scene = Scene::new(Environment::Indoor, 1);
        let viewer = Body::at([0.0, 0.0, 1.0], 0.0);
        let camera = Camera::ardrone_front();
        let pose = Pose::front_camera(&viewer);
        let shot = |exposure: f32, frame_seed: u64| {
            let mut img = RgbImage::new(1, 1);
            let imaging = Imaging {
                exposure,
                noise: 3.0,
                frame_seed,
            };
            render(&camera, &scene, &pose, &[], &imaging, &mut img);
            img
        };
        let (a, b) = (shot(1.0, 1), shot(1.0, 2));
        assert_ne!(a, b, "noise differs per frame");
        let mean =
            |img: &RgbImage| img.pixels().map(|p| f64::from(p.0[1])).sum::<f64>() / 230_400.0;
        assert!(mean(&shot(0.8, 1)) < mean(&a) * 0.85);
    }
}
