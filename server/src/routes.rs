//! The HTTP routes: the handlers of [`crate::http`] and the document of [`crate::openapi`],
//! behind the layers every request passes (metrics, request ids, tracing, JSON errors, the API
//! key, body limits).

use std::sync::Arc;

use axum::extract::{DefaultBodyLimit, Request};
use axum::middleware;
use axum::routing::{delete, get, post};
use axum::Router;
use tower::ServiceBuilder;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;

use crate::http::{
    act, authenticate, create_episode, delete_episode, healthz, json_errors, metrics, models, not_found, observe, read_body, readyz,
    require_json, tag_route, Http,
};
use crate::limits::Gate;
use crate::service::Service;

/// The routes. Decisions (`/act`, `/episodes`) read their body within the body deadline and
/// then wait for one of the decision permits shared with gRPC; the probes, metrics and
/// documents take no permit, so a busy or stalled server still answers its health checks.
pub fn router(svc: Arc<Service>, gate: Gate) -> Router {
    let limits = gate.limits;
    let decisions = Router::new()
        .route("/act", post(act))
        .route("/episodes", post(create_episode))
        .route("/episodes/{id}", delete(delete_episode))
        .route_layer(
            ServiceBuilder::new().layer(middleware::from_fn(require_json)).layer(middleware::from_fn_with_state(limits, read_body)),
        );
    Router::new()
        .merge(decisions)
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .route("/metrics", get(metrics))
        .route("/v1/models", get(models))
        .route("/openapi.json", get(crate::openapi::serve))
        .fallback(not_found)
        .route_layer(middleware::from_fn(tag_route))
        .layer(
            ServiceBuilder::new()
                .layer(middleware::from_fn_with_state(svc.clone(), observe))
                .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
                .layer(TraceLayer::new_for_http().make_span_with(|req: &Request| {
                    let id = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("-").to_string();
                    tracing::info_span!("http", method = %req.method(), uri = %req.uri(), request_id = %id)
                }))
                .layer(PropagateRequestIdLayer::x_request_id())
                .layer(middleware::from_fn(json_errors))
                .layer(middleware::from_fn_with_state(Http { svc: svc.clone(), gate: gate.clone() }, authenticate))
                // axum's own extractor limit (2 MiB by default) is the same limit
                .layer(DefaultBodyLimit::max(limits.body_limit))
                .layer(RequestBodyLimitLayer::new(limits.body_limit)),
        )
        .with_state(Http { svc, gate })
}
