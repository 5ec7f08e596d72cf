//! `mrocs`: the MRoCS ground station.
//!
//! The library half of the `mrocs` binary: the command line, the daemon's config,
//! the service (supervisor, sd_notify, signals, control API, mission runner,
//! reports), the demo, and the simulator front end. Each subcommand lives in
//! `commands/`. It is a library so that the fuzz targets reach the config parser.

pub mod cli;
pub mod commands;
pub mod config;
pub mod input;
pub mod logging;
pub mod media;
pub mod service;
