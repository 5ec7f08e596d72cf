//! What the live dashboard costs, on the real thing: `mrocs demo --ui` (release
//! build) flying one pattern against its simulator, once with no browser, once
//! with one headless-Chromium tab on the dashboard and once with three. For
//! each run:
//! - the demo process's CPU (user + system) per second of wall time, and its
//!   ratio to the run without a browser;
//! - frame-to-screen latency: from a picture decoded in the daemon to the
//!   browser's next animation frame after drawing it, p50 and p99 over every
//!   picture each tab showed (one clock: both on this machine);
//! - the demo's recognition (pattern and confidence), which must not change.
//!
//! ```text
//! dashboard_cost [PATTERN [SCREENSHOT.png]]
//! ```
//!
//! It needs `target/release/mrocs` and prints JSON. Given a path, the one-tab
//! run saves the page there mid-dance.

#![allow(clippy::unwrap_used)]

#[path = "../../../tests/common/browser.rs"]
mod browser;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use browser::Browser;
use mrocs_bench::{cpu_seconds, round3};
use serde_json::{Value, json};

fn main() {
    let pattern = std::env::args().nth(1).unwrap_or_else(|| "triangle".into());
    let screenshot = std::env::args().nth(2).map(PathBuf::from);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mrocs = root.join("target/release/mrocs");
    assert!(
        mrocs.is_file(),
        "build it first: cargo build --release -p mrocs"
    );
    let out = std::env::temp_dir().join(format!("mrocs-dashboard-cost-{}", std::process::id()));
    let mut runs = Vec::new();
    for (i, tabs) in [0usize, 1, 3].into_iter().enumerate() {
        eprintln!("dashboard_cost: {pattern} with {tabs} tab(s)");
        let shot = screenshot.as_deref().filter(|_| tabs == 1);
        runs.push(fly(&mrocs, &out, &pattern, tabs, i, shot));
    }
    let _ = std::fs::remove_dir_all(&out);
    let base = runs[0]["cpu_per_second"].as_f64().unwrap();
    for run in &mut runs {
        let cpu = run["cpu_per_second"].as_f64().unwrap();
        run["cpu_ratio"] = json!(round3(cpu / base));
    }
    println!("{}", json!({ "pattern": pattern, "runs": runs }));
}

/// One demo with `tabs` dashboard tabs open from start to end.
fn fly(
    mrocs: &Path,
    out: &Path,
    pattern: &str,
    tabs: usize,
    lane: usize,
    mut screenshot: Option<&Path>,
) -> Value {
    let mut child = Command::new(mrocs)
        .args(["demo", "--json", "--ui", "--ui-addr", "127.0.0.1:0"])
        .args(["--pattern", pattern])
        // Its own loopback block, away from a `mrocs sim` the user runs.
        .args(["--addr", &format!("127.77.{}.2", 10 + lane)])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    stderr.read_line(&mut first).unwrap();
    let url = first
        .trim()
        .strip_prefix("mrocs demo: the dashboard is on ")
        .unwrap()
        .to_owned();
    let drain = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap_or_default());
    let started = Instant::now();
    let cpu_start = cpu_seconds(pid);
    let browser = (tabs > 0).then(|| {
        let browser = Browser::start();
        browser.open(&url);
        for _ in 1..tabs {
            browser.new_tab(&url);
        }
        browser
    });
    // Sample the CPU until the demo exits (the last sample before it does).
    let mut cpu_end = cpu_start;
    let mut wall = 0.0;
    let mut latencies = Vec::new();
    let mut pictures = 0;
    loop {
        if let Some(c) = cpu_seconds(pid) {
            cpu_end = Some(c);
            wall = started.elapsed().as_secs_f64();
        }
        if let Some(browser) = &browser {
            // Each tab's pictures so far (kept by the page, the last 1000).
            if let Ok(l) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                browser.run("return [window.mrocs.eye.latencies, window.mrocs.eye.frames]")
            })) {
                latencies = l[0].as_array().cloned().unwrap_or_default();
                pictures = l[1].as_u64().unwrap_or(0);
            }
            // Mid-dance: the recogniser's picture, its tracks and its verdict.
            let decided = "return window.mrocs.eye.recogniser > 330 && \
                           document.getElementById('eye-stats').textContent.startsWith('recogniser')";
            if let Some(path) = screenshot.filter(|_| browser.run(decided) == json!(true)) {
                browser.screenshot(path);
                screenshot = None;
            }
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    drop(browser);
    let output = child.wait_with_output().unwrap();
    let _ = drain.join();
    let summary: Value = serde_json::from_slice(&output.stdout).unwrap_or(Value::Null);
    let mut ms: Vec<f64> = latencies.iter().filter_map(Value::as_f64).collect();
    ms.sort_by(f64::total_cmp);
    let q = |f: f64| {
        ms.get(((ms.len() as f64 * f) as usize).min(ms.len().saturating_sub(1)))
            .copied()
    };
    let cpu = cpu_end.unwrap_or(0.0) - cpu_start.unwrap_or(0.0);
    json!({
        "tabs": tabs,
        "seconds": round3(wall),
        "cpu_seconds": round3(cpu),
        "cpu_per_second": round3(cpu / wall),
        "pictures_in_last_tab": pictures,
        "pictures_per_second": round3(pictures as f64 / wall),
        "latency_ms_p50": q(0.5).map(round3),
        "latency_ms_p99": q(0.99).map(round3),
        "recognized": summary["rounds"].as_array().map(|r| r.iter()
            .map(|r| json!({ "sent": r["sent"], "recognized": r["recognized"], "confidence": r["confidence"] }))
            .collect::<Vec<_>>()),
    })
}
