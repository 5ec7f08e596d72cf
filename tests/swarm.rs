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

#[tokio::test(flavor = "multi_thread")]
async fn a_passing_drone_does_not_fool_the_follower() {
    let first = common::fleet_base(210);
    let mut config = SimConfig::fleet(3, first, Environment::Indoor, 11);
    // The passer-by: 3 m in front of the follower and 1.7 m to its right (about 30°
    // off its axis, well inside the 92° view), nearer than the forager and so
    // bigger in the picture, facing the follower like the forager.
    config.drones[2].start = Body::at([3.0, 1.7, 0.0], std::f64::consts::PI);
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
    let spec = MissionSpec::new(&config, "one", &config.missions["one"]);

    // The passer-by takes off and sways left and right at its take-off height
    // (below the follower's eyes, so against the floor) for as long as the round
    // lasts, each swing back toward its spot (commanded flight has no position
    // hold: open-loop swings would let the airframe's sway and a busy machine's
    // timing walk it away).
    let passer = connect(2).await.unwrap();
    passer.takeoff().await.unwrap();
    let sway = {
        let (passer, sim) = (passer.clone(), sim.clone());
        tokio::spawn(async move {
            tokio::time::sleep(Duration::from_secs(3)).await;
            loop {
                // It faces south (toward the follower): rolling right flies west.
                let roll = if sim.body(2).position[1] > 1.7 {
                    0.4
                } else {
                    -0.4
                };
                passer.move_by(roll, 0.0, 0.0, 0.0).await.unwrap();
                tokio::time::sleep(Duration::from_millis(1000)).await;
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
    let summary = runner::run(spec, forager, follower, directives, progress)
        .await
        .unwrap();
    sway.abort();
    passer.land().await.unwrap();

    let passer_moved = sim.body(2).position;
    assert!(
        passer_moved[2] > 0.5 && (passer_moved[1] - 1.7).abs() < 1.5,
        "the passer-by flew where the follower sees it: {passer_moved:?}"
    );
    let round = &summary.rounds[0];
    assert_eq!(round.recognized, Some(Pattern::Triangle), "{round:#?}");
    assert_eq!(round.message.as_deref(), Some("victim found"));
}
