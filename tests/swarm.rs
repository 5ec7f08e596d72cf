//! A third drone flying back and forth in the follower's view, bigger in the picture
//! than the dancing forager at times: the follower still follows the dance (it
//! acquires the moving drone nearest to where the dance is expected) and decodes
//! the message. The daemon's mission runner, against three simulated drones.

#![allow(clippy::unwrap_used)]

mod common;

use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;
use std::time::Duration;

use ardrone::{ConnectOptions, Drone, DroneAddr};
use mrocs::config::Config;
use mrocs::service::runner::{self, Directive, Member, MissionSpec};
use sim::dynamics::Body;
use sim::render::Environment;
use sim::{SimConfig, Simulator};
use tokio::sync::watch;
use vision::Pattern;

/// How far right of the follower the passer-by sways about, metres. Its nearest
/// swing (1.5 m, 27° off axis) stays some 14° clear of the triangle's nearest
/// corner. From 1.7 m (22° at its nearest) it came within about 60 px of that
/// corner in one run of 20, and the path search gave the dance's base to the
/// passer-by's path: a limitation written up in `docs/mission.md`, which this
/// test does not claim to have overcome.
const ASIDE: f64 = 2.0;

#[tokio::test(flavor = "multi_thread")]
async fn a_passing_drone_does_not_fool_the_follower() {
    let first = common::fleet_base(210);
    let mut config = SimConfig::fleet(3, first, Environment::Indoor, 11);
    // The passer-by: 3 m in front of the follower and ASIDE to its right (about
    // 34° off its axis, well inside the 92° view), nearer than the forager and so
    // bigger in the picture, facing the follower like the forager.
    config.drones[2].start = Body::at([3.0, ASIDE, 0.0], std::f64::consts::PI);
    let sim = std::sync::Arc::new(Simulator::start(config).await.unwrap());
    let ip = |i: u32| IpAddr::V4(Ipv4Addr::from(u32::from(first) + i));
    let connect = |i| Drone::connect(DroneAddr::new(ip(i)), ConnectOptions::default());

    let text = format!(
        r#"
[reports]
dir = "{}"

[[drone]]
name = "alpha"
role = "forager"
address = "{}"

[[drone]]
name = "bravo"
role = "follower"
address = "{}"

[mission.one]
rounds = [{{ pattern = "triangle", message = "victim found" }}]
"#,
        common::scratch("swarm", "reports").display(),
        ip(0),
        ip(1)
    );
    let config = Config::parse(&text, Path::new("swarm.toml")).unwrap();
    let spec = MissionSpec::new(&config, "one", &config.missions["one"]).unwrap();

    // The passer-by takes off and sways left and right at its take-off height
    // (below the follower's eyes, so against the floor) for as long as the round
    // lasts: half a metre either side of its spot, swapping every 2 s, steered
    // ten times a second on its true position and speed (commanded flight has
    // no position hold, and a busy machine's late, coarse commands walked an
    // open-loop swing away).
    let passer = connect(2).await.unwrap();
    passer.takeoff().await.unwrap();
    let swept = std::sync::Arc::new(std::sync::Mutex::new((f64::MAX, f64::MIN)));
    let sway = {
        let (passer, sim, swept) = (passer.clone(), sim.clone(), swept.clone());
        tokio::spawn(async move {
            common::until(Duration::from_secs(20), || {
                sim.phase(2) == sim::firmware::Phase::Hovering
            })
            .await;
            let start = tokio::time::Instant::now();
            loop {
                let side = if (start.elapsed().as_secs() / 2).is_multiple_of(2) {
                    0.5
                } else {
                    -0.5
                };
                let body = sim.body(2);
                {
                    let mut swept = swept.lock().unwrap();
                    swept.0 = swept.0.min(body.position[1]);
                    swept.1 = swept.1.max(body.position[1]);
                }
                // It faces south (toward the follower): rolling right flies west.
                let error = body.position[1] - (ASIDE + side);
                let roll = (0.5 * error + 0.4 * body.velocity[1]).clamp(-0.4, 0.4);
                passer.move_by(roll as f32, 0.0, 0.0, 0.0).await.unwrap();
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        })
    };

    let forager = Member {
        name: "alpha".into(),
        drone: connect(0).await.unwrap(),
    };
    let follower = Member {
        name: "bravo".into(),
        drone: connect(1).await.unwrap(),
    };
    let (_directive, directives) = watch::channel(Directive::Fly);
    let (progress, _) = watch::channel(None);
    let summary = runner::run(spec, vec![forager, follower], directives, progress)
        .await
        .unwrap();
    sway.abort();
    passer.land().await.unwrap();

    let (west, east) = *swept.lock().unwrap();
    assert!(
        east - west > 0.6,
        "the passer-by hardly swayed: {west} to {east}"
    );
    let passer_moved = sim.body(2).position;
    assert!(
        passer_moved[2] > 0.5 && (passer_moved[1] - ASIDE).abs() < 1.5,
        "the passer-by flew where the follower sees it: {passer_moved:?}"
    );
    let round = &summary.rounds[0];
    assert_eq!(
        round.recognized,
        Some(Pattern::Triangle),
        "{round:#?}\n{}",
        common::event_trail(&round.dir)
    );
    assert_eq!(round.message.as_deref(), Some("victim found"));
}
