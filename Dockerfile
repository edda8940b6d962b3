# quiver-server as a container: built in a full Rust image, run from a small
# Debian one with only the binary. Settings come as QUIVER_* variables (every
# flag has one: `--tick-hz` is QUIVER_TICK_HZ), so an orchestrator passes them
# without a command line; a flag given as arguments wins over its variable.
#
#   docker build -t quiver-server .
#   docker run --rm -p 4433:4433/udp -e QUIVER_INSECURE_OPEN=true quiver-server
#
# The base images are arguments, for a registry mirror or local stand-ins
# (deploy/docker-smoke makes them where Docker Hub is out of reach); the
# builder must be Debian bookworm like the runtime, so that the binary finds
# the same glibc.
ARG RUST_IMAGE=rust:1-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

FROM ${RUST_IMAGE} AS build
# The agones crate compiles Agones's protobuf definitions: it needs protoc
# and protobuf's own definitions (google/protobuf/*.proto, libprotobuf-dev).
RUN { command -v protoc && [ -f /usr/include/google/protobuf/descriptor.proto ]; } >/dev/null \
    || { apt-get update \
    && apt-get install -y --no-install-recommends protobuf-compiler libprotobuf-dev \
    && rm -rf /var/lib/apt/lists/*; }
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p quiver-server \
    && cp target/release/quiver-server /quiver-server
# The release profile keeps line tables for readable backtraces on the
# host; the image drops them (about four fifths of the binary) and keeps
# the symbols, so a backtrace still names its functions.
RUN strip --strip-debug /quiver-server

FROM ${RUNTIME_IMAGE}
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
