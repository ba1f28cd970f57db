#!/usr/bin/env bash
# Builds the project's Dockerfile without a Docker daemon and checks the image it makes.
#
#   tools/docker/check.sh              the whole Dockerfile: the Rust build runs inside the image
#   tools/docker/check.sh --prebuilt [DIR]  the runtime stage only, around the grid-agent and
#                                      grid-eval of DIR (default target/release; CI gives the debug
#                                      build its tests made: the whole build takes too long there)
#
# buildah (chroot isolation, vfs storage: no daemon, no privileges beyond root) builds the file;
# its base images are stand-ins made offline from Debian's packages and cached (target/docker):
#   localhost/debian:bookworm-slim      debootstrap --variant=minbase bookworm (debian:bookworm-slim:
#                                       the same release; minbase keeps apt, a few more packages)
#   localhost/python:3.11-slim-bookworm that + Debian's python3 3.11 and pip (python:3.11-slim-bookworm
#                                       builds CPython itself; pip is the same tool)
#   localhost/rust:1.95-slim-bookworm   that + gcc and this machine's own Rust toolchain (the official
#                                       image installs the same release with rustup)
# and they are passed to the Dockerfile's RUST_IMAGE / PYTHON_IMAGE / RUNTIME_IMAGE arguments; with
# a Docker daemon, `docker build -t gridagent .` uses the public images. podman cannot start
# containers here (crun: setrlimit RLIMIT_NPROC), so the checks run inside the image with
# `buildah run`, as the image's own user, on the machine's loopback. One line per check; exit 1 on
# any failure.
set -euo pipefail
cd "$(dirname "$0")/../.."
MODE=full
if [ "${1:-}" = "--prebuilt" ]; then
    MODE=prebuilt
    BIN=${2:-target/release}
fi
CACHE=target/docker
IMAGE=${DOCKER_CHECK_IMAGE:-localhost/gridagent:check}
B=(buildah --storage-driver vfs)
mkdir -p "$CACHE"
say() { echo "docker-check: $*"; }
fail() { say "FAIL $*"; exit 1; }

for tool in buildah podman debootstrap curl; do
    command -v "$tool" >/dev/null || { say "installing buildah, podman, debootstrap (apt-get)"; apt-get update -qq; apt-get install -y -qq buildah podman debootstrap curl >/dev/null; break; }
done

have() { "${B[@]}" images --format '{{.Name}}:{{.Tag}}' | grep -qx "$1"; }

if ! have localhost/debian:bookworm-slim; then
    say "making localhost/debian:bookworm-slim (debootstrap, about 2 minutes)"
    [ -f "$CACHE/rootfs-bookworm/etc/debian_version" ] || debootstrap --variant=minbase bookworm "$CACHE/rootfs-bookworm" http://deb.debian.org/debian >/dev/null
    # this machine's own certificate authorities (its egress proxy re-signs TLS), where the
    # ca-certificates package of every stage built on this image keeps them
    mkdir -p "$CACHE/rootfs-bookworm/usr/local/share/ca-certificates" "$CACHE/rootfs-bookworm/etc/ssl/certs"
    cp /usr/local/share/ca-certificates/*.crt "$CACHE/rootfs-bookworm/usr/local/share/ca-certificates/" 2>/dev/null || true
    cp /etc/ssl/certs/ca-certificates.crt "$CACHE/rootfs-bookworm/etc/ssl/certs/"
    # debootstrap's downloaded packages, which the slim image does not carry
    rm -f "$CACHE"/rootfs-bookworm/var/cache/apt/archives/*.deb
    tar -C "$CACHE/rootfs-bookworm" -c . | podman --storage-driver vfs import - localhost/debian:bookworm-slim >/dev/null
fi
if ! have localhost/python:3.11-slim-bookworm; then
    say "making localhost/python:3.11-slim-bookworm"
    c=$("${B[@]}" from --pull=never localhost/debian:bookworm-slim)
    "${B[@]}" run --isolation chroot "$c" -- sh -c 'apt-get update -qq && apt-get install -y -qq --no-install-recommends python3 python3-pip ca-certificates >/dev/null \
        && rm -rf /var/lib/apt/lists/* /usr/lib/python3.11/EXTERNALLY-MANAGED'
    "${B[@]}" commit -q "$c" localhost/python:3.11-slim-bookworm >/dev/null
    "${B[@]}" rm "$c" >/dev/null
fi
if [ "$MODE" = full ] && ! have localhost/rust:1.95-slim-bookworm; then
    say "making localhost/rust:1.95-slim-bookworm (this machine's toolchain: $(rustc --version))"
    c=$("${B[@]}" from --pull=never localhost/debian:bookworm-slim)
    "${B[@]}" run --isolation chroot "$c" -- sh -c 'apt-get update -qq && apt-get install -y -qq --no-install-recommends gcc libc6-dev ca-certificates >/dev/null \
        && rm -rf /var/lib/apt/lists/* && mkdir -p /usr/local/rust /usr/local/cargo'
    mnt=$("${B[@]}" mount "$c")
    tar -C "$(rustc --print sysroot)" --exclude=./share/doc -c . | tar -x -C "$mnt/usr/local/rust"
    "${B[@]}" umount "$c" >/dev/null
    "${B[@]}" config --env CARGO_HOME=/usr/local/cargo --env PATH=/usr/local/cargo/bin:/usr/local/rust/bin:/usr/sbin:/usr/bin:/sbin:/bin "$c"
    "${B[@]}" commit -q "$c" localhost/rust:1.95-slim-bookworm >/dev/null
    "${B[@]}" rm "$c" >/dev/null
fi

FILE=Dockerfile
if [ "$MODE" = prebuilt ]; then
    # the runtime stage unchanged, its binaries copied from target/release instead of built
    [ -x "$BIN/grid-agent" ] && [ -x "$BIN/grid-eval" ] || fail "$BIN: no grid-agent and grid-eval (cargo build --release -p server -p grid-eval)"
    rm -rf target/docker-prebuilt && mkdir -p target/docker-prebuilt
    cp "$BIN/grid-agent" "$BIN/grid-eval" target/docker-prebuilt/
    FILE=$CACHE/Dockerfile.prebuilt
    awk '/^FROM \$\{RUST_IMAGE\} AS chef/ {skip=1} /^FROM \$\{PYTHON_IMAGE\} AS onnxruntime/ {skip=0}
         /^FROM build AS binaries/ {print "FROM ${RUNTIME_IMAGE} AS binaries"; print "COPY target/docker-prebuilt/ /out/"; next}
         !skip' Dockerfile > "$FILE"
fi
say "building $FILE ($MODE)"
t0=$SECONDS
"${B[@]}" bud --isolation chroot --pull=never --layers=false --format docker -q -t "$IMAGE" -f "$FILE" \
    --build-arg RUST_IMAGE=localhost/rust:1.95-slim-bookworm \
    --build-arg PYTHON_IMAGE=localhost/python:3.11-slim-bookworm \
    --build-arg RUNTIME_IMAGE=localhost/debian:bookworm-slim . >/dev/null
say "ok   built in $((SECONDS - t0)) s"
"${B[@]}" images --format '{{.Name}}:{{.Tag}} {{.Size}}' | grep "^$IMAGE " | sed 's/^/docker-check: ok   image size: /'

# one container of the image; each check runs in it as the image runs it (user, env, workdir)
c=$("${B[@]}" from --pull=never "$IMAGE")
LOG=$(mktemp)
cleanup() { kill "$SERVE" 2>/dev/null || true; wait 2>/dev/null || true; "${B[@]}" rm "$c" >/dev/null 2>&1 || true; rm -f "$LOG"; }
trap cleanup EXIT
inside() { "${B[@]}" run --isolation chroot "$c" -- "$@"; }

user=$(inside id -un)
[ "$user" = gridagent ] || fail "the image runs as '$user', not the non-root user gridagent"
say "ok   runs as $user (uid $(inside id -u))"
inside sh -c 'mkdir -p "$GRIDAGENT_CACHE" && touch "$GRIDAGENT_CACHE/.w" && rm "$GRIDAGENT_CACHE/.w"' \
    || fail "the score cache \$GRIDAGENT_CACHE is not writable by $user"
say "ok   the score cache is writable by $user"

# the image's own default command refuses an open non-loopback address; with a key it serves
rc=0
timeout 60 "${B[@]}" run --isolation chroot "$c" -- grid-agent serve >"$LOG" 2>&1 || rc=$?
[ "$rc" != 0 ] && [ "$rc" != 124 ] || fail "serve without an API key on 0.0.0.0 started (rc $rc)"
grep -q "allow-open" "$LOG" || fail "serve without an API key: $(tail -1 "$LOG")"
say "ok   serve on 0.0.0.0 without an API key is refused: $(grep -o 'a non-loopback address[^;]*' "$LOG" | head -1)"

KEY=docker-check-key-0123456789
# ports nobody holds: a server already on a fixed port would answer the checks in the image's place
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
HTTP=127.0.0.1:$(free_port)
GRPC=127.0.0.1:$(free_port)
[ "$HTTP" != "$GRPC" ] || GRPC=127.0.0.1:$(free_port)
t0=$(date +%s.%N)
"${B[@]}" run --isolation chroot --env GRIDAGENT_API_KEY=$KEY --env GRIDAGENT_HTTP=$HTTP --env GRIDAGENT_GRPC=$GRPC "$c" -- grid-agent serve >"$LOG" 2>&1 &
SERVE=$!
for _ in $(seq 600); do
    kill -0 "$SERVE" 2>/dev/null || fail "serve ended: $(tail -3 "$LOG")"
    [ "$(curl -s -o /dev/null -w '%{http_code}' "http://$HTTP/readyz")" = 200 ] && break
    sleep 0.1
done
ready=$(awk "BEGIN { printf \"%.1f\", $(date +%s.%N) - $t0 }")
[ "$(curl -s -o /dev/null -w '%{http_code}' "http://$HTTP/readyz")" = 200 ] || fail "/readyz not 200 within 60 s"
say "ok   serve → /readyz 200 in ${ready} s (the container's start included)"
"${B[@]}" run --isolation chroot --env GRIDAGENT_HTTP=$HTTP "$c" -- grid-agent healthcheck >/dev/null || fail "grid-agent healthcheck"
say "ok   grid-agent healthcheck"
models=$(curl -s -H "Authorization: Bearer $KEY" "http://$HTTP/v1/models")
echo "$models" | grep -q '"competition"' || fail "/v1/models does not serve the competition agent: $models"
say "ok   default agent: $(echo "$models" | tr -d '\n' | cut -c1-120)"
# real observations from the simulator, through the image's own grid-eval as the client: POST /act
# (HTTP) and gRPC, with the key; n_illegal must be 0 (every answer a legal action)
for transport in "--server http://$HTTP" "--grpc http://$GRPC"; do
    out=$("${B[@]}" run --isolation chroot --env GRIDAGENT_API_KEY=$KEY "$c" -- \
        grid-eval --env data/l2rpn_wcci_2020 --agent competition $transport --max-steps 20 --episodes 1 --quiet --report /tmp/r.json 2>&1) \
        || fail "grid-eval $transport: $out"
    line=$(echo "$out" | grep -E '^Scenario_' | head -1)
    illegal=$(echo "$line" | awk '{print $8}')
    [ "$illegal" = 0 ] || fail "grid-eval $transport: illegal actions: $line"
    say "ok   ${transport%% *} observations answered with legal actions: $(echo "$line" | awk '{print $3 "/" $5, "steps, score", $6 ",", $7, "actions, none illegal"}')"
done
kill "$SERVE"; wait "$SERVE" 2>/dev/null || true

# the default env's test split, played in the image (train/splits.json is in it)
out=$(inside grid-eval --env data/l2rpn_wcci_2020 --split test --agent competition --quiet 2>&1) || fail "grid-eval --split test: $out"
say "ok   grid-eval --split test: $(echo "$out" | grep '^mean score' | tail -1)"
inside sh -c 'ls "$GRIDAGENT_CACHE" | grep -q .' || fail "grid-eval wrote no score cache"
say "all checks passed"
