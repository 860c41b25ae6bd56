# Laid over deploy/compose.yaml by tests/deploy/test_replicas.py: its writers create
# calibrations through the balancer and from inside a replica as fast as they can, for
# the length of a rolling restart or a kill, all as one client (the admin token), which
# the per-client limit on model fits (30 at once, then 1 per second) would answer with
# 429 long before the faults they are there to see. The limits themselves are tested by
# tests/it/limits.rs.
services:
  handfit:
    environment:
      HANDFIT_FIT_RATE: "0"
      HANDFIT_ESTIMATE_RATE: "0"
