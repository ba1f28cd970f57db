//! `grid-agent`: the agent crate behind an HTTP (axum) and a gRPC (tonic) front end.
//! Both share one [`service::Service`]: the loaded models and the episode registry.

pub mod grpc;
pub mod http;
pub mod limits;
pub mod metrics;
pub mod openapi;
pub mod service;

use std::future::IntoFuture;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::sync::watch;

pub use limits::{Gate, HttpLimits};
pub use service::{ModelEntry, Service, ServiceError};

/// Where and how to serve.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    pub http: SocketAddr,
    pub grpc: SocketAddr,
    /// Both transports' limits (the body limit is also the largest gRPC message).
    pub limits: HttpLimits,
    /// After the stop signal, open requests and streams get this long; then their
    /// connections are closed.
    pub drain_timeout: Duration,
    /// Required on every call but the probes when set (see [`limits::Gate::authorized`]).
    pub api_key: Option<String>,
}

impl ServeConfig {
    /// Any free loopback ports, default limits, no key.
    pub fn loopback() -> ServeConfig {
        let any: SocketAddr = "127.0.0.1:0".parse().expect("address");
        ServeConfig { http: any, grpc: any, limits: HttpLimits::default(), drain_timeout: Duration::from_secs(10), api_key: None }
    }
}

/// A server started by [`start`].
pub struct RunningServer {
    pub http_addr: SocketAddr,
    pub grpc_addr: SocketAddr,
    pub service: Arc<Service>,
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

    let wait_stop = |mut rx: watch::Receiver<bool>| async move {
        while !*rx.borrow() {
            if rx.changed().await.is_err() {
                break;
            }
        }
    };

    // the stop signal, then the drain deadline: what is still open after it is dropped
    let drain = cfg.drain_timeout;
    let drained = move |rx: watch::Receiver<bool>, what: &'static str| async move {
        wait_stop(rx).await;
        tokio::time::sleep(drain).await;
        tracing::warn!("{what}: drain deadline of {drain:?} passed, closing the connections still open");
    };

    let gate = Gate::new(cfg.limits, cfg.api_key.clone());
    let app = http::router(service.clone(), gate.clone());
    let (rx, rx2) = (stop.subscribe(), stop.subscribe());
    let http_task = tokio::spawn(async move {
        tokio::select! {
            r = axum::serve(http_listener, app.into_make_service_with_connect_info::<SocketAddr>()).with_graceful_shutdown(wait_stop(rx)).into_future() => r?,
            _ = drained(rx2, "HTTP") => {}
        }
        Ok(())
    });

    let grpc_svc = grpc::service(service.clone(), gate.clone());
    let (health, health_svc) = tonic_health::server::health_reporter();
    health.set_serving::<proto::v1::agent_service_server::AgentServiceServer<grpc::Grpc>>().await;
    let (rx, rx2) = (stop.subscribe(), stop.subscribe());
    let grpc_task = tokio::spawn(async move {
        // Nagle's algorithm costs ~80 µs per streamed message: off
        let incoming = tonic::transport::server::TcpIncoming::from(grpc_listener).with_nodelay(Some(true));
        let serve = tonic::transport::Server::builder().add_service(health_svc).add_service(grpc_svc).serve_with_incoming_shutdown(incoming, wait_stop(rx));
        tokio::select! {
            r = serve => r?,
            _ = drained(rx2, "gRPC") => {}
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
    Ok(RunningServer { http_addr, grpc_addr, service, stop, tasks: vec![http_task, grpc_task, reaper] })
}
