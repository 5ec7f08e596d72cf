//! Closed-loop flight against the simulator's firmware and dynamics, in virtual
//! time: the real client session, the dead-reckoning estimate from navdata and the
//! controller fly each pattern; the simulator's true path is scored against the
//! plan.

#![allow(clippy::unwrap_used)]

mod common;

use ardrone::proto::navdata::MajorState;
use common::secs;
use mission::control::{Controller, Gains};
use mission::plan::{FlightPlan, SetPoint, Shape, WAGGLE_EMPHASIS, WAGGLE_TILT};
use mission::waggle::Message;
use sim::dynamics::Weather;

/// A flight against its plan.
struct Flight {
    /// RMS and maximum distance of the true path from the plan...
    rms: f64,
    max: f64,
    /// ...and the plan's worst coverage: the largest distance from a point of the
    /// plan to the nearest point flown (so staying put cannot score well).
    coverage: f64,
    /// The true positions while flying the plan, one per navdata packet, with
    /// seconds since the plan began.
    flown: Vec<(f64, [f64; 3])>,
}

/// Flies `plan` and scores the flight. A waggle dance is flown as the daemon's
/// forager flies it: its swing emphasised, under the raised tilt limit.
fn fly(plan: &FlightPlan, weather: Weather) -> Flight {
    plan.validate().unwrap();
    let mut rig = common::rig();
    rig.weather = weather;
    rig.run_until(secs(5.0), |r| r.session.is_ready());
    let (plan, gains) = match plan.shape {
        Shape::Waggle { .. } => {
            common::set_tilt_limit(&mut rig, WAGGLE_TILT);
            let plan = FlightPlan {
                swing_emphasis: WAGGLE_EMPHASIS,
                ..plan.clone()
            };
            let gains = Gains {
                tilt_limit: WAGGLE_TILT,
                ..Gains::default()
            };
            (plan, gains)
        }
        _ => (plan.clone(), Gains::default()),
    };
    rig.session.takeoff();
    rig.run_until(secs(10.0), |r| r.major() == Some(MajorState::Hovering));
    // The mission's origin is where the drone hovers after take-off (in wind it
    // has drifted from the pad by then).
    rig.estimate
        .reset([rig.body.position[0], rig.body.position[1]], 0.0);
    let trajectory = plan.trajectory();
    let mut controller = Controller::new(gains);
    let mut last_command = rig.t();
    // Go to the start and settle there.
    let start = SetPoint {
        position: trajectory.start(),
        velocity: [0.0; 3],
        acceleration: [0.0; 3],
    };
    let mut settled_since = None;
    rig.run_until(secs(20.0), |r| {
        if r.step() {
            let dt = r.t() - last_command;
            last_command = r.t();
            let pose = r.estimate.pose();
            r.session
                .set_pcmd(controller.command(&pose, &start, 0.0, dt));
            let err: f64 = (0..3)
                .map(|i| (pose.position[i] - start.position[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            if err < 0.15 {
                settled_since.get_or_insert(r.t());
            } else {
                settled_since = None;
            }
        }
        settled_since.is_some_and(|s| r.t() - s > 1.0)
    });
    // Fly the plan, scoring the true position.
    let begin = rig.t();
    let mut errors = Vec::new();
    let mut flown = Vec::new();
    while rig.t() - begin < trajectory.duration() {
        if rig.step() {
            let dt = rig.t() - last_command;
            last_command = rig.t();
            let target = trajectory.led(rig.t() - begin, gains.acceleration_lead);
            let pose = rig.estimate.pose();
            rig.session
                .set_pcmd(controller.command(&pose, &target, 0.0, dt));
            errors.push(trajectory.distance_to_path(rig.body.position));
            flown.push((rig.t() - begin, rig.body.position));
        }
    }
    rig.session.land();
    rig.run_until(secs(15.0), |r| r.major() == Some(MajorState::Landed));
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    let max = errors.iter().cloned().fold(0.0, f64::max);
    let coverage = (0..(trajectory.duration() * 4.0) as usize)
        .map(|k| {
            let p = trajectory.at(k as f64 / 4.0).position;
            flown
                .iter()
                .map(|(_, q)| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    Flight {
        rms,
        max,
        coverage,
        flown,
    }
}

const SHAPES: [Shape; 4] = [
    Shape::Square { side: 1.6 },
    Shape::Triangle { side: 1.8 },
    Shape::Circle {
        radius: 0.8,
        clockwise: false,
    },
    Shape::Rectangle {
        width: 2.0,
        height: 1.4,
    },
];

fn check(weather: Weather, rms_limit: f64, max_limit: f64) {
    for shape in SHAPES {
        let Flight {
            rms, max, coverage, ..
        } = fly(&common::facing_follower(shape), weather.clone());
        eprintln!("{shape:?}: RMS {rms:.3} m, max {max:.3} m, coverage {coverage:.3} m");
        assert!(rms < rms_limit, "{shape:?}: RMS {rms:.3} m");
        assert!(max < max_limit, "{shape:?}: max {max:.3} m");
        assert!(
            coverage < max_limit,
            "{shape:?}: a part of the plan was missed by {coverage:.3} m"
        );
    }
}

#[test]
fn each_pattern_is_flown_within_tolerance() {
    // The airframe sways by about a degree even in still air (turbulence).
    check(Weather::calm(), 0.22, 0.4);
}

#[test]
fn each_pattern_is_flown_in_a_gusting_4_m_per_s_crosswind() {
    // From the west, across the follower's line of sight (the demo's default).
    check(Weather::blowing(4.0, 270f64.to_radians()), 0.25, 0.5);
}

/// The follower's view of a flight: the true positions at 30 frames a second
/// (interpolated between navdata packets), projected on the plane it faces
/// (looking south, as `facing_follower` has it) at `scale` pixels per metre, as a
/// tracker would report them.
fn seen_from_follower(
    flown: &[(f64, [f64; 3])],
    scale: f64,
) -> Vec<vision::trajectory::TrackPoint> {
    let end = flown.last().map_or(0.0, |f| f.0);
    let mut frames = Vec::new();
    let mut k = 0;
    for i in 0..(end * 30.0) as usize {
        let t = i as f64 / 30.0;
        while k + 2 < flown.len() && flown[k + 1].0 < t {
            k += 1;
        }
        let ((t0, a), (t1, b)) = (flown[k], flown[k + 1]);
        let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let p: [f64; 3] = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * w);
        // Looking south, the follower's right is west (-y).
        frames.push(vision::trajectory::TrackPoint::seen(
            320.0 - scale * p[1],
            180.0 - scale * (p[2] - 1.9),
        ));
    }
    frames
}

/// A reading's bearing error, degrees in (−180, 180].
fn bearing_error(read: f64, sent: f64) -> f64 {
    (read - sent + 540.0).rem_euclid(360.0) - 180.0
}

/// Waggle dances flown around the compass at one distance, read off the true
/// path as the follower would see it: the bearing errors and the distances'
/// relative errors of those read, and how many were not.
fn flown_readings(distance_m: f64, weather: &Weather) -> (Vec<f64>, Vec<f64>, usize) {
    let protocol = mission::waggle::Protocol::default();
    let (mut bearings, mut distances, mut unread) = (Vec::new(), Vec::new(), 0);
    for k in 0..12 {
        let bearing_deg = 15.0 + 30.0 * f64::from(k);
        let plan = common::facing_follower(Shape::Waggle {
            bearing_deg,
            distance_m,
        });
        let flight = fly(&plan, weather.clone());
        // 5 m away at the drone's 640 px: about 60 px per metre.
        let track = seen_from_follower(&flight.flown, 60.0);
        let Some(reading) = vision::waggle::decode(&track, 0.0, &protocol.decoder()) else {
            eprintln!(
                "{bearing_deg}° {distance_m} m: not read; RMS {:.3} m",
                flight.rms
            );
            unread += 1;
            continue;
        };
        let decoded = protocol.distance_for(reading.run_seconds);
        eprintln!(
            "{bearing_deg}° {distance_m} m: read {:.1}° {decoded:.2} m from {} runs; RMS {:.3} m",
            reading.bearing_deg, reading.runs_seen, flight.rms
        );
        bearings.push(bearing_error(reading.bearing_deg, bearing_deg));
        distances.push(decoded / distance_m - 1.0);
    }
    (bearings, distances, unread)
}

fn mean_and_deviation(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The size of each run's swing as flown (half its width, metres): the swing
/// across the middle two swings of the run fitted, with the run's own motion,
/// as a line plus a sinusoid at the run's waggle rate.
fn flown_swings(flown: &[(f64, [f64; 3])], message: &Message) -> Vec<f64> {
    let protocol = mission::waggle::Protocol::default();
    let run = protocol.run_seconds(message.distance_m);
    let omega = std::f64::consts::TAU * protocol.waggle_rate(run);
    let swing = std::f64::consts::TAU / omega;
    (0..protocol.runs)
        .filter_map(|k| {
            let middle = f64::from(k) * (run + protocol.loop_seconds) + run / 2.0;
            let rows = flown
                .iter()
                .filter(|(t, _)| (t - middle).abs() <= swing)
                .map(|(t, p)| {
                    let dt = t - middle;
                    // The swing is across the follower's view: its right is west.
                    ([1.0, dt, (omega * dt).sin(), (omega * dt).cos()], [-p[1]])
                });
            let [c] = vision::linear::least_squares(rows)?;
            Some(c[2].hypot(c[3]))
        })
        .collect()
}

#[test]
fn a_waggle_is_flown_with_the_swing_the_follower_expects() {
    // A 0.8 Hz swing is flown at about half its set-point's size (0.05 m of
    // 0.1 m, whether under 12° or 20°): the forager asks for twice the swing,
    // under 20°, so that what it flies is the protocol's.
    let protocol = mission::waggle::Protocol::default();
    for bearing_deg in [0.0, 90.0, 200.0] {
        let message = Message {
            bearing_deg,
            distance_m: 8.0,
        };
        let flight = fly(
            &common::facing_follower(Shape::Waggle {
                bearing_deg,
                distance_m: 8.0,
            }),
            Weather::calm(),
        );
        let swings = flown_swings(&flight.flown, &message);
        eprintln!("{bearing_deg}°: swings flown {swings:.3?} m");
        assert_eq!(swings.len(), protocol.runs as usize);
        for s in swings {
            let share = s / (protocol.waggle_amplitude / 2.0);
            assert!(
                (0.8..1.25).contains(&share),
                "{bearing_deg}°: a swing of {s:.3} m flown, {share:.2} of the protocol's"
            );
        }
    }
}

#[test]
fn flown_waggle_dances_read_back_as_their_messages() {
    // The flight, not the reading, sets these bounds: read off the rendered
    // protocol path, the same dances come within a degree and 1 %. (With the
    // controller's earlier gains, 0.8 and 0.6 and no acceleration lead, these
    // dances read −2.2° ± 6.1°; with the new, −0.3° ± 3.0°; with the swing
    // flown at the protocol's size, +0.6° ± 2.3°.)
    let (mut bearings, mut distances, mut unread) = (Vec::new(), Vec::new(), 0);
    for distance_m in [8.0, 15.0] {
        let (b, d, u) = flown_readings(distance_m, &Weather::calm());
        bearings.extend(b);
        distances.extend(d);
        unread += u;
    }
    let (mean, deviation) = mean_and_deviation(&bearings);
    let close = distances.iter().filter(|e| e.abs() <= 0.1).count();
    eprintln!(
        "calm: {mean:+.1}° ± {deviation:.1}°, {close} of {} within 10 %, {unread} not read",
        bearings.len()
    );
    assert!(unread <= 2, "{unread} of 24 dances not read");
    assert!(
        mean.abs() < 2.0 && deviation < 4.5,
        "{mean:+.1}° ± {deviation:.1}°"
    );
    assert!(close * 10 >= 9 * distances.len(), "{close} within 10 %");
}

#[test]
fn a_waggle_dance_flown_in_a_crosswind_still_reads() {
    // A gusting 4 m/s crosswind: a run that bends in a gust is dropped, and
    // the others still point the right way (+0.3° ± 2.6°; with the swing
    // flown at half its size, +2.3° ± 3.4°; with the earlier gains, ± 8.5°).
    let (bearings, distances, unread) =
        flown_readings(10.0, &Weather::blowing(4.0, 270f64.to_radians()));
    let (mean, deviation) = mean_and_deviation(&bearings);
    eprintln!("crosswind: {mean:+.1}° ± {deviation:.1}°, {unread} of 12 not read");
    assert!(unread <= 3, "{unread} of 12 dances not read");
    assert!(
        mean.abs() < 4.0 && deviation < 6.0,
        "{mean:+.1}° ± {deviation:.1}°"
    );
    let close = distances.iter().filter(|e| e.abs() <= 0.15).count();
    assert!(close * 4 >= 3 * distances.len(), "{close} within 15 %");
}
