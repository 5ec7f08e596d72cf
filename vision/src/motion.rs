//! Planar motion of the picture: homographies between frames. A camera that only
//! rotates (a hovering drone swaying in pitch, roll and yaw) moves every pixel by
//! one homography, whatever the depth of what it sees.

/// A projective map of the image plane, row-major 3×3, acting on pixel
/// coordinates (x right, y down, pixel centres at integers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography(pub [f64; 9]);

impl Default for Homography {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Homography {
    pub const IDENTITY: Self = Self([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);

    pub fn translation(tx: f64, ty: f64) -> Self {
        Self([1.0, 0.0, tx, 0.0, 1.0, ty, 0.0, 0.0, 1.0])
    }

    /// Rotation by `angle` (radians, clockwise on screen since y is down) and
    /// scaling by `scale` about `centre`, then a shift.
    pub fn similarity(scale: f64, angle: f64, centre: [f64; 2], shift: [f64; 2]) -> Self {
        let (s, c) = angle.sin_cos();
        let (a, b) = (scale * c, scale * s);
        let [cx, cy] = centre;
        Self([
            a,
            -b,
            cx - a * cx + b * cy + shift[0],
            b,
            a,
            cy - b * cx - a * cy + shift[1],
            0.0,
            0.0,
            1.0,
        ])
    }

    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let h = &self.0;
        let z = h[6] * p[0] + h[7] * p[1] + h[8];
        let z = if z.abs() < 1e-12 { 1e-12 } else { z };
        [
            (h[0] * p[0] + h[1] * p[1] + h[2]) / z,
            (h[3] * p[0] + h[4] * p[1] + h[5]) / z,
        ]
    }

    /// `self ∘ other`: apply `other` first.
    pub fn then_after(&self, other: &Self) -> Self {
        let (a, b) = (&self.0, &other.0);
        let mut m = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                m[r * 3 + c] = (0..3).map(|k| a[r * 3 + k] * b[k * 3 + c]).sum();
            }
        }
        Self(m).normalised()
    }

    pub fn inverse(&self) -> Option<Self> {
        let m = &self.0;
        let cof = [
            m[4] * m[8] - m[5] * m[7],
            m[2] * m[7] - m[1] * m[8],
            m[1] * m[5] - m[2] * m[4],
            m[5] * m[6] - m[3] * m[8],
            m[0] * m[8] - m[2] * m[6],
            m[2] * m[3] - m[0] * m[5],
            m[3] * m[7] - m[4] * m[6],
            m[1] * m[6] - m[0] * m[7],
            m[0] * m[4] - m[1] * m[3],
        ];
        let det = m[0] * cof[0] + m[1] * cof[3] + m[2] * cof[6];
        if !det.is_finite() || det.abs() < 1e-12 {
            return None;
        }
        Some(Self(cof.map(|c| c / det)).normalised())
    }

    /// Scaled so the bottom-right entry is 1 (where it can be).
    fn normalised(self) -> Self {
        let k = self.0[8];
        if k.abs() < 1e-12 || !k.is_finite() {
            return self;
        }
        Self(self.0.map(|v| v / k))
    }

    /// The same motion seen in an image scaled by `factor` (a pyramid level):
    /// `S · H · S⁻¹` with pixel centres kept at integers.
    pub fn rescaled(&self, factor: f64) -> Self {
        let offset = (factor - 1.0) / 2.0;
        let s = Self([factor, 0.0, offset, 0.0, factor, offset, 0.0, 0.0, 1.0]);
        let s_inv = Self([
            1.0 / factor,
            0.0,
            -offset / factor,
            0.0,
            1.0 / factor,
            -offset / factor,
            0.0,
            0.0,
            1.0,
        ]);
        s.then_after(self).then_after(&s_inv)
    }

    /// How far apart this and `other` put the corners and the centre of a
    /// `width`×`height` picture, at most (pixels): how different two estimates
    /// of a camera's motion look.
    pub fn distance(&self, other: &Self, width: f64, height: f64) -> f64 {
        let (x, y) = (width - 1.0, height - 1.0);
        [[0.0, 0.0], [x, 0.0], [0.0, y], [x, y], [x / 2.0, y / 2.0]]
            .iter()
            .map(|&p| {
                let (q, r) = (self.apply(p), other.apply(p));
                (q[0] - r[0]).hypot(q[1] - r[1])
            })
            .fold(0.0, f64::max)
    }

    /// The largest distance any of the given points moves.
    pub fn max_displacement(&self, points: &[[f64; 2]]) -> f64 {
        points
            .iter()
            .map(|&p| {
                let q = self.apply(p);
                (q[0] - p[0]).hypot(q[1] - p[1])
            })
            .fold(0.0, f64::max)
    }

    /// The in-plane rotation (radians, clockwise in the image) and the scale
    /// this homography applies around point `c`: its local similarity part.
    pub fn rotation_and_scale_at(&self, c: [f64; 2]) -> (f64, f64) {
        let o = self.apply(c);
        let x = self.apply([c[0] + 1.0, c[1]]);
        let y = self.apply([c[0], c[1] + 1.0]);
        let (a, b) = (x[0] - o[0], x[1] - o[1]);
        let (d, e) = (y[0] - o[0], y[1] - o[1]);
        let angle = (b - d).atan2(a + e);
        let scale = (a * e - b * d).abs().sqrt();
        (angle, scale)
    }

    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
}

/// The homography a pure camera rotation induces in a pinhole image: `K R K⁻¹`,
/// with focal length `f` pixels and principal point `c`. `pitch` up, `yaw`
/// right and `roll` clockwise (radians) are the camera's change of attitude from
/// the reference view to this one; the result maps reference pixels to this
/// view's pixels.
pub fn rotation_homography(f: f64, c: [f64; 2], pitch: f64, yaw: f64, roll: f64) -> Homography {
    // Camera axes: x right, y down, z forward. The camera turning right (yaw)
    // rotates the world left about y; pitching up rotates it down about x.
    let (sy, cy) = (-yaw).sin_cos();
    let (sp, cp) = (-pitch).sin_cos();
    let (sr, cr) = (-roll).sin_cos();
    let ry = [cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy];
    let rx = [1.0, 0.0, 0.0, 0.0, cp, -sp, 0.0, sp, cp];
    let rz = [cr, -sr, 0.0, sr, cr, 0.0, 0.0, 0.0, 1.0];
    let r = Homography(rz)
        .then_after(&Homography(rx))
        .then_after(&Homography(ry));
    let k = Homography([f, 0.0, c[0], 0.0, f, c[1], 0.0, 0.0, 1.0]);
    let k_inv = Homography([
        1.0 / f,
        0.0,
        -c[0] / f,
        0.0,
        1.0 / f,
        -c[1] / f,
        0.0,
        0.0,
        1.0,
    ]);
    k.then_after(&r).then_after(&k_inv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_similarity_reports_its_rotation_and_scale() {
        let h = Homography::similarity(1.1, 0.2, [100.0, 50.0], [3.0, -4.0]);
        let (angle, scale) = h.rotation_and_scale_at([20.0, 30.0]);
        assert!((angle - 0.2).abs() < 1e-9, "{angle}");
        assert!((scale - 1.1).abs() < 1e-9, "{scale}");
    }

    fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
        (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol
    }

    #[test]
    fn similarity_turns_about_its_centre() {
        let h = Homography::similarity(1.0, std::f64::consts::FRAC_PI_2, [10.0, 10.0], [0.0; 2]);
        assert!(close(h.apply([10.0, 10.0]), [10.0, 10.0], 1e-9));
        // +90° with y down: right of the centre goes below it.
        assert!(close(h.apply([20.0, 10.0]), [10.0, 20.0], 1e-9));
    }

    #[test]
    fn rescaling_matches_downsampled_pixels() {
        let h = Homography::translation(8.0, -4.0);
        let half = h.rescaled(0.5);
        // Full-resolution pixel 10 is half-resolution 4.75 ((10 + 0.5)/2 − 0.5).
        let p = half.apply([4.75, 4.75]);
        assert!(close(p, [8.75, 2.75], 1e-9), "{p:?}");
    }

    #[test]
    fn a_yaw_to_the_right_moves_the_picture_left() {
        let h = rotation_homography(500.0, [320.0, 180.0], 0.0, 1f64.to_radians(), 0.0);
        let p = h.apply([320.0, 180.0]);
        assert!(
            (p[0] - (320.0 - 500.0 * 1f64.to_radians().tan())).abs() < 1e-6,
            "{p:?}"
        );
        let up = rotation_homography(500.0, [320.0, 180.0], 1f64.to_radians(), 0.0, 0.0);
        assert!(
            up.apply([320.0, 180.0])[1] > 188.0,
            "pitching up moves it down"
        );
    }

    proptest! {
        #[test]
        fn inverse_undoes(tx in -50.0..50.0f64, ty in -50.0..50.0f64, a in -0.3..0.3f64,
                          s in 0.8..1.25f64, p6 in -1e-4..1e-4f64, x in 0.0..640.0f64, y in 0.0..360.0f64) {
            let mut h = Homography::similarity(s, a, [320.0, 180.0], [tx, ty]);
            h.0[6] = p6;
            let back = h.inverse().unwrap().apply(h.apply([x, y]));
            prop_assert!(close(back, [x, y], 1e-6));
            let twice = h.then_after(&h);
            prop_assert!(close(twice.apply([x, y]), h.apply(h.apply([x, y])), 1e-6));
        }
    }
}
