//! One round's flight, sans-IO: the forager's and the follower's machines, the
//! operator's directives, the round's and the landing's time limits, and when
//! the recogniser is asked. The runner feeds each [`Round::step`] the round's
//! time, fresh navdata, how long each link has been silent and the verdict the
//! recogniser gave, and carries out what the step says (commands, events, the
//! recogniser's switch); so every path through a round is tested here in
//! virtual time.

use ardrone::proto::navdata::Navdata;
use mission::follower::Follower;
use mission::follower::FollowerPhase;
use mission::forager::{Command, Forager, Phase};
use serde::Serialize;
use vision::{Outcome, Pattern};

use super::report::RunState;

/// A round lands after this long, whatever it was doing, seconds.
pub const ROUND_LIMIT: f64 = 240.0;
/// Once a landing is ordered, the drones have this long to report it.
pub const LANDING_LIMIT: f64 = 30.0;
/// A landing (or an emergency stop) that no navdata confirms ends the round once
/// both drones have been silent this long, seconds.
pub const SILENT_LANDING_LIMIT: f64 = 5.0;

/// What the operator wants of a running mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Directive {
    Fly,
    /// Land both drones and end the mission.
    Land,
    /// The daemon is stopping: land, finish the report, end.
    Shutdown,
    /// Cut the motors.
    Emergency,
}

/// How a mission ends when `directive` stops it.
pub fn ended_by(directive: Directive) -> RunState {
    match directive {
        Directive::Fly => RunState::Complete,
        Directive::Land => RunState::Landed,
        Directive::Shutdown => RunState::Interrupted,
        Directive::Emergency => RunState::Emergency,
    }
}

/// What a round puts in `events.jsonl` (the runner adds the time).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum RoundEvent {
    /// The operator cut the motors.
    Emergency,
    /// The operator (`land`) or the daemon's shutdown (`shutdown`) landed both.
    LandAll { why: &'static str },
    /// [`ROUND_LIMIT`] passed.
    RoundTimeout,
    /// A verdict of the recogniser while the follower watched.
    Verdict {
        pattern: Pattern,
        confidence: f64,
        reason: Option<&'static str>,
        frames: u64,
    },
}

/// What the runner senses before a step.
#[derive(Debug, Clone)]
pub struct Sensed<'a> {
    /// Seconds since the round began.
    pub t: f64,
    pub directive: Directive,
    /// Navdata that arrived since the last step.
    pub forager: Option<&'a Navdata>,
    pub follower: Option<&'a Navdata>,
    /// Seconds since each drone (forager, follower) last sent navdata.
    pub silence: [f64; 2],
    /// What the recogniser concluded since the last step, if it was watching.
    pub verdict: Option<Outcome>,
}

/// How a round ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// Both machines are down; the mission ends in this state if the operator
    /// ended it.
    Landed(Option<RunState>),
    /// Told to land, the drones did not report it within [`LANDING_LIMIT`].
    LandingLimit(RunState),
    /// Told to land, neither drone has said anything for [`SILENT_LANDING_LIMIT`].
    Silent(RunState),
}

/// What the runner must do after a step.
#[derive(Debug, Default)]
pub struct Step {
    pub forager: Vec<Command>,
    pub follower: Vec<Command>,
    /// Feed the recogniser (the follower watches).
    pub watch: bool,
    /// Ask the recogniser for a verdict now.
    pub ask: bool,
    pub events: Vec<RoundEvent>,
    pub end: Option<Ending>,
}

/// One round in flight.
#[derive(Debug)]
pub struct Round {
    forager: Forager,
    follower: Follower,
    /// Seconds between verdicts while the follower watches.
    interval: f64,
    next_verdict: f64,
    /// The last verdict while the follower watched: what it concluded on (or
    /// gave up after).
    verdict: Option<Outcome>,
    /// When a landing was ordered, round time.
    landing_since: Option<f64>,
    /// The motors were cut: the machines get no more ticks.
    stopped: bool,
    ended: Option<RunState>,
}

impl Round {
    pub fn new(forager: Forager, follower: Follower, interval: f64) -> Self {
        Self {
            forager,
            follower,
            interval,
            next_verdict: 0.0,
            verdict: None,
            landing_since: None,
            stopped: false,
            ended: None,
        }
    }

    pub fn forager(&self) -> &Forager {
        &self.forager
    }

    pub fn follower(&self) -> &Follower {
        &self.follower
    }

    pub fn verdict(&self) -> Option<&Outcome> {
        self.verdict.as_ref()
    }

    /// The machines and the last verdict, once the round is over.
    pub fn into_parts(self) -> (Forager, Follower, Option<Outcome>) {
        (self.forager, self.follower, self.verdict)
    }

    fn landed(&self) -> bool {
        *self.forager.phase() == Phase::Landed && *self.follower.phase() == FollowerPhase::Landed
    }

    /// Advances the round to `sensed.t`.
    pub fn step(&mut self, sensed: Sensed<'_>) -> Step {
        let t = sensed.t;
        let mut step = Step::default();
        // The operator first: a landing or an emergency overrides the plan.
        self.obey(sensed.directive, t, &mut step);
        if let Some(since) = self.landing_since {
            let ended = self.ended.unwrap_or(RunState::Failed);
            if t - since > LANDING_LIMIT {
                step.end = Some(Ending::LandingLimit(ended));
                return step;
            }
        }
        // Told to land, and neither drone has said anything for a while: no
        // point waiting out the limit for news that cannot come (the drivers
        // keep repeating the landing should a link come back).
        if (self.landing_since.is_some() || self.stopped)
            && sensed.silence.iter().all(|&s| s > SILENT_LANDING_LIMIT)
        {
            step.end = Some(Ending::Silent(self.ended.unwrap_or(RunState::Failed)));
            return step;
        }
        if !self.stopped {
            step.forager.extend(self.forager.tick(t, sensed.forager));
            if *self.forager.phase() == Phase::Landed && self.forager.aborted().is_some() {
                step.follower.extend(self.follower.stand_down(t));
            }
            let watching = self.follower.watching();
            step.watch = watching;
            if watching && t >= self.next_verdict {
                self.next_verdict = t + self.interval;
                step.ask = true;
            }
            let verdict = sensed.verdict.filter(|_| watching);
            step.follower
                .extend(self.follower.tick(t, sensed.follower, verdict.as_ref()));
            if let Some(o) = verdict {
                step.events.push(RoundEvent::Verdict {
                    pattern: o.pattern,
                    confidence: o.confidence,
                    reason: o.reason,
                    frames: o.frames,
                });
                self.verdict = Some(o);
            }
        }
        if self.landed() {
            step.end = Some(Ending::Landed(self.ended));
        }
        step
    }

    /// Acts on `directive` once (and on the round's time limit).
    fn obey(&mut self, directive: Directive, t: f64, step: &mut Step) {
        let (forager, follower) = match directive {
            Directive::Emergency if !self.stopped => {
                self.stopped = true;
                self.ended = Some(RunState::Emergency);
                step.events.push(RoundEvent::Emergency);
                (
                    self.forager.emergency_stop(t),
                    self.follower.emergency_stop(t),
                )
            }
            Directive::Land | Directive::Shutdown if self.landing_since.is_none() => {
                self.landing_since = Some(t);
                self.ended = Some(ended_by(directive));
                let why = if directive == Directive::Land {
                    "land"
                } else {
                    "shutdown"
                };
                step.events.push(RoundEvent::LandAll { why });
                (self.forager.land_now(t), self.follower.land_now(t))
            }
            _ if t > ROUND_LIMIT && self.landing_since.is_none() => {
                self.landing_since = Some(t);
                step.events.push(RoundEvent::RoundTimeout);
                (self.forager.land_now(t), self.follower.land_now(t))
            }
            _ => return,
        };
        step.forager.extend(forager);
        step.follower.extend(follower);
    }
}

#[cfg(test)]
mod tests;
