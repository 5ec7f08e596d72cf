//! The protocol core against real captures from real drones (node-ar-drone's
//! MIT-licensed test fixtures; see `tests/fixtures/README.md`). Expected values are
//! those given in the protocol reference.

use ardrone::proto::navdata::{Checksum, ControlState, MajorState, Navdata, NavdataError};
use ardrone::proto::pave::{FrameType, PaveDecoder, PaveFrame};

const NAVDATA: &[u8] = include_bytes!("fixtures/navdata-2012.bin");
const PAVE: &[u8] = include_bytes!("fixtures/pave-68.bin");

fn close(a: f32, b: f64) -> bool {
    (a as f64 - b).abs() <= b.abs() * 1e-6 + 1e-9
}

#[test]
fn navdata_capture_decodes_to_the_documented_values() {
    let (nav, checksum) = Navdata::decode_unverified(NAVDATA).expect("decodes");
    assert_eq!(checksum, Checksum::Valid(36358));
    assert_eq!(nav.state.bits(), 0x4f80_00d0);
    assert_eq!(nav.sequence, 300711);
    assert_eq!(nav.vision_defined, 1);

    let demo = nav.options.demo.expect("demo");
    assert_eq!(demo.ctrl_state, 0x0002_0000);
    assert_eq!(
        ControlState::from_raw(demo.ctrl_state).major,
        MajorState::Landed
    );
    assert_eq!(demo.vbat_flying_percentage, 50);
    assert_eq!((demo.theta, demo.phi, demo.psi), (2974.0, 550.0, 1933.0));
    assert_eq!(demo.altitude, 0);
    assert!(close(demo.vx, 0.0585307739675045));
    assert!(close(demo.vy, -0.8817979097366333));

    let time = nav.options.time.expect("time");
    assert_eq!(time.time, 0x2d4e_f0b5);
    assert_eq!((time.time >> 21, time.time & 0x1F_FFFF), (362, 979125));

    let raw = nav.options.raw_measures.expect("raw_measures");
    assert_eq!(raw.raw_accs, [2040, 2036, 2528]);
    assert_eq!(raw.raw_gyros, [-23, 15, 0]);
    assert_eq!(raw.vbat_raw, 11686);
    assert_eq!(raw.us_association_echo, 3758);
    assert_eq!(raw.us_courbe_temps, 21423);
    assert_eq!(raw.us_courbe_ref, 120);
    assert_eq!(raw.sum_echo, 3539193);
    assert_eq!(raw.alt_temp_raw, 243);

    let phys = nav.options.phys_measures.expect("phys_measures");
    assert!(close(phys.accs_temp, 45.309303283691406));
    assert_eq!(phys.gyro_temp, 55738);
    assert!(close(phys.phys_accs[0], 80.2970962524414));
    assert!(close(phys.phys_accs[1], -33.318603515625));
    assert!(close(phys.phys_accs[2], -942.5283203125));

    let offsets = nav.options.gyros_offsets.expect("gyros_offsets");
    assert!(close(offsets.offset_g[0], -0.5329172611236572));
    assert!(close(offsets.offset_g[1], 0.1788240224123001));
    assert_eq!(offsets.offset_g[2], 0.0);
    let euler = nav.options.euler_angles.expect("euler_angles");
    assert_eq!((euler.theta_a, euler.phi_a), (4866.0, 2024.0));
    let trims = nav.options.trims.expect("trims");
    assert!(close(trims.euler_angles_trim_theta, 3028.916015625));
    assert!(close(trims.euler_angles_trim_phi, 1544.318359375));
    let pwm = nav.options.pwm.expect("pwm");
    assert_eq!(
        [
            pwm.sat_motor1,
            pwm.sat_motor2,
            pwm.sat_motor3,
            pwm.sat_motor4
        ],
        [255; 4]
    );
    let altitude = nav.options.altitude.expect("altitude");
    assert_eq!(
        (altitude.altitude_vision, altitude.altitude_raw),
        (243, 243)
    );
    let vision_raw = nav.options.vision_raw.expect("vision_raw");
    assert!(close(vision_raw.vision_tx_raw, 1.3266397714614868));
    assert!(close(vision_raw.vision_ty_raw, -0.7230937480926514));
    assert_eq!(nav.options.vision.expect("vision").vision_state, 2);
    assert_eq!(nav.options.watchdog.expect("watchdog").watchdog, 4822);
    let video = nav.options.video_stream.expect("video_stream");
    assert_eq!((video.frame_size, video.frame_number), (4597, 46105));
    let pressure = nav.options.pressure_raw.expect("pressure_raw");
    assert_eq!(
        (
            pressure.up,
            pressure.ut,
            pressure.temperature_meas,
            pressure.pression_meas
        ),
        (39148, 32556, 435, 101586)
    );
    let magneto = nav.options.magneto.expect("magneto");
    assert_eq!((magneto.mx, magneto.my, magneto.mz), (30, -56, 80));
    assert!(close(magneto.magneto_radius, 387.31146240234375));
    assert_eq!(
        (magneto.magneto_calibration_ok, magneto.magneto_state),
        (1, 2)
    );
    let kalman = nav.options.kalman_pressure.expect("kalman_pressure");
    assert_eq!(kalman.offset_pressure, 101580.0);
    assert!(close(kalman.cov_alt, 0.0005193915567360818));
    assert_eq!(kalman.bool_effet_sol, 1);
    assert_eq!(nav.options.wifi.expect("wifi").link_quality, 0);
    assert!(
        nav.options.zimmu_3000.is_some(),
        "tag 27 is the 12-byte zimmu_3000 block"
    );
    assert!(nav.options.gps.is_none());
    assert!(nav.options.unknown.is_empty());
    assert_eq!(nav.options.names().len(), 28, "tags 0..=27");
}

#[test]
fn navdata_capture_reencodes_byte_for_byte() {
    let nav = Navdata::decode(NAVDATA).expect("decodes");
    assert_eq!(nav.to_bytes(), NAVDATA);
}

#[test]
fn navdata_capture_negative_cases() {
    // go-ardrone's case: one payload byte incremented.
    let mut bumped = NAVDATA.to_vec();
    bumped[20] += 1;
    assert_eq!(
        Navdata::decode(&bumped),
        Err(NavdataError::ChecksumMismatch {
            computed: 36359,
            received: 36358
        })
    );
    for cut in [0, 15, 17, 100, NAVDATA.len() - 1] {
        let err = Navdata::decode(&NAVDATA[..cut]).unwrap_err();
        assert!(
            matches!(
                err,
                NavdataError::TooShort { .. }
                    | NavdataError::TruncatedOption { .. }
                    | NavdataError::TruncatedOptionHeader { .. }
                    | NavdataError::MissingChecksum
            ),
            "cut at {cut}: {err:?}"
        );
    }
    let mut magic = NAVDATA.to_vec();
    magic[..4].copy_from_slice(&[1, 2, 3, 4]);
    assert!(matches!(
        Navdata::decode(&magic),
        Err(NavdataError::BadMagic(_))
    ));
}

fn frames_of(chunks: impl IntoIterator<Item = Vec<u8>>) -> (Vec<PaveFrame>, PaveDecoder) {
    let mut decoder = PaveDecoder::new();
    let mut frames = Vec::new();
    for chunk in chunks {
        decoder.push(&chunk);
        frames.extend(std::iter::from_fn(|| decoder.next_frame()));
    }
    (frames, decoder)
}

#[test]
fn pave_capture_frames_match_the_documented_headers() {
    let (frames, decoder) = frames_of([PAVE.to_vec()]);
    assert_eq!(frames.len(), 5);
    assert_eq!(decoder.stats().garbage_bytes, 0);
    assert_eq!(decoder.buffered(), 0);
    let first = &frames[0].header;
    assert_eq!(first.header_size, 68);
    assert_eq!(first.kind(), FrameType::Idr);
    assert!(first.is_keyframe());
    assert_eq!(first.frame_number, 245401);
    assert_eq!(first.payload_size, 10180);
    assert_eq!(first.timestamp, 8015353);
    assert_eq!(first.stream_byte_position_lw, 1009151980);
    assert_eq!(first.stream_id, 1);
    assert_eq!((first.header1_size, first.header2_size), (14, 10));
    assert_eq!(
        (first.encoded_stream_width, first.encoded_stream_height),
        (640, 368)
    );
    assert_eq!((first.display_width, first.display_height), (640, 360));
    assert_eq!(frames[0].header_extension.len(), 4);
    assert_eq!(frames[0].payload.len(), 10180);
    assert_eq!(
        &frames[0].payload[..5],
        &[0, 0, 0, 1, 0x67],
        "IDR payloads start with the SPS"
    );
    assert_eq!(
        ardrone::proto::pave::parameter_set_sizes(&frames[0].payload),
        (14, 10)
    );
    for frame in &frames[1..] {
        assert_eq!(frame.header.kind(), FrameType::P);
    }
    // Re-encoding gives back the capture, 68-byte headers included.
    let again: Vec<u8> = frames.iter().flat_map(PaveFrame::to_bytes).collect();
    assert_eq!(again, PAVE);
}

#[test]
fn pave_capture_at_every_chunk_size() {
    let (reference, _) = frames_of([PAVE.to_vec()]);
    for size in 1..=64 {
        let (frames, decoder) = frames_of(PAVE.chunks(size).map(<[u8]>::to_vec));
        assert_eq!(frames, reference, "chunk size {size}");
        assert_eq!(decoder.stats().garbage_bytes, 0);
    }
}

#[test]
fn pave_capture_at_random_splits() {
    let (reference, _) = frames_of([PAVE.to_vec()]);
    // Seeded, so the test is reproducible.
    let mut rng = vision::rng::Rng::new(1);
    for _ in 0..200 {
        let mut chunks = Vec::new();
        let mut rest = PAVE;
        while !rest.is_empty() {
            let n = (rng.next_u64() % 4000) as usize + 1;
            let (head, tail) = rest.split_at(n.min(rest.len()));
            chunks.push(head.to_vec());
            rest = tail;
        }
        let (frames, _) = frames_of(chunks);
        assert_eq!(frames, reference);
    }
}

#[test]
fn pave_capture_with_garbage_spliced_in() {
    let (reference, _) = frames_of([PAVE.to_vec()]);
    let boundaries: Vec<usize> = {
        let mut at = 0;
        reference
            .iter()
            .map(|f| {
                at += f.header.header_size as usize + f.payload.len();
                at
            })
            .collect()
    };
    // Garbage between every frame, including a partial signature and a false one.
    let garbage: &[&[u8]] = &[
        b"xx",
        b"Pa",
        b"PaV",
        b"PaVE\x02\x04\x01\x00junk",
        b"\0\0\0\x01",
    ];
    let mut stream = Vec::new();
    let mut start = 0;
    let mut spliced = 0;
    for (i, &end) in boundaries.iter().enumerate() {
        let g = garbage[i % garbage.len()];
        stream.extend_from_slice(g);
        spliced += g.len();
        stream.extend_from_slice(&PAVE[start..end]);
        start = end;
    }
    for size in [1, 3, 7, 64, 1500, stream.len()] {
        let (frames, decoder) = frames_of(stream.chunks(size).map(<[u8]>::to_vec));
        assert_eq!(frames, reference, "chunk size {size}");
        assert_eq!(
            decoder.stats().garbage_bytes,
            spliced as u64,
            "chunk size {size}"
        );
    }
}

#[test]
fn pave_drop_to_latest_keyframe_on_the_capture() {
    let mut decoder = PaveDecoder::new();
    decoder.push(PAVE);
    let frames = decoder.drain_from_latest_keyframe();
    // The only keyframe is the first frame: nothing is dropped.
    assert_eq!(frames.len(), 5);
    assert_eq!(decoder.stats().dropped_frames, 0);
}
