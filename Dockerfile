# syntax=docker/dockerfile:1
# Build stage: compile the release binary.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src src
COPY migrations migrations
COPY benches benches
RUN cargo build --release --locked --bin handfit

# Runtime stage: a small image with the binary, the bundled profiles and curl for the
# health check; runs as an unprivileged user with the database on a volume.
FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin handfit \
 && mkdir -p /data && chown handfit /data
COPY --from=build /src/target/release/handfit /usr/local/bin/handfit
COPY profiles /opt/handfit/profiles
USER handfit
WORKDIR /data
VOLUME ["/data"]
ENV HANDFIT_ADDR=0.0.0.0:8080 \
    HANDFIT_DATABASE_URL=sqlite:///data/handfit.db
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["handfit", "serve", "--profiles-dir", "/opt/handfit/profiles"]
