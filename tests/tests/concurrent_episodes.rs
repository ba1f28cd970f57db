//! 64 episodes at once, interleaved step by step over HTTP and gRPC: each gets exactly the
//! actions the in-process agent gives on the same observations (no cross-talk).

use std::sync::Arc;

use agent::{make_agent, AgentKind, GridContext, LoadedModel};
use gridagent_e2e::*;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, EpisodeMessage};
use serde_json::{json, Value};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

/// Observation sequences that differ per episode: scenario k % 20, perturbed loads so the
/// agents' histories (hence goals) differ.
fn sequences(n: usize, steps: usize) -> Vec<Vec<grid::Observation>> {
    (0..n)
        .map(|k| {
            let mut seq = observations("rte_case5_example", k % 20, steps);
            for (t, o) in seq.iter_mut().enumerate() {
                for p in o.flows.load_p.iter_mut() {
                    *p *= 1.0 + 0.01 * ((k * 7 + t) % 5) as f64;
                }
                let n = o.rho.len();
                o.rho[(k + t) % n] = 0.95; // in hazard now and then
            }
            seq
        })
        .collect()
}

fn expected(seqs: &[Vec<grid::Observation>]) -> Vec<Vec<grid::Action>> {
    let spec = grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap();
    let ctx = GridContext::of(&spec);
    let model = LoadedModel::load(&test_model("rte_case5_example"), &spec.network).unwrap();
    seqs.iter()
        .map(|seq| {
            let mut a = make_agent(AgentKind::Smaac, &ctx, Some(&model)).unwrap();
            a.reset();
            seq.iter()
                .map(|o| {
                    let seen =
                        grid::Observation::from_grid2op_json(&spec.network, &o.to_grid2op_json(&spec.network, spec.obs_schema)).unwrap();
                    a.act(&seen).unwrap().action
                })
                .collect()
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sixty_four_interleaved_episodes_match_the_in_process_agent() {
    let srv = start(Options::default()).await;
    let base = format!("http://{}", srv.http_addr);
    let spec = Arc::new(grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap());
    let seqs = Arc::new(sequences(64, 12));
    let want = expected(&seqs);
    let c = reqwest::Client::new();
    let mut tasks = Vec::new();
    for k in 0..64usize {
        let (c, base, seqs, spec) = (c.clone(), base.clone(), seqs.clone(), spec.clone());
        let grpc = format!("http://{}", srv.grpc_addr);
        tasks.push(tokio::spawn(async move {
            let mut got = Vec::new();
            if k % 2 == 0 {
                let id = c.post(format!("{base}/episodes")).send().await.unwrap().json::<Value>().await.unwrap()["episode_id"]
                    .as_str()
                    .unwrap()
                    .to_string();
                for o in &seqs[k] {
                    let obs = o.to_grid2op_json(&spec.network, spec.obs_schema);
                    let v: Value = c
                        .post(format!("{base}/act"))
                        .json(&json!({ "observation": obs, "episode_id": id }))
                        .send()
                        .await
                        .unwrap()
                        .json()
                        .await
                        .unwrap();
                    got.push(grid::Action::from_grid2op_dict(&spec.network, &v["action"]).unwrap());
                    tokio::task::yield_now().await;
                }
                c.delete(format!("{base}/episodes/{id}")).send().await.unwrap();
            } else {
                let mut client = AgentServiceClient::connect(grpc).await.unwrap();
                let (tx, rx) = mpsc::channel(2);
                let mut answers = client.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
                for o in &seqs[k] {
                    tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(o))) })
                        .await
                        .unwrap();
                    let a = answers.next().await.unwrap().unwrap();
                    got.push(proto::action_from_proto(&a.action.unwrap(), &spec.network).unwrap());
                    tokio::task::yield_now().await;
                }
            }
            (k, got)
        }));
    }
    let mut non_trivial = 0;
    for t in tasks {
        let (k, got) = t.await.unwrap();
        assert_eq!(got.len(), want[k].len());
        for (step, (g, w)) in got.iter().zip(&want[k]).enumerate() {
            assert_eq!(g.clone().normalized(), w.clone().normalized(), "episode {k} step {step}");
        }
        non_trivial += got.iter().filter(|a| !a.is_do_nothing()).count();
    }
    assert!(non_trivial > 0, "the agents never acted: the comparison would prove little");
    srv.shutdown().await.unwrap();
}
