//! The simulator's I/O shell: every simulated drone on its own loopback address
//! with the real ports (UDP 5554 navdata, UDP 5556 AT, TCP 5555 video, TCP 5559
//! control), one shared world stepped at 200 Hz, a video thread per drone that
//! renders and encodes only while a client watches, fault injection and a
//! ground-truth log.
//!
//! The world keeps tokio's time, as the driver does. In a runtime whose clock is
//! paused (`#[tokio::test(start_paused = true)]`, or `tokio::time::pause`) the
//! simulation and a driver in the same runtime then run in virtual time: the
//! clock moves on only when every task waits (or by `tokio::time::advance`), so
//! a flight lasts as long in simulated seconds however loaded the machine is.
//! Only the video threads keep the wall clock for their pacing.

use std::io::Write;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use ardrone::DroneAddr;
use ardrone::drone_side::serve_control;
use image::RgbImage;
use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use crate::camera::{Camera, Pose};
use crate::dynamics::{Body, Weather};
use crate::encoder::{EncoderConfig, VideoEncoder};
use crate::faults::{Faults, FaultyLink};
use crate::firmware::{Firmware, FirmwareConfig, Phase};
use crate::render::{DroneLook, Environment, Imaging, Scene, render};
use crate::rng::Rng;
use crate::shell::{Effect, Network, ShellEmulator};

/// Now, on the world's clock (tokio's; see the module notes).
fn clock_now() -> Instant {
    tokio::time::Instant::now().into_std()
}

/// Where the simulated drones' telnet shells listen by default: a real drone's
/// is on 23, which only root may bind.
pub const SIM_TELNET_PORT: u16 = 2323;

/// One simulated drone: where it listens and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct DroneSpec {
    pub name: String,
    pub addr: DroneAddr,
    pub start: Body,
}

/// A whole simulation.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub drones: Vec<DroneSpec>,
    pub environment: Environment,
    pub seed: u64,
    pub firmware: FirmwareConfig,
    /// A CSV of every drone's true pose at 20 Hz.
    pub truth_log: Option<PathBuf>,
    /// Render and stream video (off for tests that only fly).
    pub video: bool,
    /// The wind the drones fly in (calm by default).
    pub weather: Weather,
    /// The Wi-Fi networks in the drones' range (their telnet shell's
    /// `iwlist`, and where `wifi join` can take them).
    pub networks: Vec<Network>,
    /// Where each drone's telnet shell listens (23 on a real drone; ports
    /// below 1024 need privileges, so tests pick another).
    pub telnet_port: u16,
}

impl SimConfig {
    /// `n` drones on consecutive addresses from `first`. The first is a forager 5 m
    /// north of the second, a follower facing it; the rest stand as
    /// [`FLEET_LAYOUT`] says.
    pub fn fleet(n: usize, first: Ipv4Addr, environment: Environment, seed: u64) -> Self {
        let base = u32::from(first);
        let drones = (0..n)
            .map(|i| {
                let ip = Ipv4Addr::from(base + i as u32);
                let (name, start) = match i {
                    0 if n > 1 => ("forager".to_owned(), fleet_start(0)),
                    0 => ("drone-0".to_owned(), Body::at([0.0, 0.0, 0.0], 0.0)),
                    1 => ("follower".to_owned(), fleet_start(1)),
                    i => (format!("drone-{i}"), fleet_start(i)),
                };
                DroneSpec {
                    name,
                    addr: DroneAddr::new(IpAddr::V4(ip)),
                    start,
                }
            })
            .collect();
        Self {
            drones,
            environment,
            seed,
            firmware: FirmwareConfig::default(),
            truth_log: None,
            video: true,
            weather: Weather::calm(),
            networks: Network::defaults(),
            telnet_port: SIM_TELNET_PORT,
        }
    }
}

/// Where a fleet's drones stand (metres north and east, heading in degrees
/// clockwise from north), the layout of `examples/sim.toml`'s swarm missions:
/// the forager 5 m north of the follower, facing it; two more watchers 1.5 m
/// either side of the follower; a relay's next two hops 5 and 10 m behind it,
/// facing the same way; a rival forager 2.5 m east of the first. Drones past
/// these stand in pairs either side of the watchers.
pub const FLEET_LAYOUT: [([f64; 2], f64); 7] = [
    ([5.0, 0.0], 180.0),
    ([0.0, 0.0], 0.0),
    ([0.0, 1.5], 0.0),
    ([0.0, -1.5], 0.0),
    ([-5.0, 0.0], 0.0),
    ([-10.0, 0.0], 0.0),
    ([5.0, 2.5], 180.0),
];

/// Drone `i`'s place in a fleet (of more than one).
pub fn fleet_start(i: usize) -> Body {
    let ([x, y], heading) = FLEET_LAYOUT.get(i).copied().unwrap_or_else(|| {
        let pair = (i - FLEET_LAYOUT.len()) / 2 + 2;
        let side = if i % 2 == 1 { 1.0 } else { -1.0 };
        ([0.0, side * 1.5 * pair as f64], 0.0)
    });
    Body::at([x, y, 0.0], heading.to_radians())
}

/// A simulated drone's whole state.
#[derive(Debug)]
pub struct SimDrone {
    pub name: String,
    pub addr: DroneAddr,
    pub firmware: Firmware,
    pub body: Body,
    pub faults: Faults,
    /// Until then nothing crosses the link, in either direction.
    pub cut_until: Option<Instant>,
    nav_peer: Option<SocketAddr>,
    nav_link: FaultyLink,
    at_link: FaultyLink,
    rng: Rng,
    /// A video client is connected.
    watching: Arc<AtomicBool>,
    /// A new client connected: the next frame is an IDR, so it can start at once.
    keyframe_wanted: Arc<AtomicBool>,
    /// Its telnet shell, and the files it keeps.
    pub shell: ShellEmulator,
}

impl SimDrone {
    fn cut(&self, now: Instant) -> bool {
        self.cut_until.is_some_and(|t| now < t)
    }

    /// How this drone looks to the others' cameras.
    pub fn look(&self, t: f64) -> DroneLook {
        let mut look = DroneLook::standard(self.body);
        let blink = (t * 2.0).fract() < 0.5;
        match (self.firmware.phase(), self.firmware.led_animation()) {
            (Phase::Emergency, _) => look.front_leds = look.rear_leds,
            (_, 1) if !blink => look.front_leds = [0; 3],
            (_, 2) if !blink => look.rear_leds = [0; 3],
            _ => {}
        }
        look
    }
}

/// The shared world.
#[derive(Debug)]
pub struct World {
    pub scene: Arc<Scene>,
    pub drones: Vec<SimDrone>,
    pub weather: Weather,
    /// The wind now (m/s, north and east).
    pub wind: [f64; 2],
    weather_rng: Rng,
    started: Instant,
    /// The time of the last physics step.
    now: Instant,
    /// Places marked in the world (a waggle dance's target), each logged to the
    /// ground truth once: name, position, and whether it has been.
    markers: Vec<(String, [f64; 3], bool)>,
}

impl World {
    /// Seconds since the simulation started.
    pub fn time(&self, now: Instant) -> f64 {
        now.duration_since(self.started).as_secs_f64()
    }
}

/// A running simulation. Dropping it stops everything.
#[derive(Debug)]
pub struct Simulator {
    world: Arc<Mutex<World>>,
    wiring: Arc<Wiring>,
    tasks: Vec<JoinHandle<()>>,
    stop: Arc<AtomicBool>,
}

impl Drop for Simulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in &self.tasks {
            t.abort();
        }
        for drone in lock(&self.wiring.ports).iter() {
            for t in &drone.tasks {
                t.abort();
            }
        }
    }
}

/// A drone's encoded video, taken by whichever task serves its video port.
type EncodedFrames = Arc<tokio::sync::Mutex<mpsc::Receiver<Vec<u8>>>>;

/// Each drone's sockets and the tasks serving them, kept apart from the world
/// so that a drone can move to another address (`wifi join`) while the rest
/// flies on.
#[derive(Debug)]
struct Wiring {
    world: Arc<Mutex<World>>,
    ports: Mutex<Vec<DronePorts>>,
    /// Where the physics sends each drone's navdata from.
    nav_sockets: Mutex<Vec<Option<Arc<UdpSocket>>>>,
    /// The video thread's encoded frames, for whichever task serves the port.
    frames: Vec<Option<EncodedFrames>>,
    telnet_port: u16,
    /// The simulator is gone: a join still pending binds nothing.
    stop: Arc<AtomicBool>,
}

#[derive(Debug)]
struct DronePorts {
    addr: DroneAddr,
    tasks: Vec<JoinHandle<()>>,
}

/// One drone's sockets, bound, before anything serves them.
struct Bound {
    navdata: Arc<UdpSocket>,
    at: UdpSocket,
    video: TcpListener,
    control: TcpListener,
    telnet: TcpListener,
}

impl Bound {
    async fn bind(name: &str, addr: DroneAddr, telnet_port: u16) -> std::io::Result<Self> {
        let bind = |what: &str, e: std::io::Error| {
            std::io::Error::new(e.kind(), format!("{name} {what} on {}: {e}", addr.ip))
        };
        Ok(Self {
            navdata: Arc::new(
                UdpSocket::bind(addr.navdata_addr())
                    .await
                    .map_err(|e| bind("navdata", e))?,
            ),
            at: UdpSocket::bind(addr.at_addr())
                .await
                .map_err(|e| bind("AT", e))?,
            video: TcpListener::bind(addr.video_addr())
                .await
                .map_err(|e| bind("video", e))?,
            control: TcpListener::bind(addr.control_addr())
                .await
                .map_err(|e| bind("control", e))?,
            telnet: TcpListener::bind(SocketAddr::new(addr.ip, telnet_port))
                .await
                .map_err(|e| bind("telnet", e))?,
        })
    }
}

impl Wiring {
    /// Serves drone `i` on `bound` (its tasks replace any it had).
    fn serve(self: &Arc<Self>, i: usize, addr: DroneAddr, bound: Bound) {
        let world = &self.world;
        let mut tasks = vec![
            tokio::spawn(serve_navdata(world.clone(), i, bound.navdata.clone())),
            tokio::spawn(serve_at(world.clone(), i, bound.at)),
            tokio::spawn(serve_control(bound.control, {
                let world = world.clone();
                move || lock(&world).drones[i].firmware.take_dump()
            })),
            tokio::spawn(serve_telnet(self.clone(), i, bound.telnet)),
        ];
        if let Some(frames) = &self.frames[i] {
            let flags = {
                let w = lock(world);
                (
                    w.drones[i].watching.clone(),
                    w.drones[i].keyframe_wanted.clone(),
                )
            };
            tasks.push(tokio::spawn(serve_video(
                world.clone(),
                i,
                bound.video,
                frames.clone(),
                flags,
            )));
        }
        lock(&self.nav_sockets)[i] = Some(bound.navdata);
        let old = std::mem::replace(&mut lock(&self.ports)[i], DronePorts { addr, tasks });
        for t in old.tasks {
            t.abort();
        }
    }

    /// Takes drone `i` off the ground station's network: nothing answers on
    /// its address any more (its firmware flies on, and lands by itself
    /// once no commands come).
    fn unplug(&self, i: usize) {
        lock(&self.nav_sockets)[i] = None;
        // Its video client is cut off with it: stop rendering for nobody.
        lock(&self.world).drones[i]
            .watching
            .store(false, Ordering::Relaxed);
        let ports = &mut lock(&self.ports)[i];
        for t in ports.tasks.drain(..) {
            t.abort();
        }
    }

    /// A second after a `wifi join`, drone `i` leaves its access point: onto
    /// `address` if the ground station is on that network too, else gone.
    async fn join(self: Arc<Self>, i: usize, ssid: String, address: Ipv4Addr) {
        tokio::time::sleep(Duration::from_secs(1)).await;
        if self.stop.load(Ordering::Relaxed) {
            return;
        }
        let (name, reachable) = {
            let w = lock(&self.world);
            let d = &w.drones[i];
            let reachable = d.shell.network(&ssid).is_some_and(|n| n.reachable);
            (d.name.clone(), reachable)
        };
        let old = lock(&self.ports)[i].addr;
        self.unplug(i);
        if !reachable || !address.is_loopback() {
            tracing::info!("{name} joined {ssid:?} as {address}: off this network");
            return;
        }
        let addr = DroneAddr {
            ip: IpAddr::V4(address),
            ..old
        };
        match Bound::bind(&name, addr, self.telnet_port).await {
            Ok(bound) => {
                tracing::info!("{name} joined {ssid:?}: now on {address}");
                lock(&self.world).drones[i].addr = addr;
                self.serve(i, addr, bound);
            }
            Err(e) => tracing::warn!("{name} joined {ssid:?} but cannot take {address}: {e}"),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Simulator {
    /// Binds every drone's ports and starts the world.
    pub async fn start(config: SimConfig) -> std::io::Result<Self> {
        let now = clock_now();
        let mut seeds = Rng::new(config.seed);
        let mut sockets = Vec::new();
        // Opened before anything runs: a log that cannot be written is an
        // error to the caller, not a line in the log.
        let truth = match &config.truth_log {
            Some(path) => {
                let file = std::fs::File::create(path).map_err(|e| {
                    std::io::Error::new(
                        e.kind(),
                        format!("ground truth log {}: {e}", path.display()),
                    )
                })?;
                let mut w = std::io::BufWriter::new(file);
                writeln!(w, "t,drone,name,x,y,z,roll,pitch,yaw,phase")?;
                Some(w)
            }
            None => None,
        };
        let mut drones = Vec::new();
        for (i, spec) in config.drones.iter().enumerate() {
            sockets.push(Bound::bind(&spec.name, spec.addr, config.telnet_port).await?);
            let mut rng = seeds.fork(i as u64);
            drones.push(SimDrone {
                name: spec.name.clone(),
                addr: spec.addr,
                firmware: Firmware::new(config.firmware.clone(), now, rng.next_u64()),
                body: spec.start,
                faults: Faults::default(),
                cut_until: None,
                nav_peer: None,
                nav_link: FaultyLink::new(rng.next_u64()),
                at_link: FaultyLink::new(rng.next_u64()),
                rng,
                watching: Arc::new(AtomicBool::new(false)),
                keyframe_wanted: Arc::new(AtomicBool::new(false)),
                shell: ShellEmulator::new(config.networks.clone()),
            });
        }
        let scene = Arc::new(Scene::new(config.environment, config.seed));
        let world = Arc::new(Mutex::new(World {
            scene,
            drones,
            weather: config.weather.clone(),
            wind: [0.0; 2],
            weather_rng: seeds.fork(0xA1),
            markers: Vec::new(),
            started: now,
            now,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let mut frames = Vec::new();
        for i in 0..config.drones.len() {
            if !config.video {
                frames.push(None);
                continue;
            }
            let (frames_tx, frames_rx) = mpsc::channel(8);
            frames.push(Some(Arc::new(tokio::sync::Mutex::new(frames_rx))));
            let (world, stop) = (world.clone(), stop.clone());
            std::thread::Builder::new()
                .name(format!("sim-video-{i}"))
                .spawn(move || video_thread(&world, i, &frames_tx, &stop))?;
        }
        let wiring = Arc::new(Wiring {
            world: world.clone(),
            ports: Mutex::new(
                config
                    .drones
                    .iter()
                    .map(|d| DronePorts {
                        addr: d.addr,
                        tasks: Vec::new(),
                    })
                    .collect(),
            ),
            nav_sockets: Mutex::new(vec![None; config.drones.len()]),
            frames,
            telnet_port: config.telnet_port,
            stop: stop.clone(),
        });
        for (i, bound) in sockets.into_iter().enumerate() {
            wiring.serve(i, config.drones[i].addr, bound);
        }
        let tasks = vec![tokio::spawn(physics(world.clone(), wiring.clone(), truth))];
        Ok(Self {
            world,
            wiring,
            tasks,
            stop,
        })
    }

    /// Where each drone answers now (a `wifi join` moves one).
    pub fn addrs(&self) -> Vec<DroneAddr> {
        lock(&self.wiring.ports).iter().map(|p| p.addr).collect()
    }

    /// Runs `f` on the world (poses, firmware, faults) under its lock.
    pub fn with_world<R>(&self, f: impl FnOnce(&mut World) -> R) -> R {
        f(&mut lock(&self.world))
    }

    /// Marks a place in the world, `name`d (metres, x north, y east, z up): the
    /// ground truth logs it once, as a row `t,marker,name,x,y,z,0,0,0,Marker`.
    /// Marking a name again moves it (and logs it again).
    pub fn mark(&self, name: &str, at: [f64; 3]) {
        // One CSV field, whatever it is called.
        let name = name.replace([',', '\n', '\r'], "_");
        self.with_world(|w| {
            w.markers.retain(|(n, _, _)| *n != name);
            w.markers.push((name, at, false));
        });
    }

    /// The true state of drone `i`.
    pub fn body(&self, i: usize) -> Body {
        self.with_world(|w| w.drones[i].body)
    }

    /// What drone `i`'s firmware is doing (on the ground, flying, landing...).
    /// What drone `i`'s firmware counted.
    pub fn stats(&self, i: usize) -> crate::firmware::FirmwareStats {
        self.with_world(|w| w.drones[i].firmware.stats())
    }

    pub fn phase(&self, i: usize) -> Phase {
        self.with_world(|w| w.drones[i].firmware.phase())
    }

    pub fn set_faults(&self, i: usize, faults: Faults) {
        self.with_world(|w| w.drones[i].faults = faults);
    }

    /// Cuts drone `i`'s link (navdata, AT, video) for `duration`.
    pub fn cut_link(&self, i: usize, duration: Duration) {
        self.with_world(|w| w.drones[i].cut_until = Some(clock_now() + duration));
    }

    /// Power-cycles drone `i`'s firmware (the airframe drops if it was flying).
    pub fn reboot(&self, i: usize) {
        self.with_world(|w| {
            let d = &mut w.drones[i];
            d.firmware.reboot(clock_now());
            d.nav_peer = None;
        });
    }
}

/// The longest physics step, seconds: the bodies' integration stays stable.
const MAX_STEP: f64 = 0.05;

/// The longest stall caught up, seconds: a machine suspended for longer did
/// not fly its drones meanwhile.
const MAX_CATCH_UP: f64 = 1.0;

/// How the `elapsed` seconds since the last step are flown: as many equal
/// steps of at most [`MAX_STEP`] as they need. A stall (a loaded machine
/// missing ticks) is caught up, as a real drone's flight would not have paused
/// for it, up to [`MAX_CATCH_UP`].
fn catch_up(elapsed: f64) -> (usize, f64) {
    let elapsed = elapsed.clamp(0.0, MAX_CATCH_UP);
    let steps = ((elapsed / MAX_STEP).ceil() as usize).max(1);
    (steps, elapsed / steps as f64)
}

/// Steps the world at 200 Hz in real time and sends navdata as it falls due.
async fn physics(
    world: Arc<Mutex<World>>,
    wiring: Arc<Wiring>,
    mut truth: Option<std::io::BufWriter<std::fs::File>>,
) {
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut next_truth = 0.0;
    let mut outgoing = Vec::new();
    // The steps of a tick: each one's instant and wind.
    let mut steps_due = Vec::new();
    loop {
        tick.tick().await;
        let now = clock_now();
        {
            let mut w = lock(&world);
            let (steps, dt) = catch_up(now.duration_since(w.now).as_secs_f64());
            let t = w.time(now);
            w.now = now;
            let w = &mut *w;
            // Each step at its own instant: the firmware's timers and its
            // drift see the stall's time pass too.
            steps_due.clear();
            for k in (0..steps).rev() {
                let ahead = Duration::from_secs_f64(dt * k as f64);
                w.wind = w.weather.step(dt, &mut w.weather_rng);
                steps_due.push((now.checked_sub(ahead).unwrap_or(now), w.wind));
            }
            for (i, d) in w.drones.iter_mut().enumerate() {
                while let Some(datagram) = d.at_link.pop_due(now) {
                    if !d.cut(now) {
                        d.firmware.handle_at(now, &datagram, &d.body);
                    }
                }
                for &(at, wind) in &steps_due {
                    d.firmware.update_in(at, dt, &mut d.body, wind);
                }
                while let Some(mut packet) = d.firmware.poll_navdata(now, &d.body) {
                    if d.rng.chance(d.faults.corrupt_checksum) {
                        let last = packet.len() - 1;
                        packet[last] ^= 0x5A;
                    }
                    let faults = d.faults.navdata;
                    d.nav_link.push(now, &faults, packet);
                }
                while let Some(packet) = d.nav_link.pop_due(now) {
                    if let (Some(peer), false) = (d.nav_peer, d.cut(now)) {
                        outgoing.push((i, peer, packet));
                    }
                }
            }
            if let Some(log) = &mut truth
                && t >= next_truth
            {
                next_truth = t + 0.05;
                for (i, d) in w.drones.iter().enumerate() {
                    let b = &d.body;
                    let _ = writeln!(
                        log,
                        "{t:.3},{i},{},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:?}",
                        d.name,
                        b.position[0],
                        b.position[1],
                        b.position[2],
                        b.roll,
                        b.pitch,
                        b.yaw,
                        d.firmware.phase()
                    );
                }
                for (name, at, logged) in w.markers.iter_mut().filter(|m| !m.2) {
                    let _ = writeln!(
                        log,
                        "{t:.3},marker,{name},{:.4},{:.4},{:.4},0,0,0,Marker",
                        at[0], at[1], at[2]
                    );
                    *logged = true;
                }
                let _ = log.flush();
            }
        }
        if !outgoing.is_empty() {
            let sockets = lock(&wiring.nav_sockets).clone();
            for (i, peer, packet) in outgoing.drain(..) {
                if let Some(socket) = &sockets[i] {
                    let _ = socket.try_send_to(&packet, peer);
                }
            }
        }
    }
}

async fn serve_navdata(world: Arc<Mutex<World>>, i: usize, socket: Arc<UdpSocket>) {
    let mut buf = [0u8; 1500];
    while let Ok((_, from)) = socket.recv_from(&mut buf).await {
        let now = clock_now();
        let mut w = lock(&world);
        let d = &mut w.drones[i];
        if !d.cut(now) {
            // Navdata goes to whoever sent the latest wake-up.
            d.nav_peer = Some(from);
            d.firmware.wake_up(now);
        }
    }
}

/// The drone's telnet shell: one session per connection, each line run by
/// the drone's [`ShellEmulator`] as it arrives.
async fn serve_telnet(wiring: Arc<Wiring>, i: usize, listener: TcpListener) {
    // Held here, so that the sessions end with the listener when the drone
    // leaves its address, as a real drone's do when its network changes.
    let mut sessions = tokio::task::JoinSet::new();
    while let Ok((stream, _)) = listener.accept().await {
        while sessions.try_join_next().is_some() {}
        sessions.spawn(telnet_session(wiring.clone(), i, stream));
    }
}

async fn telnet_session(wiring: Arc<Wiring>, i: usize, stream: tokio::net::TcpStream) {
    use tokio::io::AsyncBufReadExt;
    let (read, mut write) = stream.into_split();
    let banner = lock(&wiring.world).drones[i].shell.banner();
    if write.write_all(banner.as_bytes()).await.is_err() {
        return;
    }
    let mut lines = tokio::io::BufReader::new(read).lines();
    while let Ok(Some(line)) = lines.next_line().await {
        let (shown, effect) = lock(&wiring.world).drones[i].shell.line(&line);
        if let Some(Effect::Join { ssid, address }) = effect {
            tokio::spawn(wiring.clone().join(i, ssid, address));
        }
        if write.write_all(shown.as_bytes()).await.is_err() {
            return;
        }
    }
}

async fn serve_at(world: Arc<Mutex<World>>, i: usize, socket: UdpSocket) {
    let mut buf = [0u8; 4096];
    while let Ok((n, _)) = socket.recv_from(&mut buf).await {
        let now = clock_now();
        let mut w = lock(&world);
        let d = &mut w.drones[i];
        let faults = d.faults.at;
        d.at_link.push(now, &faults, buf[..n].to_vec());
    }
}

async fn serve_video(
    world: Arc<Mutex<World>>,
    i: usize,
    listener: TcpListener,
    frames: EncodedFrames,
    (watching, keyframe_wanted): (Arc<AtomicBool>, Arc<AtomicBool>),
) {
    let mut frames = frames.lock().await;
    while let Ok((mut stream, _)) = listener.accept().await {
        let _ = stream.set_nodelay(true);
        // Frames rendered before anyone watched are stale.
        while frames.try_recv().is_ok() {}
        keyframe_wanted.store(true, Ordering::Relaxed);
        watching.store(true, Ordering::Relaxed);
        while let Some(bytes) = frames.recv().await {
            let (stalled, cut) = {
                let w = lock(&world);
                let d = &w.drones[i];
                (d.faults.video_stall, d.cut(clock_now()))
            };
            if stalled || cut {
                continue;
            }
            if stream.write_all(&bytes).await.is_err() {
                break;
            }
        }
        watching.store(false, Ordering::Relaxed);
    }
}

/// Renders and encodes drone `i`'s front camera at 30 fps while someone watches.
fn video_thread(world: &Mutex<World>, i: usize, frames: &mpsc::Sender<Vec<u8>>, stop: &AtomicBool) {
    let camera = Camera::ardrone_front();
    let config = EncoderConfig::default();
    let mut encoder = match VideoEncoder::new(config) {
        Ok(e) => e,
        Err(e) => {
            tracing::error!("drone {i}: no video: {e}");
            return;
        }
    };
    let (watching, keyframe_wanted, scene) = {
        let w = lock(world);
        let d = &w.drones[i];
        (
            d.watching.clone(),
            d.keyframe_wanted.clone(),
            w.scene.clone(),
        )
    };
    let period = Duration::from_secs_f64(1.0 / f64::from(config.fps));
    let mut image = RgbImage::new(camera.width, camera.height);
    let mut next = Instant::now();
    let mut frame = 0u64;
    let phase = (i as f64 + 1.0) * 1.7;
    while !stop.load(Ordering::Relaxed) && !frames.is_closed() {
        if !watching.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(50));
            next = Instant::now();
            continue;
        }
        let now = Instant::now();
        if now < next {
            std::thread::sleep(next - now);
        }
        next += period;
        if next < Instant::now() {
            // Fell behind (a loaded machine): drop frames rather than queue them.
            next = Instant::now() + period;
        }
        let (pose, others, t) = {
            let w = lock(world);
            let t = w.time(w.now);
            let pose = Pose::front_camera(&w.drones[i].body);
            let others: Vec<DroneLook> = w
                .drones
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, d)| d.look(t))
                .collect();
            (pose, others, t)
        };
        // Auto-exposure breathing slowly, and fresh sensor noise every frame.
        let imaging = Imaging {
            exposure: (1.0 + 0.06 * (t * 0.9 + phase).sin() + 0.03 * (t * 2.3).sin()) as f32,
            noise: 2.5,
            frame_seed: frame ^ ((i as u64) << 40),
            every_ray: false,
        };
        render(&camera, &scene, &pose, &others, &imaging, &mut image);
        frame += 1;
        let keyframe = keyframe_wanted.swap(false, Ordering::Relaxed);
        match encoder.encode(&image, (t * 1000.0) as u32, keyframe) {
            Ok(encoded) => {
                for f in encoded {
                    // A full channel means the socket is behind: drop, never queue.
                    let _ = frames.try_send(f.to_bytes());
                }
            }
            Err(e) => tracing::warn!("drone {i}: encoding failed: {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stall_is_flown_in_bounded_steps_not_dropped() {
        // A normal tick: one step of its length.
        assert_eq!(catch_up(0.005), (1, 0.005));
        // A 230 ms stall: five steps that add up to it.
        let (steps, dt) = catch_up(0.23);
        assert_eq!(steps, 5);
        assert!(dt <= MAX_STEP && (steps as f64 * dt - 0.23).abs() < 1e-12);
        // A suspended machine: a second caught up, no more.
        let (steps, dt) = catch_up(30.0);
        assert!((steps as f64 * dt - MAX_CATCH_UP).abs() < 1e-12 && dt <= MAX_STEP);
        // A clock that went back steps nothing.
        assert_eq!(catch_up(-1.0), (1, 0.0));
    }
}
