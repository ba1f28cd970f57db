//! gRPC client helpers shared by the end-to-end test files that talk to the server below tonic
//! (raw HTTP/2 with h2) or over TLS. Each test file compiles this module on its own and uses a
//! part of it.
#![allow(dead_code)]

use std::net::SocketAddr;
use std::time::Duration;

use bytes::Bytes;
use tokio::net::TcpStream;

use gridagent_e2e::root;

/// A plain-text gRPC channel to `addr`, connected within 3 s.
pub async fn channel(addr: SocketAddr) -> Result<tonic::transport::Channel, tonic::transport::Error> {
    tonic::transport::Channel::from_shared(format!("http://{addr}")).unwrap().connect_timeout(Duration::from_secs(3)).connect().await
}

/// A gRPC channel over TLS to `localhost:port`, trusting the test CA (`tests/fixtures/tls`).
pub async fn tls_channel(port: u16) -> tonic::transport::Channel {
    let pem = std::fs::read(root().join("tests/fixtures/tls/ca.pem")).unwrap();
    let tls =
        tonic::transport::ClientTlsConfig::new().ca_certificate(tonic::transport::Certificate::from_pem(&pem)).domain_name("localhost");
    tonic::transport::Channel::from_shared(format!("https://localhost:{port}")).unwrap().tls_config(tls).unwrap().connect().await.unwrap()
}

/// A raw HTTP/2 connection (h2), driven in the background.
pub async fn h2_client(addr: SocketAddr) -> h2::client::SendRequest<Bytes> {
    let tcp = TcpStream::connect(addr).await.unwrap();
    let (send, conn) = h2::client::handshake(tcp).await.unwrap();
    tokio::spawn(async move {
        let _ = conn.await;
    });
    send.ready().await.unwrap()
}

/// The head of a gRPC call to `path` (e.g. `/gridagent.v1.AgentService/Act`).
pub fn grpc_call(path: &str) -> http::Request<()> {
    http::Request::post(format!("http://localhost{path}"))
        .header("content-type", "application/grpc")
        .header("te", "trailers")
        .body(())
        .unwrap()
}

/// How a raw call ended: its grpc-status and grpc-message (trailers-only or trailers).
#[derive(Debug)]
pub struct GrpcEnd {
    pub status: tonic::Code,
    pub message: Option<String>,
}

/// The end of a raw call's response within 10 s, or how the transport failed.
pub async fn grpc_end(resp: h2::client::ResponseFuture) -> Result<GrpcEnd, String> {
    let resp = tokio::time::timeout(Duration::from_secs(10), resp)
        .await
        .map_err(|_| "no answer in 10 s".to_string())?
        .map_err(|e| e.to_string())?;
    let end = |h: &http::HeaderMap| GrpcEnd {
        status: h.get("grpc-status").and_then(|v| v.to_str().ok()?.parse().ok()).map_or(tonic::Code::Unknown, tonic::Code::from_i32),
        message: h.get("grpc-message").and_then(|v| v.to_str().ok()).map(str::to_string),
    };
    if resp.headers().contains_key("grpc-status") {
        return Ok(end(resp.headers()));
    }
    let mut body = resp.into_body();
    while let Some(chunk) = body.data().await {
        chunk.map_err(|e| e.to_string())?;
    }
    let trailers = body.trailers().await.map_err(|e| e.to_string())?.ok_or("no trailers")?;
    Ok(end(&trailers))
}
