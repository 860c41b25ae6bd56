# The handfit server image:   docker build -t handfit .
#
# Where no registry can be reached, the two base images and the origin of the binary are
# chosen with build arguments (docs/container.md, "Building without a registry"); the
# runtime stage is the same either way:
#   RUST_IMAGE       base of the build stage          (default rust:1.95-bookworm)
#   RUNTIME_IMAGE    base of the runtime stage        (default debian:bookworm-slim)
#   HANDFIT_BINARY   `build`: compile in the build stage (default);
#                    `prebuilt`: take the release binary at prebuilt/handfit in the
#                    build context instead (RUST_IMAGE then needs no Rust toolchain)
ARG RUST_IMAGE=rust:1.95-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

# Build stage: the release binary, at /out/handfit.
FROM ${RUST_IMAGE} AS build
ARG HANDFIT_BINARY=build
WORKDIR /src
# `prebuil[t]` matches nothing in a plain checkout; with HANDFIT_BINARY=prebuilt the
# context has prebuilt/handfit, which lands at /src/handfit.
COPY Cargo.toml Cargo.lock build.rs prebuil[t] ./
COPY src src
COPY migrations migrations
COPY benches benches
# Compiled into the binary: the bundled profiles and the contract it serves.
COPY profiles profiles
COPY openapi.yaml ./
RUN set -eu; mkdir -p /out; \
    case "$HANDFIT_BINARY" in \
      build) cargo build --release --locked --bin handfit \
             && cp target/release/handfit /out/handfit ;; \
      prebuilt) test -f handfit || { echo "HANDFIT_BINARY=prebuilt: no prebuilt/handfit in the build context" >&2; exit 1; }; \
                cp handfit /out/handfit ;; \
      *) echo "HANDFIT_BINARY must be build or prebuilt, not '$HANDFIT_BINARY'" >&2; exit 1 ;; \
    esac; \
    chmod 0755 /out/handfit; /out/handfit --version

# Runtime stage: the binary (the bundled profiles are built into it) and curl for the
# health check; runs
# as an unprivileged user (uid 10001) with the database on the /data volume, and works
# with a read-only root filesystem.
FROM ${RUNTIME_IMAGE}
# debian:bookworm-slim lacks curl and the CA certificates; a base that has them
# (handfit-base/runtime from deploy/images.sh) needs no download here.
RUN set -eu; \
    if ! command -v curl >/dev/null || [ ! -s /etc/ssl/certs/ca-certificates.crt ]; then \
      apt-get update \
      && apt-get install -y --no-install-recommends ca-certificates curl \
      && rm -rf /var/lib/apt/lists/*; \
    fi; \
    groupadd --system --gid 10001 handfit; \
    useradd --system --uid 10001 --gid 10001 --home-dir /data --no-create-home \
      --shell /usr/sbin/nologin handfit; \
    mkdir -p /data; chown handfit:handfit /data; chmod 0750 /data
COPY --from=build /out/handfit /usr/local/bin/handfit
USER 10001:10001
WORKDIR /data
VOLUME ["/data"]
ENV HANDFIT_ADDR=0.0.0.0:8080 \
    HANDFIT_DATABASE_URL=sqlite:///data/handfit.db
EXPOSE 8080
# handfit ends live streams with close code 1001 and records them on SIGTERM, then exits.
STOPSIGNAL SIGTERM
# Ready means the database answers; the port follows HANDFIT_ADDR. A server with
# --tls-cert answers plain HTTP 400, so HTTPS is asked next (--insecure: its own
# loopback port, whose certificate names the public host).
HEALTHCHECK --interval=10s --timeout=3s --start-period=10s --retries=3 \
  CMD curl -fsS -o /dev/null "http://127.0.0.1:${HANDFIT_ADDR##*:}/readyz" || \
    curl -fsSk -o /dev/null "https://127.0.0.1:${HANDFIT_ADDR##*:}/readyz" || exit 1
ENTRYPOINT ["handfit", "serve"]
