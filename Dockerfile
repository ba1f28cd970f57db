# grid-agent: the SMAAC grid operator over HTTP (8080) and gRPC (50051).
#
#   docker build -t gridagent .
#   docker run --rm -p 8080:8080 -p 50051:50051 gridagent
#   docker run --rm gridagent grid-eval --env data/l2rpn_wcci_2020 --agent smaac --episodes 1
#
# Three stages: the Rust build, ONNX Runtime's shared library taken from the PyPI wheel (the
# ort crate loads it at run time; nothing is downloaded at build time but crates and wheels),
# and a slim runtime with the two binaries, the library, models/ and data/.

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
# protoc comes from the protoc-bin-vendored crate; no system packages needed.
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p server -p grid-eval --bin grid-agent --bin grid-eval \
    && mkdir -p /out && cp target/release/grid-agent target/release/grid-eval /out/

FROM python:3.11-slim-bookworm AS onnxruntime
RUN pip install --no-cache-dir --no-deps --target /ort onnxruntime==1.32.0 \
    && cp /ort/onnxruntime/capi/libonnxruntime.so.1.32.0 /libonnxruntime.so.1.32.0

FROM debian:bookworm-slim
# libstdc++ for ONNX Runtime; no other runtime dependency. ONNX Runtime writes a cache under $HOME.
RUN apt-get update && apt-get install -y --no-install-recommends libstdc++6 ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --create-home --home-dir /home/gridagent --shell /usr/sbin/nologin gridagent
WORKDIR /app
COPY --from=build /out/grid-agent /out/grid-eval /usr/local/bin/
COPY --from=onnxruntime /libonnxruntime.so.1.32.0 /usr/local/lib/libonnxruntime.so.1.32.0
COPY models/ /app/models/
COPY data/ /app/data/
ENV ORT_DYLIB_PATH=/usr/local/lib/libonnxruntime.so.1.32.0 \
    GRIDAGENT_HTTP=0.0.0.0:8080 \
    GRIDAGENT_GRPC=0.0.0.0:50051 \
    GRIDAGENT_DATA_DIR=/app/data \
    GRIDAGENT_MODEL=/app/models/l2rpn_wcci_2020,/app/models/l2rpn_case14_sandbox,/app/models/rte_case5_example \
    RUST_LOG=info
USER gridagent
EXPOSE 8080 50051
HEALTHCHECK --interval=15s --timeout=3s --start-period=10s --retries=3 CMD ["grid-agent", "healthcheck"]
ENTRYPOINT []
CMD ["grid-agent", "serve"]
