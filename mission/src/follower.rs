//! The follower: take off, hold a stand-off pose facing the dance, watch until the
//! recogniser is sure, report the pattern and what it means, and land. Sans-IO:
//! `tick` takes the time, the newest navdata and the recogniser's latest outcome.

use ardrone::proto::navdata::{MajorState, Navdata};
use vision::{Outcome, Pattern};

use crate::control::{Gains, Steering};
use crate::estimate::{Observation, Observer};
use crate::forager::{Abort, Command};
use crate::plan::SetPoint;
use crate::safety::{GeoBox, SafetyPolicy, Verdict};
use crate::vocabulary::Vocabulary;
use crate::waggle::{DISTANCES, Message, Protocol};

#[derive(Debug, Clone, PartialEq)]
pub struct FollowerConfig {
    /// Where to hover, in the frame of the take-off point (x forward, y right, z up).
    pub standoff: [f64; 3],
    /// Which way to face there, degrees clockwise from the heading at take-off
    /// (towards the dance area).
    pub heading_deg: f64,
    pub safety: SafetyPolicy,
    pub vocabulary: Vocabulary,
    pub gains: Gains,
    pub takeoff_timeout: f64,
    pub settle_timeout: f64,
    /// After this long landing, the land command is sent again.
    pub landing_timeout: f64,
    /// The longest it watches before giving up with `none`.
    pub watch_timeout: f64,
    /// Verdicts before this much watching are not counted: the shortest dance's
    /// duration (agreed beforehand, like the vocabulary), as no dance can have
    /// been seen whole sooner. 0 trusts the recogniser to say `none` until sure.
    pub min_watch: f64,
    /// A recognition counts once it reaches this confidence...
    pub min_confidence: f64,
    /// ...in this many outcomes naming the same shape, each within
    /// `confirm_within` seconds of the last. An outcome of `none` (or one not
    /// confident enough) between them does not break the count: while a dance
    /// is under way the recogniser's view of an unfinished loop flickers
    /// ("crosses itself", "not closed") between readings of the whole one. A
    /// different shape does.
    pub confirmations: u32,
    pub confirm_within: f64,
    /// A shape is concluded only once it has been read this long (seconds,
    /// from the first reading of its streak): where the mission dances waggles,
    /// a waggle dance's first lobe (a run and its return loop) closes like a
    /// circle, and only the next run shows it for a waggle. 0 where none is danced.
    pub shape_hold: f64,
    pub settle_distance: f64,
    pub settle_time: f64,
    /// Heading from the magnetometer rather than psi (see `ForagerConfig`).
    pub magnetometer: bool,
    /// Where a waggle dance's place is measured from, to fly there; `None`: a
    /// waggle is reported and the follower lands where it watched.
    pub recruitment: Option<Recruitment>,
}

/// What the follower needs to fly to the place a waggle dance names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recruitment {
    /// The dance's centre, metres in the follower's take-off frame.
    pub dance_at: [f64; 2],
    /// The follower's line of sight to the dance, degrees clockwise from its
    /// heading at take-off.
    pub line_of_sight_deg: f64,
    pub protocol: Protocol,
    /// Speed on the way there, m/s.
    pub speed: f64,
    /// Runs a reading must have averaged before the follower acts on it.
    pub min_runs: usize,
    /// The longest the flight there may take, seconds.
    pub timeout: f64,
}

impl Recruitment {
    /// Facing the dance `standoff` metres straight ahead.
    pub fn ahead(standoff: f64) -> Self {
        Self {
            dance_at: [standoff, 0.0],
            line_of_sight_deg: 0.0,
            protocol: Protocol::default(),
            speed: 1.0,
            min_runs: 3,
            timeout: 90.0,
        }
    }

    /// How long a shape must be read before it is concluded on where waggles
    /// are danced ([`FollowerConfig::shape_hold`]), seconds: the longest run a
    /// place the follower may fly to asks for (the farthest corner of
    /// `geofence`, in the follower's take-off frame, or the protocol's range
    /// without one), and two swings to see it waggle.
    pub fn lobe_hold(&self, geofence: Option<&GeoBox>) -> f64 {
        let farthest = geofence.map_or(*DISTANCES.end(), |g| {
            let [x, y] = self.dance_at;
            [g.min, g.max]
                .iter()
                .flat_map(|a| [g.min, g.max].map(|b| (a[0] - x).hypot(b[1] - y)))
                .fold(0.0, f64::max)
                .min(*DISTANCES.end())
        });
        self.protocol.run_seconds(farthest) + 2.0 / self.protocol.waggle_hz
    }
}

impl Default for FollowerConfig {
    fn default() -> Self {
        Self {
            standoff: [0.0, 0.0, 1.6],
            heading_deg: 0.0,
            safety: SafetyPolicy::default(),
            vocabulary: Vocabulary::default(),
            gains: Gains::default(),
            takeoff_timeout: 10.0,
            settle_timeout: 20.0,
            landing_timeout: 20.0,
            watch_timeout: 120.0,
            min_watch: 0.0,
            min_confidence: 0.55,
            confirmations: 2,
            confirm_within: 6.0,
            shape_hold: 0.0,
            // The recogniser takes out the sway; the follower need only be
            // roughly on its spot (in gusts it never holds 15 cm).
            settle_distance: 0.25,
            settle_time: 1.0,
            magnetometer: false,
            recruitment: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum FollowerPhase {
    Start,
    TakingOff,
    /// Flying to the stand-off pose and settling there.
    Settling,
    /// Hovering still while the recogniser watches.
    Watching,
    /// Flying to the place a waggle dance named, and settling over it.
    Recruiting,
    Landing,
    Landed,
}

/// The follower's camera against the line from its stand-off to the dance:
/// its own drift, which moves the dancer's image against the far background
/// the recogniser steadies the picture by (a vision that took it for the
/// dancer's would turn a waggle run drifted across).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sightline {
    /// Metres right of the stand-off, across the line of sight...
    pub right: f64,
    /// ...and above it.
    pub up: f64,
    /// How far ahead the dance is, metres along the line of sight.
    pub depth: f64,
}

impl Sightline {
    /// A dance nearer than this (metres) is no line to watch along.
    const NEAREST: f64 = 1.0;

    /// How far the drift shifts the dancer's image, pixels right and down, for
    /// a camera of `focal` pixels (near the picture's middle): moving right
    /// moves what it watches left, moving up moves it down.
    pub fn parallax(&self, focal: f64) -> [f64; 2] {
        [
            -focal * self.right / self.depth,
            focal * self.up / self.depth,
        ]
    }
}

/// What the follower decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub pattern: Pattern,
    pub confidence: f64,
    /// The pattern's meaning in the vocabulary.
    pub message: Option<String>,
    /// Seconds spent watching.
    pub watched: f64,
    /// A waggle dance's reading, and where the follower flew.
    pub waggle: Option<Decoded>,
}

/// A waggle dance as the follower read it.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub message: Message,
    pub runs_seen: usize,
    /// The place, metres in the follower's take-off frame (where it flies, if
    /// recruited).
    pub target: [f64; 2],
}

/// The verdict the follower concludes on.
#[derive(Debug, Clone, Copy)]
struct Conclusion<'a> {
    pattern: Pattern,
    confidence: f64,
    waggle: Option<&'a vision::waggle::Reading>,
    /// The verdict it comes from (none for a watch given up on).
    verdict: Option<&'a Outcome>,
}

impl<'a> Conclusion<'a> {
    fn of(o: &'a Outcome) -> Self {
        Self {
            pattern: o.pattern,
            confidence: o.confidence,
            waggle: o.waggle.as_ref().filter(|_| o.pattern == Pattern::Waggle),
            verdict: Some(o),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Follower {
    config: FollowerConfig,
    steering: Steering,
    seen: Observer,
    phase: FollowerPhase,
    phase_since: f64,
    /// The shape being confirmed, how many times, and when last.
    streak: (Pattern, u32, f64),
    /// When that streak's first reading came.
    streak_began: f64,
    /// The newest verdict counted, and its confidence.
    last: Option<(Pattern, f64)>,
    report: Option<Report>,
    abort: Option<Abort>,
    /// Where the flight to a waggle's place began.
    outbound: Option<[f64; 3]>,
    /// A waggle reading confirmed while the dance may still show more runs, as
    /// recruits watch a dance out before they leave: the reading with the most
    /// runs so far, and when that count last grew.
    waiting: Option<(Outcome, f64)>,
    /// A waggle was read in this watch (from any number of runs).
    waggle_seen: bool,
    /// The verdict concluded on.
    concluded_on: Option<Outcome>,
}

impl Follower {
    pub fn new(config: FollowerConfig) -> Self {
        Self {
            steering: Steering::new(config.gains, config.settle_distance, config.settle_time),
            config,
            seen: Observer::new(),
            phase: FollowerPhase::Start,
            phase_since: 0.0,
            streak: (Pattern::None, 0, 0.0),
            streak_began: 0.0,
            last: None,
            report: None,
            abort: None,
            outbound: None,
            waiting: None,
            waggle_seen: false,
            concluded_on: None,
        }
    }

    pub fn phase(&self) -> &FollowerPhase {
        &self.phase
    }

    /// Whether frames should go to the recogniser now.
    pub fn watching(&self) -> bool {
        self.phase == FollowerPhase::Watching
    }

    pub fn report(&self) -> Option<&Report> {
        self.report.as_ref()
    }

    /// The verdict the report rests on: for a waggle, the reading kept while
    /// the dance went on, which later verdicts (of the forager leaving, say)
    /// need not repeat.
    pub fn concluded_on(&self) -> Option<&Outcome> {
        self.concluded_on.as_ref()
    }

    pub fn aborted(&self) -> Option<Abort> {
        self.abort
    }

    /// The operator's emergency stop: cut the motors, end the mission.
    pub fn emergency_stop(&mut self, now: f64) -> Vec<Command> {
        self.abort = Some(Abort::EmergencyStop);
        self.enter(FollowerPhase::Landed, now);
        vec![Command::Emergency]
    }

    /// The operator's landing (see `Forager::land_now`).
    pub fn land_now(&mut self, now: f64) -> Vec<Command> {
        match self.phase {
            FollowerPhase::Landing | FollowerPhase::Landed => Vec::new(),
            FollowerPhase::Start => {
                self.abort = Some(Abort::Operator);
                self.enter(FollowerPhase::Landed, now);
                Vec::new()
            }
            _ => {
                self.abort = Some(Abort::Operator);
                self.enter(FollowerPhase::Landing, now);
                vec![Command::Land]
            }
        }
    }

    /// The forager gave up its dance (a safety landing, a timeout): nothing will
    /// come to watch, so the follower lands rather than hover out its watch.
    pub fn stand_down(&mut self, now: f64) -> Vec<Command> {
        match self.phase {
            FollowerPhase::Start | FollowerPhase::Landing | FollowerPhase::Landed => Vec::new(),
            // The dance is over: act on the runs seen.
            FollowerPhase::Watching if self.waiting.is_some() => {
                let mut out = Vec::new();
                self.conclude_on_waggle_kept(now, &mut out);
                out
            }
            _ => {
                self.abort.get_or_insert(Abort::NoDance);
                self.enter(FollowerPhase::Landing, now);
                vec![Command::Land]
            }
        }
    }

    /// The estimated position, metres in the frame of the take-off point.
    pub fn position(&self) -> [f64; 3] {
        self.seen.estimate.pose().position
    }

    /// Where the follower is across its line of sight to the dance (see
    /// [`Sightline`]); `None` where it is told no place to watch from and to.
    pub fn sightline(&self) -> Option<Sightline> {
        let dance = self.config.recruitment.as_ref()?.dance_at;
        let [sx, sy, sz] = self.config.standoff;
        let (ax, ay) = (dance[0] - sx, dance[1] - sy);
        let length = ax.hypot(ay);
        if length < Sightline::NEAREST {
            return None;
        }
        let (ux, uy) = (ax / length, ay / length);
        let [x, y, z] = self.position();
        Some(Sightline {
            right: (x - sx) * -uy + (y - sy) * ux,
            up: z - sz,
            depth: ((dance[0] - x) * ux + (dance[1] - y) * uy).max(Sightline::NEAREST),
        })
    }

    fn enter(&mut self, phase: FollowerPhase, now: f64) {
        self.phase = phase;
        self.phase_since = now;
        self.steering.retarget();
    }

    fn conclude(&mut self, now: f64, outcome: Conclusion<'_>, out: &mut Vec<Command>) {
        let (pattern, confidence) = (outcome.pattern, outcome.confidence);
        let decoded = self.decode(outcome.waggle);
        let message = match &decoded {
            Some(d) => Some(d.message.to_string()),
            None => self.config.vocabulary.message(pattern).map(str::to_owned),
        };
        let recruited = decoded.is_some() && self.config.recruitment.is_some();
        self.concluded_on = outcome.verdict.cloned();
        self.report = Some(Report {
            pattern,
            confidence,
            message,
            watched: now - self.phase_since,
            waggle: decoded,
        });
        if recruited {
            self.outbound = Some(self.position());
            self.enter(FollowerPhase::Recruiting, now);
        } else {
            self.enter(FollowerPhase::Landing, now);
            out.push(Command::Land);
        }
    }

    /// A waggle reading as a place in the follower's frame.
    fn decode(&self, reading: Option<&vision::waggle::Reading>) -> Option<Decoded> {
        let reading = reading?;
        let recruitment = self.recruitment();
        let message = Message {
            bearing_deg: reading.bearing_deg,
            distance_m: recruitment.protocol.distance_for(reading.run_seconds),
        };
        Some(Decoded {
            target: message.target(recruitment.dance_at, recruitment.line_of_sight_deg),
            message,
            runs_seen: reading.runs_seen,
        })
    }

    /// Whether `o` is ready to be counted: a waggle once it has averaged enough
    /// runs (an early reading's period rests on one gap).
    fn countable(&self, o: &Outcome) -> bool {
        if o.pattern == Pattern::None || o.confidence < self.config.min_confidence {
            return false;
        }
        // A loop closed only across its unseen end may be three sides and a
        // chord: the dancer is still flying, so wait to see it close.
        if o.trajectory.is_some_and(|f| f.closed_unseen) && o.pattern != Pattern::Waggle {
            return false;
        }
        match (o.pattern, &o.waggle) {
            (Pattern::Waggle, Some(r)) => {
                r.runs_seen >= self.config.recruitment.map_or(2, |rc| rc.min_runs)
            }
            (Pattern::Waggle, None) => false,
            _ => true,
        }
    }

    /// Keeps a confirmed waggle reading `o` if it has seen as many runs as the
    /// one kept, or more (a later reading of the same runs has the longer track).
    /// The dance is still growing while runs are added, kept or not: a new run
    /// that the decoder drops (a run bent by a gust, or one split in two) still
    /// says the dance goes on.
    fn keep_waiting(&mut self, now: f64, o: &Outcome) {
        let runs = |o: &Outcome| {
            o.waggle
                .as_ref()
                .map_or((0, 0), |r| (r.runs_seen, r.runs.len()))
        };
        // Compared as (runs kept, runs found), kept first: a reading behind the
        // one kept is an older view of the dance, and any step ahead is growth.
        let (before, since) = match &self.waiting {
            Some((k, at)) => (runs(k), Some(*at)),
            None => ((0, 0), None),
        };
        let seen = runs(o);
        if seen < before {
            return;
        }
        let grew_at = match since {
            Some(at) if seen == before => at,
            _ => now,
        };
        self.waiting = Some((o.clone(), grew_at));
    }

    /// How waggles are read and acted on: as configured, or the default
    /// protocol where the follower is told of no place to fly to.
    fn recruitment(&self) -> Recruitment {
        self.config.recruitment.unwrap_or(Recruitment::ahead(0.0))
    }

    /// Concludes on the waggle reading kept, if there is one; whether there was.
    fn conclude_on_waggle_kept(&mut self, now: f64, out: &mut Vec<Command>) -> bool {
        let Some((reading, _)) = self.waiting.take() else {
            return false;
        };
        self.conclude(now, Conclusion::of(&reading), out);
        true
    }

    /// Whether the waggle reading kept has seen all of the dance it will: every
    /// run the protocol dances, or no new one for one and a half of the dance's
    /// periods (a run hidden, or the dance cut short).
    fn seen_whole_dance(&self, now: f64) -> bool {
        let Some((
            Outcome {
                waggle: Some(r), ..
            },
            grew_at,
        )) = &self.waiting
        else {
            return false;
        };
        let protocol = self.recruitment().protocol;
        let period = r.run_seconds + protocol.loop_seconds;
        r.runs_seen >= protocol.runs as usize || now - grew_at >= 1.5 * period
    }

    /// Flies straight to the waggle's place at the watching height and settles
    /// over it; whether it has.
    fn recruit(&mut self, now: f64, in_phase: f64, fresh: bool, out: &mut Vec<Command>) -> bool {
        let (Some(recruitment), Some(from), Some(target)) = (
            self.config.recruitment,
            self.outbound,
            self.report
                .as_ref()
                .and_then(|r| r.waggle.as_ref())
                .map(|d| d.target),
        ) else {
            return true;
        };
        let to = [target[0], target[1], self.config.standoff[2]];
        let leg: [f64; 3] = std::array::from_fn(|i| to[i] - from[i]);
        let length = leg.iter().map(|d| d * d).sum::<f64>().sqrt().max(1e-6);
        let along = (in_phase * recruitment.speed).min(length);
        let moving = along < length;
        let target = SetPoint {
            position: std::array::from_fn(|i| from[i] + leg[i] * along / length),
            velocity: std::array::from_fn(|i| {
                if moving {
                    leg[i] / length * recruitment.speed
                } else {
                    0.0
                }
            }),
            acceleration: [0.0; 3],
        };
        !moving && self.steer_to(now, &target, fresh, out)
    }

    /// Steers towards `target` facing the dance (commands on fresh navdata);
    /// whether it has settled there.
    fn steer_to(
        &mut self,
        now: f64,
        target: &SetPoint,
        fresh: bool,
        out: &mut Vec<Command>,
    ) -> bool {
        let heading = self.config.heading_deg.to_radians();
        let (command, settled) =
            self.steering
                .steer(now, &self.seen.estimate.pose(), target, heading, fresh);
        out.extend(command.map(Command::Move));
        settled
    }

    /// Advances to `now`; `navdata` arrived since the last tick, `outcome` is the
    /// recogniser's newest verdict on what it has watched, if one was computed.
    pub fn tick(
        &mut self,
        now: f64,
        navdata: Option<&Navdata>,
        outcome: Option<&Outcome>,
    ) -> Vec<Command> {
        let mut out = Vec::new();
        let Observation { dt, silence } = self.seen.observe(now, navdata, self.config.magnetometer);
        if self.seen.emergency
            && !matches!(self.phase, FollowerPhase::Start | FollowerPhase::Landed)
        {
            // Motors cut: it is on the ground (or falling); nothing to command.
            self.abort.get_or_insert(Abort::DroneEmergency);
            self.enter(FollowerPhase::Landed, now);
            return out;
        }
        let airborne = matches!(
            self.phase,
            FollowerPhase::Settling | FollowerPhase::Watching | FollowerPhase::Recruiting
        );
        if airborne {
            match self.config.safety.assess(
                self.seen.estimate.pose().position,
                self.seen.battery,
                silence,
            ) {
                Verdict::LandNow(reason) | Verdict::ReturnAndLand(reason) => {
                    self.abort.get_or_insert(Abort::Safety(reason));
                    self.enter(FollowerPhase::Landing, now);
                    out.push(Command::Land);
                    return out;
                }
                Verdict::Hover(_) => {
                    // Blind: hold still, and let no step's clock run.
                    self.phase_since += dt;
                    out.push(Command::Hover);
                    return out;
                }
                Verdict::FinishThenLand(_) | Verdict::Fine => {}
            }
        }
        let in_phase = now - self.phase_since;
        match self.phase {
            FollowerPhase::Start => {
                self.enter(FollowerPhase::TakingOff, now);
                out.push(Command::Takeoff);
            }
            FollowerPhase::TakingOff => {
                if matches!(
                    self.seen.major,
                    Some(MajorState::Hovering | MajorState::Flying)
                ) {
                    self.seen.estimate.reset([0.0, 0.0], 0.0);
                    self.enter(FollowerPhase::Settling, now);
                } else if in_phase > self.config.takeoff_timeout {
                    self.abort = Some(Abort::Timeout("take-off"));
                    self.enter(FollowerPhase::Landing, now);
                    out.push(Command::Land);
                }
            }
            FollowerPhase::Settling => {
                if self.hold(now, navdata.is_some(), &mut out) {
                    self.enter(FollowerPhase::Watching, now);
                } else if in_phase > self.config.settle_timeout {
                    self.abort = Some(Abort::Timeout("settling"));
                    self.enter(FollowerPhase::Landing, now);
                    out.push(Command::Land);
                }
            }
            FollowerPhase::Watching => {
                self.hold(now, navdata.is_some(), &mut out);
                if let Some(o) = outcome.filter(|_| in_phase >= self.config.min_watch) {
                    self.last = Some((o.pattern, o.confidence));
                    self.waggle_seen |=
                        o.pattern == Pattern::Waggle && o.confidence >= self.config.min_confidence;
                    let within = self.config.confirm_within;
                    let counted = self.countable(o);
                    self.streak = match (counted, self.streak) {
                        (true, (p, n, at)) if p == o.pattern && now - at <= within => {
                            (p, n + 1, now)
                        }
                        (true, _) => {
                            self.streak_began = now;
                            (o.pattern, 1, now)
                        }
                        (false, streak) => streak,
                    };
                    // Only a reading that counts may be acted on: one that
                    // does not (unsure, `none`, a waggle of too few runs) leaves
                    // the streak as it was, and is no reading of its dance.
                    if counted && self.streak.1 >= self.config.confirmations {
                        let held = now - self.streak_began >= self.config.shape_hold;
                        if o.pattern == Pattern::Waggle {
                            self.keep_waiting(now, o);
                        } else if !self.waggle_seen && held {
                            self.conclude(now, Conclusion::of(o), &mut out);
                            return out;
                        }
                        // A shape read once a waggle has been is one of its
                        // loops seen alone (a lobe of the figure-eight closes
                        // into a triangle too): the dance is the waggle. A
                        // shape's dance is read as a waggle about once in 650
                        // evaluated sequences; a waggle's loops as a shape
                        // live, one round in three.
                    }
                }
                if self.seen_whole_dance(now) {
                    self.conclude_on_waggle_kept(now, &mut out);
                    return out;
                }
                if in_phase > self.config.watch_timeout
                    && !self.conclude_on_waggle_kept(now, &mut out)
                {
                    self.abort = Some(Abort::Timeout("watching"));
                    // As sure of `none` as the last verdict was (of a shape it
                    // was not sure enough of, the rest); of nothing seen, not at all.
                    let confidence = match self.last {
                        Some((Pattern::None, c)) => c,
                        Some((_, c)) => 1.0 - c,
                        None => 0.0,
                    };
                    let none = Conclusion {
                        pattern: Pattern::None,
                        confidence,
                        waggle: None,
                        verdict: None,
                    };
                    self.conclude(now, none, &mut out);
                }
            }
            FollowerPhase::Recruiting => {
                if self.recruit(now, in_phase, navdata.is_some(), &mut out) {
                    self.enter(FollowerPhase::Landing, now);
                    out.push(Command::Land);
                } else if self
                    .config
                    .recruitment
                    .is_some_and(|r| in_phase > r.timeout)
                {
                    self.abort = Some(Abort::Timeout("flying to the waggle's place"));
                    self.enter(FollowerPhase::Landing, now);
                    out.push(Command::Land);
                }
            }
            FollowerPhase::Landing => {
                if self.seen.landed(in_phase) {
                    self.enter(FollowerPhase::Landed, now);
                } else if in_phase > self.config.landing_timeout {
                    // Say it again: the latch is on, but a lost datagram costs nothing.
                    self.phase_since = now;
                    out.push(Command::Land);
                }
            }
            FollowerPhase::Landed => {}
        }
        out
    }

    /// Holds the stand-off pose (commands on fresh navdata); whether it has settled.
    fn hold(&mut self, now: f64, fresh: bool, out: &mut Vec<Command>) -> bool {
        let target = SetPoint {
            position: self.config.standoff,
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
        };
        self.steer_to(now, &target, fresh, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardrone::proto::navdata::{ControlState, Demo};

    fn nav(major: MajorState, altitude_mm: i32) -> Navdata {
        let mut n = Navdata::default();
        n.options.demo = Some(Demo {
            ctrl_state: ControlState::new(major, 0).raw(),
            vbat_flying_percentage: 90,
            altitude: altitude_mm,
            ..Demo::default()
        });
        n
    }

    fn outcome(pattern: Pattern, confidence: f64) -> Outcome {
        Outcome {
            pattern,
            confidence,
            reason: None,
            frames: 100,
            ..Outcome::nothing(vision::Method::Robust)
        }
    }

    #[test]
    fn verdicts_before_the_shortest_dance_could_end_do_not_count() {
        let mut f = Follower::new(FollowerConfig {
            min_watch: 10.0,
            settle_time: 0.0,
            ..FollowerConfig::default()
        });
        f.tick(0.0, None, None);
        f.tick(0.1, Some(&nav(MajorState::Hovering, 1600)), None);
        let mut t = 0.2;
        while !f.watching() {
            f.tick(t, Some(&nav(MajorState::Hovering, 1600)), None);
            t += 0.1;
            assert!(t < 5.0, "never settled");
        }
        let sure = outcome(Pattern::Triangle, 0.95);
        let hovering = nav(MajorState::Hovering, 1600);
        for _ in 0..5 {
            f.tick(t, Some(&hovering), Some(&sure));
            t += 0.5;
        }
        assert!(f.watching(), "too early to believe it");
        while t < 12.0 {
            f.tick(t, Some(&hovering), None);
            t += 0.1;
        }
        f.tick(t, Some(&hovering), Some(&sure));
        f.tick(t + 0.5, Some(&hovering), Some(&sure));
        assert_eq!(f.report().map(|r| r.pattern), Some(Pattern::Triangle));
    }

    #[test]
    fn the_sightline_is_the_drift_across_the_line_to_the_dance() {
        // Watching a dance 5 m to its right (east) from a stand-off at take-off.
        let mut f = Follower::new(FollowerConfig {
            standoff: [0.0, 0.0, 1.6],
            recruitment: Some(Recruitment {
                dance_at: [0.0, 5.0],
                ..Recruitment::ahead(5.0)
            }),
            ..FollowerConfig::default()
        });
        f.tick(0.0, None, None);
        // Two seconds drifting 5 cm/s forward (north: to the left of a line
        // looking east) and settling 8 cm high.
        let mut drifting = nav(MajorState::Hovering, 1680);
        if let Some(d) = drifting.options.demo.as_mut() {
            d.vx = 50.0;
        }
        for i in 0..=20 {
            f.tick(0.1 + 0.1 * f64::from(i), Some(&drifting), None);
        }
        let s = f.sightline().unwrap();
        assert!((s.right + 0.1).abs() < 0.01, "{s:?}");
        assert!((s.up - 0.08).abs() < 1e-9, "{s:?}");
        assert!((s.depth - 5.0).abs() < 0.01, "{s:?}");
        // 10 cm left at 5 m: what it watches moves right, 2 % of the focal
        // length; 8 cm up moves it down.
        let [dx, dy] = s.parallax(500.0);
        assert!(
            (dx - 10.0).abs() < 1.0 && (dy - 8.0).abs() < 1e-6,
            "{dx} {dy}"
        );
        // Told no place, it watches along no line.
        assert_eq!(Follower::new(FollowerConfig::default()).sightline(), None);
    }

    #[test]
    fn a_landing_right_after_take_off_waits_for_the_truth() {
        let mut f = Follower::new(FollowerConfig::default());
        assert_eq!(f.tick(0.0, None, None), [Command::Takeoff]);
        // The operator lands it before navdata shows the take-off: the packets
        // still say LANDED, but the motors may be spinning up.
        assert_eq!(f.land_now(0.05), [Command::Land]);
        f.tick(0.1, Some(&nav(MajorState::Landed, 0)), None);
        assert_eq!(*f.phase(), FollowerPhase::Landing, "not believed yet");
        // Seen airborne, then down: landed.
        f.tick(0.2, Some(&nav(MajorState::TakingOff, 100)), None);
        f.tick(0.3, Some(&nav(MajorState::Landed, 0)), None);
        assert_eq!(*f.phase(), FollowerPhase::Landed);
        // Never off the ground: believed after the grace period.
        let mut g = Follower::new(FollowerConfig::default());
        g.tick(0.0, None, None);
        g.land_now(0.05);
        g.tick(1.0, Some(&nav(MajorState::Landed, 0)), None);
        assert_eq!(*g.phase(), FollowerPhase::Landing);
        g.tick(1.6, Some(&nav(MajorState::Landed, 0)), None);
        assert_eq!(*g.phase(), FollowerPhase::Landed);
    }

    #[test]
    fn a_drone_that_cuts_its_own_motors_ends_the_watch() {
        let mut f = Follower::new(FollowerConfig::default());
        f.tick(0.0, None, None);
        f.tick(0.1, Some(&nav(MajorState::Hovering, 1000)), None);
        let mut cut = nav(MajorState::Default, 0);
        cut.state |= ardrone::proto::navdata::DroneState::EMERGENCY;
        assert_eq!(f.tick(0.2, Some(&cut), None), []);
        assert_eq!(*f.phase(), FollowerPhase::Landed);
        assert_eq!(f.aborted(), Some(Abort::DroneEmergency));
        assert_eq!(f.tick(0.3, Some(&cut), None), [], "and stays quiet");
    }

    #[test]
    fn the_operator_can_land_it_at_any_time() {
        let mut never = Follower::new(FollowerConfig::default());
        assert_eq!(never.land_now(0.0), []);
        assert_eq!(never.tick(0.1, None, None), [], "it never takes off");
        let mut f = Follower::new(FollowerConfig::default());
        f.tick(0.0, None, None);
        f.tick(0.1, Some(&nav(MajorState::Hovering, 1000)), None);
        assert_eq!(f.land_now(0.2), [Command::Land]);
        assert_eq!(f.land_now(0.3), [], "once is enough");
        assert_eq!(f.aborted(), Some(Abort::Operator));
        f.tick(0.4, Some(&nav(MajorState::Landed, 0)), None);
        assert_eq!(*f.phase(), FollowerPhase::Landed);
        assert_eq!(f.report(), None);
    }

    #[test]
    fn watches_until_two_confident_agreeing_outcomes_then_lands_with_the_message() {
        let mut f = Follower::new(FollowerConfig::default());
        assert_eq!(f.tick(0.0, None, None), [Command::Takeoff]);
        f.tick(0.1, Some(&nav(MajorState::Hovering, 1000)), None);
        assert_eq!(*f.phase(), FollowerPhase::Settling);
        // Hover at 1.6 m for the settle time.
        let mut t = 0.2;
        while !f.watching() {
            f.tick(t, Some(&nav(MajorState::Hovering, 1600)), None);
            t += 0.066;
            assert!(t < 5.0, "never settled");
        }
        f.tick(
            t,
            Some(&nav(MajorState::Hovering, 1600)),
            Some(&outcome(Pattern::None, 1.0)),
        );
        f.tick(
            t + 0.5,
            Some(&nav(MajorState::Hovering, 1600)),
            Some(&outcome(Pattern::Circle, 0.9)),
        );
        assert!(f.watching(), "one outcome is not enough");
        f.tick(
            t + 1.0,
            Some(&nav(MajorState::Hovering, 1600)),
            Some(&outcome(Pattern::Triangle, 0.9)),
        );
        assert!(f.watching(), "disagreeing outcomes restart the count");
        let out = f.tick(
            t + 1.5,
            Some(&nav(MajorState::Hovering, 1600)),
            Some(&outcome(Pattern::Triangle, 0.8)),
        );
        assert!(out.contains(&Command::Land));
        let report = f.report().unwrap();
        assert_eq!(report.pattern, Pattern::Triangle);
        assert_eq!(report.message.as_deref(), Some("victim found"));
        f.tick(t + 5.0, Some(&nav(MajorState::Landed, 0)), None);
        assert_eq!(*f.phase(), FollowerPhase::Landed);
    }

    /// A watching follower, its clock at the returned time.
    fn watching() -> (Follower, f64) {
        watching_with(FollowerConfig::default())
    }

    fn watching_with(config: FollowerConfig) -> (Follower, f64) {
        let mut f = Follower::new(config);
        f.tick(0.0, None, None);
        f.tick(0.1, Some(&nav(MajorState::Hovering, 1000)), None);
        let mut t = 0.2;
        while !f.watching() {
            f.tick(t, Some(&nav(MajorState::Hovering, 1600)), None);
            t += 0.066;
            assert!(t < 5.0, "never settled");
        }
        (f, t)
    }

    #[test]
    fn an_unsure_reading_between_two_agreeing_ones_does_not_break_the_count() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        f.tick(t, Some(&hover), Some(&outcome(Pattern::Triangle, 0.99)));
        f.tick(t + 0.5, Some(&hover), Some(&outcome(Pattern::None, 0.66)));
        f.tick(t + 1.0, Some(&hover), Some(&outcome(Pattern::Circle, 0.3)));
        assert!(f.watching());
        let out = f.tick(
            t + 3.0,
            Some(&hover),
            Some(&outcome(Pattern::Triangle, 0.99)),
        );
        assert!(out.contains(&Command::Land));
        assert_eq!(f.report().unwrap().pattern, Pattern::Triangle);
    }

    #[test]
    fn a_loop_closed_only_across_its_unseen_end_does_not_count() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        let unseen_close = Outcome {
            trajectory: Some(vision::trajectory::Features {
                closed_unseen: true,
                ..Default::default()
            }),
            ..outcome(Pattern::Triangle, 0.99)
        };
        for k in 0..4 {
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&unseen_close));
        }
        assert!(f.watching(), "four readings closed unseen confirm nothing");
        f.tick(
            t + 2.5,
            Some(&hover),
            Some(&outcome(Pattern::Rectangle, 0.99)),
        );
        let out = f.tick(
            t + 3.0,
            Some(&hover),
            Some(&outcome(Pattern::Rectangle, 0.99)),
        );
        assert!(out.contains(&Command::Land));
        assert_eq!(f.report().unwrap().pattern, Pattern::Rectangle);
    }

    /// A waggle reading from `runs` runs, each 5.5 s (a period of 9.5 s).
    fn waggle_read(runs: usize) -> Outcome {
        Outcome {
            waggle: Some(vision::waggle::Reading {
                bearing_deg: 40.0,
                bearing_spread_deg: 2.0,
                run_seconds: 5.5,
                run_seconds_spread: 0.1,
                runs_seen: runs,
                confidence: 0.9,
                runs: Vec::new(),
            }),
            ..outcome(Pattern::Waggle, 0.9)
        }
    }

    #[test]
    fn a_waggle_is_watched_out_until_no_new_run_comes() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        for k in 0..4 {
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&waggle_read(3)));
        }
        assert!(f.watching(), "confirmed, but the dance may go on");
        // Readings of the same three runs keep coming: after one and a half
        // periods (14.25 s) without another, it acts on them.
        let mut now = t + 2.0;
        while f.watching() {
            f.tick(now, Some(&hover), Some(&waggle_read(3)));
            now += 0.5;
            assert!(now < t + 30.0, "never acted");
        }
        assert!(now - t >= 14.0, "acted after {:.1} s", now - t);
        let report = f.report().unwrap();
        assert_eq!(report.waggle.as_ref().unwrap().runs_seen, 3);
    }

    /// [`waggle_read`] with `found` stretches in all, those past `kept` dropped.
    fn waggle_found(kept: usize, found: usize) -> Outcome {
        let mut o = waggle_read(kept);
        let run = |k: usize| vision::waggle::Run {
            first: 300 * k,
            last: 300 * k + 150,
            direction_deg: 40.0,
            crossing_s: 10.0 * k as f64,
            amplitude_px: 6.0,
            middle_px: [320.0, 180.0],
            speed_px: 0.5,
            residual_px: 1.0,
            weight: 100.0,
            outlier: k >= kept,
        };
        if let Some(r) = o.waggle.as_mut() {
            r.runs = (0..found).map(run).collect();
        }
        o
    }

    #[test]
    fn a_waggle_goes_on_while_runs_are_added_even_runs_dropped() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        f.tick(t, Some(&hover), Some(&waggle_found(3, 3)));
        // Ten seconds on, a fourth run the decoder drops: the dance goes on.
        for k in 1..=40 {
            let o = waggle_found(3, if k < 20 { 3 } else { 4 });
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&o));
        }
        // One and a half periods (14.25 s) after the first reading, but not
        // after the last run: still watching.
        assert!(f.watching(), "acted while runs were still being added");
        let mut now = t + 20.5;
        while f.watching() {
            f.tick(now, Some(&hover), Some(&waggle_found(3, 4)));
            now += 0.5;
            assert!(now < t + 40.0, "never acted");
        }
        // 14.25 s after the fourth run was found.
        assert!(now - t >= 24.0, "acted after {:.1} s", now - t);
        assert_eq!(f.report().unwrap().waggle.as_ref().unwrap().runs_seen, 3);
    }

    #[test]
    fn a_waggle_seen_to_its_last_run_is_acted_on_at_once() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        f.tick(t, Some(&hover), Some(&waggle_read(2)));
        f.tick(t + 0.5, Some(&hover), Some(&waggle_read(3)));
        assert!(f.watching());
        // A reading of fewer runs (the track grew past the dance) is not kept.
        f.tick(t + 1.0, Some(&hover), Some(&waggle_read(2)));
        assert!(f.watching());
        for k in 3..18 {
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&waggle_read(3)));
        }
        assert!(f.watching());
        let all = crate::waggle::Protocol::default().runs as usize;
        f.tick(t + 9.0, Some(&hover), Some(&waggle_read(all)));
        assert!(!f.watching(), "the protocol's runs: the whole dance");
        assert_eq!(f.report().unwrap().waggle.as_ref().unwrap().runs_seen, all);
    }

    #[test]
    fn a_loop_of_a_waggle_read_alone_does_not_replace_it() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        f.tick(t, Some(&hover), Some(&waggle_read(3)));
        f.tick(t + 0.5, Some(&hover), Some(&waggle_read(3)));
        for k in 2..6 {
            let lobe = outcome(Pattern::Triangle, 0.98);
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&lobe));
        }
        assert!(f.watching(), "a waggle is being watched out");
        let mut now = t + 3.0;
        while f.watching() {
            f.tick(now, Some(&hover), None);
            now += 0.5;
            assert!(now < t + 30.0, "never acted");
        }
        assert_eq!(f.report().unwrap().pattern, Pattern::Waggle);
        // What the report rests on is the waggle reading, not the last verdict.
        let on = f.concluded_on().unwrap();
        assert_eq!(on.pattern, Pattern::Waggle);
        assert_eq!(on.waggle.as_ref().unwrap().runs_seen, 3);
    }

    #[test]
    fn once_a_waggle_is_read_from_too_few_runs_a_shape_does_not_conclude() {
        // Told to act on three runs: two are no reading to act on, but they
        // say a waggle is under way, and its loops close into shapes.
        let (mut f, t) = watching_with(FollowerConfig {
            recruitment: Some(Recruitment::ahead(5.0)),
            ..FollowerConfig::default()
        });
        let hover = nav(MajorState::Hovering, 1600);
        f.tick(t, Some(&hover), Some(&waggle_read(2)));
        for k in 1..6 {
            let lobe = outcome(Pattern::Circle, 0.98);
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&lobe));
        }
        assert!(f.watching());
        let all = crate::waggle::Protocol::default().runs as usize;
        f.tick(t + 3.0, Some(&hover), Some(&waggle_read(all)));
        f.tick(t + 3.5, Some(&hover), Some(&waggle_read(all)));
        assert_eq!(f.report().unwrap().pattern, Pattern::Waggle);
    }

    #[test]
    fn readings_that_do_not_count_are_not_concluded_on_when_a_streak_stands() {
        // A lobe confirmed as a circle, not yet held; then a waggle read from
        // two runs where three are asked for, for longer than the dance's
        // period and a half: that reading is not acted on (it was, beside a
        // busy core in CI, and the follower flew on two runs).
        let config = FollowerConfig {
            shape_hold: 10.0,
            recruitment: Some(Recruitment::ahead(5.0)),
            ..FollowerConfig::default()
        };
        let (mut f, t) = watching_with(config);
        let hover = nav(MajorState::Hovering, 1600);
        let circle = outcome(Pattern::Circle, 0.97);
        f.tick(t, Some(&hover), Some(&circle));
        f.tick(t + 0.5, Some(&hover), Some(&circle));
        for k in 2..40 {
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&waggle_read(2)));
        }
        assert!(f.watching(), "concluded on {:?}", f.concluded_on());
        let all = crate::waggle::Protocol::default().runs as usize;
        f.tick(t + 20.0, Some(&hover), Some(&waggle_read(all)));
        f.tick(t + 20.5, Some(&hover), Some(&waggle_read(all)));
        assert_eq!(f.report().unwrap().waggle.as_ref().unwrap().runs_seen, all);
        // A circle confirmed, then only `none` past the hold: nothing to
        // conclude on until the circle is read again.
        let (mut f, t) = watching_with(FollowerConfig {
            shape_hold: 10.0,
            ..FollowerConfig::default()
        });
        f.tick(t, Some(&hover), Some(&circle));
        f.tick(t + 0.5, Some(&hover), Some(&circle));
        for k in 2..30 {
            let none = outcome(Pattern::None, 0.7);
            f.tick(t + 0.5 * k as f64, Some(&hover), Some(&none));
        }
        assert!(f.watching(), "concluded on {:?}", f.concluded_on());
        let mut now = t + 15.0;
        while f.watching() {
            f.tick(now, Some(&hover), Some(&circle));
            now += 0.5;
            assert!(now < t + 40.0, "never concluded");
        }
        assert_eq!(f.report().unwrap().pattern, Pattern::Circle);
    }

    #[test]
    fn a_shape_is_held_for_the_longest_run_a_fenced_place_asks_for() {
        let r = Recruitment::ahead(5.0);
        let p = r.protocol;
        // The farthest corner from the dance (5, 0): (-20, ±20), 32 m.
        let fence = GeoBox {
            min: [-20.0, -20.0, 0.0],
            max: [22.0, 20.0, 3.0],
        };
        let swings = 2.0 / p.waggle_hz;
        let far = 25.0f64.hypot(20.0);
        assert!((r.lobe_hold(Some(&fence)) - p.run_seconds(far) - swings).abs() < 1e-9);
        let unfenced = p.run_seconds(*DISTANCES.end()) + swings;
        assert!((r.lobe_hold(None) - unfenced).abs() < 1e-9);
    }

    #[test]
    fn where_waggles_are_danced_a_shape_is_held_until_a_next_run_could_show() {
        let hold = 10.0;
        let (mut f, t) = watching_with(FollowerConfig {
            shape_hold: hold,
            ..FollowerConfig::default()
        });
        let hover = nav(MajorState::Hovering, 1600);
        // A waggle's first lobe, closed: read as a circle, and confirmed, but
        // not yet held long enough; then the second run shows it for a waggle.
        let circle = outcome(Pattern::Circle, 0.97);
        let mut readings = (0..40).map(|k| {
            if k == 12 {
                waggle_read(2)
            } else {
                circle.clone()
            }
        });
        for k in 0..12 {
            f.tick(t + 0.5 * k as f64, Some(&hover), readings.next().as_ref());
        }
        assert!(f.watching(), "concluded on a lobe before its next run");
        for k in 12..40 {
            f.tick(t + 0.5 * k as f64, Some(&hover), readings.next().as_ref());
        }
        assert!(f.watching(), "a circle concluded once a waggle was read");
        // A circle danced: concluded once held, read over the hold's length
        // with unsure readings between (which do not break the streak).
        let (mut f, t) = watching_with(FollowerConfig {
            shape_hold: hold,
            ..FollowerConfig::default()
        });
        let mut now = t;
        while f.watching() {
            let o = if (now - t) % 2.0 < 0.5 {
                outcome(Pattern::None, 0.7)
            } else {
                outcome(Pattern::Circle, 0.97)
            };
            f.tick(now, Some(&hover), Some(&o));
            now += 0.5;
            assert!(now < t + 30.0, "never concluded");
        }
        assert!(now - t >= hold, "concluded after {:.1} s", now - t);
        assert_eq!(f.report().unwrap().pattern, Pattern::Circle);
    }

    #[test]
    fn a_dance_cut_short_leaves_the_follower_the_runs_it_saw() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        f.tick(t, Some(&hover), Some(&waggle_read(3)));
        f.tick(t + 0.5, Some(&hover), Some(&waggle_read(3)));
        assert!(f.watching());
        f.stand_down(t + 1.0);
        let report = f.report().unwrap();
        assert_eq!(report.pattern, Pattern::Waggle);
        assert_eq!(report.waggle.as_ref().unwrap().runs_seen, 3);
        assert_eq!(f.aborted(), None);
    }

    #[test]
    fn agreeing_readings_too_far_apart_do_not_confirm_each_other() {
        let (mut f, t) = watching();
        let hover = nav(MajorState::Hovering, 1600);
        f.tick(t, Some(&hover), Some(&outcome(Pattern::Circle, 0.9)));
        f.tick(t + 3.0, Some(&hover), Some(&outcome(Pattern::None, 0.9)));
        f.tick(t + 6.5, Some(&hover), Some(&outcome(Pattern::Circle, 0.9)));
        assert!(f.watching(), "6.5 s apart: a count of one again");
        let out = f.tick(t + 7.0, Some(&hover), Some(&outcome(Pattern::Circle, 0.9)));
        assert!(out.contains(&Command::Land));
    }

    #[test]
    fn the_emergency_stop_cuts_the_motors_at_once() {
        let mut f = Follower::new(FollowerConfig::default());
        f.tick(0.0, None, None);
        assert_eq!(f.emergency_stop(0.5), [Command::Emergency]);
        assert_eq!(f.aborted(), Some(Abort::EmergencyStop));
        assert!(
            f.tick(1.0, Some(&nav(MajorState::Hovering, 1000)), None)
                .is_empty(),
            "nothing after a stop"
        );
    }

    #[test]
    fn with_no_dance_to_come_it_lands() {
        let mut f = Follower::new(FollowerConfig {
            settle_time: 0.0,
            ..FollowerConfig::default()
        });
        assert!(f.stand_down(0.0).is_empty(), "on the ground: nothing to do");
        f.tick(0.0, None, None);
        f.tick(0.1, Some(&nav(MajorState::Hovering, 1600)), None);
        f.tick(0.2, Some(&nav(MajorState::Hovering, 1600)), None);
        assert!(f.watching());
        assert_eq!(f.stand_down(0.3), vec![Command::Land]);
        assert_eq!(*f.phase(), FollowerPhase::Landing);
        assert_eq!(f.aborted(), Some(Abort::NoDance));
        assert!(f.report().is_none(), "it read nothing");
    }

    #[test]
    fn low_confidence_does_not_count_and_the_watch_times_out() {
        let config = FollowerConfig {
            watch_timeout: 3.0,
            settle_time: 0.0,
            ..FollowerConfig::default()
        };
        let mut f = Follower::new(config);
        f.tick(0.0, None, None);
        f.tick(0.1, Some(&nav(MajorState::Hovering, 1600)), None);
        f.tick(0.2, Some(&nav(MajorState::Hovering, 1600)), None);
        assert!(f.watching());
        let mut t = 0.3;
        while f.watching() {
            f.tick(
                t,
                Some(&nav(MajorState::Hovering, 1600)),
                Some(&outcome(Pattern::Rectangle, 0.3)),
            );
            t += 0.5;
        }
        let report = f.report().unwrap();
        assert_eq!(report.pattern, Pattern::None);
        assert!((report.confidence - 0.7).abs() < 1e-9, "{report:?}");
        assert_eq!(f.aborted(), Some(Abort::Timeout("watching")));
    }
}
