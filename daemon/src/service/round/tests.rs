//! Every way a round ends, in virtual time: hand-made navdata, no sockets.

use super::*;
use ardrone::proto::navdata::{ControlState, Demo, DroneState, MajorState, Options};
use mission::follower::FollowerConfig;
use mission::forager::{Abort, ForagerConfig};
use mission::safety::Reason;
use vision::Method;

/// A packet saying the drone is in `major` at `altitude` metres, its battery
/// at `battery` %.
fn nav(sequence: u32, major: MajorState, altitude: f64, battery: u32) -> Navdata {
    let mut state = DroneState::NAVDATA_DEMO;
    if !matches!(
        major,
        MajorState::Landed | MajorState::Default | MajorState::Init
    ) {
        state |= DroneState::FLY;
    }
    let mut options = Options::default();
    options.demo = Some(Demo {
        ctrl_state: ControlState { major, minor: 0 }.raw(),
        vbat_flying_percentage: battery,
        altitude: (altitude * 1000.0) as i32,
        ..Demo::default()
    });
    Navdata {
        state,
        sequence,
        vision_defined: 0,
        options,
    }
}

/// A round of the circle, with the default dance and the follower on its spot
/// (its take-off point, 1.6 m up).
fn round() -> Round {
    let plan = crate::config::DanceConfig::default()
        .plan(Pattern::Circle, [0.0, 0.0])
        .unwrap();
    let forager = Forager::new(ForagerConfig::new(plan)).unwrap();
    Round::new(
        vec![forager],
        vec![Follower::new(FollowerConfig::default())],
        0.5,
    )
}

/// The pair round's two machines.
impl Round {
    fn forager(&self) -> &Forager {
        &self.foragers[0]
    }

    fn follower(&self) -> &Follower {
        &self.watchers[0].follower
    }
}

/// Both drones as `state` says, every step: 10 ms steps, navdata every 70 ms
/// (15 Hz), links never silent.
struct Flight {
    round: Round,
    t: f64,
    sequence: u32,
    /// The forager's and the follower's battery, %.
    battery: [u32; 2],
    /// The drones whose navdata says their motors are cut.
    cut: [bool; 2],
}

impl Flight {
    fn new() -> Self {
        Self {
            round: round(),
            t: 0.0,
            sequence: 0,
            battery: [90; 2],
            cut: [false; 2],
        }
    }

    /// One 10 ms step with the drones in `forager` / `follower` (and how long
    /// each has been silent), the operator saying `directive`.
    fn step_with(
        &mut self,
        directive: Directive,
        states: [(MajorState, f64); 2],
        silence: [f64; 2],
        verdict: Option<Outcome>,
    ) -> Step {
        self.t += 0.01;
        let fresh = silence == [0.0; 2] && ((self.t * 100.0).round() as u64).is_multiple_of(7);
        let packets = fresh.then(|| {
            self.sequence += 1;
            let mut drone = 0;
            states.map(|(major, altitude)| {
                let mut packet = nav(self.sequence, major, altitude, self.battery[drone]);
                if self.cut[drone] {
                    packet.state |= DroneState::EMERGENCY;
                }
                drone += 1;
                packet
            })
        });
        self.round.step(Sensed {
            t: self.t,
            directive,
            foragers: vec![packets.as_ref().map(|p| &p[0])],
            followers: vec![packets.as_ref().map(|p| &p[1])],
            silence: silence.to_vec(),
            verdicts: vec![verdict],
        })
    }

    fn step(&mut self, directive: Directive, states: [(MajorState, f64); 2]) -> Step {
        self.step_with(directive, states, [0.0; 2], None)
    }

    /// Steps for `seconds`, collecting every step.
    fn run(
        &mut self,
        seconds: f64,
        directive: Directive,
        states: [(MajorState, f64); 2],
    ) -> Vec<Step> {
        let end = self.t + seconds;
        let mut steps = Vec::new();
        while self.t < end {
            steps.push(self.step(directive, states));
        }
        steps
    }

    /// Flies both up: the forager positioning, the follower watching.
    fn airborne(&mut self) {
        self.run(0.5, Directive::Fly, [(MajorState::Landed, 0.0); 2]);
        let steps = self.run(
            3.0,
            Directive::Fly,
            [(MajorState::Hovering, 1.7), (MajorState::Hovering, 1.6)],
        );
        assert!(steps.iter().all(|s| s.end.is_none()));
        assert_eq!(*self.round.follower().phase(), FollowerPhase::Watching);
        assert_eq!(*self.round.forager().phase(), Phase::Positioning);
    }
}

const DOWN: [(MajorState, f64); 2] = [(MajorState::Landed, 0.0); 2];
const UP: [(MajorState, f64); 2] = [(MajorState::Hovering, 1.7), (MajorState::Hovering, 1.6)];

fn commands(steps: &[Step]) -> (Vec<Command>, Vec<Command>) {
    let mut both = (Vec::new(), Vec::new());
    for s in steps {
        both.0.extend(s.foragers[0].iter().copied());
        both.1.extend(s.followers[0].iter().copied());
    }
    both
}

fn events(steps: &[Step]) -> Vec<RoundEvent> {
    steps.iter().flat_map(|s| s.events.clone()).collect()
}

#[test]
fn both_take_off_and_the_follower_watches() {
    let mut flight = Flight::new();
    let first = flight.step(Directive::Fly, DOWN);
    assert_eq!(first.foragers[0], vec![Command::Takeoff]);
    assert_eq!(first.followers[0], vec![Command::Takeoff]);
    flight.airborne();
}

#[test]
fn an_emergency_cuts_both_at_once_and_ends_the_round() {
    let mut flight = Flight::new();
    flight.airborne();
    let cut = flight.step(Directive::Emergency, UP);
    assert_eq!(cut.foragers[0], vec![Command::Emergency]);
    assert_eq!(cut.followers[0], vec![Command::Emergency]);
    assert_eq!(cut.events, vec![RoundEvent::Emergency]);
    assert_eq!(cut.end, Some(Ending::Landed(Some(RunState::Emergency))));
    assert!(!cut.watch[0], "the recogniser stops");
}

#[test]
fn the_operators_landing_ends_when_both_report_it() {
    let mut flight = Flight::new();
    flight.airborne();
    let ordered = flight.step(Directive::Land, UP);
    assert_eq!(ordered.foragers[0], vec![Command::Land]);
    assert_eq!(ordered.followers[0], vec![Command::Land]);
    assert_eq!(ordered.events, vec![RoundEvent::LandAll { why: "land" }]);
    // Told once, not every step.
    let landing = flight.run(1.0, Directive::Land, [(MajorState::Landing, 0.8); 2]);
    assert_eq!(commands(&landing), (vec![], vec![]));
    assert!(landing.iter().all(|s| s.end.is_none()));
    let down = flight.run(2.0, Directive::Land, DOWN);
    assert_eq!(
        down.last().unwrap().end,
        Some(Ending::Landed(Some(RunState::Landed)))
    );
}

#[test]
fn a_shutdown_lands_both_and_says_so() {
    let mut flight = Flight::new();
    flight.airborne();
    let ordered = flight.step(Directive::Shutdown, UP);
    assert_eq!(
        ordered.events,
        vec![RoundEvent::LandAll { why: "shutdown" }]
    );
    let down = flight.run(2.0, Directive::Shutdown, DOWN);
    assert_eq!(
        down.last().unwrap().end,
        Some(Ending::Landed(Some(RunState::Interrupted)))
    );
}

#[test]
fn a_landing_no_drone_reports_ends_at_the_landing_limit() {
    let mut flight = Flight::new();
    flight.airborne();
    let since = flight.t + 0.01;
    let steps = flight.run(LANDING_LIMIT + 1.0, Directive::Land, UP);
    let (at, end) = steps
        .iter()
        .enumerate()
        .find_map(|(i, s)| s.end.map(|e| (i, e)))
        .unwrap();
    assert_eq!(end, Ending::LandingLimit(RunState::Landed));
    let t_end = since + at as f64 * 0.01;
    assert!(
        (t_end - since - LANDING_LIMIT).abs() < 0.05,
        "ended {} s after the order",
        t_end - since
    );
}

#[test]
fn silent_drones_end_a_landing_after_five_seconds_not_thirty() {
    let mut flight = Flight::new();
    flight.airborne();
    flight.step(Directive::Land, UP);
    // One drone still talking: keep waiting.
    let one = flight.step_with(Directive::Land, UP, [SILENT_LANDING_LIMIT + 1.0, 0.5], None);
    assert_eq!(one.end, None);
    let both = flight.step_with(Directive::Land, UP, [SILENT_LANDING_LIMIT + 1.0; 2], None);
    assert_eq!(both.end, Some(Ending::Silent(RunState::Landed)));
    // Silence alone, with no landing ordered, is the safety policy's business.
    let mut flying = Flight::new();
    flying.airborne();
    let quiet = flying.step_with(Directive::Fly, UP, [SILENT_LANDING_LIMIT + 1.0; 2], None);
    assert_eq!(quiet.end, None);
}

#[test]
fn the_round_limit_lands_both_once() {
    let mut flight = Flight::new();
    flight.airborne();
    flight.t = ROUND_LIMIT - 0.005;
    let steps = flight.run(0.5, Directive::Fly, UP);
    assert_eq!(events(&steps), vec![RoundEvent::RoundTimeout]);
    assert_eq!(commands(&steps), (vec![Command::Land], vec![Command::Land]));
}

#[test]
fn verdicts_are_asked_each_interval_while_watching_and_the_last_is_kept() {
    let mut flight = Flight::new();
    flight.run(0.5, Directive::Fly, DOWN);
    let before = flight.run(0.2, Directive::Fly, UP);
    assert!(before.iter().all(|s| !s.ask[0]), "not while settling");
    flight.airborne();
    let watching = flight.run(2.0, Directive::Fly, UP);
    assert!(watching.iter().all(|s| s.watch[0]));
    let asked = watching.iter().filter(|s| s.ask[0]).count();
    assert!((4..=5).contains(&asked), "{asked} asks in 2 s at 0.5 s");
    let seen = |pattern, confidence| Outcome {
        pattern,
        confidence,
        ..Outcome::nothing(Method::Robust)
    };
    let step = flight.step_with(Directive::Fly, UP, [0.0; 2], Some(seen(Pattern::None, 0.8)));
    assert!(matches!(
        step.events.as_slice(),
        [RoundEvent::Verdict {
            pattern: Pattern::None,
            ..
        }]
    ));
    assert_eq!(flight.round.verdict(0).unwrap().confidence, 0.8);
    // Two confident circles in a row: the follower concludes and lands.
    for _ in 0..2 {
        flight.step_with(
            Directive::Fly,
            UP,
            [0.0; 2],
            Some(seen(Pattern::Circle, 0.9)),
        );
    }
    let report = flight.round.follower().report().unwrap();
    assert_eq!(report.pattern, Pattern::Circle);
    assert_eq!(*flight.round.follower().phase(), FollowerPhase::Landing);
    let later = flight.step_with(Directive::Fly, UP, [0.0; 2], Some(seen(Pattern::None, 0.9)));
    assert!(later.events.is_empty(), "no longer watching: ignored");
    assert!(!later.watch[0]);
}

#[test]
fn a_forager_that_gives_up_stands_the_follower_down() {
    let mut flight = Flight::new();
    flight.airborne();
    // Its estimate never reaches the circle's start (no velocity in this
    // navdata): the positioning times out, and it lands.
    let steps = flight.run(30.0, Directive::Fly, UP);
    let (forager, _) = commands(&steps);
    assert!(forager.contains(&Command::Land));
    let down = flight.run(
        2.0,
        Directive::Fly,
        [(MajorState::Landed, 0.0), (MajorState::Hovering, 1.6)],
    );
    assert_eq!(*flight.round.forager().phase(), Phase::Landed);
    let (_, follower) = commands(&down);
    assert!(follower.contains(&Command::Land), "{follower:?}");
    let end = flight.run(2.0, Directive::Fly, DOWN);
    assert_eq!(end.last().unwrap().end, Some(Ending::Landed(None)));
}

#[test]
fn a_low_battery_lands_the_follower_and_the_forager_dances_on() {
    let mut flight = Flight::new();
    flight.airborne();
    flight.battery[1] = 5;
    let steps = flight.run(1.0, Directive::Fly, UP);
    let (forager, follower) = commands(&steps);
    assert!(follower.contains(&Command::Land), "{follower:?}");
    assert!(!forager.contains(&Command::Land), "{forager:?}");
    assert_eq!(
        flight.round.follower().aborted(),
        Some(Abort::Safety(Reason::Battery))
    );
    let on = flight.run(
        2.0,
        Directive::Fly,
        [(MajorState::Hovering, 1.7), (MajorState::Landed, 0.0)],
    );
    assert!(
        on.iter().all(|s| s.end.is_none()),
        "the forager still flies"
    );
    assert_eq!(flight.round.forager().aborted(), None);
}

#[test]
fn a_drone_that_cuts_its_own_motors_ends_its_part_and_stands_the_other_down() {
    let mut flight = Flight::new();
    flight.airborne();
    flight.cut[0] = true;
    let steps = flight.run(
        1.0,
        Directive::Fly,
        [(MajorState::Landed, 0.0), (MajorState::Hovering, 1.6)],
    );
    assert_eq!(
        flight.round.forager().aborted(),
        Some(Abort::DroneEmergency)
    );
    assert_eq!(*flight.round.forager().phase(), Phase::Landed);
    let (forager, follower) = commands(&steps);
    assert!(forager.is_empty(), "nothing to command: {forager:?}");
    assert!(follower.contains(&Command::Land), "{follower:?}");
    let end = flight.run(1.0, Directive::Fly, DOWN);
    assert_eq!(end.last().unwrap().end, Some(Ending::Landed(None)));
}

#[test]
fn events_are_written_as_before() {
    let line = |e: &RoundEvent| serde_json::to_string(e).unwrap();
    assert_eq!(
        line(&RoundEvent::LandAll { why: "shutdown" }),
        r#"{"event":"land_all","why":"shutdown"}"#
    );
    assert_eq!(
        line(&RoundEvent::RoundTimeout),
        r#"{"event":"round_timeout"}"#
    );
    let verdict = RoundEvent::Verdict {
        follower: 0,
        pattern: Pattern::Circle,
        confidence: 0.5,
        reason: None,
        frames: 3,
    };
    assert_eq!(
        line(&verdict),
        r#"{"event":"verdict","follower":0,"pattern":"circle","confidence":0.5,"reason":null,"frames":3}"#
    );
}

/// A round of any crew, every drone as `states` says: 10 ms steps, navdata
/// every 70 ms, links never silent.
struct Swarm {
    round: Round,
    t: f64,
    sequence: u32,
    /// The drones (foragers, then followers) whose navdata says they cut
    /// their motors.
    cut: Vec<bool>,
}

impl Swarm {
    fn new(foragers: usize, followers: usize) -> Self {
        let plan = crate::config::DanceConfig::default()
            .plan(Pattern::Circle, [0.0, 0.0])
            .unwrap();
        let foragers = (0..foragers)
            .map(|_| Forager::new(ForagerConfig::new(plan.clone())).unwrap())
            .collect();
        let followers = (0..followers)
            .map(|_| Follower::new(FollowerConfig::default()))
            .collect();
        let round = Round::new(foragers, followers, 0.5);
        let drones = round.foragers.len() + round.watchers.len();
        Self {
            round,
            t: 0.0,
            sequence: 0,
            cut: vec![false; drones],
        }
    }

    fn step(&mut self, states: &[(MajorState, f64)], verdicts: Vec<Option<Outcome>>) -> Step {
        self.t += 0.01;
        let fresh = ((self.t * 100.0).round() as u64).is_multiple_of(7);
        self.sequence += 1;
        let packets: Vec<Navdata> = states
            .iter()
            .zip(&self.cut)
            .map(|(&(major, altitude), &cut)| {
                let mut packet = nav(self.sequence, major, altitude, 90);
                if cut {
                    packet.state |= DroneState::EMERGENCY;
                }
                packet
            })
            .collect();
        let n = self.round.foragers.len();
        let sensed = |i: usize| fresh.then(|| &packets[i]);
        self.round.step(Sensed {
            t: self.t,
            directive: Directive::Fly,
            foragers: (0..n).map(sensed).collect(),
            followers: (n..packets.len()).map(sensed).collect(),
            silence: vec![0.0; packets.len()],
            verdicts,
        })
    }

    fn run(&mut self, seconds: f64, states: &[(MajorState, f64)]) -> Vec<Step> {
        let end = self.t + seconds;
        let mut steps = Vec::new();
        while self.t < end {
            steps.push(self.step(states, Vec::new()));
        }
        steps
    }

    fn phases(&self) -> Vec<FollowerPhase> {
        self.round.followers().map(|f| f.phase().clone()).collect()
    }
}

fn seen(pattern: Pattern, confidence: f64) -> Option<Outcome> {
    Some(Outcome {
        pattern,
        confidence,
        ..Outcome::nothing(Method::Robust)
    })
}

const HOVERING: (MajorState, f64) = (MajorState::Hovering, 1.6);
const LANDED: (MajorState, f64) = (MajorState::Landed, 0.0);

#[test]
fn several_followers_each_decide_on_their_own_video() {
    let mut swarm = Swarm::new(1, 3);
    swarm.run(0.5, &[LANDED; 4]);
    let steps = swarm.run(3.0, &[HOVERING; 4]);
    assert!(
        steps
            .iter()
            .all(|s| s.followers.len() == 3 && s.end.is_none())
    );
    assert!(swarm.phases().iter().all(|p| *p == FollowerPhase::Watching));
    let watching = swarm.run(2.0, &[HOVERING; 4]);
    assert!(watching.iter().all(|s| s.watch == [true; 3]));
    // Each follower is asked for its own verdicts.
    let asked: Vec<usize> = (0..3)
        .map(|k| watching.iter().filter(|s| s.ask[k]).count())
        .collect();
    assert!(asked.iter().all(|n| (4..=5).contains(n)), "{asked:?}");

    // The second follower sees two confident circles; the others see nothing
    // yet, and watch on.
    let (mut events, mut told) = (Vec::new(), Vec::new());
    for _ in 0..2 {
        let step = swarm.step(&[HOVERING; 4], vec![None, seen(Pattern::Circle, 0.9), None]);
        events.extend(step.events);
        told.push(step.followers);
    }
    // Only the one that concluded is told to land.
    assert_eq!(told[1][1], [Command::Land]);
    assert!(
        told.iter()
            .all(|t| !t[0].contains(&Command::Land) && !t[2].contains(&Command::Land))
    );
    assert!(
        events
            .iter()
            .all(|e| matches!(e, RoundEvent::Verdict { follower: 1, .. })),
        "{events:?}"
    );
    assert_eq!(
        swarm.phases(),
        [
            FollowerPhase::Watching,
            FollowerPhase::Landing,
            FollowerPhase::Watching
        ]
    );
    let step = swarm.step(&[HOVERING; 4], Vec::new());
    assert_eq!(step.watch, [true, false, true]);

    // The first reads a triangle (wrongly), the third a circle: each lands on
    // its own reading.
    for _ in 0..2 {
        swarm.step(
            &[HOVERING; 4],
            vec![
                seen(Pattern::Triangle, 0.9),
                None,
                seen(Pattern::Circle, 0.8),
            ],
        );
    }
    let readings: Vec<Pattern> = swarm
        .round
        .followers()
        .map(|f| f.report().unwrap().pattern)
        .collect();
    assert_eq!(
        readings,
        [Pattern::Triangle, Pattern::Circle, Pattern::Circle]
    );
    // The round ends only once every drone is down.
    let steps = swarm.run(1.0, &[HOVERING, LANDED, LANDED, LANDED]);
    assert!(
        steps.iter().all(|s| s.end.is_none()),
        "the forager flies on"
    );
    assert!(swarm.round.verdict(2).is_some());
}

#[test]
fn with_two_foragers_the_followers_wait_until_neither_can_dance() {
    let mut swarm = Swarm::new(2, 1);
    swarm.run(0.5, &[LANDED; 3]);
    swarm.run(3.0, &[HOVERING; 3]);
    // One forager cuts its motors: the other may still dance, so the
    // follower watches on.
    swarm.cut[0] = true;
    swarm.run(1.0, &[LANDED, HOVERING, HOVERING]);
    assert_eq!(
        swarm.round.foragers()[0].aborted(),
        Some(Abort::DroneEmergency)
    );
    assert_eq!(swarm.phases(), [FollowerPhase::Watching]);
    // The other gives up too (its positioning times out): now the follower
    // stands down.
    let steps = swarm.run(30.0, &[LANDED, HOVERING, HOVERING]);
    let landing: Vec<Command> = steps
        .iter()
        .flat_map(|s| s.foragers[1].iter().copied())
        .collect();
    assert!(landing.contains(&Command::Land));
    swarm.run(2.0, &[LANDED, LANDED, HOVERING]);
    assert_ne!(swarm.phases(), [FollowerPhase::Watching]);
    let end = swarm.run(1.0, &[LANDED; 3]);
    assert_eq!(end.last().unwrap().end, Some(Ending::Landed(None)));
}
