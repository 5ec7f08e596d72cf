//! The configured drones and their connections: connected together at start-up,
//! retried in the background while missing, and summarised for the status API.

use std::time::Duration;

use ardrone::proto::navdata::DroneState;
use ardrone::proto::session::LinkState;
use ardrone::{ConnectOptions, Drone, Telemetry};
use serde::Serialize;
use tokio::task::JoinSet;

use crate::config::{DroneConfig, Role};

/// One configured drone, connected or not.
#[derive(Debug)]
pub struct Slot {
    pub config: DroneConfig,
    pub drone: Option<Drone>,
    /// Why the last connection attempt failed.
    pub error: Option<String>,
    /// A connection attempt is under way.
    pub connecting: bool,
}

/// How long each connection attempt waits for the drone's first navdata.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

pub async fn connect(config: &DroneConfig) -> Result<Drone, ardrone::DroneError> {
    let options = ConnectOptions {
        connect_timeout: CONNECT_TIMEOUT,
        ..ConnectOptions::default()
    };
    Drone::connect(config.addr(), options).await
}

/// Connects every drone at once; the ones that do not answer come back missing.
pub async fn connect_all(configs: &[DroneConfig]) -> Vec<Slot> {
    let mut attempts = JoinSet::new();
    for (i, config) in configs.iter().cloned().enumerate() {
        attempts.spawn(async move { (i, connect(&config).await) });
    }
    let mut slots: Vec<Slot> = configs.iter().cloned().map(Slot::new).collect();
    while let Some(Ok((i, result))) = attempts.join_next().await {
        slots[i].settle(result);
    }
    slots
}

impl Slot {
    /// Not connected (yet).
    pub fn new(config: DroneConfig) -> Self {
        Self {
            config,
            drone: None,
            error: None,
            connecting: false,
        }
    }

    /// Takes the result of a connection attempt.
    pub fn settle(&mut self, result: Result<Drone, ardrone::DroneError>) {
        self.connecting = false;
        match result {
            Ok(drone) => {
                tracing::info!(drone = %self.config.name, addr = %self.config.address, "connected");
                self.drone = Some(drone);
                self.error = None;
            }
            Err(e) => {
                if self.error.is_none() {
                    tracing::warn!(drone = %self.config.name, "missing: {e}");
                }
                self.error = Some(e.to_string());
            }
        }
    }

    pub fn status(&self) -> DroneStatus {
        let telemetry = self.drone.as_ref().map(|d| d.telemetry().borrow().clone());
        DroneStatus::new(&self.config, telemetry.as_ref(), self.error.clone())
    }

    /// Whether navdata says it is off the ground.
    pub fn flying(&self) -> bool {
        self.drone.as_ref().is_some_and(|d| {
            d.telemetry()
                .borrow()
                .navdata
                .as_ref()
                .is_some_and(|n| n.state.contains(DroneState::FLY))
        })
    }
}

/// How a link is named in status, logs and events.
pub fn link_name(link: LinkState) -> &'static str {
    match link {
        LinkState::Connecting => "connecting",
        LinkState::Up => "up",
        LinkState::Lost => "lost",
    }
}

impl Slot {
    /// Connected, and navdata flowing.
    pub fn linked(&self) -> bool {
        self.drone
            .as_ref()
            .is_some_and(|d| d.telemetry().borrow().link == LinkState::Up)
    }
}

/// One drone, as `mrocs status` shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DroneStatus {
    pub name: String,
    pub role: Role,
    pub address: String,
    /// `up`, `lost`, `connecting` or `missing` (never answered).
    pub link: &'static str,
    /// The firmware's control state (`LANDED`, `HOVERING`, ...).
    pub flight_state: Option<String>,
    pub battery_percent: Option<u32>,
    pub altitude_m: Option<f64>,
    pub emergency: bool,
    pub error: Option<String>,
}

impl DroneStatus {
    pub fn new(config: &DroneConfig, telemetry: Option<&Telemetry>, error: Option<String>) -> Self {
        let nav = telemetry.and_then(|t| t.navdata.as_ref());
        let demo = nav.and_then(|n| n.options.demo);
        Self {
            name: config.name.clone(),
            role: config.role,
            address: config.address.to_string(),
            link: telemetry.map_or("missing", |t| link_name(t.link)),
            flight_state: nav.and_then(|n| n.control_state()).map(|c| c.to_string()),
            battery_percent: demo.map(|d| d.vbat_flying_percentage),
            altitude_m: demo.map(|d| f64::from(d.altitude) / 1000.0),
            emergency: nav.is_some_and(|n| n.state.contains(DroneState::EMERGENCY)),
            error,
        }
    }
}
