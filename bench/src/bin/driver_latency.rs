//! Driver latency on loopback, two figures:
//! - navdata: from a datagram leaving the (scripted) drone's socket to the
//!   telemetry `watch` showing it, over 2000 packets at 200 Hz; p50, p99, max;
//! - AT tick jitter: the spread of intervals between the driver's AT datagrams
//!   (30 ms ticks) as the drone receives them, idle and with every core busy.
//!
//!   driver_latency [PACKETS]      prints one JSON object

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use ardrone::proto::navdata::DroneState;
use ardrone::proto::session::SessionConfig;
use ardrone::testing::{ScriptedDrone, unique_loopback_ip};
use ardrone::{ConnectOptions, Drone, DroneAddr};
use tokio::net::UdpSocket;

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let packets: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2000);
    let addr = DroneAddr::new(unique_loopback_ip());
    let firmware = Arc::new(Mutex::new(ScriptedDrone::new()));
    let sent: Arc<Mutex<HashMap<u32, Instant>>> = Arc::default();
    let at_arrivals: Arc<Mutex<Vec<Instant>>> = Arc::default();
    tokio::spawn(serve_navdata(
        UdpSocket::bind(addr.navdata_addr()).await?,
        firmware.clone(),
        sent.clone(),
    ));
    tokio::spawn(serve_at(
        UdpSocket::bind(addr.at_addr()).await?,
        firmware.clone(),
        at_arrivals.clone(),
    ));

    // Full navdata: ~200 Hz, as a closed-loop controller would use.
    let session = SessionConfig {
        navdata_demo: false,
        ..SessionConfig::default()
    };
    let drone = Drone::connect(
        addr,
        ConnectOptions {
            session,
            ..ConnectOptions::default()
        },
    )
    .await?;
    let mut telemetry = drone.telemetry();
    let mut latencies = Vec::with_capacity(packets);
    while latencies.len() < packets {
        telemetry.changed().await?;
        let seen = Instant::now();
        let Some(seq) = telemetry
            .borrow_and_update()
            .navdata
            .as_ref()
            .map(|n| n.sequence)
        else {
            continue;
        };
        if let Some(at) = sent.lock().map_err(|_| "poisoned")?.remove(&seq) {
            latencies.push(seen.duration_since(at));
        }
    }
    let navdata = percentiles(&mut latencies);

    let idle = tick_jitter(&at_arrivals, Duration::from_secs(3)).await;
    let stop = Arc::new(AtomicBool::new(false));
    let hogs: Vec<_> = (0..std::thread::available_parallelism().map_or(2, |n| n.get()))
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                x
            })
        })
        .collect();
    let loaded = tick_jitter(&at_arrivals, Duration::from_secs(3)).await;
    stop.store(true, Ordering::Relaxed);
    for h in hogs {
        let _ = h.join();
    }
    drop(drone);
    println!(
        "{{\"navdata_to_watch_us\":{navdata},\"at_tick_jitter_idle_us\":{idle},\"at_tick_jitter_loaded_us\":{loaded}}}"
    );
    Ok(())
}

/// `{"p50":..,"p99":..,"max":..,"n":..}` in microseconds.
fn percentiles(samples: &mut [Duration]) -> String {
    samples.sort();
    let at =
        |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize].as_secs_f64() * 1e6;
    format!(
        "{{\"p50\":{:.1},\"p99\":{:.1},\"max\":{:.1},\"n\":{}}}",
        at(0.5),
        at(0.99),
        at(1.0),
        samples.len()
    )
}

/// |interval − 30 ms| between consecutive AT datagrams over `window`.
async fn tick_jitter(arrivals: &Mutex<Vec<Instant>>, window: Duration) -> String {
    arrivals.lock().map(|mut a| a.clear()).ok();
    tokio::time::sleep(window).await;
    let times = arrivals.lock().map(|a| a.clone()).unwrap_or_default();
    let mut deviations: Vec<Duration> = times
        .windows(2)
        .map(|w| {
            let interval = w[1].duration_since(w[0]);
            interval.abs_diff(Duration::from_millis(30))
        })
        .collect();
    if deviations.is_empty() {
        return "null".into();
    }
    percentiles(&mut deviations)
}

async fn serve_navdata(
    socket: UdpSocket,
    firmware: Arc<Mutex<ScriptedDrone>>,
    sent: Arc<Mutex<HashMap<u32, Instant>>>,
) {
    let mut buf = [0u8; 64];
    let Ok((_, peer)) = socket.recv_from(&mut buf).await else {
        return;
    };
    if let Ok(mut fw) = firmware.lock() {
        fw.peer = true;
    }
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    loop {
        tick.tick().await;
        let packet = firmware
            .lock()
            .ok()
            .and_then(|mut fw| fw.navdata(Instant::now()));
        let Some(packet) = packet else { continue };
        let seq = u32::from_le_bytes([packet[8], packet[9], packet[10], packet[11]]);
        let full_mode = DroneState::from_bits_retain(u32::from_le_bytes([
            packet[4], packet[5], packet[6], packet[7],
        ]))
        .intersection(DroneState::NAVDATA_DEMO | DroneState::NAVDATA_BOOTSTRAP)
        .is_empty();
        let at = Instant::now();
        if socket.send_to(&packet, peer).await.is_ok()
            && full_mode
            && let Ok(mut s) = sent.lock()
        {
            s.insert(seq, at);
        }
    }
}

async fn serve_at(
    socket: UdpSocket,
    firmware: Arc<Mutex<ScriptedDrone>>,
    arrivals: Arc<Mutex<Vec<Instant>>>,
) {
    let mut buf = [0u8; 2048];
    while let Ok((n, _)) = socket.recv_from(&mut buf).await {
        let now = Instant::now();
        if let Ok(mut a) = arrivals.lock() {
            a.push(now);
        }
        if let Ok(mut fw) = firmware.lock() {
            fw.handle_at(now, &buf[..n]);
        }
    }
}
