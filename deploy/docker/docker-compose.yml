# The containerized integration test: the daemon, fake trackers (the replay adapter) and a
# subscriber that fails unless poses arrive. The same commands run without containers in
# tests/cli/live_demo_test.sh (deploy/scripts/live-demo), which CI runs.
#   docker compose -f deploy/docker/docker-compose.yml up --build --exit-code-from subscriber
services:
  daemon:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile }
    command: ["serve", "--listen", "0.0.0.0:50051", "--udp-port", "50052", "--metrics-port", "9464",
              "--set", "udp.listen=0.0.0.0", "--set", "metrics.listen=0.0.0.0"]
    ports: ["50051:50051", "50052:50052/udp", "9464:9464"]
    healthcheck:
      test: ["CMD", "curl", "-fs", "http://127.0.0.1:9464/healthz"]
      interval: 2s
      retries: 30
  replay:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile }
    command: ["replay", "--target", "daemon:50051", "--room", "compose", "--sessions", "2", "--seconds", "30"]
    depends_on: { daemon: { condition: service_healthy } }
  subscriber:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile }
    command: ["subscribe", "--target", "daemon:50051", "--room", "compose", "--seconds", "25", "--min-poses", "600"]
    depends_on: { daemon: { condition: service_healthy } }

  # Two daemons on one NATS (profile "cluster"): sessions replayed into daemon, a subscriber on
  # daemon2 that fails unless the room's poses arrive through the cluster.
  #   docker compose -f deploy/docker/docker-compose.yml --profile cluster up --build \
  #     --exit-code-from cluster-subscriber
  nats:
    image: nats:2.9-alpine
    profiles: [cluster]
  daemon-clustered:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile }
    profiles: [cluster]
    command: ["serve", "--listen", "0.0.0.0:50051", "--set", "metrics.listen=0.0.0.0",
              "--set", "cluster.nats_url=nats://nats:4222", "--set", "cluster.daemon_id=daemon-1"]
    depends_on: [nats]
    healthcheck:
      test: ["CMD", "curl", "-fs", "http://127.0.0.1:9464/healthz"]
      interval: 2s
      retries: 30
  daemon2:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile }
    profiles: [cluster]
    command: ["serve", "--listen", "0.0.0.0:50051", "--set", "metrics.listen=0.0.0.0",
              "--set", "cluster.nats_url=nats://nats:4222", "--set", "cluster.daemon_id=daemon-2"]
    depends_on: [nats]
    healthcheck:
      test: ["CMD", "curl", "-fs", "http://127.0.0.1:9464/healthz"]
      interval: 2s
      retries: 30
  cluster-replay:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile }
    profiles: [cluster]
    command: ["replay", "--target", "daemon-clustered:50051", "--room", "compose", "--sessions", "2", "--seconds", "30"]
    depends_on: { daemon-clustered: { condition: service_healthy }, daemon2: { condition: service_healthy } }
  cluster-subscriber:
    build: { context: ../.., dockerfile: deploy/docker/Dockerfile }
    profiles: [cluster]
    command: ["subscribe", "--target", "daemon2:50051", "--room", "compose", "--seconds", "25", "--min-poses", "600"]
    depends_on: { daemon-clustered: { condition: service_healthy }, daemon2: { condition: service_healthy } }
