//! The async driver against scripted drones on loopback sockets: handshake, config
//! ACK success and timeout, the config dump, reconnection without landing, several
//! drones at once, and video (awkward TCP splits, reconnects, slow consumers,
//! recording).

#![allow(clippy::unwrap_used)]

mod common;

use std::time::Duration;

use ardrone::proto::at::RefFlags;
use ardrone::proto::config::{ConfigIds, ConfigValue};
use ardrone::proto::navdata::DroneState;
use ardrone::proto::session::{ConfigFailure, Event, LinkState};
use ardrone::testing::{LoopbackDrone, frames_of, unique_loopback_ip};
use ardrone::video::{VideoClient, VideoOptions};
use ardrone::{ConnectOptions, Drone, DroneAddr, DroneError};

const PAVE: &[u8] = include_bytes!("fixtures/pave-68.bin");

async fn drone_and_client() -> (LoopbackDrone, Drone) {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let drone = Drone::connect(fake.addr, ConnectOptions::default())
        .await
        .unwrap();
    (fake, drone)
}

/// Waits until `fake` has taken in five more commands than it has now. The
/// client sends on a steady beat and loopback UDP keeps order, so whatever the
/// client sent before this call has arrived by then: a barrier, where a sleep
/// would guess.
async fn caught_up(fake: &LoopbackDrone) {
    let seen = fake.firmware().received.len();
    common::until(Duration::from_secs(5), || {
        fake.firmware().received.len() >= seen + 5
    })
    .await;
}

#[tokio::test]
async fn handshake_brings_the_link_up_in_demo_mode() {
    let (fake, drone) = drone_and_client().await;
    let t = drone.telemetry().borrow().clone();
    assert!(t.ready);
    assert_eq!(t.link, LinkState::Up);
    assert!(t.navdata.unwrap().state.contains(DroneState::NAVDATA_DEMO));
    assert!(fake.firmware().state.contains(DroneState::NAVDATA_DEMO));
    assert!(!fake.firmware().state.contains(DroneState::COMMAND));
}

#[tokio::test]
async fn no_answer_is_a_clear_error() {
    let addr = DroneAddr::new(unique_loopback_ip());
    let options = ConnectOptions {
        connect_timeout: Duration::from_millis(400),
        ..ConnectOptions::default()
    };
    let err = Drone::connect(addr, options).await.unwrap_err();
    assert!(matches!(err, DroneError::NoAnswer { .. }));
    assert!(err.to_string().contains("no navdata from"), "{err}");
}

#[tokio::test]
async fn config_set_waits_for_the_ack() {
    let (fake, drone) = drone_and_client().await;
    drone
        .set_config("control:altitude_max", "2500")
        .await
        .unwrap();
    assert_eq!(
        fake.firmware().config.get("control:altitude_max").unwrap(),
        "2500"
    );
}

#[tokio::test]
async fn navdata_without_a_completed_handshake_says_what_was_seen() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    // It answers, but never takes the CONFIG that switches on demo navdata.
    fake.firmware().ignore_configs = u32::MAX;
    let options = ConnectOptions {
        connect_timeout: Duration::from_millis(1500),
        ..ConnectOptions::default()
    };
    let err = Drone::connect(fake.addr, options).await.unwrap_err();
    assert!(matches!(err, DroneError::Handshake { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("sends navdata") && text.contains("never showed NAVDATA_DEMO"),
        "{text}"
    );
}

#[tokio::test]
async fn a_config_too_long_for_one_datagram_is_refused_not_sent() {
    let (fake, drone) = drone_and_client().await;
    let before = fake.firmware().received.len();
    let err = drone
        .set_config("custom:value", &"y".repeat(2000))
        .await
        .unwrap_err();
    assert!(matches!(err, DroneError::Refused { .. }), "{err}");
    assert!(err.to_string().contains("1024-byte"), "{err}");
    caught_up(&fake).await;
    let fw = fake.firmware();
    assert!(
        !fw.received[before..]
            .iter()
            .any(|c| c.command.name() == "CONFIG"),
        "nothing was sent"
    );
}

#[tokio::test]
async fn config_set_times_out_without_an_ack() {
    let (fake, drone) = drone_and_client().await;
    fake.firmware().ignore_configs = u32::MAX;
    let err = drone
        .set_config("control:outdoor", "TRUE")
        .await
        .unwrap_err();
    assert!(
        matches!(
            err,
            DroneError::Config {
                failure: ConfigFailure::NoAck { attempts: 4 },
                ..
            }
        ),
        "{err}"
    );
}

#[tokio::test]
async fn config_dump_reflects_what_was_set() {
    let (_fake, drone) = drone_and_client().await;
    let dump = common::set_then_dump(
        &drone,
        "control:altitude_max",
        "1800",
        ConfigValue::Int(1800),
    )
    .await;
    assert_eq!(
        dump.get("general:navdata_demo"),
        Some(&ConfigValue::Bool(true))
    );
    assert!(dump.len() > 50);
    // A second dump over the same connection works too.
    assert_eq!(drone.config().await.unwrap(), dump);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_control_port_that_never_answers_stalls_nothing_else() {
    // A listener whose one-connection backlog is full: the kernel drops further
    // SYNs, so a connect to it hangs (as to a drone gone quiet mid-handshake).
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.bind((fake.addr.ip, 0).into()).unwrap();
    let blackhole = socket.listen(1).unwrap();
    let port = blackhole.local_addr().unwrap().port();
    let mut queued = Vec::new();
    while let Ok(Ok(s)) = tokio::time::timeout(
        Duration::from_millis(200),
        tokio::net::TcpStream::connect((fake.addr.ip, port)),
    )
    .await
    {
        queued.push(s);
    }
    let addr = DroneAddr {
        control: port,
        ..fake.addr
    };
    let drone = Drone::connect(addr, ConnectOptions::default())
        .await
        .unwrap();
    let sequence = |d: &Drone| d.telemetry().borrow().navdata.as_ref().unwrap().sequence;
    let dumping = {
        let drone = drone.clone();
        tokio::spawn(async move { drone.config().await })
    };
    // The driver keeps reading navdata (and sending AT) while the connect hangs.
    let before = sequence(&drone);
    common::until(Duration::from_secs(5), || sequence(&drone) >= before + 5).await;
    assert!(!dumping.is_finished(), "the connect was still hanging");
    let err = dumping.await.unwrap().unwrap_err().to_string();
    assert!(
        err.contains(&format!("connecting to {}:{port}", fake.addr.ip)),
        "{err}"
    );
    drop(queued);
}

#[tokio::test]
async fn multiconfig_activation_completes() {
    let (fake, drone) = drone_and_client().await;
    let ids = ConfigIds::generate("mrocs", "1.0", "pilot", 0x1234_5678);
    drone.activate_multiconfig(ids).await.unwrap();
    drone.set_config("video:video_codec", "131").await.unwrap();
    let fw = fake.firmware();
    assert_eq!(fw.config.get("custom:session_id").unwrap(), "12345678");
    assert_eq!(fw.config.get("video:video_codec").unwrap(), "131");
}

#[tokio::test]
async fn reconnect_never_lands_a_flying_drone() {
    let (fake, drone) = drone_and_client().await;
    let mut events = drone.events();
    drone.takeoff().await.unwrap();
    common::until(Duration::from_secs(2), || fake.firmware().flying).await;
    let refs_before = fake.firmware().refs().count();
    {
        let mut k = fake.knobs();
        k.mute_navdata = true;
        k.drop_at = true;
    }
    tokio::time::timeout(
        Duration::from_secs(3),
        common::until_event(&mut events, Event::LinkLost),
    )
    .await
    .unwrap();
    assert_eq!(drone.telemetry().borrow().link, LinkState::Lost);
    {
        let mut k = fake.knobs();
        k.mute_navdata = false;
        k.drop_at = false;
    }
    tokio::time::timeout(
        Duration::from_secs(3),
        common::until_event(&mut events, Event::LinkRegained),
    )
    .await
    .unwrap();
    common::until(Duration::from_secs(2), || {
        fake.firmware().refs().count() > refs_before
    })
    .await;
    let fw = fake.firmware();
    assert!(fw.flying);
    assert!(
        fw.refs()
            .skip(refs_before)
            .all(|r| r.contains(RefFlags::TAKEOFF))
    );
    assert!(
        fw.refs().count() > refs_before,
        "REF resumed after the link came back"
    );
}

#[tokio::test]
async fn several_drones_at_once() {
    let mut fakes = Vec::new();
    for _ in 0..3 {
        fakes.push(
            LoopbackDrone::start(unique_loopback_ip(), Vec::new())
                .await
                .unwrap(),
        );
    }
    let connects = fakes
        .iter()
        .map(|f| Drone::connect(f.addr, ConnectOptions::default()));
    let drones: Vec<Drone> = futures_join_all(connects)
        .await
        .into_iter()
        .map(Result::unwrap)
        .collect();
    // Only the middle one takes off: commands reach exactly the drone addressed.
    drones[1].takeoff().await.unwrap();
    common::until(Duration::from_secs(2), || fakes[1].firmware().flying).await;
    caught_up(&fakes[0]).await;
    caught_up(&fakes[2]).await;
    assert!(!fakes[0].firmware().flying);
    assert!(!fakes[2].firmware().flying);
    for d in &drones {
        assert!(d.telemetry().borrow().ready);
    }
}

/// Joins futures without pulling in a futures crate.
async fn futures_join_all<F>(futures: impl IntoIterator<Item = F>) -> Vec<F::Output>
where
    F: std::future::Future + Send + 'static,
    F::Output: Send + 'static,
{
    let handles: Vec<_> = futures.into_iter().map(tokio::spawn).collect();
    let mut out = Vec::new();
    for h in handles {
        out.push(h.await.unwrap());
    }
    out
}

#[tokio::test]
async fn emergency_and_reset() {
    let (fake, drone) = drone_and_client().await;
    drone.takeoff().await.unwrap();
    common::until(Duration::from_secs(2), || fake.firmware().flying).await;
    drone.emergency().await.unwrap();
    // A reset applies to an emergency the client has seen in its navdata.
    common::navdata_shows(&drone, DroneState::EMERGENCY, Duration::from_secs(2)).await;
    assert!(!fake.firmware().flying);
    drone.reset_emergency().await.unwrap();
    common::until(Duration::from_secs(2), || {
        !fake.firmware().state.contains(DroneState::EMERGENCY)
    })
    .await;
    caught_up(&fake).await;
    assert!(
        !fake.firmware().flying,
        "a reset does not restart the motors"
    );
}

#[tokio::test]
async fn malformed_navdata_is_counted_and_dropped() {
    let (fake, drone) = drone_and_client().await;
    fake.knobs().corrupt_navdata = true;
    let mut telemetry = drone.telemetry();
    tokio::time::timeout(
        Duration::from_secs(3),
        telemetry.wait_for(|t| t.stats.navdata_malformed >= 5),
    )
    .await
    .unwrap()
    .unwrap();
    let t = drone.telemetry().borrow().clone();
    assert!(t.ready, "the link stays up on the good packets");
    assert_eq!(t.link, LinkState::Up);
}

fn video_client(fake: &LoopbackDrone) -> VideoClient {
    VideoClient::connect(fake.addr.video_addr(), VideoOptions::default()).unwrap()
}

#[tokio::test]
async fn video_decodes_a_stream_split_at_awkward_boundaries() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let mut video = video_client(&fake);
    let mut last = 0;
    for _ in 0..12 {
        let frame = tokio::time::timeout(Duration::from_secs(5), video.next_frame())
            .await
            .unwrap()
            .unwrap();
        assert_eq!(frame.frame.image.dimensions(), (640, 360));
        assert!(frame.frame.number > last, "frame numbers increase");
        last = frame.frame.number;
    }
    let stats = video.stats();
    assert_eq!(stats.garbage_bytes, 0);
    assert_eq!(stats.decode_errors, 0);
    assert!(stats.frames_decoded >= 12);
}

#[tokio::test]
async fn video_reconnects_when_the_stream_drops_or_stalls() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let options = VideoOptions {
        stall_timeout: Duration::from_millis(500),
        ..VideoOptions::default()
    };
    let mut video = VideoClient::connect(fake.addr.video_addr(), options).unwrap();
    tokio::time::timeout(Duration::from_secs(5), video.next_frame())
        .await
        .unwrap()
        .unwrap();
    fake.knobs().drop_video_connection = true;
    common::until(Duration::from_secs(5), || video.stats().connects >= 2).await;
    // Stalled until the client gives up on the silent connection and opens
    // another.
    fake.knobs().stall_video = true;
    common::until(Duration::from_secs(5), || video.stats().connects >= 3).await;
    fake.knobs().stall_video = false;
    let before = video.stats().frames_decoded;
    common::until(Duration::from_secs(5), || {
        video.stats().frames_decoded > before + 5
    })
    .await;
    assert!(video.next_frame().await.is_some());
}

#[tokio::test]
async fn a_slow_consumer_gets_the_newest_frame() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let mut video = video_client(&fake);
    let first = tokio::time::timeout(Duration::from_secs(5), video.next_frame())
        .await
        .unwrap()
        .unwrap();
    common::until(Duration::from_secs(5), || {
        video.stats().frames_decoded > first.index + 10
    })
    .await;
    let next = video.next_frame().await.unwrap();
    // Frames were decoded meanwhile; only the newest is handed over.
    assert!(
        next.index > first.index + 5,
        "{} then {}",
        first.index,
        next.index
    );
    assert!(video.stats().dropped_slow_consumer >= 5);
}

#[tokio::test]
async fn recording_writes_a_playable_mp4() {
    let fake = LoopbackDrone::start(unique_loopback_ip(), frames_of(PAVE))
        .await
        .unwrap();
    let options = VideoOptions {
        decode: false,
        ..VideoOptions::default()
    };
    let video = VideoClient::connect(fake.addr.video_addr(), options).unwrap();
    let mp4 = common::scratch("driver-rec", "flight.mp4");
    video.start_recording(mp4.clone()).await.unwrap();
    common::until(Duration::from_secs(5), || {
        video.stats().frames_received >= 30
    })
    .await;
    let recording = video.stop_recording().await.unwrap();
    assert!(recording.frames >= 30);
    assert!(
        (20.0..40.0).contains(&recording.fps),
        "fps {}",
        recording.fps
    );
    // Decode the MP4 back with FFmpeg: every recorded frame is there.
    let decoded = count_decodable_frames(&mp4);
    assert_eq!(decoded, recording.frames);
    assert_eq!(count_decodable_frames(&recording.raw), recording.frames);
}

fn count_decodable_frames(path: &std::path::Path) -> u64 {
    use ffmpeg_next as ffmpeg;
    ardrone::video::h264::init_ffmpeg().unwrap();
    let mut input = ffmpeg::format::input(&path).unwrap();
    let stream = input.streams().best(ffmpeg::media::Type::Video).unwrap();
    let index = stream.index();
    let mut decoder = ffmpeg::codec::context::Context::from_parameters(stream.parameters())
        .unwrap()
        .decoder()
        .video()
        .unwrap();
    let mut frame = ffmpeg::frame::Video::empty();
    let mut count = 0;
    for (s, packet) in input.packets() {
        if s.index() == index && decoder.send_packet(&packet).is_ok() {
            while decoder.receive_frame(&mut frame).is_ok() {
                count += 1;
            }
        }
    }
    let _ = decoder.send_eof();
    while decoder.receive_frame(&mut frame).is_ok() {
        count += 1;
    }
    count
}
