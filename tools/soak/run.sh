#!/usr/bin/env bash
# A bounded soak of grid-agent on loopback (tests/examples/soak.rs): polite HTTP and gRPC
# clients beside one that commits faults; the server's RSS and descriptors sampled.
#   tools/soak/run.sh [SECONDS] [GRID_AGENT_BINARY] [MODEL] [ENV]
# Defaults: 60 s, target/debug/grid-agent, the case5 test policy and its env. The README's
# figures: tools/soak/run.sh 300 target/debug/grid-agent models/l2rpn_wcci_2020 l2rpn_wcci_2020
# Needs ORT_DYLIB_PATH (scripts/setup.sh prints it).
set -euo pipefail
cd "$(dirname "$0")/../.."
SECONDS_=${1:-60}
BIN=${2:-target/debug/grid-agent}
MODEL=${3:-agent/tests/fixtures/test_policy_rte_case5_example}
ENV=${4:-rte_case5_example}
DIR=$(mktemp -d)
trap 'kill "$PID" 2>/dev/null || true; rm -rf "$DIR"' EXIT
# short deadlines, so that the faults come and go many times within the run
"$BIN" serve --model "$MODEL" --data-dir data --http 127.0.0.1:0 --grpc 127.0.0.1:0 \
    --header-timeout 1s --body-timeout 1s --idle-timeout 5s --keepalive 5s > "$DIR/out" 2> "$DIR/log" &
PID=$!
for _ in $(seq 300); do
    grep -q "HTTP on" "$DIR/out" && break
    sleep 0.1
done
HTTP=$(sed -n 's/.*HTTP on http:\/\/\([^,]*\),.*/\1/p' "$DIR/out")
GRPC=$(sed -n 's/.*gRPC on http:\/\/\(.*\)$/\1/p' "$DIR/out")
[ -n "$HTTP" ] && [ -n "$GRPC" ] || { echo "soak: the server did not start"; cat "$DIR/log"; exit 1; }
# built for the whole workspace, as `cargo test --workspace` builds it: with `-p gridagent-e2e`
# alone the features resolve differently and the server and its dependencies build a second time
cargo build -q --workspace --examples --locked
target/debug/examples/soak --http "$HTTP" --grpc "$GRPC" --pid "$PID" --env "$ENV" \
    --seconds "$SECONDS_" --sample-every $(( SECONDS_ / 12 > 0 ? SECONDS_ / 12 : 1 ))
kill -0 "$PID" || { echo "soak: the server died"; cat "$DIR/log"; exit 1; }
