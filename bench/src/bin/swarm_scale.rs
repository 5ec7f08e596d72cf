//! How many drones and watched video streams one ground laptop holds: a
//! release `mrocs daemon` child process connected to ten simulated drones
//! (served by this process, so its CPU is the simulator's), first idle, then
//! flying a triangle to 1, 2, 3 and 4 followers watching live at once, then
//! that four-follower mission beside a second on disjoint drones (five
//! streams). For each phase:
//! - the daemon's CPU (user + system) per second of wall time, and the
//!   simulator's (rendering and encoding each watched camera);
//! - each follower's reading and the frames its recogniser skipped;
//! - the longest gap between two AT datagrams any flying drone saw, and how
//!   many gaps were over 50 ms (the driver sends every 30 ms); and the same
//!   where the daemon sent them (its status), to tell whose the gap was.
//!
//! ```text
//! swarm_scale
//! ```
//!
//! It needs `target/release/mrocs` and prints JSON; the runs' reports are
//! kept in a folder under the temporary directory, named in the JSON.

#![allow(clippy::unwrap_used)]

use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mrocs_bench::{cpu_seconds, round3};
use serde_json::{Value, json};
use sim::render::Environment;
use sim::{FLEET_LAYOUT, SimConfig, Simulator, fleet_start};

const DRONES: usize = 10;
/// Its own loopback block, away from a `mrocs sim` the user runs.
const FIRST: Ipv4Addr = Ipv4Addr::new(127, 79, 0, 2);
const NAMES: [&str; DRONES] = [
    "forager",
    "follower",
    "watcher-east",
    "watcher-west",
    "relay-2",
    "relay-3",
    "rival",
    "drone-7",
    "drone-8",
    "drone-9",
];
/// The followers of the watching missions, in the order they are added.
const WATCHERS: [&str; 4] = ["follower", "watcher-east", "watcher-west", "drone-7"];

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mrocs = root.join("target/release/mrocs");
    assert!(
        mrocs.is_file(),
        "build it first: cargo build --release -p mrocs"
    );
    assert_eq!(FLEET_LAYOUT.len(), 7);
    let out = std::env::temp_dir().join(format!("mrocs-swarm-scale-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    // The simulator's tasks run on this runtime's workers; the phases are
    // driven from this thread, which only waits and asks.
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let sim = runtime
        .block_on(Simulator::start(SimConfig::fleet(
            DRONES,
            FIRST,
            Environment::Indoor,
            11,
        )))
        .unwrap();
    let file = out.join("scale.toml");
    std::fs::write(&file, config(&out.join("reports"))).unwrap();
    let mut daemon = Command::new(&mrocs)
        .args(["daemon", "--config"])
        .arg(&file)
        .stdout(Stdio::null())
        // Kept: its warnings say when and where a tick went out late.
        .stderr(std::fs::File::create(out.join("daemon.log")).unwrap())
        .spawn()
        .unwrap();
    let api = format!("{FIRST}:7411");
    let status = || json_of(&mrocs, &["status", "--json", "--api", &api]);
    wait_until(Duration::from_secs(30), || {
        status()["drones"]
            .as_array()
            .is_some_and(|d| d.iter().all(|d| d["link"] == "up"))
    });

    let mut phases = Vec::new();
    eprintln!("swarm_scale: idle, {DRONES} drones connected");
    let meter = Meter::start(&daemon, &sim);
    std::thread::sleep(Duration::from_secs(20));
    let mut idle = meter.stop(&daemon, &sim);
    idle["phase"] = json!("idle");
    idle["per_connected_drone_cpu"] =
        json!(round3(idle["daemon_cpu"].as_f64().unwrap() / DRONES as f64));
    phases.push(idle);
    for k in 1..=WATCHERS.len() {
        eprintln!("swarm_scale: one forager, {k} follower(s) watching");
        phases.push(fly(&mrocs, &api, &daemon, &sim, &[&format!("watch{k}")]));
    }
    eprintln!("swarm_scale: four followers beside a second mission (five streams)");
    phases.push(fly(&mrocs, &api, &daemon, &sim, &["watch4", "beside"]));

    let _ = Command::new("kill")
        .args(["-TERM", &daemon.id().to_string()])
        .status();
    let _ = daemon.wait();
    drop(sim);
    drop(runtime);
    // What one more watched stream costs: the slope over the one-mission runs.
    let cost = |key: &str| {
        let one = phases[1][key].as_f64().unwrap();
        let four = phases[4][key].as_f64().unwrap();
        round3((four - one) / 3.0)
    };
    println!(
        "{}",
        json!({
            "drones": DRONES,
            "daemon_cpu_per_watched_stream": cost("daemon_cpu"),
            "sim_cpu_per_watched_stream": cost("sim_cpu"),
            // Kept, to look into a reading: each run's report.
            "reports": out.join("reports"),
            "phases": phases,
        })
    );
}

/// Flies `missions` at once; the phase's figures once all have ended.
fn fly(mrocs: &Path, api: &str, daemon: &Child, sim: &Simulator, missions: &[&str]) -> Value {
    let before: Vec<_> = (0..DRONES).map(|i| sim.stats(i)).collect();
    let (_, late_before) = ticks_sent(&json_of(mrocs, &["status", "--json", "--api", api]));
    let meter = Meter::start(daemon, sim);
    for m in missions {
        let started = json_of(mrocs, &["mission", "start", m, "--json", "--api", api]);
        assert_eq!(started["mission"], *m, "{started}");
    }
    std::thread::sleep(Duration::from_secs(2));
    wait_until(Duration::from_secs(300), || {
        json_of(mrocs, &["status", "--json", "--api", api])["mission_running"] == false
    });
    let mut phase = meter.stop(daemon, sim);
    // The runs are in the reports folder, newest last: read each mission's.
    let status = json_of(mrocs, &["status", "--json", "--api", api]);
    let reports = PathBuf::from(status["mission"]["dir"].as_str().unwrap_or_default());
    let runs: Vec<Value> = missions
        .iter()
        .map(|m| newest_run(reports.parent().unwrap(), m))
        .collect();
    let followers: Vec<Value> = runs
        .iter()
        .flat_map(|run| {
            let round = &run["rounds"][0];
            match round["followers"].as_array() {
                Some(list) => list.clone(),
                None => vec![json!({
                    "name": run["follower"], "recognized": round["recognized"],
                    "confidence": round["confidence"], "frames_skipped": round["frames_skipped"],
                })],
            }
        })
        .map(|f| json!({"name": f["name"], "recognized": f["recognized"], "frames_skipped": f["frames_skipped"]}))
        .collect();
    let (gap, over) = (0..DRONES).fold((0u64, 0u64), |(gap, over), i| {
        let s = sim.stats(i);
        (
            gap.max(s.at_gap_max_us),
            over + s.at_gaps_over_50ms - before[i].at_gaps_over_50ms,
        )
    });
    phase["phase"] = json!(missions.join(" + "));
    phase["watched_streams"] = json!(followers.len());
    phase["followers"] = json!(followers);
    phase["frames_skipped"] = json!(
        followers
            .iter()
            .filter_map(|f| f["frames_skipped"].as_u64())
            .sum::<u64>()
    );
    phase["at_gap_max_ms_so_far"] = json!(round3(gap as f64 / 1000.0));
    phase["at_gaps_over_50ms"] = json!(over);
    // The same gaps where the daemon sent them: a gap seen by the simulator
    // alone was made on its side (its network task not scheduled in time).
    let (sent_gap, late) = ticks_sent(&status);
    phase["daemon_tick_gap_max_ms_so_far"] = json!(round3(sent_gap));
    phase["daemon_late_ticks"] = json!(late - late_before);
    phase
}

/// From the daemon's status: the longest time between two command ticks it
/// sent any drone (ms), and its late ticks, all drones together.
fn ticks_sent(status: &Value) -> (f64, u64) {
    let drones = status["drones"].as_array().unwrap();
    let gap = drones
        .iter()
        .filter_map(|d| d["at_tick_gap_max_ms"].as_f64())
        .fold(0.0, f64::max);
    let late = drones
        .iter()
        .filter_map(|d| d["at_late_ticks"].as_u64())
        .sum();
    (gap, late)
}

/// The newest run of `mission` under `reports`: its summary.
fn newest_run(reports: &Path, mission: &str) -> Value {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(reports)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&format!("{mission}-")))
        })
        .collect();
    runs.sort();
    let summary = runs.last().unwrap().join("summary.json");
    serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap()
}

/// CPU seconds of the daemon and of this process (the simulator), from a
/// start.
struct Meter {
    at: Instant,
    daemon: f64,
    sim: f64,
}

impl Meter {
    fn start(daemon: &Child, _sim: &Simulator) -> Self {
        Self {
            at: Instant::now(),
            daemon: cpu_seconds(daemon.id()).unwrap(),
            sim: cpu_seconds(std::process::id()).unwrap(),
        }
    }

    fn stop(self, daemon: &Child, _sim: &Simulator) -> Value {
        let wall = self.at.elapsed().as_secs_f64();
        let d = cpu_seconds(daemon.id()).unwrap() - self.daemon;
        let s = cpu_seconds(std::process::id()).unwrap() - self.sim;
        json!({
            "seconds": round3(wall),
            "daemon_cpu": round3(d / wall),
            "sim_cpu": round3(s / wall),
        })
    }
}

/// The daemon's config: the ten drones where the simulator stands them, and
/// the missions the phases fly.
fn config(reports: &Path) -> String {
    let mut text = format!(
        "[control]\nbind = \"{FIRST}:7411\"\n\n[reports]\ndir = \"{}\"\n\n",
        reports.display()
    );
    for (i, name) in NAMES.iter().enumerate() {
        let body = fleet_start(i);
        let role = if matches!(*name, "forager" | "rival") {
            "forager"
        } else {
            "follower"
        };
        text += &format!(
            "[[drone]]\nname = \"{name}\"\nrole = \"{role}\"\naddress = \"{}\"\nat = [{:.1}, {:.1}]\nheading = {:.0}\n\n",
            Ipv4Addr::from(u32::from(FIRST) + i as u32),
            body.position[0],
            body.position[1],
            body.yaw.to_degrees(),
        );
    }
    let round = r#"rounds = [{ pattern = "triangle", message = "victim found" }]"#;
    for k in 1..=WATCHERS.len() {
        let followers: Vec<String> = WATCHERS[..k].iter().map(|w| format!("{w:?}")).collect();
        text += &format!(
            "[mission.watch{k}]\nforager = \"forager\"\nfollowers = [{}]\n{round}\n\n",
            followers.join(", ")
        );
    }
    text += &format!("[mission.beside]\nforager = \"rival\"\nfollower = \"drone-9\"\n{round}\n");
    text
}

fn json_of(mrocs: &Path, args: &[&str]) -> Value {
    let out = Command::new(mrocs).args(args).output().unwrap();
    serde_json::from_slice(&out.stdout).unwrap_or(Value::Null)
}

fn wait_until(limit: Duration, mut done: impl FnMut() -> bool) {
    let end = Instant::now() + limit;
    while !done() {
        assert!(Instant::now() < end, "gave up after {limit:?}");
        std::thread::sleep(Duration::from_millis(500));
    }
}
