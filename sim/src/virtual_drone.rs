//! The real client [`Session`] flying the simulated firmware and dynamics in
//! virtual time, joined without sockets: a flight of minutes runs in
//! milliseconds and does not depend on the machine's load. The one rig for the
//! firmware's tests and the mission's flight tests, with the mission's dead
//! reckoning riding along.

use std::time::{Duration, Instant};

use ardrone::proto::navdata::{MajorState, Navdata};
use ardrone::proto::session::{Event, Port, Session, SessionConfig};

use mission::estimate::DeadReckoning;

use crate::dynamics::{Body, Weather};
use crate::firmware::{Firmware, FirmwareConfig};
use crate::rng::Rng;

/// One step of virtual time.
pub const STEP: Duration = Duration::from_millis(5);

#[derive(Debug)]
pub struct VirtualDrone {
    t0: Instant,
    pub now: Instant,
    pub session: Session,
    pub firmware: Firmware,
    pub body: Body,
    /// Every event the session raised, in order.
    pub events: Vec<Event>,
    /// Drop everything the client sends while set.
    pub mute_client: bool,
    /// Drop everything in both directions while set (a cut link).
    pub cut: bool,
    /// The wind the drone flies in (calm unless a test sets it).
    pub weather: Weather,
    gusts: Rng,
    last_sequence: u32,
    /// The mission's dead reckoning, fed from every navdata packet the client
    /// takes in: where a ground station would believe the drone is.
    pub estimate: DeadReckoning,
}

impl Default for VirtualDrone {
    fn default() -> Self {
        Self::new(FirmwareConfig::default(), SessionConfig::default(), 1)
    }
}

impl VirtualDrone {
    /// A drone on the ground, its client not yet connected; `seed` for the
    /// firmware's sensor noise and the gusts.
    pub fn new(firmware: FirmwareConfig, session: SessionConfig, seed: u64) -> Self {
        let now = Instant::now();
        Self {
            t0: now,
            now,
            session: Session::new(session, now),
            firmware: Firmware::new(firmware, now, seed),
            body: Body::default(),
            events: Vec::new(),
            mute_client: false,
            cut: false,
            weather: Weather::calm(),
            gusts: Rng::new(seed ^ 0xA1),
            last_sequence: 0,
            estimate: DeadReckoning::new(),
        }
    }

    /// Seconds of virtual time since it was made.
    pub fn t(&self) -> f64 {
        self.now.duration_since(self.t0).as_secs_f64()
    }

    /// Advances one [`STEP`]; true when the client took in a new navdata packet.
    pub fn step(&mut self) -> bool {
        self.now += STEP;
        let now = self.now;
        while let Some(tx) = self.session.poll_transmit(now) {
            if self.cut || self.mute_client {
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
        while let Some(e) = self.session.poll_event() {
            self.events.push(e);
        }
        let t = self.t();
        match self.session.latest() {
            Some(nav) if nav.sequence != self.last_sequence => {
                self.last_sequence = nav.sequence;
                if let Some(demo) = &nav.options.demo {
                    self.estimate.update(t, demo);
                }
                true
            }
            _ => false,
        }
    }

    pub fn run(&mut self, d: Duration) {
        let end = self.now + d;
        while self.now < end {
            self.step();
        }
    }

    /// Steps until `cond` holds; panics, showing where the drone is, if it does
    /// not within `limit`.
    pub fn run_until(&mut self, limit: Duration, mut cond: impl FnMut(&mut Self) -> bool) {
        let end = self.now + limit;
        while !cond(self) {
            assert!(
                self.now < end,
                "not reached in {limit:?}: phase {:?}, body {:?}",
                self.firmware.phase(),
                self.body
            );
            self.step();
        }
    }

    /// The newest navdata the client holds.
    pub fn latest(&self) -> Option<&Navdata> {
        self.session.latest()
    }

    /// The flight state the client last heard of.
    pub fn major(&self) -> Option<MajorState> {
        self.latest()
            .and_then(|n| n.control_state())
            .map(|c| c.major)
    }
}
