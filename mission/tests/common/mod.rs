//! The simulator's virtual-time drone (`sim::virtual_drone`), what the
//! mission's tests do with it, and the flight plans they fly.

#![allow(dead_code, clippy::unwrap_used)] // each test crate uses its own subset

use std::time::Duration;

use ardrone::proto::navdata::Navdata;
use ardrone::proto::session::SessionConfig;
use mission::forager::Command;
use mission::plan::{FlightPlan, Plane, Shape};
use sim::firmware::FirmwareConfig;
use sim::virtual_drone::VirtualDrone;

/// The simulator's virtual-time drone (its dead reckoning included).
pub type Rig = VirtualDrone;

/// A landed drone, its client not yet connected.
pub fn rig() -> Rig {
    VirtualDrone::new(FirmwareConfig::default(), SessionConfig::default(), 3)
}

/// What the mission's tests do with the rig beyond what it does itself.
pub trait Crew {
    /// Hands a mission machine's commands to the session, as the daemon does.
    fn apply(&mut self, commands: impl IntoIterator<Item = Command>);
    /// Steps once; the newest navdata if it arrived in that step.
    fn fresh(&mut self) -> Option<Navdata>;
}

impl Crew for Rig {
    fn apply(&mut self, commands: impl IntoIterator<Item = Command>) {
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

    fn fresh(&mut self) -> Option<Navdata> {
        if self.step() {
            self.session.latest().cloned()
        } else {
            None
        }
    }
}

/// Seconds, as `run_until` takes them.
pub fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s)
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
