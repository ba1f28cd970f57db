//! Helpers of the end-to-end tests (tests/tests/*.rs): a real grid-agent on loopback.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use agent::AgentKind;
use server::{HttpLimits, ModelEntry, RunningServer, ServeConfig, Service};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

pub fn data(name: &str) -> PathBuf {
    root().join("data").join(name)
}

/// The Python with grid2op the tests drive (`GRIDAGENT_PYTHON`, default `.venv/bin/python`).
pub fn grid2op_python() -> String {
    std::env::var("GRIDAGENT_PYTHON").unwrap_or_else(|_| root().join(".venv/bin/python").display().to_string())
}

/// The env folders of the grid2op wheel that `grid2op_python()` imports.
pub fn wheel_data() -> PathBuf {
    let py = grid2op_python();
    let out = std::process::Command::new(&py)
        .args(["-c", "import grid2op, os; print(os.path.join(os.path.dirname(grid2op.__file__), 'data'))"])
        .output()
        .unwrap_or_else(|e| panic!("{py}: {e} (run scripts/test.sh, or set GRIDAGENT_PYTHON)"));
    assert!(out.status.success(), "{py} cannot import grid2op: {}", String::from_utf8_lossy(&out.stderr));
    PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
}

/// The test policy with the real ONNX contract (agent/tests/fixtures).
pub fn test_model(name: &str) -> PathBuf {
    root().join("agent/tests/fixtures").join(format!("test_policy_{name}"))
}

pub struct Options {
    pub kind: AgentKind,
    pub models: Vec<&'static str>,
    pub max_episodes: usize,
    pub ttl: Duration,
    pub body_limit: usize,
    /// The model folder of every entry (default: the test policy of each grid).
    pub model_dir: Option<PathBuf>,
    pub api_key: Option<String>,
    /// Named clients' keys (`--api-keys`): (name, key).
    pub api_keys: Vec<(&'static str, &'static str)>,
    pub trust_forwarded_for: bool,
    pub drain_timeout: Duration,
    /// Decisions in flight at once, and the time a body may take to arrive.
    pub concurrency: usize,
    /// Episodes one client address may hold (default: no extra limit).
    pub client_quota: Option<usize>,
    pub body_timeout: Duration,
    /// Deadline of a request head (and a TLS handshake), and connections open at once.
    pub header_timeout: Duration,
    pub max_connections: usize,
    /// gRPC: streams per connection, the idle timeout, and the unfinished-message bounds.
    pub max_streams: u32,
    pub idle_timeout: Duration,
    pub keepalive: Duration,
    pub unfinished_per_connection: usize,
    pub unfinished_total: usize,
    /// Both transports over TLS with the test identity (`tls_fixture`).
    pub tls: bool,
}

/// The self-signed test identity (CN and SAN localhost, 127.0.0.1): `tests/fixtures/tls`.
pub fn tls_fixture() -> server::TlsFiles {
    let dir = root().join("tests/fixtures/tls");
    server::TlsFiles { cert: dir.join("cert.pem"), key: dir.join("key.pem") }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            kind: AgentKind::Smaac,
            models: vec!["rte_case5_example"],
            max_episodes: 128,
            ttl: Duration::from_secs(600),
            body_limit: 4 << 20,
            model_dir: None,
            api_key: None,
            api_keys: Vec::new(),
            trust_forwarded_for: false,
            drain_timeout: Duration::from_secs(10),
            concurrency: 128,
            body_timeout: Duration::from_secs(5),
            client_quota: None,
            header_timeout: Duration::from_secs(5),
            max_connections: 1024,
            tls: false,
            max_streams: 100,
            idle_timeout: Duration::from_secs(120),
            keepalive: Duration::from_secs(30),
            unfinished_per_connection: 8 << 20,
            unfinished_total: 64 << 20,
        }
    }
}

/// Start a server on free loopback ports.
pub async fn start(opts: Options) -> RunningServer {
    let entries: Vec<ModelEntry> = opts
        .models
        .iter()
        .map(|m| {
            if opts.kind.needs_model() {
                ModelEntry::load(
                    opts.kind,
                    Some(&opts.model_dir.clone().unwrap_or_else(|| test_model(m))),
                    Some(&data(m)),
                    &root().join("data"),
                    &[],
                )
                .unwrap()
            } else {
                ModelEntry::load(opts.kind, None, Some(&data(m)), &root().join("data"), &[]).unwrap()
            }
        })
        .collect();
    let mut svc = Service::new(entries, opts.max_episodes, opts.ttl);
    if let Some(q) = opts.client_quota {
        svc.max_episodes_per_client = q;
    }
    let svc = Arc::new(svc);
    let mut cfg = ServeConfig::loopback();
    cfg.limits = HttpLimits {
        request_timeout: Duration::from_secs(30),
        body_limit: opts.body_limit,
        concurrency: opts.concurrency,
        body_timeout: opts.body_timeout,
        header_timeout: opts.header_timeout,
        max_connections: opts.max_connections,
        max_streams: opts.max_streams,
        idle_timeout: opts.idle_timeout,
        keepalive: opts.keepalive,
        unfinished_per_connection: opts.unfinished_per_connection,
        unfinished_total: opts.unfinished_total,
    };
    cfg.keys = match (&opts.api_key, opts.api_keys.is_empty()) {
        (Some(k), _) => server::tenants::Keys::Shared(k.as_str().into()),
        (None, false) => server::tenants::Keys::Named(opts.api_keys.iter().map(|(n, k)| ((*n).into(), (*k).into())).collect()),
        (None, true) => server::tenants::Keys::Open,
    };
    cfg.trust_forwarded_for = opts.trust_forwarded_for;
    cfg.drain_timeout = opts.drain_timeout;
    cfg.tls = opts.tls.then(|| server::TlsIdentity::load(&tls_fixture()).unwrap());
    server::start(svc, cfg).await.unwrap()
}

/// The observations of a do-nothing episode (Grid2Op JSON), to replay to agents.
pub fn observations(env: &str, scenario: usize, steps: usize) -> Vec<grid::Observation> {
    let spec = Arc::new(grid::EnvSpec::from_dir(data(env)).unwrap());
    let mut e = grid::Env::new(spec);
    let mut out = vec![e.reset(&grid::ResetOptions { scenario: grid::Scenario::Index(scenario), ..Default::default() }).unwrap().clone()];
    for _ in 0..steps {
        let r = e.step(&grid::Action::do_nothing());
        if r.done {
            break;
        }
        out.push(r.obs);
    }
    out
}

/// What the server sent on `s` until it closed the connection, or None if it was still open
/// after `limit`.
pub async fn until_closed(s: &mut tokio::net::TcpStream, limit: Duration) -> Option<Vec<u8>> {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    tokio::time::timeout(limit, async {
        loop {
            match tokio::io::AsyncReadExt::read(s, &mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
    })
    .await
    .ok()?;
    Some(got)
}

/// The resident memory of process `pid` (VmRSS of /proc/PID/status), MB.
pub fn rss_mb(pid: u32) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let kb: f64 = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN);
    kb / 1024.0
}
