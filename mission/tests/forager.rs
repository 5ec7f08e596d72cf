//! The forager state machine flying the simulator's firmware in virtual time:
//! a whole mission, a cut link, low battery, a geofence breach.

#![allow(clippy::unwrap_used)]

mod common;

use common::{Crew, Rig, secs};
use mission::forager::{Abort, Forager, ForagerConfig, Phase};
use mission::plan::{FlightPlan, Shape};
use mission::safety::{GeoBox, Reason};
use sim::firmware::Phase as FirmwarePhase;

fn square() -> FlightPlan {
    common::facing_follower(Shape::Square { side: 1.6 })
}

/// Runs the forager until it reports `Landed` or `limit` virtual seconds pass,
/// calling `during` each step; returns the RMS of the true path from the plan while
/// dancing.
fn run(
    rig: &mut Rig,
    forager: &mut Forager,
    limit: f64,
    mut during: impl FnMut(&mut Rig, &Forager),
) -> f64 {
    rig.run_until(secs(5.0), |r| r.session.is_ready());
    let mut errors = Vec::new();
    let end = rig.t() + limit;
    while rig.t() < end && *forager.phase() != Phase::Landed {
        let fresh = rig.fresh();
        let commands = forager.tick(rig.t(), fresh.as_ref());
        rig.apply(commands);
        if fresh.is_some() && matches!(forager.phase(), Phase::Dancing { .. }) {
            errors.push(forager.trajectory().distance_to_path(rig.body.position));
        }
        during(rig, forager);
    }
    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt()
}

#[test]
fn a_whole_mission_takes_off_dances_and_lands() {
    let mut rig = common::rig();
    let mut config = ForagerConfig::new(square());
    config.rounds = 2;
    let mut forager = Forager::new(config).unwrap();
    let mut rounds_seen = 0;
    let rms = run(&mut rig, &mut forager, 120.0, |_, f| {
        if let Phase::Dancing { round } = f.phase() {
            rounds_seen = rounds_seen.max(*round);
        }
    });
    assert_eq!(*forager.phase(), Phase::Landed);
    assert_eq!(forager.aborted(), None);
    assert_eq!(rounds_seen, 2);
    assert_eq!(rig.firmware.phase(), FirmwarePhase::Landed);
    assert!(rms < 0.2, "RMS {rms:.3} m");
}

#[test]
fn a_cut_link_hovers_then_lands() {
    let mut rig = common::rig();
    let mut forager = Forager::new(ForagerConfig::new(square())).unwrap();
    let mut cut_at = None;
    let mut hovered = false;
    run(&mut rig, &mut forager, 90.0, |r, f| {
        if matches!(f.phase(), Phase::Dancing { .. }) && cut_at.is_none() {
            r.cut = true;
            cut_at = Some(r.t());
        }
        if cut_at.is_some_and(|t| r.t() - t > 0.5 && r.t() - t < 1.5) {
            hovered |= r.session.pcmd().is_hover();
        }
    });
    assert!(hovered, "told to hover within the first second of silence");
    assert_eq!(forager.aborted(), Some(Abort::Safety(Reason::LinkLost)));
    // Cut off, the firmware lands by itself after its com-lost hover.
    assert_eq!(rig.firmware.phase(), FirmwarePhase::Landed);
}

#[test]
fn low_battery_returns_and_lands() {
    let mut rig = common::rig();
    let mut forager = Forager::new(ForagerConfig::new(square())).unwrap();
    let mut drained = false;
    run(&mut rig, &mut forager, 90.0, |r, f| {
        if matches!(f.phase(), Phase::Dancing { .. }) && !drained {
            r.firmware.set_battery(17.0);
            drained = true;
        }
    });
    assert_eq!(*forager.phase(), Phase::Landed);
    assert_eq!(forager.aborted(), Some(Abort::Safety(Reason::Battery)));
    let start = forager.trajectory().start();
    let d = ((rig.body.position[0] - start[0]).powi(2) + (rig.body.position[1] - start[1]).powi(2))
        .sqrt();
    assert!(d < 0.5, "landed {d:.2} m from the start, below it");
}

#[test]
fn a_geofence_breach_stops_and_lands() {
    let mut rig = common::rig();
    let mut config = ForagerConfig::new(square());
    // The square spans y -0.8..0.8: a fence at y 0.4 is crossed mid-dance.
    config.safety.geofence = Some(GeoBox {
        min: [-3.0, -3.0, 0.0],
        max: [3.0, 0.4, 3.0],
    });
    let mut forager = Forager::new(config).unwrap();
    run(&mut rig, &mut forager, 90.0, |_, _| {});
    assert_eq!(forager.aborted(), Some(Abort::Safety(Reason::Geofence)));
    assert_eq!(*forager.phase(), Phase::Landed);
    assert!(
        rig.body.position[1] < 0.9,
        "stopped near the fence: {:?}",
        rig.body.position
    );
}

/// Connects and flies the forager until its dance begins.
fn fly_until_dancing(rig: &mut Rig, forager: &mut Forager) {
    rig.run_until(secs(5.0), |r| r.session.is_ready());
    while !matches!(forager.phase(), Phase::Dancing { .. }) {
        assert!(rig.t() < 40.0, "never started dancing");
        let fresh = rig.fresh();
        let commands = forager.tick(rig.t(), fresh.as_ref());
        rig.apply(commands);
    }
}

#[test]
fn the_emergency_stop_cuts_the_motors_mid_dance() {
    let mut rig = common::rig();
    let mut forager = Forager::new(ForagerConfig::new(square())).unwrap();
    fly_until_dancing(&mut rig, &mut forager);
    let commands = forager.emergency_stop(rig.t());
    rig.apply(commands);
    for _ in 0..600 {
        let fresh = rig.fresh();
        let commands = forager.tick(rig.t(), fresh.as_ref());
        assert!(commands.is_empty(), "nothing after a stop: {commands:?}");
    }
    assert_eq!(forager.aborted(), Some(Abort::EmergencyStop));
    assert_eq!(rig.firmware.phase(), FirmwarePhase::Emergency);
    assert_eq!(rig.body.position[2], 0.0, "fell to the ground");
}

#[test]
fn the_operator_lands_it_mid_dance_and_it_knows_where_it_is() {
    let mut rig = common::rig();
    let mut forager = Forager::new(ForagerConfig::new(square())).unwrap();
    fly_until_dancing(&mut rig, &mut forager);
    let commands = forager.land_now(rig.t());
    assert_eq!(commands, [mission::forager::Command::Land]);
    rig.apply(commands);
    let end = rig.t() + 20.0;
    while rig.t() < end && *forager.phase() != Phase::Landed {
        let fresh = rig.fresh();
        let commands = forager.tick(rig.t(), fresh.as_ref());
        rig.apply(commands);
    }
    assert_eq!(*forager.phase(), Phase::Landed);
    assert_eq!(forager.aborted(), Some(Abort::Operator));
    assert_eq!(rig.firmware.phase(), FirmwarePhase::Landed);
    let [x, y, _] = forager.position();
    let truth = rig.body.position;
    assert!(
        (x - truth[0]).hypot(y - truth[1]) < 0.3,
        "estimate {:?} vs truth {truth:?}",
        forager.position()
    );
}

#[test]
fn a_drone_lagging_its_plan_closes_the_figure_before_it_lands() {
    // Fast for its size, in a crosswind: the drone falls behind the plan's
    // clock, and a circle cut off where the clock ran out is no message.
    let mut rig = common::rig();
    rig.weather = sim::dynamics::Weather::blowing(4.0, std::f64::consts::FRAC_PI_2);
    let plan = FlightPlan {
        speed: 1.2,
        ..common::facing_follower(Shape::Circle {
            radius: 0.8,
            clockwise: false,
        })
    };
    let mut forager = Forager::new(ForagerConfig::new(plan)).unwrap();
    let end = forager
        .trajectory()
        .at(forager.trajectory().duration())
        .position;
    let mut lag = 0.0_f64;
    let mut landing_from = None;
    run(&mut rig, &mut forager, 90.0, |r, f| {
        let p = r.body.position;
        let off = |q: [f64; 3]| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt();
        if matches!(f.phase(), Phase::Dancing { .. }) {
            lag = lag.max(off(end));
        }
        if *f.phase() == Phase::Landing && landing_from.is_none() {
            landing_from = Some(off(end));
        }
    });
    assert_eq!(forager.aborted(), None);
    // It holds the end until its own estimate is within 0.15 m; dead reckoning
    // drifts a few tenths of a metre in this wind. Without the hold it begins
    // to land about 0.9 m away.
    let landing_from = landing_from.unwrap();
    assert!(
        landing_from < 0.45,
        "it began to land {landing_from:.2} m from the figure's end"
    );
    assert!(lag > 1.0, "the test's drone never left the end: {lag:.2} m");
}
