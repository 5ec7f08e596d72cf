//! The control API: HTTP JSON, loopback by default, optionally behind a bearer
//! token. A thin shell: every handler forwards a [`Request`] to the daemon's task
//! and returns its answer. It serves its own connections: a request head must
//! arrive within 5 s, and at most [`MAX_CONNECTIONS`] are open at once.
//!
//! ```text
//! GET  /v1/status                  the drones and the mission (DaemonStatus)
//! POST /v1/missions/{name}/start   202, or 404 (no such mission) / 409 (busy, drone missing)
//! POST /v1/land                    land every drone, end the mission
//! POST /v1/emergency               cut every drone's motors
//!                                  (both: 200 when navdata confirmed it on
//!                                  every drone, else 502; per-drone answers)
//! ```

use axum::Json;
use axum::Router;
use axum::extract::{Path, Request as HttpRequest, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use hyper::service::Service as _;
use serde_json::json;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

use super::Request;
use super::admission::{Admission, Admit};
use super::dashboard;
use super::live::Live;

#[derive(Debug, Clone)]
pub struct ApiState {
    requests: mpsc::Sender<Request>,
    token: watch::Receiver<Option<String>>,
    /// The address the API is bound to: the only `Host` (and origin) accepted.
    bound: std::net::SocketAddr,
    /// What the dashboard streams, and the folder of past runs it lists.
    pub(super) live: Live,
    pub(super) reports: watch::Receiver<PathBuf>,
    /// Cancelled when the server stops: the dashboard's streams end with it.
    pub(super) stop: CancellationToken,
}

impl ApiState {
    pub fn new(
        requests: mpsc::Sender<Request>,
        token: watch::Receiver<Option<String>>,
        bound: std::net::SocketAddr,
    ) -> Self {
        Self {
            requests,
            token,
            bound,
            live: Live::default(),
            reports: watch::channel(PathBuf::new()).1,
            stop: CancellationToken::new(),
        }
    }

    /// The dashboard's sources: the live view and the reports folder.
    pub fn dashboard(self, live: Live, reports: watch::Receiver<PathBuf>) -> Self {
        Self {
            live,
            reports,
            ..self
        }
    }
}

/// Why a request that may come from a web page is refused, if it is. Any page
/// open in the operator's browser can send requests to a loopback port; the
/// browser lets it read no answer, but the request itself would still land (and
/// an emergency stop needs no answer). So, token or not:
///
/// - a request naming another host (`Host`) is refused: that is DNS rebinding,
///   a page whose own name now points at 127.0.0.1;
/// - a request from a page (`Origin`, or `Sec-Fetch-Site` other than
///   same-origin or none) is refused unless the page is this API's own origin;
/// - a `POST` must say `Content-Type: application/json`: a page can only send
///   that cross-origin after a CORS preflight, which this API never grants, so a
///   form or a `text/plain` fetch cannot act.
///
/// The CLI (and curl) send a matching `Host`, no `Origin`, and JSON.
pub fn browser_refusal(
    method: &axum::http::Method,
    headers: &HeaderMap,
    bound: std::net::SocketAddr,
) -> Option<&'static str> {
    let text = |name: &str| headers.get(name).and_then(|v| v.to_str().ok());
    let port = bound.port();
    let host_ok = |host: &str| {
        host == bound.to_string()
            || host == format!("localhost:{port}")
            || (bound.ip().is_loopback() && host == format!("127.0.0.1:{port}"))
    };
    // Rebinding only reaches loopback through a browser on this machine; an API
    // bound beyond loopback is reached under whatever name the network gives
    // it, and cannot run without a token there.
    if bound.ip().is_loopback() {
        match text(header::HOST.as_str()) {
            Some(host) if host_ok(host) => {}
            _ => return Some("the Host header must name this API's own address"),
        }
    }
    if let Some(origin) = headers.get(header::ORIGIN) {
        let own = origin
            .to_str()
            .ok()
            .and_then(|o| o.strip_prefix("http://"))
            .is_some_and(host_ok);
        if !own {
            return Some("requests from web pages are refused");
        }
    }
    if text("sec-fetch-site").is_some_and(|site| !matches!(site, "same-origin" | "none")) {
        return Some("requests from web pages are refused");
    }
    if method == axum::http::Method::POST {
        let json = text(header::CONTENT_TYPE.as_str()).is_some_and(|t| {
            t.split(';')
                .next()
                .is_some_and(|m| m.trim().eq_ignore_ascii_case("application/json"))
        });
        if !json {
            return Some("a POST must be sent with Content-Type: application/json");
        }
    }
    None
}

/// At most this many connections at once (see [`super::admission`]): the
/// rest of the daemon's file descriptors (1024 by default) stay free for
/// recordings and links. A new client has until this many more connections
/// arrive to send its request head before it can be evicted.
pub const MAX_CONNECTIONS: usize = 256;
/// A client has this long to send a request's head, on a new connection or
/// between the requests of a kept-alive one.
const HEADER_TIMEOUT: Duration = Duration::from_secs(5);
/// A request's head (and what the server buffers per connection) is small.
const MAX_BUFFER: usize = 64 * 1024;
/// When the process is out of file descriptors, `accept` fails at once: wait
/// before trying again rather than spin.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(50);

/// Serves the API until `stop`, then lets requests in flight finish (a few
/// seconds at most).
pub async fn serve(
    listener: tokio::net::TcpListener,
    state: ApiState,
    stop: CancellationToken,
) -> std::io::Result<()> {
    let app = router(ApiState {
        stop: stop.clone(),
        ..state
    });
    let table = Arc::new(Mutex::new(Admission::new(MAX_CONNECTIONS)));
    let connections = TaskTracker::new();
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(hyper_util::rt::TokioTimer::new())
        .header_read_timeout(HEADER_TIMEOUT)
        .max_buf_size(MAX_BUFFER);
    let mut last_accept_warning: Option<Instant> = None;
    loop {
        let stream = tokio::select! {
            _ = stop.cancelled() => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => stream,
                Err(e) => {
                    if last_accept_warning.is_none_or(|at| at.elapsed() > Duration::from_secs(10)) {
                        tracing::warn!("control API: cannot accept a connection: {e}");
                        last_accept_warning = Some(Instant::now());
                    }
                    tokio::time::sleep(ACCEPT_BACKOFF).await;
                    continue;
                }
            },
        };
        let close = CancellationToken::new();
        let id = match lock(&table).admit(close.clone()) {
            Admit::Accepted { id, evicted } => {
                if let Some(evicted) = evicted {
                    evicted.cancel();
                }
                id
            }
            Admit::Refused(_) => continue,
        };
        let app = hyper_util::service::TowerToHyperService::new(app.clone());
        let marks = table.clone();
        let service = hyper::service::service_fn(move |request| {
            lock(&marks).busy(id, true);
            let answer = app.call(request);
            let marks = marks.clone();
            async move {
                let response = answer.await;
                lock(&marks).busy(id, false);
                response
            }
        });
        let connection = http.serve_connection(hyper_util::rt::TokioIo::new(stream), service);
        let (table, stop) = (table.clone(), stop.clone());
        connections.spawn(async move {
            tokio::pin!(connection);
            let mut stopping = false;
            loop {
                tokio::select! {
                    _ = connection.as_mut() => break,
                    _ = close.cancelled() => break,
                    _ = stop.cancelled(), if !stopping => {
                        connection.as_mut().graceful_shutdown();
                        stopping = true;
                    }
                }
            }
            lock(&table).closed(id);
        });
    }
    connections.close();
    let _ = tokio::time::timeout(Duration::from_secs(5), connections.wait()).await;
    Ok(())
}

fn lock<T>(table: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    table
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

pub fn router(state: ApiState) -> Router {
    Router::new()
        .route("/v1/status", get(status))
        .route("/v1/missions/{name}/start", post(start))
        .route("/v1/land", post(land))
        .route("/v1/emergency", post(emergency))
        .merge(dashboard::routes())
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such endpoint") })
        .layer(middleware::from_fn_with_state(state.clone(), authorize))
        .with_state(state)
}

fn error(status: StatusCode, message: &str) -> Response {
    (status, Json(json!({ "error": message }))).into_response()
}

/// Compares in time independent of where the strings differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

async fn authorize(State(state): State<ApiState>, request: HttpRequest, next: Next) -> Response {
    if let Some(why) = browser_refusal(request.method(), request.headers(), state.bound) {
        return error(StatusCode::FORBIDDEN, why);
    }
    // The page itself holds no data: it loads without the token, then asks
    // the operator for it (the browser cannot send a header on navigation).
    let expected = if dashboard::is_page(request.uri().path()) {
        None
    } else {
        state.token.borrow().clone()
    };
    if let Some(expected) = expected {
        let given = bearer(request.headers());
        if !given.is_some_and(|g| same(g.as_bytes(), expected.as_bytes())) {
            let mut response = error(StatusCode::UNAUTHORIZED, "a valid bearer token is required");
            response.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                header::HeaderValue::from_static("Bearer"),
            );
            return response;
        }
    }
    next.run(request).await
}

fn bearer(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(header::AUTHORIZATION)?
        .to_str()
        .ok()?
        .strip_prefix("Bearer ")
}

/// Sends a request to the daemon's task and waits for its answer.
pub(super) async fn ask<T>(
    state: &ApiState,
    make: impl FnOnce(oneshot::Sender<T>) -> Request,
) -> Result<T, Response> {
    let (tx, rx) = oneshot::channel();
    let gone = || error(StatusCode::SERVICE_UNAVAILABLE, "the daemon is stopping");
    state.requests.send(make(tx)).await.map_err(|_| gone())?;
    rx.await.map_err(|_| gone())
}

/// A request whose answer is the response body.
async fn answer<T: serde::Serialize>(
    state: &ApiState,
    make: impl FnOnce(oneshot::Sender<T>) -> Request,
) -> Response {
    match ask(state, make).await {
        Ok(body) => Json(body).into_response(),
        Err(response) => response,
    }
}

async fn status(State(state): State<ApiState>) -> Response {
    answer(&state, Request::Status).await
}

async fn land(State(state): State<ApiState>) -> Response {
    acted(ask(&state, Request::Land).await)
}

async fn emergency(State(state): State<ApiState>) -> Response {
    acted(ask(&state, Request::Emergency).await)
}

/// 200 when every drone's navdata confirmed the command; 502 (the drones, not
/// the request, failed) with the same per-drone answer otherwise.
fn acted(action: Result<super::Action, Response>) -> Response {
    match action {
        Ok(action) if action.confirmed() => Json(action).into_response(),
        Ok(action) => (StatusCode::BAD_GATEWAY, Json(action)).into_response(),
        Err(response) => response,
    }
}

async fn start(State(state): State<ApiState>, Path(name): Path<String>) -> Response {
    match ask(&state, |reply| Request::Start {
        mission: name,
        reply,
    })
    .await
    {
        Ok(Ok(started)) => (StatusCode::ACCEPTED, Json(started)).into_response(),
        Ok(Err(refusal)) => error(
            StatusCode::from_u16(refusal.status).unwrap_or(StatusCode::CONFLICT),
            &refusal.error,
        ),
        Err(response) => response,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_whole() {
        assert!(same(b"s3cret", b"s3cret"));
        assert!(!same(b"s3cret", b"s3cres"));
        assert!(!same(b"s3cret", b"s3cre"));
        assert!(!same(b"", b"x"));
        let mut h = HeaderMap::new();
        assert_eq!(bearer(&h), None);
        h.insert(header::AUTHORIZATION, "Basic abc".parse().unwrap());
        assert_eq!(bearer(&h), None);
        h.insert(header::AUTHORIZATION, "Bearer abc".parse().unwrap());
        assert_eq!(bearer(&h), Some("abc"));
    }

    fn headers(pairs: &[(&'static str, &'static str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, v.parse().unwrap());
        }
        h
    }

    #[test]
    fn the_cli_passes_and_web_pages_do_not() {
        use axum::http::Method;
        let loopback: std::net::SocketAddr = "127.0.0.1:7301".parse().unwrap();
        let wide: std::net::SocketAddr = "0.0.0.0:7411".parse().unwrap();
        let refused_at = |bound, m: &Method, pairs: &[(&'static str, &'static str)]| {
            browser_refusal(m, &headers(pairs), bound)
        };
        let refused =
            |m: &Method, pairs: &[(&'static str, &'static str)]| refused_at(loopback, m, pairs);
        let json = ("content-type", "application/json");
        // What the CLI and curl send.
        assert_eq!(refused(&Method::GET, &[("host", "127.0.0.1:7301")]), None);
        assert_eq!(
            refused(&Method::POST, &[("host", "localhost:7301"), json]),
            None
        );
        assert_eq!(
            refused(
                &Method::POST,
                &[
                    ("host", "127.0.0.1:7301"),
                    ("content-type", "Application/JSON; charset=utf-8")
                ]
            ),
            None
        );
        // A page's "simple" cross-site POST: text/plain, no preflight.
        assert!(
            refused(
                &Method::POST,
                &[
                    ("host", "127.0.0.1:7301"),
                    ("origin", "https://evil.example"),
                    ("content-type", "text/plain")
                ]
            )
            .is_some()
        );
        // No Origin but not JSON either (a form, an old browser).
        assert!(
            refused(
                &Method::POST,
                &[("host", "127.0.0.1:7301"), ("content-type", "text/plain")]
            )
            .is_some()
        );
        // JSON from another origin (it would need a preflight; refused anyway).
        assert!(
            refused(
                &Method::POST,
                &[
                    ("host", "127.0.0.1:7301"),
                    ("origin", "http://evil.example"),
                    json
                ]
            )
            .is_some()
        );
        // Fetch metadata says a page sent it.
        assert!(
            refused(
                &Method::GET,
                &[("host", "127.0.0.1:7301"), ("sec-fetch-site", "cross-site")]
            )
            .is_some()
        );
        // DNS rebinding: the page's own name, now resolving to 127.0.0.1.
        assert!(refused(&Method::GET, &[("host", "evil.example:7301")]).is_some());
        assert!(refused(&Method::GET, &[("host", "127.0.0.1:7302")]).is_some());
        assert!(refused(&Method::GET, &[]).is_some());
        // Bound beyond loopback (token required there), any name may reach it;
        // pages still may not.
        let host = ("host", "ground.local:7411");
        assert_eq!(refused_at(wide, &Method::POST, &[host, json]), None);
        let page = ("origin", "http://evil.example");
        assert!(refused_at(wide, &Method::POST, &[host, page, json]).is_some());
        // The API's own origin (a page it would serve itself) is fine.
        assert_eq!(
            refused(
                &Method::POST,
                &[
                    ("host", "127.0.0.1:7301"),
                    ("origin", "http://127.0.0.1:7301"),
                    json
                ]
            ),
            None
        );
    }
}
