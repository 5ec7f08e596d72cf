//! The command-line contract (see `docs/architecture.md`).

use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "mrocs",
    version,
    about = "MRoCS: passive action recognition for AR.Drone 2.0 swarms"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The whole mission against an embedded simulator: a forager on 127.0.0.2
    /// dances, a follower on 127.0.0.3 films it and decodes the message.
    Demo(DemoArgs),
    /// The ground-station service (systemd `Type=notify`): flies the configured
    /// drones, serves the control API, writes a report for every mission run.
    Daemon {
        #[arg(long)]
        config: PathBuf,
    },
    /// Validate a daemon config without flying anything.
    CheckConfig {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// A running daemon's drones and mission.
    Status {
        #[command(flatten)]
        api: ApiArgs,
        #[arg(long)]
        json: bool,
    },
    /// Start a mission on a running daemon.
    Mission {
        #[command(subcommand)]
        command: MissionCommand,
    },
    /// Land every drone of a running daemon (and end its mission).
    Land {
        #[command(flatten)]
        api: ApiArgs,
        #[arg(long)]
        json: bool,
    },
    /// Cut every drone's motors now. They fall.
    Emergency {
        #[command(flatten)]
        api: ApiArgs,
        #[arg(long)]
        json: bool,
    },
    /// Talk to one drone directly.
    Drone(DroneArgs),
    /// Run simulated AR.Drone 2.0s on loopback addresses until interrupted.
    Sim(SimArgs),
    /// Work with captured navdata.
    Navdata {
        #[command(subcommand)]
        command: NavdataCommand,
    },
    /// Recognise the pattern a drone flies in a video (a PaVE capture or any file
    /// FFmpeg reads).
    Recognize {
        file: PathBuf,
        /// `robust` (tracking and trajectory shape; the default) or `paper` (the
        /// paper's Algorithm 1 exactly).
        #[arg(long, default_value = "robust")]
        method: vision::Method,
        #[arg(long)]
        json: bool,
        /// Write the fused mask, the filled shape and the track as PNGs here.
        #[arg(long)]
        debug_dir: Option<PathBuf>,
        /// Where in the picture the dance is expected, as fractions of its width
        /// and height (the daemon's `[vision] expect_at`; a follower's recording
        /// is judged as it was live with `0.5,0.5`). Robust method only.
        #[arg(long, value_name = "X,Y", value_parser = picture_point)]
        expect_at: Option<[f64; 2]>,
        /// Detect on the frame reduced this many times each way: 1 (the
        /// default) or 2 (about 2.4 times as fast, worse on far dancers and on
        /// waggles; docs/vision.md). Robust method only.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
        detect_scale: u8,
    },
    /// The paper's experiment reproduced on rendered flights: confusion matrices
    /// and sensitivity / precision for both methods, beside the paper's.
    Eval(EvalArgs),
    /// Work with video files.
    Video {
        #[command(subcommand)]
        command: VideoCommand,
    },
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// One pattern; `shapes` (the paper's experiment: one round of each shape);
    /// or `all` (the three shapes, then a waggle dance naming a place, which the
    /// follower flies to and lands on). `waggle` flies the dance alone.
    #[arg(long, default_value = "all", value_parser = ["all", "shapes", "triangle", "circle", "rectangle", "waggle"])]
    pub pattern: String,
    /// The waggle dance's bearing, degrees clockwise from the follower's line of
    /// sight to the forager (default: random).
    #[arg(long, value_name = "DEG", value_parser = bearing)]
    pub bearing: Option<f64>,
    /// The waggle dance's distance from the dance, metres, 3 to 15 in the demo's
    /// field (default: random, 8 to 15).
    #[arg(long, value_name = "M", value_parser = demo_distance)]
    pub distance: Option<f64>,
    /// Print one JSON summary instead of the human lines.
    #[arg(long)]
    pub json: bool,
    /// Where the report goes (a folder per run inside).
    #[arg(long, default_value = "mrocs-demo")]
    pub out: PathBuf,
    /// The simulated forager's address; the follower takes the next one. Loopback only.
    #[arg(long, default_value = "127.0.0.2")]
    pub addr: Ipv4Addr,
    /// `indoor` (a textured room) or `outdoor` (grass and sky).
    #[arg(long, default_value = "indoor")]
    pub env: sim::render::Environment,
    /// The follower's recogniser: `robust` (the default) or `paper` (the paper's
    /// Algorithm 1 exactly).
    #[arg(long, default_value = "robust")]
    pub method: vision::Method,
    #[command(flatten)]
    pub wind: WindArgs,
    /// Fly the swarm instead of the paper's pair (seven simulated drones):
    /// one forager and three followers (`watchers`), a three-hop `relay`, two
    /// foragers in `competition`, or `all` of them one after another.
    #[arg(long, value_name = "PART", num_args = 0..=1, default_missing_value = "all", conflicts_with_all = ["pattern", "bearing", "distance"])]
    pub swarm: Option<SwarmPart>,
    /// Serve the live dashboard while the demo flies (its URL is printed first).
    #[arg(long)]
    pub ui: bool,
    /// Where the dashboard listens, with `--ui`. Loopback only: the demo's
    /// dashboard has no token.
    #[arg(long, default_value = "127.0.0.1:7412", value_name = "ADDR")]
    pub ui_addr: std::net::SocketAddr,
    /// Write every simulated drone's true pose at 20 Hz to this CSV.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
}

/// What `mrocs demo --swarm` flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SwarmPart {
    All,
    Watchers,
    Relay,
    Competition,
}

impl SwarmPart {
    /// The missions of examples/sim.toml it flies, in order.
    pub fn missions(self) -> Vec<&'static str> {
        match self {
            Self::All => vec!["watchers", "relay", "competition"],
            Self::Watchers => vec!["watchers"],
            Self::Relay => vec!["relay"],
            Self::Competition => vec!["competition"],
        }
    }
}

fn demo_distance(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(d) if (3.0..=15.0).contains(&d) => Ok(d),
        _ => Err(format!(
            "{text:?}: a distance of 3 to 15 m (the simulated field's geofence)"
        )),
    }
}

/// The simulated weather.
#[derive(Debug, Clone, Copy, Args)]
pub struct WindArgs {
    /// Mean wind speed, m/s (0 to 12), gusting by a fifth: the drones lean
    /// into it and sway with the gusts.
    #[arg(long, value_name = "M_PER_S", default_value_t = 0.0, value_parser = wind_speed)]
    pub wind: f64,
    /// Where the wind blows from, degrees clockwise from north (the follower
    /// faces north).
    #[arg(long, value_name = "DEGREES", default_value_t = 270.0, value_parser = bearing)]
    pub wind_from: f64,
}

impl WindArgs {
    pub fn weather(&self) -> sim::dynamics::Weather {
        sim::dynamics::Weather::blowing(self.wind, self.wind_from.to_radians())
    }
}

/// `--pose INDEX=x,y,z,yaw` (public for the fuzz target).
pub fn pose(text: &str) -> Result<(usize, sim::dynamics::Body), String> {
    crate::commands::parse_pose(text).map_err(|e| format!("{e:#}"))
}

/// `--fault INDEX=key:value,...` (public for the fuzz target).
pub fn faults(text: &str) -> Result<(usize, sim::faults::Faults), String> {
    crate::commands::parse_faults(text).map_err(|e| format!("{e:#}"))
}

/// `WIDTHxHEIGHT`, even, within what the renderer and the encoders take.
pub fn frame_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text.split_once('x').ok_or("WIDTHxHEIGHT, e.g. 320x180")?;
    let (Ok(w), Ok(h)) = (w.parse::<u32>(), h.parse::<u32>()) else {
        return Err("WIDTHxHEIGHT in whole pixels, e.g. 320x180".into());
    };
    if (64..=1280).contains(&w) && (36..=720).contains(&h) && w % 2 == 0 && h % 2 == 0 {
        Ok((w, h))
    } else {
        Err("width 64..1280 and height 36..720, both even".into())
    }
}

fn picture_point(text: &str) -> Result<[f64; 2], String> {
    let (x, y) = text.split_once(',').ok_or("X,Y, e.g. 0.5,0.5")?;
    let (x, y) = (number(x, "fraction")?, number(y, "fraction")?);
    if (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y) {
        Ok([x, y])
    } else {
        Err("both fractions of the picture, 0 to 1".into())
    }
}

/// A number on the command line (checked further by the caller).
fn number(text: &str, what: &str) -> Result<f64, String> {
    text.parse()
        .map_err(|_| format!("{text:?} is not a {what}"))
}

fn wind_speed(text: &str) -> Result<f64, String> {
    let v = number(text, "number")?;
    if !(0.0..=12.0).contains(&v) {
        return Err(format!(
            "{v} m/s is outside 0 to 12 m/s (an AR.Drone 2.0 cannot hold against more)"
        ));
    }
    Ok(v)
}

/// The longest duration any command takes: a week.
const MAX_SECONDS: f64 = 7.0 * 86_400.0;

/// A duration in seconds on the command line: a number above zero, at most a
/// week (NaN, infinities and negatives are refused here, not deep inside).
fn seconds(text: &str) -> Result<f64, String> {
    let v = number(text, "number of seconds")?;
    if !(v > 0.0 && v <= MAX_SECONDS) {
        return Err(format!(
            "{text} s: a duration is above 0 and at most a week ({MAX_SECONDS} s)"
        ));
    }
    Ok(v)
}

fn bearing(text: &str) -> Result<f64, String> {
    let v = number(text, "number")?;
    if !v.is_finite() {
        return Err(format!("{text:?} is not a bearing"));
    }
    Ok(v.rem_euclid(360.0))
}

/// Where the daemon's control API is.
#[derive(Debug, Args)]
pub struct ApiArgs {
    /// The API's address (`host:port`).
    #[arg(long, env = "MROCS_API", default_value = "127.0.0.1:7411")]
    pub api: String,
    /// The bearer token, if the daemon wants one.
    #[arg(long, env = "MROCS_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Take the address and the token from this daemon config instead (it wins
    /// over `--api` and `--token`).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum MissionCommand {
    /// Start the mission NAME from the daemon's config.
    Start {
        name: String,
        #[command(flatten)]
        api: ApiArgs,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Write the tables (results.md), every trial (trials.json) and the figures
    /// (confusion-*.png, extent.png) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// One condition, or all three when not given.
    #[arg(long, value_enum)]
    pub condition: Option<Condition>,
    /// `test`: seeds nothing was tuned on (the figures to report); `dev`: the seeds
    /// to tune on.
    #[arg(long, value_enum, default_value_t = Split::Test)]
    pub split: Split,
    /// Sequences per class and condition (the paper flew 12).
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u16).range(1..=1000))]
    pub per_class: u16,
    /// Waggle dances per condition, with random bearings and distances of 3 to
    /// 30 m (0: none).
    #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u16).range(0..=1000))]
    pub waggles: u16,
    /// Rendered frame size, WIDTHxHEIGHT (default: 320x180 for the paper's
    /// conditions, the drone's 640x360 for the field).
    #[arg(long, value_parser = frame_size)]
    pub size: Option<(u32, u32)>,
    /// Seeds the sequences within the split: the same seed gives the same tables.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Keep the compressed field sequences here, with a manifest.json that
    /// `--videos` (and the benchmarks) read back.
    #[arg(long, conflicts_with = "videos")]
    pub save_videos: Option<PathBuf>,
    /// Evaluate the labelled videos listed in DIR/manifest.json instead of
    /// rendering (e.g. videos made by another renderer, or your own flights).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["condition", "size", "seed", "per_class", "waggles"])]
    pub videos: Option<PathBuf>,
    /// Run one method only (default: both, the robust one and the paper's).
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// Sequences evaluated at once (default: one per core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=16))]
    pub jobs: Option<u16>,
    /// The robust method detects on the frame reduced this many times each way:
    /// 1 (the default) or 2 (faster, worse on far dancers; docs/vision.md).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub detect_scale: u8,
}

/// A recogniser, as the command line names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// Tracking, stabilisation and the trajectory classifier (the default).
    Robust,
    /// The paper's Algorithm 1, exactly.
    Paper,
}

impl From<MethodArg> for vision::Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Robust => Self::Robust,
            MethodArg::Paper => Self::Paper,
        }
    }
}

/// The rendered conditions of `mrocs eval`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, clap::ValueEnum, serde::Serialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// The paper's simulation: face-on, steady, clean.
    SimulationLike,
    /// Harder views of the paper's real flights: up to 60° off-axis, rotated,
    /// a slightly shaking camera, clutter.
    RealLike,
    /// A hovering follower as it really is: sway to 2.5°, yaw drift, 4 to 11 m,
    /// noise, flicker, pillars, crossing drones, H.264 and MPEG-4 compression.
    Field,
}

/// Which seeds: kept apart so that what was tuned on is never what is reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Split {
    Dev,
    Test,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Self::Dev => "dev",
            Self::Test => "test",
        }
    }
}

#[derive(Debug, Args)]
pub struct SimArgs {
    /// How many drones. The first is a forager 5 m in front of the second, a
    /// follower facing it; more stand in a row beside the follower.
    #[arg(long, default_value_t = 2)]
    pub drones: usize,
    /// The first drone's address; the others take the next ones. Loopback only.
    #[arg(long, default_value = "127.0.0.2")]
    pub addr: Ipv4Addr,
    /// `indoor` (a textured room) or `outdoor` (grass and sky).
    #[arg(long, default_value = "indoor")]
    pub env: sim::render::Environment,
    /// Fixes drift, noise and textures: the same seed gives the same run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A starting pose, `INDEX=x,y,z,yaw_degrees` (metres; x north, y east, z up;
    /// yaw clockwise from north). Repeat for several drones.
    #[arg(long = "pose", value_name = "INDEX=X,Y,Z,YAW", value_parser = pose)]
    pub poses: Vec<(usize, sim::dynamics::Body)>,
    /// Faults for one drone, `INDEX=KEY:VALUE,...` with keys navdata-loss,
    /// navdata-dup, navdata-reorder, navdata-delay-ms, at-loss, at-dup, at-reorder,
    /// at-delay-ms (probabilities 0..1, delays in ms), corrupt (checksum
    /// probability) and video-stall (true/false). Repeat for several drones.
    #[arg(long = "fault", value_name = "INDEX=KEY:VALUE,...", value_parser = faults)]
    pub faults: Vec<(usize, sim::faults::Faults)>,
    /// Write every drone's true pose at 20 Hz to this CSV.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Do not render or stream video.
    #[arg(long)]
    pub no_video: bool,
    /// Where each drone's telnet shell listens (a real drone's is on 23).
    #[arg(long, default_value_t = sim::server::SIM_TELNET_PORT)]
    pub telnet_port: u16,
    /// Stop after this many seconds instead of waiting for Ctrl-C.
    #[arg(long, value_parser = seconds)]
    pub seconds: Option<f64>,
    #[command(flatten)]
    pub wind: WindArgs,
}

#[derive(Debug, Args)]
pub struct DroneArgs {
    /// The drone's IP address. There is no default: a real AR.Drone answers on its
    /// own Wi-Fi network (see the README), a simulated one on 127.0.0.2 and up.
    #[arg(long)]
    pub addr: IpAddr,
    #[arg(long, default_value_t = ardrone::ports::NAVDATA)]
    pub navdata_port: u16,
    #[arg(long, default_value_t = ardrone::ports::VIDEO)]
    pub video_port: u16,
    #[arg(long, default_value_t = ardrone::ports::AT)]
    pub at_port: u16,
    #[arg(long, default_value_t = ardrone::ports::CONTROL)]
    pub control_port: u16,
    /// The telnet shell's port (`wifi`; the simulator's is 2323).
    #[arg(long, default_value_t = ardrone::telnet::PORT)]
    pub telnet_port: u16,
    /// Seconds to wait for the drone to answer.
    #[arg(long, default_value_t = 5.0, value_parser = seconds)]
    pub timeout: f64,
    #[command(subcommand)]
    pub command: DroneCommand,
}

#[derive(Debug, Subcommand)]
pub enum DroneCommand {
    /// Link, flight state, battery, altitude, attitude and firmware version.
    Status {
        #[arg(long)]
        json: bool,
    },
    /// Take off and wait until airborne. The drone hovers once this command exits,
    /// and its firmware lands it after about two seconds without a ground station.
    Takeoff,
    /// Land and wait until landed.
    Land,
    /// Cut the motors now.
    Emergency,
    /// Clear an emergency (motors cut) once the drone is on the ground, so it
    /// can take off again.
    Reset,
    /// Read or change the configuration.
    Config {
        #[command(subcommand)]
        command: ConfigCommand,
    },
    /// Record navdata.
    Navdata {
        #[command(subcommand)]
        command: RecordCommand,
    },
    /// Record video.
    Video {
        #[command(subcommand)]
        command: RecordCommand,
    },
    /// Move the drone off its own access point onto a shared network, over its
    /// telnet shell (docs/operations.md, "Two real drones").
    Wifi {
        #[command(subcommand)]
        command: WifiCommand,
    },
}

#[derive(Debug, Subcommand)]
pub enum WifiCommand {
    /// Join the open network SSID at a fixed address, then wait for the drone
    /// to answer there (connect this machine to SSID meanwhile).
    Join {
        #[arg(long)]
        ssid: String,
        /// The drone's address on that network.
        #[arg(long)]
        address: Ipv4Addr,
        #[arg(long, default_value = "255.255.255.0")]
        netmask: Ipv4Addr,
        /// Rejoin after every boot (a script on the drone's /data; undo with
        /// `wifi forget`).
        #[arg(long)]
        persist: bool,
        /// How long to wait for the drone on its new address, seconds.
        #[arg(long, default_value_t = 60.0, value_parser = seconds)]
        wait: f64,
    },
    /// Undo `wifi join --persist`: from its next boot the drone is its own
    /// access point again.
    Forget,
}

#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Print the configuration dump, or one key of it.
    Get {
        key: Option<String>,
        #[arg(long)]
        json: bool,
    },
    /// Set one key; succeeds once the drone acknowledges it.
    Set { key: String, value: String },
}

#[derive(Debug, Subcommand)]
pub enum RecordCommand {
    /// Record to FILE for a number of seconds (navdata: JSON lines, one packet
    /// each; video: an MP4, written as FILE.h264 while recording).
    Record {
        file: PathBuf,
        #[arg(long, default_value_t = 10.0, value_parser = seconds)]
        seconds: f64,
    },
}

#[derive(Debug, Subcommand)]
pub enum NavdataCommand {
    /// Decode one captured navdata datagram.
    Decode {
        /// A file holding exactly one navdata datagram, as received on UDP 5554.
        file: PathBuf,
        /// Print one JSON object instead of the human summary.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
pub enum VideoCommand {
    /// Decode a raw PaVE capture or any video FFmpeg reads into numbered PNG frames.
    Decode {
        file: PathBuf,
        /// The folder for `frame-000001.png`, ...; created if missing.
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn frame_sizes_are_even_and_in_range() {
        assert_eq!(frame_size("320x180"), Ok((320, 180)));
        assert_eq!(frame_size("1280x720"), Ok((1280, 720)));
        for bad in ["321x180", "32x18", "4000x2000", "320", "axb", "-320x180"] {
            assert!(frame_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_picture_point_is_two_fractions() {
        assert_eq!(picture_point("0.5,0.25"), Ok([0.5, 0.25]));
        for bad in ["0.5", "1.5,0.5", "0.5,-0.1", "a,b", "NaN,0.5", ""] {
            assert!(picture_point(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn methods_and_worlds_are_typed_values() {
        let cli = Cli::try_parse_from(["mrocs", "demo", "--env", "outdoor", "--method", "paper"])
            .unwrap();
        let Command::Demo(demo) = cli.command else {
            panic!("not the demo");
        };
        assert_eq!(demo.env, sim::render::Environment::Outdoor);
        assert_eq!(demo.method, vision::Method::Paper);
        let err = Cli::try_parse_from(["mrocs", "demo", "--env", "mars"]).unwrap_err();
        assert!(err.to_string().contains("indoor or outdoor"), "{err}");
    }
}
