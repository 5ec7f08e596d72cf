//! Sans-IO mission logic: `tick(now, telemetry, detections) -> commands`.
//!
//! This crate will own pattern flight plans, state estimation from navdata, PID
//! control to a moving setpoint, the forager and follower state machines, the
//! safety policy (battery, link loss, geofence, timeouts) and the message
//! vocabulary that maps patterns to meanings. See the "Mission layer" issue.
