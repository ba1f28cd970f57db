//! The Python packages as a user installs them: `pip install ./clients/python` and the wheel of
//! the bindings (`maturin build`), in a clean venv that scripts/test.sh makes
//! (`GRIDAGENT_PKG_PYTHON`, default target/pkg-venv/bin/python). The client's agent plays an
//! episode in Grid2Op's own `Runner` against a server on loopback; the bindings play do-nothing
//! steps. Both must come from the venv's site-packages, not from the source tree.

use std::process::Command;

use gridagent_e2e::*;

fn pkg_python() -> String {
    let py = std::env::var("GRIDAGENT_PKG_PYTHON").unwrap_or_else(|_| root().join("target/pkg-venv/bin/python").display().to_string());
    let ok = Command::new(&py)
        .args(["-c", "import gridagent_client, gridagent_py, grid2op"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(ok, "{py} cannot import the installed packages: run scripts/test.sh, which builds that venv (or set GRIDAGENT_PKG_PYTHON)");
    py
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn installed_client_plays_in_grid2ops_runner_and_the_wheel_imports() {
    let py = pkg_python();
    let srv = start(Options { kind: agent::AgentKind::Greedy, ..Options::default() }).await;
    let url = format!("http://{}", srv.http_addr);
    let env = data("rte_case5_example");
    // run from a folder outside the source tree, so that nothing but the venv can be imported
    let cwd = std::env::temp_dir();
    let script = root().join("tests/python/packages_check.py");
    let args = vec![
        script.display().to_string(),
        "--url".into(),
        url,
        "--env".into(),
        env.display().to_string(),
        "--max-steps".into(),
        "100".into(),
    ];
    let out = tokio::task::spawn_blocking(move || Command::new(py).args(&args).current_dir(cwd).env_remove("PYTHONPATH").output().unwrap())
        .await
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "packages_check.py failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    for module in ["client_module", "bindings_module"] {
        let path = r[module].as_str().unwrap();
        assert!(path.contains("site-packages"), "{module} imported from {path}, not from the venv");
    }
    assert!(r["runner_steps"].as_u64().unwrap() >= 50, "the Runner's episode ended early: {r}");
    assert_eq!(r["bindings_steps"].as_u64().unwrap(), 100, "{r}");
    assert_eq!(r["gym_steps"].as_u64().unwrap(), 100, "gymnasium.make(\"gridagent/GridEnv-v0\") from the wheel: {r}");
    srv.shutdown().await.unwrap();
}
