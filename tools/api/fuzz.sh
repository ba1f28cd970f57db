#!/usr/bin/env bash
# Bounded API fuzzing: schemathesis (every check) against the server's generated
# /openapi.json, with an API key so that `ignored_auth` is checked too.
#   tools/api/fuzz.sh [GRID_AGENT_BINARY] [MAX_EXAMPLES]
# Needs .venv (scripts/setup.sh) and ORT_DYLIB_PATH; installs schemathesis into .venv if missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-target/debug/grid-agent}
EXAMPLES=${2:-150}
if ! .venv/bin/python -c "import schemathesis" 2>/dev/null; then
    echo "fuzz: installing schemathesis into .venv" >&2
    # hypothesis 6.125+ dropped a helper schemathesis 3.39 uses
    .venv/bin/python -m pip install -q --disable-pip-version-check "schemathesis==3.39.16" "hypothesis==6.124.9"
fi
DIR=$(mktemp -d)
trap 'kill "$PID" 2>/dev/null || true; rm -rf "$DIR"' EXIT
echo "fuzz-key-$RANDOM$RANDOM" > "$DIR/key"
"$BIN" serve --model agent/tests/fixtures/test_policy_rte_case5_example --data-dir data \
    --http 127.0.0.1:0 --grpc 127.0.0.1:0 --api-key-file "$DIR/key" > "$DIR/out" 2> "$DIR/log" &
PID=$!
for _ in $(seq 100); do
    grep -q "HTTP on" "$DIR/out" && break
    sleep 0.1
done
ADDR=$(sed -n 's/.*HTTP on http:\/\/\([^,]*\),.*/\1/p' "$DIR/out")
[ -n "$ADDR" ] || { echo "fuzz: the server did not start"; cat "$DIR/log"; exit 1; }
# the document is behind the key as well: fetched with it
curl_free_get() { .venv/bin/python -c "import sys,urllib.request as u; r=u.Request(sys.argv[1], headers={'Authorization': 'Bearer '+open(sys.argv[2]).read().strip()}); sys.stdout.write(u.urlopen(r).read().decode())" "$@"; }
curl_free_get "http://$ADDR/openapi.json" "$DIR/key" > "$DIR/openapi.json"
timeout 120 .venv/bin/schemathesis run "$DIR/openapi.json" --base-url "http://$ADDR" --experimental=openapi-3.1 \
    --checks all -H "Authorization: Bearer $(cat "$DIR/key")" \
    --hypothesis-max-examples "$EXAMPLES" --hypothesis-seed 1 --hypothesis-derandomize --hypothesis-deadline 5000 \
    --no-color
