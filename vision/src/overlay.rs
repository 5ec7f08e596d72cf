//! What the recogniser sees, drawn: the stabilised frame, its foreground in red,
//! every track's path (the highlighted one in yellow, others in cyan, coasted
//! stretches dimmer), for debug videos and the live dashboard.

use image::{GrayImage, Rgb, RgbImage};

use crate::mask::Mask;
use crate::tracking::Track;

const FOREGROUND: [u8; 3] = [235, 40, 40];
const HIGHLIGHT: [u8; 3] = [255, 220, 0];
const OTHER: [u8; 3] = [0, 200, 230];

/// Draws into `out` (resized to the frame). `frame` and `mask` may be the
/// tracks' frames reduced `scale` times each way (the detection scale).
pub fn draw(
    frame: &GrayImage,
    mask: Option<&Mask>,
    tracks: &[Track],
    scale: usize,
    highlight: Option<u32>,
    out: &mut RgbImage,
) {
    let s = scale.max(1) as f64;
    let at = |x: f64, y: f64| [x, y].map(|v| (v - (s - 1.0) / 2.0) / s);
    if out.dimensions() != frame.dimensions() {
        *out = RgbImage::new(frame.width(), frame.height());
    }
    let bits = mask
        .filter(|m| (m.width() as u32, m.height() as u32) == frame.dimensions())
        .map(Mask::as_bytes);
    for (i, (o, &g)) in out
        .as_mut()
        .chunks_exact_mut(3)
        .zip(frame.as_raw())
        .enumerate()
    {
        let dim = (u16::from(g) * 3 / 4) as u8;
        if bits.is_some_and(|b| b[i] != 0) {
            o.copy_from_slice(&FOREGROUND);
        } else {
            o.copy_from_slice(&[dim, dim, dim]);
        }
    }
    for t in tracks {
        let colour = if Some(t.id) == highlight {
            HIGHLIGHT
        } else {
            OTHER
        };
        for w in t.points.windows(2) {
            let c = if w[1].visible {
                colour
            } else {
                colour.map(|v| v / 2)
            };
            line(out, at(w[0].x, w[0].y), at(w[1].x, w[1].y), c);
        }
        if let (true, Some(p)) = (t.alive(), t.points.last()) {
            ring(out, at(p.x, p.y), 6.0, colour);
        }
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

fn line(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], c: [u8; 3]) {
    let steps = (b[0] - a[0])
        .abs()
        .max((b[1] - a[1]).abs())
        .ceil()
        .clamp(1.0, 4096.0) as usize;
    for k in 0..=steps {
        let t = k as f64 / steps as f64;
        put(
            img,
            (a[0] + (b[0] - a[0]) * t).round() as i64,
            (a[1] + (b[1] - a[1]) * t).round() as i64,
            c,
        );
    }
}

fn ring(img: &mut RgbImage, centre: [f64; 2], r: f64, c: [u8; 3]) {
    for k in 0..48 {
        let a = f64::from(k) / 48.0 * std::f64::consts::TAU;
        put(
            img,
            (centre[0] + r * a.cos()).round() as i64,
            (centre[1] + r * a.sin()).round() as i64,
            c,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::{Blob, MultiTracker, TrackerConfig};

    #[test]
    fn foreground_and_paths_are_drawn() {
        let frame = GrayImage::from_pixel(64, 48, image::Luma([100]));
        let mask = Mask::from_fn(64, 48, |x, y| x == 5 && y == 5);
        let mut tracker = MultiTracker::new(TrackerConfig::default());
        for i in 0..12 {
            let x = 20.0 + f64::from(i);
            tracker.update(Some(&[Blob {
                centroid: [x, 30.0],
                area: 20,
                bounds: [x as usize - 2, 28, x as usize + 2, 32],
                clipped: false,
            }]));
        }
        let id = tracker.tracks()[0].id;
        let drawn = |scale| {
            let mut out = RgbImage::new(1, 1);
            draw(
                &frame,
                Some(&mask),
                tracker.tracks(),
                scale,
                Some(id),
                &mut out,
            );
            out
        };
        let out = drawn(1);
        assert_eq!(out.get_pixel(5, 5).0, FOREGROUND);
        assert_eq!(out.get_pixel(25, 30).0, HIGHLIGHT);
        assert_eq!(out.get_pixel(50, 10).0, [75, 75, 75], "the picture, dimmed");
        // The same tracks over a picture reduced twice each way: the path at
        // x 20..31 of the frame is at 10..15 of the picture.
        let out = drawn(2);
        assert_eq!(out.get_pixel(12, 15).0, HIGHLIGHT);
        assert_ne!(out.get_pixel(25, 30).0, HIGHLIGHT);
    }
}
