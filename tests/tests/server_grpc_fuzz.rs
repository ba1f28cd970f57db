//! A structured fuzz of the gRPC surface, as schemathesis does for HTTP: valid requests with
//! one field mutated at a time (wrong sizes, NaN, infinities, extremes, random strings, a
//! forecast of any shape), and the encoded bytes themselves mutated (flips, cuts, insertions,
//! random bytes), over a real connection to `Act` and `RunEpisode`. No call may end INTERNAL or
//! UNKNOWN, the server must not fall over, and a normal call is served at the end.
//! `GRIDAGENT_FUZZ_CASES` sets the number of cases of each kind (default 400);
//! `GRIDAGENT_FUZZ_DEBUG` prints the message of every raw answer.

mod common;

use bytes::Bytes;
use common::*;
use gridagent_e2e::*;
use prost::Message;
use proto::v1::agent_service_client::AgentServiceClient;
use proto::v1::{episode_message, ActRequest, EpisodeMessage, EpisodeStart, Forecast, Observation};
use tokio_stream::StreamExt;

/// xorshift64*: deterministic cases without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn float(&mut self) -> f64 {
        const SPECIAL: [f64; 10] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, f64::MIN, -1e300, 0.0, -0.0, 1e-308, -1.0];
        if self.below(2) == 0 {
            SPECIAL[self.below(SPECIAL.len())]
        } else {
            f64::from_bits(self.next())
        }
    }
    fn int(&mut self) -> i32 {
        const SPECIAL: [i32; 7] = [i32::MIN, i32::MAX, -1, 0, 1, 2, 3];
        if self.below(2) == 0 {
            SPECIAL[self.below(SPECIAL.len())]
        } else {
            self.next() as i32
        }
    }
    fn string(&mut self) -> String {
        let n = [0, 1, 8, 64, 300, 5000][self.below(6)];
        (0..n).map(|_| char::from_u32(self.below(0x3000) as u32).unwrap_or('x')).collect()
    }
}

fn mutate_floats(rng: &mut Rng, v: &mut Vec<f64>) {
    match rng.below(4) {
        0 => v.clear(),
        1 => v.truncate(rng.below(v.len() + 1)),
        2 => v.extend((0..1 + rng.below(40)).map(|_| rng.float())),
        _ => {
            if !v.is_empty() {
                let i = rng.below(v.len());
                v[i] = rng.float();
            }
        }
    }
}

fn mutate_ints(rng: &mut Rng, v: &mut Vec<i32>) {
    match rng.below(4) {
        0 => v.clear(),
        1 => v.truncate(rng.below(v.len() + 1)),
        2 => v.extend((0..1 + rng.below(40)).map(|_| rng.int())),
        _ => {
            if !v.is_empty() {
                let i = rng.below(v.len());
                v[i] = rng.int();
            }
        }
    }
}

/// One field of `o` changed.
fn mutate(rng: &mut Rng, o: &mut Observation) {
    let floats: [&mut Vec<f64>; 25] = [
        &mut o.gen_p,
        &mut o.gen_q,
        &mut o.gen_v,
        &mut o.load_p,
        &mut o.load_q,
        &mut o.load_v,
        &mut o.p_or,
        &mut o.q_or,
        &mut o.v_or,
        &mut o.a_or,
        &mut o.p_ex,
        &mut o.q_ex,
        &mut o.v_ex,
        &mut o.a_ex,
        &mut o.rho,
        &mut o.target_dispatch,
        &mut o.actual_dispatch,
        &mut o.thermal_limit,
        &mut o.theta_or,
        &mut o.theta_ex,
        &mut o.gen_theta,
        &mut o.load_theta,
        &mut o.gen_p_delta,
        &mut o.storage_charge,
        &mut o.storage_theta,
    ];
    let k = rng.below(floats.len() + 16);
    if k < floats.len() {
        let field = floats.into_iter().nth(k).unwrap();
        return mutate_floats(rng, field);
    }
    match k - 25 {
        0 => mutate_ints(rng, &mut o.topo_vect),
        1 => mutate_ints(rng, &mut o.timestep_overflow),
        2 => mutate_ints(rng, &mut o.time_before_cooldown_line),
        3 => mutate_ints(rng, &mut o.time_before_cooldown_sub),
        4 => mutate_ints(rng, &mut o.time_next_maintenance),
        5 => mutate_ints(rng, &mut o.duration_next_maintenance),
        6 => mutate_ints(rng, &mut o.timestep_protection_engaged),
        7 => o.line_status.truncate(rng.below(o.line_status.len() + 1)),
        8 => o.year = rng.int(),
        9 => o.month = rng.int(),
        10 => o.day = rng.int(),
        11 => (o.hour_of_day, o.minute_of_hour, o.day_of_week) = (rng.int(), rng.int(), rng.int()),
        12 => (o.current_step, o.max_step) = (rng.int(), rng.int()),
        13 => o.delta_time = rng.float(),
        14 => {
            let mut f = || (0..rng.below(12)).map(|_| 1.0).collect::<Vec<f64>>();
            o.forecast = Some(Forecast { load_p: f(), load_q: f(), prod_p: f(), prod_v: f() });
        }
        _ => {
            let mut f = o.forecast.take().unwrap_or_default();
            mutate_floats(rng, &mut f.load_p);
            o.forecast = Some(f);
        }
    }
}

fn assert_not_a_server_error(case: &str, r: Result<tonic::Code, String>) {
    match r {
        Ok(code) => assert!(!matches!(code, tonic::Code::Internal | tonic::Code::Unknown), "{case}: {code:?}"),
        Err(e) => panic!("{case}: the call failed at the transport: {e}"),
    }
}

fn cases() -> usize {
    std::env::var("GRIDAGENT_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(400)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutated_messages_never_get_a_server_error() {
    let srv = start(Options { models: vec!["rte_case5_example", "l2rpn_case14_sandbox"], ..Options::default() }).await;
    let ch = tonic::transport::Channel::from_shared(format!("http://{}", srv.grpc_addr)).unwrap().connect().await.unwrap();
    let mut client = AgentServiceClient::new(ch);
    let valid = proto::observation_to_proto(&observations("rte_case5_example", 0, 0).remove(0));
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut codes = std::collections::BTreeMap::<String, usize>::new();
    for i in 0..cases() {
        let mut obs = valid.clone();
        for _ in 0..1 + rng.below(3) {
            mutate(&mut rng, &mut obs);
        }
        let (model, episode_id) = match rng.below(6) {
            0 => (rng.string(), String::new()),
            1 => (String::new(), rng.string()),
            2 => ("l2rpn_case14_sandbox".to_string(), String::new()),
            _ => (String::new(), String::new()),
        };
        let r = client.act(ActRequest { observation: Some(obs.clone()), model, episode_id }).await;
        let code = r.as_ref().map_or_else(|s| s.code(), |_| tonic::Code::Ok);
        *codes.entry(format!("{code:?}")).or_default() += 1;
        assert_not_a_server_error(&format!("Act case {i}"), Ok(code));
        // every tenth case also as a stream: a start (perhaps of a bad model), then two observations
        if i % 10 == 0 {
            let start = EpisodeMessage {
                kind: Some(episode_message::Kind::Start(EpisodeStart {
                    model: if rng.below(2) == 0 { rng.string() } else { String::new() },
                })),
            };
            let o = EpisodeMessage { kind: Some(episode_message::Kind::Observation(obs)) };
            let empty = EpisodeMessage { kind: None };
            let msgs = match rng.below(3) {
                0 => vec![start, o.clone(), o],
                1 => vec![o.clone(), empty, o],
                _ => vec![o.clone(), start, o],
            };
            let mut replies = client.run_episode(tokio_stream::iter(msgs)).await.unwrap().into_inner();
            while let Some(r) = replies.next().await {
                if let Err(s) = r {
                    assert_not_a_server_error(&format!("RunEpisode case {i}"), Ok(s.code()));
                }
            }
        }
    }
    eprintln!("{} structured Act cases: {codes:?}", cases());
    assert!(codes.get("Ok").copied().unwrap_or(0) > 0 && codes.get("InvalidArgument").copied().unwrap_or(0) > 0, "{codes:?}");
    let answer = client.act(ActRequest { observation: Some(valid), ..Default::default() }).await.unwrap().into_inner();
    assert!(answer.action.is_some(), "served after the fuzz");
    srv.shutdown().await.unwrap();
}

/// The grpc-status of a raw call, or how the transport failed.
async fn raw_call(send: &mut h2::client::SendRequest<Bytes>, path: &str, body: Vec<u8>) -> Result<tonic::Code, String> {
    let (resp, mut stream) = send.send_request(grpc_call(path), false).map_err(|e| e.to_string())?;
    stream.send_data(Bytes::from(body), true).map_err(|e| e.to_string())?;
    let end = grpc_end(resp).await?;
    if std::env::var_os("GRIDAGENT_FUZZ_DEBUG").is_some() {
        eprintln!("{:?}", end.message);
    }
    Ok(end.status)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutated_bytes_never_get_a_server_error() {
    let srv = start(Options::default()).await;
    let valid = ActRequest {
        observation: Some(proto::observation_to_proto(&observations("rte_case5_example", 0, 0).remove(0))),
        ..Default::default()
    }
    .encode_to_vec();
    let stream_valid = EpisodeMessage {
        kind: Some(episode_message::Kind::Observation(proto::observation_to_proto(&observations("rte_case5_example", 0, 0).remove(0)))),
    }
    .encode_to_vec();
    let mut rng = Rng(0x0123_4567_89ab_cdef);
    let mut send = h2_client(srv.grpc_addr).await;
    let mut codes = std::collections::BTreeMap::<String, usize>::new();
    for i in 0..cases() {
        let (path, base) =
            if i % 4 == 0 { ("/gridagent.v1.AgentService/RunEpisode", &stream_valid) } else { ("/gridagent.v1.AgentService/Act", &valid) };
        let mut msg = base.clone();
        match rng.below(5) {
            0 => {
                for _ in 0..1 + rng.below(8) {
                    let j = rng.below(msg.len());
                    msg[j] ^= 1 << rng.below(8);
                }
            }
            1 => msg.truncate(rng.below(msg.len())),
            2 => {
                let j = rng.below(msg.len());
                let junk: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
                msg.splice(j..j, junk);
            }
            3 => msg = (0..rng.below(512)).map(|_| rng.next() as u8).collect(),
            _ => {
                let j = rng.below(msg.len());
                msg[j] = [0x00, 0x7f, 0x80, 0xff][rng.below(4)];
            }
        }
        // the gRPC frame: mostly right, sometimes a compressed flag or a length that lies
        let mut frame = vec![if rng.below(20) == 0 { 1 } else { 0 }];
        let len = match rng.below(10) {
            0 => msg.len() as u32 + 1 + rng.below(100) as u32,
            1 => (msg.len() as u32).saturating_sub(1),
            _ => msg.len() as u32,
        };
        frame.extend_from_slice(&len.to_be_bytes());
        frame.extend_from_slice(&msg);
        let r = raw_call(&mut send, path, frame).await;
        if let Ok(c) = &r {
            *codes.entry(format!("{c:?}")).or_default() += 1;
        }
        assert_not_a_server_error(&format!("bytes case {i} on {path}"), r);
        send = send.ready().await.expect("the connection stays up");
    }
    eprintln!("{} byte-level cases: {codes:?}", cases());
    let ch = tonic::transport::Channel::from_shared(format!("http://{}", srv.grpc_addr)).unwrap().connect().await.unwrap();
    let answer = AgentServiceClient::new(ch).act(ActRequest::decode(valid.as_slice()).unwrap()).await.unwrap().into_inner();
    assert!(answer.action.is_some(), "served after the fuzz");
    srv.shutdown().await.unwrap();
}
