//! One mission run: the I/O shell around the sans-IO forager and follower. Every
//! 10 ms both machines are ticked with the newest navdata and their commands go to
//! the driver; the follower's decoded video feeds the recogniser while it watches;
//! and every phase change, navdata packet, round and recording goes to the report
//! as it happens. No radio message passes between the drones: the daemon never
//! tells the follower what the forager flies.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ardrone::Drone;
use ardrone::proto::navdata::{DroneState, Navdata};
use ardrone::proto::session::LinkState;
use ardrone::video::{VideoClient, VideoOptions};
use mission::follower::{Follower, FollowerConfig, Recruitment};
use mission::forager::{Abort, Command, Forager, ForagerConfig, Phase};
use mission::plan::FlightPlan;
use mission::safety::SafetyPolicy;
use mission::vocabulary::Vocabulary;
use mission::waggle::Message;
use serde::Serialize;
use tokio::sync::watch;
use tokio_util::task::AbortOnDropHandle;
use vision::stabilise::Attitude;
use vision::{Outcome, Pattern, Recognizer};

use crate::config::{Config, DanceConfig, MissionConfig, RoundConfig, VisionConfig};
use crate::service::fleet::link_name;
use crate::service::live::Live;
use crate::service::report::{
    ReportWriter, RoundReport, RunState, Summary, WaggleReport, utc_now, write_atomically,
    write_debug_images,
};
use crate::service::sight::Sight;

use super::campaign::{Campaign, Next, RoundEnd};
pub use super::round::Directive;
use super::round::{Ending, LANDING_LIMIT, Round, SILENT_LANDING_LIMIT, Sensed};

/// What the runner puts in `events.jsonl` besides the round's own
/// ([`RoundEvent`](super::round::RoundEvent)); the report adds the time.
#[derive(Debug, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
enum RunEvent<'a> {
    MissionFailed {
        why: String,
    },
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
    /// Where the dashboard's live view is published.
    pub live: Live,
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
                .filter_map(|r| plan_for(&config.dance, r, [0.0; 2]))
                .map(|plan| plan.trajectory().duration())
                .fold(f64::INFINITY, f64::min),
            live: Live::default(),
        }
    }
}

/// The forager's plan for a round, centred on `centre` of its take-off frame.
fn plan_for(dance: &DanceConfig, round: &RoundConfig, centre: [f64; 2]) -> Option<FlightPlan> {
    match round.place() {
        Some(place) => Some(dance.waggle_plan(&place, centre)),
        None => dance.plan(round.pattern, centre),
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
    let started = Instant::now();
    let mut report = ReportWriter::create(&spec.reports, summary)?;
    report.publish_to(spec.live.clone());
    tracing::info!(mission = %spec.name, report = %report.dir().display(), "mission started");
    let video =
        match VideoClient::connect(follower.drone.addr().video_addr(), VideoOptions::default()) {
            Ok(video) => video,
            Err(e) => {
                tracing::error!("no video decoder for {}: {e}", follower.name);
                let t = started.elapsed().as_secs_f64();
                report.event(t, &RunEvent::MissionFailed { why: e.to_string() });
                report.finish(RunState::Failed);
                progress.send_replace(Some(MissionStatus {
                    summary: report.summary().clone(),
                    round: 0,
                    current: None,
                }));
                return Ok(report.summary().clone());
            }
        };
    let campaign = Campaign::new(spec.rounds.len(), spec.dance.standoff);
    // The follower's eye on the dashboard, for as long as the mission runs.
    let _eye = AbortOnDropHandle::new(tokio::spawn({
        let (live, frames) = (spec.live.clone(), video.subscribe());
        async move { live.show(frames).await }
    }));
    let mut run = Run {
        spec,
        forager,
        follower,
        report,
        started,
        video,
        progress,
        campaign,
        links: [None; 2],
    };
    run.publish(0, None);
    let state = loop {
        let index = match run.campaign.next(*directives.borrow_and_update()) {
            Next::Round(index) => index,
            Next::End(state) => break state,
        };
        let round = run.spec.rounds[index].clone();
        let report = run.round(index + 1, &round, &mut directives).await;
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
    forager: Member,
    follower: Member,
    report: ReportWriter,
    /// The run's clock: the report's times and the rounds' are seconds since.
    started: Instant,
    video: VideoClient,
    progress: watch::Sender<Option<MissionStatus>>,
    /// Which round is next, when the mission ends, where the drones stand.
    campaign: Campaign,
    /// The forager's and the follower's link as last noted.
    links: [Option<LinkState>; 2],
}

/// One round's sans-IO machine and the follower's recogniser.
struct Crew {
    round: Round,
    sight: Sight,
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

    /// One round: checks, fresh machines, the flight, and its report.
    async fn round(
        &mut self,
        index: usize,
        round: &RoundConfig,
        directives: &mut watch::Receiver<Directive>,
    ) -> RoundReport {
        let dir = match self.report.round_dir(index, round.pattern) {
            Ok(dir) => dir,
            Err(e) => {
                tracing::error!("round {index}: no folder for its report: {e}");
                self.report
                    .dir()
                    .join(format!("round-{index}-{}", round.pattern))
            }
        };
        let mut live = RoundReport::new(index, round.pattern, &round.message(), dir.clone());
        live.waggle = round.place().as_ref().map(WaggleReport::sent);
        self.report.event(
            self.t(),
            &RunEvent::RoundStart {
                round: index,
                pattern: round.pattern,
                message: &round.message(),
            },
        );
        let mut crew = match self.prepare(round).await {
            Ok(crew) => crew,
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
        let not_recording = self.start_recording(index, &dir).await;
        let start = self.t();
        let ended = self
            .fly(index, &mut crew, &mut live, directives, start)
            .await;
        // The machines believe what they commanded; say so where no navdata
        // backs it (status shows the link lost, the report must not say Landed).
        for (member, phase) in [
            (&self.forager, &mut live.forager_phase),
            (&self.follower, &mut live.follower_phase),
        ] {
            // Silent for a second, not a momentary flap of the link state.
            if silent_for(&member.drone) > Duration::from_secs(1) {
                *phase = format!("unknown (link lost; commanded {phase})");
                tracing::error!(drone = %member.name, "round {index} ends with its link lost: {phase}");
                self.report.event(
                    self.t(),
                    &RunEvent::Unconfirmed {
                        drone: &member.name,
                        phase,
                    },
                );
            }
        }
        let recorded = self.stop_recording(index).await;
        let Crew { round, sight } = crew;
        let (forager, follower, verdict) = round.into_parts();
        live.frames_skipped = Some(sight.dropped());
        keep_verdict(index, &dir, verdict.as_ref(), sight).await;
        match recorded {
            Ok((frames, mp4)) => {
                live.frames_recorded = Some(frames);
                live.recording = Some(mp4);
            }
            Err(why) => live.recording_error = Some(not_recording.unwrap_or(why)),
        }
        live.seconds = self.t() - start;
        live.forager_abort = abort_name(forager.aborted());
        live.follower_abort = abort_name(follower.aborted());
        if let Some(w) = live
            .waggle
            .as_mut()
            .filter(|w| w.decoded_bearing_deg.is_some())
        {
            let sent = Message {
                bearing_deg: w.true_bearing_deg,
                distance_m: w.true_distance_m,
            };
            let place = sent.target(self.campaign.dance_from_follower(), 0.0);
            let at = follower.position();
            w.arrival_error_m = Some((at[0] - place[0]).hypot(at[1] - place[1]));
        }
        self.campaign.round_over(RoundEnd {
            landed_at: [forager.position(), follower.position()].map(|p| [p[0], p[1]]),
            aborts: [forager.aborted(), follower.aborted()],
            ended,
        });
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

    /// Both drones ready, and the round's machines: the forager's plan shifted to
    /// where it now stands, the follower's stand-off likewise.
    async fn prepare(&self, round: &RoundConfig) -> Result<Crew, String> {
        for member in [&self.forager, &self.follower] {
            ready_to_fly(member)
                .await
                .map_err(|why| format!("{}: {why}", member.name))?;
        }
        let centre = self.campaign.forager_centre();
        let plan = plan_for(&self.spec.dance, round, centre)
            .ok_or_else(|| format!("{} cannot be danced", round.pattern))?;
        let forager = Forager::new(ForagerConfig {
            safety: self.spec.safety,
            ..ForagerConfig::new(plan)
        })
        .map_err(|e| e.to_string())?;
        let vision = self.spec.vision;
        let follower = Follower::new(FollowerConfig {
            standoff: {
                let [x, y] = self.campaign.follower_spot();
                [x, y, self.spec.dance.follower_altitude]
            },
            safety: self.spec.safety,
            vocabulary: self.spec.vocabulary.clone(),
            watch_timeout: vision.watch_timeout,
            min_confidence: vision.min_confidence,
            confirmations: vision.confirmations,
            // No dance of the mission can have been seen whole before the
            // shortest one could end. The paper's classifier names a shape for
            // any silhouette; the robust one closed a loop out of the forager's
            // wobbly approach 6 s into a watch (CI, under load), before its
            // dance began.
            min_watch: self.spec.shortest_dance,
            // Told a place, it flies there: the dance is `standoff` ahead of
            // where it first took off.
            recruitment: round.place().map(|_| Recruitment {
                dance_at: self.campaign.dance_from_follower(),
                ..Recruitment::ahead(self.spec.dance.standoff)
            }),
            ..FollowerConfig::default()
        });
        let drone = self.follower.drone.clone();
        let recognizer = Recognizer::expecting(vision.method, vision.expect_at);
        let waggles = self
            .spec
            .rounds
            .iter()
            .any(|r| r.pattern == Pattern::Waggle);
        let sight = Sight::feeding(
            if waggles {
                recognizer
            } else {
                recognizer.without_waggles()
            },
            self.video.subscribe(),
            move || camera_attitude(&drone),
            self.spec.live.clone(),
        )
        .map_err(|e| format!("no thread for the recogniser: {e}"))?;
        Ok(Crew {
            round: Round::new(forager, follower, vision.interval),
            sight,
        })
    }

    /// Steps the round every 10 ms until both drones have landed, feeding the
    /// follower's verdicts in and carrying out what each step says; returns how
    /// the mission must end, if the operator (or a limit) ended it.
    async fn fly(
        &mut self,
        index: usize,
        crew: &mut Crew,
        live: &mut RoundReport,
        directives: &mut watch::Receiver<Directive>,
        start: f64,
    ) -> Option<RunState> {
        let (mut last_f, mut last_w) = (0, 0);
        let mut watching = false;
        let mut tick = tokio::time::interval(TICK);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let nav_f = fresh(&self.forager.drone, &mut last_f);
            let nav_w = fresh(&self.follower.drone, &mut last_w);
            let now = self.t();
            let step = crew.round.step(Sensed {
                t: now - start,
                directive: *directives.borrow_and_update(),
                forager: nav_f.as_ref(),
                follower: nav_w.as_ref(),
                silence: [&self.forager, &self.follower]
                    .map(|m| silent_for(&m.drone).as_secs_f64()),
                verdict: watching.then(|| crew.sight.take()).flatten(),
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
                        "neither drone has sent navdata for {SILENT_LANDING_LIMIT} s: the round ends unconfirmed"
                    );
                    return Some(state);
                }
                _ => {}
            }
            watching = step.watch;
            crew.sight.watch(step.watch);
            if step.ask {
                crew.sight.ask();
            }
            apply(&self.forager.drone, step.forager).await;
            apply(&self.follower.drone, step.follower).await;
            self.spec.live.set_estimated(vec![
                (
                    self.forager.name.clone(),
                    self.campaign
                        .forager_on_map(crew.round.forager().position()),
                ),
                (
                    self.follower.name.clone(),
                    self.campaign
                        .follower_on_map(crew.round.follower().position()),
                ),
            ]);
            self.note(
                now,
                live,
                index,
                crew.round.forager(),
                crew.round.follower(),
                [nav_f.as_ref(), nav_w.as_ref()],
            );
            if let Some(Ending::Landed(state)) = step.end {
                return state;
            }
        }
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

    /// Logs what changed this tick (at `t`, the run's seconds): telemetry rows,
    /// phase changes, the verdict.
    fn note(
        &mut self,
        t: f64,
        live: &mut RoundReport,
        index: usize,
        forager: &Forager,
        follower: &Follower,
        [nav_f, nav_w]: [Option<&Navdata>; 2],
    ) {
        let phase_f = phase_name(forager.phase());
        let phase_w = format!("{:?}", follower.phase());
        if let Some(nav) = nav_f {
            self.report
                .telemetry(t, index, &self.forager.name, &phase_f, nav);
        }
        if let Some(nav) = nav_w {
            self.report
                .telemetry(t, index, &self.follower.name, &phase_w, nav);
        }
        let mut changed = false;
        if live.forager_phase != phase_f {
            self.report.event(
                t,
                &RunEvent::Phase {
                    drone: &self.forager.name,
                    phase: &phase_f,
                },
            );
            live.forager_phase = phase_f;
            changed = true;
        }
        if live.follower_phase != phase_w {
            self.report.event(
                t,
                &RunEvent::Phase {
                    drone: &self.follower.name,
                    phase: &phase_w,
                },
            );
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
                self.report.event(
                    t,
                    &RunEvent::Abort {
                        drone: &member.name,
                        why: &why,
                    },
                );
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
                    t,
                    &RunEvent::Link {
                        drone: &member.name,
                        link: link_name(link),
                    },
                );
                *last = Some(link);
            }
        }
        if let (Some(r), None) = (follower.report(), live.recognized) {
            live.recognized = Some(r.pattern);
            live.confidence = Some(r.confidence);
            live.message = r.message.clone();
            live.correct = Some(r.pattern == live.sent);
            if let (Some(w), Some(d)) = (live.waggle.as_mut(), r.waggle.as_ref()) {
                w.decoded_bearing_deg = Some(d.message.bearing_deg);
                w.decoded_distance_m = Some(d.message.distance_m);
                w.runs_seen = Some(d.runs_seen);
            }
            live.seconds_watched = Some(r.watched);
            self.report.event(
                t,
                &RunEvent::Recognized {
                    pattern: r.pattern,
                    confidence: r.confidence,
                    message: r.message.as_deref(),
                },
            );
            changed = true;
        }
        if changed {
            self.publish(index, Some(live.clone()));
        }
    }
}
