//! PaVE (Parrot Video Encapsulation) framing of the TCP 5555 video stream.
//!
//! Each frame is a packed little-endian header starting with `PaVE` followed by one
//! complete Annex-B H.264 access unit. TCP splits both anywhere, headers can be 64 or
//! 68 bytes (always skip `header_size`), and streams may carry garbage; the decoder
//! here resynchronises on the signature and counts what it skips.

use bytes::{Buf, Bytes, BytesMut};

use crate::proto::wire::{Reader, Wire, wire_struct};

pub const SIGNATURE: [u8; 4] = *b"PaVE";
/// The size of `parrot_video_encapsulation_t`, signature included.
pub const BASE_HEADER_SIZE: usize = 64;
/// Header sizes above this are taken as corruption rather than waited for.
const MAX_HEADER_SIZE: usize = 1024;
/// The default bound on one frame's payload (a 720p IDR is a few hundred KB).
pub const DEFAULT_MAX_PAYLOAD: u32 = 4 << 20;

wire_struct! {
    /// The header after the signature, field for field (`SC/video_encapsulation.h`).
    pub struct PaveHeader {
        pub version: u8,
        /// See [`codec`]: 4 is H.264.
        pub video_codec: u8,
        /// Header bytes including the signature: 64, or 68 on some firmware.
        pub header_size: u16,
        pub payload_size: u32,
        pub encoded_stream_width: u16,
        pub encoded_stream_height: u16,
        pub display_width: u16,
        pub display_height: u16,
        pub frame_number: u32,
        /// Milliseconds.
        pub timestamp: u32,
        pub total_chunks: u8,
        pub chunk_index: u8,
        /// See [`FrameType`].
        pub frame_type: u8,
        /// See [`control`].
        pub control: u8,
        pub stream_byte_position_lw: u32,
        pub stream_byte_position_uw: u32,
        pub stream_id: u16,
        pub total_slices: u8,
        pub slice_index: u8,
        /// SPS size in an IDR payload, start code included.
        pub header1_size: u8,
        /// PPS size in an IDR payload, start code included.
        pub header2_size: u8,
        pub reserved2: [u8; 2],
        pub advertised_size: u32,
        pub reserved3: [u8; 12],
    }
}

/// `video_codec` values.
pub mod codec {
    pub const UNKNOWN: u8 = 0;
    pub const VLIB: u8 = 1;
    pub const P264: u8 = 2;
    pub const MPEG4_VISUAL: u8 = 3;
    pub const MPEG4_AVC: u8 = 4;
}

/// `control` bits.
pub mod control {
    /// No payload follows; the frame is sent on the other socket later.
    pub const FRAME_ADVERTISEMENT: u8 = 1 << 0;
    pub const LAST_FRAME_IN_STREAM: u8 = 1 << 1;
}

/// `frame_type` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameType {
    Unknown,
    /// SPS + PPS + an IDR slice.
    Idr,
    I,
    P,
    Headers,
    Other(u8),
}

impl FrameType {
    pub fn from_code(code: u8) -> Self {
        match code {
            0 => Self::Unknown,
            1 => Self::Idr,
            2 => Self::I,
            3 => Self::P,
            4 => Self::Headers,
            n => Self::Other(n),
        }
    }

    pub fn code(self) -> u8 {
        match self {
            Self::Unknown => 0,
            Self::Idr => 1,
            Self::I => 2,
            Self::P => 3,
            Self::Headers => 4,
            Self::Other(n) => n,
        }
    }
}

impl PaveHeader {
    pub fn kind(&self) -> FrameType {
        FrameType::from_code(self.frame_type)
    }

    /// An I or IDR frame's first slice: a decoder can start here (the SDK's rule).
    pub fn is_keyframe(&self) -> bool {
        matches!(self.kind(), FrameType::Idr | FrameType::I) && self.slice_index == 0
    }

    pub fn is_advertisement(&self) -> bool {
        self.control & control::FRAME_ADVERTISEMENT != 0
    }

    pub fn stream_byte_position(&self) -> u64 {
        (self.stream_byte_position_uw as u64) << 32 | self.stream_byte_position_lw as u64
    }

    /// Payload bytes that follow this header on the wire.
    fn wire_payload_size(&self) -> usize {
        if self.is_advertisement() {
            0
        } else {
            self.payload_size as usize
        }
    }
}

/// One frame as it came off the wire.
#[derive(Debug, Clone, PartialEq)]
pub struct PaveFrame {
    pub header: PaveHeader,
    /// Header bytes past the 64 the SDK defines (4 of them with 68-byte headers).
    pub header_extension: Bytes,
    /// One Annex-B access unit; empty for an advertisement.
    pub payload: Bytes,
}

impl PaveFrame {
    /// Appends the frame, setting `header_size` and `payload_size` from what is written.
    pub fn encode(&self, out: &mut Vec<u8>) {
        let mut header = self.header;
        header.header_size = (BASE_HEADER_SIZE + self.header_extension.len()) as u16;
        if !header.is_advertisement() {
            header.payload_size = self.payload.len() as u32;
        }
        out.extend_from_slice(&SIGNATURE);
        header.write(out);
        out.extend_from_slice(&self.header_extension);
        if !header.is_advertisement() {
            out.extend_from_slice(&self.payload);
        }
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(BASE_HEADER_SIZE + self.payload.len());
        self.encode(&mut out);
        out
    }
}

/// What the decoder has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PaveStats {
    pub frames: u64,
    /// Bytes skipped while looking for a signature, or inside a header found invalid.
    pub garbage_bytes: u64,
    /// Times the decoder had to skip bytes to find the next frame.
    pub resyncs: u64,
    /// Complete frames discarded by [`PaveDecoder::drain_from_latest_keyframe`].
    pub dropped_frames: u64,
}

/// An incremental PaVE decoder: push TCP chunks of any size, pull whole frames.
#[derive(Debug)]
pub struct PaveDecoder {
    buf: BytesMut,
    max_payload: u32,
    stats: PaveStats,
}

impl Default for PaveDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl PaveDecoder {
    pub fn new() -> Self {
        Self::with_max_payload(DEFAULT_MAX_PAYLOAD)
    }

    /// A decoder that takes headers announcing more than `max_payload` bytes as
    /// corruption, so a bad length cannot stall the stream for long.
    pub fn with_max_payload(max_payload: u32) -> Self {
        Self {
            buf: BytesMut::with_capacity(64 * 1024),
            max_payload,
            stats: PaveStats::default(),
        }
    }

    pub fn push(&mut self, chunk: &[u8]) {
        self.buf.extend_from_slice(chunk);
    }

    pub fn stats(&self) -> PaveStats {
        self.stats
    }

    /// Bytes received but not yet returned as a frame.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    fn skip_garbage(&mut self, n: usize) {
        self.buf.advance(n);
        self.stats.garbage_bytes += n as u64;
        self.stats.resyncs += 1;
    }

    /// The next complete frame, or `None` until more bytes arrive.
    pub fn next_frame(&mut self) -> Option<PaveFrame> {
        loop {
            match find_signature(&self.buf) {
                Some(0) => {}
                Some(at) => self.skip_garbage(at),
                None => {
                    // Keep a tail that may be the start of a signature split by TCP.
                    let keep = partial_signature_suffix(&self.buf);
                    let garbage = self.buf.len() - keep;
                    if garbage > 0 {
                        self.skip_garbage(garbage);
                    }
                    return None;
                }
            }
            if self.buf.len() < BASE_HEADER_SIZE {
                return None;
            }
            let Ok(header) = PaveHeader::read(&mut Reader::new(&self.buf[SIGNATURE.len()..]))
            else {
                return None;
            };
            let header_size = header.header_size as usize;
            if !(BASE_HEADER_SIZE..=MAX_HEADER_SIZE).contains(&header_size)
                || header.payload_size > self.max_payload
            {
                // Not a real header: skip its signature and look again.
                self.skip_garbage(SIGNATURE.len());
                continue;
            }
            let total = header_size + header.wire_payload_size();
            if self.buf.len() < total {
                self.buf.reserve(total - self.buf.len());
                return None;
            }
            let mut frame = self.buf.split_to(total).freeze();
            let header_extension = frame.slice(BASE_HEADER_SIZE..header_size);
            frame.advance(header_size);
            self.stats.frames += 1;
            return Some(PaveFrame {
                header,
                header_extension,
                payload: frame,
            });
        }
    }

    /// Every complete buffered frame from the last keyframe on; older ones are dropped
    /// (the SDK's `latencyDrop`), so a slow consumer never decodes a backlog. With no
    /// keyframe among them, all complete frames are returned.
    pub fn drain_from_latest_keyframe(&mut self) -> Vec<PaveFrame> {
        let mut frames: Vec<PaveFrame> = std::iter::from_fn(|| self.next_frame()).collect();
        self.stats.dropped_frames += keep_from_latest_keyframe(&mut frames) as u64;
        frames
    }
}

/// Drops the frames before the last keyframe, which a decoder can start from, and
/// returns how many were dropped; without a keyframe, keeps everything.
pub fn keep_from_latest_keyframe(frames: &mut Vec<PaveFrame>) -> usize {
    match frames.iter().rposition(|f| f.header.is_keyframe()) {
        Some(last_key) => {
            frames.drain(..last_key);
            last_key
        }
        None => 0,
    }
}

fn find_signature(buf: &[u8]) -> Option<usize> {
    buf.windows(SIGNATURE.len()).position(|w| w == SIGNATURE)
}

/// How many trailing bytes of `buf` are a proper prefix of the signature.
fn partial_signature_suffix(buf: &[u8]) -> usize {
    (1..SIGNATURE.len())
        .rev()
        .find(|&n| buf.ends_with(&SIGNATURE[..n]))
        .unwrap_or(0)
}

/// Builds the frames of one outgoing stream (the simulator's side): numbers frames,
/// tracks the stream byte position and fills the SPS/PPS sizes of IDR frames.
#[derive(Debug, Clone)]
pub struct PaveEncoder {
    template: PaveHeader,
    next_frame_number: u32,
    stream_position: u64,
}

impl PaveEncoder {
    /// An H.264 stream; `encoded` is the coded size (640×368 for the 360p stream),
    /// `display` what decoders output after cropping (640×360).
    pub fn h264(encoded: (u16, u16), display: (u16, u16), stream_id: u16) -> Self {
        let template = PaveHeader {
            version: 2,
            video_codec: codec::MPEG4_AVC,
            header_size: BASE_HEADER_SIZE as u16,
            encoded_stream_width: encoded.0,
            encoded_stream_height: encoded.1,
            display_width: display.0,
            display_height: display.1,
            total_chunks: 1,
            total_slices: 1,
            stream_id,
            ..PaveHeader::default()
        };
        Self {
            template,
            next_frame_number: 1,
            stream_position: 0,
        }
    }

    /// Frames one access unit.
    pub fn frame(&mut self, payload: Bytes, frame_type: FrameType, timestamp_ms: u32) -> PaveFrame {
        let (header1_size, header2_size) = if frame_type == FrameType::Idr {
            parameter_set_sizes(&payload)
        } else {
            (0, 0)
        };
        let header = PaveHeader {
            payload_size: payload.len() as u32,
            advertised_size: payload.len() as u32,
            frame_number: self.next_frame_number,
            timestamp: timestamp_ms,
            frame_type: frame_type.code(),
            stream_byte_position_lw: self.stream_position as u32,
            stream_byte_position_uw: (self.stream_position >> 32) as u32,
            header1_size,
            header2_size,
            ..self.template
        };
        self.next_frame_number = self.next_frame_number.wrapping_add(1);
        self.stream_position += payload.len() as u64;
        PaveFrame {
            header,
            header_extension: Bytes::new(),
            payload,
        }
    }
}

/// Sizes of the leading SPS and PPS NAL units (start codes included), as the
/// firmware fills `header1_size` and `header2_size`; 0 where absent.
pub fn parameter_set_sizes(payload: &[u8]) -> (u8, u8) {
    let starts = nal_starts(payload);
    let nal_type = |at: usize| payload.get(at).map(|b| b & 0x1F);
    let size_of = |i: usize| -> u8 {
        let begin = starts[i].0;
        let end = starts.get(i + 1).map_or(payload.len(), |s| s.0);
        u8::try_from(end - begin).unwrap_or(0)
    };
    match starts.as_slice() {
        [(_, sps), (_, pps), ..] if nal_type(*sps) == Some(7) && nal_type(*pps) == Some(8) => {
            (size_of(0), size_of(1))
        }
        [(_, sps), ..] if nal_type(*sps) == Some(7) => (size_of(0), 0),
        _ => (0, 0),
    }
}

/// `(start code offset, NAL header offset)` of the first few NAL units.
fn nal_starts(payload: &[u8]) -> Vec<(usize, usize)> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= payload.len() && starts.len() < 3 {
        if payload[i..].starts_with(&[0, 0, 1]) {
            let begin = if i > 0 && payload[i - 1] == 0 {
                i - 1
            } else {
                i
            };
            starts.push((begin, i + 3));
            i += 3;
        } else {
            i += 1;
        }
    }
    starts
}

/// The rate frames came at, from their PaVE timestamps (milliseconds): the
/// frames seen over the time they span (a stall is time too). A stream that
/// restarts (a timestamp going back) starts the count over; a stamp seen again
/// (a stream that stamps nothing) adds nothing. Timestamps wrap at 2³² ms.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrameClock {
    /// The first timestamp of the stretch, the last, and the frames in it.
    span: Option<(u32, u32, u64)>,
}

impl FrameClock {
    pub fn saw(&mut self, timestamp_ms: u32) {
        self.span = match self.span {
            Some((first, last, frames)) => match timestamp_ms.wrapping_sub(last) {
                0 => Some((first, last, frames)),
                ahead if ahead < u32::MAX / 2 => Some((first, timestamp_ms, frames + 1)),
                _ => Some((timestamp_ms, timestamp_ms, 1)),
            },
            None => Some((timestamp_ms, timestamp_ms, 1)),
        };
    }

    /// Frames per second, once the stretch spans at least `least_span_ms`
    /// (and more than nothing).
    pub fn rate_over(&self, least_span_ms: u32) -> Option<f64> {
        let (first, last, frames) = self.span?;
        let span = last.wrapping_sub(first);
        (span >= least_span_ms.max(1)).then(|| (frames - 1) as f64 * 1000.0 / f64::from(span))
    }
}

/// Places frames on the camera's clock by their PaVE timestamps: a stream
/// that loses frames (a loaded sender, a weak link, a reader that fell behind)
/// or delivers them unevenly still stamps each one with when it was taken, and
/// a reader that counts frames as time must see the lost ones as holes rather
/// than have the rest close up over them (a waggle run timed short names a
/// place too near).
///
/// Each frame gets the slot of the `fps` clock nearest its timestamp. A frame
/// whose slot is already filled (a camera running fast, a frame sent twice)
/// is left out; a stream that stamps nothing (one stamp for every frame) has
/// its frames counted, each the next slot; a timestamp going back (a restarted
/// stream) continues from the next slot. Timestamps wrap at 2³² ms.
#[derive(Debug, Clone, Copy)]
pub struct FrameSlots {
    period_ms: f64,
    /// A timestamp, the slot it was given, and the last slot filled.
    anchor: Option<(u32, u64, u64)>,
}

/// A gap over this many slots is one stall (a link that came back): holes up
/// to it are counted, and the clock starts over from the frame after it, so a
/// hostile timestamp cannot ask for a year of holes.
pub const MOST_SLOTS_MISSED: u64 = 300;

impl FrameSlots {
    /// A clock of `fps` slots a second (the camera's rate; 30 for an AR.Drone
    /// 2.0), clamped to 1..=240.
    pub fn new(fps: f64) -> Self {
        let fps = if fps.is_finite() {
            fps.clamp(1.0, 240.0)
        } else {
            30.0
        };
        Self {
            period_ms: 1000.0 / fps,
            anchor: None,
        }
    }

    /// The frame stamped `timestamp_ms`: how many slots went by empty since the
    /// last frame placed, or `None` if its slot is taken (leave the frame out).
    pub fn place(&mut self, timestamp_ms: u32) -> Option<u64> {
        let Some((stamp, slot_at_stamp, last)) = self.anchor else {
            self.anchor = Some((timestamp_ms, 0, 0));
            return Some(0);
        };
        let elapsed = timestamp_ms.wrapping_sub(stamp);
        let (missed, slot) = if elapsed == 0 || elapsed >= u32::MAX / 2 {
            // The clock's own stamp again (nothing to time it by), or a
            // stream started over: the next slot.
            (0, last + 1)
        } else {
            let slot = slot_at_stamp + (f64::from(elapsed) / self.period_ms).round() as u64;
            if slot <= last {
                return None;
            }
            match slot - last - 1 {
                missed if missed > MOST_SLOTS_MISSED => {
                    (MOST_SLOTS_MISSED, last + MOST_SLOTS_MISSED + 1)
                }
                missed => {
                    self.anchor = Some((stamp, slot_at_stamp, slot));
                    return Some(missed);
                }
            }
        };
        self.anchor = Some((timestamp_ms, slot, slot));
        Some(missed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample_frame(number: u32, kind: FrameType, len: usize) -> PaveFrame {
        let mut enc = PaveEncoder::h264((640, 368), (640, 360), 1);
        enc.next_frame_number = number;
        let mut payload = vec![0, 0, 0, 1, 0x65];
        payload.extend((0..len).map(|i| (i * 7 + number as usize) as u8));
        enc.frame(Bytes::from(payload), kind, number * 33)
    }

    #[test]
    fn encoder_output_decodes_back() {
        let frame = sample_frame(3, FrameType::P, 500);
        let mut dec = PaveDecoder::new();
        dec.push(&frame.to_bytes());
        assert_eq!(dec.next_frame(), Some(frame));
        assert_eq!(dec.next_frame(), None);
        assert_eq!(dec.stats().garbage_bytes, 0);
    }

    #[test]
    fn parameter_set_sizes_of_an_idr() {
        let mut au = vec![0, 0, 0, 1, 0x67];
        au.extend([0x42; 9]);
        au.extend([0, 0, 0, 1, 0x68, 1, 2, 3, 4, 5]);
        au.extend([0, 0, 1, 0x65, 9, 9]);
        assert_eq!(parameter_set_sizes(&au), (14, 10));
        assert_eq!(parameter_set_sizes(&[0, 0, 0, 1, 0x41, 1]), (0, 0));
        assert_eq!(parameter_set_sizes(&[]), (0, 0));
    }

    #[test]
    fn garbage_and_false_signatures_are_skipped_and_counted() {
        let a = sample_frame(1, FrameType::Idr, 100);
        let b = sample_frame(2, FrameType::P, 80);
        let mut stream = b"junk".to_vec();
        stream.extend(a.to_bytes());
        // A fake signature whose header_size is impossible.
        stream.extend(b"PaVE\x02\x04\x05\x00");
        stream.extend([0xAA; 70]);
        stream.extend(b.to_bytes());
        let mut dec = PaveDecoder::new();
        dec.push(&stream);
        assert_eq!(dec.next_frame(), Some(a));
        assert_eq!(dec.next_frame(), Some(b));
        assert_eq!(dec.stats().garbage_bytes, 4 + 8 + 70);
    }

    #[test]
    fn oversized_payload_claims_are_corruption() {
        let mut frame = sample_frame(1, FrameType::P, 10).to_bytes();
        frame[8..12].copy_from_slice(&(DEFAULT_MAX_PAYLOAD + 1).to_le_bytes());
        let good = sample_frame(2, FrameType::P, 10);
        frame.extend(good.to_bytes());
        let mut dec = PaveDecoder::new();
        dec.push(&frame);
        assert_eq!(dec.next_frame(), Some(good));
    }

    #[test]
    fn advertisements_carry_no_payload() {
        let mut ad = sample_frame(1, FrameType::I, 0);
        ad.header.control = control::FRAME_ADVERTISEMENT;
        ad.header.payload_size = 5000;
        ad.payload = Bytes::new();
        let next = sample_frame(2, FrameType::P, 10);
        let mut dec = PaveDecoder::new();
        dec.push(&ad.to_bytes());
        dec.push(&next.to_bytes());
        let got = dec.next_frame().unwrap();
        assert!(got.header.is_advertisement());
        assert_eq!(got.header.payload_size, 5000);
        assert!(got.payload.is_empty());
        assert_eq!(dec.next_frame(), Some(next));
    }

    #[test]
    fn drain_keeps_only_frames_from_the_latest_keyframe() {
        let frames = [
            sample_frame(1, FrameType::Idr, 50),
            sample_frame(2, FrameType::P, 20),
            sample_frame(3, FrameType::I, 40),
            sample_frame(4, FrameType::P, 20),
            sample_frame(5, FrameType::P, 20),
        ];
        let mut dec = PaveDecoder::new();
        for f in &frames {
            dec.push(&f.to_bytes());
        }
        let kept = dec.drain_from_latest_keyframe();
        assert_eq!(kept, frames[2..]);
        assert_eq!(dec.stats().dropped_frames, 2);
    }

    proptest! {
        #[test]
        fn any_split_gives_the_same_frames(
            sizes in proptest::collection::vec(0usize..3000, 1..6),
            cuts in proptest::collection::vec(1usize..700, 1..40),
            garbage in proptest::collection::vec(any::<u8>(), 0..50),
        ) {
            let frames: Vec<_> = sizes.iter().enumerate()
                .map(|(i, &n)| sample_frame(i as u32 + 1, FrameType::P, n)).collect();
            let mut stream = Vec::new();
            for f in &frames {
                // Garbage without a signature in it, between every frame.
                stream.extend(garbage.iter().map(|&b| if b == b'P' { 0 } else { b }));
                f.encode(&mut stream);
            }
            let mut dec = PaveDecoder::new();
            let mut out = Vec::new();
            let mut rest = &stream[..];
            for &cut in cuts.iter().cycle() {
                if rest.is_empty() { break; }
                let n = cut.min(rest.len());
                dec.push(&rest[..n]);
                rest = &rest[n..];
                out.extend(std::iter::from_fn(|| dec.next_frame()));
            }
            prop_assert_eq!(out, frames);
        }

        #[test]
        fn decoder_never_panics_and_reencodes_soundly(
            chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..200), 0..10)
        ) {
            let mut dec = PaveDecoder::with_max_payload(4096);
            for chunk in &chunks {
                let mut with_sig = b"PaVE".to_vec();
                with_sig.extend(chunk);
                dec.push(&with_sig);
                while let Some(frame) = dec.next_frame() {
                    let mut again = PaveDecoder::new();
                    again.push(&frame.to_bytes());
                    prop_assert_eq!(again.next_frame(), Some(frame));
                }
            }
        }
    }

    fn clock_of(stamps: impl IntoIterator<Item = u32>) -> FrameClock {
        let mut clock = FrameClock::default();
        for t in stamps {
            clock.saw(t);
        }
        clock
    }

    #[test]
    fn the_frame_clock_measures_the_rate_frames_came_at() {
        // 28.6 frames a second (35 ms apart) for 4 s, a frame dropped now and then.
        let stamps = (0..115u32).filter(|i| i % 23 != 7).map(|i| 1_000 + i * 35);
        let rate = clock_of(stamps.clone()).rate_over(2_000).unwrap();
        let expected = (stamps.clone().count() - 1) as f64 * 1000.0 / (114.0 * 35.0);
        assert!((rate - expected).abs() < 1e-9, "{rate}");
        // Too short a stretch says nothing; nor does a stream with no stamps.
        assert_eq!(clock_of((0..30).map(|i| i * 33)).rate_over(2_000), None);
        assert_eq!(clock_of(std::iter::repeat_n(0, 200)).rate_over(0), None);
        // Across the u32 wrap.
        let wrapping = (0..120u32).map(|i| (u32::MAX - 1_000).wrapping_add(i * 40));
        assert!((clock_of(wrapping).rate_over(2_000).unwrap() - 25.0).abs() < 1e-9);
        // A restarted stream starts the stretch over: its rate is the new one's.
        let before = (0..100u32).map(|i| 50_000 + i * 33);
        let after = (0..100u32).map(|i| i * 40);
        assert!((clock_of(before.chain(after)).rate_over(2_000).unwrap() - 25.0).abs() < 1e-9);
    }
    /// The slots missed before each of `stamps` (`None`: left out).
    fn placed(fps: f64, stamps: impl IntoIterator<Item = u32>) -> Vec<Option<u64>> {
        let mut slots = FrameSlots::new(fps);
        stamps.into_iter().map(|t| slots.place(t)).collect()
    }

    #[test]
    fn frame_slots_count_the_frames_a_stream_lost() {
        // Every frame at 30 a second, stamped to the millisecond: no hole.
        let even = placed(30.0, (0..300u32).map(|i| 5_000 + i * 1000 / 30));
        assert!(even.iter().all(|&m| m == Some(0)), "{even:?}");
        // Frames 10, 11 and 40 lost: holes where they were, nowhere else.
        let stamps = (0..60u32)
            .filter(|i| ![10, 11, 40].contains(i))
            .map(|i| i * 1000 / 30);
        let lost = placed(30.0, stamps);
        assert_eq!(lost[10], Some(2));
        assert_eq!(lost[38], Some(1));
        assert_eq!(lost.iter().flatten().sum::<u64>(), 3);
        // A camera slow by a tenth (36.7 ms apart): a hole every ten frames or
        // so, never two frames closed up, never a slot taken twice.
        let slow = placed(30.0, (0..100u32).map(|i| i * 110 / 3));
        assert_eq!(slow.iter().flatten().sum::<u64>(), 10);
        // A camera fast by half: every third frame finds its slot taken.
        let fast = placed(30.0, (0..90u32).map(|i| i * 1000 / 45));
        assert_eq!(fast.iter().filter(|m| m.is_none()).count(), 30);
    }

    #[test]
    fn frame_slots_without_timestamps_or_across_a_restart() {
        // A stream that stamps nothing: frames counted, as without a clock.
        assert!(placed(30.0, [0; 50]).iter().all(|&m| m == Some(0)));
        // Across the u32 wrap, and after a restart (time going back).
        let wrapping = (0..60u32).map(|i| (u32::MAX - 500).wrapping_add(i * 200 / 3));
        assert!(placed(15.0, wrapping).iter().all(|&m| m == Some(0)));
        let restart = (0..30u32)
            .map(|i| 90_000 + i * 33)
            .chain((0..30).map(|i| i * 33));
        assert!(placed(30.0, restart).iter().all(|&m| m == Some(0)));
        // A stall of a minute: counted up to the bound, then the clock goes on.
        let stall = placed(30.0, [0, 33, 60_033, 60_066, 60_133]);
        assert_eq!(
            stall,
            [Some(0), Some(0), Some(MOST_SLOTS_MISSED), Some(0), Some(1)]
        );
    }

    proptest! {
        #[test]
        fn frame_slots_keep_each_frame_within_half_a_slot_of_its_time(
            gaps in proptest::collection::vec(1u32..200, 1..300),
        ) {
            // Frames at any spacing: the slots filled so far, holes and frames,
            // span the stamps' time to within a slot, so the reader's clock
            // never runs ahead of the camera's or falls behind it.
            let mut slots = FrameSlots::new(30.0);
            let (mut t, mut filled) = (0u32, 0u64);
            slots.place(t);
            for gap in gaps {
                t += gap;
                if let Some(missed) = slots.place(t) {
                    filled += missed + 1;
                }
                let clock = f64::from(t) * 30.0 / 1000.0;
                prop_assert!((filled as f64 - clock).abs() <= 1.0, "{filled} slots at {t} ms");
            }
        }
    }
}
