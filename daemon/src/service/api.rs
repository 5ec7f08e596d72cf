//! The control API: HTTP JSON, loopback by default, optionally behind a bearer
//! token. A thin shell: every handler forwards a [`Request`] to the daemon's task
//! and returns its answer.
//!
//! ```text
//! GET  /v1/status                  the drones and the mission (DaemonStatus)
//! POST /v1/missions/{name}/start   202, or 404 (no such mission) / 409 (busy, drone missing)
//! POST /v1/land                    land every drone, end the mission
//! POST /v1/emergency               cut every drone's motors
//! ```

use axum::Json;
use axum::Router;
use axum::extract::{Path, Request as HttpRequest, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::json;
use tokio::sync::{mpsc, oneshot, watch};
use tokio_util::sync::CancellationToken;

use super::Request;

#[derive(Debug, Clone)]
pub struct ApiState {
    requests: mpsc::Sender<Request>,
    token: watch::Receiver<Option<String>>,
    /// The address the API is bound to: the only `Host` (and origin) accepted.
    bound: std::net::SocketAddr,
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

pub async fn serve(
    listener: tokio::net::TcpListener,
    state: ApiState,
    stop: CancellationToken,
) -> std::io::Result<()> {
    axum::serve(listener, router(state))
        .with_graceful_shutdown(async move { stop.cancelled().await })
        .await
}

pub fn router(state: ApiState) -> Router {
    Router::new()
        .route("/v1/status", get(status))
        .route("/v1/missions/{name}/start", post(start))
        .route("/v1/land", post(land))
        .route("/v1/emergency", post(emergency))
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
    let expected = state.token.borrow().clone();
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
async fn ask<T>(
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
    answer(&state, Request::Land).await
}

async fn emergency(State(state): State<ApiState>) -> Response {
    answer(&state, Request::Emergency).await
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
