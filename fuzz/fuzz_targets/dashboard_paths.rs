//! The dashboard's run files (`GET /v1/runs/{run}/{*file}`): whatever a page asks
//! for, what is served is a file inside the reports folder, never outside it.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use mrocs::service::dashboard::resolve;

/// A reports folder with one run, and a file beside the folder that no request
/// may reach.
fn reports() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let root = std::env::temp_dir().join(format!("mrocs-fuzz-paths-{}", std::process::id()));
        let run = root.join("reports/paper-1/round-1-circle");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(root.join("reports/paper-1/summary.json"), "{}").unwrap();
        std::fs::write(run.join("track.png"), "png").unwrap();
        std::fs::write(root.join("secret.json"), "{}").unwrap();
        root.join("reports")
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let (run, file) = text.split_once('/').unwrap_or((text, ""));
    let reports = reports();
    if let Some((path, _)) = resolve(reports, run, file) {
        assert!(path.starts_with(reports.canonicalize().unwrap()), "{path:?}");
        assert!(path.is_file());
    }
});
