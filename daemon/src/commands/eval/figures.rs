//! The evaluation's figures: confusion matrices as heat maps, and Figure 13's
//! Extent plot for the paper's two conditions.

use std::path::Path;

use anyhow::Context;
use image::{Rgb, RgbImage};
use vision::{Method, Pattern};

use super::Trial;
use super::report::{Matrix, classes, confusion};

/// `confusion-{method}-{set}.png` for every set, and `extent.png` when the paper's
/// conditions were run.
pub fn write_all(out: &Path, trials: &[Trial], methods: &[Method]) -> anyhow::Result<()> {
    let mut sets: Vec<&str> = Vec::new();
    for t in trials {
        if !sets.contains(&t.set.as_str()) {
            sets.push(&t.set);
        }
    }
    for set in &sets {
        for &method in methods {
            let m = confusion(trials.iter().filter(|t| t.set == *set), method);
            let name = format!("confusion-{}-{set}.png", method.name());
            confusion_image(&m)
                .save(out.join(&name))
                .with_context(|| format!("writing {name}"))?;
        }
    }
    let paper_sets = ["simulation-like", "real-like"];
    if methods.contains(&Method::Paper) && sets.iter().any(|s| paper_sets.contains(s)) {
        extent_plot(trials, &paper_sets)
            .save(out.join("extent.png"))
            .context("writing extent.png")?;
    }
    Ok(())
}

/// Class colours for the figures.
fn colour(p: Pattern) -> Rgb<u8> {
    match p {
        Pattern::Triangle => Rgb([230, 90, 40]),
        Pattern::Circle => Rgb([40, 150, 230]),
        Pattern::Rectangle => Rgb([70, 190, 80]),
        Pattern::None => Rgb([150, 150, 150]),
        Pattern::Waggle => Rgb([200, 160, 30]),
    }
}

/// A confusion matrix as a heat map: rows actual, columns predicted (circle,
/// rectangle, triangle, none, and waggle where the set has it), the diagonal
/// tinted green, errors red.
fn confusion_image(m: &Matrix) -> RgbImage {
    let cell = 60u32;
    let classes = classes(m);
    let side = cell * classes.len() as u32 + 2;
    let mut img = RgbImage::from_pixel(side, side, Rgb([255, 255, 255]));
    for (i, a) in classes.iter().enumerate() {
        let row_total: u32 = classes
            .iter()
            .map(|p| m.get(&(*a, *p)).copied().unwrap_or(0))
            .sum();
        for (j, p) in classes.iter().enumerate() {
            let n = m.get(&(*a, *p)).copied().unwrap_or(0);
            let share = if row_total == 0 {
                0.0
            } else {
                f64::from(n) / f64::from(row_total)
            };
            let c = if i == j { [40, 160, 60] } else { [200, 50, 40] };
            let fill = Rgb(c.map(|v| (255.0 - (255.0 - f64::from(v)) * share) as u8));
            for y in 1..cell {
                for x in 1..cell {
                    img.put_pixel(j as u32 * cell + x, i as u32 * cell + y, fill);
                }
            }
        }
    }
    img
}

/// Figure 13's style: each sequence's Extent (paper method) as a dot, coloured by
/// its actual class, against the paper's threshold bands; one panel per set.
fn extent_plot(trials: &[Trial], sets: &[&str]) -> RgbImage {
    let (w, h) = (800u32, 400u32);
    let panel = w / sets.len() as u32;
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let y_of = |e: f64| (f64::from(h - 20) * (1.0 - e.clamp(0.0, 1.1) / 1.1)) as u32 + 10;
    // Threshold bands: triangle 0.45–0.65, circle 0.65–0.82, rectangle 0.82–1.0.
    for (lo, hi, p) in [
        (0.45, 0.65, Pattern::Triangle),
        (0.65, 0.82, Pattern::Circle),
        (0.82, 1.0, Pattern::Rectangle),
    ] {
        let c = colour(p).0.map(|v| (255 - (255 - u32::from(v)) / 6) as u8);
        for y in y_of(hi)..y_of(lo) {
            for x in 0..w {
                img.put_pixel(x, y, Rgb(c));
            }
        }
    }
    for x in 0..w {
        img.put_pixel(x, y_of(0.0), Rgb([0, 0, 0]));
    }
    for (k, set) in sets.iter().enumerate() {
        if k > 0 {
            for y in 0..h {
                img.put_pixel(k as u32 * panel, y, Rgb([0, 0, 0]));
            }
        }
        let these: Vec<&Trial> = trials.iter().filter(|t| t.set == *set).collect();
        for (i, t) in these.iter().enumerate() {
            let Some(e) = t.paper.as_ref().and_then(|v| v.extent) else {
                continue;
            };
            let x = k as u32 * panel + 10 + (i as u32 * (panel - 20)) / these.len().max(1) as u32;
            let y = y_of(e);
            for dy in 0..7u32 {
                for dx in 0..7u32 {
                    let (px, py) = ((x + dx).saturating_sub(3), (y + dy).saturating_sub(3));
                    if px < w && py < h {
                        img.put_pixel(px, py, colour(t.actual));
                    }
                }
            }
        }
    }
    img
}
