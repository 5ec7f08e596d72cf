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
use crate::cli::SwarmPart;
use crate::commands::control::round_line;
use crate::commands::shutdown_signal;
use crate::commands::sim::loopback_fleet;
use crate::config::Config;
use crate::config::RoundConfig;
use crate::service::fleet::{self, Slot};
use crate::service::live::Live;
use crate::service::report::{RoundReport, RunState, Summary, WaggleReport};
use crate::service::runner::{self, Directive, Member, MissionSpec, MissionStatus, shortest_dance};
use crate::service::{self, DaemonStatus, Refusal, Request, api};
use mission::waggle::Message;

/// The demo flies `examples/sim.toml`, built in, so the two cannot drift apart.
const SIM_CONFIG: &str = include_str!("../../../examples/sim.toml");
/// The simulation seed the demo is known to fly well with.
const SEED: u64 = 11;

pub async fn run(args: DemoArgs) -> anyhow::Result<()> {
    let swarm = args.swarm.map(SwarmPart::missions);
    // The paper's pair, or the whole swarm layout of examples/sim.toml.
    let drones = if swarm.is_some() { 7 } else { 2 };
    loopback_fleet(args.addr, drones)?;
    let (environment, method) = (args.env, args.method);
    let mut config = Config::parse(SIM_CONFIG, Path::new("examples/sim.toml"))?;
    config.drones.truncate(drones);
    for (i, d) in config.drones.iter_mut().enumerate() {
        d.address = IpAddr::V4(Ipv4Addr::from(u32::from(args.addr) + i as u32));
    }
    config.reports.dir = args.out.clone();
    config.vision.method = method;
    let missions = match &swarm {
        Some(names) => names
            .iter()
            .map(|name| {
                let mission = config
                    .missions
                    .get(*name)
                    .with_context(|| format!("examples/sim.toml has no {name} mission"))?;
                MissionSpec::new(&config, name, mission)
            })
            .collect::<anyhow::Result<Vec<_>>>()?,
        None => vec![paper_spec(&config, &args)?],
    };

    let live = Live::new();
    // The dashboard first, so that its address is the first thing said.
    let (requests_tx, requests) = mpsc::channel(32);
    let dashboard = if args.ui {
        Some(serve_dashboard(args.ui_addr, requests_tx, live.clone(), &args.out).await?)
    } else {
        None
    };
    let t0 = Instant::now();
    match swarm {
        Some(_) => eprintln!(
            "mrocs demo: simulating {drones} drones on {} to {} (examples/sim.toml's swarm)",
            args.addr,
            config.drones.last().map_or(args.addr.into(), |d| d.address)
        ),
        None => eprintln!(
            "mrocs demo: simulating a forager on {} and a follower on {}, 5 m apart",
            args.addr, config.drones[1].address
        ),
    }
    let mut sim_config = SimConfig::fleet(drones, args.addr, environment, SEED);
    sim_config.weather = args.wind.weather();
    sim_config.truth_log = args.truth.clone();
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
    for slot in &slots {
        if slot.drone.is_none() {
            bail!(
                "simulated drone {} did not answer: {}",
                slot.config.name,
                slot.error.as_deref().unwrap_or("?")
            );
        }
    }
    let mut stage = Stage {
        config: &config,
        slots: &slots,
        sim: &sim,
        requests,
        live,
        started: t0,
        interrupted: false,
    };
    let mut flown = Vec::new();
    for spec in missions {
        let name = spec.name.clone();
        let flight = stage.fly(spec).await?;
        let interrupted = flight.summary.state == RunState::Interrupted;
        flown.push((name, flight));
        if interrupted {
            break;
        }
    }
    drop(sim);
    drop(dashboard);

    let seconds = t0.elapsed().as_secs_f64();
    if swarm.is_some() {
        tell_swarm(&flown, seconds, args.json)?;
    } else if let Some((_, flight)) = flown.first() {
        tell_paper(flight, &config, seconds, args.json)?;
    }
    for (name, flight) in &flown {
        let summary = &flight.summary;
        match summary.state {
            RunState::Failed => bail!(
                "the {name} mission failed; see {}",
                summary.dir.join("events.jsonl").display()
            ),
            RunState::Interrupted => bail!(
                "interrupted; the drones landed, the report so far is in {}",
                summary.dir.display()
            ),
            _ => {}
        }
    }
    Ok(())
}

/// The demo's pair mission: examples/sim.toml's paper mission, or the rounds
/// asked for.
fn paper_spec(config: &Config, args: &DemoArgs) -> anyhow::Result<MissionSpec> {
    let mission = config
        .missions
        .get("paper")
        .context("examples/sim.toml has no paper mission")?;
    let mut spec = MissionSpec::new(config, "demo", mission)?;
    let named_place = args.bearing.is_some() || args.distance.is_some();
    if named_place && !matches!(args.pattern.as_str(), "all" | "waggle") {
        bail!(
            "--bearing and --distance name the waggle dance's place; --pattern {} flies no waggle dance",
            args.pattern
        );
    }
    let waggle = || RoundConfig::waggle(demo_place(args.bearing, args.distance));
    match args.pattern.as_str() {
        "shapes" => {}
        // Last: the follower's recruitment flight ends where it lands.
        "all" => spec.rounds.push(waggle()),
        "waggle" => spec.rounds = vec![waggle()],
        shape => spec.rounds.retain(|r| r.pattern.name() == shape),
    }
    // Agreed for the rounds flown, not for the paper's three.
    spec.shortest_dance = shortest_dance(&spec.dance, &spec.rounds);
    Ok(spec)
}

/// The demo's world: the simulated drones, connected, and what the dashboard
/// asks.
struct Stage<'a> {
    config: &'a Config,
    slots: &'a [Slot],
    sim: &'a Simulator,
    requests: mpsc::Receiver<Request>,
    live: Live,
    started: Instant,
    interrupted: bool,
}

/// A flown mission: its summary, and where the simulated follower stood after
/// each waggle round (for its true arrival error; the report's is by its own
/// dead reckoning).
struct Flown {
    summary: Summary,
    /// Its drones, as the mission's crew lists them.
    crew: Vec<String>,
    arrivals: Vec<(usize, [f64; 3])>,
}

impl Stage<'_> {
    /// Flies `spec` with its crew, saying how it goes, answering the dashboard,
    /// landing everything on Ctrl-C.
    async fn fly(&mut self, mut spec: MissionSpec) -> anyhow::Result<Flown> {
        spec.live = self.live.clone();
        // Each waggle round's place, marked in the simulator's world (and so in
        // its ground truth): the pair's follower takes off at the origin facing
        // north, the dance `standoff` metres ahead (the swarm's missions dance
        // no waggle).
        for (k, round) in spec.rounds.iter().enumerate() {
            if let Some(place) = round.place() {
                let at = place.target([self.config.dance.standoff, 0.0], 0.0);
                let name = format!("{}-round-{}-target", spec.name, k + 1);
                self.sim.mark(&name, [at[0], at[1], 0.0]);
            }
        }
        let mut crew = Vec::new();
        for name in &spec.crew.names {
            let drone = self
                .slots
                .iter()
                .find(|s| &s.config.name == name)
                .and_then(|s| s.drone.clone())
                .with_context(|| format!("drone {name} is not connected"))?;
            crew.push(Member {
                name: name.clone(),
                drone,
            });
        }
        // The follower of a pair: the simulator's drone 1.
        let pair_follower = crew.get(1).map(|m| m.name.clone());
        let follower_at = self
            .config
            .drones
            .iter()
            .position(|d| Some(&d.name) == pair_follower.as_ref())
            .unwrap_or(1);
        let sim = self.sim;
        // Where the follower stands once a waggle round is reported: it has
        // landed at the place it read.
        let arrived = |rounds: &[RoundReport], arrivals: &mut Vec<(usize, [f64; 3])>| {
            for r in rounds {
                if r.waggle.is_some() && !arrivals.iter().any(|(i, _)| *i == r.round) {
                    arrivals.push((r.round, sim.body(follower_at).position));
                }
            }
        };
        let names = spec.crew.names.clone();
        let (directive, directives) = watch::channel(Directive::Fly);
        let (progress_tx, mut progress) = watch::channel(None);
        let mut arrivals: Vec<(usize, [f64; 3])> = Vec::new();
        let mut task = tokio::spawn(runner::run(spec, crew, directives, progress_tx));
        if self.interrupted {
            directive.send_replace(Directive::Shutdown);
        }
        let mut shown = String::new();
        let interrupt = shutdown_signal();
        tokio::pin!(interrupt);
        let summary = loop {
            tokio::select! {
                result = &mut task => break result.context("the mission task")??,
                Some(request) = self.requests.recv() => {
                    let ground = Ground { config: self.config, slots: self.slots, progress: &progress, started: self.started };
                    ground.answer(request, &directive).await;
                }
                Ok(()) = progress.changed() => {
                    if let Some(status) = progress.borrow().as_ref() {
                        arrived(&status.summary.rounds, &mut arrivals);
                    }
                    let line = progress.borrow_and_update().as_ref().and_then(live_line);
                    if let Some(line) = line.filter(|l| *l != shown) {
                        eprintln!("[{:6.1} s] {line}", self.started.elapsed().as_secs_f64());
                        shown = line;
                    }
                }
                () = &mut interrupt, if !self.interrupted => {
                    eprintln!("interrupted: landing the drones");
                    self.interrupted = true;
                    directive.send_replace(Directive::Shutdown);
                }
            }
        };
        // The last round's report may come only with the mission's end: the
        // loop above can take the task's result before the progress that
        // carried the same report.
        arrived(&summary.rounds, &mut arrivals);
        Ok(Flown {
            summary,
            crew: names,
            arrivals,
        })
    }
}

/// The paper demo's summary: a line per round, or one JSON object.
fn tell_paper(flight: &Flown, config: &Config, seconds: f64, json: bool) -> anyhow::Result<()> {
    let summary = &flight.summary;
    if json {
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
                    let truth = flight
                        .arrivals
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
    Ok(())
}

/// The swarm demo's summary: what each part showed, as lines or one JSON
/// object with `watchers`, `relay` and `competition`.
fn tell_swarm(flown: &[(String, Flown)], seconds: f64, json: bool) -> anyhow::Result<()> {
    let part = |name: &str| {
        flown
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, f)| &f.summary)
    };
    let crew = |name: &str| {
        flown
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, f)| f.crew.clone())
            .unwrap_or_default()
    };
    let watchers = part("watchers").map(|s| {
        s.rounds
            .iter()
            .map(|r| {
                let followers: Vec<_> = r
                    .followers
                    .iter()
                    .map(|w| {
                        json!({
                            "name": w.name, "recognized": w.recognized, "confidence": w.confidence,
                            "seconds_watched": w.seconds_watched,
                            "frames_recorded": w.frames_recorded, "frames_skipped": w.frames_skipped,
                        })
                    })
                    .collect();
                json!({
                    "sent": r.sent, "followers": followers, "consensus": r.consensus,
                    "recognized": r.recognized, "correct": r.correct, "seconds": r.seconds,
                    "report": r.dir,
                })
            })
            .collect::<Vec<_>>()
    });
    let relay = part("relay").map(|s| {
        let hops: Vec<_> = s
            .rounds
            .iter()
            .map(|r| {
                let hop = r.hop.as_ref();
                json!({
                    "from": hop.map(|h| &h.from), "to": hop.map(|h| &h.to),
                    "sent": r.sent, "recognized": r.recognized, "confidence": r.confidence,
                    "seconds": r.seconds,
                })
            })
            .collect();
        let first = s.rounds.first().map(|r| r.sent);
        let last = s.rounds.last().and_then(|r| r.recognized);
        json!({
            "hops": hops,
            "sent": first,
            "delivered": last,
            "correct": first.is_some() && first == last && s.rounds.len() == s.rounds_planned,
        })
    });
    let competition = part("competition").and_then(|s| s.rounds.first()).map(|r| {
        let first = crew("competition").into_iter().next();
        let mut foragers = vec![json!({"name": first, "sent": r.sent, "message": r.message_sent})];
        if let Some(rival) = &r.rival {
            foragers.push(
                json!({"name": rival.forager, "sent": rival.sent, "message": rival.message_sent}),
            );
        }
        json!({
            "foragers": foragers,
            "recognized": r.recognized,
            "confidence": r.confidence,
            "chosen": r.choice.as_ref().and_then(|c| c.chosen.clone()),
            "why": r.choice.as_ref().map(|c| c.why.clone()),
        })
    });
    if json {
        say!(
            "{}",
            json!({
                "watchers": watchers,
                "relay": relay,
                "competition": competition,
                "reports": flown.iter().map(|(_, f)| &f.summary.dir).collect::<Vec<_>>(),
                "seconds": seconds,
            })
        );
        return Ok(());
    }
    for r in part("watchers").map_or(&[][..], |s| &s.rounds[..]) {
        let readings: Vec<String> = r
            .followers
            .iter()
            .map(|w| match w.recognized {
                Some(p) => format!("{} {p} {:.2}", w.name, w.confidence.unwrap_or(0.0)),
                None => format!("{} nothing", w.name),
            })
            .collect();
        let consensus =
            r.consensus
                .as_ref()
                .map_or("no consensus".to_owned(), |c| match c.pattern {
                    Some(p) => format!("consensus {p} {}/{}", c.votes, c.of),
                    None => format!("no consensus ({} tied)", c.tied.len()),
                });
        say!(
            "watchers, round {}: {} -> {}; {consensus}{}",
            r.round,
            r.sent,
            readings.join(", "),
            if r.correct == Some(true) {
                " ok"
            } else {
                " WRONG"
            }
        );
    }
    if let Some(s) = part("relay") {
        for r in &s.rounds {
            let (from, to) = r
                .hop
                .as_ref()
                .map_or(("?", "?"), |h| (h.from.as_str(), h.to.as_str()));
            say!(
                "relay, hop {}: {from} danced {} for {to}, which read {} ({:.0} s)",
                r.hop.as_ref().map_or(0, |h| h.hop),
                r.sent,
                r.recognized.map_or("nothing".to_owned(), |p| p.to_string()),
                r.seconds
            );
        }
        if let Some(relay) = &relay {
            say!(
                "relay: sent {}, delivered {}{}",
                relay["sent"].as_str().unwrap_or("?"),
                relay["delivered"].as_str().unwrap_or("nothing"),
                if relay["correct"] == true {
                    " ok"
                } else {
                    " WRONG"
                }
            );
        }
    }
    if let Some(c) = &competition {
        say!(
            "competition: the follower read {} and chose {}: {}",
            c["recognized"].as_str().unwrap_or("nothing"),
            c["chosen"].as_str().unwrap_or("neither"),
            c["why"].as_str().unwrap_or("")
        );
    }
    say!(
        "the swarm flew in {seconds:.0} s; the reports are in {}",
        flown
            .iter()
            .map(|(_, f)| f.summary.dir.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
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
        let mission = vec![("demo".to_owned(), directive.clone())];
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
            in_flight: mission
                .iter()
                .filter(|m| m.summary.state == RunState::Running)
                .cloned()
                .collect(),
            mission,
            geofence: self.config.safety.geofence,
        }
    }
}
