//! Where logs go: the journal, natively, when systemd connected stderr to it (so
//! fields such as `drone=` and `mission=` become journal fields, and the priority
//! follows the level); stderr otherwise, which keeps stdout clean for `--json`.

use std::io::IsTerminal;

use tracing_subscriber::EnvFilter;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;

/// Installs the global subscriber; `RUST_LOG` overrides `default_level`.
pub fn init(default_level: &str) {
    let filter =
        || EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_level));
    if stderr_is_the_journal()
        && let Ok(journal) = tracing_journald::layer()
    {
        tracing_subscriber::registry()
            .with(filter())
            .with(journal)
            .init();
        return;
    }
    tracing_subscriber::fmt()
        .with_env_filter(filter())
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
}

/// systemd sets `JOURNAL_STREAM=DEV:INODE` for the stream it connects to stdout
/// and stderr; it is the journal only if stderr still is that stream.
fn stderr_is_the_journal() -> bool {
    use std::os::unix::fs::MetadataExt;
    let Some(stream) = std::env::var_os("JOURNAL_STREAM") else {
        return false;
    };
    let Ok(stderr) = std::fs::metadata("/proc/self/fd/2") else {
        return false;
    };
    names_stream(&stream.to_string_lossy(), stderr.dev(), stderr.ino())
}

fn names_stream(journal_stream: &str, dev: u64, ino: u64) -> bool {
    journal_stream
        .split_once(':')
        .and_then(|(d, i)| Some((d.parse::<u64>().ok()?, i.parse::<u64>().ok()?)))
        == Some((dev, ino))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journal_stream_names_device_and_inode() {
        assert!(names_stream("25:1234", 25, 1234));
        assert!(!names_stream("25:1234", 25, 1235), "stderr was redirected");
        assert!(!names_stream("25", 25, 1234));
        assert!(!names_stream("x:y", 25, 1234));
    }
}
