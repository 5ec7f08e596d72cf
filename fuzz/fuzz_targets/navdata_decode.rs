//! Navdata decoding: never panics, and whatever decodes re-encodes to a packet that
//! decodes (checksum included) and encodes to the same bytes again. Bytes, not
//! `PartialEq`, because a float field may hold NaN.
#![no_main]

use ardrone::proto::navdata::Navdata;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok((nav, _checksum)) = Navdata::decode_unverified(data) else { return };
    let encoded = nav.to_bytes();
    let again = Navdata::decode(&encoded).expect("re-encoded navdata decodes");
    assert_eq!(again.to_bytes(), encoded);
});
