//! One client must not stall, lock out or keep alive the service for others: slow bodies,
//! partial request heads and idle streams at shutdown, the API key, gRPC health, and a stream
//! that outlives the episode TTL. A real server on loopback, raw sockets where a polite client
//! would not do it.

mod common;

use std::time::{Duration, Instant};

use common::*;
use gridagent_e2e::*;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, ActRequest, EpisodeMessage};
use serde_json::{json, Value};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

fn obs_json() -> Value {
    let spec = grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap();
    observations("rte_case5_example", 0, 0)[0].to_grid2op_json(&spec.network, spec.obs_schema)
}

/// Open `n` connections that send a request head announcing a body and then only part of it.
async fn slow_bodies(addr: std::net::SocketAddr, n: usize) -> Vec<TcpStream> {
    let mut out = Vec::new();
    for _ in 0..n {
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.write_all(b"POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100000\r\n\r\n{\"observation\": ")
            .await
            .unwrap();
        out.push(s);
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_bodies_hold_no_decision_permit_and_time_out() {
    let srv = start(Options { concurrency: 2, body_timeout: Duration::from_millis(800), ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let _held = slow_bodies(srv.http_addr, 70).await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let c = reqwest::Client::new();
    let t = Instant::now();
    assert_eq!(c.get(format!("{base}/healthz")).send().await.unwrap().status(), 200);
    let health = t.elapsed();
    // a decision goes through too: the slow bodies wait for their bytes, not for a permit
    let t = Instant::now();
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs_json() })).send().await.unwrap();
    assert_eq!(r.status(), 200);
    let decision = t.elapsed();
    eprintln!("with 70 slow bodies: /healthz in {health:?}, a decision in {decision:?}");
    assert!(health < Duration::from_secs(2) && decision < Duration::from_secs(2), "{health:?} {decision:?}");
    // and the slow ones are answered 408 once their deadline passes
    let mut s = slow_bodies(srv.http_addr, 1).await.pop().unwrap();
    let mut answer = vec![0u8; 256];
    let n =
        tokio::time::timeout(Duration::from_secs(5), tokio::io::AsyncReadExt::read(&mut s, &mut answer)).await.expect("an answer").unwrap();
    let text = String::from_utf8_lossy(&answer[..n]);
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_is_bounded_by_the_drain_deadline() {
    let srv = start(Options { drain_timeout: Duration::from_millis(700), ..Options::default() }).await;
    // a partial request head, then silence
    let mut partial = TcpStream::connect(srv.http_addr).await.unwrap();
    partial.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await.unwrap();
    // an idle gRPC stream
    let mut client = AgentServiceClient::connect(format!("http://{}", srv.grpc_addr)).await.unwrap();
    let (tx, rx) = mpsc::channel::<EpisodeMessage>(1);
    let _stream = client.run_episode(ReceiverStream::new(rx)).await.unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    let t = Instant::now();
    tokio::time::timeout(Duration::from_secs(10), srv.shutdown()).await.expect("shutdown within 10 s").unwrap();
    eprintln!("shutdown with a partial request head and an idle stream open: {:?}", t.elapsed());
    assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
    drop(tx);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_key_guards_http_and_grpc_but_not_the_probes() {
    let srv = start(Options { api_key: Some("k3y-for-tests".into()), ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let body = json!({ "observation": obs_json() });
    assert_eq!(c.get(format!("{base}/healthz")).send().await.unwrap().status(), 200);
    assert_eq!(c.get(format!("{base}/readyz")).send().await.unwrap().status(), 200);
    for auth in [None, Some("Bearer wrong"), Some("k3y-for-tests")] {
        let mut req = c.post(format!("{base}/act")).json(&body);
        if let Some(a) = auth {
            req = req.header("authorization", a);
        }
        let r = req.send().await.unwrap();
        assert_eq!(r.status(), 401, "{auth:?}");
        assert_eq!(r.headers()["www-authenticate"], "Bearer");
        assert_eq!(r.json::<Value>().await.unwrap()["kind"], "unauthorized");
    }
    assert_eq!(c.get(format!("{base}/v1/models")).send().await.unwrap().status(), 401);
    let r = c.post(format!("{base}/act")).bearer_auth("k3y-for-tests").json(&body).send().await.unwrap();
    assert_eq!(r.status(), 200);
    // refused calls are counted too
    let m = c.get(format!("{base}/metrics")).bearer_auth("k3y-for-tests").send().await.unwrap().text().await.unwrap();
    assert!(m.contains("status=\"401\""), "{m}");

    let mut client = AgentServiceClient::connect(format!("http://{}", srv.grpc_addr)).await.unwrap();
    let obs = observations("rte_case5_example", 0, 0);
    let req = || ActRequest { observation: Some(proto::observation_to_proto(&obs[0])), ..Default::default() };
    assert_eq!(client.act(req()).await.unwrap_err().code(), tonic::Code::Unauthenticated);
    let mut with_key = tonic::Request::new(req());
    with_key.metadata_mut().insert("authorization", "Bearer k3y-for-tests".parse().unwrap());
    assert!(client.act(with_key).await.is_ok());
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_health_says_serving() {
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::{health_client::HealthClient, HealthCheckRequest};
    let srv = start(Options::default()).await;
    let channel = channel(srv.grpc_addr).await.unwrap();
    let mut health = HealthClient::new(channel);
    for service in ["", "gridagent.v1.AgentService"] {
        let r = health.check(HealthCheckRequest { service: service.into() }).await.unwrap().into_inner();
        assert_eq!(r.status(), ServingStatus::Serving, "`{service}`");
    }
    srv.shutdown().await.unwrap();
}

/// An open stream keeps its episode past the TTL (it used to be reaped: NOT_FOUND after a pause).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_open_stream_keeps_its_episode_past_the_ttl() {
    let srv = start(Options { ttl: Duration::from_millis(300), ..Options::default() }).await;
    let mut client = AgentServiceClient::connect(format!("http://{}", srv.grpc_addr)).await.unwrap();
    let obs = observations("rte_case5_example", 0, 3);
    let (tx, rx) = mpsc::channel::<EpisodeMessage>(4);
    let mut answers = client.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
    for o in &obs {
        tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(o))) }).await.unwrap();
        let r = answers.next().await.expect("an answer");
        assert!(r.is_ok(), "{:?}", r.err());
        tokio::time::sleep(Duration::from_millis(1000)).await;
    }
    assert_eq!(srv.service.active_episodes(), 1);
    drop(tx);
    srv.shutdown().await.unwrap();
}

/// One client cannot hold every episode: beyond its quota it gets 429 (the others still get theirs).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_gets_its_quota_of_episodes() {
    let srv = start(Options { client_quota: Some(2), max_episodes: 8, ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let mut ids = Vec::new();
    for _ in 0..2 {
        let r = c.post(format!("{base}/episodes")).send().await.unwrap();
        assert_eq!(r.status(), 201);
        ids.push(r.json::<Value>().await.unwrap()["episode_id"].as_str().unwrap().to_string());
    }
    let r = c.post(format!("{base}/episodes")).send().await.unwrap();
    assert_eq!(r.status(), 429);
    let e: Value = r.json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("127.0.0.1 holds 2 episodes"), "{e}");
    // over gRPC too: a stream is an episode of the same client
    let mut client = AgentServiceClient::connect(format!("http://{}", srv.grpc_addr)).await.unwrap();
    let (tx, rx) = mpsc::channel::<EpisodeMessage>(1);
    let mut answers = client.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
    let obs = observations("rte_case5_example", 0, 0);
    tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(&obs[0]))) }).await.unwrap();
    assert_eq!(answers.next().await.unwrap().unwrap_err().code(), tonic::Code::ResourceExhausted);
    // a finished episode frees its place
    assert_eq!(c.delete(format!("{base}/episodes/{}", ids[0])).send().await.unwrap().status(), 204);
    assert_eq!(c.post(format!("{base}/episodes")).send().await.unwrap().status(), 201);
    srv.shutdown().await.unwrap();
}

/// Read until the peer closes (EOF or reset); returns what arrived, or None past `limit`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn partial_and_silent_request_heads_are_closed_at_the_header_deadline() {
    let srv = start(Options { header_timeout: Duration::from_millis(500), ..Options::default() }).await;
    let mut held = Vec::new();
    for i in 0..200 {
        let mut s = TcpStream::connect(srv.http_addr).await.unwrap();
        if i % 2 == 0 {
            s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await.unwrap();
        }
        held.push(s);
    }
    let t = Instant::now();
    for s in &mut held {
        until_closed(s, Duration::from_secs(5)).await.expect("closed by the server at the header deadline");
    }
    let closed = t.elapsed();
    eprintln!("200 slow or silent request heads closed {closed:?} after they were opened (deadline 500 ms)");
    assert!(closed < Duration::from_secs(3), "{closed:?}");
    // a complete request on a fresh connection is served
    assert_eq!(reqwest::get(format!("http://{}/healthz", srv.http_addr)).await.unwrap().status(), 200);
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_beyond_the_cap_are_closed_and_freed_permits_serve_again() {
    let srv = start(Options { max_connections: 4, header_timeout: Duration::from_secs(30), ..Options::default() }).await;
    // four keep-alive connections, each served once and left open
    let mut held = Vec::new();
    for _ in 0..4 {
        let mut s = TcpStream::connect(srv.http_addr).await.unwrap();
        s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").await.unwrap();
        let mut buf = [0u8; 512];
        let n = tokio::io::AsyncReadExt::read(&mut s, &mut buf).await.unwrap();
        assert!(String::from_utf8_lossy(&buf[..n]).starts_with("HTTP/1.1 200"));
        held.push(s);
    }
    let mut fifth = TcpStream::connect(srv.http_addr).await.unwrap();
    let _ = fifth.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").await;
    let answer = until_closed(&mut fifth, Duration::from_secs(3)).await.expect("the fifth connection is closed");
    assert!(answer.is_empty(), "{}", String::from_utf8_lossy(&answer));
    drop(held.pop());
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(reqwest::get(format!("http://{}/healthz", srv.http_addr)).await.unwrap().status(), 200);

    // gRPC's cap closes idle connections first: tests/server_grpc_edge.rs
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tls_serves_http_and_grpc_and_refuses_plain_text() {
    let srv = start(Options { tls: true, ..Options::default() }).await;
    let pem = std::fs::read(root().join("tests/fixtures/tls/ca.pem")).unwrap();
    let https = reqwest::Client::builder().add_root_certificate(reqwest::Certificate::from_pem(&pem).unwrap()).build().unwrap();
    let base = format!("https://localhost:{}", srv.http_addr.port());
    assert_eq!(https.get(format!("{base}/healthz")).send().await.unwrap().status(), 200);
    let r = https.post(format!("{base}/act")).json(&json!({ "observation": obs_json() })).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.json::<Value>().await.unwrap()["action"].is_object());
    // plain HTTP on the TLS port gets no answer
    let plain = reqwest::Client::builder().timeout(Duration::from_secs(3)).build().unwrap();
    assert!(plain.get(format!("http://{}/healthz", srv.http_addr)).send().await.is_err());
    // an untrusting client fails the handshake
    assert!(reqwest::Client::new().get(format!("{base}/healthz")).send().await.is_err());

    let channel = tls_channel(srv.grpc_addr.port()).await;
    let mut client = AgentServiceClient::new(channel);
    let obs: grid::Observation = observations("rte_case5_example", 0, 0).remove(0);
    let answer =
        client.act(ActRequest { observation: Some(proto::observation_to_proto(&obs)), ..Default::default() }).await.unwrap().into_inner();
    assert!(answer.action.is_some());
    let plain = AgentServiceClient::connect(format!("http://{}", srv.grpc_addr)).await;
    let refused = match plain {
        Err(_) => true,
        Ok(mut c) => c.act(ActRequest { observation: Some(proto::observation_to_proto(&obs)), ..Default::default() }).await.is_err(),
    };
    assert!(refused, "plain-text gRPC on the TLS port is refused");
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_reflection_lists_the_services() {
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::{
        server_reflection_request::MessageRequest, server_reflection_response::MessageResponse, ServerReflectionRequest,
    };
    let srv = start(Options::default()).await;
    let channel = channel(srv.grpc_addr).await.unwrap();
    let mut c = ServerReflectionClient::new(channel);
    let req = ServerReflectionRequest { host: String::new(), message_request: Some(MessageRequest::ListServices(String::new())) };
    let mut answers = c.server_reflection_info(tokio_stream::iter([req])).await.unwrap().into_inner();
    let Some(MessageResponse::ListServicesResponse(list)) = answers.next().await.unwrap().unwrap().message_response else {
        panic!("no service list")
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    for want in ["gridagent.v1.AgentService", "grpc.health.v1.Health", "grpc.reflection.v1.ServerReflection"] {
        assert!(names.iter().any(|n| n == want), "{want} missing from {names:?}");
    }
    // and the descriptor of the service (what grpcurl describes)
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::FileContainingSymbol("gridagent.v1.AgentService".into())),
    };
    let mut answers = c.server_reflection_info(tokio_stream::iter([req])).await.unwrap().into_inner();
    let Some(MessageResponse::FileDescriptorResponse(fd)) = answers.next().await.unwrap().unwrap().message_response else {
        panic!("no descriptor")
    };
    assert!(!fd.file_descriptor_proto.is_empty());
    srv.shutdown().await.unwrap();
}
