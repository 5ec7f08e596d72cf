//! Resampling a frame into the stabilised reference ("canvas") coordinates.

use image::GrayImage;

use crate::motion::Homography;

/// Writes `src` as seen through `canvas_to_src` into `out` (bilinear, the canvas
/// the size of `src`), and into `valid` a 1 for every canvas pixel whose source
/// lay inside `src` (with a one-pixel margin), 0 elsewhere.
pub fn warp_into(
    src: &GrayImage,
    canvas_to_src: &Homography,
    out: &mut GrayImage,
    valid: &mut Vec<u8>,
) {
    let (w, h) = (src.width() as usize, src.height() as usize);
    if out.dimensions() != src.dimensions() {
        *out = GrayImage::new(src.width(), src.height());
    }
    // Every entry is written below (the identity copy fills it whole).
    valid.resize(w * h, 0);
    let m = canvas_to_src.0;
    let identity = m
        .iter()
        .zip(Homography::IDENTITY.0)
        .all(|(a, b)| (a - b).abs() < 1e-9);
    if identity {
        out.as_mut().copy_from_slice(src.as_raw());
        valid.fill(1);
        return;
    }
    let pixels = src.as_raw();
    let dst: &mut [u8] = out.as_mut();
    // Source coordinates in 16.16 fixed point. The homography is evaluated
    // exactly every BLOCK pixels and linearly between: over 16 pixels a camera
    // sway's homography bends by far less than 1/100 px.
    const BLOCK: usize = 16;
    const ONE: f64 = 65536.0;
    let (max_x, max_y) = (((w - 1) as i64) << 16, ((h - 1) as i64) << 16);
    let at = |u: f64, v: f64| -> (i64, i64) {
        let z = m[6] * u + m[7] * v + m[8];
        let z = if z.abs() < 1e-12 { 1e-12 } else { z };
        (
            ((m[0] * u + m[1] * v + m[2]) / z * ONE) as i64,
            ((m[3] * u + m[4] * v + m[5]) / z * ONE) as i64,
        )
    };
    for v in 0..h {
        let vf = v as f64;
        let row = &mut dst[v * w..(v + 1) * w];
        let row_valid = &mut valid[v * w..(v + 1) * w];
        let mut u0 = 0;
        let mut start = at(0.0, vf);
        while u0 < w {
            let n = BLOCK.min(w - u0);
            let end = at((u0 + n) as f64, vf);
            let (dx, dy) = ((end.0 - start.0) / n as i64, (end.1 - start.1) / n as i64);
            let last = (start.0 + dx * (n as i64 - 1), start.1 + dy * (n as i64 - 1));
            let inside = |(x, y): (i64, i64)| x >= 0 && y >= 0 && x < max_x && y < max_y;
            let block = &mut row[u0..u0 + n];
            // Inside throughout: the block is a straight run between its ends.
            let within = inside(start) && inside(last);
            if within && start.1 >> 16 == last.1 >> 16 {
                // The common case: the whole block reads one pair of source rows.
                let iy = (start.1 >> 16) as usize;
                let (r0, r1) = (
                    &pixels[iy * w..(iy + 1) * w],
                    &pixels[(iy + 1) * w..(iy + 2) * w],
                );
                let (mut x, mut y) = start;
                for o in block.iter_mut() {
                    let ix = (x >> 16) as usize;
                    let (fx, fy) = (((x >> 8) & 0xFF) as u32, ((y >> 8) & 0xFF) as u32);
                    x += dx;
                    y += dy;
                    *o = bilinear([r0[ix], r0[ix + 1]], [r1[ix], r1[ix + 1]], fx, fy);
                }
                row_valid[u0..u0 + n].fill(1);
                start = end;
                u0 += n;
                continue;
            }
            if within {
                // Crossing a source row: a swaying camera's roll makes this
                // the usual case, so no per-pixel bounds here either.
                let (mut x, mut y) = start;
                for o in block.iter_mut() {
                    let i = (y >> 16) as usize * w + (x >> 16) as usize;
                    let (fx, fy) = (((x >> 8) & 0xFF) as u32, ((y >> 8) & 0xFF) as u32);
                    x += dx;
                    y += dy;
                    let (top, bottom) = (&pixels[i..i + 2], &pixels[i + w..i + w + 2]);
                    *o = bilinear([top[0], top[1]], [bottom[0], bottom[1]], fx, fy);
                }
                row_valid[u0..u0 + n].fill(1);
                start = end;
                u0 += n;
                continue;
            }
            let (mut x, mut y) = start;
            for k in u0..u0 + n {
                let (sx, sy) = (x, y);
                x += dx;
                y += dy;
                if !inside((sx, sy)) {
                    row[k] = 0;
                    row_valid[k] = 0;
                    continue;
                }
                let (ix, iy) = ((sx >> 16) as usize, (sy >> 16) as usize);
                let (fx, fy) = (((sx >> 8) & 0xFF) as u32, ((sy >> 8) & 0xFF) as u32);
                let i = iy * w + ix;
                row[k] = bilinear(
                    [pixels[i], pixels[i + 1]],
                    [pixels[i + w], pixels[i + w + 1]],
                    fx,
                    fy,
                );
                row_valid[k] = 1;
            }
            start = end;
            u0 += n;
        }
    }
}

/// Two source rows' neighbouring pixels blended at fractions `fx`, `fy` of 256.
#[inline(always)]
fn bilinear(top: [u8; 2], bottom: [u8; 2], fx: u32, fy: u32) -> u8 {
    let row = |p: [u8; 2]| u32::from(p[0]) * (256 - fx) + u32::from(p[1]) * fx;
    ((row(top) * (256 - fy) + row(bottom) * fy + 32768) >> 16) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shift_moves_pixels_and_marks_the_uncovered_border() {
        let src = GrayImage::from_fn(40, 30, |x, y| image::Luma([(x * 5 + y) as u8]));
        let mut out = GrayImage::new(1, 1);
        let mut valid = Vec::new();
        // Canvas pixel (u, v) shows source pixel (u + 3, v − 2).
        warp_into(
            &src,
            &Homography::translation(3.0, -2.0),
            &mut out,
            &mut valid,
        );
        assert_eq!(out.get_pixel(10, 10).0[0], src.get_pixel(13, 8).0[0]);
        assert_eq!(valid[10 * 40 + 10], 1);
        assert_eq!(valid[40 + 10], 0, "row 1 shows source row −1");
        assert_eq!(valid[10 * 40 + 37], 0, "column 37 shows source column 40");
        // Half a pixel: the mean of two neighbours.
        warp_into(
            &src,
            &Homography::translation(0.5, 0.0),
            &mut out,
            &mut valid,
        );
        let (a, b) = (src.get_pixel(10, 10).0[0], src.get_pixel(11, 10).0[0]);
        assert_eq!(
            out.get_pixel(10, 10).0[0],
            (u32::from(a) + u32::from(b)).div_ceil(2) as u8
        );
        // The identity copies.
        warp_into(&src, &Homography::IDENTITY, &mut out, &mut valid);
        assert_eq!(out, src);
        assert!(valid.iter().all(|&v| v == 1));
    }

    #[test]
    fn a_rolled_and_tilted_view_matches_per_pixel_sampling() {
        // Rolled 2.5° (blocks crossing source rows), slightly projective and
        // shifted past the left edge (blocks part outside): every pixel as an
        // exact bilinear lookup through the map would give it, within the
        // blocks' fixed-point stepping.
        let src = GrayImage::from_fn(96, 64, |x, y| {
            image::Luma([((x * 7 + y * 13) % 251) as u8 ^ ((x * y) % 17) as u8])
        });
        let mut m = Homography::similarity(1.0, 2.5f64.to_radians(), [48.0, 32.0], [-6.0, 1.5]);
        m.0[6] = 2e-5;
        let (mut out, mut valid) = (GrayImage::new(1, 1), Vec::new());
        warp_into(&src, &m, &mut out, &mut valid);
        let (mut inside, mut off) = (0, 0);
        for v in 0..64u32 {
            for u in 0..96u32 {
                let [x, y] = m.apply([f64::from(u), f64::from(v)]);
                let i = (v * 96 + u) as usize;
                let outside = x < 0.0 || y < 0.0 || x >= 95.0 || y >= 63.0;
                if x < 0.01 || y < 0.01 || x > 94.99 || y > 62.99 {
                    // Within the fixed point's error of the edge: either
                    // verdict, but a pixel marked valid there and inside
                    // holds the source's blend.
                    if valid[i] == 0 || outside {
                        continue;
                    }
                } else if outside {
                    assert_eq!(valid[i], 0, "({u}, {v}) reads ({x}, {y})");
                    continue;
                }
                assert_eq!(valid[i], 1, "({u}, {v}) reads ({x}, {y})");
                let (ix, iy) = (x.floor() as u32, y.floor() as u32);
                let (fx, fy) = (x - x.floor(), y - y.floor());
                let p = |dx, dy| f64::from(src.get_pixel(ix + dx, iy + dy).0[0]);
                let exact = (p(0, 0) * (1.0 - fx) + p(1, 0) * fx) * (1.0 - fy)
                    + (p(0, 1) * (1.0 - fx) + p(1, 1) * fx) * fy;
                let got = f64::from(out.get_pixel(u, v).0[0]);
                assert!((got - exact).abs() <= 2.5, "({u}, {v}): {got} for {exact}");
                inside += 1;
            }
            off += valid[(v * 96) as usize..((v + 1) * 96) as usize]
                .iter()
                .filter(|&&b| b == 0)
                .count();
        }
        assert!(inside > 5000 && off > 300, "{inside} inside, {off} off");
    }
}
