//! The drone's telnet shell as the ground station reads it: any bytes from the
//! drone (negotiation, echo, output, markers) and any scan listing are taken in
//! without a panic, and only commands that were asked for are reported done.
#![no_main]

use ardrone::proto::shell::{Shell, WifiJoin};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut shell = Shell::new();
    let (first, _) = shell.run("iwlist ath0 scanning");
    let (second, _) = shell.run("true");
    for piece in data.chunks(7) {
        let (_, done) = shell.push(piece);
        assert!(done.iter().all(|r| r.id == first || r.id == second));
    }
    let join = WifiJoin::new(
        "mrocs-field",
        [127, 0, 50, 11].into(),
        [255, 255, 255, 0].into(),
        false,
    )
    .unwrap();
    let _ = join.check_scan(&String::from_utf8_lossy(data));
});
