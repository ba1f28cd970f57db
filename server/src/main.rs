//! grid-agent serve --model models/l2rpn_wcci_2020 --agent smaac --http 127.0.0.1:8080 --grpc 127.0.0.1:50051

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use agent::AgentKind;
use agent::BatchOptions;
use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use server::{HttpLimits, ModelEntry, PolicyServing, ServeConfig, Service, TlsFiles, TlsIdentity};

#[derive(Parser, Debug)]
#[command(name = "grid-agent", version, about = "Operates a Grid2Op power grid with SMAAC over HTTP and gRPC")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// parsed once at start: the size of the serve arguments does not matter
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
enum Command {
    /// Serve POST /act (HTTP) and AgentService (gRPC).
    Serve(ServeArgs),
    /// Exit 0 when a running server answers GET /healthz with 200 (for container health checks).
    Healthcheck {
        #[arg(long, env = "GRIDAGENT_HTTP", default_value = "127.0.0.1:8080")]
        http: SocketAddr,
        /// Speak TLS, trusting this PEM certificate (the server's --tls-cert, or its CA).
        #[arg(long, env = "GRIDAGENT_TLS_CERT")]
        tls_cert: Option<PathBuf>,
        /// The name the certificate is checked against.
        #[arg(long, env = "GRIDAGENT_TLS_NAME", default_value = "localhost")]
        tls_name: String,
    },
}

#[derive(Args, Debug)]
struct ServeArgs {
    /// Model folder(s); the first is the default model. Its model.json names the environment,
    /// looked for in --data-dir.
    #[arg(long = "model", env = "GRIDAGENT_MODEL", value_delimiter = ',', default_value = "models/l2rpn_wcci_2020")]
    models: Vec<PathBuf>,
    /// Environment folder(s) for agents without a model (greedy, reconnect, do-nothing).
    #[arg(long = "env", env = "GRIDAGENT_ENV_DIRS", value_delimiter = ',')]
    envs: Vec<PathBuf>,
    #[arg(long, env = "GRIDAGENT_AGENT", default_value = "smaac")]
    agent: String,
    #[arg(long, env = "GRIDAGENT_DATA_DIR", default_value = "data")]
    data_dir: PathBuf,
    #[arg(long, env = "GRIDAGENT_HTTP", default_value = "127.0.0.1:8080")]
    http: SocketAddr,
    #[arg(long, env = "GRIDAGENT_GRPC", default_value = "127.0.0.1:50051")]
    grpc: SocketAddr,
    /// Idle episodes are dropped after this long.
    #[arg(long, env = "GRIDAGENT_EPISODE_TTL", default_value = "10m", value_parser = humantime::parse_duration)]
    episode_ttl: Duration,
    /// Episodes held at most (POST /episodes answers 429 beyond).
    #[arg(long, env = "GRIDAGENT_MAX_EPISODES", default_value_t = 256)]
    max_episodes: usize,
    /// Episodes one client address may hold at once (429 / RESOURCE_EXHAUSTED beyond).
    #[arg(long, env = "GRIDAGENT_MAX_EPISODES_PER_CLIENT", default_value_t = 64)]
    max_episodes_per_client: usize,
    /// A decision (waiting for a permit included) that takes longer fails (HTTP 408, gRPC
    /// DEADLINE_EXCEEDED).
    #[arg(long, env = "GRIDAGENT_REQUEST_TIMEOUT", default_value = "10s", value_parser = humantime::parse_duration)]
    request_timeout: Duration,
    /// An HTTP body must arrive within this (408 otherwise), before it waits for a permit; a gRPC
    /// message, once begun, too (DEADLINE_EXCEEDED).
    #[arg(long, env = "GRIDAGENT_BODY_TIMEOUT", default_value = "5s", value_parser = humantime::parse_duration)]
    body_timeout: Duration,
    /// Largest request body and gRPC message (bytes).
    #[arg(long, env = "GRIDAGENT_BODY_LIMIT", default_value_t = 4 << 20)]
    body_limit: usize,
    /// Decisions in flight at once, HTTP and gRPC together (the others wait).
    #[arg(long, env = "GRIDAGENT_CONCURRENCY", default_value_t = 64)]
    concurrency: usize,
    /// After SIGTERM/SIGINT, open requests and streams get this long; then they are closed.
    #[arg(long, env = "GRIDAGENT_DRAIN_TIMEOUT", default_value = "10s", value_parser = humantime::parse_duration)]
    drain_timeout: Duration,
    /// A file holding the API key: every call but /healthz and /readyz then needs
    /// `Authorization: Bearer <key>` (gRPC: `authorization` metadata). GRIDAGENT_API_KEY holds
    /// the key itself.
    #[arg(long, env = "GRIDAGENT_API_KEY_FILE", conflicts_with = "api_keys")]
    api_key_file: Option<PathBuf>,
    /// One key per named client, `NAME KEY` per line: each episode belongs to the client that
    /// created it (another gets 404), quotas and metrics count by name.
    #[arg(long, env = "GRIDAGENT_API_KEYS_FILE")]
    api_keys: Option<PathBuf>,
    /// Serve a non-loopback address without an API key (anyone who reaches it can drive the
    /// agent); without this flag such a start is refused.
    #[arg(long, env = "GRIDAGENT_ALLOW_OPEN")]
    allow_open: bool,
    /// Without named keys, count a client by the last address of `X-Forwarded-For` (set it
    /// behind a proxy that appends it, never when clients reach the server directly).
    #[arg(long, env = "GRIDAGENT_TRUST_FORWARDED_FOR")]
    trust_forwarded_for: bool,
    /// An HTTP request head, a TLS handshake and the HTTP/2 preface of a gRPC connection must
    /// arrive within this; the connection is closed otherwise.
    #[arg(long, env = "GRIDAGENT_HEADER_TIMEOUT", default_value = "5s", value_parser = humantime::parse_duration)]
    header_timeout: Duration,
    /// Connections open at once, per transport. HTTP closes further ones on arrival; gRPC first
    /// closes its longest idle connection (no call open) to make room.
    #[arg(long, env = "GRIDAGENT_MAX_CONNECTIONS", default_value_t = 1024)]
    max_connections: usize,
    /// gRPC: streams open at once per connection (advertised as HTTP/2 MAX_CONCURRENT_STREAMS).
    #[arg(long, env = "GRIDAGENT_MAX_STREAMS", default_value_t = 100)]
    max_streams: u32,
    /// gRPC: a connection with no call open for this long is closed.
    #[arg(long, env = "GRIDAGENT_IDLE_TIMEOUT", default_value = "2m", value_parser = humantime::parse_duration)]
    idle_timeout: Duration,
    /// gRPC: an HTTP/2 ping after this long without traffic; no answer within as long closes the connection.
    #[arg(long, env = "GRIDAGENT_KEEPALIVE", default_value = "30s", value_parser = humantime::parse_duration)]
    keepalive: Duration,
    /// gRPC: bytes of messages begun but not yet complete, on one connection (RESOURCE_EXHAUSTED beyond).
    #[arg(long, env = "GRIDAGENT_UNFINISHED_PER_CONNECTION", default_value_t = 8 << 20)]
    unfinished_per_connection: usize,
    /// gRPC: bytes of messages begun but not yet complete, over all connections.
    #[arg(long, env = "GRIDAGENT_UNFINISHED_TOTAL", default_value_t = 64 << 20)]
    unfinished_total: usize,
    /// PEM certificate chain: both transports then speak TLS only (with --tls-key).
    #[arg(long, env = "GRIDAGENT_TLS_CERT", requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// PEM private key of --tls-cert.
    #[arg(long, env = "GRIDAGENT_TLS_KEY", requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// Grid2Op parameter override NAME=VALUE for the agents' lookahead (repeatable).
    #[arg(long = "param")]
    params: Vec<String>,
    /// Goal requests (of any episode, HTTP and gRPC) run in one policy call at most; 0 turns
    /// the batching queue off (every decision calls the policy itself).
    #[arg(long, env = "GRIDAGENT_MAX_BATCH", default_value_t = BatchOptions::default().max_batch as u16, value_parser = clap::value_parser!(u16).range(0..=64))]
    max_batch: u16,
    /// How long a batch that is not full waits for more requests, at most 100ms (0: it runs
    /// what is queued at once, and a lone request never waits).
    #[arg(long, env = "GRIDAGENT_BATCH_WAIT", default_value = "0s", value_parser = batch_wait)]
    batch_wait: Duration,
    /// Policy batches that run at once, each on its own ONNX Runtime session (default: one
    /// fewer than the machine's cores, at least 1 and at most 4: a core is left to reading and
    /// answering requests); with `--max-batch 0`, the sessions the decisions share.
    #[arg(long, env = "GRIDAGENT_POLICY_WORKERS", value_parser = clap::value_parser!(u16).range(1..=64))]
    policy_workers: Option<u16>,
    /// ONNX Runtime intra-op threads per session.
    #[arg(long, env = "GRIDAGENT_POLICY_THREADS", default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
    policy_threads: u16,
}

/// `--batch-wait`: a duration of at most 100 ms (a longer one would hold requests near their
/// timeout for batches of a few milliseconds' work).
fn batch_wait(s: &str) -> Result<Duration, String> {
    let d = humantime::parse_duration(s).map_err(|e| e.to_string())?;
    if d > Duration::from_millis(100) {
        return Err(format!("{s} is longer than 100ms"));
    }
    Ok(d)
}

impl ServeArgs {
    fn policy_serving(&self) -> PolicyServing {
        let mut serving = PolicyServing::with_workers(self.policy_workers.map_or_else(PolicyServing::default_workers, usize::from));
        serving.onnx.intra_threads = self.policy_threads.into();
        serving.batch = serving.batch.filter(|_| self.max_batch > 0).map(|b| BatchOptions {
            max_batch: self.max_batch.into(),
            max_wait: self.batch_wait,
            ..b
        });
        serving
    }
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

async fn serve(args: ServeArgs) -> Result<()> {
    let kind: AgentKind = args.agent.parse()?;
    let mut entries = Vec::new();
    if kind.needs_model() || args.envs.is_empty() {
        for m in &args.models {
            let entry = ModelEntry::load_with(kind, Some(m), None, &args.data_dir, &args.params, args.policy_serving())?;
            tracing::info!(model = %entry.name, agent = %kind, dir = %m.display(), "model loaded");
            entries.push(entry);
        }
    } else {
        for e in &args.envs {
            let entry = ModelEntry::load(kind, None, Some(e), &args.data_dir, &args.params)?;
            tracing::info!(model = %entry.name, agent = %kind, env = %e.display(), "environment loaded");
            entries.push(entry);
        }
    }
    let mut service = Service::new(entries, args.max_episodes, args.episode_ttl);
    service.max_episodes_per_client = args.max_episodes_per_client;
    let service = Arc::new(service);
    let shared = std::env::var("GRIDAGENT_API_KEY").ok().filter(|k| !k.is_empty());
    let keys = match (&args.api_keys, &args.api_key_file, shared) {
        (Some(f), _, _) => server::tenants::Keys::load(f)?,
        (None, Some(f), _) => {
            let key = std::fs::read_to_string(f)
                .map_err(|e| anyhow::anyhow!("{}: cannot read the API key: {e}", f.display()))?
                .trim()
                .to_string();
            anyhow::ensure!(!key.is_empty(), "{}: the API key file is empty", f.display());
            server::tenants::Keys::Shared(key.into())
        }
        (None, None, Some(k)) => server::tenants::Keys::Shared(k.into()),
        (None, None, None) => server::tenants::Keys::Open,
    };
    let tls = match (args.tls_cert, args.tls_key) {
        (Some(cert), Some(key)) => Some(TlsIdentity::load(&TlsFiles { cert, key })?),
        _ => None,
    };
    for addr in [args.http, args.grpc] {
        if keys.is_open() && !addr.ip().is_loopback() {
            anyhow::ensure!(
                args.allow_open,
                "{addr}: a non-loopback address without an API key would let anyone who reaches it drive the agent; \
                 give a key (--api-key-file, --api-keys or GRIDAGENT_API_KEY) or pass --allow-open"
            );
            tracing::warn!(%addr, "serving a non-loopback address without an API key (--allow-open): anyone who reaches it can drive the agent");
        }
    }
    let cfg = ServeConfig {
        http: args.http,
        grpc: args.grpc,
        limits: HttpLimits {
            request_timeout: args.request_timeout,
            body_limit: args.body_limit,
            concurrency: args.concurrency,
            body_timeout: args.body_timeout,
            header_timeout: args.header_timeout,
            max_connections: args.max_connections,
            max_streams: args.max_streams,
            idle_timeout: args.idle_timeout,
            keepalive: args.keepalive,
            unfinished_per_connection: args.unfinished_per_connection,
            unfinished_total: args.unfinished_total,
        },
        drain_timeout: args.drain_timeout,
        keys,
        trust_forwarded_for: args.trust_forwarded_for,
        tls,
    };
    let tls_on = cfg.tls.is_some();
    let running = server::start(service, cfg).await?;
    tracing::info!(http = %running.http_addr, grpc = %running.grpc_addr, "grid-agent serving");
    let scheme = if tls_on { "https" } else { "http" };
    println!("grid-agent: HTTP on {scheme}://{}, gRPC on {scheme}://{}", running.http_addr, running.grpc_addr);
    let stop = running.stopper();
    tokio::spawn(async move {
        shutdown_signal().await;
        tracing::info!("shutting down: open requests and streams finish first");
        let _ = stop.send(true);
    });
    running.wait().await
}

/// GET /healthz over a plain (or TLS) socket: the runtime image needs no curl.
async fn healthcheck(addr: SocketAddr, tls: Option<(PathBuf, String)>) -> Result<()> {
    use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
    async fn get<S: AsyncRead + AsyncWrite + Unpin>(mut s: S, target: SocketAddr) -> Result<String> {
        s.write_all(format!("GET /healthz HTTP/1.1\r\nHost: {target}\r\nConnection: close\r\n\r\n").as_bytes()).await?;
        let mut answer = Vec::new();
        // a TLS peer may close without close_notify once the answer is sent: what arrived counts
        let _ = s.read_to_end(&mut answer).await;
        Ok(String::from_utf8_lossy(&answer).into_owned())
    }
    // a server bound to 0.0.0.0 is reached on loopback
    let target = if addr.ip().is_unspecified() { SocketAddr::new([127, 0, 0, 1].into(), addr.port()) } else { addr };
    let probe = async {
        let tcp = tokio::net::TcpStream::connect(target).await?;
        match &tls {
            None => get(tcp, target).await,
            Some((cert, name)) => {
                let connector = server::tls::client_connector(cert)?;
                let name = tokio_rustls::rustls::pki_types::ServerName::try_from(name.clone())
                    .map_err(|e| anyhow::anyhow!("--tls-name {name}: {e}"))?;
                get(connector.connect(name, tcp).await?, target).await
            }
        }
    };
    let answer =
        tokio::time::timeout(Duration::from_secs(3), probe).await.map_err(|_| anyhow::anyhow!("{target}: no answer within 3 s"))??;
    let status = answer.lines().next().unwrap_or_default();
    anyhow::ensure!(status.split_whitespace().nth(1) == Some("200"), "{target}: /healthz answered `{status}`");
    println!("ok");
    Ok(())
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_target(false)
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("tokio runtime");
    let r = rt.block_on(async {
        match cli.command {
            Command::Serve(a) => serve(a).await,
            Command::Healthcheck { http, tls_cert, tls_name } => healthcheck(http, tls_cert.map(|c| (c, tls_name))).await,
        }
    });
    if let Err(e) = r {
        let chain: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("error: {}", chain.join(": "));
        std::process::exit(2);
    }
}
