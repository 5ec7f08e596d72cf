//! `mrocs recognize FILE [--method paper|robust] [--json] [--debug-dir DIR]`.

use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use image::{GrayImage, Luma};
use serde_json::json;
use vision::region::fill_holes;
use vision::{Method, Recognizer};

use crate::media;

pub fn run(
    file: &Path,
    method: &str,
    as_json: bool,
    debug_dir: Option<&Path>,
) -> anyhow::Result<()> {
    let method: Method = method.parse().map_err(anyhow::Error::msg)?;
    let mut recognizer = Recognizer::new(method);
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {msg} {pos} frames ({per_sec})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        );
        bar.set_message(format!("recognising {}", file.display()));
        bar
    });
    let start = Instant::now();
    let summary = media::decode_file(file, |frame| {
        recognizer.push(&frame.image);
        if let Some(bar) = &progress {
            bar.inc(1);
        }
        Ok(())
    })?;
    let seconds = start.elapsed().as_secs_f64();
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    let outcome = recognizer.outcome();
    if let Some(dir) = debug_dir {
        write_debug(dir, &recognizer)
            .with_context(|| format!("writing debug images to {}", dir.display()))?;
    }
    if as_json {
        let mut value = serde_json::to_value(&outcome)?;
        value["features"] = json!({ "extent": outcome.extent, "trajectory": outcome.trajectory });
        value["timing"] = json!({
            "seconds": seconds,
            "fps": outcome.frames as f64 / seconds.max(1e-9),
        });
        value["video"] = json!({ "width": summary.width, "height": summary.height, "container": summary.container });
        println!("{value}");
    } else {
        println!(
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
    }
    Ok(())
}

/// The paper's Figures 11 and 12 (fused mask, filled shape) and the track.
fn write_debug(dir: &Path, recognizer: &Recognizer) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    let Some(fused) = recognizer.fused() else {
        return Ok(());
    };
    fused.to_image().save(dir.join("fused.png"))?;
    fill_holes(fused).to_image().save(dir.join("filled.png"))?;
    let mut track = GrayImage::new(fused.width() as u32, fused.height() as u32);
    for p in recognizer.track() {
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
