//! The command-line contract (see `docs/architecture.md`).

use std::net::IpAddr;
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
    /// Talk to one drone directly.
    Drone(DroneArgs),
    /// Work with captured navdata.
    Navdata {
        #[command(subcommand)]
        command: NavdataCommand,
    },
    /// Work with video files.
    Video {
        #[command(subcommand)]
        command: VideoCommand,
    },
}

#[derive(Debug, Args)]
pub struct DroneArgs {
    /// The drone's IP address (there is no default: a real AR.Drone is usually
    /// 192.168.1.1, a simulated one 127.0.0.2 and up).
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
    /// Seconds to wait for the drone to answer.
    #[arg(long, default_value_t = 5.0)]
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
        #[arg(long, default_value_t = 10.0)]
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
