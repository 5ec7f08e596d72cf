//! A scripted drone firmware, sans-IO: just enough of the AR.Drone's behaviour to
//! exercise a client (the handshake, the ACK bit, the watchdog bit, REF, navdata
//! numbering, the configuration dump). The simulator is the faithful one; this is
//! small enough to reason about in a test.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use crate::proto::at::{AtCommand, CtrlMode, Numbered, RefFlags, parse_datagram};
use crate::proto::config::ConfigDump;
use crate::proto::navdata::{ControlState, Demo, DroneState, MajorState, Navdata};
use crate::proto::session::{Port, Transmit};

/// Just enough firmware to exercise a client: the handshake, the ACK bit, the
/// watchdog bit, REF, navdata numbering, the configuration dump.
#[derive(Debug)]
pub struct ScriptedDrone {
    pub state: DroneState,
    pub nav_seq: u32,
    pub last_at_seq: u32,
    pub peer: bool,
    pub flying: bool,
    pub last_ref: Option<RefFlags>,
    pub last_command_at: Option<Instant>,
    pub config: HashMap<String, String>,
    /// Every accepted command, in order.
    pub received: Vec<Numbered>,
    /// Drop this many CONFIGs without acknowledging them.
    pub ignore_configs: u32,
    /// `CTRL 4` requests not yet answered on the control port.
    pub dump_requests: u32,
}

impl Default for ScriptedDrone {
    fn default() -> Self {
        Self::new()
    }
}

impl ScriptedDrone {
    pub fn new() -> Self {
        Self {
            state: DroneState::NAVDATA_BOOTSTRAP,
            nav_seq: 0,
            last_at_seq: 0,
            peer: false,
            flying: false,
            last_ref: None,
            last_command_at: None,
            config: HashMap::new(),
            received: Vec::new(),
            ignore_configs: 0,
            dump_requests: 0,
        }
    }

    pub fn flying() -> Self {
        let mut drone = Self::new();
        drone.flying = true;
        drone.state = DroneState::NAVDATA_DEMO | DroneState::FLY;
        drone
    }

    pub fn handle(&mut self, now: Instant, t: Transmit) {
        match t.port {
            Port::Navdata => self.peer = true,
            Port::At => self.handle_at(now, &t.payload),
        }
    }

    pub fn handle_at(&mut self, now: Instant, datagram: &[u8]) {
        for command in parse_datagram(datagram).expect("session datagrams fit") {
            let command = command.expect("session commands parse");
            if command.seq <= self.last_at_seq && command.seq != 1 {
                continue;
            }
            self.last_at_seq = command.seq;
            self.last_command_at = Some(now);
            match &command.command {
                AtCommand::Comwdg => self.state.remove(DroneState::COM_WATCHDOG),
                AtCommand::Ref(flags) => {
                    let rising = |bit| {
                        flags.contains(bit) && !self.last_ref.is_some_and(|l| l.contains(bit))
                    };
                    if rising(RefFlags::EMERGENCY) {
                        self.state.toggle(DroneState::EMERGENCY);
                        self.flying = false;
                    }
                    if !self.state.contains(DroneState::EMERGENCY) {
                        self.flying = flags.contains(RefFlags::TAKEOFF);
                    }
                    self.last_ref = Some(*flags);
                }
                AtCommand::Config { key, value } => {
                    if self.ignore_configs > 0 {
                        self.ignore_configs -= 1;
                    } else {
                        self.config.insert(key.to_string(), value.to_string());
                        if key.as_str() == "general:navdata_demo" {
                            self.state.remove(DroneState::NAVDATA_BOOTSTRAP);
                            self.state
                                .set(DroneState::NAVDATA_DEMO, value.as_str() == "TRUE");
                        }
                        self.state.insert(DroneState::COMMAND);
                    }
                }
                AtCommand::Ctrl {
                    mode: CtrlMode::Ack,
                    ..
                } => self.state.remove(DroneState::COMMAND),
                AtCommand::Ctrl {
                    mode: CtrlMode::CfgGet,
                    ..
                } => {
                    self.state.insert(DroneState::COMMAND);
                    self.dump_requests += 1;
                }
                _ => {}
            }
            self.received.push(command);
        }
    }

    /// The packet the drone sends now, if it knows where to.
    pub fn navdata(&mut self, now: Instant) -> Option<Vec<u8>> {
        if !self.peer {
            return None;
        }
        if self
            .last_command_at
            .is_some_and(|t| now - t > Duration::from_millis(50))
            && !self.state.contains(DroneState::COM_WATCHDOG)
        {
            // The firmware numbers navdata from 1 again after a watchdog event.
            self.state.insert(DroneState::COM_WATCHDOG);
            self.nav_seq = 0;
        }
        self.state.set(DroneState::FLY, self.flying);
        self.nav_seq += 1;
        let mut nav = Navdata {
            state: self.state,
            sequence: self.nav_seq,
            ..Navdata::default()
        };
        if !self.state.contains(DroneState::NAVDATA_BOOTSTRAP) {
            let major = if self.flying {
                MajorState::Hovering
            } else {
                MajorState::Landed
            };
            nav.options.demo = Some(Demo {
                ctrl_state: ControlState::new(major, 0).raw(),
                vbat_flying_percentage: 80,
                ..Demo::default()
            });
        }
        Some(nav.to_bytes())
    }

    pub fn refs(&self) -> impl Iterator<Item = RefFlags> + '_ {
        self.received.iter().filter_map(|c| match c.command {
            AtCommand::Ref(flags) => Some(flags),
            _ => None,
        })
    }

    /// The reply to one pending `CTRL 4`: the firmware's defaults with every CONFIG
    /// received applied, in wire form.
    pub fn take_dump(&mut self) -> Option<Vec<u8>> {
        if self.dump_requests == 0 {
            return None;
        }
        self.dump_requests -= 1;
        let mut dump = ConfigDump::defaults();
        for (key, value) in &self.config {
            dump.set_text(key, value);
        }
        Some(dump.to_wire())
    }

    /// Navdata at the firmware's rate for its mode: ~15 Hz demo, ~200 Hz full.
    pub fn navdata_period(&self) -> Duration {
        if self
            .state
            .intersects(DroneState::NAVDATA_DEMO | DroneState::NAVDATA_BOOTSTRAP)
        {
            Duration::from_millis(66)
        } else {
            Duration::from_millis(5)
        }
    }
}
