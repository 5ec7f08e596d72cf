//! Which track is the dance: every track long enough is a candidate, and so is
//! every chain of tracks that follow each other in time and space (a dancer lost
//! behind a pillar for longer than a track coasts, or stolen for a moment by
//! clutter, comes back as a new track). Each candidate is classified; a candidate
//! that forms a dance beats one that does not.

use crate::Pattern;
use crate::tracking::Track;
use crate::trajectory::{Classification, ClassifierConfig, TrackPoint, classify_loop};

/// A candidate dancer path.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// The frame (0-based) of `points[0]`.
    pub start: u64,
    /// One point per frame; gaps between joined tracks are filled with straight,
    /// not-visible points.
    pub points: Vec<TrackPoint>,
    /// The tracks it is made of.
    pub tracks: Vec<u32>,
}

impl Path {
    fn of(t: &Track) -> Self {
        Self {
            start: t.first_frame(),
            points: t.points.clone(),
            tracks: vec![t.id],
        }
    }

    fn end(&self) -> u64 {
        self.start + self.points.len() as u64
    }

    fn last_seen(&self) -> Option<[f64; 2]> {
        self.points
            .iter()
            .rev()
            .find(|p| p.visible)
            .map(|p| [p.x, p.y])
    }

    /// The point of frame `f`, if the path covers it.
    fn at(&self, f: u64) -> Option<&TrackPoint> {
        f.checked_sub(self.start)
            .and_then(|k| self.points.get(k as usize))
    }

    /// How `next` (starting no earlier than this path) may continue it.
    fn link(&self, next: &Track, join: &JoinConfig) -> Link {
        if self.agrees(next, join) {
            return Link::Fuse;
        }
        // Disagreeing where both saw something: perhaps this path's tail strayed
        // onto clutter while the newcomer took the dancer, which it would have
        // reached from where this path was some frames before the newcomer began.
        if next.first_frame() < self.end() {
            if let Some(keep) = self.strayed_from(next, join) {
                return Link::TakeOver(keep);
            }
        }
        Link::None
    }

    /// The frame after which this path strayed, if `next` starts within reach of
    /// one of the points it saw in the `max_gap` frames before `next` began (the
    /// latest such point).
    fn strayed_from(&self, next: &Track, join: &JoinConfig) -> Option<u64> {
        let begin = next.first_frame();
        let first = next.points.first()?;
        let upto = (begin.min(self.end()) - self.start) as usize;
        self.points[..upto]
            .iter()
            .enumerate()
            .rev()
            .take(join.max_gap as usize)
            .filter(|(_, p)| p.visible)
            .find(|(k, p)| {
                let frames = (begin - (self.start + *k as u64)) as f64;
                (first.x - p.x).hypot(first.y - p.y) <= join.reach + join.speed * frames
            })
            .map(|(k, _)| self.start + k as u64)
    }

    /// Where both saw it, they agree (median within `reach`); where they do not
    /// meet, `next` starts within reach of where this path last saw the dancer.
    fn agrees(&self, next: &Track, join: &JoinConfig) -> bool {
        let mut both: Vec<f64> = next
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.visible)
            .filter_map(|(k, p)| {
                let q = self.at(next.first_frame() + k as u64)?;
                q.visible.then(|| (p.x - q.x).hypot(p.y - q.y))
            })
            .collect();
        if both.len() >= 3 {
            both.sort_by(f64::total_cmp);
            return both[both.len() / 2] <= join.reach;
        }
        self.reaches(next, join)
    }

    /// `next` starts within reach of this path's last point seen before it began.
    fn reaches(&self, next: &Track, join: &JoinConfig) -> bool {
        let begin = next.first_frame();
        let before = self.points[..(begin.min(self.end()) - self.start) as usize]
            .iter()
            .enumerate()
            .rev()
            .find(|(_, p)| p.visible);
        match (before, next.points.first()) {
            (Some((k, a)), Some(p)) => {
                let frames = (begin - (self.start + k as u64)) as f64;
                (p.x - a.x).hypot(p.y - a.y) <= join.reach + join.speed * frames
            }
            _ => false,
        }
    }

    /// Lets `next` take over: this path's points after frame `last` go.
    fn take_over(&mut self, last: u64, next: &Track) {
        self.points.truncate((last + 1 - self.start) as usize);
        self.fuse(next);
    }

    /// Fuses `next` into this path: frame by frame the point seen (the mean of
    /// both where both saw it), straight unseen points across a gap.
    fn fuse(&mut self, next: &Track) {
        let begin = next.first_frame();
        if begin > self.end() {
            let from = self.last_seen().unwrap_or_default();
            let to = next.points.first().map_or(from, |p| [p.x, p.y]);
            let gap = begin - self.end();
            for k in 1..=gap {
                let t = k as f64 / (gap + 1) as f64;
                self.points.push(TrackPoint {
                    x: from[0] + (to[0] - from[0]) * t,
                    y: from[1] + (to[1] - from[1]) * t,
                    visible: false,
                });
            }
        }
        for (k, p) in next.points.iter().enumerate() {
            let i = (begin - self.start) as usize + k;
            match self.points.get_mut(i) {
                None => self.points.push(*p),
                Some(q) => match (q.visible, p.visible) {
                    (true, true) => {
                        q.x = 0.5 * (q.x + p.x);
                        q.y = 0.5 * (q.y + p.y);
                    }
                    (false, true) => *q = *p,
                    _ => {}
                },
            }
        }
        self.tracks.push(next.id);
    }
}

/// How a track may continue a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Link {
    /// It agrees with the path: merge the two.
    Fuse,
    /// It disagrees with the path's tail but starts near where the path was
    /// at this frame, before it strayed: it takes over from there.
    TakeOver(u64),
    None,
}

/// How tracks may be joined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JoinConfig {
    /// Tracks shorter than this (detections) are neither candidates nor links.
    pub min_detections: usize,
    /// The longest gap between two joined tracks, frames...
    pub max_gap: u64,

    /// How far the dancer may get during a gap: this many pixels plus `speed`
    /// per frame of it.
    pub reach: f64,
    pub speed: f64,
}

impl Default for JoinConfig {
    fn default() -> Self {
        Self {
            min_detections: 10,
            max_gap: 120,
            reach: 25.0,
            speed: 3.0,
        }
    }
}

/// Every track long enough, and every maximal chain of such tracks (each next
/// one starting after the last ended, within reach of where it was last seen;
/// the nearest in time first).
pub fn candidates(tracks: &[Track], join: &JoinConfig) -> Vec<Path> {
    let mut usable: Vec<&Track> = tracks
        .iter()
        .filter(|t| t.detections >= join.min_detections)
        .collect();
    usable.sort_by_key(|t| t.first_frame());
    let mut out: Vec<Path> = usable.iter().map(|t| Path::of(t)).collect();
    for (i, head) in usable.iter().enumerate() {
        let mut chain = Path::of(head);
        loop {
            let end = chain.end();
            let next = usable[i + 1..]
                .iter()
                .filter(|t| !chain.tracks.contains(&t.id))
                // Starting within the gap allowed after this path's end (or
                // before it), and going on past it.
                .filter(|t| t.first_frame() <= end + join.max_gap)
                .filter(|t| t.first_frame() + t.points.len() as u64 > end)
                .map(|t| (chain.link(t, join), *t))
                .filter(|(link, _)| *link != Link::None)
                .min_by_key(|(link, t)| (t.first_frame(), *link != Link::Fuse));
            match next {
                Some((Link::Fuse, t)) => chain.fuse(t),
                Some((Link::TakeOver(last), t)) => chain.take_over(last, t),
                _ => break,
            }
        }
        if chain.tracks.len() > 1 && !out.iter().any(|p| p.tracks == chain.tracks) {
            // A chain ending the same way as a longer one is that one's tail.
            let tail = out
                .iter()
                .any(|p| p.tracks.len() > chain.tracks.len() && p.tracks.ends_with(&chain.tracks));
            if !tail {
                out.push(chain);
            }
        }
    }
    out
}

/// The decision: the candidate path it is about, and its classification.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    pub path: Option<Path>,
    pub classification: Classification,
    /// Every candidate considered, for the record.
    pub candidates: Vec<Candidate>,
}

/// One candidate as it was judged.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Candidate {
    pub tracks: Vec<u32>,
    pub start: u64,
    pub frames: usize,
    pub seen: usize,
    pub pattern: Pattern,
    pub confidence: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<&'static str>,
}

/// Classifies every candidate and picks: one that forms a dance beats one that
/// does not; among those, one whose centre lies within a third of the picture
/// of `expected` (when given) beats one farther away, then the one seen in more
/// frames, then the more confident. With no dance anywhere, the verdict is the most
/// watched candidate's `none`.
pub fn decide(
    tracks: &[Track],
    join: &JoinConfig,
    config: &ClassifierConfig,
    expected: Option<([f64; 2], f64)>,
) -> Decision {
    let judged: Vec<(Path, Classification)> = candidates(tracks, join)
        .into_iter()
        .map(|p| {
            let c = classify_loop(&p.points, config);
            (p, c)
        })
        .collect();
    let near = |p: &Path| match expected {
        Some((e, within)) => {
            let seen: Vec<&TrackPoint> = p.points.iter().filter(|q| q.visible).collect();
            let n = seen.len().max(1) as f64;
            let c = [
                seen.iter().map(|q| q.x).sum::<f64>() / n,
                seen.iter().map(|q| q.y).sum::<f64>() / n,
            ];
            (c[0] - e[0]).hypot(c[1] - e[1]) <= within
        }
        None => true,
    };
    let seen = |p: &Path| p.points.iter().filter(|q| q.visible).count();
    let record: Vec<Candidate> = judged
        .iter()
        .map(|(p, c)| Candidate {
            tracks: p.tracks.clone(),
            start: p.start,
            frames: p.points.len(),
            seen: seen(p),
            pattern: c.pattern,
            confidence: c.confidence,
            reason: c.reason,
        })
        .collect();
    // A candidate covering more of what was seen is more of the dance: a piece of
    // a square can pass for a triangle, the whole square cannot.
    let best = judged.into_iter().max_by(|(pa, a), (pb, b)| {
        let key = |p: &Path, c: &Classification| (c.pattern != Pattern::None, near(p));
        key(pa, a)
            .cmp(&key(pb, b))
            .then(seen(pa).cmp(&seen(pb)))
            .then(a.confidence.total_cmp(&b.confidence))
    });
    match best {
        Some((p, c)) if c.pattern != Pattern::None => Decision {
            path: Some(p),
            classification: c,
            candidates: record,
        },
        _ => {
            let most = tracks
                .iter()
                .filter(|t| t.detections >= join.min_detections)
                .max_by_key(|t| t.detections)
                .or_else(|| tracks.iter().max_by_key(|t| t.detections));
            let path = most.map(Path::of);
            let classification = classify_loop(
                path.as_ref().map_or(&[][..], |p| p.points.as_slice()),
                config,
            );
            Decision {
                path,
                classification,
                candidates: record,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::{Blob, MultiTracker, TrackerConfig};

    fn blob(p: [f64; 2]) -> Blob {
        let (x, y) = (p[0] as usize, p[1] as usize);
        Blob {
            centroid: p,
            area: 30,
            bounds: [x - 3, y - 2, x + 3, y + 2],
        }
    }

    fn square(i: usize, n: usize) -> [f64; 2] {
        // A 120 px square lap, one corner to the next, `n` frames in all.
        let s = 4.0 * i as f64 / n as f64;
        let (side, t) = (s.floor() as usize, s.fract());
        let corners = [
            [100.0, 100.0],
            [220.0, 100.0],
            [220.0, 220.0],
            [100.0, 220.0],
            [100.0, 100.0],
        ];
        let (a, b) = (corners[side.min(3)], corners[side.min(3) + 1]);
        [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
    }

    #[test]
    fn a_dance_broken_by_a_long_occlusion_is_joined_and_recognised() {
        let config = TrackerConfig {
            max_coast: 20,
            ..TrackerConfig::default()
        };
        let mut tracker = MultiTracker::new(config);
        let n = 240;
        for i in 0..n {
            // Hidden for 50 frames halfway along the second side: longer than a
            // track coasts, so the dancer comes back as a new track.
            let hidden = (75..125).contains(&i);
            tracker.update(Some(&if hidden {
                vec![]
            } else {
                vec![blob(square(i, n))]
            }));
        }
        assert!(tracker.tracks().len() >= 2, "the occlusion split it");
        let d = decide(
            tracker.tracks(),
            &JoinConfig::default(),
            &ClassifierConfig::default(),
            None,
        );
        assert_eq!(
            d.classification.pattern,
            Pattern::Rectangle,
            "{:?}",
            d.classification
        );
        let path = d.path.unwrap();
        assert_eq!(path.tracks.len(), 2);
        assert_eq!(path.points.len(), n);
        assert_eq!(path.start, 0);
    }

    #[test]
    fn tracks_too_far_apart_are_not_joined() {
        let mut tracker = MultiTracker::new(TrackerConfig {
            max_coast: 5,
            ..TrackerConfig::default()
        });
        for i in 0..40 {
            tracker.update(Some(&[blob([50.0 + f64::from(i), 50.0])]));
        }
        for _ in 0..10 {
            tracker.update(None);
        }
        for i in 0..40 {
            tracker.update(Some(&[blob([400.0 + f64::from(i), 300.0])]));
        }
        let c = candidates(tracker.tracks(), &JoinConfig::default());
        assert_eq!(c.len(), 2);
        assert!(c.iter().all(|p| p.tracks.len() == 1));
    }
}
