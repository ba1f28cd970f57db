//! Remote drivers: the episode's observations go to a running `grid-agent`, over HTTP
//! (`POST /episodes`, then `POST /act` with the episode id, `DELETE /episodes/{id}`) or over
//! gRPC (one `RunEpisode` stream per episode).

use std::sync::Arc;
use std::time::Duration;

use agent::{AgentKind, GridContext};
use anyhow::{anyhow, bail, Context, Result};
use grid::{Action, Network, Observation};
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, EpisodeMessage, EpisodeStart};
use serde_json::{json, Value};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

use crate::{Driver, DriverFactory, Played};

/// A driver factory for `--server` or `--grpc`; checks that the server answers and serves
/// this grid first.
pub fn factory(
    kind: AgentKind,
    ctx: &GridContext,
    http: Option<&str>,
    grpc: Option<&str>,
    forecast: bool,
) -> Result<Box<dyn DriverFactory>> {
    let net = ctx.network.clone();
    match (http, grpc) {
        (Some(url), _) => {
            let url = url.trim_end_matches('/').to_string();
            let mut headers = reqwest::header::HeaderMap::new();
            if let Some(key) = api_key() {
                headers.insert(
                    reqwest::header::AUTHORIZATION,
                    format!("Bearer {key}").parse().context("GRIDAGENT_API_KEY is not a valid header value")?,
                );
            }
            let client = reqwest::blocking::Client::builder().timeout(Duration::from_secs(60)).default_headers(headers).build()?;
            let models: Value = client
                .get(format!("{url}/v1/models"))
                .send()
                .with_context(|| format!("server {url} unreachable"))?
                .error_for_status()
                .with_context(|| format!("server {url}"))?
                .json()
                .with_context(|| format!("server {url}: /v1/models is not JSON"))?;
            let model = serving_model(&models, &net, kind).with_context(|| format!("server {url}"))?;
            Ok(Box::new(HttpFactory { url, client, net, model, forecast }))
        }
        (None, Some(url)) => {
            let url = url.trim_end_matches('/').to_string();
            let rt = Arc::new(tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?);
            let client = rt.block_on(AgentServiceClient::connect(url.clone())).with_context(|| format!("gRPC server {url} unreachable"))?;
            Ok(Box::new(GrpcFactory { url, rt, client, net, model: net_name(ctx), forecast }))
        }
        (None, None) => bail!("no server given"),
    }
}

/// The server's API key, from `GRIDAGENT_API_KEY` (as `grid-agent serve` reads it).
fn api_key() -> Option<String> {
    std::env::var("GRIDAGENT_API_KEY").ok().filter(|k| !k.is_empty())
}

fn net_name(ctx: &GridContext) -> String {
    ctx.network.name.clone()
}

/// The name of the served model for this grid (by fingerprint), checking its agent kind.
fn serving_model(models: &Value, net: &Network, kind: AgentKind) -> Result<String> {
    let list = models["models"].as_array().ok_or_else(|| anyhow!("/v1/models has no `models` list"))?;
    let fp = net.fingerprint();
    let m = list.iter().find(|m| m["fingerprint"].as_str() == Some(fp.as_str())).ok_or_else(|| {
        anyhow!(
            "serves no model for grid {} (it serves {})",
            net.name,
            list.iter().filter_map(|m| m["name"].as_str()).collect::<Vec<_>>().join(", ")
        )
    })?;
    let served = m["agent"].as_str().unwrap_or("");
    if served != kind.as_str() {
        bail!("serves agent `{served}` for {}, not `{kind}`", net.name);
    }
    Ok(m["name"].as_str().unwrap_or_default().to_string())
}

struct HttpFactory {
    url: String,
    client: reqwest::blocking::Client,
    net: Arc<Network>,
    model: String,
    forecast: bool,
}

impl DriverFactory for HttpFactory {
    fn make(&self) -> Result<Box<dyn Driver>> {
        Ok(Box::new(HttpDriver {
            url: self.url.clone(),
            client: self.client.clone(),
            net: self.net.clone(),
            model: self.model.clone(),
            episode: None,
            forecast: self.forecast,
        }))
    }
    fn describe(&self) -> String {
        format!("HTTP {}", self.url)
    }
}

struct HttpDriver {
    url: String,
    client: reqwest::blocking::Client,
    net: Arc<Network>,
    model: String,
    episode: Option<String>,
    forecast: bool,
}

fn answer(resp: reqwest::blocking::Response, what: &str) -> Result<Value> {
    let status = resp.status();
    let body: Value = resp.json().with_context(|| format!("{what}: the answer is not JSON"))?;
    if !status.is_success() {
        bail!("{what}: {status}: {}", body["error"].as_str().unwrap_or("(no message)"));
    }
    Ok(body)
}

impl Driver for HttpDriver {
    fn begin(&mut self) -> Result<()> {
        let resp = self
            .client
            .post(format!("{}/episodes", self.url))
            .json(&json!({ "model": self.model }))
            .send()
            .with_context(|| format!("server {} unreachable", self.url))?;
        let v = answer(resp, "POST /episodes")?;
        self.episode = Some(v["episode_id"].as_str().ok_or_else(|| anyhow!("POST /episodes: no episode_id"))?.to_string());
        Ok(())
    }

    fn act(&mut self, obs: &Observation, obs_json: &Value) -> Result<Played> {
        let mut body = json!({ "observation": obs_json, "episode_id": self.episode, "model": self.model });
        if let Some(f) = obs.forecast.as_ref().filter(|_| self.forecast) {
            body["forecast"] = grid::forecast_to_json(&self.net, f);
        }
        let resp =
            self.client.post(format!("{}/act", self.url)).json(&body).send().with_context(|| format!("server {} unreachable", self.url))?;
        let v = answer(resp, "POST /act")?;
        Ok(Played { action: Action::from_grid2op_dict(&self.net, &v["action"])?, reason: v.get("reason").cloned() })
    }

    fn end(&mut self) {
        if let Some(id) = self.episode.take() {
            let _ = self.client.delete(format!("{}/episodes/{id}", self.url)).send();
        }
    }
}

struct GrpcFactory {
    url: String,
    rt: Arc<tokio::runtime::Runtime>,
    client: AgentServiceClient<tonic::transport::Channel>,
    net: Arc<Network>,
    model: String,
    forecast: bool,
}

impl DriverFactory for GrpcFactory {
    fn make(&self) -> Result<Box<dyn Driver>> {
        Ok(Box::new(GrpcDriver {
            rt: self.rt.clone(),
            client: self.client.clone(),
            net: self.net.clone(),
            model: self.model.clone(),
            stream: None,
            forecast: self.forecast,
        }))
    }
    fn describe(&self) -> String {
        format!("gRPC {}", self.url)
    }
}

struct Stream {
    tx: mpsc::Sender<EpisodeMessage>,
    rx: tonic::Streaming<proto::v1::ActResponse>,
}

struct GrpcDriver {
    rt: Arc<tokio::runtime::Runtime>,
    client: AgentServiceClient<tonic::transport::Channel>,
    net: Arc<Network>,
    model: String,
    stream: Option<Stream>,
    forecast: bool,
}

impl Driver for GrpcDriver {
    fn begin(&mut self) -> Result<()> {
        let (tx, rx) = mpsc::channel(4);
        let mut client = self.client.clone();
        let start = EpisodeMessage { kind: Some(episode_message::Kind::Start(EpisodeStart { model: self.model.clone() })) };
        let stream = self.rt.block_on(async move {
            tx.send(start).await.map_err(|_| anyhow!("stream closed"))?;
            let mut req = tonic::Request::new(ReceiverStream::new(rx));
            if let Some(key) = api_key() {
                req.metadata_mut().insert(
                    "authorization",
                    format!("Bearer {key}").parse().map_err(|_| anyhow!("GRIDAGENT_API_KEY is not a valid header value"))?,
                );
            }
            let resp = client.run_episode(req).await.map_err(|s| anyhow!("RunEpisode: {}", s.message()))?;
            Ok::<_, anyhow::Error>(Stream { tx, rx: resp.into_inner() })
        })?;
        self.stream = Some(stream);
        Ok(())
    }

    fn act(&mut self, obs: &Observation, _obs_json: &Value) -> Result<Played> {
        let s = self.stream.as_mut().ok_or_else(|| anyhow!("no stream"))?;
        let mut o = proto::observation_to_proto(obs);
        o.forecast = obs.forecast.as_ref().filter(|_| self.forecast).map(|f| proto::forecast_to_proto(&self.net, f));
        let msg = EpisodeMessage { kind: Some(episode_message::Kind::Observation(o)) };
        let resp = self.rt.block_on(async {
            s.tx.send(msg).await.map_err(|_| anyhow!("RunEpisode: the server closed the stream"))?;
            match s.rx.next().await {
                Some(Ok(r)) => Ok(r),
                Some(Err(st)) => Err(anyhow!("RunEpisode: {}", st.message())),
                None => Err(anyhow!("RunEpisode: the server closed the stream")),
            }
        })?;
        let action = resp.action.ok_or_else(|| anyhow!("RunEpisode: answer without an action"))?;
        // the proto Reason's fields are the JSON reason's, by name
        let reason = resp.reason.map(|r| json!({
            "kind": r.kind, "hazard": r.hazard, "max_rho": r.max_rho, "goal_active": r.goal_active, "new_goal": r.new_goal,
            "queue_len": r.queue_len, "simulated_max_rho": r.simulated_max_rho, "note": (!r.note.is_empty()).then_some(r.note), "forecast": r.forecast,
        }));
        Ok(Played { action: proto::action_from_proto(&action, &self.net)?, reason })
    }

    fn end(&mut self) {
        // dropping the sender ends the stream: the server releases the episode
        self.stream = None;
    }
}
