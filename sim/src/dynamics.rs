//! Flight dynamics: the tum_ardrone prediction model (first-order tilt, yaw-rate and
//! climb-rate lags, linear drag), driven by the firmware's set-points, with ground
//! contact and free fall when the motors are off.
//!
//! Frames: world x north, y east, z up (metres); heading `yaw` clockwise from north
//! (radians), as the drone reports psi. Pitch < 0 is nose down (accelerates forward),
//! roll > 0 is right side down (accelerates right).

use crate::rng::Rng;

/// The model's constants (tum_ardrone `StateestimationParams.cfg` defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Velocity drag, 1/s: time constant 1/c1 = 1.72 s.
    pub c1: f64,
    /// Steady-state speed per unit of sin(tilt), m/s (c1·c2 ≈ g).
    pub c2: f64,
    /// Tilt lag, 1/s (τ = 0.14 s).
    pub c3: f64,
    /// Yaw-rate lag, 1/s.
    pub c5: f64,
    /// Climb-rate lag, 1/s.
    pub c7: f64,
}

impl Default for Gains {
    /// The cfg defaults for c1..c5; c7 is the constructor's 1.4 (τ = 0.7 s) rather
    /// than the cfg's 0.8, which makes altitude hold sluggish against a real drone.
    fn default() -> Self {
        Self {
            c1: 0.58,
            c2: 17.5,
            c3: 7.0,
            c5: 25.0,
            c7: 1.4,
        }
    }
}

/// What the firmware's inner loops ask of the airframe.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SetPoint {
    /// Target pitch and roll, radians.
    pub pitch: f64,
    pub roll: f64,
    /// Target climb rate, m/s.
    pub vz: f64,
    /// Target yaw rate, rad/s (clockwise).
    pub yaw_rate: f64,
    /// Motors running; off means free fall.
    pub motors: bool,
}

/// The airframe's true state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Body {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub pitch: f64,
    pub roll: f64,
    pub yaw: f64,
    pub yaw_rate: f64,
}

impl Body {
    pub fn at(position: [f64; 3], yaw: f64) -> Self {
        Self {
            position,
            yaw,
            ..Self::default()
        }
    }

    pub fn altitude(&self) -> f64 {
        self.position[2]
    }

    pub fn on_ground(&self) -> bool {
        self.position[2] <= 1e-3
    }

    /// Velocity in the body frame: (forward, right, up).
    pub fn body_velocity(&self) -> [f64; 3] {
        let (s, c) = self.yaw.sin_cos();
        let [vx, vy, vz] = self.velocity;
        [c * vx + s * vy, -s * vx + c * vy, vz]
    }

    /// Advances the state by `dt` seconds under `set`, in still air.
    pub fn step(&mut self, gains: &Gains, set: &SetPoint, dt: f64) {
        self.step_in(gains, set, [0.0; 2], dt);
    }

    /// Advances the state by `dt` seconds under `set` in a wind blowing at `wind`
    /// (m/s, north and east): the airframe's own drag pushes it downwind,
    /// quadratically in the air speed ([`WIND_DRAG`]).
    pub fn step_in(&mut self, gains: &Gains, set: &SetPoint, wind: [f64; 2], dt: f64) {
        const G: f64 = 9.81;
        if !set.motors {
            // Free fall, then lying on the ground.
            self.velocity[2] -= G * dt;
            self.velocity[0] *= 1.0 - (gains.c1 * dt).min(1.0);
            self.velocity[1] *= 1.0 - (gains.c1 * dt).min(1.0);
            self.yaw_rate = 0.0;
        } else {
            let lag = |rate: f64| (rate * dt).min(1.0);
            self.pitch += (set.pitch - self.pitch) * lag(gains.c3);
            self.roll += (set.roll - self.roll) * lag(gains.c3);
            self.yaw_rate += (set.yaw_rate - self.yaw_rate) * lag(gains.c5);
            self.velocity[2] += (set.vz - self.velocity[2]) * lag(gains.c7);
            let (sy, cy) = self.yaw.sin_cos();
            let (sp, sr) = (self.pitch.sin(), self.roll.sin());
            // Forward thrust from nose-down pitch, sideways from roll, rotated by yaw.
            // The wind's push: quadratic drag of the air relative to the drone,
            // less what the linear drag already counts in still air (so with
            // no wind the model is tum_ardrone's exactly).
            let air = [wind[0] - self.velocity[0], wind[1] - self.velocity[1]];
            let (air_speed, speed) = (
                air[0].hypot(air[1]),
                self.velocity[0].hypot(self.velocity[1]),
            );
            let push = [
                WIND_DRAG * (air[0] * air_speed + self.velocity[0] * speed),
                WIND_DRAG * (air[1] * air_speed + self.velocity[1] * speed),
            ];
            let ax = gains.c1 * (gains.c2 * (-sp * cy - sr * sy) - self.velocity[0]) + push[0];
            let ay = gains.c1 * (gains.c2 * (-sp * sy + sr * cy) - self.velocity[1]) + push[1];
            self.velocity[0] += ax * dt;
            self.velocity[1] += ay * dt;
        }
        for (p, v) in self.position.iter_mut().zip(self.velocity) {
            *p += v * dt;
        }
        self.yaw = wrap_angle(self.yaw + self.yaw_rate * dt);
        if self.position[2] <= 0.0 {
            // Ground contact: no sinking, no sliding.
            self.position[2] = 0.0;
            self.velocity = [0.0; 3];
            if !set.motors || set.vz <= 0.0 {
                self.pitch = 0.0;
                self.roll = 0.0;
                self.yaw_rate = 0.0;
            }
        }
    }
}

/// The wind's push on a flying airframe, m/s² per (m/s)²: ½ ρ C_d A / m for
/// an AR.Drone 2.0 (about 0.42 kg, 0.03 m² of frontal area with C_d ≈ 1). A
/// 4 m/s wind then needs about 3.5° of tilt to hold against. (tum_ardrone's
/// linear drag c1 lumps the rotors' drag at the drone's own speed; it would
/// make the same wind need 13°, which is not what an AR.Drone does.)
pub const WIND_DRAG: f64 = 0.04;

/// The air the drones fly in: a mean wind with gusts, the same for every drone.
#[derive(Debug, Clone)]
pub struct Weather {
    /// Mean wind, m/s, north and east components.
    pub mean: [f64; 2],
    /// Gusts: the wind's speed swings by this share of it (standard deviation)...
    pub gustiness: f64,
    /// ...over about this many seconds.
    pub gust_time: f64,
    gust: [f64; 2],
}

impl Weather {
    pub fn calm() -> Self {
        Self::blowing(0.0, 0.0)
    }

    /// A wind of `speed` m/s blowing from `from` (radians clockwise from north,
    /// as forecasts give it), with gusts of 20 % over about 2 s: the turbulence
    /// intensity of open ground a few metres up (rougher terrain reaches 30 %).
    pub fn blowing(speed: f64, from: f64) -> Self {
        let toward = from + std::f64::consts::PI;
        Self {
            mean: [speed * toward.cos(), speed * toward.sin()],
            gustiness: 0.2,
            gust_time: 2.0,
            gust: [0.0; 2],
        }
    }

    /// The wind now, after `dt` seconds more of gusts.
    pub fn step(&mut self, dt: f64, rng: &mut Rng) -> [f64; 2] {
        let speed = self.mean[0].hypot(self.mean[1]);
        if speed == 0.0 {
            return [0.0; 2];
        }
        // Gusts independently along and across the wind.
        let gust = ornstein_uhlenbeck(
            &mut self.gust,
            self.gustiness * speed,
            self.gust_time,
            dt,
            rng,
        );
        [self.mean[0] + gust[0], self.mean[1] + gust[1]]
    }
}

/// A small random attitude disturbance (turbulence, rotor noise): an
/// Ornstein–Uhlenbeck process per axis, so a hovering drone sways by about
/// `sigma` radians, not with a tripod's stillness.
#[derive(Debug, Clone)]
pub struct Turbulence {
    pub sigma: f64,
    pub time: f64,
    state: [f64; 2],
}

impl Turbulence {
    pub fn new(sigma: f64) -> Self {
        Self {
            sigma,
            time: 0.4,
            state: [0.0; 2],
        }
    }

    /// (pitch, roll) disturbance after `dt` seconds more.
    pub fn step(&mut self, dt: f64, rng: &mut Rng) -> [f64; 2] {
        ornstein_uhlenbeck(&mut self.state, self.sigma, self.time, dt, rng)
    }
}

/// Advances a two-axis Ornstein–Uhlenbeck process (standard deviation `sigma`,
/// correlation time `time`) by `dt`, exactly for any step, and returns it.
fn ornstein_uhlenbeck(
    state: &mut [f64; 2],
    sigma: f64,
    time: f64,
    dt: f64,
    rng: &mut Rng,
) -> [f64; 2] {
    let keep = (-dt / time).exp();
    let kick = sigma * (1.0 - keep * keep).sqrt();
    *state = state.map(|s| keep * s + kick * rng.gaussian(1.0));
    *state
}

/// An angle in (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = a % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// Hover drift as tum_simulator models it: a small uniform noise each step plus a
/// drift velocity re-drawn every few seconds, both in m/s.
#[derive(Debug, Clone)]
pub struct Drift {
    pub small: f64,
    pub drift: f64,
    pub period: f64,
    current: [f64; 2],
    until: f64,
}

impl Drift {
    pub fn new(small: f64, drift: f64, period: f64) -> Self {
        Self {
            small,
            drift,
            period,
            current: [0.0; 2],
            until: 0.0,
        }
    }

    /// tum_simulator's values: 0.05 m/s noise, 0.03 m/s drift re-drawn every 5 s.
    pub fn tum() -> Self {
        Self::new(0.05, 0.03, 5.0)
    }

    pub fn none() -> Self {
        Self::new(0.0, 0.0, 5.0)
    }

    /// The velocity disturbance at time `t` (seconds).
    pub fn sample(&mut self, t: f64, rng: &mut Rng) -> [f64; 2] {
        if t >= self.until {
            self.current = [rng.symmetric(self.drift), rng.symmetric(self.drift)];
            self.until = t + self.period;
        }
        [
            self.current[0] + rng.symmetric(self.small),
            self.current[1] + rng.symmetric(self.small),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fly(set: SetPoint, seconds: f64) -> Body {
        let mut body = Body::at([0.0, 0.0, 1.0], 0.0);
        let gains = Gains::default();
        for _ in 0..(seconds * 200.0) as usize {
            body.step(&gains, &set, 0.005);
        }
        body
    }

    #[test]
    fn steady_forward_speed_matches_the_model() {
        // 12° nose down: v = c2·sin(12°) ≈ 3.6 m/s once the drag has settled.
        let set = SetPoint {
            pitch: -12f64.to_radians(),
            motors: true,
            ..SetPoint::default()
        };
        let body = fly(set, 15.0);
        assert!(
            (body.velocity[0] - 17.5 * 12f64.to_radians().sin()).abs() < 0.05,
            "{body:?}"
        );
        assert!(body.velocity[1].abs() < 1e-9);
        assert!((body.pitch + 12f64.to_radians()).abs() < 1e-6);
    }

    #[test]
    fn roll_right_moves_east_and_yaw_rotates_the_thrust() {
        let set = SetPoint {
            roll: 0.1,
            motors: true,
            ..SetPoint::default()
        };
        let body = fly(set, 5.0);
        assert!(body.velocity[1] > 1.0 && body.velocity[0].abs() < 1e-9);
        let mut turned = Body::at([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let set = SetPoint {
            pitch: -0.1,
            motors: true,
            ..SetPoint::default()
        };
        for _ in 0..1000 {
            turned.step(&Gains::default(), &set, 0.005);
        }
        // Facing east, forward is +y.
        assert!(turned.velocity[1] > 1.0 && turned.velocity[0].abs() < 1e-6);
        assert!(turned.body_velocity()[0] > 1.0);
    }

    #[test]
    fn yaw_and_climb_follow_their_set_points() {
        let set = SetPoint {
            yaw_rate: 1.0,
            vz: 0.5,
            motors: true,
            ..SetPoint::default()
        };
        let body = fly(set, 4.0);
        assert!((body.yaw_rate - 1.0).abs() < 1e-3);
        assert!((body.velocity[2] - 0.5).abs() < 0.01);
    }

    #[test]
    fn motors_off_falls_to_the_ground_and_stays() {
        let body = fly(SetPoint::default(), 3.0);
        assert_eq!(body.position[2], 0.0);
        assert_eq!(body.velocity, [0.0; 3]);
        assert!(body.on_ground());
    }

    #[test]
    fn angles_wrap() {
        assert!(
            (wrap_angle(3.5 * std::f64::consts::PI) + 0.5 * std::f64::consts::PI).abs() < 1e-12
        );
        assert_eq!(wrap_angle(std::f64::consts::PI), std::f64::consts::PI);
    }

    #[test]
    fn drift_is_deterministic_under_a_seed() {
        let (mut a, mut b) = (Drift::tum(), Drift::tum());
        let (mut ra, mut rb) = (Rng::new(7), Rng::new(7));
        for i in 0..100 {
            let t = i as f64 * 0.1;
            assert_eq!(a.sample(t, &mut ra), b.sample(t, &mut rb));
        }
        assert!(a.sample(20.0, &mut ra)[0].abs() <= 0.08);
    }
}
