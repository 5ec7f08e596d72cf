//! Benchmark inputs and timing helpers shared by the criterion benches and the
//! side-by-side runners (which compare this project with a peer in one run).

use std::time::{Duration, Instant};

/// A full (all options, tags 0..=27) navdata packet from a real drone.
pub const NAVDATA_FULL: &[u8] = include_bytes!("../../tests/fixtures/navdata-2012.bin");
/// Five PaVE frames with 68-byte headers from a real drone.
pub const PAVE_68: &[u8] = include_bytes!("../../tests/fixtures/pave-68.bin");

/// Nanoseconds per call of `f`: the best of `rounds` rounds of about `round` each.
/// The best round is the least disturbed by the rest of the machine.
pub fn ns_per_call(rounds: usize, round: Duration, mut f: impl FnMut()) -> f64 {
    // Calibrate a batch that takes roughly a millisecond.
    let mut batch = 1u64;
    loop {
        let start = Instant::now();
        for _ in 0..batch {
            f();
        }
        if start.elapsed() >= Duration::from_millis(1) || batch >= 1 << 30 {
            break;
        }
        batch *= 2;
    }
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let start = Instant::now();
        let mut calls = 0u64;
        while start.elapsed() < round {
            for _ in 0..batch {
                f();
            }
            calls += batch;
        }
        best = best.min(start.elapsed().as_nanos() as f64 / calls as f64);
    }
    best
}
