//! `mrocs demo`: the daemon's mission logic against an embedded simulated world. A
//! forager on 127.0.0.2 dances each pattern, a follower on 127.0.0.3 films it,
//! recognises the pattern from the decoded H.264 and reads the message; every round
//! is reported as in the daemon.

use crate::commands::say;
use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, bail};
use serde_json::json;
use sim::{SimConfig, Simulator};
use tokio::sync::{mpsc, watch};
use tokio_util::sync::CancellationToken;

use crate::cli::DemoArgs;
use crate::commands::control::round_line;
use crate::commands::shutdown_signal;
use crate::commands::sim::loopback_fleet;
use crate::config::Config;
use crate::config::RoundConfig;
use crate::service::fleet::{self, Slot};
use crate::service::live::Live;
use crate::service::report::{RunState, WaggleReport};
use crate::service::runner::{self, Directive, Member, MissionSpec, MissionStatus};
use crate::service::{self, DaemonStatus, Refusal, Request, api};
use mission::waggle::Message;

/// The demo flies `examples/sim.toml`, built in, so the two cannot drift apart.
const SIM_CONFIG: &str = include_str!("../../../examples/sim.toml");
/// The simulation seed the demo is known to fly well with.
const SEED: u64 = 11;

pub async fn run(args: DemoArgs) -> anyhow::Result<()> {
    // A forager and a follower, both on loopback.
    loopback_fleet(args.addr, 2)?;
    let (environment, method) = (args.env, args.method);
    let mut config = Config::parse(SIM_CONFIG, Path::new("examples/sim.toml"))?;
    let follower_ip = Ipv4Addr::from(u32::from(args.addr) + 1);
    config.drones[0].address = IpAddr::V4(args.addr);
    config.drones[1].address = IpAddr::V4(follower_ip);
    config.reports.dir = args.out.clone();
    config.vision.method = method;
    let mission = config
        .missions
        .get("paper")
        .context("examples/sim.toml has no paper mission")?;
    let mut spec = MissionSpec::new(&config, "demo", mission);
    // The waggle round is asked for by name: `all` stays the paper's three
    // shapes until the follower reads a dance the simulator flies in real time
    // (issue 14).
    if args.pattern == "waggle" {
        spec.rounds = vec![RoundConfig::waggle(demo_place(args.bearing, args.distance))];
    } else if args.pattern != "all" {
        spec.rounds.retain(|r| r.pattern.name() == args.pattern);
    }

    let live = Live::new();
    spec.live = live.clone();
    // The dashboard first, so that its address is the first thing said.
    let (requests_tx, mut requests) = mpsc::channel(32);
    let dashboard = if args.ui {
        Some(serve_dashboard(args.ui_addr, requests_tx, live.clone(), &args.out).await?)
    } else {
        None
    };
    let t0 = Instant::now();
    eprintln!(
        "mrocs demo: simulating a forager on {} and a follower on {follower_ip}, 5 m apart",
        args.addr
    );
    let mut sim_config = SimConfig::fleet(2, args.addr, environment, SEED);
    sim_config.weather = args.wind.weather();
    let sim = Arc::new(
        Simulator::start(sim_config)
            .await
            .context("starting the simulator")?,
    );
    live.set_truth({
        let (sim, names) = (Arc::downgrade(&sim), drone_names(&config));
        move || match sim.upgrade() {
            Some(sim) => names
                .iter()
                .enumerate()
                .map(|(i, name)| (name.clone(), sim.body(i).position))
                .collect(),
            None => Vec::new(),
        }
    });
    let slots = fleet::connect_all(&config.drones).await;
    let mut crew = Vec::new();
    for slot in &slots {
        let Some(drone) = slot.drone.clone() else {
            bail!(
                "simulated drone {} did not answer: {}",
                slot.config.name,
                slot.error.as_deref().unwrap_or("?")
            );
        };
        crew.push(Member {
            name: slot.config.name.clone(),
            drone,
        });
    }
    let (Some(follower), Some(forager)) = (crew.pop(), crew.pop()) else {
        bail!("the demo needs two drones");
    };

    let (directive, directives) = watch::channel(Directive::Fly);
    let (progress_tx, mut progress) = watch::channel(None);
    // Where the simulated follower stood after each waggle round, for its true
    // arrival error (the report's is by its own dead reckoning).
    let mut arrivals: Vec<(usize, [f64; 3])> = Vec::new();
    let mut task = tokio::spawn(runner::run(
        spec,
        forager,
        follower,
        directives,
        progress_tx,
    ));
    let mut shown = String::new();
    let mut interrupted = false;
    let interrupt = shutdown_signal();
    tokio::pin!(interrupt);
    let summary = loop {
        tokio::select! {
            result = &mut task => break result.context("the mission task")??,
            Some(request) = requests.recv() => {
                let ground = Ground { config: &config, slots: &slots, progress: &progress, started: t0 };
                ground.answer(request, &directive).await;
            }
            Ok(()) = progress.changed() => {
                if let Some(status) = progress.borrow().as_ref() {
                    for r in &status.summary.rounds {
                        if r.waggle.is_some() && !arrivals.iter().any(|(i, _)| *i == r.round) {
                            arrivals.push((r.round, sim.body(1).position));
                        }
                    }
                }
                let line = progress.borrow_and_update().as_ref().and_then(live_line);
                if let Some(line) = line.filter(|l| *l != shown) {
                    eprintln!("[{:6.1} s] {line}", t0.elapsed().as_secs_f64());
                    shown = line;
                }
            }
            () = &mut interrupt, if !interrupted => {
                eprintln!("interrupted: landing both drones");
                interrupted = true;
                directive.send_replace(Directive::Shutdown);
            }
        }
    };
    drop(sim);
    drop(dashboard);

    let seconds = t0.elapsed().as_secs_f64();
    if args.json {
        let rounds: Vec<_> = summary
            .rounds
            .iter()
            .map(|r| {
                let mut round = json!({
                    "sent": r.sent, "recognized": r.recognized, "confidence": r.confidence,
                    "message": r.message, "message_sent": r.message_sent, "correct": r.correct,
                    "seconds": r.seconds, "recording": r.recording, "report": r.dir,
                });
                if let Some(w) = &r.waggle {
                    let truth = arrivals
                        .iter()
                        .find(|(i, _)| *i == r.round)
                        .map(|(_, at)| true_arrival_error(w, *at, config.dance.standoff));
                    round["waggle"] = json!({
                        "true_bearing_deg": w.true_bearing_deg,
                        "decoded_bearing_deg": w.decoded_bearing_deg,
                        "true_distance_m": w.true_distance_m,
                        "decoded_distance_m": w.decoded_distance_m,
                        "runs_seen": w.runs_seen,
                        "arrival_error_m": truth,
                        "estimated_arrival_error_m": w.arrival_error_m,
                    });
                }
                round
            })
            .collect();
        say!(
            "{}",
            json!({
                "rounds": rounds,
                "recognized": summary.correct(),
                "total": summary.rounds.len(),
                "state": summary.state,
                "report": summary.dir,
                "seconds": seconds,
            })
        );
    } else {
        for r in &summary.rounds {
            say!(
                "{}\n  report: {}",
                round_line(&serde_json::to_value(r)?),
                r.dir.display()
            );
        }
        say!(
            "{}/{} recognised in {seconds:.0} s; the whole report is in {}",
            summary.correct(),
            summary.rounds.len(),
            summary.dir.display()
        );
    }
    match summary.state {
        RunState::Failed => bail!(
            "the mission failed; see {}",
            summary.dir.join("events.jsonl").display()
        ),
        RunState::Interrupted => bail!(
            "interrupted; both drones landed, the report so far is in {}",
            summary.dir.display()
        ),
        _ => Ok(()),
    }
}

/// The waggle round's place: as given, or random (a bearing anywhere, 8 to 15 m).
fn demo_place(bearing: Option<f64>, distance: Option<f64>) -> Message {
    // A seed from the clock: the demo is for watching, not for repeating.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.subsec_nanos());
    let mut rng = vision::rng::Rng::new(u64::from(nanos) | 1);
    Message {
        bearing_deg: bearing.unwrap_or_else(|| 360.0 * rng.unit()),
        distance_m: distance.unwrap_or_else(|| 8.0 + 7.0 * rng.unit()),
    }
}

/// How far from the place it was sent to the simulated follower stood, metres:
/// the world has the follower taking off at the origin facing north, the forager
/// `standoff` metres north of it.
fn true_arrival_error(w: &WaggleReport, at: [f64; 3], standoff: f64) -> f64 {
    let sent = Message {
        bearing_deg: w.true_bearing_deg,
        distance_m: w.true_distance_m,
    };
    let place = sent.target([standoff, 0.0], 0.0);
    (at[0] - place[0]).hypot(at[1] - place[1])
}

/// `round 1/3 (triangle): forager Dancing(1), follower Watching`.
fn live_line(status: &MissionStatus) -> Option<String> {
    let r = status.current.as_ref()?;
    let verdict = r.recognized.map_or(String::new(), |p| {
        format!(
            "; recognised {p}{}",
            r.message
                .as_ref()
                .map_or(String::new(), |m| format!(" = {m:?}"))
        )
    });
    Some(format!(
        "round {}/{} ({}): forager {}, follower {}{verdict}",
        r.round, status.summary.rounds_planned, r.sent, r.forager_phase, r.follower_phase
    ))
}

/// The configured drones' names, in the simulator's order.
fn drone_names(config: &Config) -> Vec<String> {
    config.drones.iter().map(|d| d.name.clone()).collect()
}

/// Serves the dashboard on `addr` (loopback only, for it has no token) until
/// the returned guard drops; prints its URL first.
async fn serve_dashboard(
    addr: std::net::SocketAddr,
    requests: mpsc::Sender<Request>,
    live: Live,
    reports: &Path,
) -> anyhow::Result<tokio_util::sync::DropGuard> {
    if !addr.ip().is_loopback() {
        bail!("--ui-addr {addr}: the demo's dashboard has no token, so it serves loopback only");
    }
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .with_context(|| format!("the dashboard cannot listen on {addr}"))?;
    let bound = listener.local_addr()?;
    eprintln!("mrocs demo: the dashboard is on http://{bound}/");
    let (_, no_token) = watch::channel(None);
    let (_, reports) = watch::channel(reports.to_path_buf());
    let state = api::ApiState::new(requests, no_token, bound).dashboard(live, reports);
    let stop = CancellationToken::new();
    tokio::spawn(api::serve(listener, state, stop.clone()));
    Ok(stop.drop_guard())
}

/// What the demo's dashboard asks, answered as the daemon would: the demo's
/// drones and mission, land and emergency for both, no other mission.
struct Ground<'a> {
    config: &'a Config,
    slots: &'a [Slot],
    progress: &'a watch::Receiver<Option<MissionStatus>>,
    started: Instant,
}

impl Ground<'_> {
    async fn answer(&self, request: Request, directive: &watch::Sender<Directive>) {
        let mission = Some(("demo".to_owned(), directive.clone()));
        match request {
            Request::Status(reply) => {
                let _ = reply.send(self.status());
            }
            Request::Start { reply, .. } => {
                let _ = reply.send(Err(Refusal {
                    status: 409,
                    error: "the demo flies its own mission".into(),
                }));
            }
            Request::Land(reply) => {
                let confirming = service::land_all(self.slots, mission).await;
                tokio::spawn(async move { reply.send(confirming.await) });
            }
            Request::Emergency(reply) => {
                let confirming = service::emergency(self.slots, mission).await;
                tokio::spawn(async move { reply.send(confirming.await) });
            }
        }
    }

    fn status(&self) -> DaemonStatus {
        let mission = self.progress.borrow().clone();
        let summary = mission
            .as_ref()
            .and_then(live_line)
            .unwrap_or_else(|| "demo: starting".into());
        DaemonStatus {
            version: env!("CARGO_PKG_VERSION"),
            config: "examples/sim.toml (built in)".into(),
            uptime_s: self.started.elapsed().as_secs_f64(),
            summary,
            drones: self.slots.iter().map(Slot::status).collect(),
            missions: vec!["demo".into()],
            mission_running: mission
                .as_ref()
                .is_some_and(|m| m.summary.state == RunState::Running),
            mission,
            geofence: self.config.safety.geofence,
        }
    }
}
