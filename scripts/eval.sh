#!/usr/bin/env bash
# The main job: score the SMAAC agent on the bundled default environment (WCCI 2020) with the
# L2RPN 2020 score. Any grid-eval argument can be added, e.g. `./scripts/eval.sh --episodes 10`.
set -euo pipefail
cd "$(dirname "$0")/.."
export ORT_DYLIB_PATH="$PWD/$(./scripts/setup.sh | tail -n 1)"
cargo run --release --locked -q -p grid-eval -- "$@"
