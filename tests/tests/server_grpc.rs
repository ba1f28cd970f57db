//! The gRPC front end with a real tonic client: Act, RunEpisode, errors, and a client that
//! goes away mid-stream.

use std::time::Duration;

use gridagent_e2e::*;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, ActRequest, EpisodeMessage, EpisodeStart};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn act_run_episode_and_errors() {
    let srv = start(Options::default()).await;
    let mut client = AgentServiceClient::connect(format!("http://{}", srv.grpc_addr)).await.unwrap();
    let obs = observations("rte_case5_example", 0, 5);
    // unary
    let r = client
        .act(ActRequest { observation: Some(proto::observation_to_proto(&obs[0])), ..Default::default() })
        .await
        .unwrap()
        .into_inner();
    assert!(r.action.is_some() && r.reason.is_some());
    // invalid: wrong sizes, NaN, topology, unknown model
    let mut bad = proto::observation_to_proto(&obs[0]);
    bad.rho.pop();
    let e = client.act(ActRequest { observation: Some(bad), ..Default::default() }).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(e.message().contains("`rho`"), "{}", e.message());
    let mut bad = proto::observation_to_proto(&obs[0]);
    bad.p_or[1] = f64::NAN;
    let e = client.act(ActRequest { observation: Some(bad), ..Default::default() }).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(e.message().contains("`p_or`"), "{}", e.message());
    let mut bad = proto::observation_to_proto(&obs[0]);
    bad.topo_vect[0] = 7;
    assert_eq!(
        client.act(ActRequest { observation: Some(bad), ..Default::default() }).await.unwrap_err().code(),
        tonic::Code::InvalidArgument
    );
    let e = client
        .act(ActRequest { observation: Some(proto::observation_to_proto(&obs[0])), model: "nope".into(), ..Default::default() })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert_eq!(client.act(ActRequest { observation: None, ..Default::default() }).await.unwrap_err().code(), tonic::Code::InvalidArgument);
    assert_eq!(
        client
            .act(ActRequest { observation: Some(proto::observation_to_proto(&obs[0])), episode_id: "nope".into(), ..Default::default() })
            .await
            .unwrap_err()
            .code(),
        tonic::Code::NotFound
    );

    // a streamed episode
    let (tx, rx) = mpsc::channel(4);
    tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Start(EpisodeStart { model: "rte_case5_example".into() })) }).await.unwrap();
    let mut answers = client.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
    for o in &obs {
        tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(o))) }).await.unwrap();
        let a = answers.next().await.unwrap().unwrap();
        assert!(!a.episode_id.is_empty());
    }
    assert_eq!(srv.service.active_episodes(), 1);
    drop(tx);
    assert!(answers.next().await.is_none(), "the stream ends with the client's");
    wait_for(|| srv.service.active_episodes() == 0).await;
    // a bad observation in a stream is INVALID_ARGUMENT and ends it; the server goes on
    let (tx, rx) = mpsc::channel(4);
    let mut answers = client.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
    let mut bad = proto::observation_to_proto(&obs[0]);
    bad.line_status.clear();
    tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(bad)) }).await.unwrap();
    let e = answers.next().await.unwrap().unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    drop(tx);
    wait_for(|| srv.service.active_episodes() == 0).await;
    assert!(client.act(ActRequest { observation: Some(proto::observation_to_proto(&obs[0])), ..Default::default() }).await.is_ok());
    srv.shutdown().await.unwrap();
}

async fn wait_for(cond: impl Fn() -> bool) {
    for _ in 0..100 {
        if cond() {
            return;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("condition not reached");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_disconnects_mid_stream_does_not_leak_its_episode() {
    let srv = start(Options::default()).await;
    let obs = observations("rte_case5_example", 0, 3);
    let addr = format!("http://{}", srv.grpc_addr);
    // a client process in miniature: its own runtime, which goes away with the stream open
    let first = proto::observation_to_proto(&obs[0]);
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        rt.block_on(async move {
            let mut client = AgentServiceClient::connect(addr).await.unwrap();
            let (tx, rx) = mpsc::channel(4);
            let mut answers = client.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
            tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(first)) }).await.unwrap();
            answers.next().await.unwrap().unwrap();
            // never close the stream: the connection just dies with the runtime
            std::mem::forget(tx);
            std::mem::forget(answers);
            std::mem::forget(client);
        });
        drop(rt);
    })
    .join()
    .unwrap();
    wait_for(|| srv.service.active_episodes() == 0).await;
    srv.shutdown().await.unwrap();
}

/// The typed forecast of an observation reaches the search agent (reason.forecast) and is
/// checked like the observation.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn act_with_a_forecast() {
    let srv = start(Options { kind: agent::AgentKind::Greedy, ..Options::default() }).await;
    let mut client = AgentServiceClient::connect(format!("http://{}", srv.grpc_addr)).await.unwrap();
    let spec = std::sync::Arc::new(grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap());
    let mut env = grid::Env::new(spec.clone());
    let obs = env.reset(&grid::ResetOptions::default()).unwrap().clone();
    let mut o = proto::observation_to_proto(&obs);
    let r = client.act(ActRequest { observation: Some(o.clone()), ..Default::default() }).await.unwrap().into_inner();
    assert!(!r.reason.unwrap().forecast);
    o.forecast = Some(proto::forecast_to_proto(&spec.network, obs.forecast.as_ref().unwrap()));
    let r = client.act(ActRequest { observation: Some(o.clone()), ..Default::default() }).await.unwrap().into_inner();
    assert!(r.reason.unwrap().forecast);
    o.forecast.as_mut().unwrap().prod_v.pop();
    let e = client.act(ActRequest { observation: Some(o), ..Default::default() }).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(e.message().contains("forecast.prod_v"), "{}", e.message());
    srv.shutdown().await.unwrap();
}
