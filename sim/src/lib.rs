//! A fake AR.Drone 2.0 fleet that any client can fly as if it were real.
//!
//! - [`firmware`]: the sans-IO firmware (AT in; navdata and config dumps out; the
//!   inner flight controller), built on `ardrone::proto`, so both ends share one codec.
//! - [`dynamics`]: the tum_ardrone flight model, ground contact, hover drift.
//! - [`camera`] and [`render`]: the calibrated front camera and a ray-cast view of
//!   the shared world (room or outdoors, the other drones at true size, LEDs,
//!   exposure and noise).
//! - [`encoder`]: libx264 through ffmpeg-next, framed as PaVE.
//! - [`faults`]: seeded packet loss, duplication, reordering, delay.
//! - [`server`]: the I/O shell, every drone on its own loopback address with the
//!   real ports, stepped on tokio's clock (real time, or virtual time under a
//!   paused runtime).
//! - [`rng`]: a seeded random source, so every run is reproducible.
//! - [`virtual_drone`]: the real client session flying the firmware in virtual
//!   time, without sockets, for tests.

pub mod camera;
pub mod dance;
pub mod dynamics;
pub mod encoder;
pub mod faults;
pub mod firmware;
pub mod render;
pub mod rng;
pub mod server;
pub mod shell;
pub mod virtual_drone;

pub use server::{DroneSpec, FLEET_LAYOUT, SimConfig, Simulator, fleet_start};
