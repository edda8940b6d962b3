//! The server's HTTP endpoint (`--http ADDR`): `/healthz`, `/readyz` and
//! `/metrics` for orchestrators and Prometheus, and a router that other
//! modules add their routes to (WebSocket routes included: axum's `ws`).
//!
//! It runs as tasks of its own on the server's tokio runtime and reads only
//! what the tick loop publishes ([`Telemetry`]), so no request, however slow,
//! waits on or holds up a tick. The port is bound when the endpoint is made
//! (a busy port is an error at start, before the server listens for
//! players). With a token ([`HttpEndpoint::require_token`]) every route but
//! the health checks asks for `Authorization: Bearer TOKEN` or, from a
//! browser, the cookie that `/?token=TOKEN` sets ([`token`]).

mod metrics;
mod token;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;

use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::middleware;
use axum::response::{IntoResponse, Response};
use axum::routing::{MethodRouter, get};
use tokio::task::JoinHandle;

use super::error::NetError;
use super::telemetry::Telemetry;

pub use metrics::Metrics;
use token::HttpToken;

/// A bound HTTP endpoint and its routes, ready to [`spawn`](Self::spawn).
#[derive(Debug)]
pub struct HttpEndpoint {
    listener: std::net::TcpListener,
    addr: SocketAddr,
    /// `/healthz` and `/readyz`: never behind the token (probes carry none).
    probes: Router,
    /// Everything else.
    routes: Router,
    token: Option<Arc<HttpToken>>,
}

impl HttpEndpoint {
    /// Binds `addr` (port 0: any free port) and adds the health, readiness
    /// and metrics routes over `telemetry`.
    pub fn bind(addr: SocketAddr, telemetry: &Telemetry) -> Result<Self, NetError> {
        let bound = std::net::TcpListener::bind(addr)
            .and_then(|l| l.set_nonblocking(true).map(|()| l))
            .and_then(|l| l.local_addr().map(|a| (l, a)));
        let (listener, addr) = bound.map_err(|source| NetError::HttpBind { addr, source })?;
        let probes = Router::new()
            .route("/healthz", get(healthz))
            .route("/readyz", get(readyz))
            .with_state(telemetry.clone());
        let routes = Router::new().route(
            "/metrics",
            get(metrics::scrape).with_state(Arc::new(Metrics::new(telemetry))),
        );
        Ok(Self {
            listener,
            addr,
            probes,
            routes,
            token: None,
        })
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Adds a route (with its state already given: `get(h).with_state(s)`).
    pub fn route(mut self, path: &str, method_router: MethodRouter) -> Self {
        self.routes = self.routes.route(path, method_router);
        self
    }

    /// Adds every route of `router`.
    pub fn merge(mut self, router: Router) -> Self {
        self.routes = self.routes.merge(router);
        self
    }

    /// Every route but the health checks asks for `Bearer token` (or the
    /// browser's cookie that `/?token=` trades it for).
    pub fn require_token(mut self, token: String) -> Self {
        self.token = Some(Arc::new(HttpToken::new(token)));
        self
    }

    /// Serves until `shutdown` completes, on the current tokio runtime.
    pub fn spawn(
        self,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> Result<JoinHandle<()>, NetError> {
        let addr = self.addr;
        let listener = tokio::net::TcpListener::from_std(self.listener)
            .map_err(|source| NetError::HttpBind { addr, source })?;
        let routes = match self.token {
            Some(token) => self
                .routes
                .layer(middleware::from_fn_with_state(token, token::require)),
            None => self.routes,
        };
        let app = self.probes.merge(routes);
        Ok(tokio::spawn(async move {
            let served = axum::serve(listener, app).with_graceful_shutdown(shutdown);
            if let Err(e) = served.await {
                tracing::error!("HTTP endpoint {addr} stopped: {e}");
            }
        }))
    }
}

/// 200 while the tick loop advanced recently ([`Published::alive`](super::telemetry::Published::alive)).
async fn healthz(State(telemetry): State<Telemetry>) -> Response {
    let published = telemetry.latest();
    if published.alive(Instant::now()) {
        (StatusCode::OK, format!("ok: tick {}\n", published.tick)).into_response()
    } else {
        let age = published.last_tick.elapsed().as_secs_f64();
        let body = format!("stalled: no tick for {age:.1} s\n");
        (StatusCode::SERVICE_UNAVAILABLE, body).into_response()
    }
}

/// 200 while listening and taking players.
async fn readyz(State(telemetry): State<Telemetry>) -> Response {
    let p = telemetry.latest();
    if p.ready() {
        (StatusCode::OK, "ready\n").into_response()
    } else if !p.accepting {
        (StatusCode::SERVICE_UNAVAILABLE, "not accepting players\n").into_response()
    } else {
        let body = format!("full: {}/{} players\n", p.players, p.max_clients);
        (StatusCode::SERVICE_UNAVAILABLE, body).into_response()
    }
}
