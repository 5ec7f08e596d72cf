//! The session against a small scripted drone, in virtual time.

use std::collections::VecDeque;

use super::*;
use crate::proto::at::{Numbered, parse_datagram};
use crate::proto::navdata::MajorState;
use crate::testing::ScriptedDrone;

const STEP: Duration = Duration::from_millis(1);

/// The session and the drone joined by a link that can be cut and delayed.
struct Harness {
    now: Instant,
    session: Session,
    drone: ScriptedDrone,
    nav_period: Duration,
    next_nav: Instant,
    latency: Duration,
    to_drone: VecDeque<(Instant, Transmit)>,
    to_client: VecDeque<(Instant, Vec<u8>)>,
    /// Drop traffic in each direction while set.
    cut_uplink: bool,
    cut_downlink: bool,
    events: Vec<Event>,
    /// Every AT datagram the session sent, in order.
    sent: Vec<Vec<u8>>,
}

impl Harness {
    fn new(drone: ScriptedDrone) -> Self {
        Self::with_config(drone, SessionConfig::default())
    }

    fn with_config(drone: ScriptedDrone, config: SessionConfig) -> Self {
        let now = Instant::now();
        Self {
            now,
            session: Session::new(config, now),
            drone,
            nav_period: Duration::from_millis(66),
            next_nav: now,
            latency: Duration::from_millis(2),
            to_drone: VecDeque::new(),
            to_client: VecDeque::new(),
            cut_uplink: false,
            cut_downlink: false,
            events: Vec::new(),
            sent: Vec::new(),
        }
    }

    fn run(&mut self, duration: Duration) {
        let end = self.now + duration;
        while self.now < end {
            self.now += STEP;
            self.step();
        }
    }

    /// Runs until `pred` holds on the events, or panics after `limit`.
    fn run_until(&mut self, limit: Duration, pred: impl Fn(&[Event]) -> bool) {
        let end = self.now + limit;
        while !pred(&self.events) {
            assert!(
                self.now < end,
                "condition not reached; events: {:?}",
                self.events
            );
            self.now += STEP;
            self.step();
        }
    }

    fn step(&mut self) {
        let now = self.now;
        while self.to_drone.front().is_some_and(|(at, _)| *at <= now) {
            let (_, t) = self.to_drone.pop_front().expect("checked");
            self.drone.handle(now, t);
        }
        while self.to_client.front().is_some_and(|(at, _)| *at <= now) {
            let (_, bytes) = self.to_client.pop_front().expect("checked");
            let _ = self.session.handle_navdata(now, &bytes);
        }
        if now >= self.next_nav {
            self.next_nav = now + self.nav_period;
            if let Some(bytes) = self.drone.navdata(now)
                && !self.cut_downlink
            {
                self.to_client.push_back((now + self.latency, bytes));
            }
        }
        if self.session.poll_timeout().is_some_and(|t| t <= now) {
            self.session.handle_timeout(now);
        }
        while let Some(t) = self.session.poll_transmit(now) {
            if t.port == Port::At {
                self.sent.push(t.payload.clone());
            }
            if !self.cut_uplink {
                self.to_drone.push_back((now + self.latency, t));
            }
        }
        while let Some(e) = self.session.poll_event() {
            self.events.push(e);
        }
    }

    fn connected(drone: ScriptedDrone) -> Self {
        let mut h = Self::new(drone);
        h.run_until(Duration::from_secs(2), |e| e.contains(&Event::Connected));
        h
    }

    /// Connected, flying, then an emergency raised and confirmed by the drone.
    fn in_emergency() -> Self {
        let mut h = Self::connected(ScriptedDrone::new());
        h.session.takeoff();
        h.run(Duration::from_millis(300));
        h.session.emergency(h.now);
        h.run_until(Duration::from_secs(2), |e| {
            e.contains(&Event::EmergencyChanged { emergency: true })
        });
        h
    }

    fn sent_commands(&self) -> Vec<Numbered> {
        self.sent
            .iter()
            .flat_map(|d| parse_datagram(d).expect("fits").map(|c| c.expect("parses")))
            .collect()
    }
}

fn has(events: &[Event], pred: impl Fn(&Event) -> bool) -> bool {
    events.iter().any(pred)
}

#[test]
fn handshake_switches_to_demo_navdata() {
    let h = Harness::connected(ScriptedDrone::new());
    assert!(h.session.is_ready());
    assert!(h.drone.state.contains(DroneState::NAVDATA_DEMO));
    assert!(!h.drone.state.contains(DroneState::NAVDATA_BOOTSTRAP));
    assert!(
        !h.drone.state.contains(DroneState::COMMAND),
        "the ACK was cleared with CTRL 5,0"
    );
    let names: Vec<_> = h
        .drone
        .received
        .iter()
        .map(|c| c.command.name().to_owned())
        .collect();
    let config = names
        .iter()
        .position(|n| n == "CONFIG")
        .expect("CONFIG sent");
    assert!(names[config..].contains(&"CTRL".to_owned()));
    assert_eq!(
        h.drone
            .config
            .get("general:navdata_demo")
            .map(String::as_str),
        Some("TRUE")
    );
    // A landed drone gets "landed" REFs, never a takeoff.
    assert!(h.drone.refs().all(|r| r == RefFlags::land()));
}

#[test]
fn full_navdata_mode_and_options_are_requested() {
    let config = SessionConfig {
        navdata_demo: false,
        navdata_options: Some(0x0FFF_FFFF),
        ..SessionConfig::default()
    };
    let mut h = Harness::with_config(ScriptedDrone::new(), config);
    h.run_until(Duration::from_secs(3), |e| e.contains(&Event::Connected));
    assert_eq!(
        h.drone
            .config
            .get("general:navdata_demo")
            .map(String::as_str),
        Some("FALSE")
    );
    assert_eq!(
        h.drone
            .config
            .get("general:navdata_options")
            .map(String::as_str),
        Some("268435455")
    );
}

#[test]
fn at_sequence_starts_at_one_and_strictly_increases() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.session.takeoff();
    h.run(Duration::from_millis(500));
    let seqs: Vec<u32> = h.sent_commands().iter().map(|c| c.seq).collect();
    assert_eq!(seqs[0], 1);
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{seqs:?}");
    assert_eq!(h.session.next_sequence(), *seqs.last().unwrap() + 1);
}

#[test]
fn latches_are_resent_every_tick() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.session.set_pcmd(Pcmd::progressive(0.1, -0.2, 0.0, 0.3));
    let before = h.sent.len();
    h.run(Duration::from_secs(1));
    let datagrams = h.sent.len() - before;
    // 30 ms ticks over one virtual second.
    assert!((33..=35).contains(&datagrams), "{datagrams} datagrams");
    let last = h.sent_commands();
    let pcmds: Vec<_> = last
        .iter()
        .rev()
        .take(10)
        .filter_map(|c| match c.command {
            AtCommand::Pcmd(p) => Some(p),
            _ => None,
        })
        .collect();
    assert!(pcmds.iter().all(|p| p.roll == 0.1 && p.yaw == 0.3));
}

#[test]
fn a_late_tick_is_counted_where_it_was_sent() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.run(Duration::from_secs(1));
    let steady = h.session.stats();
    assert!(
        (29_000..=31_000).contains(&steady.at_tick_gap_max_us),
        "{steady:?}"
    );
    assert_eq!(steady.at_late_ticks, 0);
    // The task that polls the session stalls for 120 ms: one late tick, then
    // the ticks resume at their rate rather than in a burst.
    h.now += Duration::from_millis(120);
    h.run(Duration::from_millis(300));
    let late = h.session.stats();
    assert_eq!(late.at_late_ticks, 1, "{late:?}");
    assert!(late.at_tick_gap_max_us >= 120_000, "{late:?}");
    assert!(h.session.last_tick_gap() < Duration::from_millis(35));
}

#[test]
fn commands_go_out_without_waiting_for_the_tick() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.run(Duration::from_millis(5));
    h.session.takeoff();
    let t = h
        .session
        .poll_transmit(h.now)
        .expect("takeoff is sent at once");
    let cmds: Vec<_> = parse_datagram(&t.payload)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(cmds[0].command, AtCommand::takeoff());
    assert!(
        h.session.poll_transmit(h.now).is_none(),
        "and not again before the tick"
    );
}

#[test]
fn config_ack_dance_reports_success() {
    let mut h = Harness::connected(ScriptedDrone::new());
    let id = h.session.set_config("control:altitude_max", "2000");
    h.run_until(Duration::from_secs(2), |e| {
        has(e, |e| *e == Event::ConfigAcked { id })
    });
    assert_eq!(
        h.drone
            .config
            .get("control:altitude_max")
            .map(String::as_str),
        Some("2000")
    );
    h.run(Duration::from_millis(300));
    assert!(!h.drone.state.contains(DroneState::COMMAND));
}

#[test]
fn one_config_in_flight_at_a_time() {
    let mut h = Harness::connected(ScriptedDrone::new());
    let ids: Vec<_> = (0..3)
        .map(|i| h.session.set_config("custom:key", &i.to_string()))
        .collect();
    h.run_until(Duration::from_secs(5), |e| {
        has(e, |e| *e == Event::ConfigAcked { id: ids[2] })
    });
    // Between two CONFIGs the drone always saw the ACK cleared.
    let mut in_flight = false;
    for c in &h.drone.received {
        match c.command {
            AtCommand::Config { .. } => {
                assert!(
                    !in_flight,
                    "a second CONFIG before the first was acknowledged"
                );
                in_flight = true;
            }
            AtCommand::Ctrl {
                mode: CtrlMode::Ack,
                ..
            } => in_flight = false,
            _ => {}
        }
    }
    let acked: Vec<_> = h
        .events
        .iter()
        .filter_map(|e| match e {
            Event::ConfigAcked { id } => Some(*id),
            _ => None,
        })
        .collect();
    assert_eq!(acked, ids, "completed in order");
}

#[test]
fn lost_ack_is_retried() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.drone.ignore_configs = 1;
    let id = h.session.set_config("control:outdoor", "TRUE");
    h.run_until(Duration::from_secs(3), |e| {
        has(e, |e| *e == Event::ConfigAcked { id })
    });
    assert_eq!(h.session.stats().config_retries, 1);
}

#[test]
fn config_without_ack_fails_after_its_attempts() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.drone.ignore_configs = u32::MAX;
    let id = h.session.set_config("control:outdoor", "TRUE");
    h.run_until(Duration::from_secs(5), |e| {
        has(e, |e| matches!(e, Event::ConfigFailed { .. }))
    });
    assert!(h.events.contains(&Event::ConfigFailed {
        id,
        failure: ConfigFailure::NoAck { attempts: 4 }
    }));
    // The next request still works once the drone answers again.
    h.drone.ignore_configs = 0;
    let next = h.session.set_config("control:outdoor", "FALSE");
    h.run_until(Duration::from_secs(2), |e| {
        has(e, |e| *e == Event::ConfigAcked { id: next })
    });
}

#[test]
fn invalid_config_text_fails_at_once() {
    let mut h = Harness::connected(ScriptedDrone::new());
    let id = h.session.set_config("bad\"key", "1");
    h.run(Duration::from_millis(50));
    assert!(has(
        &h.events,
        |e| matches!(e, Event::ConfigFailed { id: i, failure: ConfigFailure::Invalid(_) } if *i == id)
    ));
}

#[test]
fn stale_ack_is_cleared_before_a_new_config() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.drone.state.insert(DroneState::COMMAND);
    h.run(Duration::from_millis(200));
    let id = h.session.set_config("control:altitude_max", "1500");
    h.run_until(Duration::from_secs(3), |e| {
        has(e, |e| *e == Event::ConfigAcked { id })
    });
    let first_ctrl = h
        .drone
        .received
        .iter()
        .rposition(|c| matches!(c.command, AtCommand::Config { .. }));
    let before: Vec<_> = h.drone.received[..first_ctrl.unwrap()]
        .iter()
        .rev()
        .take(40)
        .collect();
    assert!(
        before.iter().any(|c| c.command == AtCommand::ack()),
        "CTRL 5,0 went first"
    );
}

#[test]
fn multiconfig_ids_precede_every_config_in_the_same_datagram() {
    let mut h = Harness::connected(ScriptedDrone::new());
    let ids = ConfigIds::generate("mrocs", "2.0", "tester", 0xABCD);
    let start = h.sent.len();
    let steps = h.session.activate_multiconfig(ids);
    let codec = h.session.set_config("video:video_codec", "131");
    h.run_until(Duration::from_secs(5), |e| {
        has(e, |e| *e == Event::ConfigAcked { id: codec })
    });
    for id in steps {
        assert!(h.events.contains(&Event::ConfigAcked { id }));
    }
    assert_eq!(
        h.drone.config.get("custom:session_id").map(String::as_str),
        Some("0000abcd")
    );
    for datagram in &h.sent[start..] {
        let cmds: Vec<_> = parse_datagram(datagram)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        for (i, c) in cmds.iter().enumerate() {
            if matches!(c.command, AtCommand::Config { .. }) {
                assert!(i > 0, "CONFIG_IDS must come first");
                assert_eq!(cmds[i - 1].command, AtCommand::ConfigIds(ids));
                assert_eq!(cmds[i - 1].seq + 1, c.seq);
            }
        }
    }
}

#[test]
fn config_dump_request_completes_on_the_dump() {
    let mut h = Harness::connected(ScriptedDrone::new());
    let id = h.session.request_config_dump();
    h.run(Duration::from_millis(10));
    assert!(h.drone.received.iter().any(|c| c.command
        == AtCommand::Ctrl {
            mode: CtrlMode::CfgGet,
            arg: 0
        }));
    h.session.config_dump_received(h.now);
    h.run(Duration::from_millis(1));
    assert!(h.events.contains(&Event::ConfigAcked { id }));
}

#[test]
fn watchdog_bit_gets_comwdg_and_renumbered_navdata_is_accepted() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.cut_uplink = true;
    h.run(Duration::from_millis(200));
    assert!(h.drone.state.contains(DroneState::COM_WATCHDOG));
    h.cut_uplink = false;
    let accepted = h.session.stats().navdata_accepted;
    h.run(Duration::from_millis(300));
    assert!(
        h.drone
            .received
            .iter()
            .any(|c| c.command == AtCommand::Comwdg)
    );
    assert!(!h.drone.state.contains(DroneState::COM_WATCHDOG));
    assert!(
        h.session.stats().navdata_accepted >= accepted + 3,
        "seq restarted at 1 and was taken"
    );
    assert_eq!(h.session.link(), LinkState::Up);
}

#[test]
fn reconnect_never_lands_a_flying_drone() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.session.takeoff();
    h.session.set_pcmd(Pcmd::progressive(0.0, -0.5, 0.0, 0.0));
    h.run(Duration::from_millis(500));
    assert!(h.drone.flying);
    let refs_before = h.drone.refs().count();
    h.cut_uplink = true;
    h.cut_downlink = true;
    h.run_until(Duration::from_secs(3), |e| e.contains(&Event::LinkLost));
    assert_eq!(h.session.pcmd(), Pcmd::HOVER, "blind: stop moving");
    h.run(Duration::from_millis(400));
    h.cut_uplink = false;
    h.cut_downlink = false;
    h.run_until(Duration::from_secs(3), |e| e.contains(&Event::LinkRegained));
    h.run(Duration::from_millis(500));
    assert!(h.drone.flying);
    assert!(
        h.drone
            .refs()
            .skip(refs_before)
            .all(|r| r.contains(RefFlags::TAKEOFF))
    );
    assert!(
        h.session.stats().wakeups >= 2,
        "the handshake was restarted"
    );
}

#[test]
fn a_new_session_keeps_an_already_flying_drone_in_the_air() {
    let mut h = Harness::connected(ScriptedDrone::flying());
    h.run(Duration::from_millis(300));
    assert!(h.drone.flying);
    assert!(h.drone.refs().count() > 5);
    assert!(h.drone.refs().all(|r| r == RefFlags::takeoff()));
}

#[test]
fn no_surprise_takeoff_after_the_drone_landed_on_its_own() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.session.takeoff();
    h.run(Duration::from_millis(300));
    h.cut_uplink = true;
    h.cut_downlink = true;
    h.run_until(Duration::from_secs(3), |e| e.contains(&Event::LinkLost));
    // The firmware lands after losing its ground station.
    h.drone.flying = false;
    h.drone.last_ref = None;
    h.cut_uplink = false;
    h.cut_downlink = false;
    let refs_before = h.drone.refs().count();
    h.run_until(Duration::from_secs(3), |e| e.contains(&Event::LinkRegained));
    h.run(Duration::from_millis(300));
    assert!(!h.drone.flying);
    // REFs still in flight from before the regain may carry the old latch; none after.
    let after: Vec<_> = h.drone.refs().skip(refs_before).collect();
    assert!(
        after
            .iter()
            .rev()
            .take(5)
            .all(|r| !r.contains(RefFlags::TAKEOFF)),
        "{after:?}"
    );
}

#[test]
fn takeoff_commanded_before_the_first_navdata_is_kept() {
    let mut h = Harness::new(ScriptedDrone::new());
    h.session.takeoff();
    h.run_until(Duration::from_secs(2), |e| e.contains(&Event::Connected));
    h.run(Duration::from_millis(200));
    assert!(h.drone.flying);
}

#[test]
fn emergency_cuts_and_reset_clears_without_restarting_motors() {
    let mut h = Harness::in_emergency();
    h.run(Duration::from_millis(200));
    assert!(!h.drone.flying);
    let last = h.drone.refs().last().unwrap();
    assert!(
        !last.contains(RefFlags::EMERGENCY),
        "the toggle is released once it took"
    );
    assert!(!last.contains(RefFlags::TAKEOFF));
    h.session.reset_emergency(h.now);
    h.run_until(Duration::from_secs(2), |e| {
        e.contains(&Event::EmergencyChanged { emergency: false })
    });
    h.run(Duration::from_millis(200));
    assert!(!h.drone.flying);
    assert!(!h.drone.state.contains(DroneState::EMERGENCY));
}

#[test]
fn flight_state_changes_are_reported() {
    let mut h = Harness::connected(ScriptedDrone::new());
    h.session.takeoff();
    h.run_until(Duration::from_secs(2), |e| {
        has(e, |e| matches!(e, Event::FlightStateChanged { to, .. } if to.major == MajorState::Hovering))
    });
}

#[test]
fn reordered_duplicate_and_malformed_navdata_are_dropped_and_counted() {
    let now = Instant::now();
    let mut session = Session::new(SessionConfig::default(), now);
    let packet = |seq| {
        Navdata {
            state: DroneState::NAVDATA_DEMO,
            sequence: seq,
            ..Navdata::default()
        }
        .to_bytes()
    };
    assert!(session.handle_navdata(now, &packet(10)).is_ok());
    assert!(session.handle_navdata(now, &packet(12)).is_ok());
    assert_eq!(
        session.handle_navdata(now, &packet(11)).unwrap_err(),
        Dropped::Stale { seq: 11, last: 12 }
    );
    assert!(session.handle_navdata(now, &packet(12)).is_err());
    assert!(matches!(
        session.handle_navdata(now, b"garbage!").unwrap_err(),
        Dropped::Malformed(_)
    ));
    let mut corrupt = packet(13);
    corrupt[9] ^= 1;
    assert!(matches!(
        session.handle_navdata(now, &corrupt).unwrap_err(),
        Dropped::Malformed(NavdataError::ChecksumMismatch { .. })
    ));
    let stats = session.stats();
    assert_eq!(
        (
            stats.navdata_accepted,
            stats.navdata_stale,
            stats.navdata_malformed
        ),
        (2, 2, 2)
    );
    assert_eq!(session.latest().unwrap().sequence, 12);
}

#[test]
fn reordering_link_delivers_in_order_only() {
    let mut h = Harness::connected(ScriptedDrone::new());
    // Hold packets back and deliver them newest first.
    h.cut_downlink = true;
    let mut held = Vec::new();
    for _ in 0..4 {
        h.run(h.nav_period);
        held.push(h.drone.navdata(h.now).unwrap());
    }
    h.cut_downlink = false;
    let mut accepted = Vec::new();
    for bytes in held.iter().rev() {
        if let Ok(nav) = h.session.handle_navdata(h.now, bytes) {
            accepted.push(nav.sequence);
        }
    }
    assert_eq!(accepted.len(), 1, "only the newest survives: {accepted:?}");
}

#[test]
fn wakeups_repeat_until_the_drone_answers() {
    let now = Instant::now();
    let mut session = Session::new(SessionConfig::default(), now);
    let mut wakeups = 0;
    let mut t = now;
    while t < now + Duration::from_secs(1) {
        while let Some(tx) = session.poll_transmit(t) {
            assert_eq!(
                tx.port,
                Port::Navdata,
                "nothing but wake-ups before the first navdata"
            );
            assert_eq!(tx.payload, Navdata::WAKE_UP);
            wakeups += 1;
        }
        t = session.poll_timeout().expect("a wake-up is always pending");
        session.handle_timeout(t);
    }
    assert_eq!(wakeups, 4);
}

#[test]
fn asking_twice_for_an_emergency_cuts_once() {
    let mut h = Harness::new(ScriptedDrone::new());
    h.run_until(Duration::from_secs(2), |e| e.contains(&Event::Connected));
    h.session.takeoff();
    h.run(Duration::from_millis(300));
    assert!(h.drone.flying);
    // Two callers (an operator and a mission) at once, and one more after the bit
    // went out but before navdata confirmed it: still one rising edge, so the
    // drone stays cut rather than being reset.
    h.session.emergency(h.now);
    h.session.emergency(h.now);
    while !h.drone.refs().any(|r| r.contains(RefFlags::EMERGENCY)) {
        h.now += STEP;
        h.step();
    }
    let confirmed = |h: &Harness| {
        h.events
            .contains(&Event::EmergencyChanged { emergency: true })
    };
    assert!(!confirmed(&h), "too late to test the race");
    h.session.emergency(h.now);
    h.run_until(Duration::from_secs(2), |e| {
        e.contains(&Event::EmergencyChanged { emergency: true })
    });
    h.run(Duration::from_millis(300));
    assert!(h.drone.state.contains(DroneState::EMERGENCY));
    let refs: Vec<RefFlags> = h.drone.refs().collect();
    let rising = refs
        .windows(2)
        .filter(|w| !w[0].contains(RefFlags::EMERGENCY) && w[1].contains(RefFlags::EMERGENCY))
        .count();
    assert_eq!(rising, 1, "one toggle");
}

#[test]
fn a_reset_right_after_an_emergency_still_raises_bit_8_anew() {
    let mut h = Harness::in_emergency();
    // At once, before a tick has sent the bit clear: the firmware only toggles on a
    // rising edge, so the session must drop the bit for one REF first.
    h.session.reset_emergency(h.now);
    h.run_until(Duration::from_secs(2), |e| {
        e.contains(&Event::EmergencyChanged { emergency: false })
    });
}
