//! Configuration: the TCP 5559 dump, the known key set with its defaults, and
//! multiconfig (session / profile / application ids).

use std::collections::BTreeMap;
use std::fmt;

use crate::proto::at::{AtCommand, AtError};

/// A configuration value, typed by its key's declared kind (or, for a key this table
/// does not know, by what the text looks like).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum ConfigValue {
    Bool(bool),
    Int(i64),
    Float(f64),
    Text(String),
}

impl fmt::Display for ConfigValue {
    /// The text the firmware uses: `TRUE`/`FALSE`, decimal ints, `%f` floats.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Bool(true) => f.write_str("TRUE"),
            Self::Bool(false) => f.write_str("FALSE"),
            Self::Int(n) => write!(f, "{n}"),
            Self::Float(x) => write!(f, "{x:.6}"),
            Self::Text(s) => f.write_str(s),
        }
    }
}

/// What a key holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueKind {
    Bool,
    Int,
    Float,
    Text,
}

impl ValueKind {
    fn parse(self, text: &str) -> Option<ConfigValue> {
        match self {
            Self::Bool => match text {
                "TRUE" => Some(ConfigValue::Bool(true)),
                "FALSE" => Some(ConfigValue::Bool(false)),
                _ => None,
            },
            Self::Int => parse_int(text).map(ConfigValue::Int),
            Self::Float => text.parse().ok().map(ConfigValue::Float),
            Self::Text => Some(ConfigValue::Text(text.to_owned())),
        }
    }
}

fn parse_int(text: &str) -> Option<i64> {
    match text.strip_prefix("0x") {
        Some(hex) => i64::from_str_radix(hex, 16).ok(),
        None => text.parse().ok(),
    }
}

impl ConfigValue {
    /// Types `text` as `kind`, falling back to text if it does not parse as that.
    pub fn parse_as(kind: ValueKind, text: &str) -> Self {
        kind.parse(text)
            .unwrap_or_else(|| Self::Text(text.to_owned()))
    }

    /// Types a value of an unknown key by its look.
    pub fn infer(text: &str) -> Self {
        [ValueKind::Bool, ValueKind::Int, ValueKind::Float]
            .into_iter()
            .find_map(|kind| kind.parse(text))
            .unwrap_or_else(|| Self::Text(text.to_owned()))
    }
}

/// Which ids a key needs to be changed: only COMMON keys work without multiconfig.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    Common,
    Application,
    User,
    Session,
    ReadOnly,
}

/// One key of the firmware's table (`SC/config_keys.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyInfo {
    pub key: &'static str,
    pub kind: ValueKind,
    pub default: &'static str,
    pub category: Category,
}

macro_rules! keys {
    ($($key:literal $kind:ident $default:literal $cat:ident;)*) => {
        /// The AR.Drone 2.0 keys and defaults, in the order the firmware dumps them.
        pub const KNOWN_KEYS: &[KeyInfo] = &[$(KeyInfo {
            key: $key,
            kind: ValueKind::$kind,
            default: $default,
            category: Category::$cat,
        }),*];
    };
}

keys! {
    "general:num_version_config" Int "1" ReadOnly;
    "general:num_version_mb" Int "33" ReadOnly;
    "general:num_version_soft" Text "2.4.8" ReadOnly;
    "general:drone_serial" Text "XXXXXXXXXX" ReadOnly;
    "general:soft_build_date" Text "2013-12-23 16:17" ReadOnly;
    "general:motor1_soft" Text "1.41" ReadOnly;
    "general:motor1_hard" Text "5.0" ReadOnly;
    "general:motor1_supplier" Text "1.1" ReadOnly;
    "general:ardrone_name" Text "My ARDrone" Common;
    "general:flying_time" Int "0" ReadOnly;
    "general:navdata_demo" Bool "FALSE" Common;
    "general:navdata_options" Int "65537" Application;
    "general:com_watchdog" Int "2" Common;
    "general:video_enable" Bool "TRUE" Common;
    "general:vision_enable" Bool "TRUE" Common;
    "general:vbat_min" Int "9000" ReadOnly;
    "control:accs_offset" Text "{ -2.0e+03 2.0e+03 2.0e+03 }" ReadOnly;
    "control:accs_gains" Text "{ 9.8e-01 0.0e+00 0.0e+00 0.0e+00 9.8e-01 0.0e+00 0.0e+00 0.0e+00 9.8e-01 }" ReadOnly;
    "control:gyros_offset" Text "{ 0.0e+00 0.0e+00 0.0e+00 }" ReadOnly;
    "control:gyros_gains" Text "{ 1.0e-03 -1.0e-03 -1.0e-03 }" ReadOnly;
    "control:gyros110_offset" Text "{ 1.6e+03 1.6e+03 }" ReadOnly;
    "control:gyros110_gains" Text "{ 1.5e-03 -1.5e-03 }" ReadOnly;
    "control:magneto_offset" Text "{ 0.0e+00 0.0e+00 0.0e+00 }" ReadOnly;
    "control:magneto_radius" Float "0.000000" ReadOnly;
    "control:gyro_offset_thr_x" Float "4.000000" ReadOnly;
    "control:gyro_offset_thr_y" Float "4.000000" ReadOnly;
    "control:gyro_offset_thr_z" Float "0.500000" ReadOnly;
    "control:pwm_ref_gyros" Int "500" ReadOnly;
    "control:osctun_value" Int "63" ReadOnly;
    "control:osctun_test" Bool "TRUE" ReadOnly;
    "control:control_level" Int "0" Application;
    "control:euler_angle_max" Float "0.209440" User;
    "control:altitude_max" Int "3000" Common;
    "control:altitude_min" Int "50" Common;
    "control:control_iphone_tilt" Float "0.349066" User;
    "control:control_vz_max" Float "700.000000" User;
    "control:control_yaw" Float "1.745329" User;
    "control:outdoor" Bool "FALSE" Common;
    "control:flight_without_shell" Bool "FALSE" Common;
    "control:autonomous_flight" Bool "FALSE" Common;
    "control:manual_trim" Bool "FALSE" ReadOnly;
    "control:indoor_euler_angle_max" Float "0.209440" User;
    "control:indoor_control_vz_max" Float "700.000000" User;
    "control:indoor_control_yaw" Float "1.745329" User;
    "control:outdoor_euler_angle_max" Float "0.349066" User;
    "control:outdoor_control_vz_max" Float "1000.000000" User;
    "control:outdoor_control_yaw" Float "3.490659" User;
    "control:flying_mode" Int "0" Session;
    "control:hovering_range" Int "1000" Session;
    "control:flight_anim" Text "0,0" Common;
    "network:ssid_single_player" Text "ardrone2_000000" Common;
    "network:ssid_multi_player" Text "ardrone2_000000" Common;
    "network:wifi_mode" Int "0" Common;
    "network:wifi_rate" Int "0" Common;
    "network:owner_mac" Text "00:00:00:00:00:00" Common;
    "pic:ultrasound_freq" Int "8" Common;
    "pic:ultrasound_watchdog" Int "3" Common;
    "pic:pic_version" Int "184877088" ReadOnly;
    "video:camif_fps" Int "30" ReadOnly;
    "video:codec_fps" Int "30" Session;
    "video:camif_buffers" Int "2" ReadOnly;
    "video:num_trackers" Int "12" ReadOnly;
    "video:video_codec" Int "129" Session;
    "video:video_slices" Int "0" Session;
    "video:video_live_socket" Int "0" Session;
    "video:video_storage_space" Int "15360" ReadOnly;
    "video:bitrate" Int "1000" Application;
    "video:max_bitrate" Int "1000" Session;
    "video:bitrate_ctrl_mode" Int "0" Application;
    "video:bitrate_storage" Int "4000" Application;
    "video:video_channel" Int "0" Session;
    "video:video_on_usb" Bool "TRUE" Common;
    "video:video_file_index" Int "1" ReadOnly;
    "leds:leds_anim" Text "0,0,0" Common;
    "detect:enemy_colors" Int "1" Application;
    "detect:groundstripe_colors" Int "16" Application;
    "detect:enemy_without_shell" Int "0" Application;
    "detect:detect_type" Int "3" Session;
    "detect:detections_select_h" Int "0" Session;
    "detect:detections_select_v_hsync" Int "0" Session;
    "detect:detections_select_v" Int "0" Session;
    "syslog:output" Int "7" Common;
    "syslog:max_size" Int "102400" Common;
    "syslog:nb_files" Int "5" Common;
    "userbox:userbox_cmd" Text "0" Session;
    "gps:latitude" Float "500.000000" ReadOnly;
    "gps:longitude" Float "500.000000" ReadOnly;
    "gps:altitude" Float "0.000000" ReadOnly;
    "custom:application_id" Text "00000000" Common;
    "custom:application_desc" Text "Default application configuration" Application;
    "custom:profile_id" Text "00000000" Common;
    "custom:profile_desc" Text "Default profile configuration" User;
    "custom:session_id" Text "00000000" Common;
    "custom:session_desc" Text "Default session configuration" Session;
}

/// The table entry for `key`, if the firmware defines it.
pub fn key_info(key: &str) -> Option<&'static KeyInfo> {
    KNOWN_KEYS.iter().find(|k| k.key == key)
}

/// Why a config dump could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    #[error("config dump is not UTF-8 text")]
    NotUtf8,
    #[error("config dump line {line}: expected `section:key = value`, got {text:?}")]
    BadLine { line: usize, text: String },
    #[error("config dump is {0} bytes without its terminating NUL")]
    Unterminated(usize),
}

/// A parsed configuration dump, keyed `section:key`, in key order.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
#[serde(transparent)]
pub struct ConfigDump {
    entries: BTreeMap<String, ConfigValue>,
}

impl ConfigDump {
    /// Parses the text of a dump (the bytes before its NUL). Blank lines are skipped;
    /// a line without `=` or without a `section:` prefix is an error.
    pub fn parse(bytes: &[u8]) -> Result<Self, ConfigError> {
        let text = std::str::from_utf8(bytes).map_err(|_| ConfigError::NotUtf8)?;
        let mut entries = BTreeMap::new();
        for (index, line) in text.split(['\n', '\r']).enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let bad = || ConfigError::BadLine {
                line: index + 1,
                text: line.to_owned(),
            };
            let (key, value) = line.split_once('=').ok_or_else(bad)?;
            let (key, value) = (key.trim(), value.trim());
            if !key.contains(':') || key.starts_with(':') || key.ends_with(':') {
                return Err(bad());
            }
            let typed = match key_info(key) {
                Some(info) => ConfigValue::parse_as(info.kind, value),
                None => ConfigValue::infer(value),
            };
            entries.insert(key.to_owned(), typed);
        }
        Ok(Self { entries })
    }

    /// The dump every key of [`KNOWN_KEYS`] at its default.
    pub fn defaults() -> Self {
        let entries = KNOWN_KEYS
            .iter()
            .map(|k| (k.key.to_owned(), ConfigValue::parse_as(k.kind, k.default)))
            .collect();
        Self { entries }
    }

    pub fn get(&self, key: &str) -> Option<&ConfigValue> {
        self.entries.get(key)
    }

    /// Sets `key` from the text a CONFIG command carries, typed by the key.
    pub fn set_text(&mut self, key: &str, text: &str) {
        let value = match key_info(key) {
            Some(info) => ConfigValue::parse_as(info.kind, text),
            None => ConfigValue::infer(text),
        };
        self.entries.insert(key.to_owned(), value);
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = (&str, &ConfigValue)> {
        self.entries.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// The firmware's wire form: `section:key = value\n` lines and a NUL.
    pub fn to_wire(&self) -> Vec<u8> {
        let mut out = Vec::new();
        for (key, value) in &self.entries {
            out.extend_from_slice(format!("{key} = {value}\n").as_bytes());
        }
        out.push(0);
        out
    }
}

/// Collects a NUL-terminated reply from TCP 5559, chunk by chunk.
#[derive(Debug, Default)]
pub struct DumpReader {
    buf: Vec<u8>,
}

impl DumpReader {
    /// The most a dump may grow to before it is taken as garbage (a real one is ~5 KB).
    pub const MAX_SIZE: usize = 256 * 1024;

    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a chunk. Returns the complete reply (without the NUL) once it has arrived;
    /// bytes after the NUL start the next reply.
    pub fn push(&mut self, chunk: &[u8]) -> Result<Option<Vec<u8>>, ConfigError> {
        self.buf.extend_from_slice(chunk);
        if let Some(nul) = self.buf.iter().position(|&b| b == 0) {
            let mut reply: Vec<u8> = self.buf.drain(..=nul).collect();
            reply.pop();
            return Ok(Some(reply));
        }
        if self.buf.len() > Self::MAX_SIZE {
            let len = self.buf.len();
            self.buf.clear();
            return Err(ConfigError::Unterminated(len));
        }
        Ok(None)
    }
}

/// One entry of a `CTRL 6` (custom configuration) listing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CustomConfig {
    pub id: u32,
    pub description: String,
}

/// The multiconfig id lists (`CTRL 6`): `[applis]`, `[profiles]`, `[sessions]`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CustomConfigs {
    pub applications: Vec<CustomConfig>,
    pub profiles: Vec<CustomConfig>,
    pub sessions: Vec<CustomConfig>,
}

impl CustomConfigs {
    pub fn parse(bytes: &[u8]) -> Result<Self, ConfigError> {
        let text = std::str::from_utf8(bytes).map_err(|_| ConfigError::NotUtf8)?;
        let mut out = Self::default();
        let mut section: Option<&mut Vec<CustomConfig>> = None;
        for (index, line) in text.split(['\r', '\n']).enumerate() {
            let line = line.trim();
            let bad = || ConfigError::BadLine {
                line: index + 1,
                text: line.to_owned(),
            };
            match line {
                "" => {}
                "[applis]" => section = Some(&mut out.applications),
                "[profiles]" => section = Some(&mut out.profiles),
                "[sessions]" => section = Some(&mut out.sessions),
                _ => {
                    let (id, description) = line.split_once(',').ok_or_else(bad)?;
                    let id = ConfigIds::parse_id(id).ok_or_else(bad)?;
                    let list = section.as_mut().ok_or_else(bad)?;
                    list.push(CustomConfig {
                        id,
                        description: description.to_owned(),
                    });
                }
            }
        }
        Ok(out)
    }
}

/// Multiconfig ids. Keys outside the COMMON category are ignored by the firmware
/// unless a `CONFIG_IDS` with the active ids precedes their `CONFIG`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ConfigIds {
    pub session: u32,
    pub profile: u32,
    pub application: u32,
}

impl ConfigIds {
    /// `00000000` everywhere: no multiconfig.
    pub const DEFAULT: Self = Self {
        session: 0,
        profile: 0,
        application: 0,
    };

    /// Ids as the SDK generates them: application = CRC32 of `"name:sdk_version"`,
    /// profile = CRC32 of the user name; the session id is the caller's (the SDK draws
    /// it at random; a sans-IO core takes it as input).
    pub fn generate(application: &str, sdk_version: &str, profile: &str, session: u32) -> Self {
        Self {
            session,
            profile: crc32fast::hash(profile.as_bytes()),
            application: crc32fast::hash(format!("{application}:{sdk_version}").as_bytes()),
        }
    }

    /// Exactly 8 hex digits.
    pub fn parse_id(text: &str) -> Option<u32> {
        if text.len() == 8 && text.bytes().all(|b| b.is_ascii_hexdigit()) {
            u32::from_str_radix(text, 16).ok()
        } else {
            None
        }
    }

    /// One id as the firmware prints it.
    pub fn format_id(id: u32) -> String {
        format!("{id:08x}")
    }

    /// `CONFIG_IDS` then `CONFIG key value`, to be sent back to back in one datagram.
    pub fn config(&self, key: &str, value: &str) -> Result<[AtCommand; 2], AtError> {
        Ok([AtCommand::ConfigIds(*self), AtCommand::config(key, value)?])
    }

    /// The activation sequence: each step a CONFIG (with its CONFIG_IDS) to be sent
    /// through the ACK dance before the next.
    pub fn activation(&self) -> [(String, String); 3] {
        [
            ("custom:session_id".into(), Self::format_id(self.session)),
            ("custom:profile_id".into(), Self::format_id(self.profile)),
            (
                "custom:application_id".into(),
                Self::format_id(self.application),
            ),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DUMP: &str = "general:num_version_config = 1\n\
        general:num_version_soft = 2.4.8\n\
        general:navdata_demo = TRUE\n\
        control:euler_angle_max = 0.209440\n\
        control:altitude_max = 3000\n\
        video:video_codec = 129\n\
        control:accs_offset = { -2.0e+03 2.0e+03 2.0e+03 }\n\
        custom:session_id = 00000000\n\
        mystery:new_key = 0x10\n";

    #[test]
    fn parses_a_dump_into_typed_values() {
        let dump = ConfigDump::parse(DUMP.as_bytes()).unwrap();
        assert_eq!(dump.len(), 9);
        assert_eq!(
            dump.get("general:navdata_demo"),
            Some(&ConfigValue::Bool(true))
        );
        assert_eq!(
            dump.get("control:euler_angle_max"),
            Some(&ConfigValue::Float(0.20944))
        );
        assert_eq!(
            dump.get("control:altitude_max"),
            Some(&ConfigValue::Int(3000))
        );
        assert_eq!(
            dump.get("general:num_version_soft"),
            Some(&ConfigValue::Text("2.4.8".into()))
        );
        assert_eq!(
            dump.get("custom:session_id"),
            Some(&ConfigValue::Text("00000000".into()))
        );
        assert_eq!(dump.get("mystery:new_key"), Some(&ConfigValue::Int(16)));
    }

    #[test]
    fn wire_form_round_trips() {
        let dump = ConfigDump::defaults();
        let wire = dump.to_wire();
        assert_eq!(wire.last(), Some(&0));
        let mut reader = DumpReader::new();
        let mut reply = None;
        for chunk in wire.chunks(7) {
            if let Some(r) = reader.push(chunk).unwrap() {
                reply = Some(r);
            }
        }
        assert_eq!(ConfigDump::parse(&reply.unwrap()).unwrap(), dump);
    }

    #[test]
    fn bad_lines_name_their_line() {
        let err = ConfigDump::parse(b"general:a = 1\nnonsense\n").unwrap_err();
        assert_eq!(
            err,
            ConfigError::BadLine {
                line: 2,
                text: "nonsense".into()
            }
        );
        assert!(ConfigDump::parse(b"nosection = 1").is_err());
        assert_eq!(ConfigDump::parse(b"\xff"), Err(ConfigError::NotUtf8));
    }

    #[test]
    fn reader_bounds_an_unterminated_reply() {
        let mut reader = DumpReader::new();
        let big = vec![b'a'; DumpReader::MAX_SIZE + 1];
        assert!(matches!(
            reader.push(&big),
            Err(ConfigError::Unterminated(_))
        ));
        assert_eq!(
            reader.push(b"x = 1\0rest").unwrap(),
            Some(b"x = 1".to_vec())
        );
    }

    #[test]
    fn defaults_follow_the_protocol_doc() {
        let d = ConfigDump::defaults();
        assert_eq!(
            d.get("general:navdata_options"),
            Some(&ConfigValue::Int(65537))
        );
        assert_eq!(d.get("video:video_codec"), Some(&ConfigValue::Int(0x81)));
        assert_eq!(d.get("control:altitude_max"), Some(&ConfigValue::Int(3000)));
        assert_eq!(
            d.get("leds:leds_anim"),
            Some(&ConfigValue::Text("0,0,0".into()))
        );
        assert_eq!(ConfigValue::Float(0.20944).to_string(), "0.209440");
        assert_eq!(ConfigValue::Bool(false).to_string(), "FALSE");
    }

    #[test]
    fn custom_config_listing() {
        let text = b"[applis]\r0a1b2c3d,MRoCS:1.0\r[profiles]\r\r[sessions]\rdeadbeef,demo\r";
        let lists = CustomConfigs::parse(text).unwrap();
        assert_eq!(
            lists.applications,
            [CustomConfig {
                id: 0x0a1b2c3d,
                description: "MRoCS:1.0".into()
            }]
        );
        assert!(lists.profiles.is_empty());
        assert_eq!(lists.sessions[0].id, 0xdeadbeef);
        assert!(CustomConfigs::parse(b"12345678,orphan\r").is_err());
    }

    #[test]
    fn ids_are_crc32_printed_as_8_hex_digits() {
        let ids = ConfigIds::generate("mrocs", "2.0.1", "pilot", 0x1234);
        assert_eq!(ids.application, crc32fast::hash(b"mrocs:2.0.1"));
        assert_eq!(ids.profile, crc32fast::hash(b"pilot"));
        // CRC-32 (IEEE) check value.
        assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
        let steps = ids.activation();
        assert_eq!(steps[0], ("custom:session_id".into(), "00001234".into()));
        assert_eq!(steps[2].1, format!("{:08x}", ids.application));
        assert_eq!(ConfigIds::parse_id("00001234"), Some(0x1234));
        assert_eq!(ConfigIds::parse_id("1234"), None);
        let [a, b] = ids.config("video:video_codec", "131").unwrap();
        assert_eq!(
            a.to_text(7),
            format!(
                "AT*CONFIG_IDS=7,\"00001234\",\"{:08x}\",\"{:08x}\"\r",
                ids.profile, ids.application
            )
        );
        assert_eq!(b.to_text(8), "AT*CONFIG=8,\"video:video_codec\",\"131\"\r");
    }
}
