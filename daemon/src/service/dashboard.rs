//! The dashboard's side of the control API: the page (embedded, no CDN), its
//! live streams and the past runs. The page reaches everything through the
//! API's own checks (`api::authorize`): same origin only, and the token when
//! one is set; only the page's own files load without the token, for they hold
//! no data.
//!
//! ```text
//! GET /                          the page (and /dashboard.js, /dashboard.css)
//! GET /v1/live                   Server-Sent Events: `status` (DaemonStatus and
//!                                the map's positions, 5 a second), `log` (each
//!                                events.jsonl line as it is written), `eye` (the
//!                                follower's newest picture, a JPEG in base64)
//! GET /v1/runs                   the report folders, newest first, summarised
//! GET /v1/runs/{run}/{*file}     one file of a run: json, jsonl, csv, png, mp4
//! ```

use std::convert::Infallible;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use axum::Router;
use axum::body::Body;
use axum::extract::{Path as UrlPath, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use bytes::Bytes;
use futures_util::stream;
use serde::Serialize;
use serde_json::json;
use tokio::sync::broadcast::error::RecvError;

use super::Request;
use super::api::{ApiState, ask};

const PAGE: &str = include_str!("../../dashboard/index.html");
const SCRIPT: &str = include_str!("../../dashboard/dashboard.js");
const STYLE: &str = include_str!("../../dashboard/dashboard.css");

/// How often the page is sent the daemon's status.
const STATUS_EVERY: Duration = Duration::from_millis(200);
/// A run's `summary.json` larger than this is not listed (it is never that big).
const SUMMARY_LIMIT: u64 = 1 << 20;
/// Report folders listed at most, newest first.
const RUNS_LISTED: usize = 200;
/// What a run's files may be, and how they are served.
const SERVED: [(&str, &str); 5] = [
    ("json", "application/json"),
    ("jsonl", "application/x-ndjson"),
    ("csv", "text/csv; charset=utf-8"),
    ("png", "image/png"),
    ("mp4", "video/mp4"),
];

/// The page's own files, which load without the token.
pub fn is_page(path: &str) -> bool {
    matches!(path, "/" | "/dashboard.js" | "/dashboard.css")
}

pub fn routes() -> Router<ApiState> {
    Router::new()
        .route(
            "/",
            get(|| async { page(PAGE, "text/html; charset=utf-8") }),
        )
        .route(
            "/dashboard.js",
            get(|| async { page(SCRIPT, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/dashboard.css",
            get(|| async { page(STYLE, "text/css; charset=utf-8") }),
        )
        .route("/v1/live", get(live))
        .route("/v1/runs", get(runs))
        .route("/v1/runs/{run}/{*file}", get(run_file))
}

/// A file of the page, with the headers that keep other sites out of it: no
/// framing (a page that frames the dashboard could trick a click on
/// Emergency), nothing loaded from elsewhere.
fn page(body: &'static str, kind: &'static str) -> Response {
    let mut response = body.into_response();
    let headers = response.headers_mut();
    for (name, value) in [
        (header::CONTENT_TYPE, kind),
        (
            header::CONTENT_SECURITY_POLICY,
            "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; \
             img-src 'self' blob: data:; media-src 'self' blob:; frame-ancestors 'none'; \
             base-uri 'none'; form-action 'none'",
        ),
        (header::X_FRAME_OPTIONS, "DENY"),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        (header::REFERRER_POLICY, "no-referrer"),
        (header::CACHE_CONTROL, "no-store"),
    ] {
        headers.insert(name, HeaderValue::from_static(value));
    }
    response
}

fn streaming(kind: &'static str, body: Body) -> Response {
    let mut response = Response::new(body);
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(kind));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    headers.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    response
}

fn refused(status: StatusCode, message: &str) -> Response {
    (status, axum::Json(json!({ "error": message }))).into_response()
}

fn epoch_ms() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}

/// `status` every [`STATUS_EVERY`], a `log` per event and an `eye` per new
/// picture, until the client or the server goes. One stream a page: a browser
/// opens at most six connections to a host, and the buttons need theirs. The
/// body is polled only as fast as the page reads, so a slow page skips
/// pictures and statuses (each is the newest when sent); a reader that falls
/// behind the events is told how many it lost (`lagged`), and goes on.
async fn live(State(state): State<ApiState>) -> Response {
    let events = state.live.events();
    let viewer = state.live.view();
    let mut tick = tokio::time::interval(STATUS_EVERY);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let sources = (state, events, tick, viewer);
    let body = stream::unfold(
        sources,
        |(state, mut events, mut tick, mut viewer)| async move {
            let chunk = tokio::select! {
                () = state.stop.cancelled() => return None,
                _ = tick.tick() => {
                    let status = ask(&state, Request::Status).await.ok()?;
                    let data = json!({
                        "status": status,
                        "positions": state.live.positions(),
                        "now_ms": epoch_ms(),
                    });
                    format!("event: status\ndata: {data}\n\n")
                }
                received = events.recv() => match received {
                    Ok(line) => format!("event: log\ndata: {line}\n\n"),
                    Err(RecvError::Lagged(lost)) => format!("event: lagged\ndata: {lost}\n\n"),
                    Err(RecvError::Closed) => return None,
                },
                frame = viewer.next() => format!("event: eye\ndata: {}\n\n", frame?.to_json()),
            };
            Some((
                Ok::<_, Infallible>(Bytes::from(chunk)),
                (state, events, tick, viewer),
            ))
        },
    );
    streaming("text/event-stream", Body::from_stream(body))
}

/// A run, as the list of past runs shows it.
#[derive(Debug, Serialize, PartialEq)]
struct RunEntry {
    name: String,
    mission: Option<String>,
    state: Option<String>,
    started: Option<String>,
    rounds: usize,
    correct: usize,
}

async fn runs(State(state): State<ApiState>) -> Response {
    let dir = state.reports.borrow().clone();
    match tokio::task::spawn_blocking(move || list_runs(&dir)).await {
        Ok(Ok(runs)) => axum::Json(runs).into_response(),
        Ok(Err(e)) => refused(
            StatusCode::INTERNAL_SERVER_ERROR,
            &format!("cannot read the reports folder: {e}"),
        ),
        Err(_) => refused(StatusCode::INTERNAL_SERVER_ERROR, "listing failed"),
    }
}

/// The report folders with a summary, newest first (their names start with
/// the mission and end with the start time; `started` orders them).
fn list_runs(dir: &Path) -> std::io::Result<Vec<RunEntry>> {
    let mut runs = Vec::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(runs),
        Err(e) => return Err(e),
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !plain_name(&name) || !entry.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        let summary = entry.path().join("summary.json");
        let Some(summary) = read_small(&summary).and_then(|t| serde_json::from_str(&t).ok()) else {
            continue;
        };
        let summary: serde_json::Value = summary;
        let text = |key: &str| summary[key].as_str().map(str::to_owned);
        let rounds = summary["rounds"].as_array().map_or(&[][..], Vec::as_slice);
        runs.push(RunEntry {
            mission: text("mission"),
            state: text("state"),
            started: text("started"),
            rounds: rounds.len(),
            correct: rounds.iter().filter(|r| r["correct"] == true).count(),
            name,
        });
    }
    runs.sort_by(|a, b| b.started.cmp(&a.started).then(a.name.cmp(&b.name)));
    runs.truncate(RUNS_LISTED);
    Ok(runs)
}

fn read_small(path: &Path) -> Option<String> {
    let file = std::fs::File::open(path).ok()?;
    let metadata = file.metadata().ok()?;
    if !metadata.is_file() || metadata.len() > SUMMARY_LIMIT {
        return None;
    }
    std::io::read_to_string(file).ok()
}

/// A name the reports folder may hold: letters, digits and `-_.:`, not
/// starting with a dot (so neither `..` nor hidden files).
fn plain_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 200
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.' | ':'))
}

/// Where `run`/`file` is inside `reports`, and its type; `None` for anything
/// but a served file of a run (one folder deep at most) truly inside it.
pub fn resolve(reports: &Path, run: &str, file: &str) -> Option<(PathBuf, &'static str)> {
    let parts: Vec<&str> = file.split('/').collect();
    if !plain_name(run) || parts.len() > 2 || !parts.iter().all(|p| plain_name(p)) {
        return None;
    }
    let extension = Path::new(parts.last()?).extension()?.to_str()?;
    let kind = SERVED.iter().find(|(e, _)| *e == extension)?.1;
    let mut path = reports.join(run);
    path.extend(&parts);
    // A link inside the folder must not lead out of it.
    let real = path.canonicalize().ok()?;
    let root = reports.canonicalize().ok()?;
    (real.starts_with(&root) && real.is_file()).then_some((real, kind))
}

async fn run_file(
    State(state): State<ApiState>,
    UrlPath((run, file)): UrlPath<(String, String)>,
) -> Response {
    let reports = state.reports.borrow().clone();
    let Some((path, kind)) = resolve(&reports, &run, &file) else {
        return refused(StatusCode::NOT_FOUND, "no such file in the reports");
    };
    match tokio::fs::File::open(&path).await {
        Ok(file) => {
            let length = file.metadata().await.map(|m| m.len()).ok();
            let mut response = streaming(
                kind,
                Body::from_stream(tokio_util::io::ReaderStream::new(file)),
            );
            if let Some(length) = length {
                response
                    .headers_mut()
                    .insert(header::CONTENT_LENGTH, HeaderValue::from(length));
            }
            response
        }
        Err(e) => refused(StatusCode::NOT_FOUND, &format!("cannot open it: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reports(tag: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("mrocs-dashboard-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("paper-20261218T010000Z/round-1-triangle")).unwrap();
        std::fs::write(
            dir.join("paper-20261218T010000Z/summary.json"),
            r#"{"mission":"paper","state":"complete","started":"2026-12-18T01:00:00Z",
                "rounds":[{"correct":true},{"correct":false}]}"#,
        )
        .unwrap();
        std::fs::write(
            dir.join("paper-20261218T010000Z/round-1-triangle/track.png"),
            b"png",
        )
        .unwrap();
        dir
    }

    #[test]
    fn only_a_runs_own_files_of_the_served_kinds_are_found() {
        let dir = reports("resolve");
        let run = "paper-20261218T010000Z";
        let (path, kind) = resolve(&dir, run, "summary.json").unwrap();
        assert!(path.ends_with("summary.json"));
        assert_eq!(kind, "application/json");
        assert_eq!(
            resolve(&dir, run, "round-1-triangle/track.png").unwrap().1,
            "image/png"
        );
        for bad in [
            "../summary.json",
            "round-1-triangle/../../x.json",
            "/etc/passwd",
            ".hidden.json",
            "a/b/c.png",
            "summary.txt",
            "round-1-triangle",
            "missing.json",
            "",
        ] {
            assert!(resolve(&dir, run, bad).is_none(), "{bad}");
        }
        assert!(resolve(&dir, "..", "summary.json").is_none());
        assert!(resolve(&dir, "paper/..", "summary.json").is_none());
        // A link that leads out of the reports folder is not followed.
        let outside = dir.with_extension("outside.json");
        std::fs::write(&outside, "{}").unwrap();
        std::os::unix::fs::symlink(&outside, dir.join(run).join("leak.json")).unwrap();
        assert!(resolve(&dir, run, "leak.json").is_none());
        std::fs::remove_file(outside).unwrap();
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn runs_are_listed_with_their_summary_and_the_rest_is_skipped() {
        let dir = reports("list");
        std::fs::create_dir_all(dir.join("broken-run")).unwrap();
        std::fs::write(dir.join("broken-run/summary.json"), "{not json").unwrap();
        std::fs::write(dir.join(".lock"), "").unwrap();
        let runs = list_runs(&dir).unwrap();
        assert_eq!(
            runs,
            vec![RunEntry {
                name: "paper-20261218T010000Z".into(),
                mission: Some("paper".into()),
                state: Some("complete".into()),
                started: Some("2026-12-18T01:00:00Z".into()),
                rounds: 2,
                correct: 1,
            }]
        );
        assert!(list_runs(&dir.join("none-yet")).unwrap().is_empty());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn the_page_may_not_be_framed_nor_load_from_elsewhere() {
        let response = page(PAGE, "text/html; charset=utf-8");
        let headers = response.headers();
        assert_eq!(headers[header::X_FRAME_OPTIONS], "DENY");
        let policy = headers[header::CONTENT_SECURITY_POLICY].to_str().unwrap();
        assert!(policy.contains("frame-ancestors 'none'"), "{policy}");
        assert!(policy.contains("default-src 'none'"), "{policy}");
        // Nothing in the page names another host.
        for file in [PAGE, SCRIPT, STYLE] {
            assert!(!file.contains("http://") && !file.contains("https://"));
        }
        assert!(is_page("/") && is_page("/dashboard.js") && !is_page("/v1/status"));
    }
}
