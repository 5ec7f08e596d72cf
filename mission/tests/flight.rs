//! Closed-loop flight against the simulator's firmware and dynamics, in virtual
//! time: the real client session, the dead-reckoning estimate from navdata and the
//! controller fly each pattern; the simulator's true path is scored against the
//! plan.

#![allow(clippy::unwrap_used)]

mod common;

use ardrone::proto::navdata::MajorState;
use common::Rig;
use mission::control::{Controller, Gains};
use mission::plan::{FlightPlan, SetPoint, Shape};

/// Flies `plan` and returns the RMS and maximum distance of the true path from the
/// plan, and the plan's worst coverage: the largest distance from a point of the
/// plan to the nearest point flown (so staying put cannot score well).
fn fly(plan: &FlightPlan) -> (f64, f64, f64) {
    plan.validate().unwrap();
    let mut rig = Rig::new();
    rig.run_until(5.0, |r| r.session.is_ready());
    rig.session.takeoff();
    rig.run_until(10.0, |r| r.major() == Some(MajorState::Hovering));
    rig.estimate.reset([0.0, 0.0], 0.0);
    let trajectory = plan.trajectory();
    let mut controller = Controller::new(Gains::default());
    let mut last_command = rig.t();
    // Go to the start and settle there.
    let start = SetPoint {
        position: trajectory.start(),
        velocity: [0.0; 3],
    };
    let mut settled_since = None;
    rig.run_until(20.0, |r| {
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
            let target = trajectory.at(rig.t() - begin);
            let pose = rig.estimate.pose();
            rig.session
                .set_pcmd(controller.command(&pose, &target, 0.0, dt));
            errors.push(trajectory.distance_to_path(rig.body.position));
            flown.push(rig.body.position);
        }
    }
    rig.session.land();
    rig.run_until(15.0, |r| r.major() == Some(MajorState::Landed));
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    let max = errors.iter().cloned().fold(0.0, f64::max);
    let coverage = (0..(trajectory.duration() * 4.0) as usize)
        .map(|k| {
            let p = trajectory.at(k as f64 / 4.0).position;
            flown
                .iter()
                .map(|q| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    (rms, max, coverage)
}

#[test]
fn each_pattern_is_flown_within_tolerance() {
    for shape in [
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
    ] {
        let (rms, max, coverage) = fly(&common::facing_follower(shape));
        eprintln!("{shape:?}: RMS {rms:.3} m, max {max:.3} m, coverage {coverage:.3} m");
        assert!(rms < 0.2, "{shape:?}: RMS {rms:.3} m");
        assert!(max < 0.4, "{shape:?}: max {max:.3} m");
        assert!(
            coverage < 0.4,
            "{shape:?}: a part of the plan was missed by {coverage:.3} m"
        );
    }
}
