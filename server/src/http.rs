//! The HTTP front end (axum): translation and validation only, decisions are the service's.

use std::sync::Arc;
use std::time::Instant;

use axum::body::{Body, Bytes};
use axum::extract::{ConnectInfo, FromRef, MatchedPath, Path, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::value::RawValue;
use serde_json::Value;

use crate::api::{ActRequest, ActResponse, EpisodeCreated, EpisodeRequest, ErrorBody, Models, Readiness};
use crate::limits::{Gate, HttpLimits};
use crate::service::{Service, ServiceError};
use crate::tenants::{Client, Tenant};

/// The router's state: the service and the limits it is reached through.
#[derive(Clone)]
pub(crate) struct Http {
    pub(crate) svc: Arc<Service>,
    pub(crate) gate: Gate,
}

impl FromRef<Http> for Arc<Service> {
    fn from_ref(h: &Http) -> Arc<Service> {
        h.svc.clone()
    }
}

impl FromRef<Http> for Gate {
    fn from_ref(h: &Http) -> Gate {
        h.gate.clone()
    }
}

/// The client of a request: the tenant `authenticate` found, else the peer's address (or a
/// trusted proxy's `X-Forwarded-For`).
pub(crate) struct Caller(pub(crate) Client);

impl axum::extract::FromRequestParts<Http> for Caller {
    type Rejection = std::convert::Infallible;
    async fn from_request_parts(parts: &mut axum::http::request::Parts, state: &Http) -> Result<Caller, Self::Rejection> {
        let peer = parts.extensions.get::<ConnectInfo<std::net::SocketAddr>>().map(|c| c.0);
        let forwarded = parts.headers.get("x-forwarded-for").and_then(|v| v.to_str().ok());
        Ok(Caller(state.gate.client(parts.extensions.get::<Tenant>(), peer, forwarded)))
    }
}

/// Every error the HTTP front end answers, typed: its status and its `kind` are mapped here,
/// once (the service's own errors as `Service`; gRPC maps those in `grpc::status`).
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// Malformed JSON, an empty or cut-short body, a duplicated key, a field of the wrong type.
    #[error("{0}")]
    BadRequest(String),
    #[error("field `observation`: missing")]
    MissingObservation,
    #[error("no such route (see /openapi.json)")]
    NoRoute,
    #[error("the body did not arrive within {0:?}")]
    BodyTimeout(std::time::Duration),
    #[error("body larger than {0} bytes")]
    BodyTooLarge(usize),
    #[error("Content-Type must be application/json (got `{0}`)")]
    UnsupportedMediaType(String),
    #[error("missing or wrong API key (Authorization: Bearer <key>)")]
    Unauthorized,
    /// What a layer answered with a text body (`json_errors` gives it the JSON shape).
    #[error("{1}")]
    Layer(StatusCode, String),
}

impl ApiError {
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::Service(e) => match e {
                ServiceError::BadRequest(_) => StatusCode::BAD_REQUEST,
                ServiceError::InvalidObservation { .. } | ServiceError::UnknownModel(..) => StatusCode::UNPROCESSABLE_ENTITY,
                ServiceError::UnknownEpisode(_) => StatusCode::NOT_FOUND,
                ServiceError::TooManyEpisodes(_) | ServiceError::ClientQuota(..) => StatusCode::TOO_MANY_REQUESTS,
                ServiceError::Timeout(_) => StatusCode::REQUEST_TIMEOUT,
                ServiceError::Agent(_) | ServiceError::Internal => StatusCode::INTERNAL_SERVER_ERROR,
                ServiceError::ShuttingDown => StatusCode::SERVICE_UNAVAILABLE,
            },
            ApiError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ApiError::MissingObservation => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::NoRoute => StatusCode::NOT_FOUND,
            ApiError::BodyTimeout(_) => StatusCode::REQUEST_TIMEOUT,
            ApiError::BodyTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::Layer(status, _) => *status,
        }
    }

    /// The `kind` of the JSON body: a stable name a client can match on.
    pub fn kind(&self) -> &'static str {
        match self {
            ApiError::Service(e) => match e {
                ServiceError::BadRequest(_) => "bad_request",
                ServiceError::InvalidObservation { .. } => "invalid_observation",
                ServiceError::UnknownModel(..) => "unknown_model",
                ServiceError::UnknownEpisode(_) => "unknown_episode",
                ServiceError::TooManyEpisodes(_) | ServiceError::ClientQuota(..) => "too_many_episodes",
                ServiceError::Timeout(_) => "timeout",
                ServiceError::Agent(_) | ServiceError::Internal => "agent_failure",
                ServiceError::ShuttingDown => "unavailable",
            },
            ApiError::BadRequest(_) => "bad_request",
            ApiError::MissingObservation => "invalid_observation",
            ApiError::NoRoute => "not_found",
            ApiError::BodyTimeout(_) => "timeout",
            ApiError::BodyTooLarge(_) => "body_too_large",
            ApiError::UnsupportedMediaType(_) => "unsupported_media_type",
            ApiError::Unauthorized => "unauthorized",
            ApiError::Layer(status, _) => match *status {
                StatusCode::PAYLOAD_TOO_LARGE => "body_too_large",
                StatusCode::METHOD_NOT_ALLOWED => "method_not_allowed",
                StatusCode::REQUEST_TIMEOUT => "timeout",
                StatusCode::UNSUPPORTED_MEDIA_TYPE => "unsupported_media_type",
                s if s.is_server_error() => "internal",
                _ => "bad_request",
            },
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut r = (self.status(), Json(ErrorBody { error: self.to_string(), kind: self.kind().to_string() })).into_response();
        if matches!(self, ApiError::Unauthorized) {
            r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        r
    }
}

/// Whether a body's text starts (after whitespace) as a JSON object: checked before a struct is
/// read from it, since serde would also read a struct from a JSON array.
fn opens_an_object(text: &[u8]) -> bool {
    text.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{')
}

/// A request body read into its type (an empty body is `{}`): malformed JSON, a body that is
/// not an object (`shape` says what is expected) and a field of the wrong type (named by its
/// path) are 400s. Read straight from the bytes: the observation inside stays raw text until
/// the model's grid is known (`parse_observation`), so it is parsed once.
fn parse_body<T: serde::de::DeserializeOwned>(body: &Bytes, shape: &str) -> Result<T, ApiError> {
    let bad = ApiError::BadRequest;
    let text: &[u8] = if body.is_empty() { b"{}" } else { body };
    // checked before the type: serde would also read a struct from a JSON array
    if !opens_an_object(text) {
        return Err(match serde_json::from_slice::<serde::de::IgnoredAny>(text) {
            Ok(_) => bad(format!("expected a JSON object {shape}")),
            Err(e) => bad(format!("malformed JSON: {e}")),
        });
    }
    // serde_json keeps the last of a duplicated key (and a derived struct refuses one only at
    // its own level): one walk over the text finds it at any depth
    crate::unique_keys::check(text).map_err(bad)?;
    let mut de = serde_json::Deserializer::from_slice(text);
    let read = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let inner = e.inner();
        if inner.is_syntax() || inner.is_eof() {
            bad(format!("malformed JSON: {inner}"))
        } else {
            bad(format!("field `{}`: {inner}", e.path()))
        }
    })?;
    de.end().map_err(|e| bad(format!("malformed JSON: {e}")))?;
    Ok(read)
}

/// `POST /act`'s body (the fields of [`ActRequest`]) with the observation read in the same
/// pass, in Grid2Op's plain form: one pass over the text instead of a syntax check and a read.
/// Any body it does not take (another form of the observation, a duplicated key, an error)
/// goes to [`parse_body`] and [`ActRequest`], which read more forms and name the error.
#[derive(serde::Deserialize)]
struct PlainActRequest {
    #[serde(default)]
    observation: Option<grid::ObservationWire>,
    #[serde(default)]
    forecast: Option<Box<RawValue>>,
    #[serde(default)]
    episode_id: Option<String>,
    #[serde(default)]
    model: Option<String>,
}

impl PlainActRequest {
    fn parse(body: &[u8]) -> Option<PlainActRequest> {
        // an object only (serde would also read the struct from an array)
        if !opens_an_object(body) {
            return None;
        }
        // text: the values of keys the typed reader skips are not checked for UTF-8 on their
        // own (the raw observation of the other reader is), and invalid UTF-8 is a 400
        let text = std::str::from_utf8(body).ok()?;
        let mut de = serde_json::Deserializer::from_str(text);
        let read = serde::Deserialize::deserialize(&mut de).ok()?;
        de.end().ok()?;
        Some(read)
    }
}

/// A body's observation: already read in the plain form, or raw text.
enum ObservationText {
    Plain(Box<grid::ObservationWire>),
    Raw(Box<RawValue>),
}

/// Grid2Op's observation JSON (and its forecast) read into ours and checked against the grid
/// of the model that decides.
fn parse_observation(net: &grid::Network, obs: ObservationText, forecast: Option<&RawValue>) -> Result<grid::Observation, ServiceError> {
    // the body's reader checked the syntax of both (and read a plain observation); a number
    // out of f64's range in raw text, say, is only found here, and is still a malformed body
    // (400), not a bad observation (422)
    let malformed = |e: String| ServiceError::BadRequest(format!("malformed JSON: {e}"));
    let read = match obs {
        ObservationText::Plain(wire) => grid::Observation::from_wire(net, *wire),
        ObservationText::Raw(text) => grid::Observation::from_grid2op_json_str(net, text.get()),
    };
    let mut o = read.map_err(|e| if e.is_malformed_json() { ServiceError::BadRequest(e.msg) } else { e.into() })?;
    let forecast = forecast.map(|f| serde_json::from_str::<Value>(f.get()).map_err(|e| malformed(e.to_string()))).transpose()?;
    o.forecast = forecast.map(|f| grid::forecast_from_json(net, &f)).transpose()?;
    Ok(o)
}

/// Decide on an observation
#[utoipa::path(post, path = "/act", tag = "decisions", request_body = ActRequest,
    responses(
        (status = 200, description = "the action", body = ActResponse),
        (status = 400, description = "malformed JSON, an empty body, a duplicated key at any depth, not an object, a field of the wrong type, or a body cut short", body = ErrorBody),
        (status = 401, description = "missing or wrong API key (when the server has one)", body = ErrorBody),
        (status = 404, description = "unknown episode", body = ErrorBody),
        (status = 408, description = "the body did not arrive within --body-timeout, or the decision took longer than --request-timeout", body = ErrorBody),
        (status = 413, description = "body larger than --body-limit", body = ErrorBody),
        (status = 415, description = "a body whose Content-Type is not application/json", body = ErrorBody),
        (status = 422, description = "observation or forecast that does not fit the model's grid, non-finite or out-of-range values, bad topology, unknown model", body = ErrorBody),
        (status = 500, description = "agent failure (a generic message; the server logs the cause)", body = ErrorBody),
        (status = 503, description = "the server is shutting down", body = ErrorBody),
    ))]
pub(crate) async fn act(
    State(svc): State<Arc<Service>>,
    State(gate): State<Gate>,
    Caller(client): Caller,
    body: Bytes,
) -> Result<Json<ActResponse>, ApiError> {
    if body.iter().all(u8::is_ascii_whitespace) {
        return Err(ApiError::BadRequest("empty body: expected a JSON object {\"observation\": ...}".into()));
    }
    let (observation, forecast, episode, model) = match PlainActRequest::parse(&body) {
        // the plain form refuses a duplicated key of its own fields; the forecast is raw text
        Some(r) => {
            if let Some(f) = &r.forecast {
                crate::unique_keys::check_at(f.get().as_bytes(), "forecast").map_err(ApiError::BadRequest)?;
            }
            (r.observation.map(|o| ObservationText::Plain(Box::new(o))), r.forecast, r.episode_id, r.model)
        }
        None => {
            let r: ActRequest = parse_body(&body, "{\"observation\": ..., \"forecast\"?, \"episode_id\"?, \"model\"?}")?;
            (r.observation.map(ObservationText::Raw), r.forecast, r.episode_id, r.model)
        }
    };
    let obs = observation.ok_or(ApiError::MissingObservation)?;
    let s = svc.clone();
    let out = gate
        .decide(move || {
            let route = s.route(model.as_deref(), episode.as_deref(), &client)?;
            let obs = parse_observation(route.network(), obs, forecast.as_deref())?;
            s.act(route, obs)
        })
        .await?;
    let net = out.model.network().clone();
    Ok(Json(ActResponse {
        action: out.action.to_grid2op_dict(&net),
        episode_id: out.episode_id,
        model: out.model.name.clone(),
        reason: out.reason,
        latency_us: out.latency_us,
    }))
}

/// Start an episode
#[utoipa::path(post, path = "/episodes", tag = "decisions", request_body(content = Option<EpisodeRequest>, description = "optional"),
    responses(
        (status = 201, description = "created", body = EpisodeCreated),
        (status = 400, description = "malformed JSON, a duplicated key, not an object, `model` not a string, or a body cut short", body = ErrorBody),
        (status = 401, description = "missing or wrong API key (when the server has one)", body = ErrorBody),
        (status = 408, description = "the body did not arrive within --body-timeout", body = ErrorBody),
        (status = 413, description = "body larger than --body-limit", body = ErrorBody),
        (status = 415, description = "a body whose Content-Type is not application/json", body = ErrorBody),
        (status = 422, description = "unknown model", body = ErrorBody),
        (status = 429, description = "too many episodes held (in all, or by this client)", body = ErrorBody),
        (status = 503, description = "the server is shutting down", body = ErrorBody),
    ))]
pub(crate) async fn create_episode(
    State(svc): State<Arc<Service>>,
    State(gate): State<Gate>,
    Caller(client): Caller,
    body: Bytes,
) -> Result<(StatusCode, Json<EpisodeCreated>), ApiError> {
    let EpisodeRequest { model } = parse_body(&body, "{\"model\"?} (or no body)")?;
    let s = svc.clone();
    let id = gate.decide(move || s.create_episode(model.as_deref(), client)).await?;
    Ok((StatusCode::CREATED, Json(EpisodeCreated { episode_id: id, ttl_s: svc.episode_ttl.as_secs() })))
}

/// End an episode
#[utoipa::path(delete, path = "/episodes/{id}", tag = "decisions", params(("id" = String, Path, description = "the episode id")),
    responses(
        (status = 204, description = "deleted"),
        (status = 400, description = "an id that is not UTF-8 once percent-decoded, or a body cut short", body = ErrorBody),
        (status = 401, description = "missing or wrong API key (when the server has one)", body = ErrorBody),
        (status = 404, description = "unknown episode (or another client's, with --api-keys)", body = ErrorBody),
        (status = 408, description = "a body that did not arrive within --body-timeout", body = ErrorBody),
        (status = 413, description = "a body larger than --body-limit", body = ErrorBody),
        (status = 415, description = "a body whose Content-Type is not application/json", body = ErrorBody),
    ))]
pub(crate) async fn delete_episode(
    State(svc): State<Arc<Service>>,
    Caller(client): Caller,
    Path(id): Path<String>,
) -> Result<StatusCode, ApiError> {
    if svc.delete_episode(&id, &client) {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(ServiceError::UnknownEpisode(crate::service::shown(&id)).into())
    }
}

/// Liveness (no API key, no decision permit)
#[utoipa::path(get, path = "/healthz", tag = "probes", responses((status = 200, description = "ok", body = String, content_type = "text/plain")))]
pub(crate) async fn healthz() -> &'static str {
    "ok"
}

/// Readiness: models loaded (no API key, no decision permit)
#[utoipa::path(get, path = "/readyz", tag = "probes", responses((status = 200, description = "ready", body = Readiness), (status = 503, description = "not ready", body = Readiness)))]
pub(crate) async fn readyz(State(svc): State<Arc<Service>>) -> (StatusCode, Json<Readiness>) {
    let ready = !svc.models().is_empty();
    let status = if ready { StatusCode::OK } else { StatusCode::SERVICE_UNAVAILABLE };
    (status, Json(Readiness { ready, models: svc.models().iter().map(|m| m.name.clone()).collect() }))
}

/// Prometheus metrics
#[utoipa::path(get, path = "/metrics", tag = "probes",
    responses((status = 200, description = "text exposition format", body = String, content_type = "text/plain"),
              (status = 401, description = "missing or wrong API key (when the server has one)", body = ErrorBody)))]
pub(crate) async fn metrics(State(svc): State<Arc<Service>>) -> Response {
    let mut r = svc.metrics.render().into_response();
    r.headers_mut().insert(header::CONTENT_TYPE, HeaderValue::from_static("text/plain; version=0.0.4"));
    r
}

/// Loaded models
#[utoipa::path(get, path = "/v1/models", tag = "models",
    responses((status = 200, description = "the models", body = Models),
              (status = 401, description = "missing or wrong API key (when the server has one)", body = ErrorBody)))]
pub(crate) async fn models(State(svc): State<Arc<Service>>) -> Json<Models> {
    Json(Models { models: svc.models().iter().map(|m| m.describe()).collect() })
}

pub(crate) async fn not_found() -> ApiError {
    ApiError::NoRoute
}

/// Every error leaves as `{"error", "kind"}` JSON, also those the layers answer themselves
/// (413 body too large, 405, 408 timeout) with a text body.
pub(crate) async fn json_errors(req: Request, next: Next) -> Response {
    let resp = next.run(req).await;
    let status = resp.status();
    let is_json = resp.headers().get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).is_some_and(|v| v.starts_with("application/json"));
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return resp;
    }
    let text =
        axum::body::to_bytes(resp.into_body(), 4096).await.map(|b| String::from_utf8_lossy(&b).trim().to_string()).unwrap_or_default();
    let msg = if text.is_empty() { status.canonical_reason().unwrap_or("error").to_lowercase() } else { text };
    ApiError::Layer(status, msg).into_response()
}

/// POST bodies are JSON: a request with a body of another content type (a web form,
/// text/plain, which a browser page can send without a CORS preflight) is refused with 415. An
/// empty body (`POST /episodes` with no model) needs none.
pub(crate) async fn require_json(req: Request, next: Next) -> Response {
    let has_body =
        req.headers().get(header::CONTENT_LENGTH).map_or(req.headers().contains_key(header::TRANSFER_ENCODING), |v| v.as_bytes() != b"0");
    if req.method() == axum::http::Method::POST && has_body {
        let ct = req.headers().get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).unwrap_or("");
        let essence = ct.split(';').next().unwrap_or("").trim();
        if !essence.eq_ignore_ascii_case("application/json") {
            let shown: String = ct.chars().take(64).collect();
            return ApiError::UnsupportedMediaType(shown).into_response();
        }
    }
    next.run(req).await
}

/// The body is read within `body_timeout` before the request may wait for a decision
/// permit: a client that sends its body slowly holds nothing but its own connection.
pub(crate) async fn read_body(State(limits): State<HttpLimits>, req: Request, next: Next) -> Response {
    let (parts, body) = req.into_parts();
    match tokio::time::timeout(limits.body_timeout, axum::body::to_bytes(body, limits.body_limit)).await {
        Err(_) => ApiError::BodyTimeout(limits.body_timeout).into_response(),
        Ok(Err(e)) if too_large(&e) => ApiError::BodyTooLarge(limits.body_limit).into_response(),
        Ok(Err(_)) => ApiError::BadRequest("the body was cut short or badly chunked".into()).into_response(),
        Ok(Ok(bytes)) => next.run(Request::from_parts(parts, Body::from(bytes))).await,
    }
}

/// Whether a body read failed on the size limit (rather than on the connection or the framing).
fn too_large(e: &axum::Error) -> bool {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cause {
        if c.is::<http_body_util::LengthLimitError>() {
            return true;
        }
        cause = c.source();
    }
    false
}

/// With an API key, every route but the probes (`/healthz`, `/readyz`) needs
/// `Authorization: Bearer <key>`; the tenant it names goes with the request ([`Caller`]), and
/// a named client's requests are counted under its name.
pub(crate) async fn authenticate(State(http): State<Http>, mut req: Request, next: Next) -> Response {
    let path = req.uri().path();
    let header = req.headers().get(header::AUTHORIZATION).and_then(|v| v.to_str().ok());
    let tenant = if path == "/healthz" || path == "/readyz" { Some(Tenant(None)) } else { http.gate.authorize(header) };
    let Some(tenant) = tenant else {
        return ApiError::Unauthorized.into_response();
    };
    let name = tenant.0.clone();
    req.extensions_mut().insert(tenant);
    let resp = next.run(req).await;
    if let Some(name) = name {
        http.svc.metrics.record_client_request(&name, resp.status().as_str());
    }
    resp
}

/// Count requests and their latency by route and status.
/// Every request, whoever answers it (the router, the fallback, the limit and key layers):
/// the route label is the matched route (a bounded set), `unrouted` for everything else.
pub(crate) async fn observe(State(svc): State<Arc<Service>>, req: Request, next: Next) -> Response {
    let t0 = Instant::now();
    let resp = next.run(req).await;
    let route = resp.extensions().get::<MatchedPath>().map(|p| p.as_str().to_string()).unwrap_or_else(|| "unrouted".into());
    let status = resp.status();
    svc.metrics.record_request(&route, status.as_str(), status.is_client_error() || status.is_server_error(), t0.elapsed());
    resp
}

/// Hands the matched route to [`observe`], which runs before routing.
pub(crate) async fn tag_route(req: Request, next: Next) -> Response {
    let route = req.extensions().get::<MatchedPath>().cloned();
    let mut resp = next.run(req).await;
    if let Some(r) = route {
        resp.extensions_mut().insert(r);
    }
    resp
}
