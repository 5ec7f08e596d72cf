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
    warp_blocks(src, canvas_to_src, out, valid, true);
}

/// `src` reduced by two each way into `out`: each pixel the rounded mean of a
/// 2×2 block (an odd last row or column is left out).
pub fn halve_into(src: &GrayImage, out: &mut GrayImage) {
    let (w, h) = (src.width() / 2, src.height() / 2);
    if out.dimensions() != (w, h) {
        *out = GrayImage::new(w, h);
    }
    let (w, sw) = (w as usize, src.width() as usize);
    let pixels = src.as_raw();
    for (y, row) in out.as_mut().chunks_exact_mut(w.max(1)).enumerate() {
        let top = &pixels[2 * y * sw..2 * y * sw + 2 * w];
        let bottom = &pixels[(2 * y + 1) * sw..(2 * y + 1) * sw + 2 * w];
        for ((o, t), b) in row
            .iter_mut()
            .zip(top.chunks_exact(2))
            .zip(bottom.chunks_exact(2))
        {
            let sum = u16::from(t[0]) + u16::from(t[1]) + u16::from(b[0]) + u16::from(b[1]);
            *o = ((sum + 2) >> 2) as u8;
        }
    }
}

/// Source coordinates are 16.16 fixed point. The homography is evaluated exactly
/// every `BLOCK` pixels and linearly between: over 16 pixels a camera sway's
/// homography bends by far less than 1/100 px.
const BLOCK: usize = 16;

/// [`warp_into`]; `fast` takes the vectorised path for blocks inside the frame
/// (tests compare it with the per-pixel one, which must agree bit for bit).
fn warp_blocks(
    src: &GrayImage,
    canvas_to_src: &Homography,
    out: &mut GrayImage,
    valid: &mut Vec<u8>,
    fast: bool,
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
    let inside = |(x, y): (i64, i64)| x >= 0 && y >= 0 && x < max_x && y < max_y;
    for v in 0..h {
        let vf = v as f64;
        let row = &mut dst[v * w..(v + 1) * w];
        let row_valid = &mut valid[v * w..(v + 1) * w];
        let mut u0 = 0;
        let mut start = at(0.0, vf);
        while u0 < w {
            let n = BLOCK.min(w - u0);
            let end = at((u0 + n) as f64, vf);
            // A constant divisor compiles to shifts (`idiv` is slow).
            let per_pixel = |d: i64| {
                if n == BLOCK {
                    d / BLOCK as i64
                } else {
                    d / n as i64
                }
            };
            let (dx, dy) = (per_pixel(end.0 - start.0), per_pixel(end.1 - start.1));
            let last = (start.0 + dx * (n as i64 - 1), start.1 + dy * (n as i64 - 1));
            // Inside at both ends is inside throughout: the block is a straight
            // run between them.
            if fast && n == BLOCK && inside(start) && inside(last) {
                let block: &mut [u8; BLOCK] = (&mut row[u0..u0 + BLOCK])
                    .try_into()
                    .unwrap_or_else(|_| unreachable!("a block is BLOCK wide"));
                inside_block(pixels, w, start, (dx, dy), block);
                row_valid[u0..u0 + n].fill(1);
            } else {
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
            }
            start = end;
            u0 += n;
        }
    }
}

/// One block whose every source position lies inside the frame. A swaying
/// camera's map moves along a block by about one source pixel a pixel, so the
/// block usually reads three source rows' runs of 18 pixels, each pixel's
/// corners one or the other of two neighbours: the loads become 16-byte words
/// and bitwise selects, and only the blend is done per lane (pixel by pixel,
/// loads and all, the warp took 1.3 ms a frame; this way 1.0). Otherwise
/// (zoomed, or rolled past 3.5°) the pixels are gathered one by one.
fn inside_block(
    pixels: &[u8],
    w: usize,
    start: (i64, i64),
    step: (i64, i64),
    block: &mut [u8; BLOCK],
) {
    // Inside, a 16.16 coordinate is under 2^31 for any frame under 32 768
    // pixels across, so i32 lanes hold it.
    let (x0, y0, dx, dy) = (start.0 as i32, start.1 as i32, step.0 as i32, step.1 as i32);
    // Each loop below works out the positions `x0 + dx·k` again: kept once in
    // arrays, the warp was 7 % slower (1.11-1.18 ms a frame against 1.02-1.09).
    let mut fx = [0u16; BLOCK];
    let mut fy = [0u16; BLOCK];
    for k in 0..BLOCK {
        fx[k] = (((x0 + dx * k as i32) >> 8) & 0xFF) as u16;
        fy[k] = (((y0 + dy * k as i32) >> 8) & 0xFF) as u16;
    }
    let last = BLOCK as i32 - 1;
    // Each pixel's source column less its own column, and its source row: both
    // move monotonically along the block.
    let (skew0, skew1) = (x0 >> 16, ((x0 + dx * last) >> 16) - last);
    let (row0, row1) = (y0 >> 16, (y0 + dy * last) >> 16);
    let (skew, row) = (skew0.min(skew1), row0.min(row1));
    // The runs start at the block's least skew, which is −1 where a zoomed-out
    // block begins at the frame's left edge (that byte, of the row above, is
    // never selected), and reach a row below the lowest one read.
    let base = row as isize * w as isize + skew as isize;
    let runs_fit = base >= 0 && base as usize + 2 * w + BLOCK + 2 <= pixels.len();
    let base = base.max(0) as usize;
    // The four corners of every pixel's source square, corner by corner.
    let corners = if (skew0 - skew1).abs() <= 1 && (row0 - row1).abs() <= 1 && runs_fit {
        // Sixteen lanes at a time as one 128-bit word: the selects are bitwise,
        // and a run of 16 bytes loads at once.
        let word = |r: usize, o: usize| -> u128 {
            let at = base + r * w + o;
            u128::from_le_bytes(
                pixels[at..at + BLOCK]
                    .try_into()
                    .unwrap_or_else(|_| unreachable!("a word is BLOCK long")),
            )
        };
        // Lane masks, all ones or all zeros.
        let mut right = [0u8; BLOCK];
        let mut down = [0u8; BLOCK];
        for k in 0..BLOCK {
            // 0 or 1 by the range test above, then 0 or 0xFF.
            right[k] = ((((x0 + dx * k as i32) >> 16) - k as i32 - skew) as u8).wrapping_neg();
            down[k] = ((((y0 + dy * k as i32) >> 16) - row) as u8).wrapping_neg();
        }
        let (right, down) = (u128::from_le_bytes(right), u128::from_le_bytes(down));
        let select = |mask: u128, yes: u128, no: u128| (yes & mask) | (no & !mask);
        // Each source row's left and right corners for every pixel.
        let side = |r: usize, o: usize| select(right, word(r, o + 1), word(r, o));
        let (l0, r0) = (side(0, 0), side(0, 1));
        let (l1, r1) = (side(1, 0), side(1, 1));
        let (l2, r2) = (side(2, 0), side(2, 1));
        [
            select(down, l1, l0),
            select(down, r1, r0),
            select(down, l2, l1),
            select(down, r2, r1),
        ]
        .map(u128::to_le_bytes)
    } else {
        let index: [usize; BLOCK] = std::array::from_fn(|k| {
            let (x, y) = (x0 + dx * k as i32, y0 + dy * k as i32);
            (y >> 16) as usize * w + (x >> 16) as usize
        });
        [0, 1, w, w + 1].map(|o| index.map(|i| pixels[i + o]))
    };
    // The same arithmetic as [`bilinear`], in 16-bit lanes where it fits: a
    // row's blend is at most 255 · 256. (`bilinear` itself per lane, 32-bit
    // throughout, took 1.16 ms a frame.)
    let [tl, tr, bl, br] = corners;
    for k in 0..BLOCK {
        let row = |l: u8, r: u8| u16::from(l) * (256 - fx[k]) + u16::from(r) * fx[k];
        let (t, b) = (row(tl[k], tr[k]), row(bl[k], br[k]));
        let blend = u32::from(t) * u32::from(256 - fy[k]) + u32::from(b) * u32::from(fy[k]);
        block[k] = ((blend + 32768) >> 16) as u8;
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
    use proptest::prelude::*;

    use super::*;

    #[test]
    fn halving_averages_each_two_by_two_block() {
        let src = GrayImage::from_fn(5, 3, |x, y| image::Luma([(x * 10 + y * 100) as u8]));
        let mut out = GrayImage::new(1, 1);
        halve_into(&src, &mut out);
        assert_eq!(out.dimensions(), (2, 1), "the odd column and row left out");
        // (0 + 10 + 100 + 110) / 4 = 55; (20 + 30 + 120 + 130) / 4 = 75.
        assert_eq!(out.as_raw(), &[55, 75]);
        let odd = GrayImage::from_raw(2, 2, vec![0, 1, 1, 1]).unwrap_or_default();
        halve_into(&odd, &mut out);
        assert_eq!(out.as_raw(), &[1], "3/4 rounds to 1");
    }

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

    proptest! {
        // The vectorised blocks against the per-pixel path, bit for bit, over
        // sways, zooms and tilts either side of the run-and-select limits
        // (one source pixel of skew or of rows along a block).
        #[test]
        fn the_fast_blocks_agree_with_pixel_by_pixel(
            roll in -6.0f64..6.0,
            scale in 0.9f64..1.1,
            shift in (-12.0f64..12.0, -9.0f64..9.0),
            tilt in (-4e-4f64..4e-4, -4e-4f64..4e-4),
            seed in any::<u32>(),
        ) {
            let src = GrayImage::from_fn(160, 90, |x, y| {
                let h = (x * 73 + y * 151) ^ seed.rotate_left(x % 32);
                image::Luma([(h % 256) as u8])
            });
            let mut m = Homography::similarity(scale, roll.to_radians(), [80.0, 45.0], [shift.0, shift.1]);
            m.0[6] = tilt.0;
            m.0[7] = tilt.1;
            let (mut fast, mut fast_valid) = (GrayImage::new(1, 1), Vec::new());
            let (mut slow, mut slow_valid) = (GrayImage::new(1, 1), Vec::new());
            warp_blocks(&src, &m, &mut fast, &mut fast_valid, true);
            warp_blocks(&src, &m, &mut slow, &mut slow_valid, false);
            prop_assert_eq!(fast_valid, slow_valid);
            prop_assert!(fast == slow, "the warps differ");
        }
    }
}
