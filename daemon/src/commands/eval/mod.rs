//! `mrocs eval`: the paper's experiment (Figure 14, Tables 1 and 2) reproduced on
//! rendered flights for both methods, beside the paper's own figures; a field
//! condition with the nuisances of a real hovering follower; and the same tables
//! for any folder of labelled videos (`--videos DIR`, e.g. made by another
//! renderer). Development and test seeds are kept apart (`--split`).

pub mod dataset;
mod figures;
mod report;

use crate::commands::say;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;
use sim::dance::{record_dance, render_dance};
use vision::{Method, Outcome, Pattern, Recognizer};

use crate::cli::{Condition, EvalArgs};
use dataset::{Entry, Job, Manifest, Source};

/// What one method made of one sequence.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    pub pattern: Pattern,
    pub confidence: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extent: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub features: Option<vision::trajectory::Features>,
    /// The paths weighed (robust method), for finding out why.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub candidates: Vec<vision::paths::Candidate>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub waggle: Option<vision::waggle::Reading>,
}

impl From<Outcome> for Verdict {
    fn from(o: Outcome) -> Self {
        Self {
            pattern: o.pattern,
            confidence: o.confidence,
            margin: o.margin,
            extent: o.extent,
            reason: o.reason,
            features: o.trajectory,
            candidates: o.candidates,
            waggle: o.waggle,
        }
    }
}

/// One sequence and what each method made of it.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    pub set: String,
    pub actual: Pattern,
    pub kind: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    #[serde(skip)]
    pub truth: Option<String>,
    pub hard: bool,
    pub attributes: std::collections::BTreeMap<String, dataset::Attribute>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper: Option<Verdict>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust: Option<Verdict>,
    pub frames: u64,
    /// How close the robust method's decided path came to the true dancer
    /// (rendered sequences only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking: Option<TrackingError>,
    /// A waggle dance's message against the robust method's reading of it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub waggle: Option<WaggleScore>,
}

/// What a waggle dance said, and what was read.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct WaggleScore {
    pub true_bearing_deg: f64,
    pub true_distance_m: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decoded_bearing_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decoded_distance_m: Option<f64>,
    /// Decoded less true, -180..180 degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bearing_error_deg: Option<f64>,
    /// (decoded - true) / true.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_error: Option<f64>,
    pub runs_seen: usize,
}

impl WaggleScore {
    fn of(said: &mission::waggle::Message, read: Option<&vision::waggle::Reading>) -> Self {
        let protocol = mission::waggle::Protocol::default();
        let decoded_distance = read.map(|r| protocol.distance_for(r.run_seconds));
        Self {
            true_bearing_deg: said.bearing_deg,
            true_distance_m: said.distance_m,
            decoded_bearing_deg: read.map(|r| r.bearing_deg),
            decoded_distance_m: decoded_distance,
            bearing_error_deg: read
                .map(|r| (r.bearing_deg - said.bearing_deg + 540.0).rem_euclid(360.0) - 180.0),
            distance_error: decoded_distance.map(|d| (d - said.distance_m) / said.distance_m),
            runs_seen: read.map_or(0, |r| r.runs_seen),
        }
    }
}

/// The decided path against the dancer's true position in the stabilised view.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TrackingError {
    /// Share of the dancing frames with a visible path point within 10 px.
    pub within_10px: f64,
    /// Median distance over the frames with a visible point, pixels.
    pub median_px: f64,
}

impl TrackingError {
    fn of(
        truth: &[Option<[f64; 2]>],
        start: u64,
        points: &[vision::trajectory::TrackPoint],
    ) -> Option<Self> {
        let dancing = truth.iter().filter(|t| t.is_some()).count();
        if dancing == 0 {
            return None;
        }
        let mut distances: Vec<f64> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.visible)
            .filter_map(|(k, p)| {
                let t = (*truth.get(start as usize + k)?)?;
                Some((p.x - t[0]).hypot(p.y - t[1]))
            })
            .collect();
        distances.sort_by(f64::total_cmp);
        let within = distances.iter().filter(|&&d| d <= 10.0).count();
        Some(Self {
            within_10px: within as f64 / dancing as f64,
            median_px: distances
                .get(distances.len() / 2)
                .copied()
                .unwrap_or(f64::NAN),
        })
    }
}

impl Trial {
    pub fn verdict(&self, method: Method) -> Option<&Verdict> {
        match method {
            Method::Paper => self.paper.as_ref(),
            Method::Robust => self.robust.as_ref(),
        }
    }
}

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    // Only the field condition's sequences are compressed files; the others
    // are fed to the recognisers frame by frame, so there would be nothing to
    // keep (said before an evaluation of many minutes, not after it).
    if let (Some(dir), Some(c)) = (&args.save_videos, args.condition)
        && c != Condition::Field
    {
        anyhow::bail!(
            "--save-videos {}: the {} condition is rendered frame by frame and has no videos to keep; only --condition field has them",
            dir.display(),
            c.title()
        );
    }
    let size = args.size;
    let (jobs, generator) = match &args.videos {
        Some(dir) => {
            let manifest = Manifest::load(dir)?;
            let generator = manifest.generator.clone();
            (dataset::from_manifest(dir, &manifest), Some(generator))
        }
        None => {
            let conditions = match args.condition {
                None => vec![
                    Condition::SimulationLike,
                    Condition::RealLike,
                    Condition::Field,
                ],
                Some(c) => vec![c],
            };
            let jobs = conditions
                .into_iter()
                .flat_map(|c| {
                    let counts = (usize::from(args.per_class), usize::from(args.waggles));
                    dataset::rendered(c, args.split, args.seed, counts, size)
                })
                .collect();
            (jobs, None)
        }
    };
    let scratch = Scratch::new(args.save_videos.as_deref())?;
    let started = Instant::now();
    let methods: Vec<Method> = match args.method {
        Some(m) => vec![m.into()],
        None => vec![Method::Robust, Method::Paper],
    };
    let readers = Readers {
        methods: &methods,
        detect_scale: args.detect_scale.into(),
    };
    let trials = run_jobs(jobs, &scratch, &readers, args.jobs.map(usize::from))?;
    let elapsed = started.elapsed();
    if let Some(dir) = &args.save_videos {
        write_manifests(dir, &trials, args)?;
    }
    let header = report::Header {
        split: args.videos.is_none().then_some(args.split),
        seed: args.videos.is_none().then_some(args.seed),
        generator,
        seconds: elapsed.as_secs_f64(),
        detect_scale: readers.detect_scale,
    };
    let text = report::markdown(&trials, &methods, &header);
    print!("{text}");
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        std::fs::write(out.join("results.md"), &text)?;
        std::fs::write(
            out.join("trials.json"),
            serde_json::to_string_pretty(&trials)?,
        )?;
        figures::write_all(out, &trials, &methods)?;
        say!("figures and tables written to {}", out.display());
    }
    Ok(())
}

/// Where compressed sequences are written: the user's `--save-videos` folder, or
/// a temporary one removed when the evaluation ends (even on an error).
struct Scratch {
    dir: PathBuf,
    temporary: bool,
}

impl Scratch {
    fn new(keep: Option<&Path>) -> anyhow::Result<Self> {
        let (dir, temporary) = match keep {
            Some(d) => (d.to_owned(), false),
            None => (
                std::env::temp_dir().join(format!("mrocs-eval-{}", std::process::id())),
                true,
            ),
        };
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Self { dir, temporary })
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if self.temporary {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

fn file_name(job: &Job, index: usize) -> String {
    format!("{}-{:03}-{}.mp4", job.set, index, job.entry.kind)
}

/// The recognisers each sequence is read by.
struct Readers<'a> {
    methods: &'a [Method],
    /// See `RobustConfig::detect_scale`.
    detect_scale: usize,
}

fn run_jobs(
    jobs: Vec<Job>,
    scratch: &Scratch,
    readers: &Readers<'_>,
    workers: Option<usize>,
) -> anyhow::Result<Vec<Trial>> {
    let total = jobs.len();
    let progress = Progress::new(total);
    let queue = Mutex::new(jobs.into_iter().enumerate());
    let results = Mutex::new(Vec::with_capacity(total));
    let workers = workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, 16);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    let next = queue.lock().ok().and_then(|mut q| q.next());
                    let Some((index, job)) = next else { return };
                    let label = format!("{} {}", job.set, job.entry.kind);
                    let result = run_job(index, job, scratch, readers);
                    progress.step(&label);
                    let failed = result.is_err();
                    if let Ok(mut r) = results.lock() {
                        r.push((index, result));
                    }
                    if failed {
                        // Stop handing out work: the first error ends the run.
                        if let Ok(mut q) = queue.lock() {
                            q.by_ref().for_each(drop);
                        }
                    }
                }
            });
        }
    });
    progress.finish();
    let mut results = results.into_inner().unwrap_or_default();
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

fn run_job(
    index: usize,
    job: Job,
    scratch: &Scratch,
    readers: &Readers<'_>,
) -> anyhow::Result<Trial> {
    let methods = readers.methods;
    let mut recognisers: Vec<Recognizer> = methods
        .iter()
        .map(|&m| Recognizer::new(m).at_detect_scale(readers.detect_scale))
        .collect();
    let mut entry = job.entry.clone();
    let mut truth = Vec::new();
    match &job.source {
        Source::Render(r) if r.spec.codec.is_none() => {
            let rendered = render_dance(&r.spec, r.size.0, r.size.1, |frame| {
                for rec in &mut recognisers {
                    rec.push(frame);
                }
            });
            entry.attributes = dataset::attributes(&r.spec, &rendered);
            truth = rendered.truth;
        }
        Source::Render(r) => {
            let name = file_name(&job, index);
            let path = scratch.dir.join(&name);
            let rendered = record_dance(&r.spec, r.size.0, r.size.1, &path)
                .with_context(|| format!("writing {}", path.display()))?;
            entry.attributes = dataset::attributes(&r.spec, &rendered);
            truth = rendered.truth;
            if !scratch.temporary {
                let truth_name = name.replace(".mp4", ".truth.json");
                std::fs::write(
                    scratch.dir.join(&truth_name),
                    serde_json::to_string(&truth)?,
                )?;
                entry.truth = Some(truth_name);
            }
            recognise_file(&path, &mut recognisers)?;
            if scratch.temporary {
                let _ = std::fs::remove_file(&path);
            } else {
                entry.file = Some(name);
            }
        }
        Source::File(path) => {
            if let (Some(name), Some(dir)) = (&entry.truth, path.parent()) {
                truth = dataset::load_truth(&dir.join(name))?;
            }
            recognise_file(path, &mut recognisers)?;
        }
    }
    let tracking = recognisers
        .iter()
        .find(|r| r.method() == Method::Robust)
        .and_then(|r| {
            let (start, points) = r.track();
            TrackingError::of(&truth, start, &points)
        });
    let outcomes: Vec<Outcome> = recognisers.iter().map(Recognizer::outcome).collect();
    let verdict = |m: Method| {
        outcomes
            .iter()
            .find(|o| o.method == m)
            .map(|o| Verdict::from(o.clone()))
    };
    Ok(Trial {
        set: job.set,
        actual: entry.pattern,
        kind: entry.kind,
        seed: job.seed,
        file: entry.file,
        truth: entry.truth,
        hard: entry.hard,
        attributes: entry.attributes,
        paper: verdict(Method::Paper),
        robust: verdict(Method::Robust),
        frames: outcomes.first().map_or(0, |o| o.frames),
        tracking,
        waggle: entry.waggle.as_ref().map(|said| {
            let read = outcomes
                .iter()
                .find(|o| o.method == Method::Robust)
                .and_then(|o| o.waggle.as_ref());
            WaggleScore::of(said, read)
        }),
    })
}

/// One recogniser alone reads the file as `mrocs recognize` would; both together
/// share one colour decoding pass.
fn recognise_file(path: &Path, recognisers: &mut [Recognizer]) -> anyhow::Result<()> {
    let fps = crate::media::frame_rate(path)?;
    for r in recognisers.iter_mut() {
        *r = r.clone().at_frame_rate(fps);
    }
    if let [one] = recognisers {
        crate::media::recognise_file(path, one, |_| Ok(()))?;
        return Ok(());
    }
    crate::media::decode_file(path, |frame: &ardrone::video::VideoFrame| {
        for r in recognisers.iter_mut() {
            r.push(&frame.image);
        }
        Ok(())
    })?;
    Ok(())
}

/// A `manifest.json` per set of saved sequences, so `--videos DIR` replays them and
/// other tools (the benchmarks, a user's own recogniser) read the same labels.
fn write_manifests(dir: &Path, trials: &[Trial], args: &EvalArgs) -> anyhow::Result<()> {
    let saved: Vec<&Trial> = trials.iter().filter(|t| t.file.is_some()).collect();
    if saved.is_empty() {
        return Ok(());
    }
    let sets: std::collections::BTreeSet<&str> = saved.iter().map(|t| t.set.as_str()).collect();
    let sets = sets.into_iter().collect::<Vec<_>>().join("+");
    let manifest = Manifest {
        name: format!("{sets}-{}", args.split.name()),
        generator: format!(
            "mrocs eval (conditions {sets}) --split {} --seed {} (sim::dance, the simulator's renderer)",
            args.split.name(),
            args.seed
        ),
        videos: saved
            .iter()
            .map(|t| Entry {
                file: t.file.clone(),
                pattern: t.actual,
                kind: t.kind.clone(),
                hard: t.hard,
                attributes: t.attributes.clone(),
                truth: t.truth.clone(),
                waggle: t.waggle.map(|w| mission::waggle::Message {
                    bearing_deg: w.true_bearing_deg,
                    distance_m: w.true_distance_m,
                }),
            })
            .collect(),
    };
    let path = dir.join("manifest.json");
    std::fs::write(&path, serde_json::to_string_pretty(&manifest)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "{} videos and their manifest saved in {}",
        saved.len(),
        dir.display()
    );
    Ok(())
}

/// A bar on a terminal; a line every tenth of the way otherwise (logs, CI).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: Mutex<usize>,
}

impl Progress {
    fn new(total: usize) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} sequences {msg} ({eta})",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        if bar.is_none() {
            eprintln!("evaluating {total} sequences");
        }
        Self {
            bar,
            total,
            done: Mutex::new(0),
        }
    }

    fn step(&self, label: &str) {
        if let Some(bar) = &self.bar {
            bar.set_message(label.to_owned());
            bar.inc(1);
            return;
        }
        let Ok(mut done) = self.done.lock() else {
            return;
        };
        *done += 1;
        let tenth = (self.total / 10).max(1);
        if *done % tenth == 0 || *done == self.total {
            eprintln!("{}/{} sequences", *done, self.total);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
