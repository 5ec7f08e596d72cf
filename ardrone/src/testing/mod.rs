//! Test support (feature `testing`): a scripted drone firmware, sans-IO, and the
//! same firmware on loopback sockets for driver and end-to-end tests.

mod firmware;
#[cfg(feature = "io")]
mod loopback;

pub use firmware::ScriptedDrone;
#[cfg(feature = "io")]
pub use loopback::{Knobs, LoopbackDrone, frames_of, unique_loopback_ip};
