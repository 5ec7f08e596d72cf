//! The incremental PaVE decoder: the first byte picks a chunk size, the rest is the
//! stream. It never panics; its frames re-encode and decode back; feeding the same
//! bytes whole gives the same frames.
#![no_main]

use ardrone::proto::pave::PaveDecoder;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, stream)) = data.split_first() else { return };
    let chunk = chunk as usize + 1;
    let mut decoder = PaveDecoder::with_max_payload(1 << 16);
    let mut frames = Vec::new();
    for piece in stream.chunks(chunk) {
        decoder.push(piece);
        frames.extend(std::iter::from_fn(|| decoder.next_frame()));
    }
    let mut whole = PaveDecoder::with_max_payload(1 << 16);
    whole.push(stream);
    let whole_frames: Vec<_> = std::iter::from_fn(|| whole.next_frame()).collect();
    assert_eq!(frames, whole_frames, "chunking changed the frames");
    for frame in frames {
        let mut again = PaveDecoder::with_max_payload(1 << 16);
        again.push(&frame.to_bytes());
        assert_eq!(again.next_frame().as_ref(), Some(&frame));
    }
});
