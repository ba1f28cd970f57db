//! A bounded soak of a running `grid-agent`: polite HTTP and gRPC clients playing episodes,
//! beside a client that commits the faults the server must shrug off (silent sockets on both
//! ports, slow bodies, half HTTP/2 prefaces, unfinished gRPC messages, duplicated keys,
//! half-closes, oversized bodies, garbage protobuf, streams dropped mid-episode). The server's
//! resident memory and open descriptors (`/proc/PID`) are sampled all along. It fails (exit 1)
//! when a polite call fails, when any answer is a server error (5xx, INTERNAL, UNKNOWN), or when
//! memory after the warm-up grows by more than `--max-growth-mb`.
//!
//! ```text
//! tools/soak/run.sh 300        # starts a server itself; or, against one already running:
//! cargo run --release -p gridagent-e2e --example soak -- --http 127.0.0.1:8080 --grpc 127.0.0.1:50051 \
//!     --pid $(pgrep -f "grid-agent serve") --env l2rpn_wcci_2020 --seconds 300
//! ```

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bytes::Bytes;
use clap::Parser;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, ActRequest, EpisodeMessage};
use serde_json::{json, Value};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_stream::StreamExt;

#[derive(Parser, Debug)]
struct Args {
    #[arg(long, default_value = "127.0.0.1:8080")]
    http: SocketAddr,
    #[arg(long, default_value = "127.0.0.1:50051")]
    grpc: SocketAddr,
    /// The server's process id (its /proc/PID is read).
    #[arg(long)]
    pid: u32,
    /// Bundled env whose do-nothing observations are sent (it must match the served model).
    #[arg(long, default_value = "l2rpn_wcci_2020")]
    env: String,
    #[arg(long, default_value_t = 300)]
    seconds: u64,
    #[arg(long, default_value_t = 5)]
    sample_every: u64,
    /// The share of the run before memory is expected to be flat.
    #[arg(long, default_value_t = 0.3)]
    warmup: f64,
    #[arg(long, default_value_t = 20.0)]
    max_growth_mb: f64,
}

#[derive(Default)]
struct Counts {
    polite_ok: AtomicUsize,
    polite_failed: AtomicUsize,
    faults: AtomicUsize,
    server_errors: AtomicUsize,
}

fn open_fds(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map(|d| d.count()).unwrap_or(0)
}

/// Episodes over HTTP: create, a few steps, delete.
async fn polite_http(addr: SocketAddr, obs: Arc<Vec<Value>>, counts: Arc<Counts>, until: Instant) {
    let c = reqwest::Client::builder().timeout(Duration::from_secs(15)).build().unwrap();
    let base = format!("http://{addr}");
    let record = |ok: bool| {
        let _ = if ok { counts.polite_ok.fetch_add(1, Ordering::Relaxed) } else { counts.polite_failed.fetch_add(1, Ordering::Relaxed) };
    };
    while Instant::now() < until {
        let Ok(r) = c.post(format!("{base}/episodes")).send().await else {
            record(false);
            continue;
        };
        let id = r.json::<Value>().await.ok().and_then(|v| v["episode_id"].as_str().map(str::to_string));
        record(id.is_some());
        let Some(id) = id else { continue };
        for o in obs.iter().take(10) {
            let ok = c
                .post(format!("{base}/act"))
                .json(&json!({ "observation": o, "episode_id": id }))
                .send()
                .await
                .is_ok_and(|r| r.status() == 200);
            record(ok);
        }
        record(c.delete(format!("{base}/episodes/{id}")).send().await.is_ok_and(|r| r.status() == 204));
    }
}

/// gRPC: unary calls and whole streams.
async fn polite_grpc(addr: SocketAddr, obs: Arc<Vec<proto::v1::Observation>>, counts: Arc<Counts>, until: Instant) {
    let record = |ok: bool| {
        let _ = if ok { counts.polite_ok.fetch_add(1, Ordering::Relaxed) } else { counts.polite_failed.fetch_add(1, Ordering::Relaxed) };
    };
    while Instant::now() < until {
        let Ok(mut c) = AgentServiceClient::connect(format!("http://{addr}")).await else {
            record(false);
            tokio::time::sleep(Duration::from_millis(200)).await;
            continue;
        };
        for o in obs.iter().take(5) {
            record(c.act(ActRequest { observation: Some(o.clone()), ..Default::default() }).await.is_ok());
        }
        let msgs: Vec<EpisodeMessage> =
            obs.iter().take(10).map(|o| EpisodeMessage { kind: Some(episode_message::Kind::Observation(o.clone())) }).collect();
        match c.run_episode(tokio_stream::iter(msgs)).await {
            Ok(r) => {
                let mut replies = r.into_inner();
                while let Some(r) = replies.next().await {
                    record(r.is_ok());
                }
            }
            Err(_) => record(false),
        }
    }
}

/// The status line of a raw HTTP exchange, or "closed".
async fn raw_http(addr: SocketAddr, request: &[u8], half_close: bool, hold: Duration) -> String {
    let Ok(mut s) = TcpStream::connect(addr).await else { return "refused".into() };
    let _ = s.write_all(request).await;
    if half_close {
        let _ = s.shutdown().await;
    }
    let mut buf = vec![0u8; 256];
    match tokio::time::timeout(hold, s.read(&mut buf)).await {
        Ok(Ok(n)) if n > 0 => String::from_utf8_lossy(&buf[..n]).lines().next().unwrap_or_default().to_string(),
        _ => "closed".into(),
    }
}

/// The grpc-status of a raw HTTP/2 call with `body`, sent whole or left unfinished.
async fn raw_grpc(addr: SocketAddr, body: Vec<u8>, finish: bool, wait: Duration) -> Option<i32> {
    let tcp = TcpStream::connect(addr).await.ok()?;
    let (send, conn) = h2::client::handshake(tcp).await.ok()?;
    tokio::spawn(async move {
        let _ = conn.await;
    });
    let mut send = send.ready().await.ok()?;
    let req = http::Request::post("http://x/gridagent.v1.AgentService/Act")
        .header("content-type", "application/grpc")
        .header("te", "trailers")
        .body(())
        .unwrap();
    let (resp, mut stream) = send.send_request(req, false).ok()?;
    stream.send_data(Bytes::from(body), finish).ok()?;
    let resp = tokio::time::timeout(wait, resp).await.ok()?.ok()?;
    if let Some(s) = resp.headers().get("grpc-status") {
        return s.to_str().ok()?.parse().ok();
    }
    let mut b = resp.into_body();
    while b.data().await.is_some() {}
    b.trailers().await.ok()??.get("grpc-status")?.to_str().ok()?.parse().ok()
}

/// One fault after the other, each a few hundred milliseconds to a few seconds long.
async fn faults(http: SocketAddr, grpc: SocketAddr, obs: Arc<Vec<Value>>, counts: Arc<Counts>, until: Instant) {
    let text = serde_json::to_string(&json!({ "observation": obs[0] })).unwrap();
    let post = |body: &str| {
        format!("POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}", body.len())
            .into_bytes()
    };
    let rho = serde_json::to_string(&obs[0]["rho"]).unwrap();
    let twice = text.replacen("\"rho\":", &format!("\"rho\":{rho},\"rho\":"), 1);
    let mut k = 0usize;
    while Instant::now() < until {
        let bad = |status: &str| status.starts_with("HTTP/1.1 5");
        let server_error = match k % 10 {
            // silent sockets on both ports, dropped when the server closes them
            0 => {
                let socks: Vec<_> = futures_all((0..20).map(|i| TcpStream::connect(if i % 2 == 0 { http } else { grpc })).collect()).await;
                tokio::time::sleep(Duration::from_millis(300)).await;
                drop(socks);
                false
            }
            // a slow body
            1 => bad(&raw_http(
                http,
                b"POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 9000\r\n\r\n{\"observation\": ",
                false,
                Duration::from_secs(3),
            )
            .await),
            // half an HTTP/2 preface
            2 => bad(&raw_http(grpc, &b"PRI * HTTP/2.0\r\n"[..], false, Duration::from_secs(3)).await),
            // an unfinished gRPC message of 300 KB, then one cut short
            3 => {
                let mut m = vec![0u8, 0, 0x3b, 0x8b, 0x80];
                m.resize(5 + 300 * 1024, 0x0a);
                let a = raw_grpc(grpc, m.clone(), false, Duration::from_secs(3)).await;
                let b = raw_grpc(grpc, m, true, Duration::from_secs(3)).await;
                [a, b].iter().any(|c| matches!(c, Some(2) | Some(13)))
            }
            // a duplicated key
            4 => bad(&raw_http(http, &post(&twice), false, Duration::from_secs(3)).await),
            // a complete request, then a half-close
            5 => bad(&raw_http(http, &post(&text), true, Duration::from_secs(3)).await),
            // an oversized body, announced
            6 => bad(&raw_http(
                http,
                format!("POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n", 64 << 20)
                    .as_bytes(),
                false,
                Duration::from_secs(3),
            )
            .await),
            // garbage protobuf
            7 => {
                let mut m = vec![0u8, 0, 0, 0, 64];
                m.extend((0..64).map(|i| (i * 37 + k) as u8));
                matches!(raw_grpc(grpc, m, true, Duration::from_secs(3)).await, Some(2) | Some(13))
            }
            // a stream dropped mid-episode
            8 => {
                if let Ok(mut c) = AgentServiceClient::connect(format!("http://{grpc}")).await {
                    let (tx, rx) = tokio::sync::mpsc::channel::<EpisodeMessage>(2);
                    if let Ok(r) = c.run_episode(tokio_stream::wrappers::ReceiverStream::new(rx)).await {
                        let _ = tx.send(EpisodeMessage { kind: None }).await;
                        drop(r);
                    }
                }
                false
            }
            // a malformed request line
            _ => bad(&raw_http(http, b"GARBAGE\r\n\r\n", false, Duration::from_secs(3)).await),
        };
        counts.faults.fetch_add(1, Ordering::Relaxed);
        if server_error {
            counts.server_errors.fetch_add(1, Ordering::Relaxed);
        }
        k += 1;
    }
}

async fn futures_all<T>(fs: Vec<impl std::future::Future<Output = std::io::Result<T>>>) -> Vec<T> {
    let mut out = Vec::new();
    for f in fs {
        if let Ok(v) = f.await {
            out.push(v);
        }
    }
    out
}

#[tokio::main]
async fn main() {
    let a = Args::parse();
    let spec = grid::EnvSpec::from_dir(gridagent_e2e::data(&a.env)).expect("the env");
    let observations = gridagent_e2e::observations(&a.env, 0, 20);
    let as_json: Arc<Vec<Value>> = Arc::new(observations.iter().map(|o| o.to_grid2op_json(&spec.network, spec.obs_schema)).collect());
    let as_proto: Arc<Vec<proto::v1::Observation>> = Arc::new(observations.iter().map(proto::observation_to_proto).collect());
    let counts = Arc::new(Counts::default());
    let t0 = Instant::now();
    let until = t0 + Duration::from_secs(a.seconds);
    let tasks = vec![
        tokio::spawn(polite_http(a.http, as_json.clone(), counts.clone(), until)),
        tokio::spawn(polite_http(a.http, as_json.clone(), counts.clone(), until)),
        tokio::spawn(polite_grpc(a.grpc, as_proto.clone(), counts.clone(), until)),
        tokio::spawn(polite_grpc(a.grpc, as_proto.clone(), counts.clone(), until)),
        tokio::spawn(faults(a.http, a.grpc, as_json.clone(), counts.clone(), until)),
    ];
    println!("{:>6} {:>9} {:>5} {:>10} {:>8} {:>7}", "t (s)", "RSS (MB)", "fds", "polite ok", "failed", "faults");
    let mut samples = Vec::new();
    let (fds0, rss0) = (open_fds(a.pid), gridagent_e2e::rss_mb(a.pid));
    println!("{:>6} {:>9.1} {:>5} {:>10} {:>8} {:>7}", 0, rss0, fds0, 0, 0, 0);
    while Instant::now() < until {
        tokio::time::sleep(Duration::from_secs(a.sample_every)).await;
        let (t, rss, fds) = (t0.elapsed().as_secs_f64(), gridagent_e2e::rss_mb(a.pid), open_fds(a.pid));
        samples.push((t, rss, fds));
        println!(
            "{t:>6.0} {rss:>9.1} {fds:>5} {:>10} {:>8} {:>7}",
            counts.polite_ok.load(Ordering::Relaxed),
            counts.polite_failed.load(Ordering::Relaxed),
            counts.faults.load(Ordering::Relaxed)
        );
    }
    for t in tasks {
        let _ = t.await;
    }
    // the faults' sockets close within the server's deadlines
    tokio::time::sleep(Duration::from_secs(3)).await;
    let (rss_end, fds_end) = (gridagent_e2e::rss_mb(a.pid), open_fds(a.pid));
    let warm = samples.iter().find(|(t, ..)| *t >= a.warmup * a.seconds as f64).map_or(rss0, |s| s.1);
    let peak = samples.iter().filter(|(t, ..)| *t >= a.warmup * a.seconds as f64).map(|s| s.1).fold(warm, f64::max);
    let growth = peak - warm;
    let (ok, failed, faults, errors) = (
        counts.polite_ok.load(Ordering::Relaxed),
        counts.polite_failed.load(Ordering::Relaxed),
        counts.faults.load(Ordering::Relaxed),
        counts.server_errors.load(Ordering::Relaxed),
    );
    println!(
        "soak {} s: {ok} polite calls answered, {failed} failed; {faults} faults, {errors} server errors; RSS {rss0:.1} MB at start, {warm:.1} after the warm-up, peak {peak:.1} after it (+{growth:.1}), {rss_end:.1} at the end; descriptors {fds0} at start, {fds_end} at the end",
        a.seconds
    );
    let verdict = failed == 0 && errors == 0 && growth <= a.max_growth_mb && fds_end <= fds0 + 16;
    if !verdict {
        eprintln!("soak: FAILED (polite failures {failed}, server errors {errors}, growth {growth:.1} MB of at most {}, descriptors {fds0} -> {fds_end})", a.max_growth_mb);
        std::process::exit(1);
    }
    println!("soak: passed");
}
