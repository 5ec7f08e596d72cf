//! Reading files named on the command line or in a config, with a size limit: a
//! path may be a device (`/dev/zero`), a FIFO or simply huge, and none of them may
//! grow this process without bound.

use std::io::Read;
use std::path::Path;

/// Why a bounded read failed.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    // The cause is in the message, not the source chain: printed once.
    #[error("cannot read {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("{path} is larger than {limit} bytes, which is more than this file can be")]
    TooLarge { path: String, limit: u64 },
    #[error("{path} is not UTF-8 text")]
    NotText { path: String },
}

/// At most `limit` bytes of `path`, or an error saying it is larger.
pub fn read_bytes(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    let name = || path.display().to_string();
    let file = std::fs::File::open(path).map_err(|cause| InputError::Io {
        path: name(),
        cause,
    })?;
    let mut bytes = Vec::new();
    // One byte past the limit tells "exactly the limit" from "more".
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|cause| InputError::Io {
            path: name(),
            cause,
        })?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge {
            path: name(),
            limit,
        });
    }
    Ok(bytes)
}

/// [`read_bytes`] as UTF-8 text.
pub fn read_text(path: &Path, limit: u64) -> Result<String, InputError> {
    String::from_utf8(read_bytes(path, limit)?).map_err(|_| InputError::NotText {
        path: path.display().to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_hold_even_on_endless_devices() {
        let e = read_bytes(Path::new("/dev/zero"), 4096).unwrap_err();
        assert!(matches!(e, InputError::TooLarge { limit: 4096, .. }), "{e}");
        assert!(e.to_string().contains("/dev/zero"));
        let dir = std::env::temp_dir().join(format!("mrocs-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let exact = dir.join("exact");
        std::fs::write(&exact, [7u8; 100]).unwrap();
        assert_eq!(read_bytes(&exact, 100).unwrap().len(), 100);
        assert!(read_bytes(&exact, 99).is_err());
        std::fs::write(&exact, [0xFF, 0xFE]).unwrap();
        assert!(matches!(
            read_text(&exact, 10),
            Err(InputError::NotText { .. })
        ));
        assert!(matches!(
            read_bytes(&dir.join("missing"), 10),
            Err(InputError::Io { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
