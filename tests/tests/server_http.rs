//! Every HTTP route and error, against a real server on loopback (reqwest).

use std::time::Duration;

use gridagent_e2e::*;
use serde_json::{json, Value};

fn obs_json(env: &str) -> Value {
    let net = grid::Network::from_env_dir(data(env)).unwrap();
    let spec = grid::EnvSpec::from_dir(data(env)).unwrap();
    observations(env, 0, 0)[0].to_grid2op_json(&net, spec.obs_schema)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn routes_and_errors() {
    let srv = start(Options { models: vec!["rte_case5_example", "l2rpn_case14_sandbox"], max_episodes: 3, ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    assert_eq!(c.get(format!("{base}/healthz")).send().await.unwrap().text().await.unwrap(), "ok");
    let ready: Value = c.get(format!("{base}/readyz")).send().await.unwrap().json().await.unwrap();
    assert_eq!(ready["ready"], true);
    let models: Value = c.get(format!("{base}/v1/models")).send().await.unwrap().json().await.unwrap();
    assert_eq!(models["models"].as_array().unwrap().len(), 2);
    assert_eq!(models["models"][0]["name"], "rte_case5_example");
    let api: Value = c.get(format!("{base}/openapi.json")).send().await.unwrap().json().await.unwrap();
    assert!(api["paths"]["/act"]["post"].is_object());

    // stateless decision on the default model
    let obs = obs_json("rte_case5_example");
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs })).send().await.unwrap();
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    assert!(v["action"].is_object());
    assert!(v["reason"]["kind"].is_string());
    assert!(v["latency_us"].as_u64().is_some());
    assert_eq!(v["episode_id"], Value::Null);
    // the other model by name
    let obs14 = obs_json("l2rpn_case14_sandbox");
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs14, "model": "l2rpn_case14_sandbox" })).send().await.unwrap();
    assert_eq!(r.status(), 200);

    // errors: malformed JSON 400, not an object 400
    let r = c.post(format!("{base}/act")).header("content-type", "application/json").body("{not json").send().await.unwrap();
    assert_eq!(r.status(), 400);
    let e: Value = r.json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("malformed JSON"));
    assert_eq!(c.post(format!("{base}/act")).header("content-type", "application/json").body("[1, 2]").send().await.unwrap().status(), 400);
    // the body is read straight from its bytes, the observation kept raw until the model is known:
    // a syntax error inside it, or text after the object, is still malformed JSON (400); a field
    // of the wrong type is named (400); an observation that is not an object is the model's 422
    let text = json!({ "observation": obs }).to_string();
    for body in [text.replacen("]", ",]", 1), format!("{text} x"), format!("{text}{text}")] {
        let r = c.post(format!("{base}/act")).header("content-type", "application/json").body(body).send().await.unwrap();
        assert_eq!(r.status(), 400);
        assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("malformed JSON"));
    }
    // a number out of f64's range passes the syntax check of the raw observation: still 400
    let r = c
        .post(format!("{base}/act"))
        .header("content-type", "application/json")
        .body(text.replacen("\"rho\":[", "\"rho\":[1e400,", 1))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("malformed JSON"));
    // the fields of an observation as a JSON array: not an object (422), as before
    let keys = ["year", "month", "day", "hour_of_day", "minute_of_hour", "day_of_week", "gen_p"];
    let array = Value::Array(keys.iter().map(|k| obs[*k].clone()).collect());
    assert_eq!(c.post(format!("{base}/act")).json(&json!({ "observation": array })).send().await.unwrap().status(), 422);
    // a key given twice is a 400, whichever reader takes the body (the plain observation is read
    // in the body's pass; a duplicate sends the body to the reader that names the error)
    let o = obs.to_string();
    for body in [
        format!("{{\"observation\": {o}, \"observation\": {o}}}"),
        format!("{{\"model\": \"rte_case5_example\", \"observation\": {o}, \"model\": \"rte_case5_example\"}}"),
    ] {
        let r = c.post(format!("{base}/act")).header("content-type", "application/json").body(body).send().await.unwrap();
        assert_eq!(r.status(), 400);
        assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("duplicated key `"));
    }
    // invalid UTF-8 inside the observation, in a key the server does not read: still 400
    let mut bytes = format!("{{\"observation\": {}, \"note\": \"x\"}}}}", &o[..o.len() - 1]).into_bytes();
    let at = bytes.len() - 4;
    bytes[at] = 0xFF;
    let r = c.post(format!("{base}/act")).header("content-type", "application/json").body(bytes).send().await.unwrap();
    assert_eq!(r.status(), 400);
    assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("malformed JSON"));
    // the model named before or after the observation
    let before = format!("{{\"model\": \"l2rpn_case14_sandbox\", \"observation\": {obs14}}}");
    assert_eq!(c.post(format!("{base}/act")).header("content-type", "application/json").body(before).send().await.unwrap().status(), 200);
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs, "episode_id": 3 })).send().await.unwrap();
    assert_eq!(r.status(), 400);
    assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("field `episode_id`"));
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": 3 })).send().await.unwrap();
    assert_eq!(r.status(), 422);
    assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("expected a JSON object"));
    // a plain Grid2Op text and the same with integers written as 3.0 and booleans as 0 / 1 (the
    // tree reader's forms): the same decision
    let mut loose = obs.clone();
    loose["topo_vect"] = json!(obs["topo_vect"].as_array().unwrap().iter().map(|b| b.as_f64().unwrap()).collect::<Vec<f64>>());
    loose["line_status"] = json!(obs["line_status"].as_array().unwrap().iter().map(|b| b.as_bool().unwrap() as i32).collect::<Vec<i32>>());
    let act = |o: &Value| c.post(format!("{base}/act")).json(&json!({ "observation": o })).send();
    let (a, b): (Value, Value) = (act(&obs).await.unwrap().json().await.unwrap(), act(&loose).await.unwrap().json().await.unwrap());
    assert_eq!((&a["action"], &a["reason"]["kind"]), (&b["action"], &b["reason"]["kind"]), "{a} / {b}");
    // an observation of another grid: 422 naming the field
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs14 })).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let e: Value = r.json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("`gen_p`") || e["error"].as_str().unwrap().contains("values, the grid needs"), "{e}");
    // non-finite values and topology out of range: 422 naming the field
    let mut bad = obs.clone();
    bad["rho"][0] = json!("NaN");
    let e: Value = c.post(format!("{base}/act")).json(&json!({ "observation": bad })).send().await.unwrap().json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("`rho`"), "{e}");
    let mut bad = obs.clone();
    bad["topo_vect"][3] = json!(3);
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": bad })).send().await.unwrap();
    assert_eq!(r.status(), 422);
    assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("`topo_vect`"));
    let mut bad = obs.clone();
    bad.as_object_mut().unwrap().remove("line_status");
    assert_eq!(c.post(format!("{base}/act")).json(&json!({ "observation": bad })).send().await.unwrap().status(), 422);
    assert_eq!(c.post(format!("{base}/act")).json(&json!({})).send().await.unwrap().status(), 422);
    // unknown model: 422 naming the field
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs, "model": "nope" })).send().await.unwrap();
    assert_eq!(r.status(), 422);
    assert!(r.json::<Value>().await.unwrap()["error"].as_str().unwrap().contains("`model`"));
    // unknown episode: 404
    assert_eq!(
        c.post(format!("{base}/act")).json(&json!({ "observation": obs, "episode_id": "nope" })).send().await.unwrap().status(),
        404
    );
    assert_eq!(c.delete(format!("{base}/episodes/nope")).send().await.unwrap().status(), 404);
    assert_eq!(c.get(format!("{base}/nope")).send().await.unwrap().status(), 404);

    // episodes: create, use, delete; the cap gives 429
    let mut ids = Vec::new();
    for _ in 0..3 {
        let r = c.post(format!("{base}/episodes")).send().await.unwrap();
        assert_eq!(r.status(), 201);
        ids.push(r.json::<Value>().await.unwrap()["episode_id"].as_str().unwrap().to_string());
    }
    let r = c.post(format!("{base}/episodes")).send().await.unwrap();
    assert_eq!(r.status(), 429);
    assert_eq!(r.json::<Value>().await.unwrap()["kind"], "too_many_episodes");
    let v: Value = c
        .post(format!("{base}/act"))
        .json(&json!({ "observation": obs, "episode_id": ids[0] }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(v["episode_id"], ids[0].as_str());
    // an episode of one model cannot take another model's name
    assert_eq!(
        c.post(format!("{base}/act"))
            .json(&json!({ "observation": obs, "episode_id": ids[0], "model": "l2rpn_case14_sandbox" }))
            .send()
            .await
            .unwrap()
            .status(),
        400
    );
    for id in &ids {
        assert_eq!(c.delete(format!("{base}/episodes/{id}")).send().await.unwrap().status(), 204);
    }
    // an episode for an unknown model: 422
    assert_eq!(c.post(format!("{base}/episodes")).json(&json!({ "model": "nope" })).send().await.unwrap().status(), 422);

    // metrics count all of this, unrouted requests too
    let _ = c.get(format!("{base}/no/such/route")).send().await.unwrap();
    let m = c.get(format!("{base}/metrics")).send().await.unwrap().text().await.unwrap();
    for needle in [
        "gridagent_requests_total",
        "gridagent_request_duration_seconds_bucket",
        "gridagent_active_episodes 0",
        "gridagent_actions_total",
        "gridagent_errors_total",
        "status=\"422\"",
        "status=\"429\"",
        "route=\"/act\",status=\"200\"",
        "route=\"unrouted\",status=\"404\"",
    ] {
        assert!(m.contains(needle), "metrics lack {needle}:\n{m}");
    }
    // the server still serves after all these errors
    assert_eq!(c.post(format!("{base}/act")).json(&json!({ "observation": obs })).send().await.unwrap().status(), 200);
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_episodes_expire() {
    let srv = start(Options { ttl: Duration::from_millis(300), ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let id =
        c.post(format!("{base}/episodes")).send().await.unwrap().json::<Value>().await.unwrap()["episode_id"].as_str().unwrap().to_string();
    assert_eq!(srv.service.active_episodes(), 1);
    tokio::time::sleep(Duration::from_millis(1200)).await;
    assert_eq!(srv.service.active_episodes(), 0);
    let obs = obs_json("rte_case5_example");
    assert_eq!(c.post(format!("{base}/act")).json(&json!({ "observation": obs, "episode_id": id })).send().await.unwrap().status(), 404);
    srv.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_bodies_are_refused() {
    let srv = start(Options { body_limit: 16 << 10, ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let big = "x".repeat(48 << 10);
    let r = reqwest::Client::new().post(format!("{base}/act")).header("content-type", "application/json").body(big).send().await.unwrap();
    assert_eq!(r.status(), 413);
    let e: Value = r.json().await.unwrap();
    assert_eq!(e["kind"], "body_too_large", "413 is JSON: {e}");
    srv.shutdown().await.unwrap();
}

/// `--body-limit` above axum's 2 MiB default is the limit (a 3 MiB body used to get a text 413).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_body_limit_is_the_configured_one_above_axums_default() {
    let srv = start(Options { body_limit: 8 << 20, ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let mut obs = obs_json("rte_case5_example");
    // a valid request padded to 3 MiB with a field the server ignores
    obs["padding"] = json!("x".repeat(3 << 20));
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs })).send().await.unwrap();
    assert_eq!(r.status(), 200, "{}", r.text().await.unwrap());
    srv.shutdown().await.unwrap();
}

/// Errors are JSON whoever answers them, POST needs a JSON content type, and what a client
/// sent is never echoed back whole.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn errors_are_json_and_inputs_are_bounded() {
    let srv = start(Options::default()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let obs = obs_json("rte_case5_example");
    // 405 from the router
    let r = c.get(format!("{base}/act")).send().await.unwrap();
    assert_eq!(r.status(), 405);
    assert_eq!(r.json::<Value>().await.unwrap()["kind"], "method_not_allowed");
    // 415: a text/plain or form body (what a web page can send without a CORS preflight)
    for ct in ["text/plain", "application/x-www-form-urlencoded"] {
        let r =
            c.post(format!("{base}/act")).header("content-type", ct).body(json!({ "observation": obs }).to_string()).send().await.unwrap();
        assert_eq!(r.status(), 415, "{ct}");
        assert_eq!(r.json::<Value>().await.unwrap()["kind"], "unsupported_media_type");
    }
    let r = c.post(format!("{base}/act")).body(json!({ "observation": obs }).to_string()).send().await.unwrap();
    assert_eq!(r.status(), 415, "no content type");
    let r = c
        .post(format!("{base}/act"))
        .header("content-type", "application/json; charset=utf-8")
        .body(json!({ "observation": obs }).to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200, "a charset parameter is fine");
    // POST /episodes takes an object or nothing
    for body in ["[null, null]", "42", "\"abc\""] {
        let r = c.post(format!("{base}/episodes")).header("content-type", "application/json").body(body).send().await.unwrap();
        assert_eq!(r.status(), 400, "{body}");
    }
    assert_eq!(c.post(format!("{base}/episodes")).header("content-type", "application/json").send().await.unwrap().status(), 201);
    // a 1 MB episode id is not echoed back
    let long = "e".repeat(1 << 20);
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs, "episode_id": long })).send().await.unwrap();
    assert_eq!(r.status(), 404);
    let text = r.text().await.unwrap();
    assert!(text.len() < 512, "{} bytes", text.len());
    let r = c.delete(format!("{base}/episodes/{}", "d".repeat(10_000))).send().await.unwrap();
    assert_eq!(r.status(), 404);
    assert!(r.text().await.unwrap().len() < 512);
    // the models list names env folders, not the server's paths
    let models: Value = c.get(format!("{base}/v1/models")).send().await.unwrap().json().await.unwrap();
    assert_eq!(models["models"][0]["env"], "rte_case5_example");
    srv.shutdown().await.unwrap();
}

/// Values no grid produces are refused with the field named (they used to reach the agent:
/// `delta_time` 1e15 panicked in the time arithmetic and poisoned the episode).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn out_of_range_values_are_refused_and_an_episode_survives_a_bad_request() {
    let srv = start(Options { kind: agent::AgentKind::Greedy, ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let obs = obs_json("rte_case5_example");
    let id = c.post(format!("{base}/episodes")).json(&json!({})).send().await.unwrap().json::<Value>().await.unwrap()["episode_id"]
        .as_str()
        .unwrap()
        .to_string();
    for (field, value) in [
        ("delta_time", json!([1e15])),
        ("delta_time", json!([-1e15])),
        ("delta_time", json!([0.0])),
        ("month", json!([13])),
        ("hour_of_day", json!([99])),
        ("minute_of_hour", json!([-1])),
        ("day_of_week", json!([7])),
        ("rho", json!(vec![1e308; obs["rho"].as_array().unwrap().len()])),
        ("rho", json!(vec![-5.0; obs["rho"].as_array().unwrap().len()])),
        ("time_before_cooldown_sub", json!(vec![-3; obs["time_before_cooldown_sub"].as_array().unwrap().len()])),
        ("time_before_cooldown_line", json!(vec![-1; obs["time_before_cooldown_line"].as_array().unwrap().len()])),
        ("time_next_maintenance", json!(vec![-2; obs["time_next_maintenance"].as_array().unwrap().len()])),
        // values no grid produces, though finite (issue 36): a voltage of -1e300, a negative
        // current, a step before the first or after the last, 31 April
        ("gen_v", json!(vec![-1e300; obs["gen_v"].as_array().unwrap().len()])),
        ("a_or", json!(vec![-1.0; obs["a_or"].as_array().unwrap().len()])),
        ("current_step", json!([-1])),
        ("current_step", json!([obs["max_step"][0].as_i64().unwrap() + 1])),
    ] {
        let mut bad = obs.clone();
        bad[field] = value.clone();
        let r = c.post(format!("{base}/act")).json(&json!({ "observation": bad, "episode_id": id })).send().await.unwrap();
        assert_eq!(r.status(), 422, "{field} = {value}");
        let e: Value = r.json().await.unwrap();
        assert!(e["error"].as_str().unwrap().contains(field), "{field}: {e}");
        // the episode goes on
        let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs, "episode_id": id })).send().await.unwrap();
        assert_eq!(r.status(), 200, "after {field} = {value}");
    }
    let mut bad = obs.clone();
    bad["month"] = json!([4]);
    bad["day"] = json!([31]);
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": bad, "episode_id": id })).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let e: Value = r.json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("`day`") && e["error"].as_str().unwrap().contains("not a date"), "{e}");
    srv.shutdown().await.unwrap();
}

/// A hazard state of a do-nothing run of case5 (the search agents simulate there), with its
/// horizon-1 forecast.
fn hazard_state() -> (std::sync::Arc<grid::EnvSpec>, grid::Observation) {
    let spec = std::sync::Arc::new(grid::EnvSpec::from_dir(data("rte_case5_example")).unwrap());
    let mut env = grid::Env::new(spec.clone());
    env.reset(&grid::ResetOptions::default()).unwrap();
    while env.observation().max_rho() < 0.95 {
        assert!(!env.step(&grid::Action::do_nothing()).done, "no hazard before the end");
    }
    let obs = env.observation().clone();
    assert!(obs.forecast.is_some(), "case5 has forecasts");
    (spec, obs)
}

/// `forecast` in POST /act is checked like the observation, and a search agent simulates with
/// it exactly as the same agent in process does with the environment's forecast.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forecast_is_validated_and_simulated_with() {
    let srv = start(Options { kind: agent::AgentKind::Greedy, ..Options::default() }).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let (spec, obs) = hazard_state();
    let net = spec.network.clone();
    let obs_json = obs.to_grid2op_json(&net, spec.obs_schema);
    let forecast = grid::forecast_to_json(&net, obs.forecast.as_ref().unwrap());

    let plain: Value = c.post(format!("{base}/act")).json(&json!({ "observation": obs_json })).send().await.unwrap().json().await.unwrap();
    assert_eq!(plain["reason"]["forecast"], false, "{plain}");
    let with: Value = c
        .post(format!("{base}/act"))
        .json(&json!({ "observation": obs_json, "forecast": forecast }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(with["reason"]["forecast"], true, "{with}");
    let (a, b) = (plain["reason"]["simulated_max_rho"].as_f64().unwrap(), with["reason"]["simulated_max_rho"].as_f64().unwrap());
    assert_ne!(a, b, "the forecast changes what is simulated");

    // the same agent in process, on the same observation with the environment's forecast
    let mut seen = grid::Observation::from_grid2op_json(&net, &obs_json).unwrap();
    seen.forecast = Some(grid::forecast_from_json(&net, &forecast).unwrap());
    let mut greedy = agent::make_agent(agent::AgentKind::Greedy, &agent::GridContext::of(&spec), None).unwrap();
    let d = greedy.act(&seen).unwrap();
    assert_eq!(Some(b), d.reason.simulated_max_rho, "served vs in-process simulated max rho");
    assert_eq!(with["action"], serde_json::to_value(d.action.to_grid2op_dict(&net)).unwrap());

    // refused like an observation: 422 naming the field
    let mut bad = forecast.clone();
    bad["load_p"] = json!([1.0]);
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs_json, "forecast": bad })).send().await.unwrap();
    assert_eq!(r.status(), 422);
    let e: Value = r.json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("forecast.load_p"), "{e}");
    let r = c.post(format!("{base}/act")).json(&json!({ "observation": obs_json, "forecast": [1, 2] })).send().await.unwrap();
    assert_eq!(r.status(), 422);
    // null is "no forecast"
    let r: Value = c
        .post(format!("{base}/act"))
        .json(&json!({ "observation": obs_json, "forecast": null }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(r["reason"]["forecast"], false);
    srv.shutdown().await.unwrap();
}

/// A raw HTTP/1.1 exchange: `request` written (then the write side shut when `half_close`),
/// the answer read until the server closes or 5 s pass.
async fn raw(addr: std::net::SocketAddr, request: &[u8], half_close: bool) -> String {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(request).await.unwrap();
    if half_close {
        s.shutdown().await.unwrap();
    }
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let _ = tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            match s.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    got.extend_from_slice(&buf[..n]);
                    if !half_close && got.windows(4).any(|w| w == b"\r\n\r\n") && got.ends_with(b"}") {
                        break;
                    }
                }
            }
        }
    })
    .await;
    String::from_utf8_lossy(&got).into_owned()
}

fn post(body: &str) -> Vec<u8> {
    format!("POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}", body.len()).into_bytes()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_request_reader_refuses_duplicated_keys_empty_and_cut_short_bodies_and_answers_a_half_close() {
    let srv = start(Options::default()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = reqwest::Client::new();
    let obs = obs_json("rte_case5_example");
    let text = serde_json::to_string(&json!({ "observation": obs })).unwrap();
    let send = |body: String| c.post(format!("{base}/act")).header("content-type", "application/json").body(body).send();
    // a duplicated key inside the observation (the typed reader used to keep the last one)
    let rho = serde_json::to_string(&obs["rho"]).unwrap();
    let twice = text.replacen("\"rho\":", &format!("\"rho\":{rho},\"rho\":"), 1);
    assert_ne!(twice, text);
    let r = send(twice).await.unwrap();
    assert_eq!(r.status(), 400);
    let e: Value = r.json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("duplicated key `observation.rho`"), "{e}");
    // at the top level, and inside the forecast
    let r =
        send(format!("{{\"observation\": {}, \"model\": \"a\", \"model\": \"b\"}}", serde_json::to_string(&obs).unwrap())).await.unwrap();
    assert_eq!(r.status(), 400);
    let r = send(format!(
        "{{\"observation\": {}, \"forecast\": {{\"load_p\": [[1]], \"load_p\": [[2]]}}}}",
        serde_json::to_string(&obs).unwrap()
    ))
    .await
    .unwrap();
    assert_eq!(r.status(), 400);
    let e: Value = r.json().await.unwrap();
    assert!(e["error"].as_str().unwrap().contains("duplicated key `forecast.load_p`"), "{e}");
    // an empty body: 400, as malformed JSON
    for empty in ["", "  \n"] {
        let r = send(empty.to_string()).await.unwrap();
        assert_eq!(r.status(), 400, "{empty:?}");
        assert_eq!(r.json::<Value>().await.unwrap()["kind"], "bad_request");
    }
    // a body cut short (the client shuts its side), and a bad chunk size: 400, not 413
    let cut = b"POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 5000\r\n\r\n{\"observation\": ";
    let answer = raw(srv.http_addr, cut, true).await;
    assert!(answer.starts_with("HTTP/1.1 400"), "{answer}");
    assert!(answer.contains("cut short"), "{answer}");
    let chunked =
        b"POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n{}\r\n0\r\n\r\n";
    let answer = raw(srv.http_addr, chunked, false).await;
    assert!(answer.starts_with("HTTP/1.1 400"), "{answer}");
    // a complete request, then a half-close: answered
    let answer = raw(srv.http_addr, &post(&text), true).await;
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
    assert!(answer.contains("\"action\""), "{answer}");
    // and a body announced over the limit is still a 413 (answered before the body is sent:
    // a client still writing it could meet a closed socket, so none is written)
    let head = format!("POST /act HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n", 5 << 20);
    let answer = raw(srv.http_addr, head.as_bytes(), false).await;
    assert!(answer.starts_with("HTTP/1.1 413"), "{answer}");
    srv.shutdown().await.unwrap();
}
