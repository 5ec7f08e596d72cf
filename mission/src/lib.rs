//! Sans-IO mission logic: `tick(now, telemetry, detections) -> commands`.
//!
//! Built so far:
//! - [`plan`]: flight plans as serde specs and the timed set-point path;
//! - [`estimate`]: dead reckoning from navdata;
//! - [`control`]: PID control to a moving set-point, as PCMD;
//! - [`safety`]: battery, link-loss, geofence and ceiling verdicts;
//! - [`forager`]: the dancer's state machine, with a timeout on every step;
//! - [`follower`]: the watcher's state machine: stand-off hover, recognition,
//!   the decoded message;
//! - [`vocabulary`]: what each pattern means;
//! - [`waggle`]: the waggle dance, a message that carries a place.

pub mod control;
pub mod estimate;
pub mod follower;
pub mod forager;
pub mod plan;
pub mod safety;
pub mod vocabulary;
pub mod waggle;
