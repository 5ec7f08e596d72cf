//! The CLI's typed values (`sim --pose`, `sim --fault`, `eval --size`, drone and
//! mission names): any text is a value or a one-line refusal, never a panic,
//! and what is accepted is within the bounds the rest of the program relies on.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mrocs::cli::{faults, frame_size, pose};
use mrocs::config::safe_name;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok((w, h)) = frame_size(text) {
        assert!((64..=1280).contains(&w) && (36..=720).contains(&h));
        assert!(w % 2 == 0 && h % 2 == 0);
    }
    if let Ok((_, body)) = pose(text) {
        assert!(body.position.iter().all(|v| v.is_finite()));
        assert!(body.position[2] >= 0.0);
    }
    match faults(text) {
        Ok((_, f)) => {
            for link in [f.navdata, f.at] {
                assert!((0.0..=1.0).contains(&link.loss));
                assert!(link.delay.as_secs_f64() <= 10.0);
            }
        }
        Err(why) => assert!(!why.contains('\n'), "{why}"),
    }
    if safe_name(text).is_ok() {
        assert!(!text.is_empty() && text.len() <= 64);
        assert!(!text.contains('/') && !text.contains('.') && !text.chars().any(char::is_control));
    }
});
