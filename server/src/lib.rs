//! `grid-agent`: the agent crate behind an HTTP (axum) and a gRPC (tonic) front end.
//! Both share one [`service::Service`]: the loaded models and the episode registry.

pub mod api;
pub mod grpc;
pub mod grpc_listen;
pub mod http;
pub mod limits;
pub mod listen;
pub mod metrics;
pub mod openapi;
pub mod routes;
pub mod service;
pub mod tenants;
pub mod tls;
pub mod unique_keys;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::sync::watch;

pub use limits::{Gate, HttpLimits};
pub use service::{ModelEntry, PolicyServing, Service, ServiceError};
pub use tls::{TlsFiles, TlsIdentity};

/// Where and how to serve.
#[derive(Debug)]
pub struct ServeConfig {
    pub http: SocketAddr,
    pub grpc: SocketAddr,
    /// Both transports' limits (the body limit is also the largest gRPC message).
    pub limits: HttpLimits,
    /// After the stop signal, open requests and streams get this long; then their
    /// connections are closed.
    pub drain_timeout: Duration,
    /// The API keys: none, one shared, or one per named client (required on every call but
    /// the probes unless open).
    pub keys: tenants::Keys,
    /// Without named keys, count clients by the last hop of `X-Forwarded-For`.
    pub trust_forwarded_for: bool,
    /// Both transports over TLS when set.
    pub tls: Option<TlsIdentity>,
}

impl ServeConfig {
    /// Any free loopback ports, default limits, no key.
    pub fn loopback() -> ServeConfig {
        let any: SocketAddr = "127.0.0.1:0".parse().expect("address");
        ServeConfig {
            http: any,
            grpc: any,
            limits: HttpLimits::default(),
            drain_timeout: Duration::from_secs(10),
            keys: tenants::Keys::Open,
            trust_forwarded_for: false,
            tls: None,
        }
    }
}

/// A server started by [`start`].
pub struct RunningServer {
    pub http_addr: SocketAddr,
    pub grpc_addr: SocketAddr,
    pub service: Arc<Service>,
    /// The gRPC port's open connections and the bytes of their unfinished messages.
    pub grpc_connections: Arc<grpc_listen::Connections>,
    stop: watch::Sender<bool>,
    tasks: Vec<tokio::task::JoinHandle<anyhow::Result<()>>>,
}

impl RunningServer {
    /// Stop accepting; open requests and streams finish first.
    pub async fn shutdown(self) -> anyhow::Result<()> {
        let _ = self.stop.send(true);
        for t in self.tasks {
            t.await??;
        }
        Ok(())
    }

    /// Wait until both front ends have stopped (after `stop_signal` fired).
    pub async fn wait(self) -> anyhow::Result<()> {
        for t in self.tasks {
            t.await??;
        }
        Ok(())
    }

    /// A handle that stops the server when sent `true`.
    pub fn stopper(&self) -> watch::Sender<bool> {
        self.stop.clone()
    }
}

/// Bind both ports (0 = any free one), start serving, and return at once.
pub async fn start(service: Arc<Service>, cfg: ServeConfig) -> anyhow::Result<RunningServer> {
    let http_listener = TcpListener::bind(cfg.http).await.map_err(|e| anyhow::anyhow!("cannot listen on {} (HTTP): {e}", cfg.http))?;
    let grpc_listener = TcpListener::bind(cfg.grpc).await.map_err(|e| anyhow::anyhow!("cannot listen on {} (gRPC): {e}", cfg.grpc))?;
    let http_addr = http_listener.local_addr()?;
    let grpc_addr = grpc_listener.local_addr()?;
    let (stop, _) = watch::channel(false);

    let gate = Gate::new(cfg.limits, cfg.keys, cfg.trust_forwarded_for);
    let app = routes::router(service.clone(), gate.clone());
    let http_tls = cfg.tls.as_ref().map(|t| t.http_config().map(tokio_rustls::TlsAcceptor::from)).transpose()?;
    let http_task = tokio::spawn(listen::serve_http(http_listener, app, cfg.limits, http_tls, stop.subscribe(), cfg.drain_timeout));

    let grpc_svc = grpc::service(service.clone(), gate.clone());
    let (health, health_svc) = tonic_health::server::health_reporter();
    health.set_serving::<proto::v1::agent_service_server::AgentServiceServer<grpc::Grpc>>().await;
    // reflection describes the API: it needs the key, as /openapi.json does (health stays open)
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(proto::v1::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let reflection = tonic::service::interceptor::InterceptedService::new(reflection, grpc::ApiKeyCheck::new(gate.clone()));
    let grpc_tls = cfg.tls.as_ref().map(|t| t.grpc_config().map(tokio_rustls::TlsAcceptor::from)).transpose()?;
    let (rx, rx2) = (stop.subscribe(), stop.subscribe());
    let (drain, limits) = (cfg.drain_timeout, cfg.limits);
    let (incoming, connections) = grpc_listen::incoming(grpc_listener, limits, grpc_tls);
    let mut builder = tonic::transport::Server::builder()
        .max_concurrent_streams(limits.max_streams)
        .http2_keepalive_interval(Some(limits.keepalive))
        .http2_keepalive_timeout(Some(limits.keepalive))
        .layer(grpc_listen::Tracking(connections.clone()));
    let grpc_task = tokio::spawn(async move {
        let serve = builder
            .add_service(health_svc)
            .add_service(reflection)
            .add_service(grpc_svc)
            .serve_with_incoming_shutdown(incoming, listen::stopped(rx));
        // the stop signal, then the drain deadline: the streams still open after it are dropped
        let drained = async move {
            listen::stopped(rx2).await;
            tokio::time::sleep(drain).await;
            tracing::warn!("gRPC: drain deadline of {drain:?} passed, closing the connections still open");
        };
        tokio::select! {
            r = serve => r?,
            _ = drained => {}
        }
        Ok(())
    });

    // idle episodes expire
    let svc = service.clone();
    let mut rx = stop.subscribe();
    let period = (service.episode_ttl / 4).clamp(Duration::from_millis(100), Duration::from_secs(10));
    let reaper = tokio::spawn(async move {
        loop {
            tokio::select! {
                _ = tokio::time::sleep(period) => {
                    let n = svc.expire_idle();
                    if n > 0 {
                        tracing::info!(expired = n, "idle episodes removed");
                    }
                }
                _ = rx.changed() => break,
            }
        }
        Ok(())
    });
    Ok(RunningServer { http_addr, grpc_addr, service, grpc_connections: connections, stop, tasks: vec![http_task, grpc_task, reaper] })
}
