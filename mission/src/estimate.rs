//! State estimation by dead reckoning from navdata: body velocities rotated by the
//! heading and integrated, altitude straight from the demo block, all relative to
//! where the drone was when the estimate was reset (at take-off).

use ardrone::proto::navdata::{Demo, DroneState, MajorState, Navdata};

/// The estimated pose in the mission frame (x north of the reset point, y east,
/// z up), heading clockwise from the heading at reset.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub position: [f64; 3],
    /// World-frame velocity, m/s.
    pub velocity: [f64; 3],
    pub yaw: f64,
}

#[derive(Debug, Clone, Default)]
pub struct DeadReckoning {
    pose: Pose,
    /// The navdata heading minus the frame's, fixed by the first packet after reset.
    yaw_offset: Option<f64>,
    initial_yaw: f64,
    last: Option<f64>,
}

impl DeadReckoning {
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts again at `origin` (x, y) facing along the mission frame's north: the
    /// next demo packet's heading becomes yaw 0 plus `yaw` (radians).
    pub fn reset(&mut self, origin: [f64; 2], yaw: f64) {
        self.pose = Pose {
            position: [origin[0], origin[1], 0.0],
            velocity: [0.0; 3],
            yaw,
        };
        self.yaw_offset = None;
        self.initial_yaw = yaw;
        self.last = None;
    }

    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// One demo packet received at `t` seconds.
    pub fn update(&mut self, t: f64, demo: &Demo) {
        self.update_with_heading(t, demo, None);
    }

    /// A navdata packet: the demo block, and, with `magnetometer` set and the
    /// magneto option present, its fused heading instead of the gyro-integrated psi
    /// (which drifts over a long mission).
    pub fn update_navdata(&mut self, t: f64, nav: &Navdata, magnetometer: bool) {
        let Some(demo) = nav.options.demo else { return };
        let heading = nav
            .options
            .magneto
            .filter(|_| magnetometer)
            .map(|m| f64::from(m.heading_fusion_unwrapped).to_radians());
        self.update_with_heading(t, &demo, heading);
    }

    fn update_with_heading(&mut self, t: f64, demo: &Demo, heading: Option<f64>) {
        let psi = heading.unwrap_or_else(|| f64::from(demo.psi / 1000.0).to_radians());
        let offset = *self.yaw_offset.get_or_insert(psi - self.initial_yaw);
        let yaw = wrap(psi - offset);
        // Body velocities (forward, right) in mm/s, rotated into the frame.
        let (vf, vr) = (f64::from(demo.vx) / 1000.0, f64::from(demo.vy) / 1000.0);
        let (s, c) = yaw.sin_cos();
        let v = [
            c * vf - s * vr,
            s * vf + c * vr,
            f64::from(demo.vz) / 1000.0,
        ];
        if let Some(last) = self.last {
            let dt = (t - last).clamp(0.0, 0.5);
            // Trapezoidal integration between packets.
            for ((p, old), new) in self
                .pose
                .position
                .iter_mut()
                .zip(self.pose.velocity)
                .zip(v)
                .take(2)
            {
                *p += 0.5 * (old + new) * dt;
            }
        }
        self.pose.position[2] = f64::from(demo.altitude) / 1000.0;
        self.pose.velocity = v;
        self.pose.yaw = yaw;
        self.last = Some(t);
    }
}

/// An angle in (−π, π].
pub fn wrap(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    } else if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    }
    a
}

/// What a mission machine learns from each tick's navdata: the pose, the battery,
/// the firmware's flight state, and how long the link has been silent.
#[derive(Debug, Clone)]
pub struct Observer {
    pub estimate: DeadReckoning,
    /// Percent, from the demo block; full until the first packet says otherwise.
    pub battery: u32,
    pub major: Option<MajorState>,
    /// The drone reports its motors cut (by anyone, or by its own firmware).
    pub emergency: bool,
    /// Some packet since this observer started showed the drone off the ground.
    left_ground: bool,
    last_tick: Option<f64>,
    last_navdata: Option<f64>,
}

/// The timing a tick needs from [`Observer::observe`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Seconds since the previous tick (0 on the first).
    pub dt: f64,
    /// Seconds since the last navdata (0 before the first).
    pub silence: f64,
}

impl Default for Observer {
    fn default() -> Self {
        Self {
            estimate: DeadReckoning::new(),
            battery: 100,
            major: None,
            emergency: false,
            left_ground: false,
            last_tick: None,
            last_navdata: None,
        }
    }
}

/// After a landing is asked for, a drone never seen off the ground is believed
/// landed only once it has said so for this long: the packets right after a
/// take-off command still say LANDED, though the motors are spinning up.
pub const LANDED_GRACE: f64 = 1.5;

impl Observer {
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether the drone is down, `landing_for` seconds after a landing was asked.
    pub fn landed(&self, landing_for: f64) -> bool {
        self.major == Some(MajorState::Landed) && (self.left_ground || landing_for >= LANDED_GRACE)
    }

    pub fn observe(
        &mut self,
        now: f64,
        navdata: Option<&Navdata>,
        magnetometer: bool,
    ) -> Observation {
        let dt = self.last_tick.map_or(0.0, |t| (now - t).max(0.0));
        self.last_tick = Some(now);
        if let Some(nav) = navdata {
            self.last_navdata = Some(now);
            self.estimate.update_navdata(now, nav, magnetometer);
            if let Some(demo) = nav.options.demo {
                self.battery = demo.vbat_flying_percentage;
            }
            self.major = nav.control_state().map(|c| c.major);
            self.emergency = nav.state.contains(DroneState::EMERGENCY);
            self.left_ground |= !matches!(
                self.major,
                None | Some(MajorState::Landed | MajorState::Default | MajorState::Init)
            );
        }
        let silence = self.last_navdata.map_or(0.0, |t| now - t);
        Observation { dt, silence }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo(psi_deg: f32, vx: f32, vy: f32, altitude: i32) -> Demo {
        Demo {
            psi: psi_deg * 1000.0,
            vx,
            vy,
            altitude,
            ..Demo::default()
        }
    }

    #[test]
    fn integrates_body_velocity_rotated_by_heading() {
        let mut e = DeadReckoning::new();
        e.reset([0.0, 0.0], 0.0);
        // Heading 30° on the compass at reset: that is the frame's north.
        for k in 0..=100 {
            e.update(k as f64 * 0.01, &demo(30.0, 1000.0, 0.0, 1200));
        }
        let p = e.pose();
        assert!(
            (p.position[0] - 1.0).abs() < 1e-9 && p.position[1].abs() < 1e-9,
            "{p:?}"
        );
        assert_eq!(p.position[2], 1.2);
        // Turned 90° clockwise: forward is now east; moving right is south.
        for k in 101..=200 {
            e.update(k as f64 * 0.01, &demo(120.0, 0.0, 1000.0, 1200));
        }
        let p = e.pose();
        assert!((p.position[0] - (1.0 - 1.0)).abs() < 0.02, "{p:?}");
        assert!(p.yaw > 1.5 && p.yaw < 1.6);
    }

    #[test]
    fn the_magnetometer_heading_replaces_psi_when_asked() {
        let mut nav = Navdata::default();
        nav.options.demo = Some(demo(0.0, 1000.0, 0.0, 1000));
        nav.options.magneto = Some(ardrone::proto::navdata::Magneto {
            heading_fusion_unwrapped: 0.0,
            ..Default::default()
        });
        let mut e = DeadReckoning::new();
        e.reset([0.0, 0.0], 0.0);
        e.update_navdata(0.0, &nav, true);
        // The gyro says 0°, the compass now says 90°: with the magnetometer the
        // estimate turns; without, it does not.
        nav.options
            .magneto
            .as_mut()
            .unwrap()
            .heading_fusion_unwrapped = 90.0;
        e.update_navdata(0.1, &nav, true);
        assert!((e.pose().yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        let mut plain = DeadReckoning::new();
        plain.reset([0.0, 0.0], 0.0);
        plain.update_navdata(0.0, &nav, false);
        plain.update_navdata(0.1, &nav, false);
        assert!(plain.pose().yaw.abs() < 1e-9);
    }

    #[test]
    fn angles_wrap() {
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-1.5 * std::f64::consts::PI) - 0.5 * std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn observer_tracks_timing_battery_and_flight_state() {
        use ardrone::proto::navdata::ControlState;
        let mut nav = Navdata::default();
        nav.options.demo = Some(Demo {
            ctrl_state: ControlState::new(MajorState::Hovering, 0).raw(),
            vbat_flying_percentage: 42,
            altitude: 1000,
            ..Demo::default()
        });
        let mut o = Observer::new();
        assert_eq!(
            o.observe(1.0, None, false),
            Observation {
                dt: 0.0,
                silence: 0.0
            }
        );
        assert_eq!(
            o.observe(1.5, Some(&nav), false),
            Observation {
                dt: 0.5,
                silence: 0.0
            }
        );
        assert_eq!((o.battery, o.major), (42, Some(MajorState::Hovering)));
        assert!((o.estimate.pose().position[2] - 1.0).abs() < 1e-9);
        // Silence counts from the last packet, and a backwards clock gives dt 0.
        assert_eq!(
            o.observe(2.25, None, false),
            Observation {
                dt: 0.75,
                silence: 0.75
            }
        );
        assert_eq!(o.observe(2.0, None, false).dt, 0.0);
        assert_eq!(o.battery, 42, "kept while blind");
    }
}
