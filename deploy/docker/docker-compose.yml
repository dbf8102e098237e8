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
