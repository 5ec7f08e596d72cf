//! The evaluation's tables: confusion matrices, sensitivity and precision per class
//! (beside the paper's own, where the condition is the paper's), the hard cases,
//! a reliability table for the robust method's confidence, and accuracy per
//! nuisance.

use std::collections::BTreeMap;
use std::fmt::Write;

use vision::{Method, Pattern};

use super::dataset::Attribute;
use super::{Trial, WaggleScore};
use crate::cli::Split;

/// The paper's confusion matrices (rows actual circle, rectangle, triangle;
/// columns predicted in the same order), Figure 14.
const PAPER_SIMULATION: [[u32; 3]; 3] = [[11, 1, 0], [1, 11, 0], [1, 0, 11]];
const PAPER_REAL: [[u32; 3]; 3] = [[11, 1, 0], [4, 8, 0], [0, 0, 12]];
const PAPER_ORDER: [Pattern; 3] = [Pattern::Circle, Pattern::Rectangle, Pattern::Triangle];
/// Rows and columns of every table (waggle only where a set has waggles).
pub const ORDER: [Pattern; 5] = [
    Pattern::Circle,
    Pattern::Rectangle,
    Pattern::Triangle,
    Pattern::None,
    Pattern::Waggle,
];

/// The classes a matrix has a count for, actual or predicted, in table order;
/// the four of the paper's experiment always.
pub fn classes(m: &Matrix) -> Vec<Pattern> {
    ORDER
        .into_iter()
        .filter(|&c| {
            c != Pattern::Waggle || m.iter().any(|(&(a, p), &n)| n > 0 && (a == c || p == c))
        })
        .collect()
}

/// What the run was.
#[derive(Debug, Clone)]
pub struct Header {
    pub split: Option<Split>,
    pub seed: Option<u64>,
    pub generator: Option<String>,
    pub seconds: f64,
    /// The robust method's (see `RobustConfig::detect_scale`).
    pub detect_scale: usize,
}

pub type Matrix = BTreeMap<(Pattern, Pattern), u32>;

pub fn confusion<'a>(trials: impl IntoIterator<Item = &'a Trial>, method: Method) -> Matrix {
    let mut m = Matrix::new();
    for t in trials {
        if let Some(v) = t.verdict(method) {
            *m.entry((t.actual, v.pattern)).or_default() += 1;
        }
    }
    m
}

/// One class's counts and rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scores {
    pub tp: u32,
    pub fp: u32,
    pub fn_: u32,
    pub tn: u32,
    pub sensitivity: f64,
    pub precision: f64,
}

pub fn scores(m: &Matrix, class: Pattern) -> Scores {
    let total: u32 = m.values().sum();
    let tp = m.get(&(class, class)).copied().unwrap_or(0);
    let count = |f: &dyn Fn(Pattern, Pattern) -> bool| -> u32 {
        m.iter()
            .filter(|((a, p), _)| f(*a, *p))
            .map(|(_, n)| n)
            .sum()
    };
    let fp = count(&|a, p| p == class && a != class);
    let fn_ = count(&|a, p| a == class && p != class);
    let ratio = |a: u32, b: u32| {
        if b == 0 {
            f64::NAN
        } else {
            f64::from(a) / f64::from(b)
        }
    };
    Scores {
        tp,
        fp,
        fn_,
        tn: total - tp - fp - fn_,
        sensitivity: ratio(tp, tp + fn_),
        precision: ratio(tp, tp + fp),
    }
}

fn paper_scores(matrix: &[[u32; 3]; 3], class: Pattern) -> Option<(f64, f64)> {
    let i = PAPER_ORDER.iter().position(|&c| c == class)?;
    let tp = matrix[i][i];
    let row: u32 = matrix[i].iter().sum();
    let col: u32 = matrix.iter().map(|r| r[i]).sum();
    Some((
        f64::from(tp) / f64::from(row),
        f64::from(tp) / f64::from(col),
    ))
}

fn accuracy<'a>(trials: impl IntoIterator<Item = &'a Trial>, method: Method) -> (usize, usize) {
    trials
        .into_iter()
        .filter_map(|t| t.verdict(method).map(|v| v.pattern == t.actual))
        .fold((0, 0), |(right, n), ok| (right + usize::from(ok), n + 1))
}

/// Confidence against correctness, in bins of 0.1 from 0.5 (below 0.5 joins the
/// first bin): (bins of (n, mean confidence, accuracy), expected calibration error).
pub fn reliability(trials: &[&Trial], method: Method) -> (Vec<(usize, f64, f64)>, f64) {
    let mut bins = vec![(0usize, 0.0f64, 0usize); 5];
    for t in trials {
        let Some(v) = t.verdict(method) else { continue };
        let b = (((v.confidence - 0.5) * 10.0).floor().max(0.0) as usize).min(4);
        bins[b].0 += 1;
        bins[b].1 += v.confidence;
        bins[b].2 += usize::from(v.pattern == t.actual);
    }
    let total = trials.len().max(1) as f64;
    let mut ece = 0.0;
    let rows = bins
        .into_iter()
        .map(|(n, conf, right)| {
            if n == 0 {
                return (0, f64::NAN, f64::NAN);
            }
            let (c, a) = (conf / n as f64, right as f64 / n as f64);
            ece += n as f64 / total * (a - c).abs();
            (n, c, a)
        })
        .collect();
    (rows, ece)
}

fn sets(trials: &[Trial]) -> Vec<&str> {
    let mut names: Vec<&str> = Vec::new();
    for t in trials {
        if !names.contains(&t.set.as_str()) {
            names.push(&t.set);
        }
    }
    names
}

fn paper_matrix(set: &str) -> Option<(&'static [[u32; 3]; 3], &'static str)> {
    match set {
        "simulation-like" => Some((&PAPER_SIMULATION, "Figure 14a, Table 1")),
        "real-like" => Some((&PAPER_REAL, "Figure 14b, Table 2")),
        _ => None,
    }
}

pub fn markdown(trials: &[Trial], methods: &[Method], header: &Header) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# MRoCS evaluation\n");
    match (header.split, header.seed) {
        (Some(split), Some(seed)) => {
            let _ = writeln!(
                s,
                "{} sequences, split `{}` ({}), seed {seed}; {:.0} s.\n",
                trials.len(),
                split.name(),
                match split {
                    Split::Test => "seeds nothing was tuned on",
                    Split::Dev => "development seeds: the ones to tune on",
                },
                header.seconds,
            );
        }
        _ => {
            let _ = writeln!(s, "{} videos; {:.0} s.\n", trials.len(), header.seconds);
        }
    }
    if let Some(g) = header.generator.as_deref().filter(|g| !g.is_empty()) {
        let _ = writeln!(s, "Made by: {g}\n");
    }
    if header.detect_scale != 1 {
        let _ = writeln!(
            s,
            "The robust method detected on frames reduced {} times each way \
             (`--detect-scale`; not the default).\n",
            header.detect_scale
        );
    }
    for set in sets(trials) {
        let these: Vec<&Trial> = trials.iter().filter(|t| t.set == set).collect();
        let paper = paper_matrix(set);
        match paper {
            Some((_, figure)) => {
                let _ = writeln!(s, "## {set} (paper: {figure})\n");
            }
            None => {
                let _ = writeln!(s, "## {set}\n");
            }
        }
        for &method in methods {
            method_section(&mut s, &these, method, paper.map(|(m, _)| m));
        }
        breakdown(&mut s, &these, methods);
    }
    let _ = writeln!(
        s,
        "The paper evaluated 12 flights per shape and had no `none` class; its numbers are \
         for its own simulator (tum_simulator) and its real flights."
    );
    s
}

fn method_section(
    s: &mut String,
    trials: &[&Trial],
    method: Method,
    paper: Option<&[[u32; 3]; 3]>,
) {
    let (right, n) = accuracy(trials.iter().copied(), method);
    let hard: Vec<&Trial> = trials.iter().copied().filter(|t| t.hard).collect();
    let _ = write!(
        s,
        "### {} method\n\naccuracy {:.2} ({right}/{n})",
        method.name(),
        right as f64 / n.max(1) as f64
    );
    if !hard.is_empty() {
        let (hr, hn) = accuracy(hard.iter().copied(), method);
        let _ = write!(
            s,
            "; on the hard cases {:.2} ({hr}/{hn})",
            hr as f64 / hn.max(1) as f64
        );
    }
    let _ = writeln!(s, "\n");
    let m = confusion(trials.iter().copied(), method);
    confusion_table(s, &m);
    scores_table(s, &m, paper, "");
    if !hard.is_empty() && hard.len() < trials.len() {
        scores_table(
            s,
            &confusion(hard.iter().copied(), method),
            None,
            "hard cases: ",
        );
    }
    if method == Method::Robust {
        let errors: Vec<_> = trials.iter().filter_map(|t| t.tracking).collect();
        let shapes: Vec<_> = trials
            .iter()
            .filter(|t| t.actual != Pattern::None)
            .filter_map(|t| t.tracking)
            .collect();
        if !shapes.is_empty() {
            let mean = shapes.iter().map(|e| e.within_10px).sum::<f64>() / shapes.len() as f64;
            let mut medians: Vec<f64> = errors
                .iter()
                .map(|e| e.median_px)
                .filter(|m| m.is_finite())
                .collect();
            medians.sort_by(f64::total_cmp);
            let _ = writeln!(
                s,
                "Tracking (shapes, against the true dancer in the stabilised view): the decided \
                 path was within 10 px of it in {:.0} % of the dancing frames on average; median \
                 error {:.1} px.\n",
                100.0 * mean,
                medians.get(medians.len() / 2).copied().unwrap_or(f64::NAN)
            );
        }
        let (bins, ece) = reliability(trials, method);
        let _ = writeln!(
            s,
            "Calibration (is a confidence of c right a fraction c of the time?): expected \
             calibration error {ece:.3}\n"
        );
        let _ = writeln!(s, "| confidence | sequences | mean confidence | accuracy |");
        let _ = writeln!(s, "|---|---|---|---|");
        for (i, (n, c, a)) in bins.iter().enumerate() {
            let lo = 0.5 + 0.1 * i as f64;
            let range = if i == 0 {
                "< 0.6".to_owned()
            } else {
                format!("{lo:.1}–{:.1}", lo + 0.1)
            };
            if *n == 0 {
                let _ = writeln!(s, "| {range} | 0 | | |");
            } else {
                let _ = writeln!(s, "| {range} | {n} | {c:.2} | {a:.2} |");
            }
        }
        let _ = writeln!(s);
        waggle_section(s, trials);
    }
}

/// The waggle dances' messages against their readings: how many were read, and
/// the bearing's and distance's errors over those.
fn waggle_section(s: &mut String, trials: &[&Trial]) {
    let scores: Vec<&WaggleScore> = trials.iter().filter_map(|t| t.waggle.as_ref()).collect();
    if scores.is_empty() {
        return;
    }
    let read: Vec<(f64, f64)> = scores
        .iter()
        .filter_map(|w| Some((w.bearing_error_deg?, w.distance_error?)))
        .collect();
    let _ = writeln!(
        s,
        "Waggle dances: {} of {} read as waggles with a message (runs seen: {}).\n",
        read.len(),
        scores.len(),
        mean(scores.iter().map(|w| w.runs_seen as f64))
            .map_or("—".into(), |m| format!("{m:.1} on average"))
    );
    if read.is_empty() {
        return;
    }
    let bearing: Vec<f64> = read.iter().map(|r| r.0).collect();
    let distance: Vec<f64> = read.iter().map(|r| r.1).collect();
    let (m, sd) = mean_and_sd(&bearing);
    let within = distance.iter().filter(|d| d.abs() <= 0.1).count();
    let _ = writeln!(
        s,
        "| | mean | standard deviation | 90th percentile of the size |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    let _ = writeln!(
        s,
        "| bearing error, degrees | {m:+.2} | {sd:.2} | {:.2} |",
        percentile(bearing.iter().map(|e| e.abs()), 0.9)
    );
    let (dm, dsd) = mean_and_sd(&distance);
    let _ = writeln!(
        s,
        "| distance error, share of the distance | {:+.1} % | {:.1} % | {:.1} % |",
        100.0 * dm,
        100.0 * dsd,
        100.0 * percentile(distance.iter().map(|e| e.abs()), 0.9)
    );
    let _ = writeln!(
        s,
        "\nDistance within ±10 %: {within} of {} read ({:.0} %).\n",
        read.len(),
        100.0 * within as f64 / read.len() as f64
    );
}

/// The mean and the (population) standard deviation of `values`; NaN for none.
fn mean_and_sd(values: &[f64]) -> (f64, f64) {
    let m = mean(values.iter().copied()).unwrap_or(f64::NAN);
    let var = values.iter().map(|e| (e - m).powi(2)).sum::<f64>() / values.len() as f64;
    (m, var.sqrt())
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The `q` quantile (nearest rank) of `values`.
fn percentile(values: impl Iterator<Item = f64>, q: f64) -> f64 {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n => v[((q * n as f64).ceil() as usize).clamp(1, n) - 1],
    }
}

fn confusion_table(s: &mut String, m: &Matrix) {
    let classes = classes(m);
    let names: Vec<&str> = classes.iter().map(|c| c.name()).collect();
    let _ = writeln!(s, "| actual \\ predicted | {} |", names.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(classes.len()));
    for &actual in &classes {
        let cells: Vec<String> = classes
            .iter()
            .map(|p| m.get(&(actual, *p)).copied().unwrap_or(0).to_string())
            .collect();
        let _ = writeln!(s, "| {actual} | {} |", cells.join(" | "));
    }
    let _ = writeln!(s);
}

fn scores_table(s: &mut String, m: &Matrix, paper: Option<&[[u32; 3]; 3]>, title: &str) {
    let paper_columns = if paper.is_some() {
        " paper sensitivity | paper precision |"
    } else {
        ""
    };
    let _ = writeln!(
        s,
        "| {title}class | TP | FP | FN | TN | sensitivity | precision |{paper_columns}"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|{}",
        if paper.is_some() { "---|---|" } else { "" }
    );
    for class in classes(m) {
        let c = scores(m, class);
        let mut row = format!(
            "| {class} | {} | {} | {} | {} | {:.2} | {:.2} |",
            c.tp, c.fp, c.fn_, c.tn, c.sensitivity, c.precision
        );
        if let Some(matrix) = paper {
            match paper_scores(matrix, class) {
                Some((a, b)) => {
                    let _ = write!(row, " {a:.2} | {b:.2} |");
                }
                None => row.push_str(" — | — |"),
            }
        }
        let _ = writeln!(s, "{row}");
    }
    let _ = writeln!(s);
}

/// Accuracy of both methods per value (or per third, for numbers) of every
/// nuisance that varies within the set.
fn breakdown(s: &mut String, trials: &[&Trial], methods: &[Method]) {
    let keys: std::collections::BTreeSet<&String> =
        trials.iter().flat_map(|t| t.attributes.keys()).collect();
    let mut rows = Vec::new();
    for key in keys {
        let with: Vec<(&Trial, &Attribute)> = trials
            .iter()
            .filter_map(|t| t.attributes.get(key).map(|a| (*t, a)))
            .collect();
        for (label, group) in groups(&with) {
            let mut row = format!("| {key} | {label} | {} |", group.len());
            for &m in methods {
                let (right, n) = accuracy(group.iter().copied(), m);
                let _ = write!(row, " {:.2} |", right as f64 / n.max(1) as f64);
            }
            rows.push(row);
        }
    }
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(s, "### accuracy by nuisance\n");
    let names: Vec<&str> = methods.iter().map(|m| m.name()).collect();
    let _ = writeln!(
        s,
        "| nuisance | value | sequences | {} |",
        names.join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|{}", "---|".repeat(methods.len()));
    for r in rows {
        let _ = writeln!(s, "{r}");
    }
    let _ = writeln!(s);
}

/// Trials grouped by an attribute: by value for flags and text, in three
/// equal-count ranges for numbers. Nothing when the attribute does not vary.
fn groups<'a>(with: &[(&'a Trial, &'a Attribute)]) -> Vec<(String, Vec<&'a Trial>)> {
    let numbers: Option<Vec<(f64, &Trial)>> = with
        .iter()
        .map(|(t, a)| match a {
            Attribute::Number(x) => Some((*x, *t)),
            _ => None,
        })
        .collect();
    if let Some(mut numbers) = numbers {
        numbers.sort_by(|a, b| a.0.total_cmp(&b.0));
        if numbers.len() < 3 || numbers[0].0 == numbers[numbers.len() - 1].0 {
            return Vec::new();
        }
        let n = numbers.len();
        return (0..3)
            .map(|k| {
                let part = &numbers[k * n / 3..(k + 1) * n / 3];
                (
                    format!("{:.2}–{:.2}", part[0].0, part[part.len() - 1].0),
                    part.iter().map(|(_, t)| *t).collect(),
                )
            })
            .filter(|(_, g): &(String, Vec<&Trial>)| !g.is_empty())
            .collect();
    }
    let mut by: BTreeMap<String, Vec<&Trial>> = BTreeMap::new();
    for (t, a) in with {
        let label = match a {
            Attribute::Flag(b) => b.to_string(),
            Attribute::Text(x) => x.clone(),
            Attribute::Number(x) => format!("{x}"),
        };
        by.entry(label).or_default().push(*t);
    }
    if by.len() < 2 {
        return Vec::new();
    }
    by.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::eval::Verdict;

    fn trial(actual: Pattern, robust: Pattern, confidence: f64) -> Trial {
        let verdict = |pattern| Verdict {
            pattern,
            confidence,
            margin: None,
            extent: None,
            reason: None,
            features: None,
            candidates: Vec::new(),
            waggle: None,
        };
        Trial {
            set: "s".into(),
            actual,
            kind: String::new(),
            seed: None,
            file: None,
            truth: None,
            hard: false,
            attributes: BTreeMap::new(),
            paper: Some(verdict(Pattern::None)),
            robust: Some(verdict(robust)),
            frames: 1,
            tracking: None,
            waggle: None,
        }
    }

    #[test]
    fn scores_follow_the_paper_definitions() {
        let trials = [
            trial(Pattern::Circle, Pattern::Circle, 0.9),
            trial(Pattern::Circle, Pattern::Rectangle, 0.9),
            trial(Pattern::Rectangle, Pattern::Rectangle, 0.9),
            trial(Pattern::None, Pattern::Circle, 0.9),
        ];
        let m = confusion(&trials, Method::Robust);
        let c = scores(&m, Pattern::Circle);
        assert_eq!((c.tp, c.fp, c.fn_, c.tn), (1, 1, 1, 1));
        assert_eq!((c.sensitivity, c.precision), (0.5, 0.5));
        // The paper's Table 1 from its Figure 14a.
        let (sens, prec) = paper_scores(&PAPER_SIMULATION, Pattern::Circle).unwrap();
        assert!((sens - 11.0 / 12.0).abs() < 1e-9 && (prec - 11.0 / 13.0).abs() < 1e-9);
    }

    #[test]
    fn reliability_of_an_honest_and_an_overconfident_method() {
        // Right 3 times in 4 at a confidence of 0.75: calibrated.
        let honest: Vec<Trial> = (0..4)
            .map(|i| {
                trial(
                    Pattern::Circle,
                    if i == 0 {
                        Pattern::None
                    } else {
                        Pattern::Circle
                    },
                    0.75,
                )
            })
            .collect();
        let refs: Vec<&Trial> = honest.iter().collect();
        let (bins, ece) = reliability(&refs, Method::Robust);
        assert_eq!(bins[2].0, 4);
        assert!(ece < 1e-9, "{ece}");
        // Always sure, right half the time.
        let sure: Vec<Trial> = (0..4)
            .map(|i| {
                trial(
                    Pattern::Circle,
                    if i % 2 == 0 {
                        Pattern::None
                    } else {
                        Pattern::Circle
                    },
                    1.0,
                )
            })
            .collect();
        let refs: Vec<&Trial> = sure.iter().collect();
        let (_, ece) = reliability(&refs, Method::Robust);
        assert!((ece - 0.5).abs() < 1e-9, "{ece}");
    }

    #[test]
    fn numbers_split_in_thirds_and_constants_do_not() {
        let t: Vec<Trial> = (0..6)
            .map(|_| trial(Pattern::Circle, Pattern::Circle, 0.9))
            .collect();
        let values: Vec<Attribute> = (0..6).map(|i| Attribute::Number(f64::from(i))).collect();
        let with: Vec<(&Trial, &Attribute)> = t.iter().zip(&values).collect();
        let g = groups(&with);
        assert_eq!(g.len(), 3);
        assert_eq!(g[0].0, "0.00–1.00");
        let same = Attribute::Text("indoor".into());
        let with: Vec<(&Trial, &Attribute)> = t.iter().map(|t| (t, &same)).collect();
        assert!(groups(&with).is_empty());
    }
}
