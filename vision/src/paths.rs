//! Which path is the dance: every frame's blobs are kept, and the best paths
//! through them are found over the whole watch by dynamic programming, rather
//! than trusting a tracker's frame-by-frame choices. A path earns one point per
//! frame it sees its object, pays for every frame it goes unseen (a pillar, a dip
//! in contrast), and pays for every step that strays from where its own motion
//! predicted (so it does not jump onto clutter, nor swap with a drone crossing
//! it). The best path is taken, its blobs removed, and the search run again, a
//! few times: the dancer's path is among them however much else moves. Each is
//! classified; one that forms a dance beats one that does not.

use crate::Pattern;
use crate::tracking::Blob;
use crate::trajectory::{
    Classification, ClassifierConfig, TrackPoint, calibrated, classify_loop, turning_legs,
};
use crate::waggle::NotRead;

/// How paths are scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathConfig {
    /// The longest run of unseen frames a path may bridge.
    pub max_gap: usize,
    /// What each unseen frame costs (a detection earns 1).
    pub gap_cost: f64,
    /// How far (pixels) a blob may lie from where the path predicted it...
    pub tolerance: f64,
    /// ...plus this much per frame since the path last saw its object.
    pub tolerance_growth: f64,
    /// Straying by the whole tolerance costs this much; twice it is refused.
    pub stray_cost: f64,
    /// A path's velocity is at most this (pixels per frame).
    pub max_speed: f64,
    /// Paths taken out in turn.
    pub paths: usize,
    /// A path seen in fewer frames is not kept.
    pub min_detections: usize,
    /// The largest blobs of a frame kept (the rest are specks).
    pub blobs_per_frame: usize,
    /// Spliced candidates tried at most (see [`swaps`]).
    pub max_swaps: usize,
    /// Staying within this many pixels of a point is standing still...
    pub still_radius: f64,
    /// ...and standing still for more frames than this earns nothing.
    pub max_still: u32,
}

impl Default for PathConfig {
    fn default() -> Self {
        Self {
            max_gap: 45,
            gap_cost: 0.15,
            tolerance: 10.0,
            tolerance_growth: 3.0,
            stray_cost: 1.5,
            max_speed: 12.0,
            paths: 6,
            min_detections: 10,
            blobs_per_frame: 24,
            max_swaps: 64,
            still_radius: 4.0,
            max_still: 45,
        }
    }
}

/// One blob as the path search sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sighting {
    at: [f64; 2],
    /// Its larger side, pixels: how big the object looks (see
    /// [`TrackPoint::span`]).
    span: f64,
    /// See [`Blob::clipped`]: the path may go through it, but it does not say
    /// where the object was, nor how big it is.
    clipped: bool,
    /// For the two ends of one object seen either side of something in front
    /// of its middle (see [`pieces_joined`]): the frame's sightings it joins.
    joins: Option<[usize; 2]>,
    /// It is such an end: the whole accounts for more of what was seen.
    an_end: bool,
}

impl Sighting {
    fn of(b: &Blob) -> Self {
        let [x0, y0, x1, y1] = b.bounds;
        Self {
            at: b.centroid,
            span: (x1 - x0).max(y1 - y0) as f64 + 1.0,
            clipped: b.clipped,
            joins: None,
            an_end: false,
        }
    }
}

/// What a path earns for one end of a drone seen whole in the same frame (see
/// [`pieces_joined`]): a path following one end of a dancer behind a pillar
/// changes to the whole as soon as both ends show, though the jump of half its
/// width costs a stray.
const END_EARNS: f64 = 0.5;

/// How much wider than tall (or taller than wide) a drone may look: an AR.Drone
/// 2.0 in its indoor hull seen edge-on is 0.52 m wide and 8 cm tall from hull
/// top to body bottom, 6.5 times.
const MOST_ASPECT: usize = 7;

/// Two blobs that may be the two ends of one drone with a pillar in front of
/// its middle, joined: they lie side by side (their rows mostly shared, and
/// alike in height), and the box around both is no wider than a drone that
/// tall could be. Which to believe, the ends or the whole, is the path
/// search's to say: the whole where it follows the motion better. The whole is placed at
/// the middle of the box around both (the ends are the drone's own; the pixels
/// each shows are not).
///
/// A far dancer passing behind a pillar was otherwise seen by one end or the
/// other in turn, its centre jumping by half its width from frame to frame:
/// four of the five dances field development seed 2 misread (all behind a
/// pillar; these four are now read).
fn pieces_joined(a: &Blob, b: &Blob) -> Option<Blob> {
    if a.clipped || b.clipped {
        return None;
    }
    // Either way round: side by side across a standing occluder, or one above
    // the other across a lying one.
    let across = |k: usize| {
        let (a0, a1, b0, b1) = (a.bounds[k], a.bounds[k + 2], b.bounds[k], b.bounds[k + 2]);
        let shared = (a1.min(b1) + 1).saturating_sub(a0.max(b0));
        let (ha, hb) = (a1 - a0 + 1, b1 - b0 + 1);
        let (short, tall) = (ha.min(hb), ha.max(hb));
        // A far drone is a few pixels tall, and its ends' heights differ
        // by a pixel or two in the mask.
        2 * shared >= short && tall <= (2 * short).max(short + 2)
    };
    let joined = a.merge(b);
    let [x0, y0, x1, y1] = joined.bounds;
    let (w, h) = (x1 - x0 + 1, y1 - y0 + 1);
    let larger = a.size().max(b.size());
    let fits = if across(1) {
        w <= MOST_ASPECT * h && w > larger
    } else {
        across(0) && h <= MOST_ASPECT * w && h > larger
    };
    fits.then_some(Blob {
        centroid: [0.5 * (x0 + x1) as f64, 0.5 * (y0 + y1) as f64],
        ..joined
    })
}

/// Every frame's blobs, in order.
#[derive(Debug, Clone, Default)]
pub struct Detections {
    frames: Vec<Vec<Sighting>>,
}

impl Detections {
    /// Records one frame's blobs (`None`: a frame not believed, or not yet
    /// watched; it counts as a frame with nothing seen).
    pub fn push(&mut self, blobs: Option<&[Blob]>, config: &PathConfig) {
        let mut kept: Vec<&Blob> = blobs.unwrap_or(&[]).iter().collect();
        kept.sort_by_key(|b| std::cmp::Reverse(b.area));
        kept.truncate(config.blobs_per_frame);
        let mut sightings: Vec<Sighting> = kept.iter().map(|b| Sighting::of(b)).collect();
        for i in 0..kept.len() {
            for j in i + 1..kept.len() {
                if let Some(whole) = pieces_joined(kept[i], kept[j]) {
                    sightings[i].an_end = true;
                    sightings[j].an_end = true;
                    sightings.push(Sighting {
                        joins: Some([i, j]),
                        ..Sighting::of(&whole)
                    });
                }
            }
        }
        self.frames.push(sightings);
    }

    pub fn frames(&self) -> usize {
        self.frames.len()
    }
}

/// A candidate dancer path.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// The frame (0-based) of `points[0]`.
    pub start: u64,
    /// One point per frame from its first detection to its last; unseen frames
    /// are straight, not-visible points between the detections around them.
    pub points: Vec<TrackPoint>,
    /// Its rank in the search (0: found first).
    pub rank: usize,
    /// For a path spliced from two (see [`swaps`]): the other path's rank and the
    /// frame where this one takes over from it.
    pub swap: Option<(usize, u64)>,
}

impl Path {
    fn end(&self) -> u64 {
        self.start + self.points.len() as u64
    }

    /// The path as a camera that never moved would have seen it: each frame's
    /// `parallax` (pixels, indexed by frame) taken out. A frame past its end
    /// keeps the last one's.
    fn without_parallax(&self, parallax: &[[f64; 2]]) -> Path {
        let at = |frame: u64| {
            let last = parallax.len().checked_sub(1)?;
            parallax.get((frame as usize).min(last)).copied()
        };
        let points = (self.start..)
            .zip(&self.points)
            .map(|(frame, p)| {
                let [dx, dy] = at(frame).unwrap_or_default();
                TrackPoint {
                    x: p.x - dx,
                    y: p.y - dy,
                    ..*p
                }
            })
            .collect();
        Path {
            start: self.start,
            points,
            rank: self.rank,
            swap: self.swap,
        }
    }

    /// Frames in which it saw its object.
    fn seen(&self) -> usize {
        seen(&self.points)
    }

    fn at(&self, frame: u64) -> Option<&TrackPoint> {
        let i = frame.checked_sub(self.start)?;
        self.points.get(i as usize)
    }
}

fn seen(points: &[TrackPoint]) -> usize {
    points.iter().filter(|p| p.visible).count()
}

/// Where two paths met closely enough to have swapped objects: the frame of
/// closest approach in every run of frames they spent within `radius` pixels,
/// or within half a blob's larger side beyond it.
///
/// Two drones overlapping in the picture are one blob for as long as they
/// overlap: one path takes it, its centroid between the two, while the other
/// coasts along its own line a drone's half-width or more away, and the two
/// paths need not come within `radius` at all. A blob's half-span counts up to
/// [`MEETING_SPAN_REACH`] times `radius`: one larger than that is the picture
/// flooding, not two drones touching. (Field development seeds 1 and 2: four
/// dances 26 to 55 px wide that a passer crossed are read since, none lost.)
fn meetings(a: &Path, b: &Path, radius: f64) -> Vec<u64> {
    let mut out = Vec::new();
    let mut closest: Option<(f64, u64)> = None;
    for f in a.start.max(b.start)..a.end().min(b.end()) {
        let (Some(p), Some(q)) = (a.at(f), b.at(f)) else {
            continue;
        };
        let d = (p.x - q.x).hypot(p.y - q.y);
        let merged = (0.5 * p.span.max(q.span)).min(MEETING_SPAN_REACH * radius);
        if d <= radius + merged {
            if closest.is_none_or(|(best, _)| d < best) {
                closest = Some((d, f));
            }
        } else if let Some((_, at)) = closest.take() {
            out.push(at);
        }
    }
    out.extend(closest.map(|(_, at)| at));
    out
}

/// See [`meetings`].
const MEETING_SPAN_REACH: f64 = 2.0;

/// Where two objects cross (a second drone through the dance), the search may
/// follow one up to the crossing and the other after it: every pair of paths
/// that met is also tried the other way, each one's beginning with the
/// other's end.
fn swaps(paths: &[Path], radius: f64, limit: usize) -> Vec<Path> {
    let mut out = Vec::new();
    for a in paths {
        for b in paths {
            if a.rank == b.rank || a.swap.is_some() || b.swap.is_some() {
                continue;
            }
            let a_seen = a.seen();
            for at in meetings(a, b, radius) {
                if out.len() == limit {
                    return out;
                }
                let head = &a.points[..(at - a.start) as usize];
                let tail = &b.points[(at - b.start) as usize..];
                // A swap trades one object's frames for another's; one that loses
                // much of what this path saw only cuts it short (and one lobe of
                // a figure-eight closes on itself).
                if head.is_empty() || tail.is_empty() || 4 * (seen(head) + seen(tail)) < 3 * a_seen
                {
                    continue;
                }
                out.push(Path {
                    start: a.start,
                    points: head.iter().chain(tail).copied().collect(),
                    rank: a.rank,
                    swap: Some((b.rank, at)),
                });
            }
        }
    }
    out
}

/// One DP node's best way here.
#[derive(Debug, Clone, Copy)]
struct Best {
    score: f64,
    /// The previous node (frame, blob), if the path did not start here.
    from: Option<(usize, usize)>,
    velocity: [f64; 2],
    /// Where the path was when it last moved away by `still_radius`, and the
    /// frames since.
    anchor: [f64; 2],
    still: u32,
}

/// The best few disjoint paths (see the module notes), best first.
pub fn best_paths(det: &Detections, config: &PathConfig) -> Vec<Path> {
    let frames = &det.frames;
    let mut used: Vec<Vec<bool>> = frames.iter().map(|f| vec![false; f.len()]).collect();
    let mut out = Vec::new();
    for rank in 0..config.paths {
        let Some(nodes) = one_path(frames, &used, config) else {
            break;
        };
        for &(f, j) in &nodes {
            // A whole uses its ends, and an end every whole it is part of.
            let parts = frames[f][j].joins.unwrap_or([j, j]);
            for (k, s) in frames[f].iter().enumerate() {
                let shares = s.joins.is_some_and(|p| p.iter().any(|q| parts.contains(q)));
                if k == j || parts.contains(&k) || shares {
                    used[f][k] = true;
                }
            }
        }
        if nodes.len() < config.min_detections {
            continue;
        }
        out.push(to_path(frames, &nodes, rank));
    }
    out
}

/// The highest-scoring path through the blobs not yet used, as (frame, blob)
/// nodes in order.
fn one_path(
    frames: &[Vec<Sighting>],
    used: &[Vec<bool>],
    config: &PathConfig,
) -> Option<Vec<(usize, usize)>> {
    let mut best: Vec<Vec<Best>> = frames
        .iter()
        .map(|f| {
            vec![
                Best {
                    score: f64::NEG_INFINITY,
                    from: None,
                    velocity: [0.0; 2],
                    anchor: [0.0; 2],
                    still: 0,
                };
                f.len()
            ]
        })
        .collect();
    let mut top: Option<(f64, usize, usize)> = None;
    for f in 0..frames.len() {
        for j in 0..frames[f].len() {
            if used[f][j] {
                continue;
            }
            let here = frames[f][j].at;
            // Starting here earns the detection alone.
            let mut b = Best {
                score: 1.0,
                from: None,
                velocity: [0.0; 2],
                anchor: here,
                still: 0,
            };
            for k in 1..=config.max_gap.min(f) {
                let g = f - k;
                let gap = (k - 1) as f64 * config.gap_cost;
                for (i, (seen, prev)) in frames[g].iter().zip(&best[g]).enumerate() {
                    if used[g][i] || prev.score - gap + 1.0 <= b.score {
                        continue;
                    }
                    let (p, kk) = (seen.at, k as f64);
                    let predicted = [p[0] + prev.velocity[0] * kk, p[1] + prev.velocity[1] * kk];
                    let tolerance = config.tolerance + config.tolerance_growth * (kk - 1.0);
                    let stray = (here[0] - predicted[0]).hypot(here[1] - predicted[1]) / tolerance;
                    if stray > 2.0 {
                        continue;
                    }
                    let v = [(here[0] - p[0]) / kk, (here[1] - p[1]) / kk];
                    let (anchor, still) = if (here[0] - prev.anchor[0])
                        .hypot(here[1] - prev.anchor[1])
                        < config.still_radius
                    {
                        (prev.anchor, prev.still + k as u32)
                    } else {
                        (here, 0)
                    };
                    // A dancer pauses at its corners, but keeps moving: a blob
                    // that stays put for longer is residue (a flickering edge),
                    // or a drone hovering, and earns nothing more.
                    let earned = match (still > config.max_still, frames[f][j].an_end) {
                        (true, _) => 0.0,
                        (false, true) => END_EARNS,
                        (false, false) => 1.0,
                    };
                    let score = prev.score - gap - config.stray_cost * stray * stray + earned;
                    if score > b.score {
                        // Velocity follows the measurements, smoothed.
                        let mut velocity = [
                            0.5 * prev.velocity[0] + 0.5 * v[0],
                            0.5 * prev.velocity[1] + 0.5 * v[1],
                        ];
                        let speed = velocity[0].hypot(velocity[1]);
                        if speed > config.max_speed {
                            velocity = velocity.map(|c| c * config.max_speed / speed);
                        }
                        b = Best {
                            score,
                            from: Some((g, i)),
                            velocity,
                            anchor,
                            still,
                        };
                    }
                }
            }
            best[f][j] = b;
            if top.is_none_or(|(s, ..)| b.score > s) {
                top = Some((b.score, f, j));
            }
        }
    }
    let (_, mut f, mut j) = top?;
    let mut nodes = vec![(f, j)];
    while let Some((g, i)) = best[f][j].from {
        nodes.push((g, i));
        (f, j) = (g, i);
    }
    nodes.reverse();
    Some(nodes)
}

fn to_path(frames: &[Vec<Sighting>], nodes: &[(usize, usize)], rank: usize) -> Path {
    let at = |&(f, j): &(usize, usize)| frames[f][j];
    let point = |s: Sighting| match s.clipped {
        true => TrackPoint::unseen(s.at[0], s.at[1]),
        false => TrackPoint {
            span: s.span,
            ..TrackPoint::seen(s.at[0], s.at[1])
        },
    };
    let mut points = Vec::new();
    for w in nodes.windows(2) {
        let (a, b) = (at(&w[0]).at, at(&w[1]).at);
        let gap = w[1].0 - w[0].0;
        points.push(point(at(&w[0])));
        for k in 1..gap {
            let t = k as f64 / gap as f64;
            points.push(TrackPoint::unseen(
                a[0] + (b[0] - a[0]) * t,
                a[1] + (b[1] - a[1]) * t,
            ));
        }
    }
    if let Some(last) = nodes.last() {
        points.push(point(at(last)));
    }
    Path {
        start: nodes.first().map_or(0, |n| n.0 as u64),
        points,
        rank,
        swap: None,
    }
}

/// The decision: the candidate path it is about, and its classification.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    pub path: Option<Path>,
    pub classification: Classification,
    /// The decided path's waggle dance, when it is one.
    pub waggle: Option<crate::waggle::Reading>,
    /// Every candidate considered, for the record.
    pub candidates: Vec<Candidate>,
}

/// One candidate as it was judged.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Candidate {
    pub rank: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub swap: Option<(usize, u64)>,
    pub start: u64,
    pub frames: usize,
    /// The frames it was seen in: a shape's, those of the stretch it was read
    /// from; otherwise its path's (see [`decide`]).
    pub seen: usize,
    pub pattern: Pattern,
    pub confidence: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<&'static str>,
    /// Centred away from where the follower looks, so not taken (see [`decide`]).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub away: bool,
}

/// A `none` for waggle runs that disagree is a middling one: runs were there.
const DISAGREEING_RUNS_MARGIN: f64 = 0.3;

/// A path this many turning legs long ([`turning_legs`]) is a figure-eight: two
/// lobes each way. A shape flown once, with a settling loop either side the
/// other way, makes three.
const FIGURE_EIGHT_LEGS: usize = 4;

const FIGURE_EIGHT: &str = "loops left and right in turn";

/// A figure-eight's `none`, as sure as one read from runs that disagree.
const FIGURE_EIGHT_MARGIN: f64 = DISAGREEING_RUNS_MARGIN;

/// The largest share of a splice's frames coasted for it to be read as a
/// shape: chords drawn across its gaps, and another path's frames, make easy
/// polygons. On the field development seeds, the splices read right as shapes
/// coasted 0.25 at most, and a waggle's splice read as a triangle 0.44; live, a
/// far watcher's splice coasted 0.48 of a rectangle into a triangle.
const MOST_SPLICE_OCCLUDED: f64 = 0.3;

/// What a splice is judged by (see [`decide`]).
fn splice_standard(config: &ClassifierConfig) -> ClassifierConfig {
    ClassifierConfig {
        max_occluded: config.max_occluded.min(MOST_SPLICE_OCCLUDED),
        ..config.strict()
    }
}

/// What the waggle reader is given beside a path.
#[derive(Debug, Clone, Copy)]
pub struct WaggleView<'a> {
    pub config: &'a crate::waggle::WaggleConfig,
    /// How far the canvas's up is turned clockwise from gravity's, radians.
    pub tilt: f64,
    /// Where frames were lost on the way (see [`crate::RobustPipeline::lost`]):
    /// each frame's slot on the camera's clock. Only the waggle reader times
    /// its path; it reads it placed on that clock, the lost slots unseen
    /// between the frames around them. Shapes are judged on the frames as they
    /// came: a stream thinned to a third is no dancer hidden.
    pub clock: Option<&'a [u64]>,
    /// Where the camera's own movement is known: each frame's parallax (see
    /// [`crate::robust::CameraPose::parallax`]), taken out of the path before
    /// it is read. Only the waggle's angle is measured finely enough to need
    /// it: a few centimetres of drift are no change of shape.
    pub parallax: Option<&'a [[f64; 2]]>,
}

impl WaggleView<'_> {
    fn read(
        &self,
        path: &Path,
        w: &crate::waggle::WaggleConfig,
    ) -> Result<crate::waggle::Reading, NotRead> {
        let steadied;
        let path = match self.parallax {
            Some(parallax) => {
                steadied = path.without_parallax(parallax);
                &steadied
            }
            None => path,
        };
        match self.clock {
            Some(clock) => {
                let timed = OnTheClock::of(path, clock);
                crate::waggle::read(&timed.points, self.tilt, w).map(|r| timed.back(r))
            }
            None => crate::waggle::read(&path.points, self.tilt, w),
        }
    }
}

/// One dance as [`preference`] weighs it.
struct Dance<'a> {
    classification: &'a Classification,
    waggle: Option<&'a crate::waggle::Reading>,
    /// See [`seen_as_read`].
    seen: usize,
}

/// The frames a path's reading saw it in: a shape's, those of the stretch it
/// was read from; a waggle's (its runs and loops are all of it) and a `none`'s,
/// the path's.
fn seen_as_read(path: &Path, c: &Classification) -> usize {
    match c.pattern {
        Pattern::Waggle | Pattern::None => path.seen(),
        _ => c.features.points,
    }
}

/// How two dances compare, the better greater (see [`decide`]).
fn preference(a: &Dance, b: &Dance) -> std::cmp::Ordering {
    // A waggle read from three runs or more is the most specific evidence there
    // is (a swing at its rate, runs repeating in one direction): a
    // figure-eight's outline can pass for a polygon, its runs cannot happen by
    // chance. Two runs may; they compete as shapes do.
    let three_runs = |d: &Dance| d.waggle.is_some_and(|r| r.runs_seen >= 3);
    three_runs(a)
        .cmp(&three_runs(b))
        // Then the one seen in more frames. A path's own count would favour
        // one that read a shape from a stretch of itself and went on after a
        // passer over the splice that read the whole dance.
        .then(a.seen.cmp(&b.seen))
        .then(
            a.classification
                .confidence
                .total_cmp(&b.classification.confidence),
        )
}

/// Classifies every path and picks: one that forms a dance beats one that does
/// not; a waggle dance read from three runs or more beats a shape; among the
/// rest, the one seen in more frames (a shape: the stretch it was read from),
/// then the more confident.
/// With no dance anywhere, the verdict is the first path's `none`.
///
/// `expected` (a point and a radius, pixels) is where a follower facing the
/// forager sees its dance: a dance centred farther away is another drone's
/// doing (one swaying at the edge of the view closed into a "rectangle"), and
/// is not taken; if it is the only one, the verdict is `none`, "away from the
/// expected place".
///
/// `waggle` (see [`WaggleView`]) reads each path as a waggle dance too: a path
/// with waggle runs is a waggle, whatever its outline (a figure-eight's is no
/// simple loop).
pub fn decide(
    det: &Detections,
    paths: &PathConfig,
    config: &ClassifierConfig,
    expected: Option<([f64; 2], f64)>,
    waggle: Option<WaggleView<'_>>,
) -> Decision {
    let mut found = best_paths(det, paths);
    let spliced = swaps(&found, 2.0 * paths.tolerance, paths.max_swaps);
    found.extend(spliced);
    // A splice is an extra guess, held to the higher standard (two paths
    // joined can make a figure-eight look closed), and seen for most of it.
    let for_splices = splice_standard(config);
    let mut readings = Vec::with_capacity(found.len());
    // Paths whose waggle runs disagree (see below: their stretches are no shapes).
    let mut disagreeing = Vec::new();
    // The frames of the waggle runs read (kept runs only).
    let mut waggling = Vec::new();
    // Paths that loop left and right in turn (see below).
    let mut eights = Vec::new();
    let judged: Vec<(Path, Classification)> = found
        .into_iter()
        .map(|p| {
            let c = classify_loop(
                &p.points,
                if p.swap.is_some() {
                    &for_splices
                } else {
                    config
                },
            );
            // A splice is held to the higher standard here too: three runs.
            let reading = waggle.map(|view| {
                let w = match p.swap {
                    Some(_) => crate::waggle::WaggleConfig {
                        min_runs: view.config.min_runs.max(3),
                        ..*view.config
                    },
                    None => *view.config,
                };
                view.read(&p, &w)
            });
            let c = match &reading {
                Some(Ok(r)) => Classification {
                    pattern: Pattern::Waggle,
                    confidence: r.confidence,
                    margin: r.confidence,
                    reason: None,
                    ..c
                },
                // Waggle runs that do not agree: no message to act on, and the
                // loops around them are no clean shape either (a figure-eight
                // whose runs went unread is often read as a triangle).
                Some(Err(NotRead::Disagree)) => Classification {
                    pattern: Pattern::None,
                    confidence: calibrated(Pattern::None, DISAGREEING_RUNS_MARGIN),
                    margin: DISAGREEING_RUNS_MARGIN,
                    reason: Some("waggle runs that disagree"),
                    ..c
                },
                // Loops turning left and right in turn, a shape read from one
                // of them: a waggle dance whose runs went unread (too far to
                // see their swing), or a figure-eight; no shape either way.
                _ if c.pattern != Pattern::None && turning_legs(&p.points) >= FIGURE_EIGHT_LEGS => {
                    eights.push(p.clone());
                    Classification {
                        pattern: Pattern::None,
                        confidence: calibrated(Pattern::None, FIGURE_EIGHT_MARGIN),
                        margin: FIGURE_EIGHT_MARGIN,
                        reason: Some(FIGURE_EIGHT),
                        ..c
                    }
                }
                Some(Err(NotRead::NoRuns)) | None => c,
            };
            match &reading {
                Some(Err(NotRead::Disagree)) => {
                    disagreeing.push(frames_of(&p));
                }
                Some(Ok(r)) => waggling.extend(
                    r.runs
                        .iter()
                        .filter(|run| !run.outlier)
                        .map(|run| p.start + run.first as u64..p.start + run.last as u64 + 1),
                ),
                _ => {}
            }
            readings.push(reading.and_then(Result::ok));
            (p, c)
        })
        .collect();
    // How far beyond the expected place a path's centre lies, as a share of the
    // radius (0: within it).
    let away = |p: &Path| match expected {
        Some((e, within)) => {
            let n = p.seen().max(1) as f64;
            let visible = p.points.iter().filter(|q| q.visible);
            let c = visible.fold([0.0; 2], |a, q| [a[0] + q.x / n, a[1] + q.y / n]);
            ((c[0] - e[0]).hypot(c[1] - e[1]) / within - 1.0).max(0.0)
        }
        None => 0.0,
    };
    let candidates: Vec<Candidate> = judged
        .iter()
        .map(|(p, c)| Candidate {
            rank: p.rank,
            swap: p.swap,
            start: p.start,
            frames: p.points.len(),
            seen: seen_as_read(p, c),
            pattern: c.pattern,
            confidence: c.confidence,
            reason: c.reason,
            away: away(p) > 0.0,
        })
        .collect();
    // A stretch of a path that swung in waggle runs, even runs that do not
    // agree, is a lobe of a figure-eight, not a shape; so is one holding a run
    // of a reading (a lobe closes as a circle once its run and return loop have
    // been flown, before a second run can outnumber it).
    let vetoed = |p: &Path, c: &Classification| {
        c.pattern != Pattern::Waggle
            && (mostly_within(p, &disagreeing)
                || eights.iter().any(|e| follows(p, e))
                || holds_most_of_one(p, &waggling))
    };
    let best = judged
        .iter()
        .enumerate()
        .filter(|(_, (p, c))| c.pattern != Pattern::None && away(p) == 0.0 && !vetoed(p, c))
        .max_by(|(ia, (_, a)), (ib, (_, b))| {
            // Weighed by what each candidate reports it was seen in.
            let dance = |i: usize, classification| Dance {
                classification,
                waggle: readings[i].as_ref(),
                seen: candidates[i].seen,
            };
            preference(&dance(*ia, a), &dance(*ib, b))
        })
        .map(|(i, _)| i);
    let chosen = best.unwrap_or(0);
    let waggle = readings.into_iter().nth(chosen).flatten();
    match judged.into_iter().nth(chosen) {
        Some((path, classification))
            if best.is_none() && classification.pattern != Pattern::None =>
        {
            // Said as it was: a shape far from the dance, or one read from
            // the loops of a dance whose runs disagree.
            let off = away(&path);
            let (margin, reason) = if off > 0.0 {
                (off.min(1.0), "away from the expected place")
            } else if eights.iter().any(|e| follows(&path, e)) {
                (FIGURE_EIGHT_MARGIN, FIGURE_EIGHT)
            } else {
                (DISAGREEING_RUNS_MARGIN, "waggle runs that disagree")
            };
            Decision {
                path: Some(path),
                classification: Classification {
                    pattern: Pattern::None,
                    confidence: calibrated(Pattern::None, margin),
                    margin,
                    reason: Some(reason),
                    ..classification
                },
                waggle: None,
                candidates,
            }
        }
        Some((path, classification)) => Decision {
            path: Some(path),
            classification,
            waggle,
            candidates,
        },
        None => Decision {
            path: None,
            classification: classify_loop(&[], config),
            waggle: None,
            candidates,
        },
    }
}

/// Whether most of `path`'s frames lie in one of `ranges`.
fn mostly_within(path: &Path, ranges: &[std::ops::Range<u64>]) -> bool {
    let own = frames_of(path);
    ranges
        .iter()
        .any(|r| 2 * shared(&own, r) > own.end - own.start)
}

/// Whether `path` is mostly a piece of `other`: most of its frames are
/// `other`'s, and where both saw their object, mostly within two of its
/// lengths (15 px at least) of it (a piece of the same dancer's path, which
/// another drone's is not).
fn follows(path: &Path, other: &Path) -> bool {
    if !mostly_within(path, std::slice::from_ref(&frames_of(other))) {
        return false;
    }
    let near = (2.0 * crate::trajectory::body_of(&other.points)).max(15.0);
    let (mut both, mut close) = (0, 0);
    for (k, q) in path.points.iter().enumerate() {
        let Some(o) = (path.start + k as u64)
            .checked_sub(other.start)
            .and_then(|i| other.points.get(i as usize))
        else {
            continue;
        };
        if q.visible && o.visible {
            both += 1;
            close += usize::from((q.x - o.x).hypot(q.y - o.y) <= near);
        }
    }
    2 * close > both
}

/// Whether `path` spans most of one of `ranges` (frames).
fn holds_most_of_one(path: &Path, ranges: &[std::ops::Range<u64>]) -> bool {
    let own = frames_of(path);
    ranges.iter().any(|r| 2 * shared(&own, r) > r.end - r.start)
}

/// A path placed on the camera's clock: a point per slot from its first
/// frame's, the slots no frame came in unseen (bridged like any gap).
struct OnTheClock {
    points: Vec<TrackPoint>,
    /// Each of the path's frames' slot, counted from its first frame's.
    slots: Vec<usize>,
}

impl OnTheClock {
    fn of(path: &Path, clock: &[u64]) -> Self {
        let first = path.start as usize;
        let at = |j: usize| clock.get(first + j).copied().unwrap_or(0);
        let slots: Vec<usize> = (0..path.points.len())
            .map(|j| at(j).saturating_sub(at(0)) as usize)
            .collect();
        let mut points = Vec::with_capacity(slots.last().map_or(0, |s| s + 1));
        for (p, &slot) in path.points.iter().zip(&slots) {
            while points.len() < slot {
                points.push(TrackPoint {
                    visible: false,
                    ..*p
                });
            }
            points.push(*p);
        }
        Self { points, slots }
    }

    /// The reading with its runs' frames the path's again (a run's first
    /// frame: the first that came in its slots; its last, the last).
    fn back(&self, mut reading: crate::waggle::Reading) -> crate::waggle::Reading {
        let frame_at = |slot: usize| self.slots.partition_point(|&s| s <= slot).saturating_sub(1);
        for run in &mut reading.runs {
            run.first = self.slots.partition_point(|&s| s < run.first);
            run.last = frame_at(run.last);
        }
        reading
    }
}

fn frames_of(path: &Path) -> std::ops::Range<u64> {
    path.start..path.start + path.points.len() as u64
}

/// How many frames two ranges share.
fn shared(a: &std::ops::Range<u64>, b: &std::ops::Range<u64>) -> u64 {
    a.end.min(b.end).saturating_sub(a.start.max(b.start))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The decision on shapes alone: nowhere expected, no waggle read, every
    /// frame as it came.
    fn shapes_of(det: &Detections, paths: &PathConfig, config: &ClassifierConfig) -> Decision {
        decide(det, paths, config, None, None)
    }

    /// Waggles read on a level canvas, every frame as it came, from a camera
    /// that stood still.
    fn level(config: &crate::waggle::WaggleConfig) -> WaggleView<'_> {
        WaggleView {
            config,
            tilt: 0.0,
            clock: None,
            parallax: None,
        }
    }

    #[test]
    fn a_path_on_the_clock_has_its_lost_slots_unseen_and_its_runs_frames_back() {
        let points: Vec<TrackPoint> = (0..5).map(|i| TrackPoint::seen(i as f64, 0.0)).collect();
        let path = Path {
            start: 2,
            points,
            rank: 0,
            swap: None,
        };
        // Frames 2 to 6 of the stream came in slots 10, 11, 14, 15, 16.
        let clock = [0, 5, 10, 11, 14, 15, 16];
        let timed = OnTheClock::of(&path, &clock);
        let seen: Vec<bool> = timed.points.iter().map(|p| p.visible).collect();
        assert_eq!(seen, [true, true, false, false, true, true, true]);
        assert_eq!(timed.points[4].x, 2.0, "the third frame in its own slot");
        let run = |first, last| crate::waggle::Run {
            first,
            last,
            direction_deg: 0.0,
            crossing_s: 0.0,
            amplitude_px: 0.0,
            middle_px: [0.0; 2],
            speed_px: 0.0,
            residual_px: 0.0,
            weight: 0.0,
            outlier: false,
        };
        let reading = crate::waggle::Reading {
            bearing_deg: 0.0,
            bearing_spread_deg: 0.0,
            run_seconds: 0.0,
            run_seconds_spread: 0.0,
            runs_seen: 2,
            confidence: 0.0,
            runs: vec![run(0, 3), run(2, 6)],
        };
        let back = timed.back(reading);
        // A run's first frame is the first that came in its slots, its last
        // the last.
        assert_eq!((back.runs[0].first, back.runs[0].last), (0, 1));
        assert_eq!((back.runs[1].first, back.runs[1].last), (2, 4));
    }

    fn blob(p: [f64; 2]) -> Blob {
        sized_blob(p, [3, 2], 30)
    }

    /// A blob of `area` pixels at `p`, its box `w` wide and `h` tall either side.
    fn sized_blob(p: [f64; 2], [w, h]: [usize; 2], area: usize) -> Blob {
        let (x, y) = (p[0] as usize, p[1] as usize);
        Blob {
            centroid: p,
            area,
            bounds: [x - w, y - h, x + w, y + h],
            clipped: false,
        }
    }

    /// The decision on `det`, which must be `pattern`.
    fn decided(det: &Detections, pattern: Pattern) -> Decision {
        let config = (PathConfig::default(), ClassifierConfig::default());
        let d = shapes_of(det, &config.0, &config.1);
        assert_eq!(d.classification.pattern, pattern, "{:#?}", d.candidates);
        d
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
    fn a_stretch_mostly_within_a_range_is_found_there() {
        let path = |start: u64, frames: usize| Path {
            start,
            points: vec![TrackPoint::seen(0.0, 0.0); frames],
            rank: 0,
            swap: None,
        };
        let ranges = [100..400, 1000..1100];
        assert!(mostly_within(&path(150, 100), &ranges));
        assert!(mostly_within(&path(50, 200), &ranges)); // 150 of 200 inside
        assert!(!mostly_within(&path(0, 200), &ranges)); // 100 of 200: half
        assert!(!mostly_within(&path(500, 50), &ranges));
        assert!(!mostly_within(&path(150, 100), &[]));
    }

    #[test]
    fn a_drone_cut_by_the_edge_of_the_picture_draws_no_shape() {
        // The square's lap, but the object is half out of the picture for the
        // second half of it: those sightings are clipped, so the lap is not
        // seen to close.
        let n = 240;
        let lap = |clip_half: bool| {
            let config = PathConfig::default();
            let mut det = Detections::default();
            for i in 0..n {
                let mut b = blob(square(i, n));
                b.clipped = clip_half && i >= n / 2;
                det.push(Some(&[b]), &config);
            }
            det
        };
        decided(&lap(false), Pattern::Rectangle);
        decided(&lap(true), Pattern::None);
    }

    #[test]
    fn a_lobe_of_a_dance_whose_runs_went_unread_is_no_shape() {
        let config = (PathConfig::default(), ClassifierConfig::default());
        // A far waggle dance, its swing lost in the tracker's noise: a run
        // up from one point, then a return loop to the right, a run again, a
        // return loop to the left, and so on, the dancer holding still before
        // each run. Any one lobe, between two holds, reads as a triangle.
        let (v, w) = ([320.0, 240.0], [320.0, 120.0]);
        let lap = crate::synth::along(&[v, w, [420.0, 180.0]], 240);
        let mirrored = crate::synth::along(&[v, w, [220.0, 180.0]], 240);
        let mut held = Vec::new();
        for k in 0..5 {
            held.extend(std::iter::repeat_n(v, 30));
            held.extend(if k % 2 == 0 { &lap } else { &mirrored });
        }
        held.extend(std::iter::repeat_n(v, 30));
        let held: Vec<TrackPoint> = held.iter().map(|p| TrackPoint::seen(p[0], p[1])).collect();
        let lobe = classify_loop(&held, &config.1);
        assert_eq!(lobe.pattern, Pattern::Triangle, "{lobe:#?}");
        assert!(turning_legs(&held) >= FIGURE_EIGHT_LEGS);
        let mut det = Detections::default();
        for p in &held {
            det.push(Some(&[blob([p.x, p.y])]), &config.0);
        }
        let d = shapes_of(&det, &config.0, &config.1);
        assert_eq!(
            d.classification.pattern,
            Pattern::None,
            "{:#?}",
            d.candidates
        );
        assert_eq!(d.classification.reason, Some(FIGURE_EIGHT));
        // A square flown meanwhile by another drone well apart is still read.
        let mut det = Detections::default();
        for (i, p) in held.iter().enumerate() {
            let lap = square(i, held.len());
            det.push(
                Some(&[blob([p.x, p.y]), blob([lap[0] + 300.0, lap[1]])]),
                &config.0,
            );
        }
        let d = shapes_of(&det, &config.0, &config.1);
        assert_eq!(
            d.classification.pattern,
            Pattern::Rectangle,
            "{:#?}",
            d.candidates
        );
    }

    #[test]
    fn shapes_read_from_a_dance_whose_runs_disagree_are_not_taken() {
        let config = (PathConfig::default(), ClassifierConfig::default());
        let waggle = crate::waggle::WaggleConfig::default();
        // Three runs swinging unlike one another (a waggle dance perhaps, no
        // message), and over the same frames a square flown well apart: the
        // one rule lets neither be read.
        let eight =
            crate::waggle::tests::figure_eight(60.0, 6.0, 3, 60.0, 0.5, &|k| [0.12, 0.3, 0.045][k]);
        let mut det = Detections::default();
        for (i, p) in eight.iter().enumerate() {
            let lap = square(i, eight.len());
            let other = [lap[0] + 300.0, lap[1]];
            det.push(Some(&[blob([p.x, p.y]), blob(other)]), &config.0);
        }
        let without = shapes_of(&det, &config.0, &config.1);
        assert_eq!(
            without.classification.pattern,
            Pattern::Rectangle,
            "{:#?}",
            without.candidates
        );
        let d = decide(&det, &config.0, &config.1, None, Some(level(&waggle)));
        assert_eq!(
            d.classification.pattern,
            Pattern::None,
            "{:#?}",
            d.candidates
        );
        assert_eq!(d.classification.reason, Some("waggle runs that disagree"));
    }

    #[test]
    fn the_cameras_own_drift_is_taken_out_of_a_waggle() {
        let config = (PathConfig::default(), ClassifierConfig::default());
        let waggle = crate::waggle::WaggleConfig::default();
        // A dance at 30°, filmed by a camera drifting steadily left and down:
        // the dancer's image slides right and up, 10 px over each 72 px run.
        let eight = crate::waggle::tests::figure_eight(30.0, 4.0, 4, 60.0, 0.3, &|_| 0.12);
        let drift = |i: usize| [0.08 * i as f64, -0.03 * i as f64];
        let mut det = Detections::default();
        for (i, p) in eight.iter().enumerate() {
            let [dx, dy] = drift(i);
            det.push(Some(&[blob([p.x + dx, p.y + dy])]), &config.0);
        }
        let parallax: Vec<[f64; 2]> = (0..eight.len()).map(drift).collect();
        let read = |parallax: Option<&[[f64; 2]]>| {
            let view = WaggleView {
                parallax,
                ..level(&waggle)
            };
            let d = decide(&det, &config.0, &config.1, None, Some(view));
            d.waggle
                .unwrap_or_else(|| panic!("no waggle read: {:#?}", d.candidates))
                .bearing_deg
        };
        let turned = read(None);
        let steadied = read(Some(&parallax));
        assert!((steadied - 30.0).abs() < 1.0, "{steadied}");
        assert!((turned - 30.0).abs() > 3.0, "{turned}");
    }

    #[test]
    fn a_shape_over_the_frames_of_a_waggles_runs_is_not_taken() {
        let config = (PathConfig::default(), ClassifierConfig::default());
        let waggle = crate::waggle::WaggleConfig::default();
        // Two runs that agree (a reading, from too few runs to beat a shape
        // outright), and over the same frames a square flown well apart: a
        // lobe of a dance under way, closed like a shape, stands for that square.
        let eight = crate::waggle::tests::figure_eight(120.0, 4.0, 2, 60.0, 0.5, &|_| 0.12);
        let mut det = Detections::default();
        for (i, p) in eight.iter().enumerate() {
            let lap = square(i, eight.len());
            let other = [lap[0] + 300.0, lap[1]];
            det.push(Some(&[blob([p.x, p.y]), blob(other)]), &config.0);
        }
        let d = decide(&det, &config.0, &config.1, None, Some(level(&waggle)));
        assert_eq!(
            d.classification.pattern,
            Pattern::Waggle,
            "{:#?}",
            d.candidates
        );
        assert_eq!(d.waggle.as_ref().map(|r| r.runs_seen), Some(2));
        // Read for shapes only, the square it is.
        let shapes = shapes_of(&det, &config.0, &config.1);
        assert_eq!(shapes.classification.pattern, Pattern::Rectangle);
    }

    #[test]
    fn a_dance_far_from_where_the_follower_looks_is_not_taken() {
        let config = (PathConfig::default(), ClassifierConfig::default());
        let mut det = Detections::default();
        let n = 240;
        for i in 0..n {
            det.push(Some(&[blob(square(i, n))]), &config.0);
        }
        // The square's centre is (160, 160).
        let at = |e: [f64; 2]| decide(&det, &config.0, &config.1, Some((e, 100.0)), None);
        assert_eq!(
            at([200.0, 200.0]).classification.pattern,
            Pattern::Rectangle
        );
        let far = at([400.0, 160.0]).classification;
        assert_eq!(far.pattern, Pattern::None);
        assert_eq!(far.reason, Some("away from the expected place"));
    }

    #[test]
    fn a_dance_behind_a_pillar_with_clutter_beside_it_is_one_path() {
        let config = PathConfig::default();
        let mut det = Detections::default();
        let n = 240;
        for i in 0..n {
            let mut frame = Vec::new();
            // Hidden for 30 frames halfway along the second side.
            if !(75..105).contains(&i) {
                frame.push(blob(square(i, n)));
            }
            // A drone hovering just beside that side all along, and specks at
            // the pillar's edge now and then.
            frame.push(blob([240.0, 150.0]));
            if i % 7 == 0 {
                frame.push(blob([225.0 + (i % 3) as f64, 170.0]));
            }
            det.push(Some(&frame), &config);
        }
        let d = decided(&det, Pattern::Rectangle);
        let path = d.path.unwrap();
        assert_eq!(path.points.len(), n);
        // The dancer's 210 detections; specks at the pillar's edge and the
        // hovering drone beside it may join them during the gap, but the path is
        // on the square wherever the dancer is seen.
        let seen: Vec<&TrackPoint> = path.points.iter().filter(|p| p.visible).collect();
        assert!((n - 30..=n).contains(&seen.len()), "{}", seen.len());
        let off = (0..n)
            .filter(|i| !(75..105).contains(i))
            .filter(|&i| {
                let (p, q) = (path.points[i], square(i, n));
                p.visible && (p.x - q[0]).hypot(p.y - q[1]) > 25.0
            })
            .count();
        assert_eq!(off, 0);
        // The hovering drone is no dance.
        assert!(
            d.candidates
                .iter()
                .filter(|c| c.rank != path.rank)
                .all(|c| c.pattern == Pattern::None)
        );
    }

    #[test]
    fn a_blob_that_stays_put_does_not_lure_the_dance_away() {
        // Halfway along its second side the dancer passes a flickering edge that
        // is detected, still, from then on and for longer than the dance lasts.
        let config = PathConfig::default();
        let mut det = Detections::default();
        let n = 240;
        let residue = [square(100, n)[0] + 12.0, square(100, n)[1]];
        for i in 0..400 {
            let mut frame = Vec::new();
            if i < n {
                frame.push(blob(square(i, n)));
            }
            if i >= 100 {
                let wobble = if i % 2 == 0 { 0.6 } else { -0.6 };
                frame.push(blob([residue[0] + wobble, residue[1]]));
            }
            det.push(Some(&frame), &config);
        }
        decided(&det, Pattern::Rectangle);
    }

    #[test]
    fn two_drones_crossing_keep_their_own_paths() {
        let config = PathConfig::default();
        let mut det = Detections::default();
        for i in 0..120 {
            let a = f64::from(i) / 120.0 * std::f64::consts::TAU;
            let dancer = blob([200.0 + 60.0 * a.cos(), 150.0 + 60.0 * a.sin()]);
            let passer = blob([40.0 + 3.0 * f64::from(i), 150.0]);
            det.push(Some(&[passer, dancer]), &config);
        }
        let paths = best_paths(&det, &config);
        assert!(paths.len() >= 2);
        let d = shapes_of(&det, &config, &ClassifierConfig::default());
        assert_eq!(
            d.classification.pattern,
            Pattern::Circle,
            "{:#?}",
            d.candidates
        );
    }

    fn path_of(rank: usize, start: u64, points: impl Iterator<Item = [f64; 2]>) -> Path {
        Path {
            start,
            points: points.map(|p| TrackPoint::seen(p[0], p[1])).collect(),
            rank,
            swap: None,
        }
    }

    #[test]
    fn a_splice_mostly_coasted_is_no_shape() {
        // A square lap seen along two sides, coasted across the corner between
        // the other two: what was seen and the chord make a triangle.
        let n = 400;
        let track: Vec<TrackPoint> = (0..n)
            .map(|i| {
                let p = square(i, n);
                TrackPoint {
                    visible: !(110..290).contains(&i),
                    ..TrackPoint::seen(p[0], p[1])
                }
            })
            .collect();
        let config = ClassifierConfig::default();
        assert_eq!(classify_loop(&track, &config).pattern, Pattern::Triangle);
        let spliced = classify_loop(&track, &splice_standard(&config));
        assert_eq!(spliced.pattern, Pattern::None);
        assert_eq!(spliced.reason, Some("mostly unseen"));
    }

    #[test]
    fn paths_that_swapped_objects_at_a_crossing_are_spliced_back() {
        // The search followed the dancer's square to frame 150, then a passer
        // that crossed it there; the other path is the passer until 150 and the
        // rest of the square after.
        let n = 240;
        let passer = |i: usize| {
            [
                square(150, n)[0] + 2.0 * (i as f64 - 150.0),
                square(150, n)[1],
            ]
        };
        let a = path_of(
            0,
            0,
            (0..n).map(|i| if i < 150 { square(i, n) } else { passer(i) }),
        );
        let b = path_of(
            1,
            100,
            (100..n).map(|i| if i < 150 { passer(i) } else { square(i, n) }),
        );
        assert_eq!(meetings(&a, &b, 20.0).len(), 1);
        let spliced = swaps(&[a.clone(), b], 20.0, 8);
        let whole = spliced
            .iter()
            .find(|p| p.rank == 0)
            .expect("the first path's beginning with the second's end");
        assert_eq!(whole.swap.map(|s| s.1), Some(150));
        assert_eq!(whole.points.len(), n);
        let c = classify_loop(&whole.points, &ClassifierConfig::default());
        assert_eq!(c.pattern, Pattern::Rectangle);
        assert_eq!(
            classify_loop(&a.points, &ClassifierConfig::default()).pattern,
            Pattern::None
        );
    }

    #[test]
    fn a_splice_that_would_cut_a_path_short_is_not_tried() {
        // A short path met this one halfway: taking its end instead would drop
        // half of what this path saw (and half a figure-eight is a loop).
        let a = path_of(0, 0, (0..200).map(|i| [i as f64, 50.0]));
        let b = path_of(1, 95, (95..110).map(|i| [i as f64, 52.0]));
        assert!(!meetings(&a, &b, 20.0).is_empty());
        assert!(swaps(&[a, b], 20.0, 8).iter().all(|p| p.rank != 0));
    }

    #[test]
    fn paths_that_never_meet_are_not_spliced() {
        let a = path_of(0, 0, (0..100).map(|i| [i as f64, 10.0]));
        let b = path_of(1, 0, (0..100).map(|i| [i as f64, 100.0]));
        assert!(swaps(&[a, b], 20.0, 8).is_empty());
    }

    #[test]
    fn a_path_coasting_beside_the_blob_of_two_drones_met_the_one_that_took_it() {
        // For frames 40 to 59 a passer overlaps the dancer: one path takes
        // their blob, `span` wide, while the other coasts `off` px from its
        // centroid; elsewhere they are far apart.
        let met = |span: f64, off: f64| {
            let mut a = path_of(0, 0, (0..100).map(|i| [f64::from(i), 100.0]));
            for p in &mut a.points[40..60] {
                p.span = span;
            }
            let b = Path {
                points: (0..100)
                    .map(|i| match i {
                        40..60 => TrackPoint::unseen(f64::from(i), 100.0 + off),
                        _ => TrackPoint::seen(f64::from(i), 300.0),
                    })
                    .collect(),
                ..path_of(1, 0, std::iter::empty())
            };
            meetings(&a, &b, 20.0)
        };
        // Two drones' blob: its half-span reaches the coasting path.
        assert_eq!(met(50.0, 28.0), vec![40]);
        // One drone's: it does not.
        assert!(met(12.0, 28.0).is_empty());
        // A flooded picture's blob reaches no farther than twice the radius.
        assert!(met(400.0, 70.0).is_empty());
        assert_eq!(met(400.0, 55.0), vec![40]);
    }

    #[test]
    fn the_dance_seen_longer_is_preferred() {
        let read = |pattern, points, confidence| Classification {
            pattern,
            confidence,
            margin: confidence,
            features: crate::trajectory::Features {
                points,
                ..Default::default()
            },
            reason: None,
        };
        let seen_for = |frames: usize| path_of(0, 0, (0..frames).map(|i| [i as f64, 0.0]));
        // The first path read a triangle from a stretch of itself (and went on
        // after a passer: 417 frames); a splice read a rectangle from 382.
        let (long, splice) = (seen_for(417), seen_for(397));
        let stretch = read(Pattern::Triangle, 220, 0.99);
        let whole = read(Pattern::Rectangle, 382, 0.95);
        let order = |(p, c): (&Path, &Classification), (q, d): (&Path, &Classification)| {
            let dance = |path, classification| Dance {
                classification,
                waggle: None,
                seen: seen_as_read(path, classification),
            };
            preference(&dance(p, c), &dance(q, d))
        };
        assert_eq!(
            order((&splice, &whole), (&long, &stretch)),
            std::cmp::Ordering::Greater
        );
        // Seen as long: the more confident.
        let sure = read(Pattern::Triangle, 382, 0.99);
        assert_eq!(
            order((&splice, &whole), (&splice, &sure)),
            std::cmp::Ordering::Less
        );
        // A waggle (of two runs: it competes as a shape does) is seen for all
        // of its path, whatever stretch its outline was measured on: 1 147
        // frames against a triangle spliced from its last 225 (field test
        // seed 26).
        let dance = seen_for(1147);
        let waggle = read(Pattern::Waggle, 111, 0.66);
        let lobe = read(Pattern::Triangle, 195, 0.98);
        assert_eq!(
            order((&dance, &waggle), (&seen_for(225), &lobe)),
            std::cmp::Ordering::Greater
        );
    }

    #[test]
    fn a_dance_a_passer_merged_with_for_a_while_is_read() {
        // A passer slowly overtakes the dancer along the square's bottom
        // side (2.5 px a frame to its 2): for as long as their boxes overlap,
        // the mask holds one blob around both, and the path that coasts the
        // dancer's side of it never comes within the meeting radius of the
        // one that takes it.
        let n = 240;
        let config = PathConfig::default();
        let drone = |p| sized_blob(p, [10, 6], 200);
        let mut det = Detections::default();
        for i in 0..n {
            let dancer = drone(square(i, n));
            let passer_x = 160.0 - 2.5 * (i as f64 - 150.0);
            let mut frame = vec![dancer];
            if (10.0..630.0).contains(&passer_x) {
                let passer = drone([passer_x, 224.0]);
                if (dancer.centroid[0] - passer_x).abs() < 20.0 {
                    let both = dancer.merge(&passer);
                    let [x0, y0, x1, y1] = both.bounds;
                    frame = vec![Blob {
                        centroid: [0.5 * (x0 + x1) as f64, 0.5 * (y0 + y1) as f64],
                        ..both
                    }];
                } else {
                    frame.push(passer);
                }
            }
            det.push(Some(&frame), &config);
        }
        decided(&det, Pattern::Rectangle);
    }

    #[test]
    fn a_path_knows_how_big_its_object_looked() {
        let config = PathConfig::default();
        let mut det = Detections::default();
        for i in 0..40 {
            // Seen every other frame: the frames between are coasted.
            let seen = [blob([100.0 + 2.0 * f64::from(i), 80.0])];
            det.push((i % 2 == 0).then_some(&seen[..]), &config);
        }
        let path = &best_paths(&det, &config)[0];
        // The test blob's bounds are 7 × 5 pixels.
        assert!(
            path.points
                .iter()
                .filter(|p| p.visible)
                .all(|p| p.span == 7.0)
        );
        assert!(
            path.points
                .iter()
                .filter(|p| !p.visible)
                .all(|p| p.span == 0.0)
        );
        assert!(path.points.iter().any(|p| !p.visible));
    }

    #[test]
    fn nothing_seen_is_none() {
        let config = PathConfig::default();
        let mut det = Detections::default();
        for _ in 0..50 {
            det.push(None, &config);
        }
        let d = shapes_of(&det, &config, &ClassifierConfig::default());
        assert_eq!(d.classification.pattern, Pattern::None);
        assert!(d.path.is_none());
    }

    /// A far drone's blob, `[x0, y0, x1, y1]`, as the mask shows it.
    fn boxed(bounds: [usize; 4]) -> Blob {
        let [x0, y0, x1, y1] = bounds;
        Blob {
            centroid: [0.5 * (x0 + x1) as f64, 0.5 * (y0 + y1) as f64],
            area: (x1 - x0 + 1) * (y1 - y0 + 1),
            bounds,
            clipped: false,
        }
    }

    #[test]
    fn the_ends_of_a_drone_either_side_of_a_pillar_are_one_drone() {
        // A 31 px wide, 5 px tall drone with a pillar over x 341..351.
        let (left, right) = (boxed([330, 153, 340, 156]), boxed([352, 154, 360, 157]));
        let whole = pieces_joined(&left, &right).expect("joined");
        assert_eq!(whole.bounds, [330, 153, 360, 157]);
        assert_eq!(
            whole.centroid,
            [345.0, 155.0],
            "the box's middle, not the pixels'"
        );
        assert_eq!(whole.area, left.area + right.area);
        // Either way round, and across a lying occluder too.
        assert!(pieces_joined(&right, &left).is_some());
        assert!(pieces_joined(&boxed([100, 40, 104, 50]), &boxed([101, 58, 104, 70])).is_some());
    }

    #[test]
    fn what_could_not_be_one_drone_is_not_joined() {
        let end = boxed([330, 153, 340, 156]);
        // Two drones side by side: together far wider than a drone that tall.
        assert!(pieces_joined(&end, &boxed([372, 153, 382, 156])).is_none());
        // Not side by side: different rows, or one much taller.
        assert!(pieces_joined(&end, &boxed([350, 162, 356, 166])).is_none());
        assert!(pieces_joined(&end, &boxed([350, 150, 356, 165])).is_none());
        // An end at the edge of the picture says nothing of where the rest is.
        let clipped = Blob {
            clipped: true,
            ..boxed([352, 154, 360, 157])
        };
        assert!(pieces_joined(&end, &clipped).is_none());
    }

    #[test]
    fn a_drone_seen_in_pieces_behind_a_pillar_is_followed_whole() {
        // A 30 px wide drone flies right at 1 px a frame; over x 200..215 a
        // pillar hides its middle, and the mask shows its two ends, each of
        // them sometimes too faint to be seen.
        let config = PathConfig::default();
        let mut det = Detections::default();
        let mut both_ends = Vec::new();
        let centre = |i: usize| 120.0 + i as f64;
        for i in 0..160 {
            let (x0, x1) = (120 + i - 15, 120 + i + 15);
            let blobs: Vec<Blob> = if x1 < 200 || x0 > 215 {
                vec![boxed([x0, 100, x1, 104])]
            } else {
                let mut ends = Vec::new();
                if x0 < 200 && i % 7 != 3 {
                    ends.push(boxed([x0, 100, 199.min(x1), 104]));
                }
                if x1 > 215 && i % 5 != 1 {
                    ends.push(boxed([216.max(x0), 100, x1, 104]));
                }
                if ends.len() == 2 {
                    both_ends.push(i);
                }
                ends
            };
            det.push(Some(&blobs), &config);
        }
        assert!(both_ends.len() >= 8, "the test sees the drone in pieces");
        let path = &best_paths(&det, &config)[0];
        for &i in &both_ends {
            let p = path.at(i as u64).expect("followed behind the pillar");
            assert!(
                p.visible && (p.x - centre(i)).abs() < 1.0,
                "frame {i}: {p:?}"
            );
            assert_eq!(p.span, 31.0, "frame {i}: seen whole");
        }
    }
}
