# docker compose -f docker/compose.whole_body.yaml up
#
# The whole COMAN (stance scenario) in the multi-process lockstep runtime: the plant, the five
# board hosts (one process, each host its own CAN FD bus and component), the PC controller
# (estimators + QP inverse dynamics) and the supervisor, plus a Zenoh router. Swap the
# scenario file to run another one (configs/scenarios/*.yaml). Multicast scouting is off.
# (No Docker engine on the CI machines: tests/integration/test_docker_compose.py runs these
# services' commands as local processes and checks the trace against in-process.)
name: humanoid-hil-coman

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
    command: ["node", "plant", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/zenohd:7447"]

  boards:
    <<: *node
    command: ["node", "boards", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/zenohd:7447"]

  pc:
    <<: *node
    command: ["node", "pc", "--config", "configs/scenarios/stance.yaml", "--connect", "tcp/zenohd:7447"]

  supervisor:
    <<: *node
    depends_on: [zenohd, plant, boards, pc]
    command: ["supervise", "configs/scenarios/stance.yaml", "--connect", "tcp/zenohd:7447",
              "--out", "/out", "--rerun", "serve"]
    ports: ["9090:9090"]
