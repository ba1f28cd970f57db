# grid-agent: the competition agent (SMAAC + search) over HTTP (8080) and gRPC (50051).
#
#   docker build -t gridagent .
#   docker run --rm -p 8080:8080 -p 50051:50051 -e GRIDAGENT_API_KEY=$(head -c 32 /dev/urandom | base64) gridagent
#   docker run --rm gridagent grid-eval --env data/l2rpn_wcci_2020 --split test --agent competition
#
# Stages: the Rust build (dependencies compiled in a layer of their own, from cargo-chef's
# recipe of the manifests, so a change in a source file, models/ or data/ rebuilds only the
# workspace), ONNX Runtime's shared library taken from its PyPI wheel (the ort crate loads it at
# run time; nothing is downloaded at build time but crates and wheels), and a slim runtime.
# The base images are build arguments: tools/docker/check.sh builds this file without a Docker
# daemon, from stand-ins it makes offline.

ARG RUST_IMAGE=rust:1.95-slim-bookworm
ARG PYTHON_IMAGE=python:3.11-slim-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

FROM ${RUST_IMAGE} AS chef
RUN cargo install cargo-chef --locked --version 0.1.78
WORKDIR /src

FROM chef AS plan
COPY . .
RUN cargo chef prepare --recipe-path recipe.json

FROM chef AS build
# protoc comes from the protoc-bin-vendored crate; no system packages needed. Line tables are
# enough for a backtrace; the workspace's release profile keeps full debug info for profiling.
ENV CARGO_PROFILE_RELEASE_DEBUG=line-tables-only
COPY --from=plan /src/recipe.json recipe.json
RUN cargo chef cook --release --locked --recipe-path recipe.json -p server -p grid-eval
COPY . .
RUN cargo build --release --locked -p server -p grid-eval --bin grid-agent --bin grid-eval \
    && mkdir -p /out && cp target/release/grid-agent target/release/grid-eval /out/

FROM ${PYTHON_IMAGE} AS onnxruntime
RUN pip install --no-cache-dir --no-deps --target /ort onnxruntime==1.32.0 \
    && cp /ort/onnxruntime/capi/libonnxruntime.so.1.32.0 /libonnxruntime.so.1.32.0

# the binaries, from the build above; tools/docker/check.sh --prebuilt names a folder of its own
FROM build AS binaries

FROM ${RUNTIME_IMAGE}
# libstdc++ for ONNX Runtime; no other runtime dependency. The score cache (grid-eval's do-nothing
# and reconnect references) and ONNX Runtime's own cache are written under the user's home.
RUN apt-get update && apt-get install -y --no-install-recommends libstdc++6 ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --create-home --home-dir /home/gridagent --shell /usr/sbin/nologin gridagent
WORKDIR /app
COPY --from=onnxruntime /libonnxruntime.so.1.32.0 /usr/local/lib/libonnxruntime.so.1.32.0
COPY data/ /app/data/
COPY models/ /app/models/
COPY train/splits.json /app/train/splits.json
COPY --from=binaries /out/grid-agent /out/grid-eval /usr/local/bin/
ENV ORT_DYLIB_PATH=/usr/local/lib/libonnxruntime.so.1.32.0 \
    GRIDAGENT_HTTP=0.0.0.0:8080 \
    GRIDAGENT_GRPC=0.0.0.0:50051 \
    GRIDAGENT_DATA_DIR=/app/data \
    GRIDAGENT_MODEL=/app/models/l2rpn_wcci_2020 \
    GRIDAGENT_AGENT=competition \
    GRIDAGENT_CACHE=/home/gridagent/.cache/gridagent \
    RUST_LOG=info
USER gridagent
EXPOSE 8080 50051
HEALTHCHECK --interval=15s --timeout=3s --start-period=10s --retries=3 CMD ["grid-agent", "healthcheck"]
ENTRYPOINT []
CMD ["grid-agent", "serve"]
