//! A `mrocs daemon` child process against simulated drones, for the tests of
//! the daemon and of its dashboard.

use std::cell::Cell;
use std::net::Ipv4Addr;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use sim::render::Environment;
use sim::{SimConfig, Simulator};

use super::{json, scratch};

/// A daemon config for the two simulated drones from `first`, its API on the
/// forager's address (so parallel tests never share a port).
pub fn config(first: Ipv4Addr, reports: &Path, extra: &str) -> String {
    let follower = Ipv4Addr::from(u32::from(first) + 1);
    format!(
        r#"
[control]
bind = "{first}:7411"
token = "s3cret"

[reports]
dir = "{}"

[[drone]]
name = "alpha"
role = "forager"
address = "{first}"

[[drone]]
name = "bravo"
role = "follower"
address = "{follower}"

[mission.paper]
forager = "alpha"
follower = "bravo"
rounds = [
  {{ pattern = "triangle", message = "victim found" }},
  {{ pattern = "circle", message = "area clear" }},
]
{extra}"#,
        reports.display()
    )
}

/// A daemon child process with its own NOTIFY_SOCKET, read all the time (as systemd
/// does) by a thread that keeps every datagram.
pub struct Daemon {
    pub child: Child,
    pub notified: Arc<Mutex<Vec<String>>>,
    /// How many datagrams `expect` has already looked at.
    pub seen: Cell<usize>,
    pub api: String,
}

impl Daemon {
    pub fn start(tag: &str, config_file: &Path, api: String) -> Self {
        Self::start_with_fd_limit(tag, config_file, api, None)
    }

    /// Started with at most `fd_limit` open files (`ulimit -n`), if given.
    pub fn start_with_fd_limit(
        tag: &str,
        config_file: &Path,
        api: String,
        fd_limit: Option<u32>,
    ) -> Self {
        let socket = scratch(tag, "notify.sock");
        let _ = std::fs::remove_file(&socket);
        let notify = UnixDatagram::bind(&socket).unwrap();
        let notified = Arc::new(Mutex::new(Vec::new()));
        {
            let notified = notified.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while let Ok(n) = notify.recv(&mut buf) {
                    let message = String::from_utf8_lossy(&buf[..n]).into_owned();
                    notified.lock().unwrap().push(message);
                }
            });
        }
        let mut command = match fd_limit {
            // `exec`: the child is the daemon itself, for signals and reaping.
            Some(n) => {
                let mut sh = Command::new("sh");
                sh.arg("-c")
                    .arg(format!(r#"ulimit -n {n} && exec "$0" "$@""#))
                    .arg(env!("CARGO_BIN_EXE_mrocs"));
                sh
            }
            None => Command::new(env!("CARGO_BIN_EXE_mrocs")),
        };
        let child = command
            .args(["daemon", "--config"])
            .arg(config_file)
            .env("NOTIFY_SOCKET", &socket)
            .env("WATCHDOG_USEC", "2000000")
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Self {
            child,
            notified,
            seen: Cell::new(0),
            api,
        }
    }

    /// Waits for an sd_notify datagram holding `line`, after those already matched;
    /// returns the datagrams looked at.
    pub fn expect(&self, line: &str, limit: Duration) -> String {
        let end = Instant::now() + limit;
        loop {
            let all = self.notified.lock().unwrap().clone();
            let fresh = &all[self.seen.get()..];
            if let Some(i) = fresh.iter().position(|m| m.lines().any(|l| l == line)) {
                self.seen.set(self.seen.get() + i + 1);
                return fresh[..=i].concat();
            }
            assert!(
                Instant::now() < end,
                "no {line} within {limit:?}; saw {fresh:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn signal(&self, name: &str) {
        let ok = Command::new("kill")
            .args(["-s", name, &self.child.id().to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -s {name}");
    }

    /// `mrocs ARGS --api ...` (with the token unless `token` says otherwise).
    pub fn cli(&self, args: &[&str], token: Option<&str>) -> Output {
        let mut command = Command::new(env!("CARGO_BIN_EXE_mrocs"));
        command.args(args).args(["--api", &self.api]);
        command.env_remove("MROCS_TOKEN").env_remove("MROCS_API");
        if let Some(t) = token {
            command.args(["--token", t]);
        }
        command.output().unwrap()
    }

    pub fn status(&self) -> serde_json::Value {
        json(&self.cli(&["status", "--json"], Some("s3cret")))
    }

    /// Waits for the process to exit; returns its exit code and stderr.
    pub fn wait(mut self, limit: Duration) -> (Option<i32>, String) {
        let end = Instant::now() + limit;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                let mut err = String::new();
                std::io::Read::read_to_string(self.child.stderr.as_mut().unwrap(), &mut err)
                    .unwrap();
                return (status.code(), err);
            }
            if Instant::now() > end {
                let _ = self.child.kill();
                let _ = self.child.wait();
                let mut err = String::new();
                let _ =
                    std::io::Read::read_to_string(self.child.stderr.as_mut().unwrap(), &mut err);
                panic!("the daemon did not exit within {limit:?}; its log:\n{err}");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Daemon {
    /// A test that failed half-way leaves no daemon behind.
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A simulated pair on addresses of this test's own, and a daemon config for it.
pub struct Setup {
    pub first: Ipv4Addr,
    pub sim: Simulator,
    pub reports: PathBuf,
    pub file: PathBuf,
}

pub async fn setup(tag: &str, lane: u8) -> Setup {
    let first = super::fleet_base(lane);
    let sim = Simulator::start(SimConfig::fleet(2, first, Environment::Indoor, 11))
        .await
        .unwrap();
    let reports = scratch(tag, "reports");
    let file = scratch(tag, "mrocs.toml");
    std::fs::write(&file, config(first, &reports, "")).unwrap();
    Setup {
        first,
        sim,
        reports,
        file,
    }
}

/// [`setup`], and a daemon on it that has told systemd it is ready.
pub async fn ready_daemon(tag: &str, lane: u8) -> (Setup, Daemon) {
    let setup = setup(tag, lane).await;
    let daemon = Daemon::start(tag, &setup.file, format!("{}:7411", setup.first));
    daemon.expect("READY=1", Duration::from_secs(20));
    (setup, daemon)
}

/// Polls the daemon's status (off the runtime) until `done` holds.
pub async fn until_status(
    daemon: &Daemon,
    limit: Duration,
    done: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let end = Instant::now() + limit;
    loop {
        let status = tokio::task::block_in_place(|| daemon.status());
        if done(&status) {
            return status;
        }
        assert!(Instant::now() < end, "status never got there: {status:#}");
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
}
