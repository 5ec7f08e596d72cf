//! One mission run: the I/O shell around the sans-IO forager and follower. Every
//! 10 ms both machines are ticked with the newest navdata and their commands go to
//! the driver; the follower's decoded video feeds the recogniser while it watches;
//! and every phase change, navdata packet, round and recording goes to the report
//! as it happens. No radio message passes between the drones: the daemon never
//! tells the follower what the forager flies.

use std::path::{Path, PathBuf};
use std::time::Duration;

use ardrone::Drone;
use ardrone::proto::navdata::{DroneState, Navdata};
use ardrone::proto::session::LinkState;
use ardrone::video::{VideoClient, VideoOptions};
use mission::follower::{Follower, FollowerConfig, FollowerPhase};
use mission::forager::{Abort, Command, Forager, ForagerConfig, Phase};
use mission::safety::SafetyPolicy;
use mission::vocabulary::Vocabulary;
use serde::Serialize;
use serde_json::json;
use tokio::sync::watch;
use vision::stabilise::Attitude;
use vision::{Method, Outcome, Recognizer};

use crate::config::{Config, DanceConfig, MissionConfig, RoundConfig, VisionConfig};
use crate::service::fleet::link_name;
use crate::service::report::{
    ReportWriter, RoundReport, RunState, Summary, utc_now, write_atomically, write_debug_images,
};
use crate::service::sight::Sight;

/// What the operator wants of a running mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Directive {
    Fly,
    /// Land both drones and end the mission.
    Land,
    /// The daemon is stopping: land, finish the report, end.
    Shutdown,
    /// Cut the motors.
    Emergency,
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
}

impl MissionSpec {
    pub fn new(config: &Config, name: &str, mission: &MissionConfig) -> Self {
        Self {
            name: name.to_owned(),
            rounds: mission.rounds.clone(),
            vocabulary: mission.vocabulary(),
            dance: config.dance,
            vision: config.vision,
            safety: config.safety,
            reports: config.reports.dir.clone(),
            shortest_dance: mission
                .rounds
                .iter()
                .filter_map(|r| config.dance.plan(r.pattern, [0.0; 2]))
                .map(|plan| plan.trajectory().duration())
                .fold(f64::INFINITY, f64::min),
        }
    }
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
const ROUND_LIMIT: f64 = 240.0;
const LANDING_LIMIT: f64 = 30.0;
/// A landing (or an emergency stop) that no navdata has confirmed ends the
/// round once both drones have been silent this long.
const SILENT_LANDING_LIMIT: Duration = Duration::from_secs(5);
const TICK: Duration = Duration::from_millis(10);
const EMERGENCY_RESET_LIMIT: Duration = Duration::from_secs(3);
/// A drone in emergency is reset once its altitude reads below this, or after
/// `FALL_LIMIT` whatever it reads.
const ON_THE_GROUND_MM: i32 = 300;
const FALL_LIMIT: Duration = Duration::from_secs(5);
/// Starting or finishing a recording is bounded too: a stuck video link must not
/// hold the mission.
const RECORDING_LIMIT: Duration = Duration::from_secs(20);

/// Flies the whole mission and returns its summary (also in the report directory).
/// Progress is published on `progress` as it happens.
pub async fn run(
    spec: MissionSpec,
    forager: Member,
    follower: Member,
    mut directives: watch::Receiver<Directive>,
    progress: watch::Sender<Option<MissionStatus>>,
) -> anyhow::Result<Summary> {
    let summary = Summary {
        mission: spec.name.clone(),
        state: RunState::Running,
        started: utc_now(),
        finished: None,
        forager: forager.name.clone(),
        follower: follower.name.clone(),
        rounds_planned: spec.rounds.len(),
        rounds: Vec::new(),
        dir: PathBuf::new(),
        report_errors: 0,
    };
    let mut report = ReportWriter::create(&spec.reports, summary)?;
    tracing::info!(mission = %spec.name, report = %report.dir().display(), "mission started");
    let video =
        match VideoClient::connect(follower.drone.addr().video_addr(), VideoOptions::default()) {
            Ok(video) => video,
            Err(e) => {
                tracing::error!("no video decoder for {}: {e}", follower.name);
                report.event(json!({ "event": "mission_failed", "why": e.to_string() }));
                report.finish(RunState::Failed);
                progress.send_replace(Some(MissionStatus {
                    summary: report.summary().clone(),
                    round: 0,
                    current: None,
                }));
                return Ok(report.summary().clone());
            }
        };
    let mut run = Run {
        spec,
        forager,
        follower,
        report,
        video,
        progress,
        forager_home: [0.0; 2],
        follower_home: [0.0; 2],
        links: [None; 2],
    };
    run.publish(0, None);
    let mut state = RunState::Complete;
    for (i, round) in run.spec.rounds.clone().iter().enumerate() {
        let directive = *directives.borrow_and_update();
        if directive != Directive::Fly {
            state = ended_by(directive);
            break;
        }
        let outcome = run.round(i + 1, round, &mut directives).await;
        run.report.finish_round(outcome.report.clone());
        run.publish(i + 1, None);
        if let Some(end) = outcome.ended {
            state = end;
            break;
        }
    }
    run.report.finish(state);
    run.report
        .event(json!({ "event": "mission_end", "state": state }));
    run.publish(run.report.summary().rounds.len(), None);
    tracing::info!(mission = %run.spec.name, ?state, correct = run.report.summary().correct(), "mission ended");
    Ok(run.report.summary().clone())
}

fn ended_by(directive: Directive) -> RunState {
    match directive {
        Directive::Fly => RunState::Complete,
        Directive::Land => RunState::Landed,
        Directive::Shutdown => RunState::Interrupted,
        Directive::Emergency => RunState::Emergency,
    }
}

struct Run {
    spec: MissionSpec,
    forager: Member,
    follower: Member,
    report: ReportWriter,
    video: VideoClient,
    progress: watch::Sender<Option<MissionStatus>>,
    /// Each drone's take-off point in the frame of its first: a round starts where
    /// the last one landed, so the next plan is shifted back by the sum.
    forager_home: [f64; 2],
    follower_home: [f64; 2],
    /// The forager's and the follower's link as last noted.
    links: [Option<LinkState>; 2],
}

struct RoundOutcome {
    report: RoundReport,
    /// Set when the mission must stop after this round.
    ended: Option<RunState>,
}

/// One round's sans-IO machines and the follower's recogniser.
struct Crew {
    forager: Forager,
    follower: Follower,
    sight: Sight,
    /// The recogniser's last verdict while the follower watched.
    verdict: Option<Outcome>,
}

impl Crew {
    fn landed(&self) -> bool {
        *self.forager.phase() == Phase::Landed && *self.follower.phase() == FollowerPhase::Landed
    }
}

/// What the operator's directives (and the round's time limit) did so far.
#[derive(Debug, Default)]
struct Operator {
    /// When a landing was ordered, round time.
    landing_since: Option<f64>,
    /// The motors were cut: the machines get no more ticks.
    stopped: bool,
    ended: Option<RunState>,
}

impl Operator {
    /// Acts on `directive` once: the commands it makes each machine send now.
    fn obey(
        &mut self,
        directive: Directive,
        t: f64,
        crew: &mut Crew,
        report: &mut ReportWriter,
    ) -> (Vec<Command>, Vec<Command>) {
        match directive {
            Directive::Emergency if !self.stopped => {
                self.stopped = true;
                self.ended = Some(RunState::Emergency);
                report.event(json!({ "event": "emergency" }));
                (
                    crew.forager.emergency_stop(t),
                    crew.follower.emergency_stop(t),
                )
            }
            Directive::Land | Directive::Shutdown if self.landing_since.is_none() => {
                self.landing_since = Some(t);
                self.ended = Some(ended_by(directive));
                report.event(
                    json!({ "event": "land_all", "why": format!("{directive:?}").to_lowercase() }),
                );
                (crew.forager.land_now(t), crew.follower.land_now(t))
            }
            _ if t > ROUND_LIMIT && self.landing_since.is_none() => {
                self.landing_since = Some(t);
                report.event(json!({ "event": "round_timeout" }));
                (crew.forager.land_now(t), crew.follower.land_now(t))
            }
            _ => (Vec::new(), Vec::new()),
        }
    }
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

/// Once the recogniser's thread has finished: the round's debug images, and its
/// last verdict while the follower watched (`verdict.json`: the features, the
/// reason, every candidate path weighed), so a wrong reading can be looked into.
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
    fn publish(&self, round: usize, current: Option<RoundReport>) {
        self.progress.send_replace(Some(MissionStatus {
            summary: self.report.summary().clone(),
            round,
            current,
        }));
    }

    /// One round: checks, fresh machines, the flight, and its report.
    async fn round(
        &mut self,
        index: usize,
        round: &RoundConfig,
        directives: &mut watch::Receiver<Directive>,
    ) -> RoundOutcome {
        let dir = match self.report.round_dir(index, round.pattern) {
            Ok(dir) => dir,
            Err(e) => {
                tracing::error!("round {index}: no folder for its report: {e}");
                self.report
                    .dir()
                    .join(format!("round-{index}-{}", round.pattern))
            }
        };
        let mut live = RoundReport::new(index, round.pattern, &round.message, dir.clone());
        self.report.event(json!({
            "event": "round_start", "round": index, "pattern": round.pattern, "message": round.message,
        }));
        let mut crew = match self.prepare(round).await {
            Ok(crew) => crew,
            Err(why) => {
                tracing::error!("round {index} cannot start: {why}");
                self.report
                    .event(json!({ "event": "round_failed", "why": why }));
                live.forager_phase = "Landed".into();
                live.follower_phase = "Landed".into();
                return RoundOutcome {
                    report: live,
                    ended: Some(RunState::Failed),
                };
            }
        };
        let not_recording = self.start_recording(index, &dir).await;
        let start = self.report.t();
        let mut ended = self
            .fly(index, &mut crew, &mut live, directives, start)
            .await;
        // The machines believe what they commanded; say so where no navdata
        // backs it (status shows the link lost, the report must not say Landed).
        for (member, phase) in [
            (&self.forager, &mut live.forager_phase),
            (&self.follower, &mut live.follower_phase),
        ] {
            if member.drone.telemetry().borrow().link != LinkState::Up {
                *phase = format!("unknown (link lost; commanded {phase})");
                tracing::error!(drone = %member.name, "round {index} ends with its link lost: {phase}");
                self.report.event(
                    json!({ "event": "unconfirmed", "drone": member.name, "phase": *phase }),
                );
            }
        }
        let recorded = self.stop_recording(index).await;
        let Crew {
            forager,
            follower,
            sight,
            verdict,
        } = crew;
        live.frames_skipped = Some(sight.dropped());
        keep_verdict(index, &dir, verdict.as_ref(), sight).await;
        match recorded {
            Ok((frames, mp4)) => {
                live.frames_recorded = Some(frames);
                live.recording = Some(mp4);
            }
            Err(why) => live.recording_error = Some(not_recording.unwrap_or(why)),
        }
        live.seconds = self.report.t() - start;
        live.forager_abort = abort_name(forager.aborted());
        live.follower_abort = abort_name(follower.aborted());
        // The next round takes off where this one landed.
        for (home, p) in [
            (&mut self.forager_home, forager.position()),
            (&mut self.follower_home, follower.position()),
        ] {
            home[0] += p[0];
            home[1] += p[1];
        }
        if ended.is_none()
            && [forager.aborted(), follower.aborted()]
                .iter()
                .any(|a| matches!(a, Some(Abort::Safety(_))))
        {
            ended = Some(RunState::Failed);
        }
        self.report.event(json!({
            "event": "round_end", "round": index, "sent": live.sent, "recognized": live.recognized,
            "message": live.message, "correct": live.correct,
        }));
        RoundOutcome {
            report: live,
            ended,
        }
    }

    /// Both drones ready, and the round's machines: the forager's plan shifted to
    /// where it now stands, the follower's stand-off likewise.
    async fn prepare(&self, round: &RoundConfig) -> Result<Crew, String> {
        for member in [&self.forager, &self.follower] {
            ready_to_fly(member)
                .await
                .map_err(|why| format!("{}: {why}", member.name))?;
        }
        let centre = [-self.forager_home[0], -self.forager_home[1]];
        let plan = self
            .spec
            .dance
            .plan(round.pattern, centre)
            .ok_or_else(|| format!("{} cannot be danced", round.pattern))?;
        let forager = Forager::new(ForagerConfig {
            safety: self.spec.safety,
            ..ForagerConfig::new(plan)
        })
        .map_err(|e| e.to_string())?;
        let vision = self.spec.vision;
        let follower = Follower::new(FollowerConfig {
            standoff: [
                -self.follower_home[0],
                -self.follower_home[1],
                self.spec.dance.follower_altitude,
            ],
            safety: self.spec.safety,
            vocabulary: self.spec.vocabulary.clone(),
            watch_timeout: vision.watch_timeout,
            min_confidence: vision.min_confidence,
            confirmations: vision.confirmations,
            // The paper's classifier names a shape for any silhouette; the robust
            // one says `none` until the path closes.
            min_watch: match vision.method {
                Method::Paper => self.spec.shortest_dance,
                Method::Robust => 0.0,
            },
            ..FollowerConfig::default()
        });
        let drone = self.follower.drone.clone();
        let sight = Sight::feeding(
            Recognizer::expecting(vision.method, vision.expect_at),
            self.video.subscribe(),
            move || camera_attitude(&drone),
        )
        .map_err(|e| format!("no thread for the recogniser: {e}"))?;
        Ok(Crew {
            forager,
            follower,
            sight,
            verdict: None,
        })
    }

    /// Ticks both machines every 10 ms until both have landed, feeding the follower's
    /// frames to the recogniser while it watches; returns how the mission must end,
    /// if the operator (or a timeout) ended it.
    async fn fly(
        &mut self,
        index: usize,
        crew: &mut Crew,
        live: &mut RoundReport,
        directives: &mut watch::Receiver<Directive>,
        start: f64,
    ) -> Option<RunState> {
        let interval = self.spec.vision.interval;
        let (mut last_f, mut last_w) = (0, 0);
        let mut next_outcome = 0.0;
        let mut operator = Operator::default();
        let mut tick = tokio::time::interval(TICK);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        while !crew.landed() {
            tick.tick().await;
            let t = self.report.t() - start;
            // The operator first: a landing or an emergency overrides the plan.
            let (mut out_f, mut out_w) =
                operator.obey(*directives.borrow_and_update(), t, crew, &mut self.report);
            if operator
                .landing_since
                .is_some_and(|since| t - since > LANDING_LIMIT)
            {
                tracing::error!("the drones did not report landing within {LANDING_LIMIT} s");
                return Some(operator.ended.unwrap_or(RunState::Failed));
            }
            // Told to land, and neither drone has said anything for a while: no
            // point waiting out the limit for news that cannot come (the
            // drivers keep repeating the landing should a link come back).
            if (operator.landing_since.is_some() || operator.stopped)
                && [&self.forager, &self.follower]
                    .iter()
                    .all(|m| silent_for(&m.drone) > SILENT_LANDING_LIMIT)
            {
                tracing::error!(
                    "neither drone has sent navdata for {SILENT_LANDING_LIMIT:?}: the round ends unconfirmed"
                );
                return Some(operator.ended.unwrap_or(RunState::Failed));
            }
            let nav_f = fresh(&self.forager.drone, &mut last_f);
            let nav_w = fresh(&self.follower.drone, &mut last_w);
            if !operator.stopped {
                out_f.extend(crew.forager.tick(t, nav_f.as_ref()));
                if *crew.forager.phase() == Phase::Landed && crew.forager.aborted().is_some() {
                    out_w.extend(crew.follower.stand_down(t));
                }
                crew.sight.watch(crew.follower.watching());
                if crew.follower.watching() && t >= next_outcome {
                    next_outcome = t + interval;
                    crew.sight.ask();
                }
                let outcome = crew
                    .follower
                    .watching()
                    .then(|| crew.sight.take())
                    .flatten();
                out_w.extend(crew.follower.tick(t, nav_w.as_ref(), outcome.as_ref()));
                if let Some(o) = outcome {
                    self.report.event(json!({
                        "event": "verdict", "pattern": o.pattern, "confidence": o.confidence,
                        "reason": o.reason, "frames": o.frames,
                    }));
                    // Taken only while watching: the last is what the follower
                    // concluded on (or gave up after).
                    crew.verdict = Some(o);
                }
            }
            apply(&self.forager.drone, out_f).await;
            apply(&self.follower.drone, out_w).await;
            self.note(
                live,
                index,
                &crew.forager,
                &crew.follower,
                nav_f.as_ref(),
                nav_w.as_ref(),
            );
        }
        operator.ended
    }

    /// Why the round is not recorded, if it is not.
    async fn start_recording(&self, index: usize, dir: &Path) -> Option<String> {
        let mp4 = dir.join("follower.mp4");
        let why = match tokio::time::timeout(RECORDING_LIMIT, self.video.start_recording(mp4)).await
        {
            Ok(Ok(())) => return None,
            Ok(Err(e)) => e.to_string(),
            Err(_) => "the video link is stuck".to_owned(),
        };
        tracing::warn!("round {index} is not recorded: {why}");
        Some(why)
    }

    /// Frames recorded and the MP4 if the recording finished, or why not.
    async fn stop_recording(&self, index: usize) -> Result<(u64, PathBuf), String> {
        let why = match tokio::time::timeout(RECORDING_LIMIT, self.video.stop_recording()).await {
            Ok(Ok(r)) => return Ok((r.frames, r.mp4)),
            Ok(Err(e)) => e.to_string(),
            Err(_) => "the recording did not finish; its raw stream is kept".to_owned(),
        };
        tracing::warn!("round {index}: no recording: {why}");
        Err(why)
    }

    /// Logs what changed this tick: telemetry rows, phase changes, the verdict.
    fn note(
        &mut self,
        live: &mut RoundReport,
        index: usize,
        forager: &Forager,
        follower: &Follower,
        nav_f: Option<&Navdata>,
        nav_w: Option<&Navdata>,
    ) {
        let phase_f = phase_name(forager.phase());
        let phase_w = format!("{:?}", follower.phase());
        if let Some(nav) = nav_f {
            self.report
                .telemetry(index, &self.forager.name, &phase_f, nav);
        }
        if let Some(nav) = nav_w {
            self.report
                .telemetry(index, &self.follower.name, &phase_w, nav);
        }
        let mut changed = false;
        if live.forager_phase != phase_f {
            self.report
                .event(json!({ "event": "phase", "drone": self.forager.name, "phase": phase_f }));
            live.forager_phase = phase_f;
            changed = true;
        }
        if live.follower_phase != phase_w {
            self.report
                .event(json!({ "event": "phase", "drone": self.follower.name, "phase": phase_w }));
            live.follower_phase = phase_w;
            changed = true;
        }
        // Every intervention and every link change, as it happens.
        for (member, abort, noted) in [
            (&self.forager, forager.aborted(), &mut live.forager_abort),
            (&self.follower, follower.aborted(), &mut live.follower_abort),
        ] {
            if let (None, Some(why)) = (noted.as_ref(), abort_name(abort)) {
                tracing::warn!(drone = %member.name, "round {index}: {why}");
                self.report
                    .event(json!({ "event": "abort", "drone": member.name, "why": why }));
                *noted = Some(why);
                changed = true;
            }
        }
        for (member, last) in [&self.forager, &self.follower]
            .into_iter()
            .zip(&mut self.links)
        {
            let link = member.drone.telemetry().borrow().link;
            if *last != Some(link) {
                if last.is_some() {
                    tracing::warn!(drone = %member.name, "link {}", link_name(link));
                }
                self.report.event(
                    json!({ "event": "link", "drone": member.name, "link": link_name(link) }),
                );
                *last = Some(link);
            }
        }
        if let (Some(r), None) = (follower.report(), live.recognized) {
            live.recognized = Some(r.pattern);
            live.confidence = Some(r.confidence);
            live.message = r.message.clone();
            live.correct = Some(r.pattern == live.sent);
            live.seconds_watched = Some(r.watched);
            self.report.event(json!({
                "event": "recognized", "pattern": r.pattern, "confidence": r.confidence, "message": r.message,
            }));
            changed = true;
        }
        if changed {
            self.publish(index, Some(live.clone()));
        }
    }
}
