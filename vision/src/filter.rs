//! The paper's 7×7 median on a binary mask, computed exactly as a majority vote.
//!
//! On a 0/1 mask the median of a 7×7 window is 1 exactly when at least 25 of its 49
//! pixels are 1. MATLAB's `medfilt2` pads with zeros, so pixels outside the frame
//! count as 0 here too (OpenCV's `medianBlur` replicates the border instead; the two
//! differ only within 3 pixels of the edge).

use crate::mask::Mask;

/// A binary median over a (2r+1)² window as a majority vote, with reusable
/// buffers so filtering allocates nothing per frame. The paper's is r = 3 (7×7).
#[derive(Debug, Clone)]
pub struct MajorityFilter {
    radius: usize,
    columns: Vec<u16>,
}

impl Default for MajorityFilter {
    fn default() -> Self {
        Self::new()
    }
}

impl MajorityFilter {
    /// The paper's 7×7.
    pub fn new() -> Self {
        Self::with_radius(3)
    }

    pub fn with_radius(radius: usize) -> Self {
        Self {
            radius,
            columns: Vec::new(),
        }
    }

    /// Writes the filtered `input` into `output` (resized to match).
    pub fn apply(&mut self, input: &Mask, output: &mut Mask) {
        let r = self.radius;
        let side = 2 * r + 1;
        let majority = (side * side).div_ceil(2) as u16;
        let (w, h) = (input.width(), input.height());
        output.fit(w, h);
        if w == 0 || h == 0 {
            return;
        }
        // columns[x] = ones in column x over rows y-r..=y+r (zero outside).
        self.columns.clear();
        self.columns.resize(w, 0);
        let src = input.as_bytes();
        // Masks are mostly empty: rows without a 1 add nothing to the counts, and
        // an output row whose window holds none is all 0.
        let lit: Vec<bool> = src.chunks_exact(w).map(|row| row.contains(&1)).collect();
        let mut lit_in_window = 0usize;
        for y in 0..r.min(h) {
            if lit[y] {
                lit_in_window += 1;
                for (c, &b) in self.columns.iter_mut().zip(&src[y * w..(y + 1) * w]) {
                    *c += u16::from(b);
                }
            }
        }
        let out = output.as_bytes_mut();
        for y in 0..h {
            // Slide the vertical window down: add row y+r, drop row y-r-1.
            if y + r < h && lit[y + r] {
                lit_in_window += 1;
                for (c, &b) in self
                    .columns
                    .iter_mut()
                    .zip(&src[(y + r) * w..(y + r + 1) * w])
                {
                    *c += u16::from(b);
                }
            }
            if y > r && lit[y - r - 1] {
                lit_in_window -= 1;
                for (c, &b) in self
                    .columns
                    .iter_mut()
                    .zip(&src[(y - r - 1) * w..(y - r) * w])
                {
                    *c -= u16::from(b);
                }
            }
            let row = &mut out[y * w..(y + 1) * w];
            if lit_in_window == 0 {
                row.fill(0);
                continue;
            }
            // A horizontal running sum of the column counts.
            let mut sum: u16 = self.columns[..(r + 1).min(w)].iter().sum();
            for (x, out) in row.iter_mut().enumerate() {
                *out = u8::from(sum >= majority);
                if x + r + 1 < w {
                    sum += self.columns[x + r + 1];
                }
                if x >= r {
                    sum -= self.columns[x - r];
                }
            }
        }
    }
}

/// The 7×7 binary median of `input`, zero-padded (MATLAB `medfilt2(bw, [7 7])`).
/// On a 0/1 mask the median of a (2r+1)² window is 1 exactly when a majority of
/// it is 1: at least 25 of 49 for the paper's 7×7.
pub fn majority_7x7(input: &Mask) -> Mask {
    let mut out = Mask::new(input.width(), input.height());
    MajorityFilter::new().apply(input, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The textbook definition: sort the 49 values (zero outside) and take the middle.
    fn true_median(m: &Mask, x: usize, y: usize) -> bool {
        let mut values = Vec::with_capacity(49);
        for dy in -3i64..=3 {
            for dx in -3i64..=3 {
                let (px, py) = (x as i64 + dx, y as i64 + dy);
                let inside =
                    px >= 0 && py >= 0 && (px as usize) < m.width() && (py as usize) < m.height();
                values.push(inside && m.get(px as usize, py as usize));
            }
        }
        values.sort();
        values[24]
    }

    proptest! {
        #[test]
        // The cells themselves are drawn by proptest, so a failure shrinks to
        // a small mask.
        fn equals_a_true_median_everywhere(
            (w, h, cells) in (1usize..40, 1usize..30).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(any::<bool>(), w * h))
            }),
        ) {
            let m = Mask::from_fn(w, h, |x, y| cells[y * w + x]);
            let filtered = majority_7x7(&m);
            for y in 0..h {
                for x in 0..w {
                    prop_assert_eq!(filtered.get(x, y), true_median(&m, x, y), "at ({}, {})", x, y);
                }
            }
        }
    }

    #[test]
    fn removes_speckle_and_keeps_blobs() {
        let m = Mask::from_fn(60, 40, |x, y| {
            let blob = (x as i64 - 30).pow(2) + (y as i64 - 20).pow(2) < 100;
            let speckle = (x * 7 + y * 13) % 17 == 0;
            blob || speckle
        });
        let f = majority_7x7(&m);
        assert!(f.get(30, 20));
        assert!(!f.get(2, 2) && !f.get(55, 35));
        assert!(f.count() < m.count());
    }
}
