//! The scripted firmware on real loopback sockets: UDP navdata and AT, TCP control,
//! and TCP video that replays real PaVE frames in awkward chunk sizes.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use bytes::Bytes;
use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::task::JoinHandle;

use crate::drone::DroneAddr;
use crate::drone_side::serve_control;
use crate::proto::pave::{PaveDecoder, PaveFrame};
use crate::testing::ScriptedDrone;

/// Faults a test can switch on while the drone runs.
#[derive(Debug, Default, Clone, Copy)]
pub struct Knobs {
    /// Stop sending navdata (the link looks dead from the client).
    pub mute_navdata: bool,
    /// Ignore every AT datagram.
    pub drop_at: bool,
    /// Send a corrupted copy (bad checksum) before every navdata packet.
    pub corrupt_navdata: bool,
    /// Stop sending video without closing the connection.
    pub stall_video: bool,
    /// Close the current video connection (cleared once done).
    pub drop_video_connection: bool,
}

/// A loopback AR.Drone for tests. Dropping it stops every task.
#[derive(Debug)]
pub struct LoopbackDrone {
    pub addr: DroneAddr,
    firmware: Arc<Mutex<ScriptedDrone>>,
    knobs: Arc<Mutex<Knobs>>,
    tasks: Vec<JoinHandle<()>>,
}

impl Drop for LoopbackDrone {
    fn drop(&mut self) {
        for task in &self.tasks {
            task.abort();
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A loopback address of its own for each call in this process (127.x.y.z, never
/// 127.0.0.1), so tests and test binaries running at once never share ports.
pub fn unique_loopback_ip() -> IpAddr {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let pid = std::process::id();
    IpAddr::V4(Ipv4Addr::new(
        127,
        10 + (pid % 200) as u8,
        (pid / 200 % 256) as u8,
        2 + (n % 250) as u8,
    ))
}

impl LoopbackDrone {
    /// A landed drone in bootstrap mode on `ip` with the standard ports, streaming
    /// `video` frames (in a loop, renumbered) at 30 fps.
    pub async fn start(ip: IpAddr, video: Vec<PaveFrame>) -> std::io::Result<Self> {
        Self::start_with(DroneAddr::new(ip), ScriptedDrone::new(), video).await
    }

    pub async fn start_with(
        addr: DroneAddr,
        firmware: ScriptedDrone,
        video: Vec<PaveFrame>,
    ) -> std::io::Result<Self> {
        let firmware = Arc::new(Mutex::new(firmware));
        let knobs = Arc::new(Mutex::new(Knobs::default()));
        let navdata = UdpSocket::bind(addr.navdata_addr()).await?;
        let at = UdpSocket::bind(addr.at_addr()).await?;
        let control = TcpListener::bind(addr.control_addr()).await?;
        let video_listener = TcpListener::bind(addr.video_addr()).await?;
        let tasks = vec![
            tokio::spawn(serve_navdata(navdata, firmware.clone(), knobs.clone())),
            tokio::spawn(serve_at(at, firmware.clone(), knobs.clone())),
            tokio::spawn(serve_control(control, {
                let firmware = firmware.clone();
                move || lock(&firmware).take_dump()
            })),
            tokio::spawn(serve_video(video_listener, video, knobs.clone())),
        ];
        Ok(Self {
            addr,
            firmware,
            knobs,
            tasks,
        })
    }

    pub fn firmware(&self) -> MutexGuard<'_, ScriptedDrone> {
        lock(&self.firmware)
    }

    pub fn knobs(&self) -> MutexGuard<'_, Knobs> {
        lock(&self.knobs)
    }
}

/// The frames of a PaVE capture, for [`LoopbackDrone::start`].
pub fn frames_of(capture: &[u8]) -> Vec<PaveFrame> {
    let mut decoder = PaveDecoder::new();
    decoder.push(capture);
    std::iter::from_fn(|| decoder.next_frame()).collect()
}

async fn serve_navdata(
    socket: UdpSocket,
    firmware: Arc<Mutex<ScriptedDrone>>,
    knobs: Arc<Mutex<Knobs>>,
) {
    let mut peer: Option<SocketAddr> = None;
    let mut buf = [0u8; 64];
    let mut next = tokio::time::Instant::now();
    loop {
        tokio::select! {
            received = socket.recv_from(&mut buf) => {
                if let Ok((_, from)) = received {
                    // Any datagram is a wake-up; the drone answers whoever sent it.
                    peer = Some(from);
                    lock(&firmware).peer = true;
                }
            }
            () = tokio::time::sleep_until(next) => {
                let (packet, period) = {
                    let mut fw = lock(&firmware);
                    (fw.navdata(Instant::now()), fw.navdata_period())
                };
                next += period;
                if let (Some(packet), Some(to)) = (packet, peer) {
                    let Knobs { mute_navdata, corrupt_navdata, .. } = *lock(&knobs);
                    if corrupt_navdata {
                        let mut bad = packet.clone();
                        bad[8] ^= 0x5A;
                        let _ = socket.send_to(&bad, to).await;
                    }
                    if !mute_navdata {
                        let _ = socket.send_to(&packet, to).await;
                    }
                }
            }
        }
    }
}

async fn serve_at(
    socket: UdpSocket,
    firmware: Arc<Mutex<ScriptedDrone>>,
    knobs: Arc<Mutex<Knobs>>,
) {
    let mut buf = [0u8; 2048];
    while let Ok((n, _)) = socket.recv_from(&mut buf).await {
        if !lock(&knobs).drop_at {
            lock(&firmware).handle_at(Instant::now(), &buf[..n]);
        }
    }
}

async fn serve_video(listener: TcpListener, frames: Vec<PaveFrame>, knobs: Arc<Mutex<Knobs>>) {
    while let Ok((stream, _)) = listener.accept().await {
        // One client at a time, as the drone does.
        stream_video(stream, &frames, &knobs).await;
    }
}

/// Sends the frames in a loop at 30 fps, renumbered, cut into chunks of awkward sizes.
async fn stream_video(mut stream: TcpStream, frames: &[PaveFrame], knobs: &Mutex<Knobs>) {
    if frames.is_empty() {
        return;
    }
    const CHUNKS: [usize; 6] = [1, 7, 63, 64, 1000, 1460];
    let mut chunk = 0;
    let mut tick = tokio::time::interval(Duration::from_millis(33));
    for i in 0u32.. {
        tick.tick().await;
        {
            let mut k = lock(knobs);
            if std::mem::take(&mut k.drop_video_connection) {
                return;
            }
            if k.stall_video {
                continue;
            }
        }
        let source = &frames[i as usize % frames.len()];
        let mut frame = PaveFrame {
            header: source.header,
            header_extension: source.header_extension.clone(),
            payload: Bytes::clone(&source.payload),
        };
        frame.header.frame_number = 1 + i;
        frame.header.timestamp = i.wrapping_mul(33);
        let bytes = frame.to_bytes();
        let mut rest = &bytes[..];
        while !rest.is_empty() {
            let n = CHUNKS[chunk % CHUNKS.len()].min(rest.len());
            chunk += 1;
            if stream.write_all(&rest[..n]).await.is_err() {
                return;
            }
            rest = &rest[n..];
        }
    }
}
