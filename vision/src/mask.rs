//! A binary image: one byte per pixel, 0 or 1, row-major.

/// A binary mask the size of a frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    width: usize,
    height: usize,
    bits: Vec<u8>,
}

impl Mask {
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            bits: vec![0; width * height],
        }
    }

    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> bool) -> Self {
        let bits = (0..width * height)
            .map(|i| u8::from(f(i % width, i / width)))
            .collect();
        Self {
            width,
            height,
            bits,
        }
    }

    /// Makes this mask `width`×`height` (cleared) unless it already is; pipelines
    /// call it on their output buffers so a reused buffer allocates only once.
    pub fn fit(&mut self, width: usize, height: usize) {
        if (self.width, self.height) != (width, height) {
            *self = Self::new(width, height);
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn get(&self, x: usize, y: usize) -> bool {
        self.bits[y * self.width + x] != 0
    }

    pub fn set(&mut self, x: usize, y: usize, on: bool) {
        self.bits[y * self.width + x] = u8::from(on);
    }

    /// The pixels as 0/1 bytes, row-major.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bits
    }

    pub fn as_bytes_mut(&mut self) -> &mut [u8] {
        &mut self.bits
    }

    pub fn row(&self, y: usize) -> &[u8] {
        &self.bits[y * self.width..(y + 1) * self.width]
    }

    pub fn count(&self) -> usize {
        self.bits.iter().map(|&b| b as usize).sum()
    }

    pub fn clear(&mut self) {
        self.bits.fill(0);
    }

    /// `self |= other` (the paper's fusion of every frame's mask).
    pub fn or_assign(&mut self, other: &Mask) {
        debug_assert_eq!((self.width, self.height), (other.width, other.height));
        for (a, b) in self.bits.iter_mut().zip(&other.bits) {
            *a |= *b;
        }
    }

    /// As a black-and-white image (for debug output).
    pub fn to_image(&self) -> image::GrayImage {
        let pixels = self.bits.iter().map(|&b| b * 255).collect();
        image::GrayImage::from_raw(self.width as u32, self.height as u32, pixels)
            .unwrap_or_else(|| image::GrayImage::new(self.width as u32, self.height as u32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basic_operations() {
        let mut m = Mask::from_fn(4, 3, |x, y| x == y);
        assert_eq!(m.count(), 3);
        assert!(m.get(2, 2) && !m.get(1, 2));
        m.set(3, 0, true);
        let other = Mask::from_fn(4, 3, |x, _| x == 0);
        m.or_assign(&other);
        assert_eq!(m.count(), 3 + 1 + 2);
        assert_eq!(m.row(0), &[1, 0, 0, 1]);
        assert_eq!(m.to_image().get_pixel(3, 0).0, [255]);
    }
}
