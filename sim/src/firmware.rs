//! The simulated AR.Drone 2.0 firmware, sans-IO: AT commands in, navdata and
//! configuration dumps out, and the inner flight controller that turns the latched
//! REF / PCMD into set-points for the airframe.
//!
//! Behaviour follows `shared/docs/ardrone-protocol.md`: AT sequence rules, the ACK
//! bit, the 50 ms com-watchdog bit and the 2 s com-lost hover then landing, the REF
//! state machine (bit 9 by level, bit 8 by its rising edge), multiconfig gating,
//! navdata in bootstrap / demo / full modes with `navdata_options`, battery drain.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use ardrone::proto::at::{
    AtCommand, CtrlMode, MAX_DATAGRAM, Pcmd, PcmdFlags, RefFlags, parse_datagram,
};
use ardrone::proto::config::{Category, ConfigDump, ConfigIds, ConfigValue, key_info};
use ardrone::proto::navdata::{
    Altitude, ControlState, Demo, DroneState, EulerAngles, MajorState, Navdata, Options,
    PhysMeasures, Pwm, RawMeasures, References, Time, Wifi, Zimmu3000,
};

use crate::dynamics::{Body, Drift, Gains, SetPoint, Turbulence};
use crate::rng::Rng;

/// Tunables of the simulated firmware.
#[derive(Debug, Clone, PartialEq)]
pub struct FirmwareConfig {
    /// Demo navdata period (~15 Hz).
    pub demo_period: Duration,
    /// Full navdata period (~200 Hz).
    pub full_period: Duration,
    /// No command for this long sets COM_WATCHDOG (bit 30).
    pub watchdog_after: Duration,
    /// After COM_LOST, how long the drone hovers before landing on its own.
    pub land_after_com_lost: Duration,
    /// Battery use, percent per second, flying and idle.
    pub drain_flying: f64,
    pub drain_idle: f64,
    /// Battery level that sets VBAT_LOW and refuses take-off.
    pub battery_low: f64,
    /// Battery level at which an airborne drone lands by itself.
    pub battery_critical: f64,
    /// Starting battery, percent.
    pub battery_start: f64,
    pub takeoff_altitude: f64,
    pub takeoff_speed: f64,
    pub landing_speed: f64,
    pub gains: Gains,
    /// Velocity disturbance in hover (drift and noise, m/s).
    pub drift_small: f64,
    pub drift: f64,
    /// The airframe's attitude disturbance when flying (radians, standard
    /// deviation): a real AR.Drone 2.0 hovering indoors sways by about a degree.
    pub attitude_noise: f64,
}

impl Default for FirmwareConfig {
    fn default() -> Self {
        Self {
            demo_period: Duration::from_micros(66_667),
            full_period: Duration::from_millis(5),
            watchdog_after: Duration::from_millis(50),
            land_after_com_lost: Duration::from_secs(3),
            // About 12 minutes of flight and 2 hours idle on a full pack.
            drain_flying: 100.0 / 720.0,
            drain_idle: 100.0 / 7200.0,
            battery_low: 20.0,
            battery_critical: 8.0,
            battery_start: 100.0,
            takeoff_altitude: 1.0,
            takeoff_speed: 0.7,
            landing_speed: 0.5,
            gains: Gains::default(),
            drift_small: 0.05,
            drift: 0.03,
            attitude_noise: 1f64.to_radians(),
        }
    }
}

/// The flight phase the REF state machine is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Landed,
    TakingOff,
    Hovering,
    Flying,
    Landing,
    /// Motors cut until an emergency reset.
    Emergency,
}

impl Phase {
    pub fn airborne(self) -> bool {
        matches!(
            self,
            Self::TakingOff | Self::Hovering | Self::Flying | Self::Landing
        )
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum NavMode {
    Bootstrap,
    Demo,
    Full,
}

/// What the firmware counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FirmwareStats {
    pub at_accepted: u64,
    /// Commands whose sequence number was not after the last accepted one.
    pub at_stale: u64,
    pub at_malformed: u64,
    /// Datagrams over 1024 bytes, rejected whole.
    pub at_oversized: u64,
    /// CONFIGs of multiconfig keys ignored for want of matching ids.
    pub config_gated: u64,
    pub navdata_sent: u64,
    pub flat_trims: u64,
    /// The longest wait between two AT datagrams while flying, microseconds:
    /// how late the ground's control loop ran...
    pub at_gap_max_us: u64,
    /// ...and how many waits were over 50 ms (the client sends every 30 ms).
    pub at_gaps_over_50ms: u64,
}

/// One simulated drone's firmware.
#[derive(Debug)]
pub struct Firmware {
    cfg: FirmwareConfig,
    config: ConfigDump,
    active_ids: ConfigIds,
    pending_ids: Option<ConfigIds>,
    phase: Phase,
    ack: bool,
    watchdog: bool,
    nav_mode: NavMode,
    nav_seq: u32,
    next_navdata: Option<Instant>,
    last_at_seq: u32,
    last_command_at: Instant,
    /// When the last AT datagram came, for the gaps between them.
    last_datagram: Option<Instant>,
    com_lost_since: Option<Instant>,
    last_ref: RefFlags,
    pcmd: Pcmd,
    z_ref: f64,
    dumps: VecDeque<Vec<u8>>,
    battery: f64,
    boot: Instant,
    magneto_calib_until: Option<Instant>,
    stats: FirmwareStats,
    rng: Rng,
    drift: Drift,
    turbulence: Turbulence,
    /// The hover hold's integral of the ground velocity (body frame): what
    /// holds the drone against a steady wind, as the real one's bottom camera
    /// does.
    held: [f64; 2],
}

impl Firmware {
    pub fn new(cfg: FirmwareConfig, now: Instant, seed: u64) -> Self {
        let drift = Drift::new(cfg.drift_small, cfg.drift, 5.0);
        let turbulence = Turbulence::new(cfg.attitude_noise);
        let battery = cfg.battery_start;
        Self {
            cfg,
            config: ConfigDump::defaults(),
            active_ids: ConfigIds::DEFAULT,
            pending_ids: None,
            phase: Phase::Landed,
            ack: false,
            watchdog: false,
            nav_mode: NavMode::Bootstrap,
            nav_seq: 0,
            next_navdata: None,
            last_at_seq: 0,
            last_command_at: now,
            last_datagram: None,
            com_lost_since: None,
            last_ref: RefFlags::empty(),
            pcmd: Pcmd::HOVER,
            z_ref: 0.0,
            dumps: VecDeque::new(),
            battery,
            boot: now,
            magneto_calib_until: None,
            stats: FirmwareStats::default(),
            rng: Rng::new(seed),
            drift,
            turbulence,
            held: [0.0; 2],
        }
    }

    /// A power cycle: everything the firmware knew is gone; the airframe drops.
    pub fn reboot(&mut self, now: Instant) {
        let (cfg, battery) = (self.cfg.clone(), self.battery);
        let seed = self.rng.next_u64();
        *self = Self::new(cfg, now, seed);
        self.battery = battery;
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn battery(&self) -> f64 {
        self.battery
    }

    pub fn set_battery(&mut self, percent: f64) {
        self.battery = percent.clamp(0.0, 100.0);
    }

    pub fn stats(&self) -> FirmwareStats {
        self.stats
    }

    pub fn config(&self) -> &ConfigDump {
        &self.config
    }

    /// The LED animation currently configured (`leds:leds_anim` id), for rendering.
    pub fn led_animation(&self) -> u32 {
        match self.config.get("leds:leds_anim") {
            Some(ConfigValue::Text(t)) => t
                .split(',')
                .next()
                .and_then(|id| id.parse().ok())
                .unwrap_or(0),
            _ => 0,
        }
    }

    fn float_key(&self, key: &str, default: f64) -> f64 {
        match self.config.get(key) {
            Some(ConfigValue::Float(x)) => *x,
            Some(ConfigValue::Int(n)) => *n as f64,
            _ => default,
        }
    }

    fn euler_angle_max(&self) -> f64 {
        self.float_key("control:euler_angle_max", 0.209_44)
            .clamp(0.0, 0.52)
    }
    fn vz_max(&self) -> f64 {
        self.float_key("control:control_vz_max", 700.0)
            .clamp(200.0, 2000.0)
            / 1000.0
    }
    fn yaw_max(&self) -> f64 {
        self.float_key("control:control_yaw", 1.745)
            .clamp(0.7, 6.11)
    }
    fn altitude_max(&self) -> f64 {
        self.float_key("control:altitude_max", 3000.0) / 1000.0
    }
    fn com_lost_after(&self) -> Duration {
        Duration::from_secs_f64(self.float_key("general:com_watchdog", 2.0).max(0.1))
    }

    /// The `ardrone_state` word.
    pub fn state(&self) -> DroneState {
        let mut s = DroneState::VIDEO
            | DroneState::CAMERA
            | DroneState::ALTITUDE
            | DroneState::PIC_VERSION
            | DroneState::ATCODEC_THREAD_ON
            | DroneState::NAVDATA_THREAD_ON
            | DroneState::VIDEO_THREAD_ON
            | DroneState::ACQ_THREAD_ON;
        s.set(DroneState::FLY, self.phase.airborne());
        s.set(DroneState::COMMAND, self.ack);
        s.set(DroneState::COM_WATCHDOG, self.watchdog);
        s.set(DroneState::COM_LOST, self.com_lost_since.is_some());
        s.set(DroneState::VBAT_LOW, self.battery < self.cfg.battery_low);
        s.set(DroneState::EMERGENCY, self.phase == Phase::Emergency);
        s.set(DroneState::NAVDATA_DEMO, self.nav_mode == NavMode::Demo);
        s.set(
            DroneState::NAVDATA_BOOTSTRAP,
            self.nav_mode == NavMode::Bootstrap,
        );
        s
    }

    pub fn control_state(&self) -> ControlState {
        let lost_com = self.com_lost_since.is_some();
        match self.phase {
            Phase::Landed => ControlState::new(MajorState::Landed, 0),
            Phase::TakingOff => ControlState::new(MajorState::TakingOff, 1),
            Phase::Hovering if lost_com => ControlState::new(MajorState::Hovering, 8),
            Phase::Hovering if self.magneto_calib_until.is_some() => {
                ControlState::new(MajorState::Hovering, 12)
            }
            Phase::Hovering => ControlState::new(MajorState::Hovering, 0),
            Phase::Flying => ControlState::new(MajorState::Flying, 0),
            Phase::Landing => ControlState::new(MajorState::Landing, 0),
            Phase::Emergency => ControlState::new(MajorState::Default, 0),
        }
    }

    // ---- inputs -------------------------------------------------------------

    /// A datagram on the navdata port: the client wants navdata.
    pub fn wake_up(&mut self, now: Instant) {
        if self.next_navdata.is_none() {
            self.next_navdata = Some(now);
        }
    }

    /// A datagram on the AT port.
    pub fn handle_at(&mut self, now: Instant, datagram: &[u8], body: &Body) {
        if let Some(last) = self
            .last_datagram
            .replace(now)
            .filter(|_| self.phase.airborne())
        {
            let gap = now.saturating_duration_since(last);
            let us = u64::try_from(gap.as_micros()).unwrap_or(u64::MAX);
            self.stats.at_gap_max_us = self.stats.at_gap_max_us.max(us);
            if gap > Duration::from_millis(50) {
                self.stats.at_gaps_over_50ms += 1;
            }
        }
        if datagram.len() > MAX_DATAGRAM {
            self.stats.at_oversized += 1;
            return;
        }
        let Ok(commands) = parse_datagram(datagram) else {
            return;
        };
        for command in commands {
            let Ok(command) = command else {
                self.stats.at_malformed += 1;
                continue;
            };
            // Only a sequence after the last accepted one counts; 1 starts afresh.
            if command.seq <= self.last_at_seq && command.seq != 1 {
                self.stats.at_stale += 1;
                continue;
            }
            self.last_at_seq = command.seq;
            self.last_command_at = now;
            self.stats.at_accepted += 1;
            if self.com_lost_since.take().is_some() && self.phase == Phase::Hovering {
                self.z_ref = body.altitude();
            }
            self.apply(now, command.command, body);
        }
    }

    fn apply(&mut self, now: Instant, command: AtCommand, body: &Body) {
        match command {
            AtCommand::Ref(flags) => self.apply_ref(flags),
            AtCommand::Pcmd(p) => self.apply_pcmd(p, body),
            AtCommand::PcmdMag(m) => self.apply_pcmd(m.pcmd, body),
            AtCommand::Ftrim if self.phase == Phase::Landed => self.stats.flat_trims += 1,
            AtCommand::Ftrim => {}
            AtCommand::Calib { device: 0 } if self.phase.airborne() => {
                self.magneto_calib_until = Some(now + Duration::from_secs(3));
            }
            AtCommand::Calib { .. } => {}
            AtCommand::Comwdg => self.watchdog = false,
            AtCommand::ConfigIds(ids) => self.pending_ids = Some(ids),
            AtCommand::Config { key, value } => {
                let ids = self.pending_ids.take();
                self.apply_config(key.as_str(), value.as_str(), ids);
                self.ack = true;
            }
            AtCommand::Ctrl {
                mode: CtrlMode::Ack,
                ..
            } => self.ack = false,
            AtCommand::Ctrl {
                mode: CtrlMode::CfgGet,
                ..
            } => {
                self.dumps.push_back(self.config.to_wire());
                self.ack = true;
            }
            AtCommand::Ctrl {
                mode: CtrlMode::CustomCfgGet,
                ..
            } => {
                self.dumps.push_back(self.custom_listing());
                self.ack = true;
            }
            AtCommand::Ctrl { .. } => {}
            AtCommand::Led {
                animation,
                frequency,
                duration,
            } => {
                let value = format!(
                    "{},{},{duration}",
                    animation.id(),
                    frequency.to_bits() as i32
                );
                self.config.set_text("leds:leds_anim", &value);
            }
            AtCommand::Anim {
                animation,
                duration,
            } => {
                self.config.set_text(
                    "control:flight_anim",
                    &format!("{},{duration}", animation.id()),
                );
            }
            AtCommand::Raw { .. } => {}
        }
    }

    fn apply_ref(&mut self, flags: RefFlags) {
        let rising =
            flags.contains(RefFlags::EMERGENCY) && !self.last_ref.contains(RefFlags::EMERGENCY);
        self.last_ref = flags;
        if rising {
            // The emergency bit toggles: it cuts the motors, or resets an emergency.
            self.phase = if self.phase == Phase::Emergency {
                Phase::Landed
            } else {
                Phase::Emergency
            };
            return;
        }
        let takeoff = flags.contains(RefFlags::TAKEOFF);
        match self.phase {
            Phase::Landed if takeoff && self.battery >= self.cfg.battery_low => {
                self.phase = Phase::TakingOff;
            }
            Phase::TakingOff | Phase::Hovering | Phase::Flying if !takeoff => {
                self.phase = Phase::Landing;
            }
            _ => {}
        }
    }

    fn apply_pcmd(&mut self, pcmd: Pcmd, body: &Body) {
        self.pcmd = pcmd;
        let moving = pcmd.flags.contains(PcmdFlags::PROGRESSIVE);
        match self.phase {
            Phase::Hovering if moving => self.phase = Phase::Flying,
            Phase::Flying if !moving => {
                self.phase = Phase::Hovering;
                self.z_ref = body.altitude();
            }
            _ => {}
        }
    }

    fn apply_config(&mut self, key: &str, value: &str, ids: Option<ConfigIds>) {
        let category = key_info(key).map_or(Category::Common, |k| k.category);
        let ids_match = ids == Some(self.active_ids);
        let allowed = match category {
            Category::ReadOnly => false,
            Category::Common => true,
            Category::Session => ids_match && self.active_ids.session != 0,
            Category::User => ids_match && self.active_ids.profile != 0,
            Category::Application => ids_match && self.active_ids.application != 0,
        };
        if !allowed {
            self.stats.config_gated += 1;
            return;
        }
        let id = ConfigIds::parse_id(value);
        match (key, id) {
            ("custom:session_id", Some(id)) => self.active_ids.session = id,
            ("custom:profile_id", Some(id)) => self.active_ids.profile = id,
            ("custom:application_id", Some(id)) => self.active_ids.application = id,
            _ => {}
        }
        if key == "general:navdata_demo" {
            self.nav_mode = if value == "TRUE" {
                NavMode::Demo
            } else {
                NavMode::Full
            };
        }
        if key == "control:outdoor" {
            // The firmware copies the matching indoor_* / outdoor_* limits in.
            let prefix = if value == "TRUE" { "outdoor" } else { "indoor" };
            for limit in ["euler_angle_max", "control_vz_max", "control_yaw"] {
                if let Some(v) = self
                    .config
                    .get(&format!("control:{prefix}_{limit}"))
                    .cloned()
                {
                    self.config
                        .set_text(&format!("control:{limit}"), &v.to_string());
                }
            }
        }
        self.config.set_text(key, value);
    }

    /// The `CTRL 6` listing of the active ids.
    fn custom_listing(&self) -> Vec<u8> {
        let mut out = String::new();
        for (section, id) in [
            ("applis", self.active_ids.application),
            ("profiles", self.active_ids.profile),
            ("sessions", self.active_ids.session),
        ] {
            out.push_str(&format!("[{section}]\r"));
            if id != 0 {
                out.push_str(&format!("{},mrocs-sim\r", ConfigIds::format_id(id)));
            }
        }
        let mut bytes = out.into_bytes();
        bytes.push(0);
        bytes
    }

    /// The next pending reply for TCP 5559.
    pub fn take_dump(&mut self) -> Option<Vec<u8>> {
        self.dumps.pop_front()
    }

    // ---- time -----------------------------------------------------------------

    /// Advances the firmware and the airframe by `dt`, in still air.
    pub fn update(&mut self, now: Instant, dt: f64, body: &mut Body) {
        self.update_in(now, dt, body, [0.0; 2]);
    }

    /// Advances the firmware and the airframe by `dt`, in a wind of `wind`
    /// (m/s, north and east).
    pub fn update_in(&mut self, now: Instant, dt: f64, body: &mut Body, wind: [f64; 2]) {
        self.update_link(now, body);
        let airborne = self.phase.airborne();
        let drain = if airborne {
            self.cfg.drain_flying
        } else {
            self.cfg.drain_idle
        };
        self.battery = (self.battery - drain * dt).max(0.0);
        if airborne && self.battery < self.cfg.battery_critical && self.phase != Phase::Landing {
            self.phase = Phase::Landing;
        }
        if self.magneto_calib_until.is_some_and(|t| now >= t) {
            self.magneto_calib_until = None;
        }
        let t = now.duration_since(self.boot).as_secs_f64();
        let mut set = self.set_point(body, t, dt);
        if set.motors {
            let [p, r] = self.turbulence.step(dt, &mut self.rng);
            set.pitch += p;
            set.roll += r;
        }
        body.step_in(&self.cfg.gains, &set, wind, dt);
        match self.phase {
            Phase::TakingOff if body.altitude() >= self.cfg.takeoff_altitude => {
                self.phase = Phase::Hovering;
                self.z_ref = body.altitude();
            }
            Phase::Landing if body.on_ground() => {
                self.phase = Phase::Landed;
                body.position[2] = 0.0;
                body.velocity = [0.0; 3];
            }
            _ => {}
        }
    }

    fn update_link(&mut self, now: Instant, body: &Body) {
        let silent = now.saturating_duration_since(self.last_command_at);
        if silent > self.cfg.watchdog_after && !self.watchdog {
            self.watchdog = true;
            // The firmware numbers navdata from 1 again after a watchdog event.
            self.nav_seq = 0;
        }
        if silent > self.com_lost_after() {
            let since = *self.com_lost_since.get_or_insert(now);
            if self.phase == Phase::Flying {
                self.phase = Phase::Hovering;
                self.z_ref = body.altitude();
            }
            if self.phase.airborne()
                && self.phase != Phase::Landing
                && now.duration_since(since) >= self.cfg.land_after_com_lost
            {
                self.phase = Phase::Landing;
            }
        }
    }

    /// The inner loops: what the airframe should do in this phase.
    fn set_point(&mut self, body: &Body, t: f64, dt: f64) -> SetPoint {
        const HOVER_GAIN: f64 = 0.25;
        // The hold's integral gain (radians per metre drifted): enough to take
        // a steady wind out within a few seconds.
        const HOLD_GAIN: f64 = 0.12;
        const ALT_GAIN: f64 = 1.5;
        let tilt = self.euler_angle_max();
        let [v_fwd, v_right, _] = body.body_velocity();
        // Hold position: tilt against the velocity and against how far it has
        // drifted, plus a little drift of its own.
        let hold = |fw: &mut Self| {
            let [dx, dy] = fw.drift.sample(t, &mut fw.rng);
            let limit = tilt / HOLD_GAIN;
            fw.held = [
                (fw.held[0] + v_fwd * dt).clamp(-limit, limit),
                (fw.held[1] + v_right * dt).clamp(-limit, limit),
            ];
            let pitch = (HOVER_GAIN * (v_fwd - dx) + HOLD_GAIN * fw.held[0]).clamp(-tilt, tilt);
            let roll = (-HOVER_GAIN * (v_right - dy) - HOLD_GAIN * fw.held[1]).clamp(-tilt, tilt);
            (pitch, roll)
        };
        let climb_limit = |vz: f64, fw: &Self| {
            let ceiling = fw.altitude_max();
            if body.altitude() >= ceiling && vz > 0.0 {
                (ALT_GAIN * (ceiling - body.altitude())).min(0.0)
            } else {
                vz
            }
        };
        match self.phase {
            Phase::Landed | Phase::Emergency => SetPoint::default(),
            Phase::TakingOff => {
                let (pitch, roll) = hold(self);
                let vz = self.cfg.takeoff_speed.min(self.vz_max());
                SetPoint {
                    pitch,
                    roll,
                    vz,
                    yaw_rate: 0.0,
                    motors: true,
                }
            }
            Phase::Hovering => {
                let (pitch, roll) = hold(self);
                let vz = climb_limit(ALT_GAIN * (self.z_ref - body.altitude()), self);
                let yaw_rate = if self.magneto_calib_until.is_some() {
                    0.8
                } else {
                    0.0
                };
                SetPoint {
                    pitch,
                    roll,
                    vz,
                    yaw_rate,
                    motors: true,
                }
            }
            Phase::Flying => {
                // Commanded flight: the hold starts afresh next time.
                self.held = [0.0; 2];
                let p = self.pcmd;
                let gaz = f64::from(p.gaz).clamp(-1.0, 1.0);
                let vz = if gaz.abs() > 1e-3 {
                    self.z_ref = body.altitude();
                    gaz * self.vz_max()
                } else {
                    ALT_GAIN * (self.z_ref - body.altitude())
                };
                SetPoint {
                    pitch: f64::from(p.pitch).clamp(-1.0, 1.0) * tilt,
                    roll: f64::from(p.roll).clamp(-1.0, 1.0) * tilt,
                    vz: climb_limit(vz, self),
                    yaw_rate: f64::from(p.yaw).clamp(-1.0, 1.0) * self.yaw_max(),
                    motors: true,
                }
            }
            Phase::Landing => {
                let (pitch, roll) = hold(self);
                SetPoint {
                    pitch,
                    roll,
                    vz: -self.cfg.landing_speed,
                    yaw_rate: 0.0,
                    motors: true,
                }
            }
        }
    }

    // ---- outputs --------------------------------------------------------------

    /// The navdata packet due at `now`, if the client has asked for navdata.
    pub fn poll_navdata(&mut self, now: Instant, body: &Body) -> Option<Vec<u8>> {
        let due = self.next_navdata?;
        if now < due {
            return None;
        }
        let period = match self.nav_mode {
            NavMode::Full => self.cfg.full_period,
            NavMode::Bootstrap | NavMode::Demo => self.cfg.demo_period,
        };
        // Keep the rate; after a long pause, start again from now.
        let next = due + period;
        self.next_navdata = Some(if next <= now { now + period } else { next });
        self.nav_seq = self.nav_seq.wrapping_add(1);
        self.stats.navdata_sent += 1;
        Some(self.navdata(now, body).to_bytes())
    }

    /// When the next navdata packet is due.
    pub fn next_navdata_at(&self) -> Option<Instant> {
        self.next_navdata
    }

    fn navdata(&mut self, now: Instant, body: &Body) -> Navdata {
        let mut nav = Navdata {
            state: self.state(),
            sequence: self.nav_seq,
            vision_defined: 1,
            options: Options::default(),
        };
        let mask = match self.nav_mode {
            NavMode::Bootstrap => return nav,
            NavMode::Demo => match self.config.get("general:navdata_options") {
                Some(ConfigValue::Int(m)) => *m as u32 | 1,
                _ => 1,
            },
            NavMode::Full => u32::MAX,
        };
        let wants = |tag: u32| mask & (1 << tag) != 0;
        let noise = |rng: &mut Rng, sigma: f64| rng.gaussian(sigma);
        let [v_fwd, v_right, v_up] = body.body_velocity();
        let o = &mut nav.options;
        if wants(0) {
            o.demo = Some(Demo {
                ctrl_state: self.control_state().raw(),
                vbat_flying_percentage: self.battery.round() as u32,
                theta: (body.pitch.to_degrees() * 1000.0) as f32,
                phi: (body.roll.to_degrees() * 1000.0) as f32,
                psi: (body.yaw.to_degrees() * 1000.0) as f32,
                altitude: (body.altitude() * 1000.0).round() as i32,
                vx: (v_fwd * 1000.0 + noise(&mut self.rng, 5.0)) as f32,
                vy: (v_right * 1000.0 + noise(&mut self.rng, 5.0)) as f32,
                vz: (v_up * 1000.0) as f32,
                ..Demo::default()
            });
        }
        let uptime = now.duration_since(self.boot);
        if wants(1) {
            let time = (uptime.as_secs() as u32) << 21 | uptime.subsec_micros();
            o.time = Some(Time { time });
        }
        let vbat_mv = 10_500.0 + 18.0 * self.battery;
        if wants(2) {
            o.raw_measures = Some(RawMeasures {
                vbat_raw: vbat_mv as u32,
                alt_temp_raw: (body.altitude() * 1000.0) as i32,
                ..RawMeasures::default()
            });
        }
        if wants(3) {
            o.phys_measures = Some(PhysMeasures {
                accs_temp: 45.0,
                phys_accs: [0.0, 0.0, -1000.0],
                ..PhysMeasures::default()
            });
        }
        if wants(5) {
            o.euler_angles = Some(EulerAngles {
                theta_a: (body.pitch.to_degrees() * 1000.0) as f32,
                phi_a: (body.roll.to_degrees() * 1000.0) as f32,
            });
        }
        if wants(6) {
            o.references = Some(References {
                ui_seq: self.last_at_seq as i32,
                ..References::default()
            });
        }
        if wants(9) {
            let thrust = if self.phase.airborne() { 180 } else { 0 };
            o.pwm = Some(Pwm {
                motor1: thrust,
                motor2: thrust,
                motor3: thrust,
                motor4: thrust,
                ..Pwm::default()
            });
        }
        if wants(10) {
            let mm = (body.altitude() * 1000.0) as i32;
            o.altitude = Some(Altitude {
                altitude_vision: mm,
                altitude_raw: mm,
                altitude_ref: (self.z_ref * 1000.0) as i32,
                altitude_vz: (v_up * 1000.0) as f32,
                ..Altitude::default()
            });
        }
        if wants(26) {
            o.wifi = Some(Wifi { link_quality: 0 });
        }
        if wants(27) {
            o.zimmu_3000 = Some(Zimmu3000::default());
        }
        if self.nav_mode == NavMode::Full {
            // The remaining layouts, present as a full packet has them.
            o.gyros_offsets.get_or_insert_with(Default::default);
            o.trims.get_or_insert_with(Default::default);
            o.rc_references.get_or_insert_with(Default::default);
            o.vision_raw.get_or_insert_with(Default::default);
            o.vision_of.get_or_insert_with(Default::default);
            o.vision.get_or_insert_with(Default::default);
            o.vision_perf.get_or_insert_with(Default::default);
            o.trackers_send.get_or_insert_with(Default::default);
            o.vision_detect.get_or_insert_with(Default::default);
            o.watchdog.get_or_insert_with(Default::default);
            o.adc_data_frame.get_or_insert_with(Default::default);
            o.video_stream.get_or_insert_with(Default::default);
            o.games.get_or_insert_with(Default::default);
            o.pressure_raw.get_or_insert_with(Default::default);
            o.magneto.get_or_insert_with(Default::default);
            o.wind_speed.get_or_insert_with(Default::default);
            o.kalman_pressure.get_or_insert_with(Default::default);
            o.hdvideo_stream.get_or_insert_with(Default::default);
        }
        nav
    }
}

#[cfg(test)]
mod tests;
