# docker compose -f docker/compose.yaml up
#
# The multi-process lockstep runtime, one container per node, plus a Zenoh router.
# Every node connects to the router in peer mode with multicast scouting off (the project's
# Zenoh configs never scout). The supervisor waits for the nodes, releases tick 0, hashes
# the trace, writes /out/metrics.json and serves the Rerun web viewer on :9090.
# (Compose cannot run on the project's CI machines, which have no Docker engine;
# tests/integration/test_docker_compose.py checks this file against the CLI instead.)
name: humanoid-hil

x-node: &node
  build: {context: .., dockerfile: docker/Dockerfile}
  image: humanoid-hil:latest
  depends_on: [zenohd]
  volumes: ["./out:/out"]

services:
  zenohd:
    image: eclipse/zenoh:1.5.0
    command: ["--no-multicast-scouting", "-l", "tcp/0.0.0.0:7447"]
    ports: ["7447:7447"]

  plant:
    <<: *node
    command: ["node", "plant", "--config", "configs/single_joint.yaml", "--connect", "tcp/zenohd:7447"]

  boards:
    <<: *node
    command: ["node", "boards", "--config", "configs/single_joint.yaml", "--connect", "tcp/zenohd:7447"]

  pc:
    <<: *node
    command: ["node", "pc", "--config", "configs/single_joint.yaml", "--connect", "tcp/zenohd:7447"]

  supervisor:
    <<: *node
    depends_on: [zenohd, plant, boards, pc]
    command: ["supervise", "configs/single_joint.yaml", "--connect", "tcp/zenohd:7447",
              "--out", "/out", "--rerun", "serve"]
    ports: ["9090:9090"]
