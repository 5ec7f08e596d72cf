//! Robust direct alignment of a frame to a reference: inverse-compositional
//! Lucas–Kanade (Baker & Matthews 2004) on a pyramid, coarse to fine, fitting a
//! translation at the coarsest level, a similarity next, and a homography at the
//! finest. Only well-textured reference pixels take part (the strongest gradient
//! in each small cell), a gain and bias absorb exposure changes, and Tukey weights
//! on a MAD scale ignore whatever moves: the dancer, other drones.

use super::pyramid::{Level, Pyramid};
use crate::motion::Homography;

/// Which motion a level fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    Translation,
    Similarity,
    Projective,
}

impl Model {
    fn params(self) -> usize {
        match self {
            Self::Translation => 2,
            Self::Similarity => 4,
            Self::Projective => 8,
        }
    }

    /// The model for level `i` of `n` (0 the finest).
    fn for_level(i: usize, n: usize) -> Self {
        if i + 1 == n && n > 2 {
            Self::Translation
        } else if i >= 2 {
            Self::Similarity
        } else {
            Self::Projective
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignConfig {
    /// Gauss–Newton steps per level at most.
    pub iterations: usize,
    /// One reference pixel per `cell`×`cell` block of a level (its strongest edge)...
    pub cell: usize,
    /// ...and per `finest_cell`×`finest_cell` at the finest level.
    pub finest_cell: usize,
    /// Weaker gradients than this (grey levels per level pixel) are not used.
    pub min_gradient: f32,
    /// Tukey's constant, in robust standard deviations.
    pub tukey: f32,
}

impl Default for AlignConfig {
    fn default() -> Self {
        Self {
            iterations: 10,
            cell: 4,
            finest_cell: 6,
            min_gradient: 3.0,
            tukey: 4.685,
        }
    }
}

/// Level pixel coordinates normalised to about ±1: `u = (x − cx) / s`.
#[derive(Debug, Clone, Copy, Default)]
struct Norm {
    cx: f64,
    cy: f64,
    s: f64,
}

impl Norm {
    fn of(level: &Level) -> Self {
        Self {
            cx: (level.width as f64 - 1.0) / 2.0,
            cy: (level.height as f64 - 1.0) / 2.0,
            s: level.width as f64 / 2.0,
        }
    }

    /// Normalised → level pixels.
    fn to_pixels(self) -> Homography {
        Homography([self.s, 0.0, self.cx, 0.0, self.s, self.cy, 0.0, 0.0, 1.0])
    }

    fn to_normalised(self) -> Homography {
        Homography([
            1.0 / self.s,
            0.0,
            -self.cx / self.s,
            0.0,
            1.0 / self.s,
            -self.cy / self.s,
            0.0,
            0.0,
            1.0,
        ])
    }
}

/// The chosen reference pixels of one level: normalised positions, values and
/// gradients (per normalised unit).
#[derive(Debug, Clone, Default)]
struct TemplateLevel {
    u: Vec<f32>,
    v: Vec<f32>,
    t: Vec<f32>,
    gu: Vec<f32>,
    gv: Vec<f32>,
    norm: Norm,
    scale: usize,
}

/// A reference frame prepared for alignment.
#[derive(Debug, Clone, Default)]
pub struct Template {
    levels: Vec<TemplateLevel>,
}

impl Template {
    pub fn new(pyramid: &Pyramid, config: &AlignConfig) -> Self {
        // The finest level has the most texture and the most pixels: a sparser
        // grid there keeps the cost down with little loss of precision.
        let levels = pyramid
            .levels
            .iter()
            .enumerate()
            .map(|(i, level)| {
                let cell = if i == 0 {
                    config.finest_cell
                } else {
                    config.cell
                };
                select(level, cell, config.min_gradient)
            })
            .collect();
        Self { levels }
    }

    /// Reference pixels at the finest level (how much texture there is to align on).
    pub fn pixels(&self) -> usize {
        self.levels.first().map_or(0, |l| l.t.len())
    }
}

fn select(level: &Level, cell: usize, min_gradient: f32) -> TemplateLevel {
    let (w, h) = (level.width, level.height);
    let norm = Norm::of(level);
    let mut out = TemplateLevel {
        norm,
        scale: level.scale,
        ..TemplateLevel::default()
    };
    let cell = cell.max(1);
    let min2 = min_gradient * min_gradient;
    let border = 2;
    let mut y0 = border;
    while y0 + cell <= h.saturating_sub(border) {
        let mut x0 = border;
        while x0 + cell <= w.saturating_sub(border) {
            let mut best = (min2, None);
            for y in y0..y0 + cell {
                for x in x0..x0 + cell {
                    let gx = 0.5 * (level.at(x + 1, y) - level.at(x - 1, y));
                    let gy = 0.5 * (level.at(x, y + 1) - level.at(x, y - 1));
                    let m = gx * gx + gy * gy;
                    if m > best.0 {
                        best = (m, Some((x, y, gx, gy)));
                    }
                }
            }
            if let (_, Some((x, y, gx, gy))) = best {
                out.u.push(((x as f64 - norm.cx) / norm.s) as f32);
                out.v.push(((y as f64 - norm.cy) / norm.s) as f32);
                out.t.push(level.at(x, y));
                out.gu.push(gx * norm.s as f32);
                out.gv.push(gy * norm.s as f32);
            }
            x0 += cell;
        }
        y0 += cell;
    }
    out
}

/// How well a frame lined up with the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// Reference pixels → this frame's pixels, at full resolution.
    pub homography: Homography,
    /// Share of the reference pixels that agreed (Tukey weight over ½) at the end.
    pub inliers: f64,
    /// Reference pixels that landed inside the frame at the finest level.
    pub pixels: usize,
    /// The robust residual scale at the finest level, grey levels.
    pub sigma: f64,
}

/// Aligns `image` to `template`, starting from `initial` (reference → image, full
/// resolution). `None` if there was too little to align on.
pub fn align(
    template: &Template,
    image: &Pyramid,
    initial: Homography,
    config: &AlignConfig,
) -> Option<Alignment> {
    let n = template.levels.len().min(image.levels.len());
    let mut h = initial;
    let mut last = None;
    let mut scratch = Scratch::default();
    for i in (0..n).rev() {
        let (tl, il) = (&template.levels[i], &image.levels[i]);
        let model = Model::for_level(i, n);
        if tl.t.len() < model.params() * 6 {
            continue;
        }
        let level_h = h.rescaled(1.0 / tl.scale as f64);
        let m = level_h.then_after(&tl.norm.to_pixels());
        let (m, stats) = refine(tl, il, m, model, config, &mut scratch)?;
        h = m
            .then_after(&tl.norm.to_normalised())
            .rescaled(tl.scale as f64);
        // Coarse to fine: what is left is the finest level's verdict.
        last = Some(stats);
    }
    let (inliers, pixels, sigma) = last?;
    h.is_finite().then_some(Alignment {
        homography: h,
        inliers,
        pixels,
        sigma,
    })
}

#[derive(Debug, Default)]
struct Scratch {
    warped: Vec<f32>,
    index: Vec<u32>,
    residual: Vec<f32>,
    weight: Vec<f32>,
    /// The last Tukey weight of each reference pixel (for the exposure fit).
    point_weight: Vec<f32>,
}

/// Gauss–Newton on one level. `m` maps normalised reference coordinates to image
/// level pixels. Returns the refined map and (inlier share, pixels used, σ).
fn refine(
    tl: &TemplateLevel,
    image: &Level,
    mut m: Homography,
    model: Model,
    config: &AlignConfig,
    s: &mut Scratch,
) -> Option<(Homography, (f64, usize, f64))> {
    let np = model.params();
    let mut sigma = 0.0f32;
    let mut stats = (0.0, 0, 0.0);
    for iteration in 0..config.iterations {
        // Warp the reference pixels into the image.
        s.warped.clear();
        s.index.clear();
        let h = m.0.map(|v| v as f32);
        for k in 0..tl.t.len() {
            let (u, v) = (tl.u[k], tl.v[k]);
            let z = h[6] * u + h[7] * v + h[8];
            let x = (h[0] * u + h[1] * v + h[2]) / z;
            let y = (h[3] * u + h[4] * v + h[5]) / z;
            if let Some(value) = image.sample(x, y) {
                s.warped.push(value);
                s.index.push(k as u32);
            }
        }
        if s.index.len() < np * 6 {
            return None;
        }
        // Exposure: a gain and bias that map the image onto the reference, fitted
        // with the last iteration's weights.
        if iteration == 0 {
            s.point_weight.clear();
            s.point_weight.resize(tl.t.len(), 1.0);
        }
        let (g, b) = fit_gain(&s.warped, &s.index, &tl.t, &s.point_weight);
        s.residual.clear();
        s.residual.extend(
            s.warped
                .iter()
                .zip(&s.index)
                .map(|(&w, &k)| g * w + b - tl.t[k as usize]),
        );
        if iteration == 0 {
            sigma = robust_sigma(&s.residual);
        }
        let c = config.tukey * sigma;
        s.weight.clear();
        s.weight.extend(s.residual.iter().map(|&e| {
            let r = e / c;
            if r.abs() >= 1.0 {
                0.0
            } else {
                let q = 1.0 - r * r;
                q * q
            }
        }));
        for (&k, &w) in s.index.iter().zip(&s.weight) {
            s.point_weight[k as usize] = w;
        }
        let inliers = s.weight.iter().filter(|&&w| w > 0.5).count();
        stats = (
            inliers as f64 / tl.t.len() as f64,
            s.index.len(),
            f64::from(sigma),
        );
        // Normal equations of the inverse-compositional step, accumulated as whole
        // 8×8 outer products in f32 (unused parameters' entries stay zero), which
        // the compiler vectorises; a few thousand terms lose nothing that matters
        // to a Gauss-Newton step.
        let mut acc = [[0.0f32; 8]; 8];
        let mut acc_rhs = [0.0f32; 8];
        let mut sd = [0.0f32; 8];
        for ((&k, &e), &w) in s.index.iter().zip(&s.residual).zip(&s.weight) {
            if w == 0.0 {
                continue;
            }
            let k = k as usize;
            steepest_descent(model, tl.u[k], tl.v[k], tl.gu[k], tl.gv[k], &mut sd);
            for (row, &sr) in acc.iter_mut().zip(&sd) {
                let wr = w * sr;
                for (a, &sc) in row.iter_mut().zip(&sd) {
                    *a += wr * sc;
                }
            }
            for (r, &sr) in acc_rhs.iter_mut().zip(&sd) {
                *r += w * sr * e;
            }
        }
        let mut a = acc.map(|row| row.map(f64::from));
        let rhs = acc_rhs.map(f64::from);
        let dp = solve(&mut a, &rhs, np)?;
        let step = increment(model, &dp).inverse()?;
        m = m.then_after(&step);
        // Converged when the step moves the level's inner points by under
        // 0.02 px (the corners of a projective fit wobble long after the inside
        // has settled).
        if inner_motion(&step, tl.norm) < 0.02 {
            break;
        }
    }
    Some((m, stats))
}

/// Weighted least squares of `g · warped + b ≈ template`, gain kept in [0.5, 2].
fn fit_gain(warped: &[f32], index: &[u32], t: &[f32], w: &[f32]) -> (f32, f32) {
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    for (&x, &k) in warped.iter().zip(index) {
        let k = k as usize;
        let (x, y, wt) = (f64::from(x), f64::from(t[k]), f64::from(w[k]));
        sw += wt;
        sx += wt * x;
        sy += wt * y;
        sxx += wt * x * x;
        sxy += wt * x * y;
    }
    if sw < 1.0 {
        return (1.0, 0.0);
    }
    let var = sxx - sx * sx / sw;
    if var <= 1e-6 * sw {
        return (1.0, ((sy - sx) / sw) as f32);
    }
    let g = ((sxy - sx * sy / sw) / var).clamp(0.5, 2.0);
    (g as f32, ((sy - g * sx) / sw) as f32)
}

/// 1.4826 × the median absolute residual, at least half a grey level.
fn robust_sigma(residual: &[f32]) -> f32 {
    let mut a: Vec<f32> = residual.iter().map(|e| e.abs()).collect();
    if a.is_empty() {
        return 1.0;
    }
    let mid = a.len() / 2;
    let (_, m, _) = a.select_nth_unstable_by(mid, f32::total_cmp);
    (1.4826 * *m).max(0.5)
}

/// ∇T · ∂W/∂p at the identity, for reference point (u, v).
#[inline]
fn steepest_descent(model: Model, u: f32, v: f32, gu: f32, gv: f32, out: &mut [f32; 8]) {
    match model {
        Model::Translation => {
            out[0] = gu;
            out[1] = gv;
        }
        Model::Similarity => {
            // u' = (1 + a) u − b v + tx,  v' = b u + (1 + a) v + ty
            out[0] = gu * u + gv * v;
            out[1] = -gu * v + gv * u;
            out[2] = gu;
            out[3] = gv;
        }
        Model::Projective => {
            out[0] = gu * u;
            out[1] = gu * v;
            out[2] = gu;
            out[3] = gv * u;
            out[4] = gv * v;
            out[5] = gv;
            out[6] = -(gu * u + gv * v) * u;
            out[7] = -(gu * u + gv * v) * v;
        }
    }
}

/// The warp of a parameter step.
fn increment(model: Model, p: &[f64; 8]) -> Homography {
    match model {
        Model::Translation => Homography::translation(p[0], p[1]),
        Model::Similarity => Homography([
            1.0 + p[0],
            -p[1],
            p[2],
            p[1],
            1.0 + p[0],
            p[3],
            0.0,
            0.0,
            1.0,
        ]),
        Model::Projective => Homography([
            1.0 + p[0],
            p[1],
            p[2],
            p[3],
            1.0 + p[4],
            p[5],
            p[6],
            p[7],
            1.0,
        ]),
    }
}

/// How far a normalised-coordinate warp moves points at 60 % of the way to the
/// level's edges, in level pixels.
fn inner_motion(step: &Homography, norm: Norm) -> f64 {
    let (a, b) = (0.6 * norm.cx / norm.s, 0.6 * norm.cy / norm.s);
    step.max_displacement(&[[-a, -b], [a, -b], [-a, b], [a, b], [0.0, 0.0]]) * norm.s
}

/// Cholesky solve of the upper-triangle-filled `n`×`n` system, lightly damped.
#[allow(clippy::needless_range_loop)] // Index loops read best for a matrix solve.
fn solve(a: &mut [[f64; 8]; 8], b: &[f64; 8], n: usize) -> Option<[f64; 8]> {
    for r in 0..n {
        for c in 0..r {
            a[r][c] = a[c][r];
        }
    }
    let trace: f64 = (0..n).map(|i| a[i][i]).sum();
    // Also false for NaN: nothing was measured.
    if trace.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    for i in 0..n {
        a[i][i] += 1e-9 * trace / n as f64;
    }
    let mut l = [[0.0f64; 8]; 8];
    for i in 0..n {
        for j in 0..=i {
            let sum: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = a[i][i] - sum;
                if d <= 0.0 {
                    return None;
                }
                l[i][i] = d.sqrt();
            } else {
                l[i][j] = (a[i][j] - sum) / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 8];
    for i in 0..n {
        let sum: f64 = (0..i).map(|k| l[i][k] * y[k]).sum();
        y[i] = (b[i] - sum) / l[i][i];
    }
    let mut x = [0.0f64; 8];
    for i in (0..n).rev() {
        let sum: f64 = (i + 1..n).map(|k| l[k][i] * x[k]).sum();
        x[i] = (y[i] - sum) / l[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::GrayImage;

    /// A textured scene (smooth blobs and edges) seen through `h` (scene → image).
    fn scene(h: &Homography, gain: f32) -> GrayImage {
        let inv = h.inverse().unwrap();
        GrayImage::from_fn(320, 180, |x, y| {
            let [u, v] = inv.apply([f64::from(x), f64::from(y)]);
            let value = 120.0
                + 50.0 * ((u * 0.07).sin() * (v * 0.11).cos())
                + 30.0 * ((u * 0.023 + v * 0.031).sin())
                + 25.0 * ((u * 0.19).sin() * (v * 0.13).sin());
            image::Luma([(value as f32 * gain).clamp(0.0, 255.0) as u8])
        })
    }

    fn pyramid(img: &GrayImage) -> Pyramid {
        let mut p = Pyramid::default();
        p.build(img, 1, 4);
        p
    }

    fn error(a: &Homography, b: &Homography) -> f64 {
        a.distance(b, 320.0, 180.0)
    }

    #[test]
    fn recovers_a_shift_a_turn_and_a_tilt() {
        let config = AlignConfig::default();
        let reference = scene(&Homography::IDENTITY, 1.0);
        let template = Template::new(&pyramid(&reference), &config);
        assert!(template.pixels() > 500, "{}", template.pixels());
        let mut truth = Homography::similarity(1.01, 0.03, [160.0, 90.0], [9.0, -6.0]);
        truth.0[6] = 2e-5;
        let moved = scene(&truth, 1.2);
        let a = align(&template, &pyramid(&moved), Homography::IDENTITY, &config).unwrap();
        assert!(
            error(&a.homography, &truth) < 0.15,
            "{:?} vs {truth:?}",
            a.homography
        );
        assert!(a.inliers > 0.8, "{}", a.inliers);
    }

    #[test]
    fn ignores_a_moving_object() {
        let config = AlignConfig::default();
        let reference = scene(&Homography::IDENTITY, 1.0);
        let template = Template::new(&pyramid(&reference), &config);
        let truth = Homography::translation(-4.5, 2.25);
        let mut moved = scene(&truth, 1.0);
        // A dark drone-sized block, and a second one.
        for (x0, y0) in [(140, 80), (40, 30)] {
            for y in y0..y0 + 18 {
                for x in x0..x0 + 40 {
                    moved.put_pixel(x, y, image::Luma([15]));
                }
            }
        }
        let a = align(&template, &pyramid(&moved), Homography::IDENTITY, &config).unwrap();
        assert!(error(&a.homography, &truth) < 0.15, "{:?}", a.homography);
    }

    #[test]
    fn a_flat_picture_cannot_be_aligned() {
        let config = AlignConfig::default();
        let flat = GrayImage::from_pixel(320, 180, image::Luma([128]));
        let template = Template::new(&pyramid(&flat), &config);
        assert_eq!(template.pixels(), 0);
        assert!(align(&template, &pyramid(&flat), Homography::IDENTITY, &config).is_none());
    }
}
