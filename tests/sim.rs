//! The driver flying the simulator over real loopback sockets: flight, config,
//! video that shows the other drone where its true position projects, every fault
//! injection, and two drones at once.

#![allow(clippy::unwrap_used)]

mod common;

use std::time::Duration;

use ardrone::proto::config::{ConfigIds, ConfigValue};
use ardrone::proto::navdata::DroneState;
use ardrone::proto::session::{Event, LinkState};
use ardrone::video::{VideoClient, VideoOptions};
use ardrone::{ConnectOptions, Drone};
use image::RgbImage;
use sim::camera::{Camera, Pose};
use sim::faults::{Faults, LinkFaults};
use sim::firmware::Phase;
use sim::render::{Environment, Imaging, changed_pixels, render};
use sim::{SimConfig, Simulator};

/// A fleet on addresses of its own (127.x.y.2 and up), so tests run in parallel.
async fn fleet(n: usize, video: bool) -> Simulator {
    let mut config = SimConfig::fleet(n, common::fleet_base(100), Environment::Indoor, 5);
    config.video = video;
    Simulator::start(config).await.unwrap()
}

async fn connect(sim: &Simulator, i: usize) -> Drone {
    Drone::connect(sim.addrs()[i], ConnectOptions::default())
        .await
        .unwrap()
}

async fn airborne(sim: &Simulator, drone: &Drone, i: usize) {
    drone.takeoff().await.unwrap();
    common::until(Duration::from_secs(10), || sim.phase(i) == Phase::Hovering).await;
}

// In virtual time (tokio's paused clock, which the simulator and the driver both
// keep): the 1.5 s of commanded flight are 1.5 simulated seconds however busy
// the machine is.
#[tokio::test(start_paused = true)]
async fn the_driver_flies_the_simulator() {
    let sim = fleet(1, false).await;
    let drone = connect(&sim, 0).await;
    airborne(&sim, &drone, 0).await;
    let z = sim.body(0).position[2];
    assert!((0.8..1.3).contains(&z), "hovering at {z} m");
    // Navdata agrees with the truth.
    let mut telemetry = drone.telemetry();
    telemetry.changed().await.unwrap();
    let altitude = telemetry
        .borrow()
        .navdata
        .as_ref()
        .unwrap()
        .options
        .demo
        .unwrap()
        .altitude;
    assert!((f64::from(altitude) / 1000.0 - sim.body(0).position[2]).abs() < 0.1);

    let start = sim.body(0).position;
    drone.move_by(0.0, -0.6, 0.0, 0.0).await.unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    drone.hover().await.unwrap();
    // 0.7 m in still air, the same to a centimetre or two from run to run (the
    // 5 ms step the command lands in), with the other core busy or not.
    let moved = sim.body(0).position[0] - start[0];
    assert!((0.6..0.8).contains(&moved), "flew forward {moved} m");
    common::until(Duration::from_secs(8), || {
        let v = sim.body(0).velocity;
        v[0].hypot(v[1]) < 0.15
    })
    .await;

    drone.land().await.unwrap();
    common::until(Duration::from_secs(8), || sim.phase(0) == Phase::Landed).await;
    assert_eq!(sim.body(0).position[2], 0.0);
}

#[tokio::test(start_paused = true)]
async fn config_ack_dump_multiconfig_and_emergency() {
    let sim = fleet(1, false).await;
    let drone = connect(&sim, 0).await;
    let dump = common::set_then_dump(
        &drone,
        "control:altitude_max",
        "2000",
        ConfigValue::Int(2000),
    )
    .await;
    assert_eq!(
        dump.get("general:num_version_soft"),
        Some(&ConfigValue::Text("2.4.8".into()))
    );
    // A USER key without multiconfig is acknowledged but not applied...
    let euler = "control:euler_angle_max";
    common::set_then_dump(&drone, euler, "0.3", ConfigValue::Float(0.20944)).await;
    // ...and applied once the ids are active.
    drone
        .activate_multiconfig(ConfigIds::generate("mrocs-test", "1", "pilot", 0x51))
        .await
        .unwrap();
    common::set_then_dump(&drone, euler, "0.3", ConfigValue::Float(0.3)).await;

    airborne(&sim, &drone, 0).await;
    drone.emergency().await.unwrap();
    common::until(Duration::from_secs(3), || sim.phase(0) == Phase::Emergency).await;
    common::until(Duration::from_secs(3), || sim.body(0).position[2] == 0.0).await;
    common::navdata_shows(&drone, DroneState::EMERGENCY, Duration::from_secs(2)).await;
    drone.reset_emergency().await.unwrap();
    common::until(Duration::from_secs(3), || sim.phase(0) == Phase::Landed).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_follower_sees_the_forager_where_it_really_is() {
    let sim = fleet(2, true).await;
    let forager = connect(&sim, 0).await;
    airborne(&sim, &forager, 0).await;
    // Hold the forager east of centre so the check is not trivially at the middle.
    forager.move_by(-0.3, 0.0, 0.0, 0.0).await.unwrap();
    tokio::time::sleep(Duration::from_millis(1200)).await;
    forager.hover().await.unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;

    let mut video =
        VideoClient::connect(sim.addrs()[1].video_addr(), VideoOptions::default()).unwrap();
    let mut frame = None;
    for _ in 0..60 {
        frame = tokio::time::timeout(Duration::from_secs(5), video.next_frame())
            .await
            .unwrap();
    }
    let frame = frame.unwrap();
    let truth = sim.body(0);
    let follower = sim.body(1);
    // What the follower's camera sees without the forager, noise-free.
    let camera = Camera::ardrone_front();
    let pose = Pose::front_camera(&follower);
    let mut empty = RgbImage::new(1, 1);
    let scene = sim.with_world(|w| w.scene.clone());
    render(
        &camera,
        &scene,
        &pose,
        &[],
        &Imaging {
            exposure: 1.0,
            noise: 0.0,
            ..Imaging::default()
        },
        &mut empty,
    );
    let (n, centroid) = changed_pixels(&frame.frame.image, &empty, 60);
    let expected = camera.project(pose.to_camera(truth.position)).unwrap();
    assert!(n > 100, "forager not visible: {n} pixels");
    let err = (centroid[0] - expected[0]).hypot(centroid[1] - expected[1]);
    // The forager moves a little between the frame and the truth sample.
    assert!(
        err < 25.0,
        "seen at {centroid:?}, truth projects to {expected:?} ({n} px)"
    );
    assert_eq!(video.stats().decode_errors, 0);
    // A new client is sent an IDR at once (a frame already in flight may precede it).
    assert!(
        video.stats().skipped_before_keyframe <= 2,
        "{:?}",
        video.stats()
    );
}

#[tokio::test(start_paused = true)]
async fn lossy_duplicating_reordering_corrupting_links_are_survived() {
    let sim = fleet(1, false).await;
    let impaired = LinkFaults {
        loss: 0.15,
        duplicate: 0.1,
        reorder: 0.1,
        delay: Duration::from_millis(15),
    };
    sim.set_faults(
        0,
        Faults {
            navdata: impaired,
            at: impaired,
            corrupt_checksum: 0.1,
            video_stall: false,
        },
    );
    let drone = connect(&sim, 0).await;
    drone
        .set_config("control:altitude_max", "2500")
        .await
        .unwrap();
    airborne(&sim, &drone, 0).await;
    common::until(Duration::from_secs(10), || {
        let stats = drone.telemetry().borrow().stats;
        stats.navdata_malformed > 0 && stats.navdata_stale > 0
    })
    .await;
    let stats = drone.telemetry().borrow().stats;
    assert!(
        stats.navdata_malformed > 0,
        "corrupt checksums were seen and dropped"
    );
    assert!(
        stats.navdata_stale > 0,
        "duplicates and reordering were seen and dropped"
    );
    assert_eq!(drone.telemetry().borrow().link, LinkState::Up);
    assert_eq!(sim.phase(0), Phase::Hovering);
    drone.land().await.unwrap();
    common::until(Duration::from_secs(10), || sim.phase(0) == Phase::Landed).await;
}

#[tokio::test(start_paused = true)]
async fn a_cut_link_loses_and_regains_without_landing() {
    let sim = fleet(1, false).await;
    let drone = connect(&sim, 0).await;
    let mut events = drone.events();
    airborne(&sim, &drone, 0).await;
    sim.cut_link(0, Duration::from_millis(1500));
    let seen = async {
        common::until_event(&mut events, Event::LinkLost).await;
        common::until_event(&mut events, Event::LinkRegained).await;
    };
    tokio::time::timeout(Duration::from_secs(6), seen)
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(sim.phase(0).airborne(), "still flying: {:?}", sim.phase(0));
}

#[tokio::test(start_paused = true)]
async fn a_long_cut_lands_the_drone_and_the_driver_does_not_take_off_again() {
    let sim = fleet(1, false).await;
    let drone = connect(&sim, 0).await;
    airborne(&sim, &drone, 0).await;
    // Longer than the firmware's 2 s com-lost plus its 3 s hover.
    sim.cut_link(0, Duration::from_secs(8));
    common::until(Duration::from_secs(12), || sim.phase(0) == Phase::Landed).await;
    let mut telemetry = drone.telemetry();
    let back = telemetry.wait_for(|t| t.link == LinkState::Up);
    tokio::time::timeout(Duration::from_secs(8), back)
        .await
        .unwrap()
        .unwrap();
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert_eq!(
        sim.phase(0),
        Phase::Landed,
        "no surprise take-off after the link came back"
    );
}

#[tokio::test(start_paused = true)]
async fn a_reboot_is_noticed_and_the_handshake_runs_again() {
    let sim = fleet(1, false).await;
    let drone = connect(&sim, 0).await;
    let mut events = drone.events();
    sim.reboot(0);
    tokio::time::timeout(
        Duration::from_secs(6),
        common::until_event(&mut events, Event::Connected),
    )
    .await
    .unwrap();
    let t = drone.telemetry().borrow().clone();
    assert!(t.ready);
    assert!(t.navdata.unwrap().state.contains(DroneState::NAVDATA_DEMO));
    drone
        .set_config("control:altitude_max", "2100")
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_video_stall_is_recovered_by_reconnecting() {
    let sim = fleet(1, true).await;
    let options = VideoOptions {
        stall_timeout: Duration::from_millis(700),
        ..VideoOptions::default()
    };
    let mut video = VideoClient::connect(sim.addrs()[0].video_addr(), options).unwrap();
    tokio::time::timeout(Duration::from_secs(5), video.next_frame())
        .await
        .unwrap()
        .unwrap();
    sim.set_faults(
        0,
        Faults {
            video_stall: true,
            ..Faults::default()
        },
    );
    tokio::time::sleep(Duration::from_millis(1500)).await;
    sim.set_faults(0, Faults::default());
    common::until(Duration::from_secs(6), || video.stats().connects >= 2).await;
    let before = video.stats().frames_decoded;
    common::until(Duration::from_secs(6), || {
        video.stats().frames_decoded > before + 10
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn two_drones_flown_at_once() {
    let sim = fleet(2, false).await;
    let (a, b) = (connect(&sim, 0).await, connect(&sim, 1).await);
    a.takeoff().await.unwrap();
    b.takeoff().await.unwrap();
    common::until(Duration::from_secs(10), || {
        sim.phase(0) == Phase::Hovering && sim.phase(1) == Phase::Hovering
    })
    .await;
    b.land().await.unwrap();
    common::until(Duration::from_secs(10), || sim.phase(1) == Phase::Landed).await;
    assert_eq!(
        sim.phase(0),
        Phase::Hovering,
        "commands reach only the drone addressed"
    );
    let (pa, pb) = (sim.body(0).position, sim.body(1).position);
    assert!(
        (pa[0] - pb[0]).abs() > 4.0,
        "they started 5 m apart and stayed apart"
    );
}

#[tokio::test(start_paused = true)]
async fn a_marked_place_is_logged_to_the_ground_truth_once_and_again_when_moved() {
    let path = common::scratch("sim-marker", "truth.csv");
    let mut config = SimConfig::fleet(1, common::fleet_base(100), Environment::Indoor, 5);
    config.video = false;
    config.truth_log = Some(path.clone());
    let sim = Simulator::start(config).await.unwrap();
    sim.mark("demo-round-1-target", [12.0, -3.5, 0.0]);
    tokio::time::sleep(Duration::from_millis(500)).await;
    sim.mark("demo-round-1-target", [12.0, 4.0, 0.0]);
    sim.mark("a,b\nc", [1.0, 1.0, 0.0]);
    tokio::time::sleep(Duration::from_millis(500)).await;
    drop(sim);
    let truth = std::fs::read_to_string(&path).unwrap();
    let markers: Vec<Vec<&str>> = truth
        .lines()
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f.get(1) == Some(&"marker"))
        .collect();
    assert_eq!(markers.len(), 3, "{truth:.400}");
    let at = |f: &Vec<&str>| (f[2].to_owned(), f[3].to_owned(), f[4].to_owned());
    assert_eq!(
        at(&markers[0]),
        (
            "demo-round-1-target".into(),
            "12.0000".into(),
            "-3.5000".into()
        )
    );
    assert_eq!(at(&markers[1]).2, "4.0000", "moved");
    assert_eq!(markers[2][2], "a_b_c", "one CSV field");
    assert!(markers.iter().all(|f| f.len() == 10 && f[9] == "Marker"));
    // The drones' rows go on beside.
    assert!(
        truth.lines().filter(|l| l.contains(",0,drone")).count() > 10,
        "{truth:.300}"
    );
}
