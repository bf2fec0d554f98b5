# The single joint, one container per node, talking only through a Zenoh router:
#   make docker-image                                 # builds humanoid-hil:latest (no pulls)
#   docker-compose -f docker/compose.yaml up          # or: docker compose -f ... up
# Five hosts on the private network `hil` (internal: no way out): `router` (`hil router`, the
# project's own image), `plant`, `boards` (the rig's board host), `pc` and `supervisor`
# (releases tick 0, hashes the trace, writes ${HIL_OUT:-./out}/metrics.json, serves the Rerun
# web viewer and keeps serving after the run: open the URL it prints; Ctrl-C stops).
# Every node joins the router as a Zenoh client (multicast scouting off).
# HIL_DURATION / HIL_SEED (optional): simulated seconds and seed, passed to every node.
# HIL_CLOCK (lockstep | realtime), HIL_PEER_TIMEOUT_S (s a node waits for a silent peer,
# default 20), HIL_SAVE_TRACE=1 (the supervisor also writes trace.npz): the same for all.
x-node: &node
  image: humanoid-hil:latest
  depends_on: [router]
  networks: [hil]
  environment:  # COLUMNS: log lines unwrapped
    [HIL_DURATION, HIL_SEED, HIL_CLOCK, HIL_PEER_TIMEOUT_S, HIL_SAVE_TRACE, COLUMNS=160]

services:
  router:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args: {BASE_IMAGE: "${HIL_BASE_IMAGE:-python:3.11-slim}"}
    image: humanoid-hil:latest
    command: ["router", "--listen", "tcp/0.0.0.0:7447"]
    networks: [hil]

  plant:
    <<: *node
    command: ["node", "plant", "--config", "configs/single_joint.yaml", "--connect", "tcp/router:7447", "--client"]

  boards:
    <<: *node
    command: ["node", "boards/rig", "--config", "configs/single_joint.yaml", "--connect", "tcp/router:7447", "--client"]

  pc:
    <<: *node
    command: ["node", "pc", "--config", "configs/single_joint.yaml", "--connect", "tcp/router:7447", "--client"]

  supervisor:
    <<: *node
    depends_on: [router, plant, boards, pc]
    command: ["supervise", "configs/single_joint.yaml", "--connect", "tcp/router:7447", "--client",
              "--out", "/out", "--rerun", "serve"]
    networks: [hil, viewer]
    volumes: ["${HIL_OUT:-./out}:/out"]
    ports: ["${HIL_WEB_PORT:-9090}:9090", "${HIL_GRPC_PORT:-9876}:9876"]

networks:
  hil: {internal: true}
  viewer: {}
