//! Clients as tenants (`--api-keys`): an episode belongs to the client that created it, on
//! both transports; quotas and metrics count by name; without named keys the quota counts by
//! address, a trusted proxy's `X-Forwarded-For` included. A real server on loopback.

use gridagent_e2e::*;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, EpisodeMessage};
use serde_json::{json, Value};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

const ALICE: &str = "alice-key-0123456789";
const BOB: &str = "bob-key-9876543210ab";

fn obs_json() -> Value {
    let spec = grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap();
    observations("rte_case5_example", 0, 0)[0].to_grid2op_json(&spec.network, spec.obs_schema)
}

fn tenants(client_quota: usize) -> Options {
    Options { api_keys: vec![("alice", ALICE), ("bob", BOB)], client_quota: Some(client_quota), ..Options::default() }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_episode_is_its_creators_and_quotas_and_metrics_count_by_name() {
    let srv = start(tenants(2)).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let create = |key: &'static str| c.post(format!("{base}/episodes")).bearer_auth(key).send();
    let mine = create(ALICE).await.unwrap().json::<Value>().await.unwrap()["episode_id"].as_str().unwrap().to_string();
    let act = |key: &'static str, id: String| {
        c.post(format!("{base}/act")).bearer_auth(key).json(&json!({ "observation": obs_json(), "episode_id": id })).send()
    };
    assert_eq!(act(ALICE, mine.clone()).await.unwrap().status(), 200);
    // another client neither reaches nor deletes it: for bob it does not exist
    let r = act(BOB, mine.clone()).await.unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(r.json::<Value>().await.unwrap()["kind"], "unknown_episode");
    assert_eq!(c.delete(format!("{base}/episodes/{mine}")).bearer_auth(BOB).send().await.unwrap().status(), 404);
    assert_eq!(act(ALICE, mine.clone()).await.unwrap().status(), 200, "still alice's");
    // the quota is alice's: her third episode is refused, bob (same address) still gets his
    assert_eq!(create(ALICE).await.unwrap().status(), 201);
    let r = create(ALICE).await.unwrap();
    assert_eq!(r.status(), 429);
    assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("`alice`"));
    assert_eq!(create(BOB).await.unwrap().status(), 201);
    // metrics by name
    let m = c.get(format!("{base}/metrics")).bearer_auth(BOB).send().await.unwrap().text().await.unwrap();
    for needle in [
        "gridagent_client_episodes{client=\"alice\"} 2",
        "gridagent_client_episodes{client=\"bob\"} 1",
        "gridagent_client_requests_total{client=\"alice\",status=\"429\"} 1",
        "gridagent_client_requests_total{client=\"bob\",status=\"404\"} 2",
    ] {
        assert!(m.contains(needle), "{needle} missing from\n{m}");
    }
    assert_eq!(c.delete(format!("{base}/episodes/{mine}")).bearer_auth(ALICE).send().await.unwrap().status(), 204);
    assert_eq!(c.post(format!("{base}/episodes")).bearer_auth("not-a-key-at-all!!").send().await.unwrap().status(), 401);
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_client_cannot_end_a_live_stream() {
    let srv = start(tenants(8)).await;
    let ch = tonic::transport::Channel::from_shared(format!("http://{}", srv.grpc_addr)).unwrap().connect().await.unwrap();
    let mut grpc = AgentServiceClient::with_interceptor(ch, |mut req: tonic::Request<()>| {
        req.metadata_mut().insert("authorization", format!("Bearer {ALICE}").parse().unwrap());
        Ok(req)
    });
    let (tx, rx) = mpsc::channel::<EpisodeMessage>(4);
    let mut replies = grpc.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
    let obs = observations("rte_case5_example", 0, 1);
    let send = |o: &grid::Observation| EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(o))) };
    tx.send(send(&obs[0])).await.unwrap();
    let id = replies.next().await.unwrap().unwrap().episode_id;
    assert!(!id.is_empty());
    let c = reqwest::Client::new();
    let base = format!("http://{}", srv.http_addr);
    assert_eq!(
        c.delete(format!("{base}/episodes/{id}")).bearer_auth(BOB).send().await.unwrap().status(),
        404,
        "bob cannot end alice's stream"
    );
    let r =
        c.post(format!("{base}/act")).bearer_auth(BOB).json(&json!({ "observation": obs_json(), "episode_id": id })).send().await.unwrap();
    assert_eq!(r.status(), 404);
    tx.send(send(&obs[1])).await.unwrap();
    assert!(replies.next().await.unwrap().unwrap().action.is_some(), "the stream goes on");
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_named_keys_the_quota_counts_by_address_and_a_trusted_proxy_names_it() {
    let c = reqwest::Client::new();
    for trusted in [false, true] {
        let srv = start(Options { client_quota: Some(1), trust_forwarded_for: trusted, ..Options::default() }).await;
        let base = format!("http://{}", srv.http_addr);
        let create = |hop: &'static str| c.post(format!("{base}/episodes")).header("x-forwarded-for", format!("203.0.113.7, {hop}")).send();
        assert_eq!(create("198.51.100.1").await.unwrap().status(), 201);
        let second = create("198.51.100.2").await.unwrap().status();
        let again = create("198.51.100.1").await.unwrap().status();
        if trusted {
            assert_eq!((second.as_u16(), again.as_u16()), (201, 429), "behind a trusted proxy each forwarded address has its quota");
        } else {
            assert_eq!((second.as_u16(), again.as_u16()), (429, 429), "the header is ignored unless trusted: one address, one quota");
        }
        srv.shutdown().await.unwrap();
    }
}
