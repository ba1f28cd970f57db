//! Load generator for a running `grid-agent`: replays the observations of a do-nothing
//! episode of a bundled env to `POST /act` (stateless, or inside episodes) or to gRPC
//! `RunEpisode` streams, from several concurrent clients, and prints p50 / p99 / max latency
//! and requests per second, and the p50 / p99 of the decision time each answer reports
//! (`latency_us`: the server's `Service::act`, the policy queue included; not the body's read,
//! the observation's conversion, the wait for a decision permit and a thread, or the transport).
//! The two are quantiles of their own (the decision p99 is not the p99 request's decision).
//!
//! ```text
//! cargo run --release -p gridagent-e2e --example load -- --env l2rpn_wcci_2020 \
//!     --mode http --http 127.0.0.1:8080 --clients 4 --requests 4000
//! cargo run --release -p gridagent-e2e --example load -- --env l2rpn_wcci_2020 \
//!     --mode grpc --grpc 127.0.0.1:50051 --clients 4 --requests 4000
//! ```

use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, EpisodeMessage, EpisodeStart};
use serde_json::{json, Value};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
enum Mode {
    /// `POST /act` without an episode id.
    Http,
    /// `POST /episodes`, then `POST /act` with the episode id.
    HttpEpisode,
    /// One gRPC `RunEpisode` stream per client.
    Grpc,
}

#[derive(Parser, Debug)]
struct Args {
    /// Bundled env whose do-nothing observations are replayed (must match the served model).
    #[arg(long, default_value = "l2rpn_wcci_2020")]
    env: String,
    #[arg(long, value_enum, default_value = "http")]
    mode: Mode,
    #[arg(long, default_value = "127.0.0.1:8080")]
    http: String,
    #[arg(long, default_value = "127.0.0.1:50051")]
    grpc: String,
    /// Model name sent with each request (empty: the server's default).
    #[arg(long, default_value = "")]
    model: String,
    /// Concurrent clients.
    #[arg(long, default_value_t = 4)]
    clients: usize,
    /// Requests in all (after the warm-up).
    #[arg(long, default_value_t = 2000)]
    requests: usize,
    /// Requests per client before the measurement starts.
    #[arg(long, default_value_t = 20)]
    warmup: usize,
    /// Do-nothing steps recorded (the replay cycles through them).
    #[arg(long, default_value_t = 288)]
    steps: usize,
}

#[tokio::main(flavor = "multi_thread")]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let dir = gridagent_e2e::data(&args.env);
    let spec = grid::EnvSpec::from_dir(&dir)?;
    let observations = gridagent_e2e::observations(&args.env, 0, args.steps);
    let per_client = args.requests.div_ceil(args.clients);
    eprintln!(
        "load: {} observations of {}, {} clients × {} requests, mode {:?}",
        observations.len(),
        args.env,
        args.clients,
        per_client,
        args.mode
    );

    let started = Instant::now();
    let mut tasks = Vec::new();
    match args.mode {
        Mode::Http | Mode::HttpEpisode => {
            // serialised once: the generator shares the server's two cores, and building and
            // serialising a WCCI observation per request took a third of them
            let bodies: Arc<Vec<String>> =
                Arc::new(observations.iter().map(|o| o.to_grid2op_json(&spec.network, spec.obs_schema).to_string()).collect());
            let client = reqwest::Client::builder().tcp_nodelay(true).build()?;
            for c in 0..args.clients {
                let (client, bodies, base, model, mode) =
                    (client.clone(), bodies.clone(), format!("http://{}", args.http), args.model.clone(), args.mode);
                let warmup = args.warmup;
                tasks.push(tokio::spawn(async move { http_client(client, &base, &model, mode, &bodies, c, warmup, per_client).await }));
            }
        }
        Mode::Grpc => {
            let msgs: Arc<Vec<proto::v1::Observation>> = Arc::new(observations.iter().map(proto::observation_to_proto).collect());
            for _ in 0..args.clients {
                let (msgs, addr, model) = (msgs.clone(), format!("http://{}", args.grpc), args.model.clone());
                let warmup = args.warmup;
                tasks.push(tokio::spawn(async move { grpc_client(&addr, &model, &msgs, warmup, per_client).await }));
            }
        }
    }
    let mut latencies = Vec::new();
    let mut decisions = Vec::new();
    let mut measuring_since = Vec::new();
    for t in tasks {
        let (since, l, d) = t.await??;
        measuring_since.push(since);
        latencies.extend(l);
        decisions.extend(d);
    }
    let since = measuring_since.into_iter().min().unwrap_or(started);
    let wall = since.elapsed();
    report(&args, &mut latencies, &mut decisions, wall);
    Ok(())
}

/// When a client's measurement started, its requests' latencies, and the decision times its
/// answers reported.
type ClientResult = anyhow::Result<(Instant, Vec<Duration>, Vec<Duration>)>;

/// The part of `POST /act`'s answer read here.
#[derive(serde::Deserialize)]
struct Answer {
    latency_us: u64,
}

// one client's settings, read once from the command line
#[allow(clippy::too_many_arguments)]
async fn http_client(
    client: reqwest::Client,
    base: &str,
    model: &str,
    mode: Mode,
    bodies: &[String],
    offset: usize,
    warmup: usize,
    n: usize,
) -> ClientResult {
    let episode_id = if mode == Mode::HttpEpisode {
        let v: Value =
            client.post(format!("{base}/episodes")).json(&json!({ "model": model })).send().await?.error_for_status()?.json().await?;
        Some(v["episode_id"].as_str().unwrap_or_default().to_string())
    } else {
        None
    };
    // {"model": .., "episode_id": .., "observation": <one of bodies>}
    let mut head = serde_json::Map::new();
    if !model.is_empty() {
        head.insert("model".into(), json!(model));
    }
    if let Some(id) = &episode_id {
        head.insert("episode_id".into(), json!(id));
    }
    let head = Value::Object(head).to_string();
    let prefix = format!("{}\"observation\":", if head.len() > 2 { format!("{},", &head[..head.len() - 1]) } else { "{".to_string() });
    let mut out = Vec::with_capacity(n);
    let mut decided = Vec::with_capacity(n);
    let mut since = Instant::now();
    for i in 0..warmup + n {
        if i == warmup {
            since = Instant::now();
        }
        let obs = &bodies[(offset * 37 + i) % bodies.len()];
        let mut body = String::with_capacity(prefix.len() + obs.len() + 1);
        body.push_str(&prefix);
        body.push_str(obs);
        body.push('}');
        let t = Instant::now();
        let r = client.post(format!("{base}/act")).header(reqwest::header::CONTENT_TYPE, "application/json").body(body).send().await?;
        let status = r.status();
        let bytes = r.bytes().await?;
        if !status.is_success() {
            anyhow::bail!("POST /act: {status}: {}", String::from_utf8_lossy(&bytes));
        }
        if i >= warmup {
            out.push(t.elapsed());
            let answer: Answer = serde_json::from_slice(&bytes)
                .map_err(|e| anyhow::anyhow!("POST /act answered 200 without a readable `latency_us`: {e}"))?;
            decided.push(Duration::from_micros(answer.latency_us));
        }
    }
    if let Some(id) = episode_id {
        client.delete(format!("{base}/episodes/{id}")).send().await?;
    }
    Ok((since, out, decided))
}

async fn grpc_client(addr: &str, model: &str, msgs: &[proto::v1::Observation], warmup: usize, n: usize) -> ClientResult {
    let channel = tonic::transport::Endpoint::from_shared(addr.to_string())?.tcp_nodelay(true).connect().await?;
    let mut client = AgentServiceClient::new(channel);
    let (tx, rx) = mpsc::channel(2);
    tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Start(EpisodeStart { model: model.to_string() })) }).await?;
    let mut answers = client.run_episode(ReceiverStream::new(rx)).await?.into_inner();
    let mut out = Vec::with_capacity(n);
    let mut decided = Vec::with_capacity(n);
    let mut since = Instant::now();
    for i in 0..warmup + n {
        if i == warmup {
            since = Instant::now();
        }
        let t = Instant::now();
        tx.send(EpisodeMessage { kind: Some(episode_message::Kind::Observation(msgs[i % msgs.len()].clone())) }).await?;
        let answer = answers.next().await.ok_or_else(|| anyhow::anyhow!("stream closed"))??;
        if i >= warmup {
            out.push(t.elapsed());
            decided.push(Duration::from_micros(answer.latency_us));
        }
    }
    drop(tx);
    Ok((since, out, decided))
}

/// The `p` quantile of sorted durations, in ms.
fn quantile_ms(sorted: &[Duration], p: f64) -> f64 {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize].as_secs_f64() * 1e3
}

fn report(args: &Args, latencies: &mut [Duration], decisions: &mut [Duration], wall: Duration) {
    latencies.sort();
    decisions.sort();
    let q = |p: f64| quantile_ms(latencies, p);
    let rps = latencies.len() as f64 / wall.as_secs_f64();
    println!(
        "{}",
        json!({
            "mode": format!("{:?}", args.mode).to_lowercase(),
            "env": args.env,
            "clients": args.clients,
            "requests": latencies.len(),
            "p50_ms": q(0.5),
            "p90_ms": q(0.9),
            "p99_ms": q(0.99),
            "max_ms": q(1.0),
            "requests_per_s": rps,
            "decision_p50_ms": quantile_ms(decisions, 0.5),
            "decision_p99_ms": quantile_ms(decisions, 0.99),
        })
    );
}
