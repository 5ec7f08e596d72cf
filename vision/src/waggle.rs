//! Reading a waggle dance from a tracked path: the runs' direction (the bearing)
//! and duration (the distance), averaged over the runs seen, outliers dropped.
//!
//! A run is where the path swings at about the waggle rate while it moves along
//! a straight line. The path less its slow part (a Gaussian low-pass that removes
//! the swing) goes through a lock-in at the nominal rate over a Hann window two
//! swings long (blind to the constant and linear residues the loops leave),
//! which finds the stretches of swinging. Each stretch is fitted in pieces with
//! a line flown at constant speed plus a sinusoid, and the pieces that fit are
//! joined into the run's line: its direction is the run's. Two stretches that
//! are pieces of one run (a pillar hid its middle) are joined along the chord
//! between them.
//!
//! Each run's moment is when its line passes the dance's centre. Runs repeat
//! every `run + loop` seconds and the loop's duration is the protocol's, so the
//! run's duration is read from the period between those moments: a precise
//! clock, since a crossing happens at full speed, whereas where a run starts and
//! ends is blurred by the turns into and out of the loops.

use crate::linear::least_squares;
use crate::trajectory::{TrackPoint, smoothed_open};

/// What the decoder assumes about the dance (the protocol's constants) and the
/// video.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaggleConfig {
    pub frame_rate: f64,
    /// The waggle's nominal rate, Hz.
    pub waggle_hz: f64,
    /// Each return loop's duration, seconds.
    pub loop_seconds: f64,
    /// The longest run the dancers' protocol flies, seconds, with room for
    /// timing error: a longer period between runs seen is runs unseen between
    /// them, and a reading past it names no place the protocol can.
    pub longest_run_s: f64,
    /// The least waggle amplitude believed, pixels (below it, tracker noise)...
    pub min_amplitude_px: f64,
    /// ...and as a share of the dance's extent (a drone's jitter on a big
    /// pattern is not a waggle).
    pub min_amplitude_share: f64,
    /// A run's length over the swing's full width (out and back): how long a
    /// run lasts can be judged from its speed and its swing's size, roughly
    /// (a flown swing falls short), whatever the distance.
    pub run_per_swing: f64,
    /// Runs needed for a reading (a period needs two).
    pub min_runs: usize,
    /// A run whose direction is farther than this from the runs' median is
    /// dropped, degrees.
    pub outlier_deg: f64,
}

impl Default for WaggleConfig {
    fn default() -> Self {
        Self {
            frame_rate: 30.0,
            waggle_hz: 0.8,
            loop_seconds: 4.0,
            // The mission protocol's 60 m run (25.5 s) and a tenth.
            longest_run_s: 28.05,
            min_amplitude_px: 1.2,
            min_amplitude_share: 0.025,
            // The protocol's: a 1.2 m run, a 0.2 m swing.
            run_per_swing: 1.2 / 0.2,
            min_runs: 2,
            outlier_deg: 20.0,
        }
    }
}

/// One run as seen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Run {
    /// Frames (from the path's start) where the waggle was seen.
    pub first: usize,
    pub last: usize,
    /// Clockwise from up in the canvas, degrees.
    pub direction_deg: f64,
    /// When the slow path crossed the dance's centre, seconds from the path's start.
    pub crossing_s: f64,
    /// The waggle's amplitude, pixels.
    pub amplitude_px: f64,
    /// Where the run's line was at its middle frame, and its speed along it,
    /// pixels (per frame).
    pub middle_px: [f64; 2],
    pub speed_px: f64,
    /// What the fit left unexplained, pixels (RMS).
    pub residual_px: f64,
    /// Its say in the bearing: the frames fitted times the waggle's
    /// signal-to-residual ratio, squared.
    pub weight: f64,
    /// Dropped as an outlier.
    pub outlier: bool,
}

/// A decoded waggle dance.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Reading {
    /// The runs' direction, clockwise from up (gravity's, when the canvas's tilt
    /// was known), 0..360 degrees.
    pub bearing_deg: f64,
    /// The standard deviation of the kept runs' directions, degrees.
    pub bearing_spread_deg: f64,
    /// The run's duration, seconds (the period less the loop).
    pub run_seconds: f64,
    /// The standard deviation of the periods between kept runs, seconds.
    pub run_seconds_spread: f64,
    /// Runs kept (outliers dropped).
    pub runs_seen: usize,
    /// 0..1, from the runs' number and agreement.
    pub confidence: f64,
    pub runs: Vec<Run>,
}

/// Why a path gave no reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotRead {
    /// Too few runs swing along straight lines: no waggle dance.
    NoRuns,
    /// Three runs or more were seen, but too few of them agree (in swing,
    /// direction, line) for a reading: a waggle dance perhaps, but not one to
    /// act on, and no clean shape either.
    Disagree,
}

/// Reads a waggle dance from `points` (one per frame, canvas pixels). `tilt` is
/// how far the canvas's up is turned clockwise from gravity's, radians: the
/// roll (right side down) of the camera when the canvas's first frame was taken,
/// 0 for a level one. `None`: no reading (see [`read`] for why).
pub fn decode(points: &[TrackPoint], tilt: f64, config: &WaggleConfig) -> Option<Reading> {
    read(points, tilt, config).ok()
}

/// [`decode`], saying why when there is no reading.
pub fn read(points: &[TrackPoint], tilt: f64, config: &WaggleConfig) -> Result<Reading, NotRead> {
    let fps = config.frame_rate;
    let period_frames = fps / config.waggle_hz;
    let points = &without_pieces(points);
    let seen: Vec<bool> = points.iter().map(|p| p.visible).collect();
    let filled = fill_gaps(points).ok_or(NotRead::NoRuns)?;
    if (filled.len() as f64) < 3.0 * period_frames {
        return Err(NotRead::NoRuns);
    }
    let fine = smoothed_open(&filled, 1.0);
    let slow = smoothed_open(&fine, 0.45 * period_frames);
    let rest: Vec<[f64; 2]> = fine
        .iter()
        .zip(&slow)
        .map(|(p, s)| [p[0] - s[0], p[1] - s[1]])
        .collect();
    let extent = extent_of(&slow);
    let floor = config
        .min_amplitude_px
        .max(config.min_amplitude_share * extent);
    let wobble = lock_in(&rest, period_frames);
    let mut runs = find_runs(&wobble, &fine, &seen, &slow, floor, period_frames, fps);
    if runs.len() < config.min_runs {
        return Err(NotRead::NoRuns);
    }
    keep_the_largest_agreement(&mut runs, config.outlier_deg, config.loop_seconds);
    let kept: Vec<Run> = runs.iter().filter(|r| !r.outlier).copied().collect();
    if kept.len() < config.min_runs {
        // Two stretches that merely look like runs happen by chance on a
        // jittery loop (a shape's sides, a swaying picture); three do not.
        return Err(if runs.len() >= 3 {
            NotRead::Disagree
        } else {
            NotRead::NoRuns
        });
    }
    let beat = beat_of(&runs, &slow, &seen, fps, config).ok_or(NotRead::NoRuns)?;
    // A run off the beat is no run of this dance (a loop's stretch seen
    // waggling): it is dropped, and the bearing is read without it.
    for (r, on) in runs.iter_mut().zip(&beat.on) {
        r.outlier |= !on;
    }
    let kept: Vec<Run> = runs.iter().filter(|r| !r.outlier).copied().collect();
    let (period, period_spread) = (beat.period, beat.spread);
    let (bearing, spread) =
        circular_mean_and_spread(kept.iter().map(|r| (r.direction_deg, r.weight)));
    let run_seconds = period - config.loop_seconds;
    if run_seconds <= 0.0 || run_seconds > config.longest_run_s {
        return Err(NotRead::NoRuns);
    }
    let confidence = (0.5 + 0.5 * ((kept.len() as f64 - 1.0) / 3.0).min(1.0))
        * (1.0 - spread / config.outlier_deg).clamp(0.0, 1.0).sqrt()
        * (1.0 - period_spread / period).clamp(0.0, 1.0);
    Ok(Reading {
        bearing_deg: (bearing + tilt.to_degrees()).rem_euclid(360.0),
        bearing_spread_deg: spread,
        run_seconds,
        run_seconds_spread: period_spread,
        runs_seen: kept.len(),
        confidence,
        runs,
    })
}

/// How much faster than the dance mostly moves a run may be flown. A waggle
/// dance's runs are its slow part (1.2 m in 2.7 s or more, the loops 2.5 m in
/// 4 s), so a swinging stretch flown faster is a loop's curve (or the camera's
/// sway over one). On the field development seeds, 5 of 96 runs were flown
/// faster than 1.4 times the dance's median speed, and 62 of 77 swinging
/// stretches that were no runs.
const MAX_RUN_SPEED: f64 = 1.4;

/// The median speed of the slow path between the first stretch's start and the
/// last one's end (the dance, without the hovering before and after it), pixels
/// per frame; 0 with no stretch.
fn dance_speed(stretches: &[Stretch], slow: &[[f64; 2]]) -> f64 {
    let (Some(first), Some(last)) = (stretches.first(), stretches.last()) else {
        return 0.0;
    };
    let dance = &slow[first.first..=last.last.min(slow.len() - 1)];
    true_median(
        dance
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])),
    )
}

/// [`drop_outliers`], from each run's point of view in turn: the runs pointing
/// or swinging unlike that run are dropped before the rest are judged. Of those
/// outcomes, and of [`drop_outliers`] on all the runs, the one that keeps the
/// most runs is taken (then the most weight). The medians that judge outliers
/// are only as good as the runs they are taken over: beside a pillar and a
/// crossing drone, stretches that are no runs can outnumber the runs, and their
/// medians then drop every true one (field development seed 6).
fn keep_the_largest_agreement(runs: &mut [Run], outlier_deg: f64, loop_seconds: f64) {
    let outcome = |seed: Option<&Run>| {
        let mut trial = runs.to_vec();
        if let Some(s) = seed {
            for r in &mut trial {
                r.outlier |= angle_between(r.direction_deg, s.direction_deg) > outlier_deg
                    || swing_unlike(r.amplitude_px, s.amplitude_px);
            }
        }
        drop_outliers(&mut trial, outlier_deg, loop_seconds);
        let score = (
            kept(&trial).count(),
            kept(&trial).map(|r| r.weight).sum::<f64>(),
        );
        (score, trial)
    };
    let better = |a: &(usize, f64), b: &(usize, f64)| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1));
    let mut best = outcome(None);
    for seed in runs.iter() {
        let trial = outcome(Some(seed));
        if better(&trial.0, &best.0).is_gt() {
            best = trial;
        }
    }
    runs.copy_from_slice(&best.1);
}

/// Marks the runs a recruit would ignore: of two passing the middle within a
/// loop's time, the less well seen; those swinging much wider or narrower than
/// the others (one dancer at one distance swings alike on every run; a loop's
/// curve or another drone's path that passed for a run does not); those pointing
/// farther than `outlier_deg` from the runs' median direction, and those off the
/// line the others share (every run of a dance passes through its middle; a
/// stretch of a loop that passed for a run lies a loop's width to the side) by
/// more than half a run's length. Two runs, with no third to side with either,
/// must agree more closely: within half of `outlier_deg`, and a swing width no
/// more than `SWING_RATIO` apart.
fn drop_outliers(runs: &mut [Run], outlier_deg: f64, loop_seconds: f64) {
    // Two runs cannot pass the middle within a loop's time of each other: one
    // is a loop's stretch (or a piece of the other); keep the better seen.
    // (Among the runs not dropped already.)
    let mut previous: Option<usize> = None;
    for i in 0..runs.len() {
        if runs[i].outlier {
            continue;
        }
        match previous {
            Some(p) if runs[i].crossing_s - runs[p].crossing_s < loop_seconds => {
                if runs[p].weight < runs[i].weight {
                    runs[p].outlier = true;
                    previous = Some(i);
                } else {
                    runs[i].outlier = true;
                }
            }
            _ => previous = Some(i),
        }
    }
    drop_unlike_swings(runs);
    let candidates: Vec<f64> = kept(runs).map(|r| r.direction_deg).collect();
    let median = circular_median(candidates.iter().copied());
    let limit = if candidates.len() == 2 {
        outlier_deg / 2.0
    } else {
        outlier_deg
    };
    for r in runs.iter_mut() {
        r.outlier |= angle_between(r.direction_deg, median) > limit;
    }
    if candidates.len() == 2 && kept(runs).count() < 2 {
        // The two disagree: neither is believed over the other.
        runs.iter_mut().for_each(|r| r.outlier = true);
        return;
    }
    let along: Vec<&Run> = kept(runs).collect();
    if along.len() < 2 {
        return;
    }
    let line = RunsLine::of(&along, median);
    // Two runs' mean middle lies halfway between them: each is then held to half
    // of the distance between their lines.
    let allowed = if along.len() == 2 {
        line.run_length / 4.0
    } else {
        line.run_length / 2.0
    };
    for r in runs.iter_mut().filter(|r| !r.outlier) {
        r.outlier = line.off(r.middle_px) > allowed;
    }
}

/// The line a dance's runs share: through their median middle, along a
/// direction; with their median length, pixels.
struct RunsLine {
    centre: [f64; 2],
    /// The direction, a unit vector (image y grows downwards: (sin, -cos)).
    along: [f64; 2],
    run_length: f64,
}

impl RunsLine {
    fn of(runs: &[&Run], direction_deg: f64) -> Self {
        let middle = |k: usize| true_median(runs.iter().map(|r| r.middle_px[k]));
        let a = direction_deg.to_radians();
        Self {
            centre: [middle(0), middle(1)],
            along: [a.sin(), -a.cos()],
            run_length: true_median(runs.iter().map(|r| r.speed_px * (r.last - r.first) as f64)),
        }
    }

    /// How far `p` lies off the line, pixels.
    fn off(&self, p: [f64; 2]) -> f64 {
        self.side(p).abs()
    }

    /// How far `p` lies off the line, pixels, positive on one side and
    /// negative on the other.
    fn side(&self, p: [f64; 2]) -> f64 {
        let [u, v] = self.along;
        (p[0] - self.centre[0]) * v - (p[1] - self.centre[1]) * u
    }
}

/// How much wider one run's swing may look than another's of the same dance.
/// On the field development seeds the runs of one dance swing within 1.5 times
/// of their median; the stretches of loops and crossing drones that passed for
/// runs, 1.9 times and more.
const SWING_RATIO: f64 = 1.7;

/// Marks the runs whose swing is more than `SWING_RATIO` wider or narrower than
/// the runs' median; of two that far apart, both (neither is the dance's).
fn drop_unlike_swings(runs: &mut [Run]) {
    let amplitudes: Vec<f64> = kept(runs).map(|r| r.amplitude_px).collect();
    if amplitudes.len() < 2 {
        return;
    }
    if amplitudes.len() == 2 {
        if swing_unlike(amplitudes[0], amplitudes[1]) {
            runs.iter_mut().for_each(|r| r.outlier = true);
        }
        return;
    }
    let median = true_median(amplitudes.iter().copied());
    for r in runs.iter_mut().filter(|r| !r.outlier) {
        r.outlier = (r.amplitude_px / median).ln().abs() > SWING_RATIO.ln();
    }
}

/// Whether two swings, pixels, are more than `SWING_RATIO` apart.
fn swing_unlike(a: f64, b: f64) -> bool {
    a.max(b) / a.min(b) > SWING_RATIO
}

fn kept(runs: &[Run]) -> impl Iterator<Item = &Run> {
    runs.iter().filter(|r| !r.outlier)
}

/// The median, the mean of the middle two for an even count (0 for none).
fn true_median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// A point seen this much smaller than the dancer mostly looks is a piece of
/// it: the rest is behind a pillar, or lost against the background. Its centre
/// is not the dancer's, and the jump of up to half the dancer's width as it goes
/// behind passes for a swing, or breaks one; a pillar in front of part of the
/// dance was behind most of the field evaluation's misses.
const PIECE_SPAN: f64 = 0.6;

/// `points` with the pieces (see [`PIECE_SPAN`]) taken for unseen: the decoder
/// bridges them as it bridges any gap, and reads a run from what was seen of
/// it whole either side.
fn without_pieces(points: &[TrackPoint]) -> Vec<TrackPoint> {
    let typical = true_median(
        points
            .iter()
            .filter(|p| p.visible && p.span > 0.0)
            .map(|p| p.span),
    );
    points
        .iter()
        .map(|p| TrackPoint {
            visible: p.visible && !(p.span > 0.0 && p.span < PIECE_SPAN * typical),
            ..*p
        })
        .collect()
}

/// The visible points with the gaps between them bridged by straight lines;
/// `None` with fewer than two visible.
fn fill_gaps(points: &[TrackPoint]) -> Option<Vec<[f64; 2]>> {
    let seen: Vec<usize> = (0..points.len()).filter(|&i| points[i].visible).collect();
    let (&first, &last) = (seen.first()?, seen.last()?);
    if first == last {
        return None;
    }
    let mut out = Vec::with_capacity(points.len());
    for w in seen.windows(2) {
        let (a, b) = (&points[w[0]], &points[w[1]]);
        let n = (w[1] - w[0]) as f64;
        for k in 0..w[1] - w[0] {
            let t = k as f64 / n;
            out.push([a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t]);
        }
    }
    out.push([points[last].x, points[last].y]);
    // Frame numbers stay those of the path: pad the lead with its first point.
    let mut padded = vec![[points[first].x, points[first].y]; first];
    padded.extend(out);
    Some(padded)
}

fn extent_of(points: &[[f64; 2]]) -> f64 {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (hi[0] - lo[0]).hypot(hi[1] - lo[1])
}

/// Per frame, the oscillation's amplitude (pixels, along its main axis) at
/// `period` frames, over a Hann window two periods long.
fn lock_in(rest: &[[f64; 2]], period: f64) -> Vec<f64> {
    let half = period.round() as i64;
    let taps: Vec<(f64, f64, f64)> = (-half..=half)
        .map(|k| {
            let hann = 0.5 + 0.5 * (std::f64::consts::PI * k as f64 / half as f64).cos();
            let phase = std::f64::consts::TAU * k as f64 / period;
            (hann, hann * phase.cos(), hann * phase.sin())
        })
        .collect();
    // A unit sinusoid through the window gives Σ hann·cos² = Σ hann / 2.
    let total: f64 = taps.iter().map(|t| t.0).sum();
    let gain = total / 2.0;
    let n = rest.len() as i64;
    let mut amplitude = vec![0.0; rest.len()];
    for i in 0..n {
        // In-phase and quadrature, per axis; near the path's ends, over the part
        // of the window that exists (a dance may start as the path does).
        let mut iq = [[0.0f64; 2]; 2];
        let mut weight = 0.0;
        for (j, &(hann, c, s)) in taps.iter().enumerate() {
            let Some(r) = usize::try_from(i + j as i64 - half)
                .ok()
                .and_then(|k| rest.get(k))
            else {
                continue;
            };
            weight += hann;
            for k in 0..2 {
                iq[0][k] += c * r[k];
                iq[1][k] += s * r[k];
            }
        }
        let gain = gain * weight / total;
        amplitude[i as usize] = main_amplitude(iq[0], iq[1]) / gain;
    }
    amplitude
}

/// A 2-D sinusoid's amplitude along its main axis, from its in-phase and
/// quadrature parts (each an `[x, y]` vector): the larger singular value of the
/// 2×2 matrix they make.
fn main_amplitude(in_phase: [f64; 2], quadrature: [f64; 2]) -> f64 {
    let (xx, xy, yy) = (
        in_phase[0].powi(2) + quadrature[0].powi(2),
        in_phase[0] * in_phase[1] + quadrature[0] * quadrature[1],
        in_phase[1].powi(2) + quadrature[1].powi(2),
    );
    (0.5 * (xx + yy) + (0.25 * (xx - yy).powi(2) + xy * xy).sqrt())
        .max(0.0)
        .sqrt()
}

/// The stretches of waggling: the lock-in's amplitude above `floor` for at
/// least half a period, each then fitted with a run's model (see [`fit_run`]),
/// and the pieces of one run joined (see [`joined_across_gaps`]).
fn find_runs(
    wobble: &[f64],
    fine: &[[f64; 2]],
    seen: &[bool],
    slow: &[[f64; 2]],
    floor: f64,
    period: f64,
    fps: f64,
) -> Vec<Run> {
    let n = fine.len();
    let mut stretches = Vec::new();
    let mut i = 0;
    while i < n {
        if wobble[i] < floor {
            i += 1;
            continue;
        }
        let first = i;
        while i < n && wobble[i] >= floor {
            i += 1;
        }
        // The lock-in's window blurs a run's ends outwards by up to a period;
        // where the amplitude is above half its peak is about the run itself.
        let peak = wobble[first..i].iter().copied().fold(0.0, f64::max);
        let above = |k: &usize| wobble[*k] >= 0.5 * peak;
        let (Some(first), Some(last)) = ((first..i).find(above), (first..i).rev().find(above))
        else {
            continue;
        };
        if ((last - first) as f64) < 0.5 * period {
            continue;
        }
        // Fit inside that, away from the turns into the loops.
        let trim = (0.3 * period) as usize;
        if last - first <= 2 * trim + period as usize / 2 {
            continue;
        }
        let (lo, hi) = (first + trim, last - trim);
        let Some(fit) = fit_pieces(fine, seen, lo, hi, period, floor) else {
            continue;
        };
        // A run seen for under a swing says little of its direction.
        if ((last - first) as f64) < 0.8 * period {
            continue;
        }
        stretches.push(Stretch { first, last, fit });
    }
    // Stretches flown faster than `MAX_RUN_SPEED` times the dance are no runs
    // (nor pieces of one).
    let fastest = MAX_RUN_SPEED * dance_speed(&stretches, slow);
    stretches.retain(|s| s.fit.velocity[0].hypot(s.fit.velocity[1]) <= fastest);
    let stretches = joined_across_gaps(stretches, slow, seen);
    let (mut runs, fits): (Vec<Run>, Vec<RunLine>) = stretches
        .into_iter()
        .map(|Stretch { first, last, fit }| {
            let run = Run {
                first,
                last,
                // Image y grows downwards: clockwise from up is atan2(x, -y).
                direction_deg: fit.velocity[0]
                    .atan2(-fit.velocity[1])
                    .to_degrees()
                    .rem_euclid(360.0),
                crossing_s: 0.0,
                amplitude_px: fit.waggle,
                middle_px: fit.middle,
                speed_px: fit.velocity[0].hypot(fit.velocity[1]),
                residual_px: fit.rms,
                // The ratio capped: a short stretch fitted almost exactly (few
                // points) must not outweigh whole runs.
                weight: fit.frames * (fit.waggle / fit.rms.max(0.1)).powi(2).min(25.0),
                outlier: false,
            };
            (run, fit)
        })
        .unzip();
    set_crossings(&mut runs, &fits, fps);
    runs
}

/// A stretch of waggling fitted as a run: frames from the path's start.
struct Stretch {
    first: usize,
    last: usize,
    fit: RunLine,
}

/// How far off the line two pieces of a run make the dancer may be seen
/// between them, in swings (the swing's amplitude): on the line, swinging (or
/// its swing hidden in noise or cut by a pillar), it is still flying the run;
/// a return loop takes it a loop's width to the side.
const OFF_THE_LINE_SWINGS: f64 = 2.5;

/// How far a piece of a run may point from the line it makes with the other
/// piece, radians. A piece seen beside a pillar is short and its ends turn into
/// the loops, so its own direction is rough; the pieces of a run and the next
/// one's start, either side of a return loop, point back along the line they
/// make (the loop returns the dancer to where the runs start).
const JOIN_ANGLE: f64 = std::f64::consts::FRAC_PI_3;

/// How much faster or slower than its pieces the line between them may be
/// flown: a run's two pieces are one flight at one speed; the start of a run
/// and the end of the next one are a loop and a run more apart in time.
const JOIN_SPEED_RATIO: f64 = 2.0;

/// The stretches with each pair that are pieces of one run joined: cut by a
/// pillar, or by a swing lost in noise. They swing alike, each heads along the
/// line from the first to the second at about its speed, and wherever the
/// dancer was seen between them it was on that line. Their line is then that
/// chord, better read than either piece's: on the development seeds a far
/// dancer's runs seen only either side of a pillar, 2 s each, pointed up to 50°
/// off their line.
fn joined_across_gaps(stretches: Vec<Stretch>, slow: &[[f64; 2]], seen: &[bool]) -> Vec<Stretch> {
    let mut out: Vec<Stretch> = Vec::with_capacity(stretches.len());
    for b in stretches {
        let Some(a) = out.last() else {
            out.push(b);
            continue;
        };
        match joined(a, &b, slow, seen) {
            Some(j) => *out.last_mut().expect("a stretch was there") = j,
            None => out.push(b),
        }
    }
    out
}

fn joined(a: &Stretch, b: &Stretch, slow: &[[f64; 2]], seen: &[bool]) -> Option<Stretch> {
    let (fa, fb) = (&a.fit, &b.fit);
    if swing_unlike(fa.waggle, fb.waggle) {
        return None;
    }
    let frames = fb.centre - fa.centre;
    if frames <= 0.0 {
        return None;
    }
    let chord = [
        (fb.middle[0] - fa.middle[0]) / frames,
        (fb.middle[1] - fa.middle[1]) / frames,
    ];
    let speed = chord[0].hypot(chord[1]);
    let along = |v: [f64; 2]| {
        let own = v[0].hypot(v[1]);
        let cos = (v[0] * chord[0] + v[1] * chord[1]) / (own * speed);
        cos >= JOIN_ANGLE.cos()
            && own <= JOIN_SPEED_RATIO * speed
            && speed <= JOIN_SPEED_RATIO * own
    };
    if !(speed > 0.0 && along(fa.velocity) && along(fb.velocity)) {
        return None;
    }
    let reach = OFF_THE_LINE_SWINGS * fa.waggle.max(fb.waggle);
    let off_the_line = (a.last + 1..b.first).any(|k| {
        seen.get(k).copied().unwrap_or(false) && {
            let p = slow[k];
            let d = [p[0] - fa.middle[0], p[1] - fa.middle[1]];
            (d[0] * chord[1] - d[1] * chord[0]).abs() / speed > reach
        }
    });
    if off_the_line {
        return None;
    }
    let total = fa.frames + fb.frames;
    let mean = |x: f64, y: f64| (x * fa.frames + y * fb.frames) / total;
    let centre = mean(fa.centre, fb.centre);
    let t = centre - fa.centre;
    Some(Stretch {
        first: a.first,
        last: b.last,
        fit: RunLine {
            centre,
            middle: [fa.middle[0] + chord[0] * t, fa.middle[1] + chord[1] * t],
            velocity: chord,
            waggle: mean(fa.waggle, fb.waggle),
            rms: mean(fa.rms, fb.rms),
            frames: total,
        },
    })
}

/// A run as a whole: the straight line it was flown along.
#[derive(Debug, Clone, Copy)]
struct RunLine {
    /// A frame on the line (its pieces' weighted middle)...
    centre: f64,
    /// ...where the line is then, pixels...
    middle: [f64; 2],
    /// ...and the speed along it, pixels per frame.
    velocity: [f64; 2],
    /// The waggle's amplitude and the fits' residual, pixels (RMS), averaged
    /// over the pieces kept.
    waggle: f64,
    rms: f64,
    /// Frames in the pieces kept.
    frames: f64,
}

/// Fits a run in pieces of about two swings (a flown run wanders, and its swing
/// drifts in phase, over many seconds), keeps the pieces that fit (a waggle above
/// `floor`, a residual under half of it) and joins them into one line: a
/// straight line through the pieces' middles against time. `None` unless the
/// pieces kept cover half the run.
fn fit_pieces(
    fine: &[[f64; 2]],
    seen: &[bool],
    lo: usize,
    hi: usize,
    period: f64,
    floor: f64,
) -> Option<RunLine> {
    let span = hi - lo + 1;
    let count = ((span as f64 / (2.5 * period)).round() as usize).max(1);
    let size = span / count;
    let kept: Vec<(f64, RunFit)> = (0..count)
        .filter_map(|i| {
            let (a, b) = (
                lo + i * size,
                if i + 1 == count {
                    hi
                } else {
                    lo + (i + 1) * size - 1
                },
            );
            // A run fitted in pieces follows its wander piece by piece; one
            // fitted whole may bow (see `fit_run`).
            let fit = fit_run(fine, seen, a, b, period, count == 1)?;
            (fit.waggle >= floor && fit.straight).then_some(((b - a + 1) as f64, fit))
        })
        .collect();
    let frames: f64 = kept.iter().map(|(n, _)| n).sum();
    if frames < 0.5 * span as f64 {
        return None;
    }
    let mean =
        |f: &dyn Fn(&(f64, RunFit)) -> f64| kept.iter().map(|k| k.0 * f(k)).sum::<f64>() / frames;
    let waggle = mean(&|(_, f)| f.waggle);
    let rms = mean(&|(_, f)| f.rms);
    if kept.len() == 1 {
        let f = kept[0].1;
        return Some(RunLine {
            centre: f.centre,
            middle: f.middle,
            velocity: f.velocity,
            waggle,
            rms,
            frames,
        });
    }
    // Weighted least squares of the middles on their frames, per axis.
    let centre = mean(&|(_, f)| f.centre);
    let middle = [mean(&|(_, f)| f.middle[0]), mean(&|(_, f)| f.middle[1])];
    let spread = mean(&|(_, f)| (f.centre - centre).powi(2));
    let slope = |k: usize| mean(&|(_, f)| (f.centre - centre) * (f.middle[k] - middle[k])) / spread;
    Some(RunLine {
        centre,
        middle,
        velocity: [slope(0), slope(1)],
        waggle,
        rms,
        frames,
    })
}

/// A run's model fitted to its points: a straight line flown at constant speed
/// (or a slightly bowed one, see [`fit_run`]) plus a sinusoid across it.
#[derive(Debug, Clone, Copy)]
struct RunFit {
    /// The frame the model's time counts from (the fit's middle)...
    centre: f64,
    omega: f64,
    /// ...and its coefficients of `[1, t, t², sin ωt, cos ωt]` per axis (`t²`
    /// 0 for a straight run).
    x: [f64; 5],
    y: [f64; 5],
    /// Where the line is at the centre frame, pixels...
    middle: [f64; 2],
    /// ...and its velocity, pixels per frame.
    velocity: [f64; 2],
    /// The sinusoid's amplitude along its main axis, pixels.
    waggle: f64,
    /// What the model leaves unexplained is under half the waggle (RMS).
    straight: bool,
    /// That residual, pixels (RMS).
    rms: f64,
}

impl RunFit {
    fn at(&self, k: usize) -> [f64; 2] {
        let t = k as f64 - self.centre;
        let row = [
            1.0,
            t,
            t * t,
            (self.omega * t).sin(),
            (self.omega * t).cos(),
        ];
        let dot = |c: &[f64; 5]| (0..5).map(|i| c[i] * row[i]).sum::<f64>();
        [dot(&self.x), dot(&self.y)]
    }
}

/// Least squares of `points[from..=to]` on `[1, t, sin ωt, cos ωt]` per axis,
/// with ω searched over 0.75 to 1.25 times the nominal rate (a run holds a whole
/// number of half swings, so its rate differs from the nominal one), coarsely
/// and then finely around the best: over a long run, a rate 1 % off drifts by a
/// quarter swing.
///
/// A run the straight line leaves more than half its swing unexplained is
/// fitted again bowed (a `t²` term per axis), if it `may_bow`: a flown run sags
/// and drifts while the drone leans (the demo's forager, 0.5 m in altitude over
/// a 4.7 s run). Its direction is then its tangent at the middle, which for a
/// parabola is its chord's. Only then: the extra term would take up part of a
/// short, straight run's swing, and spread the bearings read (field
/// development seed 2). And only for a run fitted whole: a piece of a long one
/// that will not fit straight is mostly its turn into a loop (on field test
/// seed 18, bowed pieces turned two dances' last runs by 17° and 37°).
fn fit_run(
    points: &[[f64; 2]],
    seen: &[bool],
    from: usize,
    to: usize,
    period: f64,
    may_bow: bool,
) -> Option<RunFit> {
    if to <= from + 8 || to >= points.len() {
        return None;
    }
    let search = |bowed: bool| {
        let nominal = std::f64::consts::TAU / period;
        let at = |omega| fit_at(points, seen, from, to, omega, bowed);
        let mut best = (0..=10)
            .filter_map(|k| at(nominal * (0.75 + 0.05 * k as f64)))
            .min_by(|a, b| a.0.total_cmp(&b.0))?;
        for k in -10..=10 {
            if let Some(fit) =
                at(best.1.omega * (1.0 + 0.0025 * f64::from(k))).filter(|f| f.0 < best.0)
            {
                best = fit;
            }
        }
        Some(best.1)
    };
    let line = search(false)?;
    if line.straight || !may_bow {
        return Some(line);
    }
    Some(search(true).filter(|bowed| bowed.straight).unwrap_or(line))
}

/// The fit at one rate, straight or `bowed`, with its mean squared residual.
/// Only the frames `seen` are fitted: a gap bridged by a straight line has no
/// swing, and the line's ends, at two phases of it, would turn the run.
fn fit_at(
    points: &[[f64; 2]],
    seen: &[bool],
    from: usize,
    to: usize,
    omega: f64,
    bowed: bool,
) -> Option<(f64, RunFit)> {
    let fitted = || (from..=to).filter(|&k| seen.get(k).copied().unwrap_or(false));
    let n = fitted().count();
    if n < MIN_FITTED {
        return None;
    }
    let centre = (from + to) as f64 / 2.0;
    let wave = |k: usize| {
        let t = k as f64 - centre;
        (t, (omega * t).sin(), (omega * t).cos())
    };
    let [x, y] = if bowed {
        least_squares(fitted().map(|k| {
            let (t, s, c) = wave(k);
            ([1.0, t, t * t, s, c], points[k])
        }))?
    } else {
        // A straight line: no t² term.
        least_squares(fitted().map(|k| {
            let (t, s, c) = wave(k);
            ([1.0, t, s, c], points[k])
        }))?
        .map(|[a, b, s, c]| [a, b, 0.0, s, c])
    };
    let velocity = [x[1], y[1]];
    let speed = velocity[0].hypot(velocity[1]);
    if speed <= 0.0 {
        return None;
    }
    // The swing is sideways: across a steep run, along a level one; its size
    // along its own axis, whichever that is.
    let waggle = main_amplitude([x[3], y[3]], [x[4], y[4]]);
    let mut fit = RunFit {
        centre,
        omega,
        x,
        y,
        middle: [x[0], y[0]],
        velocity,
        waggle,
        straight: false,
        rms: 0.0,
    };
    let residual = fitted()
        .map(|k| {
            let m = fit.at(k);
            (points[k][0] - m[0]).powi(2) + (points[k][1] - m[1]).powi(2)
        })
        .sum::<f64>()
        / n as f64;
    fit.rms = residual.sqrt();
    // A bow's sag off its chord, over the chord: a parabola fits a loop's curve
    // too, which turns far more.
    let half = (to - from) as f64 / 2.0;
    let sag = (x[2] * velocity[1] - y[2] * velocity[0]).abs() / speed * half * half;
    fit.straight = fit.rms < 0.5 * waggle && sag <= MAX_BOW * 2.0 * speed * half;
    Some((residual, fit))
}

/// The most a run may bow: its sag a share of its chord. The demo's forager's
/// runs sag up to 0.16 of theirs; a loop's quarter turn sags 0.21.
const MAX_BOW: f64 = 0.2;

/// Fewer frames seen than this fit no run's model (four terms an axis, five bowed).
const MIN_FITTED: usize = 9;

/// Each run's moment: when its fitted line passes the runs' common centre (the
/// mean of their middles), measured along its own direction.
fn set_crossings(runs: &mut [Run], fits: &[RunLine], fps: f64) {
    let count = fits.len() as f64;
    let centre = fits.iter().fold([0.0; 2], |c, f| {
        [c[0] + f.middle[0] / count, c[1] + f.middle[1] / count]
    });
    for (r, f) in runs.iter_mut().zip(fits) {
        let speed2 = f.velocity[0].powi(2) + f.velocity[1].powi(2);
        let ahead = ((centre[0] - f.middle[0]) * f.velocity[0]
            + (centre[1] - f.middle[1]) * f.velocity[1])
            / speed2;
        r.crossing_s = (f.centre + ahead) / fps;
    }
}

/// How far from the dance's beat a run's crossing may fall, as a share of the
/// period. On the field development seeds the runs of a dance cross within 0.05
/// of a period of its beat, a few within 0.12; a loop's stretch or a run read
/// from its turns alone, anywhere.
const BEAT_TOLERANCE: f64 = 0.1;

/// The dance's beat: its period, the spread of the periods between the runs on
/// it, and which of the runs fall on it.
#[derive(Debug, Clone, PartialEq)]
struct Beat {
    period: f64,
    spread: f64,
    on: Vec<bool>,
}

/// The beat the runs bear out best, allowing for runs missed in between (a
/// pillar, a lost track) and for one that is no run at all (a loop's stretch
/// seen waggling): every pair of kept runs, `k` periods apart for `k` up to 4,
/// proposes a period, each is scored by [`Proposal::support`], and ties go to
/// the one leaving a run closest to what its speed and swing suggest. No
/// period may leave a run shorter than the shortest stretch of waggling kept,
/// less two swings (the lock-in's window, two swings long, blurs each end: on
/// field development seed 1 stretches ran up to 1.8 s past their runs). The
/// period is then fitted to the kept runs on the beat by least squares, so the
/// first and last set it, not the nearest two. `None` if the runs come too
/// fast to be a dance's.
fn beat_of(
    runs: &[Run],
    slow: &[[f64; 2]],
    seen: &[bool],
    fps: f64,
    config: &WaggleConfig,
) -> Option<Beat> {
    let (loop_seconds, swing) = (config.loop_seconds, 1.0 / config.waggle_hz);
    let kept: Vec<Run> = kept(runs).copied().collect();
    let shortest_seen = kept
        .iter()
        .map(|r| (r.last - r.first) as f64 / fps)
        .fold(f64::INFINITY, f64::min);
    let least_run = (shortest_seen - 2.0 * swing).max(0.0);
    // A run's length is `run_per_swing` swings' widths; its duration, that over
    // its speed.
    let suggested = true_median(
        kept.iter()
            .map(|r| config.run_per_swing * 2.0 * r.amplitude_px / r.speed_px.max(1e-6) / fps),
    );
    let view = View { slow, seen, fps };
    let loops = LoopCounter::of(&kept, &view);
    let mut best: Option<(Proposal, (f64, f64))> = None;
    for (i, from) in kept.iter().enumerate() {
        for to in &kept[i + 1..] {
            for k in 1..=4 {
                let period = (to.crossing_s - from.crossing_s) / f64::from(k);
                let run = period - loop_seconds;
                if run < least_run || run > config.longest_run_s || period <= 0.0 {
                    continue;
                }
                let proposal = Proposal::new(runs, from.crossing_s, period);
                let score = (
                    proposal.support(&loops, &view),
                    -((period - loop_seconds) / suggested).ln().abs(),
                );
                let better = best.as_ref().is_none_or(|(_, b)| {
                    score
                        .0
                        .total_cmp(&b.0)
                        .then(score.1.total_cmp(&b.1))
                        .is_gt()
                });
                if better {
                    best = Some((proposal, score));
                }
            }
        }
    }
    let (proposal, _) = best?;
    Some(proposal.fitted())
}

/// A period and phase for the runs, and each run's beat on it (`None`: off it).
struct Proposal<'a> {
    runs: &'a [Run],
    period: f64,
    beats: Vec<Option<i64>>,
}

impl<'a> Proposal<'a> {
    fn new(runs: &'a [Run], anchor: f64, period: f64) -> Self {
        let beats = runs
            .iter()
            .map(|r| {
                let t = r.crossing_s;
                let beat = ((t - anchor) / period).round();
                ((t - anchor - beat * period).abs() <= BEAT_TOLERANCE * period)
                    .then_some(beat as i64)
            })
            .collect();
        Self {
            runs,
            period,
            beats,
        }
    }

    /// How well the runs bear it out: a point for each kept run on the beat;
    /// half for each dropped one (a run seen askew still keeps time: where
    /// every other run was dropped, only they tell the period from twice it);
    /// less a quarter for each beat between the first and last kept runs on it
    /// that no run falls on though the dancer was seen there (a short period
    /// fits every run a longer one does, and more by chance, but leaves beats
    /// empty); half a point for each gap whose return loops, counted, say as
    /// many periods as it does, less half for each that says otherwise. The
    /// weights were set on field development seed 1 and the independent
    /// renderer's development seed 11.
    fn support(&self, loops: &Option<LoopCounter>, view: &View) -> f64 {
        let kept: Vec<i64> = self.on_beat(true).map(|(_, b)| b).collect();
        let dropped: Vec<i64> = self.on_beat(false).map(|(_, b)| b).collect();
        let (Some(&first), Some(&last)) = (kept.first(), kept.last()) else {
            return 0.0;
        };
        let anchor = self.on_beat(true).next().map_or(0.0, |(t, _)| t);
        // A beat the path was not seen around could not have shown its run.
        let empty = (first..=last)
            .filter(|b| !kept.contains(b) && !dropped.contains(b))
            .filter(|&b| {
                let at = anchor + (b - first) as f64 * self.period;
                view.seen_between(at - 0.25 * self.period, at + 0.25 * self.period)
            })
            .count();
        let (agree, disagree) = self.loops_agreeing(loops, view);
        kept.len() as f64 + 0.5 * dropped.len() as f64 - 0.25 * empty as f64
            + 0.5 * (f64::from(agree) - f64::from(disagree))
    }

    /// The runs on the beat, kept or dropped: (time, beat).
    fn on_beat(&self, kept: bool) -> impl Iterator<Item = (f64, i64)> + '_ {
        self.runs
            .iter()
            .zip(&self.beats)
            .filter(move |(r, _)| r.outlier != kept)
            .filter_map(|(r, b)| b.map(|b| (r.crossing_s, b)))
    }

    /// Consecutive kept runs on the beat: (earlier time, later time, periods
    /// apart).
    fn gaps(&self) -> Vec<(f64, f64, i64)> {
        let on: Vec<(f64, i64)> = self.on_beat(true).collect();
        on.windows(2)
            .map(|w| (w[0].0, w[1].0, w[1].1 - w[0].1))
            .collect()
    }

    /// Of the gaps between its runs where loops can be counted, how many fly as
    /// many loops as it says periods, and how many do not.
    fn loops_agreeing(&self, loops: &Option<LoopCounter>, view: &View) -> (u32, u32) {
        let Some(counter) = loops else {
            return (0, 0);
        };
        let mut tally = (0, 0);
        for (from, to, periods) in self.gaps() {
            match counter.count(view, from, to) {
                Some(n) if i64::from(n) == periods => tally.0 += 1,
                Some(_) => tally.1 += 1,
                None => {}
            }
        }
        tally
    }

    /// The period fitted to the kept runs on the beat (least squares of time
    /// on beat number), with the spread of the periods between consecutive
    /// ones.
    fn fitted(&self) -> Beat {
        let on: Vec<(f64, f64)> = self.on_beat(true).map(|(t, b)| (b as f64, t)).collect();
        let n = on.len() as f64;
        let (mean_beat, mean_time) = (
            on.iter().map(|p| p.0).sum::<f64>() / n,
            on.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let covariance: f64 = on
            .iter()
            .map(|(b, t)| (b - mean_beat) * (t - mean_time))
            .sum();
        let variance: f64 = on.iter().map(|(b, _)| (b - mean_beat).powi(2)).sum();
        let period = if variance > 0.0 {
            covariance / variance
        } else {
            self.period
        };
        let periods: Vec<f64> = self
            .gaps()
            .iter()
            .map(|(from, to, k)| (to - from) / *k as f64)
            .collect();
        let mean = periods.iter().sum::<f64>() / periods.len().max(1) as f64;
        let spread = (periods.iter().map(|p| (p - mean).powi(2)).sum::<f64>()
            / periods.len().max(1) as f64)
            .sqrt();
        Beat {
            period,
            spread,
            on: self.beats.iter().map(Option::is_some).collect(),
        }
    }
}

/// Counts the return loops the slow path flies between two moments: each takes
/// the dancer out to one side of the runs' line and back (the swing is filtered
/// out of the slow path), so each is one stretch farther off the line than half
/// the widest excursion to that side (the loops alternate sides, and one side's
/// may look the smaller: seen at an angle, or nearer the picture's edge).
struct LoopCounter {
    line: RunsLine,
    /// The widest excursion to either side, pixels.
    widest: [f64; 2],
}

impl LoopCounter {
    /// `None` where nothing strays far enough from the runs' line to be a loop.
    fn of(runs: &[Run], view: &View) -> Option<Self> {
        let all: Vec<&Run> = runs.iter().collect();
        let line = RunsLine::of(&all, circular_median(runs.iter().map(|r| r.direction_deg)));
        let (from, to) = (
            view.frame_at(runs.first()?.crossing_s),
            view.frame_at(runs.last()?.crossing_s),
        );
        let mut widest = [0.0f64; 2];
        for p in view.slow.get(from..=to)? {
            let side = line.side(*p);
            let w = &mut widest[usize::from(side > 0.0)];
            *w = w.max(side.abs());
        }
        // A loop swings out most of a run's length (0.8 m beside a 1.2 m run):
        // nothing near that far off the line is no loop seen. A side that far
        // from none has no loop seen on it, and its noise is none either.
        let least = 0.25 * line.run_length;
        (widest[0].max(widest[1]) >= least).then(|| Self {
            widest: widest.map(|w| w.max(least)),
            line,
        })
    }

    /// The loops flown between seconds `from` and `to`; `None` for none, or
    /// where the path was not seen throughout (a loop may have gone unseen).
    fn count(&self, view: &View, from: f64, to: f64) -> Option<u32> {
        if !view.seen_throughout(from, to) {
            return None;
        }
        let (a, b) = (view.frame_at(from), view.frame_at(to));
        let mut loops = 0;
        let mut out = false;
        for p in view.slow.get(a..=b)? {
            let side = self.line.side(*p);
            let now_out = side.abs() > 0.5 * self.widest[usize::from(side > 0.0)];
            loops += u32::from(now_out && !out);
            out = now_out;
        }
        (loops > 0).then_some(loops)
    }
}

/// The dancer's slow path and where it was seen, one entry a frame.
struct View<'a> {
    slow: &'a [[f64; 2]],
    seen: &'a [bool],
    fps: f64,
}

impl View<'_> {
    /// The frame at `seconds`, within the path.
    fn frame_at(&self, seconds: f64) -> usize {
        ((seconds * self.fps).round().max(0.0) as usize).min(self.slow.len().saturating_sub(1))
    }

    fn seen_share(&self, from: f64, to: f64) -> f64 {
        let (a, b) = (self.frame_at(from), self.frame_at(to));
        let frames = self.seen.get(a..=b).unwrap_or(&[]);
        frames.iter().filter(|&&s| s).count() as f64 / frames.len().max(1) as f64
    }

    /// Whether most of the frames between two moments saw the dancer.
    fn seen_between(&self, from: f64, to: f64) -> bool {
        self.seen_share(from, to) >= 0.5
    }

    /// Whether nearly all of them did.
    fn seen_throughout(&self, from: f64, to: f64) -> bool {
        self.seen_share(from, to) >= 0.9
    }
}

/// The smallest angle between two directions, degrees.
fn angle_between(a: f64, b: f64) -> f64 {
    ((a - b + 540.0).rem_euclid(360.0) - 180.0).abs()
}

fn circular_median(angles: impl Iterator<Item = f64> + Clone) -> f64 {
    angles
        .clone()
        .min_by(|&a, &b| {
            let cost = |x: f64| angles.clone().map(|y| angle_between(x, y)).sum::<f64>();
            cost(a).total_cmp(&cost(b))
        })
        .unwrap_or(0.0)
}

/// The weighted circular mean of `(angle, weight)` pairs and the weighted
/// standard deviation about it, degrees.
fn circular_mean_and_spread(angles: impl Iterator<Item = (f64, f64)> + Clone) -> (f64, f64) {
    let (mut s, mut c, mut total) = (0.0, 0.0, 0.0);
    for (a, w) in angles.clone() {
        s += w * a.to_radians().sin();
        c += w * a.to_radians().cos();
        total += w;
    }
    let mean = s.atan2(c).to_degrees().rem_euclid(360.0);
    let var = angles
        .map(|(a, w)| w * angle_between(a, mean).powi(2))
        .sum::<f64>()
        / total;
    (mean, var.sqrt())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A waggle dance's path in canvas pixels: the protocol's shape (run 1.2 m,
    /// swinging ±0.12 m sideways at 0.8 Hz, loops 0.8 m out and 4 s long) at
    /// `scale` pixels per metre, with `noise` pixels of tracker noise.
    /// A run crossing the dance's middle at `crossing` seconds, its swinging
    /// seen for `seconds` around that.
    fn run_at(crossing: f64, seconds: f64, direction_deg: f64, fps: f64) -> Run {
        let first = ((crossing - seconds / 2.0) * fps) as usize;
        Run {
            first,
            last: first + (seconds * fps) as usize,
            direction_deg,
            crossing_s: crossing,
            amplitude_px: 3.0,
            middle_px: [320.0, 180.0],
            speed_px: 0.8,
            residual_px: 0.5,
            weight: 100.0,
            outlier: false,
        }
    }

    /// The slow path of a six-run dance, as the decoder smooths it.
    fn slow_dance(bearing_deg: f64, run_s: f64, fps: f64) -> Vec<[f64; 2]> {
        let fine: Vec<[f64; 2]> = dance(bearing_deg, run_s, 6, 60.0, 0.0)
            .iter()
            .map(|p| [p.x, p.y])
            .collect();
        smoothed_open(&fine, 0.45 * fps / 0.8)
    }

    fn dance(bearing_deg: f64, run_s: f64, runs: usize, scale: f64, noise: f64) -> Vec<TrackPoint> {
        figure_eight(bearing_deg, run_s, runs, scale, noise, &|_| 0.12)
    }

    /// The dance with run `k` swinging `waggle(k)` metres sideways.
    pub(crate) fn figure_eight(
        bearing_deg: f64,
        run_s: f64,
        runs: usize,
        scale: f64,
        noise: f64,
        waggle: &dyn Fn(usize) -> f64,
    ) -> Vec<TrackPoint> {
        let mut rng = Rng::new(7);
        let halves = (2.0 * 0.8 * run_s).round();
        let rate = halves / (2.0 * run_s);
        let (s, c) = bearing_deg.to_radians().sin_cos();
        // Along the run and to its right, into the picture's right and up.
        let plane = |a: f64, b: f64| (a * s + b * c, a * c - b * s);
        let mut out = Vec::new();
        for k in 0..runs {
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            let steps = (run_s * 30.0) as usize;
            for i in 0..steps {
                let t = i as f64 / 30.0;
                let (u, v) = plane(-0.6 + 1.2 * t / run_s, 0.0);
                // The swing is sideways in the picture, whatever the run's angle.
                out.push((u + waggle(k) * (std::f64::consts::TAU * rate * t).sin(), v));
            }
            for i in 0..120 {
                let phi = std::f64::consts::PI * i as f64 / 120.0;
                out.push(plane(
                    0.6 * phi.cos() + 0.3 * phi.sin(),
                    side * 0.8 * phi.sin(),
                ));
            }
        }
        out.into_iter()
            .map(|(u, v)| {
                TrackPoint::seen(
                    320.0 + scale * u + rng.gaussian(noise),
                    180.0 - scale * v + rng.gaussian(noise),
                )
            })
            .collect()
    }

    #[test]
    fn reads_bearing_and_duration_at_any_angle() {
        for bearing in [0.0, 37.0, 90.0, 161.0, 200.0, 333.0] {
            for run_s in [2.7, 6.0, 13.5] {
                let r = decode(
                    &dance(bearing, run_s, 4, 60.0, 0.5),
                    0.0,
                    &WaggleConfig::default(),
                )
                .unwrap_or_else(|| panic!("{bearing}° {run_s} s: no reading"));
                assert!(
                    angle_between(r.bearing_deg, bearing) < 2.0,
                    "{bearing}: {r:?}"
                );
                assert!((r.run_seconds - run_s).abs() < 0.1, "{run_s}: {r:?}");
                assert!(r.runs_seen >= 3, "{r:?}");
            }
        }
    }

    #[test]
    fn no_run_is_read_longer_than_the_protocol_flies() {
        // Runs of 20 s, read as such; a protocol whose longest run is 15 s
        // flies none of them, and two seen 24 s apart cannot be one period.
        let points = dance(40.0, 20.0, 3, 60.0, 0.5);
        let r = decode(&points, 0.0, &WaggleConfig::default()).unwrap();
        assert!((r.run_seconds - 20.0).abs() < 0.2, "{r:?}");
        let short = WaggleConfig {
            longest_run_s: 15.0,
            ..WaggleConfig::default()
        };
        assert_eq!(
            read(&points, 0.0, &short).map(|r| r.run_seconds),
            Err(NotRead::NoRuns)
        );
    }

    #[test]
    fn a_far_small_dance_still_reads() {
        // 11 m away: about 28 px per metre, the waggle ±3.4 px.
        let r = decode(
            &dance(250.0, 8.0, 4, 28.0, 0.7),
            0.0,
            &WaggleConfig::default(),
        )
        .unwrap();
        assert!(angle_between(r.bearing_deg, 250.0) < 3.0, "{r:?}");
        assert!((r.run_seconds - 8.0).abs() < 0.2, "{r:?}");
    }

    #[test]
    fn a_bowed_run_is_read_along_its_chord() {
        // The demo's forager, 5 m off: a 4.7 s run sagging 0.2 m at its middle
        // as it swings (a straight line leaves a residual over half the swing).
        let (run_s, scale, bow) = (4.7, 60.0, 0.2);
        let run_frames = (run_s * 30.0) as usize;
        for bearing in [30.0, 120.0, 250.0] {
            let mut dance = figure_eight(bearing, run_s, 4, scale, 0.5, &|_| 0.12);
            // Each run's frames pushed to its right by a parabola (a run's
            // right is (cos, sin) of its bearing in the picture, y down).
            let (s, c) = f64::to_radians(bearing).sin_cos();
            for (i, p) in dance.iter_mut().enumerate() {
                let k = i % (run_frames + 120);
                if k < run_frames {
                    let along = k as f64 / run_frames as f64;
                    let sag = scale * 4.0 * bow * along * (1.0 - along);
                    p.x += sag * c;
                    p.y += sag * s;
                }
            }
            let r = decode(&dance, 0.0, &WaggleConfig::default())
                .unwrap_or_else(|| panic!("{bearing}°: no reading"));
            assert!(angle_between(r.bearing_deg, bearing) < 3.0, "{r:?}");
            assert!((r.run_seconds - 4.7).abs() < 0.2, "{r:?}");
            assert!(r.runs_seen >= 3, "{r:?}");
        }
    }

    #[test]
    fn the_canvas_tilt_is_taken_out() {
        let r = decode(
            &dance(10.0, 4.0, 3, 60.0, 0.3),
            3f64.to_radians(),
            &WaggleConfig::default(),
        )
        .unwrap();
        assert!(angle_between(r.bearing_deg, 13.0) < 1.0, "{r:?}");
    }

    #[test]
    fn a_missed_run_does_not_double_the_period() {
        let mut points = dance(60.0, 5.0, 4, 60.0, 0.3);
        // Hide the second run and its loop.
        let period = ((5.0 + 4.0) * 30.0) as usize;
        for p in &mut points[period..2 * period] {
            p.visible = false;
        }
        let r = decode(&points, 0.0, &WaggleConfig::default()).unwrap();
        assert!((r.run_seconds - 5.0).abs() < 0.15, "{r:?}");
        assert_eq!(r.runs_seen, 3, "{r:?}");
    }

    /// `points` as the mask shows a dancer `width` px wide behind an upright
    /// pillar `x0..=x1`: a piece of it, its centre and size; unseen where the
    /// pillar hides it all. With a piece either side, the path takes one, then
    /// the other, for ten frames each (as it did on the field's seed 1).
    fn behind_a_pillar(points: &[TrackPoint], width: f64, x0: f64, x1: f64) -> Vec<TrackPoint> {
        points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (l, r) = (p.x - width / 2.0, p.x + width / 2.0);
                let left = (l, r.min(x0));
                let right = (l.max(x1), r);
                let (a, b) = match (left.1 > left.0, right.1 > right.0) {
                    (true, true) if (i / 10) % 2 == 0 => left,
                    (true, true) => right,
                    (true, false) => left,
                    _ => right,
                };
                match b - a {
                    w if w <= 0.0 => TrackPoint::unseen(p.x, p.y),
                    w => TrackPoint {
                        span: w,
                        ..TrackPoint::seen((a + b) / 2.0, p.y)
                    },
                }
            })
            .collect()
    }

    #[test]
    fn a_run_half_behind_a_pillar_is_read_from_what_was_seen_of_it_whole() {
        let (bearing, run_s) = (75.0, 6.0);
        let whole: Vec<TrackPoint> = dance(bearing, run_s, 4, 120.0, 0.3)
            .into_iter()
            .map(|p| TrackPoint { span: 30.0, ..p })
            .collect();
        let cut = behind_a_pillar(&whole, 30.0, 322.0, 332.0);
        let config = WaggleConfig::default();
        let r = decode(&cut, 0.0, &config).expect("a reading");
        assert!(angle_between(r.bearing_deg, bearing) < 3.0, "{r:?}");
        assert!((r.run_seconds - run_s).abs() < 0.2, "{r:?}");
        assert!(r.runs_seen >= 3, "{r:?}");
    }

    #[test]
    fn a_far_run_seen_only_either_side_of_a_pillar_is_read_along_its_chord() {
        // 9 m away, runs of 12 s (a place 27 m off) slanting down to the right
        // across a pillar that hides their middles: each is seen as two pieces,
        // short, slow and bent by the pillar's edge (as on field development
        // seed 6).
        let (bearing, run_s, width) = (140.0, 12.0, 28.0);
        let whole: Vec<TrackPoint> = dance(bearing, run_s, 4, 50.0, 0.5)
            .into_iter()
            .map(|p| TrackPoint { span: width, ..p })
            .collect();
        let cut = behind_a_pillar(&whole, width, 315.0, 325.0);
        let r = decode(&cut, 0.0, &WaggleConfig::default()).expect("a reading");
        assert!((r.run_seconds - run_s).abs() < 0.5, "{r:?}");
        // The first run is read whole, across the pillar, along its chord;
        // its pieces alone point 14° off.
        let frames = (run_s * 30.0) as usize;
        let first = r.runs[0];
        assert!(first.last - first.first > frames * 3 / 4, "{first:?}");
        assert!(
            angle_between(first.direction_deg, bearing) < 5.0,
            "{first:?}"
        );
        assert!(angle_between(r.bearing_deg, bearing) < 7.0, "{r:?}");
    }

    /// A piece of a run: its line at `middle` at frame `centre`, heading
    /// `velocity` (pixels a frame), swinging `waggle` pixels, seen 60 frames
    /// around that.
    fn piece(centre: usize, middle: [f64; 2], velocity: [f64; 2], waggle: f64) -> Stretch {
        Stretch {
            first: centre - 30,
            last: centre + 30,
            fit: RunLine {
                centre: centre as f64,
                middle,
                velocity,
                waggle,
                rms: 0.5,
                frames: 40.0,
            },
        }
    }

    #[test]
    fn only_pieces_of_one_run_are_joined() {
        // A run down the picture at 0.2 px a frame, seen 60 frames either side
        // of 200 frames hidden, then the loop's 120 and the next run's start.
        let (v, at) = ([0.0, 0.2], |k: usize| [320.0, 100.0 + 0.2 * k as f64]);
        let first = piece(30, at(30), v, 5.0);
        let second = piece(290, at(290), v, 5.0);
        let frames = 600;
        let slow: Vec<[f64; 2]> = (0..frames).map(at).collect();
        let hidden = |from: usize, to: usize| -> Vec<bool> {
            (0..frames).map(|k| !(from..to).contains(&k)).collect()
        };
        let seen = hidden(61, 260);
        let j = joined(&first, &second, &slow, &seen).expect("one run");
        assert_eq!((j.first, j.last), (0, 320));
        assert!((j.fit.velocity[1] - 0.2).abs() < 1e-9, "{:?}", j.fit);
        // Seen between them, on the line: one run whose swing faded.
        assert!(joined(&first, &second, &slow, &vec![true; frames]).is_some());
        // Seen between them a loop's width to the side: a loop, two runs.
        let mut looped = slow.clone();
        looped[150][0] += 40.0;
        assert!(joined(&first, &second, &looped, &vec![true; frames]).is_none());
        // The run's end and the next one's start, the loop between them
        // hidden: the line between them heads back up the picture.
        let next = piece(470, at(40), v, 5.0);
        assert!(joined(&second, &next, &slow, &hidden(321, 440)).is_none());
        // Swinging unlike each other: another dancer's, or a loop's stretch.
        let wide = piece(290, at(290), v, 5.0 * 1.8);
        assert!(joined(&first, &wide, &slow, &seen).is_none());
    }

    #[test]
    fn runs_outnumbered_by_stretches_that_are_no_runs_are_kept() {
        // Two runs of a dance (95° and 100°, swinging 12 px, on one line 8.2 s
        // apart) among three stretches that are none: a loop's turn and two
        // pieces of a crossing drone swinging 31 px, the first of those better
        // fitted than the run beside it (as on field development seed 6).
        let fps = 30.0;
        let at = |crossing: f64, direction_deg: f64, amplitude_px: f64, middle_px, weight| Run {
            amplitude_px,
            middle_px,
            weight,
            ..run_at(crossing, 2.0, direction_deg, fps)
        };
        let mut runs = [
            at(1.8, 122.0, 18.5, [368.0, 149.0], 580.0),
            at(16.6, 91.0, 12.7, [395.0, 160.0], 950.0),
            at(22.0, 344.0, 31.4, [299.0, 168.0], 1104.0),
            at(24.8, 100.0, 12.3, [375.0, 155.0], 775.0),
            at(34.1, 340.0, 32.5, [394.0, 163.0], 875.0),
        ];
        let config = WaggleConfig::default();
        let kept_of = |runs: &[Run]| runs.iter().map(|r| !r.outlier).collect::<Vec<_>>();
        // Judged by the medians of all five, the runs go.
        let mut by_medians = runs;
        drop_outliers(&mut by_medians, config.outlier_deg, config.loop_seconds);
        assert!(by_medians[1].outlier && by_medians[3].outlier);
        keep_the_largest_agreement(&mut runs, config.outlier_deg, config.loop_seconds);
        assert_eq!(kept_of(&runs), [false, true, false, true, false]);
    }

    #[test]
    fn a_run_is_fitted_on_what_was_seen_of_it_not_on_a_bridged_gap() {
        // A level run, 0.5 px a frame, swinging 8 px up and down every 40
        // frames; unseen from a crest to a trough one and a half swings later
        // (a pillar), the gap bridged by a straight line that slopes down.
        let (period, amplitude) = (40.0, 8.0);
        let at = |k: usize| {
            let t = k as f64;
            [
                100.0 + 0.5 * t,
                200.0 + amplitude * (std::f64::consts::TAU * t / period).sin(),
            ]
        };
        let (gap_from, gap_to) = (90, 150); // sin peaks at 90, troughs at 150
        let track: Vec<TrackPoint> = (0..240)
            .map(|k| {
                let [x, y] = at(k);
                if k <= gap_from || k >= gap_to {
                    TrackPoint::seen(x, y)
                } else {
                    TrackPoint::unseen(x, y)
                }
            })
            .collect();
        let points = fill_gaps(&track).unwrap();
        let seen: Vec<bool> = track.iter().map(|p| p.visible).collect();
        let direction = |seen: &[bool]| {
            let fit = fit_run(&points, seen, 0, 239, period, false).unwrap();
            fit.velocity[1].atan2(fit.velocity[0]).to_degrees()
        };
        assert!(direction(&seen).abs() < 0.1, "{}", direction(&seen));
        // Fitted through the bridge as though seen, the run turns.
        let all = vec![true; 240];
        assert!(direction(&all).abs() > 0.5, "{}", direction(&all));
    }

    #[test]
    fn pieces_of_the_dancer_are_taken_for_unseen() {
        let sized = |x: f64, span: f64| TrackPoint {
            span,
            ..TrackPoint::seen(x, 0.0)
        };
        let points = [
            sized(0.0, 30.0),
            sized(1.0, 28.0),
            sized(2.0, 12.0), // a piece: under 60 % of the usual 30
            sized(3.0, 0.0),  // not measured: kept
            TrackPoint::unseen(4.0, 0.0),
            sized(5.0, 31.0),
            sized(6.0, 30.0),
        ];
        let seen: Vec<bool> = without_pieces(&points).iter().map(|p| p.visible).collect();
        assert_eq!(seen, [true, true, false, true, false, true, true]);
        // Where the points went is kept: the gap is bridged from them later.
        assert_eq!(without_pieces(&points)[2].x, 2.0);
    }

    #[test]
    fn a_gap_holds_as_many_periods_as_the_loops_flown_in_it() {
        // Every other run of a 200° dance seen, each only in part, their swing
        // and speed suggesting a short run (as live, 2026-12-23): the loops
        // between them say two periods a gap, not three.
        let (run_s, fps) = (5.1, 30.0);
        let period = run_s + 4.0;
        let slow = slow_dance(200.0, run_s, fps);
        let seen_at = |k: f64| run_at(k * period + run_s / 2.0, 3.2, 200.0, fps);
        let runs = [seen_at(1.0), seen_at(3.0), seen_at(5.0)];
        let config = WaggleConfig::default();
        let seen = vec![true; slow.len()];
        let found = beat_of(&runs, &slow, &seen, fps, &config).unwrap().period;
        assert!((found - period).abs() < 0.05, "{found}");
        // With the path lost between the runs (no loop to count, no beat seen
        // empty), the swing and speed decide, and are fooled.
        let lost: Vec<bool> = (0..slow.len())
            .map(|i| runs.iter().any(|r| (r.first..=r.last).contains(&i)))
            .collect();
        let guessed = beat_of(&runs, &slow, &lost, fps, &config).unwrap().period;
        assert!((guessed - 2.0 * period / 3.0).abs() < 0.05, "{guessed}");
    }

    #[test]
    fn a_run_off_the_dances_beat_is_dropped_and_the_period_spans_the_rest() {
        // Runs 1, 2 and 4 of a 4.7 s dance, run 2's crossing 0.5 s late, and
        // a loop's stretch taken for a run between runs 2 and 3. Periods read
        // from the nearest gaps alone mislead (live under load, 2026-12-23, a
        // median of 9.4 and 11.6 s read an 8 m place as 15 m).
        let (run_s, fps) = (4.7, 30.0);
        let period = run_s + 4.0;
        let slow = slow_dance(120.0, run_s, fps);
        let at = |crossing: f64| run_at(crossing, 3.2, 120.0, fps);
        let crossing = |k: f64| k * period + run_s / 2.0;
        let runs = [
            at(crossing(1.0)),
            at(crossing(2.0) + 0.5),
            at(crossing(2.0) + 5.2),
            at(crossing(4.0)),
        ];
        let seen = vec![true; slow.len()];
        let beat = beat_of(&runs, &slow, &seen, fps, &WaggleConfig::default()).unwrap();
        assert_eq!(beat.on, [true, true, false, true], "{beat:?}");
        // Fitted over all three periods, the late run moves it by 0.04 s.
        assert!((beat.period - period).abs() < 0.15, "{beat:?}");
    }

    #[test]
    fn loops_are_counted_on_each_side_against_that_sides_widest() {
        // Runs up the middle (x = 320), loops alternating right (60 px out)
        // and left (only 20 px: seen askew): one loop each, both sides.
        let fps = 30.0;
        let period = 9.0;
        let run = |k: usize| Run {
            speed_px: 1.0,
            ..run_at(k as f64 * period + 1.0, 2.0, 0.0, fps)
        };
        let runs: Vec<Run> = (0..4).map(run).collect();
        let slow: Vec<[f64; 2]> = (0..(4.0 * period * fps) as usize)
            .map(|i| {
                let t = i as f64 / fps;
                let (k, phase) = ((t / period) as usize, (t % period) / period);
                // The loop flies between 30 % and 100 % of each period.
                let out = if phase > 0.3 {
                    (std::f64::consts::PI * (phase - 0.3) / 0.7).sin()
                } else {
                    0.0
                };
                let reach = if k % 2 == 0 { 60.0 } else { -20.0 };
                [320.0 + reach * out, 180.0]
            })
            .collect();
        let seen = vec![true; slow.len()];
        let view = View {
            slow: &slow,
            seen: &seen,
            fps,
        };
        let counter = LoopCounter::of(&runs, &view).unwrap();
        let between =
            |a: usize, b: usize| counter.count(&view, runs[a].crossing_s, runs[b].crossing_s);
        assert_eq!(between(0, 1), Some(1));
        assert_eq!(between(1, 2), Some(1));
        assert_eq!(between(0, 3), Some(3));
    }

    #[test]
    fn runs_dropped_for_their_look_still_keep_the_dances_time() {
        // Every other run dropped (their lines askew, as after one side's
        // loops seen at an angle): the kept ones are two periods apart, and
        // with no loop to count and a swing suggesting a long run, only the
        // dropped runs' moments tell the period from twice it.
        let (run_s, fps) = (5.3, 30.0);
        let period = run_s + 4.0;
        let runs: Vec<Run> = (0..5)
            .map(|k| Run {
                amplitude_px: 11.0,
                speed_px: 0.3,
                outlier: k % 2 == 1,
                ..run_at(k as f64 * period + run_s / 2.0, 4.8, 330.0, fps)
            })
            .collect();
        let blind = vec![[320.0, 180.0]; (5.0 * period * fps) as usize];
        let seen = vec![true; blind.len()];
        let beat = beat_of(&runs, &blind, &seen, fps, &WaggleConfig::default()).unwrap();
        assert!((beat.period - period).abs() < 0.05, "{beat:?}");
        // Kept alone, they read twice the period.
        let kept: Vec<Run> = runs.iter().filter(|r| !r.outlier).copied().collect();
        let alone = beat_of(&kept, &blind, &seen, fps, &WaggleConfig::default()).unwrap();
        assert!((alone.period - 2.0 * period).abs() < 0.05, "{alone:?}");
    }

    #[test]
    fn a_run_swinging_unlike_the_others_is_dropped() {
        // The third "run" swings 2.5 times as wide: not this dancer's run.
        let points = figure_eight(120.0, 6.0, 4, 60.0, 0.5, &|k| {
            if k == 2 { 0.3 } else { 0.12 }
        });
        let r = read(&points, 0.0, &WaggleConfig::default()).unwrap();
        assert_eq!(r.runs_seen, 3, "{r:?}");
        assert!(r.runs[2].outlier, "{r:?}");
        assert!(angle_between(r.bearing_deg, 120.0) < 2.0, "{r:?}");
    }

    #[test]
    fn a_loop_that_swings_is_no_run() {
        // The picture sways at the waggle's rate for two swings in the middle
        // of every loop: swinging stretches, but flown at the loops' speed.
        let run_frames = (6.0 * 30.0) as usize;
        let period = run_frames + 120;
        let mut points = dance(30.0, 6.0, 4, 60.0, 0.3);
        for (i, p) in points.iter_mut().enumerate() {
            if (run_frames + 22..run_frames + 98).contains(&(i % period)) {
                let t = i as f64 / 30.0;
                p.y += 7.0 * (std::f64::consts::TAU * 0.8 * t).sin();
            }
        }
        let r = read(&points, 0.0, &WaggleConfig::default()).unwrap();
        assert!(angle_between(r.bearing_deg, 30.0) < 2.0, "{r:?}");
        for run in &r.runs {
            assert!(angle_between(run.direction_deg, 30.0) < 10.0, "{run:?}");
        }
    }

    #[test]
    fn runs_that_disagree_give_no_reading() {
        let config = WaggleConfig::default();
        // Both seen, alike: a reading.
        let alike = figure_eight(60.0, 6.0, 2, 60.0, 0.5, &|_| 0.12);
        assert!(read(&alike, 0.0, &config).is_ok());
        // Swinging 2.5 times apart: with no third run to side with, neither
        // (and two such stretches are no sure sign of a waggle dance).
        let unlike = figure_eight(60.0, 6.0, 2, 60.0, 0.5, &|k| 0.12 + 0.18 * k as f64);
        assert_eq!(read(&unlike, 0.0, &config), Err(NotRead::NoRuns));
        // Pointing 16° apart (within the 20° that three runs allow one).
        let mut turned = figure_eight(60.0, 6.0, 2, 60.0, 0.5, &|_| 0.12);
        let second = (6.0 * 30.0 + 120.0) as usize;
        let centre = [turned[second + 90].x, turned[second + 90].y];
        let (s, c) = 16f64.to_radians().sin_cos();
        for p in &mut turned[second..second + 180] {
            let (dx, dy) = (p.x - centre[0], p.y - centre[1]);
            (p.x, p.y) = (centre[0] + c * dx - s * dy, centre[1] + s * dx + c * dy);
        }
        assert_eq!(read(&turned, 0.0, &config), Err(NotRead::NoRuns));
        // Three runs, each swinging unlike the others: runs, but no reading.
        let three = figure_eight(60.0, 6.0, 3, 60.0, 0.5, &|k| [0.12, 0.3, 0.045][k]);
        assert_eq!(read(&three, 0.0, &config), Err(NotRead::Disagree));
        // No swing anywhere: no runs.
        let flat = figure_eight(60.0, 6.0, 2, 60.0, 0.5, &|_| 0.0);
        assert_eq!(read(&flat, 0.0, &config), Err(NotRead::NoRuns));
    }

    #[test]
    fn smooth_loops_and_shapes_are_no_waggle() {
        // The same figure-eight with its runs flown straight.
        let flat = figure_eight(0.0, 5.0, 4, 60.0, 0.5, &|_| 0.0);
        assert_eq!(decode(&flat, 0.0, &WaggleConfig::default()), None);
        // A jittery square, twice round.
        let mut rng = Rng::new(3);
        let square: Vec<TrackPoint> = (0..2 * 4 * 90)
            .map(|i| {
                let (side, t) = ((i / 90) % 4, (i % 90) as f64 / 90.0);
                let (x, y) = match side {
                    0 => (t, 0.0),
                    1 => (1.0, t),
                    2 => (1.0 - t, 1.0),
                    _ => (0.0, 1.0 - t),
                };
                TrackPoint::seen(
                    200.0 + 120.0 * x + rng.gaussian(1.0),
                    100.0 + 120.0 * y + rng.gaussian(1.0),
                )
            })
            .collect();
        assert_eq!(decode(&square, 0.0, &WaggleConfig::default()), None);
        // A smooth figure-eight (Gerono's lemniscate, 7 s a lap), four laps.
        let lemniscate: Vec<TrackPoint> = (0..4 * 210)
            .map(|i| {
                let a = i as f64 / 210.0 * std::f64::consts::TAU;
                TrackPoint::seen(
                    320.0 + 60.0 * a.sin() + rng.gaussian(0.5),
                    180.0 + 30.0 * (2.0 * a).sin() + rng.gaussian(0.5),
                )
            })
            .collect();
        assert_eq!(decode(&lemniscate, 0.0, &WaggleConfig::default()), None);
        // Hovering with noise.
        let still: Vec<TrackPoint> = (0..600)
            .map(|_| TrackPoint::seen(300.0 + rng.gaussian(0.8), 200.0 + rng.gaussian(0.8)))
            .collect();
        assert_eq!(decode(&still, 0.0, &WaggleConfig::default()), None);
    }
}
