//! The 32-bit `ardrone_state` word and the `ctrl_state` control-state enumeration.

use std::fmt;

use bitflags::bitflags;

bitflags! {
    /// `ardrone_state` bits (`ARDRONE_*_MASK` in the SDK's `config.h`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct DroneState: u32 {
        const FLY = 1 << 0;
        const VIDEO = 1 << 1;
        const VISION = 1 << 2;
        /// 0 = euler-angle control, 1 = angular-rate control.
        const CONTROL = 1 << 3;
        const ALTITUDE = 1 << 4;
        const USER_FEEDBACK_START = 1 << 5;
        /// The configuration ACK: set after a CONFIG until `CTRL 5,0`.
        const COMMAND = 1 << 6;
        const CAMERA = 1 << 7;
        const TRAVELLING = 1 << 8;
        const USB = 1 << 9;
        const NAVDATA_DEMO = 1 << 10;
        const NAVDATA_BOOTSTRAP = 1 << 11;
        const MOTORS = 1 << 12;
        const COM_LOST = 1 << 13;
        const SOFTWARE_FAULT = 1 << 14;
        const VBAT_LOW = 1 << 15;
        const USER_EL = 1 << 16;
        const TIMER_ELAPSED = 1 << 17;
        const MAGNETO_NEEDS_CALIB = 1 << 18;
        const ANGLES_OUT_OF_RANGE = 1 << 19;
        const WIND = 1 << 20;
        const ULTRASOUND = 1 << 21;
        const CUTOUT = 1 << 22;
        const PIC_VERSION = 1 << 23;
        const ATCODEC_THREAD_ON = 1 << 24;
        const NAVDATA_THREAD_ON = 1 << 25;
        const VIDEO_THREAD_ON = 1 << 26;
        const ACQ_THREAD_ON = 1 << 27;
        const CTRL_WATCHDOG = 1 << 28;
        const ADC_WATCHDOG = 1 << 29;
        /// No command for more than 50 ms; answer with `COMWDG`.
        const COM_WATCHDOG = 1 << 30;
        const EMERGENCY = 1 << 31;
    }
}

impl DroneState {
    /// The names of the set bits, lowest bit first.
    pub fn names(self) -> Vec<&'static str> {
        self.iter_names().map(|(name, _)| name).collect()
    }
}

/// The major control state, the high 16 bits of `ctrl_state` (`CTRL_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MajorState {
    Default,
    Init,
    Landed,
    Flying,
    Hovering,
    Test,
    TakingOff,
    GotoFix,
    Landing,
    Looping,
    Unknown(u16),
}

const MAJOR_NAMES: [&str; 10] = [
    "DEFAULT",
    "INIT",
    "LANDED",
    "FLYING",
    "HOVERING",
    "TEST",
    "TRANS_TAKEOFF",
    "TRANS_GOTOFIX",
    "TRANS_LANDING",
    "TRANS_LOOPING",
];

const MAJOR_STATES: [MajorState; 10] = [
    MajorState::Default,
    MajorState::Init,
    MajorState::Landed,
    MajorState::Flying,
    MajorState::Hovering,
    MajorState::Test,
    MajorState::TakingOff,
    MajorState::GotoFix,
    MajorState::Landing,
    MajorState::Looping,
];

impl MajorState {
    pub fn from_code(code: u16) -> Self {
        MAJOR_STATES
            .get(code as usize)
            .copied()
            .unwrap_or(Self::Unknown(code))
    }

    pub fn code(self) -> u16 {
        match self {
            Self::Unknown(code) => code,
            known => MAJOR_STATES.iter().position(|&s| s == known).unwrap_or(0) as u16,
        }
    }

    /// The SDK's name without its `CTRL_` prefix, e.g. `LANDED`.
    pub fn name(self) -> Option<&'static str> {
        MAJOR_NAMES
            .get(self.code() as usize)
            .copied()
            .filter(|_| !matches!(self, Self::Unknown(_)))
    }

    /// In the air, as far as a ground station must care (never "landed").
    pub fn is_airborne(self) -> bool {
        matches!(
            self,
            Self::Flying | Self::Hovering | Self::TakingOff | Self::GotoFix | Self::Looping
        )
    }

    /// Minor-state names for this major state (`SC/control_states.h`).
    fn minor_names(self) -> &'static [&'static str] {
        match self {
            Self::Flying => &[
                "OK",
                "LOST_ALT",
                "LOST_ALT_GO_DOWN",
                "ALT_OUT_ZONE",
                "COMBINED_YAW",
                "BRAKE",
                "NO_VISION",
            ],
            Self::Hovering => &[
                "OK",
                "YAW",
                "YAW_LOST_ALT",
                "YAW_LOST_ALT_GO_DOWN",
                "ALT_OUT_ZONE",
                "YAW_ALT_OUT_ZONE",
                "LOST_ALT",
                "LOST_ALT_GO_DOWN",
                "LOST_COM",
                "LOST_COM_LOST_ALT",
                "LOST_COM_LOST_ALT_TOO_LONG",
                "LOST_COM_ALT_OK",
                "MAGNETO_CALIB",
                "DEMO",
            ],
            Self::TakingOff => &["GROUND", "AUTO"],
            Self::GotoFix => &["OK", "LOST_ALT", "YAW"],
            Self::Landing => &["CLOSED_LOOP", "OPEN_LOOP", "OPEN_LOOP_FAST"],
            Self::Looping => &["IMPULSION", "OPEN_LOOP_CTRL", "PLANIF_CTRL"],
            _ => &[],
        }
    }
}

/// Hovering minor states in which the firmware has lost the ground station.
pub const HOVERING_LOST_COM_MINORS: std::ops::RangeInclusive<u16> = 8..=11;

/// `ctrl_state` = major << 16 | minor, lossless for any value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ControlState {
    pub major: MajorState,
    pub minor: u16,
}

impl ControlState {
    pub const fn new(major: MajorState, minor: u16) -> Self {
        Self { major, minor }
    }

    pub fn from_raw(raw: u32) -> Self {
        Self {
            major: MajorState::from_code((raw >> 16) as u16),
            minor: raw as u16,
        }
    }

    pub fn raw(self) -> u32 {
        (self.major.code() as u32) << 16 | self.minor as u32
    }

    /// The minor state's SDK name, where this major state names its minors.
    pub fn minor_name(self) -> Option<&'static str> {
        self.major.minor_names().get(self.minor as usize).copied()
    }
}

impl fmt::Display for ControlState {
    /// `LANDED`, `HOVERING/LOST_COM`, or the raw codes where unnamed.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.major.name() {
            Some(name) => f.write_str(name)?,
            None => write!(f, "MAJOR_{}", self.major.code())?,
        }
        match (self.minor_name(), self.minor) {
            (Some(minor), _) => write!(f, "/{minor}"),
            (None, 0) => Ok(()),
            (None, n) => write!(f, "/{n}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bit_has_its_sdk_name() {
        assert_eq!(DroneState::all().bits(), u32::MAX);
        assert_eq!(DroneState::all().names().len(), 32);
        assert_eq!(DroneState::from_bits_retain(1 << 6).names(), ["COMMAND"]);
        assert_eq!(
            DroneState::from_bits_retain(1 << 31 | 1).names(),
            ["FLY", "EMERGENCY"]
        );
    }

    #[test]
    fn control_state_is_lossless_and_named() {
        for raw in [
            0u32,
            0x0002_0000,
            0x0004_0008,
            0x0003_0006,
            0x0063_0007,
            0x0008_0002,
        ] {
            assert_eq!(ControlState::from_raw(raw).raw(), raw);
        }
        assert_eq!(ControlState::from_raw(0x0002_0000).to_string(), "LANDED");
        assert_eq!(
            ControlState::from_raw(0x0004_0008).to_string(),
            "HOVERING/LOST_COM"
        );
        assert_eq!(
            ControlState::from_raw(0x0006_0001).to_string(),
            "TRANS_TAKEOFF/AUTO"
        );
        assert_eq!(
            ControlState::from_raw(0x0063_0002).to_string(),
            "MAJOR_99/2"
        );
        assert!(MajorState::Hovering.is_airborne());
        assert!(!MajorState::Landed.is_airborne());
    }
}
