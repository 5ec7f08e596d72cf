//! The simulator's virtual-time drone (`sim::virtual_drone`), with a
//! dead-reckoning estimate on the side, and the flight plans the tests fly.

#![allow(dead_code, clippy::unwrap_used)] // each test crate uses its own subset

use std::ops::{Deref, DerefMut};

use ardrone::proto::navdata::Navdata;
use ardrone::proto::session::SessionConfig;
use mission::estimate::DeadReckoning;
use mission::forager::Command;
use mission::plan::{FlightPlan, Plane, Shape};
use sim::firmware::FirmwareConfig;
use sim::virtual_drone::VirtualDrone;

/// The simulator's virtual-time drone, with the mission's dead reckoning fed
/// from every navdata packet it takes in.
pub struct Rig {
    pub drone: VirtualDrone,
    pub estimate: DeadReckoning,
}

impl Deref for Rig {
    type Target = VirtualDrone;
    fn deref(&self) -> &VirtualDrone {
        &self.drone
    }
}

impl DerefMut for Rig {
    fn deref_mut(&mut self) -> &mut VirtualDrone {
        &mut self.drone
    }
}

impl Rig {
    pub fn new() -> Self {
        Self {
            drone: VirtualDrone::new(FirmwareConfig::default(), SessionConfig::default(), 3),
            estimate: DeadReckoning::new(),
        }
    }

    /// Advances one step; returns true when a new navdata packet was taken in.
    pub fn step(&mut self) -> bool {
        if !self.drone.step() {
            return false;
        }
        if let Some(demo) = self.drone.latest().and_then(|n| n.options.demo) {
            let t = self.drone.t();
            self.estimate.update(t, &demo);
        }
        true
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
                Command::Emergency => {
                    let now = self.now;
                    self.session.emergency(now);
                }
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
