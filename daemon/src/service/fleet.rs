//! The configured drones and their connections: connected together at start-up,
//! retried in the background while missing, and summarised for the status API.

use std::time::Duration;

use ardrone::proto::navdata::{DroneState, MajorState, Navdata};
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

/// What became of a command to one drone.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Told {
    pub drone: String,
    /// Navdata received after the command shows it took effect.
    pub confirmed: bool,
    /// Why it is not confirmed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
}

/// How long `land` and `emergency` wait for navdata to show they took effect.
pub const CONFIRM_LIMIT: Duration = Duration::from_secs(2);

/// Whether navdata shows the drone landing or down (motors cut counts: it is
/// coming down, whatever else it says).
pub fn shows_landing(nav: &Navdata) -> bool {
    nav.state.contains(DroneState::EMERGENCY)
        || nav.control_state().is_some_and(|c| {
            matches!(
                c.major,
                MajorState::Landing | MajorState::Landed | MajorState::Default | MajorState::Init
            )
        })
}

/// Whether navdata shows the motors cut.
pub fn shows_motors_cut(nav: &Navdata) -> bool {
    nav.state.contains(DroneState::EMERGENCY)
}

/// A command on its way to each configured drone: what [`confirm_all`] waits on.
#[derive(Debug)]
pub struct Sent(Vec<(String, Delivery)>);

/// The drone and when its command went to its driver, or why it did not.
type Delivery = Result<(Drone, tokio::time::Instant), String>;

/// Sends a command to every connected drone (each driver sends it on its next
/// tick).
pub async fn send_all<'a, F, Fut>(slots: impl IntoIterator<Item = &'a Slot>, command: F) -> Sent
where
    F: Fn(Drone) -> Fut,
    Fut: std::future::Future<Output = Result<(), ardrone::DroneError>>,
{
    let mut sent = Vec::new();
    for slot in slots {
        let name = slot.config.name.clone();
        let Some(drone) = slot.drone.clone() else {
            sent.push((name, Err("not connected".to_owned())));
            continue;
        };
        let since = tokio::time::Instant::now();
        let result = match command(drone.clone()).await {
            Ok(()) => Ok((drone, since)),
            Err(e) => Err(format!("not sent: {e}")),
        };
        sent.push((name, result));
    }
    Sent(sent)
}

/// Waits, up to [`CONFIRM_LIMIT`] for all together, for each drone's navdata
/// newer than the command to show (`shows`) that it took effect: a drone whose
/// link is gone is reported, never counted as done.
pub async fn confirm_all(sent: Sent, shows: fn(&Navdata) -> bool) -> Vec<Told> {
    let mut answers = JoinSet::new();
    let mut told = Vec::new();
    for (i, (name, result)) in sent.0.into_iter().enumerate() {
        told.push(Told {
            drone: name,
            confirmed: false,
            why: None,
        });
        match result {
            Ok((drone, since)) => {
                answers.spawn(async move { (i, confirm(drone, since, shows).await) });
            }
            Err(why) => told[i].why = Some(why),
        }
    }
    while let Some(answer) = answers.join_next().await {
        if let Ok((i, why)) = answer {
            told[i].confirmed = why.is_none();
            told[i].why = why;
        }
    }
    for t in told.iter().filter(|t| !t.confirmed) {
        tracing::error!(drone = %t.drone, "not confirmed: {}", t.why.as_deref().unwrap_or("?"));
    }
    told
}

/// Waits for navdata newer than `since` that `shows` the command took effect;
/// why not, if it never came.
async fn confirm(
    drone: Drone,
    since: tokio::time::Instant,
    shows: fn(&Navdata) -> bool,
) -> Option<String> {
    let mut telemetry = drone.telemetry();
    let seen = telemetry.wait_for(|t| {
        t.received_at.is_some_and(|at| at >= since) && t.navdata.as_ref().is_some_and(shows)
    });
    match tokio::time::timeout(CONFIRM_LIMIT, seen).await {
        Ok(Ok(_)) => None,
        Ok(Err(_)) => Some("the driver stopped".into()),
        Err(_) => Some(unconfirmed_why(&drone.telemetry().borrow(), since)),
    }
}

/// Why navdata did not confirm a command sent at `since`.
fn unconfirmed_why(t: &Telemetry, since: tokio::time::Instant) -> String {
    let limit = CONFIRM_LIMIT.as_secs_f64();
    if t.link == LinkState::Lost {
        return format!("the link is lost: no navdata within {limit} s of the command");
    }
    match (&t.navdata, t.received_at) {
        (Some(nav), Some(at)) if at >= since => format!(
            "navdata still shows {} after {limit} s",
            nav.control_state()
                .map_or("no control state".to_owned(), |c| c.to_string())
        ),
        _ => format!("no navdata within {limit} s"),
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
    /// Roll, pitch and yaw, degrees (navdata's demo option).
    pub attitude_deg: Option<[f64; 3]>,
    /// Velocity (navdata's vx, vy, vz), m/s.
    pub velocity_mps: Option<[f64; 3]>,
    /// The newest navdata's sequence number and how many packets were taken
    /// in: a reader sampling both sees the rate and the loss.
    pub navdata_sequence: Option<u32>,
    pub navdata_accepted: u64,
    pub link_losses: u64,
    /// The longest time between two command ticks this daemon sent the drone
    /// (ms; every 30 ms when all is well), and how many were over 50 ms.
    pub at_tick_gap_max_ms: Option<f64>,
    pub at_late_ticks: u64,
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
            // The demo option's angles are in millidegrees, speeds in mm/s.
            attitude_deg: demo.map(|d| [d.phi, d.theta, d.psi].map(|a| f64::from(a) / 1000.0)),
            velocity_mps: demo.map(|d| [d.vx, d.vy, d.vz].map(|v| f64::from(v) / 1000.0)),
            navdata_sequence: nav.map(|n| n.sequence),
            navdata_accepted: telemetry.map_or(0, |t| t.stats.navdata_accepted),
            link_losses: telemetry.map_or(0, |t| t.stats.link_losses),
            at_tick_gap_max_ms: telemetry
                .map(|t| t.stats.at_tick_gap_max_us)
                .filter(|&us| us > 0)
                .map(|us| us as f64 / 1000.0),
            at_late_ticks: telemetry.map_or(0, |t| t.stats.at_late_ticks),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardrone::proto::navdata::{ControlState, Demo};
    use ardrone::proto::session::SessionStats;

    fn nav(major: MajorState, state: DroneState) -> Navdata {
        let mut nav = Navdata {
            state,
            ..Navdata::default()
        };
        nav.options.demo = Some(Demo {
            ctrl_state: ControlState { major, minor: 0 }.raw(),
            ..Demo::default()
        });
        nav
    }

    #[test]
    fn landing_and_cut_motors_are_read_from_navdata() {
        let flying = nav(MajorState::Hovering, DroneState::FLY);
        assert!(!shows_landing(&flying) && !shows_motors_cut(&flying));
        assert!(shows_landing(&nav(MajorState::Landing, DroneState::FLY)));
        assert!(shows_landing(&nav(MajorState::Landed, DroneState::empty())));
        let cut = nav(MajorState::Hovering, DroneState::EMERGENCY);
        assert!(shows_landing(&cut) && shows_motors_cut(&cut));
    }

    #[test]
    fn an_unconfirmed_command_says_what_was_seen() {
        let since = tokio::time::Instant::now();
        let telemetry = |link, nav: Option<Navdata>, received_at| Telemetry {
            link,
            ready: true,
            navdata: nav,
            received_at,
            stats: SessionStats::default(),
        };
        let lost = telemetry(LinkState::Lost, None, None);
        assert!(unconfirmed_why(&lost, since).starts_with("the link is lost"));
        let stale = telemetry(LinkState::Up, None, None);
        assert!(unconfirmed_why(&stale, since).starts_with("no navdata within 2 s"));
        let hovering = nav(MajorState::Hovering, DroneState::FLY);
        let still = telemetry(LinkState::Up, Some(hovering), Some(since));
        let why = unconfirmed_why(&still, since);
        assert!(why.contains("still shows HOVERING"), "{why}");
    }
}
