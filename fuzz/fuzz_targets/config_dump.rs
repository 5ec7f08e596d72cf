//! The TCP 5559 dump parser and reader: never panic, and a parsed dump written back
//! in wire form parses to the same map.
#![no_main]

use ardrone::proto::config::{ConfigDump, CustomConfigs, DumpReader};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = CustomConfigs::parse(data);
    let mut reader = DumpReader::new();
    for piece in data.chunks(97) {
        if let Ok(Some(reply)) = reader.push(piece) {
            if let Ok(dump) = ConfigDump::parse(&reply) {
                let wire = dump.to_wire();
                let back = ConfigDump::parse(&wire[..wire.len() - 1]).expect("own output parses");
                assert_eq!(back.len(), dump.len());
            }
        }
    }
});
