//! A fake AR.Drone 2.0 fleet that any client can fly as if it were real.
//!
//! - [`firmware`]: the sans-IO firmware (AT in; navdata and config dumps out; the
//!   inner flight controller), built on `ardrone::proto`, so both ends share one codec.
//! - [`dynamics`]: the tum_ardrone flight model, ground contact, hover drift.
//! - [`rng`]: a seeded random source, so every run is reproducible.

pub mod dynamics;
pub mod firmware;
pub mod rng;
