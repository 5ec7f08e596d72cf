//! `mrocs recognize FILE [--method paper|robust] [--json] [--debug-dir DIR]`.

use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use vision::{Method, Recognizer};

use crate::media;
use crate::service::report::write_debug_images;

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
        write_debug_images(dir, &recognizer)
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
