//! Rendering a drone's front-camera view by ray casting: a textured environment
//! (an indoor room, or sky and ground outdoors), the other drones as true-size
//! AR.Drone 2.0 bodies with their indoor hull and LEDs, then exposure and sensor
//! noise. Every ray comes from the calibrated lens model, so distortion is exact
//! and a drone appears where [`Camera::project`] says. Drones and pillars are
//! ray cast pixel by pixel; the walls, floor and sky between them are cast at
//! the corners of 8 × 8 blocks and interpolated inside (see [`render`]).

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
///
/// Texels are 8-bit RGB (padded to four bytes) stored in 4×4 tiles, one cache
/// line a tile: a camera's rows run along the texture's rows or its columns
/// depending on the heading, and in row-major order a step down a column is a
/// cache miss. Rendering is the simulator's main cost, and it was mostly that.
#[derive(Debug, Clone)]
struct Texture {
    size: usize,
    texels: Vec<[u8; 4]>,
}

/// The side of a texture's tile, in texels.
const TILE: usize = 4;

impl Texture {
    fn generate(size: usize, rng: &mut Rng, f: impl Fn(f64, f64, f64) -> [f32; 3]) -> Self {
        assert!(
            size.is_power_of_two() && size >= TILE,
            "texture sizes are powers of two, at least a tile"
        );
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
        let mut texels = vec![[0; 4]; size * size];
        for i in 0..size * size {
            let (tx, ty) = (i % size, i / size);
            let (x, y) = (tx as f64 / size as f64, ty as f64 / size as f64);
            let n = 0.5 * noise(x, y, 4) + 0.3 * noise(x, y, 16) + 0.2 * noise(x, y, 64);
            let [r, g, b] = f(x, y, n).map(|c| c.round().clamp(0.0, 255.0) as u8);
            texels[Self::index(size, tx, ty)] = [r, g, b, 0];
        }
        Self { size, texels }
    }

    /// Where texel (x, y) is stored: its tile, then its place in the tile.
    fn index(size: usize, x: usize, y: usize) -> usize {
        let tile = (y / TILE) * (size / TILE) + x / TILE;
        tile * TILE * TILE + (y % TILE) * TILE + x % TILE
    }

    /// Sample at texel coordinates (wrapping).
    fn at(&self, u: f64, v: f64) -> [f32; 3] {
        // Sizes are powers of two, so wrapping is a mask; a remainder per lookup
        // costs more than the rest of the pixel.
        let mask = self.size - 1;
        let x = wrapped_floor(u) & mask;
        let y = wrapped_floor(v) & mask;
        let [r, g, b, _] = self.texels[Self::index(self.size, x, y)];
        [r, g, b].map(f32::from)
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
        let (at, mut depth) = self.environment_at(o, d);
        let mut colour = self.colour(&at);
        for pillar in &self.pillars {
            if let Some((t, c)) = pillar.hit(o, d)
                && t < depth
            {
                (colour, depth) = (c, t);
            }
        }
        (colour, depth)
    }

    /// Where a world ray meets the room or the landscape, and how far away.
    fn environment_at(&self, o: [f64; 3], d: [f64; 3]) -> (SurfacePoint, f64) {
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
                    return (SurfacePoint::VOID, f64::INFINITY);
                }
                let p = [o[0] + d[0] * t, o[1] + d[1] * t, o[2] + d[2] * t];
                let (surface, u, v) = match axis {
                    2 if d[2] < 0.0 => (Surface::Floor, p[0], p[1]),
                    2 => (Surface::Ceiling, p[0], p[1]),
                    0 => (Surface::Wall(0, d[0] > 0.0), p[1], p[2]),
                    _ => (Surface::Wall(1, d[1] > 0.0), p[0] + 3.0, p[2]),
                };
                let k = self
                    .texture(surface)
                    .map_or(0.0, |(t, scale)| t.size as f64 / scale);
                let at = SurfacePoint {
                    surface,
                    texel: [u * k, v * k],
                    // Darker towards the floor, as under ceiling lights.
                    shade: 0.75 + 0.25 * (p[2] / ROOM_MAX[2]),
                };
                (at, t)
            }
            Environment::Outdoor => {
                if d[2] < -1e-6 {
                    let t = -o[2] / d[2];
                    let k = self.floor.size as f64 / GROUND_SCALE;
                    let at = SurfacePoint {
                        surface: Surface::Ground,
                        texel: [(o[0] + d[0] * t) * k, (o[1] + d[1] * t) * k],
                        // Haze towards the horizon.
                        shade: (t / 150.0).min(1.0),
                    };
                    (at, t)
                } else {
                    let elevation = d[2].max(0.0);
                    let k = self.sky.size as f64 / SKY_SCALE;
                    let at = SurfacePoint {
                        surface: Surface::Sky,
                        texel: [d[0] / (elevation + 0.2) * k, d[1] / (elevation + 0.2) * k],
                        shade: 1.0,
                    };
                    (at, f64::INFINITY)
                }
            }
        }
    }

    /// A surface's texture and the metres one tile of it spans.
    fn texture(&self, surface: Surface) -> Option<(&Texture, f64)> {
        match surface {
            Surface::Floor => Some((&self.floor, 4.0)),
            Surface::Ceiling => Some((&self.ceiling, 4.0)),
            Surface::Wall(..) => Some((&self.wall, 6.0)),
            Surface::Ground => Some((&self.floor, GROUND_SCALE)),
            Surface::Sky => Some((&self.sky, SKY_SCALE)),
            Surface::Void => None,
        }
    }

    /// The colour at a point of a surface.
    fn colour(&self, at: &SurfacePoint) -> [f32; 3] {
        let Some((texture, _)) = self.texture(at.surface) else {
            return [0.0; 3];
        };
        shaded(
            at.surface,
            texture.at(at.texel[0], at.texel[1]),
            at.shade as f32,
        )
    }

    /// The colours of `n` pixels evenly spaced from `from` to `to` (both on the
    /// same surface), each handed to `put` with its index: the texture walked in
    /// even steps, the per-pixel work of a block.
    fn shade_span(
        &self,
        from: &SurfacePoint,
        to: &SurfacePoint,
        n: u32,
        mut put: impl FnMut(u32, [f32; 3]),
    ) {
        let Some((texture, _)) = self.texture(from.surface) else {
            return (0..n).for_each(|k| put(k, [0.0; 3]));
        };
        let steps = f64::from(n.saturating_sub(1).max(1));
        let [mut u, mut v] = from.texel;
        let (du, dv) = ((to.texel[0] - u) / steps, (to.texel[1] - v) / steps);
        let mut shade = from.shade as f32;
        let ds = ((to.shade - from.shade) / steps) as f32;
        for k in 0..n {
            put(k, shaded(from.surface, texture.at(u, v), shade));
            (u, v, shade) = (u + du, v + dv, shade + ds);
        }
    }
}

/// A texel's colour as lit on its surface: hazed towards the horizon outdoors
/// on the ground, scaled by the light elsewhere.
fn shaded(surface: Surface, c: [f32; 3], shade: f32) -> [f32; 3] {
    match surface {
        Surface::Ground => std::array::from_fn(|i| c[i] + (HAZE[i] - c[i]) * shade),
        _ => c.map(|c| c * shade),
    }
}

/// The colour of the far distance outdoors.
const HAZE: [f32; 3] = [175.0, 195.0, 215.0];

/// The metres a tile of the outdoor ground's texture spans, and of the sky's (in
/// its projection: see [`Scene::environment_at`]).
const GROUND_SCALE: f64 = 8.0;
const SKY_SCALE: f64 = 3.0;

/// One face of the static world, each with its own texture mapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Surface {
    Floor,
    Ceiling,
    /// The wall facing along an axis (0 north–south, 1 east–west), on its
    /// positive side or not.
    Wall(u8, bool),
    Ground,
    Sky,
    /// Nothing (a ray along a room's edge).
    Void,
}

/// Where a ray meets the static world: which surface, where on its texture, in
/// texels, and how it is lit (indoors: brightness; outdoors: haze). Over a face
/// these vary smoothly across the picture, which is what lets [`render`]
/// interpolate them within a block of pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SurfacePoint {
    surface: Surface,
    texel: [f64; 2],
    shade: f64,
}

impl SurfacePoint {
    const VOID: Self = Self {
        surface: Surface::Void,
        texel: [0.0; 2],
        shade: 0.0,
    };

    /// How far apart two points' texture coordinates are, in texels along the
    /// farther axis.
    fn texel_distance(&self, other: &Self) -> f64 {
        (self.texel[0] - other.texel[0])
            .abs()
            .max((self.texel[1] - other.texel[1]).abs())
    }

    /// Between `self` (at 0) and `other` (at 1) on the same surface.
    fn lerp(&self, other: &Self, f: f64) -> Self {
        let mix = |a: f64, b: f64| a + (b - a) * f;
        Self {
            surface: self.surface,
            texel: [
                mix(self.texel[0], other.texel[0]),
                mix(self.texel[1], other.texel[1]),
            ],
            shade: mix(self.shade, other.shade),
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

/// `x.floor()` modulo 2³⁰, as a texel index: shifted positive by a multiple of
/// every texture's size, where truncation is the floor. Baseline x86-64 makes
/// a libm call of `floor`, and a correction of the truncation costs a branch.
fn wrapped_floor(x: f64) -> usize {
    const SHIFT: f64 = (1u64 << 30) as f64;
    (x + SHIFT) as usize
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
    /// Every pixel's ray cast, no block interpolated: the reference [`render`]'s
    /// interpolation is checked and timed against.
    pub every_ray: bool,
}

impl Default for Imaging {
    fn default() -> Self {
        Self {
            exposure: 1.0,
            noise: 2.5,
            frame_seed: 0,
            every_ray: false,
        }
    }
}

/// The side of the blocks [`render`] interpolates the background over, in
/// pixels. Casting every pixel's ray against the room cost two thirds of the
/// frame; over 8 pixels a face's texture coordinates bend little enough that
/// nine blocks in ten pass [`smooth_block`]'s check.
const BLOCK: u32 = 8;

/// Renders one frame from `pose` into `out` (resized to the camera if needed).
///
/// Block by block: a block that may show no drone and no pillar, and whose
/// corners and centre see one face of the world as a bilinear blend of the
/// corners would (see [`smooth_block`]), has its texture coordinates and
/// shading interpolated from the corners'; any other block is ray cast pixel by
/// pixel.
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
    let pillars: Vec<[u32; 4]> = scene
        .pillars
        .iter()
        .filter_map(|p| pillar_bounds(camera, pose, p))
        .collect();
    let mut noise = Noise::new(imaging);
    let buf: &mut [u8] = out;
    let surface_at = |x: u32, y: u32| {
        let d = pose.to_world_dir(camera.ray((y * w + x) as usize));
        scene.environment_at(pose.origin, d).0
    };
    for block in blocks(w, h) {
        let [x0, y0, x1, y1] = block;
        let mut crowded = placed.iter().map(|(_, b)| b).chain(&pillars);
        let smooth = if imaging.every_ray || crowded.any(|b| overlap(b, &block)) {
            None
        } else {
            smooth_block(&surface_at, block)
        };
        if let Some(corners) = smooth {
            for y in y0..=y1 {
                let (left, right) = block_row(&corners, block, y);
                let row = (y * w) as usize;
                scene.shade_span(&left, &right, x1 - x0 + 1, |k, colour| {
                    noise.put(buf, row + (x0 + k) as usize, colour);
                });
            }
            continue;
        }
        for y in y0..=y1 {
            for x in x0..=x1 {
                let i = (y * w + x) as usize;
                let d = pose.to_world_dir(camera.ray(i));
                let (mut color, depth) = scene.background(pose.origin, d);
                let mut nearest = depth;
                for (p, [bx0, by0, bx1, by1]) in &placed {
                    if x < *bx0 || x > *bx1 || y < *by0 || y > *by1 {
                        continue;
                    }
                    if let Some((t, c)) = p.hit(pose.origin, d)
                        && t < nearest
                    {
                        nearest = t;
                        color = c;
                    }
                }
                noise.put(buf, i, color);
            }
        }
    }
}

/// The most a block's interpolated texture coordinates may miss its centre
/// pixel's exact ones: a quarter of a texel, or of the texels one pixel steps
/// over where the texture is seen from afar (the exact picture samples one
/// point of each pixel's footprint, no better than any other).
const BLOCK_TOLERANCE: f64 = 0.25;

/// The most texels one pixel steps over across a block, along either axis.
fn texels_per_pixel(c: &[SurfacePoint; 4], [x0, y0, x1, y1]: [u32; 4]) -> f64 {
    let step =
        |a: &SurfacePoint, b: &SurfacePoint, n: u32| a.texel_distance(b) / f64::from(n.max(1));
    step(&c[0], &c[1], x1 - x0)
        .max(step(&c[2], &c[3], x1 - x0))
        .max(step(&c[0], &c[2], y1 - y0))
        .max(step(&c[1], &c[3], y1 - y0))
}

/// A block's four corners `[x0y0, x1y0, x0y1, x1y1]` as seen (`surface_at` a
/// pixel), if the block's background can be interpolated from them: all on
/// one face, and its centre pixel where they put it. A face's texture
/// coordinates are a smooth function of the pixel, but not a linear one (least
/// of all on the ground far out in front of a low camera), so the centre, where
/// the bilinear guess strays most, is checked.
fn smooth_block(
    surface_at: &impl Fn(u32, u32) -> SurfacePoint,
    [x0, y0, x1, y1]: [u32; 4],
) -> Option<[SurfacePoint; 4]> {
    let corners = [
        surface_at(x0, y0),
        surface_at(x1, y0),
        surface_at(x0, y1),
        surface_at(x1, y1),
    ];
    let face = corners[0].surface;
    if face == Surface::Void || corners.iter().any(|c| c.surface != face) {
        return None;
    }
    let (cx, cy) = ((x0 + x1) / 2, (y0 + y1) / 2);
    let exact = surface_at(cx, cy);
    let guess = lerp_block(&corners, [x0, y0, x1, y1], cx, cy);
    let miss = guess.texel_distance(&exact);
    let tolerance = BLOCK_TOLERANCE * texels_per_pixel(&corners, [x0, y0, x1, y1]).max(1.0);
    (exact.surface == face && miss <= tolerance).then_some(corners)
}

/// The picture in blocks of [`BLOCK`] pixels a side, `[x0, y0, x1, y1]`
/// inclusive (narrower at the right and bottom edges if the size is no
/// multiple), row by row.
fn blocks(w: u32, h: u32) -> impl Iterator<Item = [u32; 4]> {
    (0..h).step_by(BLOCK as usize).flat_map(move |y0| {
        (0..w).step_by(BLOCK as usize).map(move |x0| {
            [
                x0,
                y0,
                (x0 + BLOCK - 1).min(w - 1),
                (y0 + BLOCK - 1).min(h - 1),
            ]
        })
    })
}

/// Where `v` lies from `a` (0) to `b` (1).
fn fraction(v: u32, a: u32, b: u32) -> f64 {
    f64::from(v - a) / f64::from((b - a).max(1))
}

/// Row `y` of a block interpolated from its corners: its first and last pixel.
fn block_row(
    c: &[SurfacePoint; 4],
    [_, y0, _, y1]: [u32; 4],
    y: u32,
) -> (SurfacePoint, SurfacePoint) {
    let fy = fraction(y, y0, y1);
    (c[0].lerp(&c[2], fy), c[1].lerp(&c[3], fy))
}

/// Pixel (x, y) of a block interpolated from its corners.
fn lerp_block(c: &[SurfacePoint; 4], block: [u32; 4], x: u32, y: u32) -> SurfacePoint {
    let (left, right) = block_row(c, block, y);
    left.lerp(&right, fraction(x, block[0], block[2]))
}

/// Whether two pixel rectangles `[x0, y0, x1, y1]` (inclusive) share a pixel.
fn overlap(a: &[u32; 4], b: &[u32; 4]) -> bool {
    a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
}

/// Exposure and sensor noise, written into the picture pixel by pixel.
struct Noise {
    rng: Rng,
    exposure: f32,
    /// The noise's distribution by quantile: a triangular one on
    /// [−σ√6, σ√6] (σ = `noise`), looked up with 12 random bits a channel.
    quantiles: Box<[f32; NOISE_LEVELS]>,
}

/// The noise table's size: 12 bits, three channels from one random word.
const NOISE_LEVELS: usize = 1 << 12;

impl Noise {
    fn new(imaging: &Imaging) -> Self {
        let half_width = imaging.noise * 6f32.sqrt();
        let mut quantiles = Box::new([0.0; NOISE_LEVELS]);
        for (j, q) in quantiles.iter_mut().enumerate() {
            let p = (j as f32 + 0.5) / NOISE_LEVELS as f32;
            let x = if p < 0.5 {
                (2.0 * p).sqrt() - 1.0
            } else {
                1.0 - (2.0 * (1.0 - p)).sqrt()
            };
            *q = x * half_width;
        }
        Self {
            rng: Rng::new(imaging.frame_seed),
            exposure: imaging.exposure,
            quantiles,
        }
    }

    /// Pixel `i` of an RGB buffer: `colour`, exposed, with fresh noise.
    fn put(&mut self, buf: &mut [u8], i: usize, colour: [f32; 3]) {
        // One random word a pixel and a table lookup a channel: a Gaussian per
        // channel cost 5× the frame, and even a sum of two uniforms a channel
        // was a third of it.
        let bits = self.rng.next_u64() as usize;
        let pixel = &mut buf[i * 3..i * 3 + 3];
        for (k, (out, c)) in pixel.iter_mut().zip(colour).enumerate() {
            let n = self.quantiles[(bits >> (k * 12)) & (NOISE_LEVELS - 1)];
            *out = (c * self.exposure + n).clamp(0.0, 255.0) as u8;
        }
    }
}

/// The pixel rectangle a pillar can cover, or `None` if it is out of view.
fn pillar_bounds(camera: &Camera, pose: &Pose, pillar: &Pillar) -> Option<[u32; 4]> {
    let [cx, cy] = pillar.centre;
    let r = pillar.radius;
    // Its box's vertical edges at five heights: the lens bows a long edge out
    // past the line between its ends.
    let corners = (0..20).map(|i| {
        [
            cx + if i & 1 == 0 { -r } else { r },
            cy + if i & 2 == 0 { -r } else { r },
            pillar.height * f64::from(i / 4) / 4.0,
        ]
    });
    box_bounds(camera, pose, corners, None)
}

/// The pixel rectangle that can contain a drone centred at `centre`, or `None`
/// if it is out of the picture.
fn screen_bounds(camera: &Camera, pose: &Pose, centre: [f64; 3]) -> Option<[u32; 4]> {
    let corners = (0..8).map(|i| {
        [
            centre[0] + if i & 1 == 0 { -BOUND } else { BOUND },
            centre[1] + if i & 2 == 0 { -BOUND } else { BOUND },
            centre[2] + if i & 4 == 0 { -BOUND } else { BOUND },
        ]
    });
    box_bounds(camera, pose, corners, Some((centre, BOUND * 3f64.sqrt())))
}

/// The pixel rectangle that can contain a box given by its eight corners (and
/// held in the sphere `around`, if given), or `None` if it is out of the
/// picture.
fn box_bounds(
    camera: &Camera,
    pose: &Pose,
    corners: impl Iterator<Item = [f64; 3]>,
    around: Option<([f64; 3], f64)>,
) -> Option<[u32; 4]> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let (mut behind, mut all) = (0, 0);
    for corner in corners {
        all += 1;
        match camera.project(pose.to_camera(corner)) {
            Some([u, v]) => {
                lo = [lo[0].min(u), lo[1].min(v)];
                hi = [hi[0].max(u), hi[1].max(v)];
            }
            None => behind += 1,
        }
    }
    if behind == all {
        return None;
    }
    if behind > 0 {
        // Straddling the camera plane. A drone beside the viewer (a swarm's
        // neighbour) is out of the picture however it straddles: its bounding
        // sphere lies wholly outside the widest ray. Otherwise test the whole
        // image.
        if let Some((centre, r)) = around {
            let c = pose.to_camera(centre);
            let d = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            if d > r && (c[2] / d).clamp(-1.0, 1.0).acos() - (r / d).asin() > camera.max_ray_angle()
            {
                return None;
            }
        }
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
    fn a_neighbour_beside_the_camera_is_culled_and_one_in_front_is_not() {
        let camera = Camera::ardrone_front();
        let viewer = Body::at([0.0, 0.0, 1.6], 0.0);
        let pose = Pose::front_camera(&viewer);
        // 1.5 m to the side, level with the camera: straddling its plane, out
        // of its 92° view.
        for beside in [[0.0, 1.5, 1.6], [0.1, -1.5, 0.0], [-0.2, 3.0, 1.6]] {
            assert_eq!(screen_bounds(&camera, &pose, beside), None, "{beside:?}");
        }
        // Half a metre ahead and to the side, straddling too, but in view: the
        // whole image is tested.
        let near = screen_bounds(&camera, &pose, [0.2, 0.4, 1.6]);
        assert_eq!(near, Some([0, 0, camera.width - 1, camera.height - 1]));
        // Culling changes no pixel.
        let scene = Scene::new(Environment::Indoor, 1);
        let side = DroneLook::standard(Body::at([0.0, 1.5, 1.6], 0.0));
        assert_eq!(
            frame(&scene, &viewer, &[side], 0.0),
            frame(&scene, &viewer, &[], 0.0)
        );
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

    /// Views of every face: level and tilted, near a wall and across the room,
    /// indoors and out.
    fn views() -> Vec<(Scene, Pose)> {
        let mut out = Vec::new();
        for env in [Environment::Indoor, Environment::Outdoor] {
            for (at, yaw, pitch, roll) in [
                ([0.0, 0.0, 1.0], 0.0, 0.0, 0.0),
                ([10.5, 4.5, 3.2], 0.8, -0.3, 0.1),
                ([-3.0, -5.0, 0.3], -2.4, 0.25, -0.2),
                ([2.0, 1.0, 1.6], 1.7, -0.1, 0.3),
            ] {
                let mut body = Body::at(at, yaw);
                (body.pitch, body.roll) = (pitch, roll);
                out.push((Scene::new(env, 3), Pose::front_camera(&body)));
            }
        }
        out
    }

    #[test]
    fn an_interpolated_block_misses_no_exact_ray_by_half_a_texel_or_footprint() {
        let camera = Camera::ardrone_front();
        let (w, h) = (camera.width, camera.height);
        // The worst miss, in texels or in pixels' footprints where those are wider.
        let (mut worst, mut smooth, mut all) = (0.0f64, 0, 0);
        for (scene, pose) in views() {
            let at = |x: u32, y: u32| {
                let d = pose.to_world_dir(camera.ray((y * w + x) as usize));
                scene.environment_at(pose.origin, d).0
            };
            for block in blocks(w, h) {
                all += 1;
                let Some(corners) = smooth_block(&at, block) else {
                    continue;
                };
                smooth += 1;
                let footprint = texels_per_pixel(&corners, block).max(1.0);
                let [x0, y0, x1, y1] = block;
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let got = lerp_block(&corners, block, x, y);
                        let exact = at(x, y);
                        assert_eq!(got.surface, exact.surface, "({x}, {y})");
                        worst = worst.max(got.texel_distance(&exact) / footprint);
                    }
                }
            }
        }
        eprintln!("{smooth} of {all} blocks interpolated, worst miss {worst:.3}");
        // Most of the picture is interpolated, and nowhere visibly off.
        assert!(smooth * 10 > all * 8, "{smooth} of {all}");
        assert!(worst < 0.5, "{worst}");
    }

    #[test]
    fn the_interpolated_picture_is_the_exact_one_within_the_sensor_noise() {
        let camera = Camera::ardrone_front();
        let imaging = Imaging {
            noise: 0.0,
            ..Imaging::default()
        };
        let forager = [DroneLook::standard(Body::at([5.0, 0.5, 1.2], 3.0))];
        let pillar = Pillar {
            centre: [7.0, -1.0],
            radius: 0.2,
            height: 3.0,
            colour: [90.0, 90.0, 100.0],
        };
        let mut standing = 0;
        for (empty, pose) in views() {
            let scene = empty.clone().with_pillars(vec![pillar]);
            let shot = |scene: &Scene, drones: &[DroneLook], every_ray: bool| {
                let mut out = RgbImage::new(1, 1);
                let imaging = Imaging {
                    every_ray,
                    ..imaging
                };
                render(&camera, scene, &pose, drones, &imaging, &mut out);
                out
            };
            let (fast, exact) = (shot(&scene, &forager, false), shot(&scene, &forager, true));
            let close = fast
                .pixels()
                .zip(exact.pixels())
                .filter(|(a, b)| a.0.iter().zip(b.0).all(|(u, v)| u.abs_diff(v) <= 2))
                .count();
            // Where a neighbouring texel is sampled instead, the colours differ
            // like neighbouring texels; elsewhere not at all. The noise's σ is
            // 2.5; far ground seen low is the most aliased (96 % there).
            assert!(
                close * 100 > 95 * 230_400,
                "{close} of 230400 within 2 levels"
            );
            let mean = |img: &RgbImage| img.pixels().map(|p| f64::from(p.0[0])).sum::<f64>();
            assert!((mean(&fast) / mean(&exact) - 1.0).abs() < 0.005);
            // The drone and the pillar, wherever they show, are cast exactly.
            let world = shot(&empty, &[], true);
            for ((f, e), w) in fast.pixels().zip(exact.pixels()).zip(world.pixels()) {
                if e != w {
                    standing += 1;
                    assert_eq!(f, e);
                }
            }
        }
        assert!(standing > 2000, "{standing}");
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
                every_ray: false,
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
