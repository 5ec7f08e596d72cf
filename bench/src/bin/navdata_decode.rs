//! Times navdata decoding of a full packet and prints one JSON line, for
//! `bench/navdata-vs-node.sh` to set beside node-ar-drone.
//!
//! The packet is the real capture with tag 27 sent as the 216-byte GPS block of
//! firmware 2.4.x: node-ar-drone 0.3.3 always reads tag 27 as GPS and throws on the
//! capture's 12-byte `zimmu_3000` block, so this is the full packet both can decode.
//!
//!   navdata_decode [ROUNDS] [--write PATH]   (PATH receives the packet's bytes)

use std::hint::black_box;
use std::time::Duration;

use ardrone::proto::navdata::{Gps, Navdata};
use mrocs_bench::{NAVDATA_FULL, ns_per_call};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rounds = args.first().and_then(|a| a.parse().ok()).unwrap_or(5);
    let packet = full_packet_with_gps()?;
    if let Some(at) = args.iter().position(|a| a == "--write") {
        let path = args.get(at + 1).ok_or("--write needs a path")?;
        std::fs::write(path, &packet)?;
    }
    let ns = ns_per_call(rounds, Duration::from_millis(400), || {
        let _ = black_box(Navdata::decode(black_box(&packet)));
    });
    println!(
        r#"{{"impl":"mrocs","ns_per_decode":{ns:.1},"bytes":{}}}"#,
        packet.len()
    );
    Ok(())
}

fn full_packet_with_gps() -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let mut nav = Navdata::decode(NAVDATA_FULL)?;
    nav.options.zimmu_3000 = None;
    nav.options.gps = Some(Gps {
        latitude: 48.858_37,
        longitude: 2.294_481,
        elevation: 35.0,
        nb_satellites: 8,
        ..Gps::default()
    });
    Ok(nav.to_bytes())
}
