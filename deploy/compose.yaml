# Three handfit replicas on one PostgreSQL server, behind haproxy (docs/replicas.md).
#
# Images, all built here with no registry (docs/container.md):
#   deploy/images.sh                                          # handfit-base/*
#   deploy/build-image.sh target/release/handfit handfit:latest
# Then:
#   export HANDFIT_DB_PASSWORD=... HANDFIT_ADMIN_TOKEN=...
#   docker-compose -p handfit -f deploy/compose.yaml up -d
# (or `docker compose` where the Compose plugin is installed). The service answers on
# 127.0.0.1:${HANDFIT_PORT:-8080}; haproxy's status page on 127.0.0.1:${HANDFIT_STATUS_PORT:-8404}.
# More or fewer replicas: `up -d --scale handfit=N` (the balancer has 8 slots).
# Every replica gets the same HANDFIT_ADMIN_TOKEN: stream tickets are signed with a key
# drawn from it, so that any replica accepts the tickets of any other.
# compose.sqlite.yaml, laid over this file, puts the replicas on one SQLite file
# instead (one Docker host only; for trying things).
services:
  postgres:
    image: handfit-base/postgres:15
    environment:
      POSTGRES_USER: handfit
      POSTGRES_DB: handfit
      # Read when the cluster is first created in the volume; URL-safe characters only,
      # as it is also part of HANDFIT_DATABASE_URL below.
      POSTGRES_PASSWORD: ${HANDFIT_DB_PASSWORD:?set HANDFIT_DB_PASSWORD}
    volumes:
      - postgres-data:/var/lib/postgresql/data
    # Only the replicas reach it.
    networks: [back]
    # Health check: the image's own (pg_isready on the network address).
    restart: unless-stopped

  handfit:
    image: ${HANDFIT_IMAGE:-handfit:latest}
    deploy:
      replicas: 3
    read_only: true
    environment:
      HANDFIT_DATABASE_URL: postgres://handfit:${HANDFIT_DB_PASSWORD}@postgres:5432/handfit
      HANDFIT_ADMIN_TOKEN: ${HANDFIT_ADMIN_TOKEN:?set HANDFIT_ADMIN_TOKEN}
      HANDFIT_LOG_FORMAT: json
    # Each replica also gets an anonymous /data volume from the image; with PostgreSQL
    # nothing is kept there (`down -v` removes it).
    # The balancer reaches them on `front`, they reach PostgreSQL on `back`: one can be
    # cut without the other.
    networks: [front, back]
    depends_on:
      postgres:
        condition: service_healthy
    # The image's check, every 5 s instead of 10 s, so that the balancer starts sooner.
    healthcheck:
      test: ["CMD-SHELL", "curl -fsS -o /dev/null http://127.0.0.1:8080/readyz || exit 1"]
      interval: 5s
      timeout: 3s
      retries: 3
      start_period: 10s
    # SIGTERM closes live streams with 1001 and records them; well within this.
    stop_grace_period: 10s
    # Restarts a replica whose process dies by itself (a crash, the OOM killer); one
    # stopped with `docker stop` or `docker kill` stays stopped until started again,
    # and an unhealthy one is not restarted (docs/replicas.md, "What runs").
    restart: unless-stopped

  balancer:
    image: handfit-base/balancer:bookworm
    environment:
      # The replicas, found through the network's DNS (the service name above).
      HANDFIT_BACKEND: handfit:8080
      HANDFIT_BACKEND_SLOTS: "8"
    networks: [front]
    ports:
      - "127.0.0.1:${HANDFIT_PORT:-8080}:8080"
      - "127.0.0.1:${HANDFIT_STATUS_PORT:-8404}:8404"
    depends_on:
      handfit:
        condition: service_healthy
    restart: unless-stopped

networks:
  front:
  back:

volumes:
  postgres-data:
