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
}

impl ApiState {
    pub fn new(requests: mpsc::Sender<Request>, token: watch::Receiver<Option<String>>) -> Self {
        Self { requests, token }
    }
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
}
