# The single-joint rig with YOUR controller: the emulator runs the plant, the board and the CAN
# bus alone, in real time, and opens the bus `rig` to outside programs through python-can's
# hil_zenoh interface. `hil run` writes OUT/external.json (where to connect) and waits for a
# program to join the bus; examples/external_controller.py is such a program
# (python-can, cantools and the DBC only). pc_link applies to its frames both ways.
name: single_joint_external
description: one joint on the test rig, commanded by an external program over hil_zenoh
robot: rig
seed: 1
duration_s: 10.0
clock: realtime
rates: {physics_hz: 2000, control_hz: 1000}
files:
  buses: robots/rig/buses.yaml
  actuators: robots/rig/actuators.yaml
  as_built: robots/rig/as_built.yaml
pc_link: {latency_ns: 0}

plant:
  # the robot as built, within the tolerances of files.as_built (what each comes from is
  # said there); the controllers know only the nominal robot. `as_built: off`: the nominal one
  as_built: {seed: 1}
  rig:
    link_mass_kg: 1.0
    link_length_m: 0.3
    link_inertia_kg_m2: 0.01
    gravity: false
  initial: {joint_positions_rad: {joint: 0.0}}

boards:
  watchdog_timeout_ms: 20
  torque_law:
    law: ffp
    kp_v_per_nm: 4.0
    coulomb_factor: 0.95

pc:
  controller: external
  wait_for_controller_s: 60
