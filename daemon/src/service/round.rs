//! One round's flight, sans-IO: the foragers' and the followers' machines, the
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
    /// A verdict of a follower's recogniser while it watched (the follower
    /// by its place in the round, from 0).
    Verdict {
        follower: usize,
        pattern: Pattern,
        confidence: f64,
        reason: Option<&'static str>,
        frames: u64,
    },
}

/// What the runner senses before a step. The drones are in the round's order:
/// its foragers, then its followers.
#[derive(Debug, Clone)]
pub struct Sensed<'a> {
    /// Seconds since the round began.
    pub t: f64,
    pub directive: Directive,
    /// Navdata that arrived since the last step, per forager...
    pub foragers: Vec<Option<&'a Navdata>>,
    /// ...and per follower.
    pub followers: Vec<Option<&'a Navdata>>,
    /// Seconds since each drone last sent navdata.
    pub silence: Vec<f64>,
    /// What each follower's recogniser concluded since the last step, if it
    /// was watching.
    pub verdicts: Vec<Option<Outcome>>,
}

/// How a round ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// Every machine is down; the mission ends in this state if the operator
    /// ended it.
    Landed(Option<RunState>),
    /// Told to land, the drones did not report it within [`LANDING_LIMIT`].
    LandingLimit(RunState),
    /// Told to land, no drone has said anything for [`SILENT_LANDING_LIMIT`].
    Silent(RunState),
}

/// What the runner must do after a step, per drone in the round's order.
#[derive(Debug, Default)]
pub struct Step {
    pub foragers: Vec<Vec<Command>>,
    pub followers: Vec<Vec<Command>>,
    /// Feed each follower's recogniser (it watches).
    pub watch: Vec<bool>,
    /// Ask each follower's recogniser for a verdict now.
    pub ask: Vec<bool>,
    pub events: Vec<RoundEvent>,
    pub end: Option<Ending>,
}

/// A follower's machine and its recogniser's course.
#[derive(Debug)]
struct Watcher {
    follower: Follower,
    next_verdict: f64,
    /// The last verdict while it watched (what it gave up after, if it did).
    verdict: Option<Outcome>,
}

impl Watcher {
    /// The verdict its follower concluded on, else its last while it watched.
    fn verdict(&self) -> Option<&Outcome> {
        self.follower.concluded_on().or(self.verdict.as_ref())
    }
}

/// One round in flight: one forager or more dancing, one follower or more
/// watching, each deciding on its own video.
#[derive(Debug)]
pub struct Round {
    foragers: Vec<Forager>,
    watchers: Vec<Watcher>,
    /// Seconds between verdicts while a follower watches.
    interval: f64,
    /// When a landing was ordered, round time.
    landing_since: Option<f64>,
    /// The motors were cut: the machines get no more ticks.
    stopped: bool,
    ended: Option<RunState>,
}

impl Round {
    pub fn new(foragers: Vec<Forager>, followers: Vec<Follower>, interval: f64) -> Self {
        Self {
            foragers,
            watchers: followers
                .into_iter()
                .map(|follower| Watcher {
                    follower,
                    next_verdict: 0.0,
                    verdict: None,
                })
                .collect(),
            interval,
            landing_since: None,
            stopped: false,
            ended: None,
        }
    }

    pub fn foragers(&self) -> &[Forager] {
        &self.foragers
    }

    pub fn followers(&self) -> impl ExactSizeIterator<Item = &Follower> {
        self.watchers.iter().map(|w| &w.follower)
    }

    /// Follower `i`'s verdict: the one it concluded on, else its last while it
    /// watched.
    pub fn verdict(&self, i: usize) -> Option<&Outcome> {
        self.watchers.get(i)?.verdict()
    }

    /// The machines and each follower's verdict (as [`Round::verdict`]), once
    /// the round is over.
    pub fn into_parts(self) -> (Vec<Forager>, Vec<(Follower, Option<Outcome>)>) {
        let watchers = self
            .watchers
            .into_iter()
            .map(|w| {
                let verdict = w.verdict().cloned();
                (w.follower, verdict)
            })
            .collect();
        (self.foragers, watchers)
    }

    fn landed(&self) -> bool {
        self.foragers.iter().all(|f| *f.phase() == Phase::Landed)
            && self
                .followers()
                .all(|f| *f.phase() == FollowerPhase::Landed)
    }

    /// Advances the round to `sensed.t`.
    pub fn step(&mut self, sensed: Sensed<'_>) -> Step {
        let t = sensed.t;
        let mut step = Step {
            foragers: vec![Vec::new(); self.foragers.len()],
            followers: vec![Vec::new(); self.watchers.len()],
            watch: vec![false; self.watchers.len()],
            ask: vec![false; self.watchers.len()],
            ..Step::default()
        };
        // The operator first: a landing or an emergency overrides the plan.
        self.obey(sensed.directive, t, &mut step);
        if let Some(since) = self.landing_since {
            let ended = self.ended.unwrap_or(RunState::Failed);
            if t - since > LANDING_LIMIT {
                step.end = Some(Ending::LandingLimit(ended));
                return step;
            }
        }
        // Told to land, and no drone has said anything for a while: no point
        // waiting out the limit for news that cannot come (the drivers keep
        // repeating the landing should a link come back).
        if (self.landing_since.is_some() || self.stopped)
            && sensed.silence.iter().all(|&s| s > SILENT_LANDING_LIMIT)
        {
            step.end = Some(Ending::Silent(self.ended.unwrap_or(RunState::Failed)));
            return step;
        }
        if !self.stopped {
            for ((forager, nav), out) in self
                .foragers
                .iter_mut()
                .zip(&sensed.foragers)
                .zip(&mut step.foragers)
            {
                out.extend(forager.tick(t, *nav));
            }
            // The followers wait for a dance while one may still come: once
            // every forager is down and one gave up, there is none to see.
            let no_dance = self.foragers.iter().all(|f| *f.phase() == Phase::Landed)
                && self.foragers.iter().any(|f| f.aborted().is_some());
            let mut verdicts = sensed.verdicts;
            verdicts.resize(self.watchers.len(), None);
            for (i, (watcher, verdict)) in self.watchers.iter_mut().zip(verdicts).enumerate() {
                if no_dance {
                    step.followers[i].extend(watcher.follower.stand_down(t));
                }
                let watching = watcher.follower.watching();
                step.watch[i] = watching;
                if watching && t >= watcher.next_verdict {
                    watcher.next_verdict = t + self.interval;
                    step.ask[i] = true;
                }
                let verdict = verdict.filter(|_| watching);
                let nav = sensed.followers.get(i).copied().flatten();
                step.followers[i].extend(watcher.follower.tick(t, nav, verdict.as_ref()));
                if let Some(o) = verdict {
                    step.events.push(RoundEvent::Verdict {
                        follower: i,
                        pattern: o.pattern,
                        confidence: o.confidence,
                        reason: o.reason,
                        frames: o.frames,
                    });
                    watcher.verdict = Some(o);
                }
            }
        }
        if self.landed() {
            step.end = Some(Ending::Landed(self.ended));
        }
        step
    }

    /// Acts on `directive` once (and on the round's time limit).
    fn obey(&mut self, directive: Directive, t: f64, step: &mut Step) {
        type Order = fn(&mut Forager, f64) -> Vec<Command>;
        type Told = fn(&mut Follower, f64) -> Vec<Command>;
        let (forager, follower): (Order, Told) = match directive {
            Directive::Emergency if !self.stopped => {
                self.stopped = true;
                self.ended = Some(RunState::Emergency);
                step.events.push(RoundEvent::Emergency);
                (Forager::emergency_stop, Follower::emergency_stop)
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
                (Forager::land_now, Follower::land_now)
            }
            _ if t > ROUND_LIMIT && self.landing_since.is_none() => {
                self.landing_since = Some(t);
                step.events.push(RoundEvent::RoundTimeout);
                (Forager::land_now, Follower::land_now)
            }
            _ => return,
        };
        for (f, out) in self.foragers.iter_mut().zip(&mut step.foragers) {
            out.extend(forager(f, t));
        }
        for (w, out) in self.watchers.iter_mut().zip(&mut step.followers) {
            out.extend(follower(&mut w.follower, t));
        }
    }
}

#[cfg(test)]
mod tests;
