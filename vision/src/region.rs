//! MATLAB parity for the end of the paper's pipeline: `imfill(bw, 'holes')`,
//! `bwconncomp` (8-connected) and `regionprops` Area, BoundingBox and Extent.

use crate::mask::Mask;

/// `imfill(bw, 'holes')`: every 0 pixel that the background cannot reach from the
/// frame's border through 4-connected 0 pixels becomes 1.
pub fn fill_holes(mask: &Mask) -> Mask {
    let (w, h) = (mask.width(), mask.height());
    let src = mask.as_bytes();
    // 1 = background reached from the border.
    let mut outside = vec![0u8; w * h];
    let mut stack: Vec<usize> = Vec::new();
    let seed = |i: usize, outside: &mut Vec<u8>, stack: &mut Vec<usize>| {
        if src[i] == 0 && outside[i] == 0 {
            outside[i] = 1;
            stack.push(i);
        }
    };
    for x in 0..w {
        seed(x, &mut outside, &mut stack);
        seed((h - 1) * w + x, &mut outside, &mut stack);
    }
    for y in 0..h {
        seed(y * w, &mut outside, &mut stack);
        seed(y * w + w - 1, &mut outside, &mut stack);
    }
    while let Some(i) = stack.pop() {
        let (x, y) = (i % w, i / w);
        if x > 0 {
            seed(i - 1, &mut outside, &mut stack);
        }
        if x + 1 < w {
            seed(i + 1, &mut outside, &mut stack);
        }
        if y > 0 {
            seed(i - w, &mut outside, &mut stack);
        }
        if y + 1 < h {
            seed(i + w, &mut outside, &mut stack);
        }
    }
    let mut out = Mask::new(w, h);
    for (o, &reached) in out.as_bytes_mut().iter_mut().zip(&outside) {
        *o = 1 - reached;
    }
    out
}

/// One 8-connected region's `regionprops`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Pixel count.
    pub area: usize,
    /// Inclusive pixel bounds.
    pub min_x: usize,
    pub min_y: usize,
    pub max_x: usize,
    pub max_y: usize,
    /// Sums of pixel coordinates, for the centroid.
    sum_x: f64,
    sum_y: f64,
}

impl Region {
    /// BoundingBox width and height, pixel-edge based (`xmax − xmin + 1`).
    pub fn size(&self) -> (usize, usize) {
        (self.max_x - self.min_x + 1, self.max_y - self.min_y + 1)
    }

    /// MATLAB's `[x − 0.5, y − 0.5, w, h]` with 1-based coordinates.
    pub fn bounding_box(&self) -> [f64; 4] {
        let (w, h) = self.size();
        [
            self.min_x as f64 + 0.5,
            self.min_y as f64 + 0.5,
            w as f64,
            h as f64,
        ]
    }

    /// `Extent = Area / (w · h)`.
    pub fn extent(&self) -> f64 {
        let (w, h) = self.size();
        self.area as f64 / (w * h) as f64
    }

    pub fn centroid(&self) -> [f64; 2] {
        [self.sum_x / self.area as f64, self.sum_y / self.area as f64]
    }
}

/// Every 8-connected region of 1 pixels, in raster order of their first pixel.
pub fn regions(mask: &Mask) -> Vec<Region> {
    let (w, h) = (mask.width(), mask.height());
    let src = mask.as_bytes();
    let mut seen = vec![false; w * h];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if src[start] == 0 || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut r = Region {
            area: 0,
            min_x: usize::MAX,
            min_y: usize::MAX,
            max_x: 0,
            max_y: 0,
            sum_x: 0.0,
            sum_y: 0.0,
        };
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            r.area += 1;
            r.min_x = r.min_x.min(x);
            r.max_x = r.max_x.max(x);
            r.min_y = r.min_y.min(y);
            r.max_y = r.max_y.max(y);
            r.sum_x += x as f64;
            r.sum_y += y as f64;
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let j = ny * w + nx;
                    if src[j] != 0 && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        out.push(r);
    }
    out
}

/// The largest region by area (the first of equals), as the paper takes.
pub fn largest_region(mask: &Mask) -> Option<Region> {
    regions(mask)
        .into_iter()
        .reduce(|best, r| if r.area > best.area { r } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(rows: &[&str]) -> Mask {
        Mask::from_fn(rows[0].len(), rows.len(), |x, y| {
            rows[y].as_bytes()[x] == b'#'
        })
    }

    fn show(m: &Mask) -> Vec<String> {
        (0..m.height())
            .map(|y| {
                (0..m.width())
                    .map(|x| if m.get(x, y) { '#' } else { '.' })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn fills_a_closed_ring() {
        let ring = parse(&[
            ".......", ".#####.", ".#...#.", ".#...#.", ".#####.", ".......",
        ]);
        assert_eq!(
            show(&fill_holes(&ring)),
            [
                ".......", ".#####.", ".#####.", ".#####.", ".#####.", "......."
            ]
        );
    }

    #[test]
    fn a_diagonal_gap_leaks_like_matlabs_4_connected_background() {
        // The ring is 8-connected, but the background reaches in only through
        // 4-connected steps, so MATLAB (and we) still fill it.
        let ring = parse(&["......", "..##..", ".#..#.", ".#..#.", "..##..", "......"]);
        assert_eq!(show(&fill_holes(&ring))[2], ".####.");
        // A real gap leaves the inside open.
        let open = parse(&["......", ".####.", ".#....", ".#..#.", ".####.", "......"]);
        assert_eq!(show(&fill_holes(&open))[2], ".#....");
    }

    #[test]
    fn holes_touching_the_border_are_background() {
        let edge = parse(&["#.#", "#.#", "###"]);
        assert_eq!(show(&fill_holes(&edge)), ["#.#", "#.#", "###"]);
    }

    #[test]
    fn regions_are_8_connected_with_matlab_props() {
        let m = parse(&["#.....", ".#..##", "....##", "......"]);
        let rs = regions(&m);
        assert_eq!(rs.len(), 2, "diagonal neighbours are one region");
        assert_eq!(rs[0].area, 2);
        assert_eq!(rs[0].size(), (2, 2));
        assert_eq!(rs[0].extent(), 0.5);
        assert_eq!(rs[0].bounding_box(), [0.5, 0.5, 2.0, 2.0]);
        let big = largest_region(&m).unwrap();
        assert_eq!((big.area, big.extent()), (4, 1.0));
        assert_eq!(big.centroid(), [4.5, 1.5]);
        assert!(largest_region(&Mask::new(3, 3)).is_none());
    }
}
