# quiver-server as a container: built in a full Rust image, run from a small
# Debian one with only the binary. Settings come as QUIVER_* variables (every
# flag has one: `--tick-hz` is QUIVER_TICK_HZ), so an orchestrator passes them
# without a command line; a flag given as arguments wins over its variable.
#
#   docker build -t quiver-server .
#   docker run --rm -p 4433:4433/udp -e QUIVER_INSECURE_OPEN=true quiver-server

FROM rust:1-bookworm AS build
# The agones crate compiles Agones's protobuf definitions: it needs protoc.
RUN apt-get update \
    && apt-get install -y --no-install-recommends protobuf-compiler \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p quiver-server \
    && cp target/release/quiver-server /quiver-server

FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --home-dir /data quiver \
    && mkdir -p /data && chown quiver /data
COPY --from=build /quiver-server /usr/local/bin/quiver-server
USER quiver
WORKDIR /data
# Players over QUIC (UDP); the HTTP probes and metrics (TCP).
EXPOSE 4433/udp 8080/tcp
ENV QUIVER_BIND=0.0.0.0:4433 \
    QUIVER_DATA_DIR=/data \
    QUIVER_HTTP=0.0.0.0:8080 \
    QUIVER_LOG_FORMAT=json
ENTRYPOINT ["/usr/local/bin/quiver-server"]
