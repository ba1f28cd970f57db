//! The real `grid-agent` binary: SIGTERM stops it gracefully, letting an open gRPC stream
//! finish; bad start-up arguments end with a one-line error and exit code 2.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, EpisodeMessage};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn arg(p: PathBuf) -> String {
    p.to_str().unwrap().to_string()
}

/// `grid-agent serve` of the case5 test policy on free loopback ports, with `extra` flags;
/// returns the process and its first stdout line (where it says its addresses).
fn serve(extra: &[String]) -> (std::process::Child, String) {
    serve_http_on("127.0.0.1:0", extra)
}

/// The same with HTTP on `http` (gRPC on loopback), without any API key from the environment.
fn serve_http_on(http: &str, extra: &[String]) -> (std::process::Child, String) {
    let model = root().join("agent/tests/fixtures/test_policy_rte_case5_example");
    let mut child = Command::new(env!("CARGO_BIN_EXE_grid-agent"))
        .args(["serve", "--model", &arg(model), "--data-dir", &arg(root().join("data")), "--http", http, "--grpc", "127.0.0.1:0"])
        .args(extra)
        .env_remove("GRIDAGENT_API_KEY")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    (child, line)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_lets_open_streams_finish() {
    let (mut child, line) = serve(&[]);
    // "grid-agent: HTTP on http://A, gRPC on http://B"
    let grpc = line.trim().rsplit("gRPC on ").next().unwrap().to_string();
    let http = line.split("HTTP on http://").nth(1).unwrap().split(',').next().unwrap().to_string();
    // the container health check
    let hc = Command::new(env!("CARGO_BIN_EXE_grid-agent")).args(["healthcheck", "--http", &http]).output().unwrap();
    assert!(hc.status.success(), "{}", String::from_utf8_lossy(&hc.stderr));
    let spec = grid::EnvSpec::from_dir(root().join("data/rte_case5_example")).unwrap();
    let mut env = grid::Env::new(std::sync::Arc::new(spec));
    let obs = env.reset(&grid::ResetOptions::default()).unwrap().clone();

    let mut client = AgentServiceClient::connect(grpc).await.unwrap();
    let (tx, rx) = mpsc::channel(4);
    let mut answers = client.run_episode(ReceiverStream::new(rx)).await.unwrap().into_inner();
    let msg = || EpisodeMessage { kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(&obs))) };
    tx.send(msg()).await.unwrap();
    answers.next().await.unwrap().unwrap();

    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    tokio::time::sleep(Duration::from_millis(300)).await;
    // still answering the open stream
    tx.send(msg()).await.unwrap();
    answers.next().await.unwrap().expect("the open stream is served during shutdown");
    assert!(child.try_wait().unwrap().is_none(), "the server waits for the open stream");
    drop(tx);
    assert!(answers.next().await.is_none());
    let mut status = None;
    for _ in 0..100 {
        if let Some(s) = child.try_wait().unwrap() {
            status = Some(s);
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let status = status.expect("the server exits once the stream is done");
    assert!(status.success(), "{status:?}");
}

#[test]
fn bad_arguments_give_one_line_and_exit_code_2() {
    for (args, needle) in [
        (vec!["serve", "--model", "/nonexistent/model"], "/nonexistent/model"),
        (vec!["serve", "--agent", "genius"], "unknown agent"),
        (vec!["serve", "--agent", "greedy", "--env", "/nonexistent/env"], "/nonexistent/env"),
        (vec!["serve", "--tls-cert", "/nonexistent/cert.pem", "--tls-key", "/nonexistent/key.pem"], "/nonexistent/cert.pem"),
        // nothing listens on port 9 of loopback
        (vec!["healthcheck", "--http", "127.0.0.1:9"], "refused"),
        // an address others can reach, and no key
        (vec!["serve", "--http", "0.0.0.0:0", "--grpc", "127.0.0.1:0"], "--allow-open"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_grid-agent"))
            .args(&args)
            .current_dir(root())
            .env_remove("GRIDAGENT_API_KEY")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("");
        assert!(last.starts_with("error: ") && last.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn an_open_address_others_can_reach_is_served_only_when_asked_for() {
    let (mut child, line) = serve_http_on("0.0.0.0:0", &["--allow-open".into()]);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(line.contains("HTTP on http://0.0.0.0:"), "{line}");
}

#[test]
fn the_healthcheck_speaks_tls_to_a_tls_server() {
    let tls = root().join("tests/fixtures/tls");
    let (mut child, line) = serve(&["--tls-cert".into(), arg(tls.join("cert.pem")), "--tls-key".into(), arg(tls.join("key.pem"))]);
    let http = line.split("HTTP on https://").nth(1).unwrap_or_else(|| panic!("{line}")).split(',').next().unwrap().to_string();
    let tls_check = Command::new(env!("CARGO_BIN_EXE_grid-agent"))
        .args(["healthcheck", "--http", &http, "--tls-cert", &arg(tls.join("ca.pem"))])
        .output()
        .unwrap();
    let plain_check = Command::new(env!("CARGO_BIN_EXE_grid-agent")).args(["healthcheck", "--http", &http]).output().unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert!(tls_check.status.success(), "{}", String::from_utf8_lossy(&tls_check.stderr));
    assert_eq!(plain_check.status.code(), Some(2), "plain text to a TLS port fails");
}
