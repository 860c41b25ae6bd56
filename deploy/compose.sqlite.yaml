# Laid over compose.yaml to run the replicas on one SQLite database instead of
# PostgreSQL: the file sits on one volume that every replica mounts at /data. SQLite
# takes several servers on one file when they share a kernel, so this works on one
# Docker host only; PostgreSQL still starts (the replicas wait for it) but is unused.
# For trying the deployment, for tests/deploy/stack.sh and for
# tests/deploy/test_replicas.py with HANDFIT_REPLICAS_STAND_IN=sqlite.
#   docker-compose -p handfit -f deploy/compose.yaml -f deploy/compose.sqlite.yaml up -d
services:
  handfit:
    environment:
      HANDFIT_DATABASE_URL: sqlite:///data/handfit.db
    volumes:
      - sqlite-data:/data

volumes:
  sqlite-data:
