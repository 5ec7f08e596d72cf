//! The waggle dance: a message that carries a place, as a honey bee's does.
//!
//! The forager flies a figure-eight in the vertical plane facing the follower: a
//! straight *run* through the middle, flown with a side-to-side waggle, then a
//! *return loop* back to the run's start, alternately to the right and to the
//! left, for a few runs. The waggle swings the dancer from side to side
//! (horizontally: a drone rocks on its roll axis quickly, but climbs and sinks
//! slowly), whatever the run's angle; on a level run it is a back-and-forth
//! along the run.
//!
//! Two things are encoded, both readable from the follower's picture without
//! knowing how far away the dancer is:
//!
//! - **Bearing**: the run's direction, clockwise from straight up in the
//!   follower's picture, is the target's bearing clockwise from the follower's
//!   line of sight to the forager (seen from above: "up" in the dance is "straight
//!   on, beyond the forager"). The reference is the follower's own heading towards
//!   the dancer, so no compass is needed; "up" comes from gravity.
//! - **Distance**: the run's *duration* `T = 1.5 s + 0.4 s/m · d` (a bee's is
//!   about a second per kilometre). Every return loop takes the same fixed
//!   [`Protocol::loop_seconds`], so a follower that sees two runs can read `T` as
//!   the dance's period less the loop time: a period is measured between two
//!   like moments of a repeating flight, which a controller's lag shifts but does
//!   not stretch.
//!
//! The target is relative to the dance's centre (the forager's place), the hive.

use serde::{Deserialize, Serialize};

/// What a waggle dance says.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Message {
    /// Degrees clockwise from the follower's line of sight to the forager, 0..360.
    pub bearing_deg: f64,
    /// From the dance's centre, metres.
    pub distance_m: f64,
}

impl Message {
    /// The target in a horizontal frame (x north, y east) when the follower looks
    /// along `line_of_sight_deg` (clockwise from north) and the dance is at `dance`.
    pub fn target(&self, dance: [f64; 2], line_of_sight_deg: f64) -> [f64; 2] {
        let heading = (line_of_sight_deg + self.bearing_deg).to_radians();
        [
            dance[0] + self.distance_m * heading.cos(),
            dance[1] + self.distance_m * heading.sin(),
        ]
    }

    /// The message that points from `dance` to `target` for a follower looking
    /// along `line_of_sight_deg`.
    pub fn towards(dance: [f64; 2], target: [f64; 2], line_of_sight_deg: f64) -> Self {
        let (dx, dy) = (target[0] - dance[0], target[1] - dance[1]);
        Self {
            bearing_deg: (dy.atan2(dx).to_degrees() - line_of_sight_deg).rem_euclid(360.0),
            distance_m: dx.hypot(dy),
        }
    }
}

impl std::fmt::Display for Message {
    /// "a place 40° from the line of sight, 12.0 m on"
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "a place {:.0}° from the line of sight, {:.1} m on",
            self.bearing_deg, self.distance_m
        )
    }
}

/// The constants both drones share: how a dance is flown and read.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Protocol {
    /// Runs per dance (each followed by a return loop).
    pub runs: u32,
    /// The run's length, metres (its speed follows from its duration).
    pub run_length: f64,
    /// How far the waggle swings the dancer sideways, metres (out and back)...
    pub waggle_amplitude: f64,
    /// ...and how often, Hz (nominally: each run holds a whole number of swings).
    pub waggle_hz: f64,
    /// Each return loop's duration, seconds...
    pub loop_seconds: f64,
    /// ...and how far it swings out beside the run, metres.
    pub loop_width: f64,
    /// The distance calibration: a run lasts `seconds_at_zero + seconds_per_metre · d`.
    pub seconds_at_zero: f64,
    pub seconds_per_metre: f64,
}

impl Default for Protocol {
    /// A dance an AR.Drone 2.0 can fly inside 2.5 × 2 m: the waggle's peak
    /// acceleration, `A/2·(2πf)²` = 2.5 m/s², needs about 14° of tilt, past
    /// the default 12° limit; and the swing is flown at half the size asked.
    /// So a forager flies it under 20°, asking for twice the swing
    /// ([`crate::plan::FlightPlan::swing_emphasis`]): what it flies is this.
    fn default() -> Self {
        Self {
            runs: 6,
            run_length: 1.2,
            waggle_amplitude: 0.20,
            waggle_hz: 0.8,
            loop_seconds: 4.0,
            loop_width: 0.8,
            seconds_at_zero: 1.5,
            seconds_per_metre: 0.4,
        }
    }
}

/// The nearest and farthest targets a dance can name, metres.
pub const DISTANCES: std::ops::RangeInclusive<f64> = 1.0..=60.0;

/// How much longer than the farthest target's run a run may be read and still
/// be that run measured long (beyond it, runs unseen between those seen).
const RUN_TIMING_SLACK: f64 = 1.1;

impl Protocol {
    /// How long a run to a target `distance` metres away lasts.
    pub fn run_seconds(&self, distance: f64) -> f64 {
        self.seconds_at_zero + self.seconds_per_metre * distance
    }

    /// The distance a run of `seconds` names (the calibration's inverse), in
    /// [`DISTANCES`]: a run read a little longer or shorter than any the
    /// protocol flies is its farthest or nearest target measured so.
    pub fn distance_for(&self, run_seconds: f64) -> f64 {
        let (near, far) = DISTANCES.into_inner();
        ((run_seconds - self.seconds_at_zero) / self.seconds_per_metre).clamp(near, far)
    }

    /// The whole dance's duration, seconds.
    pub fn duration(&self, message: &Message) -> f64 {
        f64::from(self.runs) * (self.run_seconds(message.distance_m) + self.loop_seconds)
    }

    /// The waggle rate actually flown in a run of `seconds`: the nominal rate
    /// rounded to a whole number of swings, so a run starts and ends on its line
    /// at rest sideways.
    pub fn waggle_rate(&self, run_seconds: f64) -> f64 {
        let swings = (self.waggle_hz * run_seconds).round().max(1.0);
        swings / run_seconds
    }

    /// Where the dancer is `t` seconds into the dance, in the dance's plane as the
    /// follower sees it (u to its right, v up, metres from the run's middle). The
    /// dance starts and ends at the run's start; its velocity never jumps.
    pub fn position(&self, message: &Message, t: f64) -> [f64; 2] {
        let run = self.run_seconds(message.distance_m);
        let period = run + self.loop_seconds;
        let t = t.clamp(0.0, self.duration(message));
        let k = ((t / period).floor() as u32).min(self.runs - 1);
        let tau = t - f64::from(k) * period;
        let half = self.run_length / 2.0;
        let (s, c) = message.bearing_deg.to_radians().sin_cos();
        // Along the run (a) and to its right (b); the run points at the bearing,
        // clockwise from up, and its right is that turned a further quarter.
        let plane = |a: f64, b: f64| [a * s + b * c, a * c - b * s];
        if tau < run {
            // Along the run at constant speed, swinging sideways as it goes:
            // out and back, a whole number of times.
            let [u, v] = plane(-half + self.run_length * tau / run, 0.0);
            let swing = std::f64::consts::TAU * self.waggle_rate(run) * tau;
            return [u + self.waggle_amplitude * (1.0 - swing.cos()) / 2.0, v];
        }
        // Out to one side of the run and back to its start, leaving and
        // rejoining it at its own speed: two cubic Hermite arcs through the
        // loop's far point, crossed backwards.
        let side = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
        let along = self.run_length / run;
        let arc = self.loop_seconds / 2.0;
        let back = 0.9 * self.run_length / arc;
        let tau = tau - run;
        let (from, to, x) = if tau < arc {
            (
                ([half, 0.0], [along, 0.0]),
                ([0.0, side * self.loop_width], [-back, 0.0]),
                tau / arc,
            )
        } else {
            (
                ([0.0, side * self.loop_width], [-back, 0.0]),
                ([-half, 0.0], [along, 0.0]),
                ((tau - arc) / arc).min(1.0),
            )
        };
        let (h00, h10) = (
            2.0 * x.powi(3) - 3.0 * x * x + 1.0,
            x.powi(3) - 2.0 * x * x + x,
        );
        let (h01, h11) = (-2.0 * x.powi(3) + 3.0 * x * x, x.powi(3) - x * x);
        let at = |i: usize| {
            h00 * (from.0)[i] + h10 * arc * (from.1)[i] + h01 * (to.0)[i] + h11 * arc * (to.1)[i]
        };
        plane(at(0), at(1))
    }

    /// The decoder's settings for dances flown by this protocol.
    pub fn decoder(&self) -> vision::waggle::WaggleConfig {
        vision::waggle::WaggleConfig {
            waggle_hz: self.waggle_hz,
            loop_seconds: self.loop_seconds,
            longest_run_s: RUN_TIMING_SLACK * self.run_seconds(*DISTANCES.end()),
            run_per_swing: self.run_length / self.waggle_amplitude,
            ..vision::waggle::WaggleConfig::default()
        }
    }

    /// How far the dance reaches from its centre in any direction, metres
    /// (a bound: the loops overshoot the run's end by under a sixth of their
    /// far point's speed times their time).
    pub fn reach(&self) -> f64 {
        let arc = self.loop_seconds / 2.0;
        let overshoot = 0.15 * arc * (0.9 * self.run_length / arc);
        let along = self.run_length / 2.0 + overshoot + self.waggle_amplitude;
        along.hypot(self.loop_width + self.waggle_amplitude)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(bearing_deg: f64, distance_m: f64) -> Message {
        Message {
            bearing_deg,
            distance_m,
        }
    }

    #[test]
    fn the_decoder_defaults_are_the_protocols() {
        // A recogniser built without the mission (a file, `mrocs recognize`)
        // reads dances flown by the default protocol.
        assert_eq!(
            Protocol::default().decoder(),
            vision::waggle::WaggleConfig::default()
        );
    }

    #[test]
    fn the_calibration_inverts() {
        let p = Protocol::default();
        for d in [3.0, 12.0, 30.0] {
            assert!((p.distance_for(p.run_seconds(d)) - d).abs() < 1e-12);
        }
        assert!((p.run_seconds(3.0) - 2.7).abs() < 1e-12);
        // A run read past the protocol's range names its end.
        assert_eq!(p.distance_for(p.run_seconds(63.0)), 60.0);
        assert_eq!(p.distance_for(0.5), 1.0);
    }

    proptest::proptest! {
        #[test]
        fn a_place_said_is_the_place_read(
            bearing in 0.0f64..360.0,
            distance in 1.0f64..60.0,
            dance in proptest::array::uniform2(-50.0f64..50.0),
            sight in -360.0f64..360.0,
        ) {
            let said = Message { bearing_deg: bearing, distance_m: distance };
            let back = Message::towards(dance, said.target(dance, sight), sight);
            let off = ((back.bearing_deg - bearing + 540.0).rem_euclid(360.0) - 180.0).abs();
            proptest::prop_assert!(off < 1e-6, "{said:?} -> {back:?}");
            proptest::prop_assert!((back.distance_m - distance).abs() < 1e-9);
            let p = Protocol::default();
            proptest::prop_assert!((p.distance_for(p.run_seconds(distance)) - distance).abs() < 1e-9);
        }
    }

    #[test]
    fn targets_and_messages_are_inverse() {
        let m = Message::towards([1.0, 2.0], [1.0, 14.0], 0.0);
        assert!((m.bearing_deg - 90.0).abs() < 1e-9, "{m:?}");
        assert!((m.distance_m - 12.0).abs() < 1e-9);
        let back = m.target([1.0, 2.0], 0.0);
        assert!((back[0] - 1.0).abs() < 1e-9 && (back[1] - 14.0).abs() < 1e-9);
        // Looking east, "straight on" is east.
        let east = message(0.0, 5.0).target([0.0, 0.0], 90.0);
        assert!(east[0].abs() < 1e-9 && (east[1] - 5.0).abs() < 1e-9);
        let behind = Message::towards([0.0, 0.0], [-3.0, 0.0], 0.0);
        assert!((behind.bearing_deg - 180.0).abs() < 1e-9);
    }

    #[test]
    fn the_run_points_at_the_bearing_and_the_path_is_continuous() {
        let p = Protocol::default();
        for bearing in [0.0, 40.0, 135.0, 270.0] {
            let m = message(bearing, 10.0);
            let run = p.run_seconds(m.distance_m);
            let (start, end) = (p.position(&m, 0.0), p.position(&m, run));
            let dir = (end[0] - start[0]).atan2(end[1] - start[1]).to_degrees();
            assert!(
                ((dir - bearing + 540.0).rem_euclid(360.0) - 180.0).abs() < 1e-6,
                "{bearing}: {dir}"
            );
            // No jump anywhere, in place or in speed: steps of a millisecond
            // stay under the fastest leg's, and change by little from one to
            // the next.
            let total = p.duration(&m);
            let mut last = (start, [0.0; 2]);
            for i in 1..=(total * 1000.0) as usize {
                let q = p.position(&m, i as f64 / 1000.0);
                let step = [q[0] - last.0[0], q[1] - last.0[1]];
                assert!(step[0].hypot(step[1]) < 2e-3, "{bearing}° at {i} ms");
                if i > 1 {
                    let change = (step[0] - last.1[0]).hypot(step[1] - last.1[1]);
                    assert!(change < 1e-5, "{bearing}°: the speed jumps at {i} ms");
                }
                last = (q, step);
            }
            let home = p.position(&m, total);
            assert!((home[0] - start[0]).hypot(home[1] - start[1]) < 1e-9);
            // Everything within the stated reach.
            for i in 0..=400 {
                let q = p.position(&m, total * i as f64 / 400.0);
                assert!(q[0].hypot(q[1]) <= p.reach() + 1e-9);
            }
        }
    }

    #[test]
    fn loops_alternate_sides_and_runs_waggle() {
        let p = Protocol::default();
        let m = message(0.0, 6.0);
        let run = p.run_seconds(m.distance_m);
        let period = run + p.loop_seconds;
        let mid_loop = |k: f64| p.position(&m, k * period + run + p.loop_seconds / 2.0);
        assert!(mid_loop(0.0)[0] > 0.7 && mid_loop(1.0)[0] < -0.7);
        // A straight-up run swings sideways by the amplitude, a whole number of
        // times, ending on its line.
        let xs: Vec<f64> = (0..=300)
            .map(|i| p.position(&m, run * i as f64 / 300.0)[0])
            .collect();
        let peak = xs.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        assert!((peak - p.waggle_amplitude).abs() < 0.005, "{peak}");
        let swings = p.waggle_rate(run) * run;
        assert!((swings - swings.round()).abs() < 1e-9);
        assert!(xs.last().unwrap().abs() < 1e-9);
    }
}
