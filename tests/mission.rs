//! Forager and follower against the simulator over real sockets, in real time: the
//! forager dances, the follower films it, recognises the pattern live from the
//! decoded H.264 and decodes the message. No radio message passes between them.

#![allow(clippy::unwrap_used)]

use std::net::{IpAddr, Ipv4Addr};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use ardrone::video::{VideoClient, VideoOptions};
use ardrone::{ConnectOptions, Drone};
use mission::follower::{Follower, FollowerConfig, FollowerPhase, Report};
use mission::forager::{Command, Forager, ForagerConfig, Phase};
use mission::plan::{FlightPlan, Plane, Shape};
use sim::render::Environment;
use sim::{SimConfig, Simulator};
use vision::{Method, Pattern, Recognizer};

async fn fleet() -> Simulator {
    let IpAddr::V4(first) = ardrone::testing::unique_loopback_ip() else {
        unreachable!()
    };
    let o = first.octets();
    let first = Ipv4Addr::new(o[0], o[1], o[2].wrapping_add(150), 2 + (o[3] % 50) * 4);
    Simulator::start(SimConfig::fleet(2, first, Environment::Indoor, 11))
        .await
        .unwrap()
}

async fn apply(drone: &Drone, commands: Vec<Command>) {
    for c in commands {
        let _ = match c {
            Command::Takeoff => drone.takeoff().await,
            Command::Land => drone.land().await,
            Command::Hover => drone.hover().await,
            Command::Move(p) => drone.move_by(p.roll, p.pitch, p.gaz, p.yaw).await,
            Command::Emergency => drone.emergency().await,
        };
    }
}

/// The newest navdata if it is newer than `last`.
fn fresh(drone: &Drone, last: &mut u32) -> Option<ardrone::proto::navdata::Navdata> {
    let nav = drone.telemetry().borrow().navdata.clone()?;
    (nav.sequence != *last).then(|| {
        *last = nav.sequence;
        nav
    })
}

/// One round: the forager dances `shape`, the follower reports what it saw.
async fn round(shape: Shape) -> Report {
    let sim = fleet().await;
    let forager_drone = Drone::connect(sim.addrs()[0], ConnectOptions::default())
        .await
        .unwrap();
    let follower_drone = Drone::connect(sim.addrs()[1], ConnectOptions::default())
        .await
        .unwrap();
    let plan = FlightPlan {
        shape,
        centre: [0.0, 0.0],
        // Low enough that the triangle's apex (+1.04 m) clears the 3 m ceiling.
        altitude: 1.7,
        speed: 0.5,
        laps: 1,
        vertex_hover: 1.0,
        // The forager faces the follower: in its frame the follower looks along 180°.
        plane: Plane::Vertical {
            facing_yaw_deg: 180.0,
        },
    };
    let mut forager = Forager::new(ForagerConfig::new(plan)).unwrap();
    let mut follower = Follower::new(FollowerConfig::default());
    // The follower's camera feeds the recogniser while it watches.
    let recognizer = Arc::new(Mutex::new(Recognizer::new(Method::Robust)));
    let watching = Arc::new(AtomicBool::new(false));
    // And records the whole round, as it arrives.
    let video = VideoClient::connect(sim.addrs()[1].video_addr(), VideoOptions::default()).unwrap();
    let recording = std::env::temp_dir().join(format!(
        "mrocs-mission-{}-{shape:?}.mp4",
        std::process::id()
    ));
    video.start_recording(recording).await.unwrap();
    let (stop, mut stopped) = tokio::sync::oneshot::channel::<()>();
    let feeder = {
        let (recognizer, watching) = (recognizer.clone(), watching.clone());
        let mut video = video;
        tokio::spawn(async move {
            loop {
                tokio::select! {
                    frame = video.next_frame() => {
                        let Some(frame) = frame else { break };
                        if watching.load(Ordering::Relaxed) {
                            recognizer.lock().unwrap().push(&frame.frame.image);
                        }
                    }
                    _ = &mut stopped => break,
                }
            }
            video.stop_recording().await.unwrap()
        })
    };
    let start = Instant::now();
    let (mut last_f, mut last_w) = (0, 0);
    let mut next_outcome = 0.0;
    while *follower.phase() != FollowerPhase::Landed || *forager.phase() != Phase::Landed {
        let t = start.elapsed().as_secs_f64();
        assert!(
            t < 120.0,
            "the round did not finish: forager {:?}, follower {:?}",
            forager.phase(),
            follower.phase()
        );
        let commands = forager.tick(t, fresh(&forager_drone, &mut last_f).as_ref());
        apply(&forager_drone, commands).await;
        let outcome = (follower.watching() && t >= next_outcome).then(|| {
            next_outcome = t + 0.5;
            recognizer.lock().unwrap().outcome()
        });
        let commands = follower.tick(
            t,
            fresh(&follower_drone, &mut last_w).as_ref(),
            outcome.as_ref(),
        );
        apply(&follower_drone, commands).await;
        watching.store(follower.watching(), Ordering::Relaxed);
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let _ = stop.send(());
    let recorded = feeder.await.unwrap();
    assert!(
        recorded.frames > 300,
        "the round was recorded: {recorded:?}"
    );
    assert!(std::fs::metadata(&recorded.mp4).unwrap().len() > 10_000);
    assert_eq!(forager.aborted(), None, "the forager's mission ran clean");
    follower.report().cloned().unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn the_follower_decodes_each_dance() {
    for (shape, pattern, message) in [
        (
            Shape::Triangle { side: 1.8 },
            Pattern::Triangle,
            "victim found",
        ),
        (
            Shape::Circle {
                radius: 0.8,
                clockwise: false,
            },
            Pattern::Circle,
            "area clear",
        ),
        (
            Shape::Rectangle {
                width: 2.0,
                height: 1.4,
            },
            Pattern::Rectangle,
            "return to base",
        ),
    ] {
        let report = round(shape).await;
        eprintln!("{shape:?}: {report:?}");
        assert_eq!(report.pattern, pattern, "{shape:?}: {report:?}");
        assert_eq!(report.message.as_deref(), Some(message));
    }
}
