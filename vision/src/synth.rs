//! Synthetic shapes and videos: ideal rasterised shapes, traced outlines, and a dot
//! flying a shape over a textured background. Used by the tests and, with their
//! nuisances, by the evaluation.

use image::RgbImage;

use crate::Pattern;
use crate::mask::Mask;

/// The three dance shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shape {
    Triangle,
    Circle,
    Rectangle,
}

impl Shape {
    pub const ALL: [Shape; 3] = [Shape::Triangle, Shape::Circle, Shape::Rectangle];

    pub fn pattern(self) -> Pattern {
        match self {
            Self::Triangle => Pattern::Triangle,
            Self::Circle => Pattern::Circle,
            Self::Rectangle => Pattern::Rectangle,
        }
    }

    /// The closed outline as a polygon (`size` is the circumradius for the
    /// triangle and circle, the half-side for the square), rotated by `rotation`
    /// radians about `centre`. Image coordinates: y down.
    pub fn outline(self, centre: [f64; 2], size: f64, rotation: f64) -> Vec<[f64; 2]> {
        let local: Vec<[f64; 2]> = match self {
            // An equilateral triangle with a horizontal base: Extent exactly 0.5.
            Self::Triangle => {
                let h = size * 1.5;
                let half = size * 3f64.sqrt() / 2.0;
                vec![[0.0, -size], [half, h - size], [-half, h - size]]
            }
            Self::Circle => (0..256)
                .map(|i| {
                    let a = i as f64 / 256.0 * std::f64::consts::TAU;
                    [size * a.cos(), size * a.sin()]
                })
                .collect(),
            Self::Rectangle => vec![[-size, -size], [size, -size], [size, size], [-size, size]],
        };
        let (s, c) = rotation.sin_cos();
        local
            .into_iter()
            .map(|[x, y]| [centre[0] + c * x - s * y, centre[1] + s * x + c * y])
            .collect()
    }
}

/// Points evenly spaced along a closed polygon, starting at its first vertex.
pub fn along(polygon: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    let edges: Vec<([f64; 2], [f64; 2], f64)> = (0..polygon.len())
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            (a, b, (b[0] - a[0]).hypot(b[1] - a[1]))
        })
        .collect();
    let perimeter: f64 = edges.iter().map(|e| e.2).sum();
    (0..n)
        .map(|i| {
            let mut d = perimeter * i as f64 / n as f64;
            for &(a, b, len) in &edges {
                if d <= len {
                    let t = if len > 0.0 { d / len } else { 0.0 };
                    return [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
                }
                d -= len;
            }
            polygon[0]
        })
        .collect()
}

fn inside(polygon: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut odd = false;
    let mut j = polygon.len() - 1;
    for i in 0..polygon.len() {
        let (a, b) = (polygon[i], polygon[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            odd = !odd;
        }
        j = i;
    }
    odd
}

/// The shape filled, sampled at pixel centres.
pub fn draw_filled(
    shape: Shape,
    width: usize,
    height: usize,
    centre: [f64; 2],
    size: f64,
    rotation: f64,
) -> Mask {
    let polygon = shape.outline(centre, size, rotation);
    Mask::from_fn(width, height, |x, y| {
        inside(&polygon, [x as f64 + 0.5, y as f64 + 0.5])
    })
}

/// The outline swept by a disk of radius `r`, as a flying blob leaves it in the
/// fused mask.
pub fn trace_outline(
    shape: Shape,
    width: usize,
    height: usize,
    centre: [f64; 2],
    size: f64,
    rotation: f64,
    r: f64,
) -> Mask {
    let mut m = Mask::new(width, height);
    for p in along(&shape.outline(centre, size, rotation), 2000) {
        stamp(&mut m, p, r);
    }
    m
}

fn stamp(m: &mut Mask, p: [f64; 2], r: f64) {
    let (x0, x1) = (
        (p[0] - r).floor().max(0.0) as usize,
        ((p[0] + r).ceil() as usize).min(m.width() - 1),
    );
    let (y0, y1) = (
        (p[1] - r).floor().max(0.0) as usize,
        ((p[1] + r).ceil() as usize).min(m.height() - 1),
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            if (x as f64 + 0.5 - p[0]).hypot(y as f64 + 0.5 - p[1]) <= r {
                m.set(x, y, true);
            }
        }
    }
}

/// `frames` frames of a dark dot (radius ~3 % of the height) flying one lap of
/// `shape` over a static textured background with sensor noise; the first 30
/// frames show the background alone, as a drone's camera settles.
pub fn synthetic_video(
    shape: Shape,
    width: usize,
    height: usize,
    frames: usize,
    seed: u64,
) -> Vec<RgbImage> {
    let centre = [width as f64 / 2.0, height as f64 / 2.0];
    let size = height as f64 * 0.35;
    let warm_up = 30.min(frames);
    let path = along(&shape.outline(centre, size, 0.0), frames - warm_up);
    let dots = std::iter::repeat_n(None, warm_up).chain(path.into_iter().map(Some));
    dot_video(width, height, dots, seed)
}

/// One frame per item of `dots`: the dark dot at that point (pixels), or the
/// background alone for `None`, over the textured background with fresh
/// sensor noise each frame.
pub fn dot_video(
    width: usize,
    height: usize,
    dots: impl IntoIterator<Item = Option<[f64; 2]>>,
    seed: u64,
) -> Vec<RgbImage> {
    let mut noise = crate::rng::Rng::new(seed);
    let r = (height as f64 * 0.03).max(2.0);
    dots.into_iter()
        .map(|dot| {
            RgbImage::from_fn(width as u32, height as u32, |x, y| {
                let (xf, yf) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
                if dot.is_some_and(|d| (xf - d[0]).hypot(yf - d[1]) <= r) {
                    return image::Rgb([30, 30, 35]);
                }
                let n = (noise.next_u64() % 7) as u8;
                let texture = ((x / 8 + y / 8) % 2) as u8 * 40;
                image::Rgb([150 + texture + n, 160 + n, 170 - texture + n])
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outlines_are_closed_polygons_of_the_right_size() {
        let tri = Shape::Triangle.outline([0.0, 0.0], 10.0, 0.0);
        assert_eq!(tri.len(), 3);
        assert!((tri[1][1] - tri[2][1]).abs() < 1e-12, "horizontal base");
        let sq = Shape::Rectangle.outline([5.0, 5.0], 2.0, std::f64::consts::FRAC_PI_2);
        assert!(
            sq.iter()
                .all(|p| (p[0] - 5.0).abs() <= 2.0 + 1e-9 && (p[1] - 5.0).abs() <= 2.0 + 1e-9)
        );
        let pts = along(&Shape::Rectangle.outline([0.0, 0.0], 1.0, 0.0), 8);
        assert_eq!(pts[0], [-1.0, -1.0]);
        assert!((pts[1][0] - 0.0).abs() < 1e-12 && (pts[1][1] + 1.0).abs() < 1e-12);
    }

    #[test]
    fn videos_are_deterministic() {
        let a = synthetic_video(Shape::Circle, 40, 30, 35, 3);
        let b = synthetic_video(Shape::Circle, 40, 30, 35, 3);
        assert_eq!(a, b);
        assert_ne!(a[0], a[34], "the dot appears after the warm-up");
    }
}
