//! A native driver for the Parrot AR.Drone 2.0.
//!
//! - [`proto`] is the sans-IO protocol core: AT commands, navdata, PaVE video
//!   framing, configuration and the client [`Session`](proto::session::Session).
//! - [`drone`] is the thin tokio shell around it: [`Drone`] owns the UDP socket and
//!   the TCP control connection and pumps the session.
//! - [`video`] streams TCP 5555 through PaVE framing into FFmpeg's H.264 decoder,
//!   keeping only the newest picture, and records crash-safely.
//!
//! The shell and the video come with the default feature `io`; without it the
//! crate is the protocol alone (no tokio, no FFmpeg), for pure logic, fuzzing
//! or other runtimes.

#[cfg(feature = "io")]
pub mod drone;
#[cfg(feature = "io")]
pub mod drone_side;
pub mod proto;
#[cfg(feature = "io")]
pub mod telnet;
#[cfg(feature = "io")]
pub mod video;

#[cfg(any(test, feature = "testing"))]
pub mod testing;

#[cfg(feature = "io")]
pub use drone::{ConnectOptions, Drone, DroneAddr, DroneError, Telemetry};

/// The drone's well-known ports (`SC/config.h`).
pub mod ports {
    pub const FTP: u16 = 5551;
    pub const NAVDATA: u16 = 5554;
    pub const VIDEO: u16 = 5555;
    pub const AT: u16 = 5556;
    pub const CONTROL: u16 = 5559;
}
