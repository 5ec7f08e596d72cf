//! `mrocs video decode FILE --out DIR [--json]`.

use crate::commands::say;
use std::path::Path;

use anyhow::Context;

use crate::media;

pub fn decode(file: &Path, out: &Path, as_json: bool) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut written = 0u64;
    let summary = media::decode_file(file, |frame: &ardrone::video::VideoFrame| {
        written += 1;
        let path = out.join(format!("frame-{written:06}.png"));
        frame
            .image
            .save(&path)
            .with_context(|| format!("cannot write {}", path.display()))
    })?;
    if as_json {
        say!("{}", serde_json::to_string(&summary)?);
    } else {
        say!(
            "{}: {} frames of {}x{} ({}) written to {}{}",
            file.display(),
            summary.frames_decoded,
            summary.width,
            summary.height,
            summary.container,
            out.display(),
            match summary.skipped_before_keyframe {
                0 => String::new(),
                n => format!("; {n} frames before the first keyframe skipped"),
            }
        );
    }
    Ok(())
}
