//! The daemon's ties to its service manager: sd_notify messages and Unix signals
//! folded into one stream of intents (as vector's `signal.rs` does).

use std::time::Duration;

use sd_notify::NotifyState;
use tokio::signal::unix::{Signal, SignalKind, signal};

/// What a signal asks of the daemon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intent {
    /// SIGTERM or SIGINT: land everything, finish the reports, exit 0.
    Shutdown,
    /// SIGHUP: re-read the config (when no mission is running).
    Reload,
}

#[derive(Debug)]
pub struct Signals {
    term: Signal,
    int: Signal,
    hup: Signal,
}

impl Signals {
    pub fn new() -> std::io::Result<Self> {
        Ok(Self {
            term: signal(SignalKind::terminate())?,
            int: signal(SignalKind::interrupt())?,
            hup: signal(SignalKind::hangup())?,
        })
    }

    pub async fn next(&mut self) -> Intent {
        tokio::select! {
            _ = self.term.recv() => Intent::Shutdown,
            _ = self.int.recv() => Intent::Shutdown,
            _ = self.hup.recv() => Intent::Reload,
        }
    }
}

/// sd_notify, a no-op outside systemd (no `NOTIFY_SOCKET`). The datagrams go out
/// from a thread of their own: a manager that stops reading must never block the
/// daemon's loop (a unix datagram queue holds only a few messages). Failures are
/// logged, never fatal: a daemon must not stop flying because its manager went away.
#[derive(Debug)]
pub struct Notifier {
    last_status: String,
    outbox: Option<std::sync::mpsc::SyncSender<Message>>,
    /// Closed by the sender thread once it has sent everything.
    drained: Option<std::sync::mpsc::Receiver<()>>,
}

/// One datagram's worth, owned so that it can cross to the sender thread.
#[derive(Debug)]
enum Message {
    Ready(String),
    Status(String),
    Watchdog,
    Stopping,
    Reloading,
}

/// Messages waiting for a slow manager beyond this are dropped.
const OUTBOX: usize = 64;

impl Default for Notifier {
    fn default() -> Self {
        let thread = std::env::var_os("NOTIFY_SOCKET").and_then(|_| {
            let (tx, rx) = std::sync::mpsc::sync_channel(OUTBOX);
            let (drained_tx, drained) = std::sync::mpsc::channel::<()>();
            std::thread::Builder::new()
                .name("sd-notify".into())
                .spawn(move || {
                    rx.into_iter().for_each(deliver);
                    drop(drained_tx);
                })
                .map_err(|e| tracing::warn!("sd_notify: no sender thread: {e}"))
                .ok()
                .map(|_| (tx, drained))
        });
        let (outbox, drained) = thread.unzip();
        Self {
            last_status: String::new(),
            outbox,
            drained,
        }
    }
}

fn deliver(message: Message) {
    let sent = match &message {
        Message::Ready(status) => {
            sd_notify::notify(&[NotifyState::Ready, NotifyState::Status(status)])
        }
        Message::Status(status) => sd_notify::notify(&[NotifyState::Status(status)]),
        Message::Watchdog => sd_notify::notify(&[NotifyState::Watchdog]),
        Message::Stopping => {
            sd_notify::notify(&[NotifyState::Stopping, NotifyState::Status("stopping")])
        }
        // systemd 253 wants the monotonic time with RELOADING=1.
        Message::Reloading => NotifyState::monotonic_usec_now()
            .and_then(|now| sd_notify::notify(&[NotifyState::Reloading, now])),
    };
    if let Err(e) = sent {
        tracing::warn!("sd_notify {message:?}: {e}");
    }
}

impl Notifier {
    fn send(&self, message: Message) {
        if let Some(outbox) = &self.outbox
            && outbox.try_send(message).is_err()
        {
            tracing::debug!("sd_notify: the service manager is not reading; dropped");
        }
    }

    pub fn ready(&mut self, status: &str) {
        self.last_status = status.to_owned();
        self.send(Message::Ready(status.to_owned()));
    }

    /// STATUS=, only when it changed.
    pub fn status(&mut self, status: &str) {
        if status != self.last_status {
            self.last_status = status.to_owned();
            self.send(Message::Status(status.to_owned()));
        }
    }

    pub fn watchdog(&self) {
        self.send(Message::Watchdog);
    }

    pub fn stopping(&self) {
        self.send(Message::Stopping);
    }

    /// RELOADING=1; `ready` ends it.
    pub fn reloading(&self) {
        self.send(Message::Reloading);
    }

    /// How often to pet the watchdog: half its timeout, if `WatchdogSec` is set.
    pub fn watchdog_interval() -> Option<Duration> {
        sd_notify::watchdog_enabled().map(|d| d / 2)
    }

    /// Waits (a second at most) until what was sent has gone out, before exiting.
    pub fn flush(self) {
        drop(self.outbox);
        if let Some(drained) = self.drained {
            let _ = drained.recv_timeout(Duration::from_secs(1));
        }
    }
}
