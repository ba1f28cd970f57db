//! Memory under gRPC bursts: `--bursts` times, `--calls` concurrent unary `Act` calls (each on
//! its own connection, as many clients would) against a running `grid-agent`, printing the
//! server's resident memory (VmRSS of `--pid`) after each burst.
//!
//! ```text
//! cargo run --release -p gridagent-e2e --example grpc_bursts -- --env l2rpn_wcci_2020 \
//!     --grpc 127.0.0.1:50051 --pid $(pgrep -f "grid-agent serve") --bursts 10 --calls 400
//! ```

use clap::Parser;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::ActRequest;

#[derive(Parser, Debug)]
struct Args {
    /// Bundled env whose first do-nothing observation is sent (must match the served model).
    #[arg(long, default_value = "l2rpn_wcci_2020")]
    env: String,
    #[arg(long, default_value = "127.0.0.1:50051")]
    grpc: String,
    /// The server's process id (its /proc/PID/status is read).
    #[arg(long)]
    pid: u32,
    #[arg(long, default_value_t = 10)]
    bursts: usize,
    #[arg(long, default_value_t = 400)]
    calls: usize,
}

#[tokio::main]
async fn main() {
    let a = Args::parse();
    let obs = gridagent_e2e::observations(&a.env, 0, 0).remove(0);
    let msg = proto::observation_to_proto(&obs);
    println!("before: RSS {:.1} MB", gridagent_e2e::rss_mb(a.pid));
    for b in 1..=a.bursts {
        let t = std::time::Instant::now();
        let calls = (0..a.calls).map(|_| {
            let (addr, m) = (format!("http://{}", a.grpc), msg.clone());
            tokio::spawn(async move {
                let mut c = AgentServiceClient::connect(addr).await.ok()?;
                c.act(ActRequest { observation: Some(m), ..Default::default() }).await.ok().map(|_| ())
            })
        });
        let results = futures_join(calls.collect()).await;
        let ok = results.iter().filter(|r| r.is_some()).count();
        tokio::time::sleep(std::time::Duration::from_millis(500)).await;
        println!("burst {b}: {ok}/{} ok in {:.2} s, RSS {:.1} MB", a.calls, t.elapsed().as_secs_f64(), gridagent_e2e::rss_mb(a.pid));
    }
}

async fn futures_join(handles: Vec<tokio::task::JoinHandle<Option<()>>>) -> Vec<Option<()>> {
    let mut out = Vec::with_capacity(handles.len());
    for h in handles {
        out.push(h.await.ok().flatten());
    }
    out
}
