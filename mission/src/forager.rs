//! The forager: take off, fly to the pattern's start, dance the plan, and land, all
//! under the safety policy and with a timeout on every step. Sans-IO: `tick` takes
//! the time and the newest navdata, and returns the commands to send.

use ardrone::proto::at::Pcmd;
use ardrone::proto::navdata::{MajorState, Navdata};

use crate::control::{Gains, Steering};
use crate::estimate::{Observation, Observer};
use crate::plan::{FlightPlan, PlanError, SetPoint, Trajectory};
use crate::safety::{Reason, SafetyPolicy, Verdict};

/// What a mission asks of its drone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    Takeoff,
    Land,
    /// Hold position (the firmware's hover).
    Hover,
    Move(Pcmd),
    /// Cut the motors.
    Emergency,
}

/// Where the forager is in its mission.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    Start,
    TakingOff,
    /// Flying to the pattern's first vertex and settling there.
    Positioning,
    Dancing {
        round: u32,
    },
    /// Flying back to the start before landing (low battery).
    Returning,
    Landing,
    Landed,
}

/// Why a mission ended early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Abort {
    Safety(Reason),
    Timeout(&'static str),
    /// The operator's emergency stop.
    EmergencyStop,
    /// The operator (or a daemon shutting down) asked for a landing.
    Operator,
    /// The drone reported its motors cut without this mission asking.
    DroneEmergency,
    /// The follower's: the forager's dance ended early, there is nothing to watch.
    NoDance,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ForagerConfig {
    pub plan: FlightPlan,
    pub rounds: u32,
    pub safety: SafetyPolicy,
    pub gains: Gains,
    /// Seconds each step may take before the mission gives up and lands.
    pub takeoff_timeout: f64,
    pub positioning_timeout: f64,
    /// Slack on top of the plan's own duration.
    pub dance_slack: f64,
    /// After the plan's time, the longest it holds the last point to get there.
    pub closing_time: f64,
    pub landing_timeout: f64,
    /// Within this distance of a set-point for `settle_time`, the drone is there.
    pub settle_distance: f64,
    pub settle_time: f64,
    /// Take the heading from the magnetometer (navdata option `magneto`) rather
    /// than the gyro-integrated psi; it needs `general:navdata_options` to ask for it.
    pub magnetometer: bool,
}

impl ForagerConfig {
    pub fn new(plan: FlightPlan) -> Self {
        Self {
            plan,
            rounds: 1,
            safety: SafetyPolicy::default(),
            gains: Gains::default(),
            takeoff_timeout: 10.0,
            positioning_timeout: 25.0,
            dance_slack: 20.0,
            closing_time: 5.0,
            landing_timeout: 20.0,
            settle_distance: 0.15,
            settle_time: 1.0,
            magnetometer: false,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Forager {
    config: ForagerConfig,
    trajectory: Trajectory,
    steering: Steering,
    seen: Observer,
    phase: Phase,
    phase_since: f64,
    /// Dance time already flown (it stops while the drone holds for safety).
    danced: f64,
    finish_then_land: bool,
    abort: Option<Abort>,
}

impl Forager {
    pub fn new(config: ForagerConfig) -> Result<Self, PlanError> {
        config.plan.validate()?;
        let trajectory = config.plan.trajectory();
        Ok(Self {
            steering: Steering::new(config.gains, config.settle_distance, config.settle_time),
            config,
            trajectory,
            seen: Observer::new(),
            phase: Phase::Start,
            phase_since: 0.0,
            danced: 0.0,
            finish_then_land: false,
            abort: None,
        })
    }

    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    pub fn aborted(&self) -> Option<Abort> {
        self.abort
    }

    /// The operator's emergency stop: cut the motors, end the mission.
    pub fn emergency_stop(&mut self, now: f64) -> Vec<Command> {
        self.abort = Some(Abort::EmergencyStop);
        self.enter(Phase::Landed, now);
        vec![Command::Emergency]
    }

    /// The operator's landing: end the mission now, on the ground. A drone that has
    /// not taken off yet never will.
    pub fn land_now(&mut self, now: f64) -> Vec<Command> {
        let mut out = Vec::new();
        if self.phase == Phase::Start {
            self.abort = Some(Abort::Operator);
            self.enter(Phase::Landed, now);
        } else {
            self.land(now, Abort::Operator, &mut out);
        }
        out
    }

    /// The estimated position, metres in the frame of the take-off point.
    pub fn position(&self) -> [f64; 3] {
        self.seen.estimate.pose().position
    }

    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    fn enter(&mut self, phase: Phase, now: f64) {
        self.phase = phase;
        self.phase_since = now;
        self.steering.retarget();
    }

    fn land(&mut self, now: f64, why: Abort, out: &mut Vec<Command>) {
        if !matches!(self.phase, Phase::Landing | Phase::Landed) {
            self.abort.get_or_insert(why);
            self.enter(Phase::Landing, now);
            out.push(Command::Land);
        }
    }

    /// Advances to `now` (seconds); `navdata` is a packet that arrived since the
    /// last tick, if any.
    pub fn tick(&mut self, now: f64, navdata: Option<&Navdata>) -> Vec<Command> {
        let mut out = Vec::new();
        let Observation { dt, silence } = self.seen.observe(now, navdata, self.config.magnetometer);
        if self.seen.emergency && !matches!(self.phase, Phase::Start | Phase::Landed) {
            // Motors cut: it is on the ground (or falling); nothing to command.
            self.abort.get_or_insert(Abort::DroneEmergency);
            self.enter(Phase::Landed, now);
            return out;
        }
        let airborne = matches!(
            self.phase,
            Phase::Positioning | Phase::Dancing { .. } | Phase::Returning
        );
        let mut hold = false;
        if airborne || self.phase == Phase::TakingOff {
            match self.config.safety.assess(
                self.seen.estimate.pose().position,
                self.seen.battery,
                silence,
            ) {
                Verdict::LandNow(reason) => self.land(now, Abort::Safety(reason), &mut out),
                Verdict::Hover(_) => hold = true,
                Verdict::ReturnAndLand(reason) if airborne && self.phase != Phase::Returning => {
                    self.abort.get_or_insert(Abort::Safety(reason));
                    self.enter(Phase::Returning, now);
                }
                Verdict::FinishThenLand(_) => self.finish_then_land = true,
                _ => {}
            }
        }
        if hold {
            // Blind: hold still, and let no step's clock run.
            self.phase_since += dt;
            out.push(Command::Hover);
            return out;
        }
        let in_phase = now - self.phase_since;
        match self.phase.clone() {
            Phase::Start => {
                self.enter(Phase::TakingOff, now);
                out.push(Command::Takeoff);
            }
            Phase::TakingOff => {
                if matches!(
                    self.seen.major,
                    Some(MajorState::Hovering | MajorState::Flying)
                ) {
                    self.seen.estimate.reset([0.0, 0.0], 0.0);
                    self.steering.reset();
                    self.enter(Phase::Positioning, now);
                } else if in_phase > self.config.takeoff_timeout {
                    self.land(now, Abort::Timeout("take-off"), &mut out);
                }
            }
            Phase::Positioning => {
                let start = SetPoint {
                    position: self.trajectory.start(),
                    velocity: [0.0; 3],
                    acceleration: [0.0; 3],
                };
                if self.steer(now, &start, navdata.is_some(), &mut out) {
                    self.danced = 0.0;
                    self.enter(Phase::Dancing { round: 1 }, now);
                } else if in_phase > self.config.positioning_timeout {
                    self.land(now, Abort::Timeout("positioning"), &mut out);
                }
            }
            Phase::Dancing { round } => {
                self.danced += dt;
                let target = self
                    .trajectory
                    .led(self.danced, self.config.gains.acceleration_lead);
                let there = self.steer(now, &target, navdata.is_some(), &mut out);
                // The plan's clock runs ahead of a drone that lags its set-point
                // (wind, a late control loop): it holds the figure's last point
                // until it is there, or a figure left open is no message.
                let over = self.danced - self.trajectory.duration();
                if over >= 0.0 && (there || over > self.config.closing_time) {
                    if round < self.config.rounds && !self.finish_then_land {
                        self.danced = 0.0;
                        self.enter(Phase::Dancing { round: round + 1 }, now);
                    } else {
                        self.enter(Phase::Landing, now);
                        out.push(Command::Land);
                    }
                } else if in_phase > self.trajectory.duration() + self.config.dance_slack {
                    self.land(now, Abort::Timeout("dance"), &mut out);
                }
            }
            Phase::Returning => {
                let start = SetPoint {
                    position: self.trajectory.start(),
                    velocity: [0.0; 3],
                    acceleration: [0.0; 3],
                };
                if self.steer(now, &start, navdata.is_some(), &mut out)
                    || in_phase > self.config.positioning_timeout
                {
                    self.enter(Phase::Landing, now);
                    out.push(Command::Land);
                }
            }
            Phase::Landing => {
                if self.seen.landed(in_phase) {
                    self.enter(Phase::Landed, now);
                } else if in_phase > self.config.landing_timeout {
                    // Say it again: the latch is on, but a lost datagram costs nothing.
                    self.abort.get_or_insert(Abort::Timeout("landing"));
                    self.phase_since = now;
                    out.push(Command::Land);
                }
            }
            Phase::Landed => {}
        }
        out
    }

    /// Steers towards `target` on fresh navdata; returns whether the drone has
    /// settled there.
    fn steer(&mut self, now: f64, target: &SetPoint, fresh: bool, out: &mut Vec<Command>) -> bool {
        let (command, settled) =
            self.steering
                .steer(now, &self.seen.estimate.pose(), target, 0.0, fresh);
        out.extend(command.map(Command::Move));
        settled
    }
}
