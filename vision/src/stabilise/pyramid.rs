//! A grey image pyramid of box-filtered levels, for coarse-to-fine alignment.

use image::GrayImage;

/// One level: `width`×`height` floats, each the mean of `scale`×`scale` pixels of
/// the full frame.
#[derive(Debug, Clone, Default)]
pub struct Level {
    pub width: usize,
    pub height: usize,
    /// Full-frame pixels per level pixel.
    pub scale: usize,
    pub pixels: Vec<f32>,
}

impl Level {
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.pixels[y * self.width + x]
    }

    /// Bilinear sample at a sub-pixel position, if it lies inside the level.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> Option<f32> {
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (ix, iy) = (x as usize, y as usize);
        if ix + 1 >= self.width || iy + 1 >= self.height {
            return None;
        }
        let (fx, fy) = (x - ix as f32, y - iy as f32);
        let i = iy * self.width + ix;
        let p = &self.pixels;
        let top = p[i] + (p[i + 1] - p[i]) * fx;
        let bottom = p[i + self.width] + (p[i + self.width + 1] - p[i + self.width]) * fx;
        Some(top + (bottom - top) * fy)
    }
}

/// Levels from fine (index 0) to coarse.
#[derive(Debug, Clone, Default)]
pub struct Pyramid {
    pub levels: Vec<Level>,
}

impl Pyramid {
    /// Rebuilds this pyramid from `frame`: the finest level is the frame reduced
    /// by `base` (a power of two), each next one half of the one before, while
    /// both sides stay at least 16 pixels.
    pub fn build(&mut self, frame: &GrayImage, base: usize, max_levels: usize) {
        let (w, h) = (frame.width() as usize, frame.height() as usize);
        let base = base.max(1);
        let mut first = self.levels.first().cloned().unwrap_or_default();
        reduce_from_gray(frame.as_raw(), w, h, base, &mut first);
        let mut levels = std::mem::take(&mut self.levels);
        levels.truncate(1);
        if levels.is_empty() {
            levels.push(first);
        } else {
            levels[0] = first;
        }
        while levels.len() < max_levels {
            let prev = &levels[levels.len() - 1];
            if prev.width / 2 < 16 || prev.height / 2 < 16 {
                break;
            }
            let mut next = Level::default();
            halve(prev, &mut next);
            levels.push(next);
        }
        self.levels = levels;
    }
}

/// The mean of each `k`×`k` block of an 8-bit image.
fn reduce_from_gray(src: &[u8], w: usize, h: usize, k: usize, out: &mut Level) {
    let (ow, oh) = (w / k, h / k);
    out.width = ow;
    out.height = oh;
    out.scale = k;
    out.pixels.clear();
    out.pixels.resize(ow * oh, 0.0);
    let norm = 1.0 / (k * k) as f32;
    let mut sums = vec![0u32; ow];
    for oy in 0..oh {
        sums.fill(0);
        for row in src[oy * k * w..(oy * k + k) * w].chunks_exact(w) {
            for (s, block) in sums.iter_mut().zip(row.chunks_exact(k)) {
                *s += block.iter().map(|&v| u32::from(v)).sum::<u32>();
            }
        }
        for (o, &s) in out.pixels[oy * ow..(oy + 1) * ow].iter_mut().zip(&sums) {
            *o = s as f32 * norm;
        }
    }
}

fn halve(src: &Level, out: &mut Level) {
    let (ow, oh) = (src.width / 2, src.height / 2);
    out.width = ow;
    out.height = oh;
    out.scale = src.scale * 2;
    out.pixels.clear();
    out.pixels.reserve(ow * oh);
    for y in 0..oh {
        let (a, b) = (
            &src.pixels[2 * y * src.width..],
            &src.pixels[(2 * y + 1) * src.width..],
        );
        for x in 0..ow {
            out.pixels
                .push(0.25 * (a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_block_means() {
        let img = GrayImage::from_fn(64, 64, |x, _| image::Luma([(x * 4) as u8]));
        let mut p = Pyramid::default();
        p.build(&img, 2, 4);
        let sizes: Vec<_> = p
            .levels
            .iter()
            .map(|l| (l.width, l.height, l.scale))
            .collect();
        assert_eq!(
            sizes,
            [(32, 32, 2), (16, 16, 4)],
            "down to 16 pixels a side"
        );
        // Pixels 0 and 1 hold 0 and 4: their mean is 2.
        assert_eq!(p.levels[0].at(0, 0), 2.0);
        assert_eq!(p.levels[1].at(0, 0), 6.0);
        assert_eq!(p.levels[0].sample(0.25, 0.0), Some(4.0));
        assert_eq!(p.levels[0].sample(31.5, 0.0), None);
        assert_eq!(p.levels[0].sample(-0.1, 0.0), None);
    }
}
