//! Protocol-core micro-benchmarks: `cargo bench -p mrocs-bench --bench protocol`.

use std::hint::black_box;

use ardrone::proto::at::{AtCommand, DatagramWriter, Pcmd};
use ardrone::proto::navdata::Navdata;
use ardrone::proto::pave::PaveDecoder;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mrocs_bench::{NAVDATA_FULL, PAVE_68};

fn navdata(c: &mut Criterion) {
    let mut group = c.benchmark_group("navdata");
    group.throughput(Throughput::Bytes(NAVDATA_FULL.len() as u64));
    group.bench_function("decode_full", |b| {
        b.iter(|| Navdata::decode(black_box(NAVDATA_FULL)))
    });
    let nav = Navdata::decode(NAVDATA_FULL).expect("fixture decodes");
    let mut out = Vec::with_capacity(2048);
    group.bench_function("encode_full", |b| {
        b.iter(|| {
            out.clear();
            black_box(&nav).encode(&mut out);
        })
    });
    group.finish();
}

fn at(c: &mut Criterion) {
    let tick = [
        AtCommand::takeoff(),
        AtCommand::Pcmd(Pcmd::progressive(0.1, -0.2, 0.3, -0.4)),
    ];
    c.bench_function("at/encode_tick", |b| {
        let mut seq = 1;
        b.iter(|| {
            let mut writer = DatagramWriter::new();
            writer.try_push(&mut seq, black_box(&tick)).expect("fits");
            writer.take()
        })
    });
}

fn pave(c: &mut Criterion) {
    let mut group = c.benchmark_group("pave");
    group.throughput(Throughput::Bytes(PAVE_68.len() as u64));
    group.bench_function("decode_capture_1500b_chunks", |b| {
        b.iter(|| {
            let mut decoder = PaveDecoder::new();
            let mut frames = 0;
            for chunk in PAVE_68.chunks(1500) {
                decoder.push(chunk);
                while decoder.next_frame().is_some() {
                    frames += 1;
                }
            }
            frames
        })
    });
    group.finish();
}

criterion_group!(benches, navdata, at, pave);
criterion_main!(benches);
