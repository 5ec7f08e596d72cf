//! Closed-loop control to a moving set-point: one PID per axis on the position
//! error, with the set-point's velocity fed forward, errors turned into the body
//! frame, outputs as PCMD fractions in [-1, 1].

use ardrone::proto::at::Pcmd;

use crate::estimate::{Pose, wrap};
use crate::plan::SetPoint;

/// A PID whose derivative term is supplied (a velocity error), not differentiated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Bound on the integral's contribution.
    pub i_limit: f64,
    integral: f64,
}

impl Pid {
    pub const fn new(kp: f64, ki: f64, kd: f64, i_limit: f64) -> Self {
        Self {
            kp,
            ki,
            kd,
            i_limit,
            integral: 0.0,
        }
    }

    pub fn update(&mut self, error: f64, rate_error: f64, dt: f64) -> f64 {
        if self.ki > 0.0 {
            self.integral =
                (self.integral + error * dt).clamp(-self.i_limit / self.ki, self.i_limit / self.ki);
        }
        self.kp * error + self.ki * self.integral + self.kd * rate_error
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
    }
}

/// Gains that fly the simulator's tum_ardrone dynamics with the default limits
/// (12° tilt, 0.7 m/s climb, 100°/s yaw): tuned in `tests/flight.rs`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub horizontal: Pid,
    pub vertical: Pid,
    pub yaw: Pid,
    /// Feed-forward: PCMD per m/s of set-point velocity, horizontally (tilt) and
    /// vertically (gaz: 1 / control_vz_max).
    pub feed_forward: f64,
    pub vertical_feed_forward: f64,
    /// PCMD per m/s² of set-point acceleration, horizontally: the tilt that
    /// gives it (about 10 m/s² per radian in the tum_ardrone model, over the
    /// 12° limit); and vertically, the climb-rate lag (0.7 s) it must lead.
    pub acceleration_feed_forward: f64,
    pub vertical_lead: f64,
    /// How far ahead on a path the acceleration fed forward is taken, seconds:
    /// the tilt that gives it builds over the airframe's lag (0.14 s) and the
    /// command reaches the drone a navdata step late. Without it a waggle's
    /// swing is flown late and its runs wander.
    pub acceleration_lead: f64,
    /// The drone's tilt limit (`control:euler_angle_max`), radians. The gains
    /// are tuned at the firmware's default 12°: a PCMD is a fraction of the
    /// limit, so under a higher one the same error asks for the same tilt.
    pub tilt_limit: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            // Stiff enough to hold a line against the airframe's sway: the
            // runs of 36 four-run waggle dances flown in virtual time pointed
            // within 3.9° of their bearing (standard deviation), against 11°
            // with 0.8 and 0.6 and no acceleration lead.
            horizontal: Pid::new(1.2, 0.3, 0.9, 0.5),
            vertical: Pid::new(1.2, 0.0, 0.2, 0.0),
            yaw: Pid::new(1.0, 0.0, 0.0, 0.0),
            feed_forward: 0.28,
            vertical_feed_forward: 1.4,
            acceleration_feed_forward: 1.0 / (10.15 * DEFAULT_TILT),
            vertical_lead: 0.7,
            acceleration_lead: 0.2,
            tilt_limit: DEFAULT_TILT,
        }
    }
}

/// The firmware's default tilt limit, radians (12°).
pub const DEFAULT_TILT: f64 = 0.209_44;

/// Position and heading control for one drone.
#[derive(Debug, Clone)]
pub struct Controller {
    gains: Gains,
    x: Pid,
    y: Pid,
    z: Pid,
    yaw: Pid,
}

impl Controller {
    pub fn new(gains: Gains) -> Self {
        Self {
            gains,
            x: gains.horizontal,
            y: gains.horizontal,
            z: gains.vertical,
            yaw: gains.yaw,
        }
    }

    pub fn reset(&mut self) {
        for pid in [&mut self.x, &mut self.y, &mut self.z, &mut self.yaw] {
            pid.reset();
        }
    }

    /// The PCMD that brings `pose` to `target` facing `heading` (radians).
    pub fn command(&mut self, pose: &Pose, target: &SetPoint, heading: f64, dt: f64) -> Pcmd {
        let e: [f64; 3] = std::array::from_fn(|i| target.position[i] - pose.position[i]);
        let de: [f64; 3] = std::array::from_fn(|i| target.velocity[i] - pose.velocity[i]);
        let g = &self.gains;
        let (v, a) = (target.velocity, target.acceleration);
        let ux = self.x.update(e[0], de[0], dt)
            + g.feed_forward * v[0]
            + g.acceleration_feed_forward * a[0];
        let uy = self.y.update(e[1], de[1], dt)
            + g.feed_forward * v[1]
            + g.acceleration_feed_forward * a[1];
        let uz = self.z.update(e[2], de[2], dt)
            + g.vertical_feed_forward * (v[2] + g.vertical_lead * a[2]);
        let uyaw = self.yaw.update(wrap(heading - pose.yaw), 0.0, dt);
        let (ux, uy) = {
            let per_tilt = DEFAULT_TILT / g.tilt_limit;
            (ux * per_tilt, uy * per_tilt)
        };
        // World (north, east) to body (forward, right).
        let (s, c) = pose.yaw.sin_cos();
        let forward = c * ux + s * uy;
        let right = -s * ux + c * uy;
        // Pitch < 0 flies forward; roll > 0 flies right.
        Pcmd::progressive(right as f32, -forward as f32, uz as f32, uyaw as f32)
    }
}

/// A [`Controller`] run at the navdata rate, with the settle test missions use to
/// decide that a drone has reached its set-point.
#[derive(Debug, Clone)]
pub struct Steering {
    controller: Controller,
    last_command: Option<f64>,
    settled_since: Option<f64>,
    settle_distance: f64,
    settle_time: f64,
}

impl Steering {
    /// Settled = within `settle_distance` metres for `settle_time` seconds.
    pub fn new(gains: Gains, settle_distance: f64, settle_time: f64) -> Self {
        Self {
            controller: Controller::new(gains),
            last_command: None,
            settled_since: None,
            settle_distance,
            settle_time,
        }
    }

    pub fn reset(&mut self) {
        self.controller.reset();
        self.settled_since = None;
    }

    /// A new target: settling starts over.
    pub fn retarget(&mut self) {
        self.settled_since = None;
    }

    /// With `fresh` navdata, the PCMD towards `target`; and whether the drone has
    /// settled there.
    pub fn steer(
        &mut self,
        now: f64,
        pose: &Pose,
        target: &SetPoint,
        heading: f64,
        fresh: bool,
    ) -> (Option<Pcmd>, bool) {
        let command = fresh.then(|| {
            // The controller's step is the time since it last ran.
            let dt = self
                .last_command
                .map_or(0.066, |t| (now - t).clamp(1e-3, 0.5));
            self.last_command = Some(now);
            self.controller.command(pose, target, heading, dt)
        });
        let err: f64 = (0..3)
            .map(|i| (pose.position[i] - target.position[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let settled = if err < self.settle_distance {
            let since = *self.settled_since.get_or_insert(now);
            now - since >= self.settle_time
        } else {
            self.settled_since = None;
            false
        };
        (command, settled)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_integral_is_bounded() {
        let mut pid = Pid::new(0.0, 1.0, 0.0, 0.2);
        for _ in 0..1000 {
            pid.update(1.0, 0.0, 0.1);
        }
        assert!((pid.update(0.0, 0.0, 0.1) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn errors_turn_into_the_body_frame() {
        let mut c = Controller::new(Gains::default());
        let target = SetPoint {
            position: [1.0, 0.0, 1.0],
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
        };
        // Facing north, a target to the north: pitch forward (negative), no roll.
        let north = c.command(
            &Pose {
                position: [0.0, 0.0, 1.0],
                ..Pose::default()
            },
            &target,
            0.0,
            0.03,
        );
        assert!(north.pitch < 0.0 && north.roll.abs() < 1e-6);
        // Facing east, the same target is on the left: roll negative.
        let east = Pose {
            position: [0.0, 0.0, 1.0],
            yaw: std::f64::consts::FRAC_PI_2,
            ..Pose::default()
        };
        let cmd = c.command(&east, &target, std::f64::consts::FRAC_PI_2, 0.03);
        assert!(cmd.roll < 0.0 && cmd.pitch.abs() < 1e-3, "{cmd:?}");
        // Below the target: climb.
        let low = Pose {
            position: [1.0, 0.0, 0.5],
            ..Pose::default()
        };
        assert!(c.command(&low, &target, 0.0, 0.03).gaz > 0.0);
    }
}
