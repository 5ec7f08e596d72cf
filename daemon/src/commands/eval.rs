//! `mrocs eval [--out DIR]`: the paper's experiment (Figure 14, Tables 1 and 2),
//! reproduced on rendered flights, for both methods, with the paper's numbers.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::sync::Mutex;

use anyhow::Context;
use image::{Rgb, RgbImage};
use serde::Serialize;
use sim::dance::{Dance, DanceSpec, render_dance};
use vision::{Method, Pattern, Recognizer};

use crate::cli::EvalArgs;

/// The two conditions of the paper's experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
enum Condition {
    SimulationLike,
    RealLike,
}

impl Condition {
    fn title(self) -> &'static str {
        match self {
            Self::SimulationLike => "simulation-like",
            Self::RealLike => "real-like",
        }
    }
}

/// One rendered sequence and what each method made of it.
#[derive(Debug, Clone, Serialize)]
struct Trial {
    condition: Condition,
    actual: Pattern,
    dance: String,
    seed: u64,
    paper: Pattern,
    paper_extent: Option<f64>,
    robust: Pattern,
    robust_confidence: f64,
    /// Why the robust method said `none`, and the features it decided on.
    robust_reason: Option<&'static str>,
    robust_features: Option<vision::trajectory::Features>,
    frames: u64,
}

/// The paper's confusion matrices (rows actual circle, rectangle, triangle;
/// columns predicted in the same order), Figure 14.
const PAPER_SIMULATION: [[u32; 3]; 3] = [[11, 1, 0], [1, 11, 0], [1, 0, 11]];
const PAPER_REAL: [[u32; 3]; 3] = [[11, 1, 0], [4, 8, 0], [0, 0, 12]];
const PAPER_ORDER: [Pattern; 3] = [Pattern::Circle, Pattern::Rectangle, Pattern::Triangle];

fn dance_for(actual: Pattern, i: usize) -> Dance {
    match actual {
        Pattern::Triangle => Dance::Triangle,
        Pattern::Circle => Dance::Circle,
        Pattern::Rectangle => Dance::Rectangle,
        Pattern::None => Dance::NONE[i % Dance::NONE.len()],
    }
}

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let (width, height) = parse_size(&args.size)?;
    let mut jobs = Vec::new();
    for condition in [Condition::SimulationLike, Condition::RealLike] {
        for actual in Pattern::ALL {
            for i in 0..args.per_class {
                let seed = args
                    .seed
                    .wrapping_add((i as u64) << 8 | actual as u64 | (condition as u64) << 4);
                jobs.push((condition, actual, dance_for(actual, i), seed));
            }
        }
    }
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(jobs.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} sequences {msg} ({eta})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    if progress.is_none() {
        eprintln!(
            "evaluating {} rendered sequences at {width}x{height}",
            jobs.len()
        );
    }
    let queue = Mutex::new(jobs.into_iter());
    let trials = Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(4);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    let Some((condition, actual, dance, seed)) =
                        queue.lock().ok().and_then(|mut q| q.next())
                    else {
                        return;
                    };
                    let trial = run_trial(condition, actual, dance, seed, width, height);
                    if let Some(bar) = &progress {
                        bar.set_message(format!("{} {}", condition.title(), actual));
                        bar.inc(1);
                    }
                    if let Ok(mut t) = trials.lock() {
                        t.push(trial);
                    }
                }
            });
        }
    });
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    let mut trials = trials.into_inner().unwrap_or_default();
    trials.sort_by_key(|t| (t.condition, t.actual, t.seed));
    let report = report(&trials);
    print!("{report}");
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        std::fs::write(out.join("results.md"), &report)?;
        std::fs::write(
            out.join("trials.json"),
            serde_json::to_string_pretty(&trials)?,
        )?;
        for condition in [Condition::SimulationLike, Condition::RealLike] {
            for method in [Method::Paper, Method::Robust] {
                let m = confusion(&trials, condition, method);
                let name = format!("confusion-{}-{}.png", method.name(), condition.title());
                confusion_image(&m)
                    .save(out.join(&name))
                    .with_context(|| format!("writing {name}"))?;
            }
        }
        extent_plot(&trials)
            .save(out.join("extent.png"))
            .context("writing extent.png")?;
        println!("figures and tables written to {}", out.display());
    }
    Ok(())
}

fn parse_size(text: &str) -> anyhow::Result<(u32, u32)> {
    let (w, h) = text
        .split_once('x')
        .context("--size is WIDTHxHEIGHT, e.g. 320x180")?;
    let (w, h): (u32, u32) = (w.parse()?, h.parse()?);
    anyhow::ensure!(
        (64..=1280).contains(&w) && (36..=720).contains(&h),
        "--size {text} is out of range"
    );
    Ok((w, h))
}

fn run_trial(
    condition: Condition,
    actual: Pattern,
    dance: Dance,
    seed: u64,
    width: u32,
    height: u32,
) -> Trial {
    let spec = match condition {
        Condition::SimulationLike => DanceSpec::simulation_like(dance, seed),
        Condition::RealLike => DanceSpec::real_like(dance, seed),
    };
    let mut paper = Recognizer::new(Method::Paper);
    let mut robust = Recognizer::new(Method::Robust);
    render_dance(&spec, width, height, |frame| {
        paper.push(frame);
        robust.push(frame);
    });
    let (p, r) = (paper.outcome(), robust.outcome());
    Trial {
        condition,
        actual,
        dance: format!("{dance:?}").to_lowercase(),
        seed,
        paper: p.pattern,
        paper_extent: p.extent,
        robust: r.pattern,
        robust_confidence: r.confidence,
        robust_reason: r.reason,
        robust_features: r.trajectory,
        frames: r.frames,
    }
}

type Matrix = BTreeMap<(Pattern, Pattern), u32>;

fn confusion(trials: &[Trial], condition: Condition, method: Method) -> Matrix {
    let mut m = Matrix::new();
    for t in trials.iter().filter(|t| t.condition == condition) {
        let predicted = match method {
            Method::Paper => t.paper,
            Method::Robust => t.robust,
        };
        *m.entry((t.actual, predicted)).or_default() += 1;
    }
    m
}

/// TP, FP, FN, TN, sensitivity, precision for one class.
fn scores(m: &Matrix, class: Pattern) -> (u32, u32, u32, u32, f64, f64) {
    let total: u32 = m.values().sum();
    let tp = m.get(&(class, class)).copied().unwrap_or(0);
    let fp: u32 = m
        .iter()
        .filter(|((a, p), _)| *p == class && *a != class)
        .map(|(_, n)| n)
        .sum();
    let fn_: u32 = m
        .iter()
        .filter(|((a, p), _)| *a == class && *p != class)
        .map(|(_, n)| n)
        .sum();
    let tn = total - tp - fp - fn_;
    let ratio = |a: u32, b: u32| {
        if b == 0 {
            f64::NAN
        } else {
            f64::from(a) / f64::from(b)
        }
    };
    (tp, fp, fn_, tn, ratio(tp, tp + fn_), ratio(tp, tp + fp))
}

fn paper_scores(matrix: &[[u32; 3]; 3], class: Pattern) -> (f64, f64) {
    let i = PAPER_ORDER.iter().position(|&c| c == class).unwrap_or(0);
    let tp = matrix[i][i];
    let row: u32 = matrix[i].iter().sum();
    let col: u32 = matrix.iter().map(|r| r[i]).sum();
    (
        f64::from(tp) / f64::from(row),
        f64::from(tp) / f64::from(col),
    )
}

fn report(trials: &[Trial]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let per_class = trials
        .iter()
        .filter(|t| t.condition == Condition::SimulationLike && t.actual == Pattern::Circle)
        .count();
    let _ = writeln!(
        s,
        "# MRoCS evaluation: {per_class} sequences per class and condition\n"
    );
    for condition in [Condition::SimulationLike, Condition::RealLike] {
        let paper_matrix = match condition {
            Condition::SimulationLike => &PAPER_SIMULATION,
            Condition::RealLike => &PAPER_REAL,
        };
        let _ = writeln!(
            s,
            "## {} (paper: {})\n",
            condition.title(),
            match condition {
                Condition::SimulationLike => "Figure 14a, Table 1",
                Condition::RealLike => "Figure 14b, Table 2",
            }
        );
        for method in [Method::Paper, Method::Robust] {
            let m = confusion(trials, condition, method);
            let _ = writeln!(
                s,
                "### {} method: confusion (rows actual, columns predicted)\n",
                method.name()
            );
            let _ = writeln!(
                s,
                "| actual \\ predicted | circle | rectangle | triangle | none |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|");
            for actual in [
                Pattern::Circle,
                Pattern::Rectangle,
                Pattern::Triangle,
                Pattern::None,
            ] {
                let cells: Vec<String> = [
                    Pattern::Circle,
                    Pattern::Rectangle,
                    Pattern::Triangle,
                    Pattern::None,
                ]
                .iter()
                .map(|p| m.get(&(actual, *p)).copied().unwrap_or(0).to_string())
                .collect();
                let _ = writeln!(s, "| {actual} | {} |", cells.join(" | "));
            }
            let _ = writeln!(
                s,
                "\n| class | TP | FP | FN | TN | sensitivity | precision | paper sensitivity | paper precision |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
            for class in [
                Pattern::Circle,
                Pattern::Rectangle,
                Pattern::Triangle,
                Pattern::None,
            ] {
                let (tp, fp, fn_, tn, sens, prec) = scores(&m, class);
                let (ps, pp) = if class == Pattern::None {
                    ("—".to_owned(), "—".to_owned())
                } else {
                    let (a, b) = paper_scores(paper_matrix, class);
                    (format!("{a:.2}"), format!("{b:.2}"))
                };
                let _ = writeln!(
                    s,
                    "| {class} | {tp} | {fp} | {fn_} | {tn} | {sens:.2} | {prec:.2} | {ps} | {pp} |"
                );
            }
            let _ = writeln!(s);
        }
    }
    let _ = writeln!(
        s,
        "The paper evaluated 12 flights per shape and had no `none` class; its numbers are \
         for its own simulator (tum_simulator) and its real flights."
    );
    s
}

/// Class colours for the figures.
fn colour(p: Pattern) -> Rgb<u8> {
    match p {
        Pattern::Triangle => Rgb([230, 90, 40]),
        Pattern::Circle => Rgb([40, 150, 230]),
        Pattern::Rectangle => Rgb([70, 190, 80]),
        Pattern::None => Rgb([150, 150, 150]),
    }
}

/// A confusion matrix as a heat map: rows actual, columns predicted (circle,
/// rectangle, triangle, none), the diagonal tinted green, errors red.
fn confusion_image(m: &Matrix) -> RgbImage {
    let order = [
        Pattern::Circle,
        Pattern::Rectangle,
        Pattern::Triangle,
        Pattern::None,
    ];
    let cell = 60u32;
    let mut img = RgbImage::from_pixel(cell * 4 + 2, cell * 4 + 2, Rgb([255, 255, 255]));
    for (i, a) in order.iter().enumerate() {
        let row_total: u32 = order
            .iter()
            .map(|p| m.get(&(*a, *p)).copied().unwrap_or(0))
            .sum();
        for (j, p) in order.iter().enumerate() {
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
/// its actual class, against the paper's threshold bands; simulation-like on the
/// left half, real-like on the right.
fn extent_plot(trials: &[Trial]) -> RgbImage {
    let (w, h) = (800u32, 400u32);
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
    for y in 0..h {
        img.put_pixel(w / 2, y, Rgb([0, 0, 0]));
    }
    for (half, condition) in [Condition::SimulationLike, Condition::RealLike]
        .into_iter()
        .enumerate()
    {
        let these: Vec<&Trial> = trials.iter().filter(|t| t.condition == condition).collect();
        for (k, t) in these.iter().enumerate() {
            let Some(e) = t.paper_extent else { continue };
            let x =
                half as u32 * w / 2 + 10 + (k as u32 * (w / 2 - 20)) / these.len().max(1) as u32;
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
