//! What an evaluation runs on: sequences rendered under a named condition (from
//! seeds kept apart for tuning and for testing), or a folder of labelled videos
//! made some other way, described by a `manifest.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use ardrone::video::writer::Codec;
use mission::waggle::Message;
use serde::{Deserialize, Serialize};
use sim::dance::{Clutter, Dance, DanceSpec, Rendered};
use sim::rng::Rng;
use vision::Pattern;

use crate::cli::{Condition, Split};

/// The largest manifest read (a list of file names and labels).
const MANIFEST_LIMIT: u64 = 16 << 20;

impl Condition {
    pub fn title(self) -> &'static str {
        match self {
            Self::SimulationLike => "simulation-like",
            Self::RealLike => "real-like",
            Self::Field => "field",
        }
    }

    /// The frame size rendered unless `--size` says otherwise: the paper's
    /// conditions at a quarter of the stream (fast), the field at the AR.Drone's
    /// own 640×360, where a dancer 11 m away is 23 px wide.
    pub fn default_size(self) -> (u32, u32) {
        match self {
            Self::SimulationLike | Self::RealLike => (320, 180),
            Self::Field => (640, 360),
        }
    }

    fn spec(self, dance: Dance, seed: u64) -> DanceSpec {
        match self {
            Self::SimulationLike => DanceSpec::simulation_like(dance, seed),
            Self::RealLike => DanceSpec::real_like(dance, seed),
            Self::Field => DanceSpec::field(dance, seed),
        }
    }
}

/// A nuisance's value, for the per-nuisance breakdown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Attribute {
    Number(f64),
    Flag(bool),
    Text(String),
}

/// One labelled video, rendered or on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Relative to the manifest's folder (rendered entries: where it was saved).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    pub pattern: Pattern,
    /// What was flown, finer than the pattern (`figure-eight`, `cross`, ...).
    #[serde(default)]
    pub kind: String,
    /// Whether it counts among the hard cases (two or more severe nuisances).
    #[serde(default)]
    pub hard: bool,
    #[serde(default)]
    pub attributes: BTreeMap<String, Attribute>,
    /// A JSON file beside it: per frame, the dancer's centre in the first frame's
    /// view (`[x, y]`, or `null` when it is not dancing), for the tracking error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<String>,
    /// What a waggle dance said (`pattern` "waggle"): its bearing and distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waggle: Option<Message>,
}

/// The largest truth file read.
const TRUTH_LIMIT: u64 = 64 << 20;

/// Per-frame dancer positions (see [`Entry::truth`]).
pub type Truth = Vec<Option<[f64; 2]>>;

pub fn load_truth(path: &Path) -> anyhow::Result<Truth> {
    let text = crate::input::read_text(path, TRUTH_LIMIT)?;
    parse_truth(&text).with_context(|| format!("{}: not a truth track", path.display()))
}

pub fn parse_truth(text: &str) -> anyhow::Result<Truth> {
    Ok(serde_json::from_str(text)?)
}

/// A folder of labelled videos.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub name: String,
    /// Who made the videos and how, in a sentence.
    #[serde(default)]
    pub generator: String,
    pub videos: Vec<Entry>,
}

impl Manifest {
    pub fn load(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join("manifest.json");
        let text = crate::input::read_text(&path, MANIFEST_LIMIT)?;
        Self::parse(&text, &path)
    }

    /// A manifest's text (`path` names it in errors, and its folder is where the
    /// videos must be).
    pub fn parse(text: &str, path: &Path) -> anyhow::Result<Self> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let manifest: Manifest = serde_json::from_str(text)
            .with_context(|| format!("{}: not a video manifest", path.display()))?;
        if manifest.videos.is_empty() {
            bail!("{}: lists no videos", path.display());
        }
        for v in &manifest.videos {
            let Some(file) = &v.file else {
                bail!("{}: an entry has no \"file\"", path.display());
            };
            // Names stay inside the folder: a manifest cannot point elsewhere.
            for name in std::iter::once(file).chain(&v.truth) {
                if Path::new(name)
                    .components()
                    .any(|c| !matches!(c, std::path::Component::Normal(_)))
                {
                    bail!(
                        "{}: {name:?} is not a file inside {}",
                        path.display(),
                        dir.display()
                    );
                }
            }
        }
        Ok(manifest)
    }
}

/// A rendered sequence to run.
#[derive(Debug, Clone)]
pub struct Rendering {
    pub spec: DanceSpec,
    pub size: (u32, u32),
}

/// Where a sequence comes from.
#[derive(Debug, Clone)]
pub enum Source {
    Render(Rendering),
    File(PathBuf),
}

#[derive(Debug, Clone)]
pub struct Job {
    /// The set it belongs to (a condition's title, or a manifest's name).
    pub set: String,
    pub entry: Entry,
    pub seed: Option<u64>,
    pub source: Source,
}

fn dance_for(actual: Pattern, i: usize) -> Dance {
    match actual {
        Pattern::Triangle => Dance::Triangle,
        Pattern::Circle => Dance::Circle,
        Pattern::Rectangle => Dance::Rectangle,
        Pattern::None => Dance::NONE[i % Dance::NONE.len()],
        Pattern::Waggle => Dance::Waggle,
    }
}

/// The seed of sequence `i` of `actual` in `condition`. Base seed, condition,
/// class and index are each mixed in through SplitMix64, so no two base seeds
/// share a scene: the sum used until 2026-12-25 made seed S's rectangle `i` the
/// same draw of distance, view, sway and pillars as seed S+1's circle `i` and
/// seed S+2's triangle `i`. The top bit is the split's, so no `--seed` a
/// developer tunes with reaches a test sequence.
pub fn seed_of(split: Split, seed: u64, condition: Condition, actual: Pattern, i: usize) -> u64 {
    let condition_code = match condition {
        Condition::SimulationLike => 0,
        Condition::RealLike => 1,
        Condition::Field => 2,
    };
    let mix = |h: u64, x: u64| Rng::new(h ^ x.wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64();
    let scene = [condition_code, actual as u64, i as u64]
        .into_iter()
        .fold(mix(0, seed), mix);
    let split_bit = match split {
        Split::Dev => 0,
        Split::Test => 1 << 63,
    };
    (scene >> 1) | split_bit
}

/// The rendered jobs of one condition and split: `per_class` of each shape and
/// of `none`, and `waggles` waggle dances.
pub fn rendered(
    condition: Condition,
    split: Split,
    seed: u64,
    (per_class, waggles): (usize, usize),
    size: Option<(u32, u32)>,
) -> Vec<Job> {
    let mut jobs = Vec::new();
    for actual in Pattern::ALL {
        let count = if actual == Pattern::Waggle {
            waggles
        } else {
            per_class
        };
        for i in 0..count {
            let seed = seed_of(split, seed, condition, actual, i);
            let spec = condition.spec(dance_for(actual, i), seed);
            let entry = Entry {
                file: None,
                pattern: actual,
                kind: kind_name(spec.dance),
                hard: is_hard(&spec),
                attributes: BTreeMap::new(),
                truth: None,
                waggle: spec.waggle,
            };
            jobs.push(Job {
                set: condition.title().to_owned(),
                entry,
                seed: Some(seed),
                source: Source::Render(Rendering {
                    spec,
                    size: size.unwrap_or(condition.default_size()),
                }),
            });
        }
    }
    jobs
}

/// The jobs of a manifest folder.
pub fn from_manifest(dir: &Path, manifest: &Manifest) -> Vec<Job> {
    manifest
        .videos
        .iter()
        .map(|entry| Job {
            set: manifest.name.clone(),
            entry: entry.clone(),
            seed: None,
            source: Source::File(dir.join(entry.file.as_deref().unwrap_or_default())),
        })
        .collect()
}

pub fn kind_name(dance: Dance) -> String {
    serde_json::to_value(dance)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// Two or more of: sway ≥ 1.5°, distance ≥ 8 m, a view ≥ 40° off the plane's
/// normal, a pillar, a crossing drone, H.264 under 0.8 Mbit/s or MPEG-4 at q ≥ 7.
pub fn is_hard(spec: &DanceSpec) -> bool {
    let severe = [
        spec.sway.to_degrees() >= 1.5,
        spec.distance >= 8.0,
        spec.plane_yaw.abs().to_degrees() >= 40.0,
        spec.pillars > 0,
        spec.clutter == Clutter::Crossing,
        match spec.codec {
            Some(Codec::H264 { bitrate }) => bitrate < 800_000,
            Some(Codec::Mpeg4 { q }) => q >= 7,
            None => false,
        },
    ];
    severe.iter().filter(|&&s| s).count() >= 2
}

/// The nuisances of a rendered sequence, as the breakdown groups them.
pub fn attributes(spec: &DanceSpec, rendered: &Rendered) -> BTreeMap<String, Attribute> {
    use Attribute::{Flag, Number, Text};
    let mut a = BTreeMap::new();
    let mut put = |k: &str, v: Attribute| {
        a.insert(k.to_owned(), v);
    };
    put("distance_m", Number(spec.distance));
    put("dancer_px", Number(rendered.dancer_px));
    put("view_deg", Number(spec.plane_yaw.abs().to_degrees()));
    put("sway_deg", Number(spec.sway.to_degrees()));
    put("noise", Number(f64::from(spec.noise)));
    put("rounding", Number(spec.rounding));
    put(
        "environment",
        Text(format!("{:?}", spec.environment).to_lowercase()),
    );
    put("clutter", Text(kind_of_clutter(spec.clutter)));
    put("pillar", Flag(spec.pillars > 0));
    if spec.pillars > 0 {
        put("occluded", Number(rendered.occluded));
    }
    if let Some(codec) = spec.codec {
        put(
            "codec",
            Text(match codec {
                Codec::H264 { .. } => "h264".into(),
                Codec::Mpeg4 { .. } => "mpeg4".into(),
            }),
        );
        match codec {
            Codec::H264 { bitrate } => put("h264_mbit", Number(f64::from(bitrate) / 1e6)),
            Codec::Mpeg4 { q } => put("mpeg4_q", Number(f64::from(q))),
        }
    }
    a
}

fn kind_of_clutter(c: Clutter) -> String {
    serde_json::to_value(c)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    /// Every sequence seed of `split` with base seeds `bases`, with how many
    /// sequences drew it.
    fn sequence_seeds(split: Split, bases: std::ops::Range<u64>) -> (HashSet<u64>, usize) {
        let mut all = HashSet::new();
        let mut count = 0;
        for seed in bases {
            for condition in [
                Condition::SimulationLike,
                Condition::RealLike,
                Condition::Field,
            ] {
                for actual in Pattern::ALL {
                    for i in 0..40 {
                        all.insert(seed_of(split, seed, condition, actual, i));
                        count += 1;
                    }
                }
            }
        }
        (all, count)
    }

    #[test]
    fn dev_and_test_seeds_never_meet() {
        let (dev, _) = sequence_seeds(Split::Dev, 0..2000);
        let (test, _) = sequence_seeds(Split::Test, 0..50);
        assert!(test.is_disjoint(&dev));
    }

    #[test]
    fn no_two_sequences_share_a_scene() {
        // Neighbouring base seeds, classes and indices: each sequence its own draw.
        for split in [Split::Dev, Split::Test] {
            let (distinct, count) = sequence_seeds(split, 0..300);
            assert_eq!(distinct.len(), count);
        }
    }

    #[test]
    fn a_manifest_cannot_point_outside_its_folder() {
        let dir = std::env::temp_dir().join(format!("mrocs-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (file, ok) in [("a.mp4", true), ("../a.mp4", false), ("/etc/passwd", false)] {
            let m = serde_json::json!({
                "name": "x", "videos": [{ "file": file, "pattern": "circle" }]
            });
            std::fs::write(dir.join("manifest.json"), m.to_string()).unwrap();
            assert_eq!(Manifest::load(&dir).is_ok(), ok, "{file}");
        }
        std::fs::write(
            dir.join("manifest.json"),
            "{\"name\": \"x\", \"videos\": []}",
        )
        .unwrap();
        assert!(Manifest::load(&dir).is_err(), "an empty list is refused");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
