#!/usr/bin/env bash
# The test command of the README (and of CI): set-up, every Rust test (the server on
# loopback, real Grid2Op through the Python client), the Python bindings' tests, then the
# training smoke test: a few hundred SMAAC updates on case5, exported, loaded and played by
# the Rust agent.
set -euo pipefail
cd "$(dirname "$0")/.."
# every stage says when it starts (seconds since this script began), to see where CI's time goes
stage() { echo "== $* (at ${SECONDS} s, $(df -h --output=avail . | tail -n 1 | tr -d ' ') free on disk)"; }
# lint first: it fails in minutes where the tests take half an hour
stage "lint: cargo fmt --check, ruff check (ruff.toml), cargo clippy --workspace --all-targets -D warnings"
# the default rustup profile has both; a minimal one gets them here
rustup component add rustfmt clippy >/dev/null 2>&1 || true
cargo fmt --all --check
# ruff, pinned, in a venv of its own: the lint must not wait for the set-up's torch
LINT=target/lint-venv
[ -x "$LINT/bin/ruff" ] && [ "$("$LINT/bin/ruff" --version)" = "ruff 0.17.8" ] || {
    "${PYTHON:-python3}" -m venv "$LINT"
    "$LINT/bin/python" -m pip install -q --disable-pip-version-check ruff==0.17.8
}
"$LINT/bin/ruff" check .
cargo clippy --workspace --all-targets --locked -- -D warnings

# a plain assignment, so that a failed set-up (pipefail) stops the run; `export X=$(...)` would hide it
ORT=$(./scripts/setup.sh --train | tail -n 1)
export ORT_DYLIB_PATH="$PWD/$ORT"
export GRIDAGENT_PYTHON="$PWD/.venv/bin/python"
export GRIDAGENT_CACHE="$PWD/target/score-cache"

# the packages as a user installs them, in a clean venv (tests/tests/python_packages.rs):
# gridagent-client from clients/python and the bindings' wheel from maturin build (setup.sh)
stage "packages: gridagent-client and the gridagent_py wheel in a clean venv (target/pkg-venv)"
PKG=target/pkg-venv
rm -rf "$PKG"
"${PYTHON:-python3}" -m venv "$PKG"
"$PKG/bin/python" -m pip install -q --disable-pip-version-check -c scripts/constraints.txt ./clients/python
# the wheel `maturin build` made in the set-up above (abi3, so it serves this venv's Python too)
WHEEL=$(ls target/wheels/gridagent_py-*.whl)
"$PKG/bin/python" -m pip install -q --disable-pip-version-check -c scripts/constraints.txt "$WHEEL[gym]"
export GRIDAGENT_PKG_PYTHON="$PWD/$PKG/bin/python"

stage "cargo test --workspace (every Rust test: the server on loopback, real Grid2Op through the client and the logs)"
cargo test --workspace --locked

stage "API fuzzing: schemathesis, every check, against the generated /openapi.json (bounded)"
./tools/api/fuzz.sh target/debug/grid-agent 150

stage "the README and docs/: every link resolves, every command of the project's programs parses, and the first table is what eval.sh prints"
# eval.sh's own run, on the debug build the tests made (GRID_EVAL): the numbers are the release build's
GRID_EVAL=target/debug/grid-eval ./scripts/eval.sh > target/first-run.txt
.venv/bin/python -m unittest tools/readme/test_check_docs.py
.venv/bin/python tools/readme/check_docs.py --first-run target/first-run.txt

stage "soak, short: polite HTTP and gRPC clients beside every fault, memory and descriptors sampled (30 s)"
./tools/soak/run.sh 30 target/debug/grid-agent

stage "the Docker image without a daemon: stand-in base images, the Dockerfile's runtime stage around the debug binaries, then served and checked inside (tools/docker/check.sh)"
./tools/docker/check.sh --prebuilt target/debug

stage "generated scenario sets (data/*_generated) against their plan, and in real Grid2Op"
.venv/bin/python -m unittest tools/scenarios/test_generated.py

# grid2viz pins numpy < 2: its wheel alone (no dependencies) and plotly, in a folder of their own
stage "grid2viz's episode analytics on a grid-eval --episode-logs folder (WCCI, greedy)"
G2V=target/grid2viz
if [ ! -d "$G2V/grid2viz" ]; then
    .venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --target "$G2V" grid2viz==1.4.1.post1
    .venv/bin/python -m pip install -q --disable-pip-version-check --target "$G2V" plotly==7.2.0
fi
rm -rf target/grid2viz-logs
target/debug/grid-eval --env data/l2rpn_wcci_2020 --agent greedy --scenarios Scenario_april_000 --episode-logs target/grid2viz-logs --quiet
.venv/bin/python tools/reference/check_grid2viz.py target/grid2viz-logs 000_Scenario_april_000_seed0 greedy "$G2V" 2>/dev/null

stage "the scoring client's own tests (clients/python/tests)"
.venv/bin/python -m unittest discover -s clients/python/tests

stage "Python bindings and trainer (train/tests, against real Grid2Op)"
.venv/bin/python -m unittest discover -s train/tests -t .

# a narrow network keeps it under a minute on 2 cores; one torch thread (OpenMP threads spin
# badly when the cores are shared)
stage "training smoke test (case5, 200 updates, 2 rollout workers)"
SMOKE=target/smoke
rm -rf "$SMOKE"
.venv/bin/python -m train --env data/rte_case5_example --updates 200 --learn-start 128 --valid-every 100 \
    --checkpoint-every 100 --out "$SMOKE/run" --export "$SMOKE/model" --threads 1 --workers 2 \
    --config '{"width": 16, "heads": 2, "enc_blocks": 1, "actor_blocks": 1, "batch": 32}'
# --workspace and the grid-eval that `cargo test` built: the same features, so nothing is rebuilt
GRIDAGENT_EXTRA_MODEL="$PWD/$SMOKE/model" cargo test --workspace --locked --test models
target/debug/grid-eval --env data/rte_case5_example --agent smaac --model "$SMOKE/model" \
    --episodes 2 --max-steps 300 --quiet
stage "all tests passed"
