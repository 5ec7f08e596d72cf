//! `mrocs recognize FILE [--method paper|robust] [--json] [--debug-dir DIR]
//! [--expect-at X,Y] [--detect-scale 1|2]`.

use crate::commands::say;
use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use vision::{Method, Recognizer};

use crate::media;
use crate::service::report::write_debug_images;
use ardrone::video::writer::{Codec, VideoWriter};
use image::RgbImage;

pub fn run(
    file: &Path,
    method: Method,
    as_json: bool,
    debug_dir: Option<&Path>,
    expect_at: Option<[f64; 2]>,
    detect_scale: usize,
) -> anyhow::Result<()> {
    let mut recognizer = match expect_at {
        Some(at) => Recognizer::expecting(method, at),
        None => Recognizer::new(method),
    }
    .at_frame_rate(media::frame_rate(file)?)
    .at_detect_scale(detect_scale);
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {msg} {pos} frames ({per_sec})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        );
        bar.set_message(format!("recognising {}", file.display()));
        bar
    });
    if let Some(dir) = debug_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let mut overlay = debug_dir.map(|dir| Overlay::new(dir.join("overlay.mp4")));
    let start = Instant::now();
    let mut step = |recognizer: &Recognizer| -> anyhow::Result<()> {
        if let Some(o) = &mut overlay {
            o.add(recognizer)?;
        }
        if let Some(bar) = &progress {
            bar.inc(1);
        }
        Ok(())
    };
    let summary = media::recognise_file(file, &mut recognizer, &mut step)?;
    if let Some(o) = overlay {
        o.finish()?;
    }
    let seconds = start.elapsed().as_secs_f64();
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    let outcome = recognizer.outcome();
    if let Some(dir) = debug_dir {
        write_debug_images(dir, &recognizer)
            .with_context(|| format!("writing debug images to {}", dir.display()))?;
        let tracks = dir.join("tracks.json");
        std::fs::write(&tracks, serde_json::to_string(recognizer.tracks())?)
            .with_context(|| format!("writing {}", tracks.display()))?;
        // The path the decision is about, frame by frame (canvas pixels).
        let (start, points) = recognizer.track();
        let path = dir.join("path.json");
        std::fs::write(
            &path,
            json!({ "start": start, "points": points }).to_string(),
        )
        .with_context(|| format!("writing {}", path.display()))?;
    }
    if as_json {
        let mut value = serde_json::to_value(&outcome)?;
        value["features"] = json!({ "extent": outcome.extent, "trajectory": outcome.trajectory });
        value["timing"] = json!({
            "seconds": seconds,
            "fps": outcome.frames as f64 / seconds.max(1e-9),
        });
        value["video"] = json!({ "width": summary.width, "height": summary.height, "container": summary.container });
        say!("{value}");
    } else {
        say!(
            "{}: {} ({} method, confidence {:.2}, extent {}, {} frames in {seconds:.1} s){}",
            file.display(),
            outcome.pattern,
            method.name(),
            outcome.confidence,
            outcome
                .extent
                .map_or("n/a".to_owned(), |e| format!("{e:.3}")),
            outcome.frames,
            outcome.reason.map_or(String::new(), |r| format!(": {r}")),
        );
        if let Some(w) = &outcome.waggle {
            let protocol = mission::waggle::Protocol::default();
            say!(
                "  waggle: bearing {:.1}° (± {:.1}), runs of {:.2} s (± {:.2}): a place {:.1} m away, {} runs",
                w.bearing_deg,
                w.bearing_spread_deg,
                w.run_seconds,
                w.run_seconds_spread,
                protocol.distance_for(w.run_seconds),
                w.runs_seen
            );
        }
    }
    Ok(())
}

/// The robust method's view, frame by frame, as a video (`--debug-dir`).
struct Overlay {
    path: std::path::PathBuf,
    writer: Option<VideoWriter>,
    picture: RgbImage,
}

impl Overlay {
    fn new(path: std::path::PathBuf) -> Self {
        Self {
            path,
            writer: None,
            picture: RgbImage::new(0, 0),
        }
    }

    fn add(&mut self, recognizer: &Recognizer) -> anyhow::Result<()> {
        if !recognizer.overlay(&mut self.picture) {
            return Ok(());
        }
        let writer = match &mut self.writer {
            Some(w) => w,
            None => self.writer.insert(
                VideoWriter::create(
                    &self.path,
                    Codec::H264 { bitrate: 3_000_000 },
                    self.picture.dimensions(),
                    30,
                )
                .with_context(|| format!("writing {}", self.path.display()))?,
            ),
        };
        writer
            .write(&self.picture)
            .with_context(|| format!("writing {}", self.path.display()))
    }

    fn finish(self) -> anyhow::Result<()> {
        if let Some(w) = self.writer {
            w.finish()
                .with_context(|| format!("writing {}", self.path.display()))?;
        }
        Ok(())
    }
}
