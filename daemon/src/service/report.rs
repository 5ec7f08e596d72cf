//! A mission run's report directory, written as the mission goes so that a crash
//! loses nothing already seen:
//!
//! ```text
//! <reports>/<mission>-<UTC time>/
//!   summary.json        the run so far (rewritten atomically after every change)
//!   rounds.jsonl        one line per finished round (append-only)
//!   events.jsonl        phase changes and operator actions (append-only)
//!   telemetry.csv       every navdata packet of both drones (append-only)
//!   round-1-triangle/   follower.mp4 (+ follower.mp4.h264, the crash-safe stream),
//!                       fused.png, filled.png, track.png
//! ```

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use ardrone::proto::navdata::Navdata;
use image::{GrayImage, Luma};
use serde::Serialize;
use vision::region::fill_holes;
use vision::{Pattern, Recognizer};

use crate::service::live::Live;

/// How a run ended (or that it has not).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunState {
    Running,
    Complete,
    /// The operator landed the fleet.
    Landed,
    Emergency,
    /// The daemon was stopped mid-mission (its drones were landed first).
    Interrupted,
    /// A round could not start (a drone or the video was missing).
    Failed,
    /// Found `running` after a crash, and closed by the next daemon.
    Crashed,
}

/// One round, as the status API and the report show it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoundReport {
    pub round: usize,
    pub sent: Pattern,
    pub message_sent: String,
    /// `None` while the follower is still watching.
    pub recognized: Option<Pattern>,
    pub confidence: Option<f64>,
    /// What the follower read the pattern as.
    pub message: Option<String>,
    pub correct: Option<bool>,
    pub seconds_watched: Option<f64>,
    pub forager_phase: String,
    pub follower_phase: String,
    /// Why a drone's part ended early, if it did.
    pub forager_abort: Option<String>,
    pub follower_abort: Option<String>,
    pub frames_recorded: Option<u64>,
    /// Frames the recogniser was too far behind to take while it watched.
    pub frames_skipped: Option<u64>,
    /// The round's folder, holding its recording and images.
    pub dir: PathBuf,
    pub recording: Option<PathBuf>,
    /// Why `recording` is missing, when it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording_error: Option<String>,
    pub seconds: f64,
    /// A waggle round: the place said and the place read.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub waggle: Option<WaggleReport>,
    /// A round with several followers: each one's reading. The round's own
    /// `recognized`, `message` and `correct` are then their consensus.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub followers: Vec<WatcherReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub consensus: Option<Consensus>,
    /// A round with two foragers: the second's dance, and which the follower
    /// took.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rival: Option<RivalReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub choice: Option<Choice>,
    /// A relay's hop: who danced for whom.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hop: Option<Hop>,
}

/// One follower's part in a round with several.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WatcherReport {
    pub name: String,
    pub recognized: Option<Pattern>,
    pub confidence: Option<f64>,
    pub message: Option<String>,
    pub correct: Option<bool>,
    pub seconds_watched: Option<f64>,
    pub phase: String,
    pub abort: Option<String>,
    /// Frames of its recording (what the drone delivered), and how many of
    /// those its recogniser, behind, passed over.
    pub frames_recorded: Option<u64>,
    pub frames_skipped: Option<u64>,
}

impl WatcherReport {
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            recognized: None,
            confidence: None,
            message: None,
            correct: None,
            seconds_watched: None,
            phase: "Start".into(),
            abort: None,
            frames_recorded: None,
            frames_skipped: None,
        }
    }
}

/// What most followers read: `pattern` with `votes` of `of`; on a tie, no
/// pattern, and the tied ones named.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Consensus {
    pub pattern: Option<Pattern>,
    pub votes: usize,
    pub of: usize,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tied: Vec<Pattern>,
}

impl Consensus {
    /// The majority of `readings` (a follower that read nothing votes for
    /// nothing).
    pub fn of(readings: impl IntoIterator<Item = Option<Pattern>>) -> Self {
        let mut votes: Vec<(Pattern, usize)> = Vec::new();
        let mut of = 0;
        for p in readings {
            of += 1;
            let Some(p) = p else { continue };
            match votes.iter_mut().find(|(q, _)| *q == p) {
                Some((_, n)) => *n += 1,
                None => votes.push((p, 1)),
            }
        }
        let most = votes.iter().map(|(_, n)| *n).max().unwrap_or(0);
        let top: Vec<Pattern> = votes
            .iter()
            .filter(|(_, n)| *n == most)
            .map(|(p, _)| *p)
            .collect();
        match top.as_slice() {
            [one] => Self {
                pattern: Some(*one),
                votes: most,
                of,
                tied: Vec::new(),
            },
            _ => Self {
                pattern: None,
                votes: most,
                of,
                tied: top,
            },
        }
    }
}

/// The second forager's dance in a competition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RivalReport {
    pub forager: String,
    pub sent: Pattern,
    pub message_sent: String,
    pub phase: String,
    pub abort: Option<String>,
}

/// Which forager's dance the follower took, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Choice {
    /// The forager whose dance it read; `None` if it read neither.
    pub chosen: Option<String>,
    pub why: String,
}

/// A relay's hop: `from` danced for `to`, the `hop`th (from 1) of `hops`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Hop {
    pub hop: usize,
    pub hops: usize,
    pub from: String,
    pub to: String,
}

/// A waggle round's message against the follower's reading of it, and how close
/// the follower came to the place (by its own dead reckoning, from where it
/// landed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WaggleReport {
    /// Degrees clockwise from the follower's line of sight to the forager.
    pub true_bearing_deg: f64,
    pub decoded_bearing_deg: Option<f64>,
    pub true_distance_m: f64,
    pub decoded_distance_m: Option<f64>,
    pub runs_seen: Option<usize>,
    pub arrival_error_m: Option<f64>,
}

impl WaggleReport {
    pub fn sent(message: &mission::waggle::Message) -> Self {
        Self {
            true_bearing_deg: message.bearing_deg,
            decoded_bearing_deg: None,
            true_distance_m: message.distance_m,
            decoded_distance_m: None,
            runs_seen: None,
            arrival_error_m: None,
        }
    }
}

impl RoundReport {
    /// Whether `pattern` was danced this round (by the forager, or its rival).
    pub fn is_sent(&self, pattern: Pattern) -> bool {
        pattern == self.sent || self.rival.as_ref().is_some_and(|r| r.sent == pattern)
    }

    /// A round about to start: nothing recognised, both drones on the ground.
    pub fn new(round: usize, sent: Pattern, message: &str, dir: PathBuf) -> Self {
        Self {
            round,
            sent,
            message_sent: message.to_owned(),
            recognized: None,
            confidence: None,
            message: None,
            correct: None,
            seconds_watched: None,
            forager_phase: "Start".into(),
            follower_phase: "Start".into(),
            forager_abort: None,
            follower_abort: None,
            frames_recorded: None,
            frames_skipped: None,
            dir,
            recording: None,
            recording_error: None,
            seconds: 0.0,
            waggle: None,
            followers: Vec::new(),
            consensus: None,
            rival: None,
            choice: None,
            hop: None,
        }
    }
}

/// The whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub mission: String,
    pub state: RunState,
    pub started: String,
    pub finished: Option<String>,
    pub forager: String,
    pub follower: String,
    pub rounds_planned: usize,
    pub rounds: Vec<RoundReport>,
    pub dir: PathBuf,
    /// Writes to the report that failed (a full disk, say). They are logged and
    /// never stop a flight.
    pub report_errors: u64,
}

impl Summary {
    /// Rounds whose pattern was recognised correctly.
    pub fn correct(&self) -> usize {
        self.rounds
            .iter()
            .filter(|r| r.correct == Some(true))
            .count()
    }
}

pub fn utc_now() -> String {
    humantime::format_rfc3339_seconds(SystemTime::now()).to_string()
}

/// An append-only text file, flushed line by line.
#[derive(Debug)]
struct Log(BufWriter<File>);

impl Log {
    fn open(path: &Path) -> io::Result<Self> {
        let file = OpenOptions::new().create(true).append(true).open(path)?;
        Ok(Self(BufWriter::new(file)))
    }

    fn line(&mut self, line: &str) -> io::Result<()> {
        writeln!(self.0, "{line}")?;
        self.0.flush()
    }
}

/// Writes one run's report directory. Times (`t`, seconds since the run
/// started) come from the caller's clock.
#[derive(Debug)]
pub struct ReportWriter {
    summary: Summary,
    rounds: Log,
    events: Log,
    telemetry: csv::Writer<File>,
    /// When the telemetry was last flushed (the run's seconds).
    last_flush: f64,
    /// Where each event also goes as it is written (the dashboard).
    live: Option<Live>,
}

const TELEMETRY_COLUMNS: [&str; 13] = [
    "t",
    "round",
    "drone",
    "phase",
    "state",
    "battery_percent",
    "altitude_m",
    "pitch_deg",
    "roll_deg",
    "yaw_deg",
    "vx_mps",
    "vy_mps",
    "vz_mps",
];

/// The telemetry CSV is flushed at least this often (seconds; a crash loses less
/// than this).
const TELEMETRY_FLUSH: f64 = 0.25;

impl ReportWriter {
    /// Creates `<root>/<mission>-<time>` (with a suffix if that exists already).
    pub fn create(root: &Path, summary: Summary) -> io::Result<Self> {
        std::fs::create_dir_all(root)?;
        let stamp = summary.started.replace(':', "");
        let mut dir = root.join(format!("{}-{stamp}", summary.mission));
        let mut n = 1;
        while dir.exists() {
            n += 1;
            dir = root.join(format!("{}-{stamp}-{n}", summary.mission));
        }
        std::fs::create_dir_all(&dir)?;
        let mut telemetry = csv::Writer::from_path(dir.join("telemetry.csv"))?;
        telemetry.write_record(TELEMETRY_COLUMNS)?;
        telemetry.flush()?;
        let writer = Self {
            rounds: Log::open(&dir.join("rounds.jsonl"))?,
            events: Log::open(&dir.join("events.jsonl"))?,
            summary: Summary { dir, ..summary },
            telemetry,
            last_flush: 0.0,
            live: None,
        };
        writer.write_summary()?;
        Ok(writer)
    }

    pub fn dir(&self) -> &Path {
        &self.summary.dir
    }

    /// Every event written from now on is published to `live` too.
    pub fn publish_to(&mut self, live: Live) {
        self.live = Some(live);
    }

    pub fn summary(&self) -> &Summary {
        &self.summary
    }

    /// The folder for round `round` (1-based), created.
    pub fn round_dir(&self, round: usize, pattern: Pattern) -> io::Result<PathBuf> {
        let dir = self.summary.dir.join(format!("round-{round}-{pattern}"));
        std::fs::create_dir_all(&dir)?;
        Ok(dir)
    }

    /// Appends an event: `{"t": .., "utc": .., <fields>}`.
    pub fn event(&mut self, t: f64, event: &impl Serialize) {
        let mut line = serde_json::json!({ "t": round3(t), "utc": utc_now() });
        if let (Some(line), Ok(serde_json::Value::Object(fields))) =
            (line.as_object_mut(), serde_json::to_value(event))
        {
            line.extend(fields);
        }
        let line = line.to_string();
        let written = self.events.line(&line);
        self.keep("events.jsonl", written);
        if let Some(live) = &self.live {
            live.event(&line);
        }
    }

    /// Appends one navdata packet of `drone`, taken in at `t`.
    pub fn telemetry(&mut self, t: f64, round: usize, drone: &str, phase: &str, nav: &Navdata) {
        let written = self.telemetry_row(t, round, drone, phase, nav);
        self.keep("telemetry.csv", written);
    }

    fn telemetry_row(
        &mut self,
        t: f64,
        round: usize,
        drone: &str,
        phase: &str,
        nav: &Navdata,
    ) -> io::Result<()> {
        let d = nav.options.demo.unwrap_or_default();
        let state = nav
            .control_state()
            .map(|c| c.to_string())
            .unwrap_or_default();
        self.telemetry.write_record([
            format!("{t:.3}"),
            round.to_string(),
            drone.to_owned(),
            phase.to_owned(),
            state,
            d.vbat_flying_percentage.to_string(),
            format!("{:.3}", f64::from(d.altitude) / 1000.0),
            format!("{:.2}", d.theta / 1000.0),
            format!("{:.2}", d.phi / 1000.0),
            format!("{:.2}", d.psi / 1000.0),
            format!("{:.3}", d.vx / 1000.0),
            format!("{:.3}", d.vy / 1000.0),
            format!("{:.3}", d.vz / 1000.0),
        ])?;
        if t - self.last_flush >= TELEMETRY_FLUSH {
            self.telemetry.flush()?;
            self.last_flush = t;
        }
        Ok(())
    }

    /// Records a finished round: one line in `rounds.jsonl`, and the summary.
    pub fn finish_round(&mut self, round: RoundReport) {
        let line = serde_json::to_string(&round).map_err(io::Error::from);
        let written = line.and_then(|l| self.rounds.line(&l));
        self.keep("rounds.jsonl", written);
        self.summary.rounds.push(round);
        let flushed = self.telemetry.flush();
        self.keep("telemetry.csv", flushed);
        let written = self.write_summary();
        self.keep("summary.json", written);
    }

    /// Closes the run in `state`.
    pub fn finish(&mut self, state: RunState) {
        self.summary.state = state;
        self.summary.finished = Some(utc_now());
        let flushed = self
            .telemetry
            .flush()
            .and_then(|()| self.telemetry.get_ref().sync_all());
        self.keep("telemetry.csv", flushed);
        let written = self.write_summary();
        self.keep("summary.json", written);
    }

    /// A failed write is logged (the first of each run loudly) and counted.
    fn keep(&mut self, file: &str, result: io::Result<()>) {
        if let Err(e) = result {
            if self.summary.report_errors == 0 {
                tracing::error!("report {}: {file}: {e}", self.summary.dir.display());
            } else {
                tracing::debug!("report {file}: {e}");
            }
            self.summary.report_errors += 1;
        }
    }

    fn write_summary(&self) -> io::Result<()> {
        write_atomically(
            &self.summary.dir.join("summary.json"),
            &serde_json::to_vec_pretty(&self.summary)?,
        )
    }
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// Writes through a temporary file and a rename, so readers (and a crash) see the
/// old file or the new one, never half of one.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// The paper's Figures 11 and 12 (fused mask, filled shape) and the track, as PNGs
/// in `dir`. Nothing is written before the recogniser has seen a frame.
pub fn write_debug_images(dir: &Path, recognizer: &Recognizer) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    let Some(fused) = recognizer.fused() else {
        return Ok(());
    };
    fused.to_image().save(dir.join("fused.png"))?;
    fill_holes(fused).to_image().save(dir.join("filled.png"))?;
    // The track is in the frame's pixels, the mask maybe in fewer.
    let scale = recognizer.detect_scale() as u32;
    let mut track = GrayImage::new(fused.width() as u32 * scale, fused.height() as u32 * scale);
    for p in recognizer.track().1 {
        let (x, y) = (p.x.round() as i64, p.y.round() as i64);
        if x >= 0 && y >= 0 && (x as u32) < track.width() && (y as u32) < track.height() {
            // Seen points white, coasted ones grey.
            track.put_pixel(
                x as u32,
                y as u32,
                Luma([if p.visible { 255 } else { 110 }]),
            );
        }
    }
    track.save(dir.join("track.png"))?;
    Ok(())
}

/// An exclusive hold on a reports folder for as long as it lives (an advisory
/// lock on `.lock` inside it, released by the kernel however the holder ends).
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

impl FolderLock {
    /// The hold, or `None` for a folder that cannot be written at all (nothing
    /// there can be damaged, and every mission will say it cannot keep its
    /// report); an error if another daemon holds it.
    pub fn take(dir: &Path) -> anyhow::Result<Option<Self>> {
        let path = dir.join(".lock");
        let opened = std::fs::create_dir_all(dir).and_then(|()| {
            std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
        });
        let file = match opened {
            Ok(file) => file,
            Err(e) => {
                tracing::warn!("reports folder {} is not writable: {e}", dir.display());
                return Ok(None);
            }
        };
        match file.try_lock() {
            Ok(()) => Ok(Some(Self { _file: file })),
            Err(std::fs::TryLockError::WouldBlock) => anyhow::bail!(
                "{} is in use by another mrocs daemon (it holds {}): give this one its own reports.dir",
                dir.display(),
                path.display()
            ),
            Err(std::fs::TryLockError::Error(e)) => {
                Err(anyhow::Error::new(e).context(format!("cannot lock {}", path.display())))
            }
        }
    }
}

/// What [`recover`] repaired.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Recovered {
    pub recordings: Vec<PathBuf>,
    pub runs: Vec<PathBuf>,
}

/// After a crash: remuxes every recording left as a raw stream only, and marks runs
/// still `running` as `crashed`. Call it before starting any mission.
pub fn recover(root: &Path) -> io::Result<Recovered> {
    let mut out = Recovered::default();
    let Ok(runs) = std::fs::read_dir(root) else {
        return Ok(out);
    };
    for run in runs.flatten().map(|e| e.path()).filter(|p| p.is_dir()) {
        let rounds = std::fs::read_dir(&run)?.flatten().map(|e| e.path());
        for round in rounds.filter(|p| p.is_dir()) {
            // Every follower's: `follower.mp4` and `follower-NAME.mp4`.
            for raw in std::fs::read_dir(&round)?.flatten().map(|e| e.path()) {
                let Some(mp4) = recording_of_raw(&raw) else {
                    continue;
                };
                if raw.is_file() && !mp4.exists() {
                    // The drone streams at 30 fps; the raw stream has no timestamps.
                    match ardrone::video::recorder::remux_to_mp4(&raw, &mp4, 30.0) {
                        Ok(_) => out.recordings.push(mp4),
                        Err(e) => tracing::warn!("could not recover {}: {e}", raw.display()),
                    }
                }
            }
        }
        let summary_path = run.join("summary.json");
        let Ok(text) = std::fs::read_to_string(&summary_path) else {
            continue;
        };
        let Ok(mut summary) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        if summary["state"] == serde_json::to_value(RunState::Running)? {
            summary["state"] = serde_json::to_value(RunState::Crashed)?;
            summary["finished"] = utc_now().into();
            write_atomically(&summary_path, &serde_json::to_vec_pretty(&summary)?)?;
            out.runs.push(run);
        }
    }
    Ok(out)
}

/// The recording a follower's raw stream (`follower*.mp4.h264`) is of.
fn recording_of_raw(raw: &Path) -> Option<PathBuf> {
    let name = raw.file_name()?.to_str()?;
    let mp4 = name.strip_suffix(".h264")?;
    (mp4.starts_with("follower") && mp4.ends_with(".mp4")).then(|| raw.with_file_name(mp4))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reports_folder_is_held_by_one_daemon_at_a_time() {
        let dir = std::env::temp_dir().join(format!("mrocs-lock-{}", std::process::id()));
        let first = FolderLock::take(&dir).unwrap().unwrap();
        let e = FolderLock::take(&dir).unwrap_err().to_string();
        assert!(e.contains("in use by another mrocs daemon"), "{e}");
        drop(first);
        let again = FolderLock::take(&dir).unwrap();
        assert!(again.is_some());
        // A folder that cannot be made is no one's to hold.
        assert!(
            FolderLock::take(&dir.join(".lock").join("sub"))
                .unwrap()
                .is_none()
        );
        // The lock file is no run: recovery passes it by.
        assert_eq!(recover(&dir).unwrap(), Recovered::default());
        drop(again);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn summary(mission: &str) -> Summary {
        Summary {
            mission: mission.into(),
            state: RunState::Running,
            started: "2026-12-13T07:00:00Z".into(),
            finished: None,
            forager: "a".into(),
            follower: "b".into(),
            rounds_planned: 1,
            rounds: Vec::new(),
            dir: PathBuf::new(),
            report_errors: 0,
        }
    }

    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("mrocs-report-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn read(path: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn the_report_is_complete_at_every_step() {
        let root = scratch("steps");
        let mut w = ReportWriter::create(&root, summary("survey")).unwrap();
        let dir = w.dir().to_owned();
        assert_eq!(dir, root.join("survey-2026-12-13T070000Z"));
        assert_eq!(read(&dir.join("summary.json"))["state"], "running");
        w.event(
            0.5,
            &serde_json::json!({ "event": "takeoff", "drone": "a" }),
        );
        w.telemetry(0.6, 1, "a", "TakingOff", &Navdata::default());
        let round_dir = w.round_dir(1, Pattern::Circle).unwrap();
        w.finish_round(RoundReport {
            recognized: Some(Pattern::Circle),
            confidence: Some(0.9),
            message: Some("area clear".into()),
            correct: Some(true),
            ..RoundReport::new(1, Pattern::Circle, "area clear", round_dir)
        });
        // Before the run is closed, everything so far is on disk.
        let s = read(&dir.join("summary.json"));
        assert_eq!(s["rounds"][0]["recognized"], "circle");
        let telemetry = std::fs::read_to_string(dir.join("telemetry.csv")).unwrap();
        assert_eq!(telemetry.lines().count(), 2, "{telemetry}");
        assert!(
            telemetry
                .lines()
                .nth(1)
                .unwrap()
                .contains(",1,a,TakingOff,")
        );
        let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
        assert!(events.contains("\"event\":\"takeoff\""), "{events}");
        assert_eq!(
            std::fs::read_to_string(dir.join("rounds.jsonl"))
                .unwrap()
                .lines()
                .count(),
            1
        );
        w.finish(RunState::Complete);
        assert_eq!(w.summary().report_errors, 0);
        assert_eq!(read(&dir.join("summary.json"))["state"], "complete");
        // A second run in the same second gets its own folder.
        let again = ReportWriter::create(&root, summary("survey")).unwrap();
        assert_ne!(again.dir(), dir);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_failing_disk_is_counted_not_fatal() {
        let root = scratch("failing");
        let mut w = ReportWriter::create(&root, summary("gone")).unwrap();
        std::fs::remove_dir_all(w.dir()).unwrap();
        w.event(1.0, &serde_json::json!({ "event": "still flying" }));
        w.finish(RunState::Complete);
        assert!(w.summary().report_errors >= 1);
        assert_eq!(w.summary().state, RunState::Complete);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn recovery_closes_crashed_runs_and_leaves_finished_ones() {
        let root = scratch("recover");
        let crashed = ReportWriter::create(&root, summary("crashed")).unwrap();
        let mut done = ReportWriter::create(&root, summary("done")).unwrap();
        done.finish(RunState::Complete);
        let got = recover(&root).unwrap();
        assert_eq!(got.runs, vec![crashed.dir().to_owned()]);
        assert_eq!(
            read(&crashed.dir().join("summary.json"))["state"],
            "crashed"
        );
        assert_eq!(read(&done.dir().join("summary.json"))["state"], "complete");
        assert_eq!(recover(&root).unwrap(), Recovered::default(), "idempotent");
        assert_eq!(
            recover(&root.join("missing")).unwrap(),
            Recovered::default()
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn every_followers_raw_stream_is_recovered_and_nothing_else() {
        let of = |name: &str| recording_of_raw(&Path::new("/r/round-1").join(name));
        assert_eq!(
            of("follower.mp4.h264"),
            Some("/r/round-1/follower.mp4".into())
        );
        assert_eq!(
            of("follower-watcher-east.mp4.h264"),
            Some("/r/round-1/follower-watcher-east.mp4".into())
        );
        for other in [
            "follower.mp4",
            "telemetry.h264",
            "follower.h264",
            "x.mp4.h264",
        ] {
            assert_eq!(of(other), None, "{other}");
        }
    }

    #[test]
    fn the_consensus_is_the_majority_and_a_tie_is_named() {
        use Pattern::{Circle, Triangle};
        let c = Consensus::of([Some(Circle), Some(Triangle), Some(Circle)]);
        assert_eq!((c.pattern, c.votes, c.of), (Some(Circle), 2, 3));
        assert!(c.tied.is_empty());
        let tie = Consensus::of([Some(Circle), Some(Triangle), None, None]);
        assert_eq!((tie.pattern, tie.votes, tie.of), (None, 1, 4));
        assert_eq!(tie.tied, [Circle, Triangle]);
        // Readings of nothing elect nothing.
        let nobody = Consensus::of([None, None]);
        assert_eq!((nobody.pattern, nobody.votes), (None, 0));
        assert!(nobody.tied.is_empty());
    }
}
