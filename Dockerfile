# syntax=docker/dockerfile:1
# besd: the optimisation service in a small image.
#   docker build -t besd .
#   docker run -p 8080:8080 -v besd-data:/data besd
# The history lives in the /data volume; pass a token with -e BESD_TOKEN=...

FROM rust:1-slim-bookworm AS build
WORKDIR /src
COPY . .
# SQLite is compiled in (bundled) and nothing uses TLS, so the C compiler of the slim image
# is all the build needs.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin besd \
    && install -m 0755 target/release/besd /usr/local/bin/besd

FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --user-group --home-dir /data --shell /usr/sbin/nologin besd \
    && mkdir -p /data \
    && chown besd:besd /data
COPY --from=build /usr/local/bin/besd /usr/local/bin/besd
USER besd
WORKDIR /data
VOLUME /data
EXPOSE 8080
# The slim image has no curl: the binary checks its own /healthz.
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
    CMD ["besd", "healthcheck", "--addr", "127.0.0.1:8080"]
# SIGTERM (docker stop) shuts down gracefully: running requests finish, queued writes commit.
STOPSIGNAL SIGTERM
CMD ["besd", "serve", "--addr", "0.0.0.0:8080", "--db", "/data/besd.db"]
