//! The gRPC port under the HTTP port's rules: silent sockets, half prefaces and half TLS
//! handshakes closed at the header deadline; the cap closing idle connections first; the idle
//! timeout and the HTTP/2 keep-alive; MAX_CONCURRENT_STREAMS advertised; unfinished messages
//! bounded per connection and in total, and given a deadline; reflection behind the key. A real
//! server on loopback; raw sockets and a raw HTTP/2 client where a polite client would not do it.
//! Every check also shows a normal client served meanwhile.

mod common;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use bytes::Bytes;
use common::*;
use gridagent_e2e::*;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, ActRequest, EpisodeMessage};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;

/// A health check on a fresh connection, within 3 s.
async fn served(addr: SocketAddr) -> bool {
    let check = async {
        let ch = channel(addr).await.ok()?;
        HealthClient::new(ch).check(HealthCheckRequest { service: String::new() }).await.ok()
    };
    tokio::time::timeout(Duration::from_secs(3), check).await.ok().flatten().is_some()
}

fn act_request() -> ActRequest {
    let obs = observations("rte_case5_example", 0, 0).remove(0);
    ActRequest { observation: Some(proto::observation_to_proto(&obs)), ..Default::default() }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn silent_sockets_and_half_prefaces_are_closed_at_the_header_deadline_and_lock_no_one_out() {
    let srv = start(Options { header_timeout: Duration::from_millis(600), max_connections: 20, ..Options::default() }).await;
    let mut held = Vec::new();
    for i in 0..120 {
        let mut s = TcpStream::connect(srv.grpc_addr).await.unwrap();
        if i % 3 == 0 {
            s.write_all(&b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"[..10]).await.unwrap();
        }
        held.push(s);
    }
    // 120 silent or half-open sockets against a cap of 20: a real client still gets in
    assert!(served(srv.grpc_addr).await, "a health check while the silent sockets are open");
    let t = Instant::now();
    for s in &mut held {
        assert!(until_closed(s, Duration::from_secs(5)).await.is_some(), "a silent socket is closed");
    }
    eprintln!("120 silent / half-preface gRPC sockets all closed {:?} after opening (deadline 600 ms)", t.elapsed());
    assert!(t.elapsed() < Duration::from_secs(4));
    assert_eq!(srv.grpc_connections.open_count(), 0, "nothing left open");
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_half_tls_handshake_is_closed_at_the_header_deadline() {
    let srv = start(Options { tls: true, header_timeout: Duration::from_millis(600), max_connections: 8, ..Options::default() }).await;
    let mut held = Vec::new();
    for i in 0..20 {
        let mut s = TcpStream::connect(srv.grpc_addr).await.unwrap();
        if i % 2 == 0 {
            s.write_all(&[0x16, 0x03, 0x01]).await.unwrap(); // three bytes of a ClientHello
        }
        held.push(s);
    }
    let ch = tls_channel(srv.grpc_addr.port()).await;
    let answer = AgentServiceClient::new(ch).act(act_request()).await.unwrap().into_inner();
    assert!(answer.action.is_some(), "a TLS client is served while half handshakes are open");
    for s in &mut held {
        assert!(until_closed(s, Duration::from_secs(4)).await.is_some(), "a half handshake is closed");
    }
    srv.shutdown().await.unwrap();
}

/// A RunEpisode stream kept open (a call in progress), and the sender that keeps it so.
async fn open_stream(addr: SocketAddr) -> (mpsc::Sender<EpisodeMessage>, tonic::Streaming<proto::v1::ActResponse>) {
    let mut c = AgentServiceClient::new(channel(addr).await.unwrap());
    let (tx, rx) = mpsc::channel::<EpisodeMessage>(4);
    let replies = c.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
    (tx, replies)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_cap_closes_idle_connections_first_and_refuses_only_when_all_are_busy() {
    let srv = start(Options { max_connections: 3, header_timeout: Duration::from_secs(30), ..Options::default() }).await;
    let addr = srv.grpc_addr;
    // three idle connections (one check each, then nothing): a fourth client gets in
    let mut idle = Vec::new();
    for _ in 0..3 {
        let mut c = HealthClient::new(channel(addr).await.unwrap());
        c.check(HealthCheckRequest { service: String::new() }).await.unwrap();
        idle.push(c);
    }
    assert!(served(addr).await, "an idle connection made room");
    // three busy connections (a stream open on each): the fourth is refused
    let mut busy = Vec::new();
    for _ in 0..3 {
        busy.push(open_stream(addr).await);
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert!(!served(addr).await, "every connection busy: refused");
    // the busy streams were not touched: each still answers
    let obs = observations("rte_case5_example", 0, 0).remove(0);
    for (tx, replies) in &mut busy {
        tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(&obs))) }).await.unwrap();
        assert!(replies.next().await.unwrap().unwrap().action.is_some());
    }
    // one stream ends: its connection is idle, and a newcomer gets in
    let (tx, replies) = busy.pop().unwrap();
    drop(tx);
    drop(replies);
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert!(served(addr).await);
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_time_out_and_streams_do_not() {
    let srv = start(Options { idle_timeout: Duration::from_secs(1), ..Options::default() }).await;
    let (tx, mut replies) = open_stream(srv.grpc_addr).await;
    let mut idle = HealthClient::new(channel(srv.grpc_addr).await.unwrap());
    idle.check(HealthCheckRequest { service: String::new() }).await.unwrap();
    assert_eq!(srv.grpc_connections.open_count(), 2);
    tokio::time::sleep(Duration::from_secs(3)).await;
    assert_eq!(srv.grpc_connections.open_count(), 1, "the idle connection is closed, the one with a stream stays");
    let obs = observations("rte_case5_example", 0, 0).remove(0);
    tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(&obs))) }).await.unwrap();
    assert!(replies.next().await.unwrap().unwrap().action.is_some(), "the stream still answers after 3 s");
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_peer_that_does_not_answer_pings_is_closed() {
    let srv = start(Options { keepalive: Duration::from_millis(300), idle_timeout: Duration::from_secs(60), ..Options::default() }).await;
    let mut s = TcpStream::connect(srv.grpc_addr).await.unwrap();
    // the preface and an empty SETTINGS frame, then silence: the server's pings go unanswered
    s.write_all(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n").await.unwrap();
    s.write_all(&[0, 0, 0, 4, 0, 0, 0, 0, 0]).await.unwrap();
    let t = Instant::now();
    assert!(until_closed(&mut s, Duration::from_secs(5)).await.is_some(), "closed after an unanswered keep-alive ping");
    eprintln!("a peer that ignores pings closed after {:?} (keep-alive 300 ms, its timeout 300 ms)", t.elapsed());
    srv.shutdown().await.unwrap();
}

/// The grpc-status of a raw call's response, `None` when the transport failed.
async fn grpc_status(resp: h2::client::ResponseFuture) -> Option<tonic::Code> {
    grpc_end(resp).await.ok().map(|e| e.status)
}

/// Open a call and send `sent` bytes of a message announced as `announced` bytes long.
fn unfinished(
    client: &mut h2::client::SendRequest<Bytes>,
    announced: u32,
    sent: usize,
) -> (h2::client::ResponseFuture, h2::SendStream<Bytes>) {
    let (resp, mut stream) = client.send_request(grpc_call("/gridagent.v1.AgentService/Act"), false).unwrap();
    let mut data = vec![0u8];
    data.extend_from_slice(&announced.to_be_bytes());
    data.resize(5 + sent, 0x0a);
    stream.send_data(Bytes::from(data), false).unwrap();
    (resp, stream)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn max_concurrent_streams_is_advertised() {
    let srv = start(Options { max_streams: 7, ..Options::default() }).await;
    let client = h2_client(srv.grpc_addr).await;
    let mut waited = 0;
    while client.current_max_send_streams() != 7 && waited < 50 {
        tokio::time::sleep(Duration::from_millis(20)).await;
        waited += 1;
    }
    assert_eq!(client.current_max_send_streams(), 7, "the server's SETTINGS_MAX_CONCURRENT_STREAMS");
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unfinished_messages_are_bounded_per_connection_and_in_total_and_time_out() {
    const MB: usize = 1 << 20;
    let srv = start(Options {
        unfinished_per_connection: MB,
        unfinished_total: 3 * MB / 2,
        body_timeout: Duration::from_millis(1500),
        ..Options::default()
    })
    .await;
    let conns = srv.grpc_connections.clone();
    // connection A: 700 KB of a 3.9 MB message is held; 400 KB more on a second stream is over A's bound
    let mut a = h2_client(srv.grpc_addr).await;
    let (first, _keep1) = unfinished(&mut a, 3_900_000, 700 * 1024);
    let mut waited = 0;
    while conns.unfinished_bytes() < 700 * 1024 && waited < 100 {
        tokio::time::sleep(Duration::from_millis(20)).await;
        waited += 1;
    }
    assert!(conns.unfinished_bytes() >= 700 * 1024, "the first message's bytes are held: {}", conns.unfinished_bytes());
    let (second, _keep2) = unfinished(&mut a, 3_900_000, 400 * 1024);
    assert_eq!(grpc_status(second).await, Some(tonic::Code::ResourceExhausted), "over the connection's bound");
    // connection B: within its own bound, but over the total one
    let mut b = h2_client(srv.grpc_addr).await;
    let (third, _keep3) = unfinished(&mut b, 3_900_000, 900 * 1024);
    assert_eq!(grpc_status(third).await, Some(tonic::Code::ResourceExhausted), "over the server's total");
    assert!(conns.unfinished_bytes() <= 3 * MB / 2, "never above the total: {}", conns.unfinished_bytes());
    // meanwhile a normal client is served
    let answer = AgentServiceClient::new(channel(srv.grpc_addr).await.unwrap()).act(act_request()).await.unwrap().into_inner();
    assert!(answer.action.is_some());
    // the first message never completes: DEADLINE_EXCEEDED at the body deadline, and its bytes are given back
    let t = Instant::now();
    assert_eq!(grpc_status(first).await, Some(tonic::Code::DeadlineExceeded));
    eprintln!("an unfinished message ended {:?} after the test's last check (body deadline 1.5 s)", t.elapsed());
    let mut waited = 0;
    while conns.unfinished_bytes() > 0 && waited < 100 {
        tokio::time::sleep(Duration::from_millis(20)).await;
        waited += 1;
    }
    assert_eq!(conns.unfinished_bytes(), 0, "every reservation given back");
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn many_streams_of_unfinished_messages_hold_no_more_than_the_bounds() {
    const MB: usize = 1 << 20;
    let srv = start(Options { unfinished_per_connection: 2 * MB, unfinished_total: 4 * MB, ..Options::default() }).await;
    let conns = srv.grpc_connections.clone();
    let mut keep = Vec::new();
    let mut statuses = Vec::new();
    for _ in 0..6 {
        let mut c = h2_client(srv.grpc_addr).await;
        for _ in 0..10 {
            let (resp, stream) = unfinished(&mut c, 3_900_000, 300 * 1024);
            keep.push(stream);
            statuses.push(resp);
        }
        assert!(conns.unfinished_bytes() <= 4 * MB, "{}", conns.unfinished_bytes());
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(conns.unfinished_bytes() <= 4 * MB, "60 streams of 300 KB: {} bytes held", conns.unfinished_bytes());
    let mut exhausted = 0;
    for r in statuses {
        if let Ok(Some(code)) = tokio::time::timeout(Duration::from_millis(200), grpc_status(r)).await {
            assert_eq!(code, tonic::Code::ResourceExhausted);
            exhausted += 1;
        }
    }
    eprintln!("60 streams of 300 KB unfinished: {exhausted} refused RESOURCE_EXHAUSTED, {} bytes held", conns.unfinished_bytes());
    assert!(exhausted >= 60 - 4 * MB / (300 * 1024), "{exhausted}");
    assert!(served(srv.grpc_addr).await, "a normal client is served meanwhile");
    drop(keep);
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reflection_needs_the_key_and_health_does_not() {
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::{server_reflection_request::MessageRequest, ServerReflectionRequest};
    let srv = start(Options { api_key: Some("k3y".into()), ..Options::default() }).await;
    let list = || ServerReflectionRequest { host: String::new(), message_request: Some(MessageRequest::ListServices(String::new())) };
    let mut c = ServerReflectionClient::new(channel(srv.grpc_addr).await.unwrap());
    let err = c.server_reflection_info(tokio_stream::iter([list()])).await.expect_err("refused without the key");
    assert_eq!(err.code(), tonic::Code::Unauthenticated);
    let mut req = tonic::Request::new(tokio_stream::iter([list()]));
    req.metadata_mut().insert("authorization", "Bearer wrong".parse().unwrap());
    assert_eq!(c.server_reflection_info(req).await.expect_err("refused with a wrong key").code(), tonic::Code::Unauthenticated);
    let mut req = tonic::Request::new(tokio_stream::iter([list()]));
    req.metadata_mut().insert("authorization", "Bearer k3y".parse().unwrap());
    let mut answers = c.server_reflection_info(req).await.unwrap().into_inner();
    assert!(answers.next().await.unwrap().is_ok());
    assert!(served(srv.grpc_addr).await, "health needs no key");
    srv.shutdown().await.unwrap();
}
