//! The sans-IO protocol core: codecs and the session state machine. Nothing here
//! touches a socket or reads a clock, so all of it runs in tests with virtual time.

pub mod at;
pub mod config;
pub mod navdata;
pub mod pave;
pub mod session;
pub mod shell;
pub(crate) mod wire;
