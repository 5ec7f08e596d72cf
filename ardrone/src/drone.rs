//! The async driver: a cloneable [`Drone`] handle and the task that owns the sockets
//! and pumps the sans-IO [`Session`].

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpStream, UdpSocket};
use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio::time::Instant;

use crate::ports;
use crate::proto::at::{AtCommand, FlightAnimation, LedAnimation, Pcmd};
use crate::proto::config::{ConfigDump, ConfigError, ConfigIds, DumpReader};
use crate::proto::navdata::{DroneState, Navdata};
use crate::proto::session::{
    ConfigFailure, Event, LinkState, Port, RequestId, Session, SessionConfig, SessionStats,
};

/// A drone's address: its IP and its four ports (each overridable, e.g. for a
/// simulator on shared ports).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DroneAddr {
    pub ip: IpAddr,
    pub navdata: u16,
    pub video: u16,
    pub at: u16,
    pub control: u16,
}

impl DroneAddr {
    /// The standard ports: navdata 5554, video 5555, AT 5556, control 5559.
    pub fn new(ip: IpAddr) -> Self {
        Self {
            ip,
            navdata: ports::NAVDATA,
            video: ports::VIDEO,
            at: ports::AT,
            control: ports::CONTROL,
        }
    }

    pub fn navdata_addr(&self) -> SocketAddr {
        SocketAddr::new(self.ip, self.navdata)
    }
    pub fn video_addr(&self) -> SocketAddr {
        SocketAddr::new(self.ip, self.video)
    }
    pub fn at_addr(&self) -> SocketAddr {
        SocketAddr::new(self.ip, self.at)
    }
    pub fn control_addr(&self) -> SocketAddr {
        SocketAddr::new(self.ip, self.control)
    }
}

impl std::fmt::Display for DroneAddr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.ip)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DroneError {
    #[error("no navdata from {addr} within {waited:?}: is the drone on and reachable?")]
    NoAnswer { addr: DroneAddr, waited: Duration },
    #[error("{addr} sends navdata, but the handshake did not complete within {waited:?}: {seen}")]
    Handshake {
        addr: DroneAddr,
        waited: Duration,
        seen: String,
    },
    #[error("socket error: {0}")]
    Io(#[from] std::io::Error),
    #[error("config {key} cannot be sent: {why}")]
    Refused {
        key: String,
        why: crate::proto::at::AtError,
    },
    #[error("config {key} was refused: {failure}")]
    Config { key: String, failure: ConfigFailure },
    #[error("no configuration dump from {addr} within {waited:?}")]
    DumpTimeout { addr: DroneAddr, waited: Duration },
    #[error("bad configuration dump: {0}")]
    BadDump(#[from] ConfigError),
    #[error("the driver task has stopped")]
    Closed,
}

/// The newest state of the link, for a `watch`.
#[derive(Debug, Clone)]
pub struct Telemetry {
    pub link: LinkState,
    /// The handshake is complete and navdata flows in the requested mode.
    pub ready: bool,
    pub navdata: Option<Navdata>,
    /// When `navdata` arrived.
    pub received_at: Option<Instant>,
    pub stats: SessionStats,
}

/// Options for [`Drone::connect`].
#[derive(Debug, Clone)]
pub struct ConnectOptions {
    pub session: SessionConfig,
    /// How long `connect` waits for the handshake before reporting `NoAnswer`.
    pub connect_timeout: Duration,
    /// How long a configuration dump may take.
    pub dump_timeout: Duration,
}

impl Default for ConnectOptions {
    fn default() -> Self {
        Self {
            session: SessionConfig::default(),
            connect_timeout: Duration::from_secs(5),
            dump_timeout: Duration::from_secs(3),
        }
    }
}

enum Command {
    Takeoff,
    Land,
    Emergency,
    ResetEmergency,
    Move(Pcmd),
    Send(AtCommand),
    SetConfig {
        key: String,
        value: String,
        reply: oneshot::Sender<Result<(), ConfigFailure>>,
    },
    Multiconfig {
        ids: ConfigIds,
        reply: oneshot::Sender<Result<(), ConfigFailure>>,
    },
    Dump {
        reply: oneshot::Sender<Result<ConfigDump, DroneError>>,
    },
}

/// A handle on one connected drone. Clones share the connection; the driver task
/// stops when the last handle is dropped.
#[derive(Debug, Clone)]
pub struct Drone {
    addr: DroneAddr,
    commands: mpsc::Sender<Command>,
    telemetry: watch::Receiver<Telemetry>,
    events: broadcast::Sender<Event>,
}

impl Drone {
    /// Binds an ephemeral local port (so many drones can be flown from one host),
    /// runs the handshake and returns once navdata flows, or `NoAnswer`.
    pub async fn connect(addr: DroneAddr, options: ConnectOptions) -> Result<Drone, DroneError> {
        let local: SocketAddr = match addr.ip {
            IpAddr::V4(_) => (std::net::Ipv4Addr::UNSPECIFIED, 0).into(),
            IpAddr::V6(_) => (std::net::Ipv6Addr::UNSPECIFIED, 0).into(),
        };
        let socket = UdpSocket::bind(local).await?;
        let session = Session::new(options.session.clone(), Instant::now().into_std());
        let (telemetry_tx, mut telemetry) = watch::channel(Telemetry {
            link: LinkState::Connecting,
            ready: false,
            navdata: None,
            received_at: None,
            stats: SessionStats::default(),
        });
        let (events, _) = broadcast::channel(256);
        let (commands, commands_rx) = mpsc::channel(64);
        let driver = Driver {
            addr,
            socket,
            session,
            telemetry: telemetry_tx,
            events: events.clone(),
            waiters: HashMap::new(),
            dump_waiter: None,
            control: None,
            dump_timeout: options.dump_timeout,
        };
        tokio::spawn(driver.run(commands_rx));
        let ready = tokio::time::timeout(options.connect_timeout, telemetry.wait_for(|t| t.ready))
            .await
            .map(|r| r.map(|_| ()));
        match ready {
            Ok(Ok(())) => Ok(Drone {
                addr,
                commands,
                telemetry,
                events,
            }),
            Ok(Err(_)) => Err(DroneError::Closed),
            Err(_) => {
                let waited = options.connect_timeout;
                match telemetry.borrow().navdata.as_ref() {
                    Some(nav) => Err(DroneError::Handshake {
                        addr,
                        waited,
                        seen: handshake_seen(nav),
                    }),
                    None => Err(DroneError::NoAnswer { addr, waited }),
                }
            }
        }
    }

    pub fn addr(&self) -> DroneAddr {
        self.addr
    }

    /// The newest telemetry; `changed()` wakes on every accepted navdata packet.
    pub fn telemetry(&self) -> watch::Receiver<Telemetry> {
        self.telemetry.clone()
    }

    /// Link, flight-state, emergency, battery and configuration events.
    pub fn events(&self) -> broadcast::Receiver<Event> {
        self.events.subscribe()
    }

    async fn command(&self, command: Command) -> Result<(), DroneError> {
        self.commands
            .send(command)
            .await
            .map_err(|_| DroneError::Closed)
    }

    pub async fn takeoff(&self) -> Result<(), DroneError> {
        self.command(Command::Takeoff).await
    }
    pub async fn land(&self) -> Result<(), DroneError> {
        self.command(Command::Land).await
    }
    /// Cut the motors.
    pub async fn emergency(&self) -> Result<(), DroneError> {
        self.command(Command::Emergency).await
    }
    pub async fn reset_emergency(&self) -> Result<(), DroneError> {
        self.command(Command::ResetEmergency).await
    }
    pub async fn hover(&self) -> Result<(), DroneError> {
        self.command(Command::Move(Pcmd::HOVER)).await
    }
    /// Move with each axis a fraction in `[-1, 1]` of its configured maximum
    /// (values outside are clamped): roll < 0 left, pitch < 0 forward, gaz > 0 up,
    /// yaw > 0 clockwise.
    pub async fn move_by(
        &self,
        roll: f32,
        pitch: f32,
        gaz: f32,
        yaw: f32,
    ) -> Result<(), DroneError> {
        self.command(Command::Move(Pcmd::progressive(roll, pitch, gaz, yaw)))
            .await
    }
    /// Flat trim; the firmware accepts it only when landed.
    pub async fn flat_trim(&self) -> Result<(), DroneError> {
        self.command(Command::Send(AtCommand::Ftrim)).await
    }
    /// Magnetometer calibration; send in flight.
    pub async fn calibrate_magnetometer(&self) -> Result<(), DroneError> {
        self.command(Command::Send(AtCommand::Calib { device: 0 }))
            .await
    }
    pub async fn led(
        &self,
        animation: LedAnimation,
        hz: f32,
        seconds: u32,
    ) -> Result<(), DroneError> {
        match AtCommand::led_anim(animation, hz, seconds) {
            AtCommand::Config { key, value } => self.set_config(key.as_str(), value.as_str()).await,
            other => self.command(Command::Send(other)).await,
        }
    }
    pub async fn flight_animation(
        &self,
        animation: FlightAnimation,
        ms: u32,
    ) -> Result<(), DroneError> {
        match AtCommand::flight_anim(animation, ms) {
            AtCommand::Config { key, value } => self.set_config(key.as_str(), value.as_str()).await,
            other => self.command(Command::Send(other)).await,
        }
    }

    /// Sets a configuration key; completes once the drone acknowledged it. A
    /// key or value the firmware could never take (too long for one datagram,
    /// a quote or a line break in it) is refused here.
    pub async fn set_config(&self, key: &str, value: &str) -> Result<(), DroneError> {
        AtCommand::config_that_fits(key, value).map_err(|e| DroneError::Refused {
            key: key.into(),
            why: e,
        })?;
        let (reply, rx) = oneshot::channel();
        self.command(Command::SetConfig {
            key: key.into(),
            value: value.into(),
            reply,
        })
        .await?;
        rx.await
            .map_err(|_| DroneError::Closed)?
            .map_err(|failure| DroneError::Config {
                key: key.into(),
                failure,
            })
    }

    /// The whole configuration, read from the TCP 5559 dump.
    pub async fn config(&self) -> Result<ConfigDump, DroneError> {
        let (reply, rx) = oneshot::channel();
        self.command(Command::Dump { reply }).await?;
        rx.await.map_err(|_| DroneError::Closed)?
    }

    /// Switches multiconfig on with these ids (the three-step activation); later
    /// CONFIGs carry them.
    pub async fn activate_multiconfig(&self, ids: ConfigIds) -> Result<(), DroneError> {
        let (reply, rx) = oneshot::channel();
        self.command(Command::Multiconfig { ids, reply }).await?;
        rx.await
            .map_err(|_| DroneError::Closed)?
            .map_err(|failure| DroneError::Config {
                key: "custom:*_id".into(),
                failure,
            })
    }
}

/// What the last navdata of a handshake that never completed shows.
fn handshake_seen(nav: &Navdata) -> String {
    let word = nav.state.bits();
    if !nav.state.contains(DroneState::NAVDATA_DEMO) {
        format!(
            "its state word (0x{word:08x}) never showed NAVDATA_DEMO: it did not take general:navdata_demo"
        )
    } else {
        format!(
            "its state word (0x{word:08x}) shows demo navdata, but the configuration was never acknowledged"
        )
    }
}

/// What a completed request resolves.
enum Waiter {
    Config(oneshot::Sender<Result<(), ConfigFailure>>),
    /// The last of a multiconfig activation's requests; the earlier ones are `Step`s.
    MulticonfigLast(oneshot::Sender<Result<(), ConfigFailure>>),
    Step(u64),
}

/// A configuration dump in progress: its request, its deadline, who waits for it.
struct DumpWaiter {
    /// `None` while the control connection is still being opened: the dump is
    /// asked for once it is (the drone sends it only to a connected client).
    id: Option<RequestId>,
    deadline: Instant,
    reply: oneshot::Sender<Result<ConfigDump, DroneError>>,
}

/// The task that owns the socket and the session.
struct Driver {
    addr: DroneAddr,
    socket: UdpSocket,
    session: Session,
    telemetry: watch::Sender<Telemetry>,
    events: broadcast::Sender<Event>,
    waiters: HashMap<RequestId, Waiter>,
    dump_waiter: Option<DumpWaiter>,
    control: Option<mpsc::Receiver<Control>>,
    dump_timeout: Duration,
}

/// What the control connection's task (TCP 5559) reports.
#[derive(Debug)]
enum Control {
    Connected,
    /// It could not connect.
    Failed(std::io::Error),
    Reply(Result<Vec<u8>, ConfigError>),
}

/// How long opening the control connection may take.
const CONTROL_CONNECT_LIMIT: Duration = Duration::from_secs(2);

impl Driver {
    async fn run(mut self, mut commands: mpsc::Receiver<Command>) {
        let mut buf = vec![0u8; 65536];
        loop {
            self.flush();
            let deadline = self
                .session
                .poll_timeout()
                .map(Instant::from_std)
                .unwrap_or_else(|| Instant::now() + Duration::from_secs(1));
            let dump_deadline = self.dump_waiter.as_ref().map(|w| w.deadline);
            tokio::select! {
                received = self.socket.recv_from(&mut buf) => match received {
                    Ok((n, from)) if from.ip() == self.addr.ip && from.port() == self.addr.navdata => {
                        self.on_navdata(&buf[..n]);
                    }
                    // Datagrams from anyone else are not this drone's navdata.
                    Ok(_) => {}
                    Err(e) => tracing::debug!("navdata socket: {e}"),
                },
                command = commands.recv() => match command {
                    Some(command) => self.on_command(command),
                    // Every handle is gone.
                    None => break,
                },
                report = recv_control(&mut self.control) => self.on_control(report),
                () = tokio::time::sleep_until(deadline) => {
                    self.session.handle_timeout(Instant::now().into_std());
                }
                () = sleep_until_opt(dump_deadline) => {
                    if let Some(w) = self.dump_waiter.take() {
                        let waited = self.dump_timeout;
                        let _ = w.reply.send(Err(DroneError::DumpTimeout { addr: self.addr, waited }));
                    }
                }
            }
            self.publish_events();
        }
    }

    fn on_navdata(&mut self, datagram: &[u8]) {
        let now = Instant::now();
        match self.session.handle_navdata(now.into_std(), datagram) {
            Ok(nav) => {
                let nav = nav.clone();
                let (link, ready, stats) = (
                    self.session.link(),
                    self.session.is_ready(),
                    self.session.stats(),
                );
                self.telemetry.send_modify(|t| {
                    t.link = link;
                    t.ready = ready;
                    t.navdata = Some(nav);
                    t.received_at = Some(now);
                    t.stats = stats;
                });
            }
            // Counted by the session; never fatal.
            Err(dropped) => tracing::trace!("navdata dropped: {dropped}"),
        }
    }

    /// Sends what the session has queued without waiting: a datagram the
    /// socket cannot take now is dropped (and counted by no one: AT commands
    /// repeat every 30 ms, and UDP would lose it as easily).
    fn flush(&mut self) {
        let now = Instant::now().into_std();
        let late = self.session.stats().at_late_ticks;
        while let Some(t) = self.session.poll_transmit(now) {
            let to = match t.port {
                Port::Navdata => self.addr.navdata_addr(),
                Port::At => self.addr.at_addr(),
            };
            if let Err(e) = self.socket.try_send_to(&t.payload, to) {
                tracing::debug!("send to {to}: {e}");
            }
        }
        if self.session.stats().at_late_ticks > late {
            // This task was not run in time: something held the runtime.
            tracing::warn!(
                drone = %self.addr.ip,
                gap_ms = self.session.last_tick_gap().as_millis(),
                "a command tick went out late"
            );
        }
    }

    fn publish_events(&mut self) {
        let mut link_changed = false;
        while let Some(event) = self.session.poll_event() {
            match &event {
                Event::ConfigAcked { id } => self.resolve(*id, Ok(())),
                Event::ConfigFailed { id, failure } => self.resolve(*id, Err(failure.clone())),
                Event::LinkLost | Event::LinkRegained | Event::Connected | Event::Rebooted => {
                    link_changed = true;
                }
                _ => {}
            }
            let _ = self.events.send(event);
        }
        if link_changed {
            let (link, ready) = (self.session.link(), self.session.is_ready());
            self.telemetry.send_modify(|t| {
                t.link = link;
                t.ready = ready;
            });
        }
    }

    fn resolve(&mut self, id: RequestId, result: Result<(), ConfigFailure>) {
        if self.dump_waiter.as_ref().is_some_and(|w| w.id == Some(id)) {
            // A dump completes when its bytes arrive, not on the ACK alone; a
            // failure ends it now.
            if let Err(failure) = result
                && let Some(w) = self.dump_waiter.take()
            {
                let key = "CTRL 4 (config dump)".to_owned();
                let _ = w.reply.send(Err(DroneError::Config { key, failure }));
            }
            return;
        }
        match self.waiters.remove(&id) {
            Some(Waiter::Config(reply)) | Some(Waiter::MulticonfigLast(reply)) => {
                let _ = reply.send(result);
            }
            Some(Waiter::Step(last)) => {
                // A failed step fails the whole activation.
                if let Err(failure) = result
                    && let Some(Waiter::MulticonfigLast(reply)) =
                        self.waiters.remove(&RequestId(last))
                {
                    let _ = reply.send(Err(failure));
                }
            }
            None => {}
        }
    }

    /// Never awaits: the loop that runs it sends AT every 30 ms and reads
    /// navdata, and the firmware's watchdog does not wait.
    fn on_command(&mut self, command: Command) {
        let now = Instant::now().into_std();
        match command {
            Command::Takeoff => self.session.takeoff(),
            Command::Land => self.session.land(),
            Command::Emergency => self.session.emergency(now),
            Command::ResetEmergency => self.session.reset_emergency(now),
            Command::Move(pcmd) => self.session.set_pcmd(pcmd),
            Command::Send(at) => self.session.send(at),
            Command::SetConfig { key, value, reply } => {
                let id = self.session.set_config(&key, &value);
                self.waiters.insert(id, Waiter::Config(reply));
            }
            Command::Multiconfig { ids, reply } => {
                let [a, b, c] = self.session.activate_multiconfig(ids);
                self.waiters.insert(a, Waiter::Step(c.0));
                self.waiters.insert(b, Waiter::Step(c.0));
                self.waiters.insert(c, Waiter::MulticonfigLast(reply));
            }
            Command::Dump { reply } => {
                if self.dump_waiter.is_some() {
                    let _ = reply.send(Err(DroneError::Io(std::io::Error::new(
                        std::io::ErrorKind::WouldBlock,
                        "a configuration dump is already in progress",
                    ))));
                    return;
                }
                let id = if self.control.is_some() {
                    Some(self.session.request_config_dump())
                } else {
                    // Opened beside the loop; the dump is asked for once it is.
                    self.control = Some(open_control(self.addr.control_addr()));
                    None
                };
                let deadline = Instant::now()
                    + self.dump_timeout
                    + if id.is_none() {
                        CONTROL_CONNECT_LIMIT
                    } else {
                        Duration::ZERO
                    };
                self.dump_waiter = Some(DumpWaiter {
                    id,
                    deadline,
                    reply,
                });
            }
        }
    }

    fn on_control(&mut self, report: Option<Control>) {
        match report {
            Some(Control::Reply(reply)) => self.on_dump(Some(reply)),
            Some(Control::Connected) => {
                if let Some(w) = self.dump_waiter.as_mut().filter(|w| w.id.is_none()) {
                    w.id = Some(self.session.request_config_dump());
                    w.deadline = Instant::now() + self.dump_timeout;
                }
            }
            Some(Control::Failed(e)) => {
                self.control = None;
                if let Some(w) = self.dump_waiter.take() {
                    let _ = w.reply.send(Err(DroneError::Io(e)));
                }
            }
            None => self.on_dump(None),
        }
    }

    fn on_dump(&mut self, reply: Option<Result<Vec<u8>, ConfigError>>) {
        let Some(reply) = reply else {
            // The control connection closed; the next dump reopens it.
            self.control = None;
            return;
        };
        self.session.config_dump_received(Instant::now().into_std());
        if let Some(w) = self.dump_waiter.take() {
            let parsed = reply.and_then(|bytes| ConfigDump::parse(&bytes));
            let _ = w.reply.send(parsed.map_err(DroneError::from));
        }
    }
}

async fn recv_control(control: &mut Option<mpsc::Receiver<Control>>) -> Option<Control> {
    match control {
        Some(rx) => rx.recv().await,
        None => std::future::pending().await,
    }
}

async fn sleep_until_opt(deadline: Option<Instant>) {
    match deadline {
        Some(t) => tokio::time::sleep_until(t).await,
        None => std::future::pending().await,
    }
}

/// Connects TCP 5559 in a task of its own, says whether it could, then
/// forwards each NUL-terminated reply.
fn open_control(addr: SocketAddr) -> mpsc::Receiver<Control> {
    let (tx, rx) = mpsc::channel(4);
    tokio::spawn(async move {
        let mut stream =
            match tokio::time::timeout(CONTROL_CONNECT_LIMIT, TcpStream::connect(addr)).await {
                Ok(Ok(stream)) => stream,
                Ok(Err(e)) => {
                    let _ = tx.send(Control::Failed(e)).await;
                    return;
                }
                Err(_) => {
                    let e = std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        format!("connecting to {addr}"),
                    );
                    let _ = tx.send(Control::Failed(e)).await;
                    return;
                }
            };
        if tx.send(Control::Connected).await.is_err() {
            return;
        }
        let mut reader = DumpReader::new();
        let mut buf = vec![0u8; 16 * 1024];
        loop {
            let n = match stream.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            let mut chunk = &buf[..n];
            // One read may end one reply and start the next.
            loop {
                match reader.push(chunk) {
                    Ok(Some(reply)) => {
                        if tx.send(Control::Reply(Ok(reply))).await.is_err() {
                            return;
                        }
                        chunk = &[];
                    }
                    Ok(None) => break,
                    Err(e) => {
                        let _ = tx.send(Control::Reply(Err(e))).await;
                        break;
                    }
                }
            }
        }
        let _ = stream.shutdown().await;
    });
    rx
}
