//! Sans-IO mission logic: `tick(now, telemetry, detections) -> commands`.
//!
//! Built so far:
//! - [`plan`]: flight plans as serde specs and the timed set-point path;
//! - [`estimate`]: dead reckoning from navdata;
//! - [`control`]: PID control to a moving set-point, as PCMD.
//!
//! Still to come (the "Mission layer" issue): the forager and follower state
//! machines, the safety policy (battery, link loss, geofence, timeouts) and the
//! message vocabulary.

pub mod control;
pub mod estimate;
pub mod plan;
