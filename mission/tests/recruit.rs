//! The follower's recruitment flying the simulator's firmware in virtual time:
//! told a place by a waggle reading, it flies there, hovers over it and lands.

#![allow(clippy::unwrap_used)]

mod common;

use common::{Crew, Rig, secs};
use mission::follower::{Follower, FollowerConfig, FollowerPhase, Recruitment};
use mission::safety::{GeoBox, SafetyPolicy};
use mission::waggle::{Message, Protocol};
use vision::waggle::Reading;
use vision::{Outcome, Pattern};

/// The recogniser's verdict on a waggle saying `message`, `runs` runs averaged.
fn waggle(message: Message, runs: usize) -> Outcome {
    let protocol = Protocol::default();
    Outcome {
        pattern: Pattern::Waggle,
        confidence: 0.9,
        waggle: Some(Reading {
            bearing_deg: message.bearing_deg,
            bearing_spread_deg: 1.0,
            run_seconds: protocol.run_seconds(message.distance_m),
            run_seconds_spread: 0.02,
            runs_seen: runs,
            confidence: 0.9,
            runs: Vec::new(),
        }),
        ..Outcome::nothing(vision::Method::Robust)
    }
}

/// Every run of the protocol's dance.
fn all_runs() -> usize {
    Protocol::default().runs as usize
}

/// Flies a follower told `message` (after `runs` runs, then all the protocol's) until it has
/// landed; returns it and the rig.
fn recruited(message: Message, runs: usize) -> (Follower, Rig) {
    let mut rig = common::rig();
    let mut follower = Follower::new(FollowerConfig {
        recruitment: Some(Recruitment::ahead(5.0)),
        safety: SafetyPolicy {
            geofence: Some(GeoBox {
                min: [-30.0, -30.0, 0.0],
                max: [30.0, 30.0, 4.0],
            }),
            ..SafetyPolicy::default()
        },
        ..FollowerConfig::default()
    });
    rig.run_until(secs(5.0), |r| r.session.is_ready());
    let end = rig.t() + 120.0;
    let mut watched = 0.0;
    while rig.t() < end && *follower.phase() != FollowerPhase::Landed {
        let fresh = rig.fresh();
        // The recogniser's verdict every half second while it watches: first
        // with too few runs to act on, then with all of them.
        let verdict = follower.watching().then(|| {
            watched += 0.01;
            waggle(message, if watched < 2.0 { runs } else { all_runs() })
        });
        let commands = follower.tick(rig.t(), fresh.as_ref(), verdict.as_ref());
        rig.apply(commands);
    }
    (follower, rig)
}

#[test]
fn a_waggle_reading_sends_the_follower_to_its_place() {
    // The dance 5 m straight ahead (north); 40° to the right of the line of
    // sight, 10 m beyond it.
    let message = Message {
        bearing_deg: 40.0,
        distance_m: 10.0,
    };
    let (follower, rig) = recruited(message, 2);
    assert_eq!(*follower.phase(), FollowerPhase::Landed);
    assert_eq!(follower.aborted(), None);
    let report = follower.report().unwrap();
    assert_eq!(report.pattern, Pattern::Waggle);
    let decoded = report.waggle.as_ref().unwrap();
    assert_eq!(
        decoded.runs_seen,
        all_runs(),
        "acted on the full reading, not the early one"
    );
    let target = message.target([5.0, 0.0], 0.0);
    assert!((decoded.target[0] - target[0]).abs() < 1e-6);
    assert!(report.message.as_deref().unwrap().contains("40°"));
    // Landed within a metre of the place (the rig starts at the origin).
    let off = (rig.body.position[0] - target[0]).hypot(rig.body.position[1] - target[1]);
    eprintln!(
        "landed {off:.2} m from the place at {:?}, t {:.1} s",
        rig.body.position,
        rig.t()
    );
    assert!(
        off < 1.0,
        "landed {off:.2} m from the place: {:?}",
        rig.body.position
    );
}

#[test]
fn without_recruitment_a_waggle_is_reported_where_it_was_watched() {
    let mut rig = common::rig();
    let mut follower = Follower::new(FollowerConfig::default());
    rig.run_until(secs(5.0), |r| r.session.is_ready());
    let message = Message {
        bearing_deg: 200.0,
        distance_m: 6.0,
    };
    let end = rig.t() + 60.0;
    while rig.t() < end && *follower.phase() != FollowerPhase::Landed {
        let fresh = rig.fresh();
        let verdict = follower.watching().then(|| waggle(message, 3));
        let commands = follower.tick(rig.t(), fresh.as_ref(), verdict.as_ref());
        rig.apply(commands);
    }
    let report = follower.report().unwrap();
    assert_eq!(report.pattern, Pattern::Waggle);
    assert!(report.waggle.is_some());
    let moved = rig.body.position[0].hypot(rig.body.position[1]);
    assert!(moved < 1.0, "it stayed put: {:?}", rig.body.position);
}

#[test]
fn a_follower_told_of_no_waggle_rounds_reads_shapes_only() {
    use sim::dance::{Dance, DanceSpec, render_dance};
    use vision::Recognizer;
    let spec = DanceSpec {
        waggle: Some(Message {
            bearing_deg: 30.0,
            distance_m: 5.0,
        }),
        ..DanceSpec::simulation_like(Dance::Waggle, 3)
    };
    let mut both = Recognizer::new(vision::Method::Robust);
    let mut shapes = Recognizer::new(vision::Method::Robust).without_waggles();
    render_dance(&spec, 320, 180, |frame| {
        both.push(frame);
        shapes.push(frame);
    });
    let read = both.outcome();
    assert_eq!(read.pattern, Pattern::Waggle, "{:?}", read.reason);
    assert!(read.waggle.is_some());
    let shapes_only = shapes.outcome();
    assert_ne!(shapes_only.pattern, Pattern::Waggle);
    assert!(shapes_only.waggle.is_none());
}
