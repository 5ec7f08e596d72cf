//! A MOG2-style background model (Zivkovic 2004/2006) on grey levels, built for a
//! hovering follower's camera:
//!
//! - a variable number of modes per pixel (most sky or wall pixels need one or two),
//!   structure-of-arrays storage, one insertion step to keep modes sorted;
//! - a warm-up: the first frames only learn, so the empty model's "everything is
//!   new" first frame never reaches the output (the OpenCV gotcha that saturates an
//!   OR-fusion);
//! - exposure compensation: each frame is divided by its median ratio to the
//!   background before it is compared;
//! - shake tolerance: a foreground pixel that matches the background of a
//!   neighbour within one pixel is background (a one-pixel image shift);
//! - optional frozen regions (the tracked blob), so a drone pausing at a vertex is
//!   not absorbed into the background.

use image::GrayImage;

use crate::mask::Mask;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mog2Config {
    pub modes: usize,
    pub history: u32,
    /// Background test threshold on d²/σ² (OpenCV's varThreshold, 4σ).
    pub var_threshold: f32,
    /// Mode-fit threshold on d²/σ² (varThresholdGen, 3σ).
    pub var_threshold_gen: f32,
    /// Cumulative weight of the modes that count as background.
    pub background_ratio: f32,
    pub var_init: f32,
    pub var_min: f32,
    pub var_max: f32,
    /// Complexity reduction prior.
    pub ct: f32,
    /// Frames that only learn.
    pub warm_up: u32,
    pub compensate_exposure: bool,
    pub shake_radius: usize,
    /// The learning rate of pixels marked for absorbing (see [`Roles::absorb`]).
    pub absorb_rate: f32,
}

impl Default for Mog2Config {
    fn default() -> Self {
        Self {
            modes: 5,
            history: 500,
            var_threshold: 16.0,
            var_threshold_gen: 9.0,
            background_ratio: 0.9,
            var_init: 15.0,
            var_min: 4.0,
            var_max: 75.0,
            ct: 0.05,
            warm_up: 30,
            compensate_exposure: true,
            shake_radius: 1,
            absorb_rate: 0.05,
        }
    }
}

/// A pixel rectangle, inclusive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

#[derive(Debug, Clone)]
pub struct Mog2 {
    config: Mog2Config,
    width: usize,
    height: usize,
    weight: Vec<f32>,
    mean: Vec<f32>,
    var: Vec<f32>,
    used: Vec<u8>,
    frames: u32,
    /// The last exposure gain applied.
    gain: f32,
    /// Frames each pixel has been seen, up to the warm-up.
    age: Vec<u16>,
    /// Per-frame scratch: each pixel's [`FROZEN`] and [`UNSEEN`] flags, pixels for
    /// the general update.
    state: Vec<u8>,
    /// Per-frame scratch: 1 for pixels the fast pass settled.
    decided: Vec<u8>,
    slow: Vec<u32>,
}

/// A pixel value this bright may be clipped: the sensor could not say how bright.
const SATURATED: u8 = 250;

/// Compared, not learned this frame (the tracked dancer's neighbourhood).
const FROZEN: u8 = 1;
/// Not seen this frame (outside the stabilised frame).
const UNSEEN: u8 = 2;
/// Learned at [`Mog2Config::absorb_rate`] (foreground that stays put).
const ABSORB: u8 = 4;

/// What each pixel does this frame.
#[derive(Debug, Clone, Copy, Default)]
pub struct Roles<'a> {
    /// Non-zero where the frame shows the pixel (a stabilised frame does not
    /// cover the whole canvas); the others neither learn nor report foreground.
    /// `None`: every pixel.
    pub valid: Option<&'a [u8]>,
    /// Compared, not learned (a tracked dancer pausing stays foreground).
    pub frozen: &'a [Rect],
    /// Non-zero where the background should take the pixel in quickly: foreground
    /// that stays where it is without being a moving target (the edge of a near
    /// pillar swaying with the camera, a ghost).
    pub absorb: Option<&'a [u8]>,
}

impl Mog2 {
    pub fn new(width: usize, height: usize, config: Mog2Config) -> Self {
        let n = width * height * config.modes;
        Self {
            config,
            width,
            height,
            weight: vec![0.0; n],
            mean: vec![0.0; n],
            var: vec![0.0; n],
            used: vec![0; width * height],
            frames: 0,
            gain: 1.0,
            age: vec![0; width * height],
            state: Vec::new(),
            decided: Vec::new(),
            slow: Vec::new(),
        }
    }

    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// Whether the model is still only learning.
    pub fn warming_up(&self) -> bool {
        self.frames < self.config.warm_up
    }

    pub fn exposure_gain(&self) -> f32 {
        self.gain
    }

    /// How many pixels hold 0, 1, 2, ... modes now.
    pub fn modes_in_use(&self) -> Vec<usize> {
        let mut h = vec![0; self.config.modes + 1];
        for &u in &self.used {
            h[usize::from(u).min(self.config.modes)] += 1;
        }
        h
    }

    /// Pixels the last frame sent through the general (multi-mode) update.
    pub fn general_updates(&self) -> usize {
        self.slow.len()
    }

    /// Learns `frame` (except inside `frozen`) and writes its foreground into
    /// `mask` (all background while warming up).
    pub fn apply(&mut self, frame: &GrayImage, frozen: &[Rect], mask: &mut Mask) {
        self.apply_within(
            frame,
            &Roles {
                frozen,
                ..Roles::default()
            },
            mask,
        );
    }

    /// [`Mog2::apply`] with each pixel's role this frame (see [`Roles`]). A pixel
    /// reports foreground only once it has been seen for the warm-up's number of
    /// frames, so a part of the canvas coming into view learns before it speaks.
    pub fn apply_within(&mut self, frame: &GrayImage, roles: &Roles<'_>, mask: &mut Mask) {
        let (valid, frozen) = (roles.valid, roles.frozen);
        let (w, h) = (self.width, self.height);
        super::fit_output((w, h), frame.dimensions(), mask);
        let n = w * h;
        if let Some(v) = valid {
            assert_eq!(v.len(), n, "validity mask size");
        }
        self.frames += 1;
        let alpha = 1.0 / (2 * self.frames).min(self.config.history) as f32;
        self.gain = if self.config.compensate_exposure && self.frames > 1 {
            self.estimate_gain(frame, valid)
        } else {
            1.0
        };
        let inv_gain = 1.0 / self.gain;
        let pixels = frame.as_raw();
        // Per pixel: learn (0), learn quickly (ABSORB), compare without learning
        // (FROZEN), skip (UNSEEN).
        self.state.clear();
        self.state.resize(n, 0);
        if let Some(v) = valid {
            for (s, &ok) in self.state.iter_mut().zip(v) {
                *s = u8::from(ok == 0) * UNSEEN;
            }
        }
        if let Some(a) = roles.absorb {
            assert_eq!(a.len(), n, "absorb mask size");
            for (s, &fast) in self.state.iter_mut().zip(a) {
                *s |= u8::from(fast != 0) * ABSORB;
            }
        }
        for r in frozen {
            for y in r.y0..=r.y1.min(h - 1) {
                for s in &mut self.state[y * w + r.x0..=y * w + r.x1.min(w - 1)] {
                    *s |= FROZEN;
                }
            }
        }
        self.age_pixels();
        let warm_up = self.config.warm_up.min(u32::from(u16::MAX)) as u16;
        let out = mask.as_bytes_mut();
        out.fill(0);
        if self.state.is_empty() {
            self.state.resize(n, 0);
        }
        // Fast pass, branch-free so that it vectorises: a pixel with a single mode
        // that fits is background, and only that mode's mean and variance move
        // (its weight stays 1). Pixels not seen, and clipped white where the model
        // expects near-white after the exposure change (no evidence either way),
        // are decided too. The rest go to the general update.
        let (tg, var_min, var_max) = (
            self.config.var_threshold_gen,
            self.config.var_min,
            self.config.var_max,
        );
        let near_white = (f32::from(SATURATED) - 12.0) * inv_gain;
        let prune = -alpha * self.config.ct;
        // Renormalising after the prior: weights summed to 1, each of the `used`
        // modes lost α·cT.
        let (inv1, inv2) = (1.0 / (1.0 + prune), 1.0 / (1.0 + 2.0 * prune));
        self.decided.resize(n, 0);
        {
            // One or two modes, the dominant one fitting and the second (if any)
            // only decaying without dying: the general update's first case, done
            // for every pixel at once with selects instead of branches.
            let (w0, rest) = self.weight.split_at_mut(n);
            let lanes = Lanes {
                pixels,
                used: &self.used,
                state: &self.state,
                mean: &mut self.mean[..n],
                var: &mut self.var[..n],
                w0,
                w1: &mut rest[..n],
                decided: &mut self.decided,
            };
            let rule = FastRule {
                inv_gain,
                alpha,
                prune,
                inv1,
                inv2,
                tg,
                var_min,
                var_max,
                near_white,
            };
            lanes.run(&rule);
        }
        let mut slow = std::mem::take(&mut self.slow);
        slow.clear();
        // Eight decided pixels at a time are skipped in one test.
        for (c, chunk) in self.decided.chunks(8).enumerate() {
            if chunk.len() == 8 && chunk.iter().all(|&d| d != 0) {
                continue;
            }
            for (k, &d) in chunk.iter().enumerate() {
                if d == 0 {
                    slow.push((c * 8 + k) as u32);
                }
            }
        }
        let absorb_rate = alpha.max(self.config.absorb_rate);
        for &i in &slow {
            let i = i as usize;
            let state = self.state[i];
            let learn = state & FROZEN == 0;
            let rate = if state & ABSORB != 0 {
                absorb_rate
            } else {
                alpha
            };
            let value = f32::from(pixels[i]) * inv_gain;
            let background = self.update_pixel(i, value, rate, learn);
            out[i] = u8::from(!background && self.age[i] >= warm_up);
        }
        self.slow = slow;
        if !self.warming_up() && self.config.shake_radius > 0 {
            self.suppress_shake(pixels, inv_gain, out);
        }
    }

    /// Counts this frame for every pixel seen, up to the warm-up (branch-free: it
    /// runs over the whole frame every frame).
    fn age_pixels(&mut self) {
        let limit = self.config.warm_up.min(u32::from(u16::MAX)) as u16;
        for (a, &s) in self.age.iter_mut().zip(&self.state) {
            let seen = u16::from(s & UNSEEN == 0);
            let next = *a + seen;
            *a = if next > limit { limit } else { next };
        }
    }

    /// The median ratio of this frame to the dominant background mean, on a grid.
    fn estimate_gain(&self, frame: &GrayImage, valid: Option<&[u8]>) -> f32 {
        let pixels = frame.as_raw();
        let mut ratios: Vec<f32> = (0..self.width * self.height)
            .step_by(37)
            .filter(|&i| self.used[i] > 0 && self.mean[i] > 20.0 && valid.is_none_or(|v| v[i] != 0))
            .map(|i| f32::from(pixels[i]) / self.mean[i])
            .collect();
        if ratios.len() < 16 {
            return 1.0;
        }
        let mid = ratios.len() / 2;
        let (_, median, _) = ratios.select_nth_unstable_by(mid, f32::total_cmp);
        median.clamp(0.5, 2.0)
    }

    /// One pixel's Zivkovic update; returns whether `x` is background.
    #[inline]
    ///
    /// Storage is mode-major (`k * pixels + i`): the dominant modes of neighbouring
    /// pixels sit side by side, so the common case below streams through memory.
    fn update_pixel(&mut self, i: usize, x: f32, alpha: f32, learn: bool) -> bool {
        let c = self.config;
        let n = self.width * self.height;
        let at = |k: usize| k * n + i;
        let used = self.used[i] as usize;
        let prune = -alpha * c.ct;
        // The common case, most of every frame: the dominant mode fits. It stays
        // first (it only gains weight), it is background (nothing precedes it),
        // and the other modes only decay; renormalising by the known total is
        // exact, so the general path's sort and sums are not needed.
        if learn && used > 0 {
            let d = x - self.mean[i];
            let d2 = d * d;
            let var = self.var[i];
            let decayed_ok = (1..used).all(|k| (1.0 - alpha) * self.weight[at(k)] + prune > 0.0);
            if d2 < c.var_threshold_gen * var && decayed_ok {
                // Weights summed to 1; each lost α·cT and the first gained α.
                let inv = 1.0 / (1.0 + prune * used as f32);
                let weight = (1.0 - alpha) * self.weight[i] + prune + alpha;
                let k1 = alpha / weight;
                self.mean[i] += k1 * d;
                self.var[i] = (var + k1 * (d2 - var)).clamp(c.var_min, c.var_max);
                self.weight[i] = weight * inv;
                for k in 1..used {
                    let w = &mut self.weight[at(k)];
                    *w = ((1.0 - alpha) * *w + prune) * inv;
                }
                return true;
            }
        }
        let mut total = 0.0;
        let mut background = false;
        let mut fitted = false;
        let mut k = 0;
        while k < used {
            let j = at(k);
            let d = x - self.mean[j];
            let d2 = d * d;
            let var = self.var[j];
            if !fitted {
                if total < c.background_ratio && d2 < c.var_threshold * var {
                    background = true;
                }
                if d2 < c.var_threshold_gen * var {
                    fitted = true;
                    if learn {
                        let weight = (1.0 - alpha) * self.weight[j] + prune + alpha;
                        self.weight[j] = weight;
                        let k1 = alpha / weight.max(f32::EPSILON);
                        self.mean[j] += k1 * d;
                        self.var[j] = (var + k1 * (d2 - var)).clamp(c.var_min, c.var_max);
                        // Only this mode rose: one insertion step keeps the order.
                        let mut m = k;
                        while m > 0 && self.weight[at(m)] > self.weight[at(m - 1)] {
                            self.swap(at(m), at(m - 1));
                            m -= 1;
                        }
                    }
                    // Later modes need no background test: this one decided it.
                    k += 1;
                    continue;
                }
            }
            if learn {
                self.weight[j] = (1.0 - alpha) * self.weight[j] + prune;
            }
            total += self.weight[j];
            k += 1;
        }
        if !learn {
            return background;
        }
        // Drop modes whose weight went negative (the complexity prior at work).
        let mut kept = 0;
        for k in 0..used {
            if self.weight[at(k)] > 0.0 {
                if kept != k {
                    self.swap(at(kept), at(k));
                }
                kept += 1;
            }
        }
        let mut used = kept;
        if !fitted {
            let slot = if used == c.modes { used - 1 } else { used };
            if slot == used {
                used += 1;
            }
            let j = at(slot);
            self.weight[j] = if used == 1 { 1.0 } else { alpha };
            self.mean[j] = x;
            self.var[j] = c.var_init;
        }
        self.used[i] = used as u8;
        let sum: f32 = (0..used).map(|k| self.weight[at(k)]).sum();
        if sum > 0.0 {
            let inv = 1.0 / sum;
            for k in 0..used {
                self.weight[at(k)] *= inv;
            }
        }
        background
    }

    fn swap(&mut self, a: usize, b: usize) {
        self.weight.swap(a, b);
        self.mean.swap(a, b);
        self.var.swap(a, b);
    }

    /// Clears foreground pixels whose value matches a neighbour's dominant
    /// background mode: the scene moved by a pixel, nothing entered it.
    fn suppress_shake(&self, pixels: &[u8], inv_gain: f32, out: &mut [u8]) {
        let (w, h, r) = (self.width, self.height, self.config.shake_radius);
        // Foreground only ever comes from the general update's pixels.
        for i in self.slow.iter().map(|&i| i as usize) {
            if out[i] == 0 {
                continue;
            }
            let (x, y) = (i % w, i / w);
            let value = f32::from(pixels[i]) * inv_gain;
            let matches_neighbour = (y.saturating_sub(r)..=(y + r).min(h - 1)).any(|ny| {
                (x.saturating_sub(r)..=(x + r).min(w - 1)).any(|nx| {
                    let j = ny * w + nx;
                    j != i && self.used[j] > 0 && {
                        let d = value - self.mean[j];
                        d * d < self.config.var_threshold * self.var[j]
                    }
                })
            });
            if matches_neighbour {
                out[i] = 0;
            }
        }
    }
}

/// The fast pass's constants for one frame.
#[derive(Debug, Clone, Copy)]
struct FastRule {
    inv_gain: f32,
    alpha: f32,
    prune: f32,
    inv1: f32,
    inv2: f32,
    tg: f32,
    var_min: f32,
    var_max: f32,
    near_white: f32,
}

/// The per-pixel arrays the fast pass reads and writes (mode 0's mean and
/// variance, modes 0 and 1's weights).
struct Lanes<'a> {
    pixels: &'a [u8],
    used: &'a [u8],
    state: &'a [u8],
    mean: &'a mut [f32],
    var: &'a mut [f32],
    w0: &'a mut [f32],
    w1: &'a mut [f32],
    decided: &'a mut [u8],
}

/// Pixels per step of the fast pass: fixed-size slices the compiler turns into
/// packed SIMD.
const LANES: usize = 16;

impl Lanes<'_> {
    fn run(self, r: &FastRule) {
        let n = self.pixels.len();
        let mut at = 0;
        while at + LANES <= n {
            let range = at..at + LANES;
            fast_step::<LANES>(
                r,
                self.pixels[range.clone()].try_into().unwrap_or(&[0; LANES]),
                self.used[range.clone()].try_into().unwrap_or(&[0; LANES]),
                self.state[range.clone()].try_into().unwrap_or(&[0; LANES]),
                (&mut self.mean[range.clone()])
                    .try_into()
                    .unwrap_or(&mut [0.0; LANES]),
                (&mut self.var[range.clone()])
                    .try_into()
                    .unwrap_or(&mut [0.0; LANES]),
                (&mut self.w0[range.clone()])
                    .try_into()
                    .unwrap_or(&mut [0.0; LANES]),
                (&mut self.w1[range.clone()])
                    .try_into()
                    .unwrap_or(&mut [0.0; LANES]),
                (&mut self.decided[range])
                    .try_into()
                    .unwrap_or(&mut [0; LANES]),
            );
            at += LANES;
        }
        for i in at..n {
            fast_step::<1>(
                r,
                &[self.pixels[i]],
                &[self.used[i]],
                &[self.state[i]],
                (&mut self.mean[i..=i]).try_into().unwrap_or(&mut [0.0]),
                (&mut self.var[i..=i]).try_into().unwrap_or(&mut [0.0]),
                (&mut self.w0[i..=i]).try_into().unwrap_or(&mut [0.0]),
                (&mut self.w1[i..=i]).try_into().unwrap_or(&mut [0.0]),
                (&mut self.decided[i..=i]).try_into().unwrap_or(&mut [0]),
            );
        }
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)] // One array per stored quantity, for SIMD.
fn fast_step<const L: usize>(
    r: &FastRule,
    pixels: &[u8; L],
    used: &[u8; L],
    state: &[u8; L],
    mean: &mut [f32; L],
    var: &mut [f32; L],
    w0: &mut [f32; L],
    w1: &mut [f32; L],
    decided: &mut [u8; L],
) {
    for j in 0..L {
        let p = pixels[j];
        let x = f32::from(p) * r.inv_gain;
        let d = x - mean[j];
        let d2 = d * d;
        let second = (1.0 - r.alpha) * w1[j] + r.prune;
        let lone = used[j] == 1;
        let pair = used[j] == 2;
        let fits = (state[j] == 0) & (d2 < r.tg * var[j]) & (lone | (pair & (second > 0.0)));
        let inv = if pair { r.inv2 } else { r.inv1 };
        let first = (1.0 - r.alpha) * w0[j] + r.prune + r.alpha;
        let k = if fits { r.alpha / first } else { 0.0 };
        let saturated = (p >= SATURATED) & (used[j] > 0) & (mean[j] >= r.near_white);
        mean[j] += k * d;
        // With k = 0 this leaves the variance as it was (always within the clamp).
        let nv = var[j] + k * (d2 - var[j]);
        let nv = if nv < r.var_min { r.var_min } else { nv };
        var[j] = if nv > r.var_max { r.var_max } else { nv };
        w0[j] = if fits { first * inv } else { w0[j] };
        w1[j] = if fits & pair { second * inv } else { w1[j] };
        decided[j] = u8::from(fits | saturated | (state[j] & UNSEEN != 0));
    }
}

/// ITU-R BT.601 luma of an RGB frame, the usual grey conversion.
pub fn to_gray(frame: &image::RgbImage, out: &mut GrayImage) {
    if out.dimensions() != frame.dimensions() {
        *out = GrayImage::new(frame.width(), frame.height());
    }
    for (g, p) in out.as_mut().iter_mut().zip(frame.as_raw().chunks_exact(3)) {
        // Fixed point: 0.299, 0.587, 0.114 in 1/256ths.
        *g = ((77 * u32::from(p[0]) + 150 * u32::from(p[1]) + 29 * u32::from(p[2])) >> 8) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn background(t: u32, gain: f32, shift: usize) -> GrayImage {
        GrayImage::from_fn(80, 60, |x, y| {
            let n = ((x * 7 + y * 13 + t * 31) % 5) as f32;
            let texture = (((x as usize + shift) / 4 + y as usize / 4) % 2) as f32 * 60.0;
            image::Luma([((80.0 + texture + n) * gain).min(255.0) as u8])
        })
    }

    fn with_dot(mut img: GrayImage, cx: u32, cy: u32) -> GrayImage {
        for y in cy - 3..=cy + 3 {
            for x in cx - 3..=cx + 3 {
                img.put_pixel(x, y, image::Luma([250]));
            }
        }
        img
    }

    fn model() -> (Mog2, Mask) {
        (Mog2::new(80, 60, Mog2Config::default()), Mask::new(80, 60))
    }

    #[test]
    fn warm_up_hides_the_first_frames() {
        let (mut m, mut mask) = model();
        m.apply(&with_dot(background(0, 1.0, 0), 40, 30), &[], &mut mask);
        assert_eq!(mask.count(), 0, "never the whole first frame");
        assert!(m.warming_up());
    }

    #[test]
    fn a_moving_dot_is_foreground_on_a_learned_background() {
        let (mut m, mut mask) = model();
        for t in 0..60 {
            m.apply(&background(t, 1.0, 0), &[], &mut mask);
        }
        assert!(mask.count() < 5, "{}", mask.count());
        m.apply(&with_dot(background(61, 1.0, 0), 40, 30), &[], &mut mask);
        assert!(mask.get(40, 30));
        assert!((40..=49).contains(&mask.count()), "{}", mask.count());
    }

    #[test]
    fn exposure_changes_are_not_foreground() {
        let (mut m, mut mask) = model();
        for t in 0..60 {
            m.apply(&background(t, 1.0, 0), &[], &mut mask);
        }
        m.apply(&background(61, 1.25, 0), &[], &mut mask);
        assert!(
            mask.count() < 10,
            "a 25 % brighter frame: {} pixels",
            mask.count()
        );
        assert!((m.exposure_gain() - 1.25).abs() < 0.05);
    }

    #[test]
    fn a_one_pixel_shake_is_not_foreground() {
        let (mut m, mut mask) = model();
        for t in 0..60 {
            m.apply(&background(t, 1.0, 0), &[], &mut mask);
        }
        m.apply(&background(61, 1.0, 1), &[], &mut mask);
        // Only the last column, whose neighbour to match is outside the frame.
        let inside = (0..60)
            .flat_map(|y| (0..79).map(move |x| (x, y)))
            .filter(|&(x, y)| mask.get(x, y))
            .count();
        assert!(
            inside < 5,
            "shifted texture: {inside} pixels inside the frame"
        );
        let mut plain = Mog2::new(
            80,
            60,
            Mog2Config {
                shake_radius: 0,
                ..Mog2Config::default()
            },
        );
        for t in 0..60 {
            plain.apply(&background(t, 1.0, 0), &[], &mut mask);
        }
        plain.apply(&background(61, 1.0, 1), &[], &mut mask);
        assert!(
            mask.count() > 200,
            "without the tolerance the edges light up: {}",
            mask.count()
        );
    }

    #[test]
    fn a_frozen_region_keeps_a_paused_object_in_the_foreground() {
        let (mut m, mut mask) = model();
        for t in 0..60 {
            m.apply(&background(t, 1.0, 0), &[], &mut mask);
        }
        let still = with_dot(background(0, 1.0, 0), 40, 30);
        let frozen = [Rect {
            x0: 35,
            y0: 25,
            x1: 45,
            y1: 35,
        }];
        for _ in 0..200 {
            m.apply(&still, &frozen, &mut mask);
        }
        assert!(mask.get(40, 30), "not absorbed while frozen");
        for _ in 0..200 {
            m.apply(&still, &[], &mut mask);
        }
        assert!(!mask.get(40, 30), "absorbed once learning resumes");
    }

    /// Pixel `i`'s modes in use: (weight, mean, variance), in the order kept.
    fn modes_of(m: &Mog2, i: usize) -> Vec<(f32, f32, f32)> {
        let n = m.width * m.height;
        (0..usize::from(m.used[i]))
            .map(|k| (m.weight[k * n + i], m.mean[k * n + i], m.var[k * n + i]))
            .collect()
    }

    proptest::proptest! {
        /// Whatever a pixel sees, its modes stay a mixture: every weight
        /// positive, summing to one, every variance in bounds; a pixel only
        /// compared keeps its modes as they were; the other pixels' are not
        /// touched. (Not always heaviest first: a new mode joins at the end,
        /// where the modes before it may have decayed below its weight.)
        #[test]
        fn a_pixels_modes_stay_a_mixture(
            values in proptest::collection::vec((0u8..=255, 0u8..4), 1..300),
        ) {
            let c = Mog2Config::default();
            let mut m = Mog2::new(3, 2, c);
            for (t, &(x, role)) in values.iter().enumerate() {
                let alpha = 1.0 / (2 * (t as u32 + 1)).min(c.history) as f32;
                let learn = role != 0;
                let before = modes_of(&m, 4);
                m.update_pixel(4, f32::from(x), alpha, learn);
                let after = modes_of(&m, 4);
                if !learn {
                    proptest::prop_assert_eq!(after, before);
                    continue;
                }
                proptest::prop_assert!((1..=c.modes).contains(&after.len()));
                let sum: f32 = after.iter().map(|m| m.0).sum();
                proptest::prop_assert!((sum - 1.0).abs() < 1e-4, "{sum}");
                for &(weight, _, var) in &after {
                    proptest::prop_assert!(weight > 0.0);
                    proptest::prop_assert!((c.var_min..=c.var_max).contains(&var));
                }
            }
            proptest::prop_assert!(m.used.iter().enumerate().all(|(i, &u)| i == 4 || u == 0));
        }
    }

    #[test]
    fn grey_conversion() {
        let rgb = image::RgbImage::from_pixel(2, 1, image::Rgb([255, 255, 255]));
        let mut g = GrayImage::new(1, 1);
        to_gray(&rgb, &mut g);
        assert_eq!(g.as_raw(), &[255, 255]);
    }
}
