//! A native driver for the Parrot AR.Drone 2.0.
//!
//! [`proto`] is the sans-IO protocol core: AT commands, navdata, PaVE video framing,
//! configuration and the client [`Session`](proto::session::Session) state machine.
//! The async shell around it (sockets, timers, H.264 decoding) builds on it.

pub mod proto;

/// The drone's well-known ports (`SC/config.h`).
pub mod ports {
    pub const FTP: u16 = 5551;
    pub const NAVDATA: u16 = 5554;
    pub const VIDEO: u16 = 5555;
    pub const AT: u16 = 5556;
    pub const CONTROL: u16 = 5559;
}
