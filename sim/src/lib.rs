//! A fake AR.Drone 2.0 fleet that any client can fly as if it were real.
//!
//! This crate will own the firmware state machine (REF / PCMD / CONFIG / ACK /
//! watchdog), flight dynamics, navdata at 15 / 200 Hz, the TCP 5559 config dump,
//! camera rendering of a shared world, H.264 encoding and PaVE over TCP 5555, and
//! fault injection, all built on `ardrone::proto`. See the "Simulator" issue.
