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
            if inside(start) && inside(last) && start.1 >> 16 == last.1 >> 16 {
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
                    let top = u32::from(r0[ix]) * (256 - fx) + u32::from(r0[ix + 1]) * fx;
                    let bottom = u32::from(r1[ix]) * (256 - fx) + u32::from(r1[ix + 1]) * fx;
                    *o = ((top * (256 - fy) + bottom * fy + 32768) >> 16) as u8;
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
                let (p00, p01) = (u32::from(pixels[i]), u32::from(pixels[i + 1]));
                let (p10, p11) = (u32::from(pixels[i + w]), u32::from(pixels[i + w + 1]));
                let top = p00 * (256 - fx) + p01 * fx;
                let bottom = p10 * (256 - fx) + p11 * fx;
                row[k] = ((top * (256 - fy) + bottom * fy + 32768) >> 16) as u8;
                row_valid[k] = 1;
            }
            start = end;
            u0 += n;
        }
    }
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
}
