//! The client session: a deterministic state machine for one drone's control link,
//! in the style of `quinn-proto`. It owns no socket and reads no clock: the I/O
//! shell feeds it datagrams and the time (`handle_*`), and sends what it asks for
//! (`poll_*`).
//!
//! What it does:
//! - the navdata handshake: wake-up packet, `general:navdata_demo`, ACK, `CTRL 5,0`;
//! - CONFIG requests one at a time through the ACK dance, with retries and timeouts;
//! - REF and PCMD latched and re-sent every `at_interval`, numbered from 1;
//! - COMWDG when the drone reports its watchdog, link-lost / regained detection, and
//!   sequence resets after a watchdog event or silence;
//! - never a REF that lands a flying drone merely because the link came back.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::proto::at::{AtCommand, AtError, CtrlMode, DatagramWriter, Pcmd, RefFlags};
use crate::proto::config::ConfigIds;
use crate::proto::navdata::{ControlState, DroneState, Navdata, NavdataError};

/// Tunables, with the SDK's and the Developer Guide's values as defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionConfig {
    /// How often the latched REF and PCMD are re-sent (the DG's 30 ms).
    pub at_interval: Duration,
    /// Navdata silence after which the link counts as lost and the handshake restarts
    /// (the SDK's 1 s).
    pub navdata_timeout: Duration,
    /// How often the wake-up packet is re-sent while no navdata arrives.
    pub wakeup_interval: Duration,
    /// How long one CONFIG attempt waits for the ACK bit.
    pub config_timeout: Duration,
    /// Attempts per CONFIG request before it is reported failed.
    pub config_attempts: u32,
    /// How long an emergency toggle is held while waiting for the state to follow.
    pub emergency_hold: Duration,
    /// `true`: demo navdata at ~15 Hz; `false`: every option at ~200 Hz.
    pub navdata_demo: bool,
    /// `general:navdata_options` to request after the handshake, if any.
    pub navdata_options: Option<u32>,
    /// Multiconfig ids: when set, a `CONFIG_IDS` precedes every CONFIG.
    pub ids: Option<ConfigIds>,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            at_interval: Duration::from_millis(30),
            navdata_timeout: Duration::from_secs(1),
            wakeup_interval: Duration::from_millis(250),
            config_timeout: Duration::from_millis(500),
            config_attempts: 4,
            emergency_hold: Duration::from_secs(1),
            navdata_demo: true,
            navdata_options: None,
            ids: None,
        }
    }
}

/// Where a datagram goes: the drone's navdata port or its AT port (both UDP).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    Navdata,
    At,
}

/// A datagram to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transmit {
    pub port: Port,
    pub payload: Vec<u8>,
}

/// Identifies one configuration request in its completion event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RequestId(pub u64);

/// What a configuration request asks the drone to do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigAction {
    /// `CONFIG key value` (preceded by `CONFIG_IDS` under multiconfig).
    Set { key: String, value: String },
    /// `CTRL 4`: send the configuration dump on TCP 5559.
    Dump,
    /// `CTRL 6`: send the multiconfig id lists on TCP 5559.
    CustomDump,
}

/// Why a configuration request failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigFailure {
    #[error("no ACK from the drone after {attempts} attempts")]
    NoAck { attempts: u32 },
    #[error("the drone's ACK bit stayed set, so a new request could not be acknowledged")]
    AckStuck,
    #[error("invalid configuration text: {0}")]
    Invalid(#[from] AtError),
}

/// What the session reports to its owner.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Navdata flows in the requested mode: the handshake is complete.
    Connected,
    /// No valid navdata for `navdata_timeout`; the session keeps re-handshaking and
    /// keeps the drone's last flight command.
    LinkLost,
    LinkRegained,
    /// The drone restarted (it sent bootstrap navdata again after having left it).
    Rebooted,
    /// The control state (from the demo option) changed.
    FlightStateChanged {
        from: Option<ControlState>,
        to: ControlState,
    },
    EmergencyChanged {
        emergency: bool,
    },
    LowBatteryChanged {
        low: bool,
    },
    ConfigAcked {
        id: RequestId,
    },
    ConfigFailed {
        id: RequestId,
        failure: ConfigFailure,
    },
}

/// Why a navdata datagram was not used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Dropped {
    #[error("malformed navdata: {0}")]
    Malformed(#[from] NavdataError),
    #[error("stale navdata: sequence {seq} is not after {last}")]
    Stale { seq: u32, last: u32 },
}

/// Counters for the link, for status displays and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SessionStats {
    pub navdata_accepted: u64,
    pub navdata_malformed: u64,
    pub navdata_stale: u64,
    pub at_datagrams: u64,
    pub at_commands: u64,
    pub wakeups: u64,
    pub link_losses: u64,
    pub config_retries: u64,
    /// The longest time between two latched ticks sent (µs), and how many were
    /// over [`LATE_TICK`]: what this side did, whatever the network or the drone
    /// then made of it.
    pub at_tick_gap_max_us: u64,
    pub at_late_ticks: u64,
}

/// A tick this much after the one before it is late: the ticks are due every
/// `at_interval` (30 ms), so a gap over 50 ms is one missed, the bar the swarm's
/// scale goal sets.
pub const LATE_TICK: Duration = Duration::from_millis(50);

/// The link's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// No navdata yet.
    Connecting,
    Up,
    Lost,
}

/// The flight command the REF latch carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FlightIntent {
    /// Nothing known yet: no REF is sent before the first navdata shows the state.
    Unknown,
    Landed,
    Flying,
}

/// A pending emergency toggle, held until the state follows or the hold expires.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct EmergencyToggle {
    /// The EMERGENCY bit the toggle should produce.
    target: bool,
    until: Instant,
    /// A REF with bit 8 set has gone out for this toggle.
    rising_sent: bool,
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct ConfigRequest {
    id: RequestId,
    action: ConfigAction,
    /// Requests the session makes itself (the handshake) raise no events.
    internal: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AckPhase {
    /// The ACK bit was already set: `CTRL 5,0` first, then wait for it to clear.
    ClearingStale,
    /// The request was sent; waiting for the ACK bit.
    AwaitAck,
    /// Acknowledged; `CTRL 5,0` sent, waiting for the bit to clear.
    AwaitClear,
}

#[derive(Debug, Clone)]
struct ActiveConfig {
    request: ConfigRequest,
    phase: AckPhase,
    deadline: Instant,
    attempts: u32,
}

/// The control session with one drone.
#[derive(Debug)]
pub struct Session {
    config: SessionConfig,
    link: LinkState,
    /// Handshake finished since the last (re)connection.
    configured: bool,
    last_navdata_at: Option<Instant>,
    last_seq: Option<u32>,
    latest: Option<Navdata>,
    next_wakeup: Instant,
    next_tick: Instant,
    seq: u32,
    intent: FlightIntent,
    /// The intent was commanded while the link was not up: it wins over the resync.
    intent_set_offline: bool,
    ref_dirty: bool,
    pcmd: Pcmd,
    emergency_toggle: Option<EmergencyToggle>,
    /// The last REF sent: the firmware toggles on the rising edge of bit 8, so a new
    /// toggle right after another must first send the bit clear.
    last_ref_sent: Option<RefFlags>,
    /// When the latches last went out on a tick, and how long after the tick
    /// before it.
    last_tick_sent: Option<Instant>,
    last_tick_gap: Duration,
    /// One-shot command groups, in order; each group goes out in one datagram.
    outbox: VecDeque<Vec<AtCommand>>,
    configs: VecDeque<ConfigRequest>,
    active_config: Option<ActiveConfig>,
    next_request: u64,
    events: VecDeque<Event>,
    stats: SessionStats,
}

impl Session {
    pub fn new(config: SessionConfig, now: Instant) -> Self {
        Self {
            config,
            link: LinkState::Connecting,
            configured: false,
            last_navdata_at: None,
            last_seq: None,
            latest: None,
            next_wakeup: now,
            next_tick: now,
            seq: 1,
            intent: FlightIntent::Unknown,
            intent_set_offline: false,
            ref_dirty: false,
            pcmd: Pcmd::HOVER,
            emergency_toggle: None,
            last_ref_sent: None,
            last_tick_sent: None,
            last_tick_gap: Duration::ZERO,
            outbox: VecDeque::new(),
            configs: VecDeque::new(),
            active_config: None,
            next_request: 0,
            events: VecDeque::new(),
            stats: SessionStats::default(),
        }
    }

    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    pub fn link(&self) -> LinkState {
        self.link
    }

    /// The handshake is complete and the link is up.
    pub fn is_ready(&self) -> bool {
        self.link == LinkState::Up && self.configured
    }

    pub fn latest(&self) -> Option<&Navdata> {
        self.latest.as_ref()
    }

    /// The time between the last two ticks sent.
    pub fn last_tick_gap(&self) -> Duration {
        self.last_tick_gap
    }

    pub fn stats(&self) -> SessionStats {
        self.stats
    }

    /// The sequence number the next AT command will carry.
    pub fn next_sequence(&self) -> u32 {
        self.seq
    }

    fn drone_state(&self) -> DroneState {
        self.latest.as_ref().map(|n| n.state).unwrap_or_default()
    }

    // ---- commands ------------------------------------------------------------

    /// Take off (and stay flying): latches REF bit 9.
    pub fn takeoff(&mut self) {
        self.set_intent(FlightIntent::Flying);
    }

    pub fn land(&mut self) {
        self.pcmd = Pcmd::HOVER;
        self.set_intent(FlightIntent::Landed);
    }

    fn set_intent(&mut self, intent: FlightIntent) {
        self.intent = intent;
        self.intent_set_offline = self.link != LinkState::Up;
        self.ref_dirty = true;
    }

    /// Cut the motors now. The latch then says "landed", so that clearing the
    /// emergency later does not start the motors again.
    pub fn emergency(&mut self, now: Instant) {
        // Idempotent while the drone has not confirmed yet: a second toggle would
        // raise bit 8 again and the firmware would take it as a reset.
        if !self.drone_state().contains(DroneState::EMERGENCY) && !self.toggling_to(true) {
            self.toggle_emergency(true, now);
        }
        self.pcmd = Pcmd::HOVER;
        self.set_intent(FlightIntent::Landed);
    }

    /// Leave the emergency state (the drone stays landed).
    pub fn reset_emergency(&mut self, now: Instant) {
        if self.drone_state().contains(DroneState::EMERGENCY) && !self.toggling_to(false) {
            self.toggle_emergency(false, now);
            self.set_intent(FlightIntent::Landed);
        }
    }

    fn toggling_to(&self, target: bool) -> bool {
        self.emergency_toggle.is_some_and(|t| t.target == target)
    }

    fn toggle_emergency(&mut self, target: bool, now: Instant) {
        self.emergency_toggle = Some(EmergencyToggle {
            target,
            until: now + self.config.emergency_hold,
            rising_sent: false,
        });
        self.ref_dirty = true;
    }

    /// Latch a progressive command, re-sent every tick until changed.
    pub fn set_pcmd(&mut self, pcmd: Pcmd) {
        self.pcmd = pcmd;
    }

    pub fn hover(&mut self) {
        self.pcmd = Pcmd::HOVER;
    }

    pub fn pcmd(&self) -> Pcmd {
        self.pcmd
    }

    /// Queue a one-shot command (FTRIM, CALIB, an animation, a raw command, ...).
    /// REF and PCMD belong to their latches, CONFIG to [`Session::set_config`]; passing
    /// them here sends them once, outside those mechanisms.
    pub fn send(&mut self, command: AtCommand) {
        self.outbox.push_back(vec![command]);
    }

    /// Queue `CONFIG key value` through the ACK dance; completion arrives as
    /// [`Event::ConfigAcked`] or [`Event::ConfigFailed`] with the returned id.
    pub fn set_config(&mut self, key: &str, value: &str) -> RequestId {
        self.queue_config(
            ConfigAction::Set {
                key: key.into(),
                value: value.into(),
            },
            false,
        )
    }

    /// Ask for the configuration dump on TCP 5559 (the shell must have that
    /// connection open and report the dump's end with [`Session::config_dump_received`]).
    pub fn request_config_dump(&mut self) -> RequestId {
        self.queue_config(ConfigAction::Dump, false)
    }

    /// Ask for the multiconfig id lists on TCP 5559.
    pub fn request_custom_config_dump(&mut self) -> RequestId {
        self.queue_config(ConfigAction::CustomDump, false)
    }

    /// Switch on multiconfig: later CONFIGs carry these ids, and the activation
    /// sequence (session, profile, application) is queued now.
    pub fn activate_multiconfig(&mut self, ids: ConfigIds) -> [RequestId; 3] {
        self.config.ids = Some(ids);
        ids.activation()
            .map(|(key, value)| self.queue_config(ConfigAction::Set { key, value }, false))
    }

    fn queue_config(&mut self, action: ConfigAction, internal: bool) -> RequestId {
        let id = RequestId(self.next_request);
        self.next_request += 1;
        self.configs.push_back(ConfigRequest {
            id,
            action,
            internal,
        });
        id
    }

    /// The TCP 5559 reply to a dump request has fully arrived (its NUL was read).
    pub fn config_dump_received(&mut self, now: Instant) {
        let is_dump = self.active_config.as_ref().is_some_and(|a| {
            a.phase == AckPhase::AwaitAck
                && matches!(
                    a.request.action,
                    ConfigAction::Dump | ConfigAction::CustomDump
                )
        });
        if is_dump {
            self.config_acknowledged(now);
        }
    }

    // ---- inputs --------------------------------------------------------------

    /// A datagram from the navdata port. Returns the decoded packet if it was used.
    pub fn handle_navdata(&mut self, now: Instant, datagram: &[u8]) -> Result<&Navdata, Dropped> {
        let nav = match Navdata::decode(datagram) {
            Ok(nav) => nav,
            Err(e) => {
                self.stats.navdata_malformed += 1;
                return Err(e.into());
            }
        };
        if let Some(last) = self.last_seq
            && nav.sequence <= last
        {
            self.stats.navdata_stale += 1;
            return Err(Dropped::Stale {
                seq: nav.sequence,
                last,
            });
        }
        self.stats.navdata_accepted += 1;
        self.last_navdata_at = Some(now);
        // The drone numbers navdata from 1 again after a watchdog event.
        self.last_seq = if nav.state.contains(DroneState::COM_WATCHDOG) {
            None
        } else {
            Some(nav.sequence)
        };
        let previous = self.latest.replace(nav);
        self.observe(now, previous.as_ref());
        Ok(self.latest.as_ref().expect("just stored"))
    }

    /// Time has passed: check the link and the pending configuration's deadline.
    pub fn handle_timeout(&mut self, now: Instant) {
        if self.link == LinkState::Up
            && self
                .last_navdata_at
                .is_some_and(|t| now >= t + self.config.navdata_timeout)
        {
            self.link = LinkState::Lost;
            self.configured = false;
            self.last_seq = None;
            self.next_wakeup = now;
            self.stats.link_losses += 1;
            // Blind: stop any motion, but keep the flight latch (no landing).
            self.pcmd = Pcmd::HOVER;
            self.events.push_back(Event::LinkLost);
        }
        if let Some(t) = self.emergency_toggle
            && now >= t.until
        {
            self.emergency_toggle = None;
        }
        self.config_timeouts(now);
    }

    // ---- outputs -------------------------------------------------------------

    /// The next datagram to send, if any is due at `now`.
    pub fn poll_transmit(&mut self, now: Instant) -> Option<Transmit> {
        if self.link != LinkState::Up && now >= self.next_wakeup {
            self.next_wakeup = now + self.config.wakeup_interval;
            self.stats.wakeups += 1;
            return Some(Transmit {
                port: Port::Navdata,
                payload: Navdata::WAKE_UP.to_vec(),
            });
        }
        self.start_next_config(now);
        let latched = self.latched_commands();
        let tick_due = !latched.is_empty() && now >= self.next_tick;
        if self.outbox.is_empty() && !self.ref_dirty && !tick_due {
            return None;
        }
        let mut writer = DatagramWriter::new();
        while let Some(group) = self.outbox.front() {
            match writer.try_push(&mut self.seq, group) {
                Ok(true) => {
                    self.stats.at_commands += group.len() as u64;
                    self.outbox.pop_front();
                }
                Ok(false) => break,
                // Only a group too long for any datagram: it can never be sent.
                Err(_) => {
                    self.outbox.pop_front();
                }
            }
        }
        // The latches ride along when they fit, or in the next datagram otherwise.
        if !latched.is_empty() && writer.try_push(&mut self.seq, &latched) == Ok(true) {
            self.stats.at_commands += latched.len() as u64;
            if let Some(AtCommand::Ref(flags)) = latched.first() {
                self.last_ref_sent = Some(*flags);
                if let Some(toggle) = &mut self.emergency_toggle {
                    toggle.rising_sent |= flags.contains(RefFlags::EMERGENCY);
                }
            }
            self.ref_dirty = false;
            if tick_due {
                if let Some(last) = self.last_tick_sent.replace(now) {
                    let gap = now.saturating_duration_since(last);
                    self.last_tick_gap = gap;
                    let us = u64::try_from(gap.as_micros()).unwrap_or(u64::MAX);
                    self.stats.at_tick_gap_max_us = self.stats.at_tick_gap_max_us.max(us);
                    self.stats.at_late_ticks += u64::from(gap > LATE_TICK);
                }
                // A fixed rate: lateness in one wake-up must not push every later
                // tick back. After a long stall, start afresh rather than burst.
                self.next_tick += self.config.at_interval;
                if self.next_tick <= now {
                    self.next_tick = now + self.config.at_interval;
                }
            }
        }
        if writer.is_empty() {
            return None;
        }
        self.stats.at_datagrams += 1;
        Some(Transmit {
            port: Port::At,
            payload: writer.take(),
        })
    }

    /// When [`Session::handle_timeout`] or [`Session::poll_transmit`] next has work.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let mut earliest: Option<Instant> = None;
        let mut consider = |t: Instant| earliest = Some(earliest.map_or(t, |e| e.min(t)));
        if self.link != LinkState::Up {
            consider(self.next_wakeup);
        } else if let Some(t) = self.last_navdata_at {
            consider(t + self.config.navdata_timeout);
        }
        if self.intent != FlightIntent::Unknown {
            consider(self.next_tick);
        }
        if let Some(active) = &self.active_config {
            consider(active.deadline);
        }
        if let Some(t) = self.emergency_toggle {
            consider(t.until);
        }
        earliest
    }

    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    // ---- internals -----------------------------------------------------------

    /// REF and PCMD as latched now; empty until the drone's state is known.
    ///
    /// While the link is down REF is withheld unless the operator commanded it
    /// during the outage: the drone may have landed on its own, and a stale
    /// "flying" REF would take it off again. PCMD (hover) keeps its watchdog fed.
    fn latched_commands(&self) -> Vec<AtCommand> {
        let mut flags = match self.intent {
            FlightIntent::Unknown => return Vec::new(),
            FlightIntent::Landed => RefFlags::land(),
            FlightIntent::Flying => RefFlags::takeoff(),
        };
        let pcmd = AtCommand::Pcmd(self.pcmd);
        if let Some(toggle) = self.emergency_toggle {
            // Bit 8 rises once per toggle: if it is still up from a previous toggle,
            // this REF drops it and the next raises it.
            let bit_still_up = self
                .last_ref_sent
                .is_some_and(|r| r.contains(RefFlags::EMERGENCY))
                && !toggle.rising_sent;
            if !bit_still_up {
                flags |= RefFlags::EMERGENCY;
            }
        } else if self.link != LinkState::Up && !self.intent_set_offline {
            return vec![pcmd];
        }
        vec![AtCommand::Ref(flags), pcmd]
    }

    /// Reacts to a newly accepted packet (`self.latest`).
    fn observe(&mut self, now: Instant, previous: Option<&Navdata>) {
        let Some(nav) = &self.latest else { return };
        let state = nav.state;
        let control = nav.control_state();
        let before = previous.map(|p| p.state);

        match self.link {
            LinkState::Connecting => {}
            LinkState::Lost => self.events.push_back(Event::LinkRegained),
            LinkState::Up => {
                let was_bootstrap =
                    before.is_some_and(|s| s.contains(DroneState::NAVDATA_BOOTSTRAP));
                if state.contains(DroneState::NAVDATA_BOOTSTRAP)
                    && !was_bootstrap
                    && self.configured
                {
                    self.configured = false;
                    self.events.push_back(Event::Rebooted);
                }
            }
        }
        if self.link != LinkState::Up {
            self.link = LinkState::Up;
            self.configured = false;
            self.resync_intent(state);
        }

        if state.contains(DroneState::COM_WATCHDOG)
            && !state.contains(DroneState::NAVDATA_BOOTSTRAP)
            && !self.outbox.iter().any(|g| g == &[AtCommand::Comwdg])
        {
            self.outbox.push_back(vec![AtCommand::Comwdg]);
        }

        // A bit's new value if it changed; on the first packet, only if it is set.
        let transition = |bit: DroneState| {
            let now_set = state.contains(bit);
            (before.map_or(now_set, |b| b.contains(bit) != now_set)).then_some(now_set)
        };
        if let Some(emergency) = transition(DroneState::EMERGENCY) {
            self.events.push_back(Event::EmergencyChanged { emergency });
        }
        if let Some(low) = transition(DroneState::VBAT_LOW) {
            self.events.push_back(Event::LowBatteryChanged { low });
        }
        if let Some(to) = control {
            let from = previous.and_then(Navdata::control_state);
            if from.map(|f| f.major) != Some(to.major) {
                self.events
                    .push_back(Event::FlightStateChanged { from, to });
            }
        }
        if let Some(t) = self.emergency_toggle
            && state.contains(DroneState::EMERGENCY) == t.target
        {
            self.emergency_toggle = None;
        }

        self.advance_handshake(state);
        self.advance_config(now, state);
    }

    /// At (re)connection: take the drone's actual state where our latch has nothing
    /// better, and never send a surprise takeoff to a drone that landed on its own.
    /// A latched "landed" from an explicit command stays.
    fn resync_intent(&mut self, state: DroneState) {
        let flying = state.contains(DroneState::FLY);
        self.intent = match (self.intent, flying) {
            (intent, _) if self.intent_set_offline && intent != FlightIntent::Unknown => intent,
            (FlightIntent::Unknown, true) => FlightIntent::Flying,
            (FlightIntent::Unknown, false) => FlightIntent::Landed,
            (FlightIntent::Flying, false) => FlightIntent::Landed,
            (intent, _) => intent,
        };
        self.intent_set_offline = false;
        self.ref_dirty = true;
    }

    /// Queues the handshake's CONFIGs when the navdata mode is not the one wanted,
    /// and reports [`Event::Connected`] once it is.
    fn advance_handshake(&mut self, state: DroneState) {
        if self.configured {
            return;
        }
        let handshake_pending = self
            .configs
            .iter()
            .chain(self.active_config.as_ref().map(|a| &a.request))
            .any(|r| r.internal);
        if handshake_pending {
            return;
        }
        let bootstrap = state.contains(DroneState::NAVDATA_BOOTSTRAP);
        let demo = state.contains(DroneState::NAVDATA_DEMO);
        if bootstrap || demo != self.config.navdata_demo {
            let value = if self.config.navdata_demo {
                "TRUE"
            } else {
                "FALSE"
            };
            let set = ConfigAction::Set {
                key: "general:navdata_demo".into(),
                value: value.into(),
            };
            self.queue_internal_first(set);
            if let Some(mask) = self.config.navdata_options {
                let set = ConfigAction::Set {
                    key: "general:navdata_options".into(),
                    value: mask.to_string(),
                };
                self.queue_internal_after_handshake(set);
            }
            return;
        }
        self.configured = true;
        self.events.push_back(Event::Connected);
    }

    fn queue_internal_first(&mut self, action: ConfigAction) {
        let id = RequestId(self.next_request);
        self.next_request += 1;
        self.configs.push_front(ConfigRequest {
            id,
            action,
            internal: true,
        });
    }

    fn queue_internal_after_handshake(&mut self, action: ConfigAction) {
        let id = RequestId(self.next_request);
        self.next_request += 1;
        let at = self.configs.iter().take_while(|r| r.internal).count();
        self.configs.insert(
            at,
            ConfigRequest {
                id,
                action,
                internal: true,
            },
        );
    }

    fn start_next_config(&mut self, now: Instant) {
        if self.active_config.is_some() || self.link != LinkState::Up {
            return;
        }
        let Some(request) = self.configs.pop_front() else {
            return;
        };
        let ack_set = self.drone_state().contains(DroneState::COMMAND);
        let mut active = ActiveConfig {
            request,
            phase: if ack_set {
                AckPhase::ClearingStale
            } else {
                AckPhase::AwaitAck
            },
            deadline: now + self.config.config_timeout,
            attempts: 0,
        };
        if active.phase == AckPhase::ClearingStale {
            self.outbox.push_back(vec![AtCommand::ack()]);
        } else if let Err(failure) = self.send_config_attempt(&mut active) {
            self.finish_config(active.request, Err(failure));
            return;
        }
        self.active_config = Some(active);
    }

    /// Queues the request's command(s), counting an attempt.
    fn send_config_attempt(&mut self, active: &mut ActiveConfig) -> Result<(), ConfigFailure> {
        active.attempts += 1;
        if active.attempts > 1 {
            self.stats.config_retries += 1;
        }
        let group = match &active.request.action {
            ConfigAction::Set { key, value } => {
                let config = AtCommand::config(key, value)?;
                match self.config.ids {
                    Some(ids) => vec![AtCommand::ConfigIds(ids), config],
                    None => vec![config],
                }
            }
            ConfigAction::Dump => vec![AtCommand::Ctrl {
                mode: CtrlMode::CfgGet,
                arg: 0,
            }],
            ConfigAction::CustomDump => vec![AtCommand::Ctrl {
                mode: CtrlMode::CustomCfgGet,
                arg: 0,
            }],
        };
        self.outbox.push_back(group);
        Ok(())
    }

    fn advance_config(&mut self, now: Instant, state: DroneState) {
        let ack = state.contains(DroneState::COMMAND);
        let Some(active) = &self.active_config else {
            return;
        };
        match (active.phase, ack) {
            (AckPhase::ClearingStale, false) => {
                let mut active = self.active_config.take().expect("checked above");
                active.phase = AckPhase::AwaitAck;
                active.deadline = now + self.config.config_timeout;
                active.attempts = 0;
                match self.send_config_attempt(&mut active) {
                    Ok(()) => self.active_config = Some(active),
                    Err(failure) => self.finish_config(active.request, Err(failure)),
                }
            }
            (AckPhase::AwaitAck, true) => self.config_acknowledged(now),
            (AckPhase::AwaitClear, false) => self.active_config = None,
            _ => {}
        }
    }

    /// The drone acknowledged the active request: report it and clear the ACK.
    fn config_acknowledged(&mut self, now: Instant) {
        let Some(mut active) = self.active_config.take() else {
            return;
        };
        self.finish_config(active.request.clone(), Ok(()));
        self.outbox.push_back(vec![AtCommand::ack()]);
        active.phase = AckPhase::AwaitClear;
        active.deadline = now + self.config.config_timeout;
        active.attempts = 0;
        self.active_config = Some(active);
    }

    fn config_timeouts(&mut self, now: Instant) {
        let Some(active) = &self.active_config else {
            return;
        };
        if now < active.deadline {
            return;
        }
        let mut active = self.active_config.take().expect("checked above");
        let exhausted = active.attempts >= self.config.config_attempts;
        match active.phase {
            AckPhase::AwaitAck if exhausted => {
                let attempts = active.attempts;
                self.finish_config(active.request, Err(ConfigFailure::NoAck { attempts }));
                return;
            }
            AckPhase::AwaitAck => {
                if let Err(failure) = self.send_config_attempt(&mut active) {
                    self.finish_config(active.request, Err(failure));
                    return;
                }
            }
            AckPhase::ClearingStale if exhausted => {
                self.finish_config(active.request, Err(ConfigFailure::AckStuck));
                return;
            }
            // The request was acknowledged; the next one starts by clearing the bit.
            AckPhase::AwaitClear if exhausted => return,
            AckPhase::ClearingStale | AckPhase::AwaitClear => {
                active.attempts += 1;
                self.outbox.push_back(vec![AtCommand::ack()]);
            }
        }
        active.deadline = now + self.config.config_timeout;
        self.active_config = Some(active);
    }

    fn finish_config(&mut self, request: ConfigRequest, result: Result<(), ConfigFailure>) {
        if request.internal {
            return;
        }
        let id = request.id;
        self.events.push_back(match result {
            Ok(()) => Event::ConfigAcked { id },
            Err(failure) => Event::ConfigFailed { id, failure },
        });
    }
}

#[cfg(test)]
mod tests;
