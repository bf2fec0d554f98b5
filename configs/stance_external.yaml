# The whole robot with YOUR controller: plant, boards and the five CAN buses in real time, each
# bus open to outside programs through python-can's hil_zenoh interface (OUT/external.json says
# where). `examples/external_controller.py --mode hold` makes it stand in POSITION mode and
# puts every board in DAMPING when it stops (Ctrl-C or --seconds).
extends: scenarios/defaults.yaml
name: stance_external
description: COMAN standing, commanded by an external program over hil_zenoh
duration_s: 30.0
clock: realtime
pc:
  controller: external
  wait_for_controller_s: 120
