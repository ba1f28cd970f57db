//! The gRPC front end (tonic): `Act` and the `RunEpisode` stream, over the same service.

use std::pin::Pin;
use std::sync::Arc;

use proto::v1::agent_service_server::{AgentService, AgentServiceServer};
use proto::v1::{episode_message, ActRequest, ActResponse, EpisodeMessage, Reason};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::{Stream, StreamExt};
use tonic::{Request, Response, Status, Streaming};

use crate::limits::Gate;
use crate::service::{Outcome, Service, ServiceError};
use crate::tenants::{Client, Tenant};

pub struct Grpc {
    pub svc: Arc<Service>,
    pub gate: Gate,
}

fn status(e: ServiceError) -> Status {
    match &e {
        ServiceError::BadRequest(_) | ServiceError::InvalidObservation { .. } | ServiceError::UnknownModel(..) => {
            Status::invalid_argument(e.to_string())
        }
        ServiceError::UnknownEpisode(_) => Status::not_found(e.to_string()),
        ServiceError::TooManyEpisodes(_) | ServiceError::ClientQuota(..) => Status::resource_exhausted(e.to_string()),
        ServiceError::Timeout(_) => Status::deadline_exceeded(e.to_string()),
        ServiceError::Agent(_) | ServiceError::Internal => Status::internal(e.to_string()),
        ServiceError::ShuttingDown => Status::unavailable(e.to_string()),
    }
}

fn response(out: Outcome) -> ActResponse {
    let net = out.model.network().clone();
    let r = &out.reason;
    ActResponse {
        action: Some(proto::action_to_proto(&out.action, &net)),
        episode_id: out.episode_id.unwrap_or_default(),
        reason: Some(Reason {
            kind: r.kind.as_str().to_string(),
            hazard: r.hazard,
            max_rho: r.max_rho,
            goal_active: r.goal_active,
            new_goal: r.new_goal,
            queue_len: r.queue_len as u32,
            simulated_max_rho: r.simulated_max_rho,
            note: r.note.clone().unwrap_or_default(),
            forecast: r.forecast,
        }),
        latency_us: out.latency_us,
    }
}

async fn decide(
    svc: &Arc<Service>,
    gate: &Gate,
    client: &Client,
    model: Option<String>,
    episode: Option<String>,
    obs: proto::v1::Observation,
) -> Result<ActResponse, Status> {
    let (s, client) = (svc.clone(), client.clone());
    let out = gate
        .decide(move || {
            let route = s.route(model.as_deref(), episode.as_deref(), &client)?;
            let obs = proto::observation_from_proto(route.network(), &obs)?;
            s.act(route, obs)
        })
        .await;
    out.map(response).map_err(status)
}

/// Count a gRPC request of `route` and its latency, whatever it answered (and under its
/// client's name when a named key authenticated it).
fn record(svc: &Service, client: &Client, route: &str, t0: std::time::Instant, r: &Result<ActResponse, Status>) {
    let code = r.as_ref().err().map_or(0, |s| s.code() as i32).to_string();
    svc.metrics.record_request(route, &code, code != "0", t0.elapsed());
    if let Client::Named(name) = client {
        svc.metrics.record_client_request(name, &code);
    }
}

/// The client of a call: the tenant the key check found, else the peer's address (or a
/// trusted proxy's `x-forwarded-for`).
fn client_of<T>(gate: &Gate, req: &Request<T>) -> Client {
    let forwarded = req.metadata().get("x-forwarded-for").and_then(|v| v.to_str().ok());
    gate.client(req.extensions().get::<Tenant>(), req.remote_addr(), forwarded)
}

/// Deletes the stream's episode however the stream ends (client gone included).
struct EpisodeGuard {
    svc: Arc<Service>,
    client: Client,
    id: Option<String>,
}

impl Drop for EpisodeGuard {
    fn drop(&mut self) {
        if let Some(id) = self.id.take() {
            self.svc.delete_episode(&id, &self.client);
        }
    }
}

#[tonic::async_trait]
impl AgentService for Grpc {
    async fn act(&self, request: Request<ActRequest>) -> Result<Response<ActResponse>, Status> {
        let t0 = std::time::Instant::now();
        let client = client_of(&self.gate, &request);
        let req = request.into_inner();
        let obs = req.observation.ok_or_else(|| Status::invalid_argument("field `observation`: missing"))?;
        let r = decide(
            &self.svc,
            &self.gate,
            &client,
            Some(req.model).filter(|m| !m.is_empty()),
            Some(req.episode_id).filter(|e| !e.is_empty()),
            obs,
        )
        .await;
        record(&self.svc, &client, "grpc Act", t0, &r);
        r.map(Response::new)
    }

    type RunEpisodeStream = Pin<Box<dyn Stream<Item = Result<ActResponse, Status>> + Send + 'static>>;

    async fn run_episode(&self, request: Request<Streaming<EpisodeMessage>>) -> Result<Response<Self::RunEpisodeStream>, Status> {
        let client = client_of(&self.gate, &request);
        let mut inbound = request.into_inner();
        let (tx, rx) = mpsc::channel::<Result<ActResponse, Status>>(4);
        let svc = self.svc.clone();
        let gate = self.gate.clone();
        tokio::spawn(async move {
            let mut guard = EpisodeGuard { svc: svc.clone(), client: client.clone(), id: None };
            while let Some(msg) = inbound.next().await {
                let msg = match msg {
                    Ok(m) => m,
                    Err(st) => {
                        // a frame that does not decode (or the client gone): end with its status
                        let _ = tx.send(Err(st)).await;
                        break;
                    }
                };
                let reply = match msg.kind {
                    Some(episode_message::Kind::Start(start)) if guard.id.is_none() => {
                        match svc.create_episode(Some(start.model.as_str()).filter(|m| !m.is_empty()), client.clone()) {
                            Ok(id) => {
                                svc.pin_episode(&id);
                                guard.id = Some(id);
                                continue;
                            }
                            Err(e) => Err(status(e)),
                        }
                    }
                    Some(episode_message::Kind::Start(_)) => Err(Status::invalid_argument("the episode already started")),
                    Some(episode_message::Kind::Observation(obs)) => {
                        if guard.id.is_none() {
                            match svc.create_episode(None, client.clone()) {
                                Ok(id) => {
                                    svc.pin_episode(&id);
                                    guard.id = Some(id)
                                }
                                Err(e) => {
                                    let _ = tx.send(Err(status(e))).await;
                                    break;
                                }
                            }
                        }
                        let t0 = std::time::Instant::now();
                        let r = decide(&svc, &gate, &client, None, guard.id.clone(), obs).await;
                        record(&svc, &client, "grpc RunEpisode", t0, &r);
                        r
                    }
                    None => Err(Status::invalid_argument("empty message")),
                };
                let failed = reply.is_err();
                if tx.send(reply).await.is_err() || failed {
                    break; // receiver gone, or an error ends the stream
                }
            }
        });
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }
}

/// With an API key, every call needs `authorization: Bearer <key>` metadata; the tenant it
/// names goes with the call.
#[derive(Clone)]
pub struct ApiKeyCheck(Gate);

impl ApiKeyCheck {
    pub fn new(gate: Gate) -> ApiKeyCheck {
        ApiKeyCheck(gate)
    }
}

impl tonic::service::Interceptor for ApiKeyCheck {
    fn call(&mut self, mut req: Request<()>) -> Result<Request<()>, Status> {
        let header = req.metadata().get("authorization").and_then(|v| v.to_str().ok());
        let tenant =
            self.0.authorize(header).ok_or_else(|| Status::unauthenticated("missing or wrong API key (authorization: Bearer <key>)"))?;
        req.extensions_mut().insert(tenant);
        Ok(req)
    }
}

pub fn service(svc: Arc<Service>, gate: Gate) -> tonic::service::interceptor::InterceptedService<AgentServiceServer<Grpc>, ApiKeyCheck> {
    let max = gate.limits.body_limit;
    let check = ApiKeyCheck(gate.clone());
    tonic::service::interceptor::InterceptedService::new(AgentServiceServer::new(Grpc { svc, gate }).max_decoding_message_size(max), check)
}
