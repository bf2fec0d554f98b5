# The whole COMAN, 3 s of quiet stance (configs/scenarios/stance.yaml), one container per
# node, talking only through a Zenoh router:
#   make docker-image
#   HIL_DURATION=3 docker-compose -f docker/compose.whole_body.yaml up
# Nine hosts on the private network `hil` (internal): `router` (`hil router`), `plant`, one
# board host per CAN bus (`boards_left_arm` ... `boards_waist`: the scenario's
# deploy.boards per_bus), `pc` (estimators + QP inverse dynamics) and `supervisor` (trace,
# ${HIL_OUT:-./out}/metrics.json, the Rerun web viewer, kept serving after the run).
# HIL_DURATION / HIL_SEED (optional): simulated seconds and seed (default: the file's 10 s).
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
    command: ["node", "plant", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client"]

  boards_left_arm:
    <<: *node
    command: ["node", "boards/left_arm", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client"]

  boards_left_leg:
    <<: *node
    command: ["node", "boards/left_leg", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client"]

  boards_right_arm:
    <<: *node
    command: ["node", "boards/right_arm", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client"]

  boards_right_leg:
    <<: *node
    command: ["node", "boards/right_leg", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client"]

  boards_waist:
    <<: *node
    command: ["node", "boards/waist", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client"]

  pc:
    <<: *node
    command: ["node", "pc", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client"]

  supervisor:
    <<: *node
    depends_on: [router, plant, boards_left_arm, boards_left_leg, boards_right_arm, boards_right_leg, boards_waist, pc]
    command: ["supervise", "configs/scenarios/stance.yaml", "--connect", "tcp/router:7447", "--client",
              "--out", "/out", "--rerun", "serve"]
    networks: [hil, viewer]
    volumes: ["${HIL_OUT:-./out}:/out"]
    ports: ["${HIL_WEB_PORT:-9090}:9090", "${HIL_GRPC_PORT:-9876}:9876"]

networks:
  hil: {internal: true}
  viewer: {}
