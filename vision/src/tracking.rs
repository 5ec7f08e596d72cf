//! Tracking every moving blob, not just the first: a few gated constant-velocity
//! (α-β) tracks at once, each coasting through missed frames (a pillar, a dip in
//! contrast) and picking its blob up again, so that another drone crossing the
//! view, or a clutter blob, never takes the dancer's place. Which track is the
//! dance is decided later, by the shape of the paths (`RobustPipeline::result`).

use crate::background::mog2::Rect;
use crate::mask::Mask;
use crate::region::{Region, regions};
use crate::trajectory::TrackPoint;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// Blobs smaller than this (pixels, after filtering) are noise.
    pub min_blob_area: usize,
    /// Blobs whose boxes come this close (pixels), or within half the larger
    /// one's size, are one object: a drone's hull, body and LEDs often fall apart
    /// in the mask.
    pub merge_gap: usize,
    /// How far from its prediction a track takes a blob, pixels...
    pub gate: f64,
    /// ...plus this much per frame it has coasted (the target may have turned).
    pub gate_growth: f64,
    pub max_gate: f64,
    /// Frames a track coasts before it ends.
    pub max_coast: u32,
    /// α-β gains.
    pub alpha: f64,
    pub beta: f64,
    /// A coasting track's velocity is multiplied by this each frame: where it went
    /// out of sight is a better guess than a straight line far beyond.
    pub coast_decay: f64,
    /// Live tracks at most; a new blob beyond that replaces the weakest.
    pub max_live: usize,
    /// Tracks kept for the decision at most (the longest).
    pub max_kept: usize,
    /// Detections after which a track's neighbourhood stops being learned as
    /// background (a dancer pausing at a vertex stays foreground).
    pub freeze_after: usize,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            min_blob_area: 8,
            merge_gap: 4,
            gate: 30.0,
            gate_growth: 3.0,
            max_gate: 140.0,
            max_coast: 90,
            alpha: 0.7,
            beta: 0.3,
            coast_decay: 0.93,
            max_live: 8,
            max_kept: 24,
            freeze_after: 8,
        }
    }
}

/// Detections after which a track is established: it picks its blobs first and
/// ignores ones far from its size.
const ESTABLISHED: usize = 10;

/// One frame's moving object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    pub centroid: [f64; 2],
    pub area: usize,
    /// Inclusive pixel bounds: min x, min y, max x, max y.
    pub bounds: [usize; 4],
    /// It touches the edge of what the camera saw (see [`mark_clipped`]): part
    /// of the object may lie beyond, so its centroid is not where the object is.
    pub clipped: bool,
}

impl Blob {
    fn of(r: &Region) -> Self {
        Self {
            centroid: r.centroid(),
            area: r.area,
            bounds: [r.min_x, r.min_y, r.max_x, r.max_y],
            clipped: false,
        }
    }

    /// The blob of a mask reduced `s` times each way, in the full frame's
    /// pixels: a reduced pixel `x` covers full pixels `s·x .. s·x + s − 1`.
    pub(crate) fn scaled(&self, s: usize) -> Blob {
        let sf = s as f64;
        let offset = (sf - 1.0) / 2.0;
        let [x0, y0, x1, y1] = self.bounds;
        Blob {
            centroid: self.centroid.map(|c| c * sf + offset),
            area: self.area * s * s,
            bounds: [x0 * s, y0 * s, x1 * s + s - 1, y1 * s + s - 1],
            clipped: self.clipped,
        }
    }

    /// The larger side of its box.
    pub(crate) fn size(&self) -> usize {
        let [x0, y0, x1, y1] = self.bounds;
        (x1 - x0 + 1).max(y1 - y0 + 1)
    }

    /// Whether the boxes come within `gap` pixels, or within half the larger
    /// blob's size (at most 30 px): a near drone falls apart into hull rings and
    /// body a good way apart.
    fn near(&self, other: &Blob, gap: usize) -> bool {
        let gap = gap.max((self.size().max(other.size()) / 2).min(30));
        let [a0, a1, a2, a3] = self.bounds;
        let [b0, b1, b2, b3] = other.bounds;
        a0 <= b2 + gap && b0 <= a2 + gap && a1 <= b3 + gap && b1 <= a3 + gap
    }

    pub(crate) fn merge(&self, other: &Blob) -> Blob {
        let total = (self.area + other.area) as f64;
        let (wa, wb) = (self.area as f64 / total, other.area as f64 / total);
        Blob {
            centroid: [
                wa * self.centroid[0] + wb * other.centroid[0],
                wa * self.centroid[1] + wb * other.centroid[1],
            ],
            area: self.area + other.area,
            bounds: [
                self.bounds[0].min(other.bounds[0]),
                self.bounds[1].min(other.bounds[1]),
                self.bounds[2].max(other.bounds[2]),
                self.bounds[3].max(other.bounds[3]),
            ],
            clipped: self.clipped || other.clipped,
        }
    }
}

/// How close (pixels) a blob's box may come to the edge of what was seen
/// before the blob counts as clipped.
const EDGE_MARGIN: usize = 2;

/// Marks the blobs that reach the edge of what the camera saw: the frame's
/// border, or, in a stabilised canvas, the border of the warped picture
/// (`valid`: 1 for each pixel seen). A drone half out of the picture has its
/// centroid dragged along the edge as it moves in and out, and traces the
/// frame's border instead of its flight: a drone swaying at the edge of the
/// view closed into a "rectangle" that way.
pub fn mark_clipped(blobs: &mut [Blob], width: usize, height: usize, valid: Option<&[u8]>) {
    for b in blobs {
        let [x0, y0, x1, y1] = b.bounds;
        let m = EDGE_MARGIN;
        if x0 < m || y0 < m || x1 + m >= width || y1 + m >= height {
            b.clipped = true;
            continue;
        }
        let Some(valid) = valid else { continue };
        let (x0, y0, x1, y1) = (x0 - m, y0 - m, x1 + m, y1 + m);
        let unseen = |x: usize, y: usize| valid[y * width + x] == 0;
        b.clipped = (x0..=x1).any(|x| unseen(x, y0) || unseen(x, y1))
            || (y0..=y1).any(|y| unseen(x0, y) || unseen(x1, y));
    }
}

/// The objects of a filtered mask: its regions, fragments of one object merged,
/// then those too small dropped.
pub fn blobs(mask: &Mask, config: &TrackerConfig) -> Vec<Blob> {
    let mut out: Vec<Blob> = regions(mask).iter().map(Blob::of).collect();
    // Merge until stable (fragments can chain); the list is short.
    let mut merged = true;
    while merged {
        merged = false;
        'outer: for i in 0..out.len() {
            for j in i + 1..out.len() {
                if out[i].near(&out[j], config.merge_gap) {
                    out[i] = out[i].merge(&out[j]);
                    out.swap_remove(j);
                    merged = true;
                    break 'outer;
                }
            }
        }
    }
    out.retain(|b| b.area >= config.min_blob_area);
    out
}

/// One object's path.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Track {
    pub id: u32,
    /// The frame (counted from the tracker's first) of `points[0]`.
    pub start: u64,
    /// One point per frame from `start`, coasted ones marked not visible. Trailing
    /// coasted points are dropped when the track ends.
    pub points: Vec<TrackPoint>,
    /// Detections (visible points).
    pub detections: usize,
    #[serde(skip)]
    position: [f64; 2],
    #[serde(skip)]
    velocity: [f64; 2],
    #[serde(skip)]
    coasted: u32,
    #[serde(skip)]
    radius: f64,
    /// A running mean of its blobs' areas.
    #[serde(skip)]
    area: f64,
    alive: bool,
    /// Bounds of the visible points: min x, min y, max x, max y.
    #[serde(skip)]
    span: [f64; 4],
}

impl Track {
    fn new(id: u32, start: u64, blob: &Blob) -> Self {
        Self {
            id,
            start,
            points: vec![TrackPoint::seen(blob.centroid[0], blob.centroid[1])],
            detections: 1,
            position: blob.centroid,
            velocity: [0.0; 2],
            coasted: 0,
            radius: radius(blob),
            area: blob.area as f64,
            alive: true,
            span: [
                blob.centroid[0],
                blob.centroid[1],
                blob.centroid[0],
                blob.centroid[1],
            ],
        }
    }

    pub fn alive(&self) -> bool {
        self.alive
    }

    /// The frame (0-based, counted from the tracker's first) of `points[0]`.
    pub fn first_frame(&self) -> u64 {
        self.start - 1
    }

    /// Whether it has gone anywhere: its visible points spread over more than
    /// three of its own widths (and 15 px). Parallax at a near edge, flicker and
    /// compression blotches stay put; a dancer does not.
    pub fn moving(&self) -> bool {
        let [x0, y0, x1, y1] = self.span;
        (x1 - x0).hypot(y1 - y0) >= (6.0 * self.radius).max(15.0)
    }

    /// The last visible point.
    pub fn last_seen(&self) -> Option<&TrackPoint> {
        self.points.iter().rev().find(|p| p.visible)
    }

    /// Frames since the last detection.
    pub fn coasted(&self) -> u32 {
        self.coasted
    }

    fn predicted(&self) -> [f64; 2] {
        [
            self.position[0] + self.velocity[0],
            self.position[1] + self.velocity[1],
        ]
    }

    fn gate(&self, config: &TrackerConfig) -> f64 {
        (config.gate + config.gate_growth * f64::from(self.coasted)).min(config.max_gate)
    }

    /// What taking `blob` costs this track (lower is better), if it may: the
    /// distance from its prediction, stretched by how unlike its usual size the
    /// blob is. An established track does not take a blob a quarter or four
    /// times its size (a noise speck, a merged mess).
    fn cost(&self, blob: &Blob, config: &TrackerConfig) -> Option<f64> {
        let p = self.predicted();
        let d = (blob.centroid[0] - p[0]).hypot(blob.centroid[1] - p[1]);
        if d > self.gate(config) {
            return None;
        }
        let ratio = (blob.area as f64 / self.area.max(1.0)).ln().abs();
        if self.detections >= ESTABLISHED && ratio > 4f64.ln() {
            return None;
        }
        Some(d * (1.0 + ratio))
    }

    fn hit(&mut self, blob: &Blob, config: &TrackerConfig) {
        let predicted = self.predicted();
        let r = [
            blob.centroid[0] - predicted[0],
            blob.centroid[1] - predicted[1],
        ];
        // After a long coast the velocity estimate is stale: restart it.
        if self.coasted > 3 {
            self.velocity = [0.0; 2];
            self.position = blob.centroid;
        } else {
            self.position = [
                predicted[0] + config.alpha * r[0],
                predicted[1] + config.alpha * r[1],
            ];
            self.velocity = [
                self.velocity[0] + config.beta * r[0],
                self.velocity[1] + config.beta * r[1],
            ];
        }
        self.coasted = 0;
        self.radius = radius(blob);
        self.area += 0.2 * (blob.area as f64 - self.area);
        self.detections += 1;
        let [x, y] = blob.centroid;
        self.span = [
            self.span[0].min(x),
            self.span[1].min(y),
            self.span[2].max(x),
            self.span[3].max(y),
        ];
        // The measurement, not the smoothed estimate: the classifier smooths.
        self.points
            .push(TrackPoint::seen(blob.centroid[0], blob.centroid[1]));
    }

    fn miss(&mut self, config: &TrackerConfig) {
        self.coasted += 1;
        if self.coasted > config.max_coast {
            self.end();
            return;
        }
        self.position = self.predicted();
        self.velocity = self.velocity.map(|v| v * config.coast_decay);
        self.points
            .push(TrackPoint::unseen(self.position[0], self.position[1]));
    }

    fn end(&mut self) {
        self.alive = false;
        while self.points.last().is_some_and(|p| !p.visible) {
            self.points.pop();
        }
    }
}

fn radius(blob: &Blob) -> f64 {
    let [x0, y0, x1, y1] = blob.bounds;
    0.5 * ((x1 - x0 + 1) as f64).max((y1 - y0 + 1) as f64)
}

/// Several tracks at once (see the module notes).
#[derive(Debug, Clone, Default)]
pub struct MultiTracker {
    config: TrackerConfig,
    tracks: Vec<Track>,
    frame: u64,
    next_id: u32,
}

impl MultiTracker {
    pub fn new(config: TrackerConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Every track kept: live ones and ended ones long enough to matter.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Advances one frame with that frame's blobs. `None` (an unusable frame: a
    /// flooded mask, a failed alignment) coasts every track.
    pub fn update(&mut self, blobs: Option<&[Blob]>) {
        self.frame += 1;
        let blobs = blobs.unwrap_or(&[]);
        let config = self.config;
        // Established tracks choose first, then the cheapest pairs; each track
        // and each blob is used once.
        let mut pairs: Vec<(bool, f64, usize, usize)> = Vec::new();
        for (ti, t) in self.tracks.iter().enumerate().filter(|(_, t)| t.alive) {
            for (bi, b) in blobs.iter().enumerate() {
                if let Some(cost) = t.cost(b, &config) {
                    pairs.push((t.detections < ESTABLISHED, cost, ti, bi));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let mut track_used = vec![false; self.tracks.len()];
        let mut blob_used = vec![false; blobs.len()];
        for (_, _, ti, bi) in pairs {
            if track_used[ti] || blob_used[bi] {
                continue;
            }
            track_used[ti] = true;
            blob_used[bi] = true;
            self.tracks[ti].hit(&blobs[bi], &config);
        }
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            if t.alive && !track_used[ti] {
                t.miss(&config);
            }
        }
        for (bi, b) in blobs.iter().enumerate() {
            if !blob_used[bi] {
                self.start(b);
            }
        }
        self.prune();
    }

    fn start(&mut self, blob: &Blob) {
        let live = self.tracks.iter().filter(|t| t.alive).count();
        if live >= self.config.max_live {
            // Replace the weakest live track, if it is weaker than a fresh one
            // would be: coasting, with few detections.
            let weakest = self
                .tracks
                .iter_mut()
                .filter(|t| t.alive && t.coasted > 0)
                .min_by_key(|t| (t.detections, std::cmp::Reverse(t.coasted)));
            match weakest {
                Some(t) if t.detections < 10 => t.end(),
                _ => return,
            }
        }
        self.next_id += 1;
        self.tracks.push(Track::new(self.next_id, self.frame, blob));
    }

    /// Forgets ended tracks too short to classify, and beyond `max_kept` the
    /// shortest ended ones.
    fn prune(&mut self) {
        self.tracks.retain(|t| t.alive || t.detections >= 10);
        let ended = self.tracks.iter().filter(|t| !t.alive).count();
        if self.tracks.len() > self.config.max_kept && ended > 0 {
            let excess = (self.tracks.len() - self.config.max_kept).min(ended);
            let mut lengths: Vec<usize> = self
                .tracks
                .iter()
                .filter(|t| !t.alive)
                .map(|t| t.detections)
                .collect();
            lengths.sort_unstable();
            let cut = lengths[excess - 1];
            let mut dropped = 0;
            self.tracks.retain(|t| {
                if !t.alive && t.detections <= cut && dropped < excess {
                    dropped += 1;
                    false
                } else {
                    true
                }
            });
        }
    }

    /// Where established, moving live tracks probably are, as rectangles to keep
    /// out of the background's learning. Tracks that stay put are not frozen:
    /// what does not move should be learnt, not kept.
    pub fn freeze_regions(&self, width: usize, height: usize) -> Vec<Rect> {
        self.tracks
            .iter()
            .filter(|t| t.alive && t.detections >= self.config.freeze_after && t.moving())
            .map(|t| {
                let p = t.position;
                let r = (t.radius * 1.6).max(6.0) + t.velocity[0].hypot(t.velocity[1]);
                let clamp = |v: f64, max: usize| v.clamp(0.0, (max - 1) as f64) as usize;
                Rect {
                    x0: clamp(p[0] - r, width),
                    y0: clamp(p[1] - r, height),
                    x1: clamp(p[0] + r, width),
                    y1: clamp(p[1] + r, height),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blob(x: f64, y: f64) -> Blob {
        let (ix, iy) = (x as usize, y as usize);
        Blob {
            centroid: [x, y],
            area: 30,
            bounds: [ix - 3, iy - 2, ix + 3, iy + 2],
            clipped: false,
        }
    }

    #[test]
    fn a_blob_of_a_halved_mask_covers_its_pixels_in_the_frame() {
        // Reduced pixels 4..=6 × 2..=3 are frame pixels 8..=13 × 4..=7, whose
        // centre is 10.5, 5.5 (the reduced one's 5, 2.5).
        let b = Blob {
            centroid: [5.0, 2.5],
            area: 6,
            bounds: [4, 2, 6, 3],
            clipped: true,
        };
        let s = b.scaled(2);
        assert_eq!(s.bounds, [8, 4, 13, 7]);
        assert_eq!(s.area, 24);
        assert_eq!(s.centroid, [10.5, 5.5]);
        assert!(s.clipped);
        assert_eq!(b.scaled(1), b);
    }

    #[test]
    fn a_blob_at_the_edge_of_what_was_seen_is_clipped() {
        let mut b = [
            blob(10.0, 10.0),
            blob(4.0, 50.0),
            blob(96.0, 50.0),
            blob(50.0, 50.0),
        ];
        mark_clipped(&mut b, 100, 100, None);
        let clipped: Vec<bool> = b.iter().map(|b| b.clipped).collect();
        assert_eq!(clipped, [false, true, true, false], "the frame's border");
        // A warped picture that shows nothing left of x = 46: the blob at 50
        // (47..=53) comes within 2 px of it, one at 70 does not.
        let mut b = [blob(50.0, 50.0), blob(70.0, 50.0)];
        let valid: Vec<u8> = (0..100 * 100).map(|i| u8::from(i % 100 >= 46)).collect();
        mark_clipped(&mut b, 100, 100, Some(&valid));
        assert!(b[0].clipped, "the warped picture's border");
        assert!(!b[1].clipped);
    }

    #[test]
    fn fragments_of_one_drone_are_one_blob() {
        let mask = Mask::from_fn(60, 30, |x, y| {
            (10..=14).contains(&x) && (10..=12).contains(&y)
                || (17..=21).contains(&x) && (10..=12).contains(&y)
                || (45..=50).contains(&x) && (20..=23).contains(&y)
        });
        let b = blobs(&mask, &TrackerConfig::default());
        assert_eq!(b.len(), 2, "{b:?}");
        let near = b.iter().find(|b| b.centroid[0] < 30.0).unwrap();
        assert_eq!(near.area, 30);
        assert_eq!(near.bounds, [10, 10, 21, 12]);
    }

    #[test]
    fn a_crossing_drone_gets_its_own_track() {
        let mut t = MultiTracker::new(TrackerConfig::default());
        // The dancer circles; a passer-by flies straight through its path.
        for i in 0..120 {
            let a = f64::from(i) / 120.0 * std::f64::consts::TAU;
            let dancer = blob(200.0 + 60.0 * a.cos(), 150.0 + 60.0 * a.sin());
            let passer = blob(40.0 + 3.0 * f64::from(i), 150.0);
            t.update(Some(&[passer, dancer]));
        }
        let long: Vec<&Track> = t.tracks().iter().filter(|t| t.detections > 100).collect();
        assert_eq!(long.len(), 2, "two tracks of a whole pass each");
        for track in long {
            let xs: Vec<f64> = track.points.iter().map(|p| p.x).collect();
            let spread = xs.iter().cloned().fold(f64::MIN, f64::max)
                - xs.iter().cloned().fold(f64::MAX, f64::min);
            assert!(spread > 100.0, "each is its own object: {spread}");
        }
    }

    #[test]
    fn a_track_coasts_behind_a_pillar_and_is_picked_up_again() {
        let mut t = MultiTracker::new(TrackerConfig::default());
        for i in 0..100 {
            let x = 100.0 + 2.0 * f64::from(i);
            // Hidden for 25 frames in the middle.
            let hidden = (40..65).contains(&i);
            t.update(Some(&if hidden { vec![] } else { vec![blob(x, 80.0)] }));
        }
        assert_eq!(t.tracks().len(), 1, "one track, not two halves");
        let track = &t.tracks()[0];
        assert_eq!(track.points.len(), 100);
        assert_eq!(track.detections, 75);
        assert!(!track.points[50].visible);
    }

    #[test]
    fn tracks_end_after_their_coast_and_short_ones_are_forgotten() {
        let config = TrackerConfig {
            max_coast: 5,
            ..TrackerConfig::default()
        };
        let mut t = MultiTracker::new(config);
        for i in 0..20 {
            t.update(Some(&[blob(50.0 + f64::from(i), 50.0)]));
        }
        t.update(Some(&[blob(300.0, 300.0)]));
        for _ in 0..10 {
            t.update(None);
        }
        assert!(t.tracks().iter().all(|t| !t.alive()));
        assert_eq!(t.tracks().len(), 1, "the one-frame blob is forgotten");
        let kept = &t.tracks()[0];
        assert!(
            kept.points.last().unwrap().visible,
            "trailing coast trimmed"
        );
        assert_eq!(kept.points.len(), 20);
        assert!(t.freeze_regions(400, 400).is_empty());
    }
}
