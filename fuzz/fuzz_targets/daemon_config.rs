//! The daemon's config parser: any text either parses or is refused with a located
//! error (never a panic), and a config that parses writes back to TOML that parses
//! to the same config.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use mrocs::config::{Config, ConfigError};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Config::parse(text, Path::new("f.toml")) {
        Ok(mut config) => {
            // The token is never written back (it is a secret).
            config.control.token = None;
            let written = toml::to_string(&config).expect("a parsed config serialises");
            let back = Config::parse(&written, Path::new("f.toml")).expect("own output parses");
            assert_eq!(back, config);
        }
        Err(ConfigError::Invalid { line, column, .. }) => {
            assert!(line >= 1 && column >= 1);
            assert!(line <= text.lines().count().max(1) + 1);
        }
        Err(ConfigError::Read { .. } | ConfigError::EmptyToken { .. } | ConfigError::TokenFile(_)) => {
            unreachable!("no file is read")
        }
    }
});
