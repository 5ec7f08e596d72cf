//! A virtual-time rig: the real client `Session`, the simulator's firmware and
//! dynamics, joined without sockets, with a dead-reckoning estimate on the side.

#![allow(dead_code, clippy::unwrap_used)] // each test crate uses its own subset

use std::time::{Duration, Instant};

use ardrone::proto::navdata::{MajorState, Navdata};
use ardrone::proto::session::{Port, Session, SessionConfig};
use mission::estimate::DeadReckoning;
use mission::forager::Command;
use mission::plan::{FlightPlan, Plane, Shape};
use sim::dynamics::{Body, Weather};
use sim::firmware::{Firmware, FirmwareConfig};
use sim::rng::Rng;

const STEP: Duration = Duration::from_millis(5);

pub struct Rig {
    t0: Instant,
    pub now: Instant,
    pub session: Session,
    pub firmware: Firmware,
    pub body: Body,
    pub estimate: DeadReckoning,
    last_seq: u32,
    /// Drop everything in both directions while set (a cut link).
    pub cut: bool,
    /// The wind the drone flies in (calm unless a test sets it).
    pub weather: Weather,
    gusts: Rng,
}

impl Rig {
    pub fn new() -> Self {
        let now = Instant::now();
        Self {
            t0: now,
            now,
            session: Session::new(SessionConfig::default(), now),
            firmware: Firmware::new(FirmwareConfig::default(), now, 3),
            body: Body::default(),
            estimate: DeadReckoning::new(),
            last_seq: 0,
            cut: false,
            weather: Weather::calm(),
            gusts: Rng::new(17),
        }
    }

    pub fn t(&self) -> f64 {
        self.now.duration_since(self.t0).as_secs_f64()
    }

    /// Advances 5 ms; returns true when a new navdata packet was taken in.
    pub fn step(&mut self) -> bool {
        self.now += STEP;
        let now = self.now;
        while let Some(tx) = self.session.poll_transmit(now) {
            if self.cut {
                continue;
            }
            match tx.port {
                Port::Navdata => self.firmware.wake_up(now),
                Port::At => self.firmware.handle_at(now, &tx.payload, &self.body),
            }
        }
        let wind = self.weather.step(STEP.as_secs_f64(), &mut self.gusts);
        self.firmware
            .update_in(now, STEP.as_secs_f64(), &mut self.body, wind);
        while let Some(packet) = self.firmware.poll_navdata(now, &self.body) {
            if !self.cut {
                let _ = self.session.handle_navdata(now, &packet);
            }
        }
        if self.session.poll_timeout().is_some_and(|t| t <= now) {
            self.session.handle_timeout(now);
        }
        while self.session.poll_event().is_some() {}
        let Some(nav) = self.session.latest() else {
            return false;
        };
        if nav.sequence == self.last_seq {
            return false;
        }
        self.last_seq = nav.sequence;
        if let Some(demo) = nav.options.demo {
            let t = self.t();
            self.estimate.update(t, &demo);
        }
        true
    }

    pub fn major(&self) -> Option<MajorState> {
        self.session
            .latest()
            .and_then(|n| n.control_state())
            .map(|c| c.major)
    }

    pub fn run_until(&mut self, limit: f64, mut cond: impl FnMut(&mut Self) -> bool) {
        let end = self.t() + limit;
        while !cond(self) {
            assert!(self.t() < end, "timed out; body {:?}", self.body);
            self.step();
        }
    }

    /// Hands a mission machine's commands to the session, as the daemon does.
    pub fn apply(&mut self, commands: impl IntoIterator<Item = Command>) {
        for command in commands {
            match command {
                Command::Takeoff => self.session.takeoff(),
                Command::Land => self.session.land(),
                Command::Hover => self.session.hover(),
                Command::Move(p) => self.session.set_pcmd(p),
                Command::Emergency => self.session.emergency(self.now),
            }
        }
    }

    /// The newest navdata if it arrived in the last step.
    pub fn fresh(&mut self) -> Option<Navdata> {
        if self.step() {
            self.session.latest().cloned()
        } else {
            None
        }
    }
}

/// One lap of `shape` at 1.9 m and 0.4 m/s, pausing 1 s at each vertex, in the
/// vertical plane facing a follower to the south.
pub fn facing_follower(shape: Shape) -> FlightPlan {
    FlightPlan {
        shape,
        centre: [0.0, 0.0],
        altitude: 1.9,
        speed: 0.4,
        laps: 1,
        vertex_hover: 1.0,
        plane: Plane::Vertical {
            facing_yaw_deg: 180.0,
        },
    }
}
