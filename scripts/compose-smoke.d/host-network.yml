# Overrides for scripts/compose-smoke: a Docker daemon started with --bridge=none has no
# network to give containers, so every service shares the host's network namespace and
# listens on the ports compose-smoke picks (clear of the machine's own PostgreSQL and sims).
services:
  db:
    network_mode: host
  gcs:
    network_mode: host
    build:
      network: host
  scheduler:
    network_mode: host
    build:
      network: host
  worker:
    network_mode: host
    build:
      network: host
  sim:
    build:
      network: host
