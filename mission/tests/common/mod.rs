//! The simulator's virtual-time drone (`sim::virtual_drone`), what the
//! mission's tests do with it, and the flight plans they fly.

#![allow(dead_code, clippy::unwrap_used)] // each test crate uses its own subset

use std::time::Duration;

use ardrone::proto::config::ConfigIds;
use ardrone::proto::navdata::Navdata;
use ardrone::proto::session::{Event, SessionConfig};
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

/// Sets the rig's tilt limit (radians) as the daemon does: under multiconfig,
/// which the firmware needs for a user key.
pub fn set_tilt_limit(rig: &mut Rig, radians: f64) {
    let ids = ConfigIds::generate("mrocs", "test", "forager", 1);
    let [.., activated] = rig.session.activate_multiconfig(ids);
    let id = rig
        .session
        .set_config("control:euler_angle_max", &format!("{radians:.6}"));
    rig.run_until(secs(3.0), |r| {
        [activated, id]
            .iter()
            .all(|&id| r.events.contains(&Event::ConfigAcked { id }))
    });
    assert_eq!(
        rig.firmware.config().get("control:euler_angle_max"),
        Some(&ardrone::proto::config::ConfigValue::Float(radians)),
        "the tilt limit was not taken"
    );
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
        swing_emphasis: 1.0,
    }
}
