//! Flight plans: the dance shapes as serde specs, and the timed set-point path a
//! controller follows (constant speed along straight segments, a hover at each
//! vertex, the same start and end).

use serde::{Deserialize, Serialize};

/// The shape, sized in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Shape {
    Circle {
        radius: f64,
        #[serde(default)]
        clockwise: bool,
    },
    /// Equilateral.
    Triangle {
        side: f64,
    },
    Rectangle {
        width: f64,
        height: f64,
    },
    Square {
        side: f64,
    },
    /// The waggle dance of [`crate::waggle`], with the protocol's defaults.
    Waggle {
        bearing_deg: f64,
        distance_m: f64,
    },
}

/// The plane the pattern is flown in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Plane {
    /// Level, at the plan's altitude.
    Horizontal,
    /// Upright, facing a follower that looks along `facing_yaw_deg` (clockwise from
    /// north): the follower's camera sees it face on.
    Vertical { facing_yaw_deg: f64 },
}

/// A dance: a shape, where and how to fly it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightPlan {
    /// `{ kind = "circle", radius = 1.0 }` and the like. (Nested rather than
    /// flattened: serde cannot refuse unknown fields through a flatten.)
    pub shape: Shape,
    /// The pattern's centre, metres (x north, y east) in the mission frame.
    #[serde(default)]
    pub centre: [f64; 2],
    /// Height of the pattern's centre, metres.
    pub altitude: f64,
    /// Along-path speed, m/s.
    pub speed: f64,
    #[serde(default = "one")]
    pub laps: u32,
    /// Seconds held at each vertex (sharp corners a follower can see).
    #[serde(default)]
    pub vertex_hover: f64,
    pub plane: Plane,
    /// A waggle's swing is asked for this many times the protocol's size. A
    /// controller and airframe fly a 0.8 Hz swing at about half its set-point's
    /// size (`mission/tests/flight.rs`), so the forager asks for twice the swing
    /// it means to be seen, under a tilt limit that lets it: the firmware's
    /// default 12° clips such a swing.
    #[serde(default = "unit")]
    pub swing_emphasis: f64,
}

fn one() -> u32 {
    1
}

fn unit() -> f64 {
    1.0
}

/// The swing emphasis a forager flies under [`WAGGLE_TILT`]: the dances of
/// `mission/tests/flight.rs` are then flown with swings of 0.09 to 0.11 m
/// (0.05 m with no emphasis, at 12° or 20°).
pub const WAGGLE_EMPHASIS: f64 = 2.0;

/// The tilt limit a waggle dance is flown under, radians: the firmware's
/// outdoor default, 20°.
pub const WAGGLE_TILT: f64 = 0.349_066;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("{0} must be positive")]
    NotPositive(&'static str),
    #[error("altitude {0} m leaves the pattern below 0.5 m")]
    TooLow(String),
    #[error("{0} {1} is out of range")]
    OutOfRange(&'static str, String),
}

/// Where to be, and how fast to be going, at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetPoint {
    pub position: [f64; 3],
    /// Feed-forward velocity, m/s...
    pub velocity: [f64; 3],
    /// ...and acceleration, m/s² (a waggle's quick swings need it; straight
    /// legs have none).
    pub acceleration: [f64; 3],
}

/// A timed path: hold or move segments.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    segments: Vec<Segment>,
    /// For a finely sampled path, the step its acceleration is taken over.
    smooth: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Segment {
    Hold {
        at: [f64; 3],
        seconds: f64,
    },
    Move {
        from: [f64; 3],
        to: [f64; 3],
        seconds: f64,
    },
}

impl Segment {
    fn seconds(&self) -> f64 {
        match *self {
            Self::Hold { seconds, .. } | Self::Move { seconds, .. } => seconds,
        }
    }
}

impl FlightPlan {
    pub fn validate(&self) -> Result<(), PlanError> {
        let positive = |v: f64, name| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(PlanError::NotPositive(name))
            }
        };
        positive(self.speed, "speed")?;
        positive(self.swing_emphasis, "swing_emphasis")?;
        match self.shape {
            Shape::Circle { radius, .. } => positive(radius, "radius")?,
            Shape::Triangle { side } | Shape::Square { side } => positive(side, "side")?,
            Shape::Rectangle { width, height } => {
                positive(width, "width")?;
                positive(height, "height")?;
            }
            Shape::Waggle {
                bearing_deg,
                distance_m,
            } => {
                if !bearing_deg.is_finite() {
                    return Err(PlanError::NotPositive("bearing"));
                }
                if !crate::waggle::DISTANCES.contains(&distance_m) {
                    return Err(PlanError::OutOfRange("distance", distance_m.to_string()));
                }
            }
        }
        if self.laps == 0 {
            return Err(PlanError::NotPositive("laps"));
        }
        let lowest = self.altitude
            - if matches!(self.plane, Plane::Vertical { .. }) {
                self.half_height()
            } else {
                0.0
            };
        // Written so that a NaN altitude fails too.
        if !(lowest >= 0.5 && self.altitude.is_finite()) {
            return Err(PlanError::TooLow(format!("{}", self.altitude)));
        }
        Ok(())
    }

    /// The plan's highest point, metres above the take-off point.
    pub fn highest(&self) -> f64 {
        self.altitude
            + if matches!(self.plane, Plane::Vertical { .. }) {
                self.half_height()
            } else {
                0.0
            }
    }

    fn half_height(&self) -> f64 {
        match self.shape {
            Shape::Circle { radius, .. } => radius,
            Shape::Triangle { side } => side / 3f64.sqrt(),
            Shape::Square { side } => side / 2.0,
            Shape::Rectangle { height, .. } => height / 2.0,
            // Its own path's highest (or lowest) point, for its bearing.
            Shape::Waggle { .. } => self.outline().iter().fold(0.0, |m, p| m.max(p[1].abs())),
        }
    }

    /// A waggle dance's message and the times its path is sampled at.
    fn waggle(&self) -> Option<(crate::waggle::Message, Vec<f64>)> {
        let Shape::Waggle {
            bearing_deg,
            distance_m,
        } = self.shape
        else {
            return None;
        };
        let message = crate::waggle::Message {
            bearing_deg,
            distance_m,
        };
        let duration = crate::waggle::Protocol::default().duration(&message);
        let steps = (duration / WAGGLE_STEP).ceil() as usize;
        let times = (0..=steps)
            .map(|i| (i as f64 * WAGGLE_STEP).min(duration))
            .collect();
        Some((message, times))
    }

    /// The outline in the plane (u across, v up or north), starting at a vertex.
    fn outline(&self) -> Vec<[f64; 2]> {
        match self.shape {
            Shape::Circle { radius, clockwise } => (0..36)
                .map(|i| {
                    let a = i as f64 / 36.0 * std::f64::consts::TAU;
                    let a = if clockwise { -a } else { a };
                    [radius * a.cos(), radius * a.sin()]
                })
                .collect(),
            Shape::Triangle { side } => {
                let r = side / 3f64.sqrt();
                (0..3)
                    .map(|k| {
                        let a =
                            std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::TAU / 3.0;
                        [r * a.cos(), r * a.sin()]
                    })
                    .collect()
            }
            Shape::Square { side } => rectangle(side, side),
            Shape::Rectangle { width, height } => rectangle(width, height),
            Shape::Waggle { .. } => {
                let nominal = crate::waggle::Protocol::default();
                let protocol = crate::waggle::Protocol {
                    waggle_amplitude: nominal.waggle_amplitude * self.swing_emphasis,
                    ..nominal
                };
                match self.waggle() {
                    Some((message, times)) => times
                        .into_iter()
                        .map(|t| protocol.position(&message, t))
                        .collect(),
                    None => Vec::new(),
                }
            }
        }
    }

    /// The plan's corners in the mission frame (x north, y east, z up).
    pub fn vertices(&self) -> Vec<[f64; 3]> {
        let [cx, cy] = self.centre;
        self.outline()
            .into_iter()
            .map(|[u, v]| match self.plane {
                Plane::Horizontal => [cx + v, cy + u, self.altitude],
                Plane::Vertical { facing_yaw_deg } => {
                    // Across the follower's view: its right-hand direction.
                    let (s, c) = facing_yaw_deg.to_radians().sin_cos();
                    [cx - s * u, cy + c * u, self.altitude + v]
                }
            })
            .collect()
    }

    /// The whole timed path: from the first vertex around `laps` times, back to it.
    /// A waggle dance is timed by its protocol (its timing is its message): its
    /// path sampled every 0.1 s, flown point to point.
    pub fn trajectory(&self) -> Trajectory {
        let corners = self.vertices();
        if let Some((_, times)) = self.waggle() {
            let mut segments: Vec<Segment> = corners
                .windows(2)
                .zip(times.windows(2))
                .map(|(p, t)| Segment::Move {
                    from: p[0],
                    to: p[1],
                    seconds: t[1] - t[0],
                })
                .filter(|s| s.seconds() > 0.0)
                .collect();
            segments.push(Segment::Hold {
                at: corners[0],
                seconds: 0.5,
            });
            return Trajectory {
                segments,
                smooth: Some(WAGGLE_STEP),
            };
        }
        let sharp = !matches!(self.shape, Shape::Circle { .. });
        let mut segments = Vec::new();
        for _ in 0..self.laps {
            for i in 0..corners.len() {
                let (from, to) = (corners[i], corners[(i + 1) % corners.len()]);
                if sharp && self.vertex_hover > 0.0 {
                    segments.push(Segment::Hold {
                        at: from,
                        seconds: self.vertex_hover,
                    });
                }
                segments.push(Segment::Move {
                    from,
                    to,
                    seconds: distance(from, to) / self.speed,
                });
            }
        }
        segments.push(Segment::Hold {
            at: corners[0],
            seconds: self.vertex_hover.max(0.5),
        });
        Trajectory {
            segments,
            smooth: None,
        }
    }
}

/// How finely a waggle dance's path is sampled for the controller, seconds.
const WAGGLE_STEP: f64 = 0.1;

fn rectangle(width: f64, height: f64) -> Vec<[f64; 2]> {
    let (w, h) = (width / 2.0, height / 2.0);
    vec![[-w, -h], [w, -h], [w, h], [-w, h]]
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl Trajectory {
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(Segment::seconds).sum()
    }

    pub fn start(&self) -> [f64; 3] {
        self.at(0.0).position
    }

    /// The set-point `t` seconds in (held at the end after the path is done).
    pub fn at(&self, t: f64) -> SetPoint {
        let (position, velocity) = self.position_and_velocity(t);
        // A finely sampled path (a waggle) carries its acceleration, from the
        // velocities a step either side; a polygon's corners would make that
        // an impulse, so straight legs carry none.
        let acceleration = match self.smooth {
            Some(h) => {
                let (before, after) = (
                    self.position_and_velocity(t - h).1,
                    self.position_and_velocity(t + h).1,
                );
                std::array::from_fn(|i| (after[i] - before[i]) / (2.0 * h))
            }
            None => [0.0; 3],
        };
        SetPoint {
            position,
            velocity,
            acceleration,
        }
    }

    /// [`Trajectory::at`], with the acceleration of `lead` seconds later: what a
    /// controller feeds forward to an airframe that takes that long to tilt.
    pub fn led(&self, t: f64, lead: f64) -> SetPoint {
        SetPoint {
            acceleration: self.at(t + lead).acceleration,
            ..self.at(t)
        }
    }

    fn position_and_velocity(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let mut rest = t.max(0.0);
        for s in &self.segments {
            if rest <= s.seconds() {
                return match *s {
                    Segment::Hold { at, .. } => (at, [0.0; 3]),
                    Segment::Move { from, to, seconds } => {
                        let k = rest / seconds;
                        (
                            std::array::from_fn(|i| from[i] + (to[i] - from[i]) * k),
                            std::array::from_fn(|i| (to[i] - from[i]) / seconds),
                        )
                    }
                };
            }
            rest -= s.seconds();
        }
        match self.segments.last() {
            Some(Segment::Hold { at, .. }) | Some(Segment::Move { to: at, .. }) => (*at, [0.0; 3]),
            None => ([0.0; 3], [0.0; 3]),
        }
    }

    /// Distance from `p` to the nearest point of the path (for scoring a flight).
    pub fn distance_to_path(&self, p: [f64; 3]) -> f64 {
        self.segments
            .iter()
            .map(|s| match *s {
                Segment::Hold { at, .. } => distance(p, at),
                Segment::Move { from, to, .. } => {
                    let d: [f64; 3] = std::array::from_fn(|i| to[i] - from[i]);
                    let len2: f64 = d.iter().map(|x| x * x).sum();
                    let t = if len2 > 0.0 {
                        ((0..3).map(|i| (p[i] - from[i]) * d[i]).sum::<f64>() / len2)
                            .clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    distance(p, std::array::from_fn(|i| from[i] + t * d[i]))
                }
            })
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> FlightPlan {
        FlightPlan {
            shape: Shape::Square { side: 2.0 },
            centre: [5.0, 0.0],
            altitude: 1.8,
            speed: 0.5,
            laps: 1,
            vertex_hover: 1.0,
            plane: Plane::Vertical {
                facing_yaw_deg: 0.0,
            },
            swing_emphasis: 1.0,
        }
    }

    #[test]
    fn specs_parse_and_refuse_unknown_fields() {
        let plan: FlightPlan = serde_json::from_str(
            r#"{"shape":{"kind":"circle","radius":1.0},"altitude":2.0,"speed":0.5,"plane":"horizontal"}"#,
        )
        .unwrap();
        assert_eq!(
            plan.shape,
            Shape::Circle {
                radius: 1.0,
                clockwise: false
            }
        );
        assert_eq!(plan.laps, 1);
        let bad = serde_json::from_str::<FlightPlan>(
            r#"{"shape":{"kind":"circle","radius":1.0},"altitude":2.0,"speed":0.5,"plane":"horizontal","colour":"red"}"#,
        );
        assert!(bad.is_err());
        let bad_shape = serde_json::from_str::<FlightPlan>(
            r#"{"shape":{"kind":"circle","radius":1.0,"sides":3},"altitude":2.0,"speed":0.5,"plane":"horizontal"}"#,
        );
        assert!(bad_shape.is_err());
    }

    #[test]
    fn validation_names_the_problem() {
        let mut p = square();
        assert_eq!(p.validate(), Ok(()));
        p.speed = 0.0;
        assert_eq!(p.validate(), Err(PlanError::NotPositive("speed")));
        let mut low = square();
        low.altitude = 1.2;
        assert!(matches!(low.validate(), Err(PlanError::TooLow(_))));
    }

    #[test]
    fn a_vertical_square_faces_the_follower() {
        let v = square().vertices();
        assert_eq!(v.len(), 4);
        // Facing north: the square spans east-west and up-down, all 5 m north.
        assert!(v.iter().all(|p| (p[0] - 5.0).abs() < 1e-12));
        let ys: Vec<f64> = v.iter().map(|p| p[1]).collect();
        let zs: Vec<f64> = v.iter().map(|p| p[2]).collect();
        assert_eq!(
            ys.iter().cloned().fold(f64::MIN, f64::max)
                - ys.iter().cloned().fold(f64::MAX, f64::min),
            2.0
        );
        assert!((zs.iter().cloned().fold(f64::MIN, f64::max) - 2.8).abs() < 1e-12);
    }

    #[test]
    fn the_path_is_closed_timed_and_holds_at_vertices() {
        let t = square().trajectory();
        // 4 edges of 2 m at 0.5 m/s, a second at each vertex, a final hold.
        assert!((t.duration() - (16.0 + 4.0 + 1.0)).abs() < 1e-9);
        assert_eq!(
            t.at(0.0).position,
            t.at(t.duration() + 5.0).position,
            "ends where it starts"
        );
        assert_eq!(t.at(0.5).velocity, [0.0; 3], "holding at the first vertex");
        let moving = t.at(2.0);
        assert!((moving.velocity.iter().map(|v| v * v).sum::<f64>().sqrt() - 0.5).abs() < 1e-9);
        for k in 0..200 {
            let s = t.at(k as f64 * 0.1);
            assert!(t.distance_to_path(s.position) < 1e-9);
        }
    }

    #[test]
    fn shapes_have_their_vertex_counts() {
        let mut p = square();
        p.shape = Shape::Triangle { side: 2.0 };
        assert_eq!(p.vertices().len(), 3);
        p.shape = Shape::Circle {
            radius: 1.0,
            clockwise: true,
        };
        assert_eq!(p.vertices().len(), 36);
        p.plane = Plane::Horizontal;
        assert!(p.vertices().iter().all(|v| v[2] == p.altitude));
    }

    #[test]
    fn the_swing_emphasis_scales_the_waggles_swing_alone() {
        let with = |swing_emphasis: f64| FlightPlan {
            shape: Shape::Waggle {
                bearing_deg: 30.0,
                distance_m: 8.0,
            },
            swing_emphasis,
            ..square()
        };
        let (plain, twice) = (with(1.0).vertices(), with(2.0).vertices());
        assert_eq!(plain.len(), twice.len(), "the same timing");
        // The swing is sideways in the follower's picture (here, along y):
        // twice as far off the run at every instant, the loops untouched.
        let off: Vec<f64> = plain.iter().zip(&twice).map(|(a, b)| b[1] - a[1]).collect();
        assert!(
            plain
                .iter()
                .zip(&twice)
                .all(|(a, b)| a[0] == b[0] && a[2] == b[2])
        );
        let widest = off.iter().copied().fold(0.0, f64::max);
        assert!((widest - 0.2).abs() < 2e-3, "the extra swing is {widest} m");
        assert!(off.iter().filter(|o| o.abs() < 1e-12).count() > off.len() / 3);
        assert_eq!(
            with(0.0).validate(),
            Err(PlanError::NotPositive("swing_emphasis"))
        );
    }
}
