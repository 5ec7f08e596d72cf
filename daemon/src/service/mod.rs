//! `mrocs daemon --config FILE`: the ground station as a service. One task owns
//! all state (the config, the drones, the mission in flight) and serves, in turn:
//! signals, control-API requests, the end of a mission, reconnections, and a
//! housekeeping tick for sd_notify's STATUS= and WATCHDOG=1.

pub mod admission;
pub mod api;
pub mod campaign;
pub mod dashboard;
pub mod fleet;
pub mod live;
pub mod report;
pub mod round;
pub mod runner;
pub mod sight;
pub mod system;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use ardrone::Drone;
use serde::Serialize;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::{JoinHandle, JoinSet};
use tokio_util::sync::CancellationToken;

use crate::config::{Config, DroneConfig};
use fleet::{DroneStatus, Slot};
use live::Live;
use report::Summary;
use runner::{Directive, Member, MissionSpec, MissionStatus};
use system::{Intent, Notifier, Signals};

/// What the control API asks of the daemon.
#[derive(Debug)]
pub enum Request {
    Status(oneshot::Sender<DaemonStatus>),
    Start {
        mission: String,
        reply: oneshot::Sender<Result<Started, Refusal>>,
    },
    Land(oneshot::Sender<Action>),
    Emergency(oneshot::Sender<Action>),
}

/// The whole daemon, as `mrocs status` shows it.
#[derive(Debug, Clone, Serialize)]
pub struct DaemonStatus {
    pub version: &'static str,
    pub config: PathBuf,
    pub uptime_s: f64,
    /// One line, as systemd's STATUS= shows it.
    pub summary: String,
    pub drones: Vec<DroneStatus>,
    /// The missions the config defines.
    pub missions: Vec<String>,
    /// The mission in flight (the last started, if several fly), or the last one.
    pub mission: Option<MissionStatus>,
    pub mission_running: bool,
    /// Every mission in flight: missions on disjoint drones fly at once.
    pub in_flight: Vec<MissionStatus>,
    /// The safety box the drones keep to, metres (the dashboard's map).
    pub geofence: Option<mission::safety::GeoBox>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Started {
    pub mission: String,
    pub forager: String,
    pub follower: String,
    pub rounds: usize,
}

/// Why a request was refused, with the HTTP status that says so.
#[derive(Debug, Clone, Serialize)]
pub struct Refusal {
    #[serde(skip)]
    pub status: u16,
    pub error: String,
}

/// What a land or emergency request did.
#[derive(Debug, Clone, Serialize)]
pub struct Action {
    /// Every configured drone, and whether its navdata confirmed the command.
    pub drones: Vec<fleet::Told>,
    pub mission_stopped: Option<String>,
}

impl Action {
    pub fn confirmed(&self) -> bool {
        self.drones.iter().all(|d| d.confirmed)
    }
}

/// `alpha confirmed, bravo NOT CONFIRMED (the link is lost: ...)`
fn told_line(drones: &[fleet::Told]) -> String {
    let each: Vec<String> = drones
        .iter()
        .map(|d| match &d.why {
            None => format!("{} confirmed", d.drone),
            Some(why) => format!("{} NOT CONFIRMED ({why})", d.drone),
        })
        .collect();
    if each.is_empty() {
        "no drone".into()
    } else {
        each.join(", ")
    }
}

/// How long the shutdown waits for a mission to land and close its report, and
/// then for any other flying drone to land.
const MISSION_SHUTDOWN_LIMIT: Duration = Duration::from_secs(60);
const LAND_LIMIT: Duration = Duration::from_secs(20);
/// Missing drones are retried this often.
const RECONNECT_EVERY: Duration = Duration::from_secs(10);

/// Tells each mission in flight (named, with its directives) to end with
/// `directive`; their names, or none.
fn stop_missions(
    missions: Vec<(String, watch::Sender<Directive>)>,
    directive: Directive,
) -> Option<String> {
    let names: Vec<String> = missions
        .into_iter()
        .map(|(name, directives)| {
            directives.send_replace(directive);
            name
        })
        .collect();
    (!names.is_empty()).then(|| names.join(", "))
}

/// Lands every drone and tells the missions in flight to end: sent at once;
/// the future is what the drones' navdata then confirms.
pub async fn land_all(
    slots: &[Slot],
    missions: Vec<(String, watch::Sender<Directive>)>,
) -> impl Future<Output = Action> + use<> {
    let mission_stopped = stop_missions(missions, Directive::Land);
    let sent = fleet::send_all(slots, |d| async move { d.land().await }).await;
    async move {
        let drones = fleet::confirm_all(sent, fleet::shows_landing).await;
        tracing::warn!("land all: {}", told_line(&drones));
        Action {
            drones,
            mission_stopped,
        }
    }
}

/// Cuts every drone's motors, then ends the mission; the future is what the
/// drones' navdata then confirms.
pub async fn emergency(
    slots: &[Slot],
    missions: Vec<(String, watch::Sender<Directive>)>,
) -> impl Future<Output = Action> + use<> {
    let sent = fleet::send_all(slots, |d| async move { d.emergency().await }).await;
    let mission_stopped = stop_missions(missions, Directive::Emergency);
    async move {
        let drones = fleet::confirm_all(sent, fleet::shows_motors_cut).await;
        tracing::error!("EMERGENCY: motors cut: {}", told_line(&drones));
        Action {
            drones,
            mission_stopped,
        }
    }
}

struct Active {
    name: String,
    /// Its drones: no other mission may fly them meanwhile.
    crew: Vec<String>,
    directive: watch::Sender<Directive>,
    progress: watch::Receiver<Option<MissionStatus>>,
    task: JoinHandle<anyhow::Result<Summary>>,
}

struct Daemon {
    config_path: PathBuf,
    config: Config,
    slots: Vec<Slot>,
    notifier: Notifier,
    started: Instant,
    /// The missions in flight, in the order they started.
    missions: Vec<Active>,
    last_mission: Option<MissionStatus>,
    reconnects: JoinSet<(DroneConfig, Result<Drone, ardrone::DroneError>)>,
    last_retry: Instant,
    token: watch::Sender<Option<String>>,
    /// The dashboard's live view, and the reports folder its past runs are in.
    live: Live,
    reports: watch::Sender<PathBuf>,
}

/// Runs the daemon until SIGTERM or SIGINT, then lands everything and returns.
pub async fn serve(config_path: &Path) -> anyhow::Result<()> {
    let config = Config::load(config_path)?;
    let token = config.token()?;
    // Before anything is repaired or bound: a second daemon on the same folder
    // must not "recover" the first one's live run.
    let _reports = report::FolderLock::take(&config.reports.dir)?;
    // Signals first, so that a SIGTERM while the drones connect is not lost.
    let mut signals = Signals::new().context("installing signal handlers")?;
    let bind = config.control.bind;
    let listener = tokio::net::TcpListener::bind(bind)
        .await
        .with_context(|| format!("control API: cannot listen on {bind}"))?;
    tracing::info!("control API on http://{bind}");
    let recovered = report::recover(&config.reports.dir)
        .with_context(|| format!("checking {}", config.reports.dir.display()))?;
    for mp4 in &recovered.recordings {
        tracing::warn!(
            "recovered the recording {} from its raw stream",
            mp4.display()
        );
    }
    for run in &recovered.runs {
        tracing::warn!(
            "closed {} (the last daemon stopped mid-mission)",
            run.display()
        );
    }
    let bound = listener.local_addr()?;
    let (requests_tx, mut requests) = mpsc::channel(32);
    let (token_tx, token_rx) = watch::channel(token);
    let (reports_tx, reports_rx) = watch::channel(config.reports.dir.clone());
    let live = Live::new();
    let api_stop = CancellationToken::new();
    let api = tokio::spawn(api::serve(
        listener,
        api::ApiState::new(requests_tx, token_rx, bound).dashboard(live.clone(), reports_rx),
        api_stop.clone(),
    ));
    tracing::info!("dashboard on http://{bound}/");

    let slots = tokio::select! {
        slots = fleet::connect_all(&config.drones) => slots,
        _ = signals.next() => {
            api_stop.cancel();
            return Ok(());
        }
    };
    let mut daemon = Daemon {
        config_path: config_path.to_owned(),
        config,
        slots,
        notifier: Notifier::default(),
        started: Instant::now(),
        missions: Vec::new(),
        last_mission: None,
        reconnects: JoinSet::new(),
        last_retry: Instant::now(),
        token: token_tx,
        live,
        reports: reports_tx,
    };
    let line = daemon.status_line();
    tracing::info!("ready: {line}");
    daemon.notifier.ready(&line);

    let watchdog = Notifier::watchdog_interval();
    let mut housekeeping = tokio::time::interval(
        watchdog
            .unwrap_or(Duration::from_secs(1))
            .min(Duration::from_secs(1)),
    );
    loop {
        // Whichever mission ends first.
        let mission_end = std::future::poll_fn(|cx| {
            for (i, active) in daemon.missions.iter_mut().enumerate() {
                if let std::task::Poll::Ready(result) =
                    std::pin::Pin::new(&mut active.task).poll(cx)
                {
                    return std::task::Poll::Ready((i, result));
                }
            }
            std::task::Poll::Pending
        });
        tokio::select! {
            intent = signals.next() => match intent {
                Intent::Shutdown => break,
                Intent::Reload => daemon.reload().await,
            },
            Some(request) = requests.recv() => daemon.handle(request).await,
            (i, result) = mission_end => daemon.mission_ended(i, result).await,
            Some(Ok((config, result))) = daemon.reconnects.join_next(), if !daemon.reconnects.is_empty() => {
                // A reload may have replaced the entry meanwhile: then this is stale.
                if let Some(slot) = daemon.slots.iter_mut().find(|s| s.config == config) {
                    slot.settle(result);
                }
            }
            _ = housekeeping.tick() => {
                daemon.retry_missing();
                let line = daemon.status_line();
                daemon.notifier.status(&line);
                if watchdog.is_some() {
                    daemon.notifier.watchdog();
                }
            }
        }
    }

    tracing::info!("stopping: landing every flying drone");
    daemon.notifier.stopping();
    daemon.shutdown().await;
    api_stop.cancel();
    let _ = api.await;
    tracing::info!("stopped");
    daemon.notifier.flush();
    Ok(())
}

impl Daemon {
    fn status_line(&self) -> String {
        // A drone whose link is lost is not connected, whatever the socket says.
        let up = self.slots.iter().filter(|s| s.linked()).count();
        let drones = format!("{up}/{} drones connected", self.slots.len());
        if self.missions.is_empty() {
            return format!("idle, {drones}");
        }
        let each: Vec<String> = self
            .missions
            .iter()
            .map(|active| match active.progress.borrow().as_ref() {
                Some(p) => format!(
                    "mission {}: round {}/{} ({} recognised so far)",
                    active.name,
                    p.round.max(1),
                    p.summary.rounds_planned,
                    p.summary.correct()
                ),
                None => format!("mission {}: starting", active.name),
            })
            .collect();
        format!("{}, {drones}", each.join("; "))
    }

    fn status(&self) -> DaemonStatus {
        let in_flight: Vec<MissionStatus> = self
            .missions
            .iter()
            .filter_map(|active| active.progress.borrow().clone())
            .collect();
        let mission = match self.missions.last() {
            Some(active) => active.progress.borrow().clone(),
            None => self.last_mission.clone(),
        };
        DaemonStatus {
            version: env!("CARGO_PKG_VERSION"),
            config: self.config_path.clone(),
            uptime_s: self.started.elapsed().as_secs_f64(),
            summary: self.status_line(),
            drones: self.slots.iter().map(Slot::status).collect(),
            missions: self.config.missions.keys().cloned().collect(),
            mission,
            mission_running: !self.missions.is_empty(),
            in_flight,
            geofence: self.config.safety.geofence,
        }
    }

    async fn handle(&mut self, request: Request) {
        match request {
            Request::Status(reply) => {
                let _ = reply.send(self.status());
            }
            Request::Start { mission, reply } => {
                let _ = reply.send(self.start(&mission));
            }
            // Sent at once; the wait for navdata to confirm runs beside the
            // daemon's loop, which goes on serving.
            Request::Land(reply) => {
                let confirming = self.land_all().await;
                tokio::spawn(async move { reply.send(confirming.await) });
            }
            Request::Emergency(reply) => {
                let confirming = self.emergency().await;
                tokio::spawn(async move { reply.send(confirming.await) });
            }
        }
    }

    fn member(&self, name: &str) -> Option<Member> {
        self.slots
            .iter()
            .find(|s| s.config.name == name)
            .and_then(|s| s.drone.clone())
            .map(|drone| Member {
                name: name.to_owned(),
                drone,
            })
    }

    fn start(&mut self, name: &str) -> Result<Started, Refusal> {
        let refuse = |status, error: String| Refusal { status, error };
        let Some(mission) = self.config.missions.get(name) else {
            return Err(refuse(404, format!("no mission is named {name:?}")));
        };
        if self.missions.iter().any(|a| a.name == name) {
            return Err(refuse(
                409,
                format!("mission {name:?} is running: land it first"),
            ));
        }
        // Before anything flies: a mission that cannot keep its report does not start.
        let reports = &self.config.reports.dir;
        if let Err(e) = std::fs::create_dir_all(reports) {
            return Err(refuse(
                500,
                format!("cannot write reports to {}: {e}", reports.display()),
            ));
        }
        let mut spec = MissionSpec::new(&self.config, name, mission)
            .map_err(|e| refuse(409, format!("{e:#}")))?;
        spec.live = self.live.clone();
        // Missions fly at once on disjoint drones only.
        for active in &self.missions {
            if let Some(busy) = spec.crew.names.iter().find(|n| active.crew.contains(n)) {
                return Err(refuse(
                    409,
                    format!(
                        "drone {busy:?} flies mission {:?}: land it first, or start a mission on other drones",
                        active.name
                    ),
                ));
            }
        }
        let mut crew = Vec::new();
        for (i, drone) in spec.crew.names.iter().enumerate() {
            match self.member(drone) {
                Some(m) => crew.push(m),
                None => {
                    let role = if i < spec.crew.foragers {
                        "forager"
                    } else {
                        "follower"
                    };
                    return Err(refuse(409, format!("{role} {drone:?} is not connected")));
                }
            }
        }
        let started = Started {
            mission: name.to_owned(),
            forager: spec.crew.forager_names(),
            follower: spec.crew.follower_names(),
            rounds: spec.rounds.len(),
        };
        let (directive, directives) = watch::channel(Directive::Fly);
        let (progress_tx, progress) = watch::channel(None);
        let names = spec.crew.names.clone();
        let task = tokio::spawn(runner::run(spec, crew, directives, progress_tx));
        tracing::info!(mission = name, "mission started by the control API");
        self.missions.push(Active {
            name: name.to_owned(),
            crew: names,
            directive,
            progress,
            task,
        });
        Ok(started)
    }

    async fn mission_ended(
        &mut self,
        i: usize,
        result: Result<anyhow::Result<Summary>, tokio::task::JoinError>,
    ) {
        if i >= self.missions.len() {
            return;
        }
        let active = self.missions.remove(i);
        self.last_mission = active.progress.borrow().clone();
        let failure = match result {
            Ok(Ok(summary)) => {
                tracing::info!(
                    mission = active.name,
                    "ended {:?}: {}/{} recognised; report in {}",
                    summary.state,
                    summary.correct(),
                    summary.rounds_planned,
                    summary.dir.display()
                );
                return;
            }
            Ok(Err(e)) => format!("failed: {e:#}"),
            Err(e) => format!("crashed: {e}"),
        };
        tracing::error!(mission = active.name, "{failure}");
        // The runner is gone, perhaps mid-flight: the drivers still repeat its last
        // command, which may be a move. Land its drones (another mission flies
        // its own).
        let crew = self
            .slots
            .iter()
            .filter(|s| active.crew.contains(&s.config.name));
        let sent = fleet::send_all(crew, |d| async move { d.land().await }).await;
        let drones = fleet::confirm_all(sent, fleet::shows_landing).await;
        tracing::warn!("landing after the mission's end: {}", told_line(&drones));
    }

    /// Drones flying outside any mission (a mission lands its own).
    fn loose_flyers(&self) -> Vec<&Slot> {
        self.slots.iter().filter(|s| s.flying()).collect()
    }

    /// Tells every drone to land, and the mission to end; what the drones'
    /// navdata then confirms.
    async fn land_all(&mut self) -> impl Future<Output = Action> + use<> {
        land_all(&self.slots, self.mission_directives()).await
    }

    /// Cuts every drone's motors, then ends the mission; what the drones'
    /// navdata then confirms.
    async fn emergency(&mut self) -> impl Future<Output = Action> + use<> {
        emergency(&self.slots, self.mission_directives()).await
    }

    /// Each running mission's name and where its directives go.
    fn mission_directives(&self) -> Vec<(String, watch::Sender<Directive>)> {
        self.missions
            .iter()
            .map(|m| (m.name.clone(), m.directive.clone()))
            .collect()
    }

    fn retry_missing(&mut self) {
        if self.last_retry.elapsed() < RECONNECT_EVERY {
            return;
        }
        self.last_retry = Instant::now();
        let missing: Vec<_> = self
            .slots
            .iter()
            .filter(|s| s.drone.is_none() && !s.connecting)
            .map(|s| s.config.clone())
            .collect();
        for config in missing {
            self.connect_in_background(config);
        }
    }

    /// A connection attempt whose result comes back to the main loop.
    fn connect_in_background(&mut self, config: DroneConfig) {
        if let Some(slot) = self.slots.iter_mut().find(|s| s.config == config) {
            slot.connecting = true;
        }
        self.reconnects
            .spawn(async move { (config.clone(), fleet::connect(&config).await) });
    }

    /// SIGHUP: a new config, unless a mission is flying (it would change under it).
    async fn reload(&mut self) {
        if let Some(active) = self.missions.first() {
            tracing::warn!("SIGHUP ignored: mission {:?} is running", active.name);
            return;
        }
        self.notifier.reloading();
        match Config::load(&self.config_path) {
            Err(e) => tracing::error!("reload refused, keeping the running config: {e}"),
            Ok(new) => {
                if new.control.bind != self.config.control.bind {
                    tracing::warn!("control.bind changed: restart the daemon to move the API");
                }
                match new.token() {
                    Ok(token) => {
                        self.token.send_replace(token);
                    }
                    Err(e) => tracing::error!("keeping the old API token: {e}"),
                }
                // Keep the connections of drones whose entry did not change; connect
                // the others in the background, as the missing ones are.
                let mut old = std::mem::take(&mut self.slots);
                for config in &new.drones {
                    match old.iter().position(|s| s.config == *config) {
                        Some(i) => self.slots.push(old.swap_remove(i)),
                        None => {
                            self.slots.push(Slot::new(config.clone()));
                            self.connect_in_background(config.clone());
                        }
                    }
                }
                tracing::info!(
                    "config reloaded: {} drones, {} missions",
                    new.drones.len(),
                    new.missions.len()
                );
                self.reports.send_replace(new.reports.dir.clone());
                self.config = new;
            }
        }
        let line = self.status_line();
        self.notifier.ready(&line);
    }

    async fn shutdown(&mut self) {
        for active in &self.missions {
            active.directive.send_replace(Directive::Shutdown);
        }
        // All land at once; each is waited for within the one limit.
        let deadline = tokio::time::Instant::now() + MISSION_SHUTDOWN_LIMIT;
        while !self.missions.is_empty() {
            let result = tokio::time::timeout_at(deadline, &mut self.missions[0].task).await;
            match result {
                Ok(result) => self.mission_ended(0, result).await,
                Err(_) => {
                    let active = self.missions.remove(0);
                    tracing::error!("mission {:?} did not end in time", active.name);
                    active.task.abort();
                }
            }
        }
        let flying: Vec<(String, Drone)> = self
            .loose_flyers()
            .iter()
            .filter_map(|s| s.drone.clone().map(|d| (s.config.name.clone(), d)))
            .collect();
        for (name, drone) in &flying {
            tracing::warn!(drone = name, "landing before exit");
            let _ = drone.land().await;
        }
        let deadline = Instant::now() + LAND_LIMIT;
        while Instant::now() < deadline && !self.loose_flyers().is_empty() {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        for slot in self.loose_flyers() {
            tracing::error!(drone = %slot.config.name, "still flying at exit; its firmware lands it once the link is gone");
        }
    }
}
