//! One mission run: the I/O shell around the sans-IO foragers and followers.
//! Every 10 ms each machine is ticked with its drone's newest navdata and its
//! commands go to the driver; each follower's decoded video feeds its own
//! recogniser while it watches; and every phase change, navdata packet, round and
//! recording goes to the report as it happens. No radio message passes between
//! the drones: the daemon never tells a follower what a forager flies, and in a
//! relay the next hop dances what the last follower *read*.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ardrone::Drone;
use ardrone::proto::config::ConfigIds;
use ardrone::proto::navdata::{DroneState, Navdata};
use ardrone::proto::session::LinkState;
use ardrone::video::{DecodedFrame, FRONT_CAMERA_FOCAL, VideoClient, VideoOptions};
use mission::control::{DEFAULT_TILT, Gains};
use mission::follower::{Follower, FollowerConfig, Recruitment, Sightline};
use mission::forager::{Abort, Command, Forager, ForagerConfig, Phase};
use mission::plan::{FlightPlan, WAGGLE_EMPHASIS, WAGGLE_TILT};
use mission::safety::SafetyPolicy;
use mission::vocabulary::Vocabulary;
use mission::waggle::Message;
use serde::Serialize;
use tokio::sync::watch;
use tokio_util::task::AbortOnDropHandle;
use vision::stabilise::Attitude;
use vision::{CameraPose, Outcome, Pattern, Recognizer};

use crate::config::{Config, Crew, DanceConfig, MissionConfig, RoundConfig, VisionConfig};
use crate::service::fleet::link_name;
use crate::service::live::Live;
use crate::service::report::{
    Choice, Consensus, Hop, ReportWriter, RivalReport, RoundReport, RunState, Summary,
    WaggleReport, WatcherReport, utc_now, write_atomically, write_debug_images,
};
use crate::service::sight::Sight;

use super::campaign::{Campaign, Next, RoundEnd, Spot};
pub use super::round::Directive;
use super::round::{Ending, LANDING_LIMIT, Round, SILENT_LANDING_LIMIT, Sensed};

/// What the runner puts in `events.jsonl` besides the round's own
/// ([`RoundEvent`](super::round::RoundEvent)); the report adds the time.
#[derive(Debug, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
enum RunEvent<'a> {
    MissionEnd {
        state: RunState,
    },
    RoundStart {
        round: usize,
        pattern: Pattern,
        message: &'a str,
    },
    RoundFailed {
        why: &'a str,
    },
    RoundEnd {
        round: usize,
        sent: Pattern,
        recognized: Option<Pattern>,
        message: Option<&'a str>,
        correct: Option<bool>,
    },
    Phase {
        drone: &'a str,
        phase: &'a str,
    },
    /// A machine gave up its part (safety, a timeout, the operator).
    Abort {
        drone: &'a str,
        why: &'a str,
    },
    Link {
        drone: &'a str,
        link: &'static str,
    },
    Recognized {
        drone: &'a str,
        pattern: Pattern,
        confidence: f64,
        message: Option<&'a str>,
    },
    /// The round ended with this drone's link lost: its phase is unconfirmed.
    Unconfirmed {
        drone: &'a str,
        phase: &'a str,
    },
}

/// A drone taking part, by its config name.
#[derive(Debug, Clone)]
pub struct Member {
    pub name: String,
    pub drone: Drone,
}

/// Everything a run needs to know, copied out of the config when it starts (a
/// reload never changes a mission in flight).
#[derive(Debug, Clone)]
pub struct MissionSpec {
    pub name: String,
    pub rounds: Vec<RoundConfig>,
    pub vocabulary: Vocabulary,
    pub dance: DanceConfig,
    pub vision: VisionConfig,
    pub safety: SafetyPolicy,
    pub reports: PathBuf,
    /// The shortest dance of the mission, seconds: agreed beforehand like the
    /// vocabulary, so the follower may know it without a radio.
    pub shortest_dance: f64,
    /// Who flies, in which part, and where each stands on the map.
    pub crew: Crew,
    pub spots: Vec<Spot>,
    /// Where the dashboard's live view is published.
    pub live: Live,
}

impl MissionSpec {
    /// The mission `name` of `config`, its crew resolved (as validated when the
    /// config was loaded).
    pub fn new(config: &Config, name: &str, mission: &MissionConfig) -> anyhow::Result<Self> {
        let crew = config
            .crew(mission)
            .map_err(|(_, why)| anyhow::anyhow!("mission {name:?}: {why}"))?;
        let spots = crew
            .names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                let drone = config.drones.iter().find(|d| &d.name == n);
                match drone.and_then(|d| d.at) {
                    Some(at) => Spot::new(at, drone.and_then(|d| d.heading).unwrap_or(0.0)),
                    // The paper's pair: the forager `standoff` ahead, facing
                    // the follower.
                    None if i < crew.foragers => Spot::new([config.dance.standoff, 0.0], 180.0),
                    None => Spot::new([0.0, 0.0], 0.0),
                }
            })
            .collect();
        Ok(Self {
            name: name.to_owned(),
            rounds: mission.rounds.clone(),
            vocabulary: mission.vocabulary(),
            dance: config.dance,
            vision: config.vision,
            safety: config.safety,
            reports: config.reports.dir.clone(),
            shortest_dance: shortest_dance(&config.dance, &mission.rounds),
            crew,
            spots,
            live: Live::default(),
        })
    }

    /// Hops per configured round: a relay flies its chain's, others one.
    fn hops(&self) -> usize {
        if self.crew.relay {
            self.crew.names.len() - 1
        } else {
            1
        }
    }
}

/// The forager's plan for a round, centred on `centre` of its take-off frame.
/// The shortest dance `rounds` may hold, seconds: what the follower may know
/// beforehand without a radio. A waggle round counts as the shortest waggle the
/// protocol can dance (to its nearest place), not as its own, whose length
/// tells its distance.
pub fn shortest_dance(dance: &DanceConfig, rounds: &[RoundConfig]) -> f64 {
    let nearest = Message {
        bearing_deg: 0.0,
        distance_m: *mission::waggle::DISTANCES.start(),
    };
    rounds
        .iter()
        .flat_map(RoundConfig::dances)
        .filter_map(|r| match r.place() {
            Some(_) => Some(dance.waggle_plan(&nearest, [0.0; 2])),
            None => plan_for(dance, r, [0.0; 2]),
        })
        .map(|plan| plan.trajectory().duration())
        .fold(f64::INFINITY, f64::min)
}

fn plan_for(dance: &DanceConfig, round: &RoundConfig, centre: [f64; 2]) -> Option<FlightPlan> {
    match round.place() {
        Some(place) => Some(dance.waggle_plan(&place, centre)),
        None => dance.plan_laps(round.pattern, centre, round.laps.unwrap_or(1)),
    }
}

/// Who dances and who watches in one round, by crew index, and what each
/// forager dances.
#[derive(Debug, Clone)]
struct Cast {
    foragers: Vec<(usize, RoundConfig)>,
    followers: Vec<usize>,
    hop: Option<Hop>,
}

/// A run as the status API shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionStatus {
    #[serde(flatten)]
    pub summary: Summary,
    /// The round being flown (1-based), 0 before the first.
    pub round: usize,
    /// The round in flight, live.
    pub current: Option<RoundReport>,
}

/// The longest a round may take before the runner lands both drones itself, on top
/// of the machines' own step timeouts; and the longest a landing may then take.
const TICK: Duration = Duration::from_millis(10);
const EMERGENCY_RESET_LIMIT: Duration = Duration::from_secs(3);
/// A drone in emergency is reset once its altitude reads below this, or after
/// `FALL_LIMIT` whatever it reads.
const ON_THE_GROUND_MM: i32 = 300;
const FALL_LIMIT: Duration = Duration::from_secs(5);
/// Starting or finishing a recording is bounded too: a stuck video link must not
/// hold the mission.
const RECORDING_LIMIT: Duration = Duration::from_secs(20);

/// Flies the whole mission with `crew` (the members in `spec.crew`'s order) and
/// returns its summary (also in the report directory). Progress is published on
/// `progress` as it happens.
pub async fn run(
    spec: MissionSpec,
    crew: Vec<Member>,
    mut directives: watch::Receiver<Directive>,
    progress: watch::Sender<Option<MissionStatus>>,
) -> anyhow::Result<Summary> {
    anyhow::ensure!(
        crew.len() == spec.crew.names.len(),
        "the mission needs {} drones, {} were given",
        spec.crew.names.len(),
        crew.len()
    );
    let summary = Summary {
        mission: spec.name.clone(),
        state: RunState::Running,
        started: utc_now(),
        finished: None,
        forager: spec.crew.forager_names(),
        follower: spec.crew.follower_names(),
        rounds_planned: spec.rounds.len() * spec.hops(),
        rounds: Vec::new(),
        dir: PathBuf::new(),
        report_errors: 0,
    };
    let started = Instant::now();
    let mut report = ReportWriter::create(&spec.reports, summary)?;
    report.publish_to(spec.live.clone());
    tracing::info!(mission = %spec.name, report = %report.dir().display(), "mission started");
    let campaign = Campaign::new(spec.rounds.len() * spec.hops(), spec.spots.clone());
    let mut run = Run {
        links: vec![None; crew.len()],
        spec,
        crew,
        report,
        started,
        progress,
        campaign,
        relayed: None,
    };
    run.publish(0, None);
    let state = loop {
        let index = match run.campaign.next(*directives.borrow_and_update()) {
            Next::Round(index) => index,
            Next::End(state) => break state,
        };
        let report = match run.cast(index) {
            Ok(cast) => run.round(index + 1, cast, &mut directives).await,
            Err(lost) => run.relay_broken(index + 1, lost),
        };
        run.relayed = report.recognized.filter(|p| *p != Pattern::None);
        run.report.finish_round(report);
        run.publish(index + 1, None);
    };
    run.report.finish(state);
    run.report.event(run.t(), &RunEvent::MissionEnd { state });
    run.publish(run.report.summary().rounds.len(), None);
    tracing::info!(mission = %run.spec.name, ?state, correct = run.report.summary().correct(), "mission ended");
    Ok(run.report.summary().clone())
}

struct Run {
    spec: MissionSpec,
    crew: Vec<Member>,
    report: ReportWriter,
    /// The run's clock: the report's times and the rounds' are seconds since.
    started: Instant,
    progress: watch::Sender<Option<MissionStatus>>,
    /// Which round is next, when the mission ends, where the drones stand.
    campaign: Campaign,
    /// Each member's link as last noted.
    links: Vec<Option<LinkState>>,
    /// What the last round's follower read: a relay's next hop dances it.
    relayed: Option<Pattern>,
}

/// One round's sans-IO machine and each follower's eye on the forager.
struct Flight {
    cast: Cast,
    round: Round,
    eyes: Vec<Eye>,
}

/// A follower's video (for the round only: a drone streams, and the ground
/// decodes, only while it watches), its recogniser and, for the first, the
/// dashboard's view of its camera.
struct Eye {
    video: VideoClient,
    sight: Sight,
    /// Its follower's drift across the line of sight, each tick, for the
    /// frames the sight is fed.
    sightline: watch::Sender<Option<Sightline>>,
    _shown: Option<AbortOnDropHandle<()>>,
}

/// A relay hop that cannot be flown: the follower before read nothing, so
/// there is nothing to dance.
struct Lost {
    hop: Hop,
}

/// How long since `drone` last sent navdata (forever if it never did).
fn silent_for(drone: &Drone) -> Duration {
    drone
        .telemetry()
        .borrow()
        .received_at
        .map_or(Duration::MAX, |at| at.elapsed())
}

/// The newest navdata of `drone` if it is newer than `last`.
fn fresh(drone: &Drone, last: &mut u32) -> Option<Navdata> {
    // Compared in place: this runs every tick, and most ticks bring nothing new.
    let telemetry = drone.telemetry();
    let newest = telemetry.borrow();
    let nav = newest.navdata.as_ref().filter(|n| n.sequence != *last)?;
    *last = nav.sequence;
    Some(nav.clone())
}

/// The follower camera's attitude from its newest navdata: the stabiliser's prior
/// for how the picture moved since the last frame.
fn camera_attitude(drone: &Drone) -> Option<Attitude> {
    let telemetry = drone.telemetry();
    let newest = telemetry.borrow();
    let demo = newest.navdata.as_ref()?.options.demo?;
    // Navdata angles are milli-degrees; theta is negative nose down, as the
    // stabiliser's pitch (nose-up positive) expects.
    let radians = |milli: f32| (f64::from(milli) / 1000.0).to_radians();
    Some(Attitude {
        pitch: radians(demo.theta),
        roll: radians(demo.phi),
        yaw: radians(demo.psi),
    })
}

/// A round needs the link up; a drone left in emergency by the last mission is
/// reset first (it is on the ground with its motors cut) and must confirm it.
async fn ready_to_fly(member: &Member) -> Result<(), String> {
    let telemetry = member.drone.telemetry().borrow().clone();
    let Some(nav) = telemetry.navdata.filter(|_| telemetry.ready) else {
        return Err("no navdata".into());
    };
    if nav.state.contains(DroneState::EMERGENCY) {
        // A cut drone may still be falling: reset it only once it is down (or
        // surely down, after a while).
        let mut telemetry = member.drone.telemetry();
        let down = telemetry.wait_for(|t| {
            t.navdata
                .as_ref()
                .and_then(|n| n.options.demo)
                .is_some_and(|d| d.altitude < ON_THE_GROUND_MM)
        });
        let _ = tokio::time::timeout(FALL_LIMIT, down).await;
        tracing::warn!(drone = %member.name, "resetting the emergency state before take-off");
        member
            .drone
            .reset_emergency()
            .await
            .map_err(|e| e.to_string())?;
        let cleared = telemetry.wait_for(|t| {
            t.navdata
                .as_ref()
                .is_some_and(|n| !n.state.contains(DroneState::EMERGENCY))
        });
        match tokio::time::timeout(EMERGENCY_RESET_LIMIT, cleared).await {
            Ok(Ok(_)) => {}
            Ok(Err(_)) => return Err("the driver stopped".into()),
            Err(_) => return Err("it stayed in emergency".into()),
        }
    }
    Ok(())
}

/// Sets `member`'s tilt limit (`control:euler_angle_max`, radians). It is a
/// user key, which the firmware takes only under multiconfig: the ids are
/// switched on first (the same ones again on later rounds).
async fn set_tilt_limit(member: &Member, radians: f64) -> Result<(), ardrone::DroneError> {
    let ids = ConfigIds::generate("mrocs", env!("CARGO_PKG_VERSION"), &member.name, *SESSION);
    member.drone.activate_multiconfig(ids).await?;
    member
        .drone
        .set_config("control:euler_angle_max", &format!("{radians:.6}"))
        .await
}

/// This process's multiconfig session id: drawn once (the SDK draws it at
/// random), never 0 (which means no multiconfig).
static SESSION: std::sync::LazyLock<u32> = std::sync::LazyLock::new(|| {
    use std::hash::BuildHasher;
    let drawn = std::collections::hash_map::RandomState::new().hash_one(std::process::id());
    (drawn as u32).max(1)
});

/// Once the recogniser's thread has finished: the round's debug images, and the
/// verdict the follower concluded on, else its last while it watched
/// (`verdict.json`: the features, the reason, every candidate path weighed, a
/// waggle's runs), so a wrong reading can be looked into.
async fn keep_verdict(index: usize, dir: &Path, verdict: Option<&Outcome>, sight: Sight) {
    match tokio::task::spawn_blocking(move || sight.finish()).await {
        Ok(Some(recognizer)) => {
            if let Err(e) = write_debug_images(dir, &recognizer) {
                tracing::warn!("round {index}: no debug images: {e:#}");
            }
        }
        _ => tracing::warn!("round {index}: the recogniser's thread died; no debug images"),
    }
    let Some(verdict) = verdict else {
        return;
    };
    let written = serde_json::to_vec_pretty(verdict)
        .map_err(std::io::Error::other)
        .and_then(|json| write_atomically(&dir.join("verdict.json"), &json));
    if let Err(e) = written {
        tracing::warn!("round {index}: verdict.json not written: {e}");
    }
}

async fn apply(drone: &Drone, commands: Vec<Command>) {
    for c in commands {
        let sent = match c {
            Command::Takeoff => drone.takeoff().await,
            Command::Land => drone.land().await,
            Command::Hover => drone.hover().await,
            Command::Move(p) => drone.move_by(p.roll, p.pitch, p.gaz, p.yaw).await,
            Command::Emergency => drone.emergency().await,
        };
        if let Err(e) = sent {
            tracing::warn!(drone = %drone.addr(), "command {c:?} not sent: {e}");
        }
    }
}

fn abort_name(abort: Option<Abort>) -> Option<String> {
    abort.map(|a| match a {
        Abort::Safety(reason) => format!("safety: {reason:?}").to_lowercase(),
        Abort::Timeout(step) => format!("timeout: {step}"),
        Abort::EmergencyStop => "emergency stop".to_owned(),
        Abort::Operator => "landed by the operator".to_owned(),
        Abort::DroneEmergency => "the drone cut its motors".to_owned(),
        Abort::NoDance => "the forager's dance ended early".to_owned(),
    })
}

fn phase_name(phase: &Phase) -> String {
    match phase {
        Phase::Dancing { round } => format!("Dancing({round})"),
        other => format!("{other:?}"),
    }
}

impl Run {
    /// Seconds since the run started.
    fn t(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn publish(&self, round: usize, current: Option<RoundReport>) {
        self.progress.send_replace(Some(MissionStatus {
            summary: self.report.summary().clone(),
            round,
            current,
        }));
    }

    /// Who flies the campaign's round `index` (from 0), and what they dance.
    fn cast(&self, index: usize) -> Result<Cast, Lost> {
        let hops = self.spec.hops();
        let configured = &self.spec.rounds[index / hops];
        if !self.spec.crew.relay {
            let split = self.spec.crew.foragers;
            return Ok(Cast {
                foragers: configured.dances().cloned().enumerate().collect(),
                followers: (split..self.crew.len()).collect(),
                hop: None,
            });
        }
        let k = index % hops;
        let hop = Hop {
            hop: k + 1,
            hops,
            from: self.crew[k].name.clone(),
            to: self.crew[k + 1].name.clone(),
        };
        // The first hop dances the mission's message; every later one what the
        // dancer itself read, right or wrong.
        let dance = if k == 0 {
            configured.clone()
        } else {
            let Some(read) = self.relayed else {
                return Err(Lost { hop });
            };
            RoundConfig::shape(read, self.spec.vocabulary.message(read).unwrap_or(""))
        };
        Ok(Cast {
            foragers: vec![(k, dance)],
            followers: vec![k + 1],
            hop: Some(hop),
        })
    }

    /// The report of a relay hop not flown.
    fn relay_broken(&mut self, index: usize, lost: Lost) -> RoundReport {
        let why = format!(
            "{} read no message in the hop before: nothing to dance for {}",
            lost.hop.from, lost.hop.to
        );
        tracing::warn!("round {index}: {why}");
        self.report
            .event(self.t(), &RunEvent::RoundFailed { why: &why });
        self.campaign.round_over(RoundEnd {
            landed: Vec::new(),
            ended: None,
        });
        let mut live = RoundReport::new(index, Pattern::None, "", self.report.dir().to_owned());
        live.forager_phase = "Landed".into();
        live.follower_phase = "Landed".into();
        live.hop = Some(lost.hop);
        live
    }

    /// One round: checks, fresh machines, the flight, and its report.
    async fn round(
        &mut self,
        index: usize,
        cast: Cast,
        directives: &mut watch::Receiver<Directive>,
    ) -> RoundReport {
        let dance = cast.foragers[0].1.clone();
        let dir = match self.report.round_dir(index, dance.pattern) {
            Ok(dir) => dir,
            Err(e) => {
                tracing::error!("round {index}: no folder for its report: {e}");
                self.report
                    .dir()
                    .join(format!("round-{index}-{}", dance.pattern))
            }
        };
        let mut live = RoundReport::new(index, dance.pattern, &dance.message(), dir.clone());
        live.waggle = dance.place().as_ref().map(WaggleReport::sent);
        live.hop = cast.hop.clone();
        if let Some((i, rival)) = cast.foragers.get(1) {
            live.rival = Some(RivalReport {
                forager: self.crew[*i].name.clone(),
                sent: rival.pattern,
                message_sent: rival.message(),
                phase: "Start".into(),
                abort: None,
            });
        }
        if cast.followers.len() > 1 {
            live.followers = cast
                .followers
                .iter()
                .map(|&i| WatcherReport::new(&self.crew[i].name))
                .collect();
        }
        self.report.event(
            self.t(),
            &RunEvent::RoundStart {
                round: index,
                pattern: dance.pattern,
                message: &dance.message(),
            },
        );
        let mut flight = match self.prepare(cast).await {
            Ok(flight) => flight,
            Err(why) => {
                tracing::error!("round {index} cannot start: {why}");
                self.report
                    .event(self.t(), &RunEvent::RoundFailed { why: &why });
                live.forager_phase = "Landed".into();
                live.follower_phase = "Landed".into();
                self.campaign.could_not_start();
                return live;
            }
        };
        let recordings: Vec<PathBuf> = (0..flight.cast.followers.len())
            .map(|k| match k {
                0 => dir.join("follower.mp4"),
                _ => dir.join(format!(
                    "follower-{}.mp4",
                    self.crew[flight.cast.followers[k]].name
                )),
            })
            .collect();
        let not_recording = self.start_recording(index, &flight, &recordings).await;
        let start = self.t();
        let ended = self
            .fly(index, &mut flight, &mut live, directives, start)
            .await;
        // The machines believe what they commanded; say so where no navdata
        // backs it (status shows the link lost, the report must not say Landed).
        let members: Vec<usize> = flight
            .cast
            .foragers
            .iter()
            .map(|(i, _)| *i)
            .chain(flight.cast.followers.iter().copied())
            .collect();
        for (k, &i) in members.iter().enumerate() {
            // Silent for a second, not a momentary flap of the link state.
            if silent_for(&self.crew[i].drone) > Duration::from_secs(1) {
                let name = self.crew[i].name.clone();
                let (phase, _) = slots(&mut live, k, flight.cast.foragers.len());
                *phase = format!("unknown (link lost; commanded {phase})");
                tracing::error!(drone = %name, "round {index} ends with its link lost: {phase}");
                let phase = phase.clone();
                self.report.event(
                    self.t(),
                    &RunEvent::Unconfirmed {
                        drone: &name,
                        phase: &phase,
                    },
                );
            }
        }
        let recorded = self.stop_recording(index, &flight).await;
        let Flight { cast, round, eyes } = flight;
        let (foragers, watchers) = round.into_parts();
        for (k, ((eye, (_, verdict)), &member)) in eyes
            .into_iter()
            .zip(&watchers)
            .zip(&cast.followers)
            .enumerate()
        {
            let skipped = eye.sight.dropped();
            if k == 0 {
                live.frames_skipped = Some(skipped);
            }
            if let Some(w) = live.followers.get_mut(k) {
                w.frames_skipped = Some(skipped);
            }
            // The first follower's images in the round's folder, the others' in
            // one of their own.
            let images = match k {
                0 => dir.clone(),
                _ => dir.join(&self.crew[member].name),
            };
            keep_verdict(index, &images, verdict.as_ref(), eye.sight).await;
        }
        for (w, r) in live.followers.iter_mut().zip(&recorded) {
            w.frames_recorded = r.as_ref().ok().map(|(frames, _)| *frames);
        }
        match recorded.into_iter().next() {
            Some(Ok((frames, mp4))) => {
                live.frames_recorded = Some(frames);
                live.recording = Some(mp4);
            }
            Some(Err(why)) => {
                live.recording_error = Some(not_recording.unwrap_or(why));
            }
            None => {}
        }
        live.seconds = self.t() - start;
        live.forager_abort = abort_name(foragers[0].aborted());
        live.follower_abort = abort_name(watchers[0].0.aborted());
        if let Some(r) = live.rival.as_mut() {
            r.abort = abort_name(foragers.get(1).and_then(Forager::aborted));
        }
        for (w, (follower, _)) in live.followers.iter_mut().zip(&watchers) {
            w.abort = abort_name(follower.aborted());
        }
        let (forager, follower) = (cast.foragers[0].0, cast.followers[0]);
        if let Some(w) = live
            .waggle
            .as_mut()
            .filter(|w| w.decoded_bearing_deg.is_some())
        {
            let sent = Message {
                bearing_deg: w.true_bearing_deg,
                distance_m: w.true_distance_m,
            };
            let place = sent.target(self.campaign.dance_seen_by(forager, follower), 0.0);
            let at = watchers[0].0.position();
            w.arrival_error_m = Some((at[0] - place[0]).hypot(at[1] - place[1]));
        }
        if cast.foragers.len() > 1 {
            live.choice = Some(choice(&live, &cast, &self.crew, watchers[0].1.as_ref()));
        }
        let landed = cast
            .foragers
            .iter()
            .zip(&foragers)
            .map(|((i, _), f)| (*i, f.position(), f.aborted()))
            .chain(
                cast.followers
                    .iter()
                    .zip(&watchers)
                    .map(|(i, (f, _))| (*i, f.position(), f.aborted())),
            )
            .map(|(i, p, abort)| (i, [p[0], p[1]], abort))
            .collect();
        self.campaign.round_over(RoundEnd { landed, ended });
        self.report.event(
            self.t(),
            &RunEvent::RoundEnd {
                round: index,
                sent: live.sent,
                recognized: live.recognized,
                message: live.message.as_deref(),
                correct: live.correct,
            },
        );
        live
    }

    /// Every drone of `cast` ready, and the round's machines: each forager's
    /// plan shifted to where it now stands, each follower's stand-off likewise,
    /// and each follower's recogniser.
    async fn prepare(&self, cast: Cast) -> Result<Flight, String> {
        let members = cast
            .foragers
            .iter()
            .map(|(i, _)| *i)
            .chain(cast.followers.iter().copied());
        for i in members {
            let member = &self.crew[i];
            ready_to_fly(member)
                .await
                .map_err(|why| format!("{}: {why}", member.name))?;
        }
        let mut foragers = Vec::new();
        for (i, dance) in &cast.foragers {
            let mut plan = plan_for(&self.spec.dance, dance, self.campaign.first_spot(*i))
                .ok_or_else(|| format!("{} cannot be danced", dance.pattern))?;
            let gains = match dance.place() {
                Some(_) => match set_tilt_limit(&self.crew[*i], WAGGLE_TILT).await {
                    Ok(()) => {
                        plan.swing_emphasis = WAGGLE_EMPHASIS;
                        Gains {
                            tilt_limit: WAGGLE_TILT,
                            ..Gains::default()
                        }
                    }
                    Err(e) => {
                        tracing::warn!(
                            drone = %self.crew[*i].name,
                            "the tilt limit could not be raised for the waggle: its swing \
                             is flown at about half its size, which a follower may not read: {e}"
                        );
                        Gains::default()
                    }
                },
                None => {
                    // A waggle round before may have raised it; the gains are
                    // tuned to the default.
                    if let Err(e) = set_tilt_limit(&self.crew[*i], DEFAULT_TILT).await {
                        tracing::warn!(
                            drone = %self.crew[*i].name,
                            "the tilt limit is not confirmed as the default 12°: {e}"
                        );
                    }
                    Gains::default()
                }
            };
            foragers.push(
                Forager::new(ForagerConfig {
                    safety: self.spec.safety,
                    gains,
                    ..ForagerConfig::new(plan)
                })
                .map_err(|e| e.to_string())?,
            );
        }
        let vision = self.spec.vision;
        let (first_forager, _) = &cast.foragers[0];
        let mut followers = Vec::new();
        let mut eyes = Vec::new();
        // Agreed for the mission, not told per round: which round dances a
        // waggle is part of the message.
        let waggles = self
            .spec
            .rounds
            .iter()
            .any(|r| r.pattern == Pattern::Waggle);
        for (k, &i) in cast.followers.iter().enumerate() {
            // Told a place, it flies there: the dance is `standoff` ahead of
            // where it first took off.
            let recruitment = waggles.then(|| Recruitment {
                dance_at: self.campaign.dance_seen_by(*first_forager, i),
                ..Recruitment::ahead(self.spec.dance.standoff)
            });
            followers.push(Follower::new(FollowerConfig {
                standoff: {
                    let [x, y] = self.campaign.first_spot(i);
                    [x, y, self.spec.dance.follower_altitude]
                },
                safety: self.spec.safety,
                vocabulary: self.spec.vocabulary.clone(),
                watch_timeout: vision.watch_timeout,
                min_confidence: vision.min_confidence,
                confirmations: vision.confirmations,
                // No dance of the mission can have been seen whole before the
                // shortest one could end. The paper's classifier names a shape
                // for any silhouette; the robust one closed a loop out of the
                // forager's wobbly approach 6 s into a watch (CI, under load),
                // before its dance began.
                min_watch: self.spec.shortest_dance,
                shape_hold: recruitment
                    .map_or(0.0, |r| r.lobe_hold(self.spec.safety.geofence.as_ref())),
                recruitment,
                ..FollowerConfig::default()
            }));
            let video = VideoClient::connect(
                self.crew[i].drone.addr().video_addr(),
                VideoOptions::default(),
            )
            .map_err(|e| format!("no video decoder for {}: {e}", self.crew[i].name))?;
            let drone = self.crew[i].drone.clone();
            let (sightline, drift) = watch::channel(None);
            let recognizer = Recognizer::expecting(vision.method, vision.expect_at);
            // The dashboard shows the first follower's eye.
            let live = if k == 0 {
                self.spec.live.clone()
            } else {
                Live::default()
            };
            let sight = Sight::feeding(
                if waggles {
                    recognizer
                } else {
                    recognizer.without_waggles()
                },
                video.subscribe(),
                move |frame: &DecodedFrame| CameraPose {
                    attitude: camera_attitude(&drone),
                    parallax: drift.borrow().map(|s: Sightline| {
                        s.parallax(FRONT_CAMERA_FOCAL * f64::from(frame.frame.image.width()))
                    }),
                },
                live.clone(),
            )
            .map_err(|e| format!("no thread for the recogniser: {e}"))?;
            let shown = (k == 0).then(|| {
                let frames = video.subscribe();
                AbortOnDropHandle::new(tokio::spawn(async move { live.show(frames).await }))
            });
            eyes.push(Eye {
                video,
                sight,
                sightline,
                _shown: shown,
            });
        }
        Ok(Flight {
            cast,
            round: Round::new(foragers, followers, vision.interval),
            eyes,
        })
    }

    /// Steps the round every 10 ms until every drone has landed, feeding the
    /// followers' verdicts in and carrying out what each step says; returns how
    /// the mission must end, if the operator (or a limit) ended it.
    async fn fly(
        &mut self,
        index: usize,
        flight: &mut Flight,
        live: &mut RoundReport,
        directives: &mut watch::Receiver<Directive>,
        start: f64,
    ) -> Option<RunState> {
        let foragers: Vec<usize> = flight.cast.foragers.iter().map(|(i, _)| *i).collect();
        let followers = flight.cast.followers.clone();
        let members: Vec<usize> = foragers.iter().chain(&followers).copied().collect();
        let mut last = vec![0; members.len()];
        let mut watching = vec![false; followers.len()];
        let mut tick = tokio::time::interval(TICK);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let navs: Vec<Option<Navdata>> = members
                .iter()
                .zip(&mut last)
                .map(|(&i, last)| fresh(&self.crew[i].drone, last))
                .collect();
            let now = self.t();
            let (nav_f, nav_w) = navs.split_at(foragers.len());
            let step = flight.round.step(Sensed {
                t: now - start,
                directive: *directives.borrow_and_update(),
                foragers: nav_f.iter().map(Option::as_ref).collect(),
                followers: nav_w.iter().map(Option::as_ref).collect(),
                silence: members
                    .iter()
                    .map(|&i| silent_for(&self.crew[i].drone).as_secs_f64())
                    .collect(),
                verdicts: flight
                    .eyes
                    .iter_mut()
                    .zip(&watching)
                    .map(|(eye, on)| on.then(|| eye.sight.take()).flatten())
                    .collect(),
            });
            for event in &step.events {
                self.report.event(now, event);
            }
            match step.end {
                Some(Ending::LandingLimit(state)) => {
                    tracing::error!("the drones did not report landing within {LANDING_LIMIT} s");
                    return Some(state);
                }
                Some(Ending::Silent(state)) => {
                    tracing::error!(
                        "no drone has sent navdata for {SILENT_LANDING_LIMIT} s: the round ends unconfirmed"
                    );
                    return Some(state);
                }
                _ => {}
            }
            for (k, eye) in flight.eyes.iter_mut().enumerate() {
                watching[k] = step.watch[k];
                eye.sight.watch(step.watch[k]);
                if step.ask[k] {
                    eye.sight.ask();
                }
            }
            for (&i, commands) in members
                .iter()
                .zip(step.foragers.into_iter().chain(step.followers))
            {
                apply(&self.crew[i].drone, commands).await;
            }
            for (eye, follower) in flight.eyes.iter().zip(flight.round.followers()) {
                eye.sightline.send_replace(follower.sightline());
            }
            let positions = flight
                .round
                .foragers()
                .iter()
                .map(Forager::position)
                .chain(flight.round.followers().map(Follower::position));
            self.spec.live.set_estimated(
                members
                    .iter()
                    .zip(positions)
                    .map(|(&i, at)| (self.crew[i].name.clone(), self.campaign.on_map(i, at)))
                    .collect(),
            );
            self.note(now, live, index, flight, &navs);
            if let Some(Ending::Landed(state)) = step.end {
                return state;
            }
        }
    }

    /// Starts each follower's recording; why the first is not recorded, if it
    /// is not.
    async fn start_recording(
        &self,
        index: usize,
        flight: &Flight,
        mp4s: &[PathBuf],
    ) -> Option<String> {
        let mut first = None;
        for (k, ((eye, &i), mp4)) in flight
            .eyes
            .iter()
            .zip(&flight.cast.followers)
            .zip(mp4s)
            .enumerate()
        {
            let why =
                match tokio::time::timeout(RECORDING_LIMIT, eye.video.start_recording(mp4.clone()))
                    .await
                {
                    Ok(Ok(())) => continue,
                    Ok(Err(e)) => e.to_string(),
                    Err(_) => "the video link is stuck".to_owned(),
                };
            tracing::warn!(
                "round {index}: {} is not recorded: {why}",
                self.crew[i].name
            );
            if k == 0 {
                first = Some(why);
            }
        }
        first
    }

    /// Each follower's frames recorded and MP4 if its recording finished, or why
    /// not.
    async fn stop_recording(
        &self,
        index: usize,
        flight: &Flight,
    ) -> Vec<Result<(u64, PathBuf), String>> {
        let mut recorded = Vec::new();
        for (eye, &i) in flight.eyes.iter().zip(&flight.cast.followers) {
            let why = match tokio::time::timeout(RECORDING_LIMIT, eye.video.stop_recording()).await
            {
                Ok(Ok(r)) => {
                    recorded.push(Ok((r.frames, r.mp4)));
                    continue;
                }
                Ok(Err(e)) => e.to_string(),
                Err(_) => "the recording did not finish; its raw stream is kept".to_owned(),
            };
            tracing::warn!(
                "round {index}: no recording of {}: {why}",
                self.crew[i].name
            );
            recorded.push(Err(why));
        }
        recorded
    }

    /// Logs what changed this tick (at `t`, the run's seconds): telemetry rows,
    /// phase changes, the verdicts.
    fn note(
        &mut self,
        t: f64,
        live: &mut RoundReport,
        index: usize,
        flight: &Flight,
        navs: &[Option<Navdata>],
    ) {
        let round = &flight.round;
        // Each drone of the round: its crew index, phase and why it gave up.
        let drones: Vec<(usize, String, Option<Abort>)> = flight
            .cast
            .foragers
            .iter()
            .zip(round.foragers())
            .map(|((i, _), f)| (*i, phase_name(f.phase()), f.aborted()))
            .chain(
                flight
                    .cast
                    .followers
                    .iter()
                    .zip(round.followers())
                    .map(|(i, f)| (*i, format!("{:?}", f.phase()), f.aborted())),
            )
            .collect();
        let mut changed = false;
        for (k, ((i, phase, abort), nav)) in drones.iter().zip(navs).enumerate() {
            let name = self.crew[*i].name.clone();
            if let Some(nav) = nav {
                self.report.telemetry(t, index, &name, phase, nav);
            }
            let foragers = flight.cast.foragers.len();
            let (noted_phase, noted_abort) = slots(live, k, foragers);
            let new_phase = noted_phase != phase;
            if new_phase {
                noted_phase.clone_from(phase);
                self.report.event(
                    t,
                    &RunEvent::Phase {
                        drone: &name,
                        phase,
                    },
                );
                changed = true;
            }
            // Every intervention and every link change, as it happens.
            if let (None, Some(why)) = (noted_abort.as_ref(), abort_name(*abort)) {
                tracing::warn!(drone = %name, "round {index}: {why}");
                self.report.event(
                    t,
                    &RunEvent::Abort {
                        drone: &name,
                        why: &why,
                    },
                );
                *noted_abort = Some(why);
                changed = true;
            }
            // The first follower's phase is the round's, and its own entry's.
            if let (true, Some(w)) = (new_phase && k == foragers, live.followers.first_mut()) {
                w.phase.clone_from(phase);
            }
            let link = self.crew[*i].drone.telemetry().borrow().link;
            let last = &mut self.links[*i];
            if *last != Some(link) {
                if last.is_some() {
                    tracing::warn!(drone = %name, "link {}", link_name(link));
                }
                *last = Some(link);
                self.report.event(
                    t,
                    &RunEvent::Link {
                        drone: &name,
                        link: link_name(link),
                    },
                );
            }
        }
        for (k, follower) in round.followers().enumerate() {
            let Some(r) = follower.report() else { continue };
            let name = &self.crew[flight.cast.followers[k]].name;
            let danced = live.is_sent(r.pattern);
            let concluded = match live.followers.get_mut(k) {
                Some(w) if w.recognized.is_none() => {
                    w.recognized = Some(r.pattern);
                    w.confidence = Some(r.confidence);
                    w.message = r.message.clone();
                    w.correct = Some(danced);
                    w.seconds_watched = Some(r.watched);
                    true
                }
                Some(_) => false,
                None if live.recognized.is_none() => {
                    live.recognized = Some(r.pattern);
                    live.confidence = Some(r.confidence);
                    live.message = r.message.clone();
                    live.correct = Some(danced);
                    if let (Some(w), Some(d)) = (live.waggle.as_mut(), r.waggle.as_ref()) {
                        w.decoded_bearing_deg = Some(d.message.bearing_deg);
                        w.decoded_distance_m = Some(d.message.distance_m);
                        w.runs_seen = Some(d.runs_seen);
                    }
                    live.seconds_watched = Some(r.watched);
                    true
                }
                None => false,
            };
            if concluded {
                tracing::info!(drone = %name, "round {index}: read {} ({:.2})", r.pattern, r.confidence);
                self.report.event(
                    t,
                    &RunEvent::Recognized {
                        drone: name,
                        pattern: r.pattern,
                        confidence: r.confidence,
                        message: r.message.as_deref(),
                    },
                );
                changed = true;
            }
        }
        // Several followers: once all have concluded, the round's reading is
        // their majority.
        if !live.followers.is_empty()
            && live.consensus.is_none()
            && live.followers.iter().all(|w| w.recognized.is_some())
        {
            let consensus = Consensus::of(live.followers.iter().map(|w| w.recognized));
            live.recognized = consensus.pattern;
            live.message = consensus
                .pattern
                .and_then(|p| self.spec.vocabulary.message(p))
                .map(str::to_owned);
            live.confidence = Some(consensus.votes as f64 / consensus.of as f64);
            live.correct = Some(consensus.pattern.is_some_and(|p| live.is_sent(p)));
            live.seconds_watched = live
                .followers
                .iter()
                .filter_map(|w| w.seconds_watched)
                .reduce(f64::max);
            live.consensus = Some(consensus);
            changed = true;
        }
        if changed {
            self.publish(index, Some(live.clone()));
        }
    }
}

/// Where the report keeps the phase of the round's drone `k` (its `foragers`,
/// then its followers), and why it gave up: the round's own fields for the
/// first of each, the rival's for the second forager; the other followers' in
/// their own entries.
fn slots(live: &mut RoundReport, k: usize, foragers: usize) -> (&mut String, &mut Option<String>) {
    match (k, live.rival.as_mut()) {
        (1, Some(rival)) if foragers > 1 => (&mut rival.phase, &mut rival.abort),
        (k, _) if k < foragers => (&mut live.forager_phase, &mut live.forager_abort),
        (k, _) if k == foragers => (&mut live.follower_phase, &mut live.follower_abort),
        (k, _) => match live.followers.get_mut(k - foragers) {
            Some(w) => (&mut w.phase, &mut w.abort),
            None => (&mut live.follower_phase, &mut live.follower_abort),
        },
    }
}

/// Which rival's dance the follower read, and why it took that one: by the time
/// it was sure of a dance, the one it had seen in more frames (as its recogniser
/// weighed the paths; a recruit follows the dance it meets more of).
fn choice(live: &RoundReport, cast: &Cast, crew: &[Member], verdict: Option<&Outcome>) -> Choice {
    let dances: Vec<(&str, Pattern)> = cast
        .foragers
        .iter()
        .map(|(i, d)| (crew[*i].name.as_str(), d.pattern))
        .collect();
    let Some(read) = live.recognized else {
        return Choice {
            chosen: None,
            why: "the follower read nothing".into(),
        };
    };
    // The frames the recogniser saw each dance's path in, if it weighed one,
    // and whether all it saw of it lay away from where it looked.
    let seen = |pattern: Pattern| {
        let of_it = || {
            verdict
                .into_iter()
                .flat_map(|v| &v.candidates)
                .filter(move |c| c.pattern == pattern)
        };
        let taken = of_it().filter(|c| !c.away).map(|c| c.seen).max();
        match taken {
            Some(n) => Some((n, false)),
            None => of_it().map(|c| c.seen).max().map(|n| (n, true)),
        }
    };
    let Some(&(chosen, _)) = dances.iter().find(|(_, p)| *p == read) else {
        return Choice {
            chosen: None,
            why: format!("it read {read}, which neither forager danced"),
        };
    };
    let others: Vec<_> = dances
        .iter()
        .filter(|(_, p)| *p != read)
        .map(|&(name, p)| (name, p, seen(p)))
        .collect();
    let described: Vec<String> = others
        .iter()
        .map(|(name, p, sighting)| match sighting {
            Some((n, false)) => format!("{name}'s {p} in {n}"),
            Some((n, true)) => {
                format!("{name}'s {p} in {n}, but away from where the follower looked")
            }
            None => format!("{name}'s {p} not as a dance"),
        })
        .collect();
    let why = match seen(read) {
        Some((n, _)) => format!(
            "{}: {chosen}'s {read} in {n} frames, {}",
            // Seen more of than any other dance, or only the one where the
            // follower looked.
            if others.iter().any(|(.., s)| s.is_some_and(|(m, _)| m >= n)) {
                "the dance where it looked"
            } else {
                "the dance it saw more of"
            },
            described.join(", ")
        ),
        None => format!("its verdict was {read}; {}", described.join(", ")),
    };
    Choice {
        chosen: Some(chosen.to_owned()),
        why,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_waggle_round_counts_as_the_shortest_waggle_not_its_own() {
        let dance = DanceConfig::default();
        let waggle = |distance_m| {
            RoundConfig::waggle(Message {
                bearing_deg: 40.0,
                distance_m,
            })
        };
        let near = shortest_dance(&dance, &[waggle(3.0)]);
        let far = shortest_dance(&dance, &[waggle(15.0)]);
        assert_eq!(near, far, "its length would tell its distance");
        let protocol = mission::waggle::Protocol::default();
        let nearest = Message {
            bearing_deg: 0.0,
            distance_m: 1.0,
        };
        assert!((near - protocol.duration(&nearest)).abs() < 2.0, "{near}");
        // With a shape beside it, the shape's lap is shorter.
        let triangle = RoundConfig::shape(Pattern::Triangle, "victim found");
        assert!(shortest_dance(&dance, &[waggle(15.0), triangle]) < near);
    }
}
