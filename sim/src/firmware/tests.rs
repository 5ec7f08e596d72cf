//! The real client session flying the simulated firmware, in virtual time.

use std::time::{Duration, Instant};

use ardrone::proto::at::{AtCommand, Pcmd, parse_datagram};
use ardrone::proto::config::{ConfigDump, ConfigIds, ConfigValue};
use ardrone::proto::navdata::{DroneState, MajorState, Navdata};
use ardrone::proto::session::{Event, SessionConfig};

use super::*;
use crate::dynamics::Weather;
use crate::virtual_drone::VirtualDrone as Rig;

/// The shared rig, with the firmware tests' own shortcuts.
trait Shortcuts {
    fn connected() -> Self;
    fn nav(&self) -> &Navdata;
    fn airborne(&mut self);
    fn config_acked(&mut self, key: &str, value: &str);
}

impl Shortcuts for Rig {
    fn connected() -> Self {
        let mut rig = Self::default();
        rig.run_until(Duration::from_secs(3), |r| {
            r.events.contains(&Event::Connected)
        });
        rig
    }

    fn nav(&self) -> &Navdata {
        self.session.latest().expect("navdata")
    }

    fn airborne(&mut self) {
        self.session.takeoff();
        self.run_until(Duration::from_secs(8), |r| {
            r.firmware.phase() == Phase::Hovering
        });
    }

    fn config_acked(&mut self, key: &str, value: &str) {
        let id = self.session.set_config(key, value);
        self.run_until(Duration::from_secs(3), |r| {
            r.events.contains(&Event::ConfigAcked { id })
        });
    }
}

#[test]
fn bootstrap_until_navdata_demo_then_demo_at_15_hz() {
    let mut rig = Rig::default();
    rig.firmware.wake_up(rig.now);
    let first = rig.firmware.poll_navdata(rig.now, &rig.body).unwrap();
    let nav = Navdata::decode(&first).unwrap();
    assert!(nav.state.contains(DroneState::NAVDATA_BOOTSTRAP));
    assert_eq!(nav.options.names().len(), 0, "header and checksum only");
    rig.run_until(Duration::from_secs(3), |r| {
        r.events.contains(&Event::Connected)
    });
    assert!(rig.nav().state.contains(DroneState::NAVDATA_DEMO));
    assert!(rig.nav().options.demo.is_some());
    let before = rig.firmware.stats().navdata_sent;
    rig.run(Duration::from_secs(2));
    let rate = (rig.firmware.stats().navdata_sent - before) as f64 / 2.0;
    assert!((14.0..=16.0).contains(&rate), "{rate} Hz");
}

#[test]
fn full_navdata_at_200_hz_with_every_option() {
    let session = SessionConfig {
        navdata_demo: false,
        ..SessionConfig::default()
    };
    let mut rig = Rig::new(FirmwareConfig::default(), session, 1);
    rig.run_until(Duration::from_secs(3), |r| {
        r.events.contains(&Event::Connected)
    });
    let before = rig.firmware.stats().navdata_sent;
    rig.run(Duration::from_secs(1));
    let rate = rig.firmware.stats().navdata_sent - before;
    assert!((190..=210).contains(&rate), "{rate} Hz");
    assert_eq!(rig.nav().options.names().len(), 28);
}

#[test]
fn takeoff_climbs_to_about_a_metre_and_hovers() {
    let mut rig = Rig::connected();
    rig.airborne();
    rig.run(Duration::from_secs(2));
    let z = rig.body.altitude();
    assert!((0.85..1.2).contains(&z), "{z} m");
    let demo = rig.nav().options.demo.unwrap();
    assert!((demo.altitude - (z * 1000.0) as i32).abs() < 60);
    assert_eq!(
        rig.nav().control_state().unwrap().major,
        MajorState::Hovering
    );
    assert!(rig.nav().state.contains(DroneState::FLY));
}

/// Pitch and roll while hovering for `seconds`: (standard deviation, mean, the
/// drift from where the hover began), degrees and metres.
fn hover_sway(rig: &mut Rig, seconds: u64) -> (f64, [f64; 2], f64) {
    let start = rig.body.position;
    let (mut sum, mut sum2, mut n) = ([0.0f64; 2], [0.0f64; 2], 0.0);
    for _ in 0..seconds * 200 {
        rig.step();
        for (k, a) in [rig.body.pitch, rig.body.roll].into_iter().enumerate() {
            sum[k] += a.to_degrees();
            sum2[k] += a.to_degrees().powi(2);
        }
        n += 1.0;
    }
    let mean = [sum[0] / n, sum[1] / n];
    let sd =
        ((sum2[0] / n - mean[0].powi(2)) + (sum2[1] / n - mean[1].powi(2))).sqrt() / 2f64.sqrt();
    let drift = (rig.body.position[0] - start[0]).hypot(rig.body.position[1] - start[1]);
    (sd, mean, drift)
}

#[test]
fn a_hovering_drone_sways_by_about_a_degree() {
    let mut rig = Rig::connected();
    rig.airborne();
    rig.run(Duration::from_secs(2));
    let (sd, mean, drift) = hover_sway(&mut rig, 30);
    assert!((0.5..1.5).contains(&sd), "sway {sd:.2}°");
    assert!(mean[0].abs() < 0.5 && mean[1].abs() < 0.5, "{mean:?}");
    assert!(drift < 1.0, "drifted {drift:.2} m");
    let mut still = Rig::new(
        FirmwareConfig {
            attitude_noise: 0.0,
            ..FirmwareConfig::default()
        },
        SessionConfig::default(),
        1,
    );
    still.run_until(Duration::from_secs(3), |r| {
        r.events.contains(&Event::Connected)
    });
    still.airborne();
    still.run(Duration::from_secs(2));
    assert!(
        hover_sway(&mut still, 10).0 < 0.3,
        "without it, nearly still"
    );
}

#[test]
fn hover_holds_against_a_gusty_wind() {
    let mut rig = Rig::connected();
    // 4 m/s from the west: it blows the drone east.
    rig.weather = Weather::blowing(4.0, -std::f64::consts::FRAC_PI_2);
    rig.airborne();
    rig.run(Duration::from_secs(10));
    let (sd, mean, drift) = hover_sway(&mut rig, 30);
    // Facing north, it rolls left (into the wind) by the few degrees the wind
    // needs, swings with the gusts, and stays put.
    assert!((-6.0..-2.0).contains(&mean[1]), "roll {:.2}°", mean[1]);
    assert!((1.0..3.5).contains(&sd), "gusts swing it by {sd:.2}°");
    assert!(drift < 1.0, "drifted {drift:.2} m");
}

#[test]
fn pcmd_moves_and_hover_brakes() {
    let mut rig = Rig::connected();
    rig.airborne();
    rig.session.set_pcmd(Pcmd::progressive(0.0, -0.5, 0.0, 0.0));
    rig.run(Duration::from_secs(2));
    assert_eq!(rig.firmware.phase(), Phase::Flying);
    assert!(
        rig.body.position[0] > 1.0,
        "moved forward: {:?}",
        rig.body.position
    );
    // Sideways only as far as a degree of turbulence takes it in 2 s.
    assert!(rig.body.position[1].abs() < 0.6, "{:?}", rig.body.position);
    let demo = rig.nav().options.demo.unwrap();
    assert!(
        demo.vx > 500.0,
        "body-frame forward speed in navdata: {}",
        demo.vx
    );
    rig.session.hover();
    rig.run(Duration::from_secs(6));
    assert_eq!(rig.firmware.phase(), Phase::Hovering);
    let speed = rig.body.velocity[0].hypot(rig.body.velocity[1]);
    assert!(speed < 0.2, "braked to {speed} m/s");
}

#[test]
fn yaw_turns_clockwise_and_gaz_climbs() {
    let mut rig = Rig::connected();
    rig.airborne();
    rig.session.set_pcmd(Pcmd::progressive(0.0, 0.0, 0.5, 0.5));
    rig.run(Duration::from_secs(1));
    assert!(rig.body.yaw > 0.5, "yaw {}", rig.body.yaw);
    assert!(rig.body.altitude() > 1.2);
    assert!(rig.nav().options.demo.unwrap().psi > 20_000.0);
}

#[test]
fn euler_angle_max_scales_pcmd() {
    let speed_with = |max: &str| {
        let mut rig = Rig::connected();
        // A USER key: it needs multiconfig.
        let steps = rig
            .session
            .activate_multiconfig(ConfigIds::generate("t", "1", "u", 7));
        rig.run_until(Duration::from_secs(5), |r| {
            r.events.contains(&Event::ConfigAcked { id: steps[2] })
        });
        rig.config_acked("control:euler_angle_max", max);
        rig.airborne();
        rig.session.set_pcmd(Pcmd::progressive(0.0, -1.0, 0.0, 0.0));
        rig.run(Duration::from_secs(2));
        rig.body.velocity[0]
    };
    let (slow, fast) = (speed_with("0.1"), speed_with("0.3"));
    assert!(fast > 2.0 * slow, "{slow} vs {fast}");
}

#[test]
fn altitude_max_is_a_ceiling() {
    let mut rig = Rig::connected();
    rig.config_acked("control:altitude_max", "1800");
    rig.airborne();
    rig.session.set_pcmd(Pcmd::progressive(0.0, 0.0, 1.0, 0.0));
    rig.run(Duration::from_secs(8));
    assert!(rig.body.altitude() < 1.9, "{}", rig.body.altitude());
}

#[test]
fn land_descends_to_the_ground() {
    let mut rig = Rig::connected();
    rig.airborne();
    rig.session.land();
    rig.run_until(Duration::from_secs(6), |r| {
        r.firmware.phase() == Phase::Landed
    });
    assert_eq!(rig.body.altitude(), 0.0);
    rig.run(Duration::from_millis(200));
    assert!(!rig.nav().state.contains(DroneState::FLY));
}

#[test]
fn emergency_cuts_the_motors_and_a_reset_lands() {
    let mut rig = Rig::connected();
    rig.airborne();
    rig.session.emergency(rig.now);
    rig.run_until(Duration::from_secs(2), |r| {
        r.firmware.phase() == Phase::Emergency
    });
    rig.run_until(Duration::from_secs(2), |r| r.body.on_ground());
    rig.run(Duration::from_millis(300));
    assert!(rig.nav().state.contains(DroneState::EMERGENCY));
    rig.session.reset_emergency(rig.now);
    rig.run_until(Duration::from_secs(2), |r| {
        r.firmware.phase() == Phase::Landed
    });
    rig.run(Duration::from_millis(300));
    assert!(!rig.nav().state.contains(DroneState::EMERGENCY));
    assert_eq!(
        rig.firmware.phase(),
        Phase::Landed,
        "no restart after the reset"
    );
}

#[test]
fn silence_sets_the_watchdog_then_com_lost_hover_then_landing() {
    let mut rig = Rig::connected();
    rig.airborne();
    rig.session.set_pcmd(Pcmd::progressive(0.0, -0.3, 0.0, 0.0));
    rig.run(Duration::from_millis(500));
    rig.mute_client = true;
    rig.run(Duration::from_millis(100));
    assert!(rig.firmware.state().contains(DroneState::COM_WATCHDOG));
    rig.run(Duration::from_millis(2000));
    assert!(rig.firmware.state().contains(DroneState::COM_LOST));
    assert_eq!(rig.firmware.phase(), Phase::Hovering, "stops flying blind");
    assert_eq!(rig.firmware.control_state().minor_name(), Some("LOST_COM"));
    rig.run_until(Duration::from_secs(6), |r| {
        r.firmware.phase() == Phase::Landing
    });
    rig.run_until(Duration::from_secs(6), |r| {
        r.firmware.phase() == Phase::Landed
    });
}

#[test]
fn at_sequence_rules_and_malformed_commands() {
    let mut fw = Firmware::new(FirmwareConfig::default(), Instant::now(), 1);
    let body = Body::default();
    let now = Instant::now();
    fw.handle_at(now, b"AT*REF=10,290718208\r", &body);
    assert_eq!(fw.phase(), Phase::TakingOff);
    // A lower sequence is ignored...
    fw.handle_at(now, b"AT*REF=5,290717696\r", &body);
    assert_eq!(fw.phase(), Phase::TakingOff);
    assert_eq!(fw.stats().at_stale, 1);
    // ...but 1 starts afresh.
    fw.handle_at(now, b"AT*REF=1,290717696\r", &body);
    assert_eq!(fw.phase(), Phase::Landing);
    fw.handle_at(now, b"AT*PCMD=2,1,zz\rAT*COMWDG=3\rgarbage\r", &body);
    assert_eq!(fw.stats().at_malformed, 2);
    assert_eq!(fw.stats().at_accepted, 3);
    fw.handle_at(now, &[b'A'; 1025], &body);
    assert_eq!(fw.stats().at_oversized, 1);
}

#[test]
fn config_ack_bit_and_dump() {
    let mut rig = Rig::connected();
    rig.config_acked("control:altitude_max", "2500");
    let id = rig.session.request_config_dump();
    rig.run(Duration::from_millis(300));
    let dump = rig.firmware.take_dump().expect("a dump was queued");
    rig.session.config_dump_received(rig.now);
    rig.run(Duration::from_millis(200));
    assert!(rig.events.contains(&Event::ConfigAcked { id }));
    let dump = ConfigDump::parse(&dump[..dump.len() - 1]).unwrap();
    assert_eq!(
        dump.get("control:altitude_max"),
        Some(&ConfigValue::Int(2500))
    );
    assert_eq!(
        dump.get("general:navdata_demo"),
        Some(&ConfigValue::Bool(true))
    );
    assert!(dump.len() >= 90, "the full key set: {}", dump.len());
    assert!(!rig.firmware.state().contains(DroneState::COMMAND));
}

#[test]
fn multiconfig_keys_need_matching_ids() {
    let mut rig = Rig::connected();
    // Without multiconfig a SESSION key is acknowledged but ignored.
    rig.config_acked("video:video_codec", "131");
    assert_eq!(
        rig.firmware.config().get("video:video_codec"),
        Some(&ConfigValue::Int(129))
    );
    assert_eq!(rig.firmware.stats().config_gated, 1);
    let ids = ConfigIds::generate("mrocs", "1.0", "pilot", 0xBEEF);
    let steps = rig.session.activate_multiconfig(ids);
    rig.run_until(Duration::from_secs(5), |r| {
        r.events.contains(&Event::ConfigAcked { id: steps[2] })
    });
    rig.config_acked("video:video_codec", "131");
    assert_eq!(
        rig.firmware.config().get("video:video_codec"),
        Some(&ConfigValue::Int(131))
    );
    // navdata_options is an APPLI key: honoured now.
    rig.config_acked(
        "general:navdata_options",
        &((1 << 0) | (1 << 2) | (1 << 10)).to_string(),
    );
    rig.run(Duration::from_millis(300));
    assert_eq!(
        rig.nav().options.names(),
        ["demo", "raw_measures", "altitude"]
    );
}

#[test]
fn flat_trim_only_when_landed() {
    let mut rig = Rig::connected();
    rig.session.send(AtCommand::Ftrim);
    rig.run(Duration::from_millis(50));
    assert_eq!(rig.firmware.stats().flat_trims, 1);
    rig.airborne();
    rig.session.send(AtCommand::Ftrim);
    rig.run(Duration::from_millis(50));
    assert_eq!(rig.firmware.stats().flat_trims, 1);
}

#[test]
fn low_battery_refuses_takeoff_and_critical_lands() {
    let mut rig = Rig::connected();
    rig.firmware.set_battery(15.0);
    rig.session.takeoff();
    rig.run(Duration::from_millis(500));
    assert_eq!(rig.firmware.phase(), Phase::Landed);
    assert!(rig.nav().state.contains(DroneState::VBAT_LOW));
    let mut rig = Rig::connected();
    rig.airborne();
    rig.firmware.set_battery(7.0);
    rig.run_until(Duration::from_secs(6), |r| {
        r.firmware.phase() == Phase::Landed
    });
}

#[test]
fn battery_drains_while_flying() {
    let mut rig = Rig::connected();
    rig.airborne();
    let before = rig.firmware.battery();
    rig.run(Duration::from_secs(10));
    let used = before - rig.firmware.battery();
    assert!((1.0..2.0).contains(&used), "{used} % in 10 s");
}

#[test]
fn deterministic_under_a_seed() {
    let trace = |seed| {
        let mut rig = Rig::new(FirmwareConfig::default(), SessionConfig::default(), seed);
        rig.run_until(Duration::from_secs(3), |r| {
            r.events.contains(&Event::Connected)
        });
        rig.airborne();
        rig.run(Duration::from_secs(5));
        rig.body.position
    };
    assert_eq!(trace(9), trace(9));
    assert_ne!(trace(9), trace(10), "the drift depends on the seed");
}

#[test]
fn reboot_returns_to_bootstrap_and_the_session_handshakes_again() {
    let mut rig = Rig::connected();
    rig.firmware.reboot(rig.now);
    rig.firmware.wake_up(rig.now);
    rig.run_until(Duration::from_secs(5), |r| {
        r.events.iter().filter(|e| **e == Event::Connected).count() >= 2
    });
    assert!(rig.nav().state.contains(DroneState::NAVDATA_DEMO));
    let _ = parse_datagram(b"");
}

#[test]
fn the_gaps_between_at_datagrams_are_counted_only_while_flying() {
    let mut rig = Rig::connected();
    // On the ground, however late the client is, nothing is counted.
    let body = rig.body;
    let now = rig.now;
    rig.firmware
        .handle_at(now + Duration::from_millis(500), b"", &body);
    assert_eq!(rig.firmware.stats().at_gaps_over_50ms, 0);
    assert_eq!(rig.firmware.stats().at_gap_max_us, 0);
    rig.airborne();
    rig.run(Duration::from_secs(1));
    // The session sends every 30 ms, well inside the limit.
    let steady = rig.firmware.stats();
    assert!(
        (25_000..=50_000).contains(&steady.at_gap_max_us),
        "{steady:?}"
    );
    assert_eq!(steady.at_gaps_over_50ms, 0);
    // A client that stalls for 80 ms shows once.
    let (body, now) = (rig.body, rig.now);
    rig.firmware
        .handle_at(now + Duration::from_millis(80), b"", &body);
    let late = rig.firmware.stats();
    assert_eq!(late.at_gaps_over_50ms, 1);
    assert!(late.at_gap_max_us >= 80_000, "{late:?}");
}
