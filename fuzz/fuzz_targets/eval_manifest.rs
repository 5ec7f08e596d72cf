//! `mrocs eval --videos DIR`'s inputs: a `manifest.json` either parses or is
//! refused (never a panic), and one that parses names only files inside its
//! folder and writes back to JSON that parses to the same manifest; a truth file
//! parses or is refused.
#![no_main]

use std::path::{Component, Path};

use libfuzzer_sys::fuzz_target;
use mrocs::commands::eval::dataset::{Manifest, parse_truth};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("videos/manifest.json");
    if let Ok(manifest) = Manifest::parse(text, path) {
        for v in &manifest.videos {
            let file = v.file.as_deref().expect("every entry names its file");
            for name in std::iter::once(file).chain(v.truth.as_deref()) {
                assert!(Path::new(name)
                    .components()
                    .all(|c| matches!(c, Component::Normal(_))));
            }
        }
        let written = serde_json::to_string(&manifest).expect("a manifest serialises");
        let back = Manifest::parse(&written, path).expect("own output parses");
        assert_eq!(back, manifest);
    }
    let _ = parse_truth(text);
});
