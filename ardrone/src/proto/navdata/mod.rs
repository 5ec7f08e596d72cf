//! Navdata (UDP 5554): decode what the drone sends, encode it for the simulator.
//!
//! A packet is a 16-byte header (magic, state, sequence, vision flag) followed by
//! options, each `u16 tag, u16 size` where `size` counts its own 4-byte header; the
//! last is the checksum option (tag `0xFFFF`), the wrapping sum of every byte before it.
//!
//! Decoding is tolerant where newer firmware differs (longer options are read up to
//! the known fields and their tail kept; unknown tags are kept raw) and strict where
//! the bytes cannot be trusted (bad magic, zero sizes, truncation, checksum).

pub mod options;
mod state;

use serde::Serialize;

use crate::proto::wire::{Reader, Wire};
pub use options::*;
pub use state::{ControlState, DroneState, HOVERING_LOST_COM_MINORS, MajorState};

/// The header magic every firmware sends.
pub const MAGIC: u32 = 0x5566_7788;
/// A variant node-ar-drone also accepts; we read it, and always write [`MAGIC`].
pub const MAGIC_ALT: u32 = 0x5566_7789;
pub const HEADER_SIZE: usize = 16;
pub const CHECKSUM_TAG: u16 = 0xFFFF;
const OPTION_HEADER: usize = 4;
const CHECKSUM_OPTION_SIZE: usize = 8;
/// Tag 27 carries the GPS block, rather than `zimmu_3000`, when at least this big.
const GPS_MIN_SIZE: usize = Gps::SIZE + OPTION_HEADER;

/// Why a datagram is not usable navdata.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NavdataError {
    #[error("truncated: {len} bytes, shorter than the {HEADER_SIZE}-byte navdata header")]
    TooShort { len: usize },
    #[error("not navdata: bad magic 0x{0:08x} (expected 0x{MAGIC:08x})")]
    BadMagic(u32),
    #[error("truncated: option header at byte {offset} needs 4 bytes, {available} left")]
    TruncatedOptionHeader { offset: usize, available: usize },
    #[error("option tag {tag} at byte {offset} has invalid size {size} (minimum 4)")]
    BadOptionSize { tag: u16, offset: usize, size: u16 },
    #[error("truncated: option tag {tag} at byte {offset} claims {size} bytes, {available} left")]
    TruncatedOption {
        tag: u16,
        offset: usize,
        size: u16,
        available: usize,
    },
    #[error("option tag {tag} is {size} bytes, shorter than its {needed}-byte layout")]
    OptionTooShort { tag: u16, size: u16, needed: usize },
    #[error("checksum mismatch: computed {computed}, packet says {received}")]
    ChecksumMismatch { computed: u32, received: u32 },
    #[error("no checksum option")]
    MissingChecksum,
}

/// What the checksum option said about a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Checksum {
    Valid(u32),
    Mismatch { computed: u32, received: u32 },
    Missing,
}

impl Checksum {
    pub fn is_valid(self) -> bool {
        matches!(self, Self::Valid(_))
    }
}

/// An option with a tag this decoder has no layout for (28 and 29 on fw 2.4.x), kept
/// byte for byte.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownOption {
    pub tag: u16,
    /// The payload after the 4-byte header.
    pub data: Vec<u8>,
}

impl UnknownOption {
    /// The on-wire size, header included.
    pub fn size(&self) -> usize {
        self.data.len() + OPTION_HEADER
    }
}

impl Serialize for UnknownOption {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("UnknownOption", 2)?;
        st.serialize_field("tag", &self.tag)?;
        st.serialize_field("size", &self.size())?;
        st.end()
    }
}

/// Bytes a newer firmware appended to a known option, kept so encoding gives them back.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Tail {
    tag: u16,
    bytes: Vec<u8>,
}

/// Declares the option table once: the `Options` struct, its decoder and its encoder.
macro_rules! options_table {
    ($( $tag:literal => $field:ident: $ty:ty ),* $(,)?) => {
        /// Every option of a packet, by the SDK's name. Tag 27 is either
        /// `zimmu_3000` or `gps`, by its size.
        #[derive(Debug, Clone, PartialEq, Default, Serialize)]
        pub struct Options {
            $(
                #[serde(skip_serializing_if = "Option::is_none")]
                pub $field: Option<$ty>,
            )*
            #[serde(skip_serializing_if = "Option::is_none")]
            pub zimmu_3000: Option<Zimmu3000>,
            #[serde(skip_serializing_if = "Option::is_none")]
            pub gps: Option<Gps>,
            /// Tags without a known layout, in the order received.
            #[serde(skip_serializing_if = "Vec::is_empty")]
            pub unknown: Vec<UnknownOption>,
            #[serde(skip)]
            tails: Vec<Tail>,
        }

        /// `(tag, name)` for every tag with a layout.
        pub const OPTION_NAMES: &[(u16, &str)] = &[
            $( ($tag, stringify!($field)), )*
            (27, "zimmu_3000"),
            (27, "gps"),
        ];

        impl Options {
            /// Stores one option's payload; an unknown tag is kept raw.
            fn insert(&mut self, tag: u16, size: u16, payload: &[u8]) -> Result<(), NavdataError> {
                match tag {
                    $( $tag => self.$field = Some(self.read(tag, size, payload)?), )*
                    27 if payload.len() + OPTION_HEADER >= GPS_MIN_SIZE => {
                        self.gps = Some(self.read(tag, size, payload)?);
                        self.zimmu_3000 = None;
                    }
                    27 => {
                        self.zimmu_3000 = Some(self.read(tag, size, payload)?);
                        self.gps = None;
                    }
                    _ => self.unknown.push(UnknownOption { tag, data: payload.to_vec() }),
                }
                Ok(())
            }

            /// The names of the options present, in tag order (unknown tags excluded).
            pub fn names(&self) -> Vec<&'static str> {
                let mut names = Vec::new();
                $( if self.$field.is_some() { names.push(stringify!($field)); } )*
                if self.zimmu_3000.is_some() { names.push("zimmu_3000"); }
                if self.gps.is_some() { names.push("gps"); }
                names
            }

            /// Appends every option, in tag order, then the unknown ones.
            fn encode(&self, out: &mut Vec<u8>) {
                $( if let Some(v) = &self.$field { self.write(out, $tag, v); } )*
                if let Some(v) = &self.zimmu_3000 { self.write(out, 27, v); }
                if let Some(v) = &self.gps { self.write(out, 27, v); }
                for u in &self.unknown {
                    write_option_header(out, u.tag, u.size());
                    out.extend_from_slice(&u.data);
                }
            }
        }
    };
}

options_table! {
    0 => demo: Demo,
    1 => time: Time,
    2 => raw_measures: RawMeasures,
    3 => phys_measures: PhysMeasures,
    4 => gyros_offsets: GyrosOffsets,
    5 => euler_angles: EulerAngles,
    6 => references: References,
    7 => trims: Trims,
    8 => rc_references: RcReferences,
    9 => pwm: Pwm,
    10 => altitude: Altitude,
    11 => vision_raw: VisionRaw,
    12 => vision_of: VisionOf,
    13 => vision: Vision,
    14 => vision_perf: VisionPerf,
    15 => trackers_send: TrackersSend,
    16 => vision_detect: VisionDetect,
    17 => watchdog: Watchdog,
    18 => adc_data_frame: AdcDataFrame,
    19 => video_stream: VideoStream,
    20 => games: Games,
    21 => pressure_raw: PressureRaw,
    22 => magneto: Magneto,
    23 => wind_speed: WindSpeed,
    24 => kalman_pressure: KalmanPressure,
    25 => hdvideo_stream: HdvideoStream,
    26 => wifi: Wifi,
}

impl Options {
    /// Reads a known layout from the front of `payload`, keeping any longer tail.
    fn read<T: Wire>(&mut self, tag: u16, size: u16, payload: &[u8]) -> Result<T, NavdataError> {
        let mut reader = Reader::new(payload);
        let value = T::read(&mut reader).map_err(|_| NavdataError::OptionTooShort {
            tag,
            size,
            needed: T::SIZE + OPTION_HEADER,
        })?;
        self.tails.retain(|t| t.tag != tag);
        if !reader.rest().is_empty() {
            self.tails.push(Tail {
                tag,
                bytes: reader.rest().to_vec(),
            });
        }
        Ok(value)
    }

    fn write<T: Wire>(&self, out: &mut Vec<u8>, tag: u16, value: &T) {
        let tail = self
            .tails
            .iter()
            .find(|t| t.tag == tag)
            .map_or(&[][..], |t| &t.bytes);
        write_option_header(out, tag, T::SIZE + OPTION_HEADER + tail.len());
        value.write(out);
        out.extend_from_slice(tail);
    }

    /// Tags that arrived longer than their known layout, with the extra byte counts.
    pub fn extended_tags(&self) -> impl Iterator<Item = (u16, usize)> + '_ {
        self.tails.iter().map(|t| (t.tag, t.bytes.len()))
    }
}

fn write_option_header(out: &mut Vec<u8>, tag: u16, size: usize) {
    out.extend_from_slice(&tag.to_le_bytes());
    // An option cannot exceed a UDP datagram; saturate rather than wrap if misused.
    out.extend_from_slice(&u16::try_from(size).unwrap_or(u16::MAX).to_le_bytes());
}

/// The wrapping 32-bit sum of the bytes, as the firmware computes the checksum.
pub fn checksum(bytes: &[u8]) -> u32 {
    // A u64 sum cannot overflow for any slice, and this form vectorises.
    bytes.iter().map(|&b| b as u64).sum::<u64>() as u32
}

/// One decoded navdata packet.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Navdata {
    #[serde(serialize_with = "serialize_state")]
    pub state: DroneState,
    pub sequence: u32,
    pub vision_defined: u32,
    pub options: Options,
}

fn serialize_state<S: serde::Serializer>(state: &DroneState, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_u32(state.bits())
}

impl Navdata {
    /// Decodes a packet and requires its checksum to be present and right.
    pub fn decode(bytes: &[u8]) -> Result<Self, NavdataError> {
        match Self::decode_unverified(bytes)? {
            (nav, Checksum::Valid(_)) => Ok(nav),
            (_, Checksum::Mismatch { computed, received }) => {
                Err(NavdataError::ChecksumMismatch { computed, received })
            }
            (_, Checksum::Missing) => Err(NavdataError::MissingChecksum),
        }
    }

    /// Decodes a packet's structure and reports what its checksum said, without
    /// rejecting it for that.
    pub fn decode_unverified(bytes: &[u8]) -> Result<(Self, Checksum), NavdataError> {
        let mut header = Reader::new(bytes);
        let (Ok(magic), Ok(state), Ok(sequence), Ok(vision_defined)) =
            (header.u32(), header.u32(), header.u32(), header.u32())
        else {
            return Err(NavdataError::TooShort { len: bytes.len() });
        };
        if magic != MAGIC && magic != MAGIC_ALT {
            return Err(NavdataError::BadMagic(magic));
        }
        let mut nav = Navdata {
            state: DroneState::from_bits_retain(state),
            sequence,
            vision_defined,
            options: Options::default(),
        };
        let mut offset = HEADER_SIZE;
        while offset < bytes.len() {
            let mut r = Reader::new(&bytes[offset..]);
            let (Ok(tag), Ok(size)) = (r.u16(), r.u16()) else {
                return Err(NavdataError::TruncatedOptionHeader {
                    offset,
                    available: bytes.len() - offset,
                });
            };
            if (size as usize) < OPTION_HEADER {
                return Err(NavdataError::BadOptionSize { tag, offset, size });
            }
            let available = bytes.len() - offset;
            if size as usize > available {
                return Err(NavdataError::TruncatedOption {
                    tag,
                    offset,
                    size,
                    available,
                });
            }
            let payload = &bytes[offset + OPTION_HEADER..offset + size as usize];
            if tag == CHECKSUM_TAG {
                // The checksum closes the packet; anything after it is not ours to read.
                let Ok(received) = Reader::new(payload).u32() else {
                    return Err(NavdataError::OptionTooShort {
                        tag,
                        size,
                        needed: CHECKSUM_OPTION_SIZE,
                    });
                };
                let computed = checksum(&bytes[..offset]);
                let status = if computed == received {
                    Checksum::Valid(received)
                } else {
                    Checksum::Mismatch { computed, received }
                };
                return Ok((nav, status));
            }
            nav.options.insert(tag, size, payload)?;
            offset += size as usize;
        }
        Ok((nav, Checksum::Missing))
    }

    /// Appends the encoded packet, checksum included.
    pub fn encode(&self, out: &mut Vec<u8>) {
        let start = out.len();
        out.extend_from_slice(&MAGIC.to_le_bytes());
        out.extend_from_slice(&self.state.bits().to_le_bytes());
        out.extend_from_slice(&self.sequence.to_le_bytes());
        out.extend_from_slice(&self.vision_defined.to_le_bytes());
        self.options.encode(out);
        let sum = checksum(&out[start..]);
        write_option_header(out, CHECKSUM_TAG, CHECKSUM_OPTION_SIZE);
        out.extend_from_slice(&sum.to_le_bytes());
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(2048);
        self.encode(&mut out);
        out
    }

    /// The control state from the demo option, if the packet has one.
    pub fn control_state(&self) -> Option<ControlState> {
        self.options
            .demo
            .as_ref()
            .map(|d| ControlState::from_raw(d.ctrl_state))
    }

    /// The navdata wake-up packet a client sends to UDP 5554 (the SDK's int32 `1`).
    pub const WAKE_UP: [u8; 4] = [1, 0, 0, 0];
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A real AR.Drone bootstrap packet (forum.parrot.com viewtopic.php?id=4546).
    const BOOTSTRAP: [u8; 24] = [
        0x88, 0x77, 0x66, 0x55, 0x10, 0x0c, 0x80, 0x4f, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
        0x00, 0xff, 0xff, 0x08, 0x00, 0xa6, 0x02, 0x00, 0x00,
    ];

    #[test]
    fn decodes_a_real_bootstrap_packet() {
        let (nav, cks) = Navdata::decode_unverified(&BOOTSTRAP).unwrap();
        assert_eq!(nav.state.bits(), 0x4f80_0c10);
        assert!(nav.state.contains(DroneState::NAVDATA_BOOTSTRAP));
        assert_eq!(nav.sequence, 1);
        assert_eq!(cks, Checksum::Valid(678));
        assert_eq!(nav.to_bytes(), BOOTSTRAP);
    }

    #[test]
    fn structural_errors_are_typed() {
        let mut bad_magic = BOOTSTRAP;
        bad_magic[..4].copy_from_slice(&[1, 2, 3, 4]);
        assert_eq!(
            Navdata::decode(&bad_magic),
            Err(NavdataError::BadMagic(0x0403_0201))
        );
        assert_eq!(
            Navdata::decode(&BOOTSTRAP[..10]),
            Err(NavdataError::TooShort { len: 10 })
        );
        assert!(matches!(
            Navdata::decode(&BOOTSTRAP[..18]),
            Err(NavdataError::TruncatedOptionHeader {
                offset: 16,
                available: 2
            })
        ));
        assert!(matches!(
            Navdata::decode(&BOOTSTRAP[..22]),
            Err(NavdataError::TruncatedOption {
                tag: 0xFFFF,
                size: 8,
                available: 6,
                ..
            })
        ));
        let mut zero = BOOTSTRAP;
        zero[18] = 0;
        assert!(matches!(
            Navdata::decode(&zero),
            Err(NavdataError::BadOptionSize { size: 0, .. })
        ));
        assert_eq!(
            Navdata::decode(&BOOTSTRAP[..16]),
            Err(NavdataError::MissingChecksum)
        );
        let mut flipped = BOOTSTRAP;
        flipped[8] ^= 0x10;
        assert_eq!(
            Navdata::decode(&flipped),
            Err(NavdataError::ChecksumMismatch {
                computed: 694,
                received: 678
            })
        );
    }

    #[test]
    fn short_known_option_is_rejected() {
        let mut nav = Navdata::default();
        nav.options.unknown.push(UnknownOption {
            tag: 0,
            data: vec![0; 10],
        });
        let bytes = nav.to_bytes();
        assert_eq!(
            Navdata::decode(&bytes),
            Err(NavdataError::OptionTooShort {
                tag: 0,
                size: 14,
                needed: 148
            })
        );
    }

    #[test]
    fn longer_options_keep_their_tail_and_unknown_tags_survive() {
        let mut nav = Navdata {
            sequence: 5,
            ..Navdata::default()
        };
        nav.options.unknown.push(UnknownOption {
            tag: 0,
            data: vec![7; 150],
        });
        nav.options.unknown.push(UnknownOption {
            tag: 28,
            data: vec![1, 2, 3],
        });
        let bytes = nav.to_bytes();
        let back = Navdata::decode(&bytes).unwrap();
        assert!(
            back.options.demo.is_some(),
            "a 154-byte demo is read up to its fields"
        );
        assert_eq!(back.options.extended_tags().collect::<Vec<_>>(), [(0, 6)]);
        assert_eq!(
            back.options.unknown,
            [UnknownOption {
                tag: 28,
                data: vec![1, 2, 3]
            }]
        );
        assert_eq!(back.to_bytes(), bytes);
    }

    #[test]
    fn tag_27_is_gps_when_big_enough() {
        let mut nav = Navdata::default();
        nav.options.gps = Some(Gps {
            latitude: 48.85,
            nb_satellites: 7,
            ..Gps::default()
        });
        let back = Navdata::decode(&nav.to_bytes()).unwrap();
        assert_eq!(back.options.gps.unwrap().nb_satellites, 7);
        assert!(back.options.zimmu_3000.is_none());
        nav.options.gps = None;
        nav.options.zimmu_3000 = Some(Zimmu3000 {
            vzimmu_lsb: -3,
            vzfind: 0.5,
        });
        let back = Navdata::decode(&nav.to_bytes()).unwrap();
        assert_eq!(back.options.zimmu_3000.unwrap().vzimmu_lsb, -3);
        assert!(back.options.gps.is_none());
    }

    fn floats() -> impl Strategy<Value = f32> {
        // Finite values, so that `PartialEq` is the identity.
        -1e6f32..1e6
    }

    fn any_demo() -> impl Strategy<Value = Demo> {
        (
            any::<u32>(),
            0u32..=100,
            floats(),
            floats(),
            floats(),
            any::<i32>(),
            floats(),
            floats(),
        )
            .prop_map(
                |(ctrl_state, bat, theta, phi, psi, altitude, vx, vy)| Demo {
                    ctrl_state,
                    vbat_flying_percentage: bat,
                    theta,
                    phi,
                    psi,
                    altitude,
                    vx,
                    vy,
                    ..Demo::default()
                },
            )
    }

    prop_compose! {
        fn any_navdata()(
            state in any::<u32>(),
            sequence in any::<u32>(),
            vision_defined in 0u32..2,
            demo in proptest::option::of(any_demo()),
            time in proptest::option::of(any::<u32>()),
            vbat in proptest::option::of(any::<u32>()),
            magneto in proptest::option::of((any::<i16>(), floats(), any::<u8>())),
            gps in proptest::option::of((any::<u32>(), -90.0f64..90.0)),
            zimmu in proptest::option::of(any::<i32>()),
            unknown in proptest::collection::vec((28u16..0xFFFE, proptest::collection::vec(any::<u8>(), 0..40)), 0..3),
        ) -> Navdata {
            let mut options = Options {
                demo,
                time: time.map(|time| Time { time }),
                raw_measures: vbat.map(|vbat_raw| RawMeasures { vbat_raw, ..Default::default() }),
                magneto: magneto.map(|(mx, heading_unwrapped, ok)| Magneto {
                    mx, heading_unwrapped, magneto_calibration_ok: ok, ..Default::default()
                }),
                unknown: unknown.into_iter().map(|(tag, data)| UnknownOption { tag, data }).collect(),
                ..Options::default()
            };
            match (gps, zimmu) {
                (Some((n, lat)), _) => options.gps = Some(Gps { nb_satellites: n, latitude: lat, ..Default::default() }),
                (None, Some(v)) => options.zimmu_3000 = Some(Zimmu3000 { vzimmu_lsb: v, vzfind: 1.0 }),
                (None, None) => {}
            }
            Navdata { state: DroneState::from_bits_retain(state), sequence, vision_defined, options }
        }
    }

    proptest! {
        #[test]
        fn encode_then_decode_is_identity(nav in any_navdata()) {
            let bytes = nav.to_bytes();
            let back = Navdata::decode(&bytes).unwrap();
            prop_assert_eq!(&back, &nav);
            prop_assert_eq!(back.to_bytes(), bytes);
        }

        #[test]
        fn decoder_never_panics_and_reencodes_soundly(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            if let Ok((nav, _)) = Navdata::decode_unverified(&bytes) {
                // Compared as bytes: random floats may be NaN.
                let again = nav.to_bytes();
                prop_assert_eq!(Navdata::decode(&again).unwrap().to_bytes(), again);
            }
        }
    }
}
