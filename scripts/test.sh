#!/usr/bin/env bash
# The test command of the README (and of CI): set-up, every Rust test (the server on
# loopback, real Grid2Op through the Python client), the Python bindings' tests, then the
# training smoke test: a few hundred SMAAC updates on case5, exported, loaded and played by
# the Rust agent.
set -euo pipefail
cd "$(dirname "$0")/.."
# a plain assignment, so that a failed set-up (pipefail) stops the run; `export X=$(...)` would hide it
ORT=$(./scripts/setup.sh --train | tail -n 1)
export ORT_DYLIB_PATH="$PWD/$ORT"
export GRIDAGENT_PYTHON="$PWD/.venv/bin/python"
export GRIDAGENT_CACHE="$PWD/target/score-cache"

# the packages as a user installs them, in a clean venv (tests/tests/python_packages.rs):
# gridagent-client from clients/python and the bindings' wheel from maturin build
echo "== packages: gridagent-client and the gridagent_py wheel in a clean venv (target/pkg-venv)"
PKG=target/pkg-venv
rm -rf "$PKG" target/wheels
"${PYTHON:-python3}" -m venv "$PKG"
"$PKG/bin/python" -m pip install -q --disable-pip-version-check ./clients/python
(cd train && VIRTUAL_ENV="$PWD/../.venv" ../.venv/bin/maturin build --release -q -i "../$PKG/bin/python" -o ../target/wheels)
"$PKG/bin/python" -m pip install -q --disable-pip-version-check target/wheels/gridagent_py-*.whl
export GRIDAGENT_PKG_PYTHON="$PWD/$PKG/bin/python"

cargo test --workspace --locked

echo "== API fuzzing: schemathesis, every check, against the generated /openapi.json (bounded)"
./tools/api/fuzz.sh target/debug/grid-agent 150

echo "== generated scenario sets (data/*_generated) against their plan, and in real Grid2Op"
.venv/bin/python -m unittest tools/scenarios/test_generated.py

echo "== Python bindings and trainer (train/tests, against real Grid2Op)"
.venv/bin/python -m unittest discover -s train/tests -t .

# a narrow network keeps it under a minute on 2 cores; one torch thread (OpenMP threads spin
# badly when the cores are shared)
echo "== training smoke test (case5, 200 updates, 2 rollout workers)"
SMOKE=target/smoke
rm -rf "$SMOKE"
.venv/bin/python -m train --env data/rte_case5_example --updates 200 --learn-start 128 --valid-every 100 \
    --checkpoint-every 100 --out "$SMOKE/run" --export "$SMOKE/model" --threads 1 --workers 2 \
    --config '{"width": 16, "heads": 2, "enc_blocks": 1, "actor_blocks": 1, "batch": 32}'
# --workspace and the grid-eval that `cargo test` built: the same features, so nothing is rebuilt
GRIDAGENT_EXTRA_MODEL="$PWD/$SMOKE/model" cargo test --workspace --locked --test models
target/debug/grid-eval --env data/rte_case5_example --agent smaac --model "$SMOKE/model" \
    --episodes 2 --max-steps 300 --quiet
echo "== all tests passed"
