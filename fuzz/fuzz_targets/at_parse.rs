//! AT datagram parsing: never panics, and every command that parses re-encodes to
//! text that parses back to the same encoding.
#![no_main]

use ardrone::proto::at::parse_datagram;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(commands) = parse_datagram(data) else { return };
    for parsed in commands.flatten() {
        let mut encoded = Vec::new();
        parsed.command.encode(parsed.seq, &mut encoded);
        let again: Vec<_> = parse_datagram(&encoded).expect("one command fits").collect();
        assert_eq!(again.len(), 1);
        let again = again.into_iter().next().unwrap().expect("re-encoded command parses");
        assert_eq!(again.seq, parsed.seq);
        let mut twice = Vec::new();
        again.command.encode(again.seq, &mut twice);
        assert_eq!(twice, encoded);
    }
});
