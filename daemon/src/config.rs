//! The daemon's configuration: one TOML file, every table `deny_unknown_fields`,
//! and every error naming the file, the line and column, and the key.
//!
//! Parsing is two passes over the same text: serde (through `serde_path_to_error`,
//! which knows the key path) for the shape, then [`Config::validate`] for what the
//! types cannot say (unique names, a forager and a follower for every mission, one
//! meaning per pattern). Both kinds of error are located through the spanned TOML
//! tree, so a user always gets `file:line:column: key: what is wrong`.

use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};

use ardrone::DroneAddr;
use mission::plan::{FlightPlan, Plane, Shape};
use mission::safety::SafetyPolicy;
use mission::vocabulary::Vocabulary;
use mission::waggle::Message;
use serde::{Deserialize, Serialize};
use vision::{Method, Pattern};

/// The control API's port when `control.bind` does not say.
pub const DEFAULT_API_PORT: u16 = 7411;

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    #[serde(default)]
    pub control: ControlConfig,
    #[serde(default)]
    pub reports: ReportsConfig,
    #[serde(default)]
    pub vision: VisionConfig,
    #[serde(default)]
    pub safety: SafetyPolicy,
    #[serde(default)]
    pub dance: DanceConfig,
    /// `[[drone]]` tables. No default: a daemon flies only what it is told to.
    #[serde(rename = "drone", default)]
    pub drones: Vec<DroneConfig>,
    /// `[mission.NAME]` tables.
    #[serde(rename = "mission", default)]
    pub missions: BTreeMap<String, MissionConfig>,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Where the HTTP control API listens. Loopback by default: anything else
    /// exposes the fleet's emergency stop to the network.
    pub bind: SocketAddr,
    /// A bearer token every request must carry... (never printed back)
    #[serde(skip_serializing)]
    pub token: Option<String>,
    /// ...or a file holding it (kept out of the config, e.g. mode 0600).
    pub token_file: Option<PathBuf>,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), DEFAULT_API_PORT),
            token: None,
            token_file: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportsConfig {
    /// Where every mission run writes its report directory (recordings, PNGs,
    /// telemetry). Relative paths are taken from the config file's folder.
    pub dir: PathBuf,
}

impl Default for ReportsConfig {
    fn default() -> Self {
        Self {
            dir: PathBuf::from("reports"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionConfig {
    /// `robust` (the default) or `paper`.
    pub method: Method,
    /// A recognition counts at this confidence...
    pub min_confidence: f64,
    /// ...seen in this many outcomes naming the same shape (one every
    /// `interval` seconds), none more than 6 s after the last and no other shape
    /// between.
    pub confirmations: u32,
    pub interval: f64,
    /// The longest the follower watches before reporting `none`, seconds.
    pub watch_timeout: f64,
    /// Where in the follower's picture the dance is expected, as fractions of its
    /// width and height: the robust method follows the moving drone nearest to it.
    pub expect_at: [f64; 2],
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            method: Method::Robust,
            min_confidence: 0.55,
            confirmations: 2,
            interval: 0.5,
            watch_timeout: 90.0,
            // The follower faces the forager, the dance at about its own height.
            expect_at: [0.5, 0.5],
        }
    }
}

/// Drone and mission names go into folder names, logs and terminals: letters,
/// digits, `-` and `_` only (no path, no escape sequence), 1 to 64 of them.
pub fn safe_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("a name cannot be empty".into());
    }
    if name.len() > 64 {
        return Err("a name is at most 64 characters".into());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
    {
        return Err(format!(
            "{:?} is not allowed in a name (letters, digits, `-` and `_` only)",
            c
        ));
    }
    Ok(())
}

/// The fastest and largest dance a config may ask for (m/s, m).
const MAX_DANCE_SPEED: f64 = 2.0;
const MAX_DANCE_SIZE: f64 = 10.0;

/// How the forager dances and where the follower watches from. The forager takes
/// off facing the follower, `standoff` metres in front of it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DanceConfig {
    /// Height of the pattern's centre, metres.
    pub altitude: f64,
    /// Along-path speed, m/s.
    pub speed: f64,
    /// Seconds held at each corner.
    pub vertex_hover: f64,
    pub triangle_side: f64,
    pub circle_radius: f64,
    /// Width and height, metres.
    pub rectangle: [f64; 2],
    /// The follower's hover height, metres.
    pub follower_altitude: f64,
    /// How far in front of the follower the forager takes off (and dances),
    /// metres: where a waggle dance's target is measured from.
    pub standoff: f64,
}

impl Default for DanceConfig {
    fn default() -> Self {
        Self {
            // Low enough that the triangle's apex (+1.04 m) clears a 3 m ceiling.
            altitude: 1.7,
            speed: 0.5,
            vertex_hover: 1.0,
            triangle_side: 1.8,
            circle_radius: 0.8,
            rectangle: [2.0, 1.4],
            follower_altitude: 1.6,
            standoff: 5.0,
        }
    }
}

impl DanceConfig {
    /// The forager's plan for `pattern`, centred on `centre` of its own take-off
    /// frame, upright and facing the follower (which, seen from a forager that took
    /// off facing it, looks along 180°).
    pub fn plan(&self, pattern: Pattern, centre: [f64; 2]) -> Option<FlightPlan> {
        self.plan_laps(pattern, centre, 1)
    }

    /// The same, flown `laps` times round.
    pub fn plan_laps(&self, pattern: Pattern, centre: [f64; 2], laps: u32) -> Option<FlightPlan> {
        let shape = match pattern {
            Pattern::Triangle => Shape::Triangle {
                side: self.triangle_side,
            },
            Pattern::Circle => Shape::Circle {
                radius: self.circle_radius,
                clockwise: false,
            },
            Pattern::Rectangle => Shape::Rectangle {
                width: self.rectangle[0],
                height: self.rectangle[1],
            },
            // A waggle dance needs its message: see `waggle_plan`.
            Pattern::None | Pattern::Waggle => return None,
        };
        Some(FlightPlan {
            shape,
            centre,
            altitude: self.altitude,
            speed: self.speed,
            laps,
            vertex_hover: self.vertex_hover,
            plane: Plane::Vertical {
                facing_yaw_deg: 180.0,
            },
            swing_emphasis: 1.0,
        })
    }
}

impl DanceConfig {
    /// The forager's plan for a waggle dance saying `message`, centred like
    /// [`DanceConfig::plan`]'s.
    pub fn waggle_plan(&self, message: &Message, centre: [f64; 2]) -> FlightPlan {
        FlightPlan {
            shape: Shape::Waggle {
                bearing_deg: message.bearing_deg,
                distance_m: message.distance_m,
            },
            centre,
            altitude: self.altitude,
            speed: self.speed,
            laps: 1,
            vertex_hover: 0.0,
            plane: Plane::Vertical {
                facing_yaw_deg: 180.0,
            },
            swing_emphasis: 1.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    Forager,
    Follower,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Self::Forager => "forager",
            Self::Follower => "follower",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DroneConfig {
    pub name: String,
    pub role: Role,
    /// No default on purpose: see the network rule in `docs/architecture.md`.
    pub address: IpAddr,
    #[serde(default)]
    pub ports: Ports,
    /// Where it stands on the mission's map before take-off, metres north and
    /// east of the (first) follower's spot; needed in crews of more than two.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<[f64; 2]>,
    /// Which way it faces there, degrees clockwise from north (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<f64>,
}

impl DroneConfig {
    pub fn addr(&self) -> DroneAddr {
        DroneAddr {
            ip: self.address,
            navdata: self.ports.navdata,
            video: self.ports.video,
            at: self.ports.at,
            control: self.ports.control,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ports {
    pub navdata: u16,
    pub video: u16,
    pub at: u16,
    pub control: u16,
}

impl Default for Ports {
    fn default() -> Self {
        Self {
            navdata: ardrone::ports::NAVDATA,
            video: ardrone::ports::VIDEO,
            at: ardrone::ports::AT,
            control: ardrone::ports::CONTROL,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MissionConfig {
    /// The drone that dances; may be left out when exactly one drone is a forager.
    pub forager: Option<String>,
    /// The drone that watches; likewise.
    pub follower: Option<String>,
    /// Two foragers dancing at once, each its own message (a round's `rival`
    /// is the second's dance): the follower picks one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foragers: Option<Vec<String>>,
    /// Several followers (up to four) watching the same dance, each deciding on
    /// its own video.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub followers: Option<Vec<String>>,
    /// A chain: the first drone dances each round for the second, which then
    /// dances what it read for the third, and so on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relay: Option<Vec<String>>,
    pub rounds: Vec<RoundConfig>,
}

/// The most followers a round may have.
pub const MAX_FOLLOWERS: usize = 4;
/// The longest relay chain, drones.
pub const MAX_RELAY: usize = 5;

/// A mission's drones, resolved: who dances and who watches.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Crew {
    /// By config name. The first `foragers` dance, the rest watch; in a relay
    /// each dances for the next.
    pub names: Vec<String>,
    pub foragers: usize,
    pub relay: bool,
}

impl Crew {
    /// Its foragers' names, as one line (`forager, rival`).
    pub fn forager_names(&self) -> String {
        self.names[..self.foragers].join(", ")
    }

    /// Its followers' names (in a relay, every drone after the first).
    pub fn follower_names(&self) -> String {
        self.names[self.foragers..].join(", ")
    }
}

/// One dance: the pattern flown and the message it carries; or a waggle dance
/// (`{ dance = "waggle", bearing = 40, distance = 12 }`, or `target = [x, y]` in
/// the forager's frame: x towards the follower, y to the forager's right), whose
/// message is a place.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RoundConfig {
    #[serde(alias = "dance")]
    pub pattern: Pattern,
    #[serde(default)]
    pub message: String,
    /// A waggle dance's bearing, degrees clockwise from the follower's line of
    /// sight to the forager...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bearing: Option<f64>,
    /// ...and distance from the dance, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
    /// Or its target, metres in the forager's take-off frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<[f64; 2]>,
    /// Times round the shape (default 1): a livelier dance, seen longer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laps: Option<u32>,
    /// With two foragers: what the second dances at the same time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rival: Option<Box<RoundConfig>>,
}

/// The most laps a round's dance may fly.
pub const MAX_LAPS: u32 = 5;

impl RoundConfig {
    /// A shape's round.
    pub fn shape(pattern: Pattern, message: &str) -> Self {
        Self {
            pattern,
            message: message.to_owned(),
            bearing: None,
            distance: None,
            target: None,
            laps: None,
            rival: None,
        }
    }

    /// Every dance of the round, one per forager.
    pub fn dances(&self) -> impl Iterator<Item = &RoundConfig> {
        std::iter::once(self).chain(self.rival.as_deref())
    }

    /// A waggle dance's round saying `message`.
    pub fn waggle(message: Message) -> Self {
        Self {
            pattern: Pattern::Waggle,
            message: String::new(),
            bearing: Some(message.bearing_deg),
            distance: Some(message.distance_m),
            target: None,
            laps: None,
            rival: None,
        }
    }

    /// What a waggle round says (`None` for a shape's, or one not yet valid).
    pub fn place(&self) -> Option<Message> {
        if self.pattern != Pattern::Waggle {
            return None;
        }
        match (self.bearing, self.distance, self.target) {
            (Some(bearing), Some(distance), None) => Some(Message {
                bearing_deg: bearing.rem_euclid(360.0),
                distance_m: distance,
            }),
            // The follower looks at the forager along the forager's -x (180°).
            (None, None, Some(target)) => Some(Message::towards([0.0; 2], target, 180.0)),
            _ => None,
        }
    }

    /// The message as the report states it: a shape's meaning, or a place.
    pub fn message(&self) -> String {
        match self.place() {
            Some(m) if self.message.trim().is_empty() => m.to_string(),
            _ => self.message.clone(),
        }
    }
}

/// A configuration error, located.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error(transparent)]
    Read(#[from] crate::input::InputError),
    #[error("control.token_file: {} is empty (write the token in it, or remove the key)", path.display())]
    EmptyToken { path: PathBuf },
    #[error("control.token_file: {0}")]
    TokenFile(crate::input::InputError),
    #[error("{}:{line}:{column}: {}{message}", file.display(), key_prefix(key))]
    Invalid {
        file: PathBuf,
        line: usize,
        column: usize,
        /// The key path, `drone[1].address` style (`.` for the whole document).
        key: String,
        message: String,
    },
}

fn key_prefix(key: &str) -> String {
    if key == "." {
        String::new()
    } else {
        format!("{key}: ")
    }
}

/// One step of a key path.
#[derive(Debug, Clone, PartialEq)]
pub enum Key {
    Name(String),
    Index(usize),
}

fn name(s: &str) -> Key {
    Key::Name(s.to_owned())
}

/// `drone[1].address`, the way `serde_path_to_error` prints paths; a key that
/// is no bare TOML key is quoted (escaped), as TOML would write it.
fn key_path(path: &[Key]) -> String {
    let mut out = String::new();
    for k in path {
        match k {
            Key::Name(n) => {
                if !out.is_empty() {
                    out.push('.');
                }
                if safe_name(n).is_ok() {
                    out.push_str(n);
                } else {
                    out.push_str(&format!("{n:?}"));
                }
            }
            Key::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    if out.is_empty() { ".".to_owned() } else { out }
}

/// A semantic error found after parsing: where, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub path: Vec<Key>,
    pub message: String,
}

fn problem(path: Vec<Key>, message: impl Into<String>) -> Problem {
    Problem {
        path,
        message: message.into(),
    }
}

/// A config file is a page of TOML; anything far larger is not one.
const CONFIG_LIMIT: u64 = 1 << 20;
/// A bearer token is a line.
const TOKEN_LIMIT: u64 = 4096;

impl Config {
    /// Reads, parses and validates `file`. Relative paths inside it are resolved
    /// against its folder.
    pub fn load(file: &Path) -> Result<Self, ConfigError> {
        let text = crate::input::read_text(file, CONFIG_LIMIT)?;
        let mut config = Self::parse(&text, file)?;
        // Absolute, so that the daemon's working directory does not matter.
        let base = file
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let base = base.canonicalize().unwrap_or_else(|_| base.to_owned());
        if config.reports.dir.is_relative() {
            config.reports.dir = base.join(&config.reports.dir);
        }
        if let Some(token_file) = &mut config.control.token_file
            && token_file.is_relative()
        {
            *token_file = base.join(&*token_file);
        }
        Ok(config)
    }

    /// Parses and validates `text`; `file` only names it in errors.
    pub fn parse(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let invalid = |span: Option<std::ops::Range<usize>>, key: String, message: String| {
            let (line, column) = line_column(text, span.map_or(0, |s| s.start));
            ConfigError::Invalid {
                file: file.to_owned(),
                line,
                column,
                key,
                message,
            }
        };
        let deserializer = toml::Deserializer::parse(text)
            .map_err(|e| invalid(e.span(), ".".to_owned(), e.message().to_owned()))?;
        let config: Config = serde_path_to_error::deserialize(deserializer).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            invalid(inner.span(), key, inner.message().to_owned())
        })?;
        config.validate().map_err(|p| {
            let span = span_of(text, &p.path);
            invalid(span, key_path(&p.path), p.message)
        })?;
        Ok(config)
    }

    /// What serde cannot check, table by table.
    pub fn validate(&self) -> Result<(), Problem> {
        self.validate_drones()?;
        self.validate_missions()?;
        self.safety
            .validate()
            .map_err(|(field, message)| problem(vec![name("safety"), name(field)], message))?;
        self.validate_vision()?;
        self.validate_dance()?;
        self.validate_control()
    }

    fn validate_drones(&self) -> Result<(), Problem> {
        let drone_key = |i: usize, field: &str| vec![name("drone"), Key::Index(i), name(field)];
        for (i, d) in self.drones.iter().enumerate() {
            if let Err(why) = safe_name(&d.name) {
                return Err(problem(drone_key(i, "name"), why));
            }
            if let Some(j) = self.drones[..i].iter().position(|o| o.name == d.name) {
                return Err(problem(
                    drone_key(i, "name"),
                    format!("drone {:?} is already drone[{j}]", d.name),
                ));
            }
            if let Some(j) = self.drones[..i].iter().position(|o| o.addr() == d.addr()) {
                return Err(problem(
                    drone_key(i, "address"),
                    format!("{} is already drone[{j}]'s address and ports", d.address),
                ));
            }
            if d.address.is_unspecified() || d.address.is_multicast() {
                return Err(problem(
                    drone_key(i, "address"),
                    format!("{} is not a drone's address", d.address),
                ));
            }
        }
        Ok(())
    }

    fn validate_missions(&self) -> Result<(), Problem> {
        for (mission_name, m) in &self.missions {
            let at = |rest: &[Key]| {
                let mut path = vec![name("mission"), name(mission_name)];
                path.extend_from_slice(rest);
                path
            };
            if let Err(why) = safe_name(mission_name) {
                return Err(problem(at(&[]), why));
            }
            if m.rounds.is_empty() {
                return Err(problem(at(&[name("rounds")]), "a mission needs rounds"));
            }
            for (i, r) in m.rounds.iter().enumerate() {
                let round = |field| at(&[name("rounds"), Key::Index(i), name(field)]);
                if r.pattern == Pattern::None {
                    return Err(problem(
                        round("pattern"),
                        "`none` cannot be danced: triangle, circle, rectangle or waggle",
                    ));
                }
                if r.pattern == Pattern::Waggle {
                    self.validate_waggle(r, &round)?;
                    continue;
                }
                for (field, given) in [
                    ("bearing", r.bearing.is_some()),
                    ("distance", r.distance.is_some()),
                    ("target", r.target.is_some()),
                ] {
                    if given {
                        return Err(problem(
                            round(field),
                            format!("only a waggle dance carries a {field}"),
                        ));
                    }
                }
                if r.message.trim().is_empty() {
                    return Err(problem(round("message"), "a round needs a message"));
                }
                // The follower decodes a pattern into one meaning.
                if let Some(other) = m.rounds[..i]
                    .iter()
                    .find(|o| o.pattern == r.pattern && o.message != r.message)
                {
                    return Err(problem(
                        round("message"),
                        format!(
                            "{} already means {:?} in this mission: one pattern, one message",
                            r.pattern, other.message
                        ),
                    ));
                }
            }
            let crew = self.crew(m).map_err(|(key, message)| {
                problem(at(&key.map(name).into_iter().collect::<Vec<_>>()), message)
            })?;
            self.validate_crew_rounds(m, &crew, &at)?;
        }
        Ok(())
    }

    fn validate_vision(&self) -> Result<(), Problem> {
        let v = &self.vision;
        if !(0.0..=1.0).contains(&v.min_confidence) {
            return Err(problem(
                vec![name("vision"), name("min_confidence")],
                "a confidence is between 0 and 1",
            ));
        }
        for (field, value, most) in [
            ("interval", v.interval, 10.0),
            ("watch_timeout", v.watch_timeout, 600.0),
        ] {
            if !(value > 0.0 && value <= most) {
                return Err(problem(
                    vec![name("vision"), name(field)],
                    format!("must be more than 0 and at most {most} s"),
                ));
            }
        }
        if !v.expect_at.iter().all(|f| (0.0..=1.0).contains(f)) {
            return Err(problem(
                vec![name("vision"), name("expect_at")],
                "fractions of the picture's width and height, each between 0 and 1",
            ));
        }
        if v.confirmations == 0 {
            return Err(problem(
                vec![name("vision"), name("confirmations")],
                "at least one",
            ));
        }
        Ok(())
    }

    /// A waggle round names its place once (bearing and distance, or a target),
    /// within the distances a dance can carry, and its dance fits under the
    /// ceiling.
    fn validate_waggle(
        &self,
        r: &RoundConfig,
        round: &dyn Fn(&'static str) -> Vec<Key>,
    ) -> Result<(), Problem> {
        let place = match (r.bearing, r.distance, r.target) {
            (Some(b), Some(_), None) if !b.is_finite() => {
                return Err(problem(round("bearing"), "must be a number of degrees"));
            }
            (Some(_), Some(_), None) | (None, None, Some(_)) => r.place(),
            (_, _, Some(_)) => {
                return Err(problem(
                    round("target"),
                    "give a target, or a bearing and a distance, not both",
                ));
            }
            (None, _, None) => {
                return Err(problem(
                    round("bearing"),
                    "a waggle dance needs a bearing and a distance, or a target",
                ));
            }
            (Some(_), None, None) => {
                return Err(problem(
                    round("distance"),
                    "a waggle dance needs a distance with its bearing",
                ));
            }
        };
        let Some(place) = place else {
            return Err(problem(round("target"), "not a place"));
        };
        // A place given as a target is wrong in the target; else in the distance.
        let place_field = if r.target.is_some() {
            "target"
        } else {
            "distance"
        };
        let range = mission::waggle::DISTANCES;
        if !range.contains(&place.distance_m) {
            return Err(problem(
                round(place_field),
                format!(
                    "{:.1} m is out of a dance's range ({} to {} m)",
                    place.distance_m,
                    range.start(),
                    range.end()
                ),
            ));
        }
        // The follower must be allowed to fly there.
        let at = place.target([self.dance.standoff, 0.0], 0.0);
        let fenced_out = self
            .safety
            .geofence
            .is_some_and(|fence| !fence.contains([at[0], at[1], self.dance.follower_altitude]));
        if fenced_out {
            return Err(problem(
                round(place_field),
                format!(
                    "the place ({:.1}, {:.1}) m from the follower lies outside the geofence",
                    at[0], at[1]
                ),
            ));
        }
        let plan = self.dance.waggle_plan(&place, [0.0; 2]);
        if let Err(e) = plan.validate() {
            return Err(problem(round("pattern"), format!("the waggle dance: {e}")));
        }
        if plan.highest() >= self.safety.ceiling {
            return Err(problem(
                vec![name("dance"), name("altitude")],
                format!(
                    "the waggle dance reaches {:.2} m, above the safety ceiling ({} m)",
                    plan.highest(),
                    self.safety.ceiling
                ),
            ));
        }
        Ok(())
    }

    fn validate_dance(&self) -> Result<(), Problem> {
        let d = &self.dance;
        let dance = |field| vec![name("dance"), name(field)];
        if !(d.vertex_hover >= 0.0 && d.vertex_hover <= 30.0) {
            return Err(problem(dance("vertex_hover"), "must be 0 to 30 seconds"));
        }
        // What the follower can film and a drone indoors can fly (the AR.Drone
        // 2.0 reaches about 5 m/s; dances are read best at 0.5 m/s and below).
        if d.speed.is_nan() || d.speed > MAX_DANCE_SPEED {
            return Err(problem(
                dance("speed"),
                format!("must be at most {MAX_DANCE_SPEED} m/s"),
            ));
        }
        for (field, size) in [
            ("triangle_side", d.triangle_side),
            ("circle_radius", d.circle_radius),
            ("rectangle", d.rectangle[0].max(d.rectangle[1])),
        ] {
            if size.is_nan() || size > MAX_DANCE_SIZE {
                return Err(problem(
                    dance(field),
                    format!("must be at most {MAX_DANCE_SIZE} m"),
                ));
            }
        }
        for pattern in [Pattern::Triangle, Pattern::Circle, Pattern::Rectangle] {
            let Some(plan) = self.dance.plan(pattern, [0.0; 2]) else {
                continue;
            };
            if let Err(e) = plan.validate() {
                return Err(problem(vec![name("dance")], format!("the {pattern}: {e}")));
            }
            // The safety policy would land the forager mid-dance.
            if plan.highest() >= self.safety.ceiling {
                return Err(problem(
                    dance("altitude"),
                    format!(
                        "the {pattern} reaches {:.2} m, above the safety ceiling ({} m)",
                        plan.highest(),
                        self.safety.ceiling
                    ),
                ));
            }
        }
        if !(d.standoff >= 1.0 && d.standoff <= 30.0) {
            return Err(problem(dance("standoff"), "must be 1 to 30 m"));
        }
        if !(self.dance.follower_altitude >= 0.5
            && self.dance.follower_altitude < self.safety.ceiling)
        {
            return Err(problem(
                vec![name("dance"), name("follower_altitude")],
                "must be at least 0.5 m and below the safety ceiling",
            ));
        }
        Ok(())
    }

    fn validate_control(&self) -> Result<(), Problem> {
        let control = |field| vec![name("control"), name(field)];
        match (&self.control.token, &self.control.token_file) {
            (Some(_), Some(_)) => {
                return Err(problem(
                    control("token_file"),
                    "give a token or a token_file, not both",
                ));
            }
            (Some(t), None) if t.trim().is_empty() => {
                return Err(problem(control("token"), "an empty token protects nothing"));
            }
            // Beyond loopback anyone on the network could land or cut the fleet.
            (None, None) if !self.control.bind.ip().is_loopback() => {
                return Err(problem(
                    control("bind"),
                    format!(
                        "{} is reachable from the network: set a token or token_file too",
                        self.control.bind
                    ),
                ));
            }
            _ => {}
        }
        Ok(())
    }

    /// Who flies `mission`, and in which part; or the key at fault and why.
    pub fn crew(&self, mission: &MissionConfig) -> Result<Crew, (Option<&'static str>, String)> {
        let m = mission;
        let crew = match (&m.relay, &m.foragers, &m.followers) {
            (Some(_), ..)
                if m.forager.is_some()
                    || m.follower.is_some()
                    || m.foragers.is_some()
                    || m.followers.is_some() =>
            {
                return Err((
                    Some("relay"),
                    "a relay names its whole chain: no forager or follower beside it".into(),
                ));
            }
            (Some(chain), ..) => {
                if !(2..=MAX_RELAY).contains(&chain.len()) {
                    return Err((
                        Some("relay"),
                        format!("a relay is 2 to {MAX_RELAY} drones, not {}", chain.len()),
                    ));
                }
                let roles = std::iter::once(Role::Forager)
                    .chain(std::iter::repeat(Role::Follower))
                    .zip(chain);
                for (role, n) in roles {
                    self.named_as(n, role).map_err(|e| (Some("relay"), e))?;
                }
                Crew {
                    names: chain.clone(),
                    foragers: 1,
                    relay: true,
                }
            }
            (None, foragers, followers) => {
                let side = |one: &Option<String>,
                            many: &Option<Vec<String>>,
                            role: Role,
                            most: usize,
                            key: &'static str| {
                    let names = match (one, many) {
                        (Some(_), Some(_)) => {
                            return Err((
                                Some(key),
                                format!("name the {}s either way, not both", role.name()),
                            ));
                        }
                        (_, Some(many)) => many.clone(),
                        (Some(_), None) | (None, None) => {
                            let key = Some(role.name());
                            vec![
                                self.pick(m, role)
                                    .map_err(|e| (key.filter(|_| one.is_some()), e))?
                                    .name
                                    .clone(),
                            ]
                        }
                    };
                    if !(1..=most).contains(&names.len()) {
                        return Err((
                            Some(key),
                            format!("1 to {most} {}s, not {}", role.name(), names.len()),
                        ));
                    }
                    for n in &names {
                        self.named_as(n, role).map_err(|e| (Some(key), e))?;
                    }
                    Ok(names)
                };
                let foragers = side(&m.forager, foragers, Role::Forager, 2, "foragers")?;
                let followers = side(
                    &m.follower,
                    followers,
                    Role::Follower,
                    MAX_FOLLOWERS,
                    "followers",
                )?;
                Crew {
                    foragers: foragers.len(),
                    names: foragers.into_iter().chain(followers).collect(),
                    relay: false,
                }
            }
        };
        let key = if crew.relay { "relay" } else { "followers" };
        if let Some((i, n)) = crew
            .names
            .iter()
            .enumerate()
            .find(|(i, n)| crew.names[..*i].contains(n))
        {
            return Err((
                Some(key),
                format!("{n:?} is named twice (drone {i} of the crew)"),
            ));
        }
        // Beyond the paper's pair the daemon cannot guess where each stands.
        if crew.names.len() > 2
            && let Some(n) = crew
                .names
                .iter()
                .find(|n| self.drone(n).is_some_and(|d| d.at.is_none()))
        {
            return Err((
                Some(key),
                format!(
                    "drone {n:?} needs `at = [north, east]` (where it stands) in a crew of more than two"
                ),
            ));
        }
        Ok(crew)
    }

    fn drone(&self, name: &str) -> Option<&DroneConfig> {
        self.drones.iter().find(|d| d.name == name)
    }

    /// The drone named `name`, if it exists and has `role`.
    fn named_as(&self, name: &str, role: Role) -> Result<&DroneConfig, String> {
        match self.drone(name) {
            Some(d) if d.role == role => Ok(d),
            Some(d) => Err(format!(
                "drone {name:?} is a {}, not a {}",
                d.role.name(),
                role.name()
            )),
            None => Err(format!("no drone is named {name:?}")),
        }
    }

    /// What a crew's shape asks of each round: a rival's dance with two
    /// foragers (and only then), shapes only beyond the paper's pair, laps in
    /// range.
    fn validate_crew_rounds(
        &self,
        m: &MissionConfig,
        crew: &Crew,
        at: &dyn Fn(&[Key]) -> Vec<Key>,
    ) -> Result<(), Problem> {
        let pair = crew.names.len() == 2 && !crew.relay;
        for (i, r) in m.rounds.iter().enumerate() {
            let round = |field: &str| at(&[name("rounds"), Key::Index(i), name(field)]);
            match (&r.rival, crew.foragers) {
                (None, 2) => {
                    return Err(problem(
                        round("rival"),
                        "two foragers dance at once: give the second's dance as `rival`",
                    ));
                }
                (Some(_), 1) => {
                    return Err(problem(round("rival"), "a rival dance needs two foragers"));
                }
                (Some(rival), _) => {
                    if rival.rival.is_some()
                        || rival.pattern == Pattern::Waggle
                        || rival.pattern == Pattern::None
                    {
                        return Err(problem(
                            round("rival"),
                            "a rival dances one shape: triangle, circle or rectangle",
                        ));
                    }
                    if rival.pattern == r.pattern {
                        return Err(problem(
                            round("rival"),
                            "the rivals dance different shapes, so that the follower's choice shows",
                        ));
                    }
                    if rival.message.trim().is_empty() {
                        return Err(problem(round("rival"), "the rival's dance needs a message"));
                    }
                    // The follower decodes a pattern into one meaning.
                    let clash = m.rounds[..i]
                        .iter()
                        .flat_map(RoundConfig::dances)
                        .find(|o| o.pattern == rival.pattern && o.message != rival.message);
                    if let Some(other) = clash {
                        return Err(problem(
                            round("rival"),
                            format!(
                                "{} already means {:?} in this mission: one pattern, one message",
                                rival.pattern, other.message
                            ),
                        ));
                    }
                }
                (None, _) => {}
            }
            if r.pattern == Pattern::Waggle && !pair {
                return Err(problem(
                    round("pattern"),
                    "a waggle dance recruits one follower: fly it with one forager and one follower",
                ));
            }
            for (field, laps) in r.dances().map(|d| ("laps", d.laps)) {
                if laps.is_some_and(|l| !(1..=MAX_LAPS).contains(&l)) {
                    return Err(problem(round(field), format!("1 to {MAX_LAPS} laps")));
                }
            }
        }
        Ok(())
    }

    /// The drone a mission uses in `role`: the named one, or the only one.
    pub fn pick(&self, mission: &MissionConfig, role: Role) -> Result<&DroneConfig, String> {
        match mission.named(role) {
            Some(n) => self.named_as(n, role),
            None => {
                let mut them = self.drones.iter().filter(|d| d.role == role);
                match (them.next(), them.next()) {
                    (Some(d), None) => Ok(d),
                    (None, _) => Err(format!("no drone has role {:?}", role.name())),
                    (Some(_), Some(_)) => Err(format!(
                        "several drones are {}s: name one with `{}`",
                        role.name(),
                        role.name()
                    )),
                }
            }
        }
    }

    /// The bearer token, read from `token_file` if that is how it is given.
    pub fn token(&self) -> Result<Option<String>, ConfigError> {
        match (&self.control.token, &self.control.token_file) {
            (Some(t), _) => Ok(Some(t.clone())),
            (None, Some(path)) => {
                let token =
                    crate::input::read_text(path, TOKEN_LIMIT).map_err(ConfigError::TokenFile)?;
                match token.trim() {
                    // An empty token would let nobody in, and say nothing why.
                    "" => Err(ConfigError::EmptyToken { path: path.clone() }),
                    token => Ok(Some(token.to_owned())),
                }
            }
            (None, None) => Ok(None),
        }
    }
}

impl MissionConfig {
    /// The drone named for `role`, if the mission names one.
    pub fn named(&self, role: Role) -> Option<&String> {
        match role {
            Role::Forager => self.forager.as_ref(),
            Role::Follower => self.follower.as_ref(),
        }
    }

    /// What the follower will read each pattern as.
    pub fn vocabulary(&self) -> Vocabulary {
        // A waggle dance's message is its place, read from the dance itself.
        Vocabulary::new(
            self.rounds
                .iter()
                .flat_map(RoundConfig::dances)
                .filter(|r| r.pattern != Pattern::Waggle)
                .map(|r| (r.pattern, r.message.clone())),
        )
    }
}

/// 1-based line and column (in characters) of byte `offset`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The span of the value at `path` (or of the deepest part of it that exists).
fn span_of(text: &str, path: &[Key]) -> Option<std::ops::Range<usize>> {
    use toml::de::{DeTable, DeValue};
    let root = DeTable::parse(text).ok()?;
    let mut span = root.span();
    let mut here = DeValue::Table(root.into_inner());
    for key in path {
        let next = match (&here, key) {
            (DeValue::Table(t), Key::Name(n)) => t
                .iter()
                .find(|(k, _)| k.get_ref() == n)
                .map(|(k, v)| (k.span(), v)),
            (DeValue::Array(a), Key::Index(i)) => a.get(*i).map(|v| (v.span(), v)),
            _ => None,
        };
        let Some((key_span, value)) = next else { break };
        // A key's own span reads better than a table's (which may start far above).
        span = match value.get_ref() {
            DeValue::Table(_) | DeValue::Array(_) => key_span,
            _ => value.span(),
        };
        here = value.get_ref().clone();
    }
    Some(span)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[control]
bind = "127.0.0.1:7411"

[[drone]]
name = "alpha"
role = "forager"
address = "127.0.0.2"

[[drone]]
name = "bravo"
role = "follower"
address = "127.0.0.3"

[mission.survey]
rounds = [
  { pattern = "triangle", message = "victim found" },
  { pattern = "circle", message = "area clear" },
]
"#;

    fn err(text: &str) -> String {
        Config::parse(text, Path::new("f.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_good_config_parses_with_defaults() {
        let c = Config::parse(GOOD, Path::new("f.toml")).unwrap();
        assert_eq!(c.drones.len(), 2);
        assert_eq!(c.drones[0].addr().navdata, 5554);
        assert_eq!(c.vision, VisionConfig::default());
        let m = &c.missions["survey"];
        assert_eq!(c.pick(m, Role::Follower).unwrap().name, "bravo");
        assert_eq!(m.vocabulary().message(Pattern::Circle), Some("area clear"));
    }

    /// Seven drones placed on the map, and a mission of each swarm kind.
    const SWARM: &str = r#"
[[drone]]
name = "alpha"
role = "forager"
address = "127.0.0.2"
at = [5.0, 0.0]
heading = 180

[[drone]]
name = "bravo"
role = "follower"
address = "127.0.0.3"
at = [0.0, 0.0]

[[drone]]
name = "charlie"
role = "follower"
address = "127.0.0.4"
at = [0.0, 1.5]

[[drone]]
name = "delta"
role = "follower"
address = "127.0.0.5"
at = [0.0, -1.5]

[[drone]]
name = "echo"
role = "forager"
address = "127.0.0.6"
at = [5.0, 2.5]
heading = 180

[mission.watch]
forager = "alpha"
followers = ["bravo", "charlie", "delta"]
rounds = [{ pattern = "triangle", message = "victim found" }]

[mission.chain]
relay = ["alpha", "bravo", "charlie"]
rounds = [{ pattern = "circle", message = "area clear" }]

[mission.rivals]
foragers = ["alpha", "echo"]
follower = "bravo"
rounds = [{ pattern = "triangle", message = "victim found", laps = 2, rival = { pattern = "circle", message = "area clear" } }]
"#;

    #[test]
    fn swarm_missions_resolve_their_crews() {
        let c = Config::parse(SWARM, Path::new("f.toml")).unwrap();
        let crew = |m: &str| c.crew(&c.missions[m]).unwrap();
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            crew("watch"),
            Crew {
                names: names(&["alpha", "bravo", "charlie", "delta"]),
                foragers: 1,
                relay: false
            }
        );
        assert_eq!(
            crew("chain"),
            Crew {
                names: names(&["alpha", "bravo", "charlie"]),
                foragers: 1,
                relay: true
            }
        );
        assert_eq!(crew("rivals").foragers, 2);
        let rivals = &c.missions["rivals"].rounds[0];
        let dances: Vec<_> = rivals.dances().map(|d| (d.pattern, d.laps)).collect();
        assert_eq!(
            dances,
            [(Pattern::Triangle, Some(2)), (Pattern::Circle, None)]
        );
        // The follower knows both rivals' messages.
        let vocabulary = c.missions["rivals"].vocabulary();
        assert_eq!(vocabulary.message(Pattern::Circle), Some("area clear"));
    }

    #[test]
    fn a_swarm_mission_that_cannot_fly_is_refused_at_its_key() {
        for (from, to, expected) in [
            (
                r#"followers = ["bravo", "charlie", "delta"]"#,
                r#"followers = ["bravo", "charlie", "bravo"]"#,
                "\"bravo\" is named twice",
            ),
            (
                r#"followers = ["bravo", "charlie", "delta"]"#,
                r#"followers = ["bravo", "echo"]"#,
                "drone \"echo\" is a forager, not a follower",
            ),
            (
                r#"followers = ["bravo", "charlie", "delta"]"#,
                r#"followers = []"#,
                "1 to 4 followers, not 0",
            ),
            (
                r#"relay = ["alpha", "bravo", "charlie"]"#,
                r#"relay = ["alpha"]"#,
                "a relay is 2 to 5 drones, not 1",
            ),
            (
                r#"relay = ["alpha", "bravo", "charlie"]"#,
                r#"relay = ["alpha", "bravo", "charlie"]
follower = "bravo""#,
                "a relay names its whole chain",
            ),
            (
                r#", laps = 2, rival = { pattern = "circle", message = "area clear" }"#,
                "",
                "give the second's dance as `rival`",
            ),
            (
                r#"rival = { pattern = "circle""#,
                r#"rival = { pattern = "triangle""#,
                "the rivals dance different shapes",
            ),
            ("laps = 2", "laps = 9", "1 to 5 laps"),
            (
                r#"laps = 2, rival = { pattern = "circle", message = "area clear" } }]"#,
                r#"rival = { pattern = "circle", message = "area clear" } },
  { pattern = "rectangle", message = "go home", rival = { pattern = "circle", message = "all clear" } }]"#,
                "circle already means \"area clear\"",
            ),
            (
                r#"rounds = [{ pattern = "triangle", message = "victim found" }]"#,
                r#"rounds = [{ dance = "waggle", bearing = 10, distance = 8 }]"#,
                "a waggle dance recruits one follower",
            ),
            (
                "at = [0.0, 1.5]\n",
                "",
                "drone \"charlie\" needs `at = [north, east]`",
            ),
        ] {
            assert!(SWARM.contains(from), "{from}");
            let e = err(&SWARM.replacen(from, to, 1));
            assert!(e.contains(expected), "{from} -> {to}: {e}");
            assert!(e.starts_with("f.toml:"), "located: {e}");
        }
    }

    #[test]
    fn unknown_keys_are_located() {
        let text = GOOD.replace("address = \"127.0.0.3\"", "adress = \"127.0.0.3\"");
        assert_eq!(
            err(&text),
            "f.toml:13:1: drone[1].adress: unknown field `adress`, expected one of `name`, `role`, `address`, `ports`, `at`, `heading`"
        );
        let text = GOOD.replace("[control]", "[control]\nport = 1");
        assert!(err(&text).starts_with("f.toml:3:1: control.port: unknown field `port`"));
    }

    #[test]
    fn bad_values_are_located() {
        let text = GOOD.replace("127.0.0.2", "127.0.0.300");
        let e = err(&text);
        assert!(e.starts_with("f.toml:8:11: drone[0].address: "), "{e}");
        let text = GOOD.replace("\"circle\"", "\"hexagon\"");
        let e = err(&text);
        assert!(
            e.starts_with("f.toml:18:15: mission.survey.rounds[1].pattern: "),
            "{e}"
        );
        assert!(e.contains("hexagon"), "{e}");
        let e = err("[control\n");
        assert!(e.starts_with("f.toml:1:"), "{e}");
    }

    #[test]
    fn semantic_errors_are_located() {
        let text = GOOD.replace("\"bravo\"", "\"alpha\"");
        assert_eq!(
            err(&text),
            "f.toml:11:8: drone[1].name: drone \"alpha\" is already drone[0]"
        );
        let text = GOOD.replace(
            "\"area clear\"",
            "\"area clear\" },\n  { pattern = \"circle\", message = \"help\"",
        );
        assert_eq!(
            err(&text),
            "f.toml:19:35: mission.survey.rounds[2].message: circle already means \"area clear\" in this mission: one pattern, one message"
        );
        let text = GOOD.replace("role = \"follower\"", "role = \"forager\"");
        let e = err(&text);
        assert!(
            e.starts_with("f.toml:15:10: mission.survey: several drones are foragers"),
            "{e}"
        );
        let text = GOOD.replace("[mission.survey]", "[mission.survey]\nfollower = \"alpha\"");
        assert_eq!(
            err(&text),
            "f.toml:16:12: mission.survey.follower: drone \"alpha\" is a forager, not a follower"
        );
        let open = GOOD.replace("127.0.0.1:7411", "0.0.0.0:7411");
        assert_eq!(
            err(&open),
            "f.toml:3:8: control.bind: 0.0.0.0:7411 is reachable from the network: set a token or token_file too"
        );
        let guarded = open.replace("[control]", "[control]\ntoken = \"s3cret\"");
        assert!(Config::parse(&guarded, Path::new("f.toml")).is_ok());
        let text = format!("{GOOD}\n[safety]\nbattery_land = 50\n");
        assert!(err(&text).contains("safety.battery_land: battery thresholds must rise"));
        let e = err(&format!("{GOOD}\n[control]\n"));
        assert_eq!(e, "f.toml:21:2: duplicate key");
    }

    #[test]
    fn waggle_rounds_name_a_place_once() {
        let with = |round: &str| {
            GOOD.replace(
                "{ pattern = \"circle\", message = \"area clear\" },",
                &format!("{{ pattern = \"circle\", message = \"area clear\" }},\n  {round},"),
            )
        };
        let c = Config::parse(
            &with("{ dance = \"waggle\", bearing = 400, distance = 12 }"),
            Path::new("f.toml"),
        )
        .unwrap();
        let survey = &c.missions["survey"];
        let place = survey.rounds[2].place().unwrap();
        assert_eq!((place.bearing_deg, place.distance_m), (40.0, 12.0));
        assert!(
            survey.rounds[2].message().contains("40°"),
            "{}",
            survey.rounds[2].message()
        );
        assert_eq!(survey.vocabulary().message(Pattern::Waggle), None);
        // A target 10 m behind the forager, seen from the follower: straight on.
        let c = Config::parse(
            &with("{ dance = \"waggle\", target = [-10.0, 0.0] }"),
            Path::new("f.toml"),
        )
        .unwrap();
        let place = c.missions["survey"].rounds[2].place().unwrap();
        assert!(place.bearing_deg.abs() < 1e-9 && (place.distance_m - 10.0).abs() < 1e-9);
        for (round, needle) in [
            (
                "{ dance = \"waggle\", bearing = 40 }",
                "rounds[2].distance: a waggle dance needs a distance",
            ),
            (
                "{ dance = \"waggle\", distance = 4 }",
                "rounds[2].bearing: a waggle dance needs a bearing",
            ),
            (
                "{ dance = \"waggle\", bearing = 1, distance = 4, target = [1.0, 2.0] }",
                "not both",
            ),
            (
                "{ dance = \"waggle\", bearing = 1, distance = 400 }",
                "400.0 m is out of a dance's range",
            ),
            (
                "{ dance = \"waggle\", target = [0.1, 0.0] }",
                "rounds[2].target: 0.1 m is out",
            ),
            (
                "{ pattern = \"rectangle\", message = \"x\", bearing = 3 }",
                "only a waggle dance carries a bearing",
            ),
        ] {
            let e = err(&with(round));
            assert!(e.contains(needle), "{round}: {e}");
        }
        let fenced = format!(
            "{}\n[safety]\ngeofence = {{ min = [-6.0, -6.0, 0.0], max = [6.0, 6.0, 3.0] }}\n",
            with("{ dance = \"waggle\", bearing = 0, distance = 12 }")
        );
        let e = err(&fenced);
        assert!(
            e.contains("(17.0, 0.0) m from the follower lies outside the geofence"),
            "{e}"
        );
    }

    #[test]
    fn there_is_no_default_drone() {
        let c = Config::parse("", Path::new("f.toml")).unwrap();
        assert!(c.drones.is_empty() && c.missions.is_empty());
        let e = err("[mission.m]\nrounds = [{ pattern = \"circle\", message = \"x\" }]\n");
        assert!(e.contains("no drone has role \"forager\""), "{e}");
    }

    mod round_trip {
        use super::*;
        use proptest::prelude::*;

        fn pattern() -> impl Strategy<Value = Pattern> {
            prop_oneof![
                Just(Pattern::Triangle),
                Just(Pattern::Circle),
                Just(Pattern::Rectangle)
            ]
        }

        /// Valid configs: unique drones, a named forager and follower whenever
        /// there are several, one message per pattern in each mission.
        fn config() -> impl Strategy<Value = Config> {
            (
                (1usize..3, 1usize..3, any::<u16>(), 1u16..u16::MAX),
                prop::collection::vec(
                    (prop::collection::vec(pattern(), 1..5), "[a-z ]{1,12}"),
                    0..3,
                ),
                (
                    0.0..=1.0f64,
                    1u32..5,
                    0.05..3.0f64,
                    1.0..300.0f64,
                    any::<bool>(),
                ),
                (0.1..2.0f64, 0.0..3.0f64, prop::option::of("[!-~]{1,20}")),
            )
                .prop_map(|(drones, missions, vision, rest)| {
                    let (foragers, followers, navdata_port, api_port) = drones;
                    let roles = std::iter::repeat_n(Role::Forager, foragers)
                        .chain(std::iter::repeat_n(Role::Follower, followers));
                    let drones = roles
                        .enumerate()
                        .map(|(i, role)| DroneConfig {
                            name: format!("{}{i}", role.name()),
                            role,
                            address: IpAddr::V4(Ipv4Addr::new(127, 0, 0, 2 + i as u8)),
                            ports: Ports {
                                navdata: navdata_port,
                                ..Ports::default()
                            },
                            at: None,
                            heading: None,
                        })
                        .collect();
                    let missions = missions
                        .into_iter()
                        .enumerate()
                        .map(|(i, (patterns, word))| {
                            let rounds = patterns
                                .into_iter()
                                .map(|p| RoundConfig::shape(p, &format!("{p}: {word}")))
                                .collect();
                            let mission = MissionConfig {
                                forager: (foragers > 1).then(|| "forager0".to_owned()),
                                follower: (followers > 1).then(|| format!("follower{foragers}")),
                                foragers: None,
                                followers: None,
                                relay: None,
                                rounds,
                            };
                            (format!("m{i}"), mission)
                        })
                        .collect();
                    let (min_confidence, confirmations, interval, watch_timeout, paper) = vision;
                    let (speed, vertex_hover, token) = rest;
                    Config {
                        control: ControlConfig {
                            bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), api_port),
                            token: None,
                            token_file: token.map(PathBuf::from),
                        },
                        reports: ReportsConfig::default(),
                        vision: VisionConfig {
                            method: if paper { Method::Paper } else { Method::Robust },
                            min_confidence,
                            confirmations,
                            interval,
                            watch_timeout,
                            expect_at: [min_confidence, 1.0 - min_confidence],
                        },
                        safety: SafetyPolicy::default(),
                        dance: DanceConfig {
                            speed,
                            vertex_hover,
                            ..DanceConfig::default()
                        },
                        drones,
                        missions,
                    }
                })
        }

        proptest! {
            #[test]
            fn a_written_config_reads_back_the_same(config in config()) {
                prop_assert_eq!(config.validate(), Ok(()));
                let text = toml::to_string(&config).unwrap();
                match Config::parse(&text, Path::new("f.toml")) {
                    Ok(back) => prop_assert_eq!(back, config),
                    Err(e) => prop_assert!(false, "{}\n{}", text, e),
                }
            }
        }
    }

    #[test]
    fn relative_paths_follow_the_config_file() {
        let dir = std::env::temp_dir().join(format!("mrocs-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("d.toml");
        std::fs::write(&file, "[control]\ntoken_file = \"token\"\n").unwrap();
        std::fs::write(dir.join("token"), "s3cret\n").unwrap();
        let c = Config::load(&file).unwrap();
        assert_eq!(c.reports.dir, dir.join("reports"));
        assert_eq!(c.token().unwrap().as_deref(), Some("s3cret"));
        let missing = Config::load(&dir.join("nope.toml"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("nope.toml"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_empty_or_endless_token_file_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("mrocs-token-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("d.toml");
        for (token, needle) in [("token", "is empty"), ("/dev/zero", "larger than")] {
            std::fs::write(&file, format!("[control]\ntoken_file = \"{token}\"\n")).unwrap();
            std::fs::write(dir.join("token"), " \n").unwrap();
            let e = Config::load(&file)
                .unwrap()
                .token()
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{e}");
            assert!(
                e.contains(if token == "token" { "token" } else { token }),
                "{e}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_endless_config_is_refused() {
        let e = Config::load(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
    }
}
