//! The robust classifier: the shape of the *track* a flying drone leaves, with
//! affine-invariant tests, so rotation, viewing angles up to 60°, rounded corners,
//! jitter, pauses and partial occlusion do not fool it, and a real `none` class.
//!
//! 1. Reject what is not a dance: too few points, too small (hovering), a path that
//!    does not come back to its start (unless the tracker lost it there: an
//!    occlusion), one that is no simple loop (figure-eights), or crosses itself
//!    (low solidity).
//! 2. Close the observed points into a polygon (straight across occlusions),
//!    resample it by arc length and smooth it.
//! 3. Compare its convex hull with the largest triangle and quadrilateral inscribed
//!    in it (area ratios are affine-invariant: a triangle scores 1 and 0.5, a
//!    parallelogram 0.5 and 1, an ellipse 0.41 and 0.64), and fit a conic to the
//!    observed points only (a circle seen at an angle is still an ellipse).

use std::f64::consts::{PI, TAU};

use crate::Pattern;

/// One tracked position (pixels); `visible` is false where the tracker coasted.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TrackPoint {
    pub x: f64,
    pub y: f64,
    pub visible: bool,
    /// How big the object looked here (its blob's larger side, pixels); 0 where
    /// unseen or not measured.
    pub span: f64,
}

impl TrackPoint {
    pub fn seen(x: f64, y: f64) -> Self {
        Self {
            x,
            y,
            visible: true,
            span: 0.0,
        }
    }

    /// Where the object is believed to be in a frame that did not show it.
    pub fn unseen(x: f64, y: f64) -> Self {
        Self {
            visible: false,
            ..Self::seen(x, y)
        }
    }
}

/// The features the decision used.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Features {
    /// Visible points.
    pub points: usize,
    /// Bounding-box diagonal of the visible points, pixels.
    pub size: f64,
    /// How big the object itself looked: the median [`TrackPoint::span`] of the
    /// visible points that have one, pixels (0 if none has).
    pub body: f64,
    /// Distance from the last visible point to the first, over the perimeter.
    pub closure_gap: f64,
    /// The loop closed only across its unseen end: its gap is wider than a path
    /// watched to its end may leave, and allowed because the tracker coasted
    /// there. A recording is judged by it; a live follower, with frames still
    /// to come, waits for the loop to close in sight.
    pub closed_unseen: bool,
    /// How far the closed path winds around its centroid, degrees.
    pub winding: f64,
    /// Path area over hull area.
    pub solidity: f64,
    /// Largest inscribed triangle area over hull area.
    pub triangularity: f64,
    /// Largest inscribed quadrilateral area over hull area.
    pub quadrilaterality: f64,
    /// How far the path strays from that triangle's and quadrilateral's edges
    /// (90th percentile, over the square root of their area).
    pub triangle_residual: f64,
    pub quad_residual: f64,
    /// The least share of a triangle that the inscribed quadrilateral leaves
    /// out, over the triangles made by extending two of its sides past the side
    /// between them (1 where no two such sides meet beyond it: a
    /// parallelogram's never do, a trapezoid's far away).
    pub corner_cut: f64,
    /// [`Features::corner_cut`] over only the sides mostly unseen (seen beside
    /// for at most [`ClassifierConfig::max_hidden_side_seen`] of their length;
    /// 1 where none cuts). A pillar hiding a triangle's corner leaves a chord
    /// the path was never seen on; a trapezoid's short side, a rectangle seen
    /// askew, was seen.
    pub hidden_corner_cut: f64,
    /// 90th percentile of the conic fit's normalised distance.
    pub ellipse_residual: f64,
    /// The axis-aligned Extent of the hull (the paper's feature, for reference).
    pub extent: f64,
    /// Fraction of the track the tracker coasted.
    pub occluded: f64,
    /// Share of the path's length walked in short steps between frames where it
    /// was seen: a dancer moves continuously, a track pieced together from
    /// jumps between scattered blobs does not.
    pub continuity: f64,
    /// The path's spread across its main axis over its spread along it (1 for a
    /// circle, 0 for a line).
    pub thickness: f64,
}

/// A decision and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Classification {
    pub pattern: Pattern,
    /// The probability that the decision is right, from [`Classification::margin`]
    /// (see [`calibrated`]).
    pub confidence: f64,
    /// 0..1: how far inside its class's thresholds the decisive feature was (a
    /// shape), or how far past its threshold the rejecting one (`none`).
    pub margin: f64,
    pub features: Features,
    /// For `none`: which test rejected it.
    pub reason: Option<&'static str>,
}

/// Tunables; the defaults are those the stress tests were run with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifierConfig {
    pub min_points: usize,
    /// A path coasted for more than this share of its frames was not seen enough
    /// to be a dance: straight lines drawn across gaps make easy polygons.
    pub max_occluded: f64,
    /// The least [`Features::continuity`] of a dance.
    pub min_continuity: f64,
    /// A path smaller than this (bounding-box diagonal, pixels) is hovering.
    pub min_size: f64,
    /// ...and so is one smaller than this many times [`Features::body`]: a dance
    /// spans several lengths of the drone flying it, whatever its distance, while
    /// a drone holding its spot (or flying onto it and settling) wobbles within
    /// about one.
    pub min_body_lengths: f64,
    /// The largest closure gap (over the perimeter) of a path seen to its end...
    pub max_closure_gap: f64,
    /// ...and of one whose end the tracker coasted through (an occlusion).
    pub max_occluded_closure_gap: f64,
    pub min_winding: f64,
    pub max_winding: f64,
    pub min_solidity: f64,
    pub triangle: f64,
    pub quadrilateral: f64,
    pub circle_residual: f64,
    /// The largest [`Features::quad_residual`] of a rectangle: its sides are straight.
    pub edge_residual: f64,
    /// The largest [`Features::triangle_residual`] of a triangle (looser: its
    /// inscribed triangle cuts its rounded corners deeper).
    pub triangle_edge_residual: f64,
    /// A straight-sided quadrilateral at least this triangular is a triangle
    /// with a corner cut off, not a rectangle...
    pub blunted_triangle: f64,
    /// ...if its [`Features::corner_cut`] is at most this.
    pub max_corner_cut: f64,
    /// A straight-sided quadrilateral at least this triangular is a triangle
    /// with a corner hidden...
    pub hidden_corner_triangle: f64,
    /// ...if a side seen for at most this share of its length...
    pub max_hidden_side_seen: f64,
    /// ...cuts at most this much off (its [`Features::hidden_corner_cut`]).
    pub max_hidden_corner_cut: f64,
    /// A stretch cut out of a longer track must span this many body lengths,
    /// the body measured over the whole track (see [`classify_loop`]).
    pub min_stretch_body_lengths: f64,
    /// The least [`Features::thickness`] of a dance.
    pub min_thickness: f64,
}

impl ClassifierConfig {
    /// The standard for a second guess (a loop cut out of a longer path, or two
    /// paths spliced): a clean loop only, since a line flown there and back, or
    /// two paths joined, can close too, but thin and self-crossing.
    pub fn strict(&self) -> Self {
        Self {
            min_solidity: self.min_solidity.max(0.7),
            ..*self
        }
    }
}

impl Default for ClassifierConfig {
    fn default() -> Self {
        Self {
            min_points: 20,
            max_occluded: 0.5,
            min_continuity: 0.6,
            min_size: 30.0,
            // True dances span 3.4 body lengths and more on the development
            // seeds (field and real-like); a forager settling onto its spot
            // wobbles in loops of about one (the demo's false triangle: 0.6).
            min_body_lengths: 1.5,
            max_closure_gap: 0.1,
            max_occluded_closure_gap: 0.35,
            min_winding: 270.0,
            max_winding: 450.0,
            min_solidity: 0.6,
            triangle: 0.75,
            quadrilateral: 0.8,
            circle_residual: 0.15,
            edge_residual: 0.12,
            triangle_edge_residual: 0.17,
            blunted_triangle: 0.65,
            // Development seeds (field 1 to 3, real-like 1 and 2): straight-
            // sided triangles leave out 0.24 at most; no straight-sided
            // rectangle there reaches 0.65 triangular, and the live one that
            // did (stretched by the flight onto its first corner) left out
            // 0.38 in a replay.
            max_corner_cut: 0.3,
            // Not fitted to any seed (no development sequence has a triangle
            // with a hidden corner read otherwise; synthetic ones are in
            // `a_triangle_seen_askew_with_a_corner_hidden_is_a_triangle`). 0.6
            // is where a shape starts to count as triangular at all: the 78
            // rectangles read as such on field development seeds 1 and 2 (16
            // and 32 a class, views to 55°) reach 0.60 at most. Half a side
            // unseen is mostly hidden: those rectangles' most cut sides were
            // seen for 0.69 of their length and more. A chord may cut half of
            // the triangle away before `max_occluded` rejects the path.
            hidden_corner_triangle: 0.6,
            max_hidden_side_seen: 0.5,
            max_hidden_corner_cut: 0.5,
            // A settling forager, half absorbed by the background model, shows
            // blobs a sixth of its size: its own stretch's median would let a
            // wobble pass as many body lengths.
            min_stretch_body_lengths: 2.5,
            min_thickness: 0.2,
        }
    }
}

const RESAMPLED: usize = 256;

/// The longest stretch of the track that closes on itself: the dance inside a
/// recording that also shows the dancer arriving and leaving. Returns the index
/// range into `track`, if a loop at least `min_share` of the visible path long
/// closes within 5 % of its own length.
pub fn longest_loop(
    track: &[TrackPoint],
    min_share: f64,
) -> Option<std::ops::RangeInclusive<usize>> {
    // Every third visible point keeps the search quadratic but small.
    let seen: Vec<usize> = track
        .iter()
        .enumerate()
        .filter(|(_, p)| p.visible)
        .map(|(i, _)| i)
        .step_by(3)
        .collect();
    if seen.len() < 8 {
        return None;
    }
    let at = |k: usize| [track[seen[k]].x, track[seen[k]].y];
    let mut length = vec![0.0; seen.len()];
    for k in 1..seen.len() {
        length[k] = length[k - 1] + dist(at(k - 1), at(k));
    }
    let total = length[seen.len() - 1];
    let mut best: Option<(f64, usize, usize)> = None;
    for a in 0..seen.len() {
        for b in (a + 1..seen.len()).rev() {
            let span = length[b] - length[a];
            if span < min_share * total || best.is_some_and(|(l, ..)| span <= l) {
                break;
            }
            if dist(at(a), at(b)) <= 0.05 * span {
                best = Some((span, a, b));
                break;
            }
        }
    }
    best.map(|(_, a, b)| seen[a]..=seen[b])
}

/// The loop that closes at the track's last point and began latest: what a
/// follower watching live has just seen the dancer complete. Returns the index
/// range into `track`, if a loop at least `min_share` of the visible path long
/// closes there within 5 % of its own length. Where [`longest_loop`] takes
/// the longest stretch that closes, this takes the shortest one ending now,
/// which leaves out a loop the dancer flew arriving at its first vertex (that
/// the longest stretch may start inside, and cross).
pub fn latest_loop_to_end(
    track: &[TrackPoint],
    min_share: f64,
) -> Option<std::ops::RangeInclusive<usize>> {
    let seen: Vec<usize> = (0..track.len()).filter(|&i| track[i].visible).collect();
    let last = *seen.last()?;
    let end = [track[last].x, track[last].y];
    // The path's length from each seen point to the end.
    let mut to_end = vec![0.0; seen.len()];
    for k in (0..seen.len().saturating_sub(1)).rev() {
        let (a, b) = (&track[seen[k]], &track[seen[k + 1]]);
        to_end[k] = to_end[k + 1] + dist([a.x, a.y], [b.x, b.y]);
    }
    let total = to_end.first().copied().unwrap_or(0.0);
    (0..seen.len())
        .rev()
        .skip_while(|&k| to_end[k] < min_share * total)
        .find(|&k| {
            let p = &track[seen[k]];
            dist([p.x, p.y], end) <= 0.05 * to_end[k]
        })
        .map(|k| seen[k]..=last)
}

/// [`classify`] the whole track, or, if that finds no shape (or one closed
/// only across its unseen end), a stretch of it: the track without the
/// take-off and landing it shares at both ends, the longest closed loop inside
/// it (see [`longest_loop`]), the loop that just closed at its end (see
/// [`latest_loop_to_end`]), or what follows one of its last pauses. A shape
/// closed in sight is preferred to one closed unseen.
pub fn classify_loop(track: &[TrackPoint], config: &ClassifierConfig) -> Classification {
    let whole = classify(track, config);
    if whole.pattern != Pattern::None && !whole.features.closed_unseen {
        return whole;
    }
    let body = body_of(track);
    // Second chances, held to a higher standard: a stretch must close cleanly,
    // and span more of the object's lengths, measured over the whole track
    // (a dancer settles on its first vertex before it dances and holds its
    // last before it leaves: the approach before, overshoot and all, and the
    // landing after are no part of the dance).
    let loops = longest_loop(track, 0.4)
        .into_iter()
        // Most of the path: one lobe of a figure-eight (a decoy) also closes
        // at its end, in half of it.
        .chain(latest_loop_to_end(track, 0.6));
    let pauses = pauses(track, body, 8);
    let after_pauses = pauses.iter().flat_map(|&(_, end)| {
        let later_pauses = pauses
            .iter()
            .filter(move |&&(start, _)| start > end)
            .map(move |&(start, _)| end..=start);
        let to_the_end = (end + 20 <= track.len()).then(|| end..=track.len() - 1);
        to_the_end.into_iter().chain(later_pauses)
    });
    let stretch = ClassifierConfig {
        min_body_lengths: config.min_body_lengths.max(config.min_stretch_body_lengths),
        ..config.strict()
    };
    // The first shape closed only unseen, should no stretch close in sight.
    let mut unseen_close = (whole.pattern != Pattern::None).then(|| whole.clone());
    for range in without_shared_tails(track, body)
        .into_iter()
        .chain(loops)
        .chain(after_pauses)
        .filter(|r| (r.end() + 1).saturating_sub(*r.start()) < track.len())
    {
        let inner = classify_sized(&track[range], &stretch, body);
        if inner.pattern == Pattern::None {
            continue;
        }
        if !inner.features.closed_unseen {
            return inner;
        }
        unseen_close.get_or_insert(inner);
    }
    unseen_close.unwrap_or(whole)
}

/// How many times the path turns a full loop's worth one way and then the
/// other: the legs of at least [`LOOP_TURN`] its heading's running total swings
/// through, each the other way from the one before. A shape flown once is one
/// leg, with a settling loop at each end three at most; a figure-eight's lobes
/// (a waggle dance's return loops, left and right in turn) are one leg each.
/// The heading is taken along the path smoothed over [`TURN_SMOOTHING`] frames
/// and resampled every half of the object's size (3 px at least), so neither a
/// tracker's jitter nor a hovering wobble turns it.
pub fn turning_legs(track: &[TrackPoint]) -> usize {
    let body = body_of(track);
    let seen: Vec<[f64; 2]> = track
        .iter()
        .filter(|p| p.visible)
        .map(|p| [p.x, p.y])
        .collect();
    let path = resample_open(&smoothed_open(&seen, TURN_SMOOTHING), (body / 2.0).max(3.0));
    let mut total = 0.0;
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    // The current leg's way (+1, -1; 0 before the first) and its extreme.
    let (mut way, mut extreme, mut legs) = (0.0, 0.0, 0);
    for w in path.windows(3) {
        let heading = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
        let d = heading(w[1], w[2]) - heading(w[0], w[1]);
        total += (d + PI).rem_euclid(TAU) - PI;
        if way == 0.0 {
            (lo, hi) = (lo.min(total), hi.max(total));
            if total - lo >= LOOP_TURN || hi - total >= LOOP_TURN {
                (way, extreme, legs) = ((total - lo - (hi - total)).signum(), total, 1);
            }
        } else if (total - extreme) * way > 0.0 {
            extreme = total;
        } else if (extreme - total) * way >= LOOP_TURN {
            (way, extreme, legs) = (-way, total, legs + 1);
        }
    }
    legs
}

/// What counts as a loop's turn: three quarters of one (a loop seen through
/// a pillar, or cut where the tracker coasted, turns less than a full one).
const LOOP_TURN: f64 = 1.5 * PI;

/// Seen points (standard deviation; about as many frames) a path is smoothed
/// over before its turning is measured.
const TURN_SMOOTHING: f64 = 3.0;

/// Gaussian smoothing of an open path, `sigma` points, the ends held.
pub(crate) fn smoothed_open(points: &[[f64; 2]], sigma: f64) -> Vec<[f64; 2]> {
    let last = points.len() as i64 - 1;
    gaussian(points, sigma, |k| k.clamp(0, last) as usize)
}

/// Gaussian smoothing, `sigma` points; `at` maps an index past either end
/// into the path.
fn gaussian(points: &[[f64; 2]], sigma: f64, at: impl Fn(i64) -> usize) -> Vec<[f64; 2]> {
    let radius = (3.0 * sigma).ceil() as i64;
    let weights: Vec<f64> = (-radius..=radius)
        .map(|k| (-(k as f64).powi(2) / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    (0..points.len() as i64)
        .map(|i| {
            let mut acc = [0.0; 2];
            for (k, w) in (-radius..=radius).zip(&weights) {
                let p = points[at(i + k)];
                acc[0] += w * p[0];
                acc[1] += w * p[1];
            }
            [acc[0] / total, acc[1] / total]
        })
        .collect()
}

/// Points every `step` pixels along an open path (its first among them).
fn resample_open(points: &[[f64; 2]], step: f64) -> Vec<[f64; 2]> {
    let Some(&first) = points.first() else {
        return Vec::new();
    };
    let mut out = vec![first];
    let mut last = first;
    for &p in &points[1..] {
        // Walk from the last point kept towards p, a step at a time.
        while dist(last, p) >= step {
            let t = step / dist(last, p);
            last = [
                last[0] + (p[0] - last[0]) * t,
                last[1] + (p[1] - last[1]) * t,
            ];
            out.push(last);
        }
    }
    out
}

/// How big the object looked over the track: the median
/// [`TrackPoint::span`] of its visible points that have one (0 if none has).
pub(crate) fn body_of(track: &[TrackPoint]) -> f64 {
    median(
        track
            .iter()
            .filter(|p| p.visible && p.span > 0.0)
            .map(|p| p.span),
    )
}

/// The track without the path its two ends share: a drone that takes off and
/// lands on one spot draws the same line up and down, which closes any shape
/// flown in between into a loop with a tail. Walks in from both ends while
/// they stay within half a body length of each other; returns what lies
/// between, if the ends ran together for more than 1.5 body lengths.
fn without_shared_tails(
    track: &[TrackPoint],
    body: f64,
) -> Option<std::ops::RangeInclusive<usize>> {
    let seen: Vec<usize> = (0..track.len()).filter(|&i| track[i].visible).collect();
    let at = |k: usize| [track[seen[k]].x, track[seen[k]].y];
    let near = (body / 2.0).max(5.0);
    let (mut a, mut b) = (0, seen.len().checked_sub(1)?);
    if dist(at(a), at(b)) > near {
        return None;
    }
    // How far each end has walked in.
    let (mut from_start, mut from_end) = (0.0, 0.0);
    while a + 1 < b {
        let (step_a, step_b) = (dist(at(a + 1), at(b)), dist(at(a), at(b - 1)));
        if step_a.min(step_b) > near {
            break;
        }
        if step_a <= step_b {
            from_start += dist(at(a), at(a + 1));
            a += 1;
        } else {
            from_end += dist(at(b), at(b - 1));
            b -= 1;
        }
    }
    let shared = f64::min(from_start, from_end);
    (shared > 1.5 * body && b > a).then(|| seen[a]..=seen[b])
}

/// The last `most` pauses of the track, latest first, as (first, last) frame:
/// runs lasting at least [`PAUSE_FRAMES`] frames whose visible points all stay
/// within a third of the object's size, `body` (or 5 px), of the run's first.
fn pauses(track: &[TrackPoint], body: f64, most: usize) -> Vec<(usize, usize)> {
    let radius = (body / 3.0).max(5.0);
    let mut runs = Vec::new();
    // The run so far: where it began, its first point, its last visible frame.
    let mut run: Option<(usize, [f64; 2], usize)> = None;
    let mut close = |run: Option<(usize, [f64; 2], usize)>| {
        if let Some((from, _, to)) = run
            && to + 1 - from >= PAUSE_FRAMES
        {
            runs.push((from, to));
        }
    };
    for (i, p) in track.iter().enumerate().filter(|(_, p)| p.visible) {
        match &mut run {
            Some((_, anchor, last)) if dist(*anchor, [p.x, p.y]) <= radius => *last = i,
            _ => {
                close(run);
                run = Some((i, [p.x, p.y], i));
            }
        }
    }
    close(run);
    runs.reverse();
    runs.truncate(most);
    runs
}

/// A pause: this many frames still (0.67 s at the drone's 30 fps; the forager
/// settles on its first vertex for a second).
const PAUSE_FRAMES: usize = 20;

/// Classifies a track.
pub fn classify(track: &[TrackPoint], config: &ClassifierConfig) -> Classification {
    classify_sized(track, config, body_of(track))
}

/// [`classify`], the object's size (see [`Features::body`]) given.
fn classify_sized(track: &[TrackPoint], config: &ClassifierConfig, body: f64) -> Classification {
    let visible: Vec<[f64; 2]> = track
        .iter()
        .filter(|p| p.visible)
        .map(|p| [p.x, p.y])
        .collect();
    let mut f = Features {
        points: visible.len(),
        occluded: 1.0 - visible.len() as f64 / track.len().max(1) as f64,
        ..Features::default()
    };
    // How far past its threshold the rejecting feature was, 0 (just) to 1 (far).
    let beyond = |v: f64, limit: f64, far: f64| ((v - limit) / (far - limit)).clamp(0.0, 1.0);
    let none = |f: Features, reason, margin: f64| Classification {
        pattern: Pattern::None,
        confidence: calibrated(Pattern::None, margin),
        margin,
        features: f,
        reason: Some(reason),
    };
    if visible.len() < config.min_points {
        let margin = beyond(-(visible.len() as f64), -(config.min_points as f64), 0.0);
        return none(f, "too few points", margin);
    }
    if f.occluded > config.max_occluded {
        return none(
            f,
            "mostly unseen",
            beyond(f.occluded, config.max_occluded, 1.0),
        );
    }
    f.continuity = continuity(track);
    if f.continuity < config.min_continuity {
        let margin = beyond(-f.continuity, -config.min_continuity, 0.0);
        return none(f, "not a continuous path", margin);
    }
    let (lo, hi) = bounds(&visible);
    f.size = (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
    f.body = body;
    let min_size = config.min_size.max(config.min_body_lengths * f.body);
    if f.size < min_size {
        return none(f, "too small: hovering", beyond(-f.size, -min_size, 0.0));
    }
    let path_length: f64 = visible.windows(2).map(|w| dist(w[0], w[1])).sum();
    let gap = dist(visible[visible.len() - 1], visible[0]);
    f.closure_gap = gap / (path_length + gap);
    // A loop whose end went unseen (the tracker coasted there) may leave a gap; a
    // path watched to its end must come back to where it started.
    let coasted_at_ends = track.iter().rev().take_while(|p| !p.visible).count()
        + track.iter().take_while(|p| !p.visible).count();
    let max_gap = if coasted_at_ends > 3 {
        config.max_occluded_closure_gap
    } else {
        config.max_closure_gap
    };
    if f.closure_gap > max_gap {
        return none(
            f,
            "not closed",
            beyond(f.closure_gap, max_gap, 3.0 * max_gap),
        );
    }
    f.closed_unseen = f.closure_gap > config.max_closure_gap;
    let smooth = smoothed(&resample(&visible, RESAMPLED), 0.012 * RESAMPLED as f64);
    f.winding = winding(&smooth).to_degrees();
    if f.winding.abs() < config.min_winding || f.winding.abs() > config.max_winding {
        let off = (config.min_winding - f.winding.abs()).max(f.winding.abs() - config.max_winding);
        return none(f, "not a simple loop", beyond(off, 0.0, 180.0));
    }
    let hull = convex_hull(&smooth);
    let hull_area = polygon_area(&hull).abs();
    if hull_area <= 0.0 {
        return none(f, "degenerate", 1.0);
    }
    f.thickness = thickness(&smooth);
    if f.thickness < config.min_thickness {
        // A sliver: out along a line and back along another (two drones
        // crossing, joined where they met), not a shape seen even at 60°.
        let margin = beyond(-f.thickness, -config.min_thickness, 0.0);
        return none(f, "too thin", margin);
    }
    f.solidity = polygon_area(&smooth).abs() / hull_area;
    let (hlo, hhi) = bounds(&hull);
    f.extent = hull_area / ((hhi[0] - hlo[0]) * (hhi[1] - hlo[1])).max(1e-9);
    if f.solidity < config.min_solidity {
        let margin = beyond(-f.solidity, -config.min_solidity, 0.0);
        return none(f, "crosses itself", margin);
    }
    let sparse = thin(&hull, 96);
    let (tri_area, tri) = max_inscribed_triangle(&sparse);
    let (quad_area, quad) = max_inscribed_quad(&sparse);
    f.triangularity = tri_area / hull_area;
    f.quadrilaterality = quad_area / hull_area;
    f.triangle_residual = edge_residual(&smooth, &tri, tri_area);
    f.quad_residual = edge_residual(&smooth, &quad, quad_area);
    let cuts = corner_cuts(&quad);
    f.corner_cut = least_cut(&cuts);
    // Within a quarter body length of the side, or 4 % of the path's size (the
    // side joins smoothed hull points, a few pixels inside sharp corners), so
    // that the sides meeting it at its ends do not count along it.
    let near = (0.25 * f.body).max(0.04 * f.size).max(3.0);
    let hidden: Vec<_> = cuts
        .into_iter()
        .filter(|(_, side)| seen_along(&visible, *side, near) <= config.max_hidden_side_seen)
        .collect();
    f.hidden_corner_cut = least_cut(&hidden);
    // Fit the conic to what was seen, not to chords drawn across occlusions.
    f.ellipse_residual = ellipse_residual(&smoothed(&resample(&visible, RESAMPLED), 2.0));
    let scaled = |v: f64, lo: f64, hi: f64| ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
    // Ellipses score 0.41 and 0.64 on the inscribed-polygon ratios, so those two
    // tests come first; a rounded rectangle that passes neither can still be told
    // from an ellipse by how badly a conic fits it.
    // A rounded triangle loses some triangularity, but its inscribed triangle stays
    // close to its inscribed quadrilateral (a rectangle's is half of it).
    let triangle_like = (f.triangularity >= config.triangle
        || (f.triangularity >= 0.6 && f.triangularity / f.quadrilaterality.max(1e-9) >= 0.75))
        && f.triangle_residual <= config.triangle_edge_residual;
    let (pattern, margin) = if triangle_like {
        (Pattern::Triangle, scaled(f.triangularity, 0.6, 1.0))
    } else if f.quadrilaterality >= config.quadrilateral && f.quad_residual <= config.edge_residual
    {
        // Straight sides. A rectangle seen up to 60° off-axis keeps its
        // triangularity under about 0.6 (a trapezoid's is its long side's share
        // of the two parallel ones); a triangle with a corner cut off (by a
        // pillar, or rounding) is a quadrilateral with a far higher one.
        // A triangle whose corner went unseen (behind a pillar) is closed across
        // the gap by a chord: a quadrilateral too, cut deeper, along a side
        // mostly not seen.
        let flown_blunt =
            f.triangularity >= config.blunted_triangle && f.corner_cut <= config.max_corner_cut;
        let hidden_corner = f.triangularity >= config.hidden_corner_triangle
            && f.hidden_corner_cut <= config.max_hidden_corner_cut;
        if flown_blunt || hidden_corner {
            (Pattern::Triangle, scaled(f.triangularity, 0.6, 1.0))
        } else {
            (
                Pattern::Rectangle,
                scaled(f.quadrilaterality, config.quadrilateral, 1.0),
            )
        }
    } else if f.ellipse_residual <= config.circle_residual {
        (
            Pattern::Circle,
            1.0 - scaled(f.ellipse_residual, 0.0, config.circle_residual),
        )
    } else {
        // A simple closed loop that is no shape: rejected only by how badly a
        // conic fits it, the least certain of the rejections.
        let margin = beyond(
            f.ellipse_residual,
            config.circle_residual,
            3.0 * config.circle_residual,
        );
        return none(f, "no shape fits", margin);
    };
    Classification {
        pattern,
        confidence: calibrated(pattern, margin),
        margin,
        features: f,
        reason: None,
    }
}

/// The median, 0 of nothing.
fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// See [`Features::thickness`]: the square root of the ratio of the points'
/// covariance eigenvalues.
fn thickness(points: &[[f64; 2]]) -> f64 {
    let n = points.len().max(1) as f64;
    let c = points
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let (mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        xx += dx * dx;
        xy += dx * dy;
        yy += dy * dy;
    }
    let mean = (xx + yy) / 2.0;
    let spread = (((xx - yy) / 2.0).powi(2) + xy * xy).sqrt();
    let (major, minor) = (mean + spread, (mean - spread).max(0.0));
    if major <= 0.0 {
        return 0.0;
    }
    (minor / major).sqrt()
}

/// The probability that a decision with this [`Classification::margin`] is
/// right: a logistic curve per kind of decision (a shape, or `none`), fitted to
/// the development seeds' verdicts (`mrocs eval --split dev`, the field and
/// real-like conditions; docs/vision.md, "Confidence"). The test seeds report
/// how well it holds.
pub fn calibrated(pattern: Pattern, margin: f64) -> f64 {
    let (bias, slope) = if pattern == Pattern::None {
        NONE_CALIBRATION
    } else {
        SHAPE_CALIBRATION
    };
    1.0 / (1.0 + (-(bias + slope * margin.clamp(0.0, 1.0))).exp())
}

// `python3 bench/python/fit_calibration.py` on the dev trials of 2026-12-15 (field
// seeds 1 and 2, the independent renderer's seed 11, real-like seeds 1 and 99,
// simulation-like seed 1): 209 shape verdicts, none wrong; 79 `none`, 7 wrong.
const SHAPE_CALIBRATION: (f64, f64) = (3.33, 2.09);
const NONE_CALIBRATION: (f64, f64) = (0.63, 2.61);

/// See [`Features::continuity`]: steps between consecutive seen points count as
/// continuous when they are at most three times the typical step per frame
/// (and 12 px) long, for the frames between them.
fn continuity(track: &[TrackPoint]) -> f64 {
    let seen: Vec<(usize, [f64; 2])> = track
        .iter()
        .enumerate()
        .filter(|(_, p)| p.visible)
        .map(|(i, p)| (i, [p.x, p.y]))
        .collect();
    let steps: Vec<(f64, f64)> = seen
        .windows(2)
        .map(|w| {
            let frames = (w[1].0 - w[0].0) as f64;
            (dist(w[0].1, w[1].1), frames)
        })
        .collect();
    let total: f64 = steps.iter().map(|s| s.0).sum();
    if total <= 0.0 {
        return 0.0;
    }
    let mut per_frame: Vec<f64> = steps.iter().filter(|s| s.1 == 1.0).map(|s| s.0).collect();
    if per_frame.is_empty() {
        return 0.0;
    }
    per_frame.sort_by(f64::total_cmp);
    let typical = per_frame[per_frame.len() / 2];
    let limit = (3.0 * typical).max(12.0);
    steps
        .iter()
        .filter(|(d, frames)| *d <= limit * frames.min(3.0))
        .map(|s| s.0)
        .sum::<f64>()
        / total
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn bounds(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

/// `n` points evenly spaced along the closed polygon through `points`.
fn resample(points: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    crate::synth::along(points, n)
}

/// Circular Gaussian smoothing with standard deviation `sigma` samples.
fn smoothed(points: &[[f64; 2]], sigma: f64) -> Vec<[f64; 2]> {
    let n = points.len() as i64;
    gaussian(points, sigma, |k| k.rem_euclid(n) as usize)
}

/// How far a closed polygon winds around its centroid, radians: ±2π for a simple
/// loop, about 0 for a figure-eight. Unlike summed turning angles, spikes and
/// reversals from tracking noise do not add spurious turns.
fn winding(points: &[[f64; 2]]) -> f64 {
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let angle = |p: [f64; 2]| (p[1] - c[1]).atan2(p[0] - c[0]);
    (0..points.len())
        .map(|i| {
            let d = angle(points[(i + 1) % points.len()]) - angle(points[i]);
            // The step between consecutive points is small: unwrap it.
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        })
        .sum()
}

/// Shoelace area (signed).
fn polygon_area(points: &[[f64; 2]]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum::<f64>()
        / 2.0
}

/// Andrew's monotone chain, counter-clockwise.
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(p.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// At most `n` of the hull's vertices, evenly by index (a dense hull of a smooth
/// curve loses almost no area).
fn thin(hull: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    if hull.len() <= n {
        return hull.to_vec();
    }
    (0..n).map(|i| hull[i * hull.len() / n]).collect()
}

fn triangle_area(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs() / 2.0
}

/// The largest triangle on the convex polygon's vertices: (area, vertices).
fn max_inscribed_triangle(hull: &[[f64; 2]]) -> (f64, Vec<[f64; 2]>) {
    let n = hull.len();
    let mut best = (0.0, Vec::new());
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let area = triangle_area(hull[i], hull[j], hull[k]);
                if area > best.0 {
                    best = (area, vec![hull[i], hull[j], hull[k]]);
                }
            }
        }
    }
    best
}

/// The largest quadrilateral on the convex polygon's vertices (for each diagonal,
/// the farthest vertex on either side): (area, vertices in order).
fn max_inscribed_quad(hull: &[[f64; 2]]) -> (f64, Vec<[f64; 2]>) {
    let n = hull.len();
    let mut best = (0.0, Vec::new());
    let farthest = |i: usize, k: usize, js: &mut dyn Iterator<Item = usize>| {
        js.map(|j| (triangle_area(hull[i], hull[j % n], hull[k]), j % n))
            .fold((0.0, i), |a, b| if b.0 > a.0 { b } else { a })
    };
    for i in 0..n {
        for k in i + 2..n {
            let (left, j1) = farthest(i, k, &mut (i + 1..k));
            let (right, j2) = farthest(i, k, &mut (k + 1..n + i));
            if left + right > best.0 {
                best = (left + right, vec![hull[i], hull[j1], hull[k], hull[j2]]);
            }
        }
    }
    best
}

/// See [`Features::corner_cut`]; `quad` in order around it.
#[cfg(test)]
fn corner_cut(quad: &[[f64; 2]]) -> f64 {
    least_cut(&corner_cuts(quad))
}

/// The least of [`corner_cuts`]' shares, 1 where there are none.
fn least_cut(cuts: &[(f64, [[f64; 2]; 2])]) -> f64 {
    cuts.iter().map(|c| c.0).fold(1.0, f64::min)
}

/// For each side of `quad` whose two neighbours, carried on past it, meet:
/// the share of that triangle the quadrilateral leaves out, and the side.
fn corner_cuts(quad: &[[f64; 2]]) -> Vec<(f64, [[f64; 2]; 2])> {
    if quad.len() != 4 {
        return Vec::new();
    }
    let area = polygon_area(quad).abs();
    let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
    let sub = |a: [f64; 2], b: [f64; 2]| [a[0] - b[0], a[1] - b[1]];
    (0..4)
        .filter_map(|i| {
            // The side cut: b to c; extend a->b past b and d->c past c.
            let [a, b, c, d] = [0, 1, 2, 3].map(|k| quad[(i + k) % 4]);
            let (u, v) = (sub(b, a), sub(c, d));
            let denominator = cross(u, v);
            if denominator.abs() < 1e-12 {
                return None;
            }
            // b + s u = c + t v, both beyond the cut side (s, t > 0).
            let w = sub(c, b);
            let (s, t) = (cross(w, v) / denominator, cross(w, u) / denominator);
            if s <= 0.0 || t <= 0.0 {
                return None;
            }
            let apex = [b[0] + s * u[0], b[1] + s * u[1]];
            let left_out = triangle_area(b, apex, c);
            Some((left_out / (area + left_out), [b, c]))
        })
        .collect()
}

/// The share of `side`'s length, in 16 equal stretches, that has a point of
/// `path` within `near` of it.
fn seen_along(path: &[[f64; 2]], [b, c]: [[f64; 2]; 2], near: f64) -> f64 {
    const STRETCHES: usize = 16;
    let (dx, dy) = (c[0] - b[0], c[1] - b[1]);
    let length2 = dx * dx + dy * dy;
    if length2 <= 0.0 {
        return 1.0;
    }
    let length = length2.sqrt();
    let mut seen = [false; STRETCHES];
    for p in path {
        let t = ((p[0] - b[0]) * dx + (p[1] - b[1]) * dy) / length2;
        if !(0.0..=1.0).contains(&t) {
            continue;
        }
        let off = ((p[0] - b[0]) * dy - (p[1] - b[1]) * dx).abs() / length;
        if off <= near {
            seen[((t * STRETCHES as f64) as usize).min(STRETCHES - 1)] = true;
        }
    }
    seen.iter().filter(|&&s| s).count() as f64 / STRETCHES as f64
}

/// How far the path strays from a polygon's edges: the 90th percentile of each
/// point's distance to the nearest edge, over the square root of the polygon's
/// area. Straight-sided flights stay near their polygon; a wandering loop whose
/// hull happens to be polygon-like does not.
fn edge_residual(path: &[[f64; 2]], polygon: &[[f64; 2]], area: f64) -> f64 {
    if polygon.len() < 3 || area <= 0.0 {
        return f64::INFINITY;
    }
    let to_segment = |p: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = (dx * dx + dy * dy).max(1e-12);
        let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
        dist(p, [a[0] + t * dx, a[1] + t * dy])
    };
    let mut d: Vec<f64> = path
        .iter()
        .map(|&p| {
            (0..polygon.len())
                .map(|i| to_segment(p, polygon[i], polygon[(i + 1) % polygon.len()]))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    d.sort_by(f64::total_cmp);
    d[(d.len() - 1) * 9 / 10] / area.sqrt()
}

/// Fits a conic `A x² + B xy + C y² + D x + E y + F = 0` (with `A + C = 1`) by least
/// squares and returns the 90th percentile of the points' Sampson distances over
/// the fitted ellipse's mean radius; infinity if the best conic is not an ellipse.
fn ellipse_residual(points: &[[f64; 2]]) -> f64 {
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let scale = (points
        .iter()
        .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
        .max(1e-9);
    let q: Vec<[f64; 2]> = points
        .iter()
        .map(|p| [(p[0] - c[0]) / scale, (p[1] - c[1]) / scale])
        .collect();
    // Unknowns [A, B, D, E, F]; C = 1 − A:  A(x² − y²) + Bxy + Dx + Ey + F = −y².
    let rows = q
        .iter()
        .map(|&[x, y]| ([x * x - y * y, x * y, x, y, 1.0], [-(y * y)]));
    let Some([[a, b, d, e, f]]) = crate::linear::least_squares(rows) else {
        return f64::INFINITY;
    };
    let cc = 1.0 - a;
    if b * b - 4.0 * a * cc >= 0.0 {
        return f64::INFINITY;
    }
    let mut distances: Vec<f64> = q
        .iter()
        .map(|&[x, y]| {
            let value = a * x * x + b * x * y + cc * y * y + d * x + e * y + f;
            let gx = 2.0 * a * x + b * y + d;
            let gy = b * x + 2.0 * cc * y + e;
            value.abs() / gx.hypot(gy).max(1e-12)
        })
        .collect();
    distances.sort_by(f64::total_cmp);
    // Coordinates were scaled by the RMS radius: distances are already relative.
    distances[(distances.len() - 1) * 9 / 10]
}

#[cfg(test)]
mod tests;
