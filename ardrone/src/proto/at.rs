//! AT commands (UDP 5556): a typed command set, the firmware's text encoding, and a
//! parser for the other direction (the simulator receives what a client sends).
//!
//! A command is `AT*NAME=<seq>[,args]\r`. Floats travel as the signed 32-bit integer
//! whose bits are the IEEE-754 single ([`float_arg`]). Several commands may share a
//! datagram of at most [`MAX_DATAGRAM`] bytes, but one is never split across two.

use std::fmt;
use std::io::Write as _;

use bitflags::bitflags;

use crate::proto::config::ConfigIds;

/// The firmware rejects a datagram longer than this, whole.
pub const MAX_DATAGRAM: usize = 1024;

bitflags! {
    /// `AT*REF` bits (`ARDRONE_UI_BIT_*` in the SDK's `config.h`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub struct RefFlags: u32 {
        /// In emergency: reset it. Otherwise: cut the motors.
        const EMERGENCY = 1 << 8;
        /// 1 = take off / stay flying, 0 = land.
        const TAKEOFF = 1 << 9;
        const TRIM_THETA = 1 << 18;
        const TRIM_PHI = 1 << 20;
        const TRIM_YAW = 1 << 22;
        const X = 1 << 24;
        const Y = 1 << 28;
        /// The bits the SDK always sets; bare values reportedly corrupt trims.
        const BASE = Self::TRIM_THETA.bits() | Self::TRIM_PHI.bits() | Self::TRIM_YAW.bits()
            | Self::X.bits() | Self::Y.bits();
        const _ = !0;
    }
}

impl RefFlags {
    /// `290717696`: land (or stay landed).
    pub const fn land() -> Self {
        Self::BASE
    }
    /// `290718208`: take off (or stay flying).
    pub const fn takeoff() -> Self {
        Self::BASE.union(Self::TAKEOFF)
    }
    /// `290717952`: the emergency toggle while landed.
    pub const fn emergency() -> Self {
        Self::BASE.union(Self::EMERGENCY)
    }
}

bitflags! {
    /// `AT*PCMD` flag field (`ARDRONE_PROGRESSIVE_CMD_*`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub struct PcmdFlags: u32 {
        /// 0 = hover and ignore the arguments.
        const PROGRESSIVE = 1 << 0;
        const COMBINED_YAW = 1 << 1;
        /// Absolute (magnetometer) control, with `PCMD_MAG`.
        const ABSOLUTE_CONTROL = 1 << 2;
        const _ = !0;
    }
}

/// A progressive command: fractions in `[-1, 1]` of the configured maxima
/// (`euler_angle_max`, `control_vz_max`, `control_yaw`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pcmd {
    pub flags: PcmdFlags,
    /// < 0 moves left.
    pub roll: f32,
    /// < 0 is nose down, i.e. forward.
    pub pitch: f32,
    /// > 0 climbs.
    pub gaz: f32,
    /// > 0 turns clockwise.
    pub yaw: f32,
}

impl Pcmd {
    /// `AT*PCMD=n,0,0,0,0,0`: the firmware holds position.
    pub const HOVER: Self = Self {
        flags: PcmdFlags::empty(),
        roll: 0.0,
        pitch: 0.0,
        gaz: 0.0,
        yaw: 0.0,
    };

    /// A progressive move; each axis is clamped to `[-1, 1]` and NaN becomes 0.
    pub fn progressive(roll: f32, pitch: f32, gaz: f32, yaw: f32) -> Self {
        let unit = |v: f32| if v.is_nan() { 0.0 } else { v.clamp(-1.0, 1.0) };
        Self {
            flags: PcmdFlags::PROGRESSIVE,
            roll: unit(roll),
            pitch: unit(pitch),
            gaz: unit(gaz),
            yaw: unit(yaw),
        }
    }

    pub fn is_hover(&self) -> bool {
        !self.flags.contains(PcmdFlags::PROGRESSIVE)
    }
}

/// `AT*PCMD_MAG`: a [`Pcmd`] plus the controller's heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcmdMag {
    pub pcmd: Pcmd,
    /// Controller heading, `[-1, 1]` = ±180°.
    pub psi: f32,
    pub psi_accuracy: f32,
}

/// `AT*CTRL` modes (`ARDRONE_*_CONTROL_MODE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CtrlMode {
    NoControl,
    ArdroneUpdate,
    PicUpdate,
    LogsGet,
    /// Send the configuration dump on TCP 5559.
    CfgGet,
    /// Acknowledge (clears the ACK state bit 6).
    Ack,
    /// Send the multiconfig id lists on TCP 5559.
    CustomCfgGet,
    Other(i32),
}

impl CtrlMode {
    pub fn code(self) -> i32 {
        match self {
            Self::NoControl => 0,
            Self::ArdroneUpdate => 1,
            Self::PicUpdate => 2,
            Self::LogsGet => 3,
            Self::CfgGet => 4,
            Self::Ack => 5,
            Self::CustomCfgGet => 6,
            Self::Other(n) => n,
        }
    }

    pub fn from_code(n: i32) -> Self {
        match n {
            0 => Self::NoControl,
            1 => Self::ArdroneUpdate,
            2 => Self::PicUpdate,
            3 => Self::LogsGet,
            4 => Self::CfgGet,
            5 => Self::Ack,
            6 => Self::CustomCfgGet,
            n => Self::Other(n),
        }
    }
}

/// Declares a firmware animation enum with its wire ids and default durations.
macro_rules! animations {
    ($(#[$meta:meta])* $name:ident, $unit:literal { $($variant:ident = $id:literal, $default:expr;)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name { $($variant = $id),* }

        impl $name {
            pub const ALL: &'static [Self] = &[$(Self::$variant),*];

            pub fn id(self) -> i32 {
                self as i32
            }

            pub fn from_id(id: i32) -> Option<Self> {
                Self::ALL.iter().copied().find(|a| a.id() == id)
            }

            #[doc = concat!("The firmware's default duration, in ", $unit, ".")]
            pub fn default_duration(self) -> u32 {
                match self { $(Self::$variant => $default),* }
            }
        }
    };
}

animations! {
    /// LED animations (`SC/led_animation.h`); default durations are one full cycle.
    LedAnimation, "milliseconds" {
        BlinkGreenRed = 0, 1000; BlinkGreen = 1, 1000; BlinkRed = 2, 1000;
        BlinkOrange = 3, 1000; SnakeGreenRed = 4, 1600; Fire = 5, 100; Standard = 6, 100;
        Red = 7, 100; Green = 8, 100; RedSnake = 9, 2000; Blank = 10, 100;
        RightMissile = 11, 1700; LeftMissile = 12, 1700; DoubleMissile = 13, 1700;
        FrontLeftGreenOthersRed = 14, 100; FrontRightGreenOthersRed = 15, 100;
        RearRightGreenOthersRed = 16, 100; RearLeftGreenOthersRed = 17, 100;
        LeftGreenRightRed = 18, 100; LeftRedRightGreen = 19, 100; BlinkStandard = 20, 1000;
    }
}

animations! {
    /// Flight animations (`anim_mayday_t`; durations from `MAYDAY_TIMEOUT`).
    FlightAnimation, "milliseconds" {
        PhiM30Deg = 0, 1000; Phi30Deg = 1, 1000; ThetaM30Deg = 2, 1000; Theta30Deg = 3, 1000;
        Theta20DegYaw200Deg = 4, 1000; Theta20DegYawM200Deg = 5, 1000; Turnaround = 6, 5000;
        TurnaroundGodown = 7, 5000; YawShake = 8, 2000; YawDance = 9, 5000; PhiDance = 10, 5000;
        ThetaDance = 11, 5000; VzDance = 12, 5000; Wave = 13, 5000; PhiThetaMixed = 14, 5000;
        DoublePhiThetaMixed = 15, 5000; FlipAhead = 16, 15; FlipBehind = 17, 15;
        FlipLeft = 18, 15; FlipRight = 19, 15;
    }
}

/// Text that can sit between the quotes of a CONFIG argument: no `"`, CR, LF or NUL,
/// which would break the command framing.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct AtString(String);

impl AtString {
    pub fn new(text: impl Into<String>) -> Result<Self, AtError> {
        let text = text.into();
        match text.chars().find(|c| matches!(c, '"' | '\r' | '\n' | '\0')) {
            Some(c) => Err(AtError::ForbiddenChar(c)),
            None => Ok(Self(text)),
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for AtString {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl TryFrom<&str> for AtString {
    type Error = AtError;
    fn try_from(s: &str) -> Result<Self, AtError> {
        Self::new(s)
    }
}

/// The name of a command outside the typed set: `[A-Z0-9_]+`, and not one of the
/// typed names (those must use their variant, so a parse gives back the same value).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RawName(String);

/// Every name the typed set covers.
const TYPED_NAMES: &[&str] = &[
    "REF",
    "PCMD",
    "PCMD_MAG",
    "FTRIM",
    "CALIB",
    "CONFIG",
    "CONFIG_IDS",
    "COMWDG",
    "CTRL",
    "LED",
    "ANIM",
];

impl RawName {
    pub fn new(name: impl Into<String>) -> Result<Self, AtError> {
        let name = name.into();
        let well_formed = !name.is_empty()
            && name
                .bytes()
                .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_');
        if !well_formed || TYPED_NAMES.contains(&name.as_str()) {
            return Err(AtError::BadName(name));
        }
        Ok(Self(name))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// The argument text of a raw command (after `<seq>,`): anything but CR, LF and NUL.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RawArgs(String);

impl RawArgs {
    pub fn new(text: impl Into<String>) -> Result<Self, AtError> {
        let text = text.into();
        match text.chars().find(|c| matches!(c, '\r' | '\n' | '\0')) {
            Some(c) => Err(AtError::ForbiddenChar(c)),
            None => Ok(Self(text)),
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// One AT command, without its sequence number (the sender numbers commands as it
/// sends them).
#[derive(Debug, Clone, PartialEq)]
pub enum AtCommand {
    Ref(RefFlags),
    Pcmd(Pcmd),
    PcmdMag(PcmdMag),
    /// Flat trim; the firmware accepts it only when landed.
    Ftrim,
    /// Calibrate a device in flight; 0 is the magnetometer.
    Calib {
        device: i32,
    },
    Config {
        key: AtString,
        value: AtString,
    },
    ConfigIds(ConfigIds),
    /// Reset the communication watchdog.
    Comwdg,
    Ctrl {
        mode: CtrlMode,
        arg: i32,
    },
    /// Deprecated by the firmware in favour of [`AtCommand::led_anim`].
    Led {
        animation: LedAnimation,
        frequency: f32,
        duration: i32,
    },
    /// Deprecated by the firmware in favour of [`AtCommand::flight_anim`].
    Anim {
        animation: FlightAnimation,
        duration: i32,
    },
    /// Any other command (`PMODE`, `MISC`, …), sent as written.
    Raw {
        name: RawName,
        args: RawArgs,
    },
}

impl AtCommand {
    pub fn takeoff() -> Self {
        Self::Ref(RefFlags::takeoff())
    }
    pub fn land() -> Self {
        Self::Ref(RefFlags::land())
    }
    pub fn emergency() -> Self {
        Self::Ref(RefFlags::emergency())
    }
    pub fn hover() -> Self {
        Self::Pcmd(Pcmd::HOVER)
    }
    pub fn ack() -> Self {
        Self::Ctrl {
            mode: CtrlMode::Ack,
            arg: 0,
        }
    }

    /// A CONFIG as the session sends it (after a CONFIG_IDS when multiconfig is
    /// on), refused here unless both fit one datagram whatever their numbers:
    /// the firmware ignores longer datagrams, so it would never be ACKed.
    pub fn config_that_fits(key: &str, value: &str) -> Result<Self, AtError> {
        let config = Self::config(key, value)?;
        let group = [
            Self::ConfigIds(ConfigIds {
                session: u32::MAX,
                profile: u32::MAX,
                application: u32::MAX,
            }),
            config,
        ];
        let mut seq = u32::MAX - 2;
        DatagramWriter::new().try_push(&mut seq, &group)?;
        let [_, config] = group;
        Ok(config)
    }

    /// `AT*CONFIG=n,"key","value"`.
    pub fn config(key: &str, value: &str) -> Result<Self, AtError> {
        Ok(Self::Config {
            key: AtString::new(key)?,
            value: AtString::new(value)?,
        })
    }

    /// The `leds:leds_anim` form of an LED animation: `"id,<Hz as int32>,secs"`.
    pub fn led_anim(animation: LedAnimation, frequency_hz: f32, seconds: u32) -> Self {
        Self::config_unchecked(
            "leds:leds_anim",
            format!("{},{},{seconds}", animation.id(), float_arg(frequency_hz)),
        )
    }

    /// The `control:flight_anim` form of a flight animation: `"id,ms"`.
    pub fn flight_anim(animation: FlightAnimation, duration_ms: u32) -> Self {
        Self::config_unchecked(
            "control:flight_anim",
            format!("{},{duration_ms}", animation.id()),
        )
    }

    /// A CONFIG whose text is built here from digits and commas, so cannot be invalid.
    fn config_unchecked(key: &'static str, value: String) -> Self {
        Self::Config {
            key: AtString(key.to_owned()),
            value: AtString(value),
        }
    }

    /// The command's name as written after `AT*`.
    pub fn name(&self) -> &str {
        match self {
            Self::Ref(_) => "REF",
            Self::Pcmd(_) => "PCMD",
            Self::PcmdMag(_) => "PCMD_MAG",
            Self::Ftrim => "FTRIM",
            Self::Calib { .. } => "CALIB",
            Self::Config { .. } => "CONFIG",
            Self::ConfigIds(_) => "CONFIG_IDS",
            Self::Comwdg => "COMWDG",
            Self::Ctrl { .. } => "CTRL",
            Self::Led { .. } => "LED",
            Self::Anim { .. } => "ANIM",
            Self::Raw { name, .. } => name.as_str(),
        }
    }

    /// Appends `AT*NAME=seq,args\r` to `out`.
    pub fn encode(&self, seq: u32, out: &mut Vec<u8>) {
        // Writing into a Vec cannot fail.
        let _ = write!(out, "AT*{}={seq}", self.name());
        let _ = match self {
            Self::Ref(flags) => write!(out, ",{}", flags.bits() as i32),
            Self::Pcmd(p) => write_pcmd(out, p),
            Self::PcmdMag(m) => write_pcmd(out, &m.pcmd)
                .and_then(|()| write!(out, ",{},{}", float_arg(m.psi), float_arg(m.psi_accuracy))),
            Self::Ftrim | Self::Comwdg => Ok(()),
            Self::Calib { device } => write!(out, ",{device}"),
            Self::Config { key, value } => write!(out, ",\"{key}\",\"{value}\""),
            Self::ConfigIds(ids) => {
                write!(
                    out,
                    ",\"{:08x}\",\"{:08x}\",\"{:08x}\"",
                    ids.session, ids.profile, ids.application
                )
            }
            Self::Ctrl { mode, arg } => write!(out, ",{},{arg}", mode.code()),
            Self::Led {
                animation,
                frequency,
                duration,
            } => {
                write!(
                    out,
                    ",{},{},{duration}",
                    animation.id(),
                    float_arg(*frequency)
                )
            }
            Self::Anim {
                animation,
                duration,
            } => write!(out, ",{},{duration}", animation.id()),
            Self::Raw { args, .. } if args.0.is_empty() => Ok(()),
            Self::Raw { args, .. } => write!(out, ",{}", args.0),
        };
        out.push(b'\r');
    }

    /// The encoded command as a string (for logs and tests).
    pub fn to_text(&self, seq: u32) -> String {
        let mut out = Vec::new();
        self.encode(seq, &mut out);
        String::from_utf8_lossy(&out).into_owned()
    }
}

fn write_pcmd(out: &mut Vec<u8>, p: &Pcmd) -> std::io::Result<()> {
    write!(
        out,
        ",{},{},{},{},{}",
        p.flags.bits() as i32,
        float_arg(p.roll),
        float_arg(p.pitch),
        float_arg(p.gaz),
        float_arg(p.yaw)
    )
}

/// A float as the firmware reads it: its IEEE-754 bits as a signed 32-bit integer.
pub fn float_arg(value: f32) -> i32 {
    value.to_bits() as i32
}

/// The inverse of [`float_arg`].
pub fn float_from_arg(arg: i32) -> f32 {
    f32::from_bits(arg as u32)
}

/// A command together with the sequence number it was sent with.
#[derive(Debug, Clone, PartialEq)]
pub struct Numbered {
    pub seq: u32,
    pub command: AtCommand,
}

/// Why an AT datagram or command was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AtError {
    #[error("datagram of {0} bytes exceeds the {MAX_DATAGRAM}-byte limit")]
    DatagramTooLong(usize),
    #[error("a single command of {0} bytes cannot fit in a {MAX_DATAGRAM}-byte datagram")]
    CommandTooLong(usize),
    #[error("command is not UTF-8 text")]
    NotUtf8,
    #[error("command does not start with \"AT*\": {0:?}")]
    MissingPrefix(String),
    #[error("command {0:?} has no '=' after its name")]
    MissingEquals(String),
    #[error("command is not terminated by \\r: {0:?}")]
    Unterminated(String),
    #[error("bad command name {0:?}")]
    BadName(String),
    #[error("{command}: bad sequence number {text:?}")]
    BadSequence { command: String, text: String },
    #[error("{command}: expected {expected} arguments after the sequence number, got {got}")]
    ArgCount {
        command: &'static str,
        expected: &'static str,
        got: usize,
    },
    #[error("{command}: argument {index} is not a 32-bit integer: {text:?}")]
    NotAnInteger {
        command: &'static str,
        index: usize,
        text: String,
    },
    #[error("{command}: argument {index} is not a quoted string: {text:?}")]
    NotQuoted {
        command: &'static str,
        index: usize,
        text: String,
    },
    #[error("{command}: unknown animation id {id}")]
    UnknownAnimation { command: &'static str, id: i32 },
    #[error("{command}: bad multiconfig id {text:?} (want 8 hex digits)")]
    BadConfigId { command: &'static str, text: String },
    #[error("text contains the forbidden character {0:?}")]
    ForbiddenChar(char),
}

/// Parses one command's text, without its terminator.
pub fn parse_command(text: &str) -> Result<Numbered, AtError> {
    let body = text
        .strip_prefix("AT*")
        .ok_or_else(|| AtError::MissingPrefix(text.into()))?;
    let (name, rest) = body
        .split_once('=')
        .ok_or_else(|| AtError::MissingEquals(text.into()))?;
    let (seq_text, args_text) = match rest.split_once(',') {
        Some((seq, args)) => (seq, Some(args)),
        None => (rest, None),
    };
    let seq = seq_text.parse::<u32>().map_err(|_| AtError::BadSequence {
        command: name.into(),
        text: seq_text.into(),
    })?;
    let command = match name {
        "REF" => {
            let [bits] = Args::split("REF", args_text)?.ints()?;
            AtCommand::Ref(RefFlags::from_bits_retain(bits as u32))
        }
        "PCMD" => AtCommand::Pcmd(pcmd_from(Args::split("PCMD", args_text)?.ints()?)),
        "PCMD_MAG" => {
            let [flags, roll, pitch, gaz, yaw, psi, acc] =
                Args::split("PCMD_MAG", args_text)?.ints()?;
            AtCommand::PcmdMag(PcmdMag {
                pcmd: pcmd_from([flags, roll, pitch, gaz, yaw]),
                psi: float_from_arg(psi),
                psi_accuracy: float_from_arg(acc),
            })
        }
        "FTRIM" => {
            let [] = Args::split("FTRIM", args_text)?.ints()?;
            AtCommand::Ftrim
        }
        "COMWDG" => {
            let [] = Args::split("COMWDG", args_text)?.ints()?;
            AtCommand::Comwdg
        }
        "CALIB" => {
            let [device] = Args::split("CALIB", args_text)?.ints()?;
            AtCommand::Calib { device }
        }
        "CTRL" => {
            let args = Args::split("CTRL", args_text)?;
            // The DG and some drivers send the mode alone; the SDK adds a 0.
            let (mode, arg) = match args.len() {
                1 => (args.ints::<1>()?[0], 0),
                _ => {
                    let [mode, arg] = args.ints()?;
                    (mode, arg)
                }
            };
            AtCommand::Ctrl {
                mode: CtrlMode::from_code(mode),
                arg,
            }
        }
        "CONFIG" => {
            let [key, value] = Args::split("CONFIG", args_text)?.quoted()?;
            AtCommand::Config {
                key: AtString::new(key)?,
                value: AtString::new(value)?,
            }
        }
        "CONFIG_IDS" => {
            let ids = Args::split("CONFIG_IDS", args_text)?.quoted::<3>()?;
            let [session, profile, application] = ids.map(|text| {
                ConfigIds::parse_id(text).ok_or_else(|| AtError::BadConfigId {
                    command: "CONFIG_IDS",
                    text: text.into(),
                })
            });
            AtCommand::ConfigIds(ConfigIds {
                session: session?,
                profile: profile?,
                application: application?,
            })
        }
        "LED" => {
            let [anim, frequency, duration] = Args::split("LED", args_text)?.ints()?;
            let animation = LedAnimation::from_id(anim).ok_or(AtError::UnknownAnimation {
                command: "LED",
                id: anim,
            })?;
            AtCommand::Led {
                animation,
                frequency: float_from_arg(frequency),
                duration,
            }
        }
        "ANIM" => {
            let [anim, duration] = Args::split("ANIM", args_text)?.ints()?;
            let animation = FlightAnimation::from_id(anim).ok_or(AtError::UnknownAnimation {
                command: "ANIM",
                id: anim,
            })?;
            AtCommand::Anim {
                animation,
                duration,
            }
        }
        other => AtCommand::Raw {
            name: RawName::new(other)?,
            args: RawArgs::new(args_text.unwrap_or(""))?,
        },
    };
    Ok(Numbered { seq, command })
}

fn pcmd_from([flags, roll, pitch, gaz, yaw]: [i32; 5]) -> Pcmd {
    Pcmd {
        flags: PcmdFlags::from_bits_retain(flags as u32),
        roll: float_from_arg(roll),
        pitch: float_from_arg(pitch),
        gaz: float_from_arg(gaz),
        yaw: float_from_arg(yaw),
    }
}

/// The arguments after the sequence number, split on commas outside quotes.
struct Args<'a> {
    command: &'static str,
    items: Vec<&'a str>,
}

impl<'a> Args<'a> {
    fn split(command: &'static str, text: Option<&'a str>) -> Result<Self, AtError> {
        let mut items = Vec::new();
        // A trailing comma with nothing after it (`AT*FTRIM=3,`) means no arguments.
        if let Some(mut rest) = text.filter(|t| !t.is_empty()) {
            loop {
                // A quoted argument may hold commas: look for the separator after it.
                let quoted_end = match rest.strip_prefix('"') {
                    Some(inner) => inner.find('"').map_or(rest.len(), |i| i + 2),
                    None => 0,
                };
                let end = rest[quoted_end..]
                    .find(',')
                    .map_or(rest.len(), |i| quoted_end + i);
                items.push(&rest[..end]);
                if end == rest.len() {
                    break;
                }
                rest = &rest[end + 1..];
            }
        }
        Ok(Self { command, items })
    }

    fn len(&self) -> usize {
        self.items.len()
    }

    fn count<const N: usize>(&self) -> Result<(), AtError> {
        if self.items.len() == N {
            Ok(())
        } else {
            Err(AtError::ArgCount {
                command: self.command,
                expected: ["0", "1", "2", "3", "4", "5", "6", "7"]
                    .get(N)
                    .copied()
                    .unwrap_or("many"),
                got: self.items.len(),
            })
        }
    }

    /// Exactly `N` integer arguments. Values up to `u32::MAX` are accepted and
    /// reinterpreted, as the firmware's `%d` would print them signed.
    fn ints<const N: usize>(&self) -> Result<[i32; N], AtError> {
        self.count::<N>()?;
        let mut out = [0i32; N];
        for (index, (slot, text)) in out.iter_mut().zip(&self.items).enumerate() {
            *slot = text
                .parse::<i32>()
                .or_else(|_| text.parse::<u32>().map(|u| u as i32))
                .map_err(|_| AtError::NotAnInteger {
                    command: self.command,
                    index,
                    text: (*text).into(),
                })?;
        }
        Ok(out)
    }

    /// Exactly `N` quoted string arguments, returned without their quotes.
    fn quoted<const N: usize>(&self) -> Result<[&'a str; N], AtError> {
        self.count::<N>()?;
        let mut out = [""; N];
        for (index, (slot, text)) in out.iter_mut().zip(&self.items).enumerate() {
            *slot = text
                .strip_prefix('"')
                .and_then(|t| t.strip_suffix('"'))
                .filter(|inner| !inner.contains('"'))
                .ok_or_else(|| AtError::NotQuoted {
                    command: self.command,
                    index,
                    text: (*text).into(),
                })?;
        }
        Ok(out)
    }
}

/// Parses a received datagram into its commands. A datagram over the size limit is
/// rejected whole, as the firmware does; otherwise each command parses on its own,
/// so one malformed command does not hide its neighbours.
pub fn parse_datagram(
    datagram: &[u8],
) -> Result<impl Iterator<Item = Result<Numbered, AtError>> + '_, AtError> {
    if datagram.len() > MAX_DATAGRAM {
        return Err(AtError::DatagramTooLong(datagram.len()));
    }
    let mut rest = datagram;
    Ok(std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        // The SDK terminates with CR; the Developer Guide says LF. Accept either.
        let (line, terminated) = match rest.iter().position(|&b| b == b'\r' || b == b'\n') {
            Some(i) => {
                let line = &rest[..i];
                rest = &rest[i + 1..];
                (line, true)
            }
            None => (std::mem::take(&mut rest), false),
        };
        if line.is_empty() && terminated {
            // CR LF pairs and stray blank lines carry no command.
            return Some(Ok(None));
        }
        let result = std::str::from_utf8(line)
            .map_err(|_| AtError::NotUtf8)
            .and_then(|text| {
                if terminated {
                    parse_command(text)
                } else {
                    Err(AtError::Unterminated(text.into()))
                }
            });
        Some(result.map(Some))
    })
    .filter_map(Result::transpose))
}

/// Packs commands into datagrams of at most [`MAX_DATAGRAM`] bytes, numbering them
/// as it goes. A group pushed together (CONFIG_IDS then its CONFIG) always lands in
/// one datagram with consecutive numbers.
#[derive(Debug, Default)]
pub struct DatagramWriter {
    buf: Vec<u8>,
}

impl DatagramWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends `group` numbered from `*seq` if it fits, advancing `*seq`; returns
    /// `Ok(false)` (and leaves everything unchanged) if the datagram is too full.
    /// A group too long even for an empty datagram is an error.
    pub fn try_push(&mut self, seq: &mut u32, group: &[AtCommand]) -> Result<bool, AtError> {
        let start = self.buf.len();
        for (i, command) in group.iter().enumerate() {
            command.encode(seq.wrapping_add(i as u32), &mut self.buf);
        }
        if self.buf.len() <= MAX_DATAGRAM {
            *seq = seq.wrapping_add(group.len() as u32);
            return Ok(true);
        }
        let len = self.buf.len() - start;
        self.buf.truncate(start);
        if start == 0 {
            Err(AtError::CommandTooLong(len))
        } else {
            Ok(false)
        }
    }

    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// The datagram so far, leaving the writer empty.
    pub fn take(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.buf)
    }
}

/// Packs groups of commands into as few datagrams as possible, in order.
pub fn pack<'a>(
    groups: impl IntoIterator<Item = &'a [AtCommand]>,
    seq: &mut u32,
) -> Result<Vec<Vec<u8>>, AtError> {
    let mut datagrams = Vec::new();
    let mut writer = DatagramWriter::new();
    for group in groups {
        if !writer.try_push(seq, group)? {
            datagrams.push(writer.take());
            writer.try_push(seq, group)?;
        }
    }
    if !writer.is_empty() {
        datagrams.push(writer.take());
    }
    Ok(datagrams)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn floats_encode_as_their_ieee_bits() {
        // The protocol doc's table.
        let table: &[(f32, i32)] = &[
            (-0.8, -1085485875),
            (0.8, 1061997773),
            (0.5, 1056964608),
            (-0.5, -1090519040),
            (0.25, 1048576000),
            (0.1, 1036831949),
            (-0.1, -1110651699),
            (0.75, 1061158912),
            (-0.75, -1086324736),
            (1.0, 1065353216),
            (-1.0, -1082130432),
            (2.0, 1073741824),
            (3.0, 1077936128),
            (0.0, 0),
        ];
        for &(value, int) in table {
            assert_eq!(float_arg(value), int, "{value}");
            assert_eq!(float_from_arg(int), value);
        }
    }

    #[test]
    fn ref_values_carry_the_constant_bits() {
        assert_eq!(RefFlags::land().bits(), 290717696);
        assert_eq!(RefFlags::takeoff().bits(), 290718208);
        assert_eq!(RefFlags::emergency().bits(), 290717952);
        assert_eq!(AtCommand::takeoff().to_text(1), "AT*REF=1,290718208\r");
        assert_eq!(AtCommand::land().to_text(2), "AT*REF=2,290717696\r");
    }

    #[test]
    fn encodings_match_other_drivers_tests() {
        let pcmd = Pcmd {
            flags: PcmdFlags::PROGRESSIVE,
            roll: 0.5,
            pitch: -0.8,
            gaz: 0.5,
            yaw: -0.8,
        };
        assert_eq!(
            AtCommand::Pcmd(pcmd).to_text(3),
            "AT*PCMD=3,1,1056964608,-1085485875,1056964608,-1085485875\r"
        );
        assert_eq!(AtCommand::hover().to_text(3), "AT*PCMD=3,0,0,0,0,0\r");
        assert_eq!(
            AtCommand::config("detect:detect_type", "10")
                .unwrap()
                .to_text(3),
            "AT*CONFIG=3,\"detect:detect_type\",\"10\"\r"
        );
        assert_eq!(AtCommand::Comwdg.to_text(100), "AT*COMWDG=100\r");
        assert_eq!(
            AtCommand::Ref(RefFlags::from_bits_retain(20)).to_text(100),
            "AT*REF=100,20\r"
        );
        assert_eq!(AtCommand::Ftrim.to_text(7), "AT*FTRIM=7\r");
        assert_eq!(AtCommand::ack().to_text(8), "AT*CTRL=8,5,0\r");
        assert_eq!(AtCommand::Calib { device: 0 }.to_text(9), "AT*CALIB=9,0\r");
    }

    #[test]
    fn animation_config_forms() {
        assert_eq!(
            AtCommand::led_anim(LedAnimation::BlinkGreen, 3.0, 3).to_text(1),
            "AT*CONFIG=1,\"leds:leds_anim\",\"1,1077936128,3\"\r"
        );
        assert_eq!(
            AtCommand::flight_anim(FlightAnimation::YawShake, 2000).to_text(1),
            "AT*CONFIG=1,\"control:flight_anim\",\"8,2000\"\r"
        );
        assert_eq!(FlightAnimation::YawShake.default_duration(), 2000);
        assert_eq!(FlightAnimation::FlipRight.id(), 19);
        assert_eq!(LedAnimation::BlinkStandard.id(), 20);
    }

    #[test]
    fn progressive_clamps_and_rejects_nan() {
        let p = Pcmd::progressive(2.0, -3.0, f32::NAN, 0.25);
        assert_eq!((p.roll, p.pitch, p.gaz, p.yaw), (1.0, -1.0, 0.0, 0.25));
        assert!(!p.is_hover());
        assert!(Pcmd::HOVER.is_hover());
    }

    #[test]
    fn parses_non_canonical_forms_from_other_drivers() {
        let cmds: Vec<_> = parse_datagram(b"AT*REF=0,0\rAT*PCMD=1,0,0,0,0,0\r")
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(
            cmds[0],
            Numbered {
                seq: 0,
                command: AtCommand::Ref(RefFlags::empty())
            }
        );
        assert_eq!(
            cmds[1],
            Numbered {
                seq: 1,
                command: AtCommand::hover()
            }
        );
        assert_eq!(
            parse_command("AT*FTRIM=3,").unwrap().command,
            AtCommand::Ftrim
        );
        assert_eq!(
            parse_command("AT*CTRL=3,0").unwrap().command,
            AtCommand::Ctrl {
                mode: CtrlMode::NoControl,
                arg: 0
            }
        );
        // LF terminators (as the Developer Guide writes them) work too.
        assert_eq!(parse_datagram(b"AT*COMWDG=5\n").unwrap().count(), 1);
    }

    #[test]
    fn config_values_may_hold_commas() {
        let parsed = parse_command("AT*CONFIG=4,\"leds:leds_anim\",\"1,1077936128,3\"").unwrap();
        assert_eq!(
            parsed.command,
            AtCommand::led_anim(LedAnimation::BlinkGreen, 3.0, 3)
        );
    }

    #[test]
    fn malformed_commands_get_typed_errors() {
        let err = |t: &str| parse_command(t).unwrap_err();
        assert!(matches!(err("REF=1,2"), AtError::MissingPrefix(_)));
        assert!(matches!(err("AT*REF"), AtError::MissingEquals(_)));
        assert!(matches!(err("AT*REF=x,2"), AtError::BadSequence { .. }));
        assert!(matches!(
            err("AT*REF=1"),
            AtError::ArgCount {
                command: "REF",
                got: 0,
                ..
            }
        ));
        assert!(matches!(
            err("AT*REF=1,2,3"),
            AtError::ArgCount { got: 2, .. }
        ));
        assert!(matches!(
            err("AT*PCMD=1,0,0,0,zero,0"),
            AtError::NotAnInteger { index: 3, .. }
        ));
        assert!(matches!(
            err("AT*CONFIG=1,key,\"v\""),
            AtError::NotQuoted { index: 0, .. }
        ));
        assert!(matches!(
            err("AT*CONFIG=1,\"a\"b,\"v\""),
            AtError::NotQuoted { index: 0, .. }
        ));
        assert!(matches!(
            err("AT*CONFIG=1,\"a\",\"v"),
            AtError::NotQuoted { index: 1, .. }
        ));
        assert!(matches!(
            err("AT*ANIM=1,99,10"),
            AtError::UnknownAnimation { id: 99, .. }
        ));
        assert!(matches!(
            err("AT*CONFIG_IDS=1,\"x\",\"0\",\"0\""),
            AtError::BadConfigId { .. }
        ));
        assert!(matches!(err("AT*bad=1"), AtError::BadName(_)));
        let unterminated: Vec<_> = parse_datagram(b"AT*COMWDG=1\rAT*COMWDG=2")
            .unwrap()
            .collect();
        assert!(unterminated[0].is_ok());
        assert!(matches!(unterminated[1], Err(AtError::Unterminated(_))));
        let utf8: Vec<_> = parse_datagram(b"AT*COMWDG=1\xff\r").unwrap().collect();
        assert!(matches!(utf8[0], Err(AtError::NotUtf8)));
        assert!(matches!(
            parse_datagram(&[b'A'; MAX_DATAGRAM + 1]).err(),
            Some(AtError::DatagramTooLong(1025))
        ));
    }

    #[test]
    fn strings_that_would_break_framing_are_refused() {
        assert_eq!(AtString::new("a\"b"), Err(AtError::ForbiddenChar('"')));
        assert_eq!(AtString::new("a\rb"), Err(AtError::ForbiddenChar('\r')));
        assert!(RawArgs::new("1,\"x\"").is_ok());
        assert!(RawArgs::new("1\n").is_err());
        assert!(
            RawName::new("PCMD").is_err(),
            "typed names must use their variant"
        );
        assert!(RawName::new("PMODE").is_ok());
    }

    #[test]
    fn raw_commands_pass_through() {
        let misc = AtCommand::Raw {
            name: RawName::new("MISC").unwrap(),
            args: RawArgs::new("2,20,2000,3000").unwrap(),
        };
        assert_eq!(misc.to_text(4), "AT*MISC=4,2,20,2000,3000\r");
        assert_eq!(
            parse_command("AT*MISC=4,2,20,2000,3000").unwrap().command,
            misc
        );
        let bare = AtCommand::Raw {
            name: RawName::new("FOO").unwrap(),
            args: RawArgs::new("").unwrap(),
        };
        assert_eq!(bare.to_text(1), "AT*FOO=1\r");
    }

    #[test]
    fn packing_never_splits_a_command_and_keeps_groups_together() {
        let value = "x".repeat(300);
        let config = AtCommand::config("custom:value", &value).unwrap();
        let ids = AtCommand::ConfigIds(ConfigIds {
            session: 1,
            profile: 2,
            application: 3,
        });
        let group = [ids, config.clone()];
        let groups: Vec<&[AtCommand]> = vec![&group, &group, &group, &group];
        let mut seq = 1;
        let datagrams = pack(groups, &mut seq).unwrap();
        assert_eq!(seq, 9);
        assert!(datagrams.len() >= 2);
        let mut expected_seq = 1;
        for d in &datagrams {
            assert!(d.len() <= MAX_DATAGRAM);
            assert_eq!(d.last(), Some(&b'\r'));
            let cmds: Vec<_> = parse_datagram(d)
                .unwrap()
                .collect::<Result<_, _>>()
                .unwrap();
            assert_eq!(cmds.len() % 2, 0, "a CONFIG_IDS/CONFIG pair was split");
            for c in cmds {
                assert_eq!(c.seq, expected_seq);
                expected_seq += 1;
            }
        }
        let huge = AtCommand::config("custom:value", &"y".repeat(MAX_DATAGRAM)).unwrap();
        let mut writer = DatagramWriter::new();
        assert!(matches!(
            writer.try_push(&mut seq, &[huge]),
            Err(AtError::CommandTooLong(_))
        ));
        assert!(writer.is_empty());
        assert_eq!(seq, 9, "a refused command consumes no sequence number");
        // Refused before it is queued, with room for its CONFIG_IDS.
        assert!(matches!(
            AtCommand::config_that_fits("custom:value", &"y".repeat(MAX_DATAGRAM - 40)),
            Err(AtError::CommandTooLong(_))
        ));
        assert!(AtCommand::config_that_fits("custom:value", &"y".repeat(800)).is_ok());
    }

    fn any_float() -> impl Strategy<Value = f32> {
        any::<u32>().prop_map(f32::from_bits)
    }

    fn at_text() -> impl Strategy<Value = AtString> {
        "[^\"\r\n\0]{0,40}".prop_map(|s| AtString::new(s).unwrap())
    }

    fn any_pcmd() -> impl Strategy<Value = Pcmd> {
        (
            any::<u32>(),
            any_float(),
            any_float(),
            any_float(),
            any_float(),
        )
            .prop_map(|(flags, roll, pitch, gaz, yaw)| Pcmd {
                flags: PcmdFlags::from_bits_retain(flags),
                roll,
                pitch,
                gaz,
                yaw,
            })
    }

    pub(crate) fn any_command() -> impl Strategy<Value = AtCommand> {
        prop_oneof![
            any::<u32>().prop_map(|b| AtCommand::Ref(RefFlags::from_bits_retain(b))),
            any_pcmd().prop_map(AtCommand::Pcmd),
            (any_pcmd(), any_float(), any_float()).prop_map(|(pcmd, psi, psi_accuracy)| {
                AtCommand::PcmdMag(PcmdMag {
                    pcmd,
                    psi,
                    psi_accuracy,
                })
            }),
            Just(AtCommand::Ftrim),
            Just(AtCommand::Comwdg),
            any::<i32>().prop_map(|device| AtCommand::Calib { device }),
            (at_text(), at_text()).prop_map(|(key, value)| AtCommand::Config { key, value }),
            (any::<u32>(), any::<u32>(), any::<u32>()).prop_map(|(s, p, a)| {
                AtCommand::ConfigIds(ConfigIds {
                    session: s,
                    profile: p,
                    application: a,
                })
            }),
            (any::<i32>(), any::<i32>()).prop_map(|(m, arg)| AtCommand::Ctrl {
                mode: CtrlMode::from_code(m),
                arg
            }),
            (
                proptest::sample::select(LedAnimation::ALL),
                any_float(),
                any::<i32>()
            )
                .prop_map(|(animation, frequency, duration)| AtCommand::Led {
                    animation,
                    frequency,
                    duration
                }),
            (proptest::sample::select(FlightAnimation::ALL), any::<i32>()).prop_map(
                |(animation, duration)| AtCommand::Anim {
                    animation,
                    duration
                }
            ),
            ("[A-Z][A-Z0-9_]{0,10}", "[^\r\n\0]{0,40}").prop_filter_map(
                "typed name",
                |(name, args)| Some(AtCommand::Raw {
                    name: RawName::new(name).ok()?,
                    args: RawArgs::new(args).ok()?,
                })
            ),
        ]
    }

    proptest! {
        #[test]
        fn encode_then_parse_is_identity(command in any_command(), seq in any::<u32>()) {
            let mut bytes = Vec::new();
            command.encode(seq, &mut bytes);
            let parsed: Vec<_> = parse_datagram(&bytes).unwrap().collect();
            prop_assert_eq!(parsed.len(), 1);
            let parsed = parsed.into_iter().next().unwrap().unwrap();
            prop_assert_eq!(parsed.seq, seq);
            // Compare through the encoding: NaN payloads must survive, and NaN != NaN.
            let mut again = Vec::new();
            parsed.command.encode(seq, &mut again);
            prop_assert_eq!(&again, &bytes);
            if !format!("{command:?}").contains("NaN") {
                prop_assert_eq!(parsed.command, command);
            }
        }

        #[test]
        fn packed_datagrams_parse_back_in_order(
            commands in proptest::collection::vec(any_command(), 0..60),
            start in 1u32..1000,
        ) {
            let mut seq = start;
            let groups: Vec<&[AtCommand]> = commands.iter().map(std::slice::from_ref).collect();
            let datagrams = pack(groups, &mut seq).unwrap();
            let mut back = Vec::new();
            for d in &datagrams {
                prop_assert!(d.len() <= MAX_DATAGRAM);
                for c in parse_datagram(d).unwrap() {
                    back.push(c.unwrap());
                }
            }
            prop_assert_eq!(back.len(), commands.len());
            for (i, c) in back.iter().enumerate() {
                prop_assert_eq!(c.seq, start + i as u32);
                prop_assert_eq!(c.command.name(), commands[i].name());
            }
        }

        #[test]
        fn parser_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..1100)) {
            if let Ok(iter) = parse_datagram(&bytes) {
                for _ in iter {}
            }
        }
    }
}
